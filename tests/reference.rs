//! The GPU against the f64 CPU reference on every committed scene, and the reference's own
//! exact properties.

mod common;

use common::{gpu, render, scene_file, scene_names};

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn gpu_matches_the_f64_reference_on_every_committed_scene() {
    let Some(ctx) = gpu() else { return };
    let names = scene_names("scenes");
    let mut report = Vec::new();
    for name in &names {
        let mut scene = scene_file(&format!("{name}.toml"));
        scene.render.width = 160;
        scene.render.height = 120;
        let gpu_out = render(ctx, &scene);
        let cpu_out = common::cpu(&scene);
        assert_eq!(cpu_out.stats.n_nan, 0, "{name}: the reference has non-finite pixels");
        assert_eq!(cpu_out.stats.n_weight_range, 0, "{name}: reference ray weights outside [0, 1]");
        let c = gpurt::compare::compare(&cpu_out.image, &gpu_out.image).unwrap();
        report.push(format!("{name}: {}", c.to_json()));
        // Tolerance, the hard cases' criterion: at most 0.1% of pixels over 2/255. Both trace the
        // same rays (same samples, offsets and ray tree), so what is left is f32 arithmetic and
        // half-float texels: measured max 1/255 and FLIP mean ≤ 0.0009 on every scene.
        assert!(c.over_2 <= 0.001, "{name}: {:.3}% of pixels differ by more than 2/255\n{}", c.over_2 * 100.0, report.join("\n"));
        assert!(c.flip_mean <= 0.005, "{name}: FLIP mean {}\n{}", c.flip_mean, report.join("\n"));
        // The two count the same ray tree, up to the rays of flipped pixels.
        let (g, r) = (gpu_out.stats.n_rays as f64, cpu_out.stats.n_rays as f64);
        assert!((g - r).abs() <= 0.01 * r, "{name}: GPU traced {g} rays, the reference {r}");
    }
    eprintln!("{}", report.join("\n"));
}

/// Many samples of a mesh scene: every sample is its own pass, so no invocation runs into
/// lavapipe's cap on loop iterations (which broke whole-pixel loops at 64 spp).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn many_samples_of_a_mesh_scene_match_the_reference() {
    let Some(ctx) = gpu() else { return };
    let mut scene = scene_file("meshes.toml");
    scene.render.width = 48;
    scene.render.height = 36;
    scene.render.samples = 64;
    let c = gpurt::compare::compare(&common::cpu(&scene).image, &render(ctx, &scene).image).unwrap();
    assert!(c.over_2 <= 0.001, "{}", c.to_json());
}

#[test]
fn reference_is_exact_on_the_empty_scene_and_deterministic() {
    let scene = scene_file("empty.toml");
    let bg = scene.render.background.as_vec3().to_array();
    let out = common::cpu(&scene);
    assert!(out.image.pixels.iter().all(|p| *p == bg));
    let mut show = gpurt::scene::showcase().unwrap();
    show.render.width = 64;
    show.render.height = 48;
    show.render.samples = 3;
    let (a, b) = (common::cpu(&show), common::cpu(&show));
    assert_eq!(a.image, b.image, "the reference is deterministic whatever the thread count");
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.stats.n_stack_overflow, 0);
}
