//! A sequence-relative threshold for the concentration rule, label-free: a frame is kept when
//! its share `1 − max_j |x_j| / ‖α‖₁` exceeds both a floor and the q-quantile of the shares of
//! the W frames before it, so τ follows the sequence's own statistics. Kept fraction and
//! coverage per (q, W, floor) on the synthetic world, rtabmap-corridor and Nordland summer +
//! winter (GIST cached as `keyframe_study` does).
//!
//! `cargo run --release -p l1place-studies --bin keyframe_relative -- DATASETS SETS LAMBDA QS WS FLOORS`

use anyhow::{Context, Result};
use l1place::engine::{Dictionary, Homotopy, Normalization, Problem, Solver};
use rayon::prelude::*;
use std::path::PathBuf;

#[path = "keyframe_sets/mod.rs"]
mod keyframe_sets;

fn run(d: &[Vec<f64>], lambda: f64, q: f64, w: usize, floor: f64) -> Result<Vec<bool>> {
    let mut dict = Dictionary::new(d.first().map_or(0, Vec::len), Normalization::Normalize);
    let mut solver = Homotopy::default();
    let mut shares: Vec<f64> = Vec::new();
    let mut kept = Vec::with_capacity(d.len());
    for b in d {
        let norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        let b: Vec<f64> = b.iter().map(|v| v / norm).collect();
        let share = if dict.is_empty() {
            1.0
        } else {
            let problem = Problem::lasso(&dict, &b, lambda)?;
            let s = solver.solve(&problem)?;
            let total = s.l1_norm();
            let top = s.x.iter().map(|v| v.abs()).fold(0.0, f64::max);
            if total > 0.0 {
                1.0 - top / total
            } else {
                1.0
            }
        };
        let recent = &shares[shares.len().saturating_sub(w)..];
        let tau = if recent.is_empty() {
            floor
        } else {
            let mut r = recent.to_vec();
            r.sort_by(f64::total_cmp);
            r[((r.len() - 1) as f64 * q).round() as usize].max(floor)
        };
        let keep = dict.is_empty() || share > tau;
        if keep {
            dict.push(&b)?;
        }
        shares.push(share);
        kept.push(keep);
    }
    Ok(kept)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "DATASETS SETS LAMBDA QS WS FLOORS";
    let arg = |i| keyframe_sets::arg(&args, i, usage);
    let root = PathBuf::from(arg(1)?);
    let cache = keyframe_sets::cache_dir()?;
    let lambda: f64 = arg(3)?.parse().context("LAMBDA")?;
    let qs: Vec<f64> = keyframe_sets::values(arg(4)?)?;
    let ws: Vec<usize> = keyframe_sets::values(arg(5)?)?;
    let floors: Vec<f64> = keyframe_sets::values(arg(6)?)?;
    println!("set\tq\tW\tfloor\tkept_fraction\tcoverage");
    for name in keyframe_sets::values::<String>(arg(2)?)? {
        let set = keyframe_sets::load(&name, &root, &cache)?;
        let (d, truth) = (&set.descriptors, &set.truth);
        let mut grid = Vec::new();
        for &q in &qs {
            for &w in &ws {
                for &f in &floors {
                    grid.push((q, w, f));
                }
            }
        }
        let rows: Vec<String> = grid
            .par_iter()
            .map(|&(q, w, f)| {
                let kept = run(d, lambda, q, w, f)?;
                let fraction = kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64;
                let coverage = truth.coverage(&kept);
                Ok(format!(
                    "{name}\t{q}\t{w}\t{f}\t{fraction:.3}\t{coverage:.3}"
                ))
            })
            .collect::<Result<_>>()?;
        for r in rows {
            println!("{r}");
        }
    }
    Ok(())
}
