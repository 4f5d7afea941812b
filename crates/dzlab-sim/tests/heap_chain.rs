//! Chains beyond the fixed sizes (issue 9, item 4): the heap-sized path runs any joint count from
//! a URDF or DH file, gives the fixed-size path's trace bit for bit where both exist (up to 7
//! joints), and refuses what it does not run naming the field.

use dzlab_sim::Scenario;
use dzlab_sim::scenario::{AnyBuilt, MAX_HEAP_JOINTS};
use dzlab_sim::trace::Trace;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-heap-chain-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(path: &Path, set: &[String]) -> Scenario {
    Scenario::load(path, set).unwrap_or_else(|e| panic!("{e}"))
}

fn bits(t: &Trace) -> Vec<Vec<u64>> {
    (0..t.len()).map(|k| t.row(k).iter().map(|x| x.to_bits()).collect()).collect()
}

/// `iiwa_pd.toml` (7 joints), and the same with Coulomb and viscous friction, a disturbance on
/// every joint added to the input, dead zones and saturation, a directly evaluated reference, two
/// plant sub-steps per period and no gravity compensation, and behind sensors (encoder,
/// differentiated velocity, delay): the heap path's trace equals the fixed-size path's bit for
/// bit, row by row.
#[test]
fn the_heap_path_equals_the_fixed_path_bit_for_bit() {
    let file = root().join("scenarios/iiwa_pd.toml");
    let variants: Vec<Vec<String>> = vec![
        vec!["duration=3.0".into()],
        vec![
            "duration=2.0".into(),
            "timing.plant_step=0.0005".into(),
            "friction.coulomb=[0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.02]".into(),
            "friction.viscous=[1.0, 1.0, 0.5, 0.5, 0.2, 0.1, 0.05]".into(),
            "controller.pd.gravity_compensation=false".into(),
            "actuator[2].dead_zone={ kind = \"asymmetric\", d_plus = 2.0, d_minus = -3.0, slope_plus = 1.2, slope_minus = 0.9, curvature_plus = 0.01, curvature_minus = 0.0, negative_branch = \"continuous\" }"
                .into(),
            "actuator[0].saturation=60.0".into(),
        ],
        // The measurement stage: quantised angles, differentiated velocities, a delay.
        vec![
            "duration=2.0".into(),
            "sensor.ppr=5000".into(),
            "sensor.quadrature=true".into(),
            "sensor.velocity=\"backward_difference\"".into(),
            "sensor.velocity_window=2".into(),
            "sensor.delay_samples=3".into(),
        ],
        vec!["duration=1.0".into(), "sensor.ppr=2048".into(), "sensor.delay_samples=1".into()],
    ];
    for set in &variants {
        let s = load(&file, set);
        let name = file.display().to_string();
        let fixed = s.build_arm(&name).unwrap();
        assert!(matches!(fixed, AnyBuilt::Chain7(_)));
        let heap = s.build_heap_arm(&name).unwrap();
        let (a, b) = (fixed.run(), heap.run());
        assert_eq!(a.termination, b.termination, "{set:?}");
        assert_eq!(a.trace.names(), b.trace.names());
        assert!(a.trace.len() > 1000);
        assert_eq!(bits(&a.trace), bits(&b.trace), "{set:?}: the heap-sized trace differs from the fixed-size one");
    }
}

/// A `table` reference (a CSV of time and seven joint columns, natural cubic splines onto the
/// control grid): the heap path samples the same table as the fixed path, bit for bit.
#[test]
fn a_table_reference_agrees_too() {
    let dir = temp("table");
    let csv = dir.join("ref.csv");
    let mut text = String::from("t,a,b,c,d,e,f,g\n");
    for i in 0..=45 {
        let t = i as f64 * 0.05;
        let row: Vec<String> =
            (0..7).map(|j| format!("{}", 0.3 * (t * (1.0 + 0.2 * j as f64)).sin() + 0.05 * j as f64)).collect();
        text.push_str(&format!("{t},{}\n", row.join(",")));
    }
    std::fs::write(&csv, text).unwrap();
    let file = root().join("scenarios/iiwa_pd.toml");
    let set = vec![
        "duration=2.0".to_string(),
        format!(
            "reference={{ kind = \"table\", file = {:?}, time = \"t\", columns = [\"a\", \"b\", \"c\", \"d\", \"e\", \"f\", \"g\"] }}",
            csv.display().to_string()
        ),
    ];
    let s = load(&file, &set);
    let name = file.display().to_string();
    let (a, b) = (s.build_arm(&name).unwrap().run(), s.build_heap_arm(&name).unwrap().run());
    assert_eq!(a.termination.kind(), "completed");
    assert!(a.trace.len() > 1000);
    assert_eq!(bits(&a.trace), bits(&b.trace), "the heap path's table reference differs");
    // The reference column is the table's spline, not a constant.
    let qref = |k: usize| a.trace.row(k)[3];
    assert!(
        (qref(0) - 0.0).abs() < 1e-12 && (qref(1000) - 0.3 * 1f64.sin()).abs() < 1e-3,
        "{} {}",
        qref(0),
        qref(1000)
    );
}

