//! What the tasks share: the repository's paths, the gpurt binary, medians and `gpurt render --stats-json`.

use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root: the checkout whose `target/` holds this binary (so a built xtask copied
/// with its checkout to another machine, as `tools/gpu-report` does, reads that copy's scenes),
/// else the workspace it was built in.
pub fn repo() -> PathBuf {
    let is_root = |d: &Path| d.join("Cargo.toml").is_file() && d.join("scenes").is_dir();
    let exe = std::env::current_exe().ok();
    exe.as_deref()
        .and_then(|e| e.ancestors().skip(1).find(|d| is_root(d)))
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default())
}

/// `../shared` beside the repository: benchmark inputs that are not part of the project.
pub fn shared() -> PathBuf {
    repo().join("../shared")
}

/// The gpurt binary: the one given, or target/release/gpurt after building it.
pub fn gpurt(common: &crate::Common) -> anyhow::Result<PathBuf> {
    if let Some(p) = &common.gpurt {
        anyhow::ensure!(p.is_file(), "{}: no such binary", p.display());
        return Ok(p.clone());
    }
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .args(["build", "--release", "--quiet", "--bin", "gpurt"])
        .current_dir(repo())
        .status()
        .context("building gpurt")?;
    anyhow::ensure!(status.success(), "building gpurt failed");
    Ok(repo().join("target/release/gpurt"))
}

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `cmd` (a `gpurt render --stats-json ...`) and returns its JSON line.
pub fn stats_json(cmd: &mut Command, what: &str) -> anyhow::Result<serde_json::Value> {
    let output = cmd.output().with_context(|| format!("running {what}"))?;
    if !output.status.success() {
        bail!("{what} failed: {}", String::from_utf8_lossy(&output.stderr));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).with_context(|| format!("{what} printed no JSON stats: {stdout:?}"))
}

pub fn which(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}
