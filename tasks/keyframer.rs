//! The keyframe selector a run uses, behind one online interface: the content stride
//! `moving` with L = 6 (the default since decision 25's sixth round; [`super::content_stride`])
//! or the paper's ℓ1 selector ([`super::keyframes`]). [`SelectorSettings`] is the one
//! definition the CLI's `keyframes` and `stream`, Python's `keyframes` and the keyframe map
//! read; [`choose_selector`] is the one rule by which a run's settings pick the selector (named,
//! else ℓ1 when an ℓ1 setting is given, else the default); [`Keyframer`] plays frames through
//! it, saves what a map needs to continue it, and continues from that.

use super::content_stride::{ContentStride, StrideSettings, StrideState, MAX_LAG, MOVING_LAG};
use super::keyframes::{
    select_within_budget, KeyframeError, KeyframeRecord, KeyframeSelector, KeyframeSettings,
};
use serde::{Deserialize, Serialize};

/// Which selector decides which frames are keyframes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum SelectorKind {
    /// The content stride `moving`: a frame every L frames that moved, one per still run.
    #[default]
    ContentStride,
    /// The paper's ℓ1 selector: the rule's share of the lasso code over the keyframes above τ.
    L1,
}

impl SelectorKind {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            SelectorKind::ContentStride => "content stride",
            SelectorKind::L1 => "l1",
        }
    }
}

/// A selector and its settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "selector", rename_all = "snake_case")]
pub enum SelectorSettings {
    /// The content stride.
    ContentStride(StrideSettings),
    /// The ℓ1 selector.
    L1(KeyframeSettings),
}

impl Default for SelectorSettings {
    /// The content stride `moving`, L = 6, q = 0.05: chosen in decision 25's fifth round on
    /// rtabmap-corridor and the synthetic world under gist, hog:64x48 and thumb:8x6
    /// (docs/decisions/25-keyframes-scale-free.md), the default since its sixth round.
    fn default() -> Self {
        SelectorSettings::ContentStride(StrideSettings::moving(MOVING_LAG))
    }
}

impl SelectorSettings {
    /// Which selector these are.
    pub fn kind(&self) -> SelectorKind {
        match self {
            SelectorSettings::ContentStride(_) => SelectorKind::ContentStride,
            SelectorSettings::L1(_) => SelectorKind::L1,
        }
    }

    /// Checks them.
    pub fn validate(&self) -> Result<(), KeyframeError> {
        match self {
            SelectorSettings::ContentStride(s) => s.validate(),
            SelectorSettings::L1(s) => s.validate(),
        }
    }
}

/// The selector of a run: `named` when given, else the content stride when its lag is given
/// (`lag`: the name of that setting), else ℓ1 when one of its settings is (`l1`: the name of
/// the first given), else the default. A setting of the selector not used is
/// [`KeyframeError::SelectorConflict`]; `hint` says how to select ℓ1 (`--selector l1`).
pub fn choose_selector(
    named: Option<SelectorKind>,
    lag: Option<&str>,
    l1: Option<&str>,
    hint: &str,
) -> Result<SelectorKind, KeyframeError> {
    let conflict = |setting: &str, owner: SelectorKind, hint: String| {
        Err(KeyframeError::SelectorConflict {
            setting: setting.to_string(),
            owner: owner.name(),
            hint,
        })
    };
    match (named, lag, l1) {
        (None, Some(lag), Some(setting)) => conflict(
            setting,
            SelectorKind::L1,
            format!("{lag} selects the content stride"),
        ),
        (Some(SelectorKind::L1), Some(lag), _) => conflict(
            lag,
            SelectorKind::ContentStride,
            "the l1 selector has no lag".into(),
        ),
        (Some(SelectorKind::ContentStride), _, Some(setting)) => {
            conflict(setting, SelectorKind::L1, format!("select it with {hint}"))
        }
        (Some(kind), _, _) => Ok(kind),
        (None, Some(_), None) => Ok(SelectorKind::ContentStride),
        (None, None, Some(_)) => Ok(SelectorKind::L1),
        (None, None, None) => Ok(SelectorKind::default()),
    }
}

