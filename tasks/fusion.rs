//! Fusing two evidences of the same places per query (decision `24-match-fusion`): the
//! whole-frame code `w` (one atom per place, [`super::places`]) and the region window match `r`
//! ([`super::regions`]). Each query's evidence over the places is normalised ([`FuseNorm`]: a
//! z-score, or scaled to its best), and [`FuseForm`] says what is kept: the sum `n(w) + n(r)`;
//! one of the two, chosen once per query set (*select*); or the chosen one with the other as
//! a prior, `n(chosen) + γ·n(other)`. The choice ([`choose`]) reads each evidence's
//! nearest-neighbour top-1 place on a sample of consecutive query pairs ([`sample_pairs`]),
//! no ground truth: by how much more often than chance a pair steps forward along the
//! reference (*route*, as [`super::route`] tests a route), or by the mean margin of the best
//! place over the best rival farther than the margin radius (*margin*); ties go to the whole
//! frame.

use super::loop_closure::LoopRecord;
use super::places::{Evidence, PlaceError, PlaceMatcher, QueryEvidence};
use super::regions::argmax;
use super::route::{self, RouteError};
use serde::Serialize;

/// What the fused evidence keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum FuseForm {
    /// No fusion: the whole-frame code alone (today's `match`).
    None,
    /// `n(w) + n(r)`.
    Sum,
    /// The evidence chosen for the query set, alone.
    Select,
    /// `n(chosen) + γ·n(other)`.
    Prior,
}

/// How a query's evidence over the places is normalised before fusing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum FuseNorm {
    /// `(v − mean) / std` over the places (0 when the std is 0).
    Z,
    /// `v / max v` (0 when the max is not positive).
    Top,
}

/// The statistic that chooses between the two evidences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum FuseTest {
    /// The excess forward-step rate of the top-1 places over the sampled pairs.
    Route,
    /// The mean margin `1 − (s₂ − μ)/(s₁ − μ)` over the sampled queries.
    Margin,
}

/// Which of the two evidences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Evidences {
    /// The whole-frame code.
    Whole,
    /// The region window match.
    Regions,
}

/// Settings of a fusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FuseSettings {
    /// What is kept.
    pub form: FuseForm,
    /// The normalisation (sum and prior).
    pub norm: FuseNorm,
    /// The choice's statistic (select and prior).
    pub test: FuseTest,
    /// γ, the prior's weight (prior).
    pub weight: f64,
}

/// Sampled consecutive query pairs the choice reads (at most this many).
pub const FUSE_PAIRS: usize = 100;

/// Why a fusion could not run.
#[derive(Debug, thiserror::Error)]
pub enum FuseError {
    /// A setting out of its range.
    #[error("fusion: {0}")]
    Invalid(String),
    /// The route statistic's top-1 places do not fit the map.
    #[error(transparent)]
    Route(#[from] RouteError),
    /// A matcher refused the queries.
    #[error(transparent)]
    Place(#[from] PlaceError),
}

impl FuseSettings {
    /// Checks γ (finite, ≥ 0) where the form reads it (prior).
    pub fn validate(&self) -> Result<(), FuseError> {
        if self.form == FuseForm::Prior && !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(FuseError::Invalid(format!(
                "weight {}: finite and at least 0",
                self.weight
            )));
        }
        Ok(())
    }

    /// Whether both evidences are needed for every query (sum and prior).
    pub fn needs_both(&self) -> bool {
        matches!(self.form, FuseForm::Sum | FuseForm::Prior)
    }
}

/// The choice and the statistic of each evidence it rests on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Choice {
    /// The evidence trusted.
    pub chosen: Evidences,
    /// The whole frame's statistic.
    pub whole: f64,
    /// The regions' statistic.
    pub regions: f64,
    /// Pairs sampled.
    pub pairs: usize,
}

/// What a fused run records: its settings, the region match it read and the choice.
#[derive(Debug, Clone, Serialize)]
pub struct FusionReport {
    /// The fusion's settings.
    pub settings: FuseSettings,
    /// The region match's descriptor spec.
    pub region_descriptor: String,
    /// The region evidence's block evidence.
    pub region_evidence: Evidence,
    /// The choice (select and prior).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub choice: Option<Choice>,
    /// Seconds the choice took (its sampled queries located by both nn evidences).
    pub choice_seconds: f64,
}

