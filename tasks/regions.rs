//! Place evidence from region window matching ([`crate::features::window_similarity`]): the
//! nearest-neighbour evidence of place p is `max(0, s(q, r_p))`, the window similarity of the
//! query to p's reference frame. The ℓ1 evidence reads codes over the N places of highest `s`
//! (plus the identity, λ relative to each problem's `λ₀ = ‖Dᵀb‖∞`), each coefficient's
//! weight summed per place as [`super::places`] sums a block, `(1 − share)·Σ w(x_j)/‖α‖₂`.
//! [`RegionAtoms`] says what is coded: each query region alone over the N regions its
//! candidates met it with, evidence averaged over the query's regions (*regions*, the
//! default: a region shared by several places is explained by one of them, not credited to
//! all); or the whole query over each candidate's reference *aligned* to it (each query
//! region's best region in the window, one atom), or *shifted* as a whole by every offset of
//! the window (`(2DX+1)(2DY+1)` atoms). Places outside the N get no ℓ1 evidence.
//! [`RegionWeighting`] weights the query's regions by how distinctive they are: `s` becomes
//! `Σ_k w_k m_k / Σ_k w_k` and the *regions* evidence the same weighted mean of its votes
//! (uniform weights, the default, give the plain means).

use crate::engine::{
    Dictionary, EngineError, Formulation, Homotopy, MapAccess, Normalization, Solution, Status,
};
use crate::features::{
    aligned, orientation_entropy, region_matches, shifted, FeatureError, RegionGrid, RegionWindow,
    REGION_SIZE,
};
use rayon::prelude::*;
use serde::Serialize;

/// Which atoms a candidate place brings to the ℓ1 code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum RegionAtoms {
    /// Its reference aligned to the query region by region: one atom.
    Aligned,
    /// Its reference moved as a whole by every offset of the window: `(2DX+1)(2DY+1)` atoms.
    Shifts,
    /// Each query region coded on its own over the regions the candidates' references met it
    /// with; evidence averaged over the query's regions.
    Regions,
}

/// How much each query region counts (H: [`orientation_entropy`]; the grey-level entropy:
/// [`crate::features::grey_entropy`], set by [`RegionReference::set_query_weights`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum RegionWeights {
    /// Every region alike.
    Uniform,
    /// Its orientation peakedness, `1 − H/ln 36`.
    Orientation,
    /// Its orientation entropy `H/ln 36`: texture counts, edges less.
    Texture,
    /// CoHOG's: the entropy of its grey levels in the query image, given per query.
    Entropy,
    /// How much better it meets its best place than the mean place: `max_p m − mean_p m`.
    Distinct,
}

/// The query regions' weights: which, and the fraction of regions kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RegionWeighting {
    /// The weight of a region.
    pub weights: RegionWeights,
    /// Below 1: only the top `keep` of the regions by weight count, each at weight 1.
    pub keep: f64,
}

impl Default for RegionWeighting {
    fn default() -> Self {
        RegionWeighting {
            weights: RegionWeights::Uniform,
            keep: 1.0,
        }
    }
}

impl RegionWeighting {
    /// The weights of a query's regions; `matches[p][k]` is region k's best dot at place p,
    /// `given` the query's [`RegionWeights::Entropy`] (uniform without).
    fn of(
        &self,
        grid: &RegionGrid,
        q: &[f64],
        matches: &[Vec<f64>],
        given: Option<&[f64]>,
    ) -> Vec<f64> {
        let n = grid.regions();
        let mut w = match self.weights {
            RegionWeights::Uniform => vec![1.0; n],
            RegionWeights::Entropy => given.map_or_else(|| vec![1.0; n], <[f64]>::to_vec),
            RegionWeights::Orientation => (orientation_entropy(grid, q).iter())
                .map(|h| h.map_or(0.0, |h| 1.0 - h))
                .collect(),
            RegionWeights::Texture => (orientation_entropy(grid, q).iter())
                .map(|h| h.unwrap_or(0.0))
                .collect(),
            RegionWeights::Distinct => (0..n)
                .map(|k| {
                    let column = matches.iter().map(|m| m[k]);
                    let top = column.clone().fold(f64::NEG_INFINITY, f64::max);
                    let mean = column.sum::<f64>() / matches.len().max(1) as f64;
                    (top - mean).max(0.0)
                })
                .collect(),
        };
        if self.keep < 1.0 {
            let count = ((self.keep * n as f64).ceil() as usize).clamp(1, n.max(1));
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
            w = vec![0.0; n];
            order[..count].iter().for_each(|&k| w[k] = 1.0);
        }
        let total: f64 = w.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return vec![1.0 / n.max(1) as f64; n];
        }
        w.iter().map(|v| v / total).collect()
    }
}

