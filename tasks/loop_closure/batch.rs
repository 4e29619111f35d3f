//! Many frames at once: each block settles every frame's map, solves the frames in parallel and
//! scores the block before, exactly as frames processed one by one.

use super::solve::{Solving, BATCH_CHUNK};
use super::{FrameAnswer, LoopDetector, LoopError, LoopRecord};
use crate::engine::Homotopy;

/// Chunks per thread in one block of the batch calls: the threads take chunks as they finish,
/// so a slow chunk does not hold the others, while a block's answers (a few map-sized vectors
/// per frame) stay bounded in memory.
const CHUNKS_PER_THREAD: usize = 4;
/// Memory the answers waiting in the batch calls may hold before blocks get shorter (a block
/// never changes an answer, only how many frames are solved at once).
const BATCH_BYTES: usize = 256 << 20;

impl LoopDetector {
    /// Processes many frames in order, solving them in parallel: exactly the records (and the
    /// detector afterwards) that [`LoopDetector::process`] called on each in turn gives. Which
    /// columns a frame sees depends only on the descriptors (the exclusion reads cosines), so
    /// the map each frame is solved against is settled first; each frame is then solved on
    /// that prefix of the map, and the sequence scores follow in order. `done(k)` is told
    /// after each block of k frames. On a bad descriptor the frames before it are processed.
    pub fn process_batch(
        &mut self,
        descriptors: &[Vec<f64>],
        done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.check_blocks(false)?;
        self.pipeline(descriptors, None, true, done)
    }

    /// Frames in one block of the batch calls: [`CHUNKS_PER_THREAD`] chunks per thread, fewer
    /// (down to one per thread) when the answers of two blocks, three map-sized vectors per
    /// frame, would pass [`BATCH_BYTES`].
    pub(super) fn batch_block(&self) -> usize {
        let threads = rayon::current_num_threads().max(1);
        let per_frame = 2 * 3 * std::mem::size_of::<f64>() * self.atom_columns().max(1);
        (BATCH_BYTES / per_frame).clamp(
            BATCH_CHUNK * threads,
            BATCH_CHUNK * CHUNKS_PER_THREAD * threads,
        )
    }

    /// [`LoopDetector::pipeline`] for centred maps: each frame's centred map is built by
    /// `query`, so the frames go one by one.
    fn one_by_one(
        &mut self,
        descriptors: &[Vec<f64>],
        grow: bool,
        mut done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        let mut records = Vec::with_capacity(descriptors.len());
        for descriptor in descriptors {
            records.push(match grow {
                true => self.process(descriptor)?,
                false => self.locate(descriptor)?,
            });
            done(1);
        }
        Ok(records)
    }

    /// Admits a block's frames (with their blocks of atoms, when frames are blocks) to the map
    /// in order (when `grow`), noting the map's size and the recent past and camera step each
    /// frame is solved with.
    #[allow(clippy::type_complexity)]
    fn admit_block(
        &mut self,
        first: usize,
        units: &[Vec<f64>],
        blocks: Vec<Vec<Vec<f64>>>,
        grow: bool,
    ) -> Result<(Vec<(Option<usize>, Option<f64>)>, Vec<usize>), LoopError> {
        let mut sizes = Vec::with_capacity(units.len());
        let mut recents = Vec::with_capacity(units.len());
        let mut blocks = blocks.into_iter();
        self.with_own_map(|detector, map| {
            for (i, unit) in units.iter().enumerate() {
                sizes.push(map.cols());
                let recent = grow.then(|| detector.recent_window());
                recents.push((recent, recent.and(detector.camera_step())));
                if grow {
                    if let Some(block) = blocks.next() {
                        detector.pending_blocks.push_back(block);
                    }
                    detector.admit(map, first + i, unit.clone())?;
                }
            }
            Ok((recents, sizes))
        })
    }

