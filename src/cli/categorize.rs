//! `l1place categorize`: place categorization of labelled test images against labelled
//! training images, by the sparse ℓ1 code over `[A₁ … A_c I]`, the cosine 1-nearest-neighbour
//! baseline, or both through the same evaluation. Writes summary.json, predictions.csv and
//! confusion.png (confusion-nn.png for the baseline when both run). Descriptors come from
//! images (`--descriptor centrist|phog|gist|hog|thumb`) or from feature matrices with labels
//! files (`--descriptor file`); a concatenation such as `centrist+gist*0.6` is one spec.
//! The defaults are Scene-15's best recipe: `centrist:2:scales2+gist*0.6` (CENTRIST of the
//! image and of its half-size copy, with GIST), each training image's left–right mirror as
//! one more example of its class, the code worked in the principal coordinates of the χ²
//! kernel over the CENTRIST parts (kernel PCA fitted on the training side, `--kernel
//! linear`: plain PCA), and λ (relative to ‖[A I]ᵀb‖∞) and the number of coordinates chosen
//! by k-fold cross-validation on the training side only (every training image held out and
//! scored once), recorded in the summary; `--lambda`, `--pca` and `--no-mirror` fix them
//! instead.

use super::common::{self, emit, OutputArgs};
use super::common::{MethodChoice, MethodResults};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::labels::read_labels;
use l1place::datasets::sequence::natural_cmp;
use l1place::datasets::{
    labelled_folders, read_matrix, synthetic::categorization_split, Orientation, SyntheticConfig,
};
use l1place::eval::{csv::write_csv, plots, CategorizationMetrics};
use l1place::features::{DescriptorSpec, Extractor, GreyImage};
use l1place::tasks::categorize::{
    choose_settings_with_gram, evaluate, CategorizeSettings, Categorizer, CategoryRecord, Choice,
    Fixed, Kernel, LambdaRule, LambdaSelection, Method, RecipeSelection, Rule, SelectionSettings,
    TrainingGram, TrainingSet,
};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The default descriptor: CENTRIST at two image scales and GIST, GIST weighted 0.6 (Scene-15's
/// best by cross-validation on its training split, docs/decisions/25-categorize-defaults.md).
const DEFAULT_DESCRIPTOR: &str = "centrist:2:scales2+gist*0.6";

/// Arguments of `l1place categorize`.
#[derive(Debug, Args)]
pub struct CategorizeArgs {
    /// Training root with one sub-folder per class (classes sorted by name), `synthetic` for
    /// the built-in labelled synthetic split (then --test is `synthetic` or omitted), or with
    /// --descriptor file a feature matrix (.npy/.csv, one row per image).
    #[arg(long)]
    train: String,
    /// Test root with one sub-folder per class (every test class must exist in training), or
    /// with --descriptor file a feature matrix (.npy/.csv, one row per image).
    #[arg(long)]
    test: Option<String>,
    /// Descriptor: centrist[:L], centrist:L:scalesK, phog[:L], gist, hog:WxH, thumb:WxH[:patchK],
    /// a concatenation such as centrist:2:scales2+gist*0.6 (PART[^P][*W] joined by +, each part
    /// unit-norm before its weight; the default, Scene-15's best), or file (--train/--test are feature matrices,
    /// labelled by --train-labels/--test-labels).
    #[arg(long, default_value = DEFAULT_DESCRIPTOR)]
    descriptor: DescriptorSpec,
    /// With --descriptor file: one class name per line, line k labelling row k of --train.
    #[arg(long)]
    train_labels: Option<PathBuf>,
    /// With --descriptor file: one class name per line, line k labelling row k of --test.
    #[arg(long)]
    test_labels: Option<PathBuf>,
    /// Lasso weight: a fraction of ‖[A I]ᵀb‖∞ in (0, 1) (relative, the default), or λ itself
    /// with --lambda-rule absolute. Not given: chosen among --lambdas by k-fold
    /// cross-validation on the training side.
    #[arg(long, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// relative: λ = LAMBDA·‖[A I]ᵀb‖∞ per test image (one grid fits any descriptor);
    /// absolute: λ = LAMBDA.
    #[arg(long, value_enum, default_value_t = CategorizeSettings::default().lambda_rule)]
    lambda_rule: LambdaRule,
    /// Accepted for older command lines: λ is chosen by cross-validation whenever --lambda is
    /// not given (and with `--select lambda` even when it is).
    #[arg(long, value_enum, hide = true)]
    select: Option<Select>,
    /// Candidate λ values for the cross-validation, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = SelectionSettings::default().grid, allow_negative_numbers = true)]
    lambdas: Vec<f64>,
    /// Number of cross-validation folds.
    #[arg(long, default_value_t = SelectionSettings::default().folds)]
    folds: usize,
    /// Score at most this many held-out images per class in each fold, a cheaper but noisier
    /// cross-validation; every fold's dictionary still holds all its other training images.
    /// Not given: every training image is held out and scored exactly once.
    #[arg(long, value_name = "N")]
    held_out_per_class: Option<usize>,
    /// Project descriptors onto this many principal axes fitted on the training side (the
    /// χ² kernel's coordinates with --kernel chi2; 0: no projection, linear kernel). Not given:
    /// cross-validation chooses among 128, 256, 384 and 512 (those below the descriptor's
    /// length).
    #[arg(long)]
    pca: Option<usize>,
    /// Whitening strength of the projection in [0, 1]: coordinate i is divided by σ_i^W
    /// (0: plain projection, 1: full whitening); the linear kernel's PCA only (with --kernel
    /// chi2 it is an error).
    #[arg(long, alias = "whiten", value_name = "W", default_value_t = CategorizeSettings::default().whiten)]
    pca_whiten: f64,
    /// Kernel the code works in: chi2 (the default; χ² over the descriptor's CENTRIST parts,
    /// linear over the others, through kernel PCA fitted on the training side, --pca
    /// coordinates) or linear (the descriptors' principal axes). Descriptors without a
    /// CENTRIST part, feature matrices and --pca 0 use linear.
    #[arg(long, value_enum, default_value_t = KernelChoice::Chi2)]
    kernel: KernelChoice,
    /// Decision of the ℓ1 method: sum (signed coefficient sum, the paper) or residual
    /// (smallest class-wise reconstruction residual, Wright et al. 2009).
    #[arg(long, alias = "rule", value_enum, default_value_t = CategorizeSettings::default().rule)]
    decision: Rule,
    /// l1, nn (cosine 1-nearest neighbour) or both.
    #[arg(long, value_enum, default_value_t = MethodChoice::L1)]
    method: MethodChoice,
    /// Abstain ("no decision") when the innovation outweighs every class, instead of taking the
    /// best class; off by default, as abstaining can only lower mean class accuracy.
    #[arg(long, overrides_with = "no_abstain")]
    abstain: bool,
    /// Never abstain (the default; kept for older scripts).
    #[arg(long, hide = true)]
    no_abstain: bool,
    /// Subtract the mean training descriptor before coding (measured not to help GIST).
    #[arg(long)]
    center: bool,
    /// Add the left–right mirror of every training image as one more training example of its
    /// class (the default for image folders; cross-validation never holds a mirror out, and a
    /// held-out image's own mirror stays out of its fold's dictionary).
    #[arg(long, conflicts_with = "no_mirror")]
    mirror: bool,
    /// Train on the images alone, without their mirrors.
    #[arg(long)]
    no_mirror: bool,
    /// Skip (and list in the summary) images that cannot be decoded, instead of stopping.
    #[arg(long)]
    skip_unreadable: bool,
    /// Seed of the synthetic split (--train synthetic).
    #[arg(long, default_value_t = SyntheticConfig::default().seed)]
    seed: u64,
    #[command(flatten)]
    output: OutputArgs,
}

/// The `--kernel` choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum KernelChoice {
    Chi2,
    Linear,
}

