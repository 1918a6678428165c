//! Files a scene reads besides itself: textures (decoded to linear RGB within the texel budget, mip-mapped) from a folder or from the binary.

use super::{Texture, TextureLevel};
use std::path::PathBuf;

/// Where a scene's relative paths (textures) are read from.
#[derive(Debug, Clone)]
pub enum Assets {
    /// Relative to this directory (the scene file's).
    Dir(PathBuf),
    /// Files compiled into the binary, by relative path.
    Embedded(&'static [(&'static str, &'static [u8])]),
}

impl Assets {
    /// The real path of a relative file, where there is one.
    pub(super) fn path(&self, rel: &str) -> Option<PathBuf> {
        match self {
            Assets::Dir(dir) => Some(dir.join(rel)),
            Assets::Embedded(_) => None,
        }
    }

    /// The bytes of texture `name`'s file `rel`.
    fn read(&self, name: &str, rel: &str) -> Result<Vec<u8>, TextureError> {
        match self {
            Assets::Dir(dir) => crate::limits::read_file(&dir.join(rel), crate::limits::MAX_IMAGE_FILE_BYTES)
                .map_err(|source| TextureError::Read { name: name.into(), source }),
            Assets::Embedded(files) => files
                .iter()
                .find(|(file, _)| *file == rel)
                .map(|(_, bytes)| bytes.to_vec())
                .ok_or_else(|| TextureError::NotEmbedded { name: name.into(), rel: rel.into() }),
        }
    }
}

/// Why a texture was not loaded; each names the texture and its file.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("texture `{name}`: {source}")]
    Read { name: String, source: crate::limits::FileError },
    #[error("texture `{name}`: no embedded file `{rel}`")]
    NotEmbedded { name: String, rel: String },
    #[error("texture `{name}`: {rel} is not a PNG or JPEG image")]
    NotAnImage { name: String, rel: String },
    #[error("texture `{name}`: {rel} is {format}; textures must be PNG or JPEG")]
    Format { name: String, rel: String, format: String },
    #[error("texture `{name}`: cannot decode {rel}: {source}")]
    Decode { name: String, rel: String, source: image::ImageError },
    #[error("texture `{name}`: {rel}'s texel ({x}, {y}) is {value}; an environment's texels must be finite and not negative")]
    BadTexel { name: String, rel: String, x: u32, y: u32, value: f32 },
    #[error(
        "texture `{name}`: {rel} is {width}×{height}; the scene's textures may hold at most {max} texels in all ({left} left)"
    )]
    TooManyTexels { name: String, rel: String, width: u32, height: u32, max: u64, left: u64 },
}

pub const SHOWCASE_TOML: &str = include_str!("../../scenes/showcase.toml");
pub const SHOWCASE_ASSETS: &[(&str, &[u8])] = &[
    ("textures/checker.png", include_bytes!("../../scenes/textures/checker.png")),
    ("textures/globe.png", include_bytes!("../../scenes/textures/globe.png")),
];

/// The largest value an f16 texel holds (encode::f16_bits): brighter environment texels (a sun
/// in an HDR sky) are clamped to it.
const MAX_HALF: f32 = 65504.0;

/// `[render] environment`: a PNG or JPEG (sRGB, as textures) or an OpenEXR image (linear), its
/// texels finite and not negative, mip-mapped, within `texels_left`.
pub(super) fn load_environment(rel: &str, assets: &Assets, texels_left: &mut u64) -> Result<Texture, TextureError> {
    let name = "environment";
    let bytes = assets.read(name, rel)?;
    if image::guess_format(&bytes).ok() != Some(image::ImageFormat::OpenExr) {
        return decode_texture(name, rel, &bytes, texels_left);
    }
    let decode = |source| TextureError::Decode { name: name.into(), rel: rel.into(), source };
    let reader = image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::OpenExr);
    let (width, height) = reader.into_dimensions().map_err(decode)?;
    take_texels(name, rel, (width, height), texels_left)?;
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::OpenExr).map_err(decode)?.to_rgb32f();
    if let Some((x, y, p)) = img.enumerate_pixels().find(|(_, _, p)| p.0.iter().any(|c| !c.is_finite() || *c < 0.0)) {
        let value = p.0.into_iter().find(|c| !c.is_finite() || *c < 0.0).unwrap_or(f32::NAN);
        return Err(TextureError::BadTexel { name: name.into(), rel: rel.into(), x, y, value });
    }
    let texels = img.pixels().map(|p| p.0.map(|c| c.min(MAX_HALF))).collect();
    let base = TextureLevel { width: img.width(), height: img.height(), texels };
    Ok(Texture { name: name.to_string(), file: rel.to_string(), levels: super::mip::mip_chain(base) })
}

/// Takes an image of `size` (read from its header, before any decoding) from the scene's texel
/// budget, or says it does not fit.
fn take_texels(name: &str, rel: &str, (width, height): (u32, u32), texels_left: &mut u64) -> Result<(), TextureError> {
    let texels = width as u64 * height as u64;
    if texels > *texels_left {
        let (max, left) = (crate::limits::MAX_TEXELS, *texels_left);
        return Err(TextureError::TooManyTexels { name: name.into(), rel: rel.into(), width, height, max, left });
    }
    *texels_left -= texels;
    Ok(())
}

pub(super) fn load_texture(name: &str, rel: &str, assets: &Assets, texels_left: &mut u64) -> Result<Texture, TextureError> {
    let bytes = assets.read(name, rel)?;
    decode_texture(name, rel, &bytes, texels_left)
}

/// Decodes a PNG or JPEG texture to linear RGB, if its size (read from the header first) fits
/// in `texels_left`, which it then takes from.
pub(super) fn decode_texture(name: &str, rel: &str, bytes: &[u8], texels_left: &mut u64) -> Result<Texture, TextureError> {
    let (name_, rel_) = (|| name.to_string(), || rel.to_string());
    let decode = |source| TextureError::Decode { name: name_(), rel: rel_(), source };
    let format = image::guess_format(bytes).map_err(|_| TextureError::NotAnImage { name: name_(), rel: rel_() })?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
        return Err(TextureError::Format { name: name_(), rel: rel_(), format: format!("{format:?}") });
    }
    let (width, height) =
        image::ImageReader::with_format(std::io::Cursor::new(bytes), format).into_dimensions().map_err(decode)?;
    take_texels(name, rel, (width, height), texels_left)?;
    let img = image::load_from_memory_with_format(bytes, format).map_err(decode)?.to_rgb8();
    let lut = crate::srgb::decode_table();
    let texels = img.pixels().map(|p| [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]]).collect();
    let base = TextureLevel { width: img.width(), height: img.height(), texels };
    Ok(Texture { name: name.to_string(), file: rel.to_string(), levels: super::mip::mip_chain(base) })
}
