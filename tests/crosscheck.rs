//! Homotopy against Clarabel's QP on seeded random and degenerate problems (n 4–256, m 0–2000):
//! objectives agree to 1e-7 relative and the homotopy's KKT violation is ≤ 1e-8·max(1, λ).
//! Also: basis pursuit and BPDN (Clarabel) are consistent with the lasso path.

use crate::common;

use common::problems::{Problems, Shape};
use l1place::engine::{ClarabelSolver, Formulation, Homotopy, Problem, Solution, Solver, Status};

fn solve(solver: &mut dyn Solver, problem: &Problem<'_>) -> Solution {
    solver.solve(problem).expect("valid problem")
}

#[test]
fn homotopy_matches_clarabel_on_seeded_problems() {
    let mut gen = Problems::new(42);
    let shapes = [
        Shape::Random,
        Shape::Revisit,
        Shape::Duplicate,
        Shape::BIsColumn,
        Shape::ZeroObservation,
        Shape::RankDeficient,
    ];
    let mut homotopy = Homotopy::default();
    let mut clarabel = ClarabelSolver::default();
    let mut worst_objective = 0.0f64;
    let mut cases = 0;
    for case in 0..240 {
        let shape = shapes[case % shapes.len()];
        // Keep Clarabel's dense-ish KKT affordable: large m only with small n.
        let n = if case % 4 == 0 {
            gen.int(64, 256)
        } else {
            gen.int(4, 64)
        };
        let m_max = if n > 64 { 400 } else { 2000 };
        let m = if case % 20 == 0 { 0 } else { gen.int(1, m_max) };
        let (dictionary, b) = gen.problem(shape, n, m);
        let lambda = if case % 17 == 0 {
            1.5 // at or above λ₀ for unit b
        } else {
            10f64.powf(gen.uniform(-2.5, 0.0))
        };
        let identity = case % 3 != 0 || m == 0;
        let problem = Problem::lasso(&dictionary, &b, lambda)
            .unwrap()
            .with_identity(identity);
        let h = solve(&mut homotopy, &problem);
        let c = solve(&mut clarabel, &problem);
        assert_eq!(
            c.status,
            Status::Solved,
            "case {case}: clarabel {:?}",
            c.status
        );
        let scale = c.objective.abs().max(1e-12);
        let rel = (h.objective - c.objective).abs() / scale;
        worst_objective = worst_objective.max(rel);
        assert!(
            rel <= 1e-7 || (h.objective - c.objective).abs() <= 1e-12,
            "case {case} {shape:?} n={n} m={m} λ={lambda} identity={identity}: homotopy {} vs clarabel {} (rel {rel:e})",
            h.objective,
            c.objective
        );
        assert!(
            h.objective <= c.objective + 1e-9 * scale,
            "case {case}: the homotopy's exact solution must not be worse than the IPM's"
        );
        assert!(
            h.kkt_violation <= 1e-8 * lambda.max(1.0),
            "case {case}: kkt {}",
            h.kkt_violation
        );
        cases += 1;
    }
    eprintln!("{cases} problems, worst relative objective difference {worst_objective:e}");
}

#[test]
fn bpdn_at_the_lasso_residual_has_the_lasso_l1_norm() {
    let mut gen = Problems::new(77);
    for case in 0..20 {
        let (dictionary, b) = gen.problem(Shape::Revisit, 24, 120);
        let lambda = gen.uniform(0.02, 0.3);
        let lasso = solve(
            &mut Homotopy::default(),
            &Problem::lasso(&dictionary, &b, lambda).unwrap(),
        );
        let mut r = vec![0.0; b.len()];
        l1place::engine::certificate::residual(&dictionary, &b, &lasso.x, &lasso.e, &mut r);
        let epsilon = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let problem = Problem::new(&dictionary, &b, Formulation::Bpdn { epsilon }).unwrap();
        let socp = solve(&mut ClarabelSolver::default(), &problem);
        let rel = (socp.l1_norm() - lasso.l1_norm()).abs() / lasso.l1_norm();
        assert!(
            rel < 1e-6,
            "case {case}: SOCP ℓ1 {} vs lasso {}",
            socp.l1_norm(),
            lasso.l1_norm()
        );
    }
}

#[test]
fn basis_pursuit_is_the_small_lambda_limit_of_the_lasso() {
    let mut gen = Problems::new(78);
    for case in 0..10 {
        let (dictionary, b) = gen.problem(Shape::Random, 16, 60);
        let bp_problem = Problem::new(&dictionary, &b, Formulation::BasisPursuit).unwrap();
        let bp = solve(&mut ClarabelSolver::default(), &bp_problem);
        let lasso = solve(
            &mut Homotopy::default(),
            &Problem::lasso(&dictionary, &b, 1e-7).unwrap(),
        );
        let rel = (bp.l1_norm() - lasso.l1_norm()).abs() / bp.l1_norm();
        assert!(
            rel < 1e-5,
            "case {case}: BP ℓ1 {} vs lasso(1e-7) {}",
            bp.l1_norm(),
            lasso.l1_norm()
        );
    }
}
