//! `l1place match` with places as blocks of atoms or region windows (dispatched by
//! [`super::match_command`]; one whole-frame atom per place runs [`super::match_single`]):
//! `--atoms crops:CxR@S[:mirror][:whole]`
//! describes every reference image as several views and solves each query once against all
//! of them ([`PlaceMatcher`]), summing the evidence per place, with the same sequence length
//! rule (`--sequence auto`), margin decision, ground truth and evaluation, and writes
//! summary.json (with the map's bytes per place), detections.csv, pr.csv and the plots as
//! [`super::loop_report`] does. `--query-view centre`
//! describes each query by its centred crop at the atoms' scale instead of whole.

use super::common::{self, emit, DescriptorArgs, Loaded, OutputArgs};
pub(super) use super::loop_report::MethodSummary;
use super::loop_report::{self, method_name, Methods, PlaceStorage};
use super::loops::{DetectorArgs, SequenceArg};
use anyhow::{bail, Context, Result};
use clap::Args;
use l1place::datasets::{parse_sources, GroundTruth, GroundTruthSpec, Source};
use l1place::features::{
    describe_atoms, grey_entropy, load_grey, AtomSpec, Extractor, RegionGrid, RegionWindow,
};
use l1place::tasks::fusion::{Evidences, FuseForm, FusionReport};
use l1place::tasks::loop_closure::{
    Decision, LoopRecord, LoopSettings, Slack, MATCH_MAX_SLOPE, MATCH_SEQUENCE,
};
use l1place::tasks::places::{
    auto_sequence, auto_sequence_regions, Evidence, PlaceMatcher, PlaceSettings,
};
use l1place::tasks::regions::{
    RegionAtoms, RegionSettings, RegionWeighting, RegionWeights, REGION_CANDIDATES,
};
use l1place::tasks::route::RouteTest;
use l1place::tasks::Method;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// The block options of `match`.
#[derive(Debug, Clone, Args)]
pub struct AtomArgs {
    /// Atoms of each reference place: `one` (the whole frame, one column per place) or
    /// `crops:CxR@S[:mirror][:whole]` — a C×R grid of crops of S times the frame's width and
    /// height, spread from edge to edge (e.g. crops:5x3@0.7 = 15 atoms per place), `:mirror`
    /// adds each crop mirrored, `:whole` the whole frame; the query, described whole, is
    /// solved once against every atom and its evidence summed per place (nn: the best atom of
    /// each place). Crops need an image --reference and no --map; sequence scoring as in
    /// `one` (slack max, decision margin).
    #[arg(long, default_value = "one")]
    pub atoms: AtomSpec,
    /// With crops or --regions: a place's evidence from its atoms' coefficients, abs (Σ|x̂|,
    /// the default) or positive (Σ max(x̂, 0)); with --fuse, the regions' (default positive;
    /// the whole frame's is abs).
    #[arg(long, value_enum)]
    pub evidence: Option<Evidence>,
    /// With crops: the query described whole, or by its centred crop of the atoms' scale S
    /// (`crops:1x1@S`, the same size of scene as each reference crop).
    #[arg(long, value_enum, default_value_t = QueryView::Whole)]
    pub query_view: QueryView,
    /// Region window matching (opt-in, for a camera that moves sideways between the
    /// traversals): DXxDY, e.g. 7x1. The descriptor must be hog:WxH; its 2x2-cell blocks are
    /// the regions ((W/8-1) x (H/8-1) of them). Each query region meets its best reference
    /// region displaced by at most DX regions across and DY down; a place's nn score is the
    /// mean over the query's regions. l1 codes the query over nn's top --region-candidates
    /// places (see --region-atoms) and sums each place's coefficients (--evidence). One atom
    /// per place; hurts a fixed camera (Nordland). Measured best on gardens-point:
    /// `--descriptor hog:160x88 --regions 7x1 --evidence positive`.
    #[arg(long, value_name = "DXxDY")]
    pub regions: Option<RegionWindow>,
    /// With --regions: the l1 code — each query region coded alone over the regions the
    /// candidates met it with, evidence averaged over the regions (regions); the whole query
    /// over each candidate's reference aligned to it region by region (aligned, one atom per
    /// place); or over each reference shifted as a whole by every offset of the window
    /// (shifts, (2DX+1)(2DY+1) atoms per place).
    #[arg(long, value_enum, default_value_t = RegionAtoms::Regions)]
    pub region_atoms: RegionAtoms,
    /// With --regions: how many places of highest window similarity the l1 code chooses among.
    #[arg(long, default_value_t = REGION_CANDIDATES, value_name = "N")]
    pub region_candidates: usize,
    /// With --regions: how much each query region counts in the window similarity (nn, and
    /// the l1 candidates) and in the regions evidence: alike (uniform); by its orientation
    /// peakedness 1 - H/ln 36, H the entropy of its 36 HOG values (orientation); by H/ln 36
    /// (texture); by the entropy of its grey levels in the query image, CoHOG's (entropy, each
    /// query image read again); by how much better it meets its best reference place than the
    /// mean place (distinct). Measured on gardens-point, every weighting is below uniform
    /// (entropy: l1 0.840, nn 0.850 single image, against 0.850 / 0.850).
    #[arg(long, value_enum, default_value_t = RegionWeights::Uniform)]
    pub region_weights: RegionWeights,
    /// With --regions: below 1, only this fraction of the query's regions counts, those of
    /// highest --region-weights, each alike; 1 weights every region continuously.
    #[arg(long, default_value_t = 1.0, value_name = "Q")]
    pub region_keep: f64,
}

