//! Offsets that hold at every scale, decided by invariance and by an f64 render rather than the
//! twin: every committed scene and hard case scaled by 10^k renders like itself unscaled, also with
//! its lights moved out to 1e5 times the scene's size; and the mixed-scale hard case (a 1e-4
//! sphere on a 1e4 floor lit from 1e3 away) renders like an f64 render with f64-sized offsets.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, scene_file, scene_names};
use glam::DVec3;
use gpurt::compare::compare;
use gpurt::image_io::Image;
use gpurt::scene::kinds::{Kind, KINDS};
use gpurt::scene::{Camera, LightKind, Scene};
use gpurt::Renderer;

/// The scene with every position and length multiplied by `s` (about the world origin). The
/// shading model has no distance falloff, so the picture is the same in exact arithmetic.
fn scaled(scene: &Scene, s: f64) -> Scene {
    let mut out = scene.clone();
    let Camera { position, look_at, up, fov, aperture, focus_distance } = out.camera;
    // Every length of the camera, so a new one cannot be missed (the destructuring fails to compile).
    out.camera = Camera {
        position: position * s,
        look_at: look_at * s,
        up,
        fov,
        aperture: aperture * s,
        focus_distance: focus_distance * s,
    };
    // Every kind (a kind left out here rendered unscaled, and its scene differed).
    for kind in KINDS {
        match kind {
            Kind::Sphere => out.spheres.iter_mut().for_each(|sp| {
                sp.center *= s;
                sp.radius *= s;
            }),
            Kind::Polygon => out.polygons.iter_mut().flat_map(|p| &mut p.vertices).for_each(|v| *v *= s),
            // A texture period in world units scales with the scene: uv per unit length inversely.
            Kind::Disc => out.discs.iter_mut().for_each(|d| {
                d.center *= s;
                d.radius *= s;
                d.inner_radius *= s;
                d.uv_scale = d.uv_scale.map(|u| u / s);
            }),
            Kind::Box => out.boxes.iter_mut().for_each(|b| {
                b.center *= s;
                b.half *= s;
                b.uv_scale = b.uv_scale.map(|u| u / s);
            }),
            Kind::Cylinder => out.cylinders.iter_mut().for_each(|c| {
                *c = gpurt::scene::Cylinder::new(c.base * s, c.cap * s, c.radius * s, c.open, c.material_ix);
            }),
            // An instance's mesh scaled in its frame and its translation: s·(L·v + T) = L·(s·v) + s·T.
            Kind::Triangle => {
                let shared = out.shared_meshes.iter_mut().flat_map(|m| &mut m.triangles);
                out.triangles.iter_mut().chain(shared).flat_map(|t| &mut t.v).for_each(|v| *v *= s);
                out.instances.iter_mut().for_each(|i| i.translate *= s);
            }
            Kind::Plane => out.planes.iter_mut().for_each(|p| {
                p.point *= s;
                p.uv_scale /= s;
            }),
        }
    }
    for l in &mut out.lights {
        match &mut l.kind {
            LightKind::Point(p) => *p *= s,
            LightKind::Rectangle { corner, edge1, edge2 } => (*corner, *edge1, *edge2) = (*corner * s, *edge1 * s, *edge2 * s),
            LightKind::Sphere { center, radius } => (*center, *radius) = (*center * s, *radius * s),
            LightKind::Directional(_) => {}
        }
    }
    out
}

/// The lights moved out along their directions from the scene's centre to 1e5 times its size
/// (a stand-in for the sun; an area light whole, its shape kept).
fn far_lights(scene: &Scene) -> Scene {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = -lo;
    let mut grow = |p: DVec3| {
        lo = lo.min(p);
        hi = hi.max(p);
    };
    scene.spheres.iter().for_each(|s| {
        grow(s.center - s.radius);
        grow(s.center + s.radius)
    });
    scene.polygons.iter().flat_map(|p| &p.vertices).for_each(|v| grow(*v));
    scene.triangles.iter().flat_map(|t| &t.v).for_each(|v| grow(*v));
    let (centre, size) = ((lo + hi) / 2.0, (hi - lo).length());
    let mut out = scene.clone();
    for l in &mut out.lights {
        // An area light moves whole, its shape kept.
        let Some(at) = l.kind.center() else { continue };
        let Some(d) = (at - centre).try_normalize() else { continue };
        let shift = centre + d * (1e5 * size) - at;
        match &mut l.kind {
            LightKind::Point(p) => *p += shift,
            LightKind::Rectangle { corner, .. } => *corner += shift,
            LightKind::Sphere { center, .. } => *center += shift,
            LightKind::Directional(_) => {}
        }
    }
    out
}

/// Renders `scenes` (the same scene at several scales): the scale changes no count, so the
/// renderer compiles the variant once.
fn render_all(renderer: &Renderer, scenes: &[Scene]) -> Vec<Image> {
    scenes.iter().map(|s| common::render(renderer, s).image).collect()
}

const SCALES: [f64; 4] = [1e-6, 1e-3, 1e3, 1e6];

fn all_scenes() -> Vec<(String, Scene)> {
    let mut out = Vec::new();
    for name in scene_names("scenes") {
        let mut scene = scene_file(&format!("{name}.toml"));
        (scene.render.width, scene.render.height) = (128, 96);
        out.push((name, scene));
    }
    for name in scene_names("scenes/hard") {
        out.push((format!("hard/{name}"), scene_file(&format!("hard/{name}.toml"))));
    }
    out
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn every_scene_renders_alike_at_every_scale_with_near_and_far_lights() {
    let Some(ctx) = gpu() else { return };
    let mut failed = Vec::new();
    for (name, scene) in all_scenes() {
        for (lights, base) in [("its lights", scene.clone()), ("far lights", far_lights(&scene))] {
            let mut set = vec![base.clone()];
            set.extend(SCALES.iter().map(|&s| scaled(&base, s)));
            let images = render_all(ctx, &set);
            for (s, image) in SCALES.iter().zip(&images[1..]) {
                let c = compare(&images[0], image).unwrap();
                // Within 1/255 on 99.9% of pixels of the unscaled render.
                if c.p999 > 1 {
                    failed.push(format!("{name} with {lights} scaled by {s:e}: {}", c.to_json()));
                }
            }
        }
    }
    assert!(failed.is_empty(), "renders that change with the scale:\n{}", failed.join("\n"));
}

#[test]
fn mixed_scales_match_an_f64_render_with_f64_offsets() {
    let scene = scene_file("hard/mixed_scale.toml");
    let exact = common::cpu_with(&scene, &Default::default(), gpurt::cpu::Offsets::F64).image;
    let mut images = vec![("cpu", common::cpu(&scene).image)];
    if let Some(ctx) = gpu() {
        images.push(("gpu", common::render(ctx, &scene).image));
    }
    for (who, image) in images {
        let c = compare(&exact, &image).unwrap();
        assert!(c.p999 <= 1 && c.over_2 <= 0.001, "{who}: offsets sized for f32 move the picture: {}", c.to_json());
    }
}
