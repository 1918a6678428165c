//! Boxes and cylinders decided by geometry computed here, apart from the renderer: the pixel sets
//! a turned, scaled box and tilted cylinders (capped and open) cover, their textures' orientation
//! and bad `[[boxes]]` and `[[cylinders]]` entries (a box ground: tests/primitives.rs).
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::views::{check_quadrants, flat_scene, images, pixel_dir, quadrants, H, W};
use glam::{DMat3, DVec2, DVec3};
use gpurt::scene::Scene;

/// The least of a convex function on [0, t_max] (ternary search): a convex solid's signed
/// distance along a ray, whose least value is below zero exactly where the ray meets the solid.
fn least(f: impl Fn(f64) -> f64, t_max: f64) -> f64 {
    let (mut a, mut b) = (0.0, t_max);
    for _ in 0..200 {
        let (m1, m2) = (a + (b - a) / 3.0, b - (b - a) / 3.0);
        if f(m1) < f(m2) {
            b = m2;
        } else {
            a = m1;
        }
    }
    f(0.5 * (a + b))
}

/// Compares each image with `expected(pixel) -> (hit, margin)`: where the margin (how far the
/// pixel's ray is from the silhouette, in world units) is over 1e-5 they must agree.
fn check_coverage(scene: &Scene, what: &str, expected: impl Fn(DVec3) -> (bool, f64)) {
    for (who, image) in images(scene) {
        let (mut n_hit, mut unexplained) = (0, 0);
        for y in 0..H {
            for x in 0..W {
                let (hit, margin) = expected(pixel_dir(scene, x, y));
                n_hit += usize::from(hit);
                if hit != (image.get(x, y) != [0.0; 3]) && margin > 1e-5 {
                    unexplained += 1;
                }
            }
        }
        assert!(n_hit > 400, "{who}, {what}: the solid should fill part of the frame ({n_hit} px)");
        assert_eq!(unexplained, 0, "{who}, {what}: pixels disagree with the analytic silhouette away from it");
    }
}

/// Rotation by `deg` about x, then y, then z, written out from the documented convention.
fn rotation(deg: DVec3) -> DMat3 {
    let r = deg * (std::f64::consts::PI / 180.0);
    let (sx, cx) = r.x.sin_cos();
    let (sy, cy) = r.y.sin_cos();
    let (sz, cz) = r.z.sin_cos();
    let rx = DMat3::from_cols(DVec3::X, DVec3::new(0.0, cx, sx), DVec3::new(0.0, -sx, cx));
    let ry = DMat3::from_cols(DVec3::new(cy, 0.0, -sy), DVec3::Y, DVec3::new(sy, 0.0, cy));
    let rz = DMat3::from_cols(DVec3::new(cz, sz, 0.0), DVec3::new(-sz, cz, 0.0), DVec3::Z);
    rz * ry * rx
}

#[test]
fn a_turned_scaled_box_covers_the_analytic_pixel_set() {
    let camera = "[camera]\nposition = [0.3, 1.5, -4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 60.0";
    let (min, max) = (DVec3::new(-0.5, -0.4, -0.3), DVec3::new(0.7, 0.5, 0.4));
    let (scale, rotate, translate) = (DVec3::new(1.5, -1.0, 2.0), DVec3::new(20.0, 35.0, -10.0), DVec3::new(0.2, -0.1, 0.3));
    let entry = format!(
        "min = {:?}\nmax = {:?}\nscale = {:?}\nrotate = {:?}\ntranslate = {:?}\nmaterial = \"flat\"",
        min.to_array(),
        max.to_array(),
        scale.to_array(),
        rotate.to_array(),
        translate.to_array()
    );
    let scene = flat_scene(camera, "boxes", &entry, "");
    // Signed distance to the box, measured in its scaled (not yet turned) frame.
    let (a, b) = (min * scale, max * scale);
    let (centre, half) = ((a + b) * 0.5, (a - b).abs() * 0.5);
    let to_box = rotation(rotate).transpose();
    let sdf = |p: DVec3| {
        let d = (to_box * (p - translate) - centre).abs() - half;
        d.max(DVec3::ZERO).length() + d.max_element().min(0.0)
    };
    let eye = scene.camera.position;
    check_coverage(&scene, "box", |dir| {
        let m = least(|t| sdf(eye + t * dir), 20.0);
        (m <= 0.0, m.abs())
    });
}

#[test]
fn tilted_cylinders_capped_and_open_cover_the_analytic_pixel_sets() {
    let camera = "[camera]\nposition = [0.0, 1.0, -4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 60.0";
    let (base, cap, r) = (DVec3::new(-0.6, -0.9, 0.2), DVec3::new(0.7, 1.0, -0.4), 0.45);
    let (k, len) = ((cap - base).normalize(), (cap - base).length());
    for open in [false, true] {
        let entry =
            format!("base = {:?}\ncap = {:?}\nradius = {r}\nopen = {open}\nmaterial = \"flat\"", base.to_array(), cap.to_array());
        let scene = flat_scene(camera, "cylinders", &entry, "");
        let eye = scene.camera.position;
        if !open {
            let sdf = |p: DVec3| {
                let pa = p - base;
                let axial = pa.dot(k);
                let d = DVec2::new((pa - k * axial).length() - r, (axial - 0.5 * len).abs() - 0.5 * len);
                d.max(DVec2::ZERO).length() + d.max_element().min(0.0)
            };
            check_coverage(&scene, "capped", |dir| {
                let m = least(|t| sdf(eye + t * dir), 20.0);
                (m <= 0.0, m.abs())
            });
            continue;
        }
        // The tube alone: the textbook quadratic, each root's height between the ends.
        check_coverage(&scene, "open", |dir| {
            let f = eye - base;
            let (fp, dp) = (f - k * f.dot(k), dir - k * dir.dot(k));
            let (qa, qb, qc) = (dp.dot(dp), 2.0 * fp.dot(dp), fp.dot(fp) - r * r);
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return (false, disc.abs());
            }
            let roots = [(-qb - disc.sqrt()) / (2.0 * qa), (-qb + disc.sqrt()) / (2.0 * qa)];
            let heights = roots.map(|t| (f + t * dir).dot(k));
            let hit = roots.iter().zip(heights).any(|(t, h)| *t > 0.0 && (0.0..=len).contains(&h));
            let margin = heights.iter().map(|h| h.abs().min((h - len).abs())).fold(disc.sqrt() / qa, f64::min);
            (hit, margin)
        });
    }
}

