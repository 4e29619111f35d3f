//! Concatenated descriptors: several descriptors of the same image side by side, each part
//! normalised on its own block before weighting, so that no part dominates by its length.
//!
//! The spec string is `PART[+PART…]` with `PART = BASE[^P][*W]` (at most [`MAX_PARTS`] parts),
//! `BASE` any single descriptor spec (`centrist`, `gist`, `phog:3`, `hog:64x48`, …), e.g.
//! `centrist+gist*0.6` or `centrist^0.5+gist^0.5*0.6`. Part `i` with unit-norm descriptor `d_i`
//! contributes the block `W_i · p_i / ‖p_i‖₂` with `p_i = sign(d_i)|d_i|^P_i` (power
//! normalisation: `P = 0.5` turns a non-negative histogram into its Hellinger embedding
//! `√(h/‖h‖₁)`, e.g. of GIST's energies; CENTRIST and PHOG are square roots already; `P = 1`,
//! the default, leaves it as it is), and the concatenation is scaled to unit
//! ℓ2 norm. `P` is in `(0, 1]`, `W` in `(0, 1000]`, both with at most three decimals (they are
//! kept in thousandths so that specs compare and hash exactly). A single part with a modifier,
//! e.g. `centrist^0.5`, is a one-part concatenation.

use std::fmt;

use super::base::BaseSpec;
use super::error::FeatureError;

/// Most parts a concatenated descriptor may have.
pub const MAX_PARTS: usize = 4;
/// Largest accepted part weight.
pub const MAX_WEIGHT: f64 = 1000.0;

/// One part of a concatenation: its descriptor, power and weight (both in thousandths).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Part {
    /// The part's descriptor.
    pub kind: BaseSpec,
    /// Exponent `P` of the power normalisation, in thousandths (1000: none).
    pub power_milli: u32,
    /// Weight `W` of the part's block, in thousandths.
    pub weight_milli: u32,
}

impl Part {
    /// A part with power 1 and weight 1.
    pub fn new(kind: BaseSpec) -> Self {
        Part {
            kind,
            power_milli: 1000,
            weight_milli: 1000,
        }
    }

    /// The exponent `P`.
    pub fn power(&self) -> f64 {
        f64::from(self.power_milli) / 1000.0
    }

    /// The weight `W`.
    pub fn weight(&self) -> f64 {
        f64::from(self.weight_milli) / 1000.0
    }

    /// Descriptor length of the part.
    pub fn dim(&self) -> usize {
        self.kind.dim()
    }
}

/// A concatenation of up to [`MAX_PARTS`] parts (the `+` spec strings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConcatSpec {
    parts: [Option<Part>; MAX_PARTS],
}

impl ConcatSpec {
    /// A concatenation of `parts` (1 to [`MAX_PARTS`] of them), validated.
    pub fn new(parts: &[Part]) -> Result<Self, FeatureError> {
        if parts.is_empty() || parts.len() > MAX_PARTS {
            return Err(FeatureError::InvalidSpec(format!(
                "a concatenation needs 1 to {MAX_PARTS} parts, got {}",
                parts.len()
            )));
        }
        let mut slots = [None; MAX_PARTS];
        for (slot, part) in slots.iter_mut().zip(parts) {
            *slot = Some(*part);
        }
        let spec = ConcatSpec { parts: slots };
        spec.validate()?;
        Ok(spec)
    }

    /// The parts, in order.
    pub fn parts(&self) -> impl Iterator<Item = &Part> {
        self.parts.iter().flatten()
    }

    /// Total descriptor length.
    pub fn dim(&self) -> usize {
        self.parts().map(Part::dim).sum()
    }

    /// Checks every part and its modifiers.
    pub fn validate(&self) -> Result<(), FeatureError> {
        let bad = |msg: String| Err(FeatureError::InvalidSpec(format!("{self}: {msg}")));
        if self.parts().next().is_none() {
            return bad("a concatenation needs at least one part".into());
        }
        if self
            .parts
            .iter()
            .skip_while(|p| p.is_some())
            .any(Option::is_some)
        {
            return bad("parts must be contiguous".into());
        }
        for part in self.parts() {
            part.kind.validate()?;
            if !(1..=1000).contains(&part.power_milli) {
                return bad(format!("power {} must be in (0, 1]", part.power()));
            }
            if !(1..=(MAX_WEIGHT as u32) * 1000).contains(&part.weight_milli) {
                return bad(format!(
                    "weight {} must be in (0, {MAX_WEIGHT}]",
                    part.weight()
                ));
            }
        }
        Ok(())
    }

    /// Parses `PART[+PART…]` (already trimmed and lower-cased).
    pub(super) fn parse(s: &str, whole: &str) -> Result<Self, FeatureError> {
        let parts = s
            .split('+')
            .map(|p| parse_part(p.trim(), whole))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(&parts)
    }

    /// Combines the parts' unit-norm descriptors (one per part, in order) into the
    /// concatenated descriptor: each block power-normalised, scaled to unit norm and weighted,
    /// the whole scaled to unit norm. A part of zero norm is [`FeatureError::ConstantImage`].
    pub fn combine(&self, descriptors: &[&[f64]]) -> Result<Vec<f64>, FeatureError> {
        let count = self.parts().count();
        if descriptors.len() != count {
            return Err(FeatureError::InvalidSpec(format!(
                "{self}: {count} part descriptors needed, {} given",
                descriptors.len()
            )));
        }
        let mut out = Vec::with_capacity(self.dim());
        for (part, d) in self.parts().zip(descriptors) {
            if d.len() != part.dim() {
                return Err(FeatureError::InvalidSpec(format!(
                    "{self}: part {} has length {}, {} expected",
                    part.kind,
                    d.len(),
                    part.dim()
                )));
            }
            let start = out.len();
            let power = part.power();
            if part.power_milli == 1000 {
                out.extend_from_slice(d);
            } else {
                out.extend(d.iter().map(|v| v.signum() * v.abs().powf(power)));
            }
            let block = &mut out[start..];
            let norm = block.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return Err(FeatureError::ConstantImage);
            }
            let scale = part.weight() / norm;
            block.iter_mut().for_each(|v| *v *= scale);
        }
        let norm = out.iter().map(|v| v * v).sum::<f64>().sqrt();
        out.iter_mut().for_each(|v| *v /= norm);
        Ok(out)
    }
}

