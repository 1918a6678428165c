//! The contracts the fuzz targets check, shared with tests/fuzz_regressions.rs (which replays
//! every input the fuzzers ever found against them on stable Rust): no panic on any input, reads
//! and loops bounded (libFuzzer's -timeout and -rss_limit_mb enforce those), an accepted scene
//! encodes to finite f32 values, and an accepted polygon's triangles cover exactly its area.

use gpurt::encode::{encode, Encoded};
use gpurt::prepare::prepare;
use gpurt::scene::{parse, Assets};
use gpurt::{BvhChoice, RenderOptions};
use std::path::PathBuf;

/// Where targets that need a file write their input (one per process and target).
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gpurt-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir.join(name)
}

fn all_finite(values: impl IntoIterator<Item = f32>) -> bool {
    values.into_iter().all(f32::is_finite)
}

/// Every float the kernel reads is finite.
pub fn encoded_is_finite(e: &Encoded) -> bool {
    let p = &e.params;
    let params = [p.p00, p.du, p.dv, p.background].into_iter().flatten().chain([p.ambient, p.inv_samples, p.cone_spread]);
    let spheres = e.spheres.iter().flat_map(|s| s.center.into_iter().chain([s.radius]).chain(s.frame));
    let polygons = e.polygons.iter().flat_map(|q| [q.origin, q.normal, q.u_axis, q.v_axis].into_iter().flatten().chain(q.bbox));
    let poly_tris = e.poly_tris.iter().flat_map(|t| [t.l0, t.l1, t.l2, t.uv01].into_iter().flatten().chain(t.uv2));
    let discs = e.discs.iter().flat_map(|d| {
        [d.origin, d.normal, d.u_axis, d.v_axis].into_iter().flatten().chain(d.center).chain([
            d.radius2,
            d.inner2,
            d.uv_mul,
            d.uv_offset,
        ])
    });
    let planes = e.planes.iter().flat_map(|q| {
        [q.origin, q.normal, q.u_axis, q.v_axis].into_iter().flatten().chain([q.uv_scale, q.uv_offset_u, q.uv_offset_v])
    });
    let boxes = e
        .boxes
        .iter()
        .flat_map(|b| [b.origin, b.x_axis, b.y_axis, b.z_axis, b.lo, b.hi, b.uv_mul, b.uv_lo, b.uv_hi].into_iter().flatten());
    let cylinders = e.cylinders.iter().flat_map(|c| {
        [c.origin, c.axis, c.x_axis, c.z_axis]
            .into_iter()
            .flatten()
            .chain(c.cap_u)
            .chain(c.cap_v)
            .chain([c.radius, c.lo, c.hi, c.v_origin, c.inv_len])
    });
    let triangles = e.triangles.iter().flat_map(|t| [t.v0, t.v1, t.v2].into_iter().flatten());
    let shades = e.tri_shades.iter().flat_map(|t| [t.n0, t.n1, t.n2].into_iter().flatten().chain(t.uv01).chain(t.uv2));
    let lights = e.lights.iter().flat_map(|l| l.position.into_iter().chain(l.radiance));
    let materials = e.materials.iter().flat_map(|m| m.color.into_iter().chain([m.ka, m.kd, m.ks, m.shininess, m.reflect, m.ior]));
    let nodes = e.bvh_nodes.iter().flat_map(|n| n.frame[..3].iter().map(|b| f32::from_bits(*b)));
    all_finite(params)
        && all_finite(spheres)
        && all_finite(polygons)
        && all_finite(poly_tris)
        && all_finite(discs)
        && all_finite(planes)
        && all_finite(boxes)
        && all_finite(cylinders)
        && all_finite(triangles)
        && all_finite(shades)
        && all_finite(lights)
        && all_finite(materials)
        && all_finite(nodes)
}

