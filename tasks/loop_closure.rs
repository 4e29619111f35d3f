//! Online loop-closure detection (Latif et al., RSS 2014) with a sequence-aware confidence.
//!
//! Frame i is described by a unit vector b. The dictionary A holds every earlier frame j with
//! `i − j > W` (the temporal window W keeps the frames just seen out; under adaptive exclusion
//! also the older frames still connected to the present). λ is a fraction of `λ₀ = ‖Dᵀb‖∞` by
//! default, so sparsity does not depend on the descriptor's length. Solve the lasso (6) over
//! `D = [A I]` and normalise `α̂ = α/‖α‖₂`. Each frame leaves *evidence* `v_i(j)` for every
//! candidate j: for the ℓ1 method `v_i(j) = |x̂_j|·(1 − ‖e‖₁/‖α‖₁)` — the coefficient, discounted
//! by the share of b that nothing in the map explains; for the nearest-neighbour baseline
//! `v_i(j) = max(0, bᵀa_j)`. Confidence measures ([`Score`]):
//!
//! * `coefficient`: the paper's `max_j |x̂_j|` (cosine for the baseline);
//! * `explained`: `max_j v_i(j)`;
//! * `sequence` (default): a revisit is a run of frames, so the evidence of the last K frames
//!   is summed along the line through (i, j) of the best searched slope v (1 by default, or
//!   1/S … S), forwards or backwards, allowing one frame of slack:
//!   `S(i, j) = (1/K) Σ_{k<K} max_{|d|≤1} v_{i−k}(j ∓ round(v k) + d)` (with [`Slack::Place`]
//!   the mean over `|d| ≤ 1` instead of the maximum: place-level evidence; with
//!   [`Slack::PlaceRank`], the default, that mean ranks the hypotheses and the maximum
//!   decides). With a second, longer length L ([`LoopSettings::long_sequence`], default 10)
//!   each column takes the better of its K- and L-frame means: a revisit that has run longer
//!   than K frames is ranked on all of its line, one that has just begun is not diluted.
//!
//! The hypothesis is the candidate with the best score. It is accepted when the score ≥ τ·ē
//! ([`Decision::Explained`]; the default, [`Decision::Concentrated`], also asks that the
//! hypothesis's place hold at least [`LoopSettings::place_share`] of the evidence of its line's
//! frames), ē the mean explained share `1 − ‖e‖₁/‖α‖₁` of the
//! frames the score reads: the discount ranks hypotheses but is taken out of the test, so τ
//! bounds the normalised coefficients along the line (for K = 1 the paper's `|x̂_j| ≥ τ`) and
//! keeps its meaning on descriptors whose maps explain less. With two lengths the test passes
//! when it passes over either (each with its own ē), the line read with the `max` slack under
//! [`Slack::PlaceRank`]. [`Decision::Score`] tests
//! score ≥ τ. [`Decision::Margin`] (`match`'s default, [`MATCH_DECISION`]) tests
//! `1 − (S₂ − μ)/(S − μ) ≥ τ`, S₂ the best score of any column outside the hypothesis's
//! neighbourhood and μ the mean over every column: a place that stands out rather than a
//! scale, for a query traversal against a reference one. [`Hypotheses::All`] (`match`'s
//! default) lets every column be a hypothesis, not only those the frame gives evidence to.
//! Measured on rtabmap-corridor (HOG 64×48, W = 10, λ = 0.005 absolute) this lifts recall at
//! 100 % precision from 0.25 (`coefficient`) to 0.73; see the README for the defaults. The dictionary, the solver
//! workspaces and the evidence history persist across frames.

pub use crate::datasets::map::MapState;
use crate::datasets::GroundTruth;
use crate::engine::{
    Dictionary, EngineError, Formulation, Homotopy, MapAccess, Normalization, Prefix, Status,
};
use crate::eval::{pr_curve, precision_recall_at, recall_at_n, Detection, LoopMetrics, PrPoint};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;

pub use super::Method;

/// The sequence length K that `match` (a query traversal against a reference traversal) uses
/// unless told otherwise: chosen on the first third of Nordland's winter queries (Recall@1 rose
/// with K up to 20, the largest tried) and confirmed on the other two thirds
/// (`examples/loop_match.rs`). Loop closure within one run keeps [`LoopSettings::sequence`].
pub const MATCH_SEQUENCE: usize = 20;

/// The decision `match` uses unless told otherwise: [`Decision::Margin`], chosen on the first
/// third of Nordland's winter queries (`examples/loop_match_decide.rs`), where the `loops`
/// rule at its τ accepted 82 of 1,192 queries (recall 0.07).
pub const MATCH_DECISION: Decision = Decision::Margin;

/// The τ of [`MATCH_DECISION`] for the ℓ1 method: the middle of the τ range (0.05 … 0.80) where
/// the target was met on the choose third, rounded up to the 0.05 grid (precision first).
pub const MATCH_TAU: f64 = 0.45;

/// The τ of [`MATCH_DECISION`] for the nearest-neighbour baseline, chosen the same way (met at
/// 0.05 … 0.45): a dense cosine score stands out less from its background than sparse evidence.
pub const MATCH_TAU_NN: f64 = 0.25;

/// The slack `match` uses unless told otherwise: [`Slack::Max`], the slack its K and decision
/// were chosen with (`loops` ranks by place-level evidence, [`Slack::PlaceRank`]).
pub const MATCH_SLACK: Slack = Slack::Max;

/// Which columns `match` lets be hypotheses unless told otherwise: all of them. On the choose
/// third this lifted ℓ1's Recall@1 at K = 20 from 0.764 to 0.883: a winter frame's own solve
/// often leaves out the summer frame its sequence line runs through.
pub const MATCH_HYPOTHESES: Hypotheses = Hypotheses::All;

/// The neighbourhood of [`Decision::Margin`] in columns: half of [`MATCH_SEQUENCE`] (2, 5, 10
/// and 20 met the target at the same τ on the choose third).
pub const MATCH_MARGIN_RADIUS: usize = 10;

/// Confidence measure of a hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Score {
    /// `max_j |x̂_j|`, the paper's score (cosine similarity for the baseline).
    Coefficient,
    /// `max_j |x̂_j|·(1 − innovation share)`.
    Explained,
    /// Evidence summed along the diagonal over the last K frames.
    Sequence,
}

/// How the lasso weight is set for each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LambdaRule {
    /// `λ = lambda · λ₀` with `λ₀ = ‖Dᵀb‖∞`, the smallest λ with α = 0: the same sparsity
    /// whatever the descriptor's length.
    Relative,
    /// `λ = lambda` as given.
    Absolute,
}

/// How the sequence score reads the ±1 column of slack around each point of its line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Slack {
    /// The largest evidence of the three columns: the frame's best match near the line.
    Max,
    /// A third of their sum: place-level evidence, as categorization sums a class.
    Place,
    /// Ranks hypotheses by place-level evidence (as `place`) and decides as `max` does: the
    /// hypothesis is accepted when its line's `max` score passes the test (the record's
    /// `threshold` is scaled by the ratio of the two scores); `loops`' default.
    PlaceRank,
}

