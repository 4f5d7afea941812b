//! # dzlab-core
//!
//! Everything that runs once per control sample, in `no_std` Rust: manipulator dynamics, actuator
//! models (dead zone, its inverse, saturation, friction), estimators (Gaussian RBF layers, the
//! Selmic–Lewis dead-zone estimator/compensator pair, the sign-split dead-zone RLS), sensors
//! (encoder quantisation, time-aligned differentiation, delay line) and controllers (PD, sliding
//! mode, RASMC, and seed 001's PD excitation and passivity-based master–slave SMC with the inverse
//! dead zone).
//!
//! The simulator (`dzlab-sim`) and firmware call exactly this code. Nothing here allocates on the
//! hot path; configuration is immutable and the mutable part of a controller lives in a separate
//! state value (`Controller::State`) that the caller owns.
//!
//! Conventions used throughout:
//! - joint angles `q` in rad, velocities in rad/s, torques in N·m (or the actuator's command unit);
//! - tracking error `e = q_d − q` (seed 000, eq. 27), so a positive error asks for positive torque;
//! - diagonal gain matrices are stored as vectors of their diagonals.
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod actuator;
pub mod control;
pub mod dynamics;
pub mod error;
pub mod estimator;
pub mod math;
pub mod sensor;

pub use error::ParamError;

/// The scalar every controller, estimator and model of this crate computes in.
///
/// One source, two precisions (as Dimforge's `rapier3d` / `rapier3d-f64` do): this package,
/// `dzlab-core`, is the `f64` build the simulator runs; the package `dzlab-core-f32` compiles these
/// same files with the `f32` feature, so that a Cortex-M4F's single-precision FPU runs them in
/// hardware. Each equation is written once, on `Real`; only [`math`]'s scalar routines have one
/// implementation per precision (libm's `f32` functions for `f32`).
#[cfg(not(dzlab_f32))]
pub type Real = f64;
/// The scalar every controller, estimator and model of this crate computes in (`f32` build, the
/// package `dzlab-core-f32`; see the `f64` build's documentation).
#[cfg(dzlab_f32)]
pub type Real = f32;

/// Column vector of joint quantities (dimension `N`, the number of joints).
pub type Vector<const N: usize> = nalgebra::SVector<Real, N>;
/// `N × N` matrix of joint quantities.
pub type Matrix<const N: usize> = nalgebra::SMatrix<Real, N, N>;
