//! Single images of any size (PNG or JPEG) for the one-image commands (`kestrel detect`,
//! `kestrel colours`), read with a size check before the pixels are decoded.

use crate::{IoError, fs_err};
use kestrel_types::{Frame, PixelFormat};
use std::path::Path;

/// Largest image [`load_image`] decodes by default: 100 megapixels (an RGB8 copy is then
/// 300 MB; a 24-megapixel camera photo is far below).
pub const MAX_IMAGE_PIXELS: u64 = 100_000_000;

/// Decodes a PNG or JPEG file (the format is read from its content, not its name) into
/// an RGB8 frame, or a Gray8 frame for images without colour (grey, grey + alpha).
///
/// The header is read first: an image of zero width or height, or of more than
/// `max_pixels` pixels, is refused before its pixels are decoded.
///
/// # Errors
/// [`IoError::Fs`] when the file cannot be opened; [`IoError::Format`] (naming the file)
/// for a file that is not a PNG or JPEG, a corrupt or truncated one, or a refused size.
pub fn load_image(path: &Path, max_pixels: u64) -> Result<Frame, IoError> {
    let bad = |message: String| IoError::Format {
        path: path.to_path_buf(),
        message,
    };
    let open = || -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, IoError> {
        let reader = image::ImageReader::open(path)
            .map_err(fs_err(path))?
            .with_guessed_format()
            .map_err(fs_err(path))?;
        match reader.format() {
            Some(image::ImageFormat::Png | image::ImageFormat::Jpeg) => Ok(reader),
            Some(other) => Err(bad(format!(
                "{other:?} images are not supported; expected a PNG or JPEG image"
            ))),
            None => Err(bad("not an image: expected a PNG or JPEG file".into())),
        }
    };
    let (width, height) = open()?
        .into_dimensions()
        .map_err(|e| bad(format!("not a readable PNG or JPEG image: {e}")))?;
    if width == 0 || height == 0 {
        return Err(bad(format!(
            "image is {width}x{height} px; expected at least 1x1"
        )));
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > max_pixels {
        return Err(bad(format!(
            "image is {width}x{height} px = {:.1} megapixels; at most {:.0} megapixels are supported",
            pixels as f64 / 1e6,
            max_pixels as f64 / 1e6
        )));
    }
    let mut reader = open()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    // The decoded image plus one RGB8 copy, with room for 16-bit channels and alpha.
    limits.max_alloc = Some(pixels.saturating_mul(8 + 3));
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| bad(format!("not a readable PNG or JPEG image: {e}")))?;
    let (format, data) = if img.color().has_color() {
        (PixelFormat::Rgb8, img.to_rgb8().into_raw())
    } else {
        (PixelFormat::Gray8, img.to_luma8().into_raw())
    };
    Ok(Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width: img.width(),
        height: img.height(),
        format,
        data,
    })
}

/// Encodes an RGB8 or Gray8 frame as PNG and writes it atomically (see
/// [`crate::write_atomic`]): a failed run leaves no half-written file.
///
/// # Errors
/// [`IoError::Format`] for a frame whose buffer does not match its size, or a YUYV frame;
/// [`IoError::Fs`] when the file cannot be written.
pub fn write_png_atomic(path: &Path, frame: &Frame) -> Result<(), IoError> {
    let bad = |m: String| IoError::Format {
        path: path.to_path_buf(),
        message: m,
    };
    let color = match frame.format {
        PixelFormat::Rgb8 => image::ExtendedColorType::Rgb8,
        PixelFormat::Gray8 => image::ExtendedColorType::L8,
        PixelFormat::Yuyv => return Err(bad("YUYV frames cannot be written here".into())),
    };
    let expected = frame.format.row_bytes(frame.width) * frame.height as usize;
    if frame.data.len() != expected {
        return Err(bad(
            "frame buffer length does not match its size and format".into(),
        ));
    }
    let mut bytes = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    image::ImageEncoder::write_image(enc, &frame.data, frame.width, frame.height, color)
        .map_err(|e| bad(format!("PNG encoding failed: {e}")))?;
    crate::write_atomic(path, &bytes)
}
