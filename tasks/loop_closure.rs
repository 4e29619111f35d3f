//! Online loop-closure detection (Latif et al., RSS 2014).
//!
//! Frame i is described by a unit vector b. The dictionary A holds every earlier frame j with
//! `i − j > W` (the temporal window W keeps the frames just seen out). Solve the lasso (6) over
//! `D = [A I]`, normalise `α̂ = α/‖α‖₂`, take the hypothesis `j* = argmax_j |x̂_j|` and a
//! confidence score; accept when the score ≥ τ. Then the frame waits W frames and joins A. The
//! dictionary and the solver's workspaces persist across frames.
//!
//! Confidence measures ([`Score`]), all computed for every frame so they can be compared on one
//! run: the paper's `|x̂_j*|`; the neighbourhood mass `Σ_{|j−j*|≤r} |x̂_j|` (a revisit spreads
//! over consecutive frames); the distinctiveness `1 − s₂/s₁` of that mass against the best
//! mass outside the neighbourhood; and the product of neighbourhood mass and `(1 − ‖e‖₁/‖α‖₁)`.
//! The nearest-neighbour baseline ([`Method::Nn`]) scores by cosine similarity instead.

use crate::datasets::GroundTruth;
use crate::eval::{pr_curve, recall_at_n, Detection, LoopMetrics, PrPoint};
use crate::engine::{
    certificate::correlate, Dictionary, EngineError, Homotopy, Normalization, Problem, Solver,
    Status,
};
use serde::Serialize;
use std::collections::VecDeque;

/// How hypotheses are produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Sparse ℓ1 representation over `[A I]`.
    L1,
    /// Cosine nearest neighbour over the same candidates.
    Nn,
}

/// Confidence measure of an ℓ1 hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Score {
    /// `|x̂_j*|`, the paper's score.
    Coefficient,
    /// `Σ |x̂_j|` over the temporal neighbourhood of j*.
    Neighbourhood,
    /// `1 − s₂/s₁`: neighbourhood mass against the best mass outside it.
    Distinct,
    /// Neighbourhood mass times `1 − ‖e‖₁/‖α‖₁`.
    Explained,
}

/// The values of every confidence measure for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Scores {
    /// `|x̂_j*|`.
    pub coefficient: f64,
    /// Neighbourhood mass.
    pub neighbourhood: f64,
    /// Distinctiveness against the runner-up.
    pub distinct: f64,
    /// Neighbourhood mass times the explained share.
    pub explained: f64,
    /// Cosine similarity of b with the hypothesis frame.
    pub cosine: f64,
}

impl Scores {
    /// The value of one measure.
    pub fn get(&self, score: Score) -> f64 {
        match score {
            Score::Coefficient => self.coefficient,
            Score::Neighbourhood => self.neighbourhood,
            Score::Distinct => self.distinct,
            Score::Explained => self.explained,
        }
    }
}

/// Errors of the loop-closure task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// τ must lie in [0, 1].
    #[error("tau must be in [0, 1], got {0}")]
    InvalidTau(f64),
    /// λ must be finite and > 0.
    #[error("lambda must be finite and > 0, got {0}")]
    InvalidLambda(f64),
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: String,
        /// Why.
        reason: &'static str,
    },
    /// A descriptor had the wrong length.
    #[error("frame {frame}: descriptor has {found} values, the map holds {expected}")]
    DescriptorLength {
        /// Frame index.
        frame: usize,
        /// Length of the map's descriptors.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A descriptor with NaN/∞ or zero norm.
    #[error("frame {frame}: {source}")]
    BadDescriptor {
        /// Frame index.
        frame: usize,
        /// What was wrong.
        source: EngineError,
    },
}

