//! Multi-scale CENTRIST, `centrist:L:scalesK`: the CENTRIST spatial pyramid
//! ([`super::centrist`], 31 blocks for `L = 2`) of the image and of its `K − 1` successive
//! area-averaged halvings (each side `⌊side/2⌋`), concatenated finest scale first and scaled
//! to unit ℓ2 norm (every scale weighs the same, `1/√K`). A census code compares a pixel with
//! its eight neighbours, so at full size it sees structure one pixel across; each halving
//! doubles that reach, as multi-resolution LBP does for texture. The image must leave every
//! scale at least `2^L + 2` pixels a side ([`FeatureError::ImageTooSmall`] names the full
//! size needed); a scale without variance is [`FeatureError::ConstantImage`].

use super::centrist::{centrist, centrist_dim};
use super::resize::resize_area;
use super::{FeatureError, GreyImage, Result};

/// Fewest image scales of `centrist:L:scalesK` (one scale is plain `centrist:L`).
pub const MIN_CENTRIST_SCALES: usize = 2;
/// Most image scales of `centrist:L:scalesK`.
pub const MAX_CENTRIST_SCALES: usize = 3;

/// Descriptor length of `centrist:levels:scales{scales}`.
pub const fn centrist_scales_dim(levels: usize, scales: usize) -> usize {
    scales * centrist_dim(levels)
}

/// The image halved by area averaging (each side `⌊side/2⌋`).
fn halved(image: &GreyImage) -> GreyImage {
    let (w, h) = (image.width / 2, image.height / 2);
    let pixels = resize_area(image, w, h);
    GreyImage {
        width: w,
        height: h,
        pixels: pixels.into_iter().map(|v| v as f32).collect(),
    }
}

/// The `centrist:levels:scales{scales}` descriptor of `image` (unit ℓ2 norm).
pub(crate) fn centrist_scales(image: &GreyImage, levels: usize, scales: usize) -> Result<Vec<f64>> {
    let min_side = ((1usize << levels) + 2) << (scales.max(1) - 1);
    if image.width < min_side || image.height < min_side {
        return Err(FeatureError::ImageTooSmall {
            width: image.width,
            height: image.height,
            min_width: min_side,
            min_height: min_side,
        });
    }
    let weight = 1.0 / (scales as f64).sqrt();
    let mut out = Vec::with_capacity(centrist_scales_dim(levels, scales));
    let mut current = image.clone();
    for scale in 0..scales {
        if scale > 0 {
            current = halved(&current);
        }
        out.extend(centrist(&current, levels)?.into_iter().map(|v| v * weight));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(w: usize, h: usize) -> GreyImage {
        GreyImage::from_fn(w, h, |x, y| ((x * 7 + y * 13 + x * y) % 23) as f32 / 23.0)
    }

    #[test]
    fn the_finest_scale_is_plain_centrist_and_the_whole_has_unit_norm() {
        let image = textured(64, 48);
        let d = centrist_scales(&image, 2, 2).unwrap();
        assert_eq!(d.len(), centrist_scales_dim(2, 2));
        let norm: f64 = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "{norm}");
        let plain = centrist(&image, 2).unwrap();
        let first = &d[..plain.len()];
        let cos: f64 = first.iter().zip(&plain).map(|(a, b)| a * b).sum::<f64>() * 2f64.sqrt();
        assert!((cos - 1.0).abs() < 1e-12, "{cos}");
        let coarse = centrist(&halved(&image), 2).unwrap();
        let rest = &d[plain.len()..];
        let cos: f64 = rest.iter().zip(&coarse).map(|(a, b)| a * b).sum::<f64>() * 2f64.sqrt();
        assert!((cos - 1.0).abs() < 1e-12, "{cos}");
    }

    #[test]
    fn an_image_too_small_for_the_coarsest_scale_is_refused() {
        // centrist:2 needs 6 pixels a side at every scale: 12 at full size for two scales.
        assert!(centrist_scales(&textured(12, 12), 2, 2).is_ok());
        let err = centrist_scales(&textured(11, 30), 2, 2).unwrap_err();
        assert!(matches!(
            err,
            FeatureError::ImageTooSmall {
                min_width: 12,
                min_height: 12,
                ..
            }
        ));
    }

    #[test]
    fn the_spec_string_round_trips_and_its_bounds_are_enforced() {
        use crate::features::DescriptorSpec;
        let spec: DescriptorSpec = " Centrist:2:Scales2+gist*0.6 ".parse().unwrap();
        assert_eq!(spec.to_string(), "centrist:2:scales2+gist*0.6");
        assert_eq!(spec.dim(), Some(2 * centrist_dim(2) + 512));
        let three: DescriptorSpec = "centrist:1:scales3".parse().unwrap();
        assert_eq!(three.dim(), Some(centrist_scales_dim(1, 3)));
        for bad in [
            "centrist:2:scales1",
            "centrist:2:scales4",
            "centrist:3:scales2",
            "centrist:2:s2",
        ] {
            match bad.parse::<DescriptorSpec>() {
                Err(FeatureError::InvalidSpec(msg)) => assert!(msg.contains(bad), "{bad}: {msg}"),
                other => panic!("{bad:?} gave {other:?}"),
            }
        }
    }
}
