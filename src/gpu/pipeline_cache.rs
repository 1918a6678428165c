//! gpurt's own pipeline cache on disk: one file per adapter, driver, gpurt version and kernel variant, checked whole before the driver sees it, written atomically.
//!
//! wgpu's `PipelineCache` data goes to the driver after a header check only (its "hash" field is
//! reserved and never compared), so a file cut short or damaged inside could reach the driver.
//! gpurt wraps it: magic, the key it was made for and a SHA-256 of the data. Anything that does
//! not match is ignored with a note; the kernel is compiled as if there were no file.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"GPURTPC1";
/// The most cache files kept, and their most bytes in all: beyond either, the least recently
/// used go (every write and every hit refreshes a file's time). One file per kernel variant,
/// driver and gpurt version, so a folder kept for years would otherwise only grow.
pub const MAX_FILES: usize = 256;
pub const MAX_BYTES: u64 = 512 << 20;
/// Bytes of a file besides its key and data: magic, key length, data length, digest.
const FIXED: usize = 8 + 4 + 8 + 32;

/// Where the cache files live: `GPURT_CACHE_DIR`, else `$XDG_CACHE_HOME/gpurt`, else
/// `~/.cache/gpurt`; None when `GPURT_PIPELINE_CACHE=off` or no home is known.
pub fn dir() -> Option<PathBuf> {
    if crate::env::get("GPURT_PIPELINE_CACHE").and_then(|v| crate::env::pipeline_cache(&v)) == Some(false) {
        return None;
    }
    env_path("GPURT_CACHE_DIR").or_else(|| Some(cache_home()?.join("gpurt")))
}

/// The user's cache folder: `$XDG_CACHE_HOME`, else `~/.cache` (where Mesa keeps its cache too).
pub fn cache_home() -> Option<PathBuf> {
    env_path("XDG_CACHE_HOME").or_else(|| env_path("HOME").map(|h| h.join(".cache")))
}

/// The environment variable `key` as a path, if it is set and not empty.
pub fn env_path(key: &str) -> Option<PathBuf> {
    std::env::var_os(key).filter(|v| !v.is_empty()).map(PathBuf::from)
}

/// The key of one kernel variant on one adapter and driver, built by gpurt this version.
pub fn key(info: &wgpu::AdapterInfo, variant: &str) -> String {
    format!(
        "gpurt {} | {} {:?} {:04x}:{:04x} | {} {} | {}",
        env!("CARGO_PKG_VERSION"),
        info.name,
        info.backend,
        info.vendor,
        info.device,
        info.driver,
        info.driver_info,
        variant
    )
}

/// The file that holds `key`'s data: named by a digest of the key, so a variant is one file.
pub fn path(dir: &Path, key: &str) -> PathBuf {
    let digest = Sha256::digest(key.as_bytes());
    dir.join(format!("pipeline-{}.bin", crate::tiles::hex(&digest[..12])))
}

/// The file's bytes for `key` and the driver's `data`.
pub fn pack(key: &str, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(FIXED + key.len() + data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(key.len() as u32).to_le_bytes());
    out.extend_from_slice(key.as_bytes());
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(&Sha256::digest(data));
    out.extend_from_slice(data);
    out
}

/// Why a file was not used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rejected {
    NotGpurt,
    Truncated,
    Foreign,
    Corrupt,
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            Rejected::NotGpurt => "not a gpurt pipeline cache",
            Rejected::Truncated => "truncated",
            Rejected::Foreign => "made for another adapter, driver, gpurt version or kernel",
            Rejected::Corrupt => "its data does not match its checksum",
        })
    }
}

/// The driver's data in `bytes`, if they are a whole file made for `key`.
pub fn unpack<'a>(bytes: &'a [u8], key: &str) -> Result<&'a [u8], Rejected> {
    let Some(rest) = bytes.strip_prefix(MAGIC.as_slice()) else {
        return Err(if MAGIC.starts_with(bytes) { Rejected::Truncated } else { Rejected::NotGpurt });
    };
    let (len, rest) = split_u32(rest).ok_or(Rejected::Truncated)?;
    let stored_key = rest.get(..len as usize).ok_or(Rejected::Truncated)?;
    let rest = &rest[len as usize..];
    let (data_len, rest) = split_u64(rest).ok_or(Rejected::Truncated)?;
    let (digest, data) = (rest.get(..32).ok_or(Rejected::Truncated)?, &rest[32.min(rest.len())..]);
    if stored_key != key.as_bytes() {
        return Err(Rejected::Foreign);
    }
    if (data.len() as u64) < data_len {
        return Err(Rejected::Truncated);
    }
    if data.len() as u64 != data_len || Sha256::digest(data).as_slice() != digest {
        return Err(Rejected::Corrupt);
    }
    Ok(data)
}

