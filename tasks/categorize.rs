//! Place categorization by sparse representation (Carrillo et al., IROS 2014; Wright et al.
//! 2009).
//!
//! The training descriptors of class i form the block `A_i`; the dictionary is
//! `D = [A₁ … A_c I]`, the identity block `I` absorbing whatever no training image explains.
//! A test descriptor b (unit norm) is coded by the lasso (6) `min λ‖α‖₁ + ½‖Dα − b‖₂²`,
//! `α = [x; e]`, normalised `α̂ = α/‖α‖₂`. Decision rules ([`Rule`]):
//!
//! * `sum` (the paper): class score `s_i = Σ_{j∈A_i} x̂_j` (signed), decision `argmax_i s_i`;
//! * `residual` (Wright et al. SRC): `r_i = ‖b − A_i x_i − e‖₂`, decision `argmin_i r_i`
//!   (the reported score is `−r_i`, so larger is better for both rules).
//!
//! **No decision.** The identity block is one more "class": it wins, and the record carries no
//! prediction, when the innovation reconstructs more of b than any class does,
//! `‖e‖₂ > max_i ‖A_i x_i‖₂` (b is better explained as new than as any known kind of place).
//! The ℓ2 energy is used rather than the ℓ1 mass `‖e‖₁` vs `Σ_{j∈A_i}|x_j|`: the innovation is
//! spread over n coordinates, so its ℓ1 mass grows like √n and, measured on scene15 with GIST
//! (n = 512), the ℓ1 comparison abstained on 36–98 % of the test images. The rule is the same
//! for both decision rules and can be switched off ([`CategorizeSettings::abstain`]).
//! The baseline [`Method::Nn`] decides by the cosine nearest training descriptor (score of a
//! class: its best cosine) and never abstains.
//!
//! **Centring** ([`CategorizeSettings::center`]): descriptors such as GIST and HOG are
//! non-negative and share a large common component, so every pair of images has a high
//! cosine. Subtracting the mean training descriptor (then re-normalising, train and test
//! alike) leaves the part that tells classes apart. Measured on scene15 with GIST it does not
//! pay (mean class accuracy 0.675 centred vs 0.677 raw on a 600-image test subset, and the
//! ℓ2 no-decision rule then abstains more), so it is off by default.
//!
//! **Projection** ([`CategorizeSettings::pca`]): long descriptors (CENTRIST, 7874 values) are
//! projected onto principal axes fitted on the training descriptors in [`Categorizer::new`].
//! **Model selection** ([`select_lambda`]): λ is chosen by stratified k-fold cross-validation
//! on the training descriptors alone (each fold's model, projection included, is fitted on the
//! other folds), so the test split is used once, for the final number.

use crate::engine::{Dictionary, EngineError, Homotopy, Normalization, Problem, Solver};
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

pub use super::Method;

/// Errors of the categorization task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CategorizeError {
    /// λ must be finite and > 0.
    #[error("lambda must be finite and > 0, got {0}")]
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
    /// Lasso weight λ (> 0).
    pub lambda: f64,
    /// Whether the identity block may win ("no decision"); see the module docs.
    pub abstain: bool,
    /// Subtract the mean training descriptor from every descriptor (then re-normalise).
    pub center: bool,
    /// Project every descriptor onto this many principal axes of the training descriptors
    /// (fitted in [`Categorizer::new`], so on the training split only; the axes are read in
    /// `f32`, [`Pca::with_f32_axes`]); `None`: no projection.
    pub pca: Option<usize>,
    /// Whitening strength of the projection in `[0, 1]` (coordinate i divided by `σ_i^w`;
    /// 0: none), see [`Pca::whitened`]; only used with `pca`.
    pub whiten: f64,
}

impl Default for CategorizeSettings {
    fn default() -> Self {
        CategorizeSettings {
            method: Method::L1,
            rule: Rule::Sum,
            lambda: 0.1,
            abstain: true,
            center: false,
            pca: None,
            whiten: 0.0,
        }
    }
}

