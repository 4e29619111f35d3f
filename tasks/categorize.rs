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
//! **Model selection** ([`select_lambda`], [`select_recipe`]): λ (and the projection size) is
//! chosen by stratified k-fold cross-validation on the training descriptors alone (each fold's
//! model, projection included, is fitted on the other folds), so the test split is used once,
//! for the final number. λ is relative by default, `λ = c·‖[A I]ᵀb‖∞` per test descriptor, so
//! one grid of c fits any descriptor.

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

pub use super::loop_closure::LambdaRule;
pub use super::Method;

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
    /// The sum rule with λ = 0.07·λ₀ (relative, so the same value holds for any descriptor
    /// length), the middle of [`SelectionSettings::default`]'s grid that cross-validation
    /// chooses from when the CLI is not given a λ.
    fn default() -> Self {
        CategorizeSettings {
            method: Method::L1,
            rule: Rule::Sum,
            lambda: 0.07,
            lambda_rule: LambdaRule::Relative,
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
        check_training(train, labels, classes)?;
        let (pca, projected) = match settings.pca {
            Some(k) => {
                let (pca, projected) = fit_projection(train, k, settings.whiten)?;
                (Some(pca), Some(projected))
            }
            None => (None, None),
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

    /// `λ₀ = ‖[A I]ᵀb‖∞`, the smallest λ at which the code of b is zero.
    fn lambda_zero(&self, b: &[f64]) -> f64 {
        let mut cosines = vec![0.0; self.dictionary.cols()];
        crate::engine::certificate::correlate(&self.dictionary, b, &mut cosines);
        cosines.iter().chain(b).map(|v| v.abs()).fold(0.0, f64::max)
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
        let lambda = match self.settings.lambda_rule {
            LambdaRule::Absolute => self.settings.lambda,
            LambdaRule::Relative => self.settings.lambda * self.lambda_zero(b),
        };
        let problem = Problem::lasso(&self.dictionary, b, lambda)?;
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
    /// Candidate λ values, tried in this order (read by the settings' [`LambdaRule`]).
    pub grid: Vec<f64>,
    /// Score at most this many held-out samples per class in each fold (`None`: all), to make
    /// a grid affordable; every fold's dictionary still holds all its training samples.
    pub held_out_per_class: Option<usize>,
}

impl Default for SelectionSettings {
    /// 5 folds, 6 held-out samples per class and fold, relative λ ∈ {0.04 … 0.2}·λ₀.
    fn default() -> Self {
        SelectionSettings {
            folds: 5,
            grid: vec![0.04, 0.07, 0.1, 0.15, 0.2],
            held_out_per_class: Some(6),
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

impl LambdaSelection {
    /// The best cross-validated mean per-class accuracy.
    pub fn best(&self) -> f64 {
        self.mean_class_accuracy
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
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

/// Training data of one cross-validation run: the samples, their labels, and optionally one
/// companion descriptor per sample (e.g. the descriptor of its mirrored image), added as an
/// extra atom of the same class whenever the sample is in a fold's training part and never
/// held out.
#[derive(Debug, Clone, Copy)]
pub struct TrainingSet<'a> {
    /// One descriptor per sample.
    pub descriptors: &'a [Vec<f64>],
    /// One label per sample, in `0..classes`.
    pub labels: &'a [usize],
    /// One companion descriptor per sample, or none.
    pub companions: Option<&'a [Vec<f64>]>,
    /// Number of classes.
    pub classes: usize,
}

/// One fold: the fold's model (fitted on its training part) and its held-out samples.
type FoldModel = (Categorizer, Vec<Vec<f64>>, Vec<usize>);

/// One fold's descriptors and labels: its training part, then its held-out part.
type FoldData = (Vec<Vec<f64>>, Vec<usize>, Vec<Vec<f64>>, Vec<usize>);

/// The folds of a cross-validation: (training part, held-out part) sample indices.
type Folds = Vec<(Vec<usize>, Vec<usize>)>;

/// [`select_lambda`] for several (method, rule) variants over the same fold models (each
/// fold's projection is fitted once), optionally with companion descriptors (see
/// [`TrainingSet`]): a held-out image's companion is not in its fold's dictionary. One
/// selection per variant, in order.
pub fn select_lambdas(
    settings: &CategorizeSettings,
    selection: &SelectionSettings,
    train: &[Vec<f64>],
    labels: &[usize],
    companions: Option<&[Vec<f64>]>,
    classes: usize,
    variants: &[(Method, Rule)],
) -> Result<Vec<LambdaSelection>, CategorizeError> {
    let set = TrainingSet {
        descriptors: train,
        labels,
        companions,
        classes,
    };
    let (folds, template) = plan_folds(selection, &set)?;
    // Fit each fold's model once (the projection is the expensive part), then vary λ.
    let models: Vec<FoldModel> = folds
        .iter()
        .map(|(fit, held)| {
            let (a, la) = fold_training(&set, fit);
            let model = Categorizer::new(settings.clone(), &a, &la, classes, None)?;
            let (b, lb) = fold_held_out(&set, held);
            Ok((model, b, lb))
        })
        .collect::<Result<_, CategorizeError>>()?;
    variants
        .iter()
        .map(|&(method, rule)| score_grid(&models, &template, classes, method, rule))
        .collect()
}

/// What [`select_recipe`] measured and chose: one λ selection per projection size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecipeSelection {
    /// The candidate projection sizes (principal axes; `None`: no projection), in order.
    pub pca: Vec<Option<usize>>,
    /// The λ selection at each size.
    pub by_pca: Vec<LambdaSelection>,
    /// The chosen size: the best cross-validated score (the smaller size on ties).
    pub chosen_pca: Option<usize>,
    /// The chosen λ at that size.
    pub lambda: f64,
    /// Wall time of the whole selection, seconds.
    pub seconds: f64,
}

/// Chooses the projection size among `pcas` (`None`: no projection) and λ among
/// `selection.grid` together, by the cross-validation of [`select_lambdas`]: each fold's
/// projection is fitted once with the largest size and every smaller size reads its leading
/// coordinates (the leading axes of a fit are the axes of a smaller fit), so the folds cost
/// one fit each.
pub fn select_recipe(
    settings: &CategorizeSettings,
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
    pcas: &[Option<usize>],
) -> Result<RecipeSelection, CategorizeError> {
    let started = Instant::now();
    if pcas.is_empty() {
        return Err(CategorizeError::InvalidSelection(
            "no projection size to choose from".into(),
        ));
    }
    let largest = pcas.iter().flatten().copied().max();
    let (folds, template) = plan_folds(selection, set)?;
    let plain = CategorizeSettings {
        pca: None,
        ..settings.clone()
    };
    // Per fold: the descriptors, and their unnormalised coordinates along the largest fit's axes.
    let data: Vec<(FoldData, Option<FoldData>)> = folds
        .iter()
        .map(|(fit, held)| {
            let (a, la) = fold_training(set, fit);
            let (b, lb) = fold_held_out(set, held);
            let projected = largest
                .map(|k| fold_coordinates(&a, &b, k, settings.whiten))
                .transpose()?
                .map(|[pa, pb]| (pa, la.clone(), pb, lb.clone()));
            Ok(((a, la, b, lb), projected))
        })
        .collect::<Result<_, CategorizeError>>()?;
    let mut by_pca = Vec::with_capacity(pcas.len());
    for &k in pcas {
        let models: Vec<FoldModel> = data
            .iter()
            .map(|(raw, projected)| {
                let (a, la, b, lb) = projected.as_ref().filter(|_| k.is_some()).unwrap_or(raw);
                let cut = |d: &[Vec<f64>]| -> Vec<Vec<f64>> {
                    d.iter()
                        .map(|v| v[..k.unwrap_or(v.len())].to_vec())
                        .collect()
                };
                let model = Categorizer::new(plain.clone(), &cut(a), la, set.classes, None)?;
                Ok((model, cut(b), lb.clone()))
            })
            .collect::<Result<_, CategorizeError>>()?;
        let (method, rule) = (settings.method, settings.rule);
        by_pca.push(score_grid(&models, &template, set.classes, method, rule)?);
    }
    let size = |k: Option<usize>| k.unwrap_or(usize::MAX);
    let mut chosen = 0;
    for (i, s) in by_pca.iter().enumerate() {
        let better = s.best() > by_pca[chosen].best()
            || (s.best() == by_pca[chosen].best() && size(pcas[i]) < size(pcas[chosen]));
        if better {
            chosen = i;
        }
    }
    Ok(RecipeSelection {
        pca: pcas.to_vec(),
        chosen_pca: pcas[chosen],
        lambda: by_pca[chosen].lambda,
        by_pca,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The coordinates of a fold's training and held-out descriptors along `k` principal axes of
/// its training part (unnormalised, so any leading part of them is a smaller projection).
fn fold_coordinates(
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    k: usize,
    whiten: f64,
) -> Result<[Vec<Vec<f64>>; 2], CategorizeError> {
    let pca = Pca::fit(a, k)
        .and_then(|p| p.whitened(whiten))
        .map(Pca::with_f32_axes)
        .map_err(|e| CategorizeError::Projection(format!("training descriptors: {e}")))?;
    let coordinates = |d: &[Vec<f64>]| {
        d.iter()
            .map(|v| pca.coordinates(v))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| CategorizeError::Projection(e.to_string()))
    };
    Ok([coordinates(a)?, coordinates(b)?])
}

/// Projection sizes [`choose_settings`] chooses among (those below the descriptor's length
/// and a fold's atoms), beside no projection for descriptors of at most
/// [`UNPROJECTED_MAX`] values.
pub const DEFAULT_PCA_SIZES: [usize; 3] = [128, 256, 384];

/// The longest descriptor [`choose_settings`] also tries unprojected (longer ones cost too
/// much per solve: CENTRIST + GIST has 8,386 values).
pub const UNPROJECTED_MAX: usize = 2048;

/// Which settings [`choose_settings`] keeps as given instead of choosing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fixed {
    /// Keep `lambda`.
    pub lambda: bool,
    /// Keep `pca` (`None` included: no projection).
    pub pca: bool,
}

/// The settings [`choose_settings`] arrived at, and its records.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The settings to train with.
    pub settings: CategorizeSettings,
    /// The λ selection at the chosen projection (absent: λ given and nothing chosen).
    pub selection: Option<LambdaSelection>,
    /// The projection-size selection (absent: `pca` given, or no size fits).
    pub recipe: Option<RecipeSelection>,
    /// Wall time of the cross-validation, seconds.
    pub seconds: f64,
}

/// The defaults of `categorize` (CLI and Python alike): λ among `selection.grid` and the
/// projection size among [`DEFAULT_PCA_SIZES`] by cross-validation on `set`, each unless
/// `fixed` keeps the value of `base`. A class with fewer samples than folds lowers the number
/// of folds to its count; below 2, nothing is chosen and `base` is kept.
pub fn choose_settings(
    base: &CategorizeSettings,
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
    fixed: Fixed,
) -> Result<Choice, CategorizeError> {
    let started = Instant::now();
    let selection = &SelectionSettings {
        folds: selection.folds.min(smallest_class(set)),
        ..selection.clone()
    };
    let fixed = match selection.folds < 2 {
        true => Fixed {
            lambda: true,
            pca: true,
        },
        false => fixed,
    };
    let pcas = match fixed.pca {
        true => Vec::new(),
        false => projection_sizes(set, selection.folds),
    };
    if !pcas.is_empty() {
        let selection = SelectionSettings {
            grid: match fixed.lambda {
                true => vec![base.lambda],
                false => selection.grid.clone(),
            },
            ..selection.clone()
        };
        let recipe = select_recipe(base, &selection, set, &pcas)?;
        let chosen = pcas.iter().position(|&k| k == recipe.chosen_pca);
        return Ok(Choice {
            settings: CategorizeSettings {
                lambda: recipe.lambda,
                pca: recipe.chosen_pca,
                ..base.clone()
            },
            selection: chosen.map(|c| recipe.by_pca[c].clone()),
            seconds: recipe.seconds,
            recipe: Some(recipe),
        });
    }
    let base = CategorizeSettings {
        pca: base.pca.filter(|_| fixed.pca),
        ..base.clone()
    };
    if fixed.lambda {
        return Ok(Choice {
            settings: base,
            selection: None,
            recipe: None,
            seconds: 0.0,
        });
    }
    let variant = [(base.method, base.rule)];
    let chosen = select_lambdas(
        &base,
        selection,
        set.descriptors,
        set.labels,
        set.companions,
        set.classes,
        &variant,
    )?
    .remove(0);
    Ok(Choice {
        settings: CategorizeSettings {
            lambda: chosen.lambda,
            ..base
        },
        selection: Some(chosen),
        recipe: None,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The number of samples of the smallest class of `set`.
fn smallest_class(set: &TrainingSet<'_>) -> usize {
    let mut count = vec![0usize; set.classes];
    for &l in set.labels.iter().filter(|&&l| l < set.classes) {
        count[l] += 1;
    }
    count.into_iter().min().unwrap_or(0)
}

/// The sizes of [`DEFAULT_PCA_SIZES`] below the descriptor length and the atoms of a fold,
/// and no projection for a descriptor of at most [`UNPROJECTED_MAX`] values (when a size is
/// left to compare it with).
fn projection_sizes(set: &TrainingSet<'_>, folds: usize) -> Vec<Option<usize>> {
    let dimension = set.descriptors.first().map_or(0, Vec::len);
    let folds = folds.max(1);
    let per_fold = set.descriptors.len() * (folds - 1) / folds;
    let atoms = per_fold * if set.companions.is_some() { 2 } else { 1 };
    let mut sizes: Vec<Option<usize>> = DEFAULT_PCA_SIZES
        .into_iter()
        .filter(|&k| k < dimension && k < atoms)
        .map(Some)
        .collect();
    if !sizes.is_empty() && dimension <= UNPROJECTED_MAX {
        sizes.push(None);
    }
    sizes
}

/// The folds (training part, held-out part; sample indices) of `selection` on `set`, checked,
/// and the selection record every variant starts from.
fn plan_folds(
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
) -> Result<(Folds, LambdaSelection), CategorizeError> {
    let rank = check_selection(selection, set)?;
    let (n, k) = (set.descriptors.len(), selection.folds);
    let folds: Folds = (0..k)
        .map(|f| {
            let fit: Vec<usize> = (0..n).filter(|&i| rank[i] % k != f).collect();
            let held: Vec<usize> = (0..n)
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
    let template = LambdaSelection {
        protocol: format!("{k}-fold stratified cross-validation on the training split"),
        folds: k,
        held_out_per_class: selection.held_out_per_class,
        held_out: folds.iter().map(|(_, h)| h.len()).sum(),
        grid: selection.grid.clone(),
        mean_class_accuracy: Vec::new(),
        no_decision_rate: Vec::new(),
        lambda: selection.grid[0],
    };
    Ok((folds, template))
}

/// Checks `selection` against `set` and returns each sample's rank within its class.
fn check_selection(
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
) -> Result<Vec<usize>, CategorizeError> {
    let (train, labels, classes) = (set.descriptors, set.labels, set.classes);
    if let Some(companions) = set.companions.filter(|c| c.len() != train.len()) {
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
    Ok(rank)
}

/// A fold's atoms: the samples `fit`, then their companions, with their labels.
fn fold_training(set: &TrainingSet<'_>, fit: &[usize]) -> (Vec<Vec<f64>>, Vec<usize>) {
    let mut a: Vec<Vec<f64>> = fit.iter().map(|&i| set.descriptors[i].clone()).collect();
    let mut la: Vec<usize> = fit.iter().map(|&i| set.labels[i]).collect();
    if let Some(c) = set.companions {
        a.extend(fit.iter().map(|&i| c[i].clone()));
        la.extend(fit.iter().map(|&i| set.labels[i]));
    }
    (a, la)
}

/// A fold's held-out samples `held` and their labels.
fn fold_held_out(set: &TrainingSet<'_>, held: &[usize]) -> (Vec<Vec<f64>>, Vec<usize>) {
    let b = held.iter().map(|&i| set.descriptors[i].clone()).collect();
    let lb = held.iter().map(|&i| set.labels[i]).collect();
    (b, lb)
}

/// Every λ of `template.grid` with (method, rule) over the fold models: the held-out
/// predictions of all folds scored together; the best λ (the larger on ties) chosen.
fn score_grid(
    models: &[FoldModel],
    template: &LambdaSelection,
    classes: usize,
    method: Method,
    rule: Rule,
) -> Result<LambdaSelection, CategorizeError> {
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let invalid = |e: crate::eval::EvalError| CategorizeError::InvalidSelection(e.to_string());
    let mut result = template.clone();
    let mut best = f64::NEG_INFINITY;
    for &lambda in &template.grid {
        let mut matrix = ConfusionMatrix::new(classes);
        for (model, b, lb) in models {
            let mut model = model.clone();
            model.settings.lambda = lambda;
            model.settings.method = method;
            model.settings.rule = rule;
            model.settings.validate()?;
            for r in model.classify_all(b, &|| {})? {
                matrix.add(lb[r.sample], r.prediction).map_err(invalid)?;
            }
        }
        let m = matrix.summary(&names).map_err(invalid)?;
        if m.mean_class_accuracy > best || (m.mean_class_accuracy == best && lambda > result.lambda)
        {
            best = m.mean_class_accuracy;
            result.lambda = lambda;
        }
        result.mean_class_accuracy.push(m.mean_class_accuracy);
        result.no_decision_rate.push(m.no_decision_rate);
    }
    Ok(result)
}

/// Checks that `labels` match `train` one to one, lie below `classes` (≥ 2) and that every
/// descriptor has one length.
fn check_training(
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
fn fit_projection(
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
fn mean_direction(train: &[Vec<f64>]) -> Vec<f64> {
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
fn class_blocks(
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
