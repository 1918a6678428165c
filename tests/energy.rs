//! Energy bounds decided by physics, not by the f64 twin: glass on coarse smooth meshes (whose
//! interpolated normals face away from the ray near silhouettes) must not create light. No pixel
//! may exceed the scene's radiance bound, and no spawned ray's weight may leave [0, 1].
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use glam::DVec3;
use gpurt::scene::Scene;
use std::path::Path;

/// The largest radiance any ray can bring back: the background, or the largest Phong sum of any
/// material (ambient plus every light unshadowed, diffuse and specular at their peaks). Every
/// spawned ray's weight is at most 1 and the weights of a hit's children sum to at most its own,
/// so no pixel may exceed it.
fn radiance_bound(scene: &Scene) -> [f64; 3] {
    let mut bound = scene.render.background;
    for m in &scene.materials {
        let c = m.color;
        let mut l = m.ka * c * scene.render.ambient;
        for light in &scene.lights {
            l += (m.kd * c + DVec3::splat(m.ks)) * light.color * light.intensity;
        }
        bound = bound.max(l);
    }
    bound.to_array()
}

fn scene_text(mesh: &str, size: f64, mesh_scale: f64, rotate: [f64; 3]) -> String {
    let s = size;
    format!(
        "[camera]\nposition = [0.0, {}, {}]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n\n\
         [render]\nwidth = 96\nheight = 72\nbackground = [0.3, 0.35, 0.45]\nambient = 0.2\n\n\
         [[lights]]\nposition = [{}, {}, {}]\n\n\
         [materials.glass]\ntype = \"glass\"\nior = 1.5\n\n\
         [materials.floor]\ntype = \"phong\"\ncolor = [0.9, 0.8, 0.7]\nks = 0.3\n\n\
         [[polygons]]\nvertices = [[{m}, {f}, {m}], [{p}, {f}, {m}], [{p}, {f}, {p}], [{m}, {f}, {p}]]\nmaterial = \"floor\"\n\n\
         [[meshes]]\nfile = \"{mesh}\"\nmaterial = \"glass\"\nscale = {mesh_scale}\nrotate = {rotate:?}\n",
        0.8 * s,
        -3.2 * s,
        -3.0 * s,
        6.0 * s,
        -4.0 * s,
        m = -8.0 * s,
        p = 8.0 * s,
        f = -1.1 * s,
    )
}

/// Renders on the CPU reference and the GPU; neither may exceed the bound or count a weight out
/// of range.
fn check_bound(label: &str, path: &Path) {
    let scene = gpurt::scene::load_file(path).unwrap_or_else(|e| panic!("{e}"));
    let bound = radiance_bound(&scene);
    let cpu = common::cpu(&scene);
    assert_eq!(cpu.stats.n_weight_range, 0, "{label}: the reference counted ray weights outside [0, 1]");
    let mut images = vec![("cpu", cpu.image)];
    if let Some(ctx) = common::gpu() {
        images.push(("gpu", common::render(ctx, &scene).image));
    }
    for (who, image) in images {
        let worst = image.pixels.iter().map(|p| (0..3).map(|c| p[c] as f64 / bound[c]).fold(0.0, f64::max)).fold(0.0, f64::max);
        // f32 rounding of a sum of at most a few hundred terms.
        assert!(worst <= 1.0 + 1e-4, "{label} ({who}): a pixel reaches {worst} times the radiance bound {bound:?}");
    }
}

#[test]
fn glass_on_coarse_smooth_meshes_creates_no_light() {
    let dir = tempfile::tempdir().unwrap();
    for (mesh, rotate) in [("icosphere_coarse.obj", [0.0, 20.0, 0.0]), ("torus_coarse.obj", [60.0, 20.0, 0.0])] {
        // Made by tools/gen_models.py: the exact surface normals as vn, far from the faces' own.
        let file = common::repo().join("scenes/models").join(mesh);
        for size in [1e-3, 1.0, 1e3] {
            let path = dir.path().join("scene.toml");
            std::fs::write(&path, scene_text(&file.display().to_string(), size, size, rotate)).unwrap();
            check_bound(&format!("{mesh} at size {size}"), &path);
        }
    }
}

/// The glass cow of the bug report (Viewpoint's cow, smooth normals), when ../shared/models has it.
#[test]
fn glass_cow_creates_no_light_when_the_shared_models_are_present() {
    let cow = common::repo().join("../shared/models/cow.obj");
    if !cow.is_file() {
        eprintln!("skipped: {} is missing (the shared test models are optional)", cow.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&cow, dir.path().join("cow.obj")).unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, scene_text("cow.obj", 1.0, 0.3, [0.0, 30.0, 0.0])).unwrap();
    check_bound("cow", &path);
}
