//! Scene files (TOML) to a validated [`Scene`]: every problem is an error at a line and column.

mod solids;

use super::assets::{load_texture, Assets, SHOWCASE_ASSETS, SHOWCASE_TOML};
use super::polygon::build_polygon;
use super::schema::*;
use super::*;
use crate::limits::{MAX_COORD, MAX_FACTOR};
use std::ops::Range;
use std::path::Path;

/// The showcase scene, compiled into the binary (what `gpurt render` draws without a file).
pub fn showcase() -> Result<Scene, SceneError> {
    parse(SHOWCASE_TOML, "scenes/showcase.toml", &Assets::Embedded(SHOWCASE_ASSETS))
}

/// Reads and validates a scene file; textures are read relative to its directory.
pub fn load_file(path: &Path) -> Result<Scene, SceneError> {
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

/// Warnings for a point light inside a sphere (shadow rays stop at every surface, glass
/// included, so it lights nothing outside: a lamp in a glass globe) and for a camera inside an
/// opaque sphere (it sees the inside, one colour). Spheres only: a mesh or polygons have no inside
/// that is cheap to know.
fn enclosed(
    camera: &Camera,
    lights: &[Light],
    spheres: &[Sphere],
    materials: &[Material],
    names: &[&str],
    file: &str,
) -> Vec<String> {
    let inside = |p: DVec3, s: &Sphere| (p - s.center).length() < s.radius;
    let mut out = Vec::new();
    for (i, s) in spheres.iter().enumerate() {
        let name = names.get(s.material_ix).copied().unwrap_or("?");
        let seen_from_inside = inside(camera.position, s);
        for (k, l) in lights.iter().enumerate() {
            // With the camera inside too, lighting the inside is the point (mirror_inside).
            if !seen_from_inside && matches!(l.kind, LightKind::Point(p) if inside(p, s)) {
                out.push(format!(
                    "{file}: lights[{k}] is inside spheres[{i}] (material `{name}`): shadow rays stop at its surface (glass too), so it lights nothing outside it"
                ));
            }
        }
        // A plain (not mirror, not glass) inside shows its own shading and nothing else.
        let plain = materials.get(s.material_ix).is_some_and(|m| m.kind == MaterialKind::Phong && m.reflect == 0.0);
        if plain && seen_from_inside {
            out.push(format!(
                "{file}: the camera is inside spheres[{i}] (material `{name}`, opaque): it sees only the sphere's inside"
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

/// The smallest disc radius (and non-zero inner radius): its square, what the kernel compares,
/// stays a normal f32, and the image's uv per unit length stays within MAX_FACTOR.
const MIN_DISC_RADIUS: f64 = 1e-15;

/// The most `[[planes]]`: unbounded, they are outside the BVH, so every ray tests every plane.
const MAX_PLANES: usize = 64;

/// The `[[planes]]`: validated, their textured backs noted in `backs`.
fn parse_planes(
    ctx: &Ctx,
    raw: &[S<RawPlane>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
    lines: &LineStarts,
    backs: &mut Vec<Back>,
    (camera, materials): (&Camera, &[Material]),
) -> Result<Vec<Plane>, SceneError> {
    let mut planes = Vec::new();
    for (i, p) in raw.iter().enumerate() {
        if i == MAX_PLANES {
            return Err(ctx.err(
                p.span(),
                format!("at most {MAX_PLANES} `[[planes]]`: every ray tests every plane (they have no bounds for the BVH); use polygons or discs for more"),
            ));
        }
        let p = p.get_ref();
        let field = format!("planes[{i}]");
        let point = ctx.coord(&p.point, &format!("{field}.point"))?;
        let normal = ctx.unit(&p.normal, &format!("{field}.normal"))?;
        let uv_scale = ctx.positive(&p.uv_scale, &format!("{field}.uv_scale"))?.unwrap_or(1.0);
        let (u_axis, v_axis) = super::texture_frame(normal);
        let plane = Plane { point, normal, material_ix: material_ix(&p.material)?, u_axis, v_axis, uv_scale };
        if textured_back(camera, plane.point, plane.normal, plane.material_ix, materials) {
            let line = lines.line(p.normal.span().start);
            backs.push(Back { field, line, material_ix: plane.material_ix, normal_is: "its `normal`" });
        }
        planes.push(plane);
    }
    Ok(planes)
}

/// The `[[discs]]`: validated, their textured backs noted in `backs`.
fn parse_discs(
    ctx: &Ctx,
    raw: &[S<RawDisc>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
    lines: &LineStarts,
    backs: &mut Vec<Back>,
    (camera, materials): (&Camera, &[Material]),
) -> Result<Vec<Disc>, SceneError> {
    let mut discs = Vec::new();
    for (i, d) in raw.iter().enumerate() {
        let d = d.get_ref();
        let field = format!("discs[{i}]");
        let center = ctx.coord(&d.center, &format!("{field}.center"))?;
        let normal = ctx.unit(&d.normal, &format!("{field}.normal"))?;
        let radius = *d.radius.get_ref();
        if !(radius.is_finite() && radius >= MIN_DISC_RADIUS) || (center.abs() + radius).max_element() > MAX_COORD {
            return Err(ctx.err(
                d.radius.span(),
                format!(
                    "`{field}.radius` must be at least {MIN_DISC_RADIUS:e} (its square stays an f32) and keep the disc within ±{MAX_COORD:e}, got {radius}"
                ),
            ));
        }
        let inner = ctx.number(&d.inner_radius, &format!("{field}.inner_radius"), 0.0)?;
        if let Some(s) = &d.inner_radius {
            if !(inner == 0.0 || (MIN_DISC_RADIUS..radius).contains(&inner)) {
                return Err(ctx.err(
                    s.span(),
                    format!("`{field}.inner_radius` must be 0 or in [{MIN_DISC_RADIUS:e}, radius = {radius}), got {inner}"),
                ));
            }
        }
        let uv_scale = ctx.positive(&d.uv_scale, &format!("{field}.uv_scale"))?;
        let disc = Disc::new(center, normal, radius, inner, material_ix(&d.material)?, uv_scale);
        if textured_back(camera, disc.center, disc.normal, disc.material_ix, materials) {
            let line = lines.line(d.normal.span().start);
            backs.push(Back { field, line, material_ix: disc.material_ix, normal_is: "its `normal`" });
        }
        discs.push(disc);
    }
    Ok(discs)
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
    let raw: RawScene = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let message = explain_toml_error(e.message());
        // serde names the type it wanted, not the field: name the field too.
        let message = match (field_at(text, span.start), table_shape(text, span.start, &message)) {
            (_, Some(shape)) => shape,
            (Some(field), None) if message.starts_with("invalid ") => format!("`{field}`: {message}"),
            _ => message,
        };
        ctx.err(span, message)
    })?;

    let cam = raw.camera.get_ref();
    let position = ctx.coord(&cam.position, "camera.position")?;
    let look_at = ctx.coord(&cam.look_at, "camera.look_at")?;
    let up = match &cam.up {
        Some(u) => ctx.vec3(u, "camera.up")?,
        None => DVec3::Y,
    };
    let fov = ctx.number(&cam.fov, "camera.fov", 50.0)?;
    if let Some(f) = &cam.fov {
        if !(fov > 0.0 && fov < 180.0) {
            return Err(ctx.err(f.span(), format!("`camera.fov` must be in (0, 180) degrees, got {fov}")));
        }
    }
    let forward = look_at - position;
    if forward.length() <= 1e-12 * position.length().max(1.0) {
        return Err(ctx.err(cam.look_at.span(), "`camera.look_at` must differ from `camera.position`"));
    }
    // Without `up` the message points at the `[camera]` header (the table's span starts at 1:1).
    let header = text.find("[camera]").map(|i| i..i + "[camera]".len());
    let up_span = cam.up.as_ref().map_or_else(|| header.unwrap_or(raw.camera.span()), |u| u.span());
    if up.length() == 0.0 {
        return Err(ctx.err(up_span, "`camera.up` must not be zero"));
    }
    if forward.normalize().cross(up.normalize()).length() < 1e-9 {
        let what = if cam.up.is_some() { "`camera.up`" } else { "`camera.up` (default [0, 1, 0]; set `up`)" };
        return Err(ctx.err(up_span, format!("{what} must not be parallel to the view direction")));
    }
    let camera = Camera { position, look_at, up, fov };

    let mut render = RenderSettings::default();
    if let Some(r) = &raw.render {
        let r = r.get_ref();
        if let Some(w) = &r.width {
            render.width = positive_int(&ctx, w, "render.width", crate::limits::MAX_DIMENSION)?;
        }
        if let Some(h) = &r.height {
            render.height = positive_int(&ctx, h, "render.height", crate::limits::MAX_DIMENSION)?;
        }
        let adaptive = match &r.samples {
            Some(s) => match s.get_ref() {
                RawSamples::Count(n) => {
                    let count = S::new(s.span(), *n);
                    render.samples = positive_int(&ctx, &count, "render.samples", crate::limits::MAX_SAMPLES)?;
                    false
                }
                RawSamples::Mode(m) if m == "adaptive" => true,
                RawSamples::Mode(m) => {
                    return Err(ctx.err(
                        s.span(),
                        format!("`render.samples` must be a count or \"adaptive\", got \"{m}\"{}", hint(m, &["adaptive"])),
                    ))
                }
            },
            None => false,
        };
        for (key, given) in [
            ("aa_threshold", r.aa_threshold.as_ref().map(|s| s.span())),
            ("spp_max", r.spp_max.as_ref().map(|s| s.span())),
            ("spp_min", r.spp_min.as_ref().map(|s| s.span())),
        ] {
            if let (Some(span), false) = (given, adaptive) {
                return Err(ctx.err(span, format!("`render.{key}` applies to `samples = \"adaptive\"` only")));
            }
        }
        if adaptive {
            let d = Adaptive::default();
            let threshold = ctx.non_negative(&r.aa_threshold, "render.aa_threshold", d.threshold)?;
            if let (Some(t), true) = (&r.aa_threshold, threshold > 1.0) {
                return Err(ctx.err(t.span(), format!("`render.aa_threshold` must be in [0, 1], got {threshold}")));
            }
            let max_samples = match &r.spp_max {
                Some(n) => positive_int(&ctx, n, "render.spp_max", crate::limits::MAX_SAMPLES)?,
                None => d.max_samples,
            };
            let min_samples = match &r.spp_min {
                Some(n) => positive_int(&ctx, n, "render.spp_min", crate::limits::MAX_SAMPLES)?,
                None => d.min_samples,
            };
            if min_samples >= max_samples {
                // Set in the file (the defaults are 1 and 16), so one of the two has a span.
                let span = r.spp_min.as_ref().or(r.spp_max.as_ref()).map_or(0..0, |s| s.span());
                return Err(
                    ctx.err(span, format!("`render.spp_min` ({min_samples}) must be below `render.spp_max` ({max_samples})"))
                );
            }
            render.adaptive = Some(Adaptive { threshold, max_samples, min_samples });
        }
        if let Some(d) = &r.max_depth {
            if *d.get_ref() > MAX_DEPTH {
                return Err(ctx.err(d.span(), format!("`render.max_depth` must be 0..={MAX_DEPTH}, got {}", d.get_ref())));
            }
            render.max_depth = *d.get_ref();
        }
        render.background = ctx.color(&r.background, "render.background", render.background)?;
        render.ambient = ctx.non_negative(&r.ambient, "render.ambient", render.ambient)?;
        render.cutoff = ctx.non_negative(&r.cutoff, "render.cutoff", render.cutoff)?;
        if let (Some(c), true) = (&r.cutoff, render.cutoff >= 1.0) {
            return Err(ctx.err(c.span(), format!("`render.cutoff` must be in [0, 1), got {}", render.cutoff)));
        }
    }

    let mut lights = Vec::new();
    for (i, span_l) in raw.lights.iter().enumerate() {
        let l = span_l.get_ref();
        let kind = match (&l.position, &l.direction) {
            (Some(p), None) => LightKind::Point(ctx.coord(p, &format!("lights[{i}].position"))?),
            (None, Some(d)) => {
                let v = ctx.vec3(d, &format!("lights[{i}].direction"))?;
                match v.try_normalize() {
                    Some(v) => LightKind::Directional(v),
                    None => return Err(ctx.err(d.span(), format!("`lights[{i}].direction` must not be zero"))),
                }
            }
            (Some(_), Some(d)) => {
                return Err(ctx.err(
                    d.span(),
                    format!("`lights[{i}]` takes `position` (a point light) or `direction` (a directional light), not both"),
                ))
            }
            (None, None) => {
                return Err(ctx.err(
                    span_l.span(),
                    format!("`lights[{i}]` needs `position` (a point light) or `direction` (a directional light)"),
                ))
            }
        };
        lights.push(Light {
            kind,
            color: ctx.color(&l.color, &format!("lights[{i}].color"), DVec3::ONE)?,
            intensity: ctx.non_negative(&l.intensity, &format!("lights[{i}].intensity"), 1.0)?,
        });
    }

    // Only textures some material names are read and decoded, within one texel budget checked
    // from the image headers before any decoding.
    let named: std::collections::BTreeSet<&str> =
        raw.materials.values().filter_map(|m| m.get_ref().texture.as_ref().map(|t| t.get_ref().as_str())).collect();
    let mut warnings = Vec::new();
    let mut texels_left = crate::limits::MAX_TEXELS;
    let mut textures = Vec::new();
    // One pass over the text for every warning's line (a scan from the start per unused texture
    // took 12 s for 40,000 of them).
    let lines = LineStarts::new(text);
    let mut unused = 0usize;
    for (name, path) in &raw.textures {
        if !named.contains(name.as_str()) {
            // The first few by name and line; the rest as a count (40,000 were 40,000 lines).
            unused += 1;
            if unused <= MAX_LISTED_WARNINGS {
                let line = lines.line(path.span().start);
                warnings.push(format!("{file}:{line}: texture `{name}` is used by no material: not read"));
            }
            continue;
        }
        textures.push(load_texture(name, path.get_ref(), assets, &mut texels_left).map_err(|m| ctx.err(path.span(), m))?);
    }
    if unused > MAX_LISTED_WARNINGS {
        warnings.push(format!("{file}: {} more textures are used by no material: not read", unused - MAX_LISTED_WARNINGS));
    }
    let declared: Vec<&str> = raw.textures.keys().map(String::as_str).collect();
    let loaded: std::collections::HashMap<&str, usize> = textures.iter().enumerate().map(|(i, t)| (t.name.as_str(), i)).collect();

    let mut materials = Vec::new();
    for (name, m) in &raw.materials {
        materials.push(build_material(&ctx, name, m, &loaded, &declared)?);
    }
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

    let mut spheres = Vec::new();
    for (i, s) in raw.spheres.iter().enumerate() {
        let s = s.get_ref();
        let center = ctx.coord(&s.center, &format!("spheres[{i}].center"))?;
        let radius = *s.radius.get_ref();
        if !(radius.is_finite() && radius > 0.0) {
            return Err(ctx.err(s.radius.span(), format!("`spheres[{i}].radius` must be positive and finite, got {radius}")));
        }
        if (center.abs() + radius).max_element() > MAX_COORD {
            return Err(ctx.err(
                s.radius.span(),
                format!(
                    "`spheres[{i}].radius` is out of range: {radius:e} (positions and lengths are limited to ±{MAX_COORD:e})"
                ),
            ));
        }
        let rotate = match &s.rotate {
            Some(r) => ctx.vec3(r, &format!("spheres[{i}].rotate"))?,
            None => DVec3::ZERO,
        };
        let rotation = if rotate == DVec3::ZERO { DQuat::IDENTITY } else { DQuat::from_mat3(&rotation_xyz(rotate)).normalize() };
        spheres.push(Sphere { center, radius, material_ix: material_ix(&s.material)?, rotation });
    }

    let mut polygons = Vec::new();
    let mut backs = Vec::new();
    for (i, p) in raw.polygons.iter().enumerate() {
        let p = p.get_ref();
        let field = format!("polygons[{i}]");
        let mut vertices = Vec::new();
        if p.vertices.get_ref().len() > crate::limits::MAX_POLYGON_VERTICES {
            return Err(ctx.err(
                p.vertices.span(),
                format!(
                    "`{field}.vertices` has {} vertices, more than the {} gpurt triangulates (use a mesh for larger shapes)",
                    p.vertices.get_ref().len(),
                    crate::limits::MAX_POLYGON_VERTICES
                ),
            ));
        }
        for v in p.vertices.get_ref() {
            if v.iter().any(|c| !c.is_finite()) {
                return Err(ctx.err(p.vertices.span(), format!("`{field}.vertices` must be finite, got {v:?}")));
            }
            if v.iter().any(|c| c.abs() > MAX_COORD) {
                return Err(
                    ctx.err(p.vertices.span(), format!("`{field}.vertices` is out of range: {v:?} (limited to ±{MAX_COORD:e})"))
                );
            }
            vertices.push(DVec3::from_array(*v));
        }
        let uvs = match &p.uvs {
            Some(uvs) => {
                if p.uv_scale.is_some() {
                    return Err(ctx.err(uvs.span(), format!("`{field}`: give either `uvs` or `uv_scale`, not both")));
                }
                if uvs.get_ref().len() != vertices.len() {
                    return Err(ctx.err(
                        uvs.span(),
                        format!("`{field}.uvs` has {} entries but there are {} vertices", uvs.get_ref().len(), vertices.len()),
                    ));
                }
                if uvs.get_ref().iter().flatten().any(|c| !c.is_finite() || c.abs() > MAX_FACTOR) {
                    return Err(ctx.err(uvs.span(), format!("`{field}.uvs` must be finite and within ±{MAX_FACTOR:e}")));
                }
                Some(uvs.get_ref().iter().map(|uv| DVec2::from_array(*uv)).collect())
            }
            None => None,
        };
        let uv_scale = ctx.number(&p.uv_scale, &format!("{field}.uv_scale"), 1.0)?;
        if let Some(s) = &p.uv_scale {
            if uv_scale <= 0.0 {
                return Err(ctx.err(s.span(), format!("`{field}.uv_scale` must be positive, got {uv_scale}")));
            }
        }
        let material_ix = material_ix(&p.material)?;
        let poly = build_polygon(vertices, uvs, uv_scale, material_ix)
            .map_err(|m| ctx.err(p.vertices.span(), format!("`{field}.vertices`: {m}")))?;
        if textured_back(&camera, poly.vertices[0], poly.normal, poly.material_ix, &materials) {
            let line = lines.line(p.vertices.span().start);
            let normal_is = "its winding normal (right-hand rule over `vertices`; list them in the other order)";
            backs.push(Back { field, line, material_ix: poly.material_ix, normal_is });
        }
        polygons.push(poly);
    }
    let discs = parse_discs(&ctx, &raw.discs, &material_ix, &lines, &mut backs, (&camera, &materials))?;
    let planes = parse_planes(&ctx, &raw.planes, &material_ix, &lines, &mut backs, (&camera, &materials))?;
    let boxes = solids::parse_boxes(&ctx, &raw.boxes, &material_ix)?;
    let cylinders = solids::parse_cylinders(&ctx, &raw.cylinders, &material_ix)?;
    warnings.extend(back_warnings(&backs, &material_names, file));

    warnings.extend(enclosed(&camera, &lights, &spheres, &materials, &material_names, file));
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
    };
    for (i, m) in raw.meshes.iter().enumerate() {
        let material_ix = match &m.get_ref().material {
            Some(name) => Some(material_ix(name)?),
            None => None,
        };
        super::mesh::add_mesh(&mut scene, m.get_ref(), i, material_ix, assets, &mut texels_left, &|span, msg| {
            ctx.err(span, msg)
        })?;
    }
    Ok(scene)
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
