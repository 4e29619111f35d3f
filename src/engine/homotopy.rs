//! LARS-lasso homotopy for (6) `min λ‖α‖₁ + ½‖Dα − b‖₂²` over `D = [A I]`.
//!
//! The solution path α(λ) is piecewise linear. Starting at `λ₀ = ‖Dᵀb‖∞` with α = 0, on the
//! active set S with signs s the path satisfies `D_Sᵀ(b − D_S α_S) = λ s`, so as λ decreases by
//! γ the coefficients move along `d = G_S⁻¹ s` (`G_S = D_SᵀD_S`) and every correlation
//! `c_j = D_jᵀ r` moves by `−γ a_j` with `a = Dᵀ D_S d`. A breakpoint is the first γ at which an
//! inactive `|c_j|` reaches the shrinking `λ − γ` (the atom enters) or an active coefficient
//! crosses zero (it leaves). Each step costs one dense product `Aᵀu`, one O(k·n) Gram column for
//! an entering atom (computed lazily, never an m×m Gram) and O(k²) for the Cholesky factor of
//! `G_S`, which is grown by one triangular solve on insert and repaired by Givens rotations on
//! removal. Identity atoms are never stored: their Gram entries are entries of A, their
//! correlations are the residual itself.
//!
//! Guards: a tiny Cholesky pivot means the entering atom is (numerically) dependent on S; it is
//! set aside, as scikit-learn does, and the solve is marked [`Status::Degenerate`] unless the
//! final certificate holds. Drift in the factor is detected for free from `a_S`, which must equal
//! `s`, and triggers a refactorisation. The final coefficients are recomputed exactly from
//! `α_S = G_S⁻¹(D_Sᵀb − λ s)` and certified by [`Certificate`]. BPDN (5) follows the same path
//! and stops where `‖r‖₂` first reaches ε, solving the quadratic within the last segment.
//! All workspaces live in [`Homotopy`] and are reused across solves.

use super::certificate::{correlate, Certificate};
use super::{EngineError, Formulation, Problem, Result, Solution, Solver, Status};
use std::time::Instant;

/// Settings of the homotopy solver.
#[derive(Debug, Clone, PartialEq)]
pub struct HomotopySettings {
    /// Upper bound on breakpoints before giving up with [`Status::MaxIterations`].
    pub max_steps: usize,
    /// Smallest admissible squared Cholesky pivot (relative to the atom's squared norm).
    pub pivot_tolerance: f64,
    /// Largest tolerated `max |a_S − s|` before the factor is rebuilt from scratch.
    pub drift_tolerance: f64,
    /// KKT violation (relative to `max(1, λ)`) above which a solve is not reported `Solved`.
    pub kkt_tolerance: f64,
}

impl Default for HomotopySettings {
    fn default() -> Self {
        HomotopySettings {
            max_steps: 100_000,
            pivot_tolerance: 1e-12,
            drift_tolerance: 1e-9,
            kkt_tolerance: 1e-8,
        }
    }
}

impl HomotopySettings {
    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(EngineError::InvalidSetting {
                    name,
                    value: value.to_string(),
                    reason: "must be finite and > 0",
                })
            }
        };
        if self.max_steps == 0 {
            return Err(EngineError::InvalidSetting {
                name: "max_steps",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        positive("pivot_tolerance", self.pivot_tolerance)?;
        positive("drift_tolerance", self.drift_tolerance)?;
        positive("kkt_tolerance", self.kkt_tolerance)
    }
}

/// One atom of `D = [A I]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Atom {
    /// Column `j` of the dictionary A.
    Column(usize),
    /// Column `k` of the identity block (the innovation at row k).
    Identity(usize),
}

/// A support and signs guessed from an earlier solution, tried before the cold path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WarmStart {
    /// Atoms with the signs (±1) of their coefficients.
    pub atoms: Vec<(Atom, f64)>,
}

impl WarmStart {
    /// The support and signs of a solution; `column_shift` is subtracted from column indices
    /// (columns dropped from the front of the dictionary since) and columns that fell off are
    /// skipped.
    pub fn from_solution(solution: &Solution, column_shift: usize) -> Self {
        let columns = solution.x.iter().enumerate().filter(|(_, v)| **v != 0.0);
        let columns = columns
            .filter(|(j, _)| *j >= column_shift)
            .map(|(j, v)| (Atom::Column(j - column_shift), v.signum()));
        let identity = solution.e.iter().enumerate().filter(|(_, v)| **v != 0.0);
        let identity = identity.map(|(k, v)| (Atom::Identity(k), v.signum()));
        WarmStart {
            atoms: columns.chain(identity).collect(),
        }
    }
}

