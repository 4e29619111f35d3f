//! The ℓ1 engine alone: a dictionary of earlier observations, one new observation, and the
//! sparse code that says which of them it revisits, with the certificate that the code is
//! optimal. `cargo run --release --example engine`.

use l1place::engine::{Dictionary, EngineError, Homotopy, Normalization, Problem, Solver};

/// Which column the observation revisits, and its share of unexplained (innovation) energy.
pub fn revisited_column() -> Result<(usize, f64), EngineError> {
    // Five observations of 6 values, one per column (normalised on entry).
    let columns: [[f64; 6]; 5] = [
        [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, 1.0],
    ];
    let a: Vec<f64> = columns.iter().flatten().copied().collect();
    let dictionary = Dictionary::from_col_major(6, 5, &a, Normalization::Normalize)?;

    // The new observation: the fourth column again, a little noisy.
    let b = [0.02, 0.0, 0.01, 0.69, 0.71, 0.03];

    // min ½‖b − A x − e‖² + λ (‖x‖₁ + ‖e‖₁): the code x over the columns, e the innovation.
    let lambda = 0.05;
    let solution = Homotopy::default().solve(&Problem::lasso(&dictionary, &b, lambda)?)?;
    let best = (0..5)
        .max_by(|&i, &j| solution.x[i].abs().total_cmp(&solution.x[j].abs()))
        .unwrap_or(0);
    // The optimality certificate: the KKT conditions hold to rounding.
    assert!(solution.kkt_violation < 1e-9, "not certified");
    Ok((best, solution.innovation_share()))
}

pub fn main() -> Result<(), EngineError> {
    let (best, innovation) = revisited_column()?;
    println!("the observation revisits column {best} (innovation share {innovation:.3})");
    Ok(())
}
