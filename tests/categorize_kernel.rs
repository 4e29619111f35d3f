//! Kernel PCA for categorization: the χ² kernel is 1 on a unit-norm descriptor, a new
//! descriptor's coordinates are the fitted ones when it is a training descriptor, histogram
//! clusters are categorized in the kernel's coordinates, bad kernels are typed errors, the
//! final model fitted on the cross-validation's Gram matrix answers as one that computes its
//! own, and the CLI records the kernel it used (χ² over the CENTRIST parts by default).

use crate::common;

use common::l1place;
use common::problems::Problems;
use l1place::features::DescriptorSpec;
use l1place::tasks::categorize::{
    choose_settings, choose_settings_with_gram, kernel_gram, CategorizeError, CategorizeSettings,
    Categorizer, Fixed, Kernel, KernelPca, SelectionSettings, TrainingGram, TrainingSet,
};

/// A Hellinger-mapped histogram of `bins` bins around `centre` (masses jittered by `noise`),
/// followed by `extra` signed values, the whole unit norm.
fn histogram(rng: &mut Problems, centre: &[f64], noise: f64, extra: usize) -> Vec<f64> {
    let mass: Vec<f64> = centre
        .iter()
        .map(|c| (c * (1.0 + noise * rng.normal())).abs())
        .collect();
    let total: f64 = mass.iter().sum();
    let mut v: Vec<f64> = mass.iter().map(|m| (m / total).sqrt()).collect();
    v.extend((0..extra).map(|_| 0.3 * rng.normal() / (extra as f64).sqrt()));
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / norm).collect()
}

fn histogram_set(
    rng: &mut Problems,
    classes: usize,
    per_class: usize,
    bins: usize,
    extra: usize,
) -> (Vec<Vec<f64>>, Vec<usize>) {
    let centres: Vec<Vec<f64>> = (0..classes)
        .map(|_| (0..bins).map(|_| rng.uniform(0.0, 1.0).powi(3)).collect())
        .collect();
    let mut data = Vec::new();
    let mut labels = Vec::new();
    for (c, centre) in centres.iter().enumerate() {
        for _ in 0..per_class {
            data.push(histogram(rng, centre, 0.3, extra));
            labels.push(c);
        }
    }
    (data, labels)
}

/// One coordinate range, as the kernel takes them.
fn one(range: std::ops::Range<usize>) -> Vec<std::ops::Range<usize>> {
    std::iter::once(range).collect()
}

fn chi2(bins: usize) -> Kernel {
    Kernel::Chi2 {
        histogram: one(0..bins),
    }
}

#[test]
fn the_chi2_kernel_of_a_unit_descriptor_with_itself_is_one_and_bounded_by_it() {
    let mut rng = Problems::new(3);
    let (data, _) = histogram_set(&mut rng, 3, 4, 40, 8);
    let gram = kernel_gram(&chi2(40), &data).unwrap();
    let n = data.len();
    for i in 0..n {
        assert!(
            (gram[i * n + i] - 1.0).abs() < 1e-5,
            "k(x, x) = {}",
            gram[i * n + i]
        );
        for j in 0..n {
            assert_eq!(gram[i * n + j], gram[j * n + i]);
            assert!(gram[i * n + j] <= 1.0 + 1e-5);
        }
    }
}

#[test]
fn a_training_descriptor_maps_to_its_own_fitted_coordinates() {
    let mut rng = Problems::new(11);
    let (data, _) = histogram_set(&mut rng, 4, 10, 60, 16);
    let (map, own) = KernelPca::fit(&chi2(60), &data, 12).unwrap();
    assert_eq!(map.dim(), 76);
    for (d, o) in data.iter().zip(&own) {
        let p = map.project(d).unwrap();
        let norm = p.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9);
        let gap = p
            .iter()
            .zip(o)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(gap < 1e-3, "coordinates differ by {gap}");
    }
    assert!(map.project(&data[0][..70]).is_err());
}

