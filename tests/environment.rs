//! Environment maps (`[render] environment`): the panorama's orientation decided by geometry (a
//! map whose texels say where they are), seen directly, through a mirror and through clear
//! glass; its rotation and intensity; the GPU against the f64 reference; bad inputs named.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render};
use gpurt::scene::{parse, Assets, Scene};
use std::path::Path;

const W: u32 = 64;
const H: u32 = 32;

/// An EXR panorama whose texel at (u, v) (v up) holds (u, v, 0.25): every lookup says where it
/// read. Linear, so bilinear filtering between texel centres returns exactly u and v.
fn write_where_map(dir: &Path) {
    let img = image::Rgb32FImage::from_fn(W, H, |x, y| {
        image::Rgb([(x as f32 + 0.5) / W as f32, 1.0 - (y as f32 + 0.5) / H as f32, 0.25])
    });
    img.save(dir.join("where.exr")).unwrap();
}

/// A 9×9 view along `look` (from the origin) of the panorama and `objects`, narrow enough that
/// the footprint stays within one texel.
fn view(dir: &Path, look: [f64; 3], extra_render: &str, objects: &str) -> Scene {
    let text = format!(
        "[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = {look:?}\nfov = 10.0\n[render]\nwidth = 9\nheight = 9\n\
         environment = \"where.exr\"\n{extra_render}\n{objects}\n"
    );
    parse(&text, "env.toml", &Assets::Dir(dir.to_path_buf())).unwrap_or_else(|e| panic!("{e}"))
}

/// The centre pixel on the f64 reference and (where there is one) the GPU.
fn centres(scene: &Scene) -> Vec<(&'static str, [f32; 3])> {
    let mut out = vec![("f64", common::cpu(scene).image.get(4, 4))];
    if let Some(ctx) = gpu() {
        out.push(("GPU", render(ctx, scene).image.get(4, 4)));
    }
    out
}

fn assert_reads(scene: &Scene, u: f32, v: f32, what: &str) {
    for (engine, c) in centres(scene) {
        assert!((c[0] - u).abs() < 2e-3 && (c[1] - v).abs() < 2e-3, "{what} ({engine}): read {c:?}, want u {u} v {v}");
    }
}

/// Looking along -z faces the image's centre column, +x lies to its right (u 0.75), -x to its
/// left, +z behind (the seam), and up climbs v by the elevation over 180°; on the picture, u
/// grows to the right as it does on the image: seen from inside, unmirrored.
#[test]
fn the_panorama_reads_unmirrored_from_inside() {
    let dir = tempfile::tempdir().unwrap();
    write_where_map(dir.path());
    assert_reads(&view(dir.path(), [0.0, 0.0, -1.0], "", ""), 0.5, 0.5, "along -z");
    assert_reads(&view(dir.path(), [1.0, 0.0, 0.0], "", ""), 0.75, 0.5, "along +x");
    assert_reads(&view(dir.path(), [-1.0, 0.0, 0.0], "", ""), 0.25, 0.5, "along -x");
    let up = 60f64.to_radians();
    assert_reads(&view(dir.path(), [0.0, up.sin(), -up.cos()], "", ""), 0.5, 0.5 + 60.0 / 180.0, "60° up");
    let image = common::cpu(&view(dir.path(), [0.0, 0.0, -1.0], "", "")).image;
    assert!(image.get(8, 4)[0] > image.get(0, 4)[0], "u must grow to the picture's right");
    assert!(image.get(4, 0)[1] > image.get(4, 8)[1], "v must grow up the picture");
}

/// `environment_rotate = 90` turns the panorama a quarter about +y as a mesh's `rotate` turns:
/// its centre column, along -z before, is now along -x; `environment_intensity` scales it.
#[test]
fn rotation_and_intensity() {
    let dir = tempfile::tempdir().unwrap();
    write_where_map(dir.path());
    assert_reads(&view(dir.path(), [-1.0, 0.0, 0.0], "environment_rotate = 90.0", ""), 0.5, 0.5, "turned, along -x");
    let bright = view(dir.path(), [0.0, 0.0, -1.0], "environment_intensity = 2.0", "");
    for (engine, c) in centres(&bright) {
        assert!((c[2] - 0.5).abs() < 1e-3, "{engine}: {c:?}");
    }
}

