//! `#[repr(C)]` mirrors of the WGSL structs in shaders/common.wgsl; a test checks every size and offset.

use bytemuck::{Pod, Zeroable};

pub const MAX_DEPTH: u32 = crate::scene::MAX_DEPTH;
/// Pending rays the walk of one ray tree can hold: at most one per depth 1..=MAX_DEPTH (see
/// shaders/trace.wgsl).
pub const STACK_SIZE: u32 = MAX_DEPTH;
/// Invocations per workgroup (`@workgroup_size(8, 8)`).
pub const WORKGROUP_SIZE: u32 = 64;
/// Workgroup memory of the ray stack kept there (`HAS_WORKGROUP_STACK`): three vec4s per entry.
pub const WORKGROUP_STACK_BYTES: u32 = WORKGROUP_SIZE * STACK_SIZE * 48;
/// Workgroup memory of the BVH stack kept there (`HAS_WORKGROUP_BVH_STACK`): one link per entry.
pub const WORKGROUP_BVH_STACK_BYTES: u32 = WORKGROUP_SIZE * BVH_STACK_SIZE * 4;
/// Primitive indices fit 27 bits: BVH leaves and the workgroup ray stack pack them.
pub const PRIM_IX_BITS: u32 = 27;
// `prepare` bounds the primitives and instances together by PRIM_IX_BITS (the BVH's entries,
// which leaf links index), which so bounds the BVH leaf links too.
const _: () = assert!(PRIM_IX_BITS <= BVH_LEAF_COUNT_SHIFT);
pub const MATERIAL_PHONG: u32 = 0;
pub const MATERIAL_MIRROR: u32 = 1;
pub const MATERIAL_GLASS: u32 = 2;
pub const LIGHT_POINT: u32 = 0;
pub const LIGHT_DIRECTIONAL: u32 = 1;
pub const LIGHT_RECTANGLE: u32 = 2;
pub const LIGHT_SPHERE: u32 = 3;
pub const NO_TEXTURE: u32 = u32::MAX;
pub const NO_PRIM: u32 = u32::MAX;
pub const BVH_STACK_SIZE: u32 = 64;
/// Glass surfaces a filtered shadow ray passes before it counts as blocked (shade.wgsl).
pub const MAX_SHADOW_INTERFACES: u32 = 16;
pub const BVH_LEAF: u32 = 1 << 31;
pub const BVH_LEAF_COUNT_SHIFT: u32 = 27;
pub const BVH_LEAF_FIRST_MASK: u32 = (1 << BVH_LEAF_COUNT_SHIFT) - 1;
pub const BVH_MAX_LEAF: u32 = 7;
pub const BVH_LEFT_LEAF: u32 = 1 << 24;
pub const BVH_RIGHT_LEAF: u32 = 1 << 25;
pub const BVH_COUNT_L_SHIFT: u32 = 26;
pub const BVH_COUNT_R_SHIFT: u32 = 29;
/// A top-level BVH entry naming an instance (`prepare::instances::PRIM_INSTANCE`).
pub const PRIM_INSTANCE: u32 = crate::prepare::instances::PRIM_INSTANCE;
/// A traversal link (leaf form, count field 15) that enters instance `link & BVH_LEAF_FIRST_MASK`.
pub const BVH_ENTER: u32 = BVH_LEAF | 15 << BVH_LEAF_COUNT_SHIFT;
/// The traversal link (leaf form, count field 14) that returns from an instance to the world.
pub const BVH_EXIT: u32 = BVH_LEAF | 14 << BVH_LEAF_COUNT_SHIFT;
const _: () = assert!(BVH_MAX_LEAF < 14);
pub const NO_INSTANCE: u32 = u32::MAX;
pub const NO_MATERIAL: u32 = u32::MAX;
pub const POLYGON_RECT: u32 = 1;
pub const POLYGON_AFFINE_UV: u32 = 2;
/// Most trilinear taps along a texture footprint's long axis (shade.wgsl's `sample_texture`).
pub const MAX_ANISO: u32 = 16;
/// Spawned-ray offset per unit of a hit's error magnitude, 2^-18 (shade.wgsl's `offset_ray`).
pub const OFFSET_ERR: f32 = 1.0 / 262144.0;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Params {
    pub p00: [f32; 3],
    pub width: u32,
    pub du: [f32; 3],
    pub height: u32,
    pub dv: [f32; 3],
    pub band_y0: u32,
    pub background: [f32; 3],
    pub ambient: f32,
    pub band_height: u32,
    pub inv_samples: f32,
    pub sample_ix: u32,
    pub n_spheres: u32,
    pub n_polygons: u32,
    pub n_triangles: u32,
    pub max_depth: u32,
    pub cutoff: f32,
    pub n_samples: u32,
    pub n_strata_x: u32,
    pub cone_spread: f32,
    pub n_strata_y: u32,
    pub sample_begin: u32,
    pub sample_end: u32,
    pub n_lanes: u32,
    pub n_discs: u32,
    pub n_planes: u32,
    pub n_boxes: u32,
    pub n_cylinders: u32,
    /// The thin lens (`HAS_LENS`): its radius and the distance of the plane in focus.
    pub aperture: f32,
    pub focus_distance: f32,
    /// The environment (`HAS_ENVIRONMENT`): its base level among the texture infos, its
    /// intensity, and its turn about +y in radians.
    pub env_texture_ix: u32,
    pub env_intensity: f32,
    pub env_rotate: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Status {
    pub n_nan: u32,
    pub n_stack_overflow: u32,
    pub n_depth_cap: u32,
    pub n_cutoff: u32,
    pub n_bvh_overflow: u32,
    pub n_weight_range: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Material {
    pub color: [f32; 3],
    pub kind: u32,
    pub ka: f32,
    pub kd: f32,
    pub ks: f32,
    pub shininess: f32,
    pub reflect: f32,
    pub ior: f32,
    pub texture_ix: u32,
    pub _pad0: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Light {
    /// A point light's position, the unit direction towards a directional light, a rectangle's
    /// corner or a sphere's centre.
    pub position: [f32; 3],
    pub kind: u32,
    /// One sample's share: colour × intensity / (n_x · n_y).
    pub radiance: [f32; 3],
    /// Samples per hit over an area light, a grid (1 × 1 for the others).
    pub n_x: u32,
    /// A rectangle's edges (zero for the others).
    pub edge1: [f32; 3],
    pub n_y: u32,
    pub edge2: [f32; 3],
    /// A sphere's radius (zero for the others).
    pub radius: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Sphere {
    pub center: [f32; 3],
    pub radius: f32,
    pub material_ix: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
    /// Unit quaternion (x, y, z, w) from world directions to the texture frame.
    pub frame: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Polygon {
    pub origin: [f32; 3],
    pub material_ix: u32,
    pub normal: [f32; 3],
    pub first_tri_ix: u32,
    pub u_axis: [f32; 3],
    pub n_tris: u32,
    pub v_axis: [f32; 3],
    pub flags: u32,
    pub bbox: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PolyTri {
    pub l0: [f32; 4],
    pub l1: [f32; 4],
    pub l2: [f32; 4],
    pub uv01: [f32; 4],
    pub uv2: [f32; 2],
    pub _pad0: [f32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Disc {
    pub origin: [f32; 3],
    pub material_ix: u32,
    pub normal: [f32; 3],
    pub radius2: f32,
    pub u_axis: [f32; 3],
    pub inner2: f32,
    pub v_axis: [f32; 3],
    pub uv_mul: f32,
    pub center: [f32; 2],
    pub uv_offset: f32,
    pub _pad0: f32,
}

/// A box (`Cuboid`: `Box` is Rust's).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Cuboid {
    pub origin: [f32; 3],
    pub material_ix: u32,
    pub x_axis: [f32; 3],
    pub _pad0: f32,
    pub y_axis: [f32; 3],
    pub _pad1: f32,
    pub z_axis: [f32; 3],
    pub _pad2: f32,
    pub lo: [f32; 3],
    pub _pad3: f32,
    pub hi: [f32; 3],
    pub _pad4: f32,
    pub uv_mul: [f32; 3],
    pub _pad5: f32,
    pub uv_lo: [f32; 3],
    pub _pad6: f32,
    pub uv_hi: [f32; 3],
    pub _pad7: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Cylinder {
    pub origin: [f32; 3],
    pub material_ix: u32,
    pub axis: [f32; 3],
    pub radius: f32,
    pub x_axis: [f32; 3],
    pub lo: f32,
    pub z_axis: [f32; 3],
    pub hi: f32,
    pub cap_u: [f32; 2],
    pub cap_v: [f32; 2],
    pub v_origin: f32,
    pub inv_len: f32,
    pub open: u32,
    pub _pad0: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Plane {
    pub origin: [f32; 3],
    pub material_ix: u32,
    pub normal: [f32; 3],
    pub uv_scale: f32,
    pub u_axis: [f32; 3],
    pub uv_offset_u: f32,
    pub v_axis: [f32; 3],
    pub uv_offset_v: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Triangle {
    pub v0: [f32; 3],
    pub material_ix: u32,
    pub v1: [f32; 3],
    pub _pad0: u32,
    pub v2: [f32; 3],
    pub _pad1: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TriShade {
    pub n0: [f32; 3],
    pub _pad0: f32,
    pub n1: [f32; 3],
    pub _pad1: f32,
    pub n2: [f32; 3],
    pub _pad2: f32,
    pub uv01: [f32; 4],
    pub uv2: [f32; 2],
    pub _pad3: [f32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BvhNode {
    /// Grid origin (f32 bits) x, y, z; then the biased exponent bytes of the grid steps x | y << 8
    /// | z << 16 with the children's leaf flags and counts above them (`BVH_*_LEAF`, `BVH_COUNT_*`).
    pub frame: [u32; 4],
    /// Per axis the box planes lo_l | hi_l << 8 | lo_r << 16 | hi_r << 24; then `first`.
    pub q: [u32; 4],
}

/// An instance of a shared mesh (`HAS_INSTANCES`): its transforms as 3×4 row-major matrices
/// (rows (m_r0, m_r1, m_r2, t_r)), object → camera-relative world and back.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Instance {
    pub to_world: [[f32; 4]; 3],
    pub to_object: [[f32; 4]; 3],
    /// The mesh's root node in `bvh_nodes`.
    pub root: u32,
    /// Ray queries: where the mesh's triangles start in `accel_prims` (its bottom level's
    /// primitive k is `accel_prims[accel_first + k]`); unused by the BVH walk.
    pub accel_first: u32,
    /// The instance's material, or `NO_MATERIAL`: its triangles' own.
    pub material_ix: u32,
    pub _pad0: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TextureInfo {
    pub offset: u32,
    pub width: u32,
    pub height: u32,
    pub n_levels: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shader::{expand, validate, ShaderSource, KERNEL};
    use std::mem::{offset_of, size_of};

    fn module() -> naga::Module {
        validate(&expand(&ShaderSource::Embedded, KERNEL, &crate::prepare::Features::all().defines()).unwrap()).unwrap()
    }

    fn check_struct(module: &naga::Module, layouter: &naga::proc::Layouter, name: &str, size: usize, fields: &[(&str, usize)]) {
        let (handle, ty) =
            module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no WGSL struct {name}"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("{name} is not a struct") };
        assert_eq!(layouter[handle].size as usize, size, "size of {name}");
        let wgsl: Vec<(String, usize)> =
            members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize)).collect();
        let rust: Vec<(String, usize)> = fields.iter().map(|(n, o)| (n.to_string(), *o)).collect();
        assert_eq!(wgsl, rust, "fields and offsets of {name}");
    }

    macro_rules! check {
        ($module:expr, $layouter:expr, $ty:ident { $($field:ident),* }) => {
            check_struct($module, $layouter, stringify!($ty), size_of::<$ty>(), &[$((stringify!($field), offset_of!($ty, $field))),*]);
        };
    }

    #[test]
    fn structs_match_wgsl() {
        let module = module();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let (m, l) = (&module, &layouter);
        check!(
            m,
            l,
            Params {
                p00,
                width,
                du,
                height,
                dv,
                band_y0,
                background,
                ambient,
                band_height,
                inv_samples,
                sample_ix,
                n_spheres,
                n_polygons,
                n_triangles,
                max_depth,
                cutoff,
                n_samples,
                n_strata_x,
                cone_spread,
                n_strata_y,
                sample_begin,
                sample_end,
                n_lanes,
                n_discs,
                n_planes,
                n_boxes,
                n_cylinders,
                aperture,
                focus_distance,
                env_texture_ix,
                env_intensity,
                env_rotate
            }
        );
        check!(m, l, Status { n_nan, n_stack_overflow, n_depth_cap, n_cutoff, n_bvh_overflow, n_weight_range });
        check!(m, l, Material { color, kind, ka, kd, ks, shininess, reflect, ior, texture_ix, _pad0 });
        check!(m, l, Light { position, kind, radiance, n_x, edge1, n_y, edge2, radius });
        check!(m, l, Sphere { center, radius, material_ix, _pad0, _pad1, _pad2, frame });
        check!(m, l, Polygon { origin, material_ix, normal, first_tri_ix, u_axis, n_tris, v_axis, flags, bbox });
        check!(m, l, PolyTri { l0, l1, l2, uv01, uv2, _pad0 });
        check!(m, l, Disc { origin, material_ix, normal, radius2, u_axis, inner2, v_axis, uv_mul, center, uv_offset, _pad0 });
        check!(
            m,
            l,
            Cuboid {
                origin,
                material_ix,
                x_axis,
                _pad0,
                y_axis,
                _pad1,
                z_axis,
                _pad2,
                lo,
                _pad3,
                hi,
                _pad4,
                uv_mul,
                _pad5,
                uv_lo,
                _pad6,
                uv_hi,
                _pad7
            }
        );
        check!(
            m,
            l,
            Cylinder { origin, material_ix, axis, radius, x_axis, lo, z_axis, hi, cap_u, cap_v, v_origin, inv_len, open, _pad0 }
        );
        check!(m, l, Plane { origin, material_ix, normal, uv_scale, u_axis, uv_offset_u, v_axis, uv_offset_v });
        check!(m, l, TextureInfo { offset, width, height, n_levels });
        check!(m, l, Triangle { v0, material_ix, v1, _pad0, v2, _pad1 });
        check!(m, l, TriShade { n0, _pad0, n1, _pad1, n2, _pad2, uv01, uv2, _pad3 });
        check!(m, l, BvhNode { frame, q });
        check!(m, l, Instance { to_world, to_object, root, accel_first, material_ix, _pad0 });
    }

    #[test]
    fn constants_match_wgsl() {
        let module = module();
        let value = |name: &str| -> u32 {
            let (_, c) = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("no WGSL const {name}"));
            match module.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::U32(v)) => v,
                ref e => panic!("{name} is not a u32 literal: {e:?}"),
            }
        };
        assert_eq!(value("MAX_DEPTH"), MAX_DEPTH);
        assert_eq!(value("STACK_SIZE"), STACK_SIZE);
        assert_eq!(value("WORKGROUP_SIZE"), WORKGROUP_SIZE);
        assert_eq!(value("PRIM_IX_BITS"), PRIM_IX_BITS);
        assert_eq!(value("MATERIAL_PHONG"), MATERIAL_PHONG);
        assert_eq!(value("MATERIAL_MIRROR"), MATERIAL_MIRROR);
        assert_eq!(value("MATERIAL_GLASS"), MATERIAL_GLASS);
        assert_eq!(value("NO_TEXTURE"), NO_TEXTURE);
        assert_eq!(value("LIGHT_POINT"), LIGHT_POINT);
        assert_eq!(value("LIGHT_DIRECTIONAL"), LIGHT_DIRECTIONAL);
        assert_eq!(value("LIGHT_RECTANGLE"), LIGHT_RECTANGLE);
        assert_eq!(value("LIGHT_SPHERE"), LIGHT_SPHERE);
        assert_eq!(value("NO_PRIM"), NO_PRIM);
        assert_eq!(value("BVH_STACK_SIZE"), BVH_STACK_SIZE);
        assert_eq!(value("MAX_SHADOW_INTERFACES"), MAX_SHADOW_INTERFACES);
        assert_eq!(value("BVH_LEAF"), BVH_LEAF);
        assert_eq!(value("BVH_LEAF_COUNT_SHIFT"), BVH_LEAF_COUNT_SHIFT);
        assert_eq!(value("BVH_LEAF_FIRST_MASK"), BVH_LEAF_FIRST_MASK);
        assert_eq!(value("BVH_MAX_LEAF"), BVH_MAX_LEAF);
        assert_eq!(value("BVH_LEFT_LEAF"), BVH_LEFT_LEAF);
        assert_eq!(value("BVH_RIGHT_LEAF"), BVH_RIGHT_LEAF);
        assert_eq!(value("BVH_COUNT_L_SHIFT"), BVH_COUNT_L_SHIFT);
        assert_eq!(value("BVH_COUNT_R_SHIFT"), BVH_COUNT_R_SHIFT);
        assert_eq!(value("PRIM_INSTANCE"), PRIM_INSTANCE);
        assert_eq!(value("BVH_ENTER"), BVH_ENTER);
        assert_eq!(value("BVH_EXIT"), BVH_EXIT);
        assert_eq!(value("NO_INSTANCE"), NO_INSTANCE);
        assert_eq!(value("NO_MATERIAL"), NO_MATERIAL);
        assert_eq!(value("POLYGON_RECT"), POLYGON_RECT);
        assert_eq!(value("POLYGON_AFFINE_UV"), POLYGON_AFFINE_UV);
        assert_eq!(value("MAX_ANISO"), MAX_ANISO);
        let (_, c) =
            module.constants.iter().find(|(_, c)| c.name.as_deref() == Some("OFFSET_ERR")).expect("no WGSL const OFFSET_ERR");
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::F32(v)) => assert_eq!(v, OFFSET_ERR),
            ref e => panic!("OFFSET_ERR is not an f32 literal: {e:?}"),
        }
    }
}
