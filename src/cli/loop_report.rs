//! What `loops` and `match` write: summary.json's shape (the run's parameters, then one
//! section per method under `methods`, keyed `l1` and `nn`, whatever `--method` ran: the
//! schema of docs/loop-closure.md), detections.csv, pr.csv, the plots and the human summary on
//! stdout.

use super::common::{self, emit, DescriptorArgs, Loaded, OutputArgs, SkippedFrame};
use anyhow::{bail, Result};
use l1place::datasets::{Frames, GroundTruth};
use l1place::eval::{csv::write_csv, plots, PrPoint};
use l1place::tasks::loop_closure::{
    evaluate, LoopError, LoopEvaluation, LoopRecord, LoopSettings, Method,
};
use l1place::tasks::route::{self, RouteTest};
use serde::ser::SerializeMap;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// How the run's K was chosen, as recorded in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub(super) enum SequenceRule {
    /// Given (or the command's fixed default).
    Fixed,
    /// Chosen by the route test.
    Auto,
}

/// The run's parameters as recorded in the summary.
#[derive(Debug, Serialize)]
pub(super) struct Parameters {
    pub(super) descriptor: String,
    /// Every detector setting of the run (of its first method's pass with `--method both`).
    #[serde(flatten)]
    pub(super) settings: LoopSettings,
    /// fixed (K as given or the command's default) or auto (K from the route test).
    pub(super) sequence_rule: SequenceRule,
    /// The route test behind an auto K.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) route: Option<RouteTest>,
    pub(super) ground_truth: Option<String>,
}

/// The methods' sections of a summary (`"methods": {"l1": {…}, "nn": {…}}`), ℓ1 first, each
/// keyed by its method's name: one shape for `--method l1`, `nn` and `both`.
#[derive(Debug)]
pub(super) struct Methods<T>(Vec<T>);

/// A method's section of a summary: which method it holds.
pub(super) trait MethodSection {
    /// The method.
    fn method(&self) -> Method;
}

/// What pr.csv and the plots read of one method's run (`loops`' and `match`'s summaries).
pub(super) trait ReportedMethod: MethodSection {
    /// Its evaluation against ground truth, when given.
    fn evaluation(&self) -> Option<&LoopEvaluation>;
    /// Its records, one per frame.
    fn records(&self) -> &[LoopRecord];
}

impl<T: MethodSection> Methods<T> {
    /// From the sections in [`super::common::MethodChoice::methods`] order (one or two).
    pub(super) fn from_vec(sections: Vec<T>) -> Result<Self> {
        if sections.is_empty() || sections.len() > 2 {
            bail!("internal: {} methods", sections.len());
        }
        Ok(Methods(sections))
    }

    /// Every section, ℓ1 first.
    pub(super) fn all(&self) -> Vec<&T> {
        self.0.iter().collect()
    }
}

impl<T: MethodSection + Serialize> Serialize for Methods<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for section in &self.0 {
            map.serialize_entry(method_name(section.method()), section)?;
        }
        map.end()
    }
}

/// A method's scores against ground truth, flat in its section (`frames` is the summary's
/// own, once, at the top).
#[derive(Debug, Serialize)]
pub(super) struct Scores {
    frames_with_loop: usize,
    detections: usize,
    precision: f64,
    recall: f64,
    recall_at_100_precision: f64,
    average_precision: f64,
    recall_at_1: f64,
    recall_at_5: f64,
    recall_at_10: f64,
    best_recall_at_precision_90: f64,
    tau_at_precision_90: Option<f64>,
}

impl Scores {
    /// The numbers of `e` the summary reports.
    pub(super) fn of(e: &LoopEvaluation) -> Scores {
        let m = &e.metrics;
        Scores {
            frames_with_loop: m.frames_with_loop,
            detections: m.detections,
            precision: m.precision,
            recall: m.recall,
            recall_at_100_precision: m.recall_at_100_precision,
            average_precision: m.average_precision,
            recall_at_1: m.recall_at_1,
            recall_at_5: e.recall_at_5,
            recall_at_10: e.recall_at_10,
            best_recall_at_precision_90: e.best_recall_at_precision_90,
            tau_at_precision_90: e.tau_at_precision_90,
        }
    }
}

