//! Online keyframe discovery (Latif et al., RSS 2014, §V): keep a frame when the keyframes so
//! far cannot explain it.
//!
//! The first frame is a keyframe. Every later frame b (unit norm) is coded by the lasso (6)
//! over `D = [K I]`, K the keyframes kept so far, and its *innovation share*
//! `‖e‖₁ / ‖α‖₁ ∈ [0, 1]` measured. A share **strictly above** τ makes it a keyframe, appended
//! to K. Boundary behaviour: at τ = 1 only the first frame is kept (the share never exceeds 1);
//! at τ = 0 every frame with any innovation is kept; a frame equal to a keyframe has
//! `x = 1 − λ` on that keyframe and `e = 0`, share 0, and is never kept twice.
//!
//! **Rules** ([`KeyframeRule`]): `innovation` reads the share above; `concentration` reads
//! `1 − max_j |x_j| / ‖α‖₁`, the share of the code that its single best keyframe does not
//! carry, so a frame spread over several keyframes (a mixture of places, or a place none of
//! them shows) is kept, and a frame is dropped only when one keyframe, the one that will stand
//! for it, explains it. λ is per coordinate (`λ = c/√n`, the default), relative to
//! `λ₀ = ‖[K I]ᵀb‖∞` or absolute ([`LambdaRule`]).
//!
//! Coverage ([`place_coverage`], [`ground_truth_coverage`]) measures how much of the route the
//! kept frames still represent.

use crate::datasets::GroundTruth;
use crate::engine::{Dictionary, EngineError, Homotopy, Normalization, Problem, Solver};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// How the selector's λ is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LambdaRule {
    /// `λ = lambda/√n`, n the descriptor length: the scale of one coordinate of a unit
    /// residual, where the innovation enters, so one value holds for any length.
    PerCoordinate,
    /// `λ = lambda · λ₀` with `λ₀ = ‖[K I]ᵀb‖∞` (the best keyframe's cosine, mostly).
    Relative,
    /// `λ = lambda` as given.
    Absolute,
}

/// What a frame's code is read as to decide whether it is new.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum KeyframeRule {
    /// `‖e‖₁ / ‖α‖₁`: the share of the code on the innovation (the paper).
    Innovation,
    /// `1 − max_j |x_j| / ‖α‖₁`: the share not carried by the single best keyframe.
    Concentration,
}

/// Errors of the keyframe task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeyframeError {
    /// τ must lie in [0, 1].
    #[error("innovation-share threshold tau must be in [0, 1], got {0}")]
    InvalidTau(f64),
    /// λ must be finite and > 0 (and below 1 when relative).
    #[error("lambda must be finite and > 0 (below 1 when relative), got {0}")]
    InvalidLambda(f64),
    /// A content stride's lag must lie in `1..=MAX_LAG` (see [`super::content_stride`]).
    #[error("the content stride's lag must be 1 to 100 frames, got {0}")]
    InvalidLag(usize),
    /// A content stride's still share must lie in `[0, 1)`.
    #[error("the content stride's still share must be in [0, 1), got {0}")]
    InvalidStillShare(f64),
    /// A stored content stride's state that does not fit its settings or descriptors.
    #[error("the content stride's stored state is unusable: {0}")]
    InvalidState(String),
    /// A setting of one selector given for the other.
    #[error(
        "{setting} is a setting of the {owner} selector, which this run does not use ({hint})"
    )]
    SelectorConflict {
        /// The setting given (a flag or a keyword).
        setting: String,
        /// The selector it belongs to (`l1` or `content stride`).
        owner: &'static str,
        /// How to use it.
        hint: String,
    },
    /// A map made by one selector continued by the other.
    #[error("the keyframes stored were chosen by the {map} selector; continue them with it, not the {run}")]
    MapSelector {
        /// The selector that made the map.
        map: &'static str,
        /// The selector of this run.
        run: &'static str,
    },
    /// A budget below what the content stride keeps at its longest lag.
    #[error("the content stride keeps {kept:.3} of the frames at its longest lag (100), above the budget {budget}; the l1 selector can keep fewer")]
    BudgetOutOfReach {
        /// The budget asked for.
        budget: f64,
        /// The smallest kept fraction reached.
        kept: f64,
    },
    /// A budget must be a kept fraction in (0, 1].
    #[error("the budget must be a kept fraction in (0, 1], got {0}")]
    InvalidBudget(f64),
    /// A descriptor had the wrong length.
    #[error("frame {frame}: descriptor has {found} values, the keyframes hold {expected}")]
    DescriptorLength {
        /// Frame index.
        frame: usize,
        /// Length of the keyframes' descriptors.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A descriptor of zero norm (a blank or constant image, all-zero features).
    #[error("frame {frame}: the descriptor has zero norm")]
    ZeroNormDescriptor {
        /// Frame index.
        frame: usize,
    },
    /// A descriptor with NaN/∞ the engine rejects (the engine's reason follows in the chain).
    #[error("frame {frame}")]
    BadDescriptor {
        /// Frame index.
        frame: usize,
        /// What was wrong.
        source: EngineError,
    },
}

