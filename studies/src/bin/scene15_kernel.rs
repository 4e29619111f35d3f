//! Scene-15, training split only: an ℓ1 code in the principal coordinates of an exact kernel
//! (docs/decisions/25-categorize-defaults.md, seventh round). The cached `centrist:2:scales2`
//! and `gist` descriptors of `scene15_choose` ($STUDY_CACHE, default /tmp/scene15-cache; the
//! 1,500 training images and their mirrors) give three Gram matrices over all 3,000 (cached
//! there too): with `c` the unit-norm CENTRIST part and `h = c²` its histogram mass, the
//! Hellinger `⟨c, c'⟩`, the intersection `Σ min(h, h')` and the χ² `Σ 2hh'/(h + h')`; the
//! kernel of an image pair is `(K_c + 0.36·⟨g, g'⟩)/1.36` (GIST weighted 0.6 as in today's
//! concatenation, so the Hellinger row is today's descriptor's linear kernel), or its
//! exponential `exp(−(2 − 2K)/D̄)` (D̄: the mean distance over the fold's atoms).
//!
//! Each of the command's folds (5, 6 held-out per class and fold, mirrors of the other folds
//! as atoms) fits kernel PCA on its atoms alone (every atom a landmark: the centred Gram
//! `V Λ Vᵀ`, coordinate i of x `v_iᵀ k̃(x)/√λ_i`), keeps the leading coordinates (unit norm,
//! like the library's PCA) and codes the held-out images at relative λ.
//!
//! `cargo run --release -p l1place-studies --bin scene15_kernel -- ROOT KERNELS SIZES LAMBDAS`,
//! e.g. `... ../shared/datasets/scene15 hellinger,hik,chi2,exp-hik,exp-chi2 128,256 0.07,0.1,0.15`.

use anyhow::{anyhow, Context, Result};
use faer::{Mat, Side};
use l1place::datasets::{labelled_folders, read_matrix, Orientation};
use l1place::eval::ConfusionMatrix;
use l1place::tasks::categorize::{CategorizeSettings, Categorizer};
use rayon::prelude::*;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

const FOLDS: usize = 5;
const HELD: usize = 6;
const GIST_WEIGHT2: f64 = 0.36;
const BLOCK: usize = 16;

/// A cached matrix of descriptors, one per image, as unit-norm `f32` rows.
fn load(cache: &Path, name: &str) -> Result<Vec<Vec<f32>>> {
    let file = cache.join(name);
    let m = read_matrix(&file, Orientation::RowPerFrame)
        .with_context(|| format!("{}: run scene15_choose first", file.display()))?;
    Ok((0..m.cols)
        .map(|k| {
            let v = m.column(k);
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
            v.iter().map(|x| (x / norm) as f32).collect()
        })
        .collect())
}

/// The three CENTRIST Gram entries of one pair: Hellinger, intersection, χ².
fn pair(a: &[f32], b: &[f32]) -> [f64; 3] {
    let mut acc = [[0f32; 8]; 3];
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            let p = x[l] * y[l];
            let (hx, hy) = (x[l] * x[l], y[l] * y[l]);
            acc[0][l] += p;
            acc[1][l] += if hx < hy { hx } else { hy };
            acc[2][l] += 2.0 * p * p / (hx + hy + 1e-30);
        }
    }
    let mut out = acc.map(|a| a.iter().map(|&v| f64::from(v)).sum::<f64>());
    let tail = a.len() - a.len() % 8;
    for (x, y) in a[tail..].iter().zip(&b[tail..]) {
        let (hx, hy) = (x * x, y * y);
        out[0] += f64::from(x * y);
        out[1] += f64::from(hx.min(hy));
        out[2] += f64::from(2.0 * x * y * x * y / (hx + hy + 1e-30));
    }
    out
}

/// The three CENTRIST Gram matrices (n × n, row-major `f32`) over `c`, in row blocks.
fn grams(c: &[Vec<f32>]) -> [Vec<f32>; 3] {
    let n = c.len();
    let rows: Vec<(usize, Vec<[f64; 3]>)> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let lo = b * BLOCK;
            let hi = (lo + BLOCK).min(n);
            let mut out = vec![[0.0; 3]; (hi - lo) * hi];
            for j in 0..hi {
                for i in lo.max(j)..hi {
                    out[(i - lo) * hi + j] = pair(&c[i], &c[j]);
                }
            }
            (lo, out)
        })
        .collect();
    let mut g = [vec![0f32; n * n], vec![0f32; n * n], vec![0f32; n * n]];
    for (lo, out) in rows {
        let width = out.len() / BLOCK.min(n - lo);
        for (r, row) in out.chunks_exact(width).enumerate() {
            let i = lo + r;
            for (j, v) in row.iter().enumerate().take(i + 1) {
                for k in 0..3 {
                    g[k][i * n + j] = v[k] as f32;
                    g[k][j * n + i] = v[k] as f32;
                }
            }
        }
    }
    g
}

