//! # dzlab on a Cortex-M4F
//!
//! The controller of a dzlab scenario (default `scenarios/ffsgr_rasmc.toml`: seed 000's eq. 31
//! with the RBF dead-zone estimator/compensator, eqs. 9, 25, 26; a PD or SMC one too), exactly
//! the controller the simulator builds from that file — `build.rs` loads and validates it with the
//! simulator's own code (`dzlab_sim::Scenario`, a build-dependency compiled for the host) and
//! writes the core constructor calls of the resulting controller, every gain, the nominal model
//! and the control period taken from it (`DZLAB_SCENARIO=path` picks another file; a bad field
//! stops the build naming the file and the field).
//!
//! The board is the controller's end of a `dzlab-wire` link on a serial port: it reads sample
//! frames (`k, t, q, q̇, q_d, q̇_d, q̈_d`), runs one control step per good sample — command, then
//! adaptation, then the diagnostics (`Controller::command` + `Controller::adapt` = `update`) — and
//! answers with a command frame holding `u`, the diagnostics, its link counters and the cost of the
//! step in SysTick ticks (core clock). Bad frames are dropped and counted; when no good sample has
//! arrived for [`WATCHDOG_PERIODS`] control periods the board sends the safe command (`u = 0`),
//! counted, and again every further deadline (the controller state is left as it was). A sample
//! whose frame is good but holds a NaN, `±inf` or a value beyond [`SAMPLE_LIMIT`] is refused
//! (`dzlab-wire`'s "Safe inputs"): never fed to the controller, counted in every later command,
//! answered at once by the safe command (`u = 0`) for its `k`, the controller state held; a
//! non-finite `u` from the controller is held the same way, so no non-finite command leaves the
//! board. Before the first sample the host's hello is answered with this build's identity
//! (`build.rs`: the hash of the resolved controller, its precision, period and kind), so a board
//! flashed from another scenario is refused before it runs; a hello with a new session id starts
//! a session — the link's sequence state and counters and the controller's state start afresh —
//! so a second run against a board that was never reset, or one the board joins late, runs as on
//! a freshly started board. Everything
//! is the core and the wire crate, unchanged; nothing allocates (the core is built without
//! `alloc`).
//!
//! Boards (build from this folder; its `.cargo/config.toml` sets the target and the linker script;
//! `rustup target add thumbv7em-none-eabihf` first):
//!
//! - `cargo build --release --features mps2-an386`: QEMU's MPS2-AN386 (`qemu-system-arm -M
//!   mps2-an386`, memory map in `memory-mps2-an386.x`), CMSDK UART0 at `0x4000_4000`, SysTick at
//!   the 25-MHz system clock. `dzlab pil` runs this build (see docs/guide/pil.md).
//! - `cargo build --release`: an STM32F4-class layout (`memory-stm32f4.x`: 512 KiB flash, 128 KiB RAM);
//!   its serial port is the two functions of [`board`] to fill in with the board's UART (the
//!   SysTick cost clock counts core cycles there). The M4F's FPU is single precision, so the core's
//!   `f64` arithmetic runs in software; a Cortex-M7 with a double-precision FPU (also
//!   `thumbv7em-none-eabihf`) runs it in hardware.
//! - `cargo build --release --features stm32f4`: a real STM32F405/407 ([`stm32f4`]): clocks to
//!   168 MHz from an 8-MHz crystal, USART2 (PA2/PA3) at 921 600 baud 8N1 by interrupts, the
//!   control step in TIM2's interrupt every control period, the DWT cycle counter as the cost
//!   clock, a deadline-miss counter, a panic report on the serial port and defmt logging over RTT
//!   (flash and read it with probe-rs: docs/guide/pil.md, "A real STM32F4 board").
//! - add `--features f32` (and a scenario with `[controller] precision = "f32"`) for the core's
//!   single-precision build, `dzlab-core-f32`, on the M4F's FPU. The full frames stay `f64`: each
//!   sample is rounded to `f32` on arrival and the command widened on the way out; compact
//!   samples (`dzlab pil --frame compact`, `dzlab-wire`'s "Compact frames") carry `f32` and are
//!   answered in kind by `dzlab-wire`, with nothing lost.

#![no_std]
#![no_main]

#[cfg(all(feature = "mps2-an386", feature = "stm32f4"))]
compile_error!("the features `mps2-an386` and `stm32f4` are two boards: pick one");

#[cfg(not(feature = "stm32f4"))]
use cortex_m::peripheral::SYST;
#[cfg(not(feature = "stm32f4"))]
use cortex_m::peripheral::syst::SystClkSource;
#[cfg(not(feature = "stm32f4"))]
use cortex_m_rt::entry;
use dz::control::{Controller, Sample};
use dz::{Real, Vector};
#[cfg(not(feature = "f32"))]
use dzlab_core as dz;
#[cfg(feature = "f32")]
use dzlab_core_f32 as dz;
use dzlab_wire::{ControllerLink, IdentityMsg, MAX_DIAG, SampleMsg};
#[cfg(not(feature = "stm32f4"))]
use panic_halt as _;

