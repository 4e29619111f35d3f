//! The engine's dense products on contiguous `f64` data: dot products, the products of a
//! block of columns with a vector (`Cᵀv`, `Cx`) and of listed columns of the map. Compiled
//! for AVX2 + FMA when the CPU has them (checked at run time), four columns per load of the
//! shared vector; plain Rust otherwise. The shapes they serve are small (k active columns of
//! a few hundred values, the working set's columns), where a general matrix-product library
//! spends much of its time dispatching.

/// `xᵀy`.
#[inline(always)]
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    // Four partial sums, so the compiler can keep them in one vector register.
    lanes_dot::<4>(x, y)
}

/// Whether the CPU has AVX2 and FMA, which the `target_feature` kernels of the engine need.
#[cfg(target_arch = "x86_64")]
pub(super) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// `xᵀy` for long vectors (a column of the map): compiled for AVX2 when the CPU has it, in
/// sixteen partial sums (four independent vector chains).
pub fn long_dot(x: &[f64], y: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            // SAFETY: the CPU was just checked to support the features the function enables.
            return unsafe { long_dot_avx2(x, y) };
        }
    }
    lanes_dot::<16>(x, y)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn long_dot_avx2(x: &[f64], y: &[f64]) -> f64 {
    lanes_dot::<16>(x, y)
}

/// `out[j] = a_jᵀv` for the listed columns `j` of the column-major `data` (columns of `n`
/// values): four columns at a time on AVX2, so each load of `v` serves four of them.
pub fn listed_dots(data: &[f64], n: usize, columns: &[usize], v: &[f64], out: &mut [f64]) {
    let count = data.len().checked_div(n).unwrap_or(0);
    assert!(
        v.len() >= n && columns.iter().all(|&j| j < count && j < out.len()),
        "listed column out of range"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            // SAFETY: the CPU supports the features, and every listed column lies within
            // `data` and `out` (asserted above).
            unsafe { listed_dots_avx2(data, n, columns, v, out) };
            return;
        }
    }
    for &j in columns {
        out[j] = lanes_dot::<4>(&data[j * n..(j + 1) * n], &v[..n]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn listed_dots_avx2(data: &[f64], n: usize, columns: &[usize], v: &[f64], out: &mut [f64]) {
    dots_avx2(data, n, columns.len(), |p| columns[p], v, out);
}

/// `out[j] = a_jᵀv` for every column `j` of the column-major block `data` (columns of `n`
/// values, `out.len()` of them; `v` has `n` values).
pub fn block_dots(data: &[f64], n: usize, v: &[f64], out: &mut [f64]) {
    if n == 0 {
        out.fill(0.0);
        return;
    }
    assert!(
        v.len() >= n && data.len() >= n * out.len(),
        "block product out of range"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            // SAFETY: the CPU supports the features, and the `out.len()` columns lie within
            // `data` (asserted above).
            unsafe { dots_avx2(data, n, out.len(), |p| p, v, out) };
            return;
        }
    }
    for (column, o) in data.chunks_exact(n.max(1)).zip(out.iter_mut()) {
        *o = lanes_dot::<4>(column, &v[..n]);
    }
}

/// `out[column(p)] = a_{column(p)}ᵀv` for `p < count`, four columns per load of `v`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn dots_avx2(
    data: &[f64],
    n: usize,
    count: usize,
    column: impl Fn(usize) -> usize,
    v: &[f64],
    out: &mut [f64],
) {
    use std::arch::x86_64::*;
    let quads = n / 4;
    let w = v.as_ptr();
    let groups = count / 4;
    for g in 0..groups {
        let js = [0, 1, 2, 3].map(|q| column(4 * g + q));
        let starts: [*const f64; 4] = js.map(|j| data.as_ptr().add(j * n));
        let mut sums = [_mm256_setzero_pd(); 4];
        for c in 0..quads {
            // SAFETY: 4c + 3 < n ≤ v.len(), and each column has its n values within `data`
            // (the callers assert both).
            let x = _mm256_loadu_pd(w.add(4 * c));
            for (sum, start) in sums.iter_mut().zip(starts) {
                *sum = _mm256_fmadd_pd(_mm256_loadu_pd(start.add(4 * c)), x, *sum);
            }
        }
        for (sum, j) in sums.into_iter().zip(js) {
            let mut lanes = [0.0f64; 4];
            _mm256_storeu_pd(lanes.as_mut_ptr(), sum);
            let values = &data[j * n..(j + 1) * n];
            let rest: f64 = (values[4 * quads..].iter().zip(&v[4 * quads..n]))
                .map(|(a, b)| a * b)
                .sum();
            out[j] = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + rest;
        }
    }
    // The last columns with the same arithmetic as a group's, so that a column's value does
    // not depend on the columns listed with it (a map split across shards computes each
    // shard's columns alone and must agree with one process bit for bit).
    for p in 4 * groups..count {
        let j = column(p);
        out[j] = fused_dot(&data[j * n..(j + 1) * n], &v[..n]);
    }
}

/// `xᵀy` in four fused multiply-add lanes, reduced as the four-column kernel reduces them.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn fused_dot(x: &[f64], y: &[f64]) -> f64 {
    let quads = x.len() / 4;
    let mut lanes = [0.0f64; 4];
    for (a, b) in x.chunks_exact(4).zip(y.chunks_exact(4)) {
        for ((lane, ai), bi) in lanes.iter_mut().zip(a).zip(b) {
            *lane = ai.mul_add(*bi, *lane);
        }
    }
    let rest: f64 = (x[4 * quads..].iter().zip(&y[4 * quads..]))
        .map(|(a, b)| a * b)
        .sum();
    (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + rest
}