/// When a hypothesis is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// `score ≥ τ`.
    Score,
    /// `score ≥ τ·ē`, ē the mean explained share `1 − ‖e‖₁/‖α‖₁` of the frames the score
    /// reads (the last K for `sequence`, the frame itself for `explained`, 1 for `coefficient`
    /// and for the baseline): the score's discount taken out of the test, so τ bounds the
    /// normalised coefficients along the line (for K = 1 the paper's `|x̂_j| ≥ τ`) while the
    /// ranking keeps the discount.
    Explained,
    /// `1 − (S₂ − μ)/(S − μ) ≥ τ`, S₂ the best score of any column more than the margin
    /// radius (`margin_radius`) columns from the hypothesis and μ the mean score of every
    /// column (both over every column, not only those the frame gives evidence to): the best
    /// place must stand out from everything outside its neighbourhood, a ratio that needs no
    /// scale (SeqSLAM's uniqueness; `match`'s default).
    Margin,
    /// `explained`'s test, and the hypothesis's place must hold at least `place_share` of the
    /// evidence that the frames of its line give the whole map (the line, length and slope
    /// that pass the test; ±1 column around each point): a revisit concentrates the sparse
    /// coefficients on one place, a look-alike spreads them. ℓ1 only (the baseline's cosines
    /// are dense, so it keeps `explained`'s test). `loops`' default, chosen with its share
    /// of 0.3 on 15 synthetic worlds.
    Concentrated,
}

/// The place share [`Decision::Concentrated`] requires unless told otherwise: with τ = 0.60 it
/// met the operating point on 13 of the 15 synthetic worlds it was chosen on (seeds 1–4 and
/// 2014 at densities 1, 2, 4; `explained` alone: 8), the grid 0.20 … 0.34 in steps of 0.02.
pub const PLACE_SHARE: f64 = 0.3;

/// Which columns may be a frame's hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Hypotheses {
    /// Only columns the frame itself gives evidence to (`loops`' default).
    Supported,
    /// Every column: the sequence line alone decides (`match`'s default).
    All,
}

/// Which recent frames are kept out of the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Exclusion {
    /// Exactly the last W frames.
    Fixed,
    /// The last W frames and every older frame still connected to the present (see
    /// [`LoopSettings::connect`]), up to [`LoopSettings::max_window`] frames.
    Adaptive,
}

/// The values of every confidence measure for one frame, each at its own best candidate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Scores {
    /// `max_j |x̂_j|` (cosine for the baseline).
    pub coefficient: f64,
    /// `max_j v_i(j)`.
    pub explained: f64,
    /// `max_j S(i, j)`.
    pub sequence: f64,
    /// Cosine similarity of b with the chosen hypothesis.
    pub cosine: f64,
}

impl Scores {
    /// The value of one measure.
    pub fn get(&self, score: Score) -> f64 {
        match score {
            Score::Coefficient => self.coefficient,
            Score::Explained => self.explained,
            Score::Sequence => self.sequence,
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

impl LoopError {
    /// The frame the error is about, if it is about one.
    pub fn frame(&self) -> Option<usize> {
        match self {
            LoopError::DescriptorLength { frame, .. }
            | LoopError::ZeroNormDescriptor { frame }
            | LoopError::BadDescriptor { frame, .. } => Some(*frame),
            _ => None,
        }
    }
}

/// Settings of the detector; [`LoopSettings::validate`] checks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopSettings {
    /// Method producing hypotheses.
    pub method: Method,
    /// Lasso weight: relative to `λ₀ = ‖Dᵀb‖∞` or absolute, as `lambda_rule` says.
    pub lambda: f64,
    /// How `lambda` is read.
    pub lambda_rule: LambdaRule,
    /// Acceptance threshold τ ∈ [0, 1] on the chosen score (scaled as `decision` says).
    pub tau: f64,
    /// How τ decides.
    pub decision: Decision,
    /// Temporal window W: frame j is a candidate for frame i only when `i − j > W` (a lower
    /// bound when `exclusion` is adaptive).
    pub window: usize,
    /// Fixed or adaptive exclusion of the recent past.
    pub exclusion: Exclusion,
    /// Adaptive exclusion: an old frame p stays out while its normalised similarity to the
    /// present, `(cos(b, p) − μ)/(cos(b, b₋₁) − μ)` with μ the mean cosine of b over the map
    /// and b₋₁ the previous frame, is at least this.
    pub connect: f64,
    /// Adaptive exclusion: at most this many recent frames are kept out.
    pub max_window: usize,
    /// Confidence measure.
    pub score: Score,
    /// Frames K summed by the sequence score (K = 1: single image).
    pub sequence: usize,
    /// A second, longer sequence length L: each column's score is the better of its K-frame
    /// and L-frame scores (each a mean per frame), and the hypothesis is accepted when the test
    /// passes over either length; off when L ≤ K or K = 1 (single image stays single).
    pub long_sequence: usize,
    /// Largest slope (frames of the map per frame played) searched by the sequence score;
    /// slopes run geometrically from `1/max_slope` to `max_slope` (1 alone when 1).
    pub max_slope: f64,
    /// Sequence score: also search diagonals run backwards (a route driven in reverse).
    pub backward: bool,
    /// Sequence score: the best of the ±1 columns around the line, or their mean.
    pub slack: Slack,
    /// Number of ranked candidates kept per frame (for Recall@N).
    pub keep_candidates: usize,
    /// |x̂_j| above which a coefficient is recorded for the sparsity-pattern plot.
    pub pattern_threshold: f64,
    /// [`Decision::Margin`]: columns within this distance of the hypothesis are its own place.
    pub margin_radius: usize,
    /// Which columns may be the hypothesis.
    pub hypotheses: Hypotheses,
    /// [`Decision::Concentrated`]: the share in [0, 1] of its line's evidence the hypothesis's
    /// place must hold.
    pub place_share: f64,
    /// Whitening against the map's running mean: the mean of the map's columns is subtracted
    /// from every column and from the query, each renormalised, before the solve and the
    /// cosines (the exclusion still reads the raw cosines); a map of one column gives no
    /// candidate. Each frame builds its centred map, so the batch calls then go frame by frame.
    pub whiten: bool,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            method: Method::L1,
            lambda: 0.02,
            lambda_rule: LambdaRule::Relative,
            tau: 0.6,
            decision: Decision::Concentrated,
            window: 10,
            exclusion: Exclusion::Adaptive,
            connect: 0.5,
            max_window: 300,
            score: Score::Sequence,
            sequence: 5,
            long_sequence: 10,
            max_slope: 1.0,
            backward: true,
            slack: Slack::PlaceRank,
            keep_candidates: 10,
            pattern_threshold: 0.1,
            margin_radius: MATCH_MARGIN_RADIUS,
            hypotheses: Hypotheses::Supported,
            place_share: PLACE_SHARE,
            whiten: false,
        }
    }
}

