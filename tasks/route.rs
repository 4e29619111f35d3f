//! Is a query set a route along the reference? `match` sums the evidence of K consecutive
//! queries only when their order carries motion; this module decides that from each query's
//! top-1 reference alone.
//!
//! With `t_q` the top-1 reference of query q (cosine nearest neighbour), a *forward step* is a
//! consecutive pair with `1 ≤ t_{q+1} − t_q ≤ d` (d: [`step_reach`], the farthest a step of the
//! slopes the sequence score searches can carry, with room for one frame of matching noise).
//! Under the null hypothesis the query order is a uniformly random permutation, so each
//! consecutive pair is a random ordered pair of distinct queries and the chance of a forward
//! step is exactly `p₀ = F / (Q(Q − 1))`, with F the ordered pairs (i, j) of all Q queries with
//! `1 ≤ t_j − t_i ≤ d`. This null reads the top-1 indices themselves, so references that
//! attract many queries (hubs) and a camera that never moves (every step 0) raise no false
//! route; for uniform top-1 indices `p₀ ≈ d/M`. The set is a route when the one-sided binomial
//! tail `P(Bin(Q − 1, p₀) ≥ S)` of the S forward steps seen is below α ([`ROUTE_ALPHA`]).
//! Steps count forwards only because `match` searches forward slopes only: a route walked
//! backwards gains nothing from the sequence score and is judged single image. The test also
//! reads the route's *pace* — reference frames per query — which the sequence score's slopes
//! must follow (`max_slope`): a report, naming the slope that follows it
//! ([`pace_slope`]); it decides nothing.

use super::loop_closure::MAX_SLOPE;
use rayon::prelude::*;
use serde::Serialize;

/// The significance level of the route test: the query order is a route when chance would
/// give as many forward steps with probability below this.
pub const ROUTE_ALPHA: f64 = 1e-3;

/// Queries apart over which the pace is read (40: it resolves 0.025 reference frames a query).
pub const PACE_SPAN: usize = 40;

/// Why a route test could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    /// The largest slope is not a finite number of at least 1.
    #[error("max_slope {0}: must be finite and at least 1")]
    Slope(f64),
    /// A top-1 index names no reference.
    #[error("top-1 reference {index} of query {query} is outside the {references} references")]
    IndexOutOfRange {
        /// The query.
        query: usize,
        /// Its top-1 index.
        index: usize,
        /// The number of references M.
        references: usize,
    },
}

/// The outcome of [`route_test`] with the statistics it rests on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RouteTest {
    /// Whether the query order progresses along the reference (p_value < alpha).
    pub route: bool,
    /// Consecutive query pairs whose top-1 references step 1..=reach forward (S).
    pub steps_within: usize,
    /// Consecutive query pairs (Q − 1).
    pub pairs: usize,
    /// The largest forward step counted (d).
    pub reach: usize,
    /// The chance p₀ of a forward step under a random query order.
    pub chance: f64,
    /// One-sided binomial tail P(Bin(pairs, chance) ≥ steps_within).
    pub p_value: f64,
    /// The significance level the decision used.
    pub alpha: f64,
    /// Reference frames a query moves, the median of `(t_{q+40} − t_q)/40` over the queries
    /// whose top-1 moves forward by at most 40·d in 40 queries (`None` with fewer than 40
    /// such queries): 1 when query and reference keep the same pace.
    pub pace: Option<f64>,
    /// The pace read as [`RouteTest::pace`] but over moves of up to 80·d, when that one could
    /// not be read: a route near or past the pace the searched slopes carry. Only the pace hint
    /// reads it; K never does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fast_pace: Option<f64>,
}

/// The step reach d for a largest slope S: ⌈2·S⌉, at least 2 (one frame of slope plus one of
/// matching noise at the unit slope).
pub fn step_reach(max_slope: f64) -> usize {
    let reach = (2.0 * max_slope).ceil();
    if reach.is_finite() && reach > 2.0 {
        reach as usize
    } else {
        2
    }
}

