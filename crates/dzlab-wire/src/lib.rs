//! # dzlab-wire: one wire protocol between a plant and a controller
//!
//! `no_std`, no `alloc`: the same code encodes and decodes on the host (the simulator, a lab rig
//! driven over UDP) and on the board (the firmware behind a UART). Two messages travel:
//!
//! - a **sample** (plant → controller): sample index `k`, time `t`, and per joint `q`, `q̇`, `q_d`,
//!   `q̇_d`, `q̈_d` and optionally the preview `q_d(t + nT)` — the fields of
//!   `dzlab_core::control::Sample`;
//! - a **command** (controller → plant): the command `u` for sample `k`, the controller's
//!   diagnostic channels, its link counters (bad frames, watchdog trips, rejected samples, held
//!   commands) and the cost of the step on the controller's clock.
//!
//! ## Layout (the one place it is written down)
//!
//! A frame on the wire is `COBS(payload ‖ crc) 0x00`: the payload and its CRC, byte-stuffed with
//! COBS (consistent overhead byte stuffing, via the `corncobs` crate) so that `0x00` occurs only
//! as the frame delimiter — a receiver that loses bytes resynchronises at the next `0x00`. `crc` is
//! CRC-32/ISO-HDLC (the zlib/Ethernet CRC, via the `crc` crate) of the payload, little-endian.
//! Every multi-byte field is little-endian; `f64` is IEEE 754 binary64 (its bits, so NaN payloads
//! and `-0.0` survive).
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 1 | version, [`VERSION`] (= 3; version 2 had no session id in the hello and the identity, version 1 no counters at 32 and 36 of the command) |
//! | 1 | 1 | kind: `0x53` (`'S'`) sample, `0x43` (`'C'`) command |
//! | 2 | 1 | `n`: joints, `1 ..=` [`MAX_JOINTS`] |
//! | 3 | 1 | sample: flags (bit 0: preview present; other bits 0) · command: `d`, diagnostic channels per joint, `0 ..=` [`MAX_DIAG`] |
//! | 4 | 4 | `seq` (u32): the sender's frame counter, +1 per frame it sends |
//! | 8 | 4 | `k` (u32): the sample index (a command carries the `k` of the sample it answers) |
//!
//! Sample body (payload length `20 + 40 n`, `+ 8 n` with the preview):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 12 | 8 | `t` \[s\] |
//! | 20 | 8 n | `q` \[rad\] |
//! | 20 + 8 n | 8 n | `q̇` \[rad/s\] |
//! | 20 + 16 n | 8 n | `q_d` \[rad\] |
//! | 20 + 24 n | 8 n | `q̇_d` \[rad/s\] |
//! | 20 + 32 n | 8 n | `q̈_d` \[rad/s²\] |
//! | 20 + 40 n | 8 n | preview `q_d(t + nT)` \[rad\], only with flag bit 0 |
//!
//! Command body (payload length `40 + 8 n + 8 n d`):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 12 | 1 | status: bit 0 [`Status::SAFE`] (a safe command, `u = 0`), bit 1 [`Status::REFUSED`] (with bit 0: the answer to sample `k`, refused, see below), bit 2 [`Status::LATE`] (its step missed the control period's deadline); other bits 0 |
//! | 13 | 3 | reserved, 0 |
//! | 16 | 4 | bad frames the controller has dropped (u32, wrapping) |
//! | 20 | 4 | watchdog trips so far (u32, wrapping) |
//! | 24 | 4 | cost of `command` (computing `u`) in controller clock ticks (u32) |
//! | 28 | 4 | cost of the whole step (`command` + `adapt` + diagnostics), ticks (u32) |
//! | 32 | 4 | samples refused so far for a value out of range (u32, wrapping) |
//! | 36 | 4 | commands held so far: the controller's `u` was not finite (u32, wrapping) |
//! | 40 | 8 n | `u` (the command entering the actuator) |
//! | 40 + 8 n | 8 n d | diagnostics, joint-major: channel `c` of joint `j` at index `j d + c` |
//!
//! A frame whose COBS is malformed, whose payload has another length than its header implies,
//! whose CRC, version, kind, joint count, flags, status or reserved bytes are wrong, or that is
//! longer than [`MAX_FRAME`] is rejected with a [`WireError`]; nothing in here panics on any
//! input (property-tested and fuzzed, see `fuzz/`).
//!
//! ## Session handshake: is the board running this scenario's controller?
//!
//! Before its first sample the plant sends a **hello** carrying the identity of the controller it
//! expects; the controller end answers with an **identity** frame describing the controller it
//! runs. The plant compares and refuses a board that runs another controller before any sample
//! is sent (`dzlab pil`: one line naming what differs, exit 2).
//!
//! The identity is [`identity_of`]: FNV-1a (64-bit) of the `{:?}` (Debug) text of the value
//! `(controller, control_period)`, where `controller` is the resolved runtime controller
//! (`dzlab_sim`'s `AnyController`: its kind, every parameter and gain, the nominal model, the
//! estimator, and its precision, as the `Single` variant) and `control_period` the scenario's
//! \[s\] (`f64`). The firmware's `build.rs` computes it from the same resolved controller it writes
//! out; the host from the one it loads. One parameter changed, one bit of a gain, or another
//! precision gives another identity (up to FNV's collisions, 2⁻⁶⁴ for unrelated texts).
//!
//! Hello (plant → controller), payload length 24:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 12 | header: version, kind `0x48` (`'H'`), `n`, 0, `seq` (the plant's, as a sample's), `k` = 0 |
//! | 12 | 8 | the identity the plant expects (u64) |
//! | 20 | 4 | the session id (u32, not 0): the plant picks a new one for each run |
//!
//! Identity (controller → plant), payload length 52:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 12 | header: version, kind `0x49` (`'I'`), `n`, `d` (its diagnostic channels per joint), `seq` (the controller's, as a command's), `k` = 0 |
//! | 12 | 8 | the identity of the controller it runs (u64) |
//! | 20 | 1 | its precision: 64 (`f64`) or 32 (`f32`) |
//! | 21 | 3 | reserved, 0 |
//! | 24 | 8 | its control period \[s\] (`f64`, as the scenario states it) |
//! | 32 | 8 | its sample limit (see "Safe inputs" below; SI units) |
//! | 40 | 8 | its controller kind, ASCII, zero-padded (`rasmc`, `pd`, `smc`) |
//! | 48 | 4 | the session id of the hello it answers (u32) |
//!
//! A hello is answered each time it arrives; it is neither a good nor a bad frame, and does not
//! arm the watchdog. A hello whose session id differs from the controller end's current one
//! **starts a session**: [`ControllerLink`] forgets the sequence state of the last one (the last
//! `seq` and `k`, a refusal not yet answered), disarms its watchdog and sets its counters to zero,
//! and [`ControllerLink::take_hello`] says the session is new, so the board starts its controller
//! from its initial state. A second run against a board that was never reset, or a run that a
//! board joins late, is thus the same as a run on a freshly started board. A hello repeating the
//! current session id (the plant resends its hello until the identity answers it: a board that
//! opens its port late misses the first ones) is answered again and resets nothing. The plant
//! takes only the identity echoing its own session id; one from an earlier hello or an earlier
//! run is skipped, as is every identity frame after the handshake.
//!
//! ## Safe inputs
//!
//! A frame can be well formed, its CRC right, and still hold a value no controller should see: a
//! NaN, `±inf`, or `1e308` from a broken sensor or a bug in the plant. The controller end refuses
//! such a sample: every value of the sample (`t`, `q`, `q̇`, `q_d`, `q̇_d`, `q̈_d`, the preview)
//! must be finite with `|x| ≤ limit` ([`SampleMsg::in_range`]; `limit` is the link's stated
//! parameter, [`SAMPLE_LIMIT`] = 10⁶ in SI units — rad, rad/s, rad/s², s — unless the board
//! states another with [`ControllerLink::with_limit`]). A refused sample is never handed to the
//! controller; it is counted (offset 32 of every later command) and answered at once by the safe
//! command for its `k`, status [`Status::SAFE`] `|` [`Status::REFUSED`], `u = 0` (the controller's
//! state is held as it was). Likewise a controller whose `u` is not finite: [`ControllerLink::reply`]
//! sends the refused safe command instead, counted at offset 36 — no non-finite `u` leaves the
//! controller end.
//!
//! ## Compact frames: 1 kHz on a serial port
//!
//! A full round trip of a 2-joint arm is a 106-byte sample and a 126-byte command (4 diagnostic
//! channels): 232 bytes, 2.52 ms at 921 600 baud (8N1: 10 bits a byte) — more than a 1-ms control
//! period. An `f32` controller loses nothing if the values travel as `f32` (the board rounds each
//! sample value to `f32` on arrival anyway, and its `u` and diagnostics are `f32`), so the plant may
//! send **compact** samples (kind `0x73`, `'s'`); the controller end answers each in kind, with a
//! compact command (`0x63`, `'c'`). Both have a CRC-16 (CRC-16/IBM-3740, alias CCITT-FALSE:
//! polynomial 0x1021, initial 0xFFFF, little-endian) instead of the CRC-32, and no `seq`: `k`
//! numbers the frames (a sample's `k` must advance; a command's must not go back, as a safe
//! command repeats the last `k`). COBS and the delimiter are as above.
//!
//! Compact sample (payload `12 + 20 n`, `+ 4 n` with the preview):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | version, `0x73`, `n`, flags: bit 0 preview present, bit 1 **diagnostics wanted** in the command; other bits 0 |
//! | 4 | 4 | `k` (u32) |
//! | 8 | 4 | `t` \[s\] (`f32`) |
//! | 12 | 4 n each | `q`, `q̇`, `q_d`, `q̇_d`, `q̈_d` (`f32`), then the preview if flagged |
//!
//! Compact command (payload `18 + 4 n + 4 n d`):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | version, `0x63`, `n`, `d` (0 unless the sample asked for the diagnostics) |
//! | 4 | 4 | `k` (u32) |
//! | 8 | 1 | status, as in the full command |
//! | 9 | 1 | counter slot, `= k %` [`COUNTER_SLOTS`]: 0 bad frames, 1 watchdog trips, 2 refused samples, 3 held commands |
//! | 10 | 2 | cost of `command`, ticks (u16, saturated at 65 535) |
//! | 12 | 2 | cost of the whole step, ticks (u16, saturated) |
//! | 14 | 4 | the counter of the slot (u32) |
//! | 18 | 4 n | `u` (`f32`) |
//! | 18 + 4 n | 4 n d | diagnostics (`f32`), joint-major |
//!
//! Each counter is thus refreshed every fourth command; [`PlantLink`] keeps the last value heard
//! of each. The costs fit a `u16` for a single-precision controller (≈ 2 000 instructions a
//! step); a saturated 65 535 means "at least".
//!
//! Budget ([`round_trip_bytes`]; frame bytes with COBS and delimiter, 2 joints, no preview, 8N1):
//!
//! | frames | sample + command | 115 200 baud | 921 600 baud | 2 000 000 baud |
//! |---|---|---|---|---|
//! | full, 4 diagnostic channels | 106 + 126 = 232 B | 20.1 ms | 2.52 ms | 1.16 ms |
//! | full, no diagnostics | 106 + 62 = 168 B | 14.6 ms | 1.82 ms | 0.84 ms |
//! | compact, 4 diagnostic channels | 56 + 62 = 118 B | 10.2 ms | 1.28 ms | 0.59 ms |
//! | compact, no diagnostics | 56 + 30 = 86 B | 7.5 ms | **0.93 ms** | 0.43 ms |
//!
//! At 921 600 baud only the compact frame without diagnostics fits a 1-ms period, with 0.07 ms
//! left for the board's step and the host's turnaround; the plant asks for the diagnostics in
//! every `m`-th sample only (`dzlab pil --frame compact --diag-every m`: a round trip of 1.28 ms
//! on those). The sample and the command travel on separate wires (full duplex), so each
//! direction alone uses 0.61 ms and 0.33 ms of the period; it is the lock-step round trip that
//! has to fit.
//!
//! The price: a corrupted compact frame passes CRC-16 once in 65 536 random corruptions (every
//! burst of up to 16 bits is caught; a test tries every single-byte change), against once in
//! 4·10⁹ for CRC-32.
//!
//! ## The two ends
//!
//! [`ControllerLink`] is the controller's end: it turns received bytes into samples, drops and
//! counts bad frames (and samples whose `seq` does not advance), refuses samples out of range (see
//! above), and runs the [`Watchdog`]: when no good sample has arrived for one deadline it hands out
//! the safe command (`u = 0`, status [`Status::SAFE`]), counted, and again after every further
//! deadline of silence.
//! [`PlantLink`] is the plant's end: it numbers the samples and decodes the commands.
//! Time is a `u64` tick count of the caller's clock (SysTick on the board, `Instant` on the host).
#![no_std]

