//! Image comparison the way the tests and `gpurt compare` report it: RMSE (linear), PSNR and
//! percentiles in 8-bit sRGB code values, the share of pixels off by more than 2/255, and FLIP.

use crate::image_io::Image;

/// Differences between two images of the same size (as JSON: non-finite values are null).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Comparison {
    pub width: u32,
    pub height: u32,
    /// Root mean square of the per-channel linear differences.
    pub rmse: f64,
    /// Peak signal-to-noise ratio of the 8-bit sRGB encodings, dB (infinite when equal).
    #[serde(rename = "psnr_db")]
    pub psnr: f64,
    /// 99.9th percentile and maximum of the per-pixel largest channel difference, 8-bit units.
    #[serde(rename = "p99_9")]
    pub p999: u8,
    pub max: u8,
    /// Share of pixels whose largest channel difference exceeds 2/255.
    pub over_2: f64,
    /// NVIDIA FLIP (LDR, on the sRGB encodings): mean and 99th percentile of the error map.
    pub flip_mean: f64,
    pub flip_p99: f64,
}

#[derive(Debug, thiserror::Error)]
#[error("images differ in size: {a_w}x{a_h} vs {b_w}x{b_h}")]
pub struct SizeMismatch {
    pub a_w: u32,
    pub a_h: u32,
    pub b_w: u32,
    pub b_h: u32,
}

/// Per-pixel largest channel difference of the 8-bit encodings.
pub fn diff8(a: &Image, b: &Image) -> Vec<u8> {
    diff_rgb8(&a.to_srgb8(), &b.to_srgb8())
}

/// Per-pixel largest channel difference of two RGB8 buffers: the one diff of `compare`, the
/// golden-image tests and `gpurt compare --diff`.
pub fn diff_rgb8(a: &[u8], b: &[u8]) -> Vec<u8> {
    a.chunks(3).zip(b.chunks(3)).map(|(p, q)| p.iter().zip(q).map(|(x, y)| x.abs_diff(*y)).max().unwrap_or(0)).collect()
}

pub fn compare(a: &Image, b: &Image) -> Result<Comparison, SizeMismatch> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(SizeMismatch { a_w: a.width, a_h: a.height, b_w: b.width, b_h: b.height });
    }
    let n = a.pixels.len().max(1);
    let sq: f64 =
        a.pixels.iter().zip(&b.pixels).flat_map(|(p, q)| (0..3).map(move |c| (f64::from(p[c]) - f64::from(q[c])).powi(2))).sum();
    let rmse = (sq / (3 * n) as f64).sqrt();
    let (ea, eb) = (a.to_srgb8(), b.to_srgb8());
    let sq8: f64 = ea.iter().zip(&eb).map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2)).sum();
    let mse8 = sq8 / ea.len().max(1) as f64;
    let psnr = if mse8 == 0.0 { f64::INFINITY } else { 10.0 * (255.0f64 * 255.0 / mse8).log10() };
    let mut d = diff8(a, b);
    let over_2 = d.iter().filter(|v| **v > 2).count() as f64 / n as f64;
    d.sort_unstable();
    let p999 = d[((d.len() as f64 * 0.999).ceil() as usize).clamp(1, d.len()) - 1];
    let max = d.last().copied().unwrap_or(0);
    let (flip_mean, flip_p99) = flip(a.width, a.height, &ea, &eb);
    Ok(Comparison { width: a.width, height: a.height, rmse, psnr, p999, max, over_2, flip_mean, flip_p99 })
}

fn flip(width: u32, height: u32, reference: &[u8], test: &[u8]) -> (f64, f64) {
    let r = nv_flip::FlipImageRgb8::with_data(width, height, reference);
    let t = nv_flip::FlipImageRgb8::with_data(width, height, test);
    let map = nv_flip::flip(r, t, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    let mut pool = nv_flip::FlipPool::from_image(&map);
    (f64::from(pool.mean()), f64::from(pool.get_percentile(0.99, false)))
}

impl Comparison {
    /// One JSON object; a value that is not finite (an infinite PSNR, a NaN from non-finite
    /// pixels) is `null`, so the line stays valid JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "size        {}x{}", self.width, self.height)?;
        writeln!(f, "RMSE        {:.3e} (linear)", self.rmse)?;
        writeln!(f, "PSNR        {:.2} dB (8-bit sRGB)", self.psnr)?;
        writeln!(f, "p99.9 / max {} / {} (8-bit units)", self.p999, self.max)?;
        writeln!(f, "over 2/255  {:.4}% of pixels", self.over_2 * 100.0)?;
        write!(f, "FLIP        mean {:.5}, p99 {:.5}", self.flip_mean, self.flip_p99)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: u32, h: u32, v: f32) -> Image {
        Image { width: w, height: h, pixels: vec![[v; 3]; (w * h) as usize] }
    }

    #[test]
    fn identical_images() {
        let a = flat(16, 8, 0.5);
        let c = compare(&a, &a).unwrap();
        assert_eq!((c.rmse, c.p999, c.max, c.over_2, c.flip_mean), (0.0, 0, 0, 0.0, 0.0));
        assert!(c.psnr.is_infinite());
        assert!(c.to_json().contains("\"psnr_db\":null"));
    }

    #[test]
    fn known_differences() {
        let a = flat(10, 10, 0.0);
        let mut b = a.clone();
        b.pixels[0] = [1.0, 0.0, 0.0];
        let c = compare(&a, &b).unwrap();
        assert!((c.rmse - (1.0f64 / 300.0).sqrt()).abs() < 1e-12);
        assert_eq!(c.max, 255);
        assert_eq!(c.over_2, 0.01);
        assert!((c.psnr - 10.0 * (300.0f64).log10()).abs() < 1e-9, "{}", c.psnr);
        assert!(c.flip_mean > 0.0);
        assert!(compare(&a, &flat(10, 11, 0.0)).unwrap_err().to_string().contains("10x10 vs 10x11"));
    }
}
