// shade.wgsl — surface data at a hit, texture lookup, Phong, Fresnel and spawned-ray offsets.

struct Surface {
    p: vec3<f32>,
    // Geometric normal: outward for spheres, the winding normal for polygons and triangles.
    n: vec3<f32>,
    // Shading normal: interpolated over smooth triangles, else the geometric normal.
    ns: vec3<f32>,
    prim_ix: u32,
    material_ix: u32,
    // Position in a polygon's 2D frame.
    local: vec2<f32>,
    // A mesh triangle's edges v1 - v0 and v2 - v0 (zero elsewhere), for its texture footprint.
    edge1: vec3<f32>,
    edge2: vec3<f32>,
    // Per coordinate, the sum of the magnitudes of the terms `p` was computed from: its rounding
    // error is a few f32 ulps of this (pbrt-v4's per-intersection error bounds).
    err: vec3<f32>,
}

// Moves a spawned ray's origin off the surface along n by OFFSET_ERR times the hit's own error
// magnitude projected on n: the offset follows the hit and its primitive, not the scene, so one
// scene can hold a 1e-4 sphere on a 1e4 floor lit from far away.
fn offset_ray(p: vec3<f32>, n: vec3<f32>, err: vec3<f32>) -> vec3<f32> {
    return p + (OFFSET_ERR * dot(abs(n), err)) * n;
}

// A flat primitive's hit at `local` in its frame (origin, u_axis, v_axis): on the plane by
// construction, whatever error the ray parameter carries (polygons, discs, planes).
fn flat_surface(surf: ptr<function, Surface>, origin: vec3<f32>, normal: vec3<f32>, u_axis: vec3<f32>, v_axis: vec3<f32>, material_ix: u32) {
    let local = (*surf).local;
    (*surf).p = origin + local.x * u_axis + local.y * v_axis;
    (*surf).err = abs(origin) + abs(local.x * u_axis) + abs(local.y * v_axis);
    (*surf).n = normal;
    (*surf).ns = normal;
    (*surf).material_ix = material_ix;
}

#ifdef HAS_BOXES
// A box's hit on face `surf.local.x` (see box_span), placed on that face's plane and within the
// box, whatever error the ray parameter carries.
fn box_surface(surf: ptr<function, Surface>, b: Cuboid, ray: Ray, t: f32) {
    let face = u32((*surf).local.x);
    let k = face / 2u;
    let outward = (face & 1u) == 0u;
    let o = to_frame(ray.origin - b.origin, b.x_axis, b.y_axis, b.z_axis);
    let d = to_frame(ray.dir, b.x_axis, b.y_axis, b.z_axis);
    var q = clamp(o + t * d, b.lo, b.hi);
    q[k] = select(b.lo[k], b.hi[k], outward);
    (*surf).p = b.origin + q.x * b.x_axis + q.y * b.y_axis + q.z * b.z_axis;
    (*surf).err = abs(b.origin) + abs(q.x * b.x_axis) + abs(q.y * b.y_axis) + abs(q.z * b.z_axis);
    let axis = select(select(b.z_axis, b.y_axis, k == 1u), b.x_axis, k == 0u);
    (*surf).n = select(-axis, axis, outward);
    (*surf).ns = (*surf).n;
    (*surf).material_ix = b.material_ix;
}
#endif

#ifdef HAS_CYLINDERS
// A cylinder's hit on face `surf.local.x` (0 the tube, 1 the base cap, 2 the top), projected
// onto it: at `radius` from the axis on the tube (as a sphere's onto the sphere), on the cap's
// plane and within its disc on a cap.
fn cylinder_surface(surf: ptr<function, Surface>, c: Cylinder, ray: Ray, t: f32) {
    let face = u32((*surf).local.x);
    let o = to_frame(ray.origin - c.origin, c.x_axis, c.axis, c.z_axis);
    let d = to_frame(ray.dir, c.x_axis, c.axis, c.z_axis);
    var q = o + t * d;
    let r_hit = length(q.xz);
    if face == 0u {
        let radial = select(q.xz / r_hit, vec2<f32>(1.0, 0.0), !(r_hit > 0.0));
        let n = normalize(radial.x * c.x_axis + radial.y * c.z_axis);
        let y = clamp(q.y, c.lo, c.hi);
        (*surf).p = c.origin + c.radius * n + y * c.axis;
        (*surf).err = abs(c.origin) + c.radius * abs(n) + abs(y * c.axis);
        (*surf).n = n;
    } else {
        let y = select(c.lo, c.hi, face == 2u);
        let xz = q.xz * min(1.0, c.radius / r_hit);
        (*surf).p = c.origin + xz.x * c.x_axis + y * c.axis + xz.y * c.z_axis;
        (*surf).err = abs(c.origin) + abs(xz.x * c.x_axis) + abs(y * c.axis) + abs(xz.y * c.z_axis);
        (*surf).n = select(-c.axis, c.axis, face == 2u);
    }
    (*surf).ns = (*surf).n;
    (*surf).material_ix = c.material_ix;
}
#endif

