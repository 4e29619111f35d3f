//! Coverage of a keyframe run: by the synthetic world's place labels, else along the route
//! with `--gt` (`tasks::coverage`: its pairs, ±2 frames within a traversal, runs of
//! near-identical images), beside the content-blind stride keeping as many frames.

use super::super::common::Loaded;
use anyhow::{Context, Result};
use l1place::datasets::{GroundTruth, GroundTruthSpec};
use l1place::features::{load_grey, DescriptorSpec};
use l1place::tasks::coverage::{still_steps, stride, Route};
use l1place::tasks::keyframes::{place_coverage, KeyframeRecord};
use rayon::prelude::*;
use std::path::Path;

/// Ground truth from --gt (loop setting), if given.
pub(super) fn truth(gt: Option<&str>, loaded: &Loaded) -> Result<Option<GroundTruth>> {
    match gt {
        Some(spec) => Ok(Some(
            spec.parse::<GroundTruthSpec>()?
                .load_loop(loaded.frames.source_frames, None, 0)
                .with_context(|| format!("ground truth {spec}"))?,
        )),
        None => Ok(None),
    }
}

/// A run's coverage, and that of the stride keeping as many frames.
pub(super) struct CoverageReport {
    pub(super) coverage: f64,
    pub(super) stride: f64,
    /// `places` (the synthetic world's labels) or `route` (tasks::coverage with --gt).
    pub(super) basis: &'static str,
}

/// Coverage by the synthetic world's place labels, else along the route with --gt (its
/// pairs, ±2 frames within a traversal, runs of near-identical images), else none; with the
/// stride at the same kept fraction under the same measure.
pub(super) fn coverage(
    records: &[KeyframeRecord],
    loaded: &Loaded,
    truth: Option<&GroundTruth>,
    two: bool,
) -> Result<Option<CoverageReport>> {
    // Indexed by source position: a skipped frame is a frame not kept.
    let n = loaded.frames.source_frames.max(records.len());
    let mut kept = vec![false; n];
    for r in records {
        kept[loaded.frames.position(r.frame)] = r.kept;
    }
    let base = stride(n, kept.iter().filter(|&&k| k).count());
    if let Some(world) = &loaded.frames.world {
        return Ok(Some(CoverageReport {
            coverage: place_coverage(&kept, &world.place),
            stride: place_coverage(&base, &world.place),
            basis: "places",
        }));
    }
    let Some(truth) = truth else {
        return Ok(None);
    };
    let route = Route {
        still: still_flags(loaded)?,
        truth: Some(truth),
        ..Route::new(n, two)
    };
    Ok(Some(CoverageReport {
        coverage: route.coverage(&kept),
        stride: route.coverage(&base),
        basis: "route",
    }))
}

/// `still[p]`: the image at source position p repeats the one before it (mean absolute grey
/// difference ≤ 2/255); empty when the frames are not image files.
fn still_flags(loaded: &Loaded) -> Result<Vec<bool>> {
    if loaded.frames.world.is_some() || loaded.frames.spec == DescriptorSpec::File {
        return Ok(Vec::new());
    }
    let images = loaded
        .frames
        .names
        .par_iter()
        .map(|name| load_grey(Path::new(name)).with_context(|| name.clone()))
        .collect::<Result<Vec<_>>>()?;
    let steps = still_steps(&images);
    let mut still = vec![false; loaded.frames.source_frames.max(images.len())];
    for (k, &s) in steps.iter().enumerate().skip(1) {
        let (p, q) = (loaded.frames.position(k - 1), loaded.frames.position(k));
        still[q] = s && q == p + 1;
    }
    Ok(still)
}
