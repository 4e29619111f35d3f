//! Clarabel forms of (4), (5) and (6). Placeholder until the interior-point forms land.

use super::{EngineError, Problem, Result, Solution, Solver};

/// Interior-point cross-check solver.
#[derive(Debug, Clone, Default)]
pub struct ClarabelSolver;

impl Solver for ClarabelSolver {
    fn solve(&mut self, _problem: &Problem<'_>) -> Result<Solution> {
        Err(EngineError::Unsupported {
            solver: "clarabel",
            formulation: "anything yet",
        })
    }
}
