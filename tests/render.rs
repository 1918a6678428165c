//! GPU tests on any adapter (lavapipe in CI): golden images of every committed scene and exact
//! checks that need no golden image.

mod common;

use common::{check_golden, gpu, render, render_with, scene_file, scene_names, scene_text, Tolerance};
use glam::DVec3;
use gpurt::tiles::Region;
use gpurt::RenderOptions;

/// The per-scene tolerance, with its reason.
fn tolerance(scene: &str) -> Tolerance {
    match scene {
        // Recursive reflections repeat every silhouette several times, so f32 rounding differences
        // between adapters (FMA contraction, sqrt/division precision) flip more edge pixels.
        "mirrors" | "showcase" | "glass" | "glass_shadows" => Tolerance { threshold: 2, max_off_fraction: 0.01 },
        // Single-bounce scenes: only primary silhouettes and shadow edges can flip between adapters;
        // on the pinned Mesa lavapipe of CI the images match exactly.
        _ => Tolerance { threshold: 2, max_off_fraction: 0.003 },
    }
}

/// Renders scenes/NAME.toml and checks it against its golden image.
fn golden(name: &str) {
    let Some(ctx) = gpu() else { return };
    let mut scene = scene_file(&format!("{name}.toml"));
    // Golden images are small so the suite stays fast on a software rasteriser; the showcase's
    // doubles as the README picture.
    (scene.render.width, scene.render.height) = if name == "showcase" { (320, 240) } else { (160, 120) };
    let out = render(ctx, &scene);
    check_golden(name, &out.image, tolerance(name));
}

/// One test per committed scene, so a failure names its scene and the others still run.
macro_rules! golden_tests {
    ($($name:ident),* $(,)?) => {
        const GOLDEN_SCENES: &[&str] = &[$(stringify!($name)),*];
        mod golden {
            $(#[test]
            #[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
            fn $name() {
                super::golden(stringify!($name));
            })*
        }
    };
}

golden_tests!(
    depth_of_field,
    discs,
    empty,
    environment,
    glass,
    glass_shadows,
    instances,
    meshes,
    mirrors,
    planes,
    polygons,
    shadows,
    showcase,
    soft_shadows,
    solids,
    sphere,
    sunlight,
    textures
);

