//! Evidence per block of atoms: a class of `categorize` or a place of `match` owns a contiguous
//! range of dictionary columns, and its score is read from the per-column values over that
//! range, `s_i = Σ_{j∈A_i} v_j` ([`block_sums`], the sparse code's evidence) or
//! `s_i = max_{j∈A_i} v_j` ([`block_max`], the nearest-neighbour baseline's).

use std::ops::Range;

/// `Σ_{j∈block} values[j]` for every block, in block order.
pub fn block_sums(blocks: &[Range<usize>], values: &[f64]) -> Vec<f64> {
    blocks
        .iter()
        .map(|block| values[block.clone()].iter().sum())
        .collect()
}

/// `max_{j∈block} values[j]` for every block, in block order (−∞ for an empty block).
pub fn block_max(blocks: &[Range<usize>], values: &[f64]) -> Vec<f64> {
    blocks
        .iter()
        .map(|block| {
            values[block.clone()]
                .iter()
                .fold(f64::NEG_INFINITY, |a, &c| a.max(c))
        })
        .collect()
}

/// Contiguous blocks of the given sizes, in order: `[0..s₀, s₀..s₀+s₁, …]`.
pub fn blocks_of(sizes: impl IntoIterator<Item = usize>) -> Vec<Range<usize>> {
    let mut start = 0;
    sizes
        .into_iter()
        .map(|size| {
            let block = start..start + size;
            start += size;
            block
        })
        .collect()
}
