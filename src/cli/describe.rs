//! `l1place describe`: the descriptors themselves, one unit-norm vector per frame, written as a
//! `.npy` (or `.csv`) matrix with one row per frame, so other tools can use ours and ours
//! theirs (`--descriptor file`).

use super::common::{self, emit, DescriptorArgs};
use anyhow::{bail, Result};
use clap::Args;
use l1place::datasets::{write_csv, write_npy, FeatureMatrix, Orientation};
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
