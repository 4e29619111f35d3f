//! Kernel PCA: the descriptor transform of a non-linear kernel, fitted on the training
//! descriptors like the linear projection it replaces. [`Kernel::Chi2`] is the χ² kernel
//! `Σ 2x²y²/(x² + y²)` over the coordinates of the histogram parts (descriptors whose entries
//! are square roots of histogram masses, such as CENTRIST's Hellinger-mapped blocks, so
//! `x²` is a mass) plus the linear `Σ xy` over the other coordinates; on a unit-norm
//! descriptor `k(x, x) = 1`, as for the linear kernel. With the training descriptors as
//! landmarks (all of them: Nyström at full rank), the centred Gram matrix `K̃ = V Λ Vᵀ` gives
//! coordinate i of a descriptor x as `v_iᵀ k̃(x)/√λ_i`, `k̃(x)` its kernel row against the
//! training descriptors, centred like `K̃`; the leading coordinates play the role of the
//! principal axes, and a training descriptor's own coordinates are `√λ_i V_ji`.
//! docs/decisions/25-categorize-defaults.md (seventh round) measured it on Scene-15.

use crate::features::{BaseSpec, DescriptorSpec};
use faer::{Mat, Side};
use rayon::prelude::*;
use serde::Serialize;
use std::ops::Range;
use std::sync::Arc;

/// Why a kernel map could not be fitted or applied (the task maps it to its projection error).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct KernelError(pub String);

/// The kernel the ℓ1 code works in.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub enum Kernel {
    /// The descriptors themselves (a linear projection, if any).
    #[default]
    Linear,
    /// χ² over the coordinates in `histogram` (half-open ranges), linear over the others.
    Chi2 {
        /// The histogram parts' coordinate ranges, in order and disjoint.
        histogram: Vec<Range<usize>>,
    },
}

impl Kernel {
    /// Whether this is [`Kernel::Linear`].
    pub fn is_linear(&self) -> bool {
        *self == Kernel::Linear
    }

    /// χ² over the CENTRIST parts of `spec` (the histogram parts), or [`Kernel::Linear`]
    /// when it has none (other descriptors, feature matrices).
    pub fn chi2_over_centrist(spec: &DescriptorSpec) -> Kernel {
        let is_histogram = |kind: &BaseSpec| {
            matches!(
                kind,
                BaseSpec::Centrist { .. } | BaseSpec::CentristScales { .. }
            )
        };
        let mut histogram = Vec::new();
        match spec {
            DescriptorSpec::Base(kind) if is_histogram(kind) => histogram.push(0..kind.dim()),
            DescriptorSpec::Concat(concat) => {
                let mut start = 0;
                for part in concat.parts() {
                    if is_histogram(&part.kind) {
                        histogram.push(start..start + part.dim());
                    }
                    start += part.dim();
                }
            }
            _ => {}
        }
        match histogram.is_empty() {
            true => Kernel::Linear,
            false => Kernel::Chi2 { histogram },
        }
    }

    /// Checks the ranges against a descriptor length.
    pub fn check_length(&self, dim: usize) -> Result<(), KernelError> {
        let Kernel::Chi2 { histogram } = self else {
            return Ok(());
        };
        let mut end = 0;
        for r in histogram {
            if r.start < end || r.end <= r.start || r.end > dim {
                return Err(KernelError(format!(
                    "χ² kernel: histogram range {}..{} is empty, out of order or beyond the \
                     descriptor length {dim}",
                    r.start, r.end
                )));
            }
            end = r.end;
        }
        Ok(())
    }

    /// One coordinate flag per value: whether it belongs to a histogram part.
    fn mask(&self, dim: usize) -> Vec<bool> {
        let mut mask = vec![false; dim];
        if let Kernel::Chi2 { histogram } = self {
            for r in histogram {
                mask[r.clone()].iter_mut().for_each(|m| *m = true);
            }
        }
        mask
    }
}

