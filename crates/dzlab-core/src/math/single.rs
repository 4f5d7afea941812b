//! The `f32` scalar routines (the package `dzlab-core-f32`, for a single-precision FPU such as the
//! Cortex-M4F's): pure `f32` arithmetic written here (`sin_cos`, `exp`) or the pure-Rust `libm`
//! crate's `f32` functions, the same code on host and target, so the `f32` simulation and the
//! `f32` firmware compute the same bits.
//!
//! Why `sin_cos` and `exp` are written here: libm's `sincosf` and `expf` (ports of musl) evaluate
//! in `f64` internally, which an M4F (single-precision FPU) runs in software — measured under QEMU,
//! the soft-`f64` calls were about half of an `f32` RASMC step. These kernels stay in `f32`
//! (Cody–Waite reduction and short polynomials, Cephes' `sinf`/`cosf` coefficients written as
//! the shortest decimals of the same `f32` values), accurate to
//! a few ulp (tested against `f64` in `dzlab-sim/tests/precision.rs`), and hand arguments outside
//! their range to libm. `sqrt` is the FPU's `vsqrt.f32` on an Arm hard-float target (libm's
//! `sqrtf` is integer code there), libm's elsewhere: both correctly rounded, the same bits.

/// floor(x)
#[inline(always)]
pub fn floor(x: f32) -> f32 {
    libm::floorf(x)
}

/// sin(x) ([`sin_cos`]'s first half).
#[inline(always)]
pub fn sin(x: f32) -> f32 {
    sin_cos(x).0
}

/// cos(x) ([`sin_cos`]'s second half).
#[inline(always)]
pub fn cos(x: f32) -> f32 {
    sin_cos(x).1
}

/// Inputs at or above this magnitude (and non-finite ones) go to libm (Cephes' range for the
/// three-part reduction below).
const SIN_COS_LIMIT: f32 = 8192.0;

/// `(sin x, cos x)`: `x = n π/2 + r`, `|r| ≤ π/4`, with π/2 in three parts (`n · P1` exact for
/// `|n| < 2¹⁶`), then Cephes' minimax polynomials of `sinf`/`cosf` on `[−π/4, π/4]` and the
/// quadrant of `n`. Pure `f32` arithmetic; `|x| ≥ 8192` or non-finite: libm's `sincosf`.
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    if x.abs().partial_cmp(&SIN_COS_LIMIT) != Some(core::cmp::Ordering::Less) {
        return libm::sincosf(x);
    }
    const P1: f32 = 1.5703125;
    const P2: f32 = 4.837513e-4;
    const P3: f32 = 7.54979e-8;
    const SHIFT: f32 = 12_582_912.0; // 1.5 · 2²³: adding it rounds to an integer
    let t = x * core::f32::consts::FRAC_2_PI + SHIFT;
    let n = t.to_bits() & 3;
    let k = t - SHIFT;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let z = r * r;
    let s = r + r * z * ((-1.9515296e-4 * z + 8.332161e-3) * z - 1.6666655e-1);
    let c = 1.0 - 0.5 * z + z * z * ((2.4433157e-5 * z - 1.3887316e-3) * z + 4.1666646e-2);
    match n {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(sin, cos)` of two angles: two [`sin_cos`] calls.
#[inline(always)]
pub fn sin_cos2(x: [f32; 2]) -> ([f32; 2], [f32; 2]) {
    let (a, b) = (sin_cos(x[0]), sin_cos(x[1]));
    ([a.0, b.0], [a.1, b.1])
}

/// `(sin, cos)` of `L` angles: `L` [`sin_cos`] calls (the `f64` build's batched form; in `f32`
/// lane by lane).
#[inline]
pub fn sin_cos_lanes<const L: usize>(x: [f32; L]) -> ([f32; L], [f32; L]) {
    let (mut s, mut c) = ([0.0; L], [0.0; L]);
    for i in 0..L {
        (s[i], c[i]) = sin_cos(x[i]);
    }
    (s, c)
}

/// √x of `L` values, element by element (the `f64` build's batched form; in `f32` [`sqrt`] per
/// element).
#[inline]
pub fn sqrt_lanes<const L: usize>(x: [f32; L]) -> [f32; L] {
    x.map(sqrt)
}

/// e^x: `x = n ln 2 + r`, `|r| ≤ ln2/2`, with a two-part `ln 2` (`n · LN2_HI` exact), `e^r` by
/// its Taylor polynomial of degree 7 (truncation < 1e−8 relative), `2ⁿ` built from the exponent
/// bits. Pure `f32` arithmetic for `−87 < x < 88` (normal results); outside (and NaN): libm's
/// `expf`.
#[inline]
pub fn exp(x: f32) -> f32 {
    if !(x > -87.0 && x < 88.0) {
        return libm::expf(x);
    }
    const LN2_HI: f32 = 0.6933594; // = 355/512 exactly: n · LN2_HI is exact
    const LN2_LO: f32 = -2.1219444e-4;
    const SHIFT: f32 = 12_582_912.0; // 1.5 · 2²³
    let t = x * core::f32::consts::LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let ni = (t.to_bits() as i32).wrapping_sub(SHIFT.to_bits() as i32);
    p * f32::from_bits(((ni + 127) as u32) << 23)
}

/// e^x (the `f64` build's vectorisable kernel; here [`exp`]).
#[inline(always)]
pub fn exp_vec(x: f32) -> f32 {
    exp(x)
}

/// e^x (the `f64` build's low-latency kernel; here [`exp`]).
#[inline(always)]
pub fn exp_low_latency(x: f32) -> f32 {
    exp(x)
}

/// [`exp_low_latency`] of `L` values.
#[inline(always)]
pub fn exp_low_latency_lanes<const L: usize>(x: [f32; L]) -> [f32; L] {
    x.map(exp)
}

/// [`exp_low_latency_lanes`] for arguments the caller keeps in range (the same function in `f32`).
#[inline(always)]
pub fn exp_low_latency_in_range<const L: usize>(x: [f32; L]) -> [f32; L] {
    x.map(exp)
}

/// √x: libm's `sqrtf` (correctly rounded), or on an Arm hard-float target the FPU's
/// `vsqrt.f32` (IEEE 754 correctly rounded too, so the same bits; libm's is ≈ 150 instructions of
/// integer code on an M4F).
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        let bits: u32;
        // SAFETY: moves `x` into s0, takes its square root there and moves it back; s0 is
        // declared clobbered; no memory, no stack.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "vmov s0, {x}",
                "vsqrt.f32 s0, s0",
                "vmov {r}, s0",
                x = in(reg) x.to_bits(),
                r = lateout(reg) bits,
                out("s0") _,
                options(pure, nomem, nostack),
            );
        }
        f32::from_bits(bits)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    libm::sqrtf(x)
}

/// x^y
#[inline(always)]
pub fn pow(x: f32, y: f32) -> f32 {
    libm::powf(x, y)
}

/// Round half away from zero.
#[inline(always)]
pub fn round(x: f32) -> f32 {
    libm::roundf(x)
}
