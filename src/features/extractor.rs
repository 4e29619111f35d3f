//! Turning images (or image files) into descriptors: [`describe`] for one image,
//! [`Extractor`] for many, holding precomputed state (the GIST filter bank) and decoding +
//! describing files in parallel with rayon. Results keep the input order and do not depend on
//! the number of threads.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::gist::GistExtractor;
use super::{
    centrist, hog, load_grey, phog, thumb, BaseSpec, DescriptorSpec, FeatureError, GreyImage,
    Result,
};

/// The descriptor of `image` under one computed spec (already validated).
fn describe_base<'a>(
    spec: BaseSpec,
    gist: &dyn Fn() -> &'a GistExtractor,
    image: &GreyImage,
) -> Result<Vec<f64>> {
    match spec {
        BaseSpec::Thumb {
            width,
            height,
            patch_norm,
        } => thumb::thumbnail(image, width, height, patch_norm),
        BaseSpec::Hog { width, height } => hog::hog(image, width, height),
        BaseSpec::HogShift {
            width,
            height,
            shift,
        } => hog::hog_shift(image, width, height, shift),
        BaseSpec::HogVariant(v) => v.describe(image),
        BaseSpec::Gist => gist().describe(image),
        BaseSpec::Centrist { levels } => centrist::centrist(image, levels),
        BaseSpec::CentristScales { levels, scales } => {
            super::centrist_scales::centrist_scales(image, levels, scales)
        }
        BaseSpec::Phog { levels } => phog::phog(image, levels),
    }
}

/// The descriptor of `image` under `spec`: finite, unit ℓ2 norm, deterministic.
///
/// Errors: [`FeatureError::InvalidSpec`] for `file` or an invalid spec,
/// [`FeatureError::ConstantImage`] when the image has no variance at the descriptor's scale,
/// [`FeatureError::ImageTooSmall`] / buffer errors for malformed images.
pub fn describe(spec: &DescriptorSpec, image: &GreyImage) -> Result<Vec<f64>> {
    describe_with(spec, &GistExtractor::shared, image)
}

fn describe_with<'a>(
    spec: &DescriptorSpec,
    gist: &dyn Fn() -> &'a GistExtractor,
    image: &GreyImage,
) -> Result<Vec<f64>> {
    spec.validate()?;
    image.validate()?;
    match *spec {
        DescriptorSpec::Base(base) => describe_base(base, gist, image),
        DescriptorSpec::Concat(concat) => {
            let parts = concat
                .parts()
                .map(|part| describe_base(part.kind, gist, image))
                .collect::<Result<Vec<_>>>()?;
            let parts: Vec<&[f64]> = parts.iter().map(Vec::as_slice).collect();
            concat.combine(&parts)
        }
        DescriptorSpec::File => Err(FeatureError::InvalidSpec(
            "file: descriptors are read from a feature matrix, not computed from images".into(),
        )),
    }
}

/// Descriptors of a list of files, in input order, with the files that were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct DescribedFrames {
    /// One unit-norm descriptor per kept frame.
    pub descriptors: Vec<Vec<f64>>,
    /// Paths of the kept frames (same order as `descriptors`).
    pub paths: Vec<PathBuf>,
    /// Input positions of the kept frames.
    pub indices: Vec<usize>,
    /// Skipped frames and why (only when skipping was asked for).
    pub skipped: Vec<(PathBuf, String)>,
}

/// A descriptor computer for one spec, holding its precomputed state; share it by `&`.
#[derive(Debug)]
pub struct Extractor {
    spec: DescriptorSpec,
    gist: Option<GistExtractor>,
}

