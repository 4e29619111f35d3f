//! The path module's own tests: thread safety of its state, and the tiled transpose.

use crate::engine::dense::transpose;

#[test]
fn the_solver_state_can_be_shared_between_threads() {
    fn shared<T: Send + Sync>() {}
    shared::<super::Candidates>();
    shared::<super::SupportPath>();
    shared::<crate::engine::homotopy::Homotopy>();
}

#[test]
fn tiled_transpose_matches_the_definition() {
    for (n, w) in [(1, 1), (3, 8), (5, 9), (17, 23), (4, 0)] {
        let cols: Vec<f64> = (0..n * w).map(|v| v as f64).collect();
        let mut rows = vec![f64::NAN; n * w];
        transpose(&cols, n, w, &mut rows);
        for i in 0..n {
            for p in 0..w {
                assert_eq!(rows[i * w + p], cols[p * n + i], "n {n} w {w} ({i}, {p})");
            }
        }
    }
}
