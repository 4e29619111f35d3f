//! The homotopy solver: closed forms, KKT certificates on seeded random and degenerate
//! problems, warm starts, BPDN along the path, and typed errors for malformed input.

use crate::common;
use crate::exact_path;

use common::problems::{Problems, Shape};
use l1place::engine::{
    Atom, Certificate, ClarabelSolver, Dictionary, EngineError, Formulation, Homotopy,
    HomotopySettings, Normalization, Problem, Solver, Status, WarmStart,
};

/// The path as it ends, without the polish (for the counts before it).
fn unpolished() -> Homotopy {
    Homotopy::new(HomotopySettings {
        polish_iterations: 0,
        ..Default::default()
    })
}

fn lasso_kkt_ok(dictionary: &Dictionary, b: &[f64], lambda: f64, identity: bool) -> (f64, Status) {
    let problem = Problem::lasso(dictionary, b, lambda)
        .unwrap()
        .with_identity(identity);
    let solution = Homotopy::default().solve(&problem).unwrap();
    let independent = Certificate::lasso(&problem, lambda, &solution.x, &solution.e);
    assert!(solution.x.iter().chain(&solution.e).all(|v| v.is_finite()));
    (independent.kkt_violation, solution.status)
}

#[test]
fn orthonormal_dictionary_gives_soft_thresholding() {
    // A = the first m columns of the identity in a rotated basis: an orthonormal set.
    let (n, m) = (12, 7);
    let mut gen = Problems::new(7);
    let mut columns: Vec<Vec<f64>> = Vec::new();
    while columns.len() < m {
        let mut v = gen.vector(n);
        for q in &columns {
            let proj: f64 = v.iter().zip(q).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(q).for_each(|(a, b)| *a -= proj * b);
        }
        common::problems::normalize(&mut v);
        columns.push(v);
    }
    let data: Vec<f64> = columns.concat();
    let dictionary = Dictionary::from_col_major(n, m, &data, Normalization::Require).unwrap();
    let b = gen.vector(n);
    for lambda in [0.01, 0.3, 0.9, 2.0] {
        let problem = Problem::lasso(&dictionary, &b, lambda)
            .unwrap()
            .without_identity();
        let solution = Homotopy::default().solve(&problem).unwrap();
        for (j, q) in columns.iter().enumerate() {
            let c: f64 = q.iter().zip(&b).map(|(a, b)| a * b).sum();
            let expected = c.signum() * (c.abs() - lambda).max(0.0);
            assert!(
                (solution.x[j] - expected).abs() < 1e-12,
                "lambda {lambda}, column {j}: {} vs {expected}",
                solution.x[j]
            );
        }
        assert_eq!(solution.status, Status::Solved);
    }
}

#[test]
fn identity_only_gives_soft_thresholding_of_b() {
    let dictionary = Dictionary::new(5, Normalization::Normalize);
    let b = [0.9, -0.2, 0.05, -0.7, 0.0];
    let solution = Homotopy::default()
        .solve(&Problem::lasso(&dictionary, &b, 0.1).unwrap())
        .unwrap();
    let expected = [0.8, -0.1, 0.0, -0.6, 0.0];
    for (got, want) in solution.e.iter().zip(expected) {
        assert!((got - want).abs() < 1e-14, "{got} vs {want}");
    }
    assert!(solution.x.is_empty());
}

#[test]
fn seeded_random_problems_satisfy_kkt() {
    let mut gen = Problems::new(2014);
    let shapes = [
        Shape::Random,
        Shape::Revisit,
        Shape::Duplicate,
        Shape::BIsColumn,
        Shape::ZeroObservation,
        Shape::RankDeficient,
    ];
    let mut worst = 0.0f64;
    let mut degenerate = 0;
    for case in 0..600 {
        let shape = shapes[case % shapes.len()];
        let n = gen.int(4, 256);
        let m = if case % 25 == 0 { 0 } else { gen.int(1, 2000) };
        let (dictionary, b) = gen.problem(shape, n, m);
        let lambda = 10f64.powf(gen.uniform(-3.0, 0.3));
        let identity = case % 3 != 0 || m == 0;
        let (kkt, status) = lasso_kkt_ok(&dictionary, &b, lambda, identity);
        worst = worst.max(kkt / lambda.max(1.0));
        degenerate += usize::from(status == Status::Degenerate);
        assert!(
            kkt <= 1e-8 * lambda.max(1.0),
            "case {case} {shape:?} n={n} m={m} lambda={lambda} identity={identity}: kkt {kkt} ({status:?})"
        );
    }
    eprintln!("worst relative KKT violation over 600 problems: {worst:e}");
    assert_eq!(degenerate, 0, "{degenerate} of 600 ended degenerate");
}

