//! Build script of the firmware:
//!
//! 1. puts the board's memory layout where the linker (driven by cortex-m-rt's `link.x`) finds it
//!    as `memory.x`: `memory-stm32f4.x` (an STM32F4-class part) by default (no file named `memory.x` lives in this folder: the linker would find it before `OUT_DIR`), `memory-mps2-an386.x` with the
//!    `mps2-an386` feature (QEMU's MPS2-AN386 board, for processor-in-the-loop runs);
//! 2. loads the scenario (default `../scenarios/ffsgr_rasmc.toml`, or the file named by the
//!    `DZLAB_SCENARIO` environment variable) with the simulator's own code,
//!    `dzlab_sim::Scenario::load` then `Scenario::build` (the same parsing and validation as
//!    `dzlab run`), and writes `controller.rs` into `OUT_DIR`: the core constructor calls that
//!    rebuild the validated RASMC the simulator would run (`AnyController::Rasmc`), every value read
//!    from that runtime object (gains, RBF centres, nominal model, period) except the RBF width and
//!    its convention, which a built layer does not keep (read from the validated
//!    `[controller.estimator]`). Floats are written with `{:?}`,
//!    which parses back to the same bits. Before writing, the script rebuilds the controller on the
//!    host by the very calls it writes and checks it equals the simulator's.
//!
//! A PD scenario (`kind = "pd"`, with or without gravity compensation) is written the same way
//! (`Pd::new` with the gains and the nominal model). A bad file stops the build with the
//! simulator's one-line error (file and field), and so does a controller other than RASMC or PD.

use dzlab_core::Vector;
use dzlab_core::actuator::Friction;
use dzlab_core::control::{NominalModel, Pd, Rasmc, SlidingModeLaw, SlidingSurface, Switching, SwitchingSign};
use dzlab_core::dynamics::{G1Form, TwoLinkArm};
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};
use dzlab_sim::Scenario;
use dzlab_sim::scenario::{AnyController, WidthConventionSpec};
use std::{env, fs, path::Path, path::PathBuf, process};

/// The RASMC type the firmware runs (`main.rs` and the generated code use 2 joints).
type Ctrl = Rasmc<2, TwoLinkArm>;
/// The PD type the firmware runs.
type PdCtrl = Pd<2, TwoLinkArm>;

/// A scenario's controller, as loaded.
enum Loaded {
    Rasmc(Box<Ctrl>, [LayerArgs; 4]),
    Pd(PdCtrl, f64),
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let memory =
        if env::var_os("CARGO_FEATURE_MPS2_AN386").is_some() { "memory-mps2-an386.x" } else { "memory-stm32f4.x" };
    fs::copy(memory, out.join("memory.x")).expect("copy the memory layout");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory-stm32f4.x");
    println!("cargo:rerun-if-changed=memory-mps2-an386.x");

    let path = env::var("DZLAB_SCENARIO").unwrap_or_else(|_| "../scenarios/ffsgr_rasmc.toml".into());
    println!("cargo:rerun-if-env-changed=DZLAB_SCENARIO");
    println!("cargo:rerun-if-changed={path}");
    let code = match load(&path).unwrap_or_else(|e| fail(&e.to_string())) {
        Loaded::Rasmc(ctrl, layers) => {
            if rebuild(&ctrl, &layers).as_ref() != Ok(&*ctrl) {
                fail(&format!("{path}: build.rs cannot rebuild this controller by the core's constructors"));
            }
            source(&path, &ctrl, &layers)
        }
        Loaded::Pd(pd, period) => {
            if rebuild_pd(&pd).as_ref() != Ok(&pd) {
                fail(&format!("{path}: build.rs cannot rebuild this controller by the core's constructors"));
            }
            source_pd(&path, &pd, period)
        }
    };
    fs::write(out.join("controller.rs"), code).expect("write controller.rs");
}

/// Stops the build with one line, which cargo prints first as `error: dzlab-firmware@…: message`
/// (`cargo::error`, cargo ≥ 1.84).
fn fail(message: &str) -> ! {
    println!("cargo::error={message}");
    process::exit(1)
}

/// The scenario's controller, loaded and validated exactly as the simulator does, with the
/// arguments of its RBF layers. A built `RbfLayer` keeps `1/den` per node, not the width `b` and
/// its convention, so those two come from the validated scenario (`[controller.estimator]`);
/// [`rebuild`] then checks that the layers they give equal the controller's, bit for bit.
fn load(path: &str) -> Result<Loaded, BuildError> {
    let scenario = Scenario::load(Path::new(path), &[])?;
    let built = scenario.build(path)?;
    let ctrl = match built.controller {
        AnyController::Rasmc(ctrl) => ctrl,
        AnyController::Pd(pd) => return Ok(Loaded::Pd(pd, built.sim.control_period)),
        _ => return Err(BuildError::NotRasmc { file: path.into(), kind: built.kind.as_str() }),
    };
    let est = scenario.controller.estimator.as_ref().expect("a validated RASMC has [controller.estimator]");
    let convention = match est.width_convention {
        WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
        WidthConventionSpec::BSquared => WidthConvention::BSquared,
    };
    let layers = layers_of(&ctrl).map(|l| LayerArgs { centres: l.centres().to_vec(), width: est.width, convention });
    Ok(Loaded::Rasmc(Box::new(ctrl), layers))
}

