//! CENTRIST (Wu & Rehg, 2011): census-transform histograms over a spatial pyramid. Each
//! interior pixel gets the 8-bit census code `Σ_k 2^(7−k) [I(p) ≥ I(p + δ_k)]` over its eight
//! neighbours `δ_k` in row-major order (top-left … bottom-right), a code that depends only on
//! the local intensity order (invariant to any monotone change of brightness). The histograms
//! of the codes are pooled over the blocks of an `L + 1`-level spatial pyramid with
//! overlapping blocks (1 + 5 + 25 = 31 blocks for `centrist:2`) and Hellinger-mapped (see
//! [`super::pyramid`]). As in Wu & Rehg, the codes 0 and 255 (a pixel darker or brighter than
//! all its neighbours, mostly flat regions and noise) are left out, [`CENTRIST_BINS`] = 254 bins
//! per block; measured by cross-validation inside the Scene-15 training split this raised the
//! mean per-class accuracy of the ℓ1 rule (`examples/scene15_levers.rs`). `centrist:2` has
//! 31 · 254 = 7874 values. An image without variance is
//! [`FeatureError::ConstantImage`]; one with fewer than `2^L` interior pixels per side is
//! [`FeatureError::ImageTooSmall`].

use super::pyramid::{self, Pooling, Votes};
use super::{FeatureError, GreyImage, Result};

/// Census codes per image: 2⁸.
pub const CENSUS_BINS: usize = 256;

/// Histogram bins per block: the census codes but 0 and 255.
pub const CENTRIST_BINS: usize = CENSUS_BINS - 2;

/// Descriptor length of `centrist:levels`.
pub const fn centrist_dim(levels: usize) -> usize {
    pyramid::block_count(levels, true) * CENTRIST_BINS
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
    pyramid::check_size(image, levels)?;
    let (w, h) = (image.width, image.height);
    let first = image.pixels[0];
    if image.pixels.iter().all(|&v| v == first) {
        return Err(FeatureError::ConstantImage);
    }
    let codes = census(image);
    // Code c votes into bin c − 1; the flat codes 0 and 255 do not vote.
    let bins: Vec<(u16, u16, f32)> = codes
        .iter()
        .map(|&c| {
            let b = u16::from(c).saturating_sub(1).min(CENTRIST_BINS as u16 - 1);
            (b, b, 0.0)
        })
        .collect();
    let weights: Vec<f32> = codes
        .iter()
        .map(|&c| if c == 0 || c == u8::MAX { 0.0 } else { 1.0 })
        .collect();
    let votes = Votes {
        width: w - 2,
        bins: &bins,
        weights: &weights,
    };
    let blocks = pyramid::blocks(w - 2, h - 2, levels, true);
    pyramid::describe(&votes, &blocks, CENTRIST_BINS, Pooling::PerBlock)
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

    #[test]
    fn flat_codes_do_not_vote() {
        // A single bright pixel on a ramp: the ramp's codes vote, the peak's code 255 does not.
        let ramp = GreyImage::from_fn(12, 12, |x, y| (x + 2 * y) as f32 / 40.0);
        let mut peaked = ramp.clone();
        peaked.pixels[5 * 12 + 5] = 1.0;
        assert!(census(&peaked).contains(&u8::MAX));
        let d = centrist(&peaked, 0).unwrap();
        assert_eq!(d.len(), centrist_dim(0));
        assert_eq!(d.len(), CENTRIST_BINS);
        let plain = centrist(&ramp, 0).unwrap();
        let cos: f64 = d.iter().zip(&plain).map(|(a, b)| a * b).sum();
        assert!(cos < 1.0 && cos > 0.5, "{cos}");
    }
}
