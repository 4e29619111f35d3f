//! Keyframes by a content stride read from the run's own descriptors: no λ, no descriptor
//! scale. Two rules ([`StrideRule`]).
//!
//! **Similarity** (`last`, `nearest`). For each frame t (unit descriptor `b_t`) with a frame L steps before it, `cos(b_t, b_{t−L})`
//! joins the run's lag-L cosines; `θ_t` is their mean over the last [`PROFILE_MEMORY`] frames,
//! how similar a typical frame of this run is to the one L steps before it (the point of the
//! similarity profile the loop-closure side reads its half-drop from,
//! `tasks/loop_closure/recent.rs`). Frame t is kept when its cosine with the reference keyframe
//! ([`StrideRule`]: the last kept frame, or the most similar keyframe so far) is **below** `θ_t`:
//! it has moved at least as far from the keyframes as a typical frame moves in L steps. The
//! first frame is kept; while no lag-L cosine exists, later frames are dropped. A camera moving
//! evenly gets about one keyframe every L frames, a camera standing still none, and a fast
//! turn more, whatever the descriptor: the threshold is measured in the descriptor's own
//! cosines.
//!
//! **Moving** (`moving`): a stride of L over the frames that moved. Frame t is *still* when its
//! step `1 − cos(b_t, b_{t−1})` is below [`StrideSettings::still`] times the mean step of the
//! last [`PROFILE_MEMORY`] frames. A moving frame counts one and a frame is kept when the count
//! since the last keyframe reaches L; the first still frame of a run is kept unless the frame
//! before it was (one keyframe stands for the whole run), and the first moving frame after a
//! run resumes the count at `L − NEIGHBOURHOOD − 1` (at least what it was), so a keyframe falls
//! within [`NEIGHBOURHOOD`] frames of the run's end. A camera that never stands still gets the
//! stride of L.

use super::coverage::NEIGHBOURHOOD;
use super::keyframes::{unit, KeyframeError};
use serde::Serialize;
use std::collections::VecDeque;

/// Lag-L cosines the threshold averages (it follows a change of speed within them).
pub const PROFILE_MEMORY: usize = 200;

/// The still share q of `moving` the fifth round chose (docs/decisions/25-keyframes-scale-free.md).
pub const MOVING_STILL_SHARE: f64 = 0.05;

/// The lag L of `moving` the fifth round chose.
pub const MOVING_LAG: usize = 6;

/// Longest lag accepted.
pub const MAX_LAG: usize = 100;

/// Which content stride decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum StrideRule {
    /// Similarity with the last kept frame below the run's lag-L cosine.
    Last,
    /// Similarity with the most similar keyframe so far below the run's lag-L cosine (a
    /// revisit of a kept place is not kept twice).
    Nearest,
    /// A stride of L over the frames that moved.
    Moving,
}

/// Settings of the content stride.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StrideSettings {
    /// The lag L (frames, `1..=MAX_LAG`).
    pub lag: usize,
    /// Which rule decides.
    pub rule: StrideRule,
    /// `moving`: a step below this share of the mean step is still (`[0, 1)`).
    pub still: f64,
}

impl StrideSettings {
    /// The `moving` rule with lag `lag` and the chosen still share [`MOVING_STILL_SHARE`].
    pub fn moving(lag: usize) -> Self {
        StrideSettings {
            lag,
            rule: StrideRule::Moving,
            still: MOVING_STILL_SHARE,
        }
    }

    /// Checks the lag and the still share.
    pub fn validate(&self) -> Result<(), KeyframeError> {
        if !(1..=MAX_LAG).contains(&self.lag) {
            return Err(KeyframeError::InvalidLag(self.lag));
        }
        if !(0.0..1.0).contains(&self.still) {
            return Err(KeyframeError::InvalidStillShare(self.still));
        }
        Ok(())
    }
}

/// What the content stride says about one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrideRecord {
    /// Frame index (0-based).
    pub frame: usize,
    /// Cosine with the reference keyframe; for `moving`, with the previous frame (`None` for
    /// the first frame).
    pub similarity: Option<f64>,
    /// The threshold `θ_t` (`None` while no lag-L cosine exists; for `moving`, the still
    /// step's bound `still ×` mean step, `None` for the first frame).
    pub threshold: Option<f64>,
    /// Whether it became a keyframe.
    pub kept: bool,
}

