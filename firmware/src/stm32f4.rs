//! # An STM32F405/407 board (`--features stm32f4`)
//!
//! The same controller and the same `dzlab-wire` link as the QEMU build, on a real part
//! (STM32F405/407: an STM32F4-Discovery, a Netduino Plus 2, a Nucleo-F4 with an F405/407, or any
//! board with an 8-MHz crystal on HSE), by hand-written register access after RM0090 (no PAC, no
//! HAL: nothing to compile but `cortex-m`, `cortex-m-rt`, `defmt` and `defmt-rtt`).
//!
//! - **Clocks** ([`clocks`]): HSE 8 MHz → PLL (M = 8, N = 336, P = 2, Q = 7): SYSCLK = HCLK =
//!   168 MHz, APB1 = 42 MHz (its timers 84 MHz), APB2 = 84 MHz, the 48-MHz clock for USB/SDIO;
//!   regulator scale 1, flash 5 wait states with prefetch and both caches (RM0090 table 10, 2.7–3.6
//!   V). Every wait is bounded: without a crystal the PLL runs from HSI (16 MHz, M = 16), and a
//!   PLL that does not lock leaves the part on HSI at 16 MHz; either way the clock reached is
//!   logged (defmt) and the baud divider and the timer are set from it.
//! - **Serial** ([`usart2`]): USART2 on PA2 (TX) / PA3 (RX), alternate function 7 — the ST-LINK
//!   virtual COM port of Nucleo boards — at [`BAUD`] = 921 600 baud, 8 data bits, no parity, 1
//!   stop bit, no flow control (8N1), oversampling by 16: BRR = 42 MHz / 921 600 rounded = 46,
//!   913 043 baud, −0.93 % (within the ±2 % a UART tolerates). Interrupt driven (USART2, the
//!   highest priority): each received byte goes into a 1-KiB ring, each frame to send into
//!   another, drained by the TXE interrupt, so a step never waits for the wire (a 118-byte
//!   command frame takes 1.3 ms at this rate). Overruns (a byte lost in hardware) and a full
//!   receive ring are counted and logged.
//! - **Control interrupt** ([`timer`]): TIM2 counts at 1 MHz (its 84-MHz clock / 84) and
//!   overflows every control period of the scenario (`PERIOD_S`: 1 ms, so 1 kHz, for the study-A
//!   scenarios). Each update interrupt ([`App::tick`], lower priority than the serial one) feeds the
//!   bytes received since the last tick to the link, answers a hello with this build's identity,
//!   sends the refused-sample or watchdog answer the link hands out, and runs one control step on
//!   the newest good sample (an older one received in the same period is superseded: counted,
//!   not answered). The watchdog counts control periods (ticks): [`super::WATCHDOG_PERIODS`].
//! - **Cost**: the DWT cycle counter (core cycles at 168 MHz, not SysTick) measures each step's
//!   command and whole step, sent in the command frame's `cost_command` / `cost_step` as the QEMU
//!   build sends its SysTick ticks.
//! - **Deadline misses**: a step whose tick handler has not returned when the next tick comes
//!   (TIM2's update flag set again at its end) is a deadline miss, counted. The wire's command
//!   frame has no field for it (dzlab-wire's layout is unchanged), so it is reported by defmt
//!   (each of the first 10 misses, then every 1000th, and in the summary every 10 s). It is in
//!   none of the frame's counters: none of them means that.
//! - **Panic** ([`panic`]): the panic message and location go out on USART2 (polled, interrupts
//!   off) between two frame delimiters (`0x00`), so the host drops them as one bad frame and
//!   the text is readable on a terminal, then to defmt; then the part spins. A HardFault panics
//!   with the faulting address.
//! - **Logging**: defmt over RTT (`defmt-rtt`; build with `DEFMT_LOG=info` for the info lines,
//!   read with `probe-rs run`, docs/guide/pil.md "A real STM32F4 board").

use core::cell::UnsafeCell;
use core::fmt::Write as _;
use core::mem::MaybeUninit;
use core::ptr::{read_volatile, write_volatile};
use core::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};

use cortex_m::peripheral::{DWT, NVIC};
use cortex_m_rt::{ExceptionFrame, entry, exception};
use defmt_rtt as _;
use dzlab_wire::{CommandMsg, Status};

