//! `l1place loops`: online loop closure over a played sequence (`match`, place recognition of
//! queries against a fixed reference map, is `match_single.rs`; what both write,
//! `loop_report.rs`). Both run the ℓ1 method, the cosine
//! nearest-neighbour baseline, or both through the same pipeline, then write summary.json,
//! detections.csv, pr.csv and the plots into the output folder. Frames are numbered by their
//! position in the source as given: a frame skipped as unreadable keeps its number, has no
//! decision, and is listed in the summary, so index-based ground truth stays aligned. With
//! `--map`, frames the map already holds (same source) are refused, skipped (`--resume`) or
//! added again (`--allow-duplicates`), and SIGINT/SIGTERM stop `loops` at the next multiple of
//! 64 frames with the map saved and the outputs written for the frames processed.

use super::common::{self, emit, DescriptorArgs, Loaded, OutputArgs};
use super::common::{DuplicateArgs, Duplicates};
use super::interrupt;
use super::loop_atoms;
use super::loop_flags::{AtomsArgs, RecentArgs};
pub use super::loop_flags::{DetectorArgs, SequenceArg};
use super::loop_map::{self, stored_settings};
use super::loop_report::*;
pub use super::match_single::{run_match, MatchArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::MapSession;
use l1place::datasets::{FrameSource, Frames, GroundTruth, GroundTruthSpec, Setting};
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, Method, BATCH_CHUNK};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `l1place loops`.
#[derive(Debug, Args)]
pub struct LoopsArgs {
    /// Image folders, image files, .txt lists, one .npy/.csv matrix, or `synthetic`.
    #[arg(required = true)]
    sources: Vec<String>,
    #[command(flatten)]
    descriptor: DescriptorArgs,
    #[command(flatten)]
    detector: DetectorArgs,
    #[command(flatten)]
    recent: RecentArgs,
    #[command(flatten)]
    atoms: AtomsArgs,
    /// Ground truth: matrix image (.bmp/.png), CSV of pairs i,j, CSV of poses (with --radius),
    /// or aligned:TOL for two traversals played one after the other (a ground-truth image
    /// among the frames is left out).
    #[arg(long)]
    gt: Option<String>,
    /// Images to leave out of the sources: a path, or a bare file name matched within them
    /// (e.g. `--exclude ground_truth.bmp`); one that leaves out nothing is an error.
    #[arg(long, value_name = "FILE")]
    exclude: Vec<PathBuf>,
    /// Radius in metres when --gt is a CSV of poses.
    #[arg(long)]
    radius: Option<f64>,
    /// Persistent map: continue from FILE when it exists (it must have been built with the same
    /// --descriptor; frame indices continue from its frame count) and save it at the end. A
    /// continued run cannot be evaluated (--gt indexes one run's frames). With --method both,
    /// the map follows the l1 pass. Frames the map already holds (same file and content) are
    /// refused unless --resume or --allow-duplicates. Ctrl-C or SIGTERM stops the run at the
    /// next multiple of 64 frames with the map saved and the outputs written (exit 130 / 143);
    /// the same command with --resume goes on from there.
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// With --map: also save the map every N frames.
    #[arg(long, value_name = "N", requires = "map")]
    save_every: Option<usize>,
    #[command(flatten)]
    duplicates: DuplicateArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// Runs `l1place loops`.
pub fn run_loops(args: LoopsArgs) -> Result<()> {
    let args = LoopsArgs {
        descriptor: args.descriptor.for_sources(&args.sources),
        ..args
    };
    if args.save_every == Some(0) {
        bail!("--save-every must be at least 1");
    }
    if args.detector.sequence == Some(SequenceArg::Auto) {
        bail!(
            "--sequence auto applies to match only (loops plays one run in order): give a frame \
             count K"
        );
    }
    let map = open_map(&args)?;
    let before = map.as_ref().map_or(0, MapSession::frames_before);
    let continued = map.as_ref().is_some_and(MapSession::is_continued);
    let gt_file = args
        .gt
        .as_deref()
        .filter(|g| !g.starts_with("aligned:"))
        .map(PathBuf::from);
    interrupt::before_processing(match &args.map {
        Some(path) => format!(
            "stopped before any frame was processed; {} is unchanged",
            path.display()
        ),
        None => "stopped before any frame was processed".to_string(),
    });
    let mut loaded = common::load_excluding(
        &args.sources,
        gt_file.as_slice(),
        &args.exclude,
        &args.descriptor,
    )?;
    let (sources, resumed_skipped) = match &map {
        Some(map) => plan_map_frames(&args, map, &mut loaded)?,
        None => (Vec::new(), None),
    };
    if let (Some(map), Some(skipped)) = (&map, resumed_skipped) {
        if loaded.frames.is_empty() {
            emit(&format!(
                "loops: the map {} already holds all {skipped} frames: nothing to do",
                map.path().display()
            ));
            return Ok(());
        }
    }
    // A continued map decides with the settings it was built with, unless a flag says otherwise.
    let base = stored_settings(map.as_ref())?;
    // Checked before the settings are (a window past the sequence is the clearer message).
    let window = (args.recent.window).unwrap_or(base.window);
    if window >= before + loaded.frames.len() {
        bail!(
            "--window {window} leaves no candidates: the sequence has only {} frames",
            before + loaded.frames.len()
        );
    }
    let truth = match continued {
        true => None,
        false => loop_truth(&args, &loaded, window)?,
    };
    let atoms = loop_settings(&args, &base, Method::L1)?.atoms;
    let blocks = loop_atoms::frame_blocks(&loaded, args.descriptor.descriptor, &atoms)?;
    let blocks = blocks.map(|(blocks, seconds)| {
        loaded.describe_seconds += seconds;
        blocks
    });
    let run = LoopsRun {
        blocks,
        ids: map.as_ref().map(MapSession::ids).unwrap_or_default(),
        args: &args,
        loaded,
        map,
        sources,
        base,
        truth,
        continued,
    };
    run.play(resumed_skipped)
}

/// The map session of `--map` (none without it); a continued map refuses `--gt`.
fn open_map(args: &LoopsArgs) -> Result<Option<MapSession>> {
    let Some(path) = args.map.as_deref() else {
        return Ok(None);
    };
    let spec = args.descriptor.descriptor;
    let map = MapSession::open(path, Some(spec), spec)?;
    if map.is_continued() && args.gt.is_some() {
        bail!(
            "--gt cannot be combined with --map {} (the map already holds {} frames and ground \
             truth indexes the frames of one run): evaluate the whole sequence in one run",
            path.display(),
            map.frames_before()
        );
    }
    Ok(Some(map))
}

/// Checks the map of `--map` against the frames and returns the source of every frame; with
/// `--resume` leaves out of `loaded` the frames the map holds and says how many.
fn plan_map_frames(
    args: &LoopsArgs,
    map: &MapSession,
    loaded: &mut Loaded,
) -> Result<(Vec<FrameSource>, Option<usize>)> {
    map.check_dimension(loaded.frames.dimension)?;
    let mut sources = common::frame_sources(loaded, &args.descriptor)?;
    let policy = args.duplicates.policy();
    let keep = common::plan_frames(&sources, &loaded.frames.names, policy, map.path(), |s| {
        map.holds(s)
    })?;
    if policy != Duplicates::Resume {
        return Ok((sources, None));
    }
    loaded.frames.retain(&keep);
    let mut flags = keep.iter();
    sources.retain(|_| flags.next().copied().unwrap_or(true));
    Ok((sources, Some(keep.iter().filter(|k| !**k).count())))
}

/// A `loops` run with its frames loaded: the map (`--map`) and the source of each frame, the
/// settings the flags are set over (a continued map's, else the defaults), the ground truth
/// and the ids of every stored frame (the map's, then this run's).
struct LoopsRun<'a> {
    args: &'a LoopsArgs,
    loaded: Loaded,
    map: Option<MapSession>,
    sources: Vec<FrameSource>,
    base: LoopSettings,
    truth: Option<GroundTruth>,
    ids: Vec<String>,
    continued: bool,
    /// Each frame's block of atoms (`--atoms` other than one).
    blocks: Option<Vec<Vec<Vec<f64>>>>,
}

