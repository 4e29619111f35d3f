//! `l1place stream`: online loop closure fed by another process. Each line on stdin is one JSON
//! frame, `{"id": "...", "descriptor": [...]}` or `{"id": "...", "image": "path"}`; each frame
//! gets one JSON line on stdout, flushed at once:
//! `{"id", "frame", "hypothesis_id", "hypothesis_frame", "score", "threshold", "tau_limit",
//! "accepted", "recent_past", "innovation_share", "keyframe", "keyframe_share", "status",
//! "solve_ms"}`. `keyframe` follows
//! the rule of `l1place keyframes` through its selector: the share its rule compares over the
//! keyframes so far (`keyframe_share`, from the lasso at `--keyframe-lambda` over `[K I]`) is
//! strictly above `--keyframe-tau`, with that command's defaults; with `--map` the keyframes of
//! the stored frames are found again by replaying them, so a continued stream flags the frames
//! an uninterrupted one would. `innovation_share` is the loop solve's. A line that cannot be used
//! gets `{"error": "...", "line": N}` (1-based, with `"id"` when it was readable) and the stream
//! goes on; blank lines and unknown fields are ignored. With `--map FILE` the detector continues
//! from FILE when it exists and saves it at end of input (and every `--save-every` frames),
//! or when SIGINT/SIGTERM stops it: stdin is read on its own thread, so a signal wakes the
//! stream even while it waits; the lines read whole are answered, a line half read is dropped.
//! A frame whose id the map already holds is refused (an error line), skipped (`--resume`) or
//! added again (`--allow-duplicates`).
//!
//! This module also holds [`MapFile`], the glue between a detector and its map file that
//! `loops --map` shares.

use super::common::Duplicates;
use super::interrupt;
use super::loop_flags::{DetectorArgs, RecentArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::{MapAppender, MapDelta};
use l1place::datasets::{FrameSource, PlaceMap, SourceIndex};
use l1place::features::{load_grey, DescriptorSpec, Extractor};
use l1place::tasks::keyframes::{KeyframeSelector, KeyframeSettings};
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, MapState};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// A map file in use by a run: where it lives, the spec it is built with, the state it held
/// when the run started (if it existed), and its write lock, held until the run ends.
pub struct MapFile {
    /// The file.
    pub path: PathBuf,
    /// The descriptor spec of the run (and of the map).
    pub spec: DescriptorSpec,
    /// The map as loaded, `None` when the file did not exist yet.
    pub loaded: Option<PlaceMap>,
    /// The lock and what the file holds, for append-only saves.
    writer: MapAppender,
    /// Wall time spent saving so far, seconds.
    pub save_seconds: f64,
    /// Where each processed frame came from (entry k is frame k's; unknown for frames of maps
    /// before format version 4).
    sources: Vec<FrameSource>,
    /// The known sources, to refuse a frame the map already holds.
    index: SourceIndex,
}

impl MapFile {
    /// Locks `path` (a second writer is refused at once), loads and verifies it when it exists
    /// and checks it was built with `spec` (`None`: take the map's own spec, or `default` for a
    /// new map). Never writes the map.
    pub fn open(
        path: &Path,
        spec: Option<DescriptorSpec>,
        default: DescriptorSpec,
    ) -> Result<Self> {
        let (writer, loaded) = MapAppender::open(path)?;
        let spec = match (&loaded, spec) {
            (Some(map), Some(spec)) => {
                map.check_spec(&spec)
                    .with_context(|| format!("map {}", path.display()))?;
                spec
            }
            (Some(map), None) => map.spec.parse().with_context(|| {
                format!("map {}: descriptor spec {:?}", path.display(), map.spec)
            })?,
            (None, spec) => spec.unwrap_or(default),
        };
        let mut sources = loaded.as_ref().map_or_else(Vec::new, |m| m.sources.clone());
        let frames = loaded.as_ref().map_or(0, |m| m.state.frames);
        sources.resize(frames.max(sources.len()), FrameSource::Unknown);
        let index = SourceIndex::new(&sources);
        Ok(MapFile {
            path: path.to_path_buf(),
            spec,
            loaded,
            writer,
            save_seconds: 0.0,
            sources,
            index,
        })
    }

    /// The frame of the map (or of this run so far) that came from `source`, if any.
    pub fn holds(&self, source: &FrameSource) -> Option<usize> {
        self.index.find(source)
    }

