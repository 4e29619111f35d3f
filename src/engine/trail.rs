//! The breakpoints of a path, kept so that a grown working set resumes the path where a new
//! column first reaches the bound instead of starting again from `λ₀`.
//!
//! The path on `W ∪ V` is the path on `W` for as long as every new column `v ∈ V` satisfies
//! `|âᵥᵀ r(λ)| ≤ wᵥλ`. Between two breakpoints `r(λ)` is linear in λ, so the residuals at the
//! breakpoints tell, for each new column, the segment where it first crosses the bound and where
//! in that segment. The path restarts inside that segment, after the crossing of every other
//! new column, with the active set and clipped rows of that segment (replayed from the recorded
//! events). Each breakpoint costs n values; a path longer than [`MAX_VALUES`] stops recording
//! and the next round starts from `λ₀` as before.

use super::dense::transpose_gram;

/// A guessed support: candidate positions with signs, and clipped rows with their signs.
pub type Guess = (Vec<(usize, f64)>, Vec<(usize, f64)>);

/// Recorded residual values (breakpoints × n) above which the trail is given up.
const MAX_VALUES: usize = 1 << 20;

/// Relative slack on the bound when looking for the first violation (rounding of the recorded
/// residuals).
const BOUND_SLACK: f64 = 1e-12;

/// What changed the active set at one breakpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Change {
    /// A start or resume point: nothing changed.
    Start,
    /// Candidate `t` entered with this sign.
    Enter(usize, f64),
    /// Candidate `t` left.
    Leave(usize),
    /// Row `i` clipped with this sign.
    Clip(usize, f64),
    /// Row `i` returned to the quadratic part.
    Unclip(usize),
}

/// Where a grown working set can resume: the last breakpoint before the first crossing and the
/// λ inside the next segment to restart at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumePoint {
    /// Index of the breakpoint whose state holds on the segment.
    pub index: usize,
    /// λ to restart at (strictly inside the segment, above every new column's crossing).
    pub lambda: f64,
}

/// The recorded breakpoints of the current path.
#[derive(Debug, Clone, Default)]
pub struct Trail {
    valid: bool,
    n: usize,
    /// Dictionary indices of the candidates the events refer to.
    columns: Vec<usize>,
    lambdas: Vec<f64>,
    changes: Vec<Change>,
    /// The residual after each breakpoint, n values each.
    residuals: Vec<f64>,
    correlations: Vec<f64>,
}

impl Trail {
    /// Starts a trail at `lambda` for a path on the candidates `columns` with residual `r`.
    pub fn start(&mut self, columns: &[usize], lambda: f64, r: impl Iterator<Item = f64>) {
        self.valid = true;
        self.columns.clear();
        self.columns.extend_from_slice(columns);
        self.lambdas.clear();
        self.changes.clear();
        self.residuals.clear();
        self.residuals.extend(r);
        self.n = self.residuals.len();
        self.lambdas.push(lambda);
        self.changes.push(Change::Start);
    }

    /// Records a breakpoint: λ after the step, what changed, and the residual there.
    pub fn push(&mut self, lambda: f64, change: Change, r: impl Iterator<Item = f64>) {
        if !self.valid {
            return;
        }
        if self.residuals.len() + self.n > MAX_VALUES {
            self.invalidate();
            return;
        }
        self.lambdas.push(lambda);
        self.changes.push(change);
        self.residuals.extend(r);
    }

    /// Forgets the trail (the path was set up some other way, or set an atom aside).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// How many candidates the recorded events refer to.
    pub fn recorded_columns(&self) -> usize {
        self.columns.len()
    }

