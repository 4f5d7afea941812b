//! # RASMC of the 2-link arm, four Monte Carlo draws at once (seed 000, Section 3)
//!
//! [`RasmcBatch`] is the 4-lane form of [`Rasmc`]`<2, TwoLinkArm>` for Monte Carlo studies: it
//! advances [`BATCH`] controllers of the same scenario, each with its own numbers (a "lane" per
//! draw), in structure-of-arrays form, so that every node loop of the RBF layers runs over the
//! lanes in one 4-wide vector register (AVX2 `ymm` of `f64` where the caller's function enables
//! it). Per lane it computes exactly what [`Rasmc`] computes, **bit for bit**: the ideal law
//! `u = f₀ + K_g s + K_s sgn(s)` (eq. 31, with `s = c e + ė`, eq. 28, and the auxiliary reference of
//! eq. 29), the compensator `û_NN = Ŵ_Cᵀ ζ_C(u)` and command `u_C = u + û_NN` (eqs. 9, 26), the
//! estimator `D̂(u_C) = Ŵ_Dᵀ ζ_D(u_C)` (eq. 9) and the adaptive law (25), every lane performing
//! the same floating-point operations in the same order as the scalar code (no fused
//! multiply–add; `+ − × ÷ √` are exact per lane in SIMD). The sines and cosines of the measured
//! angles are evaluated for all lanes at once by [`crate::math::sin_cos_lanes`] (per angle
//! the bits of the scalar path's [`crate::math::sin_cos2`]).
//!
//! Arrays are joint-major: `[[Real; BATCH]; 2]` is indexed `[joint][lane]`. Units and signs as in
//! [`Rasmc`]: angles in rad, velocities in rad/s, torques in N·m, `e = q_d − q` (eq. 27).
//!
//! **What the lanes share.** One batched code path needs one structure: the same RBF layers per
//! joint (node count, centres, widths and width convention, hence the same lattice), the same
//! `‖s‖` and `‖Ŵ_C‖` meanings, switching kind and sign, sample period and `G1` form. The numbers
//! may differ per lane: `c`, `K_g`, `K_s`, the boundary-layer widths `φ`, the nominal masses,
//! lengths, gravity and friction, and the networks' gains `S`, `T`, `K1`, `K2` and initial weights.
//! [`RasmcBatch::new`] checks this. Both layers of each joint must use the lattice factorisation
//! ([`crate::estimator::RbfLayer::is_lattice`]).
//!
//! **Fallback.** Where one lane's layer input leaves the lattice range (or is NaN), that joint's
//! layer runs the scalar [`crate::estimator::DeadZoneNn`] code lane by lane for that sample (its direct path for that
//! lane, the shared exponentials for the others), as [`Rasmc`] does: rare, and exact.
use crate::Real;

use super::{Rasmc, RasmcState, Switching, SwitchingSign};
use crate::Vector;
use crate::dynamics::{G1Form, TwoLinkArm};
use crate::estimator::dead_zone_nn::with_blocks;
use crate::estimator::rbf::{LANES, LATTICE_MAX_P, Lattice, MAX_BLOCKS};
use crate::estimator::{DeadZoneNnState, MAX_NODES, SNorm, WcNorm};
use crate::math::{exp_low_latency_in_range, sat, sgn, sin_cos_lanes, sqrt_lanes};

/// Number of lanes (simulations) a [`RasmcBatch`] advances together.
pub const BATCH: usize = 4;

/// One value per lane, `[lane]`.
pub type Lanes = [Real; BATCH];

/// What [`RasmcBatch`] sees at one sampling instant: every lane's measured joint state, and the
/// reference shared by all lanes (the batched form of [`super::Sample`], without preview).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleBatch {
    /// Sampling instant \[s\].
    pub t: Real,
    /// Joint angles `q` \[rad\], `[joint][lane]`.
    pub q: [Lanes; 2],
    /// Joint velocities `q̇` \[rad/s\], `[joint][lane]`.
    pub dq: [Lanes; 2],
    /// Reference `q_d` \[rad\].
    pub q_ref: Vector<2>,
    /// Reference velocity `q̇_d` \[rad/s\].
    pub dq_ref: Vector<2>,
    /// Reference acceleration `q̈_d` \[rad/s²\].
    pub ddq_ref: Vector<2>,
}

impl SampleBatch {
    /// Lane `lane`'s scalar sample (`q_ref_ahead: None`).
    pub fn lane(&self, lane: usize) -> super::Sample<2> {
        super::Sample {
            t: self.t,
            q: Vector::<2>::new(self.q[0][lane], self.q[1][lane]),
            dq: Vector::<2>::new(self.dq[0][lane], self.dq[1][lane]),
            q_ref: self.q_ref,
            dq_ref: self.dq_ref,
            ddq_ref: self.ddq_ref,
            q_ref_ahead: None,
        }
    }
}

