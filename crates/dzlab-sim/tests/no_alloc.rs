//! The hot loop allocates nothing: `Controller::update` (PD, SMC, RASMC as built from the study
//! scenarios, in f64 and in f32), `Plant::step_at` and `Actuator::output`, each called 1000 times, perform zero heap
//! allocations. A counting global allocator wraps `System`; counts are per thread, and everything
//! runs in one test function, so nothing else is measured.

use dzlab_core::Vector;
use dzlab_core::control::{Controller, Sample};
use dzlab_sim::Scenario;
use dzlab_sim::plant::State;
use dzlab_sim::scenario::{AnyController, Built};
use std::hint::black_box;
use std::path::Path;

mod counting_alloc;
use counting_alloc::allocations_in;

const CALLS: usize = 1000;

fn build(name: &str, set: &[String]) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let file = path.display().to_string();
    Scenario::load(&path, set).unwrap_or_else(|e| panic!("{e}")).build(&file).unwrap_or_else(|e| panic!("{e}"))
}

/// The sample at tick `k` for a state that drifts along the reference (varied inputs, so every
/// branch of the laws — both signs of `s`, both sides of the dead zone — is visited).
fn sample(b: &Built, k: usize) -> Sample<2> {
    let t = k as f64 * b.sim.control_period;
    let (q_ref, dq_ref, ddq_ref) = b.reference.sample(k, b.sim.control_period);
    let wobble = Vector::<2>::new((7.0 * t).sin(), (5.0 * t).cos()) * 0.3;
    Sample { t, q: q_ref + wobble, dq: dq_ref - wobble * 2.0, q_ref, dq_ref, ddq_ref, q_ref_ahead: None }
}

/// Allocations of `CALLS` controller updates (state made before counting).
fn controller_allocations<C: Controller<2>>(b: &Built, c: &C) -> u64 {
    let mut state = c.initial_state();
    let samples: Vec<Sample<2>> = (0..CALLS).map(|k| sample(b, k)).collect();
    allocations_in(|| {
        for y in &samples {
            let u = c.update(&mut state, black_box(y));
            black_box(u);
        }
    })
}

/// The built controller of any kind, through `AnyController`'s own `Controller` dispatch (which
/// allocates nothing itself: its states are inline), so a kind added to the registry is covered.
fn controller_allocations_any(b: &Built) -> u64 {
    controller_allocations(b, &b.controller)
}

/// Allocations of `CALLS` RK4 steps, and the final state.
fn plant_allocations(b: &Built) -> (u64, State<2>) {
    let h = b.sim.control_period / b.sim.substeps as f64;
    let tau = Vector::<2>::new(20.0, -5.0);
    let mut x: State<2> = b.x0;
    let n = allocations_in(|| {
        for k in 0..CALLS {
            x = b.plant.step_at(k as f64 * h, black_box(&x), black_box(&tau), h);
        }
    });
    (n, x)
}

fn actuator_allocations(b: &Built) -> u64 {
    allocations_in(|| {
        for k in 0..CALLS {
            // Commands from −50 to +50: both branches and the dead band.
            let u = -50.0 + 100.0 * k as f64 / CALLS as f64;
            for a in &b.actuators {
                black_box(a.output(black_box(u)));
            }
        }
    })
}

/// Study C: `update` (with a reference preview) of the actor–critic (paper sizes, factorised and direct evaluation),
/// the discrete PD and the robust controller, 1000 calls each, allocate nothing.
fn study_c_allocations() {
    use dzlab_core::control::Controller;
    use dzlab_sim::Scenario;
    use dzlab_sim::scenario::{AnyBuilt, AnyController};
    fn count<C: Controller<2>>(c: &C) -> u64 {
        let mut st = c.initial_state();
        let ys: Vec<Sample<2>> = (0..CALLS)
            .map(|k| {
                let t = k as f64 * 0.01;
                let q = Vector::<2>::new(1.0 + 0.3 * (7.0 * t).sin(), 1.5 + 0.3 * (5.0 * t).cos());
                Sample {
                    t,
                    q,
                    dq: q * 0.2,
                    q_ref: q * 1.05,
                    dq_ref: q * 0.1,
                    ddq_ref: q * 0.0,
                    q_ref_ahead: Some(q * 1.05),
                }
            })
            .collect();
        allocations_in(|| {
            for y in &ys {
                black_box(c.update(&mut st, black_box(y)));
            }
        })
    }
    for (name, set) in [
        ("ac_actor_critic_small.toml", vec![]),
        (
            "ac_actor_critic_small.toml",
            vec!["controller.actor.factorised=false".to_string(), "controller.critic.factorised=false".into()],
        ),
        ("ac_pd_small.toml", vec![]),
        ("ac_robust_small.toml", vec![]),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
        let b = Scenario::load(&path, &set).unwrap_or_else(|e| panic!("{e}")).build_arm(name).unwrap();
        let AnyBuilt::TwoLinkInertial(b) = b else { panic!("{name}: a two_link_inertial plant") };
        let n = match &b.controller {
            AnyController::ActorCritic(c) => count(c.as_ref()),
            AnyController::DiscretePd(c) => count(c),
            AnyController::RobustSat(c) => count(c),
            _ => panic!("{name}: a seed-002 controller"),
        };
        assert_eq!(n, 0, "{name} {set:?}: update allocates");
    }
}

#[test]
fn hot_loop_does_not_allocate() {
    study_c_allocations();
    // Sanity check that the counter sees allocations at all.
    assert!(allocations_in(|| drop(black_box(vec![1u8; 16]))) >= 1, "counting allocator is not active");

    for name in ["ffsgr_rasmc.toml", "ffsgr_smc.toml", "ffsgr_pd.toml"] {
        let b = build(name, &[]);
        let expected = match name {
            "ffsgr_rasmc.toml" => "rasmc",
            "ffsgr_smc.toml" => "smc",
            _ => "pd",
        };
        assert_eq!(b.kind.as_str(), expected);
        assert_eq!(controller_allocations_any(&b), 0, "{name}: Controller::update allocates");
        let (n, x) = plant_allocations(&b);
        assert_eq!(n, 0, "{name}: Plant::step_at allocates");
        assert!(x.q.iter().chain(x.dq.iter()).all(|v| v.is_finite()), "{name}: plant state went non-finite");
        assert_eq!(actuator_allocations(&b), 0, "{name}: Actuator::output allocates");
        // The same controller in single precision (`dzlab-core-f32` behind the f64 loop's adapter).
        let b = build(name, &["controller.precision=\"f32\"".into()]);
        assert!(matches!(b.controller, AnyController::Single(_)), "{name}: f32 controller expected");
        assert_eq!(controller_allocations_any(&b), 0, "{name} (f32): Controller::update allocates");
    }
}