use super::generated::Ctrl;
use super::{
    Controller, ControllerLink, IDENTITY, KIND, MAX_DIAG, N, PERIOD, PERIOD_S, Real, SAMPLE_LIMIT, SampleMsg,
    WATCHDOG_PERIODS, controller, halt, sample, wide,
};

/// Baud rate of USART2 (8N1).
pub const BAUD: u32 = 921_600;
/// The board's crystal (HSE) \[Hz\].
pub const HSE_HZ: u32 = 8_000_000;
/// The target system clock \[Hz\].
pub const SYSCLK_HZ: u32 = 168_000_000;
/// HSI, the internal RC oscillator the part starts on \[Hz\].
const HSI_HZ: u32 = 16_000_000;
/// Bound on each wait for a clock or a flag (polls: ~0.1 s at 16 MHz, ST's HSE start-up timeout;
/// a crystal starts in ~2 ms, the PLL locks in ~0.1 ms).
const SPIN: u32 = 300_000;

/// Registers used, RM0090 (STM32F405/407) addresses.
mod reg {
    pub const RCC: usize = 0x4002_3800;
    pub const RCC_CR: usize = RCC;
    pub const RCC_PLLCFGR: usize = RCC + 0x04;
    pub const RCC_CFGR: usize = RCC + 0x08;
    pub const RCC_AHB1ENR: usize = RCC + 0x30;
    pub const RCC_APB1ENR: usize = RCC + 0x40;
    pub const PWR_CR: usize = 0x4000_7000;
    pub const FLASH_ACR: usize = 0x4002_3C00;
    pub const GPIOA: usize = 0x4002_0000;
    pub const GPIOA_MODER: usize = GPIOA;
    pub const GPIOA_OSPEEDR: usize = GPIOA + 0x08;
    pub const GPIOA_PUPDR: usize = GPIOA + 0x0C;
    pub const GPIOA_AFRL: usize = GPIOA + 0x20;
    pub const TIM2: usize = 0x4000_0000;
    pub const TIM2_CR1: usize = TIM2;
    pub const TIM2_DIER: usize = TIM2 + 0x0C;
    pub const TIM2_SR: usize = TIM2 + 0x10;
    pub const TIM2_EGR: usize = TIM2 + 0x14;
    pub const TIM2_PSC: usize = TIM2 + 0x28;
    pub const TIM2_ARR: usize = TIM2 + 0x2C;
    pub const USART2: usize = 0x4000_4400;
    pub const USART2_SR: usize = USART2;
    pub const USART2_DR: usize = USART2 + 0x04;
    pub const USART2_BRR: usize = USART2 + 0x08;
    pub const USART2_CR1: usize = USART2 + 0x0C;
    pub const USART2_CR2: usize = USART2 + 0x10;
    pub const USART2_CR3: usize = USART2 + 0x14;
    // Bits.
    pub const CR_HSEON: u32 = 1 << 16;
    pub const CR_HSERDY: u32 = 1 << 17;
    pub const CR_PLLON: u32 = 1 << 24;
    pub const CR_PLLRDY: u32 = 1 << 25;
    pub const APB1_TIM2EN: u32 = 1;
    pub const APB1_USART2EN: u32 = 1 << 17;
    pub const APB1_PWREN: u32 = 1 << 28;
    pub const AHB1_GPIOAEN: u32 = 1;
    pub const PWR_VOS: u32 = 1 << 14;
    pub const SR_RXNE: u32 = 1 << 5;
    pub const SR_TXE: u32 = 1 << 7;
    pub const SR_ORE: u32 = 1 << 3;
    pub const CR1_UE: u32 = 1 << 13;
    pub const CR1_TXEIE: u32 = 1 << 7;
    pub const CR1_RXNEIE: u32 = 1 << 5;
    pub const CR1_TE: u32 = 1 << 3;
    pub const CR1_RE: u32 = 1 << 2;
    pub const TIM_UIF: u32 = 1;
}
use reg::*;

/// Reads a peripheral register.
///
/// # Safety
/// `addr` is one of the registers in [`reg`].
#[inline(always)]
unsafe fn rd(addr: usize) -> u32 {
    // SAFETY: the caller's.
    unsafe { read_volatile(addr as *const u32) }
}

