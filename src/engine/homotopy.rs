//! The lasso (6) and BPDN (5) over `D = [A I]`: a LARS homotopy on a working set, certified
//! over the whole map.
//!
//! The solution path α(λ) is piecewise linear from `λ₀ = ‖Dᵀb‖∞` (α = 0) down to the target.
//! Only a few columns of A ever enter it, so the path is followed on a *working set* W: the
//! columns with the largest `|aⱼᵀb|` (sized by the strong rule `|aⱼᵀb| ≥ 2λ − λ₀`, within
//! bounds), the support of the previous solve and any warm-start guess (`SupportPath` does
//! the path, with the identity block out of the factorization). For the lasso the path runs
//! only a few breakpoints; from there an active-set jump (`engine::active_set`) reaches the
//! target λ in a few Newton iterations instead of one breakpoint per clipped row, and the path
//! finishes the job only when the jump gives up. Its exact solution is then
//! certified over all of A by one pass `c = Aᵀr`: every column must satisfy `|c_j| ≤ λ`. The
//! columns that do not are added to W and the path is run again. Each round costs one pass over
//! the map; the first correlations `Aᵀb` are one more pass unless the caller hands them in
//! ([`Problem::with_correlations`]). The pass count is reported in [`Solution::passes`]. Both
//! kinds of pass read the map's `f32` copy; the columns they cannot rule out, and the working
//! set, are then computed exactly, so every value the answer and its certificate use is `f64`.
//!
//! Guards: atoms or rows whose pivot is tiny are set aside (as scikit-learn does) and the path
//! is degenerate unless the certificate holds; a path that stops making progress (zero-length
//! steps) is degenerate after a bounded number of them; BPDN whose ε cannot be reached ends
//! [`Status::Infeasible`]. A lasso answer the certificate rejects (a degenerate path, or one
//! that ran out of steps) is finished by the polish (`engine::polish`: feature-sign steps on
//! the support, then Clarabel's QP on the working set): it ends [`Status::Solved`] when that
//! answer is certified over the whole map, and otherwise keeps [`Status::Degenerate`] or
//! [`Status::MaxIterations`], which then mean the coefficients are not an answer. Certified
//! answers never reach the polish, so they are exactly what the path gives. All workspaces
//! live in [`Homotopy`] and are reused across solves.

use super::active_set::{ActiveSet, JumpLimits};
use super::certificate::Certificate;
use super::clarabel::{lasso_on_columns, ClarabelSettings, QpAnswer};
use super::map_access::{select_top, MapAccess, TopCorrelations};
use super::path::{
    Candidates, PathEnd, PathLimits, PathOutcome, SupportPath, SupportSolution, Target,
};
use super::polish::{feature_sign, PolishLimits};
use super::rounds::{
    certify, checked_target, gathered_violators, guess_atoms, outside_violators, reached, residual,
    status_of, Polish, Prior, RoundAnswer, RoundCheck, RoundResult, RoundsState,
};
use super::screen::Screen;
pub use super::warm_start::{Atom, WarmStart};
use super::{EngineError, Formulation, Problem, Result, Solution, Solver, Status};
use std::collections::HashSet;
use std::time::Instant;

/// Settings of the homotopy solver.
#[derive(Debug, Clone, PartialEq)]
pub struct HomotopySettings {
    /// Upper bound on breakpoints of one path before giving up with [`Status::MaxIterations`].
    pub max_steps: usize,
    /// Consecutive zero-length steps after which the path stops as [`Status::Degenerate`].
    pub stall_steps: usize,
    /// Smallest admissible squared Cholesky pivot (relative to the atom's squared norm).
    pub pivot_tolerance: f64,
    /// Largest tolerated `max |a_S − s|` before the factor is rebuilt from scratch.
    pub drift_tolerance: f64,
    /// KKT violation (relative to `max(1, λ)`) above which a solve is not reported `Solved`.
    pub kkt_tolerance: f64,
    /// Smallest initial working set (columns); the whole map when it has fewer.
    pub min_working_set: usize,
    /// Largest initial working set chosen by the strong rule.
    pub max_working_set: usize,
    /// Working-set rounds before the path is run on the whole map.
    pub max_rounds: usize,
    /// Active-set iterations tried before the path on a lasso (0: the path only).
    pub active_set_iterations: usize,
    /// Feature-sign iterations of the polish that finishes a lasso answer the certificate
    /// rejected, before Clarabel's QP is tried (0: no polish and no fallback; the path's
    /// uncertified answer is returned as it ended). Certified answers never reach it.
    pub polish_iterations: usize,
}

