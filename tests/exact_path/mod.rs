//! The lasso path written out for small problems, independent of the engine: the breakpoints
//! λ_k of `min λ‖α‖₁ + ½‖Dα − b‖²` with D given as explicit columns (the identity block, when
//! wanted, appended as unit columns), and problems with general column norms. Dense Gaussian
//! elimination, meant for a handful of atoms.
#![allow(dead_code)]

use l1place::engine::{Dictionary, Normalization};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Solves `G d = s` by Gaussian elimination with partial pivoting on the Jacobi-scaled
/// system (columns may have any norm); `None` when singular.
fn solve(g: Vec<Vec<f64>>, s: Vec<f64>) -> Option<Vec<f64>> {
    let k = s.len();
    let w: Vec<f64> = (0..k).map(|p| g[p][p].sqrt()).collect();
    let mut g: Vec<Vec<f64>> = (0..k)
        .map(|p| (0..k).map(|q| g[p][q] / (w[p] * w[q])).collect())
        .collect();
    let mut s: Vec<f64> = (0..k).map(|p| s[p] / w[p]).collect();
    for col in 0..k {
        let pivot = (col..k).max_by(|&p, &q| g[p][col].abs().total_cmp(&g[q][col].abs()))?;
        if g[pivot][col].abs() < 1e-14 {
            return None;
        }
        g.swap(col, pivot);
        s.swap(col, pivot);
        for row in col + 1..k {
            let f = g[row][col] / g[col][col];
            let (upper, lower) = g.split_at_mut(row);
            for (target, p) in lower[0][col..].iter_mut().zip(&upper[col][col..]) {
                *target -= f * p;
            }
            s[row] -= f * s[col];
        }
    }
    let mut d = vec![0.0; k];
    for row in (0..k).rev() {
        let tail: f64 = (row + 1..k).map(|c| g[row][c] * d[c]).sum();
        d[row] = (s[row] - tail) / g[row][row];
    }
    Some((0..k).map(|p| d[p] / w[p]).collect())
}

/// The breakpoints of the lasso path over `atoms` (each of length n) from λ₀ = ‖Dᵀb‖∞ down
/// to `lambda_min`, in decreasing order, λ₀ first.
pub fn breakpoints(atoms: &[Vec<f64>], b: &[f64], lambda_min: f64) -> Vec<f64> {
    path(atoms, b, lambda_min).0
}

/// The coefficients of every atom at `lambda` (the end of the path run down to it).
pub fn solution(atoms: &[Vec<f64>], b: &[f64], lambda: f64) -> Vec<f64> {
    path(atoms, b, lambda).1
}

