//! The kernel's bindings in one table: name, the feature that declares it, element type and access; binding numbers are read from the WGSL by naga.

use super::types::*;
use crate::prepare::Features;
use std::mem::size_of;

/// How the kernel uses a binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Uniform,
    Read,
    ReadWrite,
}

/// One `var` of group 0 in shaders/common.wgsl.
#[derive(Debug, Clone, Copy)]
pub struct Binding {
    /// The WGSL variable's name, which is also the buffer's label and `Encoded::scene_bytes` key.
    pub name: &'static str,
    /// The `#ifdef` that declares it (None: every variant has it).
    pub feature: Option<&'static str>,
    /// The WGSL type of one element (of the struct itself for a uniform).
    pub element: &'static str,
    /// Bytes per element, the Rust mirror's size.
    pub stride: usize,
    pub access: Access,
    /// Filled by the host from `Encoded` (false: a per-render buffer made by the dispatch).
    pub scene: bool,
    /// A small per-object table: under `HAS_UNIFORM_SCENE` a uniform array of `capacity()`
    /// elements, its buffer padded to `uniform_bytes()`.
    pub small: bool,
}

/// The size of each small table's uniform array (WGSL `UNIFORM_TABLE_BYTES`): the WebGPU
/// default limit of one uniform binding.
pub const UNIFORM_TABLE_BYTES: usize = 1 << 16;

const fn binding(name: &'static str, feature: Option<&'static str>, element: &'static str, stride: usize) -> Binding {
    Binding { name, feature, element, stride, access: Access::Read, scene: true, small: false }
}

/// Every binding of the kernel.
pub const BINDINGS: &[Binding] = &[
    binding("params", None, "Params", size_of::<Params>()).per_render(),
    Binding { access: Access::ReadWrite, scene: false, ..binding("status", None, "Status", size_of::<Status>()) },
    Binding { access: Access::ReadWrite, scene: false, ..binding("framebuffer", None, "vec4<f32>", 16) },
    Binding { access: Access::ReadWrite, scene: false, ..binding("aov", Some("HAS_AOV"), "vec4<f32>", 16) },
    binding("pixel_list", Some("HAS_PIXEL_LIST"), "u32", 4).per_render(),
    binding("materials", Some("HAS_OBJECTS"), "Material", size_of::<Material>()).small(),
    binding("lights", Some("HAS_LIGHTS"), "Light", size_of::<Light>()).small(),
    binding("spheres", Some("HAS_SPHERES"), "Sphere", size_of::<Sphere>()).small(),
    binding("polygons", Some("HAS_POLYGONS"), "Polygon", size_of::<Polygon>()).small(),
    binding("poly_tris", Some("HAS_POLYGONS"), "PolyTri", size_of::<PolyTri>()).small(),
    binding("discs", Some("HAS_DISCS"), "Disc", size_of::<Disc>()).small(),
    binding("boxes", Some("HAS_BOXES"), "Cuboid", size_of::<Cuboid>()).small(),
    binding("cylinders", Some("HAS_CYLINDERS"), "Cylinder", size_of::<Cylinder>()).small(),
    binding("planes", Some("HAS_PLANES"), "Plane", size_of::<Plane>()).small(),
    binding("triangles", Some("HAS_TRIANGLES"), "Triangle", size_of::<Triangle>()),
    binding("tri_shades", Some("HAS_TRIANGLES"), "TriShade", size_of::<TriShade>()),
    binding("bvh_nodes", Some("HAS_BVH"), "BvhNode", size_of::<BvhNode>()),
    binding("bvh_prims", Some("HAS_BVH"), "u32", 4),
    binding("accel_prims", Some("HAS_RAY_QUERY"), "u32", 4),
    binding("instances", Some("HAS_INSTANCES"), "Instance", size_of::<Instance>()),
    binding("texture_infos", Some("HAS_TEXTURES"), "TextureInfo", size_of::<TextureInfo>()).small(),
    binding("texels", Some("HAS_TEXTURES"), "vec2<u32>", 8),
];

impl Binding {
    /// A buffer the dispatch makes per render, not from the scene.
    const fn per_render(self) -> Binding {
        Binding { scene: false, ..self }
    }

    /// A small per-object table (uniform under `HAS_UNIFORM_SCENE`).
    const fn small(self) -> Binding {
        Binding { small: true, ..self }
    }

    /// How the variant with `features` declares it.
    pub fn access_in(&self, features: &Features) -> Access {
        if self.small && features.uniform_scene {
            Access::Uniform
        } else {
            self.access
        }
    }

    /// Elements in the uniform array of a small table.
    pub fn capacity(&self) -> usize {
        UNIFORM_TABLE_BYTES / self.stride
    }

    /// Bytes of the uniform array of a small table (its buffer's size).
    pub fn uniform_bytes(&self) -> usize {
        self.capacity() * self.stride
    }
}

/// How many small tables there are (uniform bindings under `HAS_UNIFORM_SCENE`).
pub fn n_small_tables() -> usize {
    BINDINGS.iter().filter(|b| b.small).count()
}

