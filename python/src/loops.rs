//! `LoopDetector`: the library's online loop-closure detector, fed one descriptor at a time,
//! with the map file of the CLI (`--map`): `save` writes a `PlaceMap` that `l1place loops
//! --map` and `l1place stream --map` continue, and `load` continues a map either wrote.
//!
//! Every save and load goes through the library's [`MapSession`] (the one `loops`, `stream` and
//! `keyframes --map` use) and so takes the map's write lock: a map in use by a CLI run (or
//! another detector) is refused at once with the CLI's message instead of being read
//! half-written or overwritten.

use crate::arrays;
use crate::detector_map::ClusterMap;
use crate::errors::{to_py, IntoPy};
use crate::solve::status_name;
use l1place::datasets::map::{MapError, MapSession};
use l1place::datasets::{FrameSource, PlaceMap, SourceIndex};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, SETTING_ALIASES};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use serde_json::{Map, Value};
use std::path::PathBuf;

/// The keywords `LoopDetector(...)` and `LoopDetector.load(...)` take: `descriptor`, and every
/// setting's own name ([`LoopSettings::names`]; `lam` for `lambda`, a Python keyword, and the
/// settings' earlier names), so a setting the library adds is a keyword at once.
fn keywords() -> Vec<String> {
    let mut names = vec!["descriptor".to_string()];
    names.extend(LoopSettings::names().into_iter().map(|n| match n.as_str() {
        "lambda" => "lam".to_string(),
        _ => n,
    }));
    names.extend(SETTING_ALIASES.iter().map(|(old, _)| old.to_string()));
    names
}

/// A keyword's value as JSON, the form [`LoopSettings::with_changes`] reads.
fn json_value(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(flag) = value.cast::<PyBool>() {
        return Ok(Value::Bool(flag.is_true()));
    }
    if let Ok(integer) = value.extract::<i64>() {
        return Ok(Value::from(integer));
    }
    if let Ok(number) = value.extract::<f64>() {
        return serde_json::Number::from_f64(number)
            .map(Value::Number)
            .ok_or_else(|| {
                PyValueError::new_err(format!("{name}: {number} is not a finite number"))
            });
    }
    if let Ok(text) = value.extract::<String>() {
        return Ok(Value::String(text));
    }
    let found = value
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string());
    Err(PyValueError::new_err(format!(
        "{name}: expected a number, a bool or a string, got {found}"
    )))
}

/// `base` with the keywords of `kwargs` set (through [`LoopSettings::with_changes`]);
/// `descriptor` is returned apart. An unknown keyword is a `TypeError` naming `owner` and the
/// accepted keywords; a bad value a `ValueError` naming the setting.
fn settings_from(
    base: LoopSettings,
    kwargs: Option<&Bound<'_, PyDict>>,
    owner: &str,
) -> PyResult<(LoopSettings, Option<DescriptorSpec>)> {
    let mut spec = None;
    let mut changes = Map::new();
    let accepted = keywords();
    for (key, value) in kwargs.into_iter().flat_map(|k| k.iter()) {
        let name: String = key.extract()?;
        if name == "descriptor" {
            let text: String = value
                .extract()
                .map_err(|_| PyValueError::new_err("descriptor: expected a string"))?;
            spec = Some(
                text.parse::<DescriptorSpec>()
                    .py_context(|| "descriptor".into())?,
            );
            continue;
        }
        if !accepted.contains(&name) && name != "lambda" {
            return Err(PyTypeError::new_err(format!(
                "{owner}() got an unexpected keyword argument '{name}' (accepted: {})",
                accepted.join(", ")
            )));
        }
        let field = if name == "lam" {
            "lambda"
        } else {
            name.as_str()
        };
        changes.insert(field.to_string(), json_value(&name, &value)?);
    }
    Ok((base.with_changes(&changes).py()?, spec))
}

/// The settings a map was saved with (its JSON), over the defaults; fields this build does
/// not know are ignored.
fn stored_settings(map: &PlaceMap) -> PyResult<LoopSettings> {
    LoopSettings::from_json(&map.settings_json).py()
}

/// A map error as Python sees it: a map another writer holds is a `ValueError` with the CLI's
/// message (`PATH: the map is in use by another writer (PID n); wait for it to finish`), any
/// other error prefixed by `context` (an `OSError` when the operating system refused).
fn map_error(error: MapError, context: impl FnOnce() -> String) -> PyErr {
    match error {
        MapError::Locked { .. } => to_py(&error, None),
        other => to_py(&other, Some(&context())),
    }
}

