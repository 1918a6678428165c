//! The tracing pipeline for one scene variant, and a render dispatched in bands of rows.

use super::accel::Accel;
use super::{gpu_timeout, GpuContext, GpuError};
use crate::encode::bindings::{Access, Binding};
use crate::encode::{Encoded, Params, Status};
use crate::image_io::Image;
use crate::output::{RenderOutput, RenderStats};
use crate::prepare::Features;
use crate::shader::Expanded;
use sha2::Digest;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use wgpu::util::DeviceExt;

/// `@workgroup_size` of shaders/trace.wgsl (checked by a test).
pub const WORKGROUP_SIZE: [u32; 2] = [8, 8];
const WORKGROUP_X: u32 = WORKGROUP_SIZE[0];
const WORKGROUP_Y: u32 = WORKGROUP_SIZE[1];
/// Pixel-samples per submission: keeps each submission short (GPU watchdogs). A band holds at
/// most this many pixels, so every dispatch is large (lavapipe's cost per dispatch is set by its
/// slowest workgroup: a 24-row band of the showcase costs 5× its share of a full-image pass), and
/// a band's samples go in submissions of as many passes as fit the budget.
const BAND_BUDGET: u64 = 1 << 20;
const PIXEL_BYTES: u64 = 16;
/// The WGSL name of the acceleration structure's binding (shaders/common.wgsl), which is no buffer.
pub const ACCEL: &str = "accel";

/// A compiled kernel variant for one scene's features and override constants.
pub struct Kernel {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    /// The bindings the kernel variant uses, with the numbers its WGSL gives them.
    bindings: Vec<(&'static Binding, u32)>,
    /// The number of the acceleration structure's binding (`HAS_RAY_QUERY`).
    accel_binding: Option<u32>,
    /// The variant's features (which tables are uniform arrays, `Binding::access_in`).
    features: Features,
    pub compile_time: Duration,
    /// What the pipeline cache file did for this compile.
    pub cache: CacheState,
    /// Pipeline cache files that could not be used or written (the render goes on).
    pub notes: Vec<String>,
}

/// What gpurt's pipeline cache (`gpu::pipeline_cache`) did for one compile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheState {
    /// `GPURT_PIPELINE_CACHE=off`, or no cache folder is known.
    Off,
    /// The adapter has no `PIPELINE_CACHE` feature (wgpu has it on Vulkan only).
    Unsupported,
    /// No usable file: compiled from scratch.
    Miss,
    /// The driver was given the data of an earlier compile.
    Hit,
}

impl CacheState {
    pub fn name(self) -> &'static str {
        match self {
            CacheState::Off => "off",
            CacheState::Unsupported => "unsupported",
            CacheState::Miss => "miss",
            CacheState::Hit => "hit",
        }
    }
}

/// The pipeline cache for one compile: its file, if one is used, what it did, and notes.
struct CacheUse {
    file: Option<CacheFile>,
    state: CacheState,
    notes: Vec<String>,
}

/// The wgpu cache made from one file, the file and its key, and the data it was made from
/// (empty on a miss).
struct CacheFile {
    cache: wgpu::PipelineCache,
    path: std::path::PathBuf,
    key: String,
    loaded: Vec<u8>,
}

impl CacheFile {
    /// Writes what the driver added to the cache (a hit returns what it was given: nothing to
    /// write); a note where that fails (the render goes on).
    fn store(&self) -> Option<String> {
        let data = self.cache.get_data().filter(|d| !d.is_empty() && *d != self.loaded)?;
        super::pipeline_cache::store(&self.path, &self.key, &data).err().map(|note| note.to_string())
    }
}

impl CacheUse {
    fn open(ctx: &GpuContext, variant: &str) -> CacheUse {
        let none = |state| CacheUse { file: None, state, notes: Vec::new() };
        if !ctx.pipeline_cache {
            return none(CacheState::Unsupported);
        }
        let Some(dir) = super::pipeline_cache::dir() else { return none(CacheState::Off) };
        let key = super::pipeline_cache::key(&ctx.info, variant);
        let path = super::pipeline_cache::path(&dir, &key);
        let mut notes = Vec::new();
        let loaded = super::pipeline_cache::load(&path, &key).unwrap_or_else(|note| {
            notes.push(note.to_string());
            None
        });
        let state = if loaded.is_some() { CacheState::Hit } else { CacheState::Miss };
        let desc = wgpu::PipelineCacheDescriptor { label: Some("gpurt"), data: loaded.as_deref(), fallback: true };
        // SAFETY: the data is what this adapter's driver returned for this key, checked whole
        // against its SHA-256 (`pipeline_cache::unpack`); wgpu checks its own header on top.
        let cache = unsafe { ctx.device.create_pipeline_cache(&desc) };
        CacheUse { file: Some(CacheFile { cache, path, key, loaded: loaded.unwrap_or_default() }), state, notes }
    }
}

