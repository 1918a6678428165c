//! Scene files (TOML) to a validated [`Scene`]: every problem is an error at a line and column.

mod primitives;
mod settings;
mod solids;

use super::assets::{load_texture, Assets, SHOWCASE_ASSETS, SHOWCASE_TOML};
use super::schema::*;
use super::*;
use crate::limits::{MAX_COORD, MAX_FACTOR};
use std::ops::Range;
use std::path::Path;

/// The showcase scene, compiled into the binary (what `gpurt render` draws without a file).
pub fn showcase() -> Result<Scene, SceneError> {
    parse(SHOWCASE_TOML, "scenes/showcase.toml", &Assets::Embedded(SHOWCASE_ASSETS))
}

/// Reads and validates a scene file (TOML, or a glTF file as a scene of its own:
/// `model::load_gltf_scene`); textures are read relative to its directory.
pub fn load_file(path: &Path) -> Result<Scene, SceneError> {
    if super::model::is_gltf(path) {
        return super::model::load_gltf_scene(path);
    }
    let shown = crate::console::shown(path);
    let text = crate::limits::read_text(path, crate::limits::MAX_SCENE_BYTES).map_err(|e| SceneError {
        file: shown.clone(),
        line: 0,
        column: 0,
        message: format!("scene file: {e}"),
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse(&text, &shown, &Assets::Dir(dir))
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> SceneError {
        let (line, column) = line_col(self.text, span.start);
        SceneError { file: self.file.to_string(), line, column, message: message.into() }
    }

    fn vec3(&self, v: &S<[f64; 3]>, field: &str) -> Result<DVec3, SceneError> {
        if v.get_ref().iter().any(|c| !c.is_finite()) {
            return Err(self.err(v.span(), format!("`{field}` must be finite, got {:?}", v.get_ref())));
        }
        Ok(DVec3::from_array(*v.get_ref()))
    }

    /// A position: finite and within ±MAX_COORD, so f32 can trace it camera-relative.
    fn coord(&self, v: &S<[f64; 3]>, field: &str) -> Result<DVec3, SceneError> {
        let p = self.vec3(v, field)?;
        if p.abs().max_element() > MAX_COORD {
            return Err(self.err(
                v.span(),
                format!("`{field}` is out of range: {:?} (positions are limited to ±{MAX_COORD:e})", v.get_ref()),
            ));
        }
        Ok(p)
    }

    fn color(&self, v: &Option<S<[f64; 3]>>, field: &str, default: DVec3) -> Result<DVec3, SceneError> {
        let Some(v) = v else { return Ok(default) };
        let c = self.vec3(v, field)?;
        if c.min_element() < 0.0 {
            return Err(self.err(v.span(), format!("`{field}` must not be negative, got {:?}", v.get_ref())));
        }
        if c.max_element() > MAX_FACTOR {
            return Err(self.err(v.span(), format!("`{field}` is out of range: {:?} (at most {MAX_FACTOR:e})", v.get_ref())));
        }
        Ok(c)
    }

    /// A finite number within ±MAX_FACTOR (so products of two stay finite in f32).
    fn number(&self, v: &Option<S<f64>>, field: &str, default: f64) -> Result<f64, SceneError> {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        if !x.is_finite() {
            return Err(self.err(v.span(), format!("`{field}` must be finite, got {x}")));
        }
        if x.abs() > MAX_FACTOR {
            return Err(self.err(v.span(), format!("`{field}` is out of range: {x:e} (at most {MAX_FACTOR:e})")));
        }
        Ok(x)
    }

    /// A direction of any length but zero, made unit.
    fn unit(&self, v: &S<[f64; 3]>, field: &str) -> Result<DVec3, SceneError> {
        // Scaled first, so neither a huge nor a tiny (but not zero) vector over- or underflows.
        let d = self.vec3(v, field)?;
        let d = (d / d.abs().max_element()).normalize();
        if !d.is_finite() {
            return Err(self.err(v.span(), format!("`{field}` must not be zero, got {:?}", v.get_ref())));
        }
        Ok(d)
    }

    /// An optional number that must be positive where given.
    fn positive(&self, v: &Option<S<f64>>, field: &str) -> Result<Option<f64>, SceneError> {
        let Some(s) = v else { return Ok(None) };
        let x = self.number(v, field, 1.0)?;
        if x <= 0.0 {
            return Err(self.err(s.span(), format!("`{field}` must be positive, got {x}")));
        }
        Ok(Some(x))
    }

    fn non_negative(&self, v: &Option<S<f64>>, field: &str, default: f64) -> Result<f64, SceneError> {
        let x = self.number(v, field, default)?;
        match v {
            Some(s) if x < 0.0 => Err(self.err(s.span(), format!("`{field}` must not be negative, got {x}"))),
            _ => Ok(x),
        }
    }
}

fn line_col(text: &str, offset: usize) -> (u32, u32) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() as u32 + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) as u32 + 1;
    (line, column)
}