/// Why the build stops.
#[derive(Debug, thiserror::Error)]
enum BuildError {
    /// The scenario failed to load or validate (the simulator's one-line message).
    #[error(transparent)]
    Scenario(#[from] dzlab_sim::ScenarioError),
    /// Neither a RASMC nor a PD scenario.
    #[error("{file}: the controller is {kind}; the firmware runs rasmc or pd")]
    NotRasmc {
        /// Scenario file.
        file: String,
        /// Its controller kind.
        kind: &'static str,
    },
}

/// The arguments of `RbfLayer::new` for one layer: the centres, one width, the convention.
#[derive(Debug, Clone, PartialEq)]
struct LayerArgs {
    centres: Vec<f64>,
    width: f64,
    convention: WidthConvention,
}

impl LayerArgs {
    fn build(&self) -> Result<RbfLayer, dzlab_core::ParamError> {
        RbfLayer::new(&self.centres, &[self.width], self.convention)
    }
}

/// The layers of the controller in the order estimator, compensator of joint 0, then of joint 1.
fn layers_of(c: &Ctrl) -> [&RbfLayer; 4] {
    [&c.nn[0].estimator, &c.nn[0].compensator, &c.nn[1].estimator, &c.nn[1].compensator]
}

/// The controller rebuilt on the host by the constructor calls [`source`] writes.
fn rebuild(c: &Ctrl, layers: &[LayerArgs; 4]) -> Result<Ctrl, dzlab_core::ParamError> {
    let (m, f, law) = (&c.law.nominal.model, &c.law.nominal.friction, &c.law);
    let nominal = NominalModel {
        model: TwoLinkArm::new(m.m1, m.m2, m.l1, m.l2, m.g, m.g1_form)?,
        friction: Friction::new(f.coulomb, f.viscous)?,
    };
    let law = SlidingModeLaw {
        surface: SlidingSurface { c: law.surface.c },
        kg: law.kg,
        ks: law.ks,
        switching: law.switching,
        sign: law.sign,
        nominal,
    };
    let built: Vec<RbfLayer> = layers.iter().map(LayerArgs::build).collect::<Result<_, _>>()?;
    let nn = |j: usize| DeadZoneNn { estimator: built[2 * j], compensator: built[2 * j + 1], ..c.nn[j] };
    Rasmc::new(law, [nn(0), nn(1)], c.s_norm, c.wc_norm, c.dt)
}

/// The model's constructor call, as written and as run.
fn arm_source(m: &TwoLinkArm) -> String {
    let g1 = match m.g1_form {
        G1Form::Standard => "G1Form::Standard",
        G1Form::AsPrinted => "G1Form::AsPrinted",
    };
    format!("TwoLinkArm::new({}, {}, {}, {}, {}, {g1})?", num(m.m1), num(m.m2), num(m.l1), num(m.l2), num(m.g))
}

/// The PD controller rebuilt on the host by the constructor calls [`source_pd`] writes.
fn rebuild_pd(c: &PdCtrl) -> Result<PdCtrl, dzlab_core::ParamError> {
    let gravity = match &c.gravity_compensation {
        Some(m) => Some(TwoLinkArm::new(m.m1, m.m2, m.l1, m.l2, m.g, m.g1_form)?),
        None => None,
    };
    Pd::new(c.kp, c.kd, gravity)
}

/// The text of `controller.rs` for a PD scenario: [`rebuild_pd`], written out.
fn source_pd(path: &str, c: &PdCtrl, period: f64) -> String {
    let gravity = match &c.gravity_compensation {
        Some(m) => format!("Some({})", arm_source(m)),
        None => "None".into(),
    };
    format!(
        r#"// Generated by build.rs from {path}: its controller, every value from the file.

/// Control period \[s\] (the scenario's `timing.control_period`).
pub const PERIOD: f64 = {period};

/// The controller type.
pub type Ctrl = Pd<2, TwoLinkArm>;

/// The controller of `{path}`, or the field the core's constructors reject.
pub fn controller() -> Result<Ctrl, ParamError> {{
    let v = |a: [f64; 2]| Vector::<2>::new(a[0], a[1]);
    Pd::new(v({kp}), v({kd}), {gravity})
}}
"#,
        period = num(period),
        kp = vec2(&c.kp),
        kd = vec2(&c.kd),
    )
}

/// A float as a Rust literal that parses back to the same bits (the runtime values are validated
/// finite; the others are written as the named constants).
fn num(x: f64) -> String {
    match x {
        x if x.is_nan() => "f64::NAN".into(),
        f64::INFINITY => "f64::INFINITY".into(),
        f64::NEG_INFINITY => "f64::NEG_INFINITY".into(),
        x => format!("{x:?}"),
    }
}

fn list(a: &[f64]) -> String {
    format!("[{}]", a.iter().map(|&x| num(x)).collect::<Vec<_>>().join(", "))
}

fn vec2(v: &Vector<2>) -> String {
    list(v.as_slice())
}

/// `a` where both joints have it, else `[a, b][j]`.
fn per_joint(a: String, b: String) -> String {
    if a == b { a } else { format!("[{a}, {b}][j]") }
}

/// The text of `controller.rs`: [`rebuild`], written out.
fn source(path: &str, c: &Ctrl, layers: &[LayerArgs; 4]) -> String {
    let (m, f, law) = (&c.law.nominal.model, &c.law.nominal.friction, &c.law);
    let g1 = match m.g1_form {
        G1Form::Standard => "G1Form::Standard",
        G1Form::AsPrinted => "G1Form::AsPrinted",
    };
    let switching = match law.switching {
        Switching::Sign => "Switching::Sign".to_string(),
        Switching::BoundaryLayer(phi) => format!("Switching::BoundaryLayer(v({}))", vec2(&phi)),
    };
    let sign = match law.sign {
        SwitchingSign::Plus => "SwitchingSign::Plus",
        SwitchingSign::AsPrinted => "SwitchingSign::AsPrinted",
    };
    let s_norm = match c.s_norm {
        SNorm::Joint => "SNorm::Joint",
        SNorm::Vector => "SNorm::Vector",
    };
    let wc_norm = match c.wc_norm {
        WcNorm::Matrix => "WcNorm::Matrix",
        WcNorm::Joint => "WcNorm::Joint",
    };
    let new_layer = |l: &LayerArgs| {
        let convention = match l.convention {
            WidthConvention::TwoBSquared => "WidthConvention::TwoBSquared",
            WidthConvention::BSquared => "WidthConvention::BSquared",
        };
        format!("RbfLayer::new(&{}, &[{}], {convention})?", list(&l.centres), num(l.width))
    };
    // One `layer` when all four are the same arguments, else `layers[i]` for each distinct one.
    let mut distinct: Vec<&LayerArgs> = Vec::new();
    let index: Vec<usize> = layers
        .iter()
        .map(|l| {
            distinct.iter().position(|d| *d == l).unwrap_or_else(|| {
                distinct.push(l);
                distinct.len() - 1
            })
        })
        .collect();
    let layers_let = match distinct[..] {
        [one] => format!("let layer = {};", new_layer(one)),
        _ => format!("let layers = [{}];", distinct.iter().map(|l| new_layer(l)).collect::<Vec<_>>().join(", ")),
    };
    let name = |i: usize| if distinct.len() == 1 { "layer".to_string() } else { format!("layers[{i}]") };
    let nn = |field: fn(&DeadZoneNn) -> f64| per_joint(num(field(&c.nn[0])), num(field(&c.nn[1])));
    format!(
        r#"// Generated by build.rs from {path}: its controller, every value from the file.

/// Control period \[s\] (the controller's period, `Rasmc::dt`).
pub const PERIOD: f64 = {period};

/// The controller type.
pub type Ctrl = Rasmc<2, TwoLinkArm>;

/// The controller of `{path}`, or the field the core's constructors reject.
pub fn controller() -> Result<Ctrl, ParamError> {{
    let v = |a: [f64; 2]| Vector::<2>::new(a[0], a[1]);
    let nominal = NominalModel {{
        model: TwoLinkArm::new({m1}, {m2}, {l1}, {l2}, {g}, {g1})?,
        friction: Friction::new({coulomb}, {viscous})?,
    }};
    let law = SlidingModeLaw {{
        surface: SlidingSurface {{ c: v({c}) }},
        kg: v({kg}),
        ks: v({ks}),
        switching: {switching},
        sign: {sign},
        nominal,
    }};
    {layers_let}
    let (s_gain, t_gain) = ({s_gain}, {t_gain});
    let nn = |j: usize| DeadZoneNn {{
        estimator: {estimator},
        compensator: {compensator},
        s_gain: s_gain[j],
        t_gain: t_gain[j],
        k1: {k1},
        k2: {k2},
        w_d0: {w_d0},
        w_c0: {w_c0},
    }};
    Rasmc::new(law, [nn(0), nn(1)], {s_norm}, {wc_norm}, PERIOD)
}}
"#,
        period = num(c.dt),
        m1 = num(m.m1),
        m2 = num(m.m2),
        l1 = num(m.l1),
        l2 = num(m.l2),
        g = num(m.g),
        coulomb = list(&f.coulomb),
        viscous = list(&f.viscous),
        c = vec2(&law.surface.c),
        kg = vec2(&law.kg),
        ks = vec2(&law.ks),
        s_gain = list(&[c.nn[0].s_gain, c.nn[1].s_gain]),
        t_gain = list(&[c.nn[0].t_gain, c.nn[1].t_gain]),
        estimator = per_joint(name(index[0]), name(index[2])),
        compensator = per_joint(name(index[1]), name(index[3])),
        k1 = nn(|n| n.k1),
        k2 = nn(|n| n.k2),
        w_d0 = nn(|n| n.w_d0),
        w_c0 = nn(|n| n.w_c0),
    )
}
