//! Stage 1 must not depend on a lucky initial guess (issue 10): the evidence gate
//! (`estimator.gate = "evidence"`) identifies dead zones the study does not use — offsets 2–40 %
//! of the command range, slopes 0.6–1.6, asymmetric — from the initial guesses `m = 1, h = 0`
//! and twice the truth, with the 5000-ppr quadrature encoders of the built-in stage 1.
//!
//! Each case puts one dead zone on all four drives (master and slave, both joints) and runs the
//! built-in `teleop_stage1.toml` with only the truth, the guess and `stop_on_convergence = false`
//! changed: the whole 60-s excitation is used (the paper's freeze at the first `‖P‖_F < 0.05`,
//! the built-in `true`, stops some drives early: see the last item below).
//!
//! The grid holds the 12 dead zones of the first version of this test, the seven that it
//! missed or that sit at the ends of the ranges, and all 36 corners: slopes {0.6, 1.6} × offsets
//! {2, 3, 40} % per direction. Until 2026-12-22 the built-in stage 1 (received torque at the
//! window's centre, 6-sample window, forgetting 0.999, `min_accel` 1, w = 2 rad/s, 30 s) missed
//! slope 0.6 with offsets 30–35 % by 8–34 % (joint 1's drive saturated in 94–97 % of its windows,
//! and the centred torque was biased 3–6 % by joint 2's slips inside the window) and
//! (1.6, 2 / 1.6, 3) by 2.7 %. With the momentum form, no forgetting, a 10-sample window,
//! `min_accel` 0.4, w = 1.5 rad/s and 60 s (see `teleop_stage1.toml`), measured 2026-12-22 with
//! `stop_on_convergence = false`:
//! - the 19 listed: worst 0.65 %; the 36 corners: worst 1.33 % (offsets of 2–3 % with slope 0.6
//!   are the hardest: quantisation noise, exact angles give ≤ 0.03 %); 400 random dead zones
//!   (slopes U(0.6, 1.6), offsets U(2, 40), not in this test): worst 0.63 %. Both guesses give
//!   the same estimates to 4 digits (`p0 = 1e6`).
//! - with the paper's freeze at the first `‖P‖_F < 0.05` (the built-in `true`) 10 of the 36
//!   corners stop early and miss (worst 5.5 %, offsets of 2–3 % after 4–8 s of data): the
//!   freeze, not the estimator, limits them.

use dzlab_core::estimator::DirectionStatus;
use dzlab_sim::teleop::TeleopScenario;
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// `(m⁺, h⁺, m⁻, h⁻)`: band `[−h⁻, h⁺]` in % of the drive.
const GRID: [(f64, f64, f64, f64); 19] = [
    (0.6, 2.0, 1.6, 40.0),
    (1.6, 40.0, 0.6, 2.0),
    (1.2, 25.0, 0.9, 10.0),
    (1.0, 5.0, 1.0, 5.0),
    (0.8, 15.0, 1.4, 20.0),
    (1.4, 8.0, 0.7, 30.0),
    (0.9, 40.0, 1.1, 40.0),
    (1.6, 3.0, 1.6, 2.0),
    (0.7, 12.0, 1.3, 6.0),
    (1.1, 30.0, 0.8, 18.0),
    (1.5, 20.0, 0.65, 25.0),
    (1.25, 35.0, 0.75, 4.0),
    (0.6, 30.0, 0.6, 30.0),
    (0.6, 35.0, 0.6, 35.0),
    (1.6, 2.0, 1.6, 3.0),
    (0.6, 40.0, 0.6, 40.0),
    (1.6, 40.0, 1.6, 40.0),
    (1.6, 2.0, 0.6, 40.0),
    (0.6, 40.0, 1.6, 2.0),
];

/// The 36 corners: slopes {0.6, 1.6} × offsets {2, 3, 40} % in each direction.
fn corners() -> Vec<(f64, f64, f64, f64)> {
    let mut v = Vec::new();
    for mp in [0.6, 1.6] {
        for hp in [2.0, 3.0, 40.0] {
            for mm in [0.6, 1.6] {
                for hm in [2.0, 3.0, 40.0] {
                    v.push((mp, hp, mm, hm));
                }
            }
        }
    }
    v
}

/// Worst relative error [%] of the 16 estimates and every direction's status.
fn run(dz: (f64, f64, f64, f64), guess: (f64, f64)) -> (f64, Vec<DirectionStatus>) {
    run_with(dz, guess, &[])
}

