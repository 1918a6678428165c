//! `[camera]`, `[render]` and `[[lights]]` to validated settings: every problem names the field.

use super::super::schema::{RawCamera, RawLight, RawRender, RawSamples, S};
use super::super::{AccelChoice, Adaptive, Camera, GlassShadows, Light, LightKind, RenderSettings, SceneError, MAX_DEPTH};
use super::{hint, positive_int, Ctx};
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

/// `[[lights]]`: each a point light (`position`) or a directional one (`direction`).
pub(super) fn parse_lights(ctx: &Ctx, raw: &[S<RawLight>]) -> Result<Vec<Light>, SceneError> {
    let mut lights = Vec::new();
    for (i, span_l) in raw.iter().enumerate() {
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
    Ok(lights)
}
