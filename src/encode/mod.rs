//! Scene to GPU data: camera-relative f32 structs, the kernel variant's feature set and override constants.

pub mod bvh;
pub mod types;

use crate::scene::{LightKind, MaterialKind, Scene};
use glam::DVec3;
use std::collections::BTreeSet;
pub use types::*;

/// What the scene uses; each becomes a `#ifdef` of the kernel, so unused features cost nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Features {
    pub objects: bool,
    pub spheres: bool,
    pub polygons: bool,
    pub lights: bool,
    pub textures: bool,
    pub bounces: bool,
    pub glass: bool,
    pub triangles: bool,
    pub bvh: bool,
    /// Diagnostic buffers (hit id, shadow share, depth, cut weight); set by the caller.
    pub aov: bool,
    /// Some polygon is not a rectangle in its frame, so inside tests need its triangles.
    pub polygon_tris: bool,
    /// Some light is directional.
    pub directional: bool,
}

impl Features {
    pub fn defines(&self) -> BTreeSet<String> {
        [
            (self.objects, "HAS_OBJECTS"),
            (self.spheres, "HAS_SPHERES"),
            (self.polygons, "HAS_POLYGONS"),
            (self.lights, "HAS_LIGHTS"),
            (self.textures, "HAS_TEXTURES"),
            (self.bounces, "HAS_BOUNCES"),
            (self.glass, "HAS_GLASS"),
            (self.triangles, "HAS_TRIANGLES"),
            (self.bvh, "HAS_BVH"),
            (self.aov, "HAS_AOV"),
            (self.polygon_tris, "HAS_POLYGON_TRIS"),
            (self.directional, "HAS_DIRECTIONAL"),
        ]
        .into_iter()
        .filter(|(on, _)| *on)
        .map(|(_, name)| name.to_string())
        .collect()
    }
}

/// Everything the GPU needs for one render.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    pub features: Features,
    /// Band fields (`band_y0`, `band_height`) are set per dispatch.
    pub params: Params,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub spheres: Vec<Sphere>,
    pub polygons: Vec<Polygon>,
    pub poly_tris: Vec<PolyTri>,
    pub texture_infos: Vec<TextureInfo>,
    pub texels: Vec<[u32; 2]>,
    pub triangles: Vec<Triangle>,
    pub tri_shades: Vec<TriShade>,
    pub bvh_nodes: Vec<BvhNode>,
    pub bvh_prims: Vec<u32>,
    /// Host time spent building the BVH (zero without one).
    pub bvh_build_time: std::time::Duration,
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub max_depth: u32,
    pub cutoff: f32,
}

impl Encoded {
    /// Pipeline-overridable constants of shaders/common.wgsl.
    pub fn overrides(&self) -> Vec<(&'static str, f64)> {
        let strata = (self.samples as f64).sqrt().ceil();
        vec![
            ("n_spheres", self.spheres.len() as f64),
            ("n_polygons", self.polygons.len() as f64),
            ("n_lights", self.lights.len() as f64),
            ("n_triangles", self.triangles.len() as f64),
            ("max_depth", self.max_depth as f64),
            ("cutoff", self.cutoff as f64),
            ("n_samples", self.samples as f64),
            ("n_strata", strata),
        ]
    }
}

fn f3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// f32 to IEEE half bits, rounding to nearest even (what WGSL's unpack2x16float inverts).
pub fn f16_bits(x: f32) -> u16 {
    half::f16::from_f32(x).to_bits()
}

/// Flattens a validated scene into GPU structs, relative to the camera (computed in f64).
/// The primary ray through image position (x, y) (pixel units, y down) has the direction
/// `p00 + x·du + y·dv`, camera-relative. Shared by the kernel's parameters and the CPU reference.
pub fn pixel_basis(scene: &Scene) -> [DVec3; 3] {
    let r = &scene.render;
    let (right, up, forward) = scene.camera.basis();
    let tan_half = (scene.camera.fov.to_radians() * 0.5).tan();
    let aspect = r.width as f64 / r.height as f64;
    let p00 = forward - right * (tan_half * aspect) + up * tan_half;
    let du = right * (2.0 * tan_half * aspect / r.width as f64);
    let dv = -up * (2.0 * tan_half / r.height as f64);
    [p00, du, dv]
}

