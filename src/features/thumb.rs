//! Thumbnail descriptor. The image is area-averaged to `W×H` (see [`super::resize`]), then
//! `d = (t − mean(t)) / ‖t − mean(t)‖₂`, which is invariant to a global gain and offset of the
//! intensities. With patch normalisation (`thumb:WxH:patchK`) each thumbnail pixel is first
//! replaced by `p_i = (t_i − μ_i) / (σ_i + 0.01·σ)`, where `μ_i`, `σ_i` are the mean and
//! standard deviation over the `K×K` window centred on `i` (clamped at the borders: only
//! pixels inside the thumbnail count) and `σ` is the standard deviation of the whole
//! thumbnail; `p` is then zero-meaned and scaled to unit norm. This survives local
//! illumination changes (seasons, shadows) and stays exactly gain invariant.
//! A thumbnail with RMS deviation below `1e-9` is reported as [`FeatureError::ConstantImage`].

use super::resize::resize_area;
use super::{FeatureError, GreyImage, Result};

/// Below this RMS deviation a thumbnail counts as constant.
const CONSTANT_RMS: f64 = 1e-9;

/// Subtracts the mean and scales to unit ℓ2 norm; `ConstantImage` if (near) constant.
pub(crate) fn center_unit(mut v: Vec<f64>) -> Result<Vec<f64>> {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    v.iter_mut().for_each(|x| *x -= mean);
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !norm.is_finite() || norm / n.sqrt() <= CONSTANT_RMS {
        return Err(FeatureError::ConstantImage);
    }
    v.iter_mut().for_each(|x| *x /= norm);
    Ok(v)
}

/// Local `k×k` normalisation of a `w×h` thumbnail, as in the module docs.
pub(crate) fn patch_normalise(t: &[f64], w: usize, h: usize, k: usize) -> Result<Vec<f64>> {
    let n = t.len() as f64;
    let mean = t.iter().sum::<f64>() / n;
    let sigma = (t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    if sigma <= CONSTANT_RMS {
        return Err(FeatureError::ConstantImage);
    }
    let r = k / 2;
    let mut out = vec![0.0; t.len()];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let count = ((y1 - y0) * (x1 - x0)) as f64;
            let mut sum = 0.0;
            for yy in y0..y1 {
                sum += t[yy * w + x0..yy * w + x1].iter().sum::<f64>();
            }
            let mu = sum / count;
            let mut var = 0.0;
            for yy in y0..y1 {
                var += t[yy * w + x0..yy * w + x1]
                    .iter()
                    .map(|v| (v - mu).powi(2))
                    .sum::<f64>();
            }
            let sd = (var / count).sqrt();
            out[y * w + x] = (t[y * w + x] - mu) / (sd + 0.01 * sigma);
        }
    }
    Ok(out)
}

/// The `thumb:WxH[:patchK]` descriptor of `image`.
pub(crate) fn thumbnail(
    image: &GreyImage,
    width: usize,
    height: usize,
    patch_norm: Option<usize>,
) -> Result<Vec<f64>> {
    let t = resize_area(image, width, height);
    match patch_norm {
        None => center_unit(t),
        Some(k) => center_unit(patch_normalise(&t, width, height, k)?),
    }
}
