//! The temporal exclusion of the recent past, on the detector's side: which frames are kept out
//! of the candidates now (a fixed W, the adaptive chain of still-connected pending frames, or
//! the measured recent past of [`super::recent`]) and the cosines the measurement reads from
//! the map.

use super::recent::floor_in_steps;
use super::{dot, Exclusion, LoopDetector, STEP_CAP};
use crate::engine::MapAccess;
use std::borrow::Cow;

impl LoopDetector {
    /// The frames kept out of the candidates now: W (⌈W·s⌉ in camera steps s), or the
    /// measured recent past under [`Exclusion::Measured`].
    pub(super) fn recent_window(&self) -> usize {
        match self.settings.exclusion {
            Exclusion::Measured => self.recent.window(),
            Exclusion::Fixed | Exclusion::Adaptive => match self.camera_step() {
                Some(scale) => {
                    floor_in_steps(self.settings.window, scale, self.settings.max_window)
                }
                None => self.settings.window,
            },
        }
    }

    /// The camera's step in frames now (`None` when [`super::LoopSettings::camera_step`] is
    /// off): at least 1, at most [`STEP_CAP`].
    pub(super) fn camera_step(&self) -> Option<f64> {
        (self.settings.camera_step > 0.0).then(|| self.recent.scale(STEP_CAP))
    }

    /// The stored descriptor of frame `frame` (a column of `map` or a pending frame).
    fn stored<'a>(&'a self, map: &'a impl MapAccess, frame: usize) -> Option<Cow<'a, [f64]>> {
        let index = frame.checked_sub(self.first_frame)?;
        let columns = map.cols();
        if index < columns {
            Some(map.column(index))
        } else {
            (self.pending.get(index - columns)).map(|p| Cow::Borrowed(p.as_slice()))
        }
    }

    /// Updates the measured recent past with frame `frame` (already stored): its cosines with
    /// the up to `max_window` frames before it, newest first (the columns of `map` among them
    /// asked for at once).
    pub(super) fn measure_recent_past(&mut self, map: &impl MapAccess, frame: usize) {
        if self.settings.exclusion != Exclusion::Measured && self.settings.camera_step == 0.0 {
            return;
        }
        let mut cosines = self.recent.take_cosines();
        let oldest = frame
            .saturating_sub(self.settings.max_window)
            .max(self.first_frame);
        let listed = &mut self.scratch.listed;
        listed.clear();
        listed.extend((oldest - self.first_frame)..(frame + 1 - self.first_frame).min(map.cols()));
        if !listed.is_empty() {
            map.prefetch(listed);
        }
        let Some(b) = self.stored(map, frame) else {
            return;
        };
        cosines.extend(
            (oldest..frame)
                .rev()
                .filter_map(|f| self.stored(map, f).map(|a| dot(&a, &b))),
        );
        let s = &self.settings;
        let (span, floor, cap) = (s.recent_span, s.window, s.max_window);
        let step = (s.camera_step > 0.0).then_some((s.camera_step, STEP_CAP));
        self.recent.observe_with(cosines, span, floor, cap, step);
    }

    /// The mean cosine `(1/m) Σⱼ aⱼᵀb` of a unit descriptor with the map of `m` columns
    /// (`None` while empty).
    pub(super) fn mean_cosine(&self, m: usize, b: &[f64]) -> Option<f64> {
        (m > 0).then(|| dot(&self.column_sum, b) / m as f64)
    }

    /// Adaptive exclusion: whether the oldest pending frame is still connected to the newest
    /// (normalised similarity ≥ `connect`), given the newest frame's cosine with the one before
    /// it and its mean cosine over the map.
    pub(super) fn still_connected(&self, previous: Option<f64>, background: Option<f64>) -> bool {
        if self.settings.exclusion == Exclusion::Fixed
            || self.pending.len() > self.settings.max_window
        {
            return false;
        }
        let (Some(previous), Some(background), Some(oldest), Some(newest)) = (
            previous,
            background,
            self.pending.front(),
            self.pending.back(),
        ) else {
            return false;
        };
        let scale = previous - background;
        scale > 0.0 && (dot(oldest, newest) - background) >= self.settings.connect * scale
    }
}
