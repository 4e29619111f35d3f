//! The map split across the workers of a cluster (`l1place.shards`, on Dask): the store one
//! worker holds ([`MapShard`]) and the solve over all of them ([`solve_sharded`]).
//!
//! A shard is the engine's own [`Dictionary`] of some of the map's columns; it answers the
//! questions a solve asks of a map: the top k of its screened first correlations `Âᵀb`, each
//! round's pass over its columns ([`ShardRounds`]: the exact `aⱼᵀr` of the columns that can
//! reach λ and of the working set, and the largest bound of the rest, its bounds kept from one
//! round to the next), the exact `aⱼᵀv` of listed columns, and the columns themselves. The
//! solve runs in the calling process over [`ShardedAccess`], a [`MapAccess`] that sends each
//! question to the Python `ShardedMap` (which broadcasts it to the shards and gathers the
//! answers) and keeps the working set's columns it fetched. Every value is computed per column
//! with the kernels a one-process solve uses, and the columns a shard leaves out are below λ,
//! so the answer and its certificate over the whole map are the one-process ones.

use crate::arrays;
use crate::errors::IntoPy;
use crate::solve::Solution;
use l1place::engine::certificate::correlate;
use l1place::engine::map_access::{merge_top, select_top};
use l1place::engine::{
    Dictionary, Formulation, Homotopy, MapAccess, Normalization, RoundCorrelations, ShardRounds,
    TopCorrelations,
};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// Most listed columns whose products a solve computes here from their fetched values (the
/// working set's: at most the engine's largest first working set of 4,096, and those added
/// each round); a longer list is computed on the shards.
const LOCAL_PRODUCTS: usize = 8192;

/// Solves a shard keeps round state for at once (the oldest is dropped first).
const SOLVES_KEPT: usize = 4;

/// The next solve's id, unique in this process.
static NEXT_SOLVE: AtomicU64 = AtomicU64::new(1);

/// A shard's top k: indices, values and the largest magnitude among the rest.
type Top<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>, f64);

/// A shard's round: exact columns (local indices) and values, the rest's largest bound, and
/// whether it read all its columns.
type Round<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
);

/// The columns one worker holds: `MapShard(rows, normalize)`, filled by `extend(A)`.
#[pyclass(module = "l1place", name = "MapShard")]
pub struct MapShard {
    dictionary: Dictionary,
    /// Each running solve's bounds on this shard's correlations, by solve id.
    rounds: HashMap<u64, ShardRounds>,
}

/// A [`TopCorrelations`] as the arrays Python receives.
fn top_arrays<'py>(py: Python<'py>, top: TopCorrelations) -> Top<'py> {
    let indices = top.best.iter().map(|&(j, _)| j as i64).collect::<Vec<_>>();
    let values = top.best.iter().map(|&(_, c)| c).collect::<Vec<_>>();
    (
        PyArray1::from_vec(py, indices),
        PyArray1::from_vec(py, values),
        top.rest_max,
    )
}

/// `v` as a vector of length `rows`.
fn vector(v: &Bound<'_, PyAny>, rows: usize) -> PyResult<Vec<f64>> {
    let array = arrays::float64(v, "v", 1)?;
    let v = arrays::slice(arrays::vector(&array, "v")?).into_owned();
    if v.len() != rows {
        return Err(PyValueError::new_err(format!(
            "v has length {}, the shard's columns {rows}",
            v.len()
        )));
    }
    Ok(v)
}

impl MapShard {
    /// The listed local columns, checked against the shard's size.
    fn listed(&self, columns: PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
        let m = self.dictionary.cols();
        (columns.as_array().iter())
            .map(|&j| match usize::try_from(j) {
                Ok(j) if j < m => Ok(j),
                _ => Err(PyValueError::new_err(format!(
                    "column {j} is not in a shard of {m} columns"
                ))),
            })
            .collect()
    }
}

