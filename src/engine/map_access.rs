//! What the working-set solver asks of the map `A ∈ Rⁿˣᵐ`, behind one trait.
//!
//! A solve needs three things of the map: its columns by index (for the few candidates it
//! works on), the full product `Aᵀv` (one pass: the first correlations `Aᵀb` and the
//! certificate `Aᵀr`), and, from that product, the columns with the largest `|aⱼᵀv|` together
//! with the largest value among all the others. [`MapAccess::top_correlations`] answers the
//! last question; the dense in-memory [`Dictionary`] implements it with one pass and a
//! selection, and [`ShardedMap`](super::ShardedMap) shows how a map split across shards (or machines, or a vector
//! database) answers it: each shard returns its own top k and the largest of its rest, and the
//! merge keeps the global top k and the largest of everything else. A map on shards answers a
//! solve's two gathers the same way ([`MapAccess::screened_top`] for the first correlations,
//! [`MapAccess::round_correlations`] for each round's certificate pass), so that only the
//! columns that can matter travel and the certificate still covers every column. A map an
//! online task grows ([`GrowingMap`]) also takes new columns.

use super::certificate::correlate_matrix;
use super::dictionary::Prefix;
use super::scan::visit_above;
use super::Dictionary;
use std::borrow::Cow;
use std::cell::Cell;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The columns with the largest `|aⱼᵀv|` and the largest value over all other columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopCorrelations {
    /// `(j, aⱼᵀv)`, sorted by decreasing `|aⱼᵀv|`.
    pub best: Vec<(usize, f64)>,
    /// `max |aⱼᵀv|` over the columns not in `best` (0 when there are none).
    pub rest_max: f64,
}

/// A solve round's certificate pass as a map split across shards answers it: the exact
/// `aⱼᵀr` where it can matter and one bound for all the other columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoundCorrelations {
    /// `(j, aⱼᵀr)` by increasing `j`: every column whose `|aⱼᵀr|` can reach λ and every
    /// column asked for.
    pub exact: Vec<(usize, f64)>,
    /// An upper bound, below λ, on `|aⱼᵀr|` over every other column (0 when there is none).
    pub rest_max: f64,
    /// Whether some shard read all its columns.
    pub full: bool,
}

/// Read access to a dictionary for the working-set solver.
pub trait MapAccess {
    /// Length `n` of each column.
    fn rows(&self) -> usize;
    /// Number of columns `m`.
    fn cols(&self) -> usize;
    /// Column `j`: borrowed from an `f64` store, made for the caller from any other.
    fn column(&self, j: usize) -> Cow<'_, [f64]>;
    /// A hint that [`MapAccess::column`] is about to be asked for each of `columns` (a map
    /// whose columns live elsewhere fetches them together); nothing by default.
    fn prefetch(&self, _columns: &[usize]) {}
    /// `‖a_j‖₂`.
    fn column_norm(&self, j: usize) -> f64 {
        self.column_norms().map_or(1.0, |norms| norms[j])
    }
    /// `‖a_j‖₂` of every column, or `None` when every column has unit norm.
    fn column_norms(&self) -> Option<&[f64]>;
    /// `out = Aᵀv` (length m): one pass over the map.
    fn correlate_all(&self, v: &[f64], out: &mut [f64]);
    /// `out ≈ Aᵀv` from a cheaper copy of the map, each entry within
    /// [`MapAccess::screen_errors`]`[j]·‖v‖₂` of the exact one (exact by default).
    fn screen_all(&self, v: &[f64], out: &mut [f64]) {
        self.correlate_all(v, out);
    }
    /// The error factor `ρ_j` of every column in [`MapAccess::screen_all`], whose entries are
    /// within `ρ_j‖v‖₂` of `aⱼᵀv`; `None` when it is exact.
    fn screen_errors(&self) -> Option<&[f64]> {
        None
    }
    /// `out[j] = aⱼᵀv` for the listed columns only (the other entries are left alone).
    fn correlate_columns(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
        for &j in columns {
            out[j] = super::kernels::long_dot(&self.column(j), v);
        }
    }
    /// The `k` columns with the largest screened `|aⱼᵀv|` ([`MapAccess::screen_all`]), when
    /// the map selects them itself (each shard sends its own top k); `None`, the default: the
    /// solver screens the whole product and selects.
    fn screened_top(&self, _v: &[f64], _k: usize) -> Option<TopCorrelations> {
        None
    }
    /// A solve round's certificate pass done where the columns live (`first`: the solve's
    /// first round; each shard keeps its columns' bounds between rounds, as
    /// [`crate::engine::ShardRounds`] does); `None`, the default: the solver screens
    /// `Aᵀr` itself.
    fn round_correlations(
        &self,
        _r: &[f64],
        _lambda: f64,
        _exact: &[usize],
        _first: bool,
    ) -> Option<RoundCorrelations> {
        None
    }
    /// The `k` columns with the largest `|aⱼᵀv|` and the largest value among the rest.
    fn top_correlations(&self, v: &[f64], k: usize) -> TopCorrelations {
        let mut all = vec![0.0; self.cols()];
        self.correlate_all(v, &mut all);
        select_top(&all, k, 0)
    }
}

