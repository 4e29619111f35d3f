//! Saving and restoring an online detector: its state as a [`MapState`] (the map's columns,
//! the pending frames, the evidence history, the explained shares, the chain and the run's τ limits), and a
//! detector that continues from one exactly as if the run had not stopped.

use super::chain::Chain;
use super::detector::push_column;
use super::null::RunNull;
use super::recent::HALF_DROP_MEMORY;
use super::scoring::dilate;
use super::{LoopDetector, LoopError, LoopSettings, MapState};

impl LoopDetector {
    /// The map as plain data: every candidate column, the frames still inside the window, the
    /// sequence score's evidence history and the frame count, enough to continue after a
    /// restart exactly as if there had been none ([`LoopDetector::from_state`]). A detector
    /// whose map is held outside it ([`LoopDetector::map_is_outside`]) holds none of the
    /// map's columns: its state is not a map to save.
    pub fn state(&self) -> MapState {
        self.state_from(0)
    }

    /// [`LoopDetector::state`] with only the dictionary columns from `column` on: what changed
    /// since a save that held `column` columns (for append-only saves).
    pub fn state_from(&self, column: usize) -> MapState {
        let n = self.dictionary.rows();
        let start = (column * n).min(self.dictionary.as_slice().len());
        MapState {
            dimension: n,
            frames: self.frames,
            first_frame: self.first_frame,
            columns: self.dictionary.as_slice()[start..].to_vec(),
            pending: self.pending.iter().cloned().collect(),
            history: self.history.iter().cloned().collect(),
            explained: self.explained.iter().copied().collect(),
            chain: self.chain.state(),
            null_limits: self.null.limits().to_vec(),
            blocks: self.blocks_from(column),
        }
    }

    /// A detector that continues from `state`, with its evidence history (the last K entries
    /// of it when K changed), so a split run answers as an uninterrupted one.
    pub fn from_state(settings: LoopSettings, state: MapState) -> Result<Self, LoopError> {
        let mut detector = LoopDetector::new(settings, state.dimension)?;
        let n = state.dimension.max(1);
        let stored = state.columns.len() / n + state.pending.len();
        detector.check_restored_blocks(stored, state.blocks.len())?;
        let mut blocks = state.blocks.into_iter();
        for k in 0..state.columns.len() / n {
            if let Some(block) = blocks.next() {
                detector.check_restored_block(k, &block)?;
                detector.push_block(k, &block)?;
            }
        }
        for block in blocks {
            detector.check_restored_block(detector.block_ends.len(), &block)?;
            detector.pending_blocks.push_back(block);
        }
        let (map, sum) = (&mut detector.dictionary, &mut detector.column_sum);
        for (k, column) in state.columns.chunks(n).enumerate() {
            let norm = column.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() <= 1e-12 || norm == 0.0 || !norm.is_finite() {
                push_column(map, sum, k, column)?;
            } else {
                // A map written elsewhere with columns not quite unit: normalise them once.
                let unit: Vec<f64> = column.iter().map(|v| v / norm).collect();
                push_column(map, sum, k, &unit)?;
            }
        }
        for (k, descriptor) in state.pending.into_iter().enumerate() {
            if descriptor.len() != state.dimension {
                return Err(LoopError::DescriptorLength {
                    frame: k,
                    expected: state.dimension,
                    found: descriptor.len(),
                });
            }
            detector.pending.push_back(descriptor);
        }
        let columns = detector.dictionary.cols();
        let keep = state.history.len().min(detector.kept());
        for (k, evidence) in state.history.into_iter().rev().take(keep).rev().enumerate() {
            if evidence.len() > columns {
                return Err(LoopError::InvalidSetting {
                    name: "history",
                    value: format!("entry {k} of {} values", evidence.len()),
                    reason: "longer than the dictionary",
                });
            }
            let mut dilated = Vec::new();
            dilate(&evidence, detector.settings.slack, &mut dilated);
            detector.dilated.push_back(dilated);
            detector.history.push_back(evidence);
        }
        // A map older than format version 3 has no explained shares: its frames count as fully
        // explained (the stricter threshold) until they leave the history.
        let shares = state.explained.len();
        let scored = keep.min(detector.depth_cap());
        for k in 0..scored {
            let from_end = scored - k;
            let share = if from_end <= shares {
                state.explained[shares - from_end]
            } else {
                1.0
            };
            detector.explained.push_back(share);
        }
        detector.first_frame = state.first_frame;
        detector.frames = state.frames;
        detector.chain = Chain::from_state(&state.chain);
        detector.null = RunNull::from_limits(&state.null_limits);
        // The measured recent past reads only stored frames: replaying the last frames'
        // measurements restores it exactly.
        let replay = state
            .frames
            .saturating_sub(HALF_DROP_MEMORY)
            .max(state.first_frame);
        detector.with_own_map(|detector, map| {
            for frame in replay..state.frames {
                detector.measure_recent_past(map, frame);
            }
        });
        Ok(detector)
    }
}