/// Which view of a query image is described when the reference holds crops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum QueryView {
    /// The whole frame.
    Whole,
    /// The centred crop at the atoms' scale ([`AtomSpec::query_view`]).
    Centre,
}

/// The fields of [`loops::MatchArgs`] the block pipeline reads, from the same command line.
#[derive(Debug, Args)]
pub(super) struct MatchFields {
    #[arg(long)]
    pub(super) reference: Vec<String>,
    #[arg(long)]
    pub(super) map: Option<PathBuf>,
    #[arg(long)]
    pub(super) query: Vec<String>,
    #[command(flatten)]
    pub(super) descriptor: DescriptorArgs,
    #[command(flatten)]
    pub(super) detector: DetectorArgs,
    #[arg(long)]
    pub(super) gt: Option<String>,
    #[command(flatten)]
    pub(super) output: OutputArgs,
}

/// The parameters of a block run, as recorded in the summary.
#[derive(Debug, Serialize)]
pub(super) struct Parameters {
    pub(super) descriptor: String,
    pub(super) atoms: String,
    pub(super) atoms_per_place: usize,
    pub(super) evidence: Evidence,
    pub(super) query_view: QueryView,
    /// Region window matching, when asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) regions: Option<RegionSettings>,
    pub(super) sequence: usize,
    /// fixed or auto (K from the route test).
    pub(super) sequence_rule: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) route: Option<RouteTest>,
    pub(super) settings: PlaceSettings,
    pub(super) ground_truth: Option<String>,
    /// Whole-frame and region evidence fused, when asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) fusion: Option<FusionReport>,
}

/// What `summary.json` holds: the schema of `loops` and `match` (docs/loop-closure.md) with
/// the block parameters and each method's atom storage.
#[derive(Debug, Serialize)]
pub(super) struct Summary {
    pub(super) command: &'static str,
    pub(super) sources: Vec<String>,
    pub(super) frames: usize,
    pub(super) parameters: Parameters,
    pub(super) describe_seconds: f64,
    pub(super) methods: Methods<MethodSummary>,
}