/// The online content stride.
#[derive(Debug, Clone)]
pub struct ContentStride {
    settings: StrideSettings,
    dimension: usize,
    /// The last L + 1 frames, newest last.
    recent: VecDeque<Vec<f64>>,
    /// The last lag-L cosines (`moving`: steps) and their sum.
    cosines: VecDeque<f64>,
    sum: f64,
    /// `moving`: moving frames since the last keyframe, and whether the last frame was still.
    count: usize,
    was_still: bool,
    keyframes: Vec<Vec<f64>>,
    kept: Vec<usize>,
    frames: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ContentStride {
    /// A content stride for descriptors of length `dimension`.
    pub fn new(settings: StrideSettings, dimension: usize) -> Result<Self, KeyframeError> {
        settings.validate()?;
        Ok(ContentStride {
            settings,
            dimension,
            recent: VecDeque::with_capacity(settings.lag + 1),
            cosines: VecDeque::with_capacity(PROFILE_MEMORY),
            sum: 0.0,
            count: 0,
            was_still: false,
            keyframes: Vec::new(),
            kept: Vec::new(),
            frames: 0,
        })
    }

    /// Frame indices kept so far.
    pub fn keyframes(&self) -> &[usize] {
        &self.kept
    }

    /// Processes the next frame's descriptor.
    pub fn process(&mut self, descriptor: &[f64]) -> Result<StrideRecord, KeyframeError> {
        let frame = self.frames;
        let b = unit(descriptor, self.dimension, frame)?;
        if self.settings.rule == StrideRule::Moving {
            return Ok(self.moving(b));
        }
        if self.recent.len() == self.settings.lag {
            let cos = self.recent.front().map_or(0.0, |old| dot(old, &b));
            if self.cosines.len() == PROFILE_MEMORY {
                self.sum -= self.cosines.pop_front().unwrap_or(0.0);
            }
            self.cosines.push_back(cos);
            self.sum += cos;
            self.recent.pop_front();
        }
        let threshold = match self.cosines.is_empty() {
            true => None,
            false => Some(self.sum / self.cosines.len() as f64),
        };
        let similarity = match self.settings.rule {
            StrideRule::Last | StrideRule::Moving => self.keyframes.last().map(|k| dot(k, &b)),
            StrideRule::Nearest => self.keyframes.iter().map(|k| dot(k, &b)).reduce(f64::max),
        };
        let kept = match (similarity, threshold) {
            (None, _) => true,
            (Some(s), Some(t)) => s < t,
            (Some(_), None) => false,
        };
        if kept {
            self.keyframes.push(b.clone());
            self.kept.push(frame);
        }
        self.recent.push_back(b);
        self.frames += 1;
        Ok(StrideRecord {
            frame,
            similarity,
            threshold,
            kept,
        })
    }
}

impl ContentStride {
    /// The `moving` rule on the unit descriptor `b` of the next frame.
    fn moving(&mut self, b: Vec<f64>) -> StrideRecord {
        let frame = self.frames;
        let last_kept = self.kept.last().copied();
        let previous = self.recent.pop_back();
        let step = previous.as_ref().map(|p| 1.0 - dot(p, &b));
        let threshold = step.map(|_| match self.cosines.is_empty() {
            true => 0.0,
            false => self.settings.still * self.sum / self.cosines.len() as f64,
        });
        let still = matches!((step, threshold), (Some(s), Some(t)) if s < t);
        if let Some(s) = step {
            if self.cosines.len() == PROFILE_MEMORY {
                self.sum -= self.cosines.pop_front().unwrap_or(0.0);
            }
            self.cosines.push_back(s);
            self.sum += s;
        }
        let lag = self.settings.lag;
        let kept = match (previous.is_none(), still) {
            (true, _) => true,
            (false, true) => !self.was_still && last_kept != frame.checked_sub(1),
            (false, false) => {
                if self.was_still {
                    self.count = self.count.max(lag.saturating_sub(NEIGHBOURHOOD + 1));
                }
                self.count += 1;
                self.count >= lag
            }
        };
        if kept {
            self.count = 0;
            self.kept.push(frame);
        }
        self.was_still = still;
        let similarity = previous.map(|p| dot(&p, &b));
        self.recent.push_back(b);
        self.frames += 1;
        StrideRecord {
            frame,
            similarity,
            threshold,
            kept,
        }
    }
}

/// Runs the content stride over every descriptor in order.
pub fn select_by_content(
    settings: StrideSettings,
    descriptors: &[Vec<f64>],
) -> Result<Vec<StrideRecord>, KeyframeError> {
    let dimension = descriptors.first().map_or(0, Vec::len);
    let mut stride = ContentStride::new(settings, dimension)?;
    descriptors.iter().map(|d| stride.process(d)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit vector turning evenly in a plane by `step` radians per frame, `stills` frames
    /// standing still after frame 20.
    fn turning(frames: usize, step: f64, stills: usize) -> Vec<Vec<f64>> {
        let mut angle = 0.0;
        (0..frames)
            .map(|t| {
                if !(20..20 + stills).contains(&t) {
                    angle += step;
                }
                vec![angle.cos(), angle.sin(), 0.1]
            })
            .collect()
    }

    #[test]
    fn an_even_camera_gets_one_keyframe_per_lag_whatever_its_speed() {
        for step in [0.01, 0.05] {
            let settings = StrideSettings {
                lag: 4,
                rule: StrideRule::Last,
                still: 0.1,
            };
            let records = select_by_content(settings, &turning(80, step, 0)).unwrap();
            let kept: Vec<usize> = records.iter().filter(|r| r.kept).map(|r| r.frame).collect();
            assert_eq!(kept[0], 0);
            for w in kept[1..].windows(2) {
                assert!((4..=5).contains(&(w[1] - w[0])), "{step}: {kept:?}");
            }
        }
    }

    #[test]
    fn a_camera_standing_still_is_not_kept() {
        let settings = StrideSettings {
            lag: 3,
            rule: StrideRule::Last,
            still: 0.1,
        };
        let records = select_by_content(settings, &turning(80, 0.05, 30)).unwrap();
        let still: Vec<usize> = records[24..50]
            .iter()
            .filter(|r| r.kept)
            .map(|r| r.frame)
            .collect();
        assert!(still.len() <= 1, "{still:?}");
        assert!(records[50..].iter().any(|r| r.kept));
    }

    #[test]
    fn moving_is_a_stride_that_keeps_one_frame_per_still_run() {
        let settings = StrideSettings {
            lag: 5,
            rule: StrideRule::Moving,
            still: 0.1,
        };
        let frames = turning(80, 0.05, 30);
        let records = select_by_content(settings, &frames).unwrap();
        let kept: Vec<usize> = records.iter().filter(|r| r.kept).map(|r| r.frame).collect();
        // Frames 20..50 stand still (frame 19 is the run's first frame).
        let before: Vec<usize> = kept.iter().copied().filter(|&k| k < 20).collect();
        assert_eq!(before, vec![0, 5, 10, 15], "{kept:?}");
        let inside: Vec<usize> = kept
            .iter()
            .copied()
            .filter(|k| (20..50).contains(k))
            .collect();
        assert_eq!(inside, vec![20], "{kept:?}");
        let after: Vec<usize> = kept.iter().copied().filter(|&k| k >= 50).collect();
        assert!(after[0] <= 50 + NEIGHBOURHOOD, "{kept:?}");
        assert!(after.windows(2).all(|w| w[1] - w[0] == 5), "{kept:?}");
        let route = crate::tasks::coverage::Route {
            still: (0..80).map(|t| (20..50).contains(&t)).collect(),
            ..crate::tasks::coverage::Route::new(80, false)
        };
        let flags: Vec<bool> = records.iter().map(|r| r.kept).collect();
        assert_eq!(route.coverage(&flags), 1.0);
        assert!(
            kept.len() < 80 / 5,
            "fewer than the stride of 5 needs: {kept:?}"
        );
    }

    #[test]
    fn bad_lags_and_descriptors_are_refused() {
        for lag in [0, MAX_LAG + 1] {
            let s = StrideSettings {
                lag,
                rule: StrideRule::Nearest,
                still: 0.1,
            };
            assert_eq!(
                ContentStride::new(s, 3).unwrap_err(),
                KeyframeError::InvalidLag(lag)
            );
        }
        let s = StrideSettings {
            lag: 2,
            rule: StrideRule::Nearest,
            still: 0.1,
        };
        let shaky = StrideSettings { still: 1.0, ..s };
        assert_eq!(
            ContentStride::new(shaky, 3).unwrap_err(),
            KeyframeError::InvalidStillShare(1.0)
        );
        let mut stride = ContentStride::new(s, 3).unwrap();
        assert!(matches!(
            stride.process(&[0.0; 3]),
            Err(KeyframeError::ZeroNormDescriptor { frame: 0 })
        ));
        assert!(matches!(
            stride.process(&[1.0; 2]),
            Err(KeyframeError::DescriptorLength { .. })
        ));
    }
}
