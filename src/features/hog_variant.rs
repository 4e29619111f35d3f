//! HOG variants for place recognition, `hog:WxH[:shiftAxB][:patchK]`: the HOG of
//! [`super::hog`] with two optional changes. `shiftAxB` max-pools every cell's bins over the
//! cells within `A` across and `B` down of it (a `(2A+1)×(2B+1)` window clipped at the
//! borders) before the blocks — `shift1x0` tolerates a sideways shift of one cell between
//! two views without blurring the layout up and down; `shiftS` is `shiftSxS`. `patchK`
//! first replaces each pixel of the `W×H` image by its value normalised over the `K×K`
//! window around it (the patch normalisation of `thumb:WxH:patchK`), so that a region of
//! weak contrast (snow, haze) votes its gradients as strongly as a contrasted one. Length
//! `(W/8−1)(H/8−1)·36`, as `hog:WxH`.

use std::fmt;

use super::error::FeatureError;
use super::hog::{blocks, cell_histograms_of, pool, CELL};
use super::resize::resize_area;
use super::thumb::patch_normalise;
use super::{GreyImage, Result};

/// A HOG with cells pooled over a rectangle and/or a patch-normalised image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct HogVariant {
    /// Resized width (multiple of 8).
    pub width: usize,
    /// Resized height (multiple of 8).
    pub height: usize,
    /// Pooling radius across, in cells (`0..=MAX_HOG_SHIFT`).
    pub across: usize,
    /// Pooling radius down, in cells (`0..=MAX_HOG_SHIFT`).
    pub down: usize,
    /// Side `K` of the patch normalisation window, if any.
    pub patch: Option<usize>,
}

impl HogVariant {
    /// Descriptor length.
    pub fn dim(&self) -> usize {
        (self.width / 8 - 1) * (self.height / 8 - 1) * 36
    }

    /// Checks the patch window and that some change is asked (the sides and the pooling
    /// radii are checked with the other HOG specs, in [`super::BaseSpec::validate`]).
    pub fn validate_window(&self) -> Result<()> {
        let bad = |msg: String| Err(FeatureError::InvalidSpec(format!("{self}: {msg}")));
        match self.patch {
            Some(k) if k < 3 || k % 2 == 0 || k > self.width.max(self.height) => bad(format!(
                "patch window {k} must be odd, at least 3 and at most {}",
                self.width.max(self.height)
            )),
            None if self.across == 0 && self.down == 0 => {
                bad("shift0x0 without patch is hog:WxH".into())
            }
            _ => Ok(()),
        }
    }

    /// The descriptor of `image` (unit ℓ2 norm).
    pub(crate) fn describe(&self, image: &GreyImage) -> Result<Vec<f64>> {
        let (w, h) = (self.width, self.height);
        let mut img = resize_area(image, w, h);
        if let Some(k) = self.patch {
            img = patch_normalise(&img, w, h, k)?;
        }
        let hist = cell_histograms_of(&img, w, h)?;
        let pooled = pool(&hist, w / CELL, h / CELL, self.across, self.down);
        blocks(&pooled, w, h)
    }
}

/// What the modifiers after `hog:WxH` ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Modifiers {
    /// `shiftS` (or `shiftSxS`) alone: the square pooling of `hog:WxH:shiftS`.
    Square(usize),
    /// Anything else: a [`HogVariant`] (not yet validated).
    Variant(HogVariant),
}

/// Parses the modifiers after `hog:WxH` (`shiftS` or `shiftAxB`, then `patchK`, each at most
/// once, in that order); `whole` is the user's text, for errors.
pub(super) fn parse(width: usize, height: usize, mods: &[&str], whole: &str) -> Result<Modifiers> {
    let err = || {
        FeatureError::InvalidSpec(format!(
            "{whole:?}: after hog:WxH expected shiftS or shiftAxB, then patchK, found {:?}",
            mods.join(":")
        ))
    };
    let number = |t: &str| {
        (!t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()))
            .then(|| t.parse::<usize>().ok())
            .flatten()
            .ok_or_else(err)
    };
    let mut rest = mods;
    let mut shift = None;
    if let Some(first) = rest.first().and_then(|m| m.strip_prefix("shift")) {
        shift = Some(match first.split_once('x') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => (number(first)?, number(first)?),
        });
        rest = &rest[1..];
    }
    let mut patch = None;
    if let Some(k) = rest.first().and_then(|m| m.strip_prefix("patch")) {
        patch = Some(number(k)?);
        rest = &rest[1..];
    }
    if !rest.is_empty() {
        return Err(err());
    }
    let (across, down) = shift.unwrap_or((0, 0));
    if shift.is_some() && across == down && patch.is_none() {
        return Ok(Modifiers::Square(across));
    }
    Ok(Modifiers::Variant(HogVariant {
        width,
        height,
        across,
        down,
        patch,
    }))
}