/// Whether every small table of `enc` fits its uniform array (then `HAS_UNIFORM_SCENE` may be
/// chosen).
pub fn small_tables_fit(enc: &super::Encoded) -> bool {
    BINDINGS.iter().filter(|b| b.small).all(|b| enc.scene_bytes(b.name).map_or(0, <[u8]>::len) <= b.uniform_bytes())
}

/// The table's entry for the WGSL variable `name`.
pub fn find(name: &str) -> Option<&'static Binding> {
    BINDINGS.iter().find(|b| b.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shader::{expand, validate, ShaderSource, KERNEL};
    use std::collections::BTreeSet;

    fn type_name(module: &naga::Module, ty: naga::Handle<naga::Type>) -> String {
        let t = &module.types[ty];
        match (&t.name, &t.inner) {
            (Some(n), _) => n.clone(),
            (None, naga::TypeInner::Scalar(s)) => scalar(s),
            (None, naga::TypeInner::Vector { size, scalar: s }) => format!("vec{}<{}>", *size as u8, scalar(s)),
            (None, other) => format!("{other:?}"),
        }
    }

    fn scalar(s: &naga::Scalar) -> String {
        match s.kind {
            naga::ScalarKind::Float => format!("f{}", s.width * 8),
            naga::ScalarKind::Uint => format!("u{}", s.width * 8),
            naga::ScalarKind::Sint => format!("i{}", s.width * 8),
            k => format!("{k:?}"),
        }
    }

    /// (name, binding number, element type, stride, access, fixed element count) of every
    /// group-0 variable.
    fn wgsl_bindings(features: &Features) -> Vec<(String, u32, String, usize, Access, Option<u32>)> {
        let module = validate(&expand(&ShaderSource::Embedded, KERNEL, &features.defines()).unwrap()).unwrap();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        module
            .global_variables
            .iter()
            .filter_map(|(_, v)| {
                let b = v.binding.as_ref()?;
                assert_eq!(b.group, 0);
                // The acceleration structure is no buffer (`gpu::render::ACCEL`, bound apart).
                if matches!(module.types[v.ty].inner, naga::TypeInner::AccelerationStructure { .. }) {
                    assert_eq!(v.name.as_deref(), Some("accel"));
                    return None;
                }
                let (element, stride, count) = match &module.types[v.ty].inner {
                    naga::TypeInner::Array { base, stride, size } => {
                        let count = match size {
                            naga::ArraySize::Constant(n) => Some(n.get()),
                            _ => None,
                        };
                        (type_name(&module, *base), *stride as usize, count)
                    }
                    _ => (type_name(&module, v.ty), layouter[v.ty].size as usize, None),
                };
                let access = match v.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access } if access.contains(naga::StorageAccess::STORE) => Access::ReadWrite,
                    _ => Access::Read,
                };
                Some((v.name.clone().unwrap_or_default(), b.binding, element, stride, access, count))
            })
            .collect()
    }

    #[test]
    fn table_matches_wgsl() {
        let mut storage = Features::all();
        storage.uniform_scene = false;
        for features in [Features::all(), storage] {
            let wgsl = wgsl_bindings(&features);
            let names: BTreeSet<&str> = wgsl.iter().map(|w| w.0.as_str()).collect();
            let table: BTreeSet<&str> = BINDINGS.iter().map(|b| b.name).collect();
            assert_eq!(names, table, "the WGSL bindings and BINDINGS differ");
            let numbers: BTreeSet<u32> = wgsl.iter().map(|w| w.1).collect();
            assert_eq!(numbers.len(), wgsl.len(), "two bindings share a number");
            for (name, _, element, stride, access, count) in &wgsl {
                let b = find(name).unwrap();
                let want = (b.element, b.stride, b.access_in(&features));
                assert_eq!(want, (element.as_str(), *stride, *access), "binding {name}, {:?}", features.uniform_scene);
                // A uniform table's WGSL array holds exactly what its padded buffer holds.
                let capacity = (*access == Access::Uniform && b.small).then(|| b.capacity() as u32);
                assert_eq!(*count, capacity, "element count of {name}");
            }
        }
    }

    #[test]
    fn each_binding_is_declared_by_its_feature() {
        for b in BINDINGS {
            let declared = |f: &Features| wgsl_bindings(f).iter().any(|w| w.0 == b.name);
            let mut off = Features::all();
            let Some(feature) = b.feature else {
                assert!(declared(&Features::default()), "{} must be in every variant", b.name);
                continue;
            };
            let entry = crate::prepare::features::FEATURES.iter().find(|f| f.name == feature).unwrap();
            (entry.set)(&mut off, false);
            assert!(!declared(&off), "{} is declared without {feature}", b.name);
        }
    }

    #[test]
    fn every_scene_binding_has_bytes() {
        let enc =
            crate::encode::encode(&crate::prepare::prepare(&crate::scene::showcase().unwrap(), &Default::default()).unwrap());
        for b in BINDINGS {
            assert_eq!(enc.scene_bytes(b.name).is_some(), b.scene, "{}", b.name);
        }
    }
}
