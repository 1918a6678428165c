//! CPU-only scene tests: every committed scene parses, and every kind of bad input gets a clear,
//! located error.

use glam::DVec3;
use gpurt::scene::{load_file, parse, Assets, LightKind, SceneError};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_committed_scene_parses() {
    let mut n = 0;
    for dir in ["scenes", "scenes/hard"] {
        for entry in std::fs::read_dir(repo().join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let scene = load_file(&path).unwrap_or_else(|e| panic!("{e}"));
                // A committed scene is an example: only the hard case built to be warned of warns.
                if !path.ends_with("hard/degenerate_lights.toml") {
                    assert!(scene.warnings.is_empty(), "{}: {:?}", path.display(), scene.warnings);
                }
                n += 1;
            }
        }
    }
    assert!(n >= 23, "{n} scenes");
}

/// The TOML blocks of a Markdown file.
fn toml_blocks(markdown: &str) -> Vec<String> {
    markdown.split("```toml\n").skip(1).map(|b| b.split("```").next().unwrap_or_default().to_string()).collect()
}

#[test]
fn the_documented_scenes_load_without_warnings() {
    // README's short scene and the reference's full one, read as a user would save them: in
    // scenes/, beside the committed textures.
    let mut n = 0;
    for doc in ["README.md", "docs/scene-format.md"] {
        // Whole scenes only (a fragment such as the `[[meshes]]` entry has no camera).
        for text in
            toml_blocks(&std::fs::read_to_string(repo().join(doc)).unwrap()).into_iter().filter(|t| t.contains("[camera]"))
        {
            let assets = gpurt::scene::Assets::Dir(repo().join("scenes"));
            let scene = gpurt::scene::parse(&text, doc, &assets).unwrap_or_else(|e| panic!("{doc}: {e}"));
            assert!(scene.warnings.is_empty(), "{doc}: {:?}", scene.warnings);
            n += 1;
        }
    }
    assert!(n >= 2, "{n} documented scenes");
}

#[test]
fn embedded_showcase_is_the_committed_file() {
    let embedded = gpurt::scene::showcase().unwrap();
    let file = load_file(&repo().join("scenes/showcase.toml")).unwrap();
    assert_eq!(embedded, file);
    assert_eq!((embedded.spheres.len(), embedded.polygons.len(), embedded.textures.len()), (6, 5, 2));
}

/// Opt-in: checks the showcase against ../shared/bench/showcase.json when that folder exists.
#[test]
fn showcase_matches_the_shared_spec_when_present() {
    let spec_path = repo().join("../shared/bench/showcase.json");
    let Ok(spec) = std::fs::read_to_string(&spec_path) else {
        eprintln!("{} not found: skipping the spec comparison", spec_path.display());
        return;
    };
    let scene = gpurt::scene::showcase().unwrap();
    let numbers = |s: &str| -> Vec<f64> {
        s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-')).filter_map(|t| t.parse().ok()).collect()
    };
    let spec_numbers = numbers(&spec);
    let mut ours = [scene.camera.position.to_array(), scene.camera.look_at.to_array()].concat();
    for s in &scene.spheres {
        ours.extend(s.center.to_array());
        ours.push(s.radius);
    }
    for p in &scene.polygons {
        ours.extend(p.vertices.iter().flat_map(|v| v.to_array()));
    }
    let missing: Vec<f64> = ours.iter().copied().filter(|x| !spec_numbers.iter().any(|y| (x - y).abs() < 1e-12)).collect();
    assert!(missing.is_empty(), "showcase numbers not in the spec: {missing:?}");
}

const BASE: &str = r#"
[camera]
position = [0.0, 1.0, -5.0]
look_at = [0.0, 0.0, 0.0]

[materials.m]
type = "phong"
"#;

