//! `[controller] kind = "discrete_pd"`: seed 002's discrete PD `−k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)`.

use super::{ControllerKindSpec, common_fields};
use crate::discrete_control::{DiscretePdSpec, discrete_pd};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, ScenarioError, Validator};
use dzlab_core::control::{Controller, DiscretePd, NominalModel};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "discrete_pd"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DiscretePdController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.discrete_pd]`.
    pub discrete_pd: DiscretePdSpec,
    /// `"f64"` only.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for DiscretePdController {
    type Law<const N: usize, M> = DiscretePd<N>;
    type State<const N: usize> = <DiscretePd<N> as Controller<N>>::State;
    common_fields!();

    fn uses_nominal_friction(&self) -> bool {
        false
    }

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        _dt: f64,
        _nominal: NominalModel<N, M>,
    ) -> Result<DiscretePd<N>, ScenarioError> {
        discrete_pd::<N>(v, &self.discrete_pd)
    }
}
