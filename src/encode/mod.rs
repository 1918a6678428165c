//! The prepared scene packed into the kernel's f32 structs, its buffers by binding name and the variant's override constants.

pub mod bindings;
pub mod types;

use crate::prepare::{Features, Prepared};
use crate::scene::kinds::{Kind, KINDS};
use crate::scene::{LightKind, MaterialKind};
use glam::DVec3;
pub use types::*;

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
    pub discs: Vec<Disc>,
    pub planes: Vec<Plane>,
    pub boxes: Vec<Cuboid>,
    pub cylinders: Vec<Cylinder>,
    pub texture_infos: Vec<TextureInfo>,
    pub texels: Vec<[u32; 2]>,
    pub triangles: Vec<Triangle>,
    pub tri_shades: Vec<TriShade>,
    pub bvh_nodes: Vec<BvhNode>,
    pub bvh_prims: Vec<u32>,
    /// The instances of shared meshes (their bottom levels follow the top level in `bvh_nodes`
    /// and `bvh_prims`).
    pub instances: Vec<Instance>,
    /// The driver's acceleration structure's inputs, filled only for `HAS_RAY_QUERY`
    /// (`accel_inputs`): the boxes of the bounded primitives before the triangles (min xyz, max
    /// xyz, rounded outward and padded), the triangles' corner indices, both in spatial order,
    /// and each one's prim_ix (boxes first, then triangles).
    pub aabbs: Vec<[f32; 6]>,
    pub accel_indices: Vec<u32>,
    pub accel_prims: Vec<u32>,
    /// The shared meshes' bottom levels and the instances of them (`accel_instances`).
    pub accel_instances: AccelInstances,
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub max_depth: u32,
    pub cutoff: f32,
}

impl Encoded {
    /// Pipeline-overridable constants of shaders/common.wgsl: the light count, and the primitive
    /// counts where no BVH is traced (see the measurement there).
    pub fn overrides(&self) -> Vec<(&'static str, f64)> {
        let mut constants = vec![("n_lights", self.lights.len() as f64)];
        if !self.features.uniform_counts {
            constants.extend(KINDS.map(|k| (k.wgsl_count(), self.count(k) as f64)));
        }
        constants
    }

    /// How many primitives of `kind` the buffers hold.
    pub fn count(&self, kind: Kind) -> usize {
        match kind {
            Kind::Sphere => self.spheres.len(),
            Kind::Polygon => self.polygons.len(),
            Kind::Disc => self.discs.len(),
            Kind::Box => self.boxes.len(),
            Kind::Cylinder => self.cylinders.len(),
            Kind::Plane => self.planes.len(),
            Kind::Triangle => self.triangles.len(),
        }
    }

    /// The contents of the scene buffer bound as `name` (see `bindings::BINDINGS`).
    pub fn scene_bytes(&self, name: &str) -> Option<&[u8]> {
        Some(match name {
            "materials" => bytemuck::cast_slice(&self.materials),
            "lights" => bytemuck::cast_slice(&self.lights),
            "spheres" => bytemuck::cast_slice(&self.spheres),
            "polygons" => bytemuck::cast_slice(&self.polygons),
            "poly_tris" => bytemuck::cast_slice(&self.poly_tris),
            "discs" => bytemuck::cast_slice(&self.discs),
            "planes" => bytemuck::cast_slice(&self.planes),
            "boxes" => bytemuck::cast_slice(&self.boxes),
            "cylinders" => bytemuck::cast_slice(&self.cylinders),
            "triangles" => bytemuck::cast_slice(&self.triangles),
            "tri_shades" => bytemuck::cast_slice(&self.tri_shades),
            "bvh_nodes" => bytemuck::cast_slice(&self.bvh_nodes),
            "bvh_prims" => bytemuck::cast_slice(&self.bvh_prims),
            "accel_prims" => bytemuck::cast_slice(&self.accel_prims),
            "instances" => bytemuck::cast_slice(&self.instances),
            "texture_infos" => bytemuck::cast_slice(&self.texture_infos),
            "texels" => bytemuck::cast_slice(&self.texels),
            _ => return None,
        })
    }
}

