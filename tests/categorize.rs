//! Place categorization: the ℓ1 classifier over `[A₁ … A_c I]` decides known clusters exactly,
//! abstains (no decision) on an input unlike every class, rejects malformed input with typed
//! errors, and on scene15 beats the cosine 1-NN baseline on the same descriptor.

use crate::common;

use common::problems::Problems;
use common::{assert_one_line_error, l1place};
use l1place::datasets::labelled_folders;
use l1place::features::{BaseSpec, DescriptorSpec, Extractor};
use l1place::tasks::categorize::{
    choose_settings, cross_validation_folds, evaluate, select_lambda, CategorizeError,
    CategorizeSettings, Categorizer, Fixed, LambdaRule, Method, Rule, SelectionSettings,
    TrainingSet,
};
use std::path::{Path, PathBuf};

fn unit(v: Vec<f64>) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

/// `classes` clusters in R^n: each a random centre plus small noise; `per_class` samples each.
fn clusters(
    rng: &mut Problems,
    n: usize,
    classes: usize,
    per_class: usize,
    noise: f64,
    centres: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<usize>) {
    let mut data = Vec::new();
    let mut labels = Vec::new();
    for (c, centre) in centres.iter().enumerate().take(classes) {
        for _ in 0..per_class {
            data.push(unit(
                (0..n).map(|k| centre[k] + noise * rng.normal()).collect(),
            ));
            labels.push(c);
        }
    }
    (data, labels)
}

fn centres(rng: &mut Problems, n: usize, classes: usize) -> Vec<Vec<f64>> {
    (0..classes)
        .map(|_| unit((0..n).map(|_| rng.normal()).collect()))
        .collect()
}

fn names(c: usize) -> Vec<String> {
    (0..c).map(|k| format!("class{k}")).collect()
}

#[test]
fn clusters_of_unit_vectors_are_categorized_exactly_by_every_rule_and_the_baseline() {
    let mut rng = Problems::new(7);
    let (n, c) = (64, 5);
    let centres = centres(&mut rng, n, c);
    let (train, train_labels) = clusters(&mut rng, n, c, 12, 0.05, &centres);
    let (test, test_labels) = clusters(&mut rng, n, c, 8, 0.05, &centres);
    for (method, rule) in [
        (Method::L1, Rule::Sum),
        (Method::L1, Rule::Residual),
        (Method::Nn, Rule::Sum),
    ] {
        let settings = CategorizeSettings {
            method,
            rule,
            ..CategorizeSettings::default()
        };
        let model = Categorizer::new(settings, &train, &train_labels, c, None).unwrap();
        let records = model.classify_all(&test, &|| {}).unwrap();
        let m = evaluate(&records, &test_labels, &names(c)).unwrap();
        assert_eq!(m.accuracy, 1.0, "{method:?} {rule:?}: {:?}", m.confusion);
        assert_eq!(m.no_decision_rate, 0.0);
    }
}

#[test]
fn training_order_does_not_matter_blocks_are_formed_by_label() {
    let mut rng = Problems::new(8);
    let (n, c) = (32, 3);
    let centres = centres(&mut rng, n, c);
    let (mut train, mut labels) = clusters(&mut rng, n, c, 6, 0.1, &centres);
    // Interleave the classes.
    let mut order: Vec<usize> = (0..train.len()).collect();
    order.sort_by_key(|&k| (k % 6, k / 6));
    train = order.iter().map(|&k| train[k].clone()).collect();
    labels = order.iter().map(|&k| labels[k]).collect();
    let model = Categorizer::new(CategorizeSettings::default(), &train, &labels, c, None).unwrap();
    let mut solver = Default::default();
    for (class, centre) in centres.iter().enumerate() {
        let r = model.classify(&mut solver, 0, centre).unwrap();
        assert_eq!(r.prediction, Some(class));
    }
}

