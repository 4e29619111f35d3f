//! Evaluation metrics, CSV output and PNG plots, checked against hand-computed cases.
//!
//! Set `L1PLACE_KEEP_PLOTS=DIR` to keep the rendered sample plots in DIR for inspection.

use std::path::{Path, PathBuf};

use l1place::eval::csv::{write_confusion_csv, write_csv, write_pr_csv};
use l1place::eval::plots::{
    plot_confusion, plot_lines, plot_pr_curves, plot_pr_operating, plot_scatter,
    plot_sparsity_pattern, plot_trajectory, PLOT_SIZE,
};
use l1place::eval::{
    average_precision, pr_curve, precision_recall_at, recall_at_1, recall_at_full_precision,
    recall_at_n, ConfusionMatrix, Detection, EvalError, LoopMetrics, PrPoint,
};

const EPS: f64 = 1e-12;

fn det(query: usize, score: f64, correct: bool) -> Detection {
    Detection {
        query,
        hypothesis: Some(query + 100),
        score,
        correct,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < EPS
}

/// Scores [0.9 T, 0.8 F, 0.7 T, 0.6 T, 0.5 F] with 4 positives.
fn five() -> Vec<Detection> {
    vec![
        det(4, 0.6, true),
        det(0, 0.9, true),
        det(2, 0.7, true),
        det(1, 0.8, false),
        det(3, 0.5, false),
    ]
}

#[test]
fn pr_curve_has_one_point_per_score_best_first() {
    // cumulative (tp, accepted): (1,1) (1,2) (2,3) (3,4) (3,5); recall = tp / 4.
    let curve = pr_curve(&five(), 4);
    let expected = [
        (0.9, 1.0, 0.25),
        (0.8, 0.5, 0.25),
        (0.7, 2.0 / 3.0, 0.5),
        (0.6, 0.75, 0.75),
        (0.5, 0.6, 0.75),
    ];
    assert_eq!(curve.len(), expected.len());
    for (p, &(t, precision, recall)) in curve.iter().zip(&expected) {
        assert!(close(p.threshold, t), "{p:?}");
        assert!(close(p.precision, precision), "{p:?}");
        assert!(close(p.recall, recall), "{p:?}");
    }
}

#[test]
fn average_precision_is_mean_precision_at_true_positives() {
    // AP = (1/1 + 2/3 + 3/4) / 4 = 29/48.
    assert!(close(average_precision(&five(), 4), 29.0 / 48.0));
}

#[test]
fn recall_at_full_precision_stops_at_first_false_positive() {
    // Only the 0.9 point has precision 1: recall 1/4.
    assert!(close(recall_at_full_precision(&five(), 4), 0.25));
}

#[test]
fn recall_at_1_ignores_threshold() {
    // 3 correct hypotheses out of 4 positives.
    assert!(close(recall_at_1(&five(), 4), 0.75));
}

#[test]
fn precision_recall_at_fixed_threshold() {
    // τ = 0.65 accepts 0.9 T, 0.8 F, 0.7 T: precision 2/3, recall 2/4.
    let at = precision_recall_at(&five(), 4, 0.65);
    assert_eq!((at.detections, at.true_positives), (3, 2));
    assert!(close(at.precision, 2.0 / 3.0) && close(at.recall, 0.5));
    // τ = 0.6 accepts the score equal to it (score ≥ τ): 3 of 4 correct.
    let at = precision_recall_at(&five(), 4, 0.6);
    assert_eq!((at.detections, at.true_positives), (4, 3));
    // Nothing accepted: precision is 1 by convention, recall 0.
    let at = precision_recall_at(&five(), 4, 0.95);
    assert_eq!(at.detections, 0);
    assert!(close(at.precision, 1.0) && close(at.recall, 0.0));
}

#[test]
fn loop_metrics_bundle_the_summary_fields() {
    let m = LoopMetrics::from_detections(10, 4, &five(), 0.65);
    assert_eq!((m.frames, m.frames_with_loop, m.detections), (10, 4, 3));
    assert!(close(m.precision, 2.0 / 3.0) && close(m.recall, 0.5));
    assert!(close(m.recall_at_100_precision, 0.25));
    assert!(close(m.average_precision, 29.0 / 48.0));
    assert!(close(m.recall_at_1, 0.75));
    let json = serde_json::to_value(m).unwrap();
    let mut keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "average_precision",
            "detections",
            "frames",
            "frames_with_loop",
            "precision",
            "recall",
            "recall_at_1",
            "recall_at_100_precision"
        ]
    );
}

