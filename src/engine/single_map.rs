//! A map stored in `f32`: half the memory of a [`Dictionary`]'s `f64` columns (and a third of
//! a `Dictionary` with its `f32` screening copy), for maps that must fit in memory.
//!
//! The map the engine solves over *is* the rounded one: column `a_j` holds the `f32` values
//! `â_j`, every product `âⱼᵀv` is summed in `f64` (`engine::mirror`'s kernel, one column at a
//! time, so a column's value does not depend on which others are computed with it) and every
//! norm `‖â_j‖₂` is measured on the stored values. The lasso, its path and its certificate are
//! then exact for `Â`, as they are for `A` on a `Dictionary`; the answers differ from those on
//! the `f64` map only by the rounding of A (relative 2⁻²⁴ per value), which is why this storage
//! is opt-in. The store is the values plus one `f64` norm per column: `4n + 8` bytes a column.

use super::dictionary::checked_norm;
use super::map_access::MapAccess;
use super::mirror::{column_dot, correlate_single};
use super::{Dictionary, EngineError, Normalization, Result};
use std::borrow::Cow;

/// A growable column store in `f32`, read by the solver through [`MapAccess`].
#[derive(Debug, Clone, Default)]
pub struct SingleMap {
    rows: usize,
    data: Vec<f32>,
    norms: Vec<f64>,
    normalization: Normalization,
}

impl SingleMap {
    /// An empty map for observations of length `rows`.
    pub fn new(rows: usize, normalization: Normalization) -> Self {
        SingleMap {
            rows,
            data: Vec::new(),
            norms: Vec::new(),
            normalization,
        }
    }

    /// An empty map with room for `capacity` columns before reallocating.
    pub fn with_capacity(rows: usize, capacity: usize, normalization: Normalization) -> Self {
        let mut map = Self::new(rows, normalization);
        map.data.reserve(rows * capacity);
        map.norms.reserve(capacity);
        map
    }

    /// Builds a map from `cols` columns stored column-major in `data`.
    pub fn from_col_major(
        rows: usize,
        cols: usize,
        data: &[f64],
        normalization: Normalization,
    ) -> Result<Self> {
        if data.len() != rows * cols {
            return Err(EngineError::DimensionMismatch {
                what: "map data length",
                expected: rows * cols,
                found: data.len(),
            });
        }
        let mut map = Self::with_capacity(rows, cols, normalization);
        if rows == 0 && cols > 0 {
            return Err(EngineError::ZeroNormColumn(0));
        }
        for column in data.chunks_exact(rows.max(1)) {
            map.push(column)?;
        }
        Ok(map)
    }

    /// The columns of `dictionary`, rounded to `f32` (normalised columns stay as they are
    /// before rounding, so the rounded columns are within 2⁻²⁴ of unit norm).
    pub fn from_dictionary(dictionary: &Dictionary) -> Result<Self> {
        let normalization = match dictionary.normalization() {
            Normalization::Normalize | Normalization::Require => Normalization::Require,
            Normalization::AsGiven => Normalization::AsGiven,
        };
        let (rows, cols) = (dictionary.rows(), dictionary.cols());
        Self::from_col_major(rows, cols, dictionary.as_slice(), normalization)
    }

    /// Appends one column (normalised in `f64` or checked, then rounded); returns its index.
    pub fn push(&mut self, column: &[f64]) -> Result<usize> {
        let index = self.cols();
        let names = ("map column length", "map column");
        let norm = checked_norm(self.rows, index, column, self.normalization, names)?;
        let scale = match self.normalization {
            Normalization::Normalize => 1.0 / norm,
            Normalization::Require | Normalization::AsGiven => 1.0,
        };
        let start = self.data.len();
        self.data.extend(column.iter().map(|&v| (v * scale) as f32));
        let stored = &self.data[start..];
        // A value too large or too small for f32 would change the column beyond recognition.
        let fits = stored.iter().all(|s| s.is_finite()) && stored.iter().any(|&s| s != 0.0);
        if !fits {
            self.data.truncate(start);
            return Err(EngineError::NotSingle(index));
        }
        self.norms.push(stored_norm(stored));
        Ok(index)
    }

    /// Length `n` of each column.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns `m`.
    pub fn cols(&self) -> usize {
        self.norms.len()
    }

    /// Whether there are no columns.
    pub fn is_empty(&self) -> bool {
        self.norms.is_empty()
    }

    /// The stored values of column `j`.
    pub fn single_column(&self, j: usize) -> &[f32] {
        &self.data[j * self.rows..(j + 1) * self.rows]
    }

    /// Bytes held by the map's values and norms (allocations beyond them excluded).
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>() + self.norms.len() * std::mem::size_of::<f64>()
    }
}

/// `‖â‖₂` of stored values, summed in `f64`.
fn stored_norm(stored: &[f32]) -> f64 {
    stored
        .iter()
        .map(|&s| f64::from(s) * f64::from(s))
        .sum::<f64>()
        .sqrt()
}

impl MapAccess for SingleMap {
    fn rows(&self) -> usize {
        self.rows
    }

    fn cols(&self) -> usize {
        self.cols()
    }