/// Writes a peripheral register.
///
/// # Safety
/// As [`rd`], and the write is the one the register's owner (this module) means.
#[inline(always)]
unsafe fn wr(addr: usize, v: u32) {
    // SAFETY: the caller's.
    unsafe { write_volatile(addr as *mut u32, v) }
}

/// Clears the bits `clear`, then sets `set` (read-modify-write; not atomic).
///
/// # Safety
/// As [`wr`].
#[inline(always)]
unsafe fn modify(addr: usize, clear: u32, set: u32) {
    // SAFETY: the caller's.
    unsafe { wr(addr, (rd(addr) & !clear) | set) }
}

/// Waits (bounded by [`SPIN`] polls) until `rd(addr) & mask == want`; whether it came.
///
/// # Safety
/// As [`rd`].
unsafe fn wait(addr: usize, mask: u32, want: u32) -> bool {
    // SAFETY: the caller's.
    (0..SPIN).any(|_| unsafe { rd(addr) } & mask == want)
}

/// The clocks reached by [`clocks`] \[Hz\].
#[derive(Debug, Clone, Copy)]
pub struct Clocks {
    /// SYSCLK = HCLK: the core and the DWT cycle counter.
    pub sysclk: u32,
    /// APB1: USART2.
    pub pclk1: u32,
    /// The APB1 timers' clock (twice APB1 when APB1 is divided): TIM2.
    pub tim_apb1: u32,
    /// Whether the crystal started.
    pub hse: bool,
}

/// Sets the clock tree to 168 MHz from HSE (or HSI without a crystal), see the module overview.
///
/// # Safety
/// Once, at start-up, before the peripherals are set up.
pub unsafe fn clocks() -> Clocks {
    // SAFETY: RCC, PWR and FLASH registers at start-up, nothing else running.
    unsafe {
        let hsi = Clocks { sysclk: HSI_HZ, pclk1: HSI_HZ, tim_apb1: HSI_HZ, hse: false };
        // Regulator scale 1 (VOS), needed above 144 MHz.
        modify(RCC_APB1ENR, 0, APB1_PWREN);
        modify(PWR_CR, 0, PWR_VOS);
        modify(RCC_CR, 0, CR_HSEON);
        let hse = wait(RCC_CR, CR_HSERDY, CR_HSERDY);
        if !hse {
            modify(RCC_CR, CR_HSEON, 0);
        }
        // PLL input 1 MHz (M = 8 from HSE, 16 from HSI), VCO ×336 = 336 MHz, P = 2: 168 MHz,
        // Q = 7: 48 MHz. PLLSRC (bit 22): 1 = HSE.
        let (m, src) = if hse { (HSE_HZ / 1_000_000, 1) } else { (HSI_HZ / 1_000_000, 0) };
        wr(RCC_PLLCFGR, m | (336 << 6) | (src << 22) | (7 << 24)); // PLLP = 0b00: ÷2
        modify(RCC_CR, 0, CR_PLLON);
        if !wait(RCC_CR, CR_PLLRDY, CR_PLLRDY) {
            return Clocks { hse, ..hsi };
        }
        // Flash: 5 wait states, prefetch (bit 8), instruction (9) and data (10) caches; read back
        // before the clock goes up.
        wr(FLASH_ACR, 5 | (1 << 8) | (1 << 9) | (1 << 10));
        if !wait(FLASH_ACR, 0b111, 5) {
            return Clocks { hse, ..hsi };
        }
        // AHB ÷1 (HPRE = 0), APB1 ÷4 (PPRE1 = 0b101: 42 MHz, its maximum), APB2 ÷2 (PPRE2 =
        // 0b100: 84 MHz), then SYSCLK from the PLL (SW = 0b10) and wait for SWS to say so.
        modify(RCC_CFGR, 0xFCF0, (0b101 << 10) | (0b100 << 13));
        modify(RCC_CFGR, 0b11, 0b10);
        if !wait(RCC_CFGR, 0b11 << 2, 0b10 << 2) {
            modify(RCC_CFGR, 0xFCF3, 0); // back to HSI undivided
            return Clocks { hse, ..hsi };
        }
        Clocks { sysclk: SYSCLK_HZ, pclk1: SYSCLK_HZ / 4, tim_apb1: SYSCLK_HZ / 2, hse }
    }
}

