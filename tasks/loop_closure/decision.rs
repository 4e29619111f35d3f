//! The hypothesis of each frame and whether it is accepted.

use super::null::RunNull;
use super::scoring::{add_along_line, top_into};
use super::{Decision, Hypotheses, LoopDetector, LoopRecord, Method, Score, Scratch, Slack};
use super::{CONSISTENCY_SLACK, SCORE_FLOOR};

impl LoopDetector {
    /// Picks the hypothesis and ranked candidates for the configured score.
    pub(super) fn choose_hypothesis(&mut self, record: &mut LoopRecord) {
        let columns = record.dictionary_size;
        let mut scratch = std::mem::take(&mut self.scratch);
        self.sequence_scores(columns, &mut scratch.totals, &mut scratch.scores);
        let all = &scratch.scores;
        let current = self.history.back().map(Vec::as_slice).unwrap_or(&[]);
        let hypotheses = self.settings.hypotheses;
        // No hypothesis inside the recent past: column j (frame first + j) must be more than
        // `recent` frames before this one.
        let (first, frame) = (self.first_frame, record.frame);
        let recent = record.recent_past;
        let past = |j: usize| recent.is_none_or(|w| first + j + w < frame);
        // Under `Supported`, only frames that the current frame itself gives evidence to are
        // hypotheses.
        let masked = |j: usize| match (hypotheses, current.get(j)) {
            _ if !past(j) => 0.0,
            (Hypotheses::All, _) => all[j],
            (Hypotheses::Supported, Some(&v)) if v > 0.0 => all[j],
            (Hypotheses::Supported, _) => 0.0,
        };
        record.scores.sequence = (0..columns).map(masked).fold(0.0, f64::max);
        let evidence = |j: usize| current.get(j).copied().unwrap_or(0.0);
        let sequence = self.settings.score == Score::Sequence;
        // Every column's score, for the margin's best outside the hypothesis's place.
        // Columns inside the recent past are no rivals (they can never be the hypothesis).
        let field = |j: usize| match (past(j), sequence) {
            (false, _) => 0.0,
            (true, true) => all[j],
            (true, false) => evidence(j),
        };
        let key = |j: usize| match sequence {
            true => masked(j),
            false if past(j) => evidence(j),
            false => 0.0,
        };
        let similarity = &self.similarity;
        let keys = &mut scratch.keys;
        keys.clear();
        keys.extend((0..columns).map(|j| (key(j), similarity[j])));
        let order = &mut scratch.order;
        top_into(order, columns, self.settings.keep_candidates, |j| keys[j]);
        let best = order[0];
        record.hypothesis = Some(self.first_frame + best);
        record.candidates = order.iter().map(|j| self.first_frame + j).collect();
        record.scores.cosine = similarity[best];
        record.score = record.scores.get(self.settings.score);
        // The largest τ the hypothesis passes τ's test at; the threshold on the score's scale.
        let tau = record.tau;
        let (limit, threshold) = match self.settings.decision {
            Decision::Margin => margin_limit(
                best,
                columns,
                record.score,
                tau,
                self.settings.margin_radius,
                &field,
                &past,
            ),
            Decision::Score | Decision::Explained | Decision::Concentrated => {
                let chance = self.chance(columns, &past);
                self.explained_limit(best, record.score, sequence, tau, chance)
            }
        };
        record.threshold = threshold;
        let gates = limit >= 0.0 && self.gates(record, best, sequence, &mut scratch);
        self.settle(record, gates.then_some(limit));
        self.scratch = scratch;
    }

