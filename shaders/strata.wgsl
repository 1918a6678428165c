// strata.wgsl — sample patterns beyond the pixel's grid: Kensler's permutation, the concentric disc, points on area lights.

// A point of the unit square onto the unit disc, keeping strata apart (Shirley and Chiu's
// concentric map).
fn concentric_disc(uv: vec2<f32>) -> vec2<f32> {
    let a = 2.0 * uv - 1.0;
    if a.x == 0.0 && a.y == 0.0 {
        return vec2<f32>(0.0);
    }
    if abs(a.x) > abs(a.y) {
        let phi = (0.25 * PI) * (a.y / a.x);
        return a.x * vec2<f32>(cos(phi), sin(phi));
    }
    let phi = 0.5 * PI - (0.25 * PI) * (a.x / a.y);
    return a.y * vec2<f32>(cos(phi), sin(phi));
}

// Kensler's hashed permutation of 0..n ("Correlated Multi-Jittered Sampling", Pixar 2013): a
// bijection chosen by `key`, cycle-walking the values >= n (under two rounds on average).
fn permute(index: u32, n: u32, key: u32) -> u32 {
    var w = n - 1u;
    w |= w >> 1u;
    w |= w >> 2u;
    w |= w >> 4u;
    w |= w >> 8u;
    w |= w >> 16u;
    var i = index;
    loop {
        i ^= key;
        i *= 0xe170893du;
        i ^= key >> 16u;
        i ^= (i & w) >> 4u;
        i ^= key >> 8u;
        i *= 0x0929eb3fu;
        i ^= key >> 23u;
        i ^= (i & w) >> 1u;
        i *= 1u | (key >> 27u);
        i *= 0x6935fa69u;
        i ^= (i & w) >> 11u;
        i *= 0x74dcb303u;
        i ^= (i & w) >> 2u;
        i *= 0x9e501cc3u;
        i ^= (i & w) >> 2u;
        i *= 0xc860a3dfu;
        i &= w;
        i ^= i >> 5u;
        if i < n {
            break;
        }
    }
    // key % n first: (i + key) would wrap past 2^32 and break the bijection.
    return (i + key % n) % n;
}

#ifdef HAS_AREA_LIGHTS
// A point of the unit square for sample k (of n_x × n_y per hit) on light `li`. The light's
// strata are the pixel's grid refined n_x × n_y: pixel sample s takes the group of cells
// permute(s), hashed per pixel and light (so where a sample falls in the pixel or on the lens
// says nothing of where it falls on the light), and k the k-th cell of that group, jittered.
// One sample a pixel, one per hit: a point hashed per pixel, a deterministic dither.
fn light_uv(light: Light, li: u32, k: u32) -> vec2<f32> {
    let key = hash_u32(pixel_key ^ (0x85ebca6bu * (li + 1u)));
    var j = 0u;
    if n_samples > 1u {
        j = permute(sample_ix, n_samples, key);
    }
    let h = hash_u32(key ^ (j * (light.n_x * light.n_y) + k));
    let cell = vec2<f32>(f32((j % n_strata_x) * light.n_x + k % light.n_x), f32((j / n_strata_x) * light.n_y + k / light.n_x));
    let n = vec2<f32>(f32(n_strata_x * light.n_x), f32(n_strata_y * light.n_y));
    return (cell + vec2<f32>(unit_float(h), unit_float(hash_u32(h)))) / n;
}

// Sample k of area light `li` as seen from p: a point of the rectangle (on p's side of it), or
// of the sphere's outline from p (the disc bounded by the circle where the cone from p touches it, whose
// points are the sphere's that face p; from inside, its whole surface).
fn area_point(light: Light, li: u32, k: u32, p: vec3<f32>) -> vec3<f32> {
    let uv = light_uv(light, li, k);
    if light.kind == LIGHT_RECTANGLE {
        // Moved off its plane towards p by its own rounding error (as a spawned ray's origin), so
        // a surface the light lies on (a lamp set into the ceiling) does not block its samples.
        let q = light.position + uv.x * light.edge1 + uv.y * light.edge2;
        let err = abs(light.position) + abs(uv.x * light.edge1) + abs(uv.y * light.edge2);
        let n = normalize(cross(light.edge1, light.edge2));
        return offset_ray(q, select(-n, n, dot(p - q, n) >= 0.0), err);
    }
    let r = light.radius;
    let to_c = light.position - p;
    let d2 = dot(to_c, to_c);
    if d2 <= r * r {
        let z = 1.0 - 2.0 * uv.x;
        let phi = 2.0 * PI * uv.y;
        let s = sqrt(max(0.0, 1.0 - z * z));
        return light.position + r * vec3<f32>(s * cos(phi), s * sin(phi), z);
    }
    let d = sqrt(d2);
    let w = to_c / d;
    // Duff et al.'s orthonormal basis about w (JCGT 2017).
    let sign = select(-1.0, 1.0, w.z >= 0.0);
    let a = -1.0 / (sign + w.z);
    let b = w.x * w.y * a;
    let e1 = vec3<f32>(1.0 + sign * w.x * w.x * a, sign * b, -sign * w.x);
    let e2 = vec3<f32>(b, sign + w.y * w.y * a, -w.y);
    let disc = concentric_disc(uv);
    let rho = r * sqrt((d2 - r * r) / d2);
    return light.position - (r * (r / d)) * w + rho * (disc.x * e1 + disc.y * e2);
}
#endif
