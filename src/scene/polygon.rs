//! Polygon validation (count, coplanarity, area, simplicity) and ear-clipping triangulation.

use super::Polygon;
use glam::{DVec2, DVec3};

fn cross2(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Whether closed segments ab and cd share a point.
fn segments_touch(a: DVec2, b: DVec2, c: DVec2, d: DVec2, eps: f64) -> bool {
    let d1 = cross2(b - a, c - a);
    let d2 = cross2(b - a, d - a);
    let d3 = cross2(d - c, a - c);
    let d4 = cross2(d - c, b - c);
    if ((d1 > eps && d2 < -eps) || (d1 < -eps && d2 > eps)) && ((d3 > eps && d4 < -eps) || (d3 < -eps && d4 > eps)) {
        return true;
    }
    let on = |p: DVec2, q: DVec2, r: DVec2, d: f64| {
        d.abs() <= eps
            && r.x >= p.x.min(q.x) - eps
            && r.x <= p.x.max(q.x) + eps
            && r.y >= p.y.min(q.y) - eps
            && r.y <= p.y.max(q.y) + eps
    };
    on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4)
}

/// Why a polygon's vertices make no polygon gpurt can triangulate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("the polygon encloses no net area: it is self-intersecting (its parts wind opposite ways, as a bowtie's)")]
    NoNetArea,
    #[error("the polygon has zero area")]
    ZeroArea,
    #[error("the vertices are not coplanar (vertex {vertex} is {off:.3e} off {plane})")]
    NotCoplanar { vertex: usize, off: f64, plane: &'static str },
    #[error("vertices {0} and {1} coincide")]
    Coincide(usize, usize),
    #[error("edges {0} and {1} overlap (the polygon is self-intersecting)")]
    EdgesOverlap(usize, usize),
    #[error("edges {0} and {1} intersect (the polygon is self-intersecting)")]
    EdgesIntersect(usize, usize),
    #[error("cannot triangulate the polygon (is it self-intersecting?)")]
    NoTriangulation,
}

/// Validates a polygon and triangulates it. `uvs` are per-vertex texture coordinates; without
/// them the planar mapping uv = uv_scale × (position in the polygon frame) is used.
pub(super) fn build_polygon(
    vertices: Vec<DVec3>,
    uvs: Option<Vec<DVec2>>,
    uv_scale: f64,
    material_ix: usize,
) -> Result<Polygon, PolygonError> {
    let n = vertices.len();
    if n < 3 {
        return Err(PolygonError::TooFewVertices(n));
    }
    let extent = vertices.iter().fold(0.0f64, |m, v| m.max((*v - vertices[0]).length()));
    // Newell's method: the area-weighted normal, right-handed about the winding.
    let mut newell = DVec3::ZERO;
    for i in 0..n {
        let (a, b) = (vertices[i] - vertices[0], vertices[(i + 1) % n] - vertices[0]);
        newell += a.cross(b);
    }
    let twice_area = newell.length();
    if twice_area.is_nan() || twice_area <= 1e-12 * extent * extent || extent == 0.0 {
        // Vertices that span a plane but enclose no net area wind both ways round it: a
        // symmetric bowtie, whose two lobes cancel.
        let spans =
            vertices.iter().any(|v| (*v - vertices[0]).cross(vertices[1] - vertices[0]).length() > 1e-9 * extent * extent);
        if spans && extent.is_finite() {
            return Err(PolygonError::NoNetArea);
        }
        return Err(PolygonError::ZeroArea);
    }
    let normal = newell / twice_area;
    if let Some(i) = (0..n).find(|&i| ((vertices[i] - vertices[0]).dot(normal)).abs() > 1e-5 * extent) {
        return Err(off_plane(&vertices, i, normal));
    }
    // The frame's u axis is the first edge within the plane: an edge (nearly) along the normal
    // has no direction there (found by the polygon fuzzer: a NaN frame was accepted).
    let first_edge = vertices[1] - vertices[0];
    let in_plane = first_edge - normal * first_edge.dot(normal);
    if first_edge.length() <= 1e-12 * extent || in_plane.length() <= 1e-9 * extent {
        return Err(PolygonError::Coincide(0, 1));
    }
    let u_axis = in_plane.normalize();
    let v_axis = normal.cross(u_axis);
    let mut poly = Polygon { vertices, uvs: Vec::new(), material_ix, normal, u_axis, v_axis, triangles: Vec::new() };
    let local: Vec<DVec2> = (0..n).map(|i| poly.local(i)).collect();

    let eps = 1e-12 * extent * extent;
    for i in 0..n {
        if (local[(i + 1) % n] - local[i]).length() <= 1e-12 * extent {
            return Err(PolygonError::Coincide(i, (i + 1) % n));
        }
    }
    for i in 0..n {
        let (a, b) = (local[i], local[(i + 1) % n]);
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let (c, d) = (local[j], local[(j + 1) % n]);
            if adjacent {
                // Neighbouring edges meet at their shared vertex; they must not fold back on each other.
                let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                if cross2(p - shared, q - shared).abs() <= eps && (p - shared).dot(q - shared) > 0.0 {
                    return Err(PolygonError::EdgesOverlap(i, j));
                }
            } else if segments_touch(a, b, c, d, eps) {
                return Err(PolygonError::EdgesIntersect(i, j));
            }
        }
    }

    poly.triangles = ear_clip(&local, eps)?;
    poly.uvs = match uvs {
        Some(uvs) => uvs,
        None => local.iter().map(|p| *p * uv_scale).collect(),
    };
    Ok(poly)
}

