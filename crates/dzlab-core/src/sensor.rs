//! # Sensors: encoder quantisation, differentiation of sampled angles, delay line
//!
//! Seed 001 measures joint angles with 5000-ppr incremental encoders at 200 Hz and obtains
//! velocities and accelerations from them (SPEC: "accelerations come from differentiated encoder
//! angles"). Everything here runs once per control sample and allocates nothing.
//!
//! - [`Encoder`]: `q_meas = Δ · floor(q / Δ)`, `Δ = 2π / (ppr · (4 if quadrature else 1))`.
//! - [`Differentiator`]: keeps the last `2w + 1` measured angles and applied commands of `N`
//!   joints (period `T`, window `w` samples) and gives
//!   - **backward** (causal) estimates for control at the newest sample `k`:
//!     `q̇ ≈ (q_k − q_{k−w}) / (w T)`, `q̈ ≈ (q_k − 2 q_{k−w} + q_{k−2w}) / (w T)²`;
//!   - **centred, time-aligned** estimates for identification, at the sample `k − w`:
//!     `q̇ ≈ (q_k − q_{k−2w}) / (2 w T)`, `q̈ ≈ (q_k − 2 q_{k−w} + q_{k−2w}) / (w T)²`, with the
//!     command that produced them. The second difference is exactly the average of `q̈(t)` over
//!     `[t_{k−2w}, t_k]` with the triangular (Peano) kernel `(w T − |t − t_{k−w}|) / (w T)²`; the
//!     command held over sample interval `i` (`i = 0 … 2w−1` from `t_{k−2w}`) therefore enters
//!     with the weight `(2 min(i, 2w−1−i) + 1) / (2 w²)` (weights sum to 1). The aligned command
//!     `τ̄` is that weighted mean, so that `y = M q̈ + C q̇ ≈ D(τ̄)` holds exactly whenever every
//!     command in the window lies on one linear branch of the dead zone; the window's command
//!     range (`min`, `max`) is returned for the gate to check that.
//! - [`DelayLine`]: a fixed-capacity FIFO that returns the value pushed exactly `d` samples ago.
//! - [`JointSensors`]: the measurement stage of an arm in the loop (encoder → velocity → delay):
//!   what the controller sees of the plant's state `(q, q̇)` at each sample.
use crate::Real;

use crate::Vector;
#[cfg(feature = "alloc")]
use alloc::vec::Vec;

/// Incremental encoder: quantises an angle to whole counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// Counts per revolution after decoding (`ppr`, or `4 ppr` with quadrature decoding), ≥ 1.
    /// `0` means an ideal (exact) sensor.
    pub counts_per_rev: u32,
}

impl Encoder {
    /// Exact angles.
    pub const EXACT: Self = Self { counts_per_rev: 0 };

    /// An encoder of `ppr` pulses per revolution, ×4 with quadrature decoding.
    pub const fn new(ppr: u32, quadrature: bool) -> Self {
        Self { counts_per_rev: if quadrature { 4 * ppr } else { ppr } }
    }

    /// Resolution `Δ` \[rad\] (0 for an exact sensor).
    pub fn resolution(&self) -> Real {
        if self.counts_per_rev == 0 { 0.0 } else { crate::math::consts::TAU / self.counts_per_rev as Real }
    }

    /// Measured angle `Δ floor(q / Δ)` \[rad\].
    #[inline]
    pub fn measure(&self, q: Real) -> Real {
        if self.counts_per_rev == 0 {
            q
        } else {
            let d = self.resolution();
            d * crate::math::floor(q / d)
        }
    }
}

/// Largest window `w` a [`Differentiator`] accepts (it stores `2w + 1` samples).
pub const MAX_WINDOW: usize = 31;
const CAP: usize = 2 * MAX_WINDOW + 1;

