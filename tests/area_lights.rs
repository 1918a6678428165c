//! Area lights against geometry computed apart from the renderer: a rectangle's and a sphere's
//! penumbra behind a ball integrated here over the light, a tiny area light equal to a point
//! light, and the stratified pattern deterministic and converging.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render, scene_file, scene_text};
use glam::DVec3;
use gpurt::compare::compare;

/// The camera 10 above the origin looking straight down (up +z, so the image's right is -x),
/// a white Lambert floor (kd 1, no ambient, no highlight) at y = 0, a ball of radius 0.5 at
/// `BALL` between it and `light` (a `[[lights]]` body of intensity 1).
fn penumbra_scene(light: &str, samples: u32) -> gpurt::scene::Scene {
    scene_text(&format!(
        "[camera]\nposition = [0.0, 10.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = {FOV}\n\
         [render]\nwidth = {SIZE}\nheight = {SIZE}\nsamples = {samples}\nambient = 0.0\nbackground = [0.0, 0.0, 0.0]\n\
         [[lights]]\n{light}\n\
         [materials.floor]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\nka = 0.0\nkd = 1.0\nks = 0.0\n\
         [materials.ball]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\n\
         [[planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[spheres]]\ncenter = {BALL:?}\nradius = {RADIUS}\nmaterial = \"ball\"\n"
    ))
}

const FOV: f64 = 24.0;
const SIZE: u32 = 40;
const BALL: [f64; 3] = [0.3, 1.2, -0.2];
const RADIUS: f64 = 0.5;

/// Where the camera ray through image point (x, y) (pixels, y down) meets the floor, and
/// whether it reaches the floor at all (the ball hides some): the camera model written out.
fn floor_point(x: f64, y: f64) -> Option<DVec3> {
    let t = (FOV.to_radians() / 2.0).tan();
    let (u, v) = ((2.0 * x / SIZE as f64 - 1.0) * t, (1.0 - 2.0 * y / SIZE as f64) * t);
    // forward -y, up +z, right = forward × up = -x.
    let dir = DVec3::new(-u, -1.0, v);
    let eye = DVec3::new(0.0, 10.0, 0.0);
    let p = eye + 10.0 * dir;
    (!segment_meets_ball(eye, p)).then_some(p)
}

fn segment_meets_ball(a: DVec3, b: DVec3) -> bool {
    let (d, oc) = (b - a, a - DVec3::from_array(BALL));
    let (qa, qb, qc) = (d.dot(d), 2.0 * oc.dot(d), oc.dot(oc) - RADIUS * RADIUS);
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return false;
    }
    let (t0, t1) = ((-qb - disc.sqrt()) / (2.0 * qa), (-qb + disc.sqrt()) / (2.0 * qa));
    t1 > 0.0 && t0 < 1.0
}

/// The floor's radiance at p under points `qs` of a light of intensity 1 spread evenly over
/// them: the mean of cos(θ) over the points the ball does not hide (no fall-off).
fn radiance(p: DVec3, qs: &[DVec3]) -> f64 {
    qs.iter().filter(|q| !segment_meets_ball(p, **q)).map(|q| (q.y - p.y) / (*q - p).length()).sum::<f64>() / qs.len() as f64
}

/// The expected image: each pixel the mean over 4 × 4 points of it (None where the ball
/// shows, and beside that) of the radiance from the points `light(p)` gives for the floor point p.
fn expected(light: &dyn Fn(DVec3) -> Vec<DVec3>) -> Vec<Option<f64>> {
    let mut out = Vec::new();
    for y in 0..SIZE {
        for x in 0..SIZE {
            let mut sum = 0.0;
            let mut hidden = false;
            for k in 0..16 {
                let (ox, oy) = ((k % 4) as f64 + 0.5, (k / 4) as f64 + 0.5);
                match floor_point(x as f64 + ox / 4.0, y as f64 + oy / 4.0) {
                    Some(p) => sum += radiance(p, &light(p)),
                    None => hidden = true,
                }
            }
            out.push((!hidden).then_some(sum / 16.0));
        }
    }
    // The pixels beside the ball's outline too: its edge may cross them between the points.
    let n = SIZE as usize;
    let near_ball = |i: usize| {
        let (x, y) = (i % n, i / n);
        (x.saturating_sub(1)..(x + 2).min(n)).any(|a| (y.saturating_sub(1)..(y + 2).min(n)).any(|b| out[b * n + a].is_none()))
    };
    (0..n * n).map(|i| if near_ball(i) { None } else { out[i] }).collect()
}