#[test]
fn lambda_just_below_a_breakpoint_with_general_norms_is_certified() {
    // 5 × 5, columns of norms 1e-3…1e3 as given, no identity block, λ a hair below each
    // breakpoint of the exact path (and above, and at it): every solve must end Solved with
    // an independent certificate, at the exact path's coefficients and Clarabel's objective.
    let (n, m) = (5, 5);
    let mut clarabel = ClarabelSolver::default();
    let (mut cases, mut before, mut worst, mut worst_before) = (0, 0, 0.0f64, 0.0f64);
    for seed in 0..40 {
        let (columns, dictionary, b) = exact_path::general_norms(seed, n, m, -3.0, 3.0);
        let atoms = exact_path::atoms(&columns, n, false);
        let knots = exact_path::breakpoints(&atoms, &b, 1e-9);
        for &knot in knots.iter().skip(1).filter(|k| **k > 1e-6) {
            for offset in [-1e-12, -1e-9, -1e-6, 0.0, 1e-9] {
                let lambda = knot * (1.0 + offset);
                let problem = Problem::lasso(&dictionary, &b, lambda)
                    .unwrap()
                    .without_identity();
                cases += 1;
                let path = unpolished().solve(&problem).unwrap();
                let ours = Homotopy::default().solve(&problem).unwrap();
                let exact = exact_path::solution(&atoms, &b, lambda);
                if path.status == Status::Solved {
                    assert_eq!(ours.x, path.x, "a certified path answer is kept as it is");
                } else {
                    before += 1;
                    let off = (0..m)
                        .map(|j| (path.x[j] - exact[j]).abs())
                        .fold(0.0, f64::max);
                    worst_before = worst_before.max(off);
                }
                let tolerance = 1e-8 * lambda.max(1.0);
                let independent = Certificate::lasso(&problem, lambda, &ours.x, &[]);
                let label = format!("seed {seed} λ = {knot} (1 + {offset})");
                assert_eq!(ours.status, Status::Solved, "{label}");
                assert!(ours.kkt_violation <= tolerance, "{label}");
                assert!(independent.kkt_violation <= tolerance, "{label}");
                // The answers agree in what they explain, ‖A(x − x*)‖₂ (at small λ a 5 × 5 of
                // norms 1e-3…1e3 is so ill-conditioned that coefficients within the KKT
                // tolerance may differ more).
                let mut fit = vec![0.0; n];
                for (j, column) in columns.iter().enumerate() {
                    for (f, a) in fit.iter_mut().zip(column) {
                        *f += (ours.x[j] - exact[j]) * a;
                    }
                }
                let error = fit.iter().map(|v| v * v).sum::<f64>().sqrt();
                worst = worst.max(error);
                let helper = Certificate::lasso(&problem, lambda, &exact, &[]).kkt_violation;
                assert!(
                    error <= 1e-5,
                    "{label}: {error:e} from the exact path (its KKT {helper:e}): {:?} vs {exact:?}",
                    ours.x
                );
                let reference = clarabel.solve(&problem).unwrap();
                let gap = (ours.objective - reference.objective).abs();
                assert!(
                    gap <= 1e-7 * reference.objective.abs().max(1.0),
                    "{label}: objective {} vs clarabel {}",
                    ours.objective,
                    reference.objective
                );
                assert!(ours.objective <= reference.objective + 1e-10 * reference.objective.abs());
            }
        }
    }
    eprintln!(
        "5×5 near breakpoints: {before} of {cases} uncertified by the path alone (its worst \
         coefficient {worst_before:e} from the exact path), 0 after the polish; worst \
         ‖A(x − x*)‖ to the exact path {worst:e}"
    );
}

#[test]
fn lambda_above_lambda0_gives_zero() {
    let mut gen = Problems::new(3);
    let (dictionary, b) = gen.problem(Shape::Random, 20, 50);
    let solution = Homotopy::default()
        .solve(&Problem::lasso(&dictionary, &b, 1.0).unwrap())
        .unwrap();
    // ‖Dᵀb‖∞ ≤ 1 for unit b and unit columns, so λ = 1 is at or above λ₀.
    assert!(solution.x.iter().chain(&solution.e).all(|v| *v == 0.0));
    assert_eq!(solution.steps, 0);
}

#[test]
fn warm_start_from_the_same_problem_is_accepted_and_identical() {
    let mut gen = Problems::new(11);
    let (dictionary, b) = gen.problem(Shape::Revisit, 48, 500);
    let problem = Problem::lasso(&dictionary, &b, 0.05).unwrap();
    let mut solver = Homotopy::default();
    let cold = solver.solve(&problem).unwrap();
    solver.warm_start(WarmStart::from_solution(&cold, 0));
    let warm = solver.solve(&problem).unwrap();
    assert!(warm.warm_started);
    assert_eq!(warm.steps, 0);
    for (a, b) in cold.x.iter().zip(&warm.x) {
        assert!((a - b).abs() < 1e-10);
    }
}