/// Settings of the selector; [`KeyframeSettings::validate`] checks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyframeSettings {
    /// Lasso weight (> 0), read as [`LambdaRule`] says.
    pub lambda: f64,
    /// Threshold τ ∈ [0, 1] on the rule's share; a share strictly above τ keeps the frame.
    pub tau: f64,
    /// Which share is compared with τ.
    pub rule: KeyframeRule,
    /// Whether `lambda` is per coordinate, a fraction of `λ₀`, or absolute.
    pub lambda_rule: LambdaRule,
}

impl Default for KeyframeSettings {
    /// The concentration rule with λ = 0.905/√n and τ = 0.7. The constants were chosen on the
    /// default synthetic world with GIST (n = 512) as the setting with the fewest kept frames at
    /// place coverage ≥ 0.95 (λ = 0.04 absolute, 17.4 % kept, coverage 0.967;
    /// `examples/keyframe_study.rs`); 0.905 = 0.04·√512 carries that λ to other descriptor
    /// lengths, since the innovation enters where a unit residual's coordinates (≈ ‖r‖₂/√n)
    /// exceed λ (docs/decisions/25-keyframes-scale-free.md). Same frames for GIST; with
    /// thumb:8x6 rtabmap-corridor keeps 0.393 instead of 0.845.
    fn default() -> Self {
        KeyframeSettings {
            lambda: 0.905,
            tau: 0.7,
            rule: KeyframeRule::Concentration,
            lambda_rule: LambdaRule::PerCoordinate,
        }
    }
}

impl KeyframeSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), KeyframeError> {
        if !(0.0..=1.0).contains(&self.tau) {
            return Err(KeyframeError::InvalidTau(self.tau));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0)
            || (self.lambda_rule == LambdaRule::Relative && self.lambda >= 1.0)
        {
            return Err(KeyframeError::InvalidLambda(self.lambda));
        }
        Ok(())
    }
}

/// What the selector says about one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyframeRecord {
    /// Frame index (0-based, in played order).
    pub frame: usize,
    /// `‖e‖₁ / ‖α‖₁` against the keyframes before it (1 for the first frame).
    pub innovation_share: f64,
    /// The share the rule compared with τ (equal to `innovation_share` for `innovation`).
    pub share: f64,
    /// Whether it became a keyframe.
    pub kept: bool,
    /// Keyframes in the dictionary when it was solved.
    pub keyframes_before: usize,
    /// The keyframe (column of the keyframe dictionary, earlier runs' first) that carries the
    /// largest coefficient `|x_j|`; `None` for the first frame or a code without any.
    pub best_keyframe: Option<usize>,
    /// Homotopy steps.
    pub steps: usize,
    /// Solve time in seconds.
    pub seconds: f64,
}

/// The online selector: the keyframe dictionary and the solver workspaces.
#[derive(Debug, Clone)]
pub struct KeyframeSelector {
    settings: KeyframeSettings,
    dictionary: Dictionary,
    solver: Homotopy,
    kept: Vec<usize>,
    frames: usize,
}

impl KeyframeSelector {
    /// A selector for descriptors of length `dimension`.
    pub fn new(settings: KeyframeSettings, dimension: usize) -> Result<Self, KeyframeError> {
        settings.validate()?;
        Ok(KeyframeSelector {
            settings,
            dictionary: Dictionary::new(dimension, Normalization::Normalize),
            solver: Homotopy::default(),
            kept: Vec::new(),
            frames: 0,
        })
    }