/// Tests whether the queries, in their order, progress along `references` reference frames,
/// given each query's top-1 reference index (see the module docs for the statistic).
pub fn route_test(
    top1: &[usize],
    references: usize,
    reach: usize,
    alpha: f64,
) -> Result<RouteTest, RouteError> {
    if let Some((query, &index)) = top1.iter().enumerate().find(|(_, &t)| t >= references) {
        return Err(RouteError::IndexOutOfRange {
            query,
            index,
            references,
        });
    }
    let queries = top1.len();
    let pairs = queries.saturating_sub(1);
    let forward = |a: usize, b: usize| b > a && b - a <= reach;
    let steps_within = top1.windows(2).filter(|w| forward(w[0], w[1])).count();
    // counts[a]: queries whose top-1 is a; prefix sums give each a's forward partners.
    let mut counts = vec![0usize; references];
    for &t in top1 {
        counts[t] += 1;
    }
    let mut prefix = vec![0usize; references + 1];
    for (a, &c) in counts.iter().enumerate() {
        prefix[a + 1] = prefix[a] + c;
    }
    let ordered: f64 = (0..references)
        .filter(|&a| counts[a] > 0)
        .map(|a| {
            let partners = prefix[(a + reach + 1).min(references)] - prefix[a + 1];
            counts[a] as f64 * partners as f64
        })
        .sum();
    let chance = if queries >= 2 {
        ordered / (queries as f64 * (queries - 1) as f64)
    } else {
        0.0
    };
    let p_value = binomial_tail(pairs, steps_within, chance);
    let read = pace(top1, reach);
    Ok(RouteTest {
        route: p_value < alpha,
        steps_within,
        pairs,
        reach,
        chance,
        p_value,
        alpha,
        pace: read,
        fast_pace: read.map_or_else(|| pace(top1, 2 * reach), |_| None),
    })
}

/// `--sequence auto`'s K for queries whose cosine top-1 references are `top1`, with the route
/// test at the reach of `max_slope`'s slopes: `on_route` (the caller's K, [`MATCH_SEQUENCE`](super::loop_closure::MATCH_SEQUENCE) or
/// [`MATCH_SEQUENCE_TRAILING`](super::loop_closure::MATCH_SEQUENCE_TRAILING)) on a route, else 1 (K read from the pace was adopted and then
/// withdrawn: docs/decisions/24-match-sequence-pace.md).
pub fn auto_length(
    top1: &[usize],
    references: usize,
    max_slope: f64,
    on_route: usize,
) -> Result<(usize, RouteTest), RouteError> {
    if !(max_slope.is_finite() && max_slope >= 1.0) {
        return Err(RouteError::Slope(max_slope));
    }
    let test = route_test(top1, references, step_reach(max_slope), ROUTE_ALPHA)?;
    Ok((if test.route { on_route.max(1) } else { 1 }, test))
}

/// The route's pace ([`RouteTest::pace`], else [`RouteTest::fast_pace`]) and the largest slope
/// that follows it, when a line of `k` queries at the pace drifts more than two reference
/// frames from the searched slopes (max(pace, 1/pace) > `max_slope` + 2/k; at K 20 and slope 1,
/// 10 % beyond) and the slope (max(pace, 1/pace) rounded up to 0.05, at most [`MAX_SLOPE`]) is
/// beyond `max_slope`; `None` off a route, with no pace, or when the searched slopes follow it
/// (at such a pace the unit slope mostly costs precision: docs/decisions/24-match-slope-pace.md).
pub fn pace_slope(test: &RouteTest, max_slope: f64, k: usize) -> Option<(f64, f64)> {
    let pace = test.pace.or(test.fast_pace).filter(|_| test.route)?;
    let needed = pace.max(1.0 / pace);
    let slope = ((needed * 20.0).ceil() / 20.0).min(MAX_SLOPE);
    (needed > max_slope + 2.0 / k.max(1) as f64 && slope > max_slope).then_some((pace, slope))
}

