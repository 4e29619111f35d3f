//! Descriptor specifications and their string syntax (used by the CLI `--descriptor` flag and
//! written into summaries): a single descriptor ([`BaseSpec`]), a concatenation
//! ([`ConcatSpec`], built from single ones) or `file`:
//!
//! | string | descriptor | length |
//! |---|---|---|
//! | `thumb:WxH` | area-averaged `W×H` thumbnail, zero mean, unit ℓ2 norm | `W·H` |
//! | `thumb:WxH:patchK` | the same thumbnail, each pixel normalised over its `K×K` neighbourhood | `W·H` |
//! | `hog:WxH` | HOG of the image resized to `W×H`: 8×8 cells, 9 bins, 2×2-cell blocks | `(W/8−1)(H/8−1)·36` |
//! | `hog:WxH:shiftS` | the same HOG, each cell's bins first max-pooled over the cells within `S` (1–3) of it: tolerant to shifts of up to `S` cells between views | `(W/8−1)(H/8−1)·36` |
//! | `hog:WxH:shiftAxB`, `hog:WxH[:shiftS\|:shiftAxB]:patchK` | the same HOG, cells max-pooled over `A` cells across and `B` down (`A`, `B` in 0–3), and/or the resized image first patch-normalised over `K×K` pixels ([`super::HogVariant`]) | `(W/8−1)(H/8−1)·36` |
//! | `gist` | Oliva–Torralba GIST: 4 scales × 8 orientations × 4×4 blocks | `512` |
//! | `centrist[:L]` | census-transform histograms over an `L+1`-level pyramid with overlapping blocks (default `L = 2`) | `31·254 = 7874` for `L = 2` |
//! | `centrist:L:scalesK` | `centrist:L` of the image and of its `K − 1` successive halvings (`K` = 2 or 3), each scale weighted `1/√K` | `K·31·254` for `L = 2` |
//! | `phog[:L]` | gradient-orientation histograms (12 bins) over an `L+1`-level pyramid (default `L = 3`) | `85·12 = 1020` for `L = 3` |
//! | `file` | descriptors read from a feature matrix, not computed here | — |
//! | `PART+PART…`, `PART = BASE[^P][*W]` | concatenation, each part power-normalised, unit-norm, weighted (see [`ConcatSpec`]), e.g. `centrist+gist*0.6` | sum of the parts |
//!
//! Constraints: thumbnail sides `1..=1024` with `W·H ≥ 2`; `K` odd, `3 ≤ K ≤ max(W, H)`;
//! HOG sides multiples of 8 in `16..=1024`, HOG shifts in `0..=3` (`shift0x0` only with `patchK`), HOG patch windows as the thumbnail's; CENTRIST levels `0..=2`, PHOG levels `0..=4`. Parsing ignores ASCII case and surrounding blanks.

use std::fmt;
use std::str::FromStr;

use super::base::BaseSpec;
use super::concat::ConcatSpec;
use super::error::FeatureError;

/// Which descriptor to compute from an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DescriptorSpec {
    /// One descriptor computed from the image.
    Base(BaseSpec),
    /// Descriptors come from a feature matrix; nothing is computed from images.
    File,
    /// Several descriptors of the image concatenated, each block normalised and weighted.
    Concat(ConcatSpec),
}

impl Default for DescriptorSpec {
    fn default() -> Self {
        DescriptorSpec::Base(BaseSpec::Hog {
            width: 64,
            height: 48,
        })
    }
}

impl From<BaseSpec> for DescriptorSpec {
    fn from(base: BaseSpec) -> Self {
        DescriptorSpec::Base(base)
    }
}

impl DescriptorSpec {
    /// Descriptor length, `None` for [`DescriptorSpec::File`].
    pub fn dim(&self) -> Option<usize> {
        match self {
            DescriptorSpec::Base(b) => Some(b.dim()),
            DescriptorSpec::File => None,
            DescriptorSpec::Concat(c) => Some(c.dim()),
        }
    }

    /// Checks the constraints listed in the module docs.
    pub fn validate(&self) -> Result<(), FeatureError> {
        match self {
            DescriptorSpec::Base(b) => b.validate(),
            DescriptorSpec::File => Ok(()),
            DescriptorSpec::Concat(c) => c.validate(),
        }
    }
}

impl fmt::Display for DescriptorSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DescriptorSpec::Base(b) => b.fmt(f),
            DescriptorSpec::File => f.write_str("file"),
            DescriptorSpec::Concat(c) => c.fmt(f),
        }
    }
}

impl FromStr for DescriptorSpec {
    type Err = FeatureError;

    fn from_str(input: &str) -> Result<Self, FeatureError> {
        let s = input.trim().to_ascii_lowercase();
        if s.contains(['+', '^', '*']) {
            return Ok(DescriptorSpec::Concat(ConcatSpec::parse(&s, input)?));
        }
        if s == "file" {
            return Ok(DescriptorSpec::File);
        }
        Ok(DescriptorSpec::Base(BaseSpec::parse(&s, input)?))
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
