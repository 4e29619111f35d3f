//! Interior-point forms of (4), (5) and (6) through Clarabel, used to cross-check the homotopy
//! and to certify solutions. Every atom coefficient is split `α = u − v` with `u, v ≥ 0`
//! (`N` atoms: the `m` columns of `A`, then the `n` unit columns of `I` when present), and
//! Clarabel's standard form `min ½zᵀPz + qᵀz s.t. Gz + s = h, s ∈ K` is filled as follows:
//!
//! * lasso (6), a QP in `z = [u; v; r]` with the residual as a variable so `P` is diagonal:
//!   `min λ·1ᵀ(u + v) + ½‖r‖²  s.t.  D u − D v + r = b  (zero cone),  u, v ≥ 0`;
//! * basis pursuit (4), an LP in `z = [u; v]`:
//!   `min 1ᵀ(u + v)  s.t.  D u − D v = b  (zero cone),  u, v ≥ 0`;
//! * BPDN (5), an SOCP in `z = [u; v]`:
//!   `min 1ᵀ(u + v)  s.t.  (ε, b − D u + D v) ∈ SOC(n + 1),  u, v ≥ 0`.
//!
//! The constraint matrix is built column by column straight from the dense dictionary
//! (exact zeros skipped); the identity block contributes one entry per column, never a dense
//! n×n block. Shortcuts that need no solver: `b = 0` (any formulation) and BPDN with
//! `‖b‖₂ ≤ ε` return `α = 0` in zero steps; BPDN with `ε = 0` is solved as basis pursuit.

use super::map_access::MapAccess;
use super::{
    certificate::residual, Certificate, EngineError, Formulation, Problem, Result, Solution,
    Solver, Status,
};
use ::clarabel::algebra::CscMatrix;
use ::clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::borrow::Cow;
use std::time::Instant;

/// Clarabel's reduced ("almost solved") tolerances are this multiple of the full ones, and a
/// stalled solve is retried once with every tolerance relaxed by it.
///
/// A tight solve often stalls just short of its tolerances (e.g. an LP whose primal residual
/// stops at 2e-10); with the reduced tolerances pinned to 100× the requested ones (gap 1e-10,
/// feasibility 1e-8 with the defaults) `AlmostSolved` is still accurate and is reported as
/// [`Status::Solved`].
pub const ALMOST_FACTOR: f64 = 100.0;

/// Settings of the interior-point cross-check solver.
///
/// The defaults (gap 1e-12, feasibility 1e-10) are tight enough for cross-checking the
/// homotopy to 1e-7 relative objective and to certify the lasso KKT conditions to 1e-7 even
/// when an atom sits close to its breakpoint (the slowest coefficient to settle carries most of
/// the gap; at a gap of 1e-10 its correlation can still be 1e-6 off). Clarabel's own defaults
/// are 1e-8 on every tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct ClarabelSettings {
    /// Absolute duality-gap tolerance (Clarabel `tol_gap_abs`), in `(0, 1)`.
    pub eps_abs: f64,
    /// Relative duality-gap tolerance (Clarabel `tol_gap_rel`), in `(0, 1)`.
    pub eps_rel: f64,
    /// Primal and dual feasibility tolerance, relative to the data (Clarabel `tol_feas`), in `(0, 1)`.
    pub eps_feas: f64,
    /// Maximum number of interior-point iterations, at least 1.
    pub max_iter: u32,
    /// Wall-time limit in seconds, `> 0` (infinity for none).
    pub time_limit: f64,
    /// Print Clarabel's iteration log to stdout.
    pub verbose: bool,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        ClarabelSettings {
            eps_abs: 1e-12,
            eps_rel: 1e-12,
            eps_feas: 1e-10,
            max_iter: 200,
            time_limit: f64::INFINITY,
            verbose: false,
        }
    }
}

