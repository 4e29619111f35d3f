//! The categorizer itself: its settings and errors, the class blocks `[A₁ … A_c I]`, the
//! decision of one test descriptor, and evaluation against labels.

use super::kernel::{Kernel, KernelPca, TrainingGram};
use crate::engine::{
    Dictionary, EngineError, Homotopy, Normalization, PathCheckpoints, Problem, Solution, Solver,
};
use crate::eval::{CategorizationMetrics, ConfusionMatrix};
use crate::features::Pca;
use rayon::prelude::*;
use serde::Serialize;
use std::ops::Range;
use std::time::Instant;

/// How a class is scored from the ℓ1 code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Signed sum of the normalised coefficients of the class block (the paper).
    Sum,
    /// Smallest class-wise reconstruction residual `‖b − A_i x_i − e‖₂` (Wright et al. 2009).
    Residual,
}

pub use crate::tasks::loop_closure::LambdaRule;
pub use crate::tasks::Method;

/// Errors of the categorization task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CategorizeError {
    /// λ must be finite and > 0.
    #[error("lambda must be finite and > 0 (below 1 when relative), got {0}")]
    InvalidLambda(f64),
    /// Categorization needs at least two classes.
    #[error("categorization needs at least 2 classes, got {0}")]
    TooFewClasses(usize),
    /// A class without training descriptors.
    #[error("class {class} ({name}) has no training descriptors")]
    EmptyClass {
        /// Class index.
        class: usize,
        /// Class name (or its index as text).
        name: String,
    },
    /// A label not below the number of classes.
    #[error("label {label} of sample {sample} is out of range for {classes} classes")]
    LabelOutOfRange {
        /// Sample index.
        sample: usize,
        /// Its label.
        label: usize,
        /// Number of classes.
        classes: usize,
    },
    /// Two lengths that must agree do not.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being sized.
        what: &'static str,
        /// The size required.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// A descriptor of zero norm after centring (e.g. equal to the training mean).
    #[error("{what} {index} has zero norm after centring")]
    ZeroNormDescriptor {
        /// `training descriptor` or `test descriptor`.
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// The principal-component projection cannot be fitted or applied.
    #[error("{0}")]
    Projection(String),
    /// Cross-validation settings that cannot work on these data.
    #[error("cross-validation: {0}")]
    InvalidSelection(String),
    /// A descriptor the engine rejects (NaN/∞; the engine's reason follows in the chain).
    #[error("{what} {index}")]
    BadDescriptor {
        /// `training descriptor` or `test descriptor`.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The engine's complaint.
        source: EngineError,
    },
}

/// Settings of the classifier; [`CategorizeSettings::validate`] checks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategorizeSettings {
    /// ℓ1 code or nearest-neighbour baseline.
    pub method: Method,
    /// Decision rule of the ℓ1 method.
    pub rule: Rule,
    /// Lasso weight λ (> 0; below 1 when relative).
    pub lambda: f64,
    /// Whether `lambda` is absolute or a fraction of `λ₀ = ‖[A I]ᵀb‖∞` of each test descriptor.
    pub lambda_rule: LambdaRule,
    /// Whether the identity block may win ("no decision"; off by default); see the module docs.
    pub abstain: bool,
    /// Subtract the mean training descriptor from every descriptor (then re-normalise).
    pub center: bool,
    /// Project every descriptor onto this many principal axes of the training descriptors
    /// (fitted in [`Categorizer::new`], so on the training split only; the axes are read in
    /// `f32`, [`Pca::with_f32_axes`]); `None`: no projection.
    pub pca: Option<usize>,
    /// Whitening strength of the projection in `[0, 1]` (coordinate i divided by `σ_i^w`;
    /// 0: none), see [`Pca::whitened`]; only used with `pca` and the linear kernel.
    pub whiten: f64,
    /// The kernel whose principal coordinates the code works in ([`Kernel::Linear`]: the
    /// descriptors, or their projection); a non-linear one needs `pca`, its coordinate count.
    pub kernel: Kernel,
}

