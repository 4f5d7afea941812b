//! Study C (seed 002) at the scenario level: the actor–critic with its network output forced to
//! zero equals the PD bit for bit in closed loop; history padding as documented; the eq. (13)
//! predictor agrees with an eq. (10) plant trace; the sampled-loop check; bad input names the field.

use dzlab_core::Vector;
use dzlab_core::dynamics::TwoLinkInertial;
use dzlab_core::dynamics::discrete::predict_two_steps;
use dzlab_sim::Scenario;
use dzlab_sim::scenario::{AnyBuilt, DisturbanceKindSpec, DisturbanceSpec};
use std::path::{Path, PathBuf};

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)
}

fn load(name: &str, set: &[&str]) -> (Scenario, AnyBuilt) {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let p = path(name);
    let sc = Scenario::load(&p, &set).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build_arm(&p.display().to_string()).unwrap();
    assert!(matches!(b, AnyBuilt::TwoLinkInertial(_)), "{name}: seed 002's arm");
    (sc, b)
}

fn err(name: &str, set: &[&str]) -> String {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path(name), &set).unwrap_err().to_string()
}

#[test]
fn network_off_equals_pd_bit_for_bit_in_closed_loop() {
    for dist in ["small", "large"] {
        let (_, ac) =
            load(&format!("ac_actor_critic_{dist}.toml"), &["duration=3.0", "controller.learning.network=\"off\""]);
        let (_, pd) = load(&format!("ac_pd_{dist}.toml"), &["duration=3.0"]);
        let (a, p) = (ac.run(), pd.run());
        assert_eq!(a.trace.len(), p.trace.len());
        for name in ["q_1", "q_2", "dq_1", "dq_2", "u_1", "u_2", "tau_1", "tau_2"] {
            let (x, y) = (a.trace.column(name), p.trace.column(name));
            assert!(x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()), "{dist}: {name} differs");
        }
        // With the network on, the networks did produce an output.
        let (_, on) = load(&format!("ac_actor_critic_{dist}.toml"), &["duration=3.0"]);
        assert!(on.run().trace.column("nn_1").iter().any(|x| *x != 0.0));
    }
}

#[test]
fn history_padding_as_documented() {
    // q(0) = 0, q_d(0) = (1.5, 2.0): e⁰ = (−1.5, −2.0). Hold: τ⁰ = −k_p e⁰. Zero: τ⁰ = −k_p e⁰ − k_d e⁰.
    for kind in ["pd", "actor_critic"] {
        let (_, hold) = load(&format!("ac_{kind}_small.toml"), &["duration=0.02"]);
        let (_, zero) =
            load(&format!("ac_{kind}_small.toml"), &["duration=0.02", "controller.discrete_pd.padding=\"zero\""]);
        let (h, z) = (hold.run().trace, zero.run().trace);
        let (u_h, u_z) = (h.row(0)[4], z.row(0)[4]);
        assert!((u_h - 0.75).abs() < 1e-12, "{kind} hold: {u_h}");
        assert!((u_z - (0.75 + 180.0)).abs() < 1e-9, "{kind} zero: {u_z}");
        let (u2_h, u2_z) = (h.row(0)[9], z.row(0)[9]);
        assert!((u2_h - 1.0).abs() < 1e-12 && (u2_z - (1.0 + 240.0)).abs() < 1e-9);
    }
}

#[test]
fn eq13_predictor_matches_an_eq10_plant_trace() {
    // At the paper's gains the eq. (10) plant diverges within 0.2 s; the first samples suffice.
    let (sc, b) = load("ac_pd_small.toml", &["duration=0.15", "timing.integration=\"discrete_eq10\""]);
    let tr = b.run().trace;
    let arm = TwoLinkInertial::seed002();
    let t_s = sc.timing.control_period;
    let row = |k: usize| {
        let r = tr.row(k);
        let (p, v, tau) = (Vector::<2>::new(r[1], r[6]), Vector::<2>::new(r[2], r[7]), Vector::<2>::new(r[5], r[10]));
        let DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { amplitude, omega, .. }) = sc.disturbance else {
            panic!("seed 002's disturbance")
        };
        let td = p.map(|q| amplitude * (omega * r[0]).cos() * q.cos());
        (p, v, tau, td)
    };
    let mut checked = 0;
    for k in 1..tr.len().min(14) - 2 {
        let (p0, v0, t0, d0) = row(k - 1);
        let (p1, v1, t1, d1) = row(k);
        let (p3, _, _, _) = row(k + 2);
        let pred = predict_two_steps(&arm, (&p1, &v1), (&p0, &v0), (&t1, &t0), (&d1, &d0), t_s);
        assert!((pred - p3).abs().max() <= 1e-9 * (1.0 + p3.abs().max()), "k = {k}: {pred} vs {p3}");
        // First line of eq. (10): p^{k+1} = p^k + T v^k exactly as the plant steps.
        let (p2, _, _, _) = row(k + 1);
        assert!((p2 - (p1 + v1 * t_s)).abs().max() < 1e-12);
        checked += 1;
    }
    assert!(checked >= 10, "{checked}");
}