/// Angle and command history of `N` joints for finite-difference estimates (see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Differentiator<const N: usize> {
    /// Sample period `T` \[s\], > 0.
    pub period: Real,
    /// Window `w` \[samples\], `1 ..= MAX_WINDOW`.
    pub window: usize,
    q: [Vector<N>; CAP],
    u: [Vector<N>; CAP],
    head: usize,
    filled: usize,
}

/// Centred, time-aligned estimates (identification).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aligned<const N: usize> {
    /// Index of the aligned sample (`k − w`), counting pushes from 0.
    pub lag: usize,
    /// Angle at the aligned sample \[rad\].
    pub q: Vector<N>,
    /// Centred velocity \[rad/s\].
    pub dq: Vector<N>,
    /// Centred acceleration \[rad/s²\].
    pub ddq: Vector<N>,
    /// Kernel-weighted command `τ̄` of the window (command unit).
    pub u: Vector<N>,
    /// Smallest command of the window, per joint.
    pub u_min: Vector<N>,
    /// Largest command of the window, per joint.
    pub u_max: Vector<N>,
}

impl<const N: usize> Differentiator<N> {
    /// Empty history. Panics (at construction only) if `window` is outside `1..=MAX_WINDOW` or
    /// `period` is not positive; scenario validation checks both first.
    pub fn new(period: Real, window: usize) -> Self {
        assert!((1..=MAX_WINDOW).contains(&window) && period > 0.0, "bad differentiator settings");
        Self { period, window, q: [Vector::zeros(); CAP], u: [Vector::zeros(); CAP], head: 0, filled: 0 }
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.filled = 0;
        self.head = 0;
    }

    /// Records the measured angle `q_k` of a new sample.
    #[inline]
    pub fn push_angle(&mut self, q: Vector<N>) {
        self.head = (self.head + 1) % CAP;
        self.q[self.head] = q;
        self.u[self.head] = Vector::zeros();
        self.filled = (self.filled + 1).min(CAP);
    }

    /// Records the command `u_k` applied (held) from the newest sample on.
    #[inline]
    pub fn set_command(&mut self, u: Vector<N>) {
        self.u[self.head] = u;
    }

    #[inline(always)]
    fn back(&self, i: usize) -> usize {
        (self.head + CAP - i) % CAP
    }

    /// Angle `i` of the aligned window, `i = 0 … 2w` from the oldest (`q_{k−2w+i}`); meaningful
    /// once [`aligned`](Self::aligned) returns `Some`.
    #[inline]
    pub fn window_angle(&self, i: usize) -> Vector<N> {
        debug_assert!(i <= 2 * self.window);
        self.q[self.back(2 * self.window - i)]
    }

    /// Backward (causal) `(q̇, q̈)` at the newest sample; zeros until `2w + 1` angles are in.
    #[inline]
    pub fn backward(&self) -> (Vector<N>, Vector<N>) {
        let w = self.window;
        if self.filled < 2 * w + 1 {
            if self.filled > w {
                let dq = backward_rate(self.q[self.head], self.q[self.back(w)], w as Real * self.period);
                return (dq, Vector::zeros());
            }
            return (Vector::zeros(), Vector::zeros());
        }
        let (q0, q1, q2) = (self.q[self.head], self.q[self.back(w)], self.q[self.back(2 * w)]);
        let wt = w as Real * self.period;
        (backward_rate(q0, q1, wt), (q0 - q1 * 2.0 + q2) / (wt * wt))
    }

