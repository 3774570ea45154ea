//! Images: EXR frames (RGBA + depth), PNG, animated GIF previews.

use crate::atomic::write_atomic;
use crate::error::{ErrorKind, IoError};
use std::io::{self, Cursor, Write};
use std::path::Path;

fn mismatch(path: &Path, msg: String) -> IoError {
    IoError::new(path, ErrorKind::Mismatch, msg)
}

/// `width * height * per_pixel`, or an error when it overflows or a side is zero.
fn pixel_len(path: &Path, width: u32, height: u32, per_pixel: usize) -> Result<usize, IoError> {
    if width == 0 || height == 0 {
        return Err(mismatch(
            path,
            format!("an image of {width} × {height} pixels"),
        ));
    }
    (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(per_pixel))
        .ok_or_else(|| {
            mismatch(
                path,
                format!("an image of {width} × {height} pixels is too large"),
            )
        })
}

fn image_err(path: &Path, doing: &str, e: impl std::fmt::Display) -> IoError {
    IoError::new(path, ErrorKind::Image, format!("{doing}: {e}"))
}

// ---------------------------------------------------------------- EXR

/// Writes one frame as a single-part scanline OpenEXR file.
///
/// Channels `R G B A` (scene-linear, premultiplied as given) and `Z` (depth), every channel
/// `f32`, one layer without a name, ZIP compression in blocks of 16 scan lines, increasing
/// line order: the plain layout that tev, DJV and OpenImageIO all open. `rgba` holds
/// `width * height * 4` values and `depth` `width * height`, row-major, top row first.
/// Written atomically.
pub fn write_exr_rgbaz(
    path: impl AsRef<Path>,
    width: u32,
    height: u32,
    rgba: &[f32],
    depth: &[f32],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let bytes = encode_exr(path, width, height, rgba, depth)?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// The bytes [`write_exr_rgbaz`] writes, in memory (for outputs written later, in order).
pub fn encode_exr_rgbaz(
    width: u32,
    height: u32,
    rgba: &[f32],
    depth: &[f32],
) -> Result<Vec<u8>, IoError> {
    encode_exr(Path::new(MEMORY), width, height, rgba, depth)
}

/// The name errors of in-memory encoders carry.
const MEMORY: &str = "<memory>";

fn encode_exr(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[f32],
    depth: &[f32],
) -> Result<Vec<u8>, IoError> {
    use exr::prelude::*;
    let n = pixel_len(path, width, height, 1)?;
    let n4 = pixel_len(path, width, height, 4)?;
    if rgba.len() != n4 || depth.len() != n {
        return Err(mismatch(
            path,
            format!(
                "{width} × {height} pixels need {n4} RGBA and {n} depth values, got {} and {}",
                rgba.len(),
                depth.len()
            ),
        ));
    }
    let channel = |k: usize| -> Vec<f32> { rgba.iter().skip(k).step_by(4).copied().collect() };
    let channels = AnyChannels::sort(SmallVec::from_vec(vec![
        AnyChannel::new("R", FlatSamples::F32(channel(0))),
        AnyChannel::new("G", FlatSamples::F32(channel(1))),
        AnyChannel::new("B", FlatSamples::F32(channel(2))),
        AnyChannel::new("A", FlatSamples::F32(channel(3))),
        AnyChannel::new("Z", FlatSamples::F32(depth.to_vec())),
    ]));
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (width as usize, height as usize),
        LayerAttributes::default(),
        encoding,
        channels,
    );
    let image = Image::from_layer(layer);
    let mut buffer = Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut buffer)
        .map_err(|e| image_err(path, "cannot encode EXR", e))?;
    Ok(buffer.into_inner())
}

/// An EXR image read back: its size and every channel of its first layer as `f32`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExrImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Channels sorted by name (as stored), each with `width * height` values, row-major, top
    /// row first.
    pub channels: Vec<(String, Vec<f32>)>,
}

impl ExrImage {
    /// The values of the channel called `name`.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// Reads the first layer of an EXR file, every channel converted to `f32` (for tests and
/// checks of what psi wrote).
pub fn read_exr_channels(path: impl AsRef<Path>) -> Result<ExrImage, IoError> {
    use exr::prelude::*;
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::from_io(path, "cannot read", e))?;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| image_err(path, "cannot decode EXR", e))?;
    let layer = image.layer_data;
    Ok(ExrImage {
        width: layer.size.width(),
        height: layer.size.height(),
        channels: layer
            .channel_data
            .list
            .iter()
            .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
            .collect(),
    })
}

// ---------------------------------------------------------------- PNG and GIF

