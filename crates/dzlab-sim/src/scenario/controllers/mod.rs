//! # Controller kinds: one file per `[controller] kind`, one registry line each
//!
//! A controller kind is one file here: its `[controller]` table as a struct (serde, its JSON
//! Schema from the doc comments) and its [`ControllerKindSpec`] impl, which names the core law it
//! builds and builds it from the validated table. The list in `controller_kinds!` (below) is the
//! only other place a kind is named: from it come the file format's [`ControllerSpec`] (with the
//! externally tagged mirror `scenario/tagged.rs` reads it through), [`ControllerKind`], the runtime
//! [`AnyController`] / [`AnyState`] and their [`Controller`] dispatch, and
//! `ControllerSpec::build`. So adding a kind touches its own file and this one (a `mod` line and
//! a registry line); the law itself lives in the core (`dzlab_core::control`) when it runs on the
//! board, or in the kind's file when it is simulator-only (the toy [`saturated_p`] is; see
//! `CONTRIBUTING.md`).
//!
//! Paths that take only some kinds match on the variants they take and refuse the others by name
//! (the f32 lowering: `pd`, `smc`, `rasmc`; the heap-sized chains: `pd`, `smc`, `rasmc`; the firmware:
//! `pd`, `rasmc`).

mod actor_critic;
mod discrete_pd;
mod goal;
mod pd;
mod rasmc;
mod robust_sat;
pub mod saturated_p;
mod smc;

pub use actor_critic::ActorCriticController;
pub use discrete_pd::DiscretePdController;
pub use goal::GoalController;
pub use pd::PdController;
pub use rasmc::RasmcController;
pub use robust_sat::RobustSatController;
pub use saturated_p::SaturatedPController;
pub use smc::SmcController;

use super::schema::{EstimatorSpec, NominalSpec, SlidingSpec};
use super::{JOINTS, ScenarioError, Validator};
use crate::discrete_control::RobustSpec;
use crate::precision::{Precision, SingleCtl, SingleState};
use dzlab_core::Vector;
use dzlab_core::control::{Controller, NominalModel, Sample};
use dzlab_core::dynamics::{Manipulator, TwoLinkArm};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What a `[controller] kind` is: its table (the implementing struct, read by serde, every key
/// with its unit and range on its doc comment) and the law it builds.
pub trait ControllerKindSpec {
    /// The runtime law for `N` joints on the rigid-body model `M` (a core [`Controller`];
    /// `Box`ed where it is large).
    type Law<const N: usize, M>;
    /// The law's [`Controller::State`].
    type State<const N: usize>;

    /// `[controller.nominal]`.
    fn nominal(&self) -> &NominalSpec;
    /// `controller.precision`.
    fn precision(&self) -> Precision;
    /// Sets `controller.precision`.
    fn set_precision(&mut self, p: Precision);
    /// Whether the law uses `controller.nominal.friction`; `false`: the law uses the rigid-body
    /// model only, and a non-zero friction there is refused (it would be silently ignored).
    fn uses_nominal_friction(&self) -> bool {
        true
    }
    /// Validates the table (ranges, cross-field rules; errors name `controller.…` keys) and builds
    /// the law for the sample period `dt` \[s\] and the nominal model (already validated).
    fn build<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        dt: f64,
        nominal: NominalModel<N, M>,
    ) -> Result<Self::Law<N, M>, ScenarioError>;
}

/// The accessors of the fields every kind has (`nominal`, `precision`), inside an
/// `impl ControllerKindSpec`.
macro_rules! common_fields {
    () => {
        fn nominal(&self) -> &$crate::scenario::NominalSpec {
            &self.nominal
        }
        fn precision(&self) -> $crate::precision::Precision {
            self.precision
        }
        fn set_precision(&mut self, p: $crate::precision::Precision) {
            self.precision = p;
        }
    };
}
use common_fields;

