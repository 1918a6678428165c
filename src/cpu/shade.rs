//! Twins of shaders/shade.wgsl: surface data at a hit, texture lookup, Phong, Fresnel and spawned-ray offsets.

use super::common::{hit_instance, ray_leaving, Counters, Hit, Ray, INF, NO_INSTANCE, NO_PRIM};
use super::intersect::{find_tri, to_frame};
use super::Reference;
use crate::encode::{MAX_ANISO, MAX_SHADOW_INTERFACES};
use crate::prepare::instances::PlacedInstance;
use crate::prepare::{Cuboid, Cylinder};
use crate::scene::{LightKind, MaterialKind, TextureLevel};
use glam::{DQuat, DVec2, DVec3};

/// Mirror of the WGSL struct `Surface` (shade.wgsl).
pub(super) struct Surface {
    pub p: DVec3,
    pub n: DVec3,
    pub ns: DVec3,
    pub prim_ix: u32,
    /// The hit's instance (the WGSL passes the hit itself on to `shade_phong`).
    pub instance_ix: u32,
    pub material_ix: usize,
    pub local: DVec2,
    pub edge1: DVec3,
    pub edge2: DVec3,
    pub err: DVec3,
}

/// Twin of `place_point` (shade.wgsl).
fn place_point(inst: &PlacedInstance, p: DVec3) -> DVec3 {
    inst.to_world.transform_point3(p)
}

/// Twin of `place_normal` (shade.wgsl).
fn place_normal(inst: &PlacedInstance, n: DVec3) -> DVec3 {
    let w = inst.to_object.matrix3.transpose() * n;
    if w.dot(w) > 0.0 {
        w.normalize()
    } else {
        w
    }
}

/// Twin of `instance_err` (shade.wgsl).
fn instance_err(inst: &PlacedInstance, v: &[DVec3; 3], local: DVec2) -> DVec3 {
    let b = DVec3::new(1.0 - local.x - local.y, local.x, local.y).abs();
    let m = inst.to_world.matrix3.transpose();
    let t = inst.to_world.translation.abs();
    DVec3::from_array(std::array::from_fn(|r| {
        let row = m.col(r).abs();
        b.dot(DVec3::new(row.dot(v[0].abs()), row.dot(v[1].abs()), row.dot(v[2].abs())) + t[r])
    }))
}

/// Mirror of the WGSL struct `Footprint` (shade.wgsl).
struct Footprint {
    across: DVec3,
    along: DVec3,
}

/// Mirror of the WGSL struct `TexCoord` (shade.wgsl).
struct TexCoord {
    uv: DVec2,
    across: DVec2,
    along: DVec2,
    clamp_v: bool,
}

/// Twin of `cone_footprint` (shade.wgsl).
fn cone_footprint(dir: DVec3, n: DVec3, width: f64) -> Footprint {
    let mut across = dir.cross(n);
    if across.dot(across) < 1e-12 {
        across = n.cross(if n.x.abs() > 0.5 { DVec3::Y } else { DVec3::X });
    }
    across = across.normalize();
    let along = n.cross(across);
    Footprint { across: width * across, along: (width / dir.dot(n).abs().max(1e-6)) * along }
}

/// Twin of `clamp_period` (shade.wgsl).
fn clamp_period(a: DVec2) -> DVec2 {
    // The GPU's f32 bound, each component on its own (max() would pass over a NaN).
    if a.x.is_nan() || a.y.is_nan() || a.x.abs() > 3.0e38 || a.y.abs() > 3.0e38 {
        return DVec2::splat(std::f64::consts::FRAC_1_SQRT_2);
    }
    let m = a.x.abs().max(a.y.abs());
    let b = if m > 1.0 { a / m } else { a };
    let l = b.length();
    if l > 1.0 {
        b / l
    } else {
        b
    }
}

