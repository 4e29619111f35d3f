//! The camera's recent past, measured: how long a frame stays similar to the frames before it.
//!
//! For each new frame t, with `c_k = cos(b_t, b_{t−k})` over the last H frames (H the
//! `max_window`) and `μ` their mean, the frame's similarity profile is `c_k − μ`. The profiles of
//! the last [`HALF_DROP_MEMORY`] frames are averaged into `p_k`, and the camera's *half-drop* is
//! the first lag k with `p_k < ½ p_1`: the number of frames over which a view stays closer to
//! the present than halfway to the background. The recent past is
//! `W_t = clamp(⌈s · half-drop⌉, W, H)` (s: [`super::LoopSettings::recent_span`]), so a camera
//! recording more frames per metre gets a longer window; at the start of a run, while the
//! profile has not halved, the whole past is recent. It reads only the descriptors, so a
//! restored detector recomputes it exactly from its stored frames.
//!
//! The same profiles give the camera's *step* ([`super::LoopSettings::camera_step`]): with
//! `p_0 = 1 − μ` (a frame's similarity to itself above the background) averaged alongside,
//! the lag, interpolated between whole lags, at which the mean profile falls below a fraction
//! f of `p_0`. Read from lag 0 rather than lag 1, it is r times as long when every frame is
//! repeated r times, which the half-drop is not.

use std::collections::VecDeque;

/// Frames whose similarity profiles the measurement averages (the window follows a change of
/// speed within them).
pub const HALF_DROP_MEMORY: usize = 200;

/// The similarity profiles of the last frames and the window they give.
#[derive(Debug, Clone, Default)]
pub(super) struct RecentPast {
    /// `c_k − μ` for k = 1, 2, … of each of the last frames, oldest first.
    profiles: VecDeque<Vec<f64>>,
    /// `1 − μ` of each of those frames, oldest first.
    origins: VecDeque<f64>,
    window: usize,
    /// The camera's step in frames, when measured (a fraction f was given).
    step: Option<f64>,
    /// Workspaces refilled every frame: the new frame's cosines, and the sums and counts of
    /// the profiles at each lag (the sums become the mean profile).
    cosines: Vec<f64>,
    sums: Vec<f64>,
    counts: Vec<usize>,
}

impl RecentPast {
    /// The recent past in frames (at least `floor`) before any frame was measured.
    pub(super) fn new(floor: usize) -> Self {
        RecentPast {
            window: floor,
            ..RecentPast::default()
        }
    }

    /// The cosine workspace, emptied, for the caller to fill and hand back to
    /// [`RecentPast::observe_with`].
    pub(super) fn take_cosines(&mut self) -> Vec<f64> {
        let mut cosines = std::mem::take(&mut self.cosines);
        cosines.clear();
        cosines
    }

    /// The current recent past W_t in frames.
    pub(super) fn window(&self) -> usize {
        self.window
    }

    /// The camera's step in frames, at least 1 and at most `cap` (1 before it is measured or
    /// when no fraction is given).
    pub(super) fn scale(&self, cap: f64) -> f64 {
        clamp_step(self.step, cap)
    }

    /// The measured step itself (`None` when no fraction is given or nothing was measured).
    #[cfg(test)]
    pub(super) fn step(&self) -> Option<f64> {
        self.step
    }

    /// Adds a new frame's cosines `c_1, c_2, …` with the frames before it (newest first) and
    /// updates the window: `⌈span · half-drop⌉` of the mean profile, clamped to `[floor, cap]`;
    /// with a `step` rule, also the camera's step, and the floor is then read in steps.
    #[cfg(test)]
    pub(super) fn observe(&mut self, cosines: Vec<f64>, span: f64, floor: usize, cap: usize) {
        self.observe_with(cosines, span, floor, cap, None);
    }

    /// Adds a new frame's cosines and updates the window as `observe` does, with the camera's
    /// step measured at fraction `step.0` of the lag-0 similarity and capped at `step.1`
    /// (`None`: no step, the floor in frames).
    pub(super) fn observe_with(
        &mut self,
        cosines: Vec<f64>,
        span: f64,
        floor: usize,
        cap: usize,
        step: Option<(f64, f64)>,
    ) {
        if cosines.len() >= 2 {
            let mean = cosines.iter().sum::<f64>() / cosines.len() as f64;
            // The oldest profile's vector, when it retires, holds the new one.
            let mut profile = match self.profiles.len() == HALF_DROP_MEMORY {
                true => {
                    self.origins.pop_front();
                    self.profiles.pop_front().unwrap_or_default()
                }
                false => Vec::new(),
            };
            profile.clear();
            profile.extend(cosines.iter().map(|c| c - mean));
            self.profiles.push_back(profile);
            self.origins.push_back(1.0 - mean);
        }
        self.cosines = cosines;
        let longest = self.profiles.iter().map(Vec::len).max().unwrap_or(0);
        let (sums, counts) = (&mut self.sums, &mut self.counts);
        sums.clear();
        sums.resize(longest, 0.0);
        counts.clear();
        counts.resize(longest, 0);
        for profile in &self.profiles {
            for (k, v) in profile.iter().enumerate() {
                sums[k] += v;
                counts[k] += 1;
            }
        }
        for (sum, &n) in sums.iter_mut().zip(counts.iter()) {
            *sum /= n as f64;
        }
        let floor = match step {
            Some((fraction, most)) => {
                let origin = match self.origins.is_empty() {
                    true => 0.0,
                    false => self.origins.iter().sum::<f64>() / self.origins.len() as f64,
                };
                let step = step_length(origin, sums, fraction);
                self.step = step;
                floor_in_steps(floor, clamp_step(step, most), cap)
            }
            None => floor,
        };
        self.window = match half_drop(sums) {
            Some(drop) => ((span * drop as f64).ceil() as usize).clamp(floor, cap.max(floor)),
            None => floor,
        };
    }
}

