//! Framebuffers and image files: linear float images, sRGB PNG and linear EXR, written atomically.

use crate::tiles::{Region, TileInfo};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A linear RGB image, rows from the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    pub fn new(width: u32, height: u32) -> Self {
        Image { width, height, pixels: vec![[0.0; 3]; width as usize * height as usize] }
    }

    pub fn get(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// 8-bit sRGB-encoded RGB bytes, what a PNG stores.
    pub fn to_srgb8(&self) -> Vec<u8> {
        let enc = crate::srgb::Encoder::new();
        self.pixels.iter().flat_map(|p| p.map(|c| enc.encode(c))).collect()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Exr,
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{path}: unsupported output extension (use .png or .exr)")]
    Extension { path: PathBuf },
    #[error("{path}: the folder {dir} does not exist")]
    MissingDir { path: PathBuf, dir: PathBuf },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot encode image: {source}")]
    Encode { path: PathBuf, source: image::ImageError },
    #[error("{path}: cannot read image: {source}")]
    Read { path: PathBuf, source: image::ImageError },
    #[error("{message}")]
    Input { path: PathBuf, message: String },
    #[error("{path}: refused as an output: it {why}")]
    Refused { path: PathBuf, why: String },
    #[error("{path}: {message}")]
    Tile { path: PathBuf, message: String },
}

/// Checks an output path before any work is done: a known extension and an existing folder.
pub fn check_output_path(path: &Path) -> Result<Format, OutputError> {
    let format = match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("png") => Format::Png,
        Some("exr") => Format::Exr,
        _ => return Err(OutputError::Extension { path: path.to_path_buf() }),
    };
    let dir = output_dir(path);
    if !dir.is_dir() {
        return Err(OutputError::MissingDir { path: path.to_path_buf(), dir });
    }
    Ok(format)
}

/// Everything that can be known about an output before rendering: a known extension, a folder
/// that exists and takes new files, not a folder itself, and not one of `inputs` (compared by
/// identity, so another name or a symlink for an input is caught too).
pub fn check_output(path: &Path, inputs: &[PathBuf]) -> Result<Format, OutputError> {
    let target = resolve_output(path);
    if target.is_dir() {
        return Err(OutputError::Refused { path: path.to_path_buf(), why: "is a folder".into() });
    }
    let format = check_output_path(path)?;
    if target != path {
        check_output_path(&target)?;
    }
    let dir = output_dir(&target);
    // Creating (and removing) a file is the one reliable test of a folder taking new files.
    match create_temp(&dir, &target) {
        Ok((probe, _)) => {
            let _ = std::fs::remove_file(probe);
        }
        Err(e) => {
            return Err(OutputError::Refused {
                path: path.to_path_buf(),
                why: format!("lies in {}, which takes no new files ({e})", dir.display()),
            })
        }
    }
    if let Ok(out) = std::fs::metadata(&target) {
        for input in inputs {
            if std::fs::metadata(input).is_ok_and(|m| same_file(&m, &out)) {
                return Err(OutputError::Refused {
                    path: path.to_path_buf(),
                    why: format!("is an input of this command ({})", input.display()),
                });
            }
        }
    }
    Ok(format)
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

fn output_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The file an output path names: a symlink's target (followed through up to 40 links), so the
/// target is replaced and the link stays.
fn resolve_output(path: &Path) -> PathBuf {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => match std::fs::read_link(&p) {
                Ok(t) => p = output_dir(&p).join(t),
                Err(_) => break,
            },
            _ => break,
        }
    }
    p
}

/// Temporary files written but not yet renamed into place, for a signal handler to remove.
static PENDING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes every temporary output file not yet renamed into place (call on SIGINT/SIGTERM).
pub fn remove_pending_temp_files() {
    let pending = std::mem::take(&mut *PENDING.lock().unwrap_or_else(|e| e.into_inner()));
    for p in pending {
        let _ = std::fs::remove_file(p);
    }
}

fn track(path: &Path, on: bool) {
    let mut pending = PENDING.lock().unwrap_or_else(|e| e.into_inner());
    if on {
        pending.push(path.to_path_buf());
    } else {
        pending.retain(|p| p != path);
    }
}

/// A new file beside `target`, created with mode 0666 less the umask (as any new file), tracked
/// for removal on a signal.
fn create_temp(dir: &Path, target: &Path) -> std::io::Result<(PathBuf, std::fs::File)> {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let stem = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".{stem}.gpurt-{}-{n}.tmp", std::process::id()));
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o666);
        track(&path, true);
        match options.open(&path) {
            Ok(f) => return Ok((path, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => track(&path, false),
            Err(e) => {
                track(&path, false);
                return Err(e);
            }
        }
    }
}

