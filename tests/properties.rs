//! Property-based tests (proptest): the readers (.npy, .csv, ground-truth pairs, maps) answer
//! any bytes with a value or a typed error and round-trip what they write; the engine, through
//! its public API only, answers any random lasso problem with a certified solution or a typed
//! error, and with general column norms (1e-3…1e3) near any breakpoint of its path, a
//! certified solution at Clarabel's objective. Failing cases are kept in
//! `tests/regressions/properties.txt` and replayed first.

use crate::exact_path;
use l1place::datasets::map::{ChainState, MapState, PlaceMap};
use l1place::datasets::{
    read_matrix, write_csv, write_npy, FeatureMatrix, GroundTruth, Orientation, Setting,
};

use l1place::engine::{
    Certificate, ClarabelSolver, Dictionary, Homotopy, HomotopySettings, Normalization, Problem,
    Solver, Status,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/regressions/properties.txt",
        ))),
        ..Config::default()
    }
}

fn matrix() -> impl Strategy<Value = FeatureMatrix> {
    (1usize..6, 1usize..6).prop_flat_map(|(rows, cols)| {
        proptest::collection::vec(-1e6f64..1e6, rows * cols).prop_map(move |data| FeatureMatrix {
            rows,
            cols,
            data,
        })
    })
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn matrices_round_trip_through_npy_and_csv(m in matrix(), rows_per_frame in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let orientation = if rows_per_frame { Orientation::RowPerFrame } else { Orientation::ColumnPerFrame };
        let npy = dir.path().join("m.npy");
        write_npy(&npy, &m, orientation).unwrap();
        prop_assert_eq!(&read_matrix(&npy, orientation).unwrap(), &m);
        let csv = dir.path().join("m.csv");
        write_csv(&csv, &m, orientation).unwrap();
        prop_assert_eq!(&read_matrix(&csv, orientation).unwrap(), &m);
    }

    #[test]
    fn matrix_readers_answer_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400), npy in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(if npy { "x.npy" } else { "x.csv" });
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = read_matrix(&path, Orientation::RowPerFrame) {
            prop_assert!(!e.to_string().is_empty());
        }
    }

    #[test]
    fn pairs_csv_answers_any_text(text in "[0-9,. \\-e\\n#a-z]{0,200}") {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gt.csv");
        std::fs::write(&path, &text).unwrap();
        if let Ok(truth) = GroundTruth::from_pairs_csv(&path, Setting::Loop, 10, 10) {
            prop_assert_eq!(truth.frames, 10);
        }
    }

    #[test]
    fn ground_truth_pairs_round_trip(pairs in proptest::collection::vec((0usize..20, 0usize..20), 0..60)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gt.csv");
        let truth = GroundTruth::from_pairs(Setting::Match, 20, 20, pairs);
        truth.write_pairs_csv(&path).unwrap();
        prop_assert_eq!(GroundTruth::from_pairs_csv(&path, Setting::Match, 20, 20).unwrap(), truth);
    }

    #[test]
    fn maps_round_trip(
        n in 1usize..6,
        columns in 0usize..8,
        pending in 0usize..4,
        history in proptest::collection::vec(proptest::collection::vec(prop_oneof![Just(0.0), -1.0f64..1.0], 0..8), 0..4),
        seed in any::<u64>(),
    ) {
        let value = |k: usize| ((seed.wrapping_add(k as u64 * 2654435761) % 1000) as f64) / 1000.0 - 0.5;
        let history: Vec<Vec<f64>> = history.into_iter().map(|mut h| { h.truncate(columns); h }).collect();
        let map = PlaceMap {
            sources: Vec::new(),
            spec: "file".into(),
            ids: (0..columns + pending).map(|k| format!("frame-{k}")).collect(),
            settings_json: "{}".into(),
            state: MapState {
                dimension: n,
                frames: columns + pending,
                first_frame: 0,
                columns: (0..columns * n).map(value).collect(),
                pending: (0..pending).map(|p| (0..n).map(|k| value(1000 + p * n + k)).collect()).collect(),
                history,
                explained: Vec::new(),
                chain: ChainState {
                    last: Some(columns + pending),
                    direction: -1,
                    limits: vec![0.5, 0.25, value(7)],
                    hypotheses: vec![0, 1, columns],
                },
                blocks: (0..columns + pending)
                    .map(|k| (0..1 + k % 3).map(|a| (0..n).map(|i| value(5000 + (k * 3 + a) * n + i)).collect()).collect())
                    .collect(),
                null_limits: (0..columns + 2).map(|k| value(9000 + k)).collect(),
            },
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.map");
        map.save(&path).unwrap();
        prop_assert_eq!(PlaceMap::load(&path).unwrap(), map);
    }

    #[test]
    fn map_reader_answers_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..300), prefix in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.map");
        let mut bytes = bytes;
        if prefix && bytes.len() >= 12 {
            bytes[..8].copy_from_slice(b"L1PLMAP\0");
            bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
        }
        std::fs::write(&path, &bytes).unwrap();
        if let Ok(map) = PlaceMap::load(&path) {
            prop_assert!(map.inconsistency().is_none());
        }
    }
}

