//! `[[boxes]]` and `[[cylinders]]` to validated solids: every problem names the field.

use super::super::mesh::{rigid_of, scale_of, Placement};
use super::super::schema::{RawBox, RawCylinder, S};
use super::super::{Cuboid, Cylinder, SceneError};
use super::primitives::MIN_DISC_RADIUS;
use super::Ctx;
use crate::limits::MAX_COORD;
use glam::DVec3;

/// The shortest side of a box and the shortest cylinder, as the smallest disc radius: far above
/// f32's smallest normal, so the kernel's divisions by them stay finite.
const MIN_SIZE: f64 = MIN_DISC_RADIUS;

/// The `[[boxes]]`: `min`/`max` or `center`/`size` in the box's own frame, then `scale`,
/// `rotate` and `translate` as for meshes.
pub(super) fn parse_boxes(
    ctx: &Ctx,
    raw: &[S<RawBox>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
) -> Result<Vec<Cuboid>, SceneError> {
    raw.iter().enumerate().map(|(i, b)| parse_box(ctx, b, &format!("boxes[{i}]"), material_ix)).collect()
}

fn parse_box(
    ctx: &Ctx,
    spanned: &S<RawBox>,
    field: &str,
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
) -> Result<Cuboid, SceneError> {
    let b = spanned.get_ref();
    let (lo, hi) = box_extent(ctx, spanned, field)?;
    let placement = Placement { translate: &b.translate, rotate: &b.rotate, scale: &b.scale };
    let err = |span, message: String| ctx.err(span, message);
    let scale = scale_of(&placement, field, &err)?;
    let (rotation, translate) = rigid_of(&placement, field, &err)?;
    // A negative scale mirrors the box onto a box: the same frame, its extent reflected.
    let (a, c) = (lo * scale, hi * scale);
    let (lo, hi) = (a.min(c), a.max(c));
    let half = (hi - lo) * 0.5;
    let at = b.scale.as_ref().map_or(spanned.span(), |s| s.span());
    if !(half.is_finite() && half.min_element() * 2.0 >= MIN_SIZE) {
        return Err(ctx.err(
            at,
            format!("`{field}`: every side must be at least {MIN_SIZE:e} (after `scale`), got {:?}", (hi - lo).to_array()),
        ));
    }
    let center = rotation * ((lo + hi) * 0.5) + translate;
    let axes = [rotation.x_axis, rotation.y_axis, rotation.z_axis];
    let reach = axes[0].abs() * half.x + axes[1].abs() * half.y + axes[2].abs() * half.z;
    if !(center.is_finite() && (center.abs() + reach).max_element() <= MAX_COORD) {
        return Err(ctx.err(at, format!("`{field}` reaches beyond ±{MAX_COORD:e} (after its transform)")));
    }
    let uv_scale = ctx.positive(&b.uv_scale, &format!("{field}.uv_scale"))?;
    Ok(Cuboid { center, axes, half, material_ix: material_ix(&b.material)?, uv_scale })
}

/// The box's corners in its own frame, before the transform: `min` and `max`, or `center` ± `size` / 2.
fn box_extent(ctx: &Ctx, spanned: &S<RawBox>, field: &str) -> Result<(DVec3, DVec3), SceneError> {
    let b = spanned.get_ref();
    match (&b.min, &b.max, &b.center, &b.size) {
        (Some(min), Some(max), None, None) => {
            let lo = ctx.coord(min, &format!("{field}.min"))?;
            let hi = ctx.coord(max, &format!("{field}.max"))?;
            if !hi.cmpgt(lo).all() {
                return Err(ctx.err(
                    max.span(),
                    format!(
                        "`{field}.max` must exceed `{field}.min` in x, y and z, got {:?} and {:?}",
                        max.get_ref(),
                        min.get_ref()
                    ),
                ));
            }
            Ok((lo, hi))
        }
        (None, None, Some(center), Some(size)) => {
            let c = ctx.coord(center, &format!("{field}.center"))?;
            let s = ctx.coord(size, &format!("{field}.size"))?;
            if !s.cmpgt(DVec3::ZERO).all() {
                return Err(
                    ctx.err(size.span(), format!("`{field}.size` must be positive in x, y and z, got {:?}", size.get_ref()))
                );
            }
            Ok((c - s * 0.5, c + s * 0.5))
        }
        _ => {
            Err(ctx.err(spanned.span(), format!("`{field}` needs `min` and `max`, or `center` and `size` (one pair, not both)")))
        }
    }
}

/// The `[[cylinders]]`: from `base` to `cap`, capped unless `open`.
pub(super) fn parse_cylinders(
    ctx: &Ctx,
    raw: &[S<RawCylinder>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
) -> Result<Vec<Cylinder>, SceneError> {
    let mut cylinders = Vec::new();
    for (i, c) in raw.iter().enumerate() {
        let c = c.get_ref();
        let field = format!("cylinders[{i}]");
        let base = ctx.coord(&c.base, &format!("{field}.base"))?;
        let cap = ctx.coord(&c.cap, &format!("{field}.cap"))?;
        if (cap - base).length() < MIN_SIZE {
            return Err(ctx.err(
                c.cap.span(),
                format!("`{field}.cap` must be at least {MIN_SIZE:e} from `base`, got {:?}", c.cap.get_ref()),
            ));
        }
        let radius = *c.radius.get_ref();
        if !(radius.is_finite() && radius >= MIN_DISC_RADIUS) || (base.abs().max(cap.abs()) + radius).max_element() > MAX_COORD {
            return Err(ctx.err(
                c.radius.span(),
                format!(
                    "`{field}.radius` must be at least {MIN_DISC_RADIUS:e} (its square stays an f32) and keep the cylinder within ±{MAX_COORD:e}, got {radius}"
                ),
            ));
        }
        let open = c.open.unwrap_or(false);
        cylinders.push(Cylinder::new(base, cap, radius, open, material_ix(&c.material)?));
    }
    Ok(cylinders)
}
