//! `l1place stream`: online loop closure fed by another process. Each line on stdin is one JSON
//! frame, `{"id": "...", "descriptor": [...]}` or `{"id": "...", "image": "path"}`; each frame
//! gets one JSON line on stdout, flushed at once:
//! `{"id", "frame", "hypothesis_id", "hypothesis_frame", "score", "threshold", "tau_limit",
//! "tau", "accepted", "recent_past", "camera_step", "innovation_share", "keyframe", "keyframe_share", "status",
//! "solve_ms"}`. `keyframe` is the decision of `l1place keyframes` with the same settings
//! ([`Keyframer`]): by default the content stride (`keyframe_share` = 1 − the cosine with the
//! previous frame), with `--keyframe-selector l1` (or `--keyframe-tau`/`--keyframe-lambda`)
//! the ℓ1 selector (`keyframe_share`: the share its rule compares, from the lasso over
//! `[K I]`); with `--map` the keyframe selector's state is found again by replaying the stored
//! frames, so a continued stream flags the frames an uninterrupted one would. `innovation_share` is the loop solve's. A line that cannot be used
//! gets `{"error": "...", "line": N}` (1-based, with `"id"` when it was readable) and the stream
//! goes on; blank lines and unknown fields are ignored. With `--map FILE` the detector continues
//! from FILE when it exists and saves it at end of input (and every `--save-every` frames),
//! or when SIGINT/SIGTERM stops it: stdin is read on its own thread, so a signal wakes the
//! stream even while it waits; the lines read whole are answered, a line half read is dropped.
//! A frame whose id the map already holds is refused (an error line), skipped (`--resume`) or
//! added again (`--allow-duplicates`).
//! The map is a [`MapSession`] (the detector's side of it in `loop_map.rs`).

use super::common::Duplicates;
use super::interrupt;
use super::loop_atoms;
use super::loop_flags::{AtomsArgs, DetectorArgs, RecentArgs};
use super::loop_map::{self, stored_settings};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::MapSession;
use l1place::datasets::FrameSource;
use l1place::features::{load_grey, AtomSpec, DescriptorSpec, Extractor};
use l1place::tasks::content_stride::{StrideSettings, MOVING_LAG};
use l1place::tasks::keyframer::{choose_selector, Keyframer, SelectorKind, SelectorSettings};
use l1place::tasks::keyframes::KeyframeSettings;
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings, MapState};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::path::PathBuf;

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
    /// With --atoms other than one the frames must be `image` lines.
    #[command(flatten)]
    atoms: AtomsArgs,
    /// Which selector flags keyframes, as `l1place keyframes --selector`: content-stride (the
    /// default, docs/decisions/25-keyframes-scale-free.md) or l1 (selected too by
    /// --keyframe-tau or --keyframe-lambda) [default: content-stride].
    #[arg(long, value_enum)]
    keyframe_selector: Option<SelectorKind>,
    /// The content stride's lag L, as `l1place keyframes --content-stride` [default: 6].
    #[arg(long, value_name = "FRAMES")]
    content_stride: Option<usize>,
    /// l1: a frame is a keyframe when the share its rule compares (as `l1place keyframes
    /// --selector l1`, whose default rule these follow) is strictly above this, in [0, 1]
    /// [default: 0.7].
    #[arg(long, allow_negative_numbers = true)]
    keyframe_tau: Option<f64>,
    /// l1: lasso weight of the keyframe test, per coordinate: λ = KEYFRAME_LAMBDA/√n, n the
    /// descriptor length (> 0; as `l1place keyframes --keyframe-lambda`) [default: 0.905].
    #[arg(long, allow_negative_numbers = true)]
    keyframe_lambda: Option<f64>,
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
    /// The τ this frame was compared with (below --tau where the run's null lowered it).
    tau: f64,
    accepted: bool,
    /// Frames of the recent past kept out of the hypotheses.
    recent_past: Option<usize>,
    /// The camera's step in frames the frame was decided with (null: `--camera-step` off).
    camera_step: Option<f64>,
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
    keyframes: Option<Keyframer>,
    keyframe_settings: SelectorSettings,
    ids: Vec<String>,
    first_frame: usize,
    /// The map file, which knows the ids of the frames it holds.
    map: Option<MapSession>,
    /// What to do with an id the map already holds.
    duplicates: Duplicates,
}

/// What one frame line became: a processed frame, or one the map already held (`--resume`).
enum Outcome {
    /// Processed.
    Frame(Box<Processed>),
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
    settings: &SelectorSettings,
    dimension: usize,
    state: Option<&MapState>,
) -> Result<Keyframer> {
    let mut selector = Keyframer::new(settings, dimension)?;
    if let Some(state) = state {
        let columns = state.columns.chunks(state.dimension.max(1));
        for descriptor in columns.chain(state.pending.iter().map(Vec::as_slice)) {
            selector.process(descriptor)?;
        }
    }
    Ok(selector)
}