#[test]
fn an_input_unlike_every_class_gets_no_decision() {
    // Training vectors live in the first 8 coordinates; the query lives in the other 56, so it
    // is orthogonal to every training column and only the identity block can explain it.
    let mut rng = Problems::new(9);
    let n = 64;
    let mut train = Vec::new();
    let mut labels = Vec::new();
    for c in 0..3 {
        for _ in 0..5 {
            let mut v = vec![0.0; n];
            v[c] = 1.0;
            for x in v.iter_mut().take(8) {
                *x += 0.2 * rng.normal();
            }
            train.push(unit(v));
            labels.push(c);
        }
    }
    let query = unit(
        (0..n)
            .map(|k| if k < 8 { 0.0 } else { rng.normal() })
            .collect(),
    );
    for rule in [Rule::Sum, Rule::Residual] {
        let settings = CategorizeSettings {
            rule,
            abstain: true,
            ..CategorizeSettings::default()
        };
        let model = Categorizer::new(settings, &train, &labels, 3, None).unwrap();
        let r = model.classify(&mut Default::default(), 0, &query).unwrap();
        assert_eq!(r.prediction, None, "{rule:?}: {r:?}");
        assert!(r.innovation_norm > r.best_class_norm);
        // A training image of class 1 is decided as class 1 (x = 1 − λ on itself, e = 0).
        let r = model
            .classify(&mut Default::default(), 1, &train[5])
            .unwrap();
        assert_eq!(r.prediction, Some(1), "{rule:?}: {r:?}");
    }
}

