//! `l1place loops` and `l1place match`: online loop closure over a played sequence, and place
//! recognition of queries against a fixed reference map. Both run the ℓ1 method, the cosine
//! nearest-neighbour baseline, or both through the same pipeline, then write summary.json,
//! detections.csv, pr.csv and the plots into the output folder. Frames are numbered by their
//! position in the source as given: a frame skipped as unreadable keeps its number, has no
//! decision, and is listed in the summary, so index-based ground truth stays aligned. With
//! `--map`, frames the map already holds (same source) are refused, skipped (`--resume`) or
//! added again (`--allow-duplicates`), and SIGINT/SIGTERM stop `loops` at the next multiple of
//! 64 frames with the map saved and the outputs written for the frames processed.

use super::common::{self, emit, DescriptorArgs, Loaded, OutputArgs};
use super::common::{DuplicateArgs, Duplicates, MethodResults, SkippedFrame};
use super::interrupt;
use super::loop_flags::RecentArgs;
pub use super::loop_flags::{DetectorArgs, SequenceArg};
use super::stream::MapFile;
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::{MapLock, MapState, PlaceMap};
use l1place::datasets::{Frames, GroundTruth, GroundTruthSpec, Setting};
use l1place::eval::{csv::write_csv, plots, PrPoint};
use l1place::tasks::loop_closure::{
    evaluate, LoopDetector, LoopError, LoopEvaluation, LoopRecord, LoopSettings, Method,
    BATCH_CHUNK, MATCH_SEQUENCE,
};
use l1place::tasks::route::{self, RouteTest, ROUTE_ALPHA};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How the run's K was chosen, as recorded in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum SequenceRule {
    /// Given (or the command's fixed default).
    Fixed,
    /// Chosen by the route test.
    Auto,
}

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

/// Arguments of `l1place match`.
#[derive(Debug, Args)]
pub struct MatchArgs {
    /// The reference traversal (the map); may be left out when --map FILE exists.
    #[arg(long, num_args = 1.., required_unless_present = "map")]
    reference: Vec<String>,
    /// Reference map file: with --reference the reference set is also saved there; without
    /// it the reference set is read from there (built with the same --descriptor).
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// The query traversal.
    #[arg(long, required = true, num_args = 1..)]
    query: Vec<String>,
    #[command(flatten)]
    descriptor: DescriptorArgs,
    #[command(flatten)]
    detector: DetectorArgs,
    /// Ground truth: pairs CSV (query, reference), matrix image, or aligned:TOL.
    #[arg(long)]
    gt: Option<String>,
    #[command(flatten)]
    output: OutputArgs,
}

/// The run's parameters as recorded in the summary.
#[derive(Debug, Serialize)]
struct Parameters {
    descriptor: String,
    /// Every detector setting of the run (of its first method's pass with `--method both`).
    #[serde(flatten)]
    settings: LoopSettings,
    /// fixed (K as given or the command's default) or auto (K from the route test).
    sequence_rule: SequenceRule,
    /// The route test behind an auto K.
    #[serde(skip_serializing_if = "Option::is_none")]
    route: Option<RouteTest>,
    ground_truth: Option<String>,
}

/// One method's results.
#[derive(Debug, Serialize)]
struct MethodSummary {
    method: Method,
    frames: usize,
    /// The τ this method decided with.
    tau: f64,
    /// Accepted hypotheses at τ.
    accepted: usize,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    evaluation: Option<LoopEvaluation>,
    ms_per_frame: f64,
    solve_ms_per_frame: f64,
    steps_per_frame: f64,
    /// How many solves ended in each status (`solved`, `max_iterations`, `degenerate`, …).
    statuses: std::collections::BTreeMap<String, usize>,
    #[serde(skip)]
    records: Vec<LoopRecord>,
}

