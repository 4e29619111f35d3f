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

use super::pyramid::{self, Pooling};
use super::{FeatureError, GreyImage, Result};

/// Census codes per image: 2⁸.
pub const CENSUS_BINS: usize = 256;

/// Histogram bins per block: the census codes but 0 and 255.
pub const CENTRIST_BINS: usize = CENSUS_BINS - 2;

/// Descriptor length of `centrist:levels`.
pub const fn centrist_dim(levels: usize) -> usize {
    pyramid::block_count(levels, true) * CENTRIST_BINS
}

/// Census codes of the interior pixels, row-major over a `(w − 2) × (h − 2)` map (empty when
/// the image has no interior pixel).
pub(crate) fn census(image: &GreyImage) -> Vec<u8> {
    let (w, h) = (image.width, image.height);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let px = &image.pixels;
    let inner = w - 2;
    let mut codes = vec![0u8; inner * (h - 2)];
    for (y, out) in codes.chunks_exact_mut(inner).enumerate() {
        let rows = [
            &px[y * w..][..w],
            &px[(y + 1) * w..][..w],
            &px[(y + 2) * w..][..w],
        ];
        let centre = &rows[1][1..w - 1];
        // The eight neighbours in row-major order, the first one the code's highest bit:
        // one pass over the row per neighbour, so each comparison runs across the row.
        let mut bit = 8;
        for (dy, row) in rows.iter().enumerate() {
            for dx in 0..3 {
                if dy == 1 && dx == 1 {
                    continue;
                }
                bit -= 1;
                let neighbour = &row[dx..dx + inner];
                out.iter_mut()
                    .zip(centre)
                    .zip(neighbour)
                    .for_each(|((o, c), n)| *o |= u8::from(c >= n) << bit);
            }
        }
    }
    codes
}

/// The histogram bin of each census code: `code − 1`, none for the flat codes 0 and 255.
const BIN_OF_CODE: [u16; CENSUS_BINS] = {
    let mut table = [pyramid::NO_VOTE; CENSUS_BINS];
    let mut code = 1;
    while code < CENSUS_BINS - 1 {
        table[code] = (code - 1) as u16;
        code += 1;
    }
    table
};

/// The `centrist:levels` descriptor of `image` (unit ℓ2 norm).
pub(crate) fn centrist(image: &GreyImage, levels: usize) -> Result<Vec<f64>> {
    pyramid::check_size(image, levels)?;
    let (w, h) = (image.width, image.height);
    let first = image.pixels[0];
    if image.pixels.iter().all(|&v| v == first) {
        return Err(FeatureError::ConstantImage);
    }
    let codes = census(image);
    pyramid::describe_codes(
        &codes,
        &BIN_OF_CODE,
        (w - 2, h - 2),
        (levels, true),
        CENTRIST_BINS,
        Pooling::PerBlock,
    )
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
