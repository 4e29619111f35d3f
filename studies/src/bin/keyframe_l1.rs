//! Keyframe λ screening by the descriptors' spread (decision 25, third grid): as
//! `keyframe_scale`, plus the λ label `l1`, λ = LAMBDA/m with m the set's mean ‖b‖₁ of the unit
//! descriptors (the per-frame rule `λ = c/‖b‖₁` with its mean statistic, given to the selector as
//! absolute), and a first line per set with the mean of ‖b‖₁/√n (1 for a flat vector, lower for
//! a peaky one) and the mean cosine of consecutive frames.
//!
//! `cargo run --release -p l1place-studies --bin keyframe_l1 -- DATASETS SETS RULES LAMBDAS TAUS`, e.g.
//! `... ../shared/datasets synthetic:gist,corridor:thumb:8x6 concentration:relative 0.2,0.3
//! 0.5,0.6` (sets: synthetic, corridor, nordland; SETS separated by commas).

use l1place::datasets::{
    load_frames, parse_sources, read_matrix, write_npy, FeatureMatrix, GroundTruth,
    GroundTruthSpec, Orientation, Source, SyntheticConfig,
};
use l1place::features::{load_grey, DescriptorSpec};
use l1place::tasks::coverage::{still_steps, stride, Route};
use l1place::tasks::keyframes::LambdaRule;
use l1place::tasks::keyframes::{place_coverage, select, KeyframeRule, KeyframeSettings};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One set under one descriptor: descriptors, and how coverage is measured.
struct Set {
    descriptors: Vec<Vec<f64>>,
    places: Option<Vec<usize>>,
    still: Vec<bool>,
    truth: Option<GroundTruth>,
    two: bool,
}

impl Set {
    fn coverage(&self, kept: &[bool]) -> f64 {
        match &self.places {
            Some(p) => place_coverage(kept, p),
            None => Route {
                still: self.still.clone(),
                truth: self.truth.as_ref(),
                ..Route::new(kept.len(), self.two)
            }
            .coverage(kept),
        }
    }
}

fn load(name: &str, spec: DescriptorSpec, root: &Path, cache: &Path) -> Set {
    let (source, gt, two) = match name {
        "synthetic" => (Source::Synthetic, None, false),
        "corridor" => {
            let dir = root.join("rtabmap-corridor");
            let gt = dir.join("ground_truth.bmp");
            let source = parse_sources(&[dir.display().to_string()])
                .unwrap()
                .excluding(std::slice::from_ref(&gt));
            (source, Some(GroundTruthSpec::File(gt)), false)
        }
        "nordland" => {
            let dir = root.join("nordland");
            let s = [dir.join("summer"), dir.join("winter")].map(|p| p.display().to_string());
            (
                parse_sources(&s).unwrap(),
                Some(GroundTruthSpec::Aligned(2)),
                true,
            )
        }
        other => panic!("set {other}"),
    };
    let file = cache.join(format!("{name}-{}.npy", spec.to_string().replace(':', "_")));
    let (descriptors, places, paths) = match (read_matrix(&file, Orientation::RowPerFrame), name) {
        (Ok(m), n) if n != "synthetic" => {
            let d: Vec<Vec<f64>> = (0..m.cols).map(|k| m.column(k).to_vec()).collect();
            let paths = match &source {
                Source::Images(p) => p.clone(),
                _ => Vec::new(),
            };
            (d, None, paths)
        }
        _ => {
            let f = load_frames(
                &source,
                spec,
                &SyntheticConfig::default(),
                false,
                &|_, _| {},
            )
            .expect("frames");
            let matrix = FeatureMatrix {
                rows: f.dimension,
                cols: f.len(),
                data: f.descriptors.concat(),
            };
            write_npy(&file, &matrix, Orientation::RowPerFrame).expect("cache");
            let places = f.world.as_ref().map(|w| w.place.clone());
            let paths = f.names.iter().map(PathBuf::from).collect();
            (f.descriptors, places, paths)
        }
    };
    let still = match places {
        Some(_) => Vec::new(),
        None => {
            let images: Vec<_> = paths.par_iter().map(|p| load_grey(p).unwrap()).collect();
            still_steps(&images)
        }
    };
    let truth = gt.map(|g| g.load_loop(descriptors.len(), None, 0).unwrap());
    Set {
        descriptors,
        places,
        still,
        truth,
        two,
    }
}

