//! `gpurt bench`, `watch`, `warm` and `info`: the commands around rendering.

use super::args::*;
use super::events::Events;
use super::render::default_output;
use super::signals::exit_cleanly_on;
use anyhow::Context;
use gpurt::gpu::{describe, GpuContext};
use gpurt::shader::ShaderSource;
use gpurt::{errln, outln};
use gpurt::{RenderOptions, Renderer};
use std::path::PathBuf;
use std::time::Instant;

pub(crate) fn bench(args: BenchArgs) -> anyhow::Result<()> {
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

pub(crate) fn watch(args: WatchArgs, events: Events) -> anyhow::Result<()> {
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
    exit_cleanly_on(&[signal_hook::consts::SIGTERM], events);
    let written = gpurt::watch::run(&renderer, opts, tx, rx)?;
    errln!("stopped; {}", gpurt::watch::last_image(&output, written));
    // Stopped by Ctrl-C: 130, as render exits.
    std::process::exit(130)
}

pub(crate) fn warm(args: WarmArgs) -> anyhow::Result<()> {
    let renderer = Renderer::gpu(ShaderSource::Embedded);
    let opts = RenderOptions { overrides: args.settings.overrides(), ..Default::default() };
    let scenes: Vec<Option<&std::path::Path>> =
        if args.scenes.is_empty() { vec![None] } else { args.scenes.iter().map(|p| Some(p.as_path())).collect() };
    // One scene per core at a time, each thread with its own device: compiles on one device wait
    // for each other (13 scenes cold on lavapipe, 2 cores: one device 16.2 s, one per thread 9.2 s).
    let warmed = in_parallel(
        &scenes,
        || Renderer::gpu(ShaderSource::Embedded),
        |own, path| -> anyhow::Result<_> {
            let scene = gpurt::load_scene(*path)?;
            Ok(own.warm(&scene, &opts)?)
        },
    );
    for (path, result) in scenes.iter().zip(warmed) {
        let name = path.map_or("the built-in showcase".into(), gpurt::console::shown);
        if let Some((report, time)) = result? {
            for note in &report.notes {
                errln!("note: {note}");
            }
            let how =
                if time.is_zero() { "compiled already in this run".to_string() } else { format!("{:.2} s", time.as_secs_f64()) };
            outln!("{name}: {how} ({} counts, pipeline cache {})", report.counts, report.pipeline_cache);
        }
    }
    // The threads' devices are gone: the adapter they used, named by this process's own.
    renderer.open()?;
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

/// The most threads `in_parallel` starts: each may open a device (lavapipe starts its own
/// threads per device).
const MAX_THREADS: usize = 8;

/// `f(state, item)` of every item, on as many threads as there are cores (at most one per item
/// and `MAX_THREADS`), each thread with its own `state` from `init`; the results in the items'
/// order.
fn in_parallel<T: Sync, S, R: Send>(items: &[T], init: impl Fn() -> S + Sync, f: impl Fn(&S, &T) -> R + Sync) -> Vec<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let n_threads = cores.min(items.len()).clamp(1, MAX_THREADS);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done: std::sync::Mutex<Vec<(usize, R)>> = std::sync::Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|s| {
        for _ in 0..n_threads {
            s.spawn(|| {
                let state = init();
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(item) = items.get(i) else { break };
                    let r = f(&state, item);
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((i, r));
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// Where Mesa keeps its shader cache (what lavapipe's compiled kernels are kept in), unless
/// `MESA_SHADER_CACHE_DISABLE` turns it off.
pub(crate) fn mesa_shader_cache_dir() -> Option<PathBuf> {
    use gpurt::gpu::pipeline_cache::{cache_home, env_path};
    if std::env::var("MESA_SHADER_CACHE_DISABLE").is_ok_and(|v| v == "true" || v == "1") {
        return None;
    }
    Some(env_path("MESA_SHADER_CACHE_DIR").or_else(cache_home)?.join("mesa_shader_cache"))
}

pub(crate) fn info() -> anyhow::Result<()> {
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
    outln!("  pipeline cache: {}", if ctx.pipeline_cache { "yes" } else { "no" });
    outln!("  ray queries: {}", if ctx.ray_queries { "yes (`--accel hardware`)" } else { "no (`--accel software` only)" });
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

/// `gpurt view`: the scene in a window, converging; the save key writes `--output`.
pub(crate) fn view(args: ViewArgs) -> anyhow::Result<()> {
    // Before the scene and the device: a headless machine is told at once.
    if !gpurt::view::has_display() {
        return Err(gpurt::Error::NoDisplay.into());
    }
    let scene = gpurt::load_scene(args.scene.as_deref())?;
    for w in &scene.warnings {
        errln!("warning: {w}");
    }
    let output = args.output.clone().unwrap_or_else(|| default_output(args.scene.as_deref()));
    let inputs = scene.input_files(args.scene.as_deref());
    gpurt::image_io::check_output(&output, &inputs).map_err(gpurt::Error::from)?;
    // As watch: the repository's shaders when run from a source checkout, so edits show live.
    let shaders = match (&args.shaders, gpurt::shader::repo_shader_dir()) {
        (Some(dir), _) => ShaderSource::Dir(dir.clone()),
        (None, Some(dir)) => ShaderSource::Dir(dir),
        (None, None) => ShaderSource::Embedded,
    };
    let renderer = Renderer::gpu(shaders);
    let mut overrides = args.settings.overrides();
    overrides.adaptive = Some(false);
    let render = gpurt::RenderOptions { overrides, ..Default::default() };
    let opts =
        gpurt::prepare::check_settings(&overrides.applied(&scene.render), &render).map_err(gpurt::Error::from).map(|()| {
            gpurt::view::ViewOptions { name: scene_name(args.scene.as_deref()), scene_path: args.scene.clone(), output, render }
        })?;
    gpurt::view::run(&renderer, scene, opts)?;
    Ok(())
}

/// The scene's file name for the window's title (the showcase without one).
fn scene_name(path: Option<&std::path::Path>) -> String {
    path.and_then(|p| p.file_name()).map_or_else(|| "showcase".to_string(), |n| n.to_string_lossy().into_owned())
}
