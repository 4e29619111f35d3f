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
//! ([`Decision::Explained`], the default; [`Decision::Concentrated`] also asks that the
//! hypothesis's place hold at least [`LoopSettings::place_share`] of the evidence of its line's
//! frames, which refuses every loop on Nordland), the K frames before point one step back to
//! the same place ([`LoopSettings::consistent`]), ē the mean explained share `1 − ‖e‖₁/‖α‖₁` of the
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

mod atoms;
mod batch;
mod chain;
mod decision;
mod detector;
mod error;
mod evaluate;
mod exclusion;
mod null;
mod recent;
mod record;
pub(crate) mod scoring;
mod settings;
mod solve;
mod state;
mod validation;

pub use crate::datasets::map::MapState;
pub use chain::CHAIN_STEP;
pub use error::LoopError;
pub use evaluate::{evaluate, evaluate_with, LoopEvaluation};
pub use null::NULL_WARMUP;
pub use recent::HALF_DROP_MEMORY;
pub use record::{LoopRecord, Scores};
pub use settings::*;
pub use solve::BATCH_CHUNK;

pub use super::Method;

use crate::engine::{Dictionary, Homotopy};
use std::collections::VecDeque;

/// Vectors a frame's answer fills, reused from frame to frame by the online detector.
#[derive(Default)]
struct Buffers {
    similarity: Vec<f64>,
    evidence: Vec<f64>,
    coefficients: Vec<f64>,
}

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
    /// The atoms of the map's frames, block after block ([`LoopSettings::atoms`]; empty with
    /// one atom per frame, whose atom is its column of `dictionary`).
    atoms: Dictionary,
    /// The atom count of `atoms` after each frame of the map.
    block_ends: Vec<usize>,
    /// The blocks of the pending frames, oldest first (empty with one atom per frame).
    pending_blocks: VecDeque<Vec<Vec<f64>>>,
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
    /// The camera's recent past, measured from its own frames ([`Exclusion::Measured`]).
    recent: recent::RecentPast,
    /// The chain of hypotheses the last frames pointed to ([`LoopSettings::chain_bonus`]).
    chain: chain::Chain,
    /// The τ limits of the run so far, which τ follows ([`LoopSettings::tau_floor`]).
    null: null::RunNull,
    /// Where the map lives: in `dictionary`, or outside ([`LoopDetector::process_on`]).
    place: detector::MapPlace,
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
    /// The map columns the recent-past measurement asks for at once.
    listed: Vec<usize>,
}

/// `aᵀb`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