impl Default for CategorizeSettings {
    /// The sum rule with λ = 0.07·λ₀ (relative, so the same value holds for any descriptor
    /// length), the middle of [`SelectionSettings::default`](super::SelectionSettings::default)'s grid that cross-validation
    /// chooses from when the CLI is not given a λ.
    fn default() -> Self {
        CategorizeSettings {
            method: Method::L1,
            rule: Rule::Sum,
            lambda: 0.07,
            lambda_rule: LambdaRule::Relative,
            abstain: false,
            center: false,
            pca: None,
            whiten: 0.0,
            kernel: Kernel::Linear,
        }
    }
}

impl CategorizeSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), CategorizeError> {
        if !(self.lambda.is_finite() && self.lambda > 0.0)
            || (self.lambda_rule == LambdaRule::Relative && self.lambda >= 1.0)
        {
            return Err(CategorizeError::InvalidLambda(self.lambda));
        }
        if !(0.0..=1.0).contains(&self.whiten) {
            return Err(CategorizeError::Projection(format!(
                "whitening strength must be in [0, 1], got {}",
                self.whiten
            )));
        }
        if self.pca == Some(0) {
            return Err(CategorizeError::Projection(
                "PCA needs at least 1 component, got 0".into(),
            ));
        }
        if self.whiten != 0.0 && !self.kernel.is_linear() {
            return Err(CategorizeError::Projection(format!(
                "whitening ({}) applies to the linear kernel's PCA only; choose the linear kernel \
                 (--kernel linear) or leave whitening out",
                self.whiten
            )));
        }
        Ok(())
    }
}

/// The classifier's verdict on one test descriptor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategoryRecord {
    /// Index of the test descriptor.
    pub sample: usize,
    /// Decided class, `None` when the identity block won (no decision).
    pub prediction: Option<usize>,
    /// Best class by score, even when no decision was taken.
    pub best: usize,
    /// One score per class (larger is better): `s_i`, `−r_i` or the best cosine.
    pub scores: Vec<f64>,
    /// `‖e‖₂`, the innovation's energy (0 for the baseline).
    pub innovation_norm: f64,
    /// `max_i ‖A_i x_i‖₂`, the best class's reconstruction energy (0 for the baseline).
    pub best_class_norm: f64,
    /// Homotopy steps (0 for the baseline).
    pub steps: usize,
    /// Classification time in seconds (descriptor given).
    pub seconds: f64,
}

/// Training descriptors arranged as class blocks, ready to classify.
#[derive(Debug, Clone)]
pub struct Categorizer {
    pub(super) settings: CategorizeSettings,
    dictionary: Dictionary,
    blocks: Vec<Range<usize>>,
    /// Mean training descriptor subtracted before normalising (empty: none).
    mean: Vec<f64>,
    /// Projection applied to every descriptor first, fitted on the training descriptors.
    pca: Option<Pca>,
    /// Kernel PCA applied instead with a non-linear kernel, fitted on the training descriptors.
    kernel_map: Option<KernelPca>,
}

impl Categorizer {
    /// Builds `[A₁ … A_c]` from `train` with `labels` in `0..classes` (any order; each class
    /// becomes one contiguous block, in class order). `names` (optional, one per class) only
    /// serves error messages.
    pub fn new(
        settings: CategorizeSettings,
        train: &[Vec<f64>],
        labels: &[usize],
        classes: usize,
        names: Option<&[String]>,
    ) -> Result<Self, CategorizeError> {
        Self::with_gram(settings, train, labels, classes, names, None)
    }

