//! Keyframe discovery: a frame is kept when its innovation share against the keyframes so far
//! is strictly above τ. Properties: an identical frame is never kept twice (share exactly 0),
//! a frame unlike every keyframe is kept, τ = 1 keeps only the first frame, τ = 0 keeps exactly
//! the frames with any innovation (these for the paper's innovation rule); the concentration
//! rule keeps a frame split between two keyframes that the innovation rule drops; a dropped
//! frame names the keyframe that stands for it; the default
//! settings cover the synthetic world's places and the corridor with few frames; and the CLI's
//! outputs and errors.

use crate::common;

use common::problems::Problems;
use common::{assert_one_line_error, l1place};
use l1place::datasets::{load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::features::{BaseSpec, DescriptorSpec};
use l1place::tasks::coverage::{stride, Route};
use l1place::tasks::keyframes::{
    ground_truth_coverage, place_coverage, select, select_within_budget, KeyframeError,
    KeyframeRule, KeyframeSelector, KeyframeSettings, LambdaRule,
};

fn unit(v: Vec<f64>) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

fn random_frames(seed: u64, n: usize, count: usize) -> Vec<Vec<f64>> {
    let mut rng = Problems::new(seed);
    (0..count)
        .map(|_| unit((0..n).map(|_| rng.normal()).collect()))
        .collect()
}

/// The paper's innovation rule at the first round's λ = 0.028 (absolute).
fn settings(tau: f64) -> KeyframeSettings {
    KeyframeSettings {
        tau,
        lambda: 0.028,
        rule: KeyframeRule::Innovation,
        lambda_rule: LambdaRule::Absolute,
    }
}

#[test]
fn a_frame_split_between_two_keyframes_is_kept_by_concentration_only() {
    // Keyframes k0 (flat over coordinates 0..8) and k1 (over 8..16); the frame
    // (k0 + k1)/√2 is fully explained (no innovation: the residual λ(k0 + k1) correlates
    // λ/√8 < λ with every identity column) but by two keyframes equally: concentration share
    // 1/2, innovation share 0.
    let n = 16;
    let basis = |k: usize| unit((0..n).map(|i| f64::from(u8::from(i / 8 == k))).collect());
    let mixed = unit(vec![1.0; n]);
    for (rule, kept) in [
        (KeyframeRule::Innovation, false),
        (KeyframeRule::Concentration, true),
    ] {
        let s = KeyframeSettings {
            rule,
            tau: 0.3,
            ..settings(0.3)
        };
        let mut selector = KeyframeSelector::new(s, n).unwrap();
        selector.process(&basis(0)).unwrap();
        assert!(selector.process(&basis(1)).unwrap().kept);
        let r = selector.process(&mixed).unwrap();
        assert_eq!(r.innovation_share, 0.0, "{rule:?}: {r:?}");
        assert_eq!(r.kept, kept, "{rule:?}: {r:?}");
        if rule == KeyframeRule::Concentration {
            assert!((r.share - 0.5).abs() < 1e-9, "{r:?}");
        }
    }
}

#[test]
fn a_dropped_frame_names_the_keyframe_that_stands_for_it() {
    // Three unlike keyframes, then a frame close to the second: it is dropped, and its best
    // keyframe is column 1 (the first frame names none).
    let frames = random_frames(7, 48, 3);
    let mut selector = KeyframeSelector::new(KeyframeSettings::default(), 48).unwrap();
    assert_eq!(selector.process(&frames[0]).unwrap().best_keyframe, None);
    for f in &frames[1..] {
        assert!(selector.process(f).unwrap().kept);
    }
    let near: Vec<f64> = unit(
        frames[1]
            .iter()
            .zip(&frames[2])
            .map(|(a, b)| a + 0.05 * b)
            .collect(),
    );
    let r = selector.process(&near).unwrap();
    assert!(!r.kept, "{r:?}");
    assert_eq!(r.best_keyframe, Some(1), "{r:?}");
}

#[test]
fn an_identical_frame_is_never_kept_twice_its_share_is_zero() {
    let frames = random_frames(1, 48, 6);
    for tau in [0.0, 0.3, KeyframeSettings::default().tau] {
        let mut selector = KeyframeSelector::new(settings(tau), 48).unwrap();
        for f in &frames {
            selector.process(f).unwrap();
        }
        let kept_before = selector.keyframes().to_vec();
        for &k in &kept_before {
            let again = selector.process(&frames[k]).unwrap();
            assert_eq!(again.innovation_share, 0.0, "τ={tau}, frame {k}: {again:?}");
            assert!(!again.kept);
        }
        assert_eq!(selector.keyframes(), kept_before.as_slice());
    }
}

#[test]
fn a_frame_unlike_every_keyframe_is_kept() {
    // Keyframes in the first 8 coordinates, the new frame in the others: share 1.
    let n = 32;
    let mut selector = KeyframeSelector::new(settings(0.9), n).unwrap();
    for k in 0..4 {
        let mut v = vec![0.0; n];
        v[k] = 1.0;
        v[k + 1] = 0.5;
        selector.process(&v).unwrap();
    }
    let mut rng = Problems::new(3);
    let other = unit(
        (0..n)
            .map(|k| if k < 8 { 0.0 } else { rng.normal() })
            .collect(),
    );
    let r = selector.process(&other).unwrap();
    assert_eq!(r.innovation_share, 1.0);
    assert!(r.kept);
}

#[test]
fn tau_one_keeps_only_the_first_frame() {
    let frames = random_frames(2, 40, 30);
    let records = select(&settings(1.0), &frames).unwrap();
    let kept: Vec<usize> = records.iter().filter(|r| r.kept).map(|r| r.frame).collect();
    assert_eq!(kept, vec![0]);
    assert!(records.iter().all(|r| r.innovation_share <= 1.0));
}

#[test]
fn tau_zero_keeps_exactly_the_frames_with_any_innovation() {
    // Random frames (innovation > 0) interleaved with exact repeats of earlier frames
    // (innovation 0): exactly the fresh ones are kept.
    let fresh = random_frames(4, 40, 12);
    let mut frames = Vec::new();
    let mut expected = Vec::new();
    for (k, f) in fresh.iter().enumerate() {
        expected.push(frames.len());
        frames.push(f.clone());
        if k % 3 == 2 {
            frames.push(fresh[k / 2].clone());
        }
    }
    let records = select(&settings(0.0), &frames).unwrap();
    let kept: Vec<usize> = records.iter().filter(|r| r.kept).map(|r| r.frame).collect();
    assert_eq!(kept, expected);
    for r in &records {
        assert_eq!(r.kept, r.frame == 0 || r.innovation_share > 0.0, "{r:?}");
    }
}

#[test]
fn bad_settings_are_typed_errors() {
    for tau in [-0.1, 1.5, f64::NAN] {
        let e = KeyframeSelector::new(settings(tau), 4).unwrap_err();
        assert!(matches!(e, KeyframeError::InvalidTau(_)), "{e}");
    }
    for lambda in [0.0, -1.0, f64::INFINITY] {
        let s = KeyframeSettings {
            lambda,
            ..KeyframeSettings::default()
        };
        assert!(matches!(s.validate(), Err(KeyframeError::InvalidLambda(_))));
    }
    let mut selector = KeyframeSelector::new(KeyframeSettings::default(), 4).unwrap();
    assert!(matches!(
        selector.process(&[1.0, 0.0]),
        Err(KeyframeError::DescriptorLength { .. })
    ));
    assert!(matches!(
        selector.process(&[0.0; 4]),
        Err(KeyframeError::ZeroNormDescriptor { frame: 0 })
    ));
}

#[test]
fn coverage_counts_places_and_ground_truth_both_ways() {
    assert_eq!(
        place_coverage(&[true, false, false, true], &[0, 0, 1, 2]),
        2.0 / 3.0
    );
    // Frame 3 revisits frame 0; keeping 3 covers 0 and vice versa.
    let truth = l1place::datasets::GroundTruth::from_pairs(
        l1place::datasets::Setting::Loop,
        4,
        4,
        [(3, 0)],
    );
    assert_eq!(
        ground_truth_coverage(&[false, false, false, true], &truth),
        0.5
    );
    assert_eq!(
        ground_truth_coverage(&[true, false, false, false], &truth),
        0.5
    );
}

/// Measured with the default settings (GIST, concentration rule, λ = 0.04, τ = 0.7) on the
/// default world: 96.7 % of the places covered with 17.4 % of the frames kept. Asserted one-sided (coverage at least,
/// kept fraction at most), so a tighter selector passes.
#[test]
fn default_tau_covers_the_synthetic_world_with_few_keyframes() {
    let frames = load_frames(
        &Source::Synthetic,
        DescriptorSpec::Base(BaseSpec::Gist),
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    let world = frames.world.as_ref().unwrap();
    let records = select(&KeyframeSettings::default(), &frames.descriptors).unwrap();
    let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
    let fraction = kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64;
    let coverage = place_coverage(&kept, &world.place);
    eprintln!("synthetic keyframes: kept fraction {fraction:.3}, place coverage {coverage:.3}");
    assert!(coverage >= 0.95, "coverage {coverage}");
    assert!(
        fraction <= SYNTHETIC_KEPT_CEILING,
        "kept fraction {fraction}"
    );
}

/// Kept fraction 0.174 measured on the default synthetic world at the default settings, plus
/// a margin (the target is 0.25).
const SYNTHETIC_KEPT_CEILING: f64 = 0.22;

// ---- command line -------------------------------------------------------------------------

#[test]
fn cli_rejects_bad_tau_and_lambda_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    // `--keyframe-tau` names the threshold, as in `stream`; `--tau` and `--innovation` stay
    // as hidden aliases.
    for flag in ["--keyframe-tau", "--innovation", "--tau"] {
        let (ok, _, stderr) = l1place(&["keyframes", "synthetic", flag, "1.5", "--out", o]);
        assert!(!ok);
        assert_one_line_error(&stderr, "threshold tau must be in [0, 1], got 1.5");
    }
    let (ok, _, stderr) = l1place(&["keyframes", "synthetic", "--lambda", "-1", "--out", o]);
    assert!(!ok);
    assert_one_line_error(&stderr, "lambda");
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        "synthetic",
        "--copy-to",
        tmp.path().join("kept").to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--copy-to needs image files");
}

#[test]
fn cli_synthetic_summary_has_coverage_and_the_sweep_draws_four_sizes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let (ok, stdout, stderr) = l1place(&[
        "keyframes",
        "synthetic",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(s["frames"].as_u64(), Some(500));
    assert!(s["coverage"].as_f64().unwrap() >= 0.95);
    assert!(s["kept_fraction"].as_f64().unwrap() <= SYNTHETIC_KEPT_CEILING);
    assert!(out.join("keyframes.csv").is_file());
    let sweep = tmp.path().join("sweep");
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        "synthetic",
        "--sweep",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(sweep.join("sweep.png").is_file());
    assert!(sweep.join("sweep-coverage.png").is_file());
    let csv = std::fs::read_to_string(sweep.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 19);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .ends_with("coverage,stride_coverage"));
}

#[test]
fn cli_copies_kept_images_from_a_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let images = tmp.path().join("seq");
    std::fs::create_dir_all(&images).unwrap();
    // Frames 0, 1 identical; 2 different.
    let make = |name: &str, shift: u32| {
        image::GrayImage::from_fn(64, 48, |x, y| {
            image::Luma([((((x + shift) * 37) ^ (y * 11)) % 253) as u8])
        })
        .save(images.join(name))
        .unwrap();
    };
    make("1.png", 0);
    make("2.png", 0);
    make("3.png", 17);
    let kept = tmp.path().join("kept");
    let (ok, stdout, stderr) = l1place(&[
        "keyframes",
        images.to_str().unwrap(),
        "--copy-to",
        kept.to_str().unwrap(),
        "--json",
        "--out",
        tmp.path().join("out").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let kept_count = s["kept"].as_u64().unwrap() as usize;
    let mut files: Vec<String> = std::fs::read_dir(&kept)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files.len(), kept_count);
    assert!(files.contains(&"1.png".to_string()));
    assert!(!files.contains(&"2.png".to_string()));
}

// ---- real data ----------------------------------------------------------------------------

/// rtabmap-corridor (84 frames, GIST, default λ and τ): kept fraction and coverage of the
/// frames through the ground-truth matrix, asserted one-sided: kept at most, coverage at least.
#[test]
fn rtabmap_corridor_keyframes_cover_the_route() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = root.join("ground_truth.bmp");
    let source = l1place::datasets::parse_sources(&[root.display().to_string()])
        .unwrap()
        .excluding(std::slice::from_ref(&gt));
    let frames = load_frames(
        &source,
        DescriptorSpec::Base(BaseSpec::Gist),
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(frames.len(), 84);
    let truth = GroundTruthSpec::File(gt).load_loop(84, None, 0).unwrap();
    let records = select(&KeyframeSettings::default(), &frames.descriptors).unwrap();
    let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
    let fraction = kept.iter().filter(|&&k| k).count() as f64 / 84.0;
    let coverage = ground_truth_coverage(&kept, &truth);
    eprintln!("rtabmap-corridor keyframes: kept fraction {fraction:.3}, coverage {coverage:.3}");
    assert!(fraction <= CORRIDOR_KEPT_CEILING, "{fraction}");
    assert!(coverage >= CORRIDOR_COVERAGE_FLOOR, "{coverage}");
}

/// rtabmap-corridor through the CLI with the paper's thumbnails and the ℓ1 selector: its
/// per-coordinate λ keeps few frames at full route coverage (the absolute λ kept 0.845), and
/// the summary sets the stride keeping as many frames beside it.
#[test]
fn rtabmap_corridor_thumbnails_keep_few_frames_at_the_l1_default() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let gt = root.join("ground_truth.bmp");
    let (ok, stdout, stderr) = l1place(&[
        "keyframes",
        root.to_str().unwrap(),
        "--descriptor",
        "thumb:8x6",
        "--selector",
        "l1",
        "--gt",
        gt.to_str().unwrap(),
        "--json",
        "--out",
        tmp.path().join("run").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(s["coverage_basis"], "route");
    let kept = s["kept_fraction"].as_f64().unwrap();
    assert!(kept <= CORRIDOR_THUMB_KEPT_CEILING, "{s}");
    assert!(
        s["coverage"].as_f64().unwrap() >= CORRIDOR_COVERAGE_FLOOR,
        "{s}"
    );
    assert!((0.0..=1.0).contains(&s["stride_coverage"].as_f64().unwrap()));
}

/// Kept fraction 0.393 measured (thumb:8x6, ℓ1 defaults), plus a margin; the target 0.5.
const CORRIDOR_THUMB_KEPT_CEILING: f64 = 0.5;

/// Kept fraction 0.345 measured on rtabmap-corridor with the defaults, plus a margin (the
/// issue's target is 0.60).
const CORRIDOR_KEPT_CEILING: f64 = 0.42;
/// Coverage 0.976 measured on rtabmap-corridor with the defaults; the floor is 0.95.
const CORRIDOR_COVERAGE_FLOOR: f64 = 0.95;

#[test]
fn keyframes_continued_through_a_map_match_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut gen = Problems::new(21);
    let walk = gen.sphere_walk(16, 80, 0.4);
    let write = |name: &str, cols: std::ops::Range<usize>| {
        let path = dir.path().join(name);
        let matrix = l1place::datasets::FeatureMatrix {
            rows: 16,
            cols: cols.len(),
            data: walk[cols.start * 16..cols.end * 16].to_vec(),
        };
        l1place::datasets::write_npy(&path, &matrix, l1place::datasets::Orientation::RowPerFrame)
            .unwrap();
        path.to_str().unwrap().to_string()
    };
    let (all, head, tail) = (
        write("all.npy", 0..80),
        write("head.npy", 0..50),
        write("tail.npy", 50..80),
    );
    let map = dir.path().join("kf.map");
    let m = map.to_str().unwrap();
    let kept = |args: &[&str]| -> usize {
        let (ok, stdout, stderr) = l1place(args);
        assert!(ok, "{stderr}");
        let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        json["kept"].as_u64().unwrap() as usize
    };
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let one_run = kept(&[
        "keyframes",
        &all,
        "--descriptor",
        "file",
        "--tau",
        "0.3",
        "--out",
        o,
        "--json",
    ]);
    let first = kept(&[
        "keyframes",
        &head,
        "--descriptor",
        "file",
        "--tau",
        "0.3",
        "--map",
        m,
        "--out",
        o,
        "--json",
    ]);
    let second = kept(&[
        "keyframes",
        &tail,
        "--descriptor",
        "file",
        "--tau",
        "0.3",
        "--map",
        m,
        "--out",
        o,
        "--json",
    ]);
    assert!(
        one_run > 1 && one_run < 80,
        "kept {one_run} of 80: the test needs some frames dropped"
    );
    assert_eq!(
        first + second,
        one_run,
        "a map continues the keyframe dictionary"
    );
    let stored = l1place::datasets::map::PlaceMap::load(&map).unwrap();
    assert_eq!(stored.stored(), one_run);
    assert_eq!(stored.state.frames, 80);
}

// ---- coverage along a route and the budget ----------------------------------------------

#[test]
fn route_coverage_counts_neighbours_truth_and_still_runs_and_never_falls_as_frames_are_kept() {
    let truth = l1place::datasets::GroundTruth::aligned_loop(50, 2);
    let mut route = Route {
        truth: Some(&truth),
        ..Route::new(100, true)
    };
    route.still = (0..100).map(|i| (11..=30).contains(&i)).collect();
    let mut kept = vec![false; 100];
    kept[30] = true;
    // The still run 10..=30 (in frames), ±2 around 30, and the other traversal's 78..=82.
    let covered = route.covered(&kept);
    assert!((10..=32).all(|i| covered[i]) && (78..=82).all(|i| covered[i]));
    assert_eq!(covered.iter().filter(|&&c| c).count(), 23 + 5);
    let mut rng = Problems::new(5);
    let mut previous = 0.0;
    for _ in 0..30 {
        let k = rng.uniform(0.0, 100.0) as usize % 100;
        kept[k] = true;
        let c = route.coverage(&kept);
        assert!(c >= previous, "coverage fell from {previous} to {c}");
        previous = c;
    }
    assert_eq!(route.coverage(&stride(100, 20)), 1.0);
}

#[test]
fn a_budget_keeps_at_most_its_share_and_only_raises_tau() {
    let frames = random_frames(11, 24, 60);
    let settings = KeyframeSettings {
        tau: 0.1,
        ..KeyframeSettings::default()
    };
    let free = select(&settings, &frames).unwrap();
    let free_kept = free.iter().filter(|r| r.kept).count();
    assert!(free_kept > 15, "random frames are mostly new: {free_kept}");
    let within = select_within_budget(&settings, &frames, 0.25).unwrap();
    let kept = within.records.iter().filter(|r| r.kept).count();
    assert!((1..=15).contains(&kept), "{kept}");
    assert!(within.tau > settings.tau);
    // A budget the settings already meet changes nothing.
    let loose = select_within_budget(&settings, &frames, 1.0).unwrap();
    let flags = |r: &[l1place::tasks::keyframes::KeyframeRecord]| -> Vec<bool> {
        r.iter().map(|r| r.kept).collect()
    };
    assert_eq!(flags(&loose.records), flags(&free));
    assert_eq!(loose.tau, settings.tau);
    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            select_within_budget(&settings, &frames, bad),
            Err(KeyframeError::InvalidBudget(_))
        ));
    }
}

#[test]
fn cli_budget_and_decision_spellings() {
    let tmp = tempfile::tempdir().unwrap();
    let o = tmp.path().join("run");
    let o = o.to_str().unwrap();
    let (ok, stdout, stderr) = l1place(&[
        "keyframes",
        "synthetic",
        "--selector",
        "l1",
        "--budget",
        "0.1",
        "--json",
        "--out",
        o,
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(s["kept_fraction"].as_f64().unwrap() <= 0.1, "{s}");
    assert!(s["tau"].as_f64().unwrap() >= KeyframeSettings::default().tau);
    assert!(s["stride_coverage"].as_f64().is_some());
    let (ok, _, stderr) = l1place(&["keyframes", "synthetic", "--budget", "0", "--out", o]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--budget must be a kept fraction in (0, 1], got 0");
    for flag in ["--decision", "--rule"] {
        let (ok, stdout, stderr) = l1place(&[
            "keyframes",
            "synthetic",
            flag,
            "innovation",
            "--json",
            "--out",
            o,
        ]);
        assert!(ok, "{flag}: {stderr}");
        let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(s["decision"], "innovation");
    }
}
