//! A small dense Cholesky factor `M = L Lᵀ` that follows the homotopy's active set: grown by
//! one triangular solve when an atom enters, repaired by Givens rotations when one leaves, and
//! changed by a rank-one update `M + x xᵀ` or downdate `M − x xᵀ` when a row of the residual
//! switches between the quadratic and the linear part of the Huber loss. Every operation costs
//! O(k²) for a k×k factor. `L` is stored row-major with a row stride that grows by doubling.

use super::kernels::dot;

/// Lower-triangular Cholesky factor of a k×k symmetric positive definite matrix.
#[derive(Debug, Clone, Default)]
pub struct Factor {
    data: Vec<f64>,
    stride: usize,
    k: usize,
    scratch: Vec<f64>,
}

impl Factor {
    /// Size k of the factored matrix.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.k
    }

    /// Forgets every row, keeping the allocation.
    pub fn clear(&mut self) {
        self.k = 0;
    }

    /// Entry `L[i][j]` (`j ≤ i`).
    #[cfg(test)]
    pub fn entry(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.stride + j]
    }

    fn ensure_stride(&mut self, k: usize) {
        if k <= self.stride {
            return;
        }
        let stride = k.max(8).next_power_of_two();
        let mut data = vec![0.0; stride * stride];
        for row in 0..self.k {
            let old = &self.data[row * self.stride..row * self.stride + row + 1];
            data[row * stride..row * stride + row + 1].copy_from_slice(old);
        }
        self.data = data;
        self.stride = stride;
    }

    /// Appends a row and column: `column` holds `M[k][0..k]` (overwritten by `L⁻¹ column`) and
    /// `diagonal` is `M[k][k]`. Refused (`false`, nothing changed) when the new squared pivot is
    /// at most `tolerance · diagonal`, i.e. the new atom is numerically dependent on the others.
    pub fn insert(&mut self, column: &mut [f64], diagonal: f64, tolerance: f64) -> bool {
        let k = self.k;
        self.forward(&mut column[..k]);
        let pivot2 = diagonal - dot(&column[..k], &column[..k]);
        if !(pivot2 > tolerance * diagonal && pivot2 > 0.0) {
            return false;
        }
        self.ensure_stride(k + 1);
        let row = k * self.stride;
        self.data[row..row + k].copy_from_slice(&column[..k]);
        self.data[row + k] = pivot2.sqrt();
        self.k += 1;
        true
    }

    /// Removes row and column `p`, restoring triangularity with Givens rotations.
    pub fn remove(&mut self, p: usize) {
        let k = self.k;
        let stride = self.stride;
        for row in p..k - 1 {
            let (dst, src) = (row * stride, (row + 1) * stride);
            self.data.copy_within(src..src + row + 2, dst);
        }
        // Rows p..k-1 now hold one entry right of the diagonal; rotate it away column by column.
        for col in p..k - 1 {
            let diag = self.data[col * stride + col];
            let extra = self.data[col * stride + col + 1];
            let radius = diag.hypot(extra);
            let (cos, sin) = if radius == 0.0 {
                (1.0, 0.0)
            } else {
                (diag / radius, extra / radius)
            };
            for row in col..k - 1 {
                let base = row * stride;
                let x = self.data[base + col];
                let y = self.data[base + col + 1];
                self.data[base + col] = cos * x + sin * y;
                self.data[base + col + 1] = -sin * x + cos * y;
            }
            self.data[col * stride + col + 1] = 0.0;
        }
        self.k -= 1;
    }

    /// `L Lᵀ ← L Lᵀ + x xᵀ` (`x` is consumed as workspace).
    #[allow(clippy::needless_range_loop)] // rows of L and entries of x advance together
    pub fn update(&mut self, x: &mut [f64]) {
        let stride = self.stride;
        for i in 0..self.k {
            let lii = self.data[i * stride + i];
            let radius = lii.hypot(x[i]);
            let (cos, sin) = (radius / lii, x[i] / lii);
            self.data[i * stride + i] = radius;
            for j in i + 1..self.k {
                let lji = (self.data[j * stride + i] + sin * x[j]) / cos;
                self.data[j * stride + i] = lji;
                x[j] = cos * x[j] - sin * lji;
            }
        }
    }

    /// `L Lᵀ ← L Lᵀ − x xᵀ`; refused (`false`, nothing changed) when the result would lose
    /// positive definiteness by more than `tolerance` (`‖L⁻¹x‖² ≥ 1 − tolerance`).
    /// `x` is consumed as workspace.
    pub fn downdate(&mut self, x: &mut [f64], tolerance: f64) -> bool {
        let k = self.k;
        let mut p = std::mem::take(&mut self.scratch);
        p.clear();
        p.extend_from_slice(&x[..k]);
        self.forward(&mut p);
        let rest = 1.0 - dot(&p, &p);
        if rest.is_nan() || rest <= tolerance {
            self.scratch = p;
            return false;
        }
        // LINPACK dchdd: rotations that fold p into sqrt(rest), bottom up, stored in place of
        // p (sines) and x (cosines), then applied to every row of L.
        let mut alpha = rest.sqrt();
        for i in (0..k).rev() {
            let scale = alpha + p[i].abs();
            let (a, b) = (alpha / scale, p[i] / scale);
            let norm = a.hypot(b);
            x[i] = a / norm;
            p[i] = b / norm;
            alpha = scale * norm;
        }
        let stride = self.stride;
        for j in 0..k {
            let mut carry = 0.0;
            for i in (0..=j).rev() {
                let l = self.data[j * stride + i];
                let (cos, sin) = (x[i], p[i]);
                self.data[j * stride + i] = cos * l - sin * carry;
                carry = cos * carry + sin * l;
            }
        }
        self.scratch = p;
        true
    }

    /// Solves `L y = rhs` in place.
    pub fn forward(&self, rhs: &mut [f64]) {
        for i in 0..self.k {
            let row = &self.data[i * self.stride..i * self.stride + i];
            let sum = dot(row, &rhs[..i]);
            rhs[i] = (rhs[i] - sum) / self.data[i * self.stride + i];
        }
    }

    /// Solves `Lᵀ x = rhs` in place.
    pub fn backward(&self, rhs: &mut [f64]) {
        for i in (0..self.k).rev() {
            let xi = rhs[i] / self.data[i * self.stride + i];
            rhs[i] = xi;
            let row = &self.data[i * self.stride..i * self.stride + i];
            for (value, l) in rhs[..i].iter_mut().zip(row) {
                *value -= l * xi;
            }
        }
    }

    /// Solves `L Lᵀ x = rhs` in place.
    pub fn solve(&self, rhs: &mut [f64]) {
        self.forward(rhs);
        self.backward(rhs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn product(factor: &Factor) -> Vec<Vec<f64>> {
        let k = factor.len();
        (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| {
                        (0..=i.min(j))
                            .map(|p| factor.entry(i, p) * factor.entry(j, p))
                            .sum()
                    })
                    .collect()
            })
            .collect()
    }

    fn assert_close(a: &[Vec<f64>], b: &[Vec<f64>]) {
        for (ra, rb) in a.iter().zip(b) {
            for (x, y) in ra.iter().zip(rb) {
                assert!((x - y).abs() < 1e-12, "{x} vs {y}");
            }
        }
    }

    /// Gram matrix of a few fixed vectors, and its factor built by inserts.
    fn gram_and_factor(vectors: &[Vec<f64>]) -> (Vec<Vec<f64>>, Factor) {
        let gram: Vec<Vec<f64>> = vectors
            .iter()
            .map(|u| vectors.iter().map(|v| dot(u, v)).collect())
            .collect();
        let mut factor = Factor::default();
        for (k, row) in gram.iter().enumerate() {
            let mut column = row[..k].to_vec();
            assert!(factor.insert(&mut column, row[k], 1e-12));
        }
        (gram, factor)
    }

    fn vectors() -> Vec<Vec<f64>> {
        (0..5)
            .map(|j| {
                (0..9)
                    .map(|i| (((i * 7 + j * 13) * 7919) % 23) as f64 - 11.0)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn inserts_and_removals_keep_the_factor_exact() {
        let vs = vectors();
        let (gram, mut factor) = gram_and_factor(&vs);
        assert_close(&product(&factor), &gram);
        factor.remove(1);
        let keep = [0, 2, 3, 4];
        let reduced: Vec<Vec<f64>> = keep
            .iter()
            .map(|&i| keep.iter().map(|&j| gram[i][j]).collect())
            .collect();
        assert_close(&product(&factor), &reduced);
    }

    #[test]
    fn rank_one_update_then_downdate_returns_to_the_start() {
        let vs = vectors();
        let (gram, mut factor) = gram_and_factor(&vs);
        let x: Vec<f64> = (0..5).map(|i| 0.5 + i as f64).collect();
        let mut work = x.clone();
        factor.update(&mut work);
        let updated: Vec<Vec<f64>> = (0..5)
            .map(|i| (0..5).map(|j| gram[i][j] + x[i] * x[j]).collect())
            .collect();
        assert_close(&product(&factor), &updated);
        let mut work = x.clone();
        assert!(factor.downdate(&mut work, 1e-12));
        assert_close(&product(&factor), &gram);
    }

    #[test]
    fn downdate_that_would_lose_definiteness_is_refused() {
        // M = [1] and x = [1]: M − xxᵀ = 0.
        let mut factor = Factor::default();
        assert!(factor.insert(&mut [], 1.0, 1e-12));
        let mut x = [1.0];
        assert!(!factor.downdate(&mut x, 1e-12));
        assert!((factor.entry(0, 0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn dependent_column_is_refused_by_the_pivot_guard() {
        let mut factor = Factor::default();
        assert!(factor.insert(&mut [], 1.0, 1e-12));
        // A second copy of the same unit vector: M = [[1, 1], [1, 1]].
        assert!(!factor.insert(&mut [1.0], 1.0, 1e-12));
        assert_eq!(factor.len(), 1);
    }
}