/// The homotopy solver with its reusable workspaces.
#[derive(Debug, Clone, Default)]
pub struct Homotopy {
    /// Its settings.
    pub settings: HomotopySettings,
    warm: Option<WarmStart>,
    work: Workspace,
}

impl Homotopy {
    /// A solver with the given settings.
    pub fn new(settings: HomotopySettings) -> Self {
        Homotopy {
            settings,
            ..Default::default()
        }
    }

    /// Offers a support guess for the next solve only; it is verified before being used.
    pub fn warm_start(&mut self, guess: WarmStart) {
        self.warm = Some(guess);
    }
}

impl Solver for Homotopy {
    fn solve(&mut self, problem: &Problem<'_>) -> Result<Solution> {
        self.settings.validate()?;
        let started = Instant::now();
        let target = match problem.formulation() {
            Formulation::Lasso { lambda } => Target::Lambda(lambda),
            Formulation::Bpdn { epsilon } => Target::Residual(epsilon),
            Formulation::BasisPursuit => {
                return Err(EngineError::Unsupported {
                    solver: "homotopy",
                    formulation: "basis pursuit (use clarabel)",
                })
            }
        };
        if problem.atoms() == 0 {
            return Err(EngineError::NoAtoms);
        }
        let warm = self.warm.take();
        let work = &mut self.work;
        work.reset(problem);
        let mut warm_started = false;
        let mut outcome = None;
        if let (Some(guess), Target::Lambda(lambda)) = (&warm, target) {
            if work.try_support(problem, &self.settings, guess, lambda) {
                warm_started = true;
                outcome = Some(PathEnd {
                    lambda,
                    steps: 0,
                    status: Status::Solved,
                });
            } else {
                work.reset(problem);
            }
        }
        let end = match outcome {
            Some(end) => end,
            None => work.follow_path(problem, &self.settings, target),
        };
        Ok(work.finish(problem, &self.settings, end, warm_started, started))
    }
}

/// Where the path stops.
#[derive(Debug, Clone, Copy)]
enum Target {
    /// At λ = the value (lasso).
    Lambda(f64),
    /// Where ‖r‖₂ first reaches the value (BPDN).
    Residual(f64),
}

/// How the path ended.
#[derive(Debug, Clone, Copy)]
struct PathEnd {
    lambda: f64,
    steps: usize,
    status: Status,
}

/// Buffers of one solve, kept between solves to avoid reallocation.
#[derive(Debug, Clone, Default)]
struct Workspace {
    m: usize,
    n: usize,
    identity: bool,
    /// Correlations `Dᵀb` at the start of the path.
    c0: Vec<f64>,
    /// Current correlations `Dᵀr`.
    c: Vec<f64>,
    /// `Dᵀu` for the current direction.
    a: Vec<f64>,
    /// Residual `b − Dα`.
    r: Vec<f64>,
    /// `u = D_S d`.
    u: Vec<f64>,
    /// Position of each atom in the active list, or `INACTIVE`.
    position: Vec<usize>,
    /// Atoms set aside as dependent on the current active set.
    excluded: Vec<bool>,
    /// Active atom ids (0..m columns, m..m+n identity rows).
    active: Vec<usize>,
    /// Signs of the active atoms.
    signs: Vec<f64>,
    /// Coefficients of the active atoms.
    coef: Vec<f64>,
    /// Direction `G_S⁻¹ s`.
    d: Vec<f64>,
    /// Gram column of an entering atom against the active set.
    gram_column: Vec<f64>,
    /// Lower Cholesky factor of `G_S`, row-major with row stride `stride`.
    chol: Vec<f64>,
    stride: usize,
    degenerate: bool,
}

const INACTIVE: usize = usize::MAX;

impl Workspace {
    fn reset(&mut self, problem: &Problem<'_>) {
        let dictionary = problem.dictionary();
        self.m = dictionary.cols();
        self.n = dictionary.rows();
        self.identity = problem.has_identity();
        let atoms = problem.atoms();
        let b = problem.observation();
        self.c0.resize(atoms, 0.0);
        correlate(dictionary, b, &mut self.c0[..self.m]);
        if self.identity {
            self.c0[self.m..].copy_from_slice(b);
        }
        self.c.clear();
        self.c.extend_from_slice(&self.c0);
        self.a.resize(atoms, 0.0);
        self.r.clear();
        self.r.extend_from_slice(b);
        self.u.resize(self.n, 0.0);
        self.position.clear();
        self.position.resize(atoms, INACTIVE);
        self.excluded.clear();
        self.excluded.resize(atoms, false);
        self.active.clear();
        self.signs.clear();
        self.coef.clear();
        self.degenerate = false;
    }