fn err(text: &str) -> SceneError {
    match parse(text, "bad.toml", &Assets::Dir(repo().join("scenes"))) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts the error's message contains `needle` and its location is `line` (1-based).
fn check(text: &str, needle: &str, line: u32) {
    let e = err(text);
    assert!(e.message.contains(needle), "expected {needle:?} in: {e}");
    assert_eq!(e.line, line, "wrong line for: {e}");
    assert!(e.column >= 1, "no column: {e}");
    assert_eq!(e.file, "bad.toml");
    assert!(e.to_string().starts_with(&format!("bad.toml:{line}:")), "{e}");
}

fn line_of(text: &str, needle: &str) -> u32 {
    text.lines().position(|l| l.contains(needle)).expect("needle in text") as u32 + 1
}

/// BASE plus `extra`, checking the error lands on the line holding `marker`.
fn check_extra(extra: &str, marker: &str, needle: &str) {
    let text = format!("{BASE}{extra}");
    check(&text, needle, line_of(&text, marker));
}

#[test]
fn toml_syntax_error() {
    check("[camera\nposition = [0, 0, 0]\n", "", 1);
    check_extra("[[spheres]]\ncenter = [0, 0, 0\n", "center", "");
}

#[test]
fn unknown_keys_suggest_the_closest() {
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradus = 1.0\nmaterial = \"m\"\n", "radus", "did you mean `radius`?");
    check_extra("[render]\nwidht = 10\n", "widht", "did you mean `width`?");
    check_extra("[ligts]\n", "[ligts]", "did you mean `lights`?");
}

#[test]
fn a_table_in_the_wrong_shape_says_which_to_write() {
    let camera = "[camera]\nposition = [0.0, 1.0, -5.0]\nlook_at = [0.0, 0.0, 0.0]\n";
    let text = format!("{camera}[[materials]]\nname = \"red\"\ntype = \"phong\"\n");
    check(&text, "write `[materials.NAME]` for each", line_of(&text, "[[materials]]"));
    let text = format!("{camera}[lights]\nposition = [0.0, 5.0, 0.0]\n");
    check(&text, "write `[[lights]]` for each entry", line_of(&text, "[lights]"));
}

#[test]
fn missing_and_mistyped_values() {
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nmaterial = \"m\"\n", "[[spheres]]", "missing field `radius`");
    check("[render]\nwidth = 4\n", "missing field `camera`", 1);
    check_extra("[[spheres]]\ncenter = [0, 0]\nradius = 1.0\nmaterial = \"m\"\n", "center", "invalid length 2");
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradius = \"big\"\nmaterial = \"m\"\n", "radius", "invalid type");
    check_extra("[render]\nwidth = -3\n", "width", "invalid value");
    check_extra("[render]\nsamples = 2.5\n", "samples", "invalid type");
}

#[test]
fn non_finite_numbers() {
    check_extra("[[spheres]]\ncenter = [0, nan, 0]\nradius = 1.0\nmaterial = \"m\"\n", "center", "must be finite");
    check_extra("[[lights]]\nposition = [inf, 0, 0]\n", "position = [inf", "must be finite");
    check_extra("[render]\nambient = nan\n", "ambient", "must be finite");
}

#[test]
fn bad_numbers() {
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradius = 0.0\nmaterial = \"m\"\n", "radius", "must be positive");
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradius = -2.0\nmaterial = \"m\"\n", "radius", "must be positive");
    check_extra("[render]\nwidth = 0\n", "width", "at least 1");
    check_extra("[render]\nheight = 0\n", "height", "at least 1");
    check_extra("[render]\nsamples = 0\n", "samples", "at least 1");
    check_extra("[render]\nmax_depth = 11\n", "max_depth", "0..=10");
    check_extra("[render]\ncutoff = 1.0\n", "cutoff", "[0, 1)");
    check_extra("[render]\ncutoff = -0.1\n", "cutoff", "must not be negative");
    check_extra("[materials.g]\ntype = \"glass\"\nior = 0.0\n", "ior", "must be positive");
    check_extra("[materials.g]\ntype = \"glass\"\nior = -1.5\n", "ior", "must be positive");
    check_extra("[materials.p]\ntype = \"phong\"\nkd = -0.1\n", "kd", "must not be negative");
    check_extra("[materials.p]\ntype = \"phong\"\ncolor = [1, -1, 0]\n", "color", "must not be negative");
    check_extra("[materials.p]\ntype = \"phong\"\nreflect = 1.5\n", "reflect", "[0, 1]");
    check_extra("[[lights]]\nposition = [0, 0, 0]\nintensity = -1\n", "intensity", "must not be negative");
    check_extra("[[lights]]\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\n", "direction", "not both");
    check_extra("[[lights]]\ncolor = [1, 1, 1]\n", "[[lights]]", "needs `position` (a point light), `direction`");
    check_extra("[[lights]]\ndirection = [0, 0, 0]\n", "direction", "must not be zero");
    check_extra("[materials.g]\ntype = \"glass\"\ncolor = [1.2, 1, 1]\n", "color", "at most 1");
    check_extra("[materials.g]\ntype = \"mirror\"\nka = 0.5\n", "ka", "does not apply to a mirror material");
}

