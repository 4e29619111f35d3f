//! The Python module `l1place._l1place` (re-exported as `l1place`): numpy in, numpy out, over
//! the `l1place` library's public API. Arrays are read without a copy when they are already
//! float64 and contiguous, other real dtypes are converted, anything else is a `ValueError`;
//! library errors become `ValueError` or `OSError` carrying the command line's one-line
//! message; the GIL is released while the library solves or describes.

mod arrays;
mod categorize;
mod describe;
mod detector_map;
mod errors;
mod keyframes;
mod loops;
mod places;
mod route;
mod settings;
mod shards;
mod solve;

use pyo3::prelude::*;

/// Sparse l1 data association: lasso solves, descriptors, loop closure, place recognition,
/// place categorization
/// and keyframe discovery.
#[pymodule]
fn _l1place(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "REGION_DESCRIPTOR",
        l1place::tasks::fusion::FUSE_REGION_DESCRIPTOR,
    )?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(describe::describe, m)?)?;
    m.add_function(wrap_pyfunction!(keyframes::keyframes, m)?)?;
    m.add_function(wrap_pyfunction!(places::match_places, m)?)?;
    m.add_function(wrap_pyfunction!(route::synthetic_route, m)?)?;
    m.add_function(wrap_pyfunction!(loops::rust_process_seconds, m)?)?;
    m.add_function(wrap_pyfunction!(shards::solve_sharded, m)?)?;
    m.add_class::<solve::Solution>()?;
    m.add_class::<shards::MapShard>()?;
    m.add_class::<loops::PyLoopDetector>()?;
    m.add_class::<categorize::PyCategorizer>()?;
    Ok(())
}
