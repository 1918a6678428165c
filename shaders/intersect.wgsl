// intersect.wgsl — ray/primitive intersection: closest hit for shading, any hit for shadows.

#ifdef HAS_SPHERES
// Distance to sphere `sphere_ix` along `ray`, or INF. Stable form (Ray Tracing Gems ch. 7): the
// discriminant comes from the ray's perpendicular offset, the near root from c / q.
fn intersect_sphere(s: Sphere, sphere_ix: u32, ray: Ray) -> f32 {
    let f = ray.origin - s.center;
    let b = -dot(f, ray.dir);
    let perp = f + b * ray.dir;
    let r2 = s.radius * s.radius;
    let disc = r2 - dot(perp, perp);
    if disc < 0.0 {
        return INF;
    }
    let q = b + select(-1.0, 1.0, b >= 0.0) * sqrt(disc);
    if q == 0.0 {
        return INF;
    }
    let c = dot(f, f) - r2;
    let t0 = c / q;
    let t_near = min(t0, q);
    let t_far = max(t0, q);
    if sphere_ix == ray.origin_prim_ix {
        // Leaving outward, a sphere is behind the ray; leaving inward, only its far side is ahead.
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
    return INF;
}
#endif

// Distance along `ray` to the plane through `origin` with `normal`, and the hit's position in the
// frame (u_axis, v_axis) from `origin` (polygons, discs, planes).
fn plane_hit(origin: vec3<f32>, normal: vec3<f32>, u_axis: vec3<f32>, v_axis: vec3<f32>, ray: Ray) -> vec3<f32> {
    let denom = dot(ray.dir, normal);
    let rel = ray.origin - origin;
    let t = -dot(rel, normal) / denom;
    let q = rel + t * ray.dir;
    return vec3<f32>(t, dot(q, u_axis), dot(q, v_axis));
}

#ifdef HAS_DISCS
// Whether `local` lies on the disc: between the radii, both boundaries included.
fn inside_disc(disc: Disc, local: vec2<f32>) -> bool {
    let d = local - disc.center;
    let r2 = dot(d, d);
    return r2 <= disc.radius2 && r2 >= disc.inner2;
}

// A disc hit nearer than t_max (a ray does not meet the disc it leaves; NaN, a ray parallel to
// the plane, fails every comparison).
fn hits_disc(disc: Disc, prim_ix: u32, ray: Ray, t_max: f32) -> vec3<f32> {
    let plane = plane_hit(disc.origin, disc.normal, disc.u_axis, disc.v_axis, ray);
    let hit = prim_ix != ray.origin_prim_ix && plane.x > 0.0 && plane.x < t_max && inside_disc(disc, plane.yz);
    return select(vec3<f32>(INF, 0.0, 0.0), plane, hit);
}
#endif

// `v` in the frame (x, y, z): a box's or a cylinder's.
fn to_frame(v: vec3<f32>, x: vec3<f32>, y: vec3<f32>, z: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(v, x), dot(v, y), dot(v, z));
}

// Where a line o + t·d (1D) lies in lo..hi: (t_near, t_far); along an axis it does not move
// along, all t where o is inside (boundary included), else none: (INF, -INF).
fn slab_span(lo: f32, hi: f32, o: f32, d: f32) -> vec2<f32> {
    if d == 0.0 {
        return select(vec2<f32>(INF, -INF), vec2<f32>(-INF, INF), o >= lo && o <= hi);
    }
    let t0 = (lo - o) / d;
    let t1 = (hi - o) / d;
    return vec2<f32>(min(t0, t1), max(t0, t1));
}

// The nearer hit of a convex solid whose span along the ray is (t_in, t_out) through faces
// (face_in, face_out): (t, face), t = INF where there is none before t_max. A ray leaving the
// solid's surface outward meets nothing of it; leaving inward, only its exit.
fn convex_hit(span: vec4<f32>, own: bool, inward: bool, t_max: f32) -> vec2<f32> {
    var hit = span.xz;
    if own || !(span.x > 0.0) {
        hit = span.yw;
    }
    let found = span.x <= span.y && (!own || inward) && hit.x > 0.0 && hit.x < t_max;
    return select(vec2<f32>(INF, 0.0), hit, found);
}