// The STM32F405/407 board: its own entry, interrupts and panic handler around the same
// controller, link and step (`--features stm32f4`).
#[cfg(feature = "stm32f4")]
mod stm32f4;

mod generated {
    #![allow(unused_imports)]
    // The scenario's values, written to parse back to the same bits: a URDF joint limit of
    // ±3.14159 is the file's number, not an approximation of π to replace.
    #![allow(clippy::approx_constant)]
    use super::dz;
    use dz::actuator::Friction;
    use dz::control::{NominalModel, Pd, Rasmc, SlidingModeLaw, SlidingSurface, Smc, Switching, SwitchingSign};
    use dz::dynamics::chain::spatial::{Inertia, M3, Se3, V3};
    use dz::dynamics::chain::{ChainModel, JointKind};
    use dz::dynamics::{G1Form, TwoLinkArm};
    use dz::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};
    use dz::{ParamError, Real, Vector};
    include!(concat!(env!("OUT_DIR"), "/controller.rs"));
}
// Joints of the generated controller: the scenario's (`build.rs` writes it: 2 for the 2-link
// arm, 1 for a 1-joint chain).
use generated::N;
use generated::{IDENTITY, KIND, PERIOD, PERIOD_S, controller};

/// The watchdog's deadline in control periods: this long without a good sample and the board
/// sends the safe command.
pub const WATCHDOG_PERIODS: f64 = 5.0;

/// Bound on every value of a sample, SI units (rad, rad/s, rad/s², s): a sample holding a value
/// with `|x| >` this, or a non-finite one, is refused. `dzlab-wire`'s default, the one `dzlab pil`
/// checks its stream against.
pub const SAMPLE_LIMIT: f64 = dzlab_wire::SAMPLE_LIMIT;

/// This build's answer to the session hello (the link numbers it and writes the session's id),
/// `channels` diagnostic channels a joint: the identity the host compares with its own scenario's.
fn identity(channels: usize) -> IdentityMsg {
    IdentityMsg {
        seq: 0,
        identity: IDENTITY,
        precision: (8 * core::mem::size_of::<Real>()) as u8,
        n_diag: channels as u8,
        period: PERIOD_S,
        limit: SAMPLE_LIMIT,
        kind: IdentityMsg::kind_field(KIND),
        session: 0, // the link writes the session's id
    }
}

#[cfg(feature = "mps2-an386")]
mod board {
    //! QEMU's MPS2-AN386: CMSDK APB UART0 (registers `DATA` 0x00, `STATE` 0x04 with bit 0 TX
    //! full and bit 1 RX full, `CTRL` 0x08 with bit 0 TX enable and bit 1 RX enable, `BAUDDIV`
    //! 0x10) and the 25-MHz system clock that drives SysTick.
    use core::ptr::{read_volatile, write_volatile};

    /// SysTick clock (the core clock) \[Hz\].
    pub const CLOCK_HZ: f64 = 25_000_000.0;
    const UART0: usize = 0x4000_4000;
    const DATA: *mut u32 = UART0 as *mut u32;
    const STATE: *mut u32 = (UART0 + 0x04) as *mut u32;
    const CTRL: *mut u32 = (UART0 + 0x08) as *mut u32;
    const BAUDDIV: *mut u32 = (UART0 + 0x10) as *mut u32;

    /// The serial port.
    pub struct Serial(());

    impl Serial {
        /// Enables UART0's transmitter and receiver (the divider is the smallest legal one; QEMU
        /// does not model the baud rate).
        pub fn new() -> Self {
            // SAFETY: UART0's registers on this board; nothing else accesses them.
            unsafe {
                write_volatile(BAUDDIV, 16);
                write_volatile(CTRL, 0b11);
            }
            Self(())
        }

        /// A received byte, if one is waiting.
        #[inline]
        pub fn read(&mut self) -> Option<u8> {
            // SAFETY: as in `new`.
            unsafe { (read_volatile(STATE) & 2 != 0).then(|| read_volatile(DATA) as u8) }
        }

        /// Sends `bytes`, waiting while the transmit buffer is full.
        pub fn write(&mut self, bytes: &[u8]) {
            for &b in bytes {
                // SAFETY: as in `new`.
                unsafe {
                    while read_volatile(STATE) & 1 != 0 {}
                    write_volatile(DATA, b as u32);
                }
            }
        }
    }
}

#[cfg(not(any(feature = "mps2-an386", feature = "stm32f4")))]
mod board {
    //! An STM32F4-class board: fill in the two functions with the board's UART (e.g. USART2 on
    //! the ST-LINK virtual COM port of a Nucleo board, 921600 baud). As shipped they receive
    //! nothing (through `black_box`, so the controller is still linked and its size counts).

