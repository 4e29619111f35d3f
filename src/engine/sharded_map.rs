//! [`ShardedMap`]: a map split into consecutive shards, each a [`Dictionary`] that answers for
//! its own columns and keeps its own round state ([`ShardRounds`]), merged as
//! [`MapAccess`] asks: the model of a map spread over processes or machines.

use super::certificate::correlate;
use super::map_access::{merge_top, select_top, MapAccess, RoundCorrelations, TopCorrelations};
use super::screen::ShardRounds;
use super::{Dictionary, Normalization};
use std::borrow::Cow;
use std::cell::RefCell;

/// A map split into consecutive shards, each a [`Dictionary`] that answers for its own
/// columns: the model of a map spread over processes or machines.
#[derive(Debug, Clone, Default)]
pub struct ShardedMap {
    shards: Vec<Dictionary>,
    starts: Vec<usize>,
    rows: usize,
    norms: Option<Vec<f64>>,
    errors: Vec<f64>,
    /// Each shard's state between the rounds of a solve (a remote shard keeps its own).
    rounds: RefCell<Vec<ShardRounds>>,
}

impl ShardedMap {
    /// Splits `dictionary` into `count` shards of (nearly) equal size.
    pub fn split(dictionary: &Dictionary, count: usize) -> ShardedMap {
        let (n, m) = (dictionary.rows(), dictionary.cols());
        let count = count.max(1);
        let mut shards = Vec::with_capacity(count);
        let mut starts = Vec::with_capacity(count);
        for s in 0..count {
            let (lo, hi) = (s * m / count, (s + 1) * m / count);
            let data = &dictionary.as_slice()[lo * n..hi * n];
            // The columns are already admitted: copy them bit for bit.
            let shard = Dictionary::from_col_major(n, hi - lo, data, Normalization::AsGiven)
                .expect("columns of a valid dictionary are valid");
            starts.push(lo);
            shards.push(shard);
        }
        // What the screen reads per column, gathered once (a remote shard would send it).
        let norms = dictionary.column_norms().map(<[f64]>::to_vec);
        let errors = shards
            .iter()
            .flat_map(|s| s.single_errors())
            .copied()
            .collect();
        ShardedMap {
            shards,
            starts,
            rows: n,
            norms,
            errors,
            rounds: RefCell::new(vec![ShardRounds::default(); count]),
        }
    }

    fn locate(&self, j: usize) -> (usize, usize) {
        let s = self.starts.partition_point(|&start| start <= j) - 1;
        (s, j - self.starts[s])
    }
}

impl MapAccess for ShardedMap {
    fn rows(&self) -> usize {
        self.rows
    }

    fn cols(&self) -> usize {
        self.shards.iter().map(|s| s.cols()).sum()
    }

    fn column(&self, j: usize) -> Cow<'_, [f64]> {
        let (s, local) = self.locate(j);
        Cow::Borrowed(self.shards[s].column(local))
    }

    fn column_norms(&self) -> Option<&[f64]> {
        self.norms.as_deref()
    }

    fn correlate_all(&self, v: &[f64], out: &mut [f64]) {
        for (shard, &start) in self.shards.iter().zip(&self.starts) {
            correlate(shard, v, &mut out[start..start + shard.cols()]);
        }
    }

    fn screen_all(&self, v: &[f64], out: &mut [f64]) {
        for (shard, &start) in self.shards.iter().zip(&self.starts) {
            shard.correlate_single(v, &mut out[start..start + shard.cols()]);
        }
    }

    fn screen_errors(&self) -> Option<&[f64]> {
        Some(&self.errors)
    }

    fn screened_top(&self, v: &[f64], k: usize) -> Option<TopCorrelations> {
        let parts = self.shards.iter().zip(&self.starts).map(|(shard, &start)| {
            let mut local = vec![0.0; shard.cols()];
            shard.correlate_single(v, &mut local);
            select_top(&local, k, start)
        });
        Some(merge_top(parts.collect::<Vec<_>>(), k))
    }

    fn round_correlations(
        &self,
        r: &[f64],
        lambda: f64,
        exact: &[usize],
        first: bool,
    ) -> Option<RoundCorrelations> {
        let mut rounds = self.rounds.borrow_mut();
        let mut answer = RoundCorrelations::default();
        for (s, (shard, state)) in self.shards.iter().zip(rounds.iter_mut()).enumerate() {
            let start = self.starts[s];
            let local: Vec<usize> = (exact.iter())
                .filter(|&&j| self.locate(j).0 == s)
                .map(|&j| j - start)
                .collect();
            let part = state.round(shard, r, lambda, &local, first);
            answer
                .exact
                .extend(part.exact.iter().map(|&(j, c)| (j + start, c)));
            answer.rest_max = answer.rest_max.max(part.rest_max);
            answer.full |= part.full;
        }
        Some(answer)
    }

    fn top_correlations(&self, v: &[f64], k: usize) -> TopCorrelations {
        // Each shard answers alone (in a real deployment: in parallel, remotely).
        let parts = self.shards.iter().zip(&self.starts).map(|(shard, &start)| {
            let mut local = vec![0.0; shard.cols()];
            correlate(shard, v, &mut local);
            select_top(&local, k, start)
        });
        merge_top(parts.collect::<Vec<_>>(), k)
    }
}