fn split_u32(b: &[u8]) -> Option<(u32, &[u8])> {
    let (head, rest) = b.split_first_chunk::<4>()?;
    Some((u32::from_le_bytes(*head), rest))
}

fn split_u64(b: &[u8]) -> Option<(u64, &[u8])> {
    let (head, rest) = b.split_first_chunk::<8>()?;
    Some((u64::from_le_bytes(*head), rest))
}

/// A pipeline cache file not used or not written: a note, the render goes on.
#[derive(Debug, thiserror::Error)]
pub enum CacheNote {
    #[error("pipeline cache {} ignored: not a regular file", .0.display())]
    NotRegular(std::path::PathBuf),
    #[error("pipeline cache {} ignored: {source}", .file.display())]
    Unreadable { file: std::path::PathBuf, source: std::io::Error },
    #[error("pipeline cache {} ignored: {why}", .file.display())]
    Rejected { file: std::path::PathBuf, why: Rejected },
    #[error("pipeline cache {} not written: it exists and is not a regular file", .0.display())]
    NotWritable(std::path::PathBuf),
    #[error("pipeline cache {} not written: {source}", .file.display())]
    NotWritten { file: std::path::PathBuf, source: std::io::Error },
}

/// Reads the data for `key` from `file`: None when there is no file (the usual cold start),
/// Err with a note when one exists but cannot be used.
pub fn load(file: &Path, key: &str) -> Result<Option<Vec<u8>>, CacheNote> {
    // Never open what is not a regular file (a FIFO would block the render).
    match std::fs::symlink_metadata(file) {
        Ok(m) if !m.is_file() => return Err(CacheNote::NotRegular(file.to_path_buf())),
        _ => {}
    }
    let bytes = match std::fs::read(file) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(CacheNote::Unreadable { file: file.to_path_buf(), source }),
    };
    let data = unpack(&bytes, key).map_err(|why| CacheNote::Rejected { file: file.to_path_buf(), why })?.to_vec();
    // A hit is a use: the file is the most recent for `prune` (a failure only makes it older).
    let _ = std::fs::File::options().append(true).open(file).and_then(|f| f.set_modified(std::time::SystemTime::now()));
    Ok(Some(data))
}

