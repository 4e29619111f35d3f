//! Lasso solutions at several λ from one descent of the homotopy.
//!
//! The lasso path α(λ) runs from `λ₀ = ‖Dᵀb‖∞` down to the smallest λ asked for and passes
//! every larger one on the way, so one descent that stops at each λ in turn answers them all
//! for about the price of the smallest. Each λ is reached from the previous one's answer as
//! [`Homotopy`] reaches its target: on a working set narrower than the observation by the
//! active-set jump (the first λ from a few breakpoints of the path), otherwise by the path
//! itself, resumed where it stopped; the path from `λ₀` when the jump gives up. Every answer is
//! then certified over the whole map like a single solve's (`|c_j| ≤ λ` for every column);
//! columns that violate join the working set and that λ is reached again from its rejected
//! answer. A λ the descent cannot answer with a certificate (a degenerate or over-long path)
//! is solved on its own by [`Homotopy`], so every answer is the lasso's solution at its λ, as
//! [`Homotopy`]'s separate solves are (the same support, hence the same exact coefficients
//! up to rounding).

use super::{Candidates, PathLimits, PathOutcome, SupportPath, SupportSolution, Target};
use crate::engine::active_set::ActiveSet;
use crate::engine::homotopy::{
    Homotopy, HomotopySettings, JUMP_LEAD_STEPS, PATH_MAX_WORKING_SET, PATH_VALUES_PER_COLUMN,
};
use crate::engine::map_access::{select_top, MapAccess};
use crate::engine::rounds::{certify, checked_target, outside_violators, Prior};
use crate::engine::{Formulation, Result, Solution, Status};
use std::collections::HashMap;
use std::time::Instant;

/// One descent, many λ: the lasso's solutions at every requested λ (see the module docs);
/// workspaces are reused across calls.
#[derive(Debug, Clone, Default)]
pub struct PathCheckpoints {
    /// Solver for the λ the descent cannot certify; its settings also bound the descent.
    pub fallback: Homotopy,
    path: SupportPath,
    jump: ActiveSet,
    candidates: Candidates,
    working: Vec<usize>,
    c0: Vec<f64>,
}

/// Where the descent stands: the last answer (map columns) with its λ, whether the path is
/// positioned there on the current working set, and the work done so far.
#[derive(Default)]
struct Descent {
    anchor: Option<(SupportSolution, f64)>,
    path_ready: bool,
    steps: usize,
    rounds: usize,
}

/// What the certificate over the whole map made of one λ's answer.
enum Verdict {
    /// Certified: the solution.
    Solved(Box<Solution>),
    /// Columns outside the working set violate it (worst first).
    Grow(Vec<usize>),
    /// Not certified and nothing to add: the λ is solved on its own.
    Alone,
}

impl PathCheckpoints {
    /// The lasso over `[A I]` (or `A` without `identity`) of `map` and `b` at every λ of
    /// `lambdas` (any order, each finite and > 0), one [`Solution`] per λ in the given order.
    pub fn solve(
        &mut self,
        map: &dyn MapAccess,
        b: &[f64],
        lambdas: &[f64],
        identity: bool,
    ) -> Result<Vec<Solution>> {
        self.fallback.settings.validate()?;
        for &lambda in lambdas {
            checked_target(map, b, Formulation::Lasso { lambda }, identity)?;
        }
        let started = Instant::now();
        let mut order: Vec<usize> = (0..lambdas.len()).collect();
        order.sort_by(|&i, &j| lambdas[j].total_cmp(&lambdas[i]));
        let m = map.cols();
        self.c0.resize(m, 0.0);
        map.correlate_all(b, &mut self.c0);
        let settings = self.fallback.settings.clone();
        self.working = self.first_working_set(&settings, b.len());
        self.candidates.gather(map, &self.working, &self.c0);
        let mut descent = Descent::default();
        let mut solutions: Vec<Option<Solution>> = vec![None; lambdas.len()];
        let mut next = 0;
        while next < order.len() {
            let lambda = lambdas[order[next]];
            descent.rounds += 1;
            let verdict = match self.reach(b, identity, lambda, &mut descent, &settings) {
                Some(answer) => self.certified(map, b, &settings, lambda, &descent, &answer),
                None => Verdict::Alone,
            };
            let solution = match verdict {
                Verdict::Solved(solution) => Some(*solution),
                Verdict::Alone => {
                    let formulation = Formulation::Lasso { lambda };
                    Some((self.fallback).solve_on(map, b, formulation, identity, None)?)
                }
                Verdict::Grow(violators) => {
                    self.grow(map, violators, descent.rounds >= settings.max_rounds);
                    descent.path_ready = false;
                    None
                }
            };
            if let Some(mut solution) = solution {
                solution.seconds = started.elapsed().as_secs_f64();
                solutions[order[next]] = Some(solution);
                (next, descent.rounds) = (next + 1, 0);
            }
        }
        Ok(solutions.into_iter().flatten().collect())
    }

    /// The columns with the largest `|aⱼᵀb|`: as many as the homotopy's largest first working
    /// set, more on a map whose observations are short (the path is cheap there).
    fn first_working_set(&self, settings: &HomotopySettings, n: usize) -> Vec<usize> {
        let m = self.c0.len();
        let mut size = settings.max_working_set.max(settings.min_working_set);
        if n <= size {
            size = ((m * n) / PATH_VALUES_PER_COLUMN).clamp(size, PATH_MAX_WORKING_SET.max(size));
        }
        let top = select_top(&self.c0, size.min(m), 0);
        top.best.iter().map(|&(j, _)| j).collect()
    }

