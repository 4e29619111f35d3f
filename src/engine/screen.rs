//! The certificate pass of a later working-set round, computed only where it can matter.
//!
//! Between two rounds the residual moves by `d = ‖r − r′‖₂`, and by Cauchy–Schwarz every
//! column's correlation moves by at most `d·‖a_j‖`: `|a_jᵀr| ≤ |a_jᵀr′| + d‖a_j‖`. A column
//! whose bound stays below λ (with a margin far above the rounding of a dot product) cannot
//! violate the optimality conditions, so only the others, and the working set whose exact
//! values the certificate reads, need their product. Late rounds add a handful of columns and
//! move the residual little, so their pass reads a few percent of the map. The skipped
//! entries keep their bound, which is again a valid start for the next round. The first
//! round's pass (and a later one that must read most of the map) reads the map's `f32` copy,
//! whose error per column is bounded the same way, and computes exactly only the columns that
//! bound can bring to λ.

use super::kernels::dot;
use super::map_access::{MapAccess, RoundCorrelations};

/// Above this fraction of columns to compute, one dense pass is cheaper than gathering them.
const DENSE_FRACTION: f64 = 0.5;

/// Relative and absolute margins on the bound (a dot product of length n ≤ 10⁵ in f64 is off
/// by far less).
const RELATIVE_MARGIN: f64 = 1e-9;
const ABSOLUTE_MARGIN: f64 = 1e-12;

/// The screen's workspace, reused across rounds and solves.
#[derive(Debug, Clone, Default)]
pub struct Screen {
    needed: Vec<bool>,
    columns: Vec<usize>,
}

impl Screen {
    /// Turns `c`, correlations (or upper bounds on their magnitude) with the residual `previous`,
    /// into exact correlations with `r` on the columns of `exact` and on every column that could
    /// exceed `lambda` in magnitude, and into upper bounds on `|a_jᵀr|` (all below `lambda`) on the
    /// others. Returns whether the whole map was read.
    pub fn rescreen(
        &mut self,
        map: &dyn MapAccess,
        r: &[f64],
        previous: &[f64],
        c: &mut [f64],
        lambda: f64,
        exact: &[usize],
    ) -> bool {
        let m = c.len();
        let shift = r
            .iter()
            .zip(previous)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let r_norm = dot(r, r).sqrt();
        // A residual that moved by λ or more moves every unit column's bound past λ.
        let norms = map.column_norms();
        let smallest_norm = norms.map_or(1.0, |n| n.iter().fold(f64::INFINITY, |a, &b| a.min(b)));
        if shift * smallest_norm < lambda {
            let bounds = Bounds {
                norms,
                shift,
                errors: None,
                r_norm,
            };
            let count = self.mark(c, lambda, exact, &bounds);
            if count as f64 <= DENSE_FRACTION * m as f64 {
                self.compute_marked(map, r, c);
                return false;
            }
        }
        self.full_pass(map, r, c, lambda, exact);
        true
    }

    /// The same result from the whole map: one pass over its cheaper copy
    /// ([`MapAccess::screen_all`]), then the exact product on the columns whose bound can
    /// reach `lambda` and on `exact`.
    pub fn full_pass(
        &mut self,
        map: &dyn MapAccess,
        r: &[f64],
        c: &mut [f64],
        lambda: f64,
        exact: &[usize],
    ) {
        map.screen_all(r, c);
        let bounds = Bounds {
            norms: map.column_norms(),
            shift: 0.0,
            errors: map.screen_errors(),
            r_norm: dot(r, r).sqrt(),
        };
        self.mark(c, lambda, exact, &bounds);
        self.compute_marked(map, r, c);
    }

    /// Marks `exact` and every column whose bound can reach `lambda`, and replaces the others'
    /// entries by their bound; returns how many are marked.
    fn mark(&mut self, c: &mut [f64], lambda: f64, exact: &[usize], bounds: &Bounds<'_>) -> usize {
        bounds.replace(c);
        let needed = &mut self.needed;
        needed.clear();
        // A NaN bound is never below λ: that column is computed.
        needed.extend(c.iter().map(|&bound| bound >= lambda || bound.is_nan()));
        for &j in exact {
            needed[j] = true;
        }
        needed.iter().filter(|&&need| need).count()
    }

