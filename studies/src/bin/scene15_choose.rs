//! The full choice `l1place categorize` makes at its defaults (`choose_settings`: PCA size
//! among `DEFAULT_PCA_SIZES` and relative λ among the default grid, 5 folds, every training
//! image held out and scored once, mirrors as extra atoms) for one descriptor spec, on the
//! Scene-15 training split only: the test split is never read. Prints every (size, λ) score
//! and the choice.
//! Descriptors come from `scene15_levers`' cache ($STUDY_CACHE, default /tmp/scene15-cache:
//! run that study first for the spec's parts) or are computed here.
//!
//! `cargo run --release -p l1place-studies --bin scene15_choose -- ROOT SPEC`, e.g.
//! `... ../shared/datasets/scene15 'centrist:2:scales2+gist*0.6'`.

use anyhow::{anyhow, Context, Result};
use l1place::datasets::{labelled_folders, read_matrix, Orientation};
use l1place::features::{load_grey, DescriptorSpec, Extractor};
use l1place::tasks::categorize::{
    choose_settings, CategorizeSettings, Fixed, SelectionSettings, TrainingSet,
};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One part's descriptors of every training image (mirrored or not), cached or computed.
fn part(
    spec: DescriptorSpec,
    paths: &[PathBuf],
    cache: &Path,
    mirror: bool,
) -> Result<Vec<Vec<f64>>> {
    let side = if mirror { "mirror" } else { "train" };
    let tag = spec.to_string().replace(':', "_");
    let dim = spec
        .dim()
        .ok_or_else(|| anyhow!("{spec}: no fixed length to name its cache"))?;
    let file = cache.join(format!("{tag}-{dim}-{side}.npy"));
    if let Ok(m) = read_matrix(&file, Orientation::RowPerFrame) {
        return Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect());
    }
    let extractor = Extractor::new(spec)?;
    paths
        .par_iter()
        .map(|p| {
            let image = load_grey(p).with_context(|| p.display().to_string())?;
            let image = if mirror { image.mirrored() } else { image };
            Ok(extractor.describe(&image)?)
        })
        .collect()
}

/// The spec's descriptors, a concatenation combined from its parts by the library.
fn descriptors(
    spec: DescriptorSpec,
    paths: &[PathBuf],
    cache: &Path,
    mirror: bool,
) -> Result<Vec<Vec<f64>>> {
    let DescriptorSpec::Concat(concat) = spec else {
        return part(spec, paths, cache, mirror);
    };
    let parts = concat
        .parts()
        .map(|p| part(DescriptorSpec::from(p.kind), paths, cache, mirror))
        .collect::<Result<Vec<_>>>()?;
    (0..paths.len())
        .map(|i| {
            let row: Vec<&[f64]> = parts.iter().map(|p| p[i].as_slice()).collect();
            Ok(concat.combine(&row)?)
        })
        .collect()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, spec] = args.as_slice() else {
        return Err(anyhow!("usage: scene15_choose ROOT SPEC"));
    };
    let root = PathBuf::from(root);
    let spec: DescriptorSpec = spec.parse()?;
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    let train = labelled_folders(&root.join("train"))?;
    let paths: Vec<PathBuf> = train.items.iter().map(|(p, _)| p.clone()).collect();
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let a = descriptors(spec, &paths, &cache, false)?;
    let mirrors = descriptors(spec, &paths, &cache, true)?;
    let set = TrainingSet {
        descriptors: &a,
        labels: &labels,
        companions: Some(&mirrors),
        classes: train.classes.len(),
    };
    let choice = choose_settings(
        &CategorizeSettings::default(),
        &SelectionSettings::default(),
        &set,
        Fixed::default(),
    )?;
    let recipe = choice
        .recipe
        .ok_or_else(|| anyhow!("the selection chose no projection size"))?;
    for (k, s) in recipe.pca.iter().zip(&recipe.by_pca) {
        let cells: Vec<String> = s
            .mean_class_accuracy
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect();
        println!("{spec}\tpca {k:?}\tλ {:?}\t{}", s.grid, cells.join(" / "));
    }
    println!(
        "{spec}\tchosen pca {:?} λ {} CV mean class accuracy {:.3}\t{:.0} s",
        recipe.chosen_pca,
        recipe.lambda,
        choice.selection.map_or(f64::NAN, |s| s.best()),
        recipe.seconds
    );
    Ok(())
}
