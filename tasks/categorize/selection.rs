//! Model selection on the training split alone: λ, the projection size and the recipe by
//! stratified k-fold cross-validation (each fold's model, projection included, fitted on the
//! other folds).

use super::kernel::{Kernel, KernelAxes, TrainingGram};
use super::model::*;
use crate::eval::ConfusionMatrix;
use crate::features::Pca;
use serde::Serialize;
use std::time::Instant;

/// How λ is chosen by [`select_lambda`]: stratified k-fold cross-validation on the training
/// descriptors only.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SelectionSettings {
    /// Number of folds k (≥ 2); the r-th training sample of each class (in input order) is
    /// held out in fold `r mod k`.
    pub folds: usize,
    /// Candidate λ values, tried in this order (read by the settings' [`LambdaRule`]).
    pub grid: Vec<f64>,
    /// Score at most this many held-out samples per class in each fold (`None`, the default:
    /// all, so every training sample is held out and scored exactly once); a cap makes a grid
    /// cheaper at the price of a noisier score. Every fold's dictionary still holds all its
    /// training samples.
    pub held_out_per_class: Option<usize>,
}

impl Default for SelectionSettings {
    /// 5 folds, every training sample scored once, relative λ ∈ {0.04 … 0.2}·λ₀ (Scene-15's
    /// 450 scored images of a cap of 6 per class and fold could not resolve the sizes: decision
    /// 25, ninth and tenth rounds).
    fn default() -> Self {
        SelectionSettings {
            folds: 5,
            grid: vec![0.04, 0.07, 0.1, 0.15, 0.2],
            held_out_per_class: None,
        }
    }
}

/// What [`select_lambda`] measured and chose; written into summaries.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LambdaSelection {
    /// How: `"k-fold stratified cross-validation on the training split"`, then which
    /// held-out samples it scored (every one once, or a cap per class and fold).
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
pub(super) type FoldModel = (Categorizer, Vec<Vec<f64>>, Vec<usize>);

/// One fold's descriptors and labels: its training part, then its held-out part.
pub(super) type FoldData = (Vec<Vec<f64>>, Vec<usize>, Vec<Vec<f64>>, Vec<usize>);

/// The folds of a cross-validation: (training part, held-out part) sample indices.
pub type Folds = Vec<(Vec<usize>, Vec<usize>)>;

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
    select_recipe_with(settings, selection, set, pcas, None)
}