    /// The exact product on the marked columns.
    fn compute_marked(&mut self, map: &dyn MapAccess, r: &[f64], c: &mut [f64]) {
        let needed = &self.needed;
        self.columns.clear();
        self.columns.extend((0..c.len()).filter(|&j| needed[j]));
        map.correlate_columns(r, &self.columns, c);
    }
}

/// One shard's side of [`MapAccess::round_correlations`]: the pass of each round of a solve
/// over the shard's own columns, with their correlations (or bounds) kept from one round to
/// the next, as the solver's own screen keeps them for a whole map.
#[derive(Debug, Clone, Default)]
pub struct ShardRounds {
    screen: Screen,
    c: Vec<f64>,
    previous: Vec<f64>,
}

impl ShardRounds {
    /// The round's pass over `map` (the shard's columns) for the residual `r`: the exact
    /// `aⱼᵀr` of `exact` (local indices) and of every column whose bound can reach `lambda`,
    /// and the largest bound of the others. `first` starts a solve (a full pass); a later
    /// round reads only the columns the residual's move can bring to `lambda`.
    pub fn round(
        &mut self,
        map: &dyn MapAccess,
        r: &[f64],
        lambda: f64,
        exact: &[usize],
        first: bool,
    ) -> RoundCorrelations {
        let fresh = first || self.c.len() != map.cols() || self.previous.len() != r.len();
        self.c.resize(map.cols(), 0.0);
        let full = if fresh {
            (self.screen).full_pass(map, r, &mut self.c, lambda, exact);
            true
        } else {
            (self.screen).rescreen(map, r, &self.previous, &mut self.c, lambda, exact)
        };
        self.previous.clear();
        self.previous.extend_from_slice(r);
        let mut rest_max = 0.0f64;
        let mut listed = Vec::new();
        for (j, (&value, &needed)) in self.c.iter().zip(&self.screen.needed).enumerate() {
            if needed {
                listed.push((j, value));
            } else {
                rest_max = rest_max.max(value);
            }
        }
        RoundCorrelations {
            exact: listed,
            rest_max,
            full,
        }
    }
}

/// How far `|a_jᵀr|` can be from an entry of `c`: the residual's move times the column's norm,
/// plus the cheaper pass's error factor times `‖r‖₂`.
struct Bounds<'a> {
    norms: Option<&'a [f64]>,
    shift: f64,
    errors: Option<&'a [f64]>,
    r_norm: f64,
}

