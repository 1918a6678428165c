//! `cargo xtask instances`: one mesh placed 1 to 10,000 times (over 100 M placed triangles) as instances, and at small counts the same placements as separate meshes: load, build, memory and trace against the placed count.

use crate::util::{median, stats_json};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Renders of each case (the median is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 360)]
    height: u32,
    /// Instance counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,16,100,1000,10000")]
    counts: Vec<u32>,
    /// Counts up to this also render as that many separate [[meshes]] entries (every triangle
    /// stored once per placement), for the comparison (lavapipe's 128 MiB storage binding holds
    /// about 40 bunnies' triangles).
    #[arg(long, default_value_t = 16)]
    flat_max: u32,
    /// Folder of real OBJ models (default: ../shared/models; the bunny there, else an icosphere).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Keep the scenes and each case's image in this folder (to look at), not a scratch one.
    #[arg(long)]
    keep: Option<PathBuf>,
}

/// The grid of `n` placements: (x, z, turn about y in degrees, scale), deterministic.
fn placements(n: u32) -> Vec<(f64, f64, f64, f64)> {
    let side = (n as f64).sqrt().ceil() as u32;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|i| {
            let (gx, gz) = ((i % side) as f64, (i / side) as f64);
            let half = (side as f64 - 1.0) / 2.0;
            (
                2.0 * (gx - half) + 0.6 * (next() - 0.5),
                2.0 * (gz - half) + 0.6 * (next() - 0.5),
                360.0 * next(),
                0.7 + 0.6 * next(),
            )
        })
        .collect()
}

/// The scene of `n` placements of `mesh` (scaled by `base` to about a unit's height), as
/// instances or (`flat`) as separate mesh entries; the camera frames the grid from a corner.
fn scene_text(mesh: &Path, base: f64, n: u32, flat: bool) -> String {
    let side = (n as f64).sqrt().ceil();
    let reach = side.max(2.0);
    let mut text = format!(
        "[camera]\nposition = [{:.3}, {:.3}, {:.3}]\nlook_at = [0.0, 0.0, 0.0]\nfov = 45.0\n\
         [[lights]]\nposition = [{:.3}, {:.3}, {:.3}]\n[[lights]]\ndirection = [0.4, -1.0, 0.3]\nintensity = 0.5\n\
         [materials.m]\ntype = \"phong\"\ncolor = [0.8, 0.7, 0.6]\nks = 0.3\nshininess = 30.0\n\
         [materials.ground]\ntype = \"phong\"\ncolor = [0.5, 0.55, 0.5]\n\
         [[planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"ground\"\n",
        -0.9 * reach,
        0.55 * reach,
        -0.9 * reach,
        -reach,
        2.0 * reach,
        0.3 * reach
    );
    let file = mesh.display();
    if flat {
        for (x, z, turn, s) in placements(n) {
            text.push_str(&format!(
                "[[meshes]]\nfile = {:?}\nmaterial = \"m\"\ntranslate = [{x:.4}, 0.0, {z:.4}]\nrotate = [0.0, {turn:.3}, 0.0]\nscale = {:.6}\n",
                file.to_string(),
                s * base
            ));
        }
        return text;
    }
    text.push_str(&format!(
        "[[meshes]]\nname = \"m\"\nfile = {:?}\nmaterial = \"m\"\nscale = {base}\nplace = false\n[[instances]]\nmesh = \"m\"\ntransforms = [\n",
        file.to_string()
    ));
    for (x, z, turn, s) in placements(n) {
        text.push_str(&format!("  {{ translate = [{x:.4}, 0.0, {z:.4}], rotate = [0.0, {turn:.3}, 0.0], scale = {s:.4} }},\n"));
    }
    text.push_str("]\n");
    text
}

/// One render's numbers (peak memory from GNU time where it is installed).
struct Run {
    total_s: f64,
    build_s: f64,
    accel_s: f64,
    trace_s: f64,
    rays: f64,
    scene_mib: f64,
    peak_mib: Option<f64>,
}