/// Settings of the detector; [`LoopSettings::validate`] checks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopSettings {
    /// Method producing hypotheses.
    pub method: Method,
    /// Lasso weight λ.
    pub lambda: f64,
    /// Acceptance threshold τ ∈ [0, 1] on the chosen score.
    pub tau: f64,
    /// Temporal window W: frame j is a candidate for frame i only when `i − j > W`.
    pub window: usize,
    /// Confidence measure for the ℓ1 method.
    pub score: Score,
    /// Radius r of the temporal neighbourhood used by the neighbourhood scores.
    pub neighbourhood: usize,
    /// Number of ranked candidates kept per frame (for Recall@N).
    pub keep_candidates: usize,
    /// |x̂_j| above which a coefficient is recorded for the sparsity-pattern plot.
    pub pattern_threshold: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            method: Method::L1,
            lambda: 0.05,
            tau: 0.5,
            window: 10,
            score: Score::Neighbourhood,
            neighbourhood: 2,
            keep_candidates: 10,
            pattern_threshold: 0.1,
        }
    }
}

impl LoopSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), LoopError> {
        if !(0.0..=1.0).contains(&self.tau) {
            return Err(LoopError::InvalidTau(self.tau));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(LoopError::InvalidLambda(self.lambda));
        }
        if !(0.0..=1.0).contains(&self.pattern_threshold) {
            return Err(LoopError::InvalidSetting {
                name: "pattern_threshold",
                value: self.pattern_threshold.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        Ok(())
    }
}

/// What the detector says about one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopRecord {
    /// Frame index (0-based, in played order).
    pub frame: usize,
    /// Best earlier frame, if any candidate exists.
    pub hypothesis: Option<usize>,
    /// The chosen confidence of the hypothesis.
    pub score: f64,
    /// Every confidence measure.
    pub scores: Scores,
    /// Whether score ≥ τ.
    pub accepted: bool,
    /// `‖e‖₁ / ‖α‖₁` (1 for the nearest-neighbour method).
    pub innovation_share: f64,
    /// Candidates best first (up to `keep_candidates`).
    pub candidates: Vec<usize>,
    /// `(frame, x̂)` for the coefficients above the pattern threshold.
    pub pattern: Vec<(usize, f64)>,
    /// Columns in the dictionary when this frame was solved.
    pub dictionary_size: usize,
    /// Homotopy steps.
    pub steps: usize,
    /// Solver status (`Solved` for the nearest-neighbour method).
    pub status: Status,
    /// Solve time in seconds (descriptor given; excludes description).
    pub solve_seconds: f64,
}

/// The online detector: dictionary, pending window and solver workspaces.
#[derive(Debug, Clone)]
pub struct LoopDetector {
    settings: LoopSettings,
    dictionary: Dictionary,
    /// Frame index of dictionary column 0.
    first_frame: usize,
    /// Descriptors of the last W frames, not yet candidates.
    pending: VecDeque<Vec<f64>>,
    solver: Homotopy,
    frames: usize,
    similarity: Vec<f64>,
}

impl LoopDetector {
    /// A detector for descriptors of length `dimension`.
    pub fn new(settings: LoopSettings, dimension: usize) -> Result<Self, LoopError> {
        settings.validate()?;
        Ok(LoopDetector {
            settings,
            dictionary: Dictionary::new(dimension, Normalization::Normalize),
            first_frame: 0,
            pending: VecDeque::new(),
            solver: Homotopy::default(),
            frames: 0,
            similarity: Vec::new(),
        })
    }

    /// Its settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The dictionary of candidate frames.
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// Processes the next frame's descriptor and returns its record.
    pub fn process(&mut self, descriptor: &[f64]) -> Result<LoopRecord, LoopError> {
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        let record = match self.settings.method {
            Method::L1 => self.solve_l1(frame, &unit)?,
            Method::Nn => self.nearest_neighbour(frame, &unit),
        };
        self.pending.push_back(unit);
        while self.pending.len() > self.settings.window {
            if let Some(oldest) = self.pending.pop_front() {
                self.dictionary
                    .push(&oldest)
                    .map_err(|source| LoopError::BadDescriptor { frame, source })?;
            }
        }
        self.frames += 1;
        Ok(record)
    }

