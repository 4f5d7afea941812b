//! `[controller] kind = "rasmc"`: seed 000's RASMC, SMC (eq. 31) plus the two RBF networks that
//! estimate and invert the dead zone (eqs. 21–30).

use super::{ControllerKindSpec, common_fields};
use crate::precision::Precision;
use crate::scenario::{EstimatorSpec, NominalSpec, SNormSpec, ScenarioError, SlidingSpec, Validator};
use crate::scenario::{WcNormSpec, WidthConventionSpec};
use dzlab_core::control::{NominalModel, Rasmc, RasmcState};
use dzlab_core::dynamics::Manipulator;
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "rasmc"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RasmcController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.sliding]`.
    pub sliding: SlidingSpec,
    /// `[controller.estimator]`.
    pub estimator: EstimatorSpec,
    /// `"f64"` or `"f32"`.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for RasmcController {
    type Law<const N: usize, M> = Rasmc<N, M>;
    type State<const N: usize> = RasmcState<N>;
    common_fields!();

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<Rasmc<N, M>, ScenarioError> {
        let law = v.sliding::<N, M>(&self.sliding, nominal)?;
        let (nn, s_norm, wc_norm) = self.networks(v, N)?;
        let nn: [DeadZoneNn; N] = core::array::from_fn(|j| nn[j]);
        Rasmc::new(law, nn, s_norm, wc_norm, dt).map_err(|e| v.param("controller.estimator", e))
    }
}

impl RasmcController {
    /// `[controller.estimator]` validated for `n` joints: one estimator/compensator pair per
    /// joint (every layer built from the one table), and the meanings of `‖s‖` and `‖Ŵ_C‖`. The
    /// fixed-size [`Rasmc`] and the heap-sized [`dzlab_core::control::RasmcDyn`] both take these.
    pub(crate) fn networks(&self, v: &Validator, n: usize) -> Result<(Vec<DeadZoneNn>, SNorm, WcNorm), ScenarioError> {
        let e = &self.estimator;
        let conv = match e.width_convention {
            WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
            WidthConventionSpec::BSquared => WidthConvention::BSquared,
        };
        let layer = RbfLayer::new(&e.centres, &[e.width], conv).map_err(|e| v.param("controller.estimator", e))?;
        let sg = v.positive_values("controller.estimator.s_gain", &e.s_gain, n)?;
        let tg = v.positive_values("controller.estimator.t_gain", &e.t_gain, n)?;
        let wd = v.per_joint("controller.estimator.w_d0", &e.w_d0, n)?;
        let wc = v.per_joint("controller.estimator.w_c0", &e.w_c0, n)?;
        let nn = (0..n)
            .map(|j| DeadZoneNn {
                estimator: layer,
                compensator: layer,
                s_gain: sg[j],
                t_gain: tg[j],
                k1: e.k1,
                k2: e.k2,
                w_d0: wd[j],
                w_c0: wc[j],
            })
            .collect();
        let s_norm = match e.s_norm {
            SNormSpec::Joint => SNorm::Joint,
            SNormSpec::Vector => SNorm::Vector,
        };
        let wc_norm = match e.wc_norm {
            WcNormSpec::Matrix => WcNorm::Matrix,
            WcNormSpec::Joint => WcNorm::Joint,
        };
        Ok((nn, s_norm, wc_norm))
    }
}
