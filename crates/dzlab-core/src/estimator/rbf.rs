//! # Gaussian RBF layer on a scalar input
//!
//! `ζ_i(x) = exp(−(x − c_i)² / den_i)`, with `den_i = 2 b_i²` ([`WidthConvention::TwoBSquared`],
//! Jinkun Liu's books and SPEC's reading of seed 002 eq. 5) or `den_i = b_i²`
//! ([`WidthConvention::BSquared`]). Seed 000 eq. (52) gives `b_i = 100` without saying which.
//! The input derivative is `ζ_i'(x) = −2 (x − c_i) / den_i · ζ_i(x)` (used by eq. 25).
//!
//! Storage is inline (at most [`MAX_NODES`] nodes), so a layer is `Copy`, lives on the stack or in
//! a `static`, and evaluation never allocates.
//!
//! **Evaluation.** Nodes are evaluated in blocks of [`LANES`] (the compiler runs each block in
//! vector registers); the nodes of the last block beyond `len` are padding with `ζ = ζ' = 0`
//! exactly. Two paths, both branch-free inside:
//!
//! - **Lattice factorisation.** When all nodes share one width and the centres lie on a lattice
//!   `c_i = c₀ + p_i δ` (integers `0 ≤ p_i ≤ 15`, ascending; seed 000's −50 −20 −10 0 10 20 40 is
//!   one, with `δ = 10`), `ζ_i(x) = A · K_i · Bᵖⁱ` with `A = exp(−a u²)`, `B = exp(2 a δ u)`,
//!   `u = x − c₀`, `a = 1/den` and the constants `K_i = exp(−a δ² p_i²)`: two exponentials per
//!   evaluation (one 2-lane [`crate::math::exp_low_latency`]) instead of one per node, and the
//!   powers `B⁰ … B¹⁵` by a balanced product tree (depth 4). Used where all factors stay far
//!   from overflow (`a (|u| + δ p_max)² < 600`).
//! - **Direct**, otherwise: `exp_low_latency(−(x − c_i)² a_i)` per node.
//!
//! [`RbfLayer::eval_reference`] is the reference: one libm `exp` per node. Both paths agree with it
//! to 10⁻¹² relative (tested; the direct path to ~10⁻¹⁵, the factorisation's rounding of
//! exponents up to 600 in magnitude costs up to ~10⁻¹³).
use crate::Real;

use crate::ParamError;
use crate::math::{exp, exp_low_latency, exp_low_latency_in_range};

/// Largest number of nodes of an [`RbfLayer`].
pub const MAX_NODES: usize = 32;

/// Blocks covering [`MAX_NODES`].
pub const MAX_BLOCKS: usize = MAX_NODES / LANES;

/// `B` blocks of [`LANES`] node values: node `LANES · b + l` is `[b][l]`.
pub type Blocks<const B: usize> = [[Real; LANES]; B];

/// Nodes per evaluation block (a multiple of every vector width in use: 2 for SSE2/NEON, 4 for AVX).
pub const LANES: usize = 4;

/// Which denominator the Gaussian uses for width `b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WidthConvention {
    /// `exp(−‖x − c‖² / (2 b²))`.
    #[default]
    TwoBSquared,
    /// `exp(−‖x − c‖² / b²)`.
    BSquared,
}

/// A layer of Gaussian nodes on a scalar input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfLayer {
    len: usize,
    /// Centres; 0 in the padding.
    centres: [Real; MAX_NODES],
    /// `1 / den_i`; 0 in the padding.
    inv_den: [Real; MAX_NODES],
    /// 1 for a node, 0 for padding.
    mask: [Real; MAX_NODES],
    lattice: Option<Lattice>,
}

/// Largest lattice index `p_i` of the factorised evaluation.
pub(crate) const LATTICE_MAX_P: usize = 15;