/// Sets up USART2 on PA2/PA3 at `baud`, 8N1, receive interrupt on (see the module overview).
///
/// # Safety
/// Once, after [`clocks`], before the USART2 interrupt is unmasked.
pub unsafe fn usart2(pclk1: u32, baud: u32) {
    // SAFETY: GPIOA and USART2 registers, owned by this module.
    unsafe {
        modify(RCC_AHB1ENR, 0, AHB1_GPIOAEN);
        modify(RCC_APB1ENR, 0, APB1_USART2EN);
        // PA2, PA3: alternate function 7 (USART2), fast speed, pull-up on RX.
        modify(GPIOA_AFRL, 0xFF << 8, 0x77 << 8);
        modify(GPIOA_OSPEEDR, 0xF << 4, 0b1010 << 4);
        modify(GPIOA_PUPDR, 0xF << 4, 0b01 << 6);
        modify(GPIOA_MODER, 0xF << 4, 0b1010 << 4);
        // Oversampling by 16: BRR = USARTDIV × 16 = f_PCLK1 / baud, rounded.
        wr(USART2_BRR, (pclk1 + baud / 2) / baud);
        wr(USART2_CR2, 0); // 1 stop bit
        wr(USART2_CR3, 0); // no flow control, no DMA
        // 8 data bits (M = 0), no parity (PCE = 0), transmitter, receiver and RXNE interrupt on.
        wr(USART2_CR1, CR1_UE | CR1_RXNEIE | CR1_TE | CR1_RE);
    }
}

/// Sets TIM2 to overflow every `period_s` seconds counting at 1 MHz from `tim_hz`, update
/// interrupt enabled, not yet counting ([`start_timer`]); returns the reload value + 1 (µs).
///
/// # Safety
/// Once, after [`clocks`], before the TIM2 interrupt is unmasked.
pub unsafe fn timer(tim_hz: u32, period_s: f64) -> u32 {
    let period_us = ((period_s * 1e6 + 0.5) as u32).max(2);
    // SAFETY: TIM2 registers, owned by this module.
    unsafe {
        modify(RCC_APB1ENR, 0, APB1_TIM2EN);
        wr(TIM2_PSC, tim_hz / 1_000_000 - 1);
        wr(TIM2_ARR, period_us - 1);
        wr(TIM2_CR1, (1 << 7) | (1 << 2)); // ARPE, URS: only an overflow interrupts
        wr(TIM2_EGR, 1); // UG: load PSC and ARR now
        wr(TIM2_SR, 0);
        wr(TIM2_DIER, 1); // UIE
    }
    period_us
}

/// Starts TIM2 (CEN).
///
/// # Safety
/// After [`timer`], with [`APP`] in place.
unsafe fn start_timer() {
    // SAFETY: TIM2 registers, owned by this module.
    unsafe { modify(TIM2_CR1, 0, 1) }
}

/// The two interrupts used (STM32F405/407 vector positions).
#[derive(Debug, Clone, Copy)]
#[repr(u16)]
enum Irq {
    Tim2 = 28,
    Usart2 = 38,
}

// SAFETY: the numbers are the parts' TIM2 and USART2 interrupt positions (RM0090 table 61).
unsafe impl cortex_m::interrupt::InterruptNumber for Irq {
    fn number(self) -> u16 {
        self as u16
    }
}

/// A single-producer, single-consumer byte ring (`S` a power of two): one end in an interrupt,
/// the other in another (or in thread mode).
struct Ring<const S: usize> {
    buf: UnsafeCell<[u8; S]>,
    /// Bytes written so far (producer).
    head: AtomicUsize,
    /// Bytes read so far (consumer).
    tail: AtomicUsize,
}

// SAFETY: the producer writes only `buf[head % S]` before publishing `head`, the consumer reads
// only `buf[tail % S]` below the published `head`; each index has one writer.
unsafe impl<const S: usize> Sync for Ring<S> {}

impl<const S: usize> Ring<S> {
    const fn new() -> Self {
        Self { buf: UnsafeCell::new([0; S]), head: AtomicUsize::new(0), tail: AtomicUsize::new(0) }
    }