impl LoopsRun<'_> {
    /// Plays the frames once per method (until a signal stops it), saves the map after the
    /// first pass and writes the outputs.
    fn play(mut self, resumed_skipped: Option<usize>) -> Result<()> {
        let methods = self.args.detector.methods();
        let frames = self.loaded.frames.len();
        let mut summaries = Vec::new();
        let mut processed = frames;
        interrupt::graceful();
        for (pass, &method) in methods.iter().enumerate() {
            if interrupt::requested().is_some() {
                break;
            }
            let summary = self.pass(method, pass, pass + 1 < methods.len())?;
            processed = processed.min(summary.records.len());
            summaries.push(summary);
        }
        let interrupted = processed < frames || summaries.len() < methods.len();
        self.write(summaries, processed, interrupted, resumed_skipped)
    }

    /// One method's pass over the frames; the first pass (`pass` 0) carries the map, saved
    /// every `--save-every` frames and at the end. With `keep` the map's state stays for the
    /// next pass (which starts from the same loaded map and is not saved).
    fn pass(&mut self, method: Method, pass: usize, keep: bool) -> Result<MethodSummary> {
        let settings = loop_settings(self.args, &self.base, method)?;
        let tau = settings.tau;
        let dimension = self.loaded.frames.dimension;
        let mut detector = match &mut self.map {
            Some(map) => loop_map::detector(map, settings, dimension, keep)?,
            None => LoopDetector::new(settings, dimension)?,
        };
        let LoopsRun {
            loaded,
            map,
            sources,
            ids,
            blocks,
            ..
        } = self;
        let mut saving = map.as_mut().filter(|_| pass == 0);
        let segment = match (&saving, self.args.save_every) {
            (Some(_), Some(every)) => every,
            _ => usize::MAX,
        };
        let saved = |detector: &LoopDetector, range: std::ops::Range<usize>, boundary| {
            if let Some(map) = saving.as_deref_mut() {
                ids.extend(loaded.frames.names[range.clone()].iter().cloned());
                for source in &sources[range] {
                    map.push_source(source.clone());
                }
                if boundary {
                    loop_map::save_progress(map, detector, ids)?;
                }
            }
            Ok(())
        };
        let frames = (&*loaded, blocks.as_deref());
        let (records, seconds) = run_frames(frames, method, &mut detector, segment, saved)?;
        if let Some(map) = saving {
            loop_map::save(map, &detector, ids)?;
        }
        let records = match self.continued {
            true => records, // global map indices; no ground truth to align with
            false => to_source(records, &loaded.frames, &loaded.frames),
        };
        let truth = (self.truth.as_ref())
            .map(|t| prefix_truth(t, source_prefix(&loaded.frames, records.len())));
        let seconds = seconds + loaded.describe_seconds;
        Ok(summarise(method, records, truth.as_ref(), tau, seconds))
    }

    /// Writes summary.json, the CSVs and the plots for the `processed` frames.
    fn write(
        mut self,
        summaries: Vec<MethodSummary>,
        processed: usize,
        interrupted: bool,
        resumed_skipped: Option<usize>,
    ) -> Result<()> {
        let args = self.args;
        let before = self.map.as_ref().map_or(0, MapSession::frames_before);
        let truth = (self.truth.as_ref())
            .map(|t| prefix_truth(t, source_prefix(&self.loaded.frames, processed)));
        let first = loop_settings(args, &self.base, args.detector.methods()[0])?;
        let summary = Summary {
            command: "loops",
            sources: self.loaded.sources.clone(),
            frames: processed,
            parameters: parameters(&args.descriptor, first, &args.gt),
            describe_seconds: self.loaded.describe_seconds,
            skipped: common::skipped_list(&self.loaded.frames, None),
            interrupted,
            resumed_skipped,
            map: self.map.as_ref().map(|m| MapSummary {
                file: m.path().to_path_buf(),
                frames_before: before,
                frames_after: before + processed,
                save_seconds: m.save_seconds(),
            }),
            methods: Methods::from_vec(summaries)?,
        };
        let mut loaded = self.loaded;
        let poses = match self.continued {
            true => None,
            false => loaded.frames.world.as_ref().map(|w| w.poses.clone()),
        };
        if self.continued {
            // Records carry global frame indices: name them with the map's ids before this run's.
            let ids = std::mem::take(&mut self.ids);
            let (positions, source_frames) = Frames::contiguous(ids.len());
            loaded.frames.names = ids;
            loaded.frames.positions = positions;
            loaded.frames.source_frames = source_frames;
        }
        finish(
            &summary,
            &args.output,
            "loops",
            &loaded,
            truth.as_ref(),
            poses,
        )
    }
}

