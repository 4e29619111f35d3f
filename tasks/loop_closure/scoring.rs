//! The sequence score: each frame's evidence, dilated by one column of slack, summed along the
//! lines through (i, j) of the searched slopes over the last K (and L) frames.

use super::{FrameAnswer, LoopDetector, LoopRecord, Method, Slack};

impl LoopDetector {
    /// Adds a frame's answer to the evidence history and picks its hypothesis.
    pub(super) fn score(&mut self, answer: FrameAnswer) -> LoopRecord {
        let FrameAnswer {
            mut record,
            similarity,
            evidence,
            coefficients,
        } = answer;
        // The run's null is read in played order, whatever order the frames were solved in.
        record.tau = self.null.tau(&self.settings);
        record.threshold = record.tau;
        self.set_lengths(record.camera_step);
        self.similarity = similarity;
        self.coefficients = coefficients;
        self.history.push_back(evidence);
        self.explained.push_back(match self.settings.method {
            Method::L1 => 1.0 - record.innovation_share,
            Method::Nn => 1.0,
        });
        while self.history.len() > self.kept() {
            self.history.pop_front();
        }
        // The dilated rows follow the history's newest rows; the oldest retiring one is reused.
        let mut spare = Vec::new();
        while self.dilated.len() >= self.history.len() {
            match self.dilated.pop_front() {
                Some(row) => spare = row,
                None => break,
            }
        }
        if let Some(newest) = self.history.back() {
            dilate(newest, self.settings.slack, &mut spare);
            self.dilated.push_back(spare);
        }
        while self.explained.len() > self.depth_cap() {
            self.explained.pop_front();
        }
        if record.dictionary_size > 0 {
            self.choose_hypothesis(&mut record);
        } else {
            self.extend_chain(None, None, record.recent_past);
        }
        record
    }

    /// Sequence scores `S(i, j)` of every column j into `scores`: the mean over the last K
    /// frames of the evidence (dilated by one frame of slack) along the best line of the
    /// searched slopes, the better of the searched lengths.
    pub(super) fn sequence_scores(
        &self,
        columns: usize,
        totals: &mut Vec<f64>,
        scores: &mut Vec<f64>,
    ) {
        scores.clear();
        scores.resize(columns, 0.0);
        totals.clear();
        totals.resize(columns, 0.0);
        let rows = self.dilated.len();
        for &slope in &self.slopes {
            totals.fill(0.0);
            for k in 0..self.depth() {
                // A run younger than a length sums the frames it has, over the full length.
                if let Some(length) = self.lengths.iter().find(|&&l| l == k) {
                    let length = *length as f64;
                    for (out, total) in scores.iter_mut().zip(totals.iter()) {
                        *out = out.max(total / length);
                    }
                }
                let Some(evidence) = rows.checked_sub(k + 1).map(|r| &self.dilated[r]) else {
                    continue;
                };
                add_along_line(totals, evidence, slope, k as isize);
            }
            let length = self.depth() as f64;
            for (out, total) in scores.iter_mut().zip(totals.iter()) {
                *out = out.max(total / length);
            }
        }
    }

    /// The sequence score of column j over the last `length` frames with the `max` slack (the
    /// best of the ±1 columns at each point of the line), over the searched slopes.
    pub(super) fn line_max(&self, j: usize, length: usize) -> f64 {
        let k_max = length as f64;
        let mut best = 0.0f64;
        for &slope in &self.slopes {
            let mut total = 0.0;
            for (k, evidence) in self.history.iter().rev().take(length).enumerate() {
                let c = j as isize + (0.5 - slope * k as f64).floor() as isize;
                if c < 0 || c as usize >= evidence.len() {
                    continue;
                }
                let c = c as usize;
                let near = &evidence[c.saturating_sub(1)..=(c + 1).min(evidence.len() - 1)];
                total += match self.settings.slack {
                    Slack::Max | Slack::PlaceRank => near.iter().copied().fold(0.0, f64::max),
                    Slack::Place => near.iter().sum::<f64>() / 3.0,
                };
            }
            best = best.max(total / k_max);
        }
        best
    }
}

