//! The lasso homotopy over `D = [A_W I]` for a small working set `W` of dictionary columns, with
//! the identity block kept out of the factorization.
//!
//! Minimising (6) over the innovation in closed form leaves an ℓ1-penalised Huber regression in
//! x: with `z = b − A_S x_S`, every row i is either *quadratic* (`|z_i| ≤ λ`, `e_i = 0`) or
//! *clipped* (`e_i = z_i − λσ_i`, `σ_i = sign z_i`, its identity atom active). On the path the
//! active columns S satisfy `A_Sᵀ r = λ s` with `r_i = z_i` on the quadratic rows Q and
//! `r_i = λσ_i` on the clipped rows C, so as λ decreases by γ the coefficients move along
//! `d = M⁻¹(s − A_{C,S}ᵀσ_C)` with `M = A_{Q,S}ᵀA_{Q,S}`, the Schur complement of the identity
//! block in the Gram matrix of `[A_S I_C]`. The factor is k_A×k_A whatever n is: a row that
//! clips is a rank-one downdate of M, a row that returns a rank-one update, a column that
//! enters or leaves an insertion or a Givens deletion ([`Factor`]).
//!
//! Per breakpoint the work is O(n·k_A) for `v = A_S d` and the row scan, plus O(w·k_A) for the
//! correlation directions of the working set, kept as `a_W = P d + h` with
//! `P = A_{Q,W}ᵀ A_{Q,S}` and `h = A_{C,W}ᵀ σ_C` updated by the same rank-one changes. The true
//! `a_S = A_Sᵀu` is checked against `s` every step and a drift rebuilds P, h and M from scratch.
//! Columns enter as unit vectors with weights `1/‖a‖` (a weighted lasso), so dictionaries
//! whose column norms span many orders of magnitude keep a well-conditioned factor.
//! The final coefficients are recomputed exactly from the support (see
//! [`SupportPath::exact_coefficients`]) and certified over the whole map by the caller.

use super::factor::{dot, Factor};
use super::map_access::MapAccess;
use faer::{linalg::matmul::matmul, Accum, ColMut, ColRef, MatRef, Par};

/// The working set: a few dictionary columns copied out, column- and row-major.
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    n: usize,
    columns: Vec<usize>,
    col_major: Vec<f64>,
    row_major: Vec<f64>,
    /// `Â_Wᵀ b` for the unit-norm copies `â = a/‖a‖`.
    c0: Vec<f64>,
    /// `1/‖a_p‖`: the weight of candidate p in the weighted lasso on unit columns.
    weights: Vec<f64>,
}

impl Candidates {
    /// Copies columns `columns` of `map` scaled to unit norm, with their first correlations
    /// taken from `c0_full`. A column of norm ν enters the path as `â = a/ν` with weight
    /// `1/ν` (`λ‖x‖₁` on A is `λ Σ |y_j|/ν_j` on Â with `y = ν x`), which keeps the factor as
    /// well conditioned as the directions of the columns allow, whatever their norms.
    pub fn gather(&mut self, map: &dyn MapAccess, columns: &[usize], c0_full: &[f64]) {
        let n = map.rows();
        let w = columns.len();
        self.n = n;
        self.columns.clear();
        self.columns.extend_from_slice(columns);
        self.col_major.clear();
        self.c0.clear();
        self.weights.clear();
        for &j in columns {
            let column = map.column(j);
            let norm = dot(column, column).sqrt();
            let scale = if norm > 0.0 { 1.0 / norm } else { 1.0 };
            self.col_major.extend(column.iter().map(|v| v * scale));
            self.c0.push(c0_full[j] * scale);
            self.weights.push(scale);
        }
        self.row_major.resize(n * w, 0.0);
        for (p, column) in self.col_major.chunks_exact(n.max(1)).enumerate().take(w) {
            for (i, &value) in column.iter().enumerate() {
                self.row_major[i * w + p] = value;
            }
        }
    }

    /// Number of candidate columns w.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Dictionary index of candidate `p`.
    pub fn index(&self, p: usize) -> usize {
        self.columns[p]
    }

    /// Candidate `p` as a column.
    pub fn column(&self, p: usize) -> &[f64] {
        &self.col_major[p * self.n..(p + 1) * self.n]
    }