#[test]
fn tied_scores_enter_together_whatever_their_order() {
    // [0.9 T, 0.8 T, 0.8 F, 0.5 T], 3 positives. Groups: 0.9 → (1,1); 0.8 → (2,3); 0.5 → (3,4).
    // AP = (1·1 + 1·2/3 + 1·3/4) / 3 = 29/36; recall@100%P = 1/3.
    let a = vec![
        det(0, 0.9, true),
        det(1, 0.8, true),
        det(2, 0.8, false),
        det(3, 0.5, true),
    ];
    let mut b = a.clone();
    b.swap(1, 2);
    for d in [&a, &b] {
        let curve = pr_curve(d, 3);
        assert_eq!(curve.len(), 3);
        assert!(close(curve[1].threshold, 0.8));
        assert!(close(curve[1].precision, 2.0 / 3.0) && close(curve[1].recall, 2.0 / 3.0));
        assert!(close(average_precision(d, 3), 29.0 / 36.0));
        assert!(close(recall_at_full_precision(d, 3), 1.0 / 3.0));
    }
    // A tie at the top holding a wrong hypothesis: never 100 % precision.
    let top = [det(0, 0.9, true), det(1, 0.9, false)];
    assert_eq!(pr_curve(&top, 2).len(), 1);
    assert_eq!(recall_at_full_precision(&top, 2), 0.0);
}

#[test]
fn all_wrong_gives_zero() {
    let d = [det(0, 0.9, false), det(1, 0.5, false)];
    assert_eq!(recall_at_full_precision(&d, 2), 0.0);
    assert_eq!(average_precision(&d, 2), 0.0);
    assert_eq!(recall_at_1(&d, 2), 0.0);
}

#[test]
fn no_detections_and_no_positives_are_zero_not_nan() {
    assert!(pr_curve(&[], 5).is_empty());
    assert_eq!(average_precision(&[], 5), 0.0);
    assert_eq!(recall_at_full_precision(&[], 5), 0.0);
    assert_eq!(recall_at_1(&[], 0), 0.0);
    let m = LoopMetrics::from_detections(0, 0, &[], 0.99);
    assert_eq!(m.detections, 0);
    assert_eq!(
        (m.precision, m.recall, m.average_precision),
        (1.0, 0.0, 0.0)
    );
    // Correct detections but zero positives (inconsistent input): still finite.
    assert_eq!(average_precision(&five(), 0), 0.0);
    assert_eq!(pr_curve(&five(), 0)[0].recall, 0.0);
}

#[test]
fn detections_without_hypothesis_or_with_nan_score_are_never_accepted() {
    let mut d = five();
    d.push(Detection {
        query: 7,
        hypothesis: None,
        score: 2.0,
        correct: false,
    });
    d.push(det(8, f64::NAN, false));
    assert_eq!(pr_curve(&d, 4), pr_curve(&five(), 4));
    assert_eq!(precision_recall_at(&d, 4, 0.0).detections, 5);
}

#[test]
fn recall_at_n_on_three_queries() {
    // q0: [2, 5, 7], match {2} → hit at rank 1.
    // q1: [1, 3],    match {9} → never.
    // q2: [4, 8, 6], match {6} → hit at rank 3.
    let ranked = vec![vec![2, 5, 7], vec![1, 3], vec![4, 8, 6]];
    let gt = [vec![2], vec![9], vec![6]];
    let is_match = |q: usize, c: usize| gt[q].contains(&c);
    assert!(close(recall_at_n(&ranked, is_match, 3, 1), 1.0 / 3.0));
    assert!(close(recall_at_n(&ranked, is_match, 3, 2), 1.0 / 3.0));
    assert!(close(recall_at_n(&ranked, is_match, 3, 3), 2.0 / 3.0));
    assert!(close(recall_at_n(&ranked, is_match, 3, 10), 2.0 / 3.0));
    assert_eq!(recall_at_n(&ranked, is_match, 3, 0), 0.0);
    assert_eq!(recall_at_n(&ranked, is_match, 0, 5), 0.0);
}

