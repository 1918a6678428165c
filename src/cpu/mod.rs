//! The f64 CPU reference: the kernel of shaders/*.wgsl in double precision, function by function
//! (each names its WGSL twin), with the same sample positions, ray-tree order, depth cap, cut-off
//! and shading. It is the oracle of the tests, and `gpurt render --cpu` needs no GPU at all.

use crate::encode::bvh::{self, Bvh};
use crate::encode::{pixel_basis, polygon_frame, prim_bounds, PolygonFrame, BVH_THRESHOLD, STACK_SIZE};
use crate::gpu::RenderStats;
use crate::image_io::Image;
use crate::scene::{LightKind, MaterialKind, Scene};
use glam::{DQuat, DVec2, DVec3};
use std::time::{Duration, Instant};

const INF: f64 = f64::INFINITY;
const NO_PRIM: u32 = u32::MAX;

/// Twin of `Ray` (common.wgsl).
#[derive(Clone, Copy, Debug)]
struct Ray {
    origin: DVec3,
    dir: DVec3,
    origin_prim_ix: u32,
    inward: bool,
}

/// Twin of `Hit` (common.wgsl).
#[derive(Clone, Copy, Debug)]
struct Hit {
    t: f64,
    prim_ix: u32,
    local: DVec2,
}

/// Twin of `PendingRay` (trace.wgsl).
#[derive(Clone, Copy, Debug)]
struct PendingRay {
    ray: Ray,
    weight: DVec3,
    depth: u32,
}

/// The walk's state: twin of trace.wgsl's private `radiance`, `next`/`has_next` and stack.
struct Tree {
    radiance: DVec3,
    next: Option<PendingRay>,
    stack: Vec<PendingRay>,
}

/// Twin of `Surface` (shade.wgsl).
struct Surface {
    p: DVec3,
    n: DVec3,
    ns: DVec3,
    prim_ix: u32,
    material_ix: usize,
    local: DVec2,
    err: DVec3,
}

struct Sphere {
    center: DVec3,
    radius: f64,
    material_ix: usize,
    /// World directions to the texture frame.
    frame: DQuat,
}

struct Polygon {
    origin: DVec3,
    normal: DVec3,
    u_axis: DVec3,
    v_axis: DVec3,
    material_ix: usize,
    frame: PolygonFrame,
    /// Per triangle, the vertices' texture coordinates.
    uvs: Vec<[DVec2; 3]>,
}

/// The scene as the kernel sees it, camera-relative, in f64.
pub struct Reference<'a> {
    scene: &'a Scene,
    spheres: Vec<Sphere>,
    polygons: Vec<Polygon>,
    /// Camera-relative corners of the mesh triangles.
    triangles: Vec<[DVec3; 3]>,
    /// Built as `encode` builds it (same policy, same builder), so both walk the same tree.
    bvh: Option<Bvh>,
    /// Camera-relative point lights, or the unit direction towards a directional light; radiance.
    lights: Vec<(LightKind, DVec3)>,
    basis: [DVec3; 3],
    n_strata: u32,
    offset_err: f64,
}

/// Per-invocation counters and diagnostic values (common.wgsl's private variables).
#[derive(Default, Clone, Copy)]
struct Counters {
    n_rays: u64,
    n_depth_cap: u64,
    n_stack_overflow: u64,
    n_cutoff: u64,
    n_weight_range: u64,
    aov_hit: f64,
    aov_lit: u32,
    aov_visible: u32,
    aov_depth: u32,
    aov_cut: f64,
    aov_primary: bool,
}

/// Twin of `offset_ray` (shade.wgsl): `k` is the GPU's `OFFSET_ERR` for the twin, so both
/// renderers move spawned rays by the same distance and their difference is arithmetic precision
/// alone; `OFFSET_ERR_F64` gives offsets sized for f64's own rounding instead.
fn offset_ray(p: DVec3, n: DVec3, err: DVec3, k: f64) -> DVec3 {
    p + (k * n.abs().dot(err)) * n
}

/// Spawned-ray offsets sized for f64 hit points: 16 roundings of 2^-51, as the GPU's
/// `OFFSET_ERR` (2^-18) is 16 of f32's 2^-22.
pub const OFFSET_ERR_F64: f64 = 1.0 / (1u64 << 47) as f64;

