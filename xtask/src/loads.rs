//! `cargo xtask loads`: dependent random `vec4<u32>` loads from a storage buffer against `textureLoad` from an `rgba32uint` texture, on the adapter gpurt picks (is a BVH in textures worth it here?).

use anyhow::{anyhow, Context};
use wgpu::util::DeviceExt;

#[derive(clap::Args)]
pub struct Args {
    /// Alternating rounds of the two kernels (each reports the median of its dispatches).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..))]
    rounds: u32,
    /// Timed dispatches per kernel and round (after one untimed, which compiles).
    #[arg(long, default_value_t = 11, value_parser = clap::value_parser!(u32).range(1..))]
    dispatches: u32,
    /// Table sizes in vec4 entries (even, at most 2^25 and what the device's limits hold).
    #[arg(long, value_delimiter = ',', default_value = "65536,1048576")]
    entries: Vec<u32>,
    /// Steps of the chase per invocation; without it, 48 doubled until one dispatch of the
    /// buffer kernel takes 20 ms (a GPU needs thousands to outlast its submission; lavapipe caps
    /// loops at 65535 iterations).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..65536))]
    steps: Option<u32>,
}

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
/// Texels per texture row: inside WebGPU's default 8192.
const TEXTURE_WIDTH: u32 = 4096;

/// Each invocation chases a random cycle over pairs of entries, two loads per step (a BVH
/// node's size), so every load waits on the one before, as in a traversal.
const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> table: array<vec4<u32>>;
@group(0) @binding(1) var table_texture: texture_2d<u32>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;

fn hash_u32(x: u32) -> u32 {
    var h = x * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    return (h >> 22u) ^ h;
}

fn texel(ix: u32) -> vec4<u32> {
    return textureLoad(table_texture, vec2<u32>(ix % TEXTURE_WIDTHu, ix / TEXTURE_WIDTHu), 0);
}

@compute @workgroup_size(8, 8)
fn from_buffer(@builtin(global_invocation_id) gid: vec3<u32>) {
    var ix = (hash_u32(gid.x + WIDTHu * gid.y) % N_PAIRSu) * 2u;
    var acc = 0u;
    for (var i = 0u; i < STEPSu; i++) {
        let a = table[ix];
        let b = table[ix + 1u];
        acc += a.y ^ a.z ^ a.w ^ b.x ^ b.y;
        ix = a.x;
    }
    out[gid.y * WIDTHu + gid.x] = acc;
}

@compute @workgroup_size(8, 8)
fn from_texture(@builtin(global_invocation_id) gid: vec3<u32>) {
    var ix = (hash_u32(gid.x + WIDTHu * gid.y) % N_PAIRSu) * 2u;
    var acc = 0u;
    for (var i = 0u; i < STEPSu; i++) {
        let a = texel(ix);
        let b = texel(ix + 1u);
        acc += a.y ^ a.z ^ a.w ^ b.x ^ b.y;
        ix = a.x;
    }
    out[gid.y * WIDTHu + gid.x] = acc;
}
"#;

/// A random cycle through all pairs: entry 2k holds the next pair's first index.
fn table(n_entries: u32) -> Vec<[u32; 4]> {
    let n_pairs = n_entries / 2;
    let mut order: Vec<u32> = (0..n_pairs).collect();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for i in (1..order.len()).rev() {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        order.swap(i, (state >> 33) as usize % (i + 1));
    }
    let mut data = vec![[0u32; 4]; n_entries as usize];
    for k in 0..order.len() {
        let (a, b) = (order[k], order[(k + 1) % order.len()]);
        data[2 * a as usize] = [2 * b, a, b, 7];
        data[2 * a as usize + 1] = [3, 5, a ^ b, 1];
    }
    data
}

fn median_ms(
    ctx: &gpurt::gpu::GpuContext,
    pipeline: &wgpu::ComputePipeline,
    group: &wgpu::BindGroup,
    n: u32,
) -> anyhow::Result<f64> {
    let mut times = Vec::new();
    for i in 0..=n {
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, group, &[]);
            pass.dispatch_workgroups(WIDTH / 8, HEIGHT / 8, 1);
        }
        let start = std::time::Instant::now();
        ctx.queue.submit([encoder.finish()]);
        ctx.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| anyhow!("waiting for the device: {e}"))?;
        if i > 0 {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(crate::util::median(times))
}

/// The table in both forms, and the buffer the invocations write their sums to.
struct Tables {
    n_entries: u32,
    buffer: wgpu::Buffer,
    view: wgpu::TextureView,
    out: wgpu::Buffer,
}

