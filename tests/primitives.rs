//! Discs, annuli and infinite planes decided by geometry computed here, apart from the renderer:
//! the pixel sets they cover, their textures' orientation, a disc, plane or box ground against the
//! same polygon ground, and bad `[[discs]]` and `[[planes]]` entries.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::scene_text;
use common::views::{check_quadrants, flat_scene, images, pixel_dir, quadrants, H, W};
use glam::DVec3;
use gpurt::scene::Scene;

fn disc_scene(camera: &str, disc: &str, extra: &str) -> Scene {
    flat_scene(camera, "discs", disc, extra)
}

#[test]
fn a_tilted_annulus_covers_the_analytic_pixel_set() {
    let (c, n, r, inner) = (DVec3::new(0.3, -0.2, 1.0), DVec3::new(0.4, 0.3, -1.0).normalize(), 1.2, 0.5);
    let camera = "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 60.0";
    let disc = format!(
        "center = [{}, {}, {}]\nnormal = [0.4, 0.3, -1.0]\nradius = {r}\ninner_radius = {inner}\nmaterial = \"flat\"",
        c.x, c.y, c.z
    );
    let scene = disc_scene(camera, &disc, "");
    let eye = scene.camera.position;
    for (who, image) in images(&scene) {
        let (mut expected, mut unexplained) = (0, 0);
        for y in 0..H {
            for x in 0..W {
                let d = pixel_dir(&scene, x, y);
                let t = (c - eye).dot(n) / d.dot(n);
                let dist = (eye + t * d - c).length();
                let hit = t > 0.0 && dist <= r && dist >= inner;
                expected += usize::from(hit);
                // Within 1e-5 of a rim the two may round either way.
                let margin = (dist - r).abs().min((dist - inner).abs());
                if hit != (image.get(x, y) != [0.0; 3]) && margin > 1e-5 {
                    unexplained += 1;
                }
            }
        }
        assert!(expected > 1000, "{who}: the annulus should fill part of the frame ({expected} px)");
        assert_eq!(unexplained, 0, "{who}: pixels disagree with the analytic annulus away from its rims");
    }
}

#[test]
fn a_disc_texture_stands_upright_and_unmirrored() {
    // Facing the camera, and lying flat seen from above with `up` along +z: in both the image
    // spans the disc upright, its top-left quadrant at the view's top left.
    let dir = tempfile::tempdir().unwrap();
    let texture = quadrants(dir.path());
    let views = [
        ("[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 50.0", "normal = [0.0, 0.0, -1.0]"),
        (
            "[camera]\nposition = [0.0, 3.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = 50.0",
            "normal = [0.0, 1.0, 0.0]",
        ),
    ];
    for (camera, normal) in views {
        let disc = format!("center = [0.0, 0.0, 0.0]\n{normal}\nradius = 1.0\nmaterial = \"tex\"");
        check_quadrants(&disc_scene(camera, &disc, &texture), normal);
    }
}

#[test]
fn a_plane_covers_what_lies_below_its_horizon() {
    // From 1 above the ground plane y = 0: a pixel's ray meets it exactly when it points down.
    let camera = "[camera]\nposition = [0.0, 1.0, 0.0]\nlook_at = [0.0, 0.7, 5.0]\nfov = 60.0";
    let scene = flat_scene(camera, "planes", "point = [3.0, 0.0, -7.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"flat\"", "");
    for (who, image) in images(&scene) {
        let (mut expected, mut unexplained) = (0, 0);
        for y in 0..H {
            for x in 0..W {
                let d = pixel_dir(&scene, x, y);
                expected += usize::from(d.y < 0.0);
                if (d.y < 0.0) != (image.get(x, y) != [0.0; 3]) && d.y.abs() > 1e-5 {
                    unexplained += 1;
                }
            }
        }
        assert!(expected > (W * H / 2) as usize, "{who}: {expected} px below the horizon");
        assert_eq!(unexplained, 0, "{who}: pixels disagree with the analytic horizon");
    }
}

#[test]
fn a_plane_texture_stands_upright_and_unmirrored() {
    // Facing the camera, its planar mapping's period (2 units at uv_scale 0.5) centred in view:
    // the image's bottom-left corner is at `point`, one unit left of and below the centre as seen
    // (the camera's right is -x, so its left is +x).
    let dir = tempfile::tempdir().unwrap();
    let texture = quadrants(dir.path());
    let camera = "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 50.0";
    let plane = "point = [1.0, -1.0, 0.0]\nnormal = [0.0, 0.0, -1.0]\nmaterial = \"tex\"\nuv_scale = 0.5";
    check_quadrants(&flat_scene(camera, "planes", plane, &texture), "plane facing the camera");
}

