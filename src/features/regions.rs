//! Region window matching over a HOG descriptor's blocks: the query side of place recognition
//! under viewpoint change. A `hog:WxH` descriptor is a grid of `(W/8 − 1) × (H/8 − 1)`
//! regions (its 2×2-cell blocks, 36 values each, row-major; [`RegionGrid`]). The window
//! similarity of a query q and a reference r under the window [`RegionWindow`] `DX×DY` is
//! `s(q, r) = (1/n) Σ_{(x,y)} max_{|u|≤DX, |v|≤DY} ⟨q̂_{x,y}, r̂_{x+u,y+v}⟩` — each query region
//! meets its best reference region displaced by at most DX regions across and DY down (inside
//! the grid), every region scaled to unit norm (a zero region stays zero), mean over the n
//! query regions. The *aligned* reference `r̃` holds, at each query region, the reference
//! region it met ([`aligned`]); with unit regions `⟨q, r̃⟩/n = s(q, r)`. `0x0` is the
//! holistic cosine of the block-normalised descriptors.

use std::fmt;
use std::str::FromStr;

use super::base::BaseSpec;
use super::error::FeatureError;
use super::hog::{BINS, CELL};
use super::resize::resize_area;
use super::spec::DescriptorSpec;
use super::GreyImage;

/// Grey-level bins of [`grey_entropy`] over [0, 1].
pub const GREY_BINS: usize = 32;

/// Values of one region (a 2×2-cell HOG block).
pub const REGION_SIZE: usize = 4 * BINS;
/// Largest window half-width on either side, in regions.
pub const MAX_REGION_SHIFT: usize = 32;

/// How far a query region may look for its reference region: `across × down` regions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RegionWindow {
    /// Largest displacement across (DX), in regions.
    pub across: usize,
    /// Largest displacement down (DY), in regions.
    pub down: usize,
}

impl fmt::Display for RegionWindow {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.across, self.down)
    }
}

impl FromStr for RegionWindow {
    type Err = FeatureError;

    fn from_str(text: &str) -> Result<Self, FeatureError> {
        let bad = || {
            FeatureError::InvalidSpec(format!(
                "regions {text:?}: expected DXxDY, two counts 0..={MAX_REGION_SHIFT} such as 7x1"
            ))
        };
        let (a, d) = text.trim().split_once(['x', 'X']).ok_or_else(bad)?;
        let count = |s: &str| s.trim().parse::<usize>().map_err(|_| bad());
        let window = RegionWindow {
            across: count(a)?,
            down: count(d)?,
        };
        if window.across > MAX_REGION_SHIFT || window.down > MAX_REGION_SHIFT {
            return Err(bad());
        }
        Ok(window)
    }
}

/// The region layout of a HOG descriptor: `columns × rows` regions of [`REGION_SIZE`] values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RegionGrid {
    /// Regions across.
    pub columns: usize,
    /// Regions down.
    pub rows: usize,
}

impl RegionGrid {
    /// The grid of `hog:WxH` (or `hog:WxH:shiftS`); any other descriptor has no regions.
    pub fn of(spec: &DescriptorSpec) -> Result<RegionGrid, FeatureError> {
        match spec {
            DescriptorSpec::Base(
                BaseSpec::Hog { width, height } | BaseSpec::HogShift { width, height, .. },
            ) => Ok(RegionGrid {
                columns: width / 8 - 1,
                rows: height / 8 - 1,
            }),
            other => Err(FeatureError::InvalidSpec(format!(
                "{other}: region matching needs a hog:WxH descriptor (its 2x2-cell blocks are the regions)"
            ))),
        }
    }

    /// Number of regions.
    pub fn regions(&self) -> usize {
        self.columns * self.rows
    }

    /// Descriptor length this grid reads.
    pub fn dim(&self) -> usize {
        self.regions() * REGION_SIZE
    }

    /// `descriptor` with every region scaled to unit norm (a zero region left zero); errors if
    /// its length is not [`RegionGrid::dim`].
    pub fn unit_regions(&self, descriptor: &[f64]) -> Result<Vec<f64>, FeatureError> {
        if descriptor.len() != self.dim() {
            return Err(FeatureError::InvalidSpec(format!(
                "a descriptor of {} values does not hold {}x{} regions ({} values)",
                descriptor.len(),
                self.columns,
                self.rows,
                self.dim()
            )));
        }
        let mut out = descriptor.to_vec();
        for region in out.chunks_mut(REGION_SIZE) {
            let norm = region.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() {
                region.iter_mut().for_each(|v| *v /= norm);
            }
        }
        Ok(out)
    }

