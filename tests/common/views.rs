//! Small flat-lit views of one primitive, shared by the tests that decide primitives by geometry (tests/primitives.rs, tests/solids.rs).

use super::{cpu, gpu, render, scene_text};
use glam::DVec3;
use gpurt::image_io::Image;
use gpurt::scene::Scene;

pub const W: u32 = 120;
pub const H: u32 = 90;

/// A scene of one flat-lit primitive (`kind`: its table, e.g. discs) on black, seen from
/// `camera` (TOML), with `extra` (textures, materials) before it.
pub fn flat_scene(camera: &str, kind: &str, entry: &str, extra: &str) -> Scene {
    scene_text(&format!(
        "{camera}\n[render]\nwidth = {W}\nheight = {H}\nbackground = [0.0, 0.0, 0.0]\nambient = 1.0\n\n\
         [materials.flat]\ntype = \"phong\"\nka = 1.0\nkd = 0.0\nks = 0.0\n{extra}\n[[{kind}]]\n{entry}\n"
    ))
}

/// The direction of pixel (x, y)'s centre ray, from the camera's definition (docs/scene-format.md).
pub fn pixel_dir(scene: &Scene, x: u32, y: u32) -> DVec3 {
    let (right, up, forward) = scene.camera.basis();
    let tan_half = (scene.camera.fov.to_radians() / 2.0).tan();
    let sx = (2.0 * (x as f64 + 0.5) / W as f64 - 1.0) * tan_half * W as f64 / H as f64;
    let sy = (1.0 - 2.0 * (y as f64 + 0.5) / H as f64) * tan_half;
    (forward + sx * right + sy * up).normalize()
}

/// Every image of `scene`: the f64 reference's, and the GPU's where there is one.
pub fn images(scene: &Scene) -> Vec<(&'static str, Image)> {
    let mut out = vec![("f64 reference", cpu(scene).image)];
    if let Some(ctx) = gpu() {
        out.push(("GPU", render(ctx, scene).image));
    }
    out
}

/// Writes a 2 × 2 texture into `dir` (red top-left, green top-right, blue bottom-left, white
/// bottom-right) and returns the TOML of a flat material `tex` showing it.
pub fn quadrants(dir: &std::path::Path) -> String {
    let img = image::RgbImage::from_fn(2, 2, |x, y| {
        image::Rgb(match (x, y) {
            (0, 0) => [255, 0, 0],
            (1, 0) => [0, 255, 0],
            (0, 1) => [0, 0, 255],
            _ => [255, 255, 255],
        })
    });
    img.save(dir.join("quadrants.png")).unwrap();
    format!(
        "[textures]\nq = \"{}\"\n[materials.tex]\ntype = \"phong\"\ntexture = \"q\"\nka = 1.0\nkd = 0.0\nks = 0.0\n",
        dir.join("quadrants.png").display()
    )
}

/// The view shows the quadrants texture upright around the image's centre.
pub fn check_quadrants(scene: &Scene, what: &str) {
    for (who, image) in images(scene) {
        let (cx, cy, d) = (W / 2, H / 2, 12);
        let at = |x: u32, y: u32| image.get(x, y).map(|c| (c > 0.5) as u8);
        let got = [at(cx - d, cy - d), at(cx + d, cy - d), at(cx - d, cy + d), at(cx + d, cy + d)];
        assert_eq!(got, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], "{who}, {what}: quadrants as seen");
    }
}
