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

/// Cells per side of the finest grid every block edge of an `levels + 1`-level pyramid lies
/// on: the `2^(L+1)` half-cells of level `L`.
const fn cells_per_side(levels: usize) -> usize {
    2 << levels
}

/// The blocks of a pyramid on the grid of [`cells_per_side`] cells, in cell units (level
/// order, then row-major; at each level the overlapping blocks after the grid cells).
fn cell_blocks(levels: usize, overlap: bool) -> Vec<Block> {
    let mut out = Vec::with_capacity(block_count(levels, overlap));
    for level in 0..=levels {
        let g = 1usize << level;
        // A half-cell of level `level` is `2^(levels − level)` finest cells.
        let unit = 1usize << (levels - level);
        let block = |hx: usize, hy: usize| Block {
            x0: hx * unit,
            x1: (hx + 2) * unit,
            y0: hy * unit,
            y1: (hy + 2) * unit,
            level,
        };
        for cy in 0..g {
            for cx in 0..g {
                out.push(block(2 * cx, 2 * cy));
            }
        }
        if overlap {
            for cy in 0..g.saturating_sub(1) {
                for cx in 0..g - 1 {
                    out.push(block(2 * cx + 1, 2 * cy + 1));
                }
            }
        }
    }
    out
}

/// The blocks of a pyramid over a `width × height` map (level order, then row-major;
/// at each level the overlapping blocks after the grid cells). The edges of level `l` are
/// those of its `2^(l+1)` half-cells, `⌊k · width / 2^(l+1)⌋`.
pub(crate) fn blocks(width: usize, height: usize, levels: usize, overlap: bool) -> Vec<Block> {
    let s = cells_per_side(levels);
    // `⌊k·2^(L−l) · w / 2^(L+1)⌋ = ⌊k · w / 2^(l+1)⌋`: the finest grid holds every edge.
    cell_blocks(levels, overlap)
        .into_iter()
        .map(|b| Block {
            x0: b.x0 * width / s,
            x1: b.x1 * width / s,
            y0: b.y0 * height / s,
            y1: b.y1 * height / s,
            level: b.level,
        })
        .collect()
}

/// One whole vote per pixel into bin `table[codes[p]]` (no vote where it is [`NO_VOTE`]) over
/// the pyramid's blocks on a `width × height` code map, Hellinger-mapped after `pooling` and
/// scaled to unit norm: the result of [`describe`] with unit votes, exactly (the counts are
/// integers either way), but each pixel is visited once, into its cell of the finest grid,
/// and each block's histogram is the sum of its cells'.
pub(crate) fn describe_codes(
    codes: &[u8],
    table: &[u16; 256],
    (width, height): (usize, usize),
    (levels, overlap): (usize, bool),
    nbins: usize,
    pooling: Pooling,
) -> Result<Vec<f64>> {
    let s = cells_per_side(levels);
    // `cell_of[x]`: the finest cell column holding pixel column x, times `nbins`.
    let mut cell_of = vec![0usize; width];
    let mut row_cell = vec![0usize; height];
    for k in 0..s {
        cell_of[k * width / s..(k + 1) * width / s].fill(k * nbins);
        row_cell[k * height / s..(k + 1) * height / s].fill(k);
    }
    let mut counts = vec![0u32; s * s * nbins];
    for (row, &r) in codes.chunks_exact(width).zip(&row_cell) {
        let cells = &mut counts[r * s * nbins..(r + 1) * s * nbins];
        for (&code, &at) in row.iter().zip(&cell_of) {
            let bin = table[usize::from(code)];
            if bin != NO_VOTE {
                cells[at + usize::from(bin)] += 1;
            }
        }
    }
    let blocks = cell_blocks(levels, overlap);
    let mut out = vec![0.0f64; blocks.len() * nbins];
    let mut hist = vec![0u32; nbins];
    for (b, dst) in blocks.iter().zip(out.chunks_exact_mut(nbins)) {
        hist.fill(0);
        for cy in b.y0..b.y1 {
            for cx in b.x0..b.x1 {
                let cell = &counts[(cy * s + cx) * nbins..(cy * s + cx + 1) * nbins];
                hist.iter_mut().zip(cell).for_each(|(h, c)| *h += c);
            }
        }
        dst.iter_mut()
            .zip(&hist)
            .for_each(|(d, &h)| *d = f64::from(h));
    }
    finish(out, &blocks, nbins, pooling)
}

/// The bin of [`describe_codes`]'s table that casts no vote.
pub(crate) const NO_VOTE: u16 = u16::MAX;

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
    finish(out, blocks, nbins, pooling)
}

/// The Hellinger map after `pooling` and the unit-norm scaling of the block histograms `out`.
fn finish(mut out: Vec<f64>, blocks: &[Block], nbins: usize, pooling: Pooling) -> Result<Vec<f64>> {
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

    #[test]
    fn counting_codes_by_cells_equals_voting_pixel_by_pixel() {
        // Odd sizes, so the cells are of unequal widths, and a table with unvoted codes.
        let mut table = [NO_VOTE; 256];
        for (code, bin) in table.iter_mut().enumerate().skip(3).take(40) {
            *bin = (code % 17) as u16;
        }
        for (width, height, levels) in [(37usize, 23usize, 2usize), (9, 30, 1), (64, 64, 3)] {
            let codes: Vec<u8> = (0..width * height)
                .map(|p| ((p * 2_654_435_761usize) >> 7) as u8 % 48)
                .collect();
            let bins: Vec<(u16, u16, f32)> = codes
                .iter()
                .map(|&c| {
                    let b = table[usize::from(c)];
                    let b = if b == NO_VOTE { 0 } else { b };
                    (b, b, 0.0)
                })
                .collect();
            let weights: Vec<f32> = codes
                .iter()
                .map(|&c| f32::from(u8::from(table[usize::from(c)] != NO_VOTE)))
                .collect();
            let votes = Votes {
                width,
                bins: &bins,
                weights: &weights,
            };
            for overlap in [false, true] {
                for pooling in [Pooling::PerBlock, Pooling::PerLevel] {
                    let by_pixel =
                        describe(&votes, &blocks(width, height, levels, overlap), 17, pooling)
                            .unwrap();
                    let by_cell = describe_codes(
                        &codes,
                        &table,
                        (width, height),
                        (levels, overlap),
                        17,
                        pooling,
                    )
                    .unwrap();
                    assert_eq!(
                        by_pixel, by_cell,
                        "{width}x{height} L{levels} {overlap} {pooling:?}"
                    );
                }
            }
        }
    }
}
