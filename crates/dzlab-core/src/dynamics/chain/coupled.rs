//! # Chains with mimic joints, in reduced coordinates
//!
//! A mimic joint `j` follows another joint (its primary `i`): `q_j = m q_i + o` (URDF's `<mimic
//! joint multiplier offset>`), so the chain has fewer coordinates than joints. With the full
//! chain's model (every joint its own coordinate, [`ChainModelDyn`]) and the constant coupling
//! `q_full = G q + o_vec` (each full joint's row of `G` has one entry: 1 at its own coordinate, or
//! `m` at its primary's), the velocities and accelerations are `G q̇`, `G q̈` (`G` is constant), and
//! the dynamics in the reduced coordinates are
//!
//! `M_r(q) = Gᵀ M(G q + o) G`, `h_r(q, q̇) = Gᵀ h(G q + o, G q̇)`, `τ_r = Gᵀ τ_full`,
//!
//! as Pinocchio's mimic joints (`buildModelFromUrdf(…, mimic=True)`) give them. [`Coupling`]
//! holds `G` as index and multiplier lists; [`CoupledData`] is the workspace, allocated once:
//! no function here allocates.

use super::heap::{self, ChainDataDyn, ChainModelDyn};
use crate::Real;
use alloc::vec;
use alloc::vec::Vec;
use nalgebra::DMatrix;

/// The constant map from reduced coordinates to the full chain's joints: full joint `j` is
/// `multiplier[j] · q[source[j]] + offset[j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupling {
    /// The reduced coordinate each full joint follows.
    pub source: Vec<usize>,
    /// Its multiplier (1 for a joint that is its own coordinate).
    pub multiplier: Vec<Real>,
    /// Its offset (0 for a joint that is its own coordinate).
    pub offset: Vec<Real>,
    /// Number of reduced coordinates.
    pub coordinates: usize,
}

impl Coupling {
    /// Number of joints of the full chain.
    pub fn joints(&self) -> usize {
        self.source.len()
    }

    /// `q_full = G q + o`.
    #[inline]
    pub fn expand_q(&self, q: &[Real], full: &mut [Real]) {
        for j in 0..self.source.len() {
            full[j] = self.multiplier[j] * q[self.source[j]] + self.offset[j];
        }
    }

    /// `v_full = G v` (velocities and accelerations).
    #[inline]
    pub fn expand_v(&self, v: &[Real], full: &mut [Real]) {
        for j in 0..self.source.len() {
            full[j] = self.multiplier[j] * v[self.source[j]];
        }
    }

    /// `x = Gᵀ x_full` (generalised forces).
    #[inline]
    pub fn reduce(&self, full: &[Real], x: &mut [Real]) {
        x.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..self.source.len() {
            x[self.source[j]] += self.multiplier[j] * full[j];
        }
    }

    /// `M_r = Gᵀ M G`.
    pub fn reduce_matrix(&self, full: &DMatrix<Real>, m: &mut DMatrix<Real>) {
        m.fill(0.0);
        let n = self.source.len();
        for a in 0..n {
            let (ra, ma) = (self.source[a], self.multiplier[a]);
            for b in 0..n {
                m[(ra, self.source[b])] += ma * self.multiplier[b] * full[(a, b)];
            }
        }
    }
}

/// Workspace of the reduced dynamics (allocated once by [`CoupledData::new`]).
#[derive(Debug, Clone)]
pub struct CoupledData {
    /// The full chain's workspace.
    pub full: ChainDataDyn,
    q: Vec<Real>,
    v: Vec<Real>,
    a: Vec<Real>,
    /// The reduced mass matrix of the last [`crba`] or [`aba`] (its Cholesky factor after [`aba`]).
    pub mass: DMatrix<Real>,
    /// The reduced forces of the last [`rnea`], [`bias`], [`gravity`]; accelerations of [`aba`].
    pub out: Vec<Real>,
}

impl CoupledData {
    /// The workspace of a coupling.
    pub fn new(c: &Coupling) -> Self {
        let (n, r) = (c.joints(), c.coordinates);
        Self {
            full: ChainDataDyn::new(n),
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            mass: DMatrix::zeros(r, r),
            out: vec![0.0; r],
        }
    }
}

/// `M_r(q) = Gᵀ M(G q + o) G`, in `data.mass`.
pub fn crba<'d>(model: &ChainModelDyn, c: &Coupling, data: &'d mut CoupledData, q: &[Real]) -> &'d DMatrix<Real> {
    c.expand_q(q, &mut data.q);
    let m = heap::crba(model, &mut data.full, &data.q);
    c.reduce_matrix(m, &mut data.mass);
    &data.mass
}

/// `Gᵀ RNEA(G q + o, G q̇, G q̈)`: `M_r q̈ + h_r`, in `data.out`.
pub fn rnea<'d>(
    model: &ChainModelDyn,
    c: &Coupling,
    data: &'d mut CoupledData,
    q: &[Real],
    v: &[Real],
    a: &[Real],
) -> &'d [Real] {
    c.expand_q(q, &mut data.q);
    c.expand_v(v, &mut data.v);
    c.expand_v(a, &mut data.a);
    let t = heap::rnea(model, &mut data.full, &data.q, &data.v, &data.a);
    c.reduce(t, &mut data.out);
    &data.out
}

/// The bias `h_r(q, q̇)` (Coriolis, centrifugal and gravity), in `data.out`.
pub fn bias<'d>(model: &ChainModelDyn, c: &Coupling, data: &'d mut CoupledData, q: &[Real], v: &[Real]) -> &'d [Real] {
    c.expand_q(q, &mut data.q);
    c.expand_v(v, &mut data.v);
    data.a.iter_mut().for_each(|x| *x = 0.0);
    let t = heap::rnea(model, &mut data.full, &data.q, &data.v, &data.a);
    c.reduce(t, &mut data.out);
    &data.out
}

/// The gravity forces `G_r(q) = Gᵀ G(G q + o)`, in `data.out`.
pub fn gravity<'d>(model: &ChainModelDyn, c: &Coupling, data: &'d mut CoupledData, q: &[Real]) -> &'d [Real] {
    c.expand_q(q, &mut data.q);
    let t = heap::gravity(model, &mut data.full, &data.q);
    c.reduce(t, &mut data.out);
    &data.out
}

/// The forward dynamics `q̈ = M_r⁻¹ (τ − h_r)` (Cholesky of `M_r` in place), in `data.out`.
/// `M_r` is positive definite where the full chain's `M` is (`G` has full column rank).
pub fn aba<'d>(
    model: &ChainModelDyn,
    c: &Coupling,
    data: &'d mut CoupledData,
    q: &[Real],
    v: &[Real],
    tau: &[Real],
) -> &'d [Real] {
    crba(model, c, data, q);
    bias(model, c, data, q, v);
    let r = c.coordinates;
    for (x, t) in data.out.iter_mut().zip(tau) {
        *x = t - *x;
    }
    let l = &mut data.mass;
    // Cholesky M = L Lᵀ in the lower triangle.
    for j in 0..r {
        let mut d = l[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        let d = crate::math::sqrt(d);
        l[(j, j)] = d;
        for i in j + 1..r {
            let mut s = l[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    let x = &mut data.out;
    for i in 0..r {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    for i in (0..r).rev() {
        let mut s = x[i];
        for k in i + 1..r {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    &data.out
}