/// What the kernel knows of a polygon beyond the scene's description, in f64, camera-relative.
#[derive(Debug, Clone, PartialEq)]
pub struct PolygonFrame {
    /// The frame's origin: the point of the polygon's plane nearest the camera, so the plane is
    /// placed to the precision of its distance from the camera, not of its far corner's (a
    /// 1e4-wide floor under a camera 1e-3 above it keeps its height to 1e-10).
    pub origin: DVec3,
    /// 2D bounding box (min.xy, max.xy) in the polygon frame.
    pub bbox: [f64; 4],
    /// The polygon is its bounding box.
    pub rect: bool,
    /// Texture coordinates are one affine function of the position (the first triangle's).
    pub affine_uv: bool,
    /// Per triangle: the three edge lines (a, b, c, 1/L_i(v_i)), see `tri_lines`.
    pub tri_lines: Vec<[[f64; 4]; 3]>,
}

/// The frame of polygon `p` seen from `eye`; 2D positions are measured from `PolygonFrame::origin`.
pub fn polygon_frame(p: &crate::scene::Polygon, eye: DVec3) -> PolygonFrame {
    let v0 = p.vertices[0] - eye;
    let origin = p.normal * p.normal.dot(v0);
    let shift = glam::DVec2::new(v0.dot(p.u_axis), v0.dot(p.v_axis));
    let local: Vec<glam::DVec2> = (0..p.vertices.len()).map(|i| p.local(i) + shift).collect();
    let lo = local.iter().fold(glam::DVec2::splat(f64::INFINITY), |m, v| m.min(*v));
    let hi = local.iter().fold(glam::DVec2::splat(f64::NEG_INFINITY), |m, v| m.max(*v));
    let eps = 1e-9 * (hi - lo).max_element();
    let on_corner = |v: &glam::DVec2| {
        ((v.x - lo.x).abs() <= eps || (v.x - hi.x).abs() <= eps) && ((v.y - lo.y).abs() <= eps || (v.y - hi.y).abs() <= eps)
    };
    PolygonFrame {
        origin,
        bbox: [lo.x, lo.y, hi.x, hi.y],
        // Four vertices on the box's corners of a simple polygon are the four distinct corners.
        rect: local.len() == 4 && local.iter().all(on_corner),
        affine_uv: uv_is_affine(p, &local),
        tri_lines: p.triangles.iter().map(|t| tri_lines(&local, *t)).collect(),
    }
}

/// Whether to trace through a BVH; `Auto` uses one for meshes or more than 32 primitives, where
/// it wins over testing every primitive (the brute-force loop is kept as a debug option).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BvhChoice {
    #[default]
    Auto,
    Always,
    Never,
}

pub fn encode(scene: &Scene) -> Encoded {
    encode_with(scene, BvhChoice::Auto)
}

/// Bounds of every primitive in prim_ix order (spheres, polygons, triangles), camera-relative.
pub fn prim_bounds(scene: &Scene) -> Vec<bvh::Bounds> {
    let eye = scene.camera.position;
    let of_points = |pts: &mut dyn Iterator<Item = DVec3>| pts.fold(bvh::Bounds::EMPTY, |b, p| b.grow(p - eye));
    let spheres = scene.spheres.iter().map(|s| bvh::Bounds { lo: s.center - eye - s.radius, hi: s.center - eye + s.radius });
    let polygons = scene.polygons.iter().map(|p| of_points(&mut p.vertices.iter().copied()));
    let triangles = scene.triangles.iter().map(|t| of_points(&mut t.v.iter().copied()));
    spheres.chain(polygons).chain(triangles).collect()
}