#ifdef HAS_BOXES
// Where the ray enters and leaves the box: (t_in, t_out, face_in, face_out), faces numbered
// 2·axis, + 1 for the face towards −axis.
fn box_span(b: Cuboid, ray: Ray) -> vec4<f32> {
    let o = to_frame(ray.origin - b.origin, b.x_axis, b.y_axis, b.z_axis);
    let d = to_frame(ray.dir, b.x_axis, b.y_axis, b.z_axis);
    let sx = slab_span(b.lo.x, b.hi.x, o.x, d.x);
    let sy = slab_span(b.lo.y, b.hi.y, o.y, d.y);
    let sz = slab_span(b.lo.z, b.hi.z, o.z, d.z);
    var k_in = 0u;
    var t_in = sx.x;
    if sy.x > t_in {
        k_in = 1u;
        t_in = sy.x;
    }
    if sz.x > t_in {
        k_in = 2u;
        t_in = sz.x;
    }
    var k_out = 0u;
    var t_out = sx.y;
    if sy.y < t_out {
        k_out = 1u;
        t_out = sy.y;
    }
    if sz.y < t_out {
        k_out = 2u;
        t_out = sz.y;
    }
    // A ray moving along +axis enters through the −axis face and leaves through the +axis one.
    let face_in = 2u * k_in + select(0u, 1u, d[k_in] > 0.0);
    let face_out = 2u * k_out + select(1u, 0u, d[k_out] > 0.0);
    return vec4<f32>(t_in, t_out, f32(face_in), f32(face_out));
}

// A box hit nearer than t_max: (t, face), t = INF where there is none.
fn hits_box(b: Cuboid, prim_ix: u32, ray: Ray, t_max: f32) -> vec2<f32> {
    return convex_hit(box_span(b, ray), prim_ix == ray.origin_prim_ix, ray.inward, t_max);
}
#endif

#ifdef HAS_CYLINDERS
// Where the line o + t·d (2D, the cylinder's cross-section) lies within `radius` of the axis:
// (t_near, t_far), (INF, -INF) for none; along the axis, all t or none. The stable form of the
// sphere's test: the discriminant from the line's perpendicular offset, the near root from c / q.
fn tube_span(o: vec2<f32>, d: vec2<f32>, radius: f32) -> vec2<f32> {
    let a = dot(d, d);
    let r2 = radius * radius;
    if a == 0.0 {
        return select(vec2<f32>(INF, -INF), vec2<f32>(-INF, INF), dot(o, o) <= r2);
    }
    let s = sqrt(a);
    let e = d / s;
    let b = -dot(o, e);
    let perp = o + b * e;
    let disc = r2 - dot(perp, perp);
    if disc < 0.0 {
        return vec2<f32>(INF, -INF);
    }
    let q = b + select(-1.0, 1.0, b >= 0.0) * sqrt(disc);
    let t0 = select((dot(o, o) - r2) / q, 0.0, q == 0.0);
    return vec2<f32>(min(t0, q), max(t0, q)) / s;
}

// A cylinder hit nearer than t_max: (t, face), faces 0 the tube, 1 the base cap, 2 the top.
fn hits_cylinder(c: Cylinder, prim_ix: u32, ray: Ray, t_max: f32) -> vec2<f32> {
    let o = to_frame(ray.origin - c.origin, c.x_axis, c.axis, c.z_axis);
    let d = to_frame(ray.dir, c.x_axis, c.axis, c.z_axis);
    let tube = tube_span(o.xz, d.xz, c.radius);
    let own = prim_ix == ray.origin_prim_ix;
    if c.open != 0u {
        // The tube alone, each root where it lies between the ends: a ray leaving the tube
        // meets only its other root, ahead of it where it leaves inward.
        let y_near = o.y + tube.x * d.y;
        let y_far = o.y + tube.y * d.y;
        let near_ok = !own && tube.x > 0.0 && tube.x < t_max && y_near >= c.lo && y_near <= c.hi;
        let far_ok = (!own || ray.inward) && tube.y > 0.0 && tube.y < t_max && y_far >= c.lo && y_far <= c.hi;
        return select(select(vec2<f32>(INF, 0.0), vec2<f32>(tube.y, 0.0), far_ok), vec2<f32>(tube.x, 0.0), near_ok);
    }
    // Closed: the tube's span cut by the slab between the caps, a convex solid.
    let caps = slab_span(c.lo, c.hi, o.y, d.y);
    let face_in = select(select(2.0, 1.0, d.y > 0.0), 0.0, tube.x >= caps.x);
    let face_out = select(select(1.0, 2.0, d.y > 0.0), 0.0, tube.y <= caps.y);
    let span = vec4<f32>(max(tube.x, caps.x), min(tube.y, caps.y), face_in, face_out);
    return convex_hit(span, own, ray.inward, t_max);
}
#endif

