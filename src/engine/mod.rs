//! The shared ℓ1 engine. It answers one question for an observation `b ∈ Rⁿ` and a dictionary
//! `A ∈ Rⁿˣᵐ` of unit-norm columns: which sparse combination `α = [x; e]` of the columns of
//! `D = [A I]` explains `b`, under one of three formulations:
//!
//! * lasso (6): `min λ‖α‖₁ + ½‖Dα − b‖₂²` — [`Homotopy`] (default) or [`ClarabelSolver`];
//! * basis pursuit (4): `min ‖α‖₁ s.t. Dα = b` — [`ClarabelSolver`] (LP);
//! * BPDN (5): `min ‖α‖₁ s.t. ‖Dα − b‖₂ ≤ ε` — [`ClarabelSolver`] (SOCP), or [`Homotopy`] by
//!   searching λ along the path.
//!
//! The identity block `I` is implicit: never stored, its Gram entries and correlations are read
//! from `A` and the residual. The engine knows nothing of images or tasks.

mod active_set;
pub mod certificate;
pub mod clarabel;
mod dense;
pub mod dictionary;
mod factor;
pub mod homotopy;
mod kernels;
pub mod map_access;
mod mirror;
mod path;
mod polish;
mod rounds;
pub mod scan;
mod screen;
mod sharded_map;
pub mod single_map;
#[cfg(test)]
pub(crate) mod test_values;
mod trail;
mod warm_start;

pub use self::clarabel::{ClarabelSettings, ClarabelSolver};
pub use certificate::Certificate;
pub use dictionary::{Dictionary, Normalization, Prefix};
pub use homotopy::{Homotopy, HomotopySettings};
pub use map_access::{GrowingMap, MapAccess, RoundCorrelations, TopCorrelations};
pub use path::PathCheckpoints;
pub use screen::ShardRounds;
pub use sharded_map::ShardedMap;
pub use single_map::SingleMap;
pub use warm_start::{Atom, WarmStart};

use serde::Serialize;

/// Errors for malformed input to the engine; numerical outcomes are a [`Status`] instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// λ must be finite and strictly positive.
    #[error("lambda must be finite and > 0, got {0}")]
    InvalidLambda(f64),
    /// ε must be finite and non-negative.
    #[error("epsilon must be finite and >= 0, got {0}")]
    InvalidEpsilon(f64),
    /// A vector or matrix had the wrong size.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being sized.
        what: &'static str,
        /// The size required.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// A NaN or infinite entry.
    #[error("non-finite value {value} in {what} at index {index}")]
    NonFinite {
        /// Which input holds it.
        what: &'static str,
        /// Flat index (column-major for matrices).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A dictionary column with zero norm cannot be normalised or used.
    #[error("dictionary column {0} has zero norm")]
    ZeroNormColumn(usize),
    /// A column that should have unit norm does not (normalisation was not asked for).
    #[error("dictionary column {column} has norm {norm}, not 1 (ask for normalisation)")]
    NotUnitNorm {
        /// Column index.
        column: usize,
        /// Its ℓ2 norm.
        norm: f64,
    },
    /// A setting outside its valid range.
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Field name.
        name: &'static str,
        /// Value given, as text.
        value: String,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A column whose values do not fit in `f32` (overflow, or every value underflows).
    #[error("map column {0} does not fit in f32 storage")]
    NotSingle(usize),
    /// The problem has no atoms at all (no dictionary columns and no identity block).
    #[error("the problem has no atoms: empty dictionary and no identity block")]
    NoAtoms,
    /// The formulation is not offered by this solver.
    #[error("{solver} does not solve {formulation}")]
    Unsupported {
        /// Solver name.
        solver: &'static str,
        /// Formulation name.
        formulation: &'static str,
    },
    /// The interior-point backend rejected the problem data.
    #[error("clarabel rejected the problem: {0}")]
    Backend(String),
}

/// Engine result type.
pub type Result<T> = std::result::Result<T, EngineError>;

/// Which optimisation problem to solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Formulation {
    /// (6) `min λ‖α‖₁ + ½‖Dα − b‖₂²`.
    Lasso {
        /// The regularisation weight λ > 0.
        lambda: f64,
    },
    /// (4) `min ‖α‖₁ s.t. Dα = b`.
    BasisPursuit,
    /// (5) `min ‖α‖₁ s.t. ‖Dα − b‖₂ ≤ ε`.
    Bpdn {
        /// The residual bound ε ≥ 0.
        epsilon: f64,
    },
}

impl Formulation {
    /// Short name used in messages and summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Formulation::Lasso { .. } => "lasso",
            Formulation::BasisPursuit => "basis pursuit",
            Formulation::Bpdn { .. } => "bpdn",
        }
    }
}

/// One validated problem: dictionary, observation, formulation and whether `I` is appended.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    dictionary: &'a Dictionary,
    observation: &'a [f64],
    formulation: Formulation,
    identity: bool,
    correlations: Option<&'a [f64]>,
}

impl<'a> Problem<'a> {
    /// Builds a problem with `D = [A I]`, checking sizes, finiteness and the parameters.
    pub fn new(
        dictionary: &'a Dictionary,
        observation: &'a [f64],
        formulation: Formulation,
    ) -> Result<Self> {
        if observation.len() != dictionary.rows() {
            return Err(EngineError::DimensionMismatch {
                what: "observation length",
                expected: dictionary.rows(),
                found: observation.len(),
            });
        }
        check_finite("observation", observation)?;
        match formulation {
            Formulation::Lasso { lambda } if !(lambda.is_finite() && lambda > 0.0) => {
                return Err(EngineError::InvalidLambda(lambda))
            }
            Formulation::Bpdn { epsilon } if !(epsilon.is_finite() && epsilon >= 0.0) => {
                return Err(EngineError::InvalidEpsilon(epsilon))
            }
            _ => {}
        }
        Ok(Problem {
            dictionary,
            observation,
            formulation,
            identity: true,
            correlations: None,
        })
    }

