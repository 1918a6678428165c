//! Twins of shaders/strata.wgsl: Kensler's permutation, the concentric disc and points on area lights.

use super::common::Counters;
use super::shade::offset_ray;
use super::trace::{hash_u32, unit_float};
use super::Reference;
use crate::prepare::Light;
use crate::scene::LightKind;
use glam::{DVec2, DVec3};

/// Twin of `permute` (strata.wgsl).
pub(super) fn permute(index: u32, n: u32, key: u32) -> u32 {
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    let mut i = index;
    loop {
        i ^= key;
        i = i.wrapping_mul(0xe170_893d);
        i ^= key >> 16;
        i ^= (i & w) >> 4;
        i ^= key >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= key >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | (key >> 27));
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i + key % n) % n
}

/// Twin of `concentric_disc` (strata.wgsl).
pub(super) fn concentric_disc(uv: DVec2) -> DVec2 {
    let a = 2.0 * uv - 1.0;
    if a.x == 0.0 && a.y == 0.0 {
        return DVec2::ZERO;
    }
    let quarter = 0.25 * std::f64::consts::PI;
    if a.x.abs() > a.y.abs() {
        let phi = quarter * (a.y / a.x);
        return a.x * DVec2::new(phi.cos(), phi.sin());
    }
    let phi = 2.0 * quarter - quarter * (a.x / a.y);
    a.y * DVec2::new(phi.cos(), phi.sin())
}

impl Reference<'_> {
    /// Twin of `light_uv` (strata.wgsl).
    fn light_uv(&self, light: &Light, li: u32, k: u32, counters: &Counters) -> DVec2 {
        let (n_x, n_y) = light.strata;
        let (sx, sy) = self.prep.strata();
        let key = hash_u32(counters.pixel_key ^ 0x85eb_ca6bu32.wrapping_mul(li + 1));
        let n_samples = self.prep.settings.samples;
        let j = if n_samples > 1 { permute(counters.sample_ix, n_samples, key) } else { 0 };
        let h = hash_u32(key ^ (j * (n_x * n_y) + k));
        let cell = DVec2::new(((j % sx) * n_x + k % n_x) as f64, ((j / sx) * n_y + k / n_x) as f64);
        let n = DVec2::new((sx * n_x) as f64, (sy * n_y) as f64);
        (cell + DVec2::new(unit_float(h), unit_float(hash_u32(h)))) / n
    }

    /// Twin of `area_point` (strata.wgsl).
    pub(super) fn area_point(&self, light: &Light, li: u32, k: u32, p: DVec3, counters: &Counters) -> DVec3 {
        let uv = self.light_uv(light, li, k, counters);
        let (center, r) = match light.kind {
            LightKind::Rectangle { corner, edge1, edge2 } => {
                let q = corner + uv.x * edge1 + uv.y * edge2;
                let err = corner.abs() + (uv.x * edge1).abs() + (uv.y * edge2).abs();
                let n = edge1.cross(edge2).normalize();
                return offset_ray(q, if (p - q).dot(n) >= 0.0 { n } else { -n }, err, self.offset_err);
            }
            LightKind::Sphere { center, radius } => (center, radius),
            LightKind::Point(p) | LightKind::Directional(p) => return p,
        };
        let to_c = center - p;
        let d2 = to_c.dot(to_c);
        if d2 <= r * r {
            let z = 1.0 - 2.0 * uv.x;
            let phi = 2.0 * std::f64::consts::PI * uv.y;
            let s = (1.0 - z * z).max(0.0).sqrt();
            return center + r * DVec3::new(s * phi.cos(), s * phi.sin(), z);
        }
        let d = d2.sqrt();
        let w = to_c / d;
        let sign = if w.z >= 0.0 { 1.0 } else { -1.0 };
        let a = -1.0 / (sign + w.z);
        let b = w.x * w.y * a;
        let e1 = DVec3::new(1.0 + sign * w.x * w.x * a, sign * b, -sign * w.x);
        let e2 = DVec3::new(b, sign + w.y * w.y * a, -w.y);
        let disc = concentric_disc(uv);
        let rho = r * ((d2 - r * r) / d2).sqrt();
        center - (r * (r / d)) * w + rho * (disc.x * e1 + disc.y * e2)
    }
}

#[cfg(test)]
mod tests {
    use super::permute;

    #[test]
    fn permute_is_a_bijection_for_every_count_and_key() {
        for n in [1, 2, 3, 7, 16, 17, 64, 100, 256, 1000] {
            for key in [0, 1, 0x9e37_79b9, u32::MAX] {
                let mut seen = vec![false; n as usize];
                for s in 0..n {
                    let j = permute(s, n, key);
                    assert!(!seen[j as usize], "n {n} key {key:#x}: {j} twice");
                    seen[j as usize] = true;
                }
            }
        }
    }
}