/// 4 classes: class 0: 7 right, 1 as class 1; class 1: 1 right, 1 undecided;
/// class 2: 2 as class 0; class 3: no samples.
fn unbalanced() -> ConfusionMatrix {
    let mut pairs = vec![(0, Some(0)); 7];
    pairs.extend([
        (0, Some(1)),
        (1, Some(1)),
        (1, None),
        (2, Some(0)),
        (2, Some(0)),
    ]);
    ConfusionMatrix::from_pairs(4, pairs).unwrap()
}

#[test]
fn confusion_accuracy_differs_from_mean_class_accuracy() {
    let m = unbalanced();
    assert_eq!(m.total(), 12);
    assert_eq!(m.counts()[0], vec![7, 1, 0, 0, 0]);
    assert_eq!(m.counts()[1], vec![0, 1, 0, 0, 1]);
    // accuracy = (7 + 1 + 0) / 12 = 2/3.
    assert!(close(m.accuracy(), 2.0 / 3.0));
    // per class 7/8, 1/2, 0/2; class 3 has no samples and is left out: mean = 1.375 / 3.
    assert!(close(m.mean_class_accuracy(), 1.375 / 3.0));
    // 1 undecided out of 12.
    assert!(close(m.no_decision_rate(), 1.0 / 12.0));
    let names: Vec<String> = ["corridor", "office", "kitchen", "lab"]
        .map(String::from)
        .to_vec();
    let s = m.summary(&names).unwrap();
    let json = serde_json::to_value(&s).unwrap();
    for key in [
        "accuracy",
        "mean_class_accuracy",
        "no_decision_rate",
        "confusion",
        "classes",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
    assert!(matches!(
        m.summary(&names[..2]),
        Err(EvalError::DimensionMismatch { .. })
    ));
}

#[test]
fn confusion_rejects_out_of_range_classes_and_empty_is_zero() {
    let mut m = ConfusionMatrix::new(2);
    assert!(matches!(
        m.add(2, Some(0)),
        Err(EvalError::ClassOutOfRange {
            index: 2,
            classes: 2
        })
    ));
    assert!(m.add(0, Some(5)).is_err());
    assert_eq!(m.total(), 0);
    assert_eq!(
        (m.accuracy(), m.mean_class_accuracy(), m.no_decision_rate()),
        (0.0, 0.0, 0.0)
    );
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn pr_csv_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pr.csv");
    let curve = pr_curve(&five(), 4);
    write_pr_csv(&path, &curve).unwrap();
    let text = read(&path);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("threshold,precision,recall"));
    let back: Vec<PrPoint> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            PrPoint {
                threshold: v[0],
                precision: v[1],
                recall: v[2],
            }
        })
        .collect();
    assert_eq!(back, curve);
}

#[test]
fn csv_quotes_fields_that_need_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rows.csv");
    let rows = vec![vec![
        "a,b".to_string(),
        "say \"hi\"".to_string(),
        "3".to_string(),
    ]];
    write_csv(&path, &["x", "y", "z"], rows).unwrap();
    assert_eq!(read(&path), "x,y,z\n\"a,b\",\"say \"\"hi\"\"\",3\n");

    assert!(matches!(
        write_csv(&path, &[], Vec::<Vec<String>>::new()),
        Err(EvalError::Empty(_))
    ));
    assert!(matches!(
        write_csv(&path, &["x", "y"], vec![vec!["1".to_string()]]),
        Err(EvalError::DimensionMismatch {
            expected: 2,
            found: 1,
            ..
        })
    ));

    let path = dir.path().join("confusion.csv");
    let m = unbalanced();
    let names: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
    write_confusion_csv(&path, &names, m.counts()).unwrap();
    let text = read(&path);
    assert_eq!(text.lines().next(), Some("class,a,b,c,d,none"));
    assert_eq!(text.lines().nth(2), Some("b,0,1,0,0,1"));
}

