//! `l1place keyframes`: online keyframe discovery over the frames of SOURCE... played in order,
//! by the content stride (the default: a frame every L = 6 frames that moved, one per run of
//! still frames) or the paper's ℓ1 selector (`--selector l1`, or any of its settings: a frame
//! is kept when the share its rule reads from the lasso code over the keyframes so far exceeds
//! τ); the one rule is [`choose_selector`]. Writes keyframes.csv and summary.json (with
//! coverage where ground truth allows, beside that of the content-blind stride keeping as many
//! frames), optionally copies the kept images; `--budget F` keeps at most a fraction F;
//! `--sweep` (ℓ1) instead draws the kept fraction against τ for thumbnail sizes 8×6 … 64×48
//! (the paper's Fig. 3) into sweep.png and sweep.csv, and coverage against kept fraction with
//! the stride's line into sweep-coverage.png.

use super::common::{self, emit, DescriptorArgs, DuplicateArgs, Duplicates, Loaded, OutputArgs};
use super::interrupt;
use anyhow::{bail, Context, Result};
use clap::Args;
use coverage::{coverage, truth, CoverageReport};
use l1place::datasets::map::{MapSession, MapState};
use l1place::eval::{csv::write_csv, plots};
use l1place::features::{BaseSpec, DescriptorSpec};
use l1place::tasks::content_stride::{StrideSettings, MOVING_LAG};
use l1place::tasks::keyframer::{
    choose_selector, select_keyframes_within_budget, BudgetChoice, Keyframer, SelectorKind,
    SelectorSettings,
};
use l1place::tasks::keyframes::{select, KeyframeRecord, KeyframeSettings};
use l1place::tasks::keyframes::{KeyframeRule, LambdaRule};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod coverage;

/// Thumbnail sizes of the sweep.
const SWEEP_SIZES: [(usize, usize); 4] = [(8, 6), (16, 12), (32, 24), (64, 48)];

