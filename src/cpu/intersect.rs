//! Twins of shaders/intersect.wgsl: ray against sphere, polygon, disc, box, cylinder, triangle and plane, the BVH walk, closest and any hit.

use super::common::{hit_at, ray_leaving, Hit, Ray, INF, NO_INSTANCE, NO_PRIM};
use super::Reference;
use crate::bvh::{Bounds, Bvh};
use crate::prepare::instances::PRIM_INSTANCE;
use crate::prepare::{Cuboid, Cylinder, Disc, Plane, Polygon};
use glam::{DVec2, DVec3};

/// Mirror of the WGSL struct `RayShear` (intersect.wgsl): the permuted axes and shear of the watertight test.
#[derive(Clone, Copy)]
pub(super) struct RayShear {
    k: [usize; 3],
    s: DVec3,
}

/// Twin of `ray_shear` (intersect.wgsl).
pub(super) fn ray_shear(d: DVec3) -> RayShear {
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
    RayShear { k: [kx, ky, kz], s: DVec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]) }
}

/// Twin of `edge_cross` (intersect.wgsl).
fn edge_cross(p: DVec2, q: DVec2) -> f64 {
    if p.x < q.x || (p.x == q.x && p.y < q.y) {
        p.x * q.y - p.y * q.x
    } else {
        -(q.x * p.y - q.y * p.x)
    }
}

/// Twin of `safe_inv` (intersect.wgsl), with f64's tiny value.
fn safe_inv(d: DVec3) -> DVec3 {
    d.map(|c| 1.0 / if c.abs() < 1e-300 { 1e-300f64.copysign(c) } else { c })
}

/// Twin of `slab` (intersect.wgsl), on the tree's exact boxes, the exit widened by 4 f64 ulps.
fn slab(b: &Bounds, ray: &Ray, inv: DVec3, t_max: f64) -> f64 {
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
}

/// Twin of `plane_hit` (intersect.wgsl): (t, local).
fn plane_hit(origin: DVec3, normal: DVec3, u_axis: DVec3, v_axis: DVec3, ray: &Ray) -> (f64, DVec2) {
    let denom = ray.dir.dot(normal);
    let rel = ray.origin - origin;
    let t = -rel.dot(normal) / denom;
    let q = rel + t * ray.dir;
    (t, DVec2::new(q.dot(u_axis), q.dot(v_axis)))
}

/// Twin of `inside_disc` (intersect.wgsl).
fn inside_disc(disc: &Disc, local: DVec2) -> bool {
    let d = local - disc.center;
    let r2 = d.dot(d);
    r2 <= disc.radius * disc.radius && r2 >= disc.inner_radius * disc.inner_radius
}

/// Twin of `hits_disc` (intersect.wgsl): the hit's (t, local), where there is one before t_max.
fn hits_disc(disc: &Disc, prim_ix: u32, ray: &Ray, t_max: f64) -> Option<(f64, DVec2)> {
    let (t, local) = plane_hit(disc.origin, disc.normal, disc.u_axis, disc.v_axis, ray);
    (prim_ix != ray.origin_prim_ix && t > 0.0 && t < t_max && inside_disc(disc, local)).then_some((t, local))
}

/// Twin of `to_frame` (intersect.wgsl).
pub(super) fn to_frame(v: DVec3, x: DVec3, y: DVec3, z: DVec3) -> DVec3 {
    DVec3::new(v.dot(x), v.dot(y), v.dot(z))
}

/// Twin of `slab_span` (intersect.wgsl): (t_near, t_far).
fn slab_span(lo: f64, hi: f64, o: f64, d: f64) -> DVec2 {
    if d == 0.0 {
        return if o >= lo && o <= hi { DVec2::new(-INF, INF) } else { DVec2::new(INF, -INF) };
    }
    let (t0, t1) = ((lo - o) / d, (hi - o) / d);
    DVec2::new(t0.min(t1), t0.max(t1))
}