fn surface_at(ray: Ray, hit: Hit) -> Surface {
    var surf: Surface;
    surf.prim_ix = hit.prim_ix;
    surf.local = hit.local;
#ifdef HAS_SPHERES
    if hit.prim_ix < end_sphere_ix() {
        let s = spheres[hit.prim_ix - first_sphere_ix()];
        let n = normalize(ray.origin + hit.t * ray.dir - s.center);
        surf.n = n;
        surf.ns = n;
        // Re-projecting onto the sphere removes the error the ray parameter carries.
        surf.p = s.center + s.radius * n;
        surf.err = abs(s.center) + s.radius * abs(n);
        surf.material_ix = s.material_ix;
        return surf;
    }
#endif
#ifdef HAS_POLYGONS
    if hit.prim_ix < end_polygon_ix() {
        let poly = polygons[hit.prim_ix - first_polygon_ix()];
        flat_surface(&surf, poly.origin, poly.normal, poly.u_axis, poly.v_axis, poly.material_ix);
        return surf;
    }
#endif
#ifdef HAS_DISCS
    if hit.prim_ix < end_disc_ix() {
        let disc = discs[hit.prim_ix - first_disc_ix()];
        flat_surface(&surf, disc.origin, disc.normal, disc.u_axis, disc.v_axis, disc.material_ix);
        return surf;
    }
#endif
#ifdef HAS_BOXES
    if hit.prim_ix < end_box_ix() {
        box_surface(&surf, boxes[hit.prim_ix - first_box_ix()], ray, hit.t);
        return surf;
    }
#endif
#ifdef HAS_CYLINDERS
    if hit.prim_ix < end_cylinder_ix() {
        cylinder_surface(&surf, cylinders[hit.prim_ix - first_cylinder_ix()], ray, hit.t);
        return surf;
    }
#endif
#ifdef HAS_PLANES
    if hit.prim_ix >= first_plane_ix() {
        let plane = planes[hit.prim_ix - first_plane_ix()];
        flat_surface(&surf, plane.origin, plane.normal, plane.u_axis, plane.v_axis, plane.material_ix);
        return surf;
    }
#endif
#ifdef HAS_TRIANGLES
    let tri_ix = hit.prim_ix - first_triangle_ix();
    var tri = triangles[tri_ix];
    let shade = tri_shades[tri_ix];
    var n0 = shade.n0;
    var n1 = shade.n1;
    var n2 = shade.n2;
    var winding = cross(tri.v1 - tri.v0, tri.v2 - tri.v0);
#ifdef HAS_INSTANCES
    // An instance's triangle, placed: its corners and normals in the world, and the error
    // the placing adds (instance_err). Its winding normal is taken in the mesh's frame and
    // turned like a normal: no underflow for a tiny instance's triangle, and outward under a
    // mirroring transform too (M^-T (e1 × e2) = (M e1 × M e2) / det M).
    var placed_err = vec3<f32>(0.0);
    if hit.instance_ix != NO_INSTANCE {
        let inst = instances[hit.instance_ix];
        placed_err = instance_err(inst, tri, hit.local);
        winding = place_normal(inst, winding);
        tri.v0 = place_point(inst, tri.v0);
        tri.v1 = place_point(inst, tri.v1);
        tri.v2 = place_point(inst, tri.v2);
        n0 = place_normal(inst, n0);
        n1 = place_normal(inst, n1);
        n2 = place_normal(inst, n2);
        tri.material_ix = select(inst.material_ix, tri.material_ix, inst.material_ix == NO_MATERIAL);
    }
#endif
    let b0 = 1.0 - hit.local.x - hit.local.y;
    // From the barycentrics: on the triangle's plane, whatever error the ray parameter carries.
    surf.p = b0 * tri.v0 + hit.local.x * tri.v1 + hit.local.y * tri.v2;
    surf.err = abs(b0 * tri.v0) + abs(hit.local.x * tri.v1) + abs(hit.local.y * tri.v2);
    surf.edge1 = tri.v1 - tri.v0;
    surf.edge2 = tri.v2 - tri.v0;
    surf.n = normalize(winding);
#ifdef HAS_INSTANCES
    surf.err += placed_err;
#endif
    let ns = b0 * n0 + hit.local.x * n1 + hit.local.y * n2;
    surf.ns = select(surf.n, normalize(ns), dot(ns, ns) > 0.0);
    surf.material_ix = tri.material_ix;
#endif
    return surf;
}

