//! glTF 2.0 import against geometry computed apart: node transforms, primitive modes, mirroring
//! nodes, GLB and data URIs, sparse accessors, the material table, texture orientation, the
//! file's camera and lights, hostile files, and committed OBJ models round-tripped through GLB.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::gltf_writer::{primitive, Doc};
use common::{gpu, render};
use glam::{DMat4, DQuat, DVec3};
use gpurt::scene::{LightKind, MaterialKind, Scene};
use serde_json::json;
use std::path::Path;

const TRIANGLES: u32 = 4;

/// An OBJ corner: position, uv and normal indices.
type Corner = (usize, Option<usize>, Option<usize>);

/// Opt-in: the Khronos glTF validator on a file a test wrote, where `GPURT_GLTF_VALIDATOR`
/// names `tools/gltf-validate.mjs` (it needs node and `npm install -g gltf-validator`); without
/// it, nothing (the rest of the test still runs).
fn khronos_valid(path: &Path) {
    let Ok(script) = std::env::var("GPURT_GLTF_VALIDATOR") else { return };
    let out = std::process::Command::new("node").arg(&script).arg(path).output().unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    eprint!("{report}");
    assert!(out.status.success(), "the Khronos validator refuses {}:\n{report}", path.display());
}

/// A scene file placing `model` (a file in `dir`) under a camera looking down at the origin.
fn scene_with(dir: &Path, model: &str, extra: &str) -> Scene {
    let text = format!(
        "[camera]\nposition = [0.0, 6.0, -0.001]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n[render]\nwidth = 64\nheight = 64\n\
         [[lights]]\nposition = [1.0, 5.0, -1.0]\n[[gltf]]\nfile = \"{model}\"\n{extra}"
    );
    gpurt::scene::parse(&text, "test.toml", &gpurt::scene::Assets::Dir(dir.to_path_buf())).unwrap_or_else(|e| panic!("{e}"))
}

/// One triangle at (0,0,0), (1,0,0), (0,0,1) (its winding normal -y), as a mesh.
fn one_triangle(doc: &mut Doc) -> usize {
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    doc.push("meshes", json!({"primitives": [primitive(p, None, None, None, TRIANGLES)]}))
}

/// A parent with translation, rotation and scale over a child with a matrix: the triangle's
/// corners land where the two transforms, composed here, put them.
#[test]
fn node_transforms_compose_parent_after_child() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let mesh = one_triangle(&mut doc);
    let q = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let child_m = DMat4::from_translation(DVec3::new(0.0, 0.5, 0.0));
    let child = doc.push("nodes", json!({"mesh": mesh, "matrix": child_m.to_cols_array()}));
    let parent = doc.push(
        "nodes",
        json!({"children": [child], "translation": [1.0, 2.0, 3.0], "rotation": [q.x, q.y, q.z, q.w], "scale": [2.0, 2.0, 2.0]}),
    );
    doc.push("scenes", json!({"nodes": [parent]}));
    doc.write_gltf(&dir.path().join("t.gltf"));
    khronos_valid(&dir.path().join("t.gltf"));
    let scene = scene_with(dir.path(), "t.gltf", "");
    // Rotation by 90° about +y takes x to -z and z to x.
    let place = |p: DVec3| {
        let c = p + DVec3::new(0.0, 0.5, 0.0);
        let r = DVec3::new(c.z, c.y, -c.x);
        DVec3::new(1.0, 2.0, 3.0) + 2.0 * r
    };
    let want = [DVec3::ZERO, DVec3::X, DVec3::Z].map(place);
    assert_eq!(scene.triangles.len(), 1);
    for (got, want) in scene.triangles[0].v.iter().zip(want) {
        assert!((*got - want).length() < 1e-6, "{got} against {want}");
    }
}

