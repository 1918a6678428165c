//! glTF 2.0 files (`.gltf` with its buffers and images, or one `.glb`) to an OBJ-shaped mesh in the file's frame, its materials mapped onto gpurt's model, and the file's cameras and lights.
//!
//! The JSON is parsed and validated by the `gltf` crate; buffers and images are read here, each
//! under gpurt's caps, and every accessor's byte range is checked against the bytes it reads
//! before anything is allocated for it. Errors name the file and the JSON path.

use super::obj::{ObjMesh, ObjTriangle};
use super::{Material, MaterialKind};
use crate::limits::{MAX_IMAGE_FILE_BYTES, MAX_MESH_BYTES};
use glam::{DMat3, DMat4, DVec2, DVec3};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Triangles one file may place (counting a mesh once per node that uses it): the primitive
/// index's 27 bits.
pub const MAX_GLTF_TRIANGLES: u64 = 1 << 27;

/// The extensions gpurt reads (an `extensionsRequired` outside it is refused).
const SUPPORTED: &[&str] = &["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior", "KHR_texture_transform"];

/// What is wrong inside the file (a JSON path and what), before the file is named.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Problem(String);

impl From<String> for Problem {
    fn from(s: String) -> Problem {
        Problem(s)
    }
}

impl From<&str> for Problem {
    fn from(s: &str) -> Problem {
        Problem(s.to_string())
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct GltfError {
    pub file: String,
    pub message: String,
}

/// A material of the file on gpurt's model, and its base colour image (encoded).
pub struct GltfMaterial {
    pub material: Material,
    pub texture: Option<GltfImage>,
}

pub struct GltfImage {
    /// `images[i]` and its name or URI, for messages.
    pub name: String,
    pub bytes: Vec<u8>,
}

/// A camera node: where it is, where it looks (its -z) and its up (+y), in the file's frame.
#[derive(Debug, Clone, Copy)]
pub struct GltfCamera {
    pub position: DVec3,
    pub forward: DVec3,
    pub up: DVec3,
    pub yfov_degrees: f64,
    pub aspect: Option<f64>,
}

/// A KHR_lights_punctual light node: a point (spot lights too, without their cone) or a
/// direction of travel, its colour and its intensity in the file's units (candela, lux).
#[derive(Debug, Clone, Copy)]
pub struct GltfLight {
    pub kind: super::LightKind,
    pub color: DVec3,
    pub intensity: f64,
}

pub struct GltfModel {
    /// Positions, normals and uvs with every node's transform applied (uv v flipped to OBJ's
    /// bottom-up; without NORMAL each triangle its face's normal, flat, as glTF says), triangles
    /// naming `materials` (None: the default material).
    pub mesh: ObjMesh,
    /// Where each vertex came from (`meshes[m].primitives[p]`, its first vertex), for messages.
    pub vertex_origins: Vec<(usize, String)>,
    pub materials: Vec<GltfMaterial>,
    pub cameras: Vec<GltfCamera>,
    pub lights: Vec<GltfLight>,
    /// The buffer and image files it read (for watchers).
    pub files: Vec<PathBuf>,
    /// Meshes that several nodes place (`load_gltf` with `share`): each once, in its own frame.
    pub shared: Vec<GltfPart>,
    /// Each placement of a shared mesh: (its index in `shared`, the node's world transform).
    pub instances: Vec<(usize, DMat4)>,
}

/// A mesh of the file that nodes share, read once: its primitives untransformed.
pub struct GltfPart {
    /// `meshes[m]`.
    pub at: String,
    pub mesh: ObjMesh,
    pub vertex_origins: Vec<(usize, String)>,
}

impl GltfModel {
    /// Where vertex `i` came from: `file: meshes[m].primitives[p], vertex k`.
    pub fn vertex_name(&self, file: &str, i: usize) -> String {
        vertex_name(&self.vertex_origins, file, i)
    }
}

/// Where vertex `i` of a mesh with `origins` came from.
pub fn vertex_name(origins: &[(usize, String)], file: &str, i: usize) -> String {
    let at = origins.partition_point(|(first, _)| *first <= i).saturating_sub(1);
    match origins.get(at) {
        Some((first, path)) => format!("{file}: {path}, vertex {}", i - first),
        None => format!("{file}: vertex {i}"),
    }
}

/// The file's lights as gpurt's: its photometric units (candela for a point light, falling
/// off with distance; lux for a directional one) on gpurt's unitless, unattenuated scale,
/// keeping their ratios where the model is: a point light's intensity over its squared
/// distance to `centre`, a directional one's illuminance, the strongest made 1.
pub fn scene_lights(lights: &[GltfLight], centre: DVec3) -> Vec<super::Light> {
    let at_centre = |l: &GltfLight| match l.kind {
        super::LightKind::Point(p) => l.intensity / (p - centre).length_squared().max(1e-12),
        _ => l.intensity,
    };
    let strongest = lights.iter().map(at_centre).fold(0.0, f64::max);
    lights
        .iter()
        .filter(|l| l.kind != super::LightKind::Directional(DVec3::ZERO))
        .map(|l| super::Light {
            kind: l.kind,
            color: l.color.clamp(DVec3::ZERO, DVec3::ONE),
            intensity: if strongest > 0.0 { at_centre(l) / strongest } else { 0.0 },
            samples: 1,
        })
        .collect()
}

/// Reads and converts `path`, every node's meshes placed into one (`load_gltf_shared` keeps
/// meshes that nodes share apart).
pub fn load_gltf(path: &Path) -> Result<GltfModel, GltfError> {
    load_gltf_shared(path, false)
}

/// Reads and converts `path`; with `share`, a mesh that two or more nodes place is read once
/// into `GltfModel::shared` and each node's placement listed in `instances`.
pub fn load_gltf_shared(path: &Path, share: bool) -> Result<GltfModel, GltfError> {
    let file = crate::console::shown(path);
    let fail = |message: String| GltfError { file: file.clone(), message };
    let bytes = crate::limits::read_file(path, MAX_MESH_BYTES).map_err(|e| fail(e.to_string()))?;
    // The extensions first: the crate's validation would call one it lacks merely unsupported.
    let unchecked = gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| fail(explain(&e)))?;
    if let Some(ext) = unchecked.extensions_required().find(|e| !SUPPORTED.contains(e)) {
        return Err(fail(format!(
            "`extensionsRequired` names `{ext}`, which gpurt does not read (it reads {})",
            SUPPORTED.join(", ")
        )));
    }
    let gltf::Gltf { document, blob } = unchecked;
    let document = gltf::Document::from_json(document.into_json()).map_err(|e| fail(explain(&e)))?;
    let gltf = gltf::Gltf { document, blob };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut files = Vec::new();
    let buffers = read_buffers(&gltf, &dir, &mut files).map_err(|p| fail(p.0))?;
    let mut warnings = BTreeSet::new();
    let materials = gltf
        .materials()
        .map(|m| map_material(&m, &buffers, &dir, &mut files, &mut warnings))
        .collect::<Result<Vec<_>, Problem>>()
        .map_err(|p| fail(p.0))?;
    let roots: Vec<gltf::Node> = match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => gltf.nodes().filter(|n| !gltf.nodes().any(|p| p.children().any(|c| c.index() == n.index()))).collect(),
    };
    let mut uses = vec![0u64; gltf.meshes().len()];
    for node in &roots {
        count_uses(node, 0, &mut uses).map_err(|p| fail(p.0))?;
    }
    let shared_of = shared_slots(&uses, share);
    // A shared mesh's corners count once; every other placement is a copy.
    let placed = gltf
        .meshes()
        .map(|m| corners(&m).saturating_mul(if shared_of[m.index()].is_some() { 1 } else { uses[m.index()] }))
        .fold(0u64, u64::saturating_add);
    if placed > 3 * MAX_GLTF_TRIANGLES {
        return Err(fail(format!("places {placed} triangle corners, more than gpurt's {}", 3 * MAX_GLTF_TRIANGLES)));
    }
    let mut model = empty_model(materials, files);
    model.shared = gltf
        .meshes()
        .filter(|m| shared_of[m.index()].is_some())
        .map(|m| GltfPart { at: format!("meshes[{}]", m.index()), mesh: empty_mesh(), vertex_origins: Vec::new() })
        .collect();
    let read = vec![false; model.shared.len()];
    let mut walk = Walk { buffers: &buffers, model, warnings, uv_transforms: uv_transforms(&gltf), shared_of, into: None, read };
    for node in roots {
        walk.node(&node, DMat4::IDENTITY).map_err(|p| fail(p.0))?;
    }
    let Walk { mut model, warnings, .. } = walk;
    model.mesh.warnings.extend(warnings.into_iter().map(|w| format!("{file}: {w}")));
    Ok(model)
}

