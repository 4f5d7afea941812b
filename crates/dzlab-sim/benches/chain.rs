//! Criterion benches of the chain algorithms and of a closed loop on a 7-DOF chain.
//!
//! - `rnea_{6,7}dof`, `aba_{6,7}dof`, `crba_{6,7}dof`: one call on the MH-24-class (6) and
//!   iiwa14-class (7) arms of `models/`, cycling through 64 random states;
//! - `rnea_7dof_heap`, `aba_7dof_heap`, `crba_7dof_heap`: the same 7-DOF calls on the heap-sized
//!   model (`chain::heap`, `ChainModelDyn::from_fixed`): the cost of runtime-sized storage;
//! - `rnea_50dof_heap`, `aba_50dof_heap`, `crba_50dof_heap`: the 50-joint DH snake of
//!   `models/snake50_dh.toml` (the heap-sized path of `scenarios/snake50_pd.toml`);
//! - `smc_step_7dof`, `smc_step_7dof_heap`, `smc_step_50dof_heap`: one sliding-mode controller
//!   update (eqs. 27–31: CRBA, Coriolis matrix and gravity of the nominal model, the law): the
//!   fixed-size `Smc` and the heap-sized `SmcDyn` on the 7-DOF arm (the same bits), and `SmcDyn` on
//!   the 50-joint snake (the controller of `scenarios/snake50_smc.toml`);
//! - `pd_loop_7dof_20s_1khz`: 20 s at 1 kHz of PD with gravity compensation (RNEA) on the 7-DOF
//!   arm, one RK4 step (4 ABA) per control period, through `simulator::simulate` (trace recorded).
//!   `benches/pinocchio_bench.py` runs the same loop against Pinocchio from Python.
//!
//! Run with `cargo bench -p dzlab-sim --bench chain`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_core::Vector;
use dzlab_core::actuator::Actuator;
use dzlab_core::control::{
    Controller, NominalModel, Pd, Sample, SlidingModeLaw, SlidingSurface, Smc, SmcDyn, SmcDynWork, Switching,
    SwitchingSign,
};
use dzlab_core::dynamics::chain::{self, ChainData, ChainDataDyn, ChainModel, ChainModelDyn, heap};
use dzlab_sim::plant::{Plant, State};
use dzlab_sim::signal::{JointSignals, Sine, SumOfSines};
use dzlab_sim::simulator::{SimConfig, simulate};
use dzlab_sim::urdf::{ChainDescription, DhSpec};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

/// Armature of the 7-DOF arm in the closed loop (the same as in the Pinocchio fixtures).
pub const IIWA_ARMATURE: [f64; 7] = [0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01];

fn load<const N: usize>(file: &str) -> ChainModel<N> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models").join(file);
    ChainDescription::from_urdf_file(&p).unwrap_or_else(|e| panic!("{e}")).model().unwrap_or_else(|e| panic!("{e}"))
}

/// Deterministic pseudo-random states in [−1, 1] (xorshift).
fn states<const N: usize>() -> Vec<(Vector<N>, Vector<N>, Vector<N>)> {
    states_dyn(N)
        .into_iter()
        .map(|(q, v, a)| (Vector::from_column_slice(&q), Vector::from_column_slice(&v), Vector::from_column_slice(&a)))
        .collect()
}

/// The same states, `n` joints, as `Vec`s (for `n = N` the values of [`states`]).
fn states_dyn(n: usize) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..64)
        .map(|_| {
            let q: Vec<f64> = (0..n).map(|_| 3.0 * r()).collect();
            let v: Vec<f64> = (0..n).map(|_| 2.0 * r()).collect();
            let a: Vec<f64> = (0..n).map(|_| 5.0 * r()).collect();
            (q, v, a)
        })
        .collect()
}

/// RNEA, ABA and CRBA on a heap-sized model, named `{name}_heap`.
fn algorithms_heap(c: &mut Criterion, m: &ChainModelDyn, name: &str) {
    let xs = states_dyn(m.dof());
    let mut d = ChainDataDyn::new(m.dof());
    let mut tau = vec![0.0; m.dof()];
    let mut k = 0usize;
    c.bench_function(&format!("rnea_{name}_heap"), |b| {
        b.iter(|| {
            let (q, v, a) = &xs[k & 63];
            k += 1;
            black_box(heap::rnea(m, &mut d, black_box(q), black_box(v), black_box(a))[0]);
        })
    });
    c.bench_function(&format!("aba_{name}_heap"), |b| {
        b.iter(|| {
            let (q, v, a) = &xs[k & 63];
            k += 1;
            for (t, a) in tau.iter_mut().zip(a) {
                *t = a * 10.0;
            }
            black_box(heap::aba(m, &mut d, black_box(q), black_box(v), black_box(&tau))[0]);
        })
    });
    c.bench_function(&format!("crba_{name}_heap"), |b| {
        b.iter(|| {
            let (q, _, _) = &xs[k & 63];
            k += 1;
            black_box(heap::crba(m, &mut d, black_box(q))[(0, 0)]);
        })
    });
}

fn algorithms<const N: usize>(c: &mut Criterion, file: &str) {
    let m: ChainModel<N> = load(file);
    let xs = states::<N>();
    let mut d = ChainData::<N>::new();
    let mut k = 0usize;
    c.bench_function(&format!("rnea_{N}dof"), |b| {
        b.iter(|| {
            let (q, v, a) = &xs[k & 63];
            k += 1;
            black_box(*chain::rnea(&m, &mut d, black_box(q), black_box(v), black_box(a)));
        })
    });
    c.bench_function(&format!("aba_{N}dof"), |b| {
        b.iter(|| {
            let (q, v, a) = &xs[k & 63];
            k += 1;
            black_box(*chain::aba(&m, &mut d, black_box(q), black_box(v), black_box(&(a * 10.0))));
        })
    });
    c.bench_function(&format!("crba_{N}dof"), |b| {
        b.iter(|| {
            let (q, _, _) = &xs[k & 63];
            k += 1;
            black_box(chain::crba(&m, &mut d, black_box(q))[(0, 0)]);
        })
    });
}