    /// A selector that continues with earlier keyframes (unit columns, column-major); frame
    /// indices of the new run start at 0.
    pub fn with_keyframes(
        settings: KeyframeSettings,
        dimension: usize,
        keyframes: &[f64],
    ) -> Result<Self, KeyframeError> {
        let mut selector = Self::new(settings, dimension)?;
        for (k, column) in keyframes.chunks(dimension.max(1)).enumerate() {
            selector
                .dictionary
                .push_restored(column)
                .map_err(|source| KeyframeError::BadDescriptor { frame: k, source })?;
        }
        Ok(selector)
    }

    /// Every keyframe descriptor (earlier runs' included), column-major.
    pub fn keyframe_columns(&self) -> &[f64] {
        self.dictionary.as_slice()
    }

    /// Its settings.
    pub fn settings(&self) -> &KeyframeSettings {
        &self.settings
    }

    /// Frame indices kept so far.
    pub fn keyframes(&self) -> &[usize] {
        &self.kept
    }

    /// Processes the next frame's descriptor.
    pub fn process(&mut self, descriptor: &[f64]) -> Result<KeyframeRecord, KeyframeError> {
        let frame = self.frames;
        let started = Instant::now();
        let bad = |source| KeyframeError::BadDescriptor { frame, source };
        let b = unit(descriptor, self.dictionary.rows(), frame)?;
        let keyframes_before = self.dictionary.cols();
        let (innovation, share, steps, best_keyframe) = if self.dictionary.is_empty() {
            (1.0, 1.0, 0, None)
        } else {
            let lambda = match self.settings.lambda_rule {
                LambdaRule::Absolute => self.settings.lambda,
                LambdaRule::PerCoordinate => self.settings.lambda / (b.len() as f64).sqrt(),
                LambdaRule::Relative => {
                    let a = self.dictionary.as_slice();
                    let top = a
                        .chunks(b.len())
                        .map(|col| col.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>().abs())
                        .chain(b.iter().map(|v| v.abs()))
                        .fold(0.0, f64::max);
                    self.settings.lambda * top
                }
            };
            let problem = Problem::lasso(&self.dictionary, &b, lambda).map_err(bad)?;
            let solution = self.solver.solve(&problem).map_err(bad)?;
            let innovation = solution.innovation_share();
            let share = match self.settings.rule {
                KeyframeRule::Innovation => innovation,
                KeyframeRule::Concentration => {
                    let total = solution.l1_norm();
                    let top = solution.x.iter().map(|v| v.abs()).fold(0.0, f64::max);
                    if total > 0.0 {
                        1.0 - top / total
                    } else {
                        1.0
                    }
                }
            };
            let best = solution
                .x
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .map(|(j, _)| j);
            (innovation, share, solution.steps, best)
        };
        let kept = self.dictionary.is_empty() || share > self.settings.tau;
        if kept {
            self.dictionary.push(&b).map_err(bad)?;
            self.kept.push(frame);
        }
        self.frames += 1;
        Ok(KeyframeRecord {
            frame,
            innovation_share: innovation,
            share,
            kept,
            keyframes_before,
            best_keyframe,
            steps,
            seconds: started.elapsed().as_secs_f64(),
        })
    }
}

/// Frame `frame`'s descriptor scaled to unit norm, or the keyframe error that refuses it.
pub(crate) fn unit(
    descriptor: &[f64],
    expected: usize,
    frame: usize,
) -> Result<Vec<f64>, KeyframeError> {
    super::unit_descriptor(descriptor, expected).map_err(|fault| match fault {
        super::DescriptorFault::Length { expected, found } => KeyframeError::DescriptorLength {
            frame,
            expected,
            found,
        },
        super::DescriptorFault::Invalid(source) => KeyframeError::BadDescriptor { frame, source },
        super::DescriptorFault::ZeroNorm => KeyframeError::ZeroNormDescriptor { frame },
    })
}

