//! Time signals: sums of sinusoids with an offset, used for references and disturbances.
//!
//! `x(t) = offset + Σ_i a_i sin(ω_i t + φ_i)`, with analytic first and second derivatives.

use dzlab_core::Vector;

/// One sinusoid `a sin(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    /// Amplitude `a` (unit of the signal).
    pub amplitude: f64,
    /// Angular frequency `ω` \[rad/s\].
    pub omega: f64,
    /// Phase `φ` \[rad\] (`π/2` turns sin into cos).
    pub phase: f64,
}

/// Offset plus a sum of sinusoids.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SumOfSines {
    /// Constant part.
    pub offset: f64,
    /// Sinusoidal terms.
    pub terms: Vec<Sine>,
}

impl SumOfSines {
    /// `(x, ẋ, ẍ)` at time `t` \[s\].
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (mut x, mut dx, mut ddx) = (self.offset, 0.0, 0.0);
        for s in &self.terms {
            let (sn, cs) = (s.omega * t + s.phase).sin_cos();
            x += s.amplitude * sn;
            dx += s.amplitude * s.omega * cs;
            ddx -= s.amplitude * s.omega * s.omega * sn;
        }
        (x, dx, ddx)
    }

    /// `x(t)` only.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.offset + self.terms.iter().map(|s| s.amplitude * (s.omega * t + s.phase).sin()).sum::<f64>()
    }
}

/// One signal per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSignals<const N: usize>(pub [SumOfSines; N]);

impl<const N: usize> JointSignals<N> {
    /// All joints zero.
    pub fn zero() -> Self {
        Self(core::array::from_fn(|_| SumOfSines::default()))
    }

    /// `(x, ẋ, ẍ)` for all joints at `t`.
    #[inline]
    pub fn eval(&self, t: f64) -> (Vector<N>, Vector<N>, Vector<N>) {
        let (mut x, mut dx, mut ddx) = (Vector::<N>::zeros(), Vector::<N>::zeros(), Vector::<N>::zeros());
        for j in 0..N {
            (x[j], dx[j], ddx[j]) = self.0[j].eval(t);
        }
        (x, dx, ddx)
    }

    /// Values for all joints at `t`.
    #[inline]
    pub fn value(&self, t: f64) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| self.0[j].value(t))
    }
}

/// Re-anchor an [`Oscillators`] bank with exact `sin_cos` every this many steps.
pub const REANCHOR_EVERY: u32 = 256;

/// The signals of all joints evaluated along a uniform time grid `t_n = n Δ` by the exact rotation
/// recurrence `(sin, cos)(θ + ωΔ) = (s c_Δ + c s_Δ, c c_Δ − s s_Δ)`, re-anchored with exact
/// `sin_cos` every [`REANCHOR_EVERY`] steps. This replaces two transcendental calls per sinusoid and
/// sample by four multiplications. It agrees with direct evaluation to 10⁻¹⁴ · (1 + |a ω t|), the
/// last factor being the rounding of the phase `ω t` that direct evaluation itself incurs (tested).
/// Deterministic: the same grid gives the same values.
#[derive(Debug, Clone)]
pub struct Oscillators<const N: usize> {
    bank: OscillatorBank,
}

/// The [`Oscillators`] of any number of joints (a heap-sized chain's): the same recurrence, the
/// joint values written into slices of the joint count.
#[derive(Debug, Clone)]
pub struct OscillatorBank {
    signals: Vec<SumOfSines>,
    dt: f64,
    n: u64,
    since_anchor: u32,
    /// Offset per joint.
    offset: Vec<f64>,
    /// End (exclusive) of each joint's terms in `terms`.
    ends: Vec<usize>,
    /// Per term, flattened over joints: the current `(sin θ, cos θ)`, the rotation
    /// `(sin ωΔ, cos ωΔ)` and the coefficients `a`, `a ω`, `a ω ω` (the products evaluated once,
    /// in the order direct evaluation multiplies them, so the bits are the same).
    terms: Vec<OscTerm>,
}

/// One sinusoid of an [`Oscillators`] bank.
#[derive(Debug, Clone, Copy)]
struct OscTerm {
    s: f64,
    c: f64,
    sd: f64,
    cd: f64,
    a: f64,
    aw: f64,
    aww: f64,
}

impl OscillatorBank {
    /// Bank of one signal per joint positioned at `t = 0` on the grid of step `dt` \[s\].
    pub fn new(signals: &[SumOfSines], dt: f64) -> Self {
        let terms = signals.iter().flat_map(|s| s.terms.iter()).map(|t| {
            let (sd, cd) = (t.omega * dt).sin_cos();
            let aw = t.amplitude * t.omega;
            OscTerm { s: 0.0, c: 0.0, sd, cd, a: t.amplitude, aw, aww: aw * t.omega }
        });
        let mut ends = Vec::with_capacity(signals.len());
        let mut end = 0;
        for s in signals {
            end += s.terms.len();
            ends.push(end);
        }
        let offset = signals.iter().map(|s| s.offset).collect();
        let mut o = Self { signals: signals.to_vec(), dt, n: 0, since_anchor: 0, offset, ends, terms: terms.collect() };
        o.anchor();
        o
    }