/// Looking 20° up along +z at a mirror facing the camera, the reflection leaves 20° up along -z
/// and reads the centre column there; through clear glass (ior 1) the ray reads what is
/// straight ahead, as if the ball were not there.
#[test]
fn through_a_mirror_and_through_clear_glass() {
    let dir = tempfile::tempdir().unwrap();
    write_where_map(dir.path());
    let mirror = "[materials.m]\ntype = \"mirror\"\ncolor = [1.0, 1.0, 1.0]\n[[polygons]]\n\
        vertices = [[-5.0, -5.0, 10.0], [5.0, -5.0, 10.0], [5.0, 5.0, 10.0], [-5.0, 5.0, 10.0]]\nmaterial = \"m\"\n";
    let tilted = 20f64.to_radians();
    // Looking 20° up at a mirror facing -z: the reflection leaves 20° up along -z.
    let scene = view(dir.path(), [0.0, tilted.sin(), tilted.cos()], "", mirror);
    assert_reads(&scene, 0.5, 0.5 + 20.0 / 180.0, "in the mirror");
    let glass =
        "[materials.g]\ntype = \"glass\"\nior = 1.0\n[[spheres]]\ncenter = [0.0, 0.0, -5.0]\nradius = 1.0\nmaterial = \"g\"\n";
    assert_reads(&view(dir.path(), [0.0, 0.0, -1.0], "", glass), 0.5, 0.5, "through clear glass");
}

/// The committed environment scene (a mirror and a glass ball under a panorama): the GPU within
/// the committed scenes' tolerance of the f64 reference.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn the_gpu_follows_the_f64_environment() {
    let Some(ctx) = gpu() else { return };
    let scene = common::scene_file("environment.toml");
    assert!(scene.environment.is_some());
    let c = gpurt::compare::compare(&common::cpu(&scene).image, &render(ctx, &scene).image).unwrap();
    assert!(c.over_2 <= 0.001 && c.flip_mean <= 0.005, "{}", c.to_json());
}

/// A missing file, a non-finite texel, a negative intensity and a rotation without a panorama
/// are errors naming the key.
#[test]
fn bad_environments_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = |render: &str| {
        let text = format!("[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, -1.0]\n[render]\n{render}\n");
        parse(&text, "env.toml", &Assets::Dir(dir.path().to_path_buf())).map(|_| ()).unwrap_err().to_string()
    };
    let e = scene("environment = \"sky.exr\"");
    assert!(e.contains("env.toml:5:15") && e.contains("sky.exr"), "{e}");
    let nan = image::Rgb32FImage::from_fn(4, 2, |x, _| image::Rgb([if x == 3 { f32::NAN } else { 0.5 }, 0.5, 0.5]));
    nan.save(dir.path().join("nan.exr")).unwrap();
    let e = scene("environment = \"nan.exr\"");
    assert!(e.contains("texel (3, 0)") && e.contains("finite"), "{e}");
    write_where_map(dir.path());
    let e = scene("environment = \"where.exr\"\nenvironment_intensity = -1.0");
    assert!(e.contains("render.environment_intensity") && e.contains("negative"), "{e}");
    let e = scene("environment_rotate = 10.0");
    assert!(e.contains("env.toml:5:22") && e.contains("need `render.environment`"), "{e}");
}

/// A turn of 90° plus a thousand full turns reads as 90°: the turn is reduced before the
/// kernel's f32 sine and cosine see it.
#[test]
fn a_thousand_turns_more_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write_where_map(dir.path());
    let many = format!("environment_rotate = {}", 90.0 + 360.0 * 1000.0);
    assert_reads(&view(dir.path(), [-1.0, 0.0, 0.0], &many, ""), 0.5, 0.5, "turned 1000 times more");
}

/// The panorama is no texture a material can name: a material's own texture called
/// `environment` keeps its image, and naming `environment` without declaring it is an error.
#[test]
fn materials_never_get_the_panorama() {
    let repo = common::repo().join("scenes");
    let text = |textures: &str| {
        format!(
            "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[render]\n\
             environment = \"textures/globe.png\"\n{textures}\n[materials.m]\ntype = \"phong\"\ntexture = \"environment\"\n\
             [[spheres]]\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"m\"\n"
        )
    };
    let scene = parse(&text("[textures]\nenvironment = \"textures/checker.png\""), "a.toml", &Assets::Dir(repo.clone())).unwrap();
    let t = scene.materials[0].texture_ix.unwrap();
    assert_eq!(scene.textures[t].file, "textures/checker.png");
    assert_eq!(scene.textures[scene.environment.as_ref().unwrap().texture_ix].file, "textures/globe.png");
    let e = parse(&text(""), "a.toml", &Assets::Dir(repo)).unwrap_err().to_string();
    assert!(e.contains("environment"), "{e}");
}
