//! `solve(A, b, ...)`: one lasso (6), basis pursuit (4) or BPDN (5) solve of `b` over
//! `D = [A I]` (or `D = A`), with the engine's diagnostics. `A` is n × m with one atom per
//! column, as in the CLI's `solve`; a Fortran-order float64 `A` is read in place, any other
//! layout column by column.

use crate::arrays;
use crate::errors::IntoPy;
use l1place::engine::{
    ClarabelSolver, Dictionary, Formulation, Homotopy, Normalization, Problem, Solver,
};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The result of one solve: coefficients `x` (one per atom of A), innovation `e` (one per row,
/// empty without the identity block) and the solver's diagnostics.
#[pyclass(module = "l1place", name = "Solution", frozen)]
pub struct Solution {
    /// Coefficients of the columns of A (numpy array of length m).
    #[pyo3(get)]
    x: Py<PyArray1<f64>>,
    /// Coefficients of the identity block (numpy array of length n, empty without identity).
    #[pyo3(get)]
    e: Py<PyArray1<f64>>,
    /// Objective value of the problem solved.
    #[pyo3(get)]
    objective: f64,
    /// How the solve ended: "solved", "max_iterations", "degenerate", "infeasible" or
    /// "numerical_error".
    #[pyo3(get)]
    status: String,
    /// Worst violation of the lasso optimality conditions (0 when not a lasso).
    #[pyo3(get)]
    kkt_violation: f64,
    /// Homotopy breakpoints or interior-point iterations.
    #[pyo3(get)]
    steps: usize,
    /// Number of non-zero coefficients.
    #[pyo3(get)]
    active: usize,
    /// Duality gap where the solver reports one, else None.
    #[pyo3(get)]
    duality_gap: Option<f64>,
    /// Innovation share ||e||_1 / ||alpha||_1 in [0, 1].
    #[pyo3(get)]
    innovation_share: f64,
    /// Wall time of the solve in seconds.
    #[pyo3(get)]
    seconds: f64,
    /// Working-set rounds (each one certificate pass over the map).
    #[pyo3(get)]
    rounds: usize,
    /// Passes that read the whole map.
    #[pyo3(get)]
    passes: usize,
}

impl Solution {
    /// The Python view of an engine solution.
    pub fn from_engine(py: Python<'_>, solution: l1place::engine::Solution) -> PyResult<Solution> {
        Ok(Solution {
            innovation_share: solution.innovation_share(),
            status: status_name(solution.status),
            objective: solution.objective,
            kkt_violation: solution.kkt_violation,
            steps: solution.steps,
            active: solution.active,
            duality_gap: solution.duality_gap,
            seconds: solution.seconds,
            rounds: solution.rounds,
            passes: solution.passes,
            x: arrays::to_numpy1(py, solution.x).unbind(),
            e: arrays::to_numpy1(py, solution.e).unbind(),
        })
    }
}

#[pymethods]
impl Solution {
    fn __repr__(&self) -> String {
        format!(
            "Solution(status={:?}, objective={:e}, steps={}, active={}, kkt_violation={:e})",
            self.status, self.objective, self.steps, self.active, self.kkt_violation
        )
    }
}

/// A status as the CLI's JSON spells it (`solved`, `max_iterations`, ...).
pub fn status_name(status: l1place::engine::Status) -> String {
    match serde_json::to_value(status) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{status:?}"),
    }
}

/// Solve `min lam*||alpha||_1 + 1/2 ||D alpha - b||^2` (problem="lasso"), basis pursuit
/// `min ||alpha||_1 s.t. D alpha = b` (problem="bp") or BPDN
/// `min ||alpha||_1 s.t. ||D alpha - b|| <= epsilon` (problem="bpdn") with `D = [A I]`
/// (`identity=False`: `D = A`).
///
/// A is n x m, one atom per column (normalised to unit norm unless `normalize=False`, which
/// requires unit-norm columns); b has length n. `solver` is "auto" (homotopy, Clarabel for
/// basis pursuit), "homotopy" or "clarabel". Returns a `Solution`. Bad input raises
/// ValueError with the library's message. The GIL is released during the solve.
#[pyfunction]
#[pyo3(signature = (a, b, lam=0.05, identity=true, problem="lasso", epsilon=None, normalize=true, solver="auto"))]
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    lam: f64,
    identity: bool,
    problem: &str,
    epsilon: Option<f64>,
    normalize: bool,
    solver: &str,
) -> PyResult<Solution> {
    let formulation = match (problem, epsilon) {
        ("lasso", None) => Formulation::Lasso { lambda: lam },
        ("bp", None) => Formulation::BasisPursuit,
        ("bpdn", Some(epsilon)) => Formulation::Bpdn { epsilon },
        ("bpdn", None) => return Err(PyValueError::new_err("problem=\"bpdn\" needs epsilon")),
        ("lasso" | "bp", Some(_)) => {
            return Err(PyValueError::new_err(format!(
                "epsilon is the residual bound of problem=\"bpdn\", not of {problem:?}"
            )))
        }
        (other, _) => {
            return Err(PyValueError::new_err(format!(
                "problem: {other:?} is not one of lasso, bp, bpdn"
            )))
        }
    };
    let use_clarabel = match (solver, problem) {
        ("auto", "bp") | ("clarabel", _) => true,
        ("auto" | "homotopy", _) => false,
        (other, _) => {
            return Err(PyValueError::new_err(format!(
                "solver: {other:?} is not one of auto, homotopy, clarabel"
            )))
        }
    };
    let a = arrays::float64(a, "A", 2)?;
    let b = arrays::float64(b, "b", 1)?;
    let a = arrays::matrix(&a, "A")?;
    let b = arrays::slice(arrays::vector(&b, "b")?);
    let normalization = if normalize {
        Normalization::Normalize
    } else {
        Normalization::Require
    };
    let solution = py.detach(|| {
        let (rows, cols) = a.dim();
        let dictionary = match a.t().as_slice() {
            // Fortran order: A's memory is already one column after another.
            Some(data) => Dictionary::from_col_major(rows, cols, data, normalization)?,
            None => {
                let mut dictionary = Dictionary::with_capacity(rows, cols, normalization);
                for column in a.columns() {
                    dictionary.push(&arrays::slice(column))?;
                }
                dictionary
            }
        };
        let problem = Problem::new(&dictionary, &b, formulation)?.with_identity(identity);
        if use_clarabel {
            ClarabelSolver::default().solve(&problem)
        } else {
            Homotopy::default().solve(&problem)
        }
    });
    Solution::from_engine(py, solution.py()?)
}
