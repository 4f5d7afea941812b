//! # Four runs in one loop: the batched form of [`crate::engine::run`] for Monte Carlo
//!
//! A Monte Carlo study runs the same scenario thousands of times with different numbers (dead
//! zones, payload, gains). [`run_batch`] advances [`BATCH`] such runs of the 2-link arm under
//! RASMC together, structure-of-arrays: the controller ([`RasmcBatch`]), the actuators
//! ([`ActuatorBatch`]) and the plant ([`TwoLinkPlantBatch`], the core's one RK4 on the lanes'
//! joint vector) hold every quantity as `[joint][lane]`, so one vector instruction (AVX2: four
//! `f64`) does one operation of all four runs.
//!
//! **Each lane is its single run, bit for bit.** Every lane performs the operations of the scalar
//! loop ([`crate::engine::run_in`] on an [`crate::engine::arm::ArmSystem`]) in the same order;
//! IEEE-754 `+ − × ÷ √` are exact per lane, Rust never contracts `a·b + c` into a fused
//! multiply–add, and the few functions with branches (range reduction of `sin`/`cos`, the RBF
//! layers' lattice range) take the scalar code per lane. The tests compare the two loops row by
//! row; the Monte Carlo tests compare whole studies with and without batching.
//!
//! What the lanes share (checked by [`run_batch`], which answers `None` otherwise, and the caller
//! runs the draws one by one): the timing, the reference, the disturbance signal, ideal sensors,
//! the controller's structure (layers, norms, switching; see [`RasmcBatch::new`]) and the plant's
//! `g1_form`. Per lane: every number of the arm, its friction, its actuators (dead zones,
//! saturation), the controller's gains and nominal model, the initial state and the limits.
//!
//! Termination is per lane, with the scalar loop's rules: a non-finite sample stops that lane at
//! its `t_k`, a state outside the limits (or non-finite) after a plant sub-step at that sub-step's
//! time; its observers then see no more rows while the other lanes run on. An observer's
//! [`Observer::stop`] interrupts its own lane.

use super::plant::{ActuatorBatch, BATCH, StateBatch, TwoLinkPlantBatch};
use crate::engine::{Observer, Termination, check_box, rules};
use crate::metrics::{CompletedJoint, MetricSettings, OnlineMetrics, band_row};
use crate::plant::Disturbance;
use crate::reference::ReferenceCursor;
use crate::scenario::{AnyController, Built};
use dzlab_core::Vector;
use dzlab_core::control::Controller;
use dzlab_core::control::rasmc_batch::{RasmcBatch, SampleBatch};

/// Row width of a 2-link RASMC trace: `t`, five columns per joint, four diagnostics per joint.
const WIDTH: usize = 1 + 5 * 2 + 4 * 2;

/// The batchable parts of four built scenarios.
struct Lanes<'a> {
    builts: [&'a Built; BATCH],
    controller: RasmcBatch,
    plant: TwoLinkPlantBatch,
    actuators: ActuatorBatch,
}