#[test]
fn disc_plane_and_box_grounds_render_as_the_same_polygon_ground() {
    // The same plane, lit and shadowed alike, as a disc of radius 1e5, an infinite plane, the top
    // of a 2e5-wide box (its frame starts under the camera, so its top keeps the camera's
    // precision) and a polygon square: where both cover the view, the pictures agree.
    let camera = "[camera]\nposition = [0.0, 0.05, -3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 50.0";
    let rest = "[[lights]]\nposition = [-2.0, 4.0, -3.0]\n[materials.ball]\ntype = \"phong\"\ncolor = [0.9, 0.2, 0.1]\n\
                [[spheres]]\ncenter = [0.0, 0.3, 0.0]\nradius = 0.3\nmaterial = \"ball\"\n";
    let base = |ground: &str| {
        scene_text(&format!(
            "{camera}\n[render]\nwidth = {W}\nheight = {H}\n[materials.ground]\ntype = \"phong\"\ncolor = [0.6, 0.7, 0.6]\n{rest}{ground}"
        ))
    };
    let disc = base("[[discs]]\ncenter = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nradius = 100000.0\nmaterial = \"ground\"\n");
    let square = base(
        "[[polygons]]\nvertices = [[70000, 0, -70000], [-70000, 0, -70000], [-70000, 0, 70000], [70000, 0, 70000]]\nmaterial = \"ground\"\n",
    );
    let plane = base("[[planes]]\npoint = [5.0, 0.0, 3.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"ground\"\n");
    let solid = base("[[boxes]]\nmin = [-100000.0, -30.0, -100000.0]\nmax = [100000.0, 0.0, 100000.0]\nmaterial = \"ground\"\n");
    for ground in [disc, plane, solid] {
        for ((who, a), (_, b)) in images(&ground).into_iter().zip(images(&square)) {
            let c = gpurt::compare::compare(&a, &b).unwrap();
            assert!(c.over_2 == 0.0 && c.max <= 1, "{who}: {}", c.to_json());
        }
    }
}

#[test]
fn normals_of_any_length_but_zero_are_directions() {
    // A normal of 1e200 overflowed the length to a zero "unit" normal, accepted; 1e-200 was refused.
    for n in ["1e200", "1e-200"] {
        let text = format!(
            "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[materials.m]\ntype = \"phong\"\n\
             [[discs]]\ncenter = [0.0, 0.0, 0.0]\nnormal = [0.0, {n}, 0.0]\nradius = 1.0\nmaterial = \"m\"\n\
             [[planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, {n}, 0.0]\nmaterial = \"m\"\n"
        );
        let scene = scene_text(&text);
        assert_eq!((scene.discs[0].normal, scene.planes[0].normal), (DVec3::Y, DVec3::Y), "{n}");
    }
}

#[test]
fn planes_are_limited_to_a_few() {
    let plane = "[[planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"m\"\n";
    let text = format!(
        "[camera]\nposition = [0.0, 1.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[materials.m]\ntype = \"phong\"\n{}",
        plane.repeat(65)
    );
    let e = gpurt::scene::parse(&text, "p.toml", &gpurt::scene::Assets::Dir(common::repo().join("scenes"))).unwrap_err();
    assert!(e.to_string().contains("at most 64 `[[planes]]`"), "{e}");
}

#[test]
fn bad_discs_and_planes_are_refused_naming_the_field() {
    let camera = "[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[materials.m]\ntype = \"phong\"\n";
    let cases = [
        ("normal = [0.0, 0.0, 0.0]\nradius = 1.0", "`discs[0].normal` must not be zero"),
        ("normal = [0.0, 0.0, 1.0]\nradius = -1.0", "`discs[0].radius` must be at least"),
        ("normal = [0.0, 0.0, 1.0]\nradius = 1.0\ninner_radius = 1.0", "`discs[0].inner_radius` must be 0 or in [1e-15, radius"),
        ("normal = [0.0, 0.0, 1.0]\nradius = 1.0\nuv_scale = 0.0", "`discs[0].uv_scale` must be positive"),
        ("normal = [0.0, 0.0, 1.0]\nradius = 1.0\nrotate = [0.0, 1.0, 0.0]", "unknown field `rotate`"),
        // Its square would be 0 in f32: the GPU would lose it where --cpu draws it.
        ("normal = [0.0, 0.0, 1.0]\nradius = 1e-20", "`discs[0].radius` must be at least 1e-15"),
    ];
    let planes = [
        ("point = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 0.0]", "`planes[0].normal` must not be zero"),
        ("point = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nuv_scale = -1.0", "`planes[0].uv_scale` must be positive"),
        ("point = [0.0, 1e30, 0.0]\nnormal = [0.0, 1.0, 0.0]", "`planes[0].point` is out of range"),
        ("normal = [0.0, 1.0, 0.0]", "missing field `point`"),
    ];
    let discs = cases.map(|(b, n)| ("discs", format!("center = [0.0, 0.0, 0.0]\n{b}"), n));
    for (kind, body, needle) in discs.into_iter().chain(planes.map(|(b, n)| ("planes", b.to_string(), n))) {
        let text = format!("{camera}[[{kind}]]\n{body}\nmaterial = \"m\"\n");
        let e = gpurt::scene::parse(&text, "d.toml", &gpurt::scene::Assets::Dir(common::repo().join("scenes"))).unwrap_err();
        assert!(e.to_string().contains(needle) && e.line > 0, "{body}: {e}");
    }
}