/// Descriptors rearranged for kernel rows: histogram coordinates first (`f32`), then the rest.
#[derive(Debug, Clone)]
struct Packed {
    mask: Vec<bool>,
    histogram: usize,
}

impl Packed {
    fn new(kernel: &Kernel, dim: usize) -> Self {
        let mask = kernel.mask(dim);
        let histogram = mask.iter().filter(|&&m| m).count();
        Packed { mask, histogram }
    }

    fn pack(&self, d: &[f64]) -> Vec<f32> {
        let hist = d.iter().zip(&self.mask).filter(|(_, &m)| m);
        let rest = d.iter().zip(&self.mask).filter(|(_, &m)| !m);
        hist.chain(rest).map(|(&v, _)| v as f32).collect()
    }

    /// `k(x, y)` of two packed descriptors.
    fn value(&self, x: &[f32], y: &[f32]) -> f64 {
        let (hx, lx) = x.split_at(self.histogram);
        let (hy, ly) = y.split_at(self.histogram);
        chi2(hx, hy) + linear(lx, ly)
    }
}

/// `Σ 2x²y²/(x² + y²)` in eight `f32` lanes (both zero: 0).
fn chi2(x: &[f32], y: &[f32]) -> f64 {
    let term = |a: f32, b: f32| {
        let p = a * b;
        2.0 * p * p / (a * a + b * b + 1e-30)
    };
    let mut acc = [0f32; 8];
    for (a, b) in x.chunks_exact(8).zip(y.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += term(a[l], b[l]);
        }
    }
    let tail = x.len() - x.len() % 8;
    let rest: f64 = x[tail..]
        .iter()
        .zip(&y[tail..])
        .map(|(&a, &b)| f64::from(term(a, b)))
        .sum();
    acc.iter().map(|&v| f64::from(v)).sum::<f64>() + rest
}

/// `Σ xy` in eight `f32` lanes.
fn linear(x: &[f32], y: &[f32]) -> f64 {
    let mut acc = [0f32; 8];
    for (a, b) in x.chunks_exact(8).zip(y.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += a[l] * b[l];
        }
    }
    let tail = x.len() - x.len() % 8;
    let rest: f64 = x[tail..]
        .iter()
        .zip(&y[tail..])
        .map(|(&a, &b)| f64::from(a * b))
        .sum();
    acc.iter().map(|&v| f64::from(v)).sum::<f64>() + rest
}

/// The Gram matrix (row-major `n × n`) of `kernel` over `data` (each of one length, checked).
pub fn kernel_gram(kernel: &Kernel, data: &[Vec<f64>]) -> Result<Vec<f64>, KernelError> {
    let dim = data.first().map_or(0, Vec::len);
    kernel.check_length(dim)?;
    let packed = Packed::new(kernel, dim);
    let rows: Vec<Vec<f32>> = data.par_iter().map(|d| packed.pack(d)).collect();
    let n = rows.len();
    const BLOCK: usize = 16;
    // Row blocks against every earlier row: each block's rows stay in cache while the others stream.
    let blocks: Vec<Vec<f64>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let (lo, hi) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
            let mut out = vec![0.0; (hi - lo) * hi];
            for j in 0..hi {
                for i in lo.max(j)..hi {
                    out[(i - lo) * hi + j] = packed.value(&rows[i], &rows[j]);
                }
            }
            out
        })
        .collect();
    let mut gram = vec![0.0; n * n];
    for (b, out) in blocks.iter().enumerate() {
        let lo = b * BLOCK;
        let width = ((b + 1) * BLOCK).min(n);
        for (r, row) in out.chunks_exact(width).enumerate() {
            let i = lo + r;
            for (j, &v) in row.iter().enumerate().take(i + 1) {
                gram[i * n + j] = v;
                gram[j * n + i] = v;
            }
        }
    }
    Ok(gram)
}

