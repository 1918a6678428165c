//! `cargo xtask meshes`: BVH build and trace time against mesh size (icospheres and the shared models), beside Embree on the same rays.

use crate::util::{median, stats_json};
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Renders of each mesh (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Folder of real OBJ models (default: ../shared/models beside the repository; skipped when missing).
    #[arg(long)]
    models: Option<PathBuf>,
}

/// A unit icosphere subdivided `levels` times (20·4^levels triangles), as OBJ text.
pub(crate) fn icosphere_obj(levels: u32) -> String {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let norm = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let mut verts: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .map(norm)
    .to_vec();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let mut m = |i: usize, j: usize| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    let (p, q) = (verts[i], verts[j]);
                    verts.push(norm([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0, (p[2] + q[2]) / 2.0]));
                    verts.len() - 1
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let mut out = String::with_capacity(faces.len() * 40);
    for v in &verts {
        out.push_str(&format!("v {:.7} {:.7} {:.7}\n", v[0], v[1], v[2]));
    }
    for f in &faces {
        out.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    out
}

/// Trace time against mesh size: icospheres of 1,280 to 1,310,720 triangles, and the shared
/// models when ../shared/models is there. Each mesh is timed twice: lit (primary and shadow
/// rays, Phong) and bare (no light: the camera rays' closest hits only, the work Embree's
/// `rtcIntersect` does), and beside the bare time Embree's on the same rays
/// (tools/embree_compare.py, when python3 with embreex is installed), in the same run, the three
/// taken in turn each round.
pub fn run(args: Args) -> anyhow::Result<()> {
    let args = &args;
    let dir = tempfile::tempdir().context("creating a scratch folder")?;
    let mut models: Vec<(String, PathBuf, f64)> = Vec::new();
    for level in 3..=8u32 {
        let path = dir.path().join(format!("ico{level}.obj"));
        std::fs::write(&path, icosphere_obj(level))?;
        models.push((format!("icosphere L{level}"), path, 1.0));
    }
    let shared = args.models.clone().unwrap_or_else(|| crate::util::shared().join("models"));
    for (name, scale) in [("teapot.obj", 0.4), ("stanford-bunny.obj", 12.0), ("armadillo.obj", 0.015)] {
        if shared.join(name).is_file() {
            models.push((name.to_string(), shared.join(name).canonicalize()?, scale));
        }
    }
    if !shared.is_dir() {
        eprintln!("note: {} not found: only the generated icospheres are timed", shared.display());
    }
    let embree_script = crate::util::repo().join("tools/embree_compare.py");
    let embree = embree_script.as_path();
    let has_embree = embree.is_file()
        && Command::new("python3").args(["-c", "import embreex, numpy"]).output().is_ok_and(|o| o.status.success());
    if !has_embree {
        eprintln!("note: Embree not timed (needs python3 with `pip install embreex numpy`)");
    }
    let exe = crate::util::gpurt(&args.common)?;
    println!(
        "meshes at {}x{}, 1 spp, phong; medians of {} renders; lit = camera and shadow rays, bare = camera rays' closest hits only",
        args.width, args.height, args.runs
    );
    println!();
    println!("| mesh | triangles | BVH build (ms) | BVH nodes | lit trace (ms) | lit rays | lit Mrays/s | bare trace (ms) | bare Mrays/s | Embree Mrays/s | Embree / gpurt |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (name, path, scale) in &models {
        let file = path.display().to_string();
        let mut scenes = Vec::new();
        for (kind, light) in [("lit", "[[lights]]\nposition = [-3.0, 4.0, -4.0]\n"), ("bare", "")] {
            let scene = dir.path().join(format!("{kind}.toml"));
            std::fs::write(
                &scene,
                format!(
                    "[camera]\nposition = [0.0, 0.6, -3.2]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n{light}\
                     [materials.m]\ntype = \"phong\"\ncolor = [0.8, 0.7, 0.6]\n[[meshes]]\nfile = {file:?}\nmaterial = \"m\"\nscale = {scale}\n"
                ),
            )?;
            scenes.push(scene);
        }
        // Round-robin, so host noise falls on gpurt and Embree alike.
        let (mut lit, mut bare, mut embree_rates) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..args.runs {
            lit.push(render_mesh(&exe, args, name, &scenes[0], &dir.path().join("mesh.png"))?);
            bare.push(render_mesh(&exe, args, name, &scenes[1], &dir.path().join("mesh.png"))?);
            if has_embree {
                embree_rates.push(embree_mrays(embree, path, *scale, (args.width, args.height))?);
            }
        }
        let tris: usize = std::fs::read_to_string(path)?
            .lines()
            .filter(|l| l.starts_with("f "))
            .map(|l| l.split_whitespace().count() - 3)
            .sum();
        let med = |v: &[MeshTiming], f: fn(&MeshTiming) -> f64| median(v.iter().map(f).collect());
        let (lit_ms, bare_ms) = (med(&lit, |t| t.trace_ms), med(&bare, |t| t.trace_ms));
        let (lit_rays, bare_rays) = (lit[0].rays, bare[0].rays);
        let bare_rate = bare_rays / bare_ms / 1e3;
        let embree = if has_embree {
            let rate = median(embree_rates);
            format!("{rate:.2} | {:.1}", rate / bare_rate)
        } else {
            "— | —".to_string()
        };
        println!(
            "| {name} | {tris} | {:.0} | {} | {lit_ms:.1} | {lit_rays} | {:.2} | {bare_ms:.1} | {bare_rate:.2} | {embree} |",
            med(&lit, |t| t.build_ms),
            lit[0].nodes,
            lit_rays / lit_ms / 1e3,
        );
    }
    Ok(())
}

/// One mesh render's numbers.
struct MeshTiming {
    build_ms: f64,
    trace_ms: f64,
    rays: f64,
    nodes: f64,
}

fn render_mesh(exe: &Path, args: &Args, name: &str, scene: &Path, out: &Path) -> anyhow::Result<MeshTiming> {
    let mut cmd = Command::new(exe);
    cmd.arg("render")
        .arg(scene)
        .args(["--quiet", "--stats-json", "--width", &args.width.to_string(), "--height", &args.height.to_string(), "-o"])
        .arg(out);
    let json = stats_json(&mut cmd, name)?;
    let num = |k: &str| json[k].as_f64().unwrap_or(f64::NAN);
    Ok(MeshTiming {
        build_ms: num("bvh_build_s") * 1e3,
        trace_ms: num("trace_s") * 1e3,
        rays: num("rays"),
        nodes: num("bvh_nodes"),
    })
}

/// Embree's closest-hit rate on the bench camera's rays at the bench's image size (median of 7
/// runs), in Mrays/s.
fn embree_mrays(script: &Path, mesh: &Path, scale: f64, size: (u32, u32)) -> anyhow::Result<f64> {
    let output = Command::new("python3")
        .arg(script)
        .arg(mesh)
        .arg(scale.to_string())
        .arg(size.0.to_string())
        .arg(size.1.to_string())
        .output()
        .context("running python3")?;
    let text = String::from_utf8_lossy(&output.stdout);
    if !output.status.success() {
        bail!("{}: {}", script.display(), String::from_utf8_lossy(&output.stderr));
    }
    text.split_whitespace()
        .rev()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .with_context(|| format!("{}: unexpected output {text:?}", script.display()))
}
