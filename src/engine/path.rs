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

use super::factor::Factor;
use super::kernels::dot;
use super::map_access::MapAccess;
use super::trail::{Change, Trail};
use faer::{linalg::matmul::matmul, Accum, MatMut, MatRef, Par};
use std::sync::{Mutex, OnceLock, PoisonError};

/// The working set: a few dictionary columns copied out, column- and row-major.
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    n: usize,
    columns: Vec<usize>,
    col_major: Vec<f64>,
    /// The rows, built on the first row event only (a path without one never pays for it).
    row_major: OnceLock<Vec<f64>>,
    /// The previous row buffer, kept for its allocation.
    spare_rows: SpareBuffer,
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
        self.n = n;
        self.columns.clear();
        self.columns.extend_from_slice(columns);
        self.col_major.clear();
        self.c0.clear();
        self.weights.clear();
        map.prefetch(columns);
        for &j in columns {
            let column = map.column(j);
            let norm = map.column_norm(j);
            let scale = if norm > 0.0 { 1.0 / norm } else { 1.0 };
            self.col_major.extend(column.iter().map(|v| v * scale));
            self.c0.push(c0_full[j] * scale);
            self.weights.push(scale);
        }
        if let Some(rows) = self.row_major.take() {
            self.spare_rows.put(rows);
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

    /// The unit copies of candidates `from..` as one n-row column-major block.
    fn block_from(&self, from: usize) -> &[f64] {
        &self.col_major[from * self.n..]
    }

    /// Candidate `p` as a column.
    pub fn column(&self, p: usize) -> &[f64] {
        &self.col_major[p * self.n..(p + 1) * self.n]
    }

    fn row(&self, i: usize) -> &[f64] {
        let (n, w) = (self.n, self.len());
        let rows = self.row_major.get_or_init(|| {
            let mut rows = self.spare_rows.take();
            rows.clear();
            rows.resize(n * w, 0.0);
            transpose(&self.col_major, n, w, &mut rows);
            rows
        });
        &rows[i * w..(i + 1) * w]
    }

    /// The weight `1/‖a_p‖` of candidate `p`.
    pub fn weight(&self, p: usize) -> f64 {
        self.weights[p]
    }

    /// `out = A_Wᵀ v`.
    pub(super) fn correlate(&self, v: &[f64], out: &mut [f64]) {
        transpose_times(&self.col_major, self.n, v, out);
    }
}

/// `out = Cᵀ v` for the n-row column-major block `cols`.
pub(super) fn transpose_times(cols: &[f64], n: usize, v: &[f64], out: &mut [f64]) {
    let k = cols.len().checked_div(n).unwrap_or(out.len());
    super::kernels::block_dots(&cols[..n * k], n, v, &mut out[..k]);
}

/// `out = Lᵀ R` (k × k, column-major) for the n × k column-major blocks `left` and `right`.
pub(super) fn gram(left: &[f64], right: &[f64], n: usize, k: usize, out: &mut [f64]) {
    transpose_gram(left, right, n, k, k, out);
}

/// `out = Lᵀ R` (k × p, column-major) for the n × k block `left` and the n × p block `right`.
pub(super) fn transpose_gram(
    left: &[f64],
    right: &[f64],
    n: usize,
    k: usize,
    p: usize,
    out: &mut [f64],
) {
    if k == 0 || p == 0 {
        return;
    }
    matmul(
        MatMut::from_column_major_slice_mut(&mut out[..k * p], k, p),
        Accum::Replace,
        MatRef::from_column_major_slice(&left[..n * k], n, k).transpose(),
        MatRef::from_column_major_slice(&right[..n * p], n, p),
        1.0,
        Par::Seq,
    );
}

/// `out = C x` for the n-row column-major block `cols` with `x.len()` columns.
pub(super) fn times(cols: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    if x.is_empty() || n == 0 {
        out.fill(0.0);
        return;
    }
    super::kernels::block_times(&cols[..n * x.len()], n, x, out);
}

/// A buffer kept only for its allocation, shareable between threads (a solver may be moved
/// or shared across threads, e.g. from Python); a clone starts empty.
#[derive(Debug, Default)]
struct SpareBuffer(Mutex<Vec<f64>>);