/// Arguments of `l1place keyframes`.
#[derive(Debug, Args)]
pub struct KeyframesArgs {
    /// Image folders, image files, .txt lists, one .npy/.csv matrix, or `synthetic`.
    #[arg(required = true)]
    sources: Vec<String>,
    /// Descriptor: thumb:WxH[:patchK], hog:WxH, gist, centrist[:L], phog[:L], a concatenation
    /// such as centrist+gist*0.6, or file (SOURCE is a .npy/.csv matrix, one row per frame). GIST is the
    /// default: the l1 selector's λ and τ were chosen with it (the content stride reads no
    /// descriptor scale).
    #[arg(long, default_value = "gist")]
    descriptor: DescriptorSpec,
    /// Skip (and list in the summary) images that cannot be decoded, instead of stopping.
    #[arg(long)]
    skip_unreadable: bool,
    /// Seed of the built-in synthetic world (SOURCE = synthetic).
    #[arg(long, default_value_t = l1place::datasets::SyntheticConfig::default().seed)]
    seed: u64,
    /// Which selector keeps the keyframes: content-stride (the default: chosen in
    /// docs/decisions/25-keyframes-scale-free.md, fifth round, on rtabmap-corridor and the
    /// synthetic world under gist, hog:64x48 and thumb:8x6, and made the default in its sixth)
    /// or l1 (the paper's; any of --keyframe-tau, --keyframe-lambda, --lambda-rule, --decision
    /// or --sweep selects it too, and is an error with --selector content-stride or
    /// --content-stride) [default: content-stride].
    #[arg(long, alias = "keyframe-selector", value_enum)]
    selector: Option<SelectorKind>,
    /// The content stride's lag L (1 to 100): keep a frame when this many frames that moved
    /// have passed since the last keyframe, and one frame per run of still frames (a step
    /// below 0.05 of the mean step) [default: 6, chosen with the selector].
    #[arg(long, value_name = "FRAMES")]
    content_stride: Option<usize>,
    /// l1: keyframe threshold in [0, 1]: a frame whose share (of --decision) is strictly above
    /// it becomes a keyframe; spelled as in `stream` (`--tau` and `--innovation` are hidden
    /// aliases; elsewhere `--tau` is a loop score threshold) [default: 0.7].
    #[arg(long = "keyframe-tau", aliases = ["tau", "innovation"], value_name = "SHARE", allow_negative_numbers = true, conflicts_with = "sweep")]
    tau: Option<f64>,
    /// l1: sweep τ = 0.05 … 0.95 for thumbnails 8x6, 16x12, 32x24, 64x48 (ignores
    /// --descriptor).
    #[arg(long)]
    sweep: bool,
    /// l1: lasso weight: λ = LAMBDA/√n, n the descriptor length (per-coordinate, the default),
    /// or absolute with --lambda-rule absolute; spelled as in `stream` (`--lambda` is an alias)
    /// [default: 0.905].
    #[arg(
        long = "keyframe-lambda",
        alias = "lambda",
        value_name = "LAMBDA",
        allow_negative_numbers = true
    )]
    lambda: Option<f64>,
    /// l1: per-coordinate: λ = LAMBDA/√n; relative: λ = LAMBDA·‖[K I]ᵀb‖∞ per frame (below 1);
    /// absolute: λ = LAMBDA [default: per-coordinate].
    #[arg(long, value_enum)]
    lambda_rule: Option<LambdaRule>,
    /// l1: what is compared with the threshold: innovation (‖e‖₁/‖α‖₁) or concentration
    /// (1 − max_j |x_j|/‖α‖₁, the share the best keyframe does not carry); `--rule` is an
    /// alias [default: concentration].
    #[arg(long, alias = "rule", value_enum)]
    decision: Option<KeyframeRule>,
    /// Keep at most this fraction of the frames (0, 1]. The content stride lengthens its lag
    /// (from 6, or --content-stride, up to 100) to the shortest that fits, keeping the frames
    /// evenly spread; l1 raises τ until the most informative frames (highest shares) fit. Each
    /// try replays the whole sequence.
    #[arg(long, value_name = "FRACTION", conflicts_with_all = ["sweep", "map"], allow_negative_numbers = true)]
    budget: Option<f64>,
    /// Copy the kept image files into this folder.
    #[arg(long)]
    copy_to: Option<PathBuf>,
    /// Ground truth for coverage: matrix image (.bmp/.png), CSV of pairs, or aligned:TOL.
    #[arg(long)]
    gt: Option<String>,
    /// Keyframe map: continue with the keyframes stored in FILE when it exists (same
    /// --descriptor), and save every keyframe there at the end.
    #[arg(long, value_name = "FILE", conflicts_with = "sweep")]
    map: Option<PathBuf>,
    #[command(flatten)]
    duplicates: DuplicateArgs,
    #[command(flatten)]
    output: OutputArgs,
}

impl KeyframesArgs {
    /// The ℓ1 selector's settings at threshold `tau` (its defaults for the flags left out).
    fn l1_settings(&self, tau: f64) -> KeyframeSettings {
        let default = KeyframeSettings::default();
        KeyframeSettings {
            lambda: self.lambda.unwrap_or(default.lambda),
            tau,
            rule: self.decision.unwrap_or(default.rule),
            lambda_rule: self.lambda_rule.unwrap_or(default.lambda_rule),
        }
    }