impl<'a> Lanes<'a> {
    /// `None` unless the four scenarios can share one batched loop (see the module docs).
    fn new(builts: [&'a Built; BATCH]) -> Option<Self> {
        let b0 = builts[0];
        let rasmc = |b: &Built| match &b.controller {
            AnyController::Rasmc(r) => Some(*r),
            _ => None,
        };
        let first = rasmc(b0)?;
        let mut ctls = [first; BATCH];
        for (l, b) in builts.iter().enumerate() {
            ctls[l] = rasmc(b)?;
            let same = b.sim.timing() == b0.sim.timing()
                && b.reference == b0.reference
                && b.plant.disturbance == b0.plant.disturbance
                && b.sensors.is_ideal();
            if !same {
                return None;
            }
        }
        // The disturbance values are computed once and shared: only the sum-of-sines form.
        if !matches!(b0.plant.disturbance, Disturbance::Sines { .. }) {
            return None;
        }
        Some(Self {
            builts,
            controller: RasmcBatch::new(&ctls)?,
            plant: TwoLinkPlantBatch::new(&builts.map(|b| &b.plant))?,
            actuators: ActuatorBatch::new(builts.map(|b| &b.actuators)),
        })
    }
}

/// Runs four 2-link RASMC scenarios together, feeding lane `l`'s rows to `observers[l]`, and
/// returns each lane's termination — the rows and terminations of four [`Built::run_observed`]
/// calls, bit for bit. `None` (nothing run, no observer called) when the four cannot share the
/// batched loop (another controller or plant kind, sensors, or shared parts that differ).
pub fn run_batch(
    builts: [&Built; BATCH],
    observers: [&mut [&mut dyn Observer]; BATCH],
) -> Option<[Termination; BATCH]> {
    let lanes = Lanes::new(builts)?;
    Some(dispatch(&lanes, observers, None, &|| false))
}

/// Runs four 2-link RASMC scenarios together as [`run_batch`] does, without rows: each lane's
/// SPEC metrics are accumulated in the loop, structure-of-arrays (`dzlab montecarlo`'s path).
/// Lane `l` gets its termination and, when it ran to its planned end, the metrics state whose
/// [`OnlineMetrics::finish_metrics`] equals, bit for bit, that of an [`OnlineMetrics`] observer
/// of its single run; a lane that stopped early gets `None` (run it on its own: its steady-state
/// window depends on where it stopped). `stop` is asked after every sample but the last; `true`
/// interrupts every lane still running there (so does the process-wide
/// [`crate::engine::interrupt`] flag, read as the scalar loop reads it). `None` as for [`run_batch`].
pub fn run_batch_metrics(
    builts: [&Built; BATCH],
    stop: &dyn Fn() -> bool,
) -> Option<[(Termination, Option<OnlineMetrics>); BATCH]> {
    let lanes = Lanes::new(builts)?;
    let b0 = builts[0];
    let mut m = BatchMetrics::new(builts.map(|b| b.metrics), b0.sim.periods as f64 * b0.sim.control_period);
    let observers: [&mut [&mut dyn Observer]; BATCH] = [&mut [], &mut [], &mut [], &mut []];
    let terms = dispatch(&lanes, observers, Some(&mut m), stop);
    let mut l = 0;
    Some(terms.map(|t| {
        let metrics = (t == Termination::Completed).then(|| m.lane(l));
        l += 1;
        (t, metrics)
    }))
}

/// The SPEC metrics of four lanes, row by row, with [`OnlineMetrics`]'s arithmetic in its order
/// (see [`CompletedJoint`]: exact for the lanes that run to the planned end). Each lane has its
/// own metric settings.
struct BatchMetrics {
    settings: [MetricSettings; BATCH],
    bands: [usize; BATCH],
    end: f64,
    /// Final steady-state window start per lane, `t_first + s (end − t_first)` with `t_first = 0`.
    ss_from: [f64; BATCH],
    /// Start of the `D̂ − D` steady-state sums per lane.
    dz_from: [f64; BATCH],
    rows: usize,
    period: f64,
    joints: [[CompletedJoint; BATCH]; 2],
    prev_u: [[f64; BATCH]; 2],
    prev_tau: [[f64; BATCH]; 2],
}

impl BatchMetrics {
    fn new(settings: [MetricSettings; BATCH], end: f64) -> Self {
        // The initial sums of `OnlineMetrics::start` (−0 where it starts from −0).
        let c = CompletedJoint {
            chat_tau: -0.0,
            sum_e2: -0.0,
            chat: -0.0,
            dz_sum: -0.0,
            dz_ss_sum: -0.0,
            ..Default::default()
        };
        Self {
            settings,
            bands: settings.map(|s| OnlineMetrics::active_bands(&s)),
            end,
            ss_from: settings.map(|s| 0.0 + s.steady_state_start * (end - 0.0)),
            dz_from: settings.map(|s| s.steady_state_start * end),
            rows: 0,
            period: 0.0,
            joints: [[c; BATCH]; 2],
            prev_u: [[0.0; BATCH]; 2],
            prev_tau: [[0.0; BATCH]; 2],
        }
    }

