//! Image → unit-norm descriptor. This is the only module that uses the `image` crate.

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

    /// Intensity at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.pixels[y * self.width + x]
    }
}
