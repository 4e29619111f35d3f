//! A primal–dual active-set jump to the target λ of the lasso over `D = [A_W I]`, tried before
//! the homotopy path.
//!
//! In its Huber form (see [`super::path`]) the solution at λ is fixed by four things: the active
//! columns S with their signs s and the clipped rows C with their signs σ. Given them, the
//! coefficients are one k_A×k_A solve, `y_S = M⁻¹(A_Sᵀg − λ w∘s)` with `M = A_{Q,S}ᵀA_{Q,S}`,
//! `g = b` on the quadratic rows Q and `λσ` on C. The active-set method (Ito–Kunisch's
//! primal–dual active set, a semismooth Newton method) guesses S and C, solves, and corrects
//! the guess from the result: a column stays while its coefficient keeps its sign, a column
//! enters while it violates `|a_tᵀr| ≤ λw_t` (the strongest few per iteration, since
//! dictionary columns are correlated), and every row is reclassified at once by `|z_i| > λ`
//! (identity atoms are orthogonal, so rows can change in bulk). Where the path pays one
//! breakpoint per row that clips (hundreds for a long descriptor), this pays a few iterations
//! of O(n·(w + k_A²)). It starts where the caller's first few path breakpoints left off and
//! descends to the target in geometric λ stages, so that each stage starts near its answer; a
//! stage that does not settle within a few iterations is retried from the last settled one
//! with a shorter step (Newton's method converges only from nearby). A column whose pivot is
//! tiny is set aside, as on the path. When the steps become too short or the budget runs out,
//! the jump gives up and the caller runs the path; the certificate over the whole map judges
//! whatever comes out.

use super::factor::Factor;
use super::kernels::long_dot;
use super::path::{innovation, Candidates, PathState, SupportSolution};

/// Budget and tolerances of one jump.
#[derive(Debug, Clone, Copy)]
pub struct JumpLimits {
    /// Active-set iterations over all stages before giving up.
    pub iterations: usize,
    /// Columns that may enter in one iteration.
    pub entries: usize,
    /// Ratio between consecutive λ stages (in (0, 1)).
    pub stage_ratio: f64,
    /// Relative pivot below which the support is taken as dependent (the jump gives up).
    pub pivot_tolerance: f64,
}

/// The jump's workspace, reused across solves.
#[derive(Debug, Clone, Default)]
pub struct ActiveSet {
    /// Active candidates (positions in W) and their signs.
    active: Vec<usize>,
    signs: Vec<f64>,
    /// Membership by candidate position.
    state: Vec<Membership>,
    /// Per row: 0 when quadratic, σ = ±1 when clipped.
    clip: Vec<f64>,
    /// `A_S` (for the candidates `columns_of`) and `A_{Q,S}` (clipped rows zeroed), n × k
    /// column-major.
    columns: Vec<f64>,
    columns_of: Vec<usize>,
    masked: Vec<f64>,
    /// `M` (row-major) for the columns `gram_columns` and the rows marked quadratic.
    gram: Vec<f64>,
    gram_columns: Vec<usize>,
    gram_quadratic: Vec<bool>,
    /// A copy of `M` for the factorization, and scratch for reshaping it.
    work: Vec<f64>,
    row: Vec<f64>,
    products: Vec<f64>,
    factor: Factor,
    y: Vec<f64>,
    g: Vec<f64>,
    /// `z = b − A_S y_S`.
    z: Vec<f64>,
    /// `r`: z on quadratic rows, λσ on clipped rows.
    r: Vec<f64>,
    /// `c = A_Wᵀ r` for the candidates outside the support that could violate (0 on the
    /// others and on the support), once signs and rows hold.
    c: Vec<f64>,
    /// A residual and its correlations with every candidate (empty: none yet for this jump).
    reference: Vec<f64>,
    reference_c: Vec<f64>,
    entering: Vec<(f64, usize)>,
    clipping: Vec<(f64, usize)>,
    /// The guess of the last converged stage (active, signs, clip, membership).
    saved: (Vec<usize>, Vec<f64>, Vec<f64>, Vec<Membership>),
}

