//! The online detector's life: creation, admission of frames into the map, and one frame at a
//! time, over its own map or over a map held outside it ([`LoopDetector::process_on`]: its columns on a cluster's workers, say).
//!
//! Every read of the map and every new column goes through [`GrowingMap`] (and so
//! [`crate::engine::MapAccess`]); the detector's own [`Dictionary`] is lent to each frame as
//! that map, so a frame over either map is the same code. Saving and restoring live in
//! [`super::state`], the exclusion of the recent past in [`super::exclusion`].

use super::chain::Chain;
use super::null::RunNull;
use super::recent::RecentPast;
use super::scoring::slopes;
use super::solve::Solving;
use super::{dot, Buffers, LoopDetector, LoopError, LoopRecord, LoopSettings, Scratch, STEP_CAP};
use crate::engine::{Dictionary, GrowingMap, Homotopy, MapAccess, Normalization};
use crate::tasks::{unit_descriptor, DescriptorFault};
use std::collections::VecDeque;

/// Norm below which a whitened vector counts as vanished (the frame is answered unwhitened).
const CENTRED_FLOOR: f64 = 1e-9;

/// Where a detector's map lives.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) enum MapPlace {
    /// In the detector's own dictionary.
    #[default]
    Own,
    /// Outside the detector ([`LoopDetector::process_on`]), holding this many columns, all the
    /// detector's.
    Outside(usize),
    /// Outside, and a frame failed part-way through its admission there: the map and the
    /// detector may disagree, so no frame is processed any more.
    Lost,
}

/// Appends a unit column to `map` and to the column sum `sum`.
pub(super) fn push_column(
    map: &mut impl GrowingMap,
    sum: &mut [f64],
    frame: usize,
    column: &[f64],
) -> Result<(), LoopError> {
    map.push(column)
        .map_err(|source| LoopError::BadDescriptor { frame, source })?;
    for (total, v) in sum.iter_mut().zip(column) {
        *total += v;
    }
    Ok(())
}

/// A refusal of what the detector cannot do with its map, naming the setting (or `map`).
fn refused(name: &'static str, value: String, reason: &'static str) -> LoopError {
    LoopError::InvalidSetting {
        name,
        value,
        reason,
    }
}

impl LoopDetector {
    /// A detector for descriptors of length `dimension`.
    pub fn new(settings: LoopSettings, dimension: usize) -> Result<Self, LoopError> {
        settings.validate()?;
        Ok(LoopDetector {
            // Descriptors enter already unit-norm (`unit_descriptor`) and are stored bit for bit,
            // so a detector restored from its map holds exactly the same columns.
            dictionary: Dictionary::new(dimension, Normalization::Require),
            column_sum: vec![0.0; dimension],
            first_frame: 0,
            pending: VecDeque::new(),
            atoms: Dictionary::new(dimension, Normalization::Require),
            block_ends: Vec::new(),
            pending_blocks: VecDeque::new(),
            solver: Homotopy::default(),
            frames: 0,
            similarity: Vec::new(),
            coefficients: Vec::new(),
            history: VecDeque::new(),
            explained: VecDeque::new(),
            dilated: VecDeque::new(),
            slopes: slopes(settings.max_slope, settings.backward),
            lengths: settings.lengths(),
            scratch: Scratch::default(),
            recent: RecentPast::new(settings.window),
            chain: Chain::default(),
            null: RunNull::default(),
            place: MapPlace::Own,
            settings,
        })
    }

    /// Its settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// Frames of evidence the sequence score reads: its longest length.
    pub(super) fn depth(&self) -> usize {
        self.lengths
            .last()
            .copied()
            .unwrap_or(self.settings.sequence)
    }

    /// Frames of evidence the sequence score may read: its longest length, in the largest
    /// camera step ([`STEP_CAP`]) when [`LoopSettings::camera_step`] is on.
    pub(super) fn depth_cap(&self) -> usize {
        match self.settings.camera_step > 0.0 {
            true => self
                .settings
                .lengths_in_steps(STEP_CAP)
                .last()
                .copied()
                .unwrap_or(self.settings.sequence),
            false => self.depth(),
        }
    }

    /// Frames of evidence kept: the depth's cap, and one more when the consistency test reads
    /// the K frames before the current one.
    pub(super) fn kept(&self) -> usize {
        self.depth_cap() + usize::from(self.settings.consistent)
    }

