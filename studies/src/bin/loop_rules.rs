//! The study behind the loop-closure decision rule: runs the detector once per set and method,
//! keeps every frame's evidence, and scores each frame by several label-free rules computed
//! from that evidence. For each rule it prints the threshold-free metrics and, over a grid of
//! τ, where the operating point meets the target (precision ≥ 0.85 and recall ≥ 0.7 ×
//! the best recall reachable at precision ≥ 0.9), so that one τ can be read off that works on
//! every set.
//!
//! `cargo run --release -p l1place-studies --bin loop_rules -- SETS [k=K] [method=l1|nn] [lambda=L]`, SETS as
//! in `loop_defaults` (`corridor:gist,synthetic:2:thumb:8x6,...`).
//!
//! Rules, with `S(j)` the sequence score of column j (evidence of the last K frames summed along
//! the unit-slope diagonals, forwards or backwards, one frame of slack) and j* its best column:
//! * `seq`: `S(j*)` (the score of the first round);
//! * `ratioR`: `1 − S₂/S(j*)`, S₂ the best score more than R columns away from j*;
//! * `cons`: `S(j*)/U`, U the mean over the K frames of each frame's own best evidence;
//! * `pos`: `seq` on the positive coefficients only;
//! * `pos-ratioR`: `ratioR` on the positive coefficients only;
//! * `place`: the slack sums over ±1 instead of taking the maximum (place-level evidence);
//! * `place-loweR`: Lowe's ratio on place-level evidence, `P*/(P* + P₂)`, P₂ the best place more
//!   than R columns from the hypothesis.
//!
//! `CALIB=1`: self-calibrated decisions that keep the raw ranking (see `calib_study`).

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

