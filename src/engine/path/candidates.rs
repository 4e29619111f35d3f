//! The working set's columns, copied out of the map once per round as unit vectors with their
//! weights `1/‖a‖` and first correlations, column-major, and row-major on demand (the path's
//! row events read rows).

use crate::engine::dense::{transpose, transpose_times};
use crate::engine::map_access::MapAccess;
use std::sync::{Mutex, OnceLock, PoisonError};

/// The working set: a few dictionary columns copied out, column- and row-major.
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    n: usize,
    pub(super) columns: Vec<usize>,
    pub(super) col_major: Vec<f64>,
    /// The rows, built on the first row event only (a path without one never pays for it).
    row_major: OnceLock<Vec<f64>>,
    /// The previous row buffer, kept for its allocation.
    spare_rows: SpareBuffer,
    /// `Â_Wᵀ b` for the unit-norm copies `â = a/‖a‖`.
    pub(super) c0: Vec<f64>,
    /// `1/‖a_p‖`: the weight of candidate p in the weighted lasso on unit columns.
    pub(super) weights: Vec<f64>,
}

impl Candidates {
    /// Copies columns `columns` of `map` scaled to unit norm, with their first correlations
    /// taken from `c0_full`. A column of norm ν enters the path as `â = a/ν` with weight
    /// `1/ν` (`λ‖x‖₁` on A is `λ Σ |y_j|/ν_j` on Â with `y = ν x`), which keeps the factor as
    /// well conditioned as the directions of the columns allow, whatever their norms.
    pub fn gather(&mut self, map: &dyn MapAccess, columns: &[usize], c0_full: &[f64]) {
        let n = map.rows();
        self.n = n;
        self.columns.clear();
        self.columns.extend_from_slice(columns);
        self.col_major.clear();
        self.c0.clear();
        self.weights.clear();
        map.prefetch(columns);
        for &j in columns {
            let column = map.column(j);
            let norm = map.column_norm(j);
            let scale = if norm > 0.0 { 1.0 / norm } else { 1.0 };
            self.col_major.extend(column.iter().map(|v| v * scale));
            self.c0.push(c0_full[j] * scale);
            self.weights.push(scale);
        }
        if let Some(rows) = self.row_major.take() {
            self.spare_rows.put(rows);
        }
    }

    /// Number of candidate columns w.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Dictionary index of candidate `p`.
    pub fn index(&self, p: usize) -> usize {
        self.columns[p]
    }

    /// The unit copies of candidates `from..` as one n-row column-major block.
    pub(super) fn block_from(&self, from: usize) -> &[f64] {
        &self.col_major[from * self.n..]
    }

    /// Candidate `p` as a column.
    pub fn column(&self, p: usize) -> &[f64] {
        &self.col_major[p * self.n..(p + 1) * self.n]
    }

    pub(super) fn row(&self, i: usize) -> &[f64] {
        let (n, w) = (self.n, self.len());
        let rows = self.row_major.get_or_init(|| {
            let mut rows = self.spare_rows.take();
            rows.clear();
            rows.resize(n * w, 0.0);
            transpose(&self.col_major, n, w, &mut rows);
            rows
        });
        &rows[i * w..(i + 1) * w]
    }

    /// The weight `1/‖a_p‖` of candidate `p`.
    pub fn weight(&self, p: usize) -> f64 {
        self.weights[p]
    }

    /// `out = A_Wᵀ v`.
    pub(super) fn correlate(&self, v: &[f64], out: &mut [f64]) {
        transpose_times(&self.col_major, self.n, v, out);
    }
}

/// A buffer kept only for its allocation, shareable between threads (a solver may be moved
/// or shared across threads, e.g. from Python); a clone starts empty.
#[derive(Debug, Default)]
struct SpareBuffer(Mutex<Vec<f64>>);

impl SpareBuffer {
    fn put(&mut self, buffer: Vec<f64>) {
        *self.0.get_mut().unwrap_or_else(PoisonError::into_inner) = buffer;
    }

    fn take(&self) -> Vec<f64> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }
}

impl Clone for SpareBuffer {
    fn clone(&self) -> Self {
        SpareBuffer::default()
    }
}