impl Bounds<'_> {
    /// Replaces every entry of `c` by its bound on `|a_jᵀr|`, with margins (one branch-free loop
    /// per kind of map, so it vectorises).
    fn replace(&self, c: &mut [f64]) {
        let (shift, r_norm) = (self.shift, self.r_norm);
        let bound = |value: f64, norm: f64, error: f64| {
            (value.abs() + shift * norm + error * r_norm) * (1.0 + RELATIVE_MARGIN)
                + ABSOLUTE_MARGIN * norm * r_norm
        };
        match (self.norms, self.errors) {
            (None, None) => c.iter_mut().for_each(|v| *v = bound(*v, 1.0, 0.0)),
            (Some(norms), None) => {
                (c.iter_mut().zip(norms)).for_each(|(v, &norm)| *v = bound(*v, norm, 0.0));
            }
            (None, Some(errors)) => {
                (c.iter_mut().zip(errors)).for_each(|(v, &error)| *v = bound(*v, 1.0, error));
            }
            (Some(norms), Some(errors)) => {
                let pairs = norms.iter().zip(errors);
                (c.iter_mut().zip(pairs))
                    .for_each(|(v, (&norm, &error))| *v = bound(*v, norm, error));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::test_values::uniform;
    use crate::engine::{Dictionary, Normalization};

    fn correlations(map: &Dictionary, v: &[f64]) -> Vec<f64> {
        let mut c = vec![0.0; map.cols()];
        map.correlate_all(v, &mut c);
        c
    }

    #[test]
    fn screened_entries_bound_the_exact_ones_and_the_rest_are_exact() {
        let n = 40;
        let mut map = Dictionary::new(n, Normalization::AsGiven);
        let mut next = uniform(7);
        for j in 0..300 {
            let scale = [0.01, 1.0, 30.0][j % 3];
            let column: Vec<f64> = (0..n).map(|_| scale * next()).collect();
            map.push(&column).unwrap();
        }
        let previous: Vec<f64> = (0..n).map(|_| 0.1 * next()).collect();
        let r: Vec<f64> = previous.iter().map(|v| v + 0.002 * next()).collect();
        let exact_now = correlations(&map, &r);
        let lambda = 0.5 * exact_now.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut c = correlations(&map, &previous);
        let full = Screen::default().rescreen(&map, &r, &previous, &mut c, lambda, &[3, 4]);
        assert!(!full, "a small shift must not need the whole map");
        let mut skipped = 0;
        for (j, (&got, &want)) in c.iter().zip(&exact_now).enumerate() {
            if (got - want).abs() <= 1e-12 * (1.0 + want.abs()) {
                continue;
            }
            skipped += 1;
            assert!(
                got >= want.abs() && got < lambda,
                "column {j}: {got} vs {want}"
            );
            assert!(j != 3 && j != 4, "a column asked for exactly was skipped");
        }
        assert!(skipped > 0, "nothing was screened out");
    }

    #[test]
    fn a_large_shift_reads_the_whole_map() {
        let n = 8;
        let mut map = Dictionary::new(n, Normalization::Normalize);
        for j in 0..20 {
            let column: Vec<f64> = (0..n).map(|i| ((i * 7 + j * 3) % 5) as f64 - 2.0).collect();
            map.push(&column).unwrap();
        }
        let previous = vec![0.0; n];
        let r: Vec<f64> = (0..n).map(|i| i as f64 - 3.5).collect();
        let mut c = vec![0.0; 20];
        assert!(Screen::default().rescreen(&map, &r, &previous, &mut c, 0.1, &[]));
        for (got, want) in c.iter().zip(correlations(&map, &r)) {
            let exact = (got - want).abs() <= 1e-12 * (1.0 + want.abs());
            assert!(
                exact || (*got >= want.abs() && *got < 0.1),
                "{got} vs {want}"
            );
        }
    }

    #[test]
    fn the_full_pass_is_exact_where_it_can_matter_and_bounds_the_rest() {
        let n = 48;
        let mut map = Dictionary::new(n, Normalization::Normalize);
        let mut next = uniform(11);
        for _ in 0..500 {
            let column: Vec<f64> = (0..n).map(|_| next()).collect();
            map.push(&column).unwrap();
        }
        let r: Vec<f64> = (0..n).map(|_| next()).collect();
        let exact_now = correlations(&map, &r);
        let mut sorted: Vec<f64> = exact_now.iter().map(|v| v.abs()).collect();
        sorted.sort_by(f64::total_cmp);
        // λ at a column's own value: the pass must tell it from its neighbours exactly.
        let lambda = sorted[480];
        let mut c = vec![0.0; map.cols()];
        Screen::default().full_pass(&map, &r, &mut c, lambda, &[7]);
        let mut bounded = 0;
        for (j, (&got, &want)) in c.iter().zip(&exact_now).enumerate() {
            if (got - want).abs() <= 1e-13 * (1.0 + want.abs()) {
                continue;
            }
            bounded += 1;
            assert!(
                got >= want.abs() && got < lambda,
                "column {j}: {got} vs {want}"
            );
            assert!(j != 7, "a column asked for exactly was bounded");
        }
        assert!(bounded >= 400, "only {bounded} columns were ruled out");
    }
}