/// A unit quad on y = 0 as TRIANGLES (indexed and not), TRIANGLE_STRIP and TRIANGLE_FAN: two
/// triangles each, covering the quad, every one wound to the same normal.
#[test]
fn strips_fans_and_unindexed_give_the_same_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let quad = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0];
    let mut doc = Doc::default();
    let p = doc.floats(&quad, "VEC3");
    let list = doc.indices(&[0, 1, 2, 0, 2, 3]);
    let strip_p = doc.floats(&[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0], "VEC3");
    let flat: Vec<f32> = [0, 1, 2, 0, 2, 3].iter().flat_map(|&i| quad[3 * i..3 * i + 3].to_vec()).collect();
    let soup = doc.floats(&flat, "VEC3");
    let prims = [
        primitive(p, Some(list), None, None, TRIANGLES),
        primitive(soup, None, None, None, TRIANGLES),
        primitive(strip_p, None, None, None, 5),
        primitive(p, None, None, None, 6),
    ];
    for (k, prim) in prims.into_iter().enumerate() {
        let mesh = doc.push("meshes", json!({"primitives": [prim]}));
        doc.push("nodes", json!({"mesh": mesh, "translation": [2.0 * k as f64, 0.0, 0.0]}));
    }
    doc.push("scenes", json!({"nodes": [0, 1, 2, 3]}));
    doc.write_gltf(&dir.path().join("q.gltf"));
    khronos_valid(&dir.path().join("q.gltf"));
    let scene = scene_with(dir.path(), "q.gltf", "");
    assert_eq!(scene.triangles.len(), 8);
    for (k, pair) in scene.triangles.chunks(2).enumerate() {
        let normals: Vec<DVec3> = pair.iter().map(|t| (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0])).collect();
        let area: f64 = normals.iter().map(|n| 0.5 * n.length()).sum();
        assert!((area - 1.0).abs() < 1e-9, "primitive {k}: area {area}");
        assert!(normals.iter().all(|n| n.y > 0.0), "primitive {k}: windings {normals:?}");
    }
}

/// A closed tetrahedron under a node that mirrors x: every face still winds outward (away
/// from the centre), as a mirrored OBJ's does.
#[test]
fn a_mirroring_node_keeps_faces_wound_outward() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    // Outward windings of the four faces.
    let i = doc.indices(&[0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]);
    let mesh = doc.push("meshes", json!({"primitives": [primitive(p, Some(i), None, None, TRIANGLES)]}));
    doc.push("nodes", json!({"mesh": mesh, "scale": [-1.0, 1.0, 1.0]}));
    doc.push("scenes", json!({"nodes": [0]}));
    doc.write_gltf(&dir.path().join("m.gltf"));
    khronos_valid(&dir.path().join("m.gltf"));
    let scene = scene_with(dir.path(), "m.gltf", "");
    let centre = DVec3::new(-0.25, 0.25, 0.25);
    for t in &scene.triangles {
        let n = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]);
        let mid = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
        assert!(n.dot(mid - centre) > 0.0, "a face winds inward: {:?}", t.v);
    }
}

/// Three nodes that place one closed mesh (one under a rotated parent, one mirroring) are
/// three instances of one stored mesh, and render as the loader's own placement of every node
/// (a named entry is read whole into one mesh) within 1/255, on every back end and the reference.
#[test]
fn nodes_that_share_a_mesh_are_instances_of_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    let i = doc.indices(&[0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]);
    let mesh = doc.push("meshes", json!({"primitives": [primitive(p, Some(i), None, None, TRIANGLES)]}));
    let a = doc.push("nodes", json!({"mesh": mesh, "translation": [-1.5, 0.0, 0.0]}));
    let b = doc.push("nodes", json!({"mesh": mesh, "translation": [1.5, 0.0, 0.0], "scale": [-1.0, 1.0, 1.0]}));
    let c = doc.push("nodes", json!({"mesh": mesh, "rotation": [0.0, 0.38268343, 0.0, 0.9238795]}));
    let parent = doc.push("nodes", json!({"children": [c], "translation": [0.0, 0.0, 1.2], "scale": [0.8, 0.8, 0.8]}));
    doc.push("scenes", json!({"nodes": [a, b, parent]}));
    doc.write_gltf(&dir.path().join("s.gltf"));
    khronos_valid(&dir.path().join("s.gltf"));
    let shared = scene_with(dir.path(), "s.gltf", "");
    assert_eq!((shared.shared_meshes.len(), shared.instances.len(), shared.triangles.len()), (1, 3, 0));
    assert_eq!(shared.placed_triangles(), 12);
    let whole = scene_with(dir.path(), "s.gltf", "name = \"whole\"\n");
    assert_eq!((whole.shared_meshes.len(), whole.instances.len(), whole.triangles.len()), (0, 0, 12));
    let want = common::cpu(&whole).image;
    let got = common::every_engine(&shared);
    for (what, image) in got {
        let c = gpurt::compare::compare(&want, &image).unwrap();
        assert!(c.p999 <= 1, "{what}: instances against the whole file placed: {}", c.to_json());
    }
}