    /// Adds the worst `violators` to the working set (the whole map once `whole`), gathered.
    fn grow(&mut self, map: &dyn MapAccess, mut violators: Vec<usize>, whole: bool) {
        if whole {
            self.working = (0..map.cols()).collect();
        } else {
            let grow = self.working.len().max(16);
            violators.truncate(grow);
            self.working.extend(violators);
        }
        self.candidates.gather(map, &self.working, &self.c0);
    }

    /// The answer at `lambda` on the working set (map columns), from where `descent` stands;
    /// `None` when neither the jump nor the path reached it cleanly. Updates the descent.
    fn reach(
        &mut self,
        b: &[f64],
        identity: bool,
        lambda: f64,
        descent: &mut Descent,
        settings: &HomotopySettings,
    ) -> Option<SupportSolution> {
        let limits = settings.limits();
        let jump = settings.active_set_iterations > 0 && b.len() > self.candidates.len();
        let reached = match jump {
            true => self.jump_to(b, identity, lambda, descent.anchor.as_ref(), &limits),
            false => None,
        };
        let reached = reached.or_else(|| {
            if !descent.path_ready {
                self.path.reset(&self.candidates, b, identity);
            }
            let answer = self.path_to(b, lambda, descent.path_ready, &limits);
            descent.path_ready = answer.is_some();
            answer
        });
        let ((support, e), steps) = reached?;
        descent.steps += steps;
        let support: Vec<(usize, f64)> = (support.into_iter())
            .map(|(p, x)| (self.candidates.index(p), x))
            .collect();
        descent.anchor = Some(((support.clone(), e.clone()), lambda));
        Some((support, e))
    }

    /// The path from where it stands (from `λ₀` unless `resume`) down to `lambda`: its exact
    /// answer there in candidate positions and the breakpoints taken, unless it ended uncleanly.
    fn path_to(
        &mut self,
        b: &[f64],
        lambda: f64,
        resume: bool,
        limits: &PathLimits,
    ) -> Option<(SupportSolution, usize)> {
        let target = Target::Lambda(lambda);
        let end = match resume {
            false => self.path.run(&self.candidates, target, limits),
            true => self.path.run_resumed(&self.candidates, target, limits),
        };
        let clean = end.outcome == PathOutcome::Reached && !self.path.degenerate;
        let exact = self.path.exact_coefficients(&self.candidates, b, 1e-14);
        clean.then_some((exact, end.steps))
    }

    /// The jump to `lambda` (candidate positions, steps taken): from the anchor, the last
    /// answer, or else from a few breakpoints of the path; `None` when it gave up.
    fn jump_to(
        &mut self,
        b: &[f64],
        identity: bool,
        lambda: f64,
        anchor: Option<&(SupportSolution, f64)>,
        limits: &PathLimits,
    ) -> Option<(SupportSolution, usize)> {
        let jump_limits = self.fallback.settings.jump_limits();
        if let Some((answer, from)) = anchor {
            let prior = self.prior(answer, b.len());
            let start = prior.state(*from);
            return (self.jump).jump(&self.candidates, b, lambda, &start, identity, &jump_limits);
        }
        self.path.reset(&self.candidates, b, identity);
        let lead = PathLimits {
            max_steps: JUMP_LEAD_STEPS.min(limits.max_steps),
            ..*limits
        };
        let end = (self.path).run(&self.candidates, Target::Lambda(lambda), &lead);
        match end.outcome {
            _ if self.path.degenerate => None,
            PathOutcome::Reached => {
                let exact = self.path.exact_coefficients(&self.candidates, b, 1e-14);
                Some((exact, end.steps))
            }
            PathOutcome::MaxSteps => {
                let start = self.path.state();
                let jumped =
                    (self.jump).jump(&self.candidates, b, lambda, &start, identity, &jump_limits);
                jumped.map(|(answer, iterations)| (answer, end.steps + iterations))
            }
            _ => None,
        }
    }

    /// An answer in map columns as the jump's starting guess on the working set.
    fn prior(&self, (support, e): &SupportSolution, n: usize) -> Prior {
        let position: HashMap<usize, usize> = (self.working.iter().enumerate())
            .map(|(p, &j)| (j, p))
            .collect();
        let support: Vec<(usize, f64)> = (support.iter())
            .filter_map(|&(j, x)| position.get(&j).map(|&p| (p, x)))
            .collect();
        Prior::of(&support, e, n)
    }

    /// The certificate over the whole map of `lambda`'s answer (map columns).
    fn certified(
        &self,
        map: &dyn MapAccess,
        b: &[f64],
        settings: &HomotopySettings,
        lambda: f64,
        descent: &Descent,
        (support, e): &SupportSolution,
    ) -> Verdict {
        let (certificate, c) = certify(map, b, lambda, support, e);
        let tolerance = settings.kkt_tolerance * lambda.max(1.0);
        let outside = outside_violators(&c, &self.working, lambda, 0.1 * tolerance);
        if !outside.is_empty() {
            return Verdict::Grow(outside);
        }
        if certificate.kkt_violation > tolerance {
            return Verdict::Alone;
        }
        let mut x = vec![0.0; map.cols()];
        for &(j, value) in support {
            x[j] = value;
        }
        let active = support.iter().filter(|(_, v)| *v != 0.0).count()
            + e.iter().filter(|v| **v != 0.0).count();
        Verdict::Solved(Box::new(Solution {
            x,
            e: e.clone(),
            objective: certificate.objective,
            status: Status::Solved,
            steps: descent.steps,
            active,
            kkt_violation: certificate.kkt_violation,
            duality_gap: Some(certificate.duality_gap),
            seconds: 0.0,
            warm_started: false,
            // The first correlations, then one certificate pass per round at this λ.
            passes: 1 + descent.rounds,
            rounds: descent.rounds,
        }))
    }
}
