//! Principal-component projection fitted on a training set, for descriptors too long to code
//! quickly (CENTRIST has 7874 values). With `X` the `m × n` training descriptors and `μ` their
//! mean, the axes `u_1 … u_k` are the leading eigenvectors of the scatter `(X − μ)ᵀ(X − μ)`,
//! computed through the `m × m` Gram matrix `(X − μ)(X − μ)ᵀ = V Λ Vᵀ` when `m < n`
//! (`u_i = (X − μ)ᵀ v_i / √λ_i`). A descriptor `d` maps to `P(d) = Uᵀ(d − μ) / ‖Uᵀ(d − μ)‖₂`,
//! unit norm like every descriptor. With whitening of strength `w ∈ [0, 1]`
//! ([`Pca::whitened`]) coordinate i is divided by `σ_i^w` first (`σ_i²` the variance along
//! `u_i`; `w = 1` is full whitening, `w = ½` the square-root compromise), so the leading axes no
//! longer dominate every cosine. Fit it on the training split only.

use faer::{linalg::matmul::matmul, Accum, ColMut, ColRef, Mat, MatRef, Par, Side};

use super::{FeatureError, Result};

/// A fitted projection onto the leading principal axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    mean: Vec<f64>,
    /// `k × n`, one unit axis per row (row-major).
    axes: Vec<f64>,
    /// The axes rounded to `f32`, read instead of `axes` by [`Pca::coordinates`] when set
    /// ([`Pca::with_f32_axes`]).
    axes_f32: Option<Vec<f32>>,
    /// Divisor of each coordinate (1 without whitening).
    scale: Vec<f64>,
    /// Variance along each axis.
    variances: Vec<f64>,
    dim: usize,
    components: usize,
}

/// How the axes are computed: through the `m × m` Gram matrix or the `n × n` scatter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    Gram,
    Scatter,
}

impl Pca {
    /// Fits `components` axes on `data` (each of one length); at most `min(m − 1, n)` axes
    /// with a non-zero variance exist, asking for more is an error naming both numbers.
    pub fn fit(data: &[Vec<f64>], components: usize) -> Result<Pca> {
        let route = if data.len() < data.first().map_or(0, Vec::len) {
            Route::Gram
        } else {
            Route::Scatter
        };
        Self::fit_by(data, components, route)
    }

    /// Checks the fitting input and returns (descriptors, length).
    fn check_fit(data: &[Vec<f64>], components: usize) -> Result<(usize, usize)> {
        let m = data.len();
        let n = data.first().map_or(0, Vec::len);
        let bad = |msg: String| Err(FeatureError::InvalidProjection(msg));
        if components == 0 {
            return bad("the number of components must be at least 1, got 0".into());
        }
        if m < 2 || n == 0 {
            return bad(format!(
                "fitting needs at least 2 non-empty descriptors, got {m}"
            ));
        }
        if let Some((k, d)) = data.iter().enumerate().find(|(_, d)| d.len() != n) {
            return bad(format!(
                "descriptor {k} has length {}, the first has {n}",
                d.len()
            ));
        }
        if let Some(k) = data.iter().position(|d| d.iter().any(|v| !v.is_finite())) {
            return bad(format!("descriptor {k} is not finite"));
        }
        let most = (m - 1).min(n);
        if components > most {
            return bad(format!(
                "{components} components asked, {m} descriptors of length {n} give at most {most}"
            ));
        }
        Ok((m, n))
    }