/// The route's pace ([`RouteTest::pace`]) over moves of up to `PACE_SPAN · reach`.
fn pace(top1: &[usize], reach: usize) -> Option<f64> {
    let mut moves: Vec<f64> = top1
        .windows(PACE_SPAN + 1)
        .filter_map(|w| {
            let moved = w[PACE_SPAN].checked_sub(w[0])?;
            (moved > 0 && moved <= PACE_SPAN * reach).then(|| moved as f64 / PACE_SPAN as f64)
        })
        .collect();
    if moves.len() < PACE_SPAN {
        return None;
    }
    moves.sort_by(f64::total_cmp);
    Some(moves[moves.len() / 2])
}

/// P(X ≥ k) for X ~ Bin(n, p), summed in log space (exact to rounding for any n).
pub fn binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n || p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let (ln_p, ln_q) = (p.ln(), (-p).ln_1p());
    // ln C(n, k) by its product, then each next term by the ratio of consecutive terms.
    let mut term = (1..=k)
        .map(|i| ((n - k + i) as f64 / i as f64).ln())
        .sum::<f64>()
        + k as f64 * ln_p
        + (n - k) as f64 * ln_q;
    let mut logs = Vec::with_capacity(n - k + 1);
    for j in k..=n {
        logs.push(term);
        term += ((n - j) as f64 / (j + 1) as f64).ln() + ln_p - ln_q;
    }
    let top = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let tail = top.exp() * logs.iter().map(|l| (l - top).exp()).sum::<f64>();
    tail.min(1.0)
}

/// Queries scored together against each group of reference columns: every column is read
/// once per group of this many queries while its values stay in cache.
const QUERY_GROUP: usize = 64;
/// Queries per vector of sums (one `f64` lane each).
const LANES: usize = 4;

/// Each query's reference of largest cosine (the first on ties); `None` for an all-zero or
/// non-finite query. Zero reference columns are never chosen. Every cosine is summed in index
/// order, exactly as one query against one column at a time would be, but four columns and
/// four queries per pass, so the products run in vector lanes instead of one dependent chain.
pub fn nearest_references(references: &[Vec<f64>], queries: &[Vec<f64>]) -> Vec<Option<usize>> {
    let columns: Vec<Option<Vec<f64>>> = references.par_iter().map(|v| unit(v)).collect();
    let units: Vec<Option<Vec<f64>>> = queries.par_iter().map(|v| unit(v)).collect();
    let n = queries.first().map_or(0, Vec::len);
    let listed: Vec<(usize, &[f64])> = (columns.iter().enumerate())
        .filter_map(|(j, c)| c.as_deref().map(|c| (j, c)))
        .collect();
    let same_length =
        listed.iter().all(|(_, c)| c.len() == n) && units.iter().flatten().all(|q| q.len() == n);
    if !same_length {
        return nearest_plain(&columns, &units);
    }
    units
        .par_chunks(QUERY_GROUP)
        .flat_map_iter(|group| nearest_in_group(&listed, group, n))
        .collect()
}

/// `v / ‖v‖₂`, or `None` for a zero or non-finite norm.
fn unit(v: &[f64]) -> Option<Vec<f64>> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| v.iter().map(|x| x / norm).collect())
}

/// The straightforward search: each unit query against each unit column in turn.
fn nearest_plain(columns: &[Option<Vec<f64>>], units: &[Option<Vec<f64>>]) -> Vec<Option<usize>> {
    (units.par_iter())
        .map(|q| {
            let q = q.as_ref()?;
            let mut best = Best::default();
            for (j, column) in columns.iter().enumerate() {
                let Some(column) = column else { continue };
                best.offer(j, column.iter().zip(q).map(|(a, b)| a * b).sum());
            }
            best.index()
        })
        .collect()
}

/// The largest cosine offered so far and its column (the first on ties).
#[derive(Default, Clone, Copy)]
struct Best(Option<(usize, f64)>);