/// Twin of `offset_ray` (shade.wgsl): `k` is the GPU's `OFFSET_ERR` for the twin, so both
/// renderers move spawned rays by the same distance and their difference is arithmetic precision
/// alone; `OFFSET_ERR_F64` gives offsets sized for f64's own rounding instead.
pub(super) fn offset_ray(p: DVec3, n: DVec3, err: DVec3, k: f64) -> DVec3 {
    p + (k * n.abs().dot(err)) * n
}

/// Twin of `flat_surface` (shade.wgsl): the surface of `hit` at its position in the frame.
fn flat_surface(hit: &Hit, origin: DVec3, normal: DVec3, axes: [DVec3; 2], material_ix: usize) -> Surface {
    let [u_axis, v_axis] = axes;
    let local = hit.local;
    Surface {
        p: origin + local.x * u_axis + local.y * v_axis,
        n: normal,
        ns: normal,
        prim_ix: hit.prim_ix,
        instance_ix: hit.instance_ix,
        material_ix,
        local,
        edge1: DVec3::ZERO,
        edge2: DVec3::ZERO,
        err: origin.abs() + (local.x * u_axis).abs() + (local.y * v_axis).abs(),
    }
}

/// Twin of `box_surface` (shade.wgsl).
fn box_surface(hit: &Hit, b: &Cuboid, ray: &Ray) -> Surface {
    let face = hit.local.x as usize;
    let (k, outward) = (face / 2, face % 2 == 0);
    let [x, y, z] = b.axes;
    let o = to_frame(ray.origin - b.origin, x, y, z);
    let d = to_frame(ray.dir, x, y, z);
    let mut q = (o + hit.t * d).clamp(b.lo, b.hi);
    q[k] = if outward { b.hi[k] } else { b.lo[k] };
    let n = if outward { b.axes[k] } else { -b.axes[k] };
    Surface {
        p: b.origin + q.x * x + q.y * y + q.z * z,
        n,
        ns: n,
        prim_ix: hit.prim_ix,
        instance_ix: hit.instance_ix,
        material_ix: b.material_ix,
        local: hit.local,
        edge1: DVec3::ZERO,
        edge2: DVec3::ZERO,
        err: b.origin.abs() + (q.x * x).abs() + (q.y * y).abs() + (q.z * z).abs(),
    }
}

/// Twin of `cylinder_surface` (shade.wgsl).
fn cylinder_surface(hit: &Hit, c: &Cylinder, ray: &Ray) -> Surface {
    let face = hit.local.x as usize;
    let o = to_frame(ray.origin - c.origin, c.x_axis, c.axis, c.z_axis);
    let d = to_frame(ray.dir, c.x_axis, c.axis, c.z_axis);
    let q = o + hit.t * d;
    let xz = DVec2::new(q.x, q.z);
    let r_hit = xz.length();
    let (p, n, err) = if face == 0 {
        let radial = if r_hit > 0.0 { xz / r_hit } else { DVec2::X };
        let n = (radial.x * c.x_axis + radial.y * c.z_axis).normalize();
        let y = q.y.clamp(c.lo, c.hi);
        (c.origin + c.radius * n + y * c.axis, n, c.origin.abs() + c.radius * n.abs() + (y * c.axis).abs())
    } else {
        let y = if face == 2 { c.hi } else { c.lo };
        let xz = xz * (c.radius / r_hit).min(1.0);
        let p = c.origin + xz.x * c.x_axis + y * c.axis + xz.y * c.z_axis;
        let err = c.origin.abs() + (xz.x * c.x_axis).abs() + (y * c.axis).abs() + (xz.y * c.z_axis).abs();
        (p, if face == 2 { c.axis } else { -c.axis }, err)
    };
    Surface {
        p,
        n,
        ns: n,
        prim_ix: hit.prim_ix,
        instance_ix: hit.instance_ix,
        material_ix: c.material_ix,
        local: hit.local,
        edge1: DVec3::ZERO,
        edge2: DVec3::ZERO,
        err,
    }
}

