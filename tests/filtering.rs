//! Texture filtering decided by geometry, not by the f64 twin: a fronto-parallel textured quad that
//! fills the view with 4 × 4 texels per pixel must show, at one sample per pixel, each pixel's
//! 4 × 4 block mean (the exact box filter of the footprint); at 1 × 1 the texture itself; and the
//! same quad seen in a flat mirror at the unfolded distance must show the same block means.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use glam::DVec3;
use gpurt::image_io::Image;
use std::path::Path;

/// Image size in pixels (square).
const SIZE: u32 = 32;
/// Vertical field of view: narrow, so the corner rays' footprint is 1.0003 × the centre's and
/// the level chosen stays within 0.0005 of an integer.
const FOV: f64 = 2.0;

/// Pseudo-random bytes (xorshift64) from `seed`: the same texture on every run.
fn noise(seed: u64) -> impl FnMut() -> u8 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 56) as u8
    }
}

/// A texture of `n × n` pseudo-random texels, written as an 8-bit PNG; returns its linear texels
/// (rows from the top) as the renderer decodes them.
fn write_texture(dir: &Path, n: u32) -> Vec<[f32; 3]> {
    let mut next = noise(0x2545_f491_4f6c_dd1d);
    let img = image::RgbImage::from_fn(n, n, |_, _| image::Rgb([next(), next(), next()]));
    img.save(dir.join("noise.png")).unwrap();
    let lut = gpurt::srgb::decode_table();
    img.pixels().map(|p| p.0.map(|c| lut[c as usize])).collect()
}

/// The mean of each `k × k` block of an `n × n` texture, rows from the top.
fn block_means(texels: &[[f32; 3]], n: usize, k: usize) -> Vec<[f32; 3]> {
    let m = n / k;
    (0..m * m)
        .map(|b| {
            let (bx, by) = (b % m, b / m);
            let mut sum = [0.0f64; 3];
            for y in by * k..(by + 1) * k {
                for x in bx * k..(bx + 1) * k {
                    for (s, c) in sum.iter_mut().zip(texels[y * n + x]) {
                        *s += f64::from(c);
                    }
                }
            }
            sum.map(|s| (s / (k * k) as f64) as f32)
        })
        .collect()
}

/// A quad in the plane at distance `at` along +z (the camera's forward) whose uv square spans the
/// view seen from `distance` away: uv (0, 0) at the image's bottom-left corner.
fn quad_toml(at: f64, distance: f64, material: &str) -> String {
    // The camera looks along +z with up +y: right = forward × up = -x.
    let h = distance * (FOV.to_radians() * 0.5).tan();
    let corner = |s: f64, t: f64| DVec3::new(-s * h, t * h, at).to_array();
    format!(
        "[[polygons]]\nvertices = [{:?}, {:?}, {:?}, {:?}]\nuvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]\nmaterial = \"{material}\"\n",
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, 1.0)
    )
}

