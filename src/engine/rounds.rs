//! The pieces of one working-set round of [`super::Homotopy`]: the checks that turn a
//! formulation into the path's target, the residual and the violators outside the working set
//! after a round, the status of a certified end of path, a round's answer as the next round's
//! guess, and the certificate of a polished answer.

use super::certificate::Certificate;
use super::map_access::MapAccess;
use super::path::{Guess, PathEnd, PathOutcome, PathState, SupportSolution, Target};
use super::scan::visit_above;
use super::warm_start::{Atom, WarmStart};
use super::{check_finite, EngineError, Formulation, Result, Status};
use std::collections::HashSet;

/// The path's target for `formulation` after the checks on the observation and the atoms.
pub(super) fn checked_target(
    map: &dyn MapAccess,
    b: &[f64],
    formulation: Formulation,
    identity: bool,
) -> Result<Target> {
    if b.len() != map.rows() {
        return Err(EngineError::DimensionMismatch {
            what: "observation length",
            expected: map.rows(),
            found: b.len(),
        });
    }
    check_finite("observation", b)?;
    let target = match formulation {
        Formulation::Lasso { lambda } if lambda.is_finite() && lambda > 0.0 => {
            Target::Lambda(lambda)
        }
        Formulation::Lasso { lambda } => return Err(EngineError::InvalidLambda(lambda)),
        Formulation::Bpdn { epsilon } if epsilon.is_finite() && epsilon >= 0.0 => {
            Target::Residual(epsilon)
        }
        Formulation::Bpdn { epsilon } => return Err(EngineError::InvalidEpsilon(epsilon)),
        Formulation::BasisPursuit => {
            return Err(EngineError::Unsupported {
                solver: "homotopy",
                formulation: "basis pursuit (use clarabel)",
            })
        }
    };
    if map.cols() == 0 && !identity {
        return Err(EngineError::NoAtoms);
    }
    Ok(target)
}

/// The end of a path that a warm start or the jump took straight to the lasso's λ.
pub(super) fn reached(target: Target, iterations: usize) -> PathEnd {
    PathEnd {
        lambda: match target {
            Target::Lambda(lambda) => lambda,
            Target::Residual(_) => unreachable!("guesses are tried for lasso"),
        },
        steps: iterations,
        outcome: PathOutcome::Reached,
    }
}

/// A round's answer that passed the certificate over the map (or ended the rounds), with the
/// status the path gave it and the KKT tolerance it is judged by.
pub(super) struct RoundAnswer {
    pub(super) support: Vec<(usize, f64)>,
    pub(super) e: Vec<f64>,
    pub(super) certificate: Certificate,
    pub(super) status: Status,
    pub(super) tolerance: f64,
}

/// The polish's answer with its certificate over the whole map and its cost.
pub(super) struct Polish {
    pub(super) support: Vec<(usize, f64)>,
    pub(super) e: Vec<f64>,
    pub(super) certificate: Certificate,
    pub(super) steps: usize,
    pub(super) passes: usize,
}

/// The certificate of `(support, e)` over the whole map (one exact pass), with `c = Aᵀr`.
pub(super) fn certify(
    map: &dyn MapAccess,
    b: &[f64],
    lambda: f64,
    support: &[(usize, f64)],
    e: &[f64],
) -> (Certificate, Vec<f64>) {
    let r = residual(map, b, support, e);
    let mut c = vec![0.0; map.cols()];
    map.correlate_all(&r, &mut c);
    (Certificate::from_support(lambda, b, &r, &c, support, e), c)
}

/// A working-set round's answer as a support guess: candidate positions with signs, and the
/// clip sign of every row (that of its innovation).
pub(super) struct Prior {
    pub(super) active: Vec<usize>,
    pub(super) signs: Vec<f64>,
    pub(super) clip: Vec<f64>,
}

impl Prior {
    pub(super) fn of(support: &[(usize, f64)], e: &[f64], n: usize) -> Prior {
        let nonzero = support.iter().filter(|(_, x)| *x != 0.0);
        let (active, signs) = nonzero.map(|&(p, x)| (p, x.signum())).unzip();
        let mut clip: Vec<f64> = e
            .iter()
            .map(|v| if *v != 0.0 { v.signum() } else { 0.0 })
            .collect();
        clip.resize(n, 0.0);
        Prior {
            active,
            signs,
            clip,
        }
    }

    pub(super) fn state(&self, lambda: f64) -> PathState<'_> {
        PathState {
            active: &self.active,
            signs: &self.signs,
            clip: &self.clip,
            lambda,
        }
    }
}

