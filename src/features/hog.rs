//! Histogram of oriented gradients (Dalal & Triggs). The image is area-averaged to `W×H`;
//! gradients are centred differences `g_x = I(x+1, y) − I(x−1, y)`, `g_y = I(x, y+1) − I(x, y−1)`
//! (indices clamped at the borders); each pixel votes its magnitude `‖g‖` into its 8×8-pixel
//! cell, split linearly between the two nearest of 9 unsigned orientation bins centred at
//! `20°·b + 10°` (`θ = atan2(g_y, g_x) mod 180°`, bins wrap around at 180°; no spatial
//! interpolation). Blocks of 2×2 cells with a stride of one cell are L2-Hys normalised
//! (`v ← v / √(‖v‖² + ε²)`, clip at 0.2, normalise again) and concatenated in row-major block
//! order, each block listing its cells top-left, top-right, bottom-left, bottom-right and each
//! cell its 9 bins; the result is scaled to unit ℓ2 norm. For `hog:64x48`: 8×6 cells,
//! 7×5 blocks, 7·5·36 = 1260 values. `hog:WxH:shiftS` max-pools each cell's bins over the
//! cells within S of it before the blocks ([`hog_shift`]). An image without gradient is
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
    cell_histograms_of(&resize_area(image, width, height), width, height)
}

/// Per-cell orientation histograms of a `width × height` row-major image already resized.
pub(crate) fn cell_histograms_of(img: &[f64], width: usize, height: usize) -> Result<Vec<f64>> {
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
    blocks(&hist, width, height)
}

/// The `hog:WxH:shiftS` descriptor: every cell's histogram replaced, bin by bin, by the
/// maximum over the cells within `shift` cells of it (a `(2S+1)²` window clipped at the
/// borders), then blocks as in [`hog`]: a gradient that moves by up to S cells between two
/// views still meets itself, the price a blur of the layout. Same length as `hog:WxH`.
pub(crate) fn hog_shift(
    image: &GreyImage,
    width: usize,
    height: usize,
    shift: usize,
) -> Result<Vec<f64>> {
    let hist = cell_histograms(image, width, height)?;
    let pooled = pool(&hist, width / CELL, height / CELL, shift, shift);
    blocks(&pooled, width, height)
}

/// Every cell's bins (`ncy × ncx` cells of [`BINS`]) max-pooled over the cells within
/// `across` cells across and `down` cells down of it, the window clipped at the borders.
pub(crate) fn pool(hist: &[f64], ncx: usize, ncy: usize, across: usize, down: usize) -> Vec<f64> {
    let mut pooled = vec![0.0f64; hist.len()];
    for cy in 0..ncy {
        for cx in 0..ncx {
            let out = (cy * ncx + cx) * BINS;
            for y in cy.saturating_sub(down)..=(cy + down).min(ncy - 1) {
                for x in cx.saturating_sub(across)..=(cx + across).min(ncx - 1) {
                    let from = (y * ncx + x) * BINS;
                    for b in 0..BINS {
                        pooled[out + b] = pooled[out + b].max(hist[from + b]);
                    }
                }
            }
        }
    }
    pooled
}

/// L2-Hys blocks of 2×2 cells over the cell histograms `hist`, concatenated, unit norm.
pub(crate) fn blocks(hist: &[f64], width: usize, height: usize) -> Result<Vec<f64>> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cosine(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn pooling_over_cells_tolerates_a_shift_of_one_cell() {
        // A pattern of bars, and the same pattern moved right by one cell (8 pixels).
        let bars = |dx: usize| {
            GreyImage::from_fn(64, 48, move |x, y| {
                let x = (x + 64 - dx) % 64;
                (((x / 5) % 2) as f32) * 0.6 + (((x * 3 + y * 7) / 11 % 3) as f32) * 0.2
            })
        };
        let (a, b) = (bars(0), bars(8));
        let plain = cosine(&hog(&a, 64, 48).unwrap(), &hog(&b, 64, 48).unwrap());
        let pooled = (
            hog_shift(&a, 64, 48, 1).unwrap(),
            hog_shift(&b, 64, 48, 1).unwrap(),
        );
        assert_eq!(pooled.0.len(), 1260);
        assert!(cosine(&pooled.0, &pooled.1) > plain, "{plain}");
    }
}
