//! The study behind the loop-closure decision rule: runs the detector once per set and method,
//! keeps every frame's evidence, and scores each frame by several label-free rules computed
//! from that evidence. For each rule it prints the threshold-free metrics and, over a grid of
//! τ, where the operating point meets the target (precision ≥ 0.85 and recall ≥ 0.7 ×
//! the best recall reachable at precision ≥ 0.9), so that one τ can be read off that works on
//! every set.
//!
//! `cargo run --release --example loop_rules -- SETS [k=K] [method=l1|nn] [lambda=L]`, SETS as
//! in `loop_defaults` (`corridor:gist,synthetic:2:thumb:8x6,...`).
//!
//! Rules, with `S(j)` the sequence score of column j (evidence of the last K frames summed along
//! the unit-slope diagonals, forwards or backwards, one frame of slack) and j* its best column:
//! * `seq`: `S(j*)` (the score of the first round);
//! * `ratioR`: `1 − S₂/S(j*)`, S₂ the best score more than R columns away from j*;
//! * `cons`: `S(j*)/U`, U the mean over the K frames of each frame's own best evidence;
//! * `pos`: `seq` on the positive coefficients only;
//! * `pos-ratioR`: `ratioR` on the positive coefficients only;
//! * `place`: the slack sums over ±1 instead of taking the maximum (place-level evidence).

use anyhow::{bail, Context, Result};
use l1place::datasets::GroundTruth;
use l1place::engine::{Dictionary, Homotopy, Normalization, Problem, Solver};
use l1place::tasks::loop_closure::{evaluate_with, LoopDetector, LoopRecord, LoopSettings, Method};

#[path = "loop_sets/mod.rs"]
mod loop_sets;
use loop_sets::{best_recall, load};

/// What one frame left behind.
struct Frame {
    record: LoopRecord,
    /// Evidence per column (|x̂|·(1 − share), or max(0, cos)).
    evidence: Vec<f64>,
    /// Evidence of the positive coefficients only.
    positive: Vec<f64>,
    /// The best evidence the frame gives its own recent past (the last W frames alone as the
    /// map): single column, and summed over ±1 columns.
    reference: (f64, f64),
}

/// The evidence b gives the frames of `recent` (unit columns) when they alone are the map.
fn recent_evidence(
    recent: &[Vec<f64>],
    b: &[f64],
    method: Method,
    lambda: f64,
) -> Result<(f64, f64)> {
    if recent.is_empty() {
        return Ok((0.0, 0.0));
    }
    let v: Vec<f64> = match method {
        Method::Nn => recent
            .iter()
            .map(|a| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().max(0.0))
            .collect(),
        Method::L1 => {
            let mut dict = Dictionary::new(b.len(), Normalization::Require);
            for a in recent {
                dict.push(a)?;
            }
            let top = recent
                .iter()
                .map(|a| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().abs())
                .chain(b.iter().map(|x| x.abs()))
                .fold(0.0, f64::max);
            let solution = Homotopy::default().solve(&Problem::lasso(&dict, b, lambda * top)?)?;
            let norm = solution.l2_norm();
            let explained = 1.0 - solution.innovation_share();
            solution
                .x
                .iter()
                .map(|x| {
                    if norm > 0.0 {
                        x.abs() / norm * explained
                    } else {
                        0.0
                    }
                })
                .collect()
        }
    };
    let single = v.iter().copied().fold(0.0, f64::max);
    let summed = (0..v.len())
        .map(|c| {
            v[c.saturating_sub(1)..=(c + 1).min(v.len() - 1)]
                .iter()
                .sum::<f64>()
        })
        .fold(0.0, f64::max);
    Ok((single, summed))
}

/// How the slack of ±1 column is aggregated.
#[derive(Clone, Copy)]
enum Slack {
    Max,
    Sum,
}

/// Sequence scores of frame i over its columns.
fn sequence(frames: &[Frame], i: usize, k: usize, positive: bool, slack: Slack) -> Vec<f64> {
    fn pick(f: &Frame, positive: bool) -> &[f64] {
        if positive {
            &f.positive
        } else {
            &f.evidence
        }
    }
    let current = pick(&frames[i], positive);
    let columns = current.len();
    let mut best = vec![0.0f64; columns];
    for slope in [1i64, -1] {
        for (j, out) in best.iter_mut().enumerate() {
            if current[j] <= 0.0 {
                continue;
            }
            let mut total = 0.0;
            for back in 0..k.min(i + 1) {
                let v = pick(&frames[i - back], positive);
                let c = j as i64 - slope * back as i64;
                let mut acc = 0.0f64;
                for d in -1..=1 {
                    let cd = c + d;
                    if cd >= 0 && (cd as usize) < v.len() {
                        let x = v[cd as usize];
                        acc = match slack {
                            Slack::Max => acc.max(x),
                            Slack::Sum => acc + x,
                        };
                    }
                }
                total += acc;
            }
            *out = out.max(total / k as f64);
        }
    }
    best
}

