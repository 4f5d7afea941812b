//! RASMC on the heap-sized path (issue 25): seed 000's controller (the sliding-mode law of eqs.
//! 27–31 and the RBF dead-zone estimator/compensator of eqs. 9, 25, 26) runs on a chain of any
//! joint count, and where the fixed-size path exists too (up to 7 joints) it gives that path's
//! trace bit for bit: command, actuator output, weights (through `u_nn`, `dz_hat`) and surface.

use dzlab_sim::Scenario;
use dzlab_sim::scenario::AnyBuilt;
use dzlab_sim::trace::Trace;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-heap-rasmc-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(path: &Path, set: &[String]) -> Scenario {
    Scenario::load(path, set).unwrap_or_else(|e| panic!("{e}"))
}

fn bits(t: &Trace) -> Vec<Vec<u64>> {
    (0..t.len()).map(|k| t.row(k).iter().map(|x| x.to_bits()).collect()).collect()
}

/// The fixed-size run and the same scenario forced onto the heap path: same termination, same
/// columns, same bits in every row.
fn fixed_equals_heap(path: &Path, set: &[String], what: &str) -> Trace {
    let s = load(path, set);
    let name = path.display().to_string();
    let fixed = s.build_arm(&name).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(!matches!(fixed, AnyBuilt::Heap(_)), "{what}: the fixed-size path");
    let heap = s.build_heap_arm(&name).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!(heap.columns(), fixed.columns(), "{what}");
    let (a, b) = (fixed.run(), heap.run());
    assert_eq!(a.termination.kind(), "completed", "{what}: {}", a.termination.describe());
    assert_eq!(a.termination, b.termination, "{what}");
    assert_eq!(a.trace.names(), b.trace.names(), "{what}");
    assert_eq!(bits(&a.trace), bits(&b.trace), "{what}: the heap RASMC's trace differs from the fixed RASMC's");
    a.trace
}

/// `scenarios/mh24_rasmc.toml` on the 7-joint iiwa-class arm (the set of
/// `crates/dzlab/tests/cli_chain.rs`), joint 1 behind a dead zone with its networks' weights
/// non-zero.
fn iiwa_rasmc_set() -> Vec<String> {
    let v = |x: f64| format!("[{x:?}, {x:?}, {x:?}, {x:?}, {x:?}, {x:?}, {x:?}]");
    let many = |item: &str| format!("[{}]", [item; 7].join(", "));
    vec![
        "plant.file=\"../models/iiwa14_class.urdf\"".to_string(),
        "plant.armature=[0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01]".into(),
        format!("friction.coulomb={}", v(0.5)),
        format!("friction.viscous={}", v(0.5)),
        format!("disturbance={}", many("{ offset = 0.0, sines = [{ amplitude = 0.5, omega = 2.0, phase = 0.3 }] }")),
        format!("reference={}", many("{ offset = 0.2, sines = [{ amplitude = 0.1, omega = 1.0, phase = 0.0 }] }")),
        format!("initial.q={}", v(0.2)),
        format!("initial.dq={}", v(0.0)),
        format!(
            "actuator=[{{ saturation = 320.0, dead_zone = {{ kind = \"asymmetric\", d_plus = 2.0, d_minus = -5.0, \
             slope_plus = 1.0, slope_minus = 1.0, curvature_plus = 0.0, curvature_minus = 0.0, \
             negative_branch = \"continuous\" }} }}, {}]",
            ["{ saturation = 320.0, dead_zone = { kind = \"none\" } }"; 6].join(", ")
        ),
        format!("controller.nominal.friction={{ coulomb = {}, viscous = {} }}", v(0.0), v(0.0)),
        format!("controller.sliding.c={}", v(6.0)),
        "controller.sliding.kg=[60.0, 60.0, 30.0, 30.0, 10.0, 5.0, 2.0]".into(),
        format!("controller.sliding.ks={}", v(0.1)),
        format!("controller.estimator.s_gain={}", v(400.0)),
        format!("controller.estimator.t_gain={}", v(500.0)),
        "controller.estimator.w_d0=[0.5, 0.3, 0.0, 0.2, 0.0, 0.1, 0.0]".into(),
        "controller.estimator.w_c0=[0.5, 0.3, 0.0, 0.2, 0.0, 0.1, 0.0]".into(),
        "duration=1.0".into(),
    ]
}

