//! The loop detector's settings: every choice it makes, its defaults and their validation, and
//! the defaults `match` uses instead.

use super::{LoopError, Method};
use crate::features::AtomSpec;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Earlier names of settings, still read from maps, summaries and callers: (old, new).
pub const SETTING_ALIASES: &[(&str, &str)] = &[("whiten", "center")];

/// The sequence length K that `match`'s place matcher (a query traversal against a reference
/// traversal, every query at hand) takes on a route, its line centred on the query
/// (docs/decisions/24-match-centred-line.md); `--sequence auto` takes it on a route
/// (`tasks::route::auto_length`). Loop closure within one run keeps [`LoopSettings::sequence`].
pub const MATCH_SEQUENCE: usize = 40;

/// The sequence length K of `match`'s whole-frame detector, whose line trails the query (it is
/// the online loop detector): chosen on the first third of Nordland's winter queries
/// (Recall@1 rose with K up to 20, the largest tried; `studies/src/bin/loop_match.rs`).
pub const MATCH_SEQUENCE_TRAILING: usize = 20;

/// The largest slope `match`'s place matcher searches unless told otherwise: paces within 10 %
/// of the reference's (docs/decisions/24-match-centred-line.md); the whole-frame detector,
/// `loops` and `stream` keep [`LoopSettings::max_slope`].
pub const MATCH_MAX_SLOPE: f64 = 1.1;

/// The largest `max_slope` the settings accept: lines up to 8 reference frames a frame.
pub const MAX_SLOPE: f64 = 8.0;

/// The decision `match` uses unless told otherwise: [`Decision::Margin`], chosen on the first
/// third of Nordland's winter queries (`studies/src/bin/loop_match_decide.rs`), where the `loops`
/// rule at its τ accepted 82 of 1,192 queries (recall 0.07).
pub const MATCH_DECISION: Decision = Decision::Margin;

/// The τ of [`MATCH_DECISION`] for the ℓ1 method: the middle of the τ range (0.05 … 0.80) where
/// the target was met on the choose third, rounded up to the 0.05 grid (precision first).
pub const MATCH_TAU: f64 = 0.45;

/// The τ of [`MATCH_DECISION`] for the nearest-neighbour baseline, chosen the same way (met at
/// 0.05 … 0.45): a dense cosine score stands out less from its background than sparse evidence.
pub const MATCH_TAU_NN: f64 = 0.25;

/// The slack `match` uses unless told otherwise: [`Slack::Max`], the slack its K and decision
/// were chosen with (`loops` ranks by place-level evidence, [`Slack::PlaceRank`]).
pub const MATCH_SLACK: Slack = Slack::Max;

/// Which columns `match` lets be hypotheses unless told otherwise: all of them. On the choose
/// third this lifted ℓ1's Recall@1 at K = 20 from 0.764 to 0.883: a winter frame's own solve
/// often leaves out the summer frame its sequence line runs through.
pub const MATCH_HYPOTHESES: Hypotheses = Hypotheses::All;

/// Whether `match` asks for temporal consistency unless told otherwise: no, its decision and τ
/// were chosen without it (on Nordland), and a reference map has no recent past to confuse.
pub const MATCH_CONSISTENT: bool = false;

/// The neighbourhood of [`Decision::Margin`] in columns: half of [`MATCH_SEQUENCE_TRAILING`]
/// (2, 5, 10 and 20 met the target at the same τ on the choose third).
pub const MATCH_MARGIN_RADIUS: usize = 10;

/// Confidence measure of a hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Score {
    /// `max_j |x̂_j|`, the paper's score (cosine similarity for the baseline).
    Coefficient,
    /// `max_j |x̂_j|·(1 − innovation share)`.
    Explained,
    /// Evidence summed along the diagonal over the last K frames.
    Sequence,
}

/// How the lasso weight is set for each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LambdaRule {
    /// `λ = lambda · λ₀` with `λ₀ = ‖Dᵀb‖∞`, the smallest λ with α = 0: the same sparsity
    /// whatever the descriptor's length.
    Relative,
    /// `λ = lambda` as given.
    Absolute,
}

/// How the sequence score reads the ±1 column of slack around each point of its line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Slack {
    /// The largest evidence of the three columns: the frame's best match near the line.
    Max,
    /// A third of their sum: place-level evidence, as categorization sums a class.
    Place,
    /// Ranks hypotheses by place-level evidence (as `place`) and decides as `max` does: the
    /// hypothesis is accepted when its line's `max` score passes the test (the record's
    /// `threshold` is scaled by the ratio of the two scores); `loops`' default.
    #[serde(alias = "place-rank")]
    PlaceRank,
}

