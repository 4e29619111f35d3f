//! Several views of one image, each described as its own dictionary atom: the reference side
//! of place recognition under viewpoint change. [`AtomSpec`] `crops:CxR@S` takes C × R crops of
//! `S` times the image's width and height, their left edges at `k/(C−1)·(W − S·W)` for
//! `k = 0 … C−1` (centred when C = 1) and likewise their top edges over R rows; `:mirror` adds
//! each crop mirrored left to right and `:whole` adds the whole image as one more view. A place
//! then owns a block of `C·R·(1 + mirror) + whole` columns. `one` is the whole image alone.
//! [`AtomSpec::query_view`] is the query side's region at the same scale: the centred crop
//! `crops:1x1@S`, so that a query and the reference crop cut at the same offset show their
//! scene at one size and a sideways shift of the camera meets one of the reference's offsets.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{load_grey, Extractor, FeatureError, GreyImage, Result};

/// The largest number of crops on one side of the grid.
pub const MAX_CROP_GRID: usize = 9;

/// Which views of a reference image become its atoms (serialised as its text, `one` or
/// `crops:CxR@S[:mirror][:whole]`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum AtomSpec {
    /// The whole image: one atom per place.
    #[default]
    One,
    /// A grid of crops, optionally mirrored, optionally with the whole image.
    Crops {
        /// Crops across (C).
        columns: usize,
        /// Crops down (R).
        rows: usize,
        /// Side of a crop as a share of the image's side, in (0, 1].
        scale: f64,
        /// Also each crop mirrored left to right.
        mirror: bool,
        /// Also the whole image.
        whole: bool,
    },
}

impl AtomSpec {
    /// Atoms per place.
    pub fn per_place(&self) -> usize {
        match *self {
            AtomSpec::One => 1,
            AtomSpec::Crops {
                columns,
                rows,
                mirror,
                whole,
                ..
            } => columns * rows * if mirror { 2 } else { 1 } + usize::from(whole),
        }
    }

    /// The query's view for this reference side: the centred crop of the same scale,
    /// `crops:1x1@S` (the whole image for `one`).
    pub fn query_view(&self) -> AtomSpec {
        match *self {
            AtomSpec::One => AtomSpec::One,
            AtomSpec::Crops { scale, .. } => AtomSpec::Crops {
                columns: 1,
                rows: 1,
                scale,
                mirror: false,
                whole: false,
            },
        }
    }

    /// Checks the grid (1 ..= [`MAX_CROP_GRID`] on each side) and the scale (0, 1].
    pub fn validate(&self) -> Result<()> {
        if let AtomSpec::Crops {
            columns,
            rows,
            scale,
            ..
        } = *self
        {
            let bad = |why: &str| Err(FeatureError::InvalidAtoms(format!("{self}: {why}")));
            if !(1..=MAX_CROP_GRID).contains(&columns) || !(1..=MAX_CROP_GRID).contains(&rows) {
                return bad(&format!(
                    "the crop grid must be 1..={MAX_CROP_GRID} on each side"
                ));
            }
            if !(scale > 0.0 && scale <= 1.0) {
                return bad("the crop scale must be in (0, 1]");
            }
        }
        Ok(())
    }

    /// The views of `image` in atom order: crops row by row (each followed by its mirror when
    /// asked), then the whole image.
    pub fn views(&self, image: &GreyImage) -> Result<Vec<GreyImage>> {
        self.validate()?;
        image.validate()?;
        let AtomSpec::Crops {
            columns,
            rows,
            scale,
            mirror,
            whole,
        } = *self
        else {
            return Ok(vec![image.clone()]);
        };
        let side = |full: usize| ((full as f64 * scale).round() as usize).clamp(2, full);
        let (w, h) = (side(image.width), side(image.height));
        let offset = |k: usize, count: usize, room: usize| match count {
            1 => room / 2,
            _ => (k * room + (count - 1) / 2) / (count - 1),
        };
        let mut views = Vec::with_capacity(self.per_place());
        for r in 0..rows {
            for c in 0..columns {
                let x = offset(c, columns, image.width - w);
                let y = offset(r, rows, image.height - h);
                let view = crop(image, x, y, w, h);
                if mirror {
                    let flipped = view.mirrored();
                    views.push(view);
                    views.push(flipped);
                } else {
                    views.push(view);
                }
            }
        }
        if whole {
            views.push(image.clone());
        }
        Ok(views)
    }
}

/// The `w × h` window of `image` whose top-left pixel is `(x, y)` (inside the image).
fn crop(image: &GreyImage, x: usize, y: usize, w: usize, h: usize) -> GreyImage {
    GreyImage::from_fn(w, h, |i, j| image.get(x + i, y + j))
}

