//! # Gaussian RBF layer on a d-dimensional input (seed 002, eqs. 4–5, 28)
//!
//! `S_i(z) = exp(−‖z − c_i‖² / den)`, `den = 2 b²` ([`WidthConvention::TwoBSquared`], SPEC's repair
//! of the garbled eq. 5) or `den = b²`; the network output is `F = Wᵀ S(z)` with `W ∈ ℝ^{N × n_o}`.
//!
//! ## Centre layouts ([`CentreLayout`])
//! Seed 002 Section 5 puts "all the centres evenly in \[−1, 1\]" for `N_τ = 4096` nodes on a
//! 12-dimensional input and `N_d = 1024` on 10 inputs. `4096 = 2¹²` and `1024 = 2¹⁰`, so the reading
//! that matches both counts is **the corners of the cube \[−1, 1\]^d** (default); the other reading,
//! **centres spread along the diagonal** `c_i = (−1 + 2i/(N−1)) · 1`, is an option. Node `i` of the
//! corner layout has `c_{i,k} = +1` when bit `k` of `i` is set, `−1` otherwise.
//!
//! ## Kernels
//! Centres are stored in blocks of [`CHUNK`] = 16 nodes, dimension-major inside a block
//! (`centres[(b · d + k) · 16 + j]` = `c_{16b + j, k}`, the last block zero-padded), so a chunk's
//! 16 squared distances stay in registers while its `16 · d` centre values stream past once;
//! weights are output-major (`w[r · N + i]`), so every inner loop runs over nodes with unit stride
//! and the compiler vectorises it. The exponential is [`exp_vec`], a branch-free Cody–Waite +
//! degree-13 polynomial exp (≤ 2 ulp on the range used) that vectorises, unlike libm's `exp`.
//! With the `std` feature on x86-64 the same loop bodies are compiled three times — portable,
//! `avx2,fma` and `avx512f` — and [`Kernel::detect`] picks the widest the CPU supports at
//! construction. No FMA contraction happens (Rust never fuses `a * b + c`, and the explicit
//! AVX-512 loops use separate multiply and add), so all kernels give bit-identical results.
//!
//! **Fused passes** (used by the actor–critic step; each bit-identical to the separate calls,
//! tested): [`GaussianLayer::eval_forward_update`] forms a chunk's `S`, adds it into the forward's
//! lane sums and applies an update from a stored basis to the same chunk of another (or the same)
//! weight set, in one pass over the nodes; [`GaussianLayer::forward_update_factors`] does the
//! forward on one weight set and the update of another in one pass over the product-form chunks.
//! The arithmetic of every value — subtract/square/add over `k` in order, the same `exp_vec`, the
//! forward's 16 lane sums folded in a fixed order — is that of `eval`, `forward` and `update`;
//! only the number of passes over memory changes. (Not used: the expansion `‖z‖² − 2zᵀc + ‖c‖²`,
//! a cheaper table-driven exp, or FMA — each would change the last bits of `S`.)
//!
//! The corner layout with one common width factorises: `exp(−Σ_k (z_k − c_k)²/den) =
//! Π_k exp(−(z_k − c_k)²/den)`, so `S` is built from `2d` exponentials (one vectorised loop) by
//! `d` doubling passes (`≈ 2N` multiplications instead of `N·d` distance terms and `N`
//! exponentials). It agrees with the direct evaluation to a few ulp (tested to 1e-12 relative).
//! Evaluation and update never allocate; the layer itself needs `alloc` for its centre table.
use crate::Real;

use super::WidthConvention;
use crate::ParamError;
use alloc::vec;
use alloc::vec::Vec;

/// How centres are placed in \[−1, 1\]^d.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CentreLayout {
    /// The `2^d` corners of \[−1, 1\]^d (node count must be `2^d`). Default: the only reading of
    /// "evenly in \[−1, 1\]" that matches both of the paper's node counts.
    #[default]
    Corners,
    /// `N` centres evenly spaced on the diagonal from `(−1, …, −1)` to `(1, …, 1)`.
    Diagonal,
}

/// Which compiled variant of the loops runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Plain Rust, vectorised for the build's baseline target (SSE2 on x86-64).
    Portable,
    /// Compiled with `avx2,fma` enabled (x86-64 only, chosen when the CPU has them).
    Avx2,
    /// Compiled with `avx512f` enabled (x86-64 only, chosen when the CPU has it).
    Avx512,
}

impl Kernel {
    /// The widest kernel this CPU runs (always [`Kernel::Portable`] without `std` or off x86-64).
    pub fn detect() -> Self {
        #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
        {
            if std::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// Whether this CPU can run `self`.
    pub fn available(self) -> bool {
        match self {
            Self::Portable => true,
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Self::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Self::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(all(feature = "std", target_arch = "x86_64", not(dzlab_f32))))]
            _ => false,
        }
    }
}

/// A layer of `N` Gaussian nodes on a `d`-dimensional input.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianLayer {
    dim: usize,
    nodes: usize,
    /// Centres in blocks of [`CHUNK`] nodes, dimension-major inside a block:
    /// `centres[(b · dim + k) · CHUNK + j]` = `c_{b·CHUNK + j, k}`; the last block is padded with zeros.
    centres: Vec<Real>,
    /// `1 / den` (common width).
    inv_den: Real,
    layout: CentreLayout,
    /// Use the corner factorisation (corner layout only).
    factorised: bool,
    kernel: Kernel,
}

impl GaussianLayer {
    /// Layer of `nodes` nodes on a `dim`-dimensional input, centres by `layout`, one width `b > 0`.
    /// The corner layout is evaluated by its factorisation; see [`GaussianLayer::with_factorisation`].
    ///
    /// Errors: `dim` = 0 or > 30 (`"dim"`), `nodes` = 0 or ≠ `2^dim` for corners (`"nodes"`),
    /// `width` not > 0 (`"width"`).
    pub fn new(
        dim: usize,
        nodes: usize,
        layout: CentreLayout,
        width: Real,
        convention: WidthConvention,
    ) -> Result<Self, ParamError> {
        if dim == 0 || dim > 30 {
            return Err(ParamError::new("dim", dim as Real, "1..=30 inputs"));
        }
        if nodes == 0 {
            return Err(ParamError::new("nodes", 0.0, ">= 1"));
        }
        if layout == CentreLayout::Corners && nodes != 1usize << dim {
            return Err(ParamError::new("nodes", nodes as Real, "2^dim for the corner layout"));
        }
        crate::error::positive("width", width, "> 0")?;
        let den = match convention {
            WidthConvention::TwoBSquared => 2.0 * width * width,
            WidthConvention::BSquared => width * width,
        };
        let mut centres = vec![0.0; dim * nodes.div_ceil(CHUNK) * CHUNK];
        for i in 0..nodes {
            for k in 0..dim {
                centres[centre_index(dim, i, k)] = match layout {
                    CentreLayout::Corners => {
                        if (i >> k) & 1 == 1 {
                            1.0
                        } else {
                            -1.0
                        }
                    }
                    CentreLayout::Diagonal if nodes == 1 => 0.0,
                    CentreLayout::Diagonal => -1.0 + 2.0 * i as Real / (nodes - 1) as Real,
                };
            }
        }
        let factorised = layout == CentreLayout::Corners;
        Ok(Self { dim, nodes, centres, inv_den: 1.0 / den, layout, factorised, kernel: Kernel::detect() })
    }

