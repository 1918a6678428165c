// trace.wgsl — the Whitted kernel: one invocation traces one sample (one pass) of one pixel of a band.

#ifdef HAS_RAY_QUERY
enable wgpu_ray_query;
#endif

#include "common.wgsl"
#include "intersect.wgsl"
#include "shade.wgsl"
// Included once however many switches ask for it.
#ifdef HAS_LENS
#include "strata.wgsl"
#endif
#ifdef HAS_AREA_LIGHTS
#include "strata.wgsl"
#endif

// A ray still to be traced, with the factor its radiance contributes to the pixel.
struct PendingRay {
    ray: Ray,
    weight: vec3<f32>,
    depth: u32,
#ifdef HAS_TEXTURES
    // The ray's cone for texture filtering (Akenine-Möller et al. 2021): its width at the origin
    // and its spread angle, both signed (a cone focused by a lens passes through width 0).
    cone: vec2<f32>,
#endif
}

// What a ray returns that escapes, or that is not traced (the depth cap, the cut-off): the
// environment in its direction where the scene has one, else the background.
fn escaped(p: PendingRay) -> vec3<f32> {
#ifdef HAS_ENVIRONMENT
#ifdef HAS_TEXTURES
    // (An environment always brings the texture bindings and the cones: prepare::features.)
    return environment(p.ray.dir, p.cone.y);
#else
    return params.background;
#endif
#else
    return params.background;
#endif
}

// The ray tree is walked depth-first: a hit's first child continues the walk at once, a second
// child (glass splitting into reflection and refraction) waits on the stack. Pushes happen only
// at branch points of the current path, each of a child one deeper than the ray it leaves, and
// pops take the deepest first: the stack holds at most one ray per depth 1..=MAX_DEPTH, so
// STACK_SIZE = MAX_DEPTH entries suffice.
// The walk's state lives in separate private variables, not one struct: only the stack is
// indexed dynamically, so the compiler can keep everything else in registers.
var<private> radiance: vec3<f32>;
#ifdef HAS_BOUNCES
var<private> has_next: bool;
var<private> next: PendingRay;
var<private> n_stack: u32;
#ifdef HAS_WORKGROUP_STACK
// On a CPU adapter (lavapipe) a private array indexed at run time becomes a ladder over all its
// entries at every access, which was a third to half of the kernel's compile time; workgroup
// memory is addressed instead (BENCHMARKS.md, "Where a cold compile goes"). Each invocation owns
// STACK_SIZE entries of three vec4s: the ray's origin, direction and weight, the cone in their w,
// and in the first w the origin's primitive (27 bits), depth (4) and side (1) packed.
var<workgroup> stack: array<vec4<f32>, WORKGROUP_SIZE * STACK_SIZE * 3u>;
var<private> stack_base: u32;

fn stack_store(i: u32, r: PendingRay) {
    let b = stack_base + i * 3u;
    let prim = min(r.ray.origin_prim_ix, (1u << PRIM_IX_BITS) - 1u);
    let tag = prim | (r.depth << PRIM_IX_BITS) | select(0u, 0x80000000u, r.ray.inward);
#ifdef HAS_TEXTURES
    let cone = r.cone;
#else
    let cone = vec2<f32>(0.0);
#endif
    stack[b] = vec4<f32>(r.ray.origin, bitcast<f32>(tag));
    stack[b + 1u] = vec4<f32>(r.ray.dir, cone.x);
    stack[b + 2u] = vec4<f32>(r.weight, cone.y);
}

fn stack_load(i: u32) -> PendingRay {
    let b = stack_base + i * 3u;
    let v0 = stack[b];
    let v1 = stack[b + 1u];
    let v2 = stack[b + 2u];
    let tag = bitcast<u32>(v0.w);
    let prim = tag & ((1u << PRIM_IX_BITS) - 1u);
    var r: PendingRay;
    // (Never with instances: the tag has no room for the instance; `gpu::workgroup_stacks`.)
    r.ray = ray_leaving(v0.xyz, v1.xyz, select(prim, NO_PRIM, prim == (1u << PRIM_IX_BITS) - 1u), NO_INSTANCE, tag >= 0x80000000u);
    r.weight = v2.xyz;
    r.depth = (tag >> PRIM_IX_BITS) & 15u;
#ifdef HAS_TEXTURES
    r.cone = vec2<f32>(v1.w, v2.w);
#endif
    return r;
}
#else
var<private> stack: array<PendingRay, STACK_SIZE>;

fn stack_store(i: u32, r: PendingRay) {
    stack[i] = r;
}

