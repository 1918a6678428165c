//! `gpurt compare`: two images (or a tile and the full image it belongs to), their error metrics and a difference image.

use super::args::CompareArgs;
use super::events::Events;
use super::signals::exit_cleanly_on_signals;
use gpurt::{errln, outln};

pub(crate) fn compare(args: CompareArgs, events: Events) -> anyhow::Result<()> {
    if let Some(d) = &args.diff {
        gpurt::image_io::check_output(d, &[args.a.clone(), args.b.clone()]).map_err(gpurt::Error::from)?;
        exit_cleanly_on_signals(events);
    }
    let (a, b) = aligned(compare_input(&args.a)?, compare_input(&args.b)?, &args.a, &args.b)?;
    let c = gpurt::compare::compare(&a, &b).map_err(gpurt::Error::from)?;
    if let Some(d) = &args.diff {
        gpurt::image_io::COMMITS.next_are_last();
        gpurt::image_io::save_diff(&gpurt::compare::diff8(&a, &b), a.width, a.height, d).map_err(gpurt::Error::from)?;
    }
    if args.json {
        outln!("{}", c.to_json());
    } else {
        outln!("{c}");
    }
    Ok(())
}

/// An image for `compare`: a gpurt tile (a region of a larger render, or a partial) as its own
/// pixels with its placement; any other image whole. Warns of partials and non-finite pixels.
pub(crate) fn compare_input(path: &std::path::Path) -> anyhow::Result<(gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>)> {
    let tile = gpurt::image_io::read_tile_info(path)
        .ok()
        .filter(|i| i.region != gpurt::tiles::Region::full(i.width, i.height) || i.samples.is_some());
    let (image, info) = match tile {
        Some(_) => {
            let (info, image) = gpurt::image_io::load_tile(path).map_err(gpurt::Error::from)?;
            (image, Some(info))
        }
        None => (gpurt::image_io::load(path).map_err(gpurt::Error::from)?, None),
    };
    if let Some((b, e, n)) = info.as_ref().and_then(|i| i.samples) {
        errln!(
            "warning: {} is a partial (samples {b}..{e} of {n}): its pixels are those samples' sum over {n}",
            gpurt::console::shown(path)
        );
    }
    let bad = image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count();
    if bad > 0 {
        errln!("warning: {} has {bad} non-finite pixels", gpurt::console::shown(path));
    }
    Ok((image, info))
}

/// The two images over the same pixels: two tiles of one region as they are, a tile against the
/// same crop of a full image of its render's size; anything else is an input error naming both.
pub(crate) fn aligned(
    a: (gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>),
    b: (gpurt::image_io::Image, Option<gpurt::tiles::TileInfo>),
    a_path: &std::path::Path,
    b_path: &std::path::Path,
) -> anyhow::Result<(gpurt::image_io::Image, gpurt::image_io::Image)> {
    let refuse = |message: String| -> anyhow::Error {
        gpurt::Error::from(gpurt::image_io::OutputError::Input { path: a_path.to_path_buf(), message }).into()
    };
    match (&a.1, &b.1) {
        (Some(ta), Some(tb)) if ta.region != tb.region || (ta.width, ta.height) != (tb.width, tb.height) => Err(refuse(format!(
            "{} holds region {} of {}x{}, {} region {} of {}x{}: compare tiles of one region",
            gpurt::console::shown(a_path),
            ta.region,
            ta.width,
            ta.height,
            gpurt::console::shown(b_path),
            tb.region,
            tb.width,
            tb.height
        ))),
        (Some(t), None) | (None, Some(t)) => {
            let a_is_tile = a.1.is_some();
            let (full, full_path, tile_path) = if a_is_tile { (&b.0, b_path, a_path) } else { (&a.0, a_path, b_path) };
            if (full.width, full.height) != (t.width, t.height) {
                return Err(refuse(format!(
                    "{} is region {} of a {}x{} render, {} is {}x{}: compare a tile with the full render it is part of",
                    gpurt::console::shown(tile_path),
                    t.region,
                    t.width,
                    t.height,
                    gpurt::console::shown(full_path),
                    full.width,
                    full.height
                )));
            }
            let cropped = full.crop(t.region);
            Ok(if a_is_tile { (a.0, cropped) } else { (cropped, b.0) })
        }
        _ => Ok((a.0, b.0)),
    }
}
