//! # References `q_d(t)` on the control grid
//!
//! A reference gives, at every control sample `t_k = k T`, the desired joint angles with their first
//! two derivatives `(q_d, q̇_d, q̈_d)`, and, for controllers that look ahead (seed 002's actor input
//! `p_dᵏ⁺²`), the angles `n` samples later.
//!
//! - [`Reference::Sines`]: offset + sum of sinusoids per joint, evaluated along the grid by the
//!   exact rotation recurrence of [`Oscillators`] (study A's files);
//! - [`Reference::SinesExact`]: the same signals evaluated directly with `sin_cos` at every sample
//!   (study C's files: their frozen results were computed this way; the two agree to 1e-14);
//! - [`Reference::Table`]: one tabulated sample per control tick (a CSV table interpolated onto the
//!   grid, or the differential-IK line of the 6-joint pass); after the last entry it holds.

use crate::signal::{JointSignals, Oscillators};
use dzlab_core::Vector;

/// `(q_d, q̇_d, q̈_d)` \[rad, rad/s, rad/s²\].
pub type RefSample<const N: usize> = (Vector<N>, Vector<N>, Vector<N>);

/// A tabulated reference: entry `k` is the sample at `t_k = k T`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTable<const N: usize> {
    /// One sample per control tick, from `k = 0`.
    pub samples: Vec<RefSample<N>>,
}

impl<const N: usize> ReferenceTable<N> {
    /// Sample `k` (the last entry for `k` beyond the table).
    #[inline]
    pub fn at(&self, k: usize) -> RefSample<N> {
        self.samples[k.min(self.samples.len() - 1)]
    }
}

/// A joint reference (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Reference<const N: usize> {
    /// Sums of sinusoids, evaluated by the rotation recurrence.
    Sines(JointSignals<N>),
    /// Sums of sinusoids, evaluated directly at each sample.
    SinesExact(JointSignals<N>),
    /// One sample per control tick.
    Table(ReferenceTable<N>),
}

impl<const N: usize> From<JointSignals<N>> for Reference<N> {
    fn from(s: JointSignals<N>) -> Self {
        Self::Sines(s)
    }
}

impl<const N: usize> Reference<N> {
    /// Sample `k` of the grid of period `T`, evaluated directly (sinusoids with `sin_cos` at
    /// `k T`): for tests and tools; a run walks the grid with a [`ReferenceCursor`].
    pub fn sample(&self, k: usize, period: f64) -> RefSample<N> {
        match self {
            Self::Sines(s) | Self::SinesExact(s) => s.eval(k as f64 * period),
            Self::Table(t) => t.at(k),
        }
    }
}

/// Walks a [`Reference`] along the control grid of period `T` (per-run state).
#[derive(Debug, Clone)]
pub struct ReferenceCursor<'a, const N: usize> {
    reference: &'a Reference<N>,
    period: f64,
    k: usize,
    oscillators: Option<Oscillators<N>>,
}

impl<'a, const N: usize> ReferenceCursor<'a, N> {
    /// Positioned at `k = 0`.
    pub fn new(reference: &'a Reference<N>, period: f64) -> Self {
        let oscillators = match reference {
            Reference::Sines(s) => Some(Oscillators::new(s, period)),
            _ => None,
        };
        Self { reference, period, k: 0, oscillators }
    }

    /// The sample at the current tick, then moves to the next one.
    #[inline(always)]
    pub fn next_sample(&mut self) -> RefSample<N> {
        let k = self.k;
        self.k += 1;
        match (self.reference, &mut self.oscillators) {
            (Reference::Sines(_), Some(o)) => {
                let s = o.eval();
                o.advance();
                s
            }
            (Reference::SinesExact(s) | Reference::Sines(s), _) => s.eval(k as f64 * self.period),
            (Reference::Table(t), _) => t.at(k),
        }
    }

    /// `q_d` at `t_k + n T` for the tick `k` last returned by [`ReferenceCursor::next_sample`]
    /// (sinusoids evaluated directly at `t_k + n T`).
    #[inline]
    pub fn ahead(&self, n: usize) -> Vector<N> {
        let k = self.k.saturating_sub(1);
        match self.reference {
            Reference::Sines(s) | Reference::SinesExact(s) => s.value(k as f64 * self.period + n as f64 * self.period),
            Reference::Table(t) => t.at(k + n).0,
        }
    }
}