impl ClarabelSettings {
    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in [
            ("eps_abs", self.eps_abs),
            ("eps_rel", self.eps_rel),
            ("eps_feas", self.eps_feas),
        ] {
            if !(value > 0.0 && value < 1.0) {
                return Err(EngineError::InvalidSetting {
                    name,
                    value: value.to_string(),
                    reason: "a tolerance must lie in (0, 1)",
                });
            }
        }
        if self.max_iter == 0 {
            return Err(EngineError::InvalidSetting {
                name: "max_iter",
                value: self.max_iter.to_string(),
                reason: "at least one iteration is needed",
            });
        }
        if self.time_limit.is_nan() || self.time_limit <= 0.0 {
            return Err(EngineError::InvalidSetting {
                name: "time_limit",
                value: self.time_limit.to_string(),
                reason: "the time limit must be > 0 (infinity for none)",
            });
        }
        Ok(())
    }

    /// Clarabel settings with every tolerance scaled by `relax` (1 for the first attempt).
    fn to_clarabel(&self, relax: f64, time_limit: f64) -> DefaultSettings<f64> {
        let (gap_abs, gap_rel, feas) = (
            relax * self.eps_abs,
            relax * self.eps_rel,
            relax * self.eps_feas,
        );
        DefaultSettings {
            max_iter: self.max_iter,
            time_limit,
            verbose: self.verbose,
            tol_gap_abs: gap_abs,
            tol_gap_rel: gap_rel,
            tol_feas: feas,
            reduced_tol_gap_abs: ALMOST_FACTOR * gap_abs,
            reduced_tol_gap_rel: ALMOST_FACTOR * gap_rel,
            reduced_tol_feas: ALMOST_FACTOR * feas,
            ..DefaultSettings::default()
        }
    }
}

/// Interior-point solver for all three formulations (Clarabel, QDLDL sparse LDLᵀ).
///
/// A solve that stalls before even the reduced tolerances (Clarabel `InsufficientProgress` or
/// `NumericalError`) is repeated once with every tolerance relaxed by [`ALMOST_FACTOR`];
/// `steps` counts the iterations of both runs.
///
/// Status mapping: Clarabel `Solved` and `AlmostSolved` (met [`ALMOST_FACTOR`] × the
/// tolerances) → [`Status::Solved`]; `MaxIterations`/`MaxTime` → [`Status::MaxIterations`];
/// (almost) primal or dual infeasible → [`Status::Infeasible`], with `α = 0` and an infinite
/// objective; `NumericalError`/`InsufficientProgress`/anything else → [`Status::NumericalError`].
#[derive(Debug, Clone, Default)]
pub struct ClarabelSolver {
    /// Tolerances and limits.
    pub settings: ClarabelSettings,
}

impl ClarabelSolver {
    /// A solver with the given settings.
    pub fn new(settings: ClarabelSettings) -> Self {
        ClarabelSolver { settings }
    }
}

/// Which conic program is assembled.
#[derive(Debug, Clone, Copy)]
enum Form {
    Lasso(f64),
    BasisPursuit,
    Bpdn(f64),
}

/// The assembled conic program in Clarabel's standard form.
struct Conic {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    g: CscMatrix<f64>,
    h: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

/// The atoms of `D`: the dictionary columns taken (all of them for a [`Problem`], a listed
/// few for the polish's fallback) and whether the identity block follows them.
struct Atoms<'a> {
    n: usize,
    columns: Vec<Cow<'a, [f64]>>,
    identity: bool,
}

