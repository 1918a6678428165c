//! `cargo xtask watch-latency`: save-to-image latency of `gpurt watch`, split into reload, pipeline and render.

use crate::util::median;
use anyhow::{bail, Context};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    common: crate::Common,
    /// Edits of each kind (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
}

/// The milliseconds after `key` in a watch report line ("reload 3 ms, pipeline 41 ms, ...").
fn report_ms(line: &str, key: &str) -> Option<f64> {
    line.split(&format!("{key} ")).nth(1)?.split_whitespace().next()?.parse().ok()
}

/// Save-to-image latency of `gpurt watch` on the showcase at 320×240: for each edit, the time
/// from writing the file to the watch process reporting the new image (written atomically
/// before the report), with the process's own split into reload, pipeline and render.
pub fn run(args: Args) -> anyhow::Result<()> {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().context("creating a scratch folder")?;
    let shaders = dir.path().join("shaders");
    std::fs::create_dir_all(shaders.join("..").join("textures"))?;
    std::fs::create_dir_all(&shaders)?;
    for (name, text) in gpurt::shader::EMBEDDED {
        std::fs::write(shaders.join(name), text)?;
    }
    for (name, bytes) in gpurt::scene::SHOWCASE_ASSETS {
        std::fs::write(dir.path().join(name), bytes)?;
    }
    let scene = dir.path().join("showcase.toml");
    std::fs::write(&scene, gpurt::scene::SHOWCASE_TOML)?;
    let exe = crate::util::gpurt(&args.common)?;
    let mut child = Command::new(exe)
        .args(["watch", "showcase.toml", "-o", "preview.png", "--shaders", "shaders", "--width", "320", "--height", "240"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting gpurt watch")?;
    let mut lines = BufReader::new(child.stdout.take().context("no stdout")?).lines();
    let mut next_report = || -> anyhow::Result<String> {
        match lines.next() {
            Some(line) => Ok(line?),
            None => bail!("gpurt watch exited"),
        }
    };
    next_report()?;
    let shade = shaders.join("shade.wgsl");
    let original = std::fs::read_to_string(&shade)?;
    let marker = "var c = mat.ka * base * params.ambient;";
    anyhow::ensure!(original.contains(marker), "shade.wgsl no longer has the edited line");
    // A fresh constant per run and per invocation, so the driver's shader cache cannot serve it.
    let salt = std::process::id() % 1000;
    let mut rows: Vec<(&str, [f64; 4])> = Vec::new();
    for i in 0..args.runs {
        let edits: [(&str, &std::path::Path, String); 2] = [
            (
                "shader constant",
                &shade,
                original.replace(marker, &format!("var c = 1.{salt:03}{i:03} * mat.ka * base * params.ambient;")),
            ),
            (
                "scene light",
                &scene,
                gpurt::scene::SHOWCASE_TOML
                    .replace("position = [-4.0, 8.0, -6.0]", &format!("position = [-4.0, 8.0{i:03}, -6.0]")),
            ),
        ];
        for (what, path, text) in edits {
            let start = Instant::now();
            std::fs::write(path, text)?;
            let line = next_report()?;
            let latency = start.elapsed().as_secs_f64() * 1e3;
            let split = ["reload", "pipeline", "render"].map(|k| report_ms(&line, k).unwrap_or(f64::NAN));
            rows.push((what, [latency, split[0], split[1], split[2]]));
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    println!("gpurt watch, showcase 320x240: save -> new image on disk, {} edits of each kind, medians (ms)", args.runs);
    println!();
    println!("| edit | latency | reload | pipeline | render |");
    println!("|---|---:|---:|---:|---:|");
    for what in ["shader constant", "scene light"] {
        let col = |k: usize| median(rows.iter().filter(|r| r.0 == what).map(|r| r.1[k]).collect());
        println!("| {what} | {:.0} | {:.0} | {:.0} | {:.0} |", col(0), col(1), col(2), col(3));
    }
    Ok(())
}