/// The crate's error, its validation list as JSON paths.
fn explain(e: &gltf::Error) -> String {
    match e {
        gltf::Error::Validation(list) => {
            let items: Vec<String> = list.iter().take(5).map(|(path, err)| format!("`{path}`: {err}")).collect();
            format!("invalid glTF: {}{}", items.join("; "), if list.len() > 5 { " (and more)" } else { "" })
        }
        other => format!("not a readable glTF file: {other}"),
    }
}

fn empty_mesh() -> ObjMesh {
    ObjMesh {
        positions: Vec::new(),
        position_lines: Vec::new(),
        uvs: Vec::new(),
        normals: Vec::new(),
        triangles: Vec::new(),
        materials: Vec::new(),
        mtl_files: Vec::new(),
        warnings: Vec::new(),
    }
}

fn empty_model(materials: Vec<GltfMaterial>, files: Vec<PathBuf>) -> GltfModel {
    GltfModel {
        mesh: empty_mesh(),
        vertex_origins: Vec::new(),
        materials,
        cameras: Vec::new(),
        lights: Vec::new(),
        files,
        shared: Vec::new(),
        instances: Vec::new(),
    }
}

/// Every buffer's bytes: the GLB's binary chunk, a data URI or a file beside the glTF, each at
/// least as long as it declares.
fn read_buffers(gltf: &gltf::Gltf, dir: &Path, files: &mut Vec<PathBuf>) -> Result<Vec<Vec<u8>>, Problem> {
    let mut out = Vec::new();
    for b in gltf.buffers() {
        let at = format!("buffers[{}]", b.index());
        if b.length() as u64 > MAX_MESH_BYTES {
            return Err(format!("`{at}` declares {} bytes, more than gpurt reads ({MAX_MESH_BYTES})", b.length()).into());
        }
        let data = match b.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().ok_or_else(|| format!("`{at}` is the GLB's binary chunk, which the file lacks"))?
            }
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, dir, MAX_MESH_BYTES, files).map_err(|e| format!("`{at}.uri`: {e}"))?
            }
        };
        if data.len() < b.length() {
            return Err(format!("`{at}` holds {} bytes but declares {}", data.len(), b.length()).into());
        }
        out.push(data);
    }
    Ok(out)
}

