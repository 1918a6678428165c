//! Triangle meshes: watertightness (no background through a closed mesh, also at 1e3 from the
//! origin and at grazing angles), BVH against the brute-force loop, OBJ errors through scenes.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render, repo, scene_text};
use glam::DVec3;

const MAGENTA: [f32; 3] = [1.0, 0.0, 1.0];

/// A white, ambient-only mesh over a magenta background.
fn crack_scene(camera: [f64; 3], look_at: [f64; 3], mesh: &str, extra: &str, size: u32) -> String {
    format!(
        "[camera]\nposition = {camera:?}\nlook_at = {look_at:?}\nfov = 40.0\n[render]\nwidth = {size}\nheight = {size}\n\
         background = [1.0, 0.0, 1.0]\nambient = 1.0\n[materials.white]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\n\
         [[meshes]]\nfile = \"models/{mesh}\"\nmaterial = \"white\"\n{extra}\n"
    )
}

/// Pixels whose f64 centre ray certainly hits (per `inside`) but that show the background, the
/// most of gpurt's triangle test and (where the adapter has ray queries) the driver's.
fn cracks(scene_toml: &str, inside: impl Fn(DVec3, DVec3) -> bool) -> (usize, usize) {
    let Some(ctx) = gpu() else { return (0, 1) };
    let scene = scene_text(scene_toml);
    let [p00, du, dv] = gpurt::prepare::pixel_basis(&scene.camera, &scene.render);
    let (mut holes, mut covered) = (0, 0);
    for accel in common::accels(ctx) {
        let out = common::render_with(ctx, &scene, &common::with_accel(accel));
        let (mut here, mut seen) = (0, 0);
        for y in 0..scene.render.height {
            for x in 0..scene.render.width {
                let d = (p00 + (x as f64 + 0.5) * du + (y as f64 + 0.5) * dv).normalize();
                if inside(scene.camera.position, d) {
                    seen += 1;
                    here += usize::from(out.image.get(x, y) == MAGENTA);
                }
            }
        }
        eprintln!("{accel:?}: {here} holes in {seen} covered pixels");
        (holes, covered) = (holes.max(here), seen);
    }
    (holes, covered)
}

/// The icosphere's inradius: the nearest face plane to its centre (the mesh contains that ball).
fn icosphere_inradius() -> f64 {
    let mesh = gpurt::scene::obj::load_obj(&repo().join("scenes/models/icosphere.obj")).unwrap();
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.position.map(|i| mesh.positions[i]);
            (b - a).cross(c - a).normalize().dot(a).abs()
        })
        .fold(f64::INFINITY, f64::min)
}

