//! The 1,000,000 × 48 map in `f32` ([`SingleMap`]) beside the same map in `f64`
//! ([`Dictionary`], with its `f32` screening copy): memory (the stores' bytes and the growth of
//! the process's resident set while each is built), one pass `Aᵀv` of each, and cold lasso solves
//! (λ = 0.05, `D = [A I]`, a fresh solver each) of revisits and new places: median time, time in
//! passes of each store, full passes and rounds, and how far the `f32` answers are from the
//! `f64` ones. The map is the peers' random walk on the sphere (`examples/sharded_map.rs`).
//!
//! `cargo bench --bench single_map` (`-- M` for another number of columns).

use l1place::engine::{
    certificate::correlate, Dictionary, Formulation, Homotopy, MapAccess, Normalization, SingleMap,
    Solution, Status,
};
use std::time::Instant;

/// Standard normal numbers (xorshift and Box–Muller), deterministic.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn normalized(v: Vec<f64>) -> Vec<f64> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / norm).collect()
}

/// The walk `a_{t+1} = normalize(a_t + 0.2·z/√n)`, one column at a time into `push`.
fn random_walk(n: usize, m: usize, seed: u64, mut push: impl FnMut(&[f64])) {
    let mut rng = Normal(seed);
    let mut a = normalized((0..n).map(|_| rng.next()).collect());
    let step = 0.2 / (n as f64).sqrt();
    for _ in 0..m {
        push(&a);
        a = normalized(a.iter().map(|x| x + step * rng.next()).collect());
    }
}

/// Resident set of this process in bytes (Linux; 0 elsewhere).
fn resident_bytes() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: usize = (statm.split_whitespace().nth(1))
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4096
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Median seconds of `repeat` runs of `pass`.
fn pass_seconds(repeat: usize, mut pass: impl FnMut()) -> f64 {
    pass();
    median(
        (0..repeat)
            .map(|_| {
                let started = Instant::now();
                pass();
                started.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Median seconds of `repeat` cold solves and the last solution.
fn time_solves(map: &dyn MapAccess, b: &[f64], repeat: usize) -> (f64, Solution) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeat {
        let started = Instant::now();
        let solution = Homotopy::default()
            .solve_on(map, b, Formulation::Lasso { lambda: 0.05 }, true, None)
            .expect("a valid problem");
        times.push(started.elapsed().as_secs_f64());
        last = Some(solution);
    }
    (median(times), last.expect("at least one solve"))
}

fn range(values: impl Iterator<Item = usize>) -> String {
    let values: Vec<usize> = values.collect();
    let (lo, hi) = (values.iter().min(), values.iter().max());
    format!("{}–{}", lo.unwrap_or(&0), hi.unwrap_or(&0))
}

fn main() {
    let m: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let (n, repeat, seed) = (48, 5, 0x9E37_79B9_7F4A_7C15);
    let before = resident_bytes();
    let mut single = SingleMap::with_capacity(n, m, Normalization::Require);
    random_walk(n, m, seed, |a| {
        single.push(a).expect("a unit column");
    });
    let single_resident = resident_bytes() - before;
    let before = resident_bytes();
    let mut double = Dictionary::with_capacity(n, m, Normalization::Require);
    random_walk(n, m, seed, |a| {
        double.push(a).expect("a unit column");
    });
    let double_resident = resident_bytes() - before;
    let values = 4 * n * m;
    println!("{m} × {n} random-walk map, λ = 0.05, D = [A I], cold solves, medians of {repeat}");
    println!(
        "memory: f32 store {} B = {:.3} × its values (4·n·m = {values} B), resident growth {:.3} ×; \
         f64 store with its f32 copy {} B, resident growth {:.3} × the f32 values",
        single.bytes(),
        single.bytes() as f64 / values as f64,
        single_resident as f64 / values as f64,
        double.cols() * (12 * n + 16),
        double_resident as f64 / values as f64,
    );
    let mut rng = Normal(seed ^ 0xABCD);
    let mut probe = vec![0.0; m];
    let v = normalized((0..n).map(|_| rng.next()).collect());
    let pass32 = pass_seconds(repeat, || single.correlate_all(&v, &mut probe));
    let pass64 = pass_seconds(repeat, || correlate(&double, &v, &mut probe));
    println!(
        "one pass Aᵀv: f32 {:.2} ms, f64 {:.2} ms",
        pass32 * 1e3,
        pass64 * 1e3
    );
    let revisits: Vec<Vec<f64>> = (0..5)
        .map(|k| {
            let noise = normalized((0..n).map(|_| rng.next()).collect());
            let column = double.column((2 * k + 1) * m / 10);
            let noisy = column.iter().zip(&noise).map(|(a, z)| a + 0.05 * z);
            normalized(noisy.collect())
        })
        .collect();
    let new_places: Vec<Vec<f64>> = (0..5)
        .map(|_| normalized((0..n).map(|_| rng.next()).collect()))
        .collect();
    println!("| store | kind | ms | in its own Aᵀv | in f64 Aᵀv | full passes | rounds | status | worst |Δx|∞, objective Δ (rel.) vs f64 |");
    println!("|---|---|---:|---:|---:|---|---|---|---|");
    for (kind, observations) in [("revisit", &revisits), ("new place", &new_places)] {
        let f64s: Vec<(f64, Solution)> = (observations.iter())
            .map(|b| time_solves(&double, b, repeat))
            .collect();
        let f32s: Vec<(f64, Solution)> = (observations.iter())
            .map(|b| time_solves(&single, b, repeat))
            .collect();
        for (store, solves, pass) in [("f64", &f64s, pass64), ("f32", &f32s, pass32)] {
            let seconds = median(solves.iter().map(|(t, _)| *t).collect());
            let solved = solves.iter().all(|(_, s)| s.status == Status::Solved);
            let (mut dx, mut dobj) = (0.0f64, 0.0f64);
            for ((_, s), (_, w)) in solves.iter().zip(&f64s) {
                let diff = s.x.iter().zip(&w.x).map(|(a, b)| (a - b).abs());
                dx = dx.max(diff.fold(0.0, f64::max));
                dobj = dobj.max((s.objective - w.objective).abs() / w.objective);
            }
            println!(
                "| {store} | {kind} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {dx:.1e}, {dobj:.1e} |",
                seconds * 1e3,
                seconds / pass,
                seconds / pass64,
                range(solves.iter().map(|(_, s)| s.passes)),
                range(solves.iter().map(|(_, s)| s.rounds)),
                if solved { "all solved" } else { "NOT all solved" },
            );
        }
    }
}
