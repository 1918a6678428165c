//! Texture orientation decided by geometry, not by the f64 twin: a texture of four coloured
//! quadrants on spheres (unrotated and rotated), polygons in both windings, explicit polygon uvs and
//! an OBJ quad with standard `vt` and an MTL `map_Kd`. For each, known surface points are placed
//! from the documented convention alone and projected through the documented camera; the pixel
//! there must show the quadrant's colour, on the GPU and on the CPU reference.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use glam::{DMat3, DVec2, DVec3};
use gpurt::image_io::Image;
use std::path::Path;

const RED: [f32; 3] = [1.0, 0.0, 0.0];
const GREEN: [f32; 3] = [0.0, 1.0, 0.0];
const BLUE: [f32; 3] = [0.0, 0.0, 1.0];
const YELLOW: [f32; 3] = [1.0, 1.0, 0.0];

/// The colour the convention puts at `uv`: (0, 0) is the image's bottom-left corner, v grows
/// upwards; the image's top-left quadrant is red, top-right green, bottom-left blue, bottom-right
/// yellow. None near a quadrant border, where bilinear filtering blends.
fn quadrant(uv: DVec2) -> Option<[f32; 3]> {
    let f = uv - uv.floor();
    let near = |x: f64| [0.0, 0.5, 1.0].iter().any(|b| (x - b).abs() < 0.07);
    if near(f.x) || near(f.y) {
        return None;
    }
    Some(match (f.x < 0.5, f.y >= 0.5) {
        (true, true) => RED,
        (false, true) => GREEN,
        (true, false) => BLUE,
        (false, false) => YELLOW,
    })
}

/// Writes the 64×64 quadrant texture (rows from the top, as PNG stores them).
fn write_texture(dir: &Path) {
    let img = image::RgbImage::from_fn(64, 64, |x, y| {
        let c = match (x < 32, y < 32) {
            (true, true) => RED,
            (false, true) => GREEN,
            (true, false) => BLUE,
            (false, false) => YELLOW,
        };
        image::Rgb(c.map(|v| (v * 255.0) as u8))
    });
    img.save(dir.join("quad.png")).unwrap();
}

struct View {
    eye: DVec3,
    look_at: DVec3,
    fov: f64,
    size: u32,
}

impl View {
    fn camera_toml(&self) -> String {
        format!(
            "[camera]\nposition = {:?}\nlook_at = {:?}\nfov = {}\n\n[render]\nwidth = {}\nheight = {}\nbackground = [0.0, 0.0, 0.0]\nambient = 1.0\n",
            self.eye.to_array(),
            self.look_at.to_array(),
            self.fov,
            self.size,
            self.size
        )
    }

    /// The pixel whose centre ray passes nearest `p`, from the camera of docs/scene-format.md: right =
    /// normalize(forward × up), the vertical field of view spanning the image height.
    fn pixel(&self, p: DVec3) -> (u32, u32) {
        let forward = (self.look_at - self.eye).normalize();
        let right = forward.cross(DVec3::Y).normalize();
        let up = right.cross(forward);
        let d = p - self.eye;
        let tan_half = (self.fov.to_radians() / 2.0).tan();
        let sx = d.dot(right) / d.dot(forward) / tan_half;
        let sy = d.dot(up) / d.dot(forward) / tan_half;
        let n = self.size as f64;
        (((sx + 1.0) / 2.0 * n) as u32, ((1.0 - sy) / 2.0 * n) as u32)
    }
}

/// A point of the surface with its texture coordinates and outward normal.
struct Sample {
    uv: DVec2,
    p: DVec3,
    n: DVec3,
}

/// Checks every sample that faces the camera squarely and lies off the quadrant borders; returns
/// how many were checked.
fn check(label: &str, image: &Image, view: &View, samples: &[Sample]) -> usize {
    let mut checked = 0;
    for s in samples {
        let Some(want) = quadrant(s.uv) else { continue };
        if s.n.dot((view.eye - s.p).normalize()) < 0.25 {
            continue;
        }
        let (x, y) = view.pixel(s.p);
        let got = image.get(x, y);
        let close = got.iter().zip(want).all(|(g, w)| (g - w).abs() < 0.02);
        assert!(close, "{label}: uv {:?} at pixel ({x}, {y}) shows {got:?}, the convention puts {want:?} there", s.uv);
        checked += 1;
    }
    checked
}