impl SpareBuffer {
    fn put(&mut self, buffer: Vec<f64>) {
        *self.0.get_mut().unwrap_or_else(PoisonError::into_inner) = buffer;
    }

    fn take(&self) -> Vec<f64> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }
}

impl Clone for SpareBuffer {
    fn clone(&self) -> Self {
        SpareBuffer::default()
    }
}

/// A guessed support: candidate positions with signs, and clipped rows with their signs.
pub type Guess = (Vec<(usize, f64)>, Vec<(usize, f64)>);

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
            (left_column, changed_row) = (NONE, NONE);
            let change = match event {
                Event::Target | Event::Bottom => Change::Start,
                Event::Leave(q) => {
                    left_column = self.active[q];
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
                    changed_row = i;
                    self.clip_row(candidates, i, limits.pivot_tolerance);
                    Change::Clip(i, self.clip[i])
                }
                Event::Unclip(i) => {
                    changed_row = i;
                    self.unclip_row(candidates, i);
                    Change::Unclip(i)
                }
            };
            if self.degenerate {
                self.trail.invalidate();
            }
            let r = residual_values(&self.z, &self.clip, self.lambda.max(0.0));
            self.trail.push(self.lambda.max(0.0), change, r);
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
                _ => {}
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
    /// branches, [`ROW_LANES`] rows at a time with a running minimum per lane, so the scan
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

    /// Sets the coefficients to the exact `x_S = M⁻¹(A_{Q,S}ᵀb_Q − λ(s − A_{C,S}ᵀσ_C))` at the
    /// path's λ after a fresh factorization, and returns `(candidate, coefficient)` pairs and
    /// the innovation `e` (`z − λσ` on clipped rows, 0 elsewhere).
    pub fn exact_coefficients(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        tolerance: f64,
    ) -> SupportSolution {
        self.rebuild(candidates, tolerance, false);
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
        let e = innovation(&self.z, &self.clip, lambda, self.identity);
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

    /// Puts the last run's path, grown by the candidates appended since (`candidates` holds
    /// the old ones first, in the same order), at the point where it must change: inside the
    /// segment where the first new column reaches the bound, with that segment's active set
    /// (see [`super::trail`]). False, with the state undefined until the next reset, when the
    /// trail does not apply or its state fails the optimality conditions there.
    pub fn resume(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        identity: bool,
        tolerance: f64,
    ) -> bool {
        let old = self.trail.recorded_columns();
        if old > candidates.len() || identity != self.identity {
            return false;
        }
        let point = self.trail.resume_point(
            &candidates.columns,
            candidates.block_from(old),
            &candidates.weights[old..],
        );
        let Some(point) = point else {
            return false;
        };
        let guess = self.trail.state_at(point.index);
        let mut trail = std::mem::take(&mut self.trail);
        self.reset(candidates, b, identity);
        let held = self
            .try_guess(candidates, b, point.lambda, &guess, tolerance)
            .is_some()
            && !self.degenerate;
        if held {
            let r = residual_values(&self.z, &self.clip, point.lambda);
            trail.resume(point.index, &candidates.columns, point.lambda, r);
        } else {
            trail.invalidate();
        }
        self.trail = trail;
        held
    }
}

/// The residual's values: z on quadratic rows, λσ on clipped rows.
fn residual_values<'a>(
    z: &'a [f64],
    clip: &'a [f64],
    lambda: f64,
) -> impl Iterator<Item = f64> + 'a {
    z.iter()
        .zip(clip)
        .map(move |(&z, &s)| if s != 0.0 { lambda * s } else { z })
}

