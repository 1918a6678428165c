//! The gpurt command line: render, watch, compare, info and a quick bench.

use anyhow::Context;
use clap::{Parser, Subcommand};
use gpurt::gpu::{describe, GpuContext};
use gpurt::shader::ShaderSource;
use gpurt::{errln, errs, outln, RenderOptions, RenderStats, Renderer};
use sha2::Digest;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "gpurt", version, about = "A Whitted ray tracer running in a WGSL compute shader (wgpu)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file (or the built-in showcase) to PNG (8-bit sRGB) or EXR (linear float).
    Render(RenderArgs),
    /// List the adapters wgpu sees, the one gpurt picks and its limits.
    Info,
    /// Time a scene's render in this process: the first render (device, pipeline) and the
    /// steady state (medians). The benchmarks with POV-Ray, Embree and the reports are
    /// `cargo xtask` tasks of a source checkout.
    Bench(BenchArgs),
    /// Render, then re-render whenever the shaders, the scene or a texture it uses changes.
    Watch(WatchArgs),
    /// Compile the kernels that renders of these scenes (or the built-in showcase) would use,
    /// filling the driver's shader cache and gpurt's pipeline cache, and say where both live
    /// (for a CI job that keeps them between runs).
    Warm(WarmArgs),
    /// Compare two images (PNG or EXR): RMSE, PSNR, 99.9th percentile and max error, share of
    /// pixels over 2/255, FLIP mean and 99th percentile.
    Compare(CompareArgs),
    /// Put tiles (from `render --tile` or `--region`) together into the full image, after
    /// checking that they come from one scene and settings (their stamps) and cover it exactly once.
    Assemble(AssembleArgs),
    /// Add partial renders (`render --sample-range`) of one scene and settings whose sample
    /// ranges cover the pattern exactly once into the full render.
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct AssembleArgs {
    /// The full image (.png or .exr), written atomically.
    output: PathBuf,
    /// The tiles, in any order.
    #[arg(required = true, value_name = "TILE")]
    tiles: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// The merged render (.png or .exr), written atomically.
    output: PathBuf,
    /// The partials, in any order.
    #[arg(required = true, value_name = "PARTIAL")]
    partials: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Scene file (TOML); without it the embedded showcase.
    scene: Option<PathBuf>,
    /// Renders after the first (medians are reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    #[command(flatten)]
    settings: Settings,
    /// Moved: `cargo xtask watch-latency`.
    #[arg(long, hide = true)]
    watch: bool,
    /// Moved: `cargo xtask meshes`.
    #[arg(long, hide = true)]
    meshes: bool,
    /// Moved: `cargo xtask sweep`.
    #[arg(long, hide = true)]
    sweep: bool,
    /// Moved: `cargo xtask bench --pov-dir DIR`.
    #[arg(long, hide = true)]
    pov_dir: Option<PathBuf>,
    /// Accepted for old scripts: gpurt bench never runs POV-Ray (`cargo xtask bench` does).
    #[arg(long, hide = true)]
    no_povray: bool,
}

#[derive(clap::Args)]
struct CompareArgs {
    /// Reference image.
    a: PathBuf,
    /// Test image.
    b: PathBuf,
    /// Write the per-pixel difference (largest channel, 8-bit units ×8) as an image.
    #[arg(long)]
    diff: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Render settings that override the scene's `[render]` table.
#[derive(clap::Args, Clone)]
pub struct Settings {
    /// Image width in pixels, 1..=65536 (gpurt::limits::MAX_DIMENSION).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_DIMENSION as i64))]
    width: Option<u32>,
    /// Image height in pixels, 1..=65536.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_DIMENSION as i64))]
    height: Option<u32>,
    /// Samples per pixel, 1..=65536 (stratified jitter; 1 = pixel centre).
    #[arg(long, alias = "samples", value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    spp: Option<u32>,
    /// Reflection/refraction depth cap, 0..=10 (gpurt::scene::MAX_DEPTH).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=gpurt::scene::MAX_DEPTH as i64))]
    max_depth: Option<u32>,
    /// Throughput cut-off in [0, 1): secondary rays weighing less are not traced (return the
    /// background); each cut ray changes its pixel by at most weight × the largest radiance.
    /// Default: the scene's, else 1/255 (POV-Ray's adc_bailout); 0 traces every ray.
    #[arg(long, value_parser = parse_cutoff)]
    cutoff: Option<f64>,
    /// Anti-aliasing: `uniform` (--spp samples at every pixel) or `adaptive` (one sample at each
    /// pixel centre, or --spp-min, then --spp-max where a neighbour differs by more than
    /// --aa-threshold).
    /// Default: the scene's (`samples = "adaptive"`), else uniform.
    #[arg(long, value_enum)]
    aa: Option<AaArg>,
    /// Adaptive: the largest channel difference (sRGB, 0..1) between neighbouring pixels that
    /// sends both to refinement (default 0.1).
    #[arg(long, value_parser = parse_unit)]
    aa_threshold: Option<f64>,
    /// Adaptive: samples of a refined pixel (default 16).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    spp_max: Option<u32>,
    /// Adaptive: samples of the first pass at every pixel, below --spp-max (default 1, the
    /// centre). More find the edges and texture detail one centre sample misses.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    spp_min: Option<u32>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum AaArg {
    Uniform,
    Adaptive,
}

fn parse_unit(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("must be in [0, 1], got {v}")),
        Err(e) => Err(e.to_string()),
    }
}

impl Settings {
    fn overrides(&self) -> gpurt::Overrides {
        gpurt::Overrides {
            width: self.width,
            height: self.height,
            samples: self.spp,
            max_depth: self.max_depth,
            cutoff: self.cutoff,
            adaptive: self.aa.map(|a| matches!(a, AaArg::Adaptive)),
            aa_threshold: self.aa_threshold,
            spp_max: self.spp_max,
            spp_min: self.spp_min,
        }
    }
}