    /// Producer: appends `b`; false when full.
    fn push(&self, b: u8) -> bool {
        let head = self.head.load(Ordering::Relaxed);
        if head.wrapping_sub(self.tail.load(Ordering::Acquire)) >= S {
            return false;
        }
        // SAFETY: slot `head % S` is the producer's until `head` is published.
        unsafe { (*self.buf.get())[head % S] = b };
        self.head.store(head.wrapping_add(1), Ordering::Release);
        true
    }

    /// Consumer: the oldest byte, if any.
    fn pop(&self) -> Option<u8> {
        let tail = self.tail.load(Ordering::Relaxed);
        if tail == self.head.load(Ordering::Acquire) {
            return None;
        }
        // SAFETY: slot `tail % S` was published by the producer and is not rewritten before
        // `tail` moves past it.
        let b = unsafe { (*self.buf.get())[tail % S] };
        self.tail.store(tail.wrapping_add(1), Ordering::Release);
        Some(b)
    }
}

/// Bytes received, USART2 interrupt → control interrupt.
static RX: Ring<1024> = Ring::new();
/// Bytes to send, control interrupt → USART2 interrupt.
static TX: Ring<1024> = Ring::new();
/// Bytes lost in hardware (USART2 overrun) so far.
static OVERRUNS: AtomicU32 = AtomicU32::new(0);
/// Bytes lost because [`RX`] was full so far.
static RX_FULL: AtomicU32 = AtomicU32::new(0);

/// Queues `bytes` for USART2 and turns the TXE interrupt on (waits while [`TX`] is full: the
/// USART2 interrupt, of higher priority, drains it meanwhile). The interrupt is also pended by
/// hand, so the first bytes go out at once (and on an emulator that raises no TXE interrupt).
fn send(bytes: &[u8]) {
    for &b in bytes {
        while !TX.push(b) {
            NVIC::pend(Irq::Usart2);
            core::hint::spin_loop();
        }
    }
    // SAFETY: TXEIE on; the read-modify-write in a critical section against the USART2
    // interrupt, which clears it.
    cortex_m::interrupt::free(|_| unsafe { modify(USART2_CR1, 0, CR1_TXEIE) });
    NVIC::pend(Irq::Usart2);
}

/// USART2 interrupt: a received byte into [`RX`], the next byte of [`TX`] out.
fn on_usart2() {
    // SAFETY: USART2 registers; reading SR then DR clears RXNE and ORE.
    unsafe {
        let sr = rd(USART2_SR);
        if sr & (SR_RXNE | SR_ORE) != 0 {
            let b = rd(USART2_DR) as u8;
            if sr & SR_ORE != 0 {
                OVERRUNS.fetch_add(1, Ordering::Relaxed);
            }
            if sr & SR_RXNE != 0 && !RX.push(b) {
                RX_FULL.fetch_add(1, Ordering::Relaxed);
            }
        }
        // Fill the transmitter while it takes bytes (one or two on the part: the data register
        // and the shift register), then leave TXEIE on until the ring is empty.
        if rd(USART2_CR1) & CR1_TXEIE != 0 {
            while rd(USART2_SR) & SR_TXE != 0 {
                match TX.pop() {
                    Some(b) => wr(USART2_DR, u32::from(b)),
                    None => {
                        modify(USART2_CR1, CR1_TXEIE, 0);
                        break;
                    }
                }
            }
        }
    }
}

/// The controller, its state and the link: owned by the control interrupt.
struct App {
    ctrl: Ctrl,
    state: <Ctrl as Controller<N>>::State,
    link: ControllerLink<N>,
    channels: usize,
    diag: [Real; N * MAX_DIAG],
    diag_wire: [f64; N * MAX_DIAG],
    /// Control periods so far (the link's clock).
    ticks: u64,
    /// Steps run.
    steps: u64,
    /// Good samples superseded by a newer one in the same period (not answered).
    superseded: u32,
    /// Deadline misses: a tick handler not done when the next tick came.
    misses: u32,
    /// The longest step \[cycles\].
    max_step: u32,
}

/// [`App`] in a static, written once in [`main`] before TIM2 starts, then touched only by the
/// TIM2 interrupt (which does not nest in itself).
struct Shared(UnsafeCell<MaybeUninit<App>>);
// SAFETY: see the type's documentation: one writer at a time by construction.
unsafe impl Sync for Shared {}
static APP: Shared = Shared(UnsafeCell::new(MaybeUninit::uninit()));