    fn fit_by(data: &[Vec<f64>], components: usize, route: Route) -> Result<Pca> {
        let (m, n) = Self::check_fit(data, components)?;
        let bad = |msg: String| Err(FeatureError::InvalidProjection(msg));
        let mut mean = vec![0.0; n];
        for d in data {
            mean.iter_mut().zip(d).for_each(|(a, v)| *a += v);
        }
        mean.iter_mut().for_each(|a| *a /= m as f64);
        let xc = Mat::from_fn(m, n, |i, j| data[i][j] - mean[j]);
        let mut axes = Vec::with_capacity(components * n);
        let mut variances = Vec::with_capacity(components);
        let denominator = (m - 1) as f64;
        if route == Route::Gram {
            let gram = &xc * xc.transpose();
            let eig = gram
                .self_adjoint_eigen(Side::Lower)
                .map_err(|e| FeatureError::InvalidProjection(format!("{e:?}")))?;
            let (u, s) = (eig.U(), eig.S().column_vector());
            for c in 0..components {
                let k = m - 1 - c;
                let lambda = s[k];
                if lambda.is_nan() || lambda <= 1e-12 * s[m - 1].max(f64::MIN_POSITIVE) {
                    return bad(format!(
                        "only {c} of the {components} components have a non-zero variance"
                    ));
                }
                let v = u.col(k);
                let axis = xc.transpose() * v;
                let scale = lambda.sqrt();
                axes.extend((0..n).map(|j| axis[j] / scale));
                variances.push(lambda / denominator);
            }
        } else {
            let scatter = xc.transpose() * &xc;
            let eig = scatter
                .self_adjoint_eigen(Side::Lower)
                .map_err(|e| FeatureError::InvalidProjection(format!("{e:?}")))?;
            let (u, s) = (eig.U(), eig.S().column_vector());
            for c in 0..components {
                let lambda = s[n - 1 - c];
                if lambda.is_nan() || lambda <= 1e-12 * s[n - 1].max(f64::MIN_POSITIVE) {
                    return bad(format!(
                        "only {c} of the {components} components have a non-zero variance"
                    ));
                }
                axes.extend((0..n).map(|j| u[(j, n - 1 - c)]));
                variances.push(lambda / denominator);
            }
        }
        Ok(Pca {
            mean,
            axes,
            axes_f32: None,
            scale: vec![1.0; components],
            variances,
            dim: n,
            components,
        })
    }

    /// The same axes with coordinate i divided by `σ_i^strength` (`strength` in `[0, 1]`:
    /// 0 leaves the projection as fitted, 1 whitens fully); a strength outside is an error.
    pub fn whitened(mut self, strength: f64) -> Result<Pca> {
        if !(0.0..=1.0).contains(&strength) {
            return Err(FeatureError::InvalidProjection(format!(
                "whitening strength must be in [0, 1], got {strength}"
            )));
        }
        self.scale = self
            .variances
            .iter()
            .map(|v| v.sqrt().powf(strength))
            .collect();
        Ok(self)
    }

    /// The same projection reading a copy of its axes rounded to `f32` (the products and sums
    /// stay `f64`): half the memory a projection streams (8,386 × 256 axes are 17 MB in
    /// `f64`), each coordinate off by at most `2⁻²⁴ Σ_j |u_ij (d − μ)_j|`.
    pub fn with_f32_axes(mut self) -> Pca {
        self.axes_f32 = Some(self.axes.iter().map(|&v| v as f32).collect());
        self
    }

    /// Variance of the training descriptors along each axis, largest first.
    pub fn variances(&self) -> &[f64] {
        &self.variances
    }

    /// Input descriptor length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of axes (output length).
    pub fn components(&self) -> usize {
        self.components
    }

    /// `Uᵀ(d − μ)` (each coordinate divided by its whitening scale), unnormalised.
    pub fn coordinates(&self, d: &[f64]) -> Result<Vec<f64>> {
        if d.len() != self.dim {
            return Err(FeatureError::InvalidProjection(format!(
                "descriptor of length {} given to a projection fitted on length {}",
                d.len(),
                self.dim
            )));
        }
        let centred: Vec<f64> = d.iter().zip(&self.mean).map(|(v, m)| v - m).collect();
        let mut out = vec![0.0; self.components];
        if let Some(axes) = &self.axes_f32 {
            dot_rows_f32(axes, &centred, &mut out);
            out.iter_mut().zip(&self.scale).for_each(|(c, s)| *c /= s);
            return Ok(out);
        }
        // One matrix–vector product (SIMD, several accumulators): a dot product summed in
        // order is bound by the latency of its additions.
        matmul(
            ColMut::from_slice_mut(&mut out).as_mat_mut(),
            Accum::Replace,
            MatRef::from_row_major_slice(&self.axes, self.components, self.dim),
            ColRef::from_slice(&centred).as_mat(),
            1.0,
            Par::Seq,
        );
        out.iter_mut().zip(&self.scale).for_each(|(c, s)| *c /= s);
        Ok(out)
    }

