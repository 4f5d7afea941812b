//! `[controller] kind = "smc"`: sliding-mode control, eq. (31) of seed 000.

use super::{ControllerKindSpec, common_fields};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, ScenarioError, SlidingSpec, Validator};
use dzlab_core::control::{NominalModel, Smc, SmcState};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "smc"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SmcController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.sliding]`.
    pub sliding: SlidingSpec,
    /// `"f64"` or `"f32"`.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for SmcController {
    type Law<const N: usize, M> = Smc<N, M>;
    type State<const N: usize> = SmcState<N>;
    common_fields!();

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        _dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<Smc<N, M>, ScenarioError> {
        Ok(Smc { law: v.sliding::<N, M>(&self.sliding, nominal)? })
    }
}
