//! The working-set engine: answers that need a second round equal the full path's, the
//! Huber/Schur form on long descriptors (n ≫ m) agrees with Clarabel while many identity atoms
//! enter and leave, general column norms, honest BPDN statuses, a degenerate cycle that ends
//! within its step bound, a sharded map that answers like the whole one, and a prefix of the map
//! (what an online map was earlier) that answers like that earlier map.

use crate::common;

use common::problems::{normalize, Problems, Shape};
use l1place::engine::{
    Certificate, ClarabelSolver, Dictionary, EngineError, Formulation, Homotopy, HomotopySettings,
    Normalization, Problem, ShardedMap, Solution, Solver, Status,
};

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
}

/// A solver whose first working set holds only the two best columns.
fn tiny_working_set() -> Homotopy {
    Homotopy::new(HomotopySettings {
        min_working_set: 2,
        max_working_set: 2,
        ..Default::default()
    })
}

/// A solver that runs the path on the whole map in one round.
fn whole_map() -> Homotopy {
    Homotopy::new(HomotopySettings {
        min_working_set: usize::MAX / 2,
        ..Default::default()
    })
}

#[test]
fn a_working_set_that_misses_the_answer_grows_until_certified() {
    let mut gen = Problems::new(91);
    let mut second_rounds = 0;
    for case in 0..40 {
        let (dictionary, b) = gen.problem(Shape::Random, 40, 300);
        let lambda = gen.uniform(0.005, 0.1);
        let identity = case % 2 == 0;
        let problem = Problem::lasso(&dictionary, &b, lambda)
            .unwrap()
            .with_identity(identity);
        let grown = tiny_working_set().solve(&problem).unwrap();
        let full = whole_map().solve(&problem).unwrap();
        let independent = Certificate::lasso(&problem, lambda, &grown.x, &grown.e);
        assert_eq!(grown.status, Status::Solved, "case {case}");
        assert!(
            independent.kkt_violation <= 1e-8 * lambda.max(1.0),
            "case {case}"
        );
        assert!(
            relative(grown.objective, full.objective) < 1e-10,
            "case {case}: {} vs {}",
            grown.objective,
            full.objective
        );
        for (a, b) in grown.x.iter().zip(&full.x) {
            assert!((a - b).abs() < 1e-7, "case {case}: {a} vs {b}");
        }
        // Aᵀb, then round 1's certificate over the whole map; later rounds may screen.
        assert!(
            grown.passes >= 2 && grown.passes <= grown.rounds + 1,
            "case {case}: {} passes in {} rounds",
            grown.passes,
            grown.rounds
        );
        if grown.rounds >= 2 {
            second_rounds += 1;
        }
    }
    assert!(
        second_rounds >= 20,
        "only {second_rounds} of 40 problems needed a second round"
    );
}

/// A solver that follows the path only (no active-set jump).
fn path_only() -> Homotopy {
    Homotopy::new(HomotopySettings {
        active_set_iterations: 0,
        ..Default::default()
    })
}

#[test]
fn a_grown_working_set_resumes_the_path_with_the_whole_map_answer() {
    // Path only and a four-column first working set: every later round resumes the previous
    // round's path inside the segment where a new column first reaches the bound.
    let mut gen = Problems::new(4848);
    let mut resumed_rounds = 0;
    for case in 0..40 {
        let shape = if case % 3 == 0 {
            Shape::Revisit
        } else {
            Shape::Random
        };
        let (dictionary, b) = gen.problem(shape, 24, 400);
        let identity = case % 2 == 0;
        let formulation = if case % 4 == 1 {
            Formulation::Bpdn {
                epsilon: gen.uniform(0.05, 0.3),
            }
        } else {
            Formulation::Lasso {
                lambda: gen.uniform(0.002, 0.05),
            }
        };
        let problem = Problem::new(&dictionary, &b, formulation)
            .unwrap()
            .with_identity(identity);
        let mut solver = Homotopy::new(HomotopySettings {
            min_working_set: 4,
            max_working_set: 4,
            active_set_iterations: 0,
            ..Default::default()
        });
        let grown = solver.solve(&problem).unwrap();
        let full = whole_map().solve(&problem).unwrap();
        assert_eq!(grown.status, Status::Solved, "case {case}");
        assert_eq!(full.status, Status::Solved, "case {case}");
        assert!(
            relative(grown.objective, full.objective) < 1e-9,
            "case {case}: {} vs {}",
            grown.objective,
            full.objective
        );
        for (a, b) in grown.x.iter().zip(&full.x) {
            assert!((a - b).abs() < 1e-6, "case {case}: {a} vs {b}");
        }
        resumed_rounds += grown.rounds - 1;
    }
    assert!(resumed_rounds >= 40, "only {resumed_rounds} later rounds");
}

