//! Scene-15 descriptor levers, measured by cross-validation inside the 1,500 training images
//! only (the test split is not read unless `TEST` is given): for each configuration, λ is
//! chosen per rule by [`select_lambda`] and the CV mean per-class accuracy of the sum rule,
//! the residual rule and the cosine 1-NN are printed. A configuration is
//! `SPEC[@K[~W]][|mirror]`: `SPEC` any descriptor spec of the library, e.g. `centrist`,
//! `centrist+gist*0.6` or `centrist^0.5+gist^0.5*0.6` (a concatenation is combined from its
//! cached parts by `ConcatSpec::combine`, the code `describe` runs); `@K` a PCA to K axes fitted
//! on each fold's training part, `~W` its whitening strength; `|mirror` adds the left–right
//! mirrored training images as extra atoms of the same class (never held out: a held-out
//! image's mirror is not in its fold's dictionary). Descriptors are read from / written to
//! $STUDY_CACHE (default /tmp/scene15-cache), as `scene15_study` does.
//!
//! `cargo run --release --example scene15_levers -- ROOT CONFIGS LAMBDAS FOLDS HELD [TEST]`,
//! e.g. `... ../shared/datasets/scene15 'centrist@256;centrist+gist*0.6@256~0.5'
//! 0.02,0.05,0.1 5 3` (configurations separated by `;`). With `TEST=1` the last
//! configuration is also trained on all 1,500 and evaluated once on the test split with the
//! CV-chosen λ of each rule, printing the time per test image.

use l1place::datasets::{labelled_folders, read_matrix, write_npy, FeatureMatrix, Orientation};
use l1place::features::{load_grey, DescriptorSpec, Extractor, GreyImage};
use l1place::tasks::categorize::{
    evaluate, select_lambdas, CategorizeSettings, Categorizer, Method, Rule, SelectionSettings,
};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn cached(spec: DescriptorSpec, paths: &[PathBuf], file: &Path, mirror: bool) -> Vec<Vec<f64>> {
    if let Ok(m) = read_matrix(file, Orientation::RowPerFrame) {
        return (0..m.cols).map(|k| m.column(k).to_vec()).collect();
    }
    let started = Instant::now();
    let extractor = Extractor::new(spec).expect("descriptor");
    let described: Vec<Vec<f64>> = paths
        .par_iter()
        .map(|p| {
            let image = load_grey(p).expect("image");
            let image = if mirror { flipped(&image) } else { image };
            extractor.describe(&image).expect("describe")
        })
        .collect();
    eprintln!(
        "described {} images with {spec}{} in {:.1} s",
        paths.len(),
        if mirror { " (mirrored)" } else { "" },
        started.elapsed().as_secs_f64()
    );
    let matrix = FeatureMatrix {
        rows: extractor.dim(),
        cols: described.len(),
        data: described.concat(),
    };
    write_npy(file, &matrix, Orientation::RowPerFrame).expect("write cache");
    described
}

fn flipped(image: &GreyImage) -> GreyImage {
    let w = image.width;
    GreyImage::from_fn(w, image.height, |x, y| image.get(w - 1 - x, y))
}

struct Config {
    spec: DescriptorSpec,
    pca: Option<usize>,
    whiten: f64,
    mirror: bool,
}

fn parse(s: &str) -> Config {
    let (s, mirror) = match s.split_once('|') {
        Some((s, m)) => (s, m == "mirror"),
        None => (s, false),
    };
    let (s, pca, whiten) = match s.split_once('@') {
        Some((s, p)) => match p.split_once('~') {
            Some((k, w)) => (s, Some(k.parse().unwrap()), w.parse().unwrap()),
            None => (s, Some(p.parse().unwrap()), 0.0),
        },
        None => (s, None, 0.0),
    };
    Config {
        spec: s.parse().expect("descriptor spec"),
        pca,
        whiten,
        mirror,
    }
}

struct Sets {
    cache: PathBuf,
    train: Vec<PathBuf>,
    test: Vec<PathBuf>,
}

impl Sets {
    /// A single descriptor of every image of `side` (train, test or mirror), cached.
    fn single(&self, spec: DescriptorSpec, side: &str) -> Vec<Vec<f64>> {
        let tag = spec.to_string().replace(':', "_");
        let (paths, mirror) = match side {
            "train" => (&self.train, false),
            "test" => (&self.test, false),
            _ => (&self.train, true),
        };
        let dim = spec.dim().unwrap();
        let file = self.cache.join(format!("{tag}-{dim}-{side}.npy"));
        cached(spec, paths, &file, mirror)
    }

