//! The single computed descriptors — thumbnail, HOG (optionally shift-pooled or patch-normalised, [`HogVariant`]), GIST, CENTRIST
//! (optionally at several image scales), PHOG — as one [`BaseSpec`] with its length, its constraints and its string form. A
//! [`super::DescriptorSpec`] is one of these, a concatenation of them or `file`; a
//! concatenation's parts are these (see the table in [`super::DescriptorSpec`]'s module).

use std::fmt;

use super::centrist::centrist_dim;
use super::centrist_scales::{centrist_scales_dim, MAX_CENTRIST_SCALES, MIN_CENTRIST_SCALES};
use super::error::FeatureError;
use super::hog_variant::{self, HogVariant, Modifiers};
use super::phog::phog_dim;

/// Largest accepted thumbnail or HOG side, in pixels.
pub const MAX_SIDE: usize = 1024;
/// Finest accepted CENTRIST level (`centrist:2` already has 7874 values).
pub const MAX_CENTRIST_LEVEL: usize = 2;
/// CENTRIST level of the bare spec `centrist` (Wu & Rehg's spatial PACT).
pub const DEFAULT_CENTRIST_LEVEL: usize = 2;
/// Finest accepted PHOG level.
pub const MAX_PHOG_LEVEL: usize = 4;
/// PHOG level of the bare spec `phog` (Bosch et al.).
pub const DEFAULT_PHOG_LEVEL: usize = 3;
/// Largest pooling radius of `hog:WxH:shiftS`, in cells.
pub const MAX_HOG_SHIFT: usize = 3;
/// GIST descriptor length: 4 scales × 8 orientations × 4×4 blocks.
pub const GIST_DIM: usize = 512;

/// One descriptor computed from an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseSpec {
    /// Area-averaged thumbnail, optionally patch-normalised over a `k×k` window.
    Thumb {
        /// Thumbnail width.
        width: usize,
        /// Thumbnail height.
        height: usize,
        /// Side `k` of the local normalisation window, if any.
        patch_norm: Option<usize>,
    },
    /// Histogram of oriented gradients of the image resized to `width × height`.
    Hog {
        /// Resized width (multiple of 8).
        width: usize,
        /// Resized height (multiple of 8).
        height: usize,
    },
    /// HOG whose cell histograms are max-pooled over the cells within `shift` of each.
    HogShift {
        /// Resized width (multiple of 8).
        width: usize,
        /// Resized height (multiple of 8).
        height: usize,
        /// Pooling radius in cells, `1..=MAX_HOG_SHIFT`.
        shift: usize,
    },
    /// HOG with cells pooled over a rectangle and/or a patch-normalised image
    /// (`hog:WxH:shiftAxB`, `hog:WxH[:shiftS|:shiftAxB]:patchK`).
    HogVariant(HogVariant),
    /// Oliva–Torralba GIST (512 values).
    Gist,
    /// CENTRIST: census-transform histograms over a spatial pyramid with overlapping blocks.
    Centrist {
        /// Finest pyramid level `L` (levels `0..=L`).
        levels: usize,
    },
    /// CENTRIST of the image and of its successive halvings, concatenated.
    CentristScales {
        /// Finest pyramid level `L` (levels `0..=L`).
        levels: usize,
        /// Image scales, `MIN_CENTRIST_SCALES..=MAX_CENTRIST_SCALES`.
        scales: usize,
    },
    /// PHOG: gradient-orientation histograms over a spatial pyramid.
    Phog {
        /// Finest pyramid level `L` (levels `0..=L`).
        levels: usize,
    },
}

impl BaseSpec {
    /// Descriptor length.
    pub fn dim(&self) -> usize {
        match *self {
            BaseSpec::Thumb { width, height, .. } => width * height,
            BaseSpec::Hog { width, height } | BaseSpec::HogShift { width, height, .. } => {
                (width / 8 - 1) * (height / 8 - 1) * 36
            }
            BaseSpec::HogVariant(v) => v.dim(),
            BaseSpec::Gist => GIST_DIM,
            BaseSpec::Centrist { levels } => centrist_dim(levels),
            BaseSpec::CentristScales { levels, scales } => centrist_scales_dim(levels, scales),
            BaseSpec::Phog { levels } => phog_dim(levels),
        }
    }

