//! Instancing: placements of one stored mesh render as the same triangles placed one by one
//! (flattened here, apart from the renderer's instancing) on every back end and in the f64
//! reference; a ray leaving one instance's triangle still meets that triangle in another
//! instance; memory follows unique triangles; the scene keys' errors.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, repo};
use gpurt::compare::compare;
use gpurt::prepare::{prepare, BvhChoice, RenderOptions};
use gpurt::scene::{load_file, Scene, Triangle};
use std::path::Path;

/// The scene with every instance's triangles placed into the world as a mesh entry would place
/// them: corners by L·v + T, normals by L's inverse transpose, the corners' order reversed where
/// L mirrors; the instance's material in place of the triangles' own.
fn flattened(scene: &Scene) -> Scene {
    let mut out = scene.clone();
    for inst in &scene.instances {
        let normal_matrix = inst.linear.inverse().transpose();
        let order = if inst.linear.determinant() < 0.0 { [0, 2, 1] } else { [0, 1, 2] };
        for t in &scene.shared_meshes[inst.mesh_ix].triangles {
            out.triangles.push(Triangle {
                v: order.map(|k| inst.linear * t.v[k] + inst.translate),
                n: order.map(|k| (normal_matrix * t.n[k]).normalize()),
                uv: order.map(|k| t.uv[k]),
                material_ix: inst.material_ix.unwrap_or(t.material_ix),
            });
        }
    }
    out.instances.clear();
    out.shared_meshes.clear();
    out
}

/// Writes `toml` as a scene beside copies of the committed models and textures; loads it.
fn scene_in(dir: &Path, toml: &str) -> Result<Scene, gpurt::scene::SceneError> {
    for sub in ["models", "textures"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        for entry in std::fs::read_dir(repo().join("scenes").join(sub)).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), dir.join(sub).join(entry.file_name())).unwrap();
        }
    }
    let path = dir.join("scene.toml");
    std::fs::write(&path, toml).unwrap();
    load_file(&path)
}

/// scenes/instances.toml with one more glass ball, mirrored (inside and outside by the winding).
fn instances_scene() -> Scene {
    let text = std::fs::read_to_string(repo().join("scenes/instances.toml")).unwrap();
    let extra = "\n[[instances]]\nmesh = \"ball\"\ntranslate = [-0.3, -0.45, -2.2]\nscale = [-0.4, 0.4, 0.4]\n";
    let dir = tempfile::tempdir().unwrap();
    scene_in(dir.path(), &format!("{text}{extra}")).unwrap()
}

#[test]
fn the_scene_keys_place_and_share_as_documented() {
    let scene = instances_scene();
    // torus: 8 placements (its entry not drawn); ball: its entry and 3; crate: its entry and 2.
    assert_eq!(scene.shared_meshes.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), ["torus", "ball", "crate"]);
    let per_mesh = |ix: usize| scene.instances.iter().filter(|i| i.mesh_ix == ix).count();
    assert_eq!((per_mesh(0), per_mesh(1), per_mesh(2)), (8, 4, 3));
    assert!(scene.triangles.is_empty(), "every mesh is shared: no world triangles");
    assert_eq!(scene.placed_triangles(), 8 * 2304 + 4 * 1280 + 3 * 12);
    // The instance's transform applies after its entry's: the squashed ball's top is at
    // 0.35 · 1.4 (its entry's top) - 0.45.
    let squashed = &scene.instances[scene.instances.iter().position(|i| i.linear.y_axis.y == 0.35).unwrap()];
    let (lo, hi) = squashed.bounds(scene.shared_meshes[1].bounds().unwrap());
    assert!((hi.y - (0.35 * 1.4 - 0.45)).abs() < 1e-12 && (lo.y - -0.45).abs() < 1e-12, "{lo} {hi}");
    // The red crate's material is the instance's.
    let red = scene.instances.iter().find(|i| i.material_ix.is_some()).unwrap();
    assert_eq!(scene.materials[red.material_ix.unwrap()].name, "red");
}