/// The whole-frame detector's options given that the place matcher does not read.
fn unread_flags(d: &DetectorArgs) -> Vec<&'static str> {
    [
        ("--place-share", d.place_share.is_some()),
        ("--hypotheses", d.hypotheses.is_some()),
        ("--score", d.score.is_some()),
        ("--consistent", d.consistent.is_some()),
        ("--chain-bonus", d.chain_bonus.is_some()),
        ("--chain-span", d.chain_span.is_some()),
        ("--chance-width", d.chance_width.is_some()),
    ]
    .into_iter()
    .filter_map(|(flag, given)| given.then_some(flag))
    .collect()
}

/// Refuses the options the block pipeline does not have.
pub(super) fn check_options(fields: &MatchFields, atoms: &AtomArgs, what: &str) -> Result<()> {
    let d = &fields.detector;
    if atoms.regions.is_some() && atoms.atoms != AtomSpec::One {
        bail!("--regions reads one frame per place: leave --atoms at one");
    }
    if atoms.regions.is_some() && atoms.query_view != QueryView::Whole {
        bail!("--regions: the query is matched whole (leave --query-view at whole)");
    }
    let unread = unread_flags(d);
    if !unread.is_empty() {
        bail!(
            "{what}: {} not read here (only by one whole-frame atom per place, --fuse none)",
            unread.join(", ")
        );
    }
    if fields.map.is_some() {
        bail!("{what}: --map is not supported (a map file holds one whole-frame atom per place)");
    }
    if d.center == Some(true) || fields.descriptor.skip_unreadable {
        bail!("{what}: --center and --skip-unreadable are not supported");
    }
    if d.decision.is_some_and(|x| x != Decision::Margin) || d.slack.is_some_and(|s| s != Slack::Max)
    {
        bail!("{what}: only --decision margin and --slack max are supported");
    }
    if d.long_sequence.is_some_and(|l| l > 0) {
        bail!("{what}: --long-sequence is not supported");
    }
    Ok(())
}

/// Refuses region match values out of range (`--region-candidates`, `--region-keep`).
pub(super) fn check_region_values(atoms: &AtomArgs) -> Result<()> {
    if atoms.region_candidates == 0 {
        bail!("--region-candidates must be at least 1");
    }
    if !(atoms.region_keep > 0.0 && atoms.region_keep <= 1.0) {
        bail!("--region-keep {}: a fraction in (0, 1]", atoms.region_keep);
    }
    Ok(())
}

/// The region settings of a run, when `--regions` is given.
pub(super) fn region_settings(
    atoms: &AtomArgs,
    descriptor: &DescriptorArgs,
) -> Result<Option<RegionSettings>> {
    let Some(window) = atoms.regions else {
        return Ok(None);
    };
    let grid = RegionGrid::of(&descriptor.descriptor).context("--regions")?;
    Ok(Some(RegionSettings {
        grid,
        window,
        candidates: atoms.region_candidates,
        atoms: atoms.region_atoms,
        weighting: RegionWeighting {
            weights: atoms.region_weights,
            keep: atoms.region_keep,
        },
    }))
}