fn scene(dir: &Path, body: &str) -> gpurt::scene::Scene {
    let text = format!(
        "[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\nfov = {FOV}\n\n[render]\nwidth = {SIZE}\nheight = {SIZE}\n\
         background = [0.0, 0.0, 0.0]\nambient = 1.0\n\n[textures]\nnoise = \"noise.png\"\n\n\
         [materials.flat]\ntype = \"phong\"\ntexture = \"noise\"\nka = 1.0\nkd = 0.0\nks = 0.0\n\n\
         [materials.mirror]\ntype = \"mirror\"\ncolor = [1.0, 1.0, 1.0]\n\n{body}"
    );
    std::fs::write(dir.join("filter.toml"), text).unwrap();
    gpurt::scene::load_file(&dir.join("filter.toml")).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_close(what: &str, image: &Image, expected: &[[f32; 3]], tol: f32) {
    let mut worst = (0.0f32, 0);
    for (i, (p, e)) in image.pixels.iter().zip(expected).enumerate() {
        let d = p.iter().zip(e).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        if d > worst.0 {
            worst = (d, i);
        }
    }
    let i = worst.1;
    assert!(
        worst.0 <= tol,
        "{what}: pixel ({}, {}) is {:?}, expected {:?} (off by {}, allowed {tol})",
        i as u32 % SIZE,
        i as u32 / SIZE,
        image.pixels[i],
        expected[i],
        worst.0
    );
}

/// Every case on the f64 reference (to the level's rounding) and on the GPU (its texels are halves).
fn check(what: &str, scene: &gpurt::scene::Scene, expected: &[[f32; 3]]) {
    assert_close(&format!("{what} (f64 reference)"), &common::cpu(scene).image, expected, 1e-3);
    if let Some(gpu) = common::gpu() {
        assert_close(&format!("{what} (GPU)"), &common::render(gpu, scene).image, expected, 2e-3);
    }
}

#[test]
fn a_minified_texture_shows_each_pixels_footprint_mean() {
    let dir = tempfile::tempdir().unwrap();
    let texels = write_texture(dir.path(), 4 * SIZE);
    let means = block_means(&texels, 4 * SIZE as usize, 4);
    // The test would see point sampling: a block's texels are far from its mean.
    let n = 4 * SIZE as usize;
    let far = means.iter().enumerate().filter(|(b, m)| {
        let (x, y) = (b % SIZE as usize * 4 + 1, b / SIZE as usize * 4 + 1);
        (texels[y * n + x][0] - m[0]).abs() > 0.05
    });
    assert!(far.count() > means.len() / 2);
    check("4 × 4 texels per pixel", &scene(dir.path(), &quad_toml(10.0, 10.0, "flat")), &means);
}

#[test]
fn a_texture_at_one_texel_per_pixel_is_not_blurred() {
    let dir = tempfile::tempdir().unwrap();
    let texels = write_texture(dir.path(), SIZE);
    check("1 texel per pixel", &scene(dir.path(), &quad_toml(10.0, 10.0, "flat")), &texels);
}

#[test]
fn a_flat_mirror_keeps_the_footprint_of_the_unfolded_ray() {
    let dir = tempfile::tempdir().unwrap();
    let texels = write_texture(dir.path(), 4 * SIZE);
    let means = block_means(&texels, 4 * SIZE as usize, 4);
    // A mirror 4 ahead facing the camera and the quad 6 behind it: the unfolded distance is 14.
    let mirror = "[[polygons]]\nvertices = [[-1.0, -1.0, 4.0], [1.0, -1.0, 4.0], [1.0, 1.0, 4.0], [-1.0, 1.0, 4.0]]\nmaterial = \"mirror\"\n";
    let body = format!("{mirror}\n{}", quad_toml(-6.0, 14.0, "flat"));
    check("through a mirror", &scene(dir.path(), &body), &means);
}

/// Side of the globe images in pixels: odd, so the centre pixel's ray meets the pole or the seam.
const GLOBE: u32 = 33;
const RED: [f32; 3] = [1.0, 0.0, 0.0];
const GREEN: [f32; 3] = [0.0, 1.0, 0.0];
const BLUE: [f32; 3] = [0.0, 0.0, 1.0];

/// A 128 × 64 sphere texture: its top quarter red, bottom quarter blue, the 16 columns on either
/// side of the seam (u = 0 ≡ 1) green and noise between: a filter that reaches across a pole, wraps
/// v at it, or falls to the coarsest level there shows the noise's and the other colours' mean.
fn write_globe_texture(dir: &Path) {
    let mut next = noise(0x9e37_79b9_7f4a_7c15);
    let u8s = |c: [f32; 3]| image::Rgb(c.map(|v| (v * 255.0) as u8));
    let img = image::RgbImage::from_fn(128, 64, |x, y| match (x, y) {
        (_, 0..16) => u8s(RED),
        (_, 48..) => u8s(BLUE),
        (0..16 | 112.., _) => u8s(GREEN),
        _ => image::Rgb([next(), next(), next()]),
    });
    img.save(dir.join("globe.png")).unwrap();
}

/// The unit globe seen from 3 away at `eye` at one sample per pixel.
fn globe_scene(dir: &Path, eye: [f64; 3], up: [f64; 3]) -> gpurt::scene::Scene {
    write_globe_texture(dir);
    let text = format!(
        "[camera]\nposition = {eye:?}\nlook_at = [0.0, 0.0, 0.0]\nup = {up:?}\nfov = 40.0\n\n[render]\nwidth = {GLOBE}\nheight = {GLOBE}\n\
         background = [0.0, 0.0, 0.0]\nambient = 1.0\n\n[textures]\nglobe = \"globe.png\"\n\n\
         [materials.globe]\ntype = \"phong\"\ntexture = \"globe\"\nka = 1.0\nkd = 0.0\nks = 0.0\n\n\
         [[spheres]]\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"globe\"\n"
    );
    std::fs::write(dir.join("globe.toml"), text).unwrap();
    gpurt::scene::load_file(&dir.join("globe.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// Every pixel within `dx` columns and `dy` rows of the centre shows `colour`, on the f64 reference
/// and on the GPU.
fn check_centre(what: &str, scene: &gpurt::scene::Scene, (dx, dy): (i32, i32), colour: [f32; 3]) {
    let mut images = vec![("f64 reference", common::cpu(scene).image)];
    if let Some(gpu) = common::gpu() {
        images.push(("GPU", common::render(gpu, scene).image));
    }
    let c = (GLOBE / 2) as i32;
    for (who, image) in images {
        for y in c - dy..=c + dy {
            for x in c - dx..=c + dx {
                let p = image.pixels[(y * GLOBE as i32 + x) as usize];
                let off = p.iter().zip(colour).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
                assert!(off <= 2e-3, "{what} ({who}): pixel ({x}, {y}) is {p:?}, expected {colour:?}");
            }
        }
    }
}

#[test]
fn a_globe_pole_at_one_sample_shows_the_rows_around_it() {
    // The footprint's u span grows without bound at a pole: filtered isotropically it reached the
    // coarsest level, the whole texture's mean, in a dot of a few pixels.
    let dir = tempfile::tempdir().unwrap();
    let north = globe_scene(dir.path(), [0.0, 3.0, 0.0], [0.0, 0.0, -1.0]);
    check_centre("north pole", &north, (5, 5), RED);
    let south = globe_scene(dir.path(), [0.0, -3.0, 0.0], [0.0, 0.0, -1.0]);
    check_centre("south pole", &south, (5, 5), BLUE);
}

#[test]
fn a_globe_seam_filters_across_u_0_and_1() {
    let dir = tempfile::tempdir().unwrap();
    let seam = globe_scene(dir.path(), [0.0, 0.0, 3.0], [0.0, 1.0, 0.0]);
    check_centre("seam", &seam, (2, 5), GREEN);
}

/// Incidence of the grazing quad: 1 / cos i = 4, so a pixel's footprint is 4 times as long along
/// the surface as across.
const STRETCH: f64 = 4.0;

/// A quad 10 ahead tilted back about the x axis to cos i = 1 / STRETCH, filling a 0.1° view, with
/// uv (0, 0) at the image's bottom-left: each pixel covers 1 texel across and STRETCH along of an
/// SIZE × STRETCH·SIZE texture (to 0.3 % at the image's edges, from perspective). `texel(x, y)`
/// gives each texel's value (rows from the top).
/// With `mesh`, the quad is two triangles of an OBJ file instead of a polygon.
fn grazing_scene(dir: &Path, mesh: bool, texel: impl Fn(u32, u32) -> u8) -> gpurt::scene::Scene {
    let fov = 0.1f64;
    let (rows, d) = (STRETCH as u32 * SIZE, 10.0);
    image::GrayImage::from_fn(SIZE, rows, |x, y| image::Luma([texel(x, y)])).save(dir.join("stripes.png")).unwrap();
    let a = d * (fov.to_radians() * 0.5).tan();
    let cos_i = 1.0 / STRETCH;
    let along = DVec3::new(0.0, cos_i, (1.0 - cos_i * cos_i).sqrt());
    let corner = |s: f64, t: f64| (DVec3::new(-s * a, 0.0, d) + (t * a * STRETCH) * along).to_array();
    let corners = [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)];
    let text = format!(
        "[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\nfov = {fov}\n\n[render]\nwidth = {SIZE}\nheight = {SIZE}\n\
         background = [0.0, 0.0, 0.0]\nambient = 1.0\n\n[textures]\nstripes = \"stripes.png\"\n\n\
         [materials.flat]\ntype = \"phong\"\ntexture = \"stripes\"\nka = 1.0\nkd = 0.0\nks = 0.0\n\n\
         {}",
        if mesh {
            "[[meshes]]\nfile = \"quad.obj\"\nmaterial = \"flat\"\n".to_string()
        } else {
            format!("[[polygons]]\nvertices = {corners:?}\nuvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]\nmaterial = \"flat\"\n")
        }
    );
    let obj: String = corners.iter().map(|[x, y, z]| format!("v {x} {y} {z}\n")).collect();
    std::fs::write(dir.join("quad.obj"), obj + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n").unwrap();
    std::fs::write(dir.join("grazing.toml"), text).unwrap();
    gpurt::scene::load_file(&dir.join("grazing.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// Every pixel within `tol` of `expected(x, y)` on the f64 reference and on the GPU.
fn check_grazing(what: &str, scene: &gpurt::scene::Scene, expected: impl Fn(u32, u32) -> f32, tol: f32) {
    let expected: Vec<[f32; 3]> = (0..SIZE * SIZE).map(|i| [expected(i % SIZE, i / SIZE); 3]).collect();
    assert_close(&format!("{what} (f64 reference)"), &common::cpu(scene).image, &expected, tol);
    if let Some(gpu) = common::gpu() {
        assert_close(&format!("{what} (GPU)"), &common::render(gpu, scene).image, &expected, tol);
    }
}

#[test]
fn a_grazing_surface_stays_sharp_across_its_footprint() {
    // Columns one texel wide, one per pixel: an isotropic filter of the long axis (4 texels)
    // averages them to grey; anisotropic filtering keeps the short axis's level and each column.
    let dir = tempfile::tempdir().unwrap();
    for (kind, mesh) in [("polygon", false), ("mesh", true)] {
        let scene = grazing_scene(dir.path(), mesh, |x, _| if x % 2 == 0 { 255 } else { 0 });
        check_grazing(&format!("{kind}: 1-texel columns at 1 / cos i = 4"), &scene, |x, _| f32::from(x % 2 == 0), 0.1);
    }
}

#[test]
fn a_grazing_surface_is_filtered_along_its_footprint() {
    // Rows alternating two white, two black: each pixel's footprint spans one period along the
    // surface, so its mean is 1/2; a lookup at the short axis's level alone would alias to 0 or 1.
    let dir = tempfile::tempdir().unwrap();
    for (kind, mesh) in [("polygon", false), ("mesh", true)] {
        let scene = grazing_scene(dir.path(), mesh, |_, y| if y % 4 < 2 { 255 } else { 0 });
        check_grazing(&format!("{kind}: rows of period 4 at 1 / cos i = 4"), &scene, |_, _| 0.5, 0.1);
    }
}
