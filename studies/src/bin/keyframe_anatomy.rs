//! Why a keyframe selector keeps what it keeps: for each set (the synthetic world,
//! rtabmap-corridor, Nordland summer + winter; GIST descriptors cached under $STUDY_CACHE,
//! default /tmp/keyframe-cache, as `keyframe_study` writes them), the cosines between
//! consecutive frames, between aligned frames of the two Nordland seasons and between distant
//! frames; then one run of the selector (λ, τ and rule given) with the kept fraction per
//! part of the sequence, how far back the keyframe that stands for a dropped frame lies, and
//! where the uncovered frames are: in runs of frames that look like a kept frame of their own
//! traversal (the train standing, a tunnel) or not.
//!
//! `cargo run --release -p l1place-studies --bin keyframe_anatomy -- DATASETS SETS RULE LAMBDA TAU`, e.g.
//! `... ../shared/datasets synthetic,corridor,nordland concentration 0.04 0.7`.

use anyhow::{bail, Context, Result};
use l1place::features::load_grey;
use l1place::tasks::keyframes::{
    ground_truth_coverage, select, KeyframeRule, KeyframeSettings, LambdaRule,
};
use std::path::{Path, PathBuf};

#[path = "keyframe_sets/mod.rs"]
mod keyframe_sets;
use keyframe_sets::Truth;

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    dot / (na * nb)
}

/// The 10th, 50th and 90th percentiles.
fn quantiles(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "p10 {:.3}  p50 {:.3}  p90 {:.3}  (n {})",
        q(0.1),
        q(0.5),
        q(0.9),
        v.len()
    )
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "DATASETS SETS RULE LAMBDA TAU";
    let arg = |i| keyframe_sets::arg(&args, i, usage);
    let root = PathBuf::from(arg(1)?);
    let cache = keyframe_sets::cache_dir()?;
    let rule = match arg(3)? {
        "innovation" => KeyframeRule::Innovation,
        "concentration" => KeyframeRule::Concentration,
        o => bail!("rule {o}: innovation or concentration"),
    };
    let settings = KeyframeSettings {
        rule,
        lambda: arg(4)?.parse().context("LAMBDA")?,
        tau: arg(5)?.parse().context("TAU")?,
        lambda_rule: LambdaRule::Absolute,
    };
    for name in arg(2)?.split(',') {
        let keyframe_sets::Set {
            descriptors: d,
            part,
            truth,
        } = keyframe_sets::load(name, &root, &cache)?;
        let n = d.len();
        let parts = part.iter().max().map_or(1, |m| m + 1);
        println!("== {name}: {n} frames, {parts} traversal(s), {settings:?}");
        let next: Vec<f64> = (1..n)
            .filter(|&i| part[i] == part[i - 1])
            .map(|i| cosine(&d[i - 1], &d[i]))
            .collect();
        println!("cosine, consecutive frames: {}", quantiles(next));
        let far: Vec<f64> = (0..n)
            .step_by(7)
            .filter_map(|i| {
                let j = (i + n / 3) % n;
                (part[i] == part[j]).then(|| cosine(&d[i], &d[j]))
            })
            .collect();
        println!(
            "cosine, frames a third of the sequence apart: {}",
            quantiles(far)
        );
        if parts == 2 {
            let half = n / 2;
            let aligned: Vec<f64> = (0..half).map(|k| cosine(&d[k], &d[half + k])).collect();
            let shifted: Vec<f64> = (0..half)
                .step_by(7)
                .map(|k| cosine(&d[k], &d[half + (k + half / 3) % half]))
                .collect();
            println!(
                "cosine, same place in the two seasons: {}",
                quantiles(aligned)
            );
            println!(
                "cosine, other places across seasons: {}",
                quantiles(shifted)
            );
        }
        // The best coverage of any selector that drops every near-repeat of the frame before
        // it (same traversal, cosine ≥ c): keep every other frame.
        for c in [0.99, 0.995, 0.999] {
            let keep: Vec<bool> = (0..n)
                .map(|i| i == 0 || part[i] != part[i - 1] || cosine(&d[i - 1], &d[i]) < c)
                .collect();
            let coverage = truth.coverage(&keep);
            println!(
                "dropping only the near-repeats (cosine ≥ {c}) keeps {:.3} at coverage {coverage:.3}",
                keep.iter().filter(|&&k| k).count() as f64 / n as f64
            );
        }
        if name == "nordland" {
            let repeat = pixel_repeats(&root.join("nordland"), &d)?;
            let keep: Vec<bool> = repeat.iter().map(|r| !r).collect();
            if let Truth::Loops(t) = &truth {
                println!(
                    "dropping only the pixel repeats keeps {:.3} at coverage {:.3}",
                    keep.iter().filter(|&&k| k).count() as f64 / n as f64,
                    ground_truth_coverage(&keep, t)
                );
            }
        }
        let records = select(&settings, &d)?;
        let kept: Vec<bool> = records.iter().map(|r| r.kept).collect();
        let frames_kept: Vec<usize> = (0..n).filter(|&i| kept[i]).collect();
        for p in 0..parts {
            let of: Vec<usize> = (0..n).filter(|&i| part[i] == p).collect();
            let k = of.iter().filter(|&&i| kept[i]).count();
            println!(
                "traversal {p}: kept {k} of {} ({:.3})",
                of.len(),
                k as f64 / of.len() as f64
            );
        }
        // Where the keyframe standing for each dropped frame lies.
        let mut same_near = 0;
        let mut same_far = 0;
        let mut other = 0;
        let mut ages = Vec::new();
        for r in records.iter().filter(|r| !r.kept) {
            let Some(col) = r.best_keyframe else { continue };
            let f = frames_kept[col];
            if part[f] != part[r.frame] {
                other += 1;
            } else if r.frame - f <= 5 {
                same_near += 1;
            } else {
                same_far += 1;
            }
            ages.push((r.frame - f) as f64);
        }
        println!(
            "dropped frames whose best keyframe is of the same traversal ≤ 5 frames back: {same_near}, \
             of the same traversal further back: {same_far}, of the other traversal: {other}"
        );
        println!("frames back to the best keyframe: {}", quantiles(ages));
        let shares: Vec<f64> = records.iter().skip(1).map(|r| r.share).collect();
        println!("rule's share: {}", quantiles(shares));
        let coverage = truth.coverage(&kept);
        println!(
            "kept fraction {:.3}, coverage {coverage:.3}",
            frames_kept.len() as f64 / n as f64
        );
        // Uncovered frames (GT kinds only): in a run of dropped frames, with the nearest kept
        // frame of its own traversal looking alike (cosine ≥ 0.95) or not.
        if let Truth::Loops(t) = &truth {
            let mut covered = kept.clone();
            let mut has_truth = vec![false; n];
            for i in 0..n.min(t.frames) {
                for &j in t.matches(i) {
                    if j < n {
                        covered[i] |= kept[j];
                        covered[j] |= kept[i];
                        has_truth[i] = true;
                        has_truth[j] = true;
                    }
                }
            }
            let mut alike = 0;
            let mut unlike = 0;
            let mut no_truth = 0;
            for i in (0..n).filter(|&i| !covered[i]) {
                if !has_truth[i] {
                    no_truth += 1;
                    continue;
                }
                let nearest = frames_kept
                    .iter()
                    .filter(|&&f| part[f] == part[i])
                    .min_by_key(|&&f| f.abs_diff(i))
                    .copied();
                match nearest {
                    Some(f) if cosine(&d[f], &d[i]) >= 0.95 => alike += 1,
                    _ => unlike += 1,
                }
            }
            println!(
                "uncovered: {} frames; with a look-alike (cosine ≥ 0.95) nearest keyframe of their own traversal: {alike}, \
                 without: {unlike}, frames with no ground-truth match at all: {no_truth}",
                alike + unlike + no_truth
            );
        }
    }
    Ok(())
}