/// When a hypothesis is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// `score ≥ τ`.
    Score,
    /// `score ≥ τ·ē`, ē the mean explained share `1 − ‖e‖₁/‖α‖₁` of the frames the score
    /// reads (the last K for `sequence`, the frame itself for `explained`, 1 for `coefficient`
    /// and for the baseline): the score's discount taken out of the test, so τ bounds the
    /// normalised coefficients along the line (for K = 1 the paper's `|x̂_j| ≥ τ`) while the
    /// ranking keeps the discount. `loops`' default, with the measured recent past and the
    /// consistency test (docs/decisions/23-loop-consistency.md).
    Explained,
    /// `1 − (S₂ − μ)/(S − μ) ≥ τ`, S₂ the best score of any column more than the margin
    /// radius (`margin_radius`) columns from the hypothesis and μ the mean score of every
    /// column (both over every column, not only those the frame gives evidence to): the best
    /// place must stand out from everything outside its neighbourhood, a ratio that needs no
    /// scale (SeqSLAM's uniqueness; `match`'s default).
    Margin,
    /// `explained`'s test, and the hypothesis's place must hold at least `place_share` of the
    /// evidence that the frames of its line give the whole map (the line, length and slope
    /// that pass the test; ±1 column around each point): a revisit concentrates the sparse
    /// coefficients on one place, a look-alike spreads them. ℓ1 only (the baseline's cosines
    /// are dense, so it keeps `explained`'s test). Chosen with its share of 0.3 on 15
    /// synthetic worlds; no longer the default: on Nordland (summer then winter) it refuses
    /// every true loop.
    Concentrated,
}

/// The place share [`Decision::Concentrated`] requires unless told otherwise: with τ = 0.60 it
/// met the operating point on 13 of the 15 synthetic worlds it was chosen on (seeds 1–4 and
/// 2014 at densities 1, 2, 4; `explained` alone: 8), the grid 0.20 … 0.34 in steps of 0.02.
pub const PLACE_SHARE: f64 = 0.3;

/// The measured recent past in half-drops ([`Exclusion::Measured`]).
pub const RECENT_SPAN: f64 = 10.0;

/// The largest camera step [`LoopSettings::camera_step`] counts: K, L and the recent past's floor
/// grow at most this many times (the evidence history holds `STEP_CAP · L` frames).
pub const STEP_CAP: f64 = 8.0;

/// The smallest score a hypothesis may be accepted with, whatever its ratio to the explained
/// share: a line whose evidence is tiny in absolute terms is no loop (ℓ1 and the baseline alike).
pub const SCORE_FLOOR: f64 = 0.05;

/// τ's bonus for a hypothesis held in a chain ([`LoopSettings::chain_bonus`]): chosen on the
/// corridor (three descriptors), gardens-point-loop (two) and the synthetic world (densities 1,
/// 2, 4) with Nordland held out (docs/decisions/23-loop-chain.md).
pub const CHAIN_BONUS: f64 = 0.15;

/// [`LoopSettings::tau_floor`]'s default: 1, at or above any τ, so τ is fixed. The run's null
/// (`tau_floor` 0.45, [`NULL_OFFSET`], after [`super::NULL_WARMUP`] limits) met every condition
/// today's τ meets on the 20 choice runs of docs/decisions/23-loop-null-warmup.md and lifted
/// gardens-point-loop to its recall target, but on the held-out runs it took five precisions
/// below 0.9 (four on Nordland with gist), so it is opt-in.
pub const TAU_FLOOR: f64 = 1.0;

/// The floor of the run's null as chosen (M1 of docs/decisions/23-loop-null-tau.md, kept by W1 of
/// docs/decisions/23-loop-null-warmup.md; opt-in):
/// `--tau-floor 0.45`.
pub const NULL_TAU_FLOOR: f64 = 0.45;

/// [`LoopSettings::null_offset`]'s default: chosen on the 20 choice runs of
/// docs/decisions/23-loop-null-tau.md (M1), the rest held out.
pub const NULL_OFFSET: f64 = 0.15;

/// [`LoopSettings::chance_width`]'s default: a line reads its frames' best of 3 columns over
/// several slopes and two lengths, and takes about 5/m of a code spread by chance over m frames.
/// Chosen on the harness's 20 choice runs and 12 Nordland walks among 1, 2, 3, 5 and 8, with
/// 19 held-out runs and 12 other walks held out (docs/decisions/23-loop-atoms.md, round 5).
pub const CHANCE_WIDTH: f64 = 5.0;

