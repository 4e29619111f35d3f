//! Keyframe selector study: kept fraction and coverage of every (rule, λ rule, λ, τ) setting
//! on the synthetic world (place coverage), rtabmap-corridor (its ground-truth matrix) and
//! Nordland summer + winter (`aligned:2`), GIST descriptors cached under $STUDY_CACHE
//! (default /tmp/keyframe-cache). Settings are chosen on one set and reported on the others.
//!
//! `cargo run --release --example keyframe_study -- DATASETS SETS RULES LAMBDAS TAUS`, e.g.
//! `... ../shared/datasets synthetic,corridor innovation:absolute,concentration:relative
//! 0.028,0.05 0.1,0.2,0.3` (SETS from synthetic, corridor, nordland); `STUDY_STRIDES=4,5`
//! adds the content-blind rows "keep every K-th frame".

use l1place::datasets::{
    load_frames, parse_sources, read_matrix, write_npy, FeatureMatrix, GroundTruth,
    GroundTruthSpec, Orientation, Source, SyntheticConfig,
};
use l1place::features::DescriptorSpec;
use l1place::tasks::keyframes::{
    ground_truth_coverage, place_coverage, select, KeyframeRule, KeyframeSettings, LambdaRule,
};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

enum Truth {
    Places(Vec<usize>),
    Loops(GroundTruth),
}

fn cached(file: &Path, load: impl FnOnce() -> Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    if let Ok(m) = read_matrix(file, Orientation::RowPerFrame) {
        return (0..m.cols).map(|k| m.column(k).to_vec()).collect();
    }
    let d = load();
    let matrix = FeatureMatrix {
        rows: d[0].len(),
        cols: d.len(),
        data: d.concat(),
    };
    write_npy(file, &matrix, Orientation::RowPerFrame).expect("write cache");
    d
}

fn set(name: &str, root: &Path, cache: &Path) -> (Vec<Vec<f64>>, Truth) {
    let file = cache.join(format!("{name}-gist.npy"));
    let describe = |source: &Source| {
        let started = Instant::now();
        let frames = load_frames(
            source,
            DescriptorSpec::Gist,
            &SyntheticConfig::default(),
            false,
            &|_, _| {},
        )
        .expect("frames");
        eprintln!(
            "{name}: described in {:.0} s",
            started.elapsed().as_secs_f64()
        );
        frames
    };
    match name {
        "synthetic" => {
            let frames = describe(&Source::Synthetic);
            let place = frames.world.as_ref().expect("world").place.clone();
            (frames.descriptors, Truth::Places(place))
        }
        "corridor" => {
            let dir = root.join("rtabmap-corridor");
            let gt = dir.join("ground_truth.bmp");
            let source = parse_sources(&[dir.display().to_string()])
                .unwrap()
                .excluding(std::slice::from_ref(&gt));
            let d = cached(&file, || describe(&source).descriptors);
            let truth = GroundTruthSpec::File(gt)
                .load_loop(d.len(), None, 0)
                .unwrap();
            (d, Truth::Loops(truth))
        }
        "nordland" => {
            let dir = root.join("nordland");
            let source = parse_sources(&[
                dir.join("summer").display().to_string(),
                dir.join("winter").display().to_string(),
            ])
            .unwrap();
            let d = cached(&file, || describe(&source).descriptors);
            (
                d.clone(),
                Truth::Loops(GroundTruth::aligned_loop(d.len() / 2, 2)),
            )
        }
        other => panic!("set {other}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(&args[1]);
    let cache = PathBuf::from(
        std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/keyframe-cache".into()),
    );
    std::fs::create_dir_all(&cache).unwrap();
    let list = |k: usize| args[k].split(',').map(str::to_string).collect::<Vec<_>>();
    let rules: Vec<(KeyframeRule, LambdaRule)> = list(3)
        .iter()
        .map(|s| {
            let (r, l) = s.split_once(':').unwrap();
            let r = match r {
                "innovation" => KeyframeRule::Innovation,
                "concentration" => KeyframeRule::Concentration,
                o => panic!("rule {o}"),
            };
            let l = match l {
                "absolute" => LambdaRule::Absolute,
                "relative" => LambdaRule::Relative,
                o => panic!("lambda rule {o}"),
            };
            (r, l)
        })
        .collect();
    let lambdas: Vec<f64> = list(4).iter().map(|s| s.parse().unwrap()).collect();
    let taus: Vec<f64> = list(5).iter().map(|s| s.parse().unwrap()).collect();
    println!("set\trule\tlambda_rule\tlambda\ttau\tframes\tkept_fraction\tcoverage\tms_per_frame");
    // `$STUDY_STRIDES` (e.g. 4,5,6): also report the content-blind baseline that keeps every
    // K-th frame, to show what each coverage measure asks of a selector.
    let strides: Vec<usize> = std::env::var("STUDY_STRIDES")
        .map(|s| s.split(',').map(|k| k.parse().expect("stride")).collect())
        .unwrap_or_default();
    for name in list(2) {
        let (d, truth) = set(&name, &root, &cache);
        for &k in &strides {
            let kept: Vec<bool> = (0..d.len()).map(|i| i % k == 0).collect();
            let fraction = kept.iter().filter(|&&x| x).count() as f64 / kept.len() as f64;
            let coverage = match &truth {
                Truth::Places(p) => place_coverage(&kept, p),
                Truth::Loops(t) => ground_truth_coverage(&kept, t),
            };
            println!(
                "{name}\tstride {k}\t-\t-\t-\t{}\t{fraction:.3}\t{coverage:.3}\t0",
                d.len()
            );
        }
        let mut grid = Vec::new();
        for &(rule, lambda_rule) in &rules {
            for &lambda in &lambdas {
                for &tau in &taus {
                    grid.push(KeyframeSettings {
                        lambda,
                        tau,
                        rule,
                        lambda_rule,
                    });
                }
            }
        }
        let rows: Vec<String> = grid
            .par_iter()
            .map(|s| {
                let started = Instant::now();
                let records = select(s, &d).unwrap();
                let ms = started.elapsed().as_secs_f64() * 1e3 / d.len() as f64;
                let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
                let fraction = kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64;
                let coverage = match &truth {
                    Truth::Places(p) => place_coverage(&kept, p),
                    Truth::Loops(t) => ground_truth_coverage(&kept, t),
                };
                format!(
                    "{name}\t{:?}\t{:?}\t{}\t{}\t{}\t{fraction:.3}\t{coverage:.3}\t{ms:.2}",
                    s.rule,
                    s.lambda_rule,
                    s.lambda,
                    s.tau,
                    d.len()
                )
            })
            .collect();
        for r in rows {
            println!("{r}");
        }
    }
}