/// Fills row y of an image being encoded (`encode_png_rows`).
type FillRow<'a> = dyn FnMut(u32, &mut [u8]) -> Result<(), OutputError> + 'a;

/// Encodes a PNG (8-bit sRGB RGB) row by row: `row(y, buf)` fills row y (width × 3 bytes). Every PNG
/// gpurt writes is encoded here, so an assembled image has the same bytes as a single render.
fn encode_png_rows<W: Write>(
    out: W,
    width: u32,
    height: u32,
    meta: Option<&TileInfo>,
    path: &Path,
    row: &mut FillRow,
) -> Result<(), OutputError> {
    let fail = |e: png::EncodingError| OutputError::Tile { path: path.to_path_buf(), message: format!("cannot encode: {e}") };
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // fdeflate's fast mode with adaptive filters (what the image crate writes by default): the
    // zlib-like default took 55-70 ms for a 640×480 render here, this a fraction of it.
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Adaptive);
    if let Some(info) = meta {
        encoder.add_text_chunk(TILE_REGION.into(), info.region.to_string()).map_err(fail)?;
        encoder.add_text_chunk(TILE_IMAGE.into(), format!("{},{}", info.width, info.height)).map_err(fail)?;
        encoder.add_text_chunk(TILE_STAMP.into(), info.stamp.clone()).map_err(fail)?;
    }
    let mut writer = encoder.write_header().map_err(fail)?;
    let mut stream = writer.stream_writer().map_err(fail)?;
    let mut buf = vec![0u8; width as usize * 3];
    for y in 0..height {
        row(y, &mut buf)?;
        stream.write_all(&buf).map_err(|e| fail(e.into()))?;
    }
    stream.finish().map_err(fail)?;
    writer.finish().map_err(fail)
}

/// EXR attribute names of the same (`gpurt:samples`: begin,end,n of a partial).
const TILE_SAMPLES: &str = "gpurt:samples";

/// An EXR of the region's pixels as its data window inside the full image's display window, with
/// the placement and stamp as string attributes (and `gpurt:samples` for a partial).
fn encode_exr(image: &Image, info: &TileInfo, path: &Path, bytes: &mut Vec<u8>) -> Result<(), OutputError> {
    use exr::prelude::*;
    let fail = |e: exr::error::Error| OutputError::Tile { path: path.to_path_buf(), message: format!("cannot encode: {e}") };
    let w = image.width as usize;
    let pixels = |p: Vec2<usize>| {
        let c = image.pixels[p.y() * w + p.x()];
        (c[0], c[1], c[2])
    };
    let mut attributes = LayerAttributes::named("rgb");
    attributes.layer_position = Vec2(info.region.x0 as i32, info.region.y0 as i32);
    let mut text = |k: &str, v: String| attributes.other.insert(Text::from(k), AttributeValue::Text(Text::from(v.as_str())));
    text(TILE_REGION, info.region.to_string());
    text(TILE_IMAGE, format!("{},{}", info.width, info.height));
    text(TILE_STAMP, info.stamp.clone());
    if let Some((b, e, n)) = info.samples {
        text(TILE_SAMPLES, format!("{b},{e},{n}"));
    }
    let layer = Layer::new((w, image.height as usize), attributes, Encoding::SMALL_LOSSLESS, SpecificChannels::rgb(pixels));
    let mut exr_image = exr::image::Image::from_layer(layer);
    exr_image.attributes.display_window = IntegerBounds::from_dimensions((info.width as usize, info.height as usize));
    exr_image.write().to_buffered(std::io::Cursor::new(bytes)).map_err(fail)
}