/// A data URI's bytes (base64), or a file's relative to `dir`.
fn read_uri(uri: &str, dir: &Path, max: u64, files: &mut Vec<PathBuf>) -> Result<Vec<u8>, Problem> {
    use base64::Engine as _;
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest.split_once(";base64,").ok_or("a data URI that is not base64")?;
        if data.len() as u64 / 4 * 3 > max {
            return Err(format!("a data URI of more than {max} bytes").into());
        }
        return base64::engine::general_purpose::STANDARD.decode(data).map_err(|e| format!("bad base64: {e}").into());
    }
    if uri.contains("://") {
        return Err(format!("`{uri}`: only files beside the glTF and data URIs are read").into());
    }
    let path = dir.join(percent_decoded(uri));
    let bytes = crate::limits::read_file(&path, max).map_err(|e| e.to_string())?;
    files.push(path);
    Ok(bytes)
}

/// `%20` and the like in a relative URI, as the file's name has them.
fn percent_decoded(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (b[i], b.get(i + 1).and_then(|c| hex(*c)), b.get(i + 2).and_then(|c| hex(*c))) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                i += 3;
            }
            (c, _, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// glTF's metallic-roughness material on gpurt's model (docs/scene-format.md has the table):
/// transmission over 0.5 → glass (ior from KHR_materials_ior, tinted by the base colour);
/// metallic ≥ 0.9 with roughness ≤ 0.2 → a mirror tinted by the base colour; else Phong with
/// the base colour (× its texture), a highlight from the roughness (none from 1) and, for
/// metal, reflection mixed in by smoothness.
fn map_material(
    m: &gltf::Material,
    buffers: &[Vec<u8>],
    dir: &Path,
    files: &mut Vec<PathBuf>,
    warnings: &mut BTreeSet<String>,
) -> Result<GltfMaterial, Problem> {
    let pbr = m.pbr_metallic_roughness();
    let base = pbr.base_color_factor();
    let color = DVec3::new(base[0] as f64, base[1] as f64, base[2] as f64).clamp(DVec3::ZERO, DVec3::ONE);
    let (metallic, roughness) = (pbr.metallic_factor().clamp(0.0, 1.0) as f64, pbr.roughness_factor().clamp(0.0, 1.0) as f64);
    let name = m.name().map_or_else(|| format!("materials[{}]", m.index().unwrap_or(0)), str::to_string);
    note_unmodelled(m, warnings);
    let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor() as f64);
    if transmission > 0.5 {
        let ior = m.ior().map_or(1.5, |i| i as f64);
        let material = Material { name, color, ior, ..Material::defaults(MaterialKind::Glass) };
        return Ok(GltfMaterial { material, texture: None });
    }
    if metallic >= 0.9 && roughness <= 0.2 {
        return Ok(GltfMaterial {
            material: Material { name, color, ..Material::defaults(MaterialKind::Mirror) },
            texture: None,
        });
    }
    // GGX alpha = roughness², and Blinn-Phong's exponent of the same lobe width 2/alpha² - 2.
    let alpha = (roughness * roughness).max(1e-3);
    let shininess = (2.0 / (alpha * alpha) - 2.0).clamp(1.0, 1e4);
    let material = Material {
        name,
        color,
        ks: 0.5 * (1.0 - roughness),
        shininess,
        reflect: if metallic > 0.5 { metallic * (1.0 - roughness) * 0.5 } else { 0.0 },
        ..Material::defaults(MaterialKind::Phong)
    };
    let texture = match pbr.base_color_texture() {
        Some(info) => {
            if info.tex_coord() != 0 {
                warnings.insert("a base colour texture reads TEXCOORD_1 or later: gpurt reads TEXCOORD_0 for it".into());
            }
            let sampler = info.texture().sampler();
            if sampler.wrap_s() != gltf::texture::WrappingMode::Repeat || sampler.wrap_t() != gltf::texture::WrappingMode::Repeat
            {
                warnings.insert("a sampler clamps or mirrors: gpurt's textures repeat".into());
            }
            Some(read_image(&info.texture().source(), buffers, dir, files)?)
        }
        None => None,
    };
    Ok(GltfMaterial { material, texture })
}