const FRONT: &str = "[camera]\nposition = [0.0, 0.0, -4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 50.0";
const ABOVE: &str = "[camera]\nposition = [0.0, 4.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = 50.0";

#[test]
fn box_faces_read_upright_and_unmirrored_from_outside() {
    // The face towards the camera, the same box turned a quarter about y (another face, by the
    // same rule), and the top seen from above with `up` along +z: each spans its face upright.
    let dir = tempfile::tempdir().unwrap();
    let texture = quadrants(dir.path());
    let cube = "center = [0.0, 0.0, 0.0]\nsize = [2.0, 2.0, 2.0]\nmaterial = \"tex\"";
    let views = [
        (FRONT, cube.to_string(), "the front face"),
        (FRONT, format!("{cube}\nrotate = [0.0, 90.0, 0.0]"), "a side face turned to the front"),
        (FRONT, format!("{cube}\nrotate = [0.0, -90.0, 0.0]\nscale = [1.0, 1.0, -1.0]"), "a mirrored box's side face"),
        (ABOVE, cube.to_string(), "the top face"),
    ];
    for (camera, entry, what) in views {
        check_quadrants(&flat_scene(camera, "boxes", &entry, &texture), what);
    }
}

#[test]
fn a_cylinder_texture_faces_the_camera_and_its_caps_read_as_discs() {
    // Standing: the image's centre column on the side towards −z, upright; its top cap from
    // above, like a disc facing up.
    let dir = tempfile::tempdir().unwrap();
    let texture = quadrants(dir.path());
    let standing = "base = [0.0, -1.0, 0.0]\ncap = [0.0, 1.0, 0.0]\nradius = 1.0\nmaterial = \"tex\"";
    check_quadrants(&flat_scene(FRONT, "cylinders", standing, &texture), "the tube");
    check_quadrants(&flat_scene(ABOVE, "cylinders", standing, &texture), "the top cap");
}

#[test]
fn bad_boxes_and_cylinders_are_refused_naming_the_field() {
    let camera = "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[materials.m]\ntype = \"phong\"\n";
    let boxes = [
        ("min = [0.0, 0.0, 0.0]", "`boxes[0]` needs `min` and `max`, or `center` and `size`"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\ncenter = [0, 0, 0]\nsize = [1, 1, 1]", "one pair, not both"),
        ("min = [0, 0, 0]\nmax = [1, 0, 1]", "`boxes[0].max` must exceed `boxes[0].min` in x, y and z"),
        ("center = [0, 0, 0]\nsize = [1, -1, 1]", "`boxes[0].size` must be positive"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\nscale = 0.0", "`boxes[0].scale` must be non-zero"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\nscale = 1e-16", "every side must be at least 1e-15"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\ntranslate = [1e30, 0, 0]", "`boxes[0].translate` must be finite and within"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\nuv_scale = 0.0", "`boxes[0].uv_scale` must be positive"),
        ("min = [0, 0, 0]\nmax = [1, 1, 1]\nradius = 1.0", "unknown field `radius`"),
    ];
    let cylinders = [
        ("base = [0, 0, 0]\ncap = [0, 0, 0]\nradius = 1.0", "`cylinders[0].cap` must be at least 1e-15 from `base`"),
        ("base = [0, 0, 0]\ncap = [0, 1, 0]\nradius = -1.0", "`cylinders[0].radius` must be at least 1e-15"),
        ("base = [0, 0, 0]\ncap = [0, 1, 0]\nradius = 1e-20", "`cylinders[0].radius` must be at least 1e-15"),
        ("base = [0, 0, 0]\ncap = [0, 1e30, 0]\nradius = 1.0", "`cylinders[0].cap` is out of range"),
        ("base = [0, 0, 0]\nradius = 1.0", "missing field `cap`"),
        ("base = [0, 0, 0]\ncap = [0, 1, 0]\nradius = 1.0\ncapped = true", "unknown field `capped`"),
    ];
    let cases = boxes.map(|(b, n)| ("boxes", b, n)).into_iter().chain(cylinders.map(|(b, n)| ("cylinders", b, n)));
    for (kind, body, needle) in cases {
        let text = format!("{camera}[[{kind}]]\n{body}\nmaterial = \"m\"\n");
        let e = gpurt::scene::parse(&text, "s.toml", &gpurt::scene::Assets::Dir(common::repo().join("scenes"))).unwrap_err();
        assert!(e.to_string().contains(needle) && e.line > 0, "{body}: {e}");
    }
}