/// Encodes by format; a PNG carries `meta` as text chunks (`gpurt:region` x0,y0,x1,y1;
/// `gpurt:image` width,height; `gpurt:stamp`), an EXR as attributes and its data window.
fn encode(image: &Image, format: Format, path: &Path, meta: Option<&TileInfo>) -> Result<Vec<u8>, OutputError> {
    let mut bytes = Vec::new();
    match format {
        Format::Png => {
            let srgb = image.to_srgb8();
            let row_bytes = image.width as usize * 3;
            encode_png_rows(&mut bytes, image.width, image.height, meta, path, &mut |y, row| {
                row.copy_from_slice(&srgb[y as usize * row_bytes..(y as usize + 1) * row_bytes]);
                Ok(())
            })?;
        }
        Format::Exr => match meta {
            Some(info) => encode_exr(image, info, path, &mut bytes)?,
            None => {
                let encode = |source| OutputError::Encode { path: path.to_path_buf(), source };
                let flat: Vec<f32> = image.pixels.iter().flatten().copied().collect();
                let buf = image::Rgb32FImage::from_raw(image.width, image.height, flat).expect("buffer matches size");
                let mut cursor = std::io::Cursor::new(&mut bytes);
                image::DynamicImage::ImageRgb32F(buf).write_to(&mut cursor, image::ImageFormat::OpenExr).map_err(encode)?;
            }
        },
    }
    Ok(bytes)
}

/// Writes the image by extension through a temporary file in the same folder, renamed into place:
/// readers see the old file or the whole new one, never a partial one.
pub fn save(image: &Image, path: &Path) -> Result<(), OutputError> {
    save_all(&[(image, path, None)])
}

/// Writes several images all or none: each is encoded and written to a temporary file first, and
/// only when every one is complete are they renamed into place. A new file gets the usual mode
/// (0666 less the umask); a replaced one keeps its mode; a symlink's target is replaced.
/// Each output may carry its placement and stamp (`encode`).
pub fn save_all(outputs: &[(&Image, &Path, Option<&TileInfo>)]) -> Result<(), OutputError> {
    // Encoded before any file exists: a signal during encoding leaves nothing behind.
    let encoded = outputs
        .iter()
        .map(|(image, path, meta)| Ok((encode(image, check_output_path(path)?, path, *meta)?, *path)))
        .collect::<Result<Vec<_>, OutputError>>()?;
    write_all(&encoded)
}

/// PNG text keys of an image's placement and stamp (`TileInfo`).
const TILE_REGION: &str = "gpurt:region";
const TILE_IMAGE: &str = "gpurt:image";
const TILE_STAMP: &str = "gpurt:stamp";

/// The placement and stamp of an image written by a render, an assembly or a merge (a PNG's text
/// chunks, an EXR's attributes), without decoding its pixels.
pub fn read_tile_info(path: &Path) -> Result<TileInfo, OutputError> {
    let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
    let input = |message: String| OutputError::Input { path: path.to_path_buf(), message };
    // Before opening: opening a FIFO for reading blocks until a writer comes.
    crate::limits::check_regular_file(path).map_err(input)?;
    let open = || std::fs::File::open(path).map_err(|e| input(format!("{}: {e}", path.display())));
    let mut fields: Vec<(String, String)> = Vec::new();
    if check_output_path(path).ok() == Some(Format::Exr) {
        let meta = exr::meta::MetaData::read_from_buffered(std::io::BufReader::new(open()?), false)
            .map_err(|e| bad(format!("not an EXR tile: {e}")))?;
        for header in meta.headers.iter().take(1) {
            for (k, v) in header.own_attributes.other.iter().chain(&header.shared_attributes.other) {
                if let exr::meta::attribute::AttributeValue::Text(t) = v {
                    fields.push((k.to_string(), t.to_string()));
                }
            }
        }
    } else {
        let reader =
            png::Decoder::new(std::io::BufReader::new(open()?)).read_info().map_err(|e| bad(format!("not a PNG tile: {e}")))?;
        fields.extend(reader.info().uncompressed_latin1_text.iter().map(|c| (c.keyword.clone(), c.text.clone())));
    }
    let text = |key: &str| {
        fields
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
            .ok_or_else(|| bad(format!("not a gpurt tile (no `{key}`: written by gpurt 0.1 or later?)")))
    };
    let numbers = |key: &str, n: usize| -> Result<Vec<u32>, OutputError> {
        let t = text(key)?;
        let v: Vec<u32> = t.split(',').filter_map(|x| x.trim().parse().ok()).collect();
        if v.len() == n {
            Ok(v)
        } else {
            Err(bad(format!("{key}: `{t}` is not {n} numbers")))
        }
    };
    let region = Region::parse(&text(TILE_REGION)?).map_err(|e| bad(format!("{TILE_REGION}: {e}")))?;
    let size = numbers(TILE_IMAGE, 2)?;
    let samples = match fields.iter().any(|(k, _)| k == TILE_SAMPLES) {
        true => {
            let v = numbers(TILE_SAMPLES, 3)?;
            Some((v[0], v[1], v[2]))
        }
        false => None,
    };
    // Sizes from a file are bounded like a render's before anything is allocated for them.
    crate::limits::check_image(size[0], size[1], 1).map_err(|e| bad(format!("{TILE_IMAGE}: {e}")))?;
    region.check(size[0], size[1]).map_err(|e| bad(format!("{TILE_REGION}: {e}")))?;
    Ok(TileInfo { region, width: size[0], height: size[1], stamp: text(TILE_STAMP)?, samples })
}

