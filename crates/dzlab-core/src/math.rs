//! Scalar functions used by the core. With the `std` feature they use the platform's libm (fast,
//! vectorised where the platform offers it); without it the pure-Rust `libm` crate, so the same code
//! builds for `thumbv7em-none-eabihf`.

/// floor(x)
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.floor()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::floor(x)
    }
}

/// sin(x)
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sin()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sin(x)
    }
}

/// cos(x)
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.cos()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::cos(x)
    }
}

/// `(sin x, cos x)` together, by Cody–Waite reduction to `|r| ≤ π/4` and fdlibm's minimax kernels
/// (`__kernel_sin`, `__kernel_cos`): pure arithmetic, so the simulator and firmware get the same
/// bits on every platform, and about half the cost of two libm calls. Error ≤ 1 ulp-ish (tested
/// against the platform's libm to 3·10⁻¹⁶ for `|x| ≤ 10⁴`); `|x| > 10⁵` or non-finite inputs
/// fall back to libm.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs().partial_cmp(&1e5) != Some(core::cmp::Ordering::Less) {
        return sin_cos_libm(x);
    }
    // π/2 in three parts (fdlibm's pio2_1, pio2_2, pio2_3): k·P1 and k·P2 are exact for |k| < 2²⁰.
    const P1: f64 = 1.5707963267341256;
    const P2: f64 = 6.077100506303966e-11;
    const P3: f64 = 2.0222662487111665e-21;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵²: adding it rounds to an integer
    let kf = x * core::f64::consts::FRAC_2_PI + SHIFT;
    let n = kf.to_bits() & 3;
    let k = kf - SHIFT;
    let r = ((x - k * P1) - k * P2) - k * P3;
    // Polynomials in z = r² by Estrin's scheme (shorter dependency chain than Horner: the RK4 stages
    // of the plant wait on these values one after the other).
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    let sa = -0.16666666666666632 + z * 0.00833333333332249;
    let sb = -0.0001984126982985795 + z * 2.7557313707070068e-06;
    let sc = -2.5050760253406863e-08 + z * 1.58969099521155e-10;
    let s = r + r * z * ((sa + z2 * sb) + z4 * sc);
    let ca = 0.0416666666666666 + z * -0.001388888888887411;
    let cb = 2.480158728947673e-05 + z * -2.7557314351390663e-07;
    let cc = 2.087572321298175e-09 + z * -1.1359647557788195e-11;
    let c = (1.0 - 0.5 * z) + z2 * ((ca + z2 * cb) + z4 * cc);
    match n {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[inline(never)]
#[cold]
fn sin_cos_libm(x: f64) -> (f64, f64) {
    #[cfg(feature = "std")]
    {
        x.sin_cos()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sincos(x)
    }
}

/// e^x
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.exp()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::exp(x)
    }
}

/// √x
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrt(x)
    }
}

/// Round half away from zero.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    libm::round(x)
}

/// The signum used by sliding-mode laws and Coulomb friction: `sgn(0) = 0` (unlike
/// `f64::signum`, which returns 1 for +0).
#[inline(always)]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Unit saturation `sat(x) = clamp(x, −1, 1)`, the boundary-layer replacement of `sgn`.
#[inline(always)]
pub fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sgn_of_zero_is_zero() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(2.5), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
    }

    #[test]
    fn sin_cos_matches_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -1e4;
        while x < 1e4 {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - libm::sin(x)).abs()).max((c - libm::cos(x)).abs());
            x += 0.0123456;
        }
        for x in [
            0.0,
            -0.0,
            1e-300,
            core::f64::consts::FRAC_PI_4,
            core::f64::consts::FRAC_PI_2,
            core::f64::consts::PI,
            -3.0 * core::f64::consts::FRAC_PI_4,
        ] {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - libm::sin(x)).abs()).max((c - libm::cos(x)).abs());
        }
        assert!(worst < 3e-16, "worst abs error {worst:e}");
        let (s, c) = sin_cos(1e7);
        assert!((s - libm::sin(1e7)).abs() < 1e-15 && (c - libm::cos(1e7)).abs() < 1e-15);
        assert!(sin_cos(f64::NAN).0.is_nan());
    }

    #[test]
    fn sat_clamps() {
        assert_eq!(sat(3.0), 1.0);
        assert_eq!(sat(-3.0), -1.0);
        assert_eq!(sat(0.25), 0.25);
    }
}