impl CategorizeSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), CategorizeError> {
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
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
    settings: CategorizeSettings,
    dictionary: Dictionary,
    blocks: Vec<Range<usize>>,
    /// Mean training descriptor subtracted before normalising (empty: none).
    mean: Vec<f64>,
    /// Projection applied to every descriptor first, fitted on the training descriptors.
    pca: Option<Pca>,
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
        settings.validate()?;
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
        let (pca, projected) = match settings.pca {
            Some(k) => {
                let pca = Pca::fit(train, k)
                    .and_then(|p| p.whitened(settings.whiten))
                    .map(Pca::with_f32_axes)
                    .map_err(|e| {
                        CategorizeError::Projection(format!("training descriptors: {e}"))
                    })?;
                let projected = train
                    .iter()
                    .enumerate()
                    .map(|(index, d)| {
                        pca.project(d).map_err(|e| {
                            CategorizeError::Projection(format!("training descriptor {index}: {e}"))
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                (Some(pca), Some(projected))
            }
            None => (None, None),
        };
        let train = projected.as_deref().unwrap_or(train);
        let dimension = train.first().map_or(0, Vec::len);
        let mean = if settings.center && !train.is_empty() {
            let mut mean = vec![0.0; dimension];
            for d in train {
                let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm > 0.0 && norm.is_finite() {
                    mean.iter_mut().zip(d).for_each(|(m, v)| *m += v / norm);
                }
            }
            mean.iter_mut().for_each(|m| *m /= train.len() as f64);
            mean
        } else {
            Vec::new()
        };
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
                let d = centred(d, &mean).ok_or(CategorizeError::ZeroNormDescriptor {
                    what: "training descriptor",
                    index,
                })?;
                dictionary
                    .push(&d)
                    .map_err(|source| CategorizeError::BadDescriptor {
                        what: "training descriptor",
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
        Ok(Categorizer {
            settings,
            dictionary,
            blocks,
            mean,
            pca,
        })
    }

    /// Its settings.
    pub fn settings(&self) -> &CategorizeSettings {
        &self.settings
    }

    /// Length of the descriptors it takes (before any projection).
    pub fn dimension(&self) -> usize {
        self.pca.as_ref().map_or(self.dictionary.rows(), Pca::dim)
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
        if b.len() != self.dimension() {
            return Err(CategorizeError::DimensionMismatch {
                what: "test descriptor length",
                expected: self.dimension(),
                found: b.len(),
            });
        }
        let bad = |source| CategorizeError::BadDescriptor {
            what: "test descriptor",
            index: sample,
            source,
        };
        crate::engine::check_finite("descriptor", b).map_err(bad)?;
        let projected = match &self.pca {
            Some(pca) => Some(pca.project(b).map_err(|e| {
                CategorizeError::Projection(format!("test descriptor {sample}: {e}"))
            })?),
            None => None,
        };
        let b = projected.as_deref().unwrap_or(b);
        let b = centred(b, &self.mean).ok_or(CategorizeError::ZeroNormDescriptor {
            what: "test descriptor",
            index: sample,
        })?;
        let mut record = match self.settings.method {
            Method::Nn => self.nearest(sample, &b),
            Method::L1 => self.sparse(solver, sample, &b).map_err(bad)?,
        };
        record.seconds = started.elapsed().as_secs_f64();
        Ok(record)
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

    fn nearest(&self, sample: usize, b: &[f64]) -> CategoryRecord {
        let mut cosines = vec![0.0; self.dictionary.cols()];
        crate::engine::certificate::correlate(&self.dictionary, b, &mut cosines);
        let scores = super::blocks::block_max(&self.blocks, &cosines);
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
        let problem = Problem::lasso(&self.dictionary, b, self.settings.lambda)?;
        let solution = solver.solve(&problem)?;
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
            Rule::Sum => super::blocks::block_sums(&self.blocks, &x_hat),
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
        Ok(CategoryRecord {
            sample,
            prediction: (!abstained).then_some(best),
            best,
            scores,
            innovation_norm,
            best_class_norm,
            steps: solution.steps,
            seconds: 0.0,
        })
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

/// How λ is chosen by [`select_lambda`]: stratified k-fold cross-validation on the training
/// descriptors only.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SelectionSettings {
    /// Number of folds k (≥ 2); the r-th training sample of each class (in input order) is
    /// held out in fold `r mod k`.
    pub folds: usize,
    /// Candidate λ values, tried in this order.
    pub grid: Vec<f64>,
    /// Score at most this many held-out samples per class in each fold (`None`: all), to make
    /// a grid affordable; every fold's dictionary still holds all its training samples.
    pub held_out_per_class: Option<usize>,
}

impl Default for SelectionSettings {
    fn default() -> Self {
        SelectionSettings {
            folds: 5,
            grid: vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2],
            held_out_per_class: None,
        }
    }
}

/// What [`select_lambda`] measured and chose; written into summaries.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LambdaSelection {
    /// How: `"k-fold stratified cross-validation on the training split"`.
    pub protocol: String,
    /// Number of folds.
    pub folds: usize,
    /// Held-out samples scored per class and fold (`None`: all).
    pub held_out_per_class: Option<usize>,
    /// Held-out samples scored in all.
    pub held_out: usize,
    /// The candidates.
    pub grid: Vec<f64>,
    /// Mean per-class accuracy of the held-out predictions, one per candidate.
    pub mean_class_accuracy: Vec<f64>,
    /// No-decision rate of the held-out predictions, one per candidate.
    pub no_decision_rate: Vec<f64>,
    /// The candidate with the best mean per-class accuracy (the larger λ on ties).
    pub lambda: f64,
}

/// Chooses λ for `settings` (its method, rule, projection, …) by k-fold cross-validation on
/// `train` alone: every candidate codes each held-out fold against a dictionary of the other
/// folds (a projection is refitted on those folds), and the held-out predictions of all folds
/// are scored together by mean per-class accuracy.
pub fn select_lambda(
    settings: &CategorizeSettings,
    selection: &SelectionSettings,
    train: &[Vec<f64>],
    labels: &[usize],
    classes: usize,
) -> Result<LambdaSelection, CategorizeError> {
    let variant = [(settings.method, settings.rule)];
    let mut chosen = select_lambdas(settings, selection, train, labels, None, classes, &variant)?;
    Ok(chosen.remove(0))
}

/// [`select_lambda`] for several (method, rule) variants over the same fold models (each
/// fold's projection is fitted once), optionally with one companion descriptor per training
/// sample (e.g. the descriptor of its mirrored image), added as an extra atom of the same
/// class whenever the sample is in a fold's training part and never held out: a held-out
/// image's companion is not in its fold's dictionary. One selection per variant, in order.
pub fn select_lambdas(
    settings: &CategorizeSettings,
    selection: &SelectionSettings,
    train: &[Vec<f64>],
    labels: &[usize],
    companions: Option<&[Vec<f64>]>,
    classes: usize,
    variants: &[(Method, Rule)],
) -> Result<Vec<LambdaSelection>, CategorizeError> {
    if let Some(companions) = companions.filter(|c| c.len() != train.len()) {
        return Err(CategorizeError::DimensionMismatch {
            what: "companion descriptors",
            expected: train.len(),
            found: companions.len(),
        });
    }
    let bad = |msg: String| Err(CategorizeError::InvalidSelection(msg));
    let k = selection.folds;
    if k < 2 {
        return bad(format!("at least 2 folds are needed, got {k}"));
    }
    if selection.grid.is_empty() {
        return bad("the λ grid is empty".into());
    }
    if let Some(&l) = selection
        .grid
        .iter()
        .find(|l| !(l.is_finite() && **l > 0.0))
    {
        return Err(CategorizeError::InvalidLambda(l));
    }
    if selection.held_out_per_class == Some(0) {
        return bad("held-out samples per class must be at least 1, got 0".into());
    }
    if labels.len() != train.len() {
        return Err(CategorizeError::DimensionMismatch {
            what: "training labels",
            expected: train.len(),
            found: labels.len(),
        });
    }
    let mut rank = vec![0usize; train.len()];
    let mut count = vec![0usize; classes];
    for (i, &l) in labels.iter().enumerate() {
        if l >= classes {
            return Err(CategorizeError::LabelOutOfRange {
                sample: i,
                label: l,
                classes,
            });
        }
        rank[i] = count[l];
        count[l] += 1;
    }
    if let Some((class, &n)) = count.iter().enumerate().find(|(_, &n)| n < k) {
        return bad(format!(
            "class {class} has {n} training samples, {k} folds need at least {k}"
        ));
    }
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let folds: Vec<(Vec<usize>, Vec<usize>)> = (0..k)
        .map(|f| {
            let fit: Vec<usize> = (0..train.len()).filter(|&i| rank[i] % k != f).collect();
            let held: Vec<usize> = (0..train.len())
                .filter(|&i| rank[i] % k == f)
                .filter(|&i| {
                    selection
                        .held_out_per_class
                        .is_none_or(|cap| rank[i] / k < cap)
                })
                .collect();
            (fit, held)
        })
        .collect();
    let held_out = folds.iter().map(|(_, h)| h.len()).sum();
    let template = LambdaSelection {
        protocol: format!("{k}-fold stratified cross-validation on the training split"),
        folds: k,
        held_out_per_class: selection.held_out_per_class,
        held_out,
        grid: selection.grid.clone(),
        mean_class_accuracy: Vec::new(),
        no_decision_rate: Vec::new(),
        lambda: selection.grid[0],
    };
    // Fit each fold's model once (the projection is the expensive part), then vary λ.
    let models: Vec<(Categorizer, Vec<Vec<f64>>, Vec<usize>)> = folds
        .iter()
        .map(|(fit, held)| {
            let mut a: Vec<Vec<f64>> = fit.iter().map(|&i| train[i].clone()).collect();
            let mut la: Vec<usize> = fit.iter().map(|&i| labels[i]).collect();
            if let Some(c) = companions {
                a.extend(fit.iter().map(|&i| c[i].clone()));
                la.extend(fit.iter().map(|&i| labels[i]));
            }
            let model = Categorizer::new(settings.clone(), &a, &la, classes, None)?;
            let b: Vec<Vec<f64>> = held.iter().map(|&i| train[i].clone()).collect();
            let lb: Vec<usize> = held.iter().map(|&i| labels[i]).collect();
            Ok((model, b, lb))
        })
        .collect::<Result<_, CategorizeError>>()?;
    let mut results = Vec::with_capacity(variants.len());
    for &(method, rule) in variants {
        let mut result = template.clone();
        let mut best = f64::NEG_INFINITY;
        for &lambda in &selection.grid {
            let mut matrix = ConfusionMatrix::new(classes);
            for (model, b, lb) in &models {
                let mut model = model.clone();
                model.settings.lambda = lambda;
                model.settings.method = method;
                model.settings.rule = rule;
                for r in model.classify_all(b, &|| {})? {
                    matrix
                        .add(lb[r.sample], r.prediction)
                        .map_err(|e| CategorizeError::InvalidSelection(e.to_string()))?;
                }
            }
            let m = matrix
                .summary(&names)
                .map_err(|e| CategorizeError::InvalidSelection(e.to_string()))?;
            let better = m.mean_class_accuracy > best
                || (m.mean_class_accuracy == best && lambda > result.lambda);
            if better {
                best = m.mean_class_accuracy;
                result.lambda = lambda;
            }
            result.mean_class_accuracy.push(m.mean_class_accuracy);
            result.no_decision_rate.push(m.no_decision_rate);
        }
        results.push(result);
    }
    Ok(results)
}

/// `(d − mean)/‖d − mean‖₂` (no subtraction when `mean` is empty); `None` for a zero result.
fn centred(d: &[f64], mean: &[f64]) -> Option<Vec<f64>> {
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
fn argmax(values: &[f64]) -> usize {
    let mut best: Option<usize> = None;
    for (i, &v) in values.iter().enumerate() {
        if !v.is_nan() && best.is_none_or(|b| v > values[b]) {
            best = Some(i);
        }
    }
    best.unwrap_or(0)
}
