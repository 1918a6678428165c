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

    pub(super) fn read(&self, rel: &str) -> Result<Vec<u8>, String> {
        match self {
            Assets::Dir(dir) => crate::limits::read_file(&dir.join(rel), crate::limits::MAX_IMAGE_FILE_BYTES),
            Assets::Embedded(files) => files
                .iter()
                .find(|(name, _)| *name == rel)
                .map(|(_, bytes)| bytes.to_vec())
                .ok_or_else(|| format!("no embedded file `{rel}`")),
        }
    }
}

pub const SHOWCASE_TOML: &str = include_str!("../../scenes/showcase.toml");
pub const SHOWCASE_ASSETS: &[(&str, &[u8])] = &[
    ("textures/checker.png", include_bytes!("../../scenes/textures/checker.png")),
    ("textures/globe.png", include_bytes!("../../scenes/textures/globe.png")),
];

pub(super) fn load_texture(name: &str, rel: &str, assets: &Assets, texels_left: &mut u64) -> Result<Texture, String> {
    let bytes = assets.read(rel).map_err(|e| format!("texture `{name}`: {e}"))?;
    decode_texture(name, rel, &bytes, texels_left)
}

/// Decodes a PNG or JPEG texture to linear RGB, if its size (read from the header first) fits
/// in `texels_left`, which it then takes from.
pub(super) fn decode_texture(name: &str, rel: &str, bytes: &[u8], texels_left: &mut u64) -> Result<Texture, String> {
    let format = image::guess_format(bytes).map_err(|_| format!("texture `{name}`: {rel} is not a PNG or JPEG image"))?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
        return Err(format!("texture `{name}`: {rel} is {format:?}; textures must be PNG or JPEG"));
    }
    let (w, h) = image::ImageReader::with_format(std::io::Cursor::new(bytes), format)
        .into_dimensions()
        .map_err(|e| format!("texture `{name}`: cannot decode {rel}: {e}"))?;
    let texels = w as u64 * h as u64;
    if texels > *texels_left {
        return Err(format!(
            "texture `{name}`: {rel} is {w}×{h}; the scene's textures may hold at most {} texels in all ({} left)",
            crate::limits::MAX_TEXELS,
            *texels_left
        ));
    }
    *texels_left -= texels;
    let img = image::load_from_memory_with_format(bytes, format)
        .map_err(|e| format!("texture `{name}`: cannot decode {rel}: {e}"))?
        .to_rgb8();
    let lut = crate::srgb::decode_table();
    let texels = img.pixels().map(|p| [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]]).collect();
    let base = TextureLevel { width: img.width(), height: img.height(), texels };
    Ok(Texture { name: name.to_string(), file: rel.to_string(), levels: super::mip::mip_chain(base) })
}
