//! Lasso solutions at several λ from one descent ([`PathCheckpoints`]): on random problems
//! (proptest) every λ's answer is certified and equals the separate [`Homotopy`] solve at that
//! λ, through the path alone and through the active-set jump alike; malformed input is a typed
//! error; and the categorizer's grid of records equals its record at each λ.

use crate::common;

use common::problems::{Problems, Shape};
use l1place::engine::{
    Certificate, EngineError, Homotopy, HomotopySettings, PathCheckpoints, Problem, Solver, Status,
};
use l1place::tasks::categorize::{CategorizeSettings, Categorizer, Method, Rule};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

/// Settings with a working set of `width` columns at most (narrow: the jump and several
/// rounds are exercised on small problems), the jump allowed or not.
fn settings(width: usize, jump: bool) -> HomotopySettings {
    HomotopySettings {
        min_working_set: width.min(4),
        max_working_set: width,
        active_set_iterations: if jump { 128 } else { 0 },
        ..Default::default()
    }
}

/// `λ₀ = ‖[A I]ᵀb‖∞` (or `‖Aᵀb‖∞` without the identity).
fn lambda_zero(problem: &Problem<'_>) -> f64 {
    let (dictionary, b) = (problem.dictionary(), problem.observation());
    let columns = (0..dictionary.cols())
        .map(|j| {
            let c: f64 = dictionary.column(j).iter().zip(b).map(|(a, v)| a * v).sum();
            c.abs()
        })
        .fold(0.0, f64::max);
    let rows = match problem.has_identity() {
        true => b.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        false => 0.0,
    };
    columns.max(rows)
}

/// 96 cases; failing ones kept in `tests/regressions/checkpoints.txt` and replayed first.
fn config() -> Config {
    Config {
        cases: 96,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/regressions/checkpoints.txt",
        ))),
        ..Config::default()
    }
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        4 => Just(Shape::Random),
        2 => Just(Shape::Revisit),
        1 => Just(Shape::BIsColumn),
        1 => Just(Shape::Duplicate),
        1 => Just(Shape::RankDeficient),
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn every_checkpoint_is_the_separate_solve_at_its_lambda(
        seed in any::<u64>(),
        shape in shape(),
        n in 4usize..48,
        m in 2usize..80,
        identity in any::<bool>(),
        width in prop_oneof![Just(3usize), Just(8), Just(128)],
        jump in any::<bool>(),
        fractions in proptest::collection::vec(0.01f64..0.95, 1..6),
    ) {
        let (dictionary, b) = Problems::new(seed).problem(shape, n, m);
        let problem = Problem::lasso(&dictionary, &b, 1.0).unwrap().with_identity(identity);
        let lambda0 = lambda_zero(&problem);
        prop_assume!(lambda0 > 1e-9);
        let lambdas: Vec<f64> = fractions.iter().map(|f| f * lambda0).collect();
        let mut descent = PathCheckpoints::default();
        descent.fallback.settings = settings(width, jump);
        let solutions = descent.solve(&dictionary, &b, &lambdas, identity).unwrap();
        prop_assert_eq!(solutions.len(), lambdas.len());
        // Duplicate or dependent columns make the coefficients non-unique: only the objective is.
        let unique = matches!(shape, Shape::Random | Shape::Revisit | Shape::BIsColumn);
        for (solution, &lambda) in solutions.iter().zip(&lambdas) {
            let at = Problem::lasso(&dictionary, &b, lambda).unwrap().with_identity(identity);
            let separate = Homotopy::default().solve(&at).unwrap();
            if separate.status != Status::Solved {
                // Ill-posed to the tolerance: the separate solve's own verdict stands.
                continue;
            }
            prop_assert_eq!(solution.status, Status::Solved, "λ = {}", lambda);
            let independent = Certificate::lasso(&at, lambda, &solution.x, &solution.e);
            prop_assert!(independent.kkt_violation <= 1e-8 * lambda.max(1.0),
                "λ = {lambda}: KKT violation {}", independent.kkt_violation);
            let objective = (solution.objective - separate.objective).abs();
            prop_assert!(objective <= 1e-10 * separate.objective.max(1e-3),
                "λ = {lambda}: objective {} against {}", solution.objective, separate.objective);
            if unique {
                let gap = solution.x.iter().chain(&solution.e)
                    .zip(separate.x.iter().chain(&separate.e))
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
                prop_assert!(gap <= 1e-9, "λ = {lambda}: coefficients differ by {gap}");
            }
        }
    }
}

