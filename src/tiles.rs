//! Rendering in pieces: image regions, the fixed tile layout, the stamp that ties a piece to its scene and settings, assembling tiles into the full image and checking sample partials before they are merged.

use crate::scene::kinds::{Kind, KINDS};
use crate::scene::{RenderSettings, Scene};
use sha2::{Digest, Sha256};
use std::fmt;

/// A rectangle of the full image in pixel coordinates, half-open: columns x0..x1, rows y0..y1
/// (row 0 at the top).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Region {
    pub fn full(width: u32, height: u32) -> Self {
        Region { x0: 0, y0: 0, x1: width, y1: height }
    }

    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    /// `x0,y0,x1,y1` (as `--region` takes it).
    pub fn parse(text: &str) -> Result<Region, RegionError> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        let bad = || RegionError::Malformed(text.to_string());
        let [x0, y0, x1, y1] = parts.as_slice() else { return Err(bad()) };
        let n = |s: &str| s.parse::<u32>().map_err(|_| bad());
        let r = Region { x0: n(x0)?, y0: n(y0)?, x1: n(x1)?, y1: n(y1)? };
        if r.x1 <= r.x0 || r.y1 <= r.y0 {
            return Err(RegionError::Empty(text.to_string()));
        }
        Ok(r)
    }

    /// Whether the region lies inside a `width × height` image.
    pub fn check(&self, width: u32, height: u32) -> Result<(), RegionError> {
        if self.x1 > width || self.y1 > height {
            return Err(RegionError::Outside { region: *self, width, height });
        }
        Ok(())
    }

    /// The region's pixels as indices into the full image, row by row.
    pub fn pixels(&self, image_width: u32) -> Vec<u32> {
        (self.y0..self.y1).flat_map(|y| (self.x0..self.x1).map(move |x| y * image_width + x)).collect()
    }
}

impl fmt::Display for Region {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// A region or tile that does not parse or does not fit its image.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RegionError {
    #[error("`{0}`: expected x0,y0,x1,y1 (four whole numbers, half-open pixel coordinates)")]
    Malformed(String),
    #[error("`{0}`: the region is empty (x1 must exceed x0 and y1 must exceed y0)")]
    Empty(String),
    #[error("region {region} reaches outside the {width}×{height} image")]
    Outside { region: Region, width: u32, height: u32 },
    #[error("`{0}`: expected k/N with 0 <= k < N (tile k of N, counted from 0)")]
    BadTile(String),
    #[error("{n} tiles of a {height}-row image: a tile is at least one row (use at most {height})")]
    TooManyTiles { n: u32, height: u32 },
}

