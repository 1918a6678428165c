//! `cargo xtask bench`: the showcase's whole-command and trace times (medians of interleaved runs), side by side with POV-Ray on the same scene.

use crate::util::{median, stats_json, which};
use anyhow::{bail, Context};
use gpurt::scene::MAX_DEPTH;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Runs of each command (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    /// Scene to time (default: the embedded showcase; POV-Ray then has no twin and is skipped).
    scene: Option<PathBuf>,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Folder holding showcase.pov for the POV-Ray side (default: ../shared/bench beside the
    /// repository; skipped when missing or when povray is not installed).
    #[arg(long)]
    pov_dir: Option<PathBuf>,
    /// Skip POV-Ray.
    #[arg(long)]
    no_povray: bool,
}

struct Sample {
    wall_s: f64,
    trace_s: f64,
}

fn run_gpurt(exe: &Path, args: &Args, cutoff: &str, out: &Path) -> anyhow::Result<(Sample, String, u64)> {
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(scene) = &args.scene {
        cmd.arg(scene);
    }
    cmd.args(["--quiet", "--stats-json", "--spp", "1", "--max-depth", &MAX_DEPTH.to_string(), "--cutoff", cutoff, "--width"])
        .arg(args.width.to_string())
        .arg("--height")
        .arg(args.height.to_string())
        .arg("-o")
        .arg(out);
    let start = Instant::now();
    let json = stats_json(&mut cmd, "gpurt render")?;
    let wall_s = start.elapsed().as_secs_f64();
    let trace_s = json["trace_s"].as_f64().context("no trace_s in the render's stats")?;
    let rays = json["rays"].as_u64().unwrap_or(0);
    let adapter =
        format!("{} (trace timed by {})", json["adapter"].as_str().unwrap_or("?"), json["trace_timer"].as_str().unwrap_or("?"));
    Ok((Sample { wall_s, trace_s }, adapter, rays))
}

fn run_povray(pov_dir: &Path, args: &Args, adc0: bool, out: &Path) -> anyhow::Result<Sample> {
    let mut cmd = Command::new("povray");
    cmd.current_dir(pov_dir)
        .arg("+Ishowcase.pov")
        .arg(format!("+O{}", out.display()))
        .arg(format!("+W{}", args.width))
        .arg(format!("+H{}", args.height))
        // The shared command line, with only the statistics stream left on (it carries the trace time).
        .args(["-A", "+WT2", "-D", "-GD", "-GW", "-GR", "+GS", "-V", "File_Gamma=1.0"]);
    if adc0 {
        // showcase.pov's switch for adc_bailout 0 (trace every ray to the depth cap).
        cmd.arg("Declare=ADC0=1");
    }
    let start = Instant::now();
    let output = cmd.output().context("running povray")?;
    let wall_s = start.elapsed().as_secs_f64();
    if !output.status.success() {
        bail!("povray failed: {}", String::from_utf8_lossy(&output.stderr));
    }
    let text = format!("{}{}", String::from_utf8_lossy(&output.stderr), String::from_utf8_lossy(&output.stdout));
    let trace_s = text
        .lines()
        .find(|l| l.trim_start().starts_with("Trace Time:"))
        .and_then(|l| l.split('(').nth(1))
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .context("POV-Ray printed no trace time")?;
    Ok(Sample { wall_s, trace_s })
}

/// The two like-for-like pairings: every ray to depth 10, and POV-Ray's default adc_bailout.
const MODES: [(&str, &str, bool); 2] =
    [("exact (cut-off 0 / adc_bailout 0)", "0", true), ("cut-off 1/255 (POV-Ray's default adc_bailout)", "1/255", false)];

pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = crate::util::gpurt(&args.common)?;
    let pov_dir = args.pov_dir.clone().unwrap_or_else(|| crate::util::shared().join("bench"));
    let tmp = tempfile::tempdir().context("creating a scratch folder")?;
    let pov = !args.no_povray && args.scene.is_none() && pov_dir.join("showcase.pov").is_file() && which("povray");
    if !args.no_povray && !pov {
        eprintln!("note: POV-Ray side skipped (needs `povray` on PATH and {}/showcase.pov)", pov_dir.display());
    }
    let mut ours: Vec<Vec<Sample>> = vec![Vec::new(), Vec::new()];
    let mut theirs: Vec<Vec<Sample>> = vec![Vec::new(), Vec::new()];
    let mut rays = [0u64; 2];
    let mut adapter = String::new();
    // Warm-up of everything (file cache, the driver's shader cache), then interleaved rounds so
    // load noise hits all commands alike.
    for round in 0..=args.runs {
        for (m, (_, cutoff, adc0)) in MODES.iter().enumerate() {
            let (s, a, r) = run_gpurt(&exe, &args, cutoff, &tmp.path().join(format!("gpurt{m}.png")))?;
            let p = if pov { Some(run_povray(&pov_dir, &args, *adc0, &tmp.path().join(format!("pov{m}.png")))?) } else { None };
            if round > 0 {
                ours[m].push(s);
                theirs[m].extend(p);
                rays[m] = r;
                adapter = a;
            }
        }
    }
    let med = |v: &[Sample], f: fn(&Sample) -> f64| median(v.iter().map(f).collect());
    let scene = args.scene.as_ref().map_or("showcase (embedded)".into(), |p| p.display().to_string());
    println!(
        "scene: {scene}, {}x{}, 1 spp, depth {MAX_DEPTH}; {} interleaved runs of each command, medians",
        args.width, args.height, args.runs
    );
    println!("device: {adapter}");
    println!();
    println!("| mode | renderer | whole command (s) | trace (s) | rays | Mrays/s |");
    println!("|---|---|---:|---:|---:|---:|");
    for (m, (mode, _, _)) in MODES.iter().enumerate() {
        let (g_wall, g_trace) = (med(&ours[m], |s| s.wall_s), med(&ours[m], |s| s.trace_s));
        println!("| {mode} | gpurt | {g_wall:.3} | {g_trace:.3} | {} | {:.1} |", rays[m], rays[m] as f64 / g_trace / 1e6);
        if pov {
            let (p_wall, p_trace) = (med(&theirs[m], |s| s.wall_s), med(&theirs[m], |s| s.trace_s));
            println!("| {mode} | POV-Ray 3.7 (+WT2) | {p_wall:.3} | {p_trace:.3} | | |");
        }
    }
    if pov {
        println!();
        println!("| mode | whole command gpurt/POV-Ray (target <= 0.5) | trace gpurt/POV-Ray (target <= 1) |");
        println!("|---|---:|---:|");
        for (m, (mode, _, _)) in MODES.iter().enumerate() {
            let wall = med(&ours[m], |s| s.wall_s) / med(&theirs[m], |s| s.wall_s);
            let trace = med(&ours[m], |s| s.trace_s) / med(&theirs[m], |s| s.trace_s);
            println!("| {mode} | {wall:.2} | {trace:.2} |");
        }
    }
    Ok(())
}
