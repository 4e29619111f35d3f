//! Errors of the descriptor layer: one `thiserror` enum, each variant naming the bad value
//! (the file, the spec string, the image size) so the binary can print `{:#}` and exit.

use std::path::PathBuf;

/// Everything that can go wrong while decoding an image or computing a descriptor.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    /// The file could not be opened or decoded as png/jpeg/bmp/pnm.
    #[error("cannot read image {}", path.display())]
    UnreadableImage {
        /// The file that failed.
        path: PathBuf,
        /// What the decoder said.
        #[source]
        source: image::ImageError,
    },
    /// The image (or its thumbnail) has zero variance, so no unit-norm descriptor exists.
    #[error("constant image: zero variance, no unit-norm descriptor exists")]
    ConstantImage,
    /// A descriptor spec string or value that is not valid.
    #[error("invalid descriptor spec: {0}")]
    InvalidSpec(String),
    /// An atoms spec (`one`, `crops:CxR@S…`) that is not valid.
    #[error("invalid atoms spec: {0}")]
    InvalidAtoms(String),
    /// The image is smaller than the descriptor needs.
    #[error("image {width}x{height} is too small: at least {min_width}x{min_height} needed")]
    ImageTooSmall {
        /// Width of the image.
        width: usize,
        /// Height of the image.
        height: usize,
        /// Smallest accepted width.
        min_width: usize,
        /// Smallest accepted height.
        min_height: usize,
    },
    /// `pixels.len()` differs from `width * height`.
    #[error("image buffer holds {found} pixels, {width}x{height} needs {}", width * height)]
    BufferSizeMismatch {
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
        /// Length of the pixel buffer.
        found: usize,
    },
    /// A pixel is NaN or infinite.
    #[error("pixel {index} is not finite ({value})")]
    NonFinitePixel {
        /// Row-major index of the first bad pixel.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// A principal-component projection that cannot be fitted or applied.
    #[error("PCA: {0}")]
    InvalidProjection(String),
    /// A readable frame whose descriptor failed; names the file.
    #[error("cannot describe {}", path.display())]
    Frame {
        /// The file whose descriptor failed.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<FeatureError>,
    },
}

/// Result alias of the descriptor layer.
pub type Result<T, E = FeatureError> = std::result::Result<T, E>;
