//! Hostile inputs and outputs, each a finding of the mutation run against gpurt: no hang, no
//! crash, no clobbered file, and a located message with exit 2 for every bad input.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs gpurt in `dir`, killed (and the test failed) if it takes longer than 20 s: a hang is a bug.
fn gpurt(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run gpurt");
    let deadline = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("gpurt {args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 2 with `needle` in the message.
fn refused(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "expected exit 2: {}", stderr(o));
    assert!(stderr(o).contains(needle), "expected {needle:?} in: {}", stderr(o));
    assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
}

const SCENE: &str = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[render]\nwidth = 32\nheight = 24\n\
                     [materials.m]\ntype = \"phong\"\n[[spheres]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n";

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

fn quad_obj() -> &'static str {
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n"
}

#[test]
fn values_beyond_f32_are_refused_with_their_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "m.obj", quad_obj());
    write(d, "far.obj", "v 0 0 0\nv 1 0 0\nv 1e39 1 0\nf 1 2 3\n");
    let many_spheres: String =
        (0..40).map(|i| format!("[[spheres]]\ncenter = [{i}, 0, 5]\nradius = 0.1\nmaterial = \"m\"\n")).collect();
    let cases = [
        ("[[meshes]]\nfile = \"m.obj\"\nscale = 1e39\n".to_string(), "`meshes[0].scale` must be non-zero and within"),
        ("[[meshes]]\nfile = \"far.obj\"\n".to_string(), "far.obj:3 is [1e39"),
        (
            format!("{many_spheres}[[spheres]]\ncenter = [0, 0, 9]\nradius = 1e39\nmaterial = \"m\"\n"),
            "`spheres[41].radius` is out of range",
        ),
        ("[[lights]]\nposition = [0, 5, 0]\nintensity = 1e39\n".to_string(), "`lights[0].intensity` is out of range"),
        ("[[lights]]\nposition = [0, 5, 0]\ncolor = [1e308, 1, 1]\n".to_string(), "`lights[0].color` is out of range"),
        ("[[lights]]\nposition = [0, 1e19, 0]\n".to_string(), "`lights[0].position` is out of range"),
    ];
    for (extra, needle) in cases {
        write(d, "s.toml", &format!("{SCENE}{extra}"));
        refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), needle);
    }
    write(d, "s.toml", &SCENE.replace("[render]", "[render]\nambient = 1e39"));
    refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "s.toml:5:11: `render.ambient` is out of range");
    write(d, "s.toml", &SCENE.replace("position = [0, 0, -4]", "position = [0, 0, -1e308]"));
    refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "`camera.position` is out of range");
    assert!(!d.join("out.png").exists());
}

#[test]
fn a_wrongly_typed_value_names_its_field_and_a_missing_file_no_position() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", &format!("{SCENE}[[spheres]]\ncenter = [0, 0, 0]\nradius = \"big\"\nmaterial = \"m\"\n"));
    refused(&gpurt(&["render", "s.toml"], d), "`spheres[1].radius`: invalid type: string \"big\", expected f64");
    let o = gpurt(&["render", "nonexist.toml"], d);
    refused(&o, "nonexist.toml: scene file: cannot read");
    assert!(!stderr(&o).contains(":0:0"), "{}", stderr(&o));
    // A 60k-character material name: the "did you mean" hint is bounded.
    let long = "x".repeat(60_000);
    write(d, "s.toml", &SCENE.replace("material = \"m\"", &format!("material = \"{long}\"")));
    let start = Instant::now();
    refused(&gpurt(&["render", "s.toml"], d), "unknown material");
    assert!(start.elapsed() < Duration::from_secs(5), "the hint took {:?}", start.elapsed());
}

#[cfg(unix)]
fn fifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().unwrap().success();
    assert!(ok, "mkfifo {}", path.display());
}