#[test]
fn instances_render_as_their_triangles_placed_one_by_one() {
    let scene = instances_scene();
    let flat = flattened(&scene);
    let exact = common::cpu(&flat).image;
    let reference = common::cpu(&scene).image;
    let c = compare(&exact, &reference).unwrap();
    assert!(c.p999 <= 1, "f64 reference, instanced against flattened: {}", c.to_json());
    let Some(ctx) = gpu() else { return };
    for accel in common::accels(ctx) {
        let opts = common::with_accel(accel);
        let out = common::render_with(ctx, &scene, &opts);
        assert_eq!(out.stats.n_bvh_overflow, 0);
        for (what, want) in
            [("the GPU flattened", common::render_with(ctx, &flat, &opts).image), ("the f64 flattened", exact.clone())]
        {
            let c = compare(&want, &out.image).unwrap();
            eprintln!("{accel:?} against {what}: {}", c.to_json());
            assert!(c.p999 <= 1, "{accel:?}: instanced against {what}: {}", c.to_json());
        }
    }
}

/// scenes/hard/instances_mixed_scale.toml (a 1e4 floor and 1e-4 balls and torus, all
/// instances, 2e3 from the origin) against its triangles placed one by one and rendered in f64
/// with f64-sized offsets: offsets sized for f32, through the instances' frames, move nothing.
#[test]
fn mixed_scale_instances_match_their_triangles_placed_in_f64() {
    let scene = common::scene_file("hard/instances_mixed_scale.toml");
    let exact = common::cpu_with(&flattened(&scene), &RenderOptions::default(), gpurt::cpu::Offsets::F64).image;
    let images = common::every_engine(&scene);
    for (what, image) in images {
        let c = compare(&exact, &image).unwrap();
        assert!(c.p999 <= 1 && c.over_2 <= 0.001, "{what}: {}", c.to_json());
    }
}

/// Two identical plates, one above the other, as two instances of one mesh, under a light
/// straight above: the upper plate shades the whole lower one. A shadow ray that leaves the lower
/// plate's triangle k must still meet triangle k of the upper plate (the same index in the
/// shared mesh): where it did not, the lower plate would be lit.
#[test]
fn a_ray_leaving_one_instance_meets_the_same_triangle_of_another() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 3 2\nf 1 4 3\n";
    std::fs::write(dir.path().join("plate.obj"), obj).unwrap();
    let toml = "[camera]\nposition = [0.0, 0.8, -3.0]\nlook_at = [0.0, 0.5, 0.0]\nfov = 50.0\n\
        [render]\nwidth = 96\nheight = 64\nbackground = [0.0, 0.0, 0.0]\nambient = 0.1\n\
        [[lights]]\nposition = [0.0, 10.0, 0.0]\n\
        [materials.white]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\nka = 1.0\nkd = 1.0\nks = 0.0\n\
        [[meshes]]\nname = \"plate\"\nfile = \"plate.obj\"\nmaterial = \"white\"\ntranslate = [0.0, 0.5, 0.0]\n\
        [[instances]]\nmesh = \"plate\"\ntranslate = [0.0, 0.5, 0.0]\n";
    let scene = scene_in(dir.path(), toml).unwrap();
    assert_eq!(scene.instances.len(), 2);
    let brightest = |image: &gpurt::image_io::Image| image.pixels.iter().flatten().fold(0.0f32, |m, c| m.max(*c));
    let images = common::every_engine(&scene);
    for (what, image) in images {
        // Ambient alone: 0.1 (lit, the lower plate would reach 1.1).
        assert!(brightest(&image) <= 0.1 + 1e-4, "{what}: the lower plate is lit through the upper one ({})", brightest(&image));
        assert!(brightest(&image) >= 0.1 - 1e-4, "{what}: the plates are not in view");
    }
}

