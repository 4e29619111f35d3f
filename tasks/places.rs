//! Place recognition against a fixed reference whose places are *blocks of atoms*: place p owns
//! the columns `A_p` (e.g. shifted crops of its frame, [`crate::features::AtomSpec`]), the query
//! b is solved once against `D = [A₁ … A_P I]` (λ relative to `λ₀ = ‖Dᵀb‖∞` by default) and
//! its evidence for place p is summed over the block as `categorize` sums over a class
//! ([`super::blocks`]): `v(p) = (1 − ‖e‖₁/‖α‖₁)·Σ_{j∈A_p} |x̂_j|` ([`Evidence::Abs`]) or the
//! sum of the positive `x̂_j` ([`Evidence::Positive`]); the nearest-neighbour baseline reads
//! the same atoms, `v(p) = max(0, max_{j∈A_p} bᵀa_j)`. With one atom per place this is the
//! loop detector's evidence. The sequence score over K queries is
//! `S(i, p) = (1/K) Σ_{k<K} max_{|d|≤1} v_{i−k}(p + ⌊½ − s·k⌋ + d)`, best over the slopes s
//! from 1/S to S (forward), as `match` scores columns; the hypothesis is `argmax_p S(i, p)`
//! (ties by cosine) and is accepted by the margin test `1 − (S₂ − μ)/(S − μ) ≥ τ` (S₂ the best
//! score farther than the margin radius, μ the mean score).

use super::blocks::{block_max, block_sums, blocks_of};
use super::loop_closure::scoring::{add_along_line, centred_slopes, dilate, slopes};
use super::loop_closure::{
    LambdaRule, LoopRecord, Scores, Slack, MATCH_SEQUENCE, MATCH_SEQUENCE_TRAILING,
};
use super::regions::{RegionEvidence, RegionReference, RegionSettings};
use super::route::{self, RouteError, RouteTest};
use super::Method;
use crate::engine::Status;
use crate::engine::{Dictionary, EngineError, Formulation, Homotopy, MapAccess, Normalization};
use rayon::prelude::*;
use serde::Serialize;
use std::ops::Range;

/// How a place's block turns the ℓ1 code into evidence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Evidence {
    /// `Σ_{j∈A_p} |x̂_j|`.
    Abs,
    /// `Σ_{j∈A_p} max(x̂_j, 0)`: atoms that explain the query with the wrong sign count nothing.
    Positive,
}

/// Settings of [`PlaceMatcher`]; [`PlaceSettings::validate`] checks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaceSettings {
    /// ℓ1 code or cosine nearest neighbour.
    pub method: Method,
    /// Lasso weight, relative to λ₀ or absolute as `lambda_rule` says.
    pub lambda: f64,
    /// How `lambda` is read.
    pub lambda_rule: LambdaRule,
    /// How a block's coefficients become evidence.
    pub evidence: Evidence,
    /// Queries K summed by the sequence score (1: single image).
    pub sequence: usize,
    /// Largest slope searched (places per query).
    pub max_slope: f64,
    /// Margin test threshold τ in [0, 1).
    pub tau: f64,
    /// Places within this distance of the hypothesis are its own place in the margin test.
    pub margin_radius: usize,
    /// Ranked candidates kept per query (for Recall@N).
    pub keep_candidates: usize,
    /// Where the sequence line lies against its query.
    pub line: Line,
}

/// Where the K queries of a sequence line lie against the query it answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Line {
    /// K/2 before the query, the query and the rest after it, over geometric slopes in steps
    /// of at most 1 + 4/K (docs/decisions/24-match-centred-line.md).
    Centred,
    /// The K ending at the query, over the slopes of `loops` (its whole-frame detector).
    Trailing,
}

impl PlaceSettings {
    /// The settings with which one atom per place answers exactly as `match`'s whole-frame
    /// detector (`match --fuse none`, descriptor files): a trailing line at the unit slope,
    /// [`MATCH_SEQUENCE_TRAILING`] on a route.
    pub fn whole_frame() -> Self {
        PlaceSettings {
            max_slope: super::loop_closure::LoopSettings::default().max_slope,
            line: Line::Trailing,
            ..PlaceSettings::default()
        }
    }

