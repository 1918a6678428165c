//! What a render returns on either path (GPU or f64 CPU reference): the image, the status counters, the diagnostic buffers and timings.

use crate::image_io::Image;
use std::time::Duration;

/// The diagnostic images (`--aov`): name and channel of the diagnostic buffer (see `aov` in
/// shaders/common.wgsl).
pub const AOVS: [(&str, usize); 4] = [("hit_id", 0), ("shadow", 1), ("depth", 2), ("cut", 3)];

/// What the status buffer counted, summed over all bands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderStats {
    pub n_nan: u64,
    pub n_stack_overflow: u64,
    pub n_depth_cap: u64,
    pub n_rays: u64,
    pub n_cutoff: u64,
    pub n_bvh_overflow: u64,
    /// Spawned rays whose weight left [0, 1] (energy created: a bug).
    pub n_weight_range: u64,
}

impl RenderStats {
    /// The counts that mean a bug (non-finite pixels, stack overflows, ray weights out of range),
    /// as one phrase, or None when all are zero.
    pub fn bugs(&self) -> Option<String> {
        (self.n_nan > 0 || self.n_stack_overflow > 0 || self.n_bvh_overflow > 0 || self.n_weight_range > 0).then(|| {
            format!(
                "{} non-finite pixels, {} stack overflows, {} BVH stack overflows, {} ray weights outside [0, 1]",
                self.n_nan, self.n_stack_overflow, self.n_bvh_overflow, self.n_weight_range
            )
        })
    }
}

impl std::ops::AddAssign for RenderStats {
    fn add_assign(&mut self, o: RenderStats) {
        self.n_nan += o.n_nan;
        self.n_stack_overflow += o.n_stack_overflow;
        self.n_depth_cap += o.n_depth_cap;
        self.n_rays += o.n_rays;
        self.n_cutoff += o.n_cutoff;
        self.n_bvh_overflow += o.n_bvh_overflow;
        self.n_weight_range += o.n_weight_range;
    }
}

/// The BVH a render traced through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BvhSummary {
    pub n_nodes: usize,
    pub n_prims: usize,
    /// Bytes of the tree the renderer walks (the GPU's packed nodes and primitive list, or the
    /// CPU reference's exact tree).
    pub bytes: usize,
    pub build_time: Duration,
    /// Instances in the top level, and the shared meshes' levels under it (`bytes` and
    /// `n_nodes` include theirs).
    pub n_instances: usize,
    pub n_meshes: usize,
}

/// How the GPU path ran a render: the choices made for its driver and what the caches did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KernelReport {
    /// "constant" or "uniform" primitive counts (`Features::uniform_counts`).
    pub counts: &'static str,
    /// "uniform" or "storage" small per-object tables (`Features::uniform_scene`).
    pub scene_tables: &'static str,
    /// The driver class the defaults were chosen for (`gpu::tuning::DriverClass::name`).
    pub driver: &'static str,
    /// gpurt's pipeline cache file: "hit", "miss", "off", "unsupported", or "memory" when the
    /// renderer had compiled the variant already.
    pub pipeline_cache: &'static str,
    /// Cache files that could not be used or written (the render went on without them).
    pub notes: Vec<String>,
    /// "hardware" (the driver's acceleration structure, `HAS_RAY_QUERY`) or "software".
    pub accel: &'static str,
}

pub struct RenderOutput {
    pub image: Image,
    pub stats: RenderStats,
    /// The diagnostic buffers (`AOVS`), when the options asked for them.
    pub aov: Option<Vec<[f32; 4]>>,
    /// Time inside the tracing passes (GPU timestamps), or wall time around dispatch and wait.
    pub trace_time: Duration,
    pub trace_timer: &'static str,
    /// The render proper: uploads, every band, readback (on the CPU: every row).
    pub total_time: Duration,
    /// Checks, f64 preparation (BVH build included) and f32 packing, before `total_time`.
    pub prepare_time: Duration,
    /// Opening the device, or waiting for `Renderer::open` on another thread to open it, when
    /// this render did (the first on a renderer).
    pub device_time: Duration,
    /// Pipeline creation for this render (zero when the variant was cached).
    pub compile_time: Duration,
    /// Building the driver's acceleration structure (zero on the software path).
    pub accel_build_time: Duration,
    pub n_bands: u32,
    pub bvh: Option<BvhSummary>,
    /// Bytes of the scene's buffers the GPU render uploaded (its variant's bindings; 0 on the
    /// CPU reference).
    pub scene_bytes: u64,
    /// Pixels adaptive sampling refined (0 for uniform sampling).
    pub n_refined: u64,
    /// The GPU path's choices and caches (None on the CPU).
    pub kernel: Option<KernelReport>,
}
