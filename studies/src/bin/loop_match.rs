//! The study behind `match`'s sequence length K on Nordland (winter queries against the summer
//! reference, `aligned:2` ground truth): one ℓ1 pass and one nearest-neighbour pass at the
//! defaults with K = 1, keeping every query's coefficients, then every K and evidence variant
//! rescored offline exactly as the detector's sequence score does it (slope 1, forwards, ±1
//! frame of slack, only columns the current query gives evidence to). Reports Recall@1, AP and
//! recall at 100 % precision on three query ranges: `choose` (the first third, where K is
//! chosen), `report` (the other two thirds) and `all`.
//!
//! `cargo run --release -p l1place-studies --bin loop_match -- [descriptor=hog:64x48] [step=1]
//! [cache=FILE]`: with `cache` the ℓ1 coefficients are read from FILE when it exists and
//! written there otherwise (the ℓ1 pass is the slow part).
//!
//! Evidence variants (the item-4 ideas that need no new solve):
//! * `ev`: `v(j) = |x̂_j|·(1 − share)` (l1) or `max(0, cos)` (nn), slack = max over ±1;
//! * `place`: slack = mean over ±1 (place-level evidence, `--slack place`);
//! * `pos`: l1 on the positive coefficients only;
//! * `confirm`: the l1 score's three best candidates, the one whose cosine sequence score is
//!   highest chosen (a hypothesis proposed by the coefficients and confirmed by the residual,
//!   since a single column's residual is `√(1 − cos²)`), scored by its l1 score.

use anyhow::{bail, Context, Result};
use l1place::datasets::{list_images, load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::eval::{Detection, LoopMetrics};
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings, Method};
use std::path::PathBuf;
use std::time::Instant;

/// The datasets folder: `$L1PLACE_DATASETS` or `../shared/datasets`.
fn root() -> PathBuf {
    std::env::var_os("L1PLACE_DATASETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/datasets"))
}

/// One query's ℓ1 answer: the non-zero signed coefficients `x̂_j` and the innovation share.
type Sparse = (Vec<(u32, f32)>, f64);

/// Sequence score of query i for column j over evidence `ev` (one dense row per query).
fn seq(ev: &[Vec<f32>], i: usize, j: usize, k: usize, place: bool) -> f64 {
    let mut total = 0.0f64;
    for back in 0..k.min(i + 1) {
        let row = &ev[i - back];
        let Some(c) = j.checked_sub(back) else { break };
        let lo = c.saturating_sub(1);
        let hi = (c + 1).min(row.len() - 1);
        let near = row[lo..=hi].iter().map(|&v| f64::from(v));
        total += if place {
            near.sum::<f64>() / 3.0
        } else {
            near.fold(0.0, f64::max)
        };
    }
    total / k as f64
}

/// Hypothesis and score of every query for one variant; `cos` is the nn evidence (for
/// `confirm`).
fn decide(ev: &[Vec<f32>], cos: &[Vec<f32>], k: usize, variant: &str) -> Vec<(usize, f64)> {
    let place = variant == "place";
    (0..ev.len())
        .map(|i| {
            let mut scored: Vec<(usize, f64)> = ev[i]
                .iter()
                .enumerate()
                .filter(|(_, &v)| v > 0.0)
                .map(|(j, _)| (j, seq(ev, i, j, k, place)))
                .collect();
            scored.sort_by(|a, b| b.1.total_cmp(&a.1));
            if scored.is_empty() {
                return (usize::MAX, 0.0);
            }
            if variant == "confirm" {
                let pick = scored
                    .iter()
                    .take(3)
                    .max_by(|a, b| {
                        seq(cos, i, a.0, k, false).total_cmp(&seq(cos, i, b.0, k, false))
                    })
                    .copied()
                    .unwrap_or(scored[0]);
                return pick;
            }
            scored[0]
        })
        .collect()
}

/// R@1, AP and R@100P of the decisions over queries `range`.
fn metrics(
    decisions: &[(usize, f64)],
    truth: &l1place::datasets::GroundTruth,
    range: std::ops::Range<usize>,
) -> LoopMetrics {
    let detections: Vec<Detection> = range
        .clone()
        .map(|q| {
            let (h, s) = decisions[q];
            let hypothesis = (h != usize::MAX).then_some(h);
            Detection {
                query: q,
                hypothesis,
                score: s,
                correct: hypothesis.is_some_and(|h| truth.is_match(q, h)),
            }
        })
        .collect();
    let positives = range.filter(|&q| !truth.matches(q).is_empty()).count();
    LoopMetrics::from_detections(detections.len(), positives, &detections, 1.0)
}

