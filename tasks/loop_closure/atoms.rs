//! Places as blocks of atoms ([`super::LoopSettings::atoms`]): frame f enters the map as the
//! columns `A_f` (its atoms, e.g. shifted crops of its image, [`AtomSpec`]), the query stays
//! the whole frame b, the lasso is solved over `D = [A_{f₀} … A_{f_m} I]`, and each frame's
//! evidence is read from its block as `match --atoms` reads a place:
//! `v(f) = (1 − ‖e‖₁/‖α‖₁)·Σ_{j∈A_f} |x̂_j|` for the ℓ1 method and
//! `v(f) = max(0, max_{j∈A_f} bᵀa_j)` for the baseline (the frame's cosine is its block's best).
//! From there on the detector reads one value per frame, as with one atom. The whole frame is
//! also kept, one column per frame, for what reads frames rather than evidence (the recent
//! past's cosines, the map's mean cosine).

use super::solve::Solving;
use super::{FrameAnswer, LoopDetector, LoopError, LoopRecord, Method};
use crate::features::AtomSpec;
use std::ops::Range;

/// A refusal naming the `atoms` setting.
fn refused(value: String, reason: &'static str) -> LoopError {
    LoopError::InvalidSetting {
        name: "atoms",
        value,
        reason,
    }
}

/// The blocks whose ends (atom counts after each block) are `ends`.
fn ranges(ends: &[usize]) -> Vec<Range<usize>> {
    let mut start = 0;
    ends.iter()
        .map(|&end| {
            let block = start..end;
            start = end;
            block
        })
        .collect()
}

impl Solving<'_> {
    /// Turns an answer over the atoms of the map into one over its frames: evidence and
    /// signed coefficients summed per block, cosines the block's best, and the scores and the
    /// sparsity pattern read per frame.
    pub(super) fn fold_blocks(&self, ends: &[usize], answer: &mut FrameAnswer) {
        let frames = ends.partition_point(|&end| end <= answer.similarity.len());
        let ends = &ends[..frames];
        fold_in_place(&mut answer.similarity, ends, |block| {
            block.iter().fold(f64::NEG_INFINITY, |a, &c| a.max(c))
        });
        answer.record.dictionary_size = frames;
        let best = |values: &[f64]| values.iter().copied().fold(0.0, f64::max);
        match self.settings.method {
            Method::Nn => {
                answer.evidence.clear();
                (answer.evidence).extend(answer.similarity.iter().map(|c| c.max(0.0)));
                answer.record.scores.coefficient = best(&answer.evidence);
                answer.record.scores.explained = best(&answer.evidence);
            }
            Method::L1 => {
                if answer.coefficients.is_empty() {
                    return; // an empty map: no solve
                }
                let threshold = self.settings.pattern_threshold;
                let (mut top, mut start) = (0.0f64, 0);
                answer.record.pattern.clear();
                for (k, &end) in ends.iter().enumerate() {
                    let block = &answer.coefficients[start..end];
                    let magnitude: f64 = block.iter().map(|x| x.abs()).sum();
                    top = top.max(magnitude);
                    if magnitude > threshold {
                        answer
                            .record
                            .pattern
                            .push((self.first_frame + k, magnitude));
                    }
                    start = end;
                }
                answer.record.scores.coefficient = top;
                fold_in_place(&mut answer.evidence, ends, |block| block.iter().sum());
                fold_in_place(&mut answer.coefficients, ends, |block| block.iter().sum());
                answer.record.scores.explained = best(&answer.evidence);
            }
        }
    }
}

/// Replaces `values` (one per atom) by one value per block, `read` of the block's atoms; the
/// blocks end at `ends` and are contiguous, so block k's value goes where no unread atom is.
fn fold_in_place(values: &mut Vec<f64>, ends: &[usize], read: impl Fn(&[f64]) -> f64) {
    let mut start = 0;
    for (k, &end) in ends.iter().enumerate() {
        values[k] = read(&values[start..end]);
        start = end;
    }
    values.truncate(ends.len());
}

impl LoopDetector {
    /// Whether frames enter the map as blocks of atoms ([`super::LoopSettings::atoms`]).
    pub fn has_blocks(&self) -> bool {
        self.settings.atoms != AtomSpec::One
    }

    /// Atom columns of the map (its frame columns with one atom per place).
    pub fn atom_columns(&self) -> usize {
        match self.has_blocks() {
            true => self.atoms.cols(),
            false => self.dictionary.cols(),
        }
    }