    fn row(&self, i: usize) -> &[f64] {
        let w = self.len();
        &self.row_major[i * w..(i + 1) * w]
    }

    /// `out = A_Wᵀ v`.
    fn correlate(&self, v: &[f64], out: &mut [f64]) {
        let w = self.len();
        if w == 0 {
            return;
        }
        if self.n == 0 {
            out.fill(0.0);
            return;
        }
        let a = MatRef::from_column_major_slice(&self.col_major, self.n, w);
        matmul(
            ColMut::from_slice_mut(out).as_mat_mut(),
            Accum::Replace,
            a.transpose(),
            ColRef::from_slice(v).as_mat(),
            1.0,
            Par::Seq,
        );
    }
}

/// A guessed support: candidate positions with signs, and clipped rows with their signs.
pub type Guess = (Vec<(usize, f64)>, Vec<(usize, f64)>);

/// An exact solution on the working set: `(candidate, coefficient)` pairs and the innovation.
pub type SupportSolution = (Vec<(usize, f64)>, Vec<f64>);

/// Tolerances and limits of one path.
#[derive(Debug, Clone, Copy)]
pub struct PathLimits {
    /// Breakpoints before giving up.
    pub max_steps: usize,
    /// Consecutive zero-length steps before the path is declared stalled.
    pub stall_steps: usize,
    /// Relative pivot below which an atom is set aside as dependent.
    pub pivot_tolerance: f64,
    /// Largest tolerated `max |a_S − s|` before P, h and M are rebuilt.
    pub drift_tolerance: f64,
}

/// Where the path stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// At λ = the value (lasso).
    Lambda(f64),
    /// Where ‖r‖₂ first reaches the value (BPDN).
    Residual(f64),
}

/// How a path ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathOutcome {
    /// The target was reached.
    Reached,
    /// λ reached 0 before ‖r‖₂ reached ε (BPDN infeasible on this dictionary).
    Exhausted,
    /// The step limit was hit.
    MaxSteps,
    /// Too many consecutive zero-length steps (a degenerate cycle).
    Stalled,
}

/// Where and how the path ended.
#[derive(Debug, Clone, Copy)]
pub struct PathEnd {
    /// λ at the end.
    pub lambda: f64,
    /// Breakpoints taken.
    pub steps: usize,
    /// How it ended.
    pub outcome: PathOutcome,
}

/// What ends a path segment.
#[derive(Debug, Clone, Copy)]
enum Event {
    Target,
    /// λ reaches 0 (only when the target is a residual).
    Bottom,
    Leave(usize),
    Enter(usize),
    Clip(usize),
    Unclip(usize),
}

const INACTIVE: usize = usize::MAX;
const NONE: usize = usize::MAX;

/// The homotopy's state on one working set; buffers are reused across solves.
#[derive(Debug, Clone, Default)]
pub struct SupportPath {
    identity: bool,
    n: usize,
    w: usize,
    lambda: f64,
    /// Active candidates (positions in W), their signs and coefficients.
    active: Vec<usize>,
    signs: Vec<f64>,
    coef: Vec<f64>,
    position: Vec<usize>,
    excluded: Vec<bool>,
    /// Per row: 0 when quadratic, σ = ±1 when clipped.
    clip: Vec<f64>,
    row_excluded: Vec<bool>,
    /// `z = b − A_S x_S`.
    z: Vec<f64>,
    /// `v = A_S d`.
    v: Vec<f64>,
    /// `u = D_S (d, d_e)`: v on quadratic rows, σ on clipped rows.
    u: Vec<f64>,
    /// `c = A_Wᵀ r`.
    c: Vec<f64>,
    /// `a = A_Wᵀ u`.
    a: Vec<f64>,
    /// `P = A_{Q,W}ᵀ A_{Q,S}`, column q (length w) for active position q.
    p: Vec<f64>,
    /// `h = A_{C,W}ᵀ σ_C`.
    h: Vec<f64>,
    factor: Factor,
    d: Vec<f64>,
    scratch: Vec<f64>,
    column: Vec<f64>,
    /// Whether an atom or row was set aside as dependent.
    pub degenerate: bool,
}