/// A FIFO or a device where a file is expected: refused at once (once, each hung forever or read
/// until memory ran out), and an `mtllib` on /dev/zero is an error, not a missing library.
#[cfg(unix)]
#[test]
fn only_regular_files_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fifo(&d.join("pipe"));
    write(d, "m.obj", quad_obj());
    image::RgbImage::new(2, 2).save(d.join("t.png")).unwrap();
    let textured = "[textures]\nt = \"TEX\"\n[materials.tm]\ntype = \"phong\"\ntexture = \"t\"\n[[polygons]]\nvertices = [[0, 0, 1], [1, 0, 1], [1, 1, 1]]\nmaterial = \"tm\"\n";
    for target in ["pipe", "/dev/zero"] {
        refused(&gpurt(&["render", target, "-o", "out.png"], d), "is not a regular file");
        write(d, "s.toml", &format!("{SCENE}{}", textured.replace("TEX", target)));
        refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "is not a regular file");
        write(d, "s.toml", &format!("{SCENE}[[meshes]]\nfile = \"{target}\"\n"));
        refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "is not a regular file");
        write(d, "lib.obj", &format!("mtllib {target}\n{}", quad_obj()));
        write(d, "s.toml", &format!("{SCENE}[[meshes]]\nfile = \"lib.obj\"\n"));
        refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "is not a regular file");
        write(d, "k.mtl", &format!("newmtl k\nmap_Kd {target}\n"));
        write(d, "kd.obj", &format!("mtllib k.mtl\nusemtl k\n{}", quad_obj()));
        write(d, "s.toml", &format!("{SCENE}[[meshes]]\nfile = \"kd.obj\"\n"));
        refused(&gpurt(&["render", "s.toml", "-o", "out.png"], d), "is not a regular file");
        refused(&gpurt(&["compare", target, "t.png"], d), "is not a regular file");
    }
}

/// An output that exists and is not a regular file (a FIFO, or a symlink to one) is refused with
/// exit 2 by every command that writes images, and is still what it was afterwards (each was
/// replaced by a regular file, exit 0: as root `-o link-to-/dev/null` replaced /dev/null).
#[cfg(unix)]
#[test]
fn outputs_that_are_not_regular_files_are_refused() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    image::RgbImage::new(2, 2).save(d.join("a.png")).unwrap();
    fifo(&d.join("pipe.png"));
    std::os::unix::fs::symlink(d.join("pipe.png"), d.join("link.png")).unwrap();
    let tile = gpurt(&["render", "s.toml", "--cpu", "--tile", "0/2", "-o", "tile.png"], d);
    assert_eq!(tile.status.code(), Some(0), "{}", stderr(&tile));
    let part = gpurt(&["render", "s.toml", "--cpu", "--spp", "2", "--sample-range", "0..1", "-o", "part.exr"], d);
    assert_eq!(part.status.code(), Some(0), "{}", stderr(&part));
    fifo(&d.join("pipe.exr"));
    for out in ["pipe.png", "link.png"] {
        let why = if out == "link.png" { "is a FIFO (through a symlink to" } else { "is a FIFO, not a regular file" };
        refused(&gpurt(&["render", "s.toml", "--cpu", "-o", out], d), why);
        refused(&gpurt(&["compare", "a.png", "a.png", "--diff", out], d), why);
        refused(&gpurt(&["assemble", out, "tile.png"], d), why);
    }
    refused(&gpurt(&["merge", "pipe.exr", "part.exr"], d), "is a FIFO, not a regular file");
    for name in ["pipe.png", "pipe.exr"] {
        assert!(std::fs::metadata(d.join(name)).unwrap().file_type().is_fifo(), "{name} was replaced");
    }
    // A device through a symlink is refused before anything is written, even a probe beside it.
    std::os::unix::fs::symlink("/dev/null", d.join("null.png")).unwrap();
    let e = gpurt::image_io::check_output(&d.join("null.png"), &[]).unwrap_err().to_string();
    assert!(e.contains("is a character device (through a symlink to /dev/null)"), "{e}");
}

