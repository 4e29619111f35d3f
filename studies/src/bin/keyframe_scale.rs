//! Keyframe study across descriptors (decision 25): kept fraction and route coverage
//! (`tasks::coverage`) of every (rule, λ rule, λ, τ) setting, with the content-blind stride at
//! the same kept fraction beside it, for SET:DESCRIPTOR pairs, after a first line per set with
//! the mean ‖b‖₁/√n of the unit descriptors (1 for a flat vector, lower for a peaky one), the
//! mean cosine of consecutive frames, their mean step √(1 − ρ²) and the share of still steps
//! (`coverage::still_steps`; 0 for the synthetic world). Descriptors are cached
//! under $STUDY_CACHE (default /tmp/keyframe-cache).
//!
//! λ rules: the library's (`per-coordinate`, `relative`, `absolute`), or, given to the selector
//! as absolute, `sqrt` (λ = LAMBDA/√n), `l1` (λ = LAMBDA/m, m the set's mean ‖b‖₁ of the unit
//! descriptors) and `step` (λ = LAMBDA·s/√n, s the mean step of consecutive frames).
//!
//! Rules `stride:last`, `stride:nearest` and `stride:moving` are the content strides
//! (`tasks::content_stride`, no λ): LAMBDAS are read as their lags L; TAUS are `moving`'s still
//! shares q and not read by the other two (one row per lag, τ printed as 0).
//!
//! `cargo run --release -p l1place-studies --bin keyframe_scale -- DATASETS SETS RULES LAMBDAS
//! TAUS`, e.g. `... ../shared/datasets synthetic:gist,corridor:thumb:8x6
//! concentration:relative 0.2,0.3 0.5,0.6` (sets: synthetic, corridor, nordland; SETS
//! separated by commas).

use anyhow::{anyhow, bail, Context, Result};
use l1place::datasets::{
    load_frames, parse_sources, read_matrix, write_npy, FeatureMatrix, GroundTruth,
    GroundTruthSpec, Orientation, Source, SyntheticConfig,
};
use l1place::features::{load_grey, DescriptorSpec};
use l1place::tasks::content_stride::{select_by_content, StrideRule, StrideSettings};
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

fn load(name: &str, spec: DescriptorSpec, root: &Path, cache: &Path) -> Result<Set> {
    let (source, gt, two) = match name {
        "synthetic" => (Source::Synthetic, None, false),
        "corridor" => {
            let dir = root.join("rtabmap-corridor");
            let gt = dir.join("ground_truth.bmp");
            let source =
                parse_sources(&[dir.display().to_string()])?.excluding(std::slice::from_ref(&gt));
            (source, Some(GroundTruthSpec::File(gt)), false)
        }
        "nordland" => {
            let dir = root.join("nordland");
            let s = [dir.join("summer"), dir.join("winter")].map(|p| p.display().to_string());
            (parse_sources(&s)?, Some(GroundTruthSpec::Aligned(2)), true)
        }
        other => bail!("unknown set {other} (synthetic, corridor or nordland)"),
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
            )?;
            let matrix = FeatureMatrix {
                rows: f.dimension,
                cols: f.len(),
                data: f.descriptors.concat(),
            };
            write_npy(&file, &matrix, Orientation::RowPerFrame)?;
            let places = f.world.as_ref().map(|w| w.place.clone());
            let paths = f.names.iter().map(PathBuf::from).collect();
            (f.descriptors, places, paths)
        }
    };
    let still = match places {
        Some(_) => Vec::new(),
        None => {
            let images = paths
                .par_iter()
                .map(|p| load_grey(p).with_context(|| p.display().to_string()))
                .collect::<Result<Vec<_>>>()?;
            still_steps(&images)
        }
    };
    let truth = gt
        .map(|g| g.load_loop(descriptors.len(), None, 0))
        .transpose()?;
    Ok(Set {
        descriptors,
        places,
        still,
        truth,
        two,
    })
}

fn values<T: std::str::FromStr>(arg: &str) -> Result<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    arg.split(',')
        .map(|s| s.parse().map_err(|e| anyhow!("{s}: {e}")))
        .collect()
}

/// How a grid value becomes the selector's λ.
#[derive(Debug, Clone, Copy)]
enum Lambda {
    /// The library's own rule.
    Rule(LambdaRule),
    /// LAMBDA/√n.
    Sqrt,
    /// LAMBDA/m, m the set's mean ‖b‖₁ of the unit descriptors.
    L1,
    /// LAMBDA·s/√n, s the mean step √(1 − ρ²) of consecutive frames.
    Step,
}

