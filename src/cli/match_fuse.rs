//! `l1place match --fuse FORM`: each query located by two evidences of the same places, the
//! whole-frame code (`--descriptor`, one atom per place) and the region window match
//! (`--region-descriptor`, window `--regions`, default 7x1), fused per query or chosen once
//! for the query set ([`l1place::tasks::fusion`], decision `24-match-fusion`), then the
//! sequence score, margin test and evaluation of the block pipeline ([`super::matching`]).
//! `--fuse auto`, the default, is select with the margin test on image files unless an option
//! names the whole-frame pipeline ([`default_form`], decision `24-match-select-default`).

use super::common::{self, DescriptorArgs, Loaded};
use super::loop_report::{method_name, Methods};
use super::matching::{
    block_matcher, check_options, check_region_values, finish, place_settings, reference_blocks,
    region_settings, sequence_length, summarise, AtomArgs, MatchFields, MethodSummary, Parameters,
    QueryView, Summary,
};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::{parse_sources, GroundTruth, GroundTruthSpec, Source};
use l1place::features::{AtomSpec, DescriptorSpec, RegionWindow};
use l1place::tasks::fusion::{
    choose_between, fuse, Choice, Evidences, FuseForm, FuseNorm, FuseSettings, FuseTest,
    FusionReport, FUSE_REGION_DESCRIPTOR, FUSE_WINDOW,
};
use l1place::tasks::places::{Evidence, PlaceMatcher, QueryEvidence};
use l1place::tasks::regions::RegionSettings;
use l1place::tasks::Method;
use std::path::PathBuf;
use std::time::Instant;

/// `--fuse`'s value: a form of [`FuseForm`], or `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FuseFlag {
    /// select on image files when neither --descriptor nor a whole-frame option is given, none
    /// elsewhere.
    Auto,
    /// The whole-frame code alone.
    None,
    /// Both evidences, normalised and added.
    Sum,
    /// The evidence --fuse-test trusts for the query set, alone.
    Select,
    /// The trusted evidence plus --fuse-weight times the other.
    Prior,
}

/// The fusion options of `match`.
#[derive(Debug, Clone, Args)]
pub struct FuseArgs {
    /// Fuse the whole-frame code (--descriptor) with the region window match
    /// (--region-descriptor, --regions): none (the whole frame alone); sum (each query's two
    /// evidences normalised by --fuse-norm and added); select (the one --fuse-test trusts for
    /// the query set, alone); prior (the trusted one plus --fuse-weight times the other);
    /// auto: select when --reference and --query are image files and no option names the
    /// whole-frame pipeline (--descriptor, --atoms, --regions, --query-view, --map, and the
    /// loops-only options), none otherwise. Fusing needs image files and no --map.
    #[arg(long, value_enum, default_value_t = FuseFlag::Auto)]
    pub fuse: FuseFlag,
    /// With --fuse sum|prior: each query's evidence over the places as a z-score (z) or
    /// scaled to its best (top).
    #[arg(long, value_enum, default_value_t = FuseNorm::Z)]
    pub fuse_norm: FuseNorm,
    /// With --fuse select|prior (and auto): which evidence to trust, read from the nn top-1
    /// places of at most 100 sampled consecutive query pairs — the one of larger mean margin
    /// of its best place over the best rival outside the margin radius (margin; it does not
    /// need the queries in order), or the one stepping forward along the reference more often
    /// than chance (route).
    #[arg(long, value_enum, default_value_t = FuseTest::Margin)]
    pub fuse_test: FuseTest,
    /// With --fuse prior: γ, the other evidence's weight.
    #[arg(
        long,
        default_value_t = 0.5,
        value_name = "GAMMA",
        allow_negative_numbers = true
    )]
    pub fuse_weight: f64,
    /// With --fuse: the region window match's descriptor (a hog:WxH).
    #[arg(long, default_value = FUSE_REGION_DESCRIPTOR)]
    pub region_descriptor: DescriptorSpec,
}

impl FuseArgs {
    /// The form this run uses: `--fuse` as given, `auto` resolved by [`default_form`].
    pub fn form(&self, fields: &MatchFields, atoms: &AtomArgs) -> FuseForm {
        match self.fuse {
            FuseFlag::Auto => default_form(fields, atoms),
            FuseFlag::None => FuseForm::None,
            FuseFlag::Sum => FuseForm::Sum,
            FuseFlag::Select => FuseForm::Select,
            FuseFlag::Prior => FuseForm::Prior,
        }
    }
}