/// Which spawned-ray offsets the reference uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Offsets {
    /// The GPU's distances (the twin: same rays, so differences are arithmetic alone).
    #[default]
    Gpu,
    /// Offsets sized for f64 (an independent check of the GPU's offsets: where they were too
    /// large or too small for a scene, the two images part).
    F64,
}

/// Twin of `quat_rotate` (shade.wgsl).
fn quat_rotate(q: DQuat, v: DVec3) -> DVec3 {
    let u = DVec3::new(q.x, q.y, q.z);
    let t = 2.0 * u.cross(v);
    v + q.w * t + u.cross(t)
}

/// Twin of `hash_u32` (trace.wgsl).
fn hash_u32(x: u32) -> u32 {
    let h = x.wrapping_mul(747796405).wrapping_add(2891336453);
    let h = ((h >> ((h >> 28) + 4)) ^ h).wrapping_mul(277803737);
    (h >> 22) ^ h
}

/// Twin of `unit_float` (trace.wgsl).
fn unit_float(h: u32) -> f64 {
    (h >> 8) as f64 * (1.0 / 16777216.0)
}

fn max3(v: DVec3) -> f64 {
    v.x.max(v.y).max(v.z)
}

impl<'a> Reference<'a> {
    pub fn new(scene: &'a Scene, offsets: Offsets) -> Self {
        let eye = scene.camera.position;
        let spheres = scene
            .spheres
            .iter()
            .map(|s| Sphere { center: s.center - eye, radius: s.radius, material_ix: s.material_ix, frame: s.rotation.inverse() })
            .collect();
        let polygons = scene
            .polygons
            .iter()
            .map(|p| {
                let frame = polygon_frame(p, eye);
                Polygon {
                    origin: frame.origin,
                    normal: p.normal,
                    u_axis: p.u_axis,
                    v_axis: p.v_axis,
                    material_ix: p.material_ix,
                    frame,
                    uvs: p.triangles.iter().map(|t| t.map(|i| p.uvs[i])).collect(),
                }
            })
            .collect();
        let lights = scene
            .lights
            .iter()
            .map(|l| {
                let kind = match l.kind {
                    LightKind::Point(p) => LightKind::Point(p - eye),
                    LightKind::Directional(d) => LightKind::Directional(-d),
                };
                (kind, l.color * l.intensity)
            })
            .collect();
        let n_prims = scene.spheres.len() + scene.polygons.len() + scene.triangles.len();
        let bvh = (!scene.triangles.is_empty() || n_prims > BVH_THRESHOLD).then(|| bvh::build(&prim_bounds(scene)));
        Reference {
            scene,
            spheres,
            polygons,
            triangles: scene.triangles.iter().map(|t| t.v.map(|v| v - eye)).collect(),
            bvh,
            lights,
            basis: pixel_basis(scene),
            offset_err: match offsets {
                Offsets::Gpu => crate::encode::OFFSET_ERR as f64,
                Offsets::F64 => OFFSET_ERR_F64,
            },
            n_strata: (scene.render.samples as f64).sqrt().ceil() as u32,
        }
    }

    fn n_spheres(&self) -> u32 {
        self.spheres.len() as u32
    }

    /// Twin of `intersect_sphere` (intersect.wgsl).
    fn intersect_sphere(&self, sphere_ix: u32, ray: &Ray) -> f64 {
        let s = &self.spheres[sphere_ix as usize];
        let f = ray.origin - s.center;
        let b = -f.dot(ray.dir);
        let perp = f + b * ray.dir;
        let r2 = s.radius * s.radius;
        let disc = r2 - perp.dot(perp);
        if disc < 0.0 {
            return INF;
        }
        let q = b + if b >= 0.0 { 1.0 } else { -1.0 } * disc.sqrt();
        if q == 0.0 {
            return INF;
        }
        let c = f.dot(f) - r2;
        let t0 = c / q;
        let t_near = t0.min(q);
        let t_far = t0.max(q);
        if sphere_ix == ray.origin_prim_ix {
            if !ray.inward || t_far <= 0.0 {
                return INF;
            }
            return t_far;
        }
        if t_near > 0.0 {
            return t_near;
        }
        if t_far > 0.0 {
            return t_far;
        }
        INF
    }

