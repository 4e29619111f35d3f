//! Image → unit-norm descriptor. This is the only module that uses the `image` crate.
//!
//! A descriptor `d = f(I) / ‖f(I)‖₂` of a grey image `I` is one of: an area-averaged
//! thumbnail with zero mean (optionally patch-normalised), a HOG over 8×8 cells and 2×2-cell
//! L2-Hys blocks, the 512-value Oliva–Torralba GIST, or one of two scene descriptors with
//! spatial layout: CENTRIST (census-transform histograms over a spatial pyramid) and PHOG
//! (gradient-orientation histograms over a spatial pyramid); [`DescriptorSpec`] names them with
//! the strings `thumb:8x6`, `thumb:8x6:patch3`, `hog:64x48`, `gist`, `centrist:2`, `phog:3`
//! (and `file` for descriptors read from a matrix); `centrist+gist*0.6` concatenates
//! descriptors, each block normalised and weighted ([`ConcatSpec`]). [`Pca`] projects descriptors onto the
//! principal axes of a training set. [`load_grey`] decodes png/jpeg/bmp/pnm files, [`describe`] computes one
//! descriptor and [`Extractor::describe_paths`] decodes and describes many files in parallel; [`AtomSpec`]
//! turns one image into several views (crops), each its own atom.

mod atoms;
mod base;
mod centrist;
mod centrist_scales;
mod concat;
mod decode;
mod error;
mod extractor;
mod gist;
mod hog;
mod hog_variant;
mod pca;
mod phog;
mod pyramid;
mod regions;
mod resize;
mod spec;
mod thumb;

pub use atoms::{describe_atoms, describe_views, AtomSpec, MAX_CROP_GRID};
pub use base::{
    BaseSpec, DEFAULT_CENTRIST_LEVEL, DEFAULT_PHOG_LEVEL, GIST_DIM, MAX_CENTRIST_LEVEL,
    MAX_HOG_SHIFT, MAX_PHOG_LEVEL, MAX_SIDE,
};
pub use centrist::{centrist_dim, CENSUS_BINS, CENTRIST_BINS};
pub use centrist_scales::{centrist_scales_dim, MAX_CENTRIST_SCALES, MIN_CENTRIST_SCALES};
pub use concat::{ConcatSpec, Part, MAX_PARTS, MAX_WEIGHT};
pub use decode::{image_dimensions, load_grey, load_grey_u8_raw};
pub use error::{FeatureError, Result};
pub use extractor::{describe, DescribedFrames, Extractor};
pub use gist::{GistExtractor, GIST_SIZE};
pub use hog_variant::HogVariant;
pub use pca::Pca;
pub use phog::{phog_dim, PHOG_BINS};
pub use regions::{
    aligned, grey_entropy, orientation_entropy, region_matches, shifted, window_similarity,
    RegionGrid, RegionWindow, MAX_REGION_SHIFT, REGION_SIZE,
};
pub use spec::DescriptorSpec;

/// A grey image with `f32` intensities in `[0, 1]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GreyImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` intensities, row by row.
    pub pixels: Vec<f32>,
}

impl GreyImage {
    /// A black image of the given size.
    pub fn new(width: usize, height: usize) -> Self {
        GreyImage {
            width,
            height,
            pixels: vec![0.0; width * height],
        }
    }

    /// An image from row-major pixels; errors if the length is not `width * height`.
    pub fn from_pixels(width: usize, height: usize, pixels: Vec<f32>) -> Result<Self> {
        let image = GreyImage {
            width,
            height,
            pixels,
        };
        image.validate()?;
        Ok(image)
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut pixels = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                pixels.push(f(x, y));
            }
        }
        GreyImage {
            width,
            height,
            pixels,
        }
    }

    /// The image mirrored left to right (column `x` becomes column `width − 1 − x`).
    pub fn mirrored(&self) -> GreyImage {
        let pixels = self
            .pixels
            .chunks(self.width.max(1))
            .flat_map(|row| row.iter().rev().copied())
            .collect();
        GreyImage {
            width: self.width,
            height: self.height,
            pixels,
        }
    }

    /// Intensity at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.pixels[y * self.width + x]
    }

    /// Checks size (at least 2×2), buffer length and that every pixel is finite.
    pub fn validate(&self) -> Result<()> {
        if self.pixels.len() != self.width * self.height {
            return Err(FeatureError::BufferSizeMismatch {
                width: self.width,
                height: self.height,
                found: self.pixels.len(),
            });
        }
        if self.width < 2 || self.height < 2 {
            return Err(FeatureError::ImageTooSmall {
                width: self.width,
                height: self.height,
                min_width: 2,
                min_height: 2,
            });
        }
        if let Some((index, &value)) = self.pixels.iter().enumerate().find(|(_, v)| !v.is_finite())
        {
            return Err(FeatureError::NonFinitePixel { index, value });
        }
        Ok(())
    }
}
