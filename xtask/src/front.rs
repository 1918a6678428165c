//! `cargo xtask front`: quality per second — every setting's whole-command wall time against its FLIP error, for gpurt (uniform and adaptive sampling) and POV-Ray (no AA, +AM1, +AM2; area lights and focal blur on the effects scenes), with each renderer's converged image as its reference; a table, a CSV and an SVG plot in reports/.

use crate::util::median;
use anyhow::{bail, Context};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Runs of each command (the median wall time is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Samples of gpurt's converged (f64) reference, raised per scene to 4× the top sample count
    /// its sweep reached.
    #[arg(long, default_value_t = 1024)]
    reference_spp: u32,
    /// Folder holding showcase.pov (default: ../shared/bench beside the repository); POV-Ray is
    /// skipped when it or `povray` is missing. The effects scenes' versions are tools/pov/*.pov.
    #[arg(long)]
    pov_dir: Option<PathBuf>,
    /// Where the report goes (default: reports/ in the repository).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Measure nothing: write the report again from the CSV (and the reference notes) of an
    /// earlier run in the output folder, for a change of the report's tables. --width,
    /// --height and --runs must be those of that run.
    #[arg(long)]
    rewrite: bool,
    /// Keep gpurt's f64 references in this folder (`<scene>.ref.exr`) and reuse one whose stamp
    /// says it is this render (scene, size, samples, gpurt version): a reference made on one
    /// machine serves a run on another (`tools/gpu-report`).
    #[arg(long)]
    references: Option<PathBuf>,
    /// The scenes to sweep, of showcase, glass_grid, hall_of_mirrors, soft_shadows and
    /// depth_of_field (default: all five).
    #[arg(long, value_delimiter = ',')]
    scenes: Vec<String>,
    /// A chain of dearer settings stops at the first whose warm-up takes longer than this.
    #[arg(long, default_value_t = 20.0)]
    chain_cap_s: f64,
}

/// One measured setting.
struct Point {
    scene: String,
    renderer: &'static str,
    /// The series it belongs to (its front is drawn per series).
    series: String,
    setting: String,
    wall_s: f64,
    /// The whole command with no shader cache (a fresh container's first render): one run of
    /// each gpurt setting with `MESA_SHADER_CACHE_DISABLE=true GPURT_PIPELINE_CACHE=off`;
    /// POV-Ray has no such cache (its wall time); NaN in a CSV from before the column.
    cold_s: f64,
    /// FLIP mean against the renderer's own converged image, and against gpurt's (same scene).
    flip_own: f64,
    flip_gpurt: f64,
}

