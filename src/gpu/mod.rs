//! Everything wgpu: adapter selection, the device, the tracing pipeline and tiled dispatch.

mod accel;
pub mod pipeline_cache;
pub mod present;
mod render;
pub mod tuning;

pub use render::{check_size, workgroup_stacks, CacheState, Kernel};

use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found{0}. For a software Vulkan device install Mesa's lavapipe \
         (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`) and run with WGPU_BACKEND=vulkan"
    )]
    NoAdapter(String),
    #[error("no adapter matches {wanted}; available: {available}")]
    NoMatchingAdapter { wanted: String, available: String },
    #[error("cannot open a device on {adapter}: {message}")]
    RequestDevice { adapter: String, message: String },
    #[error(transparent)]
    Shader(#[from] crate::shader::ShaderError),
    #[error("the GPU rejected the pipeline: {0}")]
    Pipeline(String),
    /// A window's surface could not be made or shown (`gpurt view`).
    #[error("the window: {0}")]
    Surface(String),
    #[error("the GPU did not finish within {0:?} (hung shader or device lost); set GPURT_GPU_TIMEOUT_S to wait longer")]
    Timeout(Duration),
    #[error("GPU failure: {0}")]
    Device(String),
    #[error(
        "accel = \"hardware\" needs ray queries, which {adapter} does not have (see `gpurt info`); \
         use `--accel software` or `auto`"
    )]
    NoRayQueries { adapter: String },
    #[error("{field} = {value} is beyond what the adapter can hold ({limit})")]
    TooLarge { field: &'static str, value: u64, limit: String },
}

/// An opened adapter, device and queue.
pub struct GpuContext {
    /// The instance the adapter came from (a window's surface must come from it too).
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub timestamps: bool,
    /// The device can create pipeline caches (`gpu::pipeline_cache`).
    pub pipeline_cache: bool,
    /// The device has ray queries (`--accel hardware`, `gpu::accel`).
    pub ray_queries: bool,
    /// Errors the device reported outside an error scope (e.g. device loss), newest last.
    errors: Arc<Mutex<Vec<String>>>,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu can see under the current `WGPU_BACKEND`.
pub fn list_adapters() -> Vec<wgpu::AdapterInfo> {
    let instance = instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all())).iter().map(|a| a.get_info()).collect()
}

/// An adapter asked for by the command line (`--adapter`): its place in `list_adapters`'s order
/// (what `gpurt info` numbers), or a case-insensitive part of its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdapterChoice {
    Index(usize),
    Name(String),
}

impl AdapterChoice {
    /// A number is an index, anything else a name.
    pub fn parse(text: &str) -> Result<AdapterChoice, NoAdapterChoice> {
        if text.trim().is_empty() {
            return Err(NoAdapterChoice);
        }
        Ok(text.trim().parse().map(AdapterChoice::Index).unwrap_or_else(|_| AdapterChoice::Name(text.to_string())))
    }
}

/// An empty `--adapter`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("an adapter index (see `gpurt info`) or part of its name")]
pub struct NoAdapterChoice;

static CHOICE: OnceLock<AdapterChoice> = OnceLock::new();

/// Makes every device this process opens use `choice` (before the first one is opened).
pub fn choose_adapter(choice: AdapterChoice) {
    let _ = CHOICE.set(choice);
}