    /// Sets the record's `tau_limit` from its own limit (`None` when a test that does not read
    /// τ refused it) and the chain's, and whether it is accepted: exactly `tau_limit ≥ τ` (the
    /// record's τ); the limit joins the run's null.
    fn settle(&mut self, record: &mut LoopRecord, own: Option<f64>) {
        // The chain lifts the explained family's limits, whose threshold is score·τ/limit.
        let chained = match self.settings.decision {
            Decision::Margin => None,
            _ => self.extend_chain(record.hypothesis, own, record.recent_past),
        };
        record.tau_limit = match (own, chained) {
            (Some(own), Some(chained)) if chained > own => {
                // The score's threshold at the lifted limit.
                if own > 0.0 {
                    record.threshold *= own / chained;
                }
                Some(chained)
            }
            (own, _) => own,
        };
        record.accepted = record.tau_limit.is_some_and(|t| t >= record.tau);
        if let Some(limit) = record.tau_limit.filter(|_| RunNull::active(&self.settings)) {
            self.null.push(limit);
        }
    }

    /// Extends the chain of hypotheses with this frame's (see [`super::chain`]) and returns
    /// the chained τ limit: the chain must span `chain_span` half-drops of the recent past
    /// (`recent / recent_span` frames, W under fixed exclusion), rounded up.
    pub(super) fn extend_chain(
        &mut self,
        hypothesis: Option<usize>,
        limit: Option<f64>,
        recent: Option<usize>,
    ) -> Option<f64> {
        let settings = &self.settings;
        let half_drops = |frames: usize| frames as f64 / settings.recent_span;
        let steps = (settings.chain_span * half_drops(recent.unwrap_or(settings.window))).ceil();
        let longest = settings.max_window.max(settings.window);
        let memory = (settings.chain_span * half_drops(longest)).ceil() as usize + 1;
        let bonus = settings.chain_bonus;
        self.chain
            .extend(hypothesis, limit, steps as usize, bonus, memory)
    }

    /// The tests that do not read τ: a hypothesis with a positive score; (but for the margin)
    /// a score of at least [`SCORE_FLOOR`] on a map that can support the decision; under
    /// `consistent`, the K frames before pointing one step back; under `concentrated`, the
    /// place share.
    fn gates(
        &self,
        record: &LoopRecord,
        best: usize,
        sequence: bool,
        scratch: &mut Scratch,
    ) -> bool {
        let columns = record.dictionary_size;
        let mut gates = record.hypothesis.is_some() && record.score > 0.0;
        if self.settings.decision != Decision::Margin {
            gates &= record.score >= SCORE_FLOOR && self.map_supports(columns);
        }
        if gates && self.settings.consistent && sequence {
            let (totals, scores) = (&mut scratch.totals, &mut scratch.scores);
            let previous =
                self.previous_hypothesis(columns, record.frame, record.recent_past, totals, scores);
            // One frame on, forwards or backwards, within the slack.
            gates = previous.is_some_and(|p| {
                (best + 1).abs_diff(p) <= CONSISTENCY_SLACK
                    || best.abs_diff(p + 1) <= CONSISTENCY_SLACK
            });
        }
        if gates
            && self.settings.decision == Decision::Concentrated
            && self.settings.method == Method::L1
        {
            gates = self.place_share(best, sequence) >= self.settings.place_share;
        }
        gates
    }

    /// The share c = w/m a line takes by chance among the m columns outside the recent past
    /// ([`super::LoopSettings::chance_width`] w; 0 when off or under the score decision).
    fn chance(&self, columns: usize, past: &impl Fn(usize) -> bool) -> f64 {
        let width = self.settings.chance_width;
        if width <= 0.0 || self.settings.decision == Decision::Score {
            return 0.0;
        }
        let m = (0..columns).filter(|&j| past(j)).count() as f64;
        if m > width {
            width / m
        } else {
            1.0
        }
    }

