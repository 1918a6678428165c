//! A window's surface on the tracer's own device: each frame an 8-bit sRGB image (what a PNG of the render holds) copied into it byte for byte.

use super::{GpuContext, GpuError};

/// The surface and its configuration.
pub struct Presenter {
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    /// The format stores blue first.
    bgra: bool,
}

impl Presenter {
    /// A surface of `target` (a window) on the device of `ctx`, `width` × `height` pixels: an
    /// 8-bit RGBA or BGRA format it can be copied into (no conversion: the bytes shown are the
    /// image's).
    pub fn new(ctx: &GpuContext, target: wgpu::SurfaceTarget<'static>, width: u32, height: u32) -> Result<Presenter, GpuError> {
        let surface = ctx.instance.create_surface(target).map_err(|e| GpuError::Surface(e.to_string()))?;
        let caps = surface.get_capabilities(&ctx.adapter);
        if caps.formats.is_empty() {
            return Err(GpuError::Surface(format!("{} cannot present to this window", super::describe(&ctx.info))));
        }
        use wgpu::TextureFormat as F;
        let preferred = [F::Bgra8Unorm, F::Rgba8Unorm, F::Bgra8UnormSrgb, F::Rgba8UnormSrgb];
        let Some(format) = preferred.into_iter().find(|f| caps.formats.contains(f)) else {
            return Err(GpuError::Surface(format!("no 8-bit RGBA or BGRA surface format among {:?}", caps.formats)));
        };
        if !caps.usages.contains(wgpu::TextureUsages::COPY_DST) {
            return Err(GpuError::Surface("the window's surface cannot be copied into (no COPY_DST usage)".into()));
        }
        let present_mode = if caps.present_modes.contains(&wgpu::PresentMode::Mailbox) {
            wgpu::PresentMode::Mailbox
        } else {
            wgpu::PresentMode::Fifo
        };
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::COPY_DST,
            format,
            width: width.max(1),
            height: height.max(1),
            present_mode,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: Vec::new(),
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&ctx.device, &config);
        Ok(Presenter { surface, config, bgra: matches!(format, F::Bgra8Unorm | F::Bgra8UnormSrgb) })
    }

    /// The surface at the window's new size.
    pub fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        (self.config.width, self.config.height) = (width.max(1), height.max(1));
        self.surface.configure(&ctx.device, &self.config);
    }

    /// Shows `rgba` (`width` × `height`, 4 bytes a pixel, alpha unused) at the window's top-left,
    /// cut to the surface.
    pub fn show(&mut self, ctx: &GpuContext, rgba: &[u8], width: u32, height: u32) -> Result<(), GpuError> {
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&ctx.device, &self.config);
                return Ok(());
            }
            // Hidden or busy: this frame is skipped, the next shows the image.
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return Ok(()),
            other => return Err(GpuError::Surface(format!("the window's next frame: {other:?}"))),
        };
        let (w, h) = (width.min(self.config.width), height.min(self.config.height));
        let mut bytes = Vec::with_capacity(4 * (w * h) as usize);
        for y in 0..h as usize {
            let row = &rgba[4 * y * width as usize..4 * (y * width as usize + w as usize)];
            if self.bgra {
                bytes.extend(row.chunks_exact(4).flat_map(|p| [p[2], p[1], p[0], 255]));
            } else {
                bytes.extend(row.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2], 255]));
            }
        }
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &frame.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &bytes,
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(4 * w), rows_per_image: Some(h) },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        ctx.queue.submit(std::iter::empty());
        ctx.queue.present(frame);
        ctx.take_error()
    }
}