/// The chain's length in the camera's half-drops ([`LoopSettings::chain_span`]), chosen with
/// [`CHAIN_BONUS`].
pub const CHAIN_SPAN: f64 = 1.25;

/// How far, in columns, the hypothesis may lie from one step along the line of the previous
/// K frames' own hypothesis under [`LoopSettings::consistent`]: the sequence score's ±1 column
/// of slack and one frame of speed change.
pub const CONSISTENCY_SLACK: usize = 2;

/// Which columns may be a frame's hypothesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Hypotheses {
    /// Only columns the frame itself gives evidence to (`loops`' default).
    Supported,
    /// Every column: the sequence line alone decides (`match`'s default).
    All,
}

/// Which recent frames are kept out of the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Exclusion {
    /// Exactly the last W frames.
    Fixed,
    /// The last W frames and every older frame still connected to the present (see
    /// [`LoopSettings::connect`]), up to [`LoopSettings::max_window`] frames.
    Adaptive,
    /// The camera's measured recent past: `recent_span` times the number of frames over
    /// which a frame, on average over the last 200, stays closer to its predecessors than halfway to the background (at least
    /// W, at most `max_window`); no hypothesis may lie inside it (`loops`' default: see
    /// docs/decisions/23-loop-recent-past.md).
    Measured,
}

