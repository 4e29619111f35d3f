//! The three applications built on the engine: loop closure, place categorization and
//! keyframe discovery. Tasks take descriptors and return records; they never print.

pub mod blocks;
pub mod categorize;
pub mod content_stride;
pub mod coverage;
pub mod fusion;
pub mod keyframer;
pub mod keyframes;
pub mod loop_closure;
pub mod places;
pub mod regions;
pub mod route;

use serde::{Deserialize, Serialize};

/// How a task reads an observation: through its sparse ℓ1 code, or the cosine
/// nearest-neighbour baseline through the same pipeline and evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Sparse ℓ1 representation over the dictionary plus identity.
    L1,
    /// Cosine nearest neighbour over the same candidates.
    Nn,
}

/// Why a frame's descriptor was refused.
pub(crate) enum DescriptorFault {
    /// It has `found` values where the map holds `expected`.
    Length { expected: usize, found: usize },
    /// NaN/∞ entries.
    Invalid(crate::engine::EngineError),
    /// All zeros: nothing to normalise.
    ZeroNorm,
}

/// `d / ‖d‖₂` after checking its length, finiteness and non-zero norm.
pub(crate) fn unit_descriptor(
    descriptor: &[f64],
    expected: usize,
) -> Result<Vec<f64>, DescriptorFault> {
    if descriptor.len() != expected {
        return Err(DescriptorFault::Length {
            expected,
            found: descriptor.len(),
        });
    }
    crate::engine::check_finite("descriptor", descriptor).map_err(DescriptorFault::Invalid)?;
    let norm = descriptor.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm == 0.0 {
        return Err(DescriptorFault::ZeroNorm);
    }
    Ok(descriptor.iter().map(|v| v / norm).collect())
}
