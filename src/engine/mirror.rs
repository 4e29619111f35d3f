//! A single-precision copy of the map for the screening pass, with a proven error bound.
//!
//! The passes over the whole map (the certificate `Aᵀr`, the first correlations `Aᵀb` when
//! the caller has none) read every value of A, and on a large map they are bound by memory.
//! Read from an `f32` copy and summed in `f64`, the same pass moves half the bytes. Its result
//! is not the answer: it only decides which columns *could* reach the bound λ. Each column
//! keeps a factor `ρ_j` with `|ĉ_j − aⱼᵀv| ≤ ρ_j‖v‖₂`, where `ĉ_j` is this pass's value:
//! by Cauchy–Schwarz the rounding of the copy contributes at most `‖a_j − â_j‖₂‖v‖₂`, and the
//! `f64` sum of n products at most `γ_{n+4}‖â_j‖₂‖v‖₂`. The columns whose bound can reach λ
//! are then computed exactly in `f64`, so the certificate and the answer stay in `f64`.

/// Unit roundoff of `f64`.
const F64_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// The `f32` copy of one column and its error factor `ρ` (infinite when a value does not fit
/// in `f32`: such a column is always computed exactly).
pub fn single_column(column: &[f64], out: &mut Vec<f32>) -> f64 {
    let start = out.len();
    out.extend(column.iter().map(|&v| v as f32));
    let copy = &out[start..];
    let mut error = 0.0f64;
    let mut norm = 0.0f64;
    for (&v, &s) in column.iter().zip(copy) {
        if !s.is_finite() {
            return f64::INFINITY;
        }
        let s = f64::from(s);
        error += (v - s) * (v - s);
        norm += s * s;
    }
    // The two norms are themselves rounded: a relative margin far above that rounding.
    let margin = 1.0 + 1e-6;
    let terms = column.len() as f64 + 4.0;
    let gamma = terms * F64_ROUNDOFF / (1.0 - terms * F64_ROUNDOFF);
    (error.sqrt() + gamma * norm.sqrt()) * margin
}

/// `out[j] = Σᵢ copy[j·n + i]·v[i]` summed in `f64`, for every column of the column-major `copy`.
pub fn correlate_single(copy: &[f32], n: usize, v: &[f64], out: &mut [f64]) {
    if n == 0 {
        out.fill(0.0);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if super::kernels::has_avx2_fma() {
            // SAFETY: the CPU was just checked to support the features the function enables.
            unsafe { correlate_single_avx2(copy, n, v, out) };
            return;
        }
    }
    for (column, o) in copy.chunks_exact(n).zip(out.iter_mut()) {
        *o = column_dot(column, v);
    }
}

/// One column's product, in four partial sums (the arithmetic of the four-column kernel below,
/// so a column's value does not depend on the columns computed with it).
#[inline(always)]
pub(super) fn column_dot(column: &[f32], v: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let chunks = column.chunks_exact(4);
    let tail = chunks.remainder();
    for (c, w) in chunks.zip(v.chunks_exact(4)) {
        for ((lane, &a), &b) in lanes.iter_mut().zip(c).zip(w) {
            *lane = f64::from(a).mul_add(b, *lane);
        }
    }
    let start = column.len() - tail.len();
    let rest: f64 = tail
        .iter()
        .zip(&v[start..])
        .map(|(&a, &b)| f64::from(a) * b)
        .sum();
    (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + rest
}

/// Four columns at a time, so each load of `v` serves four of them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn correlate_single_avx2(copy: &[f32], n: usize, v: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    assert!(v.len() >= n && copy.len() >= out.len() * n);
    let quads = n / 4;
    let groups = out.len() / 4;
    let (a, w) = (copy.as_ptr(), v.as_ptr());
    for g in 0..groups {
        let mut sums = [_mm256_setzero_pd(); 4];
        for c in 0..quads {
            // SAFETY: 4c + 3 < n ≤ v.len(), and column 4g + q < out.len() has its n values
            // at (4g + q)·n within `copy` (both asserted above).
            let x = _mm256_loadu_pd(w.add(4 * c));
            for (q, sum) in sums.iter_mut().enumerate() {
                let column = a.add((4 * g + q) * n + 4 * c);
                *sum = _mm256_fmadd_pd(_mm256_cvtps_pd(_mm_loadu_ps(column)), x, *sum);
            }
        }
        for (q, sum) in sums.into_iter().enumerate() {
            let j = 4 * g + q;
            let mut lanes = [0.0f64; 4];
            _mm256_storeu_pd(lanes.as_mut_ptr(), sum);
            let column = &copy[j * n..(j + 1) * n];
            let rest: f64 = column[4 * quads..]
                .iter()
                .zip(&v[4 * quads..n])
                .map(|(&a, &b)| f64::from(a) * b)
                .sum();
            out[j] = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + rest;
        }
    }
    for j in 4 * groups..out.len() {
        out[j] = column_dot(&copy[j * n..(j + 1) * n], v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::test_values::values;

    #[test]
    fn the_single_pass_stays_within_its_bound_of_the_exact_product() {
        for (n, m) in [(1, 3), (5, 7), (48, 41), (130, 9)] {
            let data = values(n * m, 3 + n as u64);
            let scales = [1e-30, 1e-3, 1.0, 1e3, 1e30];
            let data: Vec<f64> = data
                .chunks(n)
                .enumerate()
                .flat_map(|(j, c)| c.iter().map(move |v| v * scales[j % scales.len()]))
                .collect();
            let mut copy = Vec::new();
            let errors: Vec<f64> = data
                .chunks(n)
                .map(|c| single_column(c, &mut copy))
                .collect();
            let v = values(n, 99);
            let v_norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut out = vec![f64::NAN; m];
            correlate_single(&copy, n, &v, &mut out);
            for (j, column) in data.chunks(n).enumerate() {
                let exact: f64 = column.iter().zip(&v).map(|(a, b)| a * b).sum();
                let bound = errors[j] * v_norm;
                assert!(
                    (out[j] - exact).abs() <= bound,
                    "n {n} column {j}: {} vs {exact}, bound {bound}",
                    out[j]
                );
                let norm = column.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(bound <= 1e-6 * norm * v_norm, "bound {bound} too loose");
            }
        }
    }

    #[test]
    fn a_value_beyond_single_precision_has_an_infinite_bound() {
        let mut copy = Vec::new();
        assert_eq!(single_column(&[1e300, 1.0], &mut copy), f64::INFINITY);
        assert!(single_column(&[1e-300, 1.0], &mut copy).is_finite());
    }
}
