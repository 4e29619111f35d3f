//! τ read from the run's own null (`LoopSettings::tau_floor`, `null_offset`): off by default;
//! when on it never moves a hypothesis or a τ limit, each record's τ lies between the floor and
//! τ and decides exactly, a detector continued from its state answers as an uninterrupted one,
//! settings saved before it existed keep τ fixed, bad values are typed errors, and on
//! gardens-point-loop it lifts recall to issue 23's target at precision ≥ 0.9.

use crate::common;
use crate::common::loops::{run, world};

use l1place::tasks::loop_closure::{
    LoopDetector, LoopError, LoopRecord, LoopSettings, NULL_OFFSET, NULL_TAU_FLOOR, NULL_WARMUP,
};

fn with_null(offset: f64) -> LoopSettings {
    LoopSettings {
        tau_floor: NULL_TAU_FLOOR,
        null_offset: offset,
        ..LoopSettings::default()
    }
}

#[test]
fn the_default_keeps_tau_fixed() {
    let settings = LoopSettings::default();
    assert!(settings.tau_floor >= settings.tau);
    let records = run(&world(), settings.clone());
    assert!(records.iter().all(|r| r.tau == settings.tau));
}

#[test]
fn the_null_moves_only_acceptance_and_each_record_decides_at_its_own_tau() {
    let frames = world();
    let fixed = run(&frames, LoopSettings::default());
    // An offset this far below the median takes τ to the floor once the warm-up is over.
    let settings = with_null(-0.5);
    let null = run(&frames, settings.clone());
    let mut limits = 0;
    for (a, b) in fixed.iter().zip(&null) {
        assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
        assert_eq!(a.tau_limit, b.tau_limit, "frame {}", a.frame);
        assert!(
            (settings.tau_floor..=settings.tau).contains(&b.tau),
            "frame {}: τ {}",
            b.frame,
            b.tau
        );
        if limits < NULL_WARMUP {
            assert_eq!(b.tau, settings.tau, "frame {} before the warm-up", b.frame);
        }
        assert_eq!(
            b.accepted,
            b.tau_limit.is_some_and(|t| t >= b.tau),
            "frame {}",
            b.frame
        );
        limits += usize::from(b.tau_limit.is_some());
    }
    assert!(
        null.iter().any(|r| r.tau < settings.tau),
        "τ never fell ({limits} limits)"
    );
    let accepted = |r: &[LoopRecord]| r.iter().filter(|r| r.accepted).count();
    assert!(accepted(&null) > accepted(&fixed));
}

/// The same hypotheses, acceptances, τ and τ limits, frame by frame; the values to rounding (a
/// restored or batch solver starts without the online one's warm-start hints).
fn assert_same_decisions(records: &[LoopRecord], expected: &[LoopRecord], what: &str) {
    assert_eq!(records.len(), expected.len(), "{what}");
    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-9,
        (a, b) => a == b,
    };
    for (a, b) in records.iter().zip(expected) {
        let at = format!("{what}, frame {}", b.frame);
        assert_eq!(
            (a.hypothesis, a.accepted),
            (b.hypothesis, b.accepted),
            "{at}"
        );
        assert!(
            close(Some(a.tau), Some(b.tau)),
            "{at}: τ {} vs {}",
            a.tau,
            b.tau
        );
        assert!(close(a.tau_limit, b.tau_limit), "{at}");
    }
}

#[test]
fn a_detector_continued_from_its_state_keeps_the_runs_null() {
    let frames = world();
    let settings = with_null(-0.1);
    let whole = run(&frames, settings.clone());
    for split in [150, 320] {
        let mut first = LoopDetector::new(settings.clone(), frames[0].len()).unwrap();
        let mut records: Vec<_> = (frames[..split].iter())
            .map(|d| first.process(d).unwrap())
            .collect();
        let state = first.state();
        assert!(!state.null_limits.is_empty(), "split at {split}");
        let mut second = LoopDetector::from_state(settings.clone(), state).unwrap();
        records.extend((frames[split..].iter()).map(|d| second.process(d).unwrap()));
        assert_same_decisions(&records, &whole, &format!("split at {split}"));
        assert!(whole[split..].iter().any(|r| r.tau < settings.tau));
    }
}