/// A horizontal 2 × 1.5 rectangle centred 3.5 above the origin: a 48 × 48 grid of its points.
fn rectangle_points(_: DVec3) -> Vec<DVec3> {
    let n = 48;
    let mut qs = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (u, v) = ((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
            qs.push(DVec3::new(-1.0 + 2.0 * u, 3.5, -0.75 + 1.5 * v));
        }
    }
    qs
}

/// A sphere of radius 0.8 centred 3.5 above the origin as seen from p: its outline, the disc
/// where the cone from p touches it, evenly by area (rings of equal area, 48 × 48 points).
fn sphere_points(p: DVec3) -> Vec<DVec3> {
    let (c, r) = (DVec3::new(0.0, 3.5, 0.0), 0.8);
    let to_c = c - p;
    let d = to_c.length();
    let w = to_c / d;
    let e1 = w.cross(DVec3::X).normalize();
    let e2 = w.cross(e1);
    let (centre, rho) = (c - (r * r / d) * w, r * (1.0 - (r / d).powi(2)).sqrt());
    let n = 48;
    let mut qs = Vec::new();
    for i in 0..n {
        let ring = rho * ((i as f64 + 0.5) / n as f64).sqrt();
        for j in 0..n {
            let a = std::f64::consts::TAU * (j as f64 + 0.5 * (i % 2) as f64) / n as f64;
            qs.push(centre + ring * (a.cos() * e1 + a.sin() * e2));
        }
    }
    qs
}

/// Mean and largest |rendered - expected| over the floor pixels, and how many of them lie in a
/// penumbra (expected between 5% and 95% of the unshadowed radiance nearby).
fn errors(img: &gpurt::image_io::Image, want: &[Option<f64>]) -> (f64, f64, usize) {
    let (mut sum, mut max, mut n, mut soft) = (0.0, 0.0f64, 0, 0);
    for (i, w) in want.iter().enumerate() {
        let Some(w) = w else { continue };
        let (x, y) = (i as u32 % SIZE, i as u32 / SIZE);
        let e = (img.get(x, y)[0] as f64 - w).abs();

        (sum, max, n) = (sum + e, max.max(e), n + 1);
        soft += usize::from(*w > 0.05 * 0.85 && *w < 0.95 * 0.85);
    }
    (sum / n as f64, max, soft)
}

/// Both lights' penumbrae on the f64 reference and the GPU, 256 samples a pixel × 16 per hit
/// (4096 stratified points of the light a pixel, each light stratum once): mean error under
/// 0.0015 and none over 0.03 of the floor's radiance (about 0.9 unshadowed), with over 200
/// pixels in penumbra. What is left is noise, not bias (measured: mean 0.0011, max 0.0195, the
/// signs mixed): pixel and light strata are paired at random, so where the shadow's edge moves
/// across a pixel (here by a tenth of the light per pixel) the pixel × light integral keeps a
/// 1/sqrt(samples) part.
#[test]
fn penumbrae_match_the_light_integrated_apart() {
    let rect = "center = [0.0, 3.5, 0.0]\nsize = [2.0, 1.5]\nlight_samples = 16";
    let sphere = "center = [0.0, 3.5, 0.0]\nradius = 0.8\nlight_samples = 16";
    for (label, light, points) in
        [("rectangle", rect, &rectangle_points as &dyn Fn(DVec3) -> Vec<DVec3>), ("sphere", sphere, &sphere_points)]
    {
        let scene = penumbra_scene(light, 256);
        let want = expected(points);
        let mut images = vec![("f64", common::cpu(&scene).image)];
        if let Some(ctx) = gpu() {
            images.push(("gpu", render(ctx, &scene).image));
        }
        for (engine, img) in images {
            let (mean, max, soft) = errors(&img, &want);
            eprintln!("{label} on {engine}: mean {mean:.5}, max {max:.5}, {soft} penumbra pixels");
            assert!(soft > 200, "{label}: only {soft} pixels in penumbra");
            assert!(mean < 0.0015 && max < 0.03, "{label} on {engine}: mean error {mean}, max {max}");
        }
    }
}