impl LoopSettings {
    /// The sequence lengths the score searches, shortest first: K, and L when it is on.
    pub fn lengths(&self) -> Vec<usize> {
        if self.sequence > 1 && self.long_sequence > self.sequence {
            vec![self.sequence, self.long_sequence]
        } else {
            vec![self.sequence]
        }
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), LoopError> {
        if !(0.0..=1.0).contains(&self.tau) {
            return Err(LoopError::InvalidTau(self.tau));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(LoopError::InvalidLambda(self.lambda));
        }
        if self.sequence == 0 {
            return Err(LoopError::InvalidSetting {
                name: "sequence",
                value: "0".into(),
                reason: "the sequence score needs at least one frame",
            });
        }
        if !(self.max_slope.is_finite() && (1.0..=8.0).contains(&self.max_slope)) {
            return Err(LoopError::InvalidSetting {
                name: "max_slope",
                value: self.max_slope.to_string(),
                reason: "must be in [1, 8]",
            });
        }
        if !(self.connect.is_finite() && self.connect > 0.0) {
            return Err(LoopError::InvalidSetting {
                name: "connect",
                value: self.connect.to_string(),
                reason: "must be finite and > 0",
            });
        }
        if self.max_window < self.window {
            return Err(LoopError::InvalidSetting {
                name: "max_window",
                value: self.max_window.to_string(),
                reason: "must be at least the window W",
            });
        }
        if self.lambda_rule == LambdaRule::Relative && self.lambda >= 1.0 {
            return Err(LoopError::InvalidSetting {
                name: "lambda",
                value: self.lambda.to_string(),
                reason: "a relative lambda must be below 1 (at λ₀ every coefficient is 0)",
            });
        }
        if !(0.0..=1.0).contains(&self.place_share) {
            return Err(LoopError::InvalidSetting {
                name: "place_share",
                value: self.place_share.to_string(),
                reason: "must be in [0, 1]",
            });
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
    /// Whether score ≥ threshold (and score > 0).
    pub accepted: bool,
    /// What the score was compared with: τ, or τ·ē under [`Decision::Explained`].
    pub threshold: f64,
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

/// Vectors a frame's answer fills, reused from frame to frame by the online detector.
#[derive(Default)]
struct Buffers {
    similarity: Vec<f64>,
    evidence: Vec<f64>,
    coefficients: Vec<f64>,
}

/// Frames solved by one solver in a row: the solver's working-set hints carry over from frame
/// to frame within a chunk and are forgotten at every frame number that is a multiple of it,
/// so frames solved chunk by chunk in parallel ([`LoopDetector::process_batch`],
/// [`LoopDetector::locate_batch`]) answer exactly as frames solved one by one. Small enough
/// that a few hundred query frames still keep every core busy (with 256, 300 frames ran as one
/// chunk of 256 and one of 44).
pub const BATCH_CHUNK: usize = 64;
/// Chunks per thread in one block of the batch calls: the threads take chunks as they finish,
/// so a slow chunk does not hold the others, while a block's answers (a few map-sized vectors
/// per frame) stay bounded in memory.
const CHUNKS_PER_THREAD: usize = 4;
/// Memory the answers waiting in the batch calls may hold before blocks get shorter (a block
/// never changes an answer, only how many frames are solved at once).
const BATCH_BYTES: usize = 256 << 20;

/// Norm below which a whitened vector counts as vanished (the frame is answered unwhitened).
const CENTRED_FLOOR: f64 = 1e-9;

/// One frame's answer before the sequence score: its record so far, its cosines with the
/// dictionary, its evidence and its normalised coefficients.
struct FrameAnswer {
    record: LoopRecord,
    similarity: Vec<f64>,
    evidence: Vec<f64>,
    coefficients: Vec<f64>,
}

/// The online detector: dictionary, pending window and solver workspaces.
#[derive(Debug, Clone)]
pub struct LoopDetector {
    settings: LoopSettings,
    dictionary: Dictionary,
    /// Sum of the dictionary's columns: the mean cosine of a frame with the map in O(n).
    column_sum: Vec<f64>,
    /// Frame index of dictionary column 0.
    first_frame: usize,
    /// Descriptors of the last W frames, not yet candidates.
    pending: VecDeque<Vec<f64>>,
    solver: Homotopy,
    frames: usize,
    similarity: Vec<f64>,
    /// Signed normalised coefficients `x̂` of the last ℓ1 solve (empty for the baseline).
    coefficients: Vec<f64>,
    /// Evidence `v_i(·)` of the last K frames, newest last, indexed by column.
    history: VecDeque<Vec<f64>>,
    /// Explained share of the frames of `history` (1 for the baseline), newest last.
    explained: VecDeque<f64>,
    /// The rows of `history` dilated by the slack (computed once per frame), newest last.
    dilated: VecDeque<Vec<f64>>,
    /// The slopes the sequence score searches (fixed by the settings).
    slopes: Vec<f64>,
    /// The sequence lengths it searches, shortest first ([`LoopSettings::lengths`]).
    lengths: Vec<usize>,
    /// Per-frame workspaces of the sequence score, kept across frames.
    scratch: Scratch,
}

/// Vectors the sequence score and the hypothesis choice refill every frame.
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// Sums along the line of one slope.
    totals: Vec<f64>,
    /// The best sequence score of every column over the slopes.
    scores: Vec<f64>,
    /// Column indices for the ranking.
    order: Vec<usize>,
    /// The ranking key `(score, cosine)` of every column.
    keys: Vec<(f64, f64)>,
}

impl LoopDetector {
    /// A detector for descriptors of length `dimension`.
    pub fn new(settings: LoopSettings, dimension: usize) -> Result<Self, LoopError> {
        settings.validate()?;
        Ok(LoopDetector {
            // Descriptors enter already unit-norm (`unit_descriptor`) and are stored bit for bit,
            // so a detector restored from its map holds exactly the same columns.
            dictionary: Dictionary::new(dimension, Normalization::Require),
            column_sum: vec![0.0; dimension],
            first_frame: 0,
            pending: VecDeque::new(),
            solver: Homotopy::default(),
            frames: 0,
            similarity: Vec::new(),
            coefficients: Vec::new(),
            history: VecDeque::new(),
            explained: VecDeque::new(),
            dilated: VecDeque::new(),
            slopes: slopes(settings.max_slope, settings.backward),
            lengths: settings.lengths(),
            scratch: Scratch::default(),
            settings,
        })
    }

    /// The map as plain data: every candidate column, the frames still inside the window, the
    /// sequence score's evidence history and the frame count, enough to continue after a
    /// restart exactly as if there had been none ([`LoopDetector::from_state`]).
    pub fn state(&self) -> MapState {
        self.state_from(0)
    }

    /// [`LoopDetector::state`] with only the dictionary columns from `column` on: what changed
    /// since a save that held `column` columns (for append-only saves).
    pub fn state_from(&self, column: usize) -> MapState {
        let n = self.dictionary.rows();
        let start = (column * n).min(self.dictionary.as_slice().len());
        MapState {
            dimension: n,
            frames: self.frames,
            first_frame: self.first_frame,
            columns: self.dictionary.as_slice()[start..].to_vec(),
            pending: self.pending.iter().cloned().collect(),
            history: self.history.iter().cloned().collect(),
            explained: self.explained.iter().copied().collect(),
        }
    }

    /// A detector that continues from `state`, with its evidence history (the last K entries
    /// of it when K changed), so a split run answers as an uninterrupted one.
    pub fn from_state(settings: LoopSettings, state: MapState) -> Result<Self, LoopError> {
        let mut detector = LoopDetector::new(settings, state.dimension)?;
        let n = state.dimension.max(1);
        for (k, column) in state.columns.chunks(n).enumerate() {
            let norm = column.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() <= 1e-12 || norm == 0.0 || !norm.is_finite() {
                detector.push_column(k, column)?;
            } else {
                // A map written elsewhere with columns not quite unit: normalise them once.
                let unit: Vec<f64> = column.iter().map(|v| v / norm).collect();
                detector.push_column(k, &unit)?;
            }
        }
        for (k, descriptor) in state.pending.into_iter().enumerate() {
            if descriptor.len() != state.dimension {
                return Err(LoopError::DescriptorLength {
                    frame: k,
                    expected: state.dimension,
                    found: descriptor.len(),
                });
            }
            detector.pending.push_back(descriptor);
        }
        let columns = detector.dictionary.cols();
        let keep = state.history.len().min(detector.depth());
        for (k, evidence) in state.history.into_iter().rev().take(keep).rev().enumerate() {
            if evidence.len() > columns {
                return Err(LoopError::InvalidSetting {
                    name: "history",
                    value: format!("entry {k} of {} values", evidence.len()),
                    reason: "longer than the dictionary",
                });
            }
            let mut dilated = Vec::new();
            dilate(&evidence, detector.settings.slack, &mut dilated);
            detector.dilated.push_back(dilated);
            detector.history.push_back(evidence);
        }
        // A map older than format version 3 has no explained shares: its frames count as fully
        // explained (the stricter threshold) until they leave the history.
        let shares = state.explained.len();
        for k in 0..keep {
            let from_end = keep - k;
            let share = if from_end <= shares {
                state.explained[shares - from_end]
            } else {
                1.0
            };
            detector.explained.push_back(share);
        }
        detector.first_frame = state.first_frame;
        detector.frames = state.frames;
        Ok(detector)
    }

    /// Its settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// Frames of evidence the sequence score reads: its longest length.
    fn depth(&self) -> usize {
        self.lengths
            .last()
            .copied()
            .unwrap_or(self.settings.sequence)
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
        let record = self.query(frame, &unit)?;
        self.admit(frame, unit)?;
        self.frames += 1;
        Ok(record)
    }

    /// Processes many frames in order, solving them in parallel: exactly the records (and the
    /// detector afterwards) that [`LoopDetector::process`] called on each in turn gives. Which
    /// columns a frame sees depends only on the descriptors (the exclusion reads cosines), so
    /// the map each frame is solved against is settled first; each frame is then solved on
    /// that prefix of the map, and the sequence scores follow in order. `done(k)` is told
    /// after each block of k frames. On a bad descriptor the frames before it are processed.
    pub fn process_batch(
        &mut self,
        descriptors: &[Vec<f64>],
        done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.pipeline(descriptors, true, done)
    }

    /// Frames in one block of the batch calls: [`CHUNKS_PER_THREAD`] chunks per thread, fewer
    /// (down to one per thread) when the answers of two blocks, three map-sized vectors per
    /// frame, would pass [`BATCH_BYTES`].
    fn batch_block(&self) -> usize {
        let threads = rayon::current_num_threads().max(1);
        let per_frame = 2 * 3 * std::mem::size_of::<f64>() * self.dictionary.cols().max(1);
        (BATCH_BYTES / per_frame).clamp(
            BATCH_CHUNK * threads,
            BATCH_CHUNK * CHUNKS_PER_THREAD * threads,
        )
    }

    /// The batch calls, block by block: settle each frame's map (`grow`: the frames enter the
    /// map as [`LoopDetector::process`] would put them; else the map stays as it is), then
    /// solve the block in parallel while the block before it is scored.
    fn pipeline(
        &mut self,
        descriptors: &[Vec<f64>],
        grow: bool,
        mut done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        if self.settings.whiten {
            // Each frame's centred map is built by `query`: whitened frames go one by one.
            let mut records = Vec::with_capacity(descriptors.len());
            for descriptor in descriptors {
                records.push(match grow {
                    true => self.process(descriptor)?,
                    false => self.locate(descriptor)?,
                });
                done(1);
            }
            return Ok(records);
        }
        let mut records = Vec::with_capacity(descriptors.len());
        let mut unscored = Vec::new();
        let mut fault = None;
        let mut rest = descriptors;
        while !rest.is_empty() {
            let (frames, after) = rest.split_at(self.batch_block().min(rest.len()));
            rest = after;
            let first = self.frames + unscored.len();
            let mut units = Vec::with_capacity(frames.len());
            for (i, descriptor) in frames.iter().enumerate() {
                match self.unit_descriptor(first + i, descriptor) {
                    Ok(unit) => units.push(unit),
                    Err(error) => {
                        fault = Some(error);
                        break;
                    }
                }
            }
            let mut sizes = Vec::with_capacity(units.len());
            for (i, unit) in units.iter().enumerate() {
                sizes.push(self.dictionary.cols());
                if grow {
                    self.admit(first + i, unit.clone())?;
                }
            }
            // Solving reads only the map, the settings and the solvers; scoring never reads
            // the map, so the map is lent to the solves for the time of the block.
            let dictionary = std::mem::take(&mut self.dictionary);
            let settings = self.settings.clone();
            let solving = Solving {
                settings: &settings,
                first_frame: self.first_frame,
            };
            let solvers = self.block_solvers(first, units.len());
            let previous = std::mem::take(&mut unscored);
            let told = previous.len();
            let ((answers, solver), scored) = rayon::join(
                || solving.solve_block(&dictionary, solvers, first, &units, &sizes),
                || self.score_all(previous),
            );
            self.dictionary = dictionary;
            if let Some(solver) = solver {
                self.solver = solver;
            }
            records.extend(scored?);
            if told > 0 {
                done(told);
            }
            unscored = answers;
            if fault.is_some() {
                break;
            }
        }
        let told = unscored.len();
        records.extend(self.score_all(unscored)?);
        if told > 0 {
            done(told);
        }
        match fault {
            Some(error) => Err(error),
            None => Ok(records),
        }
    }

    /// One solver per chunk of the `count` frames from `first` (chunks break at multiples of
    /// [`BATCH_CHUNK`]): the first is the detector's own (the hints of the frame before), the
    /// others new.
    fn block_solvers(&mut self, first: usize, count: usize) -> Vec<Homotopy> {
        if count == 0 {
            return Vec::new();
        }
        let chunks = (first + count).div_ceil(BATCH_CHUNK) - first / BATCH_CHUNK;
        let settings = self.solver.settings.clone();
        let mut solvers = Vec::with_capacity(chunks);
        solvers.push(std::mem::take(&mut self.solver));
        while solvers.len() < chunks {
            solvers.push(Homotopy::new(settings.clone()));
        }
        solvers
    }

    /// Scores answers in order ([`LoopDetector::score`]), counting the frames.
    fn score_all(
        &mut self,
        answers: Vec<Result<FrameAnswer, LoopError>>,
    ) -> Result<Vec<LoopRecord>, LoopError> {
        let mut records = Vec::with_capacity(answers.len());
        for answer in answers {
            records.push(self.score(answer?));
            self.frames += 1;
        }
        Ok(records)
    }

    /// Puts a frame just processed into the pending window and moves the frames that left it
    /// (and are no longer connected to the present) into the dictionary.
    fn admit(&mut self, frame: usize, unit: Vec<f64>) -> Result<(), LoopError> {
        let previous = self.pending.back().map(|p| dot(p, &unit));
        let background = self.mean_cosine(&unit);
        self.pending.push_back(unit);
        while self.pending.len() > self.settings.window {
            if self.still_connected(previous, background) {
                break;
            }
            if let Some(oldest) = self.pending.pop_front() {
                self.push_column(frame, &oldest)?;
            }
        }
        Ok(())
    }

    /// Appends a unit column to the dictionary and to the column sum.
    fn push_column(&mut self, frame: usize, column: &[f64]) -> Result<(), LoopError> {
        self.dictionary
            .push(column)
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        for (sum, v) in self.column_sum.iter_mut().zip(column) {
            *sum += v;
        }
        Ok(())
    }

    /// The mean cosine `(1/m) Σⱼ aⱼᵀb` of a unit descriptor with the map (`None` while empty).
    fn mean_cosine(&self, b: &[f64]) -> Option<f64> {
        let m = self.dictionary.cols();
        (m > 0).then(|| dot(&self.column_sum, b) / m as f64)
    }

    /// Adaptive exclusion: whether the oldest pending frame is still connected to the newest
    /// (normalised similarity ≥ `connect`), given the newest frame's cosine with the one before
    /// it and its mean cosine over the map.
    fn still_connected(&self, previous: Option<f64>, background: Option<f64>) -> bool {
        if self.settings.exclusion == Exclusion::Fixed
            || self.pending.len() > self.settings.max_window
        {
            return false;
        }
        let (Some(previous), Some(background), Some(oldest), Some(newest)) = (
            previous,
            background,
            self.pending.front(),
            self.pending.back(),
        ) else {
            return false;
        };
        let scale = previous - background;
        scale > 0.0 && (dot(oldest, newest) - background) >= self.settings.connect * scale
    }

    /// Evidence `v_i(j)` the last processed frame left for each dictionary column (empty before
    /// the dictionary holds a column).
    pub fn evidence(&self) -> &[f64] {
        self.history.back().map_or(&[], Vec::as_slice)
    }

    /// Cosines `aⱼᵀb` of the last processed frame with each dictionary column.
    pub fn cosines(&self) -> &[f64] {
        &self.similarity
    }

    /// Signed normalised coefficients `x̂_j` of the last ℓ1 solve, one per dictionary column
    /// (empty for the nearest-neighbour method).
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// Frames currently kept out of the candidates (W, or more under adaptive exclusion).
    pub fn excluded(&self) -> usize {
        self.pending.len()
    }

    /// Adds a frame straight to the dictionary (a reference map), bypassing the window.
    pub fn insert_reference(&mut self, descriptor: &[f64]) -> Result<(), LoopError> {
        let frame = self.dictionary.cols();
        let unit = self.unit_descriptor(frame, descriptor)?;
        self.push_column(frame, &unit)
    }

    /// Scores one frame against the current dictionary without adding it to the map.
    pub fn locate(&mut self, descriptor: &[f64]) -> Result<LoopRecord, LoopError> {
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        let record = self.query(frame, &unit)?;
        self.frames += 1;
        Ok(record)
    }

    /// Scores many frames against the current dictionary without adding them to the map,
    /// solving them in parallel: the same records as [`LoopDetector::locate`] called on each
    /// in turn (see [`BATCH_CHUNK`]), whatever the number of threads. `done(k)` is told after
    /// each block of k frames. On a bad descriptor the frames before it are scored.
    pub fn locate_batch(
        &mut self,
        descriptors: &[Vec<f64>],
        done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.pipeline(descriptors, false, done)
    }

    /// Solves (or matches) one unit descriptor and scores its candidates, reusing the last
    /// frame's cosine and coefficient vectors and the evidence slot about to retire.
    fn query(&mut self, frame: usize, b: &[f64]) -> Result<LoopRecord, LoopError> {
        if self.settings.whiten {
            if self.dictionary.cols() < 2 {
                // One column minus the mean of one column is nothing: no candidate yet.
                let empty = Dictionary::new(self.dictionary.rows(), Normalization::Normalize);
                return self.query_on(frame, &empty, b);
            }
            if let Some((centred, query)) = self.centred(b) {
                return self.query_on(frame, &centred, &query);
            }
        }
        let buffers = Buffers {
            similarity: std::mem::take(&mut self.similarity),
            evidence: self.history_slot(),
            coefficients: std::mem::take(&mut self.coefficients),
        };
        let solving = Solving {
            settings: &self.settings,
            first_frame: self.first_frame,
        };
        let map = self.dictionary.prefix(self.dictionary.cols());
        let answer = solving.answer(map, &mut self.solver, frame, b, buffers);
        Ok(self.score(answer?))
    }

    /// The map and the unit query `b` whitened against the map's mean column `μ`: each column
    /// `aⱼ − μ` and the query `b − μ`, renormalised. `None` when the map has fewer than two
    /// columns or a centred vector vanishes (a column or the query equal to the mean), where
    /// the frame is answered on the raw map (a map of one column gives no candidate).
    fn centred(&self, b: &[f64]) -> Option<(Dictionary, Vec<f64>)> {
        let m = self.dictionary.cols();
        if m < 2 {
            return None;
        }
        let n = self.dictionary.rows();
        let mean: Vec<f64> = self.column_sum.iter().map(|v| v / m as f64).collect();
        let mut centred = Dictionary::with_capacity(n, m, Normalization::Normalize);
        let mut column = vec![0.0; n];
        for j in 0..m {
            for ((c, a), mu) in column.iter_mut().zip(self.dictionary.column(j)).zip(&mean) {
                *c = a - mu;
            }
            if dot(&column, &column).sqrt() <= CENTRED_FLOOR {
                return None;
            }
            centred.push(&column).ok()?;
        }
        let mut query: Vec<f64> = b.iter().zip(&mean).map(|(v, mu)| v - mu).collect();
        let norm = dot(&query, &query).sqrt();
        if norm <= CENTRED_FLOOR {
            return None;
        }
        query.iter_mut().for_each(|v| *v /= norm);
        Some((centred, query))
    }

    /// [`LoopDetector::query`] on a map built for this frame alone (the whitened one): the
    /// solver starts without the last frame's hints, as the columns are not the same.
    fn query_on(
        &mut self,
        frame: usize,
        map: &Dictionary,
        b: &[f64],
    ) -> Result<LoopRecord, LoopError> {
        let buffers = Buffers {
            similarity: std::mem::take(&mut self.similarity),
            evidence: self.history_slot(),
            coefficients: std::mem::take(&mut self.coefficients),
        };
        let solving = Solving {
            settings: &self.settings,
            first_frame: self.first_frame,
        };
        self.solver.forget_hints();
        let answer = solving.answer(map.prefix(map.cols()), &mut self.solver, frame, b, buffers);
        self.solver.forget_hints();
        Ok(self.score(answer?))
    }

    /// The evidence vector of the oldest history entry when it is about to retire (else a
    /// new one).
    fn history_slot(&mut self) -> Vec<f64> {
        if self.history.len() >= self.depth() {
            self.history.pop_front().unwrap_or_default()
        } else {
            Vec::new()
        }
    }

    /// Adds a frame's answer to the evidence history and picks its hypothesis.
    fn score(&mut self, answer: FrameAnswer) -> LoopRecord {
        let FrameAnswer {
            mut record,
            similarity,
            evidence,
            coefficients,
        } = answer;
        self.similarity = similarity;
        self.coefficients = coefficients;
        self.history.push_back(evidence);
        self.explained.push_back(match self.settings.method {
            Method::L1 => 1.0 - record.innovation_share,
            Method::Nn => 1.0,
        });
        while self.history.len() > self.depth() {
            self.history.pop_front();
        }
        // The dilated rows follow the history's newest rows; the oldest retiring one is reused.
        let mut spare = Vec::new();
        while self.dilated.len() >= self.history.len() {
            match self.dilated.pop_front() {
                Some(row) => spare = row,
                None => break,
            }
        }
        if let Some(newest) = self.history.back() {
            dilate(newest, self.settings.slack, &mut spare);
            self.dilated.push_back(spare);
        }
        while self.explained.len() > self.depth() {
            self.explained.pop_front();
        }
        if record.dictionary_size > 0 {
            self.choose_hypothesis(&mut record);
        }
        record
    }

    fn unit_descriptor(&self, frame: usize, descriptor: &[f64]) -> Result<Vec<f64>, LoopError> {
        super::unit_descriptor(descriptor, self.dictionary.rows()).map_err(|fault| match fault {
            super::DescriptorFault::Length { expected, found } => LoopError::DescriptorLength {
                frame,
                expected,
                found,
            },
            super::DescriptorFault::Invalid(source) => LoopError::BadDescriptor { frame, source },
            super::DescriptorFault::ZeroNorm => LoopError::ZeroNormDescriptor { frame },
        })
    }

    /// Sequence scores `S(i, j)` of every column j into `scores`: the mean over the last K
    /// frames of the evidence (dilated by one frame of slack) along the best line of the
    /// searched slopes, the better of the searched lengths.
    fn sequence_scores(&self, columns: usize, totals: &mut Vec<f64>, scores: &mut Vec<f64>) {
        scores.clear();
        scores.resize(columns, 0.0);
        totals.clear();
        totals.resize(columns, 0.0);
        let rows = self.dilated.len();
        for &slope in &self.slopes {
            totals.fill(0.0);
            for k in 0..self.depth() {
                // A run younger than a length sums the frames it has, over the full length.
                if let Some(length) = self.lengths.iter().find(|&&l| l == k) {
                    let length = *length as f64;
                    for (out, total) in scores.iter_mut().zip(totals.iter()) {
                        *out = out.max(total / length);
                    }
                }
                let Some(evidence) = rows.checked_sub(k + 1).map(|r| &self.dilated[r]) else {
                    continue;
                };
                // Frame k back on the line through column j is column round(j − slope·k),
                // that is j + ⌊0.5 − slope·k⌋ (rounding half away from zero for j ≥ slope·k):
                // one shifted slice per frame instead of a rounding per entry.
                let offset = (0.5 - slope * k as f64).floor() as isize;
                let first = (-offset).max(0) as usize;
                let last = (evidence.len() as isize - offset).clamp(0, columns as isize) as usize;
                if first < last {
                    let from = (first as isize + offset) as usize;
                    let source = &evidence[from..from + (last - first)];
                    for (total, v) in totals[first..last].iter_mut().zip(source) {
                        *total += v;
                    }
                }
            }
            let length = self.depth() as f64;
            for (out, total) in scores.iter_mut().zip(totals.iter()) {
                *out = out.max(total / length);
            }
        }
    }

    /// The sequence score of column j over the last `length` frames with the `max` slack (the
    /// best of the ±1 columns at each point of the line), over the searched slopes.
    fn line_max(&self, j: usize, length: usize) -> f64 {
        let k_max = length as f64;
        let mut best = 0.0f64;
        for &slope in &self.slopes {
            let mut total = 0.0;
            for (k, evidence) in self.history.iter().rev().take(length).enumerate() {
                let c = j as isize + (0.5 - slope * k as f64).floor() as isize;
                if c < 0 || c as usize >= evidence.len() {
                    continue;
                }
                let c = c as usize;
                let near = &evidence[c.saturating_sub(1)..=(c + 1).min(evidence.len() - 1)];
                total += match self.settings.slack {
                    Slack::Max | Slack::PlaceRank => near.iter().copied().fold(0.0, f64::max),
                    Slack::Place => near.iter().sum::<f64>() / 3.0,
                };
            }
            best = best.max(total / k_max);
        }
        best
    }

    /// Picks the hypothesis and ranked candidates for the configured score.
    fn choose_hypothesis(&mut self, record: &mut LoopRecord) {
        let columns = record.dictionary_size;
        let mut scratch = std::mem::take(&mut self.scratch);
        self.sequence_scores(columns, &mut scratch.totals, &mut scratch.scores);
        let all = &scratch.scores;
        let current = self.history.back().map(Vec::as_slice).unwrap_or(&[]);
        let hypotheses = self.settings.hypotheses;
        // Under `Supported`, only frames that the current frame itself gives evidence to are
        // hypotheses.
        let masked = |j: usize| match (hypotheses, current.get(j)) {
            (Hypotheses::All, _) => all[j],
            (Hypotheses::Supported, Some(&v)) if v > 0.0 => all[j],
            (Hypotheses::Supported, _) => 0.0,
        };
        record.scores.sequence = (0..columns).map(masked).fold(0.0, f64::max);
        let evidence = |j: usize| current.get(j).copied().unwrap_or(0.0);
        let sequence = self.settings.score == Score::Sequence;
        // Every column's score, for the margin's best outside the hypothesis's place.
        let field = |j: usize| if sequence { all[j] } else { evidence(j) };
        let key = |j: usize| if sequence { masked(j) } else { evidence(j) };
        let similarity = &self.similarity;
        let keys = &mut scratch.keys;
        keys.clear();
        keys.extend((0..columns).map(|j| (key(j), similarity[j])));
        let order = &mut scratch.order;
        top_into(order, columns, self.settings.keep_candidates, |j| keys[j]);
        let best = order[0];
        record.hypothesis = Some(self.first_frame + best);
        record.candidates = order.iter().map(|j| self.first_frame + j).collect();
        record.scores.cosine = similarity[best];
        record.score = record.scores.get(self.settings.score);
        // Set where the test is not `score ≥ threshold` itself (several lengths).
        let mut passes = None;
        record.threshold = match self.settings.decision {
            Decision::Margin => {
                let radius = self.settings.margin_radius;
                let outside = (0..columns)
                    .filter(|j| j.abs_diff(best) > radius)
                    .map(field)
                    .fold(0.0, f64::max);
                let background = if columns > 0 {
                    (0..columns).map(field).sum::<f64>() / columns as f64
                } else {
                    0.0
                };
                // 1 − (S₂ − μ)/(S − μ) ≥ τ  ⇔  S ≥ μ + (S₂ − μ)/(1 − τ).
                let threshold = background
                    + (outside - background) / (1.0 - self.settings.tau).max(f64::EPSILON);
                // A tie with the best outside is no margin (flat scores have S = S₂ = μ).
                if self.settings.tau > 0.0 {
                    threshold.max(outside + outside.abs() * f64::EPSILON + f64::MIN_POSITIVE)
                } else {
                    threshold
                }
            }
            Decision::Score | Decision::Explained | Decision::Concentrated
                if sequence && self.lengths.len() > 1 =>
            {
                // Accepted when the test passes over any searched length: the best over the
                // lengths L of M_L/ē_L, M_L the decision score of the hypothesis's line over L
                // frames (the `max` slack for `place-rank`) and ē_L the mean explained share of
                // those frames; the threshold is the score scaled by τ over that ratio.
                let ratio = (self.lengths.iter())
                    .map(|&l| {
                        let scale = self.decision_scale_over(l);
                        if scale > 0.0 {
                            self.line_max(best, l) / scale
                        } else {
                            0.0
                        }
                    })
                    .fold(0.0, f64::max);
                passes = Some(ratio > 0.0 && ratio >= self.settings.tau);
                if ratio > 0.0 {
                    record.score * self.settings.tau / ratio
                } else {
                    f64::INFINITY
                }
            }
            Decision::Score | Decision::Explained | Decision::Concentrated => {
                let threshold = self.settings.tau * self.decision_scale();
                if self.settings.slack == Slack::PlaceRank && sequence && record.score > 0.0 {
                    // score ≥ τ·ē·P/M  ⇔  M ≥ τ·ē, M the `max` score of the hypothesis's line.
                    let line = self.line_max(best, self.settings.sequence);
                    if line > 0.0 {
                        threshold * record.score / line
                    } else {
                        f64::INFINITY
                    }
                } else {
                    threshold
                }
            }
        };
        record.accepted = record.hypothesis.is_some()
            && record.score > 0.0
            && passes.unwrap_or(record.score >= record.threshold);
        if record.accepted
            && self.settings.decision == Decision::Concentrated
            && self.settings.method == Method::L1
        {
            record.accepted = self.place_share(best, sequence) >= self.settings.place_share;
        }
        self.scratch = scratch;
    }

    /// [`Decision::Concentrated`]'s share: of the evidence the frames of column j's line give
    /// the map, the part within ±1 column of the line, for the length and slope whose line
    /// passes the test best (the frame itself when the score is not the sequence score).
    fn place_share(&self, j: usize, sequence: bool) -> f64 {
        let lengths: &[usize] = if sequence { &self.lengths } else { &[1] };
        let mut top = f64::NEG_INFINITY;
        let mut share = 0.0;
        for &length in lengths {
            let scale = self.decision_scale_over(length);
            for &slope in &self.slopes {
                let (line, place) = self.line_place(j, length, slope);
                let ratio = if scale > 0.0 { line / scale } else { 0.0 };
                if ratio > top {
                    top = ratio;
                    share = place;
                }
            }
        }
        share
    }

    /// Column j's line of one slope over the last `length` frames: its score with the
    /// configured slack, and the share of those frames' evidence within ±1 column of it.
    fn line_place(&self, j: usize, length: usize, slope: f64) -> (f64, f64) {
        let (mut total, mut place, mut mass) = (0.0, 0.0, 0.0);
        for (k, evidence) in self.history.iter().rev().take(length).enumerate() {
            mass += evidence.iter().sum::<f64>();
            let c = j as isize + (0.5 - slope * k as f64).floor() as isize;
            if c < 0 || c as usize >= evidence.len() {
                continue;
            }
            let c = c as usize;
            let near = &evidence[c.saturating_sub(1)..=(c + 1).min(evidence.len() - 1)];
            total += match self.settings.slack {
                Slack::Max | Slack::PlaceRank => near.iter().copied().fold(0.0, f64::max),
                Slack::Place => near.iter().sum::<f64>() / 3.0,
            };
            place += near.iter().sum::<f64>();
        }
        let share = if mass > 0.0 { place / mass } else { 0.0 };
        (total / length as f64, share)
    }

    /// The factor ē that [`Decision::Explained`] scales τ by (1 under [`Decision::Score`]).
    fn decision_scale(&self) -> f64 {
        match (self.settings.decision, self.settings.score) {
            (Decision::Score | Decision::Margin, _) | (_, Score::Coefficient) => 1.0,
            (Decision::Explained | Decision::Concentrated, Score::Explained) => {
                self.explained.back().copied().unwrap_or(1.0)
            }
            (Decision::Explained | Decision::Concentrated, Score::Sequence)
                if !self.explained.is_empty() =>
            {
                self.explained.iter().sum::<f64>() / self.explained.len() as f64
            }
            (Decision::Explained | Decision::Concentrated, Score::Sequence) => 1.0,
        }
    }

    /// [`LoopDetector::decision_scale`] of the sequence score over the last `length` frames.
    fn decision_scale_over(&self, length: usize) -> f64 {
        match self.settings.decision {
            Decision::Explained | Decision::Concentrated if !self.explained.is_empty() => {
                let n = length.min(self.explained.len());
                self.explained.iter().rev().take(n).sum::<f64>() / n as f64
            }
            _ => 1.0,
        }
    }
}

/// What a frame's solve reads of its detector besides the map: the settings and the frame
/// index of column 0. Borrowing only these lets a block of frames be solved while the frames
/// before it are scored.
#[derive(Clone, Copy)]
struct Solving<'a> {
    settings: &'a LoopSettings,
    first_frame: usize,
}

impl Solving<'_> {
    /// The answers of frames `first…` (unit descriptors `units`, each against the first
    /// `sizes[i]` columns of `dictionary`), solved in parallel, one chunk per solver of
    /// [`LoopDetector::block_solvers`]; and the last chunk's solver (None without frames).
    fn solve_block(
        &self,
        dictionary: &Dictionary,
        solvers: Vec<Homotopy>,
        first: usize,
        units: &[Vec<f64>],
        sizes: &[usize],
    ) -> (Vec<Result<FrameAnswer, LoopError>>, Option<Homotopy>) {
        let mut ranges = Vec::with_capacity(solvers.len());
        let mut start = 0;
        while start < units.len() {
            let end = ((first + start) / BATCH_CHUNK + 1) * BATCH_CHUNK - first;
            ranges.push(start..end.min(units.len()));
            start = end;
        }
        let solved: Vec<(Vec<Result<FrameAnswer, LoopError>>, Homotopy)> = ranges
            .into_par_iter()
            .zip(solvers)
            .map(|(range, mut solver)| {
                let answers = range
                    .map(|i| {
                        let map = dictionary.prefix(sizes[i]);
                        self.answer(map, &mut solver, first + i, &units[i], Buffers::default())
                    })
                    .collect();
                (answers, solver)
            })
            .collect();
        let mut answers = Vec::with_capacity(units.len());
        let mut last = None;
        for (chunk, solver) in solved {
            answers.extend(chunk);
            last = Some(solver);
        }
        (answers, last)
    }

