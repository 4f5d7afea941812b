//! The single-precision controller (`[controller] precision = "f32"`, the core's `dzlab-core-f32`
//! build) against the double-precision one on study A's RASMC, PD and SMC over the full 20 s, and
//! the errors of a precision the scenario cannot run.
//!
//! Measured (this test prints the table; BENCHMARKS.md quotes it): RASMC's joint angles stay within
//! 1.1e-4 rad of the f64 run and its commands within 2.2 N·m of ~240 N·m peaks; every metric agrees
//! to 3e-3 relative and the convergence times are equal. PD and SMC (boundary layer) stay within
//! 3e-8 rad and 5e-5 N·m. The bounds below are those figures with a margin of about ten (PD/SMC
//! angles: four).

use dzlab_sim::Scenario;
use dzlab_sim::metrics::joint_metrics;
use dzlab_sim::scenario::{AnyController, Built};
use std::path::Path;

fn build(name: &str, set: &[&str]) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let file = path.display().to_string();
    Scenario::load(&path, &set).unwrap_or_else(|e| panic!("{e}")).build(&file).unwrap_or_else(|e| panic!("{e}"))
}

fn error_of(name: &str, set: &[&str]) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path, &set).map(|_| ()).expect_err("an error").to_string()
}

/// Largest |f32 − f64| of a trace column over the run.
fn max_diff(a: &dzlab_sim::trace::Trace, b: &dzlab_sim::trace::Trace, col: &str) -> f64 {
    a.column(col).iter().zip(b.column(col)).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(1e-12)
}

#[test]
fn f32_rasmc_pd_smc_track_their_f64_runs() {
    // (scenario, bound on |Δq| [rad], bound on |Δu| [N·m], bound on metrics' relative difference)
    for (name, dq_bound, du_bound, metric_bound) in [
        ("ffsgr_rasmc.toml", 1e-3, 25.0, 2e-2),
        ("ffsgr_pd.toml", 1e-7, 1e-3, 1e-6),
        ("ffsgr_smc.toml", 1e-7, 1e-3, 1e-6),
    ] {
        let b64 = build(name, &[]);
        let b32 = build(name, &["controller.precision=\"f32\""]);
        assert!(matches!(b32.controller, AnyController::Single(_)), "{name}: f32 controller");
        assert!(!matches!(b64.controller, AnyController::Single(_)), "{name}: f64 by default");
        let (r64, r32) = (b64.run(), b32.run());
        assert_eq!(r64.termination, r32.termination, "{name}");
        assert_eq!(r64.trace.len(), r32.trace.len(), "{name}");
        assert_eq!(r64.trace.names(), r32.trace.names(), "{name}: same columns");
        // Not the same run: f32 rounding moves the trajectory (a test that it is not silently f64).
        assert_ne!(r64.trace.column("u_1"), r32.trace.column("u_1"), "{name}: f32 run equals f64 bit for bit");
        println!("{name}:");
        for j in 1..=2 {
            let dq = max_diff(&r64.trace, &r32.trace, &format!("q_{j}"));
            let du = max_diff(&r64.trace, &r32.trace, &format!("u_{j}"));
            let (m64, m32) = (joint_metrics(&r64.trace, j, &b64.metrics), joint_metrics(&r32.trace, j, &b32.metrics));
            println!(
                "  joint {j}: max|dq| = {dq:.3e} rad, max|du| = {du:.3e} N m; convergence {:?} vs {:?} s, \
                 rms {:.6e} vs {:.6e}, steady-state {:.6e} vs {:.6e}, chattering {:.6e} vs {:.6e}",
                m64.convergence_time_s,
                m32.convergence_time_s,
                m64.rms_error,
                m32.rms_error,
                m64.steady_state_max_abs_error,
                m32.steady_state_max_abs_error,
                m64.chattering,
                m32.chattering
            );
            assert!(dq < dq_bound, "{name} joint {j}: |dq| = {dq} rad");
            assert!(du < du_bound, "{name} joint {j}: |du| = {du} N m");
            assert_eq!(m64.convergence_time_s, m32.convergence_time_s, "{name} joint {j}: convergence time");
            for (what, a, b) in [
                ("rms", m64.rms_error, m32.rms_error),
                ("max", m64.max_abs_error, m32.max_abs_error),
                ("energy", m64.control_energy, m32.control_energy),
                ("chattering", m64.chattering, m32.chattering),
            ] {
                assert!(rel(a, b) < metric_bound, "{name} joint {j}: {what} {a} vs {b}");
            }
        }
    }
}