use crc::{CRC_32_ISO_HDLC, Crc};

mod compact;
pub use compact::{
    COUNTER_SLOTS, KIND_COMMAND_COMPACT, KIND_SAMPLE_COMPACT, compact_command_len, compact_sample_len, frame_bytes,
    round_trip_bytes,
};

/// How a sample or command is laid out on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// `f64` values, CRC-32, every counter and cost in every command (the layout above).
    #[default]
    Full,
    /// `f32` values, CRC-16, one counter per command (module overview, "Compact frames"). In a
    /// sample, `diagnostics` asks for the controller's diagnostics in its command; in a command,
    /// it says whether it carries them.
    Compact {
        /// Diagnostics asked for (sample) or carried (command).
        diagnostics: bool,
    },
}

/// Protocol version written into every frame; a frame of another version is rejected.
pub const VERSION: u8 = 3;
/// Default bound on every value of a sample, in SI units (rad, rad/s, rad/s², s): a sample holding
/// a value with `|x| >` this, or a non-finite one, is refused by [`ControllerLink`]. 10⁶ is far
/// beyond any joint angle, speed, acceleration or run time of an arm (11.6 days) and far below where
/// `f32` (the single-precision board) or the controller's products overflow.
pub const SAMPLE_LIMIT: f64 = 1e6;
/// Most joints a frame can carry.
pub const MAX_JOINTS: usize = 7;
/// Most diagnostic channels per joint a command can carry.
pub const MAX_DIAG: usize = 4;
/// Kind byte of a sample.
pub const KIND_SAMPLE: u8 = b'S';
/// Kind byte of a command.
pub const KIND_COMMAND: u8 = b'C';
/// Kind byte of a hello (plant → controller, session handshake).
pub const KIND_HELLO: u8 = b'H';
/// Kind byte of an identity (controller → plant, the answer to a hello).
pub const KIND_IDENTITY: u8 = b'I';
const HELLO_LEN: usize = HEADER + 12;
const IDENTITY_LEN: usize = HEADER + 40;

/// FNV-1a, 64-bit (Fowler–Noll–Vo; offset basis 0xcbf29ce484222325, prime 0x100000001b3) of the
/// `{:?}` text of `value`, written as it is formatted (no allocation): the identity of a
/// controller (module overview, "Session handshake").
pub fn identity_of<T: core::fmt::Debug + ?Sized>(value: &T) -> u64 {
    struct Fnv(u64);
    impl core::fmt::Write for Fnv {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            for &b in s.as_bytes() {
                self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
            }
            Ok(())
        }
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let _ = core::fmt::write(&mut h, format_args!("{value:?}"));
    h.0
}

const HEADER: usize = 12;
const SAMPLE_FIXED: usize = HEADER + 8;
const COMMAND_FIXED: usize = HEADER + 28;
const CRC_LEN: usize = 4;

/// Payload length of a sample of `n` joints (without the CRC).
pub const fn sample_len(n: usize, preview: bool) -> usize {
    SAMPLE_FIXED + 8 * n * (5 + preview as usize)
}

/// Payload length of a command of `n` joints with `d` diagnostic channels each (without the CRC).
pub const fn command_len(n: usize, d: usize) -> usize {
    COMMAND_FIXED + 8 * n + 8 * n * d
}

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Longest payload plus CRC.
pub const MAX_RAW: usize = max(sample_len(MAX_JOINTS, true), command_len(MAX_JOINTS, MAX_DIAG)) + CRC_LEN;
/// Longest frame on the wire, delimiter included.
pub const MAX_FRAME: usize = corncobs::max_encoded_len(MAX_RAW);

/// An encoded frame (the first `len` bytes of `bytes`, ending with the `0x00` delimiter).
#[derive(Clone)]
pub struct Frame {
    bytes: [u8; MAX_FRAME],
    len: usize,
}

