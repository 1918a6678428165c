//! `gpurt watch` end to end: shader and scene edits re-render, broken edits keep the last good
//! image and the process alive, fixes resume, save bursts render once, Ctrl-C exits cleanly, and
//! no input is ever overwritten.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

const SCENE: &str = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[render]\nwidth = 32\nheight = 24\n[[lights]]\nposition = [-3, 3, -3]\n[materials.m]\ntype = \"phong\"\ncolor = [0.8, 0.4, 0.2]\n[[spheres]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n";
const AMBIENT: &str = "var c = mat.ka * base * params.ambient;";
/// Long enough for a cold LLVM compile on a loaded 2-core CI machine; events end waits early.
const WAIT: Duration = Duration::from_secs(60);

struct Watch {
    child: Child,
    lines: Receiver<(bool, String)>,
    seen: Vec<String>,
}

impl Watch {
    fn start(dir: &Path) -> Watch {
        Watch::start_with(dir, &["watch", "scene.toml", "-o", "out.png", "--shaders", "shaders"])
    }

    fn start_with(dir: &Path, args: &[&str]) -> Watch {
        let mut child = Command::new(env!("CARGO_BIN_EXE_gpurt"))
            .args(args)
            .current_dir(dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start gpurt watch");
        let (tx, lines) = channel();
        let out = child.stdout.take().unwrap();
        let err = child.stderr.take().unwrap();
        let tx_err = tx.clone();
        std::thread::spawn(move || BufReader::new(out).lines().map_while(Result::ok).for_each(|l| drop(tx.send((true, l)))));
        std::thread::spawn(move || BufReader::new(err).lines().map_while(Result::ok).for_each(|l| drop(tx_err.send((false, l)))));
        Watch { child, lines, seen: Vec::new() }
    }

    /// The next line (stdout if `stdout`) containing `needle`, waiting at most WAIT.
    fn expect(&mut self, stdout: bool, needle: &str) -> String {
        let deadline = Instant::now() + WAIT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok((is_out, line)) => {
                    self.seen.push(line.clone());
                    if is_out == stdout && line.contains(needle) {
                        return line;
                    }
                }
                Err(_) => panic!("no line with {needle:?} within {WAIT:?}; output so far:\n{}", self.seen.join("\n")),
            }
        }
    }
}

impl Watch {
    /// Sends `signal` (`-INT`, `-TERM`) and waits at most WAIT for the exit code.
    fn stop(&mut self, signal: &str) -> Option<i32> {
        assert!(Command::new("kill").args([signal, &self.child.id().to_string()]).status().unwrap().success());
        let deadline = Instant::now() + WAIT;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status.code();
            }
            assert!(Instant::now() < deadline, "gpurt watch did not exit after kill {signal}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn replace_in(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{from:?} not in {}", path.display());
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

/// Saves like many editors do: write a temporary file, then rename it over the original.
fn save_by_rename(path: &Path, text: &str) {
    let tmp = path.with_extension("swp");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn watch_rerenders_survives_errors_and_exits_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let shaders = dir.path().join("shaders");
    std::fs::create_dir(&shaders).unwrap();
    for (name, text) in gpurt::shader::EMBEDDED {
        std::fs::write(shaders.join(name), text).unwrap();
    }
    std::fs::write(dir.path().join("scene.toml"), SCENE).unwrap();
    let out = dir.path().join("out.png");
    let shade = shaders.join("shade.wgsl");
    let scene = dir.path().join("scene.toml");

    let mut w = Watch::start(dir.path());
    w.expect(true, "rendered out.png (initial)");
    let first = std::fs::read(&out).unwrap();

    // A shader constant changes the image.
    replace_in(&shade, AMBIENT, "var c = 3.0 * mat.ka * base * params.ambient;");
    let line = w.expect(true, "shade.wgsl changed");
    assert!(line.contains("pipeline") && line.contains("render"), "{line}");
    let brighter = std::fs::read(&out).unwrap();
    assert_ne!(first, brighter, "the shader edit must change the image");

    // A syntax error names the file and line; the image stays; the process stays alive.
    replace_in(&shade, "var c = 3.0 * mat.ka", "var c = 3.0 * * mat.ka");
    let bad_line = std::fs::read_to_string(&shade).unwrap().lines().position(|l| l.contains("3.0 * * mat.ka")).unwrap() + 1;
    let err = w.expect(false, "error:");
    assert!(err.contains(&format!("shade.wgsl:{bad_line}:")), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), brighter, "a broken shader must not touch the image");

    // While the shader is broken, scene edits render with the last good pipeline.
    replace_in(&scene, "radius = 1", "radius = 0.9");
    w.expect(true, "scene.toml changed");
    assert_ne!(std::fs::read(&out).unwrap(), brighter, "the scene edit must render");
    replace_in(&scene, "radius = 0.9", "radius = 1");
    w.expect(true, "scene.toml changed");
    assert_eq!(std::fs::read(&out).unwrap(), brighter);

    // Fixing it resumes rendering (back to the unmodified shader: the first image again).
    replace_in(&shade, "var c = 3.0 * * mat.ka * base * params.ambient;", AMBIENT);
    w.expect(true, "shade.wgsl changed");
    assert_eq!(std::fs::read(&out).unwrap(), first);

