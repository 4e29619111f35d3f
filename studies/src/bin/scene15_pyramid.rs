//! Scene-15, training split only: weighting the CENTRIST pyramid's levels, and scoring a
//! held-out image together with its mirror (docs/decisions/25-categorize-defaults.md, fourth
//! round). The cached `centrist:2:scales2` and `gist` descriptors of `scene15_levers` /
//! `scene15_choose` ($STUDY_CACHE, default /tmp/scene15-cache; images and mirrors) are
//! reweighted block by block (a block of level l times `N_l^(−γ/2)`, `N_l` the level's block
//! count), combined as `centrist:2:scales2+gist*0.6` by the library's `ConcatSpec::combine`,
//! and scored by the command's folds (5, 6 held-out per class and fold, mirrors as atoms) at
//! one PCA size and a λ grid. Each held-out image is scored alone and with its mirror (class
//! scores summed; no decision only when both records abstain).
//!
//! With `$STUDY_RFF=D:S` every projected vector x is then mapped to `cos(Wx + c)` (D random
//! Fourier features of the Gaussian kernel `exp(−‖x − y‖²/2σ²)`, σ² = S times the mean
//! squared distance of the fold's atoms; W, c drawn from a fixed seed), so the ℓ1 code works
//! in an approximation of the kernel's feature space (kernel SRC).
//!
//! `cargo run --release -p l1place-studies --bin scene15_pyramid -- ROOT GAMMAS PCA LAMBDAS`,
//! e.g. `... ../shared/datasets/scene15 0,0.5,1 128 0.07,0.1,0.15`.

use anyhow::{anyhow, Context, Result};
use l1place::datasets::{labelled_folders, read_matrix, Orientation};
use l1place::eval::ConfusionMatrix;
use l1place::features::{DescriptorSpec, Pca, CENTRIST_BINS};
use l1place::tasks::categorize::{CategorizeSettings, Categorizer, CategoryRecord};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

const SPEC: &str = "centrist:2:scales2+gist*0.6";
const FOLDS: usize = 5;
const HELD: usize = 6;

/// A cached matrix of descriptors, one per image.
fn load(cache: &Path, name: &str) -> Result<Vec<Vec<f64>>> {
    let file = cache.join(name);
    let m = read_matrix(&file, Orientation::RowPerFrame)
        .with_context(|| format!("{}: run scene15_choose first", file.display()))?;
    Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect())
}

/// Level of block `b` of a 3-level overlapping pyramid (1, 5 and 25 blocks).
fn level(b: usize) -> usize {
    match b % 31 {
        0 => 0,
        1..=5 => 1,
        _ => 2,
    }
}

/// `centrist:2:scalesK` with each block of level l scaled by `N_l^(−γ/2)`.
fn reweighted(d: &[f64], gamma: f64) -> Vec<f64> {
    let counts = [1.0f64, 5.0, 25.0];
    let mut out = d.to_vec();
    for (b, block) in out.chunks_exact_mut(CENTRIST_BINS).enumerate() {
        let w = counts[level(b)].powf(-gamma / 2.0);
        block.iter_mut().for_each(|v| *v *= w);
    }
    out
}

/// The combined descriptors for γ.
fn combined(centrist: &[Vec<f64>], gist: &[Vec<f64>], gamma: f64) -> Result<Vec<Vec<f64>>> {
    let DescriptorSpec::Concat(concat) = SPEC.parse::<DescriptorSpec>()? else {
        return Err(anyhow!("{SPEC} is not a concatenation"));
    };
    centrist
        .par_iter()
        .zip(gist)
        .map(|(c, g)| Ok(concat.combine(&[&reweighted(c, gamma), g])?))
        .collect()
}

/// The summed-score verdict of an image and its mirror.
fn joint(a: &CategoryRecord, b: &CategoryRecord) -> Option<usize> {
    if a.prediction.is_none() && b.prediction.is_none() {
        return None;
    }
    let sum: Vec<f64> = a.scores.iter().zip(&b.scores).map(|(x, y)| x + y).collect();
    (0..sum.len()).max_by(|&i, &j| sum[i].total_cmp(&sum[j]))
}

/// One fold: atoms (images + mirrors of `fit`), held-out images and their mirrors, projected.
struct Fold {
    atoms: Vec<Vec<f64>>,
    atom_labels: Vec<usize>,
    held: Vec<Vec<f64>>,
    held_mirrors: Vec<Vec<f64>>,
    held_labels: Vec<usize>,
}

