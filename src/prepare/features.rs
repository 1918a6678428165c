//! The kernel's feature switches: one table from which the `#ifdef` names, the preprocessor's known flags and the variant key come.

use std::collections::BTreeSet;

/// One feature: its `#ifdef` name and where it lives in `Features`.
pub struct Feature {
    pub name: &'static str,
    pub get: fn(&Features) -> bool,
    pub set: fn(&mut Features, bool),
}

/// Declares `Features` and `FEATURES` from one list, so a field cannot miss its name.
macro_rules! features {
    ($($(#[doc = $doc:literal])* $field:ident => $name:literal),* $(,)?) => {
        /// What the scene uses; each becomes a `#ifdef` of the kernel, so unused features cost nothing.
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
        pub struct Features {
            $($(#[doc = $doc])* pub $field: bool,)*
        }

        /// Every feature switch a kernel variant may define.
        pub const FEATURES: &[Feature] = &[$(Feature {
            name: $name,
            get: |f| f.$field,
            set: |f, on| f.$field = on,
        }),*];
    };
}

features! {
    objects => "HAS_OBJECTS",
    spheres => "HAS_SPHERES",
    polygons => "HAS_POLYGONS",
    discs => "HAS_DISCS",
    boxes => "HAS_BOXES",
    cylinders => "HAS_CYLINDERS",
    planes => "HAS_PLANES",
    lights => "HAS_LIGHTS",
    textures => "HAS_TEXTURES",
    bounces => "HAS_BOUNCES",
    glass => "HAS_GLASS",
    /// Shadow rays pass through glass, filtered (`glass_shadows = "filter"`, with lights and glass).
    glass_shadows => "HAS_GLASS_SHADOWS",
    triangles => "HAS_TRIANGLES",
    bvh => "HAS_BVH",
    /// Diagnostic buffers (hit id, shadow share, depth, cut weight).
    aov => "HAS_AOV",
    /// Some polygon is not a rectangle in its frame, so inside tests need its triangles.
    polygon_tris => "HAS_POLYGON_TRIS",
    /// Escaping rays read a panorama (`[render] environment`); it needs the texture bindings.
    environment => "HAS_ENVIRONMENT",
    /// The camera has a lens (`aperture` > 0): depth of field.
    lens => "HAS_LENS",
    /// Some light is directional.
    directional => "HAS_DIRECTIONAL",
    /// Some light is a rectangle or a sphere: soft shadows, sampled over its shape.
    area_lights => "HAS_AREA_LIGHTS",
    /// The kernel traces a list of pixels (adaptive sampling) instead of rows.
    pixel_list => "HAS_PIXEL_LIST",
    /// The primitive counts are read from `params` instead of being pipeline constants: always
    /// with a BVH, and for renders too small for specialising to pay (`prepare::SPECIALISE_MIN`).
    uniform_counts => "HAS_UNIFORM_COUNTS",
    /// The ray stack lives in workgroup memory: chosen by the GPU module for the device (CPU
    /// adapters, where it compiles faster), never by the scene.
    workgroup_stack => "HAS_WORKGROUP_STACK",
    /// The BVH traversal stack lives in workgroup memory (chosen like `workgroup_stack`).
    workgroup_bvh_stack => "HAS_WORKGROUP_BVH_STACK",
    /// The small per-object tables (materials, lights, spheres, polygons and their triangles,
    /// texture infos) are fixed-size uniform arrays: chosen by the GPU path for the driver when
    /// they fit (`gpu::tuning::uniform_scene`), never by the scene.
    uniform_scene => "HAS_UNIFORM_SCENE",
    /// Rays find the bounded primitives through the driver's acceleration structure (ray
    /// queries) instead of the BVH: chosen by the GPU path for `accel` and the adapter
    /// (`gpu::tuning::ray_queries`), never by the scene; `bvh` is off with it.
    ray_query => "HAS_RAY_QUERY",
    /// Some mesh is placed by `[[instances]]`: a top level over the world and the instances, a
    /// bottom level per shared mesh, rays turned into each instance's frame.
    instances => "HAS_INSTANCES",
}

impl Features {
    /// The `#ifdef` names that are on.
    pub fn defines(&self) -> BTreeSet<String> {
        FEATURES.iter().filter(|f| (f.get)(self)).map(|f| f.name.to_string()).collect()
    }

    /// Every feature on.
    pub fn all() -> Features {
        let mut f = Features::default();
        for feature in FEATURES {
            (feature.set)(&mut f, true);
        }
        f
    }

    /// The features numbered by the bits of `mask` (bit i: `FEATURES[i]`).
    pub fn from_mask(mask: u32) -> Features {
        let mut f = Features::default();
        for (i, feature) in FEATURES.iter().enumerate() {
            (feature.set)(&mut f, mask & (1 << i) != 0);
        }
        f
    }
}

/// Whether `name` is a feature switch.
pub fn is_feature(name: &str) -> bool {
    FEATURES.iter().any(|f| f.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_distinct_and_each_sets_its_own_field() {
        let names: BTreeSet<&str> = FEATURES.iter().map(|f| f.name).collect();
        assert_eq!(names.len(), FEATURES.len(), "a name is listed twice");
        for (i, feature) in FEATURES.iter().enumerate() {
            let one = Features::from_mask(1 << i);
            assert!((feature.get)(&one));
            assert_eq!(one.defines(), BTreeSet::from([feature.name.to_string()]), "{} sets another field", feature.name);
        }
    }
}
