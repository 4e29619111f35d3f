//! Keyframe selector study: kept fraction and coverage of every (rule, λ rule, λ, τ) setting
//! on the synthetic world (place coverage), rtabmap-corridor (its ground-truth matrix) and
//! Nordland summer + winter (`aligned:2`), GIST descriptors cached under $STUDY_CACHE
//! (default /tmp/keyframe-cache). Settings are chosen on one set and reported on the others.
//!
//! `cargo run --release -p l1place-studies --bin keyframe_study -- DATASETS SETS RULES LAMBDAS TAUS`, e.g.
//! `... ../shared/datasets synthetic,corridor innovation:absolute,concentration:relative
//! 0.028,0.05 0.1,0.2,0.3` (SETS from synthetic, corridor, nordland); `STUDY_STRIDES=4,5`
//! adds the content-blind rows "keep every K-th frame".

use anyhow::{bail, Context, Result};
use l1place::tasks::keyframes::{select, KeyframeRule, KeyframeSettings, LambdaRule};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

#[path = "keyframe_sets/mod.rs"]
mod keyframe_sets;

/// One `RULE:LAMBDA_RULE` of the command line.
fn rule_pair(s: &str) -> Result<(KeyframeRule, LambdaRule)> {
    let Some((r, l)) = s.split_once(':') else {
        bail!("{s:?}: a rule is RULE:LAMBDA_RULE, e.g. innovation:absolute");
    };
    let r = match r {
        "innovation" => KeyframeRule::Innovation,
        "concentration" => KeyframeRule::Concentration,
        o => bail!("rule {o}: innovation or concentration"),
    };
    let l = match l {
        "absolute" => LambdaRule::Absolute,
        "relative" => LambdaRule::Relative,
        o => bail!("lambda rule {o}: absolute or relative"),
    };
    Ok((r, l))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "DATASETS SETS RULES LAMBDAS TAUS";
    let root = PathBuf::from(keyframe_sets::arg(&args, 1, usage)?);
    let cache = keyframe_sets::cache_dir()?;
    let rules: Vec<(KeyframeRule, LambdaRule)> =
        keyframe_sets::values::<String>(keyframe_sets::arg(&args, 3, usage)?)?
            .iter()
            .map(|s| rule_pair(s))
            .collect::<Result<_>>()?;
    let lambdas: Vec<f64> = keyframe_sets::values(keyframe_sets::arg(&args, 4, usage)?)?;
    let taus: Vec<f64> = keyframe_sets::values(keyframe_sets::arg(&args, 5, usage)?)?;
    println!("set\trule\tlambda_rule\tlambda\ttau\tframes\tkept_fraction\tcoverage\tms_per_frame");
    // `$STUDY_STRIDES` (e.g. 4,5,6): also report the content-blind baseline that keeps every
    // K-th frame, to show what each coverage measure asks of a selector.
    let strides: Vec<usize> = match std::env::var("STUDY_STRIDES") {
        Ok(s) => keyframe_sets::values(&s).context("STUDY_STRIDES")?,
        Err(_) => Vec::new(),
    };
    for name in keyframe_sets::values::<String>(keyframe_sets::arg(&args, 2, usage)?)? {
        let set = keyframe_sets::load(&name, &root, &cache)?;
        let (d, truth) = (&set.descriptors, &set.truth);
        for &k in &strides {
            let kept: Vec<bool> = (0..d.len()).map(|i| i % k == 0).collect();
            let fraction = kept.iter().filter(|&&x| x).count() as f64 / kept.len() as f64;
            let coverage = truth.coverage(&kept);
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
                let records = select(s, d)?;
                let ms = started.elapsed().as_secs_f64() * 1e3 / d.len() as f64;
                let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
                let fraction = kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64;
                let coverage = truth.coverage(&kept);
                Ok(format!(
                    "{name}\t{:?}\t{:?}\t{}\t{}\t{}\t{fraction:.3}\t{coverage:.3}\t{ms:.2}",
                    s.rule,
                    s.lambda_rule,
                    s.lambda,
                    s.tau,
                    d.len()
                ))
            })
            .collect::<Result<_>>()?;
        for r in rows {
            println!("{r}");
        }
    }
    Ok(())
}
