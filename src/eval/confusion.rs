//! Confusion matrix for place categorization over `c` classes plus a *no-decision* column.
//!
//! `counts[i][j]` is the number of test samples of true class `i` decided as class `j`;
//! column `c` counts the samples left undecided (the identity block won). With `N` samples:
//! `accuracy = Σ_i counts[i][i] / N`, `no_decision_rate = Σ_i counts[i][c] / N`, and
//! `mean_class_accuracy = (1/c′) Σ_i counts[i][i] / Σ_j counts[i][j]`, the mean of the
//! per-class accuracies over the `c′` classes that have test samples (no decision counts as
//! wrong). Every ratio with a zero denominator is 0.

use serde::Serialize;

use super::{EvalError, Result};

/// Counts of (true class, decision) pairs; the last column is "no decision".
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ConfusionMatrix {
    classes: usize,
    counts: Vec<Vec<usize>>,
}

/// Categorization summary fields, as written into `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategorizationMetrics {
    /// Share of all samples decided as their true class.
    pub accuracy: f64,
    /// Mean over classes (with samples) of the per-class accuracy.
    pub mean_class_accuracy: f64,
    /// Share of samples with no decision.
    pub no_decision_rate: f64,
    /// `confusion[i][j]`: samples of class `i` decided as `j`; column `classes.len()` is "none".
    pub confusion: Vec<Vec<usize>>,
    /// Class names, in index order.
    pub classes: Vec<String>,
}

fn ratio(num: usize, den: usize) -> f64 {
    if den == 0 {
        0.0
    } else {
        num as f64 / den as f64
    }
}

impl ConfusionMatrix {
    /// An all-zero matrix for `classes` classes (plus the no-decision column).
    pub fn new(classes: usize) -> Self {
        Self {
            classes,
            counts: vec![vec![0; classes + 1]; classes],
        }
    }

    /// Builds the matrix from `(true class, decision)` pairs.
    pub fn from_pairs<I>(classes: usize, pairs: I) -> Result<Self>
    where
        I: IntoIterator<Item = (usize, Option<usize>)>,
    {
        let mut m = Self::new(classes);
        for (truth, decision) in pairs {
            m.add(truth, decision)?;
        }
        Ok(m)
    }

    /// Records one sample of class `truth` decided as `decision` (`None`: no decision).
    pub fn add(&mut self, truth: usize, decision: Option<usize>) -> Result<()> {
        let c = self.classes;
        for index in std::iter::once(truth).chain(decision) {
            if index >= c {
                return Err(EvalError::ClassOutOfRange { index, classes: c });
            }
        }
        self.counts[truth][decision.unwrap_or(c)] += 1;
        Ok(())
    }

    /// Number of classes (not counting "no decision").
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// The counts: one row per true class, `classes + 1` columns (last: no decision).
    pub fn counts(&self) -> &[Vec<usize>] {
        &self.counts
    }

    /// Total number of samples.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Share of all samples decided as their true class.
    pub fn accuracy(&self) -> f64 {
        let diagonal = (0..self.classes).map(|i| self.counts[i][i]).sum();
        ratio(diagonal, self.total())
    }

    /// Mean over the classes with samples of `diagonal / row sum`.
    pub fn mean_class_accuracy(&self) -> f64 {
        let per_class: Vec<f64> = (0..self.classes)
            .filter_map(|i| {
                let row: usize = self.counts[i].iter().sum();
                (row > 0).then(|| ratio(self.counts[i][i], row))
            })
            .collect();
        if per_class.is_empty() {
            0.0
        } else {
            per_class.iter().sum::<f64>() / per_class.len() as f64
        }
    }

    /// Share of samples with no decision.
    pub fn no_decision_rate(&self) -> f64 {
        let none = self.counts.iter().map(|row| row[self.classes]).sum();
        ratio(none, self.total())
    }

    /// The summary fields, with the class names (one per class).
    pub fn summary(&self, names: &[String]) -> Result<CategorizationMetrics> {
        if names.len() != self.classes {
            return Err(EvalError::DimensionMismatch {
                what: "class names",
                expected: self.classes,
                found: names.len(),
            });
        }
        Ok(CategorizationMetrics {
            accuracy: self.accuracy(),
            mean_class_accuracy: self.mean_class_accuracy(),
            no_decision_rate: self.no_decision_rate(),
            confusion: self.counts.clone(),
            classes: names.to_vec(),
        })
    }
}
