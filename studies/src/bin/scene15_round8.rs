//! Scene-15, training split only: the eighth round of docs/decisions/25-categorize-defaults.md.
//! Beside today's default T (χ² kernel PCA over the `centrist:2:scales2` part, GIST linear at
//! weight 0.6, the sum rule), in the same folds: the GIST weight re-chosen under χ² (`w0.4`,
//! `w0.8`, `w1.0`), GIST under χ² too (`gchi2`: mass `g²`, the library's χ² over GIST's
//! coordinates; `gchi2m`: mass `g/Σg`, the χ² of `gist^0.5`), other class-evidence rules on
//! T's code (residual, magnitude sum `Σ|x̂_j|`, top-3 sum; every rule from one solve), and
//! two crop views per training image as extra atoms (`crops`: the 90 % windows at the
//! top-left and bottom-right corners).
//!
//! The kernel of an image pair is `(K_c + w²·K_g)/(1 + w²)` over the Gram matrices cached by
//! `scene15_kernel` ($STUDY_CACHE, default /tmp/scene15-cache, images then mirrors; the GIST
//! χ² and crop matrices are added there). Each of the command's folds (5, 6 held-out per
//! class and fold) fits kernel PCA on its atoms alone, as the library does; with
//! `STUDY_HELD_FROM=6` the scored images are the next six per class and fold instead, which
//! the command's cross-validation never scores (a confirmation set inside the training split).
//!
//! `cargo run --release -p l1place-studies --bin scene15_round8 -- ROOT CANDIDATES SIZES LAMBDAS`,
//! e.g. `... ../shared/datasets/scene15 T,w0.4,w0.8,w1.0,gchi2,gchi2m 128,256 0.07,0.1,0.15`.

use anyhow::{anyhow, Context, Result};
use faer::{Mat, Side};
use l1place::datasets::{labelled_folders, read_matrix, Orientation};
use l1place::engine::{certificate, Dictionary, Homotopy, Normalization, Problem, Solver};
use l1place::eval::ConfusionMatrix;
use l1place::features::{load_grey, AtomSpec, DescriptorSpec, Extractor};
use rayon::prelude::*;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

const FOLDS: usize = 5;
const HELD: usize = 6;
const BLOCK: usize = 16;
const RULES: [&str; 4] = ["sum", "residual", "magnitude", "top3"];

/// A cached matrix of descriptors, one per image, as unit-norm `f32` rows.
fn load(cache: &Path, name: &str) -> Result<Vec<Vec<f32>>> {
    let file = cache.join(name);
    let m = read_matrix(&file, Orientation::RowPerFrame)
        .with_context(|| format!("{}: run scene15_choose first", file.display()))?;
    Ok((0..m.cols).map(|k| unit32(m.column(k))).collect())
}

fn unit32(v: &[f64]) -> Vec<f32> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    v.iter().map(|x| (x / norm) as f32).collect()
}

fn read_raw(file: &Path, len: usize) -> Option<Vec<f32>> {
    let mut bytes = Vec::new();
    std::fs::File::open(file)
        .ok()?
        .read_to_end(&mut bytes)
        .ok()?;
    (bytes.len() == 4 * len).then(|| {
        bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    })
}

fn write_raw(file: &Path, v: &[f32]) -> Result<()> {
    let tmp = file.with_extension("tmp");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
    for x in v {
        f.write_all(&x.to_le_bytes())?;
    }
    f.flush()?;
    drop(f);
    std::fs::rename(&tmp, file)?;
    Ok(())
}

/// `Σ 2x²y²/(x² + y²)` (mass `x²`) in eight `f32` lanes, as the library's χ².
fn chi2(x: &[f32], y: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    for (a, b) in x.chunks_exact(8).zip(y.chunks_exact(8)) {
        for l in 0..8 {
            let p = a[l] * b[l];
            acc[l] += 2.0 * p * p / (a[l] * a[l] + b[l] * b[l] + 1e-30);
        }
    }
    let tail = x.len() - x.len() % 8;
    let rest: f32 = x[tail..]
        .iter()
        .zip(&y[tail..])
        .map(|(a, b)| 2.0 * a * b * a * b / (a * a + b * b + 1e-30))
        .sum();
    acc.iter().sum::<f32>() + rest
}

