//! The concentration rule read over a window in time: a frame is explained when its code is
//! concentrated on the keyframes *near* its best one, so the share compared with τ is
//! `1 − Σ_{j : |t_j − t_best| ≤ W} |x_j| / ‖α‖₁` (`t_j` the frame index of keyframe j, `best`
//! the keyframe with the largest `|x_j|`) instead of `1 − max_j |x_j| / ‖α‖₁`; W = 0 is the
//! library's concentration rule (distinct keyframes are distinct frames). A code spread over a
//! run of neighbouring keyframes (one place seen in several frames) then counts as explained,
//! while one spread over distant keyframes (aliasing) still keeps the frame. Kept fraction and
//! coverage per (W, τ) at λ (absolute) on the sets of `keyframe_sets`.
//!
//! `cargo run --release -p l1place-studies --bin keyframe_nearby -- DATASETS SETS LAMBDA WS TAUS`, e.g.
//! `... ../shared/datasets synthetic 0.04 0,2,5,10 0.6,0.7,0.8`.

use anyhow::{Context, Result};
use l1place::engine::{Dictionary, Homotopy, Normalization, Problem, Solver};
use rayon::prelude::*;
use std::path::PathBuf;

#[path = "keyframe_sets/mod.rs"]
mod keyframe_sets;

/// One run of the selector with the windowed share; the kept flag of every frame.
fn run(d: &[Vec<f64>], lambda: f64, window: usize, tau: f64) -> Result<Vec<bool>> {
    let mut dict = Dictionary::new(d.first().map_or(0, Vec::len), Normalization::Normalize);
    let mut solver = Homotopy::default();
    // Frame index of each keyframe (column of `dict`).
    let mut at: Vec<usize> = Vec::new();
    let mut kept = Vec::with_capacity(d.len());
    for (frame, b) in d.iter().enumerate() {
        let norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        let b: Vec<f64> = b.iter().map(|v| v / norm).collect();
        let keep = if dict.is_empty() {
            true
        } else {
            let problem = Problem::lasso(&dict, &b, lambda)?;
            let s = solver.solve(&problem)?;
            let total = s.l1_norm();
            let best =
                s.x.iter()
                    .enumerate()
                    .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                    .map(|(j, _)| at[j]);
            let near: f64 = match best {
                Some(t) => {
                    s.x.iter()
                        .zip(&at)
                        .filter(|(_, &f)| f.abs_diff(t) <= window)
                        .map(|(v, _)| v.abs())
                        .sum()
                }
                None => 0.0,
            };
            let share = if total > 0.0 { 1.0 - near / total } else { 1.0 };
            share > tau
        };
        if keep {
            dict.push(&b)?;
            at.push(frame);
        }
        kept.push(keep);
    }
    Ok(kept)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "DATASETS SETS LAMBDA WINDOWS TAUS";
    let arg = |i| keyframe_sets::arg(&args, i, usage);
    let root = PathBuf::from(arg(1)?);
    let cache = keyframe_sets::cache_dir()?;
    let lambda: f64 = arg(3)?.parse().context("LAMBDA")?;
    let windows: Vec<usize> = keyframe_sets::values(arg(4)?)?;
    let taus: Vec<f64> = keyframe_sets::values(arg(5)?)?;
    println!("set\tW\ttau\tkept_fraction\tcoverage\tkept_per_traversal");
    for name in keyframe_sets::values::<String>(arg(2)?)? {
        let set = keyframe_sets::load(&name, &root, &cache)?;
        let d = &set.descriptors;
        let grid: Vec<(usize, f64)> = windows
            .iter()
            .flat_map(|&w| taus.iter().map(move |&t| (w, t)))
            .collect();
        let rows: Vec<String> = grid
            .par_iter()
            .map(|&(w, tau)| {
                let kept = run(d, lambda, w, tau)?;
                let fraction = kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64;
                let parts = set.part.iter().max().map_or(1, |m| m + 1);
                let per: Vec<String> = (0..parts)
                    .map(|p| {
                        let of: Vec<bool> = (0..kept.len())
                            .filter(|&i| set.part[i] == p)
                            .map(|i| kept[i])
                            .collect();
                        let k = of.iter().filter(|&&k| k).count();
                        format!("{:.3}", k as f64 / of.len() as f64)
                    })
                    .collect();
                Ok(format!(
                    "{name}\t{w}\t{tau}\t{fraction:.3}\t{:.3}\t{}",
                    set.truth.coverage(&kept),
                    per.join("/")
                ))
            })
            .collect::<Result<_>>()?;
        for r in rows {
            println!("{r}");
        }
    }
    Ok(())
}