/// A closed solid that a point can be inside of, for `enclosed`: its field, its kind's name and
/// material, and whether a point lies strictly inside it.
struct Solid<'a> {
    field: String,
    kind: &'static str,
    material_ix: usize,
    inside: Box<dyn Fn(DVec3) -> bool + 'a>,
}

/// The closed solids: spheres, boxes and capped cylinders (an open tube has no inside).
fn solids<'a>(spheres: &'a [Sphere], boxes: &'a [Cuboid], cylinders: &'a [Cylinder]) -> Vec<Solid<'a>> {
    let mut out: Vec<Solid> = Vec::new();
    for (i, s) in spheres.iter().enumerate() {
        let inside = Box::new(move |p: DVec3| (p - s.center).length() < s.radius);
        out.push(Solid { field: format!("spheres[{i}]"), kind: "sphere", material_ix: s.material_ix, inside });
    }
    for (i, b) in boxes.iter().enumerate() {
        let inside = Box::new(move |p: DVec3| {
            let d = p - b.center;
            DVec3::new(d.dot(b.axes[0]), d.dot(b.axes[1]), d.dot(b.axes[2])).abs().cmplt(b.half).all()
        });
        out.push(Solid { field: format!("boxes[{i}]"), kind: "box", material_ix: b.material_ix, inside });
    }
    for (i, c) in cylinders.iter().enumerate().filter(|(_, c)| !c.open) {
        let inside = Box::new(move |p: DVec3| {
            let d = p - c.base;
            let h = d.dot(c.axis);
            h > 0.0 && h < c.length && (d - c.axis * h).length() < c.radius
        });
        out.push(Solid { field: format!("cylinders[{i}]"), kind: "cylinder", material_ix: c.material_ix, inside });
    }
    out
}

/// Warnings for a light (an area light's centre) inside a closed solid (shadow rays stop at every surface, glass
/// included, so it lights nothing outside: a lamp in a glass globe) and for a camera inside an
/// opaque one (it sees the inside, one colour). Spheres, boxes and capped cylinders only: a mesh
/// or polygons have no inside that is cheap to know.
fn enclosed(
    camera: &Camera,
    lights: &[Light],
    solids: &[Solid],
    materials: &[Material],
    names: &[&str],
    file: &str,
) -> Vec<String> {
    let mut out = Vec::new();
    for s in solids {
        let name = names.get(s.material_ix).copied().unwrap_or("?");
        let seen_from_inside = (s.inside)(camera.position);
        for (k, l) in lights.iter().enumerate() {
            // With the camera inside too, lighting the inside is the point (mirror_inside).
            if !seen_from_inside && l.kind.center().is_some_and(|p| (s.inside)(p)) {
                out.push(format!(
                    "{file}: lights[{k}] is inside {} (material `{name}`): shadow rays stop at its surface (glass too), so it lights nothing outside it",
                    s.field
                ));
            }
        }
        // A plain (not mirror, not glass) inside shows its own shading and nothing else.
        let plain = materials.get(s.material_ix).is_some_and(|m| m.kind == MaterialKind::Phong && m.reflect == 0.0);
        if plain && seen_from_inside {
            out.push(format!(
                "{file}: the camera is inside {} (material `{name}`, opaque): it sees only the {}'s inside",
                s.field, s.kind
            ));
        }
    }
    out
}

/// Warnings of one kind listed one by one before the rest go as a count.
const MAX_LISTED_WARNINGS: usize = 5;

