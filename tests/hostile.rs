//! Hostile input. Readers fed seeded random garbage and mutated valid files answer with a typed
//! error, never a panic; the engine on numerically nasty problems (near-duplicate columns,
//! wildly scaled columns, b almost orthogonal to everything, λ just below λ₀) returns a finite
//! solved solution with its certificate (the polish finishes a path that degenerates, so none
//! of these well-posed problems may end `Degenerate`).

use crate::common;

use common::problems::{normalize, Problems};
use l1place::datasets::{read_matrix, write_npy, FeatureMatrix, GroundTruth, Orientation, Setting};
use l1place::engine::{Dictionary, Homotopy, Normalization, Problem, Solver, Status};
use l1place::features::load_grey;
use std::path::Path;

/// Calls `read` on many garbage and mutated versions of `valid`, written to `path`.
fn survives(path: &Path, valid: &[u8], read: impl Fn(&Path)) {
    let mut gen = Problems::new(99);
    let mut inputs: Vec<Vec<u8>> = (0..valid.len().min(200))
        .map(|k| valid[..k].to_vec())
        .collect();
    for _ in 0..200 {
        let mut v = valid.to_vec();
        for _ in 0..gen.int(1, 4) {
            if !v.is_empty() {
                let at = gen.int(0, v.len() - 1);
                v[at] = gen.int(0, 255) as u8;
            }
        }
        inputs.push(v);
        let len = gen.int(0, 300);
        inputs.push((0..len).map(|_| gen.int(0, 255) as u8).collect());
    }
    for bytes in inputs {
        std::fs::write(path, &bytes).unwrap();
        read(path);
    }
}

#[test]
fn matrix_readers_never_panic_on_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("m.npy");
    let matrix = FeatureMatrix {
        rows: 3,
        cols: 4,
        data: (0..12).map(f64::from).collect(),
    };
    write_npy(&npy, &matrix, Orientation::RowPerFrame).unwrap();
    let valid = std::fs::read(&npy).unwrap();
    survives(&npy, &valid, |p| {
        let _ = read_matrix(p, Orientation::RowPerFrame);
    });
    let csv = dir.path().join("m.csv");
    survives(&csv, b"1,2,3\n4,5,6\n7,8,9e300\n-1,0.5,1e-300\n", |p| {
        let _ = read_matrix(p, Orientation::ColumnPerFrame);
    });
}

#[test]
fn ground_truth_and_image_readers_never_panic_on_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("gt.csv");
    survives(&pairs, b"1,0\n2,0\n3,1\n", |p| {
        let _ = GroundTruth::from_pairs_csv(p, Setting::Loop, 4, 4);
    });
    let bmp = dir.path().join("gt.bmp");
    let image = image::GrayImage::from_fn(4, 4, |x, y| image::Luma([if x < y { 255 } else { 0 }]));
    image.save(&bmp).unwrap();
    let valid = std::fs::read(&bmp).unwrap();
    survives(&bmp, &valid, |p| {
        let _ = GroundTruth::from_matrix_image(p, Setting::Loop, 4, 4);
        let _ = load_grey(p);
    });
}

/// Solves and checks the result; returns whether it was `Degenerate`.
fn assert_certified_or_degenerate(
    dictionary: &Dictionary,
    b: &[f64],
    lambda: f64,
    what: &str,
) -> bool {
    let problem = Problem::lasso(dictionary, b, lambda).unwrap();
    let solution = Homotopy::default().solve(&problem).unwrap();
    assert!(
        solution.x.iter().chain(&solution.e).all(|v| v.is_finite())
            && solution.objective.is_finite(),
        "{what}: non-finite solution"
    );
    match solution.status {
        Status::Solved => assert!(
            solution.kkt_violation <= 1e-8 * lambda.max(1.0),
            "{what}: Solved but KKT {}",
            solution.kkt_violation
        ),
        Status::Degenerate => return true,
        other => panic!("{what}: status {other:?}"),
    }
    false
}

#[test]
fn engine_survives_numerically_hostile_problems() {
    let mut gen = Problems::new(1234);
    let mut degenerate = 0;
    let mut solves = 0;
    for case in 0..40 {
        let n = gen.int(4, 64);
        let m = gen.int(2, 300);
        // Near-duplicate columns: cosine 1 − 1e-12 between pairs.
        let mut data = Vec::with_capacity(n * m);
        for _ in 0..m / 2 {
            let a = gen.unit(n);
            let mut b = a.clone();
            let tweak = gen.unit(n);
            b.iter_mut().zip(&tweak).for_each(|(x, t)| *x += 1.4e-6 * t);
            normalize(&mut b);
            data.extend(a);
            data.extend(b);
        }
        let cols = data.len() / n;
        // Wildly different scales before normalisation.
        for (k, column) in data.chunks_mut(n).enumerate() {
            let scale = 10f64.powi((k % 13) as i32 - 6);
            column.iter_mut().for_each(|v| *v *= scale);
        }
        let dictionary =
            Dictionary::from_col_major(n, cols, &data, Normalization::Normalize).unwrap();
        // b close to a column, and λ just below λ₀.
        let mut b = dictionary.column(gen.int(0, cols - 1)).to_vec();
        b.iter_mut().for_each(|v| *v += 1e-9 * gen.normal());
        let mut correlations = vec![0.0; cols];
        l1place::engine::certificate::correlate(&dictionary, &b, &mut correlations);
        let lambda0 = correlations
            .iter()
            .chain(&b)
            .fold(0.0f64, |acc, v| acc.max(v.abs()));
        degenerate += usize::from(assert_certified_or_degenerate(
            &dictionary,
            &b,
            lambda0 * (1.0 - 1e-12),
            &format!("case {case}: λ just below λ₀"),
        ));
        degenerate += usize::from(assert_certified_or_degenerate(
            &dictionary,
            &b,
            0.01,
            &format!("case {case}: near duplicates"),
        ));
        // b almost orthogonal to every column: project the columns out of a random vector.
        let mut orthogonal = gen.unit(n);
        for j in 0..cols.min(n / 2) {
            let a = dictionary.column(j);
            let p: f64 = a.iter().zip(&orthogonal).map(|(x, y)| x * y).sum();
            orthogonal.iter_mut().zip(a).for_each(|(o, x)| *o -= p * x);
        }
        normalize(&mut orthogonal);
        degenerate += usize::from(assert_certified_or_degenerate(
            &dictionary,
            &orthogonal,
            0.05,
            &format!("case {case}: orthogonal b"),
        ));
        solves += 3;
    }
    eprintln!("hostile problems: {degenerate} of {solves} solves Degenerate");
    // The polish finishes a degenerate path (issue 27): none of these well-posed problems may
    // end Degenerate, near-duplicate atoms included.
    assert_eq!(
        degenerate, 0,
        "{degenerate} of {solves} hostile solves were Degenerate"
    );
}
