//! Scalar functions used by the core: one implementation on every platform. Each is either pure
//! arithmetic written here (`sin_cos`, `exp_low_latency`, …) or the pure-Rust `libm` crate, with
//! or without the `std` feature, so the host (simulator) and the target (`thumbv7em-none-eabihf`
//! firmware) compute the same bits: there is no std-vs-libm switch in the controller path
//! (processor-in-the-loop runs compare the two traces bit for bit).

use crate::Real;

/// Mathematical constants of [`Real`] (`core::f64::consts` or `core::f32::consts`).
pub mod consts {
    #[cfg(dzlab_f32)]
    pub use core::f32::consts::*;
    #[cfg(not(dzlab_f32))]
    pub use core::f64::consts::*;
}

#[cfg(not(dzlab_f32))]
mod double;
#[cfg(not(dzlab_f32))]
pub use double::*;
#[cfg(dzlab_f32)]
mod single;
#[cfg(dzlab_f32)]
pub use single::*;

/// Largest `|δ|` for which [`sin_cos_shift`] uses its short polynomials.
pub const SHIFT_LIMIT: Real = 0.0625;

/// `(sin(x₀ + δ), cos(x₀ + δ))` from `(s₀, c₀) = (sin x₀, cos x₀)` by the angle-addition formulas,
/// for `|δ| ≤` [`SHIFT_LIMIT`] (the caller checks): `sin δ` and `cos δ` by their Taylor
/// polynomials of degree 7 and 8 (truncation < 3·10⁻¹⁸), so no range reduction and a short
/// dependency chain. Error ≤ 2 ulp-ish against direct evaluation (tested). Used by the RK4 stages,
/// whose angles lie within `h q̇` of the step's start.
#[inline(always)]
pub fn sin_cos_shift(s0: Real, c0: Real, d: Real) -> (Real, Real) {
    let z = d * d;
    let z2 = z * z;
    // sin δ = δ (1 − z/6 + z²/120 − z³/5040), cos δ = 1 − z/2 + z²/24 − z³/720 + z⁴/40320.
    let sd = d + d * z * ((-1.0 / 6.0 + z * (1.0 / 120.0)) + z2 * (-1.0 / 5040.0));
    let cm1 = z * (-0.5 + z * (1.0 / 24.0)) + z2 * (z * (-1.0 / 720.0) + z2 * (1.0 / 40320.0));
    // sin(x₀ + δ) = s₀ + (s₀ (cos δ − 1) + c₀ sin δ), cos(x₀ + δ) = c₀ + (c₀ (cos δ − 1) − s₀ sin δ).
    (s0 + (s0 * cm1 + c0 * sd), c0 + (c0 * cm1 - s0 * sd))
}

/// The signum used by sliding-mode laws and Coulomb friction: `sgn(0) = 0` (unlike
/// `Real::signum`, which returns 1 for +0).
///
/// Branch-free (two comparisons turned into 0/1): a sliding variable that chatters around zero
/// would otherwise make the processor mispredict a branch at almost every sample. NaN gives 0.
#[inline(always)]
pub fn sgn(x: Real) -> Real {
    (x > 0.0) as u8 as Real - (x < 0.0) as u8 as Real
}

/// Unit saturation `sat(x) = clamp(x, −1, 1)`, the boundary-layer replacement of `sgn`.
#[inline(always)]
pub fn sat(x: Real) -> Real {
    x.clamp(-1.0, 1.0)
}
