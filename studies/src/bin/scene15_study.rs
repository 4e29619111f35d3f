//! Scene-15 categorization study with honest model selection: for each descriptor (optionally
//! followed by `@K`, a PCA to K components fitted on the training split), λ is chosen for each
//! rule by k-fold cross-validation inside the 1,500 training images only
//! ([`select_lambda`]); then the test split is classified once with the chosen λ by the ℓ1
//! rules and the cosine 1-NN baseline. Descriptors are cached as .npy under $STUDY_CACHE
//! (default /tmp/scene15-cache).
//!
//! `cargo run --release -p l1place-studies --bin scene15_study -- ROOT DESCRIPTORS LAMBDAS [RULES] [FOLDS]
//! [HELD_OUT_PER_CLASS] [TEST_PER_CLASS]`, e.g.
//! `... ../shared/datasets/scene15 centrist:2@256,phog:3,gist 0.01,0.02,0.05,0.1 sum,residual 5 4 0`
//! (HELD_OUT_PER_CLASS caps the held-out images scored per class and fold, 0 = all;
//! TEST_PER_CLASS > 0 keeps only that many test images per class, for quick looks).

use anyhow::{bail, Context, Result};
use l1place::datasets::{labelled_folders, read_matrix, write_npy, FeatureMatrix, Orientation};
use l1place::features::{DescriptorSpec, Extractor};
use l1place::tasks::categorize::{
    evaluate, select_lambda, CategorizeSettings, Categorizer, Method, Rule, SelectionSettings,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn describe(spec: DescriptorSpec, paths: &[PathBuf], cache: &Path) -> Result<Vec<Vec<f64>>> {
    if let Ok(m) = read_matrix(cache, Orientation::RowPerFrame) {
        return Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect());
    }
    let started = Instant::now();
    let extractor = Extractor::new(spec)?;
    let described = extractor.describe_paths(paths, false, &|_| {})?;
    eprintln!(
        "described {} images with {spec} in {:.1} s ({:.2} ms/image)",
        paths.len(),
        started.elapsed().as_secs_f64(),
        started.elapsed().as_secs_f64() * 1e3 / paths.len() as f64
    );
    let matrix = FeatureMatrix {
        rows: extractor.dim(),
        cols: described.descriptors.len(),
        data: described.descriptors.concat(),
    };
    write_npy(cache, &matrix, Orientation::RowPerFrame)
        .with_context(|| format!("descriptor cache {}", cache.display()))?;
    Ok(described.descriptors)
}

/// The comma-separated values of an optional argument (`default` when absent), each parsed.
fn list<T>(
    arg: Option<&String>,
    default: &str,
    parse: impl Fn(&str) -> Result<T>,
) -> Result<Vec<T>> {
    arg.map_or(default, String::as_str)
        .split(',')
        .map(parse)
        .collect()
}