fn f3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// f32 to IEEE half bits, rounding to nearest even (what WGSL's unpack2x16float inverts).
pub fn f16_bits(x: f32) -> u16 {
    half::f16::from_f32(x).to_bits()
}

/// Packs the prepared scene into the kernel's f32 structs: every value is computed in f64 by
/// `prepare` and rounded once here.
pub fn encode(prep: &Prepared) -> Encoded {
    let features = prep.features;
    let r = &prep.settings;
    let (texture_slot, texture_infos, texels) = encode_textures(prep);
    let env_slot = prep.scene.environment.as_ref().and_then(|e| texture_slot[e.texture_ix]);
    let (polygons, poly_tris) = encode_polygons(prep);
    let (triangles, tri_shades) = encode_triangles(prep);
    let (bvh_nodes, bvh_prims, instances) = encode_bvh(prep);
    Encoded {
        features,
        params: encode_params(prep, env_slot),
        materials: if features.objects { encode_materials(prep, &texture_slot) } else { Vec::new() },
        lights: if features.lights { prep.lights.iter().map(encode_light).collect() } else { Vec::new() },
        spheres: prep.spheres.iter().map(encode_sphere).collect(),
        polygons,
        poly_tris,
        discs: prep.discs.iter().map(encode_disc).collect(),
        planes: prep.planes.iter().map(encode_plane).collect(),
        boxes: prep.boxes.iter().map(encode_box).collect(),
        cylinders: prep.cylinders.iter().map(encode_cylinder).collect(),
        texture_infos,
        texels,
        triangles,
        tri_shades,
        bvh_nodes,
        bvh_prims,
        instances,
        aabbs: Vec::new(),
        accel_indices: Vec::new(),
        accel_prims: Vec::new(),
        accel_instances: AccelInstances::default(),
        width: r.width,
        height: r.height,
        samples: r.samples,
        max_depth: r.max_depth,
        cutoff: r.cutoff as f32,
    }
}

/// The textures a used Phong material samples (only those are uploaded): each one's slot in
/// `texture_infos` by scene texture, its mip levels' infos, and their texels as halves.
fn encode_textures(prep: &Prepared) -> (Vec<Option<u32>>, Vec<TextureInfo>, Vec<[u32; 2]>) {
    let scene = prep.scene;
    let mut texture_slot = vec![None; scene.textures.len()];
    let mut texture_infos = Vec::new();
    let mut texels = Vec::new();
    let used = scene.materials.iter().zip(&prep.used_materials).filter(|(m, used)| **used && m.kind == MaterialKind::Phong);
    let environment = scene.environment.as_ref().filter(|_| prep.features.environment).map(|e| e.texture_ix);
    for t in used.filter_map(|(m, _)| m.texture_ix).chain(environment) {
        if texture_slot[t].is_some() {
            continue;
        }
        let tex = &scene.textures[t];
        texture_slot[t] = Some(texture_infos.len() as u32);
        for level in &tex.levels {
            let (width, height, n_levels) = (level.width, level.height, tex.levels.len() as u32);
            texture_infos.push(TextureInfo { offset: texels.len() as u32, width, height, n_levels });
            texels.extend(level.texels.iter().map(|c| {
                let [r, g, b] = c.map(f16_bits);
                [u32::from(r) | (u32::from(g) << 16), u32::from(b)]
            }));
        }
    }
    (texture_slot, texture_infos, texels)
}

/// Every material, its texture by its slot among the uploaded ones.
fn encode_materials(prep: &Prepared, texture_slot: &[Option<u32>]) -> Vec<Material> {
    prep.scene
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
        .collect()
}

fn encode_light(l: &crate::prepare::Light) -> Light {
    let (n_x, n_y) = l.strata;
    let mut out = Light { kind: LIGHT_POINT, radiance: f3(l.radiance / f64::from(n_x * n_y)), n_x, n_y, ..Light::default() };
    match l.kind {
        LightKind::Point(p) => out.position = f3(p),
        LightKind::Directional(d) => (out.position, out.kind) = (f3(d), LIGHT_DIRECTIONAL),
        LightKind::Rectangle { corner, edge1, edge2 } => {
            (out.position, out.edge1, out.edge2, out.kind) = (f3(corner), f3(edge1), f3(edge2), LIGHT_RECTANGLE)
        }
        LightKind::Sphere { center, radius } => (out.position, out.radius, out.kind) = (f3(center), radius as f32, LIGHT_SPHERE),
    }
    out
}

