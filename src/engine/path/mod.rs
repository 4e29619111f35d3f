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

mod candidates;
mod checkpoints;
mod rows;
#[cfg(test)]
mod tests;
mod warm;

pub use self::candidates::Candidates;
pub use self::checkpoints::PathCheckpoints;
pub(super) use self::rows::innovation;
use self::rows::{first_crossing, residual_values, row_step, scan_rows_body};
use super::dense::{gram, times, transpose_gram, transpose_times};
use super::factor::Factor;
use super::kernels::dot;
pub use super::trail::Guess;
use super::trail::{Change, Trail};

/// An exact solution on the working set: `(candidate, coefficient)` pairs and the innovation.
pub type SupportSolution = (Vec<(usize, f64)>, Vec<f64>);

/// Where a path stands: its active candidates with their signs, the rows' clip signs and λ.
#[derive(Debug, Clone, Copy)]
pub struct PathState<'a> {
    /// Active candidate positions.
    pub active: &'a [usize],
    /// Their signs.
    pub signs: &'a [f64],
    /// Per row: 0 when quadratic, σ when clipped.
    pub clip: &'a [f64],
    /// λ at this point of the path.
    pub lambda: f64,
}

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
    /// The active candidates' columns, contiguous (n × k, column-major), for `A_S d` and
    /// `A_Sᵀu` as vectorised products.
    active_columns: Vec<f64>,
    /// `A_Sᵀu`, the drift check's product.
    a_active: Vec<f64>,
    signs: Vec<f64>,
    coef: Vec<f64>,
    position: Vec<usize>,
    excluded: Vec<bool>,
    /// Per row: 0 when quadratic, σ = ±1 when clipped.
    clip: Vec<f64>,
    /// Per row: 0, or ∞ when it was set aside as dependent.
    row_penalty: Vec<f64>,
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
    /// The breakpoints of the last run, for a grown working set to resume from.
    trail: Trail,
    /// Whether P and h are out of date (after a rebuild of the factor alone).
    stale: bool,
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
        self.active_columns.clear();
        self.signs.clear();
        self.coef.clear();
        self.position.clear();
        self.position.resize(w, INACTIVE);
        self.excluded.clear();
        self.excluded.resize(w, false);
        self.clip.clear();
        self.clip.resize(n, 0.0);
        self.row_penalty.clear();
        self.row_penalty.resize(n, 0.0);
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
        self.stale = false;
        self.degenerate = false;
    }

    /// The path's current point.
    pub fn state(&self) -> PathState<'_> {
        PathState {
            active: &self.active,
            signs: &self.signs,
            clip: &self.clip,
            lambda: self.lambda,
        }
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
        self.run_dispatch(candidates, target, limits, true)
    }

    /// Continues the path from where [`SupportPath::resume`] put it down to the target.
    pub fn run_resumed(
        &mut self,
        candidates: &Candidates,
        target: Target,
        limits: &PathLimits,
    ) -> PathEnd {
        self.run_dispatch(candidates, target, limits, false)
    }

    fn run_dispatch(
        &mut self,
        candidates: &Candidates,
        target: Target,
        limits: &PathLimits,
        from_top: bool,
    ) -> PathEnd {
        #[cfg(target_arch = "x86_64")]
        {
            if super::kernels::has_avx2_fma() {
                // SAFETY: the CPU was just checked to support the features the function enables.
                return unsafe { self.run_avx2(candidates, target, limits, from_top) };
            }
        }
        self.run_body(candidates, target, limits, from_top)
    }

    /// [`SupportPath::run`] with the per-breakpoint loops (inlined into it) compiled for AVX2
    /// and FMA: the O(n) row work of each breakpoint in four lanes instead of two.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(
        &mut self,
        candidates: &Candidates,
        target: Target,
        limits: &PathLimits,
        from_top: bool,
    ) -> PathEnd {
        self.run_body(candidates, target, limits, from_top)
    }

    /// The path loop: direction, step length, advance, event, until the target; from `λ₀`
    /// (`from_top`) or from the current point.
    #[inline(always)]
    fn run_body(
        &mut self,
        candidates: &Candidates,
        target: Target,
        limits: &PathLimits,
        from_top: bool,
    ) -> PathEnd {
        let lambda0 = if from_top {
            self.lambda0(candidates)
        } else {
            self.lambda
        };
        if from_top {
            self.lambda = lambda0;
            let r = residual_values(&self.z, &self.clip, lambda0);
            self.trail.start(&candidates.columns, lambda0, r);
        }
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
            let change = self.apply(candidates, event, limits);
            (left_column, changed_row) = match (event, change) {
                (_, Change::Leave(j)) => (j, NONE),
                (Event::Clip(i) | Event::Unclip(i), _) => (NONE, i),
                _ => (NONE, NONE),
            };
            if self.degenerate {
                self.trail.invalidate();
            }
            let r = residual_values(&self.z, &self.clip, self.lambda.max(0.0));
            self.trail.push(self.lambda.max(0.0), change, r);
            if let Some(outcome) = self.stop(event, target) {
                return self.end(steps, outcome);
            }
        }
    }

    /// Carries out a breakpoint's event on the active set and the rows; returns the change
    /// for the trail.
    fn apply(&mut self, candidates: &Candidates, event: Event, limits: &PathLimits) -> Change {
        match event {
            Event::Target | Event::Bottom => Change::Start,
            Event::Leave(q) => {
                let left_column = self.active[q];
                self.leave(q);
                Change::Leave(left_column)
            }
            Event::Enter(t) => {
                self.enter(candidates, t, limits.pivot_tolerance);
                match self.position[t] {
                    INACTIVE => Change::Start,
                    q => Change::Enter(t, self.signs[q]),
                }
            }
            Event::Clip(i) => {
                self.clip_row(candidates, i, limits.pivot_tolerance);
                Change::Clip(i, self.clip[i])
            }
            Event::Unclip(i) => {
                self.unclip_row(candidates, i);
                Change::Unclip(i)
            }
        }
    }

    /// How the path ends after a breakpoint's event, or `None` when it goes on.
    fn stop(&mut self, event: Event, target: Target) -> Option<PathOutcome> {
        match event {
            Event::Target => return Some(PathOutcome::Reached),
            Event::Bottom => {
                self.lambda = 0.0;
                let r = self.residual();
                let reached = match target {
                    Target::Residual(eps) => dot(&r, &r).sqrt() <= eps * (1.0 + 1e-9) + 1e-14,
                    Target::Lambda(_) => true,
                };
                return Some(if reached {
                    PathOutcome::Reached
                } else {
                    PathOutcome::Exhausted
                });
            }
            _ => {}
        }
        if self.lambda <= 0.0 {
            self.lambda = 0.0;
            return Some(match target {
                Target::Lambda(_) => PathOutcome::Reached,
                Target::Residual(_) => PathOutcome::Exhausted,
            });
        }
        None
    }

    fn end(&self, steps: usize, outcome: PathOutcome) -> PathEnd {
        PathEnd {
            lambda: self.lambda.max(0.0),
            steps,
            outcome,
        }
    }

    /// `d = M⁻¹(s − h_S)`, `v = A_S d`, `u`, `a = P d + h`; rebuilds on drift.
    #[inline(always)]
    fn direction(&mut self, candidates: &Candidates, limits: &PathLimits) {
        if self.stale {
            self.rebuild(candidates, limits.pivot_tolerance, true);
        }
        for attempt in 0..2 {
            let k = self.active.len();
            self.d.clear();
            for q in 0..k {
                let t = self.active[q];
                self.d
                    .push(candidates.weights[t] * self.signs[q] - self.h[t]);
            }
            self.factor.solve(&mut self.d);
            times(&self.active_columns, self.n, &self.d, &mut self.v);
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
            self.a_active.resize(k, 0.0);
            transpose_times(&self.active_columns, self.n, &self.u, &mut self.a_active);
            let drift = self
                .active
                .iter()
                .zip(&self.signs)
                .zip(&self.a_active)
                .map(|((&t, s), a)| (a - candidates.weights[t] * s).abs())
                .fold(0.0f64, f64::max);
            if drift <= limits.drift_tolerance || attempt == 1 {
                return;
            }
            self.rebuild(candidates, limits.pivot_tolerance, true);
        }
    }

    /// The first event along the current direction and its step γ.
    #[allow(clippy::needless_range_loop)] // candidates are read across five parallel arrays
    #[inline(always)]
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
            let (row_gamma, row) = self.first_row_event(changed_row);
            if row_gamma < gamma {
                gamma = row_gamma;
                event = if self.clip[row] == 0.0 {
                    Event::Clip(row)
                } else {
                    Event::Unclip(row)
                };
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

    /// The smallest step at which a row changes side (a quadratic row's `|z_i − γv_i|` reaches
    /// `λ − γ`, or a clipped row's innovation reaches 0) and that row, skipping `changed_row`
    /// and rows set aside; `(∞, NONE)` when none does. Each row's step is computed without
    /// branches, [`rows::ROW_LANES`] rows at a time with a running minimum per lane, so the scan
    /// vectorises.
    #[inline(always)]
    fn first_row_event(&self, changed_row: usize) -> (f64, usize) {
        let choice = scan_rows_body(self.lambda, &self.z, &self.v, &self.clip, &self.row_penalty);
        if choice.1 != NONE && choice.1 == changed_row {
            // The row that just changed side may not change back at once: look again without it.
            return self.first_row_event_without(changed_row);
        }
        choice
    }

    /// [`SupportPath::first_row_event`] with one more row left out (rare: only when the row
    /// that just changed side is the first to change again).
    fn first_row_event_without(&self, skipped: usize) -> (f64, usize) {
        let lambda = self.lambda;
        let mut choice = (f64::INFINITY, NONE);
        for i in (0..self.n).filter(|&i| i != skipped) {
            let g = row_step(lambda, self.z[i], self.v[i], self.clip[i]) + self.row_penalty[i];
            if g < choice.0 {
                choice = (g, i);
            }
        }
        choice
    }

    /// The residual `r`: z on quadratic rows, λσ on clipped rows.
    pub fn residual(&self) -> Vec<f64> {
        residual_values(&self.z, &self.clip, self.lambda).collect()
    }

    #[inline(always)]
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
            self.active_columns.extend_from_slice(candidates.column(t));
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
        self.active_columns.drain(q * self.n..(q + 1) * self.n);
        let t = self.active.remove(q);
        self.signs.remove(q);
        self.coef.remove(q);
        self.position[t] = INACTIVE;
        for (pos, &other) in self.active.iter().enumerate().skip(q) {
            self.position[other] = pos;
        }
        self.excluded.fill(false);
        self.row_penalty.fill(0.0);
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
    #[inline(always)]
    fn clip_row(&mut self, candidates: &Candidates, i: usize, tolerance: f64) {
        let sigma = self.z[i].signum();
        let row = candidates.row(i);
        let mut x = self.active_entries(row);
        let accepted = self.factor.downdate(&mut x, tolerance);
        self.column = x;
        if !accepted {
            self.row_penalty[i] = f64::INFINITY;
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
    #[inline(always)]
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
        self.row_penalty.fill(0.0);
    }

    /// `P ← P + sign · row_W row_Sᵀ`.
    #[inline(always)]
    fn rank_one(&mut self, row: &[f64], sign: f64) {
        for (q, &t) in self.active.iter().enumerate() {
            let scale = sign * row[t];
            let column = &mut self.p[q * self.w..(q + 1) * self.w];
            for (pt, rt) in column.iter_mut().zip(row) {
                *pt += scale * rt;
            }
        }
    }

    /// Recomputes P, h and the factor of M from the data; dependent atoms are set aside. The
    /// correlations of the active columns (clipped rows masked) with the working set are one
    /// matrix product, and the factor is built from it by insertions in the active order.
    /// Without `directions` only M and the active entries of h are rebuilt (k × k instead of
    /// w × k products), and the next direction rebuilds the rest first.
    fn rebuild(&mut self, candidates: &Candidates, tolerance: f64, directions: bool) {
        let (n, w) = (self.n, self.w);
        let active = std::mem::take(&mut self.active);
        let signs = std::mem::take(&mut self.signs);
        let coefs = std::mem::take(&mut self.coef);
        let k = active.len();
        let mut masked = std::mem::take(&mut self.scratch);
        masked.clear();
        for &t in &active {
            let column = candidates.column(t).iter().zip(&self.clip);
            masked.extend(column.map(|(&a, &s)| if s != 0.0 { 0.0 } else { a }));
        }
        let mut products = std::mem::take(&mut self.column);
        if directions {
            candidates.correlate(&self.clip, &mut self.h);
            products.resize(w * k, 0.0);
            transpose_gram(&candidates.col_major, &masked, n, w, k, &mut products);
        } else {
            for &t in &active {
                self.h[t] = dot(candidates.column(t), &self.clip);
            }
            products.resize(k * k, 0.0);
            gram(&masked, &masked, n, k, &mut products);
        }
        self.scratch = masked;
        self.stale = !directions;
        self.p.clear();
        self.active_columns.clear();
        self.factor.clear();
        for &t in &active {
            self.position[t] = INACTIVE;
        }
        // Entry (q, q′) of the Gram matrix: candidate-indexed with the directions, else by
        // order in the active list.
        let height = if directions { w } else { k };
        let mut kept: Vec<usize> = Vec::with_capacity(k);
        let mut gram = Vec::with_capacity(k);
        for (q, ((t, sign), coef)) in active.into_iter().zip(signs).zip(coefs).enumerate() {
            let column = &products[q * height..(q + 1) * height];
            let index = |position: usize, order: usize| if directions { position } else { order };
            gram.clear();
            gram.extend(
                self.active
                    .iter()
                    .zip(&kept)
                    .map(|(&s, &o)| column[index(s, o)]),
            );
            if self
                .factor
                .insert(&mut gram, column[index(t, q)], tolerance)
            {
                if directions {
                    self.p.extend_from_slice(column);
                }
                self.active_columns.extend_from_slice(candidates.column(t));
                self.position[t] = self.active.len();
                self.active.push(t);
                kept.push(q);
                self.signs.push(sign);
                self.coef.push(coef);
            } else {
                self.excluded[t] = true;
                self.degenerate = true;
            }
        }
        self.column = products;
    }
}