/// Scene text: parsed and validated without panicking; an accepted scene encodes (with and
/// without a BVH) to finite f32 values. Textures and meshes resolve against a folder that does
/// not exist, so they fail to read, as they must, with an error.
pub fn scene(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let assets = Assets::Dir(PathBuf::from("/nonexistent/gpurt-fuzz"));
    if let Ok(scene) = parse(&text, "fuzz.toml", &assets) {
        for bvh in [BvhChoice::Auto, BvhChoice::Always] {
            // A scene over the render limits is refused before anything is prepared.
            let Ok(prepared) = prepare(&scene, &RenderOptions { bvh, ..Default::default() }) else { return };
            let e = encode(&prepared);
            assert!(encoded_is_finite(&e), "an accepted scene encodes to non-finite f32 values:\n{text}");
        }
    }
}

/// OBJ and MTL bytes: read without panicking (errors name a line).
pub fn obj(data: &[u8]) {
    let path = scratch("fuzz.obj");
    std::fs::write(&path, data).expect("write the input");
    if let Err(e) = gpurt::scene::obj::load_obj(&path) {
        assert!(!e.message.is_empty());
    }
    let mtl = scratch("fuzz.mtl");
    std::fs::write(&mtl, data).expect("write the input");
    let _ = gpurt::scene::obj::load_mtl(&mtl);
}

/// A polygon from bytes (each 3 bytes one vertex on a small integer grid, with a few planes):
/// validated and triangulated without panicking; when accepted, its triangles cover exactly the
/// polygon's area (the shoelace formula in its own frame).
pub fn polygon(data: &[u8]) {
    if data.len() < 10 {
        return;
    }
    let tilt = data[0] as f64 / 64.0;
    let vertices: Vec<[f64; 3]> = data[1..]
        .chunks_exact(3)
        .take(gpurt::limits::MAX_POLYGON_VERTICES + 1)
        .map(|c| {
            let (x, y) = (c[0] as i8 as f64, c[1] as i8 as f64);
            [x, y, tilt * x + (c[2] % 4) as f64 * 1e-9]
        })
        .collect();
    let text = format!(
        "[camera]\nposition = [0, 0, -400]\nlook_at = [0, 0, 0]\n[materials.m]\ntype = \"phong\"\n[[polygons]]\nvertices = {vertices:?}\nmaterial = \"m\"\n"
    );
    let Ok(scene) = parse(&text, "fuzz.toml", &Assets::Dir(PathBuf::from("/nonexistent/gpurt-fuzz"))) else { return };
    let poly = &scene.polygons[0];
    let local: Vec<_> = (0..poly.vertices.len()).map(|i| poly.local(i)).collect();
    let shoelace: f64 = (0..local.len()).map(|i| local[i].perp_dot(local[(i + 1) % local.len()])).sum::<f64>() / 2.0;
    let tris: f64 = poly.triangles.iter().map(|t| (local[t[1]] - local[t[0]]).perp_dot(local[t[2]] - local[t[0]]) / 2.0).sum();
    let extent = local.iter().map(|p| p.length()).fold(0.0, f64::max);
    assert!(
        (shoelace.abs() - tris).abs() <= 1e-9 * extent * extent + 1e-9,
        "triangles cover {tris}, the polygon {shoelace}:\n{text}"
    );
    assert!(poly.triangles.iter().all(|t| t.iter().all(|&i| i < poly.vertices.len())));
    assert!(encoded_is_finite(&encode(&prepare(&scene, &RenderOptions::default()).expect("within the limits"))));
}

/// Image bytes as a PNG, JPEG or EXR file for `gpurt compare`, and as a tile or partial for
/// `gpurt assemble` and `merge` (header, then rows): decoded or refused, no panic.
pub fn image(data: &[u8]) {
    for name in ["fuzz.png", "fuzz.exr", "fuzz.jpg"] {
        let path = scratch(name);
        std::fs::write(&path, data).expect("write the input");
        let _ = gpurt::image_io::load(&path);
        if let Ok(info) = gpurt::image_io::read_tile_info(&path) {
            if let Ok(mut rows) = gpurt::image_io::PieceRows::open(&path, &info) {
                for _ in 0..info.region.height() {
                    if rows.next_row().is_err() {
                        break;
                    }
                }
            }
        }
    }
}
