//! The primitive kinds as one table: their order in the primitive index, scene keys, counts and materials, and the WGSL prelude of index ranges generated from it.
//!
//! Every place that must know every kind reads this table or `match`es over `Kind`, so a new kind
//! does not compile until each such place has its arm.

use super::Scene;

/// A kind of primitive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Sphere,
    Polygon,
    Disc,
    /// A box; `Cuboid` in code, where `Box` is Rust's.
    Box,
    Cylinder,
    Triangle,
    Plane,
}

/// Every kind, in the order of the primitive index (`prim_ix`): a kind's primitives take the
/// indices after those of every kind before it. AOV ids, the BVH's leaves and the kernel's
/// branches all follow it. Unbounded kinds come last: the BVH covers the indices before them
/// (`bounded`), and they are tested apart from it.
pub const KINDS: [Kind; 7] = [Kind::Sphere, Kind::Polygon, Kind::Disc, Kind::Box, Kind::Cylinder, Kind::Triangle, Kind::Plane];

impl Kind {
    /// Singular, as messages and the WGSL prelude's functions name it.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Sphere => "sphere",
            Kind::Polygon => "polygon",
            Kind::Disc => "disc",
            Kind::Box => "box",
            Kind::Cylinder => "cylinder",
            Kind::Triangle => "triangle",
            Kind::Plane => "plane",
        }
    }

    /// The scene-file table its primitives come from (mesh triangles from `[[meshes]]`).
    pub fn scene_key(self) -> &'static str {
        match self {
            Kind::Sphere => "spheres",
            Kind::Polygon => "polygons",
            Kind::Disc => "discs",
            Kind::Box => "boxes",
            Kind::Cylinder => "cylinders",
            Kind::Triangle => "meshes",
            Kind::Plane => "planes",
        }
    }

    /// Its count in the kernel: a field of `Params` and an override constant of the same name.
    pub fn wgsl_count(self) -> &'static str {
        match self {
            Kind::Sphere => "n_spheres",
            Kind::Polygon => "n_polygons",
            Kind::Disc => "n_discs",
            Kind::Box => "n_boxes",
            Kind::Cylinder => "n_cylinders",
            Kind::Triangle => "n_triangles",
            Kind::Plane => "n_planes",
        }
    }

    /// How many primitives of this kind `scene` has.
    pub fn count(self, scene: &Scene) -> usize {
        match self {
            Kind::Sphere => scene.spheres.len(),
            Kind::Polygon => scene.polygons.len(),
            Kind::Disc => scene.discs.len(),
            Kind::Box => scene.boxes.len(),
            Kind::Cylinder => scene.cylinders.len(),
            Kind::Triangle => scene.n_triangles(),
            Kind::Plane => scene.planes.len(),
        }
    }

    /// The material of each of its primitives, in index order.
    pub fn materials(self, scene: &Scene) -> Box<dyn Iterator<Item = usize> + '_> {
        match self {
            Kind::Sphere => Box::new(scene.spheres.iter().map(|s| s.material_ix)),
            Kind::Polygon => Box::new(scene.polygons.iter().map(|p| p.material_ix)),
            Kind::Disc => Box::new(scene.discs.iter().map(|d| d.material_ix)),
            Kind::Box => Box::new(scene.boxes.iter().map(|b| b.material_ix)),
            Kind::Cylinder => Box::new(scene.cylinders.iter().map(|c| c.material_ix)),
            Kind::Triangle => Box::new(scene.all_triangles().map(|t| t.material_ix)),
            Kind::Plane => Box::new(scene.planes.iter().map(|p| p.material_ix)),
        }
    }

    /// Whether its primitives have bounds (the BVH holds them); unbounded ones come last in
    /// `KINDS`.
    pub fn bounded(self) -> bool {
        match self {
            Kind::Sphere | Kind::Polygon | Kind::Disc | Kind::Box | Kind::Cylinder | Kind::Triangle => true,
            Kind::Plane => false,
        }
    }
}

/// Where each kind's primitives lie in the primitive index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PrimRanges {
    /// The first index of each kind of `KINDS`, then the total.
    starts: [u32; KINDS.len() + 1],
}