fn stack_load(i: u32) -> PendingRay {
    return stack[i];
}
#endif

fn emit(child: PendingRay) {
    // Weights are products of factors in [0, 1]: anything else is energy created (or NaN).
    if !(all(child.weight >= vec3<f32>(0.0)) && all(child.weight <= vec3<f32>(1.0))) {
        n_weight_range += 1u;
    }
    let weight = max(child.weight.x, max(child.weight.y, child.weight.z));
    if weight <= 0.0 {
        return;
    }
    if weight < cutoff {
        radiance += child.weight * escaped(child);
        n_cutoff += 1u;
#ifdef HAS_AOV
        aov_cut += weight;
#endif
        return;
    }
    if child.depth > max_depth {
        radiance += child.weight * escaped(child);
        n_depth_cap += 1u;
#ifdef HAS_AOV
        aov_cut += weight;
#endif
        return;
    }
    if !has_next {
        next = child;
        has_next = true;
        return;
    }
    if n_stack >= STACK_SIZE {
        n_stack_overflow += 1u;
        return;
    }
    stack_store(n_stack, child);
    n_stack += 1u;
}
#endif

#ifdef HAS_OBJECTS
fn shade_hit(cur: PendingRay, hit: Hit) {
    let surf = surface_at(cur.ray, hit);
    let mat = materials[surf.material_ix];
    // Inside or outside by the geometric normal; shading by the shading normal, both facing the ray.
    let front = dot(cur.ray.dir, surf.n) < 0.0;
    let ng_f = select(-surf.n, surf.n, front);
    let n_f = select(-surf.ns, surf.ns, front);
    var reflect_weight = vec3<f32>(0.0);
    var cone_width = 0.0;
#ifdef HAS_TEXTURES
    // The cone's width at the hit, across the ray.
    let width = cur.cone.x + cur.cone.y * hit.t;
    cone_width = width;
    let curv = surface_curvature(surf, front);
#endif
    // One call site for Phong's local term and a mirror's or glass's highlight (their ka, kd and
    // reflect are 0): on lavapipe, a second inlined copy of the light loop costs even unused.
    if mat.kind == MATERIAL_PHONG || mat.ks > 0.0 {
        let local = shade_phong(mat, surf, n_f, ng_f, -cur.ray.dir, hit, cone_width);
        radiance += cur.weight * ((1.0 - mat.reflect) * local);
    }
    if mat.kind == MATERIAL_PHONG {
        reflect_weight = cur.weight * mat.reflect;
    }
#ifdef HAS_BOUNCES
    if mat.kind == MATERIAL_MIRROR {
        reflect_weight = cur.weight * mat.color;
    }
    let cos_i = -dot(cur.ray.dir, n_f);
#ifdef HAS_GLASS
    if mat.kind == MATERIAL_GLASS {
        // Inside or outside (eta, tint) by the geometric normal, where the ray is; Fresnel and
        // refraction about the shading normal turned to the ray's side (pbrt-v4's |cos θ|), so
        // an interpolated normal facing away cannot push F above 1.
        let c = abs(cos_i);
        let n_t = select(n_f, -n_f, cos_i < 0.0);
        let eta = select(mat.ior, 1.0 / mat.ior, front);
        let crossed = crossing(c, eta);
        let f = crossed.x;
        if crossed.y > 0.0 {
            let cos_t = crossed.y;
            let t_dir = normalize(eta * cur.ray.dir + (eta * c - cos_t) * n_t);
            let tint = select(vec3<f32>(1.0), mat.color, front);
            let refracted = ray_leaving(offset_ray(surf.p, -ng_f, surf.err), t_dir, hit.prim_ix, hit_instance(hit), front);
            var child: PendingRay;
            child.ray = refracted;
            child.weight = cur.weight * ((1.0 - f) * tint);
            child.depth = cur.depth + 1u;
#ifdef HAS_TEXTURES
            // Snell's law turns directions near the ray by m = eta·cos(i)/cos(t) and a tilt of the
            // normal by 1 - m, so a convex surface entered focuses the cone.
            let m = eta * c / cos_t;
            child.cone = vec2<f32>(width, m * cur.cone.y - (1.0 - m) * curv * width);
#endif
            emit(child);
        }
        reflect_weight = cur.weight * f;
    }
#endif
    let r_dir = cur.ray.dir + (2.0 * cos_i) * n_f;
    let reflected = ray_leaving(offset_ray(surf.p, ng_f, surf.err), r_dir, hit.prim_ix, hit_instance(hit), !front);
    var child: PendingRay;
    child.ray = reflected;
    child.weight = reflect_weight;
    child.depth = cur.depth + 1u;
#ifdef HAS_TEXTURES
    // A mirror turns a tilt of the normal into twice that of the ray: curvature spreads the cone.
    child.cone = vec2<f32>(width, cur.cone.y + 2.0 * curv * width);
#endif
    emit(child);
#endif
}
#endif

