//! Any arm meets any actuator, sensor and controller in the one schema: the disturbance's sign is
//! data (seed 000's `[[disturbance]]` equals the tagged form with `sign = "plus"` and negated
//! amplitudes), seed 002's controllers run on seed 000's arm and on a URDF chain, study A's RASMC
//! runs under seed 002's state-dependent disturbance and its eq. (10) map, and the sensor stage
//! (encoder, differentiated velocity, delay) sits on the signal path.

use dzlab_sim::Scenario;
use dzlab_sim::scenario::AnyBuilt;
use dzlab_sim::trace::Trace;
use std::path::{Path, PathBuf};

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)
}

fn table(name: &str) -> toml::Table {
    toml::from_str(&std::fs::read_to_string(path(name)).unwrap()).unwrap()
}

/// Builds a scenario from a table (file named `name` for messages and relative files).
fn build(name: &str, t: &toml::Table, set: &[&str]) -> (Scenario, AnyBuilt) {
    let file = path(name).display().to_string();
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::from_toml_str(&toml::to_string(t).unwrap(), &file, &set).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build_arm(&file).unwrap_or_else(|e| panic!("{e}"));
    (sc, b)
}

fn run(name: &str, t: &toml::Table, set: &[&str]) -> (Trace, String) {
    let (_, b) = build(name, t, set);
    let out = b.run();
    (out.trace, out.termination.kind().to_string())
}

fn same_values(a: &Trace, b: &Trace, cols: &[&str]) {
    assert_eq!(a.len(), b.len());
    for c in cols {
        assert_eq!(a.column(c), b.column(c), "column {c}");
    }
}

#[test]
fn the_disturbance_sign_is_data() {
    let base = table("ffsgr_smc.toml");
    let mut tagged = base.clone();
    let mut joints = base["disturbance"].as_array().unwrap().clone();
    for j in &mut joints {
        for s in j["sines"].as_array_mut().unwrap() {
            let a = s["amplitude"].as_float().unwrap();
            s.as_table_mut().unwrap().insert("amplitude".into(), toml::Value::Float(-a));
        }
    }
    let mut d = toml::Table::new();
    d.insert("kind".into(), "sines".into());
    d.insert("sign".into(), "plus".into());
    d.insert("joints".into(), toml::Value::Array(joints));
    tagged.insert("disturbance".into(), toml::Value::Table(d));
    let (a, ta) = run("ffsgr_smc.toml", &base, &["duration=2.0"]);
    let (b, tb) = run("ffsgr_smc.toml", &tagged, &["duration=2.0"]);
    assert_eq!((ta.as_str(), tb.as_str()), ("completed", "completed"));
    same_values(&a, &b, &["q_1", "q_2", "dq_1", "dq_2", "u_1", "u_2", "tau_1", "tau_2"]);
    // And the sign matters: "minus" with the negated amplitudes is another run.
    let mut flipped = tagged.clone();
    flipped["disturbance"].as_table_mut().unwrap().insert("sign".into(), "minus".into());
    let (c, _) = run("ffsgr_smc.toml", &flipped, &["duration=2.0"]);
    assert_ne!(a.column("q_1"), c.column("q_1"));
}

#[test]
fn seed_002_controllers_run_on_seed_000s_arm_and_on_a_urdf_chain() {
    // The discrete PD on the grinding robot (friction and all), nominal = the plant.
    let mut t = table("ac_pd_small.toml");
    let a = table("ffsgr_pd.toml");
    for key in ["plant", "friction"] {
        t.insert(key.into(), a[key].clone());
    }
    let (tr, term) = run("ac_pd_small.toml", &t, &["duration=2.0"]);
    assert_eq!(term, "completed");
    assert!(tr.column("u_1").iter().all(|u| u.is_finite()));

    // Seed 002's discrete PD and robust law on the 7-joint iiwa-class URDF arm.
    let iiwa = table("iiwa_pd.toml");
    for (src, kind) in [("ac_pd_small.toml", "discrete_pd"), ("ac_robust_small.toml", "robust_sat")] {
        let mut t = iiwa.clone();
        let c = table(src)["controller"].as_table().unwrap().clone();
        let mut controller = toml::Table::new();
        controller.insert("kind".into(), kind.into());
        controller.insert("nominal".into(), iiwa["controller"]["nominal"].clone());
        let n7 = |x: f64| toml::Value::Array(vec![toml::Value::Float(x); 7]);
        if kind == "discrete_pd" {
            let mut pd = c["discrete_pd"].as_table().unwrap().clone();
            pd.insert("kp".into(), n7(200.0));
            pd.insert("kd".into(), n7(20.0));
            controller.insert("discrete_pd".into(), toml::Value::Table(pd));
        } else {
            let mut r = c["robust"].as_table().unwrap().clone();
            let diag = |x: f64| {
                toml::Value::Array(
                    (0..7)
                        .map(|i| {
                            toml::Value::Array(
                                (0..7).map(|j| toml::Value::Float(if i == j { x } else { 0.0 })).collect(),
                            )
                        })
                        .collect(),
                )
            };
            r.insert("k11".into(), diag(-200.0));
            r.insert("k12".into(), diag(-20.0));
            r.insert("k2".into(), diag(0.0));
            r.insert("saturation".into(), n7(300.0));
            controller.insert("robust".into(), toml::Value::Table(r));
        }
        t.insert("controller".into(), toml::Value::Table(controller));
        let (_, b) = build("iiwa_pd.toml", &t, &["duration=0.5"]);
        assert!(matches!(b, AnyBuilt::Chain7(_)), "{kind}: the 7-joint arm");
        assert_eq!(b.kind().as_str(), kind);
        let out = b.run();
        assert_eq!(out.termination.kind(), "completed", "{kind}: {}", out.termination.describe());
        assert!(out.trace.index("u_7").is_some());
    }
}