fn run_with(dz: (f64, f64, f64, f64), guess: (f64, f64), extra: &[&str]) -> (f64, Vec<DirectionStatus>) {
    let (mp, hp, mm, hm) = dz;
    let mut o = vec![
        format!("estimator.slope0={}", guess.0),
        format!("estimator.offset0={}", guess.1),
        "estimator.stop_on_convergence=false".to_string(),
    ];
    for arm in ["master", "slave"] {
        for j in 0..2 {
            for (k, v) in [("slope_plus", mp), ("offset_plus", hp), ("slope_minus", mm), ("offset_minus", hm)] {
                o.push(format!("actuator.{arm}[{j}].{k}={v}"));
            }
        }
    }
    o.extend(extra.iter().map(|s| s.to_string()));
    let p = scenarios().join("teleop_stage1.toml");
    let sc = TeleopScenario::load(&p, &o).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build(&p).unwrap();
    let r = b.run();
    assert_eq!(r.termination.kind(), "completed", "{dz:?}");
    let id = r.identification.unwrap();
    let mut worst: f64 = 0.0;
    for a in 0..2 {
        for j in 0..2 {
            let e = id.estimates[a][j];
            for (x, t) in [(e.slope_plus, mp), (e.offset_plus, hp), (e.slope_minus, mm), (e.offset_minus, hm)] {
                worst = worst.max(100.0 * ((x - t) / t).abs());
            }
        }
    }
    (worst, id.status.iter().flatten().flatten().copied().collect())
}

#[test]
fn evidence_gate_identifies_a_grid_of_dead_zones_from_any_guess() {
    let mut failures = Vec::new();
    for dz in GRID.into_iter().chain(corners()) {
        let (mp, hp, mm, hm) = dz;
        for guess in [(1.0, 0.0), (2.0 * mp.max(mm), 2.0 * hp.max(hm))] {
            let (worst, status) = run(dz, guess);
            if worst > 2.0 || status.contains(&DirectionStatus::NotExcited) {
                failures.push(format!("{dz:?} from guess {guess:?}: worst error {worst:.2} %, status {status:?}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// With exact angles the momentum form of the received torque identifies slope 0.6 / offset 30 %
/// exactly, where the torque frozen at the window's centre is biased by joint 2's slips inside
/// the window (measured 2026-12-22: 0.00 % against 0.44 %; 0.58 % against 29 % at w = 2 rad/s, 30 s).
#[test]
fn the_momentum_form_removes_the_windowed_model_error() {
    let dz = (0.6, 30.0, 0.6, 30.0);
    let exact = ["sensor.ppr=0"];
    let (momentum, _) = run_with(dz, (1.0, 0.0), &exact);
    let (centred, _) = run_with(dz, (1.0, 0.0), &[exact[0], "estimator.received_torque=\"centred\""]);
    assert!(momentum < 0.05, "momentum form: {momentum} %");
    assert!(centred > 0.25, "centred form: {centred} %");
}

/// The estimate-capped gate of before (`gate = "gated"`) is what the evidence gate replaces: from
/// the guess h = 0 it admits in-band samples and is biased on Table 1 itself.
#[test]
fn the_estimate_capped_gate_depends_on_the_guess() {
    let p = scenarios().join("teleop_stage1.toml");
    let worst = |o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        let sc = TeleopScenario::load(&p, &o).unwrap();
        let b = sc.build(&p).unwrap();
        let id = b.run().identification.unwrap();
        let mut w: f64 = 0.0;
        for a in 0..2 {
            for j in 0..2 {
                let (t, e) = (b.truth[a][j], id.estimates[a][j]);
                w = w.max((100.0 * (e.offset_plus - t.d_plus) / t.d_plus).abs());
                w = w.max((100.0 * (e.offset_minus + t.d_minus) / t.d_minus).abs());
            }
        }
        w
    };
    assert!(worst(&["estimator.gate=\"gated\"", "estimator.offset0=0"]) > 5.0);
    assert!(worst(&["estimator.offset0=0"]) < 2.0);
    assert!(worst(&["estimator.offset0=50"]) < 2.0);
}

/// A direction the excitation never drives out of its band is reported `not excited`, and its
/// estimates are refused by stage 2.
#[test]
fn a_direction_never_excited_is_reported_and_refused() {
    let p = scenarios().join("teleop_stage1.toml");
    let o = vec!["actuator.master[1].offset_minus=99".to_string()];
    let sc = TeleopScenario::load(&p, &o).unwrap();
    let b = sc.build(&p).unwrap();
    let id = b.run().identification.unwrap();
    assert_eq!(id.status[0][1][1], DirectionStatus::NotExcited);
    let lines = id.unidentified();
    assert!(lines.iter().any(|l| l == "master joint 2 negative: not excited"), "{lines:?}");
    // Stage 2 with these estimates inline: refused, naming the direction.
    let p2 = scenarios().join("teleop_stage2.toml");
    let mut sc2 = TeleopScenario::load(&p2, &[]).unwrap();
    let mut est = sc2.controller.estimates.clone().unwrap();
    est.unidentified = lines.clone();
    sc2.controller.estimates = Some(est);
    let e = sc2.build(&p2).unwrap_err().to_string();
    assert!(e.contains("master joint 2 negative: not excited") && e.contains("allow_unidentified"), "{e}");
    assert!(!e.contains('\n'));
    sc2.controller.allow_unidentified = true;
    sc2.build(&p2).unwrap();
}