#[test]
fn f32_where_it_cannot_run_is_a_one_line_error() {
    let e = error_of("ac_pd_small.toml", &["controller.precision=\"f32\""]);
    assert!(e.contains("controller.precision") && e.contains("two_link_inertial"), "{e}");
    // Valid in f64, not in f32 (rounds to infinity): the lowering's constructors say so.
    let e = error_of("ffsgr_smc.toml", &["controller.precision=\"f32\"", "controller.sliding.ks=[1e39, 1e39]"]);
    assert!(e.contains("`controller.sliding.ks` = inf") && e.contains("(in f32)"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    let e = error_of("ffsgr_rasmc.toml", &["controller.precision=\"f16\""]);
    assert!(e.contains("f16") && e.contains("f64") && e.contains("f32"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
}

/// The single-precision kernels of `dzlab-core-f32` (`math/single.rs`: pure-f32 `exp` and
/// `sin_cos`, written so an M4F does not run libm's internal f64 in software) against f64.
#[test]
fn f32_exp_and_sin_cos_are_accurate_to_a_few_ulp() {
    use dzlab_core_f32::math;
    let ulp = f32::EPSILON as f64; // 2^-23: one ulp at 1, relative
    let (mut worst_exp, mut worst_sc, mut worst_sc_far) = (0.0f64, 0.0f64, 0.0f64);
    let mut k = 0u32;
    loop {
        // exp over its fast range (−87, 88), results relative to f64.
        let x = -86.99 + 174.98 * (k as f64 / 200_000.0);
        let xf = x as f32;
        let e = math::exp(xf) as f64;
        let want = (xf as f64).exp();
        worst_exp = worst_exp.max(((e - want) / want).abs());
        // sin/cos over |x| <= 100 (joint angles and beyond) and up to the 8192 limit.
        for (xs, worst) in [((x / 87.0 * 100.0) as f32, &mut worst_sc), ((x / 87.0 * 8191.0) as f32, &mut worst_sc_far)]
        {
            let (s, c) = math::sin_cos(xs);
            let (ws, wc) = (xs as f64).sin_cos();
            *worst = worst.max((s as f64 - ws).abs()).max((c as f64 - wc).abs());
        }
        k += 1;
        if k > 200_000 {
            break;
        }
    }
    println!(
        "f32 kernels: exp max rel error {:.2} ulp; sin/cos max abs error {:.3e} (|x| <= 100), {:.3e} (|x| < 8192)",
        worst_exp / ulp,
        worst_sc,
        worst_sc_far
    );
    assert!(worst_exp < 3.0 * ulp, "exp: {worst_exp}");
    assert!(worst_sc < 2.0 * ulp, "sin_cos: {worst_sc}");
    assert!(worst_sc_far < 2.0 * ulp, "sin_cos far: {worst_sc_far}");
    // Outside the fast ranges: libm's (NaN, overflow, underflow, huge angles).
    assert!(math::exp(f32::NAN).is_nan());
    assert_eq!(math::exp(100.0), f32::INFINITY);
    assert_eq!(math::exp(-200.0), 0.0);
    assert_eq!(math::exp(0.0), 1.0);
    assert_eq!(math::sin_cos(0.0), (0.0, 1.0));
    assert_eq!(math::sin_cos(1e6), libm::sincosf(1e6));
    assert!(math::sin_cos(f32::NAN).0.is_nan());
}

/// The chains in f32: the MH-24-class arm's RASMC (6 joints) and the iiwa-class PD (7 joints),
/// each lowered field by field to `dzlab-core-f32`'s `ChainModel`, against their f64 runs over
/// 20 s. Measured: within 1.3e-8 rad and 2.7e-4 N·m (MH-24), 1.2e-8 rad and 3.7e-5 N·m (iiwa);
/// equal convergence times; the bounds are about ten times those.
#[test]
fn f32_chains_track_their_f64_runs() {
    use dzlab_sim::scenario::AnyBuilt;
    // (scenario, bound on |Δq| [rad], bound on |Δu| [N·m], bound on RMS errors' relative difference)
    for (name, dq_bound, du_bound, rms_bound) in
        [("mh24_rasmc.toml", 1e-7, 3e-3, 1e-5), ("iiwa_pd.toml", 1e-7, 4e-4, 1e-5)]
    {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
        let load = |set: &[String]| {
            Scenario::load(&path, set)
                .unwrap_or_else(|e| panic!("{e}"))
                .build_arm(&path.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"))
        };
        let (b64, b32) = (load(&[]), load(&["controller.precision=\"f32\"".to_string()]));
        let single = |b: &AnyBuilt| match b {
            AnyBuilt::Chain6(b) => matches!(b.controller, AnyController::Single(_)),
            AnyBuilt::Chain7(b) => matches!(b.controller, AnyController::Single(_)),
            _ => panic!("{name}: a 6- or 7-joint chain"),
        };
        assert!(single(&b32) && !single(&b64), "{name}");
        let (r64, r32) = (b64.run(), b32.run());
        assert_eq!(r64.termination, r32.termination, "{name}");
        assert_eq!(r64.trace.names(), r32.trace.names(), "{name}");
        assert_ne!(r64.trace.column("u_1"), r32.trace.column("u_1"), "{name}: f32 run equals f64 bit for bit");
        let n = b64.joints();
        for j in 1..=n {
            let dq = max_diff(&r64.trace, &r32.trace, &format!("q_{j}"));
            let du = max_diff(&r64.trace, &r32.trace, &format!("u_{j}"));
            let (m64, m32) = (joint_metrics(&r64.trace, j, b64.metrics()), joint_metrics(&r32.trace, j, b32.metrics()));
            println!(
                "{name} joint {j}: max|dq| = {dq:.3e} rad, max|du| = {du:.3e} N m; convergence {:?} vs {:?} s, rms {:.6e} vs {:.6e}",
                m64.convergence_time_s, m32.convergence_time_s, m64.rms_error, m32.rms_error
            );
            assert!(dq < dq_bound, "{name} joint {j}: |dq| = {dq} rad");
            assert!(du < du_bound, "{name} joint {j}: |du| = {du} N m");
            assert!(rel(m64.rms_error, m32.rms_error) < rms_bound, "{name} joint {j}: rms");
        }
    }
}