/// A random lasso problem: n rows, m columns (some possibly duplicated or zero), b, λ.
fn problem() -> impl Strategy<Value = (usize, usize, Vec<f64>, Vec<f64>, f64)> {
    (1usize..12, 1usize..30).prop_flat_map(|(n, m)| {
        (
            Just(n),
            Just(m),
            proptest::collection::vec(prop_oneof![8 => -1.0f64..1.0, 1 => Just(0.0)], n * m),
            proptest::collection::vec(-1.0f64..1.0, n),
            prop_oneof![1e-4f64..1e-2, 1e-2f64..2.0],
        )
    })
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn random_lasso_problems_are_certified_or_a_typed_error((n, m, data, b, lambda) in problem()) {
        let Ok(dictionary) = Dictionary::from_col_major(n, m, &data, Normalization::Normalize) else {
            return Ok(()); // a zero column: a typed error, as it should be
        };
        let problem = match Problem::lasso(&dictionary, &b, lambda) {
            Ok(p) => p,
            Err(e) => { prop_assert!(!e.to_string().is_empty()); return Ok(()); }
        };
        let solution = match Homotopy::default().solve(&problem) {
            Ok(s) => s,
            Err(e) => { prop_assert!(!e.to_string().is_empty()); return Ok(()); }
        };
        prop_assert!(solution.x.iter().chain(&solution.e).all(|v| v.is_finite()));
        prop_assert!(
            matches!(solution.status, Status::Solved | Status::Degenerate),
            "status {:?}", solution.status
        );
        let scale = b.iter().map(|v| v.abs()).fold(1.0, f64::max);
        prop_assert!(
            solution.kkt_violation <= 1e-7 * scale.max(lambda),
            "{:?} with KKT violation {} (λ = {lambda})", solution.status, solution.kkt_violation
        );
    }
}