fn encode_sphere(s: &crate::prepare::Sphere) -> Sphere {
    Sphere {
        center: f3(s.center),
        radius: s.radius as f32,
        material_ix: s.material_ix as u32,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
        frame: s.frame.as_quat().to_array(),
    }
}

/// The polygons and, after one another, their triangles' edge lines and uvs.
fn encode_polygons(prep: &Prepared) -> (Vec<Polygon>, Vec<PolyTri>) {
    let mut polygons = Vec::new();
    let mut poly_tris = Vec::new();
    for p in &prep.polygons {
        let frame = &p.frame;
        polygons.push(Polygon {
            origin: f3(frame.origin),
            material_ix: p.material_ix as u32,
            normal: f3(p.normal),
            first_tri_ix: poly_tris.len() as u32,
            u_axis: f3(p.u_axis),
            n_tris: p.uvs.len() as u32,
            v_axis: f3(p.v_axis),
            flags: if frame.rect { POLYGON_RECT } else { 0 } | if frame.affine_uv { POLYGON_AFFINE_UV } else { 0 },
            bbox: frame.bbox.map(|c| c as f32),
        });
        poly_tris.extend(p.uvs.iter().zip(&frame.tri_lines).map(|(uvs, lines)| encode_tri(uvs, lines)));
    }
    (polygons, poly_tris)
}

/// The BVH's nodes and entries: the top level, then each shared mesh's bottom level (its
/// links and entries moved to where it lies, its entries primitive indices); and the instances,
/// each naming its mesh's root.
fn encode_bvh(prep: &Prepared) -> (Vec<BvhNode>, Vec<u32>, Vec<Instance>) {
    let Some(tree) = &prep.bvh else { return (Vec::new(), Vec::new(), Vec::new()) };
    let (mut nodes, mut prims) = (crate::bvh::pack(tree), tree.prims.clone());
    let mut roots = Vec::with_capacity(prep.mesh_levels.len());
    for level in &prep.mesh_levels {
        roots.push(nodes.len() as u32);
        nodes.extend(crate::bvh::pack_at(&level.bvh, nodes.len() as u32, prims.len() as u32));
        prims.extend(level.bvh.prims.iter().map(|p| level.first_prim + p));
    }
    let rows = |a: &glam::DAffine3| {
        let m = a.matrix3;
        std::array::from_fn(|r| [m.col(0)[r] as f32, m.col(1)[r] as f32, m.col(2)[r] as f32, a.translation[r] as f32])
    };
    let instances = prep
        .instances
        .iter()
        .map(|inst| Instance {
            to_world: rows(&inst.to_world),
            to_object: rows(&inst.to_object),
            root: roots[inst.mesh_ix],
            accel_first: 0,
            material_ix: inst.material_ix.map_or(NO_MATERIAL, |m| m as u32),
            _pad0: 0,
        })
        .collect();
    (nodes, prims, instances)
}

/// Mesh triangles: the corners intersection reads, and the normals and uvs read at hits.
fn encode_triangles(prep: &Prepared) -> (Vec<Triangle>, Vec<TriShade>) {
    let scene = prep.scene;
    let triangles = prep
        .triangles
        .iter()
        .zip(scene.all_triangles())
        .map(|(v, t)| Triangle {
            v0: f3(v[0]),
            material_ix: t.material_ix as u32,
            v1: f3(v[1]),
            _pad0: 0,
            v2: f3(v[2]),
            _pad1: 0,
        })
        .collect();
    let tri_shades = scene
        .all_triangles()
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
    (triangles, tri_shades)
}