impl Default for HomotopySettings {
    fn default() -> Self {
        HomotopySettings {
            max_steps: 100_000,
            stall_steps: 64,
            pivot_tolerance: 1e-12,
            drift_tolerance: 1e-9,
            kkt_tolerance: 1e-8,
            min_working_set: 32,
            max_working_set: 128,
            max_rounds: 8,
            active_set_iterations: 128,
            polish_iterations: 256,
        }
    }
}

impl HomotopySettings {
    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(EngineError::InvalidSetting {
                    name,
                    value: value.to_string(),
                    reason: "must be finite and > 0",
                })
            }
        };
        let at_least_one = |name: &'static str, value: usize| {
            if value == 0 {
                Err(EngineError::InvalidSetting {
                    name,
                    value: "0".into(),
                    reason: "must be at least 1",
                })
            } else {
                Ok(())
            }
        };
        at_least_one("max_steps", self.max_steps)?;
        at_least_one("stall_steps", self.stall_steps)?;
        at_least_one("min_working_set", self.min_working_set)?;
        at_least_one("max_working_set", self.max_working_set)?;
        at_least_one("max_rounds", self.max_rounds)?;
        positive("pivot_tolerance", self.pivot_tolerance)?;
        positive("drift_tolerance", self.drift_tolerance)?;
        positive("kkt_tolerance", self.kkt_tolerance)
    }

    /// The path's limits these settings set.
    pub(crate) fn limits(&self) -> PathLimits {
        PathLimits {
            max_steps: self.max_steps,
            stall_steps: self.stall_steps,
            pivot_tolerance: self.pivot_tolerance,
            drift_tolerance: self.drift_tolerance,
        }
    }

    /// The active-set jump's limits these settings set.
    pub(crate) fn jump_limits(&self) -> JumpLimits {
        JumpLimits {
            iterations: self.active_set_iterations,
            entries: JUMP_ENTRIES,
            stage_ratio: JUMP_STAGE_RATIO,
            pivot_tolerance: self.pivot_tolerance,
        }
    }
}

/// Columns that may enter per active-set iteration: dictionary columns are correlated, so
/// letting all violators in at once oscillates.
const JUMP_ENTRIES: usize = 8;
/// Breakpoints of the path before the jump takes over (most easy problems end within them).
pub(crate) const JUMP_LEAD_STEPS: usize = 8;
/// Map values (m·n) per column of a first working set on the path (n ≤ w): a larger map makes
/// a further round dearer, so it starts with more columns. A path of ~150 breakpoints on w
/// columns then costs about what one more pass over the map would (chosen on the 100k × 48
/// cell, where 2¹² and 2¹³ took 2.9 Aᵀv products against 3.2 for 2¹⁴ and 4.8 for 2¹⁵; maps of
/// up to 5,460 columns of 48 values keep the smallest working set).
pub(crate) const PATH_VALUES_PER_COLUMN: usize = 1 << 13;
/// Largest first working set on the path.
pub(crate) const PATH_MAX_WORKING_SET: usize = 4096;
/// Ratio between the active-set jump's λ stages.
const JUMP_STAGE_RATIO: f64 = 0.5;

/// The homotopy solver with its reusable workspaces.
#[derive(Debug, Clone, Default)]
pub struct Homotopy {
    /// Its settings.
    pub settings: HomotopySettings,
    warm: Option<WarmStart>,
    path: SupportPath,
    jump: ActiveSet,
    screen: Screen,
    candidates: Candidates,
    /// Columns of the previous solve's support (hints for the next working set).
    last_support: Vec<usize>,
    c0: Vec<f64>,
    /// The largest entries of `c0` when the map selected them itself (the rest is not sent).
    first_top: Option<TopCorrelations>,
    c: Vec<f64>,
}