#[test]
fn long_descriptors_with_many_innovation_atoms_agree_with_clarabel() {
    let mut gen = Problems::new(1260);
    let mut clarabel = ClarabelSolver::default();
    for (case, lambda) in [0.002, 0.005, 0.02].into_iter().enumerate() {
        // b is not explained by the map, so most of it is innovation (a new place).
        let (dictionary, b) = gen.problem(Shape::Random, 1260, 70);
        let problem = Problem::lasso(&dictionary, &b, lambda).unwrap();
        let reference = clarabel.solve(&problem).unwrap();
        let path = path_only().solve(&problem).unwrap();
        let jumped = Homotopy::default().solve(&problem).unwrap();
        let innovation = path.e.iter().filter(|v| **v != 0.0).count();
        assert!(
            innovation > 100,
            "case {case}: only {innovation} identity atoms active"
        );
        // The path pays a breakpoint per identity atom; the jump moves rows in bulk.
        assert!(path.steps > innovation, "case {case}: {} steps", path.steps);
        assert!(
            jumped.steps < innovation / 2,
            "case {case}: the jump took {} steps for {innovation} identity atoms",
            jumped.steps
        );
        for ours in [&path, &jumped] {
            assert_eq!(ours.status, Status::Solved, "case {case}");
            assert!(ours.kkt_violation <= 1e-8, "case {case}");
            assert!(
                relative(ours.objective, reference.objective) < 1e-7,
                "case {case}: {} vs clarabel {}",
                ours.objective,
                reference.objective
            );
        }
    }
}

#[test]
fn the_active_set_jump_and_the_path_give_the_same_answer() {
    // Revisits and new places at small and large λ, with and without the identity block: the
    // jump (or its fallback to the path) must end where the path ends, certified.
    let mut gen = Problems::new(4242);
    let mut jumped = 0;
    let cases = 60;
    for case in 0..cases {
        let shape = if case % 2 == 0 {
            Shape::Revisit
        } else {
            Shape::Random
        };
        // Rows outnumber the working set, where the jump is tried.
        let n = [160, 256, 600][case % 3];
        let (dictionary, b) = gen.problem(shape, n, 200 + 37 * case);
        let lambda = [0.002, 0.01, 0.05, 0.2][case % 4];
        let problem = Problem::lasso(&dictionary, &b, lambda)
            .unwrap()
            .with_identity(case % 5 != 0);
        let path = path_only().solve(&problem).unwrap();
        let ours = Homotopy::default().solve(&problem).unwrap();
        assert_eq!(ours.status, Status::Solved, "case {case}");
        assert_eq!(path.status, Status::Solved, "case {case}");
        assert!(
            relative(ours.objective, path.objective) < 1e-9,
            "case {case}: {} vs path {}",
            ours.objective,
            path.objective
        );
        for (a, b) in ours.x.iter().zip(&path.x) {
            assert!((a - b).abs() < 1e-7, "case {case}: {a} vs {b}");
        }
        jumped += usize::from(ours.steps < path.steps);
    }
    eprintln!("{jumped} of {cases} solves took the jump");
    assert!(
        jumped >= cases / 4,
        "only {jumped} of {cases} solves took the jump"
    );
}

#[test]
fn identity_atoms_also_leave_the_path() {
    // b = a column plus a sparse spike: rows clip early, then the column explains them and
    // most rows return to the quadratic part. The path must survive both directions.
    let mut gen = Problems::new(5);
    let (dictionary, _) = gen.problem(Shape::Random, 200, 30);
    let mut b = dictionary.column(3).to_vec();
    for (i, bi) in b.iter_mut().enumerate().take(20) {
        *bi += if i % 2 == 0 { 0.3 } else { -0.3 };
    }
    normalize(&mut b);
    let problem = Problem::lasso(&dictionary, &b, 0.001).unwrap();
    let ours = Homotopy::default().solve(&problem).unwrap();
    let reference = ClarabelSolver::default().solve(&problem).unwrap();
    assert_eq!(ours.status, Status::Solved);
    assert!(relative(ours.objective, reference.objective) < 1e-7);
}