/// The kernel of `args`: χ² when asked for (the default), the descriptor has CENTRIST parts
/// and a projection is allowed; linear otherwise.
fn kernel(args: &CategorizeArgs) -> Kernel {
    match args.kernel == KernelChoice::Chi2 && args.pca != Some(0) {
        true => Kernel::chi2_over_centrist(&args.descriptor),
        false => Kernel::Linear,
    }
}

/// A parameter `--select` chooses by cross-validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Select {
    /// The lasso weight λ, among --lambdas.
    Lambda,
}

/// Labelled descriptors of one side (train or test).
struct Side {
    names: Vec<String>,
    descriptors: Vec<Vec<f64>>,
    labels: Vec<usize>,
    skipped: Vec<(String, String)>,
    /// The descriptor of each image's mirror (training side with --mirror only).
    mirrors: Option<Vec<Vec<f64>>>,
}

/// One method's results.
#[derive(Debug, Serialize)]
struct MethodSummary {
    method: Method,
    #[serde(flatten)]
    metrics: CategorizationMetrics,
    /// Wall time of classifying all test images, seconds.
    classify_seconds: f64,
    /// Mean per-image classification time (one core), ms.
    ms_per_image: f64,
    steps_per_image: f64,
    #[serde(skip)]
    records: Vec<CategoryRecord>,
}

