//! Optimality certificate of the lasso (6): with residual `r = b − Dα` and correlations
//! `c = Dᵀr`, α is optimal iff `|c_j| ≤ λ` for every atom, with `c_j = λ·sign(α_j)` on the
//! support. [`Certificate::lasso`] returns the worst violation of these conditions together with
//! the primal objective, a dual-feasible objective and their gap.

use super::scan::max_abs;
use super::{Dictionary, Problem};
use faer::{linalg::matmul::matmul, Accum, ColMut, ColRef, MatRef, Par};

/// Worst KKT violation, objective and duality gap of a lasso point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// `max_j` of `(|c_j| − λ)₊` off the support and `|c_j − λ sign α_j|` on it.
    pub kkt_violation: f64,
    /// Primal objective `λ‖α‖₁ + ½‖r‖²`.
    pub objective: f64,
    /// Gap to the dual objective at the scaled feasible point `θ = r·min(1, λ/‖c‖∞)`.
    pub duality_gap: f64,
}

/// `out = Aᵀ v` for the columns of `dictionary` (one dense product).
pub fn correlate(dictionary: &Dictionary, v: &[f64], out: &mut [f64]) {
    correlate_matrix(dictionary.as_mat(), v, out);
}

/// `out = Aᵀ v` for any column-major view `A` (one dense product).
pub fn correlate_matrix(a: MatRef<'_, f64>, v: &[f64], out: &mut [f64]) {
    if a.ncols() == 0 {
        return;
    }
    if a.nrows() == 0 {
        out.fill(0.0);
        return;
    }
    let dst = ColMut::from_slice_mut(out);
    let rhs = ColRef::from_slice(v);
    matmul(
        dst.as_mat_mut(),
        Accum::Replace,
        a.transpose(),
        rhs.as_mat(),
        1.0,
        Par::Seq,
    );
}

/// `r = b − A x − e` (the `e` term only when `e` is non-empty).
pub fn residual(dictionary: &Dictionary, b: &[f64], x: &[f64], e: &[f64], r: &mut [f64]) {
    r.copy_from_slice(b);
    for (j, &xj) in x.iter().enumerate() {
        if xj != 0.0 {
            for (ri, ai) in r.iter_mut().zip(dictionary.column(j)) {
                *ri -= xj * ai;
            }
        }
    }
    for (ri, ei) in r.iter_mut().zip(e) {
        *ri -= ei;
    }
}

impl Certificate {
    /// Certificate of the point `(x, e)` for the lasso `problem`; λ is required.
    pub fn lasso(problem: &Problem<'_>, lambda: f64, x: &[f64], e: &[f64]) -> Certificate {
        let dictionary = problem.dictionary();
        let b = problem.observation();
        let mut r = vec![0.0; b.len()];
        residual(dictionary, b, x, e, &mut r);
        let mut c = vec![0.0; x.len()];
        correlate(dictionary, &r, &mut c);
        let e: Vec<f64> = match (problem.has_identity(), e.is_empty()) {
            (false, _) => Vec::new(),
            (true, true) => vec![0.0; b.len()],
            (true, false) => e.to_vec(),
        };
        Certificate::from_correlations(lambda, b, &r, &c, x, &e)
    }

    /// Certificate from the residual `r = b − Ax − e` and the column correlations `c = Aᵀr`
    /// already computed; `e` is empty when there is no identity block (else of length n, and
    /// the identity atoms' correlations are `r` itself).
    pub fn from_correlations(
        lambda: f64,
        b: &[f64],
        r: &[f64],
        c: &[f64],
        x: &[f64],
        e: &[f64],
    ) -> Certificate {
        let support: Vec<(usize, f64)> = x
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, &v)| (j, v))
            .collect();
        Certificate::from_support(lambda, b, r, c, &support, e)
    }

    /// As [`Certificate::from_correlations`] with the columns' coefficients given as their
    /// support `(j, x_j)`: one vectorised pass over `c`, whatever the number of columns.
    pub fn from_support(
        lambda: f64,
        b: &[f64],
        r: &[f64],
        c: &[f64],
        support: &[(usize, f64)],
        e: &[f64],
    ) -> Certificate {
        Certificate::from_parts(lambda, b, r, max_abs(c), |j| c[j], support, e)
    }

    /// As [`Certificate::from_support`] from the correlations a sharded map gathers: `exact`
    /// holds `(j, c_j)` by increasing `j` for every column that can reach λ and every column
    /// of the support, and `rest_max` (below λ) bounds `|c_j|` over all the others. Those
    /// others cannot change the certificate, so it is the one the whole of `c` gives.
    pub fn from_gathered(
        lambda: f64,
        b: &[f64],
        r: &[f64],
        exact: &[(usize, f64)],
        rest_max: f64,
        support: &[(usize, f64)],
        e: &[f64],
    ) -> Certificate {
        let values: Vec<f64> = exact.iter().map(|&(_, c)| c).collect();
        let column_max = max_abs(&values).max(rest_max);
        let lookup = |j: usize| match exact.binary_search_by_key(&j, |&(i, _)| i) {
            Ok(at) => exact[at].1,
            Err(_) => f64::NAN,
        };
        Certificate::from_parts(lambda, b, r, column_max, lookup, support, e)
    }

    /// The certificate from `max_j |c_j|` over the columns and each support column's `c_j`.
    fn from_parts(
        lambda: f64,
        b: &[f64],
        r: &[f64],
        column_max: f64,
        c: impl Fn(usize) -> f64,
        support: &[(usize, f64)],
        e: &[f64],
    ) -> Certificate {
        // Off the support the violation is (|c_j| − λ)₊; on it |c_j − λ·sign x_j|, which is
        // never smaller, so the maximum over all columns of the first and over the support of
        // the second is the exact worst violation.
        let violation = |coef: f64, corr: f64| {
            if coef != 0.0 {
                (corr - lambda * coef.signum()).abs()
            } else {
                (corr.abs() - lambda).max(0.0)
            }
        };
        let identity_corr: &[f64] = if e.is_empty() { &[] } else { r };
        let c_max = column_max.max(max_abs(identity_corr));
        let mut kkt = (column_max - lambda).max(0.0);
        for &(j, coef) in support {
            kkt = kkt.max(violation(coef, c(j)));
        }
        for (&coef, &corr) in e.iter().zip(identity_corr) {
            kkt = kkt.max(violation(coef, corr));
        }
        let l1: f64 = support.iter().map(|(_, v)| v.abs()).sum::<f64>()
            + e.iter().map(|v| v.abs()).sum::<f64>();
        let rr: f64 = r.iter().map(|v| v * v).sum();
        let objective = lambda * l1 + 0.5 * rr;
        let scale = if c_max > lambda { lambda / c_max } else { 1.0 };
        let theta_b: f64 = r.iter().zip(b).map(|(ri, bi)| ri * bi).sum::<f64>() * scale;
        let dual = theta_b - 0.5 * rr * scale * scale;
        Certificate {
            kkt_violation: kkt,
            objective,
            duality_gap: (objective - dual).max(0.0),
        }
    }
}
