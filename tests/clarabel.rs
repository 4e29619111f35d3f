//! The interior-point solver: lasso (6) against closed forms and its KKT certificate, basis
//! pursuit (4) exact recovery and infeasibility, BPDN (5) against the lasso it is equivalent
//! to, edge cases and settings validation. All problems are seeded.

use l1place::engine::clarabel::{ClarabelSettings, ClarabelSolver};
use l1place::engine::{
    Dictionary, EngineError, Formulation, Normalization, Problem, Solution, Solver, Status,
};
use rand::prelude::*;

/// One standard normal draw (Box–Muller).
fn normal(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn gaussian(rng: &mut StdRng, len: usize) -> Vec<f64> {
    (0..len).map(|_| normal(rng)).collect()
}

fn unit(mut v: Vec<f64>) -> Vec<f64> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    v
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// n×m dictionary of normalised Gaussian columns.
fn random_dictionary(rng: &mut StdRng, n: usize, m: usize) -> Dictionary {
    Dictionary::from_col_major(n, m, &gaussian(rng, n * m), Normalization::Normalize).unwrap()
}

/// The first m columns of a random n×n orthogonal matrix (Gram–Schmidt, twice for accuracy).
fn orthonormal_dictionary(rng: &mut StdRng, n: usize, m: usize) -> Dictionary {
    let mut columns: Vec<Vec<f64>> = Vec::with_capacity(m);
    while columns.len() < m {
        let mut v = gaussian(rng, n);
        for _ in 0..2 {
            for q in &columns {
                let p = dot(&v, q);
                v.iter_mut().zip(q).for_each(|(vi, qi)| *vi -= p * qi);
            }
        }
        columns.push(unit(v));
    }
    let data: Vec<f64> = columns.concat();
    Dictionary::from_col_major(n, m, &data, Normalization::Require).unwrap()
}

fn soft_threshold(c: f64, lambda: f64) -> f64 {
    c.signum() * (c.abs() - lambda).max(0.0)
}

/// `‖b − A x − e‖₂`.
fn residual_norm(dictionary: &Dictionary, b: &[f64], solution: &Solution) -> f64 {
    let mut r = b.to_vec();
    for (j, &xj) in solution.x.iter().enumerate() {
        r.iter_mut()
            .zip(dictionary.column(j))
            .for_each(|(ri, ai)| *ri -= xj * ai);
    }
    r.iter_mut().zip(&solution.e).for_each(|(ri, ei)| *ri -= ei);
    r.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn solve(problem: &Problem<'_>) -> Solution {
    ClarabelSolver::default().solve(problem).unwrap()
}

#[test]
fn orthonormal_lasso_is_soft_thresholding_of_correlations() {
    let mut rng = StdRng::seed_from_u64(11);
    for trial in 0..5 {
        let (n, m) = (20, 8 + trial);
        let a = orthonormal_dictionary(&mut rng, n, m);
        let b = unit(gaussian(&mut rng, n));
        for lambda in [0.02, 0.1, 0.25] {
            let problem = Problem::lasso(&a, &b, lambda).unwrap().without_identity();
            let solution = solve(&problem);
            assert_eq!(solution.status, Status::Solved);
            assert!(solution.e.is_empty());
            let mut expected_objective = 0.5 * dot(&b, &b);
            let mut expected_active = 0;
            for (j, &xj) in solution.x.iter().enumerate() {
                let c = dot(a.column(j), &b);
                let expected = soft_threshold(c, lambda);
                expected_active += usize::from(expected != 0.0);
                assert!(
                    (xj - expected).abs() <= 1e-7,
                    "trial {trial} λ {lambda} x[{j}] = {xj}, soft threshold {expected}"
                );
                expected_objective +=
                    lambda * expected.abs() + 0.5 * expected * expected - expected * c;
            }
            let relative = (solution.objective - expected_objective).abs() / expected_objective;
            assert!(relative <= 1e-7, "objective off by {relative:e} relative");
            assert!(
                solution.kkt_violation <= 1e-7,
                "kkt {}",
                solution.kkt_violation
            );
            // The active count is the closed-form support, not every non-zero IPM entry.
            assert_eq!(solution.active, expected_active, "trial {trial} λ {lambda}");
        }
    }
}

#[test]
fn lasso_meets_its_kkt_conditions_on_random_problems() {
    let mut rng = StdRng::seed_from_u64(23);
    for trial in 0..8 {
        let (n, m) = (48, 60 + 20 * trial);
        let a = random_dictionary(&mut rng, n, m);
        let b = unit(gaussian(&mut rng, n));
        for identity in [true, false] {
            for lambda in [0.01, 0.03, 0.1, 0.3] {
                let problem = Problem::lasso(&a, &b, lambda)
                    .unwrap()
                    .with_identity(identity);
                let solution = solve(&problem);
                assert_eq!(solution.status, Status::Solved, "trial {trial}");
                assert_eq!(solution.x.len(), m);
                assert_eq!(solution.e.len(), if identity { n } else { 0 });
                assert!(
                    solution.kkt_violation <= 1e-7,
                    "trial {trial} identity {identity} λ {lambda}: kkt {:e}",
                    solution.kkt_violation
                );
                assert!(solution.duality_gap.unwrap() <= 1e-8);
                assert!(solution.steps > 0 && solution.active > 0);
                // The objective is the one of the returned point.
                let r = residual_norm(&a, &b, &solution);
                let objective = lambda * solution.l1_norm() + 0.5 * r * r;
                assert!((objective - solution.objective).abs() <= 1e-12);
            }
        }
    }
}

#[test]
fn basis_pursuit_recovers_a_planted_sparse_vector() {
    let mut rng = StdRng::seed_from_u64(37);
    let (n, m) = (40, 100);
    for trial in 0..5 {
        let a = random_dictionary(&mut rng, n, m);
        let mut planted = vec![0.0; m];
        let mut placed = 0;
        while placed < 3 {
            let j = (rng.random::<f64>() * m as f64) as usize % m;
            if planted[j] == 0.0 {
                let sign = if rng.random::<f64>() < 0.5 { -1.0 } else { 1.0 };
                planted[j] = sign * (0.5 + rng.random::<f64>());
                placed += 1;
            }
        }
        let mut b = vec![0.0; n];
        for (j, &pj) in planted.iter().enumerate() {
            b.iter_mut()
                .zip(a.column(j))
                .for_each(|(bi, ai)| *bi += pj * ai);
        }
        let problem = Problem::new(&a, &b, Formulation::BasisPursuit)
            .unwrap()
            .without_identity();
        let solution = solve(&problem);
        assert_eq!(solution.status, Status::Solved, "trial {trial}");
        for (j, (&xj, &pj)) in solution.x.iter().zip(&planted).enumerate() {
            assert!(
                (xj - pj).abs() <= 1e-6,
                "trial {trial} x[{j}] = {xj}, planted {pj}"
            );
        }
        assert_eq!(solution.active, 3, "trial {trial}");
        assert!(residual_norm(&a, &b, &solution) <= 1e-7);
        let planted_l1: f64 = planted.iter().map(|v| v.abs()).sum();
        assert!((solution.objective - planted_l1).abs() <= 1e-6 * planted_l1);
    }
}

#[test]
fn basis_pursuit_with_identity_interpolates_exactly() {
    let mut rng = StdRng::seed_from_u64(41);
    let a = random_dictionary(&mut rng, 12, 5);
    let b = unit(gaussian(&mut rng, 12));
    let problem = Problem::new(&a, &b, Formulation::BasisPursuit).unwrap();
    let solution = solve(&problem);
    assert_eq!(solution.status, Status::Solved);
    assert!(residual_norm(&a, &b, &solution) <= 1e-7);
    // ‖α‖₁ can never exceed the trivial interpolant α = [0; b].
    let b_l1: f64 = b.iter().map(|v| v.abs()).sum();
    assert!(solution.objective <= b_l1 + 1e-9);
}

#[test]
fn bpdn_at_the_lasso_residual_has_the_lasso_l1_norm() {
    let mut rng = StdRng::seed_from_u64(53);
    for trial in 0..4 {
        let (n, m) = (30, 80);
        let a = random_dictionary(&mut rng, n, m);
        let b = unit(gaussian(&mut rng, n));
        for identity in [false, true] {
            let lambda = 0.05 + 0.05 * trial as f64;
            let lasso = Problem::lasso(&a, &b, lambda)
                .unwrap()
                .with_identity(identity);
            let lasso_solution = solve(&lasso);
            assert_eq!(lasso_solution.status, Status::Solved);
            let epsilon = residual_norm(&a, &b, &lasso_solution);
            let bpdn = Problem::new(&a, &b, Formulation::Bpdn { epsilon })
                .unwrap()
                .with_identity(identity);
            let bpdn_solution = solve(&bpdn);
            assert_eq!(bpdn_solution.status, Status::Solved);
            let (l1_lasso, l1_bpdn) = (lasso_solution.l1_norm(), bpdn_solution.l1_norm());
            let relative = (l1_lasso - l1_bpdn).abs() / l1_lasso;
            assert!(
                relative <= 1e-6,
                "trial {trial} identity {identity}: lasso ‖α‖₁ {l1_lasso}, bpdn {l1_bpdn}"
            );
            assert!((bpdn_solution.objective - l1_bpdn).abs() <= 1e-12);
            assert!(residual_norm(&a, &b, &bpdn_solution) <= epsilon * (1.0 + 1e-7));
        }
    }
}

#[test]
fn bpdn_with_a_loose_bound_returns_zero_and_with_zero_bound_interpolates() {
    let mut rng = StdRng::seed_from_u64(59);
    let a = random_dictionary(&mut rng, 10, 20);
    let b = unit(gaussian(&mut rng, 10));
    let loose = Problem::new(&a, &b, Formulation::Bpdn { epsilon: 1.0 }).unwrap();
    let solution = solve(&loose);
    assert_eq!(solution.status, Status::Solved);
    assert!(solution.x.iter().chain(&solution.e).all(|v| *v == 0.0));
    let exact = Problem::new(&a, &b, Formulation::Bpdn { epsilon: 0.0 })
        .unwrap()
        .without_identity();
    let solution = solve(&exact);
    assert_eq!(solution.status, Status::Solved);
    assert!(residual_norm(&a, &b, &solution) <= 1e-7);
}

#[test]
fn zero_observation_gives_zero_coefficients() {
    let mut rng = StdRng::seed_from_u64(61);
    let a = random_dictionary(&mut rng, 16, 30);
    let b = vec![0.0; 16];
    for formulation in [
        Formulation::Lasso { lambda: 0.1 },
        Formulation::BasisPursuit,
        Formulation::Bpdn { epsilon: 0.1 },
    ] {
        for identity in [true, false] {
            let problem = Problem::new(&a, &b, formulation)
                .unwrap()
                .with_identity(identity);
            let solution = solve(&problem);
            assert_eq!(solution.status, Status::Solved);
            assert!(solution.x.iter().chain(&solution.e).all(|v| *v == 0.0));
            assert_eq!(solution.objective, 0.0);
            assert_eq!(solution.active, 0);
        }
    }
}

#[test]
fn empty_dictionary_with_identity_soft_thresholds_the_observation() {
    let mut rng = StdRng::seed_from_u64(67);
    let a = Dictionary::new(25, Normalization::Normalize);
    let b = unit(gaussian(&mut rng, 25));
    let lambda = 0.15;
    let solution = solve(&Problem::lasso(&a, &b, lambda).unwrap());
    assert_eq!(solution.status, Status::Solved);
    assert!(solution.x.is_empty());
    assert_eq!(solution.e.len(), 25);
    for (i, (&ei, &bi)) in solution.e.iter().zip(&b).enumerate() {
        let expected = soft_threshold(bi, lambda);
        assert!(
            (ei - expected).abs() <= 1e-7,
            "e[{i}] = {ei}, expected {expected}"
        );
    }
    assert!(solution.kkt_violation <= 1e-7);
}

#[test]
fn empty_dictionary_without_identity_has_no_atoms() {
    let a = Dictionary::new(5, Normalization::Normalize);
    let b = vec![0.2; 5];
    let problem = Problem::lasso(&a, &b, 0.1).unwrap().without_identity();
    assert_eq!(
        ClarabelSolver::default().solve(&problem),
        Err(EngineError::NoAtoms)
    );
}

#[test]
fn observation_outside_the_span_is_infeasible_without_identity() {
    let mut rng = StdRng::seed_from_u64(71);
    let a = random_dictionary(&mut rng, 10, 3);
    let b = unit(gaussian(&mut rng, 10));
    let bp = Problem::new(&a, &b, Formulation::BasisPursuit)
        .unwrap()
        .without_identity();
    let solution = solve(&bp);
    assert_eq!(solution.status, Status::Infeasible);
    assert_eq!(solution.x.len(), 3);
    assert!(solution.e.is_empty());
    // BPDN with a bound below the distance from b to span(A) is infeasible too.
    let tight = Problem::new(&a, &b, Formulation::Bpdn { epsilon: 1e-3 })
        .unwrap()
        .without_identity();
    assert_eq!(solve(&tight).status, Status::Infeasible);
    // With the identity block every b is reachable.
    let with_identity = Problem::new(&a, &b, Formulation::BasisPursuit).unwrap();
    assert_eq!(solve(&with_identity).status, Status::Solved);
}

#[test]
fn out_of_range_settings_are_rejected_by_name() {
    let cases: Vec<(&str, ClarabelSettings)> = vec![
        (
            "eps_abs",
            ClarabelSettings {
                eps_abs: 0.0,
                ..Default::default()
            },
        ),
        (
            "eps_rel",
            ClarabelSettings {
                eps_rel: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "eps_feas",
            ClarabelSettings {
                eps_feas: 2.0,
                ..Default::default()
            },
        ),
        (
            "max_iter",
            ClarabelSettings {
                max_iter: 0,
                ..Default::default()
            },
        ),
        (
            "time_limit",
            ClarabelSettings {
                time_limit: -1.0,
                ..Default::default()
            },
        ),
    ];
    let a = Dictionary::from_col_major(2, 1, &[1.0, 0.0], Normalization::Require).unwrap();
    let b = [0.6, 0.8];
    let problem = Problem::lasso(&a, &b, 0.1).unwrap();
    assert!(ClarabelSettings::default().validate().is_ok());
    for (field, settings) in cases {
        match settings.validate() {
            Err(EngineError::InvalidSetting { name, .. }) => assert_eq!(name, field),
            other => panic!("{field}: expected InvalidSetting, got {other:?}"),
        }
        let mut solver = ClarabelSolver::new(settings);
        assert!(matches!(
            solver.solve(&problem),
            Err(EngineError::InvalidSetting { name, .. }) if name == field
        ));
    }
}

#[test]
fn iteration_limit_is_reported_as_max_iterations() {
    let mut rng = StdRng::seed_from_u64(73);
    let a = random_dictionary(&mut rng, 20, 40);
    let b = unit(gaussian(&mut rng, 20));
    let mut solver = ClarabelSolver::new(ClarabelSettings {
        max_iter: 2,
        ..Default::default()
    });
    let solution = solver
        .solve(&Problem::lasso(&a, &b, 0.05).unwrap())
        .unwrap();
    assert_eq!(solution.status, Status::MaxIterations);
    assert_eq!(solution.steps, 2);
}

#[test]
fn dictionaries_with_exact_zeros_are_solved_as_dense_ones() {
    // The constraint matrix skips exact zeros; the answer must not depend on it.
    let mut rng = StdRng::seed_from_u64(79);
    let (n, m) = (30, 50);
    let data: Vec<f64> = (0..n * m)
        .map(|k| {
            let v = normal(&mut rng);
            // Keep at least the diagonal-ish entry so no column is all zero.
            if k % n == (k / n) % n || rng.random::<f64>() < 0.3 {
                v
            } else {
                0.0
            }
        })
        .collect();
    let a = Dictionary::from_col_major(n, m, &data, Normalization::Normalize).unwrap();
    let b = unit(gaussian(&mut rng, n));
    for identity in [true, false] {
        let problem = Problem::lasso(&a, &b, 0.05)
            .unwrap()
            .with_identity(identity);
        let solution = solve(&problem);
        assert_eq!(solution.status, Status::Solved);
        assert!(
            solution.kkt_violation <= 1e-7,
            "kkt {:e}",
            solution.kkt_violation
        );
    }
}