#[test]
fn storage_follows_unique_triangles_and_the_instances_reach_the_kernel() {
    let dir = tempfile::tempdir().unwrap();
    let transforms: Vec<String> =
        (0..1000).map(|i| format!("{{ translate = [{}.0, 0.0, {}.0], rotate = [0.0, {i}.0, 0.0] }}", i % 40, i / 40)).collect();
    let toml = format!(
        "[camera]\nposition = [20.0, 30.0, -20.0]\nlook_at = [20.0, 0.0, 12.0]\n[[lights]]\nposition = [0.0, 50.0, 0.0]\n\
         [[meshes]]\nname = \"t\"\nfile = \"models/torus.obj\"\nscale = 0.4\nplace = false\n\
         [[instances]]\nmesh = \"t\"\ntransforms = [{}]\n",
        transforms.join(", ")
    );
    let scene = scene_in(dir.path(), &toml).unwrap();
    let prep = prepare(&scene, &RenderOptions::default()).unwrap();
    assert_eq!((prep.triangles.len(), prep.instances.len()), (2304, 1000));
    let enc = gpurt::encode::encode(&prep);
    assert_eq!((enc.triangles.len(), enc.instances.len()), (2304, 1000));
    assert!(enc.features.instances && enc.features.bvh);
    // The top level holds the instances, not their triangles.
    assert_eq!(prep.bvh.as_ref().unwrap().prims.len(), 1000);
    assert_eq!(scene.placed_triangles(), 2_304_000);
    let never = RenderOptions { bvh: BvhChoice::Never, ..Default::default() };
    let e = prepare(&scene, &never).err().unwrap();
    assert!(e.to_string().contains("instances"), "{e}");
}

#[test]
fn instance_keys_are_checked_with_the_field_named() {
    let head = "[camera]\nposition = [0.0, 1.0, -5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
        [materials.red]\ntype = \"phong\"\ncolor = [1.0, 0.0, 0.0]\n";
    let mesh = |extra: &str| format!("[[meshes]]\nfile = \"models/cube.obj\"\n{extra}\n");
    let cases: Vec<(String, &str)> = vec![
        (format!("{}[[instances]]\nmesh = \"crate\"\n", mesh("name = \"box\"")), "no mesh is named `crate` (named meshes: box)"),
        ("[[instances]]\nmesh = \"crate\"\n".to_string(), "no [[meshes]] or [[gltf]] entry has a `name`"),
        (format!("{}{}", mesh("name = \"a\""), mesh("name = \"a\"")), "another mesh is named `a` already"),
        (mesh("name = \"\""), "`meshes[0].name` must not be empty"),
        (
            format!("{}[[instances]]\nmesh = \"a\"\ntranslate = [1.0, 0.0, 0.0]\ntransforms = [{{}}]\n", mesh("name = \"a\"")),
            "give `transforms` or translate/rotate/scale, not both",
        ),
        (
            format!("{}[[instances]]\nmesh = \"a\"\ntransforms = [{{}}, {{ scale = 0.0 }}]\n", mesh("name = \"a\"")),
            "`instances[0].transforms[1].scale` must be non-zero",
        ),
        (
            format!("{}[[instances]]\nmesh = \"a\"\ntranslate = [1e18, 0.0, 0.0]\nscale = 1e3\n", mesh("name = \"a\"")),
            "`instances[0]`: the placed mesh `a` reaches past ±1e18",
        ),
        (format!("{}[[instances]]\nmesh = \"a\"\nmaterial = \"blue\"\n", mesh("name = \"a\"")), "unknown material `blue`"),
        (format!("{}[[instances]]\nmesh = \"a\"\ncolour = 1\n", mesh("name = \"a\"")), "unknown field `colour`"),
    ];
    for (body, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let e = scene_in(dir.path(), &format!("{head}{body}")).err().unwrap_or_else(|| panic!("accepted:\n{body}"));
        let shown = e.to_string();
        assert!(shown.contains(want), "{shown}\nwanted: {want}");
        assert!(e.line > 0 && shown.contains("scene.toml:"), "no line: {shown}");
    }
    // `place = false` without an instance: said, and nothing drawn.
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path(), &format!("{head}{}", mesh("place = false"))).unwrap();
    assert!(scene.triangles.is_empty() && scene.instances.is_empty());
    assert!(scene.warnings.iter().any(|w| w.contains("drawn nowhere")), "{:?}", scene.warnings);
}

