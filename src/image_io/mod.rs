//! Framebuffers and image files: linear float images, sRGB PNG and linear EXR, written atomically.

mod rows;

pub use rows::{Codec, FillRow, PieceRows, Row, RowBuf};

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

    /// The pixels of `r` (inside the image), as an image of its own.
    pub fn crop(&self, r: Region) -> Image {
        let pixels = (r.y0..r.y1).flat_map(|y| (r.x0..r.x1).map(move |x| self.get(x, y))).collect();
        Image { width: r.width(), height: r.height(), pixels }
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
    #[error("{}: unsupported output extension (use .png or .exr)", crate::console::shown(.path))]
    Extension { path: PathBuf },
    #[error("{}: the folder {} does not exist", crate::console::shown(.path), crate::console::shown(.dir))]
    MissingDir { path: PathBuf, dir: PathBuf },
    #[error("{}: {source}", crate::console::shown(.path))]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: cannot read image: {source}", crate::console::shown(.path))]
    Read { path: PathBuf, source: image::ImageError },
    #[error("{message}")]
    Input { path: PathBuf, message: String },
    /// An input image or tile that could not be read (no regular file, too large, unreadable).
    #[error(transparent)]
    File(#[from] crate::limits::FileError),
    #[error("{}: refused as an output: it {}", crate::console::shown(.path), crate::console::escaped(.why))]
    Refused { path: PathBuf, why: String },
    #[error("{}: {message}", crate::console::shown(.path))]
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
    refuse_special(path, &target)?;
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
        // A full disk or quota (space or inodes) is a runtime failure, worth a retry (exit 1).
        Err(e) if matches!(e.kind(), std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded) => {
            return Err(OutputError::Io { path: path.to_path_buf(), source: e })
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

/// Refuses an output whose file (`target`, the symlink-resolved `path`) exists and is not a
/// regular file: a device, a FIFO or a socket (`/dev/null` through a symlink, say) is never
/// replaced by an image. Checked before a render and again just before the rename.
fn refuse_special(path: &Path, target: &Path) -> Result<(), OutputError> {
    match std::fs::symlink_metadata(target) {
        Ok(m) if !m.is_file() && !m.is_dir() => {
            let kind = special_kind(&m);
            let via = if target != path { format!(" (through a symlink to {})", target.display()) } else { String::new() };
            Err(OutputError::Refused {
                path: path.to_path_buf(),
                why: format!("is {kind}{via}, not a regular file: gpurt replaces only regular files"),
            })
        }
        _ => Ok(()),
    }
}

/// What a file that is neither a regular file nor a folder is, for a message.
fn special_kind(m: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_symlink() {
            return "a symlink chain that does not end";
        }
    }
    let _ = m;
    "a special file"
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

/// The renames that put outputs in place, and a stop signal's view of them: a stop waits for a
/// rename in progress (never landing between two of a set), and one that comes after the
/// command's last outputs are in place has nothing left to stop.
pub struct Commits {
    lock: std::sync::Mutex<()>,
    last: std::sync::atomic::AtomicBool,
    done: std::sync::atomic::AtomicBool,
}

/// The process's outputs.
pub static COMMITS: Commits = Commits::new();

impl Default for Commits {
    fn default() -> Commits {
        Commits::new()
    }
}

impl Commits {
    pub const fn new() -> Commits {
        Commits {
            lock: std::sync::Mutex::new(()),
            last: std::sync::atomic::AtomicBool::new(false),
            done: std::sync::atomic::AtomicBool::new(false),
        }
    }

    /// The next outputs renamed into place are the command's last (a render's image and AOVs).
    pub fn next_are_last(&self) {
        self.last.store(true, std::sync::atomic::Ordering::SeqCst);
    }

    /// Runs `renames` as one step a stop cannot split; after the last outputs' succeed, a stop is
    /// too late to stop anything.
    fn commit<T, E>(&self, renames: impl FnOnce() -> Result<T, E>) -> Result<T, E> {
        let _held = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let result = renames();
        if result.is_ok() && self.last.load(std::sync::atomic::Ordering::SeqCst) {
            self.done.store(true, std::sync::atomic::Ordering::SeqCst);
        }
        result
    }

    /// For a stop signal's handler: waits out a rename in progress, then `None` where the
    /// command's last outputs are already in place (let it finish: its exit status is its own),
    /// else the guard that keeps any rename from starting until the process has exited.
    pub fn stop(&self) -> Option<std::sync::MutexGuard<'_, ()>> {
        let held = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        (!self.done.load(std::sync::atomic::Ordering::SeqCst)).then_some(held)
    }
}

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
    // At most 100 bytes of the name: a 255-byte output name plus the suffix would be too long
    // for the folder (refused with a message blaming the folder).
    let mut stem = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    if stem.len() > 100 {
        let cut = (0..=100).rev().find(|&i| stem.is_char_boundary(i)).unwrap_or(0);
        stem.truncate(cut);
    }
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

/// Encodes by format, row by row: a PNG carries `meta` as text chunks (`gpurt:region`
/// x0,y0,x1,y1; `gpurt:image` width,height; `gpurt:stamp`), an EXR as its data and display
/// windows and the stamp attribute.
fn encode_rows<W: Write + std::io::Seek>(
    out: W,
    format: Format,
    width: u32,
    height: u32,
    meta: Option<&TileInfo>,
    path: &Path,
    fill: &mut FillRow,
) -> Result<(), OutputError> {
    match format {
        Format::Png => rows::encode_png_rows(out, width, height, meta, path, fill),
        Format::Exr => rows::encode_exr_rows(out, width, height, meta, path, fill),
    }
}

fn encode(image: &Image, format: Format, path: &Path, meta: Option<&TileInfo>) -> Result<Vec<u8>, OutputError> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    let codec = Codec::default();
    let w = image.width as usize;
    encode_rows(&mut bytes, format, image.width, image.height, meta, path, &mut |y, buf| {
        let row = &image.pixels[y as usize * w..(y as usize + 1) * w];
        codec.put(buf, 0, Row::Linear(bytemuck::cast_slice(row)));
        Ok(())
    })?;
    Ok(bytes.into_inner())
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

/// PNG text keys of an image's placement and stamp (`TileInfo`); an EXR holds its placement in
/// its data and display windows, and the stamp under the same key.
const TILE_REGION: &str = "gpurt:region";
const TILE_IMAGE: &str = "gpurt:image";
const TILE_STAMP: &str = "gpurt:stamp";
/// An EXR attribute of a partial: begin,end,n of its samples.
const TILE_SAMPLES: &str = "gpurt:samples";

/// The text fields of a tile's header: a PNG's text chunks, or an EXR's text attributes with its
/// placement (its data window inside its display window) as the region and image fields.
fn tile_fields(path: &Path) -> Result<Vec<(String, String)>, OutputError> {
    let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
    let input = |message: String| OutputError::Input { path: path.to_path_buf(), message };
    let open = || std::fs::File::open(path).map_err(|e| input(format!("{}: {e}", crate::console::shown(path))));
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
            // An EXR's placement is its data window inside its display window.
            let (position, size) = (header.own_attributes.layer_position, header.layer_size);
            let display = header.shared_attributes.display_window;
            let window = |x: i64, y: i64, w: usize, h: usize| format!("{x},{y},{},{}", x + w as i64, y + h as i64);
            fields.retain(|(k, _)| k != TILE_REGION && k != TILE_IMAGE);
            fields.push((TILE_REGION.into(), window(position.x().into(), position.y().into(), size.width(), size.height())));
            if display.position == exr::math::Vec2(0, 0) {
                fields.push((TILE_IMAGE.into(), format!("{},{}", display.size.width(), display.size.height())));
            }
        }
    } else {
        let reader =
            png::Decoder::new(std::io::BufReader::new(open()?)).read_info().map_err(|e| bad(format!("not a PNG tile: {e}")))?;
        fields.extend(reader.info().uncompressed_latin1_text.iter().map(|c| (c.keyword.clone(), c.text.clone())));
    }
    Ok(fields)
}