/// The most primitives `BvhChoice::Never` (brute force, a debug option) is allowed: every ray
/// tests every primitive, and lavapipe stops an invocation after 65535 loop iterations.
pub const BRUTE_FORCE_MAX_PRIMS: usize = 4096;

/// The number of primitives above which `BvhChoice::Auto` builds a BVH.
pub const BVH_THRESHOLD: usize = 32;

pub fn encode_with(scene: &Scene, bvh_choice: BvhChoice) -> Encoded {
    let r = &scene.render;
    let eye = scene.camera.position;
    let [p00, du, dv] = pixel_basis(scene);

    let mut used_materials = vec![false; scene.materials.len()];
    for s in &scene.spheres {
        used_materials[s.material_ix] = true;
    }
    for p in &scene.polygons {
        used_materials[p.material_ix] = true;
    }
    for t in &scene.triangles {
        used_materials[t.material_ix] = true;
    }
    // Only textures a used material samples are uploaded.
    let mut texture_slot = vec![None; scene.textures.len()];
    let mut texture_infos = Vec::new();
    let mut texels = Vec::new();
    for (m, _) in scene.materials.iter().zip(&used_materials).filter(|(m, used)| **used && m.kind == MaterialKind::Phong) {
        if let Some(t) = m.texture_ix {
            if texture_slot[t].is_none() {
                let tex = &scene.textures[t];
                texture_slot[t] = Some(texture_infos.len() as u32);
                texture_infos.push(TextureInfo { offset: texels.len() as u32, width: tex.width, height: tex.height, _pad0: 0 });
                texels.extend(tex.texels.iter().map(|c| {
                    let [r, g, b] = c.map(f16_bits);
                    [u32::from(r) | (u32::from(g) << 16), u32::from(b)]
                }));
            }
        }
    }
    let materials: Vec<Material> = scene
        .materials
        .iter()
        .map(|m| Material {
            color: f3(m.color),
            kind: match m.kind {
                MaterialKind::Phong => MATERIAL_PHONG,
                MaterialKind::Mirror => MATERIAL_MIRROR,
                MaterialKind::Glass => MATERIAL_GLASS,
            },
            ka: m.ka as f32,
            kd: m.kd as f32,
            ks: m.ks as f32,
            shininess: m.shininess as f32,
            reflect: m.reflect as f32,
            ior: m.ior as f32,
            texture_ix: m.texture_ix.and_then(|t| texture_slot[t]).unwrap_or(NO_TEXTURE),
            _pad0: 0,
        })
        .collect();

    let spheres = scene
        .spheres
        .iter()
        .map(|s| Sphere {
            center: f3(s.center - eye),
            radius: s.radius as f32,
            material_ix: s.material_ix as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
            frame: s.rotation.inverse().as_quat().to_array(),
        })
        .collect::<Vec<_>>();

    let mut polygons = Vec::new();
    let mut poly_tris = Vec::new();
    for p in &scene.polygons {
        let frame = polygon_frame(p, eye);
        polygons.push(Polygon {
            origin: f3(frame.origin),
            material_ix: p.material_ix as u32,
            normal: f3(p.normal),
            first_tri_ix: poly_tris.len() as u32,
            u_axis: f3(p.u_axis),
            n_tris: p.triangles.len() as u32,
            v_axis: f3(p.v_axis),
            flags: if frame.rect { POLYGON_RECT } else { 0 } | if frame.affine_uv { POLYGON_AFFINE_UV } else { 0 },
            bbox: frame.bbox.map(|c| c as f32),
        });
        poly_tris.extend(p.triangles.iter().zip(&frame.tri_lines).map(|(t, lines)| encode_tri(p, *t, lines)));
    }

    let triangles: Vec<Triangle> = scene
        .triangles
        .iter()
        .map(|t| Triangle {
            v0: f3(t.v[0] - eye),
            material_ix: t.material_ix as u32,
            v1: f3(t.v[1] - eye),
            _pad0: 0,
            v2: f3(t.v[2] - eye),
            _pad1: 0,
        })
        .collect();
    let tri_shades: Vec<TriShade> = scene
        .triangles
        .iter()
        .map(|t| TriShade {
            n0: f3(t.n[0]),
            _pad0: 0.0,
            n1: f3(t.n[1]),
            _pad1: 0.0,
            n2: f3(t.n[2]),
            _pad2: 0.0,
            uv01: [t.uv[0].x as f32, t.uv[0].y as f32, t.uv[1].x as f32, t.uv[1].y as f32],
            uv2: [t.uv[2].x as f32, t.uv[2].y as f32],
            _pad3: [0.0; 2],
        })
        .collect();
    let n_prims = spheres.len() + polygons.len() + triangles.len();
    let use_bvh = n_prims > 0
        && match bvh_choice {
            BvhChoice::Auto => !triangles.is_empty() || n_prims > BVH_THRESHOLD,
            BvhChoice::Always => true,
            BvhChoice::Never => false,
        };
    let build_start = std::time::Instant::now();
    let (bvh_nodes, bvh_prims) = if use_bvh {
        let tree = bvh::build(&prim_bounds(scene));
        let nodes = bvh::pack(&tree);
        (nodes, tree.prims)
    } else {
        (Vec::new(), Vec::new())
    };
    let bvh_build_time = if use_bvh { build_start.elapsed() } else { std::time::Duration::ZERO };
    let used = |kind| scene.materials.iter().zip(&used_materials).any(|(m, u)| *u && m.kind == kind);
    let any_reflect =
        scene.materials.iter().zip(&used_materials).any(|(m, u)| *u && m.kind == MaterialKind::Phong && m.reflect > 0.0);
    let objects = n_prims > 0;
    let lights: Vec<Light> = scene
        .lights
        .iter()
        .map(|l| {
            let (position, kind) = match l.kind {
                LightKind::Point(p) => (p - eye, LIGHT_POINT),
                LightKind::Directional(d) => (-d, LIGHT_DIRECTIONAL),
            };
            Light { position: f3(position), kind, radiance: f3(l.color * l.intensity), _pad0: 0 }
        })
        .collect();
    // Mirrors and glass shade (their highlight) only where they have one.
    let highlights = scene.materials.iter().zip(&used_materials).any(|(m, u)| *u && m.kind != MaterialKind::Phong && m.ks > 0.0);
    let lit = !lights.is_empty() && (used(MaterialKind::Phong) || highlights);
    let features = Features {
        objects,
        spheres: !spheres.is_empty(),
        polygons: !polygons.is_empty(),
        lights: lit,
        directional: lit && lights.iter().any(|l| l.kind == LIGHT_DIRECTIONAL),
        textures: !texture_infos.is_empty(),
        bounces: any_reflect || used(MaterialKind::Mirror) || used(MaterialKind::Glass),
        glass: used(MaterialKind::Glass),
        triangles: !triangles.is_empty(),
        bvh: use_bvh,
        aov: false,
        polygon_tris: polygons.iter().any(|p| p.flags & POLYGON_RECT == 0),
    };
    Encoded {
        features,
        params: Params {
            p00: f3(p00),
            width: r.width,
            du: f3(du),
            height: r.height,
            dv: f3(dv),
            band_y0: 0,
            background: f3(r.background),
            ambient: r.ambient as f32,
            band_height: r.height,
            inv_samples: 1.0 / r.samples as f32,
            sample_ix: 0,
            _pad0: 0,
        },
        materials: if objects { materials } else { Vec::new() },
        lights: if features.lights { lights } else { Vec::new() },
        spheres,
        polygons,
        poly_tris,
        texture_infos,
        texels,
        triangles,
        tri_shades,
        bvh_nodes,
        bvh_prims,
        bvh_build_time,
        width: r.width,
        height: r.height,
        samples: r.samples,
        max_depth: r.max_depth,
        cutoff: r.cutoff as f32,
    }
}