    /// Reads the sequence lengths in the camera step `step` a frame is decided with (`None`:
    /// in frames, as the settings give them).
    pub(super) fn set_lengths(&mut self, step: Option<f64>) {
        if self.settings.camera_step > 0.0 {
            self.lengths = self.settings.lengths_in_steps(step.unwrap_or(1.0));
        }
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The dictionary of candidate frames (empty when the map is held outside the detector).
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// Whether the detector's map is held outside it ([`LoopDetector::process_on`]).
    pub fn map_is_outside(&self) -> bool {
        self.place != MapPlace::Own
    }

    /// Processes the next frame's descriptor and returns its record.
    pub fn process(&mut self, descriptor: &[f64]) -> Result<LoopRecord, LoopError> {
        self.own_map()?;
        self.check_blocks(false)?;
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        self.with_own_map(|detector, map| detector.process_over(map, frame, unit))
    }

    /// [`LoopDetector::process`] over `map`, a map held outside the detector (its columns on a
    /// cluster's workers, say), which the detector solves over and grows with the frames that
    /// leave its window: the records [`LoopDetector::process`] gives, when `map` answers as
    /// the detector's own map would. `map` must start empty (or hold exactly the columns this
    /// detector put there) and take columns as they are given (unit norm required, not
    /// rescaled). Refused: a detector whose own map holds columns, a map of another
    /// length or size, and `center` (whitening rebuilds a copy of the whole map each frame).
    /// A map that fails to answer ([`GrowingMap::failed`]) or to take a frame's columns leaves
    /// the detector refusing frames: its state and the map's may no longer agree.
    pub fn process_on<M: GrowingMap>(
        &mut self,
        map: &mut M,
        descriptor: &[f64],
    ) -> Result<LoopRecord, LoopError> {
        self.check_outside(map)?;
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        self.place = MapPlace::Lost;
        let record = self.query_with(map, frame, &unit, Some(self.recent_window()))?;
        self.admit(map, frame, unit)?;
        if map.failed() {
            let reason = "the map failed to answer while the frame was processed; the detector \
                          refuses further frames";
            return Err(refused("map", "failed".into(), reason));
        }
        self.place = MapPlace::Outside(map.cols());
        self.frames += 1;
        Ok(record)
    }

    /// One frame over the detector's own map: its record, then its admission to the window
    /// (and the map).
    fn process_over(
        &mut self,
        map: &mut Dictionary,
        frame: usize,
        unit: Vec<f64>,
    ) -> Result<LoopRecord, LoopError> {
        let record = self.query_with(map, frame, &unit, Some(self.recent_window()))?;
        self.admit(map, frame, unit)?;
        self.frames += 1;
        Ok(record)
    }

    /// Refuses a frame over an outside map the detector cannot answer on as over its own.
    fn check_outside(&self, map: &dyn MapAccess) -> Result<(), LoopError> {
        let expected = match self.place {
            MapPlace::Own if !self.dictionary.is_empty() => {
                let value = format!("{} columns of its own", self.dictionary.cols());
                let reason = "the detector already holds its own map; an outside map must hold \
                              every column";
                return Err(refused("map", value, reason));
            }
            MapPlace::Own => 0,
            MapPlace::Outside(columns) => columns,
            MapPlace::Lost => {
                let reason = "an earlier frame failed part-way on the outside map, so the \
                              detector and its map may disagree";
                return Err(refused("map", "lost".into(), reason));
            }
        };
        if self.has_blocks() {
            let reason = "a map held outside the detector (on shards) holds one column per \
                          frame: blocks of atoms need the detector's own map";
            return Err(refused("atoms", self.settings.atoms.to_string(), reason));
        }
        if self.settings.center {
            let reason = "whitening needs the whole map's mean column and a whitened copy of \
                          every column each frame, which a map held outside the detector \
                          (on shards) does not offer";
            return Err(refused("center", "true".into(), reason));
        }
        if map.rows() != self.dictionary.rows() {
            let value = format!("columns of {} values", map.rows());
            let reason = "the map's columns are not the detector's descriptor length";
            return Err(refused("map", value, reason));
        }
        if map.cols() != expected {
            let value = format!("{} columns, the detector put {expected} there", map.cols());
            let reason = "an outside map must start empty and grow with this detector's \
                          frames alone";
            return Err(refused("map", value, reason));
        }
        Ok(())
    }

    /// Refuses an own-map call on a detector whose map is held outside it.
    pub(super) fn own_map(&self) -> Result<(), LoopError> {
        match self.place {
            MapPlace::Own => Ok(()),
            MapPlace::Outside(_) | MapPlace::Lost => {
                let reason = "the detector's map is held outside it: its frames go through \
                              process_on";
                Err(refused("map", "outside".into(), reason))
            }
        }
    }

    /// Runs `f` with the detector's own dictionary lent to it as the map (taken out of the
    /// detector for the call, so `f` may change both).
    pub(super) fn with_own_map<T>(&mut self, f: impl FnOnce(&mut Self, &mut Dictionary) -> T) -> T {
        let mut dictionary = std::mem::take(&mut self.dictionary);
        let answer = f(self, &mut dictionary);
        self.dictionary = dictionary;
        answer
    }

    /// Puts a frame just processed into the pending window and moves the frames that left it
    /// (and are no longer connected to the present) into `map`.
    pub(super) fn admit<M: GrowingMap>(
        &mut self,
        map: &mut M,
        frame: usize,
        unit: Vec<f64>,
    ) -> Result<(), LoopError> {
        let previous = self.pending.back().map(|p| dot(p, &unit));
        let background = self.mean_cosine(map.cols(), &unit);
        self.pending.push_back(unit);
        self.measure_recent_past(map, frame);
        while self.pending.len() > self.recent_window() {
            if self.still_connected(previous, background) {
                break;
            }
            let Some(oldest) = self.pending.front() else {
                break;
            };
            push_column(map, &mut self.column_sum, frame, oldest)?;
            self.pending.pop_front();
            if let Some(block) = self.pending_blocks.pop_front() {
                self.push_block(frame, &block)?;
            }
        }
        Ok(())
    }

    /// Evidence `v_i(j)` the last processed frame left for each dictionary column (empty before
    /// the dictionary holds a column).
    pub fn evidence(&self) -> &[f64] {
        self.history.back().map_or(&[], Vec::as_slice)
    }

    /// Cosines `aⱼᵀb` of the last processed frame with each dictionary column (with blocks of
    /// atoms, each frame's best atom).
    pub fn cosines(&self) -> &[f64] {
        &self.similarity
    }

    /// Signed normalised coefficients `x̂_j` of the last ℓ1 solve, one per dictionary column
    /// (with blocks of atoms, each frame's block summed; empty for the nearest-neighbour
    /// method).
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// Frames currently kept out of the candidates (W, or more under adaptive exclusion).
    pub fn excluded(&self) -> usize {
        self.pending.len()
    }

    /// Adds a frame straight to the dictionary (a reference map), bypassing the window.
    pub fn insert_reference(&mut self, descriptor: &[f64]) -> Result<(), LoopError> {
        self.own_map()?;
        self.check_blocks(false)?;
        let frame = self.dictionary.cols();
        let unit = self.unit_descriptor(frame, descriptor)?;
        push_column(&mut self.dictionary, &mut self.column_sum, frame, &unit)
    }

    /// Scores one frame against the current dictionary without adding it to the map.
    pub fn locate(&mut self, descriptor: &[f64]) -> Result<LoopRecord, LoopError> {
        self.own_map()?;
        let frame = self.frames;
        let unit = self.unit_descriptor(frame, descriptor)?;
        let record =
            self.with_own_map(|detector, map| detector.query_with(map, frame, &unit, None))?;
        self.frames += 1;
        Ok(record)
    }

    /// Solves (or matches) one unit descriptor against `map` and scores its candidates, reusing
    /// the last frame's cosine and coefficient vectors and the evidence slot about to retire;
    /// `recent` is the recent past no hypothesis may lie in (`None`: the frame is not in the
    /// map's run).
    pub(super) fn query_with<M: MapAccess>(
        &mut self,
        map: &M,
        frame: usize,
        b: &[f64],
        recent: Option<usize>,
    ) -> Result<LoopRecord, LoopError> {
        if self.settings.center {
            if map.cols() < 2 {
                // One column minus the mean of one column is nothing: no candidate yet.
                let empty = Dictionary::new(map.rows(), Normalization::Normalize);
                return self.query_on(frame, &empty, b, recent);
            }
            if let Some((centred, query)) = self.centred(map, b) {
                return self.query_on(frame, &centred, &query, recent);
            }
        }
        let buffers = self.buffers();
        let solving = Solving {
            settings: &self.settings,
            first_frame: self.first_frame,
            blocks: self.has_blocks().then_some(self.block_ends.as_slice()),
        };
        let map: &dyn MapAccess = match solving.blocks {
            Some(_) => &self.atoms,
            None => map,
        };
        let mut answer = solving.answer(map, &mut self.solver, frame, b, buffers)?;
        answer.record.recent_past = recent;
        answer.record.camera_step = recent.and(self.camera_step());
        Ok(self.score(answer))
    }

    /// The map and the unit query `b` whitened against the map's mean column `μ`: each column
    /// `aⱼ − μ` and the query `b − μ`, renormalised. `None` when the map has fewer than two
    /// columns or a centred vector vanishes (a column or the query equal to the mean), where
    /// the frame is answered on the raw map (a map of one column gives no candidate).
    pub(super) fn centred(
        &self,
        map: &impl MapAccess,
        b: &[f64],
    ) -> Option<(Dictionary, Vec<f64>)> {
        let m = map.cols();
        if m < 2 {
            return None;
        }
        let n = map.rows();
        let mean: Vec<f64> = self.column_sum.iter().map(|v| v / m as f64).collect();
        let mut centred = Dictionary::with_capacity(n, m, Normalization::Normalize);
        let mut column = vec![0.0; n];
        for j in 0..m {
            for ((c, a), mu) in column.iter_mut().zip(map.column(j).iter()).zip(&mean) {
                *c = a - mu;
            }
            if dot(&column, &column).sqrt() <= CENTRED_FLOOR {
                return None;
            }
            centred.push(&column).ok()?;
        }
        let mut query: Vec<f64> = b.iter().zip(&mean).map(|(v, mu)| v - mu).collect();
        let norm = dot(&query, &query).sqrt();
        if norm <= CENTRED_FLOOR {
            return None;
        }
        query.iter_mut().for_each(|v| *v /= norm);
        Some((centred, query))
    }

    /// [`LoopDetector::query`] on a map built for this frame alone (the whitened one): the
    /// solver starts without the last frame's hints, as the columns are not the same.
    pub(super) fn query_on(
        &mut self,
        frame: usize,
        map: &Dictionary,
        b: &[f64],
        recent: Option<usize>,
    ) -> Result<LoopRecord, LoopError> {
        let buffers = self.buffers();
        let solving = Solving {
            settings: &self.settings,
            first_frame: self.first_frame,
            blocks: None,
        };
        self.solver.forget_hints();
        let answer = solving.answer(map, &mut self.solver, frame, b, buffers);
        self.solver.forget_hints();
        let mut answer = answer?;
        answer.record.recent_past = recent;
        answer.record.camera_step = recent.and(self.camera_step());
        Ok(self.score(answer))
    }

    /// The last frame's cosine and coefficient vectors and the evidence slot about to retire,
    /// for the next frame's answer to refill.
    fn buffers(&mut self) -> Buffers {
        Buffers {
            similarity: std::mem::take(&mut self.similarity),
            evidence: self.history_slot(),
            coefficients: std::mem::take(&mut self.coefficients),
        }
    }

    /// The evidence vector of the oldest history entry when it is about to retire (else a
    /// new one).
    pub(super) fn history_slot(&mut self) -> Vec<f64> {
        if self.history.len() >= self.kept() {
            self.history.pop_front().unwrap_or_default()
        } else {
            Vec::new()
        }
    }

    pub(super) fn unit_descriptor(
        &self,
        frame: usize,
        descriptor: &[f64],
    ) -> Result<Vec<f64>, LoopError> {
        unit_descriptor(descriptor, self.dictionary.rows()).map_err(|fault| match fault {
            DescriptorFault::Length { expected, found } => LoopError::DescriptorLength {
                frame,
                expected,
                found,
            },
            DescriptorFault::Invalid(source) => LoopError::BadDescriptor { frame, source },
            DescriptorFault::ZeroNorm => LoopError::ZeroNormDescriptor { frame },
        })
    }
}
