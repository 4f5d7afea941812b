//! Criterion benches of the simulator's hot parts and of whole study-A runs.
//!
//! - `rk4_step_2link`: one `Plant::step_at` of the 2-link arm (friction + disturbance inside);
//! - `rasmc_controller_step`, `pd_controller_step`: one `Controller::update`, along a recorded
//!   closed-loop trajectory;
//! - `rasmc_20s_1khz`, `pd_20s_1khz`, `smc_20s_1khz`: one whole `Built::run()` of the study
//!   scenario (20 s, 1 kHz control, RK4), trace recording included.
//!
//! Run with `cargo bench -p dzlab-sim --bench sim`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_core::Vector;
use dzlab_core::control::{Controller, Sample};
use dzlab_sim::Scenario;
use dzlab_sim::plant::State;
use dzlab_sim::scenario::{AnyController, Built};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn build(name: &str) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let file = path.display().to_string();
    Scenario::load(&path, &[]).unwrap_or_else(|e| panic!("{e}")).build(&file).unwrap_or_else(|e| panic!("{e}"))
}

/// The controller's samples along the scenario's own closed-loop run.
fn recorded_samples(b: &Built) -> Vec<Sample<2>> {
    let out = b.run();
    let tr = &out.trace;
    let idx = |n: &str| tr.index(n).unwrap_or_else(|| panic!("no column {n}"));
    let (it, iq, idq) = (idx("t"), [idx("q_1"), idx("q_2")], [idx("dq_1"), idx("dq_2")]);
    (0..tr.len())
        .map(|k| {
            let r = tr.row(k);
            let t = r[it];
            let (q_ref, dq_ref, ddq_ref) = b.reference.sample(k, b.sim.control_period);
            Sample {
                t,
                q: Vector::<2>::new(r[iq[0]], r[iq[1]]),
                dq: Vector::<2>::new(r[idq[0]], r[idq[1]]),
                q_ref,
                dq_ref,
                ddq_ref,
                q_ref_ahead: None,
            }
        })
        .collect()
}

/// One `update` per iteration, walking the recorded samples in order with the controller state
/// carried along (reset to the initial state at the start of each pass).
fn bench_controller<C: Controller<2>>(c: &mut Criterion, id: &str, ctrl: &C, samples: &[Sample<2>]) {
    let init = ctrl.initial_state();
    let mut state = init.clone();
    let mut k = 0;
    c.bench_function(id, |bch| {
        bch.iter(|| {
            if k == samples.len() {
                k = 0;
                state = init.clone();
            }
            let u = ctrl.update(&mut state, black_box(&samples[k]));
            k += 1;
            black_box(u)
        })
    });
}

fn controller_steps(c: &mut Criterion) {
    for (name, id) in [("ffsgr_rasmc.toml", "rasmc_controller_step"), ("ffsgr_pd.toml", "pd_controller_step")] {
        let b = build(name);
        let samples = recorded_samples(&b);
        match &b.controller {
            AnyController::Pd(k) => bench_controller(c, id, k, &samples),
            AnyController::Rasmc(k) => bench_controller(c, id, k, &samples),
            _ => unreachable!("{name} is a pd or rasmc scenario"),
        }
    }
}

fn plant_step(c: &mut Criterion) {
    let b = build("ffsgr_rasmc.toml");
    let h = b.sim.control_period / b.sim.substeps as f64;
    let x = State { q: Vector::<2>::new(0.3, 0.9), dq: Vector::<2>::new(1.2, -0.4) };
    let tau = Vector::<2>::new(40.0, 12.0);
    c.bench_function("rk4_step_2link", |bch| {
        bch.iter(|| b.plant.step_at(black_box(1.234), black_box(&x), black_box(&tau), black_box(h)))
    });
}

fn whole_runs(c: &mut Criterion) {
    for (name, id) in
        [("ffsgr_rasmc.toml", "rasmc_20s_1khz"), ("ffsgr_pd.toml", "pd_20s_1khz"), ("ffsgr_smc.toml", "smc_20s_1khz")]
    {
        let b = build(name);
        let check = b.run();
        assert_eq!(check.termination.kind(), "completed", "{name}");
        assert_eq!(check.trace.len(), b.sim.periods + 1, "{name}");
        c.bench_function(id, |bch| bch.iter(|| black_box(black_box(&b).run())));
    }
}

fn config() -> Criterion {
    Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1))
}

criterion_group! {
    name = benches;
    config = config();
    targets = plant_step, controller_steps, whole_runs
}
criterion_main!(benches);
