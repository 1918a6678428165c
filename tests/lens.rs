//! Depth of field (`[camera] aperture`, `focus_distance`): the blur of a point out of focus is
//! the circle of confusion of thin-lens optics, computed apart from the renderer; a point in
//! focus stays sharp; the GPU follows the f64 reference sample for sample.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render, scene_text};
use gpurt::compare::compare;

const SIZE: u32 = 101;
const FOV: f64 = 40.0;

/// A white ball (ambient only, on black) of radius `r` on the view axis at distance `d`, seen
/// through a lens of radius `aperture` focused at `focus`, `spp` samples a pixel.
fn ball(d: f64, r: f64, aperture: f64, focus: f64, spp: u32) -> gpurt::scene::Scene {
    scene_text(&format!(
        "[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\nfov = {FOV}\naperture = {aperture}\n\
         focus_distance = {focus}\n[render]\nwidth = {SIZE}\nheight = {SIZE}\nsamples = {spp}\nambient = 1.0\n\
         background = [0.0, 0.0, 0.0]\n[materials.white]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\nka = 1.0\n\
         kd = 0.0\nks = 0.0\n[[spheres]]\ncenter = [0.0, 0.0, {d}]\nradius = {r}\nmaterial = \"white\"\n"
    ))
}

/// The radius in pixels of the lit spot: a ball of radius r at distance d images as a disc of
/// r / d (image-plane units, one unit in front of the eye); out of focus, every point of it
/// spreads into the circle of confusion of radius aperture · |d − focus| / (d · focus) (similar
/// triangles through the lens's rim and the point's image on the plane in focus).
fn spot_radius_px(d: f64, r: f64, aperture: f64, focus: f64) -> f64 {
    let px_per_unit = SIZE as f64 / (2.0 * (FOV.to_radians() / 2.0).tan());
    (r / d + aperture * (d - focus).abs() / (d * focus)) * px_per_unit
}

/// (farthest lit pixel centre from the image centre, share of the pixels well inside
/// `radius` that are lit).
fn spot(image: &gpurt::image_io::Image, radius: f64) -> (f64, f64) {
    let c = (SIZE as f64 - 1.0) / 2.0;
    let (mut far, mut inside, mut lit_inside) = (0.0f64, 0, 0);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let dist = ((x as f64 - c).powi(2) + (y as f64 - c).powi(2)).sqrt();
            let lit = image.get(x, y)[0] > 0.0;
            if lit {
                far = far.max(dist);
            }
            if dist < radius - 2.0 {
                inside += 1;
                lit_inside += usize::from(lit);
            }
        }
    }
    (far, lit_inside as f64 / inside.max(1) as f64)
}

/// Out of focus, the ball blurs to its circle of confusion: no pixel lit beyond the predicted
/// radius (plus a pixel's half diagonal), nearly every pixel well inside it lit; the f64
/// reference and the GPU alike.
#[test]
fn a_point_out_of_focus_spreads_to_its_circle_of_confusion() {
    let (d, r, aperture, focus) = (20.0, 0.2, 0.5, 5.0);
    let want = spot_radius_px(d, r, aperture, focus);
    assert!((11.0..13.0).contains(&want), "{want}");
    let scene = ball(d, r, aperture, focus, 256);
    let mut images = vec![("f64", common::cpu(&scene).image)];
    if let Some(ctx) = gpu() {
        images.push(("GPU", render(ctx, &scene).image));
    }
    for (what, image) in images {
        let (far, lit) = spot(&image, want);
        assert!(far <= want + 0.71 && far >= want - 1.5, "{what}: lit out to {far:.2} px, the circle of confusion is {want:.2}");
        assert!(lit >= 0.95, "{what}: only {lit:.3} of the pixels inside the circle are lit");
    }
}

/// In focus, the same lens leaves the ball as sharp as a pinhole does: its spot is its own
/// image, r / d, and nothing more.
#[test]
fn a_point_in_focus_stays_sharp() {
    let (d, r, aperture) = (20.0, 0.4, 0.5);
    let want = spot_radius_px(d, r, aperture, d);
    let (far, lit) = spot(&common::cpu(&ball(d, r, aperture, d, 64)).image, want);
    assert!(far <= want + 0.71 && lit == 1.0, "lit out to {far:.2} px ({lit}); the ball's image is {want:.2}");
}

/// The GPU against the f64 reference on a depth-of-field scene (the same lens points per
/// sample): within the committed scenes' tolerance; and a lens of radius 0 is the pinhole.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn the_gpu_follows_the_f64_lens() {
    let Some(ctx) = gpu() else { return };
    let scene = common::scene_file("depth_of_field.toml");
    assert!(scene.camera.aperture > 0.0 && scene.render.samples > 1);
    let c = compare(&common::cpu(&scene).image, &render(ctx, &scene).image).unwrap();
    assert!(c.over_2 <= 0.001 && c.flip_mean <= 0.005, "{}", c.to_json());
    let mut pinhole = scene.clone();
    pinhole.camera.aperture = 0.0;
    let zero = scene_text(
        &std::fs::read_to_string(common::repo().join("scenes/depth_of_field.toml"))
            .unwrap()
            .replace("aperture = 0.15", "aperture = 0.0"),
    );
    assert_eq!(render(ctx, &zero).image.pixels, render(ctx, &pinhole).image.pixels);
}

/// `aperture` must not be negative and `focus_distance` must be positive; each error names its
/// key, line and column.
#[test]
fn lens_keys_are_checked() {
    let text = |extra: &str| format!("[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n{extra}\n");
    let assets = gpurt::scene::Assets::Dir(common::repo().join("scenes"));
    let parse = |t: &str| gpurt::scene::parse(&text(t), "a.toml", &assets);
    let cam = parse("").unwrap().camera;
    assert_eq!((cam.aperture, cam.focus_distance), (0.0, 3.0), "defaults: a pinhole, focused at look_at");
    let e = parse("aperture = -0.1").unwrap_err().to_string();
    assert!(e.contains("a.toml:4:12") && e.contains("camera.aperture"), "{e}");
    let e = parse("focus_distance = 0.0").unwrap_err().to_string();
    assert!(e.contains("a.toml:4:18") && e.contains("camera.focus_distance"), "{e}");
}

/// Adaptive sampling cannot see a lens's blur in its one-sample first pass (a pinhole image):
/// with a lens it renders `spp_max` samples everywhere, the bytes of the uniform render, and
/// refines nothing.
#[test]
fn adaptive_sampling_through_a_lens_is_the_uniform_render() {
    let scene = ball(20.0, 0.2, 0.5, 5.0, 1);
    let adaptive = gpurt::Overrides { adaptive: Some(true), spp_max: Some(16), ..Default::default() };
    let uniform = gpurt::Overrides { samples: Some(16), ..Default::default() };
    let opts = |overrides| gpurt::RenderOptions { overrides, ..Default::default() };
    let a = common::cpu_with(&scene, &opts(adaptive), gpurt::cpu::Offsets::Gpu);
    let u = common::cpu_with(&scene, &opts(uniform), gpurt::cpu::Offsets::Gpu);
    assert_eq!(a.image.pixels, u.image.pixels);
    assert_eq!(a.n_refined, 0);
    if let Some(ctx) = gpu() {
        let a = common::render_with(ctx, &scene, &opts(adaptive));
        assert_eq!(a.image.pixels, common::render_with(ctx, &scene, &opts(uniform)).image.pixels);
    }
}