fn hits_ball(center: DVec3, radius: f64) -> impl Fn(DVec3, DVec3) -> bool {
    move |o, d| {
        let f = center - o;
        f.dot(d) > 0.0 && (f - f.dot(d) * d).length() < radius * (1.0 - 1e-3)
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn closed_icosphere_has_no_cracks_at_the_origin_and_far_from_it() {
    if gpu().is_none() {
        return;
    }
    let r = icosphere_inradius();
    for offset in [0.0, 1e3] {
        let c = DVec3::splat(offset);
        let toml = crack_scene(
            (c + DVec3::new(0.3, 0.4, -3.0)).to_array(),
            c.to_array(),
            "icosphere.obj",
            &format!("translate = {:?}", c.to_array()),
            96,
        );
        let (holes, covered) = cracks(&toml, hits_ball(c, r));
        assert!(covered > 2000, "{covered}");
        assert_eq!(holes, 0, "{holes} background pixels inside the icosphere at offset {offset}");
    }
}

/// The grid mesh spans [-1, 1]² in z = 0 (scaled and placed by the scene).
fn hits_square(half: f64) -> impl Fn(DVec3, DVec3) -> bool {
    move |o, d| {
        let t = -o.z / d.z;
        let p = o + t * d;
        t > 0.0 && p.x.abs() < half * (1.0 - 1e-3) && p.y.abs() < half * (1.0 - 1e-3)
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn planar_grid_has_no_cracks_face_on_or_grazing() {
    if gpu().is_none() {
        return;
    }
    // Face on, with the 16×16 grid's edges through pixel centres: 33 pixels across 2 units, so
    // every other pixel centre lies on an edge or a vertex.
    let d = 1.0 / (20f64.to_radians().tan()) * 33.0 / 32.0;
    let toml = crack_scene([0.0, 0.0, -d], [0.0, 0.0, 0.0], "grid.obj", "", 33);
    let (holes, covered) = cracks(&toml, hits_square(1.0));
    assert!(covered > 900, "{covered}");
    assert_eq!(holes, 0, "{holes} background pixels through the face-on grid");
    // Grazing: 4 degrees above the plane.
    let a = 4f64.to_radians();
    let toml = crack_scene([0.0, -2.5 * a.cos(), -2.5 * a.sin()], [0.0, 0.0, 0.0], "grid.obj", "", 128);
    let (holes, covered) = cracks(&toml, hits_square(1.0));
    assert!(covered > 300, "{covered}");
    assert_eq!(holes, 0, "{holes} background pixels through the grazing grid");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn bvh_and_brute_force_agree() {
    let Some(ctx) = gpu() else { return };
    // The meshes scene without its torus: the brute-force loop over ~1300 triangles stays under
    // lavapipe's cap of 65535 loop iterations per invocation (per sample pass) even for the glass
    // icosphere's ray trees; that cap is why brute force is only a debug option.
    let text = std::fs::read_to_string(repo().join("scenes/meshes.toml")).unwrap();
    let start = text.find("[[meshes]]\nfile = \"models/torus.obj\"").unwrap();
    let end = start + text[start..].find("\n\n").unwrap();
    let scene = scene_text(&format!("{}{}", &text[..start], &text[end..]));
    assert_eq!(scene.triangles.len(), 1280 + 12);
    let run = |bvh| common::render_with(ctx, &scene, &gpurt::RenderOptions { bvh, ..Default::default() });
    let (a, b) = (run(gpurt::BvhChoice::Always), run(gpurt::BvhChoice::Never));
    assert!(a.bvh.is_some() && b.bvh.is_none());
    assert_eq!(a.stats.n_bvh_overflow, 0);
    // The same closest hits with the same arithmetic: identical pixels, except that a ray through
    // an edge shared at exactly equal t may take the other triangle of the edge.
    let differ = a.image.pixels.iter().zip(&b.image.pixels).filter(|(p, q)| p != q).count();
    assert!(differ <= a.image.pixels.len() / 1000, "{differ} pixels differ between BVH and brute force");
    assert_eq!(a.stats.n_rays, b.stats.n_rays);
}

#[test]
fn obj_errors_name_the_obj_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
    write("bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
    write("bad_number.obj", "v 0 0 0\nv 1 0 zero\n");
    write("bad_mtl.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl nope\nf 1 2 3\n");
    write("m.mtl", "newmtl wood\nKd 0.5 0.3 0.1\n");
    write("tex.obj", "mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\nf 1 2 3\n");
    write("t.mtl", "newmtl t\nmap_Kd missing.png\n");
    let cases = [
        ("missing.obj", "missing.obj: cannot read"),
        ("bad_index.obj", "bad_index.obj:4: vertex index 4 out of range"),
        ("bad_number.obj", "bad_number.obj:2: malformed number `zero`"),
        ("bad_mtl.obj", "bad_mtl.obj:5: unknown material `nope`"),
        ("tex.obj", "missing.png"),
    ];
    for (file, needle) in cases {
        let text = format!("[camera]\nposition = [0, 0, -3]\nlook_at = [0, 0, 0]\n[[meshes]]\nfile = \"{file}\"\n");
        let e = gpurt::scene::parse(&text, "scene.toml", &gpurt::scene::Assets::Dir(dir.path().to_path_buf())).unwrap_err();
        assert_eq!((e.line, e.file.as_str()), (5, "scene.toml"), "{e}");
        assert!(e.message.contains(needle), "{file}: {e}");
    }
}

/// Glass needs a closed surface: a tetrahedron missing a face is reported (naming the OBJ line of
/// a vertex on the gap), a closed one is not, also when a corner is repeated as a separate vertex
/// (a UV seam) or when only a phong mesh is open.
#[test]
fn glass_on_an_open_mesh_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
    let v = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
    write("closed.obj", &format!("{v}f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"));
    write("open.obj", &format!("{v}f 1 3 2\nf 1 2 4\nf 1 4 3\n"));
    write("seam.obj", &format!("{v}v 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 5 3\nf 2 3 4\n"));
    let warnings = |file: &str, material: &str| {
        let text = format!(
            "[camera]\nposition = [0, 0, -3]\nlook_at = [0, 0, 0]\n[materials.m]\ntype = \"{material}\"\n\
             [[meshes]]\nfile = \"{file}\"\nmaterial = \"m\"\n"
        );
        let scene = gpurt::scene::parse(&text, "scene.toml", &gpurt::scene::Assets::Dir(dir.path().to_path_buf())).unwrap();
        scene.warnings.into_iter().filter(|w| w.contains("open surface")).collect::<Vec<_>>()
    };
    let open = warnings("open.obj", "glass");
    assert_eq!(open.len(), 1, "{open:?}");
    assert!(open[0].contains("open.obj:2: glass on an open surface: 3 edges of the mesh's 3 glass triangles"), "{}", open[0]);
    assert!(warnings("closed.obj", "glass").is_empty());
    assert!(warnings("seam.obj", "glass").is_empty());
    assert!(warnings("open.obj", "phong").is_empty());
}

#[test]
fn mesh_materials_transforms_and_normals() {
    let scene = common::scene_file("meshes.toml");
    assert_eq!(scene.triangles.len(), 1280 + 2304 + 12);
    let cube: Vec<_> = scene.triangles.iter().filter(|t| scene.materials[t.material_ix].name.ends_with(":crate")).collect();
    assert_eq!(cube.len(), 12, "the cube keeps its MTL material");
    let crate_mat = &scene.materials[cube[0].material_ix];
    assert!(crate_mat.texture_ix.is_some() && (crate_mat.ks - 0.2).abs() < 1e-12);
    // Flat torus: every corner normal is the face normal; smooth icosphere: corner normals point
    // out of its centre (translate [-1.4, 0.8, 0], scale 0.8).
    let ico_center = DVec3::new(-1.4, 0.8, 0.0);
    for t in scene.triangles.iter().take(1280) {
        for (v, n) in t.v.iter().zip(&t.n) {
            assert!((*v - ico_center).normalize().dot(*n) > 0.99);
            assert!(((*v - ico_center).length() - 0.8).abs() < 1e-6);
        }
    }
    for t in &scene.triangles[1280..1280 + 2304] {
        let ng = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).normalize();
        assert!(t.n.iter().all(|n| (*n - ng).length() < 1e-9));
    }
}

/// The centre ray of a 1×1 image runs exactly along the view axis (p00 + ½du + ½dv cancels
/// exactly in f32). Cubes placed so that the ray runs along a face plane, an edge or through a
/// corner, for every axis and direction: the BVH's slab test (origin on the slab planes, zero
/// direction components) and the watertight triangle test must find every one.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn axis_aligned_rays_find_cubes_touching_their_planes() {
    let Some(ctx) = gpu() else { return };
    let mut missed = Vec::new();
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut forward = [0.0; 3];
            forward[axis] = sign;
            let up = if axis == 1 { [0.0, 0.0, 1.0] } else { [0.0, 1.0, 0.0] };
            // Cube corners at offsets {-1, 0} or {0, 1} on the two other axes: the ray lies on a
            // face plane of each of them; 5 units ahead along the view axis.
            for (a, b) in [(0.5, 0.5), (-0.5, 0.5), (0.5, -0.5), (-0.5, -0.5), (0.5, 0.0), (0.0, 0.5)] {
                let mut center = [0.0; 3];
                center[axis] = 5.0 * sign;
                center[(axis + 1) % 3] = a;
                center[(axis + 2) % 3] = b;
                let text = format!(
                    "[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = {forward:?}\nup = {up:?}\nfov = 30.0\n[render]\nwidth = 1\nheight = 1\n\
                     background = [1.0, 0.0, 1.0]\nambient = 1.0\n[materials.white]\ntype = \"phong\"\n\
                     [[meshes]]\nfile = \"models/cube.obj\"\nmaterial = \"white\"\ntranslate = {center:?}\n"
                );
                let scene = scene_text(&text);
                let out = render(ctx, &scene);
                assert_eq!(out.stats.n_bvh_overflow, 0);
                if out.image.get(0, 0) == MAGENTA {
                    missed.push(format!("axis {axis} sign {sign} cube at {center:?}"));
                }
            }
        }
    }
    assert!(missed.is_empty(), "axis-aligned rays missed: {missed:?}");
}