    /// Centred estimates at sample `k − w` with the aligned command, once `2w + 1` angles and the
    /// commands of the `2w` intervals between them are in (the command of the newest sample is
    /// not needed: it acts after `t_k`).
    #[inline]
    pub fn aligned(&self, pushes: usize) -> Option<Aligned<N>> {
        let w = self.window;
        if self.filled < 2 * w + 1 {
            return None;
        }
        let (q0, q1, q2) = (self.q[self.head], self.q[self.back(w)], self.q[self.back(2 * w)]);
        let wt = w as Real * self.period;
        let mut ub = Vector::<N>::zeros();
        let mut umin = Vector::<N>::from_element(Real::INFINITY);
        let mut umax = Vector::<N>::from_element(Real::NEG_INFINITY);
        let norm = 1.0 / (2.0 * (w * w) as Real);
        for i in 0..2 * w {
            // Interval i from t_{k−2w}: its command was set at sample k−2w+i.
            let u = self.u[self.back(2 * w - i)];
            let weight = (2 * i.min(2 * w - 1 - i) + 1) as Real * norm;
            ub += u * weight;
            umin = umin.inf(&u);
            umax = umax.sup(&u);
        }
        Some(Aligned {
            lag: pushes.saturating_sub(1 + w),
            q: q1,
            dq: (q0 - q2) / (2.0 * wt),
            ddq: (q0 - q1 * 2.0 + q2) / (wt * wt),
            u: ub,
            u_min: umin,
            u_max: umax,
        })
    }
}

/// The backward difference `(q_k − q_{k−w}) / (w T)` of angles (one joint, or every joint of a
/// vector), `wt = w T` \[s\]: the velocity estimate of [`Differentiator::backward`] and of
/// [`JointSensorsDyn`].
#[inline(always)]
fn backward_rate<V: core::ops::Sub<Output = V> + core::ops::Div<Real, Output = V>>(q_new: V, q_old: V, wt: Real) -> V {
    (q_new - q_old) / wt
}

/// Largest delay a [`DelayLine`] of capacity `CAPACITY` holds is `CAPACITY − 1` samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayLine<T: Copy, const CAPACITY: usize> {
    buf: [T; CAPACITY],
    head: usize,
    delay: usize,
}

impl<T: Copy, const CAPACITY: usize> DelayLine<T, CAPACITY> {
    /// A line delaying by `delay` samples, pre-filled with `initial` (what the receiver sees
    /// before the first sample arrives). `None` if `delay ≥ CAPACITY`.
    pub fn new(delay: usize, initial: T) -> Option<Self> {
        (delay < CAPACITY).then_some(Self { buf: [initial; CAPACITY], head: 0, delay })
    }

    /// Delay \[samples\].
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// Sends `x` (sample `k`) and returns what arrives now: the value sent at sample `k − d`
    /// (the initial value for `k < d`).
    #[inline]
    pub fn push(&mut self, x: T) -> T {
        self.head = (self.head + 1) % CAPACITY;
        self.buf[self.head] = x;
        self.buf[(self.head + CAPACITY - self.delay) % CAPACITY]
    }
}

/// Largest measurement delay of [`JointSensors`] \[samples\].
pub const MAX_SENSOR_DELAY: usize = 63;

/// Where the measured velocity comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VelocitySource {
    /// The plant's velocity at the sample (a tachometer, or an ideal sensor).
    Exact,
    /// The backward difference of the measured angles over `window` samples,
    /// `(q_k − q_{k−w}) / (w T)` ([`Differentiator::backward`]; zero until `w + 1` angles are in).
    BackwardDifference {
        /// Window `w` \[samples\], `1 ..= MAX_WINDOW`.
        window: usize,
    },
}

/// The measurement stage of an `N`-joint arm, the same on every joint: each sample the angles go
/// through the [`Encoder`], the velocities come from [`VelocitySource`], and the pair reaches the
/// controller `delay` samples later (before the first measurement arrives, the controller sees the
/// measurement of the initial state: the arm at rest before `t = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSensors {
    /// Angle quantisation.
    pub encoder: Encoder,
    /// Velocity source.
    pub velocity: VelocitySource,
    /// Delay \[samples\], `0 ..= MAX_SENSOR_DELAY`.
    pub delay: usize,
}

/// Per-run state of [`JointSensors`].
#[derive(Debug, Clone, Copy)]
pub struct JointSensorsState<const N: usize> {
    diff: Option<Differentiator<N>>,
    line: DelayLine<(Vector<N>, Vector<N>), { MAX_SENSOR_DELAY + 1 }>,
}