/// Iterations at one λ stage before it is retried with a shorter step.
const STAGE_ITERATIONS: usize = 12;
/// Iterations of a stage that starts at the target from the previous working-set round's
/// answer: the round's new violators enter there, `entries` per settled iteration, so it
/// needs more than a stage that only follows λ down (with 12, most such stages on Nordland HOG
/// queries gave up and the jump started again from the top).
const RESUMED_STAGE_ITERATIONS: usize = 3 * STAGE_ITERATIONS;
/// Stage ratio above which the jump gives up (the path is better at such short steps).
const MAX_RATIO: f64 = 0.95;

/// Where a candidate stands in the jump.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum Membership {
    #[default]
    Out,
    Active,
    /// Dependent on the active columns: kept out for the rest of the jump.
    Aside,
}

/// Whether one iteration's solve satisfied every condition, or how the guess was corrected.
enum Verdict {
    Optimal,
    Corrected,
    Stuck,
}

impl ActiveSet {
    /// The exact solution at `lambda` on the working set and the iterations it took, starting
    /// from the path's state `start` at `start.lambda`; `None` when the jump gave up (dependent
    /// support, no progress, budget spent).
    pub fn jump(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        lambda: f64,
        start: &PathState<'_>,
        identity: bool,
        limits: &JumpLimits,
    ) -> Option<(SupportSolution, usize)> {
        let w = candidates.len();
        self.active.clear();
        self.active.extend_from_slice(start.active);
        self.signs.clear();
        self.signs.extend_from_slice(start.signs);
        self.state.clear();
        self.state.resize(w, Membership::Out);
        for &t in start.active {
            self.state[t] = Membership::Active;
        }
        self.clip.clear();
        self.clip.extend_from_slice(start.clip);
        self.gram_columns.clear();
        self.gram_quadratic.clear();
        self.columns_of.clear();
        self.reference.clear();
        let mut reached = start.lambda;
        let mut ratio = limits.stage_ratio;
        let mut iterations = 0;
        self.save();
        // A start at the target itself (the previous working-set round's answer) gets one
        // stage there and no retries.
        let mut first = true;
        while reached > lambda || first {
            let cap = if first && reached <= lambda {
                RESUMED_STAGE_ITERATIONS
            } else {
                STAGE_ITERATIONS
            };
            first = false;
            let stage = (reached * ratio).max(lambda);
            let budget = (limits.iterations.saturating_sub(iterations)).min(cap);
            let (verdict, used) = self.stage(candidates, b, stage, identity, limits, budget);
            iterations += used;
            match verdict {
                Verdict::Optimal => {
                    reached = stage;
                    ratio = (ratio * ratio).max(limits.stage_ratio);
                    self.save();
                }
                _ if iterations < limits.iterations && ratio < MAX_RATIO && reached > lambda => {
                    // Too long a step for Newton's method: back to the last answer, shorter.
                    ratio = ratio.sqrt();
                    self.restore();
                }
                _ => return None,
            }
        }
        // The answer from a freshly built M, so no rank-one drift reaches it.
        self.gram_columns.clear();
        self.solve_support(candidates, b, lambda, limits.pivot_tolerance);
        Some((self.solution(candidates, lambda, identity), iterations))
    }

    /// Active-set iterations at one λ, at most `budget`: how the last one ended and how many
    /// were taken.
    fn stage(
        &mut self,
        candidates: &Candidates,
        b: &[f64],
        lambda: f64,
        identity: bool,
        limits: &JumpLimits,
        budget: usize,
    ) -> (Verdict, usize) {
        let mut verdict = Verdict::Stuck;
        for used in 1..=budget {
            self.solve_support(candidates, b, lambda, limits.pivot_tolerance);
            verdict = self.correct(candidates, lambda, identity, limits.entries);
            if !matches!(verdict, Verdict::Corrected) {
                return (verdict, used);
            }
        }
        (verdict, budget)
    }