/// The pixels one render pass traces: rows of the full image (all of them, or a tile's), or a list
/// of pixels (y · width + x; adaptive sampling, regions narrower than the image), either a pass
/// per sample (`List`, the sums of a row render) or every sample of a pixel at once on
/// neighbouring invocations (`Samples`, adaptive refinement; the sum of the same sample values in
/// the same order, so equal to `List`'s to within a rounding where the compiler fuses a multiply
/// into an add).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pixels<'a> {
    Rows(std::ops::Range<u32>),
    List(&'a [u32]),
    Samples(&'a [u32]),
}

/// `k/N` (as `--tile` takes it): tile k of N, counted from 0 (Slurm's `$SLURM_ARRAY_TASK_ID` of
/// an array `--array=0-(N-1)`).
pub fn parse_tile(text: &str) -> Result<(u32, u32), RegionError> {
    let bad = || RegionError::BadTile(text.to_string());
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    let (k, n) = (k.trim().parse::<u32>().map_err(|_| bad())?, n.trim().parse::<u32>().map_err(|_| bad())?);
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// Tile k of N of a `width × height` image: full-width strips of rows, tile k holding rows
/// ⌊k·height/N⌋ up to ⌊(k+1)·height/N⌋, so the N tiles cover the image exactly once and differ in
/// height by at most one row.
pub fn tile(k: u32, n: u32, width: u32, height: u32) -> Result<Region, RegionError> {
    if n > height {
        return Err(RegionError::TooManyTiles { n, height });
    }
    let row = |i: u32| (i as u64 * height as u64 / n as u64) as u32;
    Ok(Region { x0: 0, y0: row(k), x1: width, y1: row(k + 1) })
}

/// What a tile file carries besides its pixels: where they go and what made them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TileInfo {
    pub region: Region,
    /// The full image's size.
    pub width: u32,
    pub height: u32,
    /// See `stamp`.
    pub stamp: String,
    /// A partial render's samples: begin..end of the pattern's `n` (`--sample-range`), as
    /// (begin, end, n); None for a render of every sample.
    pub samples: Option<(u32, u32, u32)>,
}

/// A hex SHA-256 over everything that decides a render's pixels: gpurt's version, the renderer
/// (`engine`: the GPU kernel or the f64 reference), the scene's content after parsing (camera,
/// lights, materials, primitives, texture texels, mesh triangles; not file names or paths) and the
/// render settings after overrides. Tiles and partials from other scenes or settings differ in it.
pub fn stamp(scene: &Scene, settings: &RenderSettings, engine: &str, bvh: crate::BvhChoice) -> String {
    let mut h = Sha256::new();
    let mut text = |t: String| {
        h.update((t.len() as u64).to_le_bytes());
        h.update(t.as_bytes());
    };
    text(format!("gpurt {}", env!("CARGO_PKG_VERSION")));
    text(engine.to_string());
    text(format!("{bvh:?}"));
    text(format!("{settings:?}"));
    text(format!("{:?}", scene.camera));
    text(format!("{:?}", scene.lights));
    text(format!("{:?}", scene.materials));
    // Only where there is one: the stamps of scenes without stay as they were. (Its texels are
    // among the textures, below.)
    if let Some(e) = &scene.environment {
        text(format!("{e:?}"));
    }
    // Every kind's primitives: one left out would keep a stale tile under --skip-existing.
    for kind in KINDS {
        match kind {
            Kind::Sphere => text(format!("{:?}", scene.spheres)),
            Kind::Polygon => text(format!("{:?}", scene.polygons)),
            // Only where there are some: the stamps of scenes from before discs stay as they were.
            Kind::Disc if scene.discs.is_empty() => {}
            Kind::Disc => text(format!("{:?}", scene.discs)),
            Kind::Box if scene.boxes.is_empty() => {}
            Kind::Box => text(format!("{:?}", scene.boxes)),
            Kind::Cylinder if scene.cylinders.is_empty() => {}
            Kind::Cylinder => text(format!("{:?}", scene.cylinders)),
            Kind::Plane if scene.planes.is_empty() => {}
            Kind::Plane => text(format!("{:?}", scene.planes)),
            // Numbers in bulk, after the texels (below).
            Kind::Triangle => {}
        }
    }
    // Numbers as little-endian bytes, hashed in blocks (one `update` per number cost more than
    // the render of a small image); texels straight from memory where that is their layout.
    let mut block = Block { h, bytes: Vec::with_capacity(1 << 16) };
    for t in &scene.textures {
        let base = &t.levels[0];
        block.feed(&base.width.to_le_bytes());
        block.feed(&base.height.to_le_bytes());
        if cfg!(target_endian = "little") {
            block.flush();
            block.h.update(bytemuck::cast_slice::<[f32; 3], u8>(&base.texels));
        } else {
            for c in base.texels.iter().flatten() {
                block.feed(&c.to_le_bytes());
            }
        }
    }
    for t in &scene.triangles {
        for c in t.v.iter().chain(&t.n).flat_map(|v| v.to_array()).chain(t.uv.iter().flat_map(|uv| [uv.x, uv.y])) {
            block.feed(&c.to_le_bytes());
        }
        block.feed(&(t.material_ix as u64).to_le_bytes());
    }
    block.flush();
    let h = block.h;
    hex(&h.finalize())
}

/// Bytes gathered before they are hashed.
struct Block {
    h: Sha256,
    bytes: Vec<u8>,
}

impl Block {
    fn feed(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
        if self.bytes.len() >= 1 << 16 {
            self.flush();
        }
    }

    fn flush(&mut self) {
        self.h.update(&self.bytes);
        self.bytes.clear();
    }
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Why a set of tiles does not make one image.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AssembleError {
    #[error("no tiles given")]
    NoTiles,
    #[error("{file}: its stamp or image size differs from {first}'s (another scene, other settings or another gpurt)")]
    Mismatch { file: String, first: String },
    #[error("{file}: region {region} reaches outside the {width}×{height} image")]
    Outside { file: String, region: Region, width: u32, height: u32 },
    #[error("{file} and {other} overlap (pixel {x},{y})")]
    Overlap { file: String, other: String, x: u32, y: u32 },
    #[error("{file} is a partial render (--sample-range): merge partials with `gpurt merge` first")]
    Partial { file: String },
    #[error("{file} is a render of every sample, not a partial (--sample-range)")]
    NotPartial { file: String },
    #[error(
        "{file}: its samples {range} are not the next of the pattern (expected {expected}); the partials must cover 0..{n} once"
    )]
    Samples { file: String, range: String, expected: u32, n: u32 },
    #[error("{file}: region {region} differs from {first}'s; partials to merge cover the same pixels")]
    RegionMismatch { file: String, first: String, region: Region },
    #[error("the partials end at sample {end} of {n}: samples {end}..{n} are missing")]
    SamplesMissing { end: u32, n: u32 },
    #[error("the tiles leave {n_missing} pixels uncovered, the first at {x},{y} (row {y} has {row_missing} missing)")]
    Missing { n_missing: u64, x: u32, y: u32, row_missing: u32 },
}