/// Online loop-closure detection (Latif et al., RSS 2014) over descriptors of length `dim`.
///
/// LoopDetector(dim, map=None, *, descriptor="file", method="l1"|"nn", lam,
/// lambda_rule="relative"|"absolute", tau, decision="explained"|"concentrated"|"score"|"margin", window, exclusion="measured"|"fixed"|"adaptive", recent_span, connect,
/// max_window, score="coefficient"|"explained"|"sequence", sequence, long_sequence,
/// slack="max"|"place"|"place-rank", max_slope, backward, keep_candidates, pattern_threshold, margin_radius, hypotheses="supported"|"all", place_share, consistent, center, chain_bonus, chain_span, camera_step, atoms="one"|"crops:CxR@S[:mirror][:whole]", chance_width, tau_floor, null_offset)
///
/// Keywords left out take the library's defaults (the CLI's `loops` defaults); the
/// `settings` property shows the values in use. `lam` is relative to λ0 = max|Dᵀb| of each
/// frame unless `lambda_rule="absolute"` (the CLI's `--lambda` and `--lambda-rule`).
/// Each `add(descriptor)` solves the lasso over the frames older than `window` plus the
/// identity, and returns a dict for the frame. `descriptor` names how the descriptors were
/// made (e.g. "thumb:8x6" when they come from `describe`; "file" for any other source) and is
/// stored in saved maps, which the CLI's `--map` reads. `map`, an empty
/// `l1place.shards.ShardedMap` built with `normalize=False`, keeps the detector's columns on
/// a Dask cluster's workers (each new one on the smallest shard): the same records as in one
/// process; `center` and `save` are refused there.
#[pyclass(module = "l1place", name = "LoopDetector")]
pub struct PyLoopDetector {
    inner: LoopDetector,
    spec: DescriptorSpec,
    /// One id per stored frame (columns, then pending), from `first_frame` on.
    ids: Vec<String>,
    first_frame: usize,
    /// Where each processed frame came from (the id given to `add`; unknown without one).
    sources: Vec<FrameSource>,
    /// The ids given so far, to refuse one the map already holds.
    known: SourceIndex,
    /// The sharded map the columns live on (`map=`); `None`: in this process.
    cluster: Option<ClusterMap>,
}

impl PyLoopDetector {
    /// The dict returned by `add` for `record`.
    fn record_dict<'py>(
        &self,
        py: Python<'py>,
        id: &str,
        record: &LoopRecord,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let hypothesis_id = record
            .hypothesis
            .and_then(|h| h.checked_sub(self.first_frame))
            .and_then(|k| self.ids.get(k));
        dict.set_item("frame", record.frame)?;
        dict.set_item("id", id)?;
        dict.set_item("hypothesis", record.hypothesis)?;
        dict.set_item("hypothesis_id", hypothesis_id)?;
        dict.set_item("score", record.score)?;
        dict.set_item("accepted", record.accepted)?;
        dict.set_item("threshold", record.threshold)?;
        dict.set_item("tau_limit", record.tau_limit)?;
        dict.set_item("tau", record.tau)?;
        dict.set_item("recent_past", record.recent_past)?;
        dict.set_item("status", status_name(record.status))?;
        dict.set_item("innovation_share", record.innovation_share)?;
        dict.set_item("candidates", &record.candidates)?;
        let scores = PyDict::new(py);
        scores.set_item("coefficient", record.scores.coefficient)?;
        scores.set_item("explained", record.scores.explained)?;
        scores.set_item("sequence", record.scores.sequence)?;
        scores.set_item("cosine", record.scores.cosine)?;
        dict.set_item("scores", scores)?;
        dict.set_item("dictionary_size", record.dictionary_size)?;
        dict.set_item("steps", record.steps)?;
        dict.set_item("solve_seconds", record.solve_seconds)?;
        Ok(dict)
    }
}

/// Checks that a computed descriptor's length fits `dim`.
fn check_spec_dim(spec: &DescriptorSpec, dim: usize) -> PyResult<()> {
    match spec.dim() {
        Some(expected) if expected != dim => Err(PyValueError::new_err(format!(
            "descriptor {spec} has {expected} values, not dim = {dim}"
        ))),
        _ => Ok(()),
    }
}

