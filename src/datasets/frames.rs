//! From a [`Source`] and a descriptor spec to the descriptors a task consumes: one unit-norm
//! vector per frame, with the frame names and, for the synthetic world, its poses, exact
//! ground truth and place labels. Images are decoded and described in parallel; feature
//! matrices are read as they are (`--descriptor file`), one row per frame. Each frame keeps its
//! position in the source as given ([`Frames::positions`]): frames skipped as unreadable leave
//! gaps, so ground truth indexed by source position stays aligned.

use super::{
    read_matrix, DatasetError, FeatureMatrix, Orientation, Source, SyntheticConfig, SyntheticWorld,
};
use crate::features::{DescriptorSpec, Extractor, FeatureError};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Errors while turning a source into descriptors.
#[derive(Debug, thiserror::Error)]
pub enum FramesError {
    /// A reader failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Decoding or describing failed.
    #[error(transparent)]
    Feature(#[from] FeatureError),
    /// `--descriptor file` needs a matrix source, and a matrix source needs `file`.
    #[error("descriptor {spec} does not fit source {source_kind}: {reason}")]
    SpecMismatch {
        /// The spec given.
        spec: String,
        /// What the source was.
        source_kind: &'static str,
        /// What to do instead.
        reason: &'static str,
    },
    /// A source that yields no frames.
    #[error("the source holds no frames")]
    Empty,
}

/// Descriptors of a sequence of frames, in playing order.
#[derive(Debug, Clone)]
pub struct Frames {
    /// The spec that produced them.
    pub spec: DescriptorSpec,
    /// Descriptor length.
    pub dimension: usize,
    /// One unit-norm descriptor per frame.
    pub descriptors: Vec<Vec<f64>>,
    /// A name per frame: the file path, or `synthetic:k` / `matrix:k`.
    pub names: Vec<String>,
    /// Position in the source of each frame (strictly increasing; gaps are skipped frames).
    pub positions: Vec<usize>,
    /// Frames in the source as given, skipped ones included.
    pub source_frames: usize,
    /// Frames left out by `skip_unreadable`, with the reason, in source order.
    pub skipped: Vec<(PathBuf, String)>,
    /// The synthetic world, when the source was `synthetic`.
    pub world: Option<SyntheticWorld>,
}

impl Frames {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.descriptors.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.descriptors.is_empty()
    }

    /// Frames numbered 0, 1, … with nothing skipped.
    pub fn contiguous(count: usize) -> (Vec<usize>, usize) {
        ((0..count).collect(), count)
    }

    /// The source position of frame `k` (its index among the described frames).
    pub fn position(&self, k: usize) -> usize {
        self.positions.get(k).copied().unwrap_or(k)
    }

    /// The described frame at source position `position`, if it was not skipped.
    pub fn at_position(&self, position: usize) -> Option<usize> {
        self.positions.binary_search(&position).ok()
    }

    /// Keeps the frames whose entry of `keep` is true (frames past `keep` stay); each keeps its
    /// source position, so the frames left out count like skipped ones for index-based ground
    /// truth.
    pub fn retain(&mut self, keep: &[bool]) {
        retain_by(&mut self.descriptors, keep);
        retain_by(&mut self.names, keep);
        retain_by(&mut self.positions, keep);
    }

    /// Source positions of the skipped frames, in order (one per entry of `skipped`).
    pub fn skipped_positions(&self) -> Vec<usize> {
        let mut kept = self.positions.iter().peekable();
        (0..self.source_frames)
            .filter(|p| {
                if kept.peek() == Some(&p) {
                    kept.next();
                    false
                } else {
                    true
                }
            })
            .collect()
    }
}

/// The error for row `k` of a matrix source being all zeros; two columns of non-negative
/// integers are named as what they most likely are, a ground-truth pairs file.
fn not_descriptors(path: &Path, matrix: &FeatureMatrix, k: usize) -> DatasetError {
    let pairs = matrix.rows == 2
        && (0..matrix.cols).all(|c| {
            (matrix.column(c).iter()).all(|&v| v >= 0.0 && v.fract() == 0.0 && v.is_finite())
        });
    let reason = match pairs {
        true => "two columns of frame numbers look like ground-truth pairs; give them with --gt"
            .to_string(),
        false => format!("row {k} is all zeros"),
    };
    DatasetError::NotDescriptors {
        path: path.to_path_buf(),
        reason,
    }
}

