//! One frame's solve (or cosine match) against the map as it saw it: its evidence, before the
//! sequence score. It reads the detector and changes nothing, so frames solve in parallel.

use super::{
    Buffers, FrameAnswer, LambdaRule, LoopError, LoopRecord, LoopSettings, Method, Scores,
};
use crate::engine::{Dictionary, Formulation, Homotopy, MapAccess, Status};
use rayon::prelude::*;

/// Frames solved by one solver in a row: the solver's working-set hints carry over from frame
/// to frame within a chunk and are forgotten at every frame number that is a multiple of it,
/// so frames solved chunk by chunk in parallel ([`super::LoopDetector::process_batch`],
/// [`super::LoopDetector::locate_batch`]) answer exactly as frames solved one by one. Small enough
/// that a few hundred query frames still keep every core busy (with 256, 300 frames ran as one
/// chunk of 256 and one of 44).
pub const BATCH_CHUNK: usize = 64;

/// What a frame's solve reads of its detector besides the map: the settings, the frame
/// index of column 0 and, when frames are blocks of atoms, where each frame's block ends in
/// the map of atoms. Borrowing only these lets a block of frames be solved while the frames
/// before it are scored.
#[derive(Clone, Copy)]
pub(super) struct Solving<'a> {
    pub(super) settings: &'a LoopSettings,
    pub(super) first_frame: usize,
    /// The atom count after each frame of the map ([`LoopSettings::atoms`]; `None`: one
    /// column per frame).
    pub(super) blocks: Option<&'a [usize]>,
}

impl Solving<'_> {
    /// The answers of frames `first…` (unit descriptors `units`, each against the first
    /// `sizes[i]` columns of `dictionary`), solved in parallel, one chunk per solver of
    /// [`LoopDetector::block_solvers`]; and the last chunk's solver (None without frames).
    pub(super) fn solve_block(
        &self,
        dictionary: &Dictionary,
        solvers: Vec<Homotopy>,
        first: usize,
        units: &[Vec<f64>],
        sizes: &[usize],
    ) -> (Vec<Result<FrameAnswer, LoopError>>, Option<Homotopy>) {
        let mut ranges = Vec::with_capacity(solvers.len());
        let mut start = 0;
        while start < units.len() {
            let end = ((first + start) / BATCH_CHUNK + 1) * BATCH_CHUNK - first;
            ranges.push(start..end.min(units.len()));
            start = end;
        }
        let solved: Vec<(Vec<Result<FrameAnswer, LoopError>>, Homotopy)> = ranges
            .into_par_iter()
            .zip(solvers)
            .map(|(range, mut solver)| {
                let answers = range
                    .map(|i| {
                        let map = dictionary.prefix(self.map_columns(sizes[i]));
                        self.answer(&map, &mut solver, first + i, &units[i], Buffers::default())
                    })
                    .collect();
                (answers, solver)
            })
            .collect();
        let mut answers = Vec::with_capacity(units.len());
        let mut last = None;
        for (chunk, solver) in solved {
            answers.extend(chunk);
            last = Some(solver);
        }
        (answers, last)
    }

    /// Columns of the solve's map for a map of `frames` frames: the frames, or their atoms.
    pub(super) fn map_columns(&self, frames: usize) -> usize {
        match (self.blocks, frames.checked_sub(1)) {
            (Some(ends), Some(last)) => ends.get(last).copied().unwrap_or(0),
            (Some(_), None) => 0,
            (None, _) => frames,
        }
    }

    /// What one frame's solve (or match) against `map` (the dictionary as the frame saw it, in
    /// this process or on a cluster's workers) gives, before the sequence score: it reads the
    /// detector and changes nothing, so frames can be solved in parallel. Every cosine is read
    /// through [`MapAccess::correlate_all`] (a map on shards gathers them from its shards).
    pub(super) fn answer(
        &self,
        map: &dyn MapAccess,
        solver: &mut Homotopy,
        frame: usize,
        b: &[f64],
        buffers: Buffers,
    ) -> Result<FrameAnswer, LoopError> {
        if frame % BATCH_CHUNK == 0 {
            solver.forget_hints();
        }
        let Buffers {
            mut similarity,
            mut evidence,
            mut coefficients,
        } = buffers;
        similarity.clear();
        similarity.resize(map.cols(), 0.0);
        evidence.clear();
        coefficients.clear();
        let mut answer = FrameAnswer {
            record: self.empty_record(frame, map.cols()),
            similarity,
            evidence,
            coefficients,
        };
        if map.cols() > 0 {
            let started = std::time::Instant::now();
            map.correlate_all(b, &mut answer.similarity);
            match self.settings.method {
                Method::L1 => self.solve_l1(map, solver, b, &mut answer)?,
                Method::Nn => {
                    let evidence = &mut answer.evidence;
                    evidence.extend(answer.similarity.iter().map(|c| c.max(0.0)));
                    let best = evidence.iter().copied().fold(0.0, f64::max);
                    answer.record.scores.coefficient = best;
                    answer.record.scores.explained = best;
                    answer.record.solve_seconds = started.elapsed().as_secs_f64();
                }
            }
        }
        if let Some(ends) = self.blocks {
            self.fold_blocks(ends, &mut answer);
        }
        Ok(answer)
    }

    pub(super) fn empty_record(&self, frame: usize, columns: usize) -> LoopRecord {
        LoopRecord {
            frame,
            hypothesis: None,
            score: 0.0,
            scores: Scores::default(),
            accepted: false,
            tau: self.settings.tau,
            threshold: self.settings.tau,
            innovation_share: 1.0,
            candidates: Vec::new(),
            pattern: Vec::new(),
            dictionary_size: columns,
            steps: 0,
            recent_past: None,
            camera_step: None,
            tau_limit: None,
            status: Status::Solved,
            solve_seconds: 0.0,
        }
    }

    fn solve_l1(
        &self,
        map: &dyn MapAccess,
        solver: &mut Homotopy,
        b: &[f64],
        answer: &mut FrameAnswer,
    ) -> Result<(), LoopError> {
        let record = &mut answer.record;
        let frame = record.frame;
        let lambda = match self.settings.lambda_rule {
            LambdaRule::Absolute => self.settings.lambda,
            LambdaRule::Relative => {
                let top = answer.similarity.iter().chain(b).map(|v| v.abs());
                self.settings.lambda * top.fold(0.0, f64::max)
            }
        };
        // The cosines are the solver's first correlations: hand them in, saving a pass over A.
        let lasso = Formulation::Lasso { lambda };
        let solution = solver
            .solve_on(map, b, lasso, true, Some(&answer.similarity))
            .map_err(|source| LoopError::BadDescriptor { frame, source })?;
        let norm = solution.l2_norm();
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        record.innovation_share = solution.innovation_share();
        record.steps = solution.steps;
        record.status = solution.status;
        record.solve_seconds = solution.seconds;
        let explained = 1.0 - record.innovation_share;
        answer
            .coefficients
            .extend(solution.x.iter().map(|x| x * scale));
        (answer.evidence).extend(solution.x.iter().map(|x| x.abs() * scale * explained));
        record.scores.coefficient = solution
            .x
            .iter()
            .map(|x| x.abs() * scale)
            .fold(0.0, f64::max);
        record.scores.explained = answer.evidence.iter().copied().fold(0.0, f64::max);
        record.pattern = solution
            .x
            .iter()
            .enumerate()
            .filter(|(_, x)| x.abs() * scale > self.settings.pattern_threshold)
            .map(|(j, x)| (self.first_frame + j, x.abs() * scale))
            .collect();
        Ok(())
    }
}
