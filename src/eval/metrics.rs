//! Loop-closure and place-recognition metrics.
//!
//! Each query frame yields at most one [`Detection`]: a hypothesis `j` with a score `s`, true
//! when the ground truth marks `(query, j)`. With `P` = number of query frames having any
//! ground-truth match, accepting every detection with `s ≥ τ` gives
//! `precision(τ) = TP(τ) / (TP(τ) + FP(τ))` and `recall(τ) = TP(τ) / P`.
//! Sweeping `τ` over the distinct scores (descending) gives the precision–recall curve; tied
//! scores enter together, so a tie is one curve point, never an order-dependent staircase.
//! Average precision is the area under that step curve, `AP = Σ_k (R_k − R_{k−1}) · P_k`,
//! which without ties is the standard non-interpolated `AP = (1/P) Σ_{true positives at rank
//! k} precision@k`; with ties, every true positive in a tied group is credited the precision
//! at the end of the group. Recall at 100 % precision is the largest recall of a curve point
//! with precision exactly 1 (0 when the best-scored group holds a wrong hypothesis). Recall@1
//! is `#{correct hypotheses} / P`, ignoring the threshold. For place recognition, Recall@N is
//! `#{queries with a ground-truth match among their N best candidates} / #{queries with a
//! match}`.
//!
//! Detections without a hypothesis or with a NaN score are never accepted. Every ratio with
//! a zero denominator is reported as 0, except precision when nothing is accepted, which is 1
//! (no false claims were made); see [`precision_recall_at`].

use serde::Serialize;

/// The hypothesis of one query frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    /// Index of the query frame.
    pub query: usize,
    /// The frame or reference it is claimed to match, if any.
    pub hypothesis: Option<usize>,
    /// Confidence of the hypothesis; higher is more confident.
    pub score: f64,
    /// Whether the ground truth marks `(query, hypothesis)`.
    pub correct: bool,
}

/// One point of a precision–recall curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PrPoint {
    /// Acceptance threshold: detections with `score ≥ threshold` are accepted.
    pub threshold: f64,
    /// Share of accepted detections that are correct.
    pub precision: f64,
    /// Share of the positives found by the accepted detections.
    pub recall: f64,
}

/// Precision and recall at one fixed acceptance threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// The acceptance threshold.
    pub threshold: f64,
    /// Number of accepted detections.
    pub detections: usize,
    /// Number of accepted detections that are correct.
    pub true_positives: usize,
    /// `true_positives / detections`, or 1 when nothing is accepted.
    pub precision: f64,
    /// `true_positives / positives`, or 0 when there are no positives.
    pub recall: f64,
}

/// Loop-closure summary fields, as written into `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopMetrics {
    /// Number of frames played.
    pub frames: usize,
    /// Number of frames with any ground-truth match (the recall denominator).
    pub frames_with_loop: usize,
    /// Number of detections accepted at the threshold τ.
    pub detections: usize,
    /// Precision at τ.
    pub precision: f64,
    /// Recall at τ.
    pub recall: f64,
    /// Largest recall reachable at 100 % precision over all thresholds.
    pub recall_at_100_precision: f64,
    /// Non-interpolated average precision over all thresholds.
    pub average_precision: f64,
    /// Share of the positives whose hypothesis is correct, ignoring τ.
    pub recall_at_1: f64,
}

impl LoopMetrics {
    /// Evaluates `detections` over `frames` frames, `frames_with_loop` of which have a match, at τ.
    pub fn from_detections(
        frames: usize,
        frames_with_loop: usize,
        detections: &[Detection],
        tau: f64,
    ) -> Self {
        let at = precision_recall_at(detections, frames_with_loop, tau);
        Self {
            frames,
            frames_with_loop,
            detections: at.detections,
            precision: at.precision,
            recall: at.recall,
            recall_at_100_precision: recall_at_full_precision(detections, frames_with_loop),
            average_precision: average_precision(detections, frames_with_loop),
            recall_at_1: recall_at_1(detections, frames_with_loop),
        }
    }
}