/// Twin of `convex_hit` (intersect.wgsl): `span` is (t_in, t_out, face_in, face_out); the hit's (t, face).
fn convex_hit(span: [f64; 4], own: bool, inward: bool, t_max: f64) -> Option<(f64, f64)> {
    let [t_in, t_out, face_in, face_out] = span;
    // NaN takes the exit, as the WGSL's !(t_in > 0.0).
    let hit = if own || t_in <= 0.0 || t_in.is_nan() { (t_out, face_out) } else { (t_in, face_in) };
    (t_in <= t_out && (!own || inward) && hit.0 > 0.0 && hit.0 < t_max).then_some(hit)
}

/// Twin of `box_span` (intersect.wgsl): (t_in, t_out, face_in, face_out).
fn box_span(b: &Cuboid, ray: &Ray) -> [f64; 4] {
    let [x, y, z] = b.axes;
    let o = to_frame(ray.origin - b.origin, x, y, z);
    let d = to_frame(ray.dir, x, y, z);
    let spans = [0, 1, 2].map(|k| slab_span(b.lo[k], b.hi[k], o[k], d[k]));
    let (mut k_in, mut k_out) = (0, 0);
    for k in 1..3 {
        if spans[k].x > spans[k_in].x {
            k_in = k;
        }
        if spans[k].y < spans[k_out].y {
            k_out = k;
        }
    }
    let face_in = 2 * k_in + usize::from(d[k_in] > 0.0);
    let face_out = 2 * k_out + usize::from(d[k_out] <= 0.0 || d[k_out].is_nan());
    [spans[k_in].x, spans[k_out].y, face_in as f64, face_out as f64]
}

/// Twin of `hits_box` (intersect.wgsl): the hit's (t, face).
fn hits_box(b: &Cuboid, prim_ix: u32, ray: &Ray, t_max: f64) -> Option<(f64, f64)> {
    convex_hit(box_span(b, ray), prim_ix == ray.origin_prim_ix, ray.inward, t_max)
}

/// Twin of `tube_span` (intersect.wgsl): (t_near, t_far).
fn tube_span(o: DVec2, d: DVec2, radius: f64) -> DVec2 {
    let a = d.dot(d);
    let r2 = radius * radius;
    if a == 0.0 {
        return if o.dot(o) <= r2 { DVec2::new(-INF, INF) } else { DVec2::new(INF, -INF) };
    }
    let s = a.sqrt();
    let e = d / s;
    let b = -o.dot(e);
    let perp = o + b * e;
    let disc = r2 - perp.dot(perp);
    if disc < 0.0 {
        return DVec2::new(INF, -INF);
    }
    let q = b + if b >= 0.0 { 1.0 } else { -1.0 } * disc.sqrt();
    let t0 = if q == 0.0 { 0.0 } else { (o.dot(o) - r2) / q };
    DVec2::new(t0.min(q), t0.max(q)) / s
}

/// Twin of `hits_cylinder` (intersect.wgsl): the hit's (t, face).
fn hits_cylinder(c: &Cylinder, prim_ix: u32, ray: &Ray, t_max: f64) -> Option<(f64, f64)> {
    let o = to_frame(ray.origin - c.origin, c.x_axis, c.axis, c.z_axis);
    let d = to_frame(ray.dir, c.x_axis, c.axis, c.z_axis);
    let tube = tube_span(DVec2::new(o.x, o.z), DVec2::new(d.x, d.z), c.radius);
    let own = prim_ix == ray.origin_prim_ix;
    if c.open {
        let within = |t: f64| t > 0.0 && t < t_max && (c.lo..=c.hi).contains(&(o.y + t * d.y));
        if !own && within(tube.x) {
            return Some((tube.x, 0.0));
        }
        return ((!own || ray.inward) && within(tube.y)).then_some((tube.y, 0.0));
    }
    let caps = slab_span(c.lo, c.hi, o.y, d.y);
    let face_in = if tube.x >= caps.x {
        0.0
    } else if d.y > 0.0 {
        1.0
    } else {
        2.0
    };
    let face_out = if tube.y <= caps.y {
        0.0
    } else if d.y > 0.0 {
        2.0
    } else {
        1.0
    };
    convex_hit([tube.x.max(caps.x), tube.y.min(caps.y), face_in, face_out], own, ray.inward, t_max)
}