/// A reader that leaves (`gpurt compare a b | head -1`) or a closed stdout or stderr never makes
/// gpurt panic (each exited 101): the command finishes and keeps its exit code, 0 or 2.
#[cfg(unix)]
#[test]
fn closed_streams_keep_the_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    image::RgbImage::new(2, 2).save(d.join("a.png")).unwrap();
    write(d, "s.toml", SCENE);
    // The reader of stdout leaves before gpurt writes: its lines meet EPIPE.
    for args in [&["compare", "a.png", "a.png"][..], &["render", "s.toml", "--cpu", "--stats-json", "-o", "o.png"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(args)
            .current_dir(d)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
    }
    // Closed outright (`>&-`, `2>&-`): good and bad input alike keep their codes.
    let bin = env!("CARGO_BIN_EXE_gpurt");
    for (redirect, args, code) in [
        (">&-", "compare a.png a.png", 0),
        ("2>&-", "compare a.png a.png", 0),
        ("2>&-", "render missing.toml --cpu", 2),
        ("2>&-", "render s.toml --cpu --spp 2 -o o.png", 0),
        (">&- 2>&-", "compare a.png missing.png", 2),
    ] {
        let o =
            Command::new("sh").arg("-c").arg(format!("exec \"$0\" {args} {redirect}")).arg(bin).current_dir(d).output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{args} {redirect}");
    }
}

/// clap's ranges are gpurt's limits (they said 1..=4294967295 where 65536 is the limit), and a
/// bad GPURT_* variable is refused by name (`GPURT_GPU_TIMEOUT_S=inf` panicked).
#[test]
fn ranges_and_environment_variables_say_the_real_limits() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for flag in ["--spp", "--width", "--height", "--spp-max"] {
        refused(&gpurt(&["render", "--cpu", flag, "0"], d), "1..=65536");
    }
    write(d, "s.toml", SCENE);
    for (name, value) in [
        ("GPURT_GPU_TIMEOUT_S", "inf"),
        ("GPURT_GPU_TIMEOUT_S", "-3"),
        ("GPURT_RAY_STACK", "stack"),
        ("GPURT_PIPELINE_CACHE", "no"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(["render", "s.toml", "--cpu", "-o", "o.png"])
            .env(name, value)
            .current_dir(d)
            .output()
            .unwrap();
        refused(&o, &format!("environment variable {name}=\"{value}\": must be"));
    }
}

