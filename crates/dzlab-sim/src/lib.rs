//! # dzlab-sim
//!
//! The std side of dzlab: continuous plants and their integrator, the sampled-data simulator loop
//! (zero-order hold, plant sub-steps, recording, termination), scenario files (TOML → validated
//! runtime types), metrics over finished traces, the built-in studies and their embedded files
//! ([`builtin`]).
//!
//! Controllers and estimators come from `dzlab-core`, unchanged: the simulator calls exactly the
//! code that firmware runs.

pub mod batch;
pub mod builtin;
pub mod cmaes;
pub mod csv_input;
pub mod discrete_control;
pub mod engine;
pub mod file;
pub mod inputs;
pub mod joint_limits;
pub mod json_schema;
pub mod kind;
pub mod metrics;
pub mod plant;
pub mod precision;
pub mod reference;
pub mod scenario;
pub mod servo_fit;
pub mod servo_log;
pub mod servo_plant;
pub mod servo_replay;
pub mod servo_scenario;
pub mod signal;
pub mod simulator;
pub mod studies;
pub mod teleop;
pub mod trace;
pub mod urdf;

pub use kind::ScenarioKind;
pub use scenario::{Scenario, ScenarioError};
pub use simulator::{RunOutput, SimConfig, Termination};
pub use trace::Trace;
