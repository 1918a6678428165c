// common.wgsl — GPU data layout, shared constants and bindings; every struct has a Rust mirror in src/encode/types.rs.

const MAX_DEPTH: u32 = 10u;
const STACK_SIZE: u32 = 10u;
const WORKGROUP_SIZE: u32 = 64u;
const PRIM_IX_BITS: u32 = 27u;
const MATERIAL_PHONG: u32 = 0u;
const MATERIAL_MIRROR: u32 = 1u;
const MATERIAL_GLASS: u32 = 2u;
const LIGHT_POINT: u32 = 0u;
const LIGHT_DIRECTIONAL: u32 = 1u;
const LIGHT_RECTANGLE: u32 = 2u;
const LIGHT_SPHERE: u32 = 3u;
const NO_TEXTURE: u32 = 0xffffffffu;
// Most trilinear taps along a texture footprint's long axis (GPUs' 16× anisotropic filtering);
// a longer footprint is filtered at a coarser level instead.
const MAX_ANISO: u32 = 16u;
const NO_PRIM: u32 = 0xffffffffu;
// Polygon flag: the polygon is exactly its 2D bounding box, so the box test is the inside test.
const POLYGON_RECT: u32 = 1u;
// Polygon flag: texture coordinates are one affine function of the 2D position (planar mapping).
const POLYGON_AFFINE_UV: u32 = 2u;
const INF: f32 = 3.4028235e38;
const BVH_STACK_SIZE: u32 = 64u;
// A child link names an inner node by index, or a leaf: BVH_LEAF | count << 27 | first prim.
const BVH_LEAF: u32 = 0x80000000u;
const BVH_LEAF_COUNT_SHIFT: u32 = 27u;
const BVH_LEAF_FIRST_MASK: u32 = 0x07ffffffu;
const BVH_MAX_LEAF: u32 = 7u;
// BvhNode.frame.w above the exponent bytes: which children are leaves, and their counts.
const BVH_LEFT_LEAF: u32 = 0x01000000u;
const BVH_RIGHT_LEAF: u32 = 0x02000000u;
const BVH_COUNT_L_SHIFT: u32 = 26u;
const BVH_COUNT_R_SHIFT: u32 = 29u;
// Instancing (HAS_INSTANCES): a top-level entry with PRIM_INSTANCE names an instance; the walk
// links BVH_ENTER | instance (enter it) and BVH_EXIT (back to the world) are leaf links with
// count fields no leaf has.
const PRIM_INSTANCE: u32 = 0x80000000u;
const BVH_ENTER: u32 = 0xf8000000u;
const BVH_EXIT: u32 = 0xf0000000u;
const NO_INSTANCE: u32 = 0xffffffffu;
const NO_MATERIAL: u32 = 0xffffffffu;
const PI: f32 = 3.14159265358979;
// Spawned rays start this many times a hit's error magnitude (`Surface.err`) off the surface:
// 2^-18, sixteen times the few f32 roundings (2^-22 relative each) that place a hit point.
const OFFSET_ERR: f32 = 3.814697265625e-6;

// Specialisation, decided by measurement (BENCHMARKS.md, "Pipeline constants or uniforms" and
// "Constant or uniform counts, by the render's size"): without a BVH the primitive loops can run
// over constant counts (unrolled and folded: 10-46% of the trace, but a longer compile), which the
// host chooses for renders large enough to repay it; otherwise, and always through a BVH (where
// the counts only split primitive indices), they are read from `params`, and one more primitive
// does not recompile the kernel. The light count stays a constant; the render settings are
// always read from `params` (free), so changing samples, depth or cut-off never recompiles.
#ifdef HAS_UNIFORM_COUNTS
var<private> n_spheres: u32;
var<private> n_polygons: u32;
var<private> n_discs: u32;
var<private> n_boxes: u32;
var<private> n_cylinders: u32;
var<private> n_triangles: u32;
var<private> n_planes: u32;
#else
override n_spheres: u32 = 0u;
override n_polygons: u32 = 0u;
override n_discs: u32 = 0u;
override n_boxes: u32 = 0u;
override n_cylinders: u32 = 0u;
override n_triangles: u32 = 0u;
override n_planes: u32 = 0u;
#endif
// first_<kind>_ix() and end_<kind>_ix(): where each kind lies in the primitive index.
#include "kinds.wgsl"
override n_lights: u32 = 0u;
var<private> max_depth: u32;
var<private> cutoff: f32;
var<private> n_samples: u32;
var<private> n_strata_x: u32;
var<private> n_strata_y: u32;
#ifdef HAS_AREA_LIGHTS
// The pixel's hash and the sample being traced: area light samples follow the pixel's strata.
var<private> pixel_key: u32;
var<private> sample_ix: u32;
#endif