/// Settings of region matching.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RegionSettings {
    /// The regions of the descriptor.
    #[serde(skip)]
    pub grid: RegionGrid,
    /// How far a query region looks.
    #[serde(serialize_with = "as_text")]
    pub window: RegionWindow,
    /// Places of highest window similarity the ℓ1 code chooses among.
    pub candidates: usize,
    /// The atoms each candidate brings.
    pub atoms: RegionAtoms,
    /// How much each query region counts.
    pub weighting: RegionWeighting,
}

fn as_text<S: serde::Serializer>(w: &RegionWindow, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(w)
}

/// Default number of ℓ1 candidates (nn's top N; decision 24-region-window-match).
pub const REGION_CANDIDATES: usize = 10;

/// One query's region evidence per place.
#[derive(Debug, Clone)]
pub struct RegionEvidence {
    /// Evidence per place.
    pub evidence: Vec<f64>,
    /// Window similarity per place.
    pub similarity: Vec<f64>,
    /// The ℓ1 code's innovation share (1 for nn).
    pub innovation_share: f64,
    /// Homotopy steps (0 for nn).
    pub steps: usize,
    /// Solver status.
    pub status: Status,
}

/// The reference frames, each scaled region by region to unit norm.
#[derive(Debug, Clone)]
pub struct RegionReference {
    settings: RegionSettings,
    frames: Vec<Vec<f64>>,
    query_weights: Vec<Vec<f64>>,
}

impl RegionReference {
    /// The reference of unit-norm descriptors `frames`, of the grid's length (checked by the
    /// caller).
    pub fn new(settings: RegionSettings, frames: &[Vec<f64>]) -> Result<Self, FeatureError> {
        let frames = (frames.iter())
            .map(|f| settings.grid.unit_regions(f))
            .collect::<Result<_, _>>()?;
        Ok(RegionReference {
            settings,
            frames,
            query_weights: Vec::new(),
        })
    }

    /// Every query's region weights for [`RegionWeights::Entropy`], by query index: each one
    /// value per region, finite and not negative.
    pub fn set_query_weights(&mut self, weights: Vec<Vec<f64>>) -> Result<(), FeatureError> {
        let n = self.settings.grid.regions();
        if let Some(i) = (weights.iter())
            .position(|w| w.len() != n || w.iter().any(|v| !(v.is_finite() && *v >= 0.0)))
        {
            return Err(FeatureError::InvalidSpec(format!(
                "region weights of query {i}: expected {n} finite values >= 0"
            )));
        }
        self.query_weights = weights;
        Ok(())
    }

    /// Whether query `index` has the weights its settings read.
    pub fn has_weights(&self, index: usize) -> bool {
        self.settings.weighting.weights != RegionWeights::Entropy
            || index < self.query_weights.len()
    }

    /// The settings.
    pub fn settings(&self) -> &RegionSettings {
        &self.settings
    }

    /// `s(q, r_p)` for every place (weighted; query `index`'s given weights if any),
    /// `q` unit-region.
    pub fn similarities(&self, q: &[f64], index: usize) -> Vec<f64> {
        self.weighted(q, index).0
    }

    /// The weighted window similarity of every place and the query regions' weights (sum 1).
    fn weighted(&self, q: &[f64], index: usize) -> (Vec<f64>, Vec<f64>) {
        let (grid, window) = (&self.settings.grid, self.settings.window);
        let matches: Vec<Vec<f64>> = (self.frames.iter())
            .map(|r| region_matches(grid, window, q, r))
            .collect();
        let given = self.query_weights.get(index).map(Vec::as_slice);
        let w = self.settings.weighting.of(grid, q, &matches, given);
        let similarity = (matches.iter())
            .map(|m| m.iter().zip(&w).map(|(a, b)| a * b).sum())
            .collect();
        (similarity, w)
    }

    /// Each query's place of highest window similarity (in parallel).
    pub fn nearest(&self, queries: &[Vec<f64>]) -> Result<Vec<usize>, FeatureError> {
        (queries.par_iter().enumerate())
            .map(|(i, q)| {
                let q = self.unit(q)?;
                Ok(argmax(&self.similarities(&q, i)))
            })
            .collect()
    }