/// The best column and its score.
fn argmax(s: &[f64]) -> Option<(usize, f64)> {
    s.iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|(_, v)| *v > 0.0)
}

/// `1 − S₂/S*`, S₂ the best score more than `r` columns from `j`.
fn ratio(s: &[f64], j: usize, r: usize) -> f64 {
    let top = s[j];
    let second = s
        .iter()
        .enumerate()
        .filter(|(c, _)| c.abs_diff(j) > r)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    if top > 0.0 {
        1.0 - second / top
    } else {
        0.0
    }
}

const RULES: &[&str] = &[
    "seq",
    "ratio2",
    "ratio5",
    "ratio10",
    "cons",
    "pos",
    "pos-ratio5",
    "place",
    "place-ratio5",
];

/// The hypothesis and score of frame i under `rule`.
fn rule(frames: &[Frame], i: usize, k: usize, name: &str) -> Option<(usize, f64)> {
    let positive = name.starts_with("pos");
    let slack = if name.starts_with("place") {
        Slack::Sum
    } else {
        Slack::Max
    };
    let s = sequence(frames, i, k, positive, slack);
    let (j, top) = argmax(&s)?;
    let score = match name {
        "seq" | "pos" => top,
        "place" => top / 3.0,
        "cons" => {
            let u: f64 = (0..k.min(i + 1))
                .map(|b| frames[i - b].evidence.iter().copied().fold(0.0, f64::max))
                .sum::<f64>()
                / k as f64;
            if u > 0.0 {
                top / u
            } else {
                0.0
            }
        }
        _ => {
            let r: usize = name.rsplit("ratio").next().unwrap_or("5").parse().ok()?;
            ratio(&s, j, r)
        }
    };
    Some((j, score))
}

/// Calibrated scores: each frame's base score as a z-score against the base scores of earlier
/// frames (all of them, or only those not accepted at threshold `z_tau`), robust (median and
/// 1.4826·MAD) or plain (mean and standard deviation), over the last `memory` of them; mapped
/// to `z/(1 + z)` for z > 0.
fn calibrate(base: &[Option<(usize, f64)>], rejected_only: Option<f64>, robust: bool) -> Vec<f64> {
    let memory = 500;
    let mut null: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let mut out = Vec::with_capacity(base.len());
    for b in base {
        let Some((_, s)) = *b else {
            out.push(0.0);
            continue;
        };
        let z = if null.len() >= 5 {
            let (centre, spread) = if robust {
                let mut v: Vec<f64> = null.iter().copied().collect();
                v.sort_by(f64::total_cmp);
                let med = v[v.len() / 2];
                let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
                dev.sort_by(f64::total_cmp);
                (med, 1.4826 * dev[dev.len() / 2])
            } else {
                let n = null.len() as f64;
                let m = null.iter().sum::<f64>() / n;
                let var = null.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
                (m, var.sqrt())
            };
            (s - centre) / spread.max(1e-12)
        } else {
            0.0
        };
        let accepted = rejected_only.is_some_and(|t| z >= t);
        if !accepted {
            null.push_back(s);
            if null.len() > memory {
                null.pop_front();
            }
        }
        out.push(if z > 0.0 { z / (1.0 + z) } else { 0.0 });
    }
    out
}

fn records_of(frames: &[Frame], base: &[Option<(usize, f64)>], score: &[f64]) -> Vec<LoopRecord> {
    (0..frames.len())
        .map(|i| {
            let mut r = frames[i].record.clone();
            r.hypothesis = base[i].map(|(j, _)| j);
            r.score = score[i];
            r
        })
        .collect()
}

