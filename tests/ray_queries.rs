//! The driver's acceleration structure (`--accel hardware`, ray queries) against gpurt's BVH and
//! the f64 reference on every committed scene and hard case; the refusal where an adapter has
//! none; and naga's handling of ray queries that the kernel works around.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

mod common;

use common::{gpu, render_with, scene_file, scene_names, with_accel};
use gpurt::compare::compare;
use gpurt::scene::AccelChoice;

/// Every committed scene and hard case (hard/NAME).
fn all_scenes() -> Vec<String> {
    scene_names("scenes").into_iter().chain(scene_names("scenes/hard").into_iter().map(|n| format!("hard/{n}"))).collect()
}

/// The pictures of both back ends agree within 1/255 on 99.9% of pixels (8-bit sRGB), and the
/// hardware one is as close to the f64 reference as the hard cases demand of the software path
/// (`tests/hard.rs`: at most 0.1% of pixels beyond 2/255, FLIP mean ≤ 0.01). `--stats-json`'s
/// `accel` says which ran: hardware wherever the scene has a bounded primitive.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn hardware_and_software_give_the_same_pictures() {
    let Some(ctx) = gpu() else { return };
    if !common::ray_queries(ctx) {
        eprintln!("{} has no ray queries: see adapters_without_ray_queries_refuse_hardware", ctx.device());
        return;
    }
    let mut report = Vec::new();
    let mut failed = Vec::new();
    for name in all_scenes() {
        let scene = scene_file(&format!("{name}.toml"));
        let hw = render_with(ctx, &scene, &with_accel(AccelChoice::Hardware));
        let sw = render_with(ctx, &scene, &with_accel(AccelChoice::Software));
        let accel = |o: &gpurt::RenderOutput| o.kernel.as_ref().map(|k| k.accel);
        let bounded = !(scene.spheres.is_empty()
            && scene.polygons.is_empty()
            && scene.discs.is_empty()
            && scene.boxes.is_empty()
            && scene.cylinders.is_empty()
            && scene.triangles.is_empty());
        assert_eq!(accel(&hw), Some(if bounded { "hardware" } else { "software" }), "{name}");
        assert_eq!(accel(&sw), Some("software"), "{name}");
        let same = compare(&sw.image, &hw.image).unwrap();
        let f64_ref = name.starts_with("hard/").then(|| compare(&common::cpu(&scene).image, &hw.image).unwrap());
        report.push(format!("{name}: against software {}", same.to_json()));
        let close = f64_ref.as_ref().is_none_or(|c| c.over_2 <= 0.001 && c.flip_mean <= 0.01);
        if same.p999 > 1 || !close {
            failed.push(format!("{name}: against f64 {:?}", f64_ref.map(|c| c.to_json())));
        }
    }
    eprintln!("{}", report.join("\n"));
    assert!(failed.is_empty(), "beyond tolerance: {failed:?}");
}

/// A ray leaving a triangle never meets it again through the driver's test (no self-shadowing
/// acne): a lit, finely tessellated sphere of triangles shades like gpurt's own test, shadow rays
/// and reflections included, pixel for pixel within 1/255.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn a_lit_mirrored_mesh_has_no_acne_through_the_driver() {
    let Some(ctx) = gpu() else { return };
    if !common::ray_queries(ctx) {
        return;
    }
    let scene = common::scene_text(
        "[camera]\nposition = [0.3, 0.5, -3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n\
         [render]\nwidth = 96\nheight = 96\nambient = 0.0\n\
         [materials.white]\ntype = \"phong\"\ncolor = [1.0, 1.0, 1.0]\nkd = 1.0\nks = 0.3\nreflect = 0.3\n\
         [[lights]]\nposition = [2.0, 3.0, -2.0]\n\
         [[meshes]]\nfile = \"models/icosphere.obj\"\nmaterial = \"white\"\n",
    );
    let hw = render_with(ctx, &scene, &with_accel(AccelChoice::Hardware));
    let sw = render_with(ctx, &scene, &with_accel(AccelChoice::Software));
    let c = compare(&sw.image, &hw.image).unwrap();
    assert!(c.p999 <= 1 && c.max <= 2, "{}", c.to_json());
}

