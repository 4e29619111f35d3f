//! `LoopDetector`: the library's online loop-closure detector, fed one descriptor at a time,
//! with the map file of the CLI (`--map`): `save` writes a `PlaceMap` that `l1place loops
//! --map` and `l1place stream --map` continue, and `load` continues a map either wrote.
//!
//! Every save and load takes the map's write lock ([`MapLock`], the one `loops`, `stream` and
//! `keyframes --map` take), so a map in use by a CLI run (or another detector) is refused at
//! once with the CLI's message instead of being read half-written or overwritten.

use crate::arrays;
use crate::errors::{to_py, IntoPy};
use crate::settings::{apply_kwargs, choice_name, Value};
use crate::solve::status_name;
use clap::ValueEnum;
use l1place::datasets::map::{MapError, MapLock};
use l1place::datasets::{FrameSource, PlaceMap, SourceIndex};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, Slack};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// Keywords accepted by `LoopDetector(...)` and `LoopDetector.load(...)`.
const KEYWORDS: &[&str] = &[
    "descriptor",
    "method",
    "lam",
    "lambda_rule",
    "tau",
    "decision",
    "window",
    "exclusion",
    "connect",
    "max_window",
    "recent_span",
    "score",
    "sequence",
    "long_sequence",
    "slack",
    "max_slope",
    "backward",
    "keep_candidates",
    "pattern_threshold",
    "margin_radius",
    "hypotheses",
    "place_share",
    "consistent",
    "center",
    "whiten",
];

/// Sets one `LoopSettings` field by name (`lam` or, from a map's JSON, `lambda`); `false` for
/// a name that is not a field.
fn set_field(settings: &mut LoopSettings, name: &str, value: Value<'_, '_>) -> PyResult<bool> {
    match name {
        "method" => settings.method = value.choice(name)?,
        "lam" | "lambda" => settings.lambda = value.f64(name)?,
        "lambda_rule" => settings.lambda_rule = value.choice(name)?,
        "tau" => settings.tau = value.f64(name)?,
        "decision" => settings.decision = value.choice(name)?,
        "window" => settings.window = value.usize(name)?,
        "exclusion" => settings.exclusion = value.choice(name)?,
        "connect" => settings.connect = value.f64(name)?,
        "max_window" => settings.max_window = value.usize(name)?,
        "recent_span" => settings.recent_span = value.f64(name)?,
        "score" => settings.score = value.choice(name)?,
        "sequence" => settings.sequence = value.usize(name)?,
        "long_sequence" => settings.long_sequence = value.usize(name)?,
        // A map's JSON spells the choice in snake case ("place_rank").
        "slack" => {
            settings.slack = value.choice(name).or_else(|error| {
                Slack::from_str(&value.text(name)?.replace('_', "-"), true).map_err(|_| error)
            })?
        }
        "max_slope" => settings.max_slope = value.f64(name)?,
        "backward" => settings.backward = value.bool(name)?,
        "keep_candidates" => settings.keep_candidates = value.usize(name)?,
        "pattern_threshold" => settings.pattern_threshold = value.f64(name)?,
        "margin_radius" => settings.margin_radius = value.usize(name)?,
        "hypotheses" => settings.hypotheses = value.choice(name)?,
        "place_share" => settings.place_share = value.f64(name)?,
        "consistent" => settings.consistent = value.bool(name)?,
        // The earlier spelling (a map's JSON or a caller's keyword) of `center`.
        "center" | "whiten" => settings.center = value.bool(name)?,
        _ => return Ok(false),
    }
    Ok(true)
}

/// `base` with the keywords of `kwargs` set; `descriptor` is returned apart.
fn settings_from(
    mut base: LoopSettings,
    kwargs: Option<&Bound<'_, PyDict>>,
    owner: &str,
) -> PyResult<(LoopSettings, Option<DescriptorSpec>)> {
    let mut spec = None;
    apply_kwargs(kwargs, owner, KEYWORDS, |name, value| {
        if name == "descriptor" {
            let text = value.text(name)?;
            spec = Some(
                text.parse::<DescriptorSpec>()
                    .py_context(|| "descriptor".into())?,
            );
            return Ok(true);
        }
        set_field(&mut base, name, value)
    })?;
    Ok((base, spec))
}

/// The settings a map was saved with (its JSON), over the defaults; fields this build does
/// not know are ignored (the stored settings are informational).
fn stored_settings(map: &PlaceMap) -> PyResult<LoopSettings> {
    let mut settings = LoopSettings::default();
    if let Ok(serde_json::Value::Object(fields)) =
        serde_json::from_str::<serde_json::Value>(&map.settings_json)
    {
        for (name, value) in &fields {
            set_field(&mut settings, name, Value::Json(value))?;
        }
    }
    Ok(settings)
}

/// Takes the write lock of the map at `path` (held until dropped); a map another writer holds
/// is a `ValueError` with the CLI's message (`PATH: the map is in use by another writer (PID
/// n); wait for it to finish`), a lock file that cannot be created an `OSError` prefixed by
/// `context`.
fn map_lock(path: &Path, context: impl FnOnce() -> String) -> PyResult<MapLock> {
    match MapLock::acquire(path) {
        Err(error @ MapError::Locked { .. }) => Err(to_py(&error, None)),
        other => other.py_context(context),
    }
}

