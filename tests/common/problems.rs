//! Seeded random lasso problems for the engine tests, including the degenerate shapes the
//! solvers must survive: duplicate columns, b equal to a column, b = 0, rank-deficient A.
#![allow(dead_code)]

use l1place::engine::{Dictionary, Normalization};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// A seeded generator of test problems.
pub struct Problems {
    rng: StdRng,
}

/// The shape of a generated problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Gaussian columns, b Gaussian.
    Random,
    /// A random walk on the sphere (consecutive columns correlated), b near a stored column.
    Revisit,
    /// Two identical columns.
    Duplicate,
    /// b equal to a column.
    BIsColumn,
    /// b = 0.
    ZeroObservation,
    /// Columns spanning only a low-dimensional subspace.
    RankDeficient,
}

impl Problems {
    /// A generator with a fixed seed.
    pub fn new(seed: u64) -> Self {
        Problems {
            rng: StdRng::seed_from_u64(seed),
        }
    }

    /// A standard normal sample (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1: f64 = self.rng.random::<f64>().max(1e-300);
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        self.rng.random_range(lo..=hi)
    }

    /// A uniform sample in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.rng.random::<f64>()
    }

    /// A Gaussian vector of length n.
    pub fn vector(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.normal()).collect()
    }

    /// A unit vector of length n.
    pub fn unit(&mut self, n: usize) -> Vec<f64> {
        let mut v = self.vector(n);
        normalize(&mut v);
        v
    }

    /// Columns of a random walk on the unit sphere with the given step.
    pub fn sphere_walk(&mut self, n: usize, m: usize, step: f64) -> Vec<f64> {
        let mut data = Vec::with_capacity(n * m);
        let mut current = self.unit(n);
        for _ in 0..m {
            data.extend_from_slice(&current);
            let noise = self.vector(n);
            for (c, z) in current.iter_mut().zip(noise) {
                *c += step * z / (n as f64).sqrt();
            }
            normalize(&mut current);
        }
        data
    }

    /// A problem of the given shape and size: (dictionary, observation).
    pub fn problem(&mut self, shape: Shape, n: usize, m: usize) -> (Dictionary, Vec<f64>) {
        let mut data: Vec<f64> = match shape {
            Shape::Revisit => self.sphere_walk(n, m, 0.2),
            Shape::RankDeficient => {
                let rank = (n / 3).max(1);
                let basis: Vec<Vec<f64>> = (0..rank).map(|_| self.vector(n)).collect();
                let mut data = Vec::with_capacity(n * m);
                for _ in 0..m {
                    let weights = self.vector(rank);
                    let mut col = vec![0.0; n];
                    for (w, basis_vector) in weights.iter().zip(&basis) {
                        for (c, v) in col.iter_mut().zip(basis_vector) {
                            *c += w * v;
                        }
                    }
                    data.extend(col);
                }
                data
            }
            _ => (0..n * m).map(|_| self.normal()).collect(),
        };
        if shape == Shape::Duplicate && m >= 2 {
            let (i, j) = (self.int(0, m - 1), self.int(0, m - 1));
            let source: Vec<f64> = data[i * n..(i + 1) * n].to_vec();
            data[j * n..(j + 1) * n].copy_from_slice(&source);
        }
        let dictionary = Dictionary::from_col_major(n, m, &data, Normalization::Normalize)
            .expect("generated columns are finite and non-zero");
        let b = match shape {
            Shape::ZeroObservation => vec![0.0; n],
            Shape::BIsColumn | Shape::Duplicate if m > 0 => {
                dictionary.column(self.int(0, m - 1)).to_vec()
            }
            Shape::Revisit if m > 0 => {
                let mut b = dictionary.column(self.int(0, m - 1)).to_vec();
                let noise = self.unit(n);
                for (bi, z) in b.iter_mut().zip(noise) {
                    *bi += 0.05 * z;
                }
                normalize(&mut b);
                b
            }
            _ => self.unit(n),
        };
        (dictionary, b)
    }
}

/// Scales v to unit ℓ2 norm (leaves 0 alone).
pub fn normalize(v: &mut [f64]) {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
}