/// Whether the first triangle's linear uv interpolation reproduces every vertex's uv.
fn uv_is_affine(p: &crate::scene::Polygon, local: &[glam::DVec2]) -> bool {
    let [i0, i1, i2] = p.triangles[0];
    let (a, b, c) = (local[i0], local[i1], local[i2]);
    let det = (b - a).perp_dot(c - a);
    let scale = p.uvs.iter().fold(1.0f64, |m, uv| m.max(uv.abs().max_element()));
    local.iter().zip(&p.uvs).all(|(q, uv)| {
        let w1 = (q - a).perp_dot(c - a) / det;
        let w2 = (b - a).perp_dot(q - a) / det;
        let fit = p.uvs[i0] + (p.uvs[i1] - p.uvs[i0]) * w1 + (p.uvs[i2] - p.uvs[i0]) * w2;
        (fit - *uv).abs().max_element() <= 1e-9 * scale
    })
}

/// Edge lines of triangle `t` (indices into the polygon's 2D vertices `local`): line i is the edge
/// opposite vertex i, (a, b, c) with a·x + b·y + c > 0 inside, and 1 / L_i(v_i) for barycentrics. The line of an edge
/// is computed once, from its lower-indexed vertex, and negated exactly where the triangle runs the
/// edge the other way, so neighbouring triangles share it bit for bit.
pub fn tri_lines(local: &[glam::DVec2], t: [usize; 3]) -> [[f64; 4]; 3] {
    let line = |a: usize, b: usize, opposite: usize| -> [f64; 4] {
        let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
        let (pa, pb) = (local[lo], local[hi]);
        let (la, lb) = (-(pb.y - pa.y), pb.x - pa.x);
        let lc = -(la * pa.x + lb * pa.y);
        let (la, lb, lc) = (sign * la, sign * lb, sign * lc);
        let q = local[opposite];
        [la, lb, lc, 1.0 / (la * q.x + lb * q.y + lc)]
    };
    [line(t[1], t[2], t[0]), line(t[2], t[0], t[1]), line(t[0], t[1], t[2])]
}