    /// The batch calls, block by block: settle each frame's map (`grow`: the frames enter the
    /// map as [`LoopDetector::process`] would put them, with their blocks of atoms when given;
    /// else the map stays as it is), then solve the block in parallel while the block before
    /// it is scored.
    pub(super) fn pipeline(
        &mut self,
        descriptors: &[Vec<f64>],
        atoms: Option<&[Vec<Vec<f64>>]>,
        grow: bool,
        mut done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.own_map()?;
        if self.settings.center {
            return self.one_by_one(descriptors, grow, done);
        }
        let mut records = Vec::with_capacity(descriptors.len());
        let mut unscored = Vec::new();
        let mut fault = None;
        let mut rest = descriptors;
        while !rest.is_empty() {
            let (frames, after) = rest.split_at(self.batch_block().min(rest.len()));
            rest = after;
            let first = self.frames + unscored.len();
            let done_before = descriptors.len() - rest.len() - frames.len();
            let mut units = Vec::with_capacity(frames.len());
            let mut blocks = Vec::new();
            for (i, descriptor) in frames.iter().enumerate() {
                let block = atoms.map(|a| self.unit_block(first + i, &a[done_before + i]));
                match (self.unit_descriptor(first + i, descriptor), block) {
                    (Ok(unit), None) => units.push(unit),
                    (Ok(unit), Some(Ok(block))) => {
                        units.push(unit);
                        blocks.push(block);
                    }
                    (Err(error), _) | (_, Some(Err(error))) => {
                        fault = Some(error);
                        break;
                    }
                }
            }
            let (recents, sizes) = self.admit_block(first, &units, blocks, grow)?;
            // Solving reads only the map, the settings and the solvers; scoring never reads
            // the map, so the map (its atoms, when frames are blocks) is lent to the solves for
            // the time of the block.
            let with_blocks = self.has_blocks();
            let dictionary = match with_blocks {
                true => std::mem::take(&mut self.atoms),
                false => std::mem::take(&mut self.dictionary),
            };
            let ends = std::mem::take(&mut self.block_ends);
            let settings = self.settings.clone();
            let solving = Solving {
                settings: &settings,
                first_frame: self.first_frame,
                blocks: with_blocks.then_some(ends.as_slice()),
            };
            let solvers = self.block_solvers(first, units.len());
            let previous = std::mem::take(&mut unscored);
            let told = previous.len();
            let ((answers, solver), scored) = rayon::join(
                || solving.solve_block(&dictionary, solvers, first, &units, &sizes),
                || self.score_all(previous),
            );
            let mut answers = answers;
            for (answer, (recent, step)) in answers.iter_mut().zip(&recents) {
                if let Ok(answer) = answer {
                    answer.record.recent_past = *recent;
                    answer.record.camera_step = *step;
                }
            }
            match with_blocks {
                true => self.atoms = dictionary,
                false => self.dictionary = dictionary,
            }
            self.block_ends = ends;
            if let Some(solver) = solver {
                self.solver = solver;
            }
            records.extend(scored?);
            if told > 0 {
                done(told);
            }
            unscored = answers;
            if fault.is_some() {
                break;
            }
        }
        let told = unscored.len();
        records.extend(self.score_all(unscored)?);
        if told > 0 {
            done(told);
        }
        match fault {
            Some(error) => Err(error),
            None => Ok(records),
        }
    }

    /// One solver per chunk of the `count` frames from `first` (chunks break at multiples of
    /// [`BATCH_CHUNK`]): the first is the detector's own (the hints of the frame before), the
    /// others new.
    pub(super) fn block_solvers(&mut self, first: usize, count: usize) -> Vec<Homotopy> {
        if count == 0 {
            return Vec::new();
        }
        let chunks = (first + count).div_ceil(BATCH_CHUNK) - first / BATCH_CHUNK;
        let settings = self.solver.settings.clone();
        let mut solvers = Vec::with_capacity(chunks);
        solvers.push(std::mem::take(&mut self.solver));
        while solvers.len() < chunks {
            solvers.push(Homotopy::new(settings.clone()));
        }
        solvers
    }

    /// Scores answers in order ([`LoopDetector::score`]), counting the frames.
    pub(super) fn score_all(
        &mut self,
        answers: Vec<Result<FrameAnswer, LoopError>>,
    ) -> Result<Vec<LoopRecord>, LoopError> {
        let mut records = Vec::with_capacity(answers.len());
        for answer in answers {
            records.push(self.score(answer?));
            self.frames += 1;
        }
        Ok(records)
    }

    /// Scores many frames against the current dictionary without adding them to the map,
    /// solving them in parallel: the same records as [`LoopDetector::locate`] called on each
    /// in turn (see [`BATCH_CHUNK`]), whatever the number of threads. `done(k)` is told after
    /// each block of k frames. On a bad descriptor the frames before it are scored.
    pub fn locate_batch(
        &mut self,
        descriptors: &[Vec<f64>],
        done: impl FnMut(usize),
    ) -> Result<Vec<LoopRecord>, LoopError> {
        self.pipeline(descriptors, None, false, done)
    }
}