#[pymethods]
impl MapShard {
    /// An empty shard for columns of length `rows` (`normalize=False`: columns must already
    /// have unit norm, as `solve(..., normalize=False)`).
    #[new]
    #[pyo3(signature = (rows, normalize=true))]
    fn new(rows: usize, normalize: bool) -> Self {
        let normalization = if normalize {
            Normalization::Normalize
        } else {
            Normalization::Require
        };
        MapShard {
            dictionary: Dictionary::new(rows, normalization),
            rounds: HashMap::new(),
        }
    }

    /// Appends the columns of `a` (rows x k).
    fn extend(&mut self, py: Python<'_>, a: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = arrays::float64(a, "A", 2)?;
        let a = arrays::matrix(&a, "A")?;
        let dictionary = &mut self.dictionary;
        py.detach(|| {
            for column in a.columns() {
                dictionary.push(&arrays::slice(column))?;
            }
            Ok::<_, l1place::engine::EngineError>(())
        })
        .py()
    }

    /// Number of columns held.
    #[getter]
    fn cols(&self) -> usize {
        self.dictionary.cols()
    }

    /// Bytes of the columns held (`f64` values and their `f32` screening copy).
    #[getter]
    fn nbytes(&self) -> usize {
        self.dictionary.cols() * (self.dictionary.rows() * 12 + 16)
    }

    /// The screened correlations `Âᵀv` of every column (within `errors()[j]·‖v‖₂`).
    fn screen<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = vector(v, self.dictionary.rows())?;
        let mut out = vec![0.0; self.dictionary.cols()];
        py.detach(|| self.dictionary.screen_all(&v, &mut out));
        Ok(arrays::to_numpy1(py, out))
    }

    /// The error factor of every column's screened correlation.
    fn errors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.dictionary.single_errors())
    }

    /// `‖a_j‖₂` of every column, or None when columns were normalised on entry.
    fn norms<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        (self.dictionary.column_norms()).map(|norms| PyArray1::from_slice(py, norms))
    }

    /// The exact `a_jᵀv` of every column, by the one dense product a map in one process
    /// computes (whose entries do not depend on which columns are in the product).
    fn correlate_all<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = vector(v, self.dictionary.rows())?;
        let mut out = vec![0.0; self.dictionary.cols()];
        py.detach(|| correlate(&self.dictionary, &v, &mut out));
        Ok(arrays::to_numpy1(py, out))
    }

    /// The exact `a_jᵀv` of the listed columns, in their order.
    fn correlate<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
        columns: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = vector(v, self.dictionary.rows())?;
        let listed = self.listed(columns)?;
        let mut all = vec![0.0; self.dictionary.cols()];
        py.detach(|| self.dictionary.correlate_columns(&v, &listed, &mut all));
        Ok(arrays::to_numpy1(
            py,
            listed.iter().map(|&j| all[j]).collect(),
        ))
    }

    /// The listed columns as a rows x k array.
    fn columns<'py>(
        &self,
        py: Python<'py>,
        columns: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let listed = self.listed(columns)?;
        let n = self.dictionary.rows();
        let data: Vec<f64> = (listed.iter())
            .flat_map(|&j| self.dictionary.column(j).iter().copied())
            .collect();
        let array = PyArray1::from_vec(py, data).reshape([listed.len(), n])?;
        Ok(array.transpose()?.cast_into::<PyArray2<f64>>()?)
    }

    /// `(indices, values, rest_max)`: the `k` columns with the largest exact `|a_jᵀv|` (by
    /// decreasing magnitude) and the largest magnitude among the others.
    fn top<'py>(&self, py: Python<'py>, v: &Bound<'py, PyAny>, k: usize) -> PyResult<Top<'py>> {
        let v = vector(v, self.dictionary.rows())?;
        let mut all = vec![0.0; self.dictionary.cols()];
        let all_columns: Vec<usize> = (0..all.len()).collect();
        let top = py.detach(|| {
            self.dictionary
                .correlate_columns(&v, &all_columns, &mut all);
            select_top(&all, k, 0)
        });
        Ok(top_arrays(py, top))
    }

    /// `(indices, values, rest_max)`: the `k` columns with the largest screened `|Âᵀv|` (as
    /// `screen`) and the largest magnitude among the others.
    fn screen_top<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
        k: usize,
    ) -> PyResult<Top<'py>> {
        let v = vector(v, self.dictionary.rows())?;
        let mut all = vec![0.0; self.dictionary.cols()];
        let top = py.detach(|| {
            self.dictionary.screen_all(&v, &mut all);
            select_top(&all, k, 0)
        });
        Ok(top_arrays(py, top))
    }

    /// One round of solve `solve` for the residual `r` (`first`: its first round):
    /// `(indices, values, rest_max, full)`, the exact `a_jᵀr` of the listed local columns
    /// `exact` and of every column whose bound can reach `lam`, the largest bound (below
    /// `lam`) of the others, and whether every column was read. A later round reads only the
    /// columns the residual's move since the solve's last round can bring to `lam`.
    fn round<'py>(
        &mut self,
        py: Python<'py>,
        solve: u64,
        r: &Bound<'py, PyAny>,
        lam: f64,
        exact: PyReadonlyArray1<'py, i64>,
        first: bool,
    ) -> PyResult<Round<'py>> {
        let r = vector(r, self.dictionary.rows())?;
        let listed = self.listed(exact)?;
        if !self.rounds.contains_key(&solve) && self.rounds.len() >= SOLVES_KEPT {
            let oldest = self.rounds.keys().copied().min();
            oldest.map(|id| self.rounds.remove(&id));
        }
        let state = self.rounds.entry(solve).or_default();
        let dictionary = &self.dictionary;
        let round = py.detach(|| state.round(dictionary, &r, lam, &listed, first));
        let indices = round
            .exact
            .iter()
            .map(|&(j, _)| j as i64)
            .collect::<Vec<_>>();
        let values = round.exact.iter().map(|&(_, c)| c).collect::<Vec<_>>();
        Ok((
            PyArray1::from_vec(py, indices),
            PyArray1::from_vec(py, values),
            round.rest_max,
            round.full,
        ))
    }
}