impl fmt::Display for ConcatSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, part) in self.parts().enumerate() {
            if i > 0 {
                f.write_str("+")?;
            }
            write!(f, "{}", part.kind)?;
            if part.power_milli != 1000 {
                write!(f, "^{}", part.power())?;
            }
            if part.weight_milli != 1000 {
                write!(f, "*{}", part.weight())?;
            }
        }
        Ok(())
    }
}

/// `BASE[^P][*W]`.
fn parse_part(s: &str, whole: &str) -> Result<Part, FeatureError> {
    let (rest, weight) = match s.split_once('*') {
        Some((rest, w)) => (rest, milli(w, "weight", whole)?),
        None => (s, 1000),
    };
    let (base, power) = match rest.split_once('^') {
        Some((base, p)) => (base, milli(p, "power", whole)?),
        None => (rest, 1000),
    };
    if base.contains(['^', '*']) {
        return Err(FeatureError::InvalidSpec(format!(
            "{whole:?}: a part is BASE[^P][*W], found {s:?}"
        )));
    }
    let kind = BaseSpec::parse(base.trim(), whole)?;
    Ok(Part {
        kind,
        power_milli: power,
        weight_milli: weight,
    })
}

/// A positive decimal with at most three decimals, in thousandths.
fn milli(s: &str, what: &str, whole: &str) -> Result<u32, FeatureError> {
    let s = s.trim();
    let err = || {
        FeatureError::InvalidSpec(format!(
            "{whole:?}: {what} must be a positive decimal with at most 3 decimals, found {s:?}"
        ))
    };
    let (int, frac) = s.split_once('.').unwrap_or((s, ""));
    let digits = |t: &str| t.bytes().all(|b| b.is_ascii_digit());
    if (int.is_empty() && frac.is_empty()) || !digits(int) || !digits(frac) || frac.len() > 3 {
        return Err(err());
    }
    let int: u32 = if int.is_empty() {
        0
    } else {
        int.parse()
            .ok()
            .filter(|&i| i <= 1_000_000)
            .ok_or_else(err)?
    };
    let frac: u32 = format!("{frac:0<3}").parse().map_err(|_| err())?;
    let value = int * 1000 + frac;
    if value == 0 {
        return Err(err());
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::features::DescriptorSpec;

    fn spec(s: &str) -> ConcatSpec {
        match s.parse::<DescriptorSpec>().unwrap() {
            DescriptorSpec::Concat(c) => c,
            other => panic!("{s} parsed as {other}"),
        }
    }

    #[test]
    fn parses_parts_powers_and_weights_and_prints_them_back() {
        let c = spec(" Centrist^0.5 + GIST*0.6 ");
        let parts: Vec<&Part> = c.parts().collect();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].kind, BaseSpec::Centrist { levels: 2 });
        assert_eq!((parts[0].power_milli, parts[0].weight_milli), (500, 1000));
        assert_eq!(parts[1].kind, BaseSpec::Gist);
        assert_eq!((parts[1].power_milli, parts[1].weight_milli), (1000, 600));
        assert_eq!(c.to_string(), "centrist:2^0.5+gist*0.6");
        assert_eq!(spec(&c.to_string()), c);
        assert_eq!(c.dim(), 7874 + 512);
        assert_eq!(spec("phog:2*.25").to_string(), "phog:2*0.25");
    }

    #[test]
    fn rejects_bad_parts_and_modifiers() {
        for bad in [
            "centrist+",
            "centrist+file",
            "gist*0",
            "gist*-1",
            "gist*0.0001",
            "gist*1e3",
            "gist^1.5",
            "gist^0",
            "gist^0.5^0.5",
            "gist*2*3",
            "gist*2000",
            "gist+gist+gist+gist+gist",
            "centrist:3+gist",
            "bogus+gist",
        ] {
            assert!(
                bad.parse::<DescriptorSpec>().is_err(),
                "{bad} should be rejected"
            );
        }
    }

    #[test]
    fn combine_normalises_each_block_then_weights_it() {
        let c = ConcatSpec::new(&[
            Part::new(BaseSpec::Thumb {
                width: 2,
                height: 1,
                patch_norm: None,
            }),
            Part {
                kind: BaseSpec::Thumb {
                    width: 1,
                    height: 2,
                    patch_norm: None,
                },
                power_milli: 500,
                weight_milli: 2000,
            },
        ])
        .unwrap();
        // First block (0.6, 0.8) stays; second (0.36, 0.64) → sqrt (0.6, 0.8) → ×2.
        let out = c.combine(&[&[0.6, 0.8], &[0.36, 0.64]]).unwrap();
        let s = 5f64.sqrt();
        let expected = [0.6 / s, 0.8 / s, 1.2 / s, 1.6 / s];
        for (o, e) in out.iter().zip(expected) {
            assert!((o - e).abs() < 1e-12, "{out:?}");
        }
        assert!(c.combine(&[&[0.6, 0.8]]).is_err());
        assert!(c.combine(&[&[0.6, 0.8], &[0.0, 0.0]]).is_err());
        assert!(c.combine(&[&[0.6, 0.8, 0.0], &[0.6, 0.8]]).is_err());
    }
}
