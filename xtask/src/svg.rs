//! A log-log scatter plot as SVG: one panel per scene, labelled axes with decade ticks, a legend, and each series' front (no point both faster and more accurate) joined.

use std::fmt::Write as _;

pub struct Mark {
    pub panel: String,
    pub series: String,
    /// Seconds (log axis).
    pub x: f64,
    /// Error (log axis).
    pub y: f64,
}

const COLOURS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"];

fn decades(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| *v > 0.0 && v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (-1.0, 0.0);
    }
    let (l, h) = (lo.log10().floor(), hi.log10().ceil());
    (l, if h > l { h } else { l + 1.0 })
}

/// Labels of a decade 10^e: "0.01", "1", "100".
fn label(e: f64) -> String {
    let v = 10f64.powf(e);
    if e < 0.0 {
        format!("{v:.*}", (-e) as usize)
    } else {
        format!("{v:.0}")
    }
}

pub fn plot(marks: Vec<Mark>, panels: &[&str]) -> String {
    let (pw, ph, ml, mr, mt, mb) = (420.0, 320.0, 70.0, 20.0, 40.0, 55.0);
    let width = panels.len() as f64 * (pw + ml + mr);
    let legend_h = 30.0;
    let height = ph + mt + mb + legend_h;
    let mut series: Vec<&str> = Vec::new();
    for m in &marks {
        if !series.contains(&m.series.as_str()) {
            series.push(&m.series);
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (k, panel) in panels.iter().enumerate() {
        let mine: Vec<&Mark> = marks.iter().filter(|m| m.panel == *panel).collect();
        let (x0, x1) = decades(mine.iter().map(|m| m.x));
        let (y0, y1) = decades(mine.iter().map(|m| m.y));
        let left = k as f64 * (pw + ml + mr) + ml;
        let px = |x: f64| left + (x.log10() - x0) / (x1 - x0) * pw;
        let py = |y: f64| mt + ph - (y.log10() - y0) / (y1 - y0) * ph;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" font-weight="bold">{panel}</text>"#,
            left + pw / 2.0,
            mt - 15.0
        );
        let _ = writeln!(s, r#"<rect x="{left}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#);
        for e in (x0 as i64)..=(x1 as i64) {
            let x = left + (e as f64 - x0) / (x1 - x0) * pw;
            let _ = writeln!(s, r##"<line x1="{x}" y1="{mt}" x2="{x}" y2="{}" stroke="#ddd"/>"##, mt + ph);
            let _ = writeln!(s, r#"<text x="{x}" y="{}" text-anchor="middle">{}</text>"#, mt + ph + 16.0, label(e as f64));
            for k in 2..10 {
                let xm = left + ((e as f64) + (k as f64).log10() - x0) / (x1 - x0) * pw;
                if e < x1 as i64 {
                    let _ = writeln!(s, r#"<line x1="{xm}" y1="{}" x2="{xm}" y2="{}" stroke="black"/>"#, mt + ph, mt + ph - 4.0);
                }
            }
        }
        for e in (y0 as i64)..=(y1 as i64) {
            let y = mt + ph - (e as f64 - y0) / (y1 - y0) * ph;
            let _ = writeln!(s, r##"<line x1="{left}" y1="{y}" x2="{}" y2="{y}" stroke="#ddd"/>"##, left + pw);
            let _ = writeln!(s, r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#, left - 6.0, y + 4.0, label(e as f64));
            for k in 2..10 {
                let ym = mt + ph - ((e as f64) + (k as f64).log10() - y0) / (y1 - y0) * ph;
                if e < y1 as i64 {
                    let _ = writeln!(s, r#"<line x1="{left}" y1="{ym}" x2="{}" y2="{ym}" stroke="black"/>"#, left + 4.0);
                }
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">whole-command wall time (s)</text>"#,
            left + pw / 2.0,
            mt + ph + 36.0
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate({},{}) rotate(-90)" text-anchor="middle">FLIP mean vs converged</text>"#,
            left - 52.0,
            mt + ph / 2.0
        );
        for (i, name) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let pts: Vec<&&Mark> = mine.iter().filter(|m| m.series == *name).collect();
            let mut front: Vec<&&Mark> = pts
                .iter()
                .filter(|p| !pts.iter().any(|q| q.x <= p.x && q.y <= p.y && (q.x < p.x || q.y < p.y)))
                .copied()
                .collect();
            front.sort_by(|a, b| a.x.total_cmp(&b.x));
            if front.len() > 1 {
                let path: Vec<String> = front.iter().map(|m| format!("{:.1},{:.1}", px(m.x), py(m.y))).collect();
                let _ = writeln!(s, r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2"/>"#, path.join(" "));
            }
            for m in pts {
                let _ = writeln!(s, r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{c}"/>"#, px(m.x), py(m.y));
            }
        }
    }
    let ly = height - legend_h / 2.0;
    for (i, name) in series.iter().enumerate() {
        let x = ml + i as f64 * 170.0;
        let c = COLOURS[i % COLOURS.len()];
        let _ = writeln!(s, r#"<line x1="{x}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"/>"#, x + 24.0);
        let _ = writeln!(s, r#"<circle cx="{}" cy="{ly}" r="3.5" fill="{c}"/>"#, x + 12.0);
        let _ = writeln!(s, r#"<text x="{}" y="{}">{name} (line: front)</text>"#, x + 30.0, ly + 4.0);
    }
    s.push_str("</svg>\n");
    s
}