/// The Python `ShardedMap` as a [`MapAccess`]: each question is one broadcast and gather.
/// A failed call is kept and the solve's answer discarded (the trait has no error path).
pub(crate) struct ShardedAccess<'py> {
    pub(crate) map: Bound<'py, PyAny>,
    rows: usize,
    pub(crate) cols: usize,
    norms: Option<Vec<f64>>,
    /// The screen's error factors when every column's screened value is gathered (the map's
    /// `gather="all"`); `None` when the shards select (`gather="top"`).
    errors: Option<Vec<f64>>,
    /// This solve's id on the shards, which keep its round state.
    solve: u64,
    columns: RefCell<HashMap<usize, Vec<f64>>>,
    pub(crate) failure: RefCell<Option<PyErr>>,
}

impl<'py> ShardedAccess<'py> {
    fn new(map: Bound<'py, PyAny>) -> PyResult<Self> {
        let rows: usize = map.getattr("rows")?.extract()?;
        let norms = match map.call_method0("_column_norms")? {
            none if none.is_none() => None,
            norms => Some(floats(&norms)?),
        };
        Self::open(map, rows, norms)
    }

    /// The map with columns of `rows` values (the caller's when the map is still empty) and
    /// the column norms the caller knows (`None`: unit norm), so none is gathered.
    pub(crate) fn open(
        map: Bound<'py, PyAny>,
        rows: usize,
        norms: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let cols: usize = map.getattr("cols")?.extract()?;
        let gather: String = map.getattr("gather")?.extract()?;
        let errors = match gather.as_str() {
            "all" if cols > 0 => Some(floats(&map.call_method0("_screen_errors")?)?),
            "all" => Some(Vec::new()),
            _ => None,
        };
        Ok(ShardedAccess {
            map,
            rows,
            cols,
            norms,
            errors,
            solve: NEXT_SOLVE.fetch_add(1, Ordering::Relaxed),
            columns: RefCell::new(HashMap::new()),
            failure: RefCell::new(None),
        })
    }

    /// Runs `call`, keeping its first failure.
    pub(crate) fn attempt<T>(&self, call: impl FnOnce() -> PyResult<T>) -> Option<T> {
        match call() {
            Ok(value) => Some(value),
            Err(error) => {
                self.failure.borrow_mut().get_or_insert(error);
                None
            }
        }
    }