/// The guess as candidate positions with signs (columns) and rows with signs.
pub(super) fn guess_atoms(guess: &WarmStart, working: &[usize], n: usize, identity: bool) -> Guess {
    let position: std::collections::HashMap<usize, usize> =
        working.iter().enumerate().map(|(p, &j)| (j, p)).collect();
    let mut columns = Vec::new();
    let mut rows = Vec::new();
    for &(atom, sign) in &guess.atoms {
        if sign == 0.0 {
            continue;
        }
        match atom {
            Atom::Column(j) => {
                if let Some(&p) = position.get(&j) {
                    columns.push((p, sign.signum()));
                }
            }
            Atom::Identity(i) if identity && i < n => rows.push((i, sign.signum())),
            Atom::Identity(_) => {}
        }
    }
    (columns, rows)
}

/// `r = b − Σ x_j a_j − e`.
pub(super) fn residual(
    map: &dyn MapAccess,
    b: &[f64],
    support: &[(usize, f64)],
    e: &[f64],
) -> Vec<f64> {
    let mut r = b.to_vec();
    for &(j, x) in support {
        for (ri, ai) in r.iter_mut().zip(map.column(j).iter()) {
            *ri -= x * ai;
        }
    }
    for (ri, ei) in r.iter_mut().zip(e) {
        *ri -= ei;
    }
    r
}

/// Columns outside the working set with `|c_j| > λ + slack`, by decreasing `|c_j|`: one scan of
/// `c`, with membership looked up only for the (few) columns above the bound.
pub(super) fn outside_violators(
    c: &[f64],
    working: &[usize],
    lambda: f64,
    slack: f64,
) -> Vec<usize> {
    let bound = lambda + slack;
    let mut violators = Vec::new();
    visit_above(c, || bound, |j, _| violators.push(j));
    if !violators.is_empty() {
        let member: HashSet<usize> = working.iter().copied().collect();
        violators.retain(|j| !member.contains(j));
        violators.sort_unstable_by(|&i, &j| c[j].abs().total_cmp(&c[i].abs()));
    }
    violators
}

/// Columns outside the working set with `|c_j| > λ + slack` among the gathered exact
/// correlations (`(j, c_j)` by increasing `j`), in the order [`outside_violators`] gives: the
/// columns it is not given are below λ.
pub(super) fn gathered_violators(
    exact: &[(usize, f64)],
    working: &[usize],
    lambda: f64,
    slack: f64,
) -> Vec<usize> {
    let bound = lambda + slack;
    let mut violators: Vec<(usize, f64)> = (exact.iter())
        .filter(|(_, c)| c.abs() > bound)
        .copied()
        .collect();
    if !violators.is_empty() {
        let member: HashSet<usize> = working.iter().copied().collect();
        violators.retain(|(j, _)| !member.contains(j));
        violators.sort_unstable_by(|(_, a), (_, b)| b.abs().total_cmp(&a.abs()));
    }
    violators.into_iter().map(|(j, _)| j).collect()
}

/// What the working-set rounds of one solve carry from one round to the next.
pub(super) struct RoundsState {
    pub(super) working: Vec<usize>,
    /// The working set's first columns whose `c0` entry is exact.
    pub(super) exact_upto: usize,
    pub(super) rounds: usize,
    pub(super) total_steps: usize,
    pub(super) passes: usize,
    pub(super) jump_allowed: bool,
    /// The previous round's answer, in candidate positions (a grown working set keeps them).
    pub(super) prior: Option<Prior>,
    pub(super) previous_residual: Option<Vec<f64>>,
    /// Whether the last round's answer is the end of a path run (which can then resume).
    pub(super) path_answered: bool,
}

impl RoundsState {
    /// The state before the first round on `working`, after `passes` passes.
    pub(super) fn new(working: Vec<usize>, passes: usize, jump_allowed: bool) -> RoundsState {
        RoundsState {
            working,
            exact_upto: 0,
            rounds: 0,
            total_steps: 0,
            passes,
            jump_allowed,
            prior: None,
            previous_residual: None,
            path_answered: false,
        }
    }
}

/// One round's answer on the working set, its support in map columns, and where it came from.
pub(super) struct RoundResult {
    pub(super) end: PathEnd,
    pub(super) answer: SupportSolution,
    pub(super) from_path: bool,
    pub(super) warm_started: bool,
}

/// A round's answer checked over the whole map.
pub(super) struct RoundCheck {
    pub(super) certificate: Certificate,
    pub(super) tolerance: f64,
    /// Columns outside the working set that violate the certificate, worst first.
    pub(super) violators: Vec<usize>,
}

/// The status of a certified end of path.
pub(super) fn status_of(
    outcome: PathOutcome,
    kkt: f64,
    tolerance: f64,
    degenerate: bool,
) -> Status {
    match outcome {
        PathOutcome::MaxSteps => Status::MaxIterations,
        PathOutcome::Stalled => Status::Degenerate,
        PathOutcome::Exhausted => Status::Infeasible,
        PathOutcome::Reached if kkt > tolerance || (degenerate && kkt > tolerance * 1e-2) => {
            Status::Degenerate
        }
        PathOutcome::Reached => Status::Solved,
    }
}