#[test]
fn sampled_loop_check_flags_the_papers_period() {
    let (_, b) = load("ac_pd_small.toml", &[]);
    let c = *b.loop_check().expect("PD has a check");
    assert!(!c.stable && c.figure > 2.0, "{c:?}");
    assert!(c.safe_period < 0.01 && c.safe_period > 0.005);
    assert!(c.warning().unwrap().contains("safe period"));
    let (_, b) =
        load("ac_pd_small.toml", &["timing.control_period=0.001", "controller.discrete_pd.kd=[1200.0, 1200.0]"]);
    assert!(b.loop_check().unwrap().stable);
    let (_, b) = load("ac_robust_small.toml", &[]);
    assert!(b.loop_check().is_none());
}

/// The check is of the loop that is simulated (issue 10): the eq. (10) map is stable for about
/// half the ZOH periods, and the plant's inertia (not the nominal model's) sets the fastest mode.
#[test]
fn sampled_loop_check_checks_the_simulated_loop() {
    let kd180 = "controller.discrete_pd.kd=[180.0, 180.0]";
    // T = 6 ms, k_d = 120: stable under the ZOH, unstable through eq. (10).
    let (_, b) = load("ac_pd_small.toml", &["timing.control_period=0.006"]);
    let zoh = *b.loop_check().unwrap();
    assert!(zoh.stable && zoh.map == "zoh" && zoh.warning().is_none(), "{zoh:?}");
    let (_, b) = load("ac_pd_small.toml", &["timing.control_period=0.006", "timing.integration=\"discrete_eq10\""]);
    let eq10 = *b.loop_check().unwrap();
    assert!(!eq10.stable && eq10.map == "euler_eq10", "{eq10:?}");
    let w = eq10.warning().unwrap();
    assert!(w.contains("eq. (10)") && !w.contains('\n'), "{w}");
    assert!(eq10.safe_period < 0.006 && eq10.safe_period < zoh.safe_period);
    // And through eq. (10) at a period below its safe one: silent.
    // (a period that divides the 60-s duration)
    let t = 60.0 / (60.0 / (0.9 * eq10.safe_period)).ceil();
    let (period, step) = (format!("timing.control_period={t}"), format!("timing.plant_step={t}"));
    let (_, b) = load("ac_pd_small.toml", &[&period, &step, "timing.integration=\"discrete_eq10\""]);
    assert!(b.loop_check().unwrap().warning().is_none());
    // Plant I2 = 0.0015 against a nominal model with 0.003, T = 5 ms, k_d = 180: the nominal loop
    // is stable, the simulated one is not; the warning names both eigenvalues.
    let nominal = "controller.nominal.plant={ kind = \"two_link_inertial\", m1 = 1.0, m2 = 1.0, l1 = 0.2, l2 = 0.2, lc1 = 0.1, lc2 = 0.1, i1 = 0.003, i2 = 0.003, g = 0.0 }";
    let (_, b) = load("ac_pd_small.toml", &["timing.control_period=0.005", kd180, nominal]);
    assert!(b.loop_check().unwrap().stable, "{:?}", b.loop_check());
    let (_, b) = load("ac_pd_small.toml", &["timing.control_period=0.005", kd180, nominal, "plant.i2=0.0015"]);
    let c = *b.loop_check().unwrap();
    assert!(!c.stable && c.lambda_min < c.nominal_lambda_min, "{c:?}");
    assert!(c.warning().unwrap().contains("the nominal model's is"), "{:?}", c.warning());
}

#[test]
fn bad_input_is_one_line_naming_the_field() {
    let cases: [(&str, &[&str], &str); 8] = [
        ("ac_actor_critic_small.toml", &["controller.actor.nodes=4000"], "controller.actor.nodes"),
        ("ac_actor_critic_small.toml", &["controller.critic.nodes=1000"], "controller.critic.nodes"),
        ("ac_actor_critic_small.toml", &["controller.actor.width=0.0"], "controller.actor.width"),
        ("ac_actor_critic_small.toml", &["controller.critic.width=-1.0"], "controller.critic.width"),
        ("ac_actor_critic_small.toml", &["controller.actor.gamma=0.0"], "controller.actor.gamma"),
        ("ac_actor_critic_small.toml", &["controller.critic.gamma=-0.1"], "controller.critic.gamma"),
        (
            "ac_robust_small.toml",
            &["controller.robust.k11=[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]"],
            "controller.robust.k11",
        ),
        ("ac_robust_small.toml", &["controller.robust.k2=[[1.0, 2.0]]"], "controller.robust.k2"),
    ];
    for (file, set, field) in cases {
        let e = err(file, set);
        assert!(e.contains(field), "{e}");
        assert!(!e.contains('\n'), "{e}");
        assert!(e.contains(file), "{e}");
    }
    assert!(
        err("ac_actor_critic_small.toml", &["controller.learning.beta0=1.5"]).contains("controller.learning.beta0")
    );
    assert!(err("ac_robust_small.toml", &["controller.robust.k11=[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]"]).contains("2x3"));
    assert!(err("ac_pd_small.toml", &["controller.bogus=1"]).contains("bogus"));
}