struct Params {
    p00: vec3<f32>,
    width: u32,
    du: vec3<f32>,
    height: u32,
    dv: vec3<f32>,
    band_y0: u32,
    background: vec3<f32>,
    ambient: f32,
    band_height: u32,
    inv_samples: f32,
    // The sample this dispatch traces: one dispatch per sample keeps each invocation's work to
    // one ray tree (lavapipe caps the loop iterations of an invocation at 65535).
    sample_ix: u32,
    n_spheres: u32,
    n_polygons: u32,
    n_triangles: u32,
    max_depth: u32,
    cutoff: f32,
    n_samples: u32,
    // The sample grid's columns and rows (Prepared::strata).
    n_strata_x: u32,
    // A primary ray cone's spread angle per unit of |p00 + x·du + y·dv| (Prepared::cone_spread).
    cone_spread: f32,
    n_strata_y: u32,
    // The passes of this render, samples sample_begin..sample_end of the n_samples pattern (a
    // partial render traces part of them).
    sample_begin: u32,
    sample_end: u32,
    // Invocations per listed pixel (HAS_PIXEL_LIST): 1 traces sample_ix of each entry, n > 1
    // traces samples sample_ix..sample_ix + n of each entry on n neighbouring invocations, one
    // sample value each, which the host sums (adaptive refinement: the subsamples of one pixel
    // take the same paths, so a SIMD group stays coherent where a run of scattered edge pixels
    // would not).
    n_lanes: u32,
    n_discs: u32,
    n_planes: u32,
    n_boxes: u32,
    n_cylinders: u32,
    // The thin lens (HAS_LENS, Camera::aperture and focus_distance).
    aperture: f32,
    focus_distance: f32,
    // The environment (HAS_ENVIRONMENT, Scene::environment): its base level's texture info, its
    // intensity, its turn about +y in radians.
    env_texture_ix: u32,
    env_intensity: f32,
    env_rotate: f32,
}

struct Status {
    n_nan: atomic<u32>,
    n_stack_overflow: atomic<u32>,
    n_depth_cap: atomic<u32>,
    n_cutoff: atomic<u32>,
    n_bvh_overflow: atomic<u32>,
    // Spawned rays whose weight left [0, 1] in some channel (or a Fresnel factor outside [0, 1]):
    // energy created, a bug.
    n_weight_range: atomic<u32>,
}

struct Material {
    color: vec3<f32>,
    kind: u32,
    ka: f32,
    kd: f32,
    ks: f32,
    shininess: f32,
    reflect: f32,
    ior: f32,
    texture_ix: u32,
    _pad0: u32,
}

// A point light at `position`, (kind LIGHT_DIRECTIONAL) sunlight arriving from the unit
// direction `position` points to, (LIGHT_RECTANGLE) the parallelogram position + u·edge1 +
// v·edge2, or (LIGHT_SPHERE) a sphere about `position`. `radiance` is one sample's share:
// an area light's is split over its n_x × n_y samples per hit (1 × 1 for the others).
struct Light {
    position: vec3<f32>,
    kind: u32,
    radiance: vec3<f32>,
    n_x: u32,
    edge1: vec3<f32>,
    n_y: u32,
    edge2: vec3<f32>,
    radius: f32,
}

struct Sphere {
    center: vec3<f32>,
    radius: f32,
    material_ix: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    // Unit quaternion (xyz, w) turning world directions into the sphere's texture frame; read
    // only for texture coordinates.
    frame: vec4<f32>,
}

// A planar polygon: plane through `origin` (its point nearest the camera) with a 2D frame (u_axis, v_axis),
// covered by n_tris triangles of `poly_tris` starting at first_tri_ix; `bbox` (min.xy, max.xy)
// bounds it in that frame and rejects most rays that hit the plane before any triangle is read.
struct Polygon {
    origin: vec3<f32>,
    material_ix: u32,
    normal: vec3<f32>,
    first_tri_ix: u32,
    u_axis: vec3<f32>,
    n_tris: u32,
    v_axis: vec3<f32>,
    flags: u32,
    bbox: vec4<f32>,
}

// One triangle of a polygon's triangulation in the polygon's 2D frame. Line i (a, b, c, 1/L_i(v_i))
// is the edge opposite vertex i, positive inside; an edge shared by two triangles is stored as
// exactly negated coefficients, so every point on it is inside at least one of them (no cracks).
struct PolyTri {
    l0: vec4<f32>,
    l1: vec4<f32>,
    l2: vec4<f32>,
    uv01: vec4<f32>,
    uv2: vec2<f32>,
    _pad0: vec2<f32>,
}

