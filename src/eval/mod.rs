//! Evaluation against ground truth, following the field's conventions: per-query hypotheses
//! scored into precision–recall curves, recall at 100 % precision, average precision,
//! recall@1 and Recall@N ([`metrics`]); confusion matrices for place categorization
//! ([`confusion`]); atomic CSV output ([`csv`]) and PNG plots ([`plots`]).

pub mod confusion;
pub mod csv;
pub mod metrics;
pub mod plots;

pub use confusion::{CategorizationMetrics, ConfusionMatrix};
pub use metrics::{
    average_precision, pr_curve, precision_recall_at, recall_at_1, recall_at_full_precision,
    recall_at_n, Detection, LoopMetrics, OperatingPoint, PrPoint,
};

use std::path::PathBuf;

/// Errors of the evaluation layer.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Writing an output file failed.
    #[error("cannot write {}", path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The plotting library reported an error while drawing a file.
    #[error("cannot plot {}: {reason}", path.display())]
    Plot {
        /// The plot being drawn.
        path: PathBuf,
        /// What the plotting library said.
        reason: String,
    },
    /// An input that must not be empty was empty (names what).
    #[error("nothing to evaluate: {0} is empty")]
    Empty(&'static str),
    /// Two inputs that must agree in size do not.
    #[error("{what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// Which quantity disagrees.
        what: &'static str,
        /// The size required.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// A class index is outside `0..classes`.
    #[error("class index {index} out of range for {classes} classes")]
    ClassOutOfRange {
        /// The offending index.
        index: usize,
        /// The number of classes.
        classes: usize,
    },
}

/// Result type of the evaluation layer.
pub type Result<T> = std::result::Result<T, EvalError>;

/// Wraps an I/O error with the path it concerns.
pub(crate) fn io_error(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    move |source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    }
}
