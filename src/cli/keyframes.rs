//! `l1place keyframes`: online keyframe discovery over the frames of SOURCE... played in order
//! (a frame is kept when its innovation share against the keyframes so far exceeds τ). Writes
//! keyframes.csv and summary.json (with coverage where ground truth allows), optionally copies
//! the kept images; `--sweep` instead draws the kept fraction against τ for thumbnail sizes
//! 8×6 … 64×48 (the paper's Fig. 3) into sweep.png and sweep.csv.

use super::common::{self, emit, DescriptorArgs, DuplicateArgs, Duplicates, Loaded, OutputArgs};
use super::interrupt;
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::map::{MapLock, MapState, PlaceMap};
use l1place::datasets::{FrameSource, GroundTruth, GroundTruthSpec, SourceIndex};
use l1place::eval::{csv::write_csv, plots};
use l1place::features::{BaseSpec, DescriptorSpec};
use l1place::tasks::keyframes::{
    ground_truth_coverage, place_coverage, select, KeyframeRecord, KeyframeSettings,
};
use l1place::tasks::keyframes::{KeyframeRule, KeyframeSelector, LambdaRule};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Saves every keyframe (the map's earlier ones, then this run's) atomically, with the sources
/// of every frame processed (`sources`: the map's, then this run's, one per record).
fn save_keyframe_map(
    path: &Path,
    args: &KeyframesArgs,
    loaded: &Loaded,
    records: &[KeyframeRecord],
    selector: &KeyframeSelector,
    previous: Option<PlaceMap>,
    sources: Vec<FrameSource>,
) -> Result<()> {
    let (mut ids, frames_before) = previous.map_or((Vec::new(), 0), |m| (m.ids, m.state.frames));
    ids.extend(
        records
            .iter()
            .filter(|r| r.kept)
            .map(|r| loaded.frames.names[r.frame].clone()),
    );
    let map = PlaceMap {
        spec: args.descriptor.to_string(),
        ids,
        settings_json: serde_json::to_string(selector.settings())?,
        state: MapState {
            dimension: loaded.frames.dimension,
            frames: frames_before + records.len(),
            first_frame: 0,
            columns: selector.keyframe_columns().to_vec(),
            pending: Vec::new(),
            history: Vec::new(),
            explained: Vec::new(),
        },
        sources,
    };
    map.save(path)
        .with_context(|| format!("cannot save map {}", path.display()))
}

/// Thumbnail sizes of the sweep.
const SWEEP_SIZES: [(usize, usize); 4] = [(8, 6), (16, 12), (32, 24), (64, 48)];

/// Arguments of `l1place keyframes`.
#[derive(Debug, Args)]
pub struct KeyframesArgs {
    /// Image folders, image files, .txt lists, one .npy/.csv matrix, or `synthetic`.
    #[arg(required = true)]
    sources: Vec<String>,
    /// Descriptor: thumb:WxH[:patchK], hog:WxH, gist, centrist[:L], phog[:L], a concatenation
    /// such as centrist+gist*0.6, or file (SOURCE is a .npy/.csv matrix, one row per frame). GIST is the default: the default λ and τ were chosen with it.
    #[arg(long, default_value = "gist")]
    descriptor: DescriptorSpec,
    /// Skip (and list in the summary) images that cannot be decoded, instead of stopping.
    #[arg(long)]
    skip_unreadable: bool,
    /// Seed of the built-in synthetic world (SOURCE = synthetic).
    #[arg(long, default_value_t = l1place::datasets::SyntheticConfig::default().seed)]
    seed: u64,
    /// Innovation-share threshold in [0, 1]: a frame whose share ‖e‖₁/‖α‖₁ is strictly above
    /// it becomes a keyframe (`--tau` is an alias; elsewhere τ is a score threshold).
    #[arg(long = "innovation", visible_alias = "tau", value_name = "SHARE", default_value_t = KeyframeSettings::default().tau, allow_negative_numbers = true, conflicts_with = "sweep")]
    tau: f64,
    /// Sweep τ = 0.05 … 0.95 for thumbnails 8x6, 16x12, 32x24, 64x48 (ignores --descriptor).
    #[arg(long)]
    sweep: bool,
    /// Lasso weight λ (> 0; absolute by default, below 1 with --lambda-rule relative).
    #[arg(long, default_value_t = KeyframeSettings::default().lambda, allow_negative_numbers = true)]
    lambda: f64,
    /// relative: λ = LAMBDA·‖[K I]ᵀb‖∞ per frame; absolute: λ = LAMBDA.
    #[arg(long, value_enum, default_value_t = KeyframeSettings::default().lambda_rule)]
    lambda_rule: LambdaRule,
    /// What is compared with the threshold: innovation (‖e‖₁/‖α‖₁) or concentration
    /// (1 − max_j |x_j|/‖α‖₁, the share the best keyframe does not carry).
    #[arg(long, value_enum, default_value_t = KeyframeSettings::default().rule)]
    rule: KeyframeRule,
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
    /// Share of places (synthetic) or frames (loop ground truth) represented by a kept frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    coverage: Option<f64>,
    /// `places` (synthetic place labels) or `ground_truth` (frames covered through --gt).
    #[serde(skip_serializing_if = "Option::is_none")]
    coverage_basis: Option<&'static str>,
    descriptor: String,
    tau: f64,
    lambda: f64,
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
}