/// Runs `l1place match` with crops or `--regions`.
pub(super) fn run_blocks(fields: MatchFields, atoms: &AtomArgs) -> Result<()> {
    let what = if atoms.regions.is_some() {
        "--regions"
    } else {
        "--atoms crops"
    };
    check_options(&fields, atoms, what)?;
    check_region_values(atoms)?;
    let descriptor = fields.descriptor.clone().for_sources(&fields.query);
    let regions = region_settings(atoms, &descriptor)?;
    let gt_file: Vec<PathBuf> = (fields.gt.iter())
        .filter(|g| !g.starts_with("aligned:"))
        .map(PathBuf::from)
        .collect();
    let (blocks, atoms_seconds) = reference_blocks(&fields, &gt_file, &descriptor, (atoms, what))?;
    let mut query = common::load(&fields.query, &gt_file, &descriptor)?;
    if atoms.query_view == QueryView::Centre {
        centre_views(
            &mut query,
            &fields.query,
            &gt_file,
            &descriptor,
            &atoms.atoms,
        )?;
    }
    let (k, route) = sequence_length(&fields.detector, &blocks, &query, regions)?;
    let truth = match &fields.gt {
        Some(spec) => Some(
            spec.parse::<GroundTruthSpec>()?
                .load_match(query.frames.source_frames, blocks.len())
                .with_context(|| format!("ground truth {spec}"))?,
        ),
        None => None,
    };
    let evidence = atoms.evidence.unwrap_or(Evidence::Abs);
    let settings = |method| place_settings(&fields.detector, method, evidence, k);
    let mut summaries = Vec::new();
    for method in fields.detector.methods() {
        let matcher = block_matcher(settings(method)?, &blocks, regions, &descriptor, &query)?;
        let started = Instant::now();
        let bar = common::progress_bar(query.frames.len(), method_name(method));
        let mut records = matcher.locate_all(&query.frames.descriptors, &|| bar.inc(1))?;
        bar.finish_and_clear();
        let seconds = started.elapsed().as_secs_f64();
        for r in &mut records {
            r.frame = query.frames.position(r.frame);
        }
        summaries.push(summarise(&matcher, records, truth.as_ref(), seconds));
    }
    let summary = Summary {
        command: "match",
        sources: [fields.reference.clone(), fields.query.clone()].concat(),
        frames: query.frames.len(),
        parameters: Parameters {
            descriptor: descriptor.descriptor.to_string(),
            atoms: atoms.atoms.to_string(),
            atoms_per_place: atoms.atoms.per_place(),
            evidence,
            query_view: atoms.query_view,
            regions,
            sequence: k,
            sequence_rule: if route.is_some() { "auto" } else { "fixed" },
            route,
            settings: settings(Method::L1)?,
            ground_truth: fields.gt.clone(),
            fusion: None,
        },
        describe_seconds: atoms_seconds + query.describe_seconds,
        methods: Methods::from_vec(summaries)?,
    };
    finish(&summary, &fields.output, &query, truth.as_ref())
}

/// The settings of one method's pass: the flags given over [`LoopSettings::match_defaults`],
/// with the block evidence and K.
pub(super) fn place_settings(
    detector: &DetectorArgs,
    method: Method,
    evidence: Evidence,
    k: usize,
) -> Result<PlaceSettings> {
    let flags = detector.settings_over(LoopSettings::match_defaults(method), method)?;
    Ok(PlaceSettings {
        method,
        lambda: flags.lambda,
        lambda_rule: flags.lambda_rule,
        evidence,
        sequence: k,
        max_slope: flags.max_slope,
        tau: flags.tau,
        margin_radius: flags.margin_radius,
        ..PlaceSettings::default()
    })
}

/// The matcher of one method over the reference blocks: by window similarity of regions when
/// `--regions` is given (with the query's entropy weights under `--region-weights entropy`).
pub(super) fn block_matcher(
    settings: PlaceSettings,
    blocks: &[Vec<Vec<f64>>],
    regions: Option<RegionSettings>,
    descriptor: &DescriptorArgs,
    query: &Loaded,
) -> Result<PlaceMatcher> {
    Ok(match regions {
        Some(r) => {
            let mut matcher = PlaceMatcher::with_regions(settings, blocks, r)?;
            if r.weighting.weights == RegionWeights::Entropy {
                matcher.set_region_query_weights(grey_entropies(descriptor, query)?)?;
            }
            matcher
        }
        None => PlaceMatcher::new(settings, blocks)?,
    })
}

/// `--region-weights entropy`: each query image's regions' grey-level entropy (the image read
/// again, in the order of the query's descriptors).
fn grey_entropies(descriptor: &DescriptorArgs, query: &Loaded) -> Result<Vec<Vec<f64>>> {
    (query.frames.names.par_iter())
        .map(|name| {
            let path = std::path::Path::new(name);
            let image = load_grey(path).with_context(|| format!("reading {}", path.display()))?;
            grey_entropy(&descriptor.descriptor, &image)
                .with_context(|| format!("--region-weights entropy: {}", path.display()))
        })
        .collect()
}

