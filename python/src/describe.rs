//! `describe(paths, descriptor)`: the descriptors of image folders, image files, `.txt` lists or
//! `synthetic`, computed by the same library calls as `l1place describe` (so the numbers are
//! the same), as a frames × dim float64 array with unit-norm rows.

use crate::arrays;
use crate::errors::IntoPy;
use l1place::datasets::{load_frames, parse_sources, Source, SyntheticConfig};
use l1place::features::{describe_atoms, AtomSpec, DescriptorSpec, Extractor};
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
/// what `l1place describe` writes. `atoms="crops:CxR@S[:mirror][:whole]"` (images only)
/// describes each image's views instead, as `match --atoms` does: a list with one (atoms, dim)
/// array per frame (a constant view, e.g. a crop of sky, is left out), a reference for
/// `match`. Missing files raise OSError (FileNotFoundError),
/// undecodable images and bad specs ValueError. The GIL is released while describing.
#[pyfunction]
#[pyo3(signature = (paths, descriptor="hog:64x48", exclude=Vec::new(), atoms="one"))]
pub fn describe<'py>(
    py: Python<'py>,
    paths: &Bound<'py, PyAny>,
    descriptor: &str,
    exclude: Vec<PathBuf>,
    atoms: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let spec: DescriptorSpec = descriptor.parse().py_context(|| "descriptor".into())?;
    let atoms: AtomSpec = atoms.parse().py_context(|| "atoms".into())?;
    let sources = sources(paths)?;
    // As in the CLI: the sources are parsed first (their errors without context), then read.
    let source = parse_sources(&sources).py()?.excluding(&exclude);
    if atoms != AtomSpec::One {
        return describe_blocks(py, &source, spec, &atoms);
    }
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
    Ok(arrays::to_numpy2(py, rows, dimension, frames.descriptors.concat())?.into_any())
}

/// The atoms of every image of `source`, one (atoms, dim) array per image, as `match --atoms`.
fn describe_blocks<'py>(
    py: Python<'py>,
    source: &Source,
    spec: DescriptorSpec,
    atoms: &AtomSpec,
) -> PyResult<Bound<'py, PyAny>> {
    let Source::Images(paths) = source else {
        return Err(PyValueError::new_err(
            "atoms: crops need image files (a folder, image files or a .txt list)",
        ));
    };
    let extractor = Extractor::new(spec).py_context(|| "descriptor".into())?;
    let blocks = py.detach(|| describe_atoms(&extractor, atoms, paths, &|_| {}));
    let blocks = blocks.py()?;
    let dimension = extractor.dim();
    let arrays = blocks
        .into_iter()
        .map(|block| arrays::to_numpy2(py, block.len(), dimension, block.concat()))
        .collect::<PyResult<Vec<_>>>()?;
    Ok(pyo3::types::PyList::new(py, arrays)?.into_any())
}