    /// Turns the corner factorisation on or off (off = direct evaluation, as for any layout).
    /// Ignored (stays off) for layouts other than corners.
    pub fn with_factorisation(mut self, on: bool) -> Self {
        self.factorised = on && self.layout == CentreLayout::Corners;
        self
    }

    /// Forces a kernel. Errors (`"kernel"`) if the CPU cannot run it.
    pub fn with_kernel(mut self, kernel: Kernel) -> Result<Self, ParamError> {
        if !kernel.available() {
            return Err(ParamError::new("kernel", 0.0, "a kernel this CPU supports"));
        }
        self.kernel = kernel;
        Ok(self)
    }

    /// Input dimension `d`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of nodes `N`.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The centre layout.
    pub fn layout(&self) -> CentreLayout {
        self.layout
    }

    /// The kernel in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Whether the corner factorisation is used.
    pub fn factorised(&self) -> bool {
        self.factorised
    }

    /// Centre `k` of node `i`.
    pub fn centre(&self, i: usize, k: usize) -> Real {
        self.centres[centre_index(self.dim, i, k)]
    }

    /// `S(z)` into `s` (`z.len() == dim`, `s.len() == nodes`). Never allocates.
    #[inline]
    pub fn eval(&self, z: &[Real], s: &mut [Real]) {
        debug_assert_eq!(z.len(), self.dim);
        debug_assert_eq!(s.len(), self.nodes);
        if self.factorised {
            match self.kernel {
                #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
                Kernel::Avx512 => x86::corner_avx512(z, self.inv_den, s),
                #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
                Kernel::Avx2 => x86::corner_avx2(z, self.inv_den, s),
                _ => corner_basis(z, self.inv_den, s),
            }
            return;
        }
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 => x86::basis_avx512(z, &self.centres, self.inv_den, s),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::basis_avx2(z, &self.centres, self.inv_den, s),
            _ => direct_basis::<GROUP_PORTABLE>(z, &self.centres, self.inv_den, s),
        }
    }

    /// `out_r = Σ_i w[r·N + i] s_i` for every output `r` (`w` output-major, `out.len()` outputs).
    #[inline]
    pub fn forward(&self, w: &[Real], s: &[Real], out: &mut [Real]) {
        debug_assert_eq!(w.len(), self.nodes * out.len());
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 => x86::forward_avx512(w, s, out),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::forward_avx2(w, s, out),
            _ => forward_body(w, s, out),
        }
    }

    /// Gradient step `w[r·N + i] −= gain · s_i · err_r` (seed 002 eqs. 30, 33 with `Γ = γ I`).
    #[inline]
    pub fn update(&self, w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
        debug_assert_eq!(w.len(), self.nodes * err.len());
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 => x86::update_avx512(w, s, gain, err),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::update_avx2(w, s, gain, err),
            _ => update_body(w, s, gain, err),
        }
    }
}

impl GaussianLayer {
    /// Direct evaluation fused with the forward and, optionally, an update, in one pass over the
    /// nodes (general layouts; also the corner layout when not factorised): `S(z)` into `s`
    /// (`nodes` values), `out_r = Σ_i w[fwd + r·N + i] s_i`, then `upd`'s step on
    /// `w[upd.offset..]`. Bit-identical to [`GaussianLayer::eval`], [`GaussianLayer::forward`] on
    /// `w[fwd..]`, then [`GaussianLayer::update`] — also when `upd.offset == fwd` — but the node
    /// values are formed once and the weight streams overlap the arithmetic. Never allocates.
    #[inline]
    pub fn eval_forward_update<const NO: usize>(
        &self,
        z: &[Real],
        s: &mut [Real],
        w: &mut [Real],
        fwd: usize,
        out: &mut [Real; NO],
        upd: Option<FusedUpdate<'_, NO>>,
    ) {
        debug_assert_eq!(z.len(), self.dim);
        debug_assert_eq!(s.len(), self.nodes);
        assert!(w.len() >= fwd + NO * self.nodes, "forward weights out of range");
        if let Some(u) = &upd {
            assert!(w.len() >= u.offset + NO * self.nodes && u.s_old.len() == self.nodes, "update out of range");
        }
        #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
        if self.kernel == Kernel::Avx512 {
            return x86::fused_avx512(z, &self.centres, self.inv_den, s, w, fwd, out, upd);
        }
        // The other kernels run the three passes one after the other (the definition).
        let n = self.nodes;
        self.eval(z, s);
        self.forward(&w[fwd..fwd + NO * n], s, out);
        if let Some(u) = upd {
            self.update(&mut w[u.offset..u.offset + NO * n], u.s_old, u.gain, u.err);
        }
    }
}

/// Node-index bits carried by the low table of [`CornerFactors`] (16 nodes per chunk).
pub const LO_BITS: usize = 4;

/// The corner-layout basis in product form: node `i = c · L + j` (`L = 2^{min(d, 4)}`) has
/// `S_i = lo[j] · hi[c]`, `lo` the products over the first `min(d, 4)` dimensions and `hi` over the
/// rest. `S` is never stored: forward and update form each `S_i` with one multiplication, so a
/// step touches the weights and two small tables (16 + `2^{d−4}` values) instead of an
/// `N`-vector written and read back.
#[derive(Debug, Clone, PartialEq)]
pub struct CornerFactors {
    lo: [Real; 16],
    hi: Vec<Real>,
}

impl CornerFactors {
    /// `S_i` of node `i`.
    pub fn value(&self, i: usize, lo_len: usize) -> Real {
        self.lo[i % lo_len] * self.hi[i / lo_len]
    }
}

/// The per-dimension factors of the corner product: `a[2k] = exp(−(z_k + 1)²/den)` (centre
/// coordinate −1) and `a[2k + 1] = exp(−(z_k − 1)²/den)` (+1), all `2d` exponentials in one
/// vectorised loop (`d ≤ 30`).
#[inline(always)]
fn corner_exps(z: &[Real], inv_den: Real, a: &mut [Real; 60]) {
    let mut x = [0.0 as Real; 60];
    for (k, &zk) in z.iter().enumerate() {
        let (dm, dp) = (zk + 1.0, zk - 1.0);
        x[2 * k] = -(dm * dm) * inv_den;
        x[2 * k + 1] = -(dp * dp) * inv_den;
    }
    let m = 2 * z.len();
    for (ai, &xi) in a[..m].iter_mut().zip(&x[..m]) {
        *ai = exp_vec(xi);
    }
}

/// Doubling passes of the corner product into `out[..2^{a.len()/2}]` from the factor pairs `a`
/// of [`corner_exps`]: pass `k` maps `out[l]` to `out[l] · a⁻_k` and `out[l + 2^k]` to `out[l] · a⁺_k`.
#[inline(always)]
fn doubling(a: &[Real], out: &mut [Real]) {
    out[0] = 1.0;
    let mut len = 1;
    for pair in a.chunks_exact(2) {
        let (am, ap) = (pair[0], pair[1]);
        let (lo, hi) = out[..2 * len].split_at_mut(len);
        for (l, h) in lo.iter_mut().zip(hi.iter_mut()) {
            *h = *l * ap;
            *l *= am;
        }
        len *= 2;
    }
}

/// The product-form tables of `z`: `lo` over the first `lb` dimensions, `hi` over the rest.
#[inline(always)]
fn factors_body(z: &[Real], inv_den: Real, lb: usize, lo: &mut [Real], hi: &mut [Real]) {
    let mut a = [0.0 as Real; 60];
    corner_exps(z, inv_den, &mut a);
    doubling(&a[..2 * lb], lo);
    doubling(&a[2 * lb..2 * z.len()], hi);
}