/// `out = C x` for the column-major block `data` of `n`-value columns, `x.len()` of them
/// (`out` has `n` values).
pub fn block_times(data: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    assert!(
        out.len() == n && data.len() >= n * x.len(),
        "block product out of range"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            // SAFETY: the CPU supports the features, and the `x.len()` columns lie within
            // `data` (asserted above).
            unsafe { block_times_avx2(data, n, x, out) };
            return;
        }
    }
    out.fill(0.0);
    for (column, &xj) in data.chunks_exact(n.max(1)).zip(x) {
        for (o, &a) in out.iter_mut().zip(column) {
            *o += a * xj;
        }
    }
}

/// [`block_times`] four columns per pass over `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn block_times_avx2(data: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    out.fill(0.0);
    let quads = n / 4;
    let o = out.as_mut_ptr();
    let mut groups = x.chunks_exact(4);
    let mut j = 0;
    for group in &mut groups {
        let base = data.as_ptr().add(j * n);
        let scales = [0, 1, 2, 3].map(|q| _mm256_set1_pd(group[q]));
        for c in 0..quads {
            // SAFETY: 4c + 3 < n = out.len(), and columns j..j + 4 have their n values
            // within `data` (asserted by the caller).
            let mut acc = _mm256_loadu_pd(o.add(4 * c));
            for (q, scale) in scales.iter().enumerate() {
                acc = _mm256_fmadd_pd(_mm256_loadu_pd(base.add(q * n + 4 * c)), *scale, acc);
            }
            _mm256_storeu_pd(o.add(4 * c), acc);
        }
        for i in 4 * quads..n {
            for (q, &xq) in group.iter().enumerate() {
                out[i] += data[(j + q) * n + i] * xq;
            }
        }
        j += 4;
    }
    for &xj in groups.remainder() {
        for (o, &a) in out.iter_mut().zip(&data[j * n..(j + 1) * n]) {
            *o += a * xj;
        }
        j += 1;
    }
}

/// `xᵀy` in `L` partial sums, summed pairwise at the end.
#[inline(always)]
fn lanes_dot<const L: usize>(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut lanes = [0.0f64; L];
    for (a, b) in x.chunks_exact(L).zip(y.chunks_exact(L)) {
        for ((lane, ai), bi) in lanes.iter_mut().zip(a).zip(b) {
            *lane += ai * bi;
        }
    }
    let tail = n - n % L;
    let rest: f64 = x[tail..].iter().zip(&y[tail..]).map(|(a, b)| a * b).sum();
    let mut width = L;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            lanes[i] += lanes[i + width];
        }
    }
    lanes[0] + rest
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(count: usize, seed: usize) -> Vec<f64> {
        (0..count)
            .map(|i| (((i + seed) * 37) % 101) as f64 - 50.0)
            .collect()
    }

    #[test]
    fn listed_dots_match_the_plain_dot_products() {
        for n in [1, 3, 4, 7, 48, 1261] {
            let data: Vec<f64> = (0..9 * n).map(|i| ((i * 37) % 101) as f64 - 50.0).collect();
            let v: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
            let columns = [8, 0, 3, 3, 5, 1, 7];
            let mut out = vec![f64::NAN; 9];
            listed_dots(&data, n, &columns, &v, &mut out);
            for j in 0..9 {
                let column = &data[j * n..(j + 1) * n];
                let want: f64 = column.iter().zip(&v).map(|(a, b)| a * b).sum();
                if columns.contains(&j) {
                    assert!(
                        (out[j] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                        "n {n} j {j}"
                    );
                } else {
                    assert!(out[j].is_nan(), "column {j} was not listed");
                }
            }
        }
    }

    #[test]
    fn a_listed_column_has_the_same_value_in_any_company() {
        for n in [1, 5, 48, 130] {
            let data = crate::engine::test_values::values(9 * n, 41 + n as u64);
            let v = crate::engine::test_values::values(n, 3);
            let mut together = vec![0.0; 9];
            listed_dots(&data, n, &(0..9).collect::<Vec<_>>(), &v, &mut together);
            for j in 0..9 {
                let mut alone = vec![0.0; 9];
                listed_dots(&data, n, &[j], &v, &mut alone);
                assert_eq!(
                    alone[j].to_bits(),
                    together[j].to_bits(),
                    "n {n} column {j}"
                );
            }
        }
    }

    #[test]
    fn block_products_match_the_plain_sums() {
        for n in [0, 1, 3, 4, 7, 48, 1261] {
            for k in [0, 1, 3, 4, 5, 9] {
                let data = values(n * k, n + k);
                let v = values(n, 7);
                let x = values(k, 3);
                let mut dots = vec![f64::NAN; k];
                block_dots(&data, n, &v, &mut dots);
                let mut times = vec![f64::NAN; n];
                block_times(&data, n, &x, &mut times);
                for j in 0..k {
                    let want: f64 = (0..n).map(|i| data[j * n + i] * v[i]).sum();
                    assert!(
                        (dots[j] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                        "n {n} k {k} j {j}"
                    );
                }
                for i in 0..n {
                    let want: f64 = (0..k).map(|j| data[j * n + i] * x[j]).sum();
                    assert!(
                        (times[i] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                        "n {n} k {k} i {i}"
                    );
                }
            }
        }
    }
}
