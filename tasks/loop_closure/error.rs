//! Errors of the loop-closure task, each naming the frame or setting it is about.

use crate::engine::EngineError;

/// Errors of the loop-closure task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// τ must lie in [0, 1].
    #[error("tau must be in [0, 1], got {0}")]
    InvalidTau(f64),
    /// λ must be finite and > 0.
    #[error("lambda must be finite and > 0, got {0}")]
    InvalidLambda(f64),
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: String,
        /// Why.
        reason: &'static str,
    },
    /// A change names no setting.
    #[error("{name} is not a loop setting (settings: {known})")]
    UnknownSetting {
        /// The name given.
        name: String,
        /// Every setting's name, comma-separated.
        known: String,
    },
    /// A change's value does not read as its setting's type.
    #[error("setting {name}: {reason}")]
    BadSettingValue {
        /// The setting's name.
        name: String,
        /// Why it does not read (serde's message).
        reason: String,
    },
    /// Stored settings that are not a settings object.
    #[error("settings: {0}")]
    InvalidSettingsJson(String),
    /// A descriptor had the wrong length.
    #[error("frame {frame}: descriptor has {found} values, the map holds {expected}")]
    DescriptorLength {
        /// Frame index.
        frame: usize,
        /// Length of the map's descriptors.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A descriptor of zero norm (a blank or constant image, all-zero features).
    #[error("frame {frame}: the descriptor has zero norm")]
    ZeroNormDescriptor {
        /// Frame index.
        frame: usize,
    },
    /// A descriptor with NaN/∞ the engine rejects (the engine's reason follows in the chain).
    #[error("frame {frame}")]
    BadDescriptor {
        /// Frame index.
        frame: usize,
        /// What was wrong.
        source: EngineError,
    },
}

impl LoopError {
    /// The frame the error is about, if it is about one.
    pub fn frame(&self) -> Option<usize> {
        match self {
            LoopError::DescriptorLength { frame, .. }
            | LoopError::ZeroNormDescriptor { frame }
            | LoopError::BadDescriptor { frame, .. } => Some(*frame),
            _ => None,
        }
    }
}
