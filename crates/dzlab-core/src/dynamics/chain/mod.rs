//! # General serial chains (and trees) of revolute and prismatic joints
//!
//! A [`ChainModel`] holds flat per-joint arrays (parent index, joint kind and axis, placement,
//! spatial inertia, armature, friction, limits), like Pinocchio's `Model`; a [`ChainData`] is the
//! preallocated workspace the algorithms write into, like Pinocchio's `Data`. The algorithms are
//! free functions in Pinocchio's style, `rnea(&model, &mut data, q, v, a)`:
//!
//! | function | computes |
//! |---|---|
//! | [`rnea`] | `τ = M q̈ + C q̇ + G` (recursive Newton–Euler) |
//! | [`nonlinear_effects`], [`coriolis_torque`], [`gravity`] | `C q̇ + G`, `C q̇`, `G` |
//! | [`crba`] | `M(q)` (composite rigid body) |
//! | [`coriolis_matrix`] | `C(q, q̇)` with `Ṁ − 2C` skew (Echeandia–Wensing) |
//! | [`aba`] | `q̈` (articulated body) |
//! | [`forward_kinematics`], [`tool_placement`] | body and tool placements |
//! | [`jacobian`], [`tool_jacobian`] | the geometric Jacobian |
//!
//! [`rnea_with`], [`gravity_with`] and [`aba_with`] take only their own smaller workspaces
//! ([`RneaData`], [`AbaData`]), which the `Manipulator` impl builds per call.
//!
//! Everything lives on the stack (`N` is a const generic): no call allocates. For a joint count
//! known only at run time (a 101-joint humanoid, a 1000-joint chain) [`heap`] (`alloc` feature)
//! holds the same arrays in `Vec`s; both forms run the algorithms' one code, written over the
//! borrowed views of `view` ([`ChainRef`], [`RneaRef`], [`AbaRef`], [`KinematicsRef`]), and give
//! the same bits. `ChainModel<N>`
//! implements [`Manipulator<N>`](super::Manipulator), so PD, SMC and RASMC drive chains unchanged;
//! it overrides the trait's defaults with the fast algorithms (ABA for forward dynamics, RNEA for
//! inverse dynamics and gravity).
//!
//! Conventions: see [`spatial`]. Friction (viscous, Coulomb) is stored per joint but is not a
//! rigid-body term; plants take it from [`ChainModel::friction`].
use crate::Real;

mod algorithms;
#[cfg(feature = "alloc")]
pub mod coupled;
#[cfg(feature = "alloc")]
pub mod heap;
mod model;
pub mod spatial;
mod view;

pub use algorithms::{
    aba, aba_with, coriolis_matrix, coriolis_torque, crba, forward_kinematics, gravity, gravity_with, jacobian,
    nonlinear_effects, rnea, rnea_with, tool_jacobian, tool_placement,
};
#[cfg(feature = "alloc")]
pub use heap::{ChainDataDyn, ChainModelDyn};
pub use model::{ChainError, ChainModel, DhLink, JointKind, inertia_is_physical};
use spatial::{ArticulatedInertia, Force, Inertia, Motion, Se3};
pub use view::{AbaRef, ChainRef, KinematicsRef, RneaRef};

use super::{DynamicsTerms, Manipulator};
use crate::{Matrix, Vector};

/// Workspace of the recursive Newton–Euler algorithm ([`rnea_with`], [`gravity_with`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RneaData<const N: usize> {
    /// Placement of body `i` in its parent body.
    pub li_m_i: [Se3; N],
    /// Body twists, local frames.
    pub v: [Motion; N],
    /// Body spatial accelerations, local frames (gravity included as a base acceleration).
    pub a: [Motion; N],
    /// Body forces, local frames.
    pub f: [Force; N],
    /// Joint torques of the last call.
    pub tau: Vector<N>,
}

impl<const N: usize> RneaData<N> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        Self {
            li_m_i: [Se3::IDENTITY; N],
            v: [Motion::ZERO; N],
            a: [Motion::ZERO; N],
            f: [Force::ZERO; N],
            tau: Vector::zeros(),
        }
    }
}

impl<const N: usize> Default for RneaData<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Workspace of the articulated-body algorithm ([`aba_with`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AbaData<const N: usize> {
    /// Placement of body `i` in its parent body.
    pub li_m_i: [Se3; N],
    /// Body twists, local frames.
    pub v: [Motion; N],
    /// Body spatial accelerations, local frames.
    pub a: [Motion; N],
    /// Articulated inertias.
    pub ia: [ArticulatedInertia; N],
    /// Articulated bias forces.
    pub pa: [Force; N],
    /// Velocity-product accelerations `v_i × S_i q̇_i`.
    pub c: [Motion; N],
    /// `U_i = I^A_i S_i`.
    pub u_col: [Force; N],
    /// `1 / D_i`.
    pub d_inv: [Real; N],
    /// `u_i = τ_i − S_iᵀ p^A_i`.
    pub u: [Real; N],
    /// Joint accelerations of the last call.
    pub ddq: Vector<N>,
}

impl<const N: usize> AbaData<N> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        Self {
            li_m_i: [Se3::IDENTITY; N],
            v: [Motion::ZERO; N],
            a: [Motion::ZERO; N],
            ia: [ArticulatedInertia::default(); N],
            pa: [Force::ZERO; N],
            c: [Motion::ZERO; N],
            u_col: [Force::ZERO; N],
            d_inv: [0.0; N],
            u: [0.0; N],
            ddq: Vector::zeros(),
        }
    }
}