    /// Where a path on the candidates `columns` (the recorded ones followed by new ones, whose
    /// unit copies `block` holds, n × |V| column-major, with weights `weights`) can resume:
    /// `None` when the trail does not apply or a new column violates at the very start.
    pub fn resume_point(
        &mut self,
        columns: &[usize],
        block: &[f64],
        weights: &[f64],
    ) -> Option<ResumePoint> {
        let old = self.columns.len();
        let fresh = columns.len().checked_sub(old)?;
        if !self.valid || fresh == 0 || columns[..old] != self.columns[..] || self.n == 0 {
            return None;
        }
        let points = self.lambdas.len();
        self.correlations.resize(fresh * points, 0.0);
        transpose_gram(
            block,
            &self.residuals,
            self.n,
            fresh,
            points,
            &mut self.correlations,
        );
        let correlation = |v: usize, t: usize| self.correlations[t * fresh + v];
        let violated = |v: usize, t: usize| {
            correlation(v, t).abs() > weights[v] * self.lambdas[t] * (1.0 + BOUND_SLACK)
        };
        let first = (0..points).find(|&t| (0..fresh).any(|v| violated(v, t)))?;
        if first == 0 {
            return None;
        }
        let (high, low) = (self.lambdas[first - 1], self.lambdas[first]);
        if high - low <= 1e-15 * high {
            return None;
        }
        // Each new column's |c(λ)| − wλ is linear on the segment: its largest root is its
        // crossing; the path restarts halfway between the last crossing and the segment's start.
        let mut crossing = low;
        for (v, &weight) in weights.iter().enumerate().take(fresh) {
            let (c_high, c_low) = (correlation(v, first - 1), correlation(v, first));
            for side in [1.0, -1.0] {
                let slack_high = weight * high - side * c_high;
                let slack_low = weight * low - side * c_low;
                if slack_low < 0.0 && slack_high >= 0.0 {
                    let root = high - slack_high / (slack_high - slack_low) * (high - low);
                    crossing = crossing.max(root);
                }
            }
        }
        Some(ResumePoint {
            index: first - 1,
            lambda: crossing + 0.5 * (high - crossing),
        })
    }

    /// The active candidates with signs and the clipped rows with signs after breakpoint `index`.
    pub fn state_at(&self, index: usize) -> Guess {
        let mut columns: Vec<(usize, f64)> = Vec::new();
        let mut rows: Vec<(usize, f64)> = Vec::new();
        for change in &self.changes[..=index] {
            match *change {
                Change::Start => {}
                Change::Enter(t, sign) => columns.push((t, sign)),
                Change::Leave(t) => columns.retain(|&(s, _)| s != t),
                Change::Clip(i, sigma) => rows.push((i, sigma)),
                Change::Unclip(i) => rows.retain(|&(k, _)| k != i),
            }
        }
        (columns, rows)
    }

    /// Keeps the breakpoints up to `index`, then continues on the candidates `columns` from a
    /// resume point at `lambda` with residual `r`.
    pub fn resume(
        &mut self,
        index: usize,
        columns: &[usize],
        lambda: f64,
        r: impl Iterator<Item = f64>,
    ) {
        self.lambdas.truncate(index + 1);
        self.changes.truncate(index + 1);
        self.residuals.truncate((index + 1) * self.n);
        self.columns.clear();
        self.columns.extend_from_slice(columns);
        self.valid = true;
        self.push(lambda, Change::Start, r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_is_replayed_from_the_changes() {
        let mut trail = Trail::default();
        trail.start(&[7, 8, 9], 1.0, [1.0, 0.0].into_iter());
        trail.push(0.9, Change::Enter(1, 1.0), [0.5, 0.0].into_iter());
        trail.push(0.8, Change::Clip(0, -1.0), [-0.8, 0.1].into_iter());
        trail.push(0.7, Change::Enter(2, -1.0), [-0.7, 0.1].into_iter());
        trail.push(0.6, Change::Leave(1), [-0.6, 0.1].into_iter());
        trail.push(0.5, Change::Unclip(0), [-0.4, 0.1].into_iter());
        assert_eq!(trail.state_at(0), (vec![], vec![]));
        assert_eq!(trail.state_at(2), (vec![(1, 1.0)], vec![(0, -1.0)]));
        assert_eq!(trail.state_at(4), (vec![(2, -1.0)], vec![(0, -1.0)]));
        assert_eq!(trail.state_at(5), (vec![(2, -1.0)], vec![]));
    }

    #[test]
    fn the_resume_point_lies_after_every_crossing_and_before_the_next_breakpoint() {
        let mut trail = Trail::default();
        // n = 1 and a new unit column [1], so its correlation is the residual: within the
        // bound at λ = 1.0 and 0.8, above it at 0.6 (0.7 > 0.6).
        trail.start(&[0], 1.0, [1.0].into_iter());
        trail.push(0.8, Change::Enter(0, 1.0), [0.8].into_iter());
        trail.push(0.6, Change::Start, [0.7].into_iter());
        trail.push(0.4, Change::Start, [0.65].into_iter());
        let point = trail
            .resume_point(&[0, 5], &[1.0], &[1.0])
            .expect("a resume point");
        assert_eq!(point.index, 1);
        // Its slack λ − c is 0 at 0.8, so the crossing is the segment's start.
        assert!(point.lambda <= 0.8 && point.lambda > 0.6, "{point:?}");
        // A column violating at the start gives no resume point.
        assert_eq!(trail.resume_point(&[0, 5], &[2.0], &[1.0]), None);
        // Candidates that are not an extension of the recorded ones give none either.
        assert_eq!(trail.resume_point(&[3, 5], &[1.0], &[1.0]), None);
    }
}
