//! Rendering in pieces through the command line: tiles and regions assembled into the full image
//! equal a single render byte for byte (GPU and f64 reference), and assembly refuses gaps,
//! overlaps and tiles of other scenes or settings with exit 2, leaving no output.
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gpurt(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gpurt")).args(args).current_dir(dir).output().expect("run gpurt")
}

/// `single.exr` and `merged.exr` in `dir` agree to f32 rounding (sums grouped differently).
fn single_equals_merged_within_rounding(dir: &Path) {
    let (single, merged) =
        (gpurt::image_io::load(&dir.join("single.exr")).unwrap(), gpurt::image_io::load(&dir.join("merged.exr")).unwrap());
    for (s, m) in single.pixels.iter().zip(&merged.pixels) {
        for (x, y) in s.iter().zip(m) {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{s:?} vs {m:?}");
        }
    }
}

fn ok(o: Output, what: &str) {
    assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn gpu_expected() -> bool {
    !cfg!(gpurt_no_gpu)
}

fn showcase() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/showcase.toml").display().to_string()
}

/// The showcase at 40×30 on the f64 reference with `flags`, into `out`.
fn small(dir: &Path, flags: &[&str], out: &str) -> Output {
    let scene = showcase();
    let mut args = vec!["render", scene.as_str(), "-q", "--cpu", "--width", "40", "--height", "30"];
    args.extend(flags);
    args.extend(["-o", out]);
    gpurt(&args, dir)
}

/// Renders the showcase at 160×120 with 4 spp whole and as `pieces` (each a list of extra
/// flags), assembles the pieces and checks the bytes.
fn pieces_equal_the_whole(engine: &[&str], pieces: &[Vec<String>]) {
    pieces_equal_the_whole_with(&["--spp", "4"], engine, pieces);
}

/// `pieces_equal_the_whole` with these sampling flags.
fn pieces_equal_the_whole_with(sampling: &[&str], engine: &[&str], pieces: &[Vec<String>]) {
    pieces_of_equal_the_whole(&showcase(), sampling, engine, pieces);
}

/// `pieces_equal_the_whole_with` for `scene` (a path).
fn pieces_of_equal_the_whole(scene: &str, sampling: &[&str], engine: &[&str], pieces: &[Vec<String>]) {
    let dir = tempfile::tempdir().unwrap();
    let mut base = vec!["render", scene, "-q", "--width", "160", "--height", "120"];
    base.extend(sampling);
    let mut whole: Vec<&str> = base.to_vec();
    whole.extend(engine);
    whole.extend(["-o", "whole.png"]);
    ok(gpurt(&whole, dir.path()), "whole render");
    let mut names = Vec::new();
    for (i, flags) in pieces.iter().enumerate() {
        let name = format!("piece{i}.png");
        let mut args: Vec<&str> = base.to_vec();
        args.extend(engine);
        args.extend(flags.iter().map(String::as_str));
        args.extend(["-o", name.as_str()]);
        ok(gpurt(&args, dir.path()), &format!("piece {flags:?}"));
        names.push(name);
    }
    let mut args = vec!["assemble", "full.png"];
    args.extend(names.iter().map(String::as_str));
    ok(gpurt(&args, dir.path()), "assemble");
    let (a, b) = (std::fs::read(dir.path().join("whole.png")).unwrap(), std::fs::read(dir.path().join("full.png")).unwrap());
    assert!(a == b, "{engine:?} {sampling:?}: the assembled image differs from the single render");
}

#[test]
fn adaptive_tiles_and_regions_assemble_to_the_single_adaptive_render() {
    // Refinement looks at neighbours: tiles and odd regions must find the edges across their
    // borders as the whole render does (threshold 0.05 refines a good share of the showcase).
    let adaptive = ["--aa", "adaptive", "--aa-threshold", "0.05", "--spp-max", "9", "--spp-min", "4"];
    let centres = ["--aa", "adaptive", "--aa-threshold", "0.05", "--spp-max", "4"];
    let tiles: Vec<Vec<String>> = (0..5).map(|k| vec!["--tile".into(), format!("{k}/5")]).collect();
    let regions = ["0,0,100,50", "100,0,160,50", "0,50,37,120", "37,50,160,120"];
    let regions: Vec<Vec<String>> = regions.iter().map(|r| vec!["--region".into(), r.to_string()]).collect();
    pieces_equal_the_whole_with(&adaptive, &["--cpu"], &tiles);
    pieces_equal_the_whole_with(&centres, &["--cpu"], &regions);
    if gpu_expected() {
        pieces_equal_the_whole_with(&adaptive, &[], &regions);
        pieces_equal_the_whole_with(&centres, &[], &tiles);
    }
}

