//! `cargo xtask sweep`: samples, depth cap and cut-off on the showcase and three hard cases, each setting's trace time against its error.

use crate::util::median;
use anyhow::Context;
use gpurt::scene::{DEFAULT_CUTOFF, MAX_DEPTH};
use gpurt::{RenderOptions, Renderer};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Where the report goes (default: reports/ in the repository).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value_t = 160)]
    width: u32,
    #[arg(long, default_value_t = 120)]
    height: u32,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let out = args.out.clone().unwrap_or_else(|| crate::util::repo().join("reports"));
    sweep(&out, (args.width, args.height))
}

/// One point of the speed-against-error sweep.
struct SweepPoint {
    scene: String,
    spp: u32,
    depth: u32,
    cutoff: f64,
    trace_ms: f64,
    flip_same: f64,
    flip_converged: f64,
    rmse_converged: f64,
    rays: u64,
}

/// Sweeps samples per pixel, depth cap and throughput cut-off on the showcase and three hard
/// cases; for each setting the median GPU trace time and the error against the f64
/// render of the same settings and against a converged f64 reference (64 spp, depth 10, no
/// cut-off); the defaults' standing on the front. Medians of 5 renders (3 for slow settings). Writes a Markdown table, a CSV and a plot (log time against log FLIP, Pareto front).
fn sweep(out_dir: &Path, size: (u32, u32)) -> anyhow::Result<()> {
    std::fs::create_dir_all(out_dir)?;
    let gpu = Renderer::gpu(gpurt::shader::ShaderSource::Embedded);
    let cpu = Renderer::cpu(gpurt::cpu::Offsets::Gpu);
    let none = RenderOptions::default();
    gpu.open()?;
    let mut scenes = vec![("showcase".to_string(), gpurt::scene::showcase().map_err(gpurt::Error::from)?)];
    for name in ["glass_grid", "nested_glass", "hall_of_mirrors"] {
        let path = crate::util::repo().join("scenes/hard").join(format!("{name}.toml"));
        scenes.push((name.to_string(), gpurt::scene::load_file(&path).map_err(gpurt::Error::from)?));
    }
    let mut points = Vec::new();
    for (name, base) in &mut scenes {
        (base.render.width, base.render.height) = size;
        let mut converged = base.clone();
        converged.render.samples = 64;
        converged.render.max_depth = MAX_DEPTH;
        converged.render.cutoff = 0.0;
        let reference = cpu.render(&converged, &none, &mut |_, _| {})?.image;
        for spp in [1, 4, 16, 64] {
            for depth in [1, 2, 4, MAX_DEPTH] {
                for cutoff in [0.0, 1e-3, DEFAULT_CUTOFF, 1e-2] {
                    let mut scene = base.clone();
                    scene.render.samples = spp;
                    scene.render.max_depth = depth;
                    scene.render.cutoff = cutoff;
                    let mut times = Vec::new();
                    let mut image = None;
                    let mut rays = 0;
                    // Five renders, or three where one takes over half a second.
                    while times.len() < 3 || (times.len() < 5 && times[0] < 500.0) {
                        let out = gpu.render(&scene, &none, &mut |_, _| {})?;
                        times.push(out.trace_time.as_secs_f64() * 1e3);
                        rays = out.stats.n_rays;
                        image = Some(out.image);
                    }
                    let image = image.context("no render")?;
                    let same = cpu.render(&scene, &none, &mut |_, _| {})?.image;
                    let a = gpurt::compare::compare(&same, &image).map_err(gpurt::Error::from)?;
                    let b = gpurt::compare::compare(&reference, &image).map_err(gpurt::Error::from)?;
                    let p = SweepPoint {
                        scene: name.clone(),
                        spp,
                        depth,
                        cutoff,
                        trace_ms: median(times),
                        flip_same: a.flip_mean,
                        flip_converged: b.flip_mean,
                        rmse_converged: b.rmse,
                        rays,
                    };
                    eprintln!(
                        "{name} spp {spp} depth {depth} cutoff {}: {:.2} ms, FLIP {:.5}",
                        cutoff_name(cutoff),
                        p.trace_ms,
                        p.flip_converged
                    );
                    points.push(p);
                }
            }
        }
    }
    // Pareto front per scene: no other point is both faster and more accurate. Two settings that
    // trace the same rays to the same errors (a cut-off no ray falls under) are the same work, so
    // their timer noise decides nothing.
    let dominates = |q: &SweepPoint, p: &SweepPoint| {
        q.scene == p.scene
            && q.trace_ms <= p.trace_ms
            && q.flip_converged <= p.flip_converged
            && (q.trace_ms < p.trace_ms || q.flip_converged < p.flip_converged)
            && !(q.rays == p.rays && q.flip_converged == p.flip_converged && q.flip_same == p.flip_same)
    };
    let on_front = |p: &SweepPoint| !points.iter().any(|q| dominates(q, p));
    let mut csv =
        String::from("scene,spp,max_depth,cutoff,trace_ms,rays,flip_vs_same_f64,flip_vs_converged,rmse_vs_converged,pareto\n");
    let mut md = format!(
        "# Speed against error\n\nDevice: {}. Image {}x{}; trace time = median of 5 GPU renders (3 where one takes over 0.5 s; GPU timestamps); error = FLIP mean of the GPU \
         image against (a) the f64 reference with the same settings and (b) a converged f64 reference (64 spp, depth {MAX_DEPTH}, no cut-off). \
         Made by `cargo xtask sweep`. `*` = on the scene's Pareto front (no setting both faster and more accurate).\n\n\
         | scene | spp | depth | cut-off | trace (ms) | rays | FLIP vs same f64 | FLIP vs converged | RMSE vs converged | front |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|:-:|\n",
        gpu.device(),
        size.0,
        size.1
    );
    for p in &points {
        let front = on_front(p);
        csv.push_str(&format!(
            "{},{},{},{},{:.4},{},{:.6},{:.6},{:.6e},{}\n",
            p.scene, p.spp, p.depth, p.cutoff, p.trace_ms, p.rays, p.flip_same, p.flip_converged, p.rmse_converged, front
        ));
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {} | {:.5} | {:.5} | {:.2e} | {} |\n",
            p.scene,
            p.spp,
            p.depth,
            cutoff_name(p.cutoff),
            p.trace_ms,
            p.rays,
            p.flip_same,
            p.flip_converged,
            p.rmse_converged,
            if front { "*" } else { "" }
        ));
    }
    // The defaults' standing: one line per scene, naming what dominates them if anything does.
    md.push_str(&format!("\nDefaults (spp 1, depth {}, cut-off 1/255):\n\n", MAX_DEPTH));
    for p in points.iter().filter(|p| p.spp == 1 && p.depth == MAX_DEPTH && p.cutoff == DEFAULT_CUTOFF) {
        let better: Vec<String> = points
            .iter()
            .filter(|q| dominates(q, p))
            .map(|q| {
                format!(
                    "spp {} depth {} cut-off {} ({:.2} ms, {:.5})",
                    q.spp,
                    q.depth,
                    cutoff_name(q.cutoff),
                    q.trace_ms,
                    q.flip_converged
                )
            })
            .collect();
        md.push_str(&match better.is_empty() {
            true => format!("- {}: on the front ({:.2} ms, FLIP {:.5})\n", p.scene, p.trace_ms, p.flip_converged),
            false => format!("- {}: dominated by {}\n", p.scene, better.join("; ")),
        });
    }
    let decades = |v: &mut dyn Iterator<Item = f64>| {
        let l: Vec<f64> = v.map(f64::log10).collect();
        (l.iter().cloned().fold(f64::INFINITY, f64::min).floor(), l.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil())
    };
    let (tx0, tx1) = decades(&mut points.iter().map(|p| p.trace_ms.max(1e-3)));
    let (fy0, fy1) = decades(&mut points.iter().map(|p| p.flip_converged.max(1e-5)));
    let mut names: Vec<&str> = points.iter().map(|p| p.scene.as_str()).collect();
    names.dedup();
    let colours = ["red", "blue", "green", "amber"];
    md.push_str(&format!(
        "\nPlot `speed_vs_error.png`: x = trace time, 1e{tx0} to 1e{tx1} ms; y = FLIP against the converged reference, 1e{fy0} to \
         1e{fy1}; grey lines at every decade; rings = Pareto front, joined per scene. Colours: {}.\n",
        names.iter().zip(colours).map(|(n, c)| format!("{c} = {n}")).collect::<Vec<_>>().join(", ")
    ));
    std::fs::write(out_dir.join("speed_vs_error.csv"), csv)?;
    std::fs::write(out_dir.join("speed_vs_error.md"), md)?;
    plot(&points, &on_front, &out_dir.join("speed_vs_error.png"))?;
    println!("wrote {}/speed_vs_error.{{md,csv,png}}", out_dir.display());
    Ok(())
}

