//! Descriptor specifications and their string syntax (used by the CLI `--descriptor` flag and
//! written into summaries):
//!
//! | string | descriptor | length |
//! |---|---|---|
//! | `thumb:WxH` | area-averaged `W×H` thumbnail, zero mean, unit ℓ2 norm | `W·H` |
//! | `thumb:WxH:patchK` | the same thumbnail, each pixel normalised over its `K×K` neighbourhood | `W·H` |
//! | `hog:WxH` | HOG of the image resized to `W×H`: 8×8 cells, 9 bins, 2×2-cell blocks | `(W/8−1)(H/8−1)·36` |
//! | `hog:WxH:shiftS` | the same HOG, each cell's bins first max-pooled over the cells within `S` (1–3) of it: tolerant to shifts of up to `S` cells between views | `(W/8−1)(H/8−1)·36` |
//! | `gist` | Oliva–Torralba GIST: 4 scales × 8 orientations × 4×4 blocks | `512` |
//! | `centrist[:L]` | census-transform histograms over an `L+1`-level pyramid with overlapping blocks (default `L = 2`) | `31·254 = 7874` for `L = 2` |
//! | `phog[:L]` | gradient-orientation histograms (12 bins) over an `L+1`-level pyramid (default `L = 3`) | `85·12 = 1020` for `L = 3` |
//! | `file` | descriptors read from a feature matrix, not computed here | — |
//! | `PART+PART…`, `PART = BASE[^P][*W]` | concatenation, each part power-normalised, unit-norm, weighted (see [`ConcatSpec`]), e.g. `centrist+gist*0.6` | sum of the parts |
//!
//! Constraints: thumbnail sides `1..=1024` with `W·H ≥ 2`; `K` odd, `3 ≤ K ≤ max(W, H)`;
//! HOG sides multiples of 8 in `16..=1024`; CENTRIST levels `0..=2`, PHOG levels `0..=4`. Parsing ignores ASCII case and surrounding blanks.

use std::fmt;
use std::str::FromStr;

use super::centrist::centrist_dim;
use super::concat::ConcatSpec;
use super::phog::phog_dim;
use super::FeatureError;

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

/// Which descriptor to compute from an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DescriptorSpec {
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
    /// Oliva–Torralba GIST (512 values).
    Gist,
    /// CENTRIST: census-transform histograms over a spatial pyramid with overlapping blocks.
    Centrist {
        /// Finest pyramid level `L` (levels `0..=L`).
        levels: usize,
    },
    /// PHOG: gradient-orientation histograms over a spatial pyramid.
    Phog {
        /// Finest pyramid level `L` (levels `0..=L`).
        levels: usize,
    },
    /// Descriptors come from a feature matrix; nothing is computed from images.
    File,
    /// Several descriptors of the image concatenated, each block normalised and weighted.
    Concat(ConcatSpec),
}

impl Default for DescriptorSpec {
    fn default() -> Self {
        DescriptorSpec::Hog {
            width: 64,
            height: 48,
        }
    }
}

impl DescriptorSpec {
    /// Descriptor length, `None` for [`DescriptorSpec::File`].
    pub fn dim(&self) -> Option<usize> {
        match *self {
            DescriptorSpec::Thumb { width, height, .. } => Some(width * height),
            DescriptorSpec::Hog { width, height }
            | DescriptorSpec::HogShift { width, height, .. } => {
                Some((width / 8 - 1) * (height / 8 - 1) * 36)
            }
            DescriptorSpec::Gist => Some(GIST_DIM),
            DescriptorSpec::Centrist { levels } => Some(centrist_dim(levels)),
            DescriptorSpec::Phog { levels } => Some(phog_dim(levels)),
            DescriptorSpec::File => None,
            DescriptorSpec::Concat(c) => Some(c.dim()),
        }
    }

