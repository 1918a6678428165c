//! The command line as users and scripts meet it: exit codes, messages, output files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gpurt(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gpurt")).args(args).current_dir(dir).output().expect("run gpurt")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn gpu_expected() -> bool {
    !cfg!(gpurt_no_gpu)
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

const SCENE: &str = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[render]\nwidth = 32\nheight = 24\n[materials.m]\ntype = \"phong\"\n[[spheres]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n";

#[test]
fn bad_scene_exits_2_with_location_and_leaves_output_alone() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.toml"), SCENE.replace("radius = 1", "radius = -1")).unwrap();
    std::fs::write(dir.path().join("out.png"), b"previous").unwrap();
    let o = gpurt(&["render", "bad.toml", "-o", "out.png"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.toml:11:10: `spheres[0].radius` must be positive"), "{}", stderr(&o));
    assert_eq!(std::fs::read(dir.path().join("out.png")).unwrap(), b"previous");
    let o = gpurt(&["render", "missing.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
}

#[test]
fn bad_flags_and_output_paths_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    for (args, needle) in [
        (&["render", "s.toml", "--width", "0"][..], "--width"),
        (&["render", "s.toml", "--max-depth", "11"][..], "--max-depth"),
        (&["render", "s.toml", "--spp", "0"][..], "--spp"),
        (&["render", "s.toml", "--aa", "adaptive", "--aa-threshold", "2"][..], "--aa-threshold"),
        (&["render", "s.toml", "--aa", "sometimes"][..], "--aa"),
        (&["render", "s.toml", "--aa", "adaptive", "--aov", "depth", "--cpu"][..], "adaptive sampling"),
        (&["render", "s.toml", "-o", "no/such/dir/out.png"][..], "does not exist"),
        (&["render", "s.toml", "-o", "out.bmp"][..], "unsupported output extension"),
    ] {
        let o = gpurt(args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    assert!(!dir.path().join("out.bmp").exists());
}

#[test]
fn shader_errors_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let shaders = dir.path().join("shaders");
    std::fs::create_dir(&shaders).unwrap();
    for (name, text) in gpurt::shader::EMBEDDED {
        std::fs::write(shaders.join(name), text).unwrap();
    }
    let shade = std::fs::read_to_string(shaders.join("shade.wgsl")).unwrap();
    let broken = shade.replacen(
        "let base = material_color(mat, surf, -view, cone_width);",
        "let base = material_color(mat, surf, -view, cone_width)",
        1,
    );
    let line = broken.lines().position(|l| l.contains("let base = material_color(mat, surf, -view, cone_width)")).unwrap() + 1;
    std::fs::write(shaders.join("shade.wgsl"), broken).unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = gpurt(&["render", "s.toml", "--shaders", "shaders", "-o", "out.png"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    // naga reports the error at the token after the missing semicolon: this line or the next.
    assert!(err.contains(&format!("shade.wgsl:{line}:")) || err.contains(&format!("shade.wgsl:{}:", line + 1)), "{err}");
    assert!(!dir.path().join("out.png").exists());
}

#[test]
fn unknown_adapter_exits_1_and_lists_adapters() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(["render", "s.toml"])
        .current_dir(dir.path())
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no adapter matches WGPU_ADAPTER_NAME"), "{}", stderr(&o));
    for (adapter, needle) in
        [("99", "no adapter matches --adapter 99"), ("no-such-gpu", "no adapter matches --adapter \"no-such-gpu\"")]
    {
        let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(["render", "s.toml", "--adapter", adapter])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle) && stderr(&o).contains("0: "), "{}", stderr(&o));
    }
    if gpu_expected() {
        let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(["render", "s.toml", "-q", "--adapter", "0"])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn renders_png_and_exr() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    for out in ["a.png", "a.exr"] {
        let o = gpurt(&["render", "s.toml", "-o", out], dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let img = gpurt::image_io::load(&dir.path().join(out)).unwrap();
        assert_eq!((img.width, img.height), (32, 24));
        assert!(img.get(16, 12)[0] > 0.05, "the sphere is in the middle");
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn default_render_writes_the_showcase() {
    let dir = tempfile::tempdir().unwrap();
    let o = gpurt(&["render", "--width", "64", "--height", "48"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("showcase.png"), "{}", stderr(&o));
    assert!(dir.path().join("showcase.png").is_file());
}

/// Image size and samples are checked on the host before anything is allocated, on the GPU and
/// the CPU path alike (the CPU path once aborted on a 100000² image, 1e9 spp tried 80 GB).
#[test]
fn sizes_and_samples_beyond_the_limits_exit_2_on_both_paths() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    for extra in [&[][..], &["--cpu"][..]] {
        for (args, needle) in [
            (&["--width", "4000000", "--height", "8"][..], "4000000 is not in 1..=65536"),
            (&["--width", "100000", "--height", "100000"][..], "100000 is not in 1..=65536"),
            (&["--width", "60000", "--height", "60000"][..], "3600000000 pixels in one render: at most 268435456"),
            (&["--spp", "1000000000"][..], "1000000000 is not in 1..=65536"),
        ] {
            let mut all = vec!["render", "s.toml", "-o", "big.png"];
            all.extend_from_slice(args);
            all.extend_from_slice(extra);
            let o = gpurt(&all, dir.path());
            assert_eq!(o.status.code(), Some(2), "{all:?}: {}", stderr(&o));
            assert!(stderr(&o).contains(needle), "{all:?}: {}", stderr(&o));
            assert!(!dir.path().join("big.png").exists());
        }
    }
    std::fs::write(dir.path().join("w.toml"), SCENE.replace("width = 32", "width = 4294967295")).unwrap();
    let o = gpurt(&["render", "w.toml", "--cpu", "-o", "big.png"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("w.toml:5:9: `render.width` must be at most 65536"), "{}", stderr(&o));
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn info_names_the_chosen_adapter() {
    let o = gpurt(&["info"], &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("chosen:"));
}

#[test]
fn cpu_reference_needs_no_gpu() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(["render", "s.toml", "--cpu", "-o", "cpu.exr"])
        .current_dir(dir.path())
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let img = gpurt::image_io::load(&dir.path().join("cpu.exr")).unwrap();
    assert!(img.get(16, 12)[0] > 0.05);
}

#[test]
fn compare_reports_and_rejects_size_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let a = gpurt::image_io::Image { width: 4, height: 3, pixels: vec![[0.5; 3]; 12] };
    let mut b = a.clone();
    b.pixels[5] = [0.0; 3];
    gpurt::image_io::save(&a, &dir.path().join("a.png")).unwrap();
    gpurt::image_io::save(&b, &dir.path().join("b.exr")).unwrap();
    gpurt::image_io::save(&gpurt::image_io::Image::new(5, 3), &dir.path().join("c.png")).unwrap();
    let o = gpurt(&["compare", "a.png", "b.exr", "--json", "--diff", "d.png"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let json = String::from_utf8_lossy(&o.stdout);
    assert!(json.contains("\"max\":188") && json.contains("\"over_2\":0.083333"), "{json}");
    assert!(dir.path().join("d.png").is_file());
    let o = gpurt(&["compare", "a.png", "c.png"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("images differ in size: 4x3 vs 5x3"), "{}", stderr(&o));
    let o = gpurt(&["compare", "a.png", "missing.png"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.png"), "{}", stderr(&o));
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn aov_files_beside_the_image() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = gpurt(&["render", "s.toml", "-o", "out.png", "--aov", "hit_id,cut"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let hit = gpurt::image_io::load(&dir.path().join("out.hit_id.exr")).unwrap();
    assert_eq!(hit.get(16, 12)[0], 0.0, "the sphere is prim 0");
    assert_eq!(hit.get(0, 0)[0], -1.0, "a miss");
    assert!(dir.path().join("out.cut.exr").is_file() && !dir.path().join("out.depth.exr").exists());
    let o = gpurt(&["render", "s.toml", "--aov", "bogus"], dir.path());
    assert_eq!(o.status.code(), Some(2));
}

/// A real-world OBJ: a byte-order mark, statements gpurt does not model, a `usemtl` whose
/// `mtllib` is missing, and a mirroring transform; the report names each mesh's triangle count
/// and its bounds after the transform (users place models by them).
#[test]
fn real_world_obj_warns_and_reports_placed_bounds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("m.obj"),
        "\u{feff}mtllib gone.mtl\nv 0 0 0\nv 2 0 0\nv 0 1 0\nv 0 0 3\nl 1 2\nusemtl paint\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let scene =
        SCENE.replace("[[spheres]]", "[[meshes]]\nfile = \"m.obj\"\nscale = [1, 1, -1]\ntranslate = [0, 1, 0]\n\n[[spheres]]");
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    // --cpu: the report comes before any rendering, GPU or not.
    let o = gpurt(&["render", "s.toml", "-o", "out.png", "--cpu"], dir.path());
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("m.obj:6: `l` statements are not modelled by gpurt: skipped 1"), "{err}");
    assert!(err.contains("m.obj:7: material `paint` is not defined") && err.contains("gone.mtl"), "{err}");
    assert!(err.contains("mesh m.obj: 2 triangles, bounds [0.0000, 1.0000, -3.0000] to [2.0000, 2.0000, 0.0000]"), "{err}");
}

/// A headless render prints only gpurt's own lines: no "XDG_RUNTIME_DIR is invalid" from the
/// Vulkan device-selection layer looking for a display.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn headless_render_prints_no_driver_noise() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(["render", "s.toml", "-o", "out.png"])
        .current_dir(dir.path())
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    assert!(err.lines().all(|l| l.starts_with("wrote ") || l.starts_with("warning: ")), "{err}");
}

#[test]
fn bench_names_the_xtask_for_moved_modes() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, task) in
        [("--sweep", "cargo xtask sweep"), ("--meshes", "cargo xtask meshes"), ("--watch", "cargo xtask watch-latency")]
    {
        let o = gpurt(&["bench", flag], dir.path());
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
        assert!(stderr(&o).contains(task), "{flag}: {}", stderr(&o));
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn bench_times_in_process() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = gpurt(&["bench", "s.toml", "--runs", "2"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    for row in ["first render", "render, median of 2", "trace, median"] {
        assert!(table.contains(row), "no `{row}` row:\n{table}");
    }
}

/// The ray and BVH stacks in workgroup memory (lavapipe's default) and in private arrays give the
/// same bytes on the deepest trees (cut-off 0, depth 10: every branch of glass is traced; the mesh
/// scene through its BVH), and no stack overflows (the ray stack holds MAX_DEPTH entries).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn both_ray_stacks_give_the_same_bytes_without_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = [
        "glass.toml",
        "showcase.toml",
        "meshes.toml",
        "hard/glass_grid.toml",
        "hard/nested_glass.toml",
        "hard/hall_of_mirrors.toml",
    ];
    for scene in scenes {
        let path = repo().join("scenes").join(scene);
        let mut outputs = Vec::new();
        for stack in ["private", "workgroup"] {
            let out = dir.path().join(format!("{stack}.exr"));
            let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
                .args([
                    "render",
                    "-q",
                    "--width",
                    "96",
                    "--height",
                    "72",
                    "--cutoff",
                    "0",
                    "--max-depth",
                    "10",
                    "--stats-json",
                    "-o",
                ])
                .arg(&out)
                .arg(&path)
                .env("GPURT_RAY_STACK", stack)
                .output()
                .unwrap();
            assert!(o.status.success(), "{scene} {stack}: {}", stderr(&o));
            let stats = String::from_utf8_lossy(&o.stdout).to_string();
            assert!(stats.contains("\"stack_overflow\":0,") && stats.contains("\"bvh_overflow\":0,"), "{scene} {stack}: {stats}");
            outputs.push(std::fs::read(&out).unwrap());
        }
        assert!(outputs[0] == outputs[1], "{scene}: the two ray stacks differ");
    }
}

/// `gpurt warm` compiles several scenes at once (a thread and a device per core) and reports
/// them in the order given; a scene that does not load fails it with exit 2.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn warm_reports_every_scene_in_order() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let scenes = repo().join("scenes");
    let (a, b) = (scenes.join("shadows.toml"), scenes.join("empty.toml"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let o = gpurt(&["warm", a, "s.toml", b], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert!(lines.len() >= 4, "{out}");
    for (line, name) in lines.iter().zip([a, "s.toml", b]) {
        assert!(line.starts_with(&format!("{name}: ")), "{out}");
    }
    assert!(lines[3].starts_with("on "), "{out}");
    let bad = gpurt(&["warm", a, "missing.toml"], dir.path());
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    assert!(stderr(&bad).contains("missing.toml"), "{}", stderr(&bad));
}

/// `--accel hardware` renders through ray queries where `gpurt info` says the adapter has them
/// (and `--stats-json` says so), and exits 2 naming the adapter where it has none; a bad value
/// of the flag exits 2 too.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn accel_hardware_renders_or_exits_2_as_info_says() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let info = String::from_utf8_lossy(&gpurt(&["info"], &repo()).stdout).into_owned();
    let has = info.contains("ray queries: yes");
    let o = gpurt(&["render", "s.toml", "-o", "s.png", "--accel", "hardware", "--stats-json", "-q"], dir.path());
    if has {
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("\"accel\":\"hardware\""));
    } else {
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("needs ray queries"), "{}", stderr(&o));
        assert!(!dir.path().join("s.png").exists());
    }
    let o = gpurt(&["render", "s.toml", "--accel", "fast"], dir.path());
    assert_eq!(o.status.code(), Some(2));
}
