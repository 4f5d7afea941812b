//! Times the parts of one actor–critic step (development aid).
use dzlab_core::estimator::{CentreLayout, GaussianLayer, WidthConvention};
use std::hint::black_box;
use std::time::Instant;
/// Best of 200 batches of 100 calls: the cost without interference from other processes.
fn time(name: &str, mut f: impl FnMut()) {
    for _ in 0..2000 {
        f();
    }
    let mut best = f64::INFINITY;
    for _ in 0..200 {
        let t = Instant::now();
        for _ in 0..100 {
            f();
        }
        best = best.min(t.elapsed().as_secs_f64() / 100.0);
    }
    println!("{name:<30} {:8.3} us (best batch)", best * 1e6);
}
fn main() {
    let a = GaussianLayer::new(12, 4096, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
    let g = a.clone().with_factorisation(false);
    let z: Vec<f64> = (0..12).map(|i| 0.1 * i as f64 - 0.5).collect();
    let (mut s, mut w, mut out) = (vec![0.0; 4096], vec![0.0; 2 * 4096], [0.0; 2]);
    println!("kernel {:?}", a.kernel());
    time("corner eval", || a.eval(black_box(&z), &mut s));
    time("direct eval", || g.eval(black_box(&z), &mut s));
    let (mut s2, mut s3, mut w3) = (vec![0.0; 4096], vec![0.1; 4096], vec![0.0; 6 * 4096]);
    time("fused eval+fwd+upd (actor)", || {
        let upd = dzlab_core::estimator::gaussian::FusedUpdate {
            offset: 2 * 4096,
            s_old: &s3,
            gain: 1e-4,
            err: &[1e-3, 2e-3],
        };
        g.eval_forward_update(black_box(&z), &mut s2, &mut w3, 0, &mut out, Some(upd));
    });
    s3.copy_from_slice(&s2);
    time("forward 2x4096", || a.forward(black_box(&w), &s, &mut out));
    time("update 2x4096", || a.update(&mut w, black_box(&s), 1e-4, &[1e-3, 2e-3]));
    let table: Vec<f64> = (0..4096 * 12).map(|i| (i % 7) as f64).collect();
    time("read 4096x12 centres (384 KiB)", || {
        let mut acc = [0.0f64; 8];
        for ch in black_box(&table).chunks_exact(8) {
            for j in 0..8 {
                acc[j] += ch[j];
            }
        }
        black_box(acc);
    });
    let xs: Vec<f64> = (0..4096).map(|i| -(i as f64) * 0.003).collect();
    let mut ys = vec![0.0; 4096];
    time("4096 exp_vec (portable)", || {
        for (y, x) in ys.iter_mut().zip(black_box(&xs)) {
            *y = dzlab_core::estimator::gaussian::exp_vec(*x);
        }
        black_box(&ys);
    });
    let mut fac = a.new_factors();
    time("corner factors eval", || a.eval_factors(black_box(&z), &mut fac));
    time("forward_factors 2x4096", || a.forward_factors(black_box(&w), &fac, &mut out));
    time("update_factors 2x4096", || a.update_factors(&mut w, black_box(&fac), 1e-4, &[1e-3, 2e-3]));
    time("update_factors then forward", || {
        a.update_factors(&mut w, black_box(&fac), 1e-4, &[1e-3, 2e-3]);
        a.forward_factors(black_box(&w), &fac, &mut out);
    });
    let mut w6 = vec![0.0; 6 * 4096];
    let mut kk = 0usize;
    time("3-slot fwd k, upd k+1", || {
        kk += 1;
        let (f0, u0) = (kk % 3 * 8192, (kk + 1) % 3 * 8192);
        a.forward_factors(black_box(&w6[f0..f0 + 8192]), &fac, &mut out);
        a.update_factors(&mut w6[u0..u0 + 8192], black_box(&fac), 1e-4, &[1e-3, 2e-3]);
    });
    time("3-slot fused fwd k + upd k+1", || {
        kk += 1;
        let (f0, u0) = (kk % 3 * 8192, (kk + 1) % 3 * 8192);
        a.forward_update_factors(&mut w6, f0, black_box(&fac), &mut out, u0, &fac, 1e-4, &[1e-3, 2e-3]);
    });
    let m = dzlab_core::dynamics::TwoLinkInertial::seed002();
    let p = dzlab_core::Vector::<2>::new(0.3, 0.4);
    time("m_tau", || {
        black_box(dzlab_core::dynamics::discrete::m_tau(&m, black_box(&p), &p, 0.01));
    });
    let sc = |set: &[&str]| {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ac_actor_critic_small.toml");
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        match dzlab_sim::Scenario::load(&p, &set).unwrap().build_arm("x").unwrap() {
            dzlab_sim::scenario::AnyBuilt::TwoLinkInertial(b) => match b.controller {
                dzlab_sim::scenario::AnyController::ActorCritic(c) => *c,
                _ => unreachable!(),
            },
            _ => unreachable!(),
        }
    };
    use dzlab_core::control::Controller;
    for (name, set) in [
        ("ac step corners", vec![]),
        ("ac step corners, base W^k", vec!["controller.learning.actor_base=\"current\""]),
        ("ac step general", vec!["controller.actor.factorised=false", "controller.critic.factorised=false"]),
    ] {
        let c = sc(&set);
        let mut st = c.initial_state();
        let mut k = 0usize;
        time(name, || {
            k += 1;
            let t = k as f64 * 0.01;
            let q = dzlab_core::Vector::<2>::new(0.8 + 0.3 * (3.0 * t).sin(), 1.2);
            let y = dzlab_core::control::Sample {
                t,
                q,
                dq: q * 0.5,
                q_ref: q * 1.1,
                dq_ref: q * 0.1,
                ddq_ref: q * 0.0,
                q_ref_ahead: None,
            };
            black_box(c.update(&mut st, &y));
        });
    }
}
