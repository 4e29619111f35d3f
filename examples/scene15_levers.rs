//! Scene-15 descriptor levers, measured by cross-validation inside the 1,500 training images
//! only (the test split is not read unless `TEST` is given): for each configuration, λ is
//! chosen per rule by [`select_lambda`] and the CV mean per-class accuracy of the sum rule,
//! the residual rule and the cosine 1-NN are printed. A configuration is
//! `PART[+PART…][@K[~W]][|mirror]`: parts are `centrist` (the library's, census codes 0 and
//! 255 left out), `centrist256` (all 256 codes, the first round's descriptor, read from its
//! cache `centrist_2-train.npy` / `-test.npy` only), `gist`, `phog`, each optionally `*WEIGHT` (every part is
//! unit-norm before weighting; the concatenation is renormalised); `@K` a PCA to K axes fitted
//! on each fold's training part, `~W` its whitening strength; `|mirror` adds the left–right
//! mirrored training images as extra atoms of the same class (never held out: a held-out
//! image's mirror is not in its fold's dictionary). Descriptors are read from / written to
//! $STUDY_CACHE (default /tmp/scene15-cache), as `scene15_study` does.
//!
//! `cargo run --release --example scene15_levers -- ROOT CONFIGS LAMBDAS FOLDS HELD [TEST]`,
//! e.g. `... ../shared/datasets/scene15 'centrist@256;centrist254+gist*0.7@256~0.5'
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

fn unit(mut v: Vec<f64>) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter_mut().for_each(|x| *x /= n);
    v
}

struct Config {
    parts: Vec<(String, f64)>,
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
    let parts = s
        .split('+')
        .map(|p| match p.split_once('*') {
            Some((n, w)) => (n.to_string(), w.parse().unwrap()),
            None => (p.to_string(), 1.0),
        })
        .collect();
    Config {
        parts,
        pca,
        whiten,
        mirror,
    }
}

struct Sets {
    root: PathBuf,
    cache: PathBuf,
    train: Vec<PathBuf>,
    test: Vec<PathBuf>,
}

impl Sets {
    fn part(&self, name: &str, side: &str) -> Vec<Vec<f64>> {
        let (spec, legacy) = match name {
            "centrist" => ("centrist:2", false),
            "centrist256" => ("centrist:2", true),
            "gist" => ("gist", false),
            "phog" => ("phog:3", false),
            other => panic!("part {other}"),
        };
        let spec: DescriptorSpec = spec.parse().unwrap();
        let tag = spec.to_string().replace(':', "_");
        let (paths, mirror) = match side {
            "train" => (&self.train, false),
            "test" => (&self.test, false),
            _ => (&self.train, true),
        };
        if legacy {
            let file = self.cache.join(format!("{tag}-{side}.npy"));
            let m = read_matrix(&file, Orientation::RowPerFrame).expect("legacy cache");
            return (0..m.cols).map(|k| m.column(k).to_vec()).collect();
        }
        let dim = spec.dim().unwrap();
        let file = self.cache.join(format!("{tag}-{dim}-{side}.npy"));
        cached(spec, paths, &file, mirror)
    }

    fn descriptors(&self, config: &Config, side: &str) -> Vec<Vec<f64>> {
        let parts: Vec<(Vec<Vec<f64>>, f64)> = config
            .parts
            .iter()
            .map(|(n, w)| (self.part(n, side), *w))
            .collect();
        (0..parts[0].0.len())
            .map(|i| {
                let mut v = Vec::new();
                for (p, w) in &parts {
                    v.extend(p[i].iter().map(|x| x * w));
                }
                unit(v)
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
        root,
        cache,
        train: train.items.iter().map(|(p, _)| p.clone()).collect(),
        test: test.items.iter().map(|(p, _)| p.clone()).collect(),
    };
    let _ = &sets.root;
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
