//! Criterion bench of the homotopy on the peer-comparison problems: A from a random walk on the
//! unit sphere (step 0.2), b a stored column plus 5 % noise ("revisit") or a fresh direction
//! ("new place"), λ = 0.05, D = [A I]. Also times one dense product Aᵀv, the per-step floor.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use l1place::engine::{
    certificate::correlate, Dictionary, Homotopy, Normalization, Problem, Solver,
};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn normal(rng: &mut StdRng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn unit(rng: &mut StdRng, n: usize) -> Vec<f64> {
    let mut v: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    v
}

fn sphere_walk(rng: &mut StdRng, n: usize, m: usize) -> Dictionary {
    let mut data = Vec::with_capacity(n * m);
    let mut current = unit(rng, n);
    for _ in 0..m {
        data.extend_from_slice(&current);
        let step = unit(rng, n);
        current
            .iter_mut()
            .zip(step)
            .for_each(|(c, s)| *c += 0.2 * s);
        let norm = current.iter().map(|x| x * x).sum::<f64>().sqrt();
        current.iter_mut().for_each(|x| *x /= norm);
    }
    Dictionary::from_col_major(n, m, &data, Normalization::Normalize).expect("finite walk")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("homotopy");
    group.sample_size(20);
    let mut rng = StdRng::seed_from_u64(2014);
    for &(n, m) in &[(48, 500), (48, 2000), (256, 2000), (48, 8000)] {
        let dictionary = sphere_walk(&mut rng, n, m);
        let planted = m / 3;
        let mut revisit = dictionary.column(planted).to_vec();
        let noise = unit(&mut rng, n);
        revisit
            .iter_mut()
            .zip(noise)
            .for_each(|(b, z)| *b += 0.05 * z);
        let new_place = unit(&mut rng, n);
        for (label, b) in [("revisit", &revisit), ("new_place", &new_place)] {
            let problem = Problem::lasso(&dictionary, b, 0.05).expect("valid problem");
            let mut solver = Homotopy::default();
            group.bench_with_input(
                BenchmarkId::new(label, format!("n{n}_m{m}")),
                &problem,
                |bench, p| bench.iter(|| black_box(solver.solve(p).expect("solves"))),
            );
        }
        let mut out = vec![0.0; m];
        group.bench_function(
            BenchmarkId::new("gemv_floor", format!("n{n}_m{m}")),
            |bench| bench.iter(|| correlate(&dictionary, black_box(&new_place), &mut out)),
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
