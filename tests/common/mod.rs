//! Shared helpers for the GPU tests: one renderer (device and pipeline cache) per test binary, renders, golden-image checks.
#![allow(dead_code, clippy::unwrap_used)]

pub mod gltf_writer;
pub mod views;

use gpurt::cpu::Offsets;
use gpurt::image_io::Image;
use gpurt::scene::Scene;
use gpurt::shader::ShaderSource;
use gpurt::{RenderOptions, RenderOutput, Renderer};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The test GPU renderer, or None where the tests were built with `GPURT_NO_GPU=1` (no GPU
/// expected; CI never sets it): there the tests that need one are ignored, with that reason, and
/// those that also check the f64 reference skip their GPU part.
pub fn gpu() -> Option<&'static Renderer> {
    static GPU: OnceLock<Option<Renderer>> = OnceLock::new();
    GPU.get_or_init(|| {
        if cfg!(gpurt_no_gpu) {
            return None;
        }
        let renderer = Renderer::gpu(ShaderSource::Embedded);
        match renderer.open() {
            Ok(_) => Some(renderer),
            Err(e) => panic!("no GPU for the GPU tests ({e}); set GPURT_NO_GPU=1 only where no GPU is expected"),
        }
    })
    .as_ref()
}

/// Renders with the f64 CPU reference (the GPU's offsets: its twin).
pub fn cpu(scene: &Scene) -> RenderOutput {
    cpu_with(scene, &RenderOptions::default(), Offsets::Gpu)
}

pub fn cpu_with(scene: &Scene, opts: &RenderOptions, offsets: Offsets) -> RenderOutput {
    Renderer::cpu(offsets).render(scene, opts, &mut |_, _| {}).unwrap_or_else(|e| panic!("{e}"))
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The stems of the scene files in `dir` (relative to the repository), sorted.
pub fn scene_names(dir: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(repo().join(dir))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

pub fn scene_file(name: &str) -> Scene {
    gpurt::scene::load_file(&repo().join("scenes").join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Parses scene text whose textures resolve against scenes/.
pub fn scene_text(text: &str) -> Scene {
    gpurt::scene::parse(text, "test.toml", &gpurt::scene::Assets::Dir(repo().join("scenes"))).unwrap_or_else(|e| panic!("{e}"))
}

/// Renders and checks the status buffer: no NaN pixel and no stack overflow, ever.
pub fn render(renderer: &Renderer, scene: &Scene) -> RenderOutput {
    render_with(renderer, scene, &RenderOptions::default())
}

pub fn render_with(renderer: &Renderer, scene: &Scene, opts: &RenderOptions) -> RenderOutput {
    let out = renderer.render(scene, opts, &mut |_, _| {}).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(out.stats.n_nan, 0, "non-finite pixels");
    assert_eq!(out.stats.n_stack_overflow, 0, "stack overflows");
    assert_eq!(out.stats.n_weight_range, 0, "ray weights outside [0, 1]");
    out
}

/// Whether the test adapter has ray queries (`--accel hardware`). Where it has none, the tests
/// of the hardware path check the refusal instead, unless `GPURT_REQUIRE_RAY_QUERIES=1` (CI on
/// Mesa 25 lavapipe) makes their absence a failure.
pub fn ray_queries(renderer: &Renderer) -> bool {
    let has = renderer.open().ok().flatten().is_some_and(|ctx| ctx.ray_queries);
    let required = std::env::var("GPURT_REQUIRE_RAY_QUERIES").is_ok_and(|v| v == "1");
    assert!(has || !required, "GPURT_REQUIRE_RAY_QUERIES=1, but {} has no ray queries", renderer.device());
    has
}

/// The accelerations the test adapter traces: software, and hardware where it has ray queries.
pub fn accels(renderer: &Renderer) -> Vec<gpurt::scene::AccelChoice> {
    let mut list = vec![gpurt::scene::AccelChoice::Software];
    if ray_queries(renderer) {
        list.push(gpurt::scene::AccelChoice::Hardware);
    }
    list
}

/// The scene rendered by the f64 reference and on every back end of the GPU (where there is
/// one), each named.
pub fn every_engine(scene: &Scene) -> Vec<(String, gpurt::image_io::Image)> {
    let mut images = vec![("f64 reference".to_string(), cpu(scene).image)];
    if let Some(ctx) = gpu() {
        for accel in accels(ctx) {
            images.push((format!("{accel:?}"), render_with(ctx, scene, &with_accel(accel)).image));
        }
    }
    images
}

/// Options that trace with `accel`.
pub fn with_accel(accel: gpurt::scene::AccelChoice) -> RenderOptions {
    RenderOptions { overrides: gpurt::Overrides { accel: Some(accel), ..Default::default() }, ..Default::default() }
}

/// How far a render may stray from its golden image, in 8-bit sRGB code values.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// A pixel is "off" when any channel differs by more than this.
    pub threshold: u8,
    /// At most this fraction of pixels may be off.
    pub max_off_fraction: f64,
}

/// Whether GPURT_BLESS asks to rewrite the golden image `name`: `1` (or `all`) for every one, or a
/// comma-separated list of names (`GPURT_BLESS=showcase,glass`).
fn bless(name: &str) -> bool {
    std::env::var("GPURT_BLESS").is_ok_and(|v| v == "1" || v == "all" || v.split(',').any(|n| n.trim() == name))
}

/// Compares with tests/golden/NAME.png; GPURT_BLESS rewrites it (see `bless`). A missing golden
/// image fails. On failure the actual and a difference image (×8) are written under the target folder.
pub fn check_golden(name: &str, image: &Image, tol: Tolerance) {
    let golden_path = repo().join("tests/golden").join(format!("{name}.png"));
    if bless(name) {
        gpurt::image_io::save(image, &golden_path).unwrap();
        eprintln!("blessed {}", golden_path.display());
        return;
    }
    assert!(golden_path.is_file(), "missing golden image {} (create it with GPURT_BLESS=1)", golden_path.display());
    let golden = image::open(&golden_path).unwrap().to_rgb8();
    assert_eq!((golden.width(), golden.height()), (image.width, image.height), "{name}: size differs from golden");
    let actual = image.to_srgb8();
    let per_pixel = gpurt::compare::diff_rgb8(&actual, golden.as_raw());
    let off = per_pixel.iter().filter(|d| **d > tol.threshold).count();
    let max_diff = per_pixel.iter().copied().max().unwrap_or(0);
    let diff: Vec<u8> = per_pixel.iter().flat_map(|d| [d.saturating_mul(8); 3]).collect();
    let n = (image.width * image.height) as usize;
    if off as f64 > tol.max_off_fraction * n as f64 {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("golden-failures");
        std::fs::create_dir_all(&dir).unwrap();
        let actual_path = dir.join(format!("{name}.actual.png"));
        let diff_path = dir.join(format!("{name}.diff.png"));
        image::RgbImage::from_raw(image.width, image.height, actual).unwrap().save(&actual_path).unwrap();
        image::RgbImage::from_raw(image.width, image.height, diff).unwrap().save(&diff_path).unwrap();
        panic!(
            "{name}: {off} of {n} pixels differ by more than {} (allowed {:.3}%), max difference {max_diff}; wrote {} and {}",
            tol.threshold,
            tol.max_off_fraction * 100.0,
            actual_path.display(),
            diff_path.display()
        );
    }
}
