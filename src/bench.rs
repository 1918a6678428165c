//! `gpurt bench`: the showcase's whole-command and trace times (medians), side by side with POV-Ray.

use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Runs of each command (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    /// Scene to time (default: the embedded showcase).
    scene: Option<PathBuf>,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Folder holding showcase.pov for the POV-Ray side (skipped when missing or when povray is not installed).
    #[arg(long, default_value = "../shared/bench")]
    pov_dir: PathBuf,
    /// Skip POV-Ray.
    #[arg(long)]
    no_povray: bool,
}

struct Sample {
    wall_s: f64,
    trace_s: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn json_field<'a>(json: &'a str, key: &str) -> Option<&'a str> {
    let at = json.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = &json[at..];
    let rest = rest.strip_prefix('"').unwrap_or(rest);
    let end = rest.find(['"', ',', '}']).unwrap_or(rest.len());
    Some(&rest[..end])
}

fn run_gpurt(args: &BenchArgs, out: &Path) -> anyhow::Result<(Sample, String, u64)> {
    let exe = std::env::current_exe().context("locating the gpurt binary")?;
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(scene) = &args.scene {
        cmd.arg(scene);
    }
    cmd.args(["--quiet", "--stats-json", "--spp", "1", "--max-depth", "10", "--width"])
        .arg(args.width.to_string())
        .arg("--height")
        .arg(args.height.to_string())
        .arg("-o")
        .arg(out);
    let start = Instant::now();
    let output = cmd.output().context("running gpurt render")?;
    let wall_s = start.elapsed().as_secs_f64();
    if !output.status.success() {
        bail!("gpurt render failed: {}", String::from_utf8_lossy(&output.stderr));
    }
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    let trace_s = json_field(&stdout, "trace_s").and_then(|s| s.parse().ok()).context("no trace_s in render output")?;
    let rays = json_field(&stdout, "rays").and_then(|s| s.parse().ok()).unwrap_or(0);
    let adapter = format!(
        "{} (trace timed by {})",
        json_field(&stdout, "adapter").unwrap_or("?"),
        json_field(&stdout, "trace_timer").unwrap_or("?")
    );
    Ok((Sample { wall_s, trace_s }, adapter, rays))
}

fn run_povray(args: &BenchArgs, out: &Path) -> anyhow::Result<Sample> {
    let mut cmd = Command::new("povray");
    cmd.current_dir(&args.pov_dir)
        .arg("+Ishowcase.pov")
        .arg(format!("+O{}", out.display()))
        .arg(format!("+W{}", args.width))
        .arg(format!("+H{}", args.height))
        .args(["-A", "+WT2", "-D", "-GA", "File_Gamma=1.0"]);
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

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir().context("creating a scratch folder")?;
    let pov = !args.no_povray && args.scene.is_none() && args.pov_dir.join("showcase.pov").is_file() && which("povray");
    if !args.no_povray && !pov {
        eprintln!("note: POV-Ray side skipped (needs `povray` on PATH and {}/showcase.pov)", args.pov_dir.display());
    }
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let mut adapter = String::new();
    let mut rays = 0;
    // Warm-up of both (file cache, shader caches), then interleaved runs so load noise hits both alike.
    run_gpurt(&args, &tmp.path().join("warm.png"))?;
    if pov {
        run_povray(&args, &tmp.path().join("warm_pov.png"))?;
    }
    for i in 0..args.runs {
        let (s, a, r) = run_gpurt(&args, &tmp.path().join(format!("gpurt{i}.png")))?;
        ours.push(s);
        adapter = a;
        rays = r;
        if pov {
            theirs.push(run_povray(&args, &tmp.path().join(format!("pov{i}.png")))?);
        }
    }
    let med = |v: &[Sample], f: fn(&Sample) -> f64| median(v.iter().map(f).collect());
    let (g_wall, g_trace) = (med(&ours, |s| s.wall_s), med(&ours, |s| s.trace_s));
    println!(
        "scene: {}  {}x{}, 1 spp, depth 10, {} runs each (medians)",
        args.scene.as_ref().map_or("showcase (embedded)".into(), |p| p.display().to_string()),
        args.width,
        args.height,
        args.runs
    );
    println!("device: {adapter}");
    println!();
    println!("| renderer | whole command (s) | trace (s) | rays | Mrays/s (trace) |");
    println!("|---|---:|---:|---:|---:|");
    println!("| gpurt | {g_wall:.3} | {g_trace:.3} | {rays} | {:.1} |", rays as f64 / g_trace / 1e6);
    if pov {
        let (p_wall, p_trace) = (med(&theirs, |s| s.wall_s), med(&theirs, |s| s.trace_s));
        println!("| POV-Ray 3.7 (+WT2) | {p_wall:.3} | {p_trace:.3} | | |");
        println!();
        println!("whole command: gpurt / POV-Ray = {:.2} (target <= 0.5)", g_wall / p_wall);
        println!("trace:         gpurt / POV-Ray = {:.2} (target <= 1.0)", g_trace / p_trace);
    }
    Ok(())
}

fn which(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}