/// A 7-joint RASMC (seed 000's controller on the iiwa-class arm, a dead zone on joint 1, a
/// disturbance on every joint) on the fixed path and forced through the heap path: bit-identical
/// traces, under each reading of `‖s‖` and `‖Ŵ_C‖` in eq. (25), with `sgn` as printed and a
/// boundary layer, and behind sensors (encoder, differentiated velocity, delay).
#[test]
fn the_heap_rasmc_equals_the_fixed_rasmc_at_seven_joints() {
    let path = root().join("scenarios/mh24_rasmc.toml");
    let base = iiwa_rasmc_set();
    let variants: Vec<Vec<&str>> = vec![
        vec![],
        vec!["controller.estimator.s_norm=\"vector\"", "controller.estimator.wc_norm=\"joint\""],
        vec!["controller.estimator.s_norm=\"vector\"", "controller.estimator.width_convention=\"b_squared\""],
        vec![
            "controller.sliding.switching=\"boundary_layer\"",
            "controller.sliding.boundary_layer=[0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]",
            "controller.sliding.switching_sign=\"as_printed\"",
        ],
        vec![
            "sensor.ppr=5000",
            "sensor.quadrature=true",
            "sensor.velocity=\"backward_difference\"",
            "sensor.velocity_window=2",
            "sensor.delay_samples=1",
        ],
    ];
    for extra in variants {
        let mut set = base.clone();
        set.extend(extra.iter().map(|s| s.to_string()));
        let what = format!("iiwa RASMC {extra:?}");
        let t = fixed_equals_heap(&path, &set, &what);
        assert!(t.len() > 900, "{what}: {} rows", t.len());
        // The networks act: joint 1's compensation is not zero and its weights move (the
        // estimate changes from sample to sample).
        let (unn, dz) = (t.column("u_nn_1"), t.column("dz_hat_1"));
        assert!(unn.iter().any(|&x| x.abs() > 1e-3), "{what}: u_nn_1 stays 0");
        assert!(dz.windows(2).filter(|w| w[0] != w[1]).count() > 100, "{what}: dz_hat_1 does not move");
        assert!(t.names().iter().any(|c| c == "s_7"));
    }
}