impl PrimRanges {
    /// The ranges for `count` primitives of each kind (counts past u32 saturate; `prepare`
    /// refuses far fewer).
    pub fn new(count: impl Fn(Kind) -> usize) -> PrimRanges {
        let mut starts = [0u32; KINDS.len() + 1];
        for (i, k) in KINDS.iter().enumerate() {
            starts[i + 1] = starts[i].saturating_add(u32::try_from(count(*k)).unwrap_or(u32::MAX));
        }
        PrimRanges { starts }
    }

    /// The ranges of `scene`'s primitives.
    pub fn of(scene: &Scene) -> PrimRanges {
        PrimRanges::new(|k| k.count(scene))
    }

    fn position(kind: Kind) -> usize {
        KINDS.iter().position(|k| *k == kind).unwrap_or(KINDS.len())
    }

    /// The first index of `kind`'s primitives.
    pub fn first(&self, kind: Kind) -> u32 {
        self.starts[Self::position(kind)]
    }

    /// One past the last index of `kind`'s primitives.
    pub fn end(&self, kind: Kind) -> u32 {
        self.starts[Self::position(kind) + 1]
    }

    /// How many primitives of `kind` there are.
    pub fn count(&self, kind: Kind) -> u32 {
        self.end(kind) - self.first(kind)
    }

    /// Every primitive.
    pub fn total(&self) -> u32 {
        self.starts[KINDS.len()]
    }

    /// The primitives with bounds, the BVH's: every index before the first unbounded kind's.
    pub fn bounded(&self) -> u32 {
        KINDS.iter().find(|k| !k.bounded()).map_or(self.total(), |k| self.first(*k))
    }

    /// The kind of primitive `prim_ix` and its index among that kind's, if it is one.
    pub fn kind_of(&self, prim_ix: u32) -> Option<(Kind, u32)> {
        KINDS.iter().find(|k| prim_ix < self.end(**k)).map(|k| (*k, prim_ix - self.first(*k)))
    }
}

/// The shader file the prelude is served as (`#include "kinds.wgsl"`), generated, never on disk.
pub const WGSL_PRELUDE: &str = "kinds.wgsl";

/// The WGSL prelude: for each kind, `first_<name>_ix()` and `end_<name>_ix()` from the kernel's
/// counts, in `KINDS` order, so the kernel's index ranges are this table's.
pub fn wgsl_prelude() -> String {
    let mut out = String::from(
        "// kinds.wgsl — generated from src/scene/kinds.rs: where each primitive kind lies in the primitive index.\n",
    );
    let mut before = String::from("0u");
    for k in KINDS {
        let end = if before == "0u" { k.wgsl_count().to_string() } else { format!("{before} + {}", k.wgsl_count()) };
        out += &format!("fn first_{0}_ix() -> u32 {{\n    return {before};\n}}\n\n", k.name());
        out += &format!("fn end_{0}_ix() -> u32 {{\n    return {end};\n}}\n\n", k.name());
        before = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_follow_the_table() {
        let r = PrimRanges::new(|k| match k {
            Kind::Sphere => 2,
            Kind::Polygon => 0,
            Kind::Disc => 1,
            Kind::Box => 0,
            Kind::Cylinder => 0,
            Kind::Triangle => 3,
            Kind::Plane => 2,
        });
        assert_eq!((r.first(Kind::Polygon), r.end(Kind::Polygon), r.first(Kind::Triangle), r.total()), (2, 2, 3, 8));
        assert_eq!(r.bounded(), 6);
        assert_eq!(r.kind_of(1), Some((Kind::Sphere, 1)));
        assert_eq!(r.kind_of(2), Some((Kind::Disc, 0)));
        assert_eq!(r.kind_of(3), Some((Kind::Triangle, 0)));
        assert_eq!(r.kind_of(7), Some((Kind::Plane, 1)));
        assert_eq!(r.kind_of(8), None);
        // Unbounded kinds come last, so the BVH's primitives are one run of indices.
        let first_unbounded = KINDS.iter().position(|k| !k.bounded()).unwrap_or(KINDS.len());
        assert!(KINDS[first_unbounded..].iter().all(|k| !k.bounded()));
    }

    #[test]
    fn the_prelude_names_every_kind() {
        let p = wgsl_prelude();
        for k in KINDS {
            assert!(p.contains(&format!("fn first_{}_ix()", k.name())) && p.contains(&format!("fn end_{}_ix()", k.name())));
        }
        assert!(p.contains("return n_spheres + n_polygons + n_discs + n_boxes + n_cylinders + n_triangles + n_planes;"), "{p}");
    }
}