impl Extractor {
    /// Validates `spec` and precomputes what it needs; `file` is an `InvalidSpec` error.
    pub fn new(spec: DescriptorSpec) -> Result<Self> {
        spec.validate()?;
        let gist =
            match spec {
                DescriptorSpec::Base(BaseSpec::Gist) => Some(GistExtractor::new()),
                DescriptorSpec::Concat(c) if c.parts().any(|p| p.kind == BaseSpec::Gist) => {
                    Some(GistExtractor::new())
                }
                DescriptorSpec::File => return Err(FeatureError::InvalidSpec(
                    "file: descriptors are read from a feature matrix, not computed from images"
                        .into(),
                )),
                _ => None,
            };
        Ok(Extractor { spec, gist })
    }

    /// The spec this extractor computes.
    pub fn spec(&self) -> &DescriptorSpec {
        &self.spec
    }

    /// Descriptor length.
    pub fn dim(&self) -> usize {
        self.spec.dim().unwrap_or(0)
    }

    /// The descriptor of one image (see [`describe`]).
    pub fn describe(&self, image: &GreyImage) -> Result<Vec<f64>> {
        match &self.gist {
            Some(g) => describe_with(&self.spec, &|| g, image),
            None => describe_with(&self.spec, &GistExtractor::shared, image),
        }
    }

    /// Decodes and describes `paths` in parallel, keeping input order.
    ///
    /// With `skip_unreadable`, frames that cannot be decoded or described (e.g. a constant
    /// image) are left out and listed in `skipped`; otherwise the first failing frame in
    /// input order is the error (`UnreadableImage`, or `Frame` wrapping the descriptor error).
    /// `progress` is called with the number of frames finished so far, from worker threads.
    pub fn describe_paths(
        &self,
        paths: &[PathBuf],
        skip_unreadable: bool,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<DescribedFrames> {
        self.describe_paths_by(paths, skip_unreadable, progress, false)
    }

    /// [`Extractor::describe_paths`] of the left–right mirrored images
    /// ([`GreyImage::mirrored`]), e.g. to add mirrored training images as extra examples.
    pub fn describe_mirrored_paths(
        &self,
        paths: &[PathBuf],
        skip_unreadable: bool,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<DescribedFrames> {
        self.describe_paths_by(paths, skip_unreadable, progress, true)
    }

    fn describe_paths_by(
        &self,
        paths: &[PathBuf],
        skip_unreadable: bool,
        progress: &(dyn Fn(usize) + Sync),
        mirror: bool,
    ) -> Result<DescribedFrames> {
        let done = AtomicUsize::new(0);
        let first_error = AtomicUsize::new(usize::MAX);
        let results: Vec<Option<Result<Vec<f64>>>> = paths
            .par_iter()
            .enumerate()
            .map(|(i, path)| {
                // Without skipping, frames after a known failure need not be computed.
                if !skip_unreadable && i > first_error.load(Ordering::Relaxed) {
                    return None;
                }
                let result = load_grey(path).and_then(|image| {
                    let image = if mirror { image.mirrored() } else { image };
                    self.describe(&image).map_err(|e| FeatureError::Frame {
                        path: path.clone(),
                        source: Box::new(e),
                    })
                });
                if result.is_err() {
                    first_error.fetch_min(i, Ordering::Relaxed);
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                Some(result)
            })
            .collect();
        let mut frames = DescribedFrames {
            descriptors: Vec::with_capacity(paths.len()),
            paths: Vec::with_capacity(paths.len()),
            indices: Vec::with_capacity(paths.len()),
            skipped: Vec::new(),
        };
        for (i, (path, result)) in paths.iter().zip(results).enumerate() {
            match result {
                Some(Ok(d)) => {
                    frames.descriptors.push(d);
                    frames.paths.push(path.clone());
                    frames.indices.push(i);
                }
                Some(Err(e)) if skip_unreadable => {
                    let reason = match &e {
                        FeatureError::UnreadableImage { source, .. } => source.to_string(),
                        FeatureError::Frame { source, .. } => source.to_string(),
                        other => other.to_string(),
                    };
                    frames.skipped.push((path.clone(), reason));
                }
                Some(Err(e)) => return Err(e),
                // Only after an error at a smaller index, returned above.
                None => {}
            }
        }
        Ok(frames)
    }
}