impl App {
    /// One control period: the received bytes, then the newest good sample's step.
    fn tick(&mut self) {
        // Run the USART2 interrupt once per tick as well: a received byte whose interrupt was
        // lost is read all the same (QEMU 7.2's USART model can drop the line of a byte that
        // arrives while the previous one is being read; on the part this finds nothing to do).
        NVIC::pend(Irq::Usart2);
        self.ticks += 1;
        let now = self.ticks;
        let mut newest: Option<SampleMsg<N>> = None;
        while let Some(byte) = RX.pop() {
            // The answer to a sample just refused, or the watchdog's safe command (as the QEMU
            // build polls before each byte).
            if let Some(safe) = self.link.poll(now) {
                send(safe.encode().as_bytes());
            }
            match self.link.push(byte, now) {
                Some(s) => {
                    if newest.replace(s).is_some() {
                        self.superseded = self.superseded.wrapping_add(1);
                    }
                }
                // The session hello: answer with what this build runs (as `main()` in main.rs).
                None => {
                    if let Some(hello) = self.link.take_hello() {
                        if hello.new {
                            self.state = self.ctrl.initial_state(); // a new session (main.rs)
                        }
                        let id = self.link.identity(super::identity(self.channels));
                        send(id.encode::<N>().as_bytes());
                    }
                }
            }
        }
        if let Some(safe) = self.link.poll(now) {
            send(safe.encode().as_bytes());
        }
        if let Some(s) = newest {
            let mut reply = self.step(&s);
            // SAFETY: TIM2's status register, read only.
            if unsafe { rd(TIM2_SR) } & TIM_UIF != 0 {
                reply.status.0 |= Status::LATE; // the next period began during this step
            }
            send(reply.encode().as_bytes());
            self.steps += 1;
        }
        // SAFETY: TIM2's status register, read only.
        if unsafe { rd(TIM2_SR) } & TIM_UIF != 0 {
            self.misses = self.misses.wrapping_add(1);
            if self.misses <= 10 || self.misses.is_multiple_of(1000) {
                defmt::warn!(
                    "deadline miss {=u32} at tick {=u64} (longest step {=u32} cycles)",
                    self.misses,
                    now,
                    self.max_step
                );
            }
        }
        if now.is_multiple_of(10_000) {
            defmt::info!(
                "tick {=u64}: {=u64} steps, {=u32} deadline misses, longest step {=u32} cycles, {=u32} superseded samples, {=u32} overruns, {=u32} lost to a full ring",
                now,
                self.steps,
                self.misses,
                self.max_step,
                self.superseded,
                OVERRUNS.load(Ordering::Relaxed),
                RX_FULL.load(Ordering::Relaxed)
            );
        }
    }

    /// One control step on a good sample, as `main()` in main.rs runs it: command, adaptation,
    /// diagnostics, the costs in DWT cycles.
    fn step(&mut self, s: &SampleMsg<N>) -> CommandMsg<N> {
        let y = sample(s);
        let t0 = DWT::cycle_count();
        let u = self.ctrl.command(&mut self.state, &y);
        let t1 = DWT::cycle_count();
        self.ctrl.adapt(&mut self.state, &y);
        self.ctrl.diagnostics(&self.state, &mut self.diag[..N * self.channels]);
        let t2 = DWT::cycle_count();
        let (cost_command, cost_step) = (t1.wrapping_sub(t0), t2.wrapping_sub(t0));
        self.max_step = self.max_step.max(cost_step);
        for (w, &d) in self.diag_wire.iter_mut().zip(&self.diag[..N * self.channels]) {
            *w = wide(d); // the wire carries f64
        }
        let u: [f64; N] = core::array::from_fn(|i| wide(u[i]));
        self.link.reply(s.k, u, &self.diag_wire[..N * self.channels], cost_command, cost_step)
    }
}

/// TIM2 interrupt: the control step.
fn on_tim2() {
    // SAFETY: TIM2's status register (rc_w0: writing 0 clears UIF); `APP` was written before
    // TIM2 started and only this interrupt uses it.
    unsafe {
        wr(TIM2_SR, !TIM_UIF);
        (*APP.0.get()).assume_init_mut().tick();
    }
}