/// Renders the scene file on the GPU (where one is expected) and with the CPU reference.
fn renders(path: &Path) -> Vec<(&'static str, Image)> {
    let scene = gpurt::scene::load_file(path).unwrap_or_else(|e| panic!("{e}"));
    let mut out = vec![("cpu", common::cpu(&scene).image)];
    if let Some(ctx) = common::gpu() {
        out.push(("gpu", common::render(ctx, &scene).image));
    }
    out
}

/// Texture coordinates every 1/20, borders included (`quadrant` skips those).
fn uv_grid() -> Vec<DVec2> {
    let steps: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
    steps.iter().flat_map(|&u| steps.iter().map(move |&v| DVec2::new(u, v))).collect()
}

/// Rotation by degrees about x, then y, then z, written out from the definition in docs/scene-format.md.
fn rotation(deg: [f64; 3]) -> DMat3 {
    let [x, y, z] = deg.map(f64::to_radians);
    let rx = DMat3::from_cols(DVec3::X, DVec3::new(0.0, x.cos(), x.sin()), DVec3::new(0.0, -x.sin(), x.cos()));
    let ry = DMat3::from_cols(DVec3::new(y.cos(), 0.0, -y.sin()), DVec3::Y, DVec3::new(y.sin(), 0.0, y.cos()));
    let rz = DMat3::from_cols(DVec3::new(z.cos(), z.sin(), 0.0), DVec3::new(-z.sin(), z.cos(), 0.0), DVec3::Z);
    rz * ry * rx
}

#[test]
fn sphere_textures_read_unmirrored_from_outside() {
    let dir = tempfile::tempdir().unwrap();
    write_texture(dir.path());
    let view = View { eye: DVec3::new(0.0, 0.0, -5.0), look_at: DVec3::ZERO, fov: 40.0, size: 96 };
    for rotate in [[0.0, 0.0, 0.0], [0.0, 90.0, 0.0], [0.0, -120.0, 0.0], [25.0, 40.0, -10.0]] {
        let text = format!(
            "{}\n[textures]\nquad = \"quad.png\"\n\n[materials.tex]\ntype = \"phong\"\ntexture = \"quad\"\nkd = 0.0\nks = 0.0\n\n\
             [[spheres]]\ncenter = [0.0, 0.0, 0.0]\nradius = 1.5\nmaterial = \"tex\"\nrotate = {rotate:?}\n",
            view.camera_toml()
        );
        let path = dir.path().join("sphere.toml");
        std::fs::write(&path, text).unwrap();
        // u = 0.5 + atan2(−d.x, −d.z)/2π, v = 0.5 + asin(d.y)/π in the sphere's frame, turned by `rotate`.
        let samples: Vec<Sample> = uv_grid()
            .into_iter()
            .map(|uv| {
                let (phi, lat) = (2.0 * std::f64::consts::PI * (uv.x - 0.5), std::f64::consts::PI * (uv.y - 0.5));
                let d = rotation(rotate) * DVec3::new(-phi.sin() * lat.cos(), lat.sin(), -phi.cos() * lat.cos());
                Sample { uv, p: 1.5 * d, n: d }
            })
            .collect();
        for (label, image) in renders(&path) {
            let n = check(&format!("sphere rotate {rotate:?} ({label})"), &image, &view, &samples);
            assert!(n >= 12, "rotate {rotate:?} ({label}): only {n} samples checked");
        }
    }
}

