//! The loop detector's command-line flags, shared by `loops`, `match` and `stream`. Every flag
//! is optional: a flag left out keeps the setting of the base it is set over (a continued map's
//! stored settings, else the command's defaults, [`LoopSettings::default`] or
//! [`LoopSettings::match_defaults`]), and the flags given become a set of changes applied by
//! [`LoopSettings::with_changes`], the one path by which a setting changes.

use super::common::MethodChoice;
use anyhow::{bail, Result};
use clap::Args;
use l1place::features::AtomSpec;
use l1place::tasks::loop_closure::{
    Decision, Exclusion, Hypotheses, LambdaRule, LoopSettings, Method, Score, Slack,
};
use serde::Serialize;
use serde_json::{Map, Value};

/// Detector parameters shared by `loops`, `match` and `stream`; each flag's id is its
/// setting's name (`--lambda-rule` sets `lambda_rule`).
#[derive(Debug, Clone, Default, Args, Serialize)]
pub struct DetectorArgs {
    /// Lasso weight: a fraction of λ₀ = ‖Dᵀb‖∞ in (0, 1) (--lambda-rule relative, the default,
    /// the same sparsity for any descriptor length) or λ itself (absolute, > 0) [default: 0.02].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// How --lambda is read: relative to λ₀ or absolute [default: relative].
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda_rule: Option<LambdaRule>,
    /// Acceptance threshold τ, in [0, 1] [default: 0.6 for loops and stream (chosen on the
    /// synthetic world); for match 0.45 with l1 and 0.25 with nn (chosen on Nordland)].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// loops and stream (match refuses it): the lowest τ the run's own null may lower τ to, in
    /// [0, 1]: each frame is compared with
    /// the median τ limit of the earlier frames that passed every test not reading τ, plus
    /// --null-offset, clamped to [this, τ],
    /// once 50 limits have arrived; at or above --tau, τ is fixed [default: 1.0, fixed; 0.45
    /// follows the run, docs/decisions/23-loop-null-warmup.md: gardens-point-loop's recall
    /// rises from 0.05-0.18 to 0.20-0.28, but four real held-out runs fell below precision 0.9].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_floor: Option<f64>,
    /// loops and stream: how far above the run's median τ limit (revisits and look-alikes
    /// alike) a frame's τ
    /// sits when --tau-floor is below --tau, in [-1, 1] [default: 0.15, chosen on the 20
    /// choice runs of docs/decisions/23-loop-null-tau.md].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub null_offset: Option<f64>,
    /// How τ decides: explained accepts when score ≥ τ·ē (ē: the mean explained share of the
    /// frames the score reads, so τ bounds the normalised coefficients), concentrated when
    /// explained's test passes and the hypothesis's place holds at least --place-share of its
    /// line's evidence (l1 only), score when score ≥ τ, margin when 1 − (S₂ − μ)/(score − μ)
    /// ≥ τ (S₂: the best score more than --margin-radius columns from the hypothesis, μ: the
    /// mean score of all columns) [default: explained for loops and stream (with --consistent;
    /// chosen on the synthetic world, rtabmap-corridor, gardens-point-loop and Nordland),
    /// margin for match].
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decision: Option<Decision>,
    /// --decision margin: columns within this distance of the hypothesis are its own place
    /// [default: 10].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin_radius: Option<usize>,
    /// --decision concentrated: the share in [0, 1] of the evidence of the hypothesis's line
    /// that its place (±1 column) must hold [default: 0.3].
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub place_share: Option<f64>,
    /// Which columns may be the hypothesis: supported (those the frame itself gives evidence
    /// to) or all (the sequence line alone decides) [default: supported for loops and stream,
    /// all for match].
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hypotheses: Option<Hypotheses>,
    /// Confidence measure [default: sequence].
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<Score>,
    /// Frames K summed by the sequence score; K = 1 is single-image recognition. `auto` (match
    /// only) tests whether consecutive queries progress along the reference: it counts the
    /// consecutive pairs whose nearest references (cosine) step 1 to max(2, ⌈2·max-slope⌉)
    /// forward and takes K on a route when a one-sided binomial test rejects a random query
    /// order at p < 0.001, K = 1 otherwise (shuffled queries, fixed cameras); summary.json
    /// records the test and the route's pace. On image files (and with --atoms or --regions)
    /// match's line of K is centred on each query, K = 40 on a route; the whole-frame detector
    /// (--fuse none, descriptor files, --map) trails it, K = 20 [default: 5 for loops and stream
    /// (chosen on rtabmap-corridor), auto for match (docs/decisions/24-match-centred-line.md)].
    #[arg(long, value_name = "K|auto")]
    #[serde(skip)]
    pub sequence: Option<SequenceArg>,
    /// A second, longer sequence length L: each column scores the better of its K- and L-frame
    /// means, and the test passes over either; off when L ≤ K or K = 1 [default: 10 for loops
    /// and stream (chosen on the synthetic world), 0 (off) for match].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub long_sequence: Option<usize>,
    /// Largest slope (reference frames per query frame) the sequence score searches, from
    /// 1/S to S in geometric steps; 1 searches the unit slope only [default: 1.0 for loops,
    /// stream and match's whole-frame detector; 1.1 for match's centred line, in steps of at
    /// most 1 + 4/K: 1/1.1, 1, 1.1 at K = 40].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_slope: Option<f64>,
    /// Sequence score: max takes the best of the ±1 columns around the line, place their mean
    /// (place-level evidence; its scores run lower, so pair it with a lower --tau), place-rank
    /// ranks by their mean and decides on their best (the same τ as max) [default: place-rank
    /// for loops and stream (chosen on the synthetic world), max for match].
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slack: Option<Slack>,
    /// Temporal consistency (sequence score): accept a hypothesis only when the K frames
    /// before this one point to the same place one step back along the route (within 2
    /// columns, either direction) [default: true for loops and stream (chosen on
    /// rtabmap-corridor), false for match].
    #[arg(long, value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub consistent: Option<bool>,
    /// Temporal consistency over the camera's own time scale: a hypothesis that every frame of
    /// the last --chain-span half-drops has pointed to (one direction, steps of at most 3
    /// columns, each frame passing the other tests, moving along the map over them) is
    /// accepted at τ minus this; its tau_limit
    /// is the chain's weakest limit plus this; 0 turns it off [default: 0.15 for loops and
    /// stream (chosen with Nordland held out, docs/decisions/23-loop-chain.md), 0 for match].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chain_bonus: Option<f64>,
    /// The chain's length for --chain-bonus, in half-drops of the recent past (the recent
    /// past's frames over --recent-span; W over it under fixed exclusion), rounded up
    /// [default: 1.25].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chain_span: Option<f64>,
    /// Read the line's share of its frames' code above chance: with m frames to choose among,
    /// a line reading this many columns per frame takes w/m by chance, and the τ limit r
    /// becomes (r − w/m)/(1 − w/m); 0 turns it off [default: 5.0 (chosen with Nordland walks
    /// and the harness's choice runs, docs/decisions/23-loop-atoms.md round 5); match decides
    /// by its margin, which this does not touch].
    #[arg(long, value_name = "W")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chance_width: Option<f64>,
    /// l1, nn (cosine nearest neighbour), or both (loops and match) [default: l1; stream: the
    /// map's].
    #[arg(long, value_enum)]
    #[serde(skip)]
    pub method: Option<MethodChoice>,
    /// Centre against the map's running mean (formerly --whiten): subtract the mean of the
    /// map's columns from every column and from the query (each renormalised) before the solve
    /// and the cosines; `--center=false` turns it off. Off by default: measured in
    /// docs/loop-closure.md, it misses the operating point on the corridor's hog:64x48 and
    /// thumb:8x6 (frames are solved one by one when on).
    #[arg(long, alias = "whiten", value_name = "BOOL", num_args = 0..=1,
          require_equals = true, default_missing_value = "true")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub center: Option<bool>,
}