    fn anchor(&mut self) {
        let t = self.n as f64 * self.dt;
        let mut k = 0;
        for sig in &self.signals {
            for term in &sig.terms {
                let (s, c) = (term.omega * t + term.phase).sin_cos();
                self.terms[k].s = s;
                self.terms[k].c = c;
                k += 1;
            }
        }
        self.since_anchor = 0;
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.offset.len()
    }

    /// Time of the current grid point \[s\].
    pub fn time(&self) -> f64 {
        self.n as f64 * self.dt
    }

    /// `(x, ẋ, ẍ)` of all joints at the current grid point, into slices of the joint count.
    #[inline]
    pub fn eval_into(&self, x: &mut [f64], dx: &mut [f64], ddx: &mut [f64]) {
        let mut start = 0;
        for j in 0..self.offset.len() {
            x[j] = self.offset[j];
            dx[j] = 0.0;
            ddx[j] = 0.0;
            for t in &self.terms[start..self.ends[j]] {
                x[j] += t.a * t.s;
                dx[j] += t.aw * t.c;
                ddx[j] -= t.aww * t.s;
            }
            start = self.ends[j];
        }
    }

    /// Values of all joints at the current grid point, into a slice of the joint count.
    #[inline]
    pub fn value_into(&self, x: &mut [f64]) {
        let mut start = 0;
        for j in 0..self.offset.len() {
            x[j] = self.offset[j];
            for t in &self.terms[start..self.ends[j]] {
                x[j] += t.a * t.s;
            }
            start = self.ends[j];
        }
    }

    /// Moves to the next grid point.
    #[inline]
    pub fn advance(&mut self) {
        self.n += 1;
        self.since_anchor += 1;
        if self.since_anchor == REANCHOR_EVERY {
            self.anchor();
            return;
        }
        for t in &mut self.terms {
            let (s, c) = (t.s, t.c);
            t.s = s * t.cd + c * t.sd;
            t.c = c * t.cd - s * t.sd;
        }
    }
}

impl<const N: usize> Oscillators<N> {
    /// Bank positioned at `t = 0` on the grid of step `dt` \[s\].
    pub fn new(signals: &JointSignals<N>, dt: f64) -> Self {
        Self { bank: OscillatorBank::new(&signals.0, dt) }
    }

    /// Time of the current grid point \[s\].
    pub fn time(&self) -> f64 {
        self.bank.time()
    }

    /// `(x, ẋ, ẍ)` of all joints at the current grid point.
    #[inline]
    pub fn eval(&self) -> (Vector<N>, Vector<N>, Vector<N>) {
        let (mut x, mut dx, mut ddx) = (Vector::<N>::zeros(), Vector::<N>::zeros(), Vector::<N>::zeros());
        self.bank.eval_into(x.as_mut_slice(), dx.as_mut_slice(), ddx.as_mut_slice());
        (x, dx, ddx)
    }

    /// Values of all joints at the current grid point.
    #[inline]
    pub fn value(&self) -> Vector<N> {
        let mut x = Vector::<N>::zeros();
        self.bank.value_into(x.as_mut_slice());
        x
    }

    /// Moves to the next grid point.
    #[inline]
    pub fn advance(&mut self) {
        self.bank.advance();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oscillators_track_exact_evaluation() {
        let a = SumOfSines {
            offset: 0.25,
            terms: vec![
                Sine { amplitude: 2.0, omega: 0.6283185307179586, phase: 0.0 },
                Sine { amplitude: 0.5, omega: 37.0, phase: 1.0 },
            ],
        };
        let b = SumOfSines {
            offset: 0.0,
            terms: vec![Sine { amplitude: 1.0, omega: 1.0, phase: std::f64::consts::FRAC_PI_2 }],
        };
        let sig = JointSignals([a, b]);
        let dt = 5e-4;
        let mut o = Oscillators::new(&sig, dt);
        let mut worst: f64 = 0.0;
        for n in 0..200_000u64 {
            let t = n as f64 * dt;
            assert_eq!(o.time(), t);
            let (x, dx, ddx) = o.eval();
            let (xe, dxe, ddxe) = sig.eval(t);
            // Direct evaluation rounds the phase ω t itself (|ω t| ε): the comparison can be no
            // tighter than that, so the error is measured in units of 1 + |a ω t|.
            let scale = 1.0 + 0.5 * 37.0 * t;
            let e = (x - xe).amax().max((dx - dxe).amax() / 40.0).max((ddx - ddxe).amax() / 700.0);
            worst = worst.max(e / scale);
            assert_eq!(o.value(), x);
            o.advance();
        }
        assert!(worst < 1e-14, "worst scaled error {worst:e}");
    }

    #[test]
    fn derivatives_are_analytic() {
        let s = SumOfSines { offset: 0.5, terms: vec![Sine { amplitude: 2.0, omega: 3.0, phase: 0.1 }] };
        let (x, dx, ddx) = s.eval(0.7);
        let a: f64 = 3.0 * 0.7 + 0.1;
        assert!((x - (0.5 + 2.0 * a.sin())).abs() < 1e-15);
        assert!((dx - 6.0 * a.cos()).abs() < 1e-14);
        assert!((ddx + 18.0 * a.sin()).abs() < 1e-14);
        assert_eq!(s.value(0.7), x);
    }
}