    /// Refuses a call that gives atoms (`given`) to a detector of one atom per frame, or none
    /// to one of blocks.
    pub(super) fn check_blocks(&self, given: bool) -> Result<(), LoopError> {
        match (self.has_blocks(), given) {
            (true, false) => Err(refused(
                self.settings.atoms.to_string(),
                "each frame enters the map as a block of atoms: give its atoms \
                 (process_block / process_batch_blocks)",
            )),
            (false, true) => Err(refused(
                "one".into(),
                "one atom per frame: frames go through process / process_batch",
            )),
            _ => Ok(()),
        }
    }

    /// Processes the next frame: `descriptor` is the whole frame (the query, and what the
    /// recent past reads), `atoms` its block (each of the descriptor's length, at least one).
    pub fn process_block(
        &mut self,
        descriptor: &[f64],
        atoms: &[Vec<f64>],
    ) -> Result<LoopRecord, LoopError> {
        self.own_map()?;
        self.check_blocks(true)?;
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        let block = self.unit_block(frame, atoms)?;
        self.with_own_map(|detector, map| {
            let recent = Some(detector.recent_window());
            let record = detector.query_with(map, frame, &unit, recent)?;
            detector.pending_blocks.push_back(block);
            detector.admit(map, frame, unit)?;
            detector.frames += 1;
            Ok(record)
        })
    }

    /// [`LoopDetector::process_batch`] for frames with their blocks of atoms (one block per
    /// descriptor): exactly the records of [`LoopDetector::process_block`] on each in turn.
    pub fn process_batch_blocks(
        &mut self,
        descriptors: &[Vec<f64>],
        blocks: &[Vec<Vec<f64>>],
        done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.check_blocks(true)?;
        if blocks.len() != descriptors.len() {
            let value = format!("{} blocks for {} frames", blocks.len(), descriptors.len());
            return Err(refused(value, "one block of atoms per frame"));
        }
        self.pipeline(descriptors, Some(blocks), true, done)
    }

    /// The unit atoms of frame `frame`'s block (none is refused).
    pub(super) fn unit_block(
        &self,
        frame: usize,
        atoms: &[Vec<f64>],
    ) -> Result<Vec<Vec<f64>>, LoopError> {
        if atoms.is_empty() {
            let value = format!("frame {frame}: no atoms");
            return Err(refused(value, "a frame's block needs at least one atom"));
        }
        atoms
            .iter()
            .map(|atom| self.unit_descriptor(frame, atom))
            .collect()
    }

    /// Checks a block read back from a map (stored unit, kept bit for bit): at least one atom,
    /// each of the map's length.
    pub(super) fn check_restored_block(
        &self,
        frame: usize,
        block: &[Vec<f64>],
    ) -> Result<(), LoopError> {
        if block.is_empty() {
            let value = format!("stored frame {frame}: no atoms");
            return Err(refused(value, "a frame's block needs at least one atom"));
        }
        let expected = self.dictionary.rows();
        match block.iter().find(|atom| atom.len() != expected) {
            Some(atom) => Err(LoopError::DescriptorLength {
                frame,
                expected,
                found: atom.len(),
            }),
            None => Ok(()),
        }
    }

    /// Appends a frame's block to the map of atoms.
    pub(super) fn push_block(&mut self, frame: usize, block: &[Vec<f64>]) -> Result<(), LoopError> {
        for atom in block {
            self.atoms
                .push(atom)
                .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        }
        self.block_ends.push(self.atoms.cols());
        Ok(())
    }

    /// The blocks of the map's frames from column `column` on, then of the pending frames (empty
    /// with one atom per frame): what a map file stores of the atoms.
    pub(super) fn blocks_from(&self, column: usize) -> Vec<Vec<Vec<f64>>> {
        if !self.has_blocks() {
            return Vec::new();
        }
        let mut blocks: Vec<Vec<Vec<f64>>> = ranges(&self.block_ends)
            .into_iter()
            .skip(column)
            .map(|block| block.map(|j| self.atoms.column(j).to_vec()).collect())
            .collect();
        blocks.extend(self.pending_blocks.iter().cloned());
        blocks
    }

    /// Checks a restored map's blocks against the setting: `stored` frames, `blocks` of them.
    pub(super) fn check_restored_blocks(
        &self,
        stored: usize,
        blocks: usize,
    ) -> Result<(), LoopError> {
        match self.has_blocks() {
            true if blocks != stored => Err(refused(
                format!(
                    "{} ({blocks} blocks for {stored} stored frames)",
                    self.settings.atoms
                ),
                "the map holds one atom per frame: continue it with atoms = one",
            )),
            false if blocks > 0 => Err(refused(
                "one".into(),
                "the map holds blocks of atoms: continue it with the atoms it was built with",
            )),
            _ => Ok(()),
        }
    }
}