/// The innovation `e`: `z − λσ` on clipped rows, 0 elsewhere (empty without the identity).
pub(super) fn innovation(z: &[f64], clip: &[f64], lambda: f64, identity: bool) -> Vec<f64> {
    if !identity {
        return Vec::new();
    }
    z.iter()
        .zip(clip)
        .map(|(&z, &s)| if s != 0.0 { z - lambda * s } else { 0.0 })
        .collect()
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

/// Rows per block of the row scan.
const ROW_LANES: usize = 4;

/// The step γ ≥ 0 at which row i changes side at λ (∞ when it does not): a quadratic row
/// (`σ = 0`) clips when `|z − γv| = λ − γ`, a clipped row returns when its innovation
/// `σ(z − γv) − (λ − γ)` reaches 0. Branch-free, so a block of rows vectorises.
#[inline(always)]
fn row_step(lambda: f64, z: f64, v: f64, sigma: f64) -> f64 {
    #[inline(always)]
    fn ratio(num: f64, den: f64) -> f64 {
        let num = if num > 0.0 { num } else { 0.0 };
        if den > 1e-12 {
            num / den
        } else {
            f64::INFINITY
        }
    }
    let down = ratio(lambda - z, 1.0 - v);
    let up = ratio(lambda + z, 1.0 + v);
    let quadratic = if down < up { down } else { up };
    let clipped = ratio(sigma * z - lambda, sigma * v - 1.0);
    if sigma == 0.0 {
        quadratic
    } else {
        clipped
    }
}

/// The first row event `(γ, i)` over all rows (see [`row_step`]; `penalty` is 0 or ∞ per
/// row), lowest index on ties: [`ROW_LANES`] rows per block with a running minimum per lane.
#[inline(always)]
fn scan_rows_body(
    lambda: f64,
    z: &[f64],
    v: &[f64],
    clip: &[f64],
    penalty: &[f64],
) -> (f64, usize) {
    let n = z.len().min(v.len()).min(clip.len()).min(penalty.len());
    let blocks = n / ROW_LANES;
    let mut best = [f64::INFINITY; ROW_LANES];
    let mut at = [0.0f64; ROW_LANES];
    for block in 0..blocks {
        let range = block * ROW_LANES..(block + 1) * ROW_LANES;
        let z: &[f64; ROW_LANES] = z[range.clone()].try_into().expect("a full block");
        let v: &[f64; ROW_LANES] = v[range.clone()].try_into().expect("a full block");
        let clip: &[f64; ROW_LANES] = clip[range.clone()].try_into().expect("a full block");
        let penalty: &[f64; ROW_LANES] = penalty[range].try_into().expect("a full block");
        for lane in 0..ROW_LANES {
            let g = row_step(lambda, z[lane], v[lane], clip[lane]) + penalty[lane];
            let better = g < best[lane];
            best[lane] = if better { g } else { best[lane] };
            // The block index as a float keeps the lane arithmetic in one register type.
            at[lane] = if better { block as f64 } else { at[lane] };
        }
    }
    let mut choice = (f64::INFINITY, NONE);
    for lane in 0..ROW_LANES {
        let i = at[lane] as usize * ROW_LANES + lane;
        if best[lane] < choice.0
            || (best[lane] == choice.0 && best[lane].is_finite() && i < choice.1)
        {
            choice = (best[lane], i);
        }
    }
    for i in blocks * ROW_LANES..n {
        let g = row_step(lambda, z[i], v[i], clip[i]) + penalty[i];
        if g < choice.0 {
            choice = (g, i);
        }
    }
    choice
}

/// `rows = colsᵀ` for an n × w column-major `cols`, in tiles of 8 columns so that both the
/// reads (8 column streams) and the writes (one cache line per row) stay sequential.
fn transpose(cols: &[f64], n: usize, w: usize, rows: &mut [f64]) {
    const TILE: usize = 8;
    if n == 0 {
        return;
    }
    for start in (0..w).step_by(TILE) {
        let width = TILE.min(w - start);
        let tile = &cols[start * n..(start + width) * n];
        for (i, row) in rows.chunks_exact_mut(w).enumerate() {
            let out = &mut row[start..start + width];
            for (q, value) in out.iter_mut().enumerate() {
                *value = tile[q * n + i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::transpose;

    #[test]
    fn the_solver_state_can_be_shared_between_threads() {
        fn shared<T: Send + Sync>() {}
        shared::<super::Candidates>();
        shared::<super::SupportPath>();
        shared::<crate::engine::homotopy::Homotopy>();
    }

    #[test]
    fn tiled_transpose_matches_the_definition() {
        for (n, w) in [(1, 1), (3, 8), (5, 9), (17, 23), (4, 0)] {
            let cols: Vec<f64> = (0..n * w).map(|v| v as f64).collect();
            let mut rows = vec![f64::NAN; n * w];
            transpose(&cols, n, w, &mut rows);
            for i in 0..n {
                for p in 0..w {
                    assert_eq!(rows[i * w + p], cols[p * n + i], "n {n} w {w} ({i}, {p})");
                }
            }
        }
    }
}