/// What `summary.json` holds.
#[derive(Debug, Serialize)]
struct Summary {
    command: &'static str,
    sources: Vec<String>,
    frames: usize,
    parameters: Parameters,
    describe_seconds: f64,
    skipped: Vec<SkippedFrame>,
    /// Whether a signal (SIGINT, SIGTERM) stopped the run before its last frame: `frames` and
    /// the outputs cover the frames processed until then.
    interrupted: bool,
    /// Frames the map already held and `--resume` skipped.
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed_skipped: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    map: Option<MapSummary>,
    #[serde(flatten)]
    results: MethodResults<MethodSummary>,
}

/// The persistent map of a `loops --map` run.
#[derive(Debug, Serialize)]
struct MapSummary {
    file: PathBuf,
    /// Frames the map held before this run (this run's frame indices start here).
    frames_before: usize,
    /// Frames it holds after.
    frames_after: usize,
    /// Wall time spent saving the map (every --save-every save and the final one), seconds.
    save_seconds: f64,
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
    let mut map = match &args.map {
        Some(path) => Some(MapFile::open(
            path,
            Some(args.descriptor.descriptor),
            args.descriptor.descriptor,
        )?),
        None => None,
    };
    let before = map.as_ref().map_or(0, MapFile::frames_before);
    let continued = map.as_ref().is_some_and(|m| m.loaded.is_some());
    if continued && args.gt.is_some() {
        bail!(
            "--gt cannot be combined with --map {} (the map already holds {before} frames and \
             ground truth indexes the frames of one run): evaluate the whole sequence in one run",
            args.map.as_deref().unwrap_or(Path::new("")).display()
        );
    }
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
    let mut sources = Vec::new();
    let mut resumed_skipped = None;
    if let Some(map) = &map {
        map.check_dimension(loaded.frames.dimension)?;
        sources = common::frame_sources(&loaded, &args.descriptor)?;
        let policy = args.duplicates.policy();
        let keep = common::plan_frames(&sources, &loaded.frames.names, policy, &map.path, |s| {
            map.holds(s)
        })?;
        if policy == Duplicates::Resume {
            let skipped = keep.iter().filter(|k| !**k).count();
            loaded.frames.retain(&keep);
            let mut flags = keep.iter();
            sources.retain(|_| flags.next().copied().unwrap_or(true));
            resumed_skipped = Some(skipped);
            if loaded.frames.is_empty() {
                emit(&format!(
                    "loops: the map {} already holds all {skipped} frames: nothing to do",
                    map.path.display()
                ));
                return Ok(());
            }
        }
    }
    let frames = loaded.frames.len();
    // Checked before the settings are (a window past the sequence is the clearer message).
    let window = (args.recent.window).unwrap_or(stored_settings(map.as_ref())?.window);
    if window >= before + frames {
        bail!(
            "--window {window} leaves no candidates: the sequence has only {} frames",
            before + frames
        );
    }
    let truth = if continued {
        None
    } else {
        loop_truth(&args, &loaded, window)?
    };
    let mut summaries = Vec::new();
    let mut ids = map.as_ref().map(MapFile::ids).unwrap_or_default();
    let methods = args.detector.methods();
    // A continued map decides with the settings it was built with, unless a flag says otherwise.
    let base = stored_settings(map.as_ref())?;
    let settings_for = |method: Method| loop_settings(&args, &base, method);
    let mut processed = frames;
    interrupt::graceful();
    for (pass, &method) in methods.iter().enumerate() {
        if interrupt::requested().is_some() {
            break;
        }
        let settings = settings_for(method)?;
        let tau = settings.tau;
        let keep = pass + 1 < methods.len();
        let mut detector = match &mut map {
            Some(map) => map.detector(settings, loaded.frames.dimension, keep)?,
            None => LoopDetector::new(settings, loaded.frames.dimension)?,
        };
        // The map follows the first pass; the second (nn of --method both) starts from the
        // same loaded map and is not saved.
        let mut saving = map.as_mut().filter(|_| pass == 0);
        let segment = match (&saving, args.save_every) {
            (Some(_), Some(every)) => every,
            _ => usize::MAX,
        };
        let (records, seconds) = run_frames(
            &loaded,
            method,
            &mut detector,
            segment,
            |detector, range, boundary| {
                if let Some(map) = saving.as_deref_mut() {
                    ids.extend(loaded.frames.names[range.clone()].iter().cloned());
                    for source in &sources[range] {
                        map.push_source(source.clone());
                    }
                    if boundary {
                        map.save_progress(detector, &mut ids)?;
                    }
                }
                Ok(())
            },
        )?;
        if let Some(map) = saving {
            map.save(&detector, &mut ids)?;
        }
        processed = processed.min(records.len());
        let records = if continued {
            records // global map indices; no ground truth to align with
        } else {
            to_source(records, &loaded.frames, &loaded.frames)
        };
        let truth = truth
            .as_ref()
            .map(|t| prefix_truth(t, source_prefix(&loaded.frames, records.len())));
        summaries.push(summarise(
            method,
            records,
            truth.as_ref(),
            tau,
            seconds + loaded.describe_seconds,
        ));
    }
    let interrupted = processed < frames || summaries.len() < methods.len();
    let truth = truth
        .as_ref()
        .map(|t| prefix_truth(t, source_prefix(&loaded.frames, processed)));
    let summary = Summary {
        command: "loops",
        sources: loaded.sources.clone(),
        frames: processed,
        parameters: parameters(&args.descriptor, settings_for(methods[0])?, &args.gt),
        describe_seconds: loaded.describe_seconds,
        skipped: common::skipped_list(&loaded.frames, None),
        interrupted,
        resumed_skipped,
        map: map.as_ref().map(|m| MapSummary {
            file: m.path.clone(),
            frames_before: before,
            frames_after: before + processed,
            save_seconds: m.save_seconds,
        }),
        results: MethodResults::from_vec(summaries)?,
    };
    let poses = if continued {
        None
    } else {
        loaded.frames.world.as_ref().map(|w| w.poses.clone())
    };
    if continued {
        // Records carry global frame indices: name them with the map's ids before this run's.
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

/// Runs `l1place match`.
pub fn run_match(args: MatchArgs) -> Result<()> {
    let args = MatchArgs {
        descriptor: args.descriptor.for_sources(&args.query),
        ..args
    };
    let gt_file = args
        .gt
        .as_deref()
        .filter(|g| !g.starts_with("aligned:"))
        .map(PathBuf::from);
    // match stops at once on a signal: its map is written whole, once, atomically.
    let reference = match (&args.map, args.reference.is_empty()) {
        (Some(path), true) => reference_from_map(path, &args.descriptor)?,
        _ => {
            if let Some(path) = &args.map {
                interrupt::before_processing(format!(
                    "stopped before the reference map was written; {} is unchanged",
                    path.display()
                ));
            }
            let loaded = common::load(&args.reference, gt_file.as_slice(), &args.descriptor)?;
            if let Some(path) = &args.map {
                save_reference_map(path, &loaded, &args.descriptor)?;
                interrupt::before_processing(format!(
                    "stopped; the reference map {} was written whole",
                    path.display()
                ));
            }
            loaded
        }
    };
    if reference.frames.is_empty() {
        match (&args.map, args.reference.is_empty()) {
            (Some(path), true) => bail!(
                "the map {} holds no frames: build it with --reference SOURCE --map {0}",
                path.display()
            ),
            _ => bail!("the reference set {} is empty", args.reference.join(" ")),
        }
    }
    let query = common::load(&args.query, gt_file.as_slice(), &args.descriptor)?;
    let (args, route) = resolve_sequence(args, &reference.frames, &query.frames)?;
    let truth = match &args.gt {
        Some(spec) => Some(
            spec.parse::<GroundTruthSpec>()?
                .load_match(query.frames.source_frames, reference.frames.source_frames)
                .with_context(|| format!("ground truth {spec}"))?,
        ),
        None => None,
    };
    let mut summaries = Vec::new();
    for method in args.detector.methods() {
        // A reference traversal is matched forwards only; τ defaults per method.
        let settings = match_settings(&args, method)?;
        let tau = settings.tau;
        let mut detector = LoopDetector::new(settings, reference.frames.dimension)?;
        for (k, d) in reference.frames.descriptors.iter().enumerate() {
            detector
                .insert_reference(d)
                .with_context(|| reference.frames.names[k].clone())?;
        }
        let (records, seconds) = locate_frames(&query, method, &mut detector)?;
        let records = to_source(records, &query.frames, &reference.frames);
        summaries.push(summarise(
            method,
            records,
            truth.as_ref(),
            tau,
            seconds + query.describe_seconds,
        ));
    }
    let summary = Summary {
        command: "match",
        sources: [args.reference.clone(), args.query.clone()].concat(),
        frames: query.frames.len(),
        // τ is per method in match (each summary has its own); the first is recorded here.
        parameters: Parameters {
            sequence_rule: match route {
                Some(_) => SequenceRule::Auto,
                None => SequenceRule::Fixed,
            },
            route,
            ..parameters(
                &args.descriptor,
                match_settings(&args, args.detector.methods()[0])?,
                &args.gt,
            )
        },
        describe_seconds: reference.describe_seconds + query.describe_seconds,
        skipped: [
            common::skipped_list(&reference.frames, Some("reference")),
            common::skipped_list(&query.frames, Some("query")),
        ]
        .concat(),
        interrupted: false,
        resumed_skipped: None,
        map: None,
        results: MethodResults::from_vec(summaries)?,
    };
    finish(
        &summary,
        &args.output,
        "match",
        &query,
        truth.as_ref(),
        None,
    )
}

/// Replaces `--sequence auto` by the K the route test chooses (K = [`MATCH_SEQUENCE`] when the
/// queries' nearest references progress along the reference, 1 otherwise), with the test; an
/// explicit K is left as given, with no test.
fn resolve_sequence(
    args: MatchArgs,
    reference: &Frames,
    query: &Frames,
) -> Result<(MatchArgs, Option<RouteTest>)> {
    if let Some(SequenceArg::Frames(_)) = args.detector.sequence {
        return Ok((args, None));
    }
    let top1: Vec<usize> = route::nearest_references(&reference.descriptors, &query.descriptors)
        .into_iter()
        .flatten()
        .collect();
    let reach = route::step_reach(match_settings(&args, Method::L1)?.max_slope);
    let test = route::route_test(&top1, reference.len(), reach, ROUTE_ALPHA)?;
    let k = if test.route { MATCH_SEQUENCE } else { 1 };
    let detector = DetectorArgs {
        sequence: Some(SequenceArg::Frames(k)),
        ..args.detector.clone()
    };
    Ok((MatchArgs { detector, ..args }, Some(test)))
}

/// The reference set stored in a map file, as if it had just been described.
fn reference_from_map(path: &Path, descriptor: &DescriptorArgs) -> Result<Loaded> {
    let map = PlaceMap::load(path)?;
    map.check_spec(&descriptor.descriptor)
        .with_context(|| format!("map {}", path.display()))?;
    let n = map.state.dimension;
    let mut descriptors: Vec<Vec<f64>> = map.state.columns.chunks(n).map(<[f64]>::to_vec).collect();
    descriptors.extend(map.state.pending);
    let (positions, source_frames) = Frames::contiguous(descriptors.len());
    Ok(Loaded {
        frames: Frames {
            spec: descriptor.descriptor,
            dimension: n,
            descriptors,
            names: map.ids,
            positions,
            source_frames,
            skipped: Vec::new(),
            world: None,
        },
        sources: vec![path.display().to_string()],
        describe_seconds: 0.0,
    })
}

/// Saves a described reference set as a map (every frame stored, none pending).
fn save_reference_map(path: &Path, reference: &Loaded, descriptor: &DescriptorArgs) -> Result<()> {
    let frames = &reference.frames;
    let sources = common::frame_sources(reference, descriptor)?;
    let map = PlaceMap {
        spec: frames.spec.to_string(),
        ids: frames.names.clone(),
        settings_json: "{}".into(),
        state: MapState {
            dimension: frames.dimension,
            frames: frames.len(),
            first_frame: 0,
            columns: frames.descriptors.concat(),
            pending: Vec::new(),
            history: Vec::new(),
            explained: Vec::new(),
        },
        sources,
    };
    let _lock = MapLock::acquire(path)?;
    map.save(path)
        .with_context(|| format!("cannot save map {}", path.display()))
}

/// Renumbers records from described-frame order to source positions: the record's own frame
/// through `queries`, its hypothesis, candidates and pattern through `candidates` (the same
/// frames for `loops`, the reference set for `match`).
fn to_source(
    mut records: Vec<LoopRecord>,
    queries: &Frames,
    candidates: &Frames,
) -> Vec<LoopRecord> {
    for r in &mut records {
        r.frame = queries.position(r.frame);
        r.hypothesis = r.hypothesis.map(|h| candidates.position(h));
        for c in &mut r.candidates {
            *c = candidates.position(*c);
        }
        for (j, _) in &mut r.pattern {
            *j = candidates.position(*j);
        }
    }
    records
}

/// Runs the frames through the online detector with [`LoopDetector::process_batch`] (frames
/// solved in parallel, the same records as one by one), a few blocks at a time so that a
/// signal ([`interrupt::requested`]) stops it between blocks, telling `saved` after each block
/// with its range of frames and whether it ends a `segment` (for the map's intermediate
/// saves); with a progress bar. The records (of the frames processed before a stop) and the
/// wall time.
fn run_frames(
    loaded: &Loaded,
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
        let done = detector
            .process_batch(&frames.descriptors[start..end], |k| bar.inc(k as u64))
            .map_err(|error| named(error, first + records.len(), &frames.names[start..end]))?;
        records.extend(done);
        saved(detector, start..end, end == next_segment)?;
        start = end;
    }
    bar.finish_and_clear();
    Ok((records, started.elapsed().as_secs_f64()))
}

/// A detector's error with the name of the frame it names (frame `first` is `names[0]`).
fn named(error: LoopError, first: usize, names: &[String]) -> anyhow::Error {
    match error.frame().and_then(|k| k.checked_sub(first)) {
        Some(k) if k < names.len() => anyhow::Error::new(error).context(names[k].clone()),
        _ => anyhow::Error::new(error),
    }
}

/// Scores every query frame against a fixed reference with [`LoopDetector::locate_batch`]
/// (frames solved in parallel unless whitening), with a progress bar; the records and the wall time.
fn locate_frames(
    loaded: &Loaded,
    method: Method,
    detector: &mut LoopDetector,
) -> Result<(Vec<LoopRecord>, f64)> {
    let frames = &loaded.frames;
    let started = Instant::now();
    let bar = common::progress_bar(frames.len(), method_name(method));
    let first = detector.frames();
    let records = detector
        .locate_batch(&frames.descriptors, |k| bar.inc(k as u64))
        .map_err(|error| named(error, first, &frames.names))?;
    bar.finish_and_clear();
    Ok((records, started.elapsed().as_secs_f64()))
}

fn method_name(method: Method) -> &'static str {
    match method {
        Method::L1 => "l1",
        Method::Nn => "nn",
    }
}