#[test]
fn study_a_rasmc_under_seed_002s_disturbance_and_eq10_map() {
    let mut t = table("ffsgr_rasmc.toml");
    let mut d = toml::Table::new();
    d.insert("kind".into(), "state_cos".into());
    d.insert("sign".into(), "plus".into());
    d.insert("amplitude".into(), toml::Value::Float(0.5));
    d.insert("omega".into(), toml::Value::Float(1.0));
    t.insert("disturbance".into(), toml::Value::Table(d));
    let (rk4, term) = run("ffsgr_rasmc.toml", &t, &["duration=2.0"]);
    assert_eq!(term, "completed");
    let (eq10, term) = run("ffsgr_rasmc.toml", &t, &["duration=2.0", "timing.integration=\"discrete_eq10\""]);
    assert_eq!(term, "completed");
    // Both integrate the same arm: at 1 ms they agree to the map's first-order error, not bit for bit.
    let (a, b) = (rk4.column("q_1"), eq10.column("q_1"));
    let gap = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(gap > 0.0 && gap < 0.05, "{gap}");
}

#[test]
fn the_sensor_stage_is_on_the_signal_path() {
    let t = table("ffsgr_pd.toml");
    let (ideal, _) = run("ffsgr_pd.toml", &t, &["duration=4.0"]);
    // An explicit ideal sensor is the same run, bit for bit.
    let (explicit, _) = run("ffsgr_pd.toml", &t, &["duration=4.0", "sensor.velocity_window=5"]);
    assert_eq!(ideal.column("u_1"), explicit.column("u_1"));
    // A 5000-ppr quadrature encoder, differentiated velocity, 2 samples of delay.
    let set = [
        "duration=4.0",
        "sensor.ppr=5000",
        "sensor.quadrature=true",
        "sensor.velocity=\"backward_difference\"",
        "sensor.delay_samples=2",
    ];
    let (_, b) = build("ffsgr_pd.toml", &t, &set);
    let out = b.run();
    assert_eq!(out.termination.kind(), "completed");
    let m = dzlab_sim::metrics::RunMetrics::compute("s", "pd", "completed", &out.trace, 2, b.metrics());
    let (_, bi) = build("ffsgr_pd.toml", &t, &["duration=4.0"]);
    let mi = dzlab_sim::metrics::RunMetrics::compute("i", "pd", "completed", &ideal, 2, bi.metrics());
    assert_ne!(out.trace.column("u_1"), ideal.column("u_1"), "the measurement reaches the controller");
    for j in 0..2 {
        let (r, ri) = (m.joints[j].rms_error, mi.joints[j].rms_error);
        assert!((r - ri).abs() < 0.2 * ri, "joint {}: rms {r} vs ideal {ri}", j + 1);
    }
    // The first two samples act on the initial measurement (the delay line's contents): with
    // exact measurements and `delay_samples = d`, sample k sees the state of sample k - d, and
    // samples 0 .. d the initial state. A plant pushed differently from t = 0 on (1 N m more on
    // joint 2) moves away from the first run after the first sample, so its commands equal the
    // first run's up to sample d (which sees the state of sample 0) and differ from sample d + 1
    // on: from sample 1 without delay, from sample 3 with 2 samples of delay.
    for d in [0usize, 2] {
        let delay = format!("sensor.delay_samples={d}");
        let (a, _) = run("ffsgr_pd.toml", &t, &["duration=0.01", &delay]);
        let (b, _) = run("ffsgr_pd.toml", &t, &["duration=0.01", &delay, "disturbance[1].offset=1.0"]);
        let first_difference = |c: &str| a.column(c).iter().zip(&b.column(c)).position(|(x, y)| x != y);
        for c in ["u_1", "u_2"] {
            assert_eq!(first_difference(c), Some(d + 1), "{c}, delay {d}");
        }
        assert_eq!(first_difference("q_2"), Some(1), "the pushed plant moves away after sample 0");
    }
    // Bad settings name the field.
    let file = path("ffsgr_pd.toml").display().to_string();
    let e = Scenario::from_toml_str(&toml::to_string(&t).unwrap(), &file, &["sensor.delay_samples=64".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("sensor.delay_samples") && e.contains("0 ..= 63"), "{e}");
}
