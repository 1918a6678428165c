//! The hard cases of scenes/hard/: each rendered on the GPU and by the f64 reference, with no
//! non-finite pixel, no stack overflow, and the GPU close to f64; plus each case's own criterion.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render, scene_file, scene_names};
use gpurt::compare::{compare, Comparison};

/// GPU vs f64 for one hard case (its file in scenes/hard/).
fn against_reference(name: &str) -> Comparison {
    let ctx = gpu().expect("checked by the caller");
    let scene = scene_file(&format!("hard/{name}.toml"));
    let g = render(ctx, &scene);
    assert_eq!(g.stats.n_bvh_overflow, 0, "{name}");
    let c = common::cpu(&scene);
    assert_eq!(c.stats.n_nan, 0, "{name}: non-finite reference pixels");
    assert_eq!(c.stats.n_weight_range, 0, "{name}: reference ray weights outside [0, 1]");
    assert_eq!(c.stats.n_stack_overflow, 0, "{name}");
    compare(&c.image, &g.image).unwrap()
}

/// The criterion for every case: at most 0.1% of pixels more than 2/255 from f64, FLIP mean
/// ≤ 0.01. (The glass cases once needed up to 1.5%: the f64 twin offset spawned rays by f64
/// ulps where the GPU offsets by f32 ulps, so the two traced different rays through the glass;
/// the globe's pole needed 0.5% until its latitude came from atan2 instead of asin.)
const ALLOWED_OVER_2: f64 = 0.001;

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn every_hard_case_against_the_f64_reference() {
    if gpu().is_none() {
        return;
    }
    let names = scene_names("scenes/hard");
    assert!(names.len() >= 18, "{names:?}");
    let mut report = Vec::new();
    let mut failed = Vec::new();
    for name in &names {
        let c = against_reference(name);
        report.push(format!("{name}: {}", c.to_json()));
        if c.over_2 > ALLOWED_OVER_2 || c.flip_mean > 0.01 {
            failed.push(name.clone());
        }
    }
    eprintln!("{}", report.join("\n"));
    assert!(failed.is_empty(), "beyond tolerance: {failed:?}\n{}", report.join("\n"));
}

fn gpu_image(name: &str) -> gpurt::image_io::Image {
    render(gpu().expect("checked by the caller"), &scene_file(&format!("hard/{name}.toml"))).image
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn translated_and_scaled_scenes_render_like_the_original() {
    if gpu().is_none() {
        return;
    }
    let original = gpu_image("untranslated");
    for name in ["translated", "scaled"] {
        let c = compare(&original, &gpu_image(name)).unwrap();
        assert!(c.over_2 <= 0.001 && c.max <= 8, "{name} differs from the untranslated scene: {}", c.to_json());
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn a_light_below_the_floor_adds_nothing() {
    let Some(ctx) = gpu() else { return };
    let scene = scene_file("hard/degenerate_lights.toml");
    let mut without = scene.clone();
    without.lights.retain(|l| !matches!(l.kind, gpurt::scene::LightKind::Point(p) if p.y < 0.0));
    assert_eq!(without.lights.len(), scene.lights.len() - 1);
    let (a, b) = (render(ctx, &scene), render(ctx, &without));
    // The floor is lit from above only; shininess 1000 must not leak specular from below (the
    // sphere may be lit from below, so compare the floor's pixels: the lower half of the image).
    let w = scene.render.width as usize;
    let rows = scene.render.height as usize;
    let lower = |img: &gpurt::image_io::Image| img.pixels[w * (rows * 3 / 4)..].to_vec();
    assert_eq!(lower(&a.image), lower(&b.image));
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn hall_of_mirrors_truncation_shrinks_with_the_depth_cap() {
    let Some(ctx) = gpu() else { return };
    let mut scene = scene_file("hard/hall_of_mirrors.toml");
    scene.render.max_depth = gpurt::scene::MAX_DEPTH;
    let deep = render(ctx, &scene);
    let mut errors = Vec::new();
    for cap in 1..=gpurt::scene::MAX_DEPTH {
        scene.render.max_depth = cap;
        let out = render(ctx, &scene);
        let mean: f64 = out
            .image
            .pixels
            .iter()
            .zip(&deep.image.pixels)
            .map(|(p, q)| (0..3).map(|c| f64::from((p[c] - q[c]).abs())).sum::<f64>())
            .sum::<f64>()
            / (3 * out.image.pixels.len()) as f64;
        errors.push((cap, mean, out.stats.n_depth_cap));
    }
    eprintln!("depth cap, mean |error| against depth 10, rays cut: {errors:?}");
    for w in errors.windows(2) {
        assert!(w[1].1 <= w[0].1 + 1e-7, "truncation grew from cap {} to {}: {errors:?}", w[0].0, w[1].0);
    }
    assert_eq!(errors[9].1, 0.0);
    assert!(
        errors[0].1 > 1e-3 && errors[0].1 > 10.0 * errors[5].1,
        "a single bounce must visibly truncate the tunnel: {errors:?}"
    );
}

/// The BVH (quantized nodes at 1e5, 1e-6, a 1e7 floor, a radius-1e4 ground...) finds the hits
/// the brute-force loop finds, in every hard case.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn bvh_and_brute_force_agree_on_every_hard_case() {
    let Some(ctx) = gpu() else { return };
    for name in scene_names("scenes/hard") {
        let scene = scene_file(&format!("hard/{name}.toml"));
        if !scene.instances.is_empty() {
            // Instances need the BVH (brute force refuses them); tests/instances.rs checks them
            // against their triangles placed one by one.
            continue;
        }
        let run = |bvh| common::render_with(ctx, &scene, &gpurt::RenderOptions { bvh, ..Default::default() });
        let (a, b) = (run(gpurt::BvhChoice::Always), run(gpurt::BvhChoice::Never));
        assert_eq!(a.stats.n_bvh_overflow, 0, "{name}");
        // Identical but where a ray meets two primitives at exactly the same t.
        let differ = a.image.pixels.iter().zip(&b.image.pixels).filter(|(p, q)| p != q).count();
        assert!(differ <= a.image.pixels.len() / 1000, "{name}: {differ} pixels differ between BVH and brute force");
    }
}