    /// `OnlineMetrics::row` for every lane: the sample at `t` with plant angles `q`, reference
    /// `q_ref`, command `u`, actuator output `tau` and dead-zone estimate `d_hat`.
    #[inline(always)]
    fn row(
        &mut self,
        t: f64,
        q: &[[f64; BATCH]; 2],
        q_ref: &Vector<2>,
        u: &[[f64; BATCH]; 2],
        tau: &[[f64; BATCH]; 2],
        d_hat: &[[f64; BATCH]; 2],
    ) {
        let k = self.rows;
        if k == 1 {
            self.period = t - 0.0;
        }
        for l in 0..BATCH {
            let s = &self.settings[l];
            let in_window = t >= self.ss_from[l] - 1e-12;
            let in_dz = t >= self.dz_from[l] - 1e-12;
            for j in 0..2 {
                let c = &mut self.joints[j][l];
                let e = q_ref[j] - q[j][l];
                let abs = e.abs();
                band_row(&mut c.last_bad, &mut c.ever_bad, &mut c.after_bad_t, abs, s.band, t);
                for (b, band) in c.bands.iter_mut().zip(s.bands).take(self.bands[l]) {
                    band_row(&mut b.0, &mut b.1, &mut b.2, abs, band, t);
                }
                c.sum_e2 += e * e;
                c.max_abs = f64::max(c.max_abs, abs);
                let (uu, tt) = (u[j][l], tau[j][l]);
                if k > 0 {
                    let (pu, pt) = (self.prev_u[j][l], self.prev_tau[j][l]);
                    c.energy += pu * pu * self.period;
                    c.chat += (uu - pu).abs();
                    c.chat_tau += (tt - pt).abs();
                }
                self.prev_u[j][l] = uu;
                self.prev_tau[j][l] = tt;
                if in_window && !abs.is_nan() {
                    c.ss_max = f64::max(c.ss_max, abs);
                }
                let d = d_hat[j][l] - tt;
                c.dz_sum += d * d;
                if in_dz {
                    c.dz_ss_sum += d * d;
                    c.dz_ss_n += 1;
                }
            }
        }
        self.rows += 1;
    }

    /// Lane `l`'s metrics state (for a lane that ran to the end).
    fn lane(&self, l: usize) -> OnlineMetrics {
        let joints = [self.joints[0][l], self.joints[1][l]];
        OnlineMetrics::completed(self.settings[l], self.end, self.rows, self.period, &joints, true)
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    //! [`run_lanes`] compiled for AVX2: the batched kernels inline here and run in `ymm`
    //! registers. The arithmetic, and so every bit, is that of the portable build: AVX2 rounds as
    //! SSE2 does, and no `a·b + c` is fused (no `fma` feature, and Rust never contracts).
    use super::*;

    #[target_feature(enable = "avx2")]
    fn run_lanes_avx2(
        lanes: &Lanes,
        observers: [&mut [&mut dyn Observer]; BATCH],
        metrics: Option<&mut BatchMetrics>,
        stop: &dyn Fn() -> bool,
    ) -> [Termination; BATCH] {
        run_lanes(lanes, observers, metrics, stop)
    }

    /// Callers check `is_x86_feature_detected!("avx2")` first.
    pub(super) fn run_avx2(
        lanes: &Lanes,
        observers: [&mut [&mut dyn Observer]; BATCH],
        metrics: Option<&mut BatchMetrics>,
        stop: &dyn Fn() -> bool,
    ) -> [Termination; BATCH] {
        debug_assert!(std::arch::is_x86_feature_detected!("avx2"));
        // SAFETY: the only caller, `dispatch`, has checked that the CPU supports AVX2.
        unsafe { run_lanes_avx2(lanes, observers, metrics, stop) }
    }
}

/// [`run_lanes`] in the AVX2 build where the CPU has it, else in the portable build (the same bits).
fn dispatch(
    lanes: &Lanes,
    observers: [&mut [&mut dyn Observer]; BATCH],
    metrics: Option<&mut BatchMetrics>,
    stop: &dyn Fn() -> bool,
) -> [Termination; BATCH] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return x86::run_avx2(lanes, observers, metrics, stop);
    }
    run_lanes_portable(lanes, observers, metrics, stop)
}

/// [`run_lanes`] in the portable build (SSE2, as the rest of the binary): one copy, for CPUs
/// without AVX2 (and the tests).
#[inline(never)]
fn run_lanes_portable(
    lanes: &Lanes,
    observers: [&mut [&mut dyn Observer]; BATCH],
    metrics: Option<&mut BatchMetrics>,
    stop: &dyn Fn() -> bool,
) -> [Termination; BATCH] {
    run_lanes(lanes, observers, metrics, stop)
}

