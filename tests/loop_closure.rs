//! Loop closure end to end: the synthetic world (every revisit found at the default τ with few
//! false positives), rtabmap-corridor (the ℓ1 method beats its own nearest-neighbour baseline
//! on average precision and recall at 100 % precision), and bad input.

use crate::common;
use crate::common::loops::run;

use l1place::datasets::SyntheticConfig;
use l1place::datasets::{load_frames, Frames, GroundTruth, GroundTruthSpec, Setting, Source};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{
    evaluate, Decision, Exclusion, LoopDetector, LoopError, LoopEvaluation, LoopRecord,
    LoopSettings, Method, Slack, MATCH_CONSISTENT, MATCH_DECISION, MATCH_HYPOTHESES,
    MATCH_SEQUENCE_TRAILING, MATCH_TAU,
};
use std::collections::BTreeSet;

/// Best recall over the thresholds whose precision is at least 0.9.
fn best_recall_at_09(e: &LoopEvaluation) -> f64 {
    e.pr.iter()
        .filter(|p| p.precision >= 0.9)
        .map(|p| p.recall)
        .fold(0.0, f64::max)
}

fn synthetic(density: f64, spec: &str) -> Frames {
    let config = SyntheticConfig {
        density,
        ..SyntheticConfig::default()
    };
    load_frames(
        &Source::Synthetic,
        spec.parse().unwrap(),
        &config,
        false,
        &|_, _| {},
    )
    .unwrap()
}

fn synthetic_evaluation(frames: &Frames, settings: &LoopSettings) -> LoopEvaluation {
    let truth = frames
        .world
        .as_ref()
        .unwrap()
        .ground_truth(settings.window)
        .outside_window(settings.window);
    evaluate(
        &run(&frames.descriptors, settings.clone()),
        &truth,
        settings.tau,
    )
}

#[test]
fn synthetic_world_defaults_accept_a_usable_operating_point() {
    let frames = synthetic(1.0, "thumb:8x6");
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
    let missed = |records: &[LoopRecord]| -> Vec<usize> {
        let found: BTreeSet<usize> = records
            .iter()
            .filter(|r| r.accepted && r.hypothesis.is_some_and(|h| truth.is_match(r.frame, h)))
            .map(|r| world.visit[r.frame])
            .collect();
        revisits.difference(&found).copied().collect()
    };
    // The explained test alone closes a loop on every revisit; the default's place floor
    // trades a few short revisits for precision (measured: 2 of the revisits missed).
    let explained = LoopSettings {
        decision: Decision::Explained,
        ..settings.clone()
    };
    let all = missed(&run(&frames.descriptors, explained));
    assert!(all.is_empty(), "revisits without a loop closure: {all:?}");
    let some = missed(&records);
    eprintln!(
        "default: {} of {} revisits missed: {some:?}",
        some.len(),
        revisits.len()
    );
    assert!(
        some.len() * 5 <= revisits.len(),
        "revisits without an accepted loop closure: {some:?} of {}",
        revisits.len()
    );
    let l1 = evaluate(&records, &truth, settings.tau);
    eprintln!("synthetic thumb:8x6 l1 {:?}", l1.metrics);
    assert!(l1.metrics.precision >= 0.85, "{:?}", l1.metrics);
    // The operating point is judged on the default descriptor (hog:64x48). Measured
    // (measured recent past, consistency, τ = 0.6): precision 0.905, recall 0.285, best recall
    // at P ≥ 0.9 0.190. On thumb:8x6 (above) the recall is 0.575 against a best of 0.865.
    let hog = synthetic(1.0, "hog:64x48");
    let operating = synthetic_evaluation(&hog, &settings);
    let best = best_recall_at_09(&operating);
    eprintln!(
        "synthetic hog:64x48 l1 {:?}, best recall at P >= 0.9 {best:.3}",
        operating.metrics
    );
    assert!(
        operating.metrics.precision >= 0.85,
        "{:?}",
        operating.metrics
    );
    assert!(
        operating.metrics.recall >= 0.7 * best,
        "{:?}",
        operating.metrics
    );
    let nn = synthetic_evaluation(
        &frames,
        &LoopSettings {
            method: Method::Nn,
            ..settings.clone()
        },
    );
    // Measured: l1 AP 0.891, recall@1 0.930.
    assert!(l1.metrics.average_precision > 0.83, "{:?}", l1.metrics);
    assert!(l1.metrics.average_precision > nn.metrics.average_precision + 0.1);
    assert!(l1.metrics.recall_at_1 > nn.metrics.recall_at_1);
}