/// Four lanes of [`Rasmc`]`<2, TwoLinkArm>` sharing one structure (see the module docs), with
/// their per-lane numbers laid out lane-minor. Immutable while running; the adapted part lives in
/// [`RasmcBatchState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasmcBatch {
    /// The lanes as given (the fallback runs their scalar networks).
    lanes: [Rasmc<2, TwoLinkArm>; BATCH],
    /// Surface slopes `c` \[1/s\].
    c: [Lanes; 2],
    /// `K_g` \[N·m·s/rad\].
    kg: [Lanes; 2],
    /// `K_s` \[N·m\].
    ks: [Lanes; 2],
    /// Boundary-layer widths `φ` \[rad/s\] (1 under `Switching::Sign`, unused).
    phi: [Lanes; 2],
    /// Nominal Coulomb friction \[N·m\].
    coulomb: [Lanes; 2],
    /// Nominal viscous friction \[N·m·s/rad\].
    viscous: [Lanes; 2],
    /// `m2 l2²`, as `TwoLinkArm::terms_trig` computes it.
    m_a: Lanes,
    /// `m2 l1 l2`.
    m_b: Lanes,
    /// `(m1+m2) l1² + m2 l2²`, the constant part of `M11`, summed in the scalar order.
    m11c: Lanes,
    /// `2 m2 l1 l2`.
    two_b: Lanes,
    /// `(m1+m2) l1 g`.
    g1c: Lanes,
    /// `m2 l2 g`.
    g2c: Lanes,
    /// `−S` per joint.
    neg_sg: [Lanes; 2],
    /// `K1 S`.
    k1sg: [Lanes; 2],
    /// `T`.
    tg: [Lanes; 2],
    /// `K1 T`.
    k1tg: [Lanes; 2],
    /// `K2 T`.
    k2tg: [Lanes; 2],
    /// Compensator lattice per joint.
    comp: [Lattice; 2],
    /// Estimator lattice per joint.
    est: [Lattice; 2],
    /// Estimator centres per joint (0 in the padding).
    est_centres: [[Real; MAX_NODES]; 2],
    /// Estimator `1/den` per joint (0 in the padding).
    est_inv_den: [[Real; MAX_NODES]; 2],
    /// Blocks of [`LANES`] nodes covering both layers of each joint.
    blocks: [usize; 2],
    boundary_layer: bool,
    plus: bool,
    g1_standard: bool,
    s_vector: bool,
    wc_matrix: bool,
    dt: Real,
}

/// State of a [`RasmcBatch`]: the weights of every lane and the last sample's signals, `[joint]`
/// `[node][lane]` for node quantities and `[joint][lane]` for the rest (the batched form of
/// [`RasmcState`]; [`RasmcBatchState::lane`] gives one lane's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasmcBatchState {
    /// Estimator weights `Ŵ_D` (0 beyond the nodes).
    pub w_d: [[Lanes; MAX_NODES]; 2],
    /// Compensator weights `Ŵ_C` (0 beyond the nodes).
    pub w_c: [[Lanes; MAX_NODES]; 2],
    /// `ζ_C(u)` of the current sample (0 beyond the nodes).
    pub zc: [[Lanes; MAX_NODES]; 2],
    /// `‖Ŵ_C‖` before the current sample's update, as eq. (25) reads it ([`DeadZoneNnState::wc_norm`]).
    pub wc_norm: [Lanes; 2],
    /// Last command `u_C` \[N·m\].
    pub u_c: [Lanes; 2],
    /// Last ideal command `u` \[N·m\].
    pub u_ideal: [Lanes; 2],
    /// Last compensation `û_NN` \[N·m\].
    pub u_nn: [Lanes; 2],
    /// Last dead-zone estimate `D̂(u_C)` \[N·m\].
    pub d_hat: [Lanes; 2],
    /// Last sliding variable `s` \[rad/s\].
    pub s: [Lanes; 2],
}

impl RasmcBatchState {
    /// Lane `lane`'s network state of joint `j`.
    pub fn nn_lane(&self, j: usize, lane: usize) -> DeadZoneNnState {
        DeadZoneNnState {
            w_d: core::array::from_fn(|i| self.w_d[j][i][lane]),
            w_c: core::array::from_fn(|i| self.w_c[j][i][lane]),
            zc: core::array::from_fn(|i| self.zc[j][i][lane]),
            u_nn: self.u_nn[j][lane],
            u_c: self.u_c[j][lane],
            wc_norm: self.wc_norm[j][lane],
        }
    }

    /// Writes lane `lane`'s network state of joint `j`.
    pub fn set_nn_lane(&mut self, j: usize, lane: usize, n: &DeadZoneNnState) {
        for i in 0..MAX_NODES {
            self.w_d[j][i][lane] = n.w_d[i];
            self.w_c[j][i][lane] = n.w_c[i];
            self.zc[j][i][lane] = n.zc[i];
        }
        self.u_nn[j][lane] = n.u_nn;
        self.u_c[j][lane] = n.u_c;
        self.wc_norm[j][lane] = n.wc_norm;
    }

    /// Lane `lane`'s state in the layout of the scalar controller.
    pub fn lane(&self, lane: usize) -> RasmcState<2> {
        let v = |a: &[Lanes; 2]| Vector::<2>::new(a[0][lane], a[1][lane]);
        RasmcState {
            nn: [self.nn_lane(0, lane), self.nn_lane(1, lane)],
            u_ideal: v(&self.u_ideal),
            u_nn: v(&self.u_nn),
            d_hat: v(&self.d_hat),
            s: v(&self.s),
        }
    }
}