#[test]
fn bad_area_lights() {
    let rect = "[[lights]]\ncorner = [0, 4, 0]\nedge1 = [1, 0, 0]\n";
    check_extra(&format!("{rect}edge2 = [2, 0, 0]\n"), "edge2", "neither zero nor parallel");
    check_extra(&format!("{rect}edge2 = [0, 0, 0]\n"), "edge2", "neither zero nor parallel");
    check_extra(rect, "[[lights]]", "no complete area light");
    check_extra(&format!("{rect}edge2 = [0, 0, 1]\nlight_samples = 0\n"), "light_samples", "at least 1");
    check_extra(&format!("{rect}edge2 = [0, 0, 1]\nlight_samples = 257\n"), "light_samples", "at most 256");
    check_extra(&format!("{rect}edge2 = [0, 0, 1]\nradius = 1\n"), "corner", "does not belong to a sphere");
    check_extra(&format!("{rect}edge2 = [0, 0, 1]\nrotate = [0, 0, 1]\n"), "rotate", "turn the edges instead");
    check_extra(&format!("{rect}edge2 = [0, 0, 1]\ncenter = [0, 0, 0]\n"), "center = [0, 0, 0]", "given by its `corner`");
    check_extra(&format!("{rect}edge2 = [0, 0, 2e18]\n"), "edge2", "out of range");
    check_extra("[[lights]]\nposition = [0, 4, 0]\nlight_samples = 4\n", "light_samples", "area lights");
    check_extra("[[lights]]\nposition = [0, 4, 0]\nradius = 1\n", "radius", "belongs to an area light");
    check_extra("[[lights]]\ncenter = [0, 4, 0]\nradius = 0\n", "radius", "must be positive");
    check_extra("[[lights]]\nradius = 1\n", "[[lights]]", "no complete area light");
    check_extra("[[lights]]\ncenter = [0, 4, 0]\nsize = [1, 0]\n", "size", "two positive widths");
    check_extra("[[lights]]\ncenter = [0, 4, 0]\nsize = [1, 1]\nedge1 = [1, 0, 0]\n", "size", "given by `edge1` and `edge2`");
    check_extra("[[lights]]\ncorner = [0, 4, 0]\nsize = [1, 1]\n", "corner", "given by `center` and `size`");
    check_extra("[[lights]]\ncenter = [0, 4, 0]\nsize = [1, 1]\nrotate = [nan, 0, 0]\n", "rotate", "must be finite");
}

#[test]
fn area_light_forms_agree() {
    let base = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\n";
    let kind = |light: &str| {
        let text = format!("{base}[[lights]]\n{light}");
        let scene = parse(&text, "t.toml", &Assets::Dir(repo().join("scenes"))).unwrap_or_else(|e| panic!("{e}"));
        scene.lights[0].kind
    };
    let by_corner = kind("corner = [-1, 4, -0.5]\nedge1 = [2, 0, 0]\nedge2 = [0, 0, 1]");
    assert_eq!(kind("center = [0, 4, 0]\nedge1 = [2, 0, 0]\nedge2 = [0, 0, 1]"), by_corner);
    assert_eq!(kind("center = [0, 4, 0]\nsize = [2, 1]"), by_corner);
    // Turned 90 degrees about y: the width runs along -z, the depth along +x.
    let LightKind::Rectangle { corner, edge1, edge2 } = kind("center = [0, 4, 0]\nsize = [2, 1]\nrotate = [0, 90, 0]") else {
        panic!("a rectangle")
    };
    assert!((edge1 - DVec3::new(0.0, 0.0, -2.0)).length() < 1e-12 && (edge2 - DVec3::X).length() < 1e-12, "{edge1} {edge2}");
    assert!((corner + 0.5 * (edge1 + edge2) - DVec3::new(0.0, 4.0, 0.0)).length() < 1e-12);
    assert_eq!(kind("center = [0, 4, 0]\nradius = 0.5"), LightKind::Sphere { center: DVec3::new(0.0, 4.0, 0.0), radius: 0.5 });
}