/// A kernel's Gram matrix over training descriptors, computed once and shared: the
/// cross-validation of [`choose_settings_with_gram`](super::choose_settings_with_gram) fits
/// every fold's axes on its sub-matrix, and the final model
/// ([`Categorizer::with_gram`](super::Categorizer::with_gram)) fits its own on all of it.
#[derive(Clone)]
pub struct TrainingGram {
    kernel: Kernel,
    n: usize,
    values: Arc<Vec<f64>>,
}

impl std::fmt::Debug for TrainingGram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "TrainingGram({} × {}, {:?})",
            self.n, self.n, self.kernel
        )
    }
}

impl TrainingGram {
    /// The Gram matrix of `kernel` over `data` (see [`kernel_gram`]).
    pub fn new(kernel: &Kernel, data: &[Vec<f64>]) -> Result<Self, KernelError> {
        Ok(TrainingGram {
            kernel: kernel.clone(),
            n: data.len(),
            values: Arc::new(kernel_gram(kernel, data)?),
        })
    }

    /// Its kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// Number of descriptors it covers.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether it covers no descriptor.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The values, row-major `n × n`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Checks that this is the Gram matrix of `kernel` over `data`: the kernel, the count, and
    /// a few entries recomputed (in the order [`kernel_gram`] computes them, so bit for bit).
    fn check(&self, kernel: &Kernel, data: &[Vec<f64>]) -> Result<(), KernelError> {
        let n = data.len();
        let bad = |what: String| {
            Err(KernelError(format!(
                "the Gram matrix given ({self:?}) is not that of these {n} training \
                 descriptors: {what}"
            )))
        };
        if *kernel != self.kernel {
            return bad(format!("the model's kernel is {kernel:?}"));
        }
        if n != self.n {
            return bad("another count".into());
        }
        if n == 0 {
            return Ok(());
        }
        let dim = data[0].len();
        kernel.check_length(dim)?;
        let packed = Packed::new(kernel, dim);
        for (i, j) in [(n - 1, 0), (n / 2, n / 3), (n - 1, n - 1), (n / 3, n / 7)] {
            let value = packed.value(&packed.pack(&data[i]), &packed.pack(&data[j]));
            if value.to_bits() != self.values[i * n + j].to_bits() {
                return bad(format!("entry ({i}, {j}) differs"));
            }
        }
        Ok(())
    }
}

/// The centring and leading axes of a Gram matrix.
#[derive(Debug, Clone)]
pub struct KernelAxes {
    column_mean: Vec<f64>,
    mean: f64,
    /// `components × n`: row i is `v_i/√λ_i`.
    axes: Vec<f64>,
    /// `√λ_i`.
    roots: Vec<f64>,
    components: usize,
}