impl RasmcBatch {
    /// The batch of `lanes`, or `None` when the lanes cannot share one batched code path: they
    /// differ in structure (each joint's layers: node count, centres, widths and convention, i.e.
    /// the lattice; `s_norm`, `wc_norm`, switching kind (`Sign` vs `BoundaryLayer`), switching sign,
    /// `dt`, nominal `g1_form`), or a layer is not a lattice layer. Per-lane numbers may differ:
    /// surface `c`, `K_g`, `K_s`, boundary-layer `φ`, nominal `m1 m2 l1 l2 g`, nominal friction,
    /// `S`, `T`, `K1`, `K2`, `w_d0`, `w_c0`.
    pub fn new(lanes: &[Rasmc<2, TwoLinkArm>; BATCH]) -> Option<Self> {
        let r0 = &lanes[0];
        let boundary = |r: &Rasmc<2, TwoLinkArm>| matches!(r.law.switching, Switching::BoundaryLayer(_));
        for r in lanes {
            let same = (0..2)
                .all(|j| r.nn[j].compensator == r0.nn[j].compensator && r.nn[j].estimator == r0.nn[j].estimator)
                && r.s_norm == r0.s_norm
                && r.wc_norm == r0.wc_norm
                && boundary(r) == boundary(r0)
                && r.law.sign == r0.law.sign
                && r.dt.to_bits() == r0.dt.to_bits()
                && r.law.nominal.model.g1_form == r0.law.nominal.model.g1_form;
            if !same {
                return None;
            }
        }
        let lat = |j: usize, est: bool| {
            let n = &r0.nn[j];
            if est { n.estimator.lattice().copied() } else { n.compensator.lattice().copied() }
        };
        let (comp, est) = ([lat(0, false)?, lat(1, false)?], [lat(0, true)?, lat(1, true)?]);
        let per = |f: &dyn Fn(&Rasmc<2, TwoLinkArm>, usize) -> Real| -> [Lanes; 2] {
            core::array::from_fn(|j| core::array::from_fn(|l| f(&lanes[l], j)))
        };
        let model =
            |f: &dyn Fn(&TwoLinkArm) -> Real| -> Lanes { core::array::from_fn(|l| f(&lanes[l].law.nominal.model)) };
        Some(Self {
            lanes: *lanes,
            c: per(&|r, j| r.law.surface.c[j]),
            kg: per(&|r, j| r.law.kg[j]),
            ks: per(&|r, j| r.law.ks[j]),
            phi: per(&|r, j| match r.law.switching {
                Switching::BoundaryLayer(phi) => phi[j],
                Switching::Sign => 1.0,
            }),
            coulomb: per(&|r, j| r.law.nominal.friction.coulomb[j]),
            viscous: per(&|r, j| r.law.nominal.friction.viscous[j]),
            // The factors of `TwoLinkArm::terms_trig`, each with its operations in their order there.
            m_a: model(&|m| m.m2 * m.l2 * m.l2),
            m_b: model(&|m| m.m2 * m.l1 * m.l2),
            m11c: model(&|m| (m.m1 + m.m2) * m.l1 * m.l1 + m.m2 * m.l2 * m.l2),
            two_b: model(&|m| 2.0 * (m.m2 * m.l1 * m.l2)),
            g1c: model(&|m| (m.m1 + m.m2) * m.l1 * m.g),
            g2c: model(&|m| m.m2 * m.l2 * m.g),
            // The factors of `DeadZoneNn::adapt_blocks`, likewise.
            neg_sg: per(&|r, j| -r.nn[j].s_gain),
            k1sg: per(&|r, j| r.nn[j].k1 * r.nn[j].s_gain),
            tg: per(&|r, j| r.nn[j].t_gain),
            k1tg: per(&|r, j| r.nn[j].k1 * r.nn[j].t_gain),
            k2tg: per(&|r, j| r.nn[j].k2 * r.nn[j].t_gain),
            comp,
            est,
            est_centres: core::array::from_fn(|j| *r0.nn[j].estimator.centres_padded()),
            est_inv_den: core::array::from_fn(|j| *r0.nn[j].estimator.inv_den_padded()),
            blocks: core::array::from_fn(|j| r0.nn[j].compensator.blocks().max(r0.nn[j].estimator.blocks())),
            boundary_layer: boundary(r0),
            plus: r0.law.sign == SwitchingSign::Plus,
            g1_standard: r0.law.nominal.model.g1_form == G1Form::Standard,
            s_vector: r0.s_norm == SNorm::Vector,
            wc_matrix: r0.wc_norm == WcNorm::Matrix,
            dt: r0.dt,
        })
    }

    /// The lanes' scalar controllers.
    pub fn lanes(&self) -> &[Rasmc<2, TwoLinkArm>; BATCH] {
        &self.lanes
    }

    /// State at `t = 0`: every lane's [`Rasmc`] initial state.
    pub fn initial_state(&self) -> RasmcBatchState {
        let z = [[0.0; BATCH]; 2];
        let mut st = RasmcBatchState {
            w_d: [[[0.0; BATCH]; MAX_NODES]; 2],
            w_c: [[[0.0; BATCH]; MAX_NODES]; 2],
            zc: [[[0.0; BATCH]; MAX_NODES]; 2],
            wc_norm: z,
            u_c: z,
            u_ideal: z,
            u_nn: z,
            d_hat: z,
            s: z,
        };
        for l in 0..BATCH {
            for j in 0..2 {
                st.set_nn_lane(j, l, &self.lanes[l].nn[j].initial_state());
            }
        }
        st
    }

    /// Every lane's `command` then `adapt` ([`Rasmc`]'s `update`): returns `u_C` \[N·m\].
    #[inline(always)]
    pub fn update(&self, st: &mut RasmcBatchState, y: &SampleBatch) -> [Lanes; 2] {
        let u_c = self.command(st, y);
        self.adapt(st);
        u_c
    }

