//! `[[meshes]]`: OBJ files placed in the scene (scale, then rotate x, y, z, then translate), with
//! their MTL materials mapped onto gpurt's model.

use super::assets::{decode_texture, Assets};
use super::obj::{load_obj, MtlMaterial, ObjMesh, ObjTriangle};
use super::schema::{RawMesh, RawScale};
use super::{Material, MaterialKind, Scene, SceneError, Triangle};
use crate::limits::{MAX_COORD, MAX_FACTOR};
use glam::{DMat3, DVec2, DVec3};
use std::ops::Range;

/// MTL to gpurt: Kd/map_Kd → colour/texture; Ks, Ns → specular; illum 3 (or Ks stronger than
/// Kd) → mirror reflection mixed in; d/Tr < 1 → glass with ior Ni.
fn map_mtl(m: &MtlMaterial, name: String, texture_ix: Option<usize>) -> Material {
    let (ks, shininess) = (m.ks.max_element().clamp(0.0, 1.0), m.ns.max(0.0));
    if m.dissolve < 1.0 {
        // Glass keeps Ks and Ns as its highlight.
        let ior = if m.ni > 0.0 { m.ni } else { Material::defaults(MaterialKind::Glass).ior };
        return Material { name, ks, shininess, ior, ..Material::defaults(MaterialKind::Glass) };
    }
    let mirror_like = m.illum == 3 || m.ks.max_element() > m.kd.max_element();
    Material {
        name,
        color: m.kd.clamp(DVec3::ZERO, DVec3::ONE),
        texture_ix,
        ks,
        shininess,
        reflect: if mirror_like { ks } else { 0.0 },
        ..Material::defaults(MaterialKind::Phong)
    }
}

/// Glass refracts by the side each hit is seen from, so it needs a closed surface: through a gap a
/// ray leaves the glass without meeting its second interface (a teapot's lid gap, a scan's holes).
/// Counts the edges of the mesh's glass triangles that bound only one of them, welding corners by
/// their placed positions (a UV seam that repeats a position is not a gap).
fn open_glass_warning(
    triangles: &[ObjTriangle],
    is_glass: impl Fn(&ObjTriangle) -> bool,
    positions: &[DVec3],
    vertex: &dyn Fn(usize) -> String,
) -> Option<String> {
    let glass: Vec<&ObjTriangle> = triangles.iter().filter(|t| is_glass(t)).collect();
    if glass.is_empty() {
        return None;
    }
    // Welded by the bits of the placed position (+ 0.0 turns -0 into 0, so the two weld).
    let mut weld: std::collections::HashMap<[u64; 3], usize> = std::collections::HashMap::new();
    let welded: Vec<usize> =
        positions.iter().enumerate().map(|(i, p)| *weld.entry(p.to_array().map(|c| (c + 0.0).to_bits())).or_insert(i)).collect();
    let mut edges: Vec<(usize, usize)> = glass
        .iter()
        .flat_map(|t| {
            let c = t.position.map(|i| welded[i]);
            (0..3).map(move |k| (c[k].min(c[(k + 1) % 3]), c[k].max(c[(k + 1) % 3])))
        })
        .collect();
    edges.sort_unstable();
    let open: Vec<(usize, usize)> = edges.chunk_by(|a, b| a == b).filter(|run| run.len() == 1).map(|run| run[0]).collect();
    let first = open.first()?;
    Some(format!(
        "{}: glass on an open surface: {} edges of the mesh's {} glass triangles bound only one of them \
         (this vertex ends one); a ray that leaves through such a gap never meets the glass's second interface",
        vertex(first.0),
        open.len(),
        glass.len(),
    ))
}

/// A `[[meshes]]` or `[[boxes]]` entry's `translate`, `rotate` and `scale`, validated, as the
/// linear part (scale, then rotate x, y, z) and the translation.
pub(super) struct Placement<'a> {
    pub translate: &'a Option<toml::Spanned<[f64; 3]>>,
    pub rotate: &'a Option<toml::Spanned<[f64; 3]>>,
    pub scale: &'a Option<toml::Spanned<RawScale>>,
}