fn dot(x: &[f32], y: &[f32]) -> f32 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// The Gram matrix (n × n, `f32`) of `k` over `rows`; rows below `known` against each other
/// are read from `old` (a Gram matrix over those `known` first rows).
fn gram(
    rows: &[Vec<f32>],
    k: &(dyn Fn(&[f32], &[f32]) -> f32 + Sync),
    old: Option<(&[f32], usize)>,
) -> Vec<f32> {
    let n = rows.len();
    let known = old.map_or(0, |(_, m)| m);
    let blocks: Vec<(usize, Vec<f32>)> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let (lo, hi) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
            let mut out = vec![0f32; (hi - lo) * hi];
            for j in 0..hi {
                for i in lo.max(j)..hi {
                    out[(i - lo) * hi + j] = match old {
                        Some((g, m)) if i < known => g[i * m + j],
                        _ => k(&rows[i], &rows[j]),
                    };
                }
            }
            (lo, out)
        })
        .collect();
    let mut g = vec![0f32; n * n];
    for (lo, out) in blocks {
        let width = out.len() / BLOCK.min(n - lo);
        for (r, row) in out.chunks_exact(width).enumerate() {
            let i = lo + r;
            for (j, &v) in row.iter().enumerate().take(i + 1) {
                g[i * n + j] = v;
                g[j * n + i] = v;
            }
        }
    }
    g
}

/// A Gram matrix cached as `kernel-NAME-N.f32`, computed by `make` when absent.
fn cached(
    cache: &Path,
    name: &str,
    n: usize,
    make: impl FnOnce() -> Result<Vec<f32>>,
) -> Result<Vec<f32>> {
    let file = cache.join(format!("kernel-{name}-{n}.f32"));
    if let Some(g) = read_raw(&file, n * n) {
        return Ok(g);
    }
    let started = Instant::now();
    let g = make()?;
    eprintln!(
        "Gram {name} over {n}: {:.0} s",
        started.elapsed().as_secs_f64()
    );
    write_raw(&file, &g)?;
    Ok(g)
}

/// GIST rows (images then mirrors): unit norm (mass `g²`), or `√(g/Σg)` (mass `g/Σg`).
fn gist_rows(cache: &Path, mass: bool) -> Result<Vec<Vec<f32>>> {
    let mut g = load(cache, "gist-512-train.npy")?;
    g.extend(load(cache, "gist-512-mirror.npy")?);
    if mass {
        if g.iter().flatten().any(|&v| v < 0.0) {
            return Err(anyhow!("GIST has negative entries: no mass reading"));
        }
        g = g
            .iter()
            .map(|r| {
                let s: f32 = r.iter().sum();
                r.iter().map(|v| (v / s).sqrt()).collect()
            })
            .collect();
    }
    Ok(g)
}

/// The crop views' descriptors of one part (images' top-left then bottom-right crops), cached.
fn crop_part(cache: &Path, paths: &[PathBuf], spec: &str) -> Result<Vec<Vec<f64>>> {
    let spec: DescriptorSpec = spec.parse()?;
    let tag = spec.to_string().replace(':', "_");
    let file = cache.join(format!("{tag}-crops-tlbr.npy"));
    if let Ok(m) = read_matrix(&file, Orientation::RowPerFrame) {
        return Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect());
    }
    let extractor = Extractor::new(spec)?;
    let views: AtomSpec = "crops:2x2@0.9".parse()?;
    let started = Instant::now();
    let pairs: Vec<[Vec<f64>; 2]> = paths
        .par_iter()
        .map(|p| {
            let image = load_grey(p).with_context(|| p.display().to_string())?;
            let v = views.views(&image)?;
            Ok([extractor.describe(&v[0])?, extractor.describe(&v[3])?])
        })
        .collect::<Result<_>>()?;
    eprintln!("crops {spec}: {:.0} s", started.elapsed().as_secs_f64());
    let rows: Vec<Vec<f64>> = (0..2)
        .flat_map(|v| pairs.iter().map(move |p| p[v].clone()))
        .collect();
    let dim = rows[0].len();
    let matrix = l1place::datasets::FeatureMatrix {
        rows: dim,
        cols: rows.len(),
        data: rows.concat(),
    };
    l1place::datasets::write_npy(&file, &matrix, Orientation::RowPerFrame)?;
    Ok(rows)
}