/// The placement and stamp of an image written by a render, an assembly or a merge (a PNG's text
/// chunks, an EXR's attributes), without decoding its pixels.
pub fn read_tile_info(path: &Path) -> Result<TileInfo, OutputError> {
    let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
    // Before opening: opening a FIFO for reading blocks until a writer comes.
    crate::limits::check_regular_file(path)?;
    let fields = tile_fields(path)?;
    // gpurt writes each key once: a second one is a crafted or spliced file, not a choice.
    for key in [TILE_REGION, TILE_IMAGE, TILE_STAMP, TILE_SAMPLES] {
        if fields.iter().filter(|(k, _)| k == key).count() > 1 {
            return Err(bad(format!("`{key}` is given twice")));
        }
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
    let exr = check_output_path(path).ok() == Some(Format::Exr);
    let samples = match fields.iter().any(|(k, _)| k == TILE_SAMPLES) {
        // A partial holds linear sums, which 8-bit sRGB cannot: render writes them as EXR only.
        true if !exr => return Err(bad(format!("`{TILE_SAMPLES}` in a PNG: partials are EXR files"))),
        true => {
            let v = numbers(TILE_SAMPLES, 3)?;
            // begin..end of a pattern of n samples, as `--sample-range` checks it.
            if !(v[0] < v[1] && v[1] <= v[2] && v[2] <= crate::limits::MAX_SAMPLES) {
                return Err(bad(format!(
                    "{TILE_SAMPLES}: `{},{},{}` is not samples begin..end of a pattern of n (begin < end <= n <= {})",
                    v[0],
                    v[1],
                    v[2],
                    crate::limits::MAX_SAMPLES
                )));
            }
            Some((v[0], v[1], v[2]))
        }
        false => None,
    };
    // Sizes from a file are bounded like a render's before anything is allocated for them.
    // The full image only by its sides (assembly streams it); the tile's own pixels are held.
    crate::limits::check_dimensions(size[0], size[1]).map_err(|e| bad(format!("{TILE_IMAGE}: {e}")))?;
    region.check(size[0], size[1]).map_err(|e| bad(format!("{TILE_REGION}: {e}")))?;
    crate::limits::check_pixels(region.width(), region.height()).map_err(|e| bad(format!("{TILE_REGION}: {e}")))?;
    Ok(TileInfo { region, width: size[0], height: size[1], stamp: text(TILE_STAMP)?, samples })
}

/// An image with its placement and stamp (`read_tile_info`); an EXR's pixels are its data window.
pub fn load_tile(path: &Path) -> Result<(TileInfo, Image), OutputError> {
    let info = read_tile_info(path)?;
    let mut rows = PieceRows::open(path, &info)?;
    let codec = Codec::default();
    let mut image = Image::new(info.region.width(), info.region.height());
    let mut line = Vec::new();
    for row in image.pixels.chunks_exact_mut(info.region.width() as usize) {
        codec.linear(rows.next_row()?, &mut line);
        row.copy_from_slice(bytemuck::cast_slice(&line));
    }
    Ok((info, image))
}

/// Whether `path` holds the render `meta` describes, whole: its placement and stamp are `meta`'s
/// and every row decodes (a truncated file still has its header and stamp): what
/// `--skip-existing` trusts. Rows are decoded one at a time, and only when the header matches.
pub fn holds_render(path: &Path, meta: &TileInfo) -> bool {
    let whole = || -> Result<bool, OutputError> {
        let info = read_tile_info(path)?;
        if info != *meta {
            return Ok(false);
        }
        let mut rows = PieceRows::open(path, &info)?;
        for _ in 0..info.region.height() {
            rows.next_row()?;
        }
        Ok(true)
    };
    whole().unwrap_or(false)
}

/// Writes an image of `width`×`height` row by row (`fill`), PNG or EXR by the extension, through a
/// temporary file renamed into place: memory holds a block of rows, never the image.
pub fn write_rows(out: &Path, width: u32, height: u32, meta: Option<&TileInfo>, fill: &mut FillRow) -> Result<(), OutputError> {
    let format = check_output_path(out)?;
    let target = resolve_output(out);
    let io = |source| OutputError::Io { path: out.to_path_buf(), source };
    let (tmp, file) = create_temp(&output_dir(&target), &target).map_err(io)?;
    let result = (|| {
        let mut sink = std::io::BufWriter::new(&file);
        encode_rows(&mut sink, format, width, height, meta, out, fill)?;
        sink.flush().map_err(io)?;
        drop(sink);
        seal(&file, &target).map_err(io)?;
        COMMITS.commit(|| {
            refuse_special(out, &target)?;
            std::fs::rename(&tmp, &target).map_err(io)
        })
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    track(&tmp, false);
    result
}

/// Assembles tiles (checked by `tiles::check_cover`) into `out`, streaming: each tile is read row
/// by row while the output rows it crosses are encoded, so memory holds a row (an EXR: a block of
/// rows) of each tile crossing the current row. PNG tiles into a PNG are copied byte for byte;
/// between encodings rows convert as whole images do. `meta` is the whole image's placement and
/// stamp.
pub fn assemble(out: &Path, tiles: &[(PathBuf, TileInfo)], meta: &TileInfo) -> Result<(), OutputError> {
    let mut order: Vec<usize> = (0..tiles.len()).collect();
    order.sort_by_key(|&i| (tiles[i].1.region.y0, tiles[i].1.region.x0));
    let mut next = 0;
    let mut active: Vec<(usize, PieceRows)> = Vec::new();
    let codec = Codec::default();
    write_rows(out, meta.width, meta.height, Some(meta), &mut |y, buf| {
        active.retain(|(i, _)| tiles[*i].1.region.y1 > y);
        while next < order.len() && tiles[order[next]].1.region.y0 == y {
            let (path, info) = &tiles[order[next]];
            active.push((order[next], PieceRows::open(path, info)?));
            next += 1;
        }
        for (i, rows) in &mut active {
            codec.put(buf, tiles[*i].1.region.x0 as usize, rows.next_row()?);
        }
        Ok(())
    })
}

/// How many partials one merge pass may hold open: `MERGE_OPEN_MAX`, or fewer where the process
/// may open fewer files (`ulimit -n`), found by opening `probe` that many times (three kept
/// free: the running sums read and written, and the output).
fn open_budget(probe: &Path) -> usize {
    let mut held = Vec::new();
    while held.len() < MERGE_OPEN_MAX + 3 {
        match std::fs::File::open(probe) {
            Ok(f) => held.push(f),
            Err(_) => break,
        }
    }
    held.len().saturating_sub(3).clamp(1, MERGE_OPEN_MAX)
}

/// Partials a merge reads at once: 600 partials under `ulimit -n 256` failed when each was open.
pub const MERGE_OPEN_MAX: usize = 64;

/// Merges partials (in the order `tiles::check_partials` gives) into `out`, row by row: each row is
/// the f32 sum of the partials' rows in sample order, as the kernel accumulates. At most
/// `MERGE_OPEN_MAX` are open at once (fewer under a smaller `ulimit -n`): more go in passes, each adding its partials to the running
/// sums of the pass before (kept as raw f32 rows in an unnamed file beside `out`), so the sums,
/// and the bytes, are those of one pass.
pub fn merge(out: &Path, parts: &[(PathBuf, TileInfo)], meta: &TileInfo) -> Result<(), OutputError> {
    let (width, height) = (meta.region.width(), meta.region.height());
    let io = |source| OutputError::Io { path: out.to_path_buf(), source };
    let codec = Codec::default();
    let mut carried: Option<std::fs::File> = None;
    let per_pass = parts.first().map_or(1, |(path, _)| open_budget(path));
    let passes: Vec<&[(PathBuf, TileInfo)]> = parts.chunks(per_pass).collect();
    for (k, pass) in passes.iter().enumerate() {
        let mut readers = pass.iter().map(|(path, info)| PieceRows::open(path, info)).collect::<Result<Vec<_>, _>>()?;
        let mut before = carried.take().map(std::io::BufReader::new);
        let (mut sum, mut part) = (Vec::new(), Vec::new());
        let mut next_sum = |sum: &mut Vec<f32>| -> Result<(), OutputError> {
            let mut first = true;
            if let Some(r) = before.as_mut() {
                sum.resize(width as usize * 3, 0.0);
                std::io::Read::read_exact(r, bytemuck::cast_slice_mut(sum.as_mut_slice())).map_err(io)?;
                first = false;
            }
            for rows in readers.iter_mut() {
                codec.linear(rows.next_row()?, &mut part);
                if std::mem::take(&mut first) {
                    std::mem::swap(sum, &mut part);
                } else {
                    sum.iter_mut().zip(&part).for_each(|(a, b)| *a += b);
                }
            }
            Ok(())
        };
        if k + 1 == passes.len() {
            return write_rows(out, width, height, Some(meta), &mut |_, buf| {
                next_sum(&mut sum)?;
                codec.put(buf, 0, Row::Linear(&sum));
                Ok(())
            });
        }
        let file = tempfile::tempfile_in(output_dir(&resolve_output(out))).map_err(io)?;
        let mut sink = std::io::BufWriter::new(file);
        for _ in 0..height {
            next_sum(&mut sum)?;
            sink.write_all(bytemuck::cast_slice(&sum)).map_err(io)?;
        }
        let mut file = sink.into_inner().map_err(|e| io(e.into_error()))?;
        std::io::Seek::rewind(&mut file).map_err(io)?;
        carried = Some(file);
    }
    Ok(())
}

/// Readies a written temporary file for its rename onto `target`: the mode of the file it replaces
/// (if any), and its bytes on disk.
fn seal(file: &std::fs::File, target: &Path) -> std::io::Result<()> {
    if let Ok(old) = std::fs::metadata(target) {
        file.set_permissions(old.permissions())?;
    }
    file.sync_all()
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
            seal(&file, &target).map_err(io)?;
        }
        COMMITS.commit(|| {
            // All checked before any is renamed: all or none.
            for ((_, target), (_, path)) in written.iter().zip(encoded) {
                refuse_special(path, target)?;
            }
            for (tmp, target) in &written {
                std::fs::rename(tmp, target).map_err(|source| OutputError::Io { path: target.clone(), source })?;
                track(tmp, false);
            }
            Ok(())
        })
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
    let bytes = crate::limits::read_file(path, crate::limits::MAX_IMAGE_FILE_BYTES)?;
    let format = image::ImageFormat::from_path(path)
        .or_else(|_| image::guess_format(&bytes))
        .map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    // The sizes from the header first: a decoder sizes its buffers by them, so a hostile header
    // must not reach it. An EXR is checked by every layer's data window, which its decoder
    // inflates blocks by: a 2 KB file whose data window ends before it starts (its width wraps
    // to 117 million) made it ask for 22 GB and abort (found by the fuzz smoke).
    let too_big = |e: crate::limits::LimitError| OutputError::Input {
        path: path.to_path_buf(),
        message: format!("{}: {e}", crate::console::shown(path)),
    };
    if format == image::ImageFormat::OpenExr {
        let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false)
            .map_err(|e| OutputError::Input { path: path.to_path_buf(), message: format!("not an EXR image: {e}") })?;
        let side = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        for size in meta.headers.iter().map(|h| h.layer_size) {
            crate::limits::check_image(side(size.width()), side(size.height()), 1).map_err(too_big)?;
        }
    } else {
        let (w, h) = image::ImageReader::with_format(std::io::Cursor::new(&bytes), format)
            .into_dimensions()
            .map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
        crate::limits::check_image(w, h, 1).map_err(too_big)?;
    }
    let img = image::load_from_memory_with_format(&bytes, format)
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
    fn an_exr_whose_data_window_wraps_is_refused_before_decoding() {
        // The fuzz smoke's input: a data window from x 0 to -117440489 (a width that wraps).
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/image/exr-data-window-wraps");
        let dir = tempfile::tempdir().unwrap();
        let exr = dir.path().join("wraps.exr");
        std::fs::copy(path, &exr).unwrap();
        match load(&exr) {
            Err(OutputError::Input { message, .. }) => assert!(message.contains("width 117440490"), "{message}"),
            other => panic!("expected the size to be refused, got {other:?}"),
        }
    }

    #[test]
    fn a_stop_waits_for_a_rename_and_comes_too_late_after_the_last() {
        let commits = Commits::new();
        // Outputs before the last: a stop after their rename still stops.
        commits.commit(|| Ok::<(), ()>(())).unwrap();
        assert!(commits.stop().is_some());
        // A stop that arrives during a rename waits for it to end.
        let commits = std::sync::Arc::new(Commits::new());
        commits.next_are_last();
        let (started, go) = (std::sync::mpsc::channel(), std::sync::mpsc::channel::<()>());
        let renamer = {
            let commits = commits.clone();
            std::thread::spawn(move || {
                commits.commit(|| {
                    started.0.send(()).unwrap();
                    go.1.recv().unwrap();
                    Ok::<(), ()>(())
                })
            })
        };
        started.1.recv().unwrap();
        let stopper = {
            let commits = commits.clone();
            std::thread::spawn(move || commits.stop().is_some())
        };
        std::thread::sleep(std::time::Duration::from_millis(50));
        assert!(!stopper.is_finished(), "the stop did not wait for the rename");
        go.0.send(()).unwrap();
        renamer.join().unwrap().unwrap();
        // The last outputs are in place: the stop has nothing to stop.
        assert!(!stopper.join().unwrap());
        // A failed last rename leaves the stop its work.
        let commits = Commits::new();
        commits.next_are_last();
        commits.commit(|| Err::<(), ()>(())).unwrap_err();
        assert!(commits.stop().is_some());
    }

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

    fn gradient(width: u32, height: u32) -> Image {
        let mut img = Image::new(width, height);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            let (x, y) = (i as u32 % width, i as u32 / width);
            *p = [x as f32 / width as f32, y as f32 / height as f32, ((x * 7 + y * 13) % 17) as f32 * 0.37];
        }
        img
    }

    /// Streamed assembly across encodings and block boundaries (EXR blocks are 16 rows; these tiles
    /// cut them) gives the bytes of the whole image written at once.
    #[test]
    fn streamed_assembly_equals_the_whole_image_in_every_encoding() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (37, 41);
        let img = gradient(w, h);
        let info = |region| TileInfo { region, width: w, height: h, stamp: "s".into(), samples: None };
        let regions = [
            Region { x0: 0, y0: 0, x1: 37, y1: 7 },
            Region { x0: 0, y0: 7, x1: 20, y1: 41 },
            Region { x0: 20, y0: 7, x1: 37, y1: 30 },
            Region { x0: 20, y0: 30, x1: 37, y1: 41 },
        ];
        for out_ext in ["png", "exr"] {
            let whole = dir.path().join(format!("whole.{out_ext}"));
            save_all(&[(&img, &whole, Some(&info(Region::full(w, h))))]).unwrap();
            for tile_ext in ["png", "exr"] {
                let tiles: Vec<(PathBuf, TileInfo)> = regions
                    .iter()
                    .enumerate()
                    .map(|(k, r)| {
                        let path = dir.path().join(format!("t{k}.{tile_ext}"));
                        save_all(&[(&img.crop(*r), &path, Some(&info(*r)))]).unwrap();
                        let info = read_tile_info(&path).unwrap();
                        (path, info)
                    })
                    .collect();
                let out = dir.path().join(format!("out.{out_ext}"));
                assemble(&out, &tiles, &info(Region::full(w, h))).unwrap();
                let same = std::fs::read(&out).unwrap() == std::fs::read(&whole).unwrap();
                // A PNG tile holds 8-bit values: into an EXR they come back decoded, not as rendered.
                if (tile_ext, out_ext) == ("png", "exr") {
                    let back = load(&out).unwrap();
                    let expected = load(&dir.path().join("whole.png")).unwrap();
                    assert_eq!(back, expected);
                } else {
                    assert!(same, "{tile_ext} tiles into {out_ext}");
                }
            }
        }
        let (loaded_info, loaded) = load_tile(&dir.path().join("t2.exr")).unwrap();
        assert_eq!((loaded_info.region, loaded), (regions[2], img.crop(regions[2])));
    }

    /// Merged rows are the f32 sums of the partials in sample order, whatever order they are given.
    #[test]
    fn streamed_merge_sums_partials_in_sample_order() {
        let dir = tempfile::tempdir().unwrap();
        let region = Region { x0: 3, y0: 2, x1: 40, y1: 35 };
        let parts: Vec<Image> = (0..3)
            .map(|k| {
                let mut p = gradient(region.width(), region.height());
                p.pixels.iter_mut().for_each(|c| *c = c.map(|v| v * (k as f32 + 0.1) / 3.0));
                p
            })
            .collect();
        let info = |samples| TileInfo { region, width: 50, height: 40, stamp: "s".into(), samples };
        let files: Vec<(PathBuf, TileInfo)> = parts
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let path = dir.path().join(format!("p{k}.exr"));
                let meta = info(Some((k as u32 * 2, k as u32 * 2 + 2, 6)));
                save_all(&[(p, &path, Some(&meta))]).unwrap();
                (path, meta)
            })
            .collect();
        let out = dir.path().join("merged.exr");
        merge(&out, &files, &info(None)).unwrap();
        let (merged_info, merged) = load_tile(&out).unwrap();
        assert_eq!((merged_info.region, merged_info.samples), (region, None));
        for (i, m) in merged.pixels.iter().enumerate() {
            let mut sum = parts[0].pixels[i];
            for p in &parts[1..] {
                sum.iter_mut().zip(p.pixels[i]).for_each(|(s, v)| *s += v);
            }
            assert_eq!(*m, sum);
        }
    }

    /// A tiled or half-float EXR is refused by its header, with what it holds.
    #[test]
    fn pieces_in_layouts_gpurt_does_not_write_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("foreign.exr");
        let img = gradient(8, 8);
        let flat: Vec<f32> = img.pixels.iter().flatten().copied().collect();
        let buf = image::Rgb32FImage::from_raw(8, 8, flat).unwrap();
        image::DynamicImage::ImageRgb32F(buf).save(&path).unwrap();
        let info = TileInfo { region: Region::full(8, 8), width: 8, height: 8, stamp: "s".into(), samples: None };
        match PieceRows::open(&path, &info) {
            Err(OutputError::Tile { message, .. }) => assert!(message.contains("not the scan lines of f32"), "{message}"),
            other => panic!("{:?}", other.err()),
        }
    }

    /// Blocks out of top-to-bottom order, and a truncated piece, fail with the file's name.
    #[test]
    fn exr_pieces_out_of_order_or_cut_short_fail_cleanly() {
        use exr::prelude::*;
        let dir = tempfile::tempdir().unwrap();
        let img = gradient(9, 40);
        let info = TileInfo { region: Region::full(9, 40), width: 9, height: 40, stamp: "s".into(), samples: None };
        let reversed = dir.path().join("reversed.exr");
        let encoding = Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Decreasing };
        let pixels = |p: Vec2<usize>| {
            let c = img.get(p.x() as u32, p.y() as u32);
            (c[0], c[1], c[2])
        };
        let layer = Layer::new((9, 40), LayerAttributes::named("rgb"), encoding, SpecificChannels::rgb(pixels));
        exr::image::Image::from_layer(layer).write().to_file(&reversed).unwrap();
        let read_all = |path: &Path| -> std::result::Result<(), OutputError> {
            let mut rows = PieceRows::open(path, &info)?;
            for _ in 0..40 {
                rows.next_row()?;
            }
            Ok(())
        };
        match read_all(&reversed) {
            Err(OutputError::Tile { path, message }) => {
                assert_eq!(path, reversed);
                assert!(message.contains("not top to bottom"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        let cut = dir.path().join("cut.exr");
        save_all(&[(&img, &cut, Some(&info))]).unwrap();
        let bytes = std::fs::read(&cut).unwrap();
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
        assert!(matches!(read_all(&cut), Err(OutputError::Tile { path, .. }) if path == cut));
        let out = dir.path().join("out.exr");
        assert!(assemble(&out, &[(cut.clone(), info.clone())], &info).is_err());
        assert!(!out.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "no temporary file left");
    }
}