/// The loop of [`crate::engine::run_in`], four lanes at a time.
#[inline(always)]
fn run_lanes(
    lanes: &Lanes,
    mut observers: [&mut [&mut dyn Observer]; BATCH],
    mut metrics: Option<&mut BatchMetrics>,
    stop: &dyn Fn() -> bool,
) -> [Termination; BATCH] {
    let b0 = lanes.builts[0];
    let timing = b0.sim.timing();
    let columns = crate::engine::arm::column_names::<2>(Controller::<2>::diagnostic_names(match &b0.controller {
        AnyController::Rasmc(r) => r,
        _ => unreachable!("Lanes::new accepts RASMC only"),
    }));
    debug_assert_eq!(columns.len(), WIDTH);
    for obs in observers.iter_mut() {
        for o in obs.iter_mut() {
            o.start(&columns, timing.periods + 1);
        }
    }
    let period = timing.control_period;
    let h = period / timing.substeps as f64;
    let limits = lanes.builts.map(|b| b.sim.limits());
    // Shared signals: the reference along the control grid, the disturbance on the half-step grid.
    let mut reference = ReferenceCursor::new(&b0.reference, period);
    let (mut dist, sign) = match &b0.plant.disturbance {
        Disturbance::Sines { signals, sign } => (crate::signal::Oscillators::new(signals, 0.5 * h), *sign),
        Disturbance::StateCos { .. } => unreachable!("Lanes::new accepts sums of sines only"),
    };
    let mut x = StateBatch::from_lanes(&lanes.builts.map(|b| b.x0));
    let mut st = lanes.controller.initial_state();
    let mut rows = [[0.0; WIDTH]; BATCH];
    let mut done: [Option<Termination>; BATCH] = core::array::from_fn(|_| None);
    for k in 0..=timing.periods {
        let t = k as f64 * period;
        let (q_ref, dq_ref, ddq_ref) = reference.next_sample();
        let y = SampleBatch { t, q: x.q, dq: x.dq, q_ref, dq_ref, ddq_ref };
        let u = lanes.controller.command(&mut st, &y);
        let tau = lanes.actuators.output(&u);
        lanes.controller.adapt(&mut st);
        // The scalar loop's `ArmSystem::sample_is_finite` (command, actuator output, diagnostics),
        // for every lane at once: `0 · v` is ±0 for finite `v` and NaN otherwise.
        let mut zero = [0.0; BATCH];
        for j in 0..2 {
            for l in 0..BATCH {
                zero[l] += 0.0 * u[j][l]
                    + 0.0 * tau[j][l]
                    + 0.0 * st.u_ideal[j][l]
                    + 0.0 * st.u_nn[j][l]
                    + 0.0 * st.d_hat[j][l]
                    + 0.0 * st.s[j][l];
            }
        }
        if let Some(m) = metrics.as_deref_mut() {
            m.row(t, &x.q, &q_ref, &u, &tau, &st.d_hat);
        }
        let stopped = k < timing.periods && (crate::engine::interrupt::due(k) || stop());
        for l in 0..BATCH {
            if done[l].is_some() {
                continue;
            }
            if !observers[l].is_empty() {
                let row = &mut rows[l];
                row[0] = t;
                for j in 0..2 {
                    row[1 + 5 * j..6 + 5 * j].copy_from_slice(&[x.q[j][l], x.dq[j][l], q_ref[j], u[j][l], tau[j][l]]);
                }
                lanes.controller.diagnostics(&st, l, &mut row[11..]);
                for o in observers[l].iter_mut() {
                    o.row(row);
                }
            }
            let state = || (vec![x.q[0][l], x.q[1][l]], vec![x.dq[0][l], x.dq[1][l]]);
            done[l] = rules::after_sample(zero[l] == 0.0, t, state).or_else(|| {
                rules::interrupted(k, timing.periods, t, || stopped || observers[l].iter().any(|o| o.stop()))
            });
        }
        if k == timing.periods || done.iter().all(Option::is_some) {
            break;
        }
        for i in 0..timing.substeps {
            lanes.plant.step_with(&mut x, &tau, h, &crate::plant::step_disturbance(&mut dist, sign));
            // `check_box` of every lane at once (false for NaN, ±∞ and values beyond the limits
            // alike); the lanes outside, if any, then one by one as the scalar loop does.
            let mut inside = [true; BATCH];
            for j in 0..2 {
                for l in 0..BATCH {
                    inside[l] &= (x.q[j][l].abs() <= limits[l].max_abs_q) & (x.dq[j][l].abs() <= limits[l].max_abs_dq);
                }
            }
            if inside.iter().all(|&i| i) {
                continue;
            }
            for l in 0..BATCH {
                if inside[l] || done[l].is_some() {
                    continue;
                }
                let (q, dq) = ([x.q[0][l], x.q[1][l]], [x.dq[0][l], x.dq[1][l]]);
                let check = check_box(&q, &dq, limits[l].max_abs_q, limits[l].max_abs_dq);
                done[l] = rules::after_substep(check, rules::substep_end(t, i, h), || (q.to_vec(), dq.to_vec()));
            }
        }
    }
    let terminations = done.map(|d| d.unwrap_or(Termination::Completed));
    for (obs, term) in observers.iter_mut().zip(&terminations) {
        for o in obs.iter_mut() {
            o.finish(term);
        }
    }
    terminations
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::TraceRecorder;
    use crate::scenario::{AnyBuilt, Scenario};

    /// Study A's RASMC scenario with `sets` applied, built.
    fn built(sets: &[&str]) -> Built {
        let text = crate::builtin::get("scenarios/ffsgr_rasmc.toml").expect("built in");
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let sc = Scenario::from_toml_str(text, "ffsgr_rasmc.toml", &sets).expect("valid scenario");
        match sc.build_arm("ffsgr_rasmc.toml").expect("builds") {
            AnyBuilt::TwoLink(b) => b,
            _ => unreachable!("a 2-link scenario"),
        }
    }

    /// Runs four scenarios batched (the AVX2 build where the CPU has it, and the portable build)
    /// and one by one: the same rows (bit for bit) and terminations.
    fn compare(lanes: [Built; BATCH]) -> [Termination; BATCH] {
        let builts = [&lanes[0], &lanes[1], &lanes[2], &lanes[3]];
        let mut recs: [TraceRecorder; BATCH] = Default::default();
        let [r0, r1, r2, r3] = &mut recs;
        let terms = run_batch(builts, [&mut [r0 as &mut dyn Observer], &mut [r1], &mut [r2], &mut [r3]])
            .expect("these four share the batched loop");
        let mut portable: [TraceRecorder; BATCH] = Default::default();
        let [p0, p1, p2, p3] = &mut portable;
        let portable_terms = run_lanes_portable(
            &Lanes::new(builts).expect("shared"),
            [&mut [p0 as &mut dyn Observer], &mut [p1], &mut [p2], &mut [p3]],
            None,
            &|| false,
        );
        assert_eq!(portable_terms, terms);
        for (rec, port) in recs.iter().zip(portable) {
            let (a, b) = (rec.clone().into_trace(), port.into_trace());
            assert_eq!(a.len(), b.len());
            for k in 0..a.len() {
                assert!(a.row(k).iter().zip(b.row(k)).all(|(x, y)| x.to_bits() == y.to_bits()), "row {k}");
            }
        }
        for (l, (b, rec)) in lanes.iter().zip(recs).enumerate() {
            let single = b.run();
            let batched = rec.into_trace();
            assert_eq!(terms[l], single.termination, "lane {l}");
            assert_eq!(batched.names(), single.trace.names());
            assert_eq!(batched.len(), single.trace.len(), "lane {l}: rows");
            for k in 0..batched.len() {
                let (a, s) = (batched.row(k), single.trace.row(k));
                for c in 0..a.len() {
                    assert_eq!(a[c].to_bits(), s[c].to_bits(), "lane {l}, row {k}, column {}", batched.names()[c]);
                }
            }
        }
        terms
    }

    /// Four draws of the Monte Carlo study of BENCHMARKS.md (dead-zone breakpoints and slopes,
    /// payload) plus different gains and initial states: every row equals the single run's.
    #[test]
    fn four_draws_equal_their_single_runs_bit_for_bit() {
        let lanes = [
            built(&["duration=3.0"]),
            built(&[
                "duration=3.0",
                "actuator[0].dead_zone.d_plus=16.1",
                "actuator[1].dead_zone.d_minus=-11.2",
                "actuator[0].dead_zone.slope_plus=0.73",
                "plant.m2=2.55",
            ]),
            built(&[
                "duration=3.0",
                "actuator[1].dead_zone.d_plus=9.4",
                "actuator[0].dead_zone.slope_minus=1.27",
                "plant.m2=1.45",
                "controller.sliding.kg=[25.0, 35.0]",
                "initial.q=[0.2, -0.1]",
            ]),
            built(&[
                "duration=3.0",
                "controller.estimator.k1=0.001",
                "controller.estimator.w_c0=5.0",
                "friction.coulomb=[0.5, 0.1]",
                "controller.nominal.plant.m2=2.5",
            ]),
        ];
        let terms = compare(lanes);
        assert!(terms.iter().all(|t| *t == Termination::Completed));
    }

    /// A lane that diverges stops at its own sub-step (the others run to the end), and one with a
    /// second sub-step per period: still the single runs' rows and terminations.
    #[test]
    fn a_diverging_lane_stops_alone() {
        let lanes = [
            built(&["duration=2.0", "timing.plant_step=0.0005"]),
            built(&["duration=2.0", "timing.plant_step=0.0005", "limits.max_abs_q=0.5"]),
            built(&["duration=2.0", "timing.plant_step=0.0005", "plant.m2=2.4"]),
            built(&["duration=2.0", "timing.plant_step=0.0005", "limits.max_abs_dq=0.8"]),
        ];
        let terms = compare(lanes);
        assert_eq!(terms[0], Termination::Completed);
        assert!(matches!(terms[1], Termination::Diverged { .. }), "{:?}", terms[1]);
        assert!(matches!(terms[3], Termination::Diverged { .. }), "{:?}", terms[3]);
    }

    /// The metrics accumulated in the loop equal an `OnlineMetrics` observer of each single run
    /// (every field, bit for bit: their `Debug` forms print shortest round-trip floats), for
    /// lanes that ran to the end; a lane that stopped early gets none. With several bands, a
    /// lane that leaves the bands late, and RASMC's dead-zone sums.
    #[test]
    fn metrics_in_the_loop_equal_the_online_observer() {
        let lanes = [
            built(&["duration=3.0"]),
            built(&["duration=3.0", "metrics.bands=[0.3, 0.1, 0.01]", "plant.m2=2.6"]),
            built(&["duration=3.0", "limits.max_abs_q=0.5"]),
            built(&["duration=3.0", "metrics.steady_state_start=0.25", "actuator[0].dead_zone.d_plus=16.5"]),
        ];
        let out = run_batch_metrics([&lanes[0], &lanes[1], &lanes[2], &lanes[3]], &|| false).expect("shared");
        for (l, (b, (term, m))) in lanes.iter().zip(out).enumerate() {
            let mut online = OnlineMetrics::with_end(2, b.metrics, b.sim.periods as f64 * b.sim.control_period);
            let single = b.run_observed(&mut [&mut online]);
            assert_eq!(term, single, "lane {l}");
            match m {
                None => assert_ne!(single, Termination::Completed, "lane {l}"),
                Some(m) => {
                    let (a, s) =
                        (m.finish_metrics("x", "rasmc", term.kind()), online.finish_metrics("x", "rasmc", term.kind()));
                    assert_eq!(format!("{a:?}"), format!("{s:?}"), "lane {l}");
                }
            }
        }
        // An interrupt stops every lane still running, at the same sample.
        let calls = std::cell::Cell::new(0);
        let stop = || {
            calls.set(calls.get() + 1);
            calls.get() > 100
        };
        let out = run_batch_metrics([&lanes[0], &lanes[1], &lanes[0], &lanes[1]], &stop).expect("shared");
        for (t, m) in &out {
            assert_eq!(*t, Termination::Interrupted { t: 0.1 });
            assert!(m.is_none());
        }
    }

    /// Lanes that cannot share the loop: another controller, another timing or reference.
    #[test]
    fn lanes_that_differ_in_shared_parts_are_refused() {
        let base = built(&["duration=0.1"]);
        for other in [
            built(&["duration=0.2"]),
            built(&["duration=0.1", "reference[0].sines[0].amplitude=1.5"]),
            built(&["duration=0.1", "disturbance[0].sines[0].amplitude=0.4"]),
            built(&["duration=0.1", "controller.estimator.width=90.0"]),
            built(&["duration=0.1", "sensor.ppr=5000"]),
        ] {
            let mut none: [Vec<&mut dyn Observer>; BATCH] = Default::default();
            let [a, b, c, d] = &mut none;
            assert!(run_batch([&base, &base, &base, &other], [a, b, c, d]).is_none());
        }
    }
}