/// Rows per band for this image on this device: at most `BAND_BUDGET` pixels and one storage
/// binding of framebuffer.
fn band_rows(ctx: &GpuContext, width: u32, height: u32) -> Result<u32, GpuError> {
    let limits = ctx.limits();
    let row_bytes = width as u64 * PIXEL_BYTES;
    let max_rows_binding =
        (limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) / row_bytes) as u32 / WORKGROUP_Y * WORKGROUP_Y;
    if max_rows_binding == 0 {
        let max_width = limits.max_storage_buffer_binding_size / (PIXEL_BYTES * WORKGROUP_Y as u64);
        return Err(GpuError::TooLarge {
            field: "width",
            value: width as u64,
            limit: format!("at most {max_width} for this adapter's storage buffers"),
        });
    }
    let budget_rows = (BAND_BUDGET / width as u64).max(1) as u32;
    let rows = budget_rows.clamp(WORKGROUP_Y, max_rows_binding.max(WORKGROUP_Y));
    let n_bands = height.div_ceil(rows);
    Ok(height.div_ceil(n_bands).div_ceil(WORKGROUP_Y) * WORKGROUP_Y)
}

/// Passes per submission for bands of `band_pixels` pixels.
fn passes_per_submission(band_pixels: u64, samples: u32) -> u32 {
    (BAND_BUDGET / band_pixels.max(1)).clamp(1, samples.max(1) as u64) as u32
}

/// `features` with the stacks that go to workgroup memory on this device (`HAS_WORKGROUP_STACK`,
/// `HAS_WORKGROUP_BVH_STACK`): on CPU adapters, where a private array indexed at run time
/// compiles to ladders (measured on lavapipe, BENCHMARKS.md); elsewhere not until measured, since
/// workgroup memory limits a GPU's occupancy. The BVH stack goes first (on the mesh scene it is
/// the larger part of the compile), the ray stack where room is left (lavapipe's 32 KiB hold
/// one of the two). GPURT_RAY_STACK=private or =workgroup overrides the choice (as far as the
/// device has room), for comparing.
pub fn workgroup_stacks(ctx: &GpuContext, features: Features) -> Features {
    let wanted = crate::env::get("GPURT_RAY_STACK")
        .and_then(|v| crate::env::ray_stack(&v))
        .unwrap_or(ctx.info.device_type == wgpu::DeviceType::Cpu);
    let mut room = if wanted { ctx.limits().max_compute_workgroup_storage_size } else { 0 };
    let mut out = features;
    if features.bvh && room >= crate::encode::WORKGROUP_BVH_STACK_BYTES {
        out.workgroup_bvh_stack = true;
        room -= crate::encode::WORKGROUP_BVH_STACK_BYTES;
    }
    // Its packed entries have no room for the instance a ray leaves.
    out.workgroup_stack = features.bounces && !features.instances && room >= crate::encode::WORKGROUP_STACK_BYTES;
    out
}

/// Checks that the adapter can render an image of this size (exit code 2 territory).
pub fn check_size(ctx: &GpuContext, width: u32, height: u32) -> Result<(), GpuError> {
    let max_groups = ctx.limits().max_compute_workgroups_per_dimension;
    for (field, value, group) in [("width", width, WORKGROUP_X), ("height", height, WORKGROUP_Y)] {
        if value.div_ceil(group) > max_groups {
            return Err(GpuError::TooLarge { field, value: value as u64, limit: format!("at most {}", max_groups * group) });
        }
    }
    let pixels = width as u64 * height as u64;
    if pixels > 1 << 30 {
        return Err(GpuError::TooLarge { field: "width × height", value: pixels, limit: "at most 2^30 pixels".into() });
    }
    band_rows(ctx, width, height).map(|_| ())
}

/// Runs `f` inside a validation error scope and returns its error, if any, as a pipeline error.
pub(super) fn scoped<T>(ctx: &GpuContext, f: impl FnOnce() -> T) -> Result<T, GpuError> {
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let value = f();
    match pollster::block_on(scope.pop()) {
        Some(e) => Err(GpuError::Pipeline(e.to_string())),
        None => Ok(value),
    }
}

/// Runtime checks wgpu adds to the kernel. GPURT_SHADER_CHECKS=bounds keeps buffer bounds checks,
/// =all also loop bounding; the default drops both. Dropping them is sound because every index the
/// kernel uses is bounded by host-validated data (counts are override constants equal to the buffer
/// lengths, material, triangle and texel indices are checked or clamped on the host or in the
/// kernel) and every loop is bounded (primitive counts, the ray tree by max_depth and STACK_SIZE).
fn runtime_checks() -> wgpu::ShaderRuntimeChecks {
    use crate::env::ShaderChecks;
    match crate::env::get("GPURT_SHADER_CHECKS").and_then(|v| crate::env::shader_checks(&v)) {
        Some(ShaderChecks::All) => wgpu::ShaderRuntimeChecks::checked(),
        Some(ShaderChecks::Bounds) => wgpu::ShaderRuntimeChecks { bounds_checks: true, ..wgpu::ShaderRuntimeChecks::unchecked() },
        None => wgpu::ShaderRuntimeChecks::unchecked(),
    }
}