    /// [`Categorizer::new`], a non-linear kernel's map fitted on `gram` when given (the
    /// kernel's Gram matrix over `train`, as the cross-validation computed it; checked) instead
    /// of computing it again. The model is the same either way.
    pub fn with_gram(
        settings: CategorizeSettings,
        train: &[Vec<f64>],
        labels: &[usize],
        classes: usize,
        names: Option<&[String]>,
        gram: Option<&TrainingGram>,
    ) -> Result<Self, CategorizeError> {
        settings.validate()?;
        check_training(train, labels, classes)?;
        let (mut pca, mut kernel_map) = (None, None);
        if !settings.kernel.is_linear() && settings.pca.is_none() {
            return Err(CategorizeError::Projection(
                "a non-linear kernel needs a number of coordinates (pca)".into(),
            ));
        }
        let projected = match settings.pca {
            Some(k) if !settings.kernel.is_linear() => {
                let fitted = match gram {
                    Some(gram) => KernelPca::fit_with_gram(&settings.kernel, train, k, gram),
                    None => KernelPca::fit(&settings.kernel, train, k),
                };
                let (map, projected) = fitted.map_err(|e| {
                    CategorizeError::Projection(format!("training descriptors: {e}"))
                })?;
                kernel_map = Some(map);
                Some(projected)
            }
            Some(k) => {
                let (fitted, projected) = fit_projection(train, k, settings.whiten)?;
                pca = Some(fitted);
                Some(projected)
            }
            None => None,
        };
        let train = projected.as_deref().unwrap_or(train);
        let mean = if settings.center {
            mean_direction(train)
        } else {
            Vec::new()
        };
        let (dictionary, blocks) = class_blocks(train, labels, classes, &mean, names)?;
        Ok(Categorizer {
            settings,
            dictionary,
            blocks,
            mean,
            pca,
            kernel_map,
        })
    }

    /// Its settings.
    pub fn settings(&self) -> &CategorizeSettings {
        &self.settings
    }

    /// Switches between the ℓ1 code and the nearest-neighbour baseline over the same atoms.
    pub fn set_method(&mut self, method: Method) {
        self.settings.method = method;
    }

    /// Length of the descriptors it takes (before any projection).
    pub fn dimension(&self) -> usize {
        match (&self.pca, &self.kernel_map) {
            (Some(pca), _) => pca.dim(),
            (None, Some(map)) => map.dim(),
            (None, None) => self.dictionary.rows(),
        }
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.blocks.len()
    }

    /// Classifies one descriptor; `solver` keeps its workspaces across calls.
    pub fn classify(
        &self,
        solver: &mut Homotopy,
        sample: usize,
        b: &[f64],
    ) -> Result<CategoryRecord, CategorizeError> {
        let started = Instant::now();
        let b = self.prepared(sample, b)?;
        let mut record = match self.settings.method {
            Method::Nn => self.nearest(sample, &b),
            Method::L1 => self.sparse(solver, sample, &b).map_err(bad_test(sample))?,
        };
        record.seconds = started.elapsed().as_secs_f64();
        Ok(record)
    }

    /// [`Categorizer::classify`] at every λ of `lambdas` (in the settings' [`LambdaRule`])
    /// from one homotopy path ([`PathCheckpoints`]): one record per λ, in order, each the
    /// record `classify` gives at that λ (the lasso's solution at each λ is the same; the
    /// baseline ignores λ). `seconds` is the whole grid's time.
    pub fn classify_grid(
        &self,
        solver: &mut PathCheckpoints,
        sample: usize,
        b: &[f64],
        lambdas: &[f64],
    ) -> Result<Vec<CategoryRecord>, CategorizeError> {
        let started = Instant::now();
        let b = self.prepared(sample, b)?;
        let mut records = match self.settings.method {
            Method::Nn => vec![self.nearest(sample, &b); lambdas.len()],
            Method::L1 => {
                let lambda0 = self.lambda_zero(&b);
                let absolute: Vec<f64> = match self.settings.lambda_rule {
                    LambdaRule::Absolute => lambdas.to_vec(),
                    LambdaRule::Relative => lambdas.iter().map(|c| c * lambda0).collect(),
                };
                let solutions = (solver.solve(&self.dictionary, &b, &absolute, true))
                    .map_err(bad_test(sample))?;
                (solutions.iter())
                    .map(|solution| self.record(sample, &b, solution))
                    .collect()
            }
        };
        let seconds = started.elapsed().as_secs_f64();
        records.iter_mut().for_each(|r| r.seconds = seconds);
        Ok(records)
    }