    /// The explained (and score, concentrated) decision's τ limit and threshold at `tau`:
    /// accepted when the test passes over any searched length, the best over the lengths L of
    /// M_L/ē_L, M_L the decision score of the hypothesis's line over L frames (the `max` slack
    /// for `place-rank`, else the score itself) and ē_L the mean explained share of those
    /// frames (1 under `score`); the threshold is the score scaled by τ over that ratio;
    /// read above `chance` (c): (r − c)/(1 − c).
    fn explained_limit(
        &self,
        best: usize,
        score: f64,
        sequence: bool,
        tau: f64,
        chance: f64,
    ) -> (f64, f64) {
        let lengths: &[usize] = match sequence {
            true => &self.lengths,
            false => &[1],
        };
        let place_rank = self.settings.slack == Slack::PlaceRank && sequence;
        let ratio = lengths
            .iter()
            .map(|&l| {
                let scale = match (sequence, lengths.len()) {
                    (true, n) if n > 1 => self.decision_scale_over(l),
                    _ => self.decision_scale(),
                };
                let line = match (place_rank, lengths.len() > 1) {
                    (true, _) | (false, true) => self.line_max(best, l),
                    (false, false) => score,
                };
                if scale > 0.0 {
                    line / scale
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max);
        // Above chance: r' = (r − c)/(1 − c) ≥ τ ⇔ r ≥ c + τ(1 − c).
        let above = match chance {
            c if c >= 1.0 => f64::NEG_INFINITY,
            c if c > 0.0 => (ratio - c) / (1.0 - c),
            _ => ratio,
        };
        match (ratio > 0.0, place_rank || lengths.len() > 1) {
            (true, _) if above == f64::NEG_INFINITY => (above, f64::INFINITY),
            (true, _) => (above, score * (chance + tau * (1.0 - chance)) / ratio),
            // A score of 0 against τ·ē itself.
            (false, false) => (f64::NEG_INFINITY, tau * self.decision_scale()),
            (false, true) => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }

    /// The column the K frames before this one point to: the best sequence score over the K
    /// frames ending one frame ago (under [`Hypotheses::Supported`], among the columns that
    /// frame gave evidence to; outside the recent past), `None` without one. Read from the
    /// stored evidence alone, so a restored detector answers the same.
    pub(super) fn previous_hypothesis(
        &self,
        columns: usize,
        frame: usize,
        recent: Option<usize>,
        totals: &mut Vec<f64>,
        scores: &mut Vec<f64>,
    ) -> Option<usize> {
        let rows = self.dilated.len();
        let length = self
            .lengths
            .first()
            .copied()
            .unwrap_or(self.settings.sequence);
        if rows < 2 {
            return None;
        }
        let previous = &self.history[self.history.len() - 2];
        scores.clear();
        scores.resize(columns, 0.0);
        for &slope in &self.slopes {
            totals.clear();
            totals.resize(columns, 0.0);
            for k in 0..length {
                let Some(evidence) = rows.checked_sub(k + 2).map(|r| &self.dilated[r]) else {
                    break;
                };
                add_along_line(totals, evidence, slope, k as isize);
            }
            for (out, total) in scores.iter_mut().zip(totals.iter()) {
                *out = out.max(*total);
            }
        }
        let first = self.first_frame;
        let eligible = |j: usize| {
            let past = recent.is_none_or(|w| first + j + w + 1 < frame);
            let supported = match self.settings.hypotheses {
                Hypotheses::All => true,
                Hypotheses::Supported => previous.get(j).is_some_and(|v| *v > 0.0),
            };
            past && supported
        };
        (0..columns)
            .filter(|&j| eligible(j) && scores[j] > 0.0)
            .max_by(|&p, &q| scores[p].total_cmp(&scores[q]))
    }

    /// Whether the map can support a decision: it holds at least as many columns as the longest
    /// line the score reads (L frames), and every one of those L frames was solved against a
    /// map (a line over frames that saw nothing is no line).
    pub(super) fn map_supports(&self, columns: usize) -> bool {
        let depth = self.depth();
        columns >= depth
            && self.history.len() >= depth
            && self.history.iter().rev().take(depth).all(|e| !e.is_empty())
    }

    /// [`Decision::Concentrated`]'s share: of the evidence the frames of column j's line give
    /// the map, the part within ±1 column of the line, for the length and slope whose line
    /// passes the test best (the frame itself when the score is not the sequence score).
    pub(super) fn place_share(&self, j: usize, sequence: bool) -> f64 {
        let lengths: &[usize] = if sequence { &self.lengths } else { &[1] };
        let mut top = f64::NEG_INFINITY;
        let mut share = 0.0;
        for &length in lengths {
            let scale = self.decision_scale_over(length);
            for &slope in &self.slopes {
                let (line, place) = self.line_place(j, length, slope);
                let ratio = if scale > 0.0 { line / scale } else { 0.0 };
                if ratio > top {
                    top = ratio;
                    share = place;
                }
            }
        }
        share
    }

    /// Column j's line of one slope over the last `length` frames: its score with the
    /// configured slack, and the share of those frames' evidence within ±1 column of it.
    pub(super) fn line_place(&self, j: usize, length: usize, slope: f64) -> (f64, f64) {
        let (mut total, mut place, mut mass) = (0.0, 0.0, 0.0);
        for (k, evidence) in self.history.iter().rev().take(length).enumerate() {
            mass += evidence.iter().sum::<f64>();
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
            place += near.iter().sum::<f64>();
        }
        let share = if mass > 0.0 { place / mass } else { 0.0 };
        (total / length as f64, share)
    }

    /// The factor ē that [`Decision::Explained`] scales τ by (1 under [`Decision::Score`]).
    pub(super) fn decision_scale(&self) -> f64 {
        match (self.settings.decision, self.settings.score) {
            (Decision::Score | Decision::Margin, _) | (_, Score::Coefficient) => 1.0,
            (Decision::Explained | Decision::Concentrated, Score::Explained) => {
                self.explained.back().copied().unwrap_or(1.0)
            }
            (Decision::Explained | Decision::Concentrated, Score::Sequence)
                if !self.explained.is_empty() =>
            {
                // The last L frames' shares (all of them but under the camera step).
                let n = self.depth().min(self.explained.len());
                let skip = self.explained.len() - n;
                self.explained.iter().skip(skip).sum::<f64>() / n as f64
            }
            (Decision::Explained | Decision::Concentrated, Score::Sequence) => 1.0,
        }
    }

    /// [`LoopDetector::decision_scale`] of the sequence score over the last `length` frames.
    pub(super) fn decision_scale_over(&self, length: usize) -> f64 {
        match self.settings.decision {
            Decision::Explained | Decision::Concentrated if !self.explained.is_empty() => {
                let n = length.min(self.explained.len());
                self.explained.iter().rev().take(n).sum::<f64>() / n as f64
            }
            _ => 1.0,
        }
    }
}

/// The margin decision's τ limit and threshold: `1 − (S₂ − μ)/(S − μ) ≥ τ` ⇔
/// `S ≥ μ + (S₂ − μ)/(1 − τ)`, S₂ the best `field` more than `radius` columns from `best` and μ
/// the mean `field` over the columns outside the recent past (`past`); a tie with the best
/// outside is no margin (flat scores have S = S₂ = μ).
fn margin_limit(
    best: usize,
    columns: usize,
    score: f64,
    tau: f64,
    radius: usize,
    field: &impl Fn(usize) -> f64,
    past: &impl Fn(usize) -> bool,
) -> (f64, f64) {
    let outside = (0..columns)
        .filter(|j| j.abs_diff(best) > radius)
        .map(field)
        .fold(0.0, f64::max);
    let eligible = (0..columns).filter(|&j| past(j)).count();
    let background = if eligible > 0 {
        (0..columns).map(field).sum::<f64>() / eligible as f64
    } else {
        0.0
    };
    let threshold = background + (outside - background) / (1.0 - tau).max(f64::EPSILON);
    let threshold = match tau > 0.0 {
        true => threshold.max(outside + outside.abs() * f64::EPSILON + f64::MIN_POSITIVE),
        false => threshold,
    };
    // Below the best outside it passes at no τ; level with it, only at τ = 0.
    let limit = match (score > outside, score > background) {
        (true, true) => (1.0 - (outside - background) / (score - background)).min(1.0),
        (true, false) => 1.0,
        (false, _) if score == outside => 0.0,
        (false, _) => f64::NEG_INFINITY,
    };
    (limit, threshold)
}