    /// Keeps the current guess as the last converged stage.
    fn save(&mut self) {
        self.saved.0.clone_from(&self.active);
        self.saved.1.clone_from(&self.signs);
        self.saved.2.clone_from(&self.clip);
        self.saved.3.clone_from(&self.state);
    }

    /// Returns to the last converged stage.
    fn restore(&mut self) {
        self.active.clone_from(&self.saved.0);
        self.signs.clone_from(&self.saved.1);
        self.clip.clone_from(&self.saved.2);
        self.state.clone_from(&self.saved.3);
    }

    /// `y_S` and `z` for the current guess at `lambda`.
    fn solve_support(&mut self, candidates: &Candidates, b: &[f64], lambda: f64, tolerance: f64) {
        let n = b.len();
        while !self.factor_support(candidates, n, tolerance) {}
        self.g.clear();
        self.g.extend(
            b.iter()
                .zip(&self.clip)
                .map(|(&bi, &s)| if s != 0.0 { lambda * s } else { bi }),
        );
        self.y.clear();
        self.y.resize(self.active.len(), 0.0);
        super::dense::transpose_times(&self.columns, n, &self.g, &mut self.y);
        for ((y, &t), &s) in self.y.iter_mut().zip(&self.active).zip(&self.signs) {
            *y -= lambda * candidates.weight(t) * s;
        }
        self.factor.solve(&mut self.y);
        self.z.clear();
        self.z.resize(n, 0.0);
        super::dense::times(&self.columns, n, &self.y, &mut self.z);
        for (zi, bi) in self.z.iter_mut().zip(b) {
            *zi = bi - *zi;
        }
        self.r.clear();
        self.r.extend(
            self.z
                .iter()
                .zip(&self.clip)
                .map(|(&z, &s)| if s != 0.0 { lambda * s } else { z }),
        );
    }

    /// `c = A_Wᵀ r` on the candidates outside the support that could violate
    /// `|c_t| ≤ w_t(λ + slack)`, the only ones `correct` checks (near the answer most of the
    /// working set is in the support), and 0 on those a bound proves cannot. The bound: the
    /// candidates have unit norm, so `|a_tᵀr| ≤ |a_tᵀr_ref| + ‖r − r_ref‖₂` for the residual
    /// `r_ref` whose correlations were last computed for every candidate. From one settled
    /// iteration to the next the residual moves little, and most candidates stay far below
    /// the bound; the reference is renewed when more than half of them could violate.
    fn correlate_outside(&mut self, candidates: &Candidates, lambda: f64, slack: f64) {
        let w = candidates.len();
        self.c.clear();
        self.c.resize(w, 0.0);
        let drift = if self.reference.len() == self.r.len() {
            let moved = self
                .r
                .iter()
                .zip(&self.reference)
                .map(|(a, b)| (a - b) * (a - b));
            let reference = self.reference.iter().map(|v| v * v);
            // The move, and the rounding of the reference products (γ_n‖r_ref‖ each).
            let rounding = self.r.len() as f64 * f64::EPSILON * reference.sum::<f64>().sqrt();
            moved.sum::<f64>().sqrt() * (1.0 + 1e-12) + rounding
        } else {
            f64::INFINITY
        };
        let unsure = |t: usize| {
            let limit = candidates.weight(t) * (lambda + slack);
            self.reference_c[t].abs() + drift > limit
        };
        let outside = (0..w).filter(|&t| self.state[t] != Membership::Active);
        let doubtful = if drift.is_finite() {
            outside.clone().filter(|&t| unsure(t)).count()
        } else {
            w
        };
        if doubtful * 2 > outside.count() {
            self.reference.clone_from(&self.r);
            self.reference_c.clear();
            self.reference_c
                .extend((0..w).map(|t| long_dot(candidates.column(t), &self.r)));
            for (t, c) in self.c.iter_mut().enumerate() {
                if self.state[t] != Membership::Active {
                    *c = self.reference_c[t];
                }
            }
            return;
        }
        for t in 0..w {
            if self.state[t] != Membership::Active && unsure(t) {
                self.c[t] = long_dot(candidates.column(t), &self.r);
            }
        }
    }