    /// The descriptor as the dictionary's atoms are: checked, projected, centred, unit norm.
    fn prepared(&self, sample: usize, b: &[f64]) -> Result<Vec<f64>, CategorizeError> {
        if b.len() != self.dimension() {
            return Err(CategorizeError::DimensionMismatch {
                what: "test descriptor length",
                expected: self.dimension(),
                found: b.len(),
            });
        }
        crate::engine::check_finite("descriptor", b).map_err(bad_test(sample))?;
        let projected = match (&self.pca, &self.kernel_map) {
            (Some(pca), _) => Some(pca.project(b).map_err(|e| {
                CategorizeError::Projection(format!("test descriptor {sample}: {e}"))
            })?),
            (None, Some(map)) => Some(map.project(b).map_err(|e| {
                CategorizeError::Projection(format!("test descriptor {sample}: {e}"))
            })?),
            (None, None) => None,
        };
        let b = projected.as_deref().unwrap_or(b);
        centred(b, &self.mean).ok_or(CategorizeError::ZeroNormDescriptor {
            what: "test descriptor",
            index: sample,
        })
    }

    /// Classifies every descriptor of `test` in parallel (one solver per worker thread),
    /// calling `progress()` after each; records come back in input order.
    pub fn classify_all(
        &self,
        test: &[Vec<f64>],
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<CategoryRecord>, CategorizeError> {
        test.par_iter()
            .enumerate()
            .map_init(Homotopy::default, |solver, (k, b)| {
                let record = self.classify(solver, k, b);
                progress();
                record
            })
            .collect()
    }

    /// [`Categorizer::classify_grid`] for every descriptor of `test` in parallel (one solver
    /// per worker thread): per descriptor, in input order, one record per λ of `lambdas`.
    pub fn classify_all_grid(
        &self,
        test: &[Vec<f64>],
        lambdas: &[f64],
    ) -> Result<Vec<Vec<CategoryRecord>>, CategorizeError> {
        test.par_iter()
            .enumerate()
            .map_init(PathCheckpoints::default, |solver, (k, b)| {
                self.classify_grid(solver, k, b, lambdas)
            })
            .collect()
    }

    /// `λ₀ = ‖[A I]ᵀb‖∞`, the smallest λ at which the code of b is zero.
    fn lambda_zero(&self, b: &[f64]) -> f64 {
        let mut cosines = vec![0.0; self.dictionary.cols()];
        crate::engine::certificate::correlate(&self.dictionary, b, &mut cosines);
        cosines.iter().chain(b).map(|v| v.abs()).fold(0.0, f64::max)
    }

    fn nearest(&self, sample: usize, b: &[f64]) -> CategoryRecord {
        let mut cosines = vec![0.0; self.dictionary.cols()];
        crate::engine::certificate::correlate(&self.dictionary, b, &mut cosines);
        let scores = crate::tasks::blocks::block_max(&self.blocks, &cosines);
        let best = argmax(&scores);
        CategoryRecord {
            sample,
            prediction: Some(best),
            best,
            scores,
            innovation_norm: 0.0,
            best_class_norm: 0.0,
            steps: 0,
            seconds: 0.0,
        }
    }

    fn sparse(
        &self,
        solver: &mut Homotopy,
        sample: usize,
        b: &[f64],
    ) -> Result<CategoryRecord, EngineError> {
        let lambda = match self.settings.lambda_rule {
            LambdaRule::Absolute => self.settings.lambda,
            LambdaRule::Relative => self.settings.lambda * self.lambda_zero(b),
        };
        let problem = Problem::lasso(&self.dictionary, b, lambda)?;
        let solution = solver.solve(&problem)?;
        Ok(self.record(sample, b, &solution))
    }

    /// The record of the lasso's `solution` for the prepared descriptor `b`.
    fn record(&self, sample: usize, b: &[f64], solution: &Solution) -> CategoryRecord {
        let x_hat = solution.x_hat();
        // ‖A_i x_i‖₂ for every class, from the non-zero coefficients only.
        let mut part = vec![0.0; b.len()];
        let energy: Vec<f64> = self
            .blocks
            .iter()
            .map(|block| {
                part.iter_mut().for_each(|v| *v = 0.0);
                for j in block.clone() {
                    let xj = solution.x[j];
                    if xj != 0.0 {
                        for (p, aij) in part.iter_mut().zip(self.dictionary.column(j)) {
                            *p += xj * aij;
                        }
                    }
                }
                part.iter().map(|v| v * v).sum::<f64>().sqrt()
            })
            .collect();
        let scores: Vec<f64> = match self.settings.rule {
            Rule::Sum => crate::tasks::blocks::block_sums(&self.blocks, &x_hat),
            Rule::Residual => {
                // r = b − e, then subtract each class's part.
                let base: Vec<f64> = b.iter().zip(&solution.e).map(|(b, e)| b - e).collect();
                let mut r = vec![0.0; b.len()];
                self.blocks
                    .iter()
                    .map(|block| {
                        r.copy_from_slice(&base);
                        for j in block.clone() {
                            let xj = solution.x[j];
                            if xj != 0.0 {
                                for (ri, aij) in r.iter_mut().zip(self.dictionary.column(j)) {
                                    *ri -= xj * aij;
                                }
                            }
                        }
                        -r.iter().map(|v| v * v).sum::<f64>().sqrt()
                    })
                    .collect()
            }
        };
        let best = argmax(&scores);
        let innovation_norm = solution.e.iter().map(|v| v * v).sum::<f64>().sqrt();
        let best_class_norm = energy.iter().copied().fold(0.0, f64::max);
        let abstained = self.settings.abstain && innovation_norm > best_class_norm;
        CategoryRecord {
            sample,
            prediction: (!abstained).then_some(best),
            best,
            scores,
            innovation_norm,
            best_class_norm,
            steps: solution.steps,
            seconds: 0.0,
        }
    }
}

/// The error of test descriptor `sample` that the engine rejects.
fn bad_test(sample: usize) -> impl Fn(EngineError) -> CategorizeError {
    move |source| CategorizeError::BadDescriptor {
        what: "test descriptor",
        index: sample,
        source,
    }
}

/// Confusion matrix and summary metrics of `records` against the true labels `truth`
/// (indexed by `record.sample`), with the class names.
pub fn evaluate(
    records: &[CategoryRecord],
    truth: &[usize],
    names: &[String],
) -> Result<CategorizationMetrics, crate::eval::EvalError> {
    let mut matrix = ConfusionMatrix::new(names.len());
    for r in records {
        let label =
            truth
                .get(r.sample)
                .copied()
                .ok_or(crate::eval::EvalError::DimensionMismatch {
                    what: "test labels",
                    expected: r.sample + 1,
                    found: truth.len(),
                })?;
        matrix.add(label, r.prediction)?;
    }
    matrix.summary(names)
}

/// Checks that `labels` match `train` one to one, lie below `classes` (≥ 2) and that every
/// descriptor has one length.
pub(super) fn check_training(
    train: &[Vec<f64>],
    labels: &[usize],
    classes: usize,
) -> Result<(), CategorizeError> {
    if classes < 2 {
        return Err(CategorizeError::TooFewClasses(classes));
    }
    if labels.len() != train.len() {
        return Err(CategorizeError::DimensionMismatch {
            what: "training labels",
            expected: train.len(),
            found: labels.len(),
        });
    }
    if let Some((sample, &label)) = labels.iter().enumerate().find(|(_, &l)| l >= classes) {
        return Err(CategorizeError::LabelOutOfRange {
            sample,
            label,
            classes,
        });
    }
    let dimension = train.first().map_or(0, Vec::len);
    if let Some(d) = train.iter().find(|d| d.len() != dimension) {
        return Err(CategorizeError::DimensionMismatch {
            what: "training descriptor length",
            expected: dimension,
            found: d.len(),
        });
    }
    Ok(())
}

/// The projection onto `k` principal axes of `train` (whitened by `whiten`, axes read in
/// `f32`) and the projected training descriptors.
pub(super) fn fit_projection(
    train: &[Vec<f64>],
    k: usize,
    whiten: f64,
) -> Result<(Pca, Vec<Vec<f64>>), CategorizeError> {
    let pca = Pca::fit(train, k)
        .and_then(|p| p.whitened(whiten))
        .map(Pca::with_f32_axes)
        .map_err(|e| CategorizeError::Projection(format!("training descriptors: {e}")))?;
    let projected = train
        .iter()
        .enumerate()
        .map(|(index, d)| {
            pca.project(d).map_err(|e| {
                CategorizeError::Projection(format!("training descriptor {index}: {e}"))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((pca, projected))
}

/// The mean of the unit-scaled descriptors (empty for none).
pub(super) fn mean_direction(train: &[Vec<f64>]) -> Vec<f64> {
    let Some(first) = train.first() else {
        return Vec::new();
    };
    let mut mean = vec![0.0; first.len()];
    for d in train {
        let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 0.0 && norm.is_finite() {
            mean.iter_mut().zip(d).for_each(|(m, v)| *m += v / norm);
        }
    }
    mean.iter_mut().for_each(|m| *m /= train.len() as f64);
    mean
}

/// The dictionary `[A₁ … A_c]` (each descriptor centred by `mean`) and each class's columns.
pub(super) fn class_blocks(
    train: &[Vec<f64>],
    labels: &[usize],
    classes: usize,
    mean: &[f64],
    names: Option<&[String]>,
) -> Result<(Dictionary, Vec<Range<usize>>), CategorizeError> {
    let dimension = train.first().map_or(0, Vec::len);
    let mut dictionary =
        Dictionary::with_capacity(dimension, train.len(), Normalization::Normalize);
    let mut blocks = Vec::with_capacity(classes);
    for class in 0..classes {
        let start = dictionary.cols();
        for (index, d) in train
            .iter()
            .enumerate()
            .filter(|(k, _)| labels[*k] == class)
        {
            let what = "training descriptor";
            let d = centred(d, mean).ok_or(CategorizeError::ZeroNormDescriptor { what, index })?;
            dictionary
                .push(&d)
                .map_err(|source| CategorizeError::BadDescriptor {
                    what,
                    index,
                    source,
                })?;
        }
        if dictionary.cols() == start {
            let name = names
                .and_then(|n| n.get(class).cloned())
                .unwrap_or_else(|| class.to_string());
            return Err(CategorizeError::EmptyClass { class, name });
        }
        blocks.push(start..dictionary.cols());
    }
    Ok((dictionary, blocks))
}

/// `(d − mean)/‖d − mean‖₂` (no subtraction when `mean` is empty); `None` for a zero result.
pub(super) fn centred(d: &[f64], mean: &[f64]) -> Option<Vec<f64>> {
    let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    let v: Vec<f64> = if mean.is_empty() {
        d.to_vec()
    } else {
        d.iter().zip(mean).map(|(v, m)| v / norm - m).collect()
    };
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (n > 1e-12 * norm.max(1.0) && n.is_finite()).then(|| v.iter().map(|x| x / n).collect())
}

/// Index of the largest value; NaN never wins (0 when every value is NaN).
pub(super) fn argmax(values: &[f64]) -> usize {
    let mut best: Option<usize> = None;
    for (i, &v) in values.iter().enumerate() {
        if !v.is_nan() && best.is_none_or(|b| v > values[b]) {
            best = Some(i);
        }
    }
    best.unwrap_or(0)
}