#[test]
fn bad_settings_and_data_are_typed_errors() {
    let a = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
    let ok = CategorizeSettings::default();
    let bad_lambda = CategorizeSettings {
        lambda: 0.0,
        ..ok.clone()
    };
    assert_eq!(
        Categorizer::new(bad_lambda, &a, &[0, 1], 2, None).unwrap_err(),
        CategorizeError::InvalidLambda(0.0)
    );
    let negative = CategorizeSettings {
        lambda: -1.0,
        ..ok.clone()
    };
    assert!(matches!(
        negative.validate(),
        Err(CategorizeError::InvalidLambda(_))
    ));
    assert_eq!(
        Categorizer::new(ok.clone(), &a, &[0, 0], 1, None).unwrap_err(),
        CategorizeError::TooFewClasses(1)
    );
    let names = vec![
        "Office".to_string(),
        "Kitchen".to_string(),
        "Hall".to_string(),
    ];
    assert_eq!(
        Categorizer::new(ok.clone(), &a, &[0, 2], 3, Some(&names)).unwrap_err(),
        CategorizeError::EmptyClass {
            class: 1,
            name: "Kitchen".into()
        }
    );
    assert!(matches!(
        Categorizer::new(ok.clone(), &[vec![1.0, 0.0], vec![1.0]], &[0, 1], 2, None),
        Err(CategorizeError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        Categorizer::new(ok.clone(), &a, &[0, 5], 2, None),
        Err(CategorizeError::LabelOutOfRange { label: 5, .. })
    ));
    let model = Categorizer::new(ok, &a, &[0, 1], 2, None).unwrap();
    assert!(matches!(
        model.classify(&mut Default::default(), 0, &[1.0, 0.0, 0.0]),
        Err(CategorizeError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        model.classify(&mut Default::default(), 0, &[0.0, 0.0]),
        Err(CategorizeError::ZeroNormDescriptor { .. } | CategorizeError::BadDescriptor { .. })
    ));
}

// ---- model selection and projection ---------------------------------------------------------

#[test]
fn cross_validation_prefers_a_lambda_that_keeps_the_class_structure() {
    // Noisy clusters: a huge λ (beyond λ₀ = 1 every code is zero) cannot decide, a moderate
    // one can; the held-out accuracy of the chosen λ is high and recorded per candidate.
    let mut rng = Problems::new(21);
    let (n, c) = (48, 4);
    let centres = centres(&mut rng, n, c);
    let (train, labels) = clusters(&mut rng, n, c, 10, 0.15, &centres);
    let selection = SelectionSettings {
        folds: 5,
        grid: vec![0.05, 2.0],
        held_out_per_class: None,
    };
    let absolute = CategorizeSettings {
        lambda_rule: LambdaRule::Absolute,
        ..CategorizeSettings::default()
    };
    let chosen = select_lambda(&absolute, &selection, &train, &labels, c).unwrap();
    assert_eq!(chosen.lambda, 0.05, "{chosen:?}");
    assert_eq!(chosen.held_out, 40);
    assert_eq!(chosen.mean_class_accuracy.len(), 2);
    // Measured: 0.725 at λ = 0.05 (abstaining on 27.5 %), 0.25 (chance) at λ = 2.
    assert!(chosen.mean_class_accuracy[0] >= 0.6, "{chosen:?}");
    assert!(chosen.mean_class_accuracy[1] + 0.3 < chosen.mean_class_accuracy[0]);
    assert!(chosen.protocol.contains("5-fold"));
    // A cap on held-out samples scores fewer of them.
    let capped = SelectionSettings {
        held_out_per_class: Some(1),
        ..selection.clone()
    };
    let few = select_lambda(&absolute, &capped, &train, &labels, c).unwrap();
    assert_eq!(few.held_out, 5 * c);
}

#[test]
fn the_default_cross_validation_scores_every_training_sample_exactly_once() {
    // Unequal classes in shuffled order: every sample is held out in exactly one fold, never
    // in that fold's training part, and each class is spread evenly over the folds.
    let mut rng = Problems::new(25);
    let (n, c) = (40, 3);
    let centres = centres(&mut rng, n, c);
    let (mut train, mut labels) = clusters(&mut rng, n, c, 7, 0.1, &centres);
    let (extra, extra_labels) = clusters(&mut rng, n, 1, 5, 0.1, &centres);
    train.extend(extra);
    labels.extend(extra_labels);
    let order: Vec<usize> = (0..train.len()).map(|i| (i * 7) % train.len()).collect();
    let train: Vec<Vec<f64>> = order.iter().map(|&i| train[i].clone()).collect();
    let labels: Vec<usize> = order.iter().map(|&i| labels[i]).collect();
    let set = TrainingSet {
        descriptors: &train,
        labels: &labels,
        companions: None,
        classes: c,
    };
    let selection = SelectionSettings::default();
    assert_eq!(selection.held_out_per_class, None);
    let folds = cross_validation_folds(&selection, &set).unwrap();
    assert_eq!(folds.len(), selection.folds);
    let mut scored = vec![0usize; train.len()];
    for (fit, held) in &folds {
        assert_eq!(fit.len() + held.len(), train.len());
        for &i in held {
            scored[i] += 1;
            assert!(
                !fit.contains(&i),
                "sample {i} is in its own fold's dictionary"
            );
        }
        for class in 0..c {
            let count = |part: &[usize]| part.iter().filter(|&&i| labels[i] == class).count();
            let total = labels.iter().filter(|&&l| l == class).count();
            let k = selection.folds;
            assert!(count(held) == total / k || count(held) == total.div_ceil(k));
        }
    }
    assert!(scored.iter().all(|&s| s == 1), "{scored:?}");
    // The selection records it, and the choice is the same when run again.
    let base = CategorizeSettings::default();
    let first = choose_settings(&base, &selection, &set, Fixed::default()).unwrap();
    let record = first.selection.as_ref().unwrap();
    assert_eq!(record.held_out, train.len());
    assert!(
        record.protocol.contains("every training sample"),
        "{record:?}"
    );
    let again = choose_settings(&base, &selection, &set, Fixed::default()).unwrap();
    assert_eq!(first.settings, again.settings);
    assert_eq!(first.selection, again.selection);
}

#[test]
fn cross_validation_refuses_settings_the_data_cannot_support() {
    let mut rng = Problems::new(22);
    let centres = centres(&mut rng, 16, 3);
    let (train, labels) = clusters(&mut rng, 16, 3, 4, 0.1, &centres);
    let s = CategorizeSettings::default();
    let sel = |folds, grid: Vec<f64>| SelectionSettings {
        folds,
        grid,
        held_out_per_class: None,
    };
    for (selection, needle) in [
        (sel(1, vec![0.1]), "at least 2 folds"),
        (sel(5, vec![0.1]), "class 0 has 4 training samples"),
        (sel(2, vec![]), "grid is empty"),
    ] {
        match select_lambda(&s, &selection, &train, &labels, 3) {
            Err(CategorizeError::InvalidSelection(msg)) => assert!(msg.contains(needle), "{msg}"),
            other => panic!("{selection:?}: {other:?}"),
        }
    }
    assert_eq!(
        select_lambda(&s, &sel(2, vec![0.1, -3.0]), &train, &labels, 3).unwrap_err(),
        CategorizeError::InvalidLambda(-3.0)
    );
}

#[test]
fn a_projection_fitted_on_training_keeps_clusters_separable() {
    let mut rng = Problems::new(23);
    let (n, c) = (200, 5);
    let centres = centres(&mut rng, n, c);
    let (train, train_labels) = clusters(&mut rng, n, c, 12, 0.05, &centres);
    let (test, test_labels) = clusters(&mut rng, n, c, 6, 0.05, &centres);
    let settings = CategorizeSettings {
        pca: Some(10),
        ..CategorizeSettings::default()
    };
    let model = Categorizer::new(settings, &train, &train_labels, c, None).unwrap();
    assert_eq!(model.dimension(), n);
    let records = model.classify_all(&test, &|| {}).unwrap();
    let m = evaluate(&records, &test_labels, &names(c)).unwrap();
    assert!(m.accuracy >= 0.95, "{:?}", m.confusion);
    let too_many = CategorizeSettings {
        pca: Some(100),
        ..CategorizeSettings::default()
    };
    assert!(matches!(
        Categorizer::new(too_many, &train, &train_labels, c, None),
        Err(CategorizeError::Projection(msg)) if msg.contains("100")
    ));
}

#[test]
fn the_default_choice_picks_a_projection_and_a_relative_lambda_by_cross_validation() {
    let mut rng = Problems::new(24);
    let (n, c) = (300, 3);
    let centres = centres(&mut rng, n, c);
    let (train, labels) = clusters(&mut rng, n, c, 110, 0.02, &centres);
    let set = TrainingSet {
        descriptors: &train,
        labels: &labels,
        companions: None,
        classes: c,
    };
    let selection = SelectionSettings {
        held_out_per_class: Some(2),
        ..SelectionSettings::default()
    };
    let base = CategorizeSettings::default();
    let choice = choose_settings(&base, &selection, &set, Fixed::default()).unwrap();
    let recipe = choice
        .recipe
        .as_ref()
        .expect("projection sizes below 400 are tried");
    assert_eq!(recipe.pca, [Some(128), Some(256), None]);
    assert_eq!(choice.settings.pca, recipe.chosen_pca);
    assert!(selection.grid.contains(&choice.settings.lambda));
    let best = choice.selection.as_ref().unwrap().best();
    assert!(recipe.by_pca.iter().all(|s| s.best() <= best));
    assert!(best >= 0.9, "{recipe:?}");
    // Given values are kept; a descriptor shorter than every size is not projected.
    let fixed = Fixed {
        lambda: true,
        pca: true,
    };
    let kept = choose_settings(&base, &selection, &set, fixed).unwrap();
    assert_eq!(kept.settings, base);
    assert!(kept.selection.is_none() && kept.recipe.is_none());
    let short: Vec<Vec<f64>> = train.iter().map(|d| unit(d[..64].to_vec())).collect();
    let set = TrainingSet {
        descriptors: &short,
        ..set
    };
    let short = choose_settings(&base, &selection, &set, Fixed::default()).unwrap();
    assert!(short.recipe.is_none() && short.settings.pca.is_none());
    assert!(short.selection.is_some());
}

// ---- command line -------------------------------------------------------------------------

fn write_png(path: &Path, seed: u32) {
    let img = image::GrayImage::from_fn(32, 32, |x, y| {
        image::Luma([((x * 7 + y * 13 + seed * 31) % 251) as u8])
    });
    img.save(path).unwrap();
}

/// A labelled root with the given classes and images per class.
fn labelled_root(dir: &Path, classes: &[(&str, usize)]) -> PathBuf {
    for (name, count) in classes {
        let folder = dir.join(name);
        std::fs::create_dir_all(&folder).unwrap();
        for k in 0..*count {
            write_png(
                &folder.join(format!("{k}.png")),
                k as u32 + name.len() as u32,
            );
        }
    }
    dir.to_path_buf()
}

#[test]
fn cli_rejects_bad_labelled_sets_with_one_line_naming_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let good = labelled_root(&tmp.path().join("good"), &[("A", 2), ("B", 2)]);
    let one = labelled_root(&tmp.path().join("one"), &[("A", 2)]);
    let extra = labelled_root(&tmp.path().join("extra"), &[("A", 1), ("Z", 1)]);
    let empty = labelled_root(&tmp.path().join("empty"), &[("A", 2), ("B", 0)]);
    let out = tmp.path().join("out");
    let (g, o, e, x) = (
        good.to_str().unwrap(),
        one.to_str().unwrap(),
        empty.to_str().unwrap(),
        extra.to_str().unwrap(),
    );
    let o_out = out.to_str().unwrap();
    let run = |train: &str, test: &str, more: &[&str]| {
        let mut args = vec![
            "categorize",
            "--train",
            train,
            "--test",
            test,
            "--descriptor",
            "thumb:8x6",
            "--out",
            o_out,
        ];
        args.extend_from_slice(more);
        l1place(&args)
    };
    let (ok, _, stderr) = run(o, g, &[]);
    assert!(!ok);
    assert_one_line_error(&stderr, "at least 2 classes");
    let (ok, _, stderr) = run(e, g, &[]);
    assert!(!ok);
    assert_one_line_error(&stderr, "class \"B\" has no images");
    let (ok, _, stderr) = run(g, x, &[]);
    assert!(!ok);
    assert_one_line_error(&stderr, "test class \"Z\"");
    // A feature matrix given where image folders are expected says what to do instead.
    let matrix = tmp.path().join("features.csv");
    std::fs::write(&matrix, "0.1,0.2\n0.3,0.4\n").unwrap();
    let (ok, _, stderr) = run(matrix.to_str().unwrap(), g, &[]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--descriptor file");
    let (ok, _, stderr) = run(g, g, &["--lambda", "0"]);
    assert!(!ok);
    assert_one_line_error(&stderr, "lambda");
    let (ok, _, stderr) = run(g, g, &["--lambda", "-0.1"]);
    assert!(!ok);
    assert_one_line_error(&stderr, "lambda");
    // And the good set runs, writing its outputs.
    let (ok, stdout, stderr) = run(g, g, &["--method", "both", "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(summary["l1"]["mean_class_accuracy"].is_number());
    assert!(summary["nn"]["mean_class_accuracy"].is_number());
    for file in [
        "summary.json",
        "predictions.csv",
        "confusion.png",
        "confusion-nn.png",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
}

#[test]
fn cli_synthetic_split_is_learnable_and_l1_is_not_behind_nn() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let (ok, stdout, stderr) = l1place(&[
        "categorize",
        "--train",
        "synthetic",
        "--descriptor",
        "hog:64x48",
        "--method",
        "both",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let l1 = s["l1"]["mean_class_accuracy"].as_f64().unwrap();
    let nn = s["nn"]["mean_class_accuracy"].as_f64().unwrap();
    eprintln!("synthetic categorization: l1 {l1:.3}, nn {nn:.3}");
    // Measured: l1 0.725, nn 0.692 (HOG 64×48, 4 types, 3 unseen test places per type).
    assert!(l1 >= 0.68, "l1 {l1}");
    assert!(l1 >= nn, "l1 {l1} vs nn {nn}");
}

// ---- real data ----------------------------------------------------------------------------

/// scene15 with GIST: the full training set (1,500) against the first 20 test images of each
/// class (300 of 2,985, to keep the test near a minute on 2 cores); the ℓ1 sum rule must beat
/// 1-NN. The full-test numbers are in the README / report.
#[test]
fn scene15_l1_beats_nearest_neighbour_on_gist() {
    let Some(root) = common::dataset("scene15") else {
        return;
    };
    let train = labelled_folders(&root.join("train")).unwrap();
    let mut test = labelled_folders(&root.join("test")).unwrap();
    assert_eq!(train.classes.len(), 15);
    assert_eq!(train.classes, test.classes);
    let mut seen = [0usize; 15];
    test.items.retain(|(_, c)| {
        seen[*c] += 1;
        seen[*c] <= 20
    });
    let extractor = Extractor::new(DescriptorSpec::Base(BaseSpec::Gist)).unwrap();
    let describe = |items: &[(PathBuf, usize)]| {
        let paths: Vec<PathBuf> = items.iter().map(|(p, _)| p.clone()).collect();
        extractor
            .describe_paths(&paths, false, &|_| {})
            .unwrap()
            .descriptors
    };
    let a = describe(&train.items);
    let b = describe(&test.items);
    let train_labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_labels: Vec<usize> = test.items.iter().map(|(_, c)| *c).collect();
    let accuracy = |method| {
        let settings = CategorizeSettings {
            method,
            ..CategorizeSettings::default()
        };
        let model =
            Categorizer::new(settings, &a, &train_labels, 15, Some(&train.classes)).unwrap();
        let records = model.classify_all(&b, &|| {}).unwrap();
        evaluate(&records, &test_labels, &train.classes)
            .unwrap()
            .mean_class_accuracy
    };
    let l1 = accuracy(Method::L1);
    let nn = accuracy(Method::Nn);
    eprintln!("scene15 (gist, 20 test images per class): l1 {l1:.3}, 1-NN {nn:.3}");
    assert!(l1 > nn + 0.03, "l1 {l1} vs nn {nn}");
    assert!(l1 >= SCENE15_SUBSET_FLOOR, "l1 {l1}");
}

/// Measured on the 300-image subset: l1 0.697, 1-NN 0.537; asserted with a margin.
const SCENE15_SUBSET_FLOOR: f64 = 0.65;

/// scene15 with the default's CENTRIST part at two image scales (`centrist:2:scales2`, PCA 128,
/// λ = 0.1·λ₀: the default's choice), the same 300-image test subset as above: the ℓ1 sum
/// rule must beat 1-NN and a floor.
#[test]
fn scene15_two_scale_centrist_l1_beats_nearest_neighbour() {
    let Some(root) = common::dataset("scene15") else {
        return;
    };
    let train = labelled_folders(&root.join("train")).unwrap();
    let mut test = labelled_folders(&root.join("test")).unwrap();
    let mut seen = [0usize; 15];
    test.items.retain(|(_, c)| {
        seen[*c] += 1;
        seen[*c] <= 20
    });
    let train_labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_labels: Vec<usize> = test.items.iter().map(|(_, c)| *c).collect();
    let score = |spec: &str, method| {
        let extractor = Extractor::new(spec.parse().unwrap()).unwrap();
        let describe = |items: &[(PathBuf, usize)]| {
            let paths: Vec<PathBuf> = items.iter().map(|(p, _)| p.clone()).collect();
            extractor
                .describe_paths(&paths, false, &|_| {})
                .unwrap()
                .descriptors
        };
        let (a, b) = (describe(&train.items), describe(&test.items));
        let settings = CategorizeSettings {
            method,
            lambda: 0.1,
            pca: Some(128),
            ..CategorizeSettings::default()
        };
        let model =
            Categorizer::new(settings, &a, &train_labels, 15, Some(&train.classes)).unwrap();
        let records = model.classify_all(&b, &|| {}).unwrap();
        evaluate(&records, &test_labels, &train.classes)
            .unwrap()
            .mean_class_accuracy
    };
    let l1 = score("centrist:2:scales2", Method::L1);
    let nn = score("centrist:2:scales2", Method::Nn);
    eprintln!(
        "scene15 (centrist:2:scales2, PCA 128, 20 test images per class): l1 {l1:.3}, 1-NN {nn:.3}"
    );
    assert!(l1 > nn + 0.05, "l1 {l1} vs nn {nn}");
    assert!(l1 >= SCENE15_SCALES_FLOOR, "l1 {l1}");
}

/// Measured on the 300-image subset: l1 0.790, 1-NN 0.660; asserted with a margin.
const SCENE15_SCALES_FLOOR: f64 = 0.74;

// ---- descriptors from files ---------------------------------------------------------------

fn write_rows(path: &Path, rows: &[Vec<f64>]) {
    let matrix = l1place::datasets::FeatureMatrix {
        rows: rows[0].len(),
        cols: rows.len(),
        data: rows.concat(),
    };
    l1place::datasets::write_npy(path, &matrix, l1place::datasets::Orientation::RowPerFrame)
        .unwrap();
}

fn write_labels(path: &Path, labels: &[usize], names: &[&str]) {
    let text: String = labels.iter().map(|&l| format!("{}\n", names[l])).collect();
    std::fs::write(path, text).unwrap();
}

#[test]
fn cli_file_descriptors_with_labels_select_lambda_on_training_only() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut rng = Problems::new(31);
    let (n, c) = (40, 3);
    let centres = centres(&mut rng, n, c);
    let (train, train_labels) = clusters(&mut rng, n, c, 10, 0.1, &centres);
    let (test, test_labels) = clusters(&mut rng, n, c, 5, 0.1, &centres);
    let class_names = ["kitchen", "office", "corridor"];
    write_rows(&dir.join("train.npy"), &train);
    write_rows(&dir.join("test.npy"), &test);
    write_labels(&dir.join("train.txt"), &train_labels, &class_names);
    write_labels(&dir.join("test.txt"), &test_labels, &class_names);
    let path = |f: &str| dir.join(f).to_str().unwrap().to_string();
    let out = path("out");
    let (ok, stdout, stderr) = l1place(&[
        "categorize",
        "--descriptor",
        "file",
        "--train",
        &path("train.npy"),
        "--train-labels",
        &path("train.txt"),
        "--test",
        &path("test.npy"),
        "--test-labels",
        &path("test.txt"),
        "--select",
        "lambda",
        "--lambdas",
        "0.05,2",
        "--lambda-rule",
        "absolute",
        "--folds",
        "5",
        "--method",
        "both",
        "--json",
        "--out",
        &out,
    ]);
    assert!(ok, "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(s["selection"]["lambda"].as_f64(), Some(0.05), "{s}");
    assert_eq!(s["lambda"].as_f64(), Some(0.05));
    assert_eq!(s["selection"]["held_out"].as_u64(), Some(30));
    assert!(s["selection"]["protocol"]
        .as_str()
        .unwrap()
        .contains("training split"));
    // Classes in natural order of their names; the summary keeps names and no-decision rate.
    let classes: Vec<&str> = s["l1"]["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(classes, ["corridor", "kitchen", "office"]);
    assert!(s["l1"]["no_decision_rate"].as_f64().is_some());
    assert!(
        s["l1"]["mean_class_accuracy"].as_f64().unwrap() >= 0.9,
        "{s}"
    );
    assert!(Path::new(&out).join("confusion.png").is_file());
    assert!(Path::new(&out).join("confusion-nn.png").is_file());

    // Mismatched labels and unknown test classes are one-line errors naming the file.
    std::fs::write(dir.join("short.txt"), "kitchen\noffice\n").unwrap();
    std::fs::write(
        dir.join("alien.txt"),
        test_labels
            .iter()
            .enumerate()
            .map(|(k, &l)| {
                if k == 2 {
                    "garage\n".to_string()
                } else {
                    format!("{}\n", class_names[l])
                }
            })
            .collect::<String>(),
    )
    .unwrap();
    for (train_labels, test_labels, needle) in [
        ("short.txt", "test.txt", "2 labels for the 30 rows"),
        ("train.txt", "alien.txt", "line 3: class \"garage\""),
    ] {
        let (ok, _, stderr) = l1place(&[
            "categorize",
            "--descriptor",
            "file",
            "--train",
            &path("train.npy"),
            "--train-labels",
            &path(train_labels),
            "--test",
            &path("test.npy"),
            "--test-labels",
            &path(test_labels),
            "--out",
            &out,
        ]);
        assert!(!ok);
        assert_one_line_error(&stderr, needle);
    }
    let (ok, _, stderr) = l1place(&[
        "categorize",
        "--descriptor",
        "file",
        "--train",
        &path("train.npy"),
        "--test",
        &path("test.npy"),
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--train-labels");
}

#[test]
fn cli_mirror_adds_each_training_image_mirrored_as_an_example_of_its_class() {
    let tmp = tempfile::tempdir().unwrap();
    let (train, test) = (tmp.path().join("train"), tmp.path().join("test"));
    // Asymmetric random textures; the test images are the training images mirrored.
    let mut state = 7u32;
    for class in ["A", "B", "C"] {
        std::fs::create_dir_all(train.join(class)).unwrap();
        std::fs::create_dir_all(test.join(class)).unwrap();
        for k in 0..3 {
            let img = image::GrayImage::from_fn(32, 24, |_, _| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                image::Luma([(state >> 24) as u8])
            });
            img.save(train.join(class).join(format!("{k}.png")))
                .unwrap();
            image::imageops::flip_horizontal(&img)
                .save(test.join(class).join(format!("{k}.png")))
                .unwrap();
        }
    }
    let out = tmp.path().join("out");
    let run = |more: &[&str]| {
        let mut args = vec![
            "categorize",
            "--train",
            train.to_str().unwrap(),
            "--test",
            test.to_str().unwrap(),
            "--descriptor",
            "thumb:16x12",
            "--lambda",
            "0.01",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(more);
        l1place(&args)
    };
    let (ok, stdout, stderr) = run(&[
        "--mirror",
        "--select",
        "lambda",
        "--folds",
        "3",
        "--held-out-per-class",
        "1",
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["mirror"], true);
    assert_eq!(summary["selection"]["held_out_per_class"], 1);
    assert_eq!(summary["selection"]["held_out"], 9);
    assert_eq!(summary["train_images"], 9);
    // Every test image is one of the mirrored atoms, so each is found.
    let accuracy = summary["mean_class_accuracy"].as_f64().unwrap();
    assert!(accuracy > 0.99, "{accuracy}");
    let (ok, _, stderr) = l1place(&[
        "categorize",
        "--train",
        "synthetic",
        "--mirror",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--mirror");
}