fn folds(d: &[Vec<f64>], m: &[Vec<f64>], labels: &[usize], k: usize) -> Result<Vec<Fold>> {
    let mut count = vec![0usize; labels.iter().max().map_or(0, |l| l + 1)];
    let rank: Vec<usize> = labels
        .iter()
        .map(|&l| {
            count[l] += 1;
            count[l] - 1
        })
        .collect();
    (0..FOLDS)
        .map(|f| {
            let fit: Vec<usize> = (0..d.len()).filter(|&i| rank[i] % FOLDS != f).collect();
            let held: Vec<usize> = (0..d.len())
                .filter(|&i| rank[i] % FOLDS == f && rank[i] / FOLDS < HELD)
                .collect();
            let mut atoms: Vec<Vec<f64>> = fit.iter().map(|&i| d[i].clone()).collect();
            atoms.extend(fit.iter().map(|&i| m[i].clone()));
            let pca = Pca::fit(&atoms, k)?.with_f32_axes();
            let project = |v: &Vec<f64>| pca.project(v);
            Ok(Fold {
                atoms: atoms.iter().map(project).collect::<Result<_, _>>()?,
                atom_labels: fit.iter().chain(&fit).map(|&i| labels[i]).collect(),
                held: held
                    .iter()
                    .map(|&i| project(&d[i]))
                    .collect::<Result<_, _>>()?,
                held_mirrors: held
                    .iter()
                    .map(|&i| project(&m[i]))
                    .collect::<Result<_, _>>()?,
                held_labels: held.iter().map(|&i| labels[i]).collect(),
            })
        })
        .collect()
}

/// A 64-bit xorshift generator (fixed seed: the same features for every variant).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// Maps every vector of the fold through D random Fourier features with σ² = S · the mean
/// squared distance between its atoms (every 7th pair of consecutive atoms sampled).
fn fourier(fold: &mut Fold, features: usize, share: f64) {
    let atoms = &fold.atoms;
    let pairs: Vec<f64> = (0..atoms.len().saturating_sub(7))
        .step_by(7)
        .map(|i| {
            let (a, b) = (&atoms[i], &atoms[(i * 31 + 7) % atoms.len()]);
            a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
        })
        .collect();
    let sigma = (share * pairs.iter().sum::<f64>() / pairs.len().max(1) as f64).sqrt();
    let k = atoms.first().map_or(0, Vec::len);
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let w: Vec<Vec<f64>> = (0..features)
        .map(|_| (0..k).map(|_| rng.normal() / sigma).collect())
        .collect();
    let c: Vec<f64> = (0..features)
        .map(|_| std::f64::consts::TAU * rng.uniform())
        .collect();
    let map = |x: &Vec<f64>| -> Vec<f64> {
        w.iter()
            .zip(&c)
            .map(|(row, ci)| (row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + ci).cos())
            .collect()
    };
    let all = |v: &mut Vec<Vec<f64>>| *v = v.par_iter().map(map).collect();
    all(&mut fold.atoms);
    all(&mut fold.held);
    all(&mut fold.held_mirrors);
}

/// Mean class accuracy alone and with the mirror, at relative λ.
fn score(folds: &[Fold], classes: usize, lambda: f64) -> Result<[f64; 2]> {
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let mut alone = ConfusionMatrix::new(classes);
    let mut both = ConfusionMatrix::new(classes);
    for f in folds {
        let settings = CategorizeSettings {
            lambda,
            pca: None,
            ..CategorizeSettings::default()
        };
        let model = Categorizer::new(settings, &f.atoms, &f.atom_labels, classes, None)?;
        let a = model.classify_all(&f.held, &|| {})?;
        let b = model.classify_all(&f.held_mirrors, &|| {})?;
        for ((ra, rb), &l) in a.iter().zip(&b).zip(&f.held_labels) {
            alone.add(l, ra.prediction)?;
            both.add(l, joint(ra, rb))?;
        }
    }
    Ok([
        alone.summary(&names)?.mean_class_accuracy,
        both.summary(&names)?.mean_class_accuracy,
    ])
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, gammas, pca, lambdas] = args.as_slice() else {
        return Err(anyhow!("usage: scene15_pyramid ROOT GAMMAS PCA LAMBDAS"));
    };
    let list = |s: &str| -> Result<Vec<f64>> {
        s.split(',')
            .map(|v| v.parse().with_context(|| format!("{v:?}: not a number")))
            .collect()
    };
    let (gammas, lambdas) = (list(gammas)?, list(lambdas)?);
    let pca: usize = pca.parse().context("PCA: not a count")?;
    let rff = match std::env::var("STUDY_RFF") {
        Ok(v) => {
            let (d, s) = v.split_once(':').context("STUDY_RFF: expected D:S")?;
            Some((d.parse::<usize>()?, s.parse::<f64>()?))
        }
        Err(_) => None,
    };
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    let train = labelled_folders(&PathBuf::from(root).join("train"))?;
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let classes = train.classes.len();
    let c = load(&cache, "centrist_2_scales2-15748-train.npy")?;
    let cm = load(&cache, "centrist_2_scales2-15748-mirror.npy")?;
    let g = load(&cache, "gist-512-train.npy")?;
    let gm = load(&cache, "gist-512-mirror.npy")?;
    println!("gamma\tpca\tlambda\tcv_alone\tcv_with_mirror");
    for &gamma in &gammas {
        let started = Instant::now();
        let d = combined(&c, &g, gamma)?;
        let m = combined(&cm, &gm, gamma)?;
        let mut folds = folds(&d, &m, &labels, pca)?;
        if let Some((features, share)) = rff {
            folds.iter_mut().for_each(|f| fourier(f, features, share));
        }
        for &lambda in &lambdas {
            let [alone, both] = score(&folds, classes, lambda)?;
            println!("{gamma}\t{pca}\t{lambda}\t{alone:.3}\t{both:.3}");
        }
        eprintln!("γ = {gamma}: {:.0} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}