/// A straight Cartesian line of the tool point, turned into joint references by
/// damped-least-squares differential IK (the 6-joint pass of seed 000, Section 4.2): rest for
/// `hold_before`, then the tool point moves `length` along `direction` with a minimum-jerk profile
/// `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` over `pass_duration`, then rests for `hold_after`; the tool keeps its
/// start orientation.
///
/// The IK integrates `q̇ = Jᵀ (J Jᵀ + λ² 1)⁻¹ [v_d + k_p e_p; k_o e_o]` (J the 6 × N tool Jacobian,
/// `e_p` the position error \[m\], `e_o = ½ Σ_i r_i × r_d,i` the orientation error) with explicit
/// Euler steps of `step` seconds; `q̈_d` is the central difference of `q̇_d` (zero at both ends).
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianLine<const N: usize> {
    /// Start configuration \[rad\].
    pub start: Vector<N>,
    /// Direction of the line in the base frame (normalised here).
    pub direction: [f64; 3],
    /// Length of the pass \[m\].
    pub length: f64,
    /// Rest before the pass \[s\].
    pub hold_before: f64,
    /// Duration of the pass \[s\].
    pub pass_duration: f64,
    /// Rest after the pass \[s\].
    pub hold_after: f64,
    /// Position gain `k_p` \[1/s\].
    pub kp: f64,
    /// Orientation gain `k_o` \[1/s\].
    pub ko: f64,
    /// Damping `λ` of the least-squares inverse.
    pub lambda: f64,
    /// IK integration step \[s\], dividing the control period.
    pub step: f64,
}

fn min_jerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) * (1.0 - s))
}

impl<const N: usize> CartesianLine<N> {
    /// The joint references on the control grid of period `control_period` \[s\] (one entry per
    /// tick up to `hold_before + pass_duration + hold_after`), and the largest distance of the IK's
    /// tool point from the desired point \[m\].
    pub fn table(
        &self,
        model: &dzlab_core::dynamics::chain::ChainModel<N>,
        control_period: f64,
    ) -> (ReferenceTable<N>, f64) {
        use dzlab_core::Matrix;
        use dzlab_core::dynamics::chain::spatial::V3;
        use dzlab_core::dynamics::chain::{self, ChainData};
        let mut d = ChainData::<N>::new();
        let mut q = self.start;
        let x0 = chain::tool_placement(model, &mut d, &q);
        let dir = V3::from(self.direction).normalize();
        let h = self.step;
        let total = self.hold_before + self.pass_duration + self.hold_after;
        let n = (total / h).round() as usize;
        let per = (control_period / h).round() as usize;
        let (kp, ko, lambda) = (self.kp, self.ko, self.lambda);
        let mut qs = Vec::with_capacity(n + 1);
        let mut dqs = Vec::with_capacity(n + 1);
        let mut max_err = 0.0f64;
        for k in 0..=n {
            let t = k as f64 * h;
            let (s, ds) = min_jerk((t - self.hold_before) / self.pass_duration);
            let p_d = x0.trans + dir * (self.length * s);
            let v_d = dir * (self.length * ds / self.pass_duration);
            let x = chain::tool_placement(model, &mut d, &q);
            let e_p = p_d - x.trans;
            max_err = max_err.max(e_p.norm());
            let e_o = (0..3).map(|i| x.rot.column(i).cross(&x0.rot.column(i))).fold(V3::zeros(), |a, b| a + b) * 0.5;
            let jac = chain::tool_jacobian(model, &mut d, &q);
            let mut twist = Vector::<6>::zeros();
            for r in 0..3 {
                twist[r] = v_d[r] + kp * e_p[r];
                twist[r + 3] = ko * e_o[r];
            }
            let jjt: Matrix<6> = jac * jac.transpose() + Matrix::<6>::identity() * (lambda * lambda);
            let dq: Vector<N> = jac.transpose() * jjt.cholesky().expect("J Jᵀ + λ² 1 is SPD").solve(&twist);
            qs.push(q);
            dqs.push(dq);
            q += dq * h;
        }
        let samples = (0..=n / per)
            .map(|k| {
                let i = k * per;
                let ddq = if i == 0 || i >= n { Vector::zeros() } else { (dqs[i + 1] - dqs[i - 1]) / (2.0 * h) };
                (qs[i], dqs[i], ddq)
            })
            .collect();
        (ReferenceTable { samples }, max_err)
    }
}

/// Natural cubic spline through `(t_i, y_i)` (strictly increasing `t`, at least 2 points): the
/// second derivatives at the knots (zero at both ends).
fn natural_spline(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Tridiagonal system for the interior second derivatives (Thomas algorithm).
    let mut c = vec![0.0; n];
    let mut r = vec![0.0; n];
    for i in 1..n - 1 {
        let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
        let a = h0 / 6.0;
        let b = (h0 + h1) / 3.0;
        let cc = h1 / 6.0;
        let rhs = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
        let den = b - a * c[i - 1];
        c[i] = cc / den;
        r[i] = (rhs - a * r[i - 1]) / den;
    }
    for i in (1..n - 1).rev() {
        m[i] = r[i] - c[i] * m[i + 1];
    }
    m
}