    /// Records the source of the next processed frame (call once per frame, in order).
    pub fn push_source(&mut self, source: FrameSource) {
        self.index.insert(source.clone(), self.sources.len());
        self.sources.push(source);
    }

    /// Frames the map held when the run started (0 for a new map).
    pub fn frames_before(&self) -> usize {
        self.loaded.as_ref().map_or(0, |m| m.state.frames)
    }

    /// The loaded map's state, to continue from.
    pub fn state(&self) -> Option<&MapState> {
        self.loaded.as_ref().map(|m| &m.state)
    }

    /// The loaded map's frame ids (empty for a new map).
    pub fn ids(&self) -> Vec<String> {
        self.loaded
            .as_ref()
            .map_or_else(Vec::new, |m| m.ids.clone())
    }

    /// Checks that the map's descriptors have `dimension` values.
    pub fn check_dimension(&self, dimension: usize) -> Result<()> {
        if let Some(map) = &self.loaded {
            map.check_dimension(dimension)
                .with_context(|| format!("map {}", self.path.display()))?;
        }
        Ok(())
    }

    /// A detector continuing from the map, or a new one for descriptors of `dimension` values.
    /// With `keep` the loaded state stays for another detector (`--method both`); otherwise its
    /// descriptors move into the detector instead of being copied.
    pub fn detector(
        &mut self,
        settings: LoopSettings,
        dimension: usize,
        keep: bool,
    ) -> Result<LoopDetector> {
        let context = || format!("map {}", self.path.display());
        let state = match self.loaded.as_mut().map(|m| &mut m.state) {
            None => return Ok(LoopDetector::new(settings, dimension)?),
            Some(state) if keep => state.clone(),
            Some(state) => MapState {
                dimension: state.dimension,
                frames: state.frames,
                first_frame: state.first_frame,
                columns: std::mem::take(&mut state.columns),
                pending: std::mem::take(&mut state.pending),
                history: std::mem::take(&mut state.history),
                explained: std::mem::take(&mut state.explained),
                chain: std::mem::take(&mut state.chain),
            },
        };
        LoopDetector::from_state(settings, state).with_context(context)
    }

    /// Saves `detector`'s state with `ids` (one per stored frame) as a whole, atomically
    /// (the end of a run: compacts the segments of intermediate saves).
    pub fn save(&mut self, detector: &LoopDetector, ids: &mut Vec<String>) -> Result<()> {
        let started = std::time::Instant::now();
        let map = PlaceMap {
            spec: self.spec.to_string(),
            ids: std::mem::take(ids),
            settings_json: serde_json::to_string(detector.settings())?,
            state: detector.state(),
            sources: std::mem::take(&mut self.sources),
        };
        let saved = self.writer.save(&map);
        *ids = map.ids;
        self.sources = map.sources;
        self.save_seconds += started.elapsed().as_secs_f64();
        saved.with_context(|| format!("cannot save map {}", self.path.display()))
    }