/// A disturbance entering with `sign = "plus"` and a reference evaluated directly, as tagged
/// tables, on the heap and fixed paths alike.
#[test]
fn tagged_disturbance_and_direct_reference_agree_too() {
    let dir = temp("tagged");
    let text = std::fs::read_to_string(root().join("scenarios/iiwa_pd.toml")).unwrap();
    let text =
        text.replace("\"../models/iiwa14_class.urdf\"", &format!("{:?}", root().join("models/iiwa14_class.urdf")));
    // Replace the [[disturbance]] and [[reference]] lists by tagged tables.
    let mut kept = String::new();
    let mut skip = false;
    for line in text.lines() {
        if line.starts_with("[[disturbance]]") || line.starts_with("[[reference]]") {
            skip = true;
            continue;
        }
        if skip && line.starts_with('[') {
            skip = false;
        }
        if !skip {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    let joints = |f: &dyn Fn(usize) -> String| (0..7).map(f).collect::<Vec<_>>().join(", ");
    kept.push_str(&format!(
        "[disturbance]\nkind = \"sines\"\nsign = \"plus\"\njoints = [{}]\n[reference]\nkind = \"sines\"\nevaluation = \"direct\"\njoints = [{}]\n",
        joints(&|j| format!("{{ offset = 0.1, sines = [{{ amplitude = {}, omega = 3.0, phase = 0.5 }}] }}", 1.0 + j as f64)),
        joints(&|j| format!("{{ offset = 0.2, sines = [{{ amplitude = 0.5, omega = {}, phase = 0.0 }}] }}", 1.0 + 0.1 * j as f64)),
    ));
    let path = dir.join("tagged.toml");
    std::fs::write(&path, kept).unwrap();
    let s = load(&path, &["duration=2.0".into()]);
    let name = path.display().to_string();
    let (a, b) = (s.build_arm(&name).unwrap().run(), s.build_heap_arm(&name).unwrap().run());
    assert_eq!(a.termination.kind(), "completed");
    assert_eq!(bits(&a.trace), bits(&b.trace));
}

/// A serial DH chain of `n` joints (links of 4 cm, axes turned by ±90°), PD with gravity
/// compensation, at rest: the scenario text.
fn snake(dir: &Path, n: usize, controller: &str) -> PathBuf {
    let mut dh = String::from("name = \"snake\"\ngravity = [0.0, 0.0, -9.81]\n");
    for i in 0..n {
        let alpha = if i % 2 == 0 { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
        dh.push_str(&format!(
            "[[links]]\na = 0.04\nalpha = {alpha}\nd = 0.0\nmass = 0.1\ncom = [-0.02, 0.0, 0.0]\ninertia = [2e-6, 1.5e-5, 1.5e-5, 0.0, 0.0, 0.0]\n"
        ));
    }
    std::fs::write(dir.join("snake.toml"), dh).unwrap();
    let list = |v: &str| format!("[{}]", vec![v; n].join(", "));
    let mut s = format!(
        "name = \"snake{n}\"\ndescription = \"test\"\nduration = 0.05\nseed = 0\n\
         [timing]\ncontrol_period = 0.001\nplant_step = 0.001\nintegration = \"rk4\"\n\
         [plant]\nkind = \"dh\"\nfile = \"snake.toml\"\narmature = {}\ngravity = [0.0, 0.0, -9.81]\n\
         [friction]\ncoulomb = {}\nviscous = {}\n",
        list("1e-4"),
        list("0.0"),
        list("0.001")
    );
    s.push_str(&format!(
        "[disturbance]\nkind = \"sines\"\nsign = \"minus\"\njoints = {}\n",
        list("{ offset = 0.0, sines = [] }")
    ));
    s.push_str(&format!(
        "[reference]\nkind = \"sines\"\nevaluation = \"recurrence\"\njoints = {}\n",
        list("{ offset = 0.0, sines = [{ amplitude = 0.1, omega = 1.0, phase = 0.0 }] }")
    ));
    s.push_str(&format!("[initial]\nq = {}\ndq = {}\n", list("0.0"), list("0.0")));
    for _ in 0..n {
        s.push_str("[[actuator]]\nsaturation = inf\ndead_zone = { kind = \"none\" }\n");
    }
    s.push_str("[sensor]\nppr = 0\nquadrature = false\nvelocity = \"exact\"\nvelocity_window = 1\ndelay_samples = 0\n");
    s.push_str(&format!(
        "[controller]\nkind = \"{controller}\"\nprecision = \"f64\"\n[controller.nominal]\nplant = {{ kind = \"same_as_plant\" }}\n\
         friction = {{ coulomb = {}, viscous = {} }}\n",
        list("0.0"),
        list("0.0"),
    ));
    if controller == "smc" || controller == "rasmc" {
        s.push_str(&format!(
            "[controller.sliding]\nc = {}\nkg = {}\nks = {}\nswitching = \"boundary_layer\"\nboundary_layer = {}\nswitching_sign = \"plus\"\n",
            list("20.0"),
            list("0.05"),
            list("0.01"),
            list("0.1")
        ));
        if controller == "rasmc" {
            s.push_str(&format!(
                "[controller.estimator]\ncentres = [-1.0, 0.0, 1.0]\nwidth = 1.0\nwidth_convention = \"two_b_squared\"\n\
                 s_gain = {}\nt_gain = {}\nk1 = 0.001\nk2 = 0.001\nw_d0 = 0.0\nw_c0 = 0.0\ns_norm = \"joint\"\nwc_norm = \"matrix\"\n",
                list("1.0"),
                list("1.0")
            ));
        }
    } else if controller == "discrete_pd" {
        s.push_str(&format!(
            "[controller.discrete_pd]\nkp = {}\nkd = {}\npadding = \"hold\"\n",
            list("1.0"),
            list("0.05")
        ));
    } else {
        s.push_str(&format!(
            "[controller.pd]\nkp = {}\nkd = {}\ngravity_compensation = true\n",
            list("1.0"),
            list("0.05")
        ));
    }
    s.push_str("[metrics]\nband = 0.05\nsteady_state_start = 0.5\nbands = [0.05]\n[limits]\nmax_abs_q = 1000.0\nmax_abs_dq = 1000.0\n");
    let path = dir.join(format!("snake{n}.toml"));
    std::fs::write(&path, s).unwrap();
    path
}

/// `iiwa_pd.toml` under the sliding-mode law (eqs. 27–31: `f₀` from the exact nominal model,
/// boundary layer, and the same with `sgn` as printed and nominal friction, behind sensors): the
/// heap path's command and surface `s_j` equal the fixed-size [`dzlab_core::control::Smc`]'s bit
/// for bit.
#[test]
fn the_heap_smc_equals_the_fixed_smc_bit_for_bit() {
    let dir = temp("smc");
    let text = std::fs::read_to_string(root().join("scenarios/iiwa_pd.toml")).unwrap();
    let text =
        text.replace("\"../models/iiwa14_class.urdf\"", &format!("{:?}", root().join("models/iiwa14_class.urdf")));
    let a = text.find("[controller.pd]").unwrap();
    let b = text.find("[metrics]").unwrap();
    let sliding = "[controller.sliding]\nc = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]\n\
                   kg = [30.0, 30.0, 15.0, 15.0, 5.0, 3.0, 1.0]\nks = [1.0, 1.0, 0.5, 0.5, 0.2, 0.1, 0.05]\n\
                   switching = \"boundary_layer\"\nboundary_layer = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]\n\
                   switching_sign = \"plus\"\n\n";
    let smc = format!("{}{sliding}{}", &text[..a], &text[b..]).replace("kind = \"pd\"", "kind = \"smc\"");
    let path = dir.join("iiwa_smc.toml");
    std::fs::write(&path, smc).unwrap();
    let name = path.display().to_string();
    for set in [
        vec!["duration=2.0".to_string()],
        vec![
            "duration=1.0".into(),
            "controller.sliding.switching=\"sign\"".into(),
            "controller.sliding.switching_sign=\"as_printed\"".into(),
            "controller.nominal.friction={ coulomb = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1], viscous = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2] }".into(),
            "sensor.ppr=5000".into(),
            "sensor.velocity=\"backward_difference\"".into(),
            "sensor.delay_samples=1".into(),
        ],
    ] {
        let s = load(&path, &set);
        let fixed = s.build_arm(&name).unwrap();
        assert!(matches!(fixed, AnyBuilt::Chain7(_)));
        let (a, b) = (fixed.run(), s.build_heap_arm(&name).unwrap().run());
        assert_eq!(a.termination, b.termination, "{set:?}");
        assert_eq!(a.trace.names(), b.trace.names());
        assert!(a.trace.names().iter().any(|c| c == "s_7"));
        assert!(a.trace.len() > 1000);
        assert_eq!(bits(&a.trace), bits(&b.trace), "{set:?}: the heap SMC's trace differs from the fixed SMC's");
    }
}

/// 50 and 1000 joints run (the heap path, no stack of their size); with gravity compensation of
/// the exact model and a reference starting at rest at `q = 0`, the chain stays near it. The
/// sliding-mode law on 50 joints too.
#[test]
fn fifty_and_a_thousand_joint_chains_run() {
    let dir = temp("snakes");
    for n in [50, 1000] {
        let path = snake(&dir, n, "pd");
        let s = load(&path, &[]);
        let b = s.build_arm(&path.display().to_string()).unwrap();
        assert!(matches!(b, AnyBuilt::Heap(_)), "{n} joints");
        assert_eq!(b.joints(), n);
        let out = b.run();
        assert_eq!(out.termination.kind(), "completed", "{n}: {}", out.termination.describe());
        assert_eq!(out.trace.len(), 51);
        assert_eq!(out.trace.width(), 1 + 5 * n);
        let last = out.trace.row(50);
        let worst = (0..n).map(|j| (last[1 + 5 * j] - last[3 + 5 * j]).abs()).fold(0.0, f64::max);
        assert!(worst < 0.01, "{n} joints: |q - q_d| up to {worst} rad after 50 ms");
    }
    let path = snake(&dir, 50, "smc");
    let out = load(&path, &[]).build_arm(&path.display().to_string()).unwrap().run();
    assert_eq!(out.termination.kind(), "completed", "{}", out.termination.describe());
    assert_eq!(out.trace.width(), 1 + 6 * 50);
    let last = out.trace.row(50);
    let worst = (0..50).map(|j| (last[1 + 5 * j] - last[3 + 5 * j]).abs()).fold(0.0, f64::max);
    assert!(worst < 0.01, "SMC, 50 joints: |q - q_d| up to {worst} rad after 50 ms");
}

/// What the heap path does not run is one line naming the file, the field and what is allowed;
/// a chain beyond [`MAX_HEAP_JOINTS`] too.
#[test]
fn the_heap_path_refuses_what_it_does_not_run() {
    let dir = temp("refusals");
    let path = snake(&dir, 12, "discrete_pd");
    let name = path.display().to_string();
    let e = Scenario::load(&path, &[]).and_then(|s| s.build_arm(&name)).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{name}: `controller.kind` = \"discrete_pd\": allowed \"pd\", \"smc\" or \"rasmc\" for a chain of 12 joints"
        )),
        "{e}"
    );
    assert!(!e.contains('\n'));
    for kind in ["pd", "rasmc"] {
        let path = snake(&dir, 12, kind);
        for (set, field) in [
            ("controller.precision=\"f32\"", "controller.precision"),
            ("timing.integration=\"discrete_eq10\"", "timing.integration"),
        ] {
            let e = Scenario::load(&path, &[set.into()]).and_then(|s| s.build_arm(&name)).unwrap_err().to_string();
            assert!(e.starts_with(&format!("{name}: `{field}`")), "{kind} {set}: {e}");
            assert!(e.contains("for a chain of 12 joints"), "{kind} {set}: {e}");
        }
    }
    // Beyond the limit, and far beyond it: refused by the count alone, before the mass-matrix
    // validation (O(n³) time, O(n²) memory: 20 000 joints would take minutes and gigabytes).
    for n in [MAX_HEAP_JOINTS + 1, 20_000] {
        let big = snake(&dir, n, "pd");
        let e =
            Scenario::load(&big, &[]).and_then(|s| s.build_arm(&big.display().to_string())).unwrap_err().to_string();
        assert!(
            e.contains("`plant.file`")
                && e.contains(&format!("with {n} joints: allowed at most {MAX_HEAP_JOINTS} movable joints")),
            "{e}"
        );
    }
}