/// Runs the selector over every descriptor in order.
pub fn select(
    settings: &KeyframeSettings,
    descriptors: &[Vec<f64>],
) -> Result<Vec<KeyframeRecord>, KeyframeError> {
    let dimension = descriptors.first().map_or(0, Vec::len);
    let mut selector = KeyframeSelector::new(settings.clone(), dimension)?;
    descriptors.iter().map(|d| selector.process(d)).collect()
}

/// What [`select_within_budget`] kept, and at which threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetSelection {
    /// One record per descriptor, at `tau`.
    pub records: Vec<KeyframeRecord>,
    /// The threshold used: the settings' own when it keeps within the budget, else the
    /// smallest one found (by bisection on `[tau, 1]`) that does.
    pub tau: f64,
}

/// Tries of the bisection on τ in [`select_within_budget`].
const BUDGET_ROUNDS: usize = 3;
/// Thresholds tried in parallel in each round.
const BUDGET_PROBES: usize = 8;

/// [`select`] keeping at most `⌊budget·frames⌋` frames (at least the first): when the settings'
/// τ keeps more, τ is raised, so only the frames whose share is highest, the most
/// informative, stay; the smallest τ found that fits, in `BUDGET_ROUNDS` (3) rounds of
/// `BUDGET_PROBES` (8) thresholds each (kept counts fall as τ rises; the first probe that fits
/// bounds the next round).
pub fn select_within_budget(
    settings: &KeyframeSettings,
    descriptors: &[Vec<f64>],
    budget: f64,
) -> Result<BudgetSelection, KeyframeError> {
    if !(budget.is_finite() && budget > 0.0 && budget <= 1.0) {
        return Err(KeyframeError::InvalidBudget(budget));
    }
    let allowed = ((budget * descriptors.len() as f64).floor() as usize).max(1);
    let run = |tau: f64| {
        let s = KeyframeSettings {
            tau,
            ..settings.clone()
        };
        select(&s, descriptors).map(|records| BudgetSelection { records, tau })
    };
    let fits = |b: &BudgetSelection| b.records.iter().filter(|r| r.kept).count() <= allowed;
    let first = run(settings.tau)?;
    if fits(&first) {
        return Ok(first);
    }
    let (mut low, mut high) = (settings.tau, 1.0);
    let mut best = run(high)?;
    for _ in 0..BUDGET_ROUNDS {
        let probes: Vec<f64> = (1..=BUDGET_PROBES)
            .map(|k| low + (high - low) * k as f64 / (BUDGET_PROBES + 1) as f64)
            .collect();
        let tried = probes
            .par_iter()
            .map(|&tau| run(tau))
            .collect::<Result<Vec<_>, _>>()?;
        match tried.into_iter().enumerate().find(|(_, b)| fits(b)) {
            Some((k, found)) => {
                high = probes[k];
                low = if k == 0 { low } else { probes[k - 1] };
                best = found;
            }
            None => low = *probes.last().unwrap_or(&low),
        }
    }
    Ok(best)
}

/// Share of the distinct places (labels in `place`, one per frame) with at least one kept
/// frame; 0 for no frames.
pub fn place_coverage(kept: &[bool], place: &[usize]) -> f64 {
    let places = place.iter().copied().max().map_or(0, |m| m + 1);
    let mut present = vec![false; places];
    let mut covered = vec![false; places];
    for (&p, &k) in place.iter().zip(kept) {
        present[p] = true;
        covered[p] |= k;
    }
    let total = present.iter().filter(|&&p| p).count();
    if total == 0 {
        return 0.0;
    }
    covered.iter().filter(|&&c| c).count() as f64 / total as f64
}

/// Share of frames represented by a kept frame: frame i is covered when it is kept, or a kept
/// frame is one of its ground-truth matches, or it is a ground-truth match of a kept frame
/// (loop ground truth lists only earlier frames, so the relation is read both ways).
pub fn ground_truth_coverage(kept: &[bool], truth: &GroundTruth) -> f64 {
    let n = kept.len();
    if n == 0 {
        return 0.0;
    }
    let mut covered: Vec<bool> = kept.to_vec();
    for i in 0..n.min(truth.frames) {
        for &j in truth.matches(i) {
            if j < n {
                if kept[j] {
                    covered[i] = true;
                }
                if kept[i] {
                    covered[j] = true;
                }
            }
        }
    }
    covered.iter().filter(|&&c| c).count() as f64 / n as f64
}