/// Loads grow linearly: 40,000 unused `[textures]` entries (a 1 MB scene; 12 s before) and
/// 100,000 MTL materials, each used (50 s before), load and render within the hang limit of
/// `gpurt()` (20 s; a few tenths of a second each here).
#[test]
fn large_tables_load_in_linear_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    image::RgbImage::new(2, 2).save(d.join("t.png")).unwrap();
    let mut scene = format!("{SCENE}[textures]\n");
    for i in 0..40_000 {
        scene.push_str(&format!("unused_texture_{i} = \"t.png\"\n"));
    }
    write(d, "textures.toml", &scene);
    let o = gpurt(&["render", "textures.toml", "--cpu", "-q", "--width", "8", "--height", "8", "-o", "a.png"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Five by name, the rest as a count: not 40,000 lines.
    assert!(stderr(&o).contains("39995 more textures are used by no material"), "{}", stderr(&o));
    assert!(stderr(&o).lines().count() < 10, "{}", stderr(&o));
    let n = 100_000;
    let (mut mtl, mut obj) = (String::new(), String::from("mtllib m.mtl\n"));
    for i in 0..n {
        mtl.push_str(&format!("newmtl m{i}\nKd 0.{} 0.5 0.5\n", i % 10));
        obj.push_str(&format!("v {i} 0 0\nv {i}.5 1 0\nv {i} 1 0\nusemtl m{i}\nf -3 -2 -1\n"));
    }
    write(d, "m.mtl", &mtl);
    write(d, "m.obj", &obj);
    write(d, "mesh.toml", &format!("{SCENE}[[meshes]]\nfile = \"m.obj\"\n"));
    let o = gpurt(&["render", "mesh.toml", "--cpu", "-q", "--width", "8", "--height", "8", "-o", "b.png"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// An output name of 255 bytes (the longest a folder takes) is written: the temporary name
/// beside it was too long, and the message blamed the folder.
#[test]
fn the_longest_output_name_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    let name = format!("{}.png", "n".repeat(251));
    let o = gpurt(&["render", "s.toml", "--cpu", "-q", "-o", &name], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(d.join(&name).is_file());
}

/// A non-UTF-8 output name with `--progress jsonl` (it panicked) renders, every line stays JSON,
/// and the messages escape the name's control characters.
#[cfg(target_os = "linux")]
#[test]
fn a_non_utf8_output_name_keeps_the_progress_json() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    let name = std::ffi::OsStr::from_bytes(b"out\xff\x1b[31m.png");
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(["render", "s.toml", "--cpu", "--progress", "jsonl", "-o"])
        .arg(name)
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(d.join(name).is_file());
    // Messages show the name with its escape sequence escaped, not sent to the terminal.
    assert!(stderr(&o).contains("\\u{1b}[31m.png") && !stderr(&o).contains('\x1b'), "{}", stderr(&o));
    for line in String::from_utf8(o.stdout).unwrap().lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
        assert!(v.get("event").is_some(), "{line}");
    }
}

/// Scene, mesh and tile names with control characters are escaped in every message: a scene
/// error, an OBJ error and an assembly error.
#[test]
fn scene_mesh_and_tile_names_are_escaped_in_messages() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = |o: &Output| stderr(o).contains('\x1b') || stderr(o).contains("\n.");
    write(d, "bad\x1b[31m\n.toml", &SCENE.replace("radius = 1", "radius = -1"));
    let o = gpurt(&["render", "bad\x1b[31m\n.toml", "-o", "o.png"], d);
    refused(&o, "bad\\u{1b}[31m\\n.toml:");
    assert!(!raw(&o), "{}", stderr(&o));
    write(d, "m\x1b[31m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    write(d, "mesh.toml", &format!("{SCENE}[[meshes]]\nfile = \"m\\u001b[31m.obj\"\nmaterial = \"m\"\n"));
    let o = gpurt(&["render", "mesh.toml", "-o", "o.png"], d);
    refused(&o, "m\\u{1b}[31m.obj:4:");
    assert!(!raw(&o), "{}", stderr(&o));
    // A tile that is no tile of this image.
    write(d, "t\x1b[31m.png", "not a png");
    let o = gpurt(&["assemble", "all.png", "t\x1b[31m.png"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("t\\u{1b}[31m.png") && !raw(&o), "{}", stderr(&o));
}

/// An output that is an input is refused before rendering, by identity (not by name).
#[cfg(unix)]
#[test]
fn outputs_never_clobber_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A scene file named .png: its default output is itself.
    write(d, "scene.png", SCENE);
    refused(&gpurt(&["render", "scene.png"], d), "is an input of this command");
    assert_eq!(std::fs::read_to_string(d.join("scene.png")).unwrap(), SCENE);
    image::RgbImage::new(2, 2).save(d.join("t.png")).unwrap();
    let before = std::fs::read(d.join("t.png")).unwrap();
    write(
        d,
        "s.toml",
        &format!("{SCENE}[textures]\nt = \"t.png\"\n[materials.tm]\ntype = \"phong\"\ntexture = \"t\"\n[[polygons]]\nvertices = [[0, 0, 1], [1, 0, 1], [1, 1, 1]]\nmaterial = \"tm\"\n"),
    );
    refused(&gpurt(&["render", "s.toml", "-o", "t.png"], d), "is an input of this command");
    std::os::unix::fs::symlink(d.join("t.png"), d.join("link.png")).unwrap();
    refused(&gpurt(&["render", "s.toml", "-o", "link.png"], d), "is an input of this command");
    image::RgbImage::new(2, 2).save(d.join("u.png")).unwrap();
    refused(&gpurt(&["compare", "t.png", "u.png", "--diff", "t.png"], d), "is an input of this command");
    refused(&gpurt(&["compare", "t.png", "u.png", "--diff", "./link.png"], d), "is an input of this command");
    assert_eq!(std::fs::read(d.join("t.png")).unwrap(), before);
}

