//! `keyframes(descriptors)`: online keyframe discovery over the rows of a matrix, in order;
//! returns the indices of the kept frames.

use crate::arrays;
use crate::settings::apply_kwargs;
use l1place::tasks::content_stride::{select_by_content, StrideSettings};
use l1place::tasks::keyframes::{KeyframeError, KeyframeSelector, KeyframeSettings};
use pyo3::prelude::*;
use pyo3::types::PyDict;

const KEYWORDS: &[&str] = &["lam", "tau", "rule", "lambda_rule", "content_stride"];

/// Keyframe discovery (Latif et al., RSS 2014): keep a frame when the keyframes so far cannot
/// explain it.
///
/// keyframes(descriptors, *, lam, tau, rule, lambda_rule, content_stride) -> list[int]
///
/// Settings left out take the library's defaults (those of the CLI's `keyframes`).
/// `descriptors` is (frames, dim), one descriptor per row, in playing order. The first frame
/// is kept; a later frame is kept when the share its `rule` compares against the keyframes
/// kept so far exceeds `tau`: "concentration" (the default; 1 − max_j |x_j|/||alpha||_1, the
/// share the best keyframe does not carry) or "innovation" (the paper's ||e||_1/||alpha||_1).
/// `lambda_rule` is "per-coordinate" (the default: lam/sqrt(dim), so one `lam` holds for any
/// descriptor length), "relative" (lam times ||[K I]^T b||_inf) or "absolute".
/// `content_stride=L` is the CLI's `--content-stride L` instead: a frame every L frames that
/// moved, one per still run, with no lam and no tau (giving them too is a ValueError).
/// Returns the sorted indices of the kept frames. The GIL is released while solving.
#[pyfunction]
#[pyo3(signature = (descriptors, **settings))]
pub fn keyframes(
    py: Python<'_>,
    descriptors: &Bound<'_, PyAny>,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<usize>> {
    let mut chosen = KeyframeSettings::default();
    let (mut lag, mut selector_keywords) = (None, Vec::new());
    apply_kwargs(settings, "keyframes", KEYWORDS, |name, value| {
        match name {
            "lam" => chosen.lambda = value.f64(name)?,
            "tau" => chosen.tau = value.f64(name)?,
            "rule" => chosen.rule = value.choice(name)?,
            "lambda_rule" => chosen.lambda_rule = value.choice(name)?,
            "content_stride" => {
                lag = Some(value.usize(name)?);
                return Ok(true);
            }
            _ => return Ok(false),
        }
        selector_keywords.push(name.to_string());
        Ok(true)
    })?;
    if let (Some(_), Some(first)) = (lag, selector_keywords.first()) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "keyframes: content_stride takes no lam, tau, rule or lambda_rule (got {first})"
        )));
    }
    let array = arrays::float64(descriptors, "descriptors", 2)?;
    let view = arrays::matrix(&array, "descriptors")?;
    py.detach(|| match lag {
        Some(lag) => {
            let records =
                select_by_content(StrideSettings::moving(lag), &arrays::owned_rows(view))?;
            Ok(records.iter().filter(|r| r.kept).map(|r| r.frame).collect())
        }
        None => {
            let mut selector = KeyframeSelector::new(chosen, view.ncols())?;
            for row in view.rows() {
                selector.process(&arrays::slice(row))?;
            }
            Ok(selector.keyframes().to_vec())
        }
    })
    .map_err(|e: KeyframeError| crate::errors::to_py(&e, None))
}
