//! `gpurt render`: the scene loaded and checked, its outputs checked before any work, the render traced with its progress, written and reported.

use super::args::{AaArg, RenderArgs};
use super::events::Events;
use super::report;
use super::signals::exit_cleanly_on_signals;
use gpurt::shader::ShaderSource;
use gpurt::{errln, errs, RenderOptions, RenderOutput, RenderStats, Renderer};
use sha2::Digest;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub(crate) fn render(args: RenderArgs, events: Events) -> anyhow::Result<()> {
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
        render_with(&args, &renderer, start, events)
    })
}

/// A render, from its scene to its report, once the renderer is chosen.
fn render_with(args: &RenderArgs, renderer: &Renderer, start: Instant, events: Events) -> anyhow::Result<()> {
    let scene = load(args)?;
    let output = args.output.clone().unwrap_or_else(|| default_output(args.scene.as_deref()));
    check_outputs(args, &scene, &output)?;
    warn_of_unused_flags(args, &scene);
    let opts = options(args, &scene)?;
    check_pieces(&opts, &output)?;
    let settings = opts.overrides.applied(&scene.render);
    let meta = tile_info(args, &scene, &opts, &settings);
    if args.skip_existing && gpurt::image_io::holds_render(&output, &meta) {
        if events.jsonl() {
            events.skipped(&output);
        } else if !args.quiet {
            errln!("skipped {}: it holds this render already (same stamp and region)", gpurt::console::shown(&output));
        }
        return Ok(());
    }
    events.started(&output, &meta, &settings);
    exit_cleanly_on_signals(events);
    let out = trace(args, renderer, &scene, &opts, events)?;
    warn_status(&out.stats);
    for note in out.kernel.iter().flat_map(|k| &k.notes) {
        errln!("note: {note}");
    }
    let aovs = save_outputs(&out.image, out.aov.as_deref(), &output, &meta, &args.aov)?;
    if events.jsonl() {
        let bytes = std::fs::read(&output)
            .map_err(|source| gpurt::Error::from(gpurt::image_io::OutputError::Io { path: output.clone(), source }))?;
        events.done(&output, &gpurt::tiles::hex(&sha2::Sha256::digest(&bytes)), start.elapsed().as_secs_f64());
    }
    let total = start.elapsed();
    if !args.quiet {
        report::bvh(&out);
        report::aovs(&aovs);
        report::wrote(&report::Written {
            output: &output,
            out: &out,
            settings: &settings,
            opts: &opts,
            total,
            renderer,
            cpu: args.cpu,
        });
    }
    if args.stats_json {
        report::stats_json(&out, total, renderer);
    }
    fail_on_non_finite(&out.stats)
}

/// The scene, its warnings printed and (unless quiet) each mesh's placement.
fn load(args: &RenderArgs) -> anyhow::Result<gpurt::scene::Scene> {
    let scene = gpurt::load_scene(args.scene.as_deref())?;
    for w in &scene.warnings {
        errln!("warning: {w}");
    }
    if !args.quiet {
        for m in &scene.meshes {
            let f = |v: glam::DVec3| format!("[{:.4}, {:.4}, {:.4}]", v.x, v.y, v.z);
            errln!("mesh {}: {} triangles, bounds {} to {}", m.file, m.n_triangles, f(m.lo), f(m.hi));
        }
        if !scene.instances.is_empty() {
            let unique: usize = scene.shared_meshes.iter().map(|m| m.triangles.len()).sum();
            errln!(
                "instances: {} placements of {} meshes stored once ({unique} triangles); {} triangles placed in all",
                scene.instances.len(),
                scene.shared_meshes.len(),
                scene.placed_triangles()
            );
        }
    }
    Ok(scene)
}