/// Whether the camera is behind the plane through `point` with `normal` of a textured flat
/// primitive, so it sees it only from its back (the side its normal points away from) and the
/// texture reads mirrored there.
fn textured_back(camera: &Camera, point: DVec3, normal: DVec3, material_ix: usize, materials: &[Material]) -> bool {
    let textured = materials.get(material_ix).is_some_and(|m| m.kind == MaterialKind::Phong && m.texture_ix.is_some());
    textured && (camera.position - point).dot(normal) < 0.0
}

/// A textured flat primitive seen only from its back: its field (`polygons[3]`), line, material
/// and what its normal is.
struct Back {
    field: String,
    line: u32,
    material_ix: usize,
    normal_is: &'static str,
}

/// The warnings for flat primitives seen from their back.
fn back_warnings(backs: &[Back], names: &[&str], file: &str) -> Vec<String> {
    let mut out: Vec<String> = backs
        .iter()
        .take(MAX_LISTED_WARNINGS)
        .map(|b| {
            let name = names.get(b.material_ix).copied().unwrap_or("?");
            format!(
                "{file}:{}: the camera sees {} (material `{name}`, textured) only from its back: {} points away from the camera, so the texture reads mirrored",
                b.line, b.field, b.normal_is
            )
        })
        .collect();
    if backs.len() > MAX_LISTED_WARNINGS {
        out.push(format!("{file}: {} more textured primitives are seen only from their back", backs.len() - MAX_LISTED_WARNINGS));
    }
    out
}

/// The byte offset where each line starts, for many offsets' line numbers in one pass.
struct LineStarts(Vec<usize>);

impl LineStarts {
    fn new(text: &str) -> LineStarts {
        LineStarts(std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect())
    }

    /// The 1-based line of byte `offset` (as `line_col` counts).
    fn line(&self, offset: usize) -> u32 {
        self.0.partition_point(|&start| start <= offset) as u32
    }
}

/// Names longer than this get no "did you mean" hint: the edit distance is quadratic in length.
const MAX_HINT_LEN: usize = 64;

/// The candidate closest to `word`, if it is close enough to be a likely typo.
pub(crate) fn closest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    if word.len() > MAX_HINT_LEN {
        return None;
    }
    candidates
        .into_iter()
        .filter(|c| c.len() <= MAX_HINT_LEN)
        .map(|c| (strsim::levenshtein(word, c), c))
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 2).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// A TOML header line's table name: `[[spheres]] # x` -> `spheres`.
fn table_name(line: &str) -> Option<&str> {
    line.trim().trim_start_matches('[').split(']').next().map(str::trim)
}

/// The start of the line holding byte `offset` of `text`, and that line.
fn line_at(text: &str, offset: usize) -> (usize, &str) {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    (line_start, text[line_start..].lines().next().unwrap_or(""))
}

/// The dotted path of the key whose value holds byte `offset` of a scene text
/// (`spheres[2].radius`), from the line's key and the table header above it.
fn field_at(text: &str, offset: usize) -> Option<String> {
    let (line_start, line) = line_at(text, offset);
    let key = line.split_once('=')?.0.trim().trim_matches('"').to_string();
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let above = &text[..line_start];
    let Some(header) = above.lines().rev().map(str::trim).find(|l| l.starts_with('[')) else { return Some(key) };
    let name = table_name(header)?;
    if !header.starts_with("[[") {
        return Some(format!("{name}.{key}"));
    }
    let index = above.lines().filter(|l| l.trim().starts_with("[[") && table_name(l) == Some(name)).count();
    Some(format!("{name}[{}].{key}", index.saturating_sub(1)))
}

/// serde names only the type for a table written in the other shape (`[[materials]]` for the
/// table of named materials, `[lights]` for the list of lights): say which shape to write.
fn table_shape(text: &str, offset: usize, message: &str) -> Option<String> {
    let line = line_at(text, offset).1.trim();
    let name = table_name(line)?;
    if line.starts_with("[[") && message.contains("expected a map") {
        return Some(format!(
            "`[[{name}]]` starts a list, but `{name}` is a table of named entries: write `[{name}.NAME]` for each"
        ));
    }
    if line.starts_with('[') && !line.starts_with("[[") && message.contains("expected a sequence") {
        return Some(format!("`[{name}]` starts one table, but `{name}` is a list: write `[[{name}]]` for each entry"));
    }
    None
}