impl Best {
    fn offer(&mut self, j: usize, cosine: f64) {
        if self.0.is_none_or(|(_, c)| cosine > c) {
            self.0 = Some((j, cosine));
        }
    }

    fn index(self) -> Option<usize> {
        self.0.map(|(j, _)| j)
    }
}

/// [`nearest_references`] for one group of unit queries (each of length `n`) against the
/// listed unit columns `(j, a_j)`, in increasing j.
fn nearest_in_group(
    listed: &[(usize, &[f64])],
    group: &[Option<Vec<f64>>],
    n: usize,
) -> Vec<Option<usize>> {
    let present: Vec<usize> = (0..group.len()).filter(|&q| group[q].is_some()).collect();
    // Each tile of up to four queries stored interleaved: value i of every query together.
    let tiles: Vec<Vec<[f64; LANES]>> = present
        .chunks(LANES)
        .map(|tile| {
            (0..n)
                .map(|i| {
                    let mut lanes = [0.0; LANES];
                    for (lane, &q) in lanes.iter_mut().zip(tile) {
                        *lane = group[q].as_ref().map_or(0.0, |v| v[i]);
                    }
                    lanes
                })
                .collect()
        })
        .collect();
    let mut best = vec![Best::default(); present.len()];
    let mut quads = listed.chunks_exact(4);
    for quad in &mut quads {
        let quad = [quad[0], quad[1], quad[2], quad[3]];
        for (t, tile) in tiles.iter().enumerate() {
            let sums = tile_cosines(quad.map(|(_, c)| c), tile);
            offer_tile(&mut best[t * LANES..], &quad, &sums);
        }
    }
    for &column in quads.remainder() {
        for (t, tile) in tiles.iter().enumerate() {
            let sums = tile_cosines([column.1], tile);
            offer_tile(&mut best[t * LANES..], &[column], &sums);
        }
    }
    let mut answers = vec![None; group.len()];
    for (&q, b) in present.iter().zip(best) {
        answers[q] = b.index();
    }
    answers
}

/// Offers each query of a tile (its slots of `best`) the tile's columns in order.
fn offer_tile<const C: usize>(
    best: &mut [Best],
    columns: &[(usize, &[f64]); C],
    sums: &[[f64; LANES]; C],
) {
    for ((j, _), lanes) in columns.iter().zip(sums) {
        for (b, &cosine) in best.iter_mut().zip(lanes) {
            b.offer(*j, cosine);
        }
    }
}

/// `sums[c][k] = Σᵢ columns[c][i]·tile[i][k]`, each sum in increasing i from −0 (as
/// `Iterator::sum` adds), compiled for AVX2 when the CPU has it.
fn tile_cosines<const C: usize>(columns: [&[f64]; C], tile: &[[f64; LANES]]) -> [[f64; LANES]; C] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU was just checked to support the feature the function enables.
            return unsafe { tile_cosines_avx2(columns, tile) };
        }
    }
    tile_cosines_body(columns, tile)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tile_cosines_avx2<const C: usize>(
    columns: [&[f64]; C],
    tile: &[[f64; LANES]],
) -> [[f64; LANES]; C] {
    tile_cosines_body(columns, tile)
}