/// The slopes searched by the sequence score, forward then (if `backward`) backward:
/// geometric steps of at most 2^(1/4) between `1/top` and `top` (1 alone when `top` is 1).
pub(crate) fn slopes(top: f64, backward: bool) -> Vec<f64> {
    let mut forward = vec![1.0];
    if top > 1.0 {
        let steps = (4.0 * top.log2()).ceil() as i32;
        forward = (-steps..=steps)
            .map(|s| top.powf(f64::from(s) / f64::from(steps)))
            .collect();
    }
    let mut all = forward.clone();
    if backward {
        all.extend(forward.iter().map(|v| -v));
    }
    all
}

/// The slopes of a line of `k` queries centred on the query, up to `top`: geometric steps of
/// ratio at most 1 + 4/k (never coarser than [`slopes`]' 2^(1/4)), so that a pace between two
/// of them drifts at most one column from the nearer over either half of the line; the unit
/// slope alone when `top` is 1 or the line is one query.
pub(crate) fn centred_slopes(top: f64, k: usize) -> Vec<f64> {
    if top <= 1.0 || k <= 1 {
        return vec![1.0];
    }
    let ratio = (1.0 + 4.0 / k as f64).min(2f64.powf(0.25));
    // The tolerance keeps a top that is itself one step (ln 1.1 / ln 1.1 = 1 + 1e-16) one step.
    let steps = (top.ln() / ratio.ln() - 1e-9).ceil().max(1.0) as i32;
    (-steps..=steps)
        .map(|s| top.powf(f64::from(s) / f64::from(steps)))
        .collect()
}

/// Adds to each column j's total the evidence of frame k back (k < 0: −k ahead) on the line of
/// `slope` through j: column round(j − slope·k), that is j + ⌊0.5 − slope·k⌋ (rounding half
/// away from zero for j ≥ slope·k), one shifted slice per frame instead of a rounding per entry.
pub(crate) fn add_along_line(totals: &mut [f64], evidence: &[f64], slope: f64, k: isize) {
    let columns = totals.len();
    let offset = (0.5 - slope * k as f64).floor() as isize;
    let first = (-offset).max(0) as usize;
    let last = (evidence.len() as isize - offset).clamp(0, columns as isize) as usize;
    if first < last {
        let from = (first as isize + offset) as usize;
        let source = &evidence[from..from + (last - first)];
        for (total, v) in totals[first..last].iter_mut().zip(source) {
            *total += v;
        }
    }
}

/// `evidence` dilated by one column of slack into `out`: the maximum (or, for
/// [`Slack::Place`], a third of the sum) of the columns within ±1.
pub(crate) fn dilate(evidence: &[f64], slack: Slack, out: &mut Vec<f64>) {
    out.clear();
    out.extend((0..evidence.len()).map(|c| {
        let lo = c.saturating_sub(1);
        let hi = (c + 1).min(evidence.len() - 1);
        let near = evidence[lo..=hi].iter().copied();
        match slack {
            Slack::Max => near.fold(0.0, f64::max),
            Slack::Place | Slack::PlaceRank => near.sum::<f64>() / 3.0,
        }
    }));
}

/// Fills `order` with the indices `0..len` of the `k` largest keys, best first (`len > 0`).
pub(super) fn top_into<K: PartialOrd>(
    order: &mut Vec<usize>,
    len: usize,
    k: usize,
    key: impl Fn(usize) -> K,
) {
    order.clear();
    order.extend(0..len);
    let keep = k.clamp(1, len);
    let cmp = |p: &usize, q: &usize| {
        key(*q)
            .partial_cmp(&key(*p))
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    order.select_nth_unstable_by(keep - 1, cmp);
    order.truncate(keep);
    order.sort_by(cmp);
}