/// A point light's scene keeps its brightness and shadows when the light becomes a tiny
/// rectangle or sphere in its place: within 2/255 on 99.9% of pixels, on both engines.
#[test]
fn a_tiny_area_light_is_its_point_light() {
    let base = std::fs::read_to_string(common::repo().join("scenes/shadows.toml")).unwrap();
    let point = scene_text(&base);
    let rect = base.replace("position = [-4.0, 6.0, -2.0]", "center = [-4.0, 6.0, -2.0]\nsize = [1e-3, 1e-3]\nlight_samples = 4");
    let sphere = base.replace("position = [4.0, 5.0, -3.0]", "center = [4.0, 5.0, -3.0]\nradius = 1e-3");
    assert!(rect != base && sphere != base);
    let check = |engine: &str, a: &gpurt::image_io::Image, b: &gpurt::image_io::Image| {
        let c = compare(a, b).unwrap();
        assert!(c.over_2 <= 0.001, "{engine}: {}", c.to_json());
    };
    let cpu_point = common::cpu(&point).image;
    for text in [&rect, &sphere] {
        check("f64", &cpu_point, &common::cpu(&scene_text(text)).image);
    }
    let Some(ctx) = gpu() else { return };
    let gpu_point = render(ctx, &point).image;
    for text in [&rect, &sphere] {
        check("gpu", &gpu_point, &render(ctx, &scene_text(text)).image);
    }
}

/// The pattern is deterministic (two renders, the same bytes), and 16 samples a pixel give a
/// smooth penumbra: against 1024, PSNR over 40 dB, where one sample a pixel (a hashed dither)
/// stays under it.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn stratified_light_samples_are_deterministic_and_converge() {
    let Some(ctx) = gpu() else { return };
    let at = |samples: u32| {
        let mut scene = scene_file("soft_shadows.toml");
        scene.render.samples = samples;
        render(ctx, &scene).image
    };
    let (one, sixteen, reference) = (at(1), at(16), at(1024));
    assert_eq!(one.pixels, at(1).pixels, "one sample a pixel differs between renders");
    assert_eq!(sixteen.pixels, at(16).pixels, "16 samples a pixel differ between renders");
    let (p1, p16) = (compare(&reference, &one).unwrap().psnr, compare(&reference, &sixteen).unwrap().psnr);
    eprintln!("PSNR against 1024 spp: 1 spp {p1:.1} dB, 16 spp {p16:.1} dB");
    assert!(p16 > 40.0 && p1 < 40.0, "1 spp {p1} dB, 16 spp {p16} dB");
}

/// A rectangle light lying in the ceiling's plane (scenes/hard/area_light_in_ceiling.toml)
/// lights the room as if the ceiling were not there: every pixel of the lower half (where the
/// ceiling is not seen) the same with and without it, on both engines; a sample's own surface
/// blocking it would leave a speckled, darker floor.
#[test]
fn a_surface_the_light_lies_in_does_not_shadow_it() {
    let text = std::fs::read_to_string(common::repo().join("scenes/hard/area_light_in_ceiling.toml")).unwrap();
    let ceiling = "[[polygons]]   # ceiling, facing down\nvertices = [[-2.0, 3.0, -4.0], [-2.0, 3.0, 2.0], [2.0, 3.0, 2.0], [2.0, 3.0, -4.0]]\nmaterial = \"wall\"\n";
    assert!(text.contains(ceiling));
    let (with, without) = (scene_text(&text), scene_text(&text.replace(ceiling, "")));
    let lower_half = |img: &gpurt::image_io::Image| img.pixels[img.pixels.len() / 2..].to_vec();
    let same = |engine: &str, a: &gpurt::image_io::Image, b: &gpurt::image_io::Image| {
        let diffs: Vec<f32> = lower_half(a)
            .iter()
            .zip(lower_half(b))
            .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs()).fold(0.0, f32::max))
            .collect();
        let (worst, n) = (diffs.iter().copied().fold(0.0, f32::max), diffs.iter().filter(|d| **d > 1e-5).count());
        assert!(worst < 1e-5, "{engine}: the ceiling changes the lower half by up to {worst} ({n} pixels)");
    };
    same("f64", &common::cpu(&with).image, &common::cpu(&without).image);
    let Some(ctx) = gpu() else { return };
    same("gpu", &render(ctx, &with).image, &render(ctx, &without).image);
}