/// Adaptive settings of a uniform render do nothing: say so rather than ignore them.
fn warn_of_unused_flags(args: &RenderArgs, scene: &gpurt::scene::Scene) {
    let adaptive = args.settings.aa.map_or(scene.render.adaptive.is_some(), |a| matches!(a, AaArg::Adaptive));
    if adaptive {
        return;
    }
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

/// The library's options from the arguments.
fn options(args: &RenderArgs, scene: &gpurt::scene::Scene) -> anyhow::Result<RenderOptions> {
    Ok(RenderOptions {
        overrides: args.settings.overrides(),
        bvh: args.bvh.into(),
        counts: args.counts.into(),
        tables: args.scene_tables.into(),
        aov: !args.aov.is_empty(),
        region: region(args, scene)?,
        sample_range: args.sample_range,
    })
}

/// A partial is written as EXR (linear sums), and diagnostic images only for whole renders.
fn check_pieces(opts: &RenderOptions, output: &Path) -> anyhow::Result<()> {
    if opts.sample_range.is_some()
        && gpurt::image_io::check_output_path(output).map_err(gpurt::Error::from)? != gpurt::image_io::Format::Exr
    {
        anyhow::bail!(gpurt::Error::from(gpurt::image_io::OutputError::Tile {
            path: output.to_path_buf(),
            message: "a partial (--sample-range) holds linear sums: write it as .exr".into(),
        }));
    }
    if opts.sample_range.is_some() && opts.aov {
        anyhow::bail!(gpurt::Error::from(gpurt::limits::LimitError {
            what: "--sample-range with --aov".into(),
            limit: "partials are uniform sample sums; diagnostic images are written for whole renders only".into(),
        }));
    }
    if opts.region.is_some() && opts.aov {
        anyhow::bail!(gpurt::Error::from(gpurt::limits::LimitError {
            what: "--aov with --region/--tile".into(),
            limit: "diagnostic images are written for whole renders only".into(),
        }));
    }
    Ok(())
}

/// What the output holds: its region of the full image, the render's stamp and its samples.
fn tile_info(
    args: &RenderArgs,
    scene: &gpurt::scene::Scene,
    opts: &RenderOptions,
    settings: &gpurt::scene::RenderSettings,
) -> gpurt::tiles::TileInfo {
    let engine = match (&args.cpu, &args.shaders) {
        (true, _) => "f64 reference".to_string(),
        (false, Some(dir)) => format!("gpu, shaders from {}", gpurt::console::shown(dir)),
        (false, None) => "gpu".to_string(),
    };
    gpurt::tiles::TileInfo {
        region: opts.region.unwrap_or(gpurt::tiles::Region::full(settings.width, settings.height)),
        width: settings.width,
        height: settings.height,
        stamp: gpurt::tiles::stamp(scene, settings, &engine, opts.bvh),
        samples: opts.sample_range.map(|(begin, end)| (begin, end, settings.samples)),
    }
}

/// The render, its progress reported as events or a line on a terminal; with `--repeat`, the
/// median trace time of that many.
fn trace(
    args: &RenderArgs,
    renderer: &Renderer,
    scene: &gpurt::scene::Scene,
    opts: &RenderOptions,
    events: Events,
) -> anyhow::Result<RenderOutput> {
    let show_progress = !args.quiet && std::io::stderr().is_terminal();
    let mut progress = |done: u32, total: u32| {
        if events.jsonl() {
            events.progress(done, total);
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
    let mut out = renderer.render(scene, opts, &mut progress)?;
    if args.repeat > 1 {
        let mut times = vec![out.trace_time];
        for _ in 1..args.repeat {
            times.push(renderer.render(scene, opts, &mut |_, _| {})?.trace_time);
        }
        times.sort();
        out.trace_time = times[times.len() / 2];
    }
    Ok(out)
}

/// The AOV channels to write, by name and channel of the diagnostic buffer.
fn aov_channels(names: &[String]) -> Vec<(&'static str, usize)> {
    gpurt::AOVS.into_iter().filter(|(n, _)| names.iter().any(|a| a == n || a == "all")).collect()
}

/// Where each requested AOV goes: `<output without its extension>.<name>.exr`.
pub(crate) fn aov_paths(output: &Path, names: &[String]) -> Vec<(&'static str, usize, PathBuf)> {
    aov_channels(names).into_iter().map(|(name, channel)| (name, channel, output.with_extension(format!("{name}.exr")))).collect()
}

/// Writes the image and each requested AOV channel (grey EXRs beside it), all or none.
fn save_outputs(
    image: &gpurt::image_io::Image,
    aov: Option<&[[f32; 4]]>,
    output: &Path,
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

/// Checks the outputs (the image and its AOVs) before anything is rendered; the library checks
/// the scene against the options (`prepare`) before any image memory or GPU work.
fn check_outputs(args: &RenderArgs, scene: &gpurt::scene::Scene, output: &Path) -> anyhow::Result<()> {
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
        .map_err(|e| gpurt::Error::from(gpurt::limits::LimitError { what: format!("--tile {k}/{n}"), limit: e.to_string() }))?;
    Ok(Some(tile))
}

pub(crate) fn default_output(scene: Option<&Path>) -> PathBuf {
    let stem = scene.and_then(|p| p.file_stem()).map_or("showcase".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.png"))
}