/// One SMC update, fixed-size (7 joints) and heap-sized (7 and 50 joints), cycling through the
/// states as references around the measured state.
fn smc_step(c: &mut Criterion, snake: &ChainModelDyn) {
    let mut m: ChainModel<7> = load("iiwa14_class.urdf");
    m.armature = IIWA_ARMATURE;
    let gains = |n: usize| (vec![10.0; n], vec![5.0; n], vec![0.5; n]);
    let law = SlidingModeLaw {
        surface: SlidingSurface { c: Vector::<7>::repeat(10.0) },
        kg: Vector::<7>::repeat(5.0),
        ks: Vector::<7>::repeat(0.5),
        switching: Switching::BoundaryLayer(Vector::<7>::repeat(0.05)),
        sign: SwitchingSign::Plus,
        nominal: NominalModel { model: m, friction: dzlab_core::actuator::Friction::NONE },
    };
    let smc = Smc { law };
    let xs = states::<7>();
    let mut st = smc.initial_state();
    let mut k = 0usize;
    c.bench_function("smc_step_7dof", |b| {
        b.iter(|| {
            let (q, v, a) = &xs[k & 63];
            k += 1;
            let y = Sample { t: 0.0, q: *q, dq: *v, q_ref: q * 0.9, dq_ref: v * 0.9, ddq_ref: *a, q_ref_ahead: None };
            black_box(smc.update(&mut st, black_box(&y)));
        })
    });
    for (name, model) in [("7dof", ChainModelDyn::from_fixed(&m)), ("50dof", snake.clone())] {
        let n = model.dof();
        let smc = SmcDyn::new(gains(n), Some(vec![0.05; n]), SwitchingSign::Plus, model, (vec![0.0; n], vec![0.0; n]))
            .unwrap();
        let xs = states_dyn(n);
        let refs: Vec<(Vec<f64>, Vec<f64>)> = xs
            .iter()
            .map(|(q, v, _)| (q.iter().map(|x| 0.9 * x).collect(), v.iter().map(|x| 0.9 * x).collect()))
            .collect();
        let mut w = SmcDynWork::new(n);
        let (mut u, mut s) = (vec![0.0; n], vec![0.0; n]);
        c.bench_function(&format!("smc_step_{name}_heap"), |b| {
            b.iter(|| {
                let i = k & 63;
                k += 1;
                let ((q, v, a), (qr, vr)) = (&xs[i], &refs[i]);
                smc.update_into(&mut w, (black_box(q), black_box(v)), (qr, vr, a), &mut u, &mut s);
                black_box(u[0]);
            })
        });
    }
}

/// The 7-DOF PD closed loop of the bench (also used by `pinocchio_bench.py`, which mirrors it).
pub fn pd_loop_setup() -> (ChainModel<7>, Pd<7, ChainModel<7>>, dzlab_sim::reference::Reference<7>, SimConfig, State<7>)
{
    let mut m: ChainModel<7> = load("iiwa14_class.urdf");
    m.armature = IIWA_ARMATURE;
    let kp = Vector::<7>::from_column_slice(&[300.0, 300.0, 150.0, 150.0, 50.0, 30.0, 10.0]);
    let kd = Vector::<7>::from_column_slice(&[30.0, 30.0, 15.0, 15.0, 5.0, 3.0, 1.0]);
    let pd = Pd::new(kp, kd, Some(m)).unwrap();
    let reference = dzlab_sim::reference::Reference::Sines(JointSignals(core::array::from_fn(|j| SumOfSines {
        offset: 0.2,
        terms: vec![Sine { amplitude: 0.5, omega: 1.0 + 0.1 * j as f64, phase: 0.0 }],
    })));
    let cfg = SimConfig { control_period: 1e-3, substeps: 1, periods: 20_000, max_abs_q: 1e3, max_abs_dq: 1e3 };
    (m, pd, reference, cfg, State { q: Vector::zeros(), dq: Vector::zeros() })
}

fn pd_loop(c: &mut Criterion) {
    let (m, pd, reference, cfg, x0) = pd_loop_setup();
    let plant = Plant::with_load_disturbance(m, dzlab_core::actuator::Friction::NONE, JointSignals::zero());
    let act = [Actuator::IDEAL; 7];
    let out = simulate(&cfg, &plant, &act, &pd, &reference, x0);
    assert_eq!(out.termination.kind(), "completed");
    c.bench_function("pd_loop_7dof_20s_1khz", |b| {
        b.iter(|| black_box(simulate(&cfg, &plant, &act, &pd, &reference, x0).trace.len()))
    });
}

fn benches(c: &mut Criterion) {
    algorithms::<6>(c, "mh24_class.urdf");
    algorithms::<7>(c, "iiwa14_class.urdf");
    algorithms_heap(c, &ChainModelDyn::from_fixed(&load::<7>("iiwa14_class.urdf")), "7dof");
    let snake = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/snake50_dh.toml");
    let text = std::fs::read_to_string(&snake).unwrap();
    let m =
        DhSpec::from_toml_str(&text, "snake50_dh.toml").and_then(|d| d.model_dyn()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.dof(), 50);
    algorithms_heap(c, &m, "50dof");
    smc_step(c, &m);
    pd_loop(c);
}

fn config() -> Criterion {
    Criterion::default().sample_size(20).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3))
}

criterion_group! {
    name = chain_benches;
    config = config();
    targets = benches
}
criterion_main!(chain_benches);