/// The GIST linear Gram matrix.
fn gist_gram(g: &[Vec<f32>]) -> Vec<f32> {
    let n = g.len();
    let rows: Vec<Vec<f32>> = (0..n)
        .into_par_iter()
        .map(|i| {
            (0..n)
                .map(|j| g[i].iter().zip(&g[j]).map(|(a, b)| a * b).sum())
                .collect()
        })
        .collect();
    rows.concat()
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

/// The four base Gram matrices over images then mirrors (Hellinger, intersection, χ², GIST).
fn base_grams(cache: &Path) -> Result<(usize, [Vec<f32>; 4])> {
    let names = ["hellinger", "hik", "chi2", "gist"];
    let files: Vec<PathBuf> = names
        .iter()
        .map(|k| cache.join(format!("kernel-{k}-3000.f32")))
        .collect();
    let n = 3000;
    if let [Some(a), Some(b), Some(c), Some(d)] = [0, 1, 2, 3].map(|k| read_raw(&files[k], n * n)) {
        return Ok((n, [a, b, c, d]));
    }
    let mut c = load(cache, "centrist_2_scales2-15748-train.npy")?;
    c.extend(load(cache, "centrist_2_scales2-15748-mirror.npy")?);
    let mut g = load(cache, "gist-512-train.npy")?;
    g.extend(load(cache, "gist-512-mirror.npy")?);
    if c.len() != n || g.len() != n {
        return Err(anyhow!("expected {n} cached descriptors, got {}", c.len()));
    }
    let started = Instant::now();
    let [a, b, cc] = grams(&c);
    let d = gist_gram(&g);
    eprintln!("Gram matrices: {:.0} s", started.elapsed().as_secs_f64());
    for (file, m) in files.iter().zip([&a, &b, &cc, &d]) {
        write_raw(file, m)?;
    }
    Ok((n, [a, b, cc, d]))
}

/// One fold's kernel-PCA coordinates: atoms, held-out images, their labels.
struct Fold {
    atoms: Vec<Vec<f64>>,
    atom_labels: Vec<usize>,
    held: Vec<Vec<f64>>,
    held_labels: Vec<usize>,
}

/// Indices (into images then mirrors) of each fold's atoms and held-out images.
fn splits(labels: &[usize]) -> Vec<(Vec<usize>, Vec<usize>)> {
    let images = labels.len();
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
                .filter(|&i| rank[i] % FOLDS == f && rank[i] / FOLDS < HELD)
                .collect();
            let atoms = fit.iter().copied().chain(fit.iter().map(|i| i + images));
            (atoms.collect(), held)
        })
        .collect()
}

/// Kernel PCA on `atoms` of the kernel `k(i, j)`, `size` leading coordinates of everything.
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
    if let Some(&c) = lead.iter().find(|&&c| s[c] <= 1e-10 * s[n - 1]) {
        return Err(anyhow!(
            "kernel PCA: component {} has no variance",
            n - 1 - c
        ));
    }
    let unit = |mut v: Vec<f64>| {
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        v.iter_mut().for_each(|x| *x /= norm);
        v
    };
    let atom_coords = (0..n)
        .map(|j| unit(lead.iter().map(|&c| s[c].sqrt() * u[(j, c)]).collect()))
        .collect();
    let held_coords = held
        .par_iter()
        .map(|&x| {
            let row: Vec<f64> = atoms.iter().map(|&a| k(x, a)).collect();
            let mean = row.iter().sum::<f64>() / n as f64;
            let kt: Vec<f64> = (0..n).map(|j| row[j] - mean - col[j] + all).collect();
            let z = lead
                .iter()
                .map(|&c| (0..n).map(|j| u[(j, c)] * kt[j]).sum::<f64>() / s[c].sqrt())
                .collect();
            unit(z)
        })
        .collect();
    Ok([atom_coords, held_coords])
}