    /// The descriptors of `config.spec`: a concatenation is combined from its cached parts by
    /// the library's own [`ConcatSpec::combine`], so the study measures exactly the spec.
    fn descriptors(&self, config: &Config, side: &str) -> Vec<Vec<f64>> {
        let DescriptorSpec::Concat(concat) = config.spec else {
            return self.single(config.spec, side);
        };
        let parts: Vec<Vec<Vec<f64>>> = concat
            .parts()
            .map(|p| self.single(p.kind.spec(), side))
            .collect();
        (0..parts[0].len())
            .map(|i| {
                let row: Vec<&[f64]> = parts.iter().map(|p| p[i].as_slice()).collect();
                concat.combine(&row).expect("combine")
            })
            .collect()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(&args[1]);
    let configs: Vec<(String, Config)> = args[2]
        .split(';')
        .map(|s| (s.to_string(), parse(s)))
        .collect();
    let grid: Vec<f64> = args[3].split(',').map(|s| s.parse().unwrap()).collect();
    let folds: usize = args[4].parse().unwrap();
    let held: usize = args[5].parse().unwrap();
    let final_test = args.get(6).is_some_and(|s| s == "1");
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    std::fs::create_dir_all(&cache).unwrap();
    let train = labelled_folders(&root.join("train")).unwrap();
    let test = labelled_folders(&root.join("test")).unwrap();
    let classes = train.classes.len();
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_labels: Vec<usize> = test.items.iter().map(|(_, c)| *c).collect();
    let sets = Sets {
        cache,
        train: train.items.iter().map(|(p, _)| p.clone()).collect(),
        test: test.items.iter().map(|(p, _)| p.clone()).collect(),
    };
    let selection = SelectionSettings {
        folds,
        grid: grid.clone(),
        held_out_per_class: Some(held),
    };
    println!(
        "config\tsum_lambda\tsum_cv\tresidual_lambda\tresidual_cv\tnn_cv\tsum_cv_grid\tseconds"
    );
    let mut last = None;
    for (name, config) in &configs {
        let started = Instant::now();
        let mut a = sets.descriptors(config, "train");
        let mut la = labels.clone();
        let extra = if config.mirror {
            Some(sets.descriptors(config, "mirror"))
        } else {
            None
        };
        let settings = CategorizeSettings {
            pca: config.pca,
            whiten: config.whiten,
            ..CategorizeSettings::default()
        };
        let variants = [
            (Method::L1, Rule::Sum),
            (Method::L1, Rule::Residual),
            (Method::Nn, Rule::Sum),
        ];
        let mut chosen = select_lambdas(
            &settings,
            &selection,
            &a,
            &labels,
            extra.as_deref(),
            classes,
            &variants,
        )
        .unwrap();
        let (nn, res, sum) = (
            chosen.pop().unwrap(),
            chosen.pop().unwrap(),
            chosen.pop().unwrap(),
        );
        let best = |s: &l1place::tasks::categorize::LambdaSelection| {
            s.grid
                .iter()
                .position(|&l| l == s.lambda)
                .map_or(f64::NAN, |k| s.mean_class_accuracy[k])
        };
        println!(
            "{name}\t{}\t{:.3}\t{}\t{:.3}\t{:.3}\t{:?}\t{:.0}",
            sum.lambda,
            best(&sum),
            res.lambda,
            best(&res),
            nn.mean_class_accuracy[0],
            sum.mean_class_accuracy
                .iter()
                .map(|v| (v * 1e3).round() / 1e3)
                .collect::<Vec<_>>(),
            started.elapsed().as_secs_f64()
        );
        if let Some(m) = extra {
            a.extend(m);
            la.extend(labels.iter().copied());
        }
        last = Some((config, a, la, sum.lambda, res.lambda));
    }
    if !final_test {
        return;
    }
    let (config, a, la, sum_lambda, res_lambda) = last.unwrap();
    let b = sets.descriptors(config, "test");
    for (method, rule, lambda) in [
        (Method::Nn, Rule::Sum, sum_lambda),
        (Method::L1, Rule::Sum, sum_lambda),
        (Method::L1, Rule::Residual, res_lambda),
    ] {
        let settings = CategorizeSettings {
            method,
            rule,
            lambda,
            pca: config.pca,
            whiten: config.whiten,
            ..CategorizeSettings::default()
        };
        let model = Categorizer::new(settings, &a, &la, classes, Some(&train.classes)).unwrap();
        let started = Instant::now();
        let records = model.classify_all(&b, &|| {}).unwrap();
        let wall = started.elapsed().as_secs_f64();
        let m = evaluate(&records, &test_labels, &train.classes).unwrap();
        let n = records.len() as f64;
        let ms = records.iter().map(|r| r.seconds).sum::<f64>() * 1e3 / n;
        let steps = records.iter().map(|r| r.steps).sum::<usize>() as f64 / n;
        println!(
            "TEST {method:?} {rule:?} λ={lambda}: mean class acc {:.4}, accuracy {:.4}, no decision {:.4}, {ms:.2} ms/image (summed per-image), {steps:.0} steps, wall {wall:.1} s for {} images, {} atoms",
            m.mean_class_accuracy, m.accuracy, m.no_decision_rate, records.len(), a.len()
        );
    }
}
