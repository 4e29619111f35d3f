//! How true and false hypotheses separate under the line's *share* of the code along it
//! against today's explained ratio (decision 23-loop-line-share): for every frame with a
//! hypothesis, today's `max`-slack line over ē (the better of K and L) and the line's share of
//! the code of the frames it reads (±1 sum, or ±⌈s⌉ under the camera step; over all columns or
//! only those outside the recent past), then each measure's AUC and the τ at which it reaches
//! the most recall at precision ≥ 0.9, over every hypothesis and over those that pass the
//! decision's other tests:
//! `cargo run --release -p l1place-studies --bin loop_line_share -- SOURCE GT|- [descriptor] [f]`
//! (SOURCE `synthetic:SEED:DENSITY` for the synthetic world, whose truth is its own).

use l1place::datasets::{load_frames, parse_sources, GroundTruth, GroundTruthSpec};
use l1place::datasets::{Source, SyntheticConfig};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings};
use std::collections::VecDeque;
use std::path::PathBuf;

/// The measures compared, in the printed order.
const NAMES: [&str; 5] = [
    "today (max line / e)",
    "share +-1 sum / all",
    "share +-1 sum / past",
    "share +-w sum / all",
    "share +-w sum / past",
];

/// One frame's hypothesis: its measures, whether it is a true loop, and whether it passed
/// the decision's other tests (a `tau_limit`).
struct Row {
    values: [f64; NAMES.len()],
    correct: bool,
    gated: bool,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 2,
        "usage: loop_line_share SOURCE GT|- [descriptor] [f]"
    );
    let spec: DescriptorSpec = args.get(2).map_or("hog:64x48", |s| s.as_str()).parse()?;
    let f: f64 = args.get(3).map_or(Ok(0.0), |s| s.parse())?;
    let mut synthetic = SyntheticConfig::default();
    let source = match args[0].strip_prefix("synthetic:") {
        Some(rest) => {
            let (seed, density) = rest.split_once(':').unwrap_or((rest, "1"));
            synthetic.seed = seed.parse()?;
            synthetic.density = density.parse()?;
            Source::Synthetic
        }
        None => parse_sources(&args[..1])?.excluding(&[PathBuf::from(&args[1])]),
    };
    let frames = load_frames(&source, spec, &synthetic, false, &|_, _| {})?;
    let settings = LoopSettings {
        camera_step: f,
        ..Default::default()
    };
    let truth: GroundTruth = match (&frames.world, args[1].as_str()) {
        (Some(world), "-") => world.ground_truth(settings.window),
        _ => args[1].parse::<GroundTruthSpec>()?.load_loop(
            frames.source_frames,
            None,
            settings.window,
        )?,
    }
    .outside_window(settings.window);
    let (rows, positives) = measure(&settings, &frames.descriptors, &truth, frames.dimension)?;
    if let Ok(path) = std::env::var("DUMP") {
        let lines: Vec<String> = (rows.iter())
            .map(|r| {
                format!(
                    "{},{},{}",
                    r.values.map(|v| v.to_string()).join(","),
                    r.correct,
                    r.gated
                )
            })
            .collect();
        std::fs::write(path, lines.join("\n"))?;
    }
    let trues = rows.iter().filter(|r| r.correct).count();
    println!(
        "{} hypotheses ({trues} true), {positives} frames with a loop",
        rows.len()
    );
    println!(
        "{:22} {:>6} {:>7} {:>6} {:>6} | gated: {:>6} {:>7} {:>6}",
        "measure", "AUC", "tau@.9", "rec", "n", "AUC", "tau@.9", "rec"
    );
    for (m, name) in NAMES.iter().enumerate() {
        let all: Vec<(f64, bool)> = rows.iter().map(|r| (r.values[m], r.correct)).collect();
        let gated: Vec<(f64, bool)> = rows
            .iter()
            .filter(|r| r.gated)
            .map(|r| (r.values[m], r.correct))
            .collect();
        let (t, rec) = at_90(&all, positives);
        let (tg, recg) = at_90(&gated, positives);
        println!(
            "{name:22} {:6.3} {t:7.3} {rec:6.3} {:6} | gated: {:6.3} {tg:7.3} {recg:6.3}",
            auc(&all),
            all.len(),
            auc(&gated)
        );
    }
    Ok(())
}