    /// An intermediate save (`--save-every`): appends only what changed since the last save
    /// (the first save of a new map writes it whole).
    pub fn save_progress(&mut self, detector: &LoopDetector, ids: &mut Vec<String>) -> Result<()> {
        if !self.writer.can_append() {
            return self.save(detector, ids);
        }
        let started = std::time::Instant::now();
        let (columns, saved_ids) = self.writer.saved();
        let tail = detector.state_from(columns);
        let delta = MapDelta {
            frames: tail.frames,
            first_frame: tail.first_frame,
            new_columns: &tail.columns,
            new_ids: ids.get(saved_ids..).unwrap_or_default(),
            pending: &tail.pending,
            history: &tail.history,
            explained: &tail.explained,
            chain: &tail.chain,
            new_sources: self
                .sources
                .get(self.writer.saved_sources()..)
                .unwrap_or_default(),
        };
        let appended = self.writer.append(&delta);
        self.save_seconds += started.elapsed().as_secs_f64();
        appended.with_context(|| format!("cannot save map {}", self.path.display()))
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

/// Arguments of `l1place stream`.
#[derive(Debug, Args)]
pub struct StreamArgs {
    /// Map file: continue from it when it exists, save it at end of input.
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// With --map: also save every N frames.
    #[arg(long, value_name = "N", requires = "map")]
    save_every: Option<usize>,
    /// Descriptor of `image` lines: thumb:WxH[:patchK], hog:WxH, gist; `file` (default for a
    /// new map) accepts `descriptor` lines only. Defaults to the map's own when --map exists.
    #[arg(long)]
    descriptor: Option<DescriptorSpec>,
    /// Loop settings: each flag left out keeps the map's stored setting when --map exists (a
    /// map's settings stand unless a flag overrides them), else the default of `loops`.
    #[command(flatten)]
    detector: DetectorArgs,
    #[command(flatten)]
    recent: RecentArgs,
    /// A frame is a keyframe when the share its rule compares (as `l1place keyframes`, whose
    /// default rule and threshold these are) is strictly above this, in [0, 1].
    #[arg(long, default_value_t = KeyframeSettings::default().tau, allow_negative_numbers = true)]
    keyframe_tau: f64,
    /// Lasso weight λ (> 0, absolute) of the keyframe test (`l1place keyframes --lambda`, with
    /// its default).
    #[arg(long, default_value_t = KeyframeSettings::default().lambda, allow_negative_numbers = true)]
    keyframe_lambda: f64,
    #[command(flatten)]
    duplicates: super::common::DuplicateArgs,
}

/// One input line; other fields (a timestamp, a pose) are ignored.
#[derive(Debug, Deserialize)]
struct Input {
    #[serde(default)]
    id: Option<serde_json::Value>,
    #[serde(default)]
    descriptor: Option<Vec<f64>>,
    #[serde(default)]
    image: Option<PathBuf>,
}

/// The answer for one frame.
#[derive(Debug, Serialize)]
struct Reply<'a> {
    id: &'a str,
    frame: usize,
    hypothesis_id: Option<&'a str>,
    hypothesis_frame: Option<usize>,
    score: f64,
    /// What the score was compared with.
    threshold: f64,
    /// The largest τ that accepts this hypothesis (null: a test that does not read τ refuses it).
    tau_limit: Option<f64>,
    accepted: bool,
    /// Frames of the recent past kept out of the hypotheses.
    recent_past: Option<usize>,
    innovation_share: f64,
    keyframe: bool,
    /// The share the keyframe rule compared with `--keyframe-tau` (the innovation share for the
    /// innovation rule, the share the best keyframe does not carry for concentration).
    keyframe_share: f64,
    /// Solver status (`solved`, `max_iterations`, `degenerate`, …).
    status: String,
    solve_ms: f64,
}

/// The answer for a line that could not be used.
#[derive(Debug, Serialize)]
struct ErrorReply<'a> {
    error: String,
    line: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    id: Option<&'a str>,
}

/// The running stream: detector and keyframe selector (created at the first frame when the
/// dimension is not known before), ids of every stored frame, and how frames are described.
struct Stream {
    settings: LoopSettings,
    spec: DescriptorSpec,
    extractor: Option<Extractor>,
    detector: Option<LoopDetector>,
    keyframes: Option<KeyframeSelector>,
    keyframe_settings: KeyframeSettings,
    ids: Vec<String>,
    first_frame: usize,
    /// The map file, which knows the ids of the frames it holds.
    map: Option<MapFile>,
    /// What to do with an id the map already holds.
    duplicates: Duplicates,
}

/// What one frame line became: a processed frame, or one the map already held (`--resume`).
enum Outcome {
    /// Processed.
    Frame(Processed),
    /// Skipped: the map holds the frame with this id, as this frame.
    Held { id: String, frame: usize },
}

/// The answer for a frame the map already holds (`--resume`).
#[derive(Debug, Serialize)]
struct HeldReply<'a> {
    id: &'a str,
    frame: usize,
    skipped: &'static str,
}

/// One processed frame: the loop record and the keyframe test's share and decision.
struct Processed {
    id: String,
    record: LoopRecord,
    keyframe_share: f64,
    keyframe: bool,
}

/// `d / ‖d‖₂` with the operations in the loop detector's order (a sequential sum of squares),
/// so the keyframe selector sees the very bits the map stores for the frame.
fn unit(descriptor: &[f64]) -> Vec<f64> {
    let norm = descriptor.iter().map(|v| v * v).sum::<f64>().sqrt();
    descriptor.iter().map(|v| v / norm).collect()
}