#[derive(clap::Args)]
struct WatchArgs {
    /// Scene file (TOML).
    scene: PathBuf,
    /// Output image, rewritten atomically after every good render. Default: <scene name>.png.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Shader folder to read and watch (default: the repository's shaders/ when run from a
    /// source checkout, else the embedded shaders, unwatched).
    #[arg(long)]
    shaders: Option<PathBuf>,
    /// Scale the scene's image size by this factor for a faster preview.
    #[arg(long, default_value_t = 1.0, value_parser = parse_scale)]
    scale: f64,
    #[command(flatten)]
    settings: Settings,
}

#[derive(clap::Args)]
struct WarmArgs {
    /// Scene files (TOML); none: the built-in showcase.
    scenes: Vec<PathBuf>,
    #[command(flatten)]
    settings: Settings,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum CountsArg {
    Auto,
    Constant,
    Uniform,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum TablesArg {
    Auto,
    Uniform,
    Storage,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BvhArg {
    Auto,
    Always,
    Never,
}

fn parse_scale(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 16.0 => Ok(v),
        Ok(v) => Err(format!("must be in (0, 16], got {v}")),
        Err(e) => Err(e.to_string()),
    }
}

#[derive(clap::Args, Clone)]
pub struct RenderArgs {
    /// Scene file (TOML); without it the embedded showcase scene is rendered.
    scene: Option<PathBuf>,
    /// Output image; the extension (.png or .exr) picks the format. Default: <scene name>.png.
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    settings: Settings,
    /// Read shaders from this directory instead of the embedded copies.
    #[arg(long)]
    shaders: Option<PathBuf>,
    /// Render with the f64 CPU reference instead of the GPU (no GPU or driver needed).
    #[arg(long)]
    cpu: bool,
    /// Diagnostic images written beside the output as <output stem>.<name>.exr: hit_id (primary
    /// prim index, -1 = miss), shadow (share of lit-side lights visible at the primary hit, -1 =
    /// none), depth (deepest ray traced), cut (weight the depth cap and cut-off dropped, an upper
    /// bound on the truncation in radiance units); comma-separated, or `all`.
    #[arg(long, value_delimiter = ',', value_parser = ["hit_id", "shadow", "depth", "cut", "all"])]
    aov: Vec<String>,
    /// Acceleration structure: `auto` (a BVH for meshes or more than 32 primitives), `always`,
    /// or `never` (test every primitive: a debug option).
    #[arg(long, value_enum, default_value_t = BvhArg::Auto)]
    bvh: BvhArg,
    /// Primitive counts in a kernel without a BVH: `constant` (pipeline constants: loops unrolled,
    /// a faster trace, a recompile when a primitive is added), `uniform` (read at run time: one
    /// kernel for all scenes with the same features), or `auto` (constant, except on lavapipe
    /// before Mesa 23 below 3·2^20 pixel-samples). The same pixels either way.
    #[arg(long, value_enum, default_value_t = CountsArg::Auto)]
    counts: CountsArg,
    /// Where the kernel reads materials, lights, spheres, polygons, their triangles and texture
    /// infos: `uniform` (64 KiB uniform arrays, where they fit: on lavapipe a faster compile and
    /// trace), `storage`, or `auto` (uniform on lavapipe). The same pixels either way.
    #[arg(long, value_enum, default_value_t = TablesArg::Auto)]
    scene_tables: TablesArg,
    /// Print nothing but warnings (about the scene and the render's status) and errors: no
    /// progress, no mesh, BVH or timing lines.
    #[arg(short, long)]
    quiet: bool,
    /// Print one JSON line of timings and counters to stdout (for benchmarks).
    #[arg(long)]
    stats_json: bool,
    /// Trace the image this many times in one process (same device and pipeline) and report the
    /// median trace time: the steady state, without per-process start-up (benchmarks).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Render only this part of the full image: x0,y0,x1,y1, half-open pixel coordinates (row 0
    /// at the top). The output is a tile (PNG, or EXR with its data window) holding its place and
    /// the render's stamp, for `gpurt assemble`. Its pixels equal the same crop of a full render.
    #[arg(long, value_parser = gpurt::tiles::Region::parse, conflicts_with = "tile")]
    region: Option<gpurt::tiles::Region>,
    /// Render tile k of N (k from 0, e.g. `--tile $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`):
    /// full-width strips, tile k holding rows floor(k·height/N) to floor((k+1)·height/N).
    #[arg(long, value_parser = gpurt::tiles::parse_tile)]
    tile: Option<(u32, u32)>,
    /// Trace only samples a..b (half-open) of the `--spp` pattern and write their sum over the
    /// pattern's count, a partial for `gpurt merge` (an .exr output: linear float).
    #[arg(long, value_parser = parse_sample_range)]
    sample_range: Option<(u32, u32)>,
    /// The GPU to use: its number in `gpurt info`'s list, or part of its name (case-insensitive).
    /// On a cluster node with one GPU per task: `--adapter $SLURM_LOCALID`.
    #[arg(long, value_parser = gpurt::gpu::AdapterChoice::parse)]
    adapter: Option<gpurt::gpu::AdapterChoice>,
    /// Do nothing when the output already holds this render: a file written by gpurt with the same
    /// stamp (scene content, settings, gpurt version), region and samples. For re-submitted arrays.
    #[arg(long)]
    skip_existing: bool,
    /// Progress reports: `human` (a line on a terminal) or `jsonl` (one JSON object per line on
    /// stdout: started, progress, done with the output's sha256, skipped, error with the exit code).
    #[arg(long, value_enum, default_value_t = ProgressArg::Human)]
    progress: ProgressArg,
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq, Debug)]
enum ProgressArg {
    Human,
    Jsonl,
}

/// Whether errors and stops are reported as JSON lines too (`--progress jsonl`).
static JSONL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// One `--progress jsonl` line on stdout, flushed at once (a farm's log follows it live).
fn event(value: serde_json::Value) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{value}");
    let _ = out.flush();
}

