//! # Batched simulation: several draws of one scenario advanced together, structure-of-arrays.

pub mod plant;