impl JointSensors {
    /// Exact angles and velocities, no delay: the controller sees the plant's state.
    pub const IDEAL: Self = Self { encoder: Encoder::EXACT, velocity: VelocitySource::Exact, delay: 0 };

    /// `true` for [`JointSensors::IDEAL`] (the loop then skips the stage).
    pub fn is_ideal(&self) -> bool {
        *self == Self::IDEAL
    }

    /// Validated settings.
    pub fn new(encoder: Encoder, velocity: VelocitySource, delay: usize) -> Result<Self, crate::ParamError> {
        if let VelocitySource::BackwardDifference { window } = velocity
            && !(1..=MAX_WINDOW).contains(&window)
        {
            return Err(crate::ParamError { field: "velocity_window", value: window as Real, allowed: "1 ..= 31" });
        }
        if delay > MAX_SENSOR_DELAY {
            return Err(crate::ParamError { field: "delay_samples", value: delay as Real, allowed: "0 ..= 63" });
        }
        Ok(Self { encoder, velocity, delay })
    }

    /// The state at the start of a run with sample period `period` \[s\] and initial state
    /// `(q0, dq0)`.
    pub fn initial_state<const N: usize>(&self, period: Real, q0: &Vector<N>, dq0: &Vector<N>) -> JointSensorsState<N> {
        let diff = match self.velocity {
            VelocitySource::Exact => None,
            VelocitySource::BackwardDifference { window } => Some(Differentiator::new(period, window)),
        };
        let q_m = q0.map(|q| self.encoder.measure(q));
        let dq_m = if diff.is_some() { Vector::zeros() } else { *dq0 };
        let line = DelayLine::new(self.delay, (q_m, dq_m)).expect("delay validated by JointSensors::new");
        JointSensorsState { diff, line }
    }

    /// What the controller sees at this sample of the plant state `(q, q̇)`: `(q_meas, q̇_meas)`.
    #[inline]
    pub fn measure<const N: usize>(
        &self,
        st: &mut JointSensorsState<N>,
        q: &Vector<N>,
        dq: &Vector<N>,
    ) -> (Vector<N>, Vector<N>) {
        let q_m = q.map(|x| self.encoder.measure(x));
        let dq_m = match &mut st.diff {
            None => *dq,
            Some(d) => {
                d.push_angle(q_m);
                d.backward().0
            }
        };
        st.line.push((q_m, dq_m))
    }
}

/// [`JointSensors`] for an arm of any joint count (heap-sized, `alloc`): the same stage, encoder
/// → velocity → delay, on `n` joints held in `Vec`s sized once by [`JointSensorsDyn::new`]; for
/// `n = N` it gives [`JointSensors::measure`]'s values bit for bit. [`Self::measure`] allocates
/// nothing.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone)]
pub struct JointSensorsDyn {
    sensors: JointSensors,
    n: usize,
    wt: Real,
    /// Measured angles of the last `2w + 1` samples, `CAP` rows of `n` (backward differences).
    angles: Vec<Real>,
    angle_head: usize,
    filled: usize,
    /// `(q_meas, q̇_meas)` of the last `delay + 1` samples, rows of `2n`.
    line: Vec<Real>,
    line_head: usize,
}

#[cfg(feature = "alloc")]
impl JointSensorsDyn {
    /// The state at the start of a run of `n = q0.len()` joints, sample period `period` \[s\],
    /// initial state `(q0, dq0)` (as [`JointSensors::initial_state`]).
    pub fn new(sensors: JointSensors, period: Real, q0: &[Real], dq0: &[Real]) -> Self {
        let n = q0.len();
        assert_eq!(dq0.len(), n, "JointSensorsDyn: q0 and dq0 of different lengths");
        let window = match sensors.velocity {
            VelocitySource::Exact => 0,
            VelocitySource::BackwardDifference { window } => {
                assert!((1..=MAX_WINDOW).contains(&window) && period > 0.0, "bad differentiator settings");
                window
            }
        };
        let rows = sensors.delay + 1;
        let mut line = alloc::vec![0.0; rows * 2 * n];
        for row in line.chunks_exact_mut(2 * n) {
            for j in 0..n {
                row[j] = sensors.encoder.measure(q0[j]);
                row[n + j] = if window > 0 { 0.0 } else { dq0[j] };
            }
        }
        Self {
            sensors,
            n,
            wt: window as Real * period,
            angles: alloc::vec![0.0; if window > 0 { CAP * n } else { 0 }],
            angle_head: 0,
            filled: 0,
            line,
            line_head: 0,
        }
    }

