//! Host-side limits, checked before anything is allocated or the GPU is touched: image size,
//! samples, the coordinate and radiance ranges f32 can trace, file sizes, texels, polygon size.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Pixels per image: 2^28 (16384 × 16384); the host holds 12 bytes per pixel (28 with `--aov`).
pub const MAX_PIXELS: u64 = 1 << 28;
/// Pixels per side.
pub const MAX_DIMENSION: u32 = 1 << 16;
/// Samples per pixel: each is one GPU pass, and a band keeps one 80-byte parameter block per
/// sample (5 MiB at the cap).
pub const MAX_SAMPLES: u32 = 1 << 16;
/// Samples over an area light per hit (`light_samples`): with MAX_SAMPLES, its strata stay
/// exact in f32 (2^24 cells).
pub const MAX_LIGHT_SAMPLES: u32 = 256;
/// Largest magnitude of a position or length: camera-relative differences and their squares
/// (dot products, r²) then stay finite in f32 (2e18² = 4e36 < 3.4e38).
pub const MAX_COORD: f64 = 1e18;
/// Largest colour, intensity, ambient, Phong coefficient or texture coordinate: a product of two
/// stays finite in f32 with room for sums over lights.
pub const MAX_FACTOR: f64 = 1e15;
/// File sizes read at most; anything larger (or endless, as /dev/zero) is refused.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;
pub const MAX_MESH_BYTES: u64 = 1 << 30;
pub const MAX_MTL_BYTES: u64 = 16 << 20;
pub const MAX_IMAGE_FILE_BYTES: u64 = 256 << 20;
/// The largest WGSL file `--shaders DIR` reads (the embedded kernel is about 50 KB), and how
/// deep `#include`s may nest.
pub const MAX_SHADER_FILE_BYTES: u64 = 4 << 20;
pub const MAX_INCLUDE_DEPTH: usize = 32;
/// Texels of all the textures a scene decodes, from the image headers before any decoding
/// (8192²: 768 MiB as f32 on the host, 512 MiB as halves on the GPU; the mip-maps add a third).
pub const MAX_TEXELS: u64 = 1 << 26;
/// Vertices of one `[[polygons]]` entry (validation and ear clipping are quadratic: 10k
/// vertices take about 0.4 s).
/// Instances of shared meshes in one scene: 112 MiB of the kernel's instance records (112
/// bytes each), within the 128 MiB a storage binding holds on lavapipe.
pub const MAX_INSTANCES: usize = 1 << 20;
pub const MAX_POLYGON_VERTICES: usize = 10_000;

/// A setting beyond a limit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {limit}")]
pub struct LimitError {
    pub what: String,
    pub limit: String,
}

/// The image size and sample count of a render, whichever path renders it.
pub fn check_image(width: u32, height: u32, samples: u32) -> Result<(), LimitError> {
    check_dimensions(width, height)?;
    check_pixels(width, height)?;
    check_samples(samples)
}

/// Each side 1..=`MAX_DIMENSION`: what any image may be, a farm's whole panorama included.
pub fn check_dimensions(width: u32, height: u32) -> Result<(), LimitError> {
    for (name, v) in [("width", width), ("height", height)] {
        if v == 0 || v > MAX_DIMENSION {
            return Err(LimitError { what: format!("{name} {v}"), limit: format!("must be 1..={MAX_DIMENSION}") });
        }
    }
    Ok(())
}

/// At most `MAX_PIXELS`: what one process holds in memory (a render, or the tile or region it
/// renders of a larger image).
pub fn check_pixels(width: u32, height: u32) -> Result<(), LimitError> {
    let pixels = width as u64 * height as u64;
    if pixels > MAX_PIXELS {
        return Err(LimitError {
            what: format!("{width} × {height} = {pixels} pixels in one render"),
            limit: format!(
                "at most {MAX_PIXELS} (16384 × 16384); render larger images in tiles (--tile k/N, --region) and `gpurt assemble` them"
            ),
        });
    }
    Ok(())
}

/// 1..=`MAX_SAMPLES` samples per pixel.
pub fn check_samples(samples: u32) -> Result<(), LimitError> {
    if samples == 0 || samples > MAX_SAMPLES {
        return Err(LimitError { what: format!("{samples} samples per pixel"), limit: format!("must be 1..={MAX_SAMPLES}") });
    }
    Ok(())
}

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read {}: {source}", .path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{} is not a regular file", .path.display())]
    NotRegular { path: PathBuf },
    #[error("{} is {size} bytes, more than the {cap} gpurt reads", .path.display())]
    TooLarge { path: PathBuf, size: u64, cap: u64 },
    #[error("{} is not UTF-8 text", .path.display())]
    NotUtf8 { path: PathBuf },
}

/// A file's bytes, read only if it is a regular file (not a FIFO, a device such as /dev/zero or
/// a folder) of at most `cap` bytes; never reads more than `cap` + 1 bytes.
pub fn read_file(path: &Path, cap: u64) -> Result<Vec<u8>, FileError> {
    // Before opening: opening a FIFO for reading blocks until a writer comes.
    check_regular_file(path)?;
    let io = |source| FileError::Io { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(FileError::NotRegular { path: path.to_path_buf() });
    }
    let too_big = |size: u64| FileError::TooLarge { path: path.to_path_buf(), size, cap };
    if meta.len() > cap {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(cap + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > cap {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Whether `path` names a regular file (following symlinks), without opening it.
pub fn check_regular_file(path: &Path) -> Result<(), FileError> {
    let meta = std::fs::metadata(path).map_err(|source| FileError::Io { path: path.to_path_buf(), source })?;
    if !meta.is_file() {
        return Err(FileError::NotRegular { path: path.to_path_buf() });
    }
    Ok(())
}

/// `read_file` as UTF-8 text.
pub fn read_text(path: &Path, cap: u64) -> Result<String, FileError> {
    String::from_utf8(read_file(path, cap)?).map_err(|_| FileError::NotUtf8 { path: path.to_path_buf() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_limits() {
        assert!(check_image(640, 480, 1).is_ok());
        assert!(check_image(16384, 16384, MAX_SAMPLES).is_ok());
        assert!(check_image(100_000, 100_000, 1).unwrap_err().to_string().contains("width 100000"));
        assert!(check_image(60_000, 60_000, 1).unwrap_err().to_string().contains("pixels"));
        assert!(check_image(64, 64, 1_000_000_000).unwrap_err().to_string().contains("samples"));
        assert!(check_image(u32::MAX, 1, 1).is_err());
    }

    #[test]
    fn only_regular_files_of_bounded_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"hello").unwrap();
        assert_eq!(read_file(&p, 5).unwrap(), b"hello");
        assert!(read_file(&p, 4).unwrap_err().to_string().contains("more than the 4"));
        assert!(read_file(dir.path(), 100).unwrap_err().to_string().contains("not a regular file"));
        assert!(read_file(Path::new("/dev/zero"), 100).unwrap_err().to_string().contains("not a regular file"));
        assert!(read_file(&dir.path().join("none"), 100).unwrap_err().to_string().contains("cannot read"));
    }
}