/// Nodes that share a mesh of points only place nothing (no stored mesh, no instance), and a
/// node that scales its shared mesh flat is skipped with a warning (it has no inverse), as its
/// degenerate triangles were when flattened.
#[test]
fn shared_meshes_that_place_nothing_are_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let tri = one_triangle(&mut doc);
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0], "VEC3");
    let points = doc.push("meshes", json!({"primitives": [primitive(p, None, None, None, 0)]}));
    let nodes: Vec<usize> = [
        json!({"mesh": points}),
        json!({"mesh": points, "translation": [1.0, 0.0, 0.0]}),
        json!({"mesh": tri}),
        json!({"mesh": tri, "scale": [1.0, 0.0, 1.0]}),
    ]
    .into_iter()
    .map(|n| doc.push("nodes", n))
    .collect();
    doc.push("scenes", json!({"nodes": nodes}));
    doc.write_gltf(&dir.path().join("p.gltf"));
    khronos_valid(&dir.path().join("p.gltf"));
    let scene = scene_with(dir.path(), "p.gltf", "");
    assert_eq!((scene.shared_meshes.len(), scene.instances.len()), (1, 1), "{:?}", scene.warnings);
    assert!(scene.warnings.iter().any(|w| w.contains("skipped 1 nodes whose transform flattens")), "{:?}", scene.warnings);
    assert!(scene.warnings.iter().any(|w| w.contains("points and lines")), "{:?}", scene.warnings);
    assert_eq!(scene.meshes.len(), 1);
    assert_eq!(scene.meshes[0].n_triangles, 1);
    for (what, image) in common::every_engine(&scene) {
        assert!(image.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())), "{what}");
    }
}

/// The same document as `.gltf` with a data URI and as `.glb`, and a sparse accessor that
/// moves one corner: the same triangles, the moved corner where the sparse values put it.
#[test]
fn glb_data_uris_and_sparse_accessors_load_alike() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    // Its own copy of the corners under the sparse accessor (two accessors on one view need a
    // byteStride, says the validator).
    let corners: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    let base = doc.view(&corners);
    let sparse_i = doc.view(&2u32.to_le_bytes());
    let sparse_v: Vec<u8> = [0.0f32, 0.5, 2.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    let sparse_v = doc.view(&sparse_v);
    let moved = doc.push(
        "accessors",
        json!({"bufferView": base, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 0.5, 2],
               "sparse": {"count": 1, "indices": {"bufferView": sparse_i, "componentType": 5125}, "values": {"bufferView": sparse_v}}}),
    );
    let prims = [primitive(p, None, None, None, TRIANGLES), primitive(moved, None, None, None, TRIANGLES)];
    doc.push("meshes", json!({"primitives": prims}));
    doc.push("nodes", json!({"mesh": 0}));
    doc.push("scenes", json!({"nodes": [0]}));
    doc.write_gltf(&dir.path().join("a.gltf"));
    khronos_valid(&dir.path().join("a.gltf"));
    doc.write_glb(&dir.path().join("a.glb"));
    khronos_valid(&dir.path().join("a.glb"));
    let (a, b) = (scene_with(dir.path(), "a.gltf", ""), scene_with(dir.path(), "a.glb", ""));
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.triangles.len(), 2);
    assert_eq!(a.triangles[1].v[2], DVec3::new(0.0, 0.5, 2.0));
    assert_eq!(a.triangles[1].v[0], DVec3::ZERO);
}