    /// Twin of `intersect_plane` (intersect.wgsl): (t, local x, local y).
    fn intersect_plane(poly: &Polygon, ray: &Ray) -> (f64, DVec2) {
        let denom = ray.dir.dot(poly.normal);
        let rel = ray.origin - poly.origin;
        let t = -rel.dot(poly.normal) / denom;
        let q = rel + t * ray.dir;
        (t, DVec2::new(q.dot(poly.u_axis), q.dot(poly.v_axis)))
    }

    /// Twin of `inside_tri` (intersect.wgsl).
    fn inside_tri(lines: &[[f64; 4]; 3], local: DVec2) -> bool {
        lines.iter().all(|l| l[0] * local.x + l[1] * local.y + l[2] >= 0.0)
    }

    /// Twin of `find_tri` (intersect.wgsl): the index within the polygon.
    fn find_tri(poly: &Polygon, local: DVec2) -> Option<usize> {
        poly.frame.tri_lines.iter().position(|lines| Self::inside_tri(lines, local))
    }

    /// Twin of `inside_polygon` (intersect.wgsl).
    fn inside_polygon(poly: &Polygon, local: DVec2) -> bool {
        let b = &poly.frame.bbox;
        if local.x < b[0] || local.y < b[1] || local.x > b[2] || local.y > b[3] {
            return false;
        }
        poly.frame.rect || Self::find_tri(poly, local).is_some()
    }

    fn n_flat(&self) -> u32 {
        (self.spheres.len() + self.polygons.len()) as u32
    }