/// An optional numeric argument, `default` when absent.
fn count(arg: Option<&String>, default: usize, what: &str) -> Result<usize> {
    arg.map_or(Ok(default), |s| {
        s.parse().with_context(|| format!("{what} {s:?}"))
    })
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let Some(root) = args.get(1).map(PathBuf::from) else {
        bail!(
            "usage: ROOT DESCRIPTORS LAMBDAS [RULES] [FOLDS] [HELD_OUT_PER_CLASS] [TEST_PER_CLASS]"
        );
    };
    let configs: Vec<(DescriptorSpec, Option<usize>)> = list(args.get(2), "gist", |s| {
        let (spec, pca) = match s.split_once('@') {
            Some((spec, k)) => (
                spec,
                Some(k.parse().with_context(|| format!("PCA size {k:?}"))?),
            ),
            None => (s, None),
        };
        Ok((
            spec.parse()
                .with_context(|| format!("descriptor {spec:?}"))?,
            pca,
        ))
    })?;
    let grid: Vec<f64> = list(args.get(3), "0.01,0.02,0.05,0.1", |s| {
        s.parse().with_context(|| format!("lambda {s:?}"))
    })?;
    let rules: Vec<Rule> = list(args.get(4), "sum", |s| match s {
        "sum" => Ok(Rule::Sum),
        "residual" => Ok(Rule::Residual),
        other => bail!("rule {other}: sum or residual"),
    })?;
    let folds = count(args.get(5), 5, "FOLDS")?;
    let held = count(args.get(6), 0, "HELD_OUT_PER_CLASS")?;
    let per_class = count(args.get(7), 0, "TEST_PER_CLASS")?;
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    std::fs::create_dir_all(&cache).with_context(|| format!("cache folder {}", cache.display()))?;
    let train = labelled_folders(&root.join("train"))?;
    let test = labelled_folders(&root.join("test"))?;
    if train.classes != test.classes {
        bail!("train and test hold different classes");
    }
    // The first TEST_PER_CLASS test images of each class (all when 0).
    let mut seen = vec![0; test.classes.len()];
    let keep: Vec<bool> = test
        .items
        .iter()
        .map(|(_, c)| {
            seen[*c] += 1;
            per_class == 0 || seen[*c] <= per_class
        })
        .collect();
    let classes = train.classes.len();
    let train_paths: Vec<PathBuf> = train.items.iter().map(|(p, _)| p.clone()).collect();
    let train_labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_paths: Vec<PathBuf> = test.items.iter().map(|(p, _)| p.clone()).collect();
    let test_labels: Vec<usize> = test
        .items
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|((_, c), _)| *c)
        .collect();
    let selection = SelectionSettings {
        folds,
        grid,
        held_out_per_class: (held > 0).then_some(held),
    };
    println!("descriptor\tpca\tmethod\trule\tlambda\tcv_mean_class_acc\ttest_mean_class_acc\ttest_accuracy\tno_decision\tms_per_test\tsteps");
    for (spec, pca) in configs {
        let tag = spec.to_string().replace(':', "_");
        let a = describe(spec, &train_paths, &cache.join(format!("{tag}-train.npy")))?;
        let b: Vec<Vec<f64>> = describe(spec, &test_paths, &cache.join(format!("{tag}-test.npy")))?
            .into_iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(d, _)| d)
            .collect();
        let mut runs = vec![(Method::Nn, Rule::Sum)];
        runs.extend(rules.iter().map(|&r| (Method::L1, r)));
        for (method, rule) in runs {
            let base = CategorizeSettings {
                method,
                rule,
                pca,
                ..CategorizeSettings::default()
            };
            let (lambda, cv) = if method == Method::L1 {
                let started = Instant::now();
                let s = select_lambda(&base, &selection, &a, &train_labels, classes)?;
                eprintln!(
                    "{spec} pca={pca:?} {rule:?}: CV over {:?} -> {:?} no-decision {:?} ({} held out, {:.0} s)",
                    s.grid,
                    s.mean_class_accuracy
                        .iter()
                        .map(|v| (v * 1e3).round() / 1e3)
                        .collect::<Vec<_>>(),
                    s.no_decision_rate
                        .iter()
                        .map(|v| (v * 1e3).round() / 1e3)
                        .collect::<Vec<_>>(),
                    s.held_out,
                    started.elapsed().as_secs_f64()
                );
                let best = s
                    .grid
                    .iter()
                    .position(|&l| l == s.lambda)
                    .map_or(f64::NAN, |k| s.mean_class_accuracy[k]);
                (s.lambda, best)
            } else {
                (base.lambda, f64::NAN)
            };
            let settings = CategorizeSettings { lambda, ..base };
            let model =
                Categorizer::new(settings, &a, &train_labels, classes, Some(&train.classes))?;
            let started = Instant::now();
            let records = model.classify_all(&b, &|| {})?;
            let wall = started.elapsed().as_secs_f64();
            let m = evaluate(&records, &test_labels, &train.classes)?;
            let n = records.len() as f64;
            let steps = records.iter().map(|r| r.steps).sum::<usize>() as f64 / n;
            // ms per test image: summed per-image time (one core's view).
            let ms = records.iter().map(|r| r.seconds).sum::<f64>() * 1e3 / n;
            println!(
                "{spec}\t{}\t{method:?}\t{rule:?}\t{lambda}\t{cv:.4}\t{:.4}\t{:.4}\t{:.4}\t{ms:.1}\t{steps:.0}\t(wall {wall:.1}s)",
                pca.map_or("-".to_string(), |k| k.to_string()),
                m.mean_class_accuracy,
                m.accuracy,
                m.no_decision_rate
            );
        }
    }
    Ok(())
}