/// Source frames up to and including the `processed`-th described frame (all of them when
/// every frame was processed): the frames ground truth may judge.
fn source_prefix(frames: &Frames, processed: usize) -> usize {
    if processed >= frames.len() {
        frames.source_frames
    } else {
        processed
            .checked_sub(1)
            .map_or(0, |k| frames.position(k) + 1)
    }
}

/// The ground truth of the first `frames` frames (an interrupted run is judged on what it
/// processed).
fn prefix_truth(truth: &GroundTruth, frames: usize) -> GroundTruth {
    if frames >= truth.frames {
        return truth.clone();
    }
    let pairs = (0..frames).flat_map(|i| {
        truth
            .matches(i)
            .iter()
            .filter(|&&j| j < frames)
            .map(move |&j| (i, j))
    });
    GroundTruth::from_pairs(Setting::Loop, frames, frames, pairs)
}

/// Runs the frames through the online detector with [`LoopDetector::process_batch`] (frames
/// solved in parallel, the same records as one by one; with their blocks of atoms when given,
/// [`LoopDetector::process_batch_blocks`]), a few blocks at a time so that a
/// signal ([`interrupt::requested`]) stops it between blocks, telling `saved` after each block
/// with its range of frames and whether it ends a `segment` (for the map's intermediate
/// saves); with a progress bar. The records (of the frames processed before a stop) and the
/// wall time.
fn run_frames(
    (loaded, blocks): (&Loaded, Option<&[Vec<Vec<f64>>]>),
    method: Method,
    detector: &mut LoopDetector,
    segment: usize,
    mut saved: impl FnMut(&LoopDetector, std::ops::Range<usize>, bool) -> Result<()>,
) -> Result<(Vec<LoopRecord>, f64)> {
    let frames = &loaded.frames;
    let started = Instant::now();
    let bar = common::progress_bar(frames.len(), method_name(method));
    let mut records = Vec::with_capacity(frames.len());
    let first = detector.frames();
    // One chunk per thread: every core is busy, and a stop waits for one block at most. Blocks
    // end at frame numbers that are multiples of BATCH_CHUNK, where the solver forgets its
    // hints anyway, and a stop is taken only there: a run resumed from the stop answers bit
    // for bit as one uninterrupted run.
    let block = BATCH_CHUNK * rayon::current_num_threads().max(1);
    let mut start = 0;
    while start < frames.len() {
        if (first + start) % BATCH_CHUNK == 0 && interrupt::requested().is_some() {
            break;
        }
        let next_segment = (start / segment + 1).saturating_mul(segment);
        let next_block = ((first + start) / block + 1) * block - first;
        let end = next_block.min(next_segment).min(frames.len());
        let descriptors = &frames.descriptors[start..end];
        let tell = |k: usize| bar.inc(k as u64);
        let done = match blocks {
            Some(blocks) => detector.process_batch_blocks(descriptors, &blocks[start..end], tell),
            None => detector.process_batch(descriptors, tell),
        }
        .map_err(|error| named(error, first + records.len(), &frames.names[start..end]))?;
        records.extend(done);
        saved(detector, start..end, end == next_segment)?;
        start = end;
    }
    bar.finish_and_clear();
    Ok((records, started.elapsed().as_secs_f64()))
}

/// The settings of one method's pass of `loops`: the flags given set over `base` (a continued
/// map's stored settings, else the defaults).
fn loop_settings(args: &LoopsArgs, base: &LoopSettings, method: Method) -> Result<LoopSettings> {
    let settings = args.detector.settings_over(base.clone(), method)?;
    let settings = settings.with_changes(&args.recent.changes())?;
    Ok(settings.with_changes(&args.atoms.changes())?)
}

/// Ground truth of a `loops` run: from --gt, or the synthetic world's own.
fn loop_truth(args: &LoopsArgs, loaded: &Loaded, window: usize) -> Result<Option<GroundTruth>> {
    let frames = loaded.frames.source_frames;
    let truth = match (&args.gt, &loaded.frames.world) {
        (Some(spec), _) => spec
            .parse::<GroundTruthSpec>()?
            .load_loop(frames, args.radius, window)
            .with_context(|| format!("ground truth {spec}"))?,
        (None, Some(world)) => world.ground_truth(window),
        (None, None) => return Ok(None),
    };
    Ok(Some(truth.outside_window(window)))
}
