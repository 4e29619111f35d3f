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

use std::collections::VecDeque;

/// Frames whose similarity profiles the measurement averages (the window follows a change of
/// speed within them).
pub const HALF_DROP_MEMORY: usize = 200;

/// The similarity profiles of the last frames and the window they give.
#[derive(Debug, Clone, Default)]
pub(super) struct RecentPast {
    /// `c_k − μ` for k = 1, 2, … of each of the last frames, oldest first.
    profiles: VecDeque<Vec<f64>>,
    window: usize,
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
    /// [`RecentPast::observe`].
    pub(super) fn take_cosines(&mut self) -> Vec<f64> {
        let mut cosines = std::mem::take(&mut self.cosines);
        cosines.clear();
        cosines
    }

    /// The current recent past W_t in frames.
    pub(super) fn window(&self) -> usize {
        self.window
    }

    /// Adds a new frame's cosines `c_1, c_2, …` with the frames before it (newest first) and
    /// updates the window: `⌈span · half-drop⌉` of the mean profile, clamped to `[floor, cap]`.
    pub(super) fn observe(&mut self, cosines: Vec<f64>, span: f64, floor: usize, cap: usize) {
        if cosines.len() >= 2 {
            let mean = cosines.iter().sum::<f64>() / cosines.len() as f64;
            // The oldest profile's vector, when it retires, holds the new one.
            let mut profile = match self.profiles.len() == HALF_DROP_MEMORY {
                true => self.profiles.pop_front().unwrap_or_default(),
                false => Vec::new(),
            };
            profile.clear();
            profile.extend(cosines.iter().map(|c| c - mean));
            self.profiles.push_back(profile);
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
        self.window = match half_drop(sums) {
            Some(drop) => ((span * drop as f64).ceil() as usize).clamp(floor, cap.max(floor)),
            None => floor,
        };
    }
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
    fn no_estimate_keeps_the_floor() {
        let mut recent = RecentPast::new(10);
        recent.observe(vec![0.5], 4.0, 10, 300);
        assert_eq!(recent.window(), 10);
    }
}