    /// The `(W, H)` image a `hog:WxH` descriptor reads.
    fn image_size(spec: &DescriptorSpec) -> Result<(usize, usize), FeatureError> {
        RegionGrid::of(spec)?;
        match spec {
            DescriptorSpec::Base(
                BaseSpec::Hog { width, height } | BaseSpec::HogShift { width, height, .. },
            ) => Ok((*width, *height)),
            _ => unreachable!("RegionGrid::of accepted only hog"),
        }
    }

    /// For every query region, its best reference region in the window: `(dot, index)`.
    /// Both descriptors are unit-region ([`RegionGrid::unit_regions`]).
    fn best_regions(
        &self,
        window: RegionWindow,
        q: &[f64],
        r: &[f64],
        out: &mut Vec<(f64, usize)>,
    ) {
        out.clear();
        for y in 0..self.rows {
            let ys = y.saturating_sub(window.down)..=(y + window.down).min(self.rows - 1);
            for x in 0..self.columns {
                let k = y * self.columns + x;
                let qk = &q[k * REGION_SIZE..(k + 1) * REGION_SIZE];
                let xs =
                    x.saturating_sub(window.across)..=(x + window.across).min(self.columns - 1);
                let mut best = (f64::NEG_INFINITY, k);
                for v in ys.clone() {
                    let row = v * self.columns;
                    best_in_row(qk, r, row + xs.start()..row + xs.end() + 1, &mut best);
                }
                out.push(best);
            }
        }
    }
}

/// Raises `best` to the largest dot product of `qk` with the regions `regions` of `r` (one
/// row of a window, in order; the first of equal dots wins). Four dots at a time in
/// independent sums so they overlap; each adds its products in index order from −0.0, as
/// `Iterator::sum` does, so every dot is bit for bit the plain one.
fn best_in_row(qk: &[f64], r: &[f64], regions: std::ops::Range<usize>, best: &mut (f64, usize)) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU was just checked to support the feature the function enables.
            return unsafe { best_in_row_avx2(qk, r, regions, best) };
        }
    }
    best_in_row_body(qk, r, regions, best)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn best_in_row_avx2(
    qk: &[f64],
    r: &[f64],
    regions: std::ops::Range<usize>,
    best: &mut (f64, usize),
) {
    best_in_row_body(qk, r, regions, best)
}

/// The body of [`best_in_row`]: separate multiplies and adds (never fused).
#[inline(always)]
fn best_in_row_body(
    qk: &[f64],
    r: &[f64],
    regions: std::ops::Range<usize>,
    best: &mut (f64, usize),
) {
    let region = |j: usize| &r[j * REGION_SIZE..(j + 1) * REGION_SIZE];
    let mut keep = |dot: f64, j: usize| {
        if dot > best.0 {
            *best = (dot, j);
        }
    };
    let mut j = regions.start;
    while j + 4 <= regions.end {
        let (r0, r1, r2, r3) = (region(j), region(j + 1), region(j + 2), region(j + 3));
        let mut sums = [-0.0f64; 4];
        for i in 0..REGION_SIZE {
            let a = qk[i];
            sums[0] += a * r0[i];
            sums[1] += a * r1[i];
            sums[2] += a * r2[i];
            sums[3] += a * r3[i];
        }
        for (l, dot) in sums.into_iter().enumerate() {
            keep(dot, j + l);
        }
        j += 4;
    }
    for j in j..regions.end {
        keep(qk.iter().zip(region(j)).map(|(a, b)| a * b).sum(), j);
    }
}

/// `s(q, r)`: the mean over q's regions of the best dot product with r's regions in the window
/// (both unit-region, of the grid's length).
pub fn window_similarity(grid: &RegionGrid, window: RegionWindow, q: &[f64], r: &[f64]) -> f64 {
    let best = region_matches(grid, window, q, r);
    best.iter().sum::<f64>() / grid.regions().max(1) as f64
}

/// `m_k(r)` for every region k of q: its best dot product with r's regions in the window (both
/// unit-region); their mean is [`window_similarity`].
pub fn region_matches(grid: &RegionGrid, window: RegionWindow, q: &[f64], r: &[f64]) -> Vec<f64> {
    let mut best = Vec::with_capacity(grid.regions());
    grid.best_regions(window, q, r, &mut best);
    best.into_iter().map(|b| b.0).collect()
}