fn render(exe: &Path, args: &Args, (scene, out): (&Path, &Path), accel: &str, dir: &Path) -> anyhow::Result<Run> {
    let rss = dir.join("rss.txt");
    let gnu_time = Path::new("/usr/bin/time").is_file();
    let mut cmd = if gnu_time {
        let mut c = Command::new("/usr/bin/time");
        c.arg("-f").arg("%M").arg("-o").arg(&rss).arg(exe);
        c
    } else {
        Command::new(exe)
    };
    cmd.arg("render").arg(scene).args(["--quiet", "--stats-json", "--accel", accel, "--width"]);
    cmd.args([&args.width.to_string(), "--height", &args.height.to_string(), "-o"]).arg(out);
    let json = stats_json(&mut cmd, &format!("{} ({accel})", scene.display()))?;
    let num = |k: &str| json[k].as_f64().unwrap_or(f64::NAN);
    let peak_mib = gnu_time
        .then(|| std::fs::read_to_string(&rss).ok())
        .flatten()
        .and_then(|t| t.lines().last().and_then(|l| l.trim().parse::<f64>().ok()))
        .map(|kib| kib / 1024.0);
    Ok(Run {
        total_s: num("total_s"),
        build_s: num("bvh_build_s"),
        accel_s: num("accel_build_s"),
        trace_s: num("trace_s"),
        rays: num("rays"),
        scene_mib: num("scene_bytes") / (1 << 20) as f64,
        peak_mib,
    })
}

/// The mesh to place: the shared Stanford bunny (scaled to about a unit), else an icosphere of
/// 81,920 triangles written here; its name and triangle count.
fn mesh(args: &Args, dir: &Path) -> anyhow::Result<(PathBuf, f64, String, usize)> {
    let shared = args.models.clone().unwrap_or_else(|| crate::util::shared().join("models"));
    let bunny = shared.join("stanford-bunny.obj");
    let (path, base, name) = if bunny.is_file() {
        (bunny.canonicalize()?, 8.0, "stanford-bunny.obj".to_string())
    } else {
        eprintln!("note: {} not found: placing a generated icosphere", bunny.display());
        let path = dir.join("ico6.obj");
        std::fs::write(&path, crate::meshes::icosphere_obj(6))?;
        (path, 0.5, "icosphere L6".to_string())
    };
    let tris = std::fs::read_to_string(&path)?.lines().filter(|l| l.starts_with("f ")).count();
    Ok((path, base, name, tris))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scratch = tempfile::tempdir().context("creating a scratch folder")?;
    let dir = match &args.keep {
        Some(keep) => {
            std::fs::create_dir_all(keep).with_context(|| format!("creating {}", keep.display()))?;
            keep.canonicalize()?
        }
        None => scratch.path().to_path_buf(),
    };
    let dir = dir.as_path();
    let exe = crate::util::gpurt(&args.common)?;
    let (mesh_path, base, name, tris) = mesh(&args, dir)?;
    println!(
        "{name} ({tris} triangles) placed n times on a ground plane, {}x{}, 1 spp, two lights; medians of {} renders; \
         whole command (load, BVH, upload, compile from the pipeline cache, trace, write)",
        args.width, args.height, args.runs
    );
    println!();
    println!("| placed as | n | placed triangles | back end | command (s) | BVH build (ms) | driver build (ms) | trace (ms) | Mrays/s | scene buffers (MiB) | peak RSS (MiB) |");
    println!("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|");
    for &n in &args.counts {
        for flat in [false, true] {
            if flat && n > args.flat_max {
                continue;
            }
            let scene = dir.join(format!("n{n}{}.toml", if flat { "-flat" } else { "" }));
            std::fs::write(&scene, scene_text(&mesh_path, base, n, flat))?;
            for accel in ["software", "hardware"] {
                // Once untimed: the pipeline cache then holds the variant for every timed run.
                let out = dir.join(format!("n{n}{}-{accel}.png", if flat { "-flat" } else { "" }));
                let _ = render(&exe, &args, (&scene, &out), accel, dir);
                let runs =
                    (0..args.runs).map(|_| render(&exe, &args, (&scene, &out), accel, dir)).collect::<anyhow::Result<Vec<_>>>();
                // The adapter may have no ray queries (Mesa before 25): said once per case, not fatal.
                let runs = match (runs, accel) {
                    (Ok(runs), _) => runs,
                    (Err(e), "hardware") => {
                        eprintln!("note: n = {n}, hardware: {e:#}");
                        continue;
                    }
                    (Err(e), _) => return Err(e),
                };
                let med = |f: fn(&Run) -> f64| median(runs.iter().map(f).collect());
                let peak = median(runs.iter().filter_map(|r| r.peak_mib).collect());
                let trace = med(|r| r.trace_s);
                println!(
                    "| {} | {n} | {} | {accel} | {:.2} | {:.0} | {:.0} | {:.0} | {:.2} | {:.1} | {} |",
                    if flat { "meshes" } else { "instances" },
                    n as u64 * tris as u64,
                    med(|r| r.total_s),
                    med(|r| r.build_s) * 1e3,
                    med(|r| r.accel_s) * 1e3,
                    trace * 1e3,
                    runs[0].rays / trace / 1e6,
                    med(|r| r.scene_mib),
                    if peak.is_nan() { "—".to_string() } else { format!("{peak:.0}") },
                );
            }
        }
    }
    Ok(())
}