/// The material table: base colour, metal → mirror, transmission → glass with its ior, rough
/// Phong; what is not modelled warned once per kind.
#[test]
fn materials_map_as_the_table_says() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let materials = [
        json!({"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.2, 0.1, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}}),
        json!({"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.5, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.1}}),
        json!({"pbrMetallicRoughness": {"metallicFactor": 0.0}, "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.33}}}),
        json!({"alphaMode": "MASK", "emissiveFactor": [1.0, 0.0, 0.0]}),
        json!({"alphaMode": "MASK"}),
    ];
    let p = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    let mut prims = Vec::new();
    for m in materials {
        let ix = doc.push("materials", m);
        prims.push(primitive(p, None, None, Some(ix), TRIANGLES));
    }
    doc.push("meshes", json!({"primitives": prims}));
    doc.push("nodes", json!({"mesh": 0}));
    doc.push("scenes", json!({"nodes": [0]}));
    doc.extra.insert("extensionsUsed".into(), json!(["KHR_materials_transmission", "KHR_materials_ior"]));
    doc.write_gltf(&dir.path().join("mat.gltf"));
    khronos_valid(&dir.path().join("mat.gltf"));
    let scene = scene_with(dir.path(), "mat.gltf", "");
    let of = |k: usize| &scene.materials[scene.triangles[k].material_ix];
    assert_eq!((of(0).kind, of(0).color, of(0).ks), (MaterialKind::Phong, DVec3::new(0.8, 0.2, 0.1).as_vec3().as_dvec3(), 0.0));
    assert_eq!((of(1).kind, of(1).color), (MaterialKind::Mirror, DVec3::new(0.9, 0.8, 0.5).as_vec3().as_dvec3()));
    assert_eq!(of(2).kind, MaterialKind::Glass);
    assert!((of(2).ior - 1.33).abs() < 1e-6);
    let warned = |needle: &str| scene.warnings.iter().filter(|w| w.contains(needle)).count();
    assert_eq!((warned("alphaMode MASK"), warned("emissive")), (1, 1), "{:?}", scene.warnings);
}

/// glTF's uv origin is the image's top-left: a quad facing the camera with uv (0, 0) at its
/// corner on the image's upper left shows the texture's top-left quadrant (red) there, on both
/// engines; the image read from a percent-encoded URI and from a GLB's buffer view is the same.
#[test]
fn texture_origin_is_the_image_top_left() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("quadrants.png");
    image::RgbImage::from_fn(64, 64, |x, y| match (x < 32, y < 32) {
        (true, true) => image::Rgb([255, 0, 0]),
        (false, true) => image::Rgb([0, 255, 0]),
        (true, false) => image::Rgb([0, 0, 255]),
        (false, false) => image::Rgb([255, 255, 0]),
    })
    .save(&png)
    .unwrap();
    let mut doc = Doc::default();
    // The camera above looks down (-y) with up +z and its right -x: the image's upper left is
    // at +x, +z. That corner gets uv (0, 0).
    let p = doc.floats(&[1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, -1.0, 1.0, 0.0, -1.0], "VEC3");
    let uv = doc.floats(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0], "VEC2");
    let i = doc.indices(&[0, 2, 1, 0, 3, 2]);
    doc.push("images", json!({"uri": "quadrants.png"}));
    doc.push("textures", json!({"source": 0}));
    doc.push(
        "materials",
        json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 1.0}}),
    );
    doc.push("meshes", json!({"primitives": [primitive(p, Some(i), Some(uv), Some(0), TRIANGLES)]}));
    doc.push("nodes", json!({"mesh": 0}));
    doc.push("scenes", json!({"nodes": [0]}));
    doc.write_gltf(&dir.path().join("tex.gltf"));
    khronos_valid(&dir.path().join("tex.gltf"));
    // The same image inside a GLB's binary chunk (a buffer view), and under a name with a space
    // (its URI percent-encoded).
    std::fs::copy(&png, dir.path().join("quad rants.png")).unwrap();
    doc.arrays["images"][0] = json!({"uri": "quad%20rants.png"});
    doc.write_gltf(&dir.path().join("spaced.gltf"));
    khronos_valid(&dir.path().join("spaced.gltf"));
    let view = doc.view(&std::fs::read(&png).unwrap());
    doc.arrays["images"][0] = json!({"bufferView": view, "mimeType": "image/png"});
    doc.write_glb(&dir.path().join("tex.glb"));
    khronos_valid(&dir.path().join("tex.glb"));
    let scene_of = |file: &str| {
        let text = format!(
            "[camera]\nposition = [0.0, 3.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = 30.0\n\
             [render]\nwidth = 40\nheight = 40\nambient = 1.0\n[[gltf]]\nfile = \"{file}\"\n"
        );
        gpurt::scene::parse(&text, "t.toml", &gpurt::scene::Assets::Dir(dir.path().to_path_buf())).unwrap()
    };
    let scene = scene_of("tex.gltf");
    for other in ["spaced.gltf", "tex.glb"] {
        assert_eq!(scene_of(other).textures[0].levels, scene.textures[0].levels, "{other}: another image");
    }
    let check = |engine: &str, img: &gpurt::image_io::Image| {
        // The quad spans the middle 2/(2·3·tan 15°) = 1.24 of the view: a pixel well inside each quadrant.
        for ((x, y), (name, want)) in [((14, 14), ("red", 0)), ((26, 14), ("green", 1)), ((14, 26), ("blue", 2))] {
            let px = img.get(x, y);
            let top = (0..3).max_by(|a, b| px[*a].total_cmp(&px[*b])).unwrap();
            assert_eq!(top, want, "{engine}: ({x}, {y}) should be {name}: {px:?}");
        }
    };
    check("f64", &common::cpu(&scene).image);
    if let Some(ctx) = gpu() {
        check("gpu", &render(ctx, &scene).image);
    }
}