/// `--fuse auto`: select (decision `24-match-select-default`) when both sources are image
/// files, `--descriptor` was left at its default, `--regions` is not given and every other
/// option is one the fused pipeline reads ([`check`]: no `--map`, crops, centred query or
/// option of the whole-frame detector alone); none otherwise, so a run that names the
/// whole-frame pipeline gets it. Values are checked by the pipeline that runs.
pub fn default_form(fields: &MatchFields, atoms: &AtomArgs) -> FuseForm {
    let images = |sources: &[String]| matches!(parse_sources(sources), Ok(Source::Images(_)));
    let fusable = images(&fields.reference)
        && images(&fields.query)
        && !common::descriptor_given()
        && atoms.regions.is_none()
        && check(fields, atoms).is_ok();
    if fusable {
        FuseForm::Select
    } else {
        FuseForm::None
    }
}

/// The two maps of the same places and their queries.
struct Inputs {
    whole: (Vec<Vec<Vec<f64>>>, Loaded),
    regions: (Vec<Vec<Vec<f64>>>, Loaded),
    region_settings: RegionSettings,
    region_descriptor: DescriptorArgs,
    describe_seconds: f64,
}

/// Runs `l1place match --fuse FORM`.
pub fn run(fields: MatchFields, atoms: &AtomArgs, args: &FuseArgs, form: FuseForm) -> Result<()> {
    check(&fields, atoms)?;
    check_region_values(atoms)?;
    if form == FuseForm::Prior && !(args.fuse_weight.is_finite() && args.fuse_weight >= 0.0) {
        bail!("--fuse-weight {}: finite and at least 0", args.fuse_weight);
    }
    let descriptor = fields.descriptor.clone().for_sources(&fields.query);
    let settings = FuseSettings {
        form,
        norm: args.fuse_norm,
        test: args.fuse_test,
        weight: args.fuse_weight,
    };
    settings.validate()?;
    let inputs = load_inputs(&fields, atoms, args, &descriptor)?;
    let (whole_blocks, whole_query) = &inputs.whole;
    let (k, route) = sequence_length(&fields.detector, whole_blocks, whole_query, None)?;
    let truth = match &fields.gt {
        Some(spec) => Some(
            spec.parse::<GroundTruthSpec>()?
                .load_match(whole_query.frames.source_frames, whole_blocks.len())
                .with_context(|| format!("ground truth {spec}"))?,
        ),
        None => None,
    };
    let region_evidence = atoms.evidence.unwrap_or(Evidence::Positive);
    let started = Instant::now();
    let choice = match settings.form {
        FuseForm::Select | FuseForm::Prior => Some(choice_of(&fields, &inputs, settings.test)?),
        FuseForm::None | FuseForm::Sum => None,
    };
    let choice_seconds = started.elapsed().as_secs_f64();
    let mut summaries = Vec::new();
    for method in fields.detector.methods() {
        let matchers = (
            PlaceMatcher::new(
                place_settings(&fields.detector, method, Evidence::Abs, k)?,
                whole_blocks,
            )?,
            block_matcher(
                place_settings(&fields.detector, method, region_evidence, k)?,
                &inputs.regions.0,
                Some(inputs.region_settings),
                &inputs.region_descriptor,
                &inputs.regions.1,
            )?,
        );
        summaries.push(fused_method(
            &matchers,
            &inputs,
            &settings,
            choice.map(|c| c.chosen),
            truth.as_ref(),
        )?);
    }
    let whole_settings = place_settings(&fields.detector, Method::L1, Evidence::Abs, k)?;
    let summary = Summary {
        command: "match",
        sources: [fields.reference.clone(), fields.query.clone()].concat(),
        frames: whole_query.frames.len(),
        parameters: Parameters {
            descriptor: descriptor.descriptor.to_string(),
            atoms: AtomSpec::One.to_string(),
            atoms_per_place: 1,
            evidence: Evidence::Abs,
            query_view: QueryView::Whole,
            regions: Some(inputs.region_settings),
            sequence: k,
            sequence_rule: if route.is_some() { "auto" } else { "fixed" },
            route,
            settings: whole_settings,
            ground_truth: fields.gt.clone(),
            fusion: Some(FusionReport {
                settings,
                region_descriptor: args.region_descriptor.to_string(),
                region_evidence,
                choice,
                choice_seconds,
            }),
        },
        describe_seconds: inputs.describe_seconds,
        methods: Methods::from_vec(summaries)?,
    };
    finish(&summary, &fields.output, whole_query, truth.as_ref())
}

/// Refuses what the fused pipeline does not read.
fn check(fields: &MatchFields, atoms: &AtomArgs) -> Result<()> {
    check_options(fields, atoms, "--fuse")?;
    if atoms.atoms != AtomSpec::One {
        bail!("--fuse reads one whole-frame atom per place: leave --atoms at one");
    }
    if atoms.query_view != QueryView::Whole {
        bail!("--fuse: the query is matched whole (leave --query-view at whole)");
    }
    Ok(())
}

