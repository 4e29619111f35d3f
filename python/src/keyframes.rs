//! `keyframes(descriptors)`: online keyframe discovery over the rows of a matrix, in order;
//! returns the indices of the kept frames. The selector and its defaults are the CLI's
//! (`SelectorSettings`, `choose_selector`).

use crate::arrays;
use crate::settings::{apply_kwargs, choices};
use clap::ValueEnum;
use l1place::tasks::content_stride::{StrideSettings, MOVING_LAG};
use l1place::tasks::keyframer::{choose_selector, Keyframer, SelectorKind, SelectorSettings};
use l1place::tasks::keyframes::{KeyframeError, KeyframeSettings};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

const KEYWORDS: &[&str] = &[
    "selector",
    "content_stride",
    "lam",
    "tau",
    "rule",
    "lambda_rule",
];

/// Keyframe discovery: which frames to keep, as `l1place keyframes` keeps them.
///
/// keyframes(descriptors, *, selector, content_stride, lam, tau, rule, lambda_rule) -> list[int]
///
/// `descriptors` is (frames, dim), one descriptor per row, in playing order; the first frame
/// is kept. `selector` is "content-stride" (the default, as the CLI's: a frame every
/// `content_stride` = 6 frames that moved, and one per run of still frames; no lam, no tau)
/// or "l1" (the paper's: a frame is kept when the share its `rule` compares against the
/// keyframes kept so far exceeds `tau`: "concentration", the default, 1 − max_j
/// |x_j|/||alpha||_1, or "innovation", ||e||_1/||alpha||_1; `lambda_rule` "per-coordinate",
/// the default lam/sqrt(dim), "relative" or "absolute"). Without `selector`, `content_stride`
/// selects the content stride and any of lam, tau, rule, lambda_rule selects l1; a setting of
/// the selector not used is a ValueError. Settings left out take the CLI's defaults. Returns
/// the sorted indices of the kept frames. The GIL is released while selecting.
#[pyfunction]
#[pyo3(signature = (descriptors, **settings))]
pub fn keyframes(
    py: Python<'_>,
    descriptors: &Bound<'_, PyAny>,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<usize>> {
    let mut l1 = KeyframeSettings::default();
    let (mut named, mut lag, mut l1_given) = (None, None, None);
    apply_kwargs(settings, "keyframes", KEYWORDS, |name, value| {
        match name {
            "selector" => {
                let text = value.text(name)?.replace('_', "-");
                named = Some(SelectorKind::from_str(&text, true).map_err(|_| {
                    PyValueError::new_err(format!(
                        "selector: {text:?} is not one of {}",
                        choices::<SelectorKind>().join(", ")
                    ))
                })?);
                return Ok(true);
            }
            "content_stride" => {
                lag = Some(value.usize(name)?);
                return Ok(true);
            }
            "lam" => l1.lambda = value.f64(name)?,
            "tau" => l1.tau = value.f64(name)?,
            "rule" => l1.rule = value.choice(name)?,
            "lambda_rule" => l1.lambda_rule = value.choice(name)?,
            _ => return Ok(false),
        }
        l1_given.get_or_insert_with(|| name.to_string());
        Ok(true)
    })?;
    let to_py = |e: KeyframeError| crate::errors::to_py(&e, None);
    let chosen = match choose_selector(
        named,
        lag.map(|_| "content_stride"),
        l1_given.as_deref(),
        "selector=\"l1\"",
    )
    .map_err(to_py)?
    {
        SelectorKind::ContentStride => {
            SelectorSettings::ContentStride(StrideSettings::moving(lag.unwrap_or(MOVING_LAG)))
        }
        SelectorKind::L1 => SelectorSettings::L1(l1),
    };
    let array = arrays::float64(descriptors, "descriptors", 2)?;
    let view = arrays::matrix(&array, "descriptors")?;
    py.detach(|| {
        let mut keyframer = Keyframer::new(&chosen, view.ncols())?;
        for row in view.rows() {
            keyframer.process(&arrays::slice(row))?;
        }
        Ok(keyframer.keyframes().to_vec())
    })
    .map_err(to_py)
}
