//! The study behind the seventh round of `loops` scoring: runs the detector once per set at its
//! defaults, keeps every frame's evidence, explained share, cosines and exclusion, and rescores
//! the run offline under ranking and decision rules that leave the solves unchanged. For each
//! rule it prints the threshold-free metrics (AP, R@100P, R@1), the best recall at precision
//! ≥ 0.9 and, over a τ grid, where the operating point meets the issue's target (precision
//! ≥ 0.85 and recall ≥ 0.7 × that best recall): `+` met, `p` precision short, `r` recall short.
//!
//! `cargo run --release -p l1place-studies --bin loop_rank -- SETS RULE...`, SETS as in `loop_defaults`, each
//! RULE a `/`-separated list of `key=value`:
//! * `rank` (max|mean|l2|sum, default max) with `r` (radius, default 1): how the evidence of
//!   the columns within ±r of each point of the sequence line is aggregated for the ranking
//!   (`max`: the detector's `max` slack; `mean`: its `place` slack; `l2`: the ℓ2 norm, which
//!   lies between the max and the sum and equals `|x̂_j|·ē` when the neighbours are empty);
//! * `decide` (same|max|max1|maxany|margin, default same): the quantity tested against τ·ē
//!   (`same`: the ranking score; `max`: the `max`-slack score of the hypothesis's line over the
//!   winning length, as `place-rank`; `max1`: the same over the first length; `maxany`: the
//!   test passes over any length, each with its own ē; `margin`: `1 − (S₂ − μ)/(S − μ) ≥ τ` on
//!   the ranking score, S₂ the best score more than `m` columns from the hypothesis, default 10);
//! * `k` (K, or `K1+K2+…`: each column takes the best of its normalised scores over several
//!   lengths);
//! * `pick` (centre|evidence|line, default centre): which frame within ±1 of the best column
//!   is reported as the hypothesis (the best column itself; the one the present frame gives
//!   most evidence to; the one with the best `max` line), the score and decision unchanged;
//! * `tau` (one τ whose operating point is printed in full, default 0.6).
//!
//! `rank=mean/decide=maxany/k=5+10` is the detector's default (`--slack place-rank
//! --long-sequence 10`) and reproduces `l1place loops`; `rank=max/k=5` reproduces the sixth
//! round's (`--slack max --long-sequence 0`). The quartiles of the frames kept out by the
//! adaptive exclusion are printed per set.

use anyhow::{bail, Context, Result};
use l1place::datasets::GroundTruth;
use l1place::tasks::loop_closure::{evaluate_with, LoopDetector, LoopRecord, LoopSettings};

#[path = "loop_sets/mod.rs"]
mod loop_sets;
use loop_sets::{best_recall, line_scores, load};

/// What the default detector left behind for one set.
struct Run {
    records: Vec<LoopRecord>,
    evidence: Vec<Vec<f64>>,
    cosines: Vec<Vec<f64>>,
    explained: Vec<f64>,
    /// Frames kept out of the candidates after each frame (W or more).
    excluded: Vec<usize>,
}

/// How the columns around a point of the line are aggregated.
#[derive(Clone, Copy, PartialEq)]
enum Agg {
    Max,
    Mean,
    L2,
    Sum,
}

/// What the decision tests.
#[derive(Clone, Copy, PartialEq)]
enum Decide {
    Same,
    Max,
    MaxFirst,
    MaxAny,
    Margin(usize),
}

/// One rescoring rule.
struct Rule {
    label: String,
    agg: Agg,
    radius: usize,
    decide: Decide,
    ks: Vec<usize>,
    tau: f64,
    pick: Pick,
}

/// Which frame of the best place is the hypothesis (the score and the decision stay the best
/// column's).
#[derive(Clone, Copy, PartialEq)]
enum Pick {
    /// The best column of the ranking itself.
    Centre,
    /// The column within ±1 of it with the most evidence from the present frame.
    Evidence,
    /// The column within ±1 of it with the best `max`-slack line (of the winning length).
    Line,
}

