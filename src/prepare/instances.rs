//! The shared meshes' bottom levels (a BVH each, in the mesh's own frame) and the instances placed camera-relative, with their inverses: what both the GPU and the reference walk through.

use crate::bvh::{self, Bvh};
use crate::scene::Scene;
use glam::{DAffine3, DVec3};

/// A top-level BVH entry with this bit is instance `entry & !PRIM_INSTANCE`, else a primitive.
pub const PRIM_INSTANCE: u32 = 1 << 31;

/// One shared mesh's bottom level: its BVH over its triangles (entries are indices within the
/// mesh) and the primitive index of its first triangle.
#[derive(Debug, Clone)]
pub struct MeshLevel {
    pub bvh: Bvh,
    pub first_prim: u32,
}

/// An instance in the kernel's frame: object → camera-relative world, and back.
#[derive(Debug, Clone, Copy)]
pub struct PlacedInstance {
    pub mesh_ix: usize,
    pub to_world: DAffine3,
    pub to_object: DAffine3,
    pub material_ix: Option<usize>,
    /// Camera-relative bounds of the placed mesh.
    pub bounds: bvh::Bounds,
}

/// The bottom levels of `scene`'s shared meshes, whose triangles start at primitive index
/// `first_shared_prim` one mesh after another, and its instances seen from `eye`.
pub fn instanced(scene: &Scene, eye: DVec3, first_shared_prim: u32) -> (Vec<MeshLevel>, Vec<PlacedInstance>) {
    let mut first_prim = first_shared_prim;
    let levels = scene
        .shared_meshes
        .iter()
        .map(|m| {
            let bounds: Vec<bvh::Bounds> =
                m.triangles.iter().map(|t| t.v.iter().fold(bvh::Bounds::EMPTY, |b, p| b.grow(*p))).collect();
            let level = MeshLevel { bvh: bvh::build(&bounds), first_prim };
            first_prim += m.triangles.len() as u32;
            level
        })
        .collect();
    // (`scene::instances::prune` left no mesh without triangles.)
    let mesh_bounds: Vec<(DVec3, DVec3)> =
        scene.shared_meshes.iter().map(|m| m.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO))).collect();
    let instances = scene
        .instances
        .iter()
        .map(|inst| {
            let to_world = DAffine3::from_mat3_translation(inst.linear, inst.translate - eye);
            let (lo, hi) = inst.bounds(mesh_bounds[inst.mesh_ix]);
            PlacedInstance {
                mesh_ix: inst.mesh_ix,
                to_world,
                to_object: to_world.inverse(),
                material_ix: inst.material_ix,
                bounds: bvh::Bounds { lo: lo - eye, hi: hi - eye },
            }
        })
        .collect();
    (levels, instances)
}

/// The top level's entries as primitive indices and `PRIM_INSTANCE` entries: `bvh` was built
/// over `n_prims` primitives' bounds and then the instances'.
pub fn mark_instances(mut bvh: Bvh, n_prims: u32) -> Bvh {
    for p in &mut bvh.prims {
        if *p >= n_prims {
            *p = PRIM_INSTANCE | (*p - n_prims);
        }
    }
    bvh
}