/// One warning per kind of what gpurt does not model.
fn note_unmodelled(m: &gltf::Material, warnings: &mut BTreeSet<String>) {
    match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => {}
        gltf::material::AlphaMode::Mask => {
            warnings.insert("alphaMode MASK is not modelled: the surfaces are opaque".into());
        }
        gltf::material::AlphaMode::Blend => {
            warnings.insert("alphaMode BLEND is not modelled: the surfaces are opaque".into());
        }
    }
    if m.emissive_factor().iter().any(|c| *c > 0.0) {
        warnings.insert("emissive materials are not modelled (they emit no light and do not glow)".into());
    }
    if m.normal_texture().is_some() {
        warnings.insert("normal maps are not modelled".into());
    }
    if m.pbr_metallic_roughness().metallic_roughness_texture().is_some() {
        warnings.insert("metallic-roughness textures are not modelled (their factors are)".into());
    }
    if m.transmission().is_some_and(|t| t.transmission_texture().is_some()) {
        warnings.insert("transmission textures are not modelled (the factor is)".into());
    }
}

/// An image's encoded bytes: a buffer view, a data URI or a file beside the glTF.
fn read_image(image: &gltf::Image, buffers: &[Vec<u8>], dir: &Path, files: &mut Vec<PathBuf>) -> Result<GltfImage, Problem> {
    let at = format!("images[{}]", image.index());
    let bytes = match image.source() {
        gltf::image::Source::View { view, .. } => {
            view_bytes(&view, buffers).ok_or_else(|| format!("`{at}.bufferView` reaches past its buffer"))?.to_vec()
        }
        gltf::image::Source::Uri { uri, .. } => {
            read_uri(uri, dir, MAX_IMAGE_FILE_BYTES, files).map_err(|e| format!("`{at}.uri`: {e}"))?
        }
    };
    let name = match (image.name(), image.source()) {
        (Some(n), _) => format!("{at} ({n})"),
        (None, gltf::image::Source::Uri { uri, .. }) if !uri.starts_with("data:") => format!("{at} ({uri})"),
        _ => at,
    };
    Ok(GltfImage { name, bytes })
}

