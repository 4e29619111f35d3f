//! LARS-lasso homotopy for (6). Placeholder until the path follower lands.

use super::{EngineError, Problem, Result, Solution, Solver};

/// Settings of the homotopy solver.
#[derive(Debug, Clone, PartialEq)]
pub struct HomotopySettings {
    /// Upper bound on breakpoints.
    pub max_steps: usize,
}

impl Default for HomotopySettings {
    fn default() -> Self {
        HomotopySettings { max_steps: 100_000 }
    }
}

/// A support and signs guessed from an earlier solution.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WarmStart {
    /// Atom indices (0..m dictionary, m..m+n identity).
    pub support: Vec<usize>,
    /// Signs (±1) of the coefficients on the support.
    pub signs: Vec<f64>,
}

/// The homotopy solver with its reusable workspaces.
#[derive(Debug, Clone, Default)]
pub struct Homotopy {
    /// Its settings.
    pub settings: HomotopySettings,
}

impl Solver for Homotopy {
    fn solve(&mut self, _problem: &Problem<'_>) -> Result<Solution> {
        Err(EngineError::Unsupported {
            solver: "homotopy",
            formulation: "anything yet",
        })
    }
}