    fn indices(&self, columns: &[usize]) -> Bound<'py, PyArray1<i64>> {
        let listed: Vec<i64> = columns.iter().map(|&j| j as i64).collect();
        PyArray1::from_vec(self.map.py(), listed)
    }

    /// Fetches the listed columns not held yet, in one gather.
    fn fetch(&self, columns: &[usize]) {
        let missing: Vec<usize> = {
            let held = self.columns.borrow();
            columns
                .iter()
                .copied()
                .filter(|j| !held.contains_key(j))
                .collect()
        };
        if missing.is_empty() {
            return;
        }
        let fetched = self.attempt(|| {
            let block = self
                .map
                .call_method1("_columns", (self.indices(&missing),))?;
            let block = block.cast_into::<PyArray2<f64>>()?;
            let block = block.try_readonly()?;
            let block = block.as_array();
            Ok(missing
                .iter()
                .zip(block.columns())
                .map(|(&j, column)| (j, column.to_vec()))
                .collect::<Vec<_>>())
        });
        let mut held = self.columns.borrow_mut();
        for &j in &missing {
            held.insert(j, vec![f64::NAN; self.rows]);
        }
        held.extend(fetched.into_iter().flatten());
    }
}

impl ShardedAccess<'_> {
    /// `aⱼᵀv` of a few listed columns computed here, from the columns fetched in one gather
    /// (the working set's, which the solve fetches anyway): the engine's per-column kernel on
    /// the same values gives the shards' products bit for bit, without a round trip.
    fn correlate_here(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
        self.fetch(columns);
        let data: Vec<f64> = {
            let held = self.columns.borrow();
            (columns.iter())
                .flat_map(|j| held[j].iter().copied())
                .collect()
        };
        let block =
            Dictionary::from_col_major(self.rows, columns.len(), &data, Normalization::AsGiven);
        let Ok(block) = block else {
            // A column that could not be fetched (its failure is raised after the solve).
            return columns.iter().for_each(|&j| out[j] = f64::NAN);
        };
        let local: Vec<usize> = (0..columns.len()).collect();
        let mut products = vec![0.0; columns.len()];
        block.correlate_columns(v, &local, &mut products);
        for (&j, value) in columns.iter().zip(products) {
            out[j] = value;
        }
    }
}

/// Column indices and their values, gathered from the shards, as pairs.
fn pairs(indices: &Bound<'_, PyAny>, values: &Bound<'_, PyAny>) -> PyResult<Vec<(usize, f64)>> {
    let indices = indices.cast::<PyArray1<i64>>()?.try_readonly()?;
    let indices = (indices.as_array().iter())
        .map(|&j| usize::try_from(j).map_err(|_| PyValueError::new_err(format!("column {j}"))))
        .collect::<PyResult<Vec<usize>>>()?;
    let values = floats(values)?;
    if indices.len() != values.len() {
        return Err(PyValueError::new_err(format!(
            "the shards sent {} indices for {} values",
            indices.len(),
            values.len()
        )));
    }
    Ok(indices.into_iter().zip(values).collect())
}

/// A 1-D float array (any real dtype) as a vector.
fn floats(values: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let array = arrays::float64(values, "shard answer", 1)?;
    Ok(arrays::slice(arrays::vector(&array, "shard answer")?).into_owned())
}