/// A quad in the z = 0 plane, seen along ±z: its corners in the order given, and where the
/// convention puts each uv.
fn quad_case(dir: &Path, name: &str, view: &View, polygon: &str, uv_to_point: &dyn Fn(DVec2) -> DVec3, normal: DVec3) {
    let text = format!(
        "{}\n[textures]\nquad = \"quad.png\"\n\n[materials.tex]\ntype = \"phong\"\ntexture = \"quad\"\nkd = 0.0\nks = 0.0\n\n{polygon}",
        view.camera_toml()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let samples: Vec<Sample> = uv_grid().into_iter().map(|uv| Sample { uv, p: uv_to_point(uv), n: normal }).collect();
    for (label, image) in renders(&path) {
        let n = check(&format!("{name} ({label})"), &image, view, &samples);
        assert!(n >= 100, "{name}: only {n} samples checked");
    }
}

#[test]
fn polygon_and_obj_textures_stand_upright() {
    let dir = tempfile::tempdir().unwrap();
    write_texture(dir.path());
    let toml_vertices = |v: &[DVec3]| format!("{:?}", v.iter().map(|p| p.to_array()).collect::<Vec<_>>());

    // Seen from -z the image's right is -x. Listed counter-clockwise from the bottom-left corner
    // (the winding normal faces the camera): u along the first edge, v along n × u, uv_scale 0.5
    // so the 2-unit quad holds the texture once.
    let from_minus_z = View { eye: DVec3::new(0.0, 0.0, -5.0), look_at: DVec3::ZERO, fov: 40.0, size: 96 };
    let ccw_minus_z =
        [DVec3::new(1.0, -1.0, 0.0), DVec3::new(-1.0, -1.0, 0.0), DVec3::new(-1.0, 1.0, 0.0), DVec3::new(1.0, 1.0, 0.0)];
    let planar = |v: [DVec3; 4]| {
        move |uv: DVec2| {
            let u_axis = (v[1] - v[0]).normalize();
            let n = (v[1] - v[0]).cross(v[2] - v[1]).normalize();
            v[0] + 2.0 * uv.x * u_axis + 2.0 * uv.y * n.cross(u_axis)
        }
    };
    quad_case(
        dir.path(),
        "polygon_ccw_about_minus_z",
        &from_minus_z,
        &format!("[[polygons]]\nvertices = {}\nmaterial = \"tex\"\nuv_scale = 0.5\n", toml_vertices(&ccw_minus_z)),
        &planar(ccw_minus_z),
        DVec3::NEG_Z,
    );

    // The other winding, seen from the side its normal faces (+z, where the image's right is +x).
    let from_plus_z = View { eye: DVec3::new(0.0, 0.0, 5.0), look_at: DVec3::ZERO, fov: 40.0, size: 96 };
    let ccw_plus_z =
        [DVec3::new(-1.0, -1.0, 0.0), DVec3::new(1.0, -1.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(-1.0, 1.0, 0.0)];
    quad_case(
        dir.path(),
        "polygon_ccw_about_plus_z",
        &from_plus_z,
        &format!("[[polygons]]\nvertices = {}\nmaterial = \"tex\"\nuv_scale = 0.5\n", toml_vertices(&ccw_plus_z)),
        &planar(ccw_plus_z),
        DVec3::Z,
    );

    // Explicit uvs, listed from the top-right corner: the uvs decide, not the vertex order.
    let [bl, br, tr, tl] = ccw_minus_z;
    quad_case(
        dir.path(),
        "polygon_explicit_uvs",
        &from_minus_z,
        &format!(
            "[[polygons]]\nvertices = {}\nuvs = [[1.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]\nmaterial = \"tex\"\n",
            toml_vertices(&[tr, tl, bl, br])
        ),
        &|uv: DVec2| bl + uv.x * (br - bl) + uv.y * (tl - bl),
        DVec3::NEG_Z,
    );

    // An OBJ quad as a DCC tool writes it: vt (0, 0) at the bottom-left corner, its MTL's map_Kd.
    std::fs::write(dir.path().join("quad.mtl"), "newmtl tex\nKd 1 1 1\nKs 0 0 0\nmap_Kd quad.png\n").unwrap();
    let obj = format!(
        "mtllib quad.mtl\n{}vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl tex\nf 1/1 2/2 3/3 4/4\n",
        ccw_minus_z.iter().map(|v| format!("v {} {} {}\n", v.x, v.y, v.z)).collect::<String>()
    );
    std::fs::write(dir.path().join("quad.obj"), obj).unwrap();
    let text = format!("{}\n[[meshes]]\nfile = \"quad.obj\"\n", from_minus_z.camera_toml());
    let path = dir.path().join("obj.toml");
    std::fs::write(&path, text).unwrap();
    let samples: Vec<Sample> =
        uv_grid().into_iter().map(|uv| Sample { uv, p: bl + uv.x * (br - bl) + uv.y * (tl - bl), n: DVec3::NEG_Z }).collect();
    for (label, image) in renders(&path) {
        // MTL materials keep ka 1 and kd 0.8 with no lights: only the ambient term, C × 1.
        let n = check(&format!("obj quad ({label})"), &image, &from_minus_z, &samples);
        assert!(n >= 100, "obj: only {n} samples checked");
    }
}
