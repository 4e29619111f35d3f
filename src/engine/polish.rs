//! The polish: finishes a lasso solve that the path (or the jump) ended without a certificate.
//!
//! It runs only on answers the certificate has already rejected ([`super::Status::Degenerate`]
//! or [`super::Status::MaxIterations`]), so every answer that was certified before it existed
//! is returned unchanged, bit for bit.
//!
//! The method is feature-sign search (Lee, Battle, Raina & Ng, "Efficient sparse coding
//! algorithms", NIPS 2006), an active-set Newton method on `D = [A I]`: given the active atoms
//! with their signs θ, the coefficients solve the reduced normal equations
//! `D_Aᵀ D_A α_A = D_Aᵀ b − λθ` (the identity rows eliminated in their Huber form, see
//! [`super::path`], so the system is only as large as the active columns, and scaled to a unit
//! diagonal since columns may have any norm). The step from the current point to that solution
//! is searched at the points where a coefficient changes sign and at its end, and the point of
//! lowest objective is kept; coefficients that reach zero there leave (the sign check). When
//! the active atoms satisfy `D_kᵀr = λθ_k`, the worst violator of `|D_jᵀr| ≤ λ` enters with the
//! sign of its correlation. Each step lowers the objective, so the method cannot cycle; it is
//! bounded by an iteration budget all the same, and stops when the reduced system is singular
//! (a dependent support). Its end point is only a candidate: the caller certifies it over the
//! whole map, and falls back to Clarabel's QP ([`super::clarabel::lasso_on_columns`]) when the
//! certificate fails. Every operation is sequential and in a fixed order: deterministic.

use super::factor::Factor;
use super::kernels::dot;
use super::map_access::MapAccess;

/// Budget and tolerances of one polish.
#[derive(Debug, Clone, Copy)]
pub struct PolishLimits {
    /// Feature-sign iterations (each one reduced solve and one pass `Aᵀr` over the map).
    pub iterations: usize,
    /// Smallest admissible squared pivot of the scaled reduced system (unit diagonal).
    pub pivot_tolerance: f64,
    /// KKT violation the polish aims below (absolute); it stops there.
    pub tolerance: f64,
}

/// The polish's end point: the columns' non-zero coefficients `(j, x_j)` by increasing `j`,
/// the innovation (length n, empty without identity), and what it cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Polished {
    /// Non-zero column coefficients, by increasing column.
    pub support: Vec<(usize, f64)>,
    /// Innovation `e` (length n with the identity block, else empty).
    pub e: Vec<f64>,
    /// Feature-sign iterations taken.
    pub iterations: usize,
    /// Full passes `Aᵀr` over the map.
    pub passes: usize,
}

/// Feature-sign search from `(support, e)` for `min λ‖α‖₁ + ½‖b − Ax − e‖²` over all of the
/// map (and the identity block when `identity`). Returns the last point reached.
pub fn feature_sign(
    map: &dyn MapAccess,
    b: &[f64],
    lambda: f64,
    identity: bool,
    support: &[(usize, f64)],
    e: &[f64],
    limits: &PolishLimits,
) -> Polished {
    let (n, m) = (map.rows(), map.cols());
    let (mut x, mut e) = dense_start(m, n, identity, support, e);
    // Active atoms, in increasing index (a fixed order whatever happened before).
    let mut cols: Vec<usize> = (0..m).filter(|&j| x[j] != 0.0).collect();
    let mut rows: Vec<usize> = (0..e.len()).filter(|&i| e[i] != 0.0).collect();
    let mut r = vec![0.0; n];
    let mut c = vec![0.0; m];
    residual(map, b, &x, &cols, &e, &mut r);
    map.correlate_all(&r, &mut c);
    let mut passes = 1;
    let inner = 0.1 * limits.tolerance;
    let mut iterations = 0;
    let mut reduced = Reduced::default();
    while iterations < limits.iterations {
        // New atoms start at 0 with the sign of their correlation.
        let mut theta_new: Option<(Entering, f64)> = None;
        if support_error(&x, &e, &c, &r, (&cols, &rows), lambda) <= inner {
            match worst_outside(&x, &e, &c, &r, lambda) {
                Some((atom, violation)) if violation > inner => {
                    theta_new = Some(admit(atom, &c, &r, &mut cols, &mut rows));
                }
                _ => break,
            }
        }
        iterations += 1;
        let (theta_cols, theta_rows) = signs(&x, &e, (&cols, &rows), theta_new);
        let Some((x_new, e_new)) = reduced.solve(
            map,
            b,
            lambda,
            &cols,
            &theta_cols,
            &rows,
            &theta_rows,
            limits.pivot_tolerance,
        ) else {
            // A dependent support: the caller falls back.
            withdraw(theta_new, &mut cols, &mut rows);
            break;
        };
        // The discrete line search from the current point to the reduced solution.
        let x_cur: Vec<f64> = cols.iter().map(|&j| x[j]).collect();
        let e_cur: Vec<f64> = rows.iter().map(|&i| e[i]).collect();
        let dr = residual_move(map, b, (&x, &e), (&cols, &rows), (&x_new, &e_new), &r);
        let current: Vec<f64> = x_cur.iter().chain(&e_cur).copied().collect();
        let target: Vec<f64> = x_new.iter().chain(&e_new).copied().collect();
        let t = line_search(&current, &target, &r, &dr, lambda);
        for (p, &j) in cols.iter().enumerate() {
            x[j] = stepped(x_cur[p], x_new[p], t);
        }
        for (p, &i) in rows.iter().enumerate() {
            e[i] = stepped(e_cur[p], e_new[p], t);
        }
        cols.retain(|&j| x[j] != 0.0);
        rows.retain(|&i| e[i] != 0.0);
        cols.sort_unstable();
        rows.sort_unstable();
        residual(map, b, &x, &cols, &e, &mut r);
        map.correlate_all(&r, &mut c);
        passes += 1;
    }
    Polished {
        support: cols.iter().map(|&j| (j, x[j])).collect(),
        e,
        iterations,
        passes,
    }
}

