//! gpurt: a Whitted-style ray tracer whose tracing runs in a WGSL compute shader through wgpu.

pub mod bvh;
pub mod compare;
pub mod cpu;
pub mod encode;
pub mod gpu;
pub mod image_io;
pub mod limits;
pub mod output;
pub mod prepare;
pub mod renderer;
pub mod scene;
pub mod shader;
pub mod watch;

pub use output::{RenderOutput, RenderStats, AOVS};
pub use prepare::{BvhChoice, Overrides, RenderOptions};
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
}

impl Error {
    /// Bad input (scene, shader source, sizes, output path) rather than a runtime failure.
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Scene(_) | Error::Shader(_) => true,
            Error::Gpu(g) => matches!(g, gpu::GpuError::TooLarge { .. } | gpu::GpuError::Shader(_)),
            Error::Output(o) => matches!(
                o,
                image_io::OutputError::Extension { .. }
                    | image_io::OutputError::MissingDir { .. }
                    | image_io::OutputError::Read { .. }
                    | image_io::OutputError::Input { .. }
                    | image_io::OutputError::Refused { .. }
            ),
            Error::Compare(_) | Error::Limit(_) => true,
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
