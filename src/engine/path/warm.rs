//! The path's exact answer and its warm starts: the coefficients recomputed from a fresh
//! factorization of the support, a guessed support checked against the optimality conditions
//! on the working set, and a grown working set resumed from the last run's trail.

use super::rows::{innovation, residual_values};
use super::{Candidates, Guess, SupportPath, SupportSolution, INACTIVE};
use crate::engine::kernels::dot;

impl SupportPath {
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