#[test]
fn general_column_norms_are_solved_as_given() {
    // Norms 1e-3…1e3. Every solve must end Solved, certified independently and at Clarabel's
    // answer. The path alone left 8 of these 24 uncertified (Degenerate); the polish finishes
    // them (the count without it is printed).
    let mut clarabel = ClarabelSolver::default();
    let unpolished = Homotopy::new(HomotopySettings {
        polish_iterations: 0,
        ..Default::default()
    });
    // Seed 17 is the README's suite; 1717 a second one of the same kind.
    for seed in [17, 1717] {
        let mut gen = Problems::new(seed);
        let (mut solved, mut before, cases) = (0, 0, 24);
        for case in 0..cases {
            let (n, m) = if case % 3 == 0 { (30, 60) } else { (60, 30) };
            let mut data: Vec<f64> = (0..n * m).map(|_| gen.normal()).collect();
            for (j, column) in data.chunks_exact_mut(n).enumerate() {
                let scale = 10f64.powf(-3.0 + 6.0 * (j as f64) / (m as f64 - 1.0));
                column.iter_mut().for_each(|v| *v *= scale);
            }
            let dictionary =
                Dictionary::from_col_major(n, m, &data, Normalization::AsGiven).unwrap();
            assert_eq!(dictionary.column(0), &data[..n]);
            let b: Vec<f64> = (0..n).map(|_| gen.normal()).collect();
            let lambda = gen.uniform(0.01, 1.0);
            let identity = case % 2 == 0;
            let problem = Problem::lasso(&dictionary, &b, lambda)
                .unwrap()
                .with_identity(identity);
            let path = unpolished.clone().solve(&problem).unwrap();
            before += usize::from(path.status == Status::Solved);
            let ours = Homotopy::default().solve(&problem).unwrap();
            if path.status == Status::Solved {
                assert_eq!(
                    ours,
                    Solution {
                        seconds: ours.seconds,
                        ..path.clone()
                    },
                    "case {case}"
                );
            }
            assert!(ours.x.iter().chain(&ours.e).all(|v| v.is_finite()));
            assert_eq!(
                ours.status,
                Status::Solved,
                "case {case} ({:?} before)",
                path.status
            );
            let tolerance = 1e-8 * lambda.max(1.0);
            let independent = Certificate::lasso(&problem, lambda, &ours.x, &ours.e);
            assert!(ours.kkt_violation <= tolerance, "case {case}");
            assert!(independent.kkt_violation <= tolerance, "case {case}");
            solved += 1;
            let reference = clarabel.solve(&problem).unwrap();
            assert!(
                relative(ours.objective, reference.objective) < 1e-7,
                "case {case}: {} vs clarabel {}",
                ours.objective,
                reference.objective
            );
            // The coefficients agree with Clarabel's in what they explain (‖a_j‖·|Δx_j|).
            let mut worst = 0.0f64;
            for j in 0..m {
                let delta = (ours.x[j] - reference.x[j]).abs() * dictionary.column_norm(j);
                worst = worst.max(delta);
            }
            for (p, q) in ours.e.iter().zip(&reference.e) {
                worst = worst.max((p - q).abs());
            }
            assert!(
                worst < 1e-4,
                "case {case}: {worst:e} from clarabel's coefficients"
            );
        }
        eprintln!("general norms, seed {seed}: {before} of {cases} solved by the path alone");
        eprintln!("general norms, seed {seed}: {solved} of {cases} solved and certified");
        assert_eq!(solved, cases);
    }
    assert_eq!(
        Dictionary::from_col_major(2, 2, &[1.0, 2.0, 0.0, 0.0], Normalization::AsGiven)
            .unwrap_err(),
        EngineError::ZeroNormColumn(1)
    );
}