/// The heap chain's algorithms agree with one another beyond 7 joints: on the 50-joint snake,
/// `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ` for `q̈ = ABA(q, q̇, τ)`, and RNEA of that `q̈` gives `τ` back.
#[test]
fn heap_algorithms_agree_on_fifty_joints() {
    use dzlab_core::dynamics::chain::{ChainDataDyn, heap};
    let text = std::fs::read_to_string(root().join("models/snake50_dh.toml")).unwrap();
    let mut m = dzlab_sim::urdf::DhSpec::from_toml_str(&text, "snake50_dh.toml").unwrap().model_dyn().unwrap();
    let n = m.dof();
    m.armature = vec![1e-4; n];
    let mut d = ChainDataDyn::new(n);
    let q: Vec<f64> = (0..n).map(|j| 0.3 * ((j as f64) * 0.7).sin()).collect();
    let dq: Vec<f64> = (0..n).map(|j| 0.5 * ((j as f64) * 1.3).cos()).collect();
    let tau: Vec<f64> = (0..n).map(|j| 0.1 * ((j as f64) * 0.4).sin()).collect();
    let ddq = heap::aba(&m, &mut d, &q, &dq, &tau).to_vec();
    let mass = heap::crba(&m, &mut d, &q).clone();
    let c = heap::coriolis_matrix(&m, &mut d, &q, &dq).clone();
    let g = heap::gravity(&m, &mut d, &q).to_vec();
    let back = heap::rnea(&m, &mut d, &q, &dq, &ddq).to_vec();
    let scale = tau.iter().chain(&g).fold(0.0f64, |a, x| a.max(x.abs()));
    for i in 0..n {
        let lhs: f64 = (0..n).map(|j| mass[(i, j)] * ddq[j] + c[(i, j)] * dq[j]).sum::<f64>() + g[i];
        assert!((lhs - tau[i]).abs() < 1e-8 * scale, "joint {i}: M q'' + C q' + G = {lhs}, tau = {}", tau[i]);
        assert!((back[i] - tau[i]).abs() < 1e-8 * scale, "joint {i}: RNEA(ABA) = {}, tau = {}", back[i], tau[i]);
    }
}