#ifdef HAS_INSTANCES
// Point p of an instance's mesh in the world (camera-relative).
fn place_point(inst: Instance, p: vec3<f32>) -> vec3<f32> {
    let h = vec4<f32>(p, 1.0);
    return vec3<f32>(dot(inst.to_world[0], h), dot(inst.to_world[1], h), dot(inst.to_world[2], h));
}

// A normal of an instance's mesh in the world: by the inverse's transpose, renormalised.
fn place_normal(inst: Instance, n: vec3<f32>) -> vec3<f32> {
    let m = inst.to_object;
    let w = m[0].xyz * n.x + m[1].xyz * n.y + m[2].xyz * n.z;
    return select(w, normalize(w), dot(w, w) > 0.0);
}

// The error magnitude that placing a triangle's corners adds to its hit point at barycentrics
// `local` (v1, v2): per corner the placed point's terms |m_r · p| and |t_r| (pbrt-v4's
// transformed-point error), weighted as the corners are.
fn instance_err(inst: Instance, tri: Triangle, local: vec2<f32>) -> vec3<f32> {
    let b = vec3<f32>(1.0 - local.x - local.y, local.x, local.y);
    var e = vec3<f32>(0.0);
    for (var r = 0u; r < 3u; r++) {
        let m = abs(inst.to_world[r]);
        let per = vec3<f32>(dot(m.xyz, abs(tri.v0)), dot(m.xyz, abs(tri.v1)), dot(m.xyz, abs(tri.v2))) + m.w;
        e[r] = dot(abs(b), per);
    }
    return e;
}
#endif

#ifdef HAS_TEXTURES
// v rotated by the unit quaternion q.
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

// The ray cone's footprint on a surface with normal n, as two world-space axes (full widths):
// `width` across the plane of incidence, and width / |cos i| along the surface towards the ray.
struct Footprint {
    across: vec3<f32>,
    along: vec3<f32>,
}

fn cone_footprint(dir: vec3<f32>, n: vec3<f32>, width: f32) -> Footprint {
    var across = cross(dir, n);
    if dot(across, across) < 1e-12 {
        // Head-on the footprint is round: any tangent will do.
        across = cross(n, select(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), abs(n.x) > 0.5));
    }
    across = normalize(across);
    let along = cross(n, across);
    return Footprint(width * across, (width / max(abs(dot(dir, n)), 1e-6)) * along);
}

// Texture coordinates and the footprint's two axes mapped into uv by the surface's own mapping;
// `clamp_v` where v ends at the texture's edges instead of repeating (a sphere's poles).
struct TexCoord {
    uv: vec2<f32>,
    across: vec2<f32>,
    along: vec2<f32>,
    clamp_v: bool,
}

#ifdef HAS_BOXES
// A box face's planar mapping, the disc rule in the box's frame: v along the box's +y (+z on
// its top and bottom, the faces k = 1), u = v × normal, so u runs along ±axis ua, v along +axis
// va, and each face reads upright and unmirrored from outside.
fn box_uv(b: Cuboid, surf: Surface, fp: Footprint) -> TexCoord {
    let q = to_frame(surf.p - b.origin, b.x_axis, b.y_axis, b.z_axis);
    let face = u32(surf.local.x);
    let k = face / 2u;
    let ua = select(0u, 2u, k == 0u);
    let va = select(1u, 2u, k == 1u);
    let u_plus = (k == 2u) == ((face & 1u) == 0u);
    let u_sign = select(-1.0, 1.0, u_plus);
    let u = select(b.uv_hi[ua] - b.uv_mul[ua] * q[ua], b.uv_lo[ua] + b.uv_mul[ua] * q[ua], u_plus);
    let v = b.uv_lo[va] + b.uv_mul[va] * q[va];
    let fa = to_frame(fp.across, b.x_axis, b.y_axis, b.z_axis);
    let fb = to_frame(fp.along, b.x_axis, b.y_axis, b.z_axis);
    let mu = u_sign * b.uv_mul[ua];
    let mv = b.uv_mul[va];
    return TexCoord(vec2<f32>(u, v), vec2<f32>(mu * fa[ua], mv * fa[va]), vec2<f32>(mu * fb[ua], mv * fb[va]), false);
}
#endif

