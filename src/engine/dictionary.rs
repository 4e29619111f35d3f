//! A column store for the dictionary `A ∈ Rⁿˣᵐ`, one column per earlier observation.
//!
//! Columns live contiguously in column-major order, so [`Dictionary::as_mat`] is a zero-copy
//! faer view. Appending a column is amortised O(n); dropping columns from the front (temporal
//! window, sliding map) moves a start offset and compacts only when the dead prefix outgrows
//! the live part, so it is amortised O(n) per dropped column too. Each column keeps the norm it
//! had before normalisation. Columns are scaled to unit norm by default (what the tasks use),
//! checked to have it, or kept as given for the general lasso. Beside the columns lives their
//! `f32` copy with one error factor per column (`engine::mirror`), read by the screening
//! passes over the whole map: half the bytes of the `f64` columns.

use super::mirror::{correlate_single, single_column};
use super::{check_finite, EngineError, Result};
use faer::MatRef;

/// Whether columns are scaled to unit norm on entry or required to have it already.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normalization {
    /// Scale each column to unit ℓ2 norm; zero-norm columns are an error.
    #[default]
    Normalize,
    /// Require unit norm (to 1e-6 relative); anything else is an error.
    Require,
    /// Keep columns exactly as given (any non-zero norm): the general lasso on A.
    AsGiven,
}

/// Tolerance on `|‖a‖₂ − 1|` when unit norm is required.
pub const UNIT_NORM_TOLERANCE: f64 = 1e-6;

/// A growable column store with implicit identity block.
#[derive(Debug, Clone, Default)]
pub struct Dictionary {
    rows: usize,
    start: usize,
    data: Vec<f64>,
    norms: Vec<f64>,
    normalization: Normalization,
    single: Vec<f32>,
    single_errors: Vec<f64>,
}

impl Dictionary {
    /// An empty dictionary for observations of length `rows`.
    pub fn new(rows: usize, normalization: Normalization) -> Self {
        Dictionary {
            rows,
            start: 0,
            data: Vec::new(),
            norms: Vec::new(),
            normalization,
            single: Vec::new(),
            single_errors: Vec::new(),
        }
    }

    /// An empty dictionary with room for `capacity` columns before reallocating.
    pub fn with_capacity(rows: usize, capacity: usize, normalization: Normalization) -> Self {
        let mut dictionary = Self::new(rows, normalization);
        dictionary.data.reserve(rows * capacity);
        dictionary.norms.reserve(capacity);
        dictionary.single.reserve(rows * capacity);
        dictionary.single_errors.reserve(capacity);
        dictionary
    }

    /// Builds a dictionary from `cols` columns stored column-major in `data`.
    pub fn from_col_major(
        rows: usize,
        cols: usize,
        data: &[f64],
        normalization: Normalization,
    ) -> Result<Self> {
        if data.len() != rows * cols {
            return Err(EngineError::DimensionMismatch {
                what: "dictionary data length",
                expected: rows * cols,
                found: data.len(),
            });
        }
        let mut dictionary = Self::with_capacity(rows, cols, normalization);
        if rows > 0 {
            for column in data.chunks_exact(rows) {
                dictionary.push(column)?;
            }
        } else {
            dictionary.norms.resize(cols, 0.0);
            dictionary.single_errors.resize(cols, 0.0);
        }
        Ok(dictionary)
    }

    /// Appends one column, normalising or checking it; returns its index.
    pub fn push(&mut self, column: &[f64]) -> Result<usize> {
        self.store(column, false)
    }

    /// Appends a column that a dictionary like this one normalised before (read back from a
    /// saved map): with [`Normalization::Normalize`] a column of unit norm (to
    /// [`UNIT_NORM_TOLERANCE`]) is stored bit for bit instead of being divided by its norm
    /// again, so a restored dictionary holds exactly the columns it held; otherwise as
    /// [`Dictionary::push`].
    pub fn push_restored(&mut self, column: &[f64]) -> Result<usize> {
        self.store(column, true)
    }

    /// [`Dictionary::push`]; `restored`: a unit column is kept as it is under `Normalize`.
    fn store(&mut self, column: &[f64], restored: bool) -> Result<usize> {
        let names = ("dictionary column length", "dictionary column");
        let index = self.cols();
        let norm = checked_norm(self.rows, index, column, self.normalization, names)?;
        match self.normalization {
            Normalization::Normalize if restored && (norm - 1.0).abs() <= UNIT_NORM_TOLERANCE => {
                self.data.extend_from_slice(column)
            }
            Normalization::Normalize => self.data.extend(column.iter().map(|v| v / norm)),
            Normalization::Require | Normalization::AsGiven => self.data.extend_from_slice(column),
        }
        self.norms.push(norm);
        let stored = &self.data[self.data.len() - self.rows..];
        let error = single_column(stored, &mut self.single);
        self.single_errors.push(error);
        Ok(index)
    }

    /// Drops the `count` oldest columns (all of them if fewer remain).
    pub fn drop_front(&mut self, count: usize) {
        let count = count.min(self.cols());
        self.start += count;
        if self.start > self.cols() {
            self.data.drain(..self.start * self.rows);
            self.norms.drain(..self.start);
            self.single.drain(..self.start * self.rows);
            self.single_errors.drain(..self.start);
            self.start = 0;
        }
    }

    /// Removes all columns, keeping the allocation.
    pub fn clear(&mut self) {
        self.data.clear();
        self.norms.clear();
        self.single.clear();
        self.single_errors.clear();
        self.start = 0;
    }