/// The render's parameters for the whole image; the band fields are set per dispatch.
fn encode_params(prep: &Prepared, env_slot: Option<u32>) -> Params {
    let r = &prep.settings;
    let [p00, du, dv] = prep.basis;
    let count = |k: Kind| prep.ranges.count(k);
    Params {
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
        n_spheres: count(Kind::Sphere),
        n_polygons: count(Kind::Polygon),
        n_triangles: count(Kind::Triangle),
        max_depth: r.max_depth,
        cutoff: r.cutoff as f32,
        n_samples: r.samples,
        n_strata_x: prep.strata().0,
        cone_spread: prep.cone_spread() as f32,
        n_strata_y: prep.strata().1,
        sample_begin: prep.sample_range.0,
        sample_end: prep.sample_range.1,
        n_lanes: 1,
        n_discs: count(Kind::Disc),
        n_planes: count(Kind::Plane),
        n_boxes: count(Kind::Box),
        n_cylinders: count(Kind::Cylinder),
        aperture: prep.scene.camera.aperture as f32,
        focus_distance: prep.scene.camera.focus_distance as f32,
        env_texture_ix: env_slot.unwrap_or(0),
        env_intensity: prep.scene.environment.as_ref().map_or(0.0, |e| e.intensity as f32),
        env_rotate: prep.scene.environment.as_ref().map_or(0.0, |e| e.turn_radians() as f32),
    }
}

fn encode_disc(d: &crate::prepare::Disc) -> Disc {
    Disc {
        origin: f3(d.origin),
        material_ix: d.material_ix as u32,
        normal: f3(d.normal),
        radius2: (d.radius * d.radius) as f32,
        u_axis: f3(d.u_axis),
        inner2: (d.inner_radius * d.inner_radius) as f32,
        v_axis: f3(d.v_axis),
        uv_mul: d.uv_mul as f32,
        center: d.center.as_vec2().to_array(),
        uv_offset: d.uv_offset as f32,
        _pad0: 0.0,
    }
}

fn encode_box(b: &crate::prepare::Cuboid) -> Cuboid {
    Cuboid {
        origin: f3(b.origin),
        material_ix: b.material_ix as u32,
        x_axis: f3(b.axes[0]),
        y_axis: f3(b.axes[1]),
        z_axis: f3(b.axes[2]),
        lo: f3(b.lo),
        hi: f3(b.hi),
        uv_mul: f3(b.uv_mul),
        uv_lo: f3(b.uv_lo),
        uv_hi: f3(b.uv_hi),
        ..Cuboid::default()
    }
}

fn encode_cylinder(c: &crate::prepare::Cylinder) -> Cylinder {
    Cylinder {
        origin: f3(c.origin),
        material_ix: c.material_ix as u32,
        axis: f3(c.axis),
        radius: c.radius as f32,
        x_axis: f3(c.x_axis),
        lo: c.lo as f32,
        z_axis: f3(c.z_axis),
        hi: c.hi as f32,
        cap_u: c.cap_u.as_vec2().to_array(),
        cap_v: c.cap_v.as_vec2().to_array(),
        v_origin: c.v_origin as f32,
        inv_len: (1.0 / (c.hi - c.lo)) as f32,
        open: u32::from(c.open),
        _pad0: 0,
    }
}

fn encode_plane(p: &crate::prepare::Plane) -> Plane {
    Plane {
        origin: f3(p.origin),
        material_ix: p.material_ix as u32,
        normal: f3(p.normal),
        uv_scale: p.uv_scale as f32,
        u_axis: f3(p.u_axis),
        uv_offset_u: p.uv_offset.x as f32,
        v_axis: f3(p.v_axis),
        uv_offset_v: p.uv_offset.y as f32,
    }
}

fn encode_tri(uvs: &[glam::DVec2; 3], lines: &[[f64; 4]; 3]) -> PolyTri {
    // Negation commutes with rounding, so shared edges stay exact negatives in f32.
    let pack = |l: &[f64; 4]| l.map(|c| c as f32);
    let uv = |i: usize| uvs[i].as_vec2();
    PolyTri {
        l0: pack(&lines[0]),
        l1: pack(&lines[1]),
        l2: pack(&lines[2]),
        uv01: [uv(0).x, uv(0).y, uv(1).x, uv(1).y],
        uv2: uv(2).to_array(),
        _pad0: [0.0; 2],
    }
}