/// Runs the detector with `settings` over `descriptors` and measures every hypothesis; also
/// the number of frames with a true loop outside their recent past.
fn measure(
    settings: &LoopSettings,
    descriptors: &[Vec<f64>],
    truth: &GroundTruth,
    dimension: usize,
) -> anyhow::Result<(Vec<Row>, usize)> {
    let mut detector = LoopDetector::new(settings.clone(), dimension)?;
    let (mut history, mut explained) = (VecDeque::new(), VecDeque::new());
    let (mut rows, mut positives) = (Vec::new(), 0);
    for d in descriptors {
        let record = detector.process(d)?;
        history.push_back(detector.evidence().to_vec());
        explained.push_back(1.0 - record.innovation_share);
        while history.len() > 80 {
            history.pop_front();
            explained.pop_front();
        }
        let i = record.frame;
        let recent = record.recent_past.unwrap_or(settings.window);
        let past = |j: usize| j + recent < i;
        if i < truth.frames && truth.matches(i).iter().any(|&j| past(j)) {
            positives += 1;
        }
        let Some(h) = record.hypothesis else { continue };
        if record.dictionary_size == 0 || i >= truth.frames {
            continue;
        }
        let s = record.camera_step.unwrap_or(1.0);
        let lengths = settings.lengths_in_steps(s);
        let w = s.ceil() as usize;
        let mut values = [0.0f64; NAMES.len()];
        for &l in &lengths {
            let l = l.min(history.len());
            let e: f64 = explained.iter().rev().take(l).sum::<f64>() / l as f64;
            for slope in [1isize, -1] {
                let [max1, sum1, sumw, all, outside] = line(&history, h, l, slope, w, &past);
                if e > 0.0 {
                    values[0] = values[0].max(max1 / l as f64 / e);
                }
                for (v, (num, den)) in values[1..].iter_mut().zip([
                    (sum1, all),
                    (sum1, outside),
                    (sumw, all),
                    (sumw, outside),
                ]) {
                    if den > 0.0 {
                        *v = v.max(num / den);
                    }
                }
            }
        }
        rows.push(Row {
            values,
            correct: truth.is_match(i, h) && past(h),
            gated: record.tau_limit.is_some(),
        });
    }
    Ok((rows, positives))
}

/// Column `h`'s line of `slope` over the last `l` frames of `history`: the sums of the ±1
/// `max`, the ±1 sum and the ±w sum along it, and the frames' code mass over every column and
/// over the columns outside the recent past.
fn line(
    history: &VecDeque<Vec<f64>>,
    h: usize,
    l: usize,
    slope: isize,
    w: usize,
    past: &impl Fn(usize) -> bool,
) -> [f64; 5] {
    let mut out = [0.0; 5];
    for (k, evidence) in history.iter().rev().take(l).enumerate() {
        out[3] += evidence.iter().sum::<f64>();
        out[4] += (evidence.iter().enumerate())
            .filter(|(j, _)| past(*j))
            .map(|(_, v)| v)
            .sum::<f64>();
        let c = h as isize - slope * k as isize;
        if c < 0 || c as usize >= evidence.len() {
            continue;
        }
        let c = c as usize;
        let near = |r: usize| &evidence[c.saturating_sub(r)..=(c + r).min(evidence.len() - 1)];
        out[0] += near(1).iter().copied().fold(0.0, f64::max);
        out[1] += near(1).iter().sum::<f64>();
        out[2] += near(w).iter().sum::<f64>();
    }
    out
}

/// The area under the ROC curve of true against false hypotheses (ties count half).
fn auc(rows: &[(f64, bool)]) -> f64 {
    let mut sorted = rows.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut falses, mut sum, mut k) = (0usize, 0.0, 0);
    let trues = rows.iter().filter(|r| r.1).count();
    while k < sorted.len() {
        let tie = sorted[k..]
            .iter()
            .take_while(|r| r.0 == sorted[k].0)
            .count();
        let t = sorted[k..k + tie].iter().filter(|r| r.1).count();
        sum += t as f64 * (falses as f64 + (tie - t) as f64 / 2.0);
        falses += tie - t;
        k += tie;
    }
    let n = trues * falses;
    if n > 0 {
        sum / n as f64
    } else {
        0.0
    }
}

/// The threshold with the most recall at precision ≥ 0.9 (the largest such) and that recall.
fn at_90(rows: &[(f64, bool)], positives: usize) -> (f64, f64) {
    let mut sorted = rows.to_vec();
    sorted.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut hits, mut best) = (0usize, (f64::NAN, 0.0));
    for (n, &(value, correct)) in sorted.iter().enumerate() {
        hits += usize::from(correct);
        let tie_ends = sorted.get(n + 1).is_none_or(|next| next.0 < value);
        let recall = hits as f64 / positives.max(1) as f64;
        if tie_ends && hits as f64 >= 0.9 * (n + 1) as f64 && recall > best.1 {
            best = (value, recall);
        }
    }
    best
}
