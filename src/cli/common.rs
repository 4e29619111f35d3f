//! Pieces shared by the subcommands: descriptor and output arguments, the descriptor a SOURCE
//! implies (a `.npy`/`.csv` matrix is `file`), progress bars, loading frames with a bar, the run
//! folder, atomic JSON output, checks of output targets before a run, the skipped-frame list of
//! summaries, solver-status counts and the one-line error message (each cause printed once).
//!
//! **Defaults, one rule.** Each command's default descriptor is the one its default λ and τ
//! were chosen with (hog:64x48 for `loops`, `match` and `describe`; gist for `categorize` and
//! `keyframes`), and a feature-matrix SOURCE is always read as `file`. λ is relative to
//! λ₀ = ‖Dᵀb‖∞ of each frame where a frame is coded against a growing map (`loops`, `match`,
//! `stream`: the same sparsity whatever the descriptor's length) and absolute where it was
//! chosen for one descriptor (`categorize`, `keyframes`, `solve`); every `--lambda` help says
//! which. [`LAMBDA_RULE_HELP`] is that rule, printed below each command's options.

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use l1place::datasets::{
    load_frames, parse_sources, unmatched_excludes, FrameSource, Frames, Source, SyntheticConfig,
};
use l1place::features::DescriptorSpec;
use l1place::tasks::Method;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The defaults rule, shown after the options of every command that takes a descriptor or λ.
pub const LAMBDA_RULE_HELP: &str = "Defaults: the descriptor is the one the command's λ and τ \
were chosen with (hog:64x48 for loops, match, describe; centrist:2:scales2+gist*0.6 for \
categorize, gist \
for keyframes); a .npy/.csv SOURCE is a feature matrix and is read as --descriptor file. λ is \
relative to λ₀ = ‖Dᵀb‖∞ of each frame in loops, match and stream (--lambda-rule absolute to \
give λ itself) and of each test image in categorize, per coordinate (λ/√n) in keyframes --selector l1, and \
absolute in solve.";

/// Whether `--descriptor` was spelled out on the command line, recorded once by the parser
/// ([`note_descriptor_given`]); unset (a run built by `demo`) counts as not given.
static DESCRIPTOR_GIVEN: OnceLock<bool> = OnceLock::new();

/// Records whether the command line spelled out `--descriptor` (clap's value source).
pub fn note_descriptor_given(given: bool) {
    let _ = DESCRIPTOR_GIVEN.set(given);
}

/// Whether `--descriptor` was spelled out on the command line.
pub fn descriptor_given() -> bool {
    DESCRIPTOR_GIVEN.get().copied().unwrap_or(false)
}

/// The descriptor `sources` are read with: `file` when they are one `.npy`/`.csv` feature
/// matrix (the extension says so) and `--descriptor` was left at its default, `given`
/// otherwise (an image descriptor spelled out for a matrix is then refused where it is
/// checked: by a map built with another descriptor, or by the reader, naming both).
pub fn infer_descriptor(sources: &[String], given: DescriptorSpec) -> DescriptorSpec {
    let matrix = matches!(parse_sources(sources), Ok(Source::Matrix(_)));
    if matrix && !descriptor_given() {
        DescriptorSpec::File
    } else {
        given
    }
}

/// Refuses a reference set of one frame: every query would match it.
pub fn refuse_one_frame(frames: usize, sources: &[String]) -> Result<()> {
    if frames == 1 {
        anyhow::bail!(
            "the reference set {} holds one frame: every query would match it; give the \
             reference traversal (a folder, a list or several images)",
            sources.join(" ")
        );
    }
    Ok(())
}