impl Kernel {
    /// The scene data the kernel reads (a variant may leave a buffer of its features unread):
    /// (binding number, binding, contents).
    fn scene_data<'a>(&self, enc: &'a Encoded) -> Vec<(u32, &'static Binding, &'a [u8])> {
        self.bindings
            .iter()
            .filter(|(b, _)| b.scene)
            .filter_map(|(b, number)| enc.scene_bytes(b.name).map(|bytes| (*number, *b, bytes)))
            .collect()
    }

    /// The buffer of scene binding `b` holding `bytes` (zeros for a warm-up): a uniform table
    /// padded to its WGSL array's size, which the binding must cover.
    fn scene_buffer(&self, device: &wgpu::Device, b: &Binding, bytes: Option<&[u8]>, size: usize) -> wgpu::Buffer {
        let (usage, size) = match b.access_in(&self.features) {
            Access::Uniform => (wgpu::BufferUsages::UNIFORM, b.uniform_bytes()),
            // The triangles are also the vertices of the driver's structure (`gpu::accel`).
            _ if b.name == "triangles" && self.features.ray_query => {
                (wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::BLAS_INPUT, size)
            }
            _ => (wgpu::BufferUsages::STORAGE, size),
        };
        let Some(bytes) = bytes else {
            return device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(b.name),
                size: size as u64,
                usage,
                mapped_at_creation: false,
            });
        };
        let contents: std::borrow::Cow<[u8]> = if bytes.len() < size {
            let mut padded = bytes.to_vec();
            padded.resize(size, 0);
            padded.into()
        } else {
            bytes.into()
        };
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(b.name), contents: &contents, usage })
    }

    /// The number of the per-render binding `name`, if the variant uses it.
    fn number(&self, name: &str) -> Option<u32> {
        self.bindings.iter().find(|(b, _)| b.name == name).map(|(_, n)| *n)
    }

    /// Bind group entries: the per-render buffers by name, then the scene's, then the
    /// acceleration structure where the variant binds one.
    fn entries<'a>(
        &self,
        per_render: &[(&str, &'a wgpu::Buffer)],
        scene: &'a [(u32, wgpu::Buffer)],
        accel: Option<&'a Accel>,
    ) -> Vec<wgpu::BindGroupEntry<'a>> {
        let mut entries: Vec<wgpu::BindGroupEntry> = per_render
            .iter()
            .filter_map(|(name, buf)| {
                self.number(name).map(|binding| wgpu::BindGroupEntry { binding, resource: buf.as_entire_binding() })
            })
            .collect();
        entries.extend(
            scene.iter().map(|(binding, buf)| wgpu::BindGroupEntry { binding: *binding, resource: buf.as_entire_binding() }),
        );
        if let (Some(binding), Some(accel)) = (self.accel_binding, accel) {
            entries.push(wgpu::BindGroupEntry { binding, resource: accel.tlas.as_binding() });
        }
        entries
    }

    /// Compiles a validated variant (`bindings`: what naga found its entry point uses).
    pub fn new(ctx: &GpuContext, expanded: &Expanded, used: &[(String, u32)], encoded: &Encoded) -> Result<Self, GpuError> {
        let start = Instant::now();
        let accel_binding = used.iter().find(|(name, _)| name == ACCEL).map(|(_, n)| *n);
        let bindings: Vec<(&'static Binding, u32)> = used
            .iter()
            .filter(|(name, _)| name != ACCEL)
            .map(|(name, number)| {
                crate::encode::bindings::find(name).map(|b| (b, *number)).ok_or_else(|| {
                    GpuError::Pipeline(format!("the kernel binds `{name}`, which encode::bindings::BINDINGS does not list"))
                })
            })
            .collect::<Result<_, _>>()?;
        let overrides = encoded.overrides();
        let layout_entries = layout_entries(&bindings, accel_binding, &encoded.features);
        let variant = format!("{} {overrides:?}", crate::tiles::hex(&sha2::Sha256::digest(expanded.code.as_bytes())));
        let cache = CacheUse::open(ctx, &variant);
        let (pipeline, layout) = scoped(ctx, || {
            let layout = ctx
                .device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("scene"), entries: &layout_entries });
            let pipeline_layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("trace"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let desc = wgpu::ShaderModuleDescriptor {
                label: Some(crate::shader::KERNEL),
                source: wgpu::ShaderSource::Wgsl(expanded.code.as_str().into()),
            };
            let checks = runtime_checks();
            // SAFETY: see `runtime_checks`.
            let module = unsafe { ctx.device.create_shader_module_trusted(desc, checks) };
            let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("trace"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &overrides,
                    // Nothing reads workgroup memory it has not written (the stacks pop only what
                    // the same invocation pushed), so zeroing up to 30 KiB per workgroup is waste.
                    zero_initialize_workgroup_memory: false,
                },
                cache: cache.file.as_ref().map(|f| &f.cache),
            });
            (pipeline, layout)
        })?;
        let mut kernel = Kernel {
            pipeline,
            layout,
            bindings,
            accel_binding,
            features: encoded.features,
            compile_time: Duration::ZERO,
            cache: cache.state,
            notes: cache.notes,
        };
        kernel.warm_up(ctx, encoded)?;
        kernel.compile_time = start.elapsed();
        if let Some(f) = &cache.file {
            kernel.notes.extend(f.store());
        }
        Ok(kernel)
    }

    /// Drivers may compile at the first dispatch (lavapipe runs LLVM then): dispatch once now, on
    /// small zeroed stand-ins for the scene's buffers and a band of height 0 (no invocation does
    /// any work), so that cost counts as pipeline creation, not as the first render.
    fn warm_up(&self, ctx: &GpuContext, enc: &Encoded) -> Result<(), GpuError> {
        let device = &ctx.device;
        let zeroed = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        let params = Params { band_height: 0, ..enc.params };
        let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("warm-up params"),
            contents: bytemuck::bytes_of(&params),
            usage: U::STORAGE,
        });
        let status = zeroed("warm-up status", size_of::<Status>() as u64, U::STORAGE);
        let frame = zeroed("warm-up framebuffer", 256, U::STORAGE);
        let aov = zeroed("warm-up aov", 256, U::STORAGE);
        let list = zeroed("warm-up pixel list", 256, U::STORAGE);
        let scene: Vec<(u32, wgpu::Buffer)> = self
            .scene_data(enc)
            .into_iter()
            .map(|(binding, b, bytes)| (binding, self.scene_buffer(device, b, None, bytes.len().clamp(4, 4096))))
            .collect();
        let accel = self.accel_binding.map(|_| Accel::empty(ctx)).transpose()?;
        let entries = self.entries(
            &[("params", &params_buf), ("status", &status), ("framebuffer", &frame), ("aov", &aov), ("pixel_list", &list)],
            &scene,
            accel.as_ref(),
        );
        let bind_group = scoped(ctx, || {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("warm-up"),
                layout: &self.layout,
                entries: &entries,
            })
        })?;
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("warm-up") });
        {
            let mut pass =
                encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("warm-up"), timestamp_writes: None });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        let index = ctx.queue.submit([encoder.finish()]);
        let timeout = gpu_timeout();
        match device.poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(timeout) }) {
            Ok(_) => ctx.take_error(),
            Err(wgpu::PollError::Timeout) => Err(GpuError::Timeout(timeout)),
            Err(e) => {
                // A submission the device rejected has its reason in the error log.
                ctx.take_error()?;
                Err(GpuError::Device(e.to_string()))
            }
        }
    }

    /// Traces rows of the image (`Pixels::Rows`) band by band, or a list of pixels (y · width + x;
    /// the `HAS_PIXEL_LIST` variant) in chunks, returned in list order as a one-row image: a pass
    /// per sample (`Pixels::List`), or one pass of an invocation per pixel-sample whose values the
    /// host sums in sample order (`Pixels::Samples`); `progress(done, total)` is called after each
    /// submission.
    pub fn render(
        &self,
        ctx: &GpuContext,
        enc: &Encoded,
        pixels: &crate::tiles::Pixels,
        progress: &mut dyn FnMut(u32, u32),
    ) -> Result<RenderOutput, GpuError> {
        let start = Instant::now();
        let plan = Plan::new(ctx, enc, pixels)?;
        self.check_bindings(ctx, enc)?;
        let bufs = Buffers::new(&ctx.device, enc, &plan, ctx.timestamps);
        let (bind_group, accel) = self.bind_group(ctx, enc, &bufs)?;
        let mut out = Readout::new(ctx, enc, &plan);
        let n_passes = plan.pass_starts.len() as u32;
        let per_submit = passes_per_submission(plan.slots as u64, n_passes);
        let total = plan.n_bands * n_passes.div_ceil(per_submit);
        let mut done = 0;
        for band in 0..plan.n_bands {
            let span = plan.band(band);
            if let (Some(list), Some(buf)) = (plan.list, &bufs.list) {
                ctx.queue.write_buffer(buf, 0, bytemuck::cast_slice(&list[span.first..span.first + span.n_pixels]));
            }
            let dispatched = Instant::now();
            let submissions = self.submit_band(ctx, enc, &plan, &span, &bufs, &bind_group, per_submit);
            for index in submissions {
                wait_for(ctx, index)?;
                done += 1;
                progress(done, total);
            }
            let used_bytes = span.n_pixels as u64 * plan.lanes as u64 * PIXEL_BYTES;
            map_readbacks(ctx, &bufs.readbacks(used_bytes))?;
            let wall = dispatched.elapsed();
            out.read_band(&bufs, &plan, &span, used_bytes, wall)?;
        }
        let mut out = out.finish(&plan, start, ctx.timestamps);
        out.accel_build_time = accel.map_or(Duration::ZERO, |a| a.build_time);
        out.scene_bytes = self.scene_data(enc).iter().map(|(_, _, bytes)| bytes.len() as u64).sum();
        Ok(out)
    }

    /// Refuses a scene buffer beyond its binding's limit, from the same list the bind group is
    /// built from.
    fn check_bindings(&self, ctx: &GpuContext, enc: &Encoded) -> Result<(), GpuError> {
        let limits = ctx.limits();
        let max_binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        for (_, b, bytes) in self.scene_data(enc) {
            let (max, kind) = match b.access_in(&self.features) {
                Access::Uniform => (b.uniform_bytes() as u64, "uniform"),
                _ => (max_binding, "storage"),
            };
            if bytes.len() as u64 > max {
                return Err(GpuError::TooLarge {
                    field: b.name,
                    value: bytes.len() as u64,
                    limit: format!("bytes in one {kind} binding; the adapter allows {max}"),
                });
            }
        }
        Ok(())
    }

    /// The scene's buffers and this render's, bound as the variant declares them, and the
    /// driver's acceleration structure over them where the variant traces one.
    fn bind_group(&self, ctx: &GpuContext, enc: &Encoded, bufs: &Buffers) -> Result<(wgpu::BindGroup, Option<Accel>), GpuError> {
        let device = &ctx.device;
        let scene_bufs: Vec<(u32, wgpu::Buffer)> = self
            .scene_data(enc)
            .into_iter()
            .map(|(n, b, bytes)| (n, self.scene_buffer(device, b, Some(bytes), bytes.len())))
            .collect();
        let mut per_render = vec![("params", &bufs.params), ("status", &bufs.status), ("framebuffer", &bufs.frame)];
        if let Some((aov_buf, _)) = &bufs.aov {
            per_render.push(("aov", aov_buf));
        }
        if let Some(buf) = &bufs.list {
            per_render.push(("pixel_list", buf));
        }
        let accel = match self.accel_binding {
            Some(_) => {
                let triangles = self.number("triangles").and_then(|n| scene_bufs.iter().find(|(m, _)| *m == n));
                let triangles = triangles.map(|(_, buf)| (buf, enc.triangles.len(), enc.accel_indices.as_slice()));
                Some(Accel::build(ctx, &enc.aabbs, triangles, &enc.accel_instances)?)
            }
            None => None,
        };
        let entries = self.entries(&per_render, &scene_bufs, accel.as_ref());
        let group = scoped(ctx, || {
            device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("scene"), layout: &self.layout, entries: &entries })
        })?;
        Ok((group, accel))
    }

    /// Queues a band's passes in submissions of `per_submit`, all at once (the device never waits
    /// on the host between them): one pass per sample (or one in all), each reading its own
    /// parameters, copied into the params buffer right before it, so every invocation traces one
    /// sample's ray tree per pass. The last submission copies the results to the readbacks.
    #[allow(clippy::too_many_arguments)] // the render's parts, each named where it is used
    fn submit_band(
        &self,
        ctx: &GpuContext,
        enc: &Encoded,
        plan: &Plan,
        span: &BandSpan,
        bufs: &Buffers,
        bind_group: &wgpu::BindGroup,
        per_submit: u32,
    ) -> Vec<wgpu::SubmissionIndex> {
        let device = &ctx.device;
        let per_sample: Vec<Params> = plan
            .pass_starts
            .iter()
            .map(|&s| Params {
                band_y0: span.y0,
                band_height: span.height,
                width: enc.width,
                sample_ix: s,
                n_lanes: plan.lanes,
                ..enc.params
            })
            .collect();
        let params_src = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("per-sample params"),
            contents: bytemuck::cast_slice(&per_sample),
            usage: wgpu::BufferUsages::COPY_SRC,
        });
        let params_size = size_of::<Params>() as u64;
        let n_passes = plan.pass_starts.len() as u32;
        let last = n_passes - 1;
        let mut submissions = Vec::new();
        for first in (0..n_passes).step_by(per_submit as usize) {
            let stop = (first + per_submit).min(n_passes);
            let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("band") });
            if first == 0 {
                encoder.clear_buffer(&bufs.status, 0, None);
            }
            for p in first..stop {
                encoder.copy_buffer_to_buffer(&params_src, p as u64 * params_size, &bufs.params, 0, params_size);
                let timed = p == 0 || p == last;
                let timestamp_writes =
                    bufs.timer.as_ref().filter(|_| timed).map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                        query_set: set,
                        beginning_of_pass_write_index: (p == 0).then_some(0),
                        end_of_pass_write_index: (p == last).then_some(1),
                    });
                let mut pass =
                    encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("trace"), timestamp_writes });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, bind_group, &[]);
                pass.dispatch_workgroups(span.groups.0, span.groups.1, 1);
            }
            if stop == n_passes {
                bufs.copy_to_readbacks(&mut encoder, span.n_pixels as u64 * plan.lanes as u64 * PIXEL_BYTES);
            }
            submissions.push(ctx.queue.submit([encoder.finish()]));
        }
        submissions
    }
}

