//! # Batched simulation: several draws of one scenario advanced together, structure-of-arrays
//!
//! Monte Carlo's fast path (`dzlab montecarlo`, the Python package's `montecarlo`): [`run_batch`]
//! runs [`BATCH`] draws of a 2-link RASMC scenario in one loop, each lane equal bit for bit to its
//! single run, so one vector instruction advances four simulations ([`run`]). Its parts: the
//! plant and actuators ([`plant`]) and the core's [`dzlab_core::control::rasmc_batch`].

pub mod plant;
pub mod run;

pub use plant::BATCH;
pub use run::{run_batch, run_batch_metrics};

const _: () = assert!(BATCH == dzlab_core::control::rasmc_batch::BATCH, "one lane count for plant and controller");