    /// `q` scaled region by region.
    pub fn unit(&self, q: &[f64]) -> Result<Vec<f64>, FeatureError> {
        self.settings.grid.unit_regions(q)
    }

    /// The nearest-neighbour evidence of query `index`, `q` (unit-region).
    pub fn nn(&self, q: &[f64], index: usize) -> RegionEvidence {
        let similarity = self.similarities(q, index);
        RegionEvidence {
            evidence: similarity.iter().map(|s| s.max(0.0)).collect(),
            similarity,
            innovation_share: 1.0,
            steps: 0,
            status: Status::Solved,
        }
    }

    /// The ℓ1 code of query `index`, `q` (unit-region), over its candidates' atoms at relative
    /// λ `lambda`; `weight` turns a coefficient into evidence, `(1 − share)·Σ w(x_j)/‖α‖₂`.
    pub fn l1(
        &self,
        solver: &mut Homotopy,
        (q, index): (&[f64], usize),
        lambda: f64,
        weight: impl Fn(f64) -> f64,
    ) -> Result<RegionEvidence, EngineError> {
        let (similarity, region_weights) = self.weighted(q, index);
        let mut order: Vec<usize> = (0..similarity.len()).collect();
        order.sort_by(|&a, &b| similarity[b].total_cmp(&similarity[a]));
        order.truncate(self.settings.candidates.max(1));
        if self.settings.atoms == RegionAtoms::Regions {
            let answer = RegionEvidence {
                evidence: vec![0.0; similarity.len()],
                similarity,
                innovation_share: 0.0,
                steps: 0,
                status: Status::Solved,
            };
            return self.l1_per_region(
                solver,
                q,
                &order,
                &region_weights,
                answer,
                (lambda, weight),
            );
        }
        let (columns, owners) = self.atoms(q, &order);
        let solution = code(solver, q, &columns, owners.len(), lambda)?;
        Ok(RegionEvidence {
            evidence: evidence_of(&solution, &owners, similarity.len(), weight),
            similarity,
            innovation_share: solution.innovation_share(),
            steps: solution.steps,
            status: solution.status,
        })
    }

    /// [`RegionAtoms::Regions`]: every non-zero query region of non-zero weight coded over the
    /// candidates' aligned regions at its place; evidence and innovation share averaged over
    /// the regions with `region_weights` (sum 1) into `answer`.
    fn l1_per_region(
        &self,
        solver: &mut Homotopy,
        q: &[f64],
        candidates: &[usize],
        region_weights: &[f64],
        mut answer: RegionEvidence,
        (lambda, weight): (f64, impl Fn(f64) -> f64),
    ) -> Result<RegionEvidence, EngineError> {
        let (grid, window) = (&self.settings.grid, self.settings.window);
        let aligned: Vec<Vec<f64>> = (candidates.iter())
            .map(|&p| aligned(grid, window, q, &self.frames[p]))
            .collect();
        let part = |v: &[f64], k: usize| v[k * REGION_SIZE..(k + 1) * REGION_SIZE].to_vec();
        for (k, &share) in region_weights.iter().enumerate() {
            let b = part(q, k);
            if share == 0.0 {
                continue;
            }
            if b.iter().all(|v| *v == 0.0) {
                answer.innovation_share += share;
                continue;
            }
            let (mut columns, mut owners) = (Vec::new(), Vec::new());
            for (a, &p) in aligned.iter().zip(candidates) {
                push_nonzero(&mut columns, &mut owners, part(a, k), p);
            }
            let solution = code(solver, &b, &columns, owners.len(), lambda)?;
            let votes = evidence_of(&solution, &owners, answer.evidence.len(), &weight);
            for (e, v) in answer.evidence.iter_mut().zip(votes) {
                *e += v * share;
            }
            answer.innovation_share += solution.innovation_share() * share;
            answer.steps += solution.steps;
            if solution.status != Status::Solved {
                answer.status = solution.status;
            }
        }
        Ok(answer)
    }