/// What summary.json holds.
#[derive(Debug, Serialize)]
struct Summary {
    command: &'static str,
    train: String,
    test: String,
    descriptor: String,
    lambda: f64,
    lambda_rule: LambdaRule,
    /// How λ was chosen (absent: given by --lambda).
    #[serde(skip_serializing_if = "Option::is_none")]
    selection: Option<LambdaSelection>,
    /// How the projection size was chosen with λ (absent: given by --pca).
    #[serde(skip_serializing_if = "Option::is_none")]
    pca_selection: Option<RecipeSelection>,
    rule: Rule,
    abstain: bool,
    center: bool,
    pca: Option<usize>,
    whiten: f64,
    /// The kernel (χ²: with the histogram parts' coordinate ranges).
    kernel: Kernel,
    /// Whether the mirrored training images were extra examples.
    mirror: bool,
    train_images: usize,
    test_images: usize,
    describe_seconds: f64,
    /// Wall time of the cross-validation, seconds (0 without).
    selection_seconds: f64,
    skipped: Vec<(String, String)>,
    #[serde(flatten)]
    results: MethodResults<MethodSummary>,
}

/// Runs `l1place categorize`.
pub fn run(args: CategorizeArgs) -> Result<()> {
    let args = CategorizeArgs {
        descriptor: common::infer_descriptor(std::slice::from_ref(&args.train), args.descriptor),
        ..args
    };
    let base = CategorizeSettings {
        method: Method::L1,
        rule: args.decision,
        lambda: args.lambda.unwrap_or(CategorizeSettings::default().lambda),
        lambda_rule: args.lambda_rule,
        abstain: args.abstain && !args.no_abstain,
        center: args.center,
        pca: args.pca.filter(|&k| k > 0),
        whiten: args.pca_whiten,
        kernel: kernel(&args),
    };
    base.validate()?;
    let started = Instant::now();
    let (classes, train, test, test_name) = read_sides(&args)?;
    let describe_seconds = started.elapsed().as_secs_f64();
    let (choice, gram) = choose(&args, base, &train, classes.len())?;
    let summaries = classify(&args, &choice.settings, gram, &classes, &train, &test)?;
    let summary = Summary {
        command: "categorize",
        train: args.train.clone(),
        test: test_name,
        descriptor: args.descriptor.to_string(),
        lambda: choice.settings.lambda,
        lambda_rule: choice.settings.lambda_rule,
        selection: choice.selection,
        pca_selection: choice.recipe,
        rule: choice.settings.rule,
        abstain: choice.settings.abstain,
        center: choice.settings.center,
        pca: choice.settings.pca,
        whiten: choice.settings.whiten,
        kernel: choice.settings.kernel.clone(),
        mirror: train.mirrors.is_some(),
        train_images: train.descriptors.len(),
        test_images: test.descriptors.len(),
        describe_seconds,
        selection_seconds: choice.seconds,
        skipped: [train.skipped, test.skipped.clone()].concat(),
        results: MethodResults::from_vec(summaries)?,
    };
    finish(&summary, &args.output, &classes, &test)
}

