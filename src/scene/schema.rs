//! The scene file's schema: serde types that keep every value's span, so validation can name the line and column.

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

pub(super) type S<T> = Spanned<T>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene {
    pub camera: S<RawCamera>,
    pub render: Option<S<RawRender>>,
    #[serde(default)]
    pub lights: Vec<S<RawLight>>,
    #[serde(default)]
    pub textures: BTreeMap<String, S<String>>,
    #[serde(default)]
    pub materials: BTreeMap<String, S<RawMaterial>>,
    #[serde(default)]
    pub spheres: Vec<S<RawSphere>>,
    #[serde(default)]
    pub polygons: Vec<S<RawPolygon>>,
    #[serde(default)]
    pub discs: Vec<S<RawDisc>>,
    #[serde(default)]
    pub planes: Vec<S<RawPlane>>,
    #[serde(default)]
    pub boxes: Vec<S<RawBox>>,
    #[serde(default)]
    pub cylinders: Vec<S<RawCylinder>>,
    #[serde(default)]
    pub meshes: Vec<S<RawMesh>>,
    /// `[[gltf]]`: glTF 2.0 files, placed as meshes are.
    #[serde(default)]
    pub gltf: Vec<S<RawMesh>>,
    /// `[[instances]]`: more placements of a named mesh.
    #[serde(default)]
    pub instances: Vec<S<RawInstances>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInstances {
    pub mesh: S<String>,
    pub material: Option<S<String>>,
    pub translate: Option<S<[f64; 3]>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub scale: Option<S<RawScale>>,
    /// One instance per entry, in place of `translate`, `rotate` and `scale`.
    pub transforms: Option<S<Vec<S<RawTransform>>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTransform {
    pub translate: Option<S<[f64; 3]>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub scale: Option<S<RawScale>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMesh {
    pub file: S<String>,
    pub material: Option<S<String>>,
    pub translate: Option<S<[f64; 3]>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub scale: Option<S<RawScale>>,
    pub smooth: Option<bool>,
    /// A name `[[instances]]` place it by.
    pub name: Option<S<String>>,
    /// `false`: drawn only where `[[instances]]` place it.
    pub place: Option<S<bool>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
pub(super) enum RawScale {
    Uniform(f64),
    PerAxis([f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCamera {
    pub position: S<[f64; 3]>,
    pub look_at: S<[f64; 3]>,
    pub up: Option<S<[f64; 3]>>,
    pub fov: Option<S<f64>>,
    pub aperture: Option<S<f64>>,
    pub focus_distance: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRender {
    pub width: Option<S<u32>>,
    pub height: Option<S<u32>>,
    pub samples: Option<S<RawSamples>>,
    pub aa_threshold: Option<S<f64>>,
    pub spp_max: Option<S<u32>>,
    pub spp_min: Option<S<u32>>,
    pub max_depth: Option<S<u32>>,
    pub background: Option<S<[f64; 3]>>,
    pub ambient: Option<S<f64>>,
    pub cutoff: Option<S<f64>>,
    pub accel: Option<S<String>>,
    pub glass_shadows: Option<S<String>>,
    pub environment: Option<S<String>>,
    pub environment_rotate: Option<S<f64>>,
    pub environment_intensity: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLight {
    pub position: Option<S<[f64; 3]>>,
    pub direction: Option<S<[f64; 3]>>,
    pub corner: Option<S<[f64; 3]>>,
    pub center: Option<S<[f64; 3]>>,
    pub edge1: Option<S<[f64; 3]>>,
    pub edge2: Option<S<[f64; 3]>>,
    pub size: Option<S<[f64; 2]>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub radius: Option<S<f64>>,
    pub light_samples: Option<S<u32>>,
    pub color: Option<S<[f64; 3]>>,
    pub intensity: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMaterial {
    #[serde(rename = "type")]
    pub kind: S<String>,
    pub color: Option<S<[f64; 3]>>,
    pub texture: Option<S<String>>,
    pub ka: Option<S<f64>>,
    pub kd: Option<S<f64>>,
    pub ks: Option<S<f64>>,
    pub shininess: Option<S<f64>>,
    pub reflect: Option<S<f64>>,
    pub ior: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSphere {
    pub center: S<[f64; 3]>,
    pub radius: S<f64>,
    pub material: S<String>,
    pub rotate: Option<S<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDisc {
    pub center: S<[f64; 3]>,
    pub normal: S<[f64; 3]>,
    pub radius: S<f64>,
    pub inner_radius: Option<S<f64>>,
    pub material: S<String>,
    pub uv_scale: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBox {
    pub min: Option<S<[f64; 3]>>,
    pub max: Option<S<[f64; 3]>>,
    pub center: Option<S<[f64; 3]>>,
    pub size: Option<S<[f64; 3]>>,
    pub material: S<String>,
    pub translate: Option<S<[f64; 3]>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub scale: Option<S<RawScale>>,
    pub uv_scale: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCylinder {
    pub base: S<[f64; 3]>,
    pub cap: S<[f64; 3]>,
    pub radius: S<f64>,
    pub open: Option<bool>,
    pub material: S<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlane {
    pub point: S<[f64; 3]>,
    pub normal: S<[f64; 3]>,
    pub material: S<String>,
    pub uv_scale: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPolygon {
    pub vertices: S<Vec<[f64; 3]>>,
    pub material: S<String>,
    pub uv_scale: Option<S<f64>>,
    pub uvs: Option<S<Vec<[f64; 2]>>>,
}

/// `render.samples`: a count, or "adaptive".
pub(super) enum RawSamples {
    Count(u32),
    Mode(String),
}

impl<'de> Deserialize<'de> for RawSamples {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = RawSamples;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a sample count or \"adaptive\"")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<RawSamples, E> {
                u32::try_from(v).map(RawSamples::Count).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<RawSamples, E> {
                u32::try_from(v).map(RawSamples::Count).map_err(|_| E::invalid_value(serde::de::Unexpected::Unsigned(v), &self))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<RawSamples, E> {
                Ok(RawSamples::Mode(v.to_string()))
            }
        }
        d.deserialize_any(Visitor)
    }
}