#ifdef HAS_CYLINDERS
// A cylinder's mapping: on the tube, the sphere's longitude about the axis (centre column
// towards −z_axis) and v from base (0) to cap (1), clamped there; on a cap, the image spanning it.
fn cylinder_uv(c: Cylinder, surf: Surface, fp: Footprint) -> TexCoord {
    let q = to_frame(surf.p - c.origin, c.x_axis, c.axis, c.z_axis);
    let fa = to_frame(fp.across, c.x_axis, c.axis, c.z_axis);
    let fb = to_frame(fp.along, c.x_axis, c.axis, c.z_axis);
    let face = u32(surf.local.x);
    if face == 0u {
        let uv = vec2<f32>(0.5 + atan2(-q.x, -q.z) / (2.0 * PI), c.v_origin + q.y * c.inv_len);
        // u's gradient per unit of length around the tube, v's along it.
        let grad_u = vec2<f32>(q.z, -q.x) / (2.0 * PI * c.radius * c.radius);
        let across = vec2<f32>(dot(grad_u, fa.xz), fa.y * c.inv_len);
        let along = vec2<f32>(dot(grad_u, fb.xz), fb.y * c.inv_len);
        return TexCoord(uv, across, along, true);
    }
    let sign = select(-1.0, 1.0, face == 2u);
    let m = 0.5 / c.radius;
    let to_uv = mat2x2<f32>(sign * m * c.cap_u.x, m * c.cap_v.x, sign * m * c.cap_u.y, m * c.cap_v.y);
    return TexCoord(vec2<f32>(0.5) + to_uv * q.xz, to_uv * fa.xz, to_uv * fb.xz, false);
}
#endif

