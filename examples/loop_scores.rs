//! Compares the loop-closure confidence measures on a real sequence (the measurement behind the
//! default score): `cargo run --release --example loop_scores -- DIR GT.bmp [descriptor] [λ...]`.

use l1place::datasets::{load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{evaluate_with, LoopDetector, LoopRecord, LoopSettings, Method, Score};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let gt_path = PathBuf::from(&args[1]);
    let spec: DescriptorSpec = args.get(2).map(|s| s.as_str()).unwrap_or("hog:64x48").parse()?;
    let lambdas: Vec<f64> = if args.len() > 3 {
        args[3..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.3]
    };
    let source = l1place::datasets::parse_sources(&args[..1])?.excluding(&[gt_path.clone()]);
    let frames = load_frames(&source, spec, &SyntheticConfig::default(), false, &|_, _| {})?;
    let window = 10;
    let gt: GroundTruthSpec = args[1].parse()?;
    let truth = gt.load_loop(frames.len(), None, window)?.outside_window(window);
    println!("{} frames, {} with loop, {}", frames.len(), truth.frames_with_match(), spec);
    let run = |method, lambda| -> anyhow::Result<Vec<LoopRecord>> {
        let settings = LoopSettings { method, lambda, window, pattern_threshold: 0.0, ..Default::default() };
        let mut detector = LoopDetector::new(settings, frames.dimension)?;
        Ok(frames.descriptors.iter().map(|d| detector.process(d)).collect::<Result<_, _>>()?)
    };
    let nn = run(Method::Nn, 0.05)?;
    let e = evaluate_with(&nn, &truth, 0.5, |r| r.scores.cosine);
    println!("nn            : R@1 {:.3} R@100P {:.3} AP {:.3}", e.metrics.recall_at_1, e.metrics.recall_at_100_precision, e.metrics.average_precision);
    // NN with the same sequence filter: cosines of every candidate as the "pattern".
    let mut nn_seq = nn.clone();
    for r in nn_seq.iter_mut() {
        let i = r.frame;
        r.innovation_share = 0.0;
        r.pattern = (0..i.saturating_sub(window)).map(|j| {
            let c: f64 = frames.descriptors[i].iter().zip(&frames.descriptors[j]).map(|(a, b)| a * b).sum();
            (j, c.max(0.0))
        }).collect();
    }
    for k in [3usize, 5] {
        let (hyp, sc) = sequence(&nn_seq, k, 1, false);
        let mut rs = nn_seq.clone();
        for (r, (h, s)) in rs.iter_mut().zip(hyp.iter().zip(&sc)) { r.hypothesis = *h; r.score = *s; }
        let e = evaluate_with(&rs, &truth, 0.5, |r| r.score);
        println!("nn seq k={k} d=1  : R@1 {:.3} R@100P {:.3} AP {:.3}", e.metrics.recall_at_1, e.metrics.recall_at_100_precision, e.metrics.average_precision);
    }
    for &lambda in &lambdas {
        let records = run(Method::L1, lambda)?;
        let steps: usize = records.iter().map(|r| r.steps).sum();
        for score in [Score::Coefficient, Score::Neighbourhood, Score::Distinct, Score::Explained] {
            let e = evaluate_with(&records, &truth, 0.5, |r| r.scores.get(score));
            let consistent = consistency(&records, |r| r.scores.get(score));
            let c = evaluate_with(&records, &truth, 0.5, |r| consistent[r.frame]);
            println!(
                "λ={lambda:<5} {:<13}: R@1 {:.3} R@100P {:.3} AP {:.3} | consistent R@100P {:.3} AP {:.3} | steps/frame {:.1}",
                format!("{score:?}"), e.metrics.recall_at_1, e.metrics.recall_at_100_precision, e.metrics.average_precision,
                c.metrics.recall_at_100_precision, c.metrics.average_precision, steps as f64 / records.len() as f64
            );
        }
        if std::env::var_os("DUMP").is_some() {
            for r in &records {
                let ok = r.hypothesis.is_some_and(|h| truth.is_match(r.frame, h));
                let has = !truth.matches(r.frame).is_empty();
                println!("f{:>3} h{:>4?} {} {} coef {:.3} nb {:.3} inn {:.3} cos {:.3} expl {:.3} gt {:?}", r.frame, r.hypothesis, if ok {"T"} else {"-"}, if has {"L"} else {" "}, r.scores.coefficient, r.scores.neighbourhood, r.innovation_share, r.scores.cosine, r.scores.explained, truth.matches(r.frame));
            }
        }
        for k in [2usize, 3, 4, 5] {
            for dil in [1usize, 2] {
                let (hyp, sc) = sequence(&records, k, dil, false);
                let (hyp_w, sc_w) = sequence(&records, k, dil, true);
                let mut rs = records.clone();
                let mut rw = records.clone();
                for (r, (h, s)) in rs.iter_mut().zip(hyp.iter().zip(&sc)) { r.hypothesis = *h; r.score = *s; }
                for (r, (h, s)) in rw.iter_mut().zip(hyp_w.iter().zip(&sc_w)) { r.hypothesis = *h; r.score = *s; }
                let e = evaluate_with(&rs, &truth, 0.5, |r| r.score);
                let w = evaluate_with(&rw, &truth, 0.5, |r| r.score);
                println!("λ={lambda:<5} seq k={k} d={dil}  : R@1 {:.3} R@100P {:.3} AP {:.3} | ×explained R@1 {:.3} R@100P {:.3} AP {:.3}", e.metrics.recall_at_1, e.metrics.recall_at_100_precision, e.metrics.average_precision, w.metrics.recall_at_1, w.metrics.recall_at_100_precision, w.metrics.average_precision);
            }
        }
        let cos = evaluate_with(&records, &truth, 0.5, |r| r.scores.cosine);
        println!("λ={lambda:<5} l1-hyp cosine : R@1 {:.3} R@100P {:.3} AP {:.3}", cos.metrics.recall_at_1, cos.metrics.recall_at_100_precision, cos.metrics.average_precision);
    }
    Ok(())
}

