//! The `f64` scalar routines (the package `dzlab-core`): pure arithmetic written here or the
//! pure-Rust `libm` crate.

/// floor(x)
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    libm::floor(x)
}

/// sin(x)
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos(x)
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `(sin x, cos x)` together, by Cody–Waite reduction to `|r| ≤ π/4` and fdlibm's minimax kernels
/// (`__kernel_sin`, `__kernel_cos`): pure arithmetic, so the simulator and firmware get the same
/// bits on every platform, and about half the cost of two libm calls. Error ≤ 1 ulp-ish (tested
/// against the platform's libm to 3·10⁻¹⁶ for `|x| ≤ 10⁴`); `|x| > 10⁵` or non-finite inputs
/// fall back to libm.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs().partial_cmp(&SIN_COS_LIMIT) != Some(core::cmp::Ordering::Less) {
        return sin_cos_libm(x);
    }
    let (s, c, n) = sin_cos_kernel(x);
    match n {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(sin, cos)` of two angles: the same bits as two [`sin_cos`] calls (the same operations, in
/// the same order), but written lane by lane with a branch-free quadrant selection, so that the
/// compiler evaluates both angles in one vector register (the two joints of a 2-link arm).
#[inline]
pub fn sin_cos2(x: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    let ok = |v: f64| v.abs().partial_cmp(&SIN_COS_LIMIT) == Some(core::cmp::Ordering::Less);
    if !(ok(x[0]) && ok(x[1])) {
        let (a, b) = (sin_cos(x[0]), sin_cos(x[1]));
        return ([a.0, b.0], [a.1, b.1]);
    }
    let (k0, k1) = (sin_cos_kernel(x[0]), sin_cos_kernel(x[1]));
    let (s0, c0) = select_quadrant(k0);
    let (s1, c1) = select_quadrant(k1);
    ([s0, s1], [c0, c1])
}

/// `(sin, cos)` of `L` angles: the same bits as `L` [`sin_cos`] calls, written lane by lane with
/// the branch-free quadrant selection of [`sin_cos2`], so the compiler evaluates every angle in
/// vector registers (the batched Monte Carlo loop: both joints of four runs in two AVX2 passes).
/// One test for the whole array on the common path; if any angle needs libm's reduction, every
/// angle takes [`sin_cos`] (the same bits either way).
#[inline(always)]
pub fn sin_cos_lanes<const L: usize>(x: [f64; L]) -> ([f64; L], [f64; L]) {
    let ok = x.iter().fold(true, |a, v| a & (v.abs().partial_cmp(&SIN_COS_LIMIT) == Some(core::cmp::Ordering::Less)));
    let (mut s, mut c) = ([0.0; L], [0.0; L]);
    if !ok {
        for i in 0..L {
            (s[i], c[i]) = sin_cos(x[i]);
        }
        return (s, c);
    }
    for i in 0..L {
        (s[i], c[i]) = select_quadrant(sin_cos_kernel(x[i]));
    }
    (s, c)
}

/// Inputs at or above this magnitude (and non-finite ones) go to libm's full range reduction.
const SIN_COS_LIMIT: f64 = 1e5;

/// `(sin r, cos r, n mod 4)` with `x = n π/2 + r`, `|r| ≤ π/4` (for `|x| < 10⁵`).
#[inline(always)]
fn sin_cos_kernel(x: f64) -> (f64, f64, u64) {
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
    (s, c, n)
}

/// The `match` of [`sin_cos`] without branches: quadrant 1 and 3 swap `sin` and `cos`; the sign
/// of `sin` flips in quadrants 2, 3 and that of `cos` in quadrants 1, 2.
#[inline(always)]
fn select_quadrant((s, c, n): (f64, f64, u64)) -> (f64, f64) {
    let swap = (n & 1).wrapping_neg();
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let so = (sb & !swap) | (cb & swap);
    let co = (cb & !swap) | (sb & swap);
    let flip_s = (n & 2) << 62;
    let flip_c = ((n + 1) & 2) << 62;
    (f64::from_bits(so ^ flip_s), f64::from_bits(co ^ flip_c))
}

#[inline(never)]
#[cold]
fn sin_cos_libm(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// e^x
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

const LOG2E: f64 = core::f64::consts::LOG2_E;
/// High part of ln 2 (fdlibm's `ln2_hi`, trailing zero bits so `n · LN2_HI` is exact).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// ln 2 − `LN2_HI`.
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// `1.5 · 2^52`: adding it rounds to an integer held in the low mantissa bits.
const SHIFTER: f64 = 6_755_399_441_055_744.0;

/// `exp(x)` for `x ≤ 709`, branch-free so that loops over it vectorise. Below −708 the result is
/// `exp(−708) ≈ 3.3e−308` instead of a subnormal or zero (absolute error < 1e−307). NaN in, NaN out.
/// Range reduction `x = n ln 2 + r`, `|r| ≤ ln2/2`, with a two-part `ln 2`; `e^r` by its Taylor
/// polynomial of degree 13 (truncation < 2e−17 relative) in Horner form (fewest operations: for
/// long vector loops); `2^n` by building the exponent bits.
#[inline(always)]
pub fn exp_vec(x: f64) -> f64 {
    let (t, r) = exp_reduce(x);
    let mut p = EXP_TAYLOR[13];
    let mut j = 13;
    while j > 0 {
        j -= 1;
        p = p * r + EXP_TAYLOR[j];
    }
    exp_scale(t, p)
}

/// [`exp_vec`] with the polynomial in Estrin's form: three more multiplications, but a dependency
/// chain of 4 multiply–add levels instead of 13, for exponentials on a latency-critical path (the
/// RBF compensator sits between the sliding-mode law and the plant). Same range, NaN and
/// underflow behaviour as [`exp_vec`]; not the same last bits (≤ 2 ulp from the true value, tested).
#[inline(always)]
pub fn exp_low_latency(x: f64) -> f64 {
    exp_low_latency_lanes([x])[0]
}

/// [`exp_low_latency`] of `L` values, written lane by lane so that the compiler evaluates them in
/// vector registers (same bits as `L` scalar calls).
#[inline(always)]
pub fn exp_low_latency_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    exp_low_latency_in_range(x.map(|v| if v < -708.0 { -708.0 } else { v }))
}

/// [`exp_low_latency_lanes`] for arguments the caller keeps within `[−708, 709]` (no clamp, so no
/// select: on SSE2 this is what lets the lanes share vector registers).
#[inline(always)]
pub fn exp_low_latency_in_range<const L: usize>(x: [f64; L]) -> [f64; L] {
    let c = &EXP_TAYLOR;
    let mut out = [0.0; L];
    for l in 0..L {
        let (t, r) = exp_reduce_in_range(x[l]);
        let r2 = r * r;
        let r4 = r2 * r2;
        let r8 = r4 * r4;
        let q0 = c[0] + c[1] * r;
        let q1 = c[2] + c[3] * r;
        let q2 = c[4] + c[5] * r;
        let q3 = c[6] + c[7] * r;
        let q4 = c[8] + c[9] * r;
        let q5 = c[10] + c[11] * r;
        let q6 = c[12] + c[13] * r;
        let s0 = q0 + q1 * r2;
        let s1 = q2 + q3 * r2;
        let s2 = q4 + q5 * r2;
        let p = (s0 + s1 * r4) + (s2 + q6 * r4) * r8;
        out[l] = exp_scale(t, p);
    }
    out
}

/// Taylor coefficients `1/k!`, `k = 0..=13`, of `e^r`.
const EXP_TAYLOR: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];

/// `x = n ln 2 + r`: returns `(n + SHIFTER, r)` (with `n` in the low mantissa bits of the first).
#[inline(always)]
fn exp_reduce(x: f64) -> (f64, f64) {
    exp_reduce_in_range(if x < -708.0 { -708.0 } else { x })
}

/// [`exp_reduce`] for `x ≥ −708`.
#[inline(always)]
fn exp_reduce_in_range(x: f64) -> (f64, f64) {
    let t = x * LOG2E + SHIFTER;
    let n = t - SHIFTER;
    (t, (x - n * LN2_HI) - n * LN2_LO)
}

/// `p · 2^n` with `n` read from the bits of `t = n + SHIFTER`.
#[inline(always)]
fn exp_scale(t: f64, p: f64) -> f64 {
    let ni = (t.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    p * f64::from_bits((ni.wrapping_add(1023) as u64) << 52)
}

/// √x
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// √x of `L` values, element by element, correctly rounded: the bits of [`sqrt`]. On x86-64 by
/// SSE2's `sqrtpd`, two at a time (VEX-encoded inside AVX code, so without the SSE/AVX state
/// transition that libm's inline-assembly `sqrtsd` costs there: the batched Monte Carlo loop);
/// elsewhere [`sqrt`] per element.
#[inline(always)]
pub fn sqrt_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_pd, _mm_sqrt_pd, _mm_unpackhi_pd};
        let mut out = [0.0; L];
        let mut i = 0;
        while i + 1 < L {
            // SAFETY: SSE2 is part of the x86-64 baseline (every x86-64 CPU has `sqrtpd`); the
            // intrinsics take and return values, no memory.
            #[allow(unsafe_code)]
            let (a, b) = unsafe {
                let v = _mm_sqrt_pd(_mm_set_pd(x[i + 1], x[i]));
                (_mm_cvtsd_f64(v), _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)))
            };
            (out[i], out[i + 1]) = (a, b);
            i += 2;
        }
        if i < L {
            out[i] = sqrt(x[i]);
        }
        out
    }
    #[cfg(not(target_arch = "x86_64"))]
    x.map(sqrt)
}

/// x^y
#[inline(always)]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// Round half away from zero.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    libm::round(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{SHIFT_LIMIT, sat, sgn, sin_cos_shift};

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
    fn sin_cos2_equals_two_sin_cos_calls_bit_for_bit() {
        let mut x = -1e3;
        while x < 1e3 {
            for y in [x, -x * 0.7 + 0.3, 1e6 * x, f64::NAN] {
                let (s, c) = sin_cos2([x, y]);
                let (a, b) = (sin_cos(x), sin_cos(y));
                assert_eq!(s[0].to_bits(), a.0.to_bits(), "sin {x}");
                assert_eq!(c[0].to_bits(), a.1.to_bits(), "cos {x}");
                assert!(s[1].to_bits() == b.0.to_bits() || (s[1].is_nan() && b.0.is_nan()), "sin {y}");
                assert!(c[1].to_bits() == b.1.to_bits() || (c[1].is_nan() && b.1.is_nan()), "cos {y}");
            }
            x += 0.0731;
        }
        // Every quadrant, both signs, and the exact axes.
        for k in -8..=8 {
            let x = k as f64 * core::f64::consts::FRAC_PI_4;
            let (s, c) = sin_cos2([x, -x]);
            assert_eq!((s[0], c[0]), sin_cos(x));
            assert_eq!((s[1], c[1]), sin_cos(-x));
        }
    }

    #[test]
    fn sin_cos_lanes_equals_sin_cos_calls_bit_for_bit() {
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let mut x = -1e3;
        while x < 1e3 {
            // The common path, and arrays where one angle sends all to the fallback.
            for odd in [0.25 * x, 1e6 * x, f64::NAN, f64::INFINITY] {
                let a = [x, -x * 0.7 + 0.3, x * 1e-3, -2.0 * x, 0.1, odd, x + 1.0, -x];
                let (s, c) = sin_cos_lanes(a);
                for i in 0..8 {
                    let (ss, cc) = sin_cos(a[i]);
                    assert!(same(s[i], ss) && same(c[i], cc), "lane {i}: {}", a[i]);
                }
            }
            x += 0.0731;
        }
    }

    #[test]
    fn sqrt_lanes_equals_sqrt_bit_for_bit() {
        let mut x = 1e-310;
        while x < 1e300 {
            let a = [x, x * 1.37, 0.0, -0.0, x * 3.1e-3, -x, f64::INFINITY, x + 1.0, 2.0 * x];
            let r = sqrt_lanes(a);
            for i in 0..a.len() {
                let s = sqrt(a[i]);
                assert!(r[i].to_bits() == s.to_bits() || (r[i].is_nan() && s.is_nan()), "{}", a[i]);
            }
            x *= 1.618;
        }
    }

    #[test]
    fn exp_low_latency_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let x = -708.0 + 1417.0 * i as f64 / 200_000.0;
            let (a, b) = (exp_low_latency(x), libm::exp(x));
            worst = worst.max(((a - b) / b).abs());
            // The Horner form agrees to the same bound.
            assert!(((exp_vec(x) - b) / b).abs() < 5e-16, "exp_vec({x})");
        }
        assert!(worst < 5e-16, "worst relative error {worst:e}");
        assert!(exp_low_latency(f64::NAN).is_nan());
        assert_eq!(exp_low_latency(0.0), 1.0);
        assert_eq!(exp_low_latency(-1e4), exp_vec(-708.0));
    }

    #[test]
    fn sin_cos_shift_matches_direct() {
        let mut worst: f64 = 0.0;
        let mut x0 = -7.0;
        while x0 < 7.0 {
            let (s0, c0) = sin_cos(x0);
            for k in -20..=20 {
                // As in the RK4 stages: a nearby angle q, and δ = q − x₀ as computed from it.
                let q = x0 + SHIFT_LIMIT * k as f64 / 20.0;
                let (s, c) = sin_cos_shift(s0, c0, q - x0);
                worst = worst.max((s - libm::sin(q)).abs()).max((c - libm::cos(q)).abs());
            }
            x0 += 0.0917;
        }
        assert!(worst < 4e-16, "worst abs error {worst:e}");
    }

    #[test]
    fn sat_clamps() {
        assert_eq!(sat(3.0), 1.0);
        assert_eq!(sat(-3.0), -1.0);
        assert_eq!(sat(0.25), 0.25);
    }
}