impl Frame {
    /// The bytes to send.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

impl core::fmt::Debug for Frame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Frame({:02x?})", self.as_bytes())
    }
}

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum WireError {
    /// The byte stuffing is malformed.
    Cobs,
    /// Longer than [`MAX_FRAME`] before a delimiter.
    TooLong,
    /// Shorter than a header and CRC.
    TooShort,
    /// The CRC does not match.
    Crc,
    /// Another protocol version.
    Version(u8),
    /// An unknown kind byte, or a message of the other kind than expected here.
    Kind(u8),
    /// Another joint count than this end runs.
    Joints(u8),
    /// More diagnostic channels than [`MAX_DIAG`].
    Diagnostics(u8),
    /// Unknown flag or status bits, or non-zero reserved bytes.
    Reserved,
    /// The payload length does not match the header.
    Length(usize),
    /// The sequence number did not advance (a stale or repeated frame).
    Stale(u32),
    /// A well-formed sample holding a non-finite value or one beyond the link's limit.
    OutOfRange,
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Cobs => f.write_str("malformed byte stuffing"),
            Self::TooLong => write!(f, "frame longer than {MAX_FRAME} bytes"),
            Self::TooShort => f.write_str("frame shorter than a header and CRC"),
            Self::Crc => f.write_str("CRC mismatch"),
            Self::Version(v) => write!(f, "protocol version {v}, expected {VERSION}"),
            Self::Kind(k) => write!(f, "unexpected message kind 0x{k:02x}"),
            Self::Joints(n) => write!(f, "frame for {n} joints"),
            Self::Diagnostics(d) => write!(f, "{d} diagnostic channels per joint, at most {MAX_DIAG}"),
            Self::Reserved => f.write_str("unknown flag/status bits or non-zero reserved bytes"),
            Self::Length(l) => write!(f, "payload of {l} bytes does not match its header"),
            Self::Stale(s) => write!(f, "stale sequence number {s}"),
            Self::OutOfRange => f.write_str("sample value non-finite or out of range"),
        }
    }
}

/// Status bits of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Status(pub u8);

impl Status {
    /// A safe command (`u = 0`): from the watchdog (no good sample arrived for one deadline), or,
    /// with [`Status::REFUSED`], the answer to a refused sample.
    pub const SAFE: u8 = 1;
    /// Set with [`Status::SAFE`] only: the answer to sample `k`, which the controller end refused
    /// (a value non-finite or beyond its limit), or whose command came out non-finite.
    pub const REFUSED: u8 = 2;
    /// The step that computed this command missed its deadline: it was not done when the next
    /// control period began (a board with a timer-driven loop sets it, the STM32F4 build; a
    /// board answering each sample as it comes never does).
    pub const LATE: u8 = 4;
    /// Whether this is a safe command.
    pub fn is_safe(self) -> bool {
        self.0 & Self::SAFE != 0
    }
    /// Whether this is the safe answer to a refused sample.
    pub fn is_refused(self) -> bool {
        self.0 & Self::REFUSED != 0
    }
    /// Whether the bits are a valid status: no unknown bit, and [`Status::REFUSED`] only with
    /// [`Status::SAFE`].
    fn valid(bits: u8) -> bool {
        bits & !(Self::SAFE | Self::REFUSED | Self::LATE) == 0 && (bits & Self::REFUSED == 0 || bits & Self::SAFE != 0)
    }
    /// Whether the step behind this command missed its deadline ([`Status::LATE`]).
    pub fn is_late(self) -> bool {
        self.0 & Self::LATE != 0
    }
}

/// A sample of an `N`-joint arm (plant → controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleMsg<const N: usize> {
    /// Frame counter of the sender.
    pub seq: u32,
    /// Sample index.
    pub k: u32,
    /// Sampling instant \[s\].
    pub t: f64,
    /// Joint angles \[rad\].
    pub q: [f64; N],
    /// Joint velocities \[rad/s\].
    pub dq: [f64; N],
    /// Reference \[rad\].
    pub q_ref: [f64; N],
    /// Reference velocity \[rad/s\].
    pub dq_ref: [f64; N],
    /// Reference acceleration \[rad/s²\].
    pub ddq_ref: [f64; N],
    /// Reference preview \[rad\], if the plant sends one.
    pub q_ref_ahead: Option<[f64; N]>,
    /// Its layout on the wire ([`Format::Full`] unless the plant sends compact frames).
    pub format: Format,
}

/// A command of an `N`-joint controller (controller → plant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandMsg<const N: usize> {
    /// Frame counter of the sender.
    pub seq: u32,
    /// Index of the sample this answers (for a safe command: of the last good sample).
    pub k: u32,
    /// Status bits.
    pub status: Status,
    /// Bad frames dropped by the controller so far.
    pub bad_frames: u32,
    /// Watchdog trips so far.
    pub watchdog_trips: u32,
    /// Ticks spent computing `u`.
    pub cost_command: u32,
    /// Ticks spent on the whole step.
    pub cost_step: u32,
    /// Samples refused so far (a value non-finite or beyond the limit).
    pub rejected_samples: u32,
    /// Commands held so far (the controller's `u` was not finite; the safe command went instead).
    pub held_commands: u32,
    /// The command.
    pub u: [f64; N],
    /// Diagnostic channels per joint (`0 ..=` [`MAX_DIAG`]).
    pub n_diag: u8,
    /// Diagnostics, joint-major (`diag[j * n_diag + c]`); entries past `N * n_diag` are zero.
    pub diag: [f64; MAX_JOINTS * MAX_DIAG],
    /// Its layout on the wire (the controller end answers in the format of the sample).
    pub format: Format,
}

/// The plant's hello: the identity of the controller it expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HelloMsg {
    /// Frame counter of the sender.
    pub seq: u32,
    /// The identity expected ([`identity_of`]).
    pub identity: u64,
    /// The session id (not 0): a new one starts a session on the controller end.
    pub session: u32,
}

/// The controller end's identity: what it runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentityMsg {
    /// Frame counter of the sender.
    pub seq: u32,
    /// The identity of its controller ([`identity_of`]).
    pub identity: u64,
    /// Its precision in bits: 64 or 32.
    pub precision: u8,
    /// Its diagnostic channels per joint.
    pub n_diag: u8,
    /// Its control period \[s\].
    pub period: f64,
    /// Its bound on sample values (SI units).
    pub limit: f64,
    /// Its controller kind, ASCII, zero-padded.
    pub kind: [u8; 8],
    /// The session id of the hello this answers.
    pub session: u32,
}

impl IdentityMsg {
    /// The kind as text (up to the first zero byte; `?` if it is not UTF-8).
    pub fn kind_str(&self) -> &str {
        let end = self.kind.iter().position(|&b| b == 0).unwrap_or(8);
        core::str::from_utf8(&self.kind[..end]).unwrap_or("?")
    }

    /// `name` as the zero-padded kind field (cut at 8 bytes).
    pub fn kind_field(name: &str) -> [u8; 8] {
        let mut k = [0u8; 8];
        for (d, s) in k.iter_mut().zip(name.bytes()) {
            *d = s;
        }
        k
    }
}

/// Either message. Not boxed: the crate has no allocator, and one message exists at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Message<const N: usize> {
    /// Plant → controller.
    Sample(SampleMsg<N>),
    /// Controller → plant.
    Command(CommandMsg<N>),
    /// Plant → controller, before the first sample.
    Hello(HelloMsg),
    /// Controller → plant, the answer to a hello.
    Identity(IdentityMsg),
}

impl HelloMsg {
    /// The frame of this hello for an `N`-joint link.
    pub fn encode<const N: usize>(&self) -> Frame {
        const { assert!(N >= 1 && N <= MAX_JOINTS) };
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.bytes(&[VERSION, KIND_HELLO, N as u8, 0]);
        w.u32(self.seq);
        w.u32(0);
        w.bytes(&self.identity.to_le_bytes());
        w.u32(self.session);
        let len = w.at;
        finish(&mut raw, len)
    }
}

impl IdentityMsg {
    /// The frame of this identity for an `N`-joint link (`n_diag` cut at [`MAX_DIAG`]).
    pub fn encode<const N: usize>(&self) -> Frame {
        const { assert!(N >= 1 && N <= MAX_JOINTS) };
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.bytes(&[VERSION, KIND_IDENTITY, N as u8, self.n_diag.min(MAX_DIAG as u8)]);
        w.u32(self.seq);
        w.u32(0);
        w.bytes(&self.identity.to_le_bytes());
        w.bytes(&[self.precision, 0, 0, 0]);
        w.f64s(&[self.period, self.limit]);
        w.bytes(&self.kind);
        w.u32(self.session);
        let len = w.at;
        finish(&mut raw, len)
    }
}

struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
    /// `v` rounded to `f32`, 4 bytes each (the compact frames' values).
    fn f32s(&mut self, v: &[f64]) {
        for &x in v {
            self.bytes(&(x as f32).to_bits().to_le_bytes());
        }
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn u8(&mut self) -> u8 {
        self.at += 1;
        self.buf[self.at - 1]
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }
    /// The next `B` bytes.
    fn array<const B: usize>(&mut self) -> [u8; B] {
        let mut b = [0; B];
        b.copy_from_slice(&self.buf[self.at..self.at + B]);
        self.at += B;
        b
    }
    fn f64s(&mut self, out: &mut [f64]) {
        for x in out {
            *x = f64::from_bits(u64::from_le_bytes(self.array()));
        }
    }
    /// `f32` values (the compact frames'), widened to `f64` exactly.
    fn f32s(&mut self, out: &mut [f64]) {
        for x in out {
            *x = f64::from(f32::from_bits(u32::from_le_bytes(self.array())));
        }
    }
}