    /// Factors `M = A_{Q,S}ᵀA_{Q,S}` for the current guess; a column whose pivot is tiny
    /// (dependent on the others on the quadratic rows) is set aside for the rest of the jump
    /// and `false` asks for a refactorization without it.
    fn factor_support(&mut self, candidates: &Candidates, n: usize, tolerance: f64) -> bool {
        // `columns` already holds the longest common prefix of its columns and the support.
        let same = (self.columns_of.iter().zip(&self.active))
            .take_while(|(a, b)| a == b)
            .count();
        self.columns.truncate(same * n);
        for &t in &self.active[same..] {
            self.columns.extend_from_slice(candidates.column(t));
        }
        self.columns_of.clone_from(&self.active);
        self.update_gram(candidates, n);
        let k = self.active.len();
        self.work.clone_from(&self.gram);
        self.factor.clear();
        for q in 0..k {
            let row = &mut self.work[q * k..q * k + q + 1];
            let (before, diagonal) = row.split_at_mut(q);
            if !self.factor.insert(before, diagonal[0], tolerance) {
                let t = self.active.remove(q);
                self.signs.remove(q);
                self.state[t] = Membership::Aside;
                return false;
            }
        }
        true
    }

    /// Brings `M` (k × k, row-major, in the order of `active`) up to date. Between iterations
    /// most of the support stays: columns that left are dropped, each row that changed class
    /// is a rank-one change `± a_{i,S} a_{i,S}ᵀ`, and each new column costs one product with
    /// the others, O(n·k), instead of O(n·k²) for all of `M`. Rebuilt from scratch when the
    /// order differs (a retried stage) or many rows changed.
    fn update_gram(&mut self, candidates: &Candidates, n: usize) {
        let state = &self.state;
        let surviving = || (self.gram_columns.iter()).filter(|&&t| state[t] == Membership::Active);
        let kept = surviving().count();
        let prefix = self.gram_quadratic.len() == n
            && kept <= self.active.len()
            && surviving().eq(&self.active[..kept]);
        let changed = if prefix {
            let rows = self.clip.iter().zip(&self.gram_quadratic);
            rows.filter(|(&s, &q)| (s == 0.0) != q).count()
        } else {
            n
        };
        let k = self.active.len();
        if changed * 4 > n || kept == 0 {
            self.masked.clear();
            for &t in &self.active {
                let column = candidates.column(t).iter().zip(&self.clip);
                self.masked
                    .extend(column.map(|(&a, &s)| if s != 0.0 { 0.0 } else { a }));
            }
            self.gram.clear();
            self.gram.resize(k * k, 0.0);
            super::dense::gram(&self.masked, &self.columns, n, k, &mut self.gram);
        } else {
            self.compact_gram(kept);
            for i in 0..n {
                let quadratic = self.clip[i] == 0.0;
                if quadratic != self.gram_quadratic[i] {
                    let sign = if quadratic { 1.0 } else { -1.0 };
                    self.row.clear();
                    let survivors = &self.active[..kept];
                    self.row
                        .extend(survivors.iter().map(|&t| candidates.column(t)[i]));
                    for (p, &rp) in self.row.iter().enumerate() {
                        let line = &mut self.gram[p * kept..(p + 1) * kept];
                        for (g, &rq) in line.iter_mut().zip(&self.row) {
                            *g += sign * rp * rq;
                        }
                    }
                }
            }
            self.grow_gram(candidates, n, kept);
        }
        self.gram_columns.clone_from(&self.active);
        self.gram_quadratic.clear();
        self.gram_quadratic
            .extend(self.clip.iter().map(|&s| s == 0.0));
    }