/// Whether the training images' mirrors are extra atoms: by default for image folders,
/// `--mirror` insists (and is refused for matrices and the synthetic split).
fn mirror_wanted(args: &CategorizeArgs) -> Result<bool> {
    let folders = args.descriptor != DescriptorSpec::File && args.train != "synthetic";
    if args.mirror && !folders {
        match args.descriptor {
            DescriptorSpec::File => {
                bail!("--mirror needs training images in folders, not --descriptor file")
            }
            _ => bail!("--mirror needs training images in folders, not --train synthetic"),
        }
    }
    Ok(folders && !args.no_mirror)
}

/// Both sides' labelled descriptors, the class names and the test set's name.
fn read_sides(args: &CategorizeArgs) -> Result<(Vec<String>, Side, Side, String)> {
    let mirror = mirror_wanted(args)?;
    if args.descriptor == DescriptorSpec::File {
        let Some(test_path) = args.test.clone() else {
            bail!("--test FILE is required with --descriptor file");
        };
        let (Some(train_labels), Some(test_labels)) = (&args.train_labels, &args.test_labels)
        else {
            bail!("--descriptor file needs --train-labels FILE and --test-labels FILE");
        };
        let (classes, train, test) = matrix_sides(
            Path::new(&args.train),
            train_labels,
            Path::new(&test_path),
            test_labels,
        )?;
        return Ok((classes, train, test, test_path));
    }
    if args.train_labels.is_some() || args.test_labels.is_some() {
        bail!("--train-labels/--test-labels go with --descriptor file only");
    }
    let extractor = Extractor::new(args.descriptor)?;
    if args.train == "synthetic" {
        if let Some(test) = args.test.as_deref().filter(|t| *t != "synthetic") {
            bail!("--train synthetic makes its own test set; drop --test {test}");
        }
        let (classes, train, test) = synthetic_sides(&extractor, args.seed)?;
        return Ok((classes, train, test, "synthetic".to_string()));
    }
    let Some(test_root) = args.test.clone() else {
        bail!("--test DIR is required unless --train is synthetic");
    };
    let (classes, train, test) = folder_sides(
        &extractor,
        Path::new(&args.train),
        Path::new(&test_root),
        args.skip_unreadable,
        mirror,
    )?;
    Ok((classes, train, test, test_root))
}

/// λ (and, without --pca, the projection size) by cross-validation on the training side,
/// unless given; with the kernel's Gram matrix over the images then their mirrors, when the
/// cross-validation computed one.
fn choose(
    args: &CategorizeArgs,
    base: CategorizeSettings,
    train: &Side,
    classes: usize,
) -> Result<(Choice, Option<TrainingGram>)> {
    let selection = SelectionSettings {
        folds: args.folds,
        grid: args.lambdas.clone(),
        held_out_per_class: args.held_out_per_class,
    };
    let set = TrainingSet {
        descriptors: &train.descriptors,
        labels: &train.labels,
        companions: train.mirrors.as_deref(),
        classes,
    };
    let fixed = Fixed {
        // `--select lambda` (the older spelling) chooses λ even when --lambda is given.
        lambda: args.lambda.is_some() && args.select.is_none(),
        pca: args.pca.is_some(),
    };
    Ok(choose_settings_with_gram(&base, &selection, &set, fixed)?)
}