/// The recent-past flags of `loops` and `stream` (a reference map for `match` has no recent
/// past).
#[derive(Debug, Clone, Default, Args, Serialize)]
pub struct RecentArgs {
    /// Temporal window W: frame j is a candidate for frame i only when i − j > W (a lower
    /// bound under adaptive and measured exclusion) [default: 10].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<usize>,
    /// fixed: exactly the last W frames are kept out; adaptive: also every older frame still
    /// as similar to the present as half the way from the map's mean to the previous frame;
    /// measured (the default): the camera's recent past, --recent-span times the lag at which a
    /// frame's similarity to the frames before it, averaged over the last 200 frames, falls
    /// halfway to the background (at least W), and no hypothesis may lie inside it.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exclusion: Option<Exclusion>,
    /// --exclusion measured: the recent past in the camera's half-drops (see --exclusion)
    /// [default: 10.0].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recent_span: Option<f64>,
    /// The camera's step, f in [0, 1): the lag at which a frame's similarity to the frames
    /// before it (above the background μ, averaged over the last 200 frames) falls below f of
    /// its similarity to itself (1 − μ). Each frame is decided with s = that step clamped to
    /// [1, 8] frames: K and L read as round(K·s) and round(L·s) frames and W (the recent
    /// past's floor) as ⌈W·s⌉, so a camera recording r times as many frames per metre is
    /// judged over the same stretch of route; every record carries its camera_step; 0 turns
    /// it off, every length in frames [default: 0.0].
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera_step: Option<f64>,
}

