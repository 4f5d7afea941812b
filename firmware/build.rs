//! Build script of the firmware:
//!
//! 1. puts the board's memory layout where the linker (driven by cortex-m-rt's `link.x`) finds it
//!    as `memory.x`: `memory-stm32f4.x` (an STM32F4-class part) by default (no file named `memory.x` lives in this folder: the linker would find it before `OUT_DIR`), `memory-mps2-an386.x` with the
//!    `mps2-an386` feature (QEMU's MPS2-AN386 board, for processor-in-the-loop runs); with the
//!    `stm32f4` feature (a real STM32F405/407) it also links defmt's `defmt.x`;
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
//! (`Pd::new` with the gains and the nominal model), and so is an SMC scenario (`kind = "smc"`: eq. 31
//! without the networks, `Smc { law }` with the law's nominal model through the core's validating
//! constructors). A bad file stops the build with the simulator's one-line error (file and
//! field), and so does a controller other than RASMC, SMC or PD.
//!
//! **Identity.** `controller.rs` also gets `IDENTITY`, `dzlab_wire::identity_of` of the resolved
//! controller and its control period (the value `dzlab pil` computes from the scenario it runs),
//! `PERIOD_S` and `KIND`: the board's answer to the session hello (`dzlab-wire`, "Session
//! handshake"). It also gets `SCENARIO_TOML`, the resolved scenario between markers (kept in
//! flash, ≈ 2 KB), from which `dzlab pil --firmware ELF` names a differing parameter.
//!
//! **Precision.** Without features the board runs the core in `f64` (`dzlab-core`, software
//! floating point on the M4F); with `--features f32` it runs the core's single-precision build
//! (`dzlab-core-f32`, the M4F's FPU), and the scenario must say so (`[controller] precision =
//! "f32"`): the script then writes the single-precision controller the simulator lowers from the
//! file (`dzlab_sim::precision`), its `f32` values written with `{:?}` of `f32`. The text and the
//! host rebuild are one file, `build/emit.rs`, included once per precision.

use dzlab_sim::Scenario;
use dzlab_sim::precision::Precision;
use std::{env, fs, path::Path, path::PathBuf, process};

/// The `f64` firmware (`dzlab-core`).
mod double {
    use super::{BuildError, Loaded};
    use dzlab_core as dz;
    use dzlab_sim::scenario::{AnyBuilt, AnyController, ArmBuilt, ControllerSpec, RasmcController};

    include!("build/emit.rs");

    /// The controller of an arm scenario built in `f64`, written out (`spec`: its `[controller]`,
    /// whose RASMC variant carries the `[controller.estimator]` the layer arguments are read from):
    /// the 2-link arm or a 1-joint chain.
    pub fn code(path: &str, built: AnyBuilt, spec: &ControllerSpec) -> Result<String, BuildError> {
        fn of<const N: usize, M: ModelText<N>>(
            path: &str,
            built: ArmBuilt<N, M>,
            spec: &ControllerSpec,
        ) -> Result<String, BuildError> {
            let period = built.sim.control_period;
            let loaded = match (built.controller, spec) {
                (AnyController::Rasmc(ctrl), ControllerSpec::Rasmc(RasmcController { estimator, .. })) => {
                    let layers = rasmc_layers(&ctrl, estimator);
                    Loaded::Rasmc(Box::new(ctrl), layers)
                }
                (AnyController::Pd(pd), _) => Loaded::Pd(pd, period),
                (AnyController::Smc(smc), _) => Loaded::Smc(smc, period),
                _ => return Err(BuildError::NotRasmc { file: path.into(), kind: built.kind.as_str() }),
            };
            emit(path, loaded)
        }
        match built {
            AnyBuilt::TwoLink(b) => of(path, b, spec),
            AnyBuilt::Chain1(b) => of(path, *b, spec),
            // A servo-driven pendulum: the board runs the torque law (the motor inverse is the host's).
            AnyBuilt::Servo(b) => of(path, b.arm, spec),
            other => Err(BuildError::Arm { file: path.into(), joints: other.joints() }),
        }
    }
}

/// The `f32` firmware (`dzlab-core-f32`, `--features f32`).
mod single {
    use super::{BuildError, Loaded};
    use dzlab_core_f32 as dz;
    use dzlab_sim::precision::{Precision, Single};
    use dzlab_sim::scenario::{AnyBuilt, AnyController, ControllerKind, ControllerSpec, RasmcController};

