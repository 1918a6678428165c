//! The view's progressive image, pure: passes of one sample over a band of rows, sized to a time budget, summed into the estimate shown (the pattern of `samples`, so the last pass completes the render `gpurt render` makes).

use crate::image_io::Image;
use crate::tiles::Region;
use std::time::Duration;

/// How long one pass may take: input is handled between passes.
pub const PASS_BUDGET: Duration = Duration::from_millis(40);

/// What the next pass traces: sample `sample` (of the pattern of `samples`) over `rows`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pass {
    pub sample: u32,
    pub region: Region,
}

/// The sum of the passes so far: each pass adds sample s / samples (a partial render,
/// `--sample-range s..s+1`) to its rows.
pub struct Accumulation {
    width: u32,
    height: u32,
    samples: u32,
    sum: Vec<[f32; 3]>,
    /// Samples summed in each row.
    row_samples: Vec<u32>,
    /// The next pass: its sample and first row, and how many rows it takes.
    next_sample: u32,
    next_row: u32,
    rows: u32,
    /// Each row's trace time in its last pass (seconds; NaN before its first), and the last
    /// pass's per row: the next band takes the rows whose times add up to the budget.
    row_cost: Vec<f64>,
    last_cost: f64,
    /// The diagnostic values (`output::AOVS`) where the passes trace them, combined as the
    /// kernel combines a pixel's passes: hit and shadow of the first sample, the deepest depth,
    /// the cut weights summed.
    aov: Vec<[f32; 4]>,
}

impl Accumulation {
    /// An empty accumulation of an image of `width` × `height` pixels and `samples` per pixel;
    /// the first pass takes 8 rows (then `record` sizes them to the budget).
    pub fn new(width: u32, height: u32, samples: u32) -> Accumulation {
        Accumulation {
            width,
            height,
            samples: samples.max(1),
            sum: vec![[0.0; 3]; width as usize * height as usize],
            row_samples: vec![0; height as usize],
            next_sample: 0,
            next_row: 0,
            rows: 8.min(height).max(1),
            row_cost: vec![f64::NAN; height as usize],
            last_cost: f64::NAN,
            aov: vec![[-1.0, -1.0, 0.0, 0.0]; width as usize * height as usize],
        }
    }

    /// Adds a pass's diagnostic values (its region's pixels), as `add` adds its image.
    pub fn add_aov(&mut self, pass: Pass, values: &[[f32; 4]]) {
        let r = pass.region;
        let first = (r.y0 * self.width) as usize;
        for (a, v) in self.aov[first..first + values.len()].iter_mut().zip(values) {
            *a = if pass.sample == 0 { *v } else { [a[0], a[1], a[2].max(v[2]), a[3] + v[3]] };
        }
    }

    /// Diagnostic image `k` of `output::AOVS` for the window: hit ids as hashed colours (misses
    /// black), the lit share of the lights as grey (blue-black where no light faces the hit),
    /// depth as grey up to `max_depth`, the cut weight as grey.
    pub fn aov_image(&self, k: usize, max_depth: u32) -> Image {
        let mut image = Image::new(self.width, self.height);
        let srgb = |b: u32| crate::srgb::decode((b & 255) as u8);
        for (out, a) in image.pixels.iter_mut().zip(&self.aov) {
            let v = a[k];
            *out = match k {
                0 if v < 0.0 => [0.0; 3],
                0 => {
                    let h = (v as u32).wrapping_add(1).wrapping_mul(2_654_435_761);
                    [srgb(h >> 16), srgb(h >> 8), srgb(h)]
                }
                1 if v < 0.0 => [0.0, 0.0, 0.02],
                2 => [v / max_depth.max(1) as f32; 3],
                _ => [v.clamp(0.0, 1.0); 3],
            };
        }
        image
    }

    /// The next pass, or None once every sample of every row is in.
    pub fn next(&self) -> Option<Pass> {
        (self.next_sample < self.samples).then(|| Pass {
            sample: self.next_sample,
            region: Region { x0: 0, y0: self.next_row, x1: self.width, y1: (self.next_row + self.rows).min(self.height) },
        })
    }

    /// Adds the partial render `image` of `pass` (its region's pixels), whose trace took `took`;
    /// the next pass's band is sized to a trace of PASS_BUDGET by the rows' measured times.
    pub fn add(&mut self, pass: Pass, image: &Image, took: Duration) {
        let r = pass.region;
        for (k, y) in (r.y0..r.y1).enumerate() {
            let row = &mut self.sum[(y * self.width) as usize..((y + 1) * self.width) as usize];
            let from = &image.pixels[k * self.width as usize..(k + 1) * self.width as usize];
            for (s, p) in row.iter_mut().zip(from) {
                for c in 0..3 {
                    s[c] += p[c];
                }
            }
            self.row_samples[y as usize] += 1;
        }
        self.last_cost = took.as_secs_f64() / (r.y1 - r.y0).max(1) as f64;
        self.row_cost[r.y0 as usize..r.y1 as usize].fill(self.last_cost);
        self.next_row = r.y1;
        if self.next_row >= self.height {
            (self.next_row, self.next_sample) = (0, self.next_sample + 1);
        }
        self.rows = self.band_from(self.next_row);
    }