    /// The law (31) and the compensators (9, 26) of every lane: `u_C` per joint and lane \[N·m\],
    /// the weights untouched (each lane exactly [`Rasmc`]'s `command`).
    #[inline(always)]
    pub fn command(&self, st: &mut RasmcBatchState, y: &SampleBatch) -> [Lanes; 2] {
        let (u, s) = self.ideal(y);
        // The exponents of both joints' compensator factors, all lanes, in one vector pass.
        let (e, ok) = exponents(&self.comp, &u);
        let f = exp_low_latency_in_range(e);
        // ‖Ŵ_C‖² per joint and lane from the batched path, their roots taken together below.
        let (mut sq, mut batched) = ([[0.0; BATCH]; 2], [false; 2]);
        for j in 0..2 {
            let (fa, fb) = factors(&f, j);
            if ok[j].iter().all(|&o| o) {
                with_blocks!(self.blocks[j], B => self.compensate_joint::<B>(st, j, &u[j], fa, fb, &mut sq[j]));
                batched[j] = true;
            } else {
                // Writes the root itself (the scalar code).
                self.compensate_fallback(st, j, &u[j], &ok[j], fa, fb);
            }
        }
        let roots = sqrt_lanes::<{ 2 * BATCH }>(core::array::from_fn(|i| sq[i / BATCH][i % BATCH]));
        sq = core::array::from_fn(|j| core::array::from_fn(|l| roots[j * BATCH + l]));
        for j in 0..2 {
            if batched[j] {
                st.wc_norm[j] = sq[j];
            }
        }
        // Eq. (25) as printed: the cubic leakage of every joint reads ‖Ŵ_C‖_F of the whole matrix.
        if self.wc_matrix {
            let mut f: Lanes = [0.0; BATCH];
            for l in 0..BATCH {
                let mut sq = 0.0;
                for j in 0..2 {
                    sq += st.wc_norm[j][l] * st.wc_norm[j][l];
                }
                f[l] = sq;
            }
            let f = sqrt_lanes(f);
            st.wc_norm = [f; 2];
        }
        st.u_ideal = u;
        st.s = s;
        st.u_c
    }

    /// The estimators (9) and the adaptive law (25) of every lane for the sample of the last
    /// `command` (each lane exactly [`Rasmc`]'s `adapt`).
    #[inline(always)]
    pub fn adapt(&self, st: &mut RasmcBatchState) {
        let sn = if self.s_vector {
            // ‖s‖₂ as nalgebra's `norm` forms it: √(s₁² + s₂²).
            let v: Lanes = core::array::from_fn(|l| st.s[0][l] * st.s[0][l] + st.s[1][l] * st.s[1][l]);
            let v = sqrt_lanes(v);
            [v; 2]
        } else {
            st.s.map(|s| s.map(Real::abs))
        };
        let (e, ok) = exponents(&self.est, &st.u_c);
        let f = exp_low_latency_in_range(e);
        for j in 0..2 {
            let (fa, fb) = factors(&f, j);
            if ok[j].iter().all(|&o| o) {
                with_blocks!(self.blocks[j], B => self.adapt_joint::<B>(st, j, &sn[j], fa, fb));
            } else {
                self.adapt_fallback(st, j, &sn[j], &ok[j], fa, fb);
            }
        }
    }

    /// Lane `lane`'s diagnostics in the layout of [`Rasmc`]'s `diagnostics`: `u_ideal, u_nn,
    /// dz_hat, s` per joint (`out[4 j + c]`).
    pub fn diagnostics(&self, st: &RasmcBatchState, lane: usize, out: &mut [Real]) {
        for j in 0..2 {
            out[4 * j] = st.u_ideal[j][lane];
            out[4 * j + 1] = st.u_nn[j][lane];
            out[4 * j + 2] = st.d_hat[j][lane];
            out[4 * j + 3] = st.s[j][lane];
        }
    }

    /// `(u, s)` of eq. (31) per lane: `SlidingModeLaw::ideal` with `TwoLinkArm::terms_trig` written
    /// out, nalgebra's `M q̈_s + C q̇_s + G + F` in its order (`m₀₀ v₀ + m₀₁ v₁` per row, then the sums
    /// left to right).
    #[inline(always)]
    fn ideal(&self, y: &SampleBatch) -> ([Lanes; 2], [Lanes; 2]) {
        let z = [[0.0; BATCH]; 2];
        let (mut s, mut dqs, mut ddqs, mut sn, mut cs) = (z, z, z, z, z);
        for j in 0..2 {
            for l in 0..BATCH {
                // e = q_d − q, ė = q̇_d − q̇ (eq. 27); s = c e + ė (eq. 28); eq. (29).
                let e = y.q_ref[j] - y.q[j][l];
                let de = y.dq_ref[j] - y.dq[j][l];
                s[j][l] = self.c[j][l] * e + de;
                dqs[j][l] = y.dq_ref[j] + self.c[j][l] * e;
                ddqs[j][l] = y.ddq_ref[j] + self.c[j][l] * de;
            }
        }
        // Every lane's and joint's sin/cos in one vector pass: per angle the bits of `sin_cos`,
        // which are those of the scalar path's `sin_cos2` (`JointTrig::new`).
        let (sv, cv) = sin_cos_lanes::<{ 2 * BATCH }>(core::array::from_fn(|i| y.q[i / BATCH][i % BATCH]));
        for i in 0..2 * BATCH {
            (sn[i / BATCH][i % BATCH], cs[i / BATCH][i % BATCH]) = (sv[i], cv[i]);
        }
        let mut u = z;
        for l in 0..BATCH {
            let (s1, s2, c1, c2) = (sn[0][l], sn[1][l], cs[0][l], cs[1][l]);
            let (dq0, dq1) = (y.dq[0][l], y.dq[1][l]);
            let c12 = c1 * c2 - s1 * s2;
            let m11 = self.m11c[l] + self.two_b[l] * c2;
            let m12 = self.m_a[l] + self.m_b[l] * c2;
            let m22 = self.m_a[l];
            let h = self.m_b[l] * s2;
            let (c00, c01, c10, c11) = (-h * dq1, -h * (dq0 + dq1), h * dq0, 0.0);
            let first = if self.g1_standard { c1 } else { c2 };
            let g2 = self.g2c[l] * c12;
            let g1 = self.g1c[l] * first + g2;
            let f0 = [
                (((m11 * ddqs[0][l] + m12 * ddqs[1][l]) + (c00 * dqs[0][l] + c01 * dqs[1][l])) + g1)
                    + (self.coulomb[0][l] * sgn(dq0) + self.viscous[0][l] * dq0),
                (((m12 * ddqs[0][l] + m22 * ddqs[1][l]) + (c10 * dqs[0][l] + c11 * dqs[1][l])) + g2)
                    + (self.coulomb[1][l] * sgn(dq1) + self.viscous[1][l] * dq1),
            ];
            for j in 0..2 {
                let sj = s[j][l];
                let sw = self.ks[j][l] * if self.boundary_layer { sat(sj / self.phi[j][l]) } else { sgn(sj) };
                let lin = f0[j] + self.kg[j][l] * sj;
                u[j][l] = if self.plus { lin + sw } else { lin - sw };
            }
        }
        (u, s)
    }