/// The base Gram matrices a candidate needs: (CENTRIST χ², GIST part), over `n` samples.
struct Base {
    n: usize,
    centrist: Vec<f32>,
    gist: Vec<f32>,
}

fn base(cache: &Path, paths: &[PathBuf], gist_kind: &str, crops: bool) -> Result<Base> {
    let n = 3000;
    let centrist = read_raw(&cache.join("kernel-chi2-3000.f32"), n * n)
        .ok_or_else(|| anyhow!("run scene15_kernel first (kernel-chi2-3000.f32)"))?;
    let gist = match gist_kind {
        "linear" => read_raw(&cache.join("kernel-gist-3000.f32"), n * n)
            .ok_or_else(|| anyhow!("run scene15_kernel first (kernel-gist-3000.f32)"))?,
        "chi2" => cached(cache, "gist-chi2", n, || {
            Ok(gram(&gist_rows(cache, false)?, &chi2, None))
        })?,
        _ => cached(cache, "gist-chi2-mass", n, || {
            Ok(gram(&gist_rows(cache, true)?, &chi2, None))
        })?,
    };
    if !crops {
        return Ok(Base { n, centrist, gist });
    }
    let m = 6000;
    let centrist = cached(cache, "chi2", m, || {
        let mut c = load(cache, "centrist_2_scales2-15748-train.npy")?;
        c.extend(load(cache, "centrist_2_scales2-15748-mirror.npy")?);
        c.extend(
            crop_part(cache, paths, "centrist:2:scales2")?
                .iter()
                .map(|v| unit32(v)),
        );
        Ok(gram(&c, &chi2, Some((&centrist, n))))
    })?;
    let gist = cached(cache, "gist", m, || {
        let mut g = gist_rows(cache, false)?;
        g.extend(crop_part(cache, paths, "gist")?.iter().map(|v| unit32(v)));
        Ok(gram(&g, &dot, Some((&gist, n))))
    })?;
    Ok(Base {
        n: m,
        centrist,
        gist,
    })
}

/// Each fold's atoms (indices into the samples: images, mirrors, crops) and held-out images.
fn splits(labels: &[usize], views: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let images = labels.len();
    let from = held_from();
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
            let fit: Vec<usize> = (0..images).filter(|&i| rank[i] % FOLDS != f).collect();
            let held = (0..images)
                .filter(|&i| {
                    rank[i] % FOLDS == f && (from..from + HELD).contains(&(rank[i] / FOLDS))
                })
                .collect();
            let atoms = (0..views).flat_map(|v| fit.iter().map(move |i| i + v * images));
            (atoms.collect(), held)
        })
        .collect()
}

