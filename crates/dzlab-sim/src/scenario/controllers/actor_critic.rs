//! `[controller] kind = "actor_critic"`: seed 002's actor–critic RBF control, eq. (20).

use super::{ControllerKindSpec, common_fields};
use crate::discrete_control::{DiscretePdSpec, LayerSpec, LearningSpec, actor_critic};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, ScenarioError, Validator};
use dzlab_core::control::{ActorCritic, ActorCriticState, NominalModel};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller] kind = "actor_critic"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ActorCriticController {
    /// `[controller.nominal]`.
    pub nominal: NominalSpec,
    /// `[controller.discrete_pd]`.
    pub discrete_pd: DiscretePdSpec,
    /// `[controller.actor]`.
    pub actor: LayerSpec,
    /// `[controller.critic]`.
    pub critic: LayerSpec,
    /// `[controller.learning]`.
    pub learning: LearningSpec,
    /// `"f64"` only.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for ActorCriticController {
    /// Boxed: its networks are large.
    type Law<const N: usize, M> = Box<ActorCritic<N, M>>;
    type State<const N: usize> = ActorCriticState<N>;
    common_fields!();

    fn uses_nominal_friction(&self) -> bool {
        false
    }

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<Box<ActorCritic<N, M>>, ScenarioError> {
        let s = self;
        actor_critic::<N, M>(v, &s.discrete_pd, &s.actor, &s.critic, &s.learning, dt, nominal.model).map(Box::new)
    }
}