/// `B⁰ … B¹⁵`, each as `B^(2^m) · B^(k − 2^m)` (`2^m` the highest power of two in `k`): fourteen
/// multiplications, at most four in sequence.
#[inline(always)]
fn powers(b: Real) -> [Real; LATTICE_MAX_P + 1] {
    let b2 = b * b;
    let b3 = b2 * b;
    let b4 = b2 * b2;
    let (b5, b6, b7, b8) = (b4 * b, b4 * b2, b4 * b3, b4 * b4);
    let (b9, b10, b11, b12) = (b8 * b, b8 * b2, b8 * b3, b8 * b4);
    let (b13, b14, b15) = (b8 * b5, b8 * b6, b8 * b7);
    [1.0, b, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15]
}

/// Centres `c₀ + p_i δ` with one common `a = 1/den` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lattice {
    pub(crate) c0: Real,
    pub(crate) delta: Real,
    pub(crate) a: Real,
    /// Lattice index per node (0 in the padding).
    pub(crate) p: [u8; MAX_NODES],
    /// `K_i = exp(−a δ² p_i²)` (0 in the padding, which makes `ζ = 0` there).
    pub(crate) k: [Real; MAX_NODES],
    /// `δ p_max`.
    pub(crate) reach: Real,
}

impl Lattice {
    /// Detects the lattice structure of ascending centres with a common width.
    fn detect(centres: &[Real], inv_den: &[Real]) -> Option<Self> {
        let a = inv_den[0];
        if centres.len() < 3 || inv_den.iter().any(|&x| x != a) || centres.windows(2).any(|w| w[1] <= w[0]) {
            return None;
        }
        let c0 = centres[0];
        let span = centres[centres.len() - 1] - c0;
        let min_gap = centres.windows(2).map(|w| w[1] - w[0]).fold(Real::INFINITY, Real::min);
        let tol = 1e-12 * centres.iter().fold(1.0 as Real, |m, c| m.max(c.abs()));
        (1..=8u32).find_map(|m| {
            let delta = min_gap / m as Real;
            let p_max = crate::math::round(span / delta);
            if p_max > LATTICE_MAX_P as Real {
                return None;
            }
            let mut l = Self { c0, delta, a, p: [0; MAX_NODES], k: [0.0; MAX_NODES], reach: delta * p_max };
            for (i, &c) in centres.iter().enumerate() {
                let p = crate::math::round((c - c0) / delta);
                if (c0 + p * delta - c).abs() > tol {
                    return None;
                }
                l.p[i] = p as u8;
                l.k[i] = exp(-a * delta * delta * p * p);
            }
            Some(l)
        })
    }

    /// The exponents `(−a u², 2 a δ u)` of `A` and `B` at `x`, or `None` where a factor could leave
    /// the floating-point range (then both lie in (−600, 600)).
    #[inline(always)]
    fn exponents(&self, x: Real) -> Option<[Real; 2]> {
        let u = x - self.c0;
        let r = u.abs() + self.reach;
        // Written so that a NaN input also falls back to the direct formula.
        if (self.a * r * r).partial_cmp(&600.0) != Some(core::cmp::Ordering::Less) {
            return None;
        }
        Some([-self.a * u * u, 2.0 * self.a * self.delta * u])
    }

    /// `ζ` of the first `B` blocks from the factors `[A, B]`.
    #[inline(always)]
    fn eval_factored<const B: usize>(&self, [big_a, b]: [Real; 2]) -> Blocks<B> {
        let pw = powers(b);
        let mut phi = [[0.0; LANES]; B];
        for (blk, out) in phi.iter_mut().enumerate() {
            for (l, o) in out.iter_mut().enumerate() {
                let i = LANES * blk + l;
                // `p_i ≤ 15` by construction; the mask only spares the bounds check.
                *o = big_a * self.k[i] * pw[(self.p[i] & 15) as usize];
            }
        }
        phi
    }
}