/// Picks an adapter: `--adapter` (`choose_adapter`) first, else the way wgpu's tools do:
/// `WGPU_BACKEND` filters backends, `WGPU_ADAPTER_NAME` picks by case-insensitive substring,
/// otherwise the default (high-performance first) adapter.
fn select_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter, GpuError> {
    let wanted = match CHOICE.get() {
        Some(c) => Some(c.clone()),
        None => std::env::var("WGPU_ADAPTER_NAME").ok().map(AdapterChoice::Name),
    };
    if let Some(choice) = wanted {
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        let names: Vec<String> = adapters.iter().enumerate().map(|(i, a)| format!("{i}: {}", describe(&a.get_info()))).collect();
        let available = if names.is_empty() { "none".into() } else { names.join(", ") };
        return match choice {
            AdapterChoice::Index(i) => adapters
                .into_iter()
                .nth(i)
                .ok_or_else(|| GpuError::NoMatchingAdapter { wanted: format!("--adapter {i}"), available }),
            AdapterChoice::Name(name) => {
                let needle = name.to_lowercase();
                let how =
                    if CHOICE.get().is_some() { format!("--adapter {name:?}") } else { format!("WGPU_ADAPTER_NAME={name:?}") };
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&needle))
                    .ok_or(GpuError::NoMatchingAdapter { wanted: how, available })
            }
        };
    }
    let options = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::from_env().unwrap_or(wgpu::PowerPreference::HighPerformance),
        ..Default::default()
    };
    pollster::block_on(instance.request_adapter(&options)).map_err(|e| {
        let backend = std::env::var("WGPU_BACKEND").map(|b| format!(" (WGPU_BACKEND={b})")).unwrap_or_default();
        GpuError::NoAdapter(format!("{backend}: {e}"))
    })
}

/// "name (backend, device type)".
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

impl GpuContext {
    pub fn new() -> Result<Self, GpuError> {
        let instance = instance();
        let adapter = select_adapter(&instance)?;
        let info = adapter.get_info();
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let pipeline_cache = adapter.features().contains(wgpu::Features::PIPELINE_CACHE);
        let mut required_features = wgpu::Features::empty();
        required_features.set(wgpu::Features::TIMESTAMP_QUERY, timestamps);
        required_features.set(wgpu::Features::PIPELINE_CACHE, pipeline_cache);
        let ray_queries = adapter.features().contains(wgpu::Features::EXPERIMENTAL_RAY_QUERY);
        required_features.set(wgpu::Features::EXPERIMENTAL_RAY_QUERY, ray_queries);
        // WebGPU defaults (so every adapter behaves alike), but all the buffer room the adapter has.
        let adapter_limits = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: adapter_limits.max_storage_buffer_binding_size,
            max_buffer_size: adapter_limits.max_buffer_size,
            max_storage_buffers_per_shader_stage: adapter_limits.max_storage_buffers_per_shader_stage,
            max_compute_workgroup_storage_size: adapter_limits.max_compute_workgroup_storage_size,
            ..wgpu::Limits::default()
        };
        let limits = if ray_queries { limits.using_acceleration_structure_values(adapter_limits) } else { limits };
        let desc = wgpu::DeviceDescriptor {
            label: Some("gpurt"),
            required_features,
            required_limits: limits,
            experimental_features: if ray_queries {
                // SAFETY: wgpu's ray queries are experimental (possible bugs, not a contract);
                // they run only where a render asks for the hardware structure
                // (`tuning::ray_queries`), and the software BVH stays the default where they
                // were not measured faster.
                unsafe { wgpu::ExperimentalFeatures::enabled() }
            } else {
                wgpu::ExperimentalFeatures::disabled()
            },
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| GpuError::RequestDevice { adapter: describe(&info), message: e.to_string() })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut list) = sink.lock() {
                list.push(e.to_string());
            }
        }));
        Ok(GpuContext { instance, adapter, device, queue, info, timestamps, pipeline_cache, ray_queries, errors })
    }

    /// Fails with the first error the device reported since the last call.
    pub(crate) fn take_error(&self) -> Result<(), GpuError> {
        let mut list = self.errors.lock().map_err(|_| GpuError::Device("error log poisoned".into()))?;
        let first = list.drain(..).next();
        match first {
            Some(e) => Err(GpuError::Device(e)),
            None => Ok(()),
        }
    }

    pub fn limits(&self) -> wgpu::Limits {
        self.device.limits()
    }
}

/// How long one GPU submission may take before the render fails (default 120 s).
pub fn gpu_timeout() -> Duration {
    // Checked at start (`env::check`); an unchecked bad value falls back to the default.
    let secs = crate::env::get("GPURT_GPU_TIMEOUT_S").and_then(|s| crate::env::gpu_timeout_s(&s));
    Duration::from_secs_f64(secs.unwrap_or(120.0))
}
