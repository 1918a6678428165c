//! What a render reports: its BVH, its outputs, one summary line (the GPU's or the f64 reference's) and the `--stats-json` line.

use gpurt::{errln, outln, RenderOptions, RenderOutput, Renderer};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// "4 spp", or "adaptive: 16 spp at 3.1% of pixels" (of the `n_pixels` rendered: a tile's own).
pub(crate) fn sampling(r: &gpurt::scene::RenderSettings, n_refined: u64, n_pixels: u64, range: Option<(u32, u32)>) -> String {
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

/// The BVH's size and build time, where the render built one.
pub(crate) fn bvh(out: &RenderOutput) {
    if let Some(b) = &out.bvh {
        let over = match b.n_instances {
            0 => format!("{} primitives", b.n_prims),
            n => format!("{} primitives and instances ({n} instances of {} meshes)", b.n_prims, b.n_meshes),
        };
        errln!(
            "BVH: {} nodes over {over} ({:.1} MiB), built in {:.0} ms",
            b.n_nodes,
            b.bytes as f64 / (1 << 20) as f64,
            b.build_time.as_secs_f64() * 1e3
        );
    }
}

/// The diagnostic images written beside the output.
pub(crate) fn aovs(paths: &[PathBuf]) {
    for p in paths {
        errln!("wrote {}", gpurt::console::shown(p));
    }
}

/// What the summary line tells of a written render.
pub(crate) struct Written<'a> {
    pub output: &'a Path,
    pub out: &'a RenderOutput,
    pub settings: &'a gpurt::scene::RenderSettings,
    pub opts: &'a RenderOptions,
    pub total: Duration,
    pub renderer: &'a Renderer,
    pub cpu: bool,
}

/// "wrote OUT (SIZE, SAMPLING, depth D) in T ms" and, for the GPU, its trace time, ray rate,
/// cut rays and adapter; for the f64 reference, its rays and depth-capped rays.
pub(crate) fn wrote(w: &Written) {
    let (s, settings) = (&w.out.stats, w.settings);
    let n_pixels = u64::from(w.out.image.width) * u64::from(w.out.image.height);
    let size = match w.opts.region {
        Some(r) => format!("region {r} of {}x{}", settings.width, settings.height),
        None => format!("{}x{}", settings.width, settings.height),
    };
    let head = format!(
        "wrote {} ({}, {}, depth {}) in {:.0} ms",
        gpurt::console::shown(w.output),
        size,
        sampling(settings, w.out.n_refined, n_pixels, w.opts.sample_range),
        settings.max_depth,
        w.total.as_secs_f64() * 1e3,
    );
    if w.cpu {
        errln!("{head} with the f64 CPU reference: {} rays, {} cut at the depth cap", s.n_rays, s.n_depth_cap);
        return;
    }
    let mrays = s.n_rays as f64 / w.out.trace_time.as_secs_f64().max(1e-9) / 1e6;
    let cut = if settings.cutoff > 0.0 { format!(", {} below the cut-off", s.n_cutoff) } else { String::new() };
    errln!(
        "{head}: trace {:.1} ms ({}), {} rays ({mrays:.1} Mrays/s), {} cut at the depth cap{cut}, on {}",
        w.out.trace_time.as_secs_f64() * 1e3,
        w.out.trace_timer,
        s.n_rays,
        s.n_depth_cap,
        w.renderer.device()
    );
}

/// `--stats-json`: one JSON line of timings and counters on stdout.
pub(crate) fn stats_json(out: &RenderOutput, total: Duration, renderer: &Renderer) {
    let s = &out.stats;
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
        "bvh_bytes": out.bvh.map_or(0, |b| b.bytes),
        "instances": out.bvh.map_or(0, |b| b.n_instances),
        "scene_bytes": out.scene_bytes,
        "bvh_overflow": s.n_bvh_overflow,
        "weight_range": s.n_weight_range,
        "refined": out.n_refined,
        "adapter": renderer.device(),
        "counts": out.kernel.as_ref().map(|k| k.counts),
        "scene_tables": out.kernel.as_ref().map(|k| k.scene_tables),
        "driver_class": out.kernel.as_ref().map(|k| k.driver),
        "pipeline_cache": out.kernel.as_ref().map(|k| k.pipeline_cache),
        "accel": out.kernel.as_ref().map(|k| k.accel),
        "accel_build_s": out.accel_build_time.as_secs_f64(),
        "lavapipe_vector_bits": std::env::var("LP_NATIVE_VECTOR_WIDTH").ok(),
    });
    outln!("{json}");
}
