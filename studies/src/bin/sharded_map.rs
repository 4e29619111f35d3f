//! A simulated split of a 100,000 × 48 map into shards: the same solves over the whole
//! [`Dictionary`] and over a [`ShardedMap`] of 4, 16 and 64 shards, with the objective
//! difference, the full passes and rounds, and the time of one shard's share of a pass `Aᵀv`
//! (what each machine would do per pass if the shards ran on their own machines).
//!
//! `cargo run --release -p l1place-studies --bin sharded_map`

use l1place::engine::{
    certificate::correlate, Dictionary, Formulation, Homotopy, MapAccess, Normalization,
    ShardedMap, Solution,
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

/// The benchmarks' random walk on the sphere: `a_{t+1} = normalize(a_t + 0.2·z/√n)`.
fn random_walk(n: usize, m: usize, rng: &mut Normal) -> Dictionary {
    let mut map = Dictionary::new(n, Normalization::Require);
    let mut a = normalized((0..n).map(|_| rng.next()).collect());
    for _ in 0..m {
        map.push(&a).expect("a unit column");
        let step = 0.2 / (n as f64).sqrt();
        a = normalized(a.iter().map(|x| x + step * rng.next()).collect());
    }
    map
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Median seconds of `repeat` dense products `Aᵀv` over `map`.
fn pass_seconds(map: &Dictionary, v: &[f64], repeat: usize) -> f64 {
    let mut out = vec![0.0; map.cols()];
    let times = (0..repeat).map(|_| {
        let started = Instant::now();
        correlate(map, v, &mut out);
        started.elapsed().as_secs_f64()
    });
    median(times.collect())
}

/// Median seconds of `repeat` solves and the last solution.
fn time_solves(map: &dyn MapAccess, b: &[f64], repeat: usize) -> (f64, Solution) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeat {
        let mut solver = Homotopy::default();
        let started = Instant::now();
        let solution = solver
            .solve_on(map, b, Formulation::Lasso { lambda: 0.05 }, true, None)
            .expect("a valid problem");
        times.push(started.elapsed().as_secs_f64());
        last = Some(solution);
    }
    (median(times), last.expect("at least one solve"))
}

fn main() {
    let (n, m, repeat) = (48, 100_000, 7);
    let mut rng = Normal(0x9E37_79B9_7F4A_7C15);
    let map = random_walk(n, m, &mut rng);
    // Five revisits (a stored column plus 5 % noise) and five new places (random directions).
    let revisits: Vec<Vec<f64>> = (0..5)
        .map(|k| {
            let noise = normalized((0..n).map(|_| rng.next()).collect());
            let column = map.column((2 * k + 1) * m / 10);
            normalized(
                column
                    .iter()
                    .zip(&noise)
                    .map(|(a, z)| a + 0.05 * z)
                    .collect(),
            )
        })
        .collect();
    let new_places: Vec<Vec<f64>> = (0..5)
        .map(|_| normalized((0..n).map(|_| rng.next()).collect()))
        .collect();
    let pass = pass_seconds(&map, &new_places[0], repeat);
    println!(
        "{m} × {n} random-walk map, λ = 0.05, medians of {repeat}; one pass Aᵀv {:.3} ms",
        pass * 1e3
    );
    println!("| shards | kind | ms (median of 5 observations) | in Aᵀv | passes (range) | rounds (range) | worst objective difference vs whole map | one shard's share of a pass (ms) |");
    println!("|---:|---|---:|---:|---|---|---|---:|");
    for (kind, observations) in [("revisit", &revisits), ("new place", &new_places)] {
        let whole: Vec<(f64, Solution)> = (observations.iter())
            .map(|b| time_solves(&map, b, repeat))
            .collect();
        for shards in [1usize, 4, 16, 64] {
            let split = ShardedMap::split(&map, shards);
            let solves: Vec<(f64, Solution)> = if shards == 1 {
                whole.clone()
            } else {
                (observations.iter())
                    .map(|b| time_solves(&split, b, repeat))
                    .collect()
            };
            let part = Dictionary::from_col_major(
                n,
                m / shards,
                &map.as_slice()[..n * (m / shards)],
                Normalization::AsGiven,
            )
            .expect("valid columns");
            let share = pass_seconds(&part, &observations[0], repeat);
            let seconds = median(solves.iter().map(|(t, _)| *t).collect());
            let range = |f: fn(&Solution) -> usize| {
                let values: Vec<usize> = solves.iter().map(|(_, s)| f(s)).collect();
                let (lo, hi) = (values.iter().min(), values.iter().max());
                format!("{}–{}", lo.unwrap_or(&0), hi.unwrap_or(&0))
            };
            let difference = (solves.iter().zip(&whole))
                .map(|((_, s), (_, w))| (s.objective - w.objective).abs() / w.objective)
                .fold(0.0, f64::max);
            println!(
                "| {shards} | {kind} | {:.2} | {:.1} | {} | {} | {difference:.1e} | {:.3} |",
                seconds * 1e3,
                seconds / pass,
                range(|s| s.passes),
                range(|s| s.rounds),
                share * 1e3
            );
        }
    }
}
