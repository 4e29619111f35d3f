//! A `LoopDetector`'s map on a cluster (`LoopDetector(dim, map=ShardedMap...)`): the columns
//! live in the shards of the Python `ShardedMap`, and the detector solves over them and grows
//! them through [`DetectorShards`], a [`GrowingMap`] over the sharded map.
//!
//! What the detector reads of its map each frame is what a solve over the shards reads (the
//! first correlations, each round's gather, the working set's columns), plus every cosine
//! `Aᵀb` (one gather of each shard's exact products, computed as one process computes them)
//! and the last stored frames, for the measured recent past. Those last columns and every
//! column's norm are kept here ([`HeldColumns`]), as the detector pushed them, so neither
//! costs a round trip. Each new column is appended to the smallest shard (`extend`'s rule:
//! the shards take turns).

use crate::errors::IntoPy;
use crate::shards::ShardedAccess;
use l1place::engine::{EngineError, GrowingMap, MapAccess, RoundCorrelations, TopCorrelations};
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use std::borrow::Cow;
use std::collections::VecDeque;

/// What the driver keeps of a detector's sharded map: every column's norm and the last
/// columns pushed.
#[derive(Debug, Clone, Default)]
pub struct HeldColumns {
    /// `‖a_j‖₂` of every column, computed as the shards' stores compute it.
    norms: Vec<f64>,
    /// The last columns pushed, oldest first; `tail[0]` is column `first`.
    tail: VecDeque<Vec<f64>>,
    first: usize,
    /// Columns kept in `tail`: the recent past's longest reach (`max_window`).
    keep: usize,
}

impl HeldColumns {
    /// An empty record that keeps the last `keep` columns.
    pub fn new(keep: usize) -> Self {
        HeldColumns {
            keep,
            ..HeldColumns::default()
        }
    }

    /// Column `j` when it is among the last ones kept.
    fn column(&self, j: usize) -> Option<&[f64]> {
        let k = j.checked_sub(self.first)?;
        self.tail.get(k).map(Vec::as_slice)
    }

    fn record(&mut self, column: &[f64], norm: f64) {
        self.norms.push(norm);
        self.tail.push_back(column.to_vec());
        while self.tail.len() > self.keep.max(1) {
            self.tail.pop_front();
            self.first += 1;
        }
    }
}

/// The detector's view of its sharded map for one frame: the sharded map's access, and the
/// columns and norms kept here.
pub struct DetectorShards<'a, 'py> {
    access: ShardedAccess<'py>,
    held: &'a mut HeldColumns,
}

impl<'a, 'py> DetectorShards<'a, 'py> {
    /// The sharded `map` of a detector whose descriptors have `rows` values.
    pub fn open(map: Bound<'py, PyAny>, rows: usize, held: &'a mut HeldColumns) -> PyResult<Self> {
        let access = ShardedAccess::open(map, rows, None)?;
        Ok(DetectorShards { access, held })
    }

    /// The first failure of a call to the shards, if one failed.
    pub fn failure(&self) -> Option<PyErr> {
        self.access.failure.borrow_mut().take()
    }
}

impl MapAccess for DetectorShards<'_, '_> {
    fn rows(&self) -> usize {
        self.access.rows()
    }

    fn cols(&self) -> usize {
        self.access.cols()
    }

    fn column(&self, j: usize) -> Cow<'_, [f64]> {
        match self.held.column(j) {
            Some(column) => Cow::Borrowed(column),
            None => self.access.column(j),
        }
    }

    fn prefetch(&self, columns: &[usize]) {
        let missing: Vec<usize> = (columns.iter().copied())
            .filter(|&j| self.held.column(j).is_none())
            .collect();
        if !missing.is_empty() {
            self.access.prefetch(&missing);
        }
    }

    fn column_norms(&self) -> Option<&[f64]> {
        Some(&self.held.norms)
    }

    fn correlate_all(&self, v: &[f64], out: &mut [f64]) {
        self.access.correlate_all(v, out);
    }

    fn screen_all(&self, v: &[f64], out: &mut [f64]) {
        self.access.screen_all(v, out);
    }

    fn screen_errors(&self) -> Option<&[f64]> {
        self.access.screen_errors()
    }

    fn correlate_columns(&self, v: &[f64], columns: &[usize], out: &mut [f64]) {
        self.access.correlate_columns(v, columns, out);
    }

    fn screened_top(&self, v: &[f64], k: usize) -> Option<TopCorrelations> {
        self.access.screened_top(v, k)
    }

    fn round_correlations(
        &self,
        r: &[f64],
        lambda: f64,
        exact: &[usize],
        first: bool,
    ) -> Option<RoundCorrelations> {
        self.access.round_correlations(r, lambda, exact, first)
    }

    fn top_correlations(&self, v: &[f64], k: usize) -> TopCorrelations {
        self.access.top_correlations(v, k)
    }
}