impl MapAccess for ShardedAccess<'_> {
    fn rows(&self) -> usize {
        self.rows
    }

    fn cols(&self) -> usize {
        self.cols
    }

    fn column(&self, j: usize) -> Cow<'_, [f64]> {
        self.fetch(&[j]);
        Cow::Owned(self.columns.borrow()[&j].clone())
    }

    fn prefetch(&self, columns: &[usize]) {
        self.fetch(columns);
    }

    fn column_norms(&self) -> Option<&[f64]> {
        self.norms.as_deref()
    }

    fn correlate_all(&self, v: &[f64], out: &mut [f64]) {
        if self.cols == 0 {
            return;
        }
        let py = self.map.py();
        let values = self.attempt(|| {
            let v = PyArray1::from_slice(py, v);
            floats(&self.map.call_method1("_correlate_all", (v,))?)
        });
        match values {
            Some(values) if values.len() == out.len() => out.copy_from_slice(&values),
            _ => out.fill(f64::NAN),
        }
    }

    fn screen_all(&self, v: &[f64], out: &mut [f64]) {
        if self.errors.is_none() {
            // Without the error factors a screened value could not be bounded: exact values.
            return self.correlate_all(v, out);
        }
        let py = self.map.py();
        let values = self.attempt(|| {
            let v = PyArray1::from_slice(py, v);
            floats(&self.map.call_method1("_screen_all", (v,))?)
        });
        match values {
            Some(values) if values.len() == out.len() => out.copy_from_slice(&values),
            _ => out.fill(f64::NAN),
        }
    }

    fn screen_errors(&self) -> Option<&[f64]> {
        self.errors.as_deref()
    }

    fn screened_top(&self, v: &[f64], k: usize) -> Option<TopCorrelations> {
        if self.errors.is_some() {
            return None;
        }
        let py = self.map.py();
        // A failed call is kept and raised after the solve; the solve goes on over the screen.
        self.attempt(|| {
            let answer = self
                .map
                .call_method1("_screen_top", (PyArray1::from_slice(py, v), k))?;
            let (indices, values, rest_max): (Bound<'_, PyAny>, Bound<'_, PyAny>, f64) =
                answer.extract()?;
            let best = pairs(&indices, &values)?;
            Ok(merge_top([TopCorrelations { best, rest_max }], k))
        })
    }

    fn round_correlations(
        &self,
        r: &[f64],
        lambda: f64,
        exact: &[usize],
        first: bool,
    ) -> Option<RoundCorrelations> {
        if self.errors.is_some() {
            return None;
        }
        let py = self.map.py();
        let round = self.attempt(|| {
            let args = (
                self.solve,
                PyArray1::from_slice(py, r),
                lambda,
                self.indices(exact),
                first,
            );
            let answer = self.map.call_method1("_round", args)?;
            let (indices, values, rest_max, full): (Bound<'_, PyAny>, Bound<'_, PyAny>, f64, bool) =
                answer.extract()?;
            let mut exact = pairs(&indices, &values)?;
            exact.sort_unstable_by_key(|&(j, _)| j);
            Ok(RoundCorrelations {
                exact,
                rest_max,
                full,
            })
        });
        // A failed call is raised after the solve, whose answer is then discarded.
        Some(round.unwrap_or(RoundCorrelations {
            exact: Vec::new(),
            rest_max: f64::NAN,
            full: true,
        }))
    }

    fn correlate_columns(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
        if columns.is_empty() {
            return;
        }
        if self.errors.is_none() && columns.len() <= LOCAL_PRODUCTS {
            return self.correlate_here(v, columns, out);
        }
        let py = self.map.py();
        let values = self.attempt(|| {
            let v = PyArray1::from_slice(py, v);
            floats(
                &self
                    .map
                    .call_method1("_correlate", (v, self.indices(columns)))?,
            )
        });
        match values {
            Some(values) if values.len() == columns.len() => {
                for (&j, value) in columns.iter().zip(values) {
                    out[j] = value;
                }
            }
            _ => columns.iter().for_each(|&j| out[j] = f64::NAN),
        }
    }
}

/// The lasso over a sharded map (`l1place.shards.solve`): the homotopy with its certificate
/// over every column of every shard. Raises the first error a shard call raised.
#[pyfunction]
#[pyo3(signature = (map, b, lam=0.05, identity=true))]
pub fn solve_sharded(
    py: Python<'_>,
    map: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    lam: f64,
    identity: bool,
) -> PyResult<Solution> {
    let access = ShardedAccess::new(map.clone())?;
    let b = vector(b, access.rows)?;
    let solved = Homotopy::default().solve_on(
        &access,
        &b,
        Formulation::Lasso { lambda: lam },
        identity,
        None,
    );
    if let Some(error) = access.failure.borrow_mut().take() {
        return Err(error);
    }
    Solution::from_engine(py, solved.py()?)
}