    /// Checks the constraints listed in the descriptor table.
    pub fn validate(&self) -> Result<(), FeatureError> {
        let bad = |msg: String| Err(FeatureError::InvalidSpec(format!("{self}: {msg}")));
        match *self {
            BaseSpec::Thumb {
                width,
                height,
                patch_norm,
            } => {
                if !(1..=MAX_SIDE).contains(&width) || !(1..=MAX_SIDE).contains(&height) {
                    return bad(format!("thumbnail sides must be in 1..={MAX_SIDE}"));
                }
                if width * height < 2 {
                    return bad("a thumbnail needs at least 2 pixels".into());
                }
                match patch_norm {
                    Some(k) if k < 3 || k % 2 == 0 || k > width.max(height) => bad(format!(
                        "patch window {k} must be odd, at least 3 and at most {}",
                        width.max(height)
                    )),
                    _ => Ok(()),
                }
            }
            BaseSpec::Hog { width, height } => {
                let ok = |s: usize| (16..=MAX_SIDE).contains(&s) && s % 8 == 0;
                if !ok(width) || !ok(height) {
                    return bad(format!(
                        "HOG sides must be multiples of 8 in 16..={MAX_SIDE}"
                    ));
                }
                Ok(())
            }
            BaseSpec::HogShift {
                width,
                height,
                shift,
            } => {
                BaseSpec::Hog { width, height }.validate()?;
                if !(1..=MAX_HOG_SHIFT).contains(&shift) {
                    return bad(format!("the shift must be in 1..={MAX_HOG_SHIFT} cells"));
                }
                Ok(())
            }
            BaseSpec::HogVariant(v) => {
                BaseSpec::Hog {
                    width: v.width,
                    height: v.height,
                }
                .validate()?;
                if v.across > MAX_HOG_SHIFT || v.down > MAX_HOG_SHIFT {
                    return bad(format!("the shifts must be in 0..={MAX_HOG_SHIFT} cells"));
                }
                v.validate_window()
            }
            BaseSpec::Centrist { levels } if levels > MAX_CENTRIST_LEVEL => bad(format!(
                "CENTRIST levels must be in 0..={MAX_CENTRIST_LEVEL}"
            )),
            BaseSpec::CentristScales { levels, scales } => {
                if levels > MAX_CENTRIST_LEVEL {
                    return bad(format!(
                        "CENTRIST levels must be in 0..={MAX_CENTRIST_LEVEL}"
                    ));
                }
                if !(MIN_CENTRIST_SCALES..=MAX_CENTRIST_SCALES).contains(&scales) {
                    return bad(format!(
                        "CENTRIST scales must be in {MIN_CENTRIST_SCALES}..={MAX_CENTRIST_SCALES}"
                    ));
                }
                Ok(())
            }
            BaseSpec::Phog { levels } if levels > MAX_PHOG_LEVEL => {
                bad(format!("PHOG levels must be in 0..={MAX_PHOG_LEVEL}"))
            }
            BaseSpec::Gist | BaseSpec::Centrist { .. } | BaseSpec::Phog { .. } => Ok(()),
        }
    }

