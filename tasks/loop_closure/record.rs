//! What the detector says about one frame: its hypothesis, scores and decision.

use super::Score;
use crate::engine::Status;
use serde::Serialize;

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
    /// Whether the decision accepted the hypothesis.
    pub accepted: bool,
    /// The τ this frame was compared with: the configured τ, or lower where the run's null
    /// lowered it ([`LoopSettings::tau_floor`](super::LoopSettings::tau_floor)).
    pub tau: f64,
    /// What the score was compared with: τ, or τ·ē under [`Decision::Explained`](super::Decision::Explained).
    pub threshold: f64,
    /// The largest τ at which this record is accepted (`None`: a test that does not read τ
    /// refuses it): `accepted` is `tau_limit ≥ τ`, so a precision–recall sweep over it is what
    /// `--tau` would give.
    pub tau_limit: Option<f64>,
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
    /// Frames of the recent past kept out of the hypotheses when this frame was decided
    /// (`None` for a frame located against a fixed map).
    pub recent_past: Option<usize>,
    /// The camera's step in frames this frame was decided with (K, L and W read in it;
    /// `None` when [`LoopSettings::camera_step`](super::LoopSettings::camera_step) is off or
    /// the frame is located against a fixed map).
    pub camera_step: Option<f64>,
    /// Solver status (`Solved` for the nearest-neighbour method).
    pub status: Status,
    /// Solve time in seconds (descriptor given; excludes description).
    pub solve_seconds: f64,
}
