//! WGSL sources: the embedded shaders or a directory, a small `#include`/`#ifdef` preprocessor
//! that keeps a line map, and naga validation whose errors point at the real file and line.

use crate::prepare::features::{is_feature, FEATURES};
use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

/// The kernel every render uses.
pub const KERNEL: &str = "trace.wgsl";

/// The shaders compiled into the binary; hot reload reads the same names from a directory.
pub const EMBEDDED: &[(&str, &str)] = &[
    ("common.wgsl", include_str!("../shaders/common.wgsl")),
    ("intersect.wgsl", include_str!("../shaders/intersect.wgsl")),
    ("shade.wgsl", include_str!("../shaders/shade.wgsl")),
    ("trace.wgsl", include_str!("../shaders/trace.wgsl")),
];

/// Where shader files come from.
#[derive(Debug, Clone)]
pub enum ShaderSource {
    Embedded,
    Dir(PathBuf),
}

impl ShaderSource {
    fn read(&self, name: &str) -> Result<String, String> {
        match self {
            ShaderSource::Embedded => EMBEDDED
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, s)| s.to_string())
                .ok_or_else(|| format!("no embedded shader named `{name}`")),
            ShaderSource::Dir(dir) => {
                // A FIFO, /dev/zero or a huge file is refused, not waited on or read to the end.
                crate::limits::read_text(&dir.join(name), crate::limits::MAX_SHADER_FILE_BYTES)
            }
        }
    }

    /// The path a diagnostic shows for `name`.
    fn display_path(&self, name: &str) -> String {
        match self {
            ShaderSource::Embedded => format!("shaders/{name}"),
            ShaderSource::Dir(dir) => dir.join(name).display().to_string(),
        }
    }
}

/// Where one line of expanded source came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineOrigin {
    pub file: String,
    pub line: u32,
}

/// Preprocessed WGSL with the origin of every output line.
#[derive(Debug, Clone)]
pub struct Expanded {
    pub code: String,
    pub lines: Vec<LineOrigin>,
    /// Every file that was read, for watchers.
    pub files: Vec<String>,
}

/// A shader problem, located in the file a user edits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShaderError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub message: String,
    /// The offending source line with a caret under the column, when known.
    pub snippet: String,
}

impl fmt::Display for ShaderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.message)?;
        if !self.snippet.is_empty() {
            write!(f, "\n{}", self.snippet)?;
        }
        Ok(())
    }
}

impl std::error::Error for ShaderError {}

/// Expands `#include "file"` (once per file), `#ifdef`, `#ifndef`, `#else` and `#endif`. Every
/// flag must be a feature of `prepare::features::FEATURES`: a typo would compile code out silently.
pub fn expand(source: &ShaderSource, entry: &str, defines: &BTreeSet<String>) -> Result<Expanded, ShaderError> {
    if let Some(unknown) = defines.iter().find(|d| !is_feature(d)) {
        return Err(ShaderError {
            file: source.display_path(entry),
            line: 0,
            column: 0,
            message: format!("`{unknown}` is not a feature switch (see prepare::features::FEATURES)"),
            snippet: String::new(),
        });
    }
    let mut out = Expanded { code: String::new(), lines: Vec::new(), files: Vec::new() };
    let mut stack = Vec::new();
    expand_file(source, entry, defines, &mut out, &mut stack, None)?;
    Ok(out)
}

