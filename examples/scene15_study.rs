//! Scene-15 categorization study: describes train/ and test/ once per descriptor (cached as
//! .npy under $STUDY_CACHE, default /tmp/scene15-cache), then runs the 1-NN baseline and the
//! ℓ1 classifier for each rule and λ, printing mean per-class accuracy and ms per test image.
//!
//! `cargo run --release --example scene15_study -- ROOT DESCRIPTORS LAMBDAS [RULES] [PER_CLASS]`
//! e.g. `... ../shared/datasets/scene15 gist,hog:64x64 0.01,0.02,0.05 sum,residual 0`
//! (PER_CLASS > 0 keeps only that many test images per class).

use l1place::datasets::{labelled_folders, read_matrix, write_npy, FeatureMatrix, Orientation};
use l1place::features::{DescriptorSpec, Extractor};
use l1place::tasks::categorize::{evaluate, CategorizeSettings, Categorizer, Method, Rule};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn describe(spec: DescriptorSpec, paths: &[PathBuf], cache: &Path) -> Vec<Vec<f64>> {
    if let Ok(m) = read_matrix(cache, Orientation::RowPerFrame) {
        return (0..m.cols).map(|k| m.column(k).to_vec()).collect();
    }
    let started = Instant::now();
    let extractor = Extractor::new(spec).expect("descriptor");
    let described = extractor
        .describe_paths(paths, false, &|_| {})
        .expect("describe");
    eprintln!(
        "described {} images with {spec} in {:.1} s",
        paths.len(),
        started.elapsed().as_secs_f64()
    );
    let rows = extractor.dim();
    let matrix = FeatureMatrix {
        rows,
        cols: described.descriptors.len(),
        data: described.descriptors.concat(),
    };
    write_npy(cache, &matrix, Orientation::RowPerFrame).expect("write cache");
    described.descriptors
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(args.get(1).expect("ROOT"));
    let specs: Vec<DescriptorSpec> = args
        .get(2)
        .map_or("gist", String::as_str)
        .split(',')
        .map(|s| s.parse().expect("descriptor"))
        .collect();
    let lambdas: Vec<f64> = args
        .get(3)
        .map_or("0.02", String::as_str)
        .split(',')
        .map(|s| s.parse().expect("lambda"))
        .collect();
    let rules: Vec<Rule> = args
        .get(4)
        .map_or("sum", String::as_str)
        .split(',')
        .map(|s| match s {
            "sum" => Rule::Sum,
            "residual" => Rule::Residual,
            other => panic!("rule {other}"),
        })
        .collect();
    let per_class: usize = args.get(5).map_or(0, |s| s.parse().expect("PER_CLASS"));
    let centers: Vec<bool> = args
        .get(6)
        .map_or("1", String::as_str)
        .split(',')
        .map(|s| s == "1")
        .collect();
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    std::fs::create_dir_all(&cache).expect("cache folder");
    let train = labelled_folders(&root.join("train")).expect("train");
    let mut test = labelled_folders(&root.join("test")).expect("test");
    assert_eq!(train.classes, test.classes);
    if per_class > 0 {
        let mut seen = vec![0; test.classes.len()];
        test.items.retain(|(_, c)| {
            seen[*c] += 1;
            seen[*c] <= per_class
        });
    }
    let train_paths: Vec<PathBuf> = train.items.iter().map(|(p, _)| p.clone()).collect();
    let train_labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_paths: Vec<PathBuf> = test.items.iter().map(|(p, _)| p.clone()).collect();
    let test_labels: Vec<usize> = test.items.iter().map(|(_, c)| *c).collect();
    println!("descriptor\tmethod\trule\tlambda\tmean_class_acc\taccuracy\tno_decision\tms_per_test\tsteps");
    for spec in specs {
        let tag = spec.to_string().replace(':', "_");
        let a = describe(spec, &train_paths, &cache.join(format!("{tag}-train.npy")));
        let b_all = describe(
            spec,
            &test_paths,
            &cache.join(format!("{tag}-test{per_class}.npy")),
        );
        let mut runs = Vec::new();
        for &center in &centers {
            runs.push((Method::Nn, Rule::Sum, lambdas[0], center));
            for &rule in &rules {
                for &lambda in &lambdas {
                    runs.push((Method::L1, rule, lambda, center));
                }
            }
        }
        for (method, rule, lambda, center) in runs {
            let settings = CategorizeSettings {
                method,
                rule,
                lambda,
                center,
                ..CategorizeSettings::default()
            };
            let model = Categorizer::new(
                settings,
                &a,
                &train_labels,
                train.classes.len(),
                Some(&train.classes),
            )
            .expect("model");
            let started = Instant::now();
            let records = model.classify_all(&b_all, &|| {}).expect("classify");
            let wall = started.elapsed().as_secs_f64();
            let m = evaluate(&records, &test_labels, &train.classes).expect("evaluate");
            let steps =
                records.iter().map(|r| r.steps).sum::<usize>() as f64 / records.len() as f64;
            // ms per test image: summed per-image time (one core's view).
            let ms = records.iter().map(|r| r.seconds).sum::<f64>() * 1e3 / records.len() as f64;
            println!(
                "{spec}\tcenter={center}\t{method:?}\t{rule:?}\t{lambda}\t{:.4}\t{:.4}\t{:.4}\t{ms:.1}\t{steps:.0}\t(wall {wall:.1}s)",
                m.mean_class_accuracy, m.accuracy, m.no_decision_rate
            );
            if method == Method::Nn {
                continue;
            }
            // Same codes without abstaining: how much the no-decision rule costs.
            let forced: Vec<_> = records
                .iter()
                .map(|r| {
                    let mut r = r.clone();
                    r.prediction = Some(r.best);
                    r
                })
                .collect();
            let f = evaluate(&forced, &test_labels, &train.classes).expect("evaluate");
            println!(
                "{spec}\tcenter={center}\t{method:?}\t{rule:?}\t{lambda}\t{:.4}\t{:.4}\t(no abstain)",
                f.mean_class_accuracy, f.accuracy
            );
        }
    }
}