/// A selector of the grid: an ℓ1 rule with its λ rule, or the content stride.
#[derive(Debug, Clone, Copy)]
enum Selector {
    /// `RULE:LAMBDA_RULE`.
    L1(KeyframeRule, Lambda),
    /// `stride:RULE`.
    Stride(StrideRule),
}

/// `RULE:LAMBDA_RULE`, e.g. `concentration:relative` or `innovation:sqrt`, or `stride:last`.
fn rule(arg: &str) -> Result<Selector> {
    let (r, l) = arg
        .split_once(':')
        .ok_or_else(|| anyhow!("{arg}: expected RULE:LAMBDA_RULE"))?;
    if r == "stride" {
        let reference = clap::ValueEnum::from_str(l, true).map_err(|e| anyhow!("{l}: {e}"))?;
        return Ok(Selector::Stride(reference));
    }
    let r = clap::ValueEnum::from_str(r, true).map_err(|e| anyhow!("{r}: {e}"))?;
    let l = match l {
        "sqrt" => Lambda::Sqrt,
        "l1" => Lambda::L1,
        "step" => Lambda::Step,
        l => Lambda::Rule(clap::ValueEnum::from_str(l, true).map_err(|e| anyhow!("{l}: {e}"))?),
    };
    Ok(Selector::L1(r, l))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, sets, rules, lambdas, taus] = args.as_slice() else {
        bail!("usage: keyframe_scale DATASETS SETS RULES LAMBDAS TAUS");
    };
    let root = PathBuf::from(root);
    let cache = PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or("/tmp/keyframe-cache".into()));
    std::fs::create_dir_all(&cache).with_context(|| cache.display().to_string())?;
    let rules = values::<String>(rules)?
        .iter()
        .map(|s| rule(s))
        .collect::<Result<Vec<_>>>()?;
    let lambdas: Vec<f64> = values(lambdas)?;
    let taus: Vec<f64> = values(taus)?;
    println!(
        "set\tdescriptor\trule\tlambda_rule\tlambda\ttau\tkept_fraction\tcoverage\tstride_coverage"
    );
    for pair in sets.split(',') {
        let (name, spec) = pair
            .split_once(':')
            .ok_or_else(|| anyhow!("{pair}: expected SET:DESCRIPTOR"))?;
        let spec: DescriptorSpec = spec.parse()?;
        let set = load(name, spec, &root, &cache)?;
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
            "# {name}\t{spec}\tn {n}\tmean l1/sqrt(n) {:.3}\tmean consecutive cosine {consecutive:.3}\tstep {step:.3}\tstill steps {:.3}",
            mean_l1 / n.sqrt(),
            set.still.iter().filter(|&&s| s).count() as f64 / count
        );
        let mut grid = Vec::new();
        let mut strides = Vec::new();
        for &selector in &rules {
            let (rule, lambda_rule) = match selector {
                Selector::L1(r, l) => (r, l),
                Selector::Stride(rule) => {
                    let stills = match rule {
                        StrideRule::Moving => taus.clone(),
                        _ => vec![0.0],
                    };
                    for &lag in &lambdas {
                        for &still in &stills {
                            strides.push(StrideSettings {
                                lag: lag as usize,
                                rule,
                                still,
                            });
                        }
                    }
                    continue;
                }
            };
            for &lambda in &lambdas {
                for &tau in &taus {
                    let (value, label, l) = match lambda_rule {
                        Lambda::Rule(l) => (lambda, format!("{l:?}"), l),
                        Lambda::Sqrt => (lambda / n.sqrt(), "Sqrt".into(), LambdaRule::Absolute),
                        Lambda::L1 => (lambda / mean_l1, "L1".into(), LambdaRule::Absolute),
                        Lambda::Step => (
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
        let row = |kept: Vec<bool>, what: String| {
            let k = kept.iter().filter(|&&x| x).count();
            let base = stride(kept.len(), k);
            format!(
                "{name}\t{spec}\t{what}\t{:.3}\t{:.3}\t{:.3}",
                k as f64 / kept.len() as f64,
                set.coverage(&kept),
                set.coverage(&base)
            )
        };
        let mut rows = grid
            .par_iter()
            .map(|(s, label, c)| {
                let records = select(s, &set.descriptors)?;
                let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
                Ok(row(kept, format!("{:?}\t{label}\t{c}\t{}", s.rule, s.tau)))
            })
            .collect::<Result<Vec<String>>>()?;
        for s in &strides {
            let records = select_by_content(*s, &set.descriptors)?;
            let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
            let what = format!("Stride\t{:?}\t{}\t{}", s.rule, s.lag, s.still);
            rows.push(row(kept, what));
        }
        for r in rows {
            println!("{r}");
        }
    }
    Ok(())
}
