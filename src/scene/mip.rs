//! Mip-map chains built on load: each level the exact box-filtered average of the one above, in linear RGB.

use super::TextureLevel;

/// The levels of a texture from its full-size image down to 1×1. Level l + 1 is
/// `max(1, width_l / 2)` × `max(1, height_l / 2)`; each of its texels is the area-weighted mean of
/// the texels of level l its footprint covers (a box of 2 × 2 texels for even sizes, 2.5 × 2 for a
/// 5 × 4 level), so every level keeps the mean of the full image and odd sizes are not shifted.
pub fn mip_chain(base: TextureLevel) -> Vec<TextureLevel> {
    let mut levels = vec![base];
    loop {
        let src = &levels[levels.len() - 1];
        if src.width == 1 && src.height == 1 {
            return levels;
        }
        let next = downsample(src, (src.width / 2).max(1), (src.height / 2).max(1));
        levels.push(next);
    }
}

/// Per destination texel along one axis, the source texels its box covers and their weights
/// (summing to 1).
fn box_weights(n_src: u32, n_dst: u32) -> Vec<Vec<(usize, f64)>> {
    let ratio = n_src as f64 / n_dst as f64;
    (0..n_dst)
        .map(|d| {
            let (lo, hi) = (d as f64 * ratio, (d + 1) as f64 * ratio);
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(n_src as usize);
            (first..last)
                .map(|s| {
                    let covered = (hi.min(s as f64 + 1.0) - lo.max(s as f64)) / ratio;
                    (s, covered)
                })
                .filter(|(_, w)| *w > 0.0)
                .collect()
        })
        .collect()
}

fn downsample(src: &TextureLevel, width: u32, height: u32) -> TextureLevel {
    let wx = box_weights(src.width, width);
    let wy = box_weights(src.height, height);
    let mut texels = Vec::with_capacity(width as usize * height as usize);
    for row in &wy {
        for col in &wx {
            let mut sum = [0.0f64; 3];
            for &(sy, fy) in row {
                for &(sx, fx) in col {
                    let t = src.texels[sy * src.width as usize + sx];
                    for (s, c) in sum.iter_mut().zip(t) {
                        *s += fy * fx * f64::from(c);
                    }
                }
            }
            texels.push(sum.map(|s| s as f32));
        }
    }
    TextureLevel { width, height, texels }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean(level: &TextureLevel) -> [f64; 3] {
        let n = level.texels.len() as f64;
        let mut m = [0.0; 3];
        for t in &level.texels {
            for (s, c) in m.iter_mut().zip(t) {
                *s += f64::from(*c) / n;
            }
        }
        m
    }

    fn level(width: u32, height: u32, f: impl Fn(u32, u32) -> [f32; 3]) -> TextureLevel {
        let texels = (0..height).flat_map(|y| (0..width).map(move |x| (x, y))).map(|(x, y)| f(x, y)).collect();
        TextureLevel { width, height, texels }
    }

    #[test]
    fn chain_sizes_halve_down_to_one_texel() {
        let sizes = |w, h| mip_chain(level(w, h, |_, _| [0.0; 3])).iter().map(|l| (l.width, l.height)).collect::<Vec<_>>();
        assert_eq!(sizes(8, 2), vec![(8, 2), (4, 1), (2, 1), (1, 1)]);
        assert_eq!(sizes(5, 3), vec![(5, 3), (2, 1), (1, 1)]);
        assert_eq!(sizes(1, 1), vec![(1, 1)]);
    }

    #[test]
    fn every_level_keeps_the_mean() {
        // Odd and even sizes, a pattern with no symmetry.
        for (w, h) in [(256, 256), (512, 256), (7, 5), (5, 1)] {
            let chain = mip_chain(level(w, h, |x, y| [((x * 7 + y * 3) % 11) as f32 / 10.0, (x % 2) as f32, (y % 3) as f32]));
            let m0 = mean(&chain[0]);
            for l in &chain {
                for (a, b) in mean(l).iter().zip(m0) {
                    assert!((a - b).abs() < 1e-6, "{w}×{h} level {}×{}: mean {a} vs {b}", l.width, l.height);
                }
            }
        }
    }

    #[test]
    fn a_checker_filters_to_its_mean_in_one_step() {
        let chain = mip_chain(level(4, 4, |x, y| if (x + y) % 2 == 0 { [1.0; 3] } else { [0.0; 3] }));
        assert!(chain[1].texels.iter().all(|t| *t == [0.5; 3]), "{:?}", chain[1].texels);
    }

    #[test]
    fn odd_sizes_weigh_by_covered_area() {
        // 3 texels to 1: each covers a third; 5 to 2: the middle texel splits in halves.
        let row = |v: &[f32]| level(v.len() as u32, 1, |x, _| [v[x as usize]; 3]);
        assert_eq!(downsample(&row(&[3.0, 6.0, 9.0]), 1, 1).texels, vec![[6.0; 3]]);
        let d = downsample(&row(&[1.0, 2.0, 3.0, 4.0, 5.0]), 2, 1);
        let expect = [(1.0 + 2.0 + 0.5 * 3.0) / 2.5, (0.5 * 3.0 + 4.0 + 5.0) / 2.5];
        for (t, e) in d.texels.iter().zip(expect) {
            assert!((f64::from(t[0]) - e).abs() < 1e-6, "{t:?} vs {e}");
        }
    }
}