#[test]
fn a_batch_run_reads_the_null_in_played_order_as_the_online_detector() {
    let frames = world();
    let settings = with_null(-0.1);
    let online = run(&frames, settings.clone());
    let mut detector = LoopDetector::new(settings.clone(), frames[0].len()).unwrap();
    let batch = detector.process_batch(&frames, |_| {}).unwrap();
    assert_same_decisions(&batch, &online, "batch");
    assert!(batch.iter().any(|r| r.tau < settings.tau));
}

#[test]
fn settings_saved_before_the_null_existed_keep_tau_fixed() {
    let mut saved = serde_json::to_value(with_null(NULL_OFFSET)).unwrap();
    saved.as_object_mut().unwrap().remove("tau_floor");
    let old = LoopSettings::from_json(&saved.to_string()).unwrap();
    assert!(old.tau_floor >= old.tau);
    let new = serde_json::to_string(&with_null(NULL_OFFSET)).unwrap();
    assert_eq!(
        LoopSettings::from_json(&new).unwrap(),
        with_null(NULL_OFFSET)
    );
}

#[test]
fn bad_null_settings_are_typed_errors_and_one_line_cli_errors() {
    let bad = [
        ("tau_floor", -0.1, NULL_OFFSET),
        ("tau_floor", 1.5, NULL_OFFSET),
        ("tau_floor", f64::NAN, NULL_OFFSET),
        ("null_offset", NULL_TAU_FLOOR, f64::INFINITY),
        ("null_offset", NULL_TAU_FLOOR, 2.0),
    ];
    for (name, floor, offset) in bad {
        let settings = LoopSettings {
            tau_floor: floor,
            null_offset: offset,
            ..LoopSettings::default()
        };
        match LoopDetector::new(settings, 4) {
            Err(LoopError::InvalidSetting { name: found, .. }) => assert_eq!(found, name),
            other => panic!("{name}: expected a refusal, got {:?}", other.err()),
        }
    }
    common::assert_refused(
        &["match", "--reference", "none", "--query", "none"],
        &["--tau-floor", "0.3"],
        "--tau-floor",
    );
    let out = std::env::temp_dir().join("l1place-null-bad");
    for (flag, name) in [
        ("--tau-floor=2", "tau_floor"),
        ("--null-offset=-3", "null_offset"),
    ] {
        let (ok, _, stderr) =
            common::l1place(&["loops", "synthetic", flag, "--out", out.to_str().unwrap()]);
        assert!(!ok, "{flag}");
        common::assert_one_line_error(&stderr, name);
    }
}

/// gardens-point-loop at `--tau-floor 0.45` (the chosen W1): issue 23's targets, precision ≥ 0.9
/// and recall ≥ 0.7 × the best recall at precision ≥ 0.9, where τ fixed at 0.6 reaches 0.22
/// (hog:64x48) and 0.49 (gist) of the best.
#[test]
fn gardens_point_loop_meets_the_recall_target_when_tau_follows_the_run() {
    let Some(root) = common::dataset("gardens-point-loop") else {
        return;
    };
    let (frames, gt) = (root.join("frames"), root.join("gt_pairs.csv"));
    for descriptor in ["hog:64x48", "gist"] {
        let out = std::env::temp_dir().join(format!("l1place-null-gpl-{}", descriptor.len()));
        let (ok, stdout, stderr) = common::l1place(&[
            "loops",
            frames.to_str().unwrap(),
            "--gt",
            gt.to_str().unwrap(),
            "--descriptor",
            descriptor,
            "--tau-floor",
            "0.45",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{stderr}");
        let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        let l1 = &summary["methods"]["l1"];
        let value = |key: &str| l1[key].as_f64().unwrap();
        eprintln!(
            "gardens-point-loop {descriptor}: precision {} recall {} best {}",
            value("precision"),
            value("recall"),
            value("best_recall_at_precision_90")
        );
        // Measured: hog 0.951 / 0.195 (best 0.230), gist 0.966 / 0.280 (best 0.360).
        assert!(value("precision") >= 0.9, "{descriptor}");
        assert!(
            value("recall") >= 0.7 * value("best_recall_at_precision_90"),
            "{descriptor}"
        );
    }
}