impl GaussianLayer {
    fn lo_bits(&self) -> usize {
        self.dim.min(LO_BITS)
    }

    /// Length `L` of the low table (nodes per chunk).
    pub fn lo_len(&self) -> usize {
        1 << self.lo_bits()
    }

    /// Zeroed factor tables for this layer (corner layout).
    pub fn new_factors(&self) -> CornerFactors {
        CornerFactors { lo: [0.0; 16], hi: vec![0.0; 1 << (self.dim - self.lo_bits())] }
    }

    /// The product-form basis of `z` (corner layout; the centres' table is not used).
    #[inline]
    pub fn eval_factors(&self, z: &[Real], f: &mut CornerFactors) {
        debug_assert_eq!(self.layout, CentreLayout::Corners);
        let lb = self.lo_bits();
        let lo = &mut f.lo[..1 << lb];
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 => x86::factors_avx512(z, self.inv_den, lb, lo, &mut f.hi),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::factors_avx2(z, self.inv_den, lb, lo, &mut f.hi),
            _ => factors_body(z, self.inv_den, lb, lo, &mut f.hi),
        }
    }

    /// [`GaussianLayer::forward`] with `S` in product form.
    #[inline]
    pub fn forward_factors(&self, w: &[Real], f: &CornerFactors, out: &mut [Real]) {
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 if self.lo_len() == 16 => {
                assert!(w.len() >= 16 * f.hi.len() * out.len(), "weights shorter than nodes x outputs");
                x86::forward_factors_avx512(w, &f.lo, &f.hi, out)
            }
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::forward_factors_avx2(w, &f.lo[..self.lo_len()], &f.hi, out),
            _ => forward_factors_body(w, &f.lo[..self.lo_len()], &f.hi, out),
        }
    }

    /// [`GaussianLayer::update`] with `S` in product form.
    #[inline]
    pub fn update_factors(&self, w: &mut [Real], f: &CornerFactors, gain: Real, err: &[Real]) {
        match self.kernel {
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx512 => x86::update_factors_avx512(w, &f.lo[..self.lo_len()], &f.hi, gain, err),
            #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
            Kernel::Avx2 => x86::update_factors_avx2(w, &f.lo[..self.lo_len()], &f.hi, gain, err),
            _ => update_factors_body(w, &f.lo[..self.lo_len()], &f.hi, gain, err),
        }
    }
}

impl GaussianLayer {
    /// [`GaussianLayer::forward_factors`] on `w[fwd..]` with `f`, and
    /// [`GaussianLayer::update_factors`] on `w[upd..]` with `f_old`, in one pass over the chunks
    /// (chunk `c` read for the forward before the update writes chunk `c`, so `upd == fwd`
    /// gives the sequential result). Bit-identical to the two calls one after the other.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn forward_update_factors<const NO: usize>(
        &self,
        w: &mut [Real],
        fwd: usize,
        f: &CornerFactors,
        out: &mut [Real; NO],
        upd: usize,
        f_old: &CornerFactors,
        gain: Real,
        err: &[Real; NO],
    ) {
        let n = self.nodes;
        assert!(w.len() >= fwd.max(upd) + NO * n, "weights out of range");
        #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
        if self.kernel == Kernel::Avx512 && self.lo_len() == 16 {
            return x86::forward_update_factors_avx512(w, fwd, &f.lo, &f.hi, out, upd, &f_old.lo, &f_old.hi, gain, err);
        }
        self.forward_factors(&w[fwd..fwd + NO * n], f, out);
        self.update_factors(&mut w[upd..upd + NO * n], f_old, gain, err);
    }
}

/// Forward with `S_{cL+j} = lo[j] · hi[c]`, using `Σ_c Σ_j w_{cj} lo_j hi_c = Σ_j lo_j Σ_c hi_c w_{cj}`:
/// lane `j` accumulates `hi[c] · w[cL + j]` over the chunks and is scaled by `lo[j]` once at the
/// end, so no `S` value is formed (one multiply and one add per weight). The lanes are folded by
/// [`finish`]; every kernel does the same operations in the same order.
#[inline(always)]
fn forward_factors_body(w: &[Real], lo: &[Real], hi: &[Real], out: &mut [Real]) {
    let l = lo.len();
    let n = l * hi.len();
    for (r, o) in out.iter_mut().enumerate() {
        let wr = &w[r * n..(r + 1) * n];
        let mut acc = [0.0 as Real; 16];
        for (wc, &h) in wr.chunks_exact(l).zip(hi) {
            for j in 0..l {
                acc[j] += wc[j] * h;
            }
        }
        for j in 0..l {
            acc[j] *= lo[j];
        }
        *o = finish(&acc, &[], &[]);
    }
}

/// Update `w_{cj} −= (g_r hi_c) lo_j`: one multiply and one subtract per weight.
#[inline(always)]
fn update_factors_body(w: &mut [Real], lo: &[Real], hi: &[Real], gain: Real, err: &[Real]) {
    let l = lo.len();
    let n = l * hi.len();
    for (r, &e) in err.iter().enumerate() {
        let g = gain * e;
        for (wc, &h) in w[r * n..(r + 1) * n].chunks_exact_mut(l).zip(hi) {
            let gh = g * h;
            for (wi, &lj) in wc.iter_mut().zip(lo) {
                *wi -= gh * lj;
            }
        }
    }
}

pub use crate::math::exp_vec;

/// Nodes per chunk of the direct evaluation: a chunk's 16 squared distances stay in registers
/// while its `d` centre rows (contiguous, `16 · d` values) stream past once, and the 16 lanes are
/// those of the forward's partial sums ([`GaussianLayer::forward`]), so a fused pass adds in the same order.
pub const CHUNK: usize = 16;

/// Index of `c_{i,k}` in the blocked centre table.
#[inline(always)]
fn centre_index(dim: usize, i: usize, k: usize) -> usize {
    (i / CHUNK * dim + k) * CHUNK + i % CHUNK
}

/// `S` of `G` consecutive chunks (`c`: their `G` blocks of the centre table): `exp(m · Σ_k (z_k −
/// c_k)²)`, the sum from 0 over `k` in order (subtract, square, add: no FMA), `m = −1/den`. `G`
/// chunks at once give `G` independent dependency chains per lane (the distance sums and the
/// exponential's Horner steps are serial).
#[inline(always)]
fn chunk_basis<const G: usize>(z: &[Real], c: &[Real], m: Real) -> [[Real; CHUNK]; G] {
    let block = CHUNK * z.len();
    let mut acc = [[0.0 as Real; CHUNK]; G];
    for (a, blk) in acc.iter_mut().zip(c.chunks_exact(block)) {
        for (&zk, ck) in z.iter().zip(blk.chunks_exact(CHUNK)) {
            for j in 0..CHUNK {
                let t = zk - ck[j];
                a[j] += t * t;
            }
        }
    }
    let mut s = [[0.0 as Real; CHUNK]; G];
    for (sq, a) in s.iter_mut().zip(&acc) {
        for j in 0..CHUNK {
            sq[j] = exp_vec(a[j] * m);
        }
    }
    s
}

/// Chunks per group of [`chunk_basis`] for each kernel (enough independent chains to fill the
/// pipelines without running out of vector registers: 8 zmm, 8 ymm, 4 xmm accumulators).
#[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
const GROUP_AVX512: usize = 4;
#[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
const GROUP_AVX2: usize = 2;
const GROUP_PORTABLE: usize = 1;