    include!("build/emit.rs");

    /// The controller of an arm scenario built in `f32` (the simulator's lowering of the file),
    /// written out: the 2-link arm or a 1-joint chain.
    pub fn code(path: &str, built: AnyBuilt, spec: &ControllerSpec) -> Result<String, BuildError> {
        let not_f32 = || BuildError::Precision { file: path.into(), scenario: spec.precision(), build: Precision::F32 };
        let not_rasmc = |kind: ControllerKind| BuildError::NotRasmc { file: path.into(), kind: kind.as_str() };
        match built {
            AnyBuilt::TwoLink(b) => {
                let period = b.sim.control_period as Real;
                let AnyController::Single(single) = b.controller else { return Err(not_f32()) };
                let loaded = match (single.inner, spec) {
                    (Single::Rasmc(ctrl), ControllerSpec::Rasmc(RasmcController { estimator, .. })) => {
                        let layers = rasmc_layers(&ctrl, estimator);
                        Loaded::Rasmc(ctrl, layers)
                    }
                    (Single::Pd(pd), _) => Loaded::Pd(pd, period),
                    (Single::Smc(smc), _) => Loaded::Smc(smc, period),
                    _ => return Err(not_rasmc(b.kind)),
                };
                emit::<2, TwoLinkArm>(path, loaded)
            }
            AnyBuilt::Chain1(_) | AnyBuilt::Servo(_) => {
                // A servo-driven pendulum: the board runs the torque law (the motor inverse is the host's).
                let b = match built {
                    AnyBuilt::Chain1(b) => *b,
                    AnyBuilt::Servo(s) => s.arm,
                    _ => unreachable!("matched above"),
                };
                let period = b.sim.control_period as Real;
                let AnyController::Single(single) = b.controller else { return Err(not_f32()) };
                let loaded = match (single.inner, spec) {
                    (Single::ChainRasmc(ctrl), ControllerSpec::Rasmc(RasmcController { estimator, .. })) => {
                        let layers = rasmc_layers(&ctrl, estimator);
                        Loaded::Rasmc(ctrl, layers)
                    }
                    (Single::ChainPd(pd), _) => Loaded::Pd(*pd, period),
                    (Single::ChainSmc(smc), _) => Loaded::Smc(*smc, period),
                    _ => return Err(not_rasmc(b.kind)),
                };
                emit::<1, ChainModel<1>>(path, loaded)
            }
            other => Err(BuildError::Arm { file: path.into(), joints: other.joints() }),
        }
    }
}

/// A scenario's controller, as loaded (`C`: the RASMC type, `P`: the PD type, `S`: the SMC
/// type, `L`: layer arguments (two a joint), `R`: the float of one precision, in which the PD's
/// and the SMC's control period is written).
enum Loaded<C, P, S, L, R> {
    Rasmc(Box<C>, Vec<L>),
    Pd(P, R),
    Smc(S, R),
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let memory =
        if env::var_os("CARGO_FEATURE_MPS2_AN386").is_some() { "memory-mps2-an386.x" } else { "memory-stm32f4.x" };
    fs::copy(memory, out.join("memory.x")).expect("copy the memory layout");
    println!("cargo:rustc-link-search={}", out.display());
    if env::var_os("CARGO_FEATURE_STM32F4").is_some() {
        // defmt's linker script (from the defmt crate's build), for its interned strings.
        println!("cargo:rustc-link-arg=-Tdefmt.x");
    }
    println!("cargo:rerun-if-changed=memory-stm32f4.x");
    println!("cargo:rerun-if-changed=memory-mps2-an386.x");
    println!("cargo:rerun-if-changed=build/emit.rs");

    let path = env::var("DZLAB_SCENARIO").unwrap_or_else(|_| "../scenarios/ffsgr_rasmc.toml".into());
    println!("cargo:rerun-if-env-changed=DZLAB_SCENARIO");
    println!("cargo:rerun-if-changed={path}");
    let precision = if env::var_os("CARGO_FEATURE_F32").is_some() { Precision::F32 } else { Precision::F64 };
    let code = generate(&path, precision).unwrap_or_else(|e| fail(&e.to_string()));
    fs::write(out.join("controller.rs"), code).expect("write controller.rs");
}

/// Stops the build with one line, which cargo prints first as `error: dzlab-firmware@…: message`
/// (`cargo::error`, cargo ≥ 1.84).
fn fail(message: &str) -> ! {
    println!("cargo::error={message}");
    process::exit(1)
}