fn columns_equal(a: &dzlab_sim::Trace, b: &dzlab_sim::Trace, names: &[&str]) -> bool {
    names.iter().all(|n| {
        let (x, y) = (a.column(n), b.column(n));
        x.len() == y.len() && x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits())
    })
}

/// A constant `M_τ` is reachable from a scenario file (issue 10): `m_tau = { constant = [...] }`.
#[test]
fn constant_m_tau_from_a_scenario_file() {
    let text = std::fs::read_to_string(path("ac_actor_critic_small.toml")).unwrap();
    let nominal = "m_tau = \"nominal\"";
    assert!(text.contains(nominal));
    let with = |m: &str| {
        let t = text.replace(nominal, m);
        let sc = Scenario::from_toml_str(&t, "constant.toml", &["duration=2.0".to_string()])
            .unwrap_or_else(|e| panic!("{e}"));
        sc.build_arm("constant.toml").unwrap().run().trace
    };
    let cols = ["q_1", "q_2", "u_1", "u_2", "nn_1", "nn_2", "wtau_norm_1"];
    // A zero constant is the `zero` source, bit for bit; the nominal one and a nonzero constant differ.
    let zero = with("m_tau = \"zero\"");
    assert!(columns_equal(&with("m_tau = { constant = [[0.0, 0.0], [0.0, 0.0]] }"), &zero, &cols));
    let c = with("m_tau = { constant = [[0.0015, -0.0005], [-0.0005, 0.0075]] }");
    assert!(!columns_equal(&c, &zero, &["wtau_norm_1"]));
    assert!(!columns_equal(&c, &with(nominal), &["wtau_norm_1"]));
    // The same through --set, and the resolved scenario keeps it.
    let (sc, _) = load(
        "ac_actor_critic_small.toml",
        &["controller.learning.m_tau={ constant = [[0.0015, -0.0005], [-0.0005, 0.0075]] }"],
    );
    assert!(sc.to_toml().contains("constant"), "{}", sc.to_toml());
    // Bad shapes and values name the field.
    for bad in [
        "{ constant = [[1.0, 2.0]] }",
        "{ constant = [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]] }",
        "{ constant = [[nan, 0.0], [0.0, 1.0]] }",
    ] {
        let e = err("ac_actor_critic_small.toml", &[&format!("controller.learning.m_tau={bad}")]);
        assert!(e.contains("controller.learning.m_tau.constant") && !e.contains('\n'), "{e}");
    }
}

/// The robust law's observer can evaluate the nominal model at the previous sample (issue 10);
/// the default (current sample) is the file's, bit for bit the law without the option.
#[test]
fn robust_observer_at_the_previous_sample() {
    let text = std::fs::read_to_string(path("ac_robust_small.toml")).unwrap();
    assert!(text.contains("observer_sample = \"current\" # CHOICE"), "the built-in file states the choice");
    let cols = ["q_1", "q_2", "u_1", "u_2", "f_hat_1", "f_hat_2"];
    let (_, cur) = load("ac_robust_small.toml", &["duration=5.0"]);
    let (_, prev) = load("ac_robust_small.toml", &["duration=5.0", "controller.robust.observer_sample=\"previous\""]);
    let (cur, prev) = (cur.run().trace, prev.run().trace);
    // Without the key the default is the current sample, bit for bit.
    let omitted = text.lines().filter(|l| !l.starts_with("observer_sample")).collect::<Vec<_>>().join("\n");
    let sc = Scenario::from_toml_str(&omitted, "omitted.toml", &["duration=5.0".to_string()]).unwrap();
    assert!(columns_equal(&sc.build_arm("omitted.toml").unwrap().run().trace, &cur, &cols));
    assert!(!columns_equal(&cur, &prev, &["f_hat_1"]));
    let e = err("ac_robust_small.toml", &["controller.robust.observer_sample=\"later\""]);
    assert!(e.contains("observer_sample") && e.contains("ac_robust_small.toml") && !e.contains('\n'), "{e}");
}

/// `factorised = true` with diagonal centres is an error, not silently ignored (issue 10).
#[test]
fn factorised_diagonal_centres_are_an_error() {
    for layer in ["actor", "critic"] {
        let e = err("ac_actor_critic_small.toml", &[&format!("controller.{layer}.layout=\"diagonal\"")]);
        assert!(e.contains(&format!("controller.{layer}.factorised")), "{e}");
        assert!(e.contains("ac_actor_critic_small.toml") && e.contains("corners") && !e.contains('\n'), "{e}");
    }
    // With factorised = false the diagonal layout loads (the study's sensitivity row).
    load(
        "ac_actor_critic_small.toml",
        &[
            "duration=0.1",
            "controller.actor.layout=\"diagonal\"",
            "controller.critic.layout=\"diagonal\"",
            "controller.actor.factorised=false",
            "controller.critic.factorised=false",
        ],
    );
}