#[inline(always)]
fn direct_basis<const G: usize>(z: &[Real], centres: &[Real], inv_den: Real, s: &mut [Real]) {
    let m = -inv_den;
    let block = CHUNK * z.len();
    let n = s.len();
    let (full, groups) = (n / CHUNK, n / CHUNK / G);
    for gi in 0..groups {
        let v = chunk_basis::<G>(z, &centres[gi * G * block..(gi + 1) * G * block], m);
        for (q, vq) in v.iter().enumerate() {
            let i0 = (gi * G + q) * CHUNK;
            s[i0..i0 + CHUNK].copy_from_slice(vq);
        }
    }
    for b in groups * G..full {
        let [v] = chunk_basis::<1>(z, &centres[b * block..(b + 1) * block], m);
        s[b * CHUNK..(b + 1) * CHUNK].copy_from_slice(&v);
    }
    if full * CHUNK < n {
        let [v] = chunk_basis::<1>(z, &centres[full * block..(full + 1) * block], m);
        s[full * CHUNK..].copy_from_slice(&v[..n - full * CHUNK]);
    }
}

/// The update half of a fused pass ([`GaussianLayer::eval_forward_update`]): `w[offset + r·N + i]
/// −= (gain · err_r) · s_old_i`, the operations of [`GaussianLayer::update`].
#[derive(Debug, Clone, Copy)]
pub struct FusedUpdate<'a, const NO: usize> {
    /// Start of the updated weights (`NO × N`, output-major) in the weight slice.
    pub offset: usize,
    /// The basis the update uses (`N` values; e.g. `S^{k−2}`).
    pub s_old: &'a [Real],
    /// Learning rate.
    pub gain: Real,
    /// Error per output.
    pub err: &'a [Real; NO],
}

/// Corner layout with a common width: `S_i = Π_k a_k^{bit_k(i)}`, `a_k^± = exp(−(z_k ∓ 1)²/den)`.
#[inline(always)]
fn corner_basis(z: &[Real], inv_den: Real, s: &mut [Real]) {
    factors_body(z, inv_den, 0, &mut [0.0], s)
}

/// Sixteen independent partial sums per output (two vector registers of eight), added in a fixed
/// order: vectorisable, latency hidden, and the same bits on every kernel.
#[inline(always)]
fn forward_body(w: &[Real], s: &[Real], out: &mut [Real]) {
    let n = s.len();
    for (r, o) in out.iter_mut().enumerate() {
        let wr = &w[r * n..(r + 1) * n];
        let mut acc = [0.0 as Real; 16];
        let (wc, sc) = (wr.chunks_exact(16), s.chunks_exact(16));
        let (wt, st) = (wc.remainder(), sc.remainder());
        for (a, b) in wc.zip(sc) {
            let a: &[Real; 16] = a.try_into().expect("chunk of 16");
            let b: &[Real; 16] = b.try_into().expect("chunk of 16");
            for j in 0..16 {
                acc[j] += a[j] * b[j];
            }
        }
        *o = finish(&acc, wt, st);
    }
}

/// Folds the 16 partial sums in a fixed order and adds the tail (shared by every kernel).
#[inline(always)]
fn finish(acc: &[Real; 16], wt: &[Real], st: &[Real]) -> Real {
    let mut tail = 0.0;
    for (a, b) in wt.iter().zip(st) {
        tail += a * b;
    }
    let mut h = [0.0 as Real; 8];
    for j in 0..8 {
        h[j] = acc[j] + acc[j + 8];
    }
    ((h[0] + h[4]) + (h[1] + h[5])) + ((h[2] + h[6]) + (h[3] + h[7])) + tail
}

#[inline(always)]
fn update_body(w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
    let n = s.len();
    for (r, &e) in err.iter().enumerate() {
        let g = gain * e;
        for (wi, &si) in w[r * n..(r + 1) * n].iter_mut().zip(s) {
            *wi -= g * si;
        }
    }
}

#[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
#[allow(unsafe_code)]
mod x86 {
    //! The portable loop bodies recompiled with wider vector units enabled. Each `unsafe` call is
    //! sound because a layer only holds [`super::Kernel::Avx2`] / [`super::Kernel::Avx512`] after
    //! `Kernel::detect` or `Kernel::available` confirmed the CPU features at run time.
    use super::*;

    #[target_feature(enable = "avx2,fma")]
    fn basis_avx2_impl(z: &[Real], c: &[Real], inv_den: Real, s: &mut [Real]) {
        direct_basis::<GROUP_AVX2>(z, c, inv_den, s)
    }
    #[target_feature(enable = "avx512f")]
    fn basis_avx512_impl(z: &[Real], c: &[Real], inv_den: Real, s: &mut [Real]) {
        direct_basis::<GROUP_AVX512>(z, c, inv_den, s)
    }
    use core::arch::x86_64::*;

    /// The 16-lane partial sums of [`forward_body`] with explicit vectors (the auto-vectoriser
    /// turns that reduction into 128-bit shuffles). Lane `j` of the accumulator pair sums the
    /// elements `i ≡ j (mod 16)` in order, with a separate multiply and add (no FMA), so the bits
    /// equal the portable kernel's.
    #[target_feature(enable = "avx2,fma")]
    fn forward_avx2_impl(w: &[Real], s: &[Real], out: &mut [Real]) {
        let n = s.len();
        let full = n / 16 * 16;
        for (r, o) in out.iter_mut().enumerate() {
            let wr = &w[r * n..(r + 1) * n];
            let mut acc = [_mm256_setzero_pd(); 4];
            let mut i = 0;
            while i < full {
                for (q, a) in acc.iter_mut().enumerate() {
                    // SAFETY: i + 4q + 4 <= full <= n = wr.len() = s.len().
                    let (x, y) = unsafe {
                        (_mm256_loadu_pd(wr.as_ptr().add(i + 4 * q)), _mm256_loadu_pd(s.as_ptr().add(i + 4 * q)))
                    };
                    *a = _mm256_add_pd(*a, _mm256_mul_pd(x, y));
                }
                i += 16;
            }
            let mut lanes = [0.0 as Real; 16];
            for (q, a) in acc.iter().enumerate() {
                // SAFETY: lanes has 16 slots, 4 per register.
                unsafe { _mm256_storeu_pd(lanes.as_mut_ptr().add(4 * q), *a) };
            }
            *o = finish(&lanes, &wr[full..], &s[full..]);
        }
    }

    /// As [`forward_avx2_impl`] with two 8-lane registers.
    #[target_feature(enable = "avx512f")]
    fn forward_avx512_impl(w: &[Real], s: &[Real], out: &mut [Real]) {
        let n = s.len();
        let full = n / 16 * 16;
        for (r, o) in out.iter_mut().enumerate() {
            let wr = &w[r * n..(r + 1) * n];
            let (mut a0, mut a1) = (_mm512_setzero_pd(), _mm512_setzero_pd());
            let mut i = 0;
            while i < full {
                // SAFETY: i + 16 <= full <= n = wr.len() = s.len().
                unsafe {
                    let (x0, y0) = (_mm512_loadu_pd(wr.as_ptr().add(i)), _mm512_loadu_pd(s.as_ptr().add(i)));
                    let (x1, y1) = (_mm512_loadu_pd(wr.as_ptr().add(i + 8)), _mm512_loadu_pd(s.as_ptr().add(i + 8)));
                    a0 = _mm512_add_pd(a0, _mm512_mul_pd(x0, y0));
                    a1 = _mm512_add_pd(a1, _mm512_mul_pd(x1, y1));
                }
                i += 16;
            }
            let mut lanes = [0.0 as Real; 16];
            // SAFETY: lanes has 16 slots.
            unsafe {
                _mm512_storeu_pd(lanes.as_mut_ptr(), a0);
                _mm512_storeu_pd(lanes.as_mut_ptr().add(8), a1);
            }
            *o = finish(&lanes, &wr[full..], &s[full..]);
        }
    }
    #[target_feature(enable = "avx2,fma")]
    fn update_avx2_impl(w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
        update_body(w, s, gain, err)
    }
    #[target_feature(enable = "avx512f")]
    fn update_avx512_impl(w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
        update_body(w, s, gain, err)
    }