fn report(set: &str, method: Method, frames: &[Frame], truth: &GroundTruth, k: usize) {
    let taus: Vec<f64> = (4..=19).map(|t| f64::from(t) * 0.05).collect();
    let zs: Vec<f64> = (2..=17).map(|t| f64::from(t) * 0.5).collect();
    let grid: Vec<f64> = (1..=16).map(|t| f64::from(t) * 0.1).collect();
    for name in ["seq", "place", "pos"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        for (label, summed) in [("eta1", false), ("eta3", true)] {
            let score: Vec<f64> = (0..frames.len())
                .map(|i| {
                    let n = k.min(i + 1);
                    let r = (0..n)
                        .map(|b| {
                            let (single, sum) = frames[i - b].reference;
                            if summed {
                                sum
                            } else {
                                single
                            }
                        })
                        .sum::<f64>()
                        / n as f64;
                    let s = base[i].map_or(0.0, |(_, s)| if name == "place" { 3.0 * s } else { s });
                    if r > 0.0 {
                        s / r
                    } else {
                        0.0
                    }
                })
                .collect();
            let records = records_of(frames, &base, &score);
            let e = evaluate_with(&records, truth, 0.5, |r| r.score);
            let best = best_recall(&e.pr, 0.9);
            let flags: String = grid
                .iter()
                .map(|&t| {
                    let at = evaluate_with(&records, truth, t, |r| r.score).metrics;
                    flag(at.precision, at.recall, best)
                })
                .collect();
            let m = &e.metrics;
            println!(
                "{set:<22} {:<3} {name}-{label:<8} AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} τ 0.1..1.6 {flags}",
                format!("{method:?}").to_lowercase(),
                m.average_precision,
                m.recall_at_100_precision,
                m.recall_at_1,
                best,
            );
        }
    }
    for name in ["seq", "place", "pos"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        for (label, robust) in [("z", false), ("zr", true)] {
            let all = records_of(frames, &base, &calibrate(&base, None, robust));
            let e = evaluate_with(&all, truth, 0.5, |r| r.score);
            let best = best_recall(&e.pr, 0.9);
            let mut flags = String::new();
            let mut flags_rej = String::new();
            let mut ap_rej = Vec::new();
            for &z in &zs {
                let t = z / (1.0 + z);
                let at = evaluate_with(&all, truth, t, |r| r.score).metrics;
                flags.push(flag(at.precision, at.recall, best));
                let rej = records_of(frames, &base, &calibrate(&base, Some(z), robust));
                let at = evaluate_with(&rej, truth, t, |r| r.score).metrics;
                flags_rej.push(flag(at.precision, at.recall, best));
                ap_rej.push(at.average_precision);
            }
            let m = &e.metrics;
            println!(
                "{set:<22} {:<3} {name}-{label:<8} AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} z 1..8.5 all {flags} rej {flags_rej} AP(rej) {:.3}..{:.3}",
                format!("{method:?}").to_lowercase(),
                m.average_precision,
                m.recall_at_100_precision,
                m.recall_at_1,
                best,
                ap_rej.iter().copied().fold(1.0, f64::min),
                ap_rej.iter().copied().fold(0.0, f64::max),
            );
        }
    }
    for name in RULES {
        let records: Vec<LoopRecord> = (0..frames.len())
            .map(|i| {
                let mut r = frames[i].record.clone();
                match rule(frames, i, k, name) {
                    Some((j, s)) => {
                        r.hypothesis = Some(j);
                        r.score = s;
                    }
                    None => {
                        r.hypothesis = None;
                        r.score = 0.0;
                    }
                }
                r
            })
            .collect();
        let e = evaluate_with(&records, truth, 0.5, |r| r.score);
        let best = best_recall(&e.pr, 0.9);
        let flags: String = taus
            .iter()
            .map(|&tau| {
                let at = evaluate_with(&records, truth, tau, |r| r.score).metrics;
                flag(at.precision, at.recall, best)
            })
            .collect();
        let m = &e.metrics;
        println!(
            "{set:<22} {:<3} {name:<13} AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} τ 0.20..0.95 {flags}",
            format!("{method:?}").to_lowercase(),
            m.average_precision,
            m.recall_at_100_precision,
            m.recall_at_1,
            best,
        );
    }
}

/// `+` when the operating point meets the target, else `p` (precision) or `r` (recall).
fn flag(precision: f64, recall: f64, best: f64) -> char {
    if precision >= 0.85 && recall >= 0.7 * best {
        '+'
    } else if precision < 0.85 {
        'p'
    } else {
        'r'
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(sets) = args.first() else {
        bail!("usage: loop_rules SETS [k=K] [method=l1|nn] [lambda=L]");
    };
    let mut base = LoopSettings::default();
    let mut methods = vec![Method::L1, Method::Nn];
    for pair in &args[1..] {
        let (key, value) = pair.split_once('=').context("key=value")?;
        match key {
            "k" => base.sequence = value.parse()?,
            "lambda" => base.lambda = value.parse()?,
            "method" => {
                methods = vec![match value {
                    "l1" => Method::L1,
                    "nn" => Method::Nn,
                    _ => bail!("method l1|nn"),
                }]
            }
            _ => bail!("unknown key {key}"),
        }
    }
    let k = base.sequence;
    for set in sets.split(',') {
        let (data, truth_for) = load(set)?;
        let truth = truth_for(base.window)?;
        for &method in &methods {
            let settings = LoopSettings {
                method,
                ..base.clone()
            };
            let mut detector = LoopDetector::new(settings, data.dimension)?;
            let mut frames = Vec::with_capacity(data.len());
            let mut recent: std::collections::VecDeque<Vec<f64>> = Default::default();
            for d in &data.descriptors {
                let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                let unit: Vec<f64> = d.iter().map(|x| x / norm).collect();
                let (front, back) = recent.as_slices();
                let reference =
                    recent_evidence(&[front, back].concat(), &unit, method, base.lambda)?;
                recent.push_back(unit);
                if recent.len() > base.window {
                    recent.pop_front();
                }
                let record = detector.process(d)?;
                let evidence = detector.evidence().to_vec();
                let explained = 1.0 - record.innovation_share;
                let positive = match method {
                    Method::L1 => detector
                        .coefficients()
                        .iter()
                        .map(|x| x.max(0.0) * explained)
                        .collect(),
                    Method::Nn => evidence.clone(),
                };
                frames.push(Frame {
                    record,
                    evidence,
                    positive,
                    reference,
                });
            }
            report(set, method, &frames, &truth, k);
        }
    }
    Ok(())
}