// `spread`: the primary ray cone's spread angle.
fn trace_path(primary: Ray, spread: f32) -> vec3<f32> {
    radiance = vec3<f32>(0.0);
#ifdef HAS_BOUNCES
    has_next = false;
    n_stack = 0u;
#endif
    var cur: PendingRay;
    cur.ray = primary;
    cur.weight = vec3<f32>(1.0);
    cur.depth = 0u;
#ifdef HAS_TEXTURES
    cur.cone = vec2<f32>(0.0, spread);
#endif
    loop {
        n_rays += 1u;
#ifdef HAS_OBJECTS
        let hit = closest_hit(cur.ray);
#ifdef HAS_AOV
        aov_primary = cur.depth == 0u;
        aov_depth = max(aov_depth, cur.depth);
        if aov_primary {
            aov_hit = select(f32(hit.prim_ix), -1.0, hit.prim_ix == NO_PRIM);
        }
#endif
        if hit.prim_ix == NO_PRIM {
            radiance += cur.weight * escaped(cur);
        } else {
            shade_hit(cur, hit);
        }
#else
        radiance += cur.weight * escaped(cur);
#endif
#ifdef HAS_BOUNCES
        if has_next {
            cur = next;
            has_next = false;
            continue;
        }
        if n_stack > 0u {
            n_stack -= 1u;
            cur = stack_load(n_stack);
            continue;
        }
#endif
        break;
    }
    return radiance;
}

fn hash_u32(x: u32) -> u32 {
    var h = x * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    return (h >> 22u) ^ h;
}

fn unit_float(h: u32) -> f32 {
    return f32(h >> 8u) * (1.0 / 16777216.0);
}

// Sample `s` of a pixel: the centre for one sample, else a jittered cell of the
// n_strata_x × n_strata_y grid (exactly n_samples cells).
fn sample_offset(x: u32, y: u32, s: u32) -> vec2<f32> {
    if n_samples == 1u {
        return vec2<f32>(0.5);
    }
    let h = hash_u32(hash_u32(x + 65536u * y) ^ s);
    let jitter = vec2<f32>(unit_float(h), unit_float(hash_u32(h)));
    let cell = vec2<f32>(f32(s % n_strata_x), f32(s / n_strata_x));
    return (cell + jitter) / vec2<f32>(f32(n_strata_x), f32(n_strata_y));
}

#ifdef HAS_LENS
// The thin lens (Cook, Porter and Carpenter 1984): the ray from a point of the lens, a disc of
// radius `aperture` across the view, through the point that `through` (forward component 1)
// images on the plane in focus, `focus_distance` along the view. The lens has its own strata,
// the pixel's grid over the unit square, jittered and mapped onto the disc (Shirley and Chiu's
// concentric map); sample s takes lens stratum permute(s), a permutation hashed per pixel, so
// where a sample falls in the pixel says nothing of where it crosses the lens (pairing them
// in the same order, or a Hammersley set in sample order, ties the lens to the pixel: against
// Mitsuba 3, 38 dB at 1024 spp where its own noise is 52 dB; permuted, 51 dB,
// tools/mitsuba_thinlens.py). One sample a pixel looks through the lens's centre.
fn lens_ray(through: vec3<f32>, x: u32, y: u32, s: u32) -> Ray {
    var uv = vec2<f32>(0.5);
    if n_samples > 1u {
        let key = hash_u32(hash_u32(x + 65536u * y) ^ 0x9e3779b9u);
        let j = permute(s, n_samples, key);
        let h = hash_u32(key ^ j);
        let cell = vec2<f32>(f32(j % n_strata_x), f32(j / n_strata_x));
        uv = (cell + vec2<f32>(unit_float(h), unit_float(hash_u32(h)))) / vec2<f32>(f32(n_strata_x), f32(n_strata_y));
    }
    let d = concentric_disc(uv);
    let origin = params.aperture * (d.x * normalize(params.du) + d.y * normalize(params.dv));
    return fresh_ray(origin, normalize(params.focus_distance * through - origin));
}
#endif

fn is_finite3(c: vec3<f32>) -> bool {
    let e = bitcast<vec3<u32>>(c) & vec3<u32>(0x7f800000u);
    return all(e != vec3<u32>(0x7f800000u));
}