/// `--accel hardware` on an adapter without ray queries is an input error naming the adapter
/// (exit 2, tests/cli.rs); `auto` traces the software BVH there.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn adapters_without_ray_queries_refuse_hardware() {
    let Some(ctx) = gpu() else { return };
    let scene = scene_file("sphere.toml");
    let auto = render_with(ctx, &scene, &with_accel(AccelChoice::Auto));
    assert_eq!(auto.kernel.as_ref().map(|k| k.accel), Some("software"));
    if common::ray_queries(ctx) {
        return;
    }
    let e = ctx.render(&scene, &with_accel(AccelChoice::Hardware), &mut |_, _| {}).err().expect("an error");
    assert!(e.is_input_error(), "{e}");
    assert!(e.to_string().contains("needs ray queries"), "{e}");
}

/// A compute shader whose ray query loop body is `body` (`best.t` is a loaded distance), and
/// whether naga 30 validates it.
fn ray_query_module_validates(body: &str) -> Result<(), String> {
    let wgsl = format!(
        "enable wgpu_ray_query;\n\
         @group(0) @binding(0) var acc: acceleration_structure;\n\
         struct Best {{ t: f32 }}\n\
         @compute @workgroup_size(1) fn main() {{\n\
             var best = Best(1.0);\n\
             var rq: ray_query;\n\
             rayQueryInitialize(&rq, acc, RayDesc(0u, 0xFFu, 0.0, 10.0, vec3<f32>(0.0), vec3<f32>(0.0, 0.0, 1.0)));\n\
             while rayQueryProceed(&rq) {{\n{body}\n}}\n\
         }}\n"
    );
    let module = naga::front::wgsl::parse_str(&wgsl).map_err(|e| e.to_string())?;
    let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all());
    v.validate(&module).map(|_| ()).map_err(|e| format!("{e:?}"))
}

/// naga 30 emits a load that is an argument of `rayQueryGenerateIntersection` after the call, so
/// the module fails validation ("Used by a statement before it was introduced into the scope");
/// the kernel passes the distance through a `let` (`query_trace`, shaders/intersect.wgsl). Not
/// filed upstream from here (no network); when this passes, the `let` can go.
#[test]
#[ignore = "naga 30 bug: a load in rayQueryGenerateIntersection's argument is emitted after the call"]
fn naga_emits_a_generated_hits_distance_late() {
    ray_query_module_validates("rayQueryGenerateIntersection(&rq, best.t);").unwrap();
}

/// The same module with the distance bound by a `let` first validates: the workaround holds.
#[test]
fn a_generated_hits_distance_through_a_let_validates() {
    ray_query_module_validates("let t = best.t;\nrayQueryGenerateIntersection(&rq, t);").unwrap();
}

/// `[render] accel` takes the three names; anything else names the key, its line and column.
#[test]
fn accel_key_takes_three_names() {
    let text = |v: &str| format!("[camera]\nposition = [0.0, 0.0, -3.0]\nlook_at = [0.0, 0.0, 0.0]\n[render]\naccel = \"{v}\"\n");
    let assets = gpurt::scene::Assets::Dir(common::repo().join("scenes"));
    for (name, choice) in [("auto", AccelChoice::Auto), ("hardware", AccelChoice::Hardware), ("software", AccelChoice::Software)]
    {
        assert_eq!(gpurt::scene::parse(&text(name), "a.toml", &assets).unwrap().render.accel, choice);
    }
    let e = gpurt::scene::parse(&text("fast"), "a.toml", &assets).unwrap_err().to_string();
    assert!(e.contains("a.toml:5:9") && e.contains("`render.accel` must be one of \"auto\", \"hardware\", \"software\""), "{e}");
}