/// [`select_recipe`] with a non-linear kernel's Gram matrix over the set's samples, then
/// their companions, already computed (`None`: computed here).
fn select_recipe_with(
    settings: &CategorizeSettings,
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
    pcas: &[Option<usize>],
    gram: Option<&TrainingGram>,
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
        kernel: Kernel::Linear,
        ..settings.clone()
    };
    if !settings.kernel.is_linear() && pcas.contains(&None) {
        return Err(CategorizeError::InvalidSelection(
            "a non-linear kernel needs a number of coordinates at every size".into(),
        ));
    }
    // A non-linear kernel's Gram matrix over every sample and companion, computed once.
    let gram = match (settings.kernel.is_linear(), gram) {
        (true, _) => None,
        (false, Some(gram)) => Some(KernelGram::of(gram.clone(), set)),
        (false, None) => Some(KernelGram::of(set_gram(&settings.kernel, set)?, set)),
    };
    // Per fold: the descriptors, and their unnormalised coordinates along the largest fit's axes.
    let data: Vec<(FoldData, Option<FoldData>)> = folds
        .iter()
        .map(|(fit, held)| {
            let (a, la) = fold_training(set, fit);
            let (b, lb) = fold_held_out(set, held);
            let projected = match (largest, &gram) {
                (Some(k), Some(gram)) => Some(gram.fold_coordinates(fit, held, k)?),
                (Some(k), None) => Some(fold_coordinates(&a, &b, k, settings.whiten)?),
                (None, _) => None,
            }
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
pub(super) fn fold_coordinates(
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

/// The Gram matrix of `kernel` over a training set's samples, then their companions (the
/// final model's atoms, in its order).
fn set_gram(kernel: &Kernel, set: &TrainingSet<'_>) -> Result<TrainingGram, CategorizeError> {
    let all = [set.descriptors, set.companions.unwrap_or(&[])].concat();
    TrainingGram::new(kernel, &all)
        .map_err(|e| CategorizeError::Projection(format!("training descriptors: {e}")))
}

/// A kernel's Gram matrix over a training set's samples, then their companions.
struct KernelGram {
    gram: TrainingGram,
    samples: usize,
    companions: bool,
}

impl KernelGram {
    fn of(gram: TrainingGram, set: &TrainingSet<'_>) -> Self {
        KernelGram {
            gram,
            samples: set.descriptors.len(),
            companions: set.companions.is_some(),
        }
    }

    /// A fold's atoms' and held-out samples' kernel-PCA coordinates (`k`, unnormalised), the
    /// axes fitted on its atoms (the samples `fit`, then their companions) alone.
    fn fold_coordinates(
        &self,
        fit: &[usize],
        held: &[usize],
        k: usize,
    ) -> Result<[Vec<Vec<f64>>; 2], CategorizeError> {
        let shift = self.samples;
        let atoms: Vec<usize> = match self.companions {
            true => fit
                .iter()
                .copied()
                .chain(fit.iter().map(|i| i + shift))
                .collect(),
            false => fit.to_vec(),
        };
        let (values, width) = (self.gram.values(), self.gram.len());
        let row = |i: usize| -> Vec<f64> { atoms.iter().map(|&j| values[i * width + j]).collect() };
        let sub: Vec<f64> = atoms.iter().flat_map(|&i| row(i)).collect();
        let (axes, own) = KernelAxes::fit(&sub, k)
            .map_err(|e| CategorizeError::Projection(format!("training descriptors: {e}")))?;
        let held = held.iter().map(|&i| axes.coordinates(&row(i))).collect();
        Ok([own, held])
    }
}

/// Projection sizes [`choose_settings`] chooses among (those below the descriptor's length
/// and a fold's atoms), beside no projection for descriptors of at most
/// [`UNPROJECTED_MAX`] values; 512 brackets Scene-15's best sizes (256–384 on the ninth
/// round's second set of held-out images) from above.
pub const DEFAULT_PCA_SIZES: [usize; 4] = [128, 256, 384, 512];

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
    choose_settings_with_gram(base, selection, set, fixed).map(|(choice, _)| choice)
}

/// [`choose_settings`], also handing back the non-linear kernel's Gram matrix its
/// cross-validation computed over the set's samples then their companions (`None` when it
/// computed none), so that the final model on those atoms, in that order, need not compute it
/// again ([`Categorizer::with_gram`]).
pub fn choose_settings_with_gram(
    base: &CategorizeSettings,
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
    fixed: Fixed,
) -> Result<(Choice, Option<TrainingGram>), CategorizeError> {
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
    let mut pcas = match fixed.pca {
        true => Vec::new(),
        false => projection_sizes(set, selection.folds),
    };
    pcas.retain(|k| k.is_some() || base.kernel.is_linear());
    // A kernel needs a number of coordinates: without one to choose or keep, the linear kernel.
    let linear;
    let base = match base.kernel.is_linear() || base.pca.is_some() || !pcas.is_empty() {
        true => base,
        false => {
            linear = CategorizeSettings {
                kernel: Kernel::Linear,
                ..base.clone()
            };
            &linear
        }
    };
    if !pcas.is_empty() {
        return choose_recipe(base, selection, set, &pcas, fixed.lambda, started);
    }
    let base = CategorizeSettings {
        pca: base.pca.filter(|_| fixed.pca),
        ..base.clone()
    };
    if fixed.lambda {
        let choice = Choice {
            settings: base,
            selection: None,
            recipe: None,
            seconds: 0.0,
        };
        return Ok((choice, None));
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
    let choice = Choice {
        settings: CategorizeSettings {
            lambda: chosen.lambda,
            ..base
        },
        selection: Some(chosen),
        recipe: None,
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok((choice, None))
}

/// The projection size among `pcas` and λ (kept when `keep_lambda`) of
/// [`choose_settings_with_gram`], with the non-linear kernel's Gram matrix it computed.
fn choose_recipe(
    base: &CategorizeSettings,
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
    pcas: &[Option<usize>],
    keep_lambda: bool,
    started: Instant,
) -> Result<(Choice, Option<TrainingGram>), CategorizeError> {
    let selection = SelectionSettings {
        grid: match keep_lambda {
            true => vec![base.lambda],
            false => selection.grid.clone(),
        },
        ..selection.clone()
    };
    // Checked first: the Gram matrix is the expensive part.
    check_selection(&selection, set)?;
    let gram = match base.kernel.is_linear() {
        true => None,
        false => Some(set_gram(&base.kernel, set)?),
    };
    let recipe = select_recipe_with(base, &selection, set, pcas, gram.as_ref())?;
    let chosen = pcas.iter().position(|&k| k == recipe.chosen_pca);
    let choice = Choice {
        settings: CategorizeSettings {
            lambda: recipe.lambda,
            pca: recipe.chosen_pca,
            ..base.clone()
        },
        selection: chosen.map(|c| recipe.by_pca[c].clone()),
        seconds: started.elapsed().as_secs_f64(),
        recipe: Some(recipe),
    };
    Ok((choice, gram))
}

/// The number of samples of the smallest class of `set`.
pub(super) fn smallest_class(set: &TrainingSet<'_>) -> usize {
    let mut count = vec![0usize; set.classes];
    for &l in set.labels.iter().filter(|&&l| l < set.classes) {
        count[l] += 1;
    }
    count.into_iter().min().unwrap_or(0)
}

/// The sizes of [`DEFAULT_PCA_SIZES`] below the descriptor length and the atoms of a fold,
/// and no projection for a descriptor of at most [`UNPROJECTED_MAX`] values (when a size is
/// left to compare it with).
pub(super) fn projection_sizes(set: &TrainingSet<'_>, folds: usize) -> Vec<Option<usize>> {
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
pub(super) fn plan_folds(
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
) -> Result<(Folds, LambdaSelection), CategorizeError> {
    let folds = cross_validation_folds(selection, set)?;
    let k = selection.folds;
    let scored = match selection.held_out_per_class {
        None => "every training sample held out and scored once".to_string(),
        Some(cap) => format!("at most {cap} held-out samples per class and fold scored"),
    };
    let template = LambdaSelection {
        protocol: format!("{k}-fold stratified cross-validation on the training split, {scored}"),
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

/// The folds of `selection` on `set`, checked: per fold, the sample indices of its training
/// part and of its scored held-out part. The r-th sample of each class (in input order) is
/// held out in fold `r mod k`; without a cap every sample is scored in exactly one fold.
pub fn cross_validation_folds(
    selection: &SelectionSettings,
    set: &TrainingSet<'_>,
) -> Result<Folds, CategorizeError> {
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
    Ok(folds)
}

/// Checks `selection` against `set` and returns each sample's rank within its class.
pub(super) fn check_selection(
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
pub(super) fn fold_training(set: &TrainingSet<'_>, fit: &[usize]) -> (Vec<Vec<f64>>, Vec<usize>) {
    let mut a: Vec<Vec<f64>> = fit.iter().map(|&i| set.descriptors[i].clone()).collect();
    let mut la: Vec<usize> = fit.iter().map(|&i| set.labels[i]).collect();
    if let Some(c) = set.companions {
        a.extend(fit.iter().map(|&i| c[i].clone()));
        la.extend(fit.iter().map(|&i| set.labels[i]));
    }
    (a, la)
}

/// A fold's held-out samples `held` and their labels.
pub(super) fn fold_held_out(set: &TrainingSet<'_>, held: &[usize]) -> (Vec<Vec<f64>>, Vec<usize>) {
    let b = held.iter().map(|&i| set.descriptors[i].clone()).collect();
    let lb = held.iter().map(|&i| set.labels[i]).collect();
    (b, lb)
}

/// Every λ of `template.grid` with (method, rule) over the fold models, read off one homotopy
/// path per held-out sample ([`Categorizer::classify_all_grid`]): the held-out predictions of
/// all folds scored together; the best λ (the larger on ties) chosen.
pub(super) fn score_grid(
    models: &[FoldModel],
    template: &LambdaSelection,
    classes: usize,
    method: Method,
    rule: Rule,
) -> Result<LambdaSelection, CategorizeError> {
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let invalid = |e: crate::eval::EvalError| CategorizeError::InvalidSelection(e.to_string());
    let grid = &template.grid;
    let mut matrices = vec![ConfusionMatrix::new(classes); grid.len()];
    for (model, b, lb) in models {
        let mut model = model.clone();
        model.settings.method = method;
        model.settings.rule = rule;
        for &lambda in grid {
            model.settings.lambda = lambda;
            model.settings.validate()?;
        }
        // One homotopy path per held-out sample answers every λ of the grid.
        for records in model.classify_all_grid(b, grid)? {
            for (matrix, r) in matrices.iter_mut().zip(records) {
                matrix.add(lb[r.sample], r.prediction).map_err(invalid)?;
            }
        }
    }
    let mut result = template.clone();
    let mut best = f64::NEG_INFINITY;
    for (matrix, &lambda) in matrices.iter().zip(grid) {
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