/// The bind group layout of the variant's bindings, each as the variant declares it.
fn layout_entries(
    bindings: &[(&'static Binding, u32)],
    accel: Option<u32>,
    features: &Features,
) -> Vec<wgpu::BindGroupLayoutEntry> {
    let accel = accel.map(|binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::AccelerationStructure { vertex_return: false },
        count: None,
    });
    bindings
        .iter()
        .map(|(b, number)| wgpu::BindGroupLayoutEntry {
            binding: *number,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b.access_in(features) {
                    Access::Uniform => wgpu::BufferBindingType::Uniform,
                    Access::Read => wgpu::BufferBindingType::Storage { read_only: true },
                    Access::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .chain(accel)
        .collect()
}

/// How a render's pixels fall into bands and passes.
struct Plan<'a> {
    /// The listed pixels (`Pixels::List` and `Pixels::Samples`), or None for rows.
    list: Option<&'a [u32]>,
    width: u32,
    /// Invocations per listed pixel: one per sample for `Pixels::Samples`, else 1.
    lanes: u32,
    /// The rows a row render traces.
    row_range: std::ops::Range<u32>,
    /// The first sample of each pass of a band: one per sample, or one in all with lanes.
    pass_starts: Vec<u32>,
    /// Rows per band, list entries per band, and framebuffer slots per band.
    rows: u32,
    chunk: usize,
    slots: usize,
    n_bands: u32,
}

impl<'a> Plan<'a> {
    fn new(ctx: &GpuContext, enc: &Encoded, pixels: &crate::tiles::Pixels<'a>) -> Result<Plan<'a>, GpuError> {
        let (width, height) = (enc.width, enc.height);
        let (begin, end) = (enc.params.sample_begin, enc.params.sample_end);
        let (list, lanes, row_range) = match pixels {
            crate::tiles::Pixels::List(l) => (Some(*l), 1, 0..height),
            crate::tiles::Pixels::Samples(l) => (Some(*l), (end - begin).max(1), 0..height),
            crate::tiles::Pixels::Rows(r) => (None, 1, r.start.min(height)..r.end.min(height)),
        };
        if list.is_some() != enc.features.pixel_list {
            return Err(GpuError::Pipeline("a pixel list needs the HAS_PIXEL_LIST variant, and only it".into()));
        }
        if lanes > 1 && enc.features.aov {
            return Err(GpuError::Pipeline("diagnostic images need a pass per sample".into()));
        }
        check_size(ctx, width, height)?;
        let rows = band_rows(ctx, width, height)?;
        // A chunk of a list holds as many pixel-samples per pass as a band of rows holds pixels
        // (one pixel's samples at least).
        let band_slots = rows as usize * width as usize;
        let chunk = (band_slots / lanes as usize).max(1);
        let n_bands = match list {
            Some(l) => l.len().div_ceil(chunk) as u32,
            None => row_range.len().div_ceil(rows as usize) as u32,
        };
        Ok(Plan {
            list,
            width,
            lanes,
            pass_starts: if lanes > 1 { vec![begin] } else { (begin..end).collect() },
            row_range,
            rows,
            chunk,
            slots: band_slots.max(lanes as usize),
            n_bands,
        })
    }

    /// Band `band`'s rows or list entries, the output pixels it fills and its dispatch size.
    fn band(&self, band: u32) -> BandSpan {
        match self.list {
            Some(l) => {
                let first = band as usize * self.chunk;
                let n = self.chunk.min(l.len() - first);
                let n_slots = n as u32 * self.lanes;
                BandSpan { y0: 0, height: n_slots, first, n_pixels: n, groups: (n_slots.div_ceil(WORKGROUP_X * WORKGROUP_Y), 1) }
            }
            None => {
                let width = self.width;
                let y0 = self.row_range.start + band * self.rows;
                let h = self.rows.min(self.row_range.end - y0);
                let first = ((y0 - self.row_range.start) * width) as usize;
                BandSpan {
                    y0,
                    height: h,
                    first,
                    n_pixels: (h * width) as usize,
                    groups: (width.div_ceil(WORKGROUP_X), h.div_ceil(WORKGROUP_Y)),
                }
            }
        }
    }
}

/// One band: its first row and its height in rows (or, for a list, 0 and its slots), the first
/// output pixel it fills and how many, and its dispatch size.
struct BandSpan {
    y0: u32,
    height: u32,
    first: usize,
    n_pixels: usize,
    groups: (u32, u32),
}

/// A render's buffers besides the scene's: parameters, status, framebuffer and diagnostics with
/// their readbacks, the pixel list, and the timestamp queries where the adapter has them.
struct Buffers {
    params: wgpu::Buffer,
    status: wgpu::Buffer,
    status_read: wgpu::Buffer,
    frame: wgpu::Buffer,
    frame_read: wgpu::Buffer,
    aov: Option<(wgpu::Buffer, wgpu::Buffer)>,
    list: Option<wgpu::Buffer>,
    timer: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
}

impl Buffers {
    fn new(device: &wgpu::Device, enc: &Encoded, plan: &Plan, timestamps: bool) -> Buffers {
        use wgpu::BufferUsages as U;
        let plain = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let band_bytes = plan.slots as u64 * PIXEL_BYTES;
        let status_bytes = size_of::<Status>() as u64;
        Buffers {
            params: plain("params", size_of::<Params>() as u64, U::STORAGE | U::COPY_DST),
            status: plain("status", status_bytes, U::STORAGE | U::COPY_SRC | U::COPY_DST),
            status_read: plain("status readback", status_bytes, U::MAP_READ | U::COPY_DST),
            frame: plain("framebuffer", band_bytes, U::STORAGE | U::COPY_SRC),
            frame_read: plain("framebuffer readback", band_bytes, U::MAP_READ | U::COPY_DST),
            aov: enc.features.aov.then(|| {
                (plain("aov", band_bytes, U::STORAGE | U::COPY_SRC), plain("aov readback", band_bytes, U::MAP_READ | U::COPY_DST))
            }),
            list: plan.list.map(|l| plain("pixel list", 4 * plan.chunk.min(l.len()).max(1) as u64, U::STORAGE | U::COPY_DST)),
            timer: timestamps.then(|| {
                let set = device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("trace time"),
                    ty: wgpu::QueryType::Timestamp,
                    count: 2,
                });
                (
                    set,
                    plain("timestamps", 16, U::QUERY_RESOLVE | U::COPY_SRC),
                    plain("timestamps readback", 16, U::MAP_READ | U::COPY_DST),
                )
            }),
        }
    }

    /// Copies a band's results (its first `used_bytes` of framebuffer and diagnostics, the
    /// status and the timestamps) to the readbacks.
    fn copy_to_readbacks(&self, encoder: &mut wgpu::CommandEncoder, used_bytes: u64) {
        encoder.copy_buffer_to_buffer(&self.frame, 0, &self.frame_read, 0, used_bytes);
        if let Some((aov, aov_read)) = &self.aov {
            encoder.copy_buffer_to_buffer(aov, 0, aov_read, 0, used_bytes);
        }
        encoder.copy_buffer_to_buffer(&self.status, 0, &self.status_read, 0, size_of::<Status>() as u64);
        if let Some((set, resolve, read)) = &self.timer {
            encoder.resolve_query_set(set, 0..2, resolve, 0);
            encoder.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
        }
    }

    /// The readbacks a band fills, with the bytes to map of each.
    fn readbacks(&self, used_bytes: u64) -> Vec<(&wgpu::Buffer, u64)> {
        let mut reads = vec![(&self.frame_read, used_bytes), (&self.status_read, size_of::<Status>() as u64)];
        if let Some((_, aov_read)) = &self.aov {
            reads.push((aov_read, used_bytes));
        }
        if let Some((_, _, read)) = &self.timer {
            reads.push((read, 16));
        }
        reads
    }
}

/// Waits for one submission, with the GPU timeout; a submission the device rejected has its
/// reason in the error log, reported first.
pub(super) fn wait_for(ctx: &GpuContext, index: wgpu::SubmissionIndex) -> Result<(), GpuError> {
    let timeout = gpu_timeout();
    ctx.take_error()?;
    match ctx.device.poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(timeout) }) {
        Ok(_) => Ok(()),
        Err(wgpu::PollError::Timeout) => Err(GpuError::Timeout(timeout)),
        Err(e) => {
            ctx.take_error()?;
            Err(GpuError::Device(e.to_string()))
        }
    }
}