impl Placement<'_> {
    pub(super) fn of_mesh(raw: &RawMesh) -> Placement<'_> {
        Placement { translate: &raw.translate, rotate: &raw.rotate, scale: &raw.scale }
    }
}

/// The scale vector of `placement` (non-zero, within ±MAX_FACTOR).
pub(super) fn scale_of(
    raw: &Placement,
    field: &str,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<DVec3, SceneError> {
    let Some(s) = raw.scale else { return Ok(DVec3::ONE) };
    let v = match s.get_ref() {
        RawScale::Uniform(k) => DVec3::splat(*k),
        RawScale::PerAxis(a) => DVec3::from_array(*a),
    };
    if !v.is_finite() || v.abs().min_element() == 0.0 || v.abs().max_element() > MAX_FACTOR {
        return Err(err(s.span(), format!("`{field}.scale` must be non-zero and within ±{MAX_FACTOR:e}")));
    }
    Ok(v)
}

/// The rotation and translation of `placement` (degrees about x, then y, then z).
pub(super) fn rigid_of(
    raw: &Placement,
    field: &str,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(DMat3, DVec3), SceneError> {
    let finite3 = |v: &toml::Spanned<[f64; 3]>, what: &str| -> Result<DVec3, SceneError> {
        if v.get_ref().iter().any(|c| !c.is_finite() || c.abs() > MAX_COORD) {
            return Err(err(v.span(), format!("`{field}.{what}` must be finite and within ±{MAX_COORD:e}")));
        }
        Ok(DVec3::from_array(*v.get_ref()))
    };
    let rotate = match raw.rotate {
        Some(r) => finite3(r, "rotate")?,
        None => DVec3::ZERO,
    };
    let translate = match raw.translate {
        Some(t) => finite3(t, "translate")?,
        None => DVec3::ZERO,
    };
    Ok((super::rotation_xyz(rotate), translate))
}

pub(super) fn transform(
    raw: &RawMesh,
    field: &str,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(DMat3, DVec3), SceneError> {
    let placement = Placement::of_mesh(raw);
    let scale = scale_of(&placement, field, err)?;
    let (rotation, translate) = rigid_of(&placement, field, err)?;
    Ok((rotation * DMat3::from_diagonal(scale), translate))
}

/// A `[[meshes]]` entry into the scene, placed by its transform, or (`in_file_frame`) as its
/// file gives it (a repeated file, stored once: `instances::repeats`).
#[allow(clippy::too_many_arguments)] // the entry, its index and material, and the loading budget
pub(super) fn add_mesh(
    scene: &mut Scene,
    raw: &RawMesh,
    (index, in_file_frame): (usize, bool),
    material_override: Option<usize>,
    assets: &Assets,
    texels_left: &mut u64,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(), SceneError> {
    let field = format!("meshes[{index}]");
    let file = raw.file.get_ref();
    let Some(path) = assets.path(file) else {
        return Err(err(raw.file.span(), format!("`{field}.file`: meshes need a scene file on disk")));
    };
    let obj = load_obj(&path).map_err(|e| err(raw.file.span(), format!("`{field}.file`: {e}")))?;
    scene.mesh_files.push(path.clone());
    scene.mesh_files.extend(obj.mtl_files.iter().cloned());
    scene.mesh_files.extend(obj.materials.iter().filter_map(|m| m.map_kd.clone()));
    let (linear, translate) = if in_file_frame { (DMat3::IDENTITY, DVec3::ZERO) } else { transform(raw, &field, err)? };
    let materials = match material_override {
        Some(m) => MeshMaterials { mtl: Vec::new(), default: None, given: Some(m) },
        None => add_materials(scene, &obj, (raw, &field), texels_left, err)?,
    };
    let shown = crate::console::shown(&path);
    let vertex = |i: usize| format!("{shown}:{}", obj.position_lines[i]);
    place_mesh(scene, &obj, &materials, (linear, translate), (raw, &field), &vertex, err)
}

/// A `[[gltf]]` entry: the file's meshes in its node tree (`scene::gltf`), placed as a
/// `[[meshes]]` entry is, with its materials; its lights and cameras placed with it.
pub(super) fn add_gltf(
    scene: &mut Scene,
    raw: &RawMesh,
    index: usize,
    material_override: Option<usize>,
    assets: &Assets,
    texels_left: &mut u64,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<Vec<super::gltf::GltfLight>, SceneError> {
    let field = format!("gltf[{index}]");
    let file = raw.file.get_ref();
    let Some(path) = assets.path(file) else {
        return Err(err(raw.file.span(), format!("`{field}.file`: glTF files need a scene file on disk")));
    };
    // Nodes that share a mesh are instances of it, unless the file itself is to be one (named)
    // or not drawn (`place = false`): then it is placed whole into one mesh.
    let share = raw.name.is_none() && raw.place.as_ref().is_none_or(|p| *p.get_ref());
    let model = super::gltf::load_gltf_shared(&path, share).map_err(|e| err(raw.file.span(), format!("`{field}.file`: {e}")))?;
    let (lights, _) = add_gltf_model(scene, &model, &path, (raw, &field), material_override, texels_left, err)?;
    Ok(lights)
}

/// A loaded glTF model into the scene as `raw` places it: its triangles, materials (unless
/// overridden) and the lights and cameras of its nodes, placed too.
pub(super) fn add_gltf_model(
    scene: &mut Scene,
    model: &super::gltf::GltfModel,
    path: &std::path::Path,
    (raw, field): (&RawMesh, &str),
    material_override: Option<usize>,
    texels_left: &mut u64,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(Vec<super::gltf::GltfLight>, Vec<super::gltf::GltfCamera>), SceneError> {
    scene.mesh_files.push(path.to_path_buf());
    scene.mesh_files.extend(model.files.iter().cloned());
    let (linear, translate) = transform(raw, field, err)?;
    let materials = match material_override {
        Some(m) => MeshMaterials { mtl: Vec::new(), default: None, given: Some(m) },
        None => add_gltf_materials(scene, model, (raw, field), texels_left, err)?,
    };
    let shown = crate::console::shown(path);
    let vertex = |i: usize| model.vertex_name(&shown, i);
    place_mesh(scene, &model.mesh, &materials, (linear, translate), (raw, field), &vertex, err)?;
    add_gltf_instances(scene, model, (&materials, &shown), (linear, translate), (raw, field), err)?;
    let placed = |kind: super::LightKind| match kind {
        super::LightKind::Point(p) => super::LightKind::Point(linear * p + translate),
        super::LightKind::Directional(d) => super::LightKind::Directional((linear * d).normalize_or_zero()),
        other => other,
    };
    let lights = model.lights.iter().map(|l| super::gltf::GltfLight { kind: placed(l.kind), ..*l }).collect();
    let cameras = model
        .cameras
        .iter()
        .map(|c| super::gltf::GltfCamera {
            position: linear * c.position + translate,
            forward: (linear * c.forward).normalize_or_zero(),
            up: (linear * c.up).normalize_or_zero(),
            ..*c
        })
        .collect();
    Ok((lights, cameras))
}

/// The file's shared meshes into the scene, each once (in its own frame), and every node that
/// places one as an instance of it, after the entry's transform (linear, translate).
fn add_gltf_instances(
    scene: &mut Scene,
    model: &super::gltf::GltfModel,
    (materials, shown): (&MeshMaterials, &str),
    (linear, translate): (DMat3, DVec3),
    (raw, field): (&RawMesh, &str),
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(), SceneError> {
    let first_mesh = scene.shared_meshes.len();
    for part in &model.shared {
        let vertex = |i: usize| super::gltf::vertex_name(&part.vertex_origins, shown, i);
        let first = scene.triangles.len();
        place_mesh(scene, &part.mesh, materials, (DMat3::IDENTITY, DVec3::ZERO), (raw, field), &vertex, err)?;
        // Its report is the instances' (its own bounds are in its frame).
        scene.meshes.pop();
        super::instances::store(scene, first, format!("{} {}", raw.file.get_ref(), part.at), false);
    }
    let bounds: Vec<Option<(DVec3, DVec3)>> = scene.shared_meshes[first_mesh..].iter().map(super::SharedMesh::bounds).collect();
    let mut singular = 0usize;
    // The file's report line covers its instances too: their triangles and placed bounds.
    let mut info = scene.meshes.pop();
    for (slot, world) in &model.instances {
        let (node_linear, node_translate) = (DMat3::from_mat4(*world), world.w_axis.truncate());
        let mesh_ix = first_mesh + slot;
        let instance = super::Instance {
            mesh_ix,
            linear: linear * node_linear,
            translate: linear * node_translate + translate,
            material_ix: None,
        };
        // A node that scales an axis to 0 places nothing with area (flattened, its triangles
        // were skipped as degenerate): it has no inverse to turn rays into its frame.
        let det = instance.linear.determinant();
        if det == 0.0 || !det.is_finite() {
            singular += 1;
            continue;
        }
        super::instances::check_instance(scene, (&instance, bounds[*slot]), field, raw.file.span(), err)?;
        if let (Some(info), Some(b)) = (info.as_mut(), bounds[*slot]) {
            let (lo, hi) = instance.bounds(b);
            (info.lo, info.hi) = (info.lo.min(lo), info.hi.max(hi));
            info.n_triangles += scene.shared_meshes[mesh_ix].triangles.len();
        }
        scene.instances.push(instance);
    }
    scene.meshes.extend(info);
    if singular > 0 {
        scene.warnings.push(format!("{shown}: skipped {singular} nodes whose transform flattens their mesh to no area"));
    }
    Ok(())
}

/// The mesh's triangles placed by (linear, translate) into the scene with their materials, its
/// report entry and warnings; `vertex(i)` names vertex i for errors.
fn place_mesh(
    scene: &mut Scene,
    obj: &ObjMesh,
    materials: &MeshMaterials,
    (linear, translate): (DMat3, DVec3),
    (raw, field): (&RawMesh, &str),
    vertex: &dyn Fn(usize) -> String,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<(), SceneError> {
    let file = raw.file.get_ref();
    scene.warnings.extend(obj.warnings.iter().cloned());
    let triangles = wound(obj, linear);
    let positions = place(obj, linear, translate, vertex).map_err(|m| err(raw.file.span(), format!("`{field}`: {m}")))?;
    let normals = Normals::new(&triangles, &positions, linear, raw.smooth.unwrap_or(true));
    let first_triangle = scene.triangles.len();
    let (degenerate, unmapped) = push_triangles(scene, obj, &triangles, &positions, &normals, materials);
    let placed = &scene.triangles[first_triangle..];
    let (lo, hi) =
        placed.iter().flat_map(|t| t.v).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    scene.meshes.push(super::MeshInfo { file: file.clone(), n_triangles: placed.len(), lo, hi });
    if degenerate > 0 {
        scene.warnings.push(format!("{file}: skipped {degenerate} degenerate (zero-area) triangles"));
    }
    let is_glass = |t: &ObjTriangle| scene.materials[materials.of(t)].kind == MaterialKind::Glass;
    if let Some(w) = open_glass_warning(&triangles, is_glass, &positions, vertex) {
        scene.warnings.push(w);
    }
    if unmapped > 0 {
        scene
            .warnings
            .push(format!("{file}: {unmapped} textured faces have no texture coordinates; their texture is unmapped (uv 0, 0)"));
    }
    Ok(())
}

/// The file's triangles with their corners listed the other way round where the transform
/// mirrors: that keeps the winding normal (and so inside and outside) pointing out of the
/// transformed mesh.
fn wound(obj: &ObjMesh, linear: DMat3) -> Vec<ObjTriangle> {
    let corners: [usize; 3] = if linear.determinant() < 0.0 { [0, 2, 1] } else { [0, 1, 2] };
    obj.triangles
        .iter()
        .map(|t| ObjTriangle {
            position: corners.map(|k| t.position[k]),
            uv: corners.map(|k| t.uv[k]),
            normal: corners.map(|k| t.normal[k]),
            material: t.material,
        })
        .collect()
}

/// Each triangle's scene material: the scene's override, else the scene material made for its
/// MTL material, else one default material made for the mesh.
struct MeshMaterials {
    mtl: Vec<usize>,
    default: Option<usize>,
    given: Option<usize>,
}

impl MeshMaterials {
    fn of(&self, t: &ObjTriangle) -> usize {
        self.given.or_else(|| t.material.map(|m| self.mtl[m])).or(self.default).unwrap_or(0)
    }
}

/// A mesh material's image decoded within the texel budget (named `name`, read from `rel`) into
/// the scene's textures: its index.
fn push_texture(
    scene: &mut Scene,
    (name, rel): (&str, &str),
    bytes: &[u8],
    texels_left: &mut u64,
    fail: &dyn Fn(String) -> SceneError,
) -> Result<usize, SceneError> {
    let tex = decode_texture(name, rel, bytes, texels_left).map_err(|e| fail(e.to_string()))?;
    scene.textures.push(tex);
    Ok(scene.textures.len() - 1)
}

/// One scene material per MTL material (its `map_Kd` decoded within the texel budget), and a
/// default one where some triangle has none.
fn add_materials(
    scene: &mut Scene,
    obj: &ObjMesh,
    (raw, field): (&RawMesh, &str),
    texels_left: &mut u64,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<MeshMaterials, SceneError> {
    let file = raw.file.get_ref();
    let mut mtl = Vec::new();
    for m in &obj.materials {
        let texture_ix = match &m.map_kd {
            Some(tex_path) => {
                let bytes = crate::limits::read_file(tex_path, crate::limits::MAX_IMAGE_FILE_BYTES)
                    .map_err(|e| err(raw.file.span(), format!("`{field}`: material `{}`: {e}", m.name)))?;
                let (name, rel) = (format!("{file}:{}", m.name), tex_path.display().to_string());
                Some(push_texture(scene, (&name, &rel), &bytes, texels_left, &|e| {
                    err(raw.file.span(), format!("`{field}`: {e}"))
                })?)
            }
            None => None,
        };
        scene.materials.push(map_mtl(m, format!("{file}:{}", m.name), texture_ix));
        mtl.push(scene.materials.len() - 1);
    }
    let default = obj.triangles.iter().any(|t| t.material.is_none()).then(|| {
        scene.materials.push(map_mtl(&MtlMaterial::default(), format!("{file}:default"), None));
        scene.materials.len() - 1
    });
    Ok(MeshMaterials { mtl, default, given: None })
}

/// One scene material per glTF material (its base colour image decoded within the texel
/// budget), and glTF's default (white, rough, not metal) where some primitive has none.
fn add_gltf_materials(
    scene: &mut Scene,
    model: &super::gltf::GltfModel,
    (raw, field): (&RawMesh, &str),
    texels_left: &mut u64,
    err: &dyn Fn(Range<usize>, String) -> SceneError,
) -> Result<MeshMaterials, SceneError> {
    let file = raw.file.get_ref();
    let mut mtl = Vec::new();
    for m in &model.materials {
        let texture_ix = match &m.texture {
            Some(image) => {
                let (name, rel) = (format!("{file}:{}", m.material.name), format!("{file}: {}", image.name));
                Some(push_texture(scene, (&name, &rel), &image.bytes, texels_left, &|e| {
                    err(raw.file.span(), format!("`{field}`: {e}"))
                })?)
            }
            None => None,
        };
        let name = format!("{file}:{}", m.material.name);
        scene.materials.push(Material { name, texture_ix, ..m.material.clone() });
        mtl.push(scene.materials.len() - 1);
    }
    let parts = std::iter::once(&model.mesh).chain(model.shared.iter().map(|p| &p.mesh));
    let default = parts.flat_map(|m| &m.triangles).any(|t| t.material.is_none()).then(|| {
        let material = Material { name: format!("{file}:default"), ks: 0.0, ..Material::defaults(MaterialKind::Phong) };
        scene.materials.push(material);
        scene.materials.len() - 1
    });
    Ok(MeshMaterials { mtl, default, given: None })
}

/// The vertices placed by the transform, each within ±MAX_COORD, so f32 can trace them (and the
/// BVH encoder's boxes stay finite); an error names the first that is not (`vertex`).
fn place(obj: &ObjMesh, linear: DMat3, translate: DVec3, vertex: &dyn Fn(usize) -> String) -> Result<Vec<DVec3>, OutOfReach> {
    let positions: Vec<DVec3> = obj.positions.iter().map(|p| linear * *p + translate).collect();
    if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite() || p.abs().max_element() > MAX_COORD) {
        return Err(OutOfReach { vertex: vertex(i), at: p.to_array(), max: MAX_COORD });
    }
    Ok(positions)
}

/// A placed vertex beyond what f32 can trace, named by its file and line (or glTF primitive).
#[derive(Debug, thiserror::Error)]
#[error("the vertex at {vertex} is {at:?} after the transform, beyond the ±{max:e} gpurt can trace")]
struct OutOfReach {
    vertex: String,
    at: [f64; 3],
    max: f64,
}

/// Where a mesh's shading normals come from: flat (`smooth = false`), the file's through the
/// inverse transpose, or area-weighted vertex normals computed where the file gives none.
struct Normals {
    smooth: bool,
    from_file: bool,
    matrix: DMat3,
    computed: Vec<DVec3>,
}

impl Normals {
    fn new(triangles: &[ObjTriangle], positions: &[DVec3], linear: DMat3, smooth: bool) -> Normals {
        let from_file = triangles.iter().all(|t| t.normal.iter().all(Option::is_some));
        let mut computed = vec![DVec3::ZERO; positions.len()];
        if smooth && !from_file {
            for t in triangles {
                let [a, b, c] = t.position.map(|i| positions[i]);
                let n = (b - a).cross(c - a);
                for i in t.position {
                    computed[i] += n;
                }
            }
        }
        Normals { smooth, from_file, matrix: linear.inverse().transpose(), computed }
    }

    /// The corners' shading normals of `t`, whose geometric normal is `ng`.
    fn of(&self, obj: &ObjMesh, t: &ObjTriangle, ng: DVec3) -> [DVec3; 3] {
        if !self.smooth {
            [ng; 3]
        } else if self.from_file {
            t.normal.map(|n| (self.matrix * obj.normals[n.unwrap_or(0)]).try_normalize().unwrap_or(ng))
        } else {
            t.position.map(|i| self.computed[i].try_normalize().unwrap_or(ng))
        }
    }
}

/// The mesh's triangles into the scene, zero-area ones skipped; (skipped, textured without uvs).
fn push_triangles(
    scene: &mut Scene,
    obj: &ObjMesh,
    triangles: &[ObjTriangle],
    positions: &[DVec3],
    normals: &Normals,
    materials: &MeshMaterials,
) -> (usize, usize) {
    let (mut degenerate, mut unmapped) = (0usize, 0usize);
    for t in triangles {
        let v = t.position.map(|i| positions[i]);
        let ng = (v[1] - v[0]).cross(v[2] - v[0]);
        if ng.length().is_nan() || ng.length() <= 0.0 {
            degenerate += 1;
            continue;
        }
        let n = normals.of(obj, t, ng.normalize());
        let material_ix = materials.of(t);
        let uv = match t.uv {
            [Some(a), Some(b), Some(c)] => [obj.uvs[a], obj.uvs[b], obj.uvs[c]],
            _ => {
                unmapped += usize::from(scene.materials[material_ix].texture_ix.is_some());
                [DVec2::ZERO; 3]
            }
        };
        scene.triangles.push(Triangle { v, n, uv, material_ix });
    }
    (degenerate, unmapped)
}