/// A line's id and source: the caller's id (a string or a number), or the frame number
/// (`frames`, the frames processed so far) with an unknown source.
fn frame_id(
    id: Option<serde_json::Value>,
    frames: usize,
) -> std::result::Result<(String, FrameSource), String> {
    match id {
        None | Some(serde_json::Value::Null) => Ok((frames.to_string(), FrameSource::Unknown)),
        Some(serde_json::Value::String(s)) => Ok((s.clone(), FrameSource::Caller(s))),
        Some(serde_json::Value::Number(n)) => {
            Ok((n.to_string(), FrameSource::Caller(n.to_string())))
        }
        Some(other) => Err(format!("\"id\" must be a string or a number, got {other}")),
    }
}

/// The caller's id of a source (empty for others).
fn source_id(source: &FrameSource) -> &str {
    match source {
        FrameSource::Caller(id) => id,
        _ => "",
    }
}

impl Stream {
    /// Describes and processes one parsed line; the id and the error message on failure.
    fn frame(&mut self, input: Input) -> std::result::Result<Outcome, (Option<String>, String)> {
        let frames = self
            .detector
            .as_ref()
            .map_or(self.first_frame, LoopDetector::frames);
        let (id, source) = frame_id(input.id, frames).map_err(|message| (None, message))?;
        let fail = |id: &str, message: String| (Some(id.to_string()), message);
        if let Some(held) = self.held(&source).map_err(|message| fail(&id, message))? {
            return Ok(Outcome::Held { id, frame: held });
        }
        let (descriptor, block) = self
            .descriptor(input.descriptor, input.image)
            .map_err(|message| fail(&id, message))?;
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
        let record = match &block {
            Some(block) => detector.process_block(&descriptor, block),
            None => detector.process(&descriptor),
        }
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
        Ok(Outcome::Frame(Box::new(Processed {
            id,
            record,
            keyframe_share: keyframe.share,
            keyframe: keyframe.kept,
        })))
    }

    /// The frame the map holds from `source` when `--resume` skips it; an error when the
    /// map holds it and duplicates are refused.
    fn held(&self, source: &FrameSource) -> std::result::Result<Option<usize>, String> {
        let Some((map, held)) = (self.map.as_ref()).and_then(|m| m.holds(source).map(|h| (m, h)))
        else {
            return Ok(None);
        };
        match self.duplicates {
            Duplicates::Allow => Ok(None),
            Duplicates::Resume => Ok(Some(held)),
            Duplicates::Refuse => Err(format!(
                "the map {} already holds id {:?} (frame {held}); the frame is not added (start \
                 the stream with --resume to skip the frames it holds, or --allow-duplicates)",
                map.path().display(),
                source_id(source),
            )),
        }
    }

