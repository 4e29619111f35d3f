//! The study behind `match`'s decision and its evidence: one ℓ1 pass (K = 1, every query's
//! coefficients kept, cached) and the cosines of a reference/query pair, then every decision
//! rule and evidence variant rescored offline exactly as the detector's sequence score does it
//! (slope 1, forwards, ±1 frame of slack, only columns the current query gives evidence to).
//!
//! `cargo run --release -p l1place-studies --bin loop_match_decide -- SET [k=20] [k2=0] [lambda=0.02] [whiten=0|1]
//! [w=0] [mask=0|D|off] [cache=FILE] [study=decide|evidence|short]`, SET one of
//! * `nordland:STEP:DESC`: winter queries against the summer reference (every STEP-th frame),
//!   `aligned:2` ground truth, reported on three query ranges: `choose` (the first third, where
//!   the decision's τ is chosen), `report` (the other two thirds) and `all`;
//! * `nordland-half:STEP:DESC`: the same with only the first half of the summer frames as the
//!   reference, so the later half of the queries has no match (`mapped`, `unmapped`, `all`);
//! * `synthetic-half:DENSITY:DESC`: the same with only the places first visited in the first
//!   15 visits mapped.
//!
//! Each cell reads `τ:accepted/precision/recall/u(accepted queries that have no match)`, `*`
//! where the target is met.
//! * `synthetic:DENSITY:DESC`: the synthetic world split in two, the first visit of every
//!   place as the reference and the revisit loops as the queries (a pose within the world's
//!   radius is a match); reported on `all` only.
//!
//! `k2=L` scores each column by the better of its K-frame and L-frame means (`loops`'
//! `--long-sequence`, here also shorter than K; 0: K alone).
//!
//! `whiten=1` subtracts the reference set's mean descriptor from every atom and query before
//! solving (the atoms and queries are then scaled to unit norm again).
//!
//! `w` adds w·max(0, cos) to the ℓ1 evidence the decision study reads; `mask=D` lets the
//! columns within D of one the query itself gives evidence to be hypotheses (0, the default,
//! is the detector's rule), `mask=off` every column.
//!
//! Decision rules (each accepts the hypothesis j* of best sequence score S*; none reads labels):
//! * `explained`: `S* ≥ τ·ē` (ē the mean explained share of the K frames): the `loops` rule;
//! * `margin:R`: `1 − S₂/S* ≥ τ`, S₂ the best sequence score of a column more than R columns
//!   from j* (every column, not only those the query gives evidence to): SeqSLAM's uniqueness;
//! * `cmargin:R`: the margin of the scores less their mean μ over every column,
//!   `1 − (S₂ − μ)/(S* − μ) ≥ τ` (the background a dense cosine score keeps);
//! * `smargin:R`: `cmargin:R`, and the query itself gives evidence to a column within 10 of j*;
//! * `z`: `(S* − μ)/σ ≥ 10τ` over the sequence scores of every column.
//!
//! Evidence variants (`study=evidence`): `l1` the detector's `|x̂_j|·(1 − share)`, `l1+wcos`
//! that plus w·max(0, cos), `l1top:N` the l1 evidence kept only on the N columns of highest
//! cosine, `l1,unmasked` the l1 evidence with every column a hypothesis (not only those the
//! query itself gives evidence to), `nn` the cosine baseline. `study=short`: K = 1 … 20 with
//! every column a hypothesis, the l1 evidence against place-level evidence (±1, ±2) and
//! against `l1 + w·cos`.

use anyhow::{bail, Context, Result};
use l1place::datasets::{list_images, Frames, GroundTruth, Setting, Source};
use l1place::eval::{pr_curve, precision_recall_at, Detection, LoopMetrics};
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings, Method};
use rayon::prelude::*;
use std::ops::Range;
use std::path::PathBuf;
use std::time::Instant;

#[path = "loop_sets/mod.rs"]
#[allow(dead_code)] // the named sets' `load`: this study builds reference/query pairs instead
mod loop_sets;
use loop_sets::{best_recall, root, synthetic};

/// One query's ℓ1 answer: the non-zero normalised coefficients `x̂_j` and the innovation share.
type Sparse = (Vec<(u32, f32)>, f64);