    /// The K `--sequence auto` takes on a route for this line.
    pub fn route_sequence(&self) -> usize {
        match self.line {
            Line::Centred => MATCH_SEQUENCE,
            Line::Trailing => MATCH_SEQUENCE_TRAILING,
        }
    }
}

impl Default for PlaceSettings {
    fn default() -> Self {
        let loops = super::loop_closure::LoopSettings::default();
        PlaceSettings {
            method: Method::L1,
            lambda: loops.lambda,
            lambda_rule: LambdaRule::Relative,
            evidence: Evidence::Abs,
            sequence: 1,
            max_slope: super::loop_closure::MATCH_MAX_SLOPE,
            tau: super::loop_closure::MATCH_TAU,
            margin_radius: super::loop_closure::MATCH_MARGIN_RADIUS,
            keep_candidates: 10,
            line: Line::Centred,
        }
    }
}

/// Why a place matcher could not be built or could not answer.
#[derive(Debug, thiserror::Error)]
pub enum PlaceError {
    /// A setting out of its range.
    #[error("invalid place setting {field} = {value}: {reason}")]
    InvalidSetting {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        reason: &'static str,
    },
    /// No places, or a place without atoms.
    #[error("place {place} has no atoms (of {places} places)")]
    EmptyPlace {
        /// The place.
        place: usize,
        /// Places given.
        places: usize,
    },
    /// A descriptor of the wrong length.
    #[error("{what} {index} has {found} values, the map holds {expected}")]
    DimensionMismatch {
        /// Atom or query.
        what: &'static str,
        /// Its index.
        index: usize,
        /// Map dimension.
        expected: usize,
        /// Its length.
        found: usize,
    },
    /// A query of zero norm.
    #[error("query {0} has zero norm")]
    ZeroNormQuery(usize),
    /// Region matching that does not fit the places (several atoms, a descriptor without
    /// the grid's regions).
    #[error("region matching: {0}")]
    Regions(String),
    /// The route test of `sequence = auto` could not run.
    #[error("route test: {0}")]
    Route(#[from] RouteError),
    /// A descriptor the engine refuses (NaN, infinite, zero).
    #[error("{what} {index}")]
    BadDescriptor {
        /// Atom or query.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The engine's reason.
        #[source]
        source: EngineError,
    },
}

impl PlaceSettings {
    /// Checks λ (relative in (0, 1), absolute > 0), K ≥ 1, S ≥ 1 and τ in [0, 1).
    pub fn validate(&self) -> Result<(), PlaceError> {
        let bad = |field, value, reason| {
            Err(PlaceError::InvalidSetting {
                field,
                value,
                reason,
            })
        };
        let lambda_ok = match self.lambda_rule {
            LambdaRule::Relative => self.lambda > 0.0 && self.lambda < 1.0,
            LambdaRule::Absolute => self.lambda > 0.0 && self.lambda.is_finite(),
        };
        if !lambda_ok {
            return bad("lambda", self.lambda, "relative in (0, 1), absolute > 0");
        }
        if self.sequence == 0 {
            return bad("sequence", 0.0, "at least 1 query");
        }
        if !(self.max_slope >= 1.0 && self.max_slope.is_finite()) {
            return bad("max_slope", self.max_slope, "at least 1");
        }
        if !(0.0..1.0).contains(&self.tau) {
            return bad("tau", self.tau, "in [0, 1)");
        }
        Ok(())
    }
}

/// One query's evidence for every place, before the sequence score.
#[derive(Debug, Clone)]
pub struct QueryEvidence {
    /// `v(p)` per place.
    pub evidence: Vec<f64>,
    /// Best cosine per place (ties of the ranking).
    pub cosine: Vec<f64>,
    /// The code's innovation share (1 for nn).
    pub innovation_share: f64,
    /// Homotopy steps (0 for nn).
    pub steps: usize,
    /// Solver status.
    pub status: Status,
    /// Seconds the query took.
    pub seconds: f64,
}

/// A fixed reference map of places, each a block of atoms.
#[derive(Debug, Clone)]
pub struct PlaceMatcher {
    settings: PlaceSettings,
    dictionary: Dictionary,
    blocks: Vec<Range<usize>>,
    regions: Option<RegionReference>,
}

impl PlaceMatcher {
    /// The map of `places` (place p: its atoms, each a descriptor of one length, normalised on
    /// entry).
    pub fn new(settings: PlaceSettings, places: &[Vec<Vec<f64>>]) -> Result<Self, PlaceError> {
        settings.validate()?;
        if let Some(place) = places
            .iter()
            .position(Vec::is_empty)
            .or(places.is_empty().then_some(0))
        {
            return Err(PlaceError::EmptyPlace {
                place,
                places: places.len(),
            });
        }
        let dimension = places[0][0].len();
        let atoms = places.iter().map(Vec::len).sum();
        let mut dictionary = Dictionary::with_capacity(dimension, atoms, Normalization::Normalize);
        for (index, atom) in places.iter().flatten().enumerate() {
            if atom.len() != dimension {
                return Err(PlaceError::DimensionMismatch {
                    what: "atom",
                    index,
                    expected: dimension,
                    found: atom.len(),
                });
            }
            dictionary
                .push(atom)
                .map_err(|source| PlaceError::BadDescriptor {
                    what: "atom",
                    index,
                    source,
                })?;
        }
        let blocks = blocks_of(places.iter().map(Vec::len));
        Ok(PlaceMatcher {
            settings,
            dictionary,
            blocks,
            regions: None,
        })
    }