    /// What one frame's solve (or match) against `map` (the dictionary as the frame saw it)
    /// gives, before the sequence score: it reads the detector and changes nothing, so frames
    /// can be solved in parallel.
    fn answer(
        &self,
        map: Prefix<'_>,
        solver: &mut Homotopy,
        frame: usize,
        b: &[f64],
        buffers: Buffers,
    ) -> Result<FrameAnswer, LoopError> {
        if frame % BATCH_CHUNK == 0 {
            solver.forget_hints();
        }
        let Buffers {
            mut similarity,
            mut evidence,
            mut coefficients,
        } = buffers;
        similarity.clear();
        similarity.resize(map.cols(), 0.0);
        evidence.clear();
        coefficients.clear();
        let mut answer = FrameAnswer {
            record: self.empty_record(frame, map.cols()),
            similarity,
            evidence,
            coefficients,
        };
        if !map.is_empty() {
            let started = std::time::Instant::now();
            map.correlate_all(b, &mut answer.similarity);
            match self.settings.method {
                Method::L1 => self.solve_l1(map, solver, b, &mut answer)?,
                Method::Nn => {
                    let evidence = &mut answer.evidence;
                    evidence.extend(answer.similarity.iter().map(|c| c.max(0.0)));
                    let best = evidence.iter().copied().fold(0.0, f64::max);
                    answer.record.scores.coefficient = best;
                    answer.record.scores.explained = best;
                    answer.record.solve_seconds = started.elapsed().as_secs_f64();
                }
            }
        }
        Ok(answer)
    }