    /// Parses one trimmed, lower-cased single spec (`whole` is the user's text, for errors)
    /// and validates it.
    pub(super) fn parse(s: &str, whole: &str) -> Result<Self, FeatureError> {
        let mut parts = s.split(':');
        let kind = parts.next().unwrap_or_default();
        let rest: Vec<&str> = parts.collect();
        let spec = match (kind, rest.as_slice()) {
            ("gist", []) => BaseSpec::Gist,
            ("centrist", []) => BaseSpec::Centrist {
                levels: DEFAULT_CENTRIST_LEVEL,
            },
            ("centrist", [l]) => BaseSpec::Centrist {
                levels: parse_level(l, whole)?,
            },
            ("centrist", [l, k]) => BaseSpec::CentristScales {
                levels: parse_level(l, whole)?,
                scales: parse_suffixed(k, "scales", whole)?,
            },
            ("phog", []) => BaseSpec::Phog {
                levels: DEFAULT_PHOG_LEVEL,
            },
            ("phog", [l]) => BaseSpec::Phog {
                levels: parse_level(l, whole)?,
            },
            ("hog", [size]) => {
                let (width, height) = parse_size(size, whole)?;
                BaseSpec::Hog { width, height }
            }
            ("hog", [size, mods @ ..]) => {
                let (width, height) = parse_size(size, whole)?;
                match hog_variant::parse(width, height, mods, whole)? {
                    Modifiers::Square(shift) => BaseSpec::HogShift {
                        width,
                        height,
                        shift,
                    },
                    Modifiers::Variant(v) => BaseSpec::HogVariant(v),
                }
            }
            ("thumb", [size]) | ("thumb", [size, _]) => {
                let (width, height) = parse_size(size, whole)?;
                let patch_norm = match rest.get(1) {
                    None => None,
                    Some(p) => Some(parse_suffixed(p, "patch", whole)?),
                };
                BaseSpec::Thumb {
                    width,
                    height,
                    patch_norm,
                }
            }
            _ => {
                return Err(FeatureError::InvalidSpec(format!(
                    "{whole:?}: expected thumb:WxH, thumb:WxH:patchK, hog:WxH, hog:WxH:shiftS, hog:WxH:shiftAxB, hog:WxH[:shift…]:patchK, gist, centrist[:L], centrist:L:scalesK, phog[:L], file or PART+PART (PART = BASE[^P][*W])"
                )))
            }
        };
        spec.validate()?;
        Ok(spec)
    }
}

impl fmt::Display for BaseSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BaseSpec::Thumb {
                width,
                height,
                patch_norm,
            } => {
                write!(f, "thumb:{width}x{height}")?;
                if let Some(k) = patch_norm {
                    write!(f, ":patch{k}")?;
                }
                Ok(())
            }
            BaseSpec::Hog { width, height } => write!(f, "hog:{width}x{height}"),
            BaseSpec::HogShift {
                width,
                height,
                shift,
            } => write!(f, "hog:{width}x{height}:shift{shift}"),
            BaseSpec::HogVariant(v) => v.fmt(f),
            BaseSpec::Gist => f.write_str("gist"),
            BaseSpec::Centrist { levels } => write!(f, "centrist:{levels}"),
            BaseSpec::CentristScales { levels, scales } => {
                write!(f, "centrist:{levels}:scales{scales}")
            }
            BaseSpec::Phog { levels } => write!(f, "phog:{levels}"),
        }
    }
}

fn parse_level(s: &str, whole: &str) -> Result<usize, FeatureError> {
    s.parse::<usize>()
        .ok()
        .filter(|_| s.bytes().all(|b| b.is_ascii_digit()))
        .ok_or_else(|| {
            FeatureError::InvalidSpec(format!(
                "{whole:?}: expected a pyramid level such as 2, found {s:?}"
            ))
        })
}

/// `PREFIXk` such as `shift1` or `patch3`: the count k.
fn parse_suffixed(s: &str, prefix: &str, whole: &str) -> Result<usize, FeatureError> {
    s.strip_prefix(prefix)
        .filter(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
        .and_then(|k| k.parse::<usize>().ok())
        .ok_or_else(|| {
            FeatureError::InvalidSpec(format!(
                "{whole:?}: expected {prefix}K such as {prefix}3, found {s:?}"
            ))
        })
}

fn parse_size(s: &str, whole: &str) -> Result<(usize, usize), FeatureError> {
    let err = || {
        FeatureError::InvalidSpec(format!(
            "{whole:?}: expected a size WxH such as 8x6, found {s:?}"
        ))
    };
    let (w, h) = s.split_once('x').ok_or_else(err)?;
    let num = |t: &str| {
        if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
            return Err(err());
        }
        t.parse::<usize>().map_err(|_| err())
    };
    Ok((num(w)?, num(h)?))
}