    /// Every query's region weights (by query index) for `--region-weights entropy`.
    pub fn set_region_query_weights(&mut self, weights: Vec<Vec<f64>>) -> Result<(), PlaceError> {
        let regions = (self.regions.as_mut())
            .ok_or_else(|| PlaceError::Regions("region weights need a region map".into()))?;
        (regions.set_query_weights(weights)).map_err(|e| PlaceError::Regions(e.to_string()))
    }

    /// The map of `places` (one atom per place, a descriptor of `regions.grid`) read by region
    /// window matching ([`super::regions`]) instead of whole-descriptor cosines.
    pub fn with_regions(
        settings: PlaceSettings,
        places: &[Vec<Vec<f64>>],
        regions: RegionSettings,
    ) -> Result<Self, PlaceError> {
        if settings.lambda_rule == LambdaRule::Absolute {
            return Err(PlaceError::Regions(
                "λ is relative to each query's own λ₀ (its candidates differ per query)".into(),
            ));
        }
        let mut matcher = PlaceMatcher::new(settings, places)?;
        if let Some(place) = places.iter().position(|p| p.len() != 1) {
            return Err(PlaceError::Regions(format!(
                "place {place} has {} atoms; region matching reads one frame per place",
                places[place].len()
            )));
        }
        let frames: Vec<Vec<f64>> = places.iter().map(|p| p[0].clone()).collect();
        let reference = RegionReference::new(regions, &frames)
            .map_err(|e| PlaceError::Regions(e.to_string()))?;
        matcher.regions = Some(reference);
        Ok(matcher)
    }

    /// The settings.
    pub fn settings(&self) -> &PlaceSettings {
        &self.settings
    }

    /// Number of places.
    pub fn places(&self) -> usize {
        self.blocks.len()
    }

    /// Number of atoms (dictionary columns).
    pub fn atoms(&self) -> usize {
        self.dictionary.cols()
    }

    /// Bytes of atom storage per place (`f64` columns).
    pub fn bytes_per_place(&self) -> f64 {
        (self.atoms() * self.dictionary.rows() * 8) as f64 / self.places().max(1) as f64
    }

