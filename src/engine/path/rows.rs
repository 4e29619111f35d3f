//! The path's per-row arithmetic: the residual's values, the innovation, the step at which a
//! row changes side (quadratic ↔ clipped) and the vectorised scan for the first such event,
//! and where a BPDN segment crosses the residual sphere.

use super::NONE;
use crate::engine::kernels::dot;

/// The residual's values: z on quadratic rows, λσ on clipped rows.
pub(super) fn residual_values<'a>(
    z: &'a [f64],
    clip: &'a [f64],
    lambda: f64,
) -> impl Iterator<Item = f64> + 'a {
    z.iter()
        .zip(clip)
        .map(move |(&z, &s)| if s != 0.0 { lambda * s } else { z })
}

/// The innovation `e`: `z − λσ` on clipped rows, 0 elsewhere (empty without the identity).
pub(in crate::engine) fn innovation(
    z: &[f64],
    clip: &[f64],
    lambda: f64,
    identity: bool,
) -> Vec<f64> {
    if !identity {
        return Vec::new();
    }
    z.iter()
        .zip(clip)
        .map(|(&z, &s)| if s != 0.0 { z - lambda * s } else { 0.0 })
        .collect()
}

/// Smallest γ ≥ 0 with `‖r − γu‖₂ = ε`, if the segment crosses that sphere.
pub(super) fn first_crossing(r: &[f64], u: &[f64], eps: f64) -> Option<f64> {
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
pub(super) const ROW_LANES: usize = 4;

/// The step γ ≥ 0 at which row i changes side at λ (∞ when it does not): a quadratic row
/// (`σ = 0`) clips when `|z − γv| = λ − γ`, a clipped row returns when its innovation
/// `σ(z − γv) − (λ − γ)` reaches 0. Branch-free, so a block of rows vectorises.
#[inline(always)]
pub(super) fn row_step(lambda: f64, z: f64, v: f64, sigma: f64) -> f64 {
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
pub(super) fn scan_rows_body(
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