/// Without a PAC, cortex-m-rt routes every device interrupt here (`irqn`: its position).
#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    match irqn {
        28 => on_tim2(),
        38 => on_usart2(),
        _ => panic!("unexpected interrupt {}", irqn),
    }
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    panic!("HardFault at pc {:#010x}, lr {:#010x}", ef.pc(), ef.lr())
}

#[entry]
fn main() -> ! {
    let mut core = cortex_m::Peripherals::take().unwrap_or_else(|| halt());
    // SAFETY: once each, in this order, interrupts still masked in the NVIC.
    let clocks = unsafe { clocks() };
    unsafe { usart2(clocks.pclk1, BAUD) };
    core.DCB.enable_trace();
    core.DWT.enable_cycle_counter();
    // Whether CYCCNT counts (an emulator may not model the DWT: it reads 0, and so do the costs).
    let c0 = DWT::cycle_count();
    cortex_m::asm::delay(100);
    let counting = DWT::cycle_count() != c0;
    let ctrl = match controller() {
        Ok(c) => c,
        Err(e) => panic!("the generated controller is refused by the core: {:?}", e),
    };
    let channels = ctrl.diagnostic_names().len().min(MAX_DIAG);
    let state = ctrl.initial_state();
    let deadline = WATCHDOG_PERIODS as u64; // the link's clock counts control periods
    let app = App {
        ctrl,
        state,
        link: ControllerLink::<N>::with_limit(deadline, SAMPLE_LIMIT),
        channels,
        diag: [0.0 as Real; N * MAX_DIAG],
        diag_wire: [0.0; N * MAX_DIAG],
        ticks: 0,
        steps: 0,
        superseded: 0,
        misses: 0,
        max_step: 0,
    };
    // SAFETY: before TIM2 starts: nothing else touches `APP`.
    unsafe { (*APP.0.get()).write(app) };
    let period_us = unsafe { timer(clocks.tim_apb1, PERIOD_S) };
    defmt::info!(
        "dzlab {=str} controller {=u64:#x}: SYSCLK {=u32} Hz ({=str}), USART2 {=u32} baud 8N1 (BRR from {=u32} Hz), control period {=u32} us ({=f64} s), DWT cycle counter counting: {=bool}",
        KIND,
        IDENTITY,
        clocks.sysclk,
        if clocks.hse { "HSE" } else { "HSI" },
        BAUD,
        clocks.pclk1,
        period_us,
        wide(PERIOD),
        counting
    );
    // SAFETY: priorities (4 bits on STM32F4, the upper nibble): USART2 above TIM2, so bytes
    // keep arriving during a step; then unmask both and start the control interrupt.
    unsafe {
        core.NVIC.set_priority(Irq::Usart2, 0x10);
        core.NVIC.set_priority(Irq::Tim2, 0x40);
        NVIC::unmask(Irq::Usart2);
        NVIC::unmask(Irq::Tim2);
        start_timer();
    }
    loop {
        cortex_m::asm::wfi();
    }
}

/// Set on the first panic: a panic while reporting one only stops.
static PANICKING: AtomicBool = AtomicBool::new(false);

/// USART2 written directly, polled (interrupts off), each byte's wait bounded (a panic before the
/// USART is set up sends nothing).
struct PanicSerial;

impl PanicSerial {
    /// Sends one byte; false if the transmitter never got ready.
    fn put(&mut self, b: u8) -> bool {
        // SAFETY: USART2 registers; interrupts are off, nothing else runs.
        unsafe {
            if !wait(USART2_SR, SR_TXE, SR_TXE) {
                return false;
            }
            wr(USART2_DR, u32::from(b));
        }
        true
    }
}

impl core::fmt::Write for PanicSerial {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        if s.bytes().all(|b| self.put(b)) { Ok(()) } else { Err(core::fmt::Error) }
    }
}

/// Reports the panic on USART2 (between two `0x00` frame delimiters, after the bytes already
/// queued) and to defmt, then spins.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    if !PANICKING.swap(true, Ordering::Relaxed) {
        let mut w = PanicSerial;
        while let Some(b) = TX.pop() {
            if !w.put(b) {
                break;
            }
        }
        let _ = write!(w, "\0PANIC {info}\r\n\0");
        defmt::error!("{}", defmt::Display2Format(info));
    }
    loop {
        core::hint::spin_loop();
    }
}