/// A scene with every effect a sample's place decides (a thin lens, an environment, filtered
/// glass shadows, area lights): `scenes/environment.toml` through a lens, its point light a
/// rectangle and a globe beside it, written into `dir`.
fn effects_scene(dir: &Path) -> String {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(repo.join("scenes/environment.toml")).unwrap();
    let globe = repo.join("scenes/textures/globe.png").display().to_string();
    let text = text
        .replace("environment = \"textures/globe.png\"", &format!("environment = {globe:?}\nglass_shadows = \"filter\""))
        .replace("fov = 60.0", "fov = 60.0\naperture = 0.08\nfocus_distance = 4.0")
        .replace(
            "position = [-3.0, 5.0, -3.0]",
            "center = [-3.0, 5.0, -3.0]\nsize = [1.5, 1.0]\nlight_samples = 2\n[[lights]]\ncenter = [3.0, 4.0, -2.0]\nradius = 0.5",
        );
    assert!(text.contains("aperture") && text.contains("glass_shadows") && text.contains("light_samples"));
    let path = dir.join("effects.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Depth of field, an environment, filtered glass shadows and area lights keep the pieces
/// whole: tiles and adaptive regions assemble to the single render byte for byte, on both
/// engines.
#[test]
fn tiles_of_the_sampled_effects_assemble_to_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let scene = effects_scene(dir.path());
    let tiles: Vec<Vec<String>> = (0..3).map(|k| vec!["--tile".into(), format!("{k}/3")]).collect();
    let regions = ["0,0,100,50", "100,0,160,50", "0,50,160,120"];
    let regions: Vec<Vec<String>> = regions.iter().map(|r| vec!["--region".into(), r.to_string()]).collect();
    let adaptive = ["--aa", "adaptive", "--aa-threshold", "0.05", "--spp-max", "9", "--spp-min", "4"];
    pieces_of_equal_the_whole(&scene, &["--spp", "4"], &["--cpu"], &tiles);
    if gpu_expected() {
        pieces_of_equal_the_whole(&scene, &["--spp", "4"], &[], &tiles);
        pieces_of_equal_the_whole(&scene, &adaptive, &[], &regions);
    }
}

/// The same scene's sample partials merge to its single render within f32 rounding.
#[test]
fn partials_of_the_sampled_effects_merge_to_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let scene = effects_scene(dir.path());
    let engine: &[&str] = if gpu_expected() { &[] } else { &["--cpu"] };
    let render = |extra: &[&str], out: &str| {
        let mut args = vec!["render", scene.as_str(), "-q", "--width", "48", "--height", "36", "--spp", "9"];
        args.extend(engine);
        args.extend(extra);
        args.extend(["-o", out]);
        ok(gpurt(&args, dir.path()), out);
    };
    render(&[], "single.exr");
    render(&["--sample-range", "0..4"], "a.exr");
    render(&["--sample-range", "4..9"], "b.exr");
    ok(gpurt(&["merge", "merged.exr", "b.exr", "a.exr"], dir.path()), "merge");
    single_equals_merged_within_rounding(dir.path());
}

#[test]
fn eight_tiles_assemble_to_the_single_render_byte_for_byte() {
    let tiles: Vec<Vec<String>> = (0..8).map(|k| vec!["--tile".into(), format!("{k}/8")]).collect();
    pieces_equal_the_whole(&["--cpu"], &tiles);
    if gpu_expected() {
        pieces_equal_the_whole(&[], &tiles);
    }
}