    /// Keeps the rows and columns of `M` whose columns are still active (`kept` of them).
    fn compact_gram(&mut self, kept: usize) {
        let old = self.gram_columns.len();
        if kept == old {
            return;
        }
        let keep: Vec<usize> = (0..old)
            .filter(|&p| self.state[self.gram_columns[p]] == Membership::Active)
            .collect();
        self.work.clear();
        for &p in &keep {
            self.work
                .extend(keep.iter().map(|&q| self.gram[p * old + q]));
        }
        std::mem::swap(&mut self.gram, &mut self.work);
    }

    /// Appends the columns `active[kept..]` to `M`: for each, its products with every active
    /// column on the quadratic rows.
    fn grow_gram(&mut self, candidates: &Candidates, n: usize, kept: usize) {
        let k = self.active.len();
        if k == kept {
            return;
        }
        self.work.clear();
        self.work.resize(k * k, 0.0);
        for p in 0..kept {
            self.work[p * k..p * k + kept].copy_from_slice(&self.gram[p * kept..(p + 1) * kept]);
        }
        let mut products = std::mem::take(&mut self.products);
        products.resize(k, 0.0);
        for q in kept..k {
            let column = candidates.column(self.active[q]).iter().zip(&self.clip);
            self.masked.clear();
            self.masked
                .extend(column.map(|(&a, &s)| if s != 0.0 { 0.0 } else { a }));
            super::dense::transpose_times(&self.columns, n, &self.masked, &mut products);
            for (p, &value) in products.iter().enumerate() {
                self.work[q * k + p] = value;
                self.work[p * k + q] = value;
            }
        }
        self.products = products;
        std::mem::swap(&mut self.gram, &mut self.work);
    }

    /// Checks the optimality conditions at `lambda` and, when one fails, corrects the guess.
    fn correct(
        &mut self,
        candidates: &Candidates,
        lambda: f64,
        identity: bool,
        entries: usize,
    ) -> Verdict {
        let slack = lambda * 1e-10;
        let signs_hold = self.y.iter().zip(&self.signs).all(|(y, s)| y * s > 0.0);
        let rows_hold = !identity
            || self.z.iter().zip(&self.clip).all(|(&z, &s)| {
                if s != 0.0 {
                    s * z >= lambda - slack
                } else {
                    z.abs() <= lambda + slack
                }
            });
        self.entering.clear();
        let mut aside_violates = false;
        // While signs or rows are wrong the guess changes without any column entering, so
        // the columns' correlations are needed only once both hold.
        let settled = signs_hold && rows_hold;
        if settled {
            self.correlate_outside(candidates, lambda, slack);
            for (t, &c) in self.c.iter().enumerate() {
                let weight = candidates.weight(t);
                let excess = (c.abs() - weight * lambda) / weight;
                match self.state[t] {
                    Membership::Out if excess > slack => self.entering.push((excess, t)),
                    Membership::Aside => aside_violates |= excess > slack,
                    _ => {}
                }
            }
        }
        if settled && self.entering.is_empty() {
            return if aside_violates {
                Verdict::Stuck
            } else {
                Verdict::Optimal
            };
        }
        let mut changed = false;
        let mut kept = 0;
        for q in 0..self.active.len() {
            let (t, s, y) = (self.active[q], self.signs[q], self.y[q]);
            let bound = candidates.weight(t) * lambda;
            let u = y + bound * s;
            if u.abs() > bound {
                self.active[kept] = t;
                self.signs[kept] = u.signum();
                changed |= u.signum() != s;
                kept += 1;
            } else {
                self.state[t] = Membership::Out;
                changed = true;
            }
        }
        self.active.truncate(kept);
        self.signs.truncate(kept);
        let rows_changed = identity && self.reclassify_rows(lambda);
        // Columns enter only against a settled residual: while rows or signs still change,
        // the violations are those of a wrong residual, and letting them in overshoots.
        if !rows_changed && !changed {
            self.entering
                .sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for &(_, t) in self.entering.iter().take(entries.max(1)) {
                self.state[t] = Membership::Active;
                self.active.push(t);
                self.signs.push(self.c[t].signum());
                changed = true;
            }
        }
        changed |= rows_changed;
        if changed {
            Verdict::Corrected
        } else {
            Verdict::Stuck
        }
    }