/// What a keyframe map records of the content stride (the ℓ1 selector's maps record its
/// settings, tagged `"selector": "l1"`, or, before the sixth round, untagged).
#[derive(Debug, Serialize, Deserialize)]
struct StoredStride {
    selector: SelectorKind,
    content_stride: StrideSettings,
    state: StrideState,
}

/// The online selector of [`SelectorSettings`] and the unit descriptors of its keyframes.
#[derive(Debug, Clone)]
pub enum Keyframer {
    /// The content stride; its keyframes' unit descriptors (earlier runs' first), column-major.
    ContentStride(ContentStride, Vec<f64>),
    /// The ℓ1 selector (it holds its keyframes; boxed: its solver workspaces are large).
    L1(Box<KeyframeSelector>),
}

impl Keyframer {
    /// A selector for descriptors of length `dimension`.
    pub fn new(settings: &SelectorSettings, dimension: usize) -> Result<Self, KeyframeError> {
        Ok(match settings {
            SelectorSettings::ContentStride(s) => {
                Keyframer::ContentStride(ContentStride::new(*s, dimension)?, Vec::new())
            }
            SelectorSettings::L1(s) => {
                Keyframer::L1(Box::new(KeyframeSelector::new(s.clone(), dimension)?))
            }
        })
    }

    /// A selector that continues a keyframe map: its keyframes (unit columns, column-major)
    /// and its [`Keyframer::map_json`]. The content stride continues its stored state (a run
    /// split by maps keeps the frames of one run); a map made by the other selector is
    /// [`KeyframeError::MapSelector`]. Frame indices of the new run start at 0.
    pub fn continued(
        settings: &SelectorSettings,
        dimension: usize,
        keyframes: &[f64],
        map_json: &str,
    ) -> Result<Self, KeyframeError> {
        let tagged = serde_json::from_str::<serde_json::Value>(map_json)
            .ok()
            .and_then(|v| v.get("selector").cloned());
        let stored = match tagged.and_then(|v| serde_json::from_value(v).ok()) {
            Some(SelectorKind::ContentStride) => Some(
                serde_json::from_str::<StoredStride>(map_json)
                    .map_err(|e| KeyframeError::InvalidState(e.to_string()))?,
            ),
            _ => None,
        };
        let made_by = match &stored {
            Some(_) => SelectorKind::ContentStride,
            None => SelectorKind::L1,
        };
        match (settings, stored) {
            (SelectorSettings::ContentStride(s), Some(stored)) => Ok(Keyframer::ContentStride(
                ContentStride::restore(*s, dimension, stored.state)?,
                keyframes.to_vec(),
            )),
            (SelectorSettings::L1(s), None) => {
                let selector = KeyframeSelector::with_keyframes(s.clone(), dimension, keyframes)?;
                Ok(Keyframer::L1(Box::new(selector)))
            }
            _ => Err(KeyframeError::MapSelector {
                map: made_by.name(),
                run: settings.kind().name(),
            }),
        }
    }

    /// Processes the next frame's descriptor. For the content stride the record's share is
    /// `1 − cos` with the previous frame (1 for the first), with no steps and no best keyframe.
    pub fn process(&mut self, descriptor: &[f64]) -> Result<KeyframeRecord, KeyframeError> {
        match self {
            Keyframer::L1(selector) => selector.process(descriptor),
            Keyframer::ContentStride(stride, columns) => {
                let started = std::time::Instant::now();
                let keyframes_before = columns.len() / descriptor.len().max(1);
                let verdict = stride.process(descriptor)?;
                if verdict.kept {
                    let unit = super::keyframes::unit(descriptor, descriptor.len(), verdict.frame)?;
                    columns.extend(unit);
                }
                let share = 1.0 - verdict.similarity.unwrap_or(0.0);
                Ok(KeyframeRecord {
                    frame: verdict.frame,
                    innovation_share: share,
                    share,
                    kept: verdict.kept,
                    keyframes_before,
                    best_keyframe: None,
                    steps: 0,
                    seconds: started.elapsed().as_secs_f64(),
                })
            }
        }
    }