#[test]
fn columns_beyond_single_precision_are_still_screened_exactly() {
    // The passes over the map read its f32 copy, where columns of 1e-41 lose most of their
    // digits (a column beyond f32's range, which f64 cannot certify either, is in the mirror's
    // unit tests). Every answer must still be certified and the whole map's.
    let mut gen = Problems::new(23);
    let mut solved = 0;
    for case in 0..12 {
        let (n, m) = (30, 200);
        let mut data: Vec<f64> = (0..n * m).map(|_| gen.normal()).collect();
        for (j, column) in data.chunks_exact_mut(n).enumerate() {
            let scale = [1.0, 1e-41, 1e-3, 30.0][j % 4];
            column.iter_mut().for_each(|v| *v *= scale);
        }
        let dictionary = Dictionary::from_col_major(n, m, &data, Normalization::AsGiven).unwrap();
        let b: Vec<f64> = (0..n).map(|_| gen.normal()).collect();
        let lambda = gen.uniform(0.05, 0.5);
        let problem = Problem::lasso(&dictionary, &b, lambda)
            .unwrap()
            .with_identity(case % 2 == 0);
        let grown = tiny_working_set().solve(&problem).unwrap();
        let full = whole_map().solve(&problem).unwrap();
        if grown.status != Status::Solved {
            continue;
        }
        solved += 1;
        let independent = Certificate::lasso(&problem, lambda, &grown.x, &grown.e);
        assert!(
            independent.kkt_violation <= 1e-8 * lambda.max(1.0),
            "case {case}"
        );
        if full.status == Status::Solved {
            assert!(
                relative(grown.objective, full.objective) < 1e-9,
                "case {case}: {} vs {}",
                grown.objective,
                full.objective
            );
        }
    }
    assert!(solved >= 8, "only {solved} of 12 were certified");
}

#[test]
fn bpdn_reports_an_unreachable_epsilon_as_infeasible() {
    // Two columns in R³ and b with a component outside their span, no identity block.
    let dictionary = Dictionary::from_col_major(
        3,
        2,
        &[1.0, 0.0, 0.0, 0.6, 0.8, 0.0],
        Normalization::Require,
    )
    .unwrap();
    let b = [0.5, 0.5, 0.7];
    let distance = 0.7; // ‖b − proj(b)‖₂: the span is the first two coordinates.
    let solve = |epsilon: f64| {
        let problem = Problem::new(&dictionary, &b, Formulation::Bpdn { epsilon })
            .unwrap()
            .without_identity();
        Homotopy::default().solve(&problem).unwrap()
    };
    assert_eq!(solve(0.5 * distance).status, Status::Infeasible);
    let barely = solve(distance * (1.0 + 1e-9));
    assert_eq!(barely.status, Status::Solved);
    let mut r = b.to_vec();
    l1place::engine::certificate::residual(&dictionary, &b, &barely.x, &[], &mut r);
    let residual = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(residual <= distance * (1.0 + 1e-8), "residual {residual}");
    assert_eq!(solve(1.0).x, vec![0.0, 0.0]);
}

#[test]
fn a_degenerate_cycle_ends_within_the_step_bound() {
    // Forty copies of one column and of its negation, b on that column: every step ties.
    let n = 8;
    let mut column = vec![0.0; n];
    column[0] = 1.0;
    column[1] = 1.0;
    normalize(&mut column);
    let mut data = Vec::new();
    for copy in 0..80 {
        let sign = if copy % 2 == 0 { 1.0 } else { -1.0 };
        data.extend(column.iter().map(|v| sign * v));
    }
    let dictionary = Dictionary::from_col_major(n, 80, &data, Normalization::Require).unwrap();
    let mut b = column.clone();
    b[2] = 1e-3;
    normalize(&mut b);
    for identity in [true, false] {
        let problem = Problem::lasso(&dictionary, &b, 1e-4)
            .unwrap()
            .with_identity(identity);
        let solution = Homotopy::default().solve(&problem).unwrap();
        assert!(
            solution.steps <= 1_000,
            "identity {identity}: {} steps",
            solution.steps
        );
        assert!(solution.x.iter().chain(&solution.e).all(|v| v.is_finite()));
        assert!(matches!(
            solution.status,
            Status::Solved | Status::Degenerate
        ));
    }
}

