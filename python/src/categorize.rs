//! `Categorizer(train, labels)`: place categorization by sparse representation over the
//! training descriptors, class by class, plus the identity block (no decision). Labels are any
//! hashable Python values; classes are numbered in order of first appearance.

use crate::arrays;
use crate::errors::IntoPy;
use crate::settings::{apply_kwargs, choice_name, Value};
use l1place::features::DescriptorSpec;
use l1place::tasks::categorize::{
    choose_settings_with_gram, CategorizeError, CategorizeSettings, Categorizer, Choice, Fixed,
    Kernel, LambdaSelection, SelectionSettings, TrainingSet,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

const KEYWORDS: &[&str] = &[
    "method",
    "rule",
    "lam",
    "lambda_rule",
    "abstain",
    "center",
    "pca",
    "pca_whiten",
    "descriptor",
    "kernel",
];

fn set_field(
    settings: &mut CategorizeSettings,
    name: &str,
    value: Value<'_, '_>,
) -> PyResult<bool> {
    match name {
        "method" => settings.method = value.choice(name)?,
        "rule" => settings.rule = value.choice(name)?,
        "lam" => settings.lambda = value.f64(name)?,
        "lambda_rule" => settings.lambda_rule = value.choice(name)?,
        "pca_whiten" => settings.whiten = value.f64(name)?,
        "abstain" => settings.abstain = value.bool(name)?,
        "center" => settings.center = value.bool(name)?,
        "pca" => settings.pca = value.optional_usize(name)?,
        _ => return Ok(false),
    }
    Ok(true)
}

/// The kernel of `descriptor=` (the spec the rows were described with) and `kernel=`, as the
/// CLI's `--descriptor` and `--kernel`: χ² over the spec's CENTRIST parts unless `kernel` is
/// "linear", `pca=0`/None was given, or no spec was given (rows of unknown layout).
fn kernel_of(
    descriptor: Option<String>,
    kernel: Option<String>,
    pca_fixed_off: bool,
) -> PyResult<Kernel> {
    let wants_chi2 = match kernel.as_deref() {
        None | Some("chi2") => true,
        Some("linear") => false,
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "kernel: {other:?} is not one of chi2, linear"
            )))
        }
    };
    let Some(spec) = descriptor.filter(|_| wants_chi2 && !pca_fixed_off) else {
        return Ok(Kernel::Linear);
    };
    let spec: DescriptorSpec = spec
        .parse()
        .map_err(|e| PyValueError::new_err(format!("descriptor: {e}")))?;
    Ok(Kernel::chi2_over_centrist(&spec))
}

/// Place categorization (Carrillo et al., IROS 2014) from labelled training descriptors.
///
/// Categorizer(train, labels, *, method="l1"|"nn", rule="sum"|"residual", lam,
/// lambda_rule="relative"|"absolute", abstain, center, pca=None|k, pca_whiten,
/// descriptor=SPEC, kernel="chi2"|"linear")
///
/// `descriptor` names the spec the rows were described with (e.g. l1place.describe's): as in
/// the CLI, the code then works in the χ² kernel's coordinates over its CENTRIST parts
/// (kernel="linear": plain PCA); rows of unknown layout (no `descriptor`) use the linear kernel.
///
/// Keywords left out take the CLI's `categorize` defaults: `lam` (relative to
/// ||[A I]^T b||_inf) and `pca` (128, 256, 384 or 512 axes, those below the descriptor length;
/// else none) are chosen by 5-fold cross-validation on `train` (every row held out and scored
/// once; fewer folds when a class has fewer rows, none below 2); the `settings` property shows the
/// values in use and `selection` what the cross-validation scored.
/// `train` is (samples, dim), one descriptor per row; `labels` one hashable label per row
/// (at least two distinct ones). `predict(descriptors)` codes each row over
/// `[A_1 ... A_c I]` and returns its label; with `abstain=True`, None when the innovation
/// explains it better than any class (no decision; the default always decides).
#[pyclass(module = "l1place", name = "Categorizer")]
pub struct PyCategorizer {
    inner: Categorizer,
    classes: Vec<Py<PyAny>>,
    /// The cross-validation's record as JSON (None: `lam` given, or too few rows per class).
    selection: Option<String>,
}

/// Numbers `labels` in order of first appearance: the distinct labels and each row's number.
fn number_labels(
    py: Python<'_>,
    labels: &Bound<'_, PyAny>,
) -> PyResult<(Vec<Py<PyAny>>, Vec<usize>)> {
    let index = PyDict::new(py);
    let mut classes: Vec<Py<PyAny>> = Vec::new();
    let mut numbered = Vec::new();
    for label in labels.try_iter()? {
        let label = label?;
        let class = match index.get_item(&label)? {
            Some(k) => k.extract::<usize>()?,
            None => {
                index.set_item(&label, classes.len())?;
                classes.push(label.unbind());
                classes.len() - 1
            }
        };
        numbered.push(class);
    }
    Ok((classes, numbered))
}