#[test]
fn bad_camera() {
    let cam = |body: &str| format!("[camera]\n{body}\n");
    check(&cam("position = [0, 0, 0]\nlook_at = [0, 0, 1]\nfov = 0.0"), "(0, 180)", 4);
    check(&cam("position = [0, 0, 0]\nlook_at = [0, 0, 1]\nfov = 180.0"), "(0, 180)", 4);
    check(&cam("position = [0, 0, 0]\nlook_at = [0, 0, 1]\nup = [0, 0, 0]"), "must not be zero", 4);
    check(&cam("position = [0, 0, 0]\nlook_at = [0, 0, 1]\nup = [0, 0, -3]"), "parallel", 4);
    check(&cam("position = [1, 2, 3]\nlook_at = [1, 2, 3]"), "must differ", 3);
}

#[test]
fn unknown_names() {
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradius = 1.0\nmaterial = \"n\"\n", "material = \"n\"", "unknown material `n`");
    check_extra("[[spheres]]\ncenter = [0, 0, 0]\nradius = 1.0\nmaterial = \"mm\"\n", "material = \"mm\"", "did you mean `m`?");
    check_extra("[materials.t]\ntype = \"phong\"\ntexture = \"chekcer\"\n", "texture = ", "unknown texture `chekcer`");
    check_extra("[materials.t]\ntype = \"mirorr\"\n", "mirorr", "did you mean `mirror`?");
    check_extra("[materials.t]\ntype = \"mirror\"\nior = 1.3\n", "ior", "does not apply to a mirror");
}

#[test]
fn bad_textures() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("corrupt.png"), b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    std::fs::write(dir.path().join("text.png"), b"hello").unwrap();
    std::fs::write(dir.path().join("unreadable.png"), b"").unwrap();
    std::fs::create_dir(dir.path().join("folder.png")).unwrap();
    for (file, needle) in [
        ("missing.png", "cannot read"),
        ("corrupt.png", "cannot decode"),
        ("text.png", "not a PNG or JPEG"),
        ("folder.png", "is not a regular file"),
    ] {
        // Only textures a material names are read.
        let text = format!("{BASE}[textures]\nt = \"{file}\"\n[materials.tm]\ntype = \"phong\"\ntexture = \"t\"\n");
        let e = parse(&text, "bad.toml", &Assets::Dir(dir.path().to_path_buf())).unwrap_err();
        assert!(e.message.contains(needle) && e.message.contains(file), "{file}: {e}");
        assert_eq!(e.line, line_of(&text, file), "{e}");
    }
}

#[test]
fn bad_polygons() {
    let poly = |v: &str| format!("[[polygons]]\nvertices = {v}\nmaterial = \"m\"\n");
    check_extra(&poly("[[0, 0, 0], [1, 0, 0]]"), "vertices", "at least 3 vertices");
    check_extra(&poly("[[0, 0, 0], [1, 0, 0], [2, 0, 0]]"), "vertices", "zero area");
    check_extra(&poly("[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]]"), "vertices", "not coplanar");
    check_extra(&poly("[[0, 0, 0], [2, 2, 0], [2, 0, 0], [0, 1, 0]]"), "vertices", "self-intersecting");
    check_extra(&poly("[[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0]]"), "vertices", "coincide");
    check_extra(
        "[[polygons]]\nvertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0]]\nuvs = [[0, 0], [1, 0]]\nmaterial = \"m\"\n",
        "uvs",
        "3 vertices",
    );
    check_extra(
        "[[polygons]]\nvertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0]]\nuv_scale = 0\nmaterial = \"m\"\n",
        "uv_scale",
        "must be positive",
    );
}

#[test]
fn unreadable_scene_file() {
    let e = load_file(Path::new("/no/such/scene.toml")).unwrap_err();
    assert!(e.message.contains("scene file: cannot read") && e.file.contains("scene.toml"), "{e}");
    assert!(!e.to_string().contains(":0:"), "no fake position: {e}");
}