impl Homotopy {
    /// A solver with the given settings.
    pub fn new(settings: HomotopySettings) -> Self {
        Homotopy {
            settings,
            ..Default::default()
        }
    }

    /// Forgets what earlier solves left as hints (the previous support and any warm-start
    /// guess): the next solve answers exactly as a new solver's would.
    pub fn forget_hints(&mut self) {
        self.warm = None;
        self.last_support.clear();
    }

    /// Offers a support guess for the next solve only; it is verified before being used.
    pub fn warm_start(&mut self, guess: WarmStart) {
        self.warm = Some(guess);
    }

    /// Solves over any [`MapAccess`] (e.g. a [`super::ShardedMap`]): `formulation` over
    /// `[A I]` (or `A` without `identity`), with `correlations = Aᵀb` when the caller has them.
    pub fn solve_on(
        &mut self,
        map: &dyn MapAccess,
        b: &[f64],
        formulation: Formulation,
        identity: bool,
        correlations: Option<&[f64]>,
    ) -> Result<Solution> {
        self.settings.validate()?;
        let started = Instant::now();
        let target = checked_target(map, b, formulation, identity)?;
        let m = map.cols();
        let passes = usize::from(self.first_correlations(map, b, correlations)?);
        let c0_exact = correlations.is_some();
        let warm = self.warm.take();
        let limits = self.settings.limits();
        let working = self.initial_working_set(target, b, identity, warm.as_ref());
        let jump_allowed = self.settings.active_set_iterations > 0;
        let mut state = RoundsState::new(working, passes, jump_allowed);
        loop {
            state.rounds += 1;
            if !c0_exact {
                let new = &state.working[state.exact_upto..];
                map.correlate_columns(b, new, &mut self.c0);
                state.exact_upto = state.working.len();
            }
            self.candidates.gather(map, &state.working, &self.c0);
            self.path.reset(&self.candidates, b, identity);
            let round = self.round_answer(b, target, identity, warm.as_ref(), &mut state, &limits);
            let checked = self.check_round(map, b, &mut state, round.end.lambda, &round.answer);
            let done = checked.violators.is_empty() || state.working.len() == m;
            if done {
                let degenerate = round.from_path && self.path.degenerate;
                let kkt = checked.certificate.kkt_violation;
                let status = status_of(round.end.outcome, kkt, checked.tolerance, degenerate);
                if status != Status::Solved && !round.from_path && !round.warm_started {
                    // The jump's answer failed the certificate: the path decides.
                    state.jump_allowed = false;
                    continue;
                }
                let (support, e) = round.answer;
                // The hint for the next solve is the path's own support even when the polish
                // below changes the answer, so that the solves after it run as they did before
                // the polish existed.
                self.last_support = support.iter().map(|&(j, _)| j).collect();
                let answer = RoundAnswer {
                    support,
                    e,
                    certificate: checked.certificate,
                    status,
                    tolerance: checked.tolerance,
                };
                let mut solution =
                    self.answer(map, b, formulation, identity, &state.working, answer);
                (solution.steps, solution.passes) = (
                    solution.steps + state.total_steps,
                    solution.passes + state.passes,
                );
                (solution.rounds, solution.warm_started) = (state.rounds, round.warm_started);
                solution.seconds = started.elapsed().as_secs_f64();
                return Ok(solution);
            }
            if state.rounds >= self.settings.max_rounds {
                // The whole map renumbers the candidates: the prior's positions no longer hold.
                (state.working, state.exact_upto, state.prior) = ((0..m).collect(), 0, None);
            } else {
                let grow = state.working.len().max(16);
                state
                    .working
                    .extend(checked.violators.into_iter().take(grow));
            }
        }
    }

