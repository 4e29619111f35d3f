//! τ read from the run's own null: the τ limits of the frames decided so far. Most frames of a
//! run are no revisit, so the median of their limits is where chance hypotheses lie on this
//! sequence with this descriptor; τ sits [`LoopSettings::null_offset`] above it, never above
//! the configured τ and never below [`LoopSettings::tau_floor`]
//! (docs/decisions/23-loop-null-tau.md; opt-in, off by default).

use super::LoopSettings;

/// Limits the run must have seen before its median is read; until then τ is the configured τ.
pub const NULL_WARMUP: usize = 20;

/// The τ limits of the run so far, in arrival order and sorted.
#[derive(Debug, Clone, Default)]
pub(super) struct RunNull {
    arrived: Vec<f64>,
    sorted: Vec<f64>,
}

impl RunNull {
    /// A null holding `limits` (a restored map's, in arrival order).
    pub(super) fn from_limits(limits: &[f64]) -> Self {
        let mut null = RunNull::default();
        for &limit in limits {
            null.push(limit);
        }
        null
    }

    /// Whether the settings let τ follow the run (`tau_floor` below τ).
    pub(super) fn active(settings: &LoopSettings) -> bool {
        settings.tau_floor < settings.tau
    }

    /// The τ the next frame is compared with: `clamp(median + null_offset, tau_floor, τ)` once
    /// [`NULL_WARMUP`] limits have arrived, else τ.
    pub(super) fn tau(&self, settings: &LoopSettings) -> f64 {
        let n = self.sorted.len();
        if !Self::active(settings) || n < NULL_WARMUP {
            return settings.tau;
        }
        let median = self.sorted[n / 2];
        (median + settings.null_offset).clamp(settings.tau_floor, settings.tau)
    }

    /// Adds one frame's τ limit.
    pub(super) fn push(&mut self, limit: f64) {
        let at = self.sorted.partition_point(|&v| v < limit);
        self.sorted.insert(at, limit);
        self.arrived.push(limit);
    }

    /// The limits in arrival order (what a map stores).
    pub(super) fn limits(&self) -> &[f64] {
        &self.arrived
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> LoopSettings {
        LoopSettings {
            tau_floor: super::super::NULL_TAU_FLOOR,
            ..LoopSettings::default()
        }
    }

    #[test]
    fn tau_is_the_configured_one_until_the_warm_up_is_over() {
        let mut null = RunNull::default();
        for _ in 0..NULL_WARMUP - 1 {
            null.push(0.1);
        }
        assert_eq!(null.tau(&settings()), settings().tau);
        null.push(0.1);
        assert_eq!(null.tau(&settings()), settings().tau_floor);
    }

    #[test]
    fn tau_is_the_median_plus_the_offset_between_the_floor_and_tau() {
        let s = settings();
        let mut null = RunNull::default();
        for k in 0..41 {
            null.push(0.3 + 0.002 * f64::from(k % 41));
        }
        let expected = 0.34 + s.null_offset;
        assert!((null.tau(&s) - expected).abs() < 1e-12);
        let high = RunNull::from_limits(&[0.9; 30]);
        assert_eq!(high.tau(&s), s.tau);
    }

    #[test]
    fn a_floor_at_or_above_tau_keeps_tau_fixed() {
        let s = LoopSettings {
            tau_floor: 0.6,
            ..settings()
        };
        let null = RunNull::from_limits(&[0.0; 50]);
        assert_eq!(null.tau(&s), s.tau);
        assert!(!RunNull::active(&s));
        assert!(!RunNull::active(&LoopSettings::default()));
    }
}
