//! The checks of [`LoopSettings`]: every field's range, and the combinations the detector
//! cannot run, each refusal naming the setting.

use super::settings::{LambdaRule, MAX_SLOPE};
use super::{LoopError, LoopSettings};
use crate::features::AtomSpec;

impl LoopSettings {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), LoopError> {
        if !(0.0..=1.0).contains(&self.tau) {
            return Err(LoopError::InvalidTau(self.tau));
        }
        refuse_if(
            !(0.0..=1.0).contains(&self.tau_floor),
            "tau_floor",
            self.tau_floor,
            "must be in [0, 1] (at or above tau, tau is fixed)",
        )?;
        refuse_if(
            !(self.null_offset.is_finite() && (-1.0..=1.0).contains(&self.null_offset)),
            "null_offset",
            self.null_offset,
            "must be in [-1, 1]",
        )?;
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(LoopError::InvalidLambda(self.lambda));
        }
        refuse_if(
            self.sequence == 0,
            "sequence",
            0,
            "the sequence score needs at least one frame",
        )?;
        refuse_if(
            !(self.max_slope.is_finite() && (1.0..=MAX_SLOPE).contains(&self.max_slope)),
            "max_slope",
            self.max_slope,
            "must be in [1, 8]",
        )?;
        refuse_if(
            !(self.connect.is_finite() && self.connect > 0.0),
            "connect",
            self.connect,
            "must be finite and > 0",
        )?;
        refuse_if(
            !(self.recent_span.is_finite() && self.recent_span > 0.0),
            "recent_span",
            self.recent_span,
            "must be finite and > 0",
        )?;
        refuse_if(
            self.max_window < self.window,
            "max_window",
            self.max_window,
            "must be at least the window W",
        )?;
        refuse_if(
            self.lambda_rule == LambdaRule::Relative && self.lambda >= 1.0,
            "lambda",
            self.lambda,
            "a relative lambda must be below 1 (at λ₀ every coefficient is 0)",
        )?;
        refuse_if(
            !(0.0..=1.0).contains(&self.place_share),
            "place_share",
            self.place_share,
            "must be in [0, 1]",
        )?;
        refuse_if(
            !(0.0..=1.0).contains(&self.chain_bonus),
            "chain_bonus",
            self.chain_bonus,
            "must be in [0, 1]",
        )?;
        refuse_if(
            !(self.chain_span.is_finite() && self.chain_span > 0.0),
            "chain_span",
            self.chain_span,
            "must be finite and > 0",
        )?;
        refuse_if(
            !(self.chance_width.is_finite() && self.chance_width >= 0.0),
            "chance_width",
            self.chance_width,
            "must be finite and ≥ 0",
        )?;
        refuse_if(
            !(self.camera_step.is_finite() && (0.0..1.0).contains(&self.camera_step)),
            "camera_step",
            self.camera_step,
            "must be in [0, 1) (0 turns the camera step off)",
        )?;
        if let Err(error) = self.atoms.validate() {
            refuse_if(true, "atoms", error, "not a valid block of atoms")?;
        }
        refuse_if(
            self.center && self.atoms != AtomSpec::One,
            "atoms",
            self.atoms,
            "centring whitens one column per frame: blocks of atoms need center off",
        )?;
        refuse_if(
            !(0.0..=1.0).contains(&self.pattern_threshold),
            "pattern_threshold",
            self.pattern_threshold,
            "must be in [0, 1]",
        )?;
        Ok(())
    }
}

/// A setting refused by name, with its value and why, when `refused` holds.
fn refuse_if(
    refused: bool,
    name: &'static str,
    value: impl ToString,
    reason: &'static str,
) -> Result<(), LoopError> {
    match refused {
        true => Err(LoopError::InvalidSetting {
            name,
            value: value.to_string(),
            reason,
        }),
        false => Ok(()),
    }
}