    /// Twin of `intersect_triangle` (intersect.wgsl, with `ray_shear` and `edge_cross`): the
    /// watertight test in f64, (t, barycentric of v1, of v2).
    fn intersect_triangle(&self, tri_ix: usize, prim_ix: u32, ray: &Ray, t_max: f64) -> Option<(f64, DVec2)> {
        if prim_ix == ray.origin_prim_ix {
            return None;
        }
        let d = ray.dir;
        let a = d.abs();
        let kz = if a.x > a.y && a.x > a.z {
            0
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let (sx, sy, sz) = (d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
        let [a3, b3, c3] = self.triangles[tri_ix].map(|v| v - ray.origin);
        let proj = |p: DVec3| DVec2::new(p[kx] - sx * p[kz], p[ky] - sy * p[kz]);
        let (pa, pb, pc) = (proj(a3), proj(b3), proj(c3));
        let edge = |p: DVec2, q: DVec2| {
            if p.x < q.x || (p.x == q.x && p.y < q.y) {
                p.x * q.y - p.y * q.x
            } else {
                -(q.x * p.y - q.y * p.x)
            }
        };
        let (u, v, w) = (edge(pc, pb), edge(pa, pc), edge(pb, pa));
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = (u * (sz * a3[kz]) + v * (sz * b3[kz]) + w * (sz * c3[kz])) / det;
        (t > 0.0 && t < t_max).then(|| (t, DVec2::new(v / det, w / det)))
    }

    /// Twin of `test_prim` (intersect.wgsl).
    fn test_prim(&self, prim_ix: u32, ray: &Ray, best: &mut Hit) {
        if prim_ix < self.n_spheres() {
            let t = self.intersect_sphere(prim_ix, ray);
            if t < best.t {
                *best = Hit { t, prim_ix, local: DVec2::ZERO };
            }
        } else if prim_ix < self.n_flat() {
            let poly = &self.polygons[(prim_ix - self.n_spheres()) as usize];
            let (t, local) = Self::intersect_plane(poly, ray);
            if prim_ix != ray.origin_prim_ix && t > 0.0 && t < best.t && Self::inside_polygon(poly, local) {
                *best = Hit { t, prim_ix, local };
            }
        } else if let Some((t, local)) = self.intersect_triangle((prim_ix - self.n_flat()) as usize, prim_ix, ray, best.t) {
            *best = Hit { t, prim_ix, local };
        }
    }

    /// Twin of `bvh_trace` (intersect.wgsl), in f64 on the tree's exact boxes, where the GPU
    /// decodes its quantized ones (wider by at most a grid step: more boxes entered, same hits).
    fn bvh_trace(&self, bvh: &Bvh, ray: &Ray, t_max: f64, any: bool) -> Hit {
        let mut best = Hit { t: t_max, prim_ix: NO_PRIM, local: DVec2::ZERO };
        let inv = ray.dir.map(|c| 1.0 / if c.abs() < 1e-300 { 1e-300f64.copysign(c) } else { c });
        let slab = |b: &bvh::Bounds, t_max: f64| -> f64 {
            let (t0, t1) = ((b.lo - ray.origin) * inv, (b.hi - ray.origin) * inv);
            let (mut near, mut far) = (t0.min(t1), t0.max(t1));
            for k in 0..3 {
                if ray.dir[k] == 0.0 {
                    let inside = ray.origin[k] >= b.lo[k] && ray.origin[k] <= b.hi[k];
                    (near[k], far[k]) = if inside { (-INF, INF) } else { (INF, -INF) };
                }
            }
            let t_in = near.max_element().max(0.0);
            let t_out = far.min_element() * (1.0 + 4.0 * f64::EPSILON);
            if t_in <= t_out && t_in < t_max {
                t_in
            } else {
                INF
            }
        };
        if slab(&bvh.nodes[0].bounds, best.t) == INF {
            return best;
        }
        let mut stack: Vec<u32> = Vec::new();
        let mut node_ix = 0u32;
        loop {
            let mut node = bvh.nodes[node_ix as usize];
            while node.count == 0 {
                let t_l = slab(&bvh.nodes[node.first as usize].bounds, best.t);
                let t_r = slab(&bvh.nodes[node.first as usize + 1].bounds, best.t);
                if t_l < INF || t_r < INF {
                    let left_first = t_l <= t_r;
                    node_ix = if left_first { node.first } else { node.first + 1 };
                    if t_l < INF && t_r < INF {
                        stack.push(if left_first { node.first + 1 } else { node.first });
                    }
                } else {
                    match stack.pop() {
                        Some(n) => node_ix = n,
                        None => return best,
                    }
                }
                node = bvh.nodes[node_ix as usize];
            }
            for &p in &bvh.prims[node.first as usize..(node.first + node.count) as usize] {
                self.test_prim(p, ray, &mut best);
            }
            if any && best.prim_ix != NO_PRIM {
                return best;
            }
            match stack.pop() {
                Some(n) => node_ix = n,
                None => break,
            }
        }
        best
    }

    /// Twin of `closest_hit` (intersect.wgsl).
    fn closest_hit(&self, ray: &Ray) -> Hit {
        if let Some(bvh) = &self.bvh {
            return self.bvh_trace(bvh, ray, INF, false);
        }
        let mut best = Hit { t: INF, prim_ix: NO_PRIM, local: DVec2::ZERO };
        for prim_ix in 0..self.n_flat() + self.triangles.len() as u32 {
            self.test_prim(prim_ix, ray, &mut best);
        }
        best
    }

    /// Twin of `any_hit` (intersect.wgsl).
    fn any_hit(&self, ray: &Ray, t_max: f64) -> bool {
        if let Some(bvh) = &self.bvh {
            return self.bvh_trace(bvh, ray, t_max, true).prim_ix != NO_PRIM;
        }
        let mut best = Hit { t: t_max, prim_ix: NO_PRIM, local: DVec2::ZERO };
        (0..self.n_flat() + self.triangles.len() as u32).any(|prim_ix| {
            self.test_prim(prim_ix, ray, &mut best);
            best.prim_ix != NO_PRIM
        })
    }

    /// Twin of `surface_at` (shade.wgsl).
    fn surface_at(&self, ray: &Ray, hit: &Hit) -> Surface {
        if hit.prim_ix < self.n_spheres() {
            let s = &self.spheres[hit.prim_ix as usize];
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
            let poly = &self.polygons[(hit.prim_ix - self.n_spheres()) as usize];
            return Surface {
                p: poly.origin + hit.local.x * poly.u_axis + hit.local.y * poly.v_axis,
                n: poly.normal,
                ns: poly.normal,
                prim_ix: hit.prim_ix,
                material_ix: poly.material_ix,
                local: hit.local,
                err: poly.origin.abs() + (hit.local.x * poly.u_axis).abs() + (hit.local.y * poly.v_axis).abs(),
            };
        }
        let tri_ix = (hit.prim_ix - self.n_flat()) as usize;
        let [v0, v1, v2] = self.triangles[tri_ix];
        let t = &self.scene.triangles[tri_ix];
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
    fn surface_uv(&self, surf: &Surface) -> DVec2 {
        if surf.prim_ix < self.n_spheres() {
            let d = quat_rotate(self.spheres[surf.prim_ix as usize].frame, surf.n);
            return DVec2::new(
                0.5 + (-d.x).atan2(-d.z) / (2.0 * std::f64::consts::PI),
                1.0 - d.x.hypot(d.z).atan2(d.y) / std::f64::consts::PI,
            );
        }
        if surf.prim_ix >= self.n_flat() {
            let t = &self.scene.triangles[(surf.prim_ix - self.n_flat()) as usize];
            return (1.0 - surf.local.x - surf.local.y) * t.uv[0] + surf.local.x * t.uv[1] + surf.local.y * t.uv[2];
        }
        let poly = &self.polygons[(surf.prim_ix - self.n_spheres()) as usize];
        let tri = if poly.frame.affine_uv { 0 } else { Self::find_tri(poly, surf.local).unwrap_or(0) };
        let l = &poly.frame.tri_lines[tri];
        let b0 = (l[0][0] * surf.local.x + l[0][1] * surf.local.y + l[0][2]) * l[0][3];
        let b1 = (l[1][0] * surf.local.x + l[1][1] * surf.local.y + l[1][2]) * l[1][3];
        let b2 = 1.0 - b0 - b1;
        let uv = &poly.uvs[tri];
        b0 * uv[0] + b1 * uv[1] + b2 * uv[2]
    }

    /// Twin of `sample_texture` (shade.wgsl), on the decoded f32 texels (the GPU stores halves).
    fn sample_texture(&self, texture_ix: usize, uv: DVec2) -> DVec3 {
        let tex = &self.scene.textures[texture_ix];
        let size = DVec2::new(tex.width as f64, tex.height as f64);
        let down = DVec2::new(uv.x, -uv.y);
        let st = (down - down.floor()) * size - 0.5;
        let st0 = st.floor();
        let w = st - st0;
        let (w_i, h_i) = (tex.width as i64, tex.height as i64);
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
        let texel = |x: i64, y: i64| DVec3::from_array(tex.texels[(y * w_i + x) as usize].map(f64::from));
        let top = texel(ix0, iy0).lerp(texel(ix1, iy0), w.x);
        let bottom = texel(ix0, iy1).lerp(texel(ix1, iy1), w.x);
        top.lerp(bottom, w.y)
    }

    /// Twin of `material_color` (shade.wgsl).
    fn material_color(&self, surf: &Surface) -> DVec3 {
        let mat = &self.scene.materials[surf.material_ix];
        match mat.texture_ix {
            Some(t) if mat.kind == MaterialKind::Phong => mat.color * self.sample_texture(t, self.surface_uv(surf)),
            _ => mat.color,
        }
    }

    /// Twin of `shade_phong` (shade.wgsl).
    fn shade_phong(&self, surf: &Surface, n_f: DVec3, ng_f: DVec3, view: DVec3, counters: &mut Counters) -> DVec3 {
        let mat = &self.scene.materials[surf.material_ix];
        let base = self.material_color(surf);
        let mut c = mat.ka * base * self.scene.render.ambient;
        let shadow_origin = offset_ray(surf.p, ng_f, surf.err, self.offset_err);
        for (kind, radiance) in &self.lights {
            let (l, dist) = match *kind {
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
            c += (mat.kd * ndl * base + DVec3::splat(spec)) * *radiance;
        }
        c
    }

    /// Twin of `fresnel` (shade.wgsl).
    fn fresnel(cos_i: f64, cos_t: f64, eta: f64) -> f64 {
        let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
        let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
        0.5 * (rs * rs + rp * rp)
    }

    /// Twin of `emit` (trace.wgsl).
    fn emit(&self, tree: &mut Tree, child: PendingRay, counters: &mut Counters) {
        let r = &self.scene.render;
        if !(child.weight.cmpge(DVec3::ZERO).all() && child.weight.cmple(DVec3::ONE).all()) {
            counters.n_weight_range += 1;
        }
        let weight = max3(child.weight);
        if weight <= 0.0 {
            return;
        }
        if weight < r.cutoff {
            tree.radiance += child.weight * r.background;
            counters.n_cutoff += 1;
            counters.aov_cut += weight;
            return;
        }
        if child.depth > r.max_depth {
            tree.radiance += child.weight * r.background;
            counters.n_depth_cap += 1;
            counters.aov_cut += weight;
            return;
        }
        if tree.next.is_none() {
            tree.next = Some(child);
            return;
        }
        if tree.stack.len() >= STACK_SIZE as usize {
            counters.n_stack_overflow += 1;
            return;
        }
        tree.stack.push(child);
    }

    /// Twin of `shade_hit` (trace.wgsl).
    fn shade_hit(&self, tree: &mut Tree, cur: &PendingRay, hit: &Hit, counters: &mut Counters) {
        let surf = self.surface_at(&cur.ray, hit);
        let mat = &self.scene.materials[surf.material_ix];
        let front = cur.ray.dir.dot(surf.n) < 0.0;
        let ng_f = if front { surf.n } else { -surf.n };
        let n_f = if front { surf.ns } else { -surf.ns };
        let mut reflect_weight = DVec3::ZERO;
        if mat.kind == MaterialKind::Phong || mat.ks > 0.0 {
            let local = self.shade_phong(&surf, n_f, ng_f, -cur.ray.dir, counters);
            tree.radiance += cur.weight * ((1.0 - mat.reflect) * local);
        }
        if mat.kind == MaterialKind::Phong {
            reflect_weight = cur.weight * mat.reflect;
        }
        if mat.kind == MaterialKind::Mirror {
            reflect_weight = cur.weight * mat.color;
        }
        let cos_i = -cur.ray.dir.dot(n_f);
        if mat.kind == MaterialKind::Glass {
            let c = cos_i.abs();
            let n_t = if cos_i < 0.0 { -n_f } else { n_f };
            let eta = if front { 1.0 / mat.ior } else { mat.ior };
            let eta2 = eta * eta;
            let cos2_t = (1.0 - eta2) + eta2 * (c * c);
            let mut f = 1.0;
            if cos2_t > 0.0 {
                let cos_t = cos2_t.sqrt();
                f = Self::fresnel(c, cos_t, eta);
                let t_dir = (eta * cur.ray.dir + (eta * c - cos_t) * n_t).normalize();
                let tint = if front { mat.color } else { DVec3::ONE };
                let refracted = Ray {
                    origin: offset_ray(surf.p, -ng_f, surf.err, self.offset_err),
                    dir: t_dir,
                    origin_prim_ix: hit.prim_ix,
                    inward: front,
                };
                self.emit(
                    tree,
                    PendingRay { ray: refracted, weight: cur.weight * ((1.0 - f) * tint), depth: cur.depth + 1 },
                    counters,
                );
            }
            reflect_weight = cur.weight * f;
        }
        let r_dir = cur.ray.dir + (2.0 * cos_i) * n_f;
        let reflected = Ray {
            origin: offset_ray(surf.p, ng_f, surf.err, self.offset_err),
            dir: r_dir,
            origin_prim_ix: hit.prim_ix,
            inward: !front,
        };
        self.emit(tree, PendingRay { ray: reflected, weight: reflect_weight, depth: cur.depth + 1 }, counters);
    }

    /// Twin of `trace_path` (trace.wgsl).
    fn trace_path(&self, primary: Ray, counters: &mut Counters) -> DVec3 {
        let mut tree = Tree { radiance: DVec3::ZERO, next: None, stack: Vec::with_capacity(STACK_SIZE as usize) };
        let mut cur = PendingRay { ray: primary, weight: DVec3::ONE, depth: 0 };
        loop {
            counters.n_rays += 1;
            let hit = self.closest_hit(&cur.ray);
            counters.aov_primary = cur.depth == 0;
            counters.aov_depth = counters.aov_depth.max(cur.depth);
            if counters.aov_primary {
                counters.aov_hit = if hit.prim_ix == NO_PRIM { -1.0 } else { hit.prim_ix as f64 };
            }
            if hit.prim_ix == NO_PRIM {
                tree.radiance += cur.weight * self.scene.render.background;
            } else {
                self.shade_hit(&mut tree, &cur, &hit, counters);
            }
            if let Some(n) = tree.next.take() {
                cur = n;
                continue;
            }
            match tree.stack.pop() {
                Some(p) => cur = p,
                None => break,
            }
        }
        tree.radiance
    }

    /// Twin of `sample_offset` (trace.wgsl).
    fn sample_offset(&self, x: u32, y: u32, s: u32) -> DVec2 {
        if self.scene.render.samples == 1 {
            return DVec2::splat(0.5);
        }
        let h = hash_u32(hash_u32(x.wrapping_add(65536u32.wrapping_mul(y))) ^ s);
        let jitter = DVec2::new(unit_float(h), unit_float(hash_u32(h)));
        let cell = DVec2::new((s % self.n_strata) as f64, (s / self.n_strata) as f64);
        (cell + jitter) / self.n_strata as f64
    }

    /// Twin of `main` (trace.wgsl) for one pixel, over all its per-sample passes: the colour
    /// and the diagnostic values (hit id, shadow share, deepest ray, mean cut weight).
    fn pixel(&self, x: u32, y: u32, counters: &mut Counters) -> (DVec3, [f64; 4]) {
        let [p00, du, dv] = self.basis;
        let samples = self.scene.render.samples;
        let inv_samples = 1.0 / samples as f64;
        let mut color = DVec3::ZERO;
        let mut aov = [0.0; 4];
        for s in 0..samples {
            (counters.aov_hit, counters.aov_lit, counters.aov_visible, counters.aov_depth, counters.aov_cut) =
                (-1.0, 0, 0, 0, 0.0);
            let off = self.sample_offset(x, y, s);
            let dir = (p00 + (x as f64 + off.x) * du + (y as f64 + off.y) * dv).normalize();
            color +=
                self.trace_path(Ray { origin: DVec3::ZERO, dir, origin_prim_ix: NO_PRIM, inward: false }, counters) * inv_samples;
            let shadow = if counters.aov_lit > 0 { counters.aov_visible as f64 / counters.aov_lit as f64 } else { -1.0 };
            if s == 0 {
                aov = [counters.aov_hit, shadow, 0.0, 0.0];
            }
            aov[2] = aov[2].max(counters.aov_depth as f64);
            aov[3] += counters.aov_cut * inv_samples;
        }
        (color, aov)
    }
}

/// The reference image (f64, rounded to f32 at the end) and its counters, on all CPU threads.
pub struct CpuOutput {
    pub image: Image,
    /// The diagnostic buffers, as the GPU's `aov` (see shaders/common.wgsl).
    pub aov: Vec<[f32; 4]>,
    pub stats: RenderStats,
    pub time: Duration,
}

/// One finished image row: its y, pixels and diagnostic values.
type Row = (u32, Vec<[f32; 3]>, Vec<[f32; 4]>);

pub fn render(scene: &Scene) -> CpuOutput {
    render_with(scene, Offsets::Gpu)
}

/// `render` with a choice of spawned-ray offsets.
pub fn render_with(scene: &Scene, offsets: Offsets) -> CpuOutput {
    let start = Instant::now();
    let reference = Reference::new(scene, offsets);
    let (w, h) = (scene.render.width, scene.render.height);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(h as usize).max(1);
    let mut image = Image::new(w, h);
    let mut aov = vec![[0.0f32; 4]; (w * h) as usize];
    let mut stats = RenderStats::default();
    // Interleaved rows spread the expensive parts of the image over all threads.
    let results: Vec<(Vec<Row>, Counters)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let reference = &reference;
                scope.spawn(move || {
                    let mut counters = Counters::default();
                    let mut rows = Vec::new();
                    for y in (t as u32..h).step_by(threads) {
                        let (row, aov): (Vec<[f32; 3]>, Vec<[f32; 4]>) = (0..w)
                            .map(|x| {
                                let (c, a) = reference.pixel(x, y, &mut counters);
                                ([c.x as f32, c.y as f32, c.z as f32], a.map(|v| v as f32))
                            })
                            .unzip();
                        rows.push((y, row, aov));
                    }
                    (rows, counters)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    });
    for (rows, c) in results {
        for (y, row, aov_row) in rows {
            image.pixels[(y * w) as usize..((y + 1) * w) as usize].copy_from_slice(&row);
            aov[(y * w) as usize..((y + 1) * w) as usize].copy_from_slice(&aov_row);
        }
        stats.n_rays += c.n_rays;
        stats.n_depth_cap += c.n_depth_cap;
        stats.n_stack_overflow += c.n_stack_overflow;
        stats.n_cutoff += c.n_cutoff;
        stats.n_weight_range += c.n_weight_range;
    }
    stats.n_nan = image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count() as u64;
    CpuOutput { image, aov, stats, time: start.elapsed() }
}