    /// Checks the constraints listed in the module docs.
    pub fn validate(&self) -> Result<(), FeatureError> {
        let bad = |msg: String| Err(FeatureError::InvalidSpec(format!("{self}: {msg}")));
        match *self {
            DescriptorSpec::Thumb {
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
                if let Some(k) = patch_norm {
                    if k < 3 || k % 2 == 0 || k > width.max(height) {
                        return bad(format!(
                            "patch window {k} must be odd, at least 3 and at most {}",
                            width.max(height)
                        ));
                    }
                }
                Ok(())
            }
            DescriptorSpec::Hog { width, height } => {
                let ok = |s: usize| (16..=MAX_SIDE).contains(&s) && s % 8 == 0;
                if !ok(width) || !ok(height) {
                    return bad(format!(
                        "HOG sides must be multiples of 8 in 16..={MAX_SIDE}"
                    ));
                }
                Ok(())
            }
            DescriptorSpec::HogShift {
                width,
                height,
                shift,
            } => {
                DescriptorSpec::Hog { width, height }.validate()?;
                if !(1..=MAX_HOG_SHIFT).contains(&shift) {
                    return bad(format!("the shift must be in 1..={MAX_HOG_SHIFT} cells"));
                }
                Ok(())
            }
            DescriptorSpec::Centrist { levels } if levels > MAX_CENTRIST_LEVEL => bad(format!(
                "CENTRIST levels must be in 0..={MAX_CENTRIST_LEVEL}"
            )),
            DescriptorSpec::Phog { levels } if levels > MAX_PHOG_LEVEL => {
                bad(format!("PHOG levels must be in 0..={MAX_PHOG_LEVEL}"))
            }
            DescriptorSpec::Concat(c) => c.validate(),
            DescriptorSpec::Gist
            | DescriptorSpec::File
            | DescriptorSpec::Centrist { .. }
            | DescriptorSpec::Phog { .. } => Ok(()),
        }
    }
}

impl fmt::Display for DescriptorSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DescriptorSpec::Thumb {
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
            DescriptorSpec::Hog { width, height } => write!(f, "hog:{width}x{height}"),
            DescriptorSpec::HogShift {
                width,
                height,
                shift,
            } => write!(f, "hog:{width}x{height}:shift{shift}"),
            DescriptorSpec::Gist => f.write_str("gist"),
            DescriptorSpec::Centrist { levels } => write!(f, "centrist:{levels}"),
            DescriptorSpec::Phog { levels } => write!(f, "phog:{levels}"),
            DescriptorSpec::File => f.write_str("file"),
            DescriptorSpec::Concat(c) => c.fmt(f),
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

impl FromStr for DescriptorSpec {
    type Err = FeatureError;

    fn from_str(input: &str) -> Result<Self, FeatureError> {
        let s = input.trim().to_ascii_lowercase();
        if s.contains(['+', '^', '*']) {
            return Ok(DescriptorSpec::Concat(ConcatSpec::parse(&s, input)?));
        }
        let mut parts = s.split(':');
        let kind = parts.next().unwrap_or_default();
        let rest: Vec<&str> = parts.collect();
        let spec = match (kind, rest.as_slice()) {
            ("gist", []) => DescriptorSpec::Gist,
            ("file", []) => DescriptorSpec::File,
            ("centrist", []) => DescriptorSpec::Centrist {
                levels: DEFAULT_CENTRIST_LEVEL,
            },
            ("centrist", [l]) => DescriptorSpec::Centrist {
                levels: parse_level(l, input)?,
            },
            ("phog", []) => DescriptorSpec::Phog {
                levels: DEFAULT_PHOG_LEVEL,
            },
            ("phog", [l]) => DescriptorSpec::Phog {
                levels: parse_level(l, input)?,
            },
            ("hog", [size]) => {
                let (width, height) = parse_size(size, input)?;
                DescriptorSpec::Hog { width, height }
            }
            ("hog", [size, pool]) => {
                let (width, height) = parse_size(size, input)?;
                let shift = (pool.strip_prefix("shift"))
                    .filter(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
                    .and_then(|k| k.parse::<usize>().ok())
                    .ok_or_else(|| {
                        FeatureError::InvalidSpec(format!(
                            "{input:?}: expected shiftS such as shift1, found {pool:?}"
                        ))
                    })?;
                DescriptorSpec::HogShift {
                    width,
                    height,
                    shift,
                }
            }
            ("thumb", [size]) | ("thumb", [size, _]) => {
                let (width, height) = parse_size(size, input)?;
                let patch_norm = match rest.get(1) {
                    None => None,
                    Some(p) => {
                        let k = p
                            .strip_prefix("patch")
                            .filter(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
                            .and_then(|k| k.parse::<usize>().ok())
                            .ok_or_else(|| {
                                FeatureError::InvalidSpec(format!(
                                    "{input:?}: expected patchK such as patch3, found {p:?}"
                                ))
                            })?;
                        Some(k)
                    }
                };
                DescriptorSpec::Thumb {
                    width,
                    height,
                    patch_norm,
                }
            }
            _ => {
                return Err(FeatureError::InvalidSpec(format!(
                    "{input:?}: expected thumb:WxH, thumb:WxH:patchK, hog:WxH, hog:WxH:shiftS, gist, centrist[:L], phog[:L], file or PART+PART (PART = BASE[^P][*W])"
                )))
            }
        };
        spec.validate()?;
        Ok(spec)
    }
}

impl serde::Serialize for DescriptorSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for DescriptorSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}
