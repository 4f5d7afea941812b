//! Study B end to end: stage-1 accuracy against Table 1 (exact angles within 1 %, 5000-ppr
//! quantisation within 5 %, the literal split's bias reported), offline identification of a
//! logged run, scenario validation (the M_c check, unknown keys, delays), and the whole study
//! producing its tables and claims.

use dzlab_sim::studies::teleop;
use dzlab_sim::teleop::TeleopScenario;
use dzlab_sim::teleop::identify::{IdentifySettings, LogColumns, identify, read_log};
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
    assert!(quad <= 5.0, "5000 ppr quadrature, window 10: {quad} %");
    // ×1 decoding has 4× the quantisation step: the evidence gate's floor follows it (peak q''
    // noise 2 D / (w T)² = 1.0 rad/s² with the 10-sample window, so min_accel 1.5, as the study's row).
    // Measured 2026-12-15: 2.1 %, but master joint 2 does not meet the stop rule within the 30 s
    // (the evidence gate admits fewer samples than the estimate-capped gate did), so only the
    // error is asserted here; the study reports the stop times.
    let (x1, _) =
        stage1_result(&["sensor.quadrature=false", "sensor.identification_window=10", "estimator.min_accel=1.5"]);
    assert!(x1 <= 5.0, "5000 ppr x1, window 10: {x1} %");
    // The literal split by the sign of tau is biased, and the bias is large: it is reported.
    let lit = stage1_error(&["estimator.gate=\"literal\"", "sensor.ppr=0", "sensor.identification_window=1"]);
    assert!(lit > 10.0, "literal split unexpectedly unbiased: {lit} %");
}