#[test]
fn wrong_warm_start_falls_back_to_the_path() {
    let mut gen = Problems::new(12);
    let (dictionary, b) = gen.problem(Shape::Random, 30, 200);
    let problem = Problem::lasso(&dictionary, &b, 0.05).unwrap();
    let mut solver = Homotopy::default();
    let reference = solver.solve(&problem).unwrap();
    solver.warm_start(WarmStart {
        atoms: vec![
            (Atom::Column(0), 1.0),
            (Atom::Column(1), -1.0),
            (Atom::Identity(2), 1.0),
        ],
    });
    let solution = solver.solve(&problem).unwrap();
    assert!(!solution.warm_started);
    assert!((solution.objective - reference.objective).abs() < 1e-12);
    assert!(solution.kkt_violation < 1e-9);
}

#[test]
fn bpdn_along_the_path_matches_lasso_residual() {
    let mut gen = Problems::new(5);
    for _ in 0..30 {
        let (dictionary, b) = gen.problem(Shape::Revisit, 32, 300);
        let lambda = gen.uniform(0.01, 0.3);
        let lasso = Homotopy::default()
            .solve(&Problem::lasso(&dictionary, &b, lambda).unwrap())
            .unwrap();
        let mut r = b.clone();
        l1place::engine::certificate::residual(&dictionary, &b, &lasso.x, &lasso.e, &mut r);
        let epsilon = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let bpdn = Homotopy::default()
            .solve(&Problem::new(&dictionary, &b, Formulation::Bpdn { epsilon }).unwrap())
            .unwrap();
        let rel = (bpdn.l1_norm() - lasso.l1_norm()).abs() / lasso.l1_norm().max(1e-12);
        assert!(rel < 1e-8, "l1 norms differ by {rel}");
    }
}

#[test]
fn malformed_input_gets_typed_errors() {
    let dictionary = Dictionary::from_col_major(2, 1, &[1.0, 0.0], Normalization::Require).unwrap();
    assert_eq!(
        Problem::lasso(&dictionary, &[1.0, 0.0], 0.0).unwrap_err(),
        EngineError::InvalidLambda(0.0)
    );
    assert!(matches!(
        Problem::lasso(&dictionary, &[1.0, 0.0], f64::NAN),
        Err(EngineError::InvalidLambda(v)) if v.is_nan()
    ));
    assert!(matches!(
        Problem::lasso(&dictionary, &[1.0, 0.0, 3.0], 0.1),
        Err(EngineError::DimensionMismatch {
            expected: 2,
            found: 3,
            ..
        })
    ));
    assert!(matches!(
        Problem::lasso(&dictionary, &[1.0, f64::INFINITY], 0.1),
        Err(EngineError::NonFinite { index: 1, .. })
    ));
    assert_eq!(
        Problem::new(
            &dictionary,
            &[1.0, 0.0],
            Formulation::Bpdn { epsilon: -1.0 }
        )
        .unwrap_err(),
        EngineError::InvalidEpsilon(-1.0)
    );
    assert_eq!(
        Dictionary::from_col_major(2, 2, &[1.0, 0.0, 0.0, 0.0], Normalization::Normalize)
            .unwrap_err(),
        EngineError::ZeroNormColumn(1)
    );
    assert!(matches!(
        Dictionary::from_col_major(2, 1, &[2.0, 0.0], Normalization::Require),
        Err(EngineError::NotUnitNorm { column: 0, .. })
    ));
    assert!(matches!(
        Dictionary::from_col_major(2, 1, &[f64::NAN, 0.0], Normalization::Normalize),
        Err(EngineError::NonFinite { .. })
    ));
    let empty = Dictionary::new(3, Normalization::Normalize);
    let problem = Problem::lasso(&empty, &[1.0, 0.0, 0.0], 0.1)
        .unwrap()
        .without_identity();
    assert_eq!(
        Homotopy::default().solve(&problem).unwrap_err(),
        EngineError::NoAtoms
    );
    let mut bad = Homotopy::new(HomotopySettings {
        pivot_tolerance: -1.0,
        ..Default::default()
    });
    let problem = Problem::lasso(&dictionary, &[1.0, 0.0], 0.1).unwrap();
    assert!(matches!(
        bad.solve(&problem),
        Err(EngineError::InvalidSetting {
            name: "pivot_tolerance",
            ..
        })
    ));
}