/// Mean class accuracy of the folds at relative λ.
fn score(folds: &[Fold], classes: usize, lambda: f64) -> Result<f64> {
    let names: Vec<String> = (0..classes).map(|c| c.to_string()).collect();
    let mut matrix = ConfusionMatrix::new(classes);
    for f in folds {
        let settings = CategorizeSettings {
            lambda,
            pca: None,
            ..CategorizeSettings::default()
        };
        let model = Categorizer::new(settings, &f.atoms, &f.atom_labels, classes, None)?;
        for (r, &l) in model
            .classify_all(&f.held, &|| {})?
            .iter()
            .zip(&f.held_labels)
        {
            matrix.add(l, r.prediction)?;
        }
    }
    Ok(matrix.summary(&names)?.mean_class_accuracy)
}

/// A kernel over sample indices.
type KernelFn<'a> = Box<dyn Fn(usize, usize) -> f64 + Sync + 'a>;

/// The kernel named `name` over the base Gram matrices (`n` samples), and whether it is the
/// exponential of its distance.
fn kernel<'a>(name: &str, n: usize, base: &'a [Vec<f32>; 4]) -> Result<(bool, KernelFn<'a>)> {
    let (exp, part) = match name.strip_prefix("exp-") {
        Some(p) => (true, p),
        None => (false, name),
    };
    let which = match part {
        "hellinger" => 0,
        "hik" => 1,
        "chi2" => 2,
        _ => return Err(anyhow!("{name}: unknown kernel")),
    };
    let (c, g) = (&base[which], &base[3]);
    Ok((
        exp,
        Box::new(move |i, j| {
            let ij = i * n + j;
            (f64::from(c[ij]) + GIST_WEIGHT2 * f64::from(g[ij])) / (1.0 + GIST_WEIGHT2)
        }),
    ))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, kernels, sizes, lambdas] = args.as_slice() else {
        return Err(anyhow!("usage: scene15_kernel ROOT KERNELS SIZES LAMBDAS"));
    };
    let lambdas: Vec<f64> = lambdas
        .split(',')
        .map(|v| v.parse().with_context(|| format!("{v:?}: not a number")))
        .collect::<Result<_>>()?;
    let sizes: Vec<usize> = sizes
        .split(',')
        .map(|v| v.parse().with_context(|| format!("{v:?}: not a count")))
        .collect::<Result<_>>()?;
    let largest = *sizes.iter().max().ok_or_else(|| anyhow!("no size"))?;
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    let train = labelled_folders(&PathBuf::from(root).join("train"))?;
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let classes = train.classes.len();
    let (n, base) = base_grams(&cache)?;
    let label_of = |i: usize| labels[i % labels.len()];
    println!("kernel\tsize\tlambda\tcv");
    for name in kernels.split(',') {
        let started = Instant::now();
        let (exp, k) = kernel(name, n, &base)?;
        let mut by_size: Vec<Vec<Fold>> = sizes.iter().map(|_| Vec::new()).collect();
        for (atoms, held) in splits(&labels) {
            let scale = if exp {
                let (sum, count) = atoms
                    .iter()
                    .step_by(7)
                    .flat_map(|&i| atoms.iter().step_by(5).map(move |&j| (i, j)))
                    .filter(|(i, j)| i != j)
                    .fold((0.0, 0usize), |(s, c), (i, j)| {
                        (s + 2.0 - 2.0 * k(i, j), c + 1)
                    });
                sum / count.max(1) as f64
            } else {
                1.0
            };
            let mapped = |i: usize, j: usize| {
                let v = k(i, j);
                if exp {
                    (-(2.0 - 2.0 * v) / scale).exp()
                } else {
                    v
                }
            };
            let [a, h] = kernel_pca(&mapped, &atoms, &held, largest)?;
            for (s, &size) in sizes.iter().enumerate() {
                let cut = |v: &Vec<f64>| {
                    let head = &v[..size];
                    let norm = head.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
                    head.iter().map(|x| x / norm).collect()
                };
                by_size[s].push(Fold {
                    atoms: a.iter().map(cut).collect(),
                    atom_labels: atoms.iter().map(|&i| label_of(i)).collect(),
                    held: h.iter().map(cut).collect(),
                    held_labels: held.iter().map(|&i| label_of(i)).collect(),
                });
            }
        }
        for (folds, size) in by_size.iter().zip(&sizes) {
            for &lambda in &lambdas {
                let cv = score(folds, classes, lambda)?;
                println!("{name}\t{size}\t{lambda}\t{cv:.3}");
            }
        }
        eprintln!("{name}: {:.0} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}
