//! # dzlab on a Cortex-M4F
//!
//! The RASMC of a dzlab scenario (default `scenarios/ffsgr_rasmc.toml`: seed 000's eq. 31 with the
//! RBF dead-zone estimator/compensator, eqs. 9, 25, 26), exactly the controller the simulator
//! builds from that file — `build.rs` loads and validates it with the simulator's own code
//! (`dzlab_sim::Scenario`, a build-dependency compiled for the host) and writes the core
//! constructor calls of the resulting controller, every gain, the nominal model and the control
//! period taken from it (`DZLAB_SCENARIO=path` picks another file; a bad field stops the build
//! naming the file and the field) — and run once per control sample: read the encoders, compute
//! the command, write the drives, then adapt (`Controller::command` + `Controller::adapt` =
//! `update`, so the drives get their command before the learning step).
//!
//! Board I/O is the two functions [`read_sample`] and [`write_drives`]: here a synthetic sample
//! and a sink the optimiser cannot remove, to be replaced by the board's HAL (timer interrupt,
//! encoder counters, PWM). Everything else is the core, unchanged. The controller state lives on
//! the stack of `main`; nothing allocates (the core is built without `alloc`).
//!
//! Build from this folder (its `.cargo/config.toml` sets the target and the linker script):
//! `cd firmware && cargo build --release`, after `rustup target add thumbv7em-none-eabihf`;
//! `memory.x` describes an STM32F4-class part (512 KiB flash, 128 KiB RAM). Flash used
//! (`.text`, measured): 147 KiB at `opt-level = 3` (the default here), 58 KiB at `"s"`, 45 KiB at
//! `"z"` (`CARGO_PROFILE_RELEASE_OPT_LEVEL=z cargo build --release`). The M4F's FPU is single
//! precision, so the core's `f64` arithmetic runs in software there; a Cortex-M7 with a
//! double-precision FPU (also `thumbv7em-none-eabihf`) runs it in hardware.

#![no_std]
#![no_main]

use cortex_m_rt::entry;
use dzlab_core::Vector;
use dzlab_core::control::{Controller, Sample};
use panic_halt as _;

mod generated {
    use dzlab_core::actuator::Friction;
    use dzlab_core::control::{NominalModel, Rasmc, SlidingModeLaw, SlidingSurface, Switching, SwitchingSign};
    use dzlab_core::dynamics::{G1Form, TwoLinkArm};
    use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WidthConvention};
    use dzlab_core::{ParamError, Vector};
    include!(concat!(env!("OUT_DIR"), "/controller.rs"));
}
use generated::{PERIOD, controller};

/// The measured joint state and the reference at sample `k` (board I/O: replace with the
/// encoder reads; here the arm is held at rest and the reference is seed 000's, eq. 50).
fn read_sample(k: u32) -> Sample<2> {
    let t = k as f64 * PERIOD;
    let w = 0.2 * core::f64::consts::PI;
    let (s, c) = dzlab_core::math::sin_cos(w * t);
    Sample {
        t,
        q: Vector::<2>::zeros(),
        dq: Vector::<2>::zeros(),
        q_ref: Vector::<2>::new(2.0 * s, c),
        dq_ref: Vector::<2>::new(2.0 * w * c, -w * s),
        ddq_ref: Vector::<2>::new(-2.0 * w * w * s, -w * w * c),
        q_ref_ahead: None,
    }
}

/// Sends the command to the drives (board I/O: replace with the PWM writes).
fn write_drives(u: &Vector<2>) {
    core::hint::black_box(u);
}

/// Stops here (a bad configuration is a build-time mistake on a board without a console).
fn halt() -> ! {
    loop {
        core::hint::spin_loop();
    }
}

#[entry]
fn main() -> ! {
    let ctrl = controller().unwrap_or_else(|_| halt());
    let mut state = ctrl.initial_state();
    let mut k: u32 = 0;
    loop {
        let y = read_sample(k);
        let u = ctrl.command(&mut state, &y);
        write_drives(&u);
        ctrl.adapt(&mut state, &y);
        k = k.wrapping_add(1);
    }
}
