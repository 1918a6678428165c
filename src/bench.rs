//! `gpurt bench`: the showcase's whole-command and trace times (medians), side by side with POV-Ray.

use anyhow::{bail, Context};
use gpurt::scene::DEFAULT_CUTOFF;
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
    /// Instead: time `gpurt watch` from a file save to the new image on disk (showcase, 320×240).
    #[arg(long)]
    watch: bool,
    /// Instead: sweep samples, depth cap and cut-off on the showcase and three hard cases, timing
    /// each against its error (writes reports/speed_vs_error.{md,csv,png}).
    #[arg(long)]
    sweep: bool,
    /// Instead: meshes from 1k to 1M triangles (subdivided icospheres, and ../shared/models when
    /// present): BVH build time, trace time and rays per second.
    #[arg(long)]
    meshes: bool,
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

/// The value of `key` in the one-line JSON `gpurt render --stats-json` prints.
fn json_field<'a>(json: &'a str, key: &str) -> Option<&'a str> {
    let rest = &json[json.find(&format!("\"{key}\":"))? + key.len() + 3..];
    match rest.strip_prefix('"') {
        Some(s) => s.split('"').next(),
        None => rest.split([',', '}']).next(),
    }
}

fn run_gpurt(args: &BenchArgs, cutoff: &str, out: &Path) -> anyhow::Result<(Sample, String, u64)> {
    let exe = std::env::current_exe().context("locating the gpurt binary")?;
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(scene) = &args.scene {
        cmd.arg(scene);
    }
    cmd.args(["--quiet", "--stats-json", "--spp", "1", "--max-depth", "10", "--cutoff", cutoff, "--width"])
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

fn run_povray(args: &BenchArgs, adc0: bool, out: &Path) -> anyhow::Result<Sample> {
    let mut cmd = Command::new("povray");
    cmd.current_dir(&args.pov_dir)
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

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if args.watch {
        return watch_latency(&args);
    }
    if args.meshes {
        return mesh_scaling(&args);
    }
    if args.sweep {
        return sweep(Path::new("reports"), (160, 120));
    }
    let tmp = tempfile::tempdir().context("creating a scratch folder")?;
    let pov = !args.no_povray && args.scene.is_none() && args.pov_dir.join("showcase.pov").is_file() && which("povray");
    if !args.no_povray && !pov {
        eprintln!("note: POV-Ray side skipped (needs `povray` on PATH and {}/showcase.pov)", args.pov_dir.display());
    }
    let mut ours: Vec<Vec<Sample>> = vec![Vec::new(), Vec::new()];
    let mut theirs: Vec<Vec<Sample>> = vec![Vec::new(), Vec::new()];
    let mut rays = [0u64; 2];
    let mut adapter = String::new();
    // Warm-up of everything (file cache, the driver's shader cache), then interleaved rounds so
    // load noise hits all commands alike.
    for round in 0..=args.runs {
        for (m, (_, cutoff, adc0)) in MODES.iter().enumerate() {
            let (s, a, r) = run_gpurt(&args, cutoff, &tmp.path().join(format!("gpurt{m}.png")))?;
            let p = if pov { Some(run_povray(&args, *adc0, &tmp.path().join(format!("pov{m}.png")))?) } else { None };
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
        "scene: {scene}, {}x{}, 1 spp, depth 10; {} interleaved runs of each command, medians",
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

fn which(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}

/// The milliseconds after `key` in a watch report line ("reload 3 ms, pipeline 41 ms, ...").
fn report_ms(line: &str, key: &str) -> Option<f64> {
    line.split(&format!("{key} ")).nth(1)?.split_whitespace().next()?.parse().ok()
}

/// Save-to-image latency of `gpurt watch` on the showcase at 320×240: for each edit, the time
/// from writing the file to the watch process reporting the new image (written atomically
/// before the report), with the process's own split into reload, pipeline and render.
fn watch_latency(args: &BenchArgs) -> anyhow::Result<()> {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().context("creating a scratch folder")?;
    let shaders = dir.path().join("shaders");
    std::fs::create_dir_all(shaders.join("..").join("textures"))?;
    std::fs::create_dir_all(&shaders)?;
    for (name, text) in gpurt::shader::EMBEDDED {
        std::fs::write(shaders.join(name), text)?;
    }
    for (name, bytes) in gpurt::scene::SHOWCASE_ASSETS {
        std::fs::write(dir.path().join(name), bytes)?;
    }
    let scene = dir.path().join("showcase.toml");
    std::fs::write(&scene, gpurt::scene::SHOWCASE_TOML)?;
    let exe = std::env::current_exe().context("locating the gpurt binary")?;
    let mut child = Command::new(exe)
        .args(["watch", "showcase.toml", "-o", "preview.png", "--shaders", "shaders", "--width", "320", "--height", "240"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting gpurt watch")?;
    let mut lines = BufReader::new(child.stdout.take().context("no stdout")?).lines();
    let mut next_report = || -> anyhow::Result<String> {
        match lines.next() {
            Some(line) => Ok(line?),
            None => bail!("gpurt watch exited"),
        }
    };
    next_report()?;
    let shade = shaders.join("shade.wgsl");
    let original = std::fs::read_to_string(&shade)?;
    let marker = "var c = mat.ka * base * params.ambient;";
    anyhow::ensure!(original.contains(marker), "shade.wgsl no longer has the edited line");
    // A fresh constant per run and per invocation, so the driver's shader cache cannot serve it.
    let salt = std::process::id() % 1000;
    let mut rows: Vec<(&str, [f64; 4])> = Vec::new();
    for i in 0..args.runs {
        let edits: [(&str, &std::path::Path, String); 2] = [
            (
                "shader constant",
                &shade,
                original.replace(marker, &format!("var c = 1.{salt:03}{i:03} * mat.ka * base * params.ambient;")),
            ),
            (
                "scene light",
                &scene,
                gpurt::scene::SHOWCASE_TOML
                    .replace("position = [-4.0, 8.0, -6.0]", &format!("position = [-4.0, 8.0{i:03}, -6.0]")),
            ),
        ];
        for (what, path, text) in edits {
            let start = Instant::now();
            std::fs::write(path, text)?;
            let line = next_report()?;
            let latency = start.elapsed().as_secs_f64() * 1e3;
            let split = ["reload", "pipeline", "render"].map(|k| report_ms(&line, k).unwrap_or(f64::NAN));
            rows.push((what, [latency, split[0], split[1], split[2]]));
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    println!("gpurt watch, showcase 320x240: save -> new image on disk, {} edits of each kind, medians (ms)", args.runs);
    println!();
    println!("| edit | latency | reload | pipeline | render |");
    println!("|---|---:|---:|---:|---:|");
    for what in ["shader constant", "scene light"] {
        let col = |k: usize| median(rows.iter().filter(|r| r.0 == what).map(|r| r.1[k]).collect());
        println!("| {what} | {:.0} | {:.0} | {:.0} | {:.0} |", col(0), col(1), col(2), col(3));
    }
    Ok(())
}

/// A unit icosphere subdivided `levels` times (20·4^levels triangles), as OBJ text.
fn icosphere_obj(levels: u32) -> String {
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
fn mesh_scaling(args: &BenchArgs) -> anyhow::Result<()> {
    let dir = tempfile::tempdir().context("creating a scratch folder")?;
    let mut models: Vec<(String, PathBuf, f64)> = Vec::new();
    for level in 3..=8u32 {
        let path = dir.path().join(format!("ico{level}.obj"));
        std::fs::write(&path, icosphere_obj(level))?;
        models.push((format!("icosphere L{level}"), path, 1.0));
    }
    let shared = Path::new("../shared/models");
    for (name, scale) in [("teapot.obj", 0.4), ("stanford-bunny.obj", 12.0), ("armadillo.obj", 0.015)] {
        if shared.join(name).is_file() {
            models.push((name.to_string(), shared.join(name).canonicalize()?, scale));
        }
    }
    if !shared.is_dir() {
        eprintln!("note: ../shared/models not found: only the generated icospheres are timed");
    }
    let embree = Path::new("tools/embree_compare.py");
    let has_embree = embree.is_file()
        && Command::new("python3").args(["-c", "import embreex, numpy"]).output().is_ok_and(|o| o.status.success());
    if !has_embree {
        eprintln!("note: Embree not timed (needs tools/embree_compare.py, run from the repository root, and `pip install embreex numpy`)");
    }
    let exe = std::env::current_exe().context("locating the gpurt binary")?;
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
                embree_rates.push(embree_mrays(embree, path, *scale)?);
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
        let embree_rate = if has_embree { median(embree_rates) } else { f64::NAN };
        println!(
            "| {name} | {tris} | {:.0} | {} | {lit_ms:.1} | {lit_rays} | {:.2} | {bare_ms:.1} | {bare_rate:.2} | {embree_rate:.2} | {:.1} |",
            med(&lit, |t| t.build_ms),
            lit[0].nodes,
            lit_rays / lit_ms / 1e3,
            embree_rate / bare_rate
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

fn render_mesh(exe: &Path, args: &BenchArgs, name: &str, scene: &Path, out: &Path) -> anyhow::Result<MeshTiming> {
    let output = Command::new(exe)
        .arg("render")
        .arg(scene)
        .args(["--quiet", "--stats-json", "--width", &args.width.to_string(), "--height", &args.height.to_string(), "-o"])
        .arg(out)
        .output()
        .context("running gpurt render")?;
    if !output.status.success() {
        bail!("{name}: {}", String::from_utf8_lossy(&output.stderr));
    }
    let json = String::from_utf8_lossy(&output.stdout).to_string();
    let num = |k: &str| json_field(&json, k).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    Ok(MeshTiming {
        build_ms: num("bvh_build_s") * 1e3,
        trace_ms: num("trace_s") * 1e3,
        rays: num("rays"),
        nodes: num("bvh_nodes"),
    })
}

/// Embree's closest-hit rate on the bench camera's rays (median of 7 runs), in Mrays/s.
fn embree_mrays(script: &Path, mesh: &Path, scale: f64) -> anyhow::Result<f64> {
    let output = Command::new("python3").arg(script).arg(mesh).arg(scale.to_string()).output().context("running python3")?;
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
pub fn sweep(out_dir: &Path, size: (u32, u32)) -> anyhow::Result<()> {
    use gpurt::gpu::{GpuContext, Kernel};
    std::fs::create_dir_all(out_dir)?;
    let ctx = GpuContext::new().map_err(gpurt::Error::from)?;
    let mut scenes = vec![("showcase".to_string(), gpurt::scene::showcase().map_err(gpurt::Error::from)?)];
    for name in ["glass_grid", "nested_glass", "hall_of_mirrors"] {
        let path = Path::new("scenes/hard").join(format!("{name}.toml"));
        match gpurt::scene::load_file(&path) {
            Ok(s) => scenes.push((name.to_string(), s)),
            Err(e) => eprintln!("note: skipping {name} ({e}); run from the repository root"),
        }
    }
    let mut points = Vec::new();
    for (name, base) in &mut scenes {
        (base.render.width, base.render.height) = size;
        let mut converged = base.clone();
        converged.render.samples = 64;
        converged.render.max_depth = 10;
        converged.render.cutoff = 0.0;
        let reference = gpurt::cpu::render(&converged).image;
        for spp in [1, 4, 16, 64] {
            for depth in [1, 2, 4, 10] {
                for cutoff in [0.0, 1e-3, DEFAULT_CUTOFF, 1e-2] {
                    let mut scene = base.clone();
                    scene.render.samples = spp;
                    scene.render.max_depth = depth;
                    scene.render.cutoff = cutoff;
                    let enc = gpurt::encode::encode(&scene);
                    let kernel = Kernel::new(&ctx, &gpurt::shader::ShaderSource::Embedded, &enc).map_err(gpurt::Error::from)?;
                    let mut times = Vec::new();
                    let mut image = None;
                    let mut rays = 0;
                    // Five renders, or three where one takes over half a second.
                    while times.len() < 3 || (times.len() < 5 && times[0] < 500.0) {
                        let out = kernel.render(&ctx, &enc, &mut |_, _| {}).map_err(gpurt::Error::from)?;
                        times.push(out.trace_time.as_secs_f64() * 1e3);
                        rays = out.stats.n_rays;
                        image = Some(out.image);
                    }
                    let image = image.context("no render")?;
                    let same = gpurt::cpu::render(&scene).image;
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
         image against (a) the f64 reference with the same settings and (b) a converged f64 reference (64 spp, depth 10, no cut-off). \
         Made by `gpurt bench --sweep`. `*` = on the scene's Pareto front (no setting both faster and more accurate).\n\n\
         | scene | spp | depth | cut-off | trace (ms) | rays | FLIP vs same f64 | FLIP vs converged | RMSE vs converged | front |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|:-:|\n",
        gpurt::gpu::describe(&ctx.info),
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
    md.push_str(&format!("\nDefaults (spp 1, depth {}, cut-off 1/255):\n\n", gpurt::scene::MAX_DEPTH));
    for p in points.iter().filter(|p| p.spp == 1 && p.depth == gpurt::scene::MAX_DEPTH && p.cutoff == DEFAULT_CUTOFF) {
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