/// Both maps and both descriptions of the queries.
fn load_inputs(
    fields: &MatchFields,
    atoms: &AtomArgs,
    args: &FuseArgs,
    descriptor: &DescriptorArgs,
) -> Result<Inputs> {
    let gt_file: Vec<PathBuf> = (fields.gt.iter())
        .filter(|g| !g.starts_with("aligned:"))
        .map(PathBuf::from)
        .collect();
    let region_descriptor = DescriptorArgs {
        descriptor: args.region_descriptor,
        ..descriptor.clone()
    };
    let window: RegionWindow = match atoms.regions {
        Some(w) => w,
        None => FUSE_WINDOW.parse()?,
    };
    let with_window = AtomArgs {
        regions: Some(window),
        ..atoms.clone()
    };
    let region_settings =
        region_settings(&with_window, &region_descriptor)?.context("--fuse: the region window")?;
    let (whole_blocks, whole_seconds) =
        reference_blocks(fields, &gt_file, descriptor, (atoms, "--fuse"))?;
    let whole_query = common::load(&fields.query, &gt_file, descriptor)?;
    let (region_blocks, region_seconds) =
        reference_blocks(fields, &gt_file, &region_descriptor, (atoms, "--fuse"))?;
    let region_query = common::load(&fields.query, &gt_file, &region_descriptor)?;
    if region_query.frames.len() != whole_query.frames.len() {
        bail!("--fuse: the two descriptions of the query set differ in length");
    }
    let describe_seconds = whole_seconds
        + region_seconds
        + whole_query.describe_seconds
        + region_query.describe_seconds;
    Ok(Inputs {
        whole: (whole_blocks, whole_query),
        regions: (region_blocks, region_query),
        region_settings,
        region_descriptor,
        describe_seconds,
    })
}

/// The evidence to trust, from the nn evidences of the sampled query pairs.
fn choice_of(fields: &MatchFields, inputs: &Inputs, test: FuseTest) -> Result<Choice> {
    let settings = place_settings(&fields.detector, Method::Nn, Evidence::Abs, 1)?;
    let whole = PlaceMatcher::new(settings.clone(), &inputs.whole.0)?;
    let regions = block_matcher(
        settings,
        &inputs.regions.0,
        Some(inputs.region_settings),
        &inputs.region_descriptor,
        &inputs.regions.1,
    )?;
    let queries = (
        inputs.whole.1.frames.descriptors.as_slice(),
        inputs.regions.1.frames.descriptors.as_slice(),
    );
    Ok(choose_between(test, (&whole, &regions), queries)?)
}

/// One method's fused records and summary: the evidences the form needs for every query,
/// fused, then scored by the whole-frame matcher (both share K, slopes and margin).
fn fused_method(
    (whole, regions): &(PlaceMatcher, PlaceMatcher),
    inputs: &Inputs,
    settings: &FuseSettings,
    chosen: Option<Evidences>,
    truth: Option<&GroundTruth>,
) -> Result<MethodSummary> {
    let method = whole.settings().method;
    let n = inputs.whole.1.frames.len();
    let all: Vec<usize> = (0..n).collect();
    let needs = |which| settings.needs_both() || chosen.unwrap_or(Evidences::Whole) == which;
    let started = Instant::now();
    let bar = common::progress_bar(n, method_name(method));
    let evidence = |matcher: &PlaceMatcher, loaded: &Loaded| {
        matcher.query_evidence(&loaded.frames.descriptors, &all, &|| bar.inc(1))
    };
    let w = match needs(Evidences::Whole) {
        true => evidence(whole, &inputs.whole.1)?,
        false => Vec::new(),
    };
    let r = match needs(Evidences::Regions) {
        true => evidence(regions, &inputs.regions.1)?,
        false => Vec::new(),
    };
    bar.finish_and_clear();
    let (first, second) = match chosen {
        Some(Evidences::Regions) => (&r, &w),
        _ => (&w, &r),
    };
    let fused: Vec<QueryEvidence> = (0..n)
        .map(|i| fuse(settings, &first[i], second.get(i)))
        .collect::<Result<_, _>>()?;
    let mut records = whole.records(&fused);
    let seconds = started.elapsed().as_secs_f64();
    for r in &mut records {
        r.frame = inputs.whole.1.frames.position(r.frame);
    }
    let mut summary = summarise(whole, records, truth, seconds);
    if let Some(storage) = &mut summary.storage {
        storage.atoms += regions.atoms();
        storage.bytes_per_place += regions.bytes_per_place();
    }
    Ok(summary)
}