/// An image with its placement and stamp (`read_tile_info`); an EXR's pixels are its data window.
pub fn load_tile(path: &Path) -> Result<(TileInfo, Image), OutputError> {
    let info = read_tile_info(path)?;
    let image = load_piece(path, &info)?;
    Ok((info, image))
}

/// The pixels of a piece whose placement `read_tile_info` has already read.
pub fn load_piece(path: &Path, info: &TileInfo) -> Result<Image, OutputError> {
    if check_output_path(path).ok() != Some(Format::Exr) {
        return load(path);
    }
    use exr::prelude::*;
    let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
    // One layer of the region's size, checked in the header before its pixels are allocated.
    let file = std::fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
    let meta = exr::meta::MetaData::read_from_buffered(std::io::BufReader::new(file), false)
        .map_err(|e| bad(format!("not an EXR tile: {e}")))?;
    let sizes: Vec<(usize, usize)> = meta.headers.iter().map(|h| (h.layer_size.width(), h.layer_size.height())).collect();
    if sizes != [(info.region.width() as usize, info.region.height() as usize)] {
        let (w, h) = (info.region.width(), info.region.height());
        return Err(bad(format!("holds layers {sizes:?}, not the one {w}×{h} layer its region says")));
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgb_channels(
            |size, _| (size.width(), vec![[0.0f32; 3]; size.width() * size.height()]),
            |(w, px): &mut (usize, Vec<[f32; 3]>), p, (r, g, b): (f32, f32, f32)| px[p.y() * *w + p.x()] = [r, g, b],
        )
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| bad(format!("cannot decode: {e}")))?;
    let layer = image.layer_data;
    let (w, h) = (layer.size.width() as u32, layer.size.height() as u32);
    if (w, h) != (info.region.width(), info.region.height()) {
        return Err(bad(format!("is {w}×{h}, not the {}×{} its region says", info.region.width(), info.region.height())));
    }
    Ok(self::Image { width: w, height: h, pixels: layer.channel_data.pixels.1 })
}

