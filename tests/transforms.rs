//! Mirroring transforms decided by geometry: a mesh scaled by (1, 1, −1) must render as the mirror
//! image of the unmirrored mesh seen by the mirrored camera, glass included (a mirrored winding
//! must not turn the mesh inside out).
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use gpurt::image_io::Image;

/// The scene with the torus and icosphere placed by `mesh_z` (the z scale sign) and everything
/// else mirrored in z when `world_z` is -1.
fn scene(mesh_z: f64, world_z: f64) -> String {
    let z = world_z;
    // Mirroring the world in z conjugates each rotation: about x and y the angles change sign.
    let (ax, ay) = if world_z < 0.0 { (-60.0, -25.0) } else { (60.0, 25.0) };
    format!(
        "[camera]\nposition = [0.7, 2.0, {}]\nlook_at = [0.0, 0.6, {}]\nfov = 45.0\n\n\
         [render]\nwidth = 120\nheight = 90\nbackground = [0.2, 0.25, 0.35]\n\n\
         [[lights]]\nposition = [-3.0, 6.0, {}]\n\n\
         [materials.glass]\ntype = \"glass\"\nior = 1.5\n\n\
         [materials.red]\ntype = \"phong\"\ncolor = [0.8, 0.2, 0.1]\n\n\
         [materials.floor]\ntype = \"phong\"\ncolor = [0.6, 0.7, 0.6]\n\n\
         [[polygons]]\nvertices = [[-8.0, 0.0, -8.0], [8.0, 0.0, -8.0], [8.0, 0.0, 8.0], [-8.0, 0.0, 8.0]]\nmaterial = \"floor\"\n\n\
         [[meshes]]\nfile = \"models/torus.obj\"\nmaterial = \"glass\"\ntranslate = [0.9, 0.7, {}]\nrotate = [{ax}, {ay}, 10.0]\nscale = [0.7, 0.7, {}]\n\n\
         [[meshes]]\nfile = \"models/icosphere.obj\"\nmaterial = \"glass\"\ntranslate = [-1.2, 0.8, {}]\nrotate = [{ax}, {ay}, 10.0]\nscale = [0.8, 0.8, {}]\n\n\
         [[spheres]]\ncenter = [-0.2, 0.4, {}]\nradius = 0.4\nmaterial = \"red\"\n",
        -6.0 * z,
        0.0,
        -4.0 * z,
        0.8 * z,
        0.7 * mesh_z,
        -0.3 * z,
        0.8 * mesh_z,
        2.0 * z,
    )
}

fn flipped(image: &Image) -> Image {
    let mut out = image.clone();
    for y in 0..image.height {
        for x in 0..image.width {
            out.pixels[(y * image.width + x) as usize] = image.get(image.width - 1 - x, y);
        }
    }
    out
}

#[test]
fn a_mirrored_mesh_renders_as_the_mirror_image() {
    let mirrored = common::scene_text(&scene(-1.0, 1.0));
    let reference = common::scene_text(&scene(1.0, -1.0));
    let mut pairs = vec![("cpu", common::cpu(&mirrored).image, common::cpu(&reference).image)];
    if let Some(ctx) = common::gpu() {
        pairs.push(("gpu", common::render(ctx, &mirrored).image, common::render(ctx, &reference).image));
    }
    for (who, a, b) in pairs {
        let c = gpurt::compare::compare(&flipped(&b), &a).unwrap();
        // Within 1/255 on 99.9% of pixels: the two differ only in f32 rounding (the triangles are
        // listed the other way round), never in which side of the glass is inside.
        assert!(c.p999 <= 1, "{who}: the mirrored mesh is not the mirror image: {}", c.to_json());
    }
}