/// The breakpoints down to `lambda_min` and the coefficients there.
pub fn path(atoms: &[Vec<f64>], b: &[f64], lambda_min: f64) -> (Vec<f64>, Vec<f64>) {
    let count = atoms.len();
    let mut x = vec![0.0; count];
    let mut c: Vec<f64> = atoms.iter().map(|a| dot(a, b)).collect();
    let first = (0..count).max_by(|&p, &q| c[p].abs().total_cmp(&c[q].abs()));
    let Some(first) = first else {
        return (Vec::new(), x);
    };
    if c[first].abs() <= lambda_min {
        return (vec![c[first].abs()], x);
    }
    let mut lambda = c[first].abs();
    let mut out = vec![lambda];
    let mut active = vec![first];
    let mut signs = vec![c[first].signum()];
    // An atom that just left sits on the bound: its own crossing (γ ≈ 0) is not an entry.
    let mut left = None;
    for _ in 0..8 * count {
        let g: Vec<Vec<f64>> = (active.iter())
            .map(|&p| active.iter().map(|&q| dot(&atoms[p], &atoms[q])).collect())
            .collect();
        // At each knot, x_S and c from scratch (no drift): x_S = G⁻¹(D_Sᵀb − λs).
        let rhs: Vec<f64> = (active.iter().zip(&signs))
            .map(|(&p, s)| dot(&atoms[p], b) - lambda * s)
            .collect();
        let Some(xs) = solve(g.clone(), rhs) else {
            break;
        };
        x.iter_mut().for_each(|v| *v = 0.0);
        let mut r = b.to_vec();
        for (&p, xp) in active.iter().zip(&xs) {
            x[p] = *xp;
            for (ri, ai) in r.iter_mut().zip(&atoms[p]) {
                *ri -= xp * ai;
            }
        }
        c = atoms.iter().map(|a| dot(a, &r)).collect();
        let Some(d) = solve(g, signs.clone()) else {
            break;
        };
        // Along λ − γ: x_S += γ d, c_k −= γ v_k with v_k = a_kᵀ D_S d (v = s on the support).
        let mut u = vec![0.0; b.len()];
        for (&p, dp) in active.iter().zip(&d) {
            for (ui, ai) in u.iter_mut().zip(&atoms[p]) {
                *ui += dp * ai;
            }
        }
        let v: Vec<f64> = atoms.iter().map(|a| dot(a, &u)).collect();
        let mut step = (lambda - lambda_min, None::<usize>, false);
        for k in (0..count).filter(|k| !active.contains(k)) {
            let roots = [
                (1.0, (lambda - c[k]) / (1.0 - v[k])),
                (-1.0, (lambda + c[k]) / (1.0 + v[k])),
            ];
            for (bound, gamma) in roots {
                let gamma = match left {
                    // The atom that just left sits on its own bound: only the other counts.
                    Some((j, sign)) if j == k && sign == bound => continue,
                    Some((j, _)) if j == k => gamma,
                    // An atom at or over the bound (rounding) enters at once.
                    _ if c[k].abs() >= lambda => 0.0,
                    _ => gamma,
                };
                if gamma >= 0.0 && gamma < step.0 {
                    step = (gamma, Some(k), true);
                }
            }
        }
        for (p, (&j, dj)) in active.iter().zip(&d).enumerate() {
            // Only a coefficient of its own sign can reach zero (one that just entered is 0,
            // or a rounding away from it).
            if x[j] * signs[p] <= 0.0 {
                continue;
            }
            let gamma = -x[j] / dj;
            if gamma > 0.0 && gamma < step.0 {
                step = (gamma, Some(p), false);
            }
        }
        let (gamma, which, enters) = step;
        for (&j, dj) in active.iter().zip(&d) {
            x[j] += gamma * dj;
        }
        for (ck, vk) in c.iter_mut().zip(&v) {
            *ck -= gamma * vk;
        }
        lambda -= gamma;
        left = None;
        match which {
            None => break,
            Some(k) if enters => {
                active.push(k);
                signs.push(c[k].signum());
            }
            Some(p) => {
                left = Some((active[p], signs[p]));
                x[active[p]] = 0.0;
                active.remove(p);
                signs.remove(p);
            }
        }
        out.push(lambda);
    }
    (out, x)
}

/// A problem with general column norms: `n × m` Gaussian, column j scaled by
/// `10^(lo + (hi − lo)·u_j)` (u_j uniform), b Gaussian; from `seed`. Returns the raw columns,
/// the dictionary on them as given, and b.
pub fn general_norms(
    seed: u64,
    n: usize,
    m: usize,
    lo: f64,
    hi: f64,
) -> (Vec<Vec<f64>>, Dictionary, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = move || {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random::<f64>();
        let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        (z, u2)
    };
    let mut columns = Vec::with_capacity(m);
    for _ in 0..m {
        let (_, u) = normal();
        let scale = 10f64.powf(lo + (hi - lo) * u);
        columns.push((0..n).map(|_| normal().0 * scale).collect::<Vec<f64>>());
    }
    let b: Vec<f64> = (0..n).map(|_| normal().0).collect();
    let data: Vec<f64> = columns.iter().flatten().copied().collect();
    let dictionary = Dictionary::from_col_major(n, m, &data, Normalization::AsGiven).unwrap();
    (columns, dictionary, b)
}

/// The atoms of `D`: the columns, then the unit columns of the identity when `identity`.
pub fn atoms(columns: &[Vec<f64>], n: usize, identity: bool) -> Vec<Vec<f64>> {
    let mut atoms = columns.to_vec();
    if identity {
        for i in 0..n {
            let mut unit = vec![0.0; n];
            unit[i] = 1.0;
            atoms.push(unit);
        }
    }
    atoms
}
