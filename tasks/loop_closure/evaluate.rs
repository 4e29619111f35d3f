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