impl GrowingMap for DetectorShards<'_, '_> {
    fn push(&mut self, column: &[f64]) -> l1place::engine::Result<usize> {
        let index = self.access.cols;
        // The shard's store checks the column; its norm is the one the store measures.
        let norm = column.iter().map(|v| v * v).sum::<f64>().sqrt();
        let map = &self.access.map;
        let taken = self.access.attempt(|| {
            let block = PyArray1::from_slice(map.py(), column).reshape([column.len(), 1])?;
            map.call_method1("extend", (block,))?;
            Ok(())
        });
        if taken.is_none() {
            return Err(EngineError::InvalidSetting {
                name: "map",
                value: format!("column {index}"),
                reason: "the sharded map did not take the column",
            });
        }
        self.access.cols += 1;
        self.held.record(column, norm);
        Ok(index)
    }

    fn failed(&self) -> bool {
        self.access.failure.borrow().is_some()
    }
}

/// A detector's sharded map between frames: the Python `ShardedMap` and what is kept of it
/// here.
pub struct ClusterMap {
    map: Py<PyAny>,
    held: HeldColumns,
}

impl ClusterMap {
    /// `map`, an `l1place.shards.ShardedMap`, as the map of a detector of `dim` values with
    /// `settings`. A `TypeError` for anything else; a `ValueError` naming what the sharded
    /// path cannot do: a map that is not empty or normalises its columns, and `center`.
    pub fn new(map: &Bound<'_, PyAny>, dim: usize, settings: &LoopSettings) -> PyResult<Self> {
        let py = map.py();
        let class = py.import("l1place.shards")?.getattr("ShardedMap")?;
        if !map.is_instance(&class)? {
            let found = map.get_type().name()?.to_string();
            return Err(PyTypeError::new_err(format!(
                "map: expected an l1place.shards.ShardedMap, got {found}"
            )));
        }
        if map.getattr("normalize")?.extract::<bool>()? {
            return Err(PyValueError::new_err(
                "map: a LoopDetector's sharded map takes its unit descriptors as they are: \
                 build it with ShardedMap.on_dask(..., normalize=False)",
            ));
        }
        let cols: usize = map.getattr("cols")?.extract()?;
        if cols > 0 {
            return Err(PyValueError::new_err(format!(
                "map: the sharded map holds {cols} columns; a LoopDetector's map must start \
                 empty (its columns are the detector's frames)"
            )));
        }
        if let Some(rows) = map.getattr("rows")?.extract::<Option<usize>>()? {
            if rows != dim {
                return Err(PyValueError::new_err(format!(
                    "map: the sharded map's columns have {rows} values, not dim = {dim}"
                )));
            }
        }
        if settings.center {
            return Err(PyValueError::new_err(
                "center: whitening needs the whole map's mean column and a whitened copy of \
                 every column each frame, which a sharded map does not offer; use \
                 center=False with map=",
            ));
        }
        Ok(ClusterMap {
            map: map.clone().unbind(),
            held: HeldColumns::new(settings.max_window),
        })
    }

    /// Processes the next frame over the sharded map ([`LoopDetector::process_on`]): a
    /// failed call to the shards is raised as it was raised.
    pub fn process(
        &mut self,
        py: Python<'_>,
        detector: &mut LoopDetector,
        descriptor: &[f64],
    ) -> PyResult<LoopRecord> {
        let map = self.map.bind(py).clone();
        let rows = detector.dictionary().rows();
        let mut shards = DetectorShards::open(map, rows, &mut self.held)?;
        let record = detector.process_on(&mut shards, descriptor);
        if let Some(error) = shards.failure() {
            return Err(error);
        }
        record.py()
    }
}