    fn column(&self, j: usize) -> Cow<'_, [f64]> {
        Cow::Owned(
            self.single_column(j)
                .iter()
                .map(|&s| f64::from(s))
                .collect(),
        )
    }

    fn column_norms(&self) -> Option<&[f64]> {
        Some(&self.norms)
    }

    fn correlate_all(&self, v: &[f64], out: &mut [f64]) {
        correlate_single(&self.data, self.rows, v, &mut out[..self.cols()]);
    }

    fn correlate_columns(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
        for &j in columns {
            out[j] = column_dot(self.single_column(j), v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::test_values::values;

    #[test]
    fn products_are_those_of_the_rounded_columns() {
        let (n, m) = (13, 9);
        let data = values(n * m, 77);
        let map = SingleMap::from_col_major(n, m, &data, Normalization::Normalize).unwrap();
        let v = values(n, 5);
        let mut all = vec![0.0; m];
        map.correlate_all(&v, &mut all);
        let mut listed = vec![f64::NAN; m];
        map.correlate_columns(&v, &[7, 2, 8], &mut listed);
        for j in 0..m {
            let column = MapAccess::column(&map, j);
            let exact: f64 = column.iter().zip(&v).map(|(a, b)| a * b).sum();
            assert!((all[j] - exact).abs() <= 1e-14 * (1.0 + exact.abs()));
            assert!((map.norms[j] - 1.0).abs() < 1e-6);
            let rounded = (data[j * n..(j + 1) * n].iter())
                .map(|v| {
                    v / data[j * n..(j + 1) * n]
                        .iter()
                        .map(|x| x * x)
                        .sum::<f64>()
                        .sqrt()
                })
                .zip(column.iter())
                .all(|(exact, &stored)| (exact - stored).abs() <= 6e-8 * exact.abs().max(1e-30));
            assert!(
                rounded,
                "column {j} is not the rounding of the normalised column"
            );
        }
        // A listed column's value does not depend on which others are listed with it.
        for j in [7, 2, 8] {
            assert_eq!(listed[j].to_bits(), all[j].to_bits());
        }
        assert_eq!(map.bytes(), n * m * 4 + m * 8);
    }

    /// `max_j |âⱼᵀr| − λ` over the map's own columns and rows, and whether the support's
    /// correlations equal `λ·sign` (to `tolerance`), from the stored values alone.
    fn certified(map: &SingleMap, b: &[f64], x: &[f64], e: &[f64], lambda: f64) -> bool {
        let tolerance = 1e-8 * lambda.max(1.0);
        let mut r: Vec<f64> = b.iter().zip(e).map(|(b, e)| b - e).collect();
        for (j, &xj) in x.iter().enumerate() {
            for (ri, a) in r.iter_mut().zip(map.single_column(j)) {
                *ri -= xj * f64::from(*a);
            }
        }
        let columns = x.iter().enumerate().map(|(j, &xj)| {
            let c: f64 = (map.single_column(j).iter().zip(&r))
                .map(|(&a, r)| f64::from(a) * r)
                .sum();
            (c, xj)
        });
        let rows = r.iter().zip(e).map(|(&ri, &ei)| (ri, ei));
        columns.chain(rows).all(|(c, v)| match v {
            0.0 => c.abs() <= lambda + tolerance,
            v => (c - lambda * v.signum()).abs() <= tolerance,
        })
    }

    #[test]
    fn solves_are_certified_on_the_rounded_map_and_near_the_f64_answer() {
        use crate::engine::{Formulation, Homotopy, Status};
        let (n, m) = (24, 400);
        let data = values(n * m, 9);
        let whole = Dictionary::from_col_major(n, m, &data, Normalization::Normalize).unwrap();
        let single = SingleMap::from_dictionary(&whole).unwrap();
        for (q, lambda) in [(0, 0.05), (1, 0.01), (2, 0.2)] {
            // A revisit (column 3q + 7 with noise) and a new direction.
            let noise = values(n, 100 + q);
            let revisit: Vec<f64> = (whole.column(3 * q as usize + 7).iter().zip(&noise))
                .map(|(a, z)| a + 0.05 * z)
                .collect();
            for b in [revisit, values(n, 200 + q)] {
                let lasso = Formulation::Lasso { lambda };
                let ours = Homotopy::default().solve_on(&single, &b, lasso, true, None);
                let ours = ours.unwrap();
                let exact = Homotopy::default().solve_on(&whole, &b, lasso, true, None);
                let exact = exact.unwrap();
                assert_eq!(ours.status, Status::Solved);
                assert!(certified(&single, &b, &ours.x, &ours.e, lambda));
                let gap = (ours.objective - exact.objective).abs();
                assert!(gap <= 1e-6 * exact.objective, "objective {gap:e} apart");
            }
        }
    }

    #[test]
    fn bad_columns_are_refused_with_their_index() {
        let mut map = SingleMap::new(2, Normalization::Require);
        assert!(matches!(
            map.push(&[3.0, 4.0]),
            Err(EngineError::NotUnitNorm { column: 0, .. })
        ));
        let mut given = SingleMap::new(2, Normalization::AsGiven);
        assert!(given.push(&[1e300, 0.0]).is_err());
        assert!(given.push(&[1e-300, 0.0]).is_err());
        assert_eq!(given.push(&[0.5, 0.0]).unwrap(), 0);
        assert!(matches!(
            given.push(&[0.0, 0.0]),
            Err(EngineError::ZeroNormColumn(1))
        ));
        assert!(matches!(
            given.push(&[f64::NAN, 0.0]),
            Err(EngineError::NonFinite { .. })
        ));
        assert_eq!(given.cols(), 1);
    }
}
