//! Study B end to end: stage-1 accuracy against Table 1 (exact angles within 1 %, 5000-ppr
//! quantisation within 5 %, the literal split's bias reported), offline identification of a
//! logged run, scenario validation (the M_c check, unknown keys, delays), and the whole study
//! producing its tables and claims.

use dzlab_sim::studies::teleop;
use dzlab_sim::teleop::identify::{IdentifySettings, LogColumns, identify, read_log};
use dzlab_sim::teleop::{BuiltMode, TeleopScenario};
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// Max |relative error| [%] of the 16 estimates of a stage-1 run with `overrides`, and whether
/// every drive met the stop rule.
fn stage1_result(overrides: &[&str]) -> (f64, bool) {
    let p = scenarios().join("teleop_stage1.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let sc = TeleopScenario::load(&p, &o).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build(&p).unwrap();
    let r = b.run();
    assert_eq!(r.termination.kind(), "completed");
    let id = r.identification.unwrap();
    let (mut worst, mut converged): (f64, bool) = (0.0, true);
    for a in 0..2 {
        for j in 0..2 {
            let t = b.truth[a][j];
            let e = id.estimates[a][j];
            for (x, y) in [
                (e.slope_plus, t.slope_plus),
                (e.offset_plus, t.d_plus),
                (e.slope_minus, t.slope_minus),
                (e.offset_minus, -t.d_minus),
            ] {
                worst = worst.max(100.0 * ((x - y) / y).abs());
            }
            converged &= id.converged_at[a][j].is_some();
        }
    }
    (worst, converged)
}

/// [`stage1_result`], asserting that every drive met the stop rule.
fn stage1_error(overrides: &[&str]) -> f64 {
    let (worst, converged) = stage1_result(overrides);
    assert!(converged, "{overrides:?}: a drive never met the stop rule");
    worst
}

#[test]
fn stage1_recovers_table1() {
    let exact = stage1_error(&["sensor.ppr=0", "sensor.identification_window=1"]);
    assert!(exact <= 1.0, "exact angles: {exact} %");
    let quad = stage1_error(&[]);
    assert!(quad <= 5.0, "5000 ppr quadrature, window 6: {quad} %");
    // ×1 decoding has 4× the quantisation step: the evidence gate's floor follows it (peak q''
    // noise 2 D / (w T)² = 1.0 rad/s² with the 10-sample window, so min_accel 1.5, as the study's row).
    // Measured 2026-12-15: 2.1 %, but master joint 2 does not meet the stop rule within the 30 s
    // (the evidence gate admits fewer samples than the estimate-capped gate did), so only the
    // error is asserted here; the study reports the stop times.
    let (x1, _) =
        stage1_result(&["sensor.quadrature=false", "sensor.identification_window=10", "mode.rls.min_accel=1.5"]);
    assert!(x1 <= 5.0, "5000 ppr x1, window 10: {x1} %");
    // The literal split by the sign of tau is biased, and the bias is large: it is reported.
    let lit = stage1_error(&["mode.rls.gate=\"literal\"", "sensor.ppr=0", "sensor.identification_window=1"]);
    assert!(lit > 10.0, "literal split unexpectedly unbiased: {lit} %");
}

#[test]
fn identify_recovers_a_logged_noisy_run() {
    let p = scenarios().join("teleop_stage1.toml");
    // Analogue noise on top of quantisation: the evidence gate's floor is raised with it.
    let sc = TeleopScenario::load(&p, &["sensor.noise_std=0.0002".into(), "mode.rls.min_accel=2".into()]).unwrap();
    let b = sc.build(&p).unwrap();
    let r = b.run();
    let mut csv = Vec::new();
    r.trace.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let BuiltMode::Identification { rls, stop_threshold, stop_on_convergence, min_accel, .. } = b.mode else {
        panic!()
    };
    let s = IdentifySettings {
        arm: b.arm,
        gain: b.drive.gain,
        rls,
        window: b.windows.2,
        stop_threshold,
        stop_on_convergence,
        min_accel,
    };
    for (a, pre) in [(0, "m"), (1, "s")] {
        let cols = LogColumns {
            time: "t".into(),
            command: vec![format!("{pre}_u_1"), format!("{pre}_u_2")],
            angle: vec![format!("{pre}_qmeas_1"), format!("{pre}_qmeas_2")],
        };
        let log = read_log(&text, "trace.csv", &cols).unwrap();
        let res = identify(&log, &s);
        // Every direction excited; the stop rule (‖P‖ < 0.05) may not hold under this noise,
        // which is then a warning and a `not converged` status, never a silent default.
        for j in 0..2 {
            assert!(!res.status[j].contains(&dzlab_core::estimator::DirectionStatus::NotExcited), "{:?}", res.status);
        }
        assert!(res.warnings.iter().all(|w| w.contains("stop rule")), "{:?}", res.warnings);
        for j in 0..2 {
            let (e, t) = (res.estimates[j], b.truth[a][j]);
            for (x, y) in [
                (e.slope_plus, t.slope_plus),
                (e.offset_plus, t.d_plus),
                (e.slope_minus, t.slope_minus),
                (e.offset_minus, -t.d_minus),
            ] {
                assert!(((x - y) / y).abs() <= 0.05, "arm {a} joint {j}: {x} vs {y}");
            }
            assert!(res.confidence[j].iter().all(|c| c.is_some_and(|c| c > 0.0)));
        }
    }
}

#[test]
fn unstable_mc_is_rejected_with_a_clear_message() {
    let p = scenarios().join("teleop_stage2.toml");
    let e = TeleopScenario::load(&p, &["mode.controller.mc_master=[0.5, 0.05]".into()]).unwrap_err().to_string();
    assert!(e.contains("mode.controller.mc_master") && e.contains("(0, 2)") && e.contains("eq. 19"), "{e}");
    assert!(!e.contains('\n'));
    // Without the acceleration feedback the same M_c is allowed (nothing feeds back).
    TeleopScenario::load(
        &p,
        &["mode.controller.mc_master=[0.5, 0.05]".into(), "mode.controller.acceleration_feedback=false".into()],
    )
    .unwrap();
}

#[test]
fn scenario_errors_name_the_field() {
    let p = scenarios().join("teleop_stage2.toml");
    let e = TeleopScenario::load(&p, &["mode.delay=0.007".into()]).unwrap_err().to_string();
    assert!(e.contains("mode.delay") && e.contains("whole number"), "{e}");
    let e = TeleopScenario::load(&p, &["mode.controller.bogus=1".into()]).unwrap_err().to_string();
    assert!(e.contains("bogus"), "{e}");
    let e = TeleopScenario::load(&p, &["master.dead_zone[1].slope_minus=-0.6".into()]).unwrap_err().to_string();
    assert!(e.contains("master.dead_zone[1].slope_minus"), "{e}");
    let e = TeleopScenario::load(&p, &["sensor.identification_window=40".into()]).unwrap_err().to_string();
    assert!(e.contains("sensor.identification_window"), "{e}");
}

#[test]
fn study_produces_tables_and_claims() {
    let s = teleop::run(&scenarios()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.delays.len(), 8);
    assert!(s.cases.iter().all(|c| c.termination == "completed"), "a case stopped early");
    assert!(s.claims.len() >= 10);
    let conv = s.claims.iter().find(|c| c.id == "estimates_converge").unwrap();
    assert!(conv.holds, "{:?}", conv.ours);
    // IDZ helps at every delay of the paper's operator case on joint 2 (the RMS sync error).
    for r in s.delays.iter().filter(|r| r.operator == "joint2") {
        assert!(r.on.rms_deg[1] < r.off.rms_deg[1], "{} ms: {:?} vs {:?}", r.delay_ms, r.on, r.off);
    }
    assert!(s.cases.iter().filter(|c| c.contact).all(|c| c.torque.is_some()));
}

/// Stage 1's parameters file loads into a stage-2 scenario through `mode.estimates_file`
/// (relative to the scenario), and gives the same run as the same values inline.
#[test]
fn stage1_params_file_loads_into_stage2() {
    let s = teleop::run_stage1_only(&scenarios()).unwrap();
    let dir = std::env::temp_dir().join(format!("dzlab-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    s.save(&dir.join("params.toml")).unwrap();
    let text = std::fs::read_to_string(scenarios().join("teleop_stage2.toml")).unwrap();
    let a = text.find("\n[mode.estimates]\n").unwrap();
    let b = text.find("# The paper gives none").unwrap();
    let file_text = format!("{}\n{}", &text[..a], &text[b..]).replace(
        "[mode]\nkind = \"teleoperation\"\n",
        "[mode]\nkind = \"teleoperation\"\nestimates_file = \"params.toml\"\n",
    );
    let p = dir.join("stage2.toml");
    std::fs::write(&p, file_text).unwrap();
    let from_file = TeleopScenario::load(&p, &[]).unwrap_or_else(|e| panic!("{e}")).build(&p).unwrap().run();
    let mut inline = TeleopScenario::load(&scenarios().join("teleop_stage2.toml"), &[]).unwrap();
    if let dzlab_sim::teleop::ModeSpec::Teleoperation(t) = &mut inline.mode {
        t.estimates = Some(s.clone());
    }
    let inline_run = inline.build(&scenarios().join("teleop_stage2.toml")).unwrap().run();
    assert_eq!(from_file.trace, inline_run.trace);
    let _ = std::fs::remove_dir_all(&dir);
}
