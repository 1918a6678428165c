//! Adaptive anti-aliasing on the host, the same for the GPU and the CPU reference: the order pixels are traced in, and which pixels a first pass at their centres sends to refinement.

use crate::image_io::Image;

/// Side of the square tiles a list of pixels is traced in (one 8×8 workgroup each on the GPU,
/// so neighbouring rays share SIMD lanes as in a render by rows).
pub const TILE: u32 = 8;

/// Every pixel (y · width + x), tile by tile (rows of `TILE`×`TILE` tiles, each row by row).
pub fn tile_order(width: u32, height: u32) -> Vec<u32> {
    let mut order = Vec::with_capacity(width as usize * height as usize);
    for ty in (0..height).step_by(TILE as usize) {
        for tx in (0..width).step_by(TILE as usize) {
            for y in ty..(ty + TILE).min(height) {
                order.extend((tx..(tx + TILE).min(width)).map(|x| y * width + x));
            }
        }
    }
    order
}

/// The pixels to refine, in tile order: both pixels of every horizontal or vertical neighbour
/// pair whose colours differ by more than `threshold` in some channel of their sRGB encodings
/// (0..1; values above 1 are clamped, as the image shows them). POV-Ray's `+AM1` idea, with
/// the decision made once on the whole first pass, so it does not depend on the order of work.
pub fn refine(image: &Image, threshold: f64) -> Vec<u32> {
    let (w, h) = (image.width as usize, image.height as usize);
    let enc = crate::srgb::Encoder::new();
    let coded: Vec<[u8; 3]> = image.pixels.iter().map(|p| p.map(|c| enc.encode(c))).collect();
    let limit = threshold * 255.0;
    let differ = |a: usize, b: usize| (0..3).any(|c| f64::from(coded[a][c].abs_diff(coded[b][c])) > limit);
    let mut marked = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            // A non-finite pixel is always refined (and reported by the status counters).
            if image.pixels[i].iter().any(|c| !c.is_finite()) {
                marked[i] = true;
            }
            for j in [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)].into_iter().flatten() {
                if differ(i, j) {
                    marked[i] = true;
                    marked[j] = true;
                }
            }
        }
    }
    tile_order(image.width, image.height).into_iter().filter(|&p| marked[p as usize]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_order_visits_every_pixel_once() {
        for (w, h) in [(1, 1), (8, 8), (13, 5), (640, 480)] {
            let mut seen = tile_order(w, h);
            assert_eq!(seen.len(), (w * h) as usize);
            seen.sort();
            assert!(seen.iter().enumerate().all(|(i, &p)| p == i as u32), "{w}x{h}");
        }
        assert_eq!(&tile_order(16, 2)[..10], &[0, 1, 2, 3, 4, 5, 6, 7, 16, 17]);
    }

    #[test]
    fn an_edge_marks_both_sides_and_nothing_else() {
        let mut img = Image::new(6, 4);
        for y in 0..4 {
            for x in 3..6 {
                img.pixels[y * 6 + x] = [1.0, 1.0, 1.0];
            }
        }
        let mut marked = refine(&img, 0.1);
        marked.sort();
        let expected: Vec<u32> = (0..4).flat_map(|y| [y * 6 + 2, y * 6 + 3]).collect();
        assert_eq!(marked, expected);
        assert!(refine(&img, 1.0).is_empty(), "no difference exceeds the largest threshold");
        let flat = Image::new(5, 5);
        assert!(refine(&flat, 0.0).is_empty(), "equal pixels never differ");
    }
}
