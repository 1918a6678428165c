//! Diagnostic buffers as decision buffers: the GPU's hit ids and shadow shares equal the f64
//! reference's except on silhouettes and shadow edges, and asking for them changes no pixel.

mod common;

use common::{gpu, scene_file};

fn gpu_with_aov(scene: &gpurt::scene::Scene) -> (gpurt::image_io::Image, Vec<[f32; 4]>) {
    let opts = gpurt::RenderOptions { aov: true, ..Default::default() };
    let out = common::render_with(gpu().expect("checked by the caller"), scene, &opts);
    (out.image, out.aov.expect("the AOV variant returns its buffers"))
}

/// Pixels where `a` and `b` disagree in `channel`, leaving out those where the reference's value
/// changes between 4-neighbours (an edge of that channel).
fn off_edge_mismatches(a: &[[f32; 4]], b: &[[f32; 4]], w: usize, h: usize, channel: usize) -> usize {
    let mut n = 0;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let v = b[i][channel];
            let edge = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)].iter().any(|(dx, dy)| {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h && b[ny as usize * w + nx as usize][channel] != v
            });
            if !edge && (a[i][channel] - v).abs() > 1e-6 {
                n += 1;
            }
        }
    }
    n
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn hit_ids_and_shadows_match_the_reference_off_edges() {
    if gpu().is_none() {
        return;
    }
    for name in ["showcase.toml", "meshes.toml", "polygons.toml"] {
        let mut scene = scene_file(name);
        scene.render.width = 160;
        scene.render.height = 120;
        let (image, g) = gpu_with_aov(&scene);
        let c = common::cpu_with(&scene, &gpurt::RenderOptions { aov: true, ..Default::default() }, gpurt::cpu::Offsets::Gpu)
            .aov
            .expect("asked for");
        let (w, h) = (160, 120);
        assert_eq!(off_edge_mismatches(&g, &c, w, h, 0), 0, "{name}: hit ids differ away from silhouettes");
        assert_eq!(off_edge_mismatches(&g, &c, w, h, 1), 0, "{name}: shadow shares differ away from shadow edges");
        let depth_differ = g.iter().zip(&c).filter(|(p, q)| p[2] != q[2]).count();
        assert!(depth_differ <= w * h / 100, "{name}: {depth_differ} pixels reach a different depth");
        assert!(g.iter().all(|a| a[2] <= scene.render.max_depth as f32 && a[3] >= 0.0));
        // Asking for diagnostics changes no pixel of the image.
        let plain = common::render(gpu().expect("checked"), &scene).image;
        assert_eq!(plain, image, "{name}: the AOV variant changed the image");
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn cut_weight_bounds_the_truncation() {
    if gpu().is_none() {
        return;
    }
    let mut scene = scene_file("hard/hall_of_mirrors.toml");
    scene.render.max_depth = 2;
    let (capped, aov) = gpu_with_aov(&scene);
    scene.render.max_depth = gpurt::scene::MAX_DEPTH;
    let (deep, _) = gpu_with_aov(&scene);
    // A cut ray returns the background instead of what it would have brought back; radiance in
    // this scene stays below 2, so each pixel moves by at most 2 × its cut weight.
    for ((p, q), a) in capped.pixels.iter().zip(&deep.pixels).zip(&aov) {
        for ch in 0..3 {
            assert!((p[ch] - q[ch]).abs() <= 2.0 * a[3] + 1e-5, "moved {} with cut weight {}", (p[ch] - q[ch]).abs(), a[3]);
        }
    }
    assert!(aov.iter().any(|a| a[3] > 0.1), "the depth cap must cut something");
}