/// A measured step clamped to `[1, cap]` frames (1 when nothing was measured).
fn clamp_step(step: Option<f64>, cap: f64) -> f64 {
    step.map_or(1.0, |s| s.clamp(1.0, cap.max(1.0)))
}

/// `⌈floor · scale⌉` frames, at most `cap` (and never below `floor`'s own cap): a length of
/// `floor` camera steps of `scale` frames.
pub(super) fn floor_in_steps(floor: usize, scale: f64, cap: usize) -> usize {
    ((floor as f64 * scale).ceil() as usize).min(cap.max(floor))
}

/// The lag at which a mean similarity profile (`profile[k]` at lag k + 1, `origin` at lag 0)
/// first falls below `fraction · origin`, linearly interpolated between whole lags; the
/// profile's length when it never does (the whole past seen is one step), `None` when the
/// origin is not positive or nothing was measured.
pub(super) fn step_length(origin: f64, profile: &[f64], fraction: f64) -> Option<f64> {
    if !(origin.is_finite() && origin > 0.0) || profile.is_empty() {
        return None;
    }
    let target = fraction * origin;
    let mut before = origin;
    for (k, &value) in profile.iter().enumerate() {
        if value < target {
            return Some(k as f64 + (before - target) / (before - value));
        }
        before = value;
    }
    Some(profile.len() as f64)
}

/// The first lag k (1-based) at which `p_k < ½ p_1` in a mean similarity profile; `None`
/// when the profile is empty or the frames are no closer to their predecessors than to the
/// background; the profile's length when it never halves: the whole past seen is still
/// recent, as at the start of a run.
pub(super) fn half_drop(profile: &[f64]) -> Option<usize> {
    let first = *profile.first()?;
    if first.is_nan() || first <= 0.0 {
        return None;
    }
    match profile.iter().position(|p| *p < 0.5 * first) {
        Some(k) => Some(k + 1),
        None => Some(profile.len()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_drop_is_the_first_lag_below_half_way_to_the_background() {
        // Mean 0.5; c_1 − μ = 0.4; half of it 0.2: c_3 = 0.6 is the first below 0.7.
        let profile = [0.4, 0.3, 0.1, -0.2, -0.3, -0.3];
        assert_eq!(half_drop(&profile), Some(3));
    }

    #[test]
    fn a_slower_camera_gets_a_longer_window() {
        let decay =
            |rate: f64| -> Vec<f64> { (1..=300).map(|k| (-(k as f64) / rate).exp()).collect() };
        let (mut slow, mut fast) = (RecentPast::new(10), RecentPast::new(10));
        for _ in 0..50 {
            fast.observe(decay(4.0), 4.0, 10, 300);
            slow.observe(decay(20.0), 4.0, 10, 300);
        }
        // Five times slower: a window at least three times longer (the background's mean takes
        // a little of the longer profile).
        assert!(
            slow.window() >= 3 * fast.window(),
            "{} {}",
            slow.window(),
            fast.window()
        );
        assert!(fast.window() >= 10);
    }

    #[test]
    fn a_step_read_from_lag_zero_grows_with_repeated_frames() {
        // A camera whose views decay as e^(−k/3) against its own: the lag-0 value 1, lag k
        // e^(−k/3); repeating every frame r times repeats each lag's value r times.
        let profile: Vec<f64> = (1..=60).map(|k| (-(k as f64) / 3.0).exp()).collect();
        let once = step_length(1.0, &profile, 0.25).unwrap();
        for r in [2usize, 4] {
            let repeated: Vec<f64> = (1..=60 * r)
                .map(|j| (-((j / r) as f64) / 3.0).exp())
                .collect();
            let step = step_length(1.0, &repeated, 0.25).unwrap();
            // r times as long, up to the r − 1 lags of the repeats of the last lag above.
            let r = r as f64;
            assert!(
                step >= r * once - 1e-9 && step <= r * once + r - 1.0,
                "{once} {step}"
            );
        }
        assert_eq!(step_length(0.0, &profile, 0.5), None);
        assert_eq!(step_length(1.0, &[0.9, 0.8], 0.5), Some(2.0));
    }

    #[test]
    fn the_step_lengthens_the_floor_of_the_recent_past() {
        let decay: Vec<f64> = (1..=300)
            .map(|k| 0.5 + 0.5 * (-(k as f64) / 8.0).exp())
            .collect();
        let mut recent = RecentPast::new(10);
        for _ in 0..20 {
            recent.observe_with(decay.clone(), 0.5, 10, 300, Some((0.5, 8.0)));
        }
        let scale = recent.scale(8.0);
        assert!(
            recent.step().is_some_and(|s| s > 2.0),
            "{:?}",
            recent.step()
        );
        assert!(recent.window() >= (10.0 * scale).ceil() as usize);
        let mut frames = RecentPast::new(10);
        for _ in 0..20 {
            frames.observe(decay.clone(), 0.5, 10, 300);
        }
        assert_eq!(frames.window(), 10);
        assert_eq!(frames.scale(8.0), 1.0);
    }

    #[test]
    fn no_estimate_keeps_the_floor() {
        let mut recent = RecentPast::new(10);
        recent.observe(vec![0.5], 4.0, 10, 300);
        assert_eq!(recent.window(), 10);
    }
}