/// Classifies the test side with every method asked for, by one model trained on the images
/// and their mirrors (same labels; a kernel map fitted on the cross-validation's `gram` of
/// those atoms when given).
fn classify(
    args: &CategorizeArgs,
    settings: &CategorizeSettings,
    gram: Option<TrainingGram>,
    classes: &[String],
    train: &Side,
    test: &Side,
) -> Result<Vec<MethodSummary>> {
    let (atoms, atom_labels) = match &train.mirrors {
        Some(m) => (
            [train.descriptors.clone(), m.clone()].concat(),
            [train.labels.clone(), train.labels.clone()].concat(),
        ),
        None => (train.descriptors.clone(), train.labels.clone()),
    };
    let mut model = Categorizer::with_gram(
        settings.clone(),
        &atoms,
        &atom_labels,
        classes.len(),
        Some(classes),
        gram.as_ref(),
    )?;
    drop(gram);
    let mut summaries = Vec::new();
    for method in args.method.methods() {
        model.set_method(method);
        let bar = common::progress_bar(test.descriptors.len(), method_name(method));
        let started = Instant::now();
        let records = model.classify_all(&test.descriptors, &|| bar.inc(1))?;
        let classify_seconds = started.elapsed().as_secs_f64();
        bar.finish_and_clear();
        let metrics = evaluate(&records, &test.labels, classes)?;
        let n = records.len().max(1) as f64;
        summaries.push(MethodSummary {
            method,
            metrics,
            classify_seconds,
            ms_per_image: records.iter().map(|r| r.seconds).sum::<f64>() * 1e3 / n,
            steps_per_image: records.iter().map(|r| r.steps).sum::<usize>() as f64 / n,
            records,
        });
    }
    Ok(summaries)
}

fn method_name(method: Method) -> &'static str {
    match method {
        Method::L1 => "l1",
        Method::Nn => "nn",
    }
}

/// The built-in synthetic split: 6 training and 3 test places per type, 10 frames each.
fn synthetic_sides(extractor: &Extractor, seed: u64) -> Result<(Vec<String>, Side, Side)> {
    let config = SyntheticConfig {
        seed,
        ..SyntheticConfig::default()
    };
    let split = categorization_split(&config, 6, 3, 10);
    let side = |images: &[GreyImage], labels: &[usize], what: &str| -> Result<Side> {
        let descriptors = images
            .par_iter()
            .map(|image| extractor.describe(image))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Side {
            names: (0..images.len())
                .map(|k| format!("synthetic-{what}:{k}"))
                .collect(),
            descriptors,
            labels: labels.to_vec(),
            skipped: Vec::new(),
            mirrors: None,
        })
    };
    let train = side(&split.train, &split.train_labels, "train")?;
    let test = side(&split.test, &split.test_labels, "test")?;
    Ok((split.type_names, train, test))
}