fn ratio(num: usize, den: usize) -> f64 {
    if den == 0 {
        0.0
    } else {
        num as f64 / den as f64
    }
}

/// A tied group of accepted detections: its score and cumulative counts after it.
struct Group {
    score: f64,
    true_positives: usize,
    accepted: usize,
}

/// Acceptable detections (with a hypothesis and a non-NaN score) grouped by equal score,
/// best first, with cumulative counts.
fn groups(detections: &[Detection]) -> Vec<Group> {
    let mut ranked: Vec<(f64, bool)> = detections
        .iter()
        .filter(|d| d.hypothesis.is_some() && !d.score.is_nan())
        .map(|d| (d.score, d.correct))
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<Group> = Vec::new();
    let (mut tp, mut accepted) = (0, 0);
    for (i, &(score, correct)) in ranked.iter().enumerate() {
        accepted += 1;
        tp += usize::from(correct);
        let last_of_group = ranked.get(i + 1).is_none_or(|next| next.0 != score);
        if last_of_group {
            out.push(Group {
                score,
                true_positives: tp,
                accepted,
            });
        }
    }
    out
}

/// Precision–recall curve: one point per distinct score, best score first.
pub fn pr_curve(detections: &[Detection], positives: usize) -> Vec<PrPoint> {
    groups(detections)
        .iter()
        .map(|g| PrPoint {
            threshold: g.score,
            precision: ratio(g.true_positives, g.accepted),
            recall: ratio(g.true_positives, positives),
        })
        .collect()
}

/// Largest recall over thresholds whose precision is exactly 1 (0 if there is none).
pub fn recall_at_full_precision(detections: &[Detection], positives: usize) -> f64 {
    groups(detections)
        .iter()
        .take_while(|g| g.true_positives == g.accepted)
        .last()
        .map_or(0.0, |g| ratio(g.true_positives, positives))
}

/// Non-interpolated average precision; tied detections share the precision after their group.
pub fn average_precision(detections: &[Detection], positives: usize) -> f64 {
    if positives == 0 {
        return 0.0;
    }
    let mut sum = 0.0;
    let mut previous_tp = 0;
    for g in groups(detections) {
        let new_tp = g.true_positives - previous_tp;
        sum += new_tp as f64 * ratio(g.true_positives, g.accepted);
        previous_tp = g.true_positives;
    }
    sum / positives as f64
}

/// Share of the positives whose hypothesis is correct, whatever its score.
pub fn recall_at_1(detections: &[Detection], positives: usize) -> f64 {
    let correct = detections
        .iter()
        .filter(|d| d.hypothesis.is_some() && d.correct)
        .count();
    ratio(correct, positives)
}

/// Precision and recall when accepting detections with `score ≥ threshold`.
pub fn precision_recall_at(
    detections: &[Detection],
    positives: usize,
    threshold: f64,
) -> OperatingPoint {
    let (mut accepted, mut tp) = (0, 0);
    for d in detections {
        if d.hypothesis.is_some() && d.score >= threshold {
            accepted += 1;
            tp += usize::from(d.correct);
        }
    }
    OperatingPoint {
        threshold,
        detections: accepted,
        true_positives: tp,
        precision: if accepted == 0 {
            1.0
        } else {
            ratio(tp, accepted)
        },
        recall: ratio(tp, positives),
    }
}

/// Place-recognition Recall@N: share of the queries with a match that find one in their N best.
///
/// `ranked_candidates[q]` lists the candidates of query `q`, best first; `is_match(q, c)` says
/// whether the ground truth marks `(q, c)`; `queries_with_match` is the denominator.
pub fn recall_at_n<F>(
    ranked_candidates: &[Vec<usize>],
    is_match: F,
    queries_with_match: usize,
    n: usize,
) -> f64
where
    F: Fn(usize, usize) -> bool,
{
    let hits = ranked_candidates
        .iter()
        .enumerate()
        .filter(|(q, candidates)| candidates.iter().take(n).any(|&c| is_match(*q, c)))
        .count();
    ratio(hits, queries_with_match)
}
