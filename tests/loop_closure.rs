//! Loop closure end to end: the synthetic world (every revisit found at the default τ with few
//! false positives), rtabmap-corridor (the ℓ1 method beats its own nearest-neighbour baseline
//! on average precision and recall at 100 % precision), and bad input.

mod common;

use l1place::datasets::{load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{
    evaluate, LoopDetector, LoopError, LoopRecord, LoopSettings, Method,
};
use std::collections::BTreeSet;

fn run(descriptors: &[Vec<f64>], settings: LoopSettings) -> Vec<LoopRecord> {
    let mut detector = LoopDetector::new(settings, descriptors[0].len()).unwrap();
    descriptors
        .iter()
        .map(|d| detector.process(d).unwrap())
        .collect()
}

#[test]
fn synthetic_world_every_revisit_is_found_with_few_false_positives() {
    let spec: DescriptorSpec = "thumb:8x6".parse().unwrap();
    let frames = load_frames(
        &Source::Synthetic,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    let world = frames.world.as_ref().unwrap();
    let settings = LoopSettings::default();
    let truth = world
        .ground_truth(settings.window)
        .outside_window(settings.window);
    let records = run(&frames.descriptors, settings.clone());
    let revisits: BTreeSet<usize> = (0..truth.frames)
        .filter(|&i| !truth.matches(i).is_empty())
        .map(|i| world.visit[i])
        .collect();
    let mut found = BTreeSet::new();
    let mut false_positives = 0;
    for r in records.iter().filter(|r| r.accepted) {
        match r.hypothesis {
            Some(h) if truth.is_match(r.frame, h) => {
                found.insert(world.visit[r.frame]);
            }
            _ => false_positives += 1,
        }
    }
    let missed: Vec<_> = revisits.difference(&found).collect();
    assert!(
        missed.is_empty(),
        "revisits without an accepted loop closure: {missed:?}"
    );
    // Measured: 154 correct, 5 false positives at τ = 0.4 over 500 frames.
    assert!(false_positives <= 8, "{false_positives} false positives");
    let l1 = evaluate(&records, &truth, settings.tau);
    let nn = evaluate(
        &run(
            &frames.descriptors,
            LoopSettings {
                method: Method::Nn,
                ..settings.clone()
            },
        ),
        &truth,
        settings.tau,
    );
    // Measured: l1 AP 0.908, recall@1 0.940; nn AP 0.658, recall@1 0.805.
    assert!(l1.metrics.average_precision > 0.85, "{:?}", l1.metrics);
    assert!(l1.metrics.average_precision > nn.metrics.average_precision + 0.1);
    assert!(l1.metrics.recall_at_1 > nn.metrics.recall_at_1);
}

#[test]
fn rtabmap_corridor_l1_beats_nearest_neighbour() {
    let Some(folder) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = folder.join("ground_truth.bmp");
    let source = Source::Images(l1place::datasets::list_images(&folder).unwrap())
        .excluding(std::slice::from_ref(&gt));
    let frames = load_frames(
        &source,
        DescriptorSpec::default(),
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(frames.len(), 84);
    let settings = LoopSettings::default();
    let truth = gt
        .display()
        .to_string()
        .parse::<GroundTruthSpec>()
        .unwrap()
        .load_loop(frames.len(), None, settings.window)
        .unwrap()
        .outside_window(settings.window);
    assert_eq!(truth.frames_with_match(), 44);
    let l1 = evaluate(
        &run(&frames.descriptors, settings.clone()),
        &truth,
        settings.tau,
    );
    let nn_records = run(
        &frames.descriptors,
        LoopSettings {
            method: Method::Nn,
            ..settings.clone()
        },
    );
    let nn = evaluate(&nn_records, &truth, settings.tau);
    eprintln!(
        "rtabmap-corridor l1 {:?}\nrtabmap-corridor nn {:?}",
        l1.metrics, nn.metrics
    );
    // Measured: l1 R@100P 0.727, AP 0.897, R@1 0.909; nn 0.182, 0.698, 0.841.
    assert!(l1.metrics.average_precision > nn.metrics.average_precision);
    assert!(l1.metrics.recall_at_100_precision > nn.metrics.recall_at_100_precision);
    assert!(l1.metrics.recall_at_100_precision >= 0.6);
    assert!(l1.metrics.average_precision >= 0.8);
}

#[test]
fn invalid_settings_and_descriptors_get_typed_errors() {
    for tau in [-0.1, 1.5, f64::NAN] {
        let settings = LoopSettings {
            tau,
            ..Default::default()
        };
        assert!(matches!(
            LoopDetector::new(settings, 4),
            Err(LoopError::InvalidTau(_))
        ));
    }
    let settings = LoopSettings {
        lambda: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        LoopDetector::new(settings, 4),
        Err(LoopError::InvalidLambda(_))
    ));
    let mut detector = LoopDetector::new(LoopSettings::default(), 3).unwrap();
    assert!(matches!(
        detector.process(&[1.0, 0.0]),
        Err(LoopError::DescriptorLength {
            expected: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        detector.process(&[0.0, 0.0, 0.0]),
        Err(LoopError::ZeroNormDescriptor { frame: 0 })
    ));
    assert!(matches!(
        detector.process(&[f64::NAN, 0.0, 1.0]),
        Err(LoopError::BadDescriptor { .. })
    ));
    assert_eq!(detector.frames(), 0, "a rejected frame is not counted");
    assert!(detector.process(&[1.0, 0.0, 0.0]).is_ok());
}

#[test]
fn frames_inside_the_window_are_never_candidates() {
    let descriptors: Vec<Vec<f64>> = (0..30)
        .map(|k| {
            let t = k as f64 * 0.3;
            vec![t.cos(), t.sin(), (2.0 * t).cos(), 0.5]
        })
        .collect();
    for method in [Method::L1, Method::Nn] {
        let settings = LoopSettings {
            method,
            window: 7,
            ..Default::default()
        };
        for r in run(&descriptors, settings) {
            for &c in r.candidates.iter().chain(&r.hypothesis) {
                assert!(
                    r.frame - c > 7,
                    "{method:?}: frame {} proposed {c}",
                    r.frame
                );
            }
            if r.frame <= 7 {
                assert!(r.hypothesis.is_none());
            }
        }
    }
}

#[test]
fn a_detector_restored_from_its_state_continues_identically() {
    let spec: DescriptorSpec = "thumb:8x6".parse().unwrap();
    let frames = load_frames(
        &Source::Synthetic,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    let settings = LoopSettings {
        score: l1place::tasks::loop_closure::Score::Explained,
        ..Default::default()
    };
    let mut straight = LoopDetector::new(settings.clone(), frames.dimension).unwrap();
    let mut first = LoopDetector::new(settings.clone(), frames.dimension).unwrap();
    let (head, tail) = frames.descriptors.split_at(200);
    for d in head {
        straight.process(d).unwrap();
        first.process(d).unwrap();
    }
    let mut resumed = LoopDetector::from_state(settings, first.state()).unwrap();
    for d in tail {
        let a = straight.process(d).unwrap();
        let b = resumed.process(d).unwrap();
        assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
        assert!((a.score - b.score).abs() < 1e-12);
    }
}