/// Keeps the entries of `values` whose flag in `keep` is true (entries past `keep` stay).
fn retain_by<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    values.retain(|_| {
        k += 1;
        keep.get(k - 1).copied().unwrap_or(true)
    });
}

/// Loads and describes the frames of `source`. `progress(done, total)` is called from worker
/// threads as frames finish (the CLI draws a bar; the library never prints).
pub fn load_frames(
    source: &Source,
    spec: DescriptorSpec,
    synthetic: &SyntheticConfig,
    skip_unreadable: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Frames, FramesError> {
    let frames = match source {
        Source::Matrix(path) => matrix_frames(path, spec)?,
        Source::Images(paths) => image_frames(paths, spec, skip_unreadable, progress)?,
        Source::Synthetic => synthetic_frames(spec, synthetic, progress)?,
    };
    if frames.is_empty() {
        return Err(FramesError::Empty);
    }
    Ok(frames)
}

/// The rows of a `.npy`/`.csv` feature matrix as frames (`--descriptor file` only).
fn matrix_frames(path: &Path, spec: DescriptorSpec) -> Result<Frames, FramesError> {
    if spec != DescriptorSpec::File {
        return Err(FramesError::SpecMismatch {
            spec: spec.to_string(),
            source_kind: "a feature matrix",
            reason: "use --descriptor file with a .npy/.csv source",
        });
    }
    let matrix = read_matrix(path, Orientation::RowPerFrame)?;
    let mut descriptors = Vec::with_capacity(matrix.cols);
    for k in 0..matrix.cols {
        let zero_row = || not_descriptors(path, &matrix, k);
        descriptors.push(unit(matrix.column(k)).ok_or_else(zero_row)?);
    }
    let (positions, source_frames) = Frames::contiguous(matrix.cols);
    Ok(Frames {
        spec,
        dimension: matrix.rows,
        names: (0..matrix.cols).map(|k| format!("matrix:{k}")).collect(),
        descriptors,
        positions,
        source_frames,
        skipped: Vec::new(),
        world: None,
    })
}

/// The images of `paths`, described.
fn image_frames(
    paths: &[PathBuf],
    spec: DescriptorSpec,
    skip_unreadable: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Frames, FramesError> {
    let extractor = Extractor::new(reject_file(spec, "images")?)?;
    let total = paths.len();
    let described =
        extractor.describe_paths(paths, skip_unreadable, &|done| progress(done, total))?;
    Ok(Frames {
        spec,
        dimension: extractor.dim(),
        names: described
            .paths
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        descriptors: described.descriptors,
        positions: described.indices,
        source_frames: total,
        skipped: described.skipped,
        world: None,
    })
}

/// The synthetic world of `synthetic`, rendered and described.
fn synthetic_frames(
    spec: DescriptorSpec,
    synthetic: &SyntheticConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Frames, FramesError> {
    let extractor = Extractor::new(reject_file(spec, "the synthetic world")?)?;
    let world = super::generate(synthetic);
    let total = world.frames.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let descriptors = world
        .frames
        .par_iter()
        .map(|image| {
            let d = extractor.describe(image);
            progress(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                total,
            );
            d
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (positions, source_frames) = Frames::contiguous(total);
    Ok(Frames {
        spec,
        dimension: extractor.dim(),
        names: (0..total).map(|k| format!("synthetic:{k}")).collect(),
        descriptors,
        positions,
        source_frames,
        skipped: Vec::new(),
        world: Some(world),
    })
}

fn reject_file(
    spec: DescriptorSpec,
    source_kind: &'static str,
) -> Result<DescriptorSpec, FramesError> {
    if spec == DescriptorSpec::File {
        return Err(FramesError::SpecMismatch {
            spec: spec.to_string(),
            source_kind,
            reason: "`file` reads descriptors from a .npy/.csv source; pick thumb/hog/gist",
        });
    }
    Ok(spec)
}

/// `v/‖v‖₂`, or `None` for a zero vector.
fn unit(v: &[f64]) -> Option<Vec<f64>> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| v.iter().map(|x| x / norm).collect())
}