#ifdef HAS_PLANES
// A hit on the infinite plane nearer than t_max, (t, position in its frame), else t = INF; the
// distance and position measured as a polygon's.
fn hits_plane(plane: Plane, prim_ix: u32, ray: Ray, t_max: f32) -> vec3<f32> {
    let found = plane_hit(plane.origin, plane.normal, plane.u_axis, plane.v_axis, ray);
    let hit = prim_ix != ray.origin_prim_ix && found.x > 0.0 && found.x < t_max;
    return select(vec3<f32>(INF, 0.0, 0.0), found, hit);
}

// The nearest plane hit before `best` (planes are unbounded: outside the BVH, tested apart).
fn closest_plane(ray: Ray, best: Hit) -> Hit {
    var nearest = best;
    for (var i = 0u; i < n_planes; i++) {
        let hit = hits_plane(planes[i], first_plane_ix() + i, ray, nearest.t);
        if hit.x < nearest.t {
            nearest = hit_at(hit.x, first_plane_ix() + i, hit.yz);
        }
    }
    return nearest;
}
#endif

#ifdef HAS_POLYGONS
// Distance to the polygon's plane, and the hit's 2D position in the polygon frame.
fn intersect_plane(poly: Polygon, ray: Ray) -> vec3<f32> {
    return plane_hit(poly.origin, poly.normal, poly.u_axis, poly.v_axis, ray);
}

fn inside_tri(tri: PolyTri, local: vec2<f32>) -> bool {
    let e0 = tri.l0.x * local.x + tri.l0.y * local.y + tri.l0.z;
    let e1 = tri.l1.x * local.x + tri.l1.y * local.y + tri.l1.z;
    let e2 = tri.l2.x * local.x + tri.l2.y * local.y + tri.l2.z;
    return e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0;
}

// Whether `local` lies in the polygon: its bounding box first, then its triangles.
fn inside_polygon(poly: Polygon, local: vec2<f32>) -> bool {
    if any(local < poly.bbox.xy) || any(local > poly.bbox.zw) {
        return false;
    }
#ifdef HAS_POLYGON_TRIS
    return (poly.flags & POLYGON_RECT) != 0u || find_tri(poly, local) != NO_PRIM;
#else
    // Every polygon of the scene is its box: the triangle loop is not even compiled (on lavapipe
    // its mere presence in the intersection loops cost a third of the showcase's trace time).
    return true;
#endif
}

// The triangle of `poly` containing `local`, or NO_PRIM.
fn find_tri(poly: Polygon, local: vec2<f32>) -> u32 {
    for (var k = 0u; k < poly.n_tris; k++) {
        let tri_ix = poly.first_tri_ix + k;
        if inside_tri(poly_tris[tri_ix], local) {
            return tri_ix;
        }
    }
    return NO_PRIM;
}
#endif

// Per-ray set-up of the watertight ray/triangle test (Woop, Benthin and Wald 2013): shear so the
// ray runs along +z of a permuted frame.
struct RayShear {
    k: vec3<u32>,
    s: vec3<f32>,
}

fn ray_shear(dir: vec3<f32>) -> RayShear {
    let a = abs(dir);
    var kz = 2u;
    if a.x > a.y && a.x > a.z {
        kz = 0u;
    } else if a.y > a.z {
        kz = 1u;
    }
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    if dir[kz] < 0.0 {
        let t = kx;
        kx = ky;
        ky = t;
    }
    return RayShear(vec3<u32>(kx, ky, kz), vec3<f32>(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]));
}

