//! `l1place describe`: the descriptors themselves, one unit-norm vector per frame, written as a
//! `.npy` (or `.csv`) matrix with one row per frame, so other tools can use ours and ours
//! theirs (`--descriptor file`).

use super::common::{self, emit, DescriptorArgs};
use anyhow::{bail, Result};
use clap::Args;
use l1place::datasets::{parse_sources, write_csv, write_npy, FeatureMatrix, Orientation, Source};
use l1place::features::image_dimensions;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `l1place describe`.
#[derive(Debug, Args)]
pub struct DescribeArgs {
    /// Image folders, image files, .txt lists, or `synthetic`.
    #[arg(required = true)]
    sources: Vec<String>,
    #[command(flatten)]
    descriptor: DescriptorArgs,
    /// Files to leave out (e.g. a ground-truth image kept in the image folder).
    #[arg(long)]
    exclude: Vec<PathBuf>,
    /// Output matrix: .npy (f64) or .csv, one row per frame.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `l1place describe`.
pub fn run(args: DescribeArgs) -> Result<()> {
    let extension = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(extension.as_deref(), Some("npy") | Some("csv")) {
        bail!(
            "{}: the output must end in .npy or .csv",
            args.out.display()
        );
    }
    for source in &args.sources {
        warn_mixed_sizes(source, &args.exclude);
    }
    let loaded = common::load(&args.sources, &args.exclude, &args.descriptor)?;
    let frames = &loaded.frames;
    let matrix = FeatureMatrix {
        rows: frames.dimension,
        cols: frames.len(),
        data: frames.descriptors.concat(),
    };
    if extension.as_deref() == Some("csv") {
        write_csv(&args.out, &matrix, Orientation::RowPerFrame)?;
    } else {
        write_npy(&args.out, &matrix, Orientation::RowPerFrame)?;
    }
    emit(&format!(
        "{} frames × {} values ({}) written to {} in {:.2} s",
        matrix.cols,
        matrix.rows,
        frames.spec,
        args.out.display(),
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
