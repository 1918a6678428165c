//! Adaptive anti-aliasing: every pixel is either its centre sample or the full stratified pattern of `spp_max`, exactly where the first pass's neighbours differ; the GPU matches the f64 reference; bad settings are refused.

mod common;

use common::{gpu, scene_file};
use gpurt::scene::Adaptive;
use gpurt::{Overrides, RenderOptions};

fn opts(adaptive: bool, samples: Option<u32>, a: Adaptive) -> RenderOptions {
    RenderOptions {
        overrides: Overrides {
            width: Some(160),
            height: Some(120),
            samples,
            adaptive: Some(adaptive),
            aa_threshold: Some(a.threshold),
            spp_max: Some(a.max_samples),
            spp_min: Some(a.min_samples),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The same sample values summed in the same order, by the host instead of the kernel: equal
/// unless the device fuses the kernel's multiply and add (a few ulps).
fn same_sum(a: &[f32; 3], b: &[f32; 3]) -> bool {
    a.iter().zip(b).all(|(a, b)| (a - b).abs() <= 1e-5 * b.abs().max(1e-3))
}

/// Renders `name` adaptively at `size` and checks every pixel against the uniform `min_samples`
/// image (the first pass) and the uniform `max_samples` image; returns the number of refined
/// pixels.
fn check_pixels(name: &str, size: (u32, u32), a: Adaptive) -> usize {
    let Some(ctx) = gpu() else { return 0 };
    let scene = scene_file(name);
    let sized = |mut o: RenderOptions| {
        (o.overrides.width, o.overrides.height) = (Some(size.0), Some(size.1));
        o
    };
    let adaptive = common::render_with(ctx, &scene, &sized(opts(true, None, a)));
    let first = common::render_with(ctx, &scene, &sized(opts(false, Some(a.min_samples), a))).image;
    let full = common::render_with(ctx, &scene, &sized(opts(false, Some(a.max_samples), a)));
    let refined = gpurt::adaptive::refine(&first, a.threshold);
    assert_eq!(adaptive.n_refined, refined.len() as u64, "{name}: the first pass is the uniform spp_min image");
    let n = first.pixels.len();
    let mut is_refined = vec![false; n];
    for p in &refined {
        is_refined[*p as usize] = true;
    }
    for (i, p) in adaptive.image.pixels.iter().enumerate() {
        if is_refined[i] {
            assert!(same_sum(p, &full.image.pixels[i]), "{name}: refined pixel {i}: {p:?}, uniform {:?}", full.image.pixels[i]);
        } else if a.min_samples == 1 {
            assert_eq!(*p, first.pixels[i], "{name}: pixel {i} is its centre sample");
        } else {
            assert!(same_sum(p, &first.pixels[i]), "{name}: pixel {i}: {p:?}, uniform spp_min {:?}", first.pixels[i]);
        }
    }
    let again = common::render_with(ctx, &scene, &sized(opts(true, None, a)));
    assert!(
        adaptive.image.pixels.iter().zip(&again.image.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits)),
        "{name}: two adaptive renders differ"
    );
    // The first pass's share of the uniform image's samples, and the refined pixels' (those
    // are edges, dearer than the average pixel: 1.5× their share at most).
    let share = a.min_samples as f64 / a.max_samples as f64 + 1.5 * refined.len() as f64 / n as f64;
    assert!(
        (adaptive.stats.n_rays as f64) < share.min(1.0) * full.stats.n_rays as f64,
        "{name}: adaptive traced {} rays, uniform {}",
        adaptive.stats.n_rays,
        full.stats.n_rays
    );
    refined.len()
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn adaptive_pixels_are_centre_samples_or_the_full_pattern() {
    let centres = Adaptive { threshold: 0.05, max_samples: 9, min_samples: 1 };
    let four = Adaptive { threshold: 0.05, max_samples: 16, min_samples: 4 };
    let cases = [("showcase.toml", centres), ("meshes.toml", centres), ("showcase.toml", four), ("soft_shadows.toml", centres)];
    for (name, a) in cases {
        let (n, refined) = (160 * 120, check_pixels(name, (160, 120), a));
        assert!(gpu().is_none() || (refined > n / 100 && refined < 2 * n / 3), "{name}: {refined} of {n} pixels refined");
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn refinement_spread_over_several_chunks_is_the_full_pattern() {
    // 4096 samples per refined pixel: a chunk holds 2^20 / 4096 = 256 pixels, so the refined
    // pixels of this image go to the device in several chunks.
    let refined = check_pixels("showcase.toml", (32, 24), Adaptive { threshold: 0.0, max_samples: 4096, min_samples: 1 });
    assert!(gpu().is_none() || refined > 256, "{refined} pixels refined: one chunk");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn gpu_adaptive_matches_the_f64_reference() {
    let Some(ctx) = gpu() else { return };
    let a = Adaptive { threshold: 0.1, max_samples: 4, min_samples: 1 };
    let scene = scene_file("showcase.toml");
    let g = common::render_with(ctx, &scene, &opts(true, None, a));
    let c = common::cpu_with(&scene, &opts(true, None, a), gpurt::cpu::Offsets::Gpu);
    let cmp = gpurt::compare::compare(&c.image, &g.image).unwrap();
    // A pixel whose first-pass neighbour difference sits on the threshold may be refined on one
    // side only: a few pixels, each off by at most an edge's contrast.
    assert!(cmp.flip_mean < 0.002 && cmp.over_2 < 0.002, "{}", cmp.to_json());
    let (gr, cr) = (g.n_refined as f64, c.n_refined as f64);
    assert!((gr - cr).abs() <= 0.01 * cr, "GPU refined {gr} pixels, the reference {cr}");
}

#[test]
fn adaptive_settings_parse_and_bad_ones_are_refused() {
    let base = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[render]\n";
    let parse = |render: &str| gpurt::scene::parse(&format!("{base}{render}"), "t.toml", &gpurt::scene::Assets::Embedded(&[]));
    let s = parse("samples = \"adaptive\"\naa_threshold = 0.2\nspp_max = 25\n").unwrap();
    assert_eq!(s.render.adaptive, Some(Adaptive { threshold: 0.2, max_samples: 25, min_samples: 1 }));
    let s = parse("samples = \"adaptive\"\nspp_min = 4\nspp_max = 64\n").unwrap();
    assert_eq!(s.render.adaptive, Some(Adaptive { threshold: 0.1, max_samples: 64, min_samples: 4 }));
    assert_eq!(parse("samples = \"adaptive\"\n").unwrap().render.adaptive, Some(Adaptive::default()));
    assert_eq!(parse("samples = 4\n").unwrap().render.adaptive, None);
    for (render, needle) in [
        ("samples = \"adaptve\"\n", "did you mean `adaptive`"),
        ("samples = 4\nspp_max = 9\n", "`render.spp_max` applies to `samples = \"adaptive\"` only"),
        ("aa_threshold = 0.1\n", "`render.aa_threshold` applies"),
        ("samples = \"adaptive\"\naa_threshold = 2.0\n", "must be in [0, 1]"),
        ("samples = \"adaptive\"\nspp_max = 0\n", "`render.spp_max` must be at least 1"),
        ("samples = \"adaptive\"\nspp_min = 0\n", "`render.spp_min` must be at least 1"),
        ("samples = \"adaptive\"\nspp_min = 16\n", "`render.spp_min` (16) must be below `render.spp_max` (16)"),
        ("samples = \"adaptive\"\nspp_max = 1\n", "must be below `render.spp_max` (1)"),
        ("samples = 4\nspp_min = 2\n", "`render.spp_min` applies to `samples = \"adaptive\"` only"),
        ("samples = 0\n", "`render.samples` must be at least 1"),
    ] {
        let e = parse(render).unwrap_err();
        assert!(e.to_string().contains(needle), "{render:?}: {e}");
        assert!(e.line >= 5, "{render:?}: {e} names no line");
    }
    // A `samples` override alone means uniform sampling, whatever the scene says.
    let s = parse("samples = \"adaptive\"\n").unwrap();
    let o = Overrides { samples: Some(4), ..Default::default() };
    assert_eq!(o.applied(&s.render).adaptive, None);
    let aov =
        RenderOptions { aov: true, overrides: Overrides { adaptive: Some(true), ..Default::default() }, ..Default::default() };
    let e = gpurt::prepare::prepare(&s, &aov).unwrap_err();
    assert!(e.to_string().contains("adaptive"), "{e}");
    let inverted = RenderOptions { overrides: Overrides { spp_min: Some(16), ..Default::default() }, ..Default::default() };
    let e = gpurt::prepare::prepare(&s, &inverted).unwrap_err();
    assert!(e.to_string().contains("--spp-min 16 with --spp-max 16"), "{e}");
}
