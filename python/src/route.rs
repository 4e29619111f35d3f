//! `synthetic_route(...)`: the built-in synthetic world's route as 2-D poses with noisy
//! odometry, aligned frame for frame with `describe("synthetic")`, for pose-graph examples.

use crate::arrays;
use l1place::datasets::synthetic::route::{dead_reckoning, route, OdometryNoise};
use l1place::datasets::{generate, SyntheticConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The route of `describe("synthetic")`'s frames: a dict of float64 arrays `poses` (frames, 3)
/// the true `(x, y, theta)` of each frame (metres, radians, theta the direction of travel),
/// `odometry` (frames - 1, 3) the measured motion `(dx, dy, dtheta)` from frame i to i + 1 in
/// frame i's coordinates, with Gaussian noise of `translation` x the step's length on each
/// axis and `rotation` radians on the heading (seeded), and `dead_reckoning` (frames, 3) the
/// trajectory composing the odometry from the first true pose gives.
#[pyfunction]
#[pyo3(signature = (translation=0.05, rotation=0.02, seed=7))]
pub fn synthetic_route<'py>(
    py: Python<'py>,
    translation: f64,
    rotation: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    if !(translation.is_finite() && translation >= 0.0 && rotation.is_finite() && rotation >= 0.0) {
        return Err(PyValueError::new_err(
            "translation and rotation: finite and non-negative",
        ));
    }
    let noise = OdometryNoise {
        translation,
        rotation,
        seed,
    };
    let (route, guess) = py.detach(|| {
        let route = route(&generate(&SyntheticConfig::default()), noise);
        let guess = dead_reckoning(&route);
        (route, guess)
    });
    let out = PyDict::new(py);
    for (name, rows) in [
        ("poses", &route.poses),
        ("odometry", &route.odometry),
        ("dead_reckoning", &guess),
    ] {
        out.set_item(name, arrays::to_numpy2(py, rows.len(), 3, rows.concat())?)?;
    }
    Ok(out)
}