fn expand_file(
    source: &ShaderSource,
    name: &str,
    defines: &BTreeSet<String>,
    out: &mut Expanded,
    stack: &mut Vec<String>,
    included_at: Option<&LineOrigin>,
) -> Result<(), ShaderError> {
    let shown = source.display_path(name);
    let at_include = |message: String| match included_at {
        Some(o) => ShaderError { file: o.file.clone(), line: o.line, column: 1, message, snippet: String::new() },
        None => ShaderError { file: shown.clone(), line: 1, column: 1, message, snippet: String::new() },
    };
    if stack.iter().any(|s| s == name) {
        return Err(at_include(format!("`{name}` includes itself (through {})", stack.join(" -> "))));
    }
    if out.files.contains(&shown) {
        return Ok(());
    }
    if stack.len() >= crate::limits::MAX_INCLUDE_DEPTH {
        let limit = crate::limits::MAX_INCLUDE_DEPTH;
        return Err(at_include(format!("`#include`s nest deeper than {limit} files (through {})", stack.join(" -> "))));
    }
    let text = source.read(name).map_err(at_include)?;
    out.files.push(shown.clone());
    stack.push(name.to_string());
    // Each entry: (this branch is active, some branch of this #if was taken, where it opened).
    let mut conds: Vec<(bool, bool, u32)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i as u32 + 1;
        let origin = LineOrigin { file: shown.clone(), line: line_no };
        let err = |column: usize, message: String| ShaderError {
            file: shown.clone(),
            line: line_no,
            column: column as u32 + 1,
            message,
            snippet: caret(raw, column),
        };
        let active = conds.iter().all(|c| c.0);
        let trimmed = raw.trim_start();
        let indent = raw.len() - trimmed.len();
        if let Some(directive) = trimmed.strip_prefix('#') {
            let mut words = directive.split_whitespace();
            let word = words.next().unwrap_or("");
            let arg = words.next();
            match (word, arg) {
                ("ifdef" | "ifndef", Some(flag)) => {
                    if !is_feature(flag) {
                        let known: Vec<&str> = FEATURES.iter().map(|f| f.name).collect();
                        return Err(err(
                            raw.find(flag).unwrap_or(indent),
                            format!("unknown feature `{flag}`; the features are {}", known.join(", ")),
                        ));
                    }
                    let on = defines.contains(flag) == (word == "ifdef");
                    conds.push((on, on, line_no));
                }
                ("else", None) => match conds.last_mut() {
                    Some(c) => {
                        c.0 = !c.1;
                        c.1 = true;
                    }
                    None => return Err(err(indent, "`#else` without `#ifdef`".into())),
                },
                ("endif", None) => {
                    if conds.pop().is_none() {
                        return Err(err(indent, "`#endif` without `#ifdef`".into()));
                    }
                }
                ("include", Some(arg)) if active => {
                    let inc = arg.trim_matches('"');
                    if inc.len() + 2 != arg.len() || !arg.starts_with('"') {
                        return Err(err(indent, "expected `#include \"file.wgsl\"`".into()));
                    }
                    expand_file(source, inc, defines, out, stack, Some(&origin))?;
                }
                ("include", Some(_)) => {}
                _ => return Err(err(indent, format!("unknown or malformed directive `#{}`", directive.trim()))),
            }
            continue;
        }
        if active {
            out.code.push_str(raw);
            out.code.push('\n');
            out.lines.push(origin);
        }
    }
    if let Some(&(_, _, opened)) = conds.last() {
        return Err(ShaderError {
            file: shown,
            line: opened,
            column: 1,
            message: "`#ifdef` is never closed with `#endif`".into(),
            snippet: String::new(),
        });
    }
    stack.pop();
    Ok(())
}

fn caret(line: &str, column: usize) -> String {
    format!("  | {line}\n  | {}^", " ".repeat(column.min(line.len())))
}

/// Parses and validates expanded WGSL with naga; errors name the real file and line.
pub fn validate(expanded: &Expanded) -> Result<naga::Module, ShaderError> {
    validate_module(expanded, parse(expanded)?).map(|(module, _)| module)
}

fn parse(expanded: &Expanded) -> Result<naga::Module, ShaderError> {
    naga::front::wgsl::parse_str(&expanded.code).map_err(|e| {
        let span = e.labels().next().map(|(s, _)| s);
        let label = e.labels().next().map(|(_, l)| l.to_string()).unwrap_or_default();
        let mut message = e.message().to_string();
        if !label.is_empty() && label != message {
            message = format!("{message} ({label})");
        }
        locate(expanded, span, message)
    })
}

/// Validates a parsed module; also returns the bindings (group 0) the first entry point uses:
/// variable name and binding number.
pub fn validate_with_bindings(expanded: &Expanded) -> Result<(naga::Module, Vec<(String, u32)>), ShaderError> {
    let (module, info) = validate_module(expanded, parse(expanded)?)?;
    let used = match module.entry_points.first() {
        Some(_) => {
            let ep = info.get_entry_point(0);
            module
                .global_variables
                .iter()
                .filter(|(handle, _)| !ep[*handle].is_empty())
                .filter_map(|(_, var)| {
                    var.binding.as_ref().filter(|b| b.group == 0).map(|b| (var.name.clone().unwrap_or_default(), b.binding))
                })
                .collect()
        }
        None => Vec::new(),
    };
    Ok((module, used))
}