    /// Moves every clipped row whose residual fell inside `±λ` back to the quadratic part and
    /// clips the quadratic rows outside it, the strongest first and at most half the rows the
    /// columns leave free (clipping more would leave `M` singular and overshoot); whether any
    /// row changed.
    fn reclassify_rows(&mut self, lambda: f64) -> bool {
        let quadratic = self.clip.iter().filter(|s| **s == 0.0).count();
        let room = (quadratic.saturating_sub(self.active.len()) / 2).max(1);
        let mut changed = false;
        self.clipping.clear();
        for (i, (s, &z)) in self.clip.iter_mut().zip(&self.z).enumerate() {
            if *s != 0.0 {
                let new = if z.abs() > lambda { z.signum() } else { 0.0 };
                changed |= new != *s;
                *s = new;
            } else if z.abs() > lambda {
                self.clipping.push((z.abs() - lambda, i));
            }
        }
        if self.clipping.len() > room {
            self.clipping
                .select_nth_unstable_by(room, |a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            self.clipping.truncate(room);
        }
        for &(_, i) in &self.clipping {
            self.clip[i] = self.z[i].signum();
            changed = true;
        }
        changed
    }

    /// The converged support as `(candidate, coefficient on A)` pairs and the innovation.
    fn solution(&self, candidates: &Candidates, lambda: f64, identity: bool) -> SupportSolution {
        let support = self
            .active
            .iter()
            .zip(&self.y)
            .map(|(&t, &y)| (t, y * candidates.weight(t)))
            .collect();
        (support, innovation(&self.z, &self.clip, lambda, identity))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::test_values::values;
    use crate::engine::{Dictionary, Normalization};

    #[test]
    fn bounded_outside_correlations_are_exact_wherever_they_could_violate() {
        let (n, w) = (30, 40);
        let data = values(n * w, 5);
        let map = Dictionary::from_col_major(n, w, &data, Normalization::Normalize).unwrap();
        let mut candidates = Candidates::default();
        candidates.gather(&map, &(0..w).collect::<Vec<_>>(), &vec![0.0; w]);
        let mut jump = ActiveSet {
            state: vec![Membership::Out; w],
            ..Default::default()
        };
        jump.state[3] = Membership::Active;
        let (lambda, slack) = (0.45, 1e-10);
        let mut r = values(n, 9);
        let steps = values(n * 30, 11);
        let mut skipped = 0;
        for step in steps.chunks(n) {
            jump.r.clone_from(&r);
            jump.correlate_outside(&candidates, lambda, slack);
            // Computed here with the same kernel: the exact products the bound stands in for.
            let exact: Vec<f64> = (0..w).map(|t| long_dot(candidates.column(t), &r)).collect();
            let mut nearest = (0.0, 0);
            for (t, &exact) in exact.iter().enumerate() {
                if t == 3 {
                    assert_eq!(jump.c[t], 0.0, "the support is not checked");
                    continue;
                } else if jump.c[t] == 0.0 {
                    assert!(
                        exact.abs() <= lambda + slack,
                        "column {t} skipped at {exact}"
                    );
                    skipped += 1;
                } else {
                    assert!((jump.c[t] - exact).abs() <= 1e-12, "column {t}");
                }
                if exact.abs() < lambda && exact.abs() > nearest.0 {
                    nearest = (exact.abs(), t);
                }
            }
            // A small move everywhere, and a push along the column nearest the bound that takes
            // it just past λ: the bound is then tight for that column.
            let (value, t) = nearest;
            let push = (lambda - value + 0.01) * exact[t].signum();
            for ((ri, si), ai) in r.iter_mut().zip(step).zip(candidates.column(t)) {
                *ri += 0.002 * si + push * ai;
            }
        }
        assert!(skipped > 100, "the bound skipped only {skipped} products");
    }
}
