//! Decoding image files (png, jpeg, bmp, pnm; the format is guessed from the content).
//! [`load_grey`] turns any colour type into luma `Y = 0.2126 R + 0.7152 G + 0.0722 B` on the
//! encoded values, scaled to `[0, 1]`; [`load_grey_u8_raw`] reads a ground-truth matrix image
//! with its 8-bit values unchanged (no gamma, no luma weights).

use std::path::Path;

use image::{DynamicImage, ImageReader};

use super::{FeatureError, GreyImage, Result};

fn decode(path: &Path) -> Result<DynamicImage> {
    let unreadable = |source: image::ImageError| FeatureError::UnreadableImage {
        path: path.to_path_buf(),
        source,
    };
    ImageReader::open(path)
        .map_err(|e| unreadable(image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| unreadable(image::ImageError::IoError(e)))?
        .decode()
        .map_err(unreadable)
}

/// Reads an image's width and height without decoding its pixels.
pub fn image_dimensions(path: &Path) -> Result<(usize, usize)> {
    let unreadable = |source: image::ImageError| FeatureError::UnreadableImage {
        path: path.to_path_buf(),
        source,
    };
    let (width, height) = ImageReader::open(path)
        .map_err(|e| unreadable(image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| unreadable(image::ImageError::IoError(e)))?
        .into_dimensions()
        .map_err(unreadable)?;
    Ok((width as usize, height as usize))
}

/// Decodes an image file into grey intensities in `[0, 1]` (colour is converted to luma).
pub fn load_grey(path: &Path) -> Result<GreyImage> {
    let luma = decode(path)?.to_luma32f();
    let (width, height) = (luma.width() as usize, luma.height() as usize);
    let pixels = luma
        .into_raw()
        .into_iter()
        .map(|v| v.clamp(0.0, 1.0))
        .collect();
    Ok(GreyImage {
        width,
        height,
        pixels,
    })
}

/// Decodes an image exactly as stored: `(width, height, row-major 8-bit values)`.
///
/// 8-bit grey images come back unchanged. For colour images each pixel is the maximum of its
/// colour channels (alpha ignored), so a pixel is non-zero exactly when any channel is.
/// 16-bit values are divided by 257 (rounded) and never rounded down to zero from non-zero.
pub fn load_grey_u8_raw(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let image = decode(path)?;
    let (width, height) = (image.width() as usize, image.height() as usize);
    if let Some(grey) = image.as_luma8() {
        return Ok((width, height, grey.as_raw().clone()));
    }
    let values = image
        .to_rgba16()
        .pixels()
        .map(|p| {
            let m = p.0[0].max(p.0[1]).max(p.0[2]);
            if m == 0 {
                0
            } else {
                ((u32::from(m) + 128) / 257).clamp(1, 255) as u8
            }
        })
        .collect();
    Ok((width, height, values))
}