// A flat disc (an annulus where inner2 > 0) in a frame like a polygon's: its plane through
// `origin`, the plane's point nearest the camera, and its centre at `center` in the frame
// (u_axis, v_axis); radii squared. Texture coordinates are uv_offset + uv_mul · (local − center).
struct Disc {
    origin: vec3<f32>,
    material_ix: u32,
    normal: vec3<f32>,
    radius2: f32,
    u_axis: vec3<f32>,
    inner2: f32,
    v_axis: vec3<f32>,
    uv_mul: f32,
    center: vec2<f32>,
    uv_offset: f32,
    _pad0: f32,
}

// A box (Cuboid: one vocabulary with the host, where `Box` is Rust's) in its own frame (x_axis,
// y_axis, z_axis) from `origin`, the box's point nearest the camera: it spans lo..hi there. On a
// face whose u (or v) runs along +axis a, the coordinate is uv_lo[a] + uv_mul[a] · q[a], along
// −axis a uv_hi[a] − uv_mul[a] · q[a], q the position in the frame (box_uv, shade.wgsl).
struct Cuboid {
    origin: vec3<f32>,
    material_ix: u32,
    x_axis: vec3<f32>,
    _pad0: f32,
    y_axis: vec3<f32>,
    _pad1: f32,
    z_axis: vec3<f32>,
    _pad2: f32,
    lo: vec3<f32>,
    _pad3: f32,
    hi: vec3<f32>,
    _pad4: f32,
    uv_mul: vec3<f32>,
    _pad5: f32,
    uv_lo: vec3<f32>,
    _pad6: f32,
    uv_hi: vec3<f32>,
    _pad7: f32,
}

// A cylinder in its frame (x_axis, axis, z_axis) from `origin`, the axis's point nearest the
// camera: the tube of `radius` runs lo..hi along the axis, closed by discs there unless `open`.
// Texture: the tube's v is v_origin + y · inv_len; a cap's (u, v) are 0.5 + (±cap_u, cap_v) ·
// (x, z) / (2 radius), + on the top (the disc rule for its normal).
struct Cylinder {
    origin: vec3<f32>,
    material_ix: u32,
    axis: vec3<f32>,
    radius: f32,
    x_axis: vec3<f32>,
    lo: f32,
    z_axis: vec3<f32>,
    hi: f32,
    cap_u: vec2<f32>,
    cap_v: vec2<f32>,
    v_origin: f32,
    inv_len: f32,
    open: u32,
    _pad0: u32,
}

// An infinite plane through `origin`, its point nearest the camera, with its texture frame;
// texture coordinates are uv_scale · local + (uv_offset_u, uv_offset_v).
struct Plane {
    origin: vec3<f32>,
    material_ix: u32,
    normal: vec3<f32>,
    uv_scale: f32,
    u_axis: vec3<f32>,
    uv_offset_u: f32,
    v_axis: vec3<f32>,
    uv_offset_v: f32,
}

// A mesh triangle, camera-relative (the hot part: what intersection reads).
struct Triangle {
    v0: vec3<f32>,
    material_ix: u32,
    v1: vec3<f32>,
    _pad0: u32,
    v2: vec3<f32>,
    _pad1: u32,
}

// Shading normals and texture coordinates of a triangle's corners (read only at hits).
struct TriShade {
    n0: vec3<f32>,
    _pad0: f32,
    n1: vec3<f32>,
    _pad1: f32,
    n2: vec3<f32>,
    _pad2: f32,
    uv01: vec4<f32>,
    uv2: vec2<f32>,
    _pad3: vec2<f32>,
}

// An inner BVH node holding its two children's boxes, quantized to 8 bits per plane on a grid of
// 2^exp steps from an origin: frame = (origin bits x, y, z; exponent bytes x | y << 8 | z << 16
// and the leaf flags and counts above them); q = (per axis lo_l | hi_l << 8 | lo_r << 16 |
// hi_r << 24; first). Every dequantized plane origin + q * 2^exp is exact in f32 and the boxes
// contain the children's f32 bounds. Nodes are in depth-first order, so a node's first inner
// child is the next node and `first` names the other child (an inner node or a leaf's first
// primitive; two leaves' primitives are adjacent). Two vec4 members because lavapipe loads
// storage one member per SIMD lane at a time: a visit costs two such loads.
struct BvhNode {
    frame: vec4<u32>,
    q: vec4<u32>,
}

