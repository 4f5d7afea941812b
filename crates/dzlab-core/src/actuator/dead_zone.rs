//! # Asymmetric dead zone and its inverse
//!
//! Seed 000 eq. (3), (50) and seed 001 eq. (4), in one form. With the breakpoints `d⁻ ≤ 0 ≤ d⁺`,
//! slopes `m⁺, m⁻ > 0` and curvatures `k⁺, k⁻ ≥ 0`:
//!
//! ```text
//!          ⎧ m⁺ x + k⁺ x²,   x = u − d⁺,   u ≥ d⁺      (m(u), right branch)
//! D(u) =   ⎨ 0,                            d⁻ < u < d⁺
//!          ⎩ m⁻ x − k⁻ x²,   x = u − d⁻,   u ≤ d⁻      (n(u), left branch)
//! ```
//!
//! Both branches are smooth, monotonically increasing and invertible (seed 000 Assumption 1); with
//! `k± = 0` this is seed 001's linear dead zone `m±(u ∓ h±)` with `h⁺ = d⁺`, `h⁻ = −d⁻`, and with
//! `m± = 1` seed 000's eq. (50).
//!
//! SPEC typo fix: seed 000 eq. (50) prints `n(u_C) = u_C + d⁻` (with `d⁻ = −15` this jumps from
//! −30 to 0 at `u_C = −15`); the continuous form is `u_C − d⁻`. The printed form is kept as
//! [`NegativeBranch::AsPrinted`] for the sensitivity study.
//!
//! The inverse (seed 000 eq. 4, seed 001 eq. 5) maps a desired output `v` to the command that
//! produces it: `D⁻¹(v) = d⁺ + m⁻¹(v)` for `v > 0`, `d⁻ + n⁻¹(v)` for `v < 0`, `0` for `v = 0`,
//! so that `D(D⁻¹(v)) = v` for every `v ≠ 0` (eq. 5).
use crate::Real;

use crate::ParamError;
use crate::error::non_negative;
use crate::math::sqrt;

/// Offset sign of the left branch (seed 000 eq. 50, SPEC typo fix).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NegativeBranch {
    /// `x = u − d⁻`: continuous at `d⁻`.
    #[default]
    Continuous,
    /// `x = u + d⁻`, as printed in seed 000 eq. (50): discontinuous at `d⁻`.
    AsPrinted,
}

/// Asymmetric dead zone with smooth branches (see the module docs for the equation).
///
/// ```
/// use dzlab_core::actuator::DeadZone;
/// let dz = DeadZone::seed000(); // d+ = 13, d- = -15, unit slopes (seed 000 eq. 50, SPEC fix)
/// assert_eq!(dz.apply(10.0), 0.0); // inside the band
/// assert_eq!(dz.apply(20.0), 7.0); // m(u) = u - d+
/// assert_eq!(dz.apply(-20.0), -5.0); // n(u) = u - d-
/// assert_eq!(dz.inverse(-5.0), -20.0); // eq. (4)
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    /// Right breakpoint `d⁺` \[command unit\], ≥ 0 and ≥ `d_minus`.
    pub d_plus: Real,
    /// Left breakpoint `d⁻` \[command unit\], ≤ 0.
    pub d_minus: Real,
    /// Right slope `m⁺` \[output/command\], > 0.
    pub slope_plus: Real,
    /// Left slope `m⁻` \[output/command\], > 0.
    pub slope_minus: Real,
    /// Right curvature `k⁺` \[output/command²\], ≥ 0.
    pub curvature_plus: Real,
    /// Left curvature `k⁻` \[output/command²\], ≥ 0.
    pub curvature_minus: Real,
    /// Left-branch offset sign (SPEC typo fix of seed 000 eq. 50).
    pub negative_branch: NegativeBranch,
}

impl DeadZone {
    /// Linear dead zone `m±(u − d±)` with the continuous left branch.
    pub fn linear(d_plus: Real, d_minus: Real, slope_plus: Real, slope_minus: Real) -> Result<Self, ParamError> {
        Self::new(d_plus, d_minus, slope_plus, slope_minus, 0.0, 0.0, NegativeBranch::Continuous)
    }

    /// Validated constructor.
    pub fn new(
        d_plus: Real,
        d_minus: Real,
        slope_plus: Real,
        slope_minus: Real,
        curvature_plus: Real,
        curvature_minus: Real,
        negative_branch: NegativeBranch,
    ) -> Result<Self, ParamError> {
        non_negative("d_plus", d_plus, ">= 0 and >= d_minus")?;
        if !(d_minus.is_finite() && d_minus <= 0.0) {
            return Err(ParamError::new("d_minus", d_minus, "<= 0 and <= d_plus"));
        }
        if !(slope_plus.is_finite() && slope_plus > 0.0) {
            return Err(ParamError::new("slope_plus", slope_plus, "> 0"));
        }
        if !(slope_minus.is_finite() && slope_minus > 0.0) {
            return Err(ParamError::new("slope_minus", slope_minus, "> 0"));
        }
        non_negative("curvature_plus", curvature_plus, ">= 0")?;
        non_negative("curvature_minus", curvature_minus, ">= 0")?;
        Ok(Self { d_plus, d_minus, slope_plus, slope_minus, curvature_plus, curvature_minus, negative_branch })
    }

    /// Seed 000 eq. (50) with the SPEC fix: `d⁺ = 13`, `d⁻ = −15`, unit slopes.
    pub const fn seed000() -> Self {
        Self {
            d_plus: 13.0,
            d_minus: -15.0,
            slope_plus: 1.0,
            slope_minus: 1.0,
            curvature_plus: 0.0,
            curvature_minus: 0.0,
            negative_branch: NegativeBranch::Continuous,
        }
    }