/// Appends the CRC-32 and COBS-encodes `raw[..len]` into a frame.
fn finish(raw: &mut [u8; MAX_RAW], len: usize) -> Frame {
    finish_with(raw, len, false)
}

/// Appends the CRC (CRC-16 for a compact frame, else CRC-32) and COBS-encodes `raw[..len]`.
fn finish_with(raw: &mut [u8; MAX_RAW], len: usize, compact: bool) -> Frame {
    let end = if compact {
        let crc = compact::CRC16.checksum(&raw[..len]).to_le_bytes();
        raw[len..len + compact::CRC16_LEN].copy_from_slice(&crc);
        len + compact::CRC16_LEN
    } else {
        let crc = CRC32.checksum(&raw[..len]).to_le_bytes();
        raw[len..len + CRC_LEN].copy_from_slice(&crc);
        len + CRC_LEN
    };
    let mut frame = Frame { bytes: [0; MAX_FRAME], len: 0 };
    frame.len = corncobs::encode_buf(&raw[..end], &mut frame.bytes);
    frame
}

impl<const N: usize> SampleMsg<N> {
    /// Whether every value of the sample (`t`, `q`, `q̇`, `q_d`, `q̇_d`, `q̈_d` and the preview, if
    /// any) is finite with `|x| ≤ limit` (SI units). `false` for any NaN or `±inf`, whatever
    /// `limit` (a NaN `limit` refuses every sample).
    pub fn in_range(&self, limit: f64) -> bool {
        // `-limit <= x && x <= limit` is false for a NaN `x` (or `limit`) and for `±inf` when
        // `limit` is finite; an infinite `limit` still refuses the infinities (`is_finite`).
        let ok = |x: &f64| x.is_finite() && -limit <= *x && *x <= limit;
        ok(&self.t)
            && [&self.q, &self.dq, &self.q_ref, &self.dq_ref, &self.ddq_ref].iter().all(|v| v.iter().all(ok))
            && self.q_ref_ahead.as_ref().is_none_or(|p| p.iter().all(ok))
    }

    /// The frame of this sample, in its [`SampleMsg::format`].
    pub fn encode(&self) -> Frame {
        const { assert!(N >= 1 && N <= MAX_JOINTS) };
        if let Format::Compact { diagnostics } = self.format {
            return self.encode_compact(diagnostics);
        }
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.u8(VERSION);
        w.u8(KIND_SAMPLE);
        w.u8(N as u8);
        w.u8(self.q_ref_ahead.is_some() as u8);
        w.u32(self.seq);
        w.u32(self.k);
        w.f64s(&[self.t]);
        for v in [&self.q, &self.dq, &self.q_ref, &self.dq_ref, &self.ddq_ref] {
            w.f64s(v);
        }
        if let Some(p) = &self.q_ref_ahead {
            w.f64s(p);
        }
        let len = w.at;
        finish(&mut raw, len)
    }
}

impl<const N: usize> CommandMsg<N> {
    /// A command with zero counters and costs, no diagnostics.
    pub fn new(k: u32, u: [f64; N]) -> Self {
        Self {
            seq: 0,
            k,
            status: Status::default(),
            bad_frames: 0,
            watchdog_trips: 0,
            cost_command: 0,
            cost_step: 0,
            rejected_samples: 0,
            held_commands: 0,
            u,
            n_diag: 0,
            diag: [0.0; MAX_JOINTS * MAX_DIAG],
            format: Format::Full,
        }
    }

    /// The diagnostics in use (`N * n_diag` values, joint-major).
    pub fn diagnostics(&self) -> &[f64] {
        &self.diag[..N * self.n_diag as usize]
    }

    /// The frame of this command, in its [`CommandMsg::format`]. `n_diag` must be `≤`
    /// [`MAX_DIAG`] (checked in debug builds; larger values are written as [`MAX_DIAG`]).
    pub fn encode(&self) -> Frame {
        const { assert!(N >= 1 && N <= MAX_JOINTS) };
        debug_assert!(self.n_diag as usize <= MAX_DIAG);
        if matches!(self.format, Format::Compact { .. }) {
            return self.encode_compact();
        }
        let d = (self.n_diag as usize).min(MAX_DIAG);
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.u8(VERSION);
        w.u8(KIND_COMMAND);
        w.u8(N as u8);
        w.u8(d as u8);
        w.u32(self.seq);
        w.u32(self.k);
        let status = if Status::valid(self.status.0) { self.status.0 } else { self.status.0 & Status::SAFE };
        w.bytes(&[status, 0, 0, 0]);
        for v in [
            self.bad_frames,
            self.watchdog_trips,
            self.cost_command,
            self.cost_step,
            self.rejected_samples,
            self.held_commands,
        ] {
            w.u32(v);
        }
        w.f64s(&self.u);
        w.f64s(&self.diag[..N * d]);
        let len = w.at;
        finish(&mut raw, len)
    }
}

impl<const N: usize> Message<N> {
    /// Decodes one un-stuffed payload with its CRC (what is between two delimiters, after COBS
    /// decoding). Checks the CRC first, then every header field and the length.
    pub fn decode(raw: &[u8]) -> Result<Self, WireError> {
        // A compact frame (its kind byte says so) has a CRC-16 and a shorter header.
        let compact = raw.len() > 1 && matches!(raw[1], KIND_SAMPLE_COMPACT | KIND_COMMAND_COMPACT);
        let (header, crc_len) = if compact { (compact::COMPACT_HEADER, compact::CRC16_LEN) } else { (HEADER, CRC_LEN) };
        if raw.len() < header + crc_len {
            return Err(WireError::TooShort);
        }
        let (payload, crc) = raw.split_at(raw.len() - crc_len);
        let crc_ok = if compact {
            compact::CRC16.checksum(payload).to_le_bytes() == crc
        } else {
            CRC32.checksum(payload).to_le_bytes() == crc
        };
        if !crc_ok {
            return Err(WireError::Crc);
        }
        let mut r = Reader { buf: payload, at: 0 };
        let (version, kind, n, x) = (r.u8(), r.u8(), r.u8(), r.u8());
        if version != VERSION {
            return Err(WireError::Version(version));
        }
        if n as usize != N {
            return Err(WireError::Joints(n));
        }
        if compact {
            return compact::decode::<N>(payload, kind, x, r.u32());
        }
        let (seq, k) = (r.u32(), r.u32());
        match kind {
            KIND_SAMPLE => {
                if x > 1 {
                    return Err(WireError::Reserved);
                }
                if payload.len() != sample_len(N, x == 1) {
                    return Err(WireError::Length(payload.len()));
                }
                let mut t = [0.0];
                r.f64s(&mut t);
                let mut m = SampleMsg {
                    seq,
                    k,
                    t: t[0],
                    q: [0.0; N],
                    dq: [0.0; N],
                    q_ref: [0.0; N],
                    dq_ref: [0.0; N],
                    ddq_ref: [0.0; N],
                    q_ref_ahead: None,
                    format: Format::Full,
                };
                for v in [&mut m.q, &mut m.dq, &mut m.q_ref, &mut m.dq_ref, &mut m.ddq_ref] {
                    r.f64s(v);
                }
                if x == 1 {
                    let mut p = [0.0; N];
                    r.f64s(&mut p);
                    m.q_ref_ahead = Some(p);
                }
                Ok(Message::Sample(m))
            }
            KIND_COMMAND => {
                if x as usize > MAX_DIAG {
                    return Err(WireError::Diagnostics(x));
                }
                if payload.len() != command_len(N, x as usize) {
                    return Err(WireError::Length(payload.len()));
                }
                let status = r.u8();
                if !Status::valid(status) || r.u8() != 0 || r.u8() != 0 || r.u8() != 0 {
                    return Err(WireError::Reserved);
                }
                let mut m = CommandMsg::new(k, [0.0; N]);
                m.seq = seq;
                m.status = Status(status);
                m.bad_frames = r.u32();
                m.watchdog_trips = r.u32();
                m.cost_command = r.u32();
                m.cost_step = r.u32();
                m.rejected_samples = r.u32();
                m.held_commands = r.u32();
                r.f64s(&mut m.u);
                m.n_diag = x;
                r.f64s(&mut m.diag[..N * x as usize]);
                Ok(Message::Command(m))
            }
            KIND_HELLO | KIND_IDENTITY => {
                let want = if kind == KIND_HELLO { HELLO_LEN } else { IDENTITY_LEN };
                if payload.len() != want {
                    return Err(WireError::Length(payload.len()));
                }
                if k != 0 || (kind == KIND_HELLO && x != 0) {
                    return Err(WireError::Reserved);
                }
                let mut id = [0u8; 8];
                id.copy_from_slice(&payload[12..20]);
                let identity = u64::from_le_bytes(id);
                if kind == KIND_HELLO {
                    r.at = 20;
                    let session = r.u32();
                    if session == 0 {
                        return Err(WireError::Reserved);
                    }
                    return Ok(Message::Hello(HelloMsg { seq, identity, session }));
                }
                if x as usize > MAX_DIAG {
                    return Err(WireError::Diagnostics(x));
                }
                r.at = 20;
                let precision = r.u8();
                if !matches!(precision, 32 | 64) || r.u8() != 0 || r.u8() != 0 || r.u8() != 0 {
                    return Err(WireError::Reserved);
                }
                let mut pl = [0.0; 2];
                r.f64s(&mut pl);
                let mut kind = [0u8; 8];
                kind.copy_from_slice(&payload[40..48]);
                r.at = 48;
                let session = r.u32();
                Ok(Message::Identity(IdentityMsg {
                    seq,
                    identity,
                    precision,
                    n_diag: x,
                    period: pl[0],
                    limit: pl[1],
                    kind,
                    session,
                }))
            }
            other => Err(WireError::Kind(other)),
        }
    }
}

