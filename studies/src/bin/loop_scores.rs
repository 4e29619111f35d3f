//! Compares the loop-closure confidence measures on a real sequence, for both methods and a
//! range of λ (the measurement behind the defaults):
//! `cargo run --release -p l1place-studies --bin loop_scores -- DIR GT [descriptor] [λ...]`.

use l1place::datasets::{load_frames, parse_sources, GroundTruthSpec, SyntheticConfig};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{
    evaluate_with, LambdaRule, LoopDetector, LoopSettings, Method, Score,
};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 2,
        "usage: loop_scores DIR GT [descriptor] [lambda...]"
    );
    let spec: DescriptorSpec = args.get(2).map_or("hog:64x48", |s| s.as_str()).parse()?;
    let lambdas: Vec<f64> = match args.get(3..) {
        Some(rest) if !rest.is_empty() => {
            rest.iter().map(|s| s.parse()).collect::<Result<_, _>>()?
        }
        _ => vec![0.005, 0.01, 0.05],
    };
    let source = parse_sources(&args[..1])?.excluding(&[PathBuf::from(&args[1])]);
    let frames = load_frames(
        &source,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )?;
    let window = 10;
    let truth = args[1]
        .parse::<GroundTruthSpec>()?
        .load_loop(frames.len(), None, window)?
        .outside_window(window);
    println!(
        "{} frames, {} with a loop, {spec}",
        frames.len(),
        truth.frames_with_match()
    );
    let methods = [(Method::Nn, 0.0)]
        .into_iter()
        .chain(lambdas.iter().map(|&l| (Method::L1, l)));
    for (method, lambda) in methods {
        for score in [Score::Coefficient, Score::Explained, Score::Sequence] {
            let settings = LoopSettings {
                method,
                lambda: if lambda > 0.0 { lambda } else { 0.005 },
                lambda_rule: LambdaRule::Absolute,
                window,
                score,
                ..Default::default()
            };
            let mut detector = LoopDetector::new(settings, frames.dimension)?;
            let records = frames
                .descriptors
                .iter()
                .map(|d| detector.process(d))
                .collect::<Result<Vec<_>, _>>()?;
            let e = evaluate_with(&records, &truth, 0.5, |r| r.score);
            let steps: usize = records.iter().map(|r| r.steps).sum();
            println!(
                "{method:?} λ={lambda:<6} {score:<12?} R@1 {:.3}  R@100P {:.3}  AP {:.3}  steps/frame {:.1}",
                e.metrics.recall_at_1,
                e.metrics.recall_at_100_precision,
                e.metrics.average_precision,
                steps as f64 / records.len() as f64
            );
        }
    }
    Ok(())
}