fn view_bytes<'b>(view: &gltf::buffer::View, buffers: &'b [Vec<u8>]) -> Option<&'b [u8]> {
    let data = buffers.get(view.buffer().index())?;
    data.get(view.offset()..view.offset().checked_add(view.length())?)
}

/// KHR_texture_transform: the affine map of uv (glTF's top-down v) it applies.
#[derive(Debug, Clone, Copy)]
struct UvTransform {
    offset: [f64; 2],
    rotation: f64,
    scale: [f64; 2],
}

/// A primitive's vertex attributes as read.
struct Attributes<'v> {
    points: &'v [[f32; 3]],
    normals: Option<&'v [[f32; 3]]>,
    uvs: Option<&'v [[f32; 2]]>,
}

/// Each material's KHR_texture_transform of its base colour texture.
fn uv_transforms(gltf: &gltf::Gltf) -> Vec<Option<UvTransform>> {
    gltf.materials()
        .map(|m| {
            let t = m.pbr_metallic_roughness().base_color_texture()?.texture_transform()?;
            let (o, s) = (t.offset(), t.scale());
            Some(UvTransform {
                offset: [o[0] as f64, o[1] as f64],
                rotation: t.rotation() as f64,
                scale: [s[0] as f64, s[1] as f64],
            })
        })
        .collect()
}

/// How many nodes of the tree under `node` place each mesh, checked for a node nested past 64
/// levels (a cycle the crate's validation does not catch).
fn count_uses(node: &gltf::Node, depth: usize, uses: &mut [u64]) -> Result<(), Problem> {
    if depth > 64 {
        return Err(format!("`nodes[{}]` nests more than 64 levels deep (a cycle?)", node.index()).into());
    }
    if let Some(mesh) = node.mesh() {
        uses[mesh.index()] += 1;
    }
    for child in node.children() {
        count_uses(&child, depth + 1, uses)?;
    }
    Ok(())
}

/// The corners of a mesh's primitives (they bound the triangles of every mode).
fn corners(mesh: &gltf::Mesh) -> u64 {
    let of = |p: gltf::Primitive| {
        p.indices().map_or_else(|| p.get(&gltf::Semantic::Positions).map_or(0, |a| a.count()), |a| a.count())
    };
    mesh.primitives().map(|p| of(p) as u64).fold(0, u64::saturating_add)
}