impl<const N: usize> Default for AbaData<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Workspace of all chain algorithms for a model of `N` joints. Build it once with
/// [`ChainData::new`]; the algorithms overwrite what they use. Public fields hold the results of
/// the last call: `rnea.tau` after [`rnea`], [`nonlinear_effects`], [`coriolis_torque`] or
/// [`gravity`]; `aba.ddq` after [`aba`]; `mass` after [`crba`]; `coriolis` after
/// [`coriolis_matrix`]; `o_m_i` after [`forward_kinematics`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainData<const N: usize> {
    /// RNEA workspace.
    pub rnea: RneaData<N>,
    /// ABA workspace.
    pub aba: AbaData<N>,
    /// Placement of body `i` in its parent body (kinematics, CRBA).
    pub li_m_i: [Se3; N],
    /// Placement of body `i` in the base frame.
    pub o_m_i: [Se3; N],
    /// Mass matrix of the last [`crba`].
    pub mass: Matrix<N>,
    /// Coriolis matrix of the last [`coriolis_matrix`].
    pub coriolis: Matrix<N>,
    /// Joint twist columns in the base frame.
    pub s_world: [Motion; N],
    /// Their rates `v_i × S_i` (Coriolis matrix).
    pub ds_world: [Motion; N],
    /// Body twists in the base frame (Coriolis matrix).
    pub v_world: [Motion; N],
    /// Composite inertias (CRBA).
    pub ycrb: [Inertia; N],
}

impl<const N: usize> Default for ChainData<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> ChainData<N> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        Self {
            rnea: RneaData::new(),
            aba: AbaData::new(),
            li_m_i: [Se3::IDENTITY; N],
            o_m_i: [Se3::IDENTITY; N],
            mass: Matrix::zeros(),
            coriolis: Matrix::zeros(),
            s_world: [Motion::ZERO; N],
            ds_world: [Motion::ZERO; N],
            v_world: [Motion::ZERO; N],
            ycrb: [Inertia::ZERO; N],
        }
    }
}

impl<const N: usize> Manipulator<N> for ChainModel<N> {
    fn terms(&self, q: &Vector<N>, dq: &Vector<N>) -> DynamicsTerms<N> {
        let mut d = ChainData::new();
        let mass = *crba(self, &mut d, q);
        let coriolis = *coriolis_matrix(self, &mut d, q, dq);
        let gravity = *gravity_with(self, &mut d.rnea, q);
        DynamicsTerms { mass, coriolis, gravity }
    }

    fn mass_matrix(&self, q: &Vector<N>) -> Matrix<N> {
        *crba(self, &mut ChainData::new(), q)
    }

    fn coriolis_matrix(&self, q: &Vector<N>, dq: &Vector<N>) -> Matrix<N> {
        *coriolis_matrix(self, &mut ChainData::new(), q, dq)
    }

    fn gravity(&self, q: &Vector<N>) -> Vector<N> {
        *gravity_with(self, &mut RneaData::new(), q)
    }

    fn inverse_dynamics(&self, q: &Vector<N>, dq: &Vector<N>, ddq: &Vector<N>) -> Vector<N> {
        *rnea_with(self, &mut RneaData::new(), q, dq, ddq)
    }

    fn forward_dynamics(&self, q: &Vector<N>, dq: &Vector<N>, tau: &Vector<N>) -> Vector<N> {
        *aba_with(self, &mut AbaData::new(), q, dq, tau)
    }
}

impl ChainModel<2> {
    /// The chain equivalent of the closed-form [`TwoLinkArm`](super::TwoLinkArm) (standard
    /// `G1`): two revolute joints about `z`, point masses at the link ends, angles from the
    /// horizontal `x` axis, gravity along `−y`.
    pub fn from_two_link(arm: &super::TwoLinkArm) -> Self {
        use spatial::V3;
        let mut m = Self::serial_template();
        m.gravity = V3::new(0.0, -arm.g, 0.0);
        m.placement[1] = Se3 { rot: spatial::M3::identity(), trans: V3::new(arm.l1, 0.0, 0.0) };
        m.inertia[0] = Inertia::point_mass(arm.m1, V3::new(arm.l1, 0.0, 0.0));
        m.inertia[1] = Inertia::point_mass(arm.m2, V3::new(arm.l2, 0.0, 0.0));
        m.tool = Se3 { rot: spatial::M3::identity(), trans: V3::new(arm.l2, 0.0, 0.0) };
        m
    }
}

#[cfg(test)]
mod tests;