/// Headless, Mesa's implicit device-selection Vulkan layer connects to Wayland and X11 while
/// adapters are enumerated, only to pick the display's GPU, and libwayland prints "error:
/// XDG_RUNTIME_DIR is invalid or not set" twice. With no display and no explicit
/// `MESA_VK_DEVICE_SELECT`, turn the layer off (its documented `NODEVICE_SELECT=1`): wgpu's own
/// adapter choice (`WGPU_ADAPTER_NAME`, `WGPU_POWER_PREF`) applies either way.
fn quiet_headless_vulkan_layers() {
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if !["NODEVICE_SELECT", "MESA_VK_DEVICE_SELECT", "WAYLAND_DISPLAY", "DISPLAY"].iter().any(|k| set(k)) {
        // Before any thread exists: nothing else reads the environment concurrently.
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// lavapipe (llvmpipe) reads `LP_NATIVE_VECTOR_WIDTH` when it loads. On AVX2 it defaults to 256
/// bits (8 lanes); since Mesa 24.1 every storage-buffer load at a per-lane address is unrolled
/// per lane, so 4 lanes compile the kernel in about half the time (showcase, Mesa 25.0.7: 2.3 s
/// → 1.2 s cold) and trace it as fast (BENCHMARKS.md, "Today's lavapipe"). A user's own value
/// stands; other drivers ignore the variable.
fn narrow_lavapipe_vectors() {
    if std::env::var_os("LP_NATIVE_VECTOR_WIDTH").is_none() {
        // Before any thread exists: nothing else reads the environment concurrently.
        std::env::set_var("LP_NATIVE_VECTOR_WIDTH", "128");
    }
}

fn main() -> ExitCode {
    quiet_headless_vulkan_layers();
    narrow_lavapipe_vectors();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // A farm reading JSON lines learns of a bad command line too.
            let argv: Vec<String> = std::env::args().collect();
            let jsonl =
                argv.windows(2).any(|w| w[0] == "--progress" && w[1] == "jsonl") || argv.iter().any(|a| a == "--progress=jsonl");
            if jsonl && e.use_stderr() {
                event(serde_json::json!({"event": "error", "exit_code": e.exit_code(), "message": e.kind().to_string()}));
            }
            e.exit()
        }
    };
    // JSON lines from the start: every failure of a `--progress jsonl` render gets its error
    // event, a missing scene or a bad environment variable included.
    let jsonl = matches!(&cli.command, Command::Render(a) if a.progress == ProgressArg::Jsonl);
    JSONL.store(jsonl, std::sync::atomic::Ordering::SeqCst);
    let result = match gpurt::env::check() {
        Err(e) => Err(gpurt::Error::from(e).into()),
        Ok(()) => run(cli.command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            errln!("error: {e:#}");
            let input = e.downcast_ref::<gpurt::Error>().is_some_and(gpurt::Error::is_input_error);
            let code = if input { 2 } else { 1 };
            if JSONL.load(std::sync::atomic::Ordering::SeqCst) {
                event(serde_json::json!({"event": "error", "exit_code": code, "message": format!("{e:#}")}));
            }
            ExitCode::from(code)
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Render(args) => render(args),
        Command::Info => info(),
        Command::Compare(args) => compare(args),
        Command::Bench(args) => bench(args),
        Command::Watch(args) => watch(args),
        Command::Warm(args) => warm(args),
        Command::Assemble(args) => assemble(args),
        Command::Merge(args) => merge(args),
    }
}

fn parse_cutoff(s: &str) -> Result<f64, String> {
    let v: f64 = match s.split_once('/') {
        Some((a, b)) => {
            a.trim().parse::<f64>().map_err(|e| e.to_string())? / b.trim().parse::<f64>().map_err(|e| e.to_string())?
        }
        None => s.parse().map_err(|e: std::num::ParseFloatError| e.to_string())?,
    };
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be in [0, 1), got {v}"))
    }
}

/// The AOV channels to write, by name and channel of the diagnostic buffer.
fn aov_channels(names: &[String]) -> Vec<(&'static str, usize)> {
    gpurt::AOVS.into_iter().filter(|(n, _)| names.iter().any(|a| a == n || a == "all")).collect()
}

/// Where each requested AOV goes: `<output without its extension>.<name>.exr`.
fn aov_paths(output: &std::path::Path, names: &[String]) -> Vec<(&'static str, usize, PathBuf)> {
    aov_channels(names).into_iter().map(|(name, channel)| (name, channel, output.with_extension(format!("{name}.exr")))).collect()
}

/// Writes the image and each requested AOV channel (grey EXRs beside it), all or none.
fn save_outputs(
    image: &gpurt::image_io::Image,
    aov: Option<&[[f32; 4]]>,
    output: &std::path::Path,
    meta: &gpurt::tiles::TileInfo,
    names: &[String],
) -> anyhow::Result<Vec<PathBuf>> {
    let (width, height) = (image.width, image.height);
    let aovs: Vec<(PathBuf, gpurt::image_io::Image)> = match aov {
        Some(aov) => aov_paths(output, names)
            .into_iter()
            .map(|(_, channel, path)| {
                let pixels = aov.iter().map(|a| [a[channel]; 3]).collect();
                (path, gpurt::image_io::Image { width, height, pixels })
            })
            .collect(),
        None => Vec::new(),
    };
    let mut all: Vec<(&gpurt::image_io::Image, &std::path::Path, Option<&gpurt::tiles::TileInfo>)> =
        vec![(image, output, Some(meta))];
    all.extend(aovs.iter().map(|(p, i)| (i, p.as_path(), None)));
    gpurt::image_io::COMMITS.next_are_last();
    gpurt::image_io::save_all(&all).map_err(gpurt::Error::from)?;
    Ok(aovs.into_iter().map(|(p, _)| p).collect())
}

/// On SIGINT or SIGTERM: remove any temporary output not yet renamed into place and exit with
/// the conventional 128 + signal number (130, 143), so schedulers can tell a stop from a failure.
fn exit_cleanly_on_signals() {
    exit_cleanly_on(&[signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM]);
}