/// Twin of `hits_plane` (intersect.wgsl): the hit's (t, local), where there is one before t_max.
fn hits_plane(plane: &Plane, prim_ix: u32, ray: &Ray, t_max: f64) -> Option<(f64, DVec2)> {
    let (t, local) = plane_hit(plane.origin, plane.normal, plane.u_axis, plane.v_axis, ray);
    (prim_ix != ray.origin_prim_ix && t > 0.0 && t < t_max).then_some((t, local))
}

/// Twin of `intersect_plane` (intersect.wgsl): (t, local x, local y).
fn intersect_plane(poly: &Polygon, ray: &Ray) -> (f64, DVec2) {
    plane_hit(poly.frame.origin, poly.normal, poly.u_axis, poly.v_axis, ray)
}

/// Twin of `inside_tri` (intersect.wgsl).
fn inside_tri(lines: &[[f64; 4]; 3], local: DVec2) -> bool {
    lines.iter().all(|l| l[0] * local.x + l[1] * local.y + l[2] >= 0.0)
}

/// Twin of `find_tri` (intersect.wgsl): the index within the polygon.
pub(super) fn find_tri(poly: &Polygon, local: DVec2) -> Option<usize> {
    poly.frame.tri_lines.iter().position(|lines| inside_tri(lines, local))
}

/// Twin of `inside_polygon` (intersect.wgsl).
fn inside_polygon(poly: &Polygon, local: DVec2) -> bool {
    let b = &poly.frame.bbox;
    if local.x < b[0] || local.y < b[1] || local.x > b[2] || local.y > b[3] {
        return false;
    }
    poly.frame.rect || find_tri(poly, local).is_some()
}