#[test]
fn synthetic_world_average_precision_holds_at_two_and_four_times_the_frame_density() {
    let settings = LoopSettings::default();
    let base = synthetic_evaluation(&synthetic(1.0, "thumb:8x6"), &settings);
    for density in [2.0, 4.0] {
        let e = synthetic_evaluation(&synthetic(density, "thumb:8x6"), &settings);
        eprintln!(
            "density {density}: AP {:.3} (1x: {:.3})",
            e.metrics.average_precision, base.metrics.average_precision
        );
        // Measured: 0.891 at 1x, 0.938 at 2x, 0.947 at 4x.
        assert!(
            e.metrics.average_precision >= base.metrics.average_precision - 0.05,
            "density {density}: {:?}",
            e.metrics
        );
        // The default τ holds its meaning at the higher density too: it accepts loops, and
        // mostly right ones (measured at the defaults: precision 0.987 at 2x, 0.964 at 4x).
        if density == 2.0 {
            assert!(e.metrics.detections > 0, "{:?}", e.metrics);
            assert!(e.metrics.precision >= 0.8, "{:?}", e.metrics);
        }
    }
}

#[test]
fn adaptive_exclusion_keeps_a_standstill_out_of_the_candidates() {
    // Twenty distinct frames, then twenty near-copies of one view (the camera stands still).
    let mut seed = 7u64;
    let mut noise = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let still: Vec<f64> = (0..16).map(|_| noise()).collect();
    let mut descriptors: Vec<Vec<f64>> = (0..20)
        .map(|_| (0..16).map(|_| noise()).collect())
        .collect();
    for _ in 0..20 {
        descriptors.push(still.iter().map(|v| v + 0.01 * noise()).collect());
    }
    let fixed = LoopSettings {
        window: 5,
        exclusion: Exclusion::Fixed,
        ..Default::default()
    };
    let last = run(&descriptors, fixed.clone()).pop().unwrap();
    assert!(
        last.hypothesis.is_some_and(|h| h >= 20),
        "a fixed window proposes the standstill itself: {:?}",
        last.hypothesis
    );
    let adaptive = LoopSettings {
        exclusion: Exclusion::Adaptive,
        ..fixed
    };
    let mut detector = LoopDetector::new(adaptive, 16).unwrap();
    for d in &descriptors {
        let r = detector.process(d).unwrap();
        assert!(
            r.candidates.iter().all(|&c| c < 20),
            "frame {}: standstill frames proposed {:?}",
            r.frame,
            r.candidates
        );
    }
    assert!(
        detector.excluded() > 15,
        "{} frames kept out",
        detector.excluded()
    );
}

/// The frames of `source` with the default descriptor.
fn default_frames(source: &Source) -> Frames {
    load_frames(
        source,
        DescriptorSpec::default(),
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap()
}

/// Loop ground truth read from `path` (an image or a CSV of pairs) for `frames` frames, the
/// pairs inside the temporal window `window` left out.
fn loop_truth(path: &std::path::Path, frames: usize, window: usize) -> GroundTruth {
    path.display()
        .to_string()
        .parse::<GroundTruthSpec>()
        .unwrap()
        .load_loop(frames, None, window)
        .unwrap()
        .outside_window(window)
}

/// A robot that never returns must never be told it did: gardens-point's two walks (day_right
/// and day_left, 200 frames each, no place visited twice) accept no loop at the defaults.
#[test]
fn walks_that_never_return_accept_no_loop_at_the_defaults() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    for walk in ["reference", "query"] {
        let source = Source::Images(l1place::datasets::list_images(&root.join(walk)).unwrap());
        let frames = default_frames(&source);
        let records = run(&frames.descriptors, LoopSettings::default());
        let accepted: Vec<_> = (records.iter().filter(|r| r.accepted))
            .map(|r| (r.frame, r.hypothesis))
            .collect();
        assert!(accepted.is_empty(), "{walk}: false loops {accepted:?}");
    }
}

/// gardens-point-loop (one walk along a path, then the other side of it): at the defaults the
/// chain of consistent hypotheses (`chain_bonus`) lifts recall well above the same run without
/// it, keeps precision at 0.9 or more, and accepts no hypothesis inside the recent past.
#[test]
fn gardens_point_loop_chains_lift_recall_at_the_defaults() {
    let Some(root) = common::dataset("gardens-point-loop") else {
        return;
    };
    let source = Source::Images(l1place::datasets::list_images(&root.join("frames")).unwrap());
    let frames = default_frames(&source);
    let settings = LoopSettings::default();
    let truth = loop_truth(&root.join("gt_pairs.csv"), frames.len(), settings.window);
    let chained = run(&frames.descriptors, settings.clone());
    let plain = LoopSettings {
        chain_bonus: 0.0,
        ..settings.clone()
    };
    let with = evaluate(&chained, &truth, settings.tau).metrics;
    let without = evaluate(&run(&frames.descriptors, plain), &truth, settings.tau).metrics;
    eprintln!("gardens-point-loop chained {with:?}\nwithout {without:?}");
    // Measured: 14 accepted, precision 1.000, recall 0.070; without the chain 9, 1.000, 0.045.
    assert!(with.precision >= 0.9, "{with:?}");
    assert!(
        with.recall >= 1.3 * without.recall,
        "{with:?} against {without:?}"
    );
    for r in chained.iter().filter(|r| r.accepted) {
        let (h, w) = (
            r.hypothesis.unwrap(),
            r.recent_past.unwrap_or(settings.window),
        );
        assert!(
            h + w < r.frame,
            "frame {} accepted {h} inside its recent past {w}",
            r.frame
        );
    }
}

