//! gpurt: a Whitted-style ray tracer whose tracing runs in a WGSL compute shader through wgpu.
//!
//! Where things go, in the order a render takes them:
//! - `scene/`: the scene file — `schema` (serde types), `parse` (validation), `assets`, `mesh`/`obj` (OBJ, MTL), `polygon`.
//! - `limits`: every cap on input sizes; `prepare/`: the one f64 preparation of a scene for a render
//!   (`RenderOptions`, camera basis, frames, lights, BVH policy, kernel `features`); `bvh`: build and GPU packing.
//! - `encode/`: prepared scene → the kernel's f32 structs (`types`, mirrored in shaders/common.wgsl) and `bindings`.
//! - `shader`: WGSL sources and preprocessor; `gpu/`: everything wgpu; `cpu/`: the f64 twin of shaders/, file by file.
//! - `renderer`: the one render path (GPU or CPU) with its pipeline cache; `output`: what a render returns.
//! - `image_io`, `srgb`, `compare`: images in and out; `tiles`: regions, stamps, assembly; `watch`: hot reload. A new material parameter: scene/schema +
//!   parse, `Material::defaults`, encode/types + encode/mod.rs + common.wgsl, shade.wgsl and its twin cpu/shade.rs.

pub mod adaptive;
pub mod bvh;
pub mod compare;
pub mod console;
pub mod cpu;
pub mod encode;
pub mod env;
pub mod gpu;
pub mod image_io;
pub mod limits;
pub mod output;
pub mod prepare;
pub mod renderer;
pub mod scene;
pub mod shader;
pub mod srgb;
pub mod tiles;
pub mod view;
pub mod watch;

pub use output::{RenderOutput, RenderStats, AOVS};
pub use prepare::{BvhChoice, CountsChoice, Overrides, RenderOptions, TablesChoice};
pub use renderer::Renderer;

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Scene(#[from] scene::SceneError),
    #[error(transparent)]
    Shader(#[from] shader::ShaderError),
    #[error(transparent)]
    Gpu(#[from] gpu::GpuError),
    #[error(transparent)]
    Output(#[from] image_io::OutputError),
    #[error(transparent)]
    Compare(#[from] compare::SizeMismatch),
    #[error(transparent)]
    Limit(#[from] limits::LimitError),
    #[error(transparent)]
    Assemble(#[from] tiles::AssembleError),
    #[error(transparent)]
    Env(#[from] env::EnvError),
    /// Watching files failed (not the GPU).
    #[error("watching files: {0}")]
    Watch(String),
    /// `gpurt view` on a machine without a display.
    #[error(
        "no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set): render to a file with \
         `gpurt render SCENE`, or re-render on every edit with `gpurt watch SCENE`"
    )]
    NoDisplay,
    /// The window system failed (`gpurt view`).
    #[error("the window: {0}")]
    Window(String),
}

impl Error {
    /// Bad input (scene, shader source, sizes, output path) rather than a runtime failure.
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Scene(_) | Error::Shader(_) => true,
            Error::Gpu(g) => {
                matches!(g, gpu::GpuError::TooLarge { .. } | gpu::GpuError::Shader(_) | gpu::GpuError::NoRayQueries { .. })
            }
            Error::Output(o) => matches!(
                o,
                image_io::OutputError::Extension { .. }
                    | image_io::OutputError::MissingDir { .. }
                    | image_io::OutputError::Read { .. }
                    | image_io::OutputError::Input { .. }
                    | image_io::OutputError::File(_)
                    | image_io::OutputError::Refused { .. }
                    | image_io::OutputError::Tile { .. }
            ),
            Error::Compare(_) | Error::Limit(_) | Error::Assemble(_) | Error::Env(_) | Error::NoDisplay => true,
            Error::Watch(_) | Error::Window(_) => false,
        }
    }
}

/// Loads a scene file, or the embedded showcase when `path` is None.
pub fn load_scene(path: Option<&Path>) -> Result<scene::Scene, Error> {
    Ok(match path {
        Some(p) => scene::load_file(p)?,
        None => scene::showcase()?,
    })
}