/// Splits a byte stream into frames at the `0x00` delimiters and decodes them (fixed buffer of
/// [`MAX_FRAME`] bytes; empty frames, i.e. repeated delimiters, are skipped silently).
#[derive(Clone)]
pub struct FrameReader {
    buf: [u8; MAX_FRAME],
    len: usize,
    overflow: bool,
}

impl Default for FrameReader {
    fn default() -> Self {
        Self { buf: [0; MAX_FRAME], len: 0, overflow: false }
    }
}

impl core::fmt::Debug for FrameReader {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FrameReader").field("len", &self.len).field("overflow", &self.overflow).finish()
    }
}

impl FrameReader {
    /// A reader with an empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds one byte; at a delimiter returns the decoded message or why the frame was rejected.
    pub fn push<const N: usize>(&mut self, byte: u8) -> Option<Result<Message<N>, WireError>> {
        if byte != 0 {
            if self.len < MAX_FRAME {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflow = true;
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.len = 0;
        self.overflow = false;
        if overflow {
            return Some(Err(WireError::TooLong));
        }
        if len == 0 {
            return None;
        }
        let raw = &mut self.buf[..len];
        Some(match corncobs::decode_in_place(raw) {
            Ok(n) => Message::decode(&raw[..n]),
            Err(_) => Err(WireError::Cobs),
        })
    }
}

/// Counters of one end of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Good frames received.
    pub good: u32,
    /// Frames dropped (malformed, wrong CRC/header/length, stale sequence number).
    pub bad: u32,
    /// Watchdog trips (controller end only).
    pub watchdog_trips: u32,
    /// Well-formed samples refused for a value non-finite or beyond the limit (controller end
    /// only; not in `good` or `bad`).
    pub rejected_samples: u32,
    /// Commands held: the controller's `u` was not finite, the safe command went instead
    /// (controller end only).
    pub held_commands: u32,
}

/// A deadline on the time since the last good frame. Armed by the first frame, good
/// ([`Watchdog::feed`]) or bad ([`Watchdog::arm`]);
/// [`Watchdog::poll`] trips once per deadline of silence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    deadline: u64,
    since: Option<u64>,
}

impl Watchdog {
    /// A watchdog with `deadline` ticks (≥ 1), disarmed until the first good frame.
    pub fn new(deadline: u64) -> Self {
        Self { deadline: deadline.max(1), since: None }
    }

    /// The deadline in ticks.
    pub fn deadline(&self) -> u64 {
        self.deadline
    }

    /// Arms a disarmed watchdog at `now` (a frame arrived, even a bad one: the link is up);
    /// an armed one is left as it is.
    pub fn arm(&mut self, now: u64) {
        self.since.get_or_insert(now);
    }

    /// A good frame arrived at `now`.
    pub fn feed(&mut self, now: u64) {
        self.since = Some(now);
    }

    /// Whether a deadline has passed since the last good frame (or the last trip) at `now`; a
    /// trip restarts the deadline, so silence trips it once per deadline.
    pub fn poll(&mut self, now: u64) -> bool {
        match self.since {
            Some(t) if now.wrapping_sub(t) >= self.deadline => {
                self.since = Some(now);
                true
            }
            _ => false,
        }
    }

    /// Ticks since the last good frame or trip (`None` while disarmed).
    pub fn elapsed(&self, now: u64) -> Option<u64> {
        self.since.map(|t| now.wrapping_sub(t))
    }
}

/// The controller's end of a link: bytes in, samples out; commands (and the watchdog's safe
/// commands) numbered and counted.
#[derive(Debug, Clone)]
pub struct ControllerLink<const N: usize> {
    reader: FrameReader,
    watchdog: Watchdog,
    stats: LinkStats,
    seq: u32,
    last_seq: Option<u32>,
    last_k: u32,
    limit: f64,
    /// The `k` of a refused sample whose safe answer [`ControllerLink::poll`] has yet to hand out.
    refused: Option<u32>,
    /// The hello not yet answered, and whether it started a session.
    hello: Option<(HelloMsg, bool)>,
    /// The current session id (`None` before the first hello).
    session: Option<u32>,
    /// The format of the last sample: commands answer in it.
    format: Format,
}

/// A hello received by the controller end ([`ControllerLink::take_hello`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionStart {
    /// The identity the plant expects.
    pub identity: u64,
    /// Its session id (echoed in the identity).
    pub session: u32,
    /// Whether it started a session: the link's sequence state and counters were reset, and the
    /// controller must start from its initial state.
    pub new: bool,
}

impl<const N: usize> ControllerLink<N> {
    /// A link whose watchdog trips after `deadline` ticks without a good sample, refusing samples
    /// beyond [`SAMPLE_LIMIT`].
    pub fn new(deadline: u64) -> Self {
        Self::with_limit(deadline, SAMPLE_LIMIT)
    }

    /// A link as [`ControllerLink::new`] that refuses every sample holding a value non-finite or
    /// with `|x| > limit` (SI units; see the module overview, "Safe inputs").
    pub fn with_limit(deadline: u64, limit: f64) -> Self {
        Self {
            reader: FrameReader::new(),
            watchdog: Watchdog::new(deadline),
            stats: LinkStats::default(),
            seq: 0,
            last_seq: None,
            last_k: 0,
            limit,
            refused: None,
            hello: None,
            session: None,
            format: Format::Full,
        }
    }

