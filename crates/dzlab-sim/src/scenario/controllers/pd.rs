//! `[controller] kind = "pd"`: PD with optional nominal gravity compensation.

use super::{ControllerKindSpec, common_fields};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, PdSpec, ScenarioError, Validator};
use dzlab_core::control::{NominalModel, Pd};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "pd"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PdController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.pd]`.
    pub pd: PdSpec,
    /// `"f64"` or `"f32"`.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for PdController {
    type Law<const N: usize, M> = Pd<N, M>;
    type State<const N: usize> = ();
    common_fields!();

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        _dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<Pd<N, M>, ScenarioError> {
        let p = &self.pd;
        let kp = v.joint_vec::<N>("controller.pd.kp", &p.kp, 0.0, ">= 0")?;
        let kd = v.joint_vec::<N>("controller.pd.kd", &p.kd, 0.0, ">= 0")?;
        Pd::new(kp, kd, p.gravity_compensation.then_some(nominal.model)).map_err(|e| v.param("controller.pd", e))
    }
}