/// `exit_cleanly_on_signals` for `signals` only (watch: its Ctrl-C handler stops it between
/// renders, so only SIGTERM exits at once).
fn exit_cleanly_on(signals: &[i32]) {
    use signal_hook::consts::SIGTERM;
    match signal_hook::iterator::Signals::new(signals) {
        Ok(mut signals) => {
            std::thread::spawn(move || {
                let mut late = false;
                for sig in signals.forever() {
                    // A first stop after the last outputs are renamed into place comes too late:
                    // the command finishes with its own exit status. A second one stops it (the
                    // handler stays, or the signal would be ignored from here on).
                    let guard = gpurt::image_io::COMMITS.stop();
                    if guard.is_none() && !late {
                        late = true;
                        continue;
                    }
                    let _no_renames = guard;
                    gpurt::image_io::remove_pending_temp_files();
                    if JSONL.load(std::sync::atomic::Ordering::SeqCst) {
                        let name = if sig == SIGTERM { "SIGTERM" } else { "SIGINT" };
                        event(
                            serde_json::json!({"event": "error", "exit_code": 128 + sig, "message": format!("stopped by {name}")}),
                        );
                    }
                    std::process::exit(128 + sig);
                }
            });
        }
        Err(e) => errln!("warning: cannot handle stop signals ({e}); a stop may leave a temporary file"),
    }
}

/// Checks the outputs (the image and its AOVs) before anything is rendered; the library checks
/// the scene against the options (`prepare`) before any image memory or GPU work.
fn check_outputs(args: &RenderArgs, scene: &gpurt::scene::Scene, output: &std::path::Path) -> anyhow::Result<()> {
    let inputs = scene.input_files(args.scene.as_deref());
    gpurt::image_io::check_output(output, &inputs).map_err(gpurt::Error::from)?;
    for (_, _, path) in aov_paths(output, &args.aov) {
        gpurt::image_io::check_output(&path, &inputs).map_err(gpurt::Error::from)?;
    }
    Ok(())
}

/// A render that produced non-finite pixels has failed (exit 1), on either path; the image is
/// still written, for inspection.
fn fail_on_non_finite(s: &RenderStats) -> anyhow::Result<()> {
    if s.n_nan > 0 {
        anyhow::bail!("{} non-finite pixels (written as they are; please report: this indicates a bug)", s.n_nan);
    }
    Ok(())
}

/// The status counters that mean a bug, on the GPU and the CPU path alike.
fn warn_status(s: &RenderStats) {
    if let Some(bugs) = s.bugs() {
        errln!("warning: {bugs} (please report: these indicate a bug)");
    }
}

/// The part of the image `--region` or `--tile` asks for (checked against the image size when
/// the render's settings are).
fn region(args: &RenderArgs, scene: &gpurt::scene::Scene) -> anyhow::Result<Option<gpurt::tiles::Region>> {
    let Some((k, n)) = args.tile else { return Ok(args.region) };
    let settings = args.settings.overrides().applied(&scene.render);
    let tile = gpurt::tiles::tile(k, n, settings.width, settings.height)
        .map_err(|limit| gpurt::Error::from(gpurt::limits::LimitError { what: format!("--tile {k}/{n}"), limit }))?;
    Ok(Some(tile))
}

/// The pieces' placements and stamps, read from their headers, after checking the output path.
fn read_pieces(output: &std::path::Path, pieces: &[PathBuf]) -> anyhow::Result<Vec<(String, gpurt::tiles::TileInfo)>> {
    gpurt::image_io::check_output(output, pieces).map_err(gpurt::Error::from)?;
    let mut infos = Vec::with_capacity(pieces.len());
    for path in pieces {
        infos.push((gpurt::console::shown(path), gpurt::image_io::read_tile_info(path).map_err(gpurt::Error::from)?));
    }
    Ok(infos)
}