/// Runs `l1place keyframes`.
pub fn run(args: KeyframesArgs) -> Result<()> {
    let args = KeyframesArgs {
        descriptor: common::infer_descriptor(&args.sources, args.descriptor),
        ..args
    };
    let settings = KeyframeSettings {
        lambda: args.lambda,
        tau: args.tau,
        rule: args.rule,
        lambda_rule: args.lambda_rule,
    };
    settings.validate()?;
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
    // The write lock is taken first (a second writer is refused before any work) and held
    // until the map is saved.
    let _lock = args.map.as_deref().map(MapLock::acquire).transpose()?;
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
    let truth = truth(&args, &loaded)?;
    let started = Instant::now();
    let bar = common::progress_bar(loaded.frames.len(), "keyframes");
    let previous = match &args.map {
        Some(path) => PlaceMap::open(path)?,
        None => None,
    };
    if let (Some(map), Some(path)) = (&previous, &args.map) {
        map.check_spec(&args.descriptor)
            .and_then(|_| map.check_dimension(loaded.frames.dimension))
            .with_context(|| format!("map {}", path.display()))?;
        if truth.is_some() {
            bail!(
                "coverage needs every keyframe among this run's frames; --map {} already holds {} keyframes from earlier runs",
                path.display(),
                map.stored()
            );
        }
    }
    let mut sources = Vec::new();
    let mut resumed_skipped = None;
    if let Some(path) = &args.map {
        let mut held = previous
            .as_ref()
            .map_or_else(Vec::new, |m| m.sources.clone());
        held.resize(
            previous
                .as_ref()
                .map_or(0, |m| m.state.frames)
                .max(held.len()),
            FrameSource::Unknown,
        );
        let index = SourceIndex::new(&held);
        sources = common::frame_sources(&loaded, &args.descriptor_args(args.descriptor))?;
        let policy = args.duplicates.policy();
        let keep = common::plan_frames(&sources, &loaded.frames.names, policy, path, |s| {
            index.find(s)
        })?;
        if policy == Duplicates::Resume {
            resumed_skipped = Some(keep.iter().filter(|k| !**k).count());
            loaded.frames.retain(&keep);
            let mut flags = keep.iter();
            sources.retain(|_| flags.next().copied().unwrap_or(true));
        }
        held.extend(sources);
        sources = held;
    }
    let mut selector = match &previous {
        Some(map) => KeyframeSelector::with_keyframes(
            settings.clone(),
            loaded.frames.dimension,
            &map.state.columns,
        )?,
        None => KeyframeSelector::new(settings.clone(), loaded.frames.dimension)?,
    };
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
    let seconds = started.elapsed().as_secs_f64();
    let interrupted = records.len() < loaded.frames.len();
    if let Some(path) = &args.map {
        let frames_before = previous.as_ref().map_or(0, |m| m.state.frames);
        sources.truncate(frames_before + records.len());
        save_keyframe_map(path, &args, &loaded, &records, &selector, previous, sources)?;
    }
    let (coverage, basis) = match interrupted {
        false => coverage(&records, &loaded, truth.as_ref()),
        true => (None, None),
    };
    let frames = records.len();
    let kept = records.iter().filter(|r| r.kept).count();
    let summary = Summary {
        command: "keyframes",
        sources: loaded.sources.clone(),
        frames,
        kept,
        kept_fraction: kept as f64 / frames.max(1) as f64,
        coverage,
        coverage_basis: basis,
        descriptor: args.descriptor.to_string(),
        tau: args.tau,
        lambda: args.lambda,
        ground_truth: args.gt.clone(),
        describe_seconds: loaded.describe_seconds,
        ms_per_frame: seconds * 1e3 / frames.max(1) as f64,
        steps_per_frame: records.iter().map(|r| r.steps).sum::<usize>() as f64
            / frames.max(1) as f64,
        skipped: common::skipped_list(&loaded.frames, None),
        interrupted,
        resumed_skipped,
    };
    let folder = args.output.folder("keyframes")?;
    write_csv(
        &folder.join("keyframes.csv"),
        &["frame", "file", "innovation_share", "kept"],
        records.iter().map(|r| {
            vec![
                loaded.frames.position(r.frame).to_string(),
                loaded.frames.names[r.frame].clone(),
                r.innovation_share.to_string(),
                r.kept.to_string(),
            ]
        }),
    )?;
    if let Some(target) = &args.copy_to {
        copy_kept(&records, &loaded, target)?;
    }
    common::write_json(&folder.join("summary.json"), &summary)?;
    if args.output.json {
        emit(&serde_json::to_string_pretty(&summary)?);
    } else {
        let mut line = format!(
            "keyframes {} frames ({}), kept {} ({:.3}) at τ={} λ={}",
            frames, summary.descriptor, kept, summary.kept_fraction, args.tau, args.lambda
        );
        if let (Some(c), Some(b)) = (coverage, basis) {
            line.push_str(&format!("  coverage {c:.3} ({b})"));
        }
        emit(&line);
        if let Some(target) = &args.copy_to {
            emit(&format!("  kept images copied to {}", target.display()));
        }
        emit(&format!("  outputs in {}", folder.display()));
    }
    Ok(())
}