/// `gpurt render model.gltf` uses the file's camera (its yfov, its aspect ratio for the
/// height) and lights (the strongest at intensity 1); a file with neither is framed and lit
/// by default, and says so.
#[test]
fn a_file_alone_brings_its_camera_and_lights() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = Doc::default();
    let mesh = one_triangle(&mut doc);
    doc.push("cameras", json!({"type": "perspective", "perspective": {"yfov": 0.6, "aspectRatio": 2.0, "znear": 0.1}}));
    doc.push("nodes", json!({"mesh": mesh}));
    doc.push("nodes", json!({"camera": 0, "translation": [0.0, 1.0, 5.0]}));
    doc.extra.insert(
        "extensions".into(),
        json!({"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": 100.0, "color": [1.0, 0.5, 0.5]}, {"type": "directional", "intensity": 2.0}]}}),
    );
    doc.extra.insert("extensionsUsed".into(), json!(["KHR_lights_punctual"]));
    doc.push("nodes", json!({"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0.0, 5.0, 0.0]}));
    doc.push(
        "nodes",
        json!({"extensions": {"KHR_lights_punctual": {"light": 1}}, "rotation": [-std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f64::consts::FRAC_1_SQRT_2]}),
    );
    doc.push("scenes", json!({"nodes": [0, 1, 2, 3]}));
    doc.write_glb(&dir.path().join("lit.glb"));
    khronos_valid(&dir.path().join("lit.glb"));
    let scene = gpurt::scene::load_file(&dir.path().join("lit.glb")).unwrap_or_else(|e| panic!("{e}"));
    assert!((scene.camera.position - DVec3::new(0.0, 1.0, 5.0)).length() < 1e-6);
    assert!((scene.camera.fov - 0.6f64.to_degrees()).abs() < 1e-4);
    assert!((scene.camera.look_at - scene.camera.position).normalize().dot(DVec3::NEG_Z) > 0.9999);
    assert_eq!((scene.render.width, scene.render.height), (640, 320));
    assert_eq!(scene.lights.len(), 2);
    // The point light (100 cd) is 5 from the triangle's middle: 4 there, brighter than 2 lux.
    let LightKind::Point(p) = scene.lights[0].kind else { panic!("a point light first") };
    assert!((p - DVec3::new(0.0, 5.0, 0.0)).length() < 1e-6 && (scene.lights[0].intensity - 1.0).abs() < 1e-9);
    let LightKind::Directional(d) = scene.lights[1].kind else { panic!("then the directional light") };
    assert!(d.dot(DVec3::NEG_Y) > 0.9999, "rotated -90° about x, its -z points down: {d}");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);

    let mut bare = Doc::default();
    let mesh = one_triangle(&mut bare);
    bare.push("nodes", json!({"mesh": mesh}));
    bare.write_glb(&dir.path().join("bare.glb"));
    khronos_valid(&dir.path().join("bare.glb"));
    let scene = gpurt::scene::load_file(&dir.path().join("bare.glb")).unwrap();
    assert!(scene.warnings.iter().any(|w| w.contains("no camera")) && scene.warnings.iter().any(|w| w.contains("no lights")));
    let (right, up, forward) = scene.camera.basis();
    let t = (scene.camera.fov.to_radians() / 2.0).tan();
    for v in scene.triangles[0].v {
        let d = v - scene.camera.position;
        let (x, y) = (d.dot(right) / d.dot(forward), d.dot(up) / d.dot(forward));
        assert!(x.abs() < t * 640.0 / 480.0 && y.abs() < t, "corner {v} outside the framing view");
    }
}

/// Hostile and broken files: exit 2 with a message naming the file and what in it.
#[test]
fn bad_files_name_the_file_and_the_json_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = |f: &dyn Fn(&mut Doc)| {
        let mut doc = Doc::default();
        let mesh = one_triangle(&mut doc);
        doc.push("nodes", json!({"mesh": mesh}));
        f(&mut doc);
        doc
    };
    std::fs::write(d.join("syntax.gltf"), "{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [").unwrap();
    let mut missing = base(&|_| {}).json(Some("gone.bin".into()));
    missing["buffers"][0]["uri"] = json!("gone.bin");
    std::fs::write(d.join("missing.gltf"), missing.to_string()).unwrap();
    base(&|doc| doc.arrays["accessors"][0]["count"] = json!(1000)).write_gltf(&d.join("range.gltf"));
    base(&|doc| {
        doc.extra.insert("extensionsRequired".into(), json!(["KHR_draco_mesh_compression"]));
        doc.extra.insert("extensionsUsed".into(), json!(["KHR_draco_mesh_compression"]));
    })
    .write_gltf(&d.join("draco.gltf"));
    base(&|doc| {
        let i = doc.indices(&[0, 1, 7]);
        doc.arrays["meshes"][0]["primitives"][0]["indices"] = json!(i);
    })
    .write_gltf(&d.join("index.gltf"));
    base(&|doc| doc.arrays["nodes"][0]["mesh"] = json!(5)).write_gltf(&d.join("dangling.gltf"));
    let cases = [
        ("syntax.gltf", "not a readable glTF file"),
        ("missing.gltf", "`buffers[0].uri`"),
        ("range.gltf", "`accessors[0]` reaches past the end of `bufferViews[0]`"),
        ("draco.gltf", "`KHR_draco_mesh_compression`, which gpurt does not read"),
        ("index.gltf", "index 7 is past its 3 vertices"),
        ("dangling.gltf", "`nodes[0].mesh`"),
    ];
    for (file, needle) in cases {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(["render", file, "-o", "out.png", "-q", "--cpu", "--width", "8", "--height", "8"])
            .current_dir(d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(file) && err.contains(needle), "{file}: expected {needle:?} in {err}");
        assert!(!d.join("out.png").exists(), "{file}: an output was written");
    }
}