fn hint(word: &str, candidates: &[&str]) -> String {
    match closest(word, candidates.iter().copied()) {
        Some(c) => format!("; did you mean `{c}`?"),
        None => String::new(),
    }
}

/// Adds a "did you mean" to serde's unknown-field message.
fn explain_toml_error(message: &str) -> String {
    let message = message.trim_end();
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return message.to_string();
    };
    let Some((field, expected)) = rest.split_once('`') else {
        return message.to_string();
    };
    let candidates: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    format!("{message}{}", hint(field, &candidates))
}

/// Parses and validates scene text; `file` names it in errors, `assets` resolves its paths.
pub fn parse(text: &str, file: &str, assets: &Assets) -> Result<Scene, SceneError> {
    let ctx = Ctx { file, text };
    let raw = parse_toml(&ctx)?;
    let camera = settings::parse_camera(&ctx, &raw.camera)?;
    let render = settings::parse_render(&ctx, &raw.render)?;
    let lights = settings::parse_lights(&ctx, &raw.lights)?;
    // One pass over the text for every warning's line (a scan from the start per unused texture
    // took 12 s for 40,000 of them).
    let lines = LineStarts::new(text);
    let mut warnings = Vec::new();
    let mut texels_left = crate::limits::MAX_TEXELS;
    let mut textures = load_textures(&ctx, &raw, assets, &lines, &mut warnings, &mut texels_left)?;
    let declared: Vec<&str> = raw.textures.keys().map(String::as_str).collect();
    let loaded: std::collections::HashMap<&str, usize> = textures.iter().enumerate().map(|(i, t)| (t.name.as_str(), i)).collect();
    let mut materials = Vec::new();
    for (name, m) in &raw.materials {
        materials.push(build_material(&ctx, name, m, &loaded, &declared)?);
    }
    // After the materials: the panorama is no texture a material may name.
    let environment = load_environment(&ctx, &raw.render, assets, &mut textures, &mut texels_left)?;
    let material_names: Vec<&str> = raw.materials.keys().map(String::as_str).collect();
    let material_lookup: std::collections::HashMap<&str, usize> =
        material_names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let material_ix = |m: &S<String>| -> Result<usize, SceneError> {
        material_lookup.get(m.get_ref().as_str()).copied().ok_or_else(|| {
            let known = if material_names.is_empty() {
                " (the scene defines no [materials])".to_string()
            } else {
                hint(m.get_ref(), &material_names)
            };
            ctx.err(m.span(), format!("unknown material `{}`{known}", m.get_ref()))
        })
    };
    let spheres = primitives::parse_spheres(&ctx, &raw.spheres, &material_ix)?;
    let mut backs = Vec::new();
    let polygons = primitives::parse_polygons(&ctx, &raw.polygons, &material_ix, &lines, &mut backs, (&camera, &materials))?;
    let discs = primitives::parse_discs(&ctx, &raw.discs, &material_ix, &lines, &mut backs, (&camera, &materials))?;
    let planes = primitives::parse_planes(&ctx, &raw.planes, &material_ix, &lines, &mut backs, (&camera, &materials))?;
    let boxes = solids::parse_boxes(&ctx, &raw.boxes, &material_ix)?;
    let cylinders = solids::parse_cylinders(&ctx, &raw.cylinders, &material_ix)?;
    warnings.extend(back_warnings(&backs, &material_names, file));

    warnings.extend(enclosed(&camera, &lights, &solids(&spheres, &boxes, &cylinders), &materials, &material_names, file));
    let mut scene = Scene {
        camera,
        render,
        lights,
        textures,
        materials,
        spheres,
        polygons,
        discs,
        triangles: Vec::new(),
        planes,
        boxes,
        cylinders,
        warnings,
        mesh_files: Vec::new(),
        meshes: Vec::new(),
        shared_meshes: Vec::new(),
        instances: Vec::new(),
        environment,
    };
    let overrides = |list: &[S<super::schema::RawMesh>]| -> Result<Vec<Option<usize>>, SceneError> {
        list.iter().map(|m| m.get_ref().material.as_ref().map(&material_ix).transpose()).collect()
    };
    let (mesh_materials, gltf_materials) = (overrides(&raw.meshes)?, overrides(&raw.gltf)?);
    add_meshes(&mut scene, (&raw, &mesh_materials, &gltf_materials), &material_ix, assets, &mut texels_left, &|span, msg| {
        ctx.err(span, msg)
    })?;
    Ok(scene)
}