    /// The selector of the run and its settings ([`choose_selector`]: --selector, else the
    /// content stride with --content-stride, else l1 with one of its flags, else the default).
    fn selector_settings(&self) -> Result<SelectorSettings> {
        let l1 = [
            ("--keyframe-tau", self.tau.is_some()),
            ("--keyframe-lambda", self.lambda.is_some()),
            ("--lambda-rule", self.lambda_rule.is_some()),
            ("--decision", self.decision.is_some()),
            ("--sweep", self.sweep),
        ];
        let given = l1.iter().find(|(_, given)| *given).map(|(flag, _)| *flag);
        let lag = self.content_stride.map(|_| "--content-stride");
        let settings = match choose_selector(self.selector, lag, given, "--selector l1")? {
            SelectorKind::ContentStride => SelectorSettings::ContentStride(StrideSettings::moving(
                self.content_stride.unwrap_or(MOVING_LAG),
            )),
            SelectorKind::L1 => SelectorSettings::L1(
                self.l1_settings(self.tau.unwrap_or(KeyframeSettings::default().tau)),
            ),
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Whether --gt pairs two traversals (`aligned:TOL`).
    fn aligned(&self) -> bool {
        self.gt
            .as_deref()
            .is_some_and(|g| g.starts_with("aligned:"))
    }

    /// The shared descriptor arguments for `spec`.
    fn descriptor_args(&self, spec: DescriptorSpec) -> DescriptorArgs {
        DescriptorArgs {
            descriptor: spec,
            skip_unreadable: self.skip_unreadable,
            seed: self.seed,
            density: l1place::datasets::SyntheticConfig::default().density,
        }
    }
}

/// What summary.json holds.
#[derive(Debug, Serialize)]
struct Summary {
    command: &'static str,
    sources: Vec<String>,
    frames: usize,
    kept: usize,
    kept_fraction: f64,
    /// Share of places (synthetic) or frames (along the route, with --gt) a kept frame shows.
    #[serde(skip_serializing_if = "Option::is_none")]
    coverage: Option<f64>,
    /// `places` (synthetic place labels) or `route` (tasks::coverage: --gt pairs, ±2 frames
    /// within a traversal, runs of near-identical images).
    #[serde(skip_serializing_if = "Option::is_none")]
    coverage_basis: Option<&'static str>,
    /// Coverage of the content-blind stride keeping as many frames, evenly spaced.
    #[serde(skip_serializing_if = "Option::is_none")]
    stride_coverage: Option<f64>,
    descriptor: String,
    /// The selector that kept the frames: `content_stride` or `l1`.
    selector: SelectorKind,
    /// l1: the threshold used (raised from --keyframe-tau by --budget when it had to be).
    #[serde(skip_serializing_if = "Option::is_none")]
    tau: Option<f64>,
    /// l1: λ, its rule and the decision.
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda_rule: Option<LambdaRule>,
    #[serde(skip_serializing_if = "Option::is_none")]
    decision: Option<KeyframeRule>,
    /// --budget, the largest kept fraction allowed.
    #[serde(skip_serializing_if = "Option::is_none")]
    budget: Option<f64>,
    /// The content stride's settings used (its lag lengthened by --budget when it had to be).
    #[serde(skip_serializing_if = "Option::is_none")]
    content_stride: Option<StrideSettings>,
    ground_truth: Option<String>,
    describe_seconds: f64,
    ms_per_frame: f64,
    steps_per_frame: f64,
    skipped: Vec<common::SkippedFrame>,
    /// Whether a signal (SIGINT, SIGTERM) stopped the run before its last frame: `frames` and
    /// the outputs cover the frames processed until then (no coverage).
    interrupted: bool,
    /// Frames the map already held and `--resume` skipped.
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed_skipped: Option<usize>,
}

/// One point of the sweep.
#[derive(Debug, Serialize)]
struct SweepPoint {
    descriptor: String,
    tau: f64,
    kept: usize,
    kept_fraction: f64,
    coverage: Option<f64>,
    /// Coverage of the stride keeping as many frames.
    stride_coverage: Option<f64>,
}

/// Runs `l1place keyframes`.
pub fn run(args: KeyframesArgs) -> Result<()> {
    let args = KeyframesArgs {
        descriptor: common::infer_descriptor(&args.sources, args.descriptor),
        ..args
    };
    let settings = args.selector_settings()?;
    if let Some(budget) = args
        .budget
        .filter(|b| !(b.is_finite() && *b > 0.0 && *b <= 1.0))
    {
        bail!("--budget must be a kept fraction in (0, 1], got {budget}");
    }
    if args.sweep && args.copy_to.is_some() {
        bail!("--copy-to needs one τ; it cannot be combined with --sweep");
    }
    if let Some(target) = &args.copy_to {
        common::check_copy_to(target, &args.sources)?;
    }
    let gt_file: Vec<PathBuf> = args
        .gt
        .as_deref()
        .filter(|g| !g.starts_with("aligned:"))
        .map(PathBuf::from)
        .into_iter()
        .collect();
    if args.sweep {
        return run_sweep(&args, &gt_file);
    }
    // The map's session (its write lock) is taken first, so a second writer is refused before
    // any work, and held until the map is saved.
    let map = (args.map.as_deref())
        .map(|path| MapSession::open(path, Some(args.descriptor), args.descriptor))
        .transpose()?;
    interrupt::before_processing(match &args.map {
        Some(path) => format!(
            "stopped before any frame was processed; {} is unchanged",
            path.display()
        ),
        None => "stopped before any frame was processed".to_string(),
    });
    let mut loaded = common::load(
        &args.sources,
        &gt_file,
        &args.descriptor_args(args.descriptor),
    )?;
    let truth = truth(args.gt.as_deref(), &loaded)?;
    let started = Instant::now();
    let mut session = map
        .map(|map| open_map(&args, map, &mut loaded, truth.is_some()))
        .transpose()?;
    let resumed_skipped = session.as_ref().and_then(|s| s.resumed_skipped);
    let (records, used, selector) = match args.budget {
        Some(budget) => {
            let chosen = within_budget(&settings, &loaded, budget)?;
            (chosen.records, chosen.settings, None)
        }
        None => {
            let (records, selector) = process_frames(&settings, &loaded, &session)?;
            (records, settings, Some(selector))
        }
    };
    let seconds = started.elapsed().as_secs_f64();
    let interrupted = records.len() < loaded.frames.len();
    if let (Some(selector), Some(session)) = (&selector, &mut session) {
        save_session(&mut session.map, &loaded, &records, selector)?;
    }
    let coverage = match interrupted {
        false => coverage(&records, &loaded, truth.as_ref(), args.aligned())?,
        true => None,
    };
    let summary = Summary {
        interrupted,
        resumed_skipped,
        ms_per_frame: seconds * 1e3 / records.len().max(1) as f64,
        ..summarize(&args, &used, &records, &loaded, coverage)
    };
    write_outputs(&args, &summary, &records, &loaded)
}

/// The summary of `records` (τ, timing and interruption filled in by the caller).
fn summarize(
    args: &KeyframesArgs,
    used: &SelectorSettings,
    records: &[KeyframeRecord],
    loaded: &Loaded,
    coverage: Option<CoverageReport>,
) -> Summary {
    let frames = records.len();
    let kept = records.iter().filter(|r| r.kept).count();
    let (l1, content_stride) = match used {
        SelectorSettings::L1(s) => (Some(s), None),
        SelectorSettings::ContentStride(s) => (None, Some(*s)),
    };
    Summary {
        command: "keyframes",
        sources: loaded.sources.clone(),
        frames,
        kept,
        kept_fraction: kept as f64 / frames.max(1) as f64,
        coverage: coverage.as_ref().map(|c| c.coverage),
        coverage_basis: coverage.as_ref().map(|c| c.basis),
        stride_coverage: coverage.as_ref().map(|c| c.stride),
        descriptor: args.descriptor.to_string(),
        selector: used.kind(),
        tau: l1.map(|s| s.tau),
        lambda: l1.map(|s| s.lambda),
        lambda_rule: l1.map(|s| s.lambda_rule),
        decision: l1.map(|s| s.rule),
        budget: args.budget,
        content_stride,
        ground_truth: args.gt.clone(),
        describe_seconds: loaded.describe_seconds,
        ms_per_frame: 0.0,
        steps_per_frame: records.iter().map(|r| r.steps).sum::<usize>() as f64
            / frames.max(1) as f64,
        skipped: common::skipped_list(&loaded.frames, None),
        interrupted: false,
        resumed_skipped: None,
    }
}

/// The keyframe map of `--map` and the frames the map already held that `--resume` skipped.
struct KeyframeMap {
    map: MapSession,
    resumed_skipped: Option<usize>,
}

/// Checks the map of `--map` against the frames, records the sources of the frames to play
/// and with `--resume` leaves out of `loaded` the frames it already holds.
fn open_map(
    args: &KeyframesArgs,
    mut map: MapSession,
    loaded: &mut Loaded,
    with_truth: bool,
) -> Result<KeyframeMap> {
    map.check_dimension(loaded.frames.dimension)?;
    if let Some(previous) = map.loaded().filter(|_| with_truth) {
        bail!(
            "coverage needs every keyframe among this run's frames; --map {} already holds {} keyframes from earlier runs",
            map.path().display(),
            previous.stored()
        );
    }
    let mut resumed_skipped = None;
    let mut sources = common::frame_sources(loaded, &args.descriptor_args(args.descriptor))?;
    let policy = args.duplicates.policy();
    let keep = common::plan_frames(&sources, &loaded.frames.names, policy, map.path(), |s| {
        map.holds(s)
    })?;
    if policy == Duplicates::Resume {
        resumed_skipped = Some(keep.iter().filter(|k| !**k).count());
        loaded.frames.retain(&keep);
        let mut flags = keep.iter();
        sources.retain(|_| flags.next().copied().unwrap_or(true));
    }
    for source in sources {
        map.push_source(source);
    }
    Ok(KeyframeMap {
        map,
        resumed_skipped,
    })
}

/// Plays every frame through one selector (continuing the map's keyframes), stopping early
/// on a signal.
fn process_frames(
    settings: &SelectorSettings,
    loaded: &Loaded,
    session: &Option<KeyframeMap>,
) -> Result<(Vec<KeyframeRecord>, Keyframer)> {
    let mut selector = match session.as_ref().and_then(|s| s.map.loaded()) {
        Some(map) => Keyframer::continued(
            settings,
            loaded.frames.dimension,
            &map.state.columns,
            &map.settings_json,
        )
        .with_context(|| format!("--map {}", session_path(session)))?,
        None => Keyframer::new(settings, loaded.frames.dimension)?,
    };
    let bar = common::progress_bar(loaded.frames.len(), "keyframes");
    let mut records = Vec::with_capacity(loaded.frames.len());
    interrupt::graceful();
    for (k, d) in loaded.frames.descriptors.iter().enumerate() {
        if interrupt::requested().is_some() {
            break;
        }
        records.push(
            selector
                .process(d)
                .with_context(|| loaded.frames.names[k].clone())?,
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok((records, selector))
}

/// The map file of `session` (for messages).
fn session_path(session: &Option<KeyframeMap>) -> String {
    session
        .as_ref()
        .map_or(String::new(), |s| s.map.path().display().to_string())
}

/// The records of [`select_keyframes_within_budget`] and the settings it settled on.
fn within_budget(
    settings: &SelectorSettings,
    loaded: &Loaded,
    budget: f64,
) -> Result<BudgetChoice> {
    let bar = common::progress_bar(0, "budget");
    let chosen = select_keyframes_within_budget(settings, &loaded.frames.descriptors, budget)
        .with_context(|| format!("--budget {budget}"))?;
    bar.finish_and_clear();
    Ok(chosen)
}

/// Saves every keyframe of the map of `--map` (its earlier ones, then this run's) atomically,
/// with the source of every frame processed (the map's, then this run's).
fn save_session(
    map: &mut MapSession,
    loaded: &Loaded,
    records: &[KeyframeRecord],
    selector: &Keyframer,
) -> Result<()> {
    let mut ids = map.ids();
    ids.extend(
        records
            .iter()
            .filter(|r| r.kept)
            .map(|r| loaded.frames.names[r.frame].clone()),
    );
    let state = MapState {
        dimension: loaded.frames.dimension,
        frames: map.frames_before() + records.len(),
        first_frame: 0,
        columns: selector.keyframe_columns().to_vec(),
        pending: Vec::new(),
        history: Vec::new(),
        explained: Vec::new(),
        chain: Default::default(),
        blocks: Vec::new(),
        null_limits: Vec::new(),
    };
    map.save(&mut ids, selector.map_json()?, state)
        .with_context(|| format!("cannot save map {}", map.path().display()))
}

/// Writes keyframes.csv, summary.json and the kept images, and prints the summary.
fn write_outputs(
    args: &KeyframesArgs,
    summary: &Summary,
    records: &[KeyframeRecord],
    loaded: &Loaded,
) -> Result<()> {
    let folder = args.output.folder("keyframes")?;
    write_csv(
        &folder.join("keyframes.csv"),
        &["frame", "file", "innovation_share", "share", "kept"],
        records.iter().map(|r| {
            vec![
                loaded.frames.position(r.frame).to_string(),
                loaded.frames.names[r.frame].clone(),
                r.innovation_share.to_string(),
                r.share.to_string(),
                r.kept.to_string(),
            ]
        }),
    )?;
    if let Some(target) = &args.copy_to {
        copy_kept(records, loaded, target)?;
    }
    common::write_json(&folder.join("summary.json"), summary)?;
    if args.output.json {
        emit(&serde_json::to_string_pretty(summary)?);
        return Ok(());
    }
    let by = match (&summary.content_stride, summary.tau, summary.lambda_rule) {
        (Some(stride), _, _) => format!("by the content stride (L = {})", stride.lag),
        (None, Some(tau), Some(rule)) => format!(
            "by l1 at τ={tau:.3} λ={} ({})",
            summary.lambda.unwrap_or(f64::NAN),
            lambda_rule_name(rule)
        ),
        _ => "by l1".to_string(),
    };
    let mut line = format!(
        "keyframes {} frames ({}), kept {} ({:.3}) {by}",
        summary.frames, summary.descriptor, summary.kept, summary.kept_fraction,
    );
    if let (Some(c), Some(b), Some(s)) = (
        summary.coverage,
        summary.coverage_basis,
        summary.stride_coverage,
    ) {
        line.push_str(&format!(
            "  coverage {c:.3} ({b}); a stride keeping as many: {s:.3}"
        ));
    }
    emit(&line);
    if let Some(target) = &args.copy_to {
        emit(&format!("  kept images copied to {}", target.display()));
    }
    emit(&format!("  outputs in {}", folder.display()));
    Ok(())
}

fn lambda_rule_name(rule: LambdaRule) -> &'static str {
    match rule {
        LambdaRule::PerCoordinate => "per coordinate",
        LambdaRule::Relative => "relative",
        LambdaRule::Absolute => "absolute",
    }
}

/// Copies the kept frames' files into `target` (temporary file + rename per copy).
fn copy_kept(records: &[KeyframeRecord], loaded: &Loaded, target: &Path) -> Result<()> {
    if loaded.frames.world.is_some() || loaded.frames.spec == DescriptorSpec::File {
        bail!("--copy-to needs image files as SOURCE; these frames have no files");
    }
    std::fs::create_dir_all(target)
        .with_context(|| format!("cannot create {}", target.display()))?;
    let mut used = HashSet::new();
    for r in records.iter().filter(|r| r.kept) {
        let source = Path::new(&loaded.frames.names[r.frame]);
        let name = source
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("frame-{}", r.frame));
        // Two folders may hold equal file names (e.g. two seasons): prefix the frame index.
        let name = if used.insert(name.clone()) {
            name
        } else {
            format!("{:06}-{name}", r.frame)
        };
        let bytes =
            std::fs::read(source).with_context(|| format!("cannot read {}", source.display()))?;
        let destination = target.join(&name);
        l1place::atomic::write(&destination, &bytes)
            .with_context(|| format!("cannot write {}", destination.display()))?;
    }
    Ok(())
}

/// Kept fraction (and coverage) against τ for the four thumbnail sizes.
fn run_sweep(args: &KeyframesArgs, gt_file: &[PathBuf]) -> Result<()> {
    let taus: Vec<f64> = (1..=19).map(|k| k as f64 * 0.05).collect();
    let mut points = Vec::new();
    let mut sources = Vec::new();
    for (w, h) in SWEEP_SIZES {
        let spec = DescriptorSpec::Base(BaseSpec::Thumb {
            width: w,
            height: h,
            patch_norm: None,
        });
        let loaded = common::load(&args.sources, gt_file, &args.descriptor_args(spec))?;
        points.extend(sweep_size(args, &loaded, &spec, &taus)?);
        sources = loaded.sources.clone();
    }
    let folder = args.output.folder("keyframes-sweep")?;
    write_csv(
        &folder.join("sweep.csv"),
        &[
            "descriptor",
            "tau",
            "kept",
            "kept_fraction",
            "coverage",
            "stride_coverage",
        ],
        points.iter().map(|p| {
            let optional = |v: Option<f64>| v.map_or(String::new(), |c| c.to_string());
            vec![
                p.descriptor.clone(),
                p.tau.to_string(),
                p.kept.to_string(),
                p.kept_fraction.to_string(),
                optional(p.coverage),
                optional(p.stride_coverage),
            ]
        }),
    )?;
    plot_sweep(&folder, &points)?;
    #[derive(Serialize)]
    struct SweepSummary<'a> {
        command: &'static str,
        sources: Vec<String>,
        lambda: f64,
        lambda_rule: LambdaRule,
        ground_truth: Option<String>,
        sweep: &'a [SweepPoint],
    }
    let l1 = args.l1_settings(KeyframeSettings::default().tau);
    let summary = SweepSummary {
        command: "keyframes --sweep",
        sources,
        lambda: l1.lambda,
        lambda_rule: l1.lambda_rule,
        ground_truth: args.gt.clone(),
        sweep: &points,
    };
    common::write_json(&folder.join("summary.json"), &summary)?;
    if args.output.json {
        emit(&serde_json::to_string_pretty(&summary)?);
    } else {
        print_sweep(args, &points, &folder);
    }
    Ok(())
}

/// The sweep's points for one thumbnail size, one per τ (run in parallel).
fn sweep_size(
    args: &KeyframesArgs,
    loaded: &Loaded,
    spec: &DescriptorSpec,
    taus: &[f64],
) -> Result<Vec<SweepPoint>> {
    let truth = truth(args.gt.as_deref(), loaded)?;
    let bar = common::progress_bar(taus.len(), &spec.to_string());
    let results: Vec<Result<SweepPoint>> = taus
        .par_iter()
        .map(|&tau| {
            let records = select(&args.l1_settings(tau), &loaded.frames.descriptors)?;
            let kept = records.iter().filter(|r| r.kept).count();
            let report = coverage(&records, loaded, truth.as_ref(), args.aligned())?;
            bar.inc(1);
            Ok(SweepPoint {
                descriptor: spec.to_string(),
                tau,
                kept,
                kept_fraction: kept as f64 / records.len().max(1) as f64,
                coverage: report.as_ref().map(|c| c.coverage),
                stride_coverage: report.as_ref().map(|c| c.stride),
            })
        })
        .collect();
    bar.finish_and_clear();
    results.into_iter().collect()
}

/// sweep.png (kept fraction against τ per size) and, with coverage, sweep-coverage.png
/// (coverage against kept fraction per size, and the stride's at the same fractions).
fn plot_sweep(folder: &Path, points: &[SweepPoint]) -> Result<()> {
    let mut names: Vec<&str> = points.iter().map(|p| p.descriptor.as_str()).collect();
    names.dedup();
    fn of<'a>(points: &'a [SweepPoint], name: &'a str) -> impl Iterator<Item = &'a SweepPoint> {
        points.iter().filter(move |p| p.descriptor == name)
    }
    let kept: Vec<(&str, Vec<(f64, f64)>)> = names
        .iter()
        .map(|&n| (n, of(points, n).map(|p| (p.tau, p.kept_fraction)).collect()))
        .collect();
    plots::plot_lines(
        &folder.join("sweep.png"),
        "keyframes: kept fraction against τ",
        "τ (share threshold)",
        "kept fraction",
        &kept,
    )?;
    if points.iter().any(|p| p.coverage.is_none()) {
        return Ok(());
    }
    let by_fraction = |pts: Vec<(f64, f64)>| {
        let mut pts = pts;
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let mut series: Vec<(&str, Vec<(f64, f64)>)> = names
        .iter()
        .map(|&n| {
            let pts = of(points, n).filter_map(|p| Some((p.kept_fraction, p.coverage?)));
            (n, by_fraction(pts.collect()))
        })
        .collect();
    let stride_points = points
        .iter()
        .filter_map(|p| Some((p.kept_fraction, p.stride_coverage?)));
    series.push((
        "stride (same kept fraction)",
        by_fraction(stride_points.collect()),
    ));
    plots::plot_lines(
        &folder.join("sweep-coverage.png"),
        "keyframes: coverage against kept fraction",
        "kept fraction",
        "coverage",
        &series,
    )?;
    Ok(())
}

/// The sweep's short summary: kept fraction at three thresholds per size.
fn print_sweep(args: &KeyframesArgs, points: &[SweepPoint], folder: &Path) {
    let l1 = args.l1_settings(KeyframeSettings::default().tau);
    emit(&format!(
        "keyframes sweep, λ={} ({})",
        l1.lambda,
        lambda_rule_name(l1.lambda_rule)
    ));
    let mut names: Vec<&str> = points.iter().map(|p| p.descriptor.as_str()).collect();
    names.dedup();
    for name in names {
        let at = |t: f64| {
            points
                .iter()
                .find(|p| p.descriptor == name && (p.tau - t).abs() < 1e-9)
                .map_or(f64::NAN, |p| p.kept_fraction)
        };
        emit(&format!(
            "  {name:<14} kept fraction at τ=0.25 {:.3}  0.5 {:.3}  0.75 {:.3}",
            at(0.25),
            at(0.5),
            at(0.75)
        ));
    }
    emit(&format!("  outputs in {}", folder.display()));
}