fn assemble(args: AssembleArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let infos = read_pieces(&args.output, &args.tiles)?;
    gpurt::tiles::check_cover(&infos).map_err(gpurt::Error::from)?;
    // The whole image with the tiles' stamp: the same bytes as a single render's PNG.
    let first = &infos[0].1;
    let meta = gpurt::tiles::TileInfo { region: gpurt::tiles::Region::full(first.width, first.height), ..first.clone() };
    let tiles: Vec<(PathBuf, gpurt::tiles::TileInfo)> =
        args.tiles.iter().cloned().zip(infos.iter().map(|(_, i)| i.clone())).collect();
    gpurt::image_io::assemble(&args.output, &tiles, &meta).map_err(gpurt::Error::from)?;
    errln!(
        "wrote {} ({}x{}) from {} tiles in {:.0} ms",
        gpurt::console::shown(&args.output),
        meta.width,
        meta.height,
        infos.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

/// `a..b` (as `--sample-range` takes it).
fn parse_sample_range(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{text}`: expected a..b, whole numbers with a < b (samples a to b-1 of the pattern)");
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let (a, b) = (a.trim().parse::<u32>().map_err(|_| bad())?, b.trim().parse::<u32>().map_err(|_| bad())?);
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}

fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let infos = read_pieces(&args.output, &args.partials)?;
    let order = gpurt::tiles::check_partials(&infos).map_err(gpurt::Error::from)?;
    let parts: Vec<(PathBuf, gpurt::tiles::TileInfo)> =
        order.iter().map(|&i| (args.partials[i].clone(), infos[i].1.clone())).collect();
    let meta = gpurt::tiles::TileInfo { samples: None, ..infos[0].1.clone() };
    gpurt::image_io::merge(&args.output, &parts, &meta).map_err(gpurt::Error::from)?;
    errln!(
        "wrote {} ({}x{}, {} samples) from {} partials in {:.0} ms",
        gpurt::console::shown(&args.output),
        meta.region.width(),
        meta.region.height(),
        infos[0].1.samples.map_or(0, |s| s.2),
        infos.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if let Some(choice) = args.adapter.clone() {
        gpurt::gpu::choose_adapter(choice);
    }
    let renderer = if args.cpu {
        Renderer::cpu(gpurt::cpu::Offsets::Gpu)
    } else {
        Renderer::gpu(match &args.shaders {
            Some(dir) => ShaderSource::Dir(dir.clone()),
            None => ShaderSource::Embedded,
        })
    };
    // The device opens (instance, adapter, device: about 0.1 s on lavapipe) while the scene loads
    // (textures decoded, mip maps built, the stamp hashed): neither needs the other. The scope
    // joins the opener on every path, errors included, so the process never exits while a driver
    // is still loading on another thread. A re-submitted tile that may be skipped opens none.
    std::thread::scope(|s| {
        if !args.cpu && !args.skip_existing {
            s.spawn(|| {
                // A failure here comes again, and is reported, where the render opens the device.
                let _ = renderer.open();
            });
        }
        render_with(&args, &renderer, start)
    })
}

fn render_with(args: &RenderArgs, renderer: &Renderer, start: Instant) -> anyhow::Result<()> {
    let scene = gpurt::load_scene(args.scene.as_deref())?;
    for w in &scene.warnings {
        errln!("warning: {w}");
    }
    if !args.quiet {
        for m in &scene.meshes {
            let f = |v: glam::DVec3| format!("[{:.4}, {:.4}, {:.4}]", v.x, v.y, v.z);
            errln!("mesh {}: {} triangles, bounds {} to {}", m.file, m.n_triangles, f(m.lo), f(m.hi));
        }
    }
    let output = args.output.clone().unwrap_or_else(|| default_output(args.scene.as_deref()));
    check_outputs(args, &scene, &output)?;
    // Adaptive settings of a uniform render do nothing: say so rather than ignore them.
    let adaptive = args.settings.aa.map_or(scene.render.adaptive.is_some(), |a| matches!(a, AaArg::Adaptive));
    if !adaptive {
        for (flag, set) in [
            ("--spp-max", args.settings.spp_max.is_some()),
            ("--spp-min", args.settings.spp_min.is_some()),
            ("--aa-threshold", args.settings.aa_threshold.is_some()),
        ] {
            if set {
                errln!("warning: {flag} applies to adaptive sampling only (`--aa adaptive` or the scene's `samples = \"adaptive\"`): ignored");
            }
        }
    }
    let opts = RenderOptions {
        overrides: args.settings.overrides(),
        bvh: match args.bvh {
            BvhArg::Auto => gpurt::BvhChoice::Auto,
            BvhArg::Always => gpurt::BvhChoice::Always,
            BvhArg::Never => gpurt::BvhChoice::Never,
        },
        counts: match args.counts {
            CountsArg::Auto => gpurt::CountsChoice::Auto,
            CountsArg::Constant => gpurt::CountsChoice::Constant,
            CountsArg::Uniform => gpurt::CountsChoice::Uniform,
        },
        tables: match args.scene_tables {
            TablesArg::Auto => gpurt::TablesChoice::Auto,
            TablesArg::Uniform => gpurt::TablesChoice::Uniform,
            TablesArg::Storage => gpurt::TablesChoice::Storage,
        },
        aov: !args.aov.is_empty(),
        region: region(args, &scene)?,
        sample_range: args.sample_range,
    };
    if opts.sample_range.is_some()
        && gpurt::image_io::check_output_path(&output).map_err(gpurt::Error::from)? != gpurt::image_io::Format::Exr
    {
        anyhow::bail!(gpurt::Error::from(gpurt::image_io::OutputError::Tile {
            path: output.clone(),
            message: "a partial (--sample-range) holds linear sums: write it as .exr".into(),
        }));
    }
    if opts.region.is_some() && opts.aov {
        anyhow::bail!(gpurt::Error::from(gpurt::limits::LimitError {
            what: "--aov with --region/--tile".into(),
            limit: "diagnostic images are written for whole renders only".into(),
        }));
    }
    let settings = opts.overrides.applied(&scene.render);
    let engine = match (&args.cpu, &args.shaders) {
        (true, _) => "f64 reference".to_string(),
        (false, Some(dir)) => format!("gpu, shaders from {}", gpurt::console::shown(dir)),
        (false, None) => "gpu".to_string(),
    };
    let meta = gpurt::tiles::TileInfo {
        region: opts.region.unwrap_or(gpurt::tiles::Region::full(settings.width, settings.height)),
        width: settings.width,
        height: settings.height,
        stamp: gpurt::tiles::stamp(&scene, &settings, &engine, opts.bvh),
        samples: opts.sample_range.map(|(begin, end)| (begin, end, settings.samples)),
    };
    let jsonl = args.progress == ProgressArg::Jsonl;
    if args.skip_existing && gpurt::image_io::holds_render(&output, &meta) {
        if jsonl {
            event(
                serde_json::json!({"event": "skipped", "output": output.to_string_lossy(), "reason": "an output with this stamp and region exists"}),
            );
        } else if !args.quiet {
            errln!("skipped {}: it holds this render already (same stamp and region)", gpurt::console::shown(&output));
        }
        return Ok(());
    }
    if jsonl {
        let r = meta.region;
        event(serde_json::json!({
            "event": "started", "output": output.to_string_lossy(), "region": [r.x0, r.y0, r.x1, r.y1],
            "width": settings.width, "height": settings.height, "samples": settings.samples, "stamp": meta.stamp,
        }));
    }
    exit_cleanly_on_signals();
    let show_progress = !args.quiet && std::io::stderr().is_terminal();
    let mut progress = |done: u32, total: u32| {
        if jsonl {
            event(serde_json::json!({"event": "progress", "done": done, "total": total}));
        } else if show_progress && total > 1 {
            // The GPU's bands; the f64 reference's rows (or runs of listed pixels), as a share.
            if args.cpu {
                errs!("\rrendering: {}%", u64::from(done) * 100 / u64::from(total));
            } else {
                errs!("\rrendering: band {done}/{total}");
            }
            if done == total {
                errs!("\r\x1b[K");
            }
            let _ = std::io::stderr().flush();
        }
    };
    let mut out = renderer.render(&scene, &opts, &mut progress)?;
    if args.repeat > 1 {
        let mut times = vec![out.trace_time];
        for _ in 1..args.repeat {
            times.push(renderer.render(&scene, &opts, &mut |_, _| {})?.trace_time);
        }
        times.sort();
        out.trace_time = times[times.len() / 2];
    }
    let s = out.stats;
    warn_status(&s);
    for note in out.kernel.iter().flat_map(|k| &k.notes) {
        errln!("note: {note}");
    }
    let aovs = save_outputs(&out.image, out.aov.as_deref(), &output, &meta, &args.aov)?;
    if jsonl {
        let bytes = std::fs::read(&output)
            .map_err(|source| gpurt::Error::from(gpurt::image_io::OutputError::Io { path: output.clone(), source }))?;
        let sha256 = gpurt::tiles::hex(&sha2::Sha256::digest(&bytes));
        event(
            serde_json::json!({"event": "done", "output": output.to_string_lossy(), "sha256": sha256, "seconds": start.elapsed().as_secs_f64()}),
        );
    }
    let total = start.elapsed();
    let n_pixels = u64::from(out.image.width) * u64::from(out.image.height);
    let size = match opts.region {
        Some(r) => format!("region {r} of {}x{}", settings.width, settings.height),
        None => format!("{}x{}", settings.width, settings.height),
    };
    if let (false, Some(b)) = (args.quiet, &out.bvh) {
        errln!(
            "BVH: {} nodes over {} primitives ({:.1} MiB), built in {:.0} ms",
            b.n_nodes,
            b.n_prims,
            b.bytes as f64 / (1 << 20) as f64,
            b.build_time.as_secs_f64() * 1e3
        );
    }
    if !args.quiet && args.cpu {
        report_aovs(&aovs, args.quiet);
        errln!(
            "wrote {} ({}, {}, depth {}) in {:.0} ms with the f64 CPU reference: {} rays, {} cut at the depth cap",
            gpurt::console::shown(&output),
            size,
            sampling(&settings, out.n_refined, n_pixels, opts.sample_range),
            settings.max_depth,
            total.as_secs_f64() * 1e3,
            s.n_rays,
            s.n_depth_cap
        );
    } else if !args.quiet {
        report_aovs(&aovs, args.quiet);
        let mrays = s.n_rays as f64 / out.trace_time.as_secs_f64().max(1e-9) / 1e6;
        let cut = if settings.cutoff > 0.0 { format!(", {} below the cut-off", s.n_cutoff) } else { String::new() };
        errln!(
            "wrote {} ({}, {}, depth {}) in {:.0} ms: trace {:.1} ms ({}), {} rays ({mrays:.1} Mrays/s), \
             {} cut at the depth cap{cut}, on {}",
            gpurt::console::shown(&output),
            size,
            sampling(&settings, out.n_refined, n_pixels, opts.sample_range),
            settings.max_depth,
            total.as_secs_f64() * 1e3,
            out.trace_time.as_secs_f64() * 1e3,
            out.trace_timer,
            s.n_rays,
            s.n_depth_cap,
            renderer.device()
        );
    }
    if args.stats_json {
        let json = serde_json::json!({
            "total_s": total.as_secs_f64(),
            "prepare_s": out.prepare_time.as_secs_f64(),
            "device_s": out.device_time.as_secs_f64(),
            "compile_s": out.compile_time.as_secs_f64(),
            "render_s": out.total_time.as_secs_f64(),
            "trace_s": out.trace_time.as_secs_f64(),
            "trace_timer": out.trace_timer,
            "rays": s.n_rays,
            "nan": s.n_nan,
            "stack_overflow": s.n_stack_overflow,
            "depth_cap": s.n_depth_cap,
            // Rays not traced below the cut-off; `cutoff` is the same count under its first name.
            "cut_rays": s.n_cutoff,
            "cutoff": s.n_cutoff,
            "bvh_build_s": out.bvh.map_or(0.0, |b| b.build_time.as_secs_f64()),
            "bvh_nodes": out.bvh.map_or(0, |b| b.n_nodes),
            "bvh_overflow": s.n_bvh_overflow,
            "weight_range": s.n_weight_range,
            "refined": out.n_refined,
            "adapter": renderer.device(),
            "counts": out.kernel.as_ref().map(|k| k.counts),
            "scene_tables": out.kernel.as_ref().map(|k| k.scene_tables),
            "driver_class": out.kernel.as_ref().map(|k| k.driver),
            "pipeline_cache": out.kernel.as_ref().map(|k| k.pipeline_cache),
            "lavapipe_vector_bits": std::env::var("LP_NATIVE_VECTOR_WIDTH").ok(),
        });
        outln!("{json}");
    }
    fail_on_non_finite(&s)
}

fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let moved = [
        (args.watch, "--watch", "watch-latency"),
        (args.meshes, "--meshes", "meshes"),
        (args.sweep, "--sweep", "sweep"),
        (args.pov_dir.is_some(), "--pov-dir", "bench"),
    ];
    // `--no-povray` is accepted and changes nothing: gpurt bench never runs POV-Ray.
    let _ = args.no_povray;
    if let Some((_, flag, task)) = moved.iter().find(|m| m.0) {
        errln!("error: `gpurt bench {flag}` moved out of the binary: run `cargo xtask {task}` in a gpurt source checkout");
        std::process::exit(2);
    }
    let scene = gpurt::load_scene(args.scene.as_deref())?;
    let opts = RenderOptions { overrides: args.settings.overrides(), ..Default::default() };
    let renderer = Renderer::gpu(ShaderSource::Embedded);
    let start = Instant::now();
    let first = renderer.render(&scene, &opts, &mut |_, _| {})?;
    let first_s = start.elapsed().as_secs_f64();
    let (mut render, mut trace) = (Vec::new(), Vec::new());
    for _ in 0..args.runs {
        let out = renderer.render(&scene, &opts, &mut |_, _| {})?;
        render.push(out.total_time.as_secs_f64());
        trace.push(out.trace_time.as_secs_f64());
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (render, trace) = (median(render), median(trace));
    let r = opts.overrides.applied(&scene.render);
    let name = args.scene.as_ref().map_or("showcase (embedded)".into(), |p| gpurt::console::shown(p));
    outln!("{name}, {}x{}, {} spp, depth {}, on {}", r.width, r.height, r.samples, r.max_depth, renderer.device());
    outln!("| | ms |");
    outln!("|---|---:|");
    outln!("| first render (device, pipeline {:.0} ms, trace) | {:.1} |", first.compile_time.as_secs_f64() * 1e3, first_s * 1e3);
    outln!("| render, median of {} (prepare, upload, trace, readback) | {:.1} |", args.runs, render * 1e3);
    outln!("| trace, median ({}) | {:.1} |", first.trace_timer, trace * 1e3);
    outln!("{} rays, {:.1} Mrays/s", first.stats.n_rays, first.stats.n_rays as f64 / trace.max(1e-9) / 1e6);
    Ok(())
}