#[test]
fn a_sharded_map_gives_the_whole_map_answer_bit_for_bit() {
    // The shards send only their top first correlations and, each round, the columns that can
    // reach λ with the largest bound of the rest: the answer must be the whole map's exactly.
    let mut gen = Problems::new(23);
    let mut rounds_seen = 0;
    for (shape, identity, lambda) in [
        (Shape::Revisit, true, 0.05),
        (Shape::Random, true, 0.02),
        (Shape::Revisit, false, 0.01),
        (Shape::Random, false, 0.05),
    ] {
        let (dictionary, b) = gen.problem(shape, 48, 3000);
        let lasso = Formulation::Lasso { lambda };
        let whole = Homotopy::default()
            .solve_on(&dictionary, &b, lasso, identity, None)
            .unwrap();
        for count in [1, 2, 7] {
            let shards = ShardedMap::split(&dictionary, count);
            let split = Homotopy::default()
                .solve_on(&shards, &b, lasso, identity, None)
                .unwrap();
            assert_eq!(split.status, Status::Solved, "{shape:?}, {count} shards");
            assert_eq!(split.x, whole.x, "{shape:?}, {count} shards");
            assert_eq!(split.e, whole.e);
            assert_eq!(split.kkt_violation, whole.kkt_violation);
            assert_eq!(split.objective, whole.objective);
            assert_eq!(split.duality_gap, whole.duality_gap);
            assert_eq!((split.steps, split.rounds), (whole.steps, whole.rounds));
            rounds_seen = rounds_seen.max(split.rounds);
        }
    }
    assert!(rounds_seen >= 2, "no solve needed a second round");
}

#[test]
fn correlations_handed_in_save_a_pass_and_change_nothing() {
    let mut gen = Problems::new(8);
    let (dictionary, b) = gen.problem(Shape::Revisit, 48, 2000);
    let mut c0 = vec![0.0; dictionary.cols()];
    l1place::engine::certificate::correlate(&dictionary, &b, &mut c0);
    let plain = Problem::lasso(&dictionary, &b, 0.05).unwrap();
    let handed = plain.with_correlations(&c0);
    let a = Homotopy::default().solve(&plain).unwrap();
    let c = Homotopy::default().solve(&handed).unwrap();
    assert_eq!(a.x, c.x);
    assert_eq!(c.passes + 1, a.passes);
    let short = plain.with_correlations(&c0[1..]);
    assert!(matches!(
        Homotopy::default().solve(&short),
        Err(EngineError::DimensionMismatch { .. })
    ));
}

#[test]
fn a_prefix_of_a_map_answers_as_the_map_it_was_and_forgotten_hints_as_a_new_solver() {
    let mut gen = Problems::new(31);
    let (n, m) = (48, 3000);
    let raw = gen.sphere_walk(n, m, 0.3);
    let dictionary = Dictionary::from_col_major(n, m, &raw, Normalization::Normalize).unwrap();
    let observations: Vec<Vec<f64>> = [400, 1700, 2999]
        .iter()
        .map(|&j| {
            let mut b: Vec<f64> = dictionary.column(j).iter().map(|v| v + 0.01).collect();
            normalize(&mut b);
            b
        })
        .collect();
    let lasso = Formulation::Lasso { lambda: 0.02 };
    let mut reused = Homotopy::default();
    for cols in [1, 700, 2000, 3000] {
        let earlier =
            Dictionary::from_col_major(n, cols, &raw[..n * cols], Normalization::Normalize)
                .unwrap();
        let prefix = dictionary.prefix(cols);
        for b in &observations {
            let fresh = Homotopy::default().solve(&Problem::lasso(&earlier, b, 0.02).unwrap());
            let fresh = fresh.unwrap();
            reused.forget_hints();
            let viewed = reused.solve_on(&prefix, b, lasso, true, None).unwrap();
            assert_eq!(viewed.status, Status::Solved);
            assert_eq!(
                (&viewed.x, &viewed.e),
                (&fresh.x, &fresh.e),
                "{cols} columns"
            );
            assert_eq!(viewed.steps, fresh.steps, "{cols} columns: the same path");
        }
    }
    assert_eq!(
        dictionary.prefix(5000).cols(),
        3000,
        "a prefix holds at most the map"
    );
}