fn parse_rule(text: &str) -> Result<Rule> {
    let mut rule = Rule {
        label: text.to_string(),
        agg: Agg::Max,
        radius: 1,
        decide: Decide::Same,
        ks: vec![5],
        tau: 0.6,
        pick: Pick::Centre,
    };
    let mut margin = 10;
    let mut decide = "same".to_string();
    for pair in text.split('/') {
        let (key, value) = pair.split_once('=').context("key=value")?;
        match key {
            "rank" => {
                rule.agg = match value {
                    "max" => Agg::Max,
                    "mean" => Agg::Mean,
                    "l2" => Agg::L2,
                    "sum" => Agg::Sum,
                    _ => bail!("rank {value}"),
                }
            }
            "r" => rule.radius = value.parse()?,
            "decide" => decide = value.to_string(),
            "m" => margin = value.parse()?,
            "k" => rule.ks = value.split('+').map(str::parse).collect::<Result<_, _>>()?,
            "tau" => rule.tau = value.parse()?,
            "pick" => {
                rule.pick = match value {
                    "centre" => Pick::Centre,
                    "evidence" => Pick::Evidence,
                    "line" => Pick::Line,
                    _ => bail!("pick {value}"),
                }
            }
            _ => bail!("unknown key {key}"),
        }
    }
    rule.decide = match decide.as_str() {
        "same" => Decide::Same,
        "max" => Decide::Max,
        "max1" => Decide::MaxFirst,
        "maxany" => Decide::MaxAny,
        "margin" => Decide::Margin(margin),
        _ => bail!("decide {decide}"),
    };
    Ok(rule)
}

/// Runs the default detector over `set`, keeping what the rules read.
fn run(set: &str) -> Result<(Run, GroundTruth)> {
    let (frames, truth_for) = load(set)?;
    let settings = LoopSettings::default();
    let truth = truth_for(settings.window)?;
    let mut detector = LoopDetector::new(settings, frames.dimension)?;
    let mut run = Run {
        records: Vec::new(),
        evidence: Vec::new(),
        cosines: Vec::new(),
        explained: Vec::new(),
        excluded: Vec::new(),
    };
    for d in &frames.descriptors {
        let record = detector.process(d)?;
        run.explained.push(1.0 - record.innovation_share);
        run.records.push(record);
        run.evidence.push(detector.evidence().to_vec());
        run.cosines.push(detector.cosines().to_vec());
        run.excluded.push(detector.excluded());
    }
    Ok((run, truth))
}

/// `row` aggregated over ±`radius` columns.
fn dilate(row: &[f64], agg: Agg, radius: usize) -> Vec<f64> {
    (0..row.len())
        .map(|c| {
            let near = &row[c.saturating_sub(radius)..=(c + radius).min(row.len() - 1)];
            match agg {
                Agg::Max => near.iter().copied().fold(0.0, f64::max),
                Agg::Mean => near.iter().sum::<f64>() / (2 * radius + 1) as f64,
                Agg::Sum => near.iter().sum::<f64>(),
                Agg::L2 => near.iter().map(|v| v * v).sum::<f64>().sqrt(),
            }
        })
        .collect()
}