#[test]
fn writing_into_a_missing_folder_is_an_io_error_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("pr.csv");
    match write_pr_csv(&path, &[]) {
        Err(EvalError::Io { path: p, .. }) => assert_eq!(p, path),
        other => panic!("expected an Io error, got {other:?}"),
    }
}

/// Where sample plots go: `$L1PLACE_KEEP_PLOTS` if set, else a temporary folder.
fn plot_dir() -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("L1PLACE_KEEP_PLOTS") {
        Some(dir) => {
            std::fs::create_dir_all(&dir).unwrap();
            (None, PathBuf::from(dir))
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_path_buf();
            (Some(t), p)
        }
    }
}

fn assert_png(path: &Path) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!((img.width(), img.height()), PLOT_SIZE, "{}", path.display());
}

#[test]
fn every_plot_writes_a_png_on_real_and_empty_input() {
    let (_keep, dir) = plot_dir();
    let p = |name: &str| dir.join(name);

    let l1 = pr_curve(&five(), 4);
    let nn = pr_curve(
        &[det(0, 0.9, true), det(1, 0.8, true), det(2, 0.3, false)],
        4,
    );
    plot_pr_curves(
        &p("pr.png"),
        "Precision–recall",
        &[("ℓ1", &l1), ("nn", &nn)],
    )
    .unwrap();
    plot_pr_curves(&p("pr_empty.png"), "", &[]).unwrap();
    plot_pr_curves(&p("pr_empty_curve.png"), "one empty", &[("none", &[])]).unwrap();
    // Operating points: one per curve, a non-finite one and a missing one are left unmarked.
    plot_pr_operating(
        &p("pr_operating.png"),
        "marked",
        &[("ℓ1", &l1), ("nn", &nn), ("third", &l1)],
        &[(0.5, 0.9), (f64::NAN, 1.0)],
    )
    .unwrap();

    let frames = 60;
    let dots: Vec<(usize, usize)> = (30..frames).map(|f| (f, f - 30)).collect();
    let gt: Vec<(usize, usize)> = (31..frames)
        .flat_map(|f| [(f, f - 31), (f, f - 30), (f, f - 29)])
        .collect();
    let accepted = [(40, 10, Some(true)), (45, 2, Some(false)), (50, 20, None)];
    let long = "a title far longer than the plot is wide, which must shrink to fit and not be cut";
    plot_sparsity_pattern(&p("sparsity.png"), long, frames, &dots, &gt, &accepted).unwrap();
    plot_sparsity_pattern(&p("sparsity_empty.png"), "empty", 0, &[], &[], &[]).unwrap();
    // The long title shrinks to fit: drawn, and clear of both edges of the caption band; the
    // correct detection is ringed in green, the wrong one in red.
    let image = image::open(p("sparsity.png")).unwrap().to_rgb8();
    let dark = |x: u32, y: u32| image.get_pixel(x, y).0.iter().all(|&c| c < 100);
    let band = 0..40;
    assert!(
        band.clone().any(|y| (0..800).any(|x| dark(x, y))),
        "no title"
    );
    for x in (0..6).chain(794..800) {
        assert!(
            band.clone().all(|y| !dark(x, y)),
            "the title is cut at x = {x}"
        );
    }
    let has = |rgb: [u8; 3]| image.pixels().any(|px| px.0 == rgb);
    assert!(
        has([0, 150, 0]) && has([220, 0, 0]),
        "accepted detections not marked"
    );

    let poses: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            let t = i as f64 / 100.0 * std::f64::consts::PI;
            [10.0 * t.cos(), 5.0 * t.sin()]
        })
        .collect();
    let edges = vec![
        (150, 50, true),
        (160, 60, true),
        (170, 20, false),
        (3, 999, true),
    ];
    plot_trajectory(&p("trajectory.png"), "Trajectory", &poses, &edges).unwrap();
    plot_trajectory(&p("trajectory_empty.png"), "empty", &[], &[]).unwrap();
    plot_trajectory(
        &p("trajectory_point.png"),
        "one pose",
        &[[1.0, 1.0]],
        &[(0, 0, true)],
    )
    .unwrap();

    let m = unbalanced();
    let names: Vec<String> = ["corridor", "office", "kitchen", "laboratory"]
        .map(String::from)
        .to_vec();
    plot_confusion(&p("confusion.png"), "Confusion", &names, m.counts()).unwrap();
    plot_confusion(&p("confusion_empty.png"), "empty", &[], &[]).unwrap();
    let many: Vec<String> = (0..25).map(|i| format!("a long class name {i}")).collect();
    let counts: Vec<Vec<usize>> = (0..25)
        .map(|i| (0..25).map(|j| usize::from(i == j) * 9 + j % 3).collect())
        .collect();
    plot_confusion(&p("confusion_many.png"), "25 classes", &many, &counts).unwrap();

    let series = vec![
        ("8×6", vec![(0.5, 0.9), (0.7, 0.6), (0.9, 0.2)]),
        ("16×12", vec![(0.5, 0.95), (0.7, 0.7), (0.9, 0.3)]),
    ];
    plot_lines(
        &p("lines.png"),
        "Kept fraction",
        "τ",
        "kept fraction",
        &series,
    )
    .unwrap();
    plot_lines(&p("lines_empty.png"), "", "x", "y", &[]).unwrap();
    let comb: Vec<(f64, f64)> = (0..500).map(|k| ((k / 7) as f64, (k % 7) as f64)).collect();
    plot_scatter(&p("scatter.png"), "scatter", "x", "y", &[("a", comb)]).unwrap();
    plot_scatter(&p("scatter_empty.png"), "", "x", "y", &[]).unwrap();

    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "png") {
            assert_png(&path);
        }
    }
}

