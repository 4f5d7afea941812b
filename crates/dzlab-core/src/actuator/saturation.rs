//! Symmetric output saturation `sat(v) = clamp(v, −L, L)`.
use crate::Real;

use crate::ParamError;

/// Symmetric saturation at `±limit` (same unit as its input). `limit = ∞` disables it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    /// Saturation level, > 0 (may be `Real::INFINITY`).
    pub limit: Real,
}

impl Saturation {
    /// No saturation.
    pub const NONE: Self = Self { limit: Real::INFINITY };

    /// Validated constructor: `limit > 0` (infinity allowed).
    pub fn new(limit: Real) -> Result<Self, ParamError> {
        if limit > 0.0 { Ok(Self { limit }) } else { Err(ParamError::new("saturation", limit, "> 0 (inf for none)")) }
    }

    /// `clamp(v, −limit, limit)`.
    #[inline(always)]
    pub fn apply(&self, v: Real) -> Real {
        v.clamp(-self.limit, self.limit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_and_passes() {
        let s = Saturation::new(2.0).unwrap();
        assert_eq!(s.apply(3.0), 2.0);
        assert_eq!(s.apply(-3.0), -2.0);
        assert_eq!(s.apply(1.5), 1.5);
        assert_eq!(Saturation::NONE.apply(1e300), 1e300);
        assert!(Saturation::new(0.0).is_err());
        assert!(Saturation::new(Real::NAN).is_err());
    }
}
