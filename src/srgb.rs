//! The sRGB transfer function, both ways, in one place: 8-bit code values to linear (textures, PNG inputs) and linear to 8-bit (PNG output, comparisons).

fn encode_f64(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Linear [0, 1] to an 8-bit sRGB code value, round(255 · srgb(c)); NaN and negatives give 0,
/// values above 1 give 255.
pub fn encode(c: f32) -> u8 {
    let c = if c.is_nan() { 0.0 } else { f64::from(c).clamp(0.0, 1.0) };
    (encode_f64(c) * 255.0).round() as u8
}

/// An 8-bit sRGB code value to linear, computed in f64 and rounded once.
pub fn decode(c: u8) -> f32 {
    let c = f64::from(c) / 255.0;
    (if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }) as f32
}

/// `decode` of every code value.
pub fn decode_table() -> [f32; 256] {
    std::array::from_fn(|i| decode(i as u8))
}

/// `encode` by binary search over the 255 code-value boundaries (no pow per pixel): boundary k is
/// the smallest f32 that encodes to k + 1.
pub struct Encoder {
    boundaries: [f32; 255],
}

impl Default for Encoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Encoder {
    pub fn new() -> Self {
        let mut boundaries = [0.0f32; 255];
        for (k, b) in boundaries.iter_mut().enumerate() {
            // Bisect on f32 bit patterns (monotonic for non-negative floats).
            let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if encode(f32::from_bits(mid)) as usize > k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            *b = f32::from_bits(lo);
        }
        Encoder { boundaries }
    }

    pub fn encode(&self, c: f32) -> u8 {
        if c.is_nan() {
            return 0;
        }
        self.boundaries.partition_point(|b| *b <= c) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_the_fast_encoder() {
        for c in 0..=255u8 {
            assert_eq!(encode(decode(c)), c);
        }
        assert_eq!(encode(f32::NAN), 0);
        let enc = Encoder::new();
        for i in 0..=100_000u32 {
            let c = i as f32 / 90_000.0 - 0.05;
            assert_eq!(enc.encode(c), encode(c), "{c}");
        }
        for b in enc.boundaries {
            assert_eq!(enc.encode(b), encode(b));
            let below = f32::from_bits(b.to_bits() - 1);
            assert_eq!(enc.encode(below), encode(below));
        }
        assert_eq!(enc.encode(f32::NAN), 0);
        assert_eq!(enc.encode(f32::INFINITY), 255);
        assert_eq!(encode(7.0), 255);
    }
}