/// Adds the entering atom to the support; returns it with the sign of its correlation.
fn admit(
    atom: Entering,
    c: &[f64],
    r: &[f64],
    cols: &mut Vec<usize>,
    rows: &mut Vec<usize>,
) -> (Entering, f64) {
    let sign = match atom {
        Entering::Column(j) => {
            cols.push(j);
            c[j].signum()
        }
        Entering::Row(i) => {
            rows.push(i);
            r[i].signum()
        }
    };
    (atom, sign)
}

/// Takes the atom [`admit`] added back out of the support.
fn withdraw(entering: Option<(Entering, f64)>, cols: &mut Vec<usize>, rows: &mut Vec<usize>) {
    match entering {
        Some((Entering::Column(_), _)) => {
            cols.pop();
        }
        Some((Entering::Row(_), _)) => {
            rows.pop();
        }
        None => {}
    }
}

/// The path's answer as dense `x` (length m) and `e` (length n with the identity, else empty).
fn dense_start(
    m: usize,
    n: usize,
    identity: bool,
    support: &[(usize, f64)],
    e: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; m];
    for &(j, v) in support {
        x[j] = v;
    }
    let e = if identity {
        let mut e = e.to_vec();
        e.resize(n, 0.0);
        e
    } else {
        Vec::new()
    };
    (x, e)
}

/// The sign check on the support: `max |D_kᵀr − λ sign α_k|` over its columns and rows.
fn support_error(
    x: &[f64],
    e: &[f64],
    c: &[f64],
    r: &[f64],
    (cols, rows): (&[usize], &[usize]),
    lambda: f64,
) -> f64 {
    cols.iter()
        .map(|&j| (c[j] - lambda * x[j].signum()).abs())
        .chain(rows.iter().map(|&i| (r[i] - lambda * e[i].signum()).abs()))
        .fold(0.0, f64::max)
}

/// The signs θ of the support's columns and rows: each coefficient's own, the entering atom's
/// that of its correlation.
fn signs(
    x: &[f64],
    e: &[f64],
    (cols, rows): (&[usize], &[usize]),
    entering: Option<(Entering, f64)>,
) -> (Vec<f64>, Vec<f64>) {
    let sign_of = |atom: Entering, value: f64| match entering {
        Some((new, sign)) if new == atom => sign,
        _ => value.signum(),
    };
    let theta_cols = (cols.iter())
        .map(|&j| sign_of(Entering::Column(j), x[j]))
        .collect();
    let theta_rows = (rows.iter())
        .map(|&i| sign_of(Entering::Row(i), e[i]))
        .collect();
    (theta_cols, theta_rows)
}

/// The atom outside the support with the largest `|correlation| − λ` (columns first on ties)
/// and that value.
fn worst_outside(
    x: &[f64],
    e: &[f64],
    c: &[f64],
    r: &[f64],
    lambda: f64,
) -> Option<(Entering, f64)> {
    let worst_column = (0..x.len())
        .filter(|&j| x[j] == 0.0)
        .map(|j| (Entering::Column(j), c[j].abs() - lambda))
        .fold(None, keep_worst);
    let worst_row = (0..e.len())
        .filter(|&i| e[i] == 0.0)
        .map(|i| (Entering::Row(i), r[i].abs() - lambda))
        .fold(None, keep_worst);
    match (worst_column, worst_row) {
        (Some(p), Some(q)) => Some(if q.1 > p.1 { q } else { p }),
        (p, q) => p.or(q),
    }
}

