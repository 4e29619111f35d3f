//! Histogram of oriented gradients (Dalal & Triggs). The image is area-averaged to `W×H`;
//! gradients are centred differences `g_x = I(x+1, y) − I(x−1, y)`, `g_y = I(x, y+1) − I(x, y−1)`
//! (indices clamped at the borders); each pixel votes its magnitude `‖g‖` into its 8×8-pixel
//! cell, split linearly between the two nearest of 9 unsigned orientation bins centred at
//! `20°·b + 10°` (`θ = atan2(g_y, g_x) mod 180°`, bins wrap around at 180°; no spatial
//! interpolation). Blocks of 2×2 cells with a stride of one cell are L2-Hys normalised
//! (`v ← v / √(‖v‖² + ε²)`, clip at 0.2, normalise again) and concatenated in row-major block
//! order, each block listing its cells top-left, top-right, bottom-left, bottom-right and each
//! cell its 9 bins; the result is scaled to unit ℓ2 norm. For `hog:64x48`: 8×6 cells,
//! 7×5 blocks, 7·5·36 = 1260 values. An image without gradient is
//! [`FeatureError::ConstantImage`].

use super::resize::resize_area;
use super::{FeatureError, GreyImage, Result};

/// Cell side in pixels.
pub const CELL: usize = 8;
/// Number of unsigned orientation bins over 0–180°.
pub const BINS: usize = 9;
const EPS: f64 = 1e-9;
const CLIP: f64 = 0.2;

fn l2_hys(v: &mut [f64]) {
    let norm = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() + EPS * EPS).sqrt();
    let n = norm(v);
    v.iter_mut().for_each(|x| *x = (*x / n).min(CLIP));
    let n = norm(v);
    v.iter_mut().for_each(|x| *x /= n);
}

/// Per-cell orientation histograms of `image` resized to `width × height`:
/// `cells_y × cells_x × 9` values, row-major. Errors with `ConstantImage` if no gradient.
pub(crate) fn cell_histograms(image: &GreyImage, width: usize, height: usize) -> Result<Vec<f64>> {
    let img = resize_area(image, width, height);
    let (ncx, ncy) = (width / CELL, height / CELL);
    let mut hist = vec![0.0f64; ncx * ncy * BINS];
    let at = |x: usize, y: usize| img[y * width + x];
    let mut total = 0.0;
    for y in 0..ncy * CELL {
        let (ym, yp) = (y.saturating_sub(1), (y + 1).min(height - 1));
        for x in 0..ncx * CELL {
            let (xm, xp) = (x.saturating_sub(1), (x + 1).min(width - 1));
            let gx = at(xp, y) - at(xm, y);
            let gy = at(x, yp) - at(x, ym);
            let mag = gx.hypot(gy);
            if mag == 0.0 {
                continue;
            }
            total += mag;
            let theta = gy.atan2(gx).to_degrees().rem_euclid(180.0);
            let pos = theta / (180.0 / BINS as f64) - 0.5;
            let lower = pos.floor();
            let frac = pos - lower;
            let b0 = (lower as i64).rem_euclid(BINS as i64) as usize;
            let b1 = (b0 + 1) % BINS;
            let cell = ((y / CELL) * ncx + x / CELL) * BINS;
            hist[cell + b0] += mag * (1.0 - frac);
            hist[cell + b1] += mag * frac;
        }
    }
    if !total.is_finite() || total <= 1e-9 * (width * height) as f64 {
        return Err(FeatureError::ConstantImage);
    }
    Ok(hist)
}

/// The `hog:WxH` descriptor of `image` (unit ℓ2 norm).
pub(crate) fn hog(image: &GreyImage, width: usize, height: usize) -> Result<Vec<f64>> {
    let hist = cell_histograms(image, width, height)?;
    let (ncx, ncy) = (width / CELL, height / CELL);
    let mut out = Vec::with_capacity((ncx - 1) * (ncy - 1) * 4 * BINS);
    let cell = |cx: usize, cy: usize| &hist[(cy * ncx + cx) * BINS..(cy * ncx + cx + 1) * BINS];
    for by in 0..ncy - 1 {
        for bx in 0..ncx - 1 {
            let start = out.len();
            out.extend_from_slice(cell(bx, by));
            out.extend_from_slice(cell(bx + 1, by));
            out.extend_from_slice(cell(bx, by + 1));
            out.extend_from_slice(cell(bx + 1, by + 1));
            l2_hys(&mut out[start..]);
        }
    }
    let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(FeatureError::ConstantImage);
    }
    out.iter_mut().for_each(|x| *x /= norm);
    Ok(out)
}