#ifdef HAS_TRIANGLES
// The 2D cross product p × q, always evaluated with the same operand order for the same pair of
// points, so an edge shared by two triangles gets exactly opposite values (no cracks, whatever
// the compiler contracts into FMAs).
fn edge_cross(p: vec2<f32>, q: vec2<f32>) -> f32 {
    if p.x < q.x || (p.x == q.x && p.y < q.y) {
        return p.x * q.y - p.y * q.x;
    }
    return -(q.x * p.y - q.y * p.x);
}

// (t, barycentric of v1, barycentric of v2), t = INF on a miss.
fn intersect_triangle(tri: Triangle, tri_prim_ix: u32, ray: Ray, sh: RayShear, t_max: f32) -> vec3<f32> {
    if tri_prim_ix == ray.origin_prim_ix {
        return vec3<f32>(INF, 0.0, 0.0);
    }
    let a3 = tri.v0 - ray.origin;
    let b3 = tri.v1 - ray.origin;
    let c3 = tri.v2 - ray.origin;
    let a = vec2<f32>(a3[sh.k.x] - sh.s.x * a3[sh.k.z], a3[sh.k.y] - sh.s.y * a3[sh.k.z]);
    let b = vec2<f32>(b3[sh.k.x] - sh.s.x * b3[sh.k.z], b3[sh.k.y] - sh.s.y * b3[sh.k.z]);
    let c = vec2<f32>(c3[sh.k.x] - sh.s.x * c3[sh.k.z], c3[sh.k.y] - sh.s.y * c3[sh.k.z]);
    let u = edge_cross(c, b);
    let v = edge_cross(a, c);
    let w = edge_cross(b, a);
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return vec3<f32>(INF, 0.0, 0.0);
    }
    let det = u + v + w;
    if det == 0.0 {
        return vec3<f32>(INF, 0.0, 0.0);
    }
    let t_scaled = u * (sh.s.z * a3[sh.k.z]) + v * (sh.s.z * b3[sh.k.z]) + w * (sh.s.z * c3[sh.k.z]);
    let t = t_scaled / det;
    if !(t > 0.0 && t < t_max) {
        return vec3<f32>(INF, 0.0, 0.0);
    }
    return vec3<f32>(t, v / det, w / det);
}
#endif

// Tests primitive `prim_ix` (in the order of scene::kinds::KINDS) and keeps the nearer hit (the
// BVH's leaves and the ray query's boxes).
fn test_prim(prim_ix: u32, ray: Ray, sh: RayShear, best: ptr<function, Hit>) {
#ifdef HAS_SPHERES
    if prim_ix < end_sphere_ix() {
        let t = intersect_sphere(spheres[prim_ix - first_sphere_ix()], prim_ix, ray);
        if t < (*best).t {
            *best = hit_at(t, prim_ix, vec2<f32>(0.0));
        }
        return;
    }
#endif
#ifdef HAS_POLYGONS
    if prim_ix < end_polygon_ix() {
        let poly = polygons[prim_ix - first_polygon_ix()];
        let plane = intersect_plane(poly, ray);
        // NaN (ray parallel to the plane) fails both comparisons.
        if prim_ix != ray.origin_prim_ix && plane.x > 0.0 && plane.x < (*best).t && inside_polygon(poly, plane.yz) {
            *best = hit_at(plane.x, prim_ix, plane.yz);
        }
        return;
    }
#endif
#ifdef HAS_DISCS
    if prim_ix < end_disc_ix() {
        let hit = hits_disc(discs[prim_ix - first_disc_ix()], prim_ix, ray, (*best).t);
        if hit.x < (*best).t {
            *best = hit_at(hit.x, prim_ix, hit.yz);
        }
        return;
    }
#endif
#ifdef HAS_BOXES
    if prim_ix < end_box_ix() {
        let hit = hits_box(boxes[prim_ix - first_box_ix()], prim_ix, ray, (*best).t);
        if hit.x < (*best).t {
            *best = hit_at(hit.x, prim_ix, vec2<f32>(hit.y, 0.0));
        }
        return;
    }
#endif
#ifdef HAS_CYLINDERS
    if prim_ix < end_cylinder_ix() {
        let hit = hits_cylinder(cylinders[prim_ix - first_cylinder_ix()], prim_ix, ray, (*best).t);
        if hit.x < (*best).t {
            *best = hit_at(hit.x, prim_ix, vec2<f32>(hit.y, 0.0));
        }
        return;
    }
#endif
#ifdef HAS_TRIANGLES
    let hit = intersect_triangle(triangles[prim_ix - first_triangle_ix()], prim_ix, ray, sh, (*best).t);
    if hit.x < (*best).t {
        *best = hit_at(hit.x, prim_ix, hit.yz);
    }
#endif
}

