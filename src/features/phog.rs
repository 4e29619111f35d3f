//! PHOG (Bosch, Zisserman & Muñoz, 2007): a pyramid of histograms of gradient orientation.
//! Gradients are the centred differences of the HOG module (`g_x = I(x+1, y) − I(x−1, y)`,
//! `g_y = I(x, y+1) − I(x, y−1)`) at every interior pixel; each votes its magnitude `‖g‖`
//! into [`PHOG_BINS`] unsigned orientation bins over 0–180° (bin `b` centred at
//! `(b + ½)·180°/K`, linear split between the two nearest, wrapping at 180°). The histograms
//! are pooled over the `2^l × 2^l` grids of levels `0..=L` (1 + 4 + 16 + 64 = 85 cells for
//! `phog:3`, no overlapping blocks), each cell normalised by its level's total magnitude before
//! the Hellinger map, so a level keeps where the edges are and every level weighs the same:
//! `phog:3` has 85 · 12 = 1020 values. An image without gradient is
//! [`FeatureError::ConstantImage`]; one with fewer than `2^L` interior pixels per side is
//! [`FeatureError::ImageTooSmall`].

use super::pyramid::{self, Pooling, Votes};
use super::{FeatureError, GreyImage, Result};

/// Orientation bins over 0–180°.
pub const PHOG_BINS: usize = 12;

/// Descriptor length of `phog:levels`.
pub const fn phog_dim(levels: usize) -> usize {
    pyramid::block_count(levels, false) * PHOG_BINS
}

/// The `phog:levels` descriptor of `image` (unit ℓ2 norm).
pub(crate) fn phog(image: &GreyImage, levels: usize) -> Result<Vec<f64>> {
    pyramid::check_size(image, levels)?;
    let (w, h) = (image.width, image.height);
    let (mw, mh) = (w - 2, h - 2);
    let px = &image.pixels;
    let mut bins = Vec::with_capacity(mw * mh);
    let mut weights = Vec::with_capacity(mw * mh);
    let step = 180.0 / PHOG_BINS as f64;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let gx = f64::from(px[y * w + x + 1]) - f64::from(px[y * w + x - 1]);
            let gy = f64::from(px[(y + 1) * w + x]) - f64::from(px[(y - 1) * w + x]);
            let mag = gx.hypot(gy);
            let theta = gy.atan2(gx).to_degrees().rem_euclid(180.0);
            let pos = theta / step - 0.5;
            let lower = pos.floor();
            let b0 = (lower as i64).rem_euclid(PHOG_BINS as i64) as u16;
            let b1 = (b0 + 1) % PHOG_BINS as u16;
            bins.push((b0, b1, (pos - lower) as f32));
            weights.push(mag as f32);
        }
    }
    let total: f64 = weights.iter().map(|&m| f64::from(m)).sum();
    if !(total > 1e-9 * (mw * mh) as f64 && total.is_finite()) {
        return Err(FeatureError::ConstantImage);
    }
    let votes = Votes {
        width: mw,
        bins: &bins,
        weights: &weights,
    };
    let blocks = pyramid::blocks(mw, mh, levels, false);
    pyramid::describe(&votes, &blocks, PHOG_BINS, Pooling::PerLevel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertical_stripes_vote_into_the_horizontal_gradient_bins() {
        let image = GreyImage::from_fn(34, 34, |x, _| if (x / 3) % 2 == 0 { 0.0 } else { 1.0 });
        let d = phog(&image, 1).unwrap();
        // Level 0 cell: gradient along x is θ = 0°, split between bins 0 and 11.
        let level0 = &d[..PHOG_BINS];
        let edge = level0[0] + level0[PHOG_BINS - 1];
        let rest: f64 = level0[1..PHOG_BINS - 1].iter().sum();
        assert!(edge > 0.0 && rest < 1e-9, "{level0:?}");
        assert_eq!(d.len(), phog_dim(1));
    }
}
