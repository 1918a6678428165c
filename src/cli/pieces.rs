//! `gpurt assemble` and `gpurt merge`: tiles and partial renders put together into the full image.

use super::args::{AssembleArgs, MergeArgs};
use gpurt::errln;
use std::path::PathBuf;
use std::time::Instant;

/// The pieces' placements and stamps, read from their headers, after checking the output path.
pub(crate) fn read_pieces(output: &std::path::Path, pieces: &[PathBuf]) -> anyhow::Result<Vec<(String, gpurt::tiles::TileInfo)>> {
    gpurt::image_io::check_output(output, pieces).map_err(gpurt::Error::from)?;
    let mut infos = Vec::with_capacity(pieces.len());
    for path in pieces {
        infos.push((gpurt::console::shown(path), gpurt::image_io::read_tile_info(path).map_err(gpurt::Error::from)?));
    }
    Ok(infos)
}

pub(crate) fn assemble(args: AssembleArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let infos = read_pieces(&args.output, &args.tiles)?;
    gpurt::tiles::check_cover(&infos).map_err(gpurt::Error::from)?;
    // The whole image with the tiles' stamp: the same bytes as a single render's PNG.
    let first = &infos[0].1;
    let meta = gpurt::tiles::TileInfo { region: gpurt::tiles::Region::full(first.width, first.height), ..first.clone() };
    let tiles: Vec<(PathBuf, gpurt::tiles::TileInfo)> =
        args.tiles.iter().cloned().zip(infos.iter().map(|(_, i)| i.clone())).collect();
    gpurt::image_io::assemble(&args.output, &tiles, &meta).map_err(gpurt::Error::from)?;
    errln!(
        "wrote {} ({}x{}) from {} tiles in {:.0} ms",
        gpurt::console::shown(&args.output),
        meta.width,
        meta.height,
        infos.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

pub(crate) fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let infos = read_pieces(&args.output, &args.partials)?;
    let order = gpurt::tiles::check_partials(&infos).map_err(gpurt::Error::from)?;
    let parts: Vec<(PathBuf, gpurt::tiles::TileInfo)> =
        order.iter().map(|&i| (args.partials[i].clone(), infos[i].1.clone())).collect();
    let meta = gpurt::tiles::TileInfo { samples: None, ..infos[0].1.clone() };
    gpurt::image_io::merge(&args.output, &parts, &meta).map_err(gpurt::Error::from)?;
    errln!(
        "wrote {} ({}x{}, {} samples) from {} partials in {:.0} ms",
        gpurt::console::shown(&args.output),
        meta.region.width(),
        meta.region.height(),
        infos[0].1.samples.map_or(0, |s| s.2),
        infos.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
