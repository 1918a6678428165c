//! House style checked on the source: every Rust file in src/ opens with a `//!` line on its
//! purpose, no function there is longer than 80 lines unless a `// Long:` comment above it says
//! why (the ones that were split into named steps stay split), and errors are typed (thiserror
//! in the library and the command line, no `Result<_, String>`).
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

use std::path::{Path, PathBuf};

const MAX_FN_LINES: usize = 80;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// (name, first line, length in lines) of each function outside `#[cfg(test)]` modules, by
/// brace counting (the sources keep braces out of the way of string literals at that depth).
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i].trim_start();
        if l.starts_with("#[cfg(test)]") {
            break;
        }
        let head = l.trim_start_matches("pub(crate) ").trim_start_matches("pub(super) ").trim_start_matches("pub ");
        let head = head.trim_start_matches("const ").trim_start_matches("unsafe ");
        let Some(rest) = head.strip_prefix("fn ") else {
            i += 1;
            continue;
        };
        let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let (mut depth, mut started, mut j) = (0i64, false, i);
        while j < lines.len() {
            for c in lines[j].chars() {
                match c {
                    '{' => {
                        depth += 1;
                        started = true
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if (started && depth == 0) || (!started && lines[j].trim_end().ends_with(';')) {
                break;
            }
            j += 1;
        }
        out.push((name, i, j - i + 1));
        i = j + 1;
    }
    out
}

#[test]
fn source_files_say_their_purpose_and_functions_stay_short() {
    let mut files = Vec::new();
    rust_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &mut files);
    files.sort();
    let mut problems = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let shown = f.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap_or(f).display().to_string();
        for (i, line) in text.lines().enumerate() {
            if line.contains("Result<") && line.contains(", String>") {
                problems.push(format!("{shown}:{}: a `Result<_, String>`: give the error a type", i + 1));
            }
        }
        if !text.starts_with("//!") {
            problems.push(format!("{shown}: does not open with a `//!` line on its purpose"));
        }
        let lines: Vec<&str> = text.lines().collect();
        for (name, first, len) in functions(&text) {
            let above = lines[..first].iter().rev().take_while(|l| {
                let t = l.trim_start();
                t.starts_with("//") || t.starts_with("#[")
            });
            let reason = above.into_iter().any(|l| l.trim_start().starts_with("// Long:"));
            if len > MAX_FN_LINES && !reason {
                problems.push(format!(
                    "{shown}:{}: fn {name} is {len} lines (split it, or say why above it with `// Long:`)",
                    first + 1
                ));
            }
        }
    }
    assert!(files.len() > 50, "{} files", files.len());
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