/// The map's places as blocks of atoms, for `loops` and `stream` (`match` has its own
/// `--atoms`, for its reference).
#[derive(Debug, Clone, Default, Args, Serialize)]
pub struct AtomsArgs {
    /// Each frame enters the map as a block of atoms: one (the whole frame) or
    /// crops:CxR@S[:mirror][:whole], C x R crops of S times its width and height, spread from
    /// edge to edge (:mirror adds each mirrored, :whole the whole frame); the query stays the
    /// whole frame, solved over every atom, and a frame's evidence is its block's sum (nn: its
    /// best atom's cosine). Image sources only [default: one].
    #[arg(long, value_name = "SPEC")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atoms: Option<AtomSpec>,
}

impl AtomsArgs {
    /// The changes this flag makes.
    pub fn changes(&self) -> Map<String, Value> {
        given(self)
    }
}

/// `--sequence`: a length K, or `auto` (match's K when the queries are a route, else 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceArg {
    /// Decide K from the query order (`route::route_test`).
    Auto,
    /// This many frames.
    Frames(usize),
}

impl std::str::FromStr for SequenceArg {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if text.eq_ignore_ascii_case("auto") {
            return Ok(SequenceArg::Auto);
        }
        text.parse()
            .map(SequenceArg::Frames)
            .map_err(|_| format!("{text:?} is neither a frame count K (0, 1, 2, …) nor auto"))
    }
}

/// The flags given, as changes to a setting's JSON (name → value).
fn given(flags: &impl Serialize) -> Map<String, Value> {
    match serde_json::to_value(flags) {
        Ok(Value::Object(fields)) => fields,
        _ => Map::new(),
    }
}

impl DetectorArgs {
    /// The changes these flags make: every flag given but the method (a run's passes set
    /// theirs) and `--sequence auto` (resolved by `match` before its settings are built).
    pub fn changes(&self) -> Map<String, Value> {
        let mut changes = given(self);
        if let Some(SequenceArg::Frames(k)) = self.sequence {
            changes.insert("sequence".into(), k.into());
        }
        changes
    }

    /// `base` with the flags given set over it, for one method's pass.
    pub fn settings_over(&self, base: LoopSettings, method: Method) -> Result<LoopSettings> {
        let settings = base.with_changes(&self.changes())?;
        Ok(LoopSettings { method, ..settings })
    }

    /// The methods `loops` and `match` run, in order (l1 when `--method` is left out).
    pub fn methods(&self) -> Vec<Method> {
        self.method.unwrap_or(MethodChoice::L1).methods()
    }

    /// The one method `stream` runs: as given, else `base`'s; `both` is refused.
    pub fn single_method(&self, base: Method) -> Result<Method> {
        match self.method {
            None => Ok(base),
            Some(MethodChoice::Both) => bail!("--method both: stream runs one method (l1 or nn)"),
            Some(choice) => Ok(choice.methods()[0]),
        }
    }
}

impl RecentArgs {
    /// The changes these flags make.
    pub fn changes(&self) -> Map<String, Value> {
        given(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[derive(clap::Parser)]
    struct Both {
        #[command(flatten)]
        detector: DetectorArgs,
        #[command(flatten)]
        recent: RecentArgs,
        #[command(flatten)]
        atoms: AtomsArgs,
    }

    /// Every flag's id is a setting's name, and its help states the loops default of that
    /// setting: the help cannot drift from [`LoopSettings::default`].
    #[test]
    fn every_flag_names_a_setting_and_states_its_default() {
        let defaults = serde_json::to_value(LoopSettings::default()).unwrap();
        let command = Both::command();
        for arg in command.get_arguments() {
            let id = arg.get_id().as_str();
            if id == "method" || id == "help" {
                continue;
            }
            let value = defaults
                .get(id)
                .unwrap_or_else(|| panic!("--{id} is no setting"));
            let shown = match value {
                Value::String(text) => text.replace('_', "-"),
                other => other.to_string(),
            };
            let help = arg.get_long_help().or(arg.get_help()).unwrap().to_string();
            let help = help.replace(char::is_whitespace, " ");
            let stated = help.contains(&format!("[default: {shown}"))
                || help.contains(&format!("{shown} (the default)"))
                || (shown == "false" && help.contains("Off by default"));
            assert!(
                stated,
                "--{id}: its help does not state the default {shown}: {help}"
            );
        }
    }

    /// A flag left out keeps the base's setting; one given replaces it.
    #[test]
    fn flags_change_only_what_they_name() {
        let base = LoopSettings {
            tau: 0.084,
            slack: Slack::Place,
            decision: Decision::Score,
            ..LoopSettings::default()
        };
        let flags = DetectorArgs {
            sequence: Some(SequenceArg::Frames(3)),
            slack: Some(Slack::Max),
            ..DetectorArgs::default()
        };
        let settings = flags.settings_over(base.clone(), Method::Nn).unwrap();
        assert_eq!(settings.tau, 0.084);
        assert_eq!(settings.decision, Decision::Score);
        assert_eq!(settings.slack, Slack::Max);
        assert_eq!(settings.sequence, 3);
        assert_eq!(settings.method, Method::Nn);
    }
}
