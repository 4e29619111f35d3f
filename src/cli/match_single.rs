//! `l1place match` with one atom per place: queries located against a fixed reference map
//! (built from `--reference`, or read from `--map`), forwards only, with `--sequence auto`
//! deciding whether the queries are a route.

use super::common::{self, DescriptorArgs, Loaded, OutputArgs};
use super::interrupt;
use super::loop_flags::{DetectorArgs, SequenceArg};
use super::loop_report::*;
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::{MapSession, MapState, PlaceMap};
use l1place::datasets::{Frames, GroundTruth, GroundTruthSpec};
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, Method};
use l1place::tasks::route::{self, RouteTest};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `l1place match`.
#[derive(Debug, Args)]
pub struct MatchArgs {
    /// The reference traversal (the map); may be left out when --map FILE exists.
    #[arg(long, num_args = 1.., required_unless_present = "map")]
    pub(super) reference: Vec<String>,
    /// Reference map file: with --reference the reference set is also saved there; without
    /// it the reference set is read from there (built with the same --descriptor).
    #[arg(long, value_name = "FILE")]
    pub(super) map: Option<PathBuf>,
    /// The query traversal.
    #[arg(long, required = true, num_args = 1..)]
    pub(super) query: Vec<String>,
    #[command(flatten)]
    pub(super) descriptor: DescriptorArgs,
    #[command(flatten)]
    pub(super) detector: DetectorArgs,
    /// Ground truth: pairs CSV (query, reference), matrix image, or aligned:TOL.
    #[arg(long)]
    pub(super) gt: Option<String>,
    #[command(flatten)]
    pub(super) output: OutputArgs,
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
    let reference = load_reference(&args, &gt_file)?;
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
    let summaries = match_methods(&args, &reference, &query, truth.as_ref())?;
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
        methods: Methods::from_vec(summaries)?,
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

/// The reference traversal: read from `--map` alone, or described from `--reference` (and
/// written whole to `--map` when one is given); refused when empty or a single frame.
fn load_reference(args: &MatchArgs, gt_file: &Option<PathBuf>) -> Result<Loaded> {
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
    common::refuse_one_frame(reference.frames.len(), &args.reference)?;
    Ok(reference)
}

/// Each method's summary of the queries located against the reference.
fn match_methods(
    args: &MatchArgs,
    reference: &Loaded,
    query: &Loaded,
    truth: Option<&GroundTruth>,
) -> Result<Vec<MethodSummary>> {
    let mut summaries = Vec::new();
    for method in args.detector.methods() {
        // A reference traversal is matched forwards only; τ defaults per method.
        let settings = match_settings(args, method)?;
        let tau = settings.tau;
        let mut detector = LoopDetector::new(settings, reference.frames.dimension)?;
        for (k, d) in reference.frames.descriptors.iter().enumerate() {
            detector
                .insert_reference(d)
                .with_context(|| reference.frames.names[k].clone())?;
        }
        let (records, seconds) = locate_frames(query, method, &mut detector)?;
        let records = to_source(records, &query.frames, &reference.frames);
        summaries.push(summarise(
            method,
            records,
            truth,
            tau,
            seconds + query.describe_seconds,
        ));
    }
    Ok(summaries)
}

/// Replaces `--sequence auto` by the K the route test chooses ([`route::auto_length`]: 1 unless
/// the queries' nearest references progress along the reference), with the test; an explicit K
/// is left as given, with no test.
pub(super) fn resolve_sequence(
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
    let settings = match_settings(&args, Method::L1)?;
    let (k, test) = route::auto_length(
        &top1,
        reference.len(),
        settings.max_slope,
        settings.sequence,
    )?;
    let detector = DetectorArgs {
        sequence: Some(SequenceArg::Frames(k)),
        ..args.detector.clone()
    };
    Ok((MatchArgs { detector, ..args }, Some(test)))
}

/// The reference set stored in a map file, as if it had just been described.
pub(super) fn reference_from_map(path: &Path, descriptor: &DescriptorArgs) -> Result<Loaded> {
    let map = MapSession::read(path)?;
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
pub(super) fn save_reference_map(
    path: &Path,
    reference: &Loaded,
    descriptor: &DescriptorArgs,
) -> Result<()> {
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
            chain: Default::default(),
            blocks: Vec::new(),
            null_limits: Vec::new(),
        },
        sources,
    };
    MapSession::write(path, &map).with_context(|| format!("cannot save map {}", path.display()))
}

/// Scores every query frame against a fixed reference with [`LoopDetector::locate_batch`]
/// (frames solved in parallel unless whitening), with a progress bar; the records and the wall time.
pub(super) fn locate_frames(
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

/// The settings of one method's pass of `match`'s whole-frame detector: the flags given set
/// over [`LoopSettings::match_trailing_defaults`] (its line trails the query).
pub(super) fn match_settings(args: &MatchArgs, method: Method) -> Result<LoopSettings> {
    args.detector
        .settings_over(LoopSettings::match_trailing_defaults(method), method)
}