// Texture coordinates, computed only for textured materials, with the footprint in uv.
fn surface_uv(surf: Surface, fp: Footprint) -> TexCoord {
#ifdef HAS_SPHERES
    if surf.prim_ix < end_sphere_ix() {
        let sphere = spheres[surf.prim_ix - first_sphere_ix()];
        let d = quat_rotate(sphere.frame, surf.n);
        // Centre column towards -z, seen unmirrored from outside; the polar angle from atan2, not
        // asin(y): asin is ill-conditioned at the poles, and lavapipe's f32 asin there moved the
        // globe's converging grid lines by a texel.
        let sin_polar = length(d.xz);
        let uv = vec2<f32>(0.5 + atan2(-d.x, -d.z) / (2.0 * PI), 1.0 - atan2(sin_polar, d.y) / PI);
        // The gradients of u and v per unit of length on the sphere, in its texture frame: u's
        // grows as 1 / sin θ towards a pole, where clamp_period bounds what it spans.
        let s = max(sin_polar, 1e-6);
        let grad_u = vec3<f32>(d.z, 0.0, -d.x) / (2.0 * PI * sphere.radius * s * s);
        let grad_v = vec3<f32>(d.x * d.y / s, -s, d.z * d.y / s) / (-PI * sphere.radius);
        let across = quat_rotate(sphere.frame, fp.across);
        let along = quat_rotate(sphere.frame, fp.along);
        return TexCoord(uv, vec2<f32>(dot(grad_u, across), dot(grad_v, across)), vec2<f32>(dot(grad_u, along), dot(grad_v, along)), true);
    }
#endif
#ifdef HAS_PLANES
    if surf.prim_ix >= first_plane_ix() {
        let plane = planes[surf.prim_ix - first_plane_ix()];
        let uv = plane.uv_scale * surf.local + vec2<f32>(plane.uv_offset_u, plane.uv_offset_v);
        let across = plane.uv_scale * vec2<f32>(dot(fp.across, plane.u_axis), dot(fp.across, plane.v_axis));
        let along = plane.uv_scale * vec2<f32>(dot(fp.along, plane.u_axis), dot(fp.along, plane.v_axis));
        return TexCoord(uv, across, along, false);
    }
#endif
#ifdef HAS_TRIANGLES
    if surf.prim_ix >= first_triangle_ix() {
        let shade = tri_shades[surf.prim_ix - first_triangle_ix()];
        let uv = (1.0 - surf.local.x - surf.local.y) * shade.uv01.xy + surf.local.x * shade.uv01.zw + surf.local.y * shade.uv2;
        // A tangent vector a = x·edge1 + y·edge2 has x = a·(edge2 × n) / |edge1 × edge2| and
        // y = a·(n × edge1) / |edge1 × edge2| (no Gram determinant, which would underflow on
        // small triangles), and moves uv by x·(uv1 - uv0) + y·(uv2 - uv0).
        let inv_area2 = 1.0 / dot(surf.n, cross(surf.edge1, surf.edge2));
        let dual1 = cross(surf.edge2, surf.n) * inv_area2;
        let dual2 = cross(surf.n, surf.edge1) * inv_area2;
        let duv1 = shade.uv01.zw - shade.uv01.xy;
        let duv2 = shade.uv2 - shade.uv01.xy;
        let xa = dot(fp.across, dual1);
        let ya = dot(fp.across, dual2);
        let xb = dot(fp.along, dual1);
        let yb = dot(fp.along, dual2);
        return TexCoord(uv, xa * duv1 + ya * duv2, xb * duv1 + yb * duv2, false);
    }
#endif
#ifdef HAS_CYLINDERS
    if surf.prim_ix >= first_cylinder_ix() {
        return cylinder_uv(cylinders[surf.prim_ix - first_cylinder_ix()], surf, fp);
    }
#endif
#ifdef HAS_BOXES
    if surf.prim_ix >= first_box_ix() {
        return box_uv(boxes[surf.prim_ix - first_box_ix()], surf, fp);
    }
#endif
#ifdef HAS_DISCS
    if surf.prim_ix >= first_disc_ix() {
        let disc = discs[surf.prim_ix - first_disc_ix()];
        let uv = disc.uv_offset + disc.uv_mul * (surf.local - disc.center);
        let across = disc.uv_mul * vec2<f32>(dot(fp.across, disc.u_axis), dot(fp.across, disc.v_axis));
        let along = disc.uv_mul * vec2<f32>(dot(fp.along, disc.u_axis), dot(fp.along, disc.v_axis));
        return TexCoord(uv, across, along, false);
    }
#endif
#ifdef HAS_POLYGONS
    let poly = polygons[surf.prim_ix - first_polygon_ix()];
    // Where uv is affine over the whole polygon (planar mapping), the first triangle's
    // interpolation holds everywhere; otherwise interpolate over the triangle holding the hit
    // (the first if rounding puts a border hit outside all of them).
    var tri_ix = poly.first_tri_ix;
    if (poly.flags & POLYGON_AFFINE_UV) == 0u {
        let found = find_tri(poly, surf.local);
        tri_ix = select(found, tri_ix, found == NO_PRIM);
    }
    let tri = poly_tris[tri_ix];
    let b0 = (tri.l0.x * surf.local.x + tri.l0.y * surf.local.y + tri.l0.z) * tri.l0.w;
    let b1 = (tri.l1.x * surf.local.x + tri.l1.y * surf.local.y + tri.l1.z) * tri.l1.w;
    let b2 = 1.0 - b0 - b1;
    // The barycentrics' gradients in the polygon's orthonormal 2D frame, and the footprint's axes
    // in that frame.
    let g0 = tri.l0.xy * tri.l0.w;
    let g1 = tri.l1.xy * tri.l1.w;
    let duv0 = tri.uv01.xy - tri.uv2;
    let duv1 = tri.uv01.zw - tri.uv2;
    let la = vec2<f32>(dot(fp.across, poly.u_axis), dot(fp.across, poly.v_axis));
    let lb = vec2<f32>(dot(fp.along, poly.u_axis), dot(fp.along, poly.v_axis));
    let uv = b0 * tri.uv01.xy + b1 * tri.uv01.zw + b2 * tri.uv2;
    return TexCoord(uv, dot(g0, la) * duv0 + dot(g1, la) * duv1, dot(g0, lb) * duv0 + dot(g1, lb) * duv1, false);
#else
    return TexCoord(vec2<f32>(0.0), vec2<f32>(0.0), vec2<f32>(0.0), false);
#endif
}
#endif