    /// The bound on a sample's values (SI units).
    pub fn limit(&self) -> f64 {
        self.limit
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The watchdog.
    pub fn watchdog(&self) -> &Watchdog {
        &self.watchdog
    }

    /// Feeds one received byte at time `now`; returns a good sample when a frame completes. A bad
    /// frame, a command, or a sample whose `seq` does not advance is dropped and counted. A
    /// sample holding a value out of range ([`SampleMsg::in_range`]) is refused: counted, not
    /// returned, its safe answer handed out by the next [`ControllerLink::poll`] (call it before
    /// the next byte); the watchdog is armed, not fed.
    pub fn push(&mut self, byte: u8, now: u64) -> Option<SampleMsg<N>> {
        match self.reader.push::<N>(byte)? {
            Ok(Message::Sample(s))
                if self.last_seq.is_none_or(|l| s.seq.wrapping_sub(l) as i32 > 0) && !s.in_range(self.limit) =>
            {
                self.last_seq = Some(s.seq); // an authentic frame (its CRC holds): its number is spent
                self.format = s.format;
                self.stats.rejected_samples = self.stats.rejected_samples.wrapping_add(1);
                self.refused = Some(s.k);
                self.watchdog.arm(now);
                None
            }
            Ok(Message::Hello(h)) => {
                let new = self.session != Some(h.session);
                if new {
                    // A session starts: nothing of the last one counts (module overview).
                    self.session = Some(h.session);
                    self.last_seq = None;
                    self.last_k = 0;
                    self.refused = None;
                    self.stats = LinkStats::default();
                    self.watchdog = Watchdog::new(self.watchdog.deadline());
                }
                // A repeat of a hello of the same session not yet answered keeps its `new`.
                let new = new || self.hello.is_some_and(|(_, n)| n);
                self.hello = Some((h, new));
                None
            }
            Ok(Message::Sample(s)) if self.last_seq.is_none_or(|l| s.seq.wrapping_sub(l) as i32 > 0) => {
                self.last_seq = Some(s.seq);
                self.last_k = s.k;
                self.format = s.format;
                self.stats.good = self.stats.good.wrapping_add(1);
                self.watchdog.feed(now);
                Some(s)
            }
            _ => {
                self.stats.bad = self.stats.bad.wrapping_add(1);
                self.watchdog.arm(now);
                None
            }
        }
    }

    /// The safe command to send now, if any: the answer to a sample just refused (status
    /// [`Status::SAFE`] `|` [`Status::REFUSED`], its `k`), else the watchdog's at `now` when a
    /// deadline has passed without a good sample (counted), else `None`.
    pub fn poll(&mut self, now: u64) -> Option<CommandMsg<N>> {
        if let Some(k) = self.refused.take() {
            return Some(self.refusal(k));
        }
        if !self.watchdog.poll(now) {
            return None;
        }
        self.stats.watchdog_trips = self.stats.watchdog_trips.wrapping_add(1);
        let mut c = CommandMsg::new(self.last_k, [0.0; N]);
        c.status = Status(Status::SAFE);
        Some(self.stamp(c))
    }

    /// The reply to sample `k`: command `u`, diagnostics (joint-major, at most `N *`
    /// [`MAX_DIAG`] values; `diag.len()` must be a multiple of `N`) and costs in ticks. A `u`
    /// with a non-finite entry is held: the reply is the refused safe command for `k` (`u = 0`,
    /// no diagnostics, costs kept), counted in [`LinkStats::held_commands`].
    pub fn reply(&mut self, k: u32, u: [f64; N], diag: &[f64], cost_command: u32, cost_step: u32) -> CommandMsg<N> {
        if !u.iter().all(|x| x.is_finite()) {
            self.stats.held_commands = self.stats.held_commands.wrapping_add(1);
            let mut c = self.refusal(k);
            c.cost_command = cost_command;
            c.cost_step = cost_step;
            return c;
        }
        let mut c = CommandMsg::new(k, u);
        // A compact sample that did not ask for the diagnostics gets none.
        let d =
            if self.format == (Format::Compact { diagnostics: false }) { 0 } else { (diag.len() / N).min(MAX_DIAG) };
        c.n_diag = d as u8;
        c.diag[..N * d].copy_from_slice(&diag[..N * d]);
        c.cost_command = cost_command;
        c.cost_step = cost_step;
        self.stamp(c)
    }

    /// The hello that has arrived since the last call, if any: answer it with
    /// [`ControllerLink::identity`] (the comparison is the plant's); when it started a session
    /// ([`SessionStart::new`]), restart the controller from its initial state first.
    pub fn take_hello(&mut self) -> Option<SessionStart> {
        self.hello.take().map(|(h, new)| SessionStart { identity: h.identity, session: h.session, new })
    }

    /// The current session id (`None` before the first hello).
    pub fn session(&self) -> Option<u32> {
        self.session
    }

    /// The answer to a hello: `id` numbered (`seq`) as this end's frames are, with the current
    /// session id.
    pub fn identity(&mut self, mut id: IdentityMsg) -> IdentityMsg {
        id.session = self.session.unwrap_or(0);
        id.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        id
    }

    /// The safe answer to sample `k`, refused (numbered and counted).
    fn refusal(&mut self, k: u32) -> CommandMsg<N> {
        let mut c = CommandMsg::new(k, [0.0; N]);
        c.status = Status(Status::SAFE | Status::REFUSED);
        self.stamp(c)
    }

    fn stamp(&mut self, mut c: CommandMsg<N>) -> CommandMsg<N> {
        c.format = match self.format {
            Format::Full => Format::Full,
            Format::Compact { .. } => Format::Compact { diagnostics: c.n_diag > 0 },
        };
        c.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        c.bad_frames = self.stats.bad;
        c.watchdog_trips = self.stats.watchdog_trips;
        c.rejected_samples = self.stats.rejected_samples;
        c.held_commands = self.stats.held_commands;
        c
    }
}

/// The plant's end of a link: samples numbered, commands decoded and counted.
#[derive(Debug, Clone, Default)]
pub struct PlantLink<const N: usize> {
    reader: FrameReader,
    stats: LinkStats,
    seq: u32,
    last_seq: Option<u32>,
    /// The controller's counters as last heard (a compact command carries one of them).
    counters: [u32; COUNTER_SLOTS as usize],
}

impl<const N: usize> PlantLink<N> {
    /// A fresh link.
    pub fn new() -> Self {
        Self {
            reader: FrameReader::new(),
            stats: LinkStats::default(),
            seq: 0,
            last_seq: None,
            counters: [0; COUNTER_SLOTS as usize],
        }
    }

    /// Counters so far (`bad`: commands dropped here).
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The hello expecting `identity`, numbered as the samples are.
    pub fn hello(&mut self, identity: u64, session: u32) -> Frame {
        let h = HelloMsg { seq: self.seq, identity, session };
        self.seq = self.seq.wrapping_add(1);
        h.encode::<N>()
    }

    /// Numbers a sample (`seq` is overwritten) and encodes it.
    pub fn sample(&mut self, mut s: SampleMsg<N>) -> Frame {
        s.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        s.encode()
    }

    /// Feeds one received byte; returns a good command when a frame completes. A bad frame, a
    /// sample, or a command whose `seq` does not advance is dropped and counted; an identity (the
    /// answer to a repeated hello, after the handshake) is skipped, not counted. A compact
    /// command is numbered by its `k`, which a safe command repeats: its `k` must not go back.
    /// Its counters are the controller's as last heard: the one it carries, the others from
    /// earlier commands.
    pub fn push(&mut self, byte: u8) -> Option<CommandMsg<N>> {
        match self.reader.push::<N>(byte)? {
            Ok(Message::Command(mut c))
                if self.last_seq.is_none_or(|l| {
                    let ahead = c.seq.wrapping_sub(l) as i32;
                    ahead > 0 || (ahead == 0 && c.format != Format::Full)
                }) =>
            {
                self.last_seq = Some(c.seq);
                self.stats.good = self.stats.good.wrapping_add(1);
                if c.format == Format::Full {
                    self.counters = c.counters();
                } else {
                    let slot = (c.k % COUNTER_SLOTS) as usize;
                    self.counters[slot] = c.counters()[slot];
                    for (i, &v) in self.counters.iter().enumerate() {
                        c.set_counter(i, v);
                    }
                }
                Some(c)
            }
            Ok(Message::Identity(_)) => None,
            _ => {
                self.stats.bad = self.stats.bad.wrapping_add(1);
                None
            }
        }
    }
}

#[cfg(test)]
extern crate std;

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn sample() -> SampleMsg<2> {
        SampleMsg {
            seq: 7,
            k: 42,
            t: 0.042,
            q: [0.1, -0.2],
            dq: [1.5, -0.0],
            q_ref: [2.0, 1.0],
            dq_ref: [0.3, 0.4],
            ddq_ref: [-1.0, f64::MIN_POSITIVE],
            q_ref_ahead: None,
            format: Format::Full,
        }
    }

    fn frames(bytes: &[u8]) -> [Option<Result<Message<2>, WireError>>; 1] {
        let mut r = FrameReader::new();
        let mut last = None;
        for &b in bytes {
            if let Some(m) = r.push::<2>(b) {
                last = Some(m);
            }
        }
        [last]
    }

    #[test]
    fn layout_is_the_documented_one() {
        let s = sample();
        let f = s.encode();
        let mut raw = f.as_bytes()[..f.as_bytes().len() - 1].to_vec();
        let n = corncobs::decode_in_place(&mut raw).unwrap();
        let raw = &raw[..n];
        assert_eq!(raw.len(), sample_len(2, false) + 4);
        assert_eq!(&raw[..4], &[VERSION, b'S', 2, 0]);
        assert_eq!(&raw[4..8], &7u32.to_le_bytes());
        assert_eq!(&raw[8..12], &42u32.to_le_bytes());
        assert_eq!(&raw[12..20], &0.042f64.to_le_bytes());
        assert_eq!(&raw[20..28], &0.1f64.to_le_bytes());
        // dq_2 = -0.0 at 20 + 8·2 + 8
        assert_eq!(&raw[44..52], &(-0.0f64).to_le_bytes());
        let crc = CRC32.checksum(&raw[..raw.len() - 4]);
        assert_eq!(&raw[raw.len() - 4..], &crc.to_le_bytes());
        // CRC-32/ISO-HDLC check value.
        assert_eq!(CRC32.checksum(b"123456789"), 0xCBF4_3926);
        assert_eq!(*f.as_bytes().last().unwrap(), 0);
        assert!(!f.as_bytes()[..f.as_bytes().len() - 1].contains(&0));
    }

