//! Spatial pyramids of histograms, shared by CENTRIST and PHOG. A pyramid of `L + 1` levels
//! splits the image at level `l` into a `2^l × 2^l` grid of cells; with `overlap`, each level
//! `l ≥ 1` adds the `(2^l − 1)²` blocks of the same size centred on the grid's interior corners
//! (Wu & Rehg's 1 + 5 + 25 blocks for `L = 2`). Each block holds a histogram of per-pixel bin
//! votes; [`describe`] turns a block's counts `c` into `√(c / T)` (the Hellinger map, so the
//! cosine of two descriptors is a sum of Bhattacharyya coefficients), `T` the block's total or
//! its level's total ([`Pooling`]), and scales the whole vector to unit ℓ2 norm.

use super::{FeatureError, Result};

/// A half-open pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Block {
    /// First column.
    pub x0: usize,
    /// One past the last column.
    pub x1: usize,
    /// First row.
    pub y0: usize,
    /// One past the last row.
    pub y1: usize,
    /// Pyramid level of the block.
    pub level: usize,
}

/// Number of blocks of an `levels + 1`-level pyramid, with or without the overlapping blocks.
pub(crate) const fn block_count(levels: usize, overlap: bool) -> usize {
    let mut total = 0;
    let mut l = 0;
    while l <= levels {
        let g = 1 << l;
        total += g * g;
        if overlap && l > 0 {
            total += (g - 1) * (g - 1);
        }
        l += 1;
    }
    total
}

/// The blocks of a pyramid over a `width × height` map (level order, then row-major;
/// at each level the overlapping blocks after the grid cells).
pub(crate) fn blocks(width: usize, height: usize, levels: usize, overlap: bool) -> Vec<Block> {
    let mut out = Vec::with_capacity(block_count(levels, overlap));
    for level in 0..=levels {
        let g = 1usize << level;
        // Edges of the 2g half-cells along each axis.
        let ex = |k: usize| k * width / (2 * g);
        let ey = |k: usize| k * height / (2 * g);
        for cy in 0..g {
            for cx in 0..g {
                out.push(Block {
                    x0: ex(2 * cx),
                    x1: ex(2 * cx + 2),
                    y0: ey(2 * cy),
                    y1: ey(2 * cy + 2),
                    level,
                });
            }
        }
        if overlap {
            for cy in 0..g.saturating_sub(1) {
                for cx in 0..g - 1 {
                    out.push(Block {
                        x0: ex(2 * cx + 1),
                        x1: ex(2 * cx + 3),
                        y0: ey(2 * cy + 1),
                        y1: ey(2 * cy + 3),
                        level,
                    });
                }
            }
        }
    }
    out
}

/// Per-pixel votes over a map `width` pixels wide (row-major): pixel `p` votes `weights[p]`
/// (every vote is 1 when `weights` is empty), split between bins `bins[p].0` and `bins[p].1`
/// with the share `bins[p].2` going to the second.
pub(crate) struct Votes<'a> {
    /// Map width in pixels.
    pub width: usize,
    /// `(first bin, second bin, share of the second)` per pixel.
    pub bins: &'a [(u16, u16, f32)],
    /// Vote weight per pixel (empty: 1).
    pub weights: &'a [f32],
}

/// What each block's counts are divided by before the square root.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pooling {
    /// The block's own total: each block is a distribution (CENTRIST).
    PerBlock,
    /// The total of the block's level: a level is one distribution over cells × bins, so it
    /// keeps how much of the image's mass each cell holds (PHOG).
    PerLevel,
}

/// Histograms of `votes` (`nbins` bins) over `blocks`, Hellinger-mapped after `pooling`,
/// then the whole scaled to unit norm.
pub(crate) fn describe(
    votes: &Votes<'_>,
    blocks: &[Block],
    nbins: usize,
    pooling: Pooling,
) -> Result<Vec<f64>> {
    let mut out = vec![0.0f64; blocks.len() * nbins];
    for (b, hist) in blocks.iter().zip(out.chunks_mut(nbins)) {
        for y in b.y0..b.y1 {
            let row = y * votes.width;
            for x in b.x0..b.x1 {
                let p = row + x;
                let w = votes.weights.get(p).map_or(1.0, |&w| f64::from(w));
                let (b0, b1, share) = votes.bins[p];
                let share = f64::from(share);
                hist[b0 as usize] += w * (1.0 - share);
                hist[b1 as usize] += w * share;
            }
        }
    }
    let mut totals: Vec<f64> = out.chunks(nbins).map(|h| h.iter().sum()).collect();
    if pooling == Pooling::PerLevel {
        let levels = blocks.iter().map(|b| b.level + 1).max().unwrap_or(0);
        let mut level_total = vec![0.0; levels];
        for (b, t) in blocks.iter().zip(&totals) {
            level_total[b.level] += t;
        }
        for (b, t) in blocks.iter().zip(totals.iter_mut()) {
            *t = level_total[b.level];
        }
    }
    for (hist, total) in out.chunks_mut(nbins).zip(totals) {
        if total > 0.0 && total.is_finite() {
            hist.iter_mut().for_each(|h| *h = (*h / total).sqrt());
        } else {
            hist.iter_mut().for_each(|h| *h = 0.0);
        }
    }
    let norm = out.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(FeatureError::ConstantImage);
    }
    out.iter_mut().for_each(|v| *v /= norm);
    Ok(out)
}

/// Refuses an image too small for a pyramid of `levels` (one interior pixel per finest cell
/// beside a one-pixel border): the check every pyramid descriptor makes first.
pub(crate) fn check_size(image: &super::GreyImage, levels: usize) -> Result<()> {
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_counts_match_wu_and_rehg() {
        assert_eq!(block_count(2, true), 31);
        assert_eq!(block_count(2, false), 21);
        assert_eq!(block_count(3, false), 85);
        assert_eq!(blocks(64, 64, 2, true).len(), 31);
    }

    #[test]
    fn grid_cells_tile_the_region_exactly() {
        let b = blocks(10, 7, 1, false);
        let area: usize = b[1..].iter().map(|b| (b.x1 - b.x0) * (b.y1 - b.y0)).sum();
        assert_eq!(area, 70);
        assert_eq!((b[0].x0, b[0].x1, b[0].y0, b[0].y1), (0, 10, 0, 7));
    }
}