    /// Length `n` of each column.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of live columns `m`.
    pub fn cols(&self) -> usize {
        self.norms.len() - self.start
    }

    /// Whether there are no columns.
    pub fn is_empty(&self) -> bool {
        self.cols() == 0
    }

    /// Column `j` (0 = oldest live column).
    pub fn column(&self, j: usize) -> &[f64] {
        let offset = (self.start + j) * self.rows;
        &self.data[offset..offset + self.rows]
    }

    /// Norm column `j` had when it was appended.
    pub fn original_norm(&self, j: usize) -> f64 {
        self.norms[self.start + j]
    }

    /// `‖a_j‖₂` of the stored column: 1 when columns were normalised on entry, else the norm
    /// measured on entry.
    pub fn column_norm(&self, j: usize) -> f64 {
        match self.normalization {
            Normalization::Normalize => 1.0,
            Normalization::Require | Normalization::AsGiven => self.original_norm(j),
        }
    }

    /// The live columns, column-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.data[self.start * self.rows..]
    }

    /// The live columns as an n×m faer view.
    pub fn as_mat(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(self.as_slice(), self.rows, self.cols())
    }

    /// `out ≈ Aᵀv` from the `f32` copy, each entry within [`Dictionary::single_errors`]`[j]·‖v‖₂`
    /// of the exact product.
    pub fn correlate_single(&self, v: &[f64], out: &mut [f64]) {
        let copy = &self.single[self.start * self.rows..];
        correlate_single(copy, self.rows, v, &mut out[..self.cols()]);
    }

    /// The error factor of every live column in [`Dictionary::correlate_single`] (infinite
    /// for a column that does not fit in `f32`).
    pub fn single_errors(&self) -> &[f64] {
        &self.single_errors[self.start..]
    }

    /// `‖a_j‖₂` of every stored column, or `None` when they were normalised on entry.
    pub fn column_norms(&self) -> Option<&[f64]> {
        match self.normalization {
            Normalization::Normalize => None,
            Normalization::Require | Normalization::AsGiven => Some(&self.norms[self.start..]),
        }
    }

    /// How columns are admitted.
    pub fn normalization(&self) -> Normalization {
        self.normalization
    }

    /// The first `cols` live columns (all of them if fewer), read in place.
    pub fn prefix(&self, cols: usize) -> Prefix<'_> {
        Prefix {
            dictionary: self,
            cols: cols.min(self.cols()),
        }
    }
}

/// The oldest columns of a [`Dictionary`], read in place: since columns are only appended
/// at the end, exactly the map the dictionary was when it held that many columns, so a solve
/// on it answers as a solve on that earlier dictionary would, bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct Prefix<'a> {
    dictionary: &'a Dictionary,
    cols: usize,
}

impl Prefix<'_> {
    /// Length `n` of each column.
    pub fn rows(&self) -> usize {
        self.dictionary.rows
    }

    /// Number of columns in the view.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Whether the view holds no column.
    pub fn is_empty(&self) -> bool {
        self.cols == 0
    }

    /// Column `j` (0 = oldest live column).
    pub fn column(&self, j: usize) -> &[f64] {
        assert!(
            j < self.cols,
            "column {j} outside a prefix of {}",
            self.cols
        );
        self.dictionary.column(j)
    }

    /// The view's columns, column-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.dictionary.as_slice()[..self.cols * self.rows()]
    }

    /// The view as an n×m faer view.
    pub fn as_mat(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(self.as_slice(), self.rows(), self.cols)
    }

    /// [`Dictionary::correlate_single`] over the view's columns.
    pub fn correlate_single(&self, v: &[f64], out: &mut [f64]) {
        let d = self.dictionary;
        let copy = &d.single[d.start * d.rows..(d.start + self.cols) * d.rows];
        correlate_single(copy, d.rows, v, &mut out[..self.cols]);
    }

    /// [`Dictionary::single_errors`] of the view's columns.
    pub fn single_errors(&self) -> &[f64] {
        &self.dictionary.single_errors()[..self.cols]
    }

    /// [`Dictionary::column_norms`] of the view's columns.
    pub fn column_norms(&self) -> Option<&[f64]> {
        (self.dictionary.column_norms()).map(|norms| &norms[..self.cols])
    }

    /// [`Dictionary::column_norm`] of column `j`.
    pub fn column_norm(&self, j: usize) -> f64 {
        self.dictionary.column_norm(j)
    }
}

/// The checks every map store makes of a column it admits as its column `index`: `rows`
/// values, all finite, a non-zero norm and, under [`Normalization::Require`], unit norm (to
/// [`UNIT_NORM_TOLERANCE`]); returns the norm. `names` are what the errors call the column's
/// length and the column (`("map column length", "map column")`).
pub(super) fn checked_norm(
    rows: usize,
    index: usize,
    column: &[f64],
    normalization: Normalization,
    names: (&'static str, &'static str),
) -> Result<f64> {
    if column.len() != rows {
        return Err(EngineError::DimensionMismatch {
            what: names.0,
            expected: rows,
            found: column.len(),
        });
    }
    check_finite(names.1, column)?;
    let norm = column.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm == 0.0 || !norm.is_finite() {
        return Err(EngineError::ZeroNormColumn(index));
    }
    if normalization == Normalization::Require && (norm - 1.0).abs() > UNIT_NORM_TOLERANCE {
        return Err(EngineError::NotUnitNorm {
            column: index,
            norm,
        });
    }
    Ok(norm)
}
