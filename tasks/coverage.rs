//! Keyframe coverage along a route: how much of what was played the kept frames still show.
//!
//! A frame is **covered** when it is kept, or when a kept frame shows the same place: a kept
//! frame within ±[`NEIGHBOURHOOD`] frames in its own traversal, a kept frame the ground truth
//! pairs with it (either way round; `aligned:K` pairs frame k of one traversal with frames
//! k ± K of the other), or a kept frame joined to it by a run of near-identical frames (the
//! camera standing still: every step's mean absolute grey difference ≤ [`STILL_DIFFERENCE`]).
//! Coverage is the covered share of the frames. The content-blind baseline ([`stride`]) keeps
//! the same number of frames evenly spaced in time; a keyframe selector earns its place only
//! when it covers more than that stride at the same kept fraction.

use crate::datasets::GroundTruth;
use crate::features::GreyImage;
use std::ops::Range;

/// A kept frame covers the frames within this many frames of it in its own traversal.
pub const NEIGHBOURHOOD: usize = 2;

/// Two consecutive frames are near-identical when their mean absolute grey difference
/// (grey levels in [0, 1]) is at most this: 2 grey levels of 255.
pub const STILL_DIFFERENCE: f64 = 2.0 / 255.0;

/// The route a coverage is measured on: its traversals, which steps stand still, and the
/// ground truth pairing frames that show the same place.
#[derive(Debug, Clone, Default)]
pub struct Route<'a> {
    /// Consecutive frame ranges, one per traversal, covering `0..frames`.
    pub traversals: Vec<Range<usize>>,
    /// `still[i]`: frame i is near-identical to frame i − 1 (empty: nothing is still).
    pub still: Vec<bool>,
    /// Frames showing the same place (loop setting); `None`: only the other two rules.
    pub truth: Option<&'a GroundTruth>,
}

impl<'a> Route<'a> {
    /// One traversal of `frames` frames, or two of equal length when `two` (the
    /// `aligned:K` setting; an odd count stays one traversal).
    pub fn new(frames: usize, two: bool) -> Self {
        let half = match two && frames % 2 == 0 {
            true => frames / 2,
            false => 0,
        };
        // One traversal is the second of two with an empty first.
        let traversals = vec![0..half, half..frames];
        Route {
            traversals,
            still: Vec::new(),
            truth: None,
        }
    }

    /// Number of frames on the route.
    pub fn frames(&self) -> usize {
        self.traversals.last().map_or(0, |t| t.end)
    }

    /// Share of the frames covered by `kept` (one flag per frame of the route); 0 for none.
    pub fn coverage(&self, kept: &[bool]) -> f64 {
        let n = kept.len();
        if n == 0 {
            return 0.0;
        }
        let covered = self.covered(kept);
        covered.iter().filter(|&&c| c).count() as f64 / n as f64
    }

    /// Which frames `kept` covers.
    pub fn covered(&self, kept: &[bool]) -> Vec<bool> {
        let n = kept.len();
        let mut covered = kept.to_vec();
        let whole = vec![0..0, 0..n];
        let traversals = if self.frames() == n {
            &self.traversals
        } else {
            &whole
        };
        for t in traversals.iter().filter(|t| !t.is_empty()) {
            let t = t.start.min(n)..t.end.min(n);
            for j in t.clone().filter(|&j| kept[j]) {
                let from = j.saturating_sub(NEIGHBOURHOOD).max(t.start);
                let to = (j + NEIGHBOURHOOD + 1).min(t.end);
                covered[from..to].iter_mut().for_each(|c| *c = true);
            }
            self.cover_still_runs(kept, t, &mut covered);
        }
        if let Some(truth) = self.truth {
            for i in 0..n.min(truth.frames) {
                for &j in truth.matches(i).iter().filter(|&&j| j < n) {
                    covered[i] |= kept[j];
                    covered[j] |= kept[i];
                }
            }
        }
        covered
    }

