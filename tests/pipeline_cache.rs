//! gpurt's pipeline cache across processes: the same bytes with it, damaged files ignored with a note, concurrent writers leaving a valid file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SCENE: &str = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n[render]\nwidth = 40\nheight = 30\n[materials.m]\ntype = \"phong\"\ncolor = [0.9, 0.4, 0.2]\n[[spheres]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n[[lights]]\nposition = [3, 4, -5]\n";

fn gpu_expected() -> bool {
    !cfg!(gpurt_no_gpu)
}

/// `gpurt render s.toml -o OUT --stats-json` with its own pipeline cache folder and Mesa's disk
/// cache off (so every process compiles, as in a fresh container).
fn render(dir: &Path, out: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gpurt"))
        .args(["render", "s.toml", "-o", out, "--stats-json"])
        .env("GPURT_CACHE_DIR", dir.join("cache"))
        .env("MESA_SHADER_CACHE_DISABLE", "true")
        .current_dir(dir)
        .output()
        .expect("run gpurt")
}

fn stats(o: &Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON line")
}

fn cache_files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir.join("cache")) else { return Vec::new() };
    let mut files: Vec<PathBuf> = entries.map(|e| e.expect("a folder entry").path()).collect();
    files.sort();
    files
}

fn setup() -> Option<tempfile::TempDir> {
    if !gpu_expected() {
        eprintln!("GPURT_NO_GPU=1: skipping GPU test");
        return None;
    }
    let dir = tempfile::tempdir().expect("a temporary folder");
    std::fs::write(dir.path().join("s.toml"), SCENE).expect("the scene written");
    Some(dir)
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn a_second_process_uses_the_cache_and_gives_the_same_bytes() {
    let Some(dir) = setup() else { return };
    let first = stats(&render(dir.path(), "a.exr"));
    let supported = first["pipeline_cache"] != "unsupported";
    if supported {
        assert_eq!(first["pipeline_cache"], "miss", "{first}");
        assert_eq!(cache_files(dir.path()).len(), 1, "one file for the one variant");
    }
    let second = stats(&render(dir.path(), "b.exr"));
    if supported {
        assert_eq!(second["pipeline_cache"], "hit", "{second}");
    }
    let bytes = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    assert!(bytes("a.exr") == bytes("b.exr"), "the cached kernel renders other bytes");
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn truncated_foreign_and_garbage_files_are_ignored_with_a_note() {
    let Some(dir) = setup() else { return };
    let reference = stats(&render(dir.path(), "ref.exr"));
    if reference["pipeline_cache"] == "unsupported" {
        return;
    }
    let [file] = &cache_files(dir.path())[..] else { panic!("one cache file") };
    let whole = std::fs::read(file).unwrap();
    let mut foreign = whole.clone();
    foreign[20] ^= 0x20; // a byte of the key: made for another adapter or variant
    let mut flipped = whole.clone();
    *flipped.last_mut().unwrap() ^= 1;
    for (what, bytes) in [
        ("truncated", whole[..whole.len() / 2].to_vec()),
        ("empty", Vec::new()),
        ("foreign", foreign),
        ("flipped", flipped),
        ("garbage", b"\x89PNG\r\n\x1a\nnot a pipeline cache at all".to_vec()),
    ] {
        std::fs::write(file, &bytes).unwrap();
        let o = render(dir.path(), "x.exr");
        let s = stats(&o);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(s["pipeline_cache"], "miss", "{what}: {s}");
        assert!(err.contains("note: pipeline cache") && err.contains("ignored"), "{what}: {err}");
        let same = std::fs::read(dir.path().join("x.exr")).unwrap() == std::fs::read(dir.path().join("ref.exr")).unwrap();
        assert!(same, "{what}: other bytes");
        // The damaged file was replaced by a whole one.
        assert_eq!(stats(&render(dir.path(), "y.exr"))["pipeline_cache"], "hit", "{what}");
    }
}

#[test]
#[cfg_attr(gpurt_no_gpu, ignore = "needs a GPU (GPURT_NO_GPU=1)")]
fn renders_writing_the_cache_at_once_leave_a_valid_file() {
    let Some(dir) = setup() else { return };
    let d = dir.path().to_path_buf();
    let runs: Vec<_> = (0..3)
        .map(|i| {
            let d = d.clone();
            std::thread::spawn(move || render(&d, &format!("p{i}.exr")))
        })
        .collect();
    let outputs: Vec<Output> = runs.into_iter().map(|t| t.join().unwrap()).collect();
    let supported = outputs.iter().map(stats).all(|s| s["pipeline_cache"] != "unsupported");
    if !supported {
        return;
    }
    let files = cache_files(dir.path());
    assert_eq!(files.len(), 1, "no temporary file is left: {files:?}");
    let o = render(dir.path(), "after.exr");
    assert_eq!(stats(&o)["pipeline_cache"], "hit");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("note:"), "{}", String::from_utf8_lossy(&o.stderr));
}