/// Reads the feature matrices and labels files of `--descriptor file`; classes are the
/// training labels' distinct names in natural order, every test label must be one of them.
fn matrix_sides(
    train_path: &Path,
    train_labels: &Path,
    test_path: &Path,
    test_labels: &Path,
) -> Result<(Vec<String>, Side, Side)> {
    let read = |path: &Path, labels: &Path, what: &str| -> Result<(Vec<Vec<f64>>, Vec<String>)> {
        let m = read_matrix(path, Orientation::RowPerFrame)
            .with_context(|| format!("{what} descriptors {}", path.display()))?;
        let names =
            read_labels(labels).with_context(|| format!("{what} labels {}", labels.display()))?;
        if names.len() != m.cols {
            bail!(
                "{what} labels {}: {} labels for the {} rows of {}",
                labels.display(),
                names.len(),
                m.cols,
                path.display()
            );
        }
        Ok(((0..m.cols).map(|k| m.column(k).to_vec()).collect(), names))
    };
    let (a, train_names) = read(train_path, train_labels, "training")?;
    let (b, test_names) = read(test_path, test_labels, "test")?;
    let mut classes: Vec<String> = train_names.clone();
    classes.sort_by(|x, y| natural_cmp(x, y));
    classes.dedup();
    if classes.len() < 2 {
        bail!(
            "training labels {}: categorization needs at least 2 classes, found {} ({})",
            train_labels.display(),
            classes.len(),
            classes.join(", ")
        );
    }
    let index = |names: &[String], file: &Path| -> Result<Vec<usize>> {
        names
            .iter()
            .enumerate()
            .map(|(k, n)| {
                classes.iter().position(|c| c == n).with_context(|| {
                    format!(
                        "{}, line {}: class {n:?} is not among the training classes ({})",
                        file.display(),
                        k + 1,
                        classes.join(", ")
                    )
                })
            })
            .collect()
    };
    let side = |d: Vec<Vec<f64>>, labels: Vec<usize>, file: &Path| Side {
        names: (0..d.len())
            .map(|k| format!("{}:{k}", file.display()))
            .collect(),
        descriptors: d,
        labels,
        skipped: Vec::new(),
        mirrors: None,
    };
    let train_index = index(&train_names, train_labels)?;
    let test_index = index(&test_names, test_labels)?;
    Ok((
        classes.clone(),
        side(a, train_index, train_path),
        side(b, test_index, test_path),
    ))
}

/// Reads both labelled roots, maps test classes onto training classes by name, describes.
fn folder_sides(
    extractor: &Extractor,
    train_root: &Path,
    test_root: &Path,
    skip_unreadable: bool,
    mirror: bool,
) -> Result<(Vec<String>, Side, Side)> {
    for (role, root) in [("training set", train_root), ("test set", test_root)] {
        if root.is_file() {
            bail!(
                "{role} {}: a file, not a folder with one sub-folder per class (a feature \
                 matrix needs --descriptor file with --train-labels and --test-labels)",
                root.display()
            );
        }
    }
    let train = labelled_folders(train_root)
        .with_context(|| format!("training set {}", train_root.display()))?;
    let test =
        labelled_folders(test_root).with_context(|| format!("test set {}", test_root.display()))?;
    if train.classes.len() < 2 {
        bail!(
            "{}: categorization needs at least 2 classes, found {} ({})",
            train_root.display(),
            train.classes.len(),
            train.classes.join(", ")
        );
    }
    let mut map = Vec::with_capacity(test.classes.len());
    for name in &test.classes {
        match train.classes.iter().position(|c| c == name) {
            Some(k) => map.push(k),
            None => bail!(
                "test class {name:?} ({}) is missing from the training set {} (classes: {})",
                test_root.join(name).display(),
                train_root.display(),
                train.classes.join(", ")
            ),
        }
    }
    let mut train_side = describe_side(
        extractor,
        &train.items,
        &(0..train.classes.len()).collect::<Vec<_>>(),
        skip_unreadable,
        "train",
    )?;
    if mirror {
        // The kept images decoded and described once already; their mirrors do too.
        let paths: Vec<PathBuf> = train_side.names.iter().map(PathBuf::from).collect();
        let bar = common::progress_bar(paths.len(), "mirror");
        let mirrored = extractor
            .describe_mirrored_paths(&paths, false, &|done| bar.set_position(done as u64))?;
        bar.finish_and_clear();
        train_side.mirrors = Some(mirrored.descriptors);
    }
    let test_side = describe_side(extractor, &test.items, &map, skip_unreadable, "test")?;
    Ok((train.classes, train_side, test_side))
}

