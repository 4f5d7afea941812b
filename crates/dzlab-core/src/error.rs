//! Parameter errors raised when a model, actuator, estimator or controller is constructed.
//! The hot path never returns errors; it only `debug_assert!`s.

use core::fmt;

/// A parameter outside its allowed range. `field` names the parameter as the scenario file does
/// (relative to the component), `allowed` states the range.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ParamError {
    /// Name of the offending parameter (e.g. `"m1"`, `"d_plus"`).
    pub field: &'static str,
    /// The value that was rejected.
    pub value: f64,
    /// Human-readable allowed range (e.g. `"> 0 (kg)"`).
    pub allowed: &'static str,
}

impl ParamError {
    /// Builds an error for `field = value`, allowed `allowed`.
    pub const fn new(field: &'static str, value: f64, allowed: &'static str) -> Self {
        Self { field, value, allowed }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {}: allowed {}", self.field, self.value, self.allowed)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParamError {}

/// Checks `value > 0` and finite.
pub fn positive(field: &'static str, value: f64, allowed: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(ParamError::new(field, value, allowed)) }
}

/// Checks `value >= 0` and finite.
pub fn non_negative(field: &'static str, value: f64, allowed: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(ParamError::new(field, value, allowed)) }
}

/// Checks that `value` is finite.
pub fn finite(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() { Ok(()) } else { Err(ParamError::new(field, value, "a finite number")) }
}
