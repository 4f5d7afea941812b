//! The engine's integrator is the core's one RK4 ([`dzlab_core::dynamics::rk4`]): the same code
//! steps every plant of the simulator (and the core's own model tests).

pub use dzlab_core::dynamics::rk4::{STAGE_TIME, Stages, rk4};