#[test]
fn histogram_clusters_are_categorized_in_the_chi2_coordinates() {
    let mut rng = Problems::new(5);
    let (data, labels) = histogram_set(&mut rng, 5, 24, 80, 10);
    let (train, test): (Vec<usize>, Vec<usize>) = (0..data.len()).partition(|i| i % 3 != 0);
    let pick = |idx: &[usize]| -> (Vec<Vec<f64>>, Vec<usize>) {
        (
            idx.iter().map(|&i| data[i].clone()).collect(),
            idx.iter().map(|&i| labels[i]).collect(),
        )
    };
    let ((a, la), (b, lb)) = (pick(&train), pick(&test));
    let settings = CategorizeSettings {
        lambda: 0.1,
        pca: Some(16),
        kernel: chi2(80),
        ..CategorizeSettings::default()
    };
    let model = Categorizer::new(settings, &a, &la, 5, None).unwrap();
    let records = model.classify_all(&b, &|| {}).unwrap();
    let right = records
        .iter()
        .zip(&lb)
        .filter(|(r, &l)| r.prediction == Some(l))
        .count();
    // Five well-separated histogram classes: every test sample but at most one is decided right.
    assert!(right + 1 >= lb.len(), "{right} of {} right", lb.len());
}

#[test]
fn kernels_that_do_not_fit_the_data_are_typed_errors() {
    let mut rng = Problems::new(9);
    let (data, labels) = histogram_set(&mut rng, 2, 6, 20, 4);
    let bad_range = Kernel::Chi2 {
        histogram: one(0..30),
    };
    assert!(kernel_gram(&bad_range, &data).is_err());
    let overlapping = Kernel::Chi2 {
        histogram: vec![0..10, 5..12],
    };
    assert!(kernel_gram(&overlapping, &data).is_err());
    let no_size = CategorizeSettings {
        kernel: chi2(20),
        ..CategorizeSettings::default()
    };
    let e = Categorizer::new(no_size.clone(), &data, &labels, 2, None).unwrap_err();
    assert!(matches!(e, CategorizeError::Projection(_)), "{e}");
    let too_many = CategorizeSettings {
        pca: Some(12),
        ..no_size.clone()
    };
    assert!(Categorizer::new(too_many, &data, &labels, 2, None).is_err());
    // Too few values for any projection size: the choice falls back to the linear kernel.
    let set = TrainingSet {
        descriptors: &data,
        labels: &labels,
        companions: None,
        classes: 2,
    };
    let choice = choose_settings(
        &no_size,
        &SelectionSettings::default(),
        &set,
        Fixed::default(),
    )
    .unwrap();
    assert!(choice.settings.kernel.is_linear());
}

#[test]
fn the_model_on_the_cross_validations_gram_answers_as_one_computing_its_own() {
    let mut rng = Problems::new(21);
    let (bins, extra) = (150, 8);
    let (data, labels) = histogram_set(&mut rng, 3, 100, bins, extra);
    // Per class of 100: 40 descriptors, each with the next sample of its class as its companion
    // (a stand-in for its mirror), then 20 test samples.
    let pick = |part: usize| -> Vec<usize> {
        (0..data.len())
            .filter(|i| match i % 100 {
                r if r < 80 => part == r % 2,
                _ => part == 2,
            })
            .collect()
    };
    let (train, paired, test) = (pick(0), pick(1), pick(2));
    let descriptors: Vec<Vec<f64>> = train.iter().map(|&i| data[i].clone()).collect();
    let train_labels: Vec<usize> = train.iter().map(|&i| labels[i]).collect();
    let companions: Vec<Vec<f64>> = paired.iter().map(|&i| data[i].clone()).collect();
    let set = TrainingSet {
        descriptors: &descriptors,
        labels: &train_labels,
        companions: Some(&companions),
        classes: 3,
    };
    let base = CategorizeSettings {
        kernel: chi2(bins),
        ..CategorizeSettings::default()
    };
    let selection = SelectionSettings {
        folds: 3,
        ..SelectionSettings::default()
    };
    let (choice, gram) =
        choose_settings_with_gram(&base, &selection, &set, Fixed::default()).unwrap();
    let plain = choose_settings(&base, &selection, &set, Fixed::default()).unwrap();
    assert_eq!(choice.settings, plain.settings);
    assert_eq!(choice.selection, plain.selection);
    assert_eq!(choice.settings.pca, Some(128), "{:?}", choice.settings);
    let gram = gram.expect("the χ² cross-validation computes a Gram matrix");
    let atoms = [descriptors.clone(), companions.clone()].concat();
    let atom_labels = [train_labels.clone(), train_labels.clone()].concat();
    assert_eq!(gram.len(), atoms.len());
    let queries: Vec<Vec<f64>> = test.iter().map(|&i| data[i].clone()).collect();
    let answers = |model: &Categorizer| model.classify_all(&queries, &|| {}).unwrap();
    let fresh = Categorizer::new(choice.settings.clone(), &atoms, &atom_labels, 3, None).unwrap();
    let reused = Categorizer::with_gram(
        choice.settings.clone(),
        &atoms,
        &atom_labels,
        3,
        None,
        Some(&gram),
    )
    .unwrap();
    for (a, b) in answers(&fresh).iter().zip(answers(&reused)) {
        assert_eq!(a.prediction, b.prediction);
        assert_eq!(a.scores, b.scores, "sample {}", a.sample);
        assert_eq!(a.innovation_norm, b.innovation_norm);
    }
    // A Gram matrix of other atoms (the same ones, rotated by one) or of another kernel is refused.
    let mut swapped = atoms.clone();
    swapped.rotate_left(1);
    let e = Categorizer::with_gram(
        choice.settings.clone(),
        &swapped,
        &atom_labels,
        3,
        None,
        Some(&gram),
    )
    .unwrap_err();
    assert!(matches!(e, CategorizeError::Projection(_)), "{e}");
    let other = TrainingGram::new(&chi2(bins - 1), &atoms).unwrap();
    let e = Categorizer::with_gram(choice.settings, &atoms, &atom_labels, 3, None, Some(&other))
        .unwrap_err();
    assert!(e.to_string().contains("not that of"), "{e}");
}