#[pymethods]
impl PyLoopDetector {
    #[new]
    #[pyo3(signature = (dim, map=None, **settings))]
    fn new(
        dim: usize,
        map: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if dim == 0 {
            return Err(PyValueError::new_err("dim must be at least 1"));
        }
        let (settings, spec) = settings_from(LoopSettings::default(), settings, "LoopDetector")?;
        let spec = spec.unwrap_or(DescriptorSpec::File);
        check_spec_dim(&spec, dim)?;
        let cluster = match map {
            Some(map) if !map.is_none() => Some(ClusterMap::new(map, dim, &settings)?),
            _ => None,
        };
        Ok(PyLoopDetector {
            inner: LoopDetector::new(settings, dim).py()?,
            spec,
            ids: Vec::new(),
            first_frame: 0,
            sources: Vec::new(),
            known: SourceIndex::default(),
            cluster,
        })
    }

    /// Process the next frame's descriptor (1-D, length dim; normalised here) and return a
    /// dict: frame, id, hypothesis (earlier frame index or None), hypothesis_id, score,
    /// accepted (exactly when tau_limit >= the record's tau), threshold (what the score was compared with), tau_limit (the largest tau that accepts it; None when a test that does not read tau refuses it), tau (the τ it was compared with: the detector's, or lower under tau_floor), recent_past, status, innovation_share, candidates (best first), scores
    /// (every confidence measure), dictionary_size, steps, solve_seconds. `id` (default: the
    /// frame index) is stored in saved maps, as the frame's source: an id the detector (or the
    /// map it was loaded from) already holds raises ValueError unless `allow_duplicates`.
    /// Raises ValueError for a descriptor of the wrong length, with NaN/inf or zero norm; the
    /// detector is then unchanged. A frame is added whole or not at all, so a
    /// KeyboardInterrupt between calls leaves the detector consistent. With the setting
    /// `atoms` other than "one", `atoms` (2-D, one row per atom of the frame, e.g. crops of its
    /// image) is the frame's block and is required; without it, it must be left out.
    #[pyo3(signature = (descriptor, id=None, allow_duplicates=false, atoms=None))]
    fn add<'py>(
        &mut self,
        py: Python<'py>,
        descriptor: &Bound<'py, PyAny>,
        id: Option<&Bound<'py, PyAny>>,
        allow_duplicates: bool,
        atoms: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (id, source) = match id {
            None => (self.inner.frames().to_string(), FrameSource::Unknown),
            Some(id) => {
                let id = id.str()?.to_string();
                (id.clone(), FrameSource::Caller(id))
            }
        };
        if let Some(frame) = self.known.find(&source).filter(|_| !allow_duplicates) {
            return Err(PyValueError::new_err(format!(
                "id {id:?} is already in the map (frame {frame}); the frame is not added \
                 (pass allow_duplicates=True to add it again)"
            )));
        }
        let array = arrays::float64(descriptor, "descriptor", 1)?;
        let values = arrays::slice(arrays::vector(&array, "descriptor")?);
        let block = match atoms {
            Some(atoms) => {
                let array = arrays::float64(atoms, "atoms", 2)?;
                Some(arrays::owned_rows(arrays::matrix(&array, "atoms")?))
            }
            None => None,
        };
        let inner = &mut self.inner;
        let record = match (&mut self.cluster, block) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "atoms: a detector whose map lives on shards (map=) holds one column per \
                     frame; blocks of atoms need the detector's own map",
                ))
            }
            // The shards are called from this thread, under the GIL.
            (Some(cluster), None) => cluster.process(py, inner, &values)?,
            (None, Some(block)) => py.detach(|| inner.process_block(&values, &block)).py()?,
            (None, None) => py.detach(|| inner.process(&values)).py()?,
        };
        self.ids.push(id);
        let frame = self.sources.len();
        self.known.insert(source.clone(), frame);
        self.sources.push(source);
        let id = self.ids.last().map_or("", String::as_str);
        self.record_dict(py, id, &record)
    }

    /// Save the map (every stored descriptor, the frames inside the window, their ids, the
    /// descriptor name and the settings) to `path`, in the CLI's `--map` format, atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        if self.cluster.is_some() {
            return Err(PyValueError::new_err(format!(
                "cannot save map {}: the detector's columns live on the shards of its \
                 ShardedMap (map=), not in this process",
                path.display()
            )));
        }
        let map = PlaceMap {
            spec: self.spec.to_string(),
            ids: self.ids.clone(),
            settings_json: serde_json::to_string(self.inner.settings())
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
            state: self.inner.state(),
            sources: self.sources.clone(),
        };
        py.detach(|| MapSession::write(&path, &map))
            .map_err(|e| map_error(e, || format!("cannot save map {}", path.display())))
    }

    /// Continue from a map file written by `save` or by the CLI's `--map`. Settings are those
    /// stored in the map, overridden by the keywords given; `descriptor`, when given, must be
    /// the map's. Raises OSError when the file cannot be read and ValueError when it is not a
    /// valid map (truncated, corrupt, newer format) or does not fit the keywords.
    #[classmethod]
    #[pyo3(signature = (path, **settings))]
    fn load(
        _cls: &Bound<'_, pyo3::types::PyType>,
        py: Python<'_>,
        path: PathBuf,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        // A missing map is reported by the load itself (no lock file is left behind for it);
        // a read-only folder, where no writer can take the lock either, is read unlocked.
        let map = py.detach(|| MapSession::read(&path)).py()?;
        let context = || format!("map {}", path.display());
        let (settings, spec) =
            settings_from(stored_settings(&map)?, settings, "LoopDetector.load")?;
        let spec = match spec {
            Some(spec) => {
                map.check_spec(&spec).py_context(context)?;
                spec
            }
            None => map
                .spec
                .parse::<DescriptorSpec>()
                .py_context(|| format!("map {}: descriptor spec {:?}", path.display(), map.spec))?,
        };
        let first_frame = map.state.first_frame;
        let mut sources = map.sources;
        sources.resize(map.state.frames.max(sources.len()), FrameSource::Unknown);
        let known = SourceIndex::new(&sources);
        let inner = LoopDetector::from_state(settings, map.state).py_context(context)?;
        Ok(PyLoopDetector {
            inner,
            spec,
            ids: map.ids,
            first_frame,
            sources,
            known,
            cluster: None,
        })
    }

    /// Frames processed so far (including those of the map it was loaded from).
    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames()
    }

    /// Descriptor length.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dictionary().rows()
    }

    /// The descriptor name stored in saved maps.
    #[getter]
    fn descriptor(&self) -> String {
        self.spec.to_string()
    }

    /// The settings in use, as a dict of the keywords.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let Ok(Value::Object(fields)) = serde_json::to_value(self.inner.settings()) else {
            return Ok(dict);
        };
        for (name, value) in fields {
            let name = if name == "lambda" {
                "lam".to_string()
            } else {
                name
            };
            match value {
                Value::Bool(flag) => dict.set_item(name, flag)?,
                Value::Number(n) if n.is_u64() => dict.set_item(name, n.as_u64())?,
                Value::Number(n) => dict.set_item(name, n.as_f64())?,
                // An enum's value as the command line spells it (`place-rank`).
                Value::String(text) => dict.set_item(name, text.replace('_', "-"))?,
                _ => {}
            }
        }
        Ok(dict)
    }

    fn __len__(&self) -> usize {
        self.inner.frames()
    }

    fn __repr__(&self) -> String {
        format!(
            "LoopDetector(dim={}, descriptor={:?}, frames={})",
            self.inner.dictionary().rows(),
            self.spec.to_string(),
            self.inner.frames()
        )
    }
}

/// Benchmark helper (not public API): seconds the Rust API takes to `process` every row of
/// `descriptors` with a new detector built from the same keywords as `LoopDetector`.
#[pyfunction]
#[pyo3(name = "_rust_process_seconds", signature = (descriptors, **settings))]
pub fn rust_process_seconds(
    py: Python<'_>,
    descriptors: &Bound<'_, PyAny>,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<f64> {
    let (settings, _) = settings_from(LoopSettings::default(), settings, "_rust_process_seconds")?;
    let array = arrays::float64(descriptors, "descriptors", 2)?;
    let view = arrays::matrix(&array, "descriptors")?;
    let rows: Vec<Vec<f64>> = arrays::owned_rows(view);
    let dim = view.ncols();
    py.detach(|| {
        let mut detector = LoopDetector::new(settings, dim)?;
        let started = std::time::Instant::now();
        for row in &rows {
            detector.process(row)?;
        }
        Ok(started.elapsed().as_secs_f64())
    })
    .map_err(|e: l1place::tasks::loop_closure::LoopError| crate::errors::to_py(&e, None))
}