    /// One round's answer on the working set: a verified warm start (first round), the jump
    /// to λ, or the path; its support in map columns.
    fn round_answer(
        &mut self,
        b: &[f64],
        target: Target,
        identity: bool,
        warm: Option<&WarmStart>,
        state: &mut RoundsState,
        limits: &PathLimits,
    ) -> RoundResult {
        let warm_solution = match (warm, target, state.rounds) {
            (Some(guess), Target::Lambda(lambda), 1) => {
                let atoms = guess_atoms(guess, &state.working, b.len(), identity);
                (self.path).try_guess(&self.candidates, b, lambda, &atoms, limits.pivot_tolerance)
            }
            _ => None,
        };
        let warm_started = warm_solution.is_some();
        let jump = state.jump_allowed && b.len() > state.working.len();
        let shortcut = match (warm_solution, target) {
            (Some(solution), _) => Some((solution, 0)),
            (None, Target::Lambda(lambda)) if jump => {
                let prior = state.prior.as_ref();
                self.jump_answer(b, lambda, identity, prior, warm.is_some(), limits)
            }
            (None, _) => None,
        };
        let from_path = shortcut.is_none();
        let (end, (support, e)) = match shortcut {
            Some((solution, iterations)) => (reached(target, iterations), solution),
            None => {
                let reset = state.rounds > 1 || warm.is_some() || state.jump_allowed;
                self.run_path(b, identity, target, limits, state.path_answered, reset)
            }
        };
        state.total_steps += end.steps;
        state.path_answered = from_path && !self.path.degenerate;
        state.prior = Some(Prior::of(&support, &e, b.len()));
        let support: Vec<(usize, f64)> = support
            .into_iter()
            .map(|(p, x)| (self.candidates.index(p), x))
            .collect();
        RoundResult {
            end,
            answer: (support, e),
            from_path,
            warm_started,
        }
    }

    /// The round's certificate over the whole map and the violators outside the working set,
    /// from the map's own round pass when it does one (a map on shards gathers each shard's
    /// columns that can reach λ and the largest bound of the rest), else from the screen of
    /// `c = Aᵀr` here; counts a pass that read the whole map.
    fn check_round(
        &mut self,
        map: &dyn MapAccess,
        b: &[f64],
        state: &mut RoundsState,
        lambda: f64,
        (support, e): &SupportSolution,
    ) -> RoundCheck {
        let r = residual(map, b, support, e);
        let tolerance = self.settings.kkt_tolerance * lambda.max(1.0);
        let slack = 0.1 * tolerance;
        let previous = state.previous_residual.as_deref();
        let working = &state.working;
        let (full, certificate, violators) =
            match map.round_correlations(&r, lambda, working, previous.is_none()) {
                Some(round) => (
                    round.full,
                    Certificate::from_gathered(
                        lambda,
                        b,
                        &r,
                        &round.exact,
                        round.rest_max,
                        support,
                        e,
                    ),
                    gathered_violators(&round.exact, working, lambda, slack),
                ),
                None => {
                    let full = self.screen_round(map, &r, previous, lambda, working);
                    let certificate = Certificate::from_support(lambda, b, &r, &self.c, support, e);
                    (
                        full,
                        certificate,
                        outside_violators(&self.c, working, lambda, slack),
                    )
                }
            };
        state.passes += usize::from(full);
        state.previous_residual = Some(r);
        RoundCheck {
            certificate,
            tolerance,
            violators,
        }
    }

    /// The jump to `lambda` from the last round's answer when there is one, else a few
    /// breakpoints of the path and the jump from there: the solution and the steps taken.
    fn jump_answer(
        &mut self,
        b: &[f64],
        lambda: f64,
        identity: bool,
        prior: Option<&Prior>,
        warm: bool,
        limits: &PathLimits,
    ) -> Option<(SupportSolution, usize)> {
        let resumed = prior.and_then(|prior| {
            let start = prior.state(lambda);
            let limits = self.settings.jump_limits();
            (self.jump).jump(&self.candidates, b, lambda, &start, identity, &limits)
        });
        resumed.or_else(|| self.try_jump(b, lambda, identity, warm, limits))
    }