impl<'a> Atoms<'a> {
    fn of(problem: &Problem<'a>) -> Atoms<'a> {
        let dictionary = problem.dictionary();
        Atoms {
            n: dictionary.rows(),
            columns: (0..dictionary.cols())
                .map(|j| Cow::Borrowed(dictionary.column(j)))
                .collect(),
            identity: problem.has_identity(),
        }
    }

    fn listed(map: &'a dyn MapAccess, listed: &[usize], identity: bool) -> Atoms<'a> {
        map.prefetch(listed);
        Atoms {
            n: map.rows(),
            columns: listed.iter().map(|&j| map.column(j)).collect(),
            identity,
        }
    }

    /// Number of atoms: the columns plus n with the identity block.
    fn len(&self) -> usize {
        self.columns.len() + if self.identity { self.n } else { 0 }
    }
}

/// Builds the constraint matrix `G` for `z = [u; v; (r)]`.
///
/// Rows `d_row .. d_row + n` hold `±D` (and `+I` on `r` for the lasso); rows
/// `nn_row .. nn_row + 2N` hold `−I` on `[u; v]` (the nonnegative cone). `total_rows` is the
/// height of `G`.
fn constraint_matrix(
    atoms: &Atoms<'_>,
    d_row: usize,
    nn_row: usize,
    total_rows: usize,
    residual_block: bool,
) -> CscMatrix<f64> {
    let n = atoms.n;
    let m = atoms.columns.len();
    let count = atoms.len();
    let nnz_a: usize = (atoms.columns.iter())
        .map(|c| c.iter().filter(|v| **v != 0.0).count())
        .sum();
    let identity_nnz = if atoms.identity { n } else { 0 };
    let nnz = 2 * (nnz_a + identity_nnz + count) + if residual_block { n } else { 0 };
    let ncols = 2 * count + if residual_block { n } else { 0 };

    let mut colptr = Vec::with_capacity(ncols + 1);
    let mut rowval = Vec::with_capacity(nnz);
    let mut nzval = Vec::with_capacity(nnz);
    colptr.push(0);
    for (half, sign) in [(0usize, 1.0f64), (1, -1.0)] {
        for j in 0..count {
            if j < m {
                for (i, &a) in atoms.columns[j].iter().enumerate() {
                    if a != 0.0 {
                        rowval.push(d_row + i);
                        nzval.push(sign * a);
                    }
                }
            } else {
                rowval.push(d_row + (j - m));
                nzval.push(sign);
            }
            rowval.push(nn_row + half * count + j);
            nzval.push(-1.0);
            colptr.push(rowval.len());
        }
    }
    if residual_block {
        for i in 0..n {
            rowval.push(d_row + i);
            nzval.push(1.0);
            colptr.push(rowval.len());
        }
    }
    CscMatrix::new(total_rows, ncols, colptr, rowval, nzval)
}

fn assemble(atoms: &Atoms<'_>, b: &[f64], form: Form) -> Conic {
    let n = atoms.n;
    let atoms_len = atoms.len();
    match form {
        Form::Lasso(lambda) => {
            let dim = 2 * atoms_len + n;
            // P = diag(0, …, 0, 1, …, 1): entries only on the r block, trivially upper triangular.
            let mut colptr = vec![0; 2 * atoms_len + 1];
            colptr.extend(1..=n);
            let p = CscMatrix::new(
                dim,
                dim,
                colptr,
                (2 * atoms_len..dim).collect(),
                vec![1.0; n],
            );
            let mut q = vec![lambda; 2 * atoms_len];
            q.resize(dim, 0.0);
            let g = constraint_matrix(atoms, 0, n, n + 2 * atoms_len, true);
            let mut h = b.to_vec();
            h.resize(n + 2 * atoms_len, 0.0);
            Conic {
                p,
                q,
                g,
                h,
                cones: vec![
                    SupportedConeT::ZeroConeT(n),
                    SupportedConeT::NonnegativeConeT(2 * atoms_len),
                ],
            }
        }
        Form::BasisPursuit => {
            let dim = 2 * atoms_len;
            let g = constraint_matrix(atoms, 0, n, n + dim, false);
            let mut h = b.to_vec();
            h.resize(n + dim, 0.0);
            Conic {
                p: CscMatrix::zeros((dim, dim)),
                q: vec![1.0; dim],
                g,
                h,
                cones: vec![
                    SupportedConeT::ZeroConeT(n),
                    SupportedConeT::NonnegativeConeT(dim),
                ],
            }
        }
        Form::Bpdn(epsilon) => {
            let dim = 2 * atoms_len;
            // Row 0: s₀ = ε; rows 1..=n: s = b − D(u − v); then the nonnegative rows.
            let g = constraint_matrix(atoms, 1, n + 1, n + 1 + dim, false);
            let mut h = Vec::with_capacity(n + 1 + dim);
            h.push(epsilon);
            h.extend_from_slice(b);
            h.resize(n + 1 + dim, 0.0);
            Conic {
                p: CscMatrix::zeros((dim, dim)),
                q: vec![1.0; dim],
                g,
                h,
                cones: vec![
                    SupportedConeT::SecondOrderConeT(n + 1),
                    SupportedConeT::NonnegativeConeT(dim),
                ],
            }
        }
    }
}

/// Runs Clarabel on `conic`, and once more at tolerances relaxed by [`ALMOST_FACTOR`] when the
/// first run stalls: the solver and the iterations of both runs.
fn run_conic(
    settings: &ClarabelSettings,
    conic: &Conic,
    start: Instant,
) -> Result<(DefaultSolver<f64>, usize)> {
    let run = |relax: f64, time_limit: f64| -> Result<DefaultSolver<f64>> {
        let mut solver = DefaultSolver::new(
            &conic.p,
            &conic.q,
            &conic.g,
            &conic.h,
            &conic.cones,
            settings.to_clarabel(relax, time_limit),
        )
        .map_err(|err| EngineError::Backend(err.to_string()))?;
        solver.solve();
        Ok(solver)
    };
    let mut solver = run(1.0, settings.time_limit)?;
    let mut steps = solver.solution.iterations as usize;
    if map_status(solver.solution.status) == Status::NumericalError {
        // Stalled short of the tight tolerances: Clarabel hands back the iterate before the
        // failing step, which can be worse than earlier ones. One retry at looser tolerances.
        let remaining = settings.time_limit - start.elapsed().as_secs_f64();
        if remaining > 0.0 {
            solver = run(ALMOST_FACTOR, remaining)?;
            steps += solver.solution.iterations as usize;
        }
    }
    Ok((solver, steps))
}

/// The lasso (6) over the `listed` columns of `map` (and the identity block with `identity`)
/// as [`ClarabelSolver`]'s QP: the fallback of the homotopy's polish. Returns the listed
/// columns' active coefficients (active: above their dual slack, as [`ClarabelSolver`]
/// counts them), the innovation on its active rows and the interior-point iterations; `None`
/// when Clarabel does not end `Solved` (or rejects the data).
pub(crate) fn lasso_on_columns(
    settings: &ClarabelSettings,
    map: &dyn MapAccess,
    listed: &[usize],
    b: &[f64],
    lambda: f64,
    identity: bool,
) -> Option<QpAnswer> {
    settings.validate().ok()?;
    let atoms = Atoms::listed(map, listed, identity);
    let count = atoms.len();
    if count == 0 {
        return None;
    }
    let conic = assemble(&atoms, b, Form::Lasso(lambda));
    let (solver, steps) = run_conic(settings, &conic, Instant::now()).ok()?;
    if map_status(solver.solution.status) != Status::Solved {
        return None;
    }
    let z = &solver.solution.x;
    let alpha: Vec<f64> = (0..count).map(|j| z[j] - z[count + j]).collect();
    let n = atoms.n;
    let z_nn = &solver.solution.z[n..n + 2 * count];
    let active = active_set(&alpha, &z_nn[..count], &z_nn[count..]);
    let on = |p: usize| if active[p] { alpha[p] } else { 0.0 };
    let support = (listed.iter().enumerate())
        .filter(|&(p, _)| active[p] && alpha[p] != 0.0)
        .map(|(p, &j)| (j, alpha[p]))
        .collect();
    let e = if identity {
        (0..n).map(|i| on(listed.len() + i)).collect()
    } else {
        Vec::new()
    };
    Some(QpAnswer {
        support,
        e,
        iterations: steps,
    })
}

/// [`lasso_on_columns`]'s answer.
pub(crate) struct QpAnswer {
    /// The listed columns' active coefficients `(j, x_j)`.
    pub support: Vec<(usize, f64)>,
    /// The innovation on its active rows (length n with the identity, else empty).
    pub e: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: usize,
}

fn map_status(status: SolverStatus) -> Status {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Status::Solved,
        SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
        SolverStatus::PrimalInfeasible
        | SolverStatus::DualInfeasible
        | SolverStatus::AlmostPrimalInfeasible
        | SolverStatus::AlmostDualInfeasible => Status::Infeasible,
        _ => Status::NumericalError,
    }
}

/// Which atoms are active: `|α_j| > min(z_uj, z_vj)`, the coefficient exceeds its dual slack.
///
/// `z_u`, `z_v` are the multipliers of `u, v ≥ 0`; at the optimum `min(z_uj, z_vj)` is
/// `λ − |D_jᵀr|` (lasso) or `1 − |D_jᵀy|` (LP, SOCP), zero on the support. Interior-point
/// iterates are never exactly sparse: complementarity makes an off-support `|α_j| ≈ μ / slack`,
/// which a fixed magnitude threshold misreads when the slack is small, while comparing each
/// coefficient with its own slack separates the two sides as soon as `μ` is small.
fn active_set(alpha: &[f64], z_u: &[f64], z_v: &[f64]) -> Vec<bool> {
    alpha
        .iter()
        .zip(z_u.iter().zip(z_v))
        .map(|(a, (zu, zv))| a.abs() > zu.min(*zv))
        .collect()
}

/// The answer α = 0: a zero observation, or BPDN whose ε already covers b (`b_norm` is ‖b‖₂).
fn zero_answer(problem: &Problem<'_>, form: Form, b_norm: f64, start: Instant) -> Solution {
    let m = problem.dictionary().cols();
    let e_len = if problem.has_identity() {
        problem.dictionary().rows()
    } else {
        0
    };
    let (objective, kkt_violation) = match form {
        Form::Lasso(lambda) => {
            let zero = Certificate::lasso(problem, lambda, &vec![0.0; m], &vec![0.0; e_len]);
            (0.5 * b_norm * b_norm, zero.kkt_violation)
        }
        _ => (0.0, 0.0),
    };
    Solution {
        x: vec![0.0; m],
        e: vec![0.0; e_len],
        objective,
        status: Status::Solved,
        steps: 0,
        active: 0,
        kkt_violation,
        duality_gap: Some(0.0),
        seconds: start.elapsed().as_secs_f64(),
        warm_started: false,
        passes: 0,
        rounds: 0,
    }
}

/// The lasso objective of the interior point `(x, e)` and the KKT violation of its support
/// (`support` marks the atoms the interior point counts as active).
fn lasso_measures(
    problem: &Problem<'_>,
    lambda: f64,
    (x, e): (&[f64], &[f64]),
    support: &[bool],
    l1: f64,
) -> (f64, f64) {
    let dictionary = problem.dictionary();
    let (n, m) = (dictionary.rows(), dictionary.cols());
    let mut r = vec![0.0; n];
    residual(dictionary, problem.observation(), x, e, &mut r);
    let objective = lambda * l1 + 0.5 * r.iter().map(|v| v * v).sum::<f64>();
    let on = |(v, s): (&f64, &bool)| if *s { *v } else { 0.0 };
    let xs: Vec<f64> = x.iter().zip(&support[..m]).map(on).collect();
    let es: Vec<f64> = e.iter().zip(&support[m..]).map(on).collect();
    (
        objective,
        Certificate::lasso(problem, lambda, &xs, &es).kkt_violation,
    )
}

impl Solver for ClarabelSolver {
    /// Solves (4), (5) or (6); see the module docs for the exact conic forms.
    ///
    /// `objective` is recomputed from the returned α: `λ‖α‖₁ + ½‖b − Dα‖²` for the lasso,
    /// `‖α‖₁` otherwise. `active` counts the atoms whose `|α_j|` exceeds their dual slack
    /// (`λ − |D_jᵀr|` for the lasso, `1 − |D_jᵀy|` otherwise). For the lasso, `kkt_violation`
    /// comes from [`Certificate::lasso`] on α restricted to that support. `duality_gap` is
    /// Clarabel's absolute gap. The coefficients are returned as computed (`u − v`), tiny
    /// off-support entries (≈ μ / slack) included. Infeasible problems return `α = 0`,
    /// an infinite objective and no gap.
    fn solve(&mut self, problem: &Problem<'_>) -> Result<Solution> {
        self.settings.validate()?;
        let start = Instant::now();
        if problem.atoms() == 0 {
            return Err(EngineError::NoAtoms);
        }
        let n = problem.dictionary().rows();
        let m = problem.dictionary().cols();
        let b = problem.observation();
        let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();

        let form = match problem.formulation() {
            Formulation::Lasso { lambda } => Form::Lasso(lambda),
            Formulation::BasisPursuit => Form::BasisPursuit,
            Formulation::Bpdn { epsilon: 0.0 } => Form::BasisPursuit,
            Formulation::Bpdn { epsilon } => Form::Bpdn(epsilon),
        };
        let trivial = b_norm == 0.0 || matches!(form, Form::Bpdn(eps) if b_norm <= eps);
        if trivial {
            return Ok(zero_answer(problem, form, b_norm, start));
        }

        let conic = assemble(&Atoms::of(problem), b, form);
        let (solver, steps) = run_conic(&self.settings, &conic, start)?;
        let status = map_status(solver.solution.status);
        if status == Status::Infeasible {
            return Ok(Solution {
                objective: f64::INFINITY,
                status,
                steps,
                kkt_violation: 0.0,
                duality_gap: None,
                ..zero_answer(problem, form, 0.0, start)
            });
        }

        let atoms = problem.atoms();
        let z = &solver.solution.x;
        let alpha: Vec<f64> = (0..atoms).map(|j| z[j] - z[atoms + j]).collect();
        let nn_row = match form {
            Form::Bpdn(_) => n + 1,
            _ => n,
        };
        let z_nn = &solver.solution.z[nn_row..nn_row + 2 * atoms];
        let support = active_set(&alpha, &z_nn[..atoms], &z_nn[atoms..]);
        let active = support.iter().filter(|s| **s).count();
        let (x, e) = alpha.split_at(m);
        let (x, e) = (x.to_vec(), e.to_vec());
        let l1: f64 = alpha.iter().map(|v| v.abs()).sum();
        let gap = solver.info.gap_abs;
        let duality_gap = gap.is_finite().then_some(gap);

        let (objective, kkt_violation) = match form {
            Form::Lasso(lambda) => lasso_measures(problem, lambda, (&x, &e), &support, l1),
            _ => (l1, 0.0),
        };

        Ok(Solution {
            x,
            e,
            objective,
            status,
            steps,
            active,
            kkt_violation,
            duality_gap,
            seconds: start.elapsed().as_secs_f64(),
            warm_started: false,
            passes: 0,
            rounds: 0,
        })
    }
}