/// Each mesh's slot among the shared ones (with `share`, those two or more nodes place).
fn shared_slots(uses: &[u64], share: bool) -> Vec<Option<usize>> {
    let mut next = 0;
    uses.iter()
        .map(|&n| {
            (share && n >= 2).then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// The walk of the node tree: each node's world transform onto its meshes, camera and light.
struct Walk<'b> {
    buffers: &'b [Vec<u8>],
    model: GltfModel,
    warnings: BTreeSet<String>,
    uv_transforms: Vec<Option<UvTransform>>,
    /// Each mesh's slot in `model.shared`, if nodes share it.
    shared_of: Vec<Option<usize>>,
    /// The shared mesh being read (None: the placed one), and which have been.
    into: Option<usize>,
    read: Vec<bool>,
}

impl Walk<'_> {
    fn node(&mut self, node: &gltf::Node, parent: DMat4) -> Result<(), Problem> {
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            match self.shared_of[mesh.index()] {
                Some(slot) => {
                    // Read once, untransformed, at its first placement; placed by each node.
                    if !self.read[slot] {
                        self.read[slot] = true;
                        self.into = Some(slot);
                        for p in mesh.primitives() {
                            self.primitive(&mesh, &p, DMat4::IDENTITY)?;
                        }
                        self.into = None;
                    }
                    self.model.instances.push((slot, world));
                }
                None => {
                    for p in mesh.primitives() {
                        self.primitive(&mesh, &p, world)?;
                    }
                }
            }
        }
        if let Some(camera) = node.camera() {
            self.camera(&camera, world);
        }
        if let Some(light) = node.light() {
            self.light(&light, world);
        }
        for child in node.children() {
            self.node(&child, world)?;
        }
        Ok(())
    }

    fn camera(&mut self, camera: &gltf::Camera, world: DMat4) {
        let gltf::camera::Projection::Perspective(p) = camera.projection() else {
            self.warnings.insert("orthographic cameras are not modelled: skipped".into());
            return;
        };
        self.model.cameras.push(GltfCamera {
            position: world.transform_point3(DVec3::ZERO),
            forward: world.transform_vector3(DVec3::NEG_Z).normalize_or_zero(),
            up: world.transform_vector3(DVec3::Y).normalize_or_zero(),
            yfov_degrees: (p.yfov() as f64).to_degrees(),
            aspect: p.aspect_ratio().map(f64::from),
        });
    }

    fn light(&mut self, light: &gltf::khr_lights_punctual::Light, world: DMat4) {
        use gltf::khr_lights_punctual::Kind;
        let kind = match light.kind() {
            Kind::Directional => super::LightKind::Directional(world.transform_vector3(DVec3::NEG_Z).normalize_or_zero()),
            Kind::Point => super::LightKind::Point(world.transform_point3(DVec3::ZERO)),
            Kind::Spot { .. } => {
                self.warnings.insert("spot lights are lit as point lights (no cone)".into());
                super::LightKind::Point(world.transform_point3(DVec3::ZERO))
            }
        };
        let c = light.color();
        let color = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64);
        self.model.lights.push(GltfLight { kind, color, intensity: light.intensity() as f64 });
    }

    // Long: one primitive read whole (mode, attributes, indices, transform), each step short.
    fn primitive(&mut self, mesh: &gltf::Mesh, p: &gltf::Primitive, world: DMat4) -> Result<(), Problem> {
        use gltf::mesh::Mode;
        let at = format!("meshes[{}].primitives[{}]", mesh.index(), p.index());
        if matches!(p.mode(), Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip) {
            self.warnings.insert("points and lines are not modelled: skipped".into());
            return Ok(());
        }
        let Some(positions) = p.get(&gltf::Semantic::Positions) else {
            self.warnings.insert("a primitive without POSITION: skipped".into());
            return Ok(());
        };
        for (name, a) in p.attributes().map(|(s, a)| (s.to_string(), a)).chain(p.indices().map(|a| ("indices".to_string(), a))) {
            check_accessor(&a, self.buffers).map_err(|e| format!("`{at}` {name}: `accessors[{}]` {e}", a.index()))?;
        }
        let buffers = self.buffers;
        let reader = p.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let read_err = |what: &str, a: &gltf::Accessor| format!("`{at}` {what}: `accessors[{}]` cannot be read", a.index());
        let points: Vec<[f32; 3]> = reader.read_positions().ok_or_else(|| read_err("POSITION", &positions))?.collect();
        let n = points.len();
        let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(Iterator::collect);
        let uvs: Option<Vec<[f32; 2]>> = reader.read_tex_coords(0).map(|t| t.into_f32().collect());
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if let Some(bad) = indices.iter().find(|i| **i as usize >= n) {
            return Err(format!("`{at}`: index {bad} is past its {n} vertices").into());
        }
        if normals.as_ref().is_some_and(|v| v.len() != n) || uvs.as_ref().is_some_and(|v| v.len() != n) {
            return Err(format!("`{at}`: its attributes have different counts").into());
        }
        let corners = triangles_of(p.mode(), &indices);
        let material = p.material().index();
        let uv_map = material.and_then(|m| self.uv_transforms.get(m).copied().flatten());
        let attributes = Attributes { points: &points, normals: normals.as_deref(), uvs: uvs.as_deref() };
        self.push(&at, world, &attributes, &corners, (material, uv_map));
        Ok(())
    }

    /// The primitive's vertices placed by `world` (normals by its inverse transpose, uvs
    /// flipped to OBJ's bottom-up after the texture transform) and its triangles, wound the
    /// other way where `world` mirrors.
    fn push(
        &mut self,
        at: &str,
        world: DMat4,
        attributes: &Attributes,
        corners: &[[u32; 3]],
        (material, uv_map): (Option<usize>, Option<UvTransform>),
    ) {
        let Attributes { points, normals, uvs } = *attributes;
        let (mesh, origins) = match self.into {
            Some(slot) => {
                let part = &mut self.model.shared[slot];
                (&mut part.mesh, &mut part.vertex_origins)
            }
            None => (&mut self.model.mesh, &mut self.model.vertex_origins),
        };
        let first = mesh.positions.len();
        origins.push((first, at.to_string()));
        let linear = DMat3::from_mat4(world);
        let normal_matrix = linear.inverse().transpose();
        mesh.positions.extend(points.iter().map(|p| world.transform_point3(DVec3::from_array(p.map(f64::from)))));
        mesh.position_lines.extend(std::iter::repeat_n(0, points.len()));
        let first_normal = mesh.normals.len();
        if let Some(ns) = normals {
            mesh.normals.extend(ns.iter().map(|n| (normal_matrix * DVec3::from_array(n.map(f64::from))).normalize_or_zero()));
        }
        let order: [usize; 3] = if linear.determinant() < 0.0 { [0, 2, 1] } else { [0, 1, 2] };
        let first_uv = mesh.uvs.len();
        if let Some(ts) = uvs {
            mesh.uvs.extend(ts.iter().map(|t| gltf_uv([t[0] as f64, t[1] as f64], uv_map)));
        }
        for c in corners {
            let c = order.map(|k| c[k] as usize);
            let position = c.map(|i| first + i);
            // Without NORMAL, glTF's shading is flat: each triangle gets its face's normal.
            let normal = match normals {
                Some(_) => c.map(|i| Some(first_normal + i)),
                None => {
                    let [a, b, d] = position.map(|i| mesh.positions[i]);
                    mesh.normals.push((b - a).cross(d - a).normalize_or_zero());
                    [Some(mesh.normals.len() - 1); 3]
                }
            };
            mesh.triangles.push(ObjTriangle { position, uv: c.map(|i| uvs.map(|_| first_uv + i)), normal, material });
        }
    }
}

