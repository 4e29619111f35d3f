//! Temporal consistency over the camera's own time scale: the chain of hypotheses that the
//! last frames pointed to, one step after another in one direction along the map.
//!
//! Each frame's hypothesis extends the chain when it lies at most [`CHAIN_STEP`] columns from
//! the previous frame's, on the same side as the chain's earlier steps (a step of 0 is a
//! camera slower than the map's), and the frame passed every test but τ (it has a τ limit).
//! Otherwise the chain restarts at this frame. A chain of at least `m + 1` frames, m the
//! required steps, whose hypothesis has moved along the map over them, lifts the frame's τ
//! limit to the smallest limit of those frames plus the bonus: a place seen consistently for a
//! stretch of the route as long as the camera's own similarity scale is accepted at a lower τ;
//! a look-alike that one line crosses is not, nor one a camera standing still keeps seeing.

use crate::datasets::map::ChainState;
use std::collections::VecDeque;

/// The largest step, in columns, between the hypotheses of two consecutive frames of a chain:
/// the sequence score's ±1 column of slack on both frames and one frame of speed change.
pub const CHAIN_STEP: usize = 3;

/// The live chain of a detector.
#[derive(Debug, Clone, Default)]
pub(super) struct Chain {
    last: Option<usize>,
    direction: i8,
    /// The chain's frames, oldest first: hypothesis and τ limit.
    links: VecDeque<(usize, f64)>,
}

impl Chain {
    /// The chain stored in a map.
    pub(super) fn from_state(state: &ChainState) -> Self {
        Chain {
            last: state.last,
            direction: state.direction.signum(),
            links: state
                .hypotheses
                .iter()
                .copied()
                .zip(state.limits.iter().copied())
                .collect(),
        }
    }

    /// The chain as plain data for a map.
    pub(super) fn state(&self) -> ChainState {
        ChainState {
            last: self.last,
            direction: self.direction,
            limits: self.links.iter().map(|l| l.1).collect(),
            hypotheses: self.links.iter().map(|l| l.0).collect(),
        }
    }

    /// Adds this frame's hypothesis (a frame index) and own τ limit, keeping at most `memory`
    /// frames, and returns the chained limit: the smallest of the last `steps + 1` limits plus
    /// `bonus` when the chain holds that many frames and its hypothesis moved over them.
    pub(super) fn extend(
        &mut self,
        hypothesis: Option<usize>,
        limit: Option<f64>,
        steps: usize,
        bonus: f64,
        memory: usize,
    ) -> Option<f64> {
        let step = match (hypothesis, self.last) {
            (Some(h), Some(p)) if h.abs_diff(p) <= CHAIN_STEP => {
                Some((h as i64 - p as i64).signum() as i8)
            }
            _ => None,
        };
        self.last = hypothesis;
        let (Some(hypothesis), Some(limit)) = (hypothesis, limit) else {
            self.restart();
            return None;
        };
        match step {
            Some(d) if d == 0 || self.direction == 0 || d == self.direction => {
                if self.direction == 0 {
                    self.direction = d;
                }
            }
            _ => self.restart(),
        }
        self.links.push_back((hypothesis, limit));
        while self.links.len() > memory.max(1) {
            self.links.pop_front();
        }
        let frames = steps + 1;
        let span = self.links.len().checked_sub(frames)?;
        let window = self.links.range(span..);
        let moved = self.links[span].0 != hypothesis;
        let lowest = window.map(|l| l.1).fold(f64::INFINITY, f64::min);
        moved.then_some(lowest + bonus)
    }

    fn restart(&mut self) {
        self.direction = 0;
        self.links.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_one_way_lifts_the_limit_by_the_bonus_over_its_weakest_frame() {
        let mut chain = Chain::default();
        let limits = [0.5, 0.48, 0.55, 0.52];
        let mut out = Vec::new();
        for (k, &l) in limits.iter().enumerate() {
            out.push(chain.extend(Some(10 + k), Some(l), 2, 0.15, 64));
        }
        assert_eq!(out[..2], [None, None]);
        assert!((out[2].unwrap() - 0.63).abs() < 1e-12);
        assert!((out[3].unwrap() - 0.63).abs() < 1e-12);
    }

    #[test]
    fn a_turn_a_jump_or_a_refused_frame_restarts_the_chain() {
        let mut chain = Chain::default();
        for h in [10, 11, 12] {
            chain.extend(Some(h), Some(0.5), 1, 0.1, 64);
        }
        // A step back after steps forwards: a new chain of one frame.
        assert_eq!(chain.extend(Some(11), Some(0.5), 1, 0.1, 64), None);
        assert!(chain.extend(Some(10), Some(0.5), 1, 0.1, 64).is_some());
        // A jump of more than CHAIN_STEP columns.
        assert_eq!(
            chain.extend(Some(10 + CHAIN_STEP + 1 + 10), Some(0.5), 1, 0.1, 64),
            None
        );
        // A frame without a limit (a test other than τ failed).
        assert_eq!(chain.extend(Some(22), None, 1, 0.1, 64), None);
        assert_eq!(chain.extend(Some(23), Some(0.5), 1, 0.1, 64), None);
    }

    #[test]
    fn a_chain_that_does_not_move_along_the_map_earns_nothing() {
        let mut chain = Chain::default();
        let out: Vec<_> = (0..6)
            .map(|_| chain.extend(Some(40), Some(0.5), 2, 0.15, 64))
            .collect();
        assert!(out.iter().all(Option::is_none), "{out:?}");
        // One step on, and the window of three frames has moved.
        assert!(chain.extend(Some(41), Some(0.5), 2, 0.15, 64).is_some());
    }

    #[test]
    fn the_state_round_trips() {
        let mut chain = Chain::default();
        for h in [3, 4, 4, 5] {
            chain.extend(Some(h), Some(0.4), 2, 0.1, 64);
        }
        let mut restored = Chain::from_state(&chain.state());
        assert_eq!(
            restored.extend(Some(6), Some(0.45), 2, 0.1, 64),
            chain.extend(Some(6), Some(0.45), 2, 0.1, 64)
        );
    }
}