/// A keyframe selector for descriptors of `dimension` values that has seen the frames `state`
/// stores (dictionary columns, then the frames inside the window, oldest first).
fn keyframe_selector(
    settings: &KeyframeSettings,
    dimension: usize,
    state: Option<&MapState>,
) -> Result<KeyframeSelector> {
    let mut selector = KeyframeSelector::new(settings.clone(), dimension)?;
    if let Some(state) = state {
        let columns = state.columns.chunks(state.dimension.max(1));
        for descriptor in columns.chain(state.pending.iter().map(Vec::as_slice)) {
            selector.process(descriptor)?;
        }
    }
    Ok(selector)
}

impl Stream {
    /// Describes and processes one parsed line; the id and the error message on failure.
    fn frame(&mut self, input: Input) -> std::result::Result<Outcome, (Option<String>, String)> {
        let frames = self
            .detector
            .as_ref()
            .map_or(self.first_frame, LoopDetector::frames);
        let (id, source) = match input.id {
            None | Some(serde_json::Value::Null) => (frames.to_string(), FrameSource::Unknown),
            Some(serde_json::Value::String(s)) => (s.clone(), FrameSource::Caller(s)),
            Some(serde_json::Value::Number(n)) => {
                (n.to_string(), FrameSource::Caller(n.to_string()))
            }
            Some(other) => {
                return Err((
                    None,
                    format!("\"id\" must be a string or a number, got {other}"),
                ))
            }
        };
        let fail = |id: &str, message: String| (Some(id.to_string()), message);
        if let Some((map, held)) = self
            .map
            .as_ref()
            .and_then(|m| m.holds(&source).map(|held| (m, held)))
        {
            match self.duplicates {
                Duplicates::Allow => {}
                Duplicates::Resume => return Ok(Outcome::Held { id, frame: held }),
                Duplicates::Refuse => {
                    return Err(fail(
                        &id,
                        format!(
                            "the map {} already holds id {id:?} (frame {held}); the frame is \
                             not added (start the stream with --resume to skip the frames it \
                             holds, or --allow-duplicates)",
                            map.path.display()
                        ),
                    ))
                }
            }
        }
        let descriptor = match (input.descriptor, input.image) {
            (Some(d), None) => d,
            (None, Some(path)) => match &self.extractor {
                Some(extractor) => load_grey(&path)
                    .and_then(|image| extractor.describe(&image))
                    .map_err(|e| fail(&id, super::common::error_line(&anyhow::Error::from(e))))?,
                None => {
                    return Err(fail(
                        &id,
                        format!(
                            "this stream uses --descriptor {}: send \"descriptor\" lines, or \
                             start it with an image descriptor such as --descriptor thumb:8x6",
                            self.spec
                        ),
                    ))
                }
            },
            (Some(_), Some(_)) => {
                return Err(fail(
                    &id,
                    "give \"descriptor\" or \"image\", not both".into(),
                ))
            }
            (None, None) => {
                return Err(fail(
                    &id,
                    "a frame needs \"descriptor\" or \"image\"".into(),
                ))
            }
        };
        if self.detector.is_none() {
            if descriptor.is_empty() {
                return Err(fail(&id, "empty descriptor".into()));
            }
            let detector = LoopDetector::new(self.settings.clone(), descriptor.len())
                .map_err(|e| fail(&id, super::common::error_line(&anyhow::Error::from(e))))?;
            self.detector = Some(detector);
        }
        if self.keyframes.is_none() {
            let selector = keyframe_selector(&self.keyframe_settings, descriptor.len(), None)
                .map_err(|e| fail(&id, super::common::error_line(&e)))?;
            self.keyframes = Some(selector);
        }
        let detector = self
            .detector
            .as_mut()
            .ok_or_else(|| fail(&id, "no detector".into()))?;
        let record = detector
            .process(&descriptor)
            .map_err(|e| fail(&id, super::common::error_line(&anyhow::Error::from(e))))?;
        // The detector accepted the descriptor (length, finite, non-zero): so does the selector.
        let keyframe = self
            .keyframes
            .as_mut()
            .ok_or_else(|| fail(&id, "no keyframe selector".into()))?
            .process(&unit(&descriptor))
            .map_err(|e| fail(&id, super::common::error_line(&anyhow::Error::from(e))))?;
        self.ids.push(id.clone());
        if let Some(map) = &mut self.map {
            map.push_source(source);
        }
        Ok(Outcome::Frame(Processed {
            id,
            record,
            keyframe_share: keyframe.share,
            keyframe: keyframe.kept,
        }))
    }