    /// What the controller sees at this sample of the plant state `(q, q̇)`, written into
    /// `(q_out, dq_out)`.
    #[inline]
    pub fn measure(&mut self, q: &[Real], dq: &[Real], q_out: &mut [Real], dq_out: &mut [Real]) {
        let n = self.n;
        let rows = self.line.len() / (2 * n).max(1);
        self.line_head = (self.line_head + 1) % rows;
        let head = self.line_head * 2 * n;
        if let VelocitySource::BackwardDifference { window } = self.sensors.velocity {
            // As Differentiator::push_angle then backward().0.
            self.angle_head = (self.angle_head + 1) % CAP;
            self.filled = (self.filled + 1).min(CAP);
            let now = self.angle_head * n;
            let old = ((self.angle_head + CAP - window) % CAP) * n;
            for j in 0..n {
                let q_m = self.sensors.encoder.measure(q[j]);
                self.angles[now + j] = q_m;
                self.line[head + j] = q_m;
                self.line[head + n + j] =
                    if self.filled > window { backward_rate(q_m, self.angles[old + j], self.wt) } else { 0.0 };
            }
        } else {
            for j in 0..n {
                self.line[head + j] = self.sensors.encoder.measure(q[j]);
                self.line[head + n + j] = dq[j];
            }
        }
        // As DelayLine::push: what was sent `delay` samples ago arrives now.
        let seen = ((self.line_head + rows - self.sensors.delay) % rows) * 2 * n;
        q_out.copy_from_slice(&self.line[seen..seen + n]);
        dq_out.copy_from_slice(&self.line[seen + n..seen + 2 * n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_delays_by_exactly_d_samples() {
        for d in 0..8 {
            let mut line = DelayLine::<i64, 8>::new(d, -1).unwrap();
            for k in 0..40i64 {
                let got = line.push(k);
                let want = if k >= d as i64 { k - d as i64 } else { -1 };
                assert_eq!(got, want, "d = {d}, k = {k}");
            }
        }
        assert!(DelayLine::<Real, 4>::new(4, 0.0).is_none());
    }

    #[test]
    fn encoder_quantises_to_counts() {
        let e = Encoder::new(5000, false);
        let d = e.resolution();
        assert!((d - crate::math::consts::TAU / 5000.0).abs() < 1e-15);
        assert_eq!(e.measure(2.5 * d), 2.0 * d);
        assert_eq!(e.measure(-0.5 * d), -d);
        assert_eq!(Encoder::new(5000, true).counts_per_rev, 20000);
        assert_eq!(Encoder::EXACT.measure(0.123), 0.123);
    }

    #[test]
    fn differences_are_exact_on_a_parabola() {
        // q(t) = 1 + 2t + 3t²: centred and backward differences of any window are exact.
        let t_s = 0.005;
        for w in [1usize, 3, 7] {
            let mut d = Differentiator::<1>::new(t_s, w);
            for k in 0..=2 * w + 5 {
                let t = k as Real * t_s;
                d.push_angle(Vector::<1>::new(1.0 + 2.0 * t + 3.0 * t * t));
                d.set_command(Vector::<1>::new(k as Real));
                if let Some(a) = d.aligned(k + 1) {
                    let ta = a.lag as Real * t_s;
                    assert!((a.dq[0] - (2.0 + 6.0 * ta)).abs() < 1e-9, "w {w}");
                    assert!((a.ddq[0] - 6.0).abs() < 1e-6, "w {w}");
                    // Commands k−2w … k−1 weighted symmetrically about k−w−1/2.
                    assert!((a.u[0] - (k as Real - w as Real - 0.5)).abs() < 1e-12, "w {w}: {}", a.u[0]);
                    assert_eq!((a.u_min[0], a.u_max[0]), ((k - 2 * w) as Real, (k - 1) as Real));
                    let (v, acc) = d.backward();
                    assert!((acc[0] - 6.0).abs() < 1e-6);
                    assert!((v[0] - (2.0 + 3.0 * (2.0 * t - w as Real * t_s))).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn joint_sensors_quantise_differentiate_and_delay() {
        let s =
            JointSensors::new(Encoder::new(100, false), VelocitySource::BackwardDifference { window: 1 }, 2).unwrap();
        let (t, q0, dq0) = (0.01, Vector::<1>::new(0.0), Vector::<1>::new(0.0));
        let mut st = s.initial_state(t, &q0, &dq0);
        let d = Encoder::new(100, false).resolution();
        let mut seen = [(0.0, 0.0); 6];
        for (k, slot) in seen.iter_mut().enumerate() {
            let q = Vector::<1>::new(k as Real * 0.1);
            let (qm, dqm) = s.measure(&mut st, &q, &Vector::<1>::new(10.0));
            *slot = (qm[0], dqm[0]);
        }
        // Two samples of delay: the initial measurement twice, then sample k - 2.
        assert_eq!(seen[0], (0.0, 0.0));
        assert_eq!(seen[1], (0.0, 0.0));
        let meas = |k: usize| d * libm::floor(k as Real * 0.1 / d);
        assert_eq!(seen[2].0, meas(0));
        assert_eq!(seen[4].0, meas(2));
        assert_eq!(seen[4].1, (meas(2) - meas(1)) / t);
        assert!(JointSensors::IDEAL.is_ideal() && !s.is_ideal());
        assert!(JointSensors::new(Encoder::EXACT, VelocitySource::Exact, 64).is_err());
        assert!(JointSensors::new(Encoder::EXACT, VelocitySource::BackwardDifference { window: 0 }, 0).is_err());
    }

    #[cfg(feature = "alloc")]
    #[test]
    fn heap_sized_sensors_equal_the_fixed_size_ones() {
        for (ppr, velocity, delay) in [
            (0, VelocitySource::Exact, 0),
            (500, VelocitySource::Exact, 2),
            (1000, VelocitySource::BackwardDifference { window: 1 }, 0),
            (5000, VelocitySource::BackwardDifference { window: 3 }, 5),
        ] {
            let s = JointSensors::new(Encoder::new(ppr, true), velocity, delay).unwrap();
            let (q0, dq0) = (Vector::<3>::new(0.1, -0.2, 0.3), Vector::<3>::new(1.0, 2.0, -3.0));
            let mut fixed = s.initial_state(0.002, &q0, &dq0);
            let mut heap = JointSensorsDyn::new(s, 0.002, q0.as_slice(), dq0.as_slice());
            let (mut qh, mut dqh) = ([0.0; 3], [0.0; 3]);
            for k in 0..40 {
                let t = k as Real * 0.002;
                let q = Vector::<3>::new(libm::sin(3.0 * t), libm::cos(2.0 * t) - 1.0, 0.3 + t);
                let dq = Vector::<3>::new(3.0 * libm::cos(3.0 * t), -2.0 * libm::sin(2.0 * t), 1.0);
                let (qf, dqf) = s.measure(&mut fixed, &q, &dq);
                heap.measure(q.as_slice(), dq.as_slice(), &mut qh, &mut dqh);
                assert_eq!((qf.as_slice(), dqf.as_slice()), (&qh[..], &dqh[..]), "{ppr} {velocity:?} {delay}, k = {k}");
            }
        }
    }
}