// An instance of a shared mesh: object → camera-relative world and back as 3×4 row-major
// matrices (rows (m_r0, m_r1, m_r2, t_r)), its mesh's root node in bvh_nodes, where its mesh's
// triangles start in accel_prims (ray queries) and its material (NO_MATERIAL: the triangles'
// own).
struct Instance {
    to_world: array<vec4<f32>, 3>,
    to_object: array<vec4<f32>, 3>,
    root: u32,
    accel_first: u32,
    material_ix: u32,
    _pad0: u32,
}

// One mip level of a texture; a texture's levels are consecutive entries from its full size
// down to 1×1, and each entry holds their count.
struct TextureInfo {
    offset: u32,
    width: u32,
    height: u32,
    n_levels: u32,
}

// HAS_UNIFORM_SCENE (chosen by the host for the device, `gpu::tuning::uniform_scene`): the small
// per-object tables (and the polygons' triangles) are uniform arrays of a fixed 64 KiB, the WebGPU uniform binding limit, the
// buffers padded to it. On lavapipe a uniform load at a per-lane address is one gather, a storage
// load a scalar load per lane (since Mesa 24.1 unrolled, a branch per lane and component): the
// showcase compiles 30-40% faster on Mesa 25 and traces up to 25% faster (BENCHMARKS.md).
// lavapipe's inlining of uniform values that steer control flow (why `params` is storage) was
// looked for and not seen with these: no scene of the 29 committed compiles twice, not even a
// directional light's kind read at a constant index (Mesa 22.3.6 and 25.0.7).
// The capacities are UNIFORM_TABLE_BYTES / the struct's size (`encode::bindings::Binding::capacity`).
const UNIFORM_TABLE_BYTES: u32 = 65536u;

// A read-only storage buffer, not a uniform: lavapipe inlines uniform values that steer control
// flow into a new shader variant per distinct value (a compile, or a disk-cache load, per band
// and per sample pass); storage is never inlined.
@group(0) @binding(0) var<storage, read> params: Params;
@group(0) @binding(1) var<storage, read_write> status: Status;
// rgb: radiance summed over samples; alpha: the bits of the u32 count of rays traced for the pixel.
@group(0) @binding(2) var<storage, read_write> framebuffer: array<vec4<f32>>;
#ifdef HAS_OBJECTS
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(3) var<uniform> materials: array<Material, UNIFORM_TABLE_BYTES / 48u>;
#else
@group(0) @binding(3) var<storage, read> materials: array<Material>;
#endif
#endif
#ifdef HAS_LIGHTS
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(4) var<uniform> lights: array<Light, UNIFORM_TABLE_BYTES / 64u>;
#else
@group(0) @binding(4) var<storage, read> lights: array<Light>;
#endif
#endif
#ifdef HAS_SPHERES
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(5) var<uniform> spheres: array<Sphere, UNIFORM_TABLE_BYTES / 48u>;
#else
@group(0) @binding(5) var<storage, read> spheres: array<Sphere>;
#endif
#endif
#ifdef HAS_POLYGONS
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(6) var<uniform> polygons: array<Polygon, UNIFORM_TABLE_BYTES / 80u>;
#else
@group(0) @binding(6) var<storage, read> polygons: array<Polygon>;
#endif
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(7) var<uniform> poly_tris: array<PolyTri, UNIFORM_TABLE_BYTES / 80u>;
#else
@group(0) @binding(7) var<storage, read> poly_tris: array<PolyTri>;
#endif
#endif
#ifdef HAS_DISCS
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(10) var<uniform> discs: array<Disc, UNIFORM_TABLE_BYTES / 80u>;
#else
@group(0) @binding(10) var<storage, read> discs: array<Disc>;
#endif
#endif
#ifdef HAS_BOXES
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(18) var<uniform> boxes: array<Cuboid, UNIFORM_TABLE_BYTES / 144u>;
#else
@group(0) @binding(18) var<storage, read> boxes: array<Cuboid>;
#endif
#endif
#ifdef HAS_CYLINDERS
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(19) var<uniform> cylinders: array<Cylinder, UNIFORM_TABLE_BYTES / 96u>;
#else
@group(0) @binding(19) var<storage, read> cylinders: array<Cylinder>;
#endif
#endif
#ifdef HAS_PLANES
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(17) var<uniform> planes: array<Plane, UNIFORM_TABLE_BYTES / 64u>;
#else
@group(0) @binding(17) var<storage, read> planes: array<Plane>;
#endif
#endif
#ifdef HAS_AOV
// Diagnostic buffers per pixel, beside the framebuffer: (primary hit prim_ix or -1, share of the
// lights on the lit side that are visible at the primary hit or -1, deepest ray traced, weight cut
// by the depth cap and the cut-off — an upper bound on the truncation, in units of radiance).
@group(0) @binding(15) var<storage, read_write> aov: array<vec4<f32>>;
#endif
#ifdef HAS_PIXEL_LIST
// The pixels an adaptive pass traces (y · width + x), in the order the framebuffer holds them.
@group(0) @binding(16) var<storage, read> pixel_list: array<u32>;
#endif
#ifdef HAS_TRIANGLES
@group(0) @binding(11) var<storage, read> triangles: array<Triangle>;
@group(0) @binding(12) var<storage, read> tri_shades: array<TriShade>;
#endif
#ifdef HAS_BVH
@group(0) @binding(13) var<storage, read> bvh_nodes: array<BvhNode>;
@group(0) @binding(14) var<storage, read> bvh_prims: array<u32>;
#endif
#ifdef HAS_INSTANCES
@group(0) @binding(22) var<storage, read> instances: array<Instance>;
#endif
#ifdef HAS_RAY_QUERY
// The driver's acceleration structure (gpu/accel.rs): the bounded primitives before the
// triangles as boxes, the triangles as triangles, both in spatial order; box k is prim_ix
// accel_prims[k], triangle k prim_ix accel_prims[first_triangle_ix() + k].
@group(0) @binding(20) var accel: acceleration_structure;
@group(0) @binding(21) var<storage, read> accel_prims: array<u32>;
#endif
#ifdef HAS_TEXTURES
#ifdef HAS_UNIFORM_SCENE
@group(0) @binding(8) var<uniform> texture_infos: array<TextureInfo, UNIFORM_TABLE_BYTES / 16u>;
#else
@group(0) @binding(8) var<storage, read> texture_infos: array<TextureInfo>;
#endif
// Linear RGB texels as packed half floats: (r | g << 16, b).
@group(0) @binding(9) var<storage, read> texels: array<vec2<u32>>;
#endif