/// Checks that tiles (each a file name and its placement) share one stamp and image size and cover
/// the image exactly once, without a per-pixel map: the rows where the set of tiles crossing a row
/// changes split the image into bands, and in each band the tiles' column ranges must tile 0..width.
pub fn check_cover(tiles: &[(String, TileInfo)]) -> Result<(), AssembleError> {
    let (first_name, first) = tiles.first().ok_or(AssembleError::NoTiles)?;
    let (width, height) = (first.width, first.height);
    for (name, info) in tiles {
        if info.stamp != first.stamp || (info.width, info.height) != (width, height) {
            return Err(AssembleError::Mismatch { file: name.clone(), first: first_name.clone() });
        }
        if info.samples.is_some() {
            return Err(AssembleError::Partial { file: name.clone() });
        }
        if info.region.check(width, height).is_err() {
            return Err(AssembleError::Outside { file: name.clone(), region: info.region, width, height });
        }
    }
    let mut cuts: Vec<u32> = tiles.iter().flat_map(|(_, t)| [t.region.y0, t.region.y1]).chain([0, height]).collect();
    cuts.sort_unstable();
    cuts.dedup();
    let mut n_missing = 0u64;
    let mut first_gap: Option<(u32, u32, u32)> = None;
    for band in cuts.windows(2) {
        let (y0, y1) = (band[0], band[1]);
        let mut spans: Vec<(u32, u32, usize)> = tiles
            .iter()
            .enumerate()
            .filter(|(_, (_, t))| t.region.y0 <= y0 && y1 <= t.region.y1)
            .map(|(i, (_, t))| (t.region.x0, t.region.x1, i))
            .collect();
        // Earlier tiles first among equal starts, so an overlap names the later file.
        spans.sort_unstable();
        let mut x = 0;
        let mut last: Option<usize> = None;
        // Uncovered columns of the band, and the first of them.
        let mut gap = 0;
        let mut gap_x = None;
        for (x0, x1, i) in spans.into_iter().chain([(width, width, usize::MAX)]) {
            if x0 < x {
                let other = last.expect("x > 0 only after a span");
                let (a, b) = if other < i { (other, i) } else { (i, other) };
                return Err(AssembleError::Overlap { file: tiles[b].0.clone(), other: tiles[a].0.clone(), x: x0, y: y0 });
            }
            if x0 > x {
                gap_x.get_or_insert(x);
                gap += x0 - x;
            }
            x = x1;
            last = Some(i);
        }
        if let (None, Some(gx)) = (first_gap, gap_x) {
            first_gap = Some((gx, y0, gap));
        }
        n_missing += gap as u64 * (y1 - y0) as u64;
    }
    match first_gap {
        Some((x, y, row_missing)) => Err(AssembleError::Missing { n_missing, x, y, row_missing }),
        None => Ok(()),
    }
}

