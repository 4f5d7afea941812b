//! # Estimators
//!
//! - [`gaussian`] (`alloc`): Gaussian layers on a d-dimensional input with fast kernels (seed 002).
//! - [`rbf`]: Gaussian radial-basis-function layers (seed 000 eq. 8–9).
//! - [`dead_zone_nn`]: the dead-zone estimator `D̂(u_C)` and compensator `û_NN(u)` networks with
//!   their adaptive law (seed 000 eqs. 9, 25, 26; the Selmic–Lewis compensator).
//! - [`rls`]: sign-split recursive least squares of linear dead zones with forgetting, gate, stop
//!   rule and covariance-based confidence (seed 001 eqs. 7–15).
//! - [`received_torque`]: the window-averaged received torque `y` of seed 001 eq. (8) that the RLS
//!   regresses, at the window's centre or in momentum form.

pub mod dead_zone_nn;
#[cfg(feature = "alloc")]
pub mod gaussian;
pub mod rbf;
pub mod received_torque;
pub mod rls;

pub use dead_zone_nn::{DeadZoneNn, DeadZoneNnState, NnOutput, SNorm, WcNorm};
#[cfg(feature = "alloc")]
pub use gaussian::{CentreLayout, GaussianLayer, Kernel};
pub use rbf::{MAX_NODES, RbfLayer, WidthConvention};
pub use received_torque::{ReceivedTorque, windowed_received_torque};
pub use rls::{
    DeadZoneEstimate, DeadZoneRls, DeadZoneRlsState, DirectionStatus, Gate, Rls2, Rls2State, SATURATED_MAJORITY,
    Verdict, Z95,
};
