//! One render path for the command line, watch, the benchmarks and the tests: scene and options in, image and counters out, on the GPU (with a pipeline cache) or the f64 CPU reference.

use crate::cpu::Offsets;
use crate::encode::{encode, Encoded};
use crate::gpu::{GpuContext, GpuError, Kernel};
use crate::image_io::Image;
use crate::output::{BvhSummary, RenderOutput};
use crate::prepare::{prepare, prepare_pass, Features, Overrides, Prepared, RenderOptions};
use crate::scene::Adaptive;
use crate::scene::Scene;
use crate::shader::{expand, validate_with_bindings, ShaderSource, KERNEL};
use crate::tiles::{Pixels, Region};
use crate::Error;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The kernel variant a render needs: its features and override constants (as bits).
type VariantKey = (Features, Vec<(&'static str, u64)>);

/// Compiled variants kept per renderer; the least recently used goes first.
const CACHED_KERNELS: usize = 16;

struct Gpu {
    /// Opened by `Renderer::open` or at the first render (after the shaders are validated, so
    /// shader errors come first either way).
    ctx: OnceLock<GpuContext>,
    /// Held while a device opens: a second caller waits for that device instead of opening one.
    opening: Mutex<()>,
    shaders: ShaderSource,
    cache: Mutex<Cache>,
    /// `Renderer::keep_prepared`: the last band render's scene, options and encoding, reused
    /// while they stay the same (None: off; Some(None): nothing kept yet).
    kept: Mutex<Option<Option<Box<Kept>>>>,
}

/// A band render's inputs and what they prepared to: the tuned encoding (its sample range set
/// per pass) and the BVH's summary.
struct Kept {
    scene: Scene,
    opts: RenderOptions,
    enc: Encoded,
    bvh: Option<BvhSummary>,
}

/// Compiled variants, most recently used last, and how many shader reloads replaced them (a
/// kernel compiled from older shaders is not inserted).
#[derive(Default)]
struct Cache {
    kernels: Vec<(VariantKey, Arc<Kernel>)>,
    generation: u64,
}

enum Engine {
    Gpu(Box<Gpu>),
    Cpu(Offsets),
}

/// Renders scenes; share one across threads (tests) or keep one per session (watch).
pub struct Renderer {
    engine: Engine,
}

/// `progress(done, total)` after each band of a GPU render, or as rows (runs of 64 listed pixels)
/// of a CPU render finish.
pub type Progress<'a> = &'a mut dyn FnMut(u32, u32);

impl Renderer {
    /// The GPU path, on the adapter `GpuContext::new` picks, opened by `open` or at the first render.
    pub fn gpu(shaders: ShaderSource) -> Renderer {
        Renderer {
            engine: Engine::Gpu(Box::new(Gpu {
                ctx: OnceLock::new(),
                opening: Mutex::default(),
                shaders,
                cache: Mutex::default(),
                kept: Mutex::new(None),
            })),
        }
    }

    /// Keeps the last band render's preparation (its BVH built, encoded for the device) and
    /// reuses it while the scene and the options but for the sample range and rows stay the same:
    /// `gpurt view`'s passes prepare once per camera or edit, not once per pass. Off by default
    /// (a kept copy of a large scene costs its memory).
    pub fn keep_prepared(&self) {
        if let Engine::Gpu(gpu) = &self.engine {
            *gpu.kept.lock().unwrap_or_else(|e| e.into_inner()) = Some(None);
        }
    }

    /// The f64 CPU reference (no GPU or driver needed).
    pub fn cpu(offsets: Offsets) -> Renderer {
        Renderer { engine: Engine::Cpu(offsets) }
    }

    /// Opens the device now (a no-op on the CPU path or when open); returns it. Safe to call from
    /// another thread while this one loads a scene: a render waits for that device.
    pub fn open(&self) -> Result<Option<&GpuContext>, Error> {
        match &self.engine {
            Engine::Cpu(_) => Ok(None),
            Engine::Gpu(gpu) => Ok(gpu.context().map(Some)?),
        }
    }

    /// What renders: the adapter's description, or the CPU reference.
    pub fn device(&self) -> String {
        match &self.engine {
            Engine::Cpu(_) => "cpu f64".into(),
            Engine::Gpu(gpu) => gpu.ctx.get().map_or_else(|| "GPU (not opened yet)".into(), |c| crate::gpu::describe(&c.info)),
        }
    }

    /// Where the GPU path reads its shaders.
    pub fn shaders(&self) -> Option<&ShaderSource> {
        match &self.engine {
            Engine::Cpu(_) => None,
            Engine::Gpu(gpu) => Some(&gpu.shaders),
        }
    }

    /// Hot reload: compiles the variant `scene` needs from the shaders as they are now. Only if
    /// that succeeds are the cached variants (compiled from the old shaders) replaced by it; on an
    /// error they stay, so the last good pipeline keeps rendering edits of the scene.
    pub fn reload_shaders(&self, scene: &Scene, opts: &RenderOptions) -> Result<(), Error> {
        let Engine::Gpu(gpu) = &self.engine else { return Ok(()) };
        let prep = prepare(scene, opts)?;
        let enc = gpu.tuned(encode(&prep), &prep)?;
        let (key, kernel) = gpu.compile(&enc)?;
        let mut cache = gpu.lock();
        cache.generation += 1;
        cache.kernels = vec![(key, kernel)];
        Ok(())
    }

    /// Compiles the kernel variant a render of `scene` with `opts` would use, unless this
    /// renderer has it (what `gpurt warm` does, to fill the driver's and gpurt's caches): its
    /// report and the time compiling took. The CPU path has nothing to compile (None).
    pub fn warm(&self, scene: &Scene, opts: &RenderOptions) -> Result<Option<(crate::output::KernelReport, Duration)>, Error> {
        let Engine::Gpu(gpu) = &self.engine else { return Ok(None) };
        let opts = &through_lens(scene, opts);
        let settings = opts.overrides.applied(&scene.render);
        crate::prepare::check_settings(&settings, opts)?;
        let prep = first_prepared(scene, opts, &settings)?;
        let enc = gpu.tuned(encode(&prep), &prep)?;
        let (kernel, time) = gpu.kernel(&enc)?;
        let fresh = time > Duration::ZERO;
        Ok(Some((gpu.report(&enc, &kernel, fresh)?, time)))
    }

    /// Renders `scene` with `opts`: checks the scene against the render limits, prepares it once
    /// in f64, then traces it on the GPU (compiling the variant unless cached; the adapter's own
    /// limits are checked there) or with the CPU reference. Adaptive sampling is two passes of
    /// one kernel variant: every pixel at `min_samples` (its centre for 1), then the refined
    /// pixels (`adaptive::refine`).
    pub fn render(&self, scene: &Scene, opts: &RenderOptions, progress: Progress) -> Result<RenderOutput, Error> {
        let start = Instant::now();
        let opts = &through_lens(scene, opts);
        let settings = opts.overrides.applied(&scene.render);
        crate::prepare::check_settings(&settings, opts)?;
        let region = opts.region.filter(|r| *r != crate::tiles::Region::full(settings.width, settings.height));
        if let (Some(a), Some(r)) = (settings.adaptive, region) {
            return self.render_adaptive(scene, opts, a, r, progress);
        }
        if let Some(r) = region {
            if let Some(out) = self.kept_band(scene, opts, r, start, progress)? {
                return Ok(out);
            }
            // Full-width rows by the row kernel, other shapes as a list of pixels: both trace each
            // pixel exactly as a full render does, so the tile equals the same crop of it.
            let prep = first_prepared(scene, opts, &settings)?;
            let mut out = if prep.features.pixel_list {
                self.render_pass(&prep, Pixels::List(&r.pixels(settings.width)), start, progress)?
            } else {
                self.render_pass(&prep, Pixels::Rows(r.y0..r.y1), start, progress)?
            };
            (out.image.width, out.image.height) = (r.width(), r.height());
            return Ok(out);
        }
        match settings.adaptive {
            Some(a) => self.render_adaptive(scene, opts, a, Region::full(settings.width, settings.height), progress),
            None => self.render_pass(&first_prepared(scene, opts, &settings)?, Pixels::Rows(0..settings.height), start, progress),
        }
    }

    /// A band of full-width rows through the kept preparation (`keep_prepared`), prepared anew
    /// where the scene or the options changed; None where nothing is kept (off, the CPU path, a
    /// region that is not whole rows).
    fn kept_band(
        &self,
        scene: &Scene,
        opts: &RenderOptions,
        r: Region,
        start: Instant,
        progress: Progress,
    ) -> Result<Option<RenderOutput>, Error> {
        let Engine::Gpu(gpu) = &self.engine else { return Ok(None) };
        let mut kept = gpu.kept.lock().unwrap_or_else(|e| e.into_inner());
        let Some(slot) = kept.as_mut() else { return Ok(None) };
        let settings = opts.overrides.applied(&scene.render);
        if (r.x0, r.x1) != (0, settings.width) {
            return Ok(None);
        }
        let (begin, end) = opts.sample_range.unwrap_or((0, settings.samples));
        let key = RenderOptions { region: None, sample_range: None, ..*opts };
        if !slot.as_ref().is_some_and(|k| k.opts == key && k.scene == *scene) {
            let prep = first_prepared(scene, &key, &settings)?;
            let enc = gpu.tuned(encode(&prep), &prep)?;
            let bvh = bvh_summary(&prep, &enc);
            *slot = Some(Box::new(Kept { scene: scene.clone(), opts: key, enc, bvh }));
        }
        let Some(k) = slot.as_mut() else { return Ok(None) };
        (k.enc.params.sample_begin, k.enc.params.sample_end) = (begin, end);
        let prepare_time = start.elapsed();
        let (kernel, compile_time) = gpu.kernel(&k.enc)?;
        let ctx = gpu.context()?;
        let mut out = kernel.render(ctx, &k.enc, &Pixels::Rows(r.y0..r.y1), progress)?;
        (out.prepare_time, out.compile_time) = (prepare_time, compile_time);
        out.kernel = Some(gpu.report(&k.enc, &kernel, compile_time > Duration::ZERO)?);
        out.bvh = k.bvh;
        (out.image.width, out.image.height) = (r.width(), r.height());
        Ok(Some(out))
    }

    /// One pass of a prepared scene (prepared since `start`): rows of the image, or a list of
    /// pixels (returned in list order as a one-row image).
    fn render_pass(&self, prep: &Prepared, pixels: Pixels, start: Instant, progress: Progress) -> Result<RenderOutput, Error> {
        match &self.engine {
            Engine::Cpu(offsets) => {
                let mut out = match pixels {
                    Pixels::List(l) | Pixels::Samples(l) => crate::cpu::render_list(prep, *offsets, l, progress),
                    Pixels::Rows(rows) if rows != (0..prep.settings.height) => {
                        let w = prep.settings.width;
                        let list = Region { x0: 0, y0: rows.start, x1: w, y1: rows.end }.pixels(w);
                        let mut out = crate::cpu::render_list(prep, *offsets, &list, progress);
                        (out.image.width, out.image.height) = (w, rows.len() as u32);
                        out
                    }
                    Pixels::Rows(_) => crate::cpu::render(prep, *offsets, progress),
                };
                out.prepare_time = start.elapsed() - out.total_time;
                out.bvh = prep.bvh.as_ref().map(|b| {
                    let levels = std::iter::once(b).chain(prep.mesh_levels.iter().map(|l| &l.bvh));
                    let bytes = |t: &crate::bvh::Bvh| {
                        std::mem::size_of_val(t.nodes.as_slice()) + std::mem::size_of_val(t.prims.as_slice())
                    };
                    BvhSummary {
                        n_nodes: levels.clone().map(|t| t.nodes.len()).sum(),
                        n_prims: levels.clone().map(|t| t.prims.len()).sum(),
                        bytes: levels.map(bytes).sum(),
                        build_time: prep.bvh_build_time,
                        n_instances: prep.instances.len(),
                        n_meshes: prep.mesh_levels.len(),
                    }
                });
                Ok(out)
            }
            Engine::Gpu(gpu) => gpu.render(prep, pixels, start, progress),
        }
    }

    /// Both passes share one preparation (frames, lights, BVH): only the sample count differs.
    /// A region (a tile) gets the first pass one pixel beyond its border, where the image goes
    /// on: a pixel's refinement depends on its four neighbours' first samples only, so the tile
    /// refines exactly the pixels the whole render does, and equals its crop.
    fn render_adaptive(
        &self,
        scene: &Scene,
        opts: &RenderOptions,
        a: Adaptive,
        region: Region,
        progress: Progress,
    ) -> Result<RenderOutput, Error> {
        let settings = opts.overrides.applied(&scene.render);
        let start = Instant::now();
        let mut prep = first_prepared(scene, opts, &settings)?;
        let apron = Region {
            x0: region.x0.saturating_sub(1),
            y0: region.y0.saturating_sub(1),
            x1: (region.x1 + 1).min(settings.width),
            y1: (region.y1 + 1).min(settings.height),
        };
        let (aw, ah) = (apron.width(), apron.height());
        let to_image = |p: u32| (apron.y0 + p / aw) * settings.width + apron.x0 + p % aw;
        let order = crate::adaptive::tile_order(aw, ah);
        let listed: Vec<u32> = order.iter().map(|&p| to_image(p)).collect();
        // One sample is one lane and one pass: the centre-sample list render, exactly.
        let mut out = self.render_pass(&prep, Pixels::Samples(&listed), start, progress)?;
        let mut image = Image::new(aw, ah);
        for (&p, c) in order.iter().zip(&out.image.pixels) {
            image.pixels[p as usize] = *c;
        }
        let inside = |p: u32| {
            let (x, y) = (apron.x0 + p % aw, apron.y0 + p / aw);
            (region.x0..region.x1).contains(&x) && (region.y0..region.y1).contains(&y)
        };
        let refined: Vec<u32> = crate::adaptive::refine(&image, a.threshold).into_iter().filter(|&p| inside(p)).collect();
        if !refined.is_empty() && a.max_samples > 1 {
            let listed: Vec<u32> = refined.iter().map(|&p| to_image(p)).collect();
            // The pattern of uniform `max_samples` sampling: nothing else prepared depends on the count.
            prep.settings.samples = a.max_samples;
            prep.sample_range = (0, a.max_samples);
            let second = self.render_pass(&prep, Pixels::Samples(&listed), Instant::now(), progress)?;
            for (&p, c) in refined.iter().zip(&second.image.pixels) {
                image.pixels[p as usize] = *c;
            }
            out.stats += second.stats;
            out.trace_time += second.trace_time;
            out.total_time += second.total_time;
            out.prepare_time += second.prepare_time;
            out.compile_time += second.compile_time;
            out.accel_build_time += second.accel_build_time;
            out.device_time += second.device_time;
            out.n_bands += second.n_bands;
        }
        if apron != region {
            let mut tile = Image::new(region.width(), region.height());
            for (y, row) in tile.pixels.chunks_mut(region.width() as usize).enumerate() {
                let from = (region.y0 - apron.y0 + y as u32) * aw + region.x0 - apron.x0;
                row.copy_from_slice(&image.pixels[from as usize..][..row.len()]);
            }
            image = tile;
        }
        out.stats.n_nan = image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count() as u64;
        out.n_refined = refined.len() as u64;
        out.image = image;
        Ok(out)
    }
}

/// `opts` for a scene seen through a lens: adaptive sampling decides what to refine from its
/// first pass, whose one sample a pixel looks through the lens's centre (a sharp image), so a
/// blur would reach only the pixels beside a sharp edge; with a lens it renders `spp_max`
/// samples everywhere instead (docs/shading.md, "Depth of field").
fn through_lens(scene: &Scene, opts: &RenderOptions) -> RenderOptions {
    match opts.overrides.applied(&scene.render).adaptive {
        Some(a) if scene.camera.aperture > 0.0 => {
            let overrides = crate::Overrides { adaptive: Some(false), samples: Some(a.max_samples), ..opts.overrides };
            RenderOptions { overrides, ..*opts }
        }
        _ => *opts,
    }
}

/// The preparation of a render's first pass, which decides the kernel it compiles (`warm`
/// compiles the same): an adaptive render's first pass (every pixel at `min_samples`) and a
/// region narrower than the image trace a list of pixels, everything else rows.
/// The BVH the GPU walks, as `enc` packs it (with ray queries it is not traced, but its leaf
/// order is the driver's build order).
fn bvh_summary(prep: &Prepared, enc: &Encoded) -> Option<BvhSummary> {
    prep.bvh.as_ref().map(|_| BvhSummary {
        n_nodes: enc.bvh_nodes.len(),
        n_prims: enc.bvh_prims.len(),
        bytes: std::mem::size_of_val(enc.bvh_nodes.as_slice()) + std::mem::size_of_val(enc.bvh_prims.as_slice()),
        build_time: prep.bvh_build_time,
        n_instances: enc.instances.len(),
        n_meshes: prep.mesh_levels.len(),
    })
}

fn first_prepared<'a>(
    scene: &'a Scene,
    opts: &RenderOptions,
    settings: &crate::scene::RenderSettings,
) -> Result<Prepared<'a>, crate::limits::LimitError> {
    let region = opts.region.filter(|r| *r != Region::full(settings.width, settings.height));
    match settings.adaptive {
        Some(a) => prepare_pass(scene, &first_pass(opts, a), true),
        None => prepare_pass(scene, opts, region.is_some_and(|r| (r.x0, r.x1) != (0, settings.width))),
    }
}

