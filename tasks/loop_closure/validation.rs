//! The checks of [`LoopSettings`]: every field's range, and the combinations the detector
//! cannot run, each refusal naming the setting.

use super::settings::LambdaRule;
use super::{LoopError, LoopSettings};
use crate::features::AtomSpec;

impl LoopSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), LoopError> {
        if !(0.0..=1.0).contains(&self.tau) {
            return Err(LoopError::InvalidTau(self.tau));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(LoopError::InvalidLambda(self.lambda));
        }
        if self.sequence == 0 {
            return Err(LoopError::InvalidSetting {
                name: "sequence",
                value: "0".into(),
                reason: "the sequence score needs at least one frame",
            });
        }
        if !(self.max_slope.is_finite() && (1.0..=8.0).contains(&self.max_slope)) {
            return Err(LoopError::InvalidSetting {
                name: "max_slope",
                value: self.max_slope.to_string(),
                reason: "must be in [1, 8]",
            });
        }
        if !(self.connect.is_finite() && self.connect > 0.0) {
            return Err(LoopError::InvalidSetting {
                name: "connect",
                value: self.connect.to_string(),
                reason: "must be finite and > 0",
            });
        }
        if !(self.recent_span.is_finite() && self.recent_span > 0.0) {
            return Err(LoopError::InvalidSetting {
                name: "recent_span",
                value: self.recent_span.to_string(),
                reason: "must be finite and > 0",
            });
        }
        if self.max_window < self.window {
            return Err(LoopError::InvalidSetting {
                name: "max_window",
                value: self.max_window.to_string(),
                reason: "must be at least the window W",
            });
        }
        if self.lambda_rule == LambdaRule::Relative && self.lambda >= 1.0 {
            return Err(LoopError::InvalidSetting {
                name: "lambda",
                value: self.lambda.to_string(),
                reason: "a relative lambda must be below 1 (at λ₀ every coefficient is 0)",
            });
        }
        if !(0.0..=1.0).contains(&self.place_share) {
            return Err(LoopError::InvalidSetting {
                name: "place_share",
                value: self.place_share.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        if !(0.0..=1.0).contains(&self.chain_bonus) {
            return Err(LoopError::InvalidSetting {
                name: "chain_bonus",
                value: self.chain_bonus.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        if !(self.chain_span.is_finite() && self.chain_span > 0.0) {
            return Err(LoopError::InvalidSetting {
                name: "chain_span",
                value: self.chain_span.to_string(),
                reason: "must be finite and > 0",
            });
        }
        if !(self.chance_width.is_finite() && self.chance_width >= 0.0) {
            return Err(LoopError::InvalidSetting {
                name: "chance_width",
                value: self.chance_width.to_string(),
                reason: "must be finite and ≥ 0",
            });
        }
        if !(self.camera_step.is_finite() && (0.0..1.0).contains(&self.camera_step)) {
            return Err(LoopError::InvalidSetting {
                name: "camera_step",
                value: self.camera_step.to_string(),
                reason: "must be in [0, 1) (0 turns the camera step off)",
            });
        }
        if let Err(error) = self.atoms.validate() {
            return Err(LoopError::InvalidSetting {
                name: "atoms",
                value: error.to_string(),
                reason: "not a valid block of atoms",
            });
        }
        if self.center && self.atoms != AtomSpec::One {
            return Err(LoopError::InvalidSetting {
                name: "atoms",
                value: self.atoms.to_string(),
                reason: "centring whitens one column per frame: blocks of atoms need center off",
            });
        }
        if !(0.0..=1.0).contains(&self.pattern_threshold) {
            return Err(LoopError::InvalidSetting {
                name: "pattern_threshold",
                value: self.pattern_threshold.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        Ok(())
    }
}