    /// Locates every query (in parallel, one solver per worker) and scores the sequence; one
    /// record per query, its frame the query index and its hypothesis a place index.
    /// `progress()` is called after each query's solve.
    pub fn locate_all(
        &self,
        queries: &[Vec<f64>],
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<LoopRecord>, PlaceError> {
        let all: Vec<usize> = (0..queries.len()).collect();
        let answers = self.query_evidence(queries, &all, progress)?;
        Ok(self.records(&answers))
    }

    /// The evidence of the queries `which` (indices into `queries`, in that order; in
    /// parallel), before the sequence score.
    pub fn query_evidence(
        &self,
        queries: &[Vec<f64>],
        which: &[usize],
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<QueryEvidence>, PlaceError> {
        if let Some(&index) = which.iter().find(|&&i| i >= queries.len()) {
            return Err(PlaceError::InvalidSetting {
                field: "query index",
                value: index as f64,
                reason: "below the number of queries",
            });
        }
        which
            .par_iter()
            .map_init(Homotopy::default, |solver, &index| {
                let answer = self.evidence(solver, index, &queries[index]);
                progress();
                answer
            })
            .collect()
    }

    /// The records of consecutive queries from their evidence ([`Self::query_evidence`] of
    /// every query, or evidence fused from several maps of the same places): the sequence
    /// score, hypothesis and margin test of each.
    pub fn records(&self, answers: &[QueryEvidence]) -> Vec<LoopRecord> {
        let (k, top) = (self.settings.sequence, self.settings.max_slope);
        let slopes = match self.settings.line {
            Line::Centred => centred_slopes(top, k),
            Line::Trailing => slopes(top, false),
        };
        let dilated: Vec<Vec<f64>> = (answers.iter())
            .map(|a| {
                let mut row = Vec::new();
                dilate(&a.evidence, Slack::Max, &mut row);
                row
            })
            .collect();
        (0..answers.len())
            .map(|i| {
                self.record(
                    i,
                    &answers[i],
                    &sequence_scores(&dilated, i, k, self.settings.line, &slopes),
                )
            })
            .collect()
    }

    /// One query's evidence per place: the ℓ1 code's block sums or the cosines' block maxima.
    fn evidence(
        &self,
        solver: &mut Homotopy,
        index: usize,
        b: &[f64],
    ) -> Result<QueryEvidence, PlaceError> {
        let b = self.checked_query(index, b)?;
        let started = std::time::Instant::now();
        if let Some(regions) = &self.regions {
            let answer = self.region_evidence(regions, solver, index, &b)?;
            return Ok(QueryEvidence {
                evidence: answer.evidence,
                cosine: answer.similarity,
                innovation_share: answer.innovation_share,
                steps: answer.steps,
                status: answer.status,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        let map = self.dictionary.prefix(self.dictionary.cols());
        let mut cosines = vec![0.0; map.cols()];
        map.correlate_all(&b, &mut cosines);
        let cosine = block_max(&self.blocks, &cosines);
        if self.settings.method == Method::Nn {
            return Ok(QueryEvidence {
                evidence: cosine.iter().map(|c| c.max(0.0)).collect(),
                cosine,
                innovation_share: 1.0,
                steps: 0,
                status: Status::Solved,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        let lambda = match self.settings.lambda_rule {
            LambdaRule::Absolute => self.settings.lambda,
            LambdaRule::Relative => {
                let top = cosines.iter().chain(&b).map(|v| v.abs());
                self.settings.lambda * top.fold(0.0, f64::max)
            }
        };
        solver.forget_hints();
        let solution = solver
            .solve_on(
                &map,
                &b,
                Formulation::Lasso { lambda },
                true,
                Some(&cosines),
            )
            .map_err(|source| PlaceError::BadDescriptor {
                what: "query",
                index,
                source,
            })?;
        Ok(QueryEvidence {
            evidence: self.block_evidence(&solution),
            cosine,
            innovation_share: solution.innovation_share(),
            steps: solution.steps,
            status: solution.status,
            seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// One query's region evidence: window similarities (nn) or the ℓ1 code over the
    /// candidates' atoms (relative λ only).
    fn region_evidence(
        &self,
        regions: &RegionReference,
        solver: &mut Homotopy,
        index: usize,
        b: &[f64],
    ) -> Result<RegionEvidence, PlaceError> {
        let q = regions
            .unit(b)
            .map_err(|e| PlaceError::Regions(e.to_string()))?;
        if !regions.has_weights(index) {
            return Err(PlaceError::Regions(format!(
                "entropy region weights need query {index}'s image (set_region_query_weights)"
            )));
        }
        if self.settings.method == Method::Nn {
            return Ok(regions.nn(&q, index));
        }
        let weight = match self.settings.evidence {
            Evidence::Abs => f64::abs,
            Evidence::Positive => |x: f64| x.max(0.0),
        };
        regions
            .l1(solver, (&q, index), self.settings.lambda, weight)
            .map_err(|source| PlaceError::BadDescriptor {
                what: "query",
                index,
                source,
            })
    }

    /// Query `index` checked (length, finite, non-zero) and scaled to unit norm.
    fn checked_query(&self, index: usize, b: &[f64]) -> Result<Vec<f64>, PlaceError> {
        let expected = self.dictionary.rows();
        if b.len() != expected {
            return Err(PlaceError::DimensionMismatch {
                what: "query",
                index,
                expected,
                found: b.len(),
            });
        }
        crate::engine::check_finite("descriptor", b).map_err(|source| {
            PlaceError::BadDescriptor {
                what: "query",
                index,
                source,
            }
        })?;
        let norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return Err(PlaceError::ZeroNormQuery(index));
        }
        Ok(b.iter().map(|v| v / norm).collect())
    }

    /// `v(p) = (1 − ‖e‖₁/‖α‖₁)·Σ_{j∈A_p} w(x̂_j)`, w the absolute or positive part.
    fn block_evidence(&self, solution: &crate::engine::Solution) -> Vec<f64> {
        let norm = solution.l2_norm();
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        let share = solution.innovation_share();
        let weights: Vec<f64> = (solution.x.iter())
            .map(|x| match self.settings.evidence {
                Evidence::Abs => x.abs() * scale,
                Evidence::Positive => x.max(0.0) * scale,
            })
            .collect();
        block_sums(&self.blocks, &weights)
            .into_iter()
            .map(|v| v * (1.0 - share))
            .collect()
    }

    /// The record of query `i` from its sequence scores: hypothesis, candidates, margin test.
    fn record(&self, i: usize, answer: &QueryEvidence, scores: &[f64]) -> LoopRecord {
        let key = |p: usize| (scores[p], answer.cosine[p]);
        let mut order: Vec<usize> = (0..scores.len()).collect();
        order.sort_by(|&p, &q| {
            key(q)
                .partial_cmp(&key(p))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        order.truncate(self.settings.keep_candidates.max(1));
        let best = order[0];
        let score = scores[best];
        let radius = self.settings.margin_radius;
        let outside = (0..scores.len())
            .filter(|p| p.abs_diff(best) > radius)
            .map(|p| scores[p])
            .fold(0.0, f64::max);
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        let threshold = mean + (outside - mean) / (1.0 - self.settings.tau);
        let top = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        // The margin's largest passing τ: 1 − (S₂ − μ)/(S − μ).
        let tau_limit = (score > mean && score > 0.0)
            .then(|| (1.0 - (outside - mean) / (score - mean)).min(1.0))
            .filter(|limit| *limit >= 0.0);
        LoopRecord {
            frame: i,
            hypothesis: Some(best),
            score,
            scores: Scores {
                coefficient: top(&answer.evidence)
                    / (1.0 - answer.innovation_share).max(f64::MIN_POSITIVE),
                explained: top(&answer.evidence),
                sequence: score,
                cosine: answer.cosine[best],
            },
            accepted: score > 0.0 && score >= threshold,
            tau: self.settings.tau,
            threshold,
            tau_limit,
            innovation_share: answer.innovation_share,
            candidates: order,
            pattern: Vec::new(),
            dictionary_size: self.atoms(),
            steps: answer.steps,
            recent_past: None,
            camera_step: None,
            status: answer.status,
            solve_seconds: answer.seconds,
        }
    }
}

/// `--sequence auto` over places: each query's nearest place (its best atom by cosine) goes
/// through [`route::auto_length`] (K = 1 off a route).
/// With one atom per place this is `match`'s own test.
pub fn auto_sequence(
    places: &[Vec<Vec<f64>>],
    queries: &[Vec<f64>],
    max_slope: f64,
    on_route: usize,
) -> Result<(usize, RouteTest), RouteError> {
    let atoms: Vec<Vec<f64>> = places.iter().flatten().cloned().collect();
    let owner: Vec<usize> = (places.iter().enumerate())
        .flat_map(|(p, block)| std::iter::repeat_n(p, block.len()))
        .collect();
    let top1: Vec<usize> = route::nearest_references(&atoms, queries)
        .into_iter()
        .flatten()
        .map(|atom| owner[atom])
        .collect();
    route::auto_length(&top1, places.len(), max_slope, on_route)
}

/// `--sequence auto` under region matching: as [`auto_sequence`], each query's nearest place
/// by window similarity.
pub fn auto_sequence_regions(
    places: &[Vec<Vec<f64>>],
    queries: &[Vec<f64>],
    max_slope: f64,
    regions: RegionSettings,
) -> Result<(usize, RouteTest), PlaceError> {
    let frames: Vec<Vec<f64>> = places.iter().filter_map(|p| p.first().cloned()).collect();
    let reference =
        RegionReference::new(regions, &frames).map_err(|e| PlaceError::Regions(e.to_string()))?;
    let top1 = (reference.nearest(queries)).map_err(|e| PlaceError::Regions(e.to_string()))?;
    Ok(route::auto_length(
        &top1,
        places.len(),
        max_slope,
        MATCH_SEQUENCE,
    )?)
}

/// `S(i, p)` for every place: the mean over K queries of the dilated evidence along the line
/// through (i, p), the best of the slopes; the queries are those centred on i (the K/2 before
/// it, i and the K − K/2 − 1 after it: every query is at hand when `match` answers, and a line
/// pinned from both sides anchors the query's own place best) or the K ending at i, clipped at
/// the ends of the list and still divided by K.
fn sequence_scores(
    dilated: &[Vec<f64>],
    i: usize,
    k: usize,
    line: Line,
    slopes: &[f64],
) -> Vec<f64> {
    let places = dilated[i].len();
    let mut best = vec![0.0f64; places];
    let mut totals = vec![0.0; places];
    let before = match line {
        Line::Centred => k / 2,
        Line::Trailing => k.saturating_sub(1),
    };
    let first = i.saturating_sub(before);
    let end = (i + k - before).min(dilated.len());
    for &slope in slopes {
        totals.fill(0.0);
        for (q, row) in dilated.iter().enumerate().take(end).skip(first) {
            add_along_line(&mut totals, row, slope, i as isize - q as isize);
        }
        for (b, t) in best.iter_mut().zip(&totals) {
            *b = b.max(t / k as f64);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(v: &[f64]) -> Vec<f64> {
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter().map(|x| x / n).collect()
    }

    /// Ten queries walking places 0..10, each pointing at its own place, except `wrong`'s rows.
    fn walk(wrong: &[(usize, usize)]) -> Vec<Vec<f64>> {
        (0..10)
            .map(|q| {
                let mut row = vec![0.0; 10];
                let place = wrong.iter().find(|w| w.0 == q).map_or(q, |w| w.1);
                row[place] = 1.0;
                row
            })
            .collect()
    }

    fn best(scores: &[f64]) -> usize {
        (0..scores.len())
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]))
            .unwrap()
    }

    #[test]
    fn the_centred_line_reads_the_queries_on_both_sides() {
        // The first query looks like place 7; the two after it put it at place 0, which a
        // trailing line (the query alone) cannot see.
        let rows = walk(&[(0, 7)]);
        let scores = sequence_scores(&rows, 0, 6, Line::Centred, &[1.0]);
        assert_eq!(best(&scores), 0, "{scores:?}");
        assert!((scores[0] - 2.0 / 6.0).abs() < 1e-12, "{scores:?}");
        // Inside the list: queries 3, 4 and 6 carry query 5 (which looks like place 9) to 5.
        let rows = walk(&[(5, 9)]);
        let scores = sequence_scores(&rows, 5, 4, Line::Centred, &[1.0]);
        assert_eq!(best(&scores), 5, "{scores:?}");
        assert!((scores[5] - 3.0 / 4.0).abs() < 1e-12, "{scores:?}");
        // At the end the line is clipped and still divided by K.
        let scores = sequence_scores(&walk(&[]), 9, 4, Line::Centred, &[1.0]);
        assert!((scores[9] - 3.0 / 4.0).abs() < 1e-12, "{scores:?}");
        // The trailing line at the first query reads the query alone: place 7.
        let rows = walk(&[(0, 7)]);
        assert_eq!(
            best(&sequence_scores(&rows, 0, 6, Line::Trailing, &[1.0])),
            7
        );
    }

    #[test]
    fn centred_slopes_step_by_at_most_one_plus_four_over_k() {
        let three = centred_slopes(1.1, 40);
        assert_eq!(three.len(), 3, "{three:?}");
        assert!((three[0] * 1.1 - 1.0).abs() < 1e-12 && (three[2] - 1.1).abs() < 1e-12);
        assert_eq!(centred_slopes(1.1, 1), vec![1.0]);
        assert_eq!(centred_slopes(1.0, 40), vec![1.0]);
        let many = centred_slopes(2.0, 40);
        assert!(
            many.windows(2).all(|w| w[1] / w[0] <= 1.1 + 1e-12),
            "{many:?}"
        );
        assert!((many[many.len() - 1] - 2.0).abs() < 1e-12 && many.contains(&1.0));
    }

    #[test]
    fn a_query_goes_to_the_place_whose_block_explains_it() {
        let places = vec![
            vec![unit(&[1.0, 0.0, 0.0, 0.1]), unit(&[0.9, 0.1, 0.0, 0.0])],
            vec![unit(&[0.0, 1.0, 0.0, 0.0]), unit(&[0.0, 0.0, 1.0, 0.0])],
        ];
        for method in [Method::L1, Method::Nn] {
            let settings = PlaceSettings {
                method,
                ..PlaceSettings::default()
            };
            let matcher = PlaceMatcher::new(settings, &places).unwrap();
            let records = matcher
                .locate_all(
                    &[unit(&[0.0, 0.7, 0.7, 0.0]), unit(&[1.0, 0.05, 0.0, 0.0])],
                    &|| {},
                )
                .unwrap();
            assert_eq!(records[0].hypothesis, Some(1), "{method:?}");
            assert_eq!(records[1].hypothesis, Some(0), "{method:?}");
        }
    }

    #[test]
    fn region_matching_finds_a_view_moved_sideways() {
        use crate::features::{shifted, RegionGrid, REGION_SIZE};
        use crate::tasks::regions::{RegionAtoms, RegionSettings};
        let grid = RegionGrid {
            columns: 6,
            rows: 2,
        };
        let frame = |seed: usize| -> Vec<f64> {
            let mut d = vec![0.0; grid.dim()];
            for k in 0..grid.regions() {
                d[k * REGION_SIZE + (seed * 7 + k * 5) % REGION_SIZE] = 1.0;
            }
            d
        };
        let places: Vec<Vec<Vec<f64>>> = (0..4).map(|p| vec![frame(p)]).collect();
        let query = shifted(&grid, &places[2][0], 1, 0);
        for atoms in [
            RegionAtoms::Aligned,
            RegionAtoms::Shifts,
            RegionAtoms::Regions,
        ] {
            for method in [Method::L1, Method::Nn] {
                let regions = RegionSettings {
                    grid,
                    window: "1x0".parse().unwrap(),
                    candidates: 3,
                    atoms,
                    weighting: Default::default(),
                };
                let settings = PlaceSettings {
                    method,
                    ..PlaceSettings::default()
                };
                let matcher = PlaceMatcher::with_regions(settings, &places, regions).unwrap();
                let records = matcher
                    .locate_all(std::slice::from_ref(&query), &|| {})
                    .unwrap();
                assert_eq!(records[0].hypothesis, Some(2), "{atoms:?} {method:?}");
            }
        }
        let regions = RegionSettings {
            grid,
            window: "1x0".parse().unwrap(),
            candidates: 3,
            atoms: RegionAtoms::Aligned,
            weighting: Default::default(),
        };
        let two = vec![vec![frame(0), frame(1)], vec![frame(2)]];
        assert!(PlaceMatcher::with_regions(PlaceSettings::default(), &two, regions).is_err());
        let absolute = PlaceSettings {
            lambda_rule: LambdaRule::Absolute,
            ..PlaceSettings::default()
        };
        assert!(PlaceMatcher::with_regions(absolute, &places, regions).is_err());
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let good = vec![vec![unit(&[1.0, 0.0])], vec![unit(&[0.0, 1.0])]];
        assert!(PlaceMatcher::new(PlaceSettings::default(), &[]).is_err());
        assert!(PlaceMatcher::new(PlaceSettings::default(), &[vec![]]).is_err());
        assert!(PlaceMatcher::new(
            PlaceSettings::default(),
            &[vec![vec![1.0, 0.0]], vec![vec![1.0]]]
        )
        .is_err());
        let matcher = PlaceMatcher::new(PlaceSettings::default(), &good).unwrap();
        assert!(matcher.locate_all(&[vec![f64::NAN, 0.0]], &|| {}).is_err());
        assert!(matcher.locate_all(&[vec![0.0, 0.0]], &|| {}).is_err());
        assert!(matcher.locate_all(&[vec![1.0]], &|| {}).is_err());
        let bad = PlaceSettings {
            lambda: 1.5,
            ..PlaceSettings::default()
        };
        assert!(PlaceMatcher::new(bad, &good).is_err());
    }
}