/// The inputs of the driver's acceleration structure, in the spatial order of gpurt's BVH where
/// the scene has one (lavapipe's builder splits its input at the middle, in the order given, so
/// a model's file order made its tree useless: BENCHMARKS.md, "Ray queries"): (boxes, triangle
/// corner indices, prim_ix of each box and then of each triangle).
///
/// The boxes are those of every bounded primitive before the triangles (the driver tests the
/// triangles itself), rounded outward to f32 and widened by 2^-20 of the box's size and 2^-22 of
/// its distance, so a flat box (a polygon, a disc) has thickness and the driver's rounding cannot
/// drop a ray that grazes it. A triangle's corners are vertices 3t..3t + 3 of the triangle buffer.
pub fn accel_inputs(prep: &Prepared) -> (Vec<[f32; 6]>, Vec<u32>, Vec<u32>) {
    let first_triangle = prep.ranges.first(Kind::Triangle);
    let order: Vec<u32> = match &prep.bvh {
        Some(tree) => tree.prims.clone(),
        None => (0..prep.ranges.bounded()).collect(),
    };
    // Instances are the TLAS's own (`accel_instances`).
    let order = order.into_iter().filter(|&p| p < crate::prepare::instances::PRIM_INSTANCE);
    let (mut prims, triangles): (Vec<u32>, Vec<u32>) = order.partition(|&p| p < first_triangle);
    let bounds = prep.bounds_before_triangles();
    let aabbs = prims.iter().map(|&p| padded_box(&bounds[p as usize])).collect();
    let indices = triangles.iter().flat_map(|&p| (0..3).map(move |k| 3 * (p - first_triangle) + k)).collect();
    prims.extend(triangles);
    if prims.is_empty() {
        // Every triangle an instance's: a binding may not be empty, and nothing reads this one.
        prims.push(NO_PRIM);
    }
    (aabbs, indices, prims)
}

/// The instances of the driver's structure: each shared mesh's corner indices into the
/// triangle buffer in its BVH's leaf order (lavapipe's builder splits its input in the order
/// given, so a file's order made a useless tree: `accel_inputs`), each mesh's triangles' prim_ix
/// in that order appended to `accel_prims` (each instance's `accel_first` set to where its
/// mesh's start), and each instance's mesh with its object → world 3×4 row-major transform.
pub fn accel_instances(prep: &Prepared, enc: &mut Encoded) -> AccelInstances {
    let first_triangle = prep.ranges.first(Kind::Triangle);
    let mut firsts = Vec::with_capacity(prep.mesh_levels.len());
    let meshes = prep
        .mesh_levels
        .iter()
        .map(|level| {
            firsts.push(enc.accel_prims.len() as u32);
            enc.accel_prims.extend(level.bvh.prims.iter().map(|p| level.first_prim + p));
            level.bvh.prims.iter().flat_map(|p| (0..3).map(move |k| 3 * (level.first_prim + p - first_triangle) + k)).collect()
        })
        .collect();
    for (gpu, inst) in enc.instances.iter_mut().zip(&prep.instances) {
        gpu.accel_first = firsts[inst.mesh_ix];
    }
    let placed = prep
        .instances
        .iter()
        .zip(&enc.instances)
        .map(|(inst, gpu)| (inst.mesh_ix, std::array::from_fn(|k| gpu.to_world[k / 4][k % 4])))
        .collect();
    AccelInstances { meshes, instances: placed }
}

/// See `accel_instances`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AccelInstances {
    pub meshes: Vec<Vec<u32>>,
    pub instances: Vec<(usize, [f32; 12])>,
}

fn padded_box(b: &crate::bvh::Bounds) -> [f32; 6] {
    let pad = (b.hi - b.lo).max_element() * (1.0 / (1u64 << 20) as f64)
        + b.lo.abs().max(b.hi.abs()).max_element() * (1.0 / (1u64 << 22) as f64);
    let (lo, hi) = (b.lo - pad, b.hi + pad);
    use crate::bvh::{f32_down, f32_up};
    [f32_down(lo.x), f32_down(lo.y), f32_down(lo.z), f32_up(hi.x), f32_up(hi.y), f32_up(hi.z)]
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