/// A reference/query pair with its ground truth and the query ranges to report.
struct Pair {
    reference: Vec<Vec<f64>>,
    query: Vec<Vec<f64>>,
    truth: GroundTruth,
    ranges: Vec<(&'static str, Range<usize>)>,
}

fn load_pair(set: &str) -> Result<Pair> {
    let (kind, rest) = set.split_once(':').context("SET is kind:...")?;
    match kind {
        "nordland" | "nordland-half" => {
            let (step, desc) = rest.split_once(':').context("nordland:STEP:DESC")?;
            let step: usize = step.parse()?;
            let season = |s: &str| -> Result<Frames> {
                let all = list_images(&root().join("nordland").join(s))?;
                loop_sets::describe(
                    &Source::Images(all.into_iter().step_by(step).collect()),
                    desc,
                )
            };
            let mut reference = season("summer")?.descriptors;
            let query = season("winter")?.descriptors;
            let nq = query.len();
            let ranges = if kind == "nordland-half" {
                // Only the first half of the route is mapped: the later queries have no match.
                reference.truncate(nq / 2);
                let half = nq / 2 - 2;
                vec![("mapped", 0..half), ("unmapped", half..nq), ("all", 0..nq)]
            } else {
                let third = nq / 3;
                vec![("choose", 0..third), ("report", third..nq), ("all", 0..nq)]
            };
            let nr = reference.len();
            let pairs =
                (0..nq).flat_map(|q| (q.saturating_sub(2)..(q + 3).min(nr)).map(move |r| (q, r)));
            let truth = GroundTruth::from_pairs(Setting::Match, nq, nr, pairs);
            Ok(Pair {
                reference,
                query,
                truth,
                ranges,
            })
        }
        "synthetic" | "synthetic-half" => {
            // synthetic-half maps only the places first visited in the first 15 visits.
            let mapped = if kind == "synthetic-half" {
                15
            } else {
                usize::MAX
            };
            let (frames, config) = synthetic(rest)?;
            let world = frames.world.clone().context("synthetic world")?;
            // The first visit of every place is the reference lap; the rest are queries.
            let mut first_visit = vec![usize::MAX; config.places];
            for (&place, &visit) in world.place.iter().zip(&world.visit) {
                first_visit[place] = first_visit[place].min(visit);
            }
            let is_reference: Vec<bool> = (0..world.len())
                .map(|f| world.visit[f] == first_visit[world.place[f]])
                .collect();
            let (mut reference, mut query, mut rpose, mut qpose) = (vec![], vec![], vec![], vec![]);
            for (f, d) in frames.descriptors.iter().enumerate() {
                if is_reference[f] {
                    if world.visit[f] < mapped {
                        reference.push(d.clone());
                        rpose.push(world.poses[f]);
                    }
                } else {
                    query.push(d.clone());
                    qpose.push(world.poses[f]);
                }
            }
            let radius = world.radius;
            let pairs = qpose.iter().enumerate().flat_map(|(q, a)| {
                rpose.iter().enumerate().filter_map(move |(r, b)| {
                    ((a[0] - b[0]).hypot(a[1] - b[1]) <= radius).then_some((q, r))
                })
            });
            let truth =
                GroundTruth::from_pairs(Setting::Match, query.len(), reference.len(), pairs);
            let nq = query.len();
            Ok(Pair {
                reference,
                query,
                truth,
                ranges: vec![("all", 0..nq)],
            })
        }
        _ => bail!("unknown set kind {kind}"),
    }
}

/// Subtracts the reference mean from every descriptor (the detector renormalises).
fn whiten(pair: &mut Pair) {
    let n = pair.reference[0].len();
    let mut mean = vec![0.0; n];
    for d in &pair.reference {
        for (m, v) in mean.iter_mut().zip(d) {
            *m += v / pair.reference.len() as f64;
        }
    }
    for d in pair.reference.iter_mut().chain(pair.query.iter_mut()) {
        for (v, m) in d.iter_mut().zip(&mean) {
            *v -= m;
        }
    }
}

/// The ℓ1 pass: every query's non-zero |x̂_j| and innovation share, solved in parallel.
fn l1_pass(pair: &Pair, lambda: f64) -> Result<Vec<Sparse>> {
    let settings = LoopSettings {
        method: Method::L1,
        lambda,
        backward: false,
        sequence: 1,
        pattern_threshold: 0.0,
        ..LoopSettings::default()
    };
    let mut detector = LoopDetector::new(settings, pair.reference[0].len())?;
    for d in &pair.reference {
        detector.insert_reference(d)?;
    }
    let started = Instant::now();
    let records = detector.locate_batch(&pair.query, |_| {})?;
    let steps: usize = records.iter().map(|r| r.steps).sum();
    println!(
        "l1 pass: {} queries against {} references in {:.1} s wall ({:.0} steps per query)",
        pair.query.len(),
        pair.reference.len(),
        started.elapsed().as_secs_f64(),
        steps as f64 / pair.query.len() as f64
    );
    Ok(records
        .into_iter()
        .map(|r| {
            let sparse = r
                .pattern
                .iter()
                .map(|&(j, x)| (j as u32, x as f32))
                .collect();
            (sparse, r.innovation_share)
        })
        .collect())
}

/// `max(0, cos)` of every query with every reference (unit descriptors).
fn cosines(pair: &Pair) -> Vec<Vec<f32>> {
    let unit = |d: &Vec<f64>| -> Vec<f64> {
        let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        d.iter().map(|v| v / norm).collect()
    };
    let reference: Vec<Vec<f64>> = pair.reference.iter().map(unit).collect();
    pair.query
        .par_iter()
        .map(|q| {
            let q = unit(q);
            reference
                .iter()
                .map(|r| r.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>().max(0.0) as f32)
                .collect()
        })
        .collect()
}

/// The detector's evidence rows `|x̂_j|·(1 − share)`, dense.
fn l1_evidence(l1: &[Sparse], nr: usize) -> Vec<Vec<f32>> {
    l1.iter()
        .map(|(sparse, share)| {
            let mut row = vec![0.0f32; nr];
            for &(j, x) in sparse {
                row[j as usize] = x.abs() * (1.0 - *share) as f32;
            }
            row
        })
        .collect()
}

/// Each row's place-level evidence: the mean of the columns within ±`radius` (the sequence
/// score then sums it along the line as it sums the `max` slack).
fn place(ev: &[Vec<f32>], radius: usize) -> Vec<Vec<f32>> {
    ev.par_iter()
        .map(|row| {
            (0..row.len())
                .map(|c| {
                    let near = &row[c.saturating_sub(radius)..(c + radius + 1).min(row.len())];
                    near.iter().sum::<f32>() / (2 * radius + 1) as f32
                })
                .collect()
        })
        .collect()
}

/// Short sequences with every column a hypothesis (`match`'s defaults but K): the detector's
/// evidence against place-level evidence over ±1 and ±2 columns and against the coefficient
/// plus w·max(0, cos), each for K = 1, 2, 3, 5, 10, 20; R@1 / AP / R@100P on every range.
fn short_study(pair: &Pair, l1: &[Sparse], cos: &[Vec<f32>]) {
    let nr = pair.reference.len();
    let shares: Vec<f64> = l1.iter().map(|(_, s)| *s).collect();
    let base = l1_evidence(l1, nr);
    let mut variants: Vec<(String, Vec<Vec<f32>>)> = vec![
        ("l1 (max ±1)".into(), dilate(&base)),
        ("l1 place ±1".into(), place(&base, 1)),
        ("l1 place ±2".into(), place(&base, 2)),
        ("nn (max ±1)".into(), dilate(cos)),
    ];
    for w in [0.05f32, 0.1, 0.2, 0.5, 1.0, 2.0] {
        variants.push((format!("l1+{w}cos"), dilate(&mix(&base, cos, w))));
    }
    for kk in [1usize, 2, 3, 5, 10, 20] {
        for (name, dil) in &variants {
            let ans = answers(&base, dil, &shares, kk, None, 0);
            println!("K={kk:<2} {name:<12} | {}", range_cells(pair, &ans));
        }
    }
}

/// Each row dilated by the ±1 slack (the maximum of the three columns).
fn dilate(ev: &[Vec<f32>]) -> Vec<Vec<f32>> {
    ev.par_iter()
        .map(|row| {
            (0..row.len())
                .map(|c| {
                    let lo = c.saturating_sub(1);
                    let hi = (c + 1).min(row.len() - 1);
                    row[lo..=hi].iter().copied().fold(0.0, f32::max)
                })
                .collect()
        })
        .collect()
}

/// What one query's sequence scores give every decision rule.
#[derive(Clone, Copy, Default)]
struct Answer {
    hypothesis: Option<usize>,
    score: f64,
    /// Mean explained share of the K frames read.
    explained: f64,
    /// Best score more than 2, 5, 10, 20 columns from the hypothesis (every column).
    outside: [f64; 4],
    /// Mean and standard deviation of every column's score.
    mean: f64,
    std: f64,
    /// Whether the query itself gives evidence to a column within 10 of the hypothesis.
    supported: bool,
}

const RADII: [usize; 4] = [2, 5, 10, 20];

/// The sequence score of every query over `ev` (dilated `dil`), as the detector computes it.
/// `mask = Some(d)`: only columns within d of a column the query itself gives evidence to are
/// hypotheses (d = 0 is the detector's rule); `None`: every column is.
fn answers(
    ev: &[Vec<f32>],
    dil: &[Vec<f32>],
    shares: &[f64],
    k: usize,
    mask: Option<usize>,
    second: usize,
) -> Vec<Answer> {
    (0..ev.len())
        .into_par_iter()
        .map(|i| {
            let nr = ev[i].len();
            // Each column's mean over K frames, or the better of it and its mean over the
            // second length when one is given (0: none).
            let mut totals = vec![0.0f64; nr];
            for (n, &length) in [k, second].iter().enumerate() {
                if length == 0 {
                    continue;
                }
                let mut sums = vec![0.0f64; nr];
                for back in 0..length.min(i + 1) {
                    let row = &dil[i - back];
                    for j in back..nr {
                        sums[j] += f64::from(row[j - back]);
                    }
                }
                for (t, s) in totals.iter_mut().zip(&sums) {
                    let mean = s / length as f64;
                    *t = if n == 0 { mean } else { t.max(mean) };
                }
            }
            let frames = k.max(second).min(i + 1);
            let eligible: Vec<bool> = match mask {
                None => vec![true; nr],
                // Head support: the line has evidence in one of its last d − 1000 frames.
                Some(d) if d > 1000 => (0..nr)
                    .map(|j| (0..(d - 1000).min(i + 1).min(j + 1)).any(|b| dil[i - b][j - b] > 0.0))
                    .collect(),
                Some(d) => (0..nr)
                    .map(|j| {
                        ev[i][j.saturating_sub(d)..(j + d + 1).min(nr)]
                            .iter()
                            .any(|&v| v > 0.0)
                    })
                    .collect(),
            };
            let mut best: Option<(usize, f64)> = None;
            for (j, &t) in totals.iter().enumerate() {
                if eligible[j] && best.is_none_or(|(_, s)| t > s) {
                    best = Some((j, t));
                }
            }
            let explained = (0..frames).map(|b| 1.0 - shares[i - b]).sum::<f64>() / frames as f64;
            let mean = totals.iter().sum::<f64>() / nr as f64;
            let var = totals.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / nr as f64;
            let Some((j, score)) = best else {
                return Answer::default();
            };
            let mut outside = [0.0; 4];
            for (o, &r) in outside.iter_mut().zip(&RADII) {
                *o = totals
                    .iter()
                    .enumerate()
                    .filter(|(c, _)| c.abs_diff(j) > r)
                    .map(|(_, &t)| t)
                    .fold(0.0, f64::max);
            }
            let near = j.saturating_sub(10)..(j + 11).min(nr);
            Answer {
                hypothesis: Some(j),
                score,
                explained,
                outside,
                mean,
                std: var.sqrt(),
                supported: ev[i][near].iter().any(|&v| v > 0.0),
            }
        })
        .collect()
}

fn detections(answers: &[Answer], truth: &GroundTruth, range: Range<usize>) -> Vec<Detection> {
    range
        .map(|q| Detection {
            query: q,
            hypothesis: answers[q].hypothesis,
            score: answers[q].score,
            correct: answers[q].hypothesis.is_some_and(|h| truth.is_match(q, h)),
        })
        .collect()
}

fn positives(truth: &GroundTruth, range: Range<usize>) -> usize {
    range.filter(|&q| !truth.matches(q).is_empty()).count()
}

/// The decision statistic of one rule (accept when ≥ τ).
fn statistic(rule: &str, a: &Answer) -> f64 {
    if a.score <= 0.0 {
        return f64::NEG_INFINITY;
    }
    match rule {
        "explained" => a.score / a.explained.max(1e-12),
        "z" => (a.score - a.mean) / a.std.max(1e-12) / 10.0,
        _ => {
            let (kind, r) = rule.split_once(':').unwrap_or((rule, "10"));
            let r: usize = r.parse().unwrap_or(10);
            let slot = RADII.iter().position(|&x| x == r).unwrap_or(2);
            if kind == "smargin" && !a.supported {
                f64::NEG_INFINITY
            } else if kind == "cmargin" || kind == "smargin" {
                1.0 - (a.outside[slot] - a.mean) / (a.score - a.mean).max(1e-12)
            } else {
                1.0 - a.outside[slot] / a.score
            }
        }
    }
}

fn decide_study(pair: &Pair, answers: &[Answer]) {
    let rules = [
        "explained",
        "margin:2",
        "margin:5",
        "margin:10",
        "margin:20",
        "cmargin:10",
        "smargin:10",
        "z",
    ];
    for (name, range) in &pair.ranges {
        let det = detections(answers, &pair.truth, range.clone());
        let pos = positives(&pair.truth, range.clone());
        let m = LoopMetrics::from_detections(det.len(), pos, &det, 1.0);
        let best = best_recall(&pr_curve(&det, pos), 0.9);
        println!(
            "[{name}] queries {} positives {pos}: R@1 {:.3} AP {:.3} R@100P {:.3} best R at P≥0.9 {best:.3} (need R ≥ {:.3})",
            det.len(),
            m.recall_at_1,
            m.average_precision,
            m.recall_at_100_precision,
            0.7 * best
        );
        for rule in rules {
            let mut cells = Vec::new();
            let mut ok = Vec::new();
            for t in 1..=19 {
                let tau = f64::from(t) * 0.05;
                let decided: Vec<Detection> = det
                    .iter()
                    .map(|d| Detection {
                        score: if statistic(rule, &answers[d.query]) >= tau {
                            1.0
                        } else {
                            0.0
                        },
                        ..*d
                    })
                    .collect();
                let at = precision_recall_at(&decided, pos, 1.0);
                // Accepted queries that have no match at all (a place the map never saw).
                let unmatched = (decided.iter())
                    .filter(|d| d.score > 0.0 && pair.truth.matches(d.query).is_empty())
                    .count();
                let met = at.precision >= 0.85 && at.recall >= 0.7 * best && at.detections > 0;
                if met {
                    ok.push(format!("{tau:.2}"));
                }
                cells.push(format!(
                    "{tau:.2}:{}/{:.2}/{:.2}/u{unmatched}{}",
                    at.detections,
                    at.precision,
                    at.recall,
                    if met { "*" } else { "" }
                ));
            }
            println!("  {rule:<10} met at τ ∈ {{{}}}", ok.join(", "));
            println!("    {}", cells.join(" "));
        }
    }
}

/// `range: R@1 AP R@100P` of `answers` on each of the pair's query ranges, joined by ` | `.
fn range_cells(pair: &Pair, answers: &[Answer]) -> String {
    let cells: Vec<String> = (pair.ranges.iter())
        .map(|(r, range)| {
            let det = detections(answers, &pair.truth, range.clone());
            let pos = positives(&pair.truth, range.clone());
            let m = LoopMetrics::from_detections(det.len(), pos, &det, 1.0);
            format!(
                "{r}: {:.3} {:.3} {:.3}",
                m.recall_at_1, m.average_precision, m.recall_at_100_precision
            )
        })
        .collect();
    cells.join(" | ")
}

/// `l1 + w·cos`, row by row.
fn mix(l1: &[Vec<f32>], cos: &[Vec<f32>], w: f32) -> Vec<Vec<f32>> {
    l1.iter()
        .zip(cos)
        .map(|(e, c)| e.iter().zip(c).map(|(x, y)| x + w * y).collect())
        .collect()
}

/// An evidence variant: its name, its dense rows and the shares its decision reads.
type Variant<'a> = (String, Vec<Vec<f32>>, &'a [f64]);

