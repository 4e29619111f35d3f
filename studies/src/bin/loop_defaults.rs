//! The study behind the loop-closure defaults: runs the detector over a grid of settings on
//! named sets and prints, for each, the threshold-free metrics and the operating point at τ
//! beside the best recall reachable at precision ≥ 0.9 (the target is precision ≥ 0.85
//! and recall ≥ 0.7 × that best recall).
//!
//! `cargo run --release -p l1place-studies --bin loop_defaults -- SETS [key=v1,v2 ...]`, where SETS is a
//! comma-separated list of `corridor:DESCRIPTOR` (rtabmap-corridor), `synthetic:DENSITY:DESCRIPTOR`
//! or `nordland:STEP:DESCRIPTOR` (summer then winter, every STEP-th frame, `aligned:2` ground
//! truth), and the keys are `method` (l1|nn), `lambda`, `rule` (relative|absolute), `score`
//! (coefficient|explained|sequence), `k`, `long` (the longer length L; 0: off), `slope`, `exclusion` (fixed|adaptive),
//! `connect`, `tau`, `window`, `slack` (max|place|place-rank), `decision` (explained|score|margin), `radius` (the margin's), `hypotheses` (supported|all), `center` (false|true: against the map's running mean). Datasets are read from `$L1PLACE_DATASETS` or
//! `../shared/datasets`.

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use l1place::tasks::loop_closure::{
    evaluate, Decision, Exclusion, Hypotheses, LambdaRule, LoopDetector, LoopSettings, Method,
    Score, Slack,
};
use std::time::Instant;

#[path = "loop_sets/mod.rs"]
mod loop_sets;
use loop_sets::{best_recall, load};

fn parse_enum<T: ValueEnum>(s: &str) -> Result<T> {
    T::from_str(s, true).map_err(|e| anyhow::anyhow!("{s}: {e}"))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(sets) = args.first() else {
        bail!("usage: loop_defaults SETS [key=v1,v2 ...]");
    };
    // Every combination of the given values.
    let mut grid: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for pair in &args[1..] {
        let (key, values) = pair.split_once('=').context("key=v1,v2")?;
        grid = grid
            .into_iter()
            .flat_map(|g| {
                values.split(',').map(move |v| {
                    let mut g = g.clone();
                    g.push((key.to_string(), v.to_string()));
                    g
                })
            })
            .collect();
    }
    for set in sets.split(',') {
        let (frames, truth_for) = load(set)?;
        for combo in &grid {
            let mut s = LoopSettings::default();
            for (key, value) in combo {
                match key.as_str() {
                    "method" => s.method = parse_enum::<Method>(value)?,
                    "lambda" => s.lambda = value.parse()?,
                    "rule" => s.lambda_rule = parse_enum::<LambdaRule>(value)?,
                    "score" => s.score = parse_enum::<Score>(value)?,
                    "k" => s.sequence = value.parse()?,
                    "long" => s.long_sequence = value.parse()?,
                    "slope" => s.max_slope = value.parse()?,
                    "exclusion" => s.exclusion = parse_enum::<Exclusion>(value)?,
                    "connect" => s.connect = value.parse()?,
                    "tau" => s.tau = value.parse()?,
                    "window" => s.window = value.parse()?,
                    "slack" => s.slack = parse_enum::<Slack>(value)?,
                    "decision" => s.decision = parse_enum::<Decision>(value)?,
                    "radius" => s.margin_radius = value.parse()?,
                    "hypotheses" => s.hypotheses = parse_enum::<Hypotheses>(value)?,
                    "center" => s.center = value.parse()?,
                    _ => bail!("unknown key {key}"),
                }
            }
            let truth = truth_for(s.window)?;
            let started = Instant::now();
            let mut detector = LoopDetector::new(s.clone(), frames.dimension)?;
            let mut records = Vec::with_capacity(frames.len());
            let mut excluded = 0;
            for d in &frames.descriptors {
                records.push(detector.process(d)?);
                excluded = excluded.max(detector.excluded());
            }
            let ms = started.elapsed().as_secs_f64() * 1e3 / frames.len() as f64;
            let e = evaluate(&records, &truth, s.tau);
            let m = &e.metrics;
            let best = best_recall(&e.pr, 0.9);
            let ok = m.precision >= 0.85 && m.recall >= 0.7 * best;
            let label: Vec<String> = combo.iter().map(|(k, v)| format!("{k}={v}")).collect();
            println!(
                "{set:<24} {:<60} AP {:.3} R@100P {:.3} R@1 {:.3} | τ: acc {:>4} P {:.3} R {:.3} | bestR@P.9 {:.3} {} | excl≤{excluded} {ms:.1} ms/f",
                label.join(" "),
                m.average_precision,
                m.recall_at_100_precision,
                m.recall_at_1,
                m.detections,
                m.precision,
                m.recall,
                best,
                if ok { "OK" } else { "--" },
            );
        }
    }
    Ok(())
}