impl SupportPath {
    /// Resets to α = 0 for observation `b` on the candidates.
    pub fn reset(&mut self, candidates: &Candidates, b: &[f64], identity: bool) {
        let (n, w) = (b.len(), candidates.len());
        self.identity = identity;
        self.n = n;
        self.w = w;
        self.active.clear();
        self.signs.clear();
        self.coef.clear();
        self.position.clear();
        self.position.resize(w, INACTIVE);
        self.excluded.clear();
        self.excluded.resize(w, false);
        self.clip.clear();
        self.clip.resize(n, 0.0);
        self.row_excluded.clear();
        self.row_excluded.resize(n, false);
        self.z.clear();
        self.z.extend_from_slice(b);
        self.v.clear();
        self.v.resize(n, 0.0);
        self.u.clear();
        self.u.resize(n, 0.0);
        self.c.clear();
        self.c.extend_from_slice(&candidates.c0);
        self.a.clear();
        self.a.resize(w, 0.0);
        self.p.clear();
        self.h.clear();
        self.h.resize(w, 0.0);
        self.factor.clear();
        self.degenerate = false;
    }

    /// `λ₀ = ‖D_Wᵀb‖∞` of the freshly reset path.
    pub fn lambda0(&self, candidates: &Candidates) -> f64 {
        let columns = self
            .c
            .iter()
            .zip(&candidates.weights)
            .fold(0.0f64, |m, (c, w)| m.max(c.abs() / w));
        let rows = if self.identity {
            self.z.iter().fold(0.0f64, |m, z| m.max(z.abs()))
        } else {
            0.0
        };
        columns.max(rows)
    }

    /// Follows the path from `λ₀` down to the target.
    pub fn run(&mut self, candidates: &Candidates, target: Target, limits: &PathLimits) -> PathEnd {
        let lambda0 = self.lambda0(candidates);
        self.lambda = lambda0;
        let at_start = match target {
            Target::Lambda(goal) => goal >= lambda0,
            Target::Residual(eps) => dot(&self.z, &self.z) <= eps * eps,
        };
        if at_start || lambda0 == 0.0 {
            let outcome = if lambda0 == 0.0 && !at_start {
                PathOutcome::Exhausted
            } else {
                PathOutcome::Reached
            };
            return self.end(0, outcome);
        }
        let mut steps = 0;
        let mut stalled = 0;
        let (mut left_column, mut changed_row) = (NONE, NONE);
        loop {
            if steps >= limits.max_steps {
                return self.end(steps, PathOutcome::MaxSteps);
            }
            self.direction(candidates, limits);
            let (gamma, event) =
                self.step_length(&candidates.weights, target, left_column, changed_row);
            self.advance(gamma);
            stalled = if gamma <= 1e-15 * lambda0 {
                stalled + 1
            } else {
                0
            };
            if stalled > limits.stall_steps {
                return self.end(steps, PathOutcome::Stalled);
            }
            steps += 1;
            (left_column, changed_row) = (NONE, NONE);
            match event {
                Event::Target => return self.end(steps, PathOutcome::Reached),
                Event::Bottom => {
                    self.lambda = 0.0;
                    let r = self.residual();
                    let reached = match target {
                        Target::Residual(eps) => dot(&r, &r).sqrt() <= eps * (1.0 + 1e-9) + 1e-14,
                        Target::Lambda(_) => true,
                    };
                    let outcome = if reached {
                        PathOutcome::Reached
                    } else {
                        PathOutcome::Exhausted
                    };
                    return self.end(steps, outcome);
                }
                Event::Leave(q) => {
                    left_column = self.active[q];
                    self.leave(q);
                }
                Event::Enter(t) => self.enter(candidates, t, limits.pivot_tolerance),
                Event::Clip(i) => {
                    changed_row = i;
                    self.clip_row(candidates, i, limits.pivot_tolerance);
                }
                Event::Unclip(i) => {
                    changed_row = i;
                    self.unclip_row(candidates, i);
                }
            }
            if self.lambda <= 0.0 {
                self.lambda = 0.0;
                let outcome = match target {
                    Target::Lambda(_) => PathOutcome::Reached,
                    Target::Residual(_) => PathOutcome::Exhausted,
                };
                return self.end(steps, outcome);
            }
        }
    }

    fn end(&self, steps: usize, outcome: PathOutcome) -> PathEnd {
        PathEnd {
            lambda: self.lambda.max(0.0),
            steps,
            outcome,
        }
    }