#[test]
fn every_committed_scene_has_a_golden_test() {
    let names = scene_names("scenes");
    assert_eq!(names, GOLDEN_SCENES, "add the new scene to golden_tests! in tests/render.rs");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn empty_scene_is_background_everywhere() {
    let Some(ctx) = gpu() else { return };
    let scene = scene_file("empty.toml");
    let bg = scene.render.background.as_vec3().to_array();
    let out = render(ctx, &scene);
    assert!(out.image.pixels.iter().all(|p| *p == bg), "a pixel differs from the background {bg:?}");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn lone_sphere_silhouette_matches_the_analytic_pixel_set() {
    let Some(ctx) = gpu() else { return };
    let scene = scene_file("sphere.toml");
    let out = render(ctx, &scene);
    let bg = scene.render.background.as_vec3().to_array();
    let (w, h) = (scene.render.width, scene.render.height);
    let (right, up, forward) = scene.camera.basis();
    let tan_half = (scene.camera.fov.to_radians() / 2.0).tan();
    let aspect = w as f64 / h as f64;
    let s = &scene.spheres[0];
    let to_center = s.center - scene.camera.position;
    let (mut expected, mut got, mut unexplained) = (0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let sx = (2.0 * (x as f64 + 0.5) / w as f64 - 1.0) * tan_half * aspect;
            let sy = (1.0 - 2.0 * (y as f64 + 0.5) / h as f64) * tan_half;
            let d = (forward + sx * right + sy * up).normalize();
            // Signed distance of the pixel's ray from the silhouette, in units of the radius.
            let margin = (d.cross(to_center).length() - s.radius) / s.radius;
            let hit_f64 = margin < 0.0 && d.dot(to_center) > 0.0;
            let hit_gpu = out.image.get(x, y) != bg;
            expected += usize::from(hit_f64);
            got += usize::from(hit_gpu);
            if hit_f64 != hit_gpu && margin.abs() > 1e-5 {
                unexplained += 1;
            }
        }
    }
    assert!(expected > 2000, "the sphere should fill a good part of the frame ({expected} px)");
    assert_eq!(unexplained, 0, "pixels disagree with the f64 silhouette away from its edge");
    assert!(got.abs_diff(expected) <= 2, "GPU covers {got} pixels, analytic {expected}");
    // And the analytic set itself matches the projected disc's area (a circle for a centred sphere).
    let dist = to_center.length();
    let angular_radius = (s.radius / dist).asin();
    let radius_px = angular_radius.tan() / tan_half * h as f64 / 2.0;
    let area = std::f64::consts::PI * radius_px * radius_px;
    assert!((expected as f64 - area).abs() < 0.02 * area, "{expected} px vs disc area {area:.0}");
}

const IOR_SCENE: &str = r#"
[camera]
position = [0.0, 2.0, -5.0]
look_at = [0.0, 0.8, 0.0]
[render]
width = 160
height = 120
ambient = 1.0
[textures]
checker = "textures/checker.png"
[materials.floor]
type = "phong"
texture = "checker"
[materials.glass]
type = "glass"
ior = 1.0
[[polygons]]
vertices = [[-6.0, 0.0, -6.0], [6.0, 0.0, -6.0], [6.0, 0.0, 6.0], [-6.0, 0.0, 6.0]]
material = "floor"
uv_scale = 0.5
"#;

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn glass_sphere_with_ior_one_is_invisible() {
    let Some(ctx) = gpu() else { return };
    let without = render(ctx, &scene_text(IOR_SCENE));
    let with_sphere = format!("{IOR_SCENE}\n[[spheres]]\ncenter = [0.0, 1.0, 0.0]\nradius = 1.0\nmaterial = \"glass\"\n");
    let with = render(ctx, &scene_text(&with_sphere));
    assert!(with.stats.n_rays > without.stats.n_rays + 1000, "the sphere must be traced");
    let diff = gpurt::compare::diff8(&with.image, &without.image);
    let max = diff.iter().copied().max().unwrap();
    let over_one = diff.iter().filter(|d| **d > 1).count();
    // Spawned rays start a few hundred ulps off the surface (the scale-aware offset), which moves
    // the floor point seen through the sphere by ~1e-5 of the distance: visible only where the
    // bilinear checker ramps between two texels, as at most 3/255.
    assert!(max <= 3, "an ior-1 glass sphere changes a pixel by {max}/255");
    assert!(over_one * 200 <= diff.len(), "{over_one} pixels change by more than 1/255");
}

const MIRROR_SCENE: &str = r#"
[camera]
position = [0.0, 1.0, -2.0]
look_at = [0.0, 1.0, 3.0]
[render]
width = 96
height = 72
background = [0.1, 0.2, 0.3]
[[lights]]
position = [0.0, 3.0, -4.0]
[materials.mirror]
type = "mirror"
color = [0.8, 0.9, 1.0]
[materials.red]
type = "phong"
color = [0.9, 0.1, 0.1]
[[polygons]]
vertices = [[-3.0, -1.0, 3.0], [3.0, -1.0, 3.0], [3.0, 3.0, 3.0], [-3.0, 3.0, 3.0]]
material = "mirror"
"#;

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn max_depth_zero_shows_no_reflections() {
    let Some(ctx) = gpu() else { return };
    // The red sphere is behind the camera: only its reflection can be seen.
    let with_sphere = format!("{MIRROR_SCENE}\n[[spheres]]\ncenter = [0.0, 1.0, -4.0]\nradius = 1.0\nmaterial = \"red\"\n");
    let mut deep = scene_text(&with_sphere);
    deep.render.max_depth = 1;
    let mut flat = deep.clone();
    flat.render.max_depth = 0;
    let mut bare = scene_text(MIRROR_SCENE);
    bare.render.max_depth = 0;
    let (deep, flat, bare) = (render(ctx, &deep), render(ctx, &flat), render(ctx, &bare));
    assert_ne!(deep.image, flat.image, "at depth 1 the sphere's reflection must show");
    assert_eq!(flat.image, bare.image, "at depth 0 the mirror shows nothing of the scene");
    assert!(flat.stats.n_depth_cap > 0, "the depth cap must be counted");
    let mirror_px = (DVec3::new(0.1, 0.2, 0.3) * DVec3::new(0.8, 0.9, 1.0)).as_vec3().to_array();
    let centre = flat.image.get(48, 36);
    for (c, m) in centre.iter().zip(mirror_px) {
        assert!((c - m).abs() < 1e-6, "a capped mirror ray returns background × colour: {centre:?} vs {mirror_px:?}");
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn renders_are_deterministic_and_counted() {
    let Some(ctx) = gpu() else { return };
    let mut scene = gpurt::scene::showcase().unwrap();
    scene.render.width = 128;
    scene.render.height = 96;
    scene.render.samples = 2;
    let a = render(ctx, &scene);
    let b = render(ctx, &scene);
    assert!(
        a.image.pixels.iter().zip(&b.image.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits)),
        "renders differ"
    );
    assert_eq!(a.stats, b.stats);
    assert!(a.stats.n_depth_cap > 0, "the mirror tunnel reaches the depth cap");
    assert!(a.stats.n_rays > 2 * 128 * 96, "primary, shadow and secondary rays are counted");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn large_images_render_in_several_bands() {
    let Some(ctx) = gpu() else { return };
    let mut scene = scene_file("sphere.toml");
    scene.render.width = 1200;
    scene.render.height = 900;
    let out = render(ctx, &scene);
    assert!(out.n_bands > 1, "{} band(s)", out.n_bands);
    // Bands tile the image exactly: no pixel is left at the host's initial zero (the background is not black).
    assert!(out.image.pixels.iter().all(|p| p.iter().any(|c| *c > 0.0)), "a pixel was never written");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn throughput_cutoff_trades_rays_for_bounded_error() {
    let Some(ctx) = gpu() else { return };
    let mut scene = gpurt::scene::showcase().unwrap();
    scene.render.width = 160;
    scene.render.height = 120;
    assert_eq!(scene.render.cutoff, gpurt::scene::DEFAULT_CUTOFF);
    let default = render(ctx, &scene);
    assert!(default.stats.n_cutoff > 0, "the default cut-off (1/255) drops the faintest rays");
    scene.render.cutoff = 0.0;
    let exact = render(ctx, &scene);
    assert_eq!(exact.stats.n_cutoff, 0, "cut-off 0 traces every ray");
    assert!(exact.stats.n_rays > default.stats.n_rays);
    scene.render.cutoff = 0.01;
    let cut = render(ctx, &scene);
    assert!(cut.stats.n_cutoff > 0 && cut.stats.n_rays < exact.stats.n_rays, "{:?} vs {:?}", cut.stats, exact.stats);
    // Each cut ray weighs < 0.01 and the scene's radiance stays below ~2, so a pixel moves by at
    // most a few cut rays' worth.
    let max = exact
        .image
        .pixels
        .iter()
        .zip(&cut.image.pixels)
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
        .fold(0.0f32, f32::max);
    assert!(max < 0.1, "cut-off 0.01 moved a pixel by {max}");
}

/// Sunlight is the limit of a point light moved far away along the light's direction: the same
/// picture, shadows included (their rays run to infinity).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn a_directional_light_is_the_limit_of_a_far_point_light() {
    let Some(ctx) = gpu() else { return };
    let sun = scene_file("sunlight.toml");
    let mut far = sun.clone();
    for l in &mut far.lights {
        if let gpurt::scene::LightKind::Directional(d) = l.kind {
            // 1e9 away: the light's direction varies by < 1e-8 rad over the 20-unit floor.
            l.kind = gpurt::scene::LightKind::Point(DVec3::new(0.0, 0.8, 0.0) - d * 1e9);
        }
    }
    let (a, b) = (render(ctx, &sun), render(ctx, &far));
    let c = gpurt::compare::compare(&a.image, &b.image).unwrap();
    assert!(c.p999 <= 1, "{}", c.to_json());
    // Nothing else changes: the same rays are traced.
    assert_eq!(a.stats.n_rays, b.stats.n_rays);
}

/// `ks` on mirrors and glass adds a Phong highlight from each unblocked light and nothing else:
/// every pixel brightens or stays, and the mirror ball's peak lies where its normal is the half
/// vector of the light and the view, worth at most ks × the light's radiance.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn highlights_on_mirrors_and_glass_add_only_the_phong_peak() {
    let Some(ctx) = gpu() else { return };
    let lit = scene_file("sunlight.toml");
    let mut plain = lit.clone();
    for m in &mut plain.materials {
        if m.kind != gpurt::scene::MaterialKind::Phong {
            m.ks = 0.0;
        }
    }
    let (a, b) = (render(ctx, &lit).image, render(ctx, &plain).image);
    let gain: Vec<f32> =
        a.pixels.iter().zip(&b.pixels).map(|(x, y)| (0..3).map(|c| x[c] - y[c]).fold(f32::MIN, f32::max)).collect();
    let least = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| (0..3).map(|c| x[c] - y[c]).fold(f32::MAX, f32::min))
        .fold(f32::MAX, f32::min);
    assert!(least >= -1e-6, "a highlight darkened a pixel by {least}");
    // The mirror ball's highlight: the point whose normal halves the light and view directions.
    let (mirror, light) = (&lit.spheres[0], &lit.lights[0]);
    let gpurt::scene::LightKind::Directional(d) = light.kind else { panic!("sunlight.toml has a directional light") };
    let eye = lit.camera.position;
    let mut n = (-d + (eye - mirror.center).normalize()).normalize();
    for _ in 0..50 {
        let p = mirror.center + mirror.radius * n;
        n = (-d + (eye - p).normalize()).normalize();
    }
    let p = mirror.center + mirror.radius * n;
    let (w, h) = (lit.render.width, lit.render.height);
    let (right, up, forward) = lit.camera.basis();
    let tan_half = (lit.camera.fov.to_radians() / 2.0).tan();
    let v = p - eye;
    let px = ((v.dot(right) / v.dot(forward) / (tan_half * w as f64 / h as f64) + 1.0) / 2.0 * w as f64) as i64;
    let py = ((1.0 - v.dot(up) / v.dot(forward) / tan_half) / 2.0 * h as f64) as i64;
    let peak = lit.materials[mirror.material_ix].ks * (light.color * light.intensity).max_element();
    let mut best = 0.0f32;
    for y in (py - 2).max(0)..(py + 3).min(h as i64) {
        for x in (px - 2).max(0)..(px + 3).min(w as i64) {
            best = best.max(gain[(y * w as i64 + x) as usize]);
        }
    }
    assert!(best as f64 >= 0.5 * peak, "no highlight near pixel ({px}, {py}): gain {best}, peak {peak}");
    let most = gain.iter().copied().fold(0.0, f32::max);
    assert!(most as f64 <= peak * 1.0001, "a highlight adds {most}, more than ks × radiance = {peak}");
}

/// Uniform and storage scene tables (`--scene-tables`) give the same pixels, bit for bit, on every
/// committed scene and the hard cases, and `--stats-json` reports which ran.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn uniform_and_storage_scene_tables_give_the_same_pixels() {
    let Some(ctx) = gpu() else { return };
    let names = scene_names("scenes").into_iter().chain(scene_names("scenes/hard").into_iter().map(|n| format!("hard/{n}")));
    for name in names {
        let scene = scene_file(&format!("{name}.toml"));
        let run = |tables| common::render_with(ctx, &scene, &gpurt::RenderOptions { tables, ..Default::default() });
        let (uniform, storage) = (run(gpurt::TablesChoice::Uniform), run(gpurt::TablesChoice::Storage));
        let tables = |o: &gpurt::RenderOutput| o.kernel.as_ref().map(|k| k.scene_tables);
        assert_eq!(tables(&storage), Some("storage"), "{name}");
        // Where the device cannot bind a 64 KiB uniform buffer per small table both are storage.
        let limits = ctx.open().expect("device").expect("a GPU renderer").limits();
        let room = limits.max_uniform_buffer_binding_size >= 1 << 16 && limits.max_uniform_buffers_per_shader_stage >= 6;
        assert_eq!(tables(&uniform), Some(if room { "uniform" } else { "storage" }), "{name}");
        let bits = |o: &gpurt::RenderOutput| o.image.pixels.iter().flatten().map(|c| c.to_bits()).collect::<Vec<u32>>();
        assert!(bits(&uniform) == bits(&storage), "{name}: the two kernels differ");
    }
}