@compute @workgroup_size(8, 8)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lix: u32,
) {
#ifdef HAS_UNIFORM_COUNTS
    n_spheres = params.n_spheres;
    n_polygons = params.n_polygons;
    n_discs = params.n_discs;
    n_boxes = params.n_boxes;
    n_cylinders = params.n_cylinders;
    n_triangles = params.n_triangles;
    n_planes = params.n_planes;
#endif
    max_depth = params.max_depth;
    cutoff = params.cutoff;
    n_samples = params.n_samples;
    n_strata_x = params.n_strata_x;
    n_strata_y = params.n_strata_y;
#ifdef HAS_PIXEL_LIST
    // A list of pixels (adaptive sampling, narrow regions): n_lanes consecutive slots per entry,
    // in list order, 64 slots per workgroup; the band is `band_height` slots and the framebuffer
    // holds them in the same order.
    let slot = wid.x * 64u + lix;
    let lane = slot % params.n_lanes;
    let listed = pixel_list[min(slot / params.n_lanes, arrayLength(&pixel_list) - 1u)];
    let x = listed % params.width;
    let y = listed / params.width;
    let in_band = slot < params.band_height;
    let pixel_ix = slot;
#else
    let lane = 0u;
    let x = gid.x;
    let y = params.band_y0 + gid.y;
    let in_band = x < params.width && gid.y < params.band_height;
    let pixel_ix = gid.y * params.width + x;
#endif
    // No workgroup barrier anywhere: lavapipe runs barrier-free workgroups without coroutines
    // (measured ~6% faster than a workgroup-level reduction of the ray count).
    if in_band {
#ifdef HAS_BOUNCES
#ifdef HAS_WORKGROUP_STACK
        stack_base = lix * STACK_SIZE * 3u;
#endif
#endif
#ifdef HAS_BVH
#ifdef HAS_WORKGROUP_BVH_STACK
        bvh_stack_base = lix * BVH_STACK_SIZE;
#endif
#endif
        let s = params.sample_ix + lane;
        // The first pass of a pixel writes its slot, later passes add to it.
        let first_pass = params.sample_ix == params.sample_begin;
#ifdef HAS_AOV
        aov_hit = -1.0;
#endif
#ifdef HAS_AREA_LIGHTS
        pixel_key = hash_u32(x + 65536u * y);
        sample_ix = s;
#endif
        let off = sample_offset(x, y, s);
        let through = params.p00 + (f32(x) + off.x) * params.du + (f32(y) + off.y) * params.dv;
#ifdef HAS_LENS
        let primary = lens_ray(through, x, y, s);
#else
        let primary = fresh_ray(vec3<f32>(0.0), normalize(through));
#endif
        var color = trace_path(primary, params.cone_spread / length(through)) * params.inv_samples;
        // The pixel's ray count rides in alpha (u32 bits, summed by the host in u64): no shared
        // 32-bit counter to overflow on big renders, and no atomic per invocation.
        var rays = n_rays;
        if !first_pass {
            let prev = framebuffer[pixel_ix];
            color += prev.xyz;
            rays += bitcast<u32>(prev.w);
        }
        if params.sample_ix + params.n_lanes == params.sample_end && !is_finite3(color) {
            atomicAdd(&status.n_nan, 1u);
        }
        if n_depth_cap != 0u {
            atomicAdd(&status.n_depth_cap, n_depth_cap);
        }
        if n_stack_overflow != 0u {
            atomicAdd(&status.n_stack_overflow, n_stack_overflow);
        }
        if n_cutoff != 0u {
            atomicAdd(&status.n_cutoff, n_cutoff);
        }
        if n_bvh_overflow != 0u {
            atomicAdd(&status.n_bvh_overflow, n_bvh_overflow);
        }
        if n_weight_range != 0u {
            atomicAdd(&status.n_weight_range, n_weight_range);
        }
        framebuffer[pixel_ix] = vec4<f32>(color, bitcast<f32>(rays));
#ifdef HAS_AOV
        // Hit and shadow of the first sample; the deepest ray and the mean cut weight of all.
        let shadow_share = select(-1.0, f32(aov_visible) / f32(max(aov_lit, 1u)), aov_lit > 0u);
        var a = vec4<f32>(aov_hit, shadow_share, f32(aov_depth), aov_cut * params.inv_samples);
        if !first_pass {
            let prev = aov[pixel_ix];
            a = vec4<f32>(prev.x, prev.y, max(prev.z, a.z), prev.w + a.w);
        }
        aov[pixel_ix] = a;
#endif
    }
}