/// Maps `reads` for reading and waits until every one is mapped. Map states: 0 pending, 1
/// mapped, 2 failed; another thread polling the same device may be the one that runs the
/// callbacks, so this waits for the states, not only for the poll.
fn map_readbacks(ctx: &GpuContext, reads: &[(&wgpu::Buffer, u64)]) -> Result<(), GpuError> {
    let timeout = gpu_timeout();
    let mapped: Vec<Arc<AtomicU8>> = reads
        .iter()
        .map(|(buf, len)| {
            let state = Arc::new(AtomicU8::new(0));
            let flag = state.clone();
            buf.slice(..*len)
                .map_async(wgpu::MapMode::Read, move |r| flag.store(if r.is_ok() { 1 } else { 2 }, Ordering::SeqCst));
            state
        })
        .collect();
    let waiting = Instant::now();
    while mapped.iter().any(|m| m.load(Ordering::SeqCst) == 0) {
        if waiting.elapsed() > timeout {
            return Err(GpuError::Timeout(timeout));
        }
        match ctx.device.poll(wgpu::PollType::Poll) {
            Ok(_) => std::thread::yield_now(),
            Err(e) => return Err(GpuError::Device(e.to_string())),
        }
    }
    ctx.take_error()?;
    if mapped.iter().any(|m| m.load(Ordering::SeqCst) != 1) {
        return Err(GpuError::Device("reading back the framebuffer failed".into()));
    }
    Ok(())
}

