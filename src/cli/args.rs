//! The command line's arguments: clap's types, their value parsers, and what they mean to the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "gpurt", version, about = "A Whitted ray tracer running in a WGSL compute shader (wgpu)")]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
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
    /// A window showing the render as it converges: drag to orbit (left) or pan (right), wheel
    /// to dolly; S saves, P prints the camera as scene TOML, R resets it, Escape or Q quits.
    View(ViewArgs),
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
pub(crate) struct AssembleArgs {
    /// The full image (.png or .exr), written atomically.
    pub(crate) output: PathBuf,
    /// The tiles, in any order.
    #[arg(required = true, value_name = "TILE")]
    pub(crate) tiles: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub(crate) struct MergeArgs {
    /// The merged render (.png or .exr), written atomically.
    pub(crate) output: PathBuf,
    /// The partials, in any order.
    #[arg(required = true, value_name = "PARTIAL")]
    pub(crate) partials: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// Scene file (TOML); without it the embedded showcase.
    pub(crate) scene: Option<PathBuf>,
    /// Renders after the first (medians are reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) runs: u32,
    #[command(flatten)]
    pub(crate) settings: Settings,
    /// Moved: `cargo xtask watch-latency`.
    #[arg(long, hide = true)]
    pub(crate) watch: bool,
    /// Moved: `cargo xtask meshes`.
    #[arg(long, hide = true)]
    pub(crate) meshes: bool,
    /// Moved: `cargo xtask sweep`.
    #[arg(long, hide = true)]
    pub(crate) sweep: bool,
    /// Moved: `cargo xtask bench --pov-dir DIR`.
    #[arg(long, hide = true)]
    pub(crate) pov_dir: Option<PathBuf>,
    /// Accepted for old scripts: gpurt bench never runs POV-Ray (`cargo xtask bench` does).
    #[arg(long, hide = true)]
    pub(crate) no_povray: bool,
}

#[derive(clap::Args)]
pub(crate) struct CompareArgs {
    /// Reference image.
    pub(crate) a: PathBuf,
    /// Test image.
    pub(crate) b: PathBuf,
    /// Write the per-pixel difference (largest channel, 8-bit units ×8) as an image.
    #[arg(long)]
    pub(crate) diff: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
}

/// Render settings that override the scene's `[render]` table.
#[derive(clap::Args, Clone)]
pub(crate) struct Settings {
    /// Image width in pixels, 1..=65536 (gpurt::limits::MAX_DIMENSION).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_DIMENSION as i64))]
    pub(crate) width: Option<u32>,
    /// Image height in pixels, 1..=65536.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_DIMENSION as i64))]
    pub(crate) height: Option<u32>,
    /// Samples per pixel, 1..=65536 (stratified jitter; 1 = pixel centre).
    #[arg(long, alias = "samples", value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    pub(crate) spp: Option<u32>,
    /// Reflection/refraction depth cap, 0..=10 (gpurt::scene::MAX_DEPTH).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=gpurt::scene::MAX_DEPTH as i64))]
    pub(crate) max_depth: Option<u32>,
    /// Throughput cut-off in [0, 1): secondary rays weighing less are not traced (return the
    /// background); each cut ray changes its pixel by at most weight × the largest radiance.
    /// Default: the scene's, else 1/255 (POV-Ray's adc_bailout); 0 traces every ray.
    #[arg(long, value_parser = parse_cutoff)]
    pub(crate) cutoff: Option<f64>,
    /// Anti-aliasing: `uniform` (--spp samples at every pixel) or `adaptive` (one sample at each
    /// pixel centre, or --spp-min, then --spp-max where a neighbour differs by more than
    /// --aa-threshold).
    /// Default: the scene's (`samples = "adaptive"`), else uniform.
    #[arg(long, value_enum)]
    pub(crate) aa: Option<AaArg>,
    /// Adaptive: the largest channel difference (sRGB, 0..1) between neighbouring pixels that
    /// sends both to refinement (default 0.1).
    #[arg(long, value_parser = parse_unit)]
    pub(crate) aa_threshold: Option<f64>,
    /// Adaptive: samples of a refined pixel (default 16).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    pub(crate) spp_max: Option<u32>,
    /// Adaptive: samples of the first pass at every pixel, below --spp-max (default 1, the
    /// centre). More find the edges and texture detail one centre sample misses.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=gpurt::limits::MAX_SAMPLES as i64))]
    pub(crate) spp_min: Option<u32>,
    /// Acceleration structure on the GPU: `hardware` (the driver's, through ray queries: an
    /// error where the adapter has none, see `gpurt info`), `software` (gpurt's BVH walked in the
    /// kernel) or `auto` (whichever measured faster for the adapter: BENCHMARKS.md).
    /// Default: the scene's `accel`, else auto.
    #[arg(long, value_enum)]
    pub(crate) accel: Option<AccelArg>,
    /// Shadows of glass: `opaque` (a shadow ray stops at glass) or `filter` (it passes on,
    /// tinted where it enters glass and weighted by 1 − Fresnel reflectance at each surface it
    /// crosses, unbent: POV-Ray's filter). Default: the scene's `glass_shadows`, else opaque.
    #[arg(long, value_enum)]
    pub(crate) glass_shadows: Option<GlassShadowsArg>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum GlassShadowsArg {
    Opaque,
    Filter,
}

impl From<GlassShadowsArg> for gpurt::scene::GlassShadows {
    fn from(a: GlassShadowsArg) -> Self {
        match a {
            GlassShadowsArg::Opaque => gpurt::scene::GlassShadows::Opaque,
            GlassShadowsArg::Filter => gpurt::scene::GlassShadows::Filter,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum AccelArg {
    Auto,
    Hardware,
    Software,
}

impl From<AccelArg> for gpurt::scene::AccelChoice {
    fn from(a: AccelArg) -> Self {
        match a {
            AccelArg::Auto => gpurt::scene::AccelChoice::Auto,
            AccelArg::Hardware => gpurt::scene::AccelChoice::Hardware,
            AccelArg::Software => gpurt::scene::AccelChoice::Software,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum AaArg {
    Uniform,
    Adaptive,
}

impl Settings {
    pub(crate) fn overrides(&self) -> gpurt::Overrides {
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
            accel: self.accel.map(Into::into),
            glass_shadows: self.glass_shadows.map(Into::into),
        }
    }
}

#[derive(clap::Args)]
pub(crate) struct WatchArgs {
    /// Scene file (TOML).
    pub(crate) scene: PathBuf,
    /// Output image, rewritten atomically after every good render. Default: <scene name>.png.
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,
    /// Shader folder to read and watch (default: the repository's shaders/ when run from a
    /// source checkout, else the embedded shaders, unwatched).
    #[arg(long)]
    pub(crate) shaders: Option<PathBuf>,
    /// Scale the scene's image size by this factor for a faster preview.
    #[arg(long, default_value_t = 1.0, value_parser = parse_scale)]
    pub(crate) scale: f64,
    #[command(flatten)]
    pub(crate) settings: Settings,
}

#[derive(clap::Args)]
pub(crate) struct ViewArgs {
    /// Scene file (TOML, or a glTF file); none: the built-in showcase.
    pub(crate) scene: Option<PathBuf>,
    /// Where the save key writes (PNG or EXR by extension). Default: <scene name>.png.
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,
    /// Read shaders from this directory instead of the embedded copies.
    #[arg(long)]
    pub(crate) shaders: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) settings: Settings,
}

#[derive(clap::Args)]
pub(crate) struct WarmArgs {
    /// Scene files (TOML); none: the built-in showcase.
    pub(crate) scenes: Vec<PathBuf>,
    #[command(flatten)]
    pub(crate) settings: Settings,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum CountsArg {
    Auto,
    Constant,
    Uniform,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum TablesArg {
    Auto,
    Uniform,
    Storage,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum BvhArg {
    Auto,
    Always,
    Never,
}

#[derive(clap::Args, Clone)]
pub(crate) struct RenderArgs {
    /// Scene file (TOML); without it the embedded showcase scene is rendered.
    pub(crate) scene: Option<PathBuf>,
    /// Output image; the extension (.png or .exr) picks the format. Default: <scene name>.png.
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) settings: Settings,
    /// Read shaders from this directory instead of the embedded copies.
    #[arg(long)]
    pub(crate) shaders: Option<PathBuf>,
    /// Render with the f64 CPU reference instead of the GPU (no GPU or driver needed).
    #[arg(long)]
    pub(crate) cpu: bool,
    /// Diagnostic images written beside the output as <output stem>.<name>.exr: hit_id (primary
    /// prim index, -1 = miss), shadow (share of lit-side lights visible at the primary hit, -1 =
    /// none), depth (deepest ray traced), cut (weight the depth cap and cut-off dropped, an upper
    /// bound on the truncation in radiance units); comma-separated, or `all`.
    #[arg(long, value_delimiter = ',', value_parser = ["hit_id", "shadow", "depth", "cut", "all"])]
    pub(crate) aov: Vec<String>,
    /// Acceleration structure: `auto` (a BVH for meshes or more than 32 primitives), `always`,
    /// or `never` (test every primitive: a debug option).
    #[arg(long, value_enum, default_value_t = BvhArg::Auto)]
    pub(crate) bvh: BvhArg,
    /// Primitive counts in a kernel without a BVH: `constant` (pipeline constants: loops unrolled,
    /// a faster trace, a recompile when a primitive is added), `uniform` (read at run time: one
    /// kernel for all scenes with the same features), or `auto` (constant, except on lavapipe
    /// before Mesa 23 below 3·2^20 pixel-samples). The same pixels either way.
    #[arg(long, value_enum, default_value_t = CountsArg::Auto)]
    pub(crate) counts: CountsArg,
    /// Where the kernel reads materials, lights, spheres, polygons, their triangles and texture
    /// infos: `uniform` (64 KiB uniform arrays, where they fit: on lavapipe a faster compile and
    /// trace), `storage`, or `auto` (uniform on lavapipe). The same pixels either way.
    #[arg(long, value_enum, default_value_t = TablesArg::Auto)]
    pub(crate) scene_tables: TablesArg,
    /// Print nothing but warnings (about the scene and the render's status) and errors: no
    /// progress, no mesh, BVH or timing lines.
    #[arg(short, long)]
    pub(crate) quiet: bool,
    /// Print one JSON line of timings and counters to stdout (for benchmarks).
    #[arg(long)]
    pub(crate) stats_json: bool,
    /// Trace the image this many times in one process (same device and pipeline) and report the
    /// median trace time: the steady state, without per-process start-up (benchmarks).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) repeat: u32,
    /// Render only this part of the full image: x0,y0,x1,y1, half-open pixel coordinates (row 0
    /// at the top). The output is a tile (PNG, or EXR with its data window) holding its place and
    /// the render's stamp, for `gpurt assemble`. Its pixels equal the same crop of a full render.
    #[arg(long, value_parser = gpurt::tiles::Region::parse, conflicts_with = "tile")]
    pub(crate) region: Option<gpurt::tiles::Region>,
    /// Render tile k of N (k from 0, e.g. `--tile $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`):
    /// full-width strips, tile k holding rows floor(k·height/N) to floor((k+1)·height/N).
    #[arg(long, value_parser = gpurt::tiles::parse_tile)]
    pub(crate) tile: Option<(u32, u32)>,
    /// Trace only samples a..b (half-open) of the `--spp` pattern and write their sum over the
    /// pattern's count, a partial for `gpurt merge` (an .exr output: linear float).
    #[arg(long, value_parser = parse_sample_range)]
    pub(crate) sample_range: Option<(u32, u32)>,
    /// The GPU to use: its number in `gpurt info`'s list, or part of its name (case-insensitive).
    /// On a cluster node with one GPU per task: `--adapter $SLURM_LOCALID`.
    #[arg(long, value_parser = gpurt::gpu::AdapterChoice::parse)]
    pub(crate) adapter: Option<gpurt::gpu::AdapterChoice>,
    /// Do nothing when the output already holds this render: a file written by gpurt with the same
    /// stamp (scene content, settings, gpurt version), region and samples. For re-submitted arrays.
    #[arg(long)]
    pub(crate) skip_existing: bool,
    /// Progress reports: `human` (a line on a terminal) or `jsonl` (one JSON object per line on
    /// stdout: started, progress, done with the output's sha256, skipped, error with the exit code).
    #[arg(long, value_enum, default_value_t = ProgressArg::Human)]
    pub(crate) progress: ProgressArg,
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum ProgressArg {
    Human,
    Jsonl,
}

impl From<BvhArg> for gpurt::BvhChoice {
    fn from(a: BvhArg) -> Self {
        match a {
            BvhArg::Auto => gpurt::BvhChoice::Auto,
            BvhArg::Always => gpurt::BvhChoice::Always,
            BvhArg::Never => gpurt::BvhChoice::Never,
        }
    }
}

impl From<CountsArg> for gpurt::CountsChoice {
    fn from(a: CountsArg) -> Self {
        match a {
            CountsArg::Auto => gpurt::CountsChoice::Auto,
            CountsArg::Constant => gpurt::CountsChoice::Constant,
            CountsArg::Uniform => gpurt::CountsChoice::Uniform,
        }
    }
}

impl From<TablesArg> for gpurt::TablesChoice {
    fn from(a: TablesArg) -> Self {
        match a {
            TablesArg::Auto => gpurt::TablesChoice::Auto,
            TablesArg::Uniform => gpurt::TablesChoice::Uniform,
            TablesArg::Storage => gpurt::TablesChoice::Storage,
        }
    }
}

/// A flag's value that does not parse or lies outside its range.
#[derive(Debug, thiserror::Error)]
pub(crate) enum ArgError {
    #[error("{0}")]
    Number(#[from] std::num::ParseFloatError),
    #[error("must be in {range}, got {value}")]
    Range { range: &'static str, value: f64 },
    #[error("`{0}`: expected a..b, whole numbers with a < b (samples a to b-1 of the pattern)")]
    SampleRange(String),
}

/// A number in [0, 1].
pub(crate) fn parse_unit(s: &str) -> Result<f64, ArgError> {
    let v = s.parse::<f64>()?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(ArgError::Range { range: "[0, 1]", value: v })
    }
}

/// A preview scale in (0, 16].
pub(crate) fn parse_scale(s: &str) -> Result<f64, ArgError> {
    let v = s.parse::<f64>()?;
    if v > 0.0 && v <= 16.0 {
        Ok(v)
    } else {
        Err(ArgError::Range { range: "(0, 16]", value: v })
    }
}

/// A cut-off in [0, 1), as a number or a fraction (`1/255`).
pub(crate) fn parse_cutoff(s: &str) -> Result<f64, ArgError> {
    let v: f64 = match s.split_once('/') {
        Some((a, b)) => a.trim().parse::<f64>()? / b.trim().parse::<f64>()?,
        None => s.parse()?,
    };
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(ArgError::Range { range: "[0, 1)", value: v })
    }
}

/// `a..b` (as `--sample-range` takes it).
pub(crate) fn parse_sample_range(text: &str) -> Result<(u32, u32), ArgError> {
    let bad = || ArgError::SampleRange(text.to_string());
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let (a, b) = (a.trim().parse::<u32>().map_err(|_| bad())?, b.trim().parse::<u32>().map_err(|_| bad())?);
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}
