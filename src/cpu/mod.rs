//! The f64 CPU reference: the kernel of shaders/*.wgsl in double precision, file by file and function by function (each names its WGSL twin), on the same prepared scene.
//!
//! `common.rs`, `intersect.rs`, `shade.rs`, `strata.rs` and `trace.rs` mirror the WGSL files of the same
//! names; a test checks that every WGSL function has its twin and every twin names a WGSL
//! function. Both renderers read one `prepare::Prepared`: the same settings, frames, lights, BVH
//! and sample pattern, so only arithmetic precision (and half-float texels) part them.

mod common;
mod intersect;
mod kinds;
mod shade;
mod strata;
mod trace;

pub use trace::{render, render_list};

use crate::prepare::Prepared;

/// Spawned-ray offsets sized for f64 hit points: 16 roundings of 2^-51, as the GPU's
/// `OFFSET_ERR` (2^-18) is 16 of f32's 2^-22.
pub const OFFSET_ERR_F64: f64 = 1.0 / (1u64 << 47) as f64;

/// Which spawned-ray offsets the reference uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Offsets {
    /// The GPU's distances (the twin: same rays, so differences are arithmetic alone).
    #[default]
    Gpu,
    /// Offsets sized for f64 (an independent check of the GPU's offsets: where they were too
    /// large or too small for a scene, the two images part).
    F64,
}

/// The prepared scene and the reference's one choice of its own, its offsets.
pub struct Reference<'a> {
    prep: &'a Prepared<'a>,
    offset_err: f64,
}

impl<'a> Reference<'a> {
    pub fn new(prep: &'a Prepared<'a>, offsets: Offsets) -> Self {
        let offset_err = match offsets {
            Offsets::Gpu => crate::encode::OFFSET_ERR as f64,
            Offsets::F64 => OFFSET_ERR_F64,
        };
        Reference { prep, offset_err }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;

    /// Function names declared in a WGSL file.
    fn wgsl_functions(text: &str) -> BTreeSet<String> {
        text.lines()
            .filter_map(|l| l.strip_prefix("fn "))
            .map(|rest| rest.split(['(', ' ', '<']).next().unwrap_or_default().to_string())
            .collect()
    }

    /// Every name a `/// Twin of `a`, `b` and `c` ...` comment of a Rust file gives; the comment
    /// must document a function.
    fn twins(text: &str) -> BTreeSet<String> {
        let lines: Vec<&str> = text.lines().map(str::trim_start).collect();
        let mut names = BTreeSet::new();
        for (i, line) in lines.iter().enumerate() {
            let Some(rest) = line.strip_prefix("/// Twin of ") else { continue };
            let item = lines[i + 1..].iter().find(|l| !l.starts_with("///") && !l.starts_with("#["));
            assert!(
                item.is_some_and(|l| l.starts_with("fn ") || l.contains(" fn ")),
                "`{line}` documents no function (next item: {item:?})"
            );
            let named = rest.split(['(', ':', '.']).next().unwrap_or_default();
            names.extend(named.split('`').skip(1).step_by(2).map(str::to_string));
        }
        names
    }

    #[test]
    fn every_wgsl_function_has_its_twin_in_the_file_of_the_same_name() {
        let cpu = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/cpu");
        let prelude = crate::scene::kinds::wgsl_prelude();
        let generated = [(crate::scene::kinds::WGSL_PRELUDE, prelude.as_str())];
        for (file, text) in crate::shader::EMBEDDED.iter().chain(&generated) {
            let stem = file.trim_end_matches(".wgsl");
            let rust = std::fs::read_to_string(cpu.join(format!("{stem}.rs"))).unwrap_or_default();
            let (wgsl, twins) = (wgsl_functions(text), twins(&rust));
            let missing: Vec<_> = wgsl.difference(&twins).collect();
            assert!(missing.is_empty(), "src/cpu/{stem}.rs has no twin of {missing:?} ({file})");
            let stray: Vec<_> = twins.difference(&wgsl).collect();
            assert!(stray.is_empty(), "src/cpu/{stem}.rs names twins {stray:?} that {file} does not define");
        }
    }
}