    fn empty_record(&self, frame: usize, columns: usize) -> LoopRecord {
        LoopRecord {
            frame,
            hypothesis: None,
            score: 0.0,
            scores: Scores::default(),
            accepted: false,
            threshold: self.settings.tau,
            innovation_share: 1.0,
            candidates: Vec::new(),
            pattern: Vec::new(),
            dictionary_size: columns,
            steps: 0,
            status: Status::Solved,
            solve_seconds: 0.0,
        }
    }

    fn solve_l1(
        &self,
        map: Prefix<'_>,
        solver: &mut Homotopy,
        b: &[f64],
        answer: &mut FrameAnswer,
    ) -> Result<(), LoopError> {
        let record = &mut answer.record;
        let frame = record.frame;
        let lambda = match self.settings.lambda_rule {
            LambdaRule::Absolute => self.settings.lambda,
            LambdaRule::Relative => {
                let top = answer.similarity.iter().chain(b).map(|v| v.abs());
                self.settings.lambda * top.fold(0.0, f64::max)
            }
        };
        // The cosines are the solver's first correlations: hand them in, saving a pass over A.
        let lasso = Formulation::Lasso { lambda };
        let solution = solver
            .solve_on(&map, b, lasso, true, Some(&answer.similarity))
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        let norm = solution.l2_norm();
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        record.innovation_share = solution.innovation_share();
        record.steps = solution.steps;
        record.status = solution.status;
        record.solve_seconds = solution.seconds;
        let explained = 1.0 - record.innovation_share;
        answer
            .coefficients
            .extend(solution.x.iter().map(|x| x * scale));
        (answer.evidence).extend(solution.x.iter().map(|x| x.abs() * scale * explained));
        record.scores.coefficient = solution
            .x
            .iter()
            .map(|x| x.abs() * scale)
            .fold(0.0, f64::max);
        record.scores.explained = answer.evidence.iter().copied().fold(0.0, f64::max);
        record.pattern = solution
            .x
            .iter()
            .enumerate()
            .filter(|(_, x)| x.abs() * scale > self.settings.pattern_threshold)
            .map(|(j, x)| (self.first_frame + j, x.abs() * scale))
            .collect();
        Ok(())
    }
}