/// Removes the least recently used cache files of `dir` beyond `max_files` or `max_bytes` in
/// all, never `keep` (the one just written); returns how many went. Only gpurt's own files
/// (`pipeline-*.bin`, regular) are counted or removed; a file another process removes or replaces
/// meanwhile is passed over.
pub fn prune(dir: &Path, keep: &Path, max_files: usize, max_bytes: u64) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut files: Vec<(std::time::SystemTime, u64, PathBuf)> = entries
        .filter_map(|e| {
            let e = e.ok()?;
            let name = e.file_name();
            let name = name.to_str()?;
            if !(name.starts_with("pipeline-") && name.ends_with(".bin")) {
                return None;
            }
            let meta = std::fs::symlink_metadata(e.path()).ok().filter(std::fs::Metadata::is_file)?;
            Some((meta.modified().ok()?, meta.len(), e.path()))
        })
        .collect();
    // Newest first; the file just written first of all.
    files.sort_by(|a, b| (b.2 == keep).cmp(&(a.2 == keep)).then(b.0.cmp(&a.0)));
    let (mut kept, mut bytes, mut removed) = (0usize, 0u64, 0usize);
    for (_, len, path) in files {
        if path == keep || (kept < max_files && bytes + len <= max_bytes) {
            kept += 1;
            bytes += len;
        } else if std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Writes `data` for `key` to `file` through a temporary file in its folder and a rename, so a
/// reader (another render) sees the old file or the new one, never a part.
pub fn store(file: &Path, key: &str, data: &[u8]) -> Result<(), CacheNote> {
    use std::io::Write;
    let fail = |source: std::io::Error| CacheNote::NotWritten { file: file.to_path_buf(), source };
    if std::fs::symlink_metadata(file).is_ok_and(|m| !m.is_file()) {
        return Err(CacheNote::NotWritable(file.to_path_buf()));
    }
    let dir = file.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(fail)?;
    let mut tmp = tempfile::Builder::new().prefix(".pipeline-").suffix(".tmp").tempfile_in(dir).map_err(fail)?;
    tmp.write_all(&pack(key, data)).map_err(fail)?;
    tmp.as_file().sync_data().map_err(fail)?;
    tmp.persist(file).map_err(|e| fail(e.error))?;
    prune(dir, file, MAX_FILES, MAX_BYTES);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_least_recently_used_files_go_beyond_the_limits() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let now = std::time::SystemTime::now();
        let file = |i: u64, len: usize| {
            let p = d.join(format!("pipeline-{i:04}.bin"));
            std::fs::write(&p, vec![0u8; len]).unwrap();
            let f = std::fs::File::options().append(true).open(&p).unwrap();
            f.set_modified(now - std::time::Duration::from_secs(1000 - i)).unwrap();
            p
        };
        // Ten files, 0 the oldest; a stranger and a temporary file beside them.
        let paths: Vec<PathBuf> = (0..10).map(|i| file(i, 100)).collect();
        std::fs::write(d.join("notes.txt"), b"mine").unwrap();
        std::fs::write(d.join(".pipeline-x.tmp"), b"being written").unwrap();
        // At most 6 files: the 4 oldest go, except the one just written (the oldest here).
        assert_eq!(prune(d, &paths[0], 6, u64::MAX), 4);
        let left = |p: &PathBuf| p.exists();
        assert!(left(&paths[0]) && !left(&paths[1]) && !left(&paths[4]) && left(&paths[5]) && left(&paths[9]));
        assert!(d.join("notes.txt").exists() && d.join(".pipeline-x.tmp").exists());
        // At most 250 bytes: the file just written (100) and the newest other (100) stay; 7, 6, 5
        // and 0 go.
        assert_eq!(prune(d, &paths[9], 100, 250), 4);
        assert!(left(&paths[9]) && left(&paths[8]) && !left(&paths[7]) && !left(&paths[0]));
        // A hit refreshes a file's time: the one loaded outlives a newer one.
        let (a, b) = (d.join("pipeline-a.bin"), d.join("pipeline-b.bin"));
        store(&a, "a", b"x").unwrap();
        store(&b, "b", b"y").unwrap();
        std::fs::File::options().append(true).open(&a).unwrap().set_modified(now - std::time::Duration::from_secs(5000)).unwrap();
        assert!(load(&a, "a").unwrap().is_some());
        prune(d, &paths[9], 2, u64::MAX);
        assert!(a.exists() && !b.exists() && !paths[8].exists());
    }

    #[test]
    fn a_whole_file_gives_its_data_and_every_damage_is_named() {
        let file = pack("key A", b"driver data");
        assert_eq!(unpack(&file, "key A"), Ok(&b"driver data"[..]));
        assert_eq!(unpack(&file, "key B"), Err(Rejected::Foreign));
        for cut in [0, 3, 8, 12, 15, FIXED + 5, file.len() - 1] {
            assert_eq!(unpack(&file[..cut], "key A"), Err(Rejected::Truncated), "cut at {cut}");
        }
        let mut flipped = file.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert_eq!(unpack(&flipped, "key A"), Err(Rejected::Corrupt));
        let mut longer = file.clone();
        longer.push(0);
        assert_eq!(unpack(&longer, "key A"), Err(Rejected::Corrupt));
        assert_eq!(unpack(b"\x89PNG\r\n\x1a\n and more", "key A"), Err(Rejected::NotGpurt));
        // A huge key length must not be trusted.
        let mut lying = MAGIC.to_vec();
        lying.extend_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(unpack(&lying, "key A"), Err(Rejected::Truncated));
    }

    #[test]
    fn store_then_load_round_trips_and_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = path(dir.path(), "k");
        assert_eq!(load(&file, "k").unwrap(), None);
        store(&file, "k", b"abc").unwrap();
        assert_eq!(load(&file, "k").unwrap(), Some(b"abc".to_vec()));
        assert!(load(&file, "other").unwrap_err().to_string().contains("another adapter"));
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn what_is_not_a_regular_file_is_neither_read_nor_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let file = path(dir.path(), "k");
        std::fs::create_dir(&file).unwrap();
        assert!(load(&file, "k").unwrap_err().to_string().contains("not a regular file"));
        assert!(store(&file, "k", b"abc").unwrap_err().to_string().contains("not a regular file"));
        assert!(file.is_dir());
        #[cfg(unix)]
        {
            let link = path(dir.path(), "l");
            std::os::unix::fs::symlink("/dev/null", &link).unwrap();
            assert!(load(&link, "l").unwrap_err().to_string().contains("not a regular file"));
            assert!(store(&link, "l", b"abc").unwrap_err().to_string().contains("not a regular file"));
            assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        }
    }
}