/// "4 spp", or "adaptive: 16 spp at 3.1% of pixels" (of the `n_pixels` rendered: a tile's own).
fn sampling(r: &gpurt::scene::RenderSettings, n_refined: u64, n_pixels: u64, range: Option<(u32, u32)>) -> String {
    match r.adaptive {
        Some(a) => format!(
            "adaptive: {} spp at {:.1}% of pixels, {} elsewhere (threshold {})",
            a.max_samples,
            100.0 * n_refined as f64 / n_pixels.max(1) as f64,
            a.min_samples,
            a.threshold
        ),
        // A partial holds some of the pattern's samples, not all of them.
        None => match range {
            Some((begin, end)) => format!("samples {begin}..{end} of {} spp", r.samples),
            None => format!("{} spp", r.samples),
        },
    }
}

fn report_aovs(paths: &[PathBuf], quiet: bool) {
    if !quiet {
        for p in paths {
            errln!("wrote {}", gpurt::console::shown(p));
        }
    }
}

fn default_output(scene: Option<&std::path::Path>) -> PathBuf {
    let stem = scene.and_then(|p| p.file_stem()).map_or("showcase".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.png"))
}

fn watch(args: WatchArgs) -> anyhow::Result<()> {
    let output = args.output.clone().unwrap_or_else(|| default_output(Some(&args.scene)));
    // A scene that is missing (or no regular file) at the start is an input error; later, while
    // watching, it may come and go.
    if let Err(e) = gpurt::limits::check_regular_file(&args.scene) {
        return Err(gpurt::Error::from(gpurt::scene::SceneError {
            file: gpurt::console::shown(&args.scene),
            line: 0,
            column: 0,
            message: format!("scene file: {e}"),
        })
        .into());
    }
    gpurt::image_io::check_output(&output, std::slice::from_ref(&args.scene)).map_err(gpurt::Error::from)?;
    let shaders = match (&args.shaders, gpurt::shader::repo_shader_dir()) {
        (Some(dir), _) => ShaderSource::Dir(dir.clone()),
        (None, Some(dir)) => ShaderSource::Dir(dir),
        (None, None) => {
            errln!("note: using the embedded shaders (not watched); pass --shaders DIR to edit shaders");
            ShaderSource::Embedded
        }
    };
    if let ShaderSource::Dir(dir) = &shaders {
        anyhow::ensure!(
            dir.join(gpurt::shader::KERNEL).is_file(),
            "{}: no {} in this folder",
            gpurt::console::shown(dir),
            gpurt::shader::KERNEL
        );
    }
    let renderer = Renderer::gpu(shaders);
    let ctx = renderer.open()?;
    let (tx, rx) = std::sync::mpsc::channel();
    let quit = tx.clone();
    ctrlc::set_handler(move || {
        let _ = quit.send(gpurt::watch::Message::Quit);
    })
    .context("installing the Ctrl-C handler")?;
    errln!(
        "watching {} (Ctrl-C to stop) on {}",
        gpurt::console::shown(&args.scene),
        ctx.map_or_else(String::new, |c| describe(&c.info))
    );
    let opts = gpurt::watch::WatchOptions {
        scene: args.scene.clone(),
        output: output.clone(),
        overrides: args.settings.overrides(),
        scale: args.scale,
    };
    // SIGTERM (a scheduler's stop) removes a temporary file mid-save and exits 143; Ctrl-C
    // stops between renders.
    exit_cleanly_on(&[signal_hook::consts::SIGTERM]);
    let written = gpurt::watch::run(&renderer, opts, tx, rx)?;
    errln!("stopped; {}", gpurt::watch::last_image(&output, written));
    // Stopped by Ctrl-C: 130, as render exits.
    std::process::exit(130)
}

fn compare(args: CompareArgs) -> anyhow::Result<()> {
    if let Some(d) = &args.diff {
        gpurt::image_io::check_output(d, &[args.a.clone(), args.b.clone()]).map_err(gpurt::Error::from)?;
        exit_cleanly_on_signals();
    }
    let (a, b) = aligned(compare_input(&args.a)?, compare_input(&args.b)?, &args.a, &args.b)?;
    let c = gpurt::compare::compare(&a, &b).map_err(gpurt::Error::from)?;
    if let Some(d) = &args.diff {
        gpurt::image_io::COMMITS.next_are_last();
        gpurt::image_io::save_diff(&gpurt::compare::diff8(&a, &b), a.width, a.height, d).map_err(gpurt::Error::from)?;
    }
    if args.json {
        outln!("{}", c.to_json());
    } else {
        outln!("{c}");
    }
    Ok(())
}

/// An image for `compare`: a gpurt tile (a region of a larger render, or a partial) as its own
/// pixels with its placement; any other image whole. Warns of partials and non-finite pixels.
fn compare_input(path: &std::path::Path) -> anyhow::Result<(gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>)> {
    let tile = gpurt::image_io::read_tile_info(path)
        .ok()
        .filter(|i| i.region != gpurt::tiles::Region::full(i.width, i.height) || i.samples.is_some());
    let (image, info) = match tile {
        Some(_) => {
            let (info, image) = gpurt::image_io::load_tile(path).map_err(gpurt::Error::from)?;
            (image, Some(info))
        }
        None => (gpurt::image_io::load(path).map_err(gpurt::Error::from)?, None),
    };
    if let Some((b, e, n)) = info.as_ref().and_then(|i| i.samples) {
        errln!(
            "warning: {} is a partial (samples {b}..{e} of {n}): its pixels are those samples' sum over {n}",
            gpurt::console::shown(path)
        );
    }
    let bad = image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count();
    if bad > 0 {
        errln!("warning: {} has {bad} non-finite pixels", gpurt::console::shown(path));
    }
    Ok((image, info))
}

/// The two images over the same pixels: two tiles of one region as they are, a tile against the
/// same crop of a full image of its render's size; anything else is an input error naming both.
fn aligned(
    a: (gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>),
    b: (gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>),
    a_path: &std::path::Path,
    b_path: &std::path::Path,
) -> anyhow::Result<(gpurt::image_io::Image, gpurt::image_io::Image)> {
    let refuse = |message: String| -> anyhow::Error {
        gpurt::Error::from(gpurt::image_io::OutputError::Input { path: a_path.to_path_buf(), message }).into()
    };
    match (&a.1, &b.1) {
        (Some(ta), Some(tb)) if ta.region != tb.region || (ta.width, ta.height) != (tb.width, tb.height) => Err(refuse(format!(
            "{} holds region {} of {}x{}, {} region {} of {}x{}: compare tiles of one region",
            gpurt::console::shown(a_path),
            ta.region,
            ta.width,
            ta.height,
            gpurt::console::shown(b_path),
            tb.region,
            tb.width,
            tb.height
        ))),
        (Some(t), None) | (None, Some(t)) => {
            let a_is_tile = a.1.is_some();
            let (full, full_path, tile_path) = if a_is_tile { (&b.0, b_path, a_path) } else { (&a.0, a_path, b_path) };
            if (full.width, full.height) != (t.width, t.height) {
                return Err(refuse(format!(
                    "{} is region {} of a {}x{} render, {} is {}x{}: compare a tile with the full render it is part of",
                    gpurt::console::shown(tile_path),
                    t.region,
                    t.width,
                    t.height,
                    gpurt::console::shown(full_path),
                    full.width,
                    full.height
                )));
            }
            let cropped = full.crop(t.region);
            Ok(if a_is_tile { (a.0, cropped) } else { (cropped, b.0) })
        }
        _ => Ok((a.0, b.0)),
    }
}

fn warm(args: WarmArgs) -> anyhow::Result<()> {
    let renderer = Renderer::gpu(ShaderSource::Embedded);
    let opts = RenderOptions { overrides: args.settings.overrides(), ..Default::default() };
    let scenes: Vec<Option<&std::path::Path>> =
        if args.scenes.is_empty() { vec![None] } else { args.scenes.iter().map(|p| Some(p.as_path())).collect() };
    for path in scenes {
        let scene = gpurt::load_scene(path)?;
        let name = path.map_or("the built-in showcase".into(), gpurt::console::shown);
        if let Some((report, time)) = renderer.warm(&scene, &opts)? {
            for note in &report.notes {
                errln!("note: {note}");
            }
            let how =
                if time.is_zero() { "compiled already in this run".to_string() } else { format!("{:.2} s", time.as_secs_f64()) };
            outln!("{name}: {how} ({} counts, pipeline cache {})", report.counts, report.pipeline_cache);
        }
    }
    outln!("on {}", renderer.device());
    match gpurt::gpu::pipeline_cache::dir() {
        Some(dir) => outln!("gpurt's pipeline cache: {}", gpurt::console::shown(&dir)),
        None => outln!("gpurt's pipeline cache: off"),
    }
    if let Some(dir) = mesa_shader_cache_dir() {
        outln!("Mesa's shader cache (lavapipe keeps its compiled kernels there): {}", gpurt::console::shown(&dir));
    }
    Ok(())
}

/// Where Mesa keeps its shader cache (what lavapipe's compiled kernels are kept in), unless
/// `MESA_SHADER_CACHE_DISABLE` turns it off.
fn mesa_shader_cache_dir() -> Option<PathBuf> {
    use gpurt::gpu::pipeline_cache::{cache_home, env_path};
    if std::env::var("MESA_SHADER_CACHE_DISABLE").is_ok_and(|v| v == "true" || v == "1") {
        return None;
    }
    Some(env_path("MESA_SHADER_CACHE_DIR").or_else(cache_home)?.join("mesa_shader_cache"))
}

fn info() -> anyhow::Result<()> {
    let adapters = gpurt::gpu::list_adapters();
    outln!("adapters wgpu sees (WGPU_BACKEND={}):", std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "unset".into()));
    for (i, a) in adapters.iter().enumerate() {
        outln!("  {i}: {} — driver {} {}", describe(a), a.driver, a.driver_info);
    }
    if adapters.is_empty() {
        outln!("  none");
    }
    let ctx = GpuContext::new().map_err(gpurt::Error::from).context("choosing an adapter")?;
    let l = ctx.limits();
    outln!("chosen: {}", describe(&ctx.info));
    outln!("  timestamp queries: {}", if ctx.timestamps { "yes" } else { "no" });
    outln!("  max storage buffer binding: {} MiB", l.max_storage_buffer_binding_size >> 20);
    outln!("  max buffer size: {} MiB", l.max_buffer_size >> 20);
    outln!("  max storage buffers per stage: {}", l.max_storage_buffers_per_shader_stage);
    outln!("  max workgroups per dimension: {}", l.max_compute_workgroups_per_dimension);
    outln!("  max invocations per workgroup: {}", l.max_compute_invocations_per_workgroup);
    let features = ctx.adapter.features();
    outln!("  pipeline cache: {}", if ctx.pipeline_cache { "yes" } else { "no" });
    outln!("  ray queries: {}", if features.contains(wgpu::Features::EXPERIMENTAL_RAY_QUERY) { "yes" } else { "no" });
    let class = gpurt::gpu::tuning::DriverClass::of(&ctx.info);
    outln!("  defaults chosen for: {}", class.name());
    if class == gpurt::gpu::tuning::DriverClass::OldLavapipe {
        outln!(
            "note: this lavapipe ({}) is old and slow: Mesa 25 traces 4-7x faster. Debian 12: \
             `apt-get install -t bookworm-backports mesa-vulkan-drivers`; Debian 13 and Ubuntu 24.04 ship it (README.md)",
            ctx.info.driver_info
        );
    }
    Ok(())
}
