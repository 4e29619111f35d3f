//! The three applications built on the engine: loop closure, place categorization and
//! keyframe discovery. Tasks take descriptors and return records; they never print.

pub mod categorize;
pub mod keyframes;
pub mod loop_closure;

use serde::Serialize;

/// How a task reads an observation: through its sparse ℓ1 code, or the cosine
/// nearest-neighbour baseline through the same pipeline and evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Sparse ℓ1 representation over the dictionary plus identity.
    L1,
    /// Cosine nearest neighbour over the same candidates.
    Nn,
}