/// `[[meshes]]` and `[[gltf]]` into the scene, each with its material override, and the glTF
/// files' lights (on gpurt's scale: `gltf::scene_lights`).
fn add_meshes(
    scene: &mut Scene,
    (raw, mesh_materials, gltf_materials): (&RawScene, &[Option<usize>], &[Option<usize>]),
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
    assets: &Assets,
    texels_left: &mut u64,
    err: &dyn Fn(std::ops::Range<usize>, String) -> SceneError,
) -> Result<(), SceneError> {
    let shared = super::instances::shared_names((&raw.meshes, &raw.gltf), &raw.instances, err)?;
    // A file that several entries place alike is read and stored once (`instances::repeats`).
    let repeats = super::instances::repeats(&raw.meshes);
    let mut stored = vec![None; raw.meshes.len()];
    for (i, (m, material_ix)) in raw.meshes.iter().zip(mesh_materials).enumerate() {
        let (field, first) = (format!("meshes[{i}]"), scene.triangles.len());
        let Some(g) = repeats[i] else {
            super::mesh::add_mesh(scene, m.get_ref(), (i, false), *material_ix, assets, texels_left, err)?;
            super::instances::share_placed(scene, m.get_ref(), &field, first, &shared);
            continue;
        };
        if g == i {
            super::mesh::add_mesh(scene, m.get_ref(), (i, true), *material_ix, assets, texels_left, err)?;
            // Its report lines are its placements'.
            scene.meshes.pop();
            stored[g] = Some(super::instances::store(scene, first, m.get_ref().file.get_ref().clone(), false));
        }
        let mesh_ix = stored[g].unwrap_or_default();
        super::instances::place_repeat(scene, m.get_ref(), &field, mesh_ix, err)?;
    }
    let mut file_lights = Vec::new();
    for (i, (m, material_ix)) in raw.gltf.iter().zip(gltf_materials).enumerate() {
        let first = scene.triangles.len();
        file_lights.extend(super::mesh::add_gltf(scene, m.get_ref(), i, *material_ix, assets, texels_left, err)?);
        super::instances::share_placed(scene, m.get_ref(), &format!("gltf[{i}]"), first, &shared);
    }
    super::instances::add_instances(scene, &raw.instances, material_ix, err)?;
    super::instances::prune(scene);
    if !file_lights.is_empty() {
        let centre = scene.placed_centre();
        scene.lights.extend(super::gltf::scene_lights(&file_lights, centre));
    }
    Ok(())
}

/// The scene text as TOML in gpurt's schema; an error names the field where serde names a type.
fn parse_toml(ctx: &Ctx) -> Result<RawScene, SceneError> {
    let text = ctx.text;
    toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let message = explain_toml_error(e.message());
        // serde names the type it wanted, not the field: name the field too.
        let message = match (field_at(text, span.start), table_shape(text, span.start, &message)) {
            (_, Some(shape)) => shape,
            (Some(field), None) if message.starts_with("invalid ") => format!("`{field}`: {message}"),
            _ => message,
        };
        ctx.err(span, message)
    })
}

/// `[render] environment` (read and decoded within the texel budget, added to `textures`) and
/// its rotation and intensity, which mean nothing without it.
fn load_environment(
    ctx: &Ctx,
    raw: &Option<S<super::schema::RawRender>>,
    assets: &Assets,
    textures: &mut Vec<super::Texture>,
    texels_left: &mut u64,
) -> Result<Option<super::Environment>, SceneError> {
    let Some(r) = raw.as_ref().map(|r| r.get_ref()) else { return Ok(None) };
    let Some(file) = &r.environment else {
        if let Some(k) = r.environment_rotate.as_ref().or(r.environment_intensity.as_ref()) {
            return Err(ctx.err(k.span(), "`render.environment_rotate` and `environment_intensity` need `render.environment`"));
        }
        return Ok(None);
    };
    let rotate = ctx.number(&r.environment_rotate, "render.environment_rotate", 0.0)?;
    let intensity = ctx.non_negative(&r.environment_intensity, "render.environment_intensity", 1.0)?;
    let texture =
        super::assets::load_environment(file.get_ref(), assets, texels_left).map_err(|e| ctx.err(file.span(), e.to_string()))?;
    textures.push(texture);
    Ok(Some(super::Environment { file: file.get_ref().clone(), texture_ix: textures.len() - 1, rotate, intensity }))
}

