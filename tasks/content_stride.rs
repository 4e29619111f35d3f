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
use serde::{Deserialize, Serialize};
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    state: StrideState,
    /// Frames of this run kept, and frames of this run seen.
    kept: Vec<usize>,
    frames: usize,
}

/// What the content stride carries from one frame to the next: all a map stores to continue
/// it, so a continued run keeps the frames one uninterrupted run keeps. Serialized with every
/// float as its bits, so a save and load changes nothing.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(into = "ExactState", from = "ExactState")]
pub struct StrideState {
    /// The last L + 1 frames (unit descriptors; `moving`: the last one), newest last.
    recent: VecDeque<Vec<f64>>,
    /// The last lag-L cosines (`moving`: steps) and their sum.
    cosines: VecDeque<f64>,
    sum: f64,
    /// `moving`: moving frames since the last keyframe, whether the last frame was still and
    /// whether it was kept.
    count: usize,
    was_still: bool,
    previous_kept: bool,
    /// `last`, `nearest`: the keyframes' unit descriptors (`moving` reads none).
    keyframes: Vec<Vec<f64>>,
}

/// [`StrideState`] on the wire: floats as their IEEE-754 bits.
#[derive(Serialize, Deserialize)]
struct ExactState {
    recent: Vec<Vec<u64>>,
    cosines: Vec<u64>,
    sum: u64,
    count: usize,
    was_still: bool,
    previous_kept: bool,
    keyframes: Vec<Vec<u64>>,
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn floats(bits: &[u64]) -> Vec<f64> {
    bits.iter().map(|&b| f64::from_bits(b)).collect()
}

impl From<StrideState> for ExactState {
    fn from(s: StrideState) -> Self {
        ExactState {
            recent: s.recent.iter().map(|r| bits(r)).collect(),
            cosines: s.cosines.iter().map(|c| c.to_bits()).collect(),
            sum: s.sum.to_bits(),
            count: s.count,
            was_still: s.was_still,
            previous_kept: s.previous_kept,
            keyframes: s.keyframes.iter().map(|k| bits(k)).collect(),
        }
    }
}

impl From<ExactState> for StrideState {
    fn from(w: ExactState) -> Self {
        StrideState {
            recent: w.recent.iter().map(|r| floats(r)).collect(),
            cosines: floats(&w.cosines).into(),
            sum: f64::from_bits(w.sum),
            count: w.count,
            was_still: w.was_still,
            previous_kept: w.previous_kept,
            keyframes: w.keyframes.iter().map(|k| floats(k)).collect(),
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ContentStride {
    /// A content stride for descriptors of length `dimension`.
    pub fn new(settings: StrideSettings, dimension: usize) -> Result<Self, KeyframeError> {
        Self::restore(settings, dimension, StrideState::default())
    }

    /// A content stride that continues from `state` (an earlier run's [`ContentStride::state`]);
    /// frame indices of the new run start at 0. A state that does not fit the settings or the
    /// dimension is [`KeyframeError::InvalidState`].
    pub fn restore(
        settings: StrideSettings,
        dimension: usize,
        state: StrideState,
    ) -> Result<Self, KeyframeError> {
        settings.validate()?;
        let recent = match settings.rule {
            StrideRule::Moving => 1,
            _ => settings.lag,
        };
        let fault = if state.recent.len() > recent {
            Some(format!(
                "{} recent frames for a lag of {}",
                state.recent.len(),
                settings.lag
            ))
        } else if state.cosines.len() > PROFILE_MEMORY {
            Some(format!(
                "{} steps, more than {PROFILE_MEMORY}",
                state.cosines.len()
            ))
        } else if (state.recent.iter().chain(&state.keyframes)).any(|d| d.len() != dimension) {
            Some(format!("a stored frame without {dimension} values"))
        } else if !(state.recent.iter().chain(&state.keyframes).flatten())
            .chain(&state.cosines)
            .chain([&state.sum])
            .all(|v| v.is_finite())
        {
            Some("a non-finite value".to_string())
        } else {
            None
        };
        if let Some(reason) = fault {
            return Err(KeyframeError::InvalidState(reason));
        }
        Ok(ContentStride {
            settings,
            dimension,
            state,
            kept: Vec::new(),
            frames: 0,
        })
    }

    /// What a map stores to continue this run.
    pub fn state(&self) -> &StrideState {
        &self.state
    }

    /// Its settings.
    pub fn settings(&self) -> StrideSettings {
        self.settings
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
        if self.state.recent.len() == self.settings.lag {
            let cos = self.state.recent.front().map_or(0.0, |old| dot(old, &b));
            if self.state.cosines.len() == PROFILE_MEMORY {
                self.state.sum -= self.state.cosines.pop_front().unwrap_or(0.0);
            }
            self.state.cosines.push_back(cos);
            self.state.sum += cos;
            self.state.recent.pop_front();
        }
        let threshold = match self.state.cosines.is_empty() {
            true => None,
            false => Some(self.state.sum / self.state.cosines.len() as f64),
        };
        let similarity = match self.settings.rule {
            StrideRule::Last | StrideRule::Moving => {
                self.state.keyframes.last().map(|k| dot(k, &b))
            }
            StrideRule::Nearest => self
                .state
                .keyframes
                .iter()
                .map(|k| dot(k, &b))
                .reduce(f64::max),
        };
        let kept = match (similarity, threshold) {
            (None, _) => true,
            (Some(s), Some(t)) => s < t,
            (Some(_), None) => false,
        };
        if kept {
            self.state.keyframes.push(b.clone());
            self.kept.push(frame);
        }
        self.state.recent.push_back(b);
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
        let previous = self.state.recent.pop_back();
        let step = previous.as_ref().map(|p| 1.0 - dot(p, &b));
        let threshold = step.map(|_| match self.state.cosines.is_empty() {
            true => 0.0,
            false => self.settings.still * self.state.sum / self.state.cosines.len() as f64,
        });
        let still = matches!((step, threshold), (Some(s), Some(t)) if s < t);
        if let Some(s) = step {
            if self.state.cosines.len() == PROFILE_MEMORY {
                self.state.sum -= self.state.cosines.pop_front().unwrap_or(0.0);
            }
            self.state.cosines.push_back(s);
            self.state.sum += s;
        }
        let lag = self.settings.lag;
        let kept = match (previous.is_none(), still) {
            (true, _) => true,
            (false, true) => !self.state.was_still && !self.state.previous_kept,
            (false, false) => {
                if self.state.was_still {
                    self.state.count = self.state.count.max(lag.saturating_sub(NEIGHBOURHOOD + 1));
                }
                self.state.count += 1;
                self.state.count >= lag
            }
        };
        if kept {
            self.state.count = 0;
            self.kept.push(frame);
        }
        self.state.previous_kept = kept;
        self.state.was_still = still;
        let similarity = previous.map(|p| dot(&p, &b));
        self.state.recent.push_back(b);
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