/// Our answer is not above Clarabel's objective (an upper bound on the optimum, up to
/// Clarabel's own accuracy) and reports the objective of its own `x`, `e` (recomputed
/// independently). Any `x`, `e` is feasible, so an objective below Clarabel's is Clarabel
/// stopping early (saved cases: 6e-7 above the optimum), not an error; optimality itself is
/// the KKT certificate asserted beside this check.
fn agrees_with_clarabel(ours: f64, independent: &Certificate, clarabel: f64) -> bool {
    let scale = clarabel.abs().max(1.0);
    ours <= clarabel + 1e-10 * scale && (ours - independent.objective).abs() <= 1e-10 * scale
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn general_norm_problems_near_breakpoints_are_certified(
        seed in any::<u64>(),
        n in 2usize..9,
        m in 1usize..10,
        identity in any::<bool>(),
        knot in any::<prop::sample::Index>(),
        offset in prop::sample::select(vec![-1e-6, -1e-9, -1e-12, 0.0, 1e-12, 1e-9]),
    ) {
        let (columns, dictionary, b) = exact_path::general_norms(seed, n, m, -3.0, 3.0);
        let atoms = exact_path::atoms(&columns, n, identity);
        let knots = exact_path::breakpoints(&atoms, &b, 1e-6);
        // A breakpoint below λ₀ (λ₀ itself when the path has no other).
        let lambda = knots[if knots.len() > 1 { 1 + knot.index(knots.len() - 1) } else { 0 }]
            * (1.0 + offset);
        prop_assume!(lambda > 0.0);
        let problem = Problem::lasso(&dictionary, &b, lambda).unwrap().with_identity(identity);
        let ours = Homotopy::default().solve(&problem).unwrap();
        let tolerance = 1e-8 * lambda.max(1.0);
        prop_assert_eq!(ours.status, Status::Solved, "λ = {} (1 + {})", lambda, offset);
        prop_assert!(ours.kkt_violation <= tolerance);
        let independent = Certificate::lasso(&problem, lambda, &ours.x, &ours.e);
        prop_assert!(independent.kkt_violation <= tolerance, "KKT {}", independent.kkt_violation);
        let reference = ClarabelSolver::default().solve(&problem).unwrap();
        prop_assert!(
            agrees_with_clarabel(ours.objective, &independent, reference.objective),
            "objective {} (recomputed {}) vs clarabel {}",
            ours.objective, independent.objective, reference.objective
        );
    }
}

/// The same family on fixed seeds, with the count the path alone left uncertified.
#[test]
fn seeded_general_norm_family_near_breakpoints_is_certified() {
    let unpolished = Homotopy::new(HomotopySettings {
        polish_iterations: 0,
        ..Default::default()
    });
    let offsets = [-1e-6, -1e-9, -1e-12, 0.0, 1e-12, 1e-9];
    let (mut cases, mut before) = (0, 0);
    for seed in 0..300u64 {
        let n = 2 + (seed as usize * 7) % 7;
        let m = 1 + (seed as usize * 5) % 9;
        let identity = seed % 2 == 0;
        let (columns, dictionary, b) = exact_path::general_norms(1000 + seed, n, m, -3.0, 3.0);
        let atoms = exact_path::atoms(&columns, n, identity);
        let knots = exact_path::breakpoints(&atoms, &b, 1e-6);
        for (k, &knot) in knots.iter().enumerate().skip(1) {
            let lambda = knot * (1.0 + offsets[(seed as usize + k) % offsets.len()]);
            let problem = Problem::lasso(&dictionary, &b, lambda)
                .unwrap()
                .with_identity(identity);
            cases += 1;
            let path = unpolished.clone().solve(&problem).unwrap();
            before += usize::from(path.status != Status::Solved);
            let ours = Homotopy::default().solve(&problem).unwrap();
            let label = format!("seed {seed} n {n} m {m} identity {identity} λ {lambda}");
            let tolerance = 1e-8 * lambda.max(1.0);
            assert_eq!(ours.status, Status::Solved, "{label}");
            let independent = Certificate::lasso(&problem, lambda, &ours.x, &ours.e);
            assert!(independent.kkt_violation <= tolerance, "{label}");
            if path.status == Status::Solved {
                assert_eq!(ours.x, path.x, "{label}");
                assert_eq!(ours.e, path.e, "{label}");
            }
            let reference = ClarabelSolver::default().solve(&problem).unwrap();
            assert!(
                agrees_with_clarabel(ours.objective, &independent, reference.objective),
                "{label}: objective {} (recomputed {}) vs clarabel {}",
                ours.objective,
                independent.objective,
                reference.objective
            );
        }
    }
    eprintln!("general norms near breakpoints: {before} of {cases} uncertified by the path alone, 0 after the polish");
}
