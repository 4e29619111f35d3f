//! The camera's step (`LoopSettings::camera_step`): measured from the run's own frames, it is
//! about r times as long when every frame is repeated r times, the recent past never falls
//! below W steps, a detector continues identically from its state and in batches, and a bad
//! constant is a typed error (a one-line error in the CLI).

use crate::common;
use crate::common::loops::{run, world};

use l1place::tasks::loop_closure::{LoopDetector, LoopError, LoopRecord, LoopSettings, STEP_CAP};

fn with_step(fraction: f64) -> LoopSettings {
    LoopSettings {
        camera_step: fraction,
        ..LoopSettings::default()
    }
}

fn median_step(records: &[LoopRecord]) -> f64 {
    let mut steps: Vec<f64> = records.iter().filter_map(|r| r.camera_step).collect();
    assert!(!steps.is_empty());
    steps.sort_by(f64::total_cmp);
    steps[steps.len() / 2]
}

#[test]
fn a_sequence_repeated_four_times_per_frame_has_a_step_about_four_times_as_long() {
    let frames = world();
    let first: Vec<Vec<f64>> = frames[..300].to_vec();
    let repeated: Vec<Vec<f64>> = first
        .iter()
        .flat_map(|d| std::iter::repeat_n(d.clone(), 4))
        .collect();
    // f = 0.25 keeps the repeated sequence's step below the cap of 8 frames.
    let (once, four) = (
        run(&first, with_step(0.25)),
        run(&repeated, with_step(0.25)),
    );
    let (s1, s4) = (median_step(&once[100..]), median_step(&four[400..]));
    // The step of the original is at least one frame (the clamp), so four repeats of it give
    // at least 3 frames; at most 4 steps of its own plus the 3 repeats of the last.
    assert!(s4 >= 3.0 * s1 - 1e-9 && s4 <= 4.0 * s1 + 3.0, "{s1} {s4}");
    for r in &four {
        let s = r.camera_step.unwrap();
        assert!((1.0..=STEP_CAP).contains(&s), "frame {}: step {s}", r.frame);
        // The recent past is never shorter than W camera steps.
        let floor = (10.0 * s).ceil() as usize;
        assert!(
            r.recent_past.unwrap() >= floor.min(300),
            "frame {}",
            r.frame
        );
    }
    // Off, no record carries a step (and the recent past's floor is W frames).
    assert!(run(&first[..50], LoopSettings::default())
        .iter()
        .all(|r| r.camera_step.is_none()));
}

#[test]
fn a_detector_with_the_camera_step_continues_identically_from_its_state_and_in_batches() {
    let frames = world();
    let settings = with_step(0.5);
    let straight = run(&frames, settings.clone());
    let mut first = LoopDetector::new(settings.clone(), frames[0].len()).unwrap();
    let (head, tail) = frames.split_at(220);
    for d in head {
        first.process(d).unwrap();
    }
    let mut resumed = LoopDetector::from_state(settings.clone(), first.state()).unwrap();
    for (d, a) in tail.iter().zip(&straight[220..]) {
        let b = resumed.process(d).unwrap();
        assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
        assert_eq!((a.accepted, a.camera_step), (b.accepted, b.camera_step));
        assert!((a.score - b.score).abs() < 1e-12, "frame {}", a.frame);
    }
    let mut batched = LoopDetector::new(settings, frames[0].len()).unwrap();
    let records = batched.process_batch(&frames, |_| {}).unwrap();
    for (a, b) in straight.iter().zip(&records) {
        assert_eq!(
            (a.hypothesis, a.accepted, a.camera_step, a.recent_past),
            (b.hypothesis, b.accepted, b.camera_step, b.recent_past),
            "frame {}",
            a.frame
        );
    }
}

#[test]
fn a_bad_camera_step_is_a_typed_error_and_a_one_line_cli_error() {
    for fraction in [-0.1, 1.0, 1.5, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            LoopDetector::new(with_step(fraction), 4),
            Err(LoopError::InvalidSetting {
                name: "camera_step",
                ..
            })
        ));
    }
    let out = std::env::temp_dir().join("l1place-camera-step-bad");
    let (ok, _, stderr) = common::l1place(&[
        "loops",
        "synthetic",
        "--camera-step",
        "1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    common::assert_one_line_error(&stderr, "camera_step");
}
