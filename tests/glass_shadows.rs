//! Shadows through glass (`glass_shadows = "filter"`): the exact transmittance of a shadow ray
//! through a ball at normal incidence, the default's opaque shadows, the GPU against the f64
//! reference on every committed scene and hard case with it on, and shadows that stay between
//! opaque and unshadowed.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render, render_with, scene_file, scene_names, scene_text};
use gpurt::compare::compare;
use gpurt::scene::GlassShadows;

/// A white Lambert floor (kd = 1, no ambient, no highlight) lit from straight above through a
/// glass ball of `color` centred over the origin; the camera's centre ray meets the floor at
/// the origin, passing under the ball.
fn ball_over_floor(color: [f64; 3], glass_shadows: &str) -> gpurt::scene::Scene {
    scene_text(&format!(
        "[camera]\nposition = [0.0, 0.3, -4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 30.0\n\
         [render]\nwidth = 33\nheight = 33\nambient = 0.0\nglass_shadows = \"{glass_shadows}\"\n\
         [[lights]]\nposition = [0.0, 10.0, 0.0]\n\
         [materials.floor]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\nka = 0.0\nkd = 1.0\nks = 0.0\n\
         [materials.glass]\ntype = \"glass\"\ncolor = {color:?}\nior = 1.5\n\
         [[planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[spheres]]\ncenter = [0.0, 2.0, 0.0]\nradius = 0.5\nmaterial = \"glass\"\n"
    ))
}

/// Under the ball the shadow ray crosses two surfaces at normal incidence: it carries the tint
/// once (entering) and (1 - F0)² with F0 = ((1.5 - 1) / (1.5 + 1))² = 0.04, so the floor's
/// radiance there is tint × 0.9216, exactly, on the f64 reference and within f32 rounding on
/// the GPU; opaque (the default), it is 0.
#[test]
fn a_ball_passes_its_tint_times_fresnel_twice() {
    let tint = [0.5, 0.8, 1.0];
    let want = tint.map(|c| c * 0.96 * 0.96);
    let filter = ball_over_floor(tint, "filter");
    let opaque = ball_over_floor(tint, "opaque");
    let centre = |img: &gpurt::image_io::Image| img.get(16, 16);
    let cpu = common::cpu(&filter);
    for (got, want) in centre(&cpu.image).iter().zip(want) {
        assert!((*got as f64 - want).abs() < 1e-6, "f64: {:?} against {want:?}", centre(&cpu.image));
    }
    assert_eq!(centre(&common::cpu(&opaque).image), [0.0; 3]);
    let Some(ctx) = gpu() else { return };
    let g = render(ctx, &filter);
    for (got, want) in centre(&g.image).iter().zip(want) {
        assert!((*got as f64 - want).abs() < 1e-4, "GPU: {:?} against {want:?}", centre(&g.image));
    }
    assert_eq!(centre(&render(ctx, &opaque).image), [0.0; 3]);
}

fn with_filter() -> gpurt::RenderOptions {
    let overrides = gpurt::Overrides { glass_shadows: Some(GlassShadows::Filter), ..Default::default() };
    gpurt::RenderOptions { overrides, ..Default::default() }
}

/// Every committed scene and hard case with filtered glass shadows: the GPU within the hard
/// cases' tolerance of the f64 reference (at most 0.1% of pixels beyond 2/255, FLIP mean ≤
/// 0.01), with no non-finite pixel, stack overflow or weight out of range (`render_with`).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn every_scene_with_filtered_glass_shadows_against_the_f64_reference() {
    let Some(ctx) = gpu() else { return };
    let names = scene_names("scenes").into_iter().chain(scene_names("scenes/hard").into_iter().map(|n| format!("hard/{n}")));
    let mut failed = Vec::new();
    for name in names {
        let scene = scene_file(&format!("{name}.toml"));
        let opts = with_filter();
        let g = render_with(ctx, &scene, &opts);
        let c = common::cpu_with(&scene, &opts, gpurt::cpu::Offsets::Gpu);
        let cmp = compare(&c.image, &g.image).unwrap();
        eprintln!("{name}: {}", cmp.to_json());
        if cmp.over_2 > 0.001 || cmp.flip_mean > 0.01 {
            failed.push(name);
        }
    }
    assert!(failed.is_empty(), "beyond tolerance: {failed:?}");
}

/// A glass ball's filtered shadow is lighter than its opaque one and never brighter than the
/// unshadowed floor; the green ball's shadow is green (its red and blue cut, its green kept).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn filtered_shadows_lie_between_opaque_and_none() {
    let Some(ctx) = gpu() else { return };
    let green = ball_over_floor([0.6, 1.0, 0.6], "filter");
    let shadowed = render(ctx, &green).image.get(16, 16);
    let opaque = render(ctx, &ball_over_floor([0.6, 1.0, 0.6], "opaque")).image.get(16, 16);
    let lit = 1.0; // kd · n·l · colour · radiance, no ball in the way
    for ch in 0..3 {
        assert!(opaque[ch] <= shadowed[ch] && shadowed[ch] <= lit, "{opaque:?} {shadowed:?}");
    }
    assert!(shadowed[1] > 1.5 * shadowed[0] && shadowed[1] > 1.5 * shadowed[2], "{shadowed:?}");
}

/// `[render] glass_shadows` takes "opaque" and "filter"; anything else names the key, its line
/// and column.
#[test]
fn glass_shadows_key_takes_two_names() {
    let text = |v: &str| {
        format!("[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[render]\nglass_shadows = \"{v}\"\n")
    };
    let assets = gpurt::scene::Assets::Dir(common::repo().join("scenes"));
    for (name, choice) in [("opaque", GlassShadows::Opaque), ("filter", GlassShadows::Filter)] {
        assert_eq!(gpurt::scene::parse(&text(name), "a.toml", &assets).unwrap().render.glass_shadows, choice);
    }
    let e = gpurt::scene::parse(&text("clear"), "a.toml", &assets).unwrap_err().to_string();
    assert!(e.contains("a.toml:5:17") && e.contains("`render.glass_shadows` must be one of \"opaque\", \"filter\""), "{e}");
}