/// `Ṁ − 2C` is skew (the property seed 000's sliding-mode proof uses): `Ṁ = C + Cᵀ`, with `Ṁ` by
/// central differences along `q̇`, on the 50-joint snake.
#[test]
fn heap_coriolis_matrix_has_the_skew_property() {
    use dzlab_core::dynamics::chain::{ChainDataDyn, heap};
    let text = std::fs::read_to_string(root().join("models/snake50_dh.toml")).unwrap();
    let m = dzlab_sim::urdf::DhSpec::from_toml_str(&text, "snake50_dh.toml").unwrap().model_dyn().unwrap();
    let n = m.dof();
    let mut d = ChainDataDyn::new(n);
    let q: Vec<f64> = (0..n).map(|j| 0.3 * ((j as f64) * 0.7).sin()).collect();
    let dq: Vec<f64> = (0..n).map(|j| 0.5 * ((j as f64) * 1.3).cos()).collect();
    let eps = 1e-6;
    let shifted = |s: f64| q.iter().zip(&dq).map(|(q, v)| q + s * eps * v).collect::<Vec<f64>>();
    let mp = heap::crba(&m, &mut d, &shifted(1.0)).clone();
    let mm = heap::crba(&m, &mut d, &shifted(-1.0)).clone();
    let c = heap::coriolis_matrix(&m, &mut d, &q, &dq).clone();
    let mut worst = 0.0f64;
    let mut scale = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let mdot = (mp[(i, j)] - mm[(i, j)]) / (2.0 * eps);
            worst = worst.max((mdot - c[(i, j)] - c[(j, i)]).abs());
            scale = scale.max(mdot.abs());
        }
    }
    assert!(worst < 1e-6 * scale.max(1.0), "max |dM/dt - C - C^T| = {worst} (max |dM/dt| = {scale})");
}