/// Checks before a run that `target` can take the files a run will write there: it is (or
/// can be created as) a folder and a file can be written in it.
pub fn check_output_folder(target: &Path, flag: &str) -> Result<()> {
    if target.exists() && !target.is_dir() {
        anyhow::bail!("{flag} {}: not a folder", target.display());
    }
    std::fs::create_dir_all(target)
        .with_context(|| format!("{flag} {}: cannot create the folder", target.display()))?;
    let probe = target.join(format!(".l1place-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("{flag} {}: cannot write there", target.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Checks before a run that `--copy-to target` can be honoured: `sources` are image files
/// (a matrix or the synthetic world has no files to copy) and `target` is a writable folder.
pub fn check_copy_to(target: &Path, sources: &[String]) -> Result<()> {
    if !matches!(parse_sources(sources), Ok(Source::Images(_))) {
        anyhow::bail!(
            "--copy-to needs image files as SOURCE; {} has no files to copy into {}",
            sources.join(" "),
            target.display()
        );
    }
    check_output_folder(target, "--copy-to")
}

/// How frames become descriptors.
#[derive(Debug, Clone, Args)]
pub struct DescriptorArgs {
    /// Descriptor: thumb:WxH[:patchK], hog:WxH[:shiftS|:shiftAxB][:patchK] (cells max-pooled over
    /// S, or A across and B down; the image patch-normalised first), gist, centrist[:L],
    /// phog[:L], a concatenation such as centrist+gist*0.6 (PART[^P][*W] joined by +), or file
    /// (SOURCE is a .npy/.csv matrix, one row per frame; inferred from the extension).
    #[arg(long, default_value = "hog:64x48")]
    pub descriptor: DescriptorSpec,
    /// Skip (and list in the summary) images that cannot be decoded, instead of stopping.
    #[arg(long)]
    pub skip_unreadable: bool,
    /// Seed of the built-in synthetic world (SOURCE = synthetic).
    #[arg(long, default_value_t = SyntheticConfig::default().seed)]
    pub seed: u64,
    /// Frame density of the built-in synthetic world (the inverse of the camera's speed, in
    /// (0, 16]): 2 records twice as many frames over the same route.
    #[arg(long, default_value_t = SyntheticConfig::default().density)]
    pub density: f64,
}

impl DescriptorArgs {
    /// The same arguments with the descriptor `sources` imply ([`infer_descriptor`]).
    pub fn for_sources(self, sources: &[String]) -> Self {
        DescriptorArgs {
            descriptor: infer_descriptor(sources, self.descriptor),
            ..self
        }
    }
}

/// Where results go.
#[derive(Debug, Clone, Args)]
pub struct OutputArgs {
    /// Output folder for summary.json, CSVs and plots (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary JSON on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
}

impl OutputArgs {
    /// The output folder, created if needed.
    pub fn folder(&self, command: &str) -> Result<PathBuf> {
        let folder = match &self.out {
            Some(path) => path.clone(),
            None => {
                let stamp = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map(|d| d.as_millis())
                    .unwrap_or(0);
                PathBuf::from("runs").join(format!("{command}-{stamp}"))
            }
        };
        std::fs::create_dir_all(&folder)
            .with_context(|| format!("cannot create output folder {}", folder.display()))?;
        Ok(folder)
    }
}

/// A progress bar on stderr for `total` items; hidden when stderr is not a terminal.
pub fn progress_bar(total: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    let style =
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})")
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar
}

/// Frames loaded from the command line's sources, with how long description took.
pub struct Loaded {
    /// The descriptors and their provenance.
    pub frames: Frames,
    /// The sources as given.
    pub sources: Vec<String>,
    /// Wall time of reading and describing, seconds.
    pub describe_seconds: f64,
}

/// [`load`] leaving out a ground-truth file and the user's `--exclude` entries, each of which
/// must leave out at least one image of `sources` (a bare file name matches within them).
pub fn load_excluding(
    sources: &[String],
    truth: &[PathBuf],
    user: &[PathBuf],
    args: &DescriptorArgs,
) -> Result<Loaded> {
    if !user.is_empty() {
        let Source::Images(images) = parse_sources(sources)? else {
            anyhow::bail!(
                "--exclude applies to image sources only ({})",
                sources.join(" ")
            );
        };
        if let Some(entry) = unmatched_excludes(&images, user).first() {
            anyhow::bail!(
                "--exclude {}: matches no image of {}",
                entry.display(),
                sources.join(" ")
            );
        }
    }
    load(sources, &[truth, user].concat(), args)
}

/// Parses `sources` (minus `exclude`), decodes and describes them with a progress bar.
pub fn load(sources: &[String], exclude: &[PathBuf], args: &DescriptorArgs) -> Result<Loaded> {
    let source: Source = parse_sources(sources)?.excluding(exclude);
    let synthetic = SyntheticConfig {
        seed: args.seed,
        density: args.density,
        ..SyntheticConfig::default()
    };
    let started = Instant::now();
    let bar = progress_bar(0, "describe");
    let frames = load_frames(
        &source,
        args.descriptor,
        &synthetic,
        args.skip_unreadable,
        &|done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )
    .with_context(|| format!("reading {}", sources.join(" ")))?;
    bar.finish_and_clear();
    for (path, reason) in &frames.skipped {
        eprintln!("warning: skipped {}: {reason}", path.display());
    }
    Ok(Loaded {
        frames,
        sources: sources.to_vec(),
        describe_seconds: started.elapsed().as_secs_f64(),
    })
}

/// Writes `value` as pretty JSON to `path` atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    l1place::atomic::write(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Prints `text` on stdout; a closed pipe (e.g. `| head`) ends the program quietly.
pub fn emit(text: &str) {
    let mut out = std::io::stdout().lock();
    if writeln!(out, "{text}").and_then(|_| out.flush()).is_err() {
        std::process::exit(0);
    }
}

/// A frame left out by `--skip-unreadable`: a frame without a decision.
#[derive(Debug, Clone, Serialize)]
pub struct SkippedFrame {
    /// Which source set (`reference` or `query` for `match`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub set: Option<&'static str>,
    /// Its position in the source as given (the index ground truth uses).
    pub index: usize,
    /// The file.
    pub file: String,
    /// Why it was skipped.
    pub reason: String,
}

/// Skipped frames of `frames` for summaries, with their source positions.
pub fn skipped_list(frames: &Frames, set: Option<&'static str>) -> Vec<SkippedFrame> {
    frames
        .skipped
        .iter()
        .zip(frames.skipped_positions())
        .map(|((p, r), index)| SkippedFrame {
            set,
            index,
            file: p.display().to_string(),
            reason: r.clone(),
        })
        .collect()
}

/// The snake_case name of a solver status (`solved`, `max_iterations`, `degenerate`, …).
pub fn status_name(status: l1place::engine::Status) -> String {
    match serde_json::to_value(status) {
        Ok(serde_json::Value::String(name)) => name,
        _ => format!("{status:?}"),
    }
}

/// How many solves ended in each status.
pub fn count_statuses(
    statuses: impl IntoIterator<Item = l1place::engine::Status>,
) -> std::collections::BTreeMap<String, usize> {
    let mut counts = std::collections::BTreeMap::new();
    for status in statuses {
        *counts.entry(status_name(status)).or_insert(0) += 1;
    }
    counts
}

/// The error and its causes on one line, `a: b: c`, leaving out a cause whose text the line
/// already ends with (a message that embeds its source would otherwise print it twice).
pub fn error_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if text.is_empty() || line.ends_with(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Which methods a subcommand runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodChoice {
    /// Sparse ℓ1 code.
    L1,
    /// Cosine nearest neighbour.
    Nn,
    /// Both, side by side in one summary.
    Both,
}

impl MethodChoice {
    /// The methods to run, ℓ1 first.
    pub fn methods(self) -> Vec<Method> {
        match self {
            MethodChoice::L1 => vec![Method::L1],
            MethodChoice::Nn => vec![Method::Nn],
            MethodChoice::Both => vec![Method::L1, Method::Nn],
        }
    }
}

/// One method's summary flat at the top level, or `l1` and `nn` sections (`--method both`).
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum MethodResults<T> {
    /// One method.
    Single(Box<T>),
    /// Both methods, ℓ1 first.
    Both {
        /// The ℓ1 method.
        l1: Box<T>,
        /// The nearest-neighbour baseline.
        nn: Box<T>,
    },
}

impl<T> MethodResults<T> {
    /// From the summaries in [`MethodChoice::methods`] order (one or two).
    pub fn from_vec(mut summaries: Vec<T>) -> Result<Self> {
        Ok(match summaries.len() {
            1 => MethodResults::Single(Box::new(summaries.remove(0))),
            2 => {
                let nn = Box::new(summaries.remove(1));
                let l1 = Box::new(summaries.remove(0));
                MethodResults::Both { l1, nn }
            }
            n => anyhow::bail!("internal: {n} methods"),
        })
    }

    /// Every summary, ℓ1 first.
    pub fn all(&self) -> Vec<&T> {
        match self {
            MethodResults::Single(one) => vec![one],
            MethodResults::Both { l1, nn } => vec![l1, nn],
        }
    }
}

/// What a run does with a frame its map already holds (same source: path and content hash,
/// or the caller's id).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Duplicates {
    /// Refuse the run (one line naming the frame); the map is left untouched.
    Refuse,
    /// Skip it: the way to continue an interrupted run.
    Resume,
    /// Add it again.
    Allow,
}

/// `--resume` and `--allow-duplicates`, shared by the commands that add frames to a map.
#[derive(Debug, Clone, Args)]
pub struct DuplicateArgs {
    /// With --map: skip the frames the map already holds (same file and content, or the same
    /// id) and go on from the first new one: the way to continue an interrupted run. Without
    /// it, a frame the map holds is refused and the map left untouched.
    #[arg(long, requires = "map")]
    pub resume: bool,
    /// With --map: add frames the map already holds once more (as separate frames).
    #[arg(long, requires = "map", conflicts_with = "resume")]
    pub allow_duplicates: bool,
}

impl DuplicateArgs {
    /// The policy the flags give.
    pub fn policy(&self) -> Duplicates {
        match (self.resume, self.allow_duplicates) {
            (true, _) => Duplicates::Resume,
            (false, true) => Duplicates::Allow,
            (false, false) => Duplicates::Refuse,
        }
    }
}

/// The source of every frame of `loaded` ([`FrameSource`]): image files by their absolute
/// path and the hash of their bytes (read in parallel), matrix rows as `FILE#ROW` and
/// synthetic frames as `synthetic(seed=S,density=D)#K`, each with the hash of its values.
pub fn frame_sources(loaded: &Loaded, args: &DescriptorArgs) -> Result<Vec<FrameSource>> {
    use rayon::prelude::*;
    let frames = &loaded.frames;
    match parse_sources(&loaded.sources)? {
        Source::Images(_) => frames
            .names
            .par_iter()
            .map(|name| {
                FrameSource::of_file(Path::new(name))
                    .with_context(|| format!("{name}: cannot read it to record its source"))
            })
            .collect(),
        Source::Matrix(path) => {
            let path = std::fs::canonicalize(&path).unwrap_or(path);
            Ok((0..frames.len())
                .map(|k| {
                    let row = frames.position(k);
                    FrameSource::of_values(
                        format!("{}#{row}", path.display()),
                        &frames.descriptors[k],
                    )
                })
                .collect())
        }
        Source::Synthetic => Ok((0..frames.len())
            .map(|k| {
                FrameSource::of_values(
                    format!(
                        "synthetic(seed={},density={})#{}",
                        args.seed,
                        args.density,
                        frames.position(k)
                    ),
                    &frames.descriptors[k],
                )
            })
            .collect()),
    }
}

/// Which frames of a run go into the map under `policy`: `true` for each frame to process.
/// `holds` says which frame of the map a source came from; a source repeated inside the run
/// counts as held from its first frame on. Refusing names the first frame held.
pub fn plan_frames(
    sources: &[FrameSource],
    names: &[String],
    policy: Duplicates,
    map: &Path,
    holds: impl Fn(&FrameSource) -> Option<usize>,
) -> Result<Vec<bool>> {
    let mut seen = l1place::datasets::SourceIndex::default();
    let mut keep = Vec::with_capacity(sources.len());
    for (k, source) in sources.iter().enumerate() {
        let held = holds(source).map(|j| format!("as frame {j}")).or_else(|| {
            seen.find(source)
                .map(|i| format!("from {} of this run", names[i]))
        });
        match (held, policy) {
            (None, _) | (Some(_), Duplicates::Allow) => keep.push(true),
            (Some(_), Duplicates::Resume) => keep.push(false),
            (Some(held), Duplicates::Refuse) => anyhow::bail!(
                "{}: the map {} already holds this frame ({held}); give --resume to skip the \
                 frames it holds and continue from the first new one, or --allow-duplicates",
                names[k],
                map.display()
            ),
        }
        seen.insert(source.clone(), k);
    }
    Ok(keep)
}
