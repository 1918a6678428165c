//! gpurt: a Whitted-style ray tracer whose tracing runs in a WGSL compute shader through wgpu.

pub mod compare;
pub mod cpu;
pub mod encode;
pub mod gpu;
pub mod image_io;
pub mod limits;
pub mod scene;
pub mod shader;
pub mod watch;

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

/// Render settings given on the command line; each replaces the scene's `[render]` value.
#[derive(Debug, Clone, Copy, Default)]
pub struct Overrides {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub samples: Option<u32>,
    pub max_depth: Option<u32>,
    pub cutoff: Option<f64>,
}

impl Overrides {
    pub fn apply(&self, scene: &mut scene::Scene) {
        let r = &mut scene.render;
        r.width = self.width.unwrap_or(r.width);
        r.height = self.height.unwrap_or(r.height);
        r.samples = self.samples.unwrap_or(r.samples);
        r.max_depth = self.max_depth.unwrap_or(r.max_depth);
        r.cutoff = self.cutoff.unwrap_or(r.cutoff);
    }
}

/// Loads a scene file, or the embedded showcase when `path` is None.
pub fn load_scene(path: Option<&Path>) -> Result<scene::Scene, Error> {
    Ok(match path {
        Some(p) => scene::load_file(p)?,
        None => scene::showcase()?,
    })
}

/// Compiles the scene's kernel variant and renders it.
pub fn render(ctx: &gpu::GpuContext, scene: &scene::Scene, shaders: &shader::ShaderSource) -> Result<gpu::RenderOutput, Error> {
    limits::check_image(scene.render.width, scene.render.height, scene.render.samples)?;
    let encoded = encode::encode(scene);
    gpu::check_size(ctx, encoded.width, encoded.height, encoded.samples)?;
    let kernel = gpu::Kernel::new(ctx, shaders, &encoded)?;
    Ok(kernel.render(ctx, &encoded, &mut |_, _| {})?)
}