    #[test]
    fn command_layout_and_round_trip() {
        let mut link = ControllerLink::<2>::new(10);
        let c = link.reply(5, [1.25, -3.5], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], 100, 250);
        assert_eq!(c.n_diag, 4);
        let f = c.encode();
        assert_eq!(frames(f.as_bytes()), [Some(Ok(Message::Command(c)))]);
        let mut raw = f.as_bytes()[..f.as_bytes().len() - 1].to_vec();
        let n = corncobs::decode_in_place(&mut raw).unwrap();
        assert_eq!(n, command_len(2, 4) + 4);
        assert_eq!(&raw[..4], &[VERSION, b'C', 2, 4]);
        assert_eq!(&raw[24..28], &100u32.to_le_bytes());
        assert_eq!(&raw[28..32], &250u32.to_le_bytes());
        assert_eq!(&raw[32..40], &[0; 8], "no sample refused, no command held");
        assert_eq!(&raw[40..48], &1.25f64.to_le_bytes());
        assert_eq!(&raw[56..64], &1.0f64.to_le_bytes());
    }

    /// Feeds one frame; returns the sample it gave, if any.
    fn feed(ctrl: &mut ControllerLink<2>, f: &Frame, now: u64) -> Option<SampleMsg<2>> {
        f.as_bytes().iter().filter_map(|&b| ctrl.push(b, now)).next()
    }

    #[test]
    fn samples_out_of_range_are_refused_counted_and_answered_safe() {
        // Every field, each kind of bad value; |x| = SAMPLE_LIMIT itself is accepted.
        type Poke = fn(&mut SampleMsg<2>, f64);
        let fields: [(&str, Poke); 7] = [
            ("t", |s, x| s.t = x),
            ("q_1", |s, x| s.q[0] = x),
            ("dq_2", |s, x| s.dq[1] = x),
            ("q_ref_1", |s, x| s.q_ref[0] = x),
            ("dq_ref_2", |s, x| s.dq_ref[1] = x),
            ("ddq_ref_1", |s, x| s.ddq_ref[0] = x),
            ("preview_2", |s, x| s.q_ref_ahead = Some([0.0, x])),
        ];
        let bad =
            [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, SAMPLE_LIMIT * (1.0 + f64::EPSILON)];
        let mut plant = PlantLink::<2>::new();
        let mut ctrl = ControllerLink::<2>::new(5);
        let mut refused = 0;
        for (name, poke) in fields {
            for x in bad {
                let mut s = sample();
                s.k = 1000 + refused;
                poke(&mut s, x);
                assert!(!s.in_range(SAMPLE_LIMIT), "{name} = {x}");
                assert_eq!(feed(&mut ctrl, &plant.sample(s), 0), None, "{name} = {x} reached the controller");
                refused += 1;
                assert_eq!(ctrl.stats().rejected_samples, refused);
                let c = ctrl.poll(0).expect("a refused sample is answered at once");
                assert!(c.status.is_safe() && c.status.is_refused(), "{name} = {x}: {c:?}");
                assert_eq!(
                    (c.k, c.u, c.rejected_samples, c.watchdog_trips),
                    (1000 + refused - 1, [0.0; 2], refused, 0)
                );
                assert_eq!(ctrl.poll(0), None, "answered once");
                // The answer survives the wire.
                let mut r = FrameReader::new();
                let back = c.encode().as_bytes().iter().filter_map(|&b| r.push::<2>(b)).next();
                assert_eq!(back, Some(Ok(Message::Command(c))));
            }
            let mut edge = sample();
            poke(&mut edge, -SAMPLE_LIMIT);
            assert!(feed(&mut ctrl, &plant.sample(edge), 0).is_some(), "{name} = -limit is in range");
        }
        let st = ctrl.stats();
        assert_eq!((st.good, st.bad, st.rejected_samples), (7, 0, 7 * bad.len() as u32));
        // A stated, tighter limit.
        let mut tight = ControllerLink::<2>::with_limit(5, 1.0);
        assert_eq!(tight.limit(), 1.0);
        assert_eq!(feed(&mut tight, &plant.sample(sample()), 0), None, "q_ref_1 = 2 rad > 1");
        assert!(tight.poll(0).is_some_and(|c| c.status.is_refused()));
    }

    #[test]
    fn a_refused_sample_arms_but_does_not_feed_the_watchdog() {
        let mut plant = PlantLink::<2>::new();
        let mut ctrl = ControllerLink::<2>::new(5);
        assert!(feed(&mut ctrl, &plant.sample(sample()), 10).is_some());
        let mut s = sample();
        s.q[0] = f64::NAN;
        assert_eq!(feed(&mut ctrl, &plant.sample(s), 12), None);
        assert!(ctrl.poll(12).is_some_and(|c| c.status.is_refused()));
        let trip = ctrl.poll(15).expect("the deadline counts from the last good sample, at 10");
        assert!(trip.status.is_safe() && !trip.status.is_refused());
        assert_eq!((trip.k, trip.watchdog_trips, trip.rejected_samples), (42, 1, 1));
        // A replay of the refused frame is stale (its seq was spent), not refused again.
        let mut stale = ControllerLink::<2>::new(5);
        let mut p2 = PlantLink::<2>::new();
        let f = p2.sample(s);
        assert_eq!(feed(&mut stale, &f, 0), None);
        assert_eq!(feed(&mut stale, &f, 0), None);
        assert_eq!((stale.stats().rejected_samples, stale.stats().bad), (1, 1));
    }

    #[test]
    fn hello_and_identity_round_trip_in_the_documented_layout() {
        let mut plant = PlantLink::<2>::new();
        let mut ctrl = ControllerLink::<2>::new(5);
        let id = identity_of(&("rasmc", 0.001f64));
        assert_ne!(id, identity_of(&("rasmc", 0.002f64)));
        let f = plant.hello(id, 0xABCD_0123);
        let mut raw = f.as_bytes()[..f.as_bytes().len() - 1].to_vec();
        let n = corncobs::decode_in_place(&mut raw).unwrap();
        assert_eq!(n, 24 + 4);
        assert_eq!(&raw[..4], &[3, b'H', 2, 0]);
        assert_eq!(&raw[12..20], &id.to_le_bytes());
        assert_eq!(&raw[20..24], &0xABCD_0123u32.to_le_bytes());
        assert!(f.as_bytes().iter().all(|&b| ctrl.push(b, 0).is_none()));
        assert_eq!(ctrl.stats(), LinkStats::default(), "a hello is neither good nor bad");
        assert_eq!(ctrl.poll(1000), None, "nor does it arm the watchdog");
        assert_eq!(ctrl.take_hello(), Some(SessionStart { identity: id, session: 0xABCD_0123, new: true }));
        assert_eq!(ctrl.take_hello(), None);
        let me = IdentityMsg {
            seq: 0,
            identity: id,
            precision: 32,
            n_diag: 4,
            period: 0.001,
            limit: SAMPLE_LIMIT,
            kind: IdentityMsg::kind_field("rasmc"),
            session: 0,
        };
        let m = ctrl.identity(me);
        let f = m.encode::<2>();
        let mut raw = f.as_bytes()[..f.as_bytes().len() - 1].to_vec();
        let n = corncobs::decode_in_place(&mut raw).unwrap();
        assert_eq!(n, 52 + 4);
        assert_eq!(&raw[..4], &[3, b'I', 2, 4]);
        assert_eq!(&raw[48..52], &0xABCD_0123u32.to_le_bytes(), "the session it answers");
        assert_eq!(raw[20], 32);
        assert_eq!(&raw[24..32], &0.001f64.to_le_bytes());
        assert_eq!(&raw[40..48], b"rasmc\0\0\0");
        assert_eq!(frames(f.as_bytes()), [Some(Ok(Message::Identity(m)))]);
        assert_eq!(m.kind_str(), "rasmc");
        // The next command is numbered after it.
        assert_eq!(ctrl.reply(0, [0.0; 2], &[], 0, 0).seq, m.seq + 1);
    }

    #[test]
    fn a_non_finite_command_is_held() {
        let mut ctrl = ControllerLink::<2>::new(5);
        for (i, u) in [[f64::NAN, 1.0], [0.0, f64::INFINITY], [f64::NEG_INFINITY, 0.0]].into_iter().enumerate() {
            let c = ctrl.reply(7, u, &[1.0, 2.0], 3, 4);
            assert!(c.status.is_safe() && c.status.is_refused());
            assert_eq!((c.k, c.u, c.n_diag, c.held_commands, c.cost_step), (7, [0.0; 2], 0, i as u32 + 1, 4));
        }
        let c = ctrl.reply(8, [f64::MAX, -0.0], &[], 3, 4);
        assert!(!c.status.is_safe(), "a finite u, however large, goes out");
        assert_eq!((c.u[0], c.held_commands), (f64::MAX, 3));
        assert_eq!(ctrl.stats().held_commands, 3);
    }

    #[test]
    fn refused_without_safe_is_not_a_status() {
        let mut c = CommandMsg::<2>::new(1, [0.0; 2]);
        c.status = Status(Status::SAFE | Status::REFUSED);
        let mut raw = c.encode().as_bytes().to_vec();
        raw.pop();
        let n = corncobs::decode_in_place(&mut raw).unwrap();
        let raw = &mut raw[..n];
        assert_eq!(raw[12], 3);
        raw[12] = Status::REFUSED;
        let len = raw.len() - 4;
        let crc = CRC32.checksum(&raw[..len]);
        raw[len..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(Message::<2>::decode(raw), Err(WireError::Reserved));
    }

    #[test]
    fn wrong_joint_count_and_kind_are_rejected() {
        let f = sample().encode();
        let mut r = FrameReader::new();
        let got = f.as_bytes().iter().filter_map(|&b| r.push::<3>(b)).next();
        assert_eq!(got, Some(Err(WireError::Joints(2))));
        // A command where the plant expects one is fine; a sample at the plant end is dropped.
        let mut plant = PlantLink::<2>::new();
        assert!(f.as_bytes().iter().all(|&b| plant.push(b).is_none()));
        assert_eq!(plant.stats().bad, 1);
    }

    #[test]
    fn stale_samples_are_dropped_and_counted() {
        let mut plant = PlantLink::<2>::new();
        let mut ctrl = ControllerLink::<2>::new(100);
        let f0 = plant.sample(sample());
        let f1 = plant.sample(sample());
        let got =
            |ctrl: &mut ControllerLink<2>, f: &Frame| f.as_bytes().iter().filter_map(|&b| ctrl.push(b, 0)).count();
        assert_eq!(got(&mut ctrl, &f0), 1);
        assert_eq!(got(&mut ctrl, &f1), 1);
        assert_eq!(got(&mut ctrl, &f0), 0, "a replayed frame is stale");
        assert_eq!(ctrl.stats(), LinkStats { good: 2, bad: 1, ..LinkStats::default() });
    }

    #[test]
    fn watchdog_trips_once_per_deadline_of_silence() {
        let mut plant = PlantLink::<2>::new();
        let mut ctrl = ControllerLink::<2>::new(5);
        assert_eq!(ctrl.poll(1000), None, "disarmed before the first sample");
        let f = plant.sample(sample());
        let s = f.as_bytes().iter().filter_map(|&b| ctrl.push(b, 10)).next().unwrap();
        assert_eq!(s.k, 42);
        assert_eq!(ctrl.poll(14), None);
        let safe = ctrl.poll(15).expect("trips at one deadline");
        assert!(safe.status.is_safe());
        assert_eq!((safe.u, safe.k, safe.watchdog_trips), ([0.0, 0.0], 42, 1));
        assert_eq!(ctrl.poll(19), None);
        assert_eq!(ctrl.poll(20).map(|c| c.watchdog_trips), Some(2));
        // A good sample re-arms it.
        let f = plant.sample(sample());
        assert!(f.as_bytes().iter().filter_map(|&b| ctrl.push(b, 21)).next().is_some());
        assert_eq!(ctrl.poll(25), None);
        assert!(ctrl.poll(26).is_some());
    }

    #[test]
    fn a_bad_first_frame_arms_the_watchdog() {
        let mut ctrl = ControllerLink::<2>::new(5);
        let mut bytes = sample().encode().as_bytes().to_vec();
        bytes[3] ^= 1;
        assert!(bytes.iter().all(|&b| ctrl.push(b, 100).is_none()));
        assert_eq!(ctrl.stats().bad, 1);
        assert_eq!(ctrl.poll(104), None);
        let safe = ctrl.poll(105).expect("armed by the bad frame");
        assert_eq!((safe.k, safe.u, safe.bad_frames, safe.watchdog_trips), (0, [0.0; 2], 1, 1));
    }

    #[test]
    fn a_bad_frame_does_not_hide_the_next_good_one() {
        let mut bytes = sample().encode().as_bytes().to_vec();
        bytes[10] ^= 0x40;
        bytes.extend_from_slice(sample().encode().as_bytes());
        let mut r = FrameReader::new();
        let got: Vec<_> = bytes.iter().filter_map(|&b| r.push::<2>(b)).collect();
        assert_eq!(got.len(), 2);
        assert!(got[0].is_err());
        assert_eq!(got[1], Ok(Message::Sample(sample())));
    }

    #[test]
    fn overlong_garbage_is_one_error() {
        let mut r = FrameReader::new();
        let mut errs = 0;
        for _ in 0..3 * MAX_FRAME {
            assert!(r.push::<2>(0x55).is_none());
        }
        if let Some(Err(WireError::TooLong)) = r.push::<2>(0) {
            errs += 1;
        }
        assert_eq!(errs, 1);
        let f = sample().encode();
        assert_eq!(f.as_bytes().iter().filter_map(|&b| r.push::<2>(b)).next(), Some(Ok(Message::Sample(sample()))));
    }

    fn feed_bytes(link: &mut ControllerLink<2>, bytes: &[u8], now: u64) -> Option<SampleMsg<2>> {
        let mut got = None;
        for &b in bytes {
            if let Some(s) = link.push(b, now) {
                got = Some(s);
            }
        }
        got
    }

    fn identity_msg(session: u32) -> IdentityMsg {
        IdentityMsg { seq: 0, identity: 9, precision: 64, n_diag: 0, period: 1e-3, limit: 1e6, kind: [0; 8], session }
    }

    /// A new session id resets the board's sequence state and counters; a repeated one does not;
    /// without the new hello the second run's samples are stale.
    #[test]
    fn a_new_session_resets_the_sequence_state() {
        let mut board = ControllerLink::<2>::new(10);
        let mut run1 = PlantLink::<2>::new();
        assert_eq!(feed_bytes(&mut board, run1.hello(9, 1).as_bytes(), 0), None);
        assert_eq!(board.take_hello(), Some(SessionStart { identity: 9, session: 1, new: true }));
        assert_eq!(board.identity(identity_msg(0)).session, 1);
        for _ in 0..5 {
            assert!(feed_bytes(&mut board, run1.sample(sample()).as_bytes(), 1).is_some());
        }
        assert_eq!(feed_bytes(&mut board, &[1, 0], 1), None); // a bad frame, counted
        assert_eq!((board.stats().good, board.stats().bad), (5, 1));
        // Run 2 on a fresh plant end: its `seq` starts again at 0.
        let mut run2 = PlantLink::<2>::new();
        let mut stale = run2.clone();
        let _ = stale.hello(9, 1);
        assert_eq!(
            feed_bytes(&mut board.clone(), stale.sample(sample()).as_bytes(), 2),
            None,
            "without a new session: stale"
        );
        assert_eq!(feed_bytes(&mut board, run2.hello(9, 2).as_bytes(), 2), None);
        // A repeated hello of the new session before it is answered: still a new session.
        assert_eq!(feed_bytes(&mut board, run2.hello(9, 2).as_bytes(), 2), None);
        assert_eq!(board.take_hello(), Some(SessionStart { identity: 9, session: 2, new: true }));
        assert_eq!(board.stats(), LinkStats::default());
        assert_eq!(board.watchdog().elapsed(3), None, "disarmed until the session's first frame");
        assert!(feed_bytes(&mut board, run2.sample(sample()).as_bytes(), 3).is_some());
        // A hello repeating the current session id resets nothing.
        assert_eq!(feed_bytes(&mut board, run2.hello(9, 2).as_bytes(), 4), None);
        assert_eq!(board.take_hello(), Some(SessionStart { identity: 9, session: 2, new: false }));
        assert_eq!(board.stats().good, 1);
        assert!(feed_bytes(&mut board, run2.sample(sample()).as_bytes(), 5).is_some());
        // Session id 0 is not a session.
        assert_eq!(
            frames(HelloMsg { seq: 0, identity: 9, session: 0 }.encode::<2>().as_bytes()),
            [Some(Err(WireError::Reserved))]
        );
    }

    /// The plant end skips identities after the handshake (answers to repeated hellos).
    #[test]
    fn the_plant_skips_late_identities() {
        let mut plant = PlantLink::<2>::new();
        for &b in identity_msg(3).encode::<2>().as_bytes() {
            assert_eq!(plant.push(b), None);
        }
        assert_eq!(plant.stats(), LinkStats::default());
    }
}