    #[target_feature(enable = "avx2,fma")]
    fn corner_avx2_impl(z: &[Real], inv_den: Real, s: &mut [Real]) {
        corner_basis(z, inv_den, s)
    }
    #[target_feature(enable = "avx512f")]
    fn corner_avx512_impl(z: &[Real], inv_den: Real, s: &mut [Real]) {
        corner_basis(z, inv_den, s)
    }
    pub(super) fn corner_avx2(z: &[Real], inv_den: Real, s: &mut [Real]) {
        // SAFETY: AVX2 and FMA were detected before this kernel was selected (module docs).
        unsafe { corner_avx2_impl(z, inv_den, s) }
    }
    pub(super) fn corner_avx512(z: &[Real], inv_den: Real, s: &mut [Real]) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { corner_avx512_impl(z, inv_den, s) }
    }
    /// [`super::forward_factors_body`] for 16-node chunks (lanes `j` in two registers, `hi[c]`
    /// broadcast), up to four outputs per pass over `hi`: the portable body's operations in its order.
    #[target_feature(enable = "avx512f")]
    fn forward_factors_avx512_impl(w: &[Real], lo: &[Real; 16], hi: &[Real], out: &mut [Real]) {
        let n = 16 * hi.len();
        let mut r0 = 0;
        while r0 < out.len() {
            let m = (out.len() - r0).min(4);
            let mut acc = [[_mm512_setzero_pd(); 2]; 4];
            for (c, &h) in hi.iter().enumerate() {
                let hv = _mm512_set1_pd(h);
                for (q, a) in acc.iter_mut().enumerate().take(m) {
                    let base = (r0 + q) * n + 16 * c;
                    // SAFETY: base + 16 <= (r0 + q + 1) n <= w.len() (asserted by the caller).
                    unsafe {
                        let (x0, x1) =
                            (_mm512_loadu_pd(w.as_ptr().add(base)), _mm512_loadu_pd(w.as_ptr().add(base + 8)));
                        a[0] = _mm512_add_pd(a[0], _mm512_mul_pd(x0, hv));
                        a[1] = _mm512_add_pd(a[1], _mm512_mul_pd(x1, hv));
                    }
                }
            }
            // SAFETY: lo has 16 entries.
            let (l0, l1) = unsafe { (_mm512_loadu_pd(lo.as_ptr()), _mm512_loadu_pd(lo.as_ptr().add(8))) };
            for (q, a) in acc.iter().enumerate().take(m) {
                let mut lanes = [0.0 as Real; 16];
                // SAFETY: lanes has 16 slots.
                unsafe {
                    _mm512_storeu_pd(lanes.as_mut_ptr(), _mm512_mul_pd(a[0], l0));
                    _mm512_storeu_pd(lanes.as_mut_ptr().add(8), _mm512_mul_pd(a[1], l1));
                }
                out[r0 + q] = finish(&lanes, &[], &[]);
            }
            r0 += m;
        }
    }
    #[target_feature(enable = "avx2,fma")]
    fn forward_factors_avx2_impl(w: &[Real], lo: &[Real], hi: &[Real], out: &mut [Real]) {
        forward_factors_body(w, lo, hi, out)
    }
    /// [`super::update_factors_body`] for 16-node chunks: `w ← w − (g_r hi_c) lo`, the portable
    /// body's operations in its order.
    #[target_feature(enable = "avx512f")]
    fn update_factors_avx512_impl(w: &mut [Real], lo: &[Real], hi: &[Real], gain: Real, err: &[Real]) {
        if lo.len() != 16 || w.len() < 16 * hi.len() * err.len() {
            return update_factors_body(w, lo, hi, gain, err);
        }
        let n = 16 * hi.len();
        // SAFETY: lo has 16 entries.
        let (l0, l1) = unsafe { (_mm512_loadu_pd(lo.as_ptr()), _mm512_loadu_pd(lo.as_ptr().add(8))) };
        for (q, &e) in err.iter().enumerate() {
            let g = gain * e;
            for (c, &h) in hi.iter().enumerate() {
                let gh = _mm512_set1_pd(g * h);
                // SAFETY: q n + 16 c + 16 <= (q + 1) n <= w.len() (checked above).
                unsafe {
                    let p = w.as_mut_ptr().add(q * n + 16 * c);
                    let (x0, x1) = (_mm512_loadu_pd(p), _mm512_loadu_pd(p.add(8)));
                    _mm512_storeu_pd(p, _mm512_sub_pd(x0, _mm512_mul_pd(gh, l0)));
                    _mm512_storeu_pd(p.add(8), _mm512_sub_pd(x1, _mm512_mul_pd(gh, l1)));
                }
            }
        }
    }
    #[target_feature(enable = "avx2,fma")]
    fn update_factors_avx2_impl(w: &mut [Real], lo: &[Real], hi: &[Real], gain: Real, err: &[Real]) {
        update_factors_body(w, lo, hi, gain, err)
    }
    pub(super) fn forward_factors_avx512(w: &[Real], lo: &[Real; 16], hi: &[Real], out: &mut [Real]) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { forward_factors_avx512_impl(w, lo, hi, out) }
    }
    pub(super) fn forward_factors_avx2(w: &[Real], lo: &[Real], hi: &[Real], out: &mut [Real]) {
        // SAFETY: AVX2 and FMA were detected before this kernel was selected (module docs).
        unsafe { forward_factors_avx2_impl(w, lo, hi, out) }
    }
    pub(super) fn update_factors_avx512(w: &mut [Real], lo: &[Real], hi: &[Real], gain: Real, err: &[Real]) {
        // SAFETY: as above.
        unsafe { update_factors_avx512_impl(w, lo, hi, gain, err) }
    }
    pub(super) fn update_factors_avx2(w: &mut [Real], lo: &[Real], hi: &[Real], gain: Real, err: &[Real]) {
        // SAFETY: as above.
        unsafe { update_factors_avx2_impl(w, lo, hi, gain, err) }
    }

    /// [`GaussianLayer::eval_forward_update`] on AVX-512F: [`chunk_basis`] on groups of
    /// [`GROUP_AVX512`] chunks, then per chunk (two 8-lane registers) the store of `S`, the
    /// forward's lane sums (`acc += w · s`, as [`forward_avx512_impl`]) and the update (`w −= g ·
    /// s_old`, as [`update_body`]); the lane fold and the tail as [`forward_body`].
    #[target_feature(enable = "avx512f")]
    fn fused_avx512_impl<const NO: usize>(
        z: &[Real],
        c: &[Real],
        inv_den: Real,
        s: &mut [Real],
        w: &mut [Real],
        fwd: usize,
        out: &mut [Real; NO],
        upd: Option<FusedUpdate<'_, NO>>,
    ) {
        let n = s.len();
        let m = -inv_den;
        let block = CHUNK * z.len();
        let (full, groups) = (n / CHUNK, n / CHUNK / GROUP_AVX512);
        assert!(c.len() >= n.div_ceil(CHUNK) * block && w.len() >= fwd + NO * n, "fused pass out of range");
        if let Some(u) = &upd {
            assert!(w.len() >= u.offset + NO * n && u.s_old.len() >= n, "fused update out of range");
        }
        let g: [Real; NO] = core::array::from_fn(|r| upd.map_or(0.0, |u| u.gain * u.err[r]));
        let gv: [__m512d; NO] = core::array::from_fn(|r| _mm512_set1_pd(g[r]));
        let mut acc = [[_mm512_setzero_pd(); 2]; NO];
        let wp = w.as_mut_ptr();
        let sp = s.as_mut_ptr();
        // One chunk at node `i0` with values `vq`.
        macro_rules! chunk {
            ($i0:expr, $vq:expr) => {{
                let i0: usize = $i0;
                let vq: &[Real; CHUNK] = $vq;
                // SAFETY: i0 + 16 <= full · 16 <= n = s.len(); fwd + r n + i0 + 16 <= fwd + NO n
                // <= w.len(), and likewise for the update (asserted above).
                unsafe {
                    let (v0, v1) = (_mm512_loadu_pd(vq.as_ptr()), _mm512_loadu_pd(vq.as_ptr().add(8)));
                    _mm512_storeu_pd(sp.add(i0), v0);
                    _mm512_storeu_pd(sp.add(i0 + 8), v1);
                    for (r, a) in acc.iter_mut().enumerate() {
                        let p = wp.add(fwd + r * n + i0);
                        a[0] = _mm512_add_pd(a[0], _mm512_mul_pd(_mm512_loadu_pd(p), v0));
                        a[1] = _mm512_add_pd(a[1], _mm512_mul_pd(_mm512_loadu_pd(p.add(8)), v1));
                    }
                    if let Some(u) = &upd {
                        let so = u.s_old.as_ptr().add(i0);
                        let (o0, o1) = (_mm512_loadu_pd(so), _mm512_loadu_pd(so.add(8)));
                        for (r, gr) in gv.iter().enumerate() {
                            let p = wp.add(u.offset + r * n + i0);
                            _mm512_storeu_pd(p, _mm512_sub_pd(_mm512_loadu_pd(p), _mm512_mul_pd(*gr, o0)));
                            _mm512_storeu_pd(
                                p.add(8),
                                _mm512_sub_pd(_mm512_loadu_pd(p.add(8)), _mm512_mul_pd(*gr, o1)),
                            );
                        }
                    }
                }
            }};
        }
        for gi in 0..groups {
            let c0 = gi * GROUP_AVX512 * block;
            let v = chunk_basis::<GROUP_AVX512>(z, &c[c0..c0 + GROUP_AVX512 * block], m);
            for (q, vq) in v.iter().enumerate() {
                chunk!((gi * GROUP_AVX512 + q) * CHUNK, vq);
            }
        }
        for b in groups * GROUP_AVX512..full {
            let [v] = chunk_basis::<1>(z, &c[b * block..(b + 1) * block], m);
            chunk!(b * CHUNK, &v);
        }
        let t0 = full * CHUNK;
        if t0 < n {
            let [v] = chunk_basis::<1>(z, &c[full * block..(full + 1) * block], m);
            s[t0..].copy_from_slice(&v[..n - t0]);
        }
        for (r, o) in out.iter_mut().enumerate() {
            let mut lanes = [0.0 as Real; 16];
            // SAFETY: lanes has 16 slots.
            unsafe {
                _mm512_storeu_pd(lanes.as_mut_ptr(), acc[r][0]);
                _mm512_storeu_pd(lanes.as_mut_ptr().add(8), acc[r][1]);
            }
            *o = finish(&lanes, &w[fwd + r * n + t0..fwd + (r + 1) * n], &s[t0..]);
        }
        if let Some(u) = &upd {
            for (r, &gr) in g.iter().enumerate() {
                let p = u.offset + r * n;
                for (wi, &si) in w[p + t0..p + n].iter_mut().zip(&u.s_old[t0..n]) {
                    *wi -= gr * si;
                }
            }
        }
    }
    pub(super) fn fused_avx512<const NO: usize>(
        z: &[Real],
        c: &[Real],
        inv_den: Real,
        s: &mut [Real],
        w: &mut [Real],
        fwd: usize,
        out: &mut [Real; NO],
        upd: Option<FusedUpdate<'_, NO>>,
    ) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { fused_avx512_impl(z, c, inv_den, s, w, fwd, out, upd) }
    }

    #[target_feature(enable = "avx2,fma")]
    fn factors_avx2_impl(z: &[Real], inv_den: Real, lb: usize, lo: &mut [Real], hi: &mut [Real]) {
        factors_body(z, inv_den, lb, lo, hi)
    }
    #[target_feature(enable = "avx512f")]
    fn factors_avx512_impl(z: &[Real], inv_den: Real, lb: usize, lo: &mut [Real], hi: &mut [Real]) {
        factors_body(z, inv_den, lb, lo, hi)
    }
    pub(super) fn factors_avx2(z: &[Real], inv_den: Real, lb: usize, lo: &mut [Real], hi: &mut [Real]) {
        // SAFETY: AVX2 and FMA were detected before this kernel was selected (module docs).
        unsafe { factors_avx2_impl(z, inv_den, lb, lo, hi) }
    }
    pub(super) fn factors_avx512(z: &[Real], inv_den: Real, lb: usize, lo: &mut [Real], hi: &mut [Real]) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { factors_avx512_impl(z, inv_den, lb, lo, hi) }
    }

    /// [`GaussianLayer::forward_update_factors`] on AVX-512F, 16-node chunks: per chunk `c` the
    /// forward's lane sums (`acc += w · hi[c]`, as [`forward_factors_avx512_impl`]) for every output,
    /// then the update (`w −= ((gain · err_r) · hi_old[c]) · lo_old`, as
    /// [`update_factors_avx512_impl`]); the lanes scaled by `lo` and folded by [`finish`] at the end.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    fn forward_update_factors_avx512_impl<const NO: usize>(
        w: &mut [Real],
        fwd: usize,
        lo: &[Real; 16],
        hi: &[Real],
        out: &mut [Real; NO],
        upd: usize,
        lo_old: &[Real; 16],
        hi_old: &[Real],
        gain: Real,
        err: &[Real; NO],
    ) {
        let n = 16 * hi.len();
        assert!(hi_old.len() == hi.len() && w.len() >= fwd.max(upd) + NO * n, "weights out of range");
        let g: [Real; NO] = core::array::from_fn(|r| gain * err[r]);
        // SAFETY: lo and lo_old have 16 entries.
        let (m0, m1) = unsafe { (_mm512_loadu_pd(lo_old.as_ptr()), _mm512_loadu_pd(lo_old.as_ptr().add(8))) };
        let mut acc = [[_mm512_setzero_pd(); 2]; NO];
        let wp = w.as_mut_ptr();
        for (c, (&h, &ho)) in hi.iter().zip(hi_old).enumerate() {
            let hv = _mm512_set1_pd(h);
            for (q, a) in acc.iter_mut().enumerate() {
                // SAFETY: fwd + q n + 16 c + 16 <= fwd + NO n <= w.len() (asserted above).
                unsafe {
                    let p = wp.add(fwd + q * n + 16 * c);
                    a[0] = _mm512_add_pd(a[0], _mm512_mul_pd(_mm512_loadu_pd(p), hv));
                    a[1] = _mm512_add_pd(a[1], _mm512_mul_pd(_mm512_loadu_pd(p.add(8)), hv));
                }
            }
            for (q, &gq) in g.iter().enumerate() {
                let gh = _mm512_set1_pd(gq * ho);
                // SAFETY: upd + q n + 16 c + 16 <= upd + NO n <= w.len() (asserted above).
                unsafe {
                    let p = wp.add(upd + q * n + 16 * c);
                    let (x0, x1) = (_mm512_loadu_pd(p), _mm512_loadu_pd(p.add(8)));
                    _mm512_storeu_pd(p, _mm512_sub_pd(x0, _mm512_mul_pd(gh, m0)));
                    _mm512_storeu_pd(p.add(8), _mm512_sub_pd(x1, _mm512_mul_pd(gh, m1)));
                }
            }
        }
        // SAFETY: lo has 16 entries.
        let (l0, l1) = unsafe { (_mm512_loadu_pd(lo.as_ptr()), _mm512_loadu_pd(lo.as_ptr().add(8))) };
        for (o, a) in out.iter_mut().zip(&acc) {
            let mut lanes = [0.0 as Real; 16];
            // SAFETY: lanes has 16 slots.
            unsafe {
                _mm512_storeu_pd(lanes.as_mut_ptr(), _mm512_mul_pd(a[0], l0));
                _mm512_storeu_pd(lanes.as_mut_ptr().add(8), _mm512_mul_pd(a[1], l1));
            }
            *o = finish(&lanes, &[], &[]);
        }
    }
    #[allow(clippy::too_many_arguments)]
    pub(super) fn forward_update_factors_avx512<const NO: usize>(
        w: &mut [Real],
        fwd: usize,
        lo: &[Real; 16],
        hi: &[Real],
        out: &mut [Real; NO],
        upd: usize,
        lo_old: &[Real; 16],
        hi_old: &[Real],
        gain: Real,
        err: &[Real; NO],
    ) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { forward_update_factors_avx512_impl(w, fwd, lo, hi, out, upd, lo_old, hi_old, gain, err) }
    }

    pub(super) fn basis_avx2(z: &[Real], c: &[Real], inv_den: Real, s: &mut [Real]) {
        // SAFETY: AVX2 and FMA were detected before this kernel was selected (module docs).
        unsafe { basis_avx2_impl(z, c, inv_den, s) }
    }
    pub(super) fn basis_avx512(z: &[Real], c: &[Real], inv_den: Real, s: &mut [Real]) {
        // SAFETY: AVX-512F was detected before this kernel was selected (module docs).
        unsafe { basis_avx512_impl(z, c, inv_den, s) }
    }
    pub(super) fn forward_avx2(w: &[Real], s: &[Real], out: &mut [Real]) {
        // SAFETY: as above.
        unsafe { forward_avx2_impl(w, s, out) }
    }
    pub(super) fn forward_avx512(w: &[Real], s: &[Real], out: &mut [Real]) {
        // SAFETY: as above.
        unsafe { forward_avx512_impl(w, s, out) }
    }
    pub(super) fn update_avx2(w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
        // SAFETY: as above.
        unsafe { update_avx2_impl(w, s, gain, err) }
    }
    pub(super) fn update_avx512(w: &mut [Real], s: &[Real], gain: Real, err: &[Real]) {
        // SAFETY: as above.
        unsafe { update_avx512_impl(w, s, gain, err) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(d: usize, seed: u64) -> Vec<Real> {
        let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..d)
            .map(|_| {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((x >> 11) as Real / (1u64 << 53) as Real) * 4.0 - 2.0
            })
            .collect()
    }

    #[test]
    fn exp_vec_matches_libm() {
        let mut worst: Real = 0.0;
        for i in 0..20000 {
            let x = -700.0 + 709.0 * i as Real / 20000.0;
            let (a, b) = (exp_vec(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert!(exp_vec(Real::NAN).is_nan());
        assert_eq!(exp_vec(0.0), 1.0);
    }

    #[test]
    fn corner_factorisation_matches_direct() {
        for (d, b) in [(12usize, 1.0), (10, 1.0), (3, 0.4), (1, 2.0)] {
            let f = GaussianLayer::new(d, 1 << d, CentreLayout::Corners, b, WidthConvention::TwoBSquared).unwrap();
            assert!(f.factorised());
            let g = f.clone().with_factorisation(false);
            let (mut sf, mut sg) = (vec![0.0; 1 << d], vec![0.0; 1 << d]);
            for seed in 0..20 {
                let z = input(d, seed);
                f.eval(&z, &mut sf);
                g.eval(&z, &mut sg);
                for i in 0..1 << d {
                    // Also against libm and an explicit centre loop.
                    let d2: Real = (0..d).map(|k| (z[k] - g.centre(i, k)).powi(2)).sum();
                    let exact = (-d2 / (2.0 * b * b)).exp();
                    assert!(((sf[i] - sg[i]) / sg[i]).abs() < 1e-12, "d={d} i={i}: {} vs {}", sf[i], sg[i]);
                    assert!(((sg[i] - exact) / exact).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn product_form_matches_direct() {
        for d in [12usize, 10, 3] {
            let f = GaussianLayer::new(d, 1 << d, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
            let g = f.clone().with_factorisation(false);
            let mut fac = f.new_factors();
            let mut s = vec![0.0; 1 << d];
            let z = input(d, 3);
            f.eval_factors(&z, &mut fac);
            g.eval(&z, &mut s);
            for i in 0..1 << d {
                assert!(((fac.value(i, f.lo_len()) - s[i]) / s[i]).abs() < 1e-12);
            }
            let mut w: Vec<Real> = (0..2 << d).map(|i| (i as Real * 0.77).cos()).collect();
            let mut w2 = w.clone();
            let (mut o1, mut o2) = ([0.0; 2], [0.0; 2]);
            let mut bits: Vec<(u64, Vec<u64>)> = Vec::new();
            for k in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
                let Ok(fk) = f.clone().with_kernel(k) else { continue };
                fk.forward_factors(&w, &fac, &mut o1);
                let mut wb = w.clone();
                fk.update_factors(&mut wb, &fac, 0.3, &[1.0, -0.5]);
                bits.push((o1[0].to_bits(), wb.iter().map(|x| x.to_bits()).collect()));
                g.forward(&w, &s, &mut o2);
                for r in 0..2 {
                    assert!((o1[r] - o2[r]).abs() < 1e-12 * o2[r].abs().max(1e-3), "{k:?} d={d}: {o1:?} vs {o2:?}");
                }
                let mut wa = w.clone();
                fk.update_factors(&mut wa, &fac, 0.3, &[1.0, -0.5]);
                g.update(&mut w2, &s, 0.3, &[1.0, -0.5]);
                assert!(wa.iter().zip(&w2).all(|(a, b)| (a - b).abs() < 1e-12 * b.abs().max(1.0)));
                w2.clone_from(&w);
            }
            // Every kernel gives the same bits in product form too.
            assert!(bits.iter().all(|b| *b == bits[0]));
            w[0] += 0.0;
        }
    }

    #[test]
    fn all_kernels_give_identical_bits() {
        let base = GaussianLayer::new(12, 4096, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared)
            .unwrap()
            .with_factorisation(false);
        let z = input(12, 7);
        let mut w = vec![0.0; 2 * 4096];
        for (i, wi) in w.iter_mut().enumerate() {
            *wi = (i as Real * 0.37).sin();
        }
        let mut results = Vec::new();
        for k in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
            let Ok(l) = base.clone().with_kernel(k) else { continue };
            let mut s = vec![0.0; 4096];
            l.eval(&z, &mut s);
            let mut out = [0.0; 2];
            l.forward(&w, &s, &mut out);
            let mut w2 = w.clone();
            l.update(&mut w2, &s, 0.01, &[0.5, -2.0]);
            results.push((s, out, w2));
        }
        for r in &results[1..] {
            assert!(r.0.iter().zip(&results[0].0).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert_eq!(r.1[0].to_bits(), results[0].1[0].to_bits());
            assert!(r.2.iter().zip(&results[0].2).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }

    /// The fused direct pass (basis + forward + update) against the three separate passes, bit for
    /// bit, on every kernel: node counts with and without a tail (`N mod 16 ≠ 0`), disjoint and
    /// in-place (`upd.offset == fwd`) weights; and the blocked centre table against the layout's
    /// formula with libm's `exp`.
    #[test]
    fn fused_pass_equals_three_passes_bit_for_bit() {
        for (d, n, layout) in [
            (12usize, 4096usize, CentreLayout::Corners),
            (5, 100, CentreLayout::Diagonal),
            (3, 40, CentreLayout::Diagonal),
        ] {
            let base =
                GaussianLayer::new(d, n, layout, 0.7, WidthConvention::TwoBSquared).unwrap().with_factorisation(false);
            let z = input(d, 11);
            let s_old: Vec<Real> = (0..n).map(|i| (i as Real * 0.13).cos().abs()).collect();
            let w0: Vec<Real> = (0..4 * n).map(|i| (i as Real * 0.37).sin()).collect();
            for k in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
                let Ok(l) = base.clone().with_kernel(k) else { continue };
                for offset in [2 * n, 0] {
                    let (mut s1, mut s2) = (vec![0.0; n], vec![0.0; n]);
                    let (mut o1, mut o2) = ([0.0; 2], [0.0; 2]);
                    let (mut w1, mut w2) = (w0.clone(), w0.clone());
                    let upd = FusedUpdate { offset, s_old: &s_old, gain: 0.3, err: &[0.5, -2.0] };
                    l.eval_forward_update(&z, &mut s1, &mut w1, 0, &mut o1, Some(upd));
                    l.eval(&z, &mut s2);
                    l.forward(&w2[..2 * n], &s2, &mut o2);
                    l.update(&mut w2[offset..offset + 2 * n], &s_old, 0.3, &[0.5, -2.0]);
                    assert!(s1.iter().zip(&s2).all(|(a, b)| a.to_bits() == b.to_bits()), "{k:?} d={d} S");
                    assert_eq!([o1[0].to_bits(), o1[1].to_bits()], [o2[0].to_bits(), o2[1].to_bits()], "{k:?} d={d}");
                    assert!(w1.iter().zip(&w2).all(|(a, b)| a.to_bits() == b.to_bits()), "{k:?} d={d} W");
                    assert!(w1 != w0);
                    let mut o3 = [0.0; 2];
                    l.eval_forward_update(&z, &mut s1, &mut w1, 0, &mut o3, None);
                    l.forward(&w1[..2 * n], &s2, &mut o2);
                    assert_eq!(o3, o2);
                }
                for i in 0..n {
                    let c = |k: usize| match layout {
                        CentreLayout::Corners => {
                            if (i >> k) & 1 == 1 {
                                1.0
                            } else {
                                -1.0
                            }
                        }
                        CentreLayout::Diagonal => -1.0 + 2.0 * i as Real / (n - 1) as Real,
                    };
                    let d2: Real = (0..d).map(|k| (z[k] - c(k)).powi(2)).sum();
                    let want = (-d2 / (2.0 * 0.49)).exp();
                    let mut s = vec![0.0; n];
                    l.eval(&z, &mut s);
                    assert!(((s[i] - want) / want).abs() < 1e-13, "{k:?} d={d} i={i}: {} vs {want}", s[i]);
                    assert_eq!((0..d).map(|k| l.centre(i, k)).collect::<Vec<_>>(), (0..d).map(c).collect::<Vec<_>>());
                }
            }
        }
    }

    /// The fused product-form pass (forward on one weight set, update of another or the same)
    /// against the two calls, bit for bit, on every kernel (`d = 3`: 8-node chunks, the fallback).
    #[test]
    fn fused_factor_pass_equals_two_calls_bit_for_bit() {
        for d in [12usize, 10, 3] {
            let n = 1 << d;
            let base = GaussianLayer::new(d, n, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
            let (mut f, mut f_old) = (base.new_factors(), base.new_factors());
            base.eval_factors(&input(d, 5), &mut f);
            base.eval_factors(&input(d, 6), &mut f_old);
            let w0: Vec<Real> = (0..6 * n).map(|i| (i as Real * 0.61).cos()).collect();
            for k in [Kernel::Portable, Kernel::Avx2, Kernel::Avx512] {
                let Ok(l) = base.clone().with_kernel(k) else { continue };
                for (fwd, upd) in [(0, 4 * n), (4 * n, 2 * n), (2 * n, 2 * n)] {
                    let (mut w1, mut w2) = (w0.clone(), w0.clone());
                    let (mut o1, mut o2) = ([0.0; 2], [0.0; 2]);
                    l.forward_update_factors(&mut w1, fwd, &f, &mut o1, upd, &f_old, 0.2, &[1.5, -0.25]);
                    l.forward_factors(&w2[fwd..fwd + 2 * n], &f, &mut o2);
                    l.update_factors(&mut w2[upd..upd + 2 * n], &f_old, 0.2, &[1.5, -0.25]);
                    assert_eq!([o1[0].to_bits(), o1[1].to_bits()], [o2[0].to_bits(), o2[1].to_bits()], "{k:?} d={d}");
                    assert!(w1.iter().zip(&w2).all(|(a, b)| a.to_bits() == b.to_bits()), "{k:?} d={d}");
                    assert!(w1 != w0);
                }
            }
        }
    }

    #[test]
    fn forward_and_update_match_hand_computation() {
        let l = GaussianLayer::new(2, 5, CentreLayout::Diagonal, 1.0, WidthConvention::BSquared).unwrap();
        assert_eq!(l.centre(0, 0), -1.0);
        assert_eq!(l.centre(4, 1), 1.0);
        let z = [0.2, -0.3];
        let mut s = [0.0; 5];
        l.eval(&z, &mut s);
        for i in 0..5 {
            let c = -1.0 + 0.5 * i as Real;
            let want = (-((0.2 - c).powi(2) + (-0.3 - c).powi(2))).exp();
            assert!((s[i] - want).abs() < 1e-15);
        }
        let mut w = vec![1.0; 10];
        let mut out = [0.0; 2];
        l.forward(&w, &s, &mut out);
        assert!((out[0] - s.iter().sum::<Real>()).abs() < 1e-14);
        l.update(&mut w, &s, 0.1, &[1.0, -2.0]);
        assert!((w[3] - (1.0 - 0.1 * s[3])).abs() < 1e-15);
        assert!((w[5 + 3] - (1.0 + 0.2 * s[3])).abs() < 1e-15);
    }

    #[test]
    fn bad_input_names_the_field() {
        let e = GaussianLayer::new(12, 4000, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap_err();
        assert_eq!(e.field, "nodes");
        let e = GaussianLayer::new(3, 8, CentreLayout::Corners, 0.0, WidthConvention::TwoBSquared).unwrap_err();
        assert_eq!(e.field, "width");
        let e = GaussianLayer::new(3, 8, CentreLayout::Diagonal, -1.0, WidthConvention::TwoBSquared).unwrap_err();
        assert_eq!(e.field, "width");
    }
}