/// A glTF uv (origin at the image's top-left) after its texture transform, as OBJ's (origin at
/// the bottom-left): v flipped.
fn gltf_uv(uv: [f64; 2], transform: Option<UvTransform>) -> DVec2 {
    let [mut u, mut v] = uv;
    if let Some(t) = transform {
        // KHR_texture_transform: scale, then rotate, then offset.
        let (su, sv) = (u * t.scale[0], v * t.scale[1]);
        let (s, c) = t.rotation.sin_cos();
        (u, v) = (c * su + s * sv + t.offset[0], -s * su + c * sv + t.offset[1]);
    }
    DVec2::new(u, 1.0 - v)
}

/// Corner triples of TRIANGLES, TRIANGLE_STRIP (alternate ones turned, so all wind alike) or
/// TRIANGLE_FAN indices.
fn triangles_of(mode: gltf::mesh::Mode, ix: &[u32]) -> Vec<[u32; 3]> {
    use gltf::mesh::Mode;
    match mode {
        Mode::TriangleStrip => (2..ix.len())
            .map(|k| if k % 2 == 0 { [ix[k - 2], ix[k - 1], ix[k]] } else { [ix[k - 1], ix[k - 2], ix[k]] })
            .collect(),
        Mode::TriangleFan => (2..ix.len()).map(|k| [ix[0], ix[k - 1], ix[k]]).collect(),
        _ => ix.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}

/// Whether the accessor's elements (and its sparse indices and values) lie within the bytes of
/// their buffer views, and the views within their buffers.
fn check_accessor(a: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<(), Problem> {
    let size = a.size();
    let span = |count: usize, stride: usize, elem: usize| {
        count.checked_sub(1).map_or(Some(0), |c| c.checked_mul(stride)?.checked_add(elem))
    };
    if let Some(view) = a.view() {
        let bytes = view_bytes(&view, buffers)
            .ok_or_else(|| format!("reads `bufferViews[{}]`, which reaches past its buffer", view.index()))?;
        let stride = view.stride().unwrap_or(size);
        let end = span(a.count(), stride, size).and_then(|s| s.checked_add(a.offset()));
        if end.is_none_or(|e| e > bytes.len()) {
            return Err(format!("reaches past the end of `bufferViews[{}]`", view.index()).into());
        }
    }
    if let Some(s) = a.sparse() {
        let (iv, vv) = (s.indices().view(), s.values().view());
        let ib = view_bytes(&iv, buffers).ok_or("has sparse indices past their buffer")?;
        let vb = view_bytes(&vv, buffers).ok_or("has sparse values past their buffer")?;
        let i_end = span(s.count(), s.indices().index_type().size(), s.indices().index_type().size())
            .and_then(|e| e.checked_add(s.indices().offset()));
        let v_end = span(s.count(), size, size).and_then(|e| e.checked_add(s.values().offset()));
        if i_end.is_none_or(|e| e > ib.len()) || v_end.is_none_or(|e| e > vb.len()) || s.count() > a.count() {
            return Err("has sparse indices or values past their views".into());
        }
    }
    Ok(())
}