/// `r' − r`, where `r'` is the residual with the support's coefficients set to the reduced
/// solution `(x_new, e_new)` (listed in the order of `cols` and `rows`).
fn residual_move(
    map: &dyn MapAccess,
    b: &[f64],
    (x, e): (&[f64], &[f64]),
    (cols, rows): (&[usize], &[usize]),
    (x_new, e_new): (&[f64], &[f64]),
    r: &[f64],
) -> Vec<f64> {
    let mut r_new = vec![0.0; r.len()];
    let mut x_full = x.to_vec();
    let mut e_full = e.to_vec();
    for (p, &j) in cols.iter().enumerate() {
        x_full[j] = x_new[p];
    }
    for (p, &i) in rows.iter().enumerate() {
        e_full[i] = e_new[p];
    }
    residual(map, b, &x_full, cols, &e_full, &mut r_new);
    r_new.iter().zip(r).map(|(p, q)| p - q).collect()
}

/// The discrete line search from `current` to `target`: the step `t ∈ (0, 1]` among 1 and
/// the points where a coefficient changes sign with the lowest objective (the smaller on ties).
fn line_search(current: &[f64], target: &[f64], r: &[f64], dr: &[f64], lambda: f64) -> f64 {
    let objective = |t: f64| {
        let l1: f64 = current
            .iter()
            .zip(target)
            .map(|(a, z)| (a + t * (z - a)).abs())
            .sum();
        let rr: f64 = r.iter().zip(dr).map(|(ri, d)| (ri + t * d).powi(2)).sum();
        lambda * l1 + 0.5 * rr
    };
    let mut best = (1.0, objective(1.0));
    for (a, z) in current.iter().zip(target) {
        if *a != 0.0 && a.signum() * z.signum() < 0.0 {
            let t = a / (a - z);
            if t > 0.0 && t < 1.0 {
                let value = objective(t);
                if value < best.1 || (value == best.1 && t < best.0) {
                    best = (t, value);
                }
            }
        }
    }
    best.0
}

/// A coefficient moved by the step `t` from `a` towards `z`: exactly `z` at 1, exactly 0 where
/// it changes sign at `t`.
fn stepped(a: f64, z: f64, t: f64) -> f64 {
    if t == 1.0 {
        z
    } else if a != 0.0 && a.signum() * z.signum() < 0.0 && a / (a - z) == t {
        0.0
    } else {
        a + t * (z - a)
    }
}

/// An atom entering the support.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Entering {
    Column(usize),
    Row(usize),
}

/// The larger violation (the first on ties: the lowest index).
fn keep_worst(acc: Option<(Entering, f64)>, next: (Entering, f64)) -> Option<(Entering, f64)> {
    match acc {
        Some(best) if best.1 >= next.1 => Some(best),
        _ => Some(next),
    }
}

/// `r = b − Σ_{j ∈ cols} x_j a_j − e`.
fn residual(map: &dyn MapAccess, b: &[f64], x: &[f64], cols: &[usize], e: &[f64], r: &mut [f64]) {
    r.copy_from_slice(b);
    for &j in cols {
        let xj = x[j];
        for (ri, ai) in r.iter_mut().zip(map.column(j).iter()) {
            *ri -= xj * ai;
        }
    }
    for (ri, ei) in r.iter_mut().zip(e) {
        *ri -= ei;
    }
}

/// Workspace of the reduced solve.
#[derive(Debug, Clone, Default)]
struct Reduced {
    factor: Factor,
    masked: Vec<f64>,
}