/// gpurt's settings swept: uniform counts, and adaptive chains (spp_min, threshold) over spp_max.
const UNIFORM: [u32; 9] = [1, 2, 4, 9, 16, 36, 64, 144, 256];
/// Threshold 0 refines wherever neighbours' 8-bit codes differ at all: on hall_of_mirrors the
/// error left after T 0.01 sits in pixels whose first samples agree within 0.01.
const ADAPTIVE_CHAINS: [(u32, f64); 6] = [(1, 0.3), (1, 0.1), (1, 0.03), (4, 0.1), (4, 0.01), (4, 0.0)];
/// The counts of the uniform sweep from 4 up, so both fronts have points as dense, and beyond
/// (a cheap scene refines few pixels, so its chains reach the counts uniform sampling cannot).
const SPP_MAX: [u32; 8] = [4, 9, 16, 36, 64, 144, 256, 1024];
/// POV-Ray's: no AA, then +AM1/+AM2 at each threshold with +R3.
const POV: [(&str, &str); 7] = [
    ("-A", "no AA"),
    ("+AM1 +A0.3 +R3", "+AM1 +A0.3 +R3"),
    ("+AM1 +A0.1 +R3", "+AM1 +A0.1 +R3"),
    ("+AM1 +A0.0 +R3", "+AM1 +A0.0 +R3"),
    ("+AM2 +A0.3 +R3", "+AM2 +A0.3 +R3"),
    ("+AM2 +A0.1 +R3", "+AM2 +A0.1 +R3"),
    ("+AM2 +A0.0 +R3", "+AM2 +A0.0 +R3"),
];
const POV_CONVERGED: &str = "+AM1 +A0.0 +R8";
/// POV-Ray's settings of tools/pov/soft_shadows.pov: n × n jittered lights per area light (and
/// its `adaptive` 1), without and with antialiasing.
const POV_AREA: [(&str, &str); 8] = [
    ("-A Declare=AREA_N=3", "no AA; area 3×3"),
    ("-A Declare=AREA_N=5", "no AA; area 5×5"),
    ("-A Declare=AREA_N=9 Declare=ADAPTIVE=1", "no AA; area 9×9 adaptive 1"),
    ("-A Declare=AREA_N=9", "no AA; area 9×9"),
    ("+AM2 +A0.1 +R3 Declare=AREA_N=3", "+AM2 +A0.1 +R3; area 3×3"),
    ("+AM2 +A0.1 +R3 Declare=AREA_N=5", "+AM2 +A0.1 +R3; area 5×5"),
    ("+AM2 +A0.0 +R3 Declare=AREA_N=5", "+AM2 +A0.0 +R3; area 5×5"),
    ("+AM2 +A0.0 +R3 Declare=AREA_N=9 Declare=ADAPTIVE=1", "+AM2 +A0.0 +R3; area 9×9 adaptive 1"),
];
const POV_AREA_CONVERGED: &str = "+AM2 +A0.0 +R3 Declare=AREA_N=17";
/// POV-Ray's settings of tools/pov/depth_of_field.pov: its focal blur's samples a pixel (it
/// samples the lens itself; antialiasing off), stopping early at its default confidence, or
/// taking them all (variance 0).
const POV_BLUR: [(&str, &str); 8] = [
    ("-A Declare=BLUR=4", "blur_samples 4"),
    ("-A Declare=BLUR=16", "blur_samples 16"),
    ("-A Declare=BLUR=64", "blur_samples 64"),
    ("-A Declare=BLUR=256", "blur_samples 256"),
    ("-A Declare=BLUR=1024", "blur_samples 1024"),
    ("-A Declare=BLUR=16 Declare=CONFIDENCE=0.9999 Declare=VARIANCE=0", "blur_samples 16; all"),
    ("-A Declare=BLUR=64 Declare=CONFIDENCE=0.9999 Declare=VARIANCE=0", "blur_samples 64; all"),
    ("-A Declare=BLUR=256 Declare=CONFIDENCE=0.9999 Declare=VARIANCE=0", "blur_samples 256; all"),
];
const POV_BLUR_CONVERGED: &str = "-A Declare=BLUR=4096 Declare=CONFIDENCE=0.9999 Declare=VARIANCE=0";

/// A scene's POV-Ray version: the folder and file, the swept settings and the converged one.
struct Peer {
    dir: PathBuf,
    file: &'static str,
    settings: &'static [(&'static str, &'static str)],
    converged: &'static str,
}

/// The POV-Ray version of `scene`, where there is one (the showcase's in `pov_dir`, the
/// effects scenes' in tools/pov) and `povray` is on PATH.
fn peer(scene: &str, pov_dir: &Path) -> Option<Peer> {
    let own = crate::util::repo().join("tools/pov");
    let peer = match scene {
        "showcase" => Peer { dir: pov_dir.to_path_buf(), file: "showcase.pov", settings: &POV, converged: POV_CONVERGED },
        "soft_shadows" => Peer { dir: own, file: "soft_shadows.pov", settings: &POV_AREA, converged: POV_AREA_CONVERGED },
        "depth_of_field" => Peer { dir: own, file: "depth_of_field.pov", settings: &POV_BLUR, converged: POV_BLUR_CONVERGED },
        _ => return None,
    };
    (peer.dir.join(peer.file).is_file() && crate::util::which("povray")).then_some(peer)
}
/// The budgets of the report's table; by default a chain of ever dearer settings stops at one
/// whose warm-up took longer than twice the largest (that one is left out).
const BUDGETS: [f64; 6] = [0.3, 0.5, 1.0, 2.0, 5.0, 10.0];
const SCENES: [&str; 5] = ["showcase", "glass_grid", "hall_of_mirrors", "soft_shadows", "depth_of_field"];
/// The scenes of scenes/ (the others but the showcase are hard cases).
const COMMITTED: [&str; 2] = ["soft_shadows", "depth_of_field"];