    fn k(&self) -> usize {
        self.active.len()
    }

    /// Entry `D_iᵀ D_j` of the Gram matrix.
    fn gram(&self, dictionary: &super::Dictionary, i: usize, j: usize) -> f64 {
        let m = self.m;
        match (i < m, j < m) {
            (true, true) => dot(dictionary.column(i), dictionary.column(j)),
            (true, false) => dictionary.column(i)[j - m],
            (false, true) => dictionary.column(j)[i - m],
            (false, false) => f64::from(u8::from(i == j)),
        }
    }

    fn ensure_stride(&mut self, k: usize) {
        if k <= self.stride {
            return;
        }
        let new_stride = (k.max(8)).next_power_of_two();
        let mut chol = vec![0.0; new_stride * new_stride];
        for row in 0..self.k() {
            let old = &self.chol[row * self.stride..row * self.stride + row + 1];
            chol[row * new_stride..row * new_stride + row + 1].copy_from_slice(old);
        }
        self.chol = chol;
        self.stride = new_stride;
    }

    /// Appends atom `j` to the factor; `false` (and nothing changed) if its pivot is tiny.
    fn insert(&mut self, dictionary: &super::Dictionary, j: usize, sign: f64, tol: f64) -> bool {
        let k = self.k();
        self.ensure_stride(k + 1);
        let mut column = std::mem::take(&mut self.gram_column);
        column.clear();
        for &i in &self.active {
            column.push(self.gram(dictionary, i, j));
        }
        let diagonal = self.gram(dictionary, j, j);
        forward_substitute(&self.chol, self.stride, k, &mut column);
        let pivot2 = diagonal - dot(&column, &column);
        let accepted = pivot2 > tol * diagonal.max(1.0);
        if accepted {
            let row = k * self.stride;
            self.chol[row..row + k].copy_from_slice(&column);
            self.chol[row + k] = pivot2.sqrt();
            self.position[j] = k;
            self.active.push(j);
            self.signs.push(sign);
            self.coef.push(0.0);
        }
        self.gram_column = column;
        accepted
    }

    /// Removes the atom at active position `p`, repairing the factor with Givens rotations.
    fn remove(&mut self, p: usize) {
        let k = self.k();
        let stride = self.stride;
        for row in p..k - 1 {
            let (dst, src) = (row * stride, (row + 1) * stride);
            self.chol.copy_within(src..src + row + 2, dst);
        }
        // Rows p..k-1 now hold one entry right of the diagonal; rotate it away column by column.
        for col in p..k - 1 {
            let diag = self.chol[col * stride + col];
            let extra = self.chol[col * stride + col + 1];
            let radius = diag.hypot(extra);
            let (cos, sin) = if radius == 0.0 {
                (1.0, 0.0)
            } else {
                (diag / radius, extra / radius)
            };
            for row in col..k - 1 {
                let base = row * stride;
                let x = self.chol[base + col];
                let y = self.chol[base + col + 1];
                self.chol[base + col] = cos * x + sin * y;
                self.chol[base + col + 1] = -sin * x + cos * y;
            }
            self.chol[col * stride + col + 1] = 0.0;
        }
        let atom = self.active.remove(p);
        self.signs.remove(p);
        self.coef.remove(p);
        self.position[atom] = INACTIVE;
        for (q, &other) in self.active.iter().enumerate().skip(p) {
            self.position[other] = q;
        }
    }

    /// Rebuilds the factor of `G_S` from scratch, dropping atoms with tiny pivots.
    fn refactor(&mut self, dictionary: &super::Dictionary, tol: f64) {
        let atoms = std::mem::take(&mut self.active);
        let signs = std::mem::take(&mut self.signs);
        let coefs = std::mem::take(&mut self.coef);
        for &atom in &atoms {
            self.position[atom] = INACTIVE;
        }
        for ((atom, sign), coef) in atoms.into_iter().zip(signs).zip(coefs) {
            if self.insert(dictionary, atom, sign, tol) {
                *self.coef.last_mut().expect("just inserted") = coef;
            } else {
                self.excluded[atom] = true;
                self.degenerate = true;
            }
        }
    }