/// `aᵀb`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The slopes searched by the sequence score, forward then (if `backward`) backward:
/// geometric steps of at most 2^(1/4) between `1/top` and `top` (1 alone when `top` is 1).
fn slopes(top: f64, backward: bool) -> Vec<f64> {
    let mut forward = vec![1.0];
    if top > 1.0 {
        let steps = (4.0 * top.log2()).ceil() as i32;
        forward = (-steps..=steps)
            .map(|s| top.powf(f64::from(s) / f64::from(steps)))
            .collect();
    }
    let mut all = forward.clone();
    if backward {
        all.extend(forward.iter().map(|v| -v));
    }
    all
}

/// `evidence` dilated by one column of slack into `out`: the maximum (or, for
/// [`Slack::Place`], a third of the sum) of the columns within ±1.
fn dilate(evidence: &[f64], slack: Slack, out: &mut Vec<f64>) {
    out.clear();
    out.extend((0..evidence.len()).map(|c| {
        let lo = c.saturating_sub(1);
        let hi = (c + 1).min(evidence.len() - 1);
        let near = evidence[lo..=hi].iter().copied();
        match slack {
            Slack::Max => near.fold(0.0, f64::max),
            Slack::Place | Slack::PlaceRank => near.sum::<f64>() / 3.0,
        }
    }));
}