fn parameters(
    descriptor: &DescriptorArgs,
    settings: LoopSettings,
    gt: &Option<String>,
) -> Parameters {
    Parameters {
        descriptor: descriptor.descriptor.to_string(),
        settings,
        sequence_rule: SequenceRule::Fixed,
        route: None,
        ground_truth: gt.clone(),
    }
}

/// The settings a continued map was built with; the defaults for a new map or none.
pub fn stored_settings(map: Option<&MapFile>) -> Result<LoopSettings> {
    match map.and_then(|m| m.loaded.as_ref().map(|l| (m, l))) {
        Some((m, loaded)) => LoopSettings::from_json(&loaded.settings_json)
            .with_context(|| format!("map {}: its stored settings", m.path.display())),
        None => Ok(LoopSettings::default()),
    }
}

/// The settings of one method's pass of `loops`: the flags given set over `base` (a continued
/// map's stored settings, else the defaults).
fn loop_settings(args: &LoopsArgs, base: &LoopSettings, method: Method) -> Result<LoopSettings> {
    let settings = args.detector.settings_over(base.clone(), method)?;
    Ok(settings.with_changes(&args.recent.changes())?)
}

/// The settings of one method's pass of `match`: the flags given set over
/// [`LoopSettings::match_defaults`].
fn match_settings(args: &MatchArgs, method: Method) -> Result<LoopSettings> {
    args.detector
        .settings_over(LoopSettings::match_defaults(method), method)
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

fn summarise(
    method: Method,
    records: Vec<LoopRecord>,
    truth: Option<&GroundTruth>,
    tau: f64,
    seconds: f64,
) -> MethodSummary {
    let frames = records.len().max(1) as f64;
    MethodSummary {
        method,
        tau,
        frames: records.len(),
        accepted: records.iter().filter(|r| r.accepted).count(),
        evaluation: truth.map(|t| evaluate(&records, t, tau)),
        ms_per_frame: seconds * 1e3 / frames,
        solve_ms_per_frame: records.iter().map(|r| r.solve_seconds).sum::<f64>() * 1e3 / frames,
        steps_per_frame: records.iter().map(|r| r.steps).sum::<usize>() as f64 / frames,
        statuses: common::count_statuses(records.iter().map(|r| r.status)),
        records,
    }
}

/// Writes every output file and prints the summary.
fn finish(
    summary: &Summary,
    output: &OutputArgs,
    command: &str,
    queries: &Loaded,
    truth: Option<&GroundTruth>,
    poses: Option<Vec<[f64; 2]>>,
) -> Result<()> {
    let folder = output.folder(command)?;
    let methods = summary.results.all();
    write_detections(&folder.join("detections.csv"), &methods, queries, truth)?;
    let curves: Vec<(&str, &[PrPoint])> = methods
        .iter()
        .filter_map(|m| {
            m.evaluation
                .as_ref()
                .map(|e| (method_name(m.method), e.tau_pr.as_slice()))
        })
        .collect();
    if !curves.is_empty() {
        let rows = curves.iter().flat_map(|(name, points)| {
            points.iter().map(move |p| {
                vec![
                    name.to_string(),
                    p.threshold.to_string(),
                    p.precision.to_string(),
                    p.recall.to_string(),
                ]
            })
        });
        write_csv(
            &folder.join("pr.csv"),
            &["method", "tau", "precision", "recall"],
            rows,
        )?;
        plots::plot_pr_curves(&folder.join("pr.png"), "precision–recall", &curves)?;
    }
    if let Some(l1) = methods.iter().find(|m| m.method == Method::L1) {
        let dots: Vec<(usize, usize)> = l1
            .records
            .iter()
            .flat_map(|r| r.pattern.iter().map(move |&(j, _)| (r.frame, j)))
            .collect();
        let gt_cells: Vec<(usize, usize)> = truth
            .map(|t| {
                (0..t.frames)
                    .flat_map(|i| t.matches(i).iter().map(move |&j| (i, j)))
                    .collect()
            })
            .unwrap_or_default();
        let size = l1.records.iter().map(|r| r.frame + 1).max().unwrap_or(0);
        plots::plot_sparsity_pattern(
            &folder.join("sparsity.png"),
            "sparsity pattern: frames whose coefficient exceeds 0.1 of the norm of alpha",
            size,
            &dots,
            &gt_cells,
        )?;
        let timing: Vec<(f64, f64)> = l1
            .records
            .iter()
            .map(|r| (r.dictionary_size as f64, r.solve_seconds * 1e3))
            .collect();
        plots::plot_lines(
            &folder.join("timing.png"),
            "per-frame solve time",
            "dictionary size (columns)",
            "solve time (ms)",
            &[("l1", timing)],
        )?;
        if let Some(poses) = &poses {
            let edges: Vec<(usize, usize, bool)> = l1
                .records
                .iter()
                .filter(|r| r.accepted)
                .filter_map(|r| {
                    r.hypothesis
                        .map(|h| (r.frame, h, truth.is_some_and(|t| t.is_match(r.frame, h))))
                })
                .collect();
            plots::plot_trajectory(
                &folder.join("trajectory.png"),
                "trajectory with accepted loop closures",
                poses,
                &edges,
            )?;
        }
    }
    common::write_json(&folder.join("summary.json"), summary)?;
    if output.json {
        emit(&serde_json::to_string_pretty(summary)?);
    } else {
        print_human(summary, &folder);
    }
    Ok(())
}

fn write_detections(
    path: &Path,
    methods: &[&MethodSummary],
    queries: &Loaded,
    truth: Option<&GroundTruth>,
) -> Result<()> {
    let rows = methods.iter().flat_map(|m| {
        m.records.iter().map(move |r| {
            let correct = match (truth, r.hypothesis) {
                (Some(t), Some(h)) => (r.frame < t.frames && t.is_match(r.frame, h)).to_string(),
                _ => String::new(),
            };
            vec![
                method_name(m.method).to_string(),
                r.frame.to_string(),
                queries
                    .frames
                    .at_position(r.frame)
                    .and_then(|k| queries.frames.names.get(k))
                    .cloned()
                    .unwrap_or_default(),
                r.hypothesis.map_or(String::new(), |h| h.to_string()),
                r.score.to_string(),
                r.threshold.to_string(),
                r.tau_limit.map_or(String::new(), |t| t.to_string()),
                r.accepted.to_string(),
                correct,
                r.innovation_share.to_string(),
                r.steps.to_string(),
                common::status_name(r.status),
                r.dictionary_size.to_string(),
                r.recent_past.map_or(String::new(), |w| w.to_string()),
                (r.solve_seconds * 1e3).to_string(),
            ]
        })
    });
    write_csv(
        path,
        &[
            "method",
            "frame",
            "name",
            "hypothesis",
            "score",
            "threshold",
            "tau_limit",
            "accepted",
            "correct",
            "innovation_share",
            "steps",
            "status",
            "dictionary_size",
            "recent_past",
            "solve_ms",
        ],
        rows,
    )?;
    Ok(())
}

fn print_human(summary: &Summary, folder: &Path) {
    emit(&format!(
        "{} {} frames ({}), described in {:.2} s",
        summary.command, summary.frames, summary.parameters.descriptor, summary.describe_seconds
    ));
    for m in summary.results.all() {
        let mut line = format!(
            "  {:<3} accepted {:>5} at τ={}  {:.2} ms/frame",
            method_name(m.method),
            m.accepted,
            m.tau,
            m.ms_per_frame
        );
        if let Some(e) = &m.evaluation {
            let x = &e.metrics;
            line.push_str(&format!(
                "  | loops {}  precision {:.3}  recall {:.3}  recall@100%P {:.3}  AP {:.3}  recall@1 {:.3}",
                x.frames_with_loop,
                x.precision,
                x.recall,
                x.recall_at_100_precision,
                x.average_precision,
                x.recall_at_1
            ));
            if summary.command == "match" {
                line.push_str(&format!(
                    "  R@5 {:.3}  R@10 {:.3}",
                    e.recall_at_5, e.recall_at_10
                ));
            }
        }
        emit(&line);
    }
    if !summary.skipped.is_empty() {
        let indices: Vec<String> = summary
            .skipped
            .iter()
            .map(|s| s.index.to_string())
            .collect();
        emit(&format!(
            "  skipped {} unreadable frames (no decision): {}",
            summary.skipped.len(),
            indices.join(" ")
        ));
    }
    if let Some(test) = &summary.parameters.route {
        emit(&format!(
            "  sequence auto: K = {} ({}: {} of {} consecutive query pairs step 1..{} references \
             forward, chance {:.3}, p = {:.1e} against α = {:.0e})",
            summary.parameters.settings.sequence,
            if test.route { "a route" } else { "no route" },
            test.steps_within,
            test.pairs,
            test.reach,
            test.chance,
            test.p_value,
            test.alpha
        ));
    }
    if let Some(map) = &summary.map {
        emit(&format!(
            "  map {}: {} frames before, {} after, {:.2} s saving",
            map.file.display(),
            map.frames_before,
            map.frames_after,
            map.save_seconds
        ));
    }
    emit(&format!("  outputs in {}", folder.display()));
}