    /// `D(u)`: output for command `u`.
    #[inline]
    pub fn apply(&self, u: Real) -> Real {
        if u >= self.d_plus {
            let x = u - self.d_plus;
            self.slope_plus * x + self.curvature_plus * x * x
        } else if u <= self.d_minus {
            let x = match self.negative_branch {
                NegativeBranch::Continuous => u - self.d_minus,
                NegativeBranch::AsPrinted => u + self.d_minus,
            };
            self.slope_minus * x - self.curvature_minus * x * x
        } else {
            0.0
        }
    }

    /// `D⁻¹(v)`: the command that produces output `v` (eq. 4; `0 ↦ 0`). Exact for the continuous
    /// form; for [`NegativeBranch::AsPrinted`] it inverts the printed formula, which only
    /// reproduces `v` where the printed branch reaches it (`v ≤ 2 m⁻ d⁻`).
    #[inline]
    pub fn inverse(&self, v: Real) -> Real {
        if v > 0.0 {
            self.d_plus + solve_branch(self.slope_plus, self.curvature_plus, v)
        } else if v < 0.0 {
            // m x − k x² = v, x ≤ 0  ⇔  (−x) solves m y + k y² = −v with y ≥ 0.
            let x = -solve_branch(self.slope_minus, self.curvature_minus, -v);
            match self.negative_branch {
                NegativeBranch::Continuous => self.d_minus + x,
                NegativeBranch::AsPrinted => x - self.d_minus,
            }
        } else {
            0.0
        }
    }

    /// Width of the dead band `d⁺ − d⁻` \[command unit\].
    pub fn band_width(&self) -> Real {
        self.d_plus - self.d_minus
    }
}

/// Non-negative root `y` of `m y + k y² = v` for `v ≥ 0`, `m > 0`, `k ≥ 0`, in the form that is
/// accurate also for `k → 0`: `y = 2v / (m + √(m² + 4kv))`.
#[inline(always)]
fn solve_branch(m: Real, k: Real, v: Real) -> Real {
    2.0 * v / (m + sqrt(m * m + 4.0 * k * v))
}

/// Inverse dead zone as a pre-compensator (seed 001 eqs. 47–49): a command `v` asked of the ideal
/// actuator is turned into `D̂⁻¹(v)` using an estimated dead zone `D̂`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseDeadZone {
    /// The estimated dead zone whose inverse is applied.
    pub estimate: DeadZone,
}

impl InverseDeadZone {
    /// Pre-compensated command.
    #[inline]
    pub fn apply(&self, v: Real) -> Real {
        self.estimate.inverse(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn seed000_values() {
        let dz = DeadZone::seed000();
        assert_eq!(dz.apply(0.0), 0.0);
        assert_eq!(dz.apply(12.9), 0.0);
        assert_eq!(dz.apply(-14.9), 0.0);
        assert_eq!(dz.apply(20.0), 7.0);
        assert_eq!(dz.apply(-20.0), -5.0);
        // Continuous at both breakpoints.
        assert_eq!(dz.apply(13.0), 0.0);
        assert_eq!(dz.apply(-15.0), 0.0);
    }

    #[test]
    fn printed_branch_jumps() {
        let dz = DeadZone { negative_branch: NegativeBranch::AsPrinted, ..DeadZone::seed000() };
        assert_eq!(dz.apply(-15.0), -30.0);
        assert_eq!(dz.apply(-14.999), 0.0);
    }

    #[test]
    fn validation_names_the_field() {
        assert_eq!(DeadZone::linear(-1.0, -2.0, 1.0, 1.0).unwrap_err().field, "d_plus");
        assert_eq!(DeadZone::linear(1.0, 2.0, 1.0, 1.0).unwrap_err().field, "d_minus");
        assert_eq!(DeadZone::linear(1.0, -2.0, 0.0, 1.0).unwrap_err().field, "slope_plus");
        assert_eq!(DeadZone::linear(1.0, -2.0, 1.0, -1.0).unwrap_err().field, "slope_minus");
        assert_eq!(DeadZone::linear(1.0, -2.0, Real::NAN, 1.0).unwrap_err().field, "slope_plus");
    }

    fn any_dead_zone() -> impl Strategy<Value = DeadZone> {
        (0.0f64..20.0, -20.0f64..0.0, 0.1f64..3.0, 0.1f64..3.0, 0.0f64..0.5, 0.0f64..0.5).prop_map(
            |(dp, dm, mp, mm, kp, km)| DeadZone::new(dp, dm, mp, mm, kp, km, NegativeBranch::Continuous).unwrap(),
        )
    }

    proptest! {
        /// Seed 000 eq. (5): D(D⁻¹(v)) = v for v ≠ 0.
        #[test]
        fn dz_of_inverse_is_identity(dz in any_dead_zone(), v in -100.0f64..100.0) {
            prop_assume!(v != 0.0);
            let back = dz.apply(dz.inverse(v));
            prop_assert!((back - v).abs() <= 1e-9 * (1.0 + v.abs()), "v={v} back={back}");
        }

        /// D⁻¹ ∘ D = identity outside the band.
        #[test]
        fn inverse_of_dz_outside_band(dz in any_dead_zone(), u in -100.0f64..100.0) {
            prop_assume!(u > dz.d_plus + 1e-6 || u < dz.d_minus - 1e-6);
            let back = dz.inverse(dz.apply(u));
            prop_assert!((back - u).abs() <= 1e-9 * (1.0 + u.abs()));
        }

        /// Monotone non-decreasing (Assumption 1).
        #[test]
        fn monotone(dz in any_dead_zone(), a in -100.0f64..100.0, b in -100.0f64..100.0) {
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            prop_assert!(dz.apply(lo) <= dz.apply(hi));
        }
    }
}
