//! Framebuffers and image files: linear float images, sRGB PNG and linear EXR, written atomically.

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
        let enc = SrgbEncoder::new();
        self.pixels.iter().flat_map(|p| p.map(|c| enc.encode(c))).collect()
    }
}

fn srgb_encode(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Linear [0, 1] to an 8-bit sRGB code value, round(255 · srgb(c)); NaN and negatives give 0,
/// values above 1 give 255.
pub fn linear_to_srgb8(c: f32) -> u8 {
    let c = if c.is_nan() { 0.0 } else { f64::from(c).clamp(0.0, 1.0) };
    (srgb_encode(c) * 255.0).round() as u8
}

/// `linear_to_srgb8` by binary search over the 255 code-value boundaries (no pow per pixel):
/// boundary k is the smallest f32 that encodes to k + 1.
struct SrgbEncoder {
    boundaries: [f32; 255],
}

impl SrgbEncoder {
    fn new() -> Self {
        let mut boundaries = [0.0f32; 255];
        for (k, b) in boundaries.iter_mut().enumerate() {
            // Bisect on f32 bit patterns (monotonic for non-negative floats).
            let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if linear_to_srgb8(f32::from_bits(mid)) as usize > k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            *b = f32::from_bits(lo);
        }
        SrgbEncoder { boundaries }
    }

    fn encode(&self, c: f32) -> u8 {
        if c.is_nan() {
            return 0;
        }
        self.boundaries.partition_point(|b| *b <= c) as u8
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

fn output_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes the image by extension through a temporary file in the same folder, renamed into place:
/// readers see the old file or the whole new one, never a partial one.
pub fn save(image: &Image, path: &Path) -> Result<(), OutputError> {
    let format = check_output_path(path)?;
    let io = |source| OutputError::Io { path: path.to_path_buf(), source };
    let encode = |source| OutputError::Encode { path: path.to_path_buf(), source };
    let mut tmp = tempfile::Builder::new().prefix(".gpurt-").suffix(".tmp").tempfile_in(output_dir(path)).map_err(io)?;
    let mut bytes = Vec::new();
    let mut cursor = std::io::Cursor::new(&mut bytes);
    match format {
        Format::Png => {
            let buf = image::RgbImage::from_raw(image.width, image.height, image.to_srgb8()).expect("buffer matches size");
            buf.write_to(&mut cursor, image::ImageFormat::Png).map_err(encode)?;
        }
        Format::Exr => {
            let flat: Vec<f32> = image.pixels.iter().flatten().copied().collect();
            let buf = image::Rgb32FImage::from_raw(image.width, image.height, flat).expect("buffer matches size");
            image::DynamicImage::ImageRgb32F(buf).write_to(&mut cursor, image::ImageFormat::OpenExr).map_err(encode)?;
        }
    }
    tmp.as_file_mut().write_all(&bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

/// Writes a per-pixel difference image: the largest channel difference in 8-bit units, ×8, grey.
pub fn save_diff(diff: &[u8], width: u32, height: u32, path: &Path) -> Result<(), OutputError> {
    let grey: Vec<[f32; 3]> = diff.iter().map(|d| [srgb8_to_linear(d.saturating_mul(8)); 3]).collect();
    save(&Image { width, height, pixels: grey }, path)
}

/// Reads a PNG (sRGB, decoded to linear) or EXR (linear) image.
pub fn load(path: &Path) -> Result<Image, OutputError> {
    let img = image::open(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    let is_exr = matches!(check_output_path(path), Ok(Format::Exr));
    let (width, height) = (img.width(), img.height());
    let pixels = if is_exr {
        img.to_rgb32f().pixels().map(|p| p.0).collect()
    } else {
        img.to_rgb8().pixels().map(|p| p.0.map(srgb8_to_linear)).collect()
    };
    Ok(Image { width, height, pixels })
}

pub fn srgb8_to_linear(c: u8) -> f32 {
    let c = f64::from(c) / 255.0;
    (if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for c in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(c)), c);
        }
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        let enc = SrgbEncoder::new();
        for i in 0..=100_000u32 {
            let c = i as f32 / 90_000.0 - 0.05;
            assert_eq!(enc.encode(c), linear_to_srgb8(c), "{c}");
        }
        for b in enc.boundaries {
            assert_eq!(enc.encode(b), linear_to_srgb8(b));
            let below = f32::from_bits(b.to_bits() - 1);
            assert_eq!(enc.encode(below), linear_to_srgb8(below));
        }
        assert_eq!(enc.encode(f32::NAN), 0);
        assert_eq!(enc.encode(f32::INFINITY), 255);
        assert_eq!(linear_to_srgb8(7.0), 255);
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
}