#[test]
fn plots_survive_degenerate_data() {
    let (_keep, dir) = plot_dir();
    let p = |name: &str| dir.join(name);
    let flat = vec![
        ("flat", vec![(1.0, 2.0); 5]),
        (
            "bad",
            vec![(f64::NAN, 1.0), (f64::INFINITY, 2.0), (1e300, 0.0)],
        ),
        ("empty", vec![]),
    ];
    plot_lines(&p("degenerate_lines.png"), "flat", "x", "y", &flat).unwrap();
    let weird = [PrPoint {
        threshold: f64::NAN,
        precision: f64::NAN,
        recall: 2.0,
    }];
    plot_pr_curves(&p("degenerate_pr.png"), "weird", &[("w", &weird)]).unwrap();
    let poses = [
        [f64::NAN, 0.0],
        [3.0, 3.0],
        [3.0, 3.0],
        [f64::INFINITY, 1.0],
    ];
    plot_trajectory(
        &p("degenerate_traj.png"),
        "same",
        &poses,
        &[(0, 1, true), (1, 2, false)],
    )
    .unwrap();
    plot_sparsity_pattern(
        &p("degenerate_sparsity.png"),
        "far",
        2,
        &[(0, 5000)],
        &[(1, 0)],
        &[(7000, 3, None)],
    )
    .unwrap();
    let names: Vec<String> = (0..500)
        .map(|i| {
            if i % 2 == 0 {
                String::new()
            } else {
                "x\n\ty".repeat(20)
            }
        })
        .collect();
    let counts: Vec<Vec<usize>> = (0..500)
        .map(|i| (0..501).map(|j| (i * j) % 7).collect())
        .collect();
    plot_confusion(&p("degenerate_confusion.png"), "\n\t", &names, &counts).unwrap();
    for name in [
        "degenerate_confusion.png",
        "degenerate_lines.png",
        "degenerate_pr.png",
        "degenerate_traj.png",
        "degenerate_sparsity.png",
    ] {
        assert_png(&p(name));
    }
}

#[test]
fn confusion_plot_rejects_mismatched_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let names = vec!["a".to_string(), "b".to_string()];
    let err = plot_confusion(&dir.path().join("c.png"), "", &names, &[vec![1, 2]]).unwrap_err();
    assert!(matches!(err, EvalError::DimensionMismatch { .. }));
    let err =
        plot_confusion(&dir.path().join("c.png"), "", &names, &[vec![1], vec![2]]).unwrap_err();
    assert!(matches!(err, EvalError::DimensionMismatch { .. }));
}