#[test]
fn regions_of_any_shape_assemble_to_the_single_render() {
    // Four quadrants of unequal size, the lower ones split at an odd column.
    let regions = ["0,0,100,50", "100,0,160,50", "0,50,37,120", "37,50,160,120"];
    let pieces: Vec<Vec<String>> = regions.iter().map(|r| vec!["--region".into(), r.to_string()]).collect();
    if gpu_expected() {
        pieces_equal_the_whole(&[], &pieces);
    } else {
        pieces_equal_the_whole(&["--cpu"], &pieces);
    }
}

#[test]
fn assembly_refuses_gaps_overlaps_and_strangers() {
    let dir = tempfile::tempdir().unwrap();
    let render = |flags: &[&str], out: &str| ok(small(dir.path(), flags, out), out);
    render(&["--tile", "0/2"], "t0.png");
    render(&["--tile", "1/2"], "t1.png");
    render(&["--region", "0,10,40,30"], "low.png");
    render(&["--tile", "1/2", "--spp", "4"], "t1_4spp.png");
    render(&[], "whole.png");
    let texture = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/textures/checker.png");
    std::fs::copy(texture, dir.path().join("foreign.png")).unwrap();
    for (tiles, needle) in [
        (&["t0.png"][..], "600 pixels uncovered"),
        (&["t0.png", "low.png"][..], "overlap"),
        (&["t0.png", "t1_4spp.png"][..], "stamp"),
        (&["t0.png", "foreign.png"][..], "not a gpurt tile"),
        (&["whole.png", "t1.png"][..], "overlap"),
        (&["t0.png", "nothing.png"][..], "nothing.png"),
    ] {
        let mut args = vec!["assemble", "out.png"];
        args.extend(tiles);
        let o = gpurt(&args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{tiles:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{tiles:?}: {}", stderr(&o));
        assert!(!dir.path().join("out.png").exists(), "{tiles:?}");
    }
    // A whole render is a tile covering everything; an assembled output may not replace a tile.
    ok(gpurt(&["assemble", "again.png", "whole.png"], dir.path()), "assemble of one whole image");
    assert_eq!(std::fs::read(dir.path().join("again.png")).unwrap(), std::fs::read(dir.path().join("whole.png")).unwrap());
    let o = gpurt(&["assemble", "t0.png", "t0.png", "t1.png"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for (flags, needle) in [
        (&["--tile", "2/2"][..], "--tile"),
        (&["--tile", "0/31"][..], "at most 30"),
        (&["--region", "0,0,41,30"][..], "outside"),
        (&["--region", "0,0,40"][..], "x0,y0,x1,y1"),
        (&["--tile", "0/2", "--aov", "depth"][..], "--aov"),
    ] {
        let o = small(dir.path(), flags, "t.png");
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{flags:?}: {}", stderr(&o));
    }
}

/// The JSON lines of a `--progress jsonl` run.
fn events(o: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn farm_flags_report_json_lines_and_skip_what_is_done() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str], out: &str| {
        let mut flags = vec!["--progress", "jsonl"];
        flags.extend(extra);
        small(dir.path(), &flags, out)
    };
    let o = run(&["--tile", "1/3", "--skip-existing"], "t.png");
    assert!(o.status.success(), "{}", stderr(&o));
    let ev = events(&o);
    let kinds: Vec<&str> = ev.iter().map(|e| e["event"].as_str().unwrap()).collect();
    assert_eq!(kinds.first(), Some(&"started"));
    assert_eq!(kinds.last(), Some(&"done"));
    assert_eq!(ev[0]["region"], serde_json::json!([0, 10, 40, 20]));
    let bytes = std::fs::read(dir.path().join("t.png")).unwrap();
    use sha2::Digest;
    assert_eq!(ev.last().unwrap()["sha256"], gpurt::tiles::hex(&sha2::Sha256::digest(&bytes)));
    // The same tile again is skipped and left alone; other settings render anew.
    let o = run(&["--tile", "1/3", "--skip-existing"], "t.png");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(events(&o).iter().map(|e| e["event"].as_str().unwrap()).collect::<Vec<_>>(), ["skipped"]);
    assert_eq!(std::fs::read(dir.path().join("t.png")).unwrap(), bytes);
    // A truncated copy (a node killed while copying it back) keeps its header and stamp, but is
    // rendered again: skipping it left a tile set that could never assemble.
    for (name, format) in [("t.png", "png"), ("t.exr", "exr")] {
        if format == "exr" {
            assert!(run(&["--tile", "1/3"], name).status.success());
        }
        let whole = std::fs::read(dir.path().join(name)).unwrap();
        std::fs::write(dir.path().join(name), &whole[..whole.len() * 3 / 4]).unwrap();
        let o = run(&["--tile", "1/3", "--skip-existing"], name);
        assert_eq!(events(&o).last().unwrap()["event"], "done", "{name}: {}", stderr(&o));
        assert_eq!(std::fs::read(dir.path().join(name)).unwrap(), whole, "{name}");
    }
    let o = run(&["--tile", "1/3", "--spp", "4", "--skip-existing"], "t.png");
    assert_eq!(events(&o).last().unwrap()["event"], "done", "{}", stderr(&o));
    assert_ne!(std::fs::read(dir.path().join("t.png")).unwrap(), bytes);
    // Bad input: exit 2, and the farm hears it too.
    for bad in [&["--tile", "3/3"][..], &["--region", "0,0,41,30"][..]] {
        let o = run(bad, "u.png");
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        let last = events(&o).pop().unwrap();
        assert_eq!((last["event"].as_str(), last["exit_code"].as_i64()), (Some("error"), Some(2)), "{bad:?}");
    }
}

#[test]
fn merged_partials_equal_the_single_render_within_rounding() {
    let dir = tempfile::tempdir().unwrap();
    let scene = showcase();
    let render = |extra: &[&str], out: &str| {
        let spp = if extra.contains(&"16") { "16" } else { "9" };
        let mut args = vec!["render", scene.as_str(), "-q", "--cpu", "--width", "48", "--height", "36", "--spp", spp];
        args.extend(extra.iter().filter(|a| **a != "16" && **a != "--spp"));
        args.extend(["-o", out]);
        gpurt(&args, dir.path())
    };
    ok(render(&[], "single.exr"), "single render");
    for (range, out) in [("0..2", "a.exr"), ("2..7", "b.exr"), ("7..9", "c.exr"), ("2..5", "overlap.exr")] {
        ok(render(&["--sample-range", range], out), range);
    }
    ok(render(&["--sample-range", "0..2", "--spp", "16"], "other.exr"), "a partial of another pattern");
    ok(render(&["--tile", "0/2", "--sample-range", "0..2"], "tile_part.exr"), "a partial of a tile");
    ok(gpurt(&["merge", "merged.exr", "c.exr", "a.exr", "b.exr"], dir.path()), "merge");
    // f32 sums grouped differently from the single render's running sum: equal to rounding.
    single_equals_merged_within_rounding(dir.path());
    for (parts, needle) in [
        (&["a.exr", "c.exr"][..], "expected 2"),
        (&["a.exr", "b.exr"][..], "samples 7..9 are missing"),
        (&["a.exr", "b.exr", "overlap.exr", "c.exr"][..], "expected 7"),
        (&["a.exr", "other.exr"][..], "stamp"),
        (&["tile_part.exr", "b.exr"][..], "region"),
        (&["single.exr", "a.exr"][..], "not a partial"),
    ] {
        let mut args = vec!["merge", "out.exr"];
        args.extend(parts);
        let o = gpurt(&args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{parts:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{parts:?}: {}", stderr(&o));
        assert!(!dir.path().join("out.exr").exists());
    }
    let o = gpurt(&["assemble", "out.png", "a.exr"], dir.path());
    assert!(o.status.code() == Some(2) && stderr(&o).contains("gpurt merge"), "{}", stderr(&o));
    let o = render(&["--sample-range", "0..2"], "partial.png");
    assert!(o.status.code() == Some(2) && stderr(&o).contains(".exr"), "{}", stderr(&o));
    let o = render(&["--sample-range", "3..10"], "bad.exr");
    assert!(o.status.code() == Some(2) && stderr(&o).contains("0..9"), "{}", stderr(&o));
}

/// More partials than a merge opens at once (`MERGE_OPEN_MAX`) merge under a small open-file
/// limit (600 under `ulimit -n 256` failed), to the bytes of one running f32 sum in sample order.
#[cfg(unix)]
#[test]
fn many_partials_merge_under_a_small_open_file_limit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = showcase();
    let n = gpurt::image_io::MERGE_OPEN_MAX + 6;
    let spp = n.to_string();
    let mut names = Vec::new();
    for k in 0..n {
        let (range, out) = (format!("{k}..{}", k + 1), format!("p{k}.exr"));
        let args = ["render", scene.as_str(), "-q", "--cpu", "--width", "12", "--height", "8", "--spp", &spp];
        ok(gpurt(&[&args[..], &["--sample-range", &range, "-o", &out]].concat(), dir.path()), &out);
        names.push(out);
    }
    names.reverse(); // any order: merge sorts them by their samples
    let bin = env!("CARGO_BIN_EXE_gpurt");
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -n 40 && exec \"$0\" merge merged.exr {}", names.join(" ")))
        .arg(bin)
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let load = |name: &str| gpurt::image_io::load(&dir.path().join(name)).unwrap();
    let mut sum = load("p0.exr");
    for k in 1..n {
        let part = load(&format!("p{k}.exr"));
        sum.pixels.iter_mut().zip(&part.pixels).for_each(|(a, b)| (0..3).for_each(|c| a[c] += b[c]));
    }
    assert!(load("merged.exr").pixels == sum.pixels, "the merged sums differ from one running sum");
}

/// `compare` reads a tile as its region (an EXR tile was read as a full image padded with zeros,
/// exit 0, where the PNG tile was a size error): against the same crop of the full render, or a
/// tile of the same region; anything else is exit 2 naming both.
#[test]
fn compare_puts_a_tile_on_its_region() {
    let dir = tempfile::tempdir().unwrap();
    let render = |flags: &[&str], out: &str| ok(small(dir.path(), flags, out), out);
    render(&[], "whole.exr");
    render(&["--region", "17,12,40,30"], "right.exr");
    render(&["--region", "17,12,40,30"], "right.png");
    render(&["--region", "0,0,40,12"], "top.exr");
    let compare = |a: &str, b: &str| gpurt(&["compare", a, b, "--json"], dir.path());
    for (a, b) in [("right.exr", "whole.exr"), ("whole.exr", "right.exr"), ("right.png", "right.exr")] {
        let o = compare(a, b);
        assert_eq!(o.status.code(), Some(0), "{a} {b}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let limit = if a.ends_with(".png") { 0.02 } else { 0.0 };
        assert!(v["flip_mean"].as_f64().unwrap() <= limit, "{a} {b}: {v}");
    }
    let o = compare("right.exr", "top.exr");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("right.exr holds region") && stderr(&o).contains("top.exr region"), "{}", stderr(&o));
}

/// The pixel limit is on what one process renders, not the whole image: a tile of a 65536 × 8192
/// panorama (2^29 pixels, twice the limit) renders, and its header reads back; the whole
/// panorama in one process is refused with the advice to tile it.
#[test]
fn a_panorama_beyond_the_pixel_limit_renders_as_tiles() {
    let dir = tempfile::tempdir().unwrap();
    let scene = showcase();
    let big = ["render", scene.as_str(), "-q", "--cpu", "--width", "65536", "--height", "8192"];
    ok(gpurt(&[&big[..], &["--region", "32768,4096,32800,4120", "-o", "t.png"]].concat(), dir.path()), "a tile");
    let info = gpurt::image_io::read_tile_info(&dir.path().join("t.png")).unwrap();
    assert_eq!((info.width, info.height, info.region.width(), info.region.height()), (65536, 8192, 32, 24));
    let o = gpurt(&[&big[..], &["-o", "whole.png"]].concat(), dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("in one render") && stderr(&o).contains("--tile"), "{}", stderr(&o));
}

#[test]
fn exr_tiles_hold_their_data_window_and_assemble_with_png_ones() {
    let dir = tempfile::tempdir().unwrap();
    let render = |flags: &[&str], out: &str| ok(small(dir.path(), flags, out), out);
    render(&[], "whole.png");
    render(&["--region", "0,0,40,12"], "top.exr");
    render(&["--region", "0,12,17,30"], "left.png");
    render(&["--region", "17,12,40,30"], "right.exr");
    let (info, tile) = gpurt::image_io::load_tile(&dir.path().join("right.exr")).unwrap();
    assert_eq!((info.region.x0, info.region.y0, tile.width, tile.height, info.width), (17, 12, 23, 18, 40));
    ok(gpurt(&["assemble", "full.png", "right.exr", "top.exr", "left.png"], dir.path()), "assemble");
    assert_eq!(std::fs::read(dir.path().join("full.png")).unwrap(), std::fs::read(dir.path().join("whole.png")).unwrap());
}

/// A black 2×2 PNG carrying `chunks` as text chunks, in order (keys may repeat).
fn crafted_png(path: &Path, chunks: &[(&str, &str)]) {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, 2, 2);
    encoder.set_color(png::ColorType::Rgb);
    for (k, v) in chunks {
        encoder.add_text_chunk(k.to_string(), v.to_string()).unwrap();
    }
    let mut writer = encoder.write_header().unwrap();
    writer.write_image_data(&[0; 12]).unwrap();
    writer.finish().unwrap();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn hostile_pieces_exit_2_without_blocking_or_allocating() {
    let dir = tempfile::tempdir().unwrap();
    ok(small(dir.path(), &["--tile", "0/2"], "t0.png"), "t0");
    // A FIFO among the tiles is refused, never opened (it would block).
    #[cfg(unix)]
    {
        let fifo = dir.path().join("fifo.png");
        assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let o = gpurt(&["assemble", "out.png", "t0.png", "fifo.png"], dir.path());
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    }
    // A tile whose header claims an absurd image is refused from the header.
    crafted_png(
        &dir.path().join("huge.png"),
        &[("gpurt:region", "0,0,2,2"), ("gpurt:image", "4000000000,4000000000"), ("gpurt:stamp", "x")],
    );
    let o = gpurt(&["assemble", "out.png", "huge.png"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("gpurt:image"), "{}", stderr(&o));
    assert!(!dir.path().join("out.png").exists());
    // Crafted chunks: a key twice, a sample range that is none, a partial's samples in a PNG.
    let crafted = |chunks: &[(&str, &str)]| {
        crafted_png(&dir.path().join("crafted.png"), chunks);
        gpurt::image_io::read_tile_info(&dir.path().join("crafted.png")).map(|_| ()).unwrap_err().to_string()
    };
    let base = [("gpurt:region", "0,0,2,2"), ("gpurt:image", "2,2"), ("gpurt:stamp", "x")];
    let twice = crafted(&[&base[..], &[("gpurt:region", "0,0,1,1")]].concat());
    assert!(twice.contains("`gpurt:region` is given twice"), "{twice}");
    for samples in ["1,2,9", "1,2,0"] {
        let e = crafted(&[&base[..], &[("gpurt:samples", samples)]].concat());
        assert!(e.contains("partials are EXR files"), "{e}");
    }
}

#[test]
fn the_f64_reference_reports_its_progress_too() {
    // `--cpu` printed no progress at all; a tile of it renders a list of pixels in runs of 64.
    let dir = tempfile::tempdir().unwrap();
    // (`small` renders with `--cpu`.)
    for (extra, total) in [(&[][..], 30), (&["--tile", "1/3"][..], 7)] {
        let mut flags = vec!["--progress", "jsonl"];
        flags.extend(extra);
        let o = small(dir.path(), &flags, "c.png");
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
        let progress: Vec<_> = events(&o).into_iter().filter(|e| e["event"] == "progress").collect();
        assert_eq!(
            progress.last().map(|e| (&e["done"], &e["total"])),
            Some((&total.into(), &total.into())),
            "{extra:?}: {progress:?}"
        );
    }
}