#[test]
fn output_paths_are_checked_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    std::fs::create_dir(d.join("out.png")).unwrap();
    let o = gpurt(&["render", "s.toml", "-o", "out.png", "--cpu"], d);
    refused(&o, "out.png: refused as an output: it is a folder");
    assert_eq!(stderr(&o).matches("error").count(), 1, "one message: {}", stderr(&o));
    refused(&gpurt(&["render", "s.toml", "-o", "gone/out.png", "--cpu"], d), "does not exist");
}

/// New outputs honour the umask, a replaced file keeps its mode, a symlinked output has its target
/// replaced, and no temporary file is left behind.
#[cfg(unix)]
#[test]
fn output_files_keep_modes_and_links() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    let mode = |p: &str| std::fs::metadata(d.join(p)).unwrap().permissions().mode() & 0o777;
    let run = |out: &str| {
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!("umask 022 && exec {} render s.toml --cpu -q -o {out}", env!("CARGO_BIN_EXE_gpurt")))
            .current_dir(d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run("new.png");
    assert_eq!(mode("new.png"), 0o644);
    std::fs::set_permissions(d.join("new.png"), std::fs::Permissions::from_mode(0o640)).unwrap();
    run("new.png");
    assert_eq!(mode("new.png"), 0o640, "an overwritten file keeps its mode");
    std::fs::create_dir(d.join("real")).unwrap();
    std::fs::write(d.join("real/target.png"), b"old").unwrap();
    std::os::unix::fs::symlink("real/target.png", d.join("link.png")).unwrap();
    run("link.png");
    assert!(std::fs::symlink_metadata(d.join("link.png")).unwrap().file_type().is_symlink(), "the link stays a link");
    assert!(image::open(d.join("real/target.png")).is_ok(), "its target holds the image");
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .chain(std::fs::read_dir(d.join("real")).unwrap())
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// SIGTERM and SIGINT stop a render with 143 and 130 and leave no temporary file.
#[cfg(unix)]
#[test]
fn signals_exit_with_their_codes_and_leave_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let child = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(["render", "s.toml", "--cpu", "-q", "--width", "2048", "--height", "2048", "--spp", "16", "-o", "big.exr"])
            .current_dir(d)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(400));
        assert!(Command::new("kill").arg(format!("-{signal}")).arg(child.id().to_string()).status().unwrap().success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code), "SIG{signal}: {}", stderr(&o));
        let names: Vec<String> =
            std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(!names.iter().any(|n| n.ends_with(".tmp") || n == "big.exr"), "{names:?}");
    }
}

#[test]
fn oversized_work_is_refused_or_skipped_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A polygon of 100k vertices (ear clipping is quadratic: it took 44 s).
    let ring: Vec<String> = (0..100_000)
        .map(|i| {
            let a = i as f64 / 100_000.0 * std::f64::consts::TAU;
            format!("[{}, {}, 3]", a.cos(), a.sin())
        })
        .collect();
    write(d, "s.toml", &format!("{SCENE}[[polygons]]\nvertices = [{}]\nmaterial = \"m\"\n", ring.join(", ")));
    let start = Instant::now();
    refused(&gpurt(&["render", "s.toml", "-o", "out.png", "--cpu"], d), "100000 vertices, more than the 10000");
    assert!(start.elapsed() < Duration::from_secs(5));
    // Textures no material uses are not read at all (40 of 4096² once took 20 s and 7.9 GB).
    let unused: String = (0..40).map(|i| format!("t{i} = \"missing{i}.png\"\n")).collect();
    write(d, "s.toml", &format!("{SCENE}[textures]\n{unused}"));
    let o = gpurt(&["render", "s.toml", "-o", "out.png", "--cpu"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("texture `t0` is used by no material: not read"), "{}", stderr(&o));
    // Brute force over more primitives than a driver's loop cap allows: refused with the reason.
    let spheres: String = (0..5000)
        .map(|i| format!("[[spheres]]\ncenter = [{}, 0, 5]\nradius = 0.01\nmaterial = \"m\"\n", i as f64 * 0.02))
        .collect();
    write(d, "s.toml", &format!("{SCENE}{spheres}"));
    refused(
        &gpurt(&["render", "s.toml", "-o", "out.png", "--bvh", "never"], d),
        "--bvh never with 5001 primitives: at most 4096",
    );
}