    /// `DeadZoneNn::compensate_blocks` of joint `j`, every lane on the lattice path; leaves
    /// `‖Ŵ_C‖²` (the sum before the root) in `sq`.
    #[inline(always)]
    fn compensate_joint<const B: usize>(
        &self,
        st: &mut RasmcBatchState,
        j: usize,
        u: &Lanes,
        fa: Lanes,
        fb: Lanes,
        sq: &mut Lanes,
    ) {
        let lat = &self.comp[j];
        let pw = powers(fb);
        let w_c = &st.w_c[j];
        let zc = &mut st.zc[j];
        let (mut acc_u, mut acc_w) = ([[0.0; BATCH]; LANES], [[0.0; BATCH]; LANES]);
        for b in 0..B {
            for n in 0..LANES {
                let i = LANES * b + n;
                let (k, p) = (lat.k[i], (lat.p[i] & 15) as usize);
                for l in 0..BATCH {
                    let z = fa[l] * k * pw[p][l];
                    let w = w_c[i][l];
                    acc_u[n][l] += w * z;
                    acc_w[n][l] += w * w;
                    zc[i][l] = z;
                }
            }
        }
        for l in 0..BATCH {
            let u_nn = hsum(&acc_u, l);
            st.u_nn[j][l] = u_nn;
            sq[l] = hsum(&acc_w, l);
            st.u_c[j][l] = u[l] + u_nn;
        }
    }

    /// `DeadZoneNn::adapt_blocks` of joint `j`, every lane on the lattice path.
    #[inline(always)]
    fn adapt_joint<const B: usize>(&self, st: &mut RasmcBatchState, j: usize, sn: &Lanes, fa: Lanes, fb: Lanes) {
        let (lat, cen, inv) = (&self.est[j], &self.est_centres[j], &self.est_inv_den[j]);
        let dt = self.dt;
        let pw = powers(fb);
        let (mut g_d, mut leak_d) = ([0.0; BATCH], [0.0; BATCH]);
        for l in 0..BATCH {
            g_d[l] = self.neg_sg[j][l] * st.u_nn[j][l] * st.s[j][l];
            leak_d[l] = self.k1sg[j][l] * sn[l];
        }
        // A copy, not a borrow of `st`: the compiler can then prove that the weight stores below do
        // not alias it, and runs the node loop in vector registers.
        let x: Lanes = st.u_c[j];
        let (mut acc_d, mut acc_s) = ([[0.0; BATCH]; LANES], [[0.0; BATCH]; LANES]);
        let w_d = &mut st.w_d[j];
        for b in 0..B {
            for n in 0..LANES {
                let i = LANES * b + n;
                let (k, p, c, a) = (lat.k[i], (lat.p[i] & 15) as usize, cen[i], inv[i]);
                for l in 0..BATCH {
                    let z = fa[l] * k * pw[p][l];
                    let dz = -2.0 * (x[l] - c) * a * z;
                    let w = w_d[i][l];
                    acc_d[n][l] += w * z;
                    acc_s[n][l] += w * dz;
                    w_d[i][l] = w + dt * (g_d[l] * dz - leak_d[l] * w);
                }
            }
        }
        let (mut g_c, mut leak_c) = ([0.0; BATCH], [0.0; BATCH]);
        for l in 0..BATCH {
            let slope = hsum(&acc_s, l);
            g_c[l] = self.tg[j][l] * st.s[j][l] * slope;
            leak_c[l] = self.k1tg[j][l] * sn[l] + self.k2tg[j][l] * sn[l] * st.wc_norm[j][l];
            st.d_hat[j][l] = hsum(&acc_d, l);
        }
        let zc = &st.zc[j];
        let w_c = &mut st.w_c[j];
        for i in 0..LANES * B {
            for l in 0..BATCH {
                let w = w_c[i][l];
                w_c[i][l] = w + dt * (g_c[l] * zc[i][l] - leak_c[l] * w);
            }
        }
    }

    /// Joint `j`'s compensator when some lane left the lattice range: the scalar code lane by lane.
    #[cold]
    #[inline(never)]
    fn compensate_fallback(
        &self,
        st: &mut RasmcBatchState,
        j: usize,
        u: &Lanes,
        ok: &[bool; BATCH],
        fa: Lanes,
        fb: Lanes,
    ) {
        for l in 0..BATCH {
            let mut n = st.nn_lane(j, l);
            let f = if ok[l] { Some([fa[l], fb[l]]) } else { None };
            self.lanes[l].nn[j].compensate(&mut n, u[l], f);
            st.set_nn_lane(j, l, &n);
        }
    }

    /// Joint `j`'s estimator and eq. (25) when some lane left the lattice range: the scalar code
    /// lane by lane.
    #[cold]
    #[inline(never)]
    fn adapt_fallback(&self, st: &mut RasmcBatchState, j: usize, sn: &Lanes, ok: &[bool; BATCH], fa: Lanes, fb: Lanes) {
        for l in 0..BATCH {
            let mut n = st.nn_lane(j, l);
            let f = if ok[l] { Some([fa[l], fb[l]]) } else { None };
            st.d_hat[j][l] = self.lanes[l].nn[j].adapt(&mut n, st.s[j][l], sn[l], self.dt, f);
            st.set_nn_lane(j, l, &n);
        }
    }
}