#ifdef HAS_BVH
// 1 / d with zero components replaced by a tiny value of the same sign (no 1 / 0); `slab`
// decides those axes by the origin alone.
fn safe_inv(d: vec3<f32>) -> vec3<f32> {
    let tiny = vec3<f32>(1e-30);
    return 1.0 / select(d, select(-tiny, tiny, d >= vec3<f32>(0.0)), abs(d) < tiny);
}

// Entry distance of the ray into a node's box, or INF; the exit is widened by 2 ulps
// (Ize 2013) so rounding cannot drop a box the ray grazes. On an axis the ray does not move
// along (`flat`), it is inside the slab for all t exactly when its origin is, boundary included:
// a ray running along a box face is never culled.
fn slab(lo: vec3<f32>, hi: vec3<f32>, origin: vec3<f32>, inv: vec3<f32>, flat: vec3<bool>, t_max: f32) -> f32 {
    let t0 = (lo - origin) * inv;
    let t1 = (hi - origin) * inv;
    let inside = (origin >= lo) & (origin <= hi);
    let near = select(min(t0, t1), select(vec3<f32>(INF), vec3<f32>(-INF), inside), flat);
    let far = select(max(t0, t1), select(vec3<f32>(-INF), vec3<f32>(INF), inside), flat);
    let t_in = max(max(near.x, near.y), max(near.z, 0.0));
    let t_out = min(min(far.x, far.y), far.z) * 1.00000024;
    return select(INF, t_in, t_in <= t_out && t_in < t_max);
}

// Walks the BVH near child first; `any` stops at the first hit closer than t_max. Two loops
// ("while-while", Aila & Laine 2009): a ray descends inner nodes until it stands on a leaf, and
// the leaves are tested after, so lanes of one SIMD batch run the leaf code together instead of
// alternating inner and leaf work every iteration. The stack holds child links.
#ifdef HAS_WORKGROUP_BVH_STACK
// Workgroup memory on CPU adapters, like the ray stack (see trace.wgsl): each invocation owns
// BVH_STACK_SIZE links from `bvh_stack_base`, 16 KiB per workgroup.
var<workgroup> bvh_stack: array<u32, WORKGROUP_SIZE * BVH_STACK_SIZE>;
var<private> bvh_stack_base: u32;
#endif

#ifdef HAS_INSTANCES
// `ray` in the frame of instance `inst_ix`: the origin and direction turned by its inverse (the
// direction not renormalised, so t is the world ray's); it leaves the triangle it left only if
// it left it in this instance.
fn instance_ray(inst_ix: u32, ray: Ray) -> Ray {
    let m = instances[inst_ix].to_object;
    let o = vec4<f32>(ray.origin, 1.0);
    let d = vec4<f32>(ray.dir, 0.0);
    let own = ray.origin_instance_ix == inst_ix;
    return ray_leaving(vec3<f32>(dot(m[0], o), dot(m[1], o), dot(m[2], o)), vec3<f32>(dot(m[0], d), dot(m[1], d), dot(m[2], d)), select(NO_PRIM, ray.origin_prim_ix, own), inst_ix, ray.inward);
}
#endif