    fn unit_descriptor(&self, frame: usize, descriptor: &[f64]) -> Result<Vec<f64>, LoopError> {
        let expected = self.dictionary.rows();
        if descriptor.len() != expected {
            return Err(LoopError::DescriptorLength {
                frame,
                expected,
                found: descriptor.len(),
            });
        }
        crate::engine::check_finite("descriptor", descriptor)
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        let norm = descriptor.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return Err(LoopError::BadDescriptor {
                frame,
                source: EngineError::ZeroNormColumn(frame),
            });
        }
        Ok(descriptor.iter().map(|v| v / norm).collect())
    }

    fn cosines(&mut self, b: &[f64]) {
        self.similarity.resize(self.dictionary.cols(), 0.0);
        correlate(&self.dictionary, b, &mut self.similarity);
    }

    fn empty_record(&self, frame: usize) -> LoopRecord {
        LoopRecord {
            frame,
            hypothesis: None,
            score: 0.0,
            scores: Scores::default(),
            accepted: false,
            innovation_share: 1.0,
            candidates: Vec::new(),
            pattern: Vec::new(),
            dictionary_size: self.dictionary.cols(),
            steps: 0,
            status: Status::Solved,
            solve_seconds: 0.0,
        }
    }

    fn nearest_neighbour(&mut self, frame: usize, b: &[f64]) -> LoopRecord {
        let started = std::time::Instant::now();
        let mut record = self.empty_record(frame);
        if self.dictionary.is_empty() {
            return record;
        }
        self.cosines(b);
        let similarity = &self.similarity;
        let ranked = top_by(similarity.len(), self.settings.keep_candidates, |j| {
            similarity[j]
        });
        let best = ranked[0];
        let cosine = self.similarity[best];
        record.hypothesis = Some(self.first_frame + best);
        record.scores.cosine = cosine;
        record.score = cosine.max(0.0);
        record.accepted = record.score >= self.settings.tau;
        record.candidates = ranked.iter().map(|j| self.first_frame + j).collect();
        record.solve_seconds = started.elapsed().as_secs_f64();
        record
    }

    fn solve_l1(&mut self, frame: usize, b: &[f64]) -> Result<LoopRecord, LoopError> {
        let mut record = self.empty_record(frame);
        if self.dictionary.is_empty() {
            return Ok(record);
        }
        let problem = Problem::lasso(&self.dictionary, b, self.settings.lambda)
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        let solution = self
            .solver
            .solve(&problem)
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        let x_hat = solution.x_hat();
        let magnitude: Vec<f64> = x_hat.iter().map(|v| v.abs()).collect();
        let (best, coefficient) =
            magnitude.iter().enumerate().fold(
                (0, 0.0),
                |acc, (j, &v)| if v > acc.1 { (j, v) } else { acc },
            );
        record.innovation_share = solution.innovation_share();
        record.steps = solution.steps;
        record.status = solution.status;
        record.solve_seconds = solution.seconds;
        record.pattern = magnitude
            .iter()
            .enumerate()
            .filter(|(_, v)| **v > self.settings.pattern_threshold)
            .map(|(j, v)| (self.first_frame + j, *v))
            .collect();
        // Rank by |x̂|, then by cosine similarity for the atoms the lasso left at zero.
        self.cosines(b);
        let similarity = &self.similarity;
        let order = top_by(magnitude.len(), self.settings.keep_candidates, |j| {
            (magnitude[j], similarity[j])
        });
        let best = if coefficient > 0.0 { best } else { order[0] };
        record.candidates = order.iter().map(|j| self.first_frame + j).collect();
        record.hypothesis = Some(self.first_frame + best);
        let radius = self.settings.neighbourhood;
        let near = |j: usize| j.abs_diff(best) <= radius;
        let neighbourhood: f64 = magnitude
            .iter()
            .enumerate()
            .filter(|(j, _)| near(*j))
            .map(|(_, v)| v)
            .sum();
        let runner_up = best_window_mass(&magnitude, radius, near);
        let distinct = if neighbourhood > 0.0 {
            1.0 - runner_up / neighbourhood
        } else {
            0.0
        };
        record.scores = Scores {
            coefficient,
            neighbourhood: neighbourhood.min(1.0),
            distinct: distinct.clamp(0.0, 1.0),
            explained: (neighbourhood * (1.0 - record.innovation_share)).clamp(0.0, 1.0),
            cosine: self.similarity[best],
        };
        record.score = record.scores.get(self.settings.score);
        record.accepted = record.score >= self.settings.tau;
        Ok(record)
    }
}