/// Two `[[meshes]]` entries that place the same file alike (same material and smoothing, each
/// scaled uniformly) store it once, each entry an instance with its report line; one scaled
/// unevenly keeps its own triangles. The picture is their triangles placed one by one.
#[test]
fn a_file_placed_twice_alike_is_stored_once() {
    let dir = tempfile::tempdir().unwrap();
    let toml = "[camera]\nposition = [0.0, 2.0, -6.0]\nlook_at = [0.0, 0.5, 0.0]\n[render]\nwidth = 96\nheight = 72\n\
        [[lights]]\nposition = [-3.0, 5.0, -4.0]\n[materials.glass]\ntype = \"glass\"\n\
        [[meshes]]\nfile = \"models/icosphere.obj\"\nmaterial = \"glass\"\ntranslate = [-1.2, 0.6, 0.0]\nscale = 0.6\n\
        [[meshes]]\nfile = \"models/icosphere.obj\"\nmaterial = \"glass\"\ntranslate = [1.2, 0.6, 0.0]\nscale = [-0.5, 0.5, 0.5]\n\
        [[meshes]]\nfile = \"models/icosphere.obj\"\nmaterial = \"glass\"\ntranslate = [0.0, 0.3, 1.0]\nscale = [0.8, 0.3, 0.8]\n\
        [[meshes]]\nfile = \"models/cube.obj\"\ntranslate = [0.0, 0.3, -1.0]\nscale = 0.5\n";
    let scene = scene_in(dir.path(), toml).unwrap();
    assert_eq!((scene.shared_meshes.len(), scene.instances.len()), (1, 2));
    assert_eq!(scene.triangles.len(), 1280 + 12, "the unevenly scaled ball and the cube are the world's");
    assert_eq!(scene.meshes.len(), 4, "a report line per entry");
    let info = scene.meshes.iter().find(|m| m.lo.x > 0.5).unwrap();
    assert!((info.hi.x - 1.7).abs() < 1e-9 && (info.lo.x - 0.7).abs() < 1e-9, "{:?}", (info.lo, info.hi));
    let flat = flattened(&scene);
    let want = common::cpu(&flat).image;
    let got = common::every_engine(&scene);
    for (what, image) in got {
        let c = compare(&want, &image).unwrap();
        assert!(c.p999 <= 1, "{what}: {}", c.to_json());
    }
}

/// A named mesh that `transforms = []` places nowhere is not stored, and draws nothing on any
/// engine (its triangles, in their own frame, must not be walked as the world's).
#[test]
fn a_mesh_placed_nowhere_draws_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let toml = "[camera]\nposition = [0.0, 0.0, -4.0]\nlook_at = [0.0, 0.0, 0.0]\n[render]\nwidth = 32\nheight = 24\n\
        background = [0.1, 0.2, 0.3]\n[[lights]]\nposition = [0.0, 5.0, -5.0]\n\
        [[meshes]]\nname = \"ball\"\nfile = \"models/icosphere.obj\"\nplace = false\n\
        [[instances]]\nmesh = \"ball\"\ntransforms = []\n";
    let scene = scene_in(dir.path(), toml).unwrap();
    assert!(scene.shared_meshes.is_empty() && scene.instances.is_empty());
    let bg = scene.render.background.as_vec3().to_array();
    for (what, image) in common::every_engine(&scene) {
        assert!(image.pixels.iter().all(|p| *p == bg), "{what}: something drawn");
    }
}