fn bvh_trace(ray: Ray, t_max: f32, any: bool) -> Hit {
    var best = hit_at(t_max, NO_PRIM, vec2<f32>(0.0));
    // The ray in the frame being walked: the world's, or an instance's (HAS_INSTANCES).
    var cur = ray;
    let world_inv = safe_inv(ray.dir);
    let world_flat = ray.dir == vec3<f32>(0.0);
    let world_sh = ray_shear(ray.dir);
    var inv = world_inv;
    var flat = world_flat;
    var sh = world_sh;
#ifdef HAS_INSTANCES
    var cur_instance = NO_INSTANCE;
#endif
#ifndef HAS_WORKGROUP_BVH_STACK
    var bvh_stack: array<u32, BVH_STACK_SIZE>;
    let bvh_stack_base = 0u;
#endif
    var n_stack = 0u;
    var link = 0u;
    loop {
        while (link & BVH_LEAF) == 0u {
            let node = bvh_nodes[link];
            let o = bitcast<vec3<f32>>(node.frame.xyz);
            let flags = node.frame.w;
            let step = bitcast<vec3<f32>>(((vec3<u32>(flags) >> vec3<u32>(0u, 8u, 16u)) & vec3<u32>(255u)) << vec3<u32>(23u));
            let q = node.q.xyz;
            let byte = vec3<u32>(255u);
            let t_l = slab(o + vec3<f32>(q & byte) * step, o + vec3<f32>((q >> vec3<u32>(8u)) & byte) * step, cur.origin, inv, flat, best.t);
            let t_r = slab(o + vec3<f32>((q >> vec3<u32>(16u)) & byte) * step, o + vec3<f32>(q >> vec3<u32>(24u)) * step, cur.origin, inv, flat, best.t);
            // The children's links (twin: child_links in src/bvh.rs).
            let count_l = (flags >> BVH_COUNT_L_SHIFT) & 7u;
            let count_r = (flags >> BVH_COUNT_R_SHIFT) & 7u;
            let left_leaf = (flags & BVH_LEFT_LEAF) != 0u;
            let right_leaf = (flags & BVH_RIGHT_LEAF) != 0u;
            let first = node.q.w;
            let link_l = select(link + 1u, BVH_LEAF | (count_l << BVH_LEAF_COUNT_SHIFT) | first, left_leaf);
            let link_r = select(
                select(first, link + 1u, left_leaf),
                BVH_LEAF | (count_r << BVH_LEAF_COUNT_SHIFT) | (first + select(0u, count_l, left_leaf)),
                right_leaf
            );
            if t_l < INF || t_r < INF {
                let left_first = t_l <= t_r;
                link = select(link_r, link_l, left_first);
                if t_l < INF && t_r < INF {
                    if n_stack < BVH_STACK_SIZE {
                        bvh_stack[bvh_stack_base + n_stack] = select(link_l, link_r, left_first);
                        n_stack += 1u;
                    } else {
                        n_bvh_overflow += 1u;
                    }
                }
            } else {
                if n_stack == 0u {
                    return best;
                }
                n_stack -= 1u;
                link = bvh_stack[bvh_stack_base + n_stack];
            }
        }
#ifdef HAS_INSTANCES
        // Into an instance: the way back (BVH_EXIT) below its nodes on the stack, then its root
        // in its frame; back: the world's ray again.
        if link >= BVH_EXIT {
            if link >= BVH_ENTER {
                if n_stack < BVH_STACK_SIZE {
                    bvh_stack[bvh_stack_base + n_stack] = BVH_EXIT;
                    n_stack += 1u;
                    cur_instance = link & BVH_LEAF_FIRST_MASK;
                    cur = instance_ray(cur_instance, ray);
                    inv = safe_inv(cur.dir);
                    flat = cur.dir == vec3<f32>(0.0);
                    sh = ray_shear(cur.dir);
                    link = instances[cur_instance].root;
                    continue;
                }
                n_bvh_overflow += 1u;
            } else {
                cur = ray;
                cur_instance = NO_INSTANCE;
                inv = world_inv;
                flat = world_flat;
                sh = world_sh;
            }
            if n_stack == 0u {
                break;
            }
            n_stack -= 1u;
            link = bvh_stack[bvh_stack_base + n_stack];
            continue;
        }
#endif
        let first = link & BVH_LEAF_FIRST_MASK;
        let count = (link >> BVH_LEAF_COUNT_SHIFT) & 15u;
        for (var k = 0u; k < count; k++) {
            let entry = bvh_prims[first + k];
#ifdef HAS_INSTANCES
            // An instance is entered after this leaf (its link pushed, popped next).
            if entry >= PRIM_INSTANCE {
                if n_stack < BVH_STACK_SIZE {
                    bvh_stack[bvh_stack_base + n_stack] = BVH_ENTER | (entry & BVH_LEAF_FIRST_MASK);
                    n_stack += 1u;
                } else {
                    n_bvh_overflow += 1u;
                }
                continue;
            }
            let before = best.t;
#endif
            test_prim(entry, cur, sh, &best);
#ifdef HAS_INSTANCES
            if best.t < before {
                best.instance_ix = cur_instance;
            }
#endif
        }
        if any && best.prim_ix != NO_PRIM {
            return best;
        }
        if n_stack == 0u {
            break;
        }
        n_stack -= 1u;
        link = bvh_stack[bvh_stack_base + n_stack];
    }
    return best;
}
#endif

