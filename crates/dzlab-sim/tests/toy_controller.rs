//! Adding a controller to dzlab, shown in one file: a saturated PD law `u = sat(k_p e + k_d ė,
//! u_max)` (e = q_d − q per joint) implements the core's [`Controller`] trait and runs in the
//! engine on study A's 2-link arm with its dead zones (`scenarios/ffsgr_pd.toml`), beside the
//! scenario's own PD.
//!
//! Files this controller touches: **this one**. A law used from Rust needs nothing else: the
//! engine takes any `Controller` (`ArmSystem::controller`). Making it a scenario `kind` (so a
//! TOML file can name it) is three files: the kind's own file, a registry line and the regenerated
//! reference, as `scenario/controllers/saturated_p.rs` shows (CONTRIBUTING.md, "Add a controller").

use dzlab_core::Vector;
use dzlab_core::control::{Controller, Sample};
use dzlab_sim::Scenario;
use dzlab_sim::engine::arm::ArmSystem;
use dzlab_sim::engine::{self, TraceRecorder};
use dzlab_sim::scenario::AnyBuilt;

/// `u_j = sat(k_p (q_d − q)_j + k_d (q̇_d − q̇)_j, u_max)`, memoryless.
struct SaturatedPd {
    /// \[N·m/rad\]
    kp: f64,
    /// \[N·m·s/rad\]
    kd: f64,
    /// Command bound \[N·m\] > 0.
    u_max: f64,
}

impl<const N: usize> Controller<N> for SaturatedPd {
    type State = ();

    fn initial_state(&self) {}

    fn update(&self, _: &mut (), y: &Sample<N>) -> Vector<N> {
        let e = y.q_ref - y.q;
        let de = y.dq_ref - y.dq;
        (e * self.kp + de * self.kd).map(|u| u.clamp(-self.u_max, self.u_max))
    }
}

/// RMS of `qref_j − q_j` over the run, and max |u_j|, per joint.
fn rms_and_peak(t: &dzlab_sim::Trace, n: usize) -> (Vec<f64>, Vec<f64>) {
    (1..=n)
        .map(|j| {
            let (q, r, u) = (t.column(&format!("q_{j}")), t.column(&format!("qref_{j}")), t.column(&format!("u_{j}")));
            let rms = (q.iter().zip(&r).map(|(a, b)| (b - a).powi(2)).sum::<f64>() / q.len() as f64).sqrt();
            (rms, u.iter().fold(0.0f64, |m, x| m.max(x.abs())))
        })
        .unzip()
}

#[test]
fn a_controller_added_in_one_file_runs_in_the_engine() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/ffsgr_pd.toml");
    let sc = Scenario::load(std::path::Path::new(file), &["duration=5.0".into()]).unwrap();
    let AnyBuilt::TwoLink(b) = sc.build_arm(file).unwrap() else { panic!("study A's arm") };
    let own = b.run();
    let law = SaturatedPd { kp: 180.0, kd: 30.0, u_max: 150.0 };
    let system = ArmSystem {
        plant: &b.plant,
        actuators: &b.actuators,
        sensors: &b.sensors,
        controller: &law,
        reference: &b.reference,
        x0: b.x0,
        timing: b.sim.timing(),
        limits: b.sim.limits(),
    };
    let mut rec = TraceRecorder::default();
    let termination = engine::run(&system, &mut [&mut rec]);
    let trace = rec.into_trace();
    assert_eq!(termination, own.termination, "both runs complete");
    assert_eq!(trace.len(), own.trace.len());
    let (rms, peak) = rms_and_peak(&trace, 2);
    let (rms_pd, _) = rms_and_peak(&own.trace, 2);
    for j in 0..2 {
        assert!(peak[j] <= 150.0, "joint {}: max |u| = {} over u_max", j + 1, peak[j]);
        // It tracks, up to the offset gravity leaves without compensation: G(q)/k_p is at most
        // ((m1 + m2) l1 + m2 l2) g / k_p = 60 N m / 180 N m/rad = 0.33 rad on joint 1.
        assert!(
            rms[j] < 0.34,
            "joint {}: rms {} (the scenario's PD with gravity compensation: {})",
            j + 1,
            rms[j],
            rms_pd[j]
        );
    }
    eprintln!("saturated PD rms {rms:?} peak |u| {peak:?}; scenario PD rms {rms_pd:?}");
}