/// What the bands read back, gathered into the render's output.
struct Readout {
    image: Image,
    aov: Option<Vec<[f32; 4]>>,
    stats: RenderStats,
    trace_time: Duration,
    period_ns: f64,
}

impl Readout {
    fn new(ctx: &GpuContext, enc: &Encoded, plan: &Plan) -> Readout {
        let image = match plan.list {
            Some(l) => Image::new(l.len() as u32, 1),
            None => Image::new(enc.width, plan.row_range.len() as u32),
        };
        let n_out = image.pixels.len();
        Readout {
            image,
            aov: enc.features.aov.then(|| vec![[0.0; 4]; n_out]),
            stats: RenderStats::default(),
            trace_time: Duration::ZERO,
            period_ns: ctx.queue.get_timestamp_period() as f64,
        }
    }

    /// Reads a mapped band: its pixels (a pixel's samples summed in order, as the passes of a
    /// list or row render sum them), diagnostics, status counters and trace time (`wall` where
    /// the adapter has no timestamps).
    fn read_band(
        &mut self,
        bufs: &Buffers,
        plan: &Plan,
        span: &BandSpan,
        used_bytes: u64,
        wall: Duration,
    ) -> Result<(), GpuError> {
        let mapped = |buf: &wgpu::Buffer, len: Option<u64>| {
            let slice = match len {
                Some(n) => buf.slice(..n),
                None => buf.slice(..),
            };
            slice.get_mapped_range().map_err(|e| GpuError::Device(e.to_string()))
        };
        {
            let view = mapped(&bufs.frame_read, Some(used_bytes))?;
            let texels: &[[f32; 4]] = bytemuck::cast_slice(&view);
            let dst = &mut self.image.pixels[span.first..span.first + span.n_pixels];
            for (d, samples) in dst.iter_mut().zip(texels.chunks_exact(plan.lanes as usize)) {
                let mut sum = [samples[0][0], samples[0][1], samples[0][2]];
                self.stats.n_rays += samples[0][3].to_bits() as u64;
                for s in &samples[1..] {
                    sum = [sum[0] + s[0], sum[1] + s[1], sum[2] + s[2]];
                    self.stats.n_rays += s[3].to_bits() as u64;
                }
                *d = sum;
            }
        }
        bufs.frame_read.unmap();
        if let (Some((_, aov_read)), Some(aov)) = (&bufs.aov, self.aov.as_mut()) {
            {
                let view = mapped(aov_read, Some(used_bytes))?;
                aov[span.first..span.first + span.n_pixels].copy_from_slice(bytemuck::cast_slice(&view));
            }
            aov_read.unmap();
        }
        {
            let view = mapped(&bufs.status_read, None)?;
            self.add_status(bytemuck::pod_read_unaligned(&view), plan.lanes);
        }
        bufs.status_read.unmap();
        match &bufs.timer {
            Some((_, _, read)) => {
                {
                    let view = mapped(read, None)?;
                    let t: [u64; 2] = bytemuck::pod_read_unaligned(&view);
                    self.trace_time += Duration::from_nanos((t[1].saturating_sub(t[0]) as f64 * self.period_ns) as u64);
                }
                read.unmap();
            }
            None => self.trace_time += wall,
        }
        Ok(())
    }