/// The rescored run: per frame its record (hypothesis, score) and the ratio the decision
/// compares with τ.
fn rescore(run: &Run, rule: &Rule) -> (Vec<LoopRecord>, Vec<f64>) {
    let ranked: Vec<Vec<f64>> = run
        .evidence
        .iter()
        .map(|r| dilate(r, rule.agg, rule.radius))
        .collect();
    let maxed: Vec<Vec<f64>> = if rule.pick == Pick::Line
        || matches!(rule.decide, Decide::Max | Decide::MaxFirst | Decide::MaxAny)
    {
        run.evidence
            .iter()
            .map(|r| dilate(r, Agg::Max, 1))
            .collect()
    } else {
        Vec::new()
    };
    let mut records = Vec::with_capacity(run.records.len());
    let mut ratios = Vec::with_capacity(run.records.len());
    for (i, base) in run.records.iter().enumerate() {
        let mut record = base.clone();
        let current = &run.evidence[i];
        let columns = current.len();
        if columns == 0 {
            records.push(record);
            ratios.push(0.0);
            continue;
        }
        // Per column: the best normalised score over the lengths, and the length that gave it.
        let mut score = vec![0.0f64; columns];
        let mut length = vec![rule.ks[0]; columns];
        for &k in &rule.ks {
            for (j, s) in line_scores(&ranked, i, k, columns).into_iter().enumerate() {
                if s > score[j] {
                    score[j] = s;
                    length[j] = k;
                }
            }
        }
        let masked = |j: usize| if current[j] > 0.0 { score[j] } else { 0.0 };
        let cos = &run.cosines[i];
        let best = (0..columns)
            .max_by(|&p, &q| {
                (masked(p), cos[p])
                    .partial_cmp(&(masked(q), cos[q]))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(0);
        let s = masked(best);
        let mean_explained = |k: usize| {
            let n = k.min(i + 1);
            (0..n).map(|d| run.explained[i - d]).sum::<f64>() / n as f64
        };
        let over = |value: f64, k: usize| {
            let e = mean_explained(k);
            if e > 0.0 {
                value / e
            } else {
                0.0
            }
        };
        let line_max = |k: usize| line_scores(&maxed, i, k, columns)[best];
        let k = length[best];
        let ratio = match rule.decide {
            Decide::Same => over(s, k),
            Decide::Max => over(line_max(k), k),
            Decide::MaxFirst => over(line_max(rule.ks[0]), rule.ks[0]),
            Decide::MaxAny => (rule.ks.iter())
                .map(|&k| over(line_max(k), k))
                .fold(0.0, f64::max),
            Decide::Margin(m) => {
                let outside = (0..columns)
                    .filter(|j| j.abs_diff(best) > m)
                    .map(|j| score[j])
                    .fold(0.0, f64::max);
                let mu = score.iter().sum::<f64>() / columns as f64;
                if s > mu && s > outside {
                    1.0 - (outside - mu) / (s - mu)
                } else {
                    0.0
                }
            }
        };
        let near = best.saturating_sub(1)..=(best + 1).min(columns - 1);
        let key_of = |j: usize| match rule.pick {
            Pick::Centre => (0.0, 0.0),
            Pick::Evidence => (current[j], cos[j]),
            Pick::Line => (line_scores(&maxed, i, k, columns)[j], cos[j]),
        };
        let reported = if rule.pick == Pick::Centre {
            best
        } else {
            near.max_by(|&p, &q| {
                key_of(p)
                    .partial_cmp(&key_of(q))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(best)
        };
        record.hypothesis = Some(reported);
        record.score = s;
        records.push(record);
        ratios.push(if s > 0.0 { ratio } else { 0.0 });
    }
    (records, ratios)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(sets) = args.first() else {
        bail!("usage: loop_rank SETS RULE...");
    };
    let rules: Vec<Rule> = args[1..]
        .iter()
        .map(|r| parse_rule(r))
        .collect::<Result<_>>()?;
    let taus: Vec<f64> = (2..=16).map(|t| f64::from(t) * 0.05).collect();
    println!(
        "τ grid {:.2} … {:.2} step 0.05",
        taus[0],
        taus[taus.len() - 1]
    );
    for set in sets.split(',') {
        let (run, truth) = run(set)?;
        let positives = truth.frames_with_match().max(1);
        let mut excluded = run.excluded.clone();
        excluded.sort_unstable();
        let q = |f: f64| excluded[((excluded.len() - 1) as f64 * f) as usize];
        println!(
            "{set}: frames kept out, quartiles {} / {} / {}, max {}",
            q(0.25),
            q(0.5),
            q(0.75),
            q(1.0)
        );
        for rule in &rules {
            let (records, ratios) = rescore(&run, rule);
            let e = evaluate_with(&records, &truth, rule.tau, |r| r.score);
            let best = best_recall(&e.pr, 0.9);
            let point = |tau: f64| {
                let (mut accepted, mut tp) = (0usize, 0usize);
                for (r, &ratio) in records.iter().zip(&ratios) {
                    if r.frame < truth.frames && ratio >= tau {
                        accepted += 1;
                        let h = r.hypothesis.unwrap_or(usize::MAX);
                        tp += usize::from(truth.is_match(r.frame, h));
                    }
                }
                let p = if accepted == 0 {
                    1.0
                } else {
                    tp as f64 / accepted as f64
                };
                (accepted, p, tp as f64 / positives as f64)
            };
            let flags: String = taus
                .iter()
                .map(|&t| {
                    let (_, p, r) = point(t);
                    match (p >= 0.85, r >= 0.7 * best) {
                        (true, true) => '+',
                        (false, _) => 'p',
                        (true, false) => 'r',
                    }
                })
                .collect();
            let (accepted, p, r) = point(rule.tau);
            let m = &e.metrics;
            println!(
                "{set:<22} {:<34} AP {:.3} R@100P {:.3} R@1 {:.3} bestR {:.3} need {:.3} | τ {:.2}: acc {accepted:>4} P {p:.3} R {r:.3} | {flags}",
                rule.label,
                m.average_precision,
                m.recall_at_100_precision,
                m.recall_at_1,
                best,
                0.7 * best,
                rule.tau,
            );
        }
    }
    Ok(())
}