/// The textures some material names, read and decoded within one texel budget checked from the
/// image headers before any decoding; the others are warned of (the first few by name and
/// line, the rest as a count: 40,000 were 40,000 lines).
fn load_textures(
    ctx: &Ctx,
    raw: &RawScene,
    assets: &Assets,
    lines: &LineStarts,
    warnings: &mut Vec<String>,
    texels_left: &mut u64,
) -> Result<Vec<Texture>, SceneError> {
    let file = ctx.file;
    let named: std::collections::BTreeSet<&str> =
        raw.materials.values().filter_map(|m| m.get_ref().texture.as_ref().map(|t| t.get_ref().as_str())).collect();
    let mut textures = Vec::new();
    let mut unused = 0usize;
    for (name, path) in &raw.textures {
        if !named.contains(name.as_str()) {
            unused += 1;
            if unused <= MAX_LISTED_WARNINGS {
                let line = lines.line(path.span().start);
                warnings.push(format!("{file}:{line}: texture `{name}` is used by no material: not read"));
            }
            continue;
        }
        textures.push(load_texture(name, path.get_ref(), assets, texels_left).map_err(|e| ctx.err(path.span(), e.to_string()))?);
    }
    if unused > MAX_LISTED_WARNINGS {
        warnings.push(format!("{file}: {} more textures are used by no material: not read", unused - MAX_LISTED_WARNINGS));
    }
    Ok(textures)
}

fn positive_int(ctx: &Ctx, v: &S<u32>, field: &str, max: u32) -> Result<u32, SceneError> {
    match *v.get_ref() {
        0 => Err(ctx.err(v.span(), format!("`{field}` must be at least 1"))),
        n if n > max => Err(ctx.err(v.span(), format!("`{field}` must be at most {max}, got {n}"))),
        n => Ok(n),
    }
}

const MATERIAL_TYPES: &[&str] = &["phong", "mirror", "glass"];

/// `textures`: each loaded texture's index by name; `declared` every name the scene gives.
fn build_material(
    ctx: &Ctx,
    name: &str,
    m: &S<RawMaterial>,
    textures: &std::collections::HashMap<&str, usize>,
    declared: &[&str],
) -> Result<Material, SceneError> {
    let r = m.get_ref();
    let field = format!("materials.{name}");
    let kind = material_kind(ctx, r, &field)?;
    let texture_ix = match &r.texture {
        Some(t) => Some(textures.get(t.get_ref().as_str()).copied().ok_or_else(|| {
            ctx.err(t.span(), format!("unknown texture `{}` in `{field}.texture`{}", t.get_ref(), hint(t.get_ref(), declared)))
        })?),
        None => None,
    };
    let d = Material::defaults(kind);
    let reflect = ctx.non_negative(&r.reflect, &format!("{field}.reflect"), d.reflect)?;
    if let (Some(s), true) = (&r.reflect, reflect > 1.0) {
        return Err(ctx.err(s.span(), format!("`{field}.reflect` must be in [0, 1], got {reflect}")));
    }
    let ior = ctx.number(&r.ior, &format!("{field}.ior"), d.ior)?;
    if let (Some(s), true) = (&r.ior, ior <= 0.0) {
        return Err(ctx.err(s.span(), format!("`{field}.ior` must be positive, got {ior}")));
    }
    let color = ctx.color(&r.color, &format!("{field}.color"), d.color)?;
    if let (Some(c), true) = (&r.color, kind != MaterialKind::Phong && color.max_element() > 1.0) {
        return Err(ctx.err(
            c.span(),
            format!(
                "`{field}.color` of a {} material is a reflectance and must be at most 1, got {:?}",
                r.kind.get_ref(),
                c.get_ref()
            ),
        ));
    }
    Ok(Material {
        name: name.to_string(),
        kind,
        color,
        texture_ix,
        ka: ctx.non_negative(&r.ka, &format!("{field}.ka"), d.ka)?,
        kd: ctx.non_negative(&r.kd, &format!("{field}.kd"), d.kd)?,
        ks: ctx.non_negative(&r.ks, &format!("{field}.ks"), d.ks)?,
        shininess: ctx.non_negative(&r.shininess, &format!("{field}.shininess"), d.shininess)?,
        reflect,
        ior,
    })
}