/// The reference images' blocks of atoms (every image readable, in source order) and the
/// seconds reading and describing took.
pub(super) fn reference_blocks(
    fields: &MatchFields,
    gt_file: &[PathBuf],
    descriptor: &DescriptorArgs,
    (atoms, what): (&AtomArgs, &str),
) -> Result<(Vec<Vec<Vec<f64>>>, f64)> {
    let started = Instant::now();
    let Ok(Source::Images(paths)) = parse_sources(&fields.reference).map(|s| s.excluding(gt_file))
    else {
        bail!("{what} needs image files as --reference (its atoms are described from the images)");
    };
    if paths.is_empty() {
        bail!("the reference set {} is empty", fields.reference.join(" "));
    }
    common::refuse_one_frame(paths.len(), &fields.reference)?;
    let extractor = Extractor::new(descriptor.descriptor)?;
    let bar = common::progress_bar(paths.len(), "atoms");
    let blocks = describe_atoms(&extractor, &atoms.atoms, &paths, &|k| {
        bar.set_position(k as u64)
    })
    .with_context(|| format!("reading {}", fields.reference.join(" ")))?;
    bar.finish_and_clear();
    Ok((blocks, started.elapsed().as_secs_f64()))
}

/// Replaces each query's descriptor by its centred crop's ([`AtomSpec::query_view`]).
fn centre_views(
    query: &mut Loaded,
    sources: &[String],
    gt_file: &[PathBuf],
    descriptor: &DescriptorArgs,
    atoms: &AtomSpec,
) -> Result<()> {
    let started = Instant::now();
    let Ok(Source::Images(paths)) = parse_sources(sources).map(|s| s.excluding(gt_file)) else {
        bail!("--query-view centre needs image files as --query (the view is cut from them)");
    };
    let extractor = Extractor::new(descriptor.descriptor)?;
    let views = describe_atoms(&extractor, &atoms.query_view(), &paths, &|_| {})
        .with_context(|| format!("reading {}", sources.join(" ")))?;
    query.frames.descriptors = views.into_iter().map(|mut v| v.swap_remove(0)).collect();
    query.describe_seconds += started.elapsed().as_secs_f64();
    Ok(())
}

/// K as given, or by the route test over each query's nearest place (`--sequence auto`).
pub(super) fn sequence_length(
    detector: &DetectorArgs,
    blocks: &[Vec<Vec<f64>>],
    query: &Loaded,
    regions: Option<RegionSettings>,
) -> Result<(usize, Option<RouteTest>)> {
    match detector.sequence.unwrap_or(SequenceArg::Auto) {
        SequenceArg::Frames(k) => Ok((k.max(1), None)),
        SequenceArg::Auto => {
            let slope = detector.max_slope.unwrap_or(MATCH_MAX_SLOPE);
            let queries = &query.frames.descriptors;
            let (k, test) = match regions {
                Some(r) => auto_sequence_regions(blocks, queries, slope, r)?,
                None => auto_sequence(blocks, queries, slope, MATCH_SEQUENCE)?,
            };
            Ok((k, Some(test)))
        }
    }
}

/// One method's summary over a map of places: [`loop_report::summarise`] with the map's
/// storage.
pub(super) fn summarise(
    matcher: &PlaceMatcher,
    records: Vec<LoopRecord>,
    truth: Option<&GroundTruth>,
    seconds: f64,
) -> MethodSummary {
    let settings = matcher.settings();
    let mut summary =
        loop_report::summarise(settings.method, records, truth, settings.tau, seconds);
    summary.storage = Some(PlaceStorage {
        places: matcher.places(),
        atoms: matcher.atoms(),
        bytes_per_place: matcher.bytes_per_place(),
    });
    summary
}

