//! [`MapState`]: everything a loop detector needs to continue where it stopped.

/// Everything a detector needs to continue where it stopped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapState {
    /// Descriptor length n.
    pub dimension: usize,
    /// Frames processed so far.
    pub frames: usize,
    /// Frame index of the first dictionary column.
    pub first_frame: usize,
    /// Dictionary columns (unit norm), column-major, n values each.
    pub columns: Vec<f64>,
    /// Descriptors of the frames still inside the temporal window, oldest first.
    pub pending: Vec<Vec<f64>>,
    /// Evidence of the last frames for the sequence score, oldest first, each as long as the
    /// dictionary was at that frame (empty for maps of format version 1).
    pub history: Vec<Vec<f64>>,
    /// Explained share `1 − ‖e‖₁/‖α‖₁` of the frames of `history`, oldest first (what the
    /// explained decision averages; empty for maps before format version 3).
    pub explained: Vec<f64>,
    /// The chain of hypotheses the last frames pointed to (empty for maps before format
    /// version 5).
    pub chain: ChainState,
    /// The atoms of every stored frame when frames are blocks of atoms (the loop detector's
    /// `atoms`): one block per dictionary column, then one per pending frame, each a list of
    /// unit descriptors of n values (empty with one atom per frame and for maps before format
    /// version 6).
    pub blocks: Vec<Vec<Vec<f64>>>,
    /// The τ limits of the run's frames so far, in order, which τ follows (the loop detector's
    /// `tau_floor`; empty when τ is fixed and for maps before format version 7).
    pub null_limits: Vec<f64>,
}

/// The chain of hypotheses the last frames pointed to, one step after another in one
/// direction (the loop detector's `chain_bonus`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChainState {
    /// Frame index of the last frame's hypothesis, if it had one.
    pub last: Option<usize>,
    /// The chain's direction along the map: 1 forwards, −1 backwards, 0 not yet known.
    pub direction: i8,
    /// The τ limits of the chain's frames, oldest first.
    pub limits: Vec<f64>,
    /// The hypotheses (frame indices) of the chain's frames, oldest first, one per limit.
    pub hypotheses: Vec<usize>,
}