    /// `c = Aᵀr` where it matters: round 1 reads the whole map; a later round only the columns
    /// its residual's move from `previous` could have brought to the bound. Returns whether
    /// the whole map was read (a pass counts when it read all of it).
    fn screen_round(
        &mut self,
        map: &dyn MapAccess,
        r: &[f64],
        previous: Option<&[f64]>,
        lambda: f64,
        working: &[usize],
    ) -> bool {
        self.c.resize(map.cols(), 0.0);
        match previous {
            Some(previous) => {
                (self.screen).rescreen(map, r, previous, &mut self.c, lambda, working)
            }
            None => {
                (self.screen).full_pass(map, r, &mut self.c, lambda, working);
                true
            }
        }
    }

    /// Runs the path on the working set (resumed from the last round's when `resume` and its
    /// trail applies, from the top otherwise, after a reset when `reset`): its end and exact
    /// coefficients.
    fn run_path(
        &mut self,
        b: &[f64],
        identity: bool,
        target: Target,
        limits: &PathLimits,
        resume: bool,
        reset: bool,
    ) -> (PathEnd, SupportSolution) {
        // A grown working set resumes the last round's path where it must change.
        let candidates = &self.candidates;
        let resumed = resume && (self.path).resume(candidates, b, identity, limits.pivot_tolerance);
        let end = if resumed {
            self.path.run_resumed(candidates, target, limits)
        } else {
            if reset {
                self.path.reset(candidates, b, identity);
            }
            self.path.run(candidates, target, limits)
        };
        let exact = self.path.exact_coefficients(candidates, b, 1e-14);
        (end, exact)
    }

    /// The solution from a certified round's answer: a lasso answer the certificate rejected
    /// is polished first ([`Homotopy::polish`]); the caller adds its own steps, passes, rounds
    /// and time.
    fn answer(
        &self,
        map: &dyn MapAccess,
        b: &[f64],
        formulation: Formulation,
        identity: bool,
        working: &[usize],
        round: RoundAnswer,
    ) -> Solution {
        let RoundAnswer {
            mut support,
            mut e,
            mut certificate,
            mut status,
            tolerance,
        } = round;
        let (mut steps, mut passes) = (0, 0);
        let rejected = matches!(status, Status::Degenerate | Status::MaxIterations);
        if let (Formulation::Lasso { lambda }, true) =
            (formulation, rejected && self.settings.polish_iterations > 0)
        {
            // Only answers the certificate rejected reach here: the certified ones are
            // returned exactly as before.
            let polished = self.polish(map, b, lambda, identity, working, &support, &e);
            passes += polished.passes;
            steps += polished.steps;
            if polished.certificate.kkt_violation < certificate.kkt_violation {
                (support, e, certificate) = (polished.support, polished.e, polished.certificate);
            }
            if certificate.kkt_violation <= tolerance {
                status = Status::Solved;
            }
        }
        let mut x = vec![0.0; map.cols()];
        for &(j, value) in &support {
            x[j] = value;
        }
        let objective = match formulation {
            Formulation::Lasso { .. } => certificate.objective,
            _ => x.iter().chain(&e).map(|v| v.abs()).sum(),
        };
        let gap =
            matches!(formulation, Formulation::Lasso { .. }).then_some(certificate.duality_gap);
        Solution {
            active: support.iter().filter(|(_, v)| *v != 0.0).count()
                + e.iter().filter(|v| **v != 0.0).count(),
            x,
            e,
            objective,
            status,
            steps,
            kkt_violation: certificate.kkt_violation,
            duality_gap: gap,
            seconds: 0.0,
            warm_started: false,
            passes,
            rounds: 0,
        }
    }