impl Reference<'_> {
    /// Twin of `intersect_sphere` (intersect.wgsl).
    fn intersect_sphere(&self, sphere_ix: u32, ray: &Ray) -> f64 {
        let s = &self.prep.spheres[sphere_ix as usize];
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

    /// Twin of `intersect_triangle` (intersect.wgsl): the watertight test in f64,
    /// (t, barycentric of v1, of v2).
    fn intersect_triangle(&self, tri_ix: usize, prim_ix: u32, ray: &Ray, sh: &RayShear, t_max: f64) -> Option<(f64, DVec2)> {
        if prim_ix == ray.origin_prim_ix {
            return None;
        }
        let ([kx, ky, kz], s) = (sh.k, sh.s);
        let [a3, b3, c3] = self.prep.triangles[tri_ix].map(|v| v - ray.origin);
        let proj = |p: DVec3| DVec2::new(p[kx] - s.x * p[kz], p[ky] - s.y * p[kz]);
        let (pa, pb, pc) = (proj(a3), proj(b3), proj(c3));
        let (u, v, w) = (edge_cross(pc, pb), edge_cross(pa, pc), edge_cross(pb, pa));
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = (u * (s.z * a3[kz]) + v * (s.z * b3[kz]) + w * (s.z * c3[kz])) / det;
        (t > 0.0 && t < t_max).then(|| (t, DVec2::new(v / det, w / det)))
    }

    /// Twin of `test_prim` (intersect.wgsl).
    fn test_prim(&self, prim_ix: u32, ray: &Ray, sh: &RayShear, best: &mut Hit) {
        if prim_ix < self.end_sphere_ix() {
            let t = self.intersect_sphere(prim_ix, ray);
            if t < best.t {
                *best = hit_at(t, prim_ix, DVec2::ZERO);
            }
        } else if prim_ix < self.end_polygon_ix() {
            let poly = &self.prep.polygons[(prim_ix - self.first_polygon_ix()) as usize];
            let (t, local) = intersect_plane(poly, ray);
            if prim_ix != ray.origin_prim_ix && t > 0.0 && t < best.t && inside_polygon(poly, local) {
                *best = hit_at(t, prim_ix, local);
            }
        } else if prim_ix < self.end_disc_ix() {
            let disc = &self.prep.discs[(prim_ix - self.first_disc_ix()) as usize];
            if let Some((t, local)) = hits_disc(disc, prim_ix, ray, best.t) {
                *best = hit_at(t, prim_ix, local);
            }
        } else if prim_ix < self.end_box_ix() {
            let b = &self.prep.boxes[(prim_ix - self.first_box_ix()) as usize];
            if let Some((t, face)) = hits_box(b, prim_ix, ray, best.t) {
                *best = hit_at(t, prim_ix, DVec2::new(face, 0.0));
            }
        } else if prim_ix < self.end_cylinder_ix() {
            let c = &self.prep.cylinders[(prim_ix - self.first_cylinder_ix()) as usize];
            if let Some((t, face)) = hits_cylinder(c, prim_ix, ray, best.t) {
                *best = hit_at(t, prim_ix, DVec2::new(face, 0.0));
            }
        } else if let Some((t, local)) =
            self.intersect_triangle((prim_ix - self.first_triangle_ix()) as usize, prim_ix, ray, sh, best.t)
        {
            *best = hit_at(t, prim_ix, local);
        }
    }

    /// Twin of `bvh_trace` and `query_trace` (intersect.wgsl), in f64 on the tree's exact boxes,
    /// where the GPU decodes its quantized ones (wider by at most a grid step: more boxes
    /// entered, same hits), or searches the driver's structure (its boxes decided by `test_prim`
    /// as here, its triangles by the driver's own test). An instance's entry walks its mesh's
    /// tree in the instance's frame, as the kernel does between BVH_ENTER and BVH_EXIT.
    fn bvh_trace(&self, bvh: &Bvh, ray: &Ray, t_max: f64, any: bool) -> Hit {
        let mut best = hit_at(t_max, NO_PRIM, DVec2::ZERO);
        self.walk(bvh, (ray, 0, NO_INSTANCE), &mut best, any);
        best
    }

    /// The walk of one level: `bvh`'s entries are primitive indices from `prim_base` (a mesh's
    /// level), or primitives and instances (the top level, `instance` NO_INSTANCE); false where
    /// `any` found a hit.
    fn walk(&self, bvh: &Bvh, (ray, prim_base, instance): (&Ray, u32, u32), best: &mut Hit, any: bool) -> bool {
        let inv = safe_inv(ray.dir);
        let sh = ray_shear(ray.dir);
        if bvh.nodes.is_empty() || slab(&bvh.nodes[0].bounds, ray, inv, best.t) == INF {
            return true;
        }
        let mut stack: Vec<u32> = Vec::new();
        let mut node_ix = 0u32;
        loop {
            let mut node = bvh.nodes[node_ix as usize];
            while node.count == 0 {
                let t_l = slab(&bvh.nodes[node.first as usize].bounds, ray, inv, best.t);
                let t_r = slab(&bvh.nodes[node.first as usize + 1].bounds, ray, inv, best.t);
                if t_l < INF || t_r < INF {
                    let left_first = t_l <= t_r;
                    node_ix = if left_first { node.first } else { node.first + 1 };
                    if t_l < INF && t_r < INF {
                        stack.push(if left_first { node.first + 1 } else { node.first });
                    }
                } else {
                    match stack.pop() {
                        Some(n) => node_ix = n,
                        None => return true,
                    }
                }
                node = bvh.nodes[node_ix as usize];
            }
            for &entry in &bvh.prims[node.first as usize..(node.first + node.count) as usize] {
                if instance == NO_INSTANCE && entry >= PRIM_INSTANCE {
                    let inst_ix = entry & !PRIM_INSTANCE;
                    let level = &self.prep.mesh_levels[self.prep.instances[inst_ix as usize].mesh_ix];
                    let local = self.instance_ray(inst_ix, ray);
                    if !self.walk(&level.bvh, (&local, level.first_prim, inst_ix), best, any) {
                        return false;
                    }
                    continue;
                }
                let before = best.t;
                self.test_prim(prim_base + entry, ray, &sh, best);
                if best.t < before {
                    best.instance_ix = instance;
                }
            }
            if any && best.prim_ix != NO_PRIM {
                return false;
            }
            match stack.pop() {
                Some(n) => node_ix = n,
                None => return true,
            }
        }
    }

    /// Twin of `instance_ray` (intersect.wgsl).
    fn instance_ray(&self, inst_ix: u32, ray: &Ray) -> Ray {
        let m = &self.prep.instances[inst_ix as usize].to_object;
        let own = ray.origin_instance_ix == inst_ix;
        let prim = if own { ray.origin_prim_ix } else { NO_PRIM };
        ray_leaving(m.transform_point3(ray.origin), m.transform_vector3(ray.dir), prim, inst_ix, ray.inward)
    }

    /// The primitives the BVH holds (or brute force tests one by one): all but the planes.
    fn n_bounded(&self) -> u32 {
        self.prep.ranges.bounded()
    }

    /// Twin of `closest_plane` (intersect.wgsl).
    fn closest_plane(&self, ray: &Ray, best: Hit) -> Hit {
        let mut nearest = best;
        for (i, plane) in self.prep.planes.iter().enumerate() {
            let prim_ix = self.first_plane_ix() + i as u32;
            if let Some((t, local)) = hits_plane(plane, prim_ix, ray, nearest.t) {
                nearest = hit_at(t, prim_ix, local);
            }
        }
        nearest
    }

    /// Twin of `with_planes` (intersect.wgsl): `bvh_trace` starts at t_max = INF and misses
    /// with t = INF here, so only the planes remain to add.
    fn with_planes(&self, found: Hit, ray: &Ray) -> Hit {
        self.closest_plane(ray, found)
    }

    /// Twin of `closest_hit` (intersect.wgsl).
    pub(super) fn closest_hit(&self, ray: &Ray) -> Hit {
        let best = match &self.prep.bvh {
            Some(bvh) => return self.with_planes(self.bvh_trace(bvh, ray, INF, false), ray),
            None => {
                let sh = ray_shear(ray.dir);
                let mut best = hit_at(INF, NO_PRIM, DVec2::ZERO);
                for prim_ix in 0..self.n_bounded() {
                    self.test_prim(prim_ix, ray, &sh, &mut best);
                }
                best
            }
        };
        self.closest_plane(ray, best)
    }

    /// Twin of `any_hit` (intersect.wgsl).
    pub(super) fn any_hit(&self, ray: &Ray, t_max: f64) -> bool {
        let first_plane = self.first_plane_ix();
        if self.prep.planes.iter().enumerate().any(|(i, p)| hits_plane(p, first_plane + i as u32, ray, t_max).is_some()) {
            return true;
        }
        if let Some(bvh) = &self.prep.bvh {
            return self.bvh_trace(bvh, ray, t_max, true).prim_ix != NO_PRIM;
        }
        let sh = ray_shear(ray.dir);
        let mut best = hit_at(t_max, NO_PRIM, DVec2::ZERO);
        (0..self.n_bounded()).any(|prim_ix| {
            self.test_prim(prim_ix, ray, &sh, &mut best);
            best.prim_ix != NO_PRIM
        })
    }
}
