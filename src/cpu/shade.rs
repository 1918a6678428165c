//! Twins of shaders/shade.wgsl: surface data at a hit, texture lookup, Phong, Fresnel and spawned-ray offsets.

use super::common::{Counters, Hit, Ray, INF};
use super::intersect::find_tri;
use super::Reference;
use crate::scene::{LightKind, MaterialKind, TextureLevel};
use glam::{DQuat, DVec2, DVec3};

/// Mirror of the WGSL struct `Surface` (shade.wgsl).
pub(super) struct Surface {
    pub p: DVec3,
    pub n: DVec3,
    pub ns: DVec3,
    pub prim_ix: u32,
    pub material_ix: usize,
    pub local: DVec2,
    pub err: DVec3,
}

/// Twin of `offset_ray` (shade.wgsl): `k` is the GPU's `OFFSET_ERR` for the twin, so both
/// renderers move spawned rays by the same distance and their difference is arithmetic precision
/// alone; `OFFSET_ERR_F64` gives offsets sized for f64's own rounding instead.
pub(super) fn offset_ray(p: DVec3, n: DVec3, err: DVec3, k: f64) -> DVec3 {
    p + (k * n.abs().dot(err)) * n
}

/// Twin of `quat_rotate` (shade.wgsl).
fn quat_rotate(q: DQuat, v: DVec3) -> DVec3 {
    let u = DVec3::new(q.x, q.y, q.z);
    let t = 2.0 * u.cross(v);
    v + q.w * t + u.cross(t)
}

/// Twin of `texel` (shade.wgsl), on the decoded f32 texels (the GPU stores halves).
fn texel(level: &TextureLevel, x: i64, y: i64) -> DVec3 {
    DVec3::from_array(level.texels[(y * level.width as i64 + x) as usize].map(f64::from))
}

/// Twin of `fresnel` (shade.wgsl).
pub(super) fn fresnel(cos_i: f64, cos_t: f64, eta: f64) -> f64 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