/// A material's `type`, and every key it gives checked to apply to that type.
fn material_kind(ctx: &Ctx, r: &RawMaterial, field: &str) -> Result<MaterialKind, SceneError> {
    let kind = match r.kind.get_ref().as_str() {
        "phong" => MaterialKind::Phong,
        "mirror" => MaterialKind::Mirror,
        "glass" => MaterialKind::Glass,
        other => {
            return Err(ctx.err(
                r.kind.span(),
                format!(
                    "`{field}.type` must be \"phong\", \"mirror\" or \"glass\", got \"{other}\"{}",
                    hint(other, MATERIAL_TYPES)
                ),
            ))
        }
    };
    let allowed: &[&str] = match kind {
        MaterialKind::Phong => &["color", "texture", "ka", "kd", "ks", "shininess", "reflect"],
        MaterialKind::Mirror => &["color", "ks", "shininess"],
        MaterialKind::Glass => &["color", "ior", "ks", "shininess"],
    };
    let given: [(&str, Option<Range<usize>>); 8] = [
        ("color", r.color.as_ref().map(|s| s.span())),
        ("texture", r.texture.as_ref().map(|s| s.span())),
        ("ka", r.ka.as_ref().map(|s| s.span())),
        ("kd", r.kd.as_ref().map(|s| s.span())),
        ("ks", r.ks.as_ref().map(|s| s.span())),
        ("shininess", r.shininess.as_ref().map(|s| s.span())),
        ("reflect", r.reflect.as_ref().map(|s| s.span())),
        ("ior", r.ior.as_ref().map(|s| s.span())),
    ];
    for (key, span) in given {
        if let Some(span) = span {
            if !allowed.contains(&key) {
                return Err(ctx.err(
                    span,
                    format!(
                        "`{field}.{key}` does not apply to a {} material (it takes {})",
                        r.kind.get_ref(),
                        allowed.join(", ")
                    ),
                ));
            }
        }
    }
    Ok(kind)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_key_hints() {
        assert_eq!(closest("colr", ["color", "ka", "kd"]), Some("color"));
        assert_eq!(closest("zzzzzz", ["color", "ka"]), None);
        let m = explain_toml_error("unknown field `radus`, expected one of `center`, `radius`, `material`");
        assert!(m.ends_with("did you mean `radius`?"), "{m}");
    }

    #[test]
    fn fields_of_offsets() {
        let text = "[camera]\nfov = 1\n[[spheres]]\nradius = 1\n[[spheres]]\nradius = \"big\"\n[materials.m]\nks = 1\n";
        let at = |needle: &str| field_at(text, text.find(needle).unwrap());
        assert_eq!(at("1\n[[").as_deref(), Some("camera.fov"));
        assert_eq!(at("\"big\"").as_deref(), Some("spheres[1].radius"));
        assert_eq!(at("1\n[[spheres]]\nradius = \"").as_deref(), Some("spheres[0].radius"));
        assert_eq!(at("ks = 1").map(|_| ()), Some(()));
        assert_eq!(field_at(text, text.find("ks").unwrap()).as_deref(), Some("materials.m.ks"));
    }

    #[test]
    fn line_and_column() {
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("x", 0), (1, 1));
        let text = "a\nbc\n\nd";
        let lines = LineStarts::new(text);
        for offset in 0..=text.len() {
            assert_eq!(lines.line(offset), line_col(text, offset).0, "offset {offset}");
        }
    }

    #[test]
    fn a_lamp_in_a_globe_and_a_camera_in_a_ball_are_warned_of() {
        let text = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[[lights]]\nposition = [0, 0, 0]\n\
                    [materials.glass]\ntype = \"glass\"\n[materials.m]\ntype = \"phong\"\n\
                    [[spheres]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"glass\"\n\
                    [[spheres]]\ncenter = [0, 0, -4]\nradius = 0.5\nmaterial = \"m\"\n";
        let scene = parse(text, "s.toml", &Assets::Dir(std::path::PathBuf::new())).unwrap();
        let w = scene.warnings.join("\n");
        assert!(w.contains("lights[0] is inside spheres[0] (material `glass`)"), "{w}");
        assert!(w.contains("the camera is inside spheres[1] (material `m`, opaque)"), "{w}");
        assert_eq!(scene.warnings.len(), 2, "{w}");
        // Boxes (turned, in their own frame) and capped cylinders have an inside too; open
        // tubes do not.
        let solids = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[[lights]]\nposition = [5, 0.2, 0]\n\
                      [[lights]]\nposition = [0, 5, 0.1]\n[materials.glass]\ntype = \"glass\"\n[materials.m]\ntype = \"phong\"\n\
                      [[boxes]]\ncenter = [0, 0, 0]\nsize = [2, 1, 0.5]\nrotate = [0, 90, 0]\ntranslate = [5, 0, 0]\nmaterial = \"glass\"\n\
                      [[cylinders]]\nbase = [0, 4, 0]\ncap = [0, 6, 0]\nradius = 0.5\nmaterial = \"glass\"\n\
                      [[cylinders]]\nbase = [0, 0, -5]\ncap = [0, 0, -3]\nradius = 0.5\nmaterial = \"m\"\n\
                      [[cylinders]]\nbase = [0, 0, -5]\ncap = [0, 0, -3]\nradius = 0.6\nopen = true\nmaterial = \"m\"\n";
        let scene = parse(solids, "s.toml", &Assets::Dir(std::path::PathBuf::new())).unwrap();
        let w = scene.warnings.join("\n");
        assert!(w.contains("lights[0] is inside boxes[0] (material `glass`)"), "{w}");
        assert!(w.contains("lights[1] is inside cylinders[0] (material `glass`)"), "{w}");
        assert!(
            w.contains("the camera is inside cylinders[1] (material `m`, opaque): it sees only the cylinder's inside"),
            "{w}"
        );
        assert_eq!(scene.warnings.len(), 3, "{w}");
    }

    #[test]
    fn a_textured_polygon_seen_from_its_back_is_warned_of() {
        let floor = |vertices: &str, material: &str| format!("[[polygons]]\nvertices = {vertices}\nmaterial = \"{material}\"\n");
        let down = "[[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]";
        let up = "[[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]]";
        let text = format!(
            "[camera]\nposition = [0, 2, -4]\nlook_at = [0, 0, 0]\n[textures]\nchecker = \"textures/checker.png\"\n\
             [materials.tex]\ntype = \"phong\"\ntexture = \"checker\"\n[materials.plain]\ntype = \"phong\"\n{}{}{}",
            floor(up, "tex"),
            floor(down, "plain"),
            floor(down, "tex")
        );
        let assets = Assets::Dir(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes"));
        let scene = parse(&text, "s.toml", &assets).unwrap();
        let line = text.lines().position(|l| l == format!("vertices = {down}")).unwrap();
        let line = line + 1 + text.lines().skip(line + 1).position(|l| l == format!("vertices = {down}")).unwrap() + 1;
        assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
        let w = &scene.warnings[0];
        assert!(
            w.starts_with(&format!("s.toml:{line}: the camera sees polygons[2] (material `tex`, textured) only from its back")),
            "{w}"
        );
    }

    #[test]
    fn a_default_up_along_the_view_is_reported_at_the_camera() {
        let text = "# a comment\n\n[camera]\nposition = [0, 5, 0]\nlook_at = [0, 0, 0]\n";
        let e = parse(text, "s.toml", &Assets::Dir(std::path::PathBuf::new())).unwrap_err();
        assert_eq!((e.line, e.column), (3, 1), "{e}");
        assert!(e.message.contains("default [0, 1, 0]; set `up`"), "{e}");
    }
}