    /// `out = G_S⁻¹ rhs` through the factor.
    fn solve_gram(&self, out: &mut [f64]) {
        let k = self.k();
        forward_substitute(&self.chol, self.stride, k, out);
        backward_substitute(&self.chol, self.stride, k, out);
    }

    /// `u = D_S v` for coefficients `v` on the active set.
    fn synthesize(&mut self, dictionary: &super::Dictionary, v: &[f64]) {
        self.u.fill(0.0);
        for (&atom, &coef) in self.active.iter().zip(v) {
            if atom < self.m {
                for (ui, ai) in self.u.iter_mut().zip(dictionary.column(atom)) {
                    *ui += coef * ai;
                }
            } else {
                self.u[atom - self.m] += coef;
            }
        }
    }

    /// `a = Dᵀ u`.
    fn correlate_direction(&mut self, dictionary: &super::Dictionary) {
        correlate(dictionary, &self.u, &mut self.a[..self.m]);
        if self.identity {
            self.a[self.m..].copy_from_slice(&self.u);
        }
    }

    /// Direction for the current active set: `d`, `u = D_S d`, `a = Dᵀu`; refactors on drift.
    fn direction(&mut self, dictionary: &super::Dictionary, settings: &HomotopySettings) {
        for attempt in 0..2 {
            let mut d = std::mem::take(&mut self.d);
            d.clear();
            d.extend_from_slice(&self.signs);
            self.solve_gram(&mut d);
            self.synthesize(dictionary, &d);
            self.d = d;
            self.correlate_direction(dictionary);
            let drift = self
                .active
                .iter()
                .zip(&self.signs)
                .map(|(&atom, &s)| (self.a[atom] - s).abs())
                .fold(0.0, f64::max);
            if drift <= settings.drift_tolerance || attempt == 1 {
                return;
            }
            self.refactor(dictionary, settings.pivot_tolerance);
        }
    }

    /// Follows the path from λ₀ to the target; leaves α_S, λ and the factor in place.
    fn follow_path(
        &mut self,
        problem: &Problem<'_>,
        settings: &HomotopySettings,
        target: Target,
    ) -> PathEnd {
        let dictionary = problem.dictionary();
        let (first, lambda0) = argmax_abs(&self.c);
        let residual_reached = |r: &[f64], eps: f64| dot(r, r).sqrt() <= eps;
        let stop_now = match target {
            Target::Lambda(lambda) => lambda >= lambda0,
            Target::Residual(eps) => residual_reached(&self.r, eps),
        };
        if stop_now || lambda0 == 0.0 {
            return PathEnd {
                lambda: lambda0,
                steps: 0,
                status: Status::Solved,
            };
        }
        let mut lambda = lambda0;
        let sign = self.c[first].signum();
        if !self.insert(dictionary, first, sign, settings.pivot_tolerance) {
            self.excluded[first] = true;
            self.degenerate = true;
        }
        let mut steps = 1;
        let mut just_removed = INACTIVE;
        loop {
            if steps >= settings.max_steps {
                return PathEnd {
                    lambda,
                    steps,
                    status: Status::MaxIterations,
                };
            }
            self.direction(dictionary, settings);
            let mut gamma = match target {
                Target::Lambda(goal) => lambda - goal,
                Target::Residual(_) => lambda,
            };
            let mut event = Event::Target;
            for (p, (&coef, &dp)) in self.coef.iter().zip(&self.d).enumerate() {
                if dp != 0.0 {
                    let g = -coef / dp;
                    if g > 0.0 && g < gamma {
                        gamma = g;
                        event = Event::Leave(p);
                    }
                }
            }
            for j in 0..self.c.len() {
                if self.position[j] != INACTIVE || self.excluded[j] || j == just_removed {
                    continue;
                }
                let (cj, aj) = (self.c[j], self.a[j]);
                // γ = num/den < current γ ⇔ num < γ·den for den > 0: divide only for winners.
                for (num, den) in [(lambda - cj, 1.0 - aj), (lambda + cj, 1.0 + aj)] {
                    if den > 1e-12 && num < gamma * den {
                        gamma = num.max(0.0) / den;
                        event = Event::Enter(j);
                    }
                }
            }
            if let Target::Residual(eps) = target {
                if let Some(g) = first_crossing(&self.r, &self.u, eps) {
                    if g <= gamma {
                        gamma = g;
                        event = Event::Target;
                    }
                }
            }
            for (coef, dp) in self.coef.iter_mut().zip(&self.d) {
                *coef += gamma * dp;
            }
            for (cj, aj) in self.c.iter_mut().zip(&self.a) {
                *cj -= gamma * aj;
            }
            for (ri, ui) in self.r.iter_mut().zip(&self.u) {
                *ri -= gamma * ui;
            }
            lambda -= gamma;
            just_removed = INACTIVE;
            match event {
                Event::Target => {
                    return PathEnd {
                        lambda: lambda.max(0.0),
                        steps,
                        status: Status::Solved,
                    }
                }
                Event::Leave(p) => {
                    just_removed = self.active[p];
                    self.remove(p);
                    self.excluded.fill(false);
                }
                Event::Enter(j) => {
                    let sign = self.c[j].signum();
                    if !self.insert(dictionary, j, sign, settings.pivot_tolerance) {
                        self.excluded[j] = true;
                        self.degenerate = true;
                    }
                }
            }
            if lambda <= 0.0 {
                return PathEnd {
                    lambda: 0.0,
                    steps,
                    status: Status::Solved,
                };
            }
            steps += 1;
        }
    }