/// `compare --json` stays valid JSON when an image holds non-finite values.
#[test]
fn compare_json_stays_json() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut img = image::Rgb32FImage::new(4, 4);
    img.put_pixel(1, 1, image::Rgb([f32::NAN, f32::INFINITY, 0.5]));
    image::DynamicImage::ImageRgb32F(img).save(d.join("nan.exr")).unwrap();
    image::DynamicImage::ImageRgb32F(image::Rgb32FImage::new(4, 4)).save(d.join("zero.exr")).unwrap();
    let o = gpurt(&["compare", "nan.exr", "zero.exr", "--json"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(!line.contains("NaN") && !line.contains("inf"), "{line}");
    assert!(line.starts_with('{') && line.ends_with('}') && line.contains("\"rmse\":null"), "{line}");
}

/// AOVs have one documented name, `<output without its extension>.<name>.exr`, are listed in the
/// report, and are written with the image, all or none: an AOV path that cannot be written
/// stops the render before it starts and leaves the old image alone.
#[test]
fn aovs_are_named_listed_and_written_with_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "s.toml", SCENE);
    let o = gpurt(&["render", "s.toml", "-o", "out.png", "--cpu", "--aov", "depth,hit_id"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["out.depth.exr", "out.hit_id.exr"] {
        assert!(d.join(name).is_file(), "{name}");
        assert!(stderr(&o).contains(&format!("wrote {name}")), "{}", stderr(&o));
    }
    std::fs::write(d.join("out.png"), b"old").unwrap();
    std::fs::remove_file(d.join("out.depth.exr")).unwrap();
    std::fs::create_dir(d.join("out.depth.exr")).unwrap();
    refused(
        &gpurt(&["render", "s.toml", "-o", "out.png", "--cpu", "--aov", "depth"], d),
        "out.depth.exr: refused as an output: it is a folder",
    );
    assert_eq!(std::fs::read(d.join("out.png")).unwrap(), b"old");
}

/// An output that cannot be written in full (here a file-size limit, as a full disk or quota
/// does it) is a runtime failure, exit 1, with the reason and the output's name once, and leaves
/// no file behind, PNG and EXR alike.
#[cfg(unix)]
#[test]
fn an_output_that_does_not_fit_exits_1_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for out in ["big.png", "big.exr"] {
        // SIGXFSZ ignored (the disposition survives exec): the write fails with EFBIG instead of
        // killing the process. `ulimit -f` counts 512- or 1024-byte blocks: 16 is far below the
        // image either way.
        let script = format!("trap '' XFSZ; ulimit -f 16; exec \"$0\" render --cpu -q --width 320 --height 240 -o {out}");
        let o =
            Command::new("sh").arg("-c").arg(&script).arg(env!("CARGO_BIN_EXE_gpurt")).current_dir(dir.path()).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{out}: {err}");
        assert!(err.contains(out) && err.contains("too large"), "{out}: {err}");
        assert_eq!(err.matches("too large").count(), 1, "{out}: the reason once: {err}");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(left.is_empty(), "{out}: left behind {left:?}");
    }
}