/// Score kept only when the previous frame's hypothesis is temporally adjacent.
fn consistency(records: &[LoopRecord], score: impl Fn(&LoopRecord) -> f64) -> Vec<f64> {
    records
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let s = score(r);
            match (i.checked_sub(1).and_then(|p| records[p].hypothesis), r.hypothesis) {
                (Some(prev), Some(h)) if prev.abs_diff(h) <= 3 => s.min(score(&records[i - 1])),
                _ => s * 0.5,
            }
        })
        .collect()
}

/// Sequence score: mean over the last k frames of the best |x̂| near the diagonal through (i, j).
fn sequence(records: &[LoopRecord], k: usize, dil: usize, weight: bool) -> (Vec<Option<usize>>, Vec<f64>) {
    let maps: Vec<std::collections::HashMap<usize, f64>> = records
        .iter()
        .map(|r| {
            let w = if weight { 1.0 - r.innovation_share } else { 1.0 };
            r.pattern.iter().map(|&(j, v)| (j, v * w)).collect()
        })
        .collect();
    let mut hyps = Vec::new();
    let mut scores = Vec::new();
    for i in 0..records.len() {
        let mut best = (None, 0.0f64);
        for (&j, _) in &maps[i] {
            for dir in [1i64, -1] {
                let mut total = 0.0;
                for step in 0..k {
                    if step > i { break; }
                    let m = &maps[i - step];
                    let centre = j as i64 - dir * step as i64;
                    let mut b = 0.0f64;
                    for d in -(dil as i64)..=(dil as i64) {
                        let c = centre + d;
                        if c >= 0 { if let Some(v) = m.get(&(c as usize)) { b = b.max(*v); } }
                    }
                    total += b;
                }
                let s = total / k as f64;
                if s > best.1 { best = (Some(j), s); }
            }
        }
        hyps.push(best.0.or(records[i].hypothesis));
        scores.push(best.1);
    }
    (hyps, scores)
}