/// The lattice exponents `(−a u², 2 a δ u)` of both joints' layers at `x` for every lane
/// (`Lattice::exponents`, its operations in its order), laid out `[A of joint 0, B of joint 0, A of
/// joint 1, B of joint 1]` lane-minor for one [`exp_low_latency_in_range`] pass, and whether each
/// lane is in range. Out of range (or NaN) the exponent is 0, as `lattice_factors` of the scalar
/// controller sets it.
#[inline(always)]
fn exponents(lat: &[Lattice; 2], x: &[Lanes; 2]) -> ([Real; 4 * BATCH], [[bool; BATCH]; 2]) {
    let mut e = [0.0; 4 * BATCH];
    let mut ok = [[false; BATCH]; 2];
    for j in 0..2 {
        let t = &lat[j];
        for l in 0..BATCH {
            let u = x[j][l] - t.c0;
            let r = u.abs() + t.reach;
            let inside = t.a * r * r < 600.0;
            ok[j][l] = inside;
            e[2 * j * BATCH + l] = if inside { -t.a * u * u } else { 0.0 };
            e[(2 * j + 1) * BATCH + l] = if inside { 2.0 * t.a * t.delta * u } else { 0.0 };
        }
    }
    (e, ok)
}

/// Joint `j`'s factors `(A, B)` per lane from the exponentials of [`exponents`].
#[inline(always)]
fn factors(f: &[Real; 4 * BATCH], j: usize) -> (Lanes, Lanes) {
    (core::array::from_fn(|l| f[2 * j * BATCH + l]), core::array::from_fn(|l| f[(2 * j + 1) * BATCH + l]))
}

/// `B⁰ … B¹⁵` per lane by the product tree of the scalar layer (`rbf::powers`).
#[inline(always)]
fn powers(b: Lanes) -> [Lanes; LATTICE_MAX_P + 1] {
    let m = |x: &Lanes, y: &Lanes| -> Lanes { core::array::from_fn(|l| x[l] * y[l]) };
    let b2 = m(&b, &b);
    let b3 = m(&b2, &b);
    let b4 = m(&b2, &b2);
    let (b5, b6, b7, b8) = (m(&b4, &b), m(&b4, &b2), m(&b4, &b3), m(&b4, &b4));
    let (b9, b10, b11, b12) = (m(&b8, &b), m(&b8, &b2), m(&b8, &b3), m(&b8, &b4));
    let (b13, b14, b15) = (m(&b8, &b5), m(&b8, &b6), m(&b8, &b7));
    [[1.0; BATCH], b, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15]
}