/// Largest mass of a window of radius r whose centre is outside the excluded set.
fn best_window_mass(magnitude: &[f64], radius: usize, excluded: impl Fn(usize) -> bool) -> f64 {
    let mut best = 0.0f64;
    for (centre, &value) in magnitude.iter().enumerate() {
        if value == 0.0 || excluded(centre) {
            continue;
        }
        let lo = centre.saturating_sub(radius);
        let hi = (centre + radius + 1).min(magnitude.len());
        let mass: f64 = (lo..hi)
            .filter(|j| !excluded(*j))
            .map(|j| magnitude[j])
            .sum();
        best = best.max(mass);
    }
    best
}

/// Indices `0..len` of the `k` largest keys, best first (`len > 0`).
fn top_by<K: PartialOrd>(len: usize, k: usize, key: impl Fn(usize) -> K) -> Vec<usize> {
    let mut order: Vec<usize> = (0..len).collect();
    let keep = k.clamp(1, len);
    let cmp = |p: &usize, q: &usize| {
        key(*q)
            .partial_cmp(&key(*p))
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    order.select_nth_unstable_by(keep - 1, cmp);
    order.truncate(keep);
    order.sort_by(cmp);
    order
}

/// Detections of a run scored against ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopEvaluation {
    /// The summary numbers at τ.
    #[serde(flatten)]
    pub metrics: LoopMetrics,
    /// Recall@5 over the ranked candidates.
    pub recall_at_5: f64,
    /// Recall@10 over the ranked candidates.
    pub recall_at_10: f64,
    /// The precision–recall curve.
    #[serde(skip)]
    pub pr: Vec<PrPoint>,
    /// One detection per frame that had a hypothesis.
    #[serde(skip)]
    pub detections: Vec<Detection>,
}

/// Scores `records` against `truth` (already restricted to candidates outside the window)
/// with the records' own scores and acceptance threshold τ.
pub fn evaluate(records: &[LoopRecord], truth: &GroundTruth, tau: f64) -> LoopEvaluation {
    evaluate_with(records, truth, tau, |r| r.score)
}

/// As [`evaluate`], with the score of each record given by `score`.
pub fn evaluate_with(
    records: &[LoopRecord],
    truth: &GroundTruth,
    tau: f64,
    score: impl Fn(&LoopRecord) -> f64,
) -> LoopEvaluation {
    let detections: Vec<Detection> = records
        .iter()
        .filter(|r| r.frame < truth.frames)
        .map(|r| Detection {
            query: r.frame,
            hypothesis: r.hypothesis,
            score: score(r),
            correct: r.hypothesis.is_some_and(|h| truth.is_match(r.frame, h)),
        })
        .collect();
    let positives = truth.frames_with_match();
    let ranked: Vec<Vec<usize>> = records.iter().map(|r| r.candidates.clone()).collect();
    let frames: Vec<usize> = records.iter().map(|r| r.frame).collect();
    let is_match = |q: usize, c: usize| frames[q] < truth.frames && truth.is_match(frames[q], c);
    LoopEvaluation {
        metrics: LoopMetrics::from_detections(records.len(), positives, &detections, tau),
        recall_at_5: recall_at_n(&ranked, is_match, positives, 5),
        recall_at_10: recall_at_n(&ranked, is_match, positives, 10),
        pr: pr_curve(&detections, positives),
        detections,
    }
}