#ifdef HAS_RAY_QUERY
// The nearest hit before t_max through the driver's acceleration structure, or the first one
// found (`any`, shadow rays). Boxes are candidates that gpurt's own test decides (its offsets
// and error bounds unchanged); triangles are decided by the driver's test, reported as
// candidates (the geometry is not opaque) so that a ray never meets the triangle it leaves.
fn query_trace(ray: Ray, t_max: f32, any: bool) -> Hit {
    var best = hit_at(t_max, NO_PRIM, vec2<f32>(0.0));
    let sh = ray_shear(ray.dir);
    var rq: ray_query;
    let flags = select(0u, RAY_FLAG_TERMINATE_ON_FIRST_HIT, any);
    rayQueryInitialize(&rq, accel, RayDesc(flags, 0xFFu, 0.0, t_max, ray.origin, ray.dir));
    while rayQueryProceed(&rq) {
        let c = rayQueryGetCandidateIntersection(&rq);
        if c.kind == RAY_QUERY_INTERSECTION_AABB {
            let prim_ix = accel_prims[c.primitive_index];
            test_prim(prim_ix, ray, sh, &best);
            if best.prim_ix == prim_ix {
                // Through a `let`: naga 30 emits a load in the call's argument after the call
                // (tests/ray_queries.rs, `naga_emits_a_generated_hits_distance_late`).
                let t = best.t;
                rayQueryGenerateIntersection(&rq, t);
            }
        } else {
#ifdef HAS_TRIANGLES
#ifdef HAS_INSTANCES
            // The world's triangles are instanced with custom data 0, instance i with i + 1: the
            // instance is custom data - 1, and the world's 0 - 1 wraps to NO_INSTANCE.
            let inst_ix = c.instance_custom_data - 1u;
            var prim_ix = accel_prims[first_triangle_ix() + c.primitive_index];
            if inst_ix != NO_INSTANCE {
                prim_ix = accel_prims[instances[inst_ix].accel_first + c.primitive_index];
            }
            let own = prim_ix == ray.origin_prim_ix && inst_ix == ray.origin_instance_ix;
            if !own && c.t > 0.0 && c.t < best.t {
                best = hit_at(c.t, prim_ix, c.barycentrics);
                best.instance_ix = inst_ix;
                rayQueryConfirmIntersection(&rq);
            }
#else
            let prim_ix = accel_prims[first_triangle_ix() + c.primitive_index];
            if prim_ix != ray.origin_prim_ix && c.t > 0.0 && c.t < best.t {
                best = hit_at(c.t, prim_ix, c.barycentrics);
                rayQueryConfirmIntersection(&rq);
            }
#endif
#endif
        }
    }
    return best;
}
#endif

// The closest hit from what an acceleration structure found of the bounded primitives, and
// the planes, which none of them holds.
fn with_planes(found: Hit, ray: Ray) -> Hit {
    var best = found;
    best.t = select(INF, found.t, found.prim_ix != NO_PRIM);
#ifdef HAS_PLANES
    return closest_plane(ray, best);
#else
    return best;
#endif
}