/// Fills `order` with the indices `0..len` of the `k` largest keys, best first (`len > 0`).
fn top_into<K: PartialOrd>(order: &mut Vec<usize>, len: usize, k: usize, key: impl Fn(usize) -> K) {
    order.clear();
    order.extend(0..len);
    let keep = k.clamp(1, len);
    let cmp = |p: &usize, q: &usize| {
        key(*q)
            .partial_cmp(&key(*p))
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    order.select_nth_unstable_by(keep - 1, cmp);
    order.truncate(keep);
    order.sort_by(cmp);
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
/// with the records' own scores; the operating point is the records' own decisions
/// (`accepted`, which is `score ≥ tau` under [`Decision::Score`]).
pub fn evaluate(records: &[LoopRecord], truth: &GroundTruth, tau: f64) -> LoopEvaluation {
    let mut evaluation = evaluate_with(records, truth, tau, |r| r.score);
    let decided: Vec<Detection> = evaluation
        .detections
        .iter()
        .zip(records.iter().filter(|r| r.frame < truth.frames))
        .map(|(d, r)| Detection {
            score: if r.accepted { 1.0 } else { 0.0 },
            ..*d
        })
        .collect();
    let at = precision_recall_at(&decided, evaluation.metrics.frames_with_loop, 1.0);
    evaluation.metrics.detections = at.detections;
    evaluation.metrics.precision = at.precision;
    evaluation.metrics.recall = at.recall;
    evaluation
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