/// The options of an adaptive render's first pass: every pixel at `min_samples`.
fn first_pass(opts: &RenderOptions, a: Adaptive) -> RenderOptions {
    RenderOptions { overrides: Overrides { samples: Some(a.min_samples), adaptive: Some(false), ..opts.overrides }, ..*opts }
}

impl Gpu {
    fn context(&self) -> Result<&GpuContext, GpuError> {
        if let Some(ctx) = self.ctx.get() {
            return Ok(ctx);
        }
        let _opening = self.opening.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(ctx) = self.ctx.get() {
            return Ok(ctx);
        }
        let opened = GpuContext::new()?;
        Ok(self.ctx.get_or_init(|| opened))
    }

    /// The cache, also after a panic elsewhere poisoned its lock (the list stays consistent).
    fn lock(&self) -> std::sync::MutexGuard<'_, Cache> {
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn key(enc: &Encoded) -> VariantKey {
        (enc.features, enc.overrides().into_iter().map(|(n, v)| (n, v.to_bits())).collect())
    }

    /// The device, opened now unless it is; where it cannot be opened, a shader error in the
    /// variant `enc` needs comes first (shader errors are input errors).
    fn context_for(&self, enc: &Encoded) -> Result<&GpuContext, Error> {
        self.context().or_else(|e| {
            validate_with_bindings(&expand(&self.shaders, KERNEL, &enc.features.defines())?)?;
            Err(e.into())
        })
    }

