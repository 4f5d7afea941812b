//! Parameter errors raised when a model, actuator, estimator or controller is constructed.
//! The hot path never returns errors; it only `debug_assert!`s.
use crate::Real;

use core::fmt;

/// A parameter outside its allowed range. `field` names the parameter as the scenario file does
/// (relative to the component), `allowed` states the range.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ParamError {
    /// Name of the offending parameter (e.g. `"m1"`, `"d_plus"`).
    pub field: &'static str,
    /// The value that was rejected.
    pub value: Real,
    /// Human-readable allowed range (e.g. `"> 0 (kg)"`).
    pub allowed: &'static str,
}

impl ParamError {
    /// Builds an error for `field = value`, allowed `allowed`.
    pub const fn new(field: &'static str, value: Real, allowed: &'static str) -> Self {
        Self { field, value, allowed }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` = {}: {}",
            self.field,
            self.value,
            Allowed { finite: self.value.is_finite(), allowed: self.allowed }
        )
    }
}

/// The tail of a range error: `allowed RANGE` for a finite value, `must be finite (allowed
/// RANGE)` for an infinite or NaN one (`inf` is ≥ 0, so "allowed >= 0" alone would not say what is
/// wrong with it). A range of `"a finite number"` reads `must be finite`; a trailing `" (finite)"`
/// is dropped there as redundant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Allowed<'a> {
    /// Whether the rejected value is finite.
    pub finite: bool,
    /// The allowed range as the validator states it.
    pub allowed: &'a str,
}

impl<'a> Allowed<'a> {
    /// For a value given as text (as a scenario error holds it): not finite when it reads as an
    /// infinite or NaN number (`inf`, `-inf`, `NaN`).
    pub fn of_text(value: &str, allowed: &'a str) -> Self {
        let finite = !matches!(value.trim().parse::<Real>(), Ok(x) if !x.is_finite());
        Self { finite, allowed }
    }
}

impl fmt::Display for Allowed<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.finite {
            return write!(f, "allowed {}", self.allowed);
        }
        let range = self.allowed.strip_suffix(" (finite)").unwrap_or(self.allowed).trim();
        if range.is_empty() || range == "a finite number" {
            f.write_str("must be finite")
        } else {
            write!(f, "must be finite (allowed {range})")
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParamError {}

/// Checks `value > 0` and finite.
pub fn positive(field: &'static str, value: Real, allowed: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(ParamError::new(field, value, allowed)) }
}

/// Checks `value >= 0` and finite.
pub fn non_negative(field: &'static str, value: Real, allowed: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(ParamError::new(field, value, allowed)) }
}

/// Checks that `value` is finite.
pub fn finite(field: &'static str, value: Real) -> Result<(), ParamError> {
    if value.is_finite() { Ok(()) } else { Err(ParamError::new(field, value, "a finite number")) }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use std::string::ToString;

    #[test]
    fn a_value_that_is_not_finite_is_told_so() {
        let e = |v: Real, a: &'static str| ParamError::new("kg", v, a).to_string();
        assert_eq!(e(-1.0, ">= 0"), "`kg` = -1: allowed >= 0");
        assert_eq!(e(Real::INFINITY, ">= 0"), "`kg` = inf: must be finite (allowed >= 0)");
        assert_eq!(e(Real::NEG_INFINITY, "> 0 (finite)"), "`kg` = -inf: must be finite (allowed > 0)");
        assert_eq!(e(Real::NAN, "a finite number"), "`kg` = NaN: must be finite");
        assert_eq!(Allowed::of_text("3 entries", "exactly 2").to_string(), "allowed exactly 2");
        assert_eq!(Allowed::of_text("inf", ">= 0 (kg)").to_string(), "must be finite (allowed >= 0 (kg))");
    }
}