/// Value, first and second derivative of the spline at `x` (clamped to the knots' range).
fn spline_eval(t: &[f64], y: &[f64], m: &[f64], x: f64) -> (f64, f64, f64) {
    let n = t.len();
    let x = x.clamp(t[0], t[n - 1]);
    let i = match t.partition_point(|&ti| ti <= x) {
        0 => 0,
        p => (p - 1).min(n - 2),
    };
    let h = t[i + 1] - t[i];
    let (a, b) = ((t[i + 1] - x) / h, (x - t[i]) / h);
    let v = a * y[i] + b * y[i + 1] + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0;
    let d = (y[i + 1] - y[i]) / h - (3.0 * a * a - 1.0) / 6.0 * h * m[i] + (3.0 * b * b - 1.0) / 6.0 * h * m[i + 1];
    let dd = a * m[i] + b * m[i + 1];
    (v, d, dd)
}

impl<const N: usize> ReferenceTable<N> {
    /// Interpolates tabulated joint values onto the control grid `t_k = k T`, `k = 0 … periods`,
    /// by a natural cubic spline per joint (so `q̇_d` and `q̈_d` are the spline's derivatives,
    /// continuous). `time` is strictly increasing \[s\] and must cover `[0, periods T]`;
    /// `joints[j]` holds joint `j`'s values \[rad\] at those times (checked by the scenario layer).
    pub fn from_samples(time: &[f64], joints: &[Vec<f64>; N], control_period: f64, periods: usize) -> Self {
        Self::from_table(&ReferenceTableDyn::from_samples(time, joints, control_period, periods))
    }

    /// The same table in fixed-size samples (`table.joints()` must be `N`).
    pub fn from_table(table: &ReferenceTableDyn) -> Self {
        assert_eq!(table.joints(), N, "ReferenceTable::from_table: joint count");
        let samples = (0..table.len())
            .map(|k| {
                let (q, dq, ddq) = table.row(k);
                (Vector::from_column_slice(q), Vector::from_column_slice(dq), Vector::from_column_slice(ddq))
            })
            .collect();
        Self { samples }
    }
}

/// A tabulated reference of any joint count (the heap-sized chains'; [`ReferenceTable`] is its
/// fixed-size form): row `k` is the sample at `t_k = k T`, stored row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTableDyn {
    joints: usize,
    q: Vec<f64>,
    dq: Vec<f64>,
    ddq: Vec<f64>,
}

impl ReferenceTableDyn {
    /// Interpolates tabulated joint values onto the control grid `t_k = k T`, `k = 0 … periods`,
    /// by a natural cubic spline per joint, as [`ReferenceTable::from_samples`] (which is this
    /// table in fixed-size samples).
    pub fn from_samples(time: &[f64], joints: &[Vec<f64>], control_period: f64, periods: usize) -> Self {
        let n = joints.len();
        let ms: Vec<Vec<f64>> = joints.iter().map(|y| natural_spline(time, y)).collect();
        let size = (periods + 1) * n;
        let (mut q, mut dq, mut ddq) = (vec![0.0; size], vec![0.0; size], vec![0.0; size]);
        for k in 0..=periods {
            let x = k as f64 * control_period;
            for j in 0..n {
                (q[k * n + j], dq[k * n + j], ddq[k * n + j]) = spline_eval(time, &joints[j], &ms[j], x);
            }
        }
        Self { joints: n, q, dq, ddq }
    }

    /// Joints per sample.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Samples in the table.
    pub fn len(&self) -> usize {
        self.q.len().checked_div(self.joints).unwrap_or(0)
    }

    /// `true` when the table has no sample.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// Sample `k` (the last one for `k` beyond the table): `(q_d, q̇_d, q̈_d)` of every joint.
    #[inline]
    pub fn row(&self, k: usize) -> (&[f64], &[f64], &[f64]) {
        let n = self.joints;
        let k = k.min(self.len() - 1);
        let r = k * n..(k + 1) * n;
        (&self.q[r.clone()], &self.dq[r.clone()], &self.ddq[r])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_a_cubic_inside_and_its_derivatives() {
        // A natural spline is exact for straight lines; check a line and a smooth sine.
        let t: Vec<f64> = (0..=40).map(|i| i as f64 * 0.05).collect();
        let line: Vec<f64> = t.iter().map(|x| 0.3 + 2.0 * x).collect();
        let sine: Vec<f64> = t.iter().map(|x| x.sin()).collect();
        let tab = ReferenceTable::<2>::from_samples(&t, &[line, sine], 0.01, 200);
        for (k, (q, dq, ddq)) in tab.samples.iter().enumerate() {
            let x = k as f64 * 0.01;
            assert!((q[0] - (0.3 + 2.0 * x)).abs() < 1e-12 && (dq[0] - 2.0).abs() < 1e-12 && ddq[0].abs() < 1e-12);
            if (0.3..1.7).contains(&x) {
                assert!((q[1] - x.sin()).abs() < 1e-5, "{x}");
                assert!((dq[1] - x.cos()).abs() < 1e-3, "{x}");
                assert!((ddq[1] + x.sin()).abs() < 2e-2, "{x}");
            }
        }
    }
}