    /// The output line for input line `number` (1-based) and whether it was a frame; `None`
    /// for a blank line.
    fn answer(&mut self, bytes: &[u8], number: usize) -> Option<(String, bool)> {
        let Ok(text) = std::str::from_utf8(bytes) else {
            return Some((
                error_line("the line is not UTF-8".into(), number, None),
                false,
            ));
        };
        let text = text.trim();
        if text.is_empty() {
            return None;
        }
        Some(match serde_json::from_str::<Input>(text) {
            Err(e) => (
                error_line(format!("malformed JSON: {e}"), number, None),
                false,
            ),
            Ok(parsed) => match self.frame(parsed) {
                Ok(Outcome::Frame(processed)) => (self.reply(&processed), true),
                Ok(Outcome::Held { id, frame }) => (
                    serde_json::to_string(&HeldReply {
                        id: &id,
                        frame,
                        skipped: "already in the map",
                    })
                    .unwrap_or_else(|_| error_line("unprintable".into(), number, None)),
                    false,
                ),
                Err((id, message)) => (error_line(message, number, id.as_deref()), false),
            },
        })
    }

    /// The reply line for a processed frame.
    fn reply(&self, processed: &Processed) -> String {
        let (id, record) = (processed.id.as_str(), &processed.record);
        let hypothesis_id = record.hypothesis.and_then(|h| {
            h.checked_sub(self.first_frame)
                .and_then(|k| self.ids.get(k))
                .map(String::as_str)
        });
        let reply = Reply {
            id,
            frame: record.frame,
            hypothesis_id,
            hypothesis_frame: record.hypothesis,
            score: record.score,
            threshold: record.threshold,
            tau_limit: record.tau_limit,
            accepted: record.accepted,
            recent_past: record.recent_past,
            innovation_share: record.innovation_share,
            keyframe: processed.keyframe,
            keyframe_share: processed.keyframe_share,
            status: super::common::status_name(record.status),
            solve_ms: record.solve_seconds * 1e3,
        };
        serde_json::to_string(&reply).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

fn error_line(error: String, line: usize, id: Option<&str>) -> String {
    serde_json::to_string(&ErrorReply { error, line, id })
        .unwrap_or_else(|_| format!("{{\"error\":\"unprintable\",\"line\":{line}}}"))
}

/// Runs `l1place stream`.
pub fn run(args: StreamArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&args.keyframe_tau) {
        bail!(
            "--keyframe-tau must be in [0, 1], got {}",
            args.keyframe_tau
        );
    }
    if args.save_every == Some(0) {
        bail!("--save-every must be at least 1");
    }
    if !(args.keyframe_lambda.is_finite() && args.keyframe_lambda > 0.0) {
        bail!(
            "--keyframe-lambda must be finite and > 0, got {}",
            args.keyframe_lambda
        );
    }
    let keyframe_settings = KeyframeSettings {
        lambda: args.keyframe_lambda,
        tau: args.keyframe_tau,
        ..KeyframeSettings::default()
    };
    interrupt::before_processing(match &args.map {
        Some(path) => format!(
            "stopped before any frame was processed; {} is unchanged",
            path.display()
        ),
        None => "stopped before any frame was processed".to_string(),
    });
    let mut map = match &args.map {
        Some(path) => Some(MapFile::open(path, args.descriptor, DescriptorSpec::File)?),
        None => None,
    };
    let stored = stored_settings(map.as_ref())?;
    let method = args.detector.single_method(stored.method)?;
    let settings = args
        .detector
        .settings_over(stored, method)?
        .with_changes(&args.recent.changes())?;
    let spec = map
        .as_ref()
        .map(|m| m.spec)
        .or(args.descriptor)
        .unwrap_or(DescriptorSpec::File);
    let extractor = match spec {
        DescriptorSpec::File => None,
        spec => Some(Extractor::new(spec)?),
    };
    if let (Some(map), Some(dim)) = (&map, spec.dim()) {
        map.check_dimension(dim)?;
    }
    let keyframes = match (&map, spec.dim()) {
        (Some(m), _) if m.loaded.is_some() => Some(
            keyframe_selector(
                &keyframe_settings,
                m.state().map_or(0, |s| s.dimension),
                m.state(),
            )
            .with_context(|| format!("map {}: replaying its keyframes", m.path.display()))?,
        ),
        (_, Some(dim)) => Some(keyframe_selector(&keyframe_settings, dim, None)?),
        _ => None,
    };
    let detector = match (&mut map, spec.dim()) {
        (Some(m), _) if m.loaded.is_some() => Some(m.detector(settings.clone(), 0, false)?),
        (_, Some(dim)) => Some(LoopDetector::new(settings.clone(), dim)?),
        _ => None,
    };
    let mut stream = Stream {
        settings,
        spec,
        extractor,
        detector,
        ids: map.as_ref().map(MapFile::ids).unwrap_or_default(),
        first_frame: map
            .as_ref()
            .and_then(|m| m.state().map(|s| s.first_frame))
            .unwrap_or(0),
        keyframes,
        keyframe_settings,
        map,
        duplicates: args.duplicates.policy(),
    };
    let failure = serve(&mut stream, args.save_every);
    if let Some(map) = &mut stream.map {
        match &stream.detector {
            Some(detector) => map.save(detector, &mut stream.ids)?,
            None => eprintln!(
                "note: no frame was processed, map {} not written",
                map.path.display()
            ),
        }
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// What the input thread and the signal watcher tell the stream.
enum Event {
    /// One complete line (with its newline, if it had one).
    Line(Vec<u8>),
    /// End of input.
    End,
    /// Reading stdin failed.
    Failed(std::io::Error),
    /// A signal asked the stream to stop.
    Stop,
}

/// Reads stdin on its own thread, one line per event, each handed over only when the stream
/// takes it (a rendezvous channel), so a stop leaves at most one complete line unanswered,
/// which is then answered, and drops a line half read.
fn spawn_reader(events: std::sync::mpsc::SyncSender<Event>) {
    std::thread::spawn(move || {
        let mut input = std::io::stdin().lock();
        loop {
            let mut buffer = Vec::new();
            let event = match input.read_until(b'\n', &mut buffer) {
                Ok(0) => Event::End,
                Ok(_) => Event::Line(buffer),
                Err(e) => Event::Failed(e),
            };
            let last = !matches!(event, Event::Line(_));
            if events.send(event).is_err() || last {
                break;
            }
        }
    });
}

/// Answers lines until end of input, a broken output or a signal (which stops after the lines
/// already read whole); intermediate saves every `save_every` frames. The read error, if any.
fn serve(stream: &mut Stream, save_every: Option<usize>) -> Option<anyhow::Error> {
    let (sender, events) = std::sync::mpsc::sync_channel(0);
    spawn_reader(sender.clone());
    interrupt::on_signal(move || {
        let _ = sender.send(Event::Stop);
    });
    interrupt::graceful();
    let mut output = std::io::stdout().lock();
    let mut number = 0usize;
    let mut processed = 0usize;
    let mut saved = 0usize;
    let mut stopping = false;
    loop {
        let event = if stopping || interrupt::requested().is_some() {
            stopping = true;
            match events.try_recv() {
                Ok(event) => event,
                Err(_) => return None,
            }
        } else {
            match events.recv() {
                Ok(event) => event,
                Err(_) => return None,
            }
        };
        let buffer = match event {
            Event::Line(buffer) => buffer,
            Event::Stop => {
                stopping = true;
                continue;
            }
            Event::End => return None,
            Event::Failed(e) => return Some(anyhow::Error::from(e).context("reading stdin")),
        };
        number += 1;
        let Some((line, frame)) = stream.answer(&buffer, number) else {
            continue;
        };
        processed += usize::from(frame);
        if writeln!(output, "{line}")
            .and_then(|_| output.flush())
            .is_err()
        {
            return None; // the reader is gone: stop, but still save what was learnt
        }
        if let (Some(map), Some(every), Some(detector)) =
            (&mut stream.map, save_every, &stream.detector)
        {
            if processed >= saved + every {
                saved = processed;
                if let Err(e) = map.save_progress(detector, &mut stream.ids) {
                    eprintln!("warning: {e:#}");
                }
            }
        }
    }
}
