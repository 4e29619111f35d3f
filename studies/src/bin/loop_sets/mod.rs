//! The named evaluation sets of the loop-closure studies (`corridor:DESCRIPTOR`,
//! `synthetic:DENSITY[@SEED]:DESCRIPTOR`, `nordland:STEP:DESCRIPTOR`), each with its ground truth for a
//! given window, the best-recall helper the studies report and the line scores they rescore. Datasets are read from
//! `$L1PLACE_DATASETS` or `../shared/datasets`.

use anyhow::{bail, Context, Result};
use l1place::datasets::{list_images, SyntheticConfig};
use l1place::datasets::{load_frames, Frames, GroundTruth, GroundTruthSpec, Source};
use l1place::eval::PrPoint;
use l1place::features::DescriptorSpec;
use std::path::PathBuf;

/// The datasets folder.
pub fn root() -> PathBuf {
    std::env::var_os("L1PLACE_DATASETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/datasets"))
}

/// Ground truth of a set for a given window.
pub type TruthFor = Box<dyn Fn(usize) -> Result<GroundTruth>>;

/// Frames of one named set and a function giving its ground truth for a window.
pub fn load(set: &str) -> Result<(Frames, TruthFor)> {
    let (kind, rest) = set.split_once(':').context("SET is kind:...")?;
    match kind {
        "corridor" => {
            let folder = root().join("rtabmap-corridor");
            let gt = folder.join("ground_truth.bmp");
            let source = Source::Images(list_images(&folder)?).excluding(std::slice::from_ref(&gt));
            let frames = describe(&source, rest)?;
            let n = frames.len();
            let truth = move |w: usize| -> Result<GroundTruth> {
                Ok(gt
                    .display()
                    .to_string()
                    .parse::<GroundTruthSpec>()?
                    .load_loop(n, None, w)?
                    .outside_window(w))
            };
            Ok((frames, Box::new(truth)))
        }
        "synthetic" => {
            let (frames, _) = synthetic(rest)?;
            let world = frames.world.clone().context("synthetic world")?;
            Ok((
                frames,
                Box::new(move |w| Ok(world.ground_truth(w).outside_window(w))),
            ))
        }
        "nordland" => {
            let (step, desc) = rest.split_once(':').context("nordland:STEP:DESC")?;
            let step: usize = step.parse()?;
            let mut images = Vec::new();
            for season in ["summer", "winter"] {
                let all = list_images(&root().join("nordland").join(season))?;
                images.extend(all.into_iter().step_by(step));
            }
            let frames = describe(&Source::Images(images), desc)?;
            let n = frames.len();
            Ok((
                frames,
                Box::new(move |w| {
                    Ok("aligned:2"
                        .parse::<GroundTruthSpec>()?
                        .load_loop(n, None, w)?
                        .outside_window(w))
                }),
            ))
        }
        _ => bail!("unknown set kind {kind}"),
    }
}

/// The descriptors of `source` under the descriptor spec `desc`.
pub fn describe(source: &Source, desc: &str) -> Result<Frames> {
    let spec: DescriptorSpec = desc.parse()?;
    Ok(load_frames(
        source,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )?)
}

/// The synthetic world of `DENSITY:DESC` (or `DENSITY@SEED:DESC`, another world than the
/// default seed's) described, with the configuration that built it.
pub fn synthetic(spec: &str) -> Result<(Frames, SyntheticConfig)> {
    let (density, desc) = spec.split_once(':').context("synthetic:DENSITY:DESC")?;
    let (density, seed) = match density.split_once('@') {
        Some((density, seed)) => (density, Some(seed.parse()?)),
        None => (density, None),
    };
    let defaults = SyntheticConfig::default();
    let config = SyntheticConfig {
        density: density.parse()?,
        seed: seed.unwrap_or(defaults.seed),
        ..defaults
    };
    let frames = load_frames(
        &Source::Synthetic,
        desc.parse()?,
        &config,
        false,
        &|_, _| {},
    )?;
    Ok((frames, config))
}

/// Best recall over the thresholds whose precision is at least `floor`.
pub fn best_recall(pr: &[PrPoint], floor: f64) -> f64 {
    pr.iter()
        .filter(|p| p.precision >= floor)
        .map(|p| p.recall)
        .fold(0.0, f64::max)
}

/// Sequence scores of frame i over its columns: the mean over K frames of the dilated rows
/// along the lines of slope ±1 (the better of the two).
#[allow(dead_code)] // used by the studies that rescore lines, not by every one
pub fn line_scores(rows: &[Vec<f64>], i: usize, k: usize, columns: usize) -> Vec<f64> {
    let mut best = vec![0.0f64; columns];
    for slope in [1isize, -1] {
        for (j, out) in best.iter_mut().enumerate() {
            let mut total = 0.0;
            for back in 0..k.min(i + 1) {
                let row = &rows[i - back];
                let c = j as isize - slope * back as isize;
                if c >= 0 && (c as usize) < row.len() {
                    total += row[c as usize];
                }
            }
            *out = out.max(total / k as f64);
        }
    }
    best
}