/// Each region's orientation entropy `H/ln 36`, H the entropy of its 36 values taken as a
/// distribution (HOG values are non-negative): 1 for a uniform block (texture, or noise that
/// the block normalisation inflated), 0 for a single bin; `None` for a zero region.
pub fn orientation_entropy(grid: &RegionGrid, q: &[f64]) -> Vec<Option<f64>> {
    let top = (REGION_SIZE as f64).ln();
    (q.chunks(REGION_SIZE).take(grid.regions()))
        .map(|region| {
            let total: f64 = region.iter().map(|v| v.abs()).sum();
            if !(total > 0.0 && total.is_finite()) {
                return None;
            }
            let entropy: f64 = (region.iter())
                .map(|v| v.abs() / total)
                .filter(|p| *p > 0.0)
                .map(|p| -p * p.ln())
                .sum();
            Some((entropy / top).clamp(0.0, 1.0))
        })
        .collect()
}

/// `r̃`: at each of q's regions, the region of r it met in the window (both unit-region).
pub fn aligned(grid: &RegionGrid, window: RegionWindow, q: &[f64], r: &[f64]) -> Vec<f64> {
    let mut best = Vec::with_capacity(grid.regions());
    grid.best_regions(window, q, r, &mut best);
    best.iter()
        .flat_map(|&(_, j)| r[j * REGION_SIZE..(j + 1) * REGION_SIZE].iter().copied())
        .collect()
}

/// r's regions moved by `(u, v)` regions as a whole: region (x, y) of the result is r's
/// region (x + u, y + v), zero where that falls outside the grid.
pub fn shifted(grid: &RegionGrid, r: &[f64], u: isize, v: isize) -> Vec<f64> {
    let mut out = vec![0.0; grid.dim()];
    for y in 0..grid.rows {
        for x in 0..grid.columns {
            let (sx, sy) = (x as isize + u, y as isize + v);
            if sx < 0 || sy < 0 || sx >= grid.columns as isize || sy >= grid.rows as isize {
                continue;
            }
            let (k, j) = (
                y * grid.columns + x,
                sy as usize * grid.columns + sx as usize,
            );
            out[k * REGION_SIZE..(k + 1) * REGION_SIZE]
                .copy_from_slice(&r[j * REGION_SIZE..(j + 1) * REGION_SIZE]);
        }
    }
    out
}

