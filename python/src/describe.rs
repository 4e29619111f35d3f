//! `describe(paths, descriptor)`: the descriptors of image folders, image files, `.txt` lists or
//! `synthetic`, computed by the same library calls as `l1place describe` (so the numbers are
//! the same), as a frames × dim float64 array with unit-norm rows.

use crate::arrays;
use crate::errors::IntoPy;
use l1place::datasets::{load_frames, parse_sources, SyntheticConfig};
use l1place::features::DescriptorSpec;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;

/// One path-like or a sequence of them, as the CLI's SOURCE arguments.
fn sources(paths: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(one) = paths.extract::<PathBuf>() {
        return Ok(vec![one.to_string_lossy().into_owned()]);
    }
    let many: Vec<PathBuf> = paths
        .extract()
        .map_err(|_| PyValueError::new_err("paths: expected a path or a sequence of paths"))?;
    Ok(many
        .into_iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect())
}

/// Describe the frames of `paths` (a folder of images, an image file, a .txt list of images,
/// "synthetic", or a sequence of these played in order; folders in natural order) with
/// `descriptor` ("thumb:WxH[:patchK]", "hog:WxH" or "gist"). Files listed in `exclude` are left
/// out. Returns a float64 array of shape (frames, dim), one unit-norm row per frame, equal to
/// what `l1place describe` writes. Missing files raise OSError (FileNotFoundError),
/// undecodable images and bad specs ValueError. The GIL is released while describing.
#[pyfunction]
#[pyo3(signature = (paths, descriptor="hog:64x48", exclude=Vec::new()))]
pub fn describe<'py>(
    py: Python<'py>,
    paths: &Bound<'py, PyAny>,
    descriptor: &str,
    exclude: Vec<PathBuf>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let spec: DescriptorSpec = descriptor.parse().py_context(|| "descriptor".into())?;
    let sources = sources(paths)?;
    // As in the CLI: the sources are parsed first (their errors without context), then read.
    let source = parse_sources(&sources).py()?.excluding(&exclude);
    let frames = py.detach(|| {
        load_frames(
            &source,
            spec,
            &SyntheticConfig::default(),
            false,
            &|_, _| {},
        )
    });
    let frames = frames.py_context(|| format!("reading {}", sources.join(" ")))?;
    let rows = frames.len();
    let dimension = frames.dimension;
    arrays::to_numpy2(py, rows, dimension, frames.descriptors.concat())
}