    /// `enc` with the choices made for this device's driver (`gpu::tuning`).
    fn tuned(&self, mut enc: Encoded, prep: &Prepared) -> Result<Encoded, Error> {
        use crate::gpu::tuning;
        let ctx = self.context_for(&enc)?;
        let class = tuning::DriverClass::of(&ctx.info);
        let bounded = prep.ranges.bounded() > 0;
        let adapter = crate::gpu::describe(&ctx.info);
        if tuning::ray_queries((ctx.ray_queries, &adapter), prep.settings.accel, bounded)? {
            enc.features.ray_query = true;
            enc.features.bvh = false;
            enc.bvh_nodes = Vec::new();
            enc.bvh_prims = Vec::new();
            (enc.aabbs, enc.accel_indices, enc.accel_prims) = crate::encode::accel_inputs(prep);
            enc.accel_instances = crate::encode::accel_instances(prep, &mut enc);
        }
        enc.features.uniform_counts = tuning::uniform_counts(class, prep.counts, prep.work, enc.features.bvh);
        let fits = crate::encode::bindings::small_tables_fit(&enc);
        enc.features.uniform_scene = tuning::uniform_scene(class, &ctx.limits(), fits, prep.tables);
        Ok(enc)
    }

    /// Validates the variant `enc` needs and compiles it.
    fn compile(&self, enc: &Encoded) -> Result<(VariantKey, Arc<Kernel>), Error> {
        let mut expanded = expand(&self.shaders, KERNEL, &enc.features.defines())?;
        let (_, mut bindings) = validate_with_bindings(&expanded)?;
        let ctx = self.context_for(enc)?;
        crate::gpu::check_size(ctx, enc.width, enc.height)?;
        let features = crate::gpu::workgroup_stacks(ctx, enc.features);
        if features != enc.features {
            expanded = expand(&self.shaders, KERNEL, &features.defines())?;
            bindings = validate_with_bindings(&expanded)?.1;
        }
        Ok((Self::key(enc), Arc::new(Kernel::new(ctx, &expanded, &bindings, enc)?)))
    }