    /// Adds a band's status counters. With lanes the kernel counts non-finite sample values;
    /// the pixels are counted at the end.
    fn add_status(&mut self, s: Status, lanes: u32) {
        if lanes == 1 {
            self.stats.n_nan += s.n_nan as u64;
        }
        self.stats.n_stack_overflow += s.n_stack_overflow as u64;
        self.stats.n_depth_cap += s.n_depth_cap as u64;
        self.stats.n_cutoff += s.n_cutoff as u64;
        self.stats.n_bvh_overflow += s.n_bvh_overflow as u64;
        self.stats.n_weight_range += s.n_weight_range as u64;
    }

    fn finish(mut self, plan: &Plan, start: Instant, timestamps: bool) -> RenderOutput {
        if plan.lanes > 1 {
            self.stats.n_nan = self.image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count() as u64;
        }
        RenderOutput {
            image: self.image,
            stats: self.stats,
            trace_time: self.trace_time,
            trace_timer: if timestamps { "GPU timestamps" } else { "wall clock" },
            total_time: start.elapsed(),
            prepare_time: Duration::ZERO,
            device_time: Duration::ZERO,
            compile_time: Duration::ZERO,
            accel_build_time: Duration::ZERO,
            n_bands: plan.n_bands,
            aov: self.aov,
            bvh: None,
            scene_bytes: 0,
            n_refined: 0,
            kernel: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shader::{expand, ShaderSource, KERNEL};

    #[test]
    fn workgroup_size_matches_wgsl() {
        let all = crate::prepare::Features::all().defines();
        let module = crate::shader::validate(&expand(&ShaderSource::Embedded, KERNEL, &all).unwrap()).unwrap();
        let entry = module.entry_points.iter().find(|e| e.name == "main").unwrap();
        assert_eq!(entry.workgroup_size, [WORKGROUP_SIZE[0], WORKGROUP_SIZE[1], 1]);
    }
}