/// Settings of the detector; [`LoopSettings::validate`] checks them. They are serialised into
/// every map and summary, and read back with [`LoopSettings::from_json`] (a field left out
/// takes its default, so an older map's settings still read).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LoopSettings {
    /// Method producing hypotheses.
    pub method: Method,
    /// Lasso weight: relative to `λ₀ = ‖Dᵀb‖∞` or absolute, as `lambda_rule` says.
    pub lambda: f64,
    /// How `lambda` is read.
    pub lambda_rule: LambdaRule,
    /// Acceptance threshold τ ∈ [0, 1] on the chosen score (scaled as `decision` says); with
    /// the run's null on (`tau_floor` below τ), the highest τ a frame is compared with.
    pub tau: f64,
    /// The lowest τ the run's null may lower τ to, in [0, 1]: each frame is compared with
    /// `clamp(median τ limit of the earlier frames that passed every test not reading τ +
    /// null_offset, tau_floor, τ)` once 50 limits
    /// have arrived; at or above τ, τ is fixed.
    pub tau_floor: f64,
    /// How far above the median τ limit of the run so far (revisits and look-alikes alike) a
    /// frame's τ sits, when the run's null is on.
    pub null_offset: f64,
    /// How τ decides.
    pub decision: Decision,
    /// Temporal window W: frame j is a candidate for frame i only when `i − j > W` (a lower
    /// bound when `exclusion` is adaptive).
    pub window: usize,
    /// Fixed or adaptive exclusion of the recent past.
    pub exclusion: Exclusion,
    /// Adaptive exclusion: an old frame p stays out while its normalised similarity to the
    /// present, `(cos(b, p) − μ)/(cos(b, b₋₁) − μ)` with μ the mean cosine of b over the map
    /// and b₋₁ the previous frame, is at least this.
    pub connect: f64,
    /// Adaptive and measured exclusion: at most this many recent frames are kept out.
    pub max_window: usize,
    /// Measured exclusion: the recent past lasts this many of the camera's half-drops.
    pub recent_span: f64,
    /// Confidence measure.
    pub score: Score,
    /// Frames K summed by the sequence score (K = 1: single image).
    pub sequence: usize,
    /// A second, longer sequence length L: each column's score is the better of its K-frame
    /// and L-frame scores (each a mean per frame), and the hypothesis is accepted when the test
    /// passes over either length; off when L ≤ K or K = 1 (single image stays single).
    pub long_sequence: usize,
    /// Largest slope (frames of the map per frame played) searched by the sequence score;
    /// slopes run geometrically from `1/max_slope` to `max_slope` (1 alone when 1).
    pub max_slope: f64,
    /// Sequence score: also search diagonals run backwards (a route driven in reverse).
    pub backward: bool,
    /// Sequence score: the best of the ±1 columns around the line, or their mean.
    pub slack: Slack,
    /// Number of ranked candidates kept per frame (for Recall@N).
    pub keep_candidates: usize,
    /// |x̂_j| above which a coefficient is recorded for the sparsity-pattern plot.
    pub pattern_threshold: f64,
    /// [`Decision::Margin`]: columns within this distance of the hypothesis are its own place.
    pub margin_radius: usize,
    /// Which columns may be the hypothesis.
    pub hypotheses: Hypotheses,
    /// [`Decision::Concentrated`]: the share in [0, 1] of its line's evidence the hypothesis's
    /// place must hold.
    pub place_share: f64,
    /// Temporal consistency: a hypothesis is accepted only when the K frames before this one
    /// point to the same place, one step back along the route (within
    /// [`CONSISTENCY_SLACK`] columns, either direction); a look-alike that one line happens to
    /// cross is refused. Sequence score only.
    pub consistent: bool,
    /// Whitening against the map's running mean: the mean of the map's columns is subtracted
    /// from every column and from the query, each renormalised, before the solve and the
    /// cosines (the exclusion still reads the raw cosines); a map of one column gives no
    /// candidate. Each frame builds its centred map, so the batch calls then go frame by frame.
    #[serde(alias = "whiten")]
    pub center: bool,
    /// Temporal consistency over the camera's own time scale: a hypothesis that each of the
    /// last `chain_span` half-drops of frames has pointed to (one direction along the map,
    /// steps of at most [`super::CHAIN_STEP`] columns, every frame passing the other tests, the
    /// hypothesis moving along the map over them) is accepted at τ − `chain_bonus`, its `tau_limit` the chain's smallest limit plus the bonus; 0 turns
    /// it off. Not under [`Decision::Margin`].
    pub chain_bonus: f64,
    /// The chain's length in half-drops of the recent past (`recent_past / recent_span`
    /// frames; under fixed exclusion W / `recent_span`), rounded up, plus the frame itself.
    pub chain_span: f64,
    /// The camera's step, measured: f in [0, 1), 0 off (every length in frames). When on, the
    /// step σ is the lag (interpolated between whole lags) at which the similarity profile
    /// averaged over the recent past's last 200 frames falls below f of its lag-0 value 1 − μ
    /// (a frame's similarity to itself above the background), and each frame is decided with
    /// `s = clamp(σ, 1, STEP_CAP)`: K and L read as `round(K·s)`, `round(L·s)` frames and the
    /// window W (the recent past's floor) as `⌈W·s⌉`, so a camera recording r times as many
    /// frames per metre is judged over the same stretch of its route.
    pub camera_step: f64,
    /// Each frame admitted into the map as a block of its atoms ([`AtomSpec`]: `one`, the whole
    /// frame, or shifted and scaled crops of it): the query stays the whole frame, the solve
    /// runs over the atoms, and a frame's evidence is its block's sum (the baseline's cosine
    /// its block's best), as `match --atoms` reads places. Not with `center`.
    pub atoms: AtomSpec,
    /// The explained family's line share read above chance: with m frames to choose among
    /// (outside the recent past), a line reading `chance_width` columns per frame takes
    /// c = w/m of a code spread evenly by chance, and the τ limit r becomes (r − c)/(1 − c);
    /// 0 turns it off.
    pub chance_width: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            method: Method::L1,
            lambda: 0.02,
            lambda_rule: LambdaRule::Relative,
            tau: 0.6,
            tau_floor: TAU_FLOOR,
            null_offset: NULL_OFFSET,
            decision: Decision::Explained,
            window: 10,
            exclusion: Exclusion::Measured,
            connect: 0.5,
            max_window: 300,
            recent_span: RECENT_SPAN,
            score: Score::Sequence,
            sequence: 5,
            long_sequence: 10,
            max_slope: 1.0,
            backward: true,
            slack: Slack::PlaceRank,
            keep_candidates: 10,
            pattern_threshold: 0.1,
            margin_radius: MATCH_MARGIN_RADIUS,
            hypotheses: Hypotheses::Supported,
            place_share: PLACE_SHARE,
            consistent: true,
            center: false,
            chain_bonus: CHAIN_BONUS,
            chain_span: CHAIN_SPAN,
            camera_step: 0.0,
            atoms: AtomSpec::One,
            chance_width: CHANCE_WIDTH,
        }
    }
}