/// Sequence scores of frame i over its columns, from evidence vectors `ev` (one per frame).
fn seq_on(ev: &[Vec<f64>], i: usize, k: usize, slack: Slack) -> Vec<f64> {
    let current = &ev[i];
    let mut best = vec![0.0f64; current.len()];
    for slope in [1i64, -1] {
        for (j, out) in best.iter_mut().enumerate() {
            if current[j] <= 0.0 {
                continue;
            }
            let mut total = 0.0;
            for back in 0..k.min(i + 1) {
                let v = &ev[i - back];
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

/// Discount variants: evidence `|x̂|·explained^p`, or `|x̂|·explained / median(explained so far)`.
fn discount_study(set: &str, frames: &[Frame], truth: &GroundTruth, k: usize) {
    let grid: Vec<f64> = (4..=19).map(|t| f64::from(t) * 0.05).collect();
    let explained: Vec<f64> = frames
        .iter()
        .map(|f| 1.0 - f.record.innovation_share)
        .collect();
    let raw: Vec<Vec<f64>> = frames
        .iter()
        .zip(&explained)
        .map(|(f, &e)| {
            f.evidence
                .iter()
                .map(|v| if e > 0.0 { v / e } else { 0.0 })
                .collect()
        })
        .collect();
    let mut running = Vec::new();
    let median_so_far: Vec<f64> = explained
        .iter()
        .zip(frames)
        .map(|(&e, f)| {
            if f.record.dictionary_size > 0 {
                running.push(e);
            }
            if running.is_empty() {
                return 1.0;
            }
            let memory: usize = std::env::var("MEMORY")
                .ok()
                .and_then(|m| m.parse().ok())
                .unwrap_or(100_000);
            let mut v = running[running.len().saturating_sub(memory)..].to_vec();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2].max(1e-3)
        })
        .collect();
    let global = *median_so_far.last().unwrap_or(&1.0);
    if std::env::var_os("TRACE").is_some() {
        let line: Vec<String> = explained
            .iter()
            .zip(&median_so_far)
            .step_by(20)
            .map(|(e, m)| format!("{e:.2}/{m:.2}"))
            .collect();
        println!("{set} explained/median every 20: {}", line.join(" "));
    }
    for (label, slack) in [("max", Slack::Max), ("sum", Slack::Sum)] {
        for variant in ["p1", "rmed", "rmed-p0.5", "global"] {
            let ev: Vec<Vec<f64>> = raw
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let e = explained[i];
                    let f = match variant {
                        "p0" => 1.0,
                        "p0.5" => e.sqrt(),
                        "p1" => e,
                        "rmed" => e / median_so_far[i],
                        "global" => e / global,
                        _ => (e / median_so_far[i]).sqrt(),
                    };
                    r.iter().map(|x| x * f).collect()
                })
                .collect();
            let scale = match slack {
                Slack::Max => 1.0,
                Slack::Sum => 1.0 / 3.0,
            };
            let records: Vec<LoopRecord> = (0..frames.len())
                .map(|i| {
                    let mut r = frames[i].record.clone();
                    let sc = seq_on(&ev, i, k, slack);
                    match argmax(&sc) {
                        Some((j, v)) => {
                            r.hypothesis = Some(j);
                            r.score = v * scale;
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
            let flags: String = grid
                .iter()
                .map(|&t| {
                    let at = evaluate_with(&records, truth, t, |r| r.score).metrics;
                    flag(at.precision, at.recall, best)
                })
                .collect();
            let m = &e.metrics;
            println!(
                "{set:<22} l1  disc-{label}-{variant:<10} AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} τ 0.20..0.95 {flags}",
                m.average_precision, m.recall_at_100_precision, m.recall_at_1, best,
            );
        }
    }
}

/// Decisions only: frame i is accepted when its raw score is at least `t` times the median raw
/// score of the earlier frames that were not accepted (after `warm` of them; none before).
/// Prints where the operating point meets the target against the raw score's best recall.
fn decision_study(set: &str, frames: &[Frame], truth: &GroundTruth, k: usize) {
    let grid: Vec<f64> = (0..16).map(|t| 1.0 + f64::from(t) * 0.2).collect();
    for name in ["seq", "place"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        let raw = records_of(
            frames,
            &base,
            &base
                .iter()
                .map(|b| b.map_or(0.0, |x| x.1))
                .collect::<Vec<_>>(),
        );
        let e = evaluate_with(&raw, truth, 0.5, |r| r.score);
        let best = best_recall(&e.pr, 0.9);
        for warm in [10usize, 20, 30] {
            let mut flags = String::new();
            let mut points = Vec::new();
            for &t in &grid {
                let mut null: Vec<f64> = Vec::new();
                let (mut tp, mut acc) = (0usize, 0usize);
                for (i, b) in base.iter().enumerate() {
                    let Some((j, s)) = *b else { continue };
                    let accepted = null.len() >= warm && {
                        let mut v = null.clone();
                        v.sort_by(f64::total_cmp);
                        s >= t * v[v.len() / 2]
                    };
                    if accepted {
                        acc += 1;
                        if i < truth.frames && truth.is_match(i, j) {
                            tp += 1;
                        }
                    } else {
                        null.push(s);
                    }
                }
                let p = if acc > 0 { tp as f64 / acc as f64 } else { 1.0 };
                let r = tp as f64 / truth.frames_with_match().max(1) as f64;
                flags.push(flag(p, r, best));
                points.push(format!("{p:.2}/{r:.2}"));
            }
            println!(
                "{set:<22} l1  dec-{name}-w{warm:<3} AP {:.3} R@100P {:.3} bestR@P.9 {:.3} t 1..4 {flags} {}",
                e.metrics.average_precision,
                e.metrics.recall_at_100_precision,
                best,
                points[3..10].join(" ")
            );
        }
    }
}

/// Running median of the last `memory` values pushed.
struct Median {
    values: std::collections::VecDeque<f64>,
    memory: usize,
}

impl Median {
    fn new(memory: usize) -> Self {
        Median {
            values: Default::default(),
            memory,
        }
    }
    fn push(&mut self, v: f64) {
        self.values.push_back(v);
        if self.values.len() > self.memory {
            self.values.pop_front();
        }
    }
    fn get(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.values.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    }
    fn len(&self) -> usize {
        self.values.len()
    }
}

/// Self-calibrated decisions that keep the ranking (and so AP) of the raw score: frame i is
/// accepted when `S ≥ t·θ_i`, θ_i a label-free scale from the run so far. Prints, per scale and
/// over a grid of t, where the operating point meets the target (`+`), against the raw score's
/// best recall at precision ≥ 0.9. Scales: `expl-M`, the median explained share `1 − share`
/// of the last M frames with a map; `kexpl`, the mean explained share of the K frames the
/// score sums; `rej-M`, the median score of the last M frames not accepted; `all-M`, the median
/// score of the last M frames. No frame is accepted before `WARM` frames had a map.
fn calib_study(set: &str, frames: &[Frame], truth: &GroundTruth, k: usize) {
    let warm: usize = std::env::var("WARM")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(10);
    let taus: Vec<f64> = (4..=19).map(|t| f64::from(t) * 0.05).collect();
    let ts: Vec<f64> = (0..16).map(|t| 1.0 + f64::from(t) * 0.2).collect();
    let positives = truth.frames_with_match().max(1);
    let explained: Vec<f64> = frames
        .iter()
        .map(|f| 1.0 - f.record.innovation_share)
        .collect();
    for name in ["seq", "place"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        let raw = records_of(
            frames,
            &base,
            &base
                .iter()
                .map(|b| b.map_or(0.0, |x| x.1))
                .collect::<Vec<_>>(),
        );
        let e = evaluate_with(&raw, truth, 0.5, |r| r.score);
        let best = best_recall(&e.pr, 0.9);
        let scales: Vec<(String, bool)> = [
            ("abs", false),
            ("expl-all", false),
            ("expl-50", false),
            ("expl-200", false),
            ("kexpl", false),
            ("cur", false),
            ("cons", false),
            ("ksum", false),
            ("kl2", false),
            ("kexpl75", false),
            ("kexpl50", false),
            ("kexpl25", false),
            ("rej-25", true),
            ("rej-50", true),
            ("rej-100", true),
            ("all-50", true),
            ("all-200", true),
        ]
        .iter()
        .map(|(s, r)| (s.to_string(), *r))
        .collect();
        {
            // S/ē as a score in its own right: its AP and its own best recall.
            let score: Vec<f64> = (0..frames.len())
                .map(|i| {
                    let n = k.min(i + 1);
                    let mean = (0..n).map(|d| explained[i - d]).sum::<f64>() / n as f64;
                    base[i].map_or(0.0, |x| if mean > 0.0 { x.1 / mean } else { 0.0 })
                })
                .collect();
            let recs = records_of(frames, &base, &score);
            let e2 = evaluate_with(&recs, truth, 0.5, |r| r.score);
            let best2 = best_recall(&e2.pr, 0.9);
            let flags: String = taus
                .iter()
                .map(|&t| {
                    let at = evaluate_with(&recs, truth, t, |r| r.score).metrics;
                    flag(at.precision, at.recall, best2)
                })
                .collect();
            println!(
                "{set:<22} {name:<5} S/ē-score AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} grid τ .2..0.95 {flags}",
                e2.metrics.average_precision,
                e2.metrics.recall_at_100_precision,
                e2.metrics.recall_at_1,
                best2
            );
        }
        for (scale, ratio_grid) in &scales {
            let grid = if *ratio_grid { &ts } else { &taus };
            let mut flags = String::new();
            let mut points = Vec::new();
            for &t in grid {
                let memory: usize = scale
                    .rsplit('-')
                    .next()
                    .and_then(|m| m.parse().ok())
                    .unwrap_or(usize::MAX);
                let mut med = Median::new(memory);
                let mut seen = 0usize;
                let (mut tp, mut acc) = (0usize, 0usize);
                for (i, b) in base.iter().enumerate() {
                    if frames[i].record.dictionary_size == 0 {
                        continue;
                    }
                    seen += 1;
                    let s = b.map_or(0.0, |x| x.1);
                    if scale.starts_with("expl") {
                        med.push(explained[i]);
                    }
                    let theta = match scale.as_str() {
                        "abs" => Some(1.0),
                        "cur" => Some(explained[i]),
                        "ksum" | "kl2" => {
                            let n = k.min(i + 1);
                            let u = (0..n)
                                .map(|d| {
                                    let ev = &frames[i - d].evidence;
                                    if scale == "ksum" {
                                        ev.iter().sum::<f64>()
                                    } else {
                                        ev.iter().map(|v| v * v).sum::<f64>().sqrt()
                                    }
                                })
                                .sum::<f64>();
                            Some(u / n as f64)
                        }
                        "cons" => {
                            let n = k.min(i + 1);
                            let u = (0..n)
                                .map(|d| frames[i - d].evidence.iter().copied().fold(0.0, f64::max))
                                .sum::<f64>();
                            Some(u / n as f64)
                        }
                        _ if scale.starts_with("kexpl") => {
                            let n = k.min(i + 1);
                            let mean = (0..n).map(|d| explained[i - d]).sum::<f64>() / n as f64;
                            let p = scale[5..].parse::<f64>().map_or(1.0, |p| p / 100.0);
                            Some(mean.powf(p))
                        }
                        _ if med.len() >= warm.min(memory) => med.get(),
                        _ => None,
                    };
                    let accepted =
                        seen > warm && b.is_some() && theta.is_some_and(|th| s >= t * th);
                    if accepted {
                        acc += 1;
                        let (j, _) = b.unwrap_or((0, 0.0));
                        if i < truth.frames && truth.is_match(i, j) {
                            tp += 1;
                        }
                    }
                    if scale.starts_with("all") || (scale.starts_with("rej") && !accepted) {
                        med.push(s);
                    }
                }
                let p = if acc > 0 { tp as f64 / acc as f64 } else { 1.0 };
                let r = tp as f64 / positives as f64;
                flags.push(flag(p, r, best));
                points.push(format!("{p:.2}/{r:.2}"));
            }
            println!(
                "{set:<22} {name:<5} {scale:<9} AP {:.3} bestR@P.9 {:.3} grid {} {flags} {}",
                e.metrics.average_precision,
                best,
                if *ratio_grid {
                    "t 1..4   "
                } else {
                    "τ .2..0.95"
                },
                points.join(" ")
            );
        }
    }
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
    "place-lowe2",
    "place-lowe5",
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
        _ if name.contains("lowe") => {
            let r: usize = name.rsplit("lowe").next().unwrap_or("5").parse().ok()?;
            let second = s
                .iter()
                .enumerate()
                .filter(|(c, _)| c.abs_diff(j) > r)
                .map(|(_, v)| *v)
                .fold(0.0, f64::max);
            top / (top + second)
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

/// Each frame's base score over the mean (or median) base score of the earlier frames (all, or
/// only those whose own relative score stayed below `rejected_at`).
fn relative(
    base: &[Option<(usize, f64)>],
    rejected_at: Option<f64>,
    robust: bool,
    warm: usize,
) -> Vec<f64> {
    let memory: usize = std::env::var("MEMORY")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(100_000);
    let mut null: Vec<f64> = Vec::new();
    let mut out = Vec::with_capacity(base.len());
    for b in base {
        let Some((_, s)) = *b else {
            out.push(0.0);
            continue;
        };
        let centre = if null.len() >= warm {
            if robust {
                let mut v = null.clone();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            } else {
                null.iter().sum::<f64>() / null.len() as f64
            }
        } else {
            f64::INFINITY
        };
        let r = if centre > 0.0 { s / centre } else { 0.0 };
        if rejected_at.is_none_or(|t| r < t) {
            null.push(s);
            if null.len() > memory {
                null.remove(0);
            }
        }
        out.push(r);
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
    {
        let q = |mut v: Vec<f64>, p: f64| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * p).round() as usize]
        };
        let mut tp = Vec::new();
        let mut neg = Vec::new();
        let mut expl = Vec::new();
        let mut r1 = Vec::new();
        let mut r3 = Vec::new();
        let mut cprev = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let Some((j, s)) = rule(frames, i, k, "seq") else {
                continue;
            };
            expl.push(1.0 - f.record.innovation_share);
            r1.push(f.reference.0);
            r3.push(f.reference.1);
            cprev.push(f.record.scores.cosine);
            if truth.is_match(i, j) {
                tp.push(s);
            } else if truth.matches(i).is_empty() {
                neg.push(s);
            }
        }
        println!(
            "{set:<22} {method:?} S* TP q10/50/90 {:.3}/{:.3}/{:.3} | non-revisit q50/90/100 {:.3}/{:.3}/{:.3} | explained q50 {:.3} | ref1 q50 {:.3} ref3 q50 {:.3}",
            q(tp.clone(), 0.1), q(tp.clone(), 0.5), q(tp.clone(), 0.9),
            q(neg.clone(), 0.5), q(neg.clone(), 0.9), q(neg.clone(), 1.0),
            q(expl, 0.5), q(r1, 0.5), q(r3, 0.5)
        );
    }
    let grid: Vec<f64> = (1..=16).map(|t| f64::from(t) * 0.1).collect();
    for name in ["seq", "place", "pos"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        for (label, summed, memory) in [
            ("eta1", false, k),
            ("eta3", true, k),
            ("eta1m25", false, 25),
            ("eta3m25", true, 25),
            ("eta1m100", false, 100),
            ("eta3m100", true, 100),
            ("eta3m1k", true, 1000),
        ] {
            let score: Vec<f64> = (0..frames.len())
                .map(|i| {
                    let n = memory.min(i + 1);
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
    let grid_rel: Vec<f64> = (0..16).map(|t| 1.0 + f64::from(t) * 0.2).collect();
    for name in ["seq", "place"] {
        let base: Vec<Option<(usize, f64)>> = (0..frames.len())
            .map(|i| rule(frames, i, k, name))
            .collect();
        for (label, robust, warm) in [
            ("rel", false, 5),
            ("relmed", true, 5),
            ("rel20", false, 20),
            ("relmed20", true, 20),
            ("relmed30", true, 30),
        ] {
            let all = records_of(frames, &base, &relative(&base, None, robust, warm));
            let e = evaluate_with(&all, truth, 0.5, |r| r.score);
            let best = best_recall(&e.pr, 0.9);
            let mut flags = String::new();
            let mut flags_rej = String::new();
            let mut ap_rej = Vec::new();
            for &t in &grid_rel {
                let at = evaluate_with(&all, truth, t, |r| r.score).metrics;
                flags.push(flag(at.precision, at.recall, best));
                let rej = records_of(frames, &base, &relative(&base, Some(t), robust, warm));
                let e = evaluate_with(&rej, truth, t, |r| r.score);
                let at = e.metrics;
                flags_rej.push(flag(at.precision, at.recall, best_recall(&e.pr, 0.9)));
                ap_rej.push(at.average_precision);
            }
            let m = &e.metrics;
            println!(
                "{set:<22} {:<3} {name}-{label:<8} AP {:.3} R@100P {:.3} R@1 {:.3} bestR@P.9 {:.3} τ 1..4 all {flags} rej {flags_rej} AP(rej) {:.3}..{:.3}",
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
            if method == Method::L1 && std::env::var_os("CALIB").is_some() {
                calib_study(set, &frames, &truth, k);
                continue;
            }
            if method == Method::L1 && std::env::var_os("DECISION").is_some() {
                decision_study(set, &frames, &truth, k);
                continue;
            }
            if method == Method::L1 && std::env::var_os("DISCOUNT").is_some() {
                discount_study(set, &frames, &truth, k);
                continue;
            }
            report(set, method, &frames, &truth, k);
        }
    }
    Ok(())
}