impl fmt::Display for HogVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "hog:{}x{}", self.width, self.height)?;
        if self.across > 0 || self.down > 0 {
            write!(f, ":shift{}x{}", self.across, self.down)?;
        }
        if let Some(k) = self.patch {
            write!(f, ":patch{k}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{BaseSpec, DescriptorSpec};

    fn cosine(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    fn variant(s: &str) -> HogVariant {
        match s.parse::<DescriptorSpec>().unwrap() {
            DescriptorSpec::Base(BaseSpec::HogVariant(v)) => v,
            other => panic!("{s} parsed as {other}"),
        }
    }

    #[test]
    fn parses_and_prints_back_and_keeps_the_simplest_form() {
        let v = variant("HOG:64x48:shift1x0");
        assert_eq!((v.across, v.down, v.patch), (1, 0, None));
        assert_eq!(v.to_string(), "hog:64x48:shift1x0");
        assert_eq!(variant("hog:64x48:patch5").to_string(), "hog:64x48:patch5");
        let both = variant("hog:64x48:shift2:patch3");
        assert_eq!((both.across, both.down, both.patch), (2, 2, Some(3)));
        assert_eq!(variant(&both.to_string()), both);
        let square = DescriptorSpec::Base(BaseSpec::HogShift {
            width: 64,
            height: 48,
            shift: 1,
        });
        for s in ["hog:64x48:shift1", "hog:64x48:shift1x1"] {
            assert_eq!(s.parse::<DescriptorSpec>().unwrap(), square, "{s}");
        }
        for bad in [
            "hog:64x48:shift0x0",
            "hog:64x48:shift4x0",
            "hog:64x48:shift1x",
            "hog:64x48:patch4",
            "hog:64x48:patch1",
            "hog:64x48:patch5:shift1x0",
            "hog:64x48:shift1x0:patch5:patch5",
            "hog:64x48:bogus",
        ] {
            assert!(bad.parse::<DescriptorSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn pooling_across_tolerates_a_sideways_shift_but_not_one_down() {
        let bars = |dx: usize, dy: usize| {
            GreyImage::from_fn(64, 48, move |x, y| {
                let (x, y) = ((x + 64 - dx) % 64, (y + 48 - dy) % 48);
                (((x / 5) % 2) as f32) * 0.6 + (((x * 3 + y * 7) / 11 % 3) as f32) * 0.2
            })
        };
        let across = variant("hog:64x48:shift1x0");
        let plain = |a: &GreyImage, b: &GreyImage| {
            cosine(
                &super::super::hog::hog(a, 64, 48).unwrap(),
                &super::super::hog::hog(b, 64, 48).unwrap(),
            )
        };
        let pooled = |a: &GreyImage, b: &GreyImage| {
            cosine(&across.describe(a).unwrap(), &across.describe(b).unwrap())
        };
        let (a, sideways) = (bars(0, 0), bars(8, 0));
        assert_eq!(across.describe(&a).unwrap().len(), 1260);
        assert!(pooled(&a, &sideways) > plain(&a, &sideways));
        let down = bars(0, 8);
        assert!(
            pooled(&a, &down) - plain(&a, &down) < pooled(&a, &sideways) - plain(&a, &sideways)
        );
    }

    #[test]
    fn patch_normalisation_is_gain_invariant_and_changes_the_gradients() {
        let scene = |gain: f32| {
            GreyImage::from_fn(64, 48, move |x, y| {
                let v = ((((x / 4) + (y / 6)) % 2) as f32) * 0.5 + 0.2;
                gain * if x < 32 {
                    v * 0.1
                } else {
                    v + (x as f32) * 0.002
                }
            })
        };
        let spec = variant("hog:64x48:patch5");
        let a = spec.describe(&scene(1.0)).unwrap();
        let b = spec.describe(&scene(0.5)).unwrap();
        assert!(cosine(&a, &b) > 1.0 - 1e-9);
        let plain = super::super::hog::hog(&scene(1.0), 64, 48).unwrap();
        assert!(cosine(&a, &plain) < 1.0 - 1e-6);
    }
}