/// Ground truth from --gt (loop setting), if given.
fn truth(args: &KeyframesArgs, loaded: &Loaded) -> Result<Option<GroundTruth>> {
    match &args.gt {
        Some(spec) => Ok(Some(
            spec.parse::<GroundTruthSpec>()?
                .load_loop(loaded.frames.source_frames, None, 0)
                .with_context(|| format!("ground truth {spec}"))?,
        )),
        None => Ok(None),
    }
}

/// Coverage by --gt, else by the synthetic world's place labels, else none.
fn coverage(
    records: &[KeyframeRecord],
    loaded: &Loaded,
    truth: Option<&GroundTruth>,
) -> (Option<f64>, Option<&'static str>) {
    // Indexed by source position: a skipped frame is a frame not kept.
    let mut kept = vec![false; loaded.frames.source_frames.max(records.len())];
    for r in records {
        kept[loaded.frames.position(r.frame)] = r.kept;
    }
    match (truth, &loaded.frames.world) {
        (Some(t), _) => (Some(ground_truth_coverage(&kept, t)), Some("ground_truth")),
        (None, Some(world)) => (Some(place_coverage(&kept, &world.place)), Some("places")),
        (None, None) => (None, None),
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
    let mut series = Vec::new();
    let mut sources = Vec::new();
    for (w, h) in SWEEP_SIZES {
        let spec = DescriptorSpec::Base(BaseSpec::Thumb {
            width: w,
            height: h,
            patch_norm: None,
        });
        let descriptor = args.descriptor_args(spec);
        let loaded = common::load(&args.sources, gt_file, &descriptor)?;
        let truth = truth(args, &loaded)?;
        let bar = common::progress_bar(taus.len(), &format!("{w}x{h}"));
        let results: Vec<Result<SweepPoint>> = taus
            .par_iter()
            .map(|&tau| {
                let settings = KeyframeSettings {
                    lambda: args.lambda,
                    tau,
                    rule: args.rule,
                    lambda_rule: args.lambda_rule,
                };
                let records = select(&settings, &loaded.frames.descriptors)?;
                let kept = records.iter().filter(|r| r.kept).count();
                let (coverage, _) = coverage(&records, &loaded, truth.as_ref());
                bar.inc(1);
                Ok(SweepPoint {
                    descriptor: spec.to_string(),
                    tau,
                    kept,
                    kept_fraction: kept as f64 / records.len().max(1) as f64,
                    coverage,
                })
            })
            .collect();
        bar.finish_and_clear();
        let results = results.into_iter().collect::<Result<Vec<_>>>()?;
        series.push((
            format!("thumb {w}×{h}"),
            results
                .iter()
                .map(|p| (p.tau, p.kept_fraction))
                .collect::<Vec<_>>(),
        ));
        sources = loaded.sources.clone();
        points.extend(results);
    }
    let folder = args.output.folder("keyframes-sweep")?;
    write_csv(
        &folder.join("sweep.csv"),
        &["descriptor", "tau", "kept", "kept_fraction", "coverage"],
        points.iter().map(|p| {
            vec![
                p.descriptor.clone(),
                p.tau.to_string(),
                p.kept.to_string(),
                p.kept_fraction.to_string(),
                p.coverage.map_or(String::new(), |c| c.to_string()),
            ]
        }),
    )?;
    let refs: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(name, pts)| (name.as_str(), pts.clone()))
        .collect();
    plots::plot_lines(
        &folder.join("sweep.png"),
        "keyframes: kept fraction against τ",
        "τ (innovation-share threshold)",
        "kept fraction",
        &refs,
    )?;
    #[derive(Serialize)]
    struct SweepSummary<'a> {
        command: &'static str,
        sources: Vec<String>,
        lambda: f64,
        ground_truth: Option<String>,
        sweep: &'a [SweepPoint],
    }
    let summary = SweepSummary {
        command: "keyframes --sweep",
        sources,
        lambda: args.lambda,
        ground_truth: args.gt.clone(),
        sweep: &points,
    };
    common::write_json(&folder.join("summary.json"), &summary)?;
    if args.output.json {
        emit(&serde_json::to_string_pretty(&summary)?);
    } else {
        emit(&format!("keyframes sweep, λ={}", args.lambda));
        for (name, pts) in &series {
            let at = |t: f64| {
                pts.iter()
                    .find(|p| (p.0 - t).abs() < 1e-9)
                    .map_or(f64::NAN, |p| p.1)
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
    Ok(())
}