fn values<T: std::str::FromStr>(arg: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    arg.split(',').map(|s| s.parse().unwrap()).collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(&args[1]);
    let cache = PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or("/tmp/keyframe-cache".into()));
    std::fs::create_dir_all(&cache).unwrap();
    let rules: Vec<(KeyframeRule, Result<LambdaRule, u8>)> = values::<String>(&args[3])
        .iter()
        .map(|s| {
            let (r, l) = s.split_once(':').unwrap();
            let r = clap::ValueEnum::from_str(r, true).unwrap();
            // `sqrt`: λ = LAMBDA/√n; `l1`: λ = LAMBDA/mean ‖b‖₁; `step`: λ = LAMBDA·s/√n, s the
            // mean √(1 − ρ²) of consecutive frames (all given as absolute).
            let l = match l {
                "sqrt" => Err(0),
                "l1" => Err(1),
                "step" => Err(2),
                l => Ok(clap::ValueEnum::from_str(l, true).unwrap()),
            };
            (r, l)
        })
        .collect();
    let lambdas: Vec<f64> = values(&args[4]);
    let taus: Vec<f64> = values(&args[5]);
    println!(
        "set\tdescriptor\trule\tlambda_rule\tlambda\ttau\tkept_fraction\tcoverage\tstride_coverage"
    );
    for pair in args[2].split(',') {
        let (name, spec) = pair.split_once(':').unwrap();
        let spec: DescriptorSpec = spec.parse().unwrap();
        let set = load(name, spec, &root, &cache);
        let unit = |d: &[f64]| {
            let n2 = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            d.iter().map(|v| v / n2).collect::<Vec<f64>>()
        };
        let units: Vec<Vec<f64>> = set.descriptors.iter().map(|d| unit(d)).collect();
        let count = units.len() as f64;
        let mean_l1 = units
            .iter()
            .map(|d| d.iter().map(|v| v.abs()).sum::<f64>())
            .sum::<f64>()
            / count;
        let cosines: Vec<f64> = units
            .windows(2)
            .map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| a * b).sum::<f64>())
            .collect();
        let steps = (count - 1.0).max(1.0);
        let consecutive = cosines.iter().sum::<f64>() / steps;
        let step = cosines
            .iter()
            .map(|r| (1.0 - r * r).max(0.0).sqrt())
            .sum::<f64>()
            / steps;
        let n = units[0].len() as f64;
        println!(
            "# {name}\t{spec}\tn {n}\tmean l1/sqrt(n) {:.3}\tmean consecutive cosine {consecutive:.3}\tstep {step:.3}",
            mean_l1 / n.sqrt()
        );
        let mut grid = Vec::new();
        for &(rule, lambda_rule) in &rules {
            for &lambda in &lambdas {
                for &tau in &taus {
                    let (value, label, l) = match lambda_rule {
                        Ok(l) => (lambda, format!("{l:?}"), l),
                        Err(0) => (lambda / n.sqrt(), "Sqrt".to_string(), LambdaRule::Absolute),
                        Err(1) => (lambda / mean_l1, "L1".to_string(), LambdaRule::Absolute),
                        Err(_) => (
                            lambda * step / n.sqrt(),
                            "Step".into(),
                            LambdaRule::Absolute,
                        ),
                    };
                    let s = KeyframeSettings {
                        lambda: value,
                        tau,
                        rule,
                        lambda_rule: l,
                    };
                    grid.push((s, label, lambda));
                }
            }
        }
        let rows: Vec<String> = grid
            .par_iter()
            .map(|(s, label, c)| {
                let records = select(s, &set.descriptors).unwrap();
                let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
                let k = kept.iter().filter(|&&x| x).count();
                let base = stride(kept.len(), k);
                format!(
                    "{name}\t{spec}\t{:?}\t{:?}\t{}\t{}\t{:.3}\t{:.3}\t{:.3}",
                    s.rule,
                    label,
                    c,
                    s.tau,
                    k as f64 / kept.len() as f64,
                    set.coverage(&kept),
                    set.coverage(&base)
                )
            })
            .collect();
        for r in rows {
            println!("{r}");
        }
    }
}
