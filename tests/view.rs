//! `gpurt view` for real, under Xvfb (Debian `xvfb`, `xdotool`, `x11-apps` for `xwd`): the window converges to
//! the render `gpurt render` makes at the same samples (its pixels read back with xwd, and the
//! save key's file), a drag moves the camera and R puts it back, 4 shows the depth image and 1
//! the render again, P prints the camera as scene TOML, Escape exits 0; an edit of the scene shows within seconds, a broken one keeps the last
//! image and shows its error in the title until fixed; without a display it exits 2, pointing
//! to render and watch.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One window test at a time (two windows and two device openings at once on 2 cores slowed
/// both past their waits; each has its own server anyway).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn gpurt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gpurt"))
}

#[test]
fn without_a_display_view_exits_2_and_points_to_render_and_watch() {
    let out = gpurt().arg("view").env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("gpurt render") && stderr.contains("gpurt watch"), "{stderr}");
}

/// A private X server on a free display number, stopped when dropped.
struct Xvfb {
    child: Child,
    display: String,
    /// Its `-displayfd` pipe, kept open: a write to a closed one would end the server.
    _numbered: std::process::ChildStdout,
}

impl Xvfb {
    /// A server on a display number it picks itself (`-displayfd`: it writes the number once it
    /// accepts connections), so tests running at once never share one.
    fn start() -> Xvfb {
        let mut child = Command::new("Xvfb")
            // -noreset: by default the server regenerates when its last client leaves, and a
            // client connecting meanwhile is refused (the readiness check below left exactly that
            // window before the view's connection: one run in six failed).
            .args(["-displayfd", "1", "-screen", "0", "640x480x24", "-nolisten", "tcp", "-noreset"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start Xvfb ({e}): apt-get install xvfb xdotool x11-apps, or GPURT_NO_GPU=1"));
        let mut number = String::new();
        let mut stdout = child.stdout.take().unwrap();
        let mut byte = [0u8; 1];
        while stdout.read(&mut byte).unwrap_or(0) == 1 && byte[0] != b'\n' {
            number.push(byte[0] as char);
        }
        assert!(!number.trim().is_empty(), "Xvfb did not say its display number");
        let x = Xvfb { child, display: format!(":{}", number.trim()), _numbered: stdout };
        // Said ready; a client's connection confirms it.
        let start = Instant::now();
        while !Command::new("xdotool")
            .arg("getdisplaygeometry")
            .env("DISPLAY", &x.display)
            .output()
            .is_ok_and(|o| o.status.success())
        {
            assert!(start.elapsed() < Duration::from_secs(10), "Xvfb {} accepts no client", x.display);
            std::thread::sleep(Duration::from_millis(50));
        }
        x
    }

    fn run(&self, program: &str, args: &[&str]) -> String {
        let out = Command::new(program).args(args).env("DISPLAY", &self.display).output();
        let out = out.unwrap_or_else(|e| panic!("cannot run {program} ({e}): apt-get install xdotool x11-apps"));
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// The id of the window whose title matches `pattern`, waiting up to `limit`.
    fn window(&self, pattern: &str, limit: Duration, view: &mut Child) -> String {
        let start = Instant::now();
        loop {
            let found = self.run("xdotool", &["search", "--name", pattern]);
            if let Some(id) = found.lines().next() {
                return id.trim().to_string();
            }
            if let Some(status) = view.try_wait().unwrap() {
                let mut stderr = String::new();
                if let Some(mut e) = view.stderr.take() {
                    let _ = e.read_to_string(&mut stderr);
                }
                panic!("gpurt view exited ({status}) while waiting for {pattern:?} on {}: {stderr}", self.display);
            }
            if start.elapsed() > limit {
                let titles = self.run("xdotool", &["search", "--name", "gpurt", "getwindowname", "%@"]);
                panic!("no window titled {pattern:?} within {limit:?}; titles: {titles}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Xvfb {
    /// SIGTERM, so the server removes its socket and lock (a killed one left them, and the next
    /// server on that number was at times unreachable); SIGKILL only where it lingers.
    fn drop(&mut self) {
        let _ = Command::new("kill").arg(self.child.id().to_string()).status();
        let start = Instant::now();
        while self.child.try_wait().ok().flatten().is_none() && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// How many pixels of `a` and `b` (width, height, RGB) differ; the sizes must match.
fn differing(a: &(u32, u32, Vec<[u8; 3]>), b: &(u32, u32, Vec<[u8; 3]>)) -> usize {
    assert_eq!((a.0, a.1), (b.0, b.1), "sizes");
    a.2.iter().zip(&b.2).filter(|(p, q)| p != q).count()
}

/// The RGB bytes of window `id` from `xwd` (ZPixmap, 24-bit depth in 32-bit pixels, byte order
/// from its header).
fn window_pixels(x: &Xvfb, id: &str) -> (u32, u32, Vec<[u8; 3]>) {
    let out = Command::new("xwd").args(["-id", id, "-silent"]).env("DISPLAY", &x.display).output().unwrap();
    let b = out.stdout;
    let word = |i: usize| u32::from_be_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    let (header, width, height, byte_order, bpp, bytes_per_line, ncolors) =
        (word(0) as usize, word(4), word(5), word(7), word(11), word(12) as usize, word(19) as usize);
    assert_eq!(bpp, 32, "xwd bits per pixel");
    let data = &b[header + 12 * ncolors..];
    let red_mask = word(14);
    let mut pixels = Vec::new();
    for y in 0..height as usize {
        for xx in 0..width as usize {
            let p = &data[y * bytes_per_line + 4 * xx..][..4];
            let v = if byte_order == 0 {
                u32::from_le_bytes([p[0], p[1], p[2], p[3]])
            } else {
                u32::from_be_bytes([p[0], p[1], p[2], p[3]])
            };
            let (r, g, bl) = if red_mask == 0xff0000 {
                ((v >> 16) as u8, (v >> 8) as u8, v as u8)
            } else {
                (v as u8, (v >> 8) as u8, (v >> 16) as u8)
            };
            pixels.push([r, g, bl]);
        }
    }
    (width, height, pixels)
}

fn png_pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    (info.width, info.height, buf[..info.buffer_size()].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// `gpurt view ARGS` on the server `x`, its stdout and stderr piped.
fn spawn_view(x: &Xvfb, args: &[&std::ffi::OsStr]) -> Child {
    gpurt()
        .arg("view")
        .args(args)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Presses Escape in window `id` and waits for the view to exit: its status, stdout and stderr.
fn quit(x: &Xvfb, id: &str, mut view: Child) -> (std::process::ExitStatus, String, String) {
    x.run("xdotool", &["windowfocus", "--sync", id]);
    x.run("xdotool", &["key", "Escape"]);
    let start = Instant::now();
    let status = loop {
        if let Some(s) = view.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "Escape did not close the window");
        std::thread::sleep(Duration::from_millis(50));
    };
    let (mut stdout, mut stderr) = (String::new(), String::new());
    view.stdout.take().unwrap().read_to_string(&mut stdout).unwrap();
    view.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    (status, stdout, stderr)
}

fn wait_for_file(path: &Path, limit: Duration) {
    let start = Instant::now();
    while !path.is_file() {
        assert!(start.elapsed() < limit, "{} not written within {limit:?}", path.display());
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn the_window_converges_to_the_render_and_the_keys_do_what_they_say() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let size = ["--width", "96", "--height", "72", "--spp", "4"];
    let reference = dir.path().join("render.png");
    let status = gpurt().arg("render").args(size).arg("-q").arg("-o").arg(&reference).status().unwrap();
    assert!(status.success());
    let x = Xvfb::start();
    let saved: PathBuf = dir.path().join("saved.png");
    let mut args: Vec<&std::ffi::OsStr> = size.iter().map(std::ffi::OsStr::new).collect();
    args.extend([std::ffi::OsStr::new("-o"), saved.as_os_str()]);
    let mut view = spawn_view(&x, &args);
    let limit = Duration::from_secs(120);
    let id = x.window("4/4 samples", limit, &mut view);
    // What the window shows is the render's bytes.
    let want = png_pixels(&reference);
    assert_eq!(differing(&window_pixels(&x, &id), &want), 0, "the window's pixels differ from gpurt render's");
    x.run("xdotool", &["windowfocus", "--sync", &id]);
    // A drag orbits: the accumulation restarts (fewer samples), and converges again.
    x.run(
        "xdotool",
        &["mousemove", "--window", &id, "30", "36", "mousedown", "1", "mousemove", "--window", &id, "60", "36", "mouseup", "1"],
    );
    // (The events are handled within a pass or two; the title then counts the new samples.)
    std::thread::sleep(Duration::from_secs(1));
    let moved = x.window("4/4 samples", limit, &mut view);
    assert!(differing(&window_pixels(&x, &moved), &want) > 100, "the drag did not move the camera");
    // R resets the camera; S saves the converged image: gpurt render's bytes again.
    x.run("xdotool", &["key", "r"]);
    std::thread::sleep(Duration::from_secs(1));
    x.window("4/4 samples", limit, &mut view);
    x.run("xdotool", &["key", "s"]);
    wait_for_file(&saved, Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(differing(&png_pixels(&saved), &want), 0, "the saved image differs from gpurt render's");
    // 4 shows the depth of every pixel's ray tree (traced anew, with the diagnostics); 1 the
    // render again, the same bytes.
    x.run("xdotool", &["key", "4"]);
    let depth = x.window("showing depth .* 4/4 samples", limit, &mut view);
    assert!(differing(&window_pixels(&x, &depth), &want) > 100, "the depth image looks like the render");
    x.run("xdotool", &["key", "1"]);
    std::thread::sleep(Duration::from_secs(1));
    let back = x.window("^gpurt view: showcase . 4/4 samples", limit, &mut view);
    assert_eq!(differing(&window_pixels(&x, &back), &want), 0, "back from the depth image, the render differs");
    x.run("xdotool", &["key", "p"]);
    let (status, stdout, stderr) = quit(&x, &id, view);
    assert!(status.success(), "exit {status}: {stderr}");
    assert!(stdout.contains("[camera]\nposition = ") && stdout.contains("look_at = "), "P printed: {stdout}");
}

/// `gpurt render` of `scene` with `size`, as pixels.
fn render_pixels(scene: &Path, size: &[&str], out: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let status = gpurt().arg("render").arg(scene).args(size).arg("-q").arg("-o").arg(out).status().unwrap();
    assert!(status.success());
    png_pixels(out)
}

/// Waits until window `id` shows `want`; how long that took.
fn until_shown(x: &Xvfb, id: &str, want: &(u32, u32, Vec<[u8; 3]>), limit: Duration) -> Duration {
    let start = Instant::now();
    loop {
        let got = window_pixels(x, id);
        if (got.0, got.1) == (want.0, want.1) && differing(&got, want) == 0 {
            return start.elapsed();
        }
        assert!(start.elapsed() < limit, "the window did not show the edited scene within {limit:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn edits_show_live_and_a_broken_scene_keeps_the_last_image() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    let original = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sphere.toml")).unwrap();
    std::fs::write(&scene, &original).unwrap();
    let size = ["--width", "96", "--height", "72", "--spp", "2"];
    let x = Xvfb::start();
    let saved = dir.path().join("saved.png");
    let mut args: Vec<&std::ffi::OsStr> = vec![scene.as_os_str()];
    args.extend(size.iter().map(std::ffi::OsStr::new));
    args.extend([std::ffi::OsStr::new("-o"), saved.as_os_str()]);
    let mut view = spawn_view(&x, &args);
    let limit = Duration::from_secs(120);
    let id = x.window("2/2 samples", limit, &mut view);
    let reference = dir.path().join("reference.png");
    until_shown(&x, &id, &render_pixels(&scene, &size, &reference), Duration::from_secs(10));
    // An edit (written whole, then renamed over the scene, as editors save).
    let edit = |text: &str| {
        let tmp = dir.path().join("scene.toml.tmp");
        std::fs::write(&tmp, text).unwrap();
        std::fs::rename(&tmp, &scene).unwrap();
    };
    let red = original.replace("background = [0.02, 0.02, 0.03]", "background = [0.3, 0.1, 0.1]");
    assert_ne!(red, original);
    // What the edited scene renders, made beside it first, so the time below is the window's.
    let copy = dir.path().join("copy.toml");
    std::fs::write(&copy, &red).unwrap();
    let want = render_pixels(&copy, &size, &reference);
    let saved_at = Instant::now();
    edit(&red);
    until_shown(&x, &id, &want, Duration::from_secs(10));
    // Stated: an edit shows within 10 s (on lavapipe here, well under a second).
    eprintln!("the edit showed {:?} after the save", saved_at.elapsed());
    // Broken: the error in the title, with its line and column; the last image stays.
    edit(&red.replace("radius = 1.5", "radius = oops"));
    let broken = x.window("error: .*scene.toml:23:10", Duration::from_secs(10), &mut view);
    assert_eq!(broken, id);
    assert_eq!(differing(&window_pixels(&x, &id), &want), 0, "a broken edit changed the image");
    // Fixed: it renders again.
    edit(&red.replace("radius = 1.5", "radius = 1.0"));
    until_shown(&x, &id, &render_pixels(&scene, &size, &reference), Duration::from_secs(10));
    let (status, _, stderr) = quit(&x, &id, view);
    assert!(status.success(), "exit {status}: {stderr}");
    assert!(stderr.contains("scene.toml:23:10") && stderr.contains("the last good image stays"), "{stderr}");
}

/// The view's passes through a kept preparation (`Renderer::keep_prepared`) give the bytes a
/// fresh preparation gives, band by band and sample by sample, and a moved camera is prepared
/// anew (never the kept, stale one).
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn kept_preparations_render_what_fresh_ones_do() {
    use gpurt::tiles::Region;
    let fresh = gpurt::Renderer::gpu(gpurt::shader::ShaderSource::Embedded);
    let kept = gpurt::Renderer::gpu(gpurt::shader::ShaderSource::Embedded);
    kept.keep_prepared();
    let mut scene = gpurt::load_scene(Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes.toml"))).unwrap();
    (scene.render.width, scene.render.height, scene.render.samples) = (64, 48, 3);
    for turn in [0.0, 0.3] {
        scene.camera.position.x += turn;
        for sample in 0..3 {
            for (y0, y1) in [(0, 17), (17, 48)] {
                let opts = gpurt::RenderOptions {
                    sample_range: Some((sample, sample + 1)),
                    region: Some(Region { x0: 0, y0, x1: 64, y1 }),
                    ..Default::default()
                };
                let a = fresh.render(&scene, &opts, &mut |_, _| {}).unwrap().image;
                let b = kept.render(&scene, &opts, &mut |_, _| {}).unwrap().image;
                assert_eq!(a, b, "camera +{turn}, sample {sample}, rows {y0}..{y1}");
            }
        }
    }
}
