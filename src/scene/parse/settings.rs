//! `[camera]`, `[render]` and `[[lights]]` to validated settings: every problem names the field.

use super::super::schema::{RawCamera, RawLight, RawRender, RawSamples, S};
use super::super::{AccelChoice, Adaptive, Camera, GlassShadows, Light, LightKind, RenderSettings, SceneError, MAX_DEPTH};
use super::{hint, positive_int, Ctx};
use crate::limits::MAX_COORD;
use glam::DVec3;

/// `[camera]`: a view direction, an `up` not along it, a field of view in (0, 180).
pub(super) fn parse_camera(ctx: &Ctx, raw: &S<RawCamera>) -> Result<Camera, SceneError> {
    let text = ctx.text;
    let cam = raw.get_ref();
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
    let up_span = cam.up.as_ref().map_or_else(|| header.unwrap_or(raw.span()), |u| u.span());
    if up.length() == 0.0 {
        return Err(ctx.err(up_span, "`camera.up` must not be zero"));
    }
    if forward.normalize().cross(up.normalize()).length() < 1e-9 {
        let what = if cam.up.is_some() { "`camera.up`" } else { "`camera.up` (default [0, 1, 0]; set `up`)" };
        return Err(ctx.err(up_span, format!("{what} must not be parallel to the view direction")));
    }
    let aperture = ctx.non_negative(&cam.aperture, "camera.aperture", 0.0)?;
    let focus_distance = ctx.positive(&cam.focus_distance, "camera.focus_distance")?.unwrap_or(forward.length());
    Ok(Camera { position, look_at, up, fov, aperture, focus_distance })
}

/// `[render]`: every key optional, each checked against its limit.
pub(super) fn parse_render(ctx: &Ctx, raw: &Option<S<RawRender>>) -> Result<RenderSettings, SceneError> {
    let mut render = RenderSettings::default();
    if let Some(r) = raw {
        let r = r.get_ref();
        if let Some(w) = &r.width {
            render.width = positive_int(ctx, w, "render.width", crate::limits::MAX_DIMENSION)?;
        }
        if let Some(h) = &r.height {
            render.height = positive_int(ctx, h, "render.height", crate::limits::MAX_DIMENSION)?;
        }
        render.adaptive = parse_adaptive(ctx, r, &mut render.samples)?;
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
        if let Some(a) = &r.accel {
            render.accel = AccelChoice::parse(a.get_ref()).ok_or_else(|| {
                let names = AccelChoice::NAMES.map(|n| format!("\"{n}\"")).join(", ");
                ctx.err(a.span(), format!("`render.accel` must be one of {names}, got {:?}", a.get_ref()))
            })?;
        }
        if let Some(g) = &r.glass_shadows {
            render.glass_shadows = GlassShadows::parse(g.get_ref()).ok_or_else(|| {
                let names = GlassShadows::NAMES.map(|n| format!("\"{n}\"")).join(", ");
                ctx.err(g.span(), format!("`render.glass_shadows` must be one of {names}, got {:?}", g.get_ref()))
            })?;
        }
    }
    Ok(render)
}