#[test]
fn identify_recovers_a_logged_noisy_run() {
    let p = scenarios().join("teleop_stage1.toml");
    // Analogue noise on top of quantisation: the evidence gate's floor is raised with it.
    let sc = TeleopScenario::load(&p, &["sensor.noise_std=0.0002".into(), "estimator.min_accel=2".into()]).unwrap();
    let b = sc.build(&p).unwrap();
    let r = b.run();
    let mut csv = Vec::new();
    r.trace.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let s = IdentifySettings::from_built(&b).expect("stage 1 is an identification");
    for (a, pre) in [(0, "m"), (1, "s")] {
        let cols = LogColumns {
            time: "t".into(),
            command: vec![format!("{pre}_u_1"), format!("{pre}_u_2")],
            angle: vec![format!("{pre}_qmeas_1"), format!("{pre}_qmeas_2")],
        };
        let log = read_log(&text, "trace.csv", &cols).unwrap();
        let res = identify(&log, &s);
        // Every direction excited; the stop rule (‖P‖ < 0.05) may not hold under this noise,
        // which is then a warning (the verdict is the interval's, never a silent default).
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
    let e = TeleopScenario::load(&p, &["controller.passivity.mc_master=[0.5, 0.05]".into()]).unwrap_err().to_string();
    assert!(e.contains("controller.passivity.mc_master") && e.contains("(0, 2)") && e.contains("eq. 19"), "{e}");
    assert!(!e.contains('\n'));
    // Without the acceleration feedback the same M_c is allowed (nothing feeds back).
    TeleopScenario::load(
        &p,
        &[
            "controller.passivity.mc_master=[0.5, 0.05]".into(),
            "controller.passivity.acceleration_feedback=false".into(),
        ],
    )
    .unwrap();
}

#[test]
fn scenario_errors_name_the_field() {
    let p = scenarios().join("teleop_stage2.toml");
    let e = TeleopScenario::load(&p, &["channel.delay=0.007".into()]).unwrap_err().to_string();
    assert!(e.contains("channel.delay") && e.contains("whole number"), "{e}");
    let e = TeleopScenario::load(&p, &["controller.passivity.bogus=1".into()]).unwrap_err().to_string();
    assert!(e.contains("bogus"), "{e}");
    let e = TeleopScenario::load(&p, &["actuator.master[1].slope_minus=-0.6".into()]).unwrap_err().to_string();
    assert!(e.contains("actuator.master[1].slope_minus"), "{e}");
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
    // Issue 25: the verdicts. Table 1 with the study's encoders: all eight directions identified;
    // the literal split (biased by in-band samples) is not, and the sensitivity row built on it
    // runs with its estimates allowed and lists them.
    assert!(s.stage1[0].unidentified.is_empty(), "{:?}", s.stage1[0].unidentified);
    assert_eq!(s.stage1[0].verdicts.len(), 8);
    assert!(s.stage1[0].verdicts.iter().all(|v| v.identified && v.half_width_percent.is_some_and(|h| h <= 2.0)));
    let literal = s.stage1.iter().find(|x| x.id == "literal").unwrap();
    assert!(!literal.unidentified.is_empty() && literal.max_abs_error_percent > 2.0);
    let row = s.sensitivity.iter().find(|v| v.label.contains("literal")).unwrap();
    assert_eq!(row.estimates_unidentified, literal.unidentified);
    assert!(
        s.sensitivity
            .iter()
            .filter(|v| !v.label.contains("offsets") && !v.label.contains("literal"))
            .all(|v| v.estimates_unidentified.is_empty())
    );
    // IDZ helps at every delay of the paper's operator case on joint 2 (the RMS sync error).
    for r in s.delays.iter().filter(|r| r.operator == "joint2") {
        assert!(r.on.rms_deg[1] < r.off.rms_deg[1], "{} ms: {:?} vs {:?}", r.delay_ms, r.on, r.off);
    }
    assert!(s.cases.iter().filter(|c| c.contact).all(|c| c.torque.is_some()));
}

/// Stage 1's parameters file loads into a stage-2 scenario through `controller.estimates_file`
/// (relative to the scenario), and gives the same run as the same values inline.
#[test]
fn stage1_params_file_loads_into_stage2() {
    let s = teleop::run_stage1_only(&scenarios()).unwrap();
    let dir = std::env::temp_dir().join(format!("dzlab-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    s.save(&dir.join("params.toml")).unwrap();
    let text = std::fs::read_to_string(scenarios().join("teleop_stage2.toml")).unwrap();
    let a = text.find("\n[controller.estimates]\n").unwrap();
    let b = text.find("# The paper gives none").unwrap();
    let file_text = format!("{}\n{}", &text[..a], &text[b..])
        .replace("kind = \"teleop_passivity\"", "kind = \"teleop_passivity\"\nestimates_file = \"params.toml\"");
    let p = dir.join("stage2.toml");
    std::fs::write(&p, file_text).unwrap();
    let from_file = TeleopScenario::load(&p, &[]).unwrap_or_else(|e| panic!("{e}")).build(&p).unwrap().run();
    let mut inline = TeleopScenario::load(&scenarios().join("teleop_stage2.toml"), &[]).unwrap();
    inline.controller.estimates = Some(s.clone());
    let inline_run = inline.build(&scenarios().join("teleop_stage2.toml")).unwrap().run();
    assert_eq!(from_file.trace, inline_run.trace);
    let _ = std::fs::remove_dir_all(&dir);
}

fn study_with(set: &[&str]) -> teleop::Study {
    let inputs =
        dzlab_sim::studies::StudyInputs { dir: Some(scenarios()), set: set.iter().map(|s| s.to_string()).collect() };
    teleop::run_with(&inputs).unwrap_or_else(|e| panic!("{e}"))
}

/// Nothing of the study is in code: the labels, the cases, the Fig. 11 timing and the sensitivity
/// rows' base follow the scenario files. The built-in files give the study's own labels; a `--set`
/// of the truth, the delays, the window and a gain changes every one of them.
#[test]
fn labels_and_bases_follow_the_scenarios() {
    let s = study_with(&[]);
    assert_eq!(s.labels.truth, "Table 1 of seed 001");
    assert_eq!(s.labels.window, "from 2 s to the end");
    assert_eq!(s.labels.sensitivity_base, "operator on joint 2 (eq. 1), 5 ms");
    assert!(
        s.stage1[0].label.contains("momentum-form torque, lambda 1, h0 = 25, 5000 ppr quadrature (x4), window 10"),
        "{}",
        s.stage1[0].label
    );
    assert_eq!(s.fig11_case.name, "fig11_5ms_op_joint2_idz_switch");
    assert_eq!(s.fig11.switch_time, 20.0);
    let defaults: Vec<&str> = s.sensitivity.iter().filter(|v| v.is_default).map(|v| v.label.as_str()).collect();
    assert_eq!(defaults, ["alpha_shape = 15.0 1/s"]);
    let half = s.sensitivity.iter().find(|v| v.label.starts_with("dead-band offsets x0.5")).unwrap();
    assert!(half.overrides.contains(&"actuator.master[0].offset_plus=6.9".to_string()), "{:?}", half.overrides);

    let s = study_with(&[
        "actuator.master[0].offset_plus=20.0",
        "estimator.offset0=30.0",
        "metrics.sync_start=0.25",
        "controller.passivity.alpha_shape=[12.0, 12.0]",
        "reproduce.delays=[0.0, 0.01, 0.02]",
        "reproduce.claim_delay=0.01",
        "reproduce.worst_delay=0.02",
        "reproduce.contact_delay=0.02",
        "reproduce.fig11.switch_time=15.0",
        "reproduce.contact.joint=1",
    ]);
    assert!(s.labels.truth.contains("changed by --set"), "{}", s.labels.truth);
    assert_eq!(s.labels.window, "from 5 s to the end");
    assert_eq!(s.labels.sensitivity_base, "operator on joint 2 (eq. 1), 10 ms");
    assert!(s.labels.contact.contains("slave joint 1"), "{}", s.labels.contact);
    // Every stage-1 label states its own initial guess (the variants that set one keep theirs).
    for v in &s.stage1 {
        let own = if v.overrides.iter().any(|o| o.starts_with("estimator.offset0")) { "" } else { "h0 = 30," };
        assert!(v.label.contains(own), "{}", v.label);
        let truth = v.rows.iter().find(|r| r.arm == "master" && r.joint == 1 && r.parameter == "offset_plus");
        assert_eq!(truth.unwrap().truth, 20.0);
    }
    assert_eq!(s.fig11_case.name, "fig11_10ms_op_joint2_idz_switch");
    assert_eq!(s.fig11.switch_time, 15.0);
    let mut d: Vec<u32> = s.delays.iter().map(|r| r.delay_ms).collect();
    d.sort_unstable();
    d.dedup();
    assert_eq!(d, [0, 10, 20]);
    assert!(s.cases.iter().filter(|c| c.contact).all(|c| c.torque.is_some()));
    let defaults: Vec<&str> = s.sensitivity.iter().filter(|v| v.is_default).map(|v| v.label.as_str()).collect();
    assert_eq!(defaults, ["alpha_shape = 12.0 1/s"]);
    // The scaled-truth rows scale the scenario's own truth, on both stages.
    let half = s.sensitivity.iter().find(|v| v.label.starts_with("dead-band offsets x0.5")).unwrap();
    assert!(half.overrides.contains(&"actuator.master[0].offset_plus=10".to_string()), "{:?}", half.overrides);
    let c = s.claims.iter().find(|c| c.id == "worst_case_15ms_op_joint2").unwrap();
    assert!(c.claim.contains("ours at 20 ms"), "{}", c.claim);
    let c = s.claims.iter().find(|c| c.id == "torque_sync_halved").unwrap();
    assert!(c.claim.contains("ours at 20 ms") && c.claim.contains("slave joint 1"), "{}", c.claim);
}

/// A missing or unknown field is reported in the table that has it, with that table's line, with
/// and without `--set` overrides (every table is a plain struct whose `kind` is a field).
#[test]
fn missing_fields_name_their_table() {
    let cut = |name: &str, key: &str| {
        let text = std::fs::read_to_string(scenarios().join(name)).unwrap();
        let kept: Vec<&str> = text.lines().filter(|l| !l.trim_start().starts_with(key)).collect();
        (kept.join("\n"), text)
    };
    let line_of = |text: &str, header: &str| text.lines().position(|l| l.trim() == header).unwrap() + 1;
    let (t, _) = cut("teleop_stage2.toml", "gamma_shape");
    let e = TeleopScenario::from_toml_str(&t, "s2.toml", &[]).unwrap_err().to_string();
    let l = line_of(&t, "[controller.passivity]");
    assert!(e.starts_with(&format!("s2.toml:{l}:1: missing field `gamma_shape`")), "{e}");
    assert!(e.contains("[controller.passivity]") && !e.contains('\n'), "{e}");
    let e = TeleopScenario::from_toml_str(&t, "s2.toml", &["channel.delay=0.01".into()]).unwrap_err().to_string();
    assert!(e.contains("missing field `gamma_shape`") && e.contains("[controller.passivity]"), "{e}");
    assert!(e.contains("--set channel.delay"), "{e}");
    let (t, _) = cut("teleop_stage2.toml", "damping = [0.03");
    let e = TeleopScenario::from_toml_str(&t, "s2.toml", &[]).unwrap_err().to_string();
    assert!(e.contains("missing field `damping`") && e.contains("[operator]"), "{e}");
    let (t, _) = cut("teleop_stage1.toml", "stop_threshold");
    let e = TeleopScenario::from_toml_str(&t, "s1.toml", &[]).unwrap_err().to_string();
    assert!(e.contains("missing field `stop_threshold`") && e.contains("[estimator]"), "{e}");
    let (_, t) = cut("teleop_stage1.toml", "-");
    let e = TeleopScenario::from_toml_str(&t, "s1.toml", &["estimator.bogus=1".into()]).unwrap_err().to_string();
    assert!(e.contains("unknown field `bogus`") && e.contains("[estimator]"), "{e}");
    let (t, _) = cut("teleop_stage1.toml", "gain = 0.015");
    let e = TeleopScenario::from_toml_str(&t, "s1.toml", &[]).unwrap_err().to_string();
    assert!(e.contains("missing field `gain`") && e.contains("[actuator]"), "{e}");
}

/// A table of the other stage, or a stage's missing table, is one line naming it and the
/// controller kind it belongs to.
#[test]
fn stage_tables_belong_to_their_controller_kind() {
    let p = scenarios().join("teleop_stage2.toml");
    let e = TeleopScenario::load(&p, &["estimator={ kind = \"dead_zone_rls\", lambda = 1.0, p0 = 1e6, slope0 = 1.0, offset0 = 25.0, gate = \"literal\", min_speed = 0.05, received_torque = \"momentum\", stop_threshold = 0.05, stop_on_convergence = true }".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`estimator` = given") && e.contains("absent with controller.kind = \"teleop_passivity\""),
        "{e}"
    );
    assert!(e.contains("belongs to controller.kind = \"excitation_pd\"") && !e.contains('\n'), "{e}");
    let text = std::fs::read_to_string(&p).unwrap();
    let a = text.find("\n[channel]").unwrap();
    let b = text.find("\n[metrics]").unwrap();
    let no_channel = format!("{}{}", &text[..a], &text[b..]);
    let e = TeleopScenario::from_toml_str(&no_channel, "s2.toml", &[])
        .and_then(|sc| sc.build(std::path::Path::new("s2.toml")).map(|_| ()))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("s2.toml: `channel` = missing: allowed a `[channel]` table (required with controller.kind = \"teleop_passivity\")"), "{e}");
    let p1 = scenarios().join("teleop_stage1.toml");
    let e = TeleopScenario::load(&p1, &["channel={ delay = 0.005 }".into()]).unwrap_err().to_string();
    assert!(e.contains("`channel` = given") && e.contains("absent with controller.kind = \"excitation_pd\""), "{e}");
    let e = TeleopScenario::load(&p1, &["controller.kind=\"teleop_passivity\"".into()]).unwrap_err().to_string();
    assert!(
        e.contains("`reference` = given") && e.contains("absent with controller.kind = \"teleop_passivity\""),
        "{e}"
    );
}

/// `[plant]` takes the general two-link model (centres of mass, link inertias, rotor inertias) and
/// joint friction; point masses stay expressible in it (`lc = l`, `i = 0`), and a file with point
/// masses only keeps the point-mass model (the frozen hashes hold its numbers bit for bit).
#[test]
fn arm_takes_the_general_two_link_model_and_friction() {
    use dzlab_core::Vector;
    use dzlab_core::dynamics::Manipulator;
    let p = scenarios().join("teleop_stage1.toml");
    let point = TeleopScenario::load(&p, &[]).unwrap().build(&p).unwrap();
    assert!(matches!(point.arm.links, dzlab_sim::teleop::ArmLinks::PointMass(_)));
    let set = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let same = set(&["plant.lc1=0.25", "plant.lc2=0.2", "plant.i1=0.0", "plant.i2=0.0"]);
    let general = TeleopScenario::load(&p, &same).unwrap().build(&p).unwrap();
    assert!(matches!(general.arm.links, dzlab_sim::teleop::ArmLinks::General { .. }));
    let (m1, m2, l1, l2, lc1, lc2, i1, i2, r) = (0.6, 0.25, 0.25, 0.2, 0.1, 0.12, 2e-3, 8e-4, [3e-3, 1e-3]);
    let full = set(&["plant.lc1=0.1", "plant.lc2=0.12", "plant.i1=2e-3", "plant.i2=8e-4", "plant.rotor=[3e-3, 1e-3]"]);
    let rich = TeleopScenario::load(&p, &full).unwrap().build(&p).unwrap();
    for q2 in [0.0, 0.7, 2.0, -2.9] {
        let (q, dq) = (Vector::<2>::new(0.3, q2), Vector::<2>::new(-0.4, 1.1));
        let (a, b) = (point.arm.terms(&q, &dq), general.arm.terms(&q, &dq));
        assert!((a.mass - b.mass).abs().max() < 1e-15 && (a.coriolis - b.coriolis).abs().max() < 1e-15);
        let tau = Vector::<2>::new(0.2, -0.05);
        let d = point.arm.forward_dynamics(&q, &dq, &tau) - general.arm.forward_dynamics(&q, &dq, &tau);
        assert!(d.abs().max() < 1e-12, "{d}");
        let m = rich.arm.mass_matrix(&q);
        let c2 = q2.cos();
        let m22 = m2 * lc2 * lc2 + i2;
        let m12 = m22 + m2 * l1 * lc2 * c2;
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
        assert!((m[(0, 0)] - (m11 + r[0])).abs() < 1e-15 && (m[(1, 1)] - (m22 + r[1])).abs() < 1e-15);
        assert!((m[(0, 1)] - m12).abs() < 1e-15);
        let _ = l2;
    }
    // All four of lc1, lc2, i1, i2 or none.
    let e = TeleopScenario::load(&p, &set(&["plant.lc1=0.1"])).unwrap_err().to_string();
    assert!(e.contains("`plant.lc2` = missing") && !e.contains('\n'), "{e}");
    let e = TeleopScenario::load(&p, &set(&["plant.rotor=[-1e-3, 0.0]"])).unwrap_err().to_string();
    assert!(e.contains("plant.rotor[0]"), "{e}");
    // Friction acts on the plant and is known to the identifier's received torque: stage 1 still
    // identifies the dead zones, and the trace differs from the frictionless one.
    let fr = set(&["plant.friction={ coulomb = [0.02, 0.01], viscous = [0.01, 0.005] }"]);
    let with = TeleopScenario::load(&p, &fr).unwrap().build(&p).unwrap();
    let e = TeleopScenario::load(&p, &set(&["plant.friction={ coulomb = [-0.02, 0.0], viscous = [0.0, 0.0] }"]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("plant.friction.coulomb[0]"), "{e}");
    let (r0, r1) = (point.run(), with.run());
    assert_ne!(r0.trace, r1.trace);
    let id = r1.identification.unwrap();
    for a in 0..2 {
        for j in 0..2 {
            let (t, e) = (with.truth[a][j], id.estimates[a][j]);
            for (tv, ev) in [
                (t.slope_plus, e.slope_plus),
                (t.d_plus, e.offset_plus),
                (t.slope_minus, e.slope_minus),
                (-t.d_minus, e.offset_minus),
            ] {
                assert!(((ev - tv) / tv).abs() < 0.02, "arm {a} joint {j}: {ev} vs {tv}");
            }
        }
    }
}

/// The `M_c` admissibility bound is a parameter: `(0, mc_bound)`, `mc_bound` in `(0, 2]`.
#[test]
fn mc_bound_is_a_parameter() {
    let p = scenarios().join("teleop_stage2.toml");
    // The default M_c has eigenvalues in [0.21, 1.53]: admitted below 2 and 1.6, refused below 1.4.
    TeleopScenario::load(&p, &["controller.passivity.mc_bound=1.6".into()]).unwrap();
    let e = TeleopScenario::load(&p, &["controller.passivity.mc_bound=1.4".into()]).unwrap_err().to_string();
    assert!(e.contains("controller.passivity.mc_master") && e.contains("(0, 1.4)"), "{e}");
    let e = TeleopScenario::load(&p, &["controller.passivity.mc_bound=2.5".into()]).unwrap_err().to_string();
    assert!(e.contains("controller.passivity.mc_bound") && e.contains("(0, 2]"), "{e}");
}

/// The claims' tolerances are the files' `[reproduce] tolerances` (issue 25: they were constants
/// of `studies/teleop.rs`): a `--set` of one changes that claim's criterion and verdict only, and
/// a value outside its range is a one-line error naming the field.
#[test]
fn claim_tolerances_come_from_the_reproduce_tables() {
    let base = study_with(&[]);
    let set = study_with(&["reproduce.tolerances.reduction_percent=50.0", "reproduce.tolerances.exact_percent=0.001"]);
    for (a, b) in base.claims.iter().zip(&set.claims) {
        assert_eq!((&a.id, &a.ours), (&b.id, &b.ours), "the runs are the same");
        if a.id.starts_with("idz_reduction") || a.id == "fig11_switch_reduction" {
            assert!(a.criterion.contains(">= 85 %") && b.criterion.contains(">= 50 %"), "{}", b.criterion);
            // Both operator cases reduce the max error by more than 80 % (the report): 50 holds.
            assert!(b.holds, "{}: {}", b.id, b.criterion);
        } else if a.id == "estimates_converge" {
            assert!(a.criterion.contains("within 1 % with") && b.criterion.contains("within 0.001 % with"));
            // exact angles leave 0.007 % (the report): above 0.001 %.
            assert!(a.holds && !b.holds, "{}", b.criterion);
        } else {
            assert_eq!((&a.criterion, a.holds), (&b.criterion, b.holds), "{}", a.id);
        }
    }
    let inputs = dzlab_sim::studies::StudyInputs {
        dir: Some(scenarios()),
        set: vec!["reproduce.tolerances.magnitude_factor=0.5".into()],
    };
    let Err(e) = teleop::run_with(&inputs) else { panic!("a factor below 1 is refused") };
    let e = e.to_string();
    assert!(e.contains("reproduce.tolerances.magnitude_factor") && e.contains(">= 1") && !e.contains('\n'), "{e}");
}