#ifdef HAS_TEXTURES
fn texel(info: TextureInfo, x: u32, y: u32) -> vec3<f32> {
    let packed = texels[info.offset + y * info.width + x];
    return vec3<f32>(unpack2x16float(packed.x), unpack2x16float(packed.y).x);
}

// Bilinear lookup in one mip level with repeat wrapping, or v clamped to the edge rows;
// (0, 0) is the image's bottom-left corner and v grows upwards (OBJ's convention), while texels
// are stored from the top row down.
fn sample_level(info: TextureInfo, uv: vec2<f32>, clamp_v: bool) -> vec3<f32> {
    let size = vec2<f32>(f32(info.width), f32(info.height));
    let down = vec2<f32>(uv.x, -uv.y);
    var st = (down - floor(down)) * size - 0.5;
    if clamp_v {
        st.y = clamp((1.0 - uv.y) * size.y - 0.5, 0.0, size.y - 1.0);
    }
    let st0 = floor(st);
    let w = st - st0;
    var ix0 = i32(st0.x);
    var iy0 = i32(st0.y);
    let w_i = i32(info.width);
    let h_i = i32(info.height);
    ix0 = select(ix0, ix0 + w_i, ix0 < 0);
    iy0 = select(iy0, iy0 + h_i, iy0 < 0);
    ix0 = min(ix0, w_i - 1);
    iy0 = min(iy0, h_i - 1);
    let ix1 = select(ix0 + 1, 0, ix0 + 1 >= w_i);
    // Clamped, the last row's weight on the next is 0, and the row read is itself.
    let iy1 = select(iy0 + 1, select(0, iy0, clamp_v), iy0 + 1 >= h_i);
    let c00 = texel(info, u32(ix0), u32(iy0));
    let c10 = texel(info, u32(ix1), u32(iy0));
    let c01 = texel(info, u32(ix0), u32(iy1));
    let c11 = texel(info, u32(ix1), u32(iy1));
    return mix(mix(c00, c10, w.x), mix(c01, c11, w.x), w.y);
}

// A footprint axis in uv cut to one period of the repeating texture: a longer one adds nothing
// (and near a sphere's pole, u's span is unbounded). Scaled before its length is taken, which
// could overflow; one that overflowed (a sliver triangle's mapping) or is NaN spans a period.
fn clamp_period(a: vec2<f32>) -> vec2<f32> {
    // Each component on its own: max() would pass over a NaN in one of them.
    if !(abs(a.x) <= 3.0e38 && abs(a.y) <= 3.0e38) {
        return vec2<f32>(0.70710677);
    }
    let m = max(abs(a.x), abs(a.y));
    let b = select(a, a / m, m > 1.0);
    let l = length(b);
    return select(b, b / l, l > 1.0);
}

// The texture filtered over a footprint (anisotropic filtering as GPUs do it): trilinear taps at
// the mip level of its short axis (or of a MAX_ANISO-th of its long axis, if that is wider), as
// many as cover the long axis, spread along it; the full-size level alone where it is magnified.
fn sample_texture(texture_ix: u32, tc: TexCoord) -> vec3<f32> {
    let base = texture_infos[texture_ix];
    let size = vec2<f32>(f32(base.width), f32(base.height));
    let across = clamp_period(tc.across);
    let along = clamp_period(tc.along);
    let l_across = length(across * size);
    let l_along = length(along * size);
    let major = select(across, along, l_along > l_across);
    let l_major = max(l_across, l_along);
    // The width each tap filters, and as many taps as those widths take to cover the long axis.
    let w = max(max(min(l_across, l_along), l_major / f32(MAX_ANISO)), 1.0);
    let n = clamp(u32(floor(l_major / w + 0.5)), 1u, MAX_ANISO);
    let lod = clamp(log2(w), 0.0, f32(base.n_levels - 1u));
    let level = u32(lod);
    let frac = lod - f32(level);
    var c = vec3<f32>(0.0);
    for (var i = 0u; i < n; i++) {
        let uv = tc.uv + ((f32(i) + 0.5) / f32(n) - 0.5) * major;
        var tap = sample_level(texture_infos[texture_ix + level], uv, tc.clamp_v);
        if frac > 0.0 {
            tap = mix(tap, sample_level(texture_infos[texture_ix + level + 1u], uv, tc.clamp_v), frac);
        }
        c += tap;
    }
    return c / f32(n);
}
#endif

