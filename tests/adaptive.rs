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
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn adaptive_pixels_are_centre_samples_or_the_full_pattern() {
    let Some(ctx) = gpu() else { return };
    let a = Adaptive { threshold: 0.05, max_samples: 9 };
    for name in ["showcase.toml", "meshes.toml"] {
        let scene = scene_file(name);
        let adaptive = common::render_with(ctx, &scene, &opts(true, None, a));
        let centres = common::render_with(ctx, &scene, &opts(false, Some(1), a)).image;
        let full = common::render_with(ctx, &scene, &opts(false, Some(a.max_samples), a)).image;
        let refined = gpurt::adaptive::refine(&centres, a.threshold);
        assert_eq!(adaptive.n_refined, refined.len() as u64, "{name}: the first pass is the centre-sample image");
        let n = centres.pixels.len();
        assert!(refined.len() > n / 100 && refined.len() < 2 * n / 3, "{name}: {} of {n} pixels refined", refined.len());
        let mut is_refined = vec![false; n];
        for p in &refined {
            is_refined[*p as usize] = true;
        }
        for (i, p) in adaptive.image.pixels.iter().enumerate() {
            let expected = if is_refined[i] { full.pixels[i] } else { centres.pixels[i] };
            assert_eq!(*p, expected, "{name}: pixel {i} (refined: {})", is_refined[i]);
        }
        let (uniform_rays, adaptive_rays) =
            (common::render_with(ctx, &scene, &opts(false, Some(a.max_samples), a)).stats.n_rays, adaptive.stats.n_rays);
        assert!(
            (adaptive_rays as f64) < 0.8 * uniform_rays as f64,
            "{name}: adaptive traced {adaptive_rays} rays, uniform {uniform_rays}"
        );
    }
}

#[test]
fn gpu_adaptive_matches_the_f64_reference() {
    let Some(ctx) = gpu() else { return };
    let a = Adaptive { threshold: 0.1, max_samples: 4 };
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
    assert_eq!(s.render.adaptive, Some(Adaptive { threshold: 0.2, max_samples: 25 }));
    assert_eq!(parse("samples = \"adaptive\"\n").unwrap().render.adaptive, Some(Adaptive::default()));
    assert_eq!(parse("samples = 4\n").unwrap().render.adaptive, None);
    for (render, needle) in [
        ("samples = \"adaptve\"\n", "did you mean `adaptive`"),
        ("samples = 4\nspp_max = 9\n", "`render.spp_max` applies to `samples = \"adaptive\"` only"),
        ("aa_threshold = 0.1\n", "`render.aa_threshold` applies"),
        ("samples = \"adaptive\"\naa_threshold = 2.0\n", "must be in [0, 1]"),
        ("samples = \"adaptive\"\nspp_max = 0\n", "`render.spp_max` must be at least 1"),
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
}