impl LoopSettings {
    /// The defaults of `match` (a query traversal located against a reference traversal) for
    /// one method, as its place matcher reads them: [`MATCH_SEQUENCE`], [`MATCH_MAX_SLOPE`],
    /// [`MATCH_DECISION`], [`MATCH_SLACK`], [`MATCH_HYPOTHESES`], [`MATCH_CONSISTENT`], τ by
    /// method and fixed, forwards only, no longer length, and no recent past (a reference map
    /// has none).
    pub fn match_defaults(method: Method) -> Self {
        LoopSettings {
            method,
            tau: match method {
                Method::L1 => MATCH_TAU,
                Method::Nn => MATCH_TAU_NN,
            },
            decision: MATCH_DECISION,
            sequence: MATCH_SEQUENCE,
            max_slope: MATCH_MAX_SLOPE,
            long_sequence: 0,
            slack: MATCH_SLACK,
            hypotheses: MATCH_HYPOTHESES,
            consistent: MATCH_CONSISTENT,
            chain_bonus: 0.0,
            backward: false,
            window: 0,
            exclusion: Exclusion::Fixed,
            ..LoopSettings::default()
        }
    }

    /// The defaults of `match`'s whole-frame detector, whose line trails the query (the online
    /// loop detector, for the options only it reads): [`Self::match_defaults`] with
    /// [`MATCH_SEQUENCE_TRAILING`] and the unit slope of `loops`.
    pub fn match_trailing_defaults(method: Method) -> Self {
        LoopSettings {
            sequence: MATCH_SEQUENCE_TRAILING,
            max_slope: LoopSettings::default().max_slope,
            ..Self::match_defaults(method)
        }
    }

    /// The name of every setting, as in the settings' JSON, in declaration order.
    pub fn names() -> Vec<String> {
        match serde_json::to_value(LoopSettings::default()) {
            Ok(Value::Object(fields)) => fields.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }

    /// These settings with `changes` (setting name → value, as in the settings' JSON; an
    /// enum's value by its name, `-` read as `_`) set over them, then checked: the one path by
    /// which the command line, `stream`, Python's keywords and a map's stored settings change
    /// a setting. A name that is no setting, or a value of the wrong type, is an error naming
    /// it.
    pub fn with_changes(&self, changes: &Map<String, Value>) -> Result<Self, LoopError> {
        let Ok(Value::Object(mut fields)) = serde_json::to_value(self) else {
            return Err(LoopError::InvalidSettingsJson(
                "settings are not an object".into(),
            ));
        };
        for (given, value) in changes {
            let name = SETTING_ALIASES
                .iter()
                .find(|(old, _)| old == given)
                .map_or(given.as_str(), |(_, new)| new);
            if !fields.contains_key(name) {
                return Err(LoopError::UnknownSetting {
                    name: given.clone(),
                    known: LoopSettings::names().join(", "),
                });
            }
            let value = match value {
                Value::String(text) => Value::String(text.replace('-', "_")),
                other => other.clone(),
            };
            fields.insert(name.to_string(), value);
            serde_json::from_value::<LoopSettings>(Value::Object(fields.clone())).map_err(|e| {
                LoopError::BadSettingValue {
                    name: given.clone(),
                    reason: e.to_string(),
                }
            })?;
        }
        let settings: LoopSettings = serde_json::from_value(Value::Object(fields))
            .map_err(|e| LoopError::InvalidSettingsJson(e.to_string()))?;
        settings.validate()?;
        Ok(settings)
    }

    /// The sequence lengths the score searches, shortest first: K, and L when it is on.
    pub fn lengths(&self) -> Vec<usize> {
        if self.sequence > 1 && self.long_sequence > self.sequence {
            vec![self.sequence, self.long_sequence]
        } else {
            vec![self.sequence]
        }
    }

    /// The sequence lengths read in camera steps of `scale` frames ([`LoopSettings::camera_step`]):
    /// [`LoopSettings::lengths`] with K and L each `round(length · scale)` (at least 1).
    pub fn lengths_in_steps(&self, scale: f64) -> Vec<usize> {
        self.lengths()
            .into_iter()
            .map(|l| ((l as f64 * scale).round() as usize).max(1))
            .collect()
    }

    /// Settings from their JSON (a map's or a summary's), checked; fields left out take their
    /// defaults and unknown fields are ignored, but for `chance_width` and `tau_floor`:
    /// settings written before they existed decided with the share read as is and a fixed τ,
    /// so their absence reads as 0 and 1.
    pub fn from_json(text: &str) -> Result<Self, LoopError> {
        let mut value: Value = serde_json::from_str(text)
            .map_err(|e| LoopError::InvalidSettingsJson(e.to_string()))?;
        if let Value::Object(fields) = &mut value {
            fields.entry("chance_width").or_insert(Value::from(0.0));
            fields.entry("tau_floor").or_insert(Value::from(1.0));
        }
        let settings: LoopSettings = serde_json::from_value(value)
            .map_err(|e| LoopError::InvalidSettingsJson(e.to_string()))?;
        settings.validate()?;
        Ok(settings)
    }
}