    /// Tries a guessed support at λ; true when it is certified optimal (α_S left in place).
    fn try_support(
        &mut self,
        problem: &Problem<'_>,
        settings: &HomotopySettings,
        guess: &WarmStart,
        lambda: f64,
    ) -> bool {
        let dictionary = problem.dictionary();
        for &(atom, sign) in &guess.atoms {
            let id = match atom {
                Atom::Column(j) if j < self.m => j,
                Atom::Identity(k) if self.identity && k < self.n => self.m + k,
                _ => continue,
            };
            if self.position[id] == INACTIVE && sign != 0.0 {
                self.insert(dictionary, id, sign.signum(), settings.pivot_tolerance);
            }
        }
        self.exact_coefficients(lambda);
        if self.coef.iter().zip(&self.signs).any(|(c, s)| c * s <= 0.0) {
            return false;
        }
        self.refresh_residual(dictionary, problem.observation());
        let slack = lambda * (1.0 + 1e-10);
        (0..self.c.len()).all(|j| self.position[j] != INACTIVE || self.c[j].abs() <= slack)
    }

    /// `α_S = G_S⁻¹(D_Sᵀb − λ s)`.
    fn exact_coefficients(&mut self, lambda: f64) {
        let mut coef = std::mem::take(&mut self.coef);
        for ((value, &atom), &s) in coef.iter_mut().zip(&self.active).zip(&self.signs) {
            *value = self.c0[atom] - lambda * s;
        }
        self.solve_gram(&mut coef);
        self.coef = coef;
    }

    /// Recomputes `r = b − D_S α_S` and `c = Dᵀr` exactly.
    fn refresh_residual(&mut self, dictionary: &super::Dictionary, b: &[f64]) {
        let coef = std::mem::take(&mut self.coef);
        self.synthesize(dictionary, &coef);
        self.coef = coef;
        for ((ri, ui), bi) in self.r.iter_mut().zip(&self.u).zip(b) {
            *ri = bi - ui;
        }
        correlate(dictionary, &self.r, &mut self.c[..self.m]);
        if self.identity {
            self.c[self.m..].copy_from_slice(&self.r);
        }
    }

    fn finish(
        &mut self,
        problem: &Problem<'_>,
        settings: &HomotopySettings,
        end: PathEnd,
        warm_started: bool,
        started: Instant,
    ) -> Solution {
        if !warm_started && self.k() > 0 {
            self.exact_coefficients(end.lambda);
        }
        let mut x = vec![0.0; self.m];
        let mut e = if self.identity {
            vec![0.0; self.n]
        } else {
            Vec::new()
        };
        for (&atom, &coef) in self.active.iter().zip(&self.coef) {
            if atom < self.m {
                x[atom] = coef;
            } else {
                e[atom - self.m] = coef;
            }
        }
        let certificate = Certificate::lasso(problem, end.lambda, &x, &e);
        let (objective, kkt, gap) = match problem.formulation() {
            Formulation::Lasso { .. } => (
                certificate.objective,
                certificate.kkt_violation,
                Some(certificate.duality_gap),
            ),
            _ => (
                x.iter().chain(&e).map(|v| v.abs()).sum(),
                certificate.kkt_violation,
                None,
            ),
        };
        let mut status = end.status;
        if status == Status::Solved {
            let tolerance = settings.kkt_tolerance * end.lambda.max(1.0);
            if kkt > tolerance || (self.degenerate && kkt > tolerance * 1e-2) {
                status = Status::Degenerate;
            }
        }
        Solution {
            active: self.k(),
            x,
            e,
            objective,
            status,
            steps: end.steps,
            kkt_violation: kkt,
            duality_gap: gap,
            seconds: started.elapsed().as_secs_f64(),
            warm_started,
        }
    }
}

