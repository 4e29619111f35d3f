//! CENTRIST (Wu & Rehg, 2011): census-transform histograms over a spatial pyramid. Each
//! interior pixel gets the 8-bit census code `Σ_k 2^(7−k) [I(p) ≥ I(p + δ_k)]` over its eight
//! neighbours `δ_k` in row-major order (top-left … bottom-right), a code that depends only on
//! the local intensity order (invariant to any monotone change of brightness). The 256-bin
//! histograms of the codes are pooled over the blocks of an `L + 1`-level spatial pyramid with
//! overlapping blocks (1 + 5 + 25 = 31 blocks for `centrist:2`) and Hellinger-mapped (see
//! [`super::pyramid`]): `centrist:2` has 31 · 256 = 7936 values. An image without variance is
//! [`FeatureError::ConstantImage`]; one with fewer than `2^L` interior pixels per side is
//! [`FeatureError::ImageTooSmall`].

use super::pyramid::{self, Pooling, Votes};
use super::{FeatureError, GreyImage, Result};

/// Census codes per image: 2⁸.
pub const CENSUS_BINS: usize = 256;

/// Descriptor length of `centrist:levels`.
pub const fn centrist_dim(levels: usize) -> usize {
    pyramid::block_count(levels, true) * CENSUS_BINS
}

/// Census codes of the interior pixels, row-major over a `(w − 2) × (h − 2)` map.
pub(crate) fn census(image: &GreyImage) -> Vec<u8> {
    let (w, h) = (image.width, image.height);
    let px = &image.pixels;
    let mut codes = Vec::with_capacity(w.saturating_sub(2) * h.saturating_sub(2));
    for y in 1..h.saturating_sub(1) {
        for x in 1..w - 1 {
            let c = px[y * w + x];
            let mut code = 0u8;
            for (dy, dx) in [
                (0, 0),
                (0, 1),
                (0, 2),
                (1, 0),
                (1, 2),
                (2, 0),
                (2, 1),
                (2, 2),
            ] {
                let n = px[(y + dy - 1) * w + (x + dx - 1)];
                code = (code << 1) | u8::from(c >= n);
            }
            codes.push(code);
        }
    }
    codes
}

/// The `centrist:levels` descriptor of `image` (unit ℓ2 norm).
pub(crate) fn centrist(image: &GreyImage, levels: usize) -> Result<Vec<f64>> {
    let side = 1usize << levels;
    let (w, h) = (image.width, image.height);
    if w < side + 2 || h < side + 2 {
        return Err(FeatureError::ImageTooSmall {
            width: w,
            height: h,
            min_width: side + 2,
            min_height: side + 2,
        });
    }
    let first = image.pixels[0];
    if image.pixels.iter().all(|&v| v == first) {
        return Err(FeatureError::ConstantImage);
    }
    let bins: Vec<(u16, u16, f32)> = census(image)
        .into_iter()
        .map(|c| (u16::from(c), u16::from(c), 0.0))
        .collect();
    let votes = Votes {
        width: w - 2,
        bins: &bins,
        weights: &[],
    };
    let blocks = pyramid::blocks(w - 2, h - 2, levels, true);
    pyramid::describe(&votes, &blocks, CENSUS_BINS, Pooling::PerBlock)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn census_code_orders_the_neighbours_row_major() {
        // Centre 5 against 1..9 without the centre: bits set where 5 >= neighbour.
        let image = GreyImage::from_pixels(3, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
            .unwrap();
        assert_eq!(census(&image), vec![0b1111_0000]);
    }

    #[test]
    fn census_is_invariant_to_a_monotone_brightness_change() {
        let image = GreyImage::from_fn(20, 17, |x, y| ((x * 7 + y * 13) % 11) as f32 / 11.0);
        let bright = GreyImage::from_fn(20, 17, |x, y| image.get(x, y).sqrt() * 0.5 + 0.2);
        assert_eq!(census(&image), census(&bright));
        assert_eq!(centrist(&image, 2).unwrap(), centrist(&bright, 2).unwrap());
    }
}