#[test]
fn rtabmap_corridor_l1_beats_nearest_neighbour() {
    let Some(folder) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = folder.join("ground_truth.bmp");
    let source = Source::Images(l1place::datasets::list_images(&folder).unwrap())
        .excluding(std::slice::from_ref(&gt));
    let frames = default_frames(&source);
    assert_eq!(frames.len(), 84);
    let settings = LoopSettings::default();
    let truth = loop_truth(&gt, frames.len(), settings.window);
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
    // Measured at the defaults (λ = 0.02 λ₀, τ = 0.6 on the concentrated decision, place-level
    // ranking, the better of K = 5 and L = 10 frames; all chosen on the synthetic world): l1
    // R@100P 0.932, AP 0.952, R@1 0.955. The operating point: 33 accepted, precision 0.879,
    // recall 0.659 (best recall at P ≥ 0.9: 0.932).
    let best = best_recall_at_09(&l1);
    assert!(l1.metrics.precision >= 0.8, "{:?}", l1.metrics);
    assert!(
        l1.metrics.recall >= 0.5 * best,
        "{:?} (best {best})",
        l1.metrics
    );
    assert!(l1.metrics.average_precision > nn.metrics.average_precision);
    assert!(l1.metrics.recall_at_100_precision > nn.metrics.recall_at_100_precision);
    assert!(l1.metrics.average_precision >= 0.8);
    // The target for the corridor, with every parameter chosen elsewhere.
    assert!(
        l1.metrics.recall_at_100_precision >= 0.6,
        "{:?}",
        l1.metrics
    );
    // K = 5 alone, with the sixth round's slacks: place-level evidence (the ±1 slack averaged,
    // not maximised) gathers a revisit whose coefficients spread over neighbouring frames:
    // measured R@100P 0.727, AP 0.898 (`max`: 0.455, 0.858).
    let settings = LoopSettings {
        long_sequence: 0,
        slack: Slack::Max,
        ..settings
    };
    let place = LoopSettings {
        slack: Slack::Place,
        ..settings.clone()
    };
    let place = evaluate(&run(&frames.descriptors, place), &truth, settings.tau);
    let max = evaluate(
        &run(&frames.descriptors, settings.clone()),
        &truth,
        settings.tau,
    );
    eprintln!("rtabmap-corridor l1, place slack {:?}", place.metrics);
    assert!(
        place.metrics.recall_at_100_precision >= 0.6,
        "{:?}",
        place.metrics
    );
    assert!(place.metrics.average_precision >= max.metrics.average_precision);
    // Ranked as `place`, decided as `max`: measured 31 accepted, precision 0.871, recall 0.614.
    let ranked = LoopSettings {
        slack: Slack::PlaceRank,
        ..settings.clone()
    };
    let ranked = evaluate(&run(&frames.descriptors, ranked), &truth, settings.tau);
    assert!(ranked.metrics.precision >= 0.8, "{:?}", ranked.metrics);
    assert!(
        ranked.metrics.recall >= 0.5 * best_recall_at_09(&ranked),
        "{:?}",
        ranked.metrics
    );
    assert!(ranked.metrics.recall_at_100_precision >= 0.6);
    // The longer line lifts the ranking further than place-level evidence alone: measured AP
    // 0.952 against 0.898.
    assert!(l1.metrics.average_precision > place.metrics.average_precision);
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
    for place_share in [-0.1, 1.5, f64::NAN] {
        let settings = LoopSettings {
            place_share,
            ..Default::default()
        };
        assert!(matches!(
            LoopDetector::new(settings, 4),
            Err(LoopError::InvalidSetting {
                name: "place_share",
                ..
            })
        ));
    }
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

#[test]
fn the_explained_decision_continues_identically_from_a_state() {
    // The sequence score's decision reads the explained shares of the last K frames: the state
    // carries them, so a restored detector accepts exactly what an uninterrupted one does.
    let frames = synthetic(1.0, "thumb:8x6");
    let settings = LoopSettings::default();
    let mut straight = LoopDetector::new(settings.clone(), frames.dimension).unwrap();
    let mut first = LoopDetector::new(settings.clone(), frames.dimension).unwrap();
    let (head, tail) = frames.descriptors.split_at(150);
    for d in head {
        straight.process(d).unwrap();
        first.process(d).unwrap();
    }
    let mut resumed = LoopDetector::from_state(settings, first.state()).unwrap();
    let mut accepted = 0;
    for d in tail {
        // The same decisions; the numbers up to rounding (the restored solver has no previous
        // support to seed its working set, so its path may take other breakpoints).
        let a = straight.process(d).unwrap();
        let b = resumed.process(d).unwrap();
        let frame = a.frame;
        assert_eq!(
            (a.hypothesis, a.accepted, &a.candidates, a.status),
            (b.hypothesis, b.accepted, &b.candidates, b.status),
            "frame {frame}"
        );
        for (x, y) in [
            (a.score, b.score),
            (a.threshold, b.threshold),
            (a.innovation_share, b.innovation_share),
        ] {
            assert!((x - y).abs() < 1e-12, "frame {frame}: {x} vs {y}");
        }
        accepted += usize::from(a.accepted);
    }
    assert!(accepted > 0);
}

#[test]
fn the_explained_decision_scales_tau_by_the_explained_share() {
    // Under the explained decision the threshold is τ times the mean explained share of the
    // frames summed, so it lies in (0, τ] and is below τ whenever the map leaves something
    // unexplained; the plain decision compares with τ itself. Both accept exactly when the
    // score reaches the threshold.
    // (The `max` slack and K alone: a threshold of τ·ē itself.)
    let frames = synthetic(1.0, "thumb:8x6");
    // (Without the consistency test, which refuses some of what the threshold passes, without
    // the chain, which lowers the threshold of a chained hypothesis, and with the share read
    // as is: read above chance it raises the threshold on a small map, tests/loop_chance.rs.)
    let single = LoopSettings {
        slack: Slack::Max,
        long_sequence: 0,
        decision: Decision::Explained,
        consistent: false,
        chain_bonus: 0.0,
        chance_width: 0.0,
        ..Default::default()
    };
    let explained = run(&frames.descriptors, single.clone());
    let plain = run(
        &frames.descriptors,
        LoopSettings {
            decision: Decision::Score,
            ..single
        },
    );
    let tau = LoopSettings::default().tau;
    let mut lowered = 0;
    for (e, p) in explained.iter().zip(&plain) {
        assert_eq!(e.hypothesis, p.hypothesis);
        assert!(e.threshold <= tau + 1e-12 && e.threshold >= 0.0, "{e:?}");
        // score·τ/score: τ to rounding (the score's last bits decide which side).
        assert!((p.threshold - tau).abs() <= 1e-12 * tau, "{p:?}");
        assert_eq!(
            p.accepted,
            p.hypothesis.is_some() && p.score >= tau && p.score > 0.0
        );
        assert_eq!(
            e.accepted,
            e.hypothesis.is_some() && e.score >= e.threshold && e.score > 0.0
        );
        lowered += usize::from(e.threshold < tau - 1e-9);
    }
    assert!(
        lowered > explained.len() / 2,
        "{lowered} of {}",
        explained.len()
    );
    let (a, b) = (
        explained.iter().filter(|r| r.accepted).count(),
        plain.iter().filter(|r| r.accepted).count(),
    );
    assert!(a > b, "explained accepts {a}, plain {b}");
}

#[test]
fn match_sums_twenty_frames_and_loops_five_unless_told() {
    // K was chosen per command: 5 for loops (rtabmap-corridor), 20 for match (Nordland); an
    // explicit --sequence wins in both.
    let dir = tempfile::tempdir().unwrap();
    let sequence_of = |args: &[&str]| -> serde_json::Value {
        let out = dir.path().join(format!("run{}", args.len()));
        let mut all = args.to_vec();
        all.extend([
            "--descriptor",
            "thumb:8x6",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        let (ok, stdout, stderr) = common::l1place(&all);
        assert!(ok, "{stderr}");
        let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        summary["parameters"].clone()
    };
    let pair = ["--reference", "synthetic", "--query", "synthetic"];
    assert_eq!(sequence_of(&["loops", "synthetic"])["sequence"], 5);
    let matched = sequence_of(&[&["match"][..], &pair].concat());
    assert_eq!(matched["sequence"], 20);
    // The decision too: explained at τ 0.6 for loops, the margin at τ 0.45 (l1) for match.
    let looped = sequence_of(&["loops", "synthetic"]);
    assert_eq!(
        (&looped["decision"], &looped["tau"]),
        (&"explained".into(), &0.6.into())
    );
    assert_eq!(
        (&matched["decision"], &matched["tau"]),
        (&"margin".into(), &0.45.into())
    );
    assert_eq!(looped["hypotheses"], "supported");
    assert_eq!(matched["hypotheses"], "all");
    // Whitening is opt-in for both.
    assert_eq!(
        (&looped["center"], &matched["center"]),
        (&false.into(), &false.into())
    );
    // The ranking: place-level, the better of 5 and 10 frames for loops; match keeps the `max`
    // slack and its K alone.
    assert_eq!(
        (&looped["slack"], &looped["long_sequence"]),
        (&"place_rank".into(), &10.into())
    );
    assert_eq!(
        (&matched["slack"], &matched["long_sequence"]),
        (&"max".into(), &0.into())
    );
    let told = [
        &["match"][..],
        &pair,
        &["--sequence", "3", "--decision", "score"],
    ]
    .concat();
    let told = sequence_of(&told);
    assert_eq!(
        (&told["sequence"], &told["decision"]),
        (&3.into(), &"score".into())
    );
}

/// The synthetic world as a `match` pair: the first visit of every place (of the first
/// `mapped` places visited) is the reference, the revisits are the queries; a query matches
/// the references whose pose is within the world's radius.
fn synthetic_pair(mapped: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, GroundTruth) {
    let frames = synthetic(1.0, "thumb:8x6");
    let world = frames.world.as_ref().unwrap();
    let mut first_visit = vec![usize::MAX; world.types_of_places.len()];
    for (&place, &visit) in world.place.iter().zip(&world.visit) {
        first_visit[place] = first_visit[place].min(visit);
    }
    let (mut reference, mut query, mut at) = (Vec::new(), Vec::new(), (Vec::new(), Vec::new()));
    for (f, d) in frames.descriptors.iter().enumerate() {
        if world.visit[f] == first_visit[world.place[f]] {
            if world.visit[f] < mapped {
                reference.push(d.clone());
                at.0.push(world.poses[f]);
            }
        } else {
            query.push(d.clone());
            at.1.push(world.poses[f]);
        }
    }
    let radius = world.radius;
    let pairs = at.1.iter().enumerate().flat_map(|(q, a)| {
        let references = &at.0;
        (0..references.len())
            .filter(move |&r| (a[0] - references[r][0]).hypot(a[1] - references[r][1]) <= radius)
            .map(move |r| (q, r))
    });
    let truth = GroundTruth::from_pairs(Setting::Match, query.len(), reference.len(), pairs);
    (reference, query, truth)
}

fn match_records(reference: &[Vec<f64>], query: &[Vec<f64>]) -> Vec<LoopRecord> {
    let settings = LoopSettings {
        sequence: MATCH_SEQUENCE_TRAILING,
        tau: MATCH_TAU,
        decision: MATCH_DECISION,
        hypotheses: MATCH_HYPOTHESES,
        consistent: MATCH_CONSISTENT,
        backward: false,
        ..LoopSettings::default()
    };
    let mut detector = LoopDetector::new(settings, reference[0].len()).unwrap();
    for r in reference {
        detector.insert_reference(r).unwrap();
    }
    detector.locate_batch(query, |_| {}).unwrap()
}

/// `match`'s default decision (chosen on Nordland) gives a usable operating point on the
/// synthetic world's laps, a set it was not chosen on.
#[test]
fn match_defaults_accept_a_usable_operating_point_on_the_synthetic_laps() {
    let (reference, query, truth) = synthetic_pair(usize::MAX);
    let records = match_records(&reference, &query);
    let e = evaluate(&records, &truth, MATCH_TAU);
    let m = &e.metrics;
    assert!(m.detections > 0, "nothing accepted");
    assert!(m.precision >= 0.8, "precision {}", m.precision);
    assert!(
        m.recall >= 0.5 * best_recall_at_09(&e),
        "recall {}",
        m.recall
    );
}

/// The margin decision is what it says: a record is accepted exactly when its score beats
/// the threshold it carries, and a larger τ never accepts more (the accepted sets are nested).
#[test]
fn the_margin_decision_is_monotone_in_tau() {
    let (reference, query, _) = synthetic_pair(usize::MAX);
    let at = |tau: f64| -> Vec<LoopRecord> {
        let settings = LoopSettings {
            sequence: MATCH_SEQUENCE_TRAILING,
            tau,
            decision: MATCH_DECISION,
            hypotheses: MATCH_HYPOTHESES,
            consistent: MATCH_CONSISTENT,
            backward: false,
            ..LoopSettings::default()
        };
        let mut detector = LoopDetector::new(settings, reference[0].len()).unwrap();
        for r in &reference {
            detector.insert_reference(r).unwrap();
        }
        detector.locate_batch(&query, |_| {}).unwrap()
    };
    let runs: Vec<Vec<LoopRecord>> = [0.2, MATCH_TAU, 0.7].into_iter().map(at).collect();
    for run in &runs {
        for r in run {
            assert_eq!(
                r.accepted,
                r.score > 0.0 && r.score >= r.threshold,
                "frame {}",
                r.frame
            );
        }
    }
    let count = |run: &[LoopRecord]| run.iter().filter(|r| r.accepted).count();
    assert!(count(&runs[2]) > 0 && count(&runs[2]) < count(&runs[0]));
    for pair in runs.windows(2) {
        for (loose, strict) in pair[0].iter().zip(&pair[1]) {
            assert_eq!(loose.hypothesis, strict.hypothesis);
            assert!(loose.accepted || !strict.accepted, "frame {}", loose.frame);
        }
    }
}

/// `locate_batch` (frames solved in parallel) gives the records of `locate` called frame by
/// frame, and the same records whatever the number of threads.
#[test]
fn batched_location_matches_frame_by_frame_location() {
    let frames = synthetic(1.0, "thumb:8x6");
    let (reference, query) = frames.descriptors.split_at(300);
    let query = &query[..query.len().min(600)];
    let settings = LoopSettings {
        sequence: 5,
        ..Default::default()
    };
    let detector = || {
        let mut d = LoopDetector::new(settings.clone(), frames.dimension).unwrap();
        for r in reference {
            d.insert_reference(r).unwrap();
        }
        d
    };
    let mut one_by_one = detector();
    let straight: Vec<LoopRecord> = query
        .iter()
        .map(|q| one_by_one.locate(q).unwrap())
        .collect();
    let batched = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut told = 0;
        let records = pool
            .install(|| detector().locate_batch(query, |k| told += k))
            .unwrap();
        assert_eq!(told, query.len());
        records
    };
    let single = batched(1);
    let triple = batched(3);
    assert_eq!(single.len(), straight.len());
    for ((a, b), c) in straight.iter().zip(&single).zip(&triple) {
        assert_eq!(a.frame, b.frame);
        assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
        assert!((a.score - b.score).abs() < 1e-9, "frame {}", a.frame);
        assert_eq!(b.hypothesis, c.hypothesis, "frame {}", b.frame);
        assert_eq!(b.score, c.score, "frame {}", b.frame);
        assert_eq!(b.accepted, c.accepted);
    }
}

#[test]
fn place_rank_ranks_as_place_and_decides_as_max() {
    let frames = synthetic(1.0, "thumb:8x6");
    // (Without the consistency test and the chain: the slacks' previous hypotheses differ.)
    let with = |slack| LoopSettings {
        slack,
        consistent: false,
        chain_bonus: 0.0,
        ..LoopSettings::default()
    };
    let place = run(&frames.descriptors, with(Slack::Place));
    let max = run(&frames.descriptors, with(Slack::Max));
    let ranked = run(&frames.descriptors, with(Slack::PlaceRank));
    let mut same_line = 0;
    for ((p, m), r) in place.iter().zip(&max).zip(&ranked) {
        // The ranking (hypothesis and score) is place-level evidence's.
        assert_eq!(
            (r.hypothesis, r.score),
            (p.hypothesis, p.score),
            "frame {}",
            r.frame
        );
        // Where both slacks pick the same column, the line's `max` score decides.
        if r.hypothesis == m.hypothesis && m.score > 0.0 {
            same_line += 1;
            assert_eq!(r.accepted, m.accepted, "frame {}", r.frame);
        }
    }
    assert!(
        same_line > 100,
        "only {same_line} frames share a hypothesis"
    );
    let accepted = ranked.iter().filter(|r| r.accepted).count();
    assert!(accepted > 50, "place-rank accepted {accepted}");
}

#[test]
fn the_longer_line_only_adds_to_the_shorter() {
    // Each column scores the better of its K- and L-frame means, so a frame's score is the
    // better of the two runs' scores; where the hypothesis is the same, what K alone accepts
    // is accepted with both lengths (the test passes over either).
    // (The explained test, which passes over either length; the concentrated decision adds a
    // place share read on the line that passes best.)
    let frames = synthetic(2.0, "thumb:8x6");
    let with = |sequence, long_sequence| LoopSettings {
        sequence,
        long_sequence,
        slack: Slack::Max,
        decision: Decision::Explained,
        ..LoopSettings::default()
    };
    let short = run(&frames.descriptors, with(5, 0));
    let long = run(&frames.descriptors, with(10, 0));
    let both = run(&frames.descriptors, with(5, 10));
    let (mut same, mut gained) = (0, 0);
    for ((s, l), b) in short.iter().zip(&long).zip(&both) {
        assert_eq!(b.score, s.score.max(l.score), "frame {}", b.frame);
        if b.hypothesis == s.hypothesis {
            same += 1;
            assert!(!s.accepted || b.accepted, "frame {}", b.frame);
            gained += usize::from(b.accepted && !s.accepted);
        }
    }
    assert!(same > frames.len() / 2, "{same} of {}", frames.len());
    assert!(gained > 0);
    // K = 1 stays single-image recognition whatever L is.
    let single = run(&frames.descriptors, with(1, 0));
    let told = run(&frames.descriptors, with(1, 10));
    for (a, b) in single.iter().zip(&told) {
        assert_eq!(
            (a.hypothesis, a.score, a.threshold, a.accepted),
            (b.hypothesis, b.score, b.threshold, b.accepted)
        );
    }
}

#[test]
fn the_concentrated_decision_is_the_explained_test_with_a_place_floor() {
    // The same ranking and threshold as `explained`; it accepts a subset of what `explained`
    // accepts (all of it with a floor of 0), and what it drops is mostly wrong, so precision
    // does not fall (measured on the default world: 146 accepted at precision 0.973 against
    // 124 at 0.984). The baseline's dense cosines keep `explained`'s test.
    let frames = synthetic(1.0, "thumb:8x6");
    let truth = frames
        .world
        .as_ref()
        .unwrap()
        .ground_truth(LoopSettings::default().window)
        .outside_window(LoopSettings::default().window);
    // (Without the chain: a hypothesis the place share refuses breaks its chain.)
    let with = |decision, place_share, method| LoopSettings {
        decision,
        place_share,
        method,
        chain_bonus: 0.0,
        ..LoopSettings::default()
    };
    let explained = run(
        &frames.descriptors,
        with(Decision::Explained, 0.3, Method::L1),
    );
    let concentrated = run(
        &frames.descriptors,
        with(Decision::Concentrated, 0.3, Method::L1),
    );
    let floorless = run(
        &frames.descriptors,
        with(Decision::Concentrated, 0.0, Method::L1),
    );
    let mut dropped = 0;
    for ((e, c), f) in explained.iter().zip(&concentrated).zip(&floorless) {
        assert_eq!(
            (e.hypothesis, e.score, e.threshold),
            (c.hypothesis, c.score, c.threshold),
            "frame {}",
            e.frame
        );
        assert!(!c.accepted || e.accepted, "frame {}", e.frame);
        assert_eq!(f.accepted, e.accepted, "frame {}", e.frame);
        dropped += usize::from(e.accepted && !c.accepted);
    }
    assert!(dropped > 0);
    let tau = LoopSettings::default().tau;
    let (e, c) = (
        evaluate(&explained, &truth, tau).metrics,
        evaluate(&concentrated, &truth, tau).metrics,
    );
    assert!(c.precision >= e.precision, "{c:?} against {e:?}");
    let nn = |decision| run(&frames.descriptors, with(decision, 0.3, Method::Nn));
    let (a, b) = (nn(Decision::Explained), nn(Decision::Concentrated));
    assert!(a.iter().zip(&b).all(|(a, b)| a.accepted == b.accepted));
}

#[test]
fn the_default_decision_holds_on_a_world_nobody_chose_on() {
    // Seed 8 at density 2 is one of the 12 held-out worlds of the eighth round (nothing was
    // chosen on seeds 5-8). Measured with the default (explained, measured recent past,
    // consistency): 411 accepted, precision 0.847, recall 0.916 (best recall at P >= 0.9
    // 0.918); the concentrated decision adds precision here (it refuses every loop on
    // Nordland, which is why it is no longer the default).
    let config = SyntheticConfig {
        density: 2.0,
        seed: 8,
        ..SyntheticConfig::default()
    };
    let frames = load_frames(
        &Source::Synthetic,
        "thumb:8x6".parse().unwrap(),
        &config,
        false,
        &|_, _| {},
    )
    .unwrap();
    let settings = LoopSettings::default();
    let e = synthetic_evaluation(&frames, &settings);
    let best = best_recall_at_09(&e);
    eprintln!("seed 8, density 2: {:?}, best {best:.3}", e.metrics);
    assert!(e.metrics.precision >= 0.8, "{:?}", e.metrics);
    assert!(
        e.metrics.recall >= 0.7 * best,
        "{:?} (best {best})",
        e.metrics
    );
    let concentrated = LoopSettings {
        decision: Decision::Concentrated,
        ..settings
    };
    let c = synthetic_evaluation(&frames, &concentrated);
    eprintln!("seed 8, density 2, concentrated: {:?}", c.metrics);
    assert!(c.metrics.precision > e.metrics.precision);
}

/// Whitening removes exactly what every descriptor shares: with descriptors of one norm in a
/// subspace, a constant offset outside it (added to every descriptor, and so to the map's
/// mean) changes no decision and no score, where the unwhitened detector's change; and the
/// whitened run still ranks the synthetic world (AP 0.891 measured, floor 0.8).
#[test]
fn whitening_ignores_a_constant_offset_on_every_descriptor() {
    let frames = synthetic(1.0, "thumb:8x6");
    // Unit descriptors with one more coordinate, set to `offset` on every frame.
    let embedded = |offset: f64| -> Vec<Vec<f64>> {
        frames
            .descriptors
            .iter()
            .map(|d| {
                let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                let mut v: Vec<f64> = d.iter().map(|x| x / norm).collect();
                v.push(offset);
                v
            })
            .collect()
    };
    let whitened = LoopSettings {
        center: true,
        ..LoopSettings::default()
    };
    let plain = run(&embedded(0.0), whitened.clone());
    let shifted = run(&embedded(2.0), whitened.clone());
    for (a, b) in plain.iter().zip(&shifted) {
        assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
        assert_eq!(a.accepted, b.accepted, "frame {}", a.frame);
        assert!((a.score - b.score).abs() <= 1e-9, "frame {}", a.frame);
    }
    let raw_plain = run(&embedded(0.0), LoopSettings::default());
    let raw_shifted = run(&embedded(2.0), LoopSettings::default());
    let moved = raw_plain
        .iter()
        .zip(&raw_shifted)
        .filter(|(a, b)| a.accepted != b.accepted || (a.score - b.score).abs() > 1e-3)
        .count();
    assert!(moved > 0, "the offset must matter without whitening");
    let truth = frames
        .world
        .as_ref()
        .unwrap()
        .ground_truth(whitened.window)
        .outside_window(whitened.window);
    let ap = evaluate(&plain, &truth, whitened.tau)
        .metrics
        .average_precision;
    assert!(ap >= 0.8, "whitened AP {ap:.3}");
}

/// The whitened detector answers the same through the batch entry point as frame by frame.
#[test]
fn whitened_batches_match_process() {
    let frames = synthetic(1.0, "thumb:8x6");
    let settings = LoopSettings {
        center: true,
        ..LoopSettings::default()
    };
    // Solve times differ from run to run; everything else must not.
    let timeless = |records: Vec<LoopRecord>| -> Vec<LoopRecord> {
        records
            .into_iter()
            .map(|mut r| {
                r.solve_seconds = 0.0;
                r
            })
            .collect()
    };
    let one_by_one = timeless(run(&frames.descriptors[..200], settings.clone()));
    let mut detector = LoopDetector::new(settings, frames.dimension).unwrap();
    let all = detector
        .process_batch(&frames.descriptors[..200], |_| {})
        .unwrap();
    assert_eq!(one_by_one, timeless(all));
}

/// `--center` reaches the detector through the CLI: the summary names it and the whitened run
/// ranks the synthetic world as the library's does (AP 0.891 measured, floor 0.8).
#[test]
fn the_cli_whitens_when_told() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (ok, stdout, stderr) = common::l1place(&[
        "loops",
        "synthetic",
        "--descriptor",
        "thumb:8x6",
        "--center",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["parameters"]["center"], true);
    let ap = summary["methods"]["l1"]["average_precision"]
        .as_f64()
        .unwrap();
    assert!(ap >= 0.8, "whitened AP {ap:.3}");
}

/// Each record's `tau_limit` does not depend on τ, and a run at any τ accepts exactly the
/// records whose limit reaches it: a sweep over the limits (pr.csv) is what `--tau` gives.
#[test]
fn tau_limit_is_the_largest_tau_that_accepts() {
    let frames = synthetic(1.0, "thumb:8x6");
    let at = |decision: Decision, tau: f64| {
        let settings = LoopSettings {
            decision,
            tau,
            ..LoopSettings::default()
        };
        run(&frames.descriptors, settings)
    };
    for decision in [
        Decision::Concentrated,
        Decision::Explained,
        Decision::Margin,
    ] {
        let base = at(decision, 0.6);
        let limited = base.iter().filter(|r| r.tau_limit.is_some()).count();
        assert!(limited > 50, "{decision:?}: {limited} records with a limit");
        for tau in [0.0, 0.3, 0.45, 0.75] {
            let other = at(decision, tau);
            for (a, b) in base.iter().zip(&other) {
                assert_eq!(a.tau_limit, b.tau_limit, "{decision:?} frame {}", a.frame);
                assert_eq!(
                    b.accepted,
                    a.tau_limit.is_some_and(|t| t >= tau),
                    "{decision:?} τ {tau} frame {}",
                    a.frame
                );
            }
        }
    }
}

/// A hypothesis or candidate inside its frame's recent past is no hit: with every frame's
/// answer its predecessor (a ground-truth pair, inside a recent past of 5) and one real loop
/// elsewhere, no recall exceeds 1 and no answer counts as correct.
#[test]
fn answers_inside_the_recent_past_are_no_hits() {
    let frames = synthetic(1.0, "thumb:8x6");
    let mut records = run(&frames.descriptors[..40], LoopSettings::default());
    for r in records.iter_mut().skip(1) {
        r.hypothesis = Some(r.frame - 1);
        r.candidates = vec![r.frame - 1];
        r.recent_past = Some(5);
    }
    let pairs = (1..40).map(|i| (i, i - 1)).chain([(30, 2)]);
    let truth = GroundTruth::from_pairs(Setting::Loop, 40, 40, pairs);
    let e = evaluate(&records, &truth, 0.0);
    assert!(
        e.detections.iter().all(|d| !d.correct),
        "an answer in the recent past counted"
    );
    assert_eq!(e.metrics.recall_at_1, 0.0);
    assert!(e.recall_at_5 <= 1.0 && e.recall_at_10 <= 1.0);
}
