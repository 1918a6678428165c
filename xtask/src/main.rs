//! `cargo xtask <task>`: gpurt's benchmarks and reports, with every input path given explicitly (defaults relative to the repository, never to the working directory).

mod accel;
mod front;
mod instances;
mod loads;
mod meshes;
mod scaling;
mod showcase;
mod svg;
mod sweep;
mod util;
mod watch_latency;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "gpurt's developer tasks: benchmarks and reports")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// The showcase's whole-command and trace times (medians), side by side with POV-Ray.
    Bench(showcase::Args),
    /// Save-to-image latency of `gpurt watch` (showcase, 320×240).
    WatchLatency(watch_latency::Args),
    /// Meshes from 1.3k to 1.3M triangles (and the shared models): BVH build, trace time, Mrays/s,
    /// beside Embree.
    Meshes(meshes::Args),
    /// Samples, depth cap and cut-off on the showcase and three hard cases, time against error
    /// (writes reports/speed_vs_error.{md,csv,png}).
    Sweep(sweep::Args),
    /// Quality per second: gpurt's uniform and adaptive sampling against POV-Ray's anti-aliasing,
    /// wall time against FLIP (writes reports/quality_per_second.{md,csv,svg}).
    Front(front::Args),
    /// Samples that scale (trace per sample count against N × one sample, showcase and meshes)
    /// and the first render, driver shader cache cold and warm, beside POV-Ray's whole command.
    Scaling(scaling::Args),
    /// Dependent random loads from a storage buffer against a texture, on the adapter gpurt
    /// picks: whether a BVH in textures would pay there.
    Loads(loads::Args),
    /// The driver's acceleration structure (`--accel hardware`, ray queries) against gpurt's
    /// BVH: trace times, rays per second, build and cold compile times, interleaved.
    Accel(accel::Args),
    /// One mesh placed 1 to 10,000 times (over 100 M triangles) as instances, and as separate
    /// meshes at small counts: load, build, memory and trace against the placed count.
    Instances(instances::Args),
}

/// Options every task that runs the gpurt binary shares.
#[derive(clap::Args, Clone)]
pub struct Common {
    /// The gpurt binary to time (default: target/release/gpurt, built first).
    #[arg(long)]
    gpurt: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.task {
        Task::Bench(a) => showcase::run(a),
        Task::WatchLatency(a) => watch_latency::run(a),
        Task::Meshes(a) => meshes::run(a),
        Task::Sweep(a) => sweep::run(a),
        Task::Front(a) => front::run(a),
        Task::Scaling(a) => scaling::run(a),
        Task::Loads(a) => loads::run(a),
        Task::Accel(a) => accel::run(a),
        Task::Instances(a) => instances::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