/// Ear clipping of a simple counter-clockwise polygon; vertices on a straight line are dropped.
fn ear_clip(p: &[DVec2], eps: f64) -> Result<Vec<[usize; 3]>, PolygonError> {
    let mut ring: Vec<usize> = (0..p.len()).collect();
    let mut tris = Vec::new();
    while ring.len() > 3 {
        let m = ring.len();
        let mut clipped = false;
        for k in 0..m {
            let (ia, ib, ic) = (ring[(k + m - 1) % m], ring[k], ring[(k + 1) % m]);
            let turn = cross2(p[ib] - p[ia], p[ic] - p[ib]);
            if turn.abs() <= eps {
                ring.remove(k);
                clipped = true;
                break;
            }
            if turn < 0.0 {
                continue;
            }
            let blocked = ring.iter().any(|&j| {
                j != ia && j != ib && j != ic && {
                    let q = p[j];
                    cross2(p[ib] - p[ia], q - p[ia]) >= -eps
                        && cross2(p[ic] - p[ib], q - p[ib]) >= -eps
                        && cross2(p[ia] - p[ic], q - p[ic]) >= -eps
                }
            });
            if !blocked {
                tris.push([ia, ib, ic]);
                ring.remove(k);
                clipped = true;
                break;
            }
        }
        if !clipped {
            return Err(PolygonError::NoTriangulation);
        }
    }
    if cross2(p[ring[1]] - p[ring[0]], p[ring[2]] - p[ring[0]]) > eps {
        tris.push([ring[0], ring[1], ring[2]]);
    }
    if tris.is_empty() {
        return Err(PolygonError::ZeroArea);
    }
    Ok(tris)
}

/// The message for vertices that are not coplanar: the vertex farthest from the plane of
/// vertices 0, 1 and 2, as a user placed them, where those span one; else vertex `first` (the
/// first off the area-weighted plane through vertex 0, which the test uses).
fn off_plane(vertices: &[DVec3], first: usize, normal: DVec3) -> PolygonError {
    let n3 = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
    if n3.length() > 0.0 && n3.is_finite() {
        let n3 = n3.normalize();
        let dist = |v: &DVec3| (*v - vertices[0]).dot(n3).abs();
        if let Some((i, v)) = vertices.iter().enumerate().skip(3).max_by(|a, b| dist(a.1).total_cmp(&dist(b.1))) {
            return PolygonError::NotCoplanar { vertex: i, off: dist(v), plane: "the plane of vertices 0, 1 and 2" };
        }
    }
    let off = (vertices[first] - vertices[0]).dot(normal);
    PolygonError::NotCoplanar { vertex: first, off, plane: "the area-weighted plane through vertex 0" }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poly(v: &[[f64; 3]]) -> Result<Polygon, PolygonError> {
        build_polygon(v.iter().map(|a| DVec3::from_array(*a)).collect(), None, 1.0, 0)
    }

    fn area(p: &Polygon) -> f64 {
        p.triangles.iter().map(|t| 0.5 * cross2(p.local(t[1]) - p.local(t[0]), p.local(t[2]) - p.local(t[0]))).sum()
    }

    #[test]
    fn quad_either_winding() {
        let q = poly(&[[0., 0., 0.], [2., 0., 0.], [2., 0., 3.], [0., 0., 3.]]).unwrap();
        assert_eq!(q.triangles.len(), 2);
        assert!((area(&q) - 6.0).abs() < 1e-12);
        assert!((q.normal - DVec3::NEG_Y).length() < 1e-12);
        let r = poly(&[[0., 0., 3.], [2., 0., 3.], [2., 0., 0.], [0., 0., 0.]]).unwrap();
        assert!((area(&r) - 6.0).abs() < 1e-12);
    }

    #[test]
    fn concave_l_shape() {
        let l = poly(&[[0., 0., 0.], [2., 0., 0.], [2., 1., 0.], [1., 1., 0.], [1., 2., 0.], [0., 2., 0.]]).unwrap();
        assert_eq!(l.triangles.len(), 4);
        assert!((area(&l) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_polygons() {
        assert!(poly(&[[0., 0., 0.], [1., 0., 0.]]).unwrap_err().to_string().contains("at least 3"));
        assert!(poly(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]]).unwrap_err().to_string().contains("zero area"));
        assert!(poly(&[[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 1.]]).unwrap_err().to_string().contains("coplanar"));
        let bowtie = poly(&[[0., 0., 0.], [2., 2., 0.], [2., 0., 0.], [0., 1., 0.]]).unwrap_err().to_string();
        assert!(bowtie.contains("self-intersecting"), "{bowtie}");
        // Symmetric: its lobes cancel (it was "zero area").
        let symmetric = poly(&[[0., 0., 0.], [2., 2., 0.], [2., 0., 0.], [0., 2., 0.]]).unwrap_err().to_string();
        assert!(symmetric.contains("self-intersecting"), "{symmetric}");
        // The vertex the user moved is named, measured from the plane of the first three.
        let lifted = poly(&[[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0.5, 1.5, 0.], [0., 1., 0.3]]).unwrap_err().to_string();
        assert!(lifted.contains("vertex 4 is 3.000e-1 off the plane of vertices 0, 1 and 2"), "{lifted}");
        assert!(poly(&[[0., 0., 0.], [0., 0., 0.], [1., 0., 0.], [1., 1., 0.]]).unwrap_err().to_string().contains("coincide"));
        assert!(poly(&[[0., 0., 0.], [1., 0., 0.], [1., 0., 0.], [1., 1., 0.]]).unwrap_err().to_string().contains("coincide"));
    }
}