fn validate_module(expanded: &Expanded, module: naga::Module) -> Result<(naga::Module, naga::valid::ModuleInfo), ShaderError> {
    let mut validator = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all());
    let info = validator.validate(&module).map_err(|e| {
        let span = e.spans().next().map(|(s, _)| *s);
        let mut message = e.as_inner().to_string();
        let mut source: &dyn std::error::Error = e.as_inner();
        while let Some(next) = source.source() {
            message = format!("{message}: {next}");
            source = next;
        }
        locate(expanded, span, message)
    })?;
    Ok((module, info))
}

fn locate(expanded: &Expanded, span: Option<naga::Span>, message: String) -> ShaderError {
    let fallback = || ShaderError {
        file: expanded.files.first().cloned().unwrap_or_default(),
        line: 0,
        column: 0,
        message: message.clone(),
        snippet: String::new(),
    };
    let Some(span) = span.filter(|s| s.is_defined()) else {
        return fallback();
    };
    let loc = span.location(&expanded.code);
    let Some(origin) = expanded.lines.get(loc.line_number.saturating_sub(1) as usize) else {
        return fallback();
    };
    let text = expanded.code.lines().nth(loc.line_number.saturating_sub(1) as usize).unwrap_or("");
    ShaderError {
        file: origin.file.clone(),
        line: origin.line,
        column: loc.line_position,
        message,
        snippet: caret(text, loc.line_position.saturating_sub(1) as usize),
    }
}