impl Reduced {
    /// Factors `M = A_{R̄,S}ᵀA_{R̄,S}` scaled to a unit diagonal (the rows R masked out);
    /// returns M and the scale `√M_pp`, or `None` when M is singular.
    fn factor_masked(
        &mut self,
        map: &dyn MapAccess,
        n: usize,
        cols: &[usize],
        rows: &[usize],
        pivot_tolerance: f64,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let k = cols.len();
        self.masked.clear();
        for &j in cols {
            self.masked.extend_from_slice(&map.column(j));
            let start = self.masked.len() - n;
            for &i in rows {
                self.masked[start + i] = 0.0;
            }
        }
        let column = |p: usize| &self.masked[p * n..(p + 1) * n];
        let mut gram = vec![0.0; k * k];
        for p in 0..k {
            for q in 0..=p {
                let v = dot(column(p), column(q));
                gram[p * k + q] = v;
                gram[q * k + p] = v;
            }
        }
        let scale: Vec<f64> = (0..k).map(|p| gram[p * k + p].sqrt()).collect();
        if scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return None;
        }
        self.factor.clear();
        let mut row = vec![0.0; k];
        for p in 0..k {
            for q in 0..p {
                row[q] = gram[p * k + q] / (scale[p] * scale[q]);
            }
            if !self.factor.insert(&mut row[..p], 1.0, pivot_tolerance) {
                return None;
            }
        }
        Some((gram, scale))
    }

    /// The coefficients of the active columns and rows with signs θ: with the clipped rows R
    /// eliminated (`r_R = λθ_R`), `M x = A_Sᵀg − λθ_S` where `M = A_{R̄,S}ᵀA_{R̄,S}` and
    /// `g = b` on R̄, `λθ` on R; then `e_R = b_R − (A_S x)_R − λθ_R`. `None` when M is singular.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        map: &dyn MapAccess,
        b: &[f64],
        lambda: f64,
        cols: &[usize],
        theta_cols: &[f64],
        rows: &[usize],
        theta_rows: &[f64],
        pivot_tolerance: f64,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let n = b.len();
        let k = cols.len();
        let mut g = b.to_vec();
        for (&i, &s) in rows.iter().zip(theta_rows) {
            g[i] = lambda * s;
        }
        let (gram, scale) = self.factor_masked(map, n, cols, rows, pivot_tolerance)?;
        // M x = rhs, solved scaled, with one step of iterative refinement.
        let rhs: Vec<f64> = cols
            .iter()
            .zip(theta_cols)
            .map(|(&j, &s)| dot(&map.column(j), &g) - lambda * s)
            .collect();
        let scaled_solve = |factor: &Factor, rhs: &[f64]| -> Vec<f64> {
            let mut y: Vec<f64> = rhs.iter().zip(&scale).map(|(v, s)| v / s).collect();
            factor.solve(&mut y);
            y.iter().zip(&scale).map(|(v, s)| v / s).collect()
        };
        let mut x = scaled_solve(&self.factor, &rhs);
        let defect: Vec<f64> = (0..k)
            .map(|p| rhs[p] - dot(&gram[p * k..(p + 1) * k], &x))
            .collect();
        let correction = scaled_solve(&self.factor, &defect);
        for (v, d) in x.iter_mut().zip(&correction) {
            *v += d;
        }
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut ax = vec![0.0; n];
        for (&j, &xj) in cols.iter().zip(&x) {
            for (out, a) in ax.iter_mut().zip(map.column(j).iter()) {
                *out += xj * a;
            }
        }
        let e: Vec<f64> = rows
            .iter()
            .zip(theta_rows)
            .map(|(&i, &s)| b[i] - ax[i] - lambda * s)
            .collect();
        Some((x, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Dictionary, Normalization};

    #[test]
    fn reaches_the_closed_form_of_an_orthogonal_design() {
        // Orthogonal columns of norms 2 and 0.5: x_j = soft(a_jᵀb, λ) / ‖a_j‖².
        let a = Dictionary::from_col_major(
            3,
            2,
            &[2.0, 0.0, 0.0, 0.0, 0.5, 0.0],
            Normalization::AsGiven,
        )
        .unwrap();
        let b = [1.0, -2.0, 0.3];
        let lambda = 0.1;
        let limits = PolishLimits {
            iterations: 16,
            pivot_tolerance: 1e-12,
            tolerance: 1e-10,
        };
        let out = feature_sign(&a, &b, lambda, false, &[], &[], &limits);
        let expected = [(2.0 - 0.1) / 4.0, -(1.0 - 0.1) / 0.25];
        assert_eq!(out.support.len(), 2);
        for ((_, v), w) in out.support.iter().zip(expected) {
            assert!((v - w).abs() < 1e-12, "{v} vs {w}");
        }
        // With the identity block, row 1 goes to its identity atom (whose correlation is
        // twice column 1's) and row 2 (0.3 > λ) clips: e = (0, −1.9, 0.2).
        let out = feature_sign(&a, &b, lambda, true, &[], &[], &limits);
        assert_eq!(out.support.len(), 1);
        assert!((out.support[0].1 - expected[0]).abs() < 1e-12);
        for (v, w) in out.e.iter().zip([0.0, -1.9, 0.2]) {
            assert!((v - w).abs() < 1e-12, "{:?}", out.e);
        }
    }
}
