//! [`WarmStart`]: the support and signs of an earlier solution, tried before the cold path, and
//! [`Atom`], one column of `D = [A I]` that such a support names.

use super::Solution;

/// One atom of `D = [A I]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Atom {
    /// Column `j` of the dictionary A.
    Column(usize),
    /// Column `k` of the identity block (the innovation at row k).
    Identity(usize),
}

/// A support and signs guessed from an earlier solution, tried before the cold path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WarmStart {
    /// Atoms with the signs (±1) of their coefficients.
    pub atoms: Vec<(Atom, f64)>,
}

impl WarmStart {
    /// The support and signs of a solution; `column_shift` is subtracted from column indices
    /// (columns dropped from the front of the dictionary since) and columns that fell off are
    /// skipped.
    pub fn from_solution(solution: &Solution, column_shift: usize) -> Self {
        let columns = solution.x.iter().enumerate().filter(|(_, v)| **v != 0.0);
        let columns = columns
            .filter(|(j, _)| *j >= column_shift)
            .map(|(j, v)| (Atom::Column(j - column_shift), v.signum()));
        let identity = solution.e.iter().enumerate().filter(|(_, v)| **v != 0.0);
        let identity = identity.map(|(k, v)| (Atom::Identity(k), v.signum()));
        WarmStart {
            atoms: columns.chain(identity).collect(),
        }
    }
}