/// One method's results.
#[derive(Debug, Serialize)]
pub(super) struct MethodSummary {
    #[serde(skip)]
    pub(super) method: Method,
    /// The τ this method decided with.
    pub(super) tau: f64,
    /// Accepted hypotheses at τ.
    pub(super) accepted: usize,
    /// Against ground truth (absent without it).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub(super) scores: Option<Scores>,
    #[serde(skip)]
    pub(super) evaluation: Option<LoopEvaluation>,
    pub(super) ms_per_frame: f64,
    pub(super) solve_ms_per_frame: f64,
    pub(super) steps_per_frame: f64,
    /// `match`'s map of places (absent for `loops`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub(super) storage: Option<PlaceStorage>,
    /// How many solves ended in each status (`solved`, `max_iterations`, `degenerate`, …).
    pub(super) statuses: std::collections::BTreeMap<String, usize>,
    #[serde(skip)]
    pub(super) records: Vec<LoopRecord>,
}

/// The reference map of a `match` run: its places, their atoms and the bytes a place costs.
#[derive(Debug, Clone, Copy, Serialize)]
pub(super) struct PlaceStorage {
    pub(super) places: usize,
    pub(super) atoms: usize,
    /// Atom storage of the map (f64 columns) per place.
    pub(super) bytes_per_place: f64,
}

impl MethodSection for MethodSummary {
    fn method(&self) -> Method {
        self.method
    }
}

impl ReportedMethod for MethodSummary {
    fn evaluation(&self) -> Option<&LoopEvaluation> {
        self.evaluation.as_ref()
    }
    fn records(&self) -> &[LoopRecord] {
        &self.records
    }
}

/// What `summary.json` holds.
#[derive(Debug, Serialize)]
pub(super) struct Summary {
    pub(super) command: &'static str,
    pub(super) sources: Vec<String>,
    pub(super) frames: usize,
    pub(super) parameters: Parameters,
    pub(super) describe_seconds: f64,
    pub(super) skipped: Vec<SkippedFrame>,
    /// Whether a signal (SIGINT, SIGTERM) stopped the run before its last frame: `frames` and
    /// the outputs cover the frames processed until then.
    pub(super) interrupted: bool,
    /// Frames the map already held and `--resume` skipped.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) resumed_skipped: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) map: Option<MapSummary>,
    pub(super) methods: Methods<MethodSummary>,
}

/// The persistent map of a `loops --map` run.
#[derive(Debug, Serialize)]
pub(super) struct MapSummary {
    pub(super) file: PathBuf,
    /// Frames the map held before this run (this run's frame indices start here).
    pub(super) frames_before: usize,
    /// Frames it holds after.
    pub(super) frames_after: usize,
    /// Wall time spent saving the map (every --save-every save and the final one), seconds.
    pub(super) save_seconds: f64,
}

/// Renumbers records from described-frame order to source positions: the record's own frame
/// through `queries`, its hypothesis, candidates and pattern through `candidates` (the same
/// frames for `loops`, the reference set for `match`).
pub(super) fn to_source(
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

/// A detector's error with the name of the frame it names (frame `first` is `names[0]`).
pub(super) fn named(error: LoopError, first: usize, names: &[String]) -> anyhow::Error {
    match error.frame().and_then(|k| k.checked_sub(first)) {
        Some(k) if k < names.len() => anyhow::Error::new(error).context(names[k].clone()),
        _ => anyhow::Error::new(error),
    }
}

pub(super) fn method_name(method: Method) -> &'static str {
    match method {
        Method::L1 => "l1",
        Method::Nn => "nn",
    }
}