#[test]
fn whitening_is_refused_with_the_chi2_kernel_and_allowed_with_the_linear_one() {
    let whitened = |kernel: Kernel| CategorizeSettings {
        pca: Some(8),
        whiten: 0.5,
        kernel,
        ..CategorizeSettings::default()
    };
    let err = whitened(chi2(4)).validate().unwrap_err();
    assert!(matches!(err, CategorizeError::Projection(_)), "{err}");
    assert!(err.to_string().contains("linear"), "{err}");
    whitened(Kernel::Linear).validate().unwrap();
}

#[test]
fn chi2_covers_exactly_the_centrist_parts_of_a_spec() {
    let spec = |s: &str| s.parse::<DescriptorSpec>().unwrap();
    assert_eq!(
        Kernel::chi2_over_centrist(&spec("centrist:2:scales2+gist*0.6")),
        Kernel::Chi2 {
            histogram: one(0..15748)
        }
    );
    assert_eq!(
        Kernel::chi2_over_centrist(&spec("gist+centrist")),
        Kernel::Chi2 {
            histogram: one(512..512 + 7874)
        }
    );
    assert_eq!(Kernel::chi2_over_centrist(&spec("gist")), Kernel::Linear);
    assert_eq!(Kernel::chi2_over_centrist(&spec("file")), Kernel::Linear);
}

fn synthetic_summary(extra: &[&str]) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut args = vec!["categorize", "--train", "synthetic", "--method", "both"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let (ok, _, stderr) = l1place(&args);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn cli_default_codes_in_chi2_coordinates_and_records_the_kernel() {
    let s = synthetic_summary(&[]);
    assert_eq!(
        s["kernel"]["Chi2"]["histogram"][0]["end"], 15748,
        "{}",
        s["kernel"]
    );
    assert!(
        s["pca"].as_u64().is_some(),
        "a kernel needs a size: {}",
        s["pca"]
    );
    let l1 = s["l1"]["mean_class_accuracy"].as_f64().unwrap();
    eprintln!("synthetic split, default (χ² kernel): l1 {l1:.3}");
    // Measured 0.875 (120 test images); asserted with a margin of 9 images.
    assert!(l1 >= 0.8, "l1 {l1}");
    let linear = synthetic_summary(&["--kernel", "linear"]);
    assert_eq!(linear["kernel"], "Linear");
    let unprojected = synthetic_summary(&["--pca", "0"]);
    assert_eq!(unprojected["kernel"], "Linear");
}