    /// Shorthand for the lasso (6) with weight λ.
    pub fn lasso(dictionary: &'a Dictionary, observation: &'a [f64], lambda: f64) -> Result<Self> {
        Self::new(dictionary, observation, Formulation::Lasso { lambda })
    }

    /// Drops the identity block: `D = A`, no innovation term.
    pub fn without_identity(mut self) -> Self {
        self.identity = false;
        self
    }

    /// Sets whether the identity block is present.
    pub fn with_identity(mut self, identity: bool) -> Self {
        self.identity = identity;
        self
    }

    /// Hands in `Aᵀb` (length m) computed by the caller (e.g. for its own cosines), so the
    /// solver does not compute it again; a wrong length is an error at solve time.
    pub fn with_correlations(mut self, correlations: &'a [f64]) -> Self {
        self.correlations = Some(correlations);
        self
    }

    /// `Aᵀb` if the caller handed it in.
    pub fn correlations(&self) -> Option<&'a [f64]> {
        self.correlations
    }

    /// The dictionary `A`.
    pub fn dictionary(&self) -> &'a Dictionary {
        self.dictionary
    }

    /// The observation `b`.
    pub fn observation(&self) -> &'a [f64] {
        self.observation
    }

    /// The formulation.
    pub fn formulation(&self) -> Formulation {
        self.formulation
    }

    /// Whether `D = [A I]` (true) or `D = A` (false).
    pub fn has_identity(&self) -> bool {
        self.identity
    }

    /// Number of atoms: columns of `A` plus `n` when the identity is present.
    pub fn atoms(&self) -> usize {
        self.dictionary.cols()
            + if self.identity {
                self.dictionary.rows()
            } else {
                0
            }
    }

    /// λ for the lasso, `None` otherwise.
    pub fn lambda(&self) -> Option<f64> {
        match self.formulation {
            Formulation::Lasso { lambda } => Some(lambda),
            _ => None,
        }
    }
}

/// Returns an error naming the first NaN or infinite entry of `values`.
pub fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(EngineError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Converged; the certificate holds to tolerance.
    Solved,
    /// Stopped at the step or iteration limit; the result is the last iterate, not certified
    /// (for the homotopy's lasso: not even after its polish and Clarabel's QP).
    MaxIterations,
    /// Degenerate geometry (e.g. dependent atoms) stopped the solve short of a certificate:
    /// the result is not an answer. The homotopy's lasso ends so only when its polish and
    /// Clarabel's QP could not certify one either (the problem is ill-posed to the tolerance).
    Degenerate,
    /// The backend reports the problem infeasible (BPDN with ε too small and no identity).
    Infeasible,
    /// The backend lost precision; the result may be inaccurate.
    NumericalError,
}

/// The result of one solve, with its diagnostics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solution {
    /// Coefficients of the dictionary columns (length m).
    pub x: Vec<f64>,
    /// Innovation, the coefficients of the identity block (length n, empty without identity).
    pub e: Vec<f64>,
    /// Objective value of the formulation solved.
    pub objective: f64,
    /// How the solve ended.
    pub status: Status,
    /// Homotopy breakpoints or interior-point iterations.
    pub steps: usize,
    /// Number of non-zero coefficients.
    pub active: usize,
    /// Worst violation of the lasso optimality conditions (0 when not a lasso).
    pub kkt_violation: f64,
    /// Duality gap where the solver reports one.
    pub duality_gap: Option<f64>,
    /// Wall time of the solve in seconds.
    pub seconds: f64,
    /// Whether a warm start was offered and accepted.
    pub warm_started: bool,
    /// Full passes `Aᵀv` over the dictionary made by the solve (first correlations, round 1's
    /// certificate, and each later round's certificate that could not be screened down to
    /// part of the map); 0 where the solver does not count them.
    pub passes: usize,
    /// Working-set rounds (1 when the first working set held the answer).
    pub rounds: usize,
}

impl Solution {
    /// `‖α‖₁ = ‖x‖₁ + ‖e‖₁`.
    pub fn l1_norm(&self) -> f64 {
        self.x.iter().chain(&self.e).map(|v| v.abs()).sum()
    }

    /// `‖α‖₂`.
    pub fn l2_norm(&self) -> f64 {
        self.x
            .iter()
            .chain(&self.e)
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
    }

    /// Innovation share `‖e‖₁ / ‖α‖₁ ∈ [0, 1]`; 1 when `α = 0` (nothing explains b).
    pub fn innovation_share(&self) -> f64 {
        let total = self.l1_norm();
        if total == 0.0 {
            return 1.0;
        }
        self.e.iter().map(|v| v.abs()).sum::<f64>() / total
    }

    /// `x̂ = x / ‖α‖₂` (zeros when α = 0).
    pub fn x_hat(&self) -> Vec<f64> {
        let norm = self.l2_norm();
        if norm == 0.0 {
            return vec![0.0; self.x.len()];
        }
        self.x.iter().map(|v| v / norm).collect()
    }
}

/// A solver: settings plus a solve call that returns its result.
pub trait Solver {
    /// Solves one problem; `Err` only for malformed input or an unsupported formulation.
    fn solve(&mut self, problem: &Problem<'_>) -> Result<Solution>;
}