#ifdef HAS_ENVIRONMENT
#ifdef HAS_TEXTURES
// What an escaping ray in direction `dir` (unit) sees: the panorama of Scene::environment,
// turned by env_rotate about +y (a world direction reads the map turned back), filtered over
// the cone's spread angle at infinity: v spans spread / π, u spread / (2π cos(latitude)), wider
// towards the poles as on a sphere's texture (sample_texture bounds what it spans there).
fn environment(dir: vec3<f32>, spread: f32) -> vec3<f32> {
    let c = cos(params.env_rotate);
    let s = sin(params.env_rotate);
    let d = vec3<f32>(c * dir.x - s * dir.z, dir.y, s * dir.x + c * dir.z);
    let horiz = length(d.xz);
    let uv = vec2<f32>(0.5 + atan2(d.x, -d.z) / (2.0 * PI), 0.5 + atan2(d.y, horiz) / PI);
    let w = abs(spread);
    let tc = TexCoord(uv, vec2<f32>(w / (2.0 * PI * max(horiz, 1e-6)), 0.0), vec2<f32>(0.0, w / PI), true);
    return params.env_intensity * sample_texture(params.env_texture_ix, tc);
}
#endif
#endif

// `width`: the ray's cone width at the hit (world units), for texture filtering; `dir`: the ray.
fn material_color(mat: Material, surf: Surface, dir: vec3<f32>, width: f32) -> vec3<f32> {
#ifdef HAS_TEXTURES
    if mat.texture_ix != NO_TEXTURE {
        let tc = surface_uv(surf, cone_footprint(dir, surf.n, abs(width)));
        return mat.color * sample_texture(mat.texture_ix, tc);
    }
#endif
    return mat.color;
}

// Signed curvature of the surface at a hit as the arriving ray sees it: 1 / r on a sphere seen
// from outside (convex, a reflected cone spreads), -1 / r from inside, 0 on flat primitives
// (smooth mesh normals are not counted).
fn surface_curvature(surf: Surface, front: bool) -> f32 {
#ifdef HAS_SPHERES
    if surf.prim_ix < end_sphere_ix() {
        let k = 1.0 / spheres[surf.prim_ix - first_sphere_ix()].radius;
        return select(-k, k, front);
    }
#endif
#ifdef HAS_CYLINDERS
    // The tube's mean curvature (1 / r around it, 0 along it), for the isotropic cone.
    if surf.prim_ix >= first_cylinder_ix() && surf.prim_ix < end_cylinder_ix() && surf.local.x == 0.0 {
        let k = 0.5 / cylinders[surf.prim_ix - first_cylinder_ix()].radius;
        return select(-k, k, front);
    }
#endif
    return 0.0;
}

#ifdef HAS_GLASS_SHADOWS
// The most glass surfaces a shadow ray passes; one more and it counts as blocked (eight
// spheres in a row: `glass_grid` needs four).
const MAX_SHADOW_INTERFACES: u32 = 16u;

// The share of a light's radiance that reaches along `ray` before t_max: 0 where anything but
// glass is in the way; at each glass surface crossed, its tint where the ray enters and
// 1 - Fresnel reflectance there, the ray going on unbent (POV-Ray's filter, not physics: no
// refraction, no caustic). Fresnel as the refracted child's in shade_hit (about the shading
// normal turned to the ray's side, eta by the geometric one); total internal reflection passes
// nothing.
fn shadow_transmittance(ray: Ray, t_max: f32) -> vec3<f32> {
#ifdef HAS_OBJECTS
    var seen = vec3<f32>(1.0);
    var r = ray;
    var left = t_max;
    for (var i = 0u; i <= MAX_SHADOW_INTERFACES; i++) {
        let hit = closest_hit(r);
        if hit.prim_ix == NO_PRIM || hit.t >= left {
            return seen;
        }
        let surf = surface_at(r, hit);
        let mat = materials[surf.material_ix];
        if mat.kind != MATERIAL_GLASS || i == MAX_SHADOW_INTERFACES {
            return vec3<f32>(0.0);
        }
        let front = dot(r.dir, surf.n) < 0.0;
        let ng_f = select(-surf.n, surf.n, front);
        let c = abs(dot(r.dir, surf.ns));
        let eta = select(mat.ior, 1.0 / mat.ior, front);
        // Total internal reflection: F = 1, nothing passes.
        let f = crossing(c, eta).x;
        seen *= (1.0 - f) * select(vec3<f32>(1.0), mat.color, front);
        r = ray_leaving(offset_ray(surf.p, -ng_f, surf.err), r.dir, hit.prim_ix, hit_instance(hit), front);
        left -= hit.t;
    }
    return vec3<f32>(0.0);
#else
    return vec3<f32>(1.0);
#endif
}
#endif

