//! `[controller] kind = "goal"`: the reference passed through as the command, `u = q_d`, for an
//! actuator whose input is a goal position: a servo stage in position mode (`[[actuator]] kind =
//! "servo"` with `[actuator.firmware]`), whose own firmware loop closes the position loop. No
//! other actuator takes it (the build refuses `goal` elsewhere, and a position-mode stage refuses
//! every other kind). Simulator-only, `"f64"` only: the law is the identity on `q_d`.

use super::{ControllerKindSpec, common_fields};
use crate::precision::Precision;
use crate::scenario::{NominalSpec, ScenarioError, Validator};
use dzlab_core::Vector;
use dzlab_core::control::{Controller, NominalModel, Sample};
use dzlab_core::dynamics::Manipulator;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `u = q_d` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GoalPassthrough<const N: usize>;

impl<const N: usize> Controller<N> for GoalPassthrough<N> {
    type State = ();

    fn initial_state(&self) {}

    #[inline]
    fn update(&self, _state: &mut (), y: &Sample<N>) -> Vector<N> {
        y.q_ref
    }
}

/// `[controller] kind = "goal"`: no table of its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GoalController {
    /// `[controller.nominal]` (unused by the law: it has no model; friction must be zero).
    pub nominal: NominalSpec,
    /// `"f64"` only.
    #[serde(default)]
    pub precision: Precision,
}

impl ControllerKindSpec for GoalController {
    type Law<const N: usize, M> = GoalPassthrough<N>;
    type State<const N: usize> = ();
    common_fields!();

    fn uses_nominal_friction(&self) -> bool {
        false
    }

    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        _v: &Validator,
        _dt: f64,
        _nominal: NominalModel<N, M>,
    ) -> Result<GoalPassthrough<N>, ScenarioError> {
        Ok(GoalPassthrough)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_is_the_reference() {
        let z = Vector::<1>::zeros();
        let y = Sample {
            t: 0.3,
            q: Vector::<1>::new(0.2),
            dq: Vector::<1>::new(-1.0),
            q_ref: Vector::<1>::new(0.75),
            dq_ref: z,
            ddq_ref: z,
            q_ref_ahead: None,
        };
        assert_eq!(GoalPassthrough::<1>.update(&mut (), &y), Vector::<1>::new(0.75));
    }
}