    // A broken scene keeps the last good scene and image; a fix renders the new scene.
    replace_in(&scene, "radius = 1", "radius = -1");
    let err = w.expect(false, "error:");
    assert!(err.contains("scene.toml:") && err.contains("radius"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), first);
    replace_in(&scene, "radius = -1", "radius = 0.5");
    w.expect(true, "scene.toml changed");
    let smaller = std::fs::read(&out).unwrap();
    assert_ne!(smaller, first);

    // A burst of editor saves is one render: the next render line after the burst is the
    // sentinel edit's, not a second one of the burst.
    let text = std::fs::read_to_string(&scene).unwrap();
    for k in 0..5 {
        save_by_rename(&scene, &text.replace("radius = 0.5", &format!("radius = 0.6{k}")));
    }
    w.expect(true, "scene.toml changed");
    replace_in(&shade, AMBIENT, "var c = 2.0 * mat.ka * base * params.ambient;");
    let next = w.expect(true, "changed");
    assert!(next.contains("shade.wgsl changed"), "the burst rendered more than once: {next}");

    // Ctrl-C exits 130 (as render does) and leaves a complete image.
    assert_eq!(w.stop("-INT"), Some(130));
    w.expect(false, "stopped");
    let img = gpurt::image_io::load(&out).unwrap();
    assert_eq!((img.width, img.height), (32, 24));
}

/// Watch applies render's output checks: an output that is one of the scene's textures is exit 2
/// at the start (it was overwritten), and a scene edited to read its own output keeps the file
/// unchanged with an error; SIGTERM exits 143 and leaves no temporary file.
#[cfg(unix)]
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn watch_never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    image::RgbImage::from_pixel(2, 2, image::Rgb([10, 200, 30])).save(d.join("tex.png")).unwrap();
    let tex = std::fs::read(d.join("tex.png")).unwrap();
    let textured = |file: &str| {
        format!("{}[textures]\nt = \"{file}\"\n", SCENE.replace("type = \"phong\"\n", "type = \"phong\"\ntexture = \"t\"\n"))
    };
    std::fs::write(d.join("scene.toml"), textured("tex.png")).unwrap();
    let o =
        Command::new(env!("CARGO_BIN_EXE_gpurt")).args(["watch", "scene.toml", "-o", "tex.png"]).current_dir(d).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("tex.png: refused as an output: it is an input of this command"), "{err}");
    assert_eq!(std::fs::read(d.join("tex.png")).unwrap(), tex);

    let mut w = Watch::start_with(d, &["watch", "scene.toml", "-o", "out.png"]);
    w.expect(true, "rendered out.png (initial)");
    let first = std::fs::read(d.join("out.png")).unwrap();
    std::fs::write(d.join("scene.toml"), textured("out.png")).unwrap();
    let err = w.expect(false, "error:");
    assert!(err.contains("is an input of this command"), "{err}");
    assert_eq!(std::fs::read(d.join("out.png")).unwrap(), first);
    assert_eq!(w.stop("-TERM"), Some(143));
    let left: Vec<String> =
        std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!left.iter().any(|n| n.ends_with(".tmp")), "{left:?}");
}

/// A scene that is missing or no regular file at the start is exit 2 (no message about an image
/// that was never written); a FIFO never blocks the reader.
#[cfg(unix)]
#[test]
fn watch_refuses_a_missing_or_irregular_scene_at_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt")).args(["watch", "nonexist.toml"]).current_dir(dir.path()).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("nonexist.toml: scene file: cannot read") && !err.contains("last good image"), "{err}");
    assert!(Command::new("mkfifo").arg(dir.path().join("pipe.toml")).status().unwrap().success());
    let o = Command::new(env!("CARGO_BIN_EXE_gpurt")).args(["watch", "pipe.toml"]).current_dir(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The scene's folder deleted and made again: the watch keeps following the path.
#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn watch_follows_a_folder_deleted_and_recreated() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(sub.join("scene.toml"), SCENE).unwrap();
    let mut w = Watch::start_with(dir.path(), &["watch", "sub/scene.toml", "-o", "out.png"]);
    w.expect(true, "rendered out.png (initial)");
    let first = std::fs::read(dir.path().join("out.png")).unwrap();
    std::fs::remove_dir_all(&sub).unwrap();
    // The scene is gone for now: an error, the last image stays.
    w.expect(false, "error:");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(sub.join("scene.toml"), SCENE.replace("radius = 1", "radius = 0.5")).unwrap();
    w.expect(true, "changed");
    // Watched again: a later edit in the new folder is seen too.
    std::fs::write(sub.join("scene.toml"), SCENE.replace("radius = 1", "radius = 0.7")).unwrap();
    let deadline = Instant::now() + WAIT;
    loop {
        let line = w.expect(true, "changed");
        let now = std::fs::read(dir.path().join("out.png")).unwrap();
        if now != first && line.contains("scene.toml") {
            break;
        }
        assert!(Instant::now() < deadline, "no render of the edit in the recreated folder");
    }
}