/// The registry: every `[controller] kind` as `Variant "kind" Spec`, in the order of the schema's
/// documentation. Calls `$callback!` with the list (the callback pattern: each generated item
/// below is one small macro over the same list).
macro_rules! controller_kinds {
    ([$($callback:tt)*] $args:tt) => {
        $($callback)*! { $args
            /// PD (+ optional nominal gravity), `[controller.pd]`.
            Pd "pd" PdController,
            /// Sliding-mode control, eq. (31) of seed 000, `[controller.sliding]`.
            Smc "smc" SmcController,
            /// SMC + RBF dead-zone estimator/compensator (seed 000's RASMC), `[controller.sliding]`
            /// and `[controller.estimator]`.
            Rasmc "rasmc" RasmcController,
            /// Seed 002's discrete PD `−k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)`, `[controller.discrete_pd]`.
            DiscretePd "discrete_pd" DiscretePdController,
            /// Seed 002's saturated robust law `sat(K₁ x + K₂ f̂)`, `[controller.robust]`.
            RobustSat "robust_sat" RobustSatController,
            /// Seed 002's actor–critic RBF control, eq. (20): `[controller.discrete_pd]` (its PD
            /// part), `[controller.actor]`, `[controller.critic]` and `[controller.learning]`.
            ActorCritic "actor_critic" ActorCriticController,
            /// A saturated proportional law `u = sat(k_p e)` (the toy kind of `CONTRIBUTING.md`),
            /// `[controller.saturated_p]`.
            SaturatedP "saturated_p" SaturatedPController,
            /// The reference passed through as the goal, `u = q_d`, for a servo stage in position
            /// mode (`[actuator.firmware]`: the servo's own loop closes the loop); no table.
            Goal "goal" GoalController,
        }
    };
}