/// CoHOG's information of each region of `spec`'s grid: the Shannon entropy of the grey
/// levels (`GREY_BINS` = 32 bins over [0, 1]) of its 2×2 cells of `image` resized to `W×H`,
/// divided by `ln GREY_BINS` (0 for a flat region, 1 for every level alike).
pub fn grey_entropy(spec: &DescriptorSpec, image: &GreyImage) -> Result<Vec<f64>, FeatureError> {
    let grid = RegionGrid::of(spec)?;
    let (width, height) = RegionGrid::image_size(spec)?;
    let pixels = resize_area(image, width, height);
    let top = (GREY_BINS as f64).ln();
    let mut out = Vec::with_capacity(grid.regions());
    for by in 0..grid.rows {
        for bx in 0..grid.columns {
            let mut histogram = [0usize; GREY_BINS];
            for y in by * CELL..(by + 2) * CELL {
                for v in &pixels[y * width + bx * CELL..y * width + (bx + 2) * CELL] {
                    let bin = (v * GREY_BINS as f64)
                        .floor()
                        .clamp(0.0, (GREY_BINS - 1) as f64);
                    histogram[bin as usize] += 1;
                }
            }
            let total = (4 * CELL * CELL) as f64;
            let entropy: f64 = (histogram.iter())
                .filter(|&&c| c > 0)
                .map(|&c| -(c as f64 / total) * (c as f64 / total).ln())
                .sum();
            out.push(entropy / top);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_of_a_row_is_the_plain_argmax_bit_for_bit() {
        use rand::rngs::StdRng;
        use rand::{RngExt, SeedableRng};
        let mut rng = StdRng::seed_from_u64(7);
        let r: Vec<f64> = (0..11 * REGION_SIZE)
            .map(|_| rng.random::<f64>() - 0.5)
            .collect();
        let qk: Vec<f64> = (0..REGION_SIZE)
            .map(|_| rng.random::<f64>() - 0.5)
            .collect();
        for start in 0..4 {
            for end in start..=11 {
                let mut best = (f64::NEG_INFINITY, usize::MAX);
                best_in_row(&qk, &r, start..end, &mut best);
                let mut plain = (f64::NEG_INFINITY, usize::MAX);
                for j in start..end {
                    let rj = &r[j * REGION_SIZE..(j + 1) * REGION_SIZE];
                    let dot: f64 = qk.iter().zip(rj).map(|(a, b)| a * b).sum();
                    if dot > plain.0 {
                        plain = (dot, j);
                    }
                }
                assert_eq!((best.0.to_bits(), best.1), (plain.0.to_bits(), plain.1));
            }
        }
        // Equal dots: the first wins, as in the plain loop.
        let same: Vec<f64> = (0..6).flat_map(|_| qk.iter().copied()).collect();
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        best_in_row(&qk, &same, 0..6, &mut best);
        assert_eq!(best.1, 0);
    }

    /// A descriptor of `columns × rows` regions, region k pointing along axis `f(k) % 36`.
    fn regions(grid: &RegionGrid, f: impl Fn(usize) -> usize) -> Vec<f64> {
        let mut d = vec![0.0; grid.dim()];
        for k in 0..grid.regions() {
            d[k * REGION_SIZE + f(k) % REGION_SIZE] = 1.0;
        }
        d
    }

    #[test]
    fn a_view_moved_sideways_meets_itself_inside_the_window() {
        let grid = RegionGrid {
            columns: 8,
            rows: 3,
        };
        let r = regions(&grid, |k| k);
        // The same scene two regions to the left: region x of q is region x + 2 of r.
        let q = shifted(&grid, &r, 2, 0);
        let holistic = window_similarity(&grid, "0x0".parse().unwrap(), &q, &r);
        let windowed = window_similarity(&grid, "2x0".parse().unwrap(), &q, &r);
        assert!(holistic < 0.2, "{holistic}");
        // Every region but the two that fell off the edge finds its match.
        assert!(windowed > 0.7, "{windowed}");
        let a = aligned(&grid, "2x0".parse().unwrap(), &q, &r);
        let dot: f64 = a.iter().zip(&q).map(|(x, y)| x * y).sum();
        assert!((dot / grid.regions() as f64 - windowed).abs() < 1e-12);
    }

    #[test]
    fn orientation_entropy_spans_a_single_bin_to_a_uniform_block() {
        let grid = RegionGrid {
            columns: 3,
            rows: 1,
        };
        let mut q = vec![1.0; grid.dim()];
        q[REGION_SIZE..2 * REGION_SIZE].fill(0.0);
        q[REGION_SIZE + 4] = 1.0;
        q[2 * REGION_SIZE..].fill(0.0);
        let h = orientation_entropy(&grid, &q);
        assert!((h[0].unwrap() - 1.0).abs() < 1e-12, "{h:?}");
        assert!(h[1].unwrap().abs() < 1e-12, "{h:?}");
        assert_eq!(h[2], None, "a zero region has no entropy");
    }

    #[test]
    fn grey_entropy_is_zero_on_a_flat_region_and_high_on_texture() {
        let spec: DescriptorSpec = "hog:32x16".parse().unwrap();
        // Left half flat, right half a ramp over every grey level.
        let pixels = (0..32 * 16)
            .map(|i| {
                if i % 32 < 16 {
                    0.5
                } else {
                    ((i % 32 - 16) * 16 + i / 32) as f32 / 256.0
                }
            })
            .collect();
        let image = GreyImage {
            width: 32,
            height: 16,
            pixels,
        };
        let h = grey_entropy(&spec, &image).unwrap();
        assert_eq!(h.len(), 3);
        assert!(h[0].abs() < 1e-12, "{h:?}");
        assert!(h[2] > 0.9 && h[1] > h[0] && h[2] > h[1], "{h:?}");
        assert!(grey_entropy(&"gist".parse().unwrap(), &image).is_err());
    }

    #[test]
    fn specs_parse_and_refuse() {
        let w: RegionWindow = "7x1".parse().unwrap();
        assert_eq!((w.across, w.down, w.to_string()), (7, 1, "7x1".to_string()));
        for bad in ["7", "x1", "7x-1", "99x1", "axb"] {
            assert!(bad.parse::<RegionWindow>().is_err(), "{bad}");
        }
        let hog: DescriptorSpec = "hog:160x88".parse().unwrap();
        let grid = RegionGrid::of(&hog).unwrap();
        assert_eq!(
            (grid.columns, grid.rows, grid.dim()),
            (19, 10, hog.dim().unwrap())
        );
        assert!(RegionGrid::of(&"gist".parse().unwrap()).is_err());
        assert!(grid.unit_regions(&[1.0; 10]).is_err());
    }
}
