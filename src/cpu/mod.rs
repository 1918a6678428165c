//! The f64 CPU reference: the kernel of shaders/*.wgsl in double precision, function by function
//! (each names its WGSL twin), with the same sample positions, ray-tree order, depth cap, cut-off
//! and shading. It is the oracle of the tests, and `gpurt render --cpu` needs no GPU at all.

use crate::encode::{pixel_basis, polygon_frame, PolygonFrame, STACK_SIZE};
use crate::gpu::RenderStats;
use crate::image_io::Image;
use crate::scene::{MaterialKind, Scene};
use glam::{DVec2, DVec3};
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
    prim_ix: u32,
    material_ix: usize,
    local: DVec2,
}

struct Sphere {
    center: DVec3,
    radius: f64,
    material_ix: usize,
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
    lights: Vec<(DVec3, DVec3)>,
    basis: [DVec3; 3],
    n_strata: u32,
}

/// Per-invocation counters (common.wgsl's private counters).
#[derive(Default, Clone, Copy)]
struct Counters {
    n_rays: u64,
    n_depth_cap: u64,
    n_stack_overflow: u64,
    n_cutoff: u64,
}

/// Twin of `offset_ray` (shade.wgsl) for f64: 256 ulps of f64, with the same small-value escape
/// scaled to f64's precision.
fn offset_ray(p: DVec3, n: DVec3) -> DVec3 {
    let off = |p: f64, n: f64| -> f64 {
        if p.abs() < 1.0 / 32.0 {
            return p + n * (1.0 / 65536.0) * f64::EPSILON / f32::EPSILON as f64;
        }
        let of_i = (256.0 * n) as i64;
        f64::from_bits((p.to_bits() as i64 + if p < 0.0 { -of_i } else { of_i }) as u64)
    };
    DVec3::new(off(p.x, n.x), off(p.y, n.y), off(p.z, n.z))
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
    pub fn new(scene: &'a Scene) -> Self {
        let eye = scene.camera.position;
        let spheres = scene
            .spheres
            .iter()
            .map(|s| Sphere { center: s.center - eye, radius: s.radius, material_ix: s.material_ix })
            .collect();
        let polygons = scene
            .polygons
            .iter()
            .map(|p| Polygon {
                origin: p.vertices[0] - eye,
                normal: p.normal,
                u_axis: p.u_axis,
                v_axis: p.v_axis,
                material_ix: p.material_ix,
                frame: polygon_frame(p),
                uvs: p.triangles.iter().map(|t| t.map(|i| p.uvs[i])).collect(),
            })
            .collect();
        let lights = scene.lights.iter().map(|l| (l.position - eye, l.color * l.intensity)).collect();
        Reference {
            scene,
            spheres,
            polygons,
            lights,
            basis: pixel_basis(scene),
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

    /// Twin of `closest_hit` (intersect.wgsl).
    fn closest_hit(&self, ray: &Ray) -> Hit {
        let mut best = Hit { t: INF, prim_ix: NO_PRIM, local: DVec2::ZERO };
        for i in 0..self.n_spheres() {
            let t = self.intersect_sphere(i, ray);
            if t < best.t {
                best = Hit { t, prim_ix: i, local: DVec2::ZERO };
            }
        }
        for (i, poly) in self.polygons.iter().enumerate() {
            let prim_ix = self.n_spheres() + i as u32;
            let (t, local) = Self::intersect_plane(poly, ray);
            if prim_ix != ray.origin_prim_ix && t > 0.0 && t < best.t && Self::inside_polygon(poly, local) {
                best = Hit { t, prim_ix, local };
            }
        }
        best
    }

    /// Twin of `any_hit` (intersect.wgsl).
    fn any_hit(&self, ray: &Ray, t_max: f64) -> bool {
        if (0..self.n_spheres()).any(|i| self.intersect_sphere(i, ray) < t_max) {
            return true;
        }
        self.polygons.iter().enumerate().any(|(i, poly)| {
            let (t, local) = Self::intersect_plane(poly, ray);
            self.n_spheres() + i as u32 != ray.origin_prim_ix && t > 0.0 && t < t_max && Self::inside_polygon(poly, local)
        })
    }

    /// Twin of `surface_at` (shade.wgsl).
    fn surface_at(&self, ray: &Ray, hit: &Hit) -> Surface {
        if hit.prim_ix < self.n_spheres() {
            let s = &self.spheres[hit.prim_ix as usize];
            let n = (ray.origin + hit.t * ray.dir - s.center).normalize();
            return Surface { p: s.center + s.radius * n, n, prim_ix: hit.prim_ix, material_ix: s.material_ix, local: hit.local };
        }
        let poly = &self.polygons[(hit.prim_ix - self.n_spheres()) as usize];
        Surface {
            p: poly.origin + hit.local.x * poly.u_axis + hit.local.y * poly.v_axis,
            n: poly.normal,
            prim_ix: hit.prim_ix,
            material_ix: poly.material_ix,
            local: hit.local,
        }
    }

    /// Twin of `surface_uv` (shade.wgsl).
    fn surface_uv(&self, surf: &Surface) -> DVec2 {
        if surf.prim_ix < self.n_spheres() {
            let d = surf.n;
            return DVec2::new(
                0.5 + d.z.atan2(d.x) / (2.0 * std::f64::consts::PI),
                0.5 - d.y.clamp(-1.0, 1.0).asin() / std::f64::consts::PI,
            );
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
        let st = (uv - uv.floor()) * size - 0.5;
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
    fn shade_phong(&self, surf: &Surface, n_f: DVec3, view: DVec3, counters: &mut Counters) -> DVec3 {
        let mat = &self.scene.materials[surf.material_ix];
        let base = self.material_color(surf);
        let mut c = mat.ka * base * self.scene.render.ambient;
        let shadow_origin = offset_ray(surf.p, n_f);
        for (position, radiance) in &self.lights {
            let to_light = *position - surf.p;
            let dist2 = to_light.dot(to_light);
            if dist2 <= 0.0 {
                continue;
            }
            let dist = dist2.sqrt();
            let l = to_light / dist;
            let ndl = n_f.dot(l);
            if ndl <= 0.0 {
                continue;
            }
            counters.n_rays += 1;
            let shadow = Ray { origin: shadow_origin, dir: l, origin_prim_ix: surf.prim_ix, inward: l.dot(surf.n) < 0.0 };
            if self.any_hit(&shadow, dist) {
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
        let weight = max3(child.weight);
        if weight <= 0.0 {
            return;
        }
        if weight < r.cutoff {
            tree.radiance += child.weight * r.background;
            counters.n_cutoff += 1;
            return;
        }
        if child.depth > r.max_depth {
            tree.radiance += child.weight * r.background;
            counters.n_depth_cap += 1;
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
        let n_f = if front { surf.n } else { -surf.n };
        let mut reflect_weight = DVec3::ZERO;
        if mat.kind == MaterialKind::Phong {
            let local = self.shade_phong(&surf, n_f, -cur.ray.dir, counters);
            tree.radiance += cur.weight * ((1.0 - mat.reflect) * local);
            reflect_weight = cur.weight * mat.reflect;
        }
        if mat.kind == MaterialKind::Mirror {
            reflect_weight = cur.weight * mat.color;
        }
        let cos_i = -cur.ray.dir.dot(n_f);
        if mat.kind == MaterialKind::Glass {
            let eta = if front { 1.0 / mat.ior } else { mat.ior };
            let eta2 = eta * eta;
            let cos2_t = (1.0 - eta2) + eta2 * (cos_i * cos_i);
            let mut f = 1.0;
            if cos2_t > 0.0 {
                let cos_t = cos2_t.sqrt();
                f = Self::fresnel(cos_i, cos_t, eta);
                let t_dir = (eta * cur.ray.dir + (eta * cos_i - cos_t) * n_f).normalize();
                let tint = if front { mat.color } else { DVec3::ONE };
                let refracted = Ray { origin: offset_ray(surf.p, -n_f), dir: t_dir, origin_prim_ix: hit.prim_ix, inward: front };
                self.emit(
                    tree,
                    PendingRay { ray: refracted, weight: cur.weight * ((1.0 - f) * tint), depth: cur.depth + 1 },
                    counters,
                );
            }
            reflect_weight = cur.weight * f;
        }
        let r_dir = cur.ray.dir + (2.0 * cos_i) * n_f;
        let reflected = Ray { origin: offset_ray(surf.p, n_f), dir: r_dir, origin_prim_ix: hit.prim_ix, inward: !front };
        self.emit(tree, PendingRay { ray: reflected, weight: reflect_weight, depth: cur.depth + 1 }, counters);
    }

    /// Twin of `trace_path` (trace.wgsl).
    fn trace_path(&self, primary: Ray, counters: &mut Counters) -> DVec3 {
        let mut tree = Tree { radiance: DVec3::ZERO, next: None, stack: Vec::with_capacity(STACK_SIZE as usize) };
        let mut cur = PendingRay { ray: primary, weight: DVec3::ONE, depth: 0 };
        loop {
            counters.n_rays += 1;
            let hit = self.closest_hit(&cur.ray);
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

    /// Twin of `main` (trace.wgsl) for one pixel.
    fn pixel(&self, x: u32, y: u32, counters: &mut Counters) -> DVec3 {
        let [p00, du, dv] = self.basis;
        let samples = self.scene.render.samples;
        let mut sum = DVec3::ZERO;
        for s in 0..samples {
            let off = self.sample_offset(x, y, s);
            let dir = (p00 + (x as f64 + off.x) * du + (y as f64 + off.y) * dv).normalize();
            sum += self.trace_path(Ray { origin: DVec3::ZERO, dir, origin_prim_ix: NO_PRIM, inward: false }, counters);
        }
        sum / samples as f64
    }
}

/// The reference image (f64, rounded to f32 at the end) and its counters, on all CPU threads.
pub struct CpuOutput {
    pub image: Image,
    pub stats: RenderStats,
    pub time: Duration,
}

/// One finished image row: its y and pixels.
type Row = (u32, Vec<[f32; 3]>);

pub fn render(scene: &Scene) -> CpuOutput {
    let start = Instant::now();
    let reference = Reference::new(scene);
    let (w, h) = (scene.render.width, scene.render.height);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(h as usize).max(1);
    let mut image = Image::new(w, h);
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
                        let row = (0..w)
                            .map(|x| {
                                let c = reference.pixel(x, y, &mut counters);
                                [c.x as f32, c.y as f32, c.z as f32]
                            })
                            .collect();
                        rows.push((y, row));
                    }
                    (rows, counters)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    });
    for (rows, c) in results {
        for (y, row) in rows {
            image.pixels[(y * w) as usize..((y + 1) * w) as usize].copy_from_slice(&row);
        }
        stats.n_rays += c.n_rays;
        stats.n_depth_cap += c.n_depth_cap;
        stats.n_stack_overflow += c.n_stack_overflow;
        stats.n_cutoff += c.n_cutoff;
    }
    stats.n_nan = image.pixels.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count() as u64;
    CpuOutput { image, stats, time: start.elapsed() }
}