// Ambient plus, for every light on the lit side of n_f (the shading normal facing the viewer;
// ng_f is the geometric one) and not blocked, diffuse and specular. A directional light's shadow
// ray runs to infinity; an area light is n_x × n_y point lights per hit, at points that follow
// the pixel's strata (strata.wgsl). Mirrors and glass come here only for their highlights
// (ka = kd = 0).
fn shade_phong(mat: Material, surf: Surface, n_f: vec3<f32>, ng_f: vec3<f32>, view: vec3<f32>, hit: Hit, cone_width: f32) -> vec3<f32> {
    let base = material_color(mat, surf, -view, cone_width);
    var c = mat.ka * base * params.ambient;
#ifdef HAS_LIGHTS
    let shadow_origin = offset_ray(surf.p, ng_f, surf.err);
    for (var li = 0u; li < n_lights; li++) {
        let light = lights[li];
#ifdef HAS_AREA_LIGHTS
        // An area light: n_x × n_y points of it, each a point light of its share. The point is
        // moved off the light's surface (area_point), so its shadow ray runs between the two
        // moved ends (pbrt-v4's SpawnRayTo): a surface the light lies on stays beyond its end.
        for (var k = 0u; k < light.n_x * light.n_y; k++) {
        var light_p = light.position;
        var seen_from = surf.p;
        if light.kind >= LIGHT_RECTANGLE {
            light_p = area_point(light, li, k, surf.p);
            seen_from = shadow_origin;
        }
#else
        {
        let light_p = light.position;
        let seen_from = surf.p;
#endif
        var l = light_p;
        var dist = INF;
#ifdef HAS_DIRECTIONAL
        if light.kind != LIGHT_DIRECTIONAL {
#endif
            let to_light = light_p - seen_from;
            let dist2 = dot(to_light, to_light);
            if dist2 <= 0.0 {
                continue;
            }
            dist = sqrt(dist2);
            l = to_light / dist;
#ifdef HAS_DIRECTIONAL
        }
#endif
        let ndl = dot(n_f, l);
        if ndl <= 0.0 {
            continue;
        }
        n_rays += 1u;
        let shadow = ray_leaving(shadow_origin, l, hit.prim_ix, hit_instance(hit), dot(l, surf.n) < 0.0);
#ifdef HAS_GLASS_SHADOWS
        let seen = shadow_transmittance(shadow, dist);
        let blocked = all(seen == vec3<f32>(0.0));
#else
        let seen = vec3<f32>(1.0);
        let blocked = any_hit(shadow, dist);
#endif
#ifdef HAS_AOV
        if aov_primary {
            aov_lit += 1u;
            aov_visible += select(1u, 0u, blocked);
        }
#endif
        if blocked {
            continue;
        }
        let r = 2.0 * ndl * n_f - l;
        let rv = dot(r, view);
        var spec = 0.0;
        if rv > 0.0 {
            spec = mat.ks * pow(rv, mat.shininess);
        }
        c += (mat.kd * ndl * base + spec) * (light.radiance * seen);
        }
    }
#endif
    return c;
}

// A dielectric surface crossed at |cos(incidence)| = c, eta = n1 / n2: (its Fresnel
// reflectance, the cosine of the transmission angle), or (1, 0) under total internal
// reflection. cos²(t) = 1 - eta²·sin²(i), arranged so it is exact for eta = 1 and keeps its
// precision at grazing incidence (no 1 - sin² cancellation).
fn crossing(c: f32, eta: f32) -> vec2<f32> {
    let eta2 = eta * eta;
    let cos2_t = (1.0 - eta2) + eta2 * (c * c);
    if cos2_t <= 0.0 {
        return vec2<f32>(1.0, 0.0);
    }
    let cos_t = sqrt(cos2_t);
    return vec2<f32>(fresnel(c, cos_t, eta), cos_t);
}

// Exact unpolarised dielectric Fresnel reflectance for cos_i = cos(incidence), eta = n1 / n2,
// cos_t = cos(transmission angle); the caller has excluded total internal reflection.
fn fresnel(cos_i: f32, cos_t: f32, eta: f32) -> f32 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    return 0.5 * (rs * rs + rp * rp);
}
