//! `cargo xtask scaling`: what samples cost (trace time per sample count against N × one sample) and what a first render costs (whole command, driver shader cache cold and warm, beside POV-Ray's).

use crate::util::{median, stats_json, which};
use anyhow::Context;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Interleaved rounds of the first-render commands (medians are reported).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    /// Renders per sample count in one process (`--repeat`; the median trace is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Sample counts timed, each against its count × the first's trace.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 4, 16, 64, 256])]
    spp: Vec<u32>,
    /// Folder holding showcase.pov (default: ../shared/bench beside the repository); POV-Ray's
    /// first render is left out when it or `povray` is missing.
    #[arg(long)]
    pov_dir: Option<PathBuf>,
    /// Also write the tables to this Markdown file.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The environment that makes a driver compile from nothing: Mesa's disk cache off, and
/// NVIDIA's (`__GL_SHADER_DISK_CACHE` also governs its Vulkan driver).
const COLD: [(&str, &str); 2] = [("MESA_SHADER_CACHE_DISABLE", "true"), ("__GL_SHADER_DISK_CACHE", "0")];

pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = crate::util::gpurt(&args.common)?;
    let tmp = tempfile::tempdir().context("creating a scratch folder")?;
    let scenes: [(&str, Option<PathBuf>); 2] =
        [("showcase", None), ("meshes (BVH)", Some(crate::util::repo().join("scenes/meshes.toml")))];
    let size = [args.width.to_string(), args.height.to_string()];
    let render = |scene: &Option<PathBuf>, out: &Path| {
        let mut cmd = Command::new(&exe);
        cmd.arg("render");
        if let Some(s) = scene {
            cmd.arg(s);
        }
        cmd.args(["-q", "--width", &size[0], "--height", &size[1], "-o"]).arg(out);
        cmd
    };
    let mut md = String::new();
    let mut device = String::new();

    // Samples: one process per count, its median trace of `--repeat` renders.
    writeln!(
        md,
        "## Samples\n\nTrace time (GPU timestamps where the adapter has them), median of `--repeat {}` in one process, \
         {}×{}; ratio = trace / (N × the {}-spp trace), the target is ≤ 1.1.\n",
        args.repeat, args.width, args.height, args.spp[0]
    )?;
    writeln!(md, "| scene | spp | trace (s) | rays | Mrays/s | ratio |\n|---|---:|---:|---:|---:|---:|")?;
    for (name, scene) in &scenes {
        let mut base = None;
        for &spp in &args.spp {
            let mut cmd = render(scene, &tmp.path().join("samples.exr"));
            cmd.args(["--stats-json", "--spp", &spp.to_string(), "--repeat", &args.repeat.to_string()]);
            let json = stats_json(&mut cmd, &format!("gpurt render {name} --spp {spp}"))?;
            device = json["adapter"].as_str().unwrap_or("?").to_string();
            let trace = json["trace_s"].as_f64().context("no trace_s in the render's stats")?;
            let rays = json["rays"].as_u64().unwrap_or(0);
            let (s0, t0) = *base.get_or_insert((spp, trace));
            let ratio = trace / (f64::from(spp) / f64::from(s0) * t0);
            writeln!(md, "| {name} | {spp} | {trace:.4} | {rays} | {:.1} | {ratio:.2} |", rays as f64 / trace / 1e6)?;
            eprintln!("{name} {spp} spp: trace {trace:.4} s, ratio {ratio:.2}");
        }
    }

    // The first render: whole commands, interleaved rounds so drift falls on all alike.
    let pov_dir = args.pov_dir.clone().unwrap_or_else(|| crate::util::shared().join("bench"));
    let pov = pov_dir.join("showcase.pov").is_file() && which("povray");
    if !pov {
        eprintln!("note: POV-Ray left out (needs `povray` on PATH and {}/showcase.pov)", pov_dir.display());
    }
    let labels = ["gpurt, driver cache cold", "gpurt, driver cache warm", "POV-Ray 3.7 (+WT2)"];
    let mut walls: [Vec<f64>; 3] = Default::default();
    let mut compiles: [Vec<f64>; 2] = Default::default();
    let out = tmp.path().join("first.png");
    // One warm render first, so the "warm" rows find the driver's cache filled.
    stats_json(render(&None, &out).arg("--stats-json"), "gpurt render")?;
    for _ in 0..args.runs {
        for (i, cold) in [true, false].into_iter().enumerate() {
            let mut cmd = render(&None, &out);
            cmd.arg("--stats-json");
            if cold {
                cmd.envs(COLD);
            }
            let start = Instant::now();
            let json = stats_json(&mut cmd, labels[i])?;
            walls[i].push(start.elapsed().as_secs_f64());
            compiles[i].push(json["compile_s"].as_f64().unwrap_or(f64::NAN));
        }
        if pov {
            let mut cmd = Command::new("povray");
            cmd.current_dir(&pov_dir)
                .arg("+Ishowcase.pov")
                .arg(format!("+O{}", tmp.path().join("pov.png").display()))
                .args([format!("+W{}", args.width), format!("+H{}", args.height)])
                .args(["-A", "+WT2", "-D", "-GA", "File_Gamma=1.0"]);
            let start = Instant::now();
            let status = cmd.output().context("running povray")?.status;
            anyhow::ensure!(status.success(), "povray failed");
            walls[2].push(start.elapsed().as_secs_f64());
        }
    }
    writeln!(
        md,
        "\n## The first render\n\nThe showcase at {}×{}, 1 spp, whole command (`gpurt render -q`), medians of {} \
         interleaved rounds; cold = {}.\n",
        args.width,
        args.height,
        args.runs,
        COLD.map(|(k, v)| format!("`{k}={v}`")).join(" and ")
    )?;
    writeln!(md, "| command | whole command (s) | compile (s) |\n|---|---:|---:|")?;
    for (i, label) in labels.iter().enumerate() {
        if walls[i].is_empty() {
            continue;
        }
        let compile = compiles.get(i).map_or(String::new(), |c| format!("{:.3}", median(c.clone())));
        writeln!(md, "| {label} | {:.3} | {compile} |", median(walls[i].clone()))?;
    }
    if pov {
        writeln!(
            md,
            "\nCold first render / POV-Ray's whole command: {:.2}",
            median(walls[0].clone()) / median(walls[2].clone())
        )?;
    }
    let text = format!("# Samples and the first render\n\nMade by `cargo xtask scaling`; gpurt on {device}.\n\n{md}");
    print!("{text}");
    if let Some(path) = &args.out {
        std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