    /// The compiled variant for `enc`, compiled now unless cached; and the time compiling took
    /// (zero when cached).
    fn kernel(&self, enc: &Encoded) -> Result<(Arc<Kernel>, Duration), Error> {
        let key = Self::key(enc);
        let generation = {
            let mut cache = self.lock();
            if let Some(i) = cache.kernels.iter().position(|(k, _)| *k == key) {
                let entry = cache.kernels.remove(i);
                let kernel = entry.1.clone();
                cache.kernels.push(entry);
                return Ok((kernel, Duration::ZERO));
            }
            cache.generation
        };
        // Compiled without the lock held, so threads compiling other variants run in parallel.
        let (key, kernel) = self.compile(enc)?;
        let time = kernel.compile_time;
        let mut cache = self.lock();
        if cache.generation == generation && !cache.kernels.iter().any(|(k, _)| *k == key) {
            if cache.kernels.len() >= CACHED_KERNELS {
                cache.kernels.remove(0);
            }
            cache.kernels.push((key, kernel.clone()));
        }
        Ok((kernel, time))
    }

    /// What `kernel` (compiled now when `fresh`) was chosen and cached as.
    fn report(&self, enc: &Encoded, kernel: &Kernel, fresh: bool) -> Result<crate::output::KernelReport, Error> {
        Ok(crate::output::KernelReport {
            counts: if enc.features.uniform_counts { "uniform" } else { "constant" },
            scene_tables: if enc.features.uniform_scene { "uniform" } else { "storage" },
            driver: crate::gpu::tuning::DriverClass::of(&self.context()?.info).name(),
            pipeline_cache: if fresh { kernel.cache.name() } else { "memory" },
            notes: if fresh { kernel.notes.clone() } else { Vec::new() },
            accel: if enc.features.ray_query { "hardware" } else { "software" },
        })
    }

    fn render(&self, prep: &Prepared, pixels: Pixels, start: Instant, progress: Progress) -> Result<RenderOutput, Error> {
        let enc = encode(prep);
        let prepare_time = start.elapsed();
        let opened = self.ctx.get().is_some();
        let enc = self.tuned(enc, prep)?;
        let device_time = if opened { Duration::ZERO } else { start.elapsed() - prepare_time };
        let (kernel, compile_time) = self.kernel(&enc)?;
        let ctx = self.context()?;
        let mut out = kernel.render(ctx, &enc, &pixels, progress)?;
        (out.prepare_time, out.device_time, out.compile_time) = (prepare_time, device_time, compile_time);
        out.kernel = Some(self.report(&enc, &kernel, compile_time > Duration::ZERO)?);
        out.bvh = bvh_summary(prep, &enc);
        Ok(out)
    }
}