/// The dense in-memory map, and any prefix of it, answer alike: `$map` is the type.
macro_rules! dense_map_access {
    ($map:ty) => {
        impl MapAccess for $map {
            fn rows(&self) -> usize {
                <$map>::rows(self)
            }

            fn cols(&self) -> usize {
                <$map>::cols(self)
            }

            fn column(&self, j: usize) -> Cow<'_, [f64]> {
                Cow::Borrowed(<$map>::column(self, j))
            }

            fn column_norm(&self, j: usize) -> f64 {
                <$map>::column_norm(self, j)
            }

            fn column_norms(&self) -> Option<&[f64]> {
                <$map>::column_norms(self)
            }

            fn correlate_all(&self, v: &[f64], out: &mut [f64]) {
                correlate_matrix(self.as_mat(), v, out);
            }

            fn correlate_columns(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
                super::kernels::listed_dots(self.as_slice(), self.rows(), columns, v, out);
            }

            fn screen_all(&self, v: &[f64], out: &mut [f64]) {
                self.correlate_single(v, out);
            }

            fn screen_errors(&self) -> Option<&[f64]> {
                Some(self.single_errors())
            }
        }
    };
}

dense_map_access!(Dictionary);
dense_map_access!(Prefix<'_>);

/// A map that grows one column at a time, as an online task's map does (the loop detector's:
/// the in-memory [`Dictionary`], or a map whose columns live on a cluster's workers).
pub trait GrowingMap: MapAccess {
    /// Appends `column`, admitted as the map admits columns; returns its index.
    fn push(&mut self, column: &[f64]) -> super::Result<usize>;
    /// Whether a read of the map failed since it was opened (a remote map's call, whose
    /// answers are then not the map's); never for a map in memory.
    fn failed(&self) -> bool {
        false
    }
}

impl GrowingMap for Dictionary {
    fn push(&mut self, column: &[f64]) -> super::Result<usize> {
        Dictionary::push(self, column)
    }
}

/// The `k` entries of `values` with the largest magnitude (indices offset by `offset`),
/// sorted by decreasing magnitude (ties by increasing index), and the largest magnitude among
/// the others. One pass with a k-sized heap: no allocation of the order of `values.len()`.
pub fn select_top(values: &[f64], k: usize, offset: usize) -> TopCorrelations {
    let k = k.min(values.len());
    if k == 0 {
        return TopCorrelations {
            best: Vec::new(),
            rest_max: super::scan::max_abs(values),
        };
    }
    // A min-heap of the k best so far; entries at or below its smallest are skipped a block
    // at a time.
    let key = |j: usize| Reverse(rank_key(values[j], j));
    let mut heap: BinaryHeap<Reverse<u128>> = (0..k).map(key).collect();
    let smallest = |heap: &BinaryHeap<Reverse<u128>>| heap.peek().map_or(0.0, |r| key_abs(r.0));
    let floor = Cell::new(smallest(&heap));
    let mut evicted = 0.0f64;
    let skipped = visit_above(
        &values[k..],
        || floor.get(),
        |i, _| {
            let mut entry = heap.peek_mut().expect("the heap holds k > 0 entries");
            let Reverse(old) = std::mem::replace(&mut *entry, key(k + i));
            drop(entry);
            evicted = evicted.max(values[key_index(old)].abs());
            floor.set(smallest(&heap));
        },
    );
    let rest_max = skipped.max(evicted);
    // Ascending in the reversed key: by decreasing |v|, then increasing index.
    let best = heap
        .into_sorted_vec()
        .into_iter()
        .map(|Reverse(key)| {
            let j = key_index(key);
            (j + offset, values[j])
        })
        .collect();
    TopCorrelations { best, rest_max }
}

/// The top `k` of several shards' answers (indices already the map's): the union sorted by
/// decreasing magnitude (ties by increasing index, as [`select_top`] orders), and the largest
/// magnitude among the shards' rests and the entries left out.
pub fn merge_top(parts: impl IntoIterator<Item = TopCorrelations>, k: usize) -> TopCorrelations {
    let mut best = Vec::new();
    let mut rest_max = 0.0f64;
    for part in parts {
        rest_max = rest_max.max(part.rest_max);
        best.extend(part.best);
    }
    best.sort_unstable_by_key(|&(j, v)| Reverse(rank_key(v, j)));
    for &(_, v) in best.iter().skip(k) {
        rest_max = rest_max.max(v.abs());
    }
    best.truncate(k);
    TopCorrelations { best, rest_max }
}

/// One integer that orders entries by `|v|` (NaN as 0), then by lower index: the bits of a
/// non-negative float order as the float does, so comparisons are single integer compares.
fn rank_key(v: f64, j: usize) -> u128 {
    let bits = if v.is_nan() { 0 } else { v.abs().to_bits() };
    ((bits as u128) << 64) | (u64::MAX - j as u64) as u128
}

/// The `|v|` a [`rank_key`] was made from (0 for NaN).
fn key_abs(key: u128) -> f64 {
    f64::from_bits((key >> 64) as u64)
}

/// The index a [`rank_key`] was made from.
fn key_index(key: u128) -> usize {
    (u64::MAX - key as u64) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Normalization, ShardedMap};

    fn dictionary() -> Dictionary {
        let (n, m) = (4, 11);
        // Distinct columns (no ties in |aⱼᵀv|): a small linear congruential sequence.
        let data = crate::engine::test_values::values(n * m, 12345);
        Dictionary::from_col_major(n, m, &data, Normalization::Normalize).unwrap()
    }

    #[test]
    fn selection_returns_the_largest_magnitudes_and_the_rest() {
        let top = select_top(&[0.1, -0.9, 0.5, 0.3, -0.6], 2, 10);
        assert_eq!(top.best, vec![(11, -0.9), (14, -0.6)]);
        assert_eq!(top.rest_max, 0.5);
        let with_nan = select_top(&[f64::NAN, 0.1, -0.4, f64::NAN, 0.3], 2, 0);
        assert_eq!(with_nan.best, vec![(2, -0.4), (4, 0.3)]);
        assert_eq!(with_nan.rest_max, 0.1);
        let ties = select_top(&[0.5, -0.5, 0.5, 0.1], 2, 0);
        assert_eq!(ties.best, vec![(0, 0.5), (1, -0.5)]);
        let long: Vec<f64> = (0..1000).map(|i| ((i * 7919) % 1000) as f64).collect();
        let top = select_top(&long, 10, 0);
        let values: Vec<f64> = top.best.iter().map(|&(_, v)| v).collect();
        assert_eq!(
            values,
            (990..1000).rev().map(|v| v as f64).collect::<Vec<_>>()
        );
        assert_eq!(top.rest_max, 989.0);
        let all = select_top(&[0.2], 5, 0);
        assert_eq!(all.best, vec![(0, 0.2)]);
        assert_eq!(all.rest_max, 0.0);
    }

    #[test]
    fn sharded_map_answers_like_the_whole_map() {
        let whole = dictionary();
        let v = [0.3, -0.2, 0.9, 0.1];
        for shards in [1, 2, 3, 11] {
            let split = ShardedMap::split(&whole, shards);
            assert_eq!(split.cols(), whole.cols());
            for j in 0..whole.cols() {
                assert_eq!(&*MapAccess::column(&split, j), whole.column(j));
            }
            for k in [0, 1, 4, 20] {
                let a = whole.top_correlations(&v, k);
                let b = split.top_correlations(&v, k);
                assert_eq!(a.best.len(), b.best.len());
                for ((ja, ca), (jb, cb)) in a.best.iter().zip(&b.best) {
                    assert_eq!(ja, jb);
                    assert!((ca - cb).abs() < 1e-15);
                }
                assert!((a.rest_max - b.rest_max).abs() < 1e-15);
            }
            let (mut a, mut b) = (vec![0.0; whole.cols()], vec![0.0; whole.cols()]);
            whole.screen_all(&v, &mut a);
            split.screen_all(&v, &mut b);
            assert_eq!(a, b);
            assert_eq!(whole.screen_errors(), split.screen_errors());
            assert_eq!(whole.column_norms(), split.column_norms());
        }
    }
}