fn describe_side(
    extractor: &Extractor,
    items: &[(PathBuf, usize)],
    map: &[usize],
    skip_unreadable: bool,
    what: &str,
) -> Result<Side> {
    let paths: Vec<PathBuf> = items.iter().map(|(p, _)| p.clone()).collect();
    let bar = common::progress_bar(paths.len(), what);
    let described = extractor.describe_paths(&paths, skip_unreadable, &|done| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    for (path, reason) in &described.skipped {
        eprintln!("warning: skipped {}: {reason}", path.display());
    }
    Ok(Side {
        names: described
            .paths
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        labels: described.indices.iter().map(|&k| map[items[k].1]).collect(),
        descriptors: described.descriptors,
        mirrors: None,
        skipped: described
            .skipped
            .iter()
            .map(|(p, r)| (p.display().to_string(), r.clone()))
            .collect(),
    })
}

/// Writes the outputs and prints the summary.
fn finish(summary: &Summary, output: &OutputArgs, classes: &[String], test: &Side) -> Result<()> {
    let folder = output.folder("categorize")?;
    let methods = summary.results.all();
    let mut header: Vec<String> = ["method", "file", "truth", "prediction"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend(classes.iter().map(|c| format!("score_{c}")));
    let rows = methods.iter().flat_map(|m| {
        m.records.iter().map(move |r| {
            let mut row = vec![
                method_name(m.method).to_string(),
                test.names[r.sample].clone(),
                classes[test.labels[r.sample]].clone(),
                r.prediction
                    .map_or_else(|| "none".to_string(), |p| classes[p].clone()),
            ];
            row.extend(r.scores.iter().map(|s| s.to_string()));
            row
        })
    });
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(&folder.join("predictions.csv"), &header_refs, rows)?;
    for m in &methods {
        let file = match (m.method, methods.len()) {
            (Method::Nn, 2) => "confusion-nn.png",
            _ => "confusion.png",
        };
        plots::plot_confusion(
            &folder.join(file),
            &format!(
                "{} {} — mean class accuracy {:.3}",
                method_name(m.method),
                summary.descriptor,
                m.metrics.mean_class_accuracy
            ),
            classes,
            &m.metrics.confusion,
        )?;
    }
    common::write_json(&folder.join("summary.json"), summary)?;
    if output.json {
        emit(&serde_json::to_string_pretty(summary)?);
    } else {
        emit(&format!(
            "categorize {} classes, {} train / {} test images ({}), described in {:.2} s",
            classes.len(),
            summary.train_images,
            summary.test_images,
            summary.descriptor,
            summary.describe_seconds
        ));
        if let Some(line) = selection_line(summary) {
            emit(&line);
        }
        for m in &methods {
            emit(&format!(
                "  {:<3} mean class accuracy {:.3}  accuracy {:.3}  no decision {:.3}  {:.2} ms/image",
                method_name(m.method),
                m.metrics.mean_class_accuracy,
                m.metrics.accuracy,
                m.metrics.no_decision_rate,
                m.ms_per_image
            ));
        }
        emit(&format!("  outputs in {}", folder.display()));
    }
    Ok(())
}

/// What cross-validation chose, in one line (none when nothing was chosen).
fn selection_line(summary: &Summary) -> Option<String> {
    let sel = summary.selection.as_ref()?;
    let sizes = summary.pca_selection.as_ref().map_or(String::new(), |r| {
        let sizes: Vec<String> = r
            .pca
            .iter()
            .map(|k| k.map_or("none".to_string(), |k| k.to_string()))
            .collect();
        format!(", sizes {}", sizes.join("/"))
    });
    Some(format!(
        "  chosen by {} ({} held-out images × {} λ{sizes}, {:.0} s): {}λ = {} ({}), CV mean class accuracy {:.3}",
        sel.protocol,
        sel.held_out,
        sel.grid.len(),
        summary.selection_seconds,
        summary
            .pca
            .map_or(String::new(), |k| match summary.kernel.is_linear() {
                true => format!("PCA {k}, "),
                false => format!("χ²-kernel PCA {k}, "),
            }),
        summary.lambda,
        match summary.lambda_rule {
            LambdaRule::Relative => "relative",
            LambdaRule::Absolute => "absolute",
        },
        sel.best()
    ))
}