/// Nordland frames that repeat the frame before them in pixels (mean absolute difference below
/// 2 grey levels of 255: the train standing), and how many of those GIST calls near-repeats;
/// one flag per frame.
fn pixel_repeats(dir: &Path, d: &[Vec<f64>]) -> Result<Vec<bool>> {
    let mut flags = vec![false; d.len()];
    let mut files = Vec::new();
    for season in ["summer", "winter"] {
        let folder = dir.join(season);
        let mut f: Vec<PathBuf> = std::fs::read_dir(&folder)
            .and_then(|entries| entries.map(|e| e.map(|e| e.path())).collect())
            .with_context(|| format!("{}", folder.display()))?;
        f.sort();
        files.push(f);
    }
    let mut repeats = 0;
    let mut gist_alike = 0;
    let mut dark = 0;
    let mut offset = 0;
    for f in &files {
        let images: Vec<_> = f.iter().map(|p| load_grey(p)).collect::<Result<_, _>>()?;
        for (i, pair) in images.windows(2).enumerate() {
            let mad = pair[0]
                .pixels
                .iter()
                .zip(&pair[1].pixels)
                .map(|(a, b)| (a - b).abs())
                .sum::<f32>()
                / pair[0].pixels.len() as f32;
            if mad * 255.0 < 2.0 {
                repeats += 1;
                flags[offset + i + 1] = true;
                if cosine(&d[offset + i], &d[offset + i + 1]) >= 0.999 {
                    gist_alike += 1;
                }
            }
        }
        dark += images
            .iter()
            .filter(|im| im.pixels.iter().sum::<f32>() / (im.pixels.len() as f32) < 0.05)
            .count();
        offset += f.len();
    }
    println!(
        "pixel repeats of the frame before (mean |difference| < 2/255): {repeats}, of which GIST cosine ≥ 0.999: {gist_alike}; dark frames (mean < 0.05): {dark}"
    );
    Ok(flags)
}