impl Reference<'_> {
    /// Twin of `surface_at` (shade.wgsl).
    pub(super) fn surface_at(&self, ray: &Ray, hit: &Hit) -> Surface {
        if hit.prim_ix < self.n_spheres() {
            let s = &self.prep.spheres[hit.prim_ix as usize];
            let n = (ray.origin + hit.t * ray.dir - s.center).normalize();
            return Surface {
                p: s.center + s.radius * n,
                n,
                ns: n,
                prim_ix: hit.prim_ix,
                material_ix: s.material_ix,
                local: hit.local,
                err: s.center.abs() + s.radius * n.abs(),
            };
        }
        if hit.prim_ix < self.n_flat() {
            let poly = &self.prep.polygons[(hit.prim_ix - self.n_spheres()) as usize];
            let origin = poly.frame.origin;
            return Surface {
                p: origin + hit.local.x * poly.u_axis + hit.local.y * poly.v_axis,
                n: poly.normal,
                ns: poly.normal,
                prim_ix: hit.prim_ix,
                material_ix: poly.material_ix,
                local: hit.local,
                err: origin.abs() + (hit.local.x * poly.u_axis).abs() + (hit.local.y * poly.v_axis).abs(),
            };
        }
        let tri_ix = (hit.prim_ix - self.n_flat()) as usize;
        let [v0, v1, v2] = self.prep.triangles[tri_ix];
        let t = &self.prep.scene.triangles[tri_ix];
        let b0 = 1.0 - hit.local.x - hit.local.y;
        let n = (v1 - v0).cross(v2 - v0).normalize();
        let ns = b0 * t.n[0] + hit.local.x * t.n[1] + hit.local.y * t.n[2];
        Surface {
            p: b0 * v0 + hit.local.x * v1 + hit.local.y * v2,
            n,
            ns: if ns.dot(ns) > 0.0 { ns.normalize() } else { n },
            prim_ix: hit.prim_ix,
            material_ix: t.material_ix,
            local: hit.local,
            err: (b0 * v0).abs() + (hit.local.x * v1).abs() + (hit.local.y * v2).abs(),
        }
    }

    /// Twin of `surface_uv` (shade.wgsl).
    fn surface_uv(&self, surf: &Surface) -> DVec3 {
        use std::f64::consts::PI;
        if surf.prim_ix < self.n_spheres() {
            let s = &self.prep.spheres[surf.prim_ix as usize];
            let d = quat_rotate(s.frame, surf.n);
            let sin_polar = d.x.hypot(d.z);
            let uv = DVec2::new(0.5 + (-d.x).atan2(-d.z) / (2.0 * PI), 1.0 - sin_polar.atan2(d.y) / PI);
            let scale = 1.0 / (PI * s.radius * (2.0 * sin_polar.max(1e-6)).sqrt());
            return uv.extend(scale);
        }
        if surf.prim_ix >= self.n_flat() {
            let tri_ix = (surf.prim_ix - self.n_flat()) as usize;
            let t = &self.prep.scene.triangles[tri_ix];
            let uv = (1.0 - surf.local.x - surf.local.y) * t.uv[0] + surf.local.x * t.uv[1] + surf.local.y * t.uv[2];
            return uv.extend(self.prep.triangle_uv_scales[tri_ix]);
        }
        let poly = &self.prep.polygons[(surf.prim_ix - self.n_spheres()) as usize];
        let tri = if poly.frame.affine_uv { 0 } else { find_tri(poly, surf.local).unwrap_or(0) };
        let l = &poly.frame.tri_lines[tri];
        let b0 = (l[0][0] * surf.local.x + l[0][1] * surf.local.y + l[0][2]) * l[0][3];
        let b1 = (l[1][0] * surf.local.x + l[1][1] * surf.local.y + l[1][2]) * l[1][3];
        let b2 = 1.0 - b0 - b1;
        let uv = &poly.uvs[tri];
        (b0 * uv[0] + b1 * uv[1] + b2 * uv[2]).extend(poly.uv_scales[tri])
    }

    /// Twin of `sample_level` (shade.wgsl).
    fn sample_level(level: &TextureLevel, uv: DVec2) -> DVec3 {
        let size = DVec2::new(level.width as f64, level.height as f64);
        let down = DVec2::new(uv.x, -uv.y);
        let st = (down - down.floor()) * size - 0.5;
        let st0 = st.floor();
        let w = st - st0;
        let (w_i, h_i) = (level.width as i64, level.height as i64);
        let mut ix0 = st0.x as i64;
        let mut iy0 = st0.y as i64;
        if ix0 < 0 {
            ix0 += w_i;
        }
        if iy0 < 0 {
            iy0 += h_i;
        }
        ix0 = ix0.min(w_i - 1);
        iy0 = iy0.min(h_i - 1);
        let ix1 = if ix0 + 1 >= w_i { 0 } else { ix0 + 1 };
        let iy1 = if iy0 + 1 >= h_i { 0 } else { iy0 + 1 };
        let texel = |x: i64, y: i64| texel(level, x, y);
        let top = texel(ix0, iy0).lerp(texel(ix1, iy0), w.x);
        let bottom = texel(ix0, iy1).lerp(texel(ix1, iy1), w.x);
        top.lerp(bottom, w.y)
    }

    /// Twin of `sample_texture` (shade.wgsl).
    fn sample_texture(&self, texture_ix: usize, uv: DVec2, width: f64) -> DVec3 {
        let levels = &self.prep.scene.textures[texture_ix].levels;
        let texels_across = width * (levels[0].width as f64 * levels[0].height as f64).sqrt();
        let lod = texels_across.max(1.0).log2().clamp(0.0, (levels.len() - 1) as f64);
        let level = lod as usize;
        let frac = lod - level as f64;
        let c = Self::sample_level(&levels[level], uv);
        if frac > 0.0 {
            return c.lerp(Self::sample_level(&levels[level + 1], uv), frac);
        }
        c
    }

    /// Twin of `material_color` (shade.wgsl).
    fn material_color(&self, surf: &Surface, footprint: f64) -> DVec3 {
        let mat = &self.prep.scene.materials[surf.material_ix];
        match mat.texture_ix {
            Some(t) if mat.kind == MaterialKind::Phong => {
                let uv = self.surface_uv(surf);
                mat.color * self.sample_texture(t, uv.truncate(), footprint * uv.z)
            }
            _ => mat.color,
        }
    }

    /// Twin of `surface_curvature` (shade.wgsl).
    pub(super) fn surface_curvature(&self, surf: &Surface, front: bool) -> f64 {
        if surf.prim_ix < self.n_spheres() {
            let k = 1.0 / self.prep.spheres[surf.prim_ix as usize].radius;
            return if front { k } else { -k };
        }
        0.0
    }

    /// Twin of `shade_phong` (shade.wgsl).
    pub(super) fn shade_phong(
        &self,
        surf: &Surface,
        n_f: DVec3,
        ng_f: DVec3,
        view: DVec3,
        footprint: f64,
        counters: &mut Counters,
    ) -> DVec3 {
        let mat = &self.prep.scene.materials[surf.material_ix];
        let base = self.material_color(surf, footprint);
        let mut c = mat.ka * base * self.prep.settings.ambient;
        let shadow_origin = offset_ray(surf.p, ng_f, surf.err, self.offset_err);
        for light in &self.prep.lights {
            let (l, dist) = match light.kind {
                LightKind::Directional(towards) => (towards, INF),
                LightKind::Point(position) => {
                    let to_light = position - surf.p;
                    let dist2 = to_light.dot(to_light);
                    if dist2 <= 0.0 {
                        continue;
                    }
                    let dist = dist2.sqrt();
                    (to_light / dist, dist)
                }
            };
            let ndl = n_f.dot(l);
            if ndl <= 0.0 {
                continue;
            }
            counters.n_rays += 1;
            let shadow = Ray { origin: shadow_origin, dir: l, origin_prim_ix: surf.prim_ix, inward: l.dot(surf.n) < 0.0 };
            let blocked = self.any_hit(&shadow, dist);
            if counters.aov_primary {
                counters.aov_lit += 1;
                counters.aov_visible += u32::from(!blocked);
            }
            if blocked {
                continue;
            }
            let r = 2.0 * ndl * n_f - l;
            let rv = r.dot(view);
            let spec = if rv > 0.0 { mat.ks * rv.powf(mat.shininess) } else { 0.0 };
            c += (mat.kd * ndl * base + DVec3::splat(spec)) * light.radiance;
        }
        c
    }
}