/// The first held-out rank (`STUDY_HELD_FROM`, default 0: the command's held-out images; 6:
/// the next six per class and fold, which the command's cross-validation never scores).
fn held_from() -> usize {
    std::env::var("STUDY_HELD_FROM")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Kernel PCA on `atoms` of `k(i, j)`: the leading `size` unnormalised coordinates of the
/// atoms and of the held-out samples.
fn kernel_pca(
    k: &(dyn Fn(usize, usize) -> f64 + Sync),
    atoms: &[usize],
    held: &[usize],
    size: usize,
) -> Result<[Vec<Vec<f64>>; 2]> {
    let n = atoms.len();
    let gram = Mat::from_fn(n, n, |i, j| k(atoms[i], atoms[j]));
    let col: Vec<f64> = (0..n)
        .map(|j| (0..n).map(|i| gram[(i, j)]).sum::<f64>() / n as f64)
        .collect();
    let all = col.iter().sum::<f64>() / n as f64;
    let centred = Mat::from_fn(n, n, |i, j| gram[(i, j)] - col[i] - col[j] + all);
    let eig = centred
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| anyhow!("kernel PCA: {e:?}"))?;
    let (u, s) = (eig.U(), eig.S().column_vector());
    let lead: Vec<usize> = (0..size).map(|c| n - 1 - c).collect();
    if lead.iter().any(|&c| s[c] <= 1e-10 * s[n - 1]) {
        return Err(anyhow!("kernel PCA: a leading component has no variance"));
    }
    let atom_coords = (0..n)
        .map(|j| lead.iter().map(|&c| s[c].sqrt() * u[(j, c)]).collect())
        .collect();
    let held_coords = held
        .par_iter()
        .map(|&x| {
            let row: Vec<f64> = atoms.iter().map(|&a| k(x, a)).collect();
            let mean = row.iter().sum::<f64>() / n as f64;
            let kt: Vec<f64> = (0..n).map(|j| row[j] - mean - col[j] + all).collect();
            lead.iter()
                .map(|&c| (0..n).map(|j| u[(j, c)] * kt[j]).sum::<f64>() / s[c].sqrt())
                .collect()
        })
        .collect();
    Ok([atom_coords, held_coords])
}

/// One fold at one size: the atoms' dictionary (unit columns) and labels, the held-out codes.
struct Fold {
    dictionary: Dictionary,
    atom_labels: Vec<usize>,
    held: Vec<Vec<f64>>,
    held_labels: Vec<usize>,
}

fn head_unit(v: &[f64], size: usize) -> Vec<f64> {
    let head = &v[..size];
    let norm = head.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    head.iter().map(|x| x / norm).collect()
}

