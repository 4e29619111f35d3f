//! τ read from the run's own null: the τ limits of the earlier frames that passed every test
//! that does not read τ (map support, score floor, recent past, consistency). Their median is
//! where this sequence's hypotheses lie with this descriptor, revisits and look-alikes alike; τ
//! sits [`LoopSettings::null_offset`] above it, never above the configured τ and never below
//! [`LoopSettings::tau_floor`] (docs/decisions/23-loop-null-tau.md, 23-loop-null-warmup.md;
//! opt-in, off by default).

use super::LoopSettings;
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

/// Limits the run must have seen before its median is read; until then τ is the configured τ
/// (50, W1 of docs/decisions/23-loop-null-warmup.md: 20 let early false loops in).
pub const NULL_WARMUP: usize = 50;

/// A limit ordered by [`f64::total_cmp`] (limits are finite), for the heaps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Limit(f64);

impl Eq for Limit {}

impl PartialOrd for Limit {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Limit {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The τ limits of the run so far, in arrival order, and split at their median: `lower` holds
/// the ⌊n/2⌋ smallest, `upper` the rest, so the median (the value at index ⌊n/2⌋ of the sorted
/// limits) is `upper`'s least; O(log n) a frame.
#[derive(Debug, Clone, Default)]
pub(super) struct RunNull {
    arrived: Vec<f64>,
    lower: BinaryHeap<Limit>,
    upper: BinaryHeap<Reverse<Limit>>,
}

impl RunNull {
    /// A null holding `limits` (a restored map's, in arrival order).
    pub(super) fn from_limits(limits: &[f64]) -> Self {
        let mut sorted: Vec<Limit> = limits.iter().map(|&v| Limit(v)).collect();
        sorted.sort();
        let upper = sorted.split_off(sorted.len() / 2);
        RunNull {
            arrived: limits.to_vec(),
            lower: sorted.into_iter().collect(),
            upper: upper.into_iter().map(Reverse).collect(),
        }
    }

    /// Whether the settings let τ follow the run (`tau_floor` below τ).
    pub(super) fn active(settings: &LoopSettings) -> bool {
        settings.tau_floor < settings.tau
    }

    /// The τ the next frame is compared with: `clamp(median + null_offset, tau_floor, τ)` once
    /// [`NULL_WARMUP`] limits have arrived, else τ.
    pub(super) fn tau(&self, settings: &LoopSettings) -> f64 {
        match self.upper.peek() {
            Some(Reverse(Limit(median)))
                if Self::active(settings) && self.arrived.len() >= NULL_WARMUP =>
            {
                (median + settings.null_offset).clamp(settings.tau_floor, settings.tau)
            }
            _ => settings.tau,
        }
    }

    /// Adds one frame's τ limit.
    pub(super) fn push(&mut self, limit: f64) {
        self.arrived.push(limit);
        match self.lower.peek() {
            Some(&top) if Limit(limit) < top => self.lower.push(Limit(limit)),
            _ => self.upper.push(Reverse(Limit(limit))),
        }
        // Rebalance: `upper` holds ⌈n/2⌉.
        if self.upper.len() > self.lower.len() + 1 {
            if let Some(Reverse(v)) = self.upper.pop() {
                self.lower.push(v);
            }
        } else if self.lower.len() > self.upper.len() {
            if let Some(v) = self.lower.pop() {
                self.upper.push(Reverse(v));
            }
        }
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
        let count = NULL_WARMUP | 1;
        for k in (0..count).rev() {
            null.push(0.3 + 0.002 * k as f64);
        }
        let expected = 0.3 + 0.002 * (count / 2) as f64 + s.null_offset;
        assert!((null.tau(&s) - expected).abs() < 1e-12);
        let high = RunNull::from_limits(&[0.9; NULL_WARMUP]);
        assert_eq!(high.tau(&s), s.tau);
    }

    #[test]
    fn the_median_is_the_sorted_limits_middle_however_they_arrive() {
        let s = LoopSettings {
            null_offset: 0.0,
            tau_floor: 0.0,
            tau: 1.0,
            ..settings()
        };
        let limits: Vec<f64> = (0..301)
            .map(|k| f64::from((k * 37) % 101) / 100.0)
            .collect();
        let mut null = RunNull::default();
        for (k, &limit) in limits.iter().enumerate() {
            null.push(limit);
            let count = k + 1;
            let mut sorted = limits[..count].to_vec();
            sorted.sort_by(f64::total_cmp);
            if count >= NULL_WARMUP {
                assert_eq!(null.tau(&s), sorted[count / 2], "after {count} limits");
            }
            let restored = RunNull::from_limits(&limits[..count]);
            assert_eq!(restored.tau(&s), null.tau(&s), "restored after {count}");
        }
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