/// The text of `controller.rs` for the scenario at `path`, in the precision of this build:
/// loaded and validated exactly as the simulator does, then written out and rebuilt on the host
/// by the very calls written, which must equal the simulator's controller bit for bit.
fn generate(path: &str, precision: Precision) -> Result<String, BuildError> {
    let scenario = Scenario::load(Path::new(path), &[])?;
    if scenario.controller.precision() != precision {
        return Err(BuildError::Precision {
            file: path.into(),
            scenario: scenario.controller.precision(),
            build: precision,
        });
    }
    let built = scenario.build_arm(path)?;
    // The resolved scenario, kept in flash between markers: `dzlab pil --firmware ELF` reads it
    // back from the ELF to name the parameter that differs when the identities do.
    let mut text = b"DZLAB-SCENARIO-TOML<<".to_vec();
    text.extend_from_slice(scenario.to_toml().as_bytes());
    text.extend_from_slice(b">>DZLAB-SCENARIO-TOML");
    let bytes: Vec<String> = text.iter().map(|b| b.to_string()).collect();
    let embedded = format!(
        "\n/// The resolved scenario of this build (TOML between markers), kept for `dzlab pil`.\n#[used]\n#[allow(dead_code)]\npub static SCENARIO_TOML: [u8; {}] = [{}];\n",
        text.len(),
        bytes.join(",")
    );
    let identity = format!(
        "\n/// `dzlab_wire::identity_of(&(&controller, control_period))` of the resolved controller.\npub const IDENTITY: u64 = {:#x};\n/// The scenario's control period [s].\npub const PERIOD_S: f64 = {:?};\n/// The controller kind.\npub const KIND: &str = {:?};\n",
        identity_of(&built),
        built.sim().control_period,
        built.kind().as_str()
    );
    let code = match precision {
        Precision::F64 => double::code(path, built, &scenario.controller)?,
        Precision::F32 => single::code(path, built, &scenario.controller)?,
    };
    Ok(code + &identity + &embedded)
}

/// `dzlab_wire::identity_of(&(&controller, control_period))` of a built arm scenario's controller
/// (what `dzlab pil` computes from the scenario it runs).
fn identity_of(built: &dzlab_sim::scenario::AnyBuilt) -> u64 {
    use dzlab_sim::scenario::AnyBuilt;
    match built {
        AnyBuilt::TwoLink(b) => dzlab_wire::identity_of(&(&b.controller, b.sim.control_period)),
        AnyBuilt::Chain1(b) => dzlab_wire::identity_of(&(&b.controller, b.sim.control_period)),
        AnyBuilt::Servo(s) => dzlab_wire::identity_of(&(&s.arm.controller, s.arm.sim.control_period)),
        // Refused by `code` (the message names the joint count).
        _ => 0,
    }
}

/// Why the build stops.
#[derive(Debug, thiserror::Error)]
enum BuildError {
    /// The scenario failed to load or validate (the simulator's one-line message).
    #[error(transparent)]
    Scenario(#[from] dzlab_sim::ScenarioError),
    /// Not a RASMC, SMC or PD scenario.
    #[error("{file}: the controller is {kind}; the firmware runs rasmc, smc or pd")]
    NotRasmc {
        /// Scenario file.
        file: String,
        /// Its controller kind.
        kind: &'static str,
    },
    /// Not the 2-link arm or a 1-joint chain.
    #[error(
        "{file}: field `plant`: an arm of {joints} joints (or a 2-joint chain); the firmware runs the 2-link arm (`kind = \"two_link\"`) or a 1-joint chain"
    )]
    Arm {
        /// Scenario file.
        file: String,
        /// Its joint count.
        joints: usize,
    },
    /// The scenario's precision is not this build's.
    #[error(
        "{file}: field `controller.precision` = \"{}\": this firmware build is \"{}\" (build with{} `--features f32`, or set the field to match)",
        scenario.as_str(), build.as_str(), if *build == Precision::F32 { "out" } else { "" }
    )]
    Precision {
        /// Scenario file.
        file: String,
        /// The scenario's `controller.precision`.
        scenario: Precision,
        /// This build's precision.
        build: Precision,
    },
    /// The written calls do not give the simulator's controller back.
    #[error("{file}: build.rs cannot rebuild this controller by the core's constructors")]
    Rebuild {
        /// Scenario file.
        file: String,
    },
}