/// The lock for reading the map at `path`: `None` when its folder is read-only (the lock file
/// cannot be created there, by this reader or by any writer).
fn read_lock(path: &Path) -> PyResult<Option<MapLock>> {
    match MapLock::acquire(path) {
        Ok(lock) => Ok(Some(lock)),
        Err(MapError::Io { source, .. })
            if matches!(
                source.kind(),
                std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem
            ) =>
        {
            Ok(None)
        }
        Err(error @ MapError::Locked { .. }) => Err(to_py(&error, None)),
        Err(error) => Err(to_py(
            &error,
            Some(&format!("cannot load map {}", path.display())),
        )),
    }
}

/// Online loop-closure detection (Latif et al., RSS 2014) over descriptors of length `dim`.
///
/// LoopDetector(dim, *, descriptor="file", method="l1"|"nn", lam,
/// lambda_rule="relative"|"absolute", tau, decision="explained"|"concentrated"|"score"|"margin", window, exclusion="measured"|"fixed"|"adaptive", recent_span, connect,
/// max_window, score="coefficient"|"explained"|"sequence", sequence, long_sequence,
/// slack="max"|"place"|"place-rank", max_slope, backward, keep_candidates, pattern_threshold, margin_radius, hypotheses="supported"|"all", place_share, consistent, center)
///
/// Keywords left out take the library's defaults (the CLI's `loops` defaults); the
/// `settings` property shows the values in use. `lam` is relative to λ0 = max|Dᵀb| of each
/// frame unless `lambda_rule="absolute"` (the CLI's `--lambda` and `--lambda-rule`).
/// Each `add(descriptor)` solves the lasso over the frames older than `window` plus the
/// identity, and returns a dict for the frame. `descriptor` names how the descriptors were
/// made (e.g. "thumb:8x6" when they come from `describe`; "file" for any other source) and is
/// stored in saved maps, which the CLI's `--map` reads.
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
    #[pyo3(signature = (dim, **settings))]
    fn new(dim: usize, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if dim == 0 {
            return Err(PyValueError::new_err("dim must be at least 1"));
        }
        let (settings, spec) = settings_from(LoopSettings::default(), settings, "LoopDetector")?;
        let spec = spec.unwrap_or(DescriptorSpec::File);
        check_spec_dim(&spec, dim)?;
        Ok(PyLoopDetector {
            inner: LoopDetector::new(settings, dim).py()?,
            spec,
            ids: Vec::new(),
            first_frame: 0,
            sources: Vec::new(),
            known: SourceIndex::default(),
        })
    }

    /// Process the next frame's descriptor (1-D, length dim; normalised here) and return a
    /// dict: frame, id, hypothesis (earlier frame index or None), hypothesis_id, score,
    /// accepted (exactly when tau_limit >= tau), threshold (what the score was compared with), tau_limit (the largest tau that accepts it; None when a test that does not read tau refuses it), recent_past, status, innovation_share, candidates (best first), scores
    /// (every confidence measure), dictionary_size, steps, solve_seconds. `id` (default: the
    /// frame index) is stored in saved maps, as the frame's source: an id the detector (or the
    /// map it was loaded from) already holds raises ValueError unless `allow_duplicates`.
    /// Raises ValueError for a descriptor of the wrong length, with NaN/inf or zero norm; the
    /// detector is then unchanged. A frame is added whole or not at all, so a
    /// KeyboardInterrupt between calls leaves the detector consistent.
    #[pyo3(signature = (descriptor, id=None, allow_duplicates=false))]
    fn add<'py>(
        &mut self,
        py: Python<'py>,
        descriptor: &Bound<'py, PyAny>,
        id: Option<&Bound<'py, PyAny>>,
        allow_duplicates: bool,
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
        let inner = &mut self.inner;
        let record = py.detach(|| inner.process(&values)).py()?;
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
        let map = PlaceMap {
            spec: self.spec.to_string(),
            ids: self.ids.clone(),
            settings_json: serde_json::to_string(self.inner.settings())
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
            state: self.inner.state(),
            sources: self.sources.clone(),
        };
        let _lock = map_lock(&path, || format!("cannot save map {}", path.display()))?;
        py.detach(|| map.save(&path))
            .py_context(|| format!("cannot save map {}", path.display()))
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
        let map = {
            let _lock = match path.try_exists() {
                Ok(true) => read_lock(&path)?,
                _ => None,
            };
            py.detach(|| PlaceMap::load(&path)).py()?
        };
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
        let s = self.inner.settings();
        let dict = PyDict::new(py);
        dict.set_item("method", choice_name(&s.method))?;
        dict.set_item("lam", s.lambda)?;
        dict.set_item("lambda_rule", choice_name(&s.lambda_rule))?;
        dict.set_item("tau", s.tau)?;
        dict.set_item("decision", choice_name(&s.decision))?;
        dict.set_item("window", s.window)?;
        dict.set_item("exclusion", choice_name(&s.exclusion))?;
        dict.set_item("connect", s.connect)?;
        dict.set_item("max_window", s.max_window)?;
        dict.set_item("score", choice_name(&s.score))?;
        dict.set_item("sequence", s.sequence)?;
        dict.set_item("long_sequence", s.long_sequence)?;
        dict.set_item("slack", choice_name(&s.slack))?;
        dict.set_item("max_slope", s.max_slope)?;
        dict.set_item("backward", s.backward)?;
        dict.set_item("keep_candidates", s.keep_candidates)?;
        dict.set_item("pattern_threshold", s.pattern_threshold)?;
        dict.set_item("margin_radius", s.margin_radius)?;
        dict.set_item("hypotheses", choice_name(&s.hypotheses))?;
        dict.set_item("place_share", s.place_share)?;
        dict.set_item("consistent", s.consistent)?;
        dict.set_item("center", s.center)?;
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
