//! `cargo xtask accel`: the driver's acceleration structure (`--accel hardware`) against gpurt's BVH: rays per second, build and compile times, side by side.

use crate::util::{median, stats_json};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Interleaved rounds (each case on both paths per round; medians reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    rounds: u32,
    /// Traces per render in one process (`gpurt render --repeat`): the steady state.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Icosphere subdivision levels to time (20·4^L triangles; 3..=8 is 1.3k to 1.3M).
    #[arg(long, value_delimiter = ',', default_value = "3,5,7,8")]
    levels: Vec<u32>,
    /// Folder of real OBJ models (default: ../shared/models beside the repository; skipped when missing).
    #[arg(long)]
    models: Option<PathBuf>,
}

/// One scene to time: its name, its file (None: the built-in showcase).
struct Case {
    name: String,
    scene: Option<PathBuf>,
}

/// The medians of one case on one path.
#[derive(Default)]
struct Timing {
    trace_ms: Vec<f64>,
    build_ms: Vec<f64>,
    rays: f64,
}

/// The cases: the showcase, the committed mesh scene, lit and bare icospheres and the shared
/// models (lit: camera and shadow rays; bare: camera rays' closest hits only).
fn cases(args: &Args, dir: &Path) -> anyhow::Result<Vec<Case>> {
    let repo = crate::util::repo();
    let mut cases = vec![
        Case { name: "showcase".into(), scene: None },
        Case { name: "meshes.toml".into(), scene: Some(repo.join("scenes/meshes.toml")) },
    ];
    let mut meshes: Vec<(String, PathBuf, f64)> = Vec::new();
    for &level in &args.levels {
        let path = dir.join(format!("ico{level}.obj"));
        std::fs::write(&path, crate::meshes::icosphere_obj(level))?;
        meshes.push((format!("icosphere {} tris", 20 * 4u64.pow(level)), path, 1.0));
    }
    let shared = args.models.clone().unwrap_or_else(|| crate::util::shared().join("models"));
    for (name, scale) in [("stanford-bunny.obj", 12.0), ("armadillo.obj", 0.015)] {
        if shared.join(name).is_file() {
            meshes.push((name.to_string(), shared.join(name).canonicalize()?, scale));
        }
    }
    if !shared.is_dir() {
        eprintln!("note: {} not found: only the generated icospheres are timed", shared.display());
    }
    for (name, path, scale) in meshes {
        for (kind, light) in [("lit", "[[lights]]\nposition = [-3.0, 4.0, -4.0]\n"), ("bare", "")] {
            let scene = dir.join(format!("{}-{kind}.toml", cases.len()));
            std::fs::write(
                &scene,
                format!(
                    "[camera]\nposition = [0.0, 0.6, -3.2]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n{light}\
                     [materials.m]\ntype = \"phong\"\ncolor = [0.8, 0.7, 0.6]\n[[meshes]]\nfile = {:?}\nmaterial = \"m\"\nscale = {scale}\n",
                    path.display().to_string()
                ),
            )?;
            cases.push(Case { name: format!("{name}, {kind}"), scene: Some(scene) });
        }
    }
    Ok(cases)
}

fn render(exe: &Path, args: &Args, case: &Case, accel: &str, out: &Path, cold: bool) -> anyhow::Result<serde_json::Value> {
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(s) = &case.scene {
        cmd.arg(s);
    }
    let (w, h, repeat) = (args.width.to_string(), args.height.to_string(), args.repeat.to_string());
    cmd.args(["--quiet", "--stats-json", "--accel", accel, "--width", &w, "--height", &h, "--repeat", &repeat, "-o"]).arg(out);
    if cold {
        cmd.env("MESA_SHADER_CACHE_DISABLE", "true").env("GPURT_PIPELINE_CACHE", "off");
    }
    stats_json(&mut cmd, &format!("{} --accel {accel}", case.name))
}

/// Every case on both paths, interleaved per round, and the cold compile of the showcase's and
/// the mesh scene's variants; prints the tables.
pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = tempfile::tempdir().context("creating a scratch folder")?;
    let exe = crate::util::gpurt(&args.common)?;
    let info = Command::new(&exe).arg("info").output().context("running gpurt info")?;
    let info = String::from_utf8_lossy(&info.stdout).into_owned();
    if !info.contains("ray queries: yes") {
        println!("the adapter has no ray queries: nothing to compare\n{info}");
        return Ok(());
    }
    let cases = cases(&args, dir.path())?;
    let out = dir.path().join("out.png");
    let mut timings: Vec<[Timing; 2]> = cases.iter().map(|_| Default::default()).collect();
    let mut compile: Vec<[Vec<f64>; 2]> = vec![Default::default(); 2];
    for _ in 0..args.rounds {
        for (case, t) in cases.iter().zip(&mut timings) {
            for (i, accel) in ["software", "hardware"].into_iter().enumerate() {
                let json = render(&exe, &args, case, accel, &out, false)?;
                let num = |k: &str| json[k].as_f64().unwrap_or(f64::NAN);
                t[i].trace_ms.push(num("trace_s") * 1e3);
                t[i].build_ms.push(if i == 0 { num("bvh_build_s") } else { num("accel_build_s") } * 1e3);
                t[i].rays = num("rays");
            }
        }
        for (case, c) in cases.iter().take(2).zip(&mut compile) {
            for (i, accel) in ["software", "hardware"].into_iter().enumerate() {
                c[i].push(render(&exe, &args, case, accel, &out, true)?["compile_s"].as_f64().unwrap_or(f64::NAN));
            }
        }
    }
    let adapter = info.lines().find(|l| l.starts_with("chosen:")).unwrap_or("chosen: ?");
    println!("--accel software (gpurt's BVH) against hardware (the driver's, ray queries), {adapter}");
    println!(
        "{}x{}, 1 spp, trace = median over {} rounds of `--repeat {}` medians (GPU timestamps where the adapter has them)",
        args.width, args.height, args.rounds, args.repeat
    );
    println!();
    println!("| scene | rays | software trace (ms) | Mrays/s | hardware trace (ms) | Mrays/s | hardware ÷ software | BVH build (ms, host) | driver build (ms) |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (case, [sw, hw]) in cases.iter().zip(timings) {
        let (s, h) = (median(sw.trace_ms.clone()), median(hw.trace_ms.clone()));
        println!(
            "| {} | {} | {s:.1} | {:.2} | {h:.1} | {:.2} | {:.2} | {:.1} | {:.1} |",
            case.name,
            sw.rays,
            sw.rays / s / 1e3,
            hw.rays / h / 1e3,
            h / s,
            median(sw.build_ms),
            median(hw.build_ms)
        );
    }
    println!();
    println!("| cold compile (`MESA_SHADER_CACHE_DISABLE=true GPURT_PIPELINE_CACHE=off`) | software (s) | hardware (s) |");
    println!("|---|---:|---:|");
    for (case, [s, h]) in cases.iter().zip(compile) {
        println!("| {} | {:.2} | {:.2} |", case.name, median(s), median(h));
    }
    Ok(())
}