/// Checks that partial renders share one stamp and region and that their sample ranges cover the
/// pattern 0..n exactly once; returns their order by first sample.
pub fn check_partials(parts: &[(String, TileInfo)]) -> Result<Vec<usize>, AssembleError> {
    let (first_name, first) = parts.first().ok_or(AssembleError::NoTiles)?;
    let mut order: Vec<usize> = (0..parts.len()).collect();
    order.sort_by_key(|&i| parts[i].1.samples.map_or(0, |s| s.0));
    let mut next = 0;
    let mut total = 0;
    for &i in &order {
        let (name, info) = &parts[i];
        if info.stamp != first.stamp || (info.width, info.height) != (first.width, first.height) {
            return Err(AssembleError::Mismatch { file: name.clone(), first: first_name.clone() });
        }
        if info.region != first.region {
            return Err(AssembleError::RegionMismatch { file: name.clone(), first: first_name.clone(), region: info.region });
        }
        let (begin, end, n) = info.samples.ok_or_else(|| AssembleError::NotPartial { file: name.clone() })?;
        total = n;
        if begin != next {
            return Err(AssembleError::Samples {
                file: name.clone(),
                range: format!("{begin}..{end} of {n}"),
                expected: next,
                n,
            });
        }
        next = end;
    }
    if next != total {
        return Err(AssembleError::SamplesMissing { end: next, n: total });
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stamp_sees_every_kind_of_primitive() {
        let text = format!(
            "{}\n[[meshes]]\nfile = \"models/cube.obj\"\n[[discs]]\ncenter = [0, 1, 0]\nnormal = [0, 0, -1]\nradius = 1\nmaterial = \"red\"\n\
             [[planes]]\npoint = [0, -1, 0]\nnormal = [0, 1, 0]\nmaterial = \"red\"\n\
             [[boxes]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nmaterial = \"red\"\n\
             [[cylinders]]\nbase = [0, 0, 0]\ncap = [0, 1, 0]\nradius = 0.5\nmaterial = \"red\"\n",
            crate::scene::SHOWCASE_TOML
        );
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let scene = crate::scene::parse(&text, "s.toml", &crate::scene::Assets::Dir(dir)).unwrap();
        let stamp = |s: &Scene| super::stamp(s, &s.render, "gpu", crate::BvhChoice::Auto);
        for kind in KINDS {
            assert!(kind.count(&scene) > 0, "the scene has no {}", kind.name());
            // One primitive of the kind moved by a hair.
            let mut moved = scene.clone();
            match kind {
                Kind::Sphere => moved.spheres[0].radius *= 1.0 + 1e-12,
                Kind::Polygon => moved.polygons[0].vertices[0].x += 1e-12,
                Kind::Disc => moved.discs[0].radius *= 1.0 + 1e-12,
                Kind::Box => moved.boxes[0].half.x *= 1.0 + 1e-12,
                Kind::Cylinder => moved.cylinders[0].radius *= 1.0 + 1e-12,
                Kind::Plane => moved.planes[0].point.y += 1e-12,
                Kind::Triangle => moved.triangles[0].v[0].x += 1e-12,
            }
            assert_ne!(stamp(&moved), stamp(&scene), "a moved {} keeps the stamp", kind.name());
        }
    }

    #[test]
    fn tiles_cover_the_image_exactly_once() {
        for (n, h) in [(1, 1), (8, 480), (7, 480), (3, 5), (5, 5)] {
            let mut next_row = 0;
            for k in 0..n {
                let t = tile(k, n, 640, h).unwrap();
                assert_eq!((t.x0, t.x1, t.y0), (0, 640, next_row), "tile {k}/{n} of {h} rows");
                assert!(t.height() >= h / n && t.height() <= h / n + 1);
                next_row = t.y1;
            }
            assert_eq!(next_row, h);
        }
        assert!(tile(0, 6, 640, 5).is_err());
    }

    #[test]
    fn regions_and_tiles_parse_or_say_why_not() {
        assert_eq!(Region::parse("1, 2,30,40"), Ok(Region { x0: 1, y0: 2, x1: 30, y1: 40 }));
        for bad in ["1,2,3", "1,2,3,x", "5,0,5,1", "0,3,1,2", "-1,0,1,1"] {
            assert!(Region::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_tile("3/8"), Ok((3, 8)));
        for bad in ["8/8", "1/0", "3", "a/b", "-1/4"] {
            assert!(parse_tile(bad).is_err(), "{bad}");
        }
        assert!(Region::parse("0,0,641,480").unwrap().check(640, 480).is_err());
        assert_eq!(Region { x0: 1, y0: 1, x1: 3, y1: 2 }.pixels(4), vec![5, 6]);
    }

    fn piece(name: &str, region: Region, stamp: &str) -> (String, TileInfo) {
        (name.into(), TileInfo { region, width: 4, height: 3, stamp: stamp.into(), samples: None })
    }

    #[test]
    fn cover_names_gaps_overlaps_and_strangers() {
        let r = |x0, y0, x1, y1| Region { x0, y0, x1, y1 };
        assert_eq!(
            check_cover(&[piece("a", r(0, 0, 4, 1), "s"), piece("b", r(0, 1, 2, 3), "s"), piece("c", r(2, 1, 4, 3), "s")]),
            Ok(())
        );
        let gap = check_cover(&[piece("a", r(0, 0, 4, 1), "s"), piece("b", r(0, 1, 2, 3), "s")]);
        assert_eq!(gap, Err(AssembleError::Missing { n_missing: 4, x: 2, y: 1, row_missing: 2 }));
        let overlap = check_cover(&[piece("a", r(0, 0, 4, 2), "s"), piece("b", r(1, 1, 4, 3), "s")]);
        assert_eq!(overlap, Err(AssembleError::Overlap { file: "b".into(), other: "a".into(), x: 1, y: 1 }));
        let stranger = check_cover(&[piece("a", r(0, 0, 4, 2), "s"), piece("b", r(0, 2, 4, 3), "t")]);
        assert_eq!(stranger, Err(AssembleError::Mismatch { file: "b".into(), first: "a".into() }));
    }
}
