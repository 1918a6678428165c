//! Images row by row: pieces read top to bottom and outputs encoded top to bottom, so assembly and merge hold a few rows of each piece, never the image.

use super::{OutputError, TILE_IMAGE, TILE_REGION, TILE_SAMPLES, TILE_STAMP};
use crate::tiles::TileInfo;
use exr::block::reader::ChunksReader;
use exr::block::writer::ChunksWriter;
use exr::prelude::{Compression, LineOrder, SampleType, SmallVec, Text, Vec2};
use std::io::{BufReader, Seek, Write};
use std::path::{Path, PathBuf};

/// An output row being filled, pixels interleaved: 8-bit sRGB for a PNG, linear floats for an EXR.
pub enum RowBuf<'a> {
    Srgb8(&'a mut [u8]),
    Linear(&'a mut [f32]),
}

/// A row of a piece, in the encoding its file holds.
pub enum Row<'a> {
    Srgb8(&'a [u8]),
    Linear(&'a [f32]),
}

/// Fills row y of an image being encoded (`encode_rows`).
pub type FillRow<'a> = dyn FnMut(u32, &mut RowBuf) -> Result<(), OutputError> + 'a;

/// Converts rows between the two encodings exactly as whole images are converted
/// (`Image::to_srgb8`, `load`), so a row-by-row output has the bytes of a whole-image one.
pub struct Codec {
    encoder: crate::srgb::Encoder,
    decode: [f32; 256],
}

impl Default for Codec {
    fn default() -> Self {
        Codec { encoder: crate::srgb::Encoder::new(), decode: crate::srgb::decode_table() }
    }
}

impl Codec {
    /// Puts `row` into `out` from pixel `x0` on.
    pub fn put(&self, out: &mut RowBuf, x0: usize, row: Row) {
        match (out, row) {
            (RowBuf::Srgb8(o), Row::Srgb8(r)) => o[x0 * 3..x0 * 3 + r.len()].copy_from_slice(r),
            (RowBuf::Linear(o), Row::Linear(r)) => o[x0 * 3..x0 * 3 + r.len()].copy_from_slice(r),
            (RowBuf::Srgb8(o), Row::Linear(r)) => o[x0 * 3..].iter_mut().zip(r).for_each(|(o, c)| *o = self.encoder.encode(*c)),
            (RowBuf::Linear(o), Row::Srgb8(r)) => o[x0 * 3..].iter_mut().zip(r).for_each(|(o, c)| *o = self.decode[*c as usize]),
        }
    }

    /// `row` as linear floats in `out`.
    pub fn linear(&self, row: Row, out: &mut Vec<f32>) {
        out.clear();
        match row {
            Row::Linear(r) => out.extend_from_slice(r),
            Row::Srgb8(r) => out.extend(r.iter().map(|c| self.decode[*c as usize])),
        }
    }
}

/// Encodes a PNG (8-bit sRGB RGB) row by row. Every PNG gpurt writes is encoded here, so an
/// assembled image has the same bytes as a single render.
pub(super) fn encode_png_rows<W: Write>(
    out: W,
    width: u32,
    height: u32,
    meta: Option<&TileInfo>,
    path: &Path,
    fill: &mut FillRow,
) -> Result<(), OutputError> {
    // Writing failed (a full disk, no inodes left): a runtime failure, exit 1 as for render;
    // only what the encoder itself refuses is the image's fault.
    let fail = |e: png::EncodingError| match e {
        png::EncodingError::IoError(source) => OutputError::Io { path: path.to_path_buf(), source },
        e => OutputError::Tile { path: path.to_path_buf(), message: format!("cannot encode: {e}") },
    };
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // fdeflate's fast mode with adaptive filters (what the image crate writes by default): the
    // zlib-like default took 55-70 ms for a 640×480 render here, this a fraction of it.
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Adaptive);
    if let Some(info) = meta {
        encoder.add_text_chunk(TILE_REGION.into(), info.region.to_string()).map_err(fail)?;
        encoder.add_text_chunk(TILE_IMAGE.into(), format!("{},{}", info.width, info.height)).map_err(fail)?;
        encoder.add_text_chunk(TILE_STAMP.into(), info.stamp.clone()).map_err(fail)?;
    }
    let mut writer = encoder.write_header().map_err(fail)?;
    let mut stream = writer.stream_writer().map_err(fail)?;
    let mut buf = vec![0u8; width as usize * 3];
    for y in 0..height {
        fill(y, &mut RowBuf::Srgb8(&mut buf))?;
        stream.write_all(&buf).map_err(|e| fail(e.into()))?;
    }
    stream.finish().map_err(fail)?;
    writer.finish().map_err(fail)
}

/// Encodes an EXR (linear f32 B, G, R; ZIP in blocks of 16 rows, top to bottom) block by block.
/// With `meta`, the pixels are the data window of its region inside the full image's display
/// window, and the stamp is a string attribute (`gpurt:samples` too, for a partial).
/// Every EXR gpurt writes is encoded here; blocks are compressed on all cores, a few at a time.
pub(super) fn encode_exr_rows<W: Write + Seek>(
    out: W,
    width: u32,
    height: u32,
    meta: Option<&TileInfo>,
    path: &Path,
    fill: &mut FillRow,
) -> Result<(), OutputError> {
    use exr::block::{BlockIndex, UncompressedBlock};
    use exr::meta::{attribute::AttributeValue, attribute::ChannelDescription, header::Header, BlockDescription};
    let (w, h) = (width as usize, height as usize);
    let channels = ["B", "G", "R"].map(|c| ChannelDescription::named(c, SampleType::F32));
    let mut header = Header::new(Text::from("rgb"), (w, h), SmallVec::from_iter(channels)).with_encoding(
        Compression::ZIP16,
        BlockDescription::ScanLines,
        LineOrder::Increasing,
    );
    if let Some(info) = meta {
        header.own_attributes.layer_position = Vec2(info.region.x0 as i32, info.region.y0 as i32);
        header.shared_attributes.display_window =
            exr::meta::attribute::IntegerBounds::from_dimensions((info.width as usize, info.height as usize));
        // The region and image size are the data and display windows. The exr crate writes its
        // extra attributes from a HashMap, in an order that changes from one write to the next:
        // one text attribute in each of its two maps keeps the bytes the same for the same image.
        let text = |v: String| AttributeValue::Text(Text::from(v.as_str()));
        header.own_attributes.other.insert(Text::from(TILE_STAMP), text(info.stamp.clone()));
        if let Some((b, e, n)) = info.samples {
            header.shared_attributes.other.insert(Text::from(TILE_SAMPLES), text(format!("{b},{e},{n}")));
        }
    }
    // The fill's own error, carried out of the exr crate's closure.
    let mut failed: Option<OutputError> = None;
    let written = exr::block::write(out, SmallVec::from_iter([header]), true, |meta_data, chunks| {
        let header = &meta_data.headers[0];
        let mut rows = Vec::new();
        let mut block = |tile: exr::meta::TileIndices| -> exr::error::Result<UncompressedBlock> {
            let bounds = header.get_absolute_block_pixel_coordinates(tile.location)?;
            let (y0, n) = (bounds.position.y() as usize, bounds.size.y());
            rows.resize(n * w * 3, 0.0f32);
            for (r, row) in rows.chunks_exact_mut(w * 3).enumerate() {
                if let Err(e) = fill((y0 + r) as u32, &mut RowBuf::Linear(row)) {
                    failed = Some(e);
                    return Err(exr::error::Error::Aborted);
                }
            }
            // Per row, each channel's values together, in the channels' (alphabetical) order.
            let mut data = Vec::with_capacity(n * w * 12);
            for row in rows.chunks_exact(w * 3) {
                for c in [2, 1, 0] {
                    data.extend(row.iter().skip(c).step_by(3).flat_map(|v| v.to_ne_bytes()));
                }
            }
            let index = BlockIndex { layer: 0, pixel_position: Vec2(0, y0), pixel_size: Vec2(w, n), level: Vec2(0, 0) };
            Ok(UncompressedBlock { index, data })
        };
        match chunks.parallel_blocks_compressor(&meta_data) {
            Some(mut parallel) => {
                for (index_in_header, tile) in header.blocks_increasing_y_order().enumerate() {
                    parallel.add_block_to_compression_queue(index_in_header, block(tile)?)?;
                }
            }
            None => {
                let mut sequential = chunks.sequential_blocks_compressor(&meta_data);
                for (index_in_header, tile) in header.blocks_increasing_y_order().enumerate() {
                    sequential.compress_block(index_in_header, block(tile)?)?;
                }
            }
        }
        Ok(())
    });
    match (failed, written) {
        (Some(e), _) => Err(e),
        (None, Err(exr::error::Error::Io(source))) => Err(OutputError::Io { path: path.to_path_buf(), source }),
        (None, Err(e)) => Err(OutputError::Tile { path: path.to_path_buf(), message: format!("cannot encode: {e}") }),
        (None, Ok(())) => Ok(()),
    }
}

/// The rows of a tile or partial, top to bottom, as its file holds them.
pub struct PieceRows {
    path: PathBuf,
    width: usize,
    source: Source,
}

enum Source {
    Png(Box<png::Reader<BufReader<std::fs::File>>>),
    Exr(Box<ExrRows>),
}

/// An EXR piece's blocks, decoded one at a time.
struct ExrRows {
    chunks: exr::block::reader::FilteredChunksReader<BufReader<std::fs::File>>,
    /// The current block's rows, interleaved RGB.
    block: Vec<f32>,
    block_y: usize,
    block_rows: usize,
    next_y: usize,
}

impl PieceRows {
    /// Opens a piece whose placement `read_tile_info` has read, checking in its header that it
    /// holds that region's pixels in a layout gpurt writes (8-bit RGB PNG; one scan-line EXR layer
    /// of f32 B, G, R), before anything is allocated for them.
    pub fn open(path: &Path, info: &TileInfo) -> Result<PieceRows, OutputError> {
        let bad = |message: String| OutputError::Tile { path: path.to_path_buf(), message };
        let file = std::fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
        let (w, h) = (info.region.width(), info.region.height());
        let source = if super::check_output_path(path).ok() == Some(super::Format::Exr) {
            let reader = exr::block::read(BufReader::new(file), true).map_err(|e| bad(format!("not an EXR tile: {e}")))?;
            let headers = reader.headers();
            let sizes: Vec<(usize, usize)> = headers.iter().map(|h| (h.layer_size.width(), h.layer_size.height())).collect();
            if sizes != [(w as usize, h as usize)] {
                return Err(bad(format!("holds layers {sizes:?}, not the one {w}×{h} layer its region says")));
            }
            let header = &headers[0];
            let channels: Vec<String> = header
                .channels
                .list
                .iter()
                .map(|c| format!("{} {:?} {}×{}", c.name, c.sample_type, c.sampling.x(), c.sampling.y()))
                .collect();
            if header.deep
                || header.blocks != exr::meta::BlockDescription::ScanLines
                || channels != ["B F32 1×1", "G F32 1×1", "R F32 1×1"]
            {
                return Err(bad(format!(
                    "holds {}{} channels {channels:?}, not the scan lines of f32 B, G, R that gpurt writes",
                    if header.deep { "deep " } else { "" },
                    if header.blocks == exr::meta::BlockDescription::ScanLines { "scan-line" } else { "tiled" },
                )));
            }
            let chunks = reader.filter_chunks(true, |_, _, _| true).map_err(|e| bad(format!("cannot decode: {e}")))?;
            Source::Exr(Box::new(ExrRows { chunks, block: Vec::new(), block_y: 0, block_rows: 0, next_y: 0 }))
        } else {
            let reader = png::Decoder::new(BufReader::new(file)).read_info().map_err(|e| bad(format!("cannot decode: {e}")))?;
            let i = reader.info();
            if (i.width, i.height) != (w, h)
                || (i.color_type, i.bit_depth) != (png::ColorType::Rgb, png::BitDepth::Eight)
                || i.interlaced
            {
                return Err(bad(format!(
                    "is {}×{} {:?} {:?}{}, not the {w}×{h} 8-bit RGB tile its region says",
                    i.width,
                    i.height,
                    i.color_type,
                    i.bit_depth,
                    if i.interlaced { " interlaced" } else { "" },
                )));
            }
            Source::Png(Box::new(reader))
        };
        Ok(PieceRows { path: path.to_path_buf(), width: w as usize, source })
    }

    /// The next row, `width` pixels.
    pub fn next_row(&mut self) -> Result<Row<'_>, OutputError> {
        let bad = |message: String| OutputError::Tile { path: self.path.clone(), message };
        match &mut self.source {
            Source::Png(reader) => {
                let line =
                    reader.next_row().map_err(|e| bad(format!("cannot decode: {e}")))?.ok_or_else(|| bad("ends early".into()))?;
                Ok(Row::Srgb8(line.data()))
            }
            Source::Exr(exr) => {
                if exr.next_y == exr.block_y + exr.block_rows {
                    exr.read_block(self.width).map_err(|e| bad(e.to_string()))?;
                }
                let start = (exr.next_y - exr.block_y) * self.width * 3;
                exr.next_y += 1;
                Ok(Row::Linear(&exr.block[start..start + self.width * 3]))
            }
        }
    }
}