    /// SysTick clock (the core clock after the board's clock set-up) \[Hz\].
    pub const CLOCK_HZ: f64 = 168_000_000.0;

    /// The serial port.
    pub struct Serial(());

    impl Serial {
        /// Set up the UART here.
        pub fn new() -> Self {
            Self(())
        }

        /// A received byte, if one is waiting (board I/O: read the UART's data register).
        #[inline]
        pub fn read(&mut self) -> Option<u8> {
            core::hint::black_box(None)
        }

        /// Sends `bytes` (board I/O: write the UART's data register).
        pub fn write(&mut self, bytes: &[u8]) {
            core::hint::black_box(bytes);
        }
    }
}

/// SysTick (24-bit, counting down at the core clock) extended to a 64-bit tick count; call
/// [`Clock::now`] at least once per 2²⁴ ticks.
#[cfg(not(feature = "stm32f4"))]
struct Clock {
    last: u32,
    total: u64,
}

#[cfg(not(feature = "stm32f4"))]
impl Clock {
    fn new(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Self { last: SYST::get_current(), total: 0 }
    }

    #[inline(always)]
    fn now(&mut self) -> u64 {
        let c = SYST::get_current();
        self.total += u64::from(self.last.wrapping_sub(c) & 0x00FF_FFFF);
        self.last = c;
        self.total
    }
}

/// A wire vector (`f64`) in the core's precision: unchanged in the `f64` build, rounded (`as f32`)
/// in the `f32` one, exactly as the simulator's `dzlab_sim::precision::lower_sample` does.
#[inline(always)]
fn vector(a: [f64; N]) -> Vector<N> {
    Vector::<N>::from(a.map(|x| x as Real))
}

/// A value of the core's precision as the wire's `f64` (exact: a no-op in the `f64` build, a
/// widening in the `f32` one).
#[inline(always)]
#[allow(clippy::unnecessary_cast)] // `Real` is `f64` in one of the two builds
fn wide(x: Real) -> f64 {
    x as f64
}

/// The core's sample from a wire sample.
fn sample(s: &SampleMsg<N>) -> Sample<N> {
    Sample {
        t: s.t as Real,
        q: vector(s.q),
        dq: vector(s.dq),
        q_ref: vector(s.q_ref),
        dq_ref: vector(s.dq_ref),
        ddq_ref: vector(s.ddq_ref),
        q_ref_ahead: s.q_ref_ahead.map(vector),
    }
}

/// Stops here (a bad configuration is a build-time mistake on a board without a console).
fn halt() -> ! {
    loop {
        core::hint::spin_loop();
    }
}

#[cfg(not(feature = "stm32f4"))]
#[entry]
fn main() -> ! {
    let core = cortex_m::Peripherals::take().unwrap_or_else(|| halt());
    let mut clock = Clock::new(core.SYST);
    let mut serial = board::Serial::new();
    let ctrl = controller().unwrap_or_else(|_| halt());
    let mut state = ctrl.initial_state();
    let channels = ctrl.diagnostic_names().len().min(MAX_DIAG);
    let mut diag = [0.0 as Real; N * MAX_DIAG];
    let mut diag_wire = [0.0f64; N * MAX_DIAG];
    let deadline = (WATCHDOG_PERIODS * wide(PERIOD) * board::CLOCK_HZ) as u64;
    let mut link = ControllerLink::<N>::with_limit(deadline, SAMPLE_LIMIT);
    loop {
        let now = clock.now();
        // The answer to a sample just refused, or the watchdog's safe command.
        if let Some(safe) = link.poll(now) {
            serial.write(safe.encode().as_bytes());
            continue;
        }
        let Some(byte) = serial.read() else { continue };
        let Some(s) = link.push(byte, now) else {
            // The session hello: answer with what this build runs (the host compares); a new
            // session (the link's sequence state and counters already reset) starts the
            // controller from its initial state, as a freshly started board.
            if let Some(hello) = link.take_hello() {
                if hello.new {
                    state = ctrl.initial_state();
                }
                let id = link.identity(identity(channels));
                serial.write(id.encode::<N>().as_bytes());
            }
            continue;
        };
        let y = sample(&s);
        let t0 = clock.now();
        let u = ctrl.command(&mut state, &y);
        let t1 = clock.now();
        ctrl.adapt(&mut state, &y);
        ctrl.diagnostics(&state, &mut diag[..N * channels]);
        let t2 = clock.now();
        for (w, &d) in diag_wire.iter_mut().zip(&diag[..N * channels]) {
            *w = wide(d); // the wire carries f64
        }
        let u: [f64; N] = core::array::from_fn(|i| wide(u[i]));
        let reply = link.reply(s.k, u, &diag_wire[..N * channels], (t1 - t0) as u32, (t2 - t0) as u32);
        serial.write(reply.encode().as_bytes());
    }
}