/// Writes summary.json and detections.csv and prints the summary.
pub(super) fn finish(
    summary: &Summary,
    output: &OutputArgs,
    query: &Loaded,
    truth: Option<&GroundTruth>,
) -> Result<()> {
    let folder = output.folder("match")?;
    let methods = summary.methods.all();
    loop_report::write_detections(&folder.join("detections.csv"), &methods, query, truth)?;
    loop_report::write_pr(&folder, &methods)?;
    loop_report::write_plots(&folder, &methods, truth, None)?;
    common::write_json(&folder.join("summary.json"), summary)?;
    if output.json {
        emit(&serde_json::to_string_pretty(summary)?);
    } else {
        print_summary(summary);
        emit(&format!("  outputs in {}", folder.display()));
    }
    Ok(())
}

/// The human summary's line on a fused run: the form, and which evidence its test trusted.
fn fusion_line(f: &FusionReport) -> String {
    let name = |v: serde_json::Result<serde_json::Value>| {
        (v.ok().and_then(|v| v.as_str().map(String::from))).unwrap_or_default()
    };
    let form = match f.settings.form {
        FuseForm::Select => "select".to_string(),
        FuseForm::Prior => format!(
            "prior, γ = {}, {} norm",
            f.settings.weight,
            name(serde_json::to_value(f.settings.norm))
        ),
        other => format!(
            "{}, {} norm",
            name(serde_json::to_value(other)),
            name(serde_json::to_value(f.settings.norm))
        ),
    };
    let choice = match &f.choice {
        Some(c) if c.pairs == 0 => "; no query pairs to test: the whole frame".to_string(),
        Some(c) => format!(
            "; the {} test trusts the {}: whole frame {:.3}, regions {:.3} over {} query pairs",
            name(serde_json::to_value(f.settings.test)),
            match c.chosen {
                Evidences::Whole => "whole frame",
                Evidences::Regions => "regions",
            },
            c.whole,
            c.regions,
            c.pairs
        ),
        None => String::new(),
    };
    format!(
        "  fused with {} regions ({form}{choice})",
        f.region_descriptor
    )
}

/// The human summary: the run's parameters, then one line per method.
fn print_summary(summary: &Summary) {
    let p = &summary.parameters;
    emit(&format!(
        "match {} frames ({}, {}, query {}, K = {} {}), described in {:.2} s",
        summary.frames,
        p.descriptor,
        match &p.regions {
            Some(r) => format!(
                "regions {} ({} l1 atoms of the top {}, {} weights, keep {})",
                r.window,
                serde_json::to_value(r.atoms)
                    .unwrap_or_default()
                    .as_str()
                    .unwrap_or(""),
                r.candidates,
                serde_json::to_value(r.weighting.weights)
                    .unwrap_or_default()
                    .as_str()
                    .unwrap_or(""),
                r.weighting.keep
            ),
            None => format!("atoms {} = {} per place", p.atoms, p.atoms_per_place),
        },
        match p.query_view {
            QueryView::Whole => "whole",
            QueryView::Centre => "centre",
        },
        p.sequence,
        p.sequence_rule,
        summary.describe_seconds
    ));
    for m in summary.methods.all() {
        let mut line = format!(
            "  {:<3} accepted {:>5} at τ={}  {:.2} ms/frame  {:.0} bytes/place",
            method_name(m.method),
            m.accepted,
            m.tau,
            m.ms_per_frame,
            m.storage.map_or(0.0, |s| s.bytes_per_place)
        );
        if let Some(e) = &m.evaluation {
            line.push_str(&loop_report::evaluation_text(e, true));
        }
        emit(&line);
    }
    if let Some(f) = &p.fusion {
        emit(&fusion_line(f));
    }
    if let Some(test) = &p.route {
        loop_report::route_lines(test, p.sequence, "places", p.settings.max_slope);
    }
}