    /// Every frame of a run of near-identical frames (within traversal `t`) holding a kept
    /// frame is covered.
    fn cover_still_runs(&self, kept: &[bool], t: Range<usize>, covered: &mut [bool]) {
        let mut start = t.start;
        while start < t.end {
            let mut end = start + 1;
            while end < t.end && self.still.get(end).copied().unwrap_or(false) {
                end += 1;
            }
            if end - start > 1 && kept[start..end].iter().any(|&k| k) {
                covered[start..end].iter_mut().for_each(|c| *c = true);
            }
            start = end;
        }
    }
}

/// The content-blind baseline: `kept` of `frames` frames, evenly spaced in time, each in the
/// middle of its share (frame `⌊(j + ½)·frames/kept⌋` for j = 0 … kept − 1).
pub fn stride(frames: usize, kept: usize) -> Vec<bool> {
    let mut flags = vec![false; frames];
    let kept = kept.min(frames);
    for j in 0..kept {
        flags[(2 * j + 1) * frames / (2 * kept)] = true;
    }
    flags
}

/// Mean absolute difference of two grey images of one size; `None` when the sizes differ.
pub fn mean_absolute_difference(a: &GreyImage, b: &GreyImage) -> Option<f64> {
    if a.width != b.width || a.height != b.height || a.pixels.is_empty() {
        return None;
    }
    let sum: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| f64::from((x - y).abs()))
        .sum();
    Some(sum / a.pixels.len() as f64)
}

/// `still[i]` for a sequence of images: image i differs from image i − 1 by at most
/// [`STILL_DIFFERENCE`] on average (false for the first, and where the sizes differ).
pub fn still_steps(images: &[GreyImage]) -> Vec<bool> {
    let mut still = vec![false; images.len()];
    for (i, pair) in images.windows(2).enumerate() {
        still[i + 1] =
            mean_absolute_difference(&pair[0], &pair[1]).is_some_and(|d| d <= STILL_DIFFERENCE);
    }
    still
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kept_frame_covers_two_either_side_within_its_traversal() {
        let route = Route::new(12, true);
        let mut kept = vec![false; 12];
        kept[5] = true;
        let covered = route.covered(&kept);
        let expected: Vec<bool> = (0..12).map(|i| (3..=5).contains(&i)).collect();
        assert_eq!(covered, expected, "frame 6 starts the second traversal");
    }

    #[test]
    fn aligned_truth_covers_the_other_traversal() {
        let truth = GroundTruth::aligned_loop(10, 2);
        let route = Route {
            truth: Some(&truth),
            ..Route::new(20, true)
        };
        let mut kept = vec![false; 20];
        kept[4] = true;
        let covered = route.covered(&kept);
        assert!(
            covered[12..=16].iter().all(|&c| c),
            "winter frames 12..=16 show summer frame 4's place"
        );
        assert!(!covered[17] && !covered[11]);
    }

    #[test]
    fn a_still_run_is_covered_by_any_kept_frame_in_it() {
        let mut route = Route::new(20, false);
        route.still = (0..20).map(|i| (6..=15).contains(&i)).collect();
        let mut kept = vec![false; 20];
        kept[15] = true;
        let covered = route.covered(&kept);
        assert!((5..=17).all(|i| covered[i]));
        assert!(!covered[4] && !covered[18]);
    }

    #[test]
    fn a_stride_of_five_covers_everything_and_of_six_not() {
        let route = Route::new(600, true);
        assert_eq!(route.coverage(&stride(600, 120)), 1.0);
        assert!(route.coverage(&stride(600, 100)) < 0.9);
        assert_eq!(stride(10, 3).iter().filter(|&&k| k).count(), 3);
        assert_eq!(stride(10, 0), vec![false; 10]);
    }

    #[test]
    fn still_steps_read_the_grey_difference() {
        let a = GreyImage::from_fn(4, 4, |_, _| 0.5);
        let b = GreyImage::from_fn(4, 4, |_, _| 0.5 + 1.0 / 255.0);
        let c = GreyImage::from_fn(4, 4, |_, _| 0.6);
        assert_eq!(still_steps(&[a, b, c]), vec![false, true, false]);
    }
}