fn flip(reference: &gpurt::image_io::Image, path: &Path) -> anyhow::Result<f64> {
    let image = gpurt::image_io::load(path)?;
    Ok(gpurt::compare::compare(reference, &image)?.flip_mean)
}

fn run_ok(cmd: &mut Command, what: &str) -> anyhow::Result<f64> {
    let start = Instant::now();
    let out = cmd.output().with_context(|| format!("running {what}"))?;
    if !out.status.success() {
        bail!("{what} failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(start.elapsed().as_secs_f64())
}

fn povray(peer: &Peer, size: (u32, u32), aa: &str, out: &Path) -> Command {
    let mut cmd = Command::new("povray");
    cmd.current_dir(&peer.dir)
        .arg(format!("+I{}", peer.file))
        .arg(format!("+O{}", out.display()))
        .arg(format!("+W{}", size.0))
        .arg(format!("+H{}", size.1))
        .args(aa.split_whitespace())
        // Two threads as gpurt has, no display, no alpha, 8-bit PNG in sRGB (gpurt's encoding).
        .args(["+WT2", "-D", "-GA", "+FN8", "File_Gamma=srgb"]);
    cmd
}

/// One setting of one renderer, run as a whole command.
struct Setting {
    renderer: &'static str,
    series: String,
    label: String,
    /// Settings of one chain grow dearer in order; the chain stops past CHAIN_CAP_S.
    chain: String,
    /// gpurt's largest samples per pixel (0 for POV-Ray).
    spp: u32,
    cmd: Command,
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = crate::util::gpurt(&args.common)?;
    let out_dir = args.out.clone().unwrap_or_else(|| crate::util::repo().join("reports"));
    std::fs::create_dir_all(&out_dir)?;
    let size = (args.width, args.height);
    if args.rewrite {
        let (points, notes) = read_report(&out_dir)?;
        return write_report(&out_dir, &points, &notes, size, &args, &gpurt_device(&exe)?);
    }
    if let Some(bad) = args.scenes.iter().find(|s| !SCENES.contains(&s.as_str())) {
        bail!("--scenes: no scene `{bad}` (the front sweeps {})", SCENES.join(", "));
    }
    if let Some(dir) = &args.references {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let device = gpurt_device(&exe)?;
    let pov_dir = args.pov_dir.clone().unwrap_or_else(|| crate::util::shared().join("bench"));
    let pov = peer("showcase", &pov_dir).is_some();
    if !pov {
        eprintln!("note: POV-Ray skipped on the showcase (needs `povray` on PATH and {}/showcase.pov)", pov_dir.display());
    }
    let tmp = tempfile::tempdir()?;
    let mut notes = Vec::new();
    let hard = crate::util::repo().join("scenes/hard");
    // With POV-Ray beside it, gpurt renders the showcase with POV-Ray's image maps
    // (`<pov_dir>/textures`, generated apart from gpurt's own): the same scene pixel for pixel,
    // so each renderer's error can be read against the other's reference (FLIP 0.020 between
    // POV-Ray `+AM2 +A0.0 +R3` and gpurt 16 spp at 320×240; with gpurt's own textures 0.16).
    let showcase = if pov {
        let dir = tmp.path().join("showcase-pov");
        std::fs::create_dir_all(&dir)?;
        std::fs::write(dir.join("showcase.toml"), gpurt::scene::SHOWCASE_TOML)?;
        std::os::unix::fs::symlink(pov_dir.join("textures"), dir.join("textures"))?;
        notes.push(format!("showcase: gpurt renders it with POV-Ray's image maps ({}/textures)", pov_dir.display()));
        Some(dir.join("showcase.toml"))
    } else {
        None
    };
    let scenes: Vec<(&str, Option<PathBuf>)> = SCENES
        .into_iter()
        .filter(|s| args.scenes.is_empty() || args.scenes.iter().any(|a| a == s))
        .map(|s| {
            let path = match s {
                "showcase" => showcase.clone(),
                s if COMMITTED.contains(&s) => Some(crate::util::repo().join(format!("scenes/{s}.toml"))),
                s => Some(hard.join(format!("{s}.toml"))),
            };
            (s, path)
        })
        .collect();
    let gpurt_cmd = |scene: &Option<PathBuf>, extra: &[String], out: &Path| {
        let mut cmd = Command::new(&exe);
        cmd.arg("render");
        if let Some(s) = scene {
            cmd.arg(s);
        }
        cmd.args(["-q", "--width", &size.0.to_string(), "--height", &size.1.to_string(), "-o"]).arg(out).args(extra);
        cmd
    };
    let mut points = Vec::new();
    for (name, scene) in &scenes {
        let mut pov_reference = None;
        let mut settings = Vec::new();
        let mut add = |renderer, series: &str, label: String, chain: &str, spp, make: &dyn Fn(&Path) -> Command| {
            let out = tmp.path().join(format!("{name}-{}.png", settings.len()));
            let cmd = make(&out);
            settings.push(Setting { renderer, series: series.into(), label, chain: chain.into(), spp, cmd, out });
        };
        for spp in UNIFORM {
            let extra = vec!["--spp".to_string(), spp.to_string()];
            add("gpurt", "gpurt uniform", format!("{spp} spp"), "uniform", spp, &|out| gpurt_cmd(scene, &extra, out));
        }
        for (min, t) in ADAPTIVE_CHAINS {
            for n in SPP_MAX.into_iter().filter(|&n| n > min) {
                let extra: Vec<String> = [
                    "--aa",
                    "adaptive",
                    "--aa-threshold",
                    &t.to_string(),
                    "--spp-max",
                    &n.to_string(),
                    "--spp-min",
                    &min.to_string(),
                ]
                .iter()
                .map(|s| s.to_string())
                .collect();
                let label = format!("adaptive min {min} T {t} max {n}");
                add("gpurt", "gpurt adaptive", label, &format!("{min} {t}"), n, &|out| gpurt_cmd(scene, &extra, out));
            }
        }
        if let Some(peer) = peer(name, &pov_dir) {
            let converged = tmp.path().join(format!("{name}-pov-converged.png"));
            let start = Instant::now();
            let status = povray(&peer, size, peer.converged, &converged).output()?.status;
            anyhow::ensure!(status.success(), "{name}: POV-Ray's converged render failed");
            let took = start.elapsed().as_secs_f64();
            notes.push(format!("{name}: POV-Ray's reference is `{}` ({took:.0} s)", peer.converged));
            pov_reference = Some(gpurt::image_io::load(&converged)?);
            for (flags, setting) in peer.settings {
                let series = if flags.contains("AM2") { "POV-Ray +AM2" } else { "POV-Ray +AM1" };
                let series = if flags.starts_with("-A") && *name != "showcase" { "POV-Ray no AA" } else { series };
                add("POV-Ray", series, setting.to_string(), flags, 0, &|out| povray(&peer, size, flags, out));
            }
        }
        // A warm-up round (which also makes each setting's image; renders are deterministic),
        // then the timed rounds, every setting once per round, so drift of the machine's speed
        // over the run falls on all settings alike.
        let mut stopped = std::collections::HashSet::new();
        let mut kept = Vec::new();
        for (i, s) in settings.iter_mut().enumerate() {
            if stopped.contains(&s.chain) {
                continue;
            }
            let t = run_ok(&mut s.cmd, &format!("{} {name} {}", s.renderer, s.label))?;
            if t > args.chain_cap_s {
                eprintln!("{name} {} {}: {t:.1} s, past the cap: its chain stops", s.renderer, s.label);
                stopped.insert(s.chain.clone());
            } else {
                kept.push(i);
            }
        }
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); settings.len()];
        for _ in 0..args.runs {
            for &i in &kept {
                let s = &mut settings[i];
                times[i].push(run_ok(&mut s.cmd, &format!("{} {name} {}", s.renderer, s.label))?);
            }
        }
        // Once cold: what the first render in a fresh container waits.
        let mut cold = vec![f64::NAN; settings.len()];
        for &i in &kept {
            let s = &mut settings[i];
            if s.renderer == "gpurt" {
                s.cmd.env("MESA_SHADER_CACHE_DISABLE", "true").env("GPURT_PIPELINE_CACHE", "off");
                cold[i] = run_ok(&mut s.cmd, &format!("{} {name} {} cold", s.renderer, s.label))?;
            }
        }
        // The reference last, at 4× the top sample count reached (and at least --reference-spp),
        // with the default cut-off as every swept setting has: it converges the sampling.
        let top = kept.iter().map(|&i| settings[i].spp).max().unwrap_or(1);
        let reference_spp = args.reference_spp.max(4 * top);
        let reference_path = args.references.as_deref().unwrap_or(tmp.path()).join(format!("{name}.ref.exr"));
        let start = Instant::now();
        let extra = ["--cpu", "--spp", &reference_spp.to_string(), "--skip-existing", "--progress", "jsonl"].map(String::from);
        let made = gpurt_cmd(scene, &extra, &reference_path).output()?;
        anyhow::ensure!(made.status.success(), "{name}: the reference render failed: {}", String::from_utf8_lossy(&made.stderr));
        let reused = String::from_utf8_lossy(&made.stdout).contains(r#""event":"skipped""#);
        notes.push(format!(
            "{name}: gpurt's reference is the f64 CPU renderer at {reference_spp} spp, default cut-off ({})",
            if reused {
                format!("kept from an earlier run in {}", reference_path.display())
            } else {
                format!("{:.0} s", start.elapsed().as_secs_f64())
            }
        ));
        let reference = gpurt::image_io::load(&reference_path)?;
        for &i in &kept {
            let s = &settings[i];
            let wall_s = median(std::mem::take(&mut times[i]));
            let cold_s = if cold[i].is_nan() { wall_s } else { cold[i] };
            let theirs = flip(&reference, &s.out)?;
            let own = match (&pov_reference, s.renderer) {
                (Some(r), "POV-Ray") => flip(r, &s.out)?,
                _ => theirs,
            };
            eprintln!("{name} {} {}: {wall_s:.3} s, FLIP {own:.5} (against gpurt's reference {theirs:.5})", s.renderer, s.label);
            points.push(Point {
                scene: name.to_string(),
                renderer: s.renderer,
                series: s.series.clone(),
                setting: s.label.clone(),
                wall_s,
                cold_s,
                flip_own: own,
                flip_gpurt: theirs,
            });
        }
        // After every scene, so a run stopped by a time limit keeps the scenes it finished.
        write_report(&out_dir, &points, &notes, size, &args, &device)?;
    }
    Ok(())
}

/// The points of an earlier report's CSV, and the reference notes of its Markdown.
fn read_report(dir: &Path) -> anyhow::Result<(Vec<Point>, Vec<String>)> {
    let csv = std::fs::read_to_string(dir.join("quality_per_second.csv"))?;
    let mut points = Vec::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (cold_s, f) = match f[..] {
            [a, b, c, d, e, cold, g, h] => (cold.parse()?, vec![a, b, c, d, e, g, h]),
            _ => (f64::NAN, f),
        };
        let [scene, renderer, series, setting, wall_s, own, theirs] = f[..] else { bail!("bad CSV line: {line}") };
        points.push(Point {
            scene: scene.into(),
            renderer: if renderer == "POV-Ray" { "POV-Ray" } else { "gpurt" },
            series: series.into(),
            setting: setting.into(),
            wall_s: wall_s.parse()?,
            cold_s,
            flip_own: own.parse()?,
            flip_gpurt: theirs.parse()?,
        });
    }
    let md = std::fs::read_to_string(dir.join("quality_per_second.md"))?;
    let notes = md.lines().take_while(|l| !l.starts_with("## ")).filter_map(|l| l.strip_prefix("- ")).map(String::from).collect();
    Ok((points, notes))
}

fn gpurt_device(exe: &Path) -> anyhow::Result<String> {
    let json = crate::util::stats_json(
        Command::new(exe)
            .args(["render", "--width", "8", "--height", "8", "-q", "--stats-json", "-o"])
            .arg(std::env::temp_dir().join("gpurt-front-device.png")),
        "gpurt render",
    )?;
    Ok(json["adapter"].as_str().unwrap_or("?").to_string())
}

/// The points `pick` selects that no other selected point beats on both time and error, by time.
fn front(points: &[Point], pick: impl Fn(&Point) -> bool) -> Vec<&Point> {
    let mine: Vec<&Point> = points.iter().filter(|p| pick(p)).collect();
    let mut f: Vec<&Point> = mine
        .iter()
        .filter(|p| {
            !mine
                .iter()
                .any(|q| q.wall_s <= p.wall_s && q.flip_own <= p.flip_own && (q.wall_s < p.wall_s || q.flip_own < p.flip_own))
        })
        .copied()
        .collect();
    f.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    f
}

/// The lowest error a renderer's front reaches within `budget` seconds.
fn best_within(front: &[&Point], budget: f64) -> Option<f64> {
    front.iter().filter(|p| p.wall_s <= budget).map(|p| p.flip_own).min_by(f64::total_cmp)
}

/// A front's error at exactly `budget` seconds, on the straight line (log-log, as plotted)
/// between the front's points on either side; None outside the front's time range. Read beside
/// `best_within`, it keeps the spacing of the swept settings out of the comparison.
fn along(front: &[&Point], budget: f64) -> Option<f64> {
    let after = front.iter().position(|p| p.wall_s >= budget)?;
    let b = front[after];
    if after == 0 {
        return (b.wall_s == budget).then_some(b.flip_own);
    }
    let a = front[after - 1];
    let f = (budget / a.wall_s).ln() / (b.wall_s / a.wall_s).ln();
    Some((a.flip_own.ln() + f * (b.flip_own / a.flip_own).ln()).exp())
}

fn write_report(
    out_dir: &Path,
    points: &[Point],
    notes: &[String],
    size: (u32, u32),
    args: &Args,
    device: &str,
) -> anyhow::Result<()> {
    let (runs, cap) = (args.runs, args.chain_cap_s);
    let mut csv = String::from("scene,renderer,series,setting,wall_s,cold_s,flip_own_reference,flip_gpurt_reference\n");
    for p in points {
        writeln!(
            csv,
            "{},{},{},{},{:.4},{:.4},{:.6},{:.6}",
            // The CSV is not quoted: a comma in a label would shift its fields.
            p.scene,
            p.renderer,
            p.series.replace(',', ";"),
            p.setting.replace(',', ";"),
            p.wall_s,
            p.cold_s,
            p.flip_own,
            p.flip_gpurt
        )?;
    }
    let mut md = format!(
        "# Quality per second\n\nMade by `cargo xtask front`: {}×{}, whole-command wall time (median of {runs} runs after a \
         warm-up, every setting once per round; the driver's shader cache warm; a chain of dearer settings stops at one \
         over {cap} s); cold = one run with no shader cache (`MESA_SHADER_CACHE_DISABLE=true \
         GPURT_PIPELINE_CACHE=off`, a fresh container's first render; POV-Ray has none: its wall time); error = \
         FLIP mean against each renderer's own converged image; for POV-Ray also against gpurt's (the same \
         scene). gpurt on {device}.\n\n",
        size.0, size.1
    );
    for n in notes {
        writeln!(md, "- {n}")?;
    }
    let scenes: Vec<&str> = {
        let mut s: Vec<&str> = points.iter().map(|p| p.scene.as_str()).collect();
        s.dedup();
        s
    };
    for scene in &scenes {
        writeln!(
            md,
            "\n## {scene}\n\n| renderer | setting | wall (s) | cold (s) | FLIP (own reference) | FLIP (gpurt's reference) | front |\n|---|---|---:|---:|---:|---:|:-:|"
        )?;
        // A renderer's front: "no AA" and every adaptive and uniform setting compete.
        let fronts: Vec<Vec<&Point>> =
            ["gpurt", "POV-Ray"].iter().map(|r| front(points, |p| p.scene == *scene && p.renderer == *r)).collect();
        for p in points.iter().filter(|p| p.scene == *scene) {
            let on = fronts.iter().any(|f| f.iter().any(|q| std::ptr::eq(*q, p)));
            writeln!(
                md,
                "| {} | {} | {:.3} | {} | {:.5} | {:.5} | {} |",
                p.renderer,
                p.setting,
                p.wall_s,
                if p.cold_s.is_nan() { "—".to_string() } else { format!("{:.3}", p.cold_s) },
                p.flip_own,
                p.flip_gpurt,
                if on { "*" } else { "" }
            )?;
        }
        let series = |name: &str| front(points, |p| p.scene == *scene && p.series == name);
        let (uni_front, ada_front) = (series("gpurt uniform"), series("gpurt adaptive"));
        let pov_front = &fronts[1];
        // POV-Ray's front by its error against gpurt's reference (the same scene, one yardstick).
        let pov_by_ours: Vec<Point> = points
            .iter()
            .filter(|p| p.scene == *scene && p.renderer == "POV-Ray")
            .map(|p| Point {
                flip_own: p.flip_gpurt,
                series: p.series.clone(),
                scene: p.scene.clone(),
                setting: p.setting.clone(),
                ..*p
            })
            .collect();
        let pov_ours_front = front(&pov_by_ours, |_| true);
        let cell = |v: Option<f64>| v.map_or("—".to_string(), |f| format!("{f:.5}"));
        type Reading = fn(&[&Point], f64) -> Option<f64>;
        let readings: [(&str, Reading); 2] = [
            ("Lowest error within a wall-time budget (each renderer's front):", best_within),
            (
                "Each front's error at the budget itself, on its line between the settings either side (log-log, as \
                 plotted; — outside its range):",
                along,
            ),
        ];
        for (heading, read) in readings {
            writeln!(
                md,
                "\n{heading}\n\n| budget (s) | gpurt uniform | gpurt adaptive | POV-Ray | POV-Ray (gpurt's reference) | gpurt's best / POV-Ray's (own, gpurt's reference) |\n|---:|---:|---:|---:|---:|---:|"
            )?;
            for budget in BUDGETS {
                let [u, a, p, q] = [&uni_front, &ada_front, pov_front, &pov_ours_front].map(|f| read(f, budget));
                let best = [u, a].into_iter().flatten().min_by(f64::total_cmp);
                let ratio = |pov: Option<f64>| match (best, pov) {
                    (Some(g), Some(p)) => format!("{:.2}", g / p),
                    _ => "—".to_string(),
                };
                let (own, ours) = (ratio(p), ratio(q));
                let [u, a, p, q] = [u, a, p, q].map(cell);
                writeln!(md, "| {budget} | {u} | {a} | {p} | {q} | {own}, {ours} |")?;
            }
        }
    }
    md.push_str("\nPlot: `quality_per_second.svg` (log-log; one panel per scene; fronts joined).\n");
    std::fs::write(out_dir.join("quality_per_second.csv"), csv)?;
    std::fs::write(out_dir.join("quality_per_second.md"), md)?;
    std::fs::write(out_dir.join("quality_per_second.svg"), crate::svg::plot(points_for_plot(points), &scenes))?;
    println!("wrote {}/quality_per_second.{{md,csv,svg}}", out_dir.display());
    Ok(())
}

fn points_for_plot(points: &[Point]) -> Vec<crate::svg::Mark> {
    points
        .iter()
        .map(|p| crate::svg::Mark { panel: p.scene.clone(), series: p.series.clone(), x: p.wall_s, y: p.flip_own })
        .collect()
}
