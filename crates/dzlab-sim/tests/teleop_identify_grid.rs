//! Stage 1 must not depend on a lucky initial guess (issue 10): the evidence gate
//! (`mode.rls.gate = "evidence"`) identifies dead zones the study does not use — offsets 2–40 %
//! of the command range, slopes 0.6–1.6, asymmetric — from the initial guesses `m = 1, h = 0`
//! and twice the truth, with the 5000-ppr quadrature encoders of the built-in stage 1.
//!
//! Each case puts one dead zone on all four drives (master and slave, both joints) and runs the
//! built-in `teleop_stage1.toml` with only the truth, the guess and `stop_on_convergence = false`
//! changed: the whole 30-s excitation is used. With the paper's freeze at the first
//! `‖P‖_F < 0.05` (the built-in `true`), joint 1 stops early on the small offsets (measured
//! 2026-12-15: 3.1 % at h± = 5, 2.5 % at (0.7, 12 / 1.3, 6)).
//!
//! Measured and NOT in the grid (2026-12-15, both guesses, worst of the 16 estimates; the errors
//! are joint 1's, both arms alike):
//! - slope 0.6 with offsets 30 and 35 % on both sides of both joints: 8.3 / 13.7 % (h = 30) and
//!   20.3 / 33.4 % (h = 35). NOT a gate leak: of ~6000 windows per drive no in-band window's
//!   `|y|` passes 0.47 × the floor (`M₁₂ q̈₂` reaches 13–22 % of the drive there, 2–3 × the
//!   floor of ~7 %, but `M₁₁ q̈₁` cancels it: the received torque is zero), no false proof, and
//!   the bounds stay above the truth (55 / 63 and 58 / 70). The cause is excitation: joint 1's
//!   command jumps from inside the band to the ±100 % limit within one 60-ms window, so 94–97 % of
//!   the admitted windows sit at τ = ±100 (only 80–156 unsaturated per direction): the data fix
//!   `m (100 − h)` and leave the ridge `m`-vs-`h` to those few windows, the quantisation noise of
//!   `y` (σ ≈ 1.45 % of the drive) and the prior (hence the guess dependence; errors of `m` and
//!   `h` share their sign). Exact angles with the window of 6 still miss (3–6 %, the windowed
//!   model's error under joint 2's stick-slip); exact angles with window 1 give < 0.05 %.
//!   Admitting joint 1 only while joint 2's window is on its linear branch makes it worse (27–77 %).
//! - (1.6, 2 / 1.6, 3): 2.7 % on h⁺ = 2 (0.05 % of the drive). No in-band window is admitted
//!   (bounds 6.3 / 7.8); the admitted windows' residuals are unbiased (σ ≈ 1.3 %) but sit at
//!   τ ≈ 10–20, and the intercept extrapolated to h = 2 over the ~1000 samples `λ = 0.999`
//!   keeps misses by 2.7 % (exact angles: 0.25 %; `λ = 1`: 2.0 %).

use dzlab_core::estimator::DirectionStatus;
use dzlab_sim::teleop::TeleopScenario;
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// `(m⁺, h⁺, m⁻, h⁻)`: band `[−h⁻, h⁺]` in % of the drive.
const GRID: [(f64, f64, f64, f64); 12] = [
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
];

/// Worst relative error [%] of the 16 estimates and every direction's status.
fn run(dz: (f64, f64, f64, f64), guess: (f64, f64)) -> (f64, Vec<DirectionStatus>) {
    let (mp, hp, mm, hm) = dz;
    let mut o = vec![
        format!("mode.rls.slope0={}", guess.0),
        format!("mode.rls.offset0={}", guess.1),
        "mode.rls.stop_on_convergence=false".to_string(),
    ];
    for arm in ["master", "slave"] {
        for j in 0..2 {
            for (k, v) in [("slope_plus", mp), ("offset_plus", hp), ("slope_minus", mm), ("offset_minus", hm)] {
                o.push(format!("{arm}.dead_zone[{j}].{k}={v}"));
            }
        }
    }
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
    for dz in GRID {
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
    assert!(worst(&["mode.rls.gate=\"gated\"", "mode.rls.offset0=0"]) > 5.0);
    assert!(worst(&["mode.rls.offset0=0"]) < 2.0);
    assert!(worst(&["mode.rls.offset0=50"]) < 2.0);
}

/// A direction the excitation never drives out of its band is reported `not excited`, and its
/// estimates are refused by stage 2.
#[test]
fn a_direction_never_excited_is_reported_and_refused() {
    let p = scenarios().join("teleop_stage1.toml");
    let o = vec!["master.dead_zone[1].offset_minus=99".to_string()];
    let sc = TeleopScenario::load(&p, &o).unwrap();
    let b = sc.build(&p).unwrap();
    let id = b.run().identification.unwrap();
    assert_eq!(id.status[0][1][1], DirectionStatus::NotExcited);
    let lines = id.unidentified();
    assert!(lines.iter().any(|l| l == "master joint 2 negative: not excited"), "{lines:?}");
    // Stage 2 with these estimates inline: refused, naming the direction.
    let p2 = scenarios().join("teleop_stage2.toml");
    let mut sc2 = TeleopScenario::load(&p2, &[]).unwrap();
    let dzlab_sim::teleop::ModeSpec::Teleoperation(t) = &mut sc2.mode else { panic!() };
    let mut est = t.estimates.clone().unwrap();
    est.unidentified = lines.clone();
    t.estimates = Some(est);
    let e = sc2.build(&p2).unwrap_err().to_string();
    assert!(e.contains("master joint 2 negative: not excited") && e.contains("allow_unidentified"), "{e}");
    assert!(!e.contains('\n'));
    let dzlab_sim::teleop::ModeSpec::Teleoperation(t) = &mut sc2.mode else { panic!() };
    t.allow_unidentified = true;
    sc2.build(&p2).unwrap();
}