    /// `d = M⁻¹(s − h_S)`, `v = A_S d`, `u`, `a = P d + h`; rebuilds on drift.
    fn direction(&mut self, candidates: &Candidates, limits: &PathLimits) {
        for attempt in 0..2 {
            let k = self.active.len();
            self.d.clear();
            for q in 0..k {
                let t = self.active[q];
                self.d
                    .push(candidates.weights[t] * self.signs[q] - self.h[t]);
            }
            self.factor.solve(&mut self.d);
            self.v.fill(0.0);
            for (&t, &dq) in self.active.iter().zip(&self.d) {
                for (vi, ai) in self.v.iter_mut().zip(candidates.column(t)) {
                    *vi += dq * ai;
                }
            }
            for ((ui, &vi), &sigma) in self.u.iter_mut().zip(&self.v).zip(&self.clip) {
                *ui = if sigma != 0.0 { sigma } else { vi };
            }
            self.a.copy_from_slice(&self.h);
            for (q, &dq) in self.d.iter().enumerate() {
                let column = &self.p[q * self.w..(q + 1) * self.w];
                for (at, pt) in self.a.iter_mut().zip(column) {
                    *at += dq * pt;
                }
            }
            let drift = self
                .active
                .iter()
                .zip(&self.signs)
                .map(|(&t, s)| {
                    (dot(candidates.column(t), &self.u) - candidates.weights[t] * s).abs()
                })
                .fold(0.0f64, f64::max);
            if drift <= limits.drift_tolerance || attempt == 1 {
                return;
            }
            self.rebuild(candidates, limits.pivot_tolerance);
        }
    }

    /// The first event along the current direction and its step γ.
    #[allow(clippy::needless_range_loop)] // candidates are read across five parallel arrays
    fn step_length(
        &self,
        weights: &[f64],
        target: Target,
        left_column: usize,
        changed_row: usize,
    ) -> (f64, Event) {
        let lambda = self.lambda;
        let (mut gamma, mut event) = match target {
            Target::Lambda(goal) => (lambda - goal, Event::Target),
            Target::Residual(_) => (lambda, Event::Bottom),
        };
        for (q, (&coef, &dq)) in self.coef.iter().zip(&self.d).enumerate() {
            if dq != 0.0 {
                let g = -coef / dq;
                if g > 0.0 && g < gamma {
                    gamma = g;
                    event = Event::Leave(q);
                }
            }
        }
        for t in 0..self.w {
            if self.position[t] != INACTIVE || self.excluded[t] || t == left_column {
                continue;
            }
            let (ct, at, wt) = (self.c[t], self.a[t], weights[t]);
            // |c − γa| = w(λ − γ). γ = num/den < γ ⇔ num < γ·den for den > 0.
            for (num, den) in [(wt * lambda - ct, wt - at), (wt * lambda + ct, wt + at)] {
                if den > 1e-12 * wt && num < gamma * den {
                    gamma = num.max(0.0) / den;
                    event = Event::Enter(t);
                }
            }
        }
        if self.identity {
            for i in 0..self.n {
                if i == changed_row || self.row_excluded[i] {
                    continue;
                }
                let (zi, vi, sigma) = (self.z[i], self.v[i], self.clip[i]);
                if sigma == 0.0 {
                    for (num, den) in [(lambda - zi, 1.0 - vi), (lambda + zi, 1.0 + vi)] {
                        if den > 1e-12 && num < gamma * den {
                            gamma = num.max(0.0) / den;
                            event = Event::Clip(i);
                        }
                    }
                } else {
                    // e_i = z_i − λσ_i reaches 0: σ(z − γv) = λ − γ.
                    let (num, den) = (sigma * zi - lambda, sigma * vi - 1.0);
                    if den > 1e-12 && num < gamma * den {
                        gamma = num.max(0.0) / den;
                        event = Event::Unclip(i);
                    }
                }
            }
        }
        if let Target::Residual(eps) = target {
            let r = self.residual();
            if let Some(g) = first_crossing(&r, &self.u, eps) {
                if g <= gamma {
                    gamma = g;
                    event = Event::Target;
                }
            }
        }
        (gamma, event)
    }