impl RbfLayer {
    /// Layer with the given centres (input unit) and one width `b > 0` per node (or a single width
    /// repeated when `widths.len() == 1`).
    pub fn new(centres: &[Real], widths: &[Real], convention: WidthConvention) -> Result<Self, ParamError> {
        if centres.is_empty() || centres.len() > MAX_NODES {
            return Err(ParamError::new("centres", centres.len() as Real, "1..=32 nodes"));
        }
        if widths.len() != 1 && widths.len() != centres.len() {
            return Err(ParamError::new("width", widths.len() as Real, "one width, or one per centre"));
        }
        let mut layer = Self {
            len: centres.len(),
            centres: [0.0; MAX_NODES],
            inv_den: [0.0; MAX_NODES],
            mask: [0.0; MAX_NODES],
            lattice: None,
        };
        for (i, &c) in centres.iter().enumerate() {
            crate::error::finite("centres", c)?;
            let b = if widths.len() == 1 { widths[0] } else { widths[i] };
            crate::error::positive("width", b, "> 0")?;
            let den = match convention {
                WidthConvention::TwoBSquared => 2.0 * b * b,
                WidthConvention::BSquared => b * b,
            };
            layer.centres[i] = c;
            layer.inv_den[i] = 1.0 / den;
            layer.mask[i] = 1.0;
        }
        layer.lattice = Lattice::detect(&layer.centres[..layer.len], &layer.inv_den[..layer.len]);
        Ok(layer)
    }

    /// Number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a layer has at least one node.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Node centres.
    pub fn centres(&self) -> &[Real] {
        &self.centres[..self.len]
    }

    /// Whether the lattice factorisation is in use (see the module docs).
    pub fn is_lattice(&self) -> bool {
        self.lattice.is_some()
    }

    /// The lattice of the factorised path, if any (read by the batched controller
    /// [`crate::control::rasmc_batch`], which repeats this layer's arithmetic lane by lane).
    #[inline(always)]
    pub(crate) fn lattice(&self) -> Option<&Lattice> {
        self.lattice.as_ref()
    }

    /// All [`MAX_NODES`] centres, 0 in the padding.
    #[inline(always)]
    pub(crate) fn centres_padded(&self) -> &[Real; MAX_NODES] {
        &self.centres
    }

    /// All [`MAX_NODES`] values `1 / den_i`, 0 in the padding.
    #[inline(always)]
    pub(crate) fn inv_den_padded(&self) -> &[Real; MAX_NODES] {
        &self.inv_den
    }

    /// Number of [`LANES`]-node blocks covering the nodes.
    #[inline]
    pub fn blocks(&self) -> usize {
        self.len.div_ceil(LANES)
    }

    /// `ζ(x)` of the first `B` blocks (`blocks() ≤ B ≤ MAX_NODES / LANES`), the padding 0: the
    /// lattice path where valid, else the direct one. `B` is a constant so that the compiler
    /// unrolls the blocks and keeps them in registers.
    #[inline(always)]
    pub fn eval_blocks<const B: usize>(&self, x: Real) -> Blocks<B> {
        let factors = self.lattice_exponents(x).map(exp_low_latency_in_range);
        self.eval_blocks_with_factors::<B>(x, factors)
    }

    /// First half of [`Self::eval_blocks`] on the lattice path: the exponents of its two factors
    /// at `x`, or `None` where the direct path applies. Split out so that a caller evaluating
    /// several layers (the joints of an arm) computes all their exponentials in one vector pass
    /// ([`crate::math::exp_low_latency_in_range`]; the exponents lie in (−600, 600)).
    #[inline(always)]
    pub fn lattice_exponents(&self, x: Real) -> Option<[Real; 2]> {
        self.lattice.as_ref().and_then(|l| l.exponents(x))
    }

    /// Second half: `ζ(x)` from `factors` = the exponentials of [`Self::lattice_exponents`]`(x)`
    /// (or `None`: the direct path).
    #[inline(always)]
    pub fn eval_blocks_with_factors<const B: usize>(&self, x: Real, factors: Option<[Real; 2]>) -> Blocks<B> {
        debug_assert!(self.blocks() <= B && LANES * B <= MAX_NODES);
        match (&self.lattice, factors) {
            (Some(l), Some(f)) => l.eval_factored::<B>(f),
            _ => self.eval_blocks_direct::<B>(x),
        }
    }