    /// `P(d)`: the coordinates scaled to unit norm; a descriptor at the mean is an error.
    pub fn project(&self, d: &[f64]) -> Result<Vec<f64>> {
        let mut c = self.coordinates(d)?;
        let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(FeatureError::InvalidProjection(
                "the descriptor has no component along the fitted axes".into(),
            ));
        }
        c.iter_mut().for_each(|v| *v /= norm);
        Ok(c)
    }
}

/// `out[r] = Σ_j f64(rows[r][j]) · x[j]` for the rows of `rows` (row-major, `x.len()` wide),
/// by AVX2 + FMA where the processor has them.
fn dot_rows_f32(rows: &[f32], x: &[f64], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        for (o, row) in out.iter_mut().zip(rows.chunks_exact(x.len().max(1))) {
            // SAFETY: the processor supports AVX2 and FMA, checked just above.
            *o = unsafe { dot_f32_avx2(row, x) };
        }
        return;
    }
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(x.len().max(1))) {
        *o = row.iter().zip(x).map(|(&u, v)| f64::from(u) * v).sum();
    }
}

/// `Σ_j f64(u[j]) · x[j]` (`u` and `x` of one length) in four 4-lane `f64` accumulators:
/// the `f32` values widened on load, multiplied and added by FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dot_f32_avx2(u: &[f32], x: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    const STEP: usize = 16;
    let n = u.len().min(x.len());
    let blocks = n / STEP;
    let (pu, px) = (u.as_ptr(), x.as_ptr());
    let mut acc = [_mm256_setzero_pd(); 4];
    for k in 0..blocks {
        for (l, a) in acc.iter_mut().enumerate() {
            let at = k * STEP + 4 * l;
            // SAFETY: at + 4 ≤ blocks · STEP ≤ n, within both slices.
            let (uu, xx) = unsafe { (_mm_loadu_ps(pu.add(at)), _mm256_loadu_pd(px.add(at))) };
            *a = _mm256_fmadd_pd(_mm256_cvtps_pd(uu), xx, *a);
        }
    }
    let sum = _mm256_add_pd(_mm256_add_pd(acc[0], acc[1]), _mm256_add_pd(acc[2], acc[3]));
    let mut lanes = [0.0f64; 4];
    // SAFETY: `lanes` holds four f64.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), sum) };
    let rest: f64 = u[blocks * STEP..n]
        .iter()
        .zip(&x[blocks * STEP..n])
        .map(|(&a, b)| f64::from(a) * b)
        .sum();
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + rest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::test_values::uniform;

    fn points() -> Vec<Vec<f64>> {
        // Spread 10 along (1, 1, 0, 0), 1 along (0, 0, 1, 0), nothing along the rest.
        (0..8)
            .map(|k| {
                let a = (k as f64 - 3.5) * 10.0;
                // Uncorrelated with a: Σ (k − 3.5)·b_k = 0.
                let b = if k % 4 == 0 || k % 4 == 3 { 1.0 } else { -1.0 };
                vec![a + 5.0, a + 5.0, b, 2.0]
            })
            .collect()
    }

    fn assert_first_axis_is_11_direction(pca: &Pca) {
        let a = &pca.axes[..4];
        let r = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (a[0].abs() - r).abs() < 1e-9 && (a[1] - a[0]).abs() < 1e-9,
            "{a:?}"
        );
        assert!(a[2].abs() < 1e-9 && a[3].abs() < 1e-9, "{a:?}");
    }

    #[test]
    fn first_axis_is_the_direction_of_largest_spread() {
        let data = points();
        let pca = Pca::fit(&data, 2).unwrap();
        assert_first_axis_is_11_direction(&pca);
        let p = pca.project(&data[0]).unwrap();
        assert!((p.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn gram_route_finds_the_same_first_axis() {
        // Three points (fewer than the 4 dimensions), b uncorrelated with a.
        let few = vec![
            vec![-5.0, -5.0, 1.0, 2.0],
            vec![5.0, 5.0, -2.0, 2.0],
            vec![15.0, 15.0, 1.0, 2.0],
        ];
        assert_first_axis_is_11_direction(&Pca::fit(&few, 2).unwrap());
    }

    #[test]
    fn gram_and_scatter_routes_agree_on_fewer_samples_than_dimensions() {
        // 6 pseudo-random points in 9 dimensions with distinct variances along 5 axes.
        let mut next = uniform(12345);
        let data: Vec<Vec<f64>> = (0..6)
            .map(|_| (0..9).map(|j| next() * (9 - j) as f64).collect())
            .collect();
        let gram = Pca::fit_by(&data, 4, Route::Gram).unwrap();
        let scatter = Pca::fit_by(&data, 4, Route::Scatter).unwrap();
        for c in 0..4 {
            let (g, s) = (&gram.axes[c * 9..][..9], &scatter.axes[c * 9..][..9]);
            let cos: f64 = g.iter().zip(s).map(|(a, b)| a * b).sum();
            assert!(
                (cos.abs() - 1.0).abs() < 1e-9,
                "axis {c}: |cos| = {}",
                cos.abs()
            );
            let rel = (gram.variances[c] - scatter.variances[c]).abs() / scatter.variances[c];
            assert!(rel < 1e-9, "axis {c}: variances differ by {rel}");
        }
    }

    #[test]
    fn full_whitening_gives_every_axis_unit_variance() {
        let data = points();
        let pca = Pca::fit(&data, 2).unwrap().whitened(1.0).unwrap();
        for c in 0..2 {
            let coords: Vec<f64> = data
                .iter()
                .map(|d| pca.coordinates(d).unwrap()[c])
                .collect();
            let var = coords.iter().map(|v| v * v).sum::<f64>() / (data.len() - 1) as f64;
            assert!((var - 1.0).abs() < 1e-9, "axis {c}: variance {var}");
        }
        assert!(Pca::fit(&data, 2).unwrap().whitened(1.5).is_err());
    }

    #[test]
    fn too_many_components_or_bad_input_are_errors() {
        let data = points();
        assert!(Pca::fit(&data, 0).is_err());
        assert!(Pca::fit(&data, 5).is_err());
        assert!(Pca::fit(&data[..1], 1).is_err());
        let pca = Pca::fit(&data, 1).unwrap();
        assert!(pca.project(&[1.0, 2.0]).is_err());
    }

    #[test]
    fn f32_axes_move_each_coordinate_by_at_most_their_rounding() {
        let mut next = uniform(99);
        // 40 points in 203 dimensions (not a multiple of the 8 lanes), 12 axes, whitened.
        let data: Vec<Vec<f64>> = (0..40)
            .map(|_| (0..203).map(|j| next() * (1.0 + (j % 7) as f64)).collect())
            .collect();
        let exact = Pca::fit(&data, 12).unwrap().whitened(0.5).unwrap();
        let rounded = exact.clone().with_f32_axes();
        let d: Vec<f64> = (0..203).map(|_| next()).collect();
        let (a, b) = (
            exact.coordinates(&d).unwrap(),
            rounded.coordinates(&d).unwrap(),
        );
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            // |Δ| ≤ 2⁻²⁴ Σ_j |u_ij (d − μ)_j| / scale_i, plus the f64 sums' own rounding.
            let bound: f64 = exact.axes[i * 203..][..203]
                .iter()
                .zip(&d)
                .zip(&exact.mean)
                .map(|((u, v), m)| (u * (v - m)).abs())
                .sum::<f64>()
                * (2f64.powi(-24) + 1e-12)
                / exact.scale[i];
            assert!(
                (x - y).abs() <= bound,
                "coordinate {i}: {x} vs {y}, bound {bound:e}"
            );
        }
        assert_ne!(a, b, "the f32 axes are read");
    }
}