impl KernelAxes {
    /// Fits `components` axes on the `n × n` Gram matrix `gram` (row-major) and returns them
    /// with the training samples' own coordinates (unnormalised).
    pub fn fit(gram: &[f64], components: usize) -> Result<(Self, Vec<Vec<f64>>), KernelError> {
        let n = (gram.len() as f64).sqrt() as usize;
        let bad = |msg: String| Err(KernelError(format!("kernel PCA: {msg}")));
        if n * n != gram.len() || n < 2 {
            return bad(format!(
                "a square Gram matrix of at least 2 samples is needed, got {} values",
                gram.len()
            ));
        }
        if components == 0 || components >= n {
            return bad(format!(
                "{components} components asked, {n} training samples give at most {}",
                n - 1
            ));
        }
        let column_mean: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| gram[i * n + j]).sum::<f64>() / n as f64)
            .collect();
        let mean = column_mean.iter().sum::<f64>() / n as f64;
        let centred = Mat::from_fn(n, n, |i, j| {
            gram[i * n + j] - column_mean[i] - column_mean[j] + mean
        });
        let eig = centred
            .self_adjoint_eigen(Side::Lower)
            .map_err(|e| KernelError(format!("kernel PCA: {e:?}")))?;
        let (u, s) = (eig.U(), eig.S().column_vector());
        let top = s[n - 1].max(f64::MIN_POSITIVE);
        let mut axes = Vec::with_capacity(components * n);
        let mut roots = Vec::with_capacity(components);
        for c in 0..components {
            let lambda = s[n - 1 - c];
            if lambda.is_nan() || lambda <= 1e-10 * top {
                return bad(format!(
                    "only {c} of the {components} components have a non-zero variance"
                ));
            }
            let root = lambda.sqrt();
            axes.extend((0..n).map(|j| u[(j, n - 1 - c)] / root));
            roots.push(root);
        }
        let own = (0..n)
            .map(|j| {
                (0..components)
                    .map(|c| roots[c] * roots[c] * axes[c * n + j])
                    .collect()
            })
            .collect();
        let fitted = KernelAxes {
            column_mean,
            mean,
            axes,
            roots,
            components,
        };
        Ok((fitted, own))
    }

    /// Number of coordinates.
    pub fn components(&self) -> usize {
        self.components
    }

    /// The coordinates (unnormalised) of a sample from its kernel row against the training samples.
    pub fn coordinates(&self, row: &[f64]) -> Vec<f64> {
        let n = self.column_mean.len();
        let row_mean = row.iter().sum::<f64>() / n as f64;
        let centred: Vec<f64> = row
            .iter()
            .zip(&self.column_mean)
            .map(|(k, c)| k - row_mean - c + self.mean)
            .collect();
        (0..self.components)
            .map(|c| {
                let axis = &self.axes[c * n..(c + 1) * n];
                axis.iter().zip(&centred).map(|(a, k)| a * k).sum()
            })
            .collect()
    }

    /// `√λ_i` of each axis, largest first.
    pub fn roots(&self) -> &[f64] {
        &self.roots
    }
}

/// Kernel PCA fitted on training descriptors, kept to map new descriptors.
#[derive(Debug, Clone)]
pub struct KernelPca {
    packed: Packed,
    atoms: Vec<Vec<f32>>,
    dim: usize,
    axes: KernelAxes,
}

impl KernelPca {
    /// Fits `components` coordinates of `kernel` on `train` and returns the training
    /// descriptors' own (unit-norm) coordinates with it.
    pub fn fit(
        kernel: &Kernel,
        train: &[Vec<f64>],
        components: usize,
    ) -> Result<(Self, Vec<Vec<f64>>), KernelError> {
        let gram = TrainingGram::new(kernel, train)?;
        Self::fit_with_gram(kernel, train, components, &gram)
    }

    /// [`KernelPca::fit`] with the Gram matrix of `kernel` over `train` already computed
    /// (checked to be it: kernel, count and a few entries).
    pub fn fit_with_gram(
        kernel: &Kernel,
        train: &[Vec<f64>],
        components: usize,
        gram: &TrainingGram,
    ) -> Result<(Self, Vec<Vec<f64>>), KernelError> {
        gram.check(kernel, train)?;
        let dim = train.first().map_or(0, Vec::len);
        let (axes, own) = KernelAxes::fit(gram.values(), components)?;
        let packed = Packed::new(kernel, dim);
        let atoms = train.par_iter().map(|d| packed.pack(d)).collect();
        let own = own.into_iter().map(unit).collect();
        Ok((
            KernelPca {
                packed,
                atoms,
                dim,
                axes,
            },
            own,
        ))
    }

    /// Input descriptor length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The unit-norm coordinates of `d` (of the fitted length, checked).
    pub fn project(&self, d: &[f64]) -> Result<Vec<f64>, KernelError> {
        if d.len() != self.dim {
            return Err(KernelError(format!(
                "descriptor of length {} given to a kernel map fitted on length {}",
                d.len(),
                self.dim
            )));
        }
        let x = self.packed.pack(d);
        let row: Vec<f64> = self
            .atoms
            .iter()
            .map(|a| self.packed.value(&x, a))
            .collect();
        Ok(unit(self.axes.coordinates(&row)))
    }
}

/// `v/‖v‖₂` (a zero vector stays zero).
pub(super) fn unit(mut v: Vec<f64>) -> Vec<f64> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
    v
}