struct Ray {
    origin: vec3<f32>,
    dir: vec3<f32>,
    // The primitive the ray leaves, and whether it leaves into that primitive's interior: a ray
    // cannot re-hit the plane it leaves, nor the near side of the sphere it leaves.
    origin_prim_ix: u32,
    inward: bool,
#ifdef HAS_INSTANCES
    // The instance whose triangle it leaves (its triangles' indices are every instance's).
    origin_instance_ix: u32,
#endif
}

struct Hit {
    t: f32,
    prim_ix: u32,
    // Hit position in a polygon's 2D frame, or a triangle's barycentrics of v1 and v2.
    local: vec2<f32>,
#ifdef HAS_INSTANCES
    // The instance the triangle was met in, or NO_INSTANCE.
    instance_ix: u32,
#endif
}

// A hit outside every instance.
fn hit_at(t: f32, prim_ix: u32, local: vec2<f32>) -> Hit {
    var h: Hit;
    h.t = t;
    h.prim_ix = prim_ix;
    h.local = local;
#ifdef HAS_INSTANCES
    h.instance_ix = NO_INSTANCE;
#endif
    return h;
}

// A ray from `origin` that leaves nothing (camera rays).
fn fresh_ray(origin: vec3<f32>, dir: vec3<f32>) -> Ray {
    return ray_leaving(origin, dir, NO_PRIM, NO_INSTANCE, false);
}

// A ray leaving primitive `prim_ix` (of instance `instance_ix`, NO_INSTANCE outside one),
// into its interior where `inward`.
fn ray_leaving(origin: vec3<f32>, dir: vec3<f32>, prim_ix: u32, instance_ix: u32, inward: bool) -> Ray {
    var r: Ray;
    r.origin = origin;
    r.dir = dir;
    r.origin_prim_ix = prim_ix;
    r.inward = inward;
#ifdef HAS_INSTANCES
    r.origin_instance_ix = instance_ix;
#endif
    return r;
}

// The instance a hit was met in (NO_INSTANCE without instancing).
fn hit_instance(hit: Hit) -> u32 {
#ifdef HAS_INSTANCES
    return hit.instance_ix;
#else
    return NO_INSTANCE;
#endif
}

// Per-invocation event counts, summed into `status` once per workgroup.
var<private> n_rays: u32;
var<private> n_depth_cap: u32;
var<private> n_stack_overflow: u32;
var<private> n_cutoff: u32;
var<private> n_bvh_overflow: u32;
var<private> n_weight_range: u32;
#ifdef HAS_AOV
var<private> aov_hit: f32;
var<private> aov_lit: u32;
var<private> aov_visible: u32;
var<private> aov_depth: u32;
var<private> aov_cut: f32;
var<private> aov_primary: bool;
#endif