    /// The descriptor of a line: given, or described from its image (with its block of atoms
    /// when the map's frames are blocks, [`LoopSettings::atoms`]).
    #[allow(clippy::type_complexity)]
    fn descriptor(
        &self,
        descriptor: Option<Vec<f64>>,
        image: Option<PathBuf>,
    ) -> std::result::Result<(Vec<f64>, Option<Vec<Vec<f64>>>), String> {
        let atoms = self.settings.atoms;
        let blocks = atoms != AtomSpec::One;
        match (descriptor, image) {
            (Some(_), None) if blocks => Err(format!(
                "this stream's frames are blocks of atoms (--atoms {atoms}), cut from each \
                 image: send \"image\" lines"
            )),
            (Some(d), None) => Ok((d, None)),
            (None, Some(path)) => match &self.extractor {
                Some(extractor) => {
                    let whole = load_grey(&path)
                        .and_then(|image| extractor.describe(&image))
                        .map_err(|e| super::common::error_line(&anyhow::Error::from(e)))?;
                    let block = blocks
                        .then(|| loop_atoms::image_block(extractor, &atoms, &path))
                        .transpose()
                        .map_err(|e| super::common::error_line(&e))?;
                    Ok((whole, block))
                }
                None => Err(format!(
                    "this stream uses --descriptor {}: send \"descriptor\" lines, or start it \
                     with an image descriptor such as --descriptor thumb:8x6",
                    self.spec
                )),
            },
            (Some(_), Some(_)) => Err("give \"descriptor\" or \"image\", not both".into()),
            (None, None) => Err("a frame needs \"descriptor\" or \"image\"".into()),
        }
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
            tau: record.tau,
            accepted: record.accepted,
            recent_past: record.recent_past,
            camera_step: record.camera_step,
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
    if args.save_every == Some(0) {
        bail!("--save-every must be at least 1");
    }
    let keyframe_settings = keyframe_settings(&args)?;
    interrupt::before_processing(match &args.map {
        Some(path) => format!(
            "stopped before any frame was processed; {} is unchanged",
            path.display()
        ),
        None => "stopped before any frame was processed".to_string(),
    });
    let map = match &args.map {
        Some(path) => Some(MapSession::open(
            path,
            args.descriptor,
            DescriptorSpec::File,
        )?),
        None => None,
    };
    let mut stream = Stream::open(&args, map, keyframe_settings)?;
    let failure = serve(&mut stream, args.save_every);
    if let Some(map) = &mut stream.map {
        match &stream.detector {
            Some(detector) => loop_map::save(map, detector, &mut stream.ids)?,
            None => eprintln!(
                "note: no frame was processed, map {} not written",
                map.path().display()
            ),
        }
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The keyframe test's settings: `keyframes`' selector ([`choose_selector`]) and defaults,
/// with `--content-stride`, `--keyframe-tau` and `--keyframe-lambda`.
fn keyframe_settings(args: &StreamArgs) -> Result<SelectorSettings> {
    let l1 = [
        ("--keyframe-tau", args.keyframe_tau.is_some()),
        ("--keyframe-lambda", args.keyframe_lambda.is_some()),
    ];
    let given = l1.iter().find(|(_, given)| *given).map(|(flag, _)| *flag);
    let lag = args.content_stride.map(|_| "--content-stride");
    let kind = choose_selector(args.keyframe_selector, lag, given, "--keyframe-selector l1")?;
    if kind == SelectorKind::ContentStride {
        let settings = StrideSettings::moving(args.content_stride.unwrap_or(MOVING_LAG));
        settings.validate()?;
        return Ok(SelectorSettings::ContentStride(settings));
    }
    let default = KeyframeSettings::default();
    let (tau, lambda) = (
        args.keyframe_tau.unwrap_or(default.tau),
        args.keyframe_lambda.unwrap_or(default.lambda),
    );
    if !(0.0..=1.0).contains(&tau) {
        bail!("--keyframe-tau must be in [0, 1], got {tau}");
    }
    if !(lambda.is_finite() && lambda > 0.0) {
        bail!("--keyframe-lambda must be finite and > 0, got {lambda}");
    }
    Ok(SelectorSettings::L1(KeyframeSettings {
        lambda,
        tau,
        ..default
    }))
}

impl Stream {
    /// The stream of `args`, continuing `map` when it exists: the detector and the keyframe
    /// selector are made at once when the dimension is known (a continued map, an image
    /// descriptor), else at the first frame.
    fn open(
        args: &StreamArgs,
        mut map: Option<MapSession>,
        keyframe_settings: SelectorSettings,
    ) -> Result<Stream> {
        let stored = stored_settings(map.as_ref())?;
        let method = args.detector.single_method(stored.method)?;
        let settings = args
            .detector
            .settings_over(stored, method)?
            .with_changes(&args.recent.changes())?
            .with_changes(&args.atoms.changes())?;
        let spec = map
            .as_ref()
            .map(MapSession::spec)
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
            (Some(m), _) if m.is_continued() => Some(
                keyframe_selector(
                    &keyframe_settings,
                    m.state().map_or(0, |s| s.dimension),
                    m.state(),
                )
                .with_context(|| format!("map {}: replaying its keyframes", m.path().display()))?,
            ),
            (_, Some(dim)) => Some(keyframe_selector(&keyframe_settings, dim, None)?),
            _ => None,
        };
        let detector = match (&mut map, spec.dim()) {
            (Some(m), _) if m.is_continued() => {
                Some(loop_map::detector(m, settings.clone(), 0, false)?)
            }
            (_, Some(dim)) => Some(LoopDetector::new(settings.clone(), dim)?),
            _ => None,
        };
        Ok(Stream {
            settings,
            spec,
            extractor,
            detector,
            ids: map.as_ref().map(MapSession::ids).unwrap_or_default(),
            first_frame: (map.as_ref())
                .and_then(|m| m.state().map(|s| s.first_frame))
                .unwrap_or(0),
            keyframes,
            keyframe_settings,
            map,
            duplicates: args.duplicates.policy(),
        })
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
                if let Err(e) = loop_map::save_progress(map, detector, &mut stream.ids) {
                    eprintln!("warning: {e:#}");
                }
            }
        }
    }
}