fn evidence_study(pair: &Pair, l1: &[Sparse], cos: &[Vec<f32>], k: usize) {
    let nr = pair.reference.len();
    let shares: Vec<f64> = l1.iter().map(|(_, s)| *s).collect();
    let ones = vec![0.0; l1.len()];
    let base = l1_evidence(l1, nr);
    let mut variants: Vec<Variant> = vec![
        ("l1".into(), base.clone(), &shares),
        ("nn".into(), cos.to_vec(), &ones),
    ];
    for w in [0.001f32, 0.005, 0.02, 0.05, 0.1, 0.2, 0.5] {
        variants.push((format!("l1+{w}cos"), mix(&base, cos, w), &shares));
    }
    for top in [5usize, 20] {
        let kept = base
            .iter()
            .zip(cos)
            .map(|(e, c)| {
                let mut order: Vec<usize> = (0..nr).collect();
                order.sort_by(|&a, &b| c[b].total_cmp(&c[a]));
                let mut row = vec![0.0f32; nr];
                for &j in order.iter().take(top) {
                    row[j] = e[j];
                }
                row
            })
            .collect();
        variants.push((format!("l1top:{top}"), kept, &shares));
    }
    variants.push(("l1,unmasked".into(), base.clone(), &shares));
    for d in [1usize, 10, 1002, 1003, 1005] {
        let dil = dilate(&base);
        for kk in [1, k] {
            let ans = answers(&base, &dil, &shares, kk, Some(d), 0);
            println!("K={kk:<2} l1,mask±{d:<5} | {}", range_cells(pair, &ans));
        }
    }
    for (name, ev, sh) in &variants {
        let dil = dilate(ev);
        for kk in [1, k] {
            let ans = answers(ev, &dil, sh, kk, (name != "l1,unmasked").then_some(0), 0);
            println!("K={kk:<2} {name:<12} | {}", range_cells(pair, &ans));
        }
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(set) = args.first() else {
        bail!("usage: loop_match_decide SET [key=value ...]");
    };
    let (mut k, mut lambda, mut white, mut weight) = (20usize, 0.02f64, false, 0.0f32);
    let mut mask = Some(0usize);
    let mut second = 0usize;
    let mut cache: Option<PathBuf> = None;
    let mut study = "decide".to_string();
    for pair in &args[1..] {
        let (key, value) = pair.split_once('=').context("key=value")?;
        match key {
            "k" => k = value.parse()?,
            "k2" => second = value.parse()?,
            "w" => weight = value.parse()?,
            "mask" => mask = (value != "off").then(|| value.parse()).transpose()?,
            "lambda" => lambda = value.parse()?,
            "whiten" => white = value == "1",
            "cache" => cache = Some(PathBuf::from(value)),
            "study" => study = value.to_string(),
            _ => bail!("unknown key {key}"),
        }
    }
    let started = Instant::now();
    let mut pair = load_pair(set)?;
    println!(
        "{set}: {} references, {} queries, described in {:.1} s",
        pair.reference.len(),
        pair.query.len(),
        started.elapsed().as_secs_f64()
    );
    if white {
        whiten(&mut pair);
    }
    let l1: Vec<Sparse> = match &cache {
        Some(path) if path.exists() => serde_json::from_slice(&std::fs::read(path)?)?,
        _ => {
            let l1 = l1_pass(&pair, lambda)?;
            if let Some(path) = &cache {
                std::fs::write(path, serde_json::to_vec(&l1)?)?;
            }
            l1
        }
    };
    if l1.len() != pair.query.len() {
        bail!(
            "the cache holds {} queries, the set {}",
            l1.len(),
            pair.query.len()
        );
    }
    let cos = cosines(&pair);
    match study.as_str() {
        "decide" => {
            let nr = pair.reference.len();
            let ev = mix(&l1_evidence(&l1, nr), &cos, weight);
            let shares: Vec<f64> = l1.iter().map(|(_, s)| *s).collect();
            let dil = dilate(&ev);
            println!("l1 + {weight}·cos, K = {k}, mask {mask:?}:");
            decide_study(&pair, &answers(&ev, &dil, &shares, k, mask, second));
            let ones = vec![0.0; cos.len()];
            println!("nn, K = {k}:");
            decide_study(&pair, &answers(&cos, &dilate(&cos), &ones, k, mask, second));
        }
        "evidence" => evidence_study(&pair, &l1, &cos, k),
        "short" => short_study(&pair, &l1, &cos),
        _ => bail!("unknown study {study}"),
    }
    Ok(())
}