/// Assembles PNG tiles (checked by `tiles::check_cover`) into the PNG `out`, streaming: each tile
/// is decoded row by row while the output rows it crosses are encoded, so memory holds a row of
/// each tile crossing the current row, not the image. Written through a temporary file renamed
/// into place; `meta` is the whole image's placement and stamp.
pub fn assemble_png(out: &Path, tiles: &[(PathBuf, TileInfo)], meta: &TileInfo) -> Result<(), OutputError> {
    type Reader = png::Reader<std::io::BufReader<std::fs::File>>;
    let open = |path: &Path, info: &TileInfo| -> Result<Reader, OutputError> {
        let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
        let file = std::fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
        let reader =
            png::Decoder::new(std::io::BufReader::new(file)).read_info().map_err(|e| bad(format!("cannot decode: {e}")))?;
        let i = reader.info();
        if (i.width, i.height) != (info.region.width(), info.region.height())
            || (i.color_type, i.bit_depth) != (png::ColorType::Rgb, png::BitDepth::Eight)
            || i.interlaced
        {
            return Err(bad(format!(
                "is {}×{} {:?} {:?}, not the {}×{} 8-bit RGB tile its region says",
                i.width,
                i.height,
                i.color_type,
                i.bit_depth,
                info.region.width(),
                info.region.height()
            )));
        }
        Ok(reader)
    };
    let mut order: Vec<usize> = (0..tiles.len()).collect();
    order.sort_by_key(|&i| (tiles[i].1.region.y0, tiles[i].1.region.x0));
    let mut next = 0;
    let mut active: Vec<(usize, Reader)> = Vec::new();
    let target = resolve_output(out);
    let io = |source| OutputError::Io { path: out.to_path_buf(), source };
    let (tmp, file) = create_temp(&output_dir(&target), &target).map_err(io)?;
    let result = (|| {
        let mut sink = std::io::BufWriter::new(&file);
        encode_png_rows(&mut sink, meta.width, meta.height, Some(meta), out, &mut |y, row| {
            active.retain(|(i, _)| tiles[*i].1.region.y1 > y);
            while next < order.len() && tiles[order[next]].1.region.y0 == y {
                let (path, info) = &tiles[order[next]];
                active.push((order[next], open(path, info)?));
                next += 1;
            }
            for (i, reader) in &mut active {
                let (path, info) = &tiles[*i];
                let bad = |message: String| OutputError::Tile { path: path.clone(), message };
                let line =
                    reader.next_row().map_err(|e| bad(format!("cannot decode: {e}")))?.ok_or_else(|| bad("ends early".into()))?;
                row[info.region.x0 as usize * 3..info.region.x1 as usize * 3].copy_from_slice(line.data());
            }
            Ok(())
        })?;
        sink.flush().map_err(io)?;
        drop(sink);
        if let Ok(old) = std::fs::metadata(&target) {
            file.set_permissions(old.permissions()).map_err(io)?;
        }
        file.sync_all().map_err(io)?;
        std::fs::rename(&tmp, &target).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    track(&tmp, false);
    result
}

/// Writes encoded files all or none (see `save_all`).
fn write_all(encoded: &[(Vec<u8>, &Path)]) -> Result<(), OutputError> {
    let mut written: Vec<(PathBuf, PathBuf)> = Vec::new();
    let result = (|| {
        for (bytes, path) in encoded {
            let target = resolve_output(path);
            let io = |source| OutputError::Io { path: path.to_path_buf(), source };
            let (tmp, mut file) = create_temp(&output_dir(&target), &target).map_err(io)?;
            written.push((tmp.clone(), target.clone()));
            file.write_all(bytes).map_err(io)?;
            if let Ok(old) = std::fs::metadata(&target) {
                file.set_permissions(old.permissions()).map_err(io)?;
            }
            file.sync_all().map_err(io)?;
        }
        for (tmp, target) in &written {
            std::fs::rename(tmp, target).map_err(|source| OutputError::Io { path: target.clone(), source })?;
            track(tmp, false);
        }
        Ok(())
    })();
    if result.is_err() {
        for (tmp, _) in &written {
            let _ = std::fs::remove_file(tmp);
            track(tmp, false);
        }
    }
    result
}

/// Writes a per-pixel difference image: the largest channel difference in 8-bit units, ×8, grey.
pub fn save_diff(diff: &[u8], width: u32, height: u32, path: &Path) -> Result<(), OutputError> {
    let grey: Vec<[f32; 3]> = diff.iter().map(|d| [crate::srgb::decode(d.saturating_mul(8)); 3]).collect();
    save(&Image { width, height, pixels: grey }, path)
}

/// Reads a PNG (sRGB, decoded to linear) or EXR (linear) image.
pub fn load(path: &Path) -> Result<Image, OutputError> {
    let bytes = crate::limits::read_file(path, crate::limits::MAX_IMAGE_FILE_BYTES)
        .map_err(|message| OutputError::Input { path: path.to_path_buf(), message })?;
    let format = image::ImageFormat::from_path(path).or_else(|_| image::guess_format(&bytes));
    let img = format
        .and_then(|f| image::load_from_memory_with_format(&bytes, f))
        .map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    let is_exr = matches!(check_output_path(path), Ok(Format::Exr));
    let (width, height) = (img.width(), img.height());
    let pixels = if is_exr {
        img.to_rgb32f().pixels().map(|p| p.0).collect()
    } else {
        let lut = crate::srgb::decode_table();
        img.to_rgb8().pixels().map(|p| p.0.map(|c| lut[c as usize])).collect()
    };
    Ok(Image { width, height, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_save_and_bad_paths() {
        let dir = tempfile::tempdir().unwrap();
        let mut img = Image::new(3, 2);
        img.pixels[4] = [0.25, 0.5, 1.0];
        for name in ["a.png", "a.exr"] {
            let path = dir.path().join(name);
            save(&img, &path).unwrap();
            let back = load(&path).unwrap();
            assert_eq!((back.width, back.height), (3, 2));
            assert!((back.get(1, 1)[1] - 0.5).abs() < 4e-3, "{name}");
        }
        assert!(matches!(save(&img, &dir.path().join("a.bmp")), Err(OutputError::Extension { .. })));
        assert!(matches!(save(&img, &dir.path().join("nope/a.png")), Err(OutputError::MissingDir { .. })));
        let leftovers = std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".tmp"))
            .count();
        assert_eq!(leftovers, 0);
    }
}