/// The committed OBJ models written as GLB (positions, normals where the OBJ has them, uvs,
/// one index per corner) render as the OBJ does: every pixel within 1/255 on both engines.
#[test]
fn committed_obj_models_round_trip_through_glb() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["icosphere", "icosphere_coarse", "torus", "grid", "cube"] {
        let obj = gpurt::scene::obj::load_obj(&common::repo().join(format!("scenes/models/{name}.obj"))).unwrap();
        let mut doc = Doc::default();
        let corners: Vec<_> =
            obj.triangles.iter().flat_map(|t| (0..3).map(move |k| (t.position[k], t.uv[k], t.normal[k]))).collect();
        // Without normals an OBJ is smoothed by default and a glTF flat (as its specification
        // says): such models are compared flat (`smooth = false` on both); the GLB shares its
        // vertices by position where the OBJ has neither uvs nor normals.
        let shared = corners.iter().all(|c| c.2.is_none() && c.1.is_none());
        let smooth = corners.iter().all(|c| c.2.is_some());
        let flat = |f: &dyn Fn(&Corner) -> Vec<f32>| corners.iter().flat_map(f).collect::<Vec<f32>>();
        let p = if shared {
            let p: Vec<f32> = obj.positions.iter().flat_map(|v| v.to_array().map(|x| x as f32)).collect();
            doc.floats(&p, "VEC3")
        } else {
            doc.floats(&flat(&|c| obj.positions[c.0].to_array().map(|x| x as f32).to_vec()), "VEC3")
        };
        let mut attributes = json!({"POSITION": p});
        if corners.iter().all(|c| c.2.is_some()) {
            attributes["NORMAL"] =
                json!(doc.floats(&flat(&|c| obj.normals[c.2.unwrap()].to_array().map(|x| x as f32).to_vec()), "VEC3"));
        }
        if corners.iter().all(|c| c.1.is_some()) {
            // glTF's v runs down the image.
            let uv = flat(&|c| {
                let t = obj.uvs[c.1.unwrap()];
                vec![t.x as f32, 1.0 - t.y as f32]
            });
            attributes["TEXCOORD_0"] = json!(doc.floats(&uv, "VEC2"));
        }
        let mut prim = json!({"attributes": attributes, "mode": TRIANGLES});
        if shared {
            let ix: Vec<u32> = corners.iter().map(|c| c.0 as u32).collect();
            prim["indices"] = json!(doc.indices(&ix));
        }
        doc.push("meshes", json!({"primitives": [prim]}));
        doc.push("nodes", json!({"mesh": 0}));
        doc.write_glb(&dir.path().join(format!("{name}.glb")));
        khronos_valid(&dir.path().join(format!("{name}.glb")));
        let obj_path = common::repo().join(format!("scenes/models/{name}.obj"));
        let text = |key: &str, file: &str| {
            format!(
                "[camera]\nposition = [1.6, 1.9, -3.1]\nlook_at = [0.0, 0.0, 0.0]\nfov = 45.0\n[render]\nwidth = 96\nheight = 72\n\
                 [textures]\nchecker = {:?}\n[[lights]]\nposition = [-3.0, 4.0, -2.0]\n\
                 [materials.m]\ntype = \"phong\"\ncolor = [0.9, 0.8, 0.7]\ntexture = \"checker\"\n[[{key}]]\nfile = {file:?}\nmaterial = \"m\"\n\
                 smooth = {smooth}\n",
                common::repo().join("scenes/textures/checker.png").display().to_string()
            )
        };
        let assets = gpurt::scene::Assets::Dir(dir.path().to_path_buf());
        let a = gpurt::scene::parse(&text("meshes", &obj_path.display().to_string()), "a.toml", &assets).unwrap();
        let b = gpurt::scene::parse(&text("gltf", &format!("{name}.glb")), "b.toml", &assets).unwrap();
        let check = |engine: &str, x: &gpurt::image_io::Image, y: &gpurt::image_io::Image| {
            let c = gpurt::compare::compare(x, y).unwrap();
            assert!(c.max <= 1, "{name} on {engine}: {}", c.to_json());
        };
        check("f64", &common::cpu(&a).image, &common::cpu(&b).image);
        if let Some(ctx) = gpu() {
            check("gpu", &render(ctx, &a).image, &render(ctx, &b).image);
        }
    }
}