/// The shader directory of a source checkout, if the binary runs inside one.
pub fn repo_shader_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    dir.join(KERNEL).is_file().then_some(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn defines(list: &[&str]) -> BTreeSet<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn every_feature_combination_validates() {
        // Every combination the host can produce: the workgroup stacks exist only with bounces and
        // a BVH, constant counts only without a BVH; and what prepare derives from another
        // feature comes with it (polygon triangles need polygons, directional lights lights,
        // glass bounces). The masks are split over the cores.
        let masks: Vec<u32> = (0u32..(1 << FEATURES.len()))
            .filter(|&m| {
                let f = crate::prepare::Features::from_mask(m);
                let implied = |a: bool, b: bool| !a || b;
                implied(f.workgroup_stack, f.bounces)
                    && implied(f.workgroup_bvh_stack, f.bvh)
                    && implied(f.bvh, f.uniform_counts)
                    && implied(f.polygon_tris, f.polygons)
                    && implied(f.directional, f.lights)
                    && implied(f.glass, f.bounces)
            })
            .collect();
        let n_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        std::thread::scope(|scope| {
            for chunk in masks.chunks(masks.len().div_ceil(n_threads)) {
                scope.spawn(move || {
                    for &mask in chunk {
                        let set = crate::prepare::Features::from_mask(mask).defines();
                        let expanded = expand(&ShaderSource::Embedded, KERNEL, &set).expect("expand");
                        if let Err(e) = validate(&expanded) {
                            panic!("variant {set:?} fails validation:\n{e}");
                        }
                    }
                });
            }
        });
    }

    #[test]
    fn used_bindings_follow_the_variant() {
        let used = |features: &[&str]| -> BTreeSet<String> {
            let expanded = expand(&ShaderSource::Embedded, KERNEL, &defines(features)).unwrap();
            validate_with_bindings(&expanded).unwrap().1.into_iter().map(|(name, _)| name).collect()
        };
        let has = |set: &BTreeSet<String>, name: &str| set.contains(name);
        let rects = used(&["HAS_OBJECTS", "HAS_POLYGONS"]);
        assert!(has(&rects, "polygons") && !has(&rects, "poly_tris"), "rectangles need no triangles: {rects:?}");
        assert!(has(&used(&["HAS_OBJECTS", "HAS_POLYGONS", "HAS_POLYGON_TRIS"]), "poly_tris"));
        assert!(has(&used(&["HAS_OBJECTS", "HAS_POLYGONS", "HAS_TEXTURES"]), "poly_tris"), "texture coordinates read triangle 0");
        assert_eq!(used(&[]), defines(&["params", "status", "framebuffer"]));
    }

    #[test]
    fn disk_shaders_match_embedded() {
        let dir = repo_shader_dir().expect("run inside the repository");
        for (name, text) in EMBEDDED {
            assert_eq!(std::fs::read_to_string(dir.join(name)).unwrap(), *text, "{name}");
        }
    }

    #[test]
    fn errors_point_at_the_included_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("main.wgsl"), "#include \"lib.wgsl\"\nfn main() {}\n").unwrap();
        std::fs::write(dir.path().join("lib.wgsl"), "// lib\nfn f() -> f32 {\n    return 1.0 +;\n}\n").unwrap();
        let src = ShaderSource::Dir(dir.path().to_path_buf());
        let expanded = expand(&src, "main.wgsl", &defines(&[])).unwrap();
        let err = validate(&expanded).unwrap_err();
        assert!(err.file.ends_with("lib.wgsl"), "{err}");
        assert_eq!(err.line, 3, "{err}");
        assert!(err.snippet.contains("return 1.0 +;"), "{err}");
    }

    #[test]
    fn conditionals_and_bad_directives() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.wgsl"), "#ifdef HAS_AOV\nx\n#else\ny\n#endif\n#ifndef HAS_AOV\nz\n#endif\n").unwrap();
        let src = ShaderSource::Dir(dir.path().to_path_buf());
        let on = expand(&src, "a.wgsl", &defines(&["HAS_AOV"])).unwrap();
        assert_eq!(on.code, "x\n");
        assert_eq!(on.lines[0].line, 2);
        let off = expand(&src, "a.wgsl", &defines(&[])).unwrap();
        assert_eq!(off.code, "y\nz\n");
        std::fs::write(dir.path().join("b.wgsl"), "#ifdef HAS_AOV\n").unwrap();
        assert!(expand(&src, "b.wgsl", &defines(&[])).unwrap_err().message.contains("never closed"));
        std::fs::write(dir.path().join("c.wgsl"), "ok\n#pragma once\n").unwrap();
        assert_eq!(expand(&src, "c.wgsl", &defines(&[])).unwrap_err().line, 2);
        std::fs::write(dir.path().join("d.wgsl"), "#include \"d.wgsl\"\n").unwrap();
        assert!(expand(&src, "d.wgsl", &defines(&[])).unwrap_err().message.contains("includes itself"));
        std::fs::write(dir.path().join("e.wgsl"), "#include \"missing.wgsl\"\n").unwrap();
        let missing = expand(&src, "e.wgsl", &defines(&[])).unwrap_err();
        assert!(missing.file.ends_with("e.wgsl") && missing.line == 1, "{missing}");
        std::fs::write(dir.path().join("f.wgsl"), "ok\n  #ifdef HAS_TYPO\n#endif\n").unwrap();
        let typo = expand(&src, "f.wgsl", &defines(&[])).unwrap_err();
        assert_eq!((typo.line, typo.column), (2, 10), "{typo}");
        assert!(typo.message.contains("unknown feature `HAS_TYPO`"), "{typo}");
        assert!(expand(&src, "a.wgsl", &defines(&["HAS_TYPO"])).unwrap_err().message.contains("not a feature"));
    }

    /// `#include` of a FIFO hung, of /dev/zero grew to gigabytes, and a 30,000-deep chain
    /// overflowed the stack: each is now an error at the `#include` line.
    #[cfg(unix)]
    #[test]
    fn includes_read_only_small_regular_files_not_too_deep() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let src = ShaderSource::Dir(d.to_path_buf());
        assert!(std::process::Command::new("mkfifo").arg(d.join("pipe.wgsl")).status().unwrap().success());
        std::os::unix::fs::symlink("/dev/zero", d.join("zero.wgsl")).unwrap();
        for target in ["pipe.wgsl", "zero.wgsl"] {
            std::fs::write(d.join("main.wgsl"), format!("// main\n#include \"{target}\"\n")).unwrap();
            let e = expand(&src, "main.wgsl", &defines(&[])).unwrap_err();
            assert!(e.message.contains("is not a regular file"), "{e}");
            assert!(e.file.ends_with("main.wgsl") && e.line == 2, "{e}");
        }
        let n = 100;
        for i in 0..n {
            std::fs::write(d.join(format!("c{i}.wgsl")), format!("#include \"c{}.wgsl\"\n", i + 1)).unwrap();
        }
        std::fs::write(d.join(format!("c{n}.wgsl")), "\n").unwrap();
        let e = expand(&src, "c0.wgsl", &defines(&[])).unwrap_err();
        assert!(e.message.contains("nest deeper than 32 files"), "{}", e.message.chars().take(200).collect::<String>());
    }
}