/// The class scores of every rule for one held-out descriptor `b` at relative λ `c`.
fn rule_scores(
    f: &Fold,
    classes: usize,
    solver: &mut Homotopy,
    b: &[f64],
    c: f64,
) -> Result<[Vec<f64>; 4]> {
    let d = &f.dictionary;
    let mut cos = vec![0.0; d.cols()];
    certificate::correlate(d, b, &mut cos);
    let lambda0 = cos.iter().chain(b).map(|v| v.abs()).fold(0.0, f64::max);
    let problem = Problem::lasso(d, b, c * lambda0)?;
    let solution = solver.solve(&problem)?;
    let x_hat = solution.x_hat();
    let mut sum = vec![0.0; classes];
    let mut magnitude = vec![0.0; classes];
    let mut by_class: Vec<Vec<f64>> = vec![Vec::new(); classes];
    let base: Vec<f64> = b.iter().zip(&solution.e).map(|(b, e)| b - e).collect();
    let mut residual: Vec<Vec<f64>> = vec![base; classes];
    for (j, (&x, &l)) in x_hat.iter().zip(&f.atom_labels).enumerate() {
        sum[l] += x;
        magnitude[l] += x.abs();
        by_class[l].push(x);
        let xj = solution.x[j];
        if xj != 0.0 {
            residual[l]
                .iter_mut()
                .zip(d.column(j))
                .for_each(|(r, a)| *r -= xj * a);
        }
    }
    let top3 = by_class
        .into_iter()
        .map(|mut v| {
            v.sort_by(|a, b| b.total_cmp(a));
            v.iter().take(3).sum()
        })
        .collect();
    let residual = residual
        .iter()
        .map(|r| -r.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect();
    Ok([sum, residual, magnitude, top3])
}

/// Index of the largest score (the first on ties).
fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// Mean class accuracy of each rule over the folds at relative λ `c`.
fn score(folds: &[Fold], classes: usize, c: f64) -> Result<[f64; 4]> {
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let mut matrices: Vec<ConfusionMatrix> =
        (0..4).map(|_| ConfusionMatrix::new(classes)).collect();
    for f in folds {
        let all: Vec<[Vec<f64>; 4]> = f
            .held
            .par_iter()
            .map_init(Homotopy::default, |solver, b| {
                rule_scores(f, classes, solver, b, c)
            })
            .collect::<Result<_>>()?;
        for (scores, &l) in all.iter().zip(&f.held_labels) {
            for (m, s) in matrices.iter_mut().zip(scores) {
                m.add(l, Some(argmax(s)))?;
            }
        }
    }
    let mut out = [0.0; 4];
    for (o, m) in out.iter_mut().zip(&matrices) {
        *o = m.summary(&names)?.mean_class_accuracy;
    }
    Ok(out)
}

/// A candidate's GIST weight, GIST kernel and whether it adds the crops.
fn candidate(name: &str) -> Result<(f64, &'static str, bool)> {
    Ok(match name {
        "T" => (0.6, "linear", false),
        "w0.4" => (0.4, "linear", false),
        "w0.8" => (0.8, "linear", false),
        "w1.0" => (1.0, "linear", false),
        "gchi2" => (0.6, "chi2", false),
        "gchi2m" => (0.6, "chi2-mass", false),
        "crops" => (0.6, "linear", true),
        _ => return Err(anyhow!("{name}: unknown candidate")),
    })
}

fn parse<T: std::str::FromStr>(list: &str) -> Result<Vec<T>> {
    list.split(',')
        .map(|v| v.parse().map_err(|_| anyhow!("{v:?}: not a number")))
        .collect()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, names, sizes, lambdas] = args.as_slice() else {
        return Err(anyhow!(
            "usage: scene15_round8 ROOT CANDIDATES SIZES LAMBDAS"
        ));
    };
    let lambdas: Vec<f64> = parse(lambdas)?;
    let sizes: Vec<usize> = parse(sizes)?;
    let largest = *sizes.iter().max().ok_or_else(|| anyhow!("no size"))?;
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    let train = labelled_folders(&PathBuf::from(root).join("train"))?;
    let paths: Vec<PathBuf> = train.items.iter().map(|(p, _)| p.clone()).collect();
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let classes = train.classes.len();
    let label_of = |i: usize| labels[i % labels.len()];
    println!("candidate\trule\tsize\tlambda\tcv");
    for name in names.split(',') {
        let started = Instant::now();
        let (w, gist_kind, crops) = candidate(name)?;
        let b = base(&cache, &paths, gist_kind, crops)?;
        let w2 = w * w;
        let k = |i: usize, j: usize| {
            let ij = i * b.n + j;
            (f64::from(b.centrist[ij]) + w2 * f64::from(b.gist[ij])) / (1.0 + w2)
        };
        let views = if crops { 4 } else { 2 };
        let mut by_size: Vec<Vec<Fold>> = sizes.iter().map(|_| Vec::new()).collect();
        for (atoms, held) in splits(&labels, views) {
            let [a, h] = kernel_pca(&k, &atoms, &held, largest)?;
            for (s, &size) in sizes.iter().enumerate() {
                let mut dictionary =
                    Dictionary::with_capacity(size, a.len(), Normalization::Normalize);
                for v in &a {
                    dictionary.push(&head_unit(v, size))?;
                }
                by_size[s].push(Fold {
                    dictionary,
                    atom_labels: atoms.iter().map(|&i| label_of(i)).collect(),
                    held: h.iter().map(|v| head_unit(v, size)).collect(),
                    held_labels: held.iter().map(|&i| label_of(i)).collect(),
                });
            }
        }
        for (folds, size) in by_size.iter().zip(&sizes) {
            for &lambda in &lambdas {
                let cv = score(folds, classes, lambda)?;
                for (rule, v) in RULES.iter().zip(cv) {
                    println!("{name}\t{rule}\t{size}\t{lambda}\t{v:.3}");
                }
            }
        }
        eprintln!("{name}: {:.0} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}