/// The first query of each sampled pair (q, q + 1): at most `max_pairs` first queries evenly
/// spaced over `0..queries − 1` (none for fewer than 2 queries).
pub fn sample_pairs(queries: usize, max_pairs: usize) -> Vec<usize> {
    let starts = queries.saturating_sub(1);
    let n = starts.min(max_pairs);
    (0..n).map(|j| j * starts / n).collect()
}

/// The distinct queries of the pairs starting at `starts`, ascending.
pub fn sampled_queries(starts: &[usize]) -> Vec<usize> {
    let mut queries: Vec<usize> = starts.iter().flat_map(|&q| [q, q + 1]).collect();
    queries.sort_unstable();
    queries.dedup();
    queries
}

/// The region window the fused pipeline reads when none is given (decision
/// 24-region-window-match).
pub const FUSE_WINDOW: &str = "7x1";

/// The region side's descriptor when none is given: the spec [`FUSE_WINDOW`] was chosen on.
pub const FUSE_REGION_DESCRIPTOR: &str = "hog:160x88";

/// [`choose`] read off two nearest-neighbour matchers of the same places, the whole frame's
/// and the regions', over at most [`FUSE_PAIRS`] sampled pairs of the queries (each matcher's
/// own description of them); the route test's reach and the margin radius are `whole`'s.
pub fn choose_between(
    test: FuseTest,
    (whole, regions): (&PlaceMatcher, &PlaceMatcher),
    (whole_queries, region_queries): (&[Vec<f64>], &[Vec<f64>]),
) -> Result<Choice, FuseError> {
    if whole_queries.len() != region_queries.len() {
        return Err(FuseError::Invalid(format!(
            "{} whole-frame and {} region descriptions of the queries",
            whole_queries.len(),
            region_queries.len()
        )));
    }
    let starts = sample_pairs(whole_queries.len(), FUSE_PAIRS);
    let queries = sampled_queries(&starts);
    let w = whole.query_evidence(whole_queries, &queries, &|| {})?;
    let r = regions.query_evidence(region_queries, &queries, &|| {})?;
    let settings = whole.settings();
    let reach = route::step_reach(settings.max_slope);
    choose(
        test,
        (&starts, &queries),
        &w,
        &r,
        (reach, settings.margin_radius),
    )
}