    /// `ζ(x)` by the direct formula with the vectorised exponential, padding 0.
    #[inline(always)]
    pub fn eval_blocks_direct<const B: usize>(&self, x: Real) -> Blocks<B> {
        let mut phi = [[0.0; LANES]; B];
        for (blk, out) in phi.iter_mut().enumerate() {
            for (l, o) in out.iter_mut().enumerate() {
                let i = LANES * blk + l;
                let d = x - self.centres[i];
                *o = exp_low_latency(-d * d * self.inv_den[i]) * self.mask[i];
            }
        }
        phi
    }

    /// `ζ(x)` and `ζ'(x)`, `ζ'_i = −2 (x − c_i) / den_i · ζ_i`, in blocks (see [`Self::eval_blocks`]).
    #[inline(always)]
    pub fn eval_blocks_with_derivative<const B: usize>(&self, x: Real) -> (Blocks<B>, Blocks<B>) {
        let factors = self.lattice_exponents(x).map(exp_low_latency_in_range);
        self.eval_blocks_with_derivative_factors::<B>(x, factors)
    }

    /// [`Self::eval_blocks_with_derivative`] with the lattice factors given (see
    /// [`Self::eval_blocks_with_factors`]).
    #[inline(always)]
    pub fn eval_blocks_with_derivative_factors<const B: usize>(
        &self,
        x: Real,
        factors: Option<[Real; 2]>,
    ) -> (Blocks<B>, Blocks<B>) {
        let phi = self.eval_blocks_with_factors::<B>(x, factors);
        let mut dphi = [[0.0; LANES]; B];
        for (blk, out) in dphi.iter_mut().enumerate() {
            for (l, o) in out.iter_mut().enumerate() {
                let i = LANES * blk + l;
                *o = -2.0 * (x - self.centres[i]) * self.inv_den[i] * phi[blk][l];
            }
        }
        (phi, dphi)
    }

    /// Hidden-layer outputs `ζ(x)` into `phi[..len]`.
    #[inline]
    pub fn eval(&self, x: Real, phi: &mut [Real]) {
        let p = self.eval_blocks::<MAX_BLOCKS>(x);
        phi[..self.len].copy_from_slice(&p.as_flattened()[..self.len]);
    }

    /// `ζ(x)` by the direct formula with libm's `exp`, one call per node (the reference).
    pub fn eval_reference(&self, x: Real, phi: &mut [Real]) {
        for i in 0..self.len {
            let d = x - self.centres[i];
            phi[i] = exp(-d * d * self.inv_den[i]);
        }
    }

    /// `ζ(x)` and `ζ'(x) = dζ/dx = −2 (x − c_i) / den_i · ζ_i` into `phi` and `dphi`.
    #[inline]
    pub fn eval_with_derivative(&self, x: Real, phi: &mut [Real], dphi: &mut [Real]) {
        let (p, d) = self.eval_blocks_with_derivative::<MAX_BLOCKS>(x);
        phi[..self.len].copy_from_slice(&p.as_flattened()[..self.len]);
        dphi[..self.len].copy_from_slice(&d.as_flattened()[..self.len]);
    }