    /// How many rows from `y0` fit the budget: each row's last time where it has one (the sky
    /// is cheap, a mesh is not), else the last pass's per row; at least one.
    fn band_from(&self, y0: u32) -> u32 {
        let budget = PASS_BUDGET.as_secs_f64();
        let mut spent = 0.0;
        let mut rows = 0;
        for y in y0..self.height {
            let cost = self.row_cost[y as usize];
            spent += if cost.is_nan() { self.last_cost } else { cost };
            if spent > budget * (1.0 + 1e-9) && rows > 0 {
                break;
            }
            rows += 1;
        }
        rows.max(1)
    }

    /// Samples every pixel has (the last pass's sample may reach only some rows).
    pub fn samples_done(&self) -> u32 {
        self.row_samples.iter().copied().min().unwrap_or(0)
    }

    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// The image so far: each row's sum over the samples it has, scaled to all `samples` (the
    /// render itself once every pass is in); rows without a sample are black.
    pub fn estimate(&self) -> Image {
        let mut image = Image::new(self.width, self.height);
        for (y, &n) in self.row_samples.iter().enumerate() {
            let scale = if n > 0 { self.samples as f32 / n as f32 } else { 0.0 };
            let w = self.width as usize;
            for (out, s) in image.pixels[y * w..(y + 1) * w].iter_mut().zip(&self.sum[y * w..(y + 1) * w]) {
                *out = s.map(|c| c * scale);
            }
        }
        image
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_cover_every_row_once_per_sample_and_sum_to_the_whole() {
        let (w, h, n) = (5, 23, 3);
        let mut acc = Accumulation::new(w, h, n);
        let mut seen = vec![0u32; (h * n) as usize];
        let mut took = Duration::from_millis(10);
        while let Some(pass) = acc.next() {
            let r = pass.region;
            assert_eq!((r.x0, r.x1), (0, w));
            let mut image = Image::new(w, r.y1 - r.y0);
            for (k, y) in (r.y0..r.y1).enumerate() {
                seen[(pass.sample * h + y) as usize] += 1;
                for x in 0..w {
                    // Sample s of pixel (x, y) contributes (s + 1) · (x + y) / n.
                    image.pixels[k * w as usize + x as usize] = [((pass.sample + 1) * (x + y)) as f32 / n as f32; 3];
                }
            }
            acc.add(pass, &image, took);
            took = Duration::from_millis(if took.as_millis() == 10 { 90 } else { 10 });
        }
        assert!(seen.iter().all(|&s| s == 1), "{seen:?}");
        assert_eq!(acc.samples_done(), n);
        let whole = acc.estimate();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(whole.pixels[(y * w + x) as usize][0], (6 * (x + y)) as f32 / 3.0);
            }
        }
    }

    #[test]
    fn diagnostics_combine_as_the_kernel_does_and_show_each_kind() {
        let mut acc = Accumulation::new(2, 1, 2);
        let pass = |sample| Pass { sample, region: Region { x0: 0, y0: 0, x1: 2, y1: 1 } };
        acc.add_aov(pass(0), &[[3.0, 0.5, 1.0, 0.25], [-1.0, -1.0, 0.0, 0.0]]);
        acc.add_aov(pass(1), &[[4.0, 1.0, 3.0, 0.25], [-1.0, -1.0, 0.0, 0.0]]);
        assert_eq!(acc.aov[0], [3.0, 0.5, 3.0, 0.5]);
        assert_eq!(acc.aov_image(0, 10).pixels[1], [0.0; 3], "a miss is black");
        assert_ne!(acc.aov_image(0, 10).pixels[0], [0.0; 3]);
        assert_eq!(acc.aov_image(1, 10).pixels[0], [0.5; 3]);
        assert_eq!(acc.aov_image(2, 10).pixels[0], [0.3; 3]);
        assert_eq!(acc.aov_image(3, 10).pixels[0], [0.5; 3]);
    }

    #[test]
    fn bands_follow_the_budget() {
        let mut acc = Accumulation::new(4, 1000, 1);
        let pass = acc.next().unwrap();
        let rows = pass.region.y1 - pass.region.y0;
        acc.add(pass, &Image::new(4, rows), PASS_BUDGET / 4);
        let next = acc.next().unwrap();
        assert_eq!(next.region.y1 - next.region.y0, 4 * rows, "a fast pass grows the band");
        assert_eq!(next.region.y0, rows);
    }
}
