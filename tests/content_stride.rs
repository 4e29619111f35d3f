//! The content strides of `tasks::content_stride` on real routes: the `moving` rule at the
//! fifth round's choice (L = 6, q = 0.05; docs/decisions/25-keyframes-scale-free.md) keeps few
//! frames at full coverage whatever the descriptor, where the ℓ1 default keeps 0.614 of the
//! synthetic world and 0.857 of the corridor under hog:64x48; the same through
//! `keyframes --content-stride`. Asserted one-sided: kept at most, coverage at least.

use crate::common;

use common::{assert_one_line_error, l1place};
use l1place::datasets::{load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::features::{load_grey, DescriptorSpec};
use l1place::tasks::content_stride::{select_by_content, StrideRule, StrideSettings};
use l1place::tasks::coverage::{still_steps, Route};
use l1place::tasks::keyframes::place_coverage;

/// The fifth round's choice.
const CHOSEN: StrideSettings = StrideSettings {
    lag: 6,
    rule: StrideRule::Moving,
    still: 0.05,
};

/// 0.168 kept (hog:64x48 and gist alike) measured on the default synthetic world, plus a
/// margin; the target is 0.25.
const SYNTHETIC_KEPT_CEILING: f64 = 0.2;
/// 0.167 kept measured on rtabmap-corridor under hog:64x48, plus a margin; the target is 0.5.
const CORRIDOR_KEPT_CEILING: f64 = 0.25;
/// The coverage floor (1.000 measured on both sets).
const COVERAGE_FLOOR: f64 = 0.95;

fn kept_flags(descriptors: &[Vec<f64>]) -> Vec<bool> {
    let records = select_by_content(CHOSEN, descriptors).unwrap();
    records.iter().map(|r| r.kept).collect()
}

fn fraction(kept: &[bool]) -> f64 {
    kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64
}

#[test]
fn moving_stride_covers_the_synthetic_world_under_two_descriptors() {
    for spec in ["gist", "hog:64x48"] {
        let spec: DescriptorSpec = spec.parse().unwrap();
        let config = SyntheticConfig::default();
        let frames = load_frames(&Source::Synthetic, spec, &config, false, &|_, _| {}).unwrap();
        let kept = kept_flags(&frames.descriptors);
        let coverage = place_coverage(&kept, &frames.world.as_ref().unwrap().place);
        let kept = fraction(&kept);
        eprintln!("synthetic {spec}: moving stride kept {kept:.3}, place coverage {coverage:.3}");
        assert!(kept <= SYNTHETIC_KEPT_CEILING, "{spec}: kept {kept}");
        assert!(coverage >= COVERAGE_FLOOR, "{spec}: coverage {coverage}");
    }
}

#[test]
fn moving_stride_covers_the_corridor_under_hog() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = root.join("ground_truth.bmp");
    let source = l1place::datasets::parse_sources(&[root.display().to_string()])
        .unwrap()
        .excluding(std::slice::from_ref(&gt));
    let spec: DescriptorSpec = "hog:64x48".parse().unwrap();
    let frames = load_frames(
        &source,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    let images: Vec<_> = frames
        .names
        .iter()
        .map(|n| load_grey(n.as_ref()).unwrap())
        .collect();
    let truth = GroundTruthSpec::File(gt)
        .load_loop(frames.len(), None, 0)
        .unwrap();
    let route = Route {
        still: still_steps(&images),
        truth: Some(&truth),
        ..Route::new(frames.len(), false)
    };
    let kept = kept_flags(&frames.descriptors);
    let coverage = route.coverage(&kept);
    let kept = fraction(&kept);
    eprintln!("rtabmap-corridor hog:64x48: moving stride kept {kept:.3}, coverage {coverage:.3}");
    assert!(kept <= CORRIDOR_KEPT_CEILING, "kept {kept}");
    assert!(coverage >= COVERAGE_FLOOR, "coverage {coverage}");
}

#[test]
fn cli_content_stride_keeps_few_synthetic_frames_and_refuses_a_bad_lag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = out.to_str().unwrap();
    let args = ["keyframes", "synthetic", "--descriptor", "hog:64x48"];
    let (ok, stdout, stderr) =
        l1place(&[&args[..], &["--content-stride", "6", "--json", "--out", o]].concat());
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(s["content_stride"]["lag"].as_u64(), Some(6), "{s}");
    assert!(
        s["kept_fraction"].as_f64().unwrap() <= SYNTHETIC_KEPT_CEILING,
        "{s}"
    );
    assert!(s["coverage"].as_f64().unwrap() >= COVERAGE_FLOOR, "{s}");
    assert!(out.join("keyframes.csv").is_file());
    let (ok, _, stderr) = l1place(&[&args[..], &["--content-stride", "0", "--out", o]].concat());
    assert!(!ok);
    assert_one_line_error(&stderr, "lag must be 1 to 100 frames, got 0");
    let (ok, _, stderr) = l1place(
        &[
            &args[..],
            &["--content-stride", "6", "--budget", "0.2", "--out", o],
        ]
        .concat(),
    );
    assert!(!ok, "{stderr}");
}