/// Lane `l`'s sum of the [`LANES`] node accumulators, pairwise as `dead_zone_nn::hsum`.
#[inline(always)]
fn hsum(a: &[Lanes; LANES], l: usize) -> Real {
    const { assert!(LANES == 4) };
    (a[0][l] + a[1][l]) + (a[2][l] + a[3][l])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuator::Friction;
    use crate::control::sliding_mode::tests::law;
    use crate::control::{Controller, Sample};
    use crate::estimator::{DeadZoneNn, RbfLayer, WidthConvention};

    /// A second lattice layer, narrow enough that `u` of a few hundred N·m leaves its range
    /// (`a (|u − c₀| + δ p_max)² ≥ 600` for `u ≳ 270` or `u ≲ −390`), with 9 nodes (3 blocks).
    fn narrow() -> RbfLayer {
        let c: [Real; 9] = core::array::from_fn(|i| -60.0 + 20.0 * i as Real);
        RbfLayer::new(&c, &[20.0], WidthConvention::BSquared).unwrap()
    }

    /// The structure of one test case, shared by the lanes.
    #[derive(Clone, Copy)]
    struct Case {
        boundary: bool,
        sign: SwitchingSign,
        s_norm: SNorm,
        wc_norm: WcNorm,
        g1_form: G1Form,
        /// Joint 0's layers with width 30 instead of the seed's 100 (its lattice range then ends
        /// near `|u + 50| = 949` N·m).
        narrow0: bool,
    }

    /// Lane `l` of a case: the seed's law and networks with lane-dependent numbers; joint 1 uses
    /// the narrow layer as estimator and compensator.
    fn lane(case: Case, l: usize) -> Rasmc<2, TwoLinkArm> {
        let f = l as Real;
        let mut law = law(case.sign);
        law.surface.c = Vector::<2>::new(6.0 + f, 5.0 + 0.5 * f);
        law.kg = Vector::<2>::new(30.0 + 3.0 * f, 25.0 - 2.0 * f);
        law.ks = Vector::<2>::new(1.0 + 0.3 * f, 0.5 + 0.2 * f);
        law.switching = if case.boundary {
            Switching::BoundaryLayer(Vector::<2>::new(0.05 + 0.02 * f, 0.1 + 0.01 * f))
        } else {
            Switching::Sign
        };
        law.nominal.model = TwoLinkArm {
            m1: 3.0 + 0.2 * f,
            m2: 2.0 - 0.1 * f,
            l1: 0.8 + 0.01 * f,
            l2: 1.0 - 0.02 * f,
            g: 10.0 - 0.1 * f,
            g1_form: case.g1_form,
        };
        law.nominal.friction = Friction::new([0.2 + 0.05 * f, 0.1 * f], [0.01 * f, 0.5]).unwrap();
        let base = crate::estimator::dead_zone_nn::tests::nn();
        let l0 = if case.narrow0 {
            let c = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];
            RbfLayer::new(&c, &[30.0], WidthConvention::TwoBSquared).unwrap()
        } else {
            base.estimator
        };
        let nn0 = DeadZoneNn {
            estimator: l0,
            compensator: l0,
            s_gain: 400.0 + 10.0 * f,
            t_gain: 500.0 - 20.0 * f,
            k1: 0.01 + 0.002 * f,
            k2: 0.001 / (1.0 + f),
            w_d0: 20.0 - f,
            w_c0: 20.0 + 2.0 * f,
        };
        let nn1 = DeadZoneNn {
            estimator: narrow(),
            compensator: narrow(),
            s_gain: 300.0 + 5.0 * f,
            k1: 0.02,
            k2: 0.0005 / (1.0 + f),
            w_d0: 15.0 + f,
            w_c0: 10.0 - 0.5 * f,
            ..base
        };
        Rasmc::new(law, [nn0, nn1], case.s_norm, case.wc_norm, 1e-3).unwrap()
    }

    /// Sample `k`: a shared reference; lane `l` follows it with a lane-dependent sine error, and
    /// lanes 1 and 3 see bursts of a large velocity error (a step of `ė`, so also of `q̈_s`) that
    /// drive `u` to several hundred N·m (joint 1, beyond the narrow layer's lattice range) and, in
    /// lane 3, to about 1.5 kN·m on joint 0 (beyond the width-30 layer's range).
    fn sample_batch(k: usize) -> SampleBatch {
        let t = k as Real * 1e-3;
        let q_ref = Vector::<2>::new(0.5 * (2.0 * t).sin(), 0.4 * (1.5 * t).cos());
        let dq_ref = Vector::<2>::new((2.0 * t).cos(), -0.6 * (1.5 * t).sin());
        let ddq_ref = Vector::<2>::new(-2.0 * (2.0 * t).sin(), -0.9 * (1.5 * t).cos());
        let mut y = SampleBatch { t, q: [[0.0; BATCH]; 2], dq: [[0.0; BATCH]; 2], q_ref, dq_ref, ddq_ref };
        for l in 0..BATCH {
            let (amp, w) = (0.02 + 0.03 * l as Real, 3.0 + l as Real);
            for j in 0..2 {
                let ph = w * t + j as Real;
                y.q[j][l] = q_ref[j] - amp * ph.sin();
                y.dq[j][l] = dq_ref[j] - amp * w * ph.cos();
            }
            let burst = match l {
                1 => (k % 600) >= 300 && (k % 600) < 330,
                3 => (k % 500) >= 100 && (k % 500) < 140,
                _ => false,
            };
            if burst {
                // ė = q̇_d − q̇ grows by 5 (lane 1) or 20 rad/s (lane 3) on joint 0, 10 / 40 on joint 1.
                let (d0, d1) = if l == 1 { (5.0, 10.0) } else { (20.0, 40.0) };
                y.dq[0][l] -= d0;
                y.dq[1][l] -= d1;
            }
        }
        y
    }

    fn bits(a: &[Real]) -> std::vec::Vec<u64> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    /// Runs `samples` samples of `case` through the batch and through four scalar controllers,
    /// asserting bit identity of `u_C`, diagnostics and the whole state at every sample; returns
    /// per joint how many (sample, layer) steps took the batched lattice path and how many the
    /// per-lane fallback.
    fn run(case: Case, samples: usize) -> [[usize; 2]; 2] {
        extern crate std;
        let lanes: [Rasmc<2, TwoLinkArm>; BATCH] = core::array::from_fn(|l| lane(case, l));
        let batch = RasmcBatch::new(&lanes).expect("same structure");
        let mut bst = batch.initial_state();
        let mut sst: [RasmcState<2>; BATCH] = core::array::from_fn(|l| lanes[l].initial_state());
        for l in 0..BATCH {
            assert_eq!(bst.lane(l), sst[l]);
        }
        let mut paths = [[0; 2]; 2];
        let (mut db, mut ds) = ([0.0; 8], [0.0; 8]);
        for k in 0..samples {
            let y = sample_batch(k);
            let uc = batch.command(&mut bst, &y);
            // Which path each joint's layer takes this sample (the batch's rule: all lanes inside).
            let mut inside = [[true; 2]; 2];
            let mut ucs = [[0.0; BATCH]; 2];
            for l in 0..BATCH {
                let ys: Sample<2> = y.lane(l);
                let u = lanes[l].command(&mut sst[l], &ys);
                for j in 0..2 {
                    ucs[j][l] = u[j];
                    inside[j][0] &= lanes[l].nn[j].compensator.lattice_exponents(sst[l].u_ideal[j]).is_some();
                }
            }
            assert_eq!(bits(&uc.concat()), bits(&ucs.concat()), "u_C after command, sample {k}");
            batch.adapt(&mut bst);
            for l in 0..BATCH {
                lanes[l].adapt(&mut sst[l], &y.lane(l));
                for j in 0..2 {
                    inside[j][1] &= lanes[l].nn[j].estimator.lattice_exponents(sst[l].nn[j].u_c).is_some();
                }
                batch.diagnostics(&bst, l, &mut db);
                lanes[l].diagnostics(&sst[l], &mut ds);
                assert_eq!(bits(&db), bits(&ds), "diagnostics, lane {l}, sample {k}");
                let (b, s) = (bst.lane(l), &sst[l]);
                for j in 0..2 {
                    let (bn, sn) = (&b.nn[j], &s.nn[j]);
                    assert_eq!(bits(&bn.w_d), bits(&sn.w_d), "w_d, joint {j}, lane {l}, sample {k}");
                    assert_eq!(bits(&bn.w_c), bits(&sn.w_c), "w_c, joint {j}, lane {l}, sample {k}");
                    assert_eq!(bits(&bn.zc), bits(&sn.zc), "zc, joint {j}, lane {l}, sample {k}");
                    let (x, z) = ([bn.u_nn, bn.u_c, bn.wc_norm], [sn.u_nn, sn.u_c, sn.wc_norm]);
                    assert_eq!(bits(&x), bits(&z), "u_nn, u_c, wc_norm, joint {j}, lane {l}, sample {k}");
                    assert!(sn.w_d.iter().chain(&sn.w_c).all(|w| w.is_finite()), "weights finite");
                }
            }
            for j in 0..2 {
                for side in inside[j] {
                    paths[j][usize::from(!side)] += 1;
                }
            }
        }
        paths
    }

    /// Every combination of switching kind, switching sign, `SNorm` and `WcNorm` (and both `G1`
    /// forms), 3000 samples each: every lane bit for bit equal to its scalar `Rasmc`, on both
    /// the batched lattice path and the per-lane fallback.
    #[test]
    fn every_lane_equals_scalar_rasmc_bit_for_bit() {
        let mut n = 0;
        for boundary in [false, true] {
            for sign in [SwitchingSign::Plus, SwitchingSign::AsPrinted] {
                for s_norm in [SNorm::Joint, SNorm::Vector] {
                    for wc_norm in [WcNorm::Joint, WcNorm::Matrix] {
                        let g1_form = if n % 2 == 0 { G1Form::Standard } else { G1Form::AsPrinted };
                        n += 1;
                        let narrow0 = n % 4 < 2;
                        let case = Case { boundary, sign, s_norm, wc_norm, g1_form, narrow0 };
                        let p = run(case, 3000);
                        // Joint 1 leaves its range in lanes 1 and 3; joint 0 only in lane 3, with width 30.
                        assert!(p[1][0] > 4000 && p[1][1] > 300, "joint 1's paths: {p:?}");
                        assert!(p[0][0] > 4000 && (p[0][1] > 100) == narrow0, "joint 0's paths: {p:?}");
                    }
                }
            }
        }
    }

    /// A NaN measurement in one lane takes the fallback (as in the scalar code) and leaves the
    /// other lanes' bits untouched.
    #[test]
    fn nan_lane_stays_in_its_lane() {
        extern crate std;
        let case = Case {
            boundary: false,
            sign: SwitchingSign::Plus,
            s_norm: SNorm::Joint,
            wc_norm: WcNorm::Matrix,
            g1_form: G1Form::Standard,
            narrow0: true,
        };
        let lanes: [Rasmc<2, TwoLinkArm>; BATCH] = core::array::from_fn(|l| lane(case, l));
        let batch = RasmcBatch::new(&lanes).unwrap();
        let mut bst = batch.initial_state();
        let mut sst: [RasmcState<2>; BATCH] = core::array::from_fn(|l| lanes[l].initial_state());
        for k in 0..200 {
            let mut y = sample_batch(k);
            if k == 50 {
                y.q[0][2] = Real::NAN;
            }
            let uc = batch.update(&mut bst, &y);
            for l in 0..BATCH {
                let u = lanes[l].update(&mut sst[l], &y.lane(l));
                for j in 0..2 {
                    if l == 2 && k >= 50 {
                        assert!(uc[j][l].is_nan() && u[j].is_nan());
                    } else {
                        assert_eq!(uc[j][l].to_bits(), u[j].to_bits(), "lane {l}, sample {k}");
                        assert_eq!(bits(&bst.lane(l).nn[j].w_c), bits(&sst[l].nn[j].w_c));
                    }
                }
            }
        }
    }

    /// `new` refuses lanes of different structure and layers without a lattice, and accepts
    /// lanes that differ only in their numbers.
    #[test]
    fn new_refuses_different_structure_and_non_lattice_layers() {
        let case = Case {
            boundary: true,
            sign: SwitchingSign::Plus,
            s_norm: SNorm::Joint,
            wc_norm: WcNorm::Joint,
            g1_form: G1Form::Standard,
            narrow0: true,
        };
        let lanes: [Rasmc<2, TwoLinkArm>; BATCH] = core::array::from_fn(|l| lane(case, l));
        assert!(RasmcBatch::new(&lanes).is_some());
        let with = |f: &dyn Fn(&mut Rasmc<2, TwoLinkArm>)| {
            let mut v = lanes;
            f(&mut v[2]);
            RasmcBatch::new(&v)
        };
        // Other centres (still a lattice), other widths, other convention.
        let shifted: [Real; 9] = core::array::from_fn(|i| -50.0 + 20.0 * i as Real);
        assert!(
            with(&|r| r.nn[1].compensator = RbfLayer::new(&shifted, &[20.0], WidthConvention::BSquared).unwrap())
                .is_none()
        );
        let c: [Real; 9] = core::array::from_fn(|i| -60.0 + 20.0 * i as Real);
        assert!(
            with(&|r| r.nn[1].estimator = RbfLayer::new(&c, &[21.0], WidthConvention::BSquared).unwrap()).is_none()
        );
        assert!(
            with(&|r| r.nn[1].estimator = RbfLayer::new(&c, &[20.0], WidthConvention::TwoBSquared).unwrap()).is_none()
        );
        assert!(with(&|r| r.s_norm = SNorm::Vector).is_none());
        assert!(with(&|r| r.wc_norm = WcNorm::Matrix).is_none());
        assert!(with(&|r| r.law.switching = Switching::Sign).is_none());
        assert!(with(&|r| r.law.sign = SwitchingSign::AsPrinted).is_none());
        assert!(with(&|r| r.dt = 2e-3).is_none());
        assert!(with(&|r| r.law.nominal.model.g1_form = G1Form::AsPrinted).is_none());
        // Per-lane numbers are fine.
        assert!(with(&|r| r.law.kg[0] = 99.0).is_some());
        // A layer without a lattice (irrational spacing), in every lane alike.
        let off = RbfLayer::new(
            &[-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0 + crate::math::consts::PI],
            &[100.0],
            WidthConvention::TwoBSquared,
        )
        .unwrap();
        assert!(!off.is_lattice());
        let mut v = lanes;
        for r in &mut v {
            r.nn[0].estimator = off;
        }
        assert!(RasmcBatch::new(&v).is_none());
    }
}
