//! `[[spheres]]`, `[[polygons]]`, `[[discs]]` and `[[planes]]` to validated primitives: every problem names the field.

use super::super::polygon::build_polygon;
use super::super::schema::{RawDisc, RawPlane, RawPolygon, RawSphere, S};
use super::super::{rotation_xyz, Camera, Disc, Material, Plane, Polygon, SceneError, Sphere};
use super::{textured_back, Back, Ctx, LineStarts};
use crate::limits::{MAX_COORD, MAX_FACTOR};
use glam::{DQuat, DVec2, DVec3};

/// `[[spheres]]`: a centre, a positive radius and the texture frame's `rotate`.
pub(super) fn parse_spheres(
    ctx: &Ctx,
    raw: &[S<RawSphere>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
) -> Result<Vec<Sphere>, SceneError> {
    let mut spheres = Vec::new();
    for (i, s) in raw.iter().enumerate() {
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
    Ok(spheres)
}

/// `[[polygons]]`: planar, simple, triangulated; their textured backs noted in `backs`.
pub(super) fn parse_polygons(
    ctx: &Ctx,
    raw: &[S<RawPolygon>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
    lines: &LineStarts,
    backs: &mut Vec<Back>,
    (camera, materials): (&Camera, &[Material]),
) -> Result<Vec<Polygon>, SceneError> {
    let mut polygons = Vec::new();
    for (i, p) in raw.iter().enumerate() {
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
        let uv_scale = ctx.positive(&p.uv_scale, &format!("{field}.uv_scale"))?.unwrap_or(1.0);
        let material_ix = material_ix(&p.material)?;
        let poly = build_polygon(vertices, uvs, uv_scale, material_ix)
            .map_err(|m| ctx.err(p.vertices.span(), format!("`{field}.vertices`: {m}")))?;
        if textured_back(camera, poly.vertices[0], poly.normal, poly.material_ix, materials) {
            let line = lines.line(p.vertices.span().start);
            let normal_is = "its winding normal (right-hand rule over `vertices`; list them in the other order)";
            backs.push(Back { field, line, material_ix: poly.material_ix, normal_is });
        }
        polygons.push(poly);
    }
    Ok(polygons)
}

/// The smallest disc radius (and non-zero inner radius): its square, what the kernel compares,
/// stays a normal f32, and the image's uv per unit length stays within MAX_FACTOR.
pub(super) const MIN_DISC_RADIUS: f64 = 1e-15;

/// The most `[[planes]]`: unbounded, they are outside the BVH, so every ray tests every plane.
const MAX_PLANES: usize = 64;

/// The `[[planes]]`: validated, their textured backs noted in `backs`.
pub(super) fn parse_planes(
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
pub(super) fn parse_discs(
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