/// `render.samples` (a count, stored in `samples`, or "adaptive") and the adaptive keys, which
/// apply to "adaptive" only.
fn parse_adaptive(ctx: &Ctx, r: &RawRender, samples: &mut u32) -> Result<Option<Adaptive>, SceneError> {
    let adaptive = match &r.samples {
        Some(s) => match s.get_ref() {
            RawSamples::Count(n) => {
                let count = S::new(s.span(), *n);
                *samples = positive_int(ctx, &count, "render.samples", crate::limits::MAX_SAMPLES)?;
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
            Some(n) => positive_int(ctx, n, "render.spp_max", crate::limits::MAX_SAMPLES)?,
            None => d.max_samples,
        };
        let min_samples = match &r.spp_min {
            Some(n) => positive_int(ctx, n, "render.spp_min", crate::limits::MAX_SAMPLES)?,
            None => d.min_samples,
        };
        if min_samples >= max_samples {
            // Set in the file (the defaults are 1 and 16), so one of the two has a span.
            let span = r.spp_min.as_ref().or(r.spp_max.as_ref()).map_or(0..0, |s| s.span());
            return Err(ctx.err(span, format!("`render.spp_min` ({min_samples}) must be below `render.spp_max` ({max_samples})")));
        }
        return Ok(Some(Adaptive { threshold, max_samples, min_samples }));
    }
    Ok(None)
}

/// `[[lights]]`: each a point light (`position`), a directional one (`direction`), a rectangle
/// (`corner` or `center` with `edge1` and `edge2`, or `center`, `size` and `rotate`) or a sphere
/// (`center` and `radius`), the last two with `light_samples`.
pub(super) fn parse_lights(ctx: &Ctx, raw: &[S<RawLight>]) -> Result<Vec<Light>, SceneError> {
    let mut lights = Vec::new();
    for (i, span_l) in raw.iter().enumerate() {
        let l = span_l.get_ref();
        let kind = light_kind(ctx, i, span_l)?;
        let samples = match &l.light_samples {
            Some(n) if !kind.is_area() => {
                return Err(ctx
                    .err(n.span(), format!("`lights[{i}].light_samples` applies to area lights (a rectangle or a sphere) only")))
            }
            Some(n) => positive_int(ctx, n, &format!("lights[{i}].light_samples"), crate::limits::MAX_LIGHT_SAMPLES)?,
            None => 1,
        };
        lights.push(Light {
            kind,
            color: ctx.color(&l.color, &format!("lights[{i}].color"), DVec3::ONE)?,
            intensity: ctx.non_negative(&l.intensity, &format!("lights[{i}].intensity"), 1.0)?,
            samples,
        });
    }
    Ok(lights)
}

/// What the keys of `lights[i]` make it; exactly one form's keys, else an error naming them.
fn light_kind(ctx: &Ctx, i: usize, span_l: &S<RawLight>) -> Result<LightKind, SceneError> {
    let l = span_l.get_ref();
    let shape_key = [
        ("corner", l.corner.as_ref().map(|v| v.span())),
        ("center", l.center.as_ref().map(|v| v.span())),
        ("edge1", l.edge1.as_ref().map(|v| v.span())),
        ("edge2", l.edge2.as_ref().map(|v| v.span())),
        ("size", l.size.as_ref().map(|v| v.span())),
        ("rotate", l.rotate.as_ref().map(|v| v.span())),
        ("radius", l.radius.as_ref().map(|v| v.span())),
    ]
    .into_iter()
    .find_map(|(k, s)| s.map(|s| (k, s)));
    match (&l.position, &l.direction, shape_key) {
        (Some(p), None, None) => Ok(LightKind::Point(ctx.coord(p, &format!("lights[{i}].position"))?)),
        (None, Some(d), None) => {
            let v = ctx.vec3(d, &format!("lights[{i}].direction"))?;
            match v.try_normalize() {
                Some(v) => Ok(LightKind::Directional(v)),
                None => Err(ctx.err(d.span(), format!("`lights[{i}].direction` must not be zero"))),
            }
        }
        (None, None, Some(_)) => area_light(ctx, i, span_l),
        (Some(_), Some(d), _) => Err(ctx.err(
            d.span(),
            format!("`lights[{i}]` takes `position` (a point light) or `direction` (a directional light), not both"),
        )),
        (Some(_), None, Some((k, span))) | (None, Some(_), Some((k, span))) => Err(ctx.err(
            span,
            format!(
                "`lights[{i}].{k}` belongs to an area light, which has no `position` or `direction` (a sphere's is `center`)"
            ),
        )),
        (None, None, None) => Err(ctx.err(span_l.span(), format!("`lights[{i}]` needs {LIGHT_FORMS}"))),
    }
}

const LIGHT_FORMS: &str = "`position` (a point light), `direction` (a directional light), `corner` or `center` with \
                           `edge1` and `edge2` or `center` with `size` (a rectangle), or `center` and `radius` (a sphere)";

/// A rectangle or sphere light from its keys: the shape whole, not degenerate, within the
/// coordinate range.
fn area_light(ctx: &Ctx, i: usize, span_l: &S<RawLight>) -> Result<LightKind, SceneError> {
    let l = span_l.get_ref();
    let field = |k: &str| format!("lights[{i}].{k}");
    let incomplete = || ctx.err(span_l.span(), format!("`lights[{i}]` is no complete area light: it needs {LIGHT_FORMS}"));
    let conflict = |span: std::ops::Range<usize>, k: &str, form: &str| {
        ctx.err(span, format!("`lights[{i}].{k}` does not belong to a {form} light ({LIGHT_FORMS})"))
    };
    if let Some(r) = &l.radius {
        for (k, s) in [("corner", &l.corner), ("edge1", &l.edge1), ("edge2", &l.edge2)] {
            if let Some(s) = s {
                return Err(conflict(s.span(), k, "sphere"));
            }
        }
        if let Some(s) = l.size.as_ref().map(|s| s.span()).or(l.rotate.as_ref().map(|s| s.span())) {
            return Err(conflict(s, if l.size.is_some() { "size" } else { "rotate" }, "sphere"));
        }
        let center = ctx.coord(l.center.as_ref().ok_or_else(incomplete)?, &field("center"))?;
        let radius = ctx.positive(&Some(r.clone()), &field("radius"))?.unwrap_or(1.0);
        if (center.abs() + radius).max_element() > MAX_COORD {
            return Err(ctx
                .err(r.span(), format!("`{}` reaches out of range (positions are limited to ±{MAX_COORD:e})", field("radius"))));
        }
        return Ok(LightKind::Sphere { center, radius });
    }
    let (center, edge1, edge2) = match (&l.edge1, &l.edge2, &l.size) {
        (Some(a), Some(b), None) => (l.center.is_some(), ctx.vec3(a, &field("edge1"))?, ctx.vec3(b, &field("edge2"))?),
        (None, None, Some(size)) => {
            if let Some(c) = &l.corner {
                return Err(conflict(c.span(), "corner", "rectangle given by `center` and `size`"));
            }
            let [w, h] = *size.get_ref();
            if !(w > 0.0 && h > 0.0 && w.max(h) <= MAX_COORD) {
                return Err(ctx.err(
                    size.span(),
                    format!("`{}` must be two positive widths up to {MAX_COORD:e}, got {:?}", field("size"), size.get_ref()),
                ));
            }
            let turn = match &l.rotate {
                Some(r) => super::super::rotation_xyz(ctx.vec3(r, &field("rotate"))?),
                None => glam::DMat3::IDENTITY,
            };
            (true, turn * DVec3::new(w, 0.0, 0.0), turn * DVec3::new(0.0, 0.0, h))
        }
        (_, _, Some(size)) => return Err(conflict(size.span(), "size", "rectangle given by `edge1` and `edge2`")),
        _ => return Err(incomplete()),
    };
    if let (Some(r), false) = (&l.rotate, l.size.is_some()) {
        return Err(conflict(r.span(), "rotate", "rectangle given by `edge1` and `edge2` (turn the edges instead)"));
    }
    let corner = match (&l.corner, &l.center, center) {
        (Some(c), None, false) => ctx.coord(c, &field("corner"))?,
        (None, Some(c), true) => ctx.coord(c, &field("center"))? - 0.5 * (edge1 + edge2),
        (Some(_), Some(c), _) => return Err(conflict(c.span(), "center", "rectangle given by its `corner`")),
        _ => return Err(incomplete()),
    };
    let span =
        l.edge2.as_ref().or(l.edge1.as_ref()).map_or_else(|| l.size.as_ref().map_or(span_l.span(), |s| s.span()), |s| s.span());
    let far = (corner.abs() + edge1.abs() + edge2.abs()).max_element();
    if far > MAX_COORD {
        return Err(ctx.err(span, format!("`lights[{i}]` reaches out of range (positions are limited to ±{MAX_COORD:e})")));
    }
    let area = edge1.cross(edge2).length();
    if area <= 1e-12 * edge1.length() * edge2.length() || area <= 0.0 {
        return Err(ctx.err(span, format!("`lights[{i}]`'s edges must span a rectangle: neither zero nor parallel")));
    }
    Ok(LightKind::Rectangle { corner, edge1, edge2 })
}
