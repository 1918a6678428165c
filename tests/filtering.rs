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

/// A texture of `n × n` pseudo-random texels, written as an 8-bit PNG; returns its linear texels
/// (rows from the top) as the renderer decodes them.
fn write_texture(dir: &Path, n: u32) -> Vec<[f32; 3]> {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 56) as u8
    };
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