    /// The residual `r`: z on quadratic rows, λσ on clipped rows.
    pub fn residual(&self) -> Vec<f64> {
        self.z
            .iter()
            .zip(&self.clip)
            .map(|(&z, &s)| if s != 0.0 { self.lambda * s } else { z })
            .collect()
    }

    fn advance(&mut self, gamma: f64) {
        for (coef, dq) in self.coef.iter_mut().zip(&self.d) {
            *coef += gamma * dq;
        }
        for (zi, vi) in self.z.iter_mut().zip(&self.v) {
            *zi -= gamma * vi;
        }
        for (ct, at) in self.c.iter_mut().zip(&self.a) {
            *ct -= gamma * at;
        }
        self.lambda -= gamma;
    }

    /// Adds candidate t to the active set (or sets it aside when dependent).
    fn enter(&mut self, candidates: &Candidates, t: usize, tolerance: f64) {
        let sign = self.c[t].signum();
        let mut masked = std::mem::take(&mut self.scratch);
        masked.clear();
        masked.extend(candidates.column(t).iter().zip(&self.clip).map(|(&a, &s)| {
            if s != 0.0 {
                0.0
            } else {
                a
            }
        }));
        let mut column = std::mem::take(&mut self.column);
        column.resize(self.w, 0.0);
        candidates.correlate(&masked, &mut column);
        self.scratch = masked;
        let mut gram: Vec<f64> = self.active.iter().map(|&s| column[s]).collect();
        if self.factor.insert(&mut gram, column[t], tolerance) {
            self.p.extend_from_slice(&column);
            self.position[t] = self.active.len();
            self.active.push(t);
            self.signs.push(sign);
            self.coef.push(0.0);
        } else {
            self.excluded[t] = true;
            self.degenerate = true;
        }
        self.column = column;
    }

    /// Drops the active column at position q.
    fn leave(&mut self, q: usize) {
        self.factor.remove(q);
        self.p.drain(q * self.w..(q + 1) * self.w);
        let t = self.active.remove(q);
        self.signs.remove(q);
        self.coef.remove(q);
        self.position[t] = INACTIVE;
        for (pos, &other) in self.active.iter().enumerate().skip(q) {
            self.position[other] = pos;
        }
        self.excluded.fill(false);
        self.row_excluded.fill(false);
    }

    /// `row[S]` in the reusable column buffer (hand it back to `self.column` after use), so a
    /// row event allocates nothing.
    fn active_entries(&mut self, row: &[f64]) -> Vec<f64> {
        let mut x = std::mem::take(&mut self.column);
        x.clear();
        x.extend(self.active.iter().map(|&t| row[t]));
        x
    }

    /// Row i becomes clipped: its identity atom enters.
    fn clip_row(&mut self, candidates: &Candidates, i: usize, tolerance: f64) {
        let sigma = self.z[i].signum();
        let row = candidates.row(i);
        let mut x = self.active_entries(row);
        let accepted = self.factor.downdate(&mut x, tolerance);
        self.column = x;
        if !accepted {
            self.row_excluded[i] = true;
            self.degenerate = true;
            return;
        }
        self.rank_one(row, -1.0);
        for (ht, rt) in self.h.iter_mut().zip(row) {
            *ht += sigma * rt;
        }
        self.clip[i] = if sigma == 0.0 { 1.0 } else { sigma };
    }

    /// Row i returns to the quadratic part: its identity atom leaves.
    fn unclip_row(&mut self, candidates: &Candidates, i: usize) {
        let sigma = self.clip[i];
        let row = candidates.row(i);
        let mut x = self.active_entries(row);
        self.factor.update(&mut x);
        self.column = x;
        self.rank_one(row, 1.0);
        for (ht, rt) in self.h.iter_mut().zip(row) {
            *ht -= sigma * rt;
        }
        self.clip[i] = 0.0;
        self.excluded.fill(false);
        self.row_excluded.fill(false);
    }

    /// `P ← P + sign · row_W row_Sᵀ`.
    fn rank_one(&mut self, row: &[f64], sign: f64) {
        for (q, &t) in self.active.iter().enumerate() {
            let scale = sign * row[t];
            let column = &mut self.p[q * self.w..(q + 1) * self.w];
            for (pt, rt) in column.iter_mut().zip(row) {
                *pt += scale * rt;
            }
        }
    }