    /// Frame indices of this run kept so far.
    pub fn keyframes(&self) -> &[usize] {
        match self {
            Keyframer::ContentStride(stride, _) => stride.keyframes(),
            Keyframer::L1(selector) => selector.keyframes(),
        }
    }

    /// Every keyframe's unit descriptor (earlier runs' included), column-major.
    pub fn keyframe_columns(&self) -> &[f64] {
        match self {
            Keyframer::ContentStride(_, columns) => columns,
            Keyframer::L1(selector) => selector.keyframe_columns(),
        }
    }

    /// Its settings.
    pub fn settings(&self) -> SelectorSettings {
        match self {
            Keyframer::ContentStride(stride, _) => {
                SelectorSettings::ContentStride(stride.settings())
            }
            Keyframer::L1(selector) => SelectorSettings::L1(selector.settings().clone()),
        }
    }

    /// What a keyframe map stores beside the keyframes to continue this run, as JSON: the
    /// settings and, for the content stride, its state.
    pub fn map_json(&self) -> Result<String, serde_json::Error> {
        match self {
            Keyframer::ContentStride(stride, _) => serde_json::to_string(&StoredStride {
                selector: SelectorKind::ContentStride,
                content_stride: stride.settings(),
                state: stride.state().clone(),
            }),
            Keyframer::L1(_) => serde_json::to_string(&self.settings()),
        }
    }
}

/// Runs the selector over every descriptor in order.
pub fn select_keyframes(
    settings: &SelectorSettings,
    descriptors: &[Vec<f64>],
) -> Result<Vec<KeyframeRecord>, KeyframeError> {
    let dimension = descriptors.first().map_or(0, Vec::len);
    let mut keyframer = Keyframer::new(settings, dimension)?;
    descriptors.iter().map(|d| keyframer.process(d)).collect()
}

/// What [`select_keyframes_within_budget`] kept, and with which settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetChoice {
    /// One record per descriptor.
    pub records: Vec<KeyframeRecord>,
    /// The settings used: the given ones when they keep within the budget; else the ℓ1
    /// selector's with τ raised ([`select_within_budget`]), the content stride's with the
    /// smallest longer lag that fits.
    pub settings: SelectorSettings,
}

/// [`select_keyframes`] keeping at most `⌊budget·frames⌋` frames (at least one). The ℓ1
/// selector raises τ, so the frames with the highest shares stay; the content stride
/// lengthens its lag from the given one to [`MAX_LAG`] and takes the first that fits, so the
/// kept frames stay evenly spread over the frames that moved. A budget even
/// [`MAX_LAG`] exceeds is [`KeyframeError::BudgetOutOfReach`].
pub fn select_keyframes_within_budget(
    settings: &SelectorSettings,
    descriptors: &[Vec<f64>],
    budget: f64,
) -> Result<BudgetChoice, KeyframeError> {
    if !(budget.is_finite() && budget > 0.0 && budget <= 1.0) {
        return Err(KeyframeError::InvalidBudget(budget));
    }
    let stride = match settings {
        SelectorSettings::L1(s) => {
            let chosen = select_within_budget(s, descriptors, budget)?;
            let settings = SelectorSettings::L1(KeyframeSettings {
                tau: chosen.tau,
                ..s.clone()
            });
            return Ok(BudgetChoice {
                records: chosen.records,
                settings,
            });
        }
        SelectorSettings::ContentStride(s) => *s,
    };
    stride.validate()?;
    let allowed = ((budget * descriptors.len() as f64).floor() as usize).max(1);
    let mut fewest = usize::MAX;
    for lag in stride.lag..=MAX_LAG {
        let settings = SelectorSettings::ContentStride(StrideSettings { lag, ..stride });
        let records = select_keyframes(&settings, descriptors)?;
        let kept = records.iter().filter(|r| r.kept).count();
        if kept <= allowed {
            return Ok(BudgetChoice { records, settings });
        }
        fewest = fewest.min(kept);
    }
    Err(KeyframeError::BudgetOutOfReach {
        budget,
        kept: fewest as f64 / descriptors.len().max(1) as f64,
    })
}
