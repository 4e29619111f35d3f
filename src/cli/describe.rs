//! `l1place describe`: the descriptors themselves, one unit-norm vector per frame, written as a
//! `.npy` (or `.csv`) matrix with one row per frame, so other tools can use ours and ours
//! theirs (a `.npy`/`.csv` SOURCE is read as `--descriptor file`). `--out` is a matrix file or,
//! as for every other command, a folder (which receives `descriptors.npy`).

use super::common::{self, emit, DescriptorArgs};
use anyhow::Result;
use clap::Args;
use l1place::datasets::{parse_sources, write_csv, write_npy, FeatureMatrix, Orientation, Source};
use l1place::features::image_dimensions;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments of `l1place describe`.
#[derive(Debug, Args)]
pub struct DescribeArgs {
    /// Image folders, image files, .txt lists, or `synthetic`.
    #[arg(required = true)]
    sources: Vec<String>,
    #[command(flatten)]
    descriptor: DescriptorArgs,
    /// Images to leave out: a path, or a bare file name matched within the sources (e.g.
    /// `--exclude ground_truth.bmp`); one that leaves out nothing is an error.
    #[arg(long)]
    exclude: Vec<PathBuf>,
    /// Output: a matrix file ending in .npy (f64) or .csv, one row per frame; or a folder (an
    /// existing one, or any path without those extensions), which receives descriptors.npy.
    #[arg(long)]
    out: PathBuf,
}

/// The matrix file `--out` names: `out` itself when it ends in .npy/.csv and is not a folder,
/// else `out/descriptors.npy` (the folder is created).
fn output_file(out: &Path) -> Result<(PathBuf, bool)> {
    let extension = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some(e @ ("npy" | "csv")) if !out.is_dir() => Ok((out.to_path_buf(), e == "csv")),
        _ => {
            common::check_output_folder(out, "--out")?;
            Ok((out.join("descriptors.npy"), false))
        }
    }
}

/// Runs `l1place describe`.
pub fn run(args: DescribeArgs) -> Result<()> {
    let args = DescribeArgs {
        descriptor: args.descriptor.for_sources(&args.sources),
        ..args
    };
    let (out, csv) = output_file(&args.out)?;
    for source in &args.sources {
        warn_mixed_sizes(source, &args.exclude);
    }
    let loaded = common::load_excluding(&args.sources, &[], &args.exclude, &args.descriptor)?;
    let frames = &loaded.frames;
    let matrix = FeatureMatrix {
        rows: frames.dimension,
        cols: frames.len(),
        data: frames.descriptors.concat(),
    };
    if csv {
        write_csv(&out, &matrix, Orientation::RowPerFrame)?;
    } else {
        write_npy(&out, &matrix, Orientation::RowPerFrame)?;
    }
    emit(&format!(
        "{} frames × {} values ({}) written to {} in {:.2} s",
        matrix.cols,
        matrix.rows,
        frames.spec,
        out.display(),
        loaded.describe_seconds
    ));
    Ok(())
}

/// Warns (stderr) about the images of one source whose size differs from the most common
/// size there: a ground-truth image left in the folder would otherwise become a frame.
fn warn_mixed_sizes(source: &str, exclude: &[PathBuf]) {
    let Ok(Source::Images(paths)) =
        parse_sources(std::slice::from_ref(&source.to_string())).map(|s| s.excluding(exclude))
    else {
        return;
    };
    let sizes: Vec<_> = paths
        .iter()
        .filter_map(|p| image_dimensions(p).ok().map(|d| (p, d)))
        .collect();
    let mut counts = BTreeMap::new();
    for (_, d) in &sizes {
        *counts.entry(*d).or_insert(0usize) += 1;
    }
    let Some((&common, _)) = counts.iter().max_by_key(|(_, &n)| n) else {
        return;
    };
    for (path, (w, h)) in sizes.iter().filter(|(_, d)| *d != common) {
        eprintln!(
            "warning: {} is {w}x{h} but most images of {source} are {}x{} (left in the folder by \
             mistake? --exclude it)",
            path.display(),
            common.0,
            common.1
        );
    }
}