#[test]
fn long_observations_with_many_innovation_atoms_take_the_jump_and_agree() {
    let mut rng = Problems::new(41);
    for _ in 0..6 {
        let (dictionary, b) = rng.problem(Shape::Revisit, 300, 400);
        let problem = Problem::lasso(&dictionary, &b, 1.0).unwrap();
        let lambda0 = lambda_zero(&problem);
        let lambdas: Vec<f64> = [0.2, 0.15, 0.1, 0.07, 0.04].map(|f| f * lambda0).to_vec();
        let solutions = PathCheckpoints::default()
            .solve(&dictionary, &b, &lambdas, true)
            .unwrap();
        for (solution, &lambda) in solutions.iter().zip(&lambdas) {
            let at = Problem::lasso(&dictionary, &b, lambda).unwrap();
            let separate = Homotopy::default().solve(&at).unwrap();
            assert_eq!(separate.status, Status::Solved);
            assert_eq!(solution.status, Status::Solved);
            let gap = (solution.x.iter().chain(&solution.e))
                .zip(separate.x.iter().chain(&separate.e))
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(gap <= 1e-9, "λ = {lambda}: coefficients differ by {gap}");
        }
    }
}

#[test]
fn malformed_lambdas_and_observations_are_typed_errors() {
    let (dictionary, b) = Problems::new(3).problem(Shape::Random, 8, 12);
    let mut descent = PathCheckpoints::default();
    for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let answer = descent.solve(&dictionary, &b, &[0.1, bad], true);
        assert!(
            matches!(answer, Err(EngineError::InvalidLambda(_))),
            "λ = {bad}: {answer:?}"
        );
    }
    let short = descent.solve(&dictionary, &b[..5], &[0.1], true);
    assert!(matches!(short, Err(EngineError::DimensionMismatch { .. })));
    let mut nan = b.clone();
    nan[2] = f64::NAN;
    let answer = descent.solve(&dictionary, &nan, &[0.1], true);
    assert!(matches!(answer, Err(EngineError::NonFinite { .. })));
    assert!(descent
        .solve(&dictionary, &b, &[], true)
        .unwrap()
        .is_empty());
}

#[test]
fn the_categorizer_grid_equals_its_record_at_each_lambda() {
    let mut rng = Problems::new(17);
    let (n, classes) = (40, 4);
    let centres: Vec<Vec<f64>> = (0..classes).map(|_| rng.unit(n)).collect();
    let sample = |rng: &mut Problems, c: usize| -> Vec<f64> {
        let mut v: Vec<f64> = (0..n).map(|k| centres[c][k] + 0.4 * rng.normal()).collect();
        common::problems::normalize(&mut v);
        v
    };
    let labels: Vec<usize> = (0..classes * 10).map(|i| i % classes).collect();
    let train: Vec<Vec<f64>> = labels.iter().map(|&c| sample(&mut rng, c)).collect();
    let test: Vec<Vec<f64>> = (0..24).map(|i| sample(&mut rng, i % classes)).collect();
    let grid = [0.3, 0.04, 0.2, 0.1];
    for (method, rule) in [
        (Method::L1, Rule::Sum),
        (Method::L1, Rule::Residual),
        (Method::Nn, Rule::Sum),
    ] {
        let settings = CategorizeSettings {
            method,
            rule,
            ..Default::default()
        };
        let model = Categorizer::new(settings.clone(), &train, &labels, classes, None).unwrap();
        let grids = model.classify_all_grid(&test, &grid).unwrap();
        assert_eq!(grids.len(), test.len());
        for (g, &lambda) in grid.iter().enumerate() {
            let at = CategorizeSettings {
                lambda,
                ..settings.clone()
            };
            let single = Categorizer::new(at, &train, &labels, classes, None).unwrap();
            for (one, records) in single
                .classify_all(&test, &|| {})
                .unwrap()
                .iter()
                .zip(&grids)
            {
                let two = &records[g];
                assert_eq!((one.sample, one.prediction), (two.sample, two.prediction));
                let gap = (one.scores.iter().zip(&two.scores))
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
                assert!(
                    gap <= 1e-9,
                    "{method:?} {rule:?} λ {lambda}: scores differ by {gap}"
                );
                let energy = (one.innovation_norm - two.innovation_norm).abs();
                assert!(energy <= 1e-9, "λ {lambda}: innovation differs by {energy}");
            }
        }
    }
}