impl fmt::Display for AtomSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            AtomSpec::One => write!(f, "one"),
            AtomSpec::Crops {
                columns,
                rows,
                scale,
                mirror,
                whole,
            } => {
                write!(f, "crops:{columns}x{rows}@{scale}")?;
                if mirror {
                    write!(f, ":mirror")?;
                }
                if whole {
                    write!(f, ":whole")?;
                }
                Ok(())
            }
        }
    }
}

impl From<AtomSpec> for String {
    fn from(spec: AtomSpec) -> String {
        spec.to_string()
    }
}

impl TryFrom<String> for AtomSpec {
    type Error = FeatureError;

    fn try_from(text: String) -> Result<Self> {
        text.parse()
    }
}

impl FromStr for AtomSpec {
    type Err = FeatureError;

    fn from_str(text: &str) -> Result<Self> {
        let bad = |why: &str| FeatureError::InvalidAtoms(format!("{text:?}: {why}"));
        if text.eq_ignore_ascii_case("one") {
            return Ok(AtomSpec::One);
        }
        let mut parts = text.split(':');
        if parts.next() != Some("crops") {
            return Err(bad("expected one or crops:CxR@S[:mirror][:whole]"));
        }
        let grid = parts.next().ok_or_else(|| bad("crops needs CxR@S"))?;
        let (size, scale) = grid.split_once('@').ok_or_else(|| bad("crops needs @S"))?;
        let (c, r) = size.split_once('x').ok_or_else(|| bad("crops needs CxR"))?;
        let number = |s: &str| s.parse::<usize>().map_err(|_| bad("C and R are counts"));
        let scale = scale
            .parse::<f64>()
            .map_err(|_| bad("S is a share such as 0.7"))?;
        let (mut mirror, mut whole) = (false, false);
        for flag in parts {
            match flag {
                "mirror" => mirror = true,
                "whole" => whole = true,
                _ => return Err(bad("the options are mirror and whole")),
            }
        }
        let spec = AtomSpec::Crops {
            columns: number(c)?,
            rows: number(r)?,
            scale,
            mirror,
            whole,
        };
        spec.validate()?;
        Ok(spec)
    }
}

/// Decodes `paths` and describes every view of each ([`AtomSpec::views`]) with `extractor`,
/// in parallel, in input order: one block of up to [`AtomSpec::per_place`] descriptors per
/// file (a constant view is left out; a file whose views are all constant is an error). The
/// first failing file in input order is the error. `progress` gets the files done so far.
pub fn describe_atoms(
    extractor: &Extractor,
    atoms: &AtomSpec,
    paths: &[PathBuf],
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Vec<Vec<f64>>>> {
    atoms.validate()?;
    let done = AtomicUsize::new(0);
    paths
        .par_iter()
        .map(|path| {
            let image = load_grey(path)?;
            let block = atoms
                .views(&image)
                .and_then(|views| describe_views(extractor, &views));
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            block.map_err(|e| FeatureError::Frame {
                path: path.clone(),
                source: Box::new(e),
            })
        })
        .collect()
}

/// The descriptors of `views`, leaving out a constant view (a crop of sky or of a black
/// border has no unit-norm descriptor); an error when every view is constant.
pub fn describe_views(extractor: &Extractor, views: &[GreyImage]) -> Result<Vec<Vec<f64>>> {
    let mut block = Vec::with_capacity(views.len());
    for view in views {
        match extractor.describe(view) {
            Ok(d) => block.push(d),
            Err(FeatureError::ConstantImage) => {}
            Err(e) => return Err(e),
        }
    }
    if block.is_empty() {
        return Err(FeatureError::ConstantImage);
    }
    Ok(block)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_the_spec() {
        let spec: AtomSpec = "crops:5x3@0.7:mirror".parse().unwrap();
        assert_eq!(spec.per_place(), 30);
        assert_eq!(spec.to_string(), "crops:5x3@0.7:mirror");
        assert_eq!("one".parse::<AtomSpec>().unwrap().per_place(), 1);
        for bad in [
            "crops:0x3@0.7",
            "crops:5x3@1.5",
            "crops:5x3",
            "tiles:2x2@0.5",
            "crops:2x2@0.5:flip",
        ] {
            assert!(bad.parse::<AtomSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn crops_span_the_image_from_edge_to_edge() {
        let image = GreyImage::from_fn(10, 6, |x, y| (x + 10 * y) as f32);
        let spec: AtomSpec = "crops:3x2@0.5:whole".parse().unwrap();
        let views = spec.views(&image).unwrap();
        assert_eq!(views.len(), 7);
        assert_eq!((views[0].width, views[0].height), (5, 3));
        assert_eq!(views[0].get(0, 0), 0.0);
        assert_eq!(views[2].get(4, 0), 9.0);
        assert_eq!(views[5].get(4, 2), 59.0);
        assert_eq!(views[6], image);
        let centre = spec.query_view().views(&image).unwrap();
        assert_eq!(centre.len(), 1);
        assert_eq!((centre[0].width, centre[0].height), (5, 3));
        assert_eq!(centre[0].get(0, 0), image.get(2, 1));
    }
}
