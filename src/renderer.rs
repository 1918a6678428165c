//! One render path for the command line, watch, the benchmarks and the tests: scene and options in, image and counters out, on the GPU (with a pipeline cache) or the f64 CPU reference.

use crate::cpu::Offsets;
use crate::encode::{encode, Encoded};
use crate::gpu::{GpuContext, GpuError, Kernel};
use crate::output::{BvhSummary, RenderOutput};
use crate::prepare::{prepare, Features, Prepared, RenderOptions};
use crate::scene::Scene;
use crate::shader::{expand, validate_with_bindings, ShaderSource, KERNEL};
use crate::Error;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The kernel variant a render needs: its features and override constants (as bits).
type VariantKey = (Features, Vec<(&'static str, u64)>);

/// Compiled variants kept per renderer; the least recently used goes first.
const CACHED_KERNELS: usize = 16;

struct Gpu {
    /// Opened at the first render, so shader and scene errors come before any device work.
    ctx: OnceLock<GpuContext>,
    shaders: ShaderSource,
    kernels: Mutex<Vec<(VariantKey, Arc<Kernel>)>>,
}

enum Engine {
    Gpu(Box<Gpu>),
    Cpu(Offsets),
}

/// Renders scenes; share one across threads (tests) or keep one per session (watch).
pub struct Renderer {
    engine: Engine,
}

/// `progress(done, total)` after each band of a GPU render.
pub type Progress<'a> = &'a mut dyn FnMut(u32, u32);

impl Renderer {
    /// The GPU path, on the adapter `GpuContext::new` picks, opened at the first render.
    pub fn gpu(shaders: ShaderSource) -> Renderer {
        Renderer { engine: Engine::Gpu(Box::new(Gpu { ctx: OnceLock::new(), shaders, kernels: Mutex::new(Vec::new()) })) }
    }

    /// The GPU path on a device that is already open.
    pub fn with_context(ctx: GpuContext, shaders: ShaderSource) -> Renderer {
        let cell = OnceLock::new();
        let _ = cell.set(ctx);
        Renderer { engine: Engine::Gpu(Box::new(Gpu { ctx: cell, shaders, kernels: Mutex::new(Vec::new()) })) }
    }

    /// The f64 CPU reference (no GPU or driver needed).
    pub fn cpu(offsets: Offsets) -> Renderer {
        Renderer { engine: Engine::Cpu(offsets) }
    }

    /// Opens the device now (a no-op on the CPU path or when open); returns it.
    pub fn open(&self) -> Result<Option<&GpuContext>, GpuError> {
        match &self.engine {
            Engine::Cpu(_) => Ok(None),
            Engine::Gpu(gpu) => gpu.context().map(Some),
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

    /// Forgets every compiled variant, so the next render reads the shaders again (hot reload).
    pub fn reload_shaders(&self) {
        if let Engine::Gpu(gpu) = &self.engine {
            if let Ok(mut k) = gpu.kernels.lock() {
                k.clear();
            }
        }
    }

    /// Renders `scene` with `opts`: checks every limit, prepares it once in f64, then traces it on
    /// the GPU (compiling the variant unless cached) or with the CPU reference.
    pub fn render(&self, scene: &Scene, opts: &RenderOptions, progress: Progress) -> Result<RenderOutput, Error> {
        let start = Instant::now();
        let prep = prepare(scene, opts)?;
        let mut out = match &self.engine {
            Engine::Cpu(offsets) => {
                let mut out = crate::cpu::render(&prep, *offsets);
                out.bvh = prep.bvh.as_ref().map(|b| BvhSummary {
                    n_nodes: b.nodes.len(),
                    n_prims: b.prims.len(),
                    bytes: std::mem::size_of_val(b.nodes.as_slice()) + std::mem::size_of_val(b.prims.as_slice()),
                    build_time: prep.bvh_build_time,
                });
                out
            }
            Engine::Gpu(gpu) => gpu.render(&prep, progress)?,
        };
        out.total_time = start.elapsed();
        Ok(out)
    }
}

impl Gpu {
    fn context(&self) -> Result<&GpuContext, GpuError> {
        if let Some(ctx) = self.ctx.get() {
            return Ok(ctx);
        }
        let opened = GpuContext::new()?;
        // Another thread may have opened one meanwhile: keep the first.
        Ok(self.ctx.get_or_init(|| opened))
    }

    fn cached(&self, key: &VariantKey) -> Option<Arc<Kernel>> {
        let mut kernels = self.kernels.lock().ok()?;
        let i = kernels.iter().position(|(k, _)| k == key)?;
        let entry = kernels.remove(i);
        let kernel = entry.1.clone();
        kernels.push(entry);
        Some(kernel)
    }

    fn insert(&self, key: VariantKey, kernel: Arc<Kernel>) {
        if let Ok(mut kernels) = self.kernels.lock() {
            if kernels.len() >= CACHED_KERNELS {
                kernels.remove(0);
            }
            kernels.push((key, kernel));
        }
    }

    /// The compiled variant for `enc`, compiling it (after validating the WGSL, before opening
    /// the device) when it is not cached; and the time compiling took.
    fn kernel(&self, enc: &Encoded) -> Result<(Arc<Kernel>, Duration), Error> {
        let key: VariantKey = (enc.features, enc.overrides().into_iter().map(|(n, v)| (n, v.to_bits())).collect());
        if let Some(k) = self.cached(&key) {
            return Ok((k, Duration::ZERO));
        }
        let expanded = expand(&self.shaders, KERNEL, &enc.features.defines())?;
        let (_, bindings) = validate_with_bindings(&expanded)?;
        let ctx = self.context()?;
        crate::gpu::check_size(ctx, enc.width, enc.height)?;
        let kernel = Arc::new(Kernel::new(ctx, &expanded, &bindings, enc)?);
        let time = kernel.compile_time;
        self.insert(key, kernel.clone());
        Ok((kernel, time))
    }

    fn render(&self, prep: &Prepared, progress: Progress) -> Result<RenderOutput, Error> {
        let enc = encode(prep);
        let (kernel, compile_time) = self.kernel(&enc)?;
        let ctx = self.context()?;
        let mut out = kernel.render(ctx, &enc, progress)?;
        out.compile_time = compile_time;
        out.bvh = prep.bvh.as_ref().map(|_| BvhSummary {
            n_nodes: enc.bvh_nodes.len(),
            n_prims: enc.bvh_prims.len(),
            bytes: std::mem::size_of_val(enc.bvh_nodes.as_slice()) + std::mem::size_of_val(enc.bvh_prims.as_slice()),
            build_time: prep.bvh_build_time,
        });
        Ok(out)
    }
}