/// Writes an 8-bit sRGB RGBA PNG from `width * height * 4` bytes, row-major, top row first.
/// Written atomically.
pub fn write_png_rgba8(
    path: impl AsRef<Path>,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let bytes = encode_png(path, width, height, rgba)?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// The bytes [`write_png_rgba8`] writes, in memory.
pub fn encode_png_rgba8(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, IoError> {
    encode_png(Path::new(MEMORY), width, height, rgba)
}

fn encode_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, IoError> {
    use image::ImageEncoder;
    let n = pixel_len(path, width, height, 4)?;
    if rgba.len() != n {
        return Err(mismatch(
            path,
            format!(
                "{width} × {height} RGBA pixels need {n} bytes, got {}",
                rgba.len()
            ),
        ));
    }
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(rgba, width, height, image::ExtendedColorType::Rgba8)
        .map_err(|e| image_err(path, "cannot encode PNG", e))?;
    Ok(bytes)
}

/// An RGBA8 image: `width * height * 4` bytes, row-major, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbaFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The pixels.
    pub pixels: Vec<u8>,
}

/// Reads a PNG as RGBA8 (for tests and checks).
pub fn read_png_rgba8(path: impl AsRef<Path>) -> Result<RgbaFrame, IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::from_io(path, "cannot read", e))?;
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| image_err(path, "cannot decode PNG", e))?
        .to_rgba8();
    Ok(RgbaFrame {
        width: img.width(),
        height: img.height(),
        pixels: img.into_raw(),
    })
}

/// Writes an animated, endlessly looping GIF preview from RGBA8 frames of one size, each
/// shown for `delay_ms` milliseconds. Colours are quantised to 256 per frame. Written
/// atomically.
pub fn write_gif<F: AsRef<[u8]>>(
    path: impl AsRef<Path>,
    width: u32,
    height: u32,
    frames: &[F],
    delay_ms: u32,
) -> Result<(), IoError> {
    let path = path.as_ref();
    let bytes = encode_gif_frames(path, width, height, frames, delay_ms)?;
    write_atomic(path, |w: &mut dyn Write| -> io::Result<()> {
        w.write_all(&bytes)
    })
}

/// The bytes [`write_gif`] writes, in memory.
pub fn encode_gif<F: AsRef<[u8]>>(
    width: u32,
    height: u32,
    frames: &[F],
    delay_ms: u32,
) -> Result<Vec<u8>, IoError> {
    encode_gif_frames(Path::new(MEMORY), width, height, frames, delay_ms)
}

fn encode_gif_frames<F: AsRef<[u8]>>(
    path: &Path,
    width: u32,
    height: u32,
    frames: &[F],
    delay_ms: u32,
) -> Result<Vec<u8>, IoError> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame, RgbaImage};
    let n = pixel_len(path, width, height, 4)?;
    if width > u32::from(u16::MAX) || height > u32::from(u16::MAX) {
        return Err(mismatch(
            path,
            format!("GIF frames of {width} × {height} pixels (at most 65535)"),
        ));
    }
    if frames.is_empty() {
        return Err(mismatch(path, "an animation without frames".into()));
    }
    let mut images = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let f = f.as_ref();
        let img = RgbaImage::from_raw(width, height, f.to_vec())
            .filter(|_| f.len() == n)
            .ok_or_else(|| {
                mismatch(
                    path,
                    format!(
                        "frame {i}: {width} × {height} RGBA pixels need {n} bytes, got {}",
                        f.len()
                    ),
                )
            })?;
        images.push(Frame::from_parts(
            img,
            0,
            0,
            Delay::from_numer_denom_ms(delay_ms, 1),
        ));
    }
    let mut bytes = Vec::new();
    {
        let mut encoder = GifEncoder::new_with_speed(&mut bytes, 10);
        encoder
            .set_repeat(Repeat::Infinite)
            .map_err(|e| image_err(path, "cannot encode GIF", e))?;
        encoder
            .encode_frames(images)
            .map_err(|e| image_err(path, "cannot encode GIF", e))?;
    }
    Ok(bytes)
}

/// Reads every frame of a GIF as RGBA8 with its delay in milliseconds (for tests and checks).
pub fn read_gif_frames(path: impl AsRef<Path>) -> Result<Vec<(RgbaFrame, u32)>, IoError> {
    use image::AnimationDecoder;
    use image::codecs::gif::GifDecoder;
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::from_io(path, "cannot read", e))?;
    let decoder =
        GifDecoder::new(Cursor::new(bytes)).map_err(|e| image_err(path, "cannot decode GIF", e))?;
    let frames = decoder
        .into_frames()
        .collect_frames()
        .map_err(|e| image_err(path, "cannot decode GIF", e))?;
    Ok(frames
        .into_iter()
        .map(|f| {
            let (num, den) = f.delay().numer_denom_ms();
            let ms = num.checked_div(den).unwrap_or(0);
            let img = f.into_buffer();
            (
                RgbaFrame {
                    width: img.width(),
                    height: img.height(),
                    pixels: img.into_raw(),
                },
                ms,
            )
        })
        .collect())
}