    /// Network output `Wᵀ ζ(x)` for weights `w[..len]`.
    #[inline]
    pub fn output(&self, w: &[Real], x: Real) -> Real {
        let mut phi = [0.0; MAX_NODES];
        self.eval(x, &mut phi);
        (0..self.len).map(|i| w[i] * phi[i]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const C: [Real; 7] = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];

    #[test]
    fn width_conventions() {
        let a = RbfLayer::new(&[0.0], &[2.0], WidthConvention::TwoBSquared).unwrap();
        let b = RbfLayer::new(&[0.0], &[2.0], WidthConvention::BSquared).unwrap();
        let mut p = [0.0];
        a.eval(2.0, &mut p);
        assert!((p[0] - (-0.5f64).exp()).abs() < 1e-15);
        b.eval(2.0, &mut p);
        assert!((p[0] - (-1.0f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_widths() {
        assert_eq!(RbfLayer::new(&C, &[0.0], WidthConvention::TwoBSquared).unwrap_err().field, "width");
        assert_eq!(RbfLayer::new(&C, &[1.0, 2.0], WidthConvention::TwoBSquared).unwrap_err().field, "width");
        assert_eq!(RbfLayer::new(&[], &[1.0], WidthConvention::TwoBSquared).unwrap_err().field, "centres");
    }

    #[test]
    fn padding_is_exactly_zero() {
        for c in [&C[..], &[-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0 + crate::math::consts::PI][..]] {
            let l = RbfLayer::new(c, &[100.0], WidthConvention::TwoBSquared).unwrap();
            assert_eq!(l.blocks(), 2);
            let (v, dv) = l.eval_blocks_with_derivative::<MAX_BLOCKS>(40.0);
            assert!(v.as_flattened()[7..].iter().chain(&dv.as_flattened()[7..]).all(|&z| z == 0.0));
            assert!(v[1][2] > 0.99);
        }
    }

    #[test]
    fn lattice_detection() {
        assert!(RbfLayer::new(&C, &[100.0], WidthConvention::TwoBSquared).unwrap().is_lattice());
        let not = |c: &[Real], w: &[Real]| !RbfLayer::new(c, w, WidthConvention::TwoBSquared).unwrap().is_lattice();
        // Irrational spacing, unsorted centres, per-node widths, or p_max > 15: direct evaluation.
        assert!(not(&[0.0, 1.0, 1.0 + crate::math::consts::PI], &[1.0]));
        assert!(not(&[0.0, 2.0, 1.0], &[1.0]));
        assert!(not(&[0.0, 1.0, 2.0], &[1.0, 2.0, 1.0]));
        assert!(not(&[0.0, 1.0, 16.0], &[1.0]));
    }

    proptest! {
        /// Both evaluation paths match libm's `exp` node by node to 1e-12 relative (the direct one to
        /// 1e-15).
        #[test]
        fn eval_matches_reference(x in -5000.0f64..5000.0, b in 1.0f64..300.0, conv in any::<bool>(),
                                  n in 1usize..=32, lattice in any::<bool>()) {
            let conv = if conv { WidthConvention::TwoBSquared } else { WidthConvention::BSquared };
            let c: [Real; 32] = core::array::from_fn(|i| -160.0 + 10.0 * i as Real + 0.37 * (i * i) as Real);
            let l = if lattice { RbfLayer::new(&C, &[b], conv) } else { RbfLayer::new(&c[..n], &[b], conv) }.unwrap();
            prop_assert_eq!(l.is_lattice(), lattice);
            let (mut f, mut d) = ([0.0; 32], [0.0; 32]);
            l.eval(x, &mut f);
            l.eval_reference(x, &mut d);
            let tol = if lattice { 1e-12 } else { 1e-15 };
            for i in 0..l.len() {
                prop_assert!((f[i] - d[i]).abs() <= tol * d[i] + 1e-300, "node {i}: {} vs {}", f[i], d[i]);
            }
        }

        /// ζ'(x) against central finite differences.
        #[test]
        fn derivative_matches_finite_differences(x in -80.0f64..80.0, b in 5.0f64..150.0, conv in any::<bool>()) {
            let conv = if conv { WidthConvention::TwoBSquared } else { WidthConvention::BSquared };
            let l = RbfLayer::new(&C, &[b], conv).unwrap();
            let (mut p, mut d, mut pp, mut pm) = ([0.0; 7], [0.0; 7], [0.0; 7], [0.0; 7]);
            l.eval_with_derivative(x, &mut p, &mut d);
            let h = 1e-5;
            l.eval(x + h, &mut pp);
            l.eval(x - h, &mut pm);
            for i in 0..7 {
                let fd = (pp[i] - pm[i]) / (2.0 * h);
                prop_assert!((fd - d[i]).abs() < 1e-8, "node {i}: fd {fd} analytic {}", d[i]);
            }
            let w = [1.0, -2.0, 0.5, 3.0, 0.0, 1.0, -1.0];
            let direct: Real = (0..7).map(|i| w[i] * p[i]).sum();
            prop_assert!((l.output(&w, x) - direct).abs() < 1e-12);
        }
    }
}