/// A cut-off as the report prints it: the default by its name.
fn cutoff_name(cutoff: f64) -> String {
    if cutoff == DEFAULT_CUTOFF {
        "1/255".into()
    } else {
        cutoff.to_string()
    }
}

fn put(img: &mut image::RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, image::Rgb(c));
    }
}

fn line(img: &mut image::RgbImage, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
    let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
    for k in 0..=n {
        put(img, a.0 + (b.0 - a.0) * k / n, a.1 + (b.1 - a.1) * k / n, c);
    }
}

/// A log-log scatter plot: x = trace time, y = FLIP against the converged reference; one colour per
/// scene, Pareto-front points ringed and joined. Decade grid lines; the ranges are in the table.
fn plot(points: &[SweepPoint], on_front: &dyn Fn(&SweepPoint) -> bool, path: &Path) -> anyhow::Result<()> {
    let (w, h, m) = (800i64, 600i64, 50i64);
    let mut img = image::RgbImage::from_pixel(w as u32, h as u32, image::Rgb([255, 255, 255]));
    let lx: Vec<f64> = points.iter().map(|p| p.trace_ms.max(1e-3).log10()).collect();
    let ly: Vec<f64> = points.iter().map(|p| p.flip_converged.max(1e-5).log10()).collect();
    let (x0, x1) =
        (lx.iter().cloned().fold(f64::INFINITY, f64::min).floor(), lx.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil());
    let (y0, y1) =
        (ly.iter().cloned().fold(f64::INFINITY, f64::min).floor(), ly.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil());
    let to_px = |x: f64, y: f64| -> (i64, i64) {
        let px = m + ((x - x0) / (x1 - x0).max(1e-9) * (w - 2 * m) as f64) as i64;
        let py = h - m - ((y - y0) / (y1 - y0).max(1e-9) * (h - 2 * m) as f64) as i64;
        (px, py)
    };
    for d in (x0 as i64)..=(x1 as i64) {
        let (x, _) = to_px(d as f64, y0);
        line(&mut img, (x, m), (x, h - m), [220, 220, 220]);
    }
    for d in (y0 as i64)..=(y1 as i64) {
        let (_, y) = to_px(x0, d as f64);
        line(&mut img, (m, y), (w - m, y), [220, 220, 220]);
    }
    line(&mut img, (m, h - m), (w - m, h - m), [0, 0, 0]);
    line(&mut img, (m, m), (m, h - m), [0, 0, 0]);
    let colours = [[200, 40, 40], [40, 120, 200], [40, 160, 60], [180, 120, 20]];
    let mut names: Vec<&str> = points.iter().map(|p| p.scene.as_str()).collect();
    names.dedup();
    for (s, name) in names.iter().enumerate() {
        let c = colours[s % colours.len()];
        let mut front: Vec<(i64, i64)> = Vec::new();
        for (i, p) in points.iter().enumerate().filter(|(_, p)| p.scene == *name) {
            let (x, y) = to_px(lx[i], ly[i]);
            for dy in -2..=2 {
                for dx in -2..=2 {
                    put(&mut img, x + dx, y + dy, c);
                }
            }
            if on_front(p) {
                front.push((x, y));
                for t in 0..24 {
                    let a = t as f64 / 24.0 * std::f64::consts::TAU;
                    put(&mut img, x + (5.0 * a.cos()) as i64, y + (5.0 * a.sin()) as i64, [0, 0, 0]);
                }
            }
        }
        front.sort();
        for pair in front.windows(2) {
            line(&mut img, pair[0], pair[1], c);
        }
    }
    img.save(path).context("writing the plot")?;
    Ok(())
}