/// Twin of `box_uv` (shade.wgsl).
fn box_uv(b: &Cuboid, surf: &Surface, fp: &Footprint) -> TexCoord {
    let [x, y, z] = b.axes;
    let q = to_frame(surf.p - b.origin, x, y, z);
    let face = surf.local.x as usize;
    let k = face / 2;
    let ua = if k == 0 { 2 } else { 0 };
    let va = if k == 1 { 2 } else { 1 };
    let u_plus = (k == 2) == (face % 2 == 0);
    let u = if u_plus { b.uv_lo[ua] + b.uv_mul[ua] * q[ua] } else { b.uv_hi[ua] - b.uv_mul[ua] * q[ua] };
    let v = b.uv_lo[va] + b.uv_mul[va] * q[va];
    let mu = if u_plus { 1.0 } else { -1.0 } * b.uv_mul[ua];
    let mv = b.uv_mul[va];
    let project = |a: DVec3| {
        let f = to_frame(a, x, y, z);
        DVec2::new(mu * f[ua], mv * f[va])
    };
    TexCoord { uv: DVec2::new(u, v), across: project(fp.across), along: project(fp.along), clamp_v: false }
}

/// Twin of `cylinder_uv` (shade.wgsl).
fn cylinder_uv(c: &Cylinder, surf: &Surface, fp: &Footprint) -> TexCoord {
    use std::f64::consts::PI;
    let q = to_frame(surf.p - c.origin, c.x_axis, c.axis, c.z_axis);
    let fa = to_frame(fp.across, c.x_axis, c.axis, c.z_axis);
    let fb = to_frame(fp.along, c.x_axis, c.axis, c.z_axis);
    let inv_len = 1.0 / (c.hi - c.lo);
    if surf.local.x == 0.0 {
        let uv = DVec2::new(0.5 + (-q.x).atan2(-q.z) / (2.0 * PI), c.v_origin + q.y * inv_len);
        let grad_u = DVec2::new(q.z, -q.x) / (2.0 * PI * c.radius * c.radius);
        let project = |f: DVec3| DVec2::new(grad_u.dot(DVec2::new(f.x, f.z)), f.y * inv_len);
        return TexCoord { uv, across: project(fa), along: project(fb), clamp_v: true };
    }
    let sign = if surf.local.x == 2.0 { 1.0 } else { -1.0 };
    let m = 0.5 / c.radius;
    let to_uv = |f: DVec3| DVec2::new(sign * m * c.cap_u.dot(DVec2::new(f.x, f.z)), m * c.cap_v.dot(DVec2::new(f.x, f.z)));
    TexCoord { uv: DVec2::splat(0.5) + to_uv(q), across: to_uv(fa), along: to_uv(fb), clamp_v: false }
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

/// Twin of `crossing` (shade.wgsl): (Fresnel reflectance, cos of the transmission angle), or
/// (1, 0) under total internal reflection.
pub(super) fn crossing(c: f64, eta: f64) -> (f64, f64) {
    let eta2 = eta * eta;
    let cos2_t = (1.0 - eta2) + eta2 * (c * c);
    if cos2_t <= 0.0 {
        return (1.0, 0.0);
    }
    let cos_t = cos2_t.sqrt();
    (fresnel(c, cos_t, eta), cos_t)
}

/// Twin of `fresnel` (shade.wgsl).
fn fresnel(cos_i: f64, cos_t: f64, eta: f64) -> f64 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

impl Reference<'_> {
    /// Twin of `surface_at` (shade.wgsl).
    pub(super) fn surface_at(&self, ray: &Ray, hit: &Hit) -> Surface {
        if hit.prim_ix < self.end_sphere_ix() {
            let s = &self.prep.spheres[(hit.prim_ix - self.first_sphere_ix()) as usize];
            let n = (ray.origin + hit.t * ray.dir - s.center).normalize();
            return Surface {
                p: s.center + s.radius * n,
                n,
                ns: n,
                prim_ix: hit.prim_ix,
                instance_ix: hit.instance_ix,
                material_ix: s.material_ix,
                local: hit.local,
                edge1: DVec3::ZERO,
                edge2: DVec3::ZERO,
                err: s.center.abs() + s.radius * n.abs(),
            };
        }
        if hit.prim_ix < self.end_polygon_ix() {
            let poly = &self.prep.polygons[(hit.prim_ix - self.first_polygon_ix()) as usize];
            return flat_surface(hit, poly.frame.origin, poly.normal, [poly.u_axis, poly.v_axis], poly.material_ix);
        }
        if hit.prim_ix < self.end_disc_ix() {
            let disc = &self.prep.discs[(hit.prim_ix - self.first_disc_ix()) as usize];
            return flat_surface(hit, disc.origin, disc.normal, [disc.u_axis, disc.v_axis], disc.material_ix);
        }
        if hit.prim_ix < self.end_box_ix() {
            return box_surface(hit, &self.prep.boxes[(hit.prim_ix - self.first_box_ix()) as usize], ray);
        }
        if hit.prim_ix < self.end_cylinder_ix() {
            return cylinder_surface(hit, &self.prep.cylinders[(hit.prim_ix - self.first_cylinder_ix()) as usize], ray);
        }
        if hit.prim_ix >= self.first_plane_ix() {
            let plane = &self.prep.planes[(hit.prim_ix - self.first_plane_ix()) as usize];
            return flat_surface(hit, plane.origin, plane.normal, [plane.u_axis, plane.v_axis], plane.material_ix);
        }
        let tri_ix = (hit.prim_ix - self.first_triangle_ix()) as usize;
        let mut v = self.prep.triangles[tri_ix];
        let t = self.prep.scene.triangle(tri_ix);
        let (mut normals, mut material_ix) = (t.n, t.material_ix);
        let mut winding = (v[1] - v[0]).cross(v[2] - v[0]);
        let mut placed_err = DVec3::ZERO;
        if hit.instance_ix != NO_INSTANCE {
            let inst = &self.prep.instances[hit.instance_ix as usize];
            placed_err = instance_err(inst, &v, hit.local);
            winding = place_normal(inst, winding);
            v = v.map(|p| place_point(inst, p));
            normals = normals.map(|n| place_normal(inst, n));
            material_ix = inst.material_ix.unwrap_or(material_ix);
        }
        let [v0, v1, v2] = v;
        let b0 = 1.0 - hit.local.x - hit.local.y;
        let (edge1, edge2) = (v1 - v0, v2 - v0);
        let n = winding.normalize();
        let ns = b0 * normals[0] + hit.local.x * normals[1] + hit.local.y * normals[2];
        Surface {
            p: b0 * v0 + hit.local.x * v1 + hit.local.y * v2,
            n,
            ns: if ns.dot(ns) > 0.0 { ns.normalize() } else { n },
            prim_ix: hit.prim_ix,
            instance_ix: hit.instance_ix,
            material_ix,
            local: hit.local,
            edge1,
            edge2,
            err: (b0 * v0).abs() + (hit.local.x * v1).abs() + (hit.local.y * v2).abs() + placed_err,
        }
    }

    /// Twin of `surface_uv` (shade.wgsl).
    fn surface_uv(&self, surf: &Surface, fp: &Footprint) -> TexCoord {
        use std::f64::consts::PI;
        if surf.prim_ix < self.end_sphere_ix() {
            let sphere = &self.prep.spheres[(surf.prim_ix - self.first_sphere_ix()) as usize];
            let d = quat_rotate(sphere.frame, surf.n);
            let sin_polar = d.x.hypot(d.z);
            let uv = DVec2::new(0.5 + (-d.x).atan2(-d.z) / (2.0 * PI), 1.0 - sin_polar.atan2(d.y) / PI);
            let s = sin_polar.max(1e-6);
            let grad_u = DVec3::new(d.z, 0.0, -d.x) / (2.0 * PI * sphere.radius * s * s);
            let grad_v = DVec3::new(d.x * d.y / s, -s, d.z * d.y / s) / (-PI * sphere.radius);
            let across = quat_rotate(sphere.frame, fp.across);
            let along = quat_rotate(sphere.frame, fp.along);
            let project = |a: DVec3| DVec2::new(grad_u.dot(a), grad_v.dot(a));
            return TexCoord { uv, across: project(across), along: project(along), clamp_v: true };
        }
        if surf.prim_ix >= self.first_plane_ix() {
            let plane = &self.prep.planes[(surf.prim_ix - self.first_plane_ix()) as usize];
            let in_frame = |a: DVec3| plane.uv_scale * DVec2::new(a.dot(plane.u_axis), a.dot(plane.v_axis));
            let uv = plane.uv_scale * surf.local + plane.uv_offset;
            return TexCoord { uv, across: in_frame(fp.across), along: in_frame(fp.along), clamp_v: false };
        }
        if surf.prim_ix >= self.first_triangle_ix() {
            let t = self.prep.scene.triangle((surf.prim_ix - self.first_triangle_ix()) as usize);
            let uv = (1.0 - surf.local.x - surf.local.y) * t.uv[0] + surf.local.x * t.uv[1] + surf.local.y * t.uv[2];
            let inv_area2 = 1.0 / surf.n.dot(surf.edge1.cross(surf.edge2));
            let dual1 = surf.edge2.cross(surf.n) * inv_area2;
            let dual2 = surf.n.cross(surf.edge1) * inv_area2;
            let (duv1, duv2) = (t.uv[1] - t.uv[0], t.uv[2] - t.uv[0]);
            let project = |a: DVec3| a.dot(dual1) * duv1 + a.dot(dual2) * duv2;
            return TexCoord { uv, across: project(fp.across), along: project(fp.along), clamp_v: false };
        }
        if surf.prim_ix >= self.first_cylinder_ix() {
            return cylinder_uv(&self.prep.cylinders[(surf.prim_ix - self.first_cylinder_ix()) as usize], surf, fp);
        }
        if surf.prim_ix >= self.first_box_ix() {
            return box_uv(&self.prep.boxes[(surf.prim_ix - self.first_box_ix()) as usize], surf, fp);
        }
        if surf.prim_ix >= self.first_disc_ix() {
            let disc = &self.prep.discs[(surf.prim_ix - self.first_disc_ix()) as usize];
            let in_frame = |a: DVec3| disc.uv_mul * DVec2::new(a.dot(disc.u_axis), a.dot(disc.v_axis));
            let uv = disc.uv_offset + disc.uv_mul * (surf.local - disc.center);
            return TexCoord { uv, across: in_frame(fp.across), along: in_frame(fp.along), clamp_v: false };
        }
        let poly = &self.prep.polygons[(surf.prim_ix - self.first_polygon_ix()) as usize];
        let tri = if poly.frame.affine_uv { 0 } else { find_tri(poly, surf.local).unwrap_or(0) };
        let l = &poly.frame.tri_lines[tri];
        let b0 = (l[0][0] * surf.local.x + l[0][1] * surf.local.y + l[0][2]) * l[0][3];
        let b1 = (l[1][0] * surf.local.x + l[1][1] * surf.local.y + l[1][2]) * l[1][3];
        let b2 = 1.0 - b0 - b1;
        let uv = &poly.uvs[tri];
        let g0 = DVec2::new(l[0][0], l[0][1]) * l[0][3];
        let g1 = DVec2::new(l[1][0], l[1][1]) * l[1][3];
        let (duv0, duv1) = (uv[0] - uv[2], uv[1] - uv[2]);
        let project = |a: DVec3| {
            let local = DVec2::new(a.dot(poly.u_axis), a.dot(poly.v_axis));
            g0.dot(local) * duv0 + g1.dot(local) * duv1
        };
        TexCoord {
            uv: b0 * uv[0] + b1 * uv[1] + b2 * uv[2],
            across: project(fp.across),
            along: project(fp.along),
            clamp_v: false,
        }
    }

    /// Twin of `sample_level` (shade.wgsl).
    fn sample_level(level: &TextureLevel, uv: DVec2, clamp_v: bool) -> DVec3 {
        let size = DVec2::new(level.width as f64, level.height as f64);
        let down = DVec2::new(uv.x, -uv.y);
        let mut st = (down - down.floor()) * size - 0.5;
        if clamp_v {
            st.y = ((1.0 - uv.y) * size.y - 0.5).clamp(0.0, size.y - 1.0);
        }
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
        let iy1 = match (iy0 + 1 >= h_i, clamp_v) {
            (false, _) => iy0 + 1,
            (true, false) => 0,
            (true, true) => iy0,
        };
        let texel = |x: i64, y: i64| texel(level, x, y);
        let top = texel(ix0, iy0).lerp(texel(ix1, iy0), w.x);
        let bottom = texel(ix0, iy1).lerp(texel(ix1, iy1), w.x);
        top.lerp(bottom, w.y)
    }

    /// Twin of `sample_texture` (shade.wgsl).
    fn sample_texture(&self, texture_ix: usize, tc: &TexCoord) -> DVec3 {
        let levels = &self.prep.scene.textures[texture_ix].levels;
        let size = DVec2::new(levels[0].width as f64, levels[0].height as f64);
        let across = clamp_period(tc.across);
        let along = clamp_period(tc.along);
        let l_across = (across * size).length();
        let l_along = (along * size).length();
        let major = if l_along > l_across { along } else { across };
        let l_major = l_across.max(l_along);
        let w = l_across.min(l_along).max(l_major / MAX_ANISO as f64).max(1.0);
        let n = ((l_major / w + 0.5).floor() as u32).clamp(1, MAX_ANISO);
        let lod = w.log2().clamp(0.0, (levels.len() - 1) as f64);
        let level = lod as usize;
        let frac = lod - level as f64;
        let mut c = DVec3::ZERO;
        for i in 0..n {
            let uv = tc.uv + ((i as f64 + 0.5) / n as f64 - 0.5) * major;
            let mut tap = Self::sample_level(&levels[level], uv, tc.clamp_v);
            if frac > 0.0 {
                tap = tap.lerp(Self::sample_level(&levels[level + 1], uv, tc.clamp_v), frac);
            }
            c += tap;
        }
        c / n as f64
    }

    /// Twin of `material_color` (shade.wgsl).
    /// Twin of `environment` (shade.wgsl); only called where the scene has one.
    pub(super) fn environment(&self, dir: DVec3, spread: f64) -> DVec3 {
        let Some(env) = &self.prep.scene.environment else { return self.prep.settings.background };
        let (s, c) = env.turn_radians().sin_cos();
        let d = DVec3::new(c * dir.x - s * dir.z, dir.y, s * dir.x + c * dir.z);
        let horiz = DVec2::new(d.x, d.z).length();
        let tau = 2.0 * std::f64::consts::PI;
        let uv = DVec2::new(0.5 + d.x.atan2(-d.z) / tau, 0.5 + d.y.atan2(horiz) / std::f64::consts::PI);
        let w = spread.abs();
        let tc = TexCoord {
            uv,
            across: DVec2::new(w / (tau * horiz.max(1e-6)), 0.0),
            along: DVec2::new(0.0, w / std::f64::consts::PI),
            clamp_v: true,
        };
        env.intensity * self.sample_texture(env.texture_ix, &tc)
    }

    fn material_color(&self, surf: &Surface, dir: DVec3, width: f64) -> DVec3 {
        let mat = &self.prep.scene.materials[surf.material_ix];
        match mat.texture_ix {
            Some(t) if mat.kind == MaterialKind::Phong => {
                let tc = self.surface_uv(surf, &cone_footprint(dir, surf.n, width.abs()));
                mat.color * self.sample_texture(t, &tc)
            }
            _ => mat.color,
        }
    }

    /// Twin of `surface_curvature` (shade.wgsl).
    pub(super) fn surface_curvature(&self, surf: &Surface, front: bool) -> f64 {
        if surf.prim_ix < self.end_sphere_ix() {
            let k = 1.0 / self.prep.spheres[(surf.prim_ix - self.first_sphere_ix()) as usize].radius;
            return if front { k } else { -k };
        }
        if (self.first_cylinder_ix()..self.end_cylinder_ix()).contains(&surf.prim_ix) && surf.local.x == 0.0 {
            let k = 0.5 / self.prep.cylinders[(surf.prim_ix - self.first_cylinder_ix()) as usize].radius;
            return if front { k } else { -k };
        }
        0.0
    }

    /// Twin of `shadow_transmittance` (shade.wgsl).
    pub(super) fn shadow_transmittance(&self, ray: &Ray, t_max: f64) -> DVec3 {
        let mut seen = DVec3::ONE;
        let mut r = *ray;
        let mut left = t_max;
        for i in 0..=MAX_SHADOW_INTERFACES {
            let hit = self.closest_hit(&r);
            if hit.prim_ix == NO_PRIM || hit.t >= left {
                return seen;
            }
            let surf = self.surface_at(&r, &hit);
            let mat = &self.prep.scene.materials[surf.material_ix];
            if mat.kind != MaterialKind::Glass || i == MAX_SHADOW_INTERFACES {
                return DVec3::ZERO;
            }
            let front = r.dir.dot(surf.n) < 0.0;
            let ng_f = if front { surf.n } else { -surf.n };
            let c = r.dir.dot(surf.ns).abs();
            let eta = if front { 1.0 / mat.ior } else { mat.ior };
            // Total internal reflection: F = 1, nothing passes.
            let (f, _) = crossing(c, eta);
            seen *= (1.0 - f) * if front { mat.color } else { DVec3::ONE };
            r = ray_leaving(offset_ray(surf.p, -ng_f, surf.err, self.offset_err), r.dir, hit.prim_ix, hit_instance(&hit), front);
            left -= hit.t;
        }
        DVec3::ZERO
    }

    /// Twin of `shade_phong` (shade.wgsl).
    pub(super) fn shade_phong(
        &self,
        surf: &Surface,
        n_f: DVec3,
        ng_f: DVec3,
        view: DVec3,
        cone_width: f64,
        counters: &mut Counters,
    ) -> DVec3 {
        let mat = &self.prep.scene.materials[surf.material_ix];
        let base = self.material_color(surf, -view, cone_width);
        let mut c = mat.ka * base * self.prep.settings.ambient;
        let shadow_origin = offset_ray(surf.p, ng_f, surf.err, self.offset_err);
        for (li, light) in self.prep.lights.iter().enumerate() {
            // An area light: n_x × n_y points of it, each a point light of its share.
            let (n_x, n_y) = light.strata;
            let share = light.radiance / f64::from(n_x * n_y);
            for k in 0..n_x * n_y {
                let (l, dist) = match light.kind {
                    LightKind::Directional(towards) => (towards, INF),
                    _ => {
                        // Moved off the light's surface, from the moved shadow origin.
                        let (light_p, seen_from) = match light.kind {
                            LightKind::Point(p) => (p, surf.p),
                            _ => (self.area_point(light, li as u32, k, surf.p, counters), shadow_origin),
                        };
                        let to_light = light_p - seen_from;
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
                let shadow = ray_leaving(shadow_origin, l, surf.prim_ix, surf.instance_ix, l.dot(surf.n) < 0.0);
                let (seen, blocked) = if self.prep.features.glass_shadows {
                    let seen = self.shadow_transmittance(&shadow, dist);
                    (seen, seen == DVec3::ZERO)
                } else {
                    (DVec3::ONE, self.any_hit(&shadow, dist))
                };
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
                c += (mat.kd * ndl * base + DVec3::splat(spec)) * (share * seen);
            }
        }
        c
    }
}
