//! Scoring a run's records against ground truth: the operating point, the precision–recall
//! curve and Recall@N.

use super::LoopRecord;
use crate::datasets::GroundTruth;
use crate::eval::{pr_curve, precision_recall_at, recall_at_n, Detection, LoopMetrics, PrPoint};
use serde::Serialize;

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
    /// The best recall the records' scores reach at precision ≥ 0.9, ranked by score (the
    /// ranking's quality, with or without the decision's other tests).
    pub best_recall_at_precision_90: f64,
    /// The τ whose decision reaches the most recall at precision ≥ 0.9 (`None`: no τ does).
    pub tau_at_precision_90: Option<f64>,
    /// The precision–recall curve over the records' scores.
    #[serde(skip)]
    pub pr: Vec<PrPoint>,
    /// Precision and recall at every τ (the curve's `threshold` is τ): what `--tau` gives.
    #[serde(skip)]
    pub tau_pr: Vec<PrPoint>,
    /// One detection per frame that had a hypothesis.
    #[serde(skip)]
    pub detections: Vec<Detection>,
}

/// Scores `records` against `truth` (already restricted to candidates outside the window W;
/// a pair inside a record's own measured recent past counts for no recall either) with the
/// records' own scores; the operating point is the records' own decisions
/// (`accepted`, which is `score ≥ tau` under [`Decision::Score`](super::Decision::Score)).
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
    let positives = evaluation.metrics.frames_with_loop;
    let at = precision_recall_at(&decided, positives, 1.0);
    let swept: Vec<Detection> = evaluation
        .detections
        .iter()
        .zip(records.iter().filter(|r| r.frame < truth.frames))
        .filter_map(|(d, r)| r.tau_limit.map(|t| Detection { score: t, ..*d }))
        .collect();
    evaluation.tau_pr = pr_curve(&swept, positives);
    evaluation.tau_at_precision_90 = best_at_90(&evaluation.tau_pr).map(|p| p.threshold);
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
    // A ground-truth pair inside a frame's recent past is no candidate (the protocol's
    // temporal window, measured per frame): it counts for no frame's recall, and a hypothesis
    // or candidate there is no hit (so no recall exceeds 1).
    let mut recent = vec![None; truth.frames];
    for r in records.iter().filter(|r| r.frame < truth.frames) {
        recent[r.frame] = r.recent_past;
    }
    let is_loop =
        |i: usize, j: usize| truth.is_match(i, j) && recent[i].is_none_or(|w: usize| j + w < i);
    let detections: Vec<Detection> = records
        .iter()
        .filter(|r| r.frame < truth.frames)
        .map(|r| Detection {
            query: r.frame,
            hypothesis: r.hypothesis,
            score: score(r),
            correct: r.hypothesis.is_some_and(|h| is_loop(r.frame, h)),
        })
        .collect();
    let positives = (0..truth.frames)
        .filter(|&i| (truth.matches(i).iter()).any(|&j| is_loop(i, j)))
        .count();
    let ranked: Vec<Vec<usize>> = records.iter().map(|r| r.candidates.clone()).collect();
    let frames: Vec<usize> = records.iter().map(|r| r.frame).collect();
    let is_match = |q: usize, c: usize| frames[q] < truth.frames && is_loop(frames[q], c);
    let pr = pr_curve(&detections, positives);
    LoopEvaluation {
        metrics: LoopMetrics::from_detections(records.len(), positives, &detections, tau),
        best_recall_at_precision_90: best_at_90(&pr).map_or(0.0, |p| p.recall),
        tau_at_precision_90: None,
        tau_pr: Vec::new(),
        recall_at_5: recall_at_n(&ranked, is_match, positives, 5),
        recall_at_10: recall_at_n(&ranked, is_match, positives, 10),
        pr,
        detections,
    }
}

/// The point of a curve with the most recall at precision ≥ 0.9 (the largest threshold of
/// those with that recall).
fn best_at_90(curve: &[PrPoint]) -> Option<&PrPoint> {
    curve
        .iter()
        .filter(|p| p.precision >= 0.9 && p.recall > 0.0)
        .fold(None, |best: Option<&PrPoint>, p| match best {
            Some(b) if b.recall >= p.recall => Some(b),
            _ => Some(p),
        })
}