    /// Recomputes P, h and the factor of M from the data; dependent atoms are set aside.
    fn rebuild(&mut self, candidates: &Candidates, tolerance: f64) {
        let sigma = self.clip.clone();
        candidates.correlate(&sigma, &mut self.h);
        let active = std::mem::take(&mut self.active);
        let signs = std::mem::take(&mut self.signs);
        let coefs = std::mem::take(&mut self.coef);
        self.p.clear();
        self.factor.clear();
        for &t in &active {
            self.position[t] = INACTIVE;
        }
        for ((t, sign), coef) in active.into_iter().zip(signs).zip(coefs) {
            self.enter(candidates, t, tolerance);
            if self.position[t] != INACTIVE {
                *self.signs.last_mut().expect("just entered") = sign;
                *self.coef.last_mut().expect("just entered") = coef;
            }
        }
    }

    /// Sets the coefficients to the exact `x_S = M⁻¹(A_{Q,S}ᵀb_Q − λ(s − A_{C,S}ᵀσ_C))` at the
    /// path's λ after a fresh factorization, and returns `(candidate, coefficient)` pairs and
    /// the innovation `e` (`z − λσ` on clipped rows, 0 elsewhere).
    pub fn exact_coefficients(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        tolerance: f64,
    ) -> SupportSolution {
        self.rebuild(candidates, tolerance);
        let lambda = self.lambda;
        let masked: Vec<f64> = b
            .iter()
            .zip(&self.clip)
            .map(|(&bi, &s)| if s != 0.0 { 0.0 } else { bi })
            .collect();
        let mut coef: Vec<f64> = self
            .active
            .iter()
            .zip(&self.signs)
            .map(|(&t, &s)| {
                dot(candidates.column(t), &masked)
                    - lambda * (candidates.weights[t] * s - self.h[t])
            })
            .collect();
        self.factor.solve(&mut coef);
        self.z.copy_from_slice(b);
        for (&t, &x) in self.active.iter().zip(&coef) {
            for (zi, ai) in self.z.iter_mut().zip(candidates.column(t)) {
                *zi -= x * ai;
            }
        }
        self.coef = coef;
        let e = if self.identity {
            self.z
                .iter()
                .zip(&self.clip)
                .map(|(&z, &s)| if s != 0.0 { z - lambda * s } else { 0.0 })
                .collect()
        } else {
            Vec::new()
        };
        let support = self
            .active
            .iter()
            .zip(&self.coef)
            .map(|(&t, &y)| (t, y * candidates.weights[t]))
            .collect();
        (support, e)
    }

    /// Sets the active set to a guess (candidate positions and rows with signs) at λ and
    /// returns its exact solution when it satisfies the optimality conditions on the working
    /// set; `None` (state undefined until the next reset) otherwise.
    pub fn try_guess(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        lambda: f64,
        guess: &Guess,
        tolerance: f64,
    ) -> Option<SupportSolution> {
        let (columns, rows) = guess;
        self.lambda = lambda;
        for &(i, sigma) in rows {
            self.clip[i] = sigma;
        }
        for &(t, sign) in columns {
            if self.position[t] == INACTIVE {
                self.position[t] = self.active.len();
                self.active.push(t);
                self.signs.push(sign);
                self.coef.push(0.0);
            }
        }
        let wanted = self.active.len();
        let (support, e) = self.exact_coefficients(candidates, b, tolerance);
        let slack = lambda * 1e-10;
        let signs_hold = self.active.len() == wanted
            && self.coef.iter().zip(&self.signs).all(|(c, s)| c * s > 0.0);
        let rows_hold = self.z.iter().zip(&self.clip).all(|(&z, &s)| {
            if s != 0.0 {
                s * z >= lambda - slack
            } else {
                z.abs() <= lambda + slack
            }
        });
        if !(signs_hold && rows_hold) {
            return None;
        }
        let r = self.residual();
        candidates.correlate(&r, &mut self.c);
        let columns_hold = (0..self.w).all(|t| {
            let bound = candidates.weights[t] * (lambda + slack);
            self.position[t] != INACTIVE || self.c[t].abs() <= bound
        });
        columns_hold.then_some((support, e))
    }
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
