//! Where the sparse code's weight lies around a true hypothesis, in columns and in camera
//! steps (decision 23-loop-frame-rate, round 2): for every frame whose hypothesis is a true
//! loop, the share of its evidence within ±r columns of the hypothesis, and how much of the
//! ±⌈s⌉ mass the ±1 `max` slack reads:
//! `cargo run --release -p l1place-studies --bin loop_step_slack -- SOURCE GT [descriptor] [f]`.

use l1place::datasets::{load_frames, parse_sources, GroundTruthSpec, SyntheticConfig};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings};
use std::path::PathBuf;

const RADII: [usize; 7] = [0, 1, 2, 3, 4, 6, 8];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 2,
        "usage: loop_step_slack SOURCE GT [descriptor] [f]"
    );
    let spec: DescriptorSpec = args.get(2).map_or("gist", |s| s.as_str()).parse()?;
    let f: f64 = args.get(3).map_or(Ok(0.5), |s| s.parse())?;
    let source = parse_sources(&args[..1])?.excluding(&[PathBuf::from(&args[1])]);
    let frames = load_frames(
        &source,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )?;
    let settings = LoopSettings {
        camera_step: f,
        ..Default::default()
    };
    let truth =
        args[1]
            .parse::<GroundTruthSpec>()?
            .load_loop(frames.len(), None, settings.window)?;
    let mut detector = LoopDetector::new(settings, frames.dimension)?;
    let (mut shares, mut read, mut steps, mut n) = ([0.0; RADII.len()], 0.0, 0.0, 0usize);
    for d in &frames.descriptors {
        let record = detector.process(d)?;
        let (Some(h), Some(s)) = (record.hypothesis, record.camera_step) else {
            continue;
        };
        let evidence = detector.evidence();
        let mass: f64 = evidence.iter().sum();
        if !truth.is_match(record.frame, h) || mass <= 0.0 || h >= evidence.len() {
            continue;
        }
        let within = |r: usize| -> &[f64] {
            &evidence[h.saturating_sub(r)..=(h + r).min(evidence.len() - 1)]
        };
        for (share, &r) in shares.iter_mut().zip(&RADII) {
            *share += within(r).iter().sum::<f64>() / mass;
        }
        let wide: f64 = within(s.ceil() as usize).iter().sum();
        if wide > 0.0 {
            read += within(1).iter().copied().fold(0.0, f64::max) / wide;
        }
        steps += s;
        n += 1;
    }
    anyhow::ensure!(n > 0, "no frame with a true hypothesis");
    let n = n as f64;
    println!(
        "{n} frames with a true hypothesis, mean camera step {:.2}",
        steps / n
    );
    for (share, r) in shares.iter().zip(&RADII) {
        println!(
            "share of the code's weight within ±{r} columns: {:.3}",
            share / n
        );
    }
    println!("max over ±1 / sum over ±ceil(s): {:.3}", read / n);
    Ok(())
}