fn main() -> Result<()> {
    let mut descriptor = "hog:64x48".to_string();
    let mut step = 1usize;
    let mut cache: Option<PathBuf> = None;
    for pair in std::env::args().skip(1) {
        let (key, value) = pair.split_once('=').context("key=value")?;
        match key {
            "descriptor" => descriptor = value.to_string(),
            "step" => step = value.parse()?,
            "cache" => cache = Some(PathBuf::from(value)),
            _ => bail!("unknown key {key}"),
        }
    }
    let load = |season: &str| -> Result<l1place::datasets::Frames> {
        let all = list_images(&root().join("nordland").join(season))?;
        let images = all.into_iter().step_by(step).collect();
        Ok(load_frames(
            &Source::Images(images),
            descriptor.parse()?,
            &SyntheticConfig::default(),
            false,
            &|_, _| {},
        )?)
    };
    let reference = load("summer")?;
    let query = load("winter")?;
    let (nq, nr) = (query.len(), reference.len());
    let truth = "aligned:2".parse::<GroundTruthSpec>()?.load_match(nq, nr)?;
    let settings = |method| LoopSettings {
        method,
        backward: false,
        sequence: 1,
        ..LoopSettings::default()
    };

    let cached: Option<Vec<Sparse>> = match &cache {
        Some(path) if path.exists() => Some(serde_json::from_slice(&std::fs::read(path)?)?),
        _ => None,
    };
    let l1: Vec<Sparse> = match cached {
        Some(v) => v,
        None => {
            let started = Instant::now();
            let mut detector = LoopDetector::new(settings(Method::L1), reference.dimension)?;
            for d in &reference.descriptors {
                detector.insert_reference(d)?;
            }
            let mut out = Vec::with_capacity(nq);
            let mut steps = 0usize;
            for d in &query.descriptors {
                let record = detector.locate(d)?;
                steps += record.steps;
                let sparse = detector
                    .coefficients()
                    .iter()
                    .enumerate()
                    .filter(|(_, &x)| x != 0.0)
                    .map(|(j, &x)| (j as u32, x as f32))
                    .collect();
                out.push((sparse, record.innovation_share));
            }
            println!(
                "l1 pass: {nq} queries against {nr} references in {:.1} s ({:.0} steps per query)",
                started.elapsed().as_secs_f64(),
                steps as f64 / nq as f64
            );
            if let Some(path) = &cache {
                std::fs::write(path, serde_json::to_vec(&out)?)?;
            }
            out
        }
    };
    if l1.len() != nq {
        bail!("the cache holds {} queries, the set {nq}", l1.len());
    }
    let started = Instant::now();
    let mut detector = LoopDetector::new(settings(Method::Nn), reference.dimension)?;
    for d in &reference.descriptors {
        detector.insert_reference(d)?;
    }
    let mut cos: Vec<Vec<f32>> = Vec::with_capacity(nq);
    for d in &query.descriptors {
        detector.locate(d)?;
        cos.push(
            detector
                .cosines()
                .iter()
                .map(|&c| c.max(0.0) as f32)
                .collect(),
        );
    }
    println!("nn pass: {:.1} s", started.elapsed().as_secs_f64());
    let dense = |positive: bool| -> Vec<Vec<f32>> {
        l1.iter()
            .map(|(sparse, share)| {
                let mut row = vec![0.0f32; nr];
                let norm = sparse
                    .iter()
                    .map(|&(_, x)| f64::from(x).powi(2))
                    .sum::<f64>()
                    .sqrt();
                for &(j, x) in sparse {
                    if norm > 0.0 && (!positive || x > 0.0) {
                        row[j as usize] = x.abs() * (1.0 - *share) as f32;
                    }
                }
                row
            })
            .collect()
    };
    let l1_ev = dense(false);
    let l1_pos = dense(true);
    let third = nq / 3;
    let ranges = [("choose", 0..third), ("report", third..nq), ("all", 0..nq)];
    println!("K | method variant | range: R@1 AP R@100P ...");
    for k in [1usize, 2, 3, 5, 8, 10, 15, 20] {
        for (method, variant, ev) in [
            ("l1", "ev", &l1_ev),
            ("l1", "place", &l1_ev),
            ("l1", "pos", &l1_pos),
            ("l1", "confirm", &l1_ev),
            ("nn", "ev", &cos),
            ("nn", "place", &cos),
        ] {
            let decisions = decide(ev, &cos, k, variant);
            let cells: Vec<String> = ranges
                .iter()
                .map(|(name, range)| {
                    let m = metrics(&decisions, &truth, range.clone());
                    format!(
                        "{name}: {:.3} {:.3} {:.3}",
                        m.recall_at_1, m.average_precision, m.recall_at_100_precision
                    )
                })
                .collect();
            println!("K={k:<2} {method} {variant:<8} | {}", cells.join(" | "));
        }
    }
    Ok(())
}