/// The body of [`tile_cosines`]: separate multiplies and adds (never fused), lane by lane.
#[inline(always)]
fn tile_cosines_body<const C: usize>(
    columns: [&[f64]; C],
    tile: &[[f64; LANES]],
) -> [[f64; LANES]; C] {
    let columns = columns.map(|c| &c[..tile.len()]);
    let mut sums = [[-0.0; LANES]; C];
    for (i, q) in tile.iter().enumerate() {
        for (sum, column) in sums.iter_mut().zip(&columns) {
            let a = column[i];
            for (s, &qk) in sum.iter_mut().zip(q) {
                *s += a * qk;
            }
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::loop_closure::MATCH_SEQUENCE;

    /// A seeded Fisher–Yates shuffle of 0..n (xorshift; no dependency).
    fn shuffled(n: usize, seed: u64) -> Vec<usize> {
        let mut state = seed.max(1);
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut v: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            v.swap(i, (next() % (i as u64 + 1)) as usize);
        }
        v
    }

    #[test]
    fn a_route_is_a_route() {
        let top1: Vec<usize> = (0..200).collect();
        let test = route_test(&top1, 200, 2, ROUTE_ALPHA).unwrap();
        assert!(test.route, "{test:?}");
        assert_eq!((test.steps_within, test.pairs), (199, 199));
        assert!(test.p_value < 1e-100, "{test:?}");
    }

    #[test]
    fn the_pace_is_the_reference_frames_a_query_moves() {
        let aligned: Vec<usize> = (0..200).collect();
        let test = route_test(&aligned, 200, 2, ROUTE_ALPHA).unwrap();
        assert_eq!(test.pace, Some(1.0));
        // A query 4/3 as fast as the reference, half of its answers elsewhere.
        let fast: Vec<usize> = (0..300)
            .map(|q| match q % 2 {
                0 => q * 4 / 3,
                _ => (q * 7919) % 400,
            })
            .collect();
        let pace = route_test(&fast, 400, 3, ROUTE_ALPHA)
            .unwrap()
            .pace
            .unwrap();
        assert!((pace - 4.0 / 3.0).abs() <= 0.05, "pace {pace}");
        let still = vec![5; 100];
        assert_eq!(route_test(&still, 200, 2, ROUTE_ALPHA).unwrap().pace, None);
    }

    fn with_pace(route: bool, pace: Option<f64>) -> RouteTest {
        let mut test = route_test(&(0..200).collect::<Vec<_>>(), 200, 2, ROUTE_ALPHA).unwrap();
        test.route = route;
        test.pace = pace;
        test
    }

    #[test]
    fn a_short_route_at_twice_the_pace_is_hinted_from_the_fast_pace_and_keeps_k() {
        // 100 queries at pace 2.05: every move over 40 queries (82) lies beyond 40·d.
        let top1: Vec<usize> = (0..100).map(|q| q * 41 / 20).collect();
        let test = route_test(&top1, 210, 2, ROUTE_ALPHA).unwrap();
        assert!(test.route && test.pace.is_none(), "{test:?}");
        let fast = test.fast_pace.expect("the fast pace");
        assert!((fast - 2.05).abs() <= 0.03, "{test:?}");
        assert_eq!(pace_slope(&test, 1.0, 20), Some((fast, 2.05)));
        assert_eq!(
            auto_length(&top1, 210, 1.0, MATCH_SEQUENCE).unwrap().0,
            MATCH_SEQUENCE
        );
        let aligned = route_test(&(0..200).collect::<Vec<_>>(), 200, 2, ROUTE_ALPHA).unwrap();
        assert_eq!((aligned.pace, aligned.fast_pace), (Some(1.0), None));
    }

    #[test]
    fn auto_refuses_a_slope_it_cannot_search_and_the_hint_stays_within_the_settings() {
        let top1: Vec<usize> = (0..200).collect();
        for bad in [f64::INFINITY, f64::NAN, 0.5] {
            let refused = matches!(
                auto_length(&top1, 200, bad, MATCH_SEQUENCE),
                Err(RouteError::Slope(_))
            );
            assert!(refused, "max_slope {bad}");
        }
        assert_eq!(
            auto_length(&top1, 200, 1.0, MATCH_SEQUENCE).unwrap().0,
            MATCH_SEQUENCE
        );
        assert_eq!(
            auto_length(&shuffled(200, 3), 200, 1.0, MATCH_SEQUENCE)
                .unwrap()
                .0,
            1
        );
        assert_eq!(
            pace_slope(&with_pace(true, Some(1.3)), 1.0, 20),
            Some((1.3, 1.3))
        );
        assert_eq!(pace_slope(&with_pace(true, Some(1.05)), 1.0, 20), None);
        assert_eq!(pace_slope(&with_pace(false, Some(1.3)), 1.0, 20), None);
        let beyond = with_pace(true, Some(12.0));
        assert_eq!(pace_slope(&beyond, 7.0, 20), Some((12.0, MAX_SLOPE)));
        assert_eq!(pace_slope(&beyond, MAX_SLOPE, 20), None);
        // A line of 40 over the slopes up to 1.1 follows paces up to 1.1 + 2/40.
        assert_eq!(pace_slope(&with_pace(true, Some(1.12)), 1.1, 40), None);
        assert_eq!(
            pace_slope(&with_pace(true, Some(1.2)), 1.1, 40),
            Some((1.2, 1.2))
        );
    }

    #[test]
    fn a_shuffled_route_is_not_for_any_seed() {
        for seed in 1..50 {
            let top1 = shuffled(200, seed);
            let test = route_test(&top1, 200, 2, ROUTE_ALPHA).unwrap();
            assert!(!test.route, "seed {seed}: {test:?}");
            // Uniform top-1 indices: the chance is about d/M.
            assert!((test.chance - 2.0 / 200.0).abs() < 1e-3, "{test:?}");
        }
    }

    #[test]
    fn a_noisy_route_with_half_its_answers_wrong_is_still_a_route() {
        let noise = shuffled(300, 7);
        let top1: Vec<usize> = (0..300)
            .map(|q| if noise[q] % 2 == 0 { q } else { noise[q] })
            .collect();
        let test = route_test(&top1, 300, 2, ROUTE_ALPHA).unwrap();
        assert!(test.route, "{test:?}");
    }

    #[test]
    fn hubs_raise_the_chance_so_a_shuffled_set_on_few_references_is_not_a_route() {
        // Shuffled queries that all land on references 10..=12: under a d/M chance (0.01) the
        // many forward steps would look like a route; the null read from the indices is ~1/3.
        let top1: Vec<usize> = shuffled(200, 3).iter().map(|v| 10 + v % 3).collect();
        let test = route_test(&top1, 200, 2, ROUTE_ALPHA).unwrap();
        assert!(!test.route, "{test:?}");
        assert!(test.chance > 0.2, "{test:?}");
    }

    #[test]
    fn a_camera_that_never_moves_or_walks_backwards_is_no_route() {
        let still = vec![42; 100];
        let test = route_test(&still, 200, 2, ROUTE_ALPHA).unwrap();
        assert!(!test.route && test.steps_within == 0, "{test:?}");
        let backwards: Vec<usize> = (0..200).rev().collect();
        assert!(!route_test(&backwards, 200, 2, ROUTE_ALPHA).unwrap().route);
    }

    #[test]
    fn too_few_queries_decide_nothing_and_bad_indices_are_named() {
        for top1 in [&[][..], &[3][..]] {
            let test = route_test(top1, 10, 2, ROUTE_ALPHA).unwrap();
            assert!(!test.route && test.pairs == 0 && test.p_value == 1.0);
        }
        assert_eq!(
            route_test(&[1, 10], 10, 2, ROUTE_ALPHA),
            Err(RouteError::IndexOutOfRange {
                query: 1,
                index: 10,
                references: 10
            })
        );
    }

    #[test]
    fn the_binomial_tail_matches_direct_sums() {
        let choose = |n: usize, k: usize| -> f64 {
            (0..k).map(|i| (n - i) as f64 / (i + 1) as f64).product()
        };
        for (n, p) in [(10, 0.3_f64), (25, 0.01), (40, 0.7)] {
            for k in 0..=n {
                let direct: f64 = (k..=n)
                    .map(|j| choose(n, j) * p.powi(j as i32) * (1.0 - p).powi((n - j) as i32))
                    .sum();
                let tail = binomial_tail(n, k, p);
                assert!(
                    (tail - direct).abs() <= 1e-12 + 1e-9 * direct,
                    "n {n} k {k} p {p}: {tail} vs {direct}"
                );
            }
        }
        assert_eq!(binomial_tail(5, 6, 0.5), 0.0);
        assert_eq!(binomial_tail(5, 1, 0.0), 0.0);
    }

    #[test]
    fn step_reach_follows_the_largest_slope() {
        assert_eq!(step_reach(1.0), 2);
        assert_eq!(step_reach(0.5), 2);
        assert_eq!(step_reach(1.6), 4);
    }

    #[test]
    fn nearest_references_are_the_largest_cosines() {
        let references = vec![
            vec![1.0, 0.0],
            vec![0.0, 0.0],
            vec![0.6, 0.8],
            vec![0.0, 1.0],
        ];
        let queries = vec![
            vec![2.0, 0.1],
            vec![0.1, 3.0],
            vec![0.0, 0.0],
            vec![-1.0, -1.0],
        ];
        assert_eq!(
            nearest_references(&references, &queries),
            vec![Some(0), Some(3), None, Some(0)]
        );
    }

    /// Seeded values in [-1, 1) (xorshift), with some repeated to make exact ties.
    fn values(count: usize, seed: u64) -> Vec<f64> {
        let mut state = seed.max(1);
        (0..count)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state % 2001) as f64 / 1000.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn tiled_cosines_are_the_plain_sums_bit_for_bit() {
        for n in [1, 5, 64, 1261] {
            let columns: Vec<Vec<f64>> = (0..4).map(|c| values(n, 3 + c)).collect();
            let queries: Vec<Vec<f64>> = (0..LANES).map(|k| values(n, 40 + k as u64)).collect();
            let tile: Vec<[f64; LANES]> = (0..n)
                .map(|i| std::array::from_fn(|k| queries[k][i]))
                .collect();
            let quad: [&[f64]; 4] = std::array::from_fn(|c| columns[c].as_slice());
            let sums = tile_cosines(quad, &tile);
            for (c, column) in columns.iter().enumerate() {
                for (k, query) in queries.iter().enumerate() {
                    let plain: f64 = column.iter().zip(query).map(|(a, b)| a * b).sum();
                    assert_eq!(sums[c][k].to_bits(), plain.to_bits(), "n {n} c {c} k {k}");
                }
            }
        }
    }

    #[test]
    fn tiled_nearest_references_are_the_plain_search() {
        for (m, q, n, seed) in [
            (2, 2, 3, 1),
            (7, 130, 9, 2),
            (131, 67, 48, 3),
            (300, 200, 33, 4),
        ] {
            let mut references: Vec<Vec<f64>> =
                (0..m).map(|j| values(n, seed * 1000 + j)).collect();
            // Zero columns, duplicated columns (exact ties) and a non-finite one.
            for j in (0..m as usize).step_by(5) {
                references[j] = vec![0.0; n];
            }
            for j in (3..m as usize).step_by(7) {
                references[j] = references[j - 2].clone();
            }
            if m > 10 {
                references[9][0] = f64::NAN;
            }
            let mut queries: Vec<Vec<f64>> = (0..q).map(|k| values(n, seed * 7000 + k)).collect();
            for k in (0..q as usize).step_by(11) {
                queries[k] = vec![0.0; n];
            }
            let columns: Vec<Option<Vec<f64>>> = references.iter().map(|v| unit(v)).collect();
            let units: Vec<Option<Vec<f64>>> = queries.iter().map(|v| unit(v)).collect();
            let plain = nearest_plain(&columns, &units);
            assert!(plain.iter().any(Option::is_some));
            assert_eq!(
                nearest_references(&references, &queries),
                plain,
                "m {m} q {q} n {n}"
            );
        }
    }

    #[test]
    fn ragged_descriptors_take_the_plain_search() {
        let references = vec![vec![1.0, 0.0, 0.0], vec![0.0, 1.0]];
        let queries = vec![vec![0.1, 2.0, 5.0], vec![3.0, 0.0]];
        assert_eq!(
            nearest_references(&references, &queries),
            vec![Some(1), Some(0)]
        );
    }
}