/// The records of a select run: every query located by the chosen evidence's matcher and
/// scored by `whole` (the two share K, slopes, margin and τ).
pub fn selected_records(
    chosen: Evidences,
    (whole, regions): (&PlaceMatcher, &PlaceMatcher),
    (whole_queries, region_queries): (&[Vec<f64>], &[Vec<f64>]),
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<LoopRecord>, FuseError> {
    let (matcher, queries) = match chosen {
        Evidences::Whole => (whole, whole_queries),
        Evidences::Regions => (regions, region_queries),
    };
    let all: Vec<usize> = (0..queries.len()).collect();
    let evidence = matcher.query_evidence(queries, &all, progress)?;
    Ok(whole.records(&evidence))
}

/// Chooses the evidence to trust. `whole` and `regions` are the nearest-neighbour evidence of
/// the queries `queries` (as [`sampled_queries`] of `starts`, in that order), over `places`
/// places; `reach` is the route test's forward step, `radius` the margin radius.
pub fn choose(
    test: FuseTest,
    (starts, queries): (&[usize], &[usize]),
    whole: &[QueryEvidence],
    regions: &[QueryEvidence],
    (reach, radius): (usize, usize),
) -> Result<Choice, FuseError> {
    if whole.len() != queries.len() || regions.len() != queries.len() {
        return Err(FuseError::Invalid(format!(
            "{} and {} evidences for {} sampled queries",
            whole.len(),
            regions.len(),
            queries.len()
        )));
    }
    let statistic = |answers: &[QueryEvidence]| -> Result<f64, FuseError> {
        Ok(match test {
            FuseTest::Route => route_excess(starts, queries, answers, reach)?,
            FuseTest::Margin => mean_margin(answers, radius),
        })
    };
    let (w, r) = (statistic(whole)?, statistic(regions)?);
    Ok(Choice {
        chosen: if r > w {
            Evidences::Regions
        } else {
            Evidences::Whole
        },
        whole: w,
        regions: r,
        pairs: starts.len(),
    })
}

/// `S/n − p₀`: the share of the pairs whose top-1 places step 1..=reach forward, less the
/// chance of such a step between two of the sampled queries (read from their top-1 places,
/// [`route::route_test`]'s null); 0 without pairs.
fn route_excess(
    starts: &[usize],
    queries: &[usize],
    answers: &[QueryEvidence],
    reach: usize,
) -> Result<f64, FuseError> {
    if starts.is_empty() {
        return Ok(0.0);
    }
    let places = answers.first().map_or(0, |a| a.evidence.len());
    let top1: Vec<usize> = answers.iter().map(|a| argmax(&a.evidence)).collect();
    let at = |q: usize| queries.binary_search(&q).ok().map(|k| top1[k]);
    let mut forward = 0usize;
    for &q in starts {
        let (Some(a), Some(b)) = (at(q), at(q + 1)) else {
            return Err(FuseError::Invalid(format!(
                "query {q}'s pair is not sampled"
            )));
        };
        if b > a && b - a <= reach {
            forward += 1;
        }
    }
    let chance = route::route_test(&top1, places, reach, route::ROUTE_ALPHA)?.chance;
    Ok(forward as f64 / starts.len() as f64 - chance)
}

/// The mean over the answers of `1 − (s₂ − μ)/(s₁ − μ)` clamped to [0, 1] (0 when s₁ ≤ μ): s₁
/// the best evidence, s₂ the best farther than `radius` places from it, μ the mean.
fn mean_margin(answers: &[QueryEvidence], radius: usize) -> f64 {
    let margin = |v: &[f64]| -> f64 {
        let best = argmax(v);
        let s1 = v[best];
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let s2 = (0..v.len())
            .filter(|p| p.abs_diff(best) > radius)
            .map(|p| v[p])
            .fold(f64::NEG_INFINITY, f64::max);
        if s1 > mean && s2.is_finite() {
            (1.0 - (s2 - mean) / (s1 - mean)).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let answers: Vec<&QueryEvidence> = answers.iter().filter(|a| !a.evidence.is_empty()).collect();
    if answers.is_empty() {
        return 0.0;
    }
    answers.iter().map(|a| margin(&a.evidence)).sum::<f64>() / answers.len() as f64
}

/// `v` normalised over the places.
pub fn normalise(v: &[f64], norm: FuseNorm) -> Vec<f64> {
    match norm {
        FuseNorm::Z => {
            let n = v.len().max(1) as f64;
            let mean = v.iter().sum::<f64>() / n;
            let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
            if std > 0.0 && std.is_finite() {
                v.iter().map(|x| (x - mean) / std).collect()
            } else {
                vec![0.0; v.len()]
            }
        }
        FuseNorm::Top => {
            let top = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if top > 0.0 && top.is_finite() {
                v.iter().map(|x| x / top).collect()
            } else {
                vec![0.0; v.len()]
            }
        }
    }
}

/// One query's fused evidence. `chosen` is the choice (the whole frame under sum); `other` the
/// other evidence (ignored by select). Select returns `chosen` unchanged; sum and prior
/// `n(chosen) + γ·n(other)` (γ = 1 under sum), ranked on ties by the chosen one's cosines.
pub fn fuse(
    settings: &FuseSettings,
    chosen: &QueryEvidence,
    other: Option<&QueryEvidence>,
) -> Result<QueryEvidence, FuseError> {
    let gamma = match settings.form {
        FuseForm::None | FuseForm::Select => return Ok(chosen.clone()),
        FuseForm::Sum => 1.0,
        FuseForm::Prior => settings.weight,
    };
    let other = other.ok_or_else(|| FuseError::Invalid("sum and prior need both".into()))?;
    if other.evidence.len() != chosen.evidence.len() {
        return Err(FuseError::Invalid(format!(
            "{} and {} places",
            chosen.evidence.len(),
            other.evidence.len()
        )));
    }
    let (a, b) = (
        normalise(&chosen.evidence, settings.norm),
        normalise(&other.evidence, settings.norm),
    );
    Ok(QueryEvidence {
        evidence: a.iter().zip(&b).map(|(x, y)| x + gamma * y).collect(),
        cosine: chosen.cosine.clone(),
        innovation_share: chosen.innovation_share,
        steps: chosen.steps + other.steps,
        status: chosen.status,
        seconds: chosen.seconds + other.seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Status;

    fn answer(evidence: Vec<f64>) -> QueryEvidence {
        QueryEvidence {
            cosine: evidence.clone(),
            evidence,
            innovation_share: 0.5,
            steps: 1,
            status: Status::Solved,
            seconds: 0.0,
        }
    }

    /// A one-hot evidence over `places` at `p`.
    fn at(p: usize, places: usize) -> QueryEvidence {
        let mut v = vec![0.1; places];
        v[p] = 1.0;
        answer(v)
    }

    #[test]
    fn pairs_are_spread_and_their_queries_distinct() {
        assert_eq!(sample_pairs(0, 100), Vec::<usize>::new());
        assert_eq!(sample_pairs(1, 100), Vec::<usize>::new());
        assert_eq!(sample_pairs(5, 100), vec![0, 1, 2, 3]);
        let starts = sample_pairs(1001, 100);
        assert_eq!((starts.len(), starts[0], starts[99]), (100, 0, 990));
        assert_eq!(sampled_queries(&[0, 1, 5]), vec![0, 1, 2, 5, 6]);
    }

    #[test]
    fn the_evidence_whose_answers_walk_forward_is_chosen() {
        let places = 50;
        let starts = sample_pairs(40, 100);
        let queries = sampled_queries(&starts);
        // The whole frame walks along the route; the regions answer at random-looking places.
        let walking: Vec<QueryEvidence> = queries.iter().map(|&q| at(q, places)).collect();
        let scattered: Vec<QueryEvidence> = (queries.iter())
            .map(|&q| at((q * 17 + 3) % places, places))
            .collect();
        for test in [FuseTest::Route, FuseTest::Margin] {
            let choice = choose(test, (&starts, &queries), &walking, &scattered, (2, 10)).unwrap();
            if test == FuseTest::Route {
                assert_eq!(choice.chosen, Evidences::Whole, "{choice:?}");
                assert!(choice.whole > 0.9 && choice.regions < 0.2, "{choice:?}");
                let swapped =
                    choose(test, (&starts, &queries), &scattered, &walking, (2, 10)).unwrap();
                assert_eq!(swapped.chosen, Evidences::Regions, "{swapped:?}");
            } else {
                // Equal margins (one-hot alike): a tie goes to the whole frame.
                assert_eq!(choice.chosen, Evidences::Whole, "{choice:?}");
                assert_eq!(choice.whole, choice.regions);
            }
        }
        let short = &walking[..3];
        assert!(choose(
            FuseTest::Route,
            (&starts, &queries),
            short,
            &walking,
            (2, 10)
        )
        .is_err());
    }

    #[test]
    fn the_sharper_evidence_has_the_larger_margin() {
        let sharp = vec![at(3, 40), at(20, 40)];
        let flat = vec![
            answer((0..40).map(|p| if p == 3 { 1.0 } else { 0.9 }).collect()),
            answer(vec![0.5; 40]),
        ];
        assert!(mean_margin(&sharp, 10) > 0.99);
        assert!(mean_margin(&flat, 10) < 0.51);
    }

    #[test]
    fn normalisations_and_forms() {
        let z = normalise(&[1.0, 2.0, 3.0], FuseNorm::Z);
        assert!((z[0] + z[2]).abs() < 1e-12 && z[1].abs() < 1e-12 && z[2] > 1.2);
        assert_eq!(normalise(&[2.0, 2.0], FuseNorm::Z), vec![0.0, 0.0]);
        assert_eq!(normalise(&[1.0, 4.0], FuseNorm::Top), vec![0.25, 1.0]);
        assert_eq!(normalise(&[0.0, -1.0], FuseNorm::Top), vec![0.0, 0.0]);
        let settings = |form| FuseSettings {
            form,
            norm: FuseNorm::Top,
            test: FuseTest::Route,
            weight: 0.5,
        };
        let (w, r) = (answer(vec![1.0, 0.5, 0.0]), answer(vec![0.0, 2.0, 4.0]));
        let select = fuse(&settings(FuseForm::Select), &w, Some(&r)).unwrap();
        assert_eq!(select.evidence, w.evidence);
        let sum = fuse(&settings(FuseForm::Sum), &w, Some(&r)).unwrap();
        assert_eq!(sum.evidence, vec![1.0, 1.0, 1.0]);
        let prior = fuse(&settings(FuseForm::Prior), &w, Some(&r)).unwrap();
        assert_eq!(prior.evidence, vec![1.0, 0.75, 0.5]);
        assert_eq!(prior.steps, 2);
        assert!(fuse(&settings(FuseForm::Sum), &w, None).is_err());
        let short = answer(vec![1.0]);
        assert!(fuse(&settings(FuseForm::Prior), &w, Some(&short)).is_err());
        let bad = FuseSettings {
            weight: f64::NAN,
            ..settings(FuseForm::Prior)
        };
        assert!(bad.validate().is_err() && settings(FuseForm::Prior).validate().is_ok());
    }
}