fn encode_tri(p: &crate::scene::Polygon, t: [usize; 3], lines: &[[f64; 4]; 3]) -> PolyTri {
    // Negation commutes with rounding, so shared edges stay exact negatives in f32.
    let pack = |l: &[f64; 4]| l.map(|c| c as f32);
    let uv = |i: usize| p.uvs[t[i]].as_vec2();
    PolyTri {
        l0: pack(&lines[0]),
        l1: pack(&lines[1]),
        l2: pack(&lines[2]),
        uv01: [uv(0).x, uv(0).y, uv(1).x, uv(1).y],
        uv2: uv(2).to_array(),
        _pad0: [0.0; 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_floats_round_to_nearest_even() {
        assert_eq!(f16_bits(0.0), 0);
        assert_eq!(f16_bits(1.0), 0x3c00);
        assert_eq!(f16_bits(0.5), 0x3800);
        assert_eq!(f16_bits(65504.0), 0x7bff);
        assert_eq!(f16_bits(1e6), 0x7c00);
        assert_eq!(f16_bits(f32::from_bits(0x3f80_1000)), 0x3c00, "halfway rounds to even");
        assert_eq!(f16_bits(f32::from_bits(0x3f80_3000)), 0x3c02, "halfway rounds to even (odd case)");
        assert_eq!(f16_bits(5.960_464_5e-8), 0x0001, "smallest subnormal");
        assert_eq!(f16_bits(6.103_515_6e-5), 0x0400, "smallest normal");
    }
}