/// Checks the training rows, chooses the settings not given by cross-validation (when every
/// class can be split) and fits the model on the χ² Gram matrix the cross-validation computed.
fn fit(
    chosen: CategorizeSettings,
    fixed: Fixed,
    train: &[Vec<f64>],
    numbered: &[usize],
    names: &[String],
) -> Result<(Categorizer, Option<LambdaSelection>), CategorizeError> {
    let count = names.len();
    let set = TrainingSet {
        descriptors: train,
        labels: numbered,
        companions: None,
        classes: count,
    };
    // Bad training data is reported against the caller's rows, before any fold
    // (with the linear kernel: a kernel map is fitted once, for the chosen size).
    let check = CategorizeSettings {
        kernel: Kernel::Linear,
        ..chosen.clone()
    };
    Categorizer::new(check, train, numbered, count, Some(names))?;
    if let Some(dim) = train.first().map(Vec::len) {
        chosen
            .kernel
            .check_length(dim)
            .map_err(|e| CategorizeError::Projection(format!("descriptor: {e}")))?;
    }
    let (choice, gram) = match count >= 2 {
        true => choose_settings_with_gram(&chosen, &SelectionSettings::default(), &set, fixed)?,
        false => {
            let settings = CategorizeSettings {
                kernel: Kernel::Linear,
                ..chosen
            };
            let choice = Choice {
                settings,
                selection: None,
                recipe: None,
                seconds: 0.0,
            };
            (choice, None)
        }
    };
    let model = Categorizer::with_gram(
        choice.settings,
        train,
        numbered,
        count,
        Some(names),
        gram.as_ref(),
    )?;
    Ok((model, choice.selection))
}

#[pymethods]
impl PyCategorizer {
    #[new]
    #[pyo3(signature = (train, labels, **settings))]
    fn new(
        py: Python<'_>,
        train: &Bound<'_, PyAny>,
        labels: &Bound<'_, PyAny>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut chosen = CategorizeSettings::default();
        let mut fixed = Fixed::default();
        let (mut descriptor, mut kernel) = (None, None);
        apply_kwargs(settings, "Categorizer", KEYWORDS, |name, value| {
            fixed.lambda |= name == "lam";
            fixed.pca |= name == "pca";
            match name {
                "descriptor" => descriptor = Some(value.text(name)?),
                "kernel" => kernel = Some(value.text(name)?),
                _ => return set_field(&mut chosen, name, value),
            }
            Ok(true)
        })?;
        chosen.kernel = kernel_of(descriptor, kernel, fixed.pca && chosen.pca.is_none())?;
        let array = arrays::float64(train, "train", 2)?;
        let train = arrays::owned_rows(arrays::matrix(&array, "train")?);
        let (classes, numbered) = number_labels(py, labels)?;
        if numbered.len() != train.len() {
            return Err(PyValueError::new_err(format!(
                "labels: {} labels for {} training descriptors",
                numbered.len(),
                train.len()
            )));
        }
        let names: Vec<String> = classes
            .iter()
            .map(|c| c.bind(py).str().map(|s| s.to_string()))
            .collect::<PyResult<_>>()?;
        let (inner, selection) = py
            .detach(|| fit(chosen, fixed, &train, &numbered, &names))
            .py()?;
        let selection = selection.map(|s| serde_json::to_string(&s)).transpose();
        let selection = selection.map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyCategorizer {
            inner,
            classes,
            selection,
        })
    }

    /// Labels of `descriptors` ((samples, dim), or one 1-D descriptor), one per row: a label
    /// of the training set, or None for no decision. Raises ValueError for rows of the wrong
    /// length, with NaN/inf or zero norm. The GIL is released while classifying (in parallel).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        descriptors: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        let array = arrays::float64(descriptors, "descriptors", 2)
            .or_else(|e| arrays::float64(descriptors, "descriptors", 1).map_err(|_| e))?;
        let rows = if array.as_array().ndim() == 1 {
            vec![arrays::vector(&array, "descriptors")?.to_vec()]
        } else {
            arrays::owned_rows(arrays::matrix(&array, "descriptors")?)
        };
        let inner = &self.inner;
        let records = py.detach(|| inner.classify_all(&rows, &|| {})).py()?;
        let labels: Vec<Option<&Py<PyAny>>> = records
            .iter()
            .map(|r| r.prediction.and_then(|c| self.classes.get(c)))
            .collect();
        PyList::new(
            py,
            labels.into_iter().map(|l| l.map(|l| l.bind(py).clone())),
        )
    }

    /// The class labels in class order (order of first appearance in `labels`).
    #[getter]
    fn classes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.classes.iter().map(|c| c.bind(py).clone()))
    }

    /// What the cross-validation scored when `lam` was left out, as a JSON string (grid, mean
    /// per-class accuracy per λ, the chosen λ); None when nothing was chosen.
    #[getter]
    fn selection(&self) -> Option<String> {
        self.selection.clone()
    }

    /// Descriptor length.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dimension()
    }

    /// The settings in use, as a dict of the keywords.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.settings();
        let dict = PyDict::new(py);
        dict.set_item("method", choice_name(&s.method))?;
        dict.set_item("rule", choice_name(&s.rule))?;
        dict.set_item("lam", s.lambda)?;
        dict.set_item("lambda_rule", choice_name(&s.lambda_rule))?;
        dict.set_item("pca_whiten", s.whiten)?;
        dict.set_item("abstain", s.abstain)?;
        dict.set_item("center", s.center)?;
        dict.set_item("pca", s.pca)?;
        dict.set_item(
            "kernel",
            if s.kernel.is_linear() {
                "linear"
            } else {
                "chi2"
            },
        )?;
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        format!(
            "Categorizer(classes={}, dim={})",
            self.classes.len(),
            self.inner.dimension()
        )
    }
}