pub(super) fn parameters(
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

pub(super) fn summarise(
    method: Method,
    records: Vec<LoopRecord>,
    truth: Option<&GroundTruth>,
    tau: f64,
    seconds: f64,
) -> MethodSummary {
    let frames = records.len().max(1) as f64;
    let evaluation = truth.map(|t| evaluate(&records, t, tau));
    MethodSummary {
        method,
        tau,
        accepted: records.iter().filter(|r| r.accepted).count(),
        scores: evaluation.as_ref().map(Scores::of),
        evaluation,
        ms_per_frame: seconds * 1e3 / frames,
        solve_ms_per_frame: records.iter().map(|r| r.solve_seconds).sum::<f64>() * 1e3 / frames,
        steps_per_frame: records.iter().map(|r| r.steps).sum::<usize>() as f64 / frames,
        storage: None,
        statuses: common::count_statuses(records.iter().map(|r| r.status)),
        records,
    }
}

/// Writes every output file and prints the summary.
pub(super) fn finish(
    summary: &Summary,
    output: &OutputArgs,
    command: &str,
    queries: &Loaded,
    truth: Option<&GroundTruth>,
    poses: Option<Vec<[f64; 2]>>,
) -> Result<()> {
    let folder = output.folder(command)?;
    let methods = summary.methods.all();
    write_detections(&folder.join("detections.csv"), &methods, queries, truth)?;
    write_pr(&folder, &methods)?;
    write_plots(&folder, &methods, truth, poses.as_deref())?;
    common::write_json(&folder.join("summary.json"), summary)?;
    if output.json {
        emit(&serde_json::to_string_pretty(summary)?);
    } else {
        print_human(summary, &folder);
    }
    Ok(())
}

/// The human summary's evaluation of one method: loops, precision, recall, recall@100%P, AP,
/// recall@1 and, for `match` (`ranks`), R@5 and R@10.
pub(super) fn evaluation_text(e: &LoopEvaluation, ranks: bool) -> String {
    let x = &e.metrics;
    let mut text = format!(
        "  | loops {}  precision {:.3}  recall {:.3}  recall@100%P {:.3}  AP {:.3}  recall@1 {:.3}",
        x.frames_with_loop,
        x.precision,
        x.recall,
        x.recall_at_100_precision,
        x.average_precision,
        x.recall_at_1
    );
    if ranks {
        text.push_str(&format!(
            "  R@5 {:.3}  R@10 {:.3}",
            e.recall_at_5, e.recall_at_10
        ));
    }
    text
}

/// pr.csv and pr.png: precision and recall at every τ, per evaluated method; the legend names
/// each method's AP and a cross marks what its τ gave.
pub(super) fn write_pr<M: ReportedMethod>(folder: &Path, methods: &[&M]) -> Result<()> {
    let evaluated: Vec<(&str, &LoopEvaluation)> = methods
        .iter()
        .filter_map(|m| m.evaluation().map(|e| (method_name(m.method()), e)))
        .collect();
    if evaluated.is_empty() {
        return Ok(());
    }
    let rows = evaluated.iter().flat_map(|(name, e)| {
        e.tau_pr.iter().map(move |p| {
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
    let labels: Vec<String> = (evaluated.iter())
        .map(|(name, e)| format!("{name} (AP {:.3}), × at τ", e.metrics.average_precision))
        .collect();
    let curves: Vec<(&str, &[PrPoint])> = (labels.iter().zip(&evaluated))
        .map(|(label, (_, e))| (label.as_str(), e.tau_pr.as_slice()))
        .collect();
    let operating: Vec<(f64, f64)> = (evaluated.iter())
        .map(|(_, e)| (e.metrics.recall, e.metrics.precision))
        .collect();
    let pr = folder.join("pr.png");
    plots::plot_pr_operating(&pr, "precision–recall over τ", &curves, &operating)?;
    Ok(())
}

/// sparsity.png (ℓ1 only: the baseline has no sparse code), timing.png (every method, a dot
/// per frame) and,
/// with poses, trajectory.png (ℓ1's accepted loops); each title says which methods it shows.
pub(super) fn write_plots<M: ReportedMethod>(
    folder: &Path,
    methods: &[&M],
    truth: Option<&GroundTruth>,
    poses: Option<&[[f64; 2]]>,
) -> Result<()> {
    let timing: Vec<(&str, Vec<(f64, f64)>)> = (methods.iter())
        .map(|m| {
            let points = m.records().iter();
            let points = points.map(|r| (r.dictionary_size as f64, r.solve_seconds * 1e3));
            (method_name(m.method()), points.collect())
        })
        .collect();
    let names: Vec<&str> = timing.iter().map(|(name, _)| *name).collect();
    plots::plot_scatter(
        &folder.join("timing.png"),
        &format!("per-frame solve time ({})", names.join(", ")),
        "dictionary size (columns)",
        "solve time (ms)",
        &timing,
    )?;
    let Some(l1) = methods.iter().find(|m| m.method() == Method::L1) else {
        return Ok(());
    };
    let l1_records = l1.records();
    let accepted: Vec<(usize, usize, Option<bool>)> = l1_records
        .iter()
        .filter(|r| r.accepted)
        .filter_map(|r| {
            let h = r.hypothesis?;
            Some((
                r.frame,
                h,
                truth.map(|t| r.frame < t.frames && t.is_match(r.frame, h)),
            ))
        })
        .collect();
    let dots: Vec<(usize, usize)> = l1_records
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
    let size = l1_records.iter().map(|r| r.frame + 1).max().unwrap_or(0);
    plots::plot_sparsity_pattern(
        &folder.join("sparsity.png"),
        "ℓ1 sparsity pattern: coefficients above 0.1 of ‖α‖",
        size,
        &dots,
        &gt_cells,
        &accepted,
    )?;
    if let Some(poses) = poses {
        let edges: Vec<(usize, usize, bool)> = (accepted.iter())
            .map(|&(i, j, correct)| (i, j, correct == Some(true)))
            .collect();
        plots::plot_trajectory(
            &folder.join("trajectory.png"),
            "trajectory with the ℓ1 method's accepted loop closures",
            poses,
            &edges,
        )?;
    }
    Ok(())
}

pub(super) fn write_detections<M: ReportedMethod>(
    path: &Path,
    methods: &[&M],
    queries: &Loaded,
    truth: Option<&GroundTruth>,
) -> Result<()> {
    let rows = methods.iter().flat_map(|m| {
        m.records().iter().map(move |r| {
            let correct = match (truth, r.hypothesis) {
                (Some(t), Some(h)) => (r.frame < t.frames && t.is_match(r.frame, h)).to_string(),
                _ => String::new(),
            };
            vec![
                method_name(m.method()).to_string(),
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
                r.tau.to_string(),
                r.accepted.to_string(),
                correct,
                r.innovation_share.to_string(),
                r.steps.to_string(),
                common::status_name(r.status),
                r.dictionary_size.to_string(),
                r.recent_past.map_or(String::new(), |w| w.to_string()),
                r.camera_step.map_or(String::new(), |s| s.to_string()),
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
            "tau",
            "accepted",
            "correct",
            "innovation_share",
            "steps",
            "status",
            "dictionary_size",
            "recent_past",
            "camera_step",
            "solve_ms",
        ],
        rows,
    )?;
    Ok(())
}

/// A line for a route whose pace a line of `k` queries over the searched slopes cannot follow
/// ([`route::pace_slope`]), naming the `--max-slope` that would; `None` otherwise.
pub(super) fn pace_hint(test: &RouteTest, max_slope: f64, k: usize) -> Option<String> {
    let (pace, slope) = route::pace_slope(test, max_slope, k)?;
    Some(format!(
        "  pace: the queries move {pace:.2} reference frames each, beyond the searched slopes \
         (up to {max_slope}); --max-slope {slope:.2} follows it \
         (docs/decisions/24-match-slope-pace.md)"
    ))
}

/// The route test's lines: the K chosen, the test's statistics and pace (`unit`: what the top-1
/// indices name, "references" or "places"), then any [`pace_hint`].
pub(super) fn route_lines(test: &RouteTest, k: usize, unit: &str, max_slope: f64) {
    let pace = test
        .pace
        .map_or(String::new(), |p| format!(", pace {p:.3}"));
    emit(&format!(
        "  sequence auto: K = {k} ({}: {} of {} consecutive query pairs step 1..{} {unit} \
         forward, chance {:.3}, p = {:.1e} against α = {:.0e}{pace})",
        if test.route { "a route" } else { "no route" },
        test.steps_within,
        test.pairs,
        test.reach,
        test.chance,
        test.p_value,
        test.alpha
    ));
    if let Some(hint) = pace_hint(test, max_slope, k) {
        emit(&hint);
    }
}

pub(super) fn print_human(summary: &Summary, folder: &Path) {
    emit(&format!(
        "{} {} frames ({}), described in {:.2} s",
        summary.command, summary.frames, summary.parameters.descriptor, summary.describe_seconds
    ));
    // Under the run's null τ is each frame's own, at most the configured one.
    let settings = &summary.parameters.settings;
    let at = if settings.tau_floor < settings.tau {
        "τ≤"
    } else {
        "τ="
    };
    for m in summary.methods.all() {
        let mut line = format!(
            "  {:<3} accepted {:>5} at {at}{}  {:.2} ms/frame",
            method_name(m.method),
            m.accepted,
            m.tau,
            m.ms_per_frame
        );
        if let Some(e) = &m.evaluation {
            line.push_str(&evaluation_text(e, summary.command == "match"));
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
        let settings = &summary.parameters.settings;
        route_lines(test, settings.sequence, "references", settings.max_slope);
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

#[cfg(test)]
mod tests {
    use super::*;
    use l1place::tasks::route::{route_test, ROUTE_ALPHA};

    #[test]
    fn a_route_faster_than_the_slopes_gets_a_hint_naming_the_slope_that_follows_it() {
        let aligned: Vec<usize> = (0..200).collect();
        let test = route_test(&aligned, 200, 2, ROUTE_ALPHA).unwrap();
        assert_eq!(pace_hint(&test, 1.0, 20), None);
        let fast: Vec<usize> = (0..150).map(|q| q * 4 / 3).collect();
        let test = route_test(&fast, 200, 3, ROUTE_ALPHA).unwrap();
        let hint = pace_hint(&test, 1.0, 20).expect("a hint at slope 1");
        let named: f64 = (hint.split("--max-slope ").nth(1))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .expect("the hint names a slope");
        assert!((1.25..=1.45).contains(&named), "{hint}");
        assert_eq!(
            pace_hint(&test, named, 20),
            None,
            "the named slope follows the pace"
        );
        let shuffled = RouteTest {
            route: false,
            ..test
        };
        assert_eq!(pace_hint(&shuffled, 1.0, 20), None);
    }
}