/// The file format's, the kind names' and the runtime's enums from the registry.
macro_rules! controller_enums {
    (() $($(#[$doc:meta])* $V:ident $name:literal $S:ident,)*) => {
        /// `[controller]`: one variant per `kind`, each owning exactly the tables its law reads,
        /// so a parsed controller cannot lack a part nor carry another kind's table (serde names
        /// the missing or unknown table). Every variant has
        /// - `nominal`: the model the controller believes (`f₀` of eq. 31, gravity compensation
        ///   of PD, `M_τ` and `f̂` of seed 002's controllers);
        /// - `precision`: arithmetic of the controller, `"f64"` (default) or `"f32"`, the core's
        ///   single-precision build as a Cortex-M4F's FPU runs it (`pd`, `smc`, `rasmc` on the
        ///   2-link arm and on chains; see [`crate::precision`]).
        #[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
        #[serde(tag = "kind", deny_unknown_fields)]
        pub enum ControllerSpec {
            $($(#[$doc])* #[serde(rename = $name)] $V($S),)*
        }

        /// [`ControllerSpec`] externally tagged: how it is read (`super::tagged`, which keeps the
        /// position of every error inside `[controller]`). The derive builds `ControllerSpec`'s
        /// variants from it.
        #[derive(Deserialize)]
        #[serde(remote = "ControllerSpec")]
        pub(in crate::scenario) enum ControllerSpecMirror {
            $(#[serde(rename = $name)] $V($S),)*
        }

        /// Controller kinds.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
        pub enum ControllerKind {
            $($(#[$doc])* #[serde(rename = $name)] $V,)*
        }

        impl ControllerKind {
            /// Every kind, in the order of the schema's documentation.
            pub const ALL: &'static [Self] = &[$(Self::$V,)*];

            /// Name as written in files.
            pub fn as_str(&self) -> &'static str {
                match self {
                    $(Self::$V => $name,)*
                }
            }
        }

        impl ControllerSpec {
            /// The `kind` written in the file.
            pub fn kind(&self) -> ControllerKind {
                match self {
                    $(Self::$V(_) => ControllerKind::$V,)*
                }
            }

            /// `[controller.nominal]`, which every kind has.
            pub fn nominal(&self) -> &NominalSpec {
                match self {
                    $(Self::$V(s) => s.nominal(),)*
                }
            }

            /// `controller.precision`.
            pub fn precision(&self) -> Precision {
                match self {
                    $(Self::$V(s) => s.precision(),)*
                }
            }

            /// Sets `controller.precision`.
            pub fn set_precision(&mut self, p: Precision) {
                match self {
                    $(Self::$V(s) => s.set_precision(p),)*
                }
            }

            /// Whether the kind's law uses `controller.nominal.friction`.
            pub fn uses_nominal_friction(&self) -> bool {
                match self {
                    $(Self::$V(s) => s.uses_nominal_friction(),)*
                }
            }

            /// Builds the runtime controller (see [`ControllerKindSpec::build`]).
            pub(crate) fn build<const N: usize, M: Manipulator<N> + Copy>(
                &self,
                v: &Validator,
                dt: f64,
                nominal: NominalModel<N, M>,
            ) -> Result<AnyController<N, M>, ScenarioError> {
                match self {
                    $(Self::$V(s) => s.build(v, dt, nominal).map(AnyController::$V),)*
                }
            }
        }

        /// The runtime controller, dispatched by enum (no `Box<dyn>` in the loop): one variant per
        /// kind (its [`ControllerKindSpec::Law`]), and the single-precision lowering of `pd`,
        /// `smc` and `rasmc`. RASMC's inline weight storage makes it a large variant; one value
        /// exists per run, so it is not boxed.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone, PartialEq)]
        pub enum AnyController<const N: usize = JOINTS, M = TwoLinkArm> {
            $($(#[$doc])* $V(<$S as ControllerKindSpec>::Law<N, M>),)*
            /// A 2-link or chain controller in single precision (`[controller] precision = "f32"`).
            Single(Box<SingleCtl<N>>),
        }

        /// The state of an [`AnyController`]: the state of the controller inside it.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone)]
        pub enum AnyState<const N: usize> {
            $($(#[$doc])* $V(<$S as ControllerKindSpec>::State<N>),)*
            /// A single-precision controller's state.
            Single(SingleState<N>),
        }

        /// One controller of any kind as one [`Controller`]: what PIL, the Python binding and a
        /// user's loop take when the kind is known only at run time. The engine itself
        /// monomorphises each kind (`each_controller!`, the same variants) so its per-step calls
        /// inline.
        impl<const N: usize, M: Manipulator<N>> Controller<N> for AnyController<N, M> {
            type State = AnyState<N>;

            fn initial_state(&self) -> AnyState<N> {
                match self {
                    $(AnyController::$V(c) => AnyState::$V(c.initial_state()),)*
                    AnyController::Single(c) => AnyState::Single(c.initial_state()),
                }
            }

            fn update(&self, st: &mut AnyState<N>, y: &Sample<N>) -> Vector<N> {
                match (self, st) {
                    $((AnyController::$V(c), AnyState::$V(s)) => c.update(s, y),)*
                    (AnyController::Single(c), AnyState::Single(s)) => c.update(s, y),
                    _ => unreachable!("{WRONG_STATE}"),
                }
            }

            fn command(&self, st: &mut AnyState<N>, y: &Sample<N>) -> Vector<N> {
                match (self, st) {
                    $((AnyController::$V(c), AnyState::$V(s)) => c.command(s, y),)*
                    (AnyController::Single(c), AnyState::Single(s)) => c.command(s, y),
                    _ => unreachable!("{WRONG_STATE}"),
                }
            }

            fn adapt(&self, st: &mut AnyState<N>, y: &Sample<N>) {
                match (self, st) {
                    $((AnyController::$V(c), AnyState::$V(s)) => c.adapt(s, y),)*
                    (AnyController::Single(c), AnyState::Single(s)) => c.adapt(s, y),
                    _ => unreachable!("{WRONG_STATE}"),
                }
            }

            fn preview_samples(&self) -> usize {
                each_controller!(self, k => k.preview_samples())
            }

            fn diagnostic_names(&self) -> &'static [&'static str] {
                each_controller!(self, k => k.diagnostic_names())
            }

            fn diagnostics(&self, st: &AnyState<N>, out: &mut [f64]) {
                match (self, st) {
                    $((AnyController::$V(c), AnyState::$V(s)) => c.diagnostics(s, out),)*
                    (AnyController::Single(c), AnyState::Single(s)) => c.diagnostics(s, out),
                    _ => unreachable!("{WRONG_STATE}"),
                }
            }
        }
    };
}

/// The match arms of `each_controller!` from the registry.
macro_rules! each_controller_match {
    (($c:expr, $k:ident, $e:expr) $($(#[$doc:meta])* $V:ident $name:literal $S:ident,)*) => {
        match $c {
            $($crate::scenario::AnyController::$V($k) => $e,)*
            $crate::scenario::AnyController::Single($k) => $e,
        }
    };
}
pub(crate) use each_controller_match;

/// Calls `$e` with `$k` bound to the concrete controller of an [`AnyController`] (each kind's
/// [`ControllerKindSpec::Law`], monomorphised).
macro_rules! each_controller {
    ($c:expr, $k:ident => $e:expr) => {
        $crate::scenario::controllers::controller_kinds!([$crate::scenario::controllers::each_controller_match](
            $c, $k, $e
        ))
    };
}
pub(crate) use {controller_kinds, each_controller};

const WRONG_STATE: &str = "an AnyState comes from its own controller's initial_state";

controller_kinds!([controller_enums]());

impl ControllerSpec {
    /// `[controller.sliding]` of `smc` and `rasmc`.
    pub fn sliding(&self) -> Option<&SlidingSpec> {
        match self {
            Self::Smc(s) => Some(&s.sliding),
            Self::Rasmc(s) => Some(&s.sliding),
            _ => None,
        }
    }

    /// `[controller.estimator]` of `rasmc`.
    pub fn estimator(&self) -> Option<&EstimatorSpec> {
        match self {
            Self::Rasmc(s) => Some(&s.estimator),
            _ => None,
        }
    }

    /// `[controller.robust]` of `robust_sat`.
    pub fn robust(&self) -> Option<&RobustSpec> {
        match self {
            Self::RobustSat(s) => Some(&s.robust),
            _ => None,
        }
    }
}