/// Constant and uniform primitive counts (`--counts`) give the same pixels, bit for bit, on every
/// committed scene: the choice by the render's size changes the speed, never the picture.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn constant_and_uniform_counts_give_the_same_pixels() {
    let Some(ctx) = gpu() else { return };
    for name in scene_names("scenes") {
        let scene = scene_file(&format!("{name}.toml"));
        let run = |counts| common::render_with(ctx, &scene, &gpurt::RenderOptions { counts, ..Default::default() });
        let (constant, uniform) = (run(gpurt::CountsChoice::Constant), run(gpurt::CountsChoice::Uniform));
        let bits = |o: &gpurt::RenderOutput| o.image.pixels.iter().flatten().map(|c| c.to_bits()).collect::<Vec<u32>>();
        assert!(bits(&constant) == bits(&uniform), "{name}: the two kernels differ");
    }
}

/// `gpurt warm` compiles the kernel a render's first pass uses, whatever the pass: rows, a
/// region narrower than the image (a pixel list), adaptive sampling, an adaptive tile. After
/// `warm`, the render compiles nothing.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn warm_compiles_the_kernel_the_render_uses() {
    let ctx = gpu().expect("a GPU");
    let mut scene = scene_file("shadows.toml");
    (scene.render.width, scene.render.height) = (48, 32);
    let narrow = Region { x0: 8, y0: 4, x1: 24, y1: 20 };
    let adaptive = gpurt::Overrides { adaptive: Some(true), ..Default::default() };
    let cases = [
        ("rows", RenderOptions::default()),
        ("a narrow region", RenderOptions { region: Some(narrow), ..Default::default() }),
        ("adaptive", RenderOptions { overrides: adaptive, ..Default::default() }),
        ("an adaptive tile", RenderOptions { overrides: adaptive, region: Some(narrow), ..Default::default() }),
    ];
    for (what, opts) in cases {
        ctx.warm(&scene, &opts).unwrap();
        let out = render_with(ctx, &scene, &opts);
        assert_eq!(out.compile_time, std::time::Duration::ZERO, "{what}: the render compiled after warm");
    }
}