    /// The candidates' atoms (column-major) and the place owning each.
    fn atoms(&self, q: &[f64], candidates: &[usize]) -> (Vec<f64>, Vec<usize>) {
        let (grid, window) = (&self.settings.grid, self.settings.window);
        let mut columns = Vec::new();
        let mut owners = Vec::new();
        for &p in candidates {
            let r = &self.frames[p];
            match self.settings.atoms {
                RegionAtoms::Aligned => {
                    push_nonzero(&mut columns, &mut owners, aligned(grid, window, q, r), p)
                }
                RegionAtoms::Regions => {}
                RegionAtoms::Shifts => {
                    let (dx, dy) = (window.across as isize, window.down as isize);
                    for v in -dy..=dy {
                        for u in -dx..=dx {
                            push_nonzero(&mut columns, &mut owners, shifted(grid, r, u, v), p);
                        }
                    }
                }
            }
        }
        (columns, owners)
    }
}

/// The ℓ1 code of `q` (scaled to unit norm) over the `count` columns (column-major) and the
/// identity, at `λ = lambda·λ₀`.
fn code(
    solver: &mut Homotopy,
    q: &[f64],
    columns: &[f64],
    count: usize,
    lambda: f64,
) -> Result<Solution, EngineError> {
    let dictionary = Dictionary::from_col_major(q.len(), count, columns, Normalization::Normalize)?;
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let b: Vec<f64> = q.iter().map(|v| v / norm).collect();
    let map = dictionary.prefix(dictionary.cols());
    let mut cosines = vec![0.0; map.cols()];
    map.correlate_all(&b, &mut cosines);
    let top = cosines.iter().chain(&b).fold(0.0f64, |m, v| m.max(v.abs()));
    solver.forget_hints();
    solver.solve_on(
        &map,
        &b,
        Formulation::Lasso {
            lambda: lambda * top,
        },
        true,
        Some(&cosines),
    )
}

/// Appends `atom` owned by `place` unless it is all zeros (a shift that left the grid).
fn push_nonzero(columns: &mut Vec<f64>, owners: &mut Vec<usize>, atom: Vec<f64>, place: usize) {
    if atom.iter().any(|v| *v != 0.0) {
        columns.extend(atom);
        owners.push(place);
    }
}

/// `(1 − share)·Σ_{j owned by p} w(x_j)/‖α‖₂` for every place.
fn evidence_of(
    solution: &Solution,
    owners: &[usize],
    places: usize,
    weight: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let norm = solution.l2_norm();
    let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
    let keep = 1.0 - solution.innovation_share();
    let mut evidence = vec![0.0; places];
    for (x, &p) in solution.x.iter().zip(owners) {
        evidence[p] += weight(*x) * scale * keep;
    }
    evidence
}

/// Index of the largest value (the first of ties; 0 when empty).
pub(crate) fn argmax(values: &[f64]) -> usize {
    (0..values.len())
        .max_by(|&a, &b| values[a].total_cmp(&values[b]).then(b.cmp(&a)))
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeping_a_fraction_counts_the_heaviest_regions_alike() {
        let grid = RegionGrid {
            columns: 4,
            rows: 1,
        };
        let given = [0.1, 0.9, 0.0, 0.5];
        let weighting = |keep| RegionWeighting {
            weights: RegionWeights::Entropy,
            keep,
        };
        let q = vec![1.0; grid.dim()];
        let continuous = weighting(1.0).of(&grid, &q, &[], Some(&given));
        assert!((continuous[1] - 0.6).abs() < 1e-12, "{continuous:?}");
        assert_eq!(
            weighting(0.5).of(&grid, &q, &[], Some(&given)),
            [0.0, 0.5, 0.0, 0.5]
        );
        // No given weights, or all zero: every region alike.
        assert_eq!(weighting(1.0).of(&grid, &q, &[], None), [0.25; 4]);
        assert_eq!(
            weighting(1.0).of(&grid, &q, &[], Some(&[0.0; 4])),
            [0.25; 4]
        );
    }

    #[test]
    fn query_weights_are_checked() {
        let grid = RegionGrid {
            columns: 2,
            rows: 1,
        };
        let settings = RegionSettings {
            grid,
            window: "1x0".parse().unwrap(),
            candidates: 1,
            atoms: RegionAtoms::Regions,
            weighting: RegionWeighting {
                weights: RegionWeights::Entropy,
                keep: 1.0,
            },
        };
        let mut reference = RegionReference::new(settings, &[vec![1.0; grid.dim()]]).unwrap();
        assert!(!reference.has_weights(0));
        assert!(reference.set_query_weights(vec![vec![1.0]]).is_err());
        assert!(reference.set_query_weights(vec![vec![1.0, -1.0]]).is_err());
        reference.set_query_weights(vec![vec![1.0, 0.0]]).unwrap();
        assert!(reference.has_weights(0) && !reference.has_weights(1));
    }
}