/// A serial DH chain of `n` joints (links of 4 cm and 1 g, axes turned by ±90°, each drive with a
/// 0.1 kg·m² armature: the joints' inertias stay within a factor 2 of one another up to 12 joints
/// and 7 at 50, so one set of gains suits every joint) under RASMC (`kind = "rasmc"`, the
/// networks' initial weights `w0`, `estimator` appended to `[controller.estimator]`) or SMC
/// (`"smc"`, the same sliding-mode law): every drive behind an asymmetric dead zone (`+0.02`,
/// `−0.03` N·m), `q_d,j = 0.1 sin((1 + 0.02 j) t)`, starting at rest 0.05 rad off the reference.
fn snake(dir: &Path, n: usize, kind: &str, w0: f64, estimator: &str) -> PathBuf {
    // Surface slope c [1/s], K_g [N m s/rad] (K_g / M ≈ 20 to 3 /s), K_s [N m], dead band [N m].
    let (c, kg, ks, d) = (10.0, 2.0, 0.05, 0.02);
    let mut dh = String::from("name = \"snake\"\ngravity = [0.0, 0.0, -9.81]\n");
    for i in 0..n {
        let alpha = if i % 2 == 0 { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
        dh.push_str(&format!(
            "[[links]]\na = 0.04\nalpha = {alpha}\nd = 0.0\nmass = 0.001\ncom = [-0.02, 0.0, 0.0]\ninertia = [2e-8, 1.5e-7, 1.5e-7, 0.0, 0.0, 0.0]\n"
        ));
    }
    std::fs::write(dir.join(format!("snake{n}_dh.toml")), dh).unwrap();
    let list = |v: f64| format!("[{}]", vec![format!("{v:?}"); n].join(", "));
    let each = |f: &dyn Fn(usize) -> String| format!("[{}]", (0..n).map(f).collect::<Vec<_>>().join(", "));
    let mut s = format!(
        "name = \"snake{n}_rasmc\"\ndescription = \"test\"\nduration = 0.5\nseed = 0\n\
         [timing]\ncontrol_period = 0.001\nplant_step = 0.001\nintegration = \"rk4\"\n\
         [plant]\nkind = \"dh\"\nfile = \"snake{n}_dh.toml\"\narmature = {}\ngravity = [0.0, 0.0, -9.81]\n\
         [friction]\ncoulomb = {}\nviscous = {}\n",
        list(0.1),
        list(0.005),
        list(0.01)
    );
    s.push_str(&format!(
        "[disturbance]\nkind = \"sines\"\nsign = \"minus\"\njoints = {}\n",
        each(&|_| "{ offset = 0.0, sines = [] }".into())
    ));
    s.push_str(&format!(
        "[reference]\nkind = \"sines\"\nevaluation = \"recurrence\"\njoints = {}\n",
        each(&|j| format!(
            "{{ offset = 0.0, sines = [{{ amplitude = 0.1, omega = {:?}, phase = 0.0 }}] }}",
            1.0 + 0.02 * j as f64
        ))
    ));
    s.push_str(&format!("[initial]\nq = {}\ndq = {}\n", list(0.05), list(0.0)));
    for _ in 0..n {
        s.push_str(&format!(
            "[[actuator]]\nsaturation = inf\ndead_zone = {{ kind = \"asymmetric\", d_plus = {d:?}, d_minus = {:?}, \
             slope_plus = 1.0, slope_minus = 1.0, curvature_plus = 0.0, curvature_minus = 0.0, negative_branch = \"continuous\" }}\n",
            -1.5 * d
        ));
    }
    s.push_str("[sensor]\nppr = 0\nquadrature = false\nvelocity = \"exact\"\nvelocity_window = 1\ndelay_samples = 0\n");
    s.push_str(&format!(
        "[controller]\nkind = \"{kind}\"\nprecision = \"f64\"\n[controller.nominal]\nplant = {{ kind = \"same_as_plant\" }}\n\
         friction = {{ coulomb = {}, viscous = {} }}\n",
        list(0.0),
        list(0.0),
    ));
    s.push_str(&format!(
        "[controller.sliding]\nc = {}\nkg = {}\nks = {}\nswitching = \"boundary_layer\"\nboundary_layer = {}\nswitching_sign = \"plus\"\n",
        list(c),
        list(kg),
        list(ks),
        list(0.05)
    ));
    if kind == "rasmc" {
        s.push_str(&format!(
        "[controller.estimator]\ncentres = [-0.5, -0.25, 0.0, 0.25, 0.5]\nwidth = 0.25\nwidth_convention = \"two_b_squared\"\n\
         s_gain = {}\nt_gain = {}\nk1 = 0.001\nk2 = 0.001\nw_d0 = {w0:?}\nw_c0 = {w0:?}\n{estimator}\n",
        list(50.0),
        list(50.0),
    ));
    }
    s.push_str(
        "[metrics]\nband = 0.01\nsteady_state_start = 0.5\nbands = [0.01]\n[limits]\nmax_abs_q = 100.0\nmax_abs_dq = 1000.0\n",
    );
    let path = dir.join(format!("snake{n}_rasmc.toml"));
    std::fs::write(&path, s).unwrap();
    path
}

/// The fixed and heap RASMC agree on every fixed size from 2 to 7 joints (DH snakes), with
/// `‖s‖` the Euclidean norm of the whole surface (eq. 25 as printed: the one cross-joint sum
/// besides `‖Ŵ_C‖_F`).
#[test]
fn the_heap_rasmc_equals_the_fixed_rasmc_at_every_fixed_size() {
    let dir = temp("sizes");
    for n in 2..=7 {
        let path = snake(&dir, n, "rasmc", 0.05, "s_norm = \"vector\"\nwc_norm = \"matrix\"");
        let t = fixed_equals_heap(&path, &["duration=0.2".into()], &format!("{n}-joint snake"));
        assert_eq!(t.len(), 201);
        assert_eq!(t.width(), 1 + 9 * n);
    }
}

/// The largest `|q_j − q_d,j|` over the joints at row `k`.
fn worst_error(t: &Trace, n: usize, k: usize) -> f64 {
    let r = t.row(k);
    (0..n).map(|j| (r[1 + 5 * j] - r[3 + 5 * j]).abs()).fold(0.0, f64::max)
}

/// The largest `|s_j|` over the joints at row `k`.
fn worst_surface(t: &Trace, n: usize, k: usize) -> f64 {
    let first = t.index("s_1").unwrap();
    (0..n).map(|j| t.row(k)[first + 4 * j].abs()).fold(0.0, f64::max)
}

/// RASMC on 12 and 50 joints (beyond the fixed sizes: the heap path), every drive behind a dead
/// zone, starting at rest 0.05 rad off the reference (`s_j(0) = −0.4` rad/s): the run completes
/// with a finite trace; the sliding variable and the tracking error fall as the law says (`s`
/// decays at about `K_g / M`, then `e` at `c`: by 0.5 s the largest `|e_j|` is below a tenth of
/// its start on 12 joints, below half on 50, whose base joints swing 7 times the inertia); the
/// networks learn on every joint (the dead-zone estimate `D̂` and the compensation `û_NN` move).
/// And with zero initial weights, which eq. (25) keeps at zero, the same run is SMC's bit for bit
/// (RASMC adds the networks and nothing else).
#[test]
fn rasmc_runs_on_twelve_and_fifty_joints() {
    let dir = temp("long");
    for (n, fall) in [(12, 0.1), (50, 0.5)] {
        let path = snake(&dir, n, "rasmc", 0.05, "s_norm = \"joint\"\nwc_norm = \"matrix\"");
        let b = load(&path, &[]).build_arm(&path.display().to_string()).unwrap();
        assert!(matches!(b, AnyBuilt::Heap(_)), "{n} joints");
        assert_eq!(b.joints(), n);
        let out = b.run();
        let t = &out.trace;
        assert_eq!(out.termination.kind(), "completed", "{n}: {}", out.termination.describe());
        assert_eq!(t.len(), 501);
        assert_eq!(t.width(), 1 + 9 * n);
        assert_eq!(t.names()[1 + 5 * n..1 + 5 * n + 4], ["u_ideal_1", "u_nn_1", "dz_hat_1", "s_1"]);
        assert!((0..t.len()).all(|k| t.row(k).iter().all(|x| x.is_finite())), "{n}: a non-finite entry");
        let (e0, e1) = (worst_error(t, n, 0), worst_error(t, n, 500));
        let (s0, s1) = (worst_surface(t, n, 0), worst_surface(t, n, 500));
        assert!((e0 - 0.05).abs() < 1e-12 && (s0 - 0.4).abs() < 1e-12, "{n}: start e {e0}, s {s0}");
        assert!(e1 < fall * e0, "{n} joints: max |e| {e0} -> {e1} rad in 0.5 s");
        assert!(s1 < 0.5 * s0, "{n} joints: max |s| {s0} -> {s1} rad/s in 0.5 s");
        for j in 1..=n {
            let (dz, unn) = (t.column(&format!("dz_hat_{j}")), t.column(&format!("u_nn_{j}")));
            assert!((dz[500] - dz[1]).abs() > 1e-3, "{n} joints, joint {j}: D̂ {} -> {}", dz[1], dz[500]);
            assert!((unn[500] - unn[1]).abs() > 1e-3, "{n} joints, joint {j}: û_NN {} -> {}", unn[1], unn[500]);
        }
        // Without weights: SMC's trace, column for column.
        let zero = snake(&dir, n, "rasmc", 0.0, "s_norm = \"joint\"\nwc_norm = \"matrix\"");
        let r = load(&zero, &[]).build_arm(&zero.display().to_string()).unwrap().run().trace;
        let smc = snake(&dir, n, "smc", 0.0, "");
        let m = load(&smc, &[]).build_arm(&smc.display().to_string()).unwrap().run().trace;
        assert_eq!(m.width(), 1 + 6 * n);
        assert_eq!(r.len(), m.len());
        for name in m.names() {
            let (a, b) = (r.column(name), m.column(name));
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "{n} joints: {name} differs");
        }
        assert!(r.column(&format!("u_nn_{n}")).iter().all(|&x| x == 0.0));
    }
}