/// What ends a path segment.
#[derive(Debug, Clone, Copy)]
enum Event {
    Target,
    Leave(usize),
    Enter(usize),
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

fn argmax_abs(values: &[f64]) -> (usize, f64) {
    values
        .iter()
        .enumerate()
        .fold((0, 0.0), |(best, max), (j, v)| {
            if v.abs() > max {
                (j, v.abs())
            } else {
                (best, max)
            }
        })
}

/// Smallest γ ≥ 0 with `‖r − γu‖₂ = ε`, if the segment crosses that sphere.
fn first_crossing(r: &[f64], u: &[f64], eps: f64) -> Option<f64> {
    let (rr, ru, uu) = (dot(r, r), dot(r, u), dot(u, u));
    if rr <= eps * eps {
        return Some(0.0);
    }
    let discriminant = ru * ru - uu * (rr - eps * eps);
    if uu == 0.0 || discriminant < 0.0 {
        return None;
    }
    let gamma = (ru - discriminant.sqrt()) / uu;
    (gamma >= 0.0).then_some(gamma)
}

/// Solves `L y = rhs` in place for the leading k×k block of the row-major factor.
fn forward_substitute(chol: &[f64], stride: usize, k: usize, rhs: &mut [f64]) {
    for i in 0..k {
        let row = &chol[i * stride..i * stride + i];
        let sum = dot(row, &rhs[..i]);
        rhs[i] = (rhs[i] - sum) / chol[i * stride + i];
    }
}

/// Solves `Lᵀ x = rhs` in place for the leading k×k block of the row-major factor.
fn backward_substitute(chol: &[f64], stride: usize, k: usize, rhs: &mut [f64]) {
    for i in (0..k).rev() {
        let xi = rhs[i] / chol[i * stride + i];
        rhs[i] = xi;
        let row = &chol[i * stride..i * stride + i];
        for (value, l) in rhs[..i].iter_mut().zip(row) {
            *value -= l * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Dictionary, Normalization};

    /// `L Lᵀ` of the factor must equal the Gram matrix of the active atoms.
    fn assert_factor_matches(work: &Workspace, dictionary: &Dictionary) {
        let k = work.k();
        for i in 0..k {
            for j in 0..=i {
                let llt: f64 = (0..=j)
                    .map(|p| work.chol[i * work.stride + p] * work.chol[j * work.stride + p])
                    .sum();
                let g = work.gram(dictionary, work.active[i], work.active[j]);
                assert!((llt - g).abs() < 1e-12, "entry ({i},{j}): {llt} vs {g}");
            }
        }
    }

    #[test]
    fn insert_and_remove_keep_the_cholesky_factor_exact() {
        let (n, m) = (6, 5);
        let data: Vec<f64> = (0..n * m)
            .map(|i| ((i * 7919) % 23) as f64 - 11.0)
            .collect();
        let dictionary = Dictionary::from_col_major(n, m, &data, Normalization::Normalize).unwrap();
        let b = vec![1.0; n];
        let problem = Problem::lasso(&dictionary, &b, 0.1).unwrap();
        let mut work = Workspace::default();
        work.reset(&problem);
        for atom in [0, 2, m + 1, 4, m + 3, 1] {
            assert!(work.insert(&dictionary, atom, 1.0, 1e-12));
            assert_factor_matches(&work, &dictionary);
        }
        for position in [2, 0, 3, 1] {
            work.remove(position);
            assert_factor_matches(&work, &dictionary);
        }
        assert_eq!(work.k(), 2);
    }

    #[test]
    fn dependent_atom_is_refused_by_the_pivot_guard() {
        let dictionary =
            Dictionary::from_col_major(2, 2, &[1.0, 0.0, 1.0, 0.0], Normalization::Require)
                .unwrap();
        let b = [1.0, 0.0];
        let problem = Problem::lasso(&dictionary, &b, 0.1).unwrap();
        let mut work = Workspace::default();
        work.reset(&problem);
        assert!(work.insert(&dictionary, 0, 1.0, 1e-12));
        assert!(!work.insert(&dictionary, 1, 1.0, 1e-12));
        assert!(!work.insert(&dictionary, 2, 1.0, 1e-12));
        assert!(work.insert(&dictionary, 3, 1.0, 1e-12));
    }
}
