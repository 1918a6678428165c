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

#ifdef HAS_POLYGONS
// Distance to the polygon's plane, and the hit's 2D position in the polygon frame.
fn intersect_plane(poly: Polygon, ray: Ray) -> vec3<f32> {
    let denom = dot(ray.dir, poly.normal);
    let rel = ray.origin - poly.origin;
    let t = -dot(rel, poly.normal) / denom;
    let q = rel + t * ray.dir;
    return vec3<f32>(t, dot(q, poly.u_axis), dot(q, poly.v_axis));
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
    return (poly.flags & POLYGON_RECT) != 0u || find_tri(poly, local) != NO_PRIM;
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

fn closest_hit(ray: Ray) -> Hit {
    var best = Hit(INF, NO_PRIM, vec2<f32>(0.0));
#ifdef HAS_SPHERES
    for (var i = 0u; i < n_spheres; i++) {
        let t = intersect_sphere(spheres[i], i, ray);
        if t < best.t {
            best = Hit(t, i, vec2<f32>(0.0));
        }
    }
#endif
#ifdef HAS_POLYGONS
    for (var i = 0u; i < n_polygons; i++) {
        let prim_ix = n_spheres + i;
        let poly = polygons[i];
        let plane = intersect_plane(poly, ray);
        // NaN (ray parallel to the plane) fails both comparisons.
        if prim_ix != ray.origin_prim_ix && plane.x > 0.0 && plane.x < best.t && inside_polygon(poly, plane.yz) {
            best = Hit(plane.x, prim_ix, plane.yz);
        }
    }
#endif
    return best;
}

// Whether anything blocks `ray` before distance t_max (shadow rays stop at the first hit).
fn any_hit(ray: Ray, t_max: f32) -> bool {
#ifdef HAS_SPHERES
    for (var i = 0u; i < n_spheres; i++) {
        if intersect_sphere(spheres[i], i, ray) < t_max {
            return true;
        }
    }
#endif
#ifdef HAS_POLYGONS
    for (var i = 0u; i < n_polygons; i++) {
        let poly = polygons[i];
        let plane = intersect_plane(poly, ray);
        if n_spheres + i != ray.origin_prim_ix && plane.x > 0.0 && plane.x < t_max && inside_polygon(poly, plane.yz) {
            return true;
        }
    }
#endif
    return false;
}