    /// Sets `c0` to the caller's `Aᵀb`, or to the screened product (which ranks the working set;
    /// its own entries are made exact before each round); returns whether it read the map.
    fn first_correlations(
        &mut self,
        map: &dyn MapAccess,
        b: &[f64],
        correlations: Option<&[f64]>,
    ) -> Result<bool> {
        let m = map.cols();
        self.c0.resize(m, 0.0);
        self.first_top = None;
        match correlations {
            Some(c0) if c0.len() == m => self.c0.copy_from_slice(c0),
            Some(c0) => {
                return Err(EngineError::DimensionMismatch {
                    what: "correlations length",
                    expected: m,
                    found: c0.len(),
                })
            }
            None => {
                self.first_top = map.screened_top(b, self.first_top_size(m, b.len()));
                match &self.first_top {
                    Some(top) => {
                        self.c0.fill(0.0);
                        top.best.iter().for_each(|&(j, c)| self.c0[j] = c);
                    }
                    None => map.screen_all(b, &mut self.c0),
                }
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// A few breakpoints of the path, then, unless they reached `lambda`, the active-set jump
    /// from there: the solution (from whichever got there) and the steps taken. `None` when
    /// the jump gave up; the path must then be reset.
    fn try_jump(
        &mut self,
        b: &[f64],
        lambda: f64,
        identity: bool,
        dirty: bool,
        limits: &PathLimits,
    ) -> Option<(SupportSolution, usize)> {
        if dirty {
            self.path.reset(&self.candidates, b, identity);
        }
        let lead = PathLimits {
            max_steps: JUMP_LEAD_STEPS.min(limits.max_steps),
            ..*limits
        };
        let end = self
            .path
            .run(&self.candidates, Target::Lambda(lambda), &lead);
        let steps = end.steps;
        match end.outcome {
            PathOutcome::Reached if !self.path.degenerate => {
                let exact = self.path.exact_coefficients(&self.candidates, b, 1e-14);
                Some((exact, steps))
            }
            PathOutcome::MaxSteps if !self.path.degenerate => {
                let start = self.path.state();
                let limits = self.settings.jump_limits();
                let (solution, iterations) =
                    self.jump
                        .jump(&self.candidates, b, lambda, &start, identity, &limits)?;
                Some((solution, steps + iterations))
            }
            _ => None,
        }
    }

    /// Finishes a lasso answer `(support, e)` that the certificate rejected: feature-sign
    /// polish from it ([`super::polish`]), and when that is not certified, Clarabel's QP on the
    /// working set and the columns that violate at the polished point, itself polished (the
    /// interior point is never exactly sparse). Returns the candidate with the smallest KKT
    /// violation over the whole map, the caller's own answer included only through its
    /// comparison; deterministic, as every step is.
    #[allow(clippy::too_many_arguments)]
    fn polish(
        &self,
        map: &dyn MapAccess,
        b: &[f64],
        lambda: f64,
        identity: bool,
        working: &[usize],
        support: &[(usize, f64)],
        e: &[f64],
    ) -> Polish {
        let tolerance = self.settings.kkt_tolerance * lambda.max(1.0);
        let limits = PolishLimits {
            iterations: self.settings.polish_iterations,
            pivot_tolerance: self.settings.pivot_tolerance,
            tolerance,
        };
        let mut steps = 0;
        let mut passes = 0;
        let mut sorted = support.to_vec();
        sorted.sort_unstable_by_key(|&(j, _)| j);
        let first = feature_sign(map, b, lambda, identity, &sorted, e, &limits);
        steps += first.iterations;
        passes += first.passes + 1;
        let (certificate, c) = certify(map, b, lambda, &first.support, &first.e);
        let mut best = Polish {
            support: first.support,
            e: first.e,
            certificate,
            steps: 0,
            passes: 0,
        };
        if best.certificate.kkt_violation > tolerance {
            let mut listed: Vec<usize> = working.to_vec();
            listed.extend(best.support.iter().map(|&(j, _)| j));
            listed.extend((0..c.len()).filter(|&j| c[j].abs() > lambda));
            listed.sort_unstable();
            listed.dedup();
            let reference = lasso_on_columns(
                &ClarabelSettings::default(),
                map,
                &listed,
                b,
                lambda,
                identity,
            );
            if let Some(QpAnswer {
                support,
                e,
                iterations,
            }) = reference
            {
                steps += iterations;
                let again = feature_sign(map, b, lambda, identity, &support, &e, &limits);
                steps += again.iterations;
                passes += again.passes + 2;
                let (certificate, _) = certify(map, b, lambda, &again.support, &again.e);
                let (raw, _) = certify(map, b, lambda, &support, &e);
                if certificate.kkt_violation <= raw.kkt_violation {
                    if certificate.kkt_violation < best.certificate.kkt_violation {
                        (best.support, best.e, best.certificate) =
                            (again.support, again.e, certificate);
                    }
                } else if raw.kkt_violation < best.certificate.kkt_violation {
                    (best.support, best.e, best.certificate) = (support, e, raw);
                }
            }
        }
        best.steps = steps;
        best.passes = passes;
        best
    }

    /// How many of the largest first correlations [`Homotopy::initial_working_set`] can read
    /// (a map that selects them itself sends no more).
    fn first_top_size(&self, m: usize, n: usize) -> usize {
        let s = &self.settings;
        let path_size = if n <= s.max_working_set {
            let worth = (m * n) / PATH_VALUES_PER_COLUMN;
            worth
                .max(s.min_working_set)
                .min(PATH_MAX_WORKING_SET.max(s.max_working_set))
        } else {
            0
        };
        s.max_working_set.max(path_size).min(m)
    }

    /// The `k` largest first correlations: from the map's own selection when it made one.
    fn first_top(&self, k: usize) -> TopCorrelations {
        match &self.first_top {
            Some(top) => TopCorrelations {
                best: top.best[..k.min(top.best.len())].to_vec(),
                rest_max: 0.0,
            },
            None => select_top(&self.c0, k, 0),
        }
    }

    /// The columns with the largest `|aⱼᵀb|`, sized by the strong rule, with the previous
    /// support and the warm-start columns.
    fn initial_working_set(
        &self,
        target: Target,
        b: &[f64],
        identity: bool,
        warm: Option<&WarmStart>,
    ) -> Vec<usize> {
        let m = self.c0.len();
        let s = &self.settings;
        if m <= s.min_working_set {
            return (0..m).collect();
        }
        // The strong rule's count is needed only up to the largest working set, so the top
        // `max_working_set` correlations (one heap pass) answer both it and λ₀.
        let top = self.first_top(s.max_working_set.min(m));
        let column_max = top.best.first().map_or(0.0, |(_, c)| c.abs());
        let row_max = if identity {
            super::scan::max_abs(b)
        } else {
            0.0
        };
        let lambda0 = column_max.max(row_max);
        let strong = match target {
            Target::Lambda(lambda) => {
                let cut = 2.0 * lambda - lambda0;
                top.best.iter().filter(|(_, c)| c.abs() >= cut).count()
            }
            Target::Residual(_) => s.max_working_set,
        };
        let mut size = strong.clamp(s.min_working_set, s.max_working_set).min(m);
        let mut top = top;
        if b.len() <= size {
            // At n ≤ w the path runs on W and each breakpoint costs O(w·n), while a further
            // round costs one (screened) pass over the m·n values of the map and resumes the
            // path where it must change: the working set grows with the map.
            let worth = (m * b.len()) / PATH_VALUES_PER_COLUMN;
            size = worth
                .clamp(s.min_working_set, PATH_MAX_WORKING_SET.max(size))
                .min(m);
            if size > top.best.len() {
                top = self.first_top(size);
            }
        }
        let mut working: Vec<usize> = top.best[..size].iter().map(|&(j, _)| j).collect();
        let hinted = warm
            .into_iter()
            .flat_map(|w| w.atoms.iter())
            .filter_map(|(atom, _)| match atom {
                super::Atom::Column(j) => Some(*j),
                super::Atom::Identity(_) => None,
            })
            .chain(self.last_support.iter().copied());
        let mut member: HashSet<usize> = working.iter().copied().collect();
        for j in hinted {
            if j < m && member.insert(j) {
                working.push(j);
            }
        }
        working
    }
}

impl Solver for Homotopy {
    fn solve(&mut self, problem: &Problem<'_>) -> Result<Solution> {
        if problem.atoms() == 0 {
            return Err(EngineError::NoAtoms);
        }
        self.solve_on(
            problem.dictionary(),
            problem.observation(),
            problem.formulation(),
            problem.has_identity(),
            problem.correlations(),
        )
    }
}