fn closest_hit(ray: Ray) -> Hit {
#ifdef HAS_RAY_QUERY
    return with_planes(query_trace(ray, INF, false), ray);
#else
#ifdef HAS_BVH
    return with_planes(bvh_trace(ray, INF, false), ray);
#else
    var best = hit_at(INF, NO_PRIM, vec2<f32>(0.0));
#ifdef HAS_SPHERES
    for (var i = 0u; i < n_spheres; i++) {
        let t = intersect_sphere(spheres[i], first_sphere_ix() + i, ray);
        if t < best.t {
            best = hit_at(t, i, vec2<f32>(0.0));
        }
    }
#endif
#ifdef HAS_POLYGONS
    for (var i = 0u; i < n_polygons; i++) {
        let prim_ix = first_polygon_ix() + i;
        let poly = polygons[i];
        let plane = intersect_plane(poly, ray);
        // NaN (ray parallel to the plane) fails both comparisons.
        if prim_ix != ray.origin_prim_ix && plane.x > 0.0 && plane.x < best.t && inside_polygon(poly, plane.yz) {
            best = hit_at(plane.x, prim_ix, plane.yz);
        }
    }
#endif
#ifdef HAS_DISCS
    for (var i = 0u; i < n_discs; i++) {
        let prim_ix = first_disc_ix() + i;
        let hit = hits_disc(discs[i], prim_ix, ray, best.t);
        if hit.x < best.t {
            best = hit_at(hit.x, prim_ix, hit.yz);
        }
    }
#endif
#ifdef HAS_BOXES
    for (var i = 0u; i < n_boxes; i++) {
        let prim_ix = first_box_ix() + i;
        let hit = hits_box(boxes[i], prim_ix, ray, best.t);
        if hit.x < best.t {
            best = hit_at(hit.x, prim_ix, vec2<f32>(hit.y, 0.0));
        }
    }
#endif
#ifdef HAS_CYLINDERS
    for (var i = 0u; i < n_cylinders; i++) {
        let prim_ix = first_cylinder_ix() + i;
        let hit = hits_cylinder(cylinders[i], prim_ix, ray, best.t);
        if hit.x < best.t {
            best = hit_at(hit.x, prim_ix, vec2<f32>(hit.y, 0.0));
        }
    }
#endif
#ifdef HAS_TRIANGLES
    let sh = ray_shear(ray.dir);
    for (var i = 0u; i < n_triangles; i++) {
        let prim_ix = first_triangle_ix() + i;
        let hit = intersect_triangle(triangles[i], prim_ix, ray, sh, best.t);
        if hit.x < best.t {
            best = hit_at(hit.x, prim_ix, hit.yz);
        }
    }
#endif
#ifdef HAS_PLANES
    best = closest_plane(ray, best);
#endif
    return best;
#endif
#endif
}

// Whether anything blocks `ray` before distance t_max (shadow rays stop at the first hit).
fn any_hit(ray: Ray, t_max: f32) -> bool {
#ifdef HAS_PLANES
    for (var i = 0u; i < n_planes; i++) {
        if hits_plane(planes[i], first_plane_ix() + i, ray, t_max).x < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_RAY_QUERY
    return query_trace(ray, t_max, true).prim_ix != NO_PRIM;
#else
#ifdef HAS_BVH
    return bvh_trace(ray, t_max, true).prim_ix != NO_PRIM;
#else
#ifdef HAS_SPHERES
    for (var i = 0u; i < n_spheres; i++) {
        if intersect_sphere(spheres[i], first_sphere_ix() + i, ray) < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_POLYGONS
    for (var i = 0u; i < n_polygons; i++) {
        let poly = polygons[i];
        let plane = intersect_plane(poly, ray);
        if first_polygon_ix() + i != ray.origin_prim_ix && plane.x > 0.0 && plane.x < t_max && inside_polygon(poly, plane.yz) {
            return true;
        }
    }
#endif
#ifdef HAS_DISCS
    for (var i = 0u; i < n_discs; i++) {
        if hits_disc(discs[i], first_disc_ix() + i, ray, t_max).x < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_BOXES
    for (var i = 0u; i < n_boxes; i++) {
        if hits_box(boxes[i], first_box_ix() + i, ray, t_max).x < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_CYLINDERS
    for (var i = 0u; i < n_cylinders; i++) {
        if hits_cylinder(cylinders[i], first_cylinder_ix() + i, ray, t_max).x < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_TRIANGLES
    let sh = ray_shear(ray.dir);
    for (var i = 0u; i < n_triangles; i++) {
        if intersect_triangle(triangles[i], first_triangle_ix() + i, ray, sh, t_max).x < t_max {
            return true;
        }
    }
#endif
    return false;
#endif
#endif
}