fn tables(ctx: &gpurt::gpu::GpuContext, n: u32) -> anyhow::Result<Tables> {
    let limits = ctx.limits();
    let fits =
        (n as u64) * 16 <= limits.max_storage_buffer_binding_size && n.div_ceil(TEXTURE_WIDTH) <= limits.max_texture_dimension_2d;
    if n < 2 || !n.is_multiple_of(2) || n > 1 << 25 || !fits {
        return Err(anyhow!("--entries {n}: must be even, 2..=2^25, and fit this device's buffer and texture limits"));
    }
    let data = table(n);
    let buffer = ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("table"),
        contents: bytemuck::cast_slice(&data),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let rows = n.div_ceil(TEXTURE_WIDTH);
    let mut texels = data;
    texels.resize((TEXTURE_WIDTH * rows) as usize, [0; 4]);
    let texture = ctx.device.create_texture_with_data(
        &ctx.queue,
        &wgpu::TextureDescriptor {
            label: Some("table"),
            size: wgpu::Extent3d { width: TEXTURE_WIDTH, height: rows, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba32Uint,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        bytemuck::cast_slice(&texels),
    );
    let out = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("out"),
        size: (WIDTH * HEIGHT * 4) as u64,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    Ok(Tables { n_entries: n, buffer, view: texture.create_view(&Default::default()), out })
}

type Kernel = (wgpu::ComputePipeline, wgpu::BindGroup);

/// The buffer and the texture kernel over `t`, `steps` steps each.
fn kernels(ctx: &gpurt::gpu::GpuContext, t: &Tables, steps: u32) -> (Kernel, Kernel) {
    let source = KERNEL
        .replace("TEXTURE_WIDTHu", &format!("{TEXTURE_WIDTH}u"))
        .replace("WIDTHu", &format!("{WIDTH}u"))
        .replace("STEPSu", &format!("{steps}u"))
        .replace("N_PAIRSu", &format!("{}u", t.n_entries / 2));
    let desc = wgpu::ShaderModuleDescriptor { label: Some("loads"), source: wgpu::ShaderSource::Wgsl(source.into()) };
    // SAFETY: every index stays inside the table by construction (a cycle over its pairs), as
    // gpurt's own kernel is compiled without runtime checks.
    let module = unsafe { ctx.device.create_shader_module_trusted(desc, wgpu::ShaderRuntimeChecks::unchecked()) };
    let kernel = |entry: &str, binding: u32, resource: wgpu::BindingResource| {
        let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(entry),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry { binding, resource },
                wgpu::BindGroupEntry { binding: 2, resource: t.out.as_entire_binding() },
            ],
        });
        (pipeline, group)
    };
    (
        kernel("from_buffer", 0, t.buffer.as_entire_binding()),
        kernel("from_texture", 1, wgpu::BindingResource::TextureView(&t.view)),
    )
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let ctx = gpurt::gpu::GpuContext::new().context("opening the device")?;
    let first = tables(&ctx, *args.entries.first().ok_or_else(|| anyhow!("--entries: give at least one size"))?)?;
    let steps = match args.steps {
        Some(steps) => steps,
        None => {
            let mut steps = 48;
            while steps * 2 < 65536 {
                let (from_buffer, _) = kernels(&ctx, &first, steps);
                if median_ms(&ctx, &from_buffer.0, &from_buffer.1, 1)? >= 20.0 {
                    break;
                }
                steps *= 2;
            }
            steps
        }
    };
    println!(
        "{}: {WIDTH}×{HEIGHT} invocations, {steps} steps of two dependent vec4<u32> loads each, no runtime checks; \
         medians of {} dispatches (wall clock around submit and wait), {} alternating rounds",
        gpurt::gpu::describe(&ctx.info),
        args.dispatches,
        args.rounds
    );
    println!();
    println!("| entries | round | storage buffer (ms) | texture (ms) | buffer / texture |");
    println!("|---:|---:|---:|---:|---:|");
    // The first table, made for the calibration, is timed first.
    let mut made = Some(first);
    for &n in &args.entries {
        let t = match made.take() {
            Some(t) => t,
            None => tables(&ctx, n)?,
        };
        let (from_buffer, from_texture) = kernels(&ctx, &t, steps);
        for round in 1..=args.rounds {
            let b = median_ms(&ctx, &from_buffer.0, &from_buffer.1, args.dispatches)?;
            let x = median_ms(&ctx, &from_texture.0, &from_texture.1, args.dispatches)?;
            println!("| {n} | {round} | {b:.1} | {x:.1} | {:.2} |", b / x);
        }
    }
    Ok(())
}
