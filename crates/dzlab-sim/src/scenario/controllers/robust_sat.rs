//! `[controller] kind = "robust_sat"`: seed 002's saturated robust law `sat(K₁ x + K₂ f̂)`.

use super::{ControllerKindSpec, common_fields};
use crate::discrete_control::{RobustSpec, robust_sat};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, ScenarioError, Validator};
use dzlab_core::control::{NominalModel, RobustSat, RobustSatState};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "robust_sat"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobustSatController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.robust]`.
    pub robust: RobustSpec,
    /// `"f64"` only.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for RobustSatController {
    type Law<const N: usize, M> = RobustSat<N, M>;
    type State<const N: usize> = RobustSatState<N>;
    common_fields!();

    fn uses_nominal_friction(&self) -> bool {
        false
    }

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<RobustSat<N, M>, ScenarioError> {
        robust_sat::<N, M>(v, &self.robust, dt, nominal.model)
    }
}
