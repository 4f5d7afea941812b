//! The `f32` scalar routines (the package `dzlab-core-f32`, for a single-precision FPU such as the
//! Cortex-M4F's): the pure-Rust `libm` crate's `f32` functions, the same code on host and target,
//! so the `f32` simulation and the `f32` firmware compute the same bits. The `f64` build's
//! hand-written kernels (Cody–Waite `sin_cos`, the Estrin-form `exp`) are latency work for the
//! host's vector units; here every routine is libm's correctly reduced single-precision one.

/// floor(x)
#[inline(always)]
pub fn floor(x: f32) -> f32 {
    libm::floorf(x)
}

/// sin(x)
#[inline(always)]
pub fn sin(x: f32) -> f32 {
    libm::sinf(x)
}

/// cos(x)
#[inline(always)]
pub fn cos(x: f32) -> f32 {
    libm::cosf(x)
}

/// `(sin x, cos x)` (libm's `sincosf`).
#[inline(always)]
pub fn sin_cos(x: f32) -> (f32, f32) {
    libm::sincosf(x)
}

/// `(sin, cos)` of two angles: two [`sin_cos`] calls.
#[inline(always)]
pub fn sin_cos2(x: [f32; 2]) -> ([f32; 2], [f32; 2]) {
    let (a, b) = (sin_cos(x[0]), sin_cos(x[1]));
    ([a.0, b.0], [a.1, b.1])
}

/// e^x
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    libm::expf(x)
}

/// e^x (the `f64` build's vectorisable kernel; here libm's `expf`).
#[inline(always)]
pub fn exp_vec(x: f32) -> f32 {
    libm::expf(x)
}

/// e^x (the `f64` build's low-latency kernel; here libm's `expf`).
#[inline(always)]
pub fn exp_low_latency(x: f32) -> f32 {
    libm::expf(x)
}

/// [`exp_low_latency`] of `L` values.
#[inline(always)]
pub fn exp_low_latency_lanes<const L: usize>(x: [f32; L]) -> [f32; L] {
    x.map(libm::expf)
}

/// [`exp_low_latency_lanes`] for arguments the caller keeps in range (the same function in `f32`).
#[inline(always)]
pub fn exp_low_latency_in_range<const L: usize>(x: [f32; L]) -> [f32; L] {
    x.map(libm::expf)
}

/// √x
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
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