/// Why an EXR piece's next block of rows is unusable.
#[derive(Debug, thiserror::Error)]
enum BlockError {
    #[error("ends early")]
    EndsEarly,
    #[error("cannot decode: {0}")]
    Decode(exr::error::Error),
    #[error("holds a block at row {at} where row {next} comes next: its blocks are not top to bottom")]
    Order { at: usize, next: usize },
    #[error("holds a block of {bytes} bytes for {width}×{rows} pixels")]
    Size { bytes: usize, width: usize, rows: usize },
}

impl ExrRows {
    /// Decodes the block holding row `next_y`; blocks must come top to bottom (gpurt writes them so).
    fn read_block(&mut self, width: usize) -> Result<(), BlockError> {
        let chunk = self.chunks.next().ok_or(BlockError::EndsEarly)?.map_err(BlockError::Decode)?;
        let block =
            exr::block::UncompressedBlock::decompress_chunk(chunk, self.chunks.meta_data(), true).map_err(BlockError::Decode)?;
        let (position, size) = (block.index.pixel_position, block.index.pixel_size);
        if position != Vec2(0, self.next_y) || size.x() != width || size.y() == 0 {
            return Err(BlockError::Order { at: position.y(), next: self.next_y });
        }
        if block.data.len() != size.y() * width * 12 {
            return Err(BlockError::Size { bytes: block.data.len(), width, rows: size.y() });
        }
        self.block.resize(size.y() * width * 3, 0.0);
        for (row, bytes) in self.block.chunks_exact_mut(width * 3).zip(block.data.chunks_exact(width * 12)) {
            for (plane, c) in bytes.chunks_exact(width * 4).zip([2, 1, 0]) {
                for (x, v) in plane.chunks_exact(4).enumerate() {
                    row[x * 3 + c] = f32::from_ne_bytes([v[0], v[1], v[2], v[3]]);
                }
            }
        }
        (self.block_y, self.block_rows) = (position.y(), size.y());
        Ok(())
    }
}
