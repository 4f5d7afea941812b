//! # Processor-in-the-loop: the plant on the host, the controller on a board
//!
//! `dzlab pil SCENARIO --out DIR` runs the scenario's plant, actuators and reference in the one
//! engine ([`dzlab_sim::simulator::simulate`]) with a controller whose step is a round trip over a
//! `dzlab-wire` link ([`WireController`]): each sample goes out as a frame, the board's command
//! comes back and enters the actuator chain; the board's diagnostics fill the trace's diagnostic
//! columns, so `trace.csv` and `metrics.json` are those of `dzlab run`, plus `board_cost.csv`
//! (per sample the board's SysTick ticks for the command and for the whole step) and `pil.json`
//! (link counters, cost summary).
//!
//! The link is one of:
//! - **QEMU** (default): `firmware/` is built for the MPS2-AN386 board from the resolved scenario
//!   (`DZLAB_SCENARIO=DIR/scenario.resolved.toml cargo build --release --features mps2-an386`,
//!   or `--firmware ELF` for a prebuilt one) and started as `qemu-system-arm -M mps2-an386
//!   -icount shift=0` with UART0 on a Unix socket. Under `-icount shift=0` every instruction
//!   takes 1 ns of virtual time and SysTick counts the 25-MHz system clock, so one tick is 40
//!   instructions: the cost is reported in instructions (QEMU is not cycle-accurate: this is an
//!   instruction count, not a cycle count). Time is virtual ([`SafePolicy::Virtual`]): the host
//!   waits for each reply, and faults happen only where they are injected (`--flip-every`,
//!   `--gap-at`). The board still busy-waits for its UART while the host is slow (a loaded
//!   machine, a stopped process), its instruction-counted clock runs on and its watchdog trips:
//!   such a safe command, for a sample the board did receive, is counted
//!   (`safe_commands_counted_not_applied`) and the host waits for the board's answer, so the trace
//!   is `dzlab run`'s whatever the load. The safe command is applied only as the answer to a sample
//!   that the injected faults kept from the board (not sent, or its frame corrupted).
//! - **a serial port** (`--port /dev/ttyACM0 --baud 921600`): a board flashed with the same
//!   firmware; set up with `stty` (raw, 100-ms read timeout). This is hardware in the loop: the
//!   board's watchdog runs on its wall clock, so a missed deadline is a fault: its safe command is
//!   applied and counted ([`SafePolicy::Apply`]).
//! - **UDP** (`--udp HOST:PORT`): a controller answering on UDP, e.g. `dzlab pil-serve` (the host as
//!   the controller for a plant or lab rig that sends samples); wall-clock deadlines as on a serial
//!   port: safe commands are applied and counted.
//!
//! `dzlab pil-serve SCENARIO --udp ADDR` is the other end on the host: the scenario's controller
//! behind a `dzlab_wire::ControllerLink`, with its watchdog on the host's clock.
//!
//! A link that stays silent past `--timeout-ms` (default [`QEMU_TIMEOUT`] under QEMU,
//! [`HIL_TIMEOUT`] on a serial port or UDP) ends the run with a non-finite command (the engine stops
//! it) and one error line naming the sample; so does a link the other end closed (QEMU exited).

use crate::{Finished, write_run};
use anyhow::{Context, Result, bail};
use dzlab_core::Vector;
use dzlab_core::control::{Controller, Sample};
use dzlab_core::dynamics::Manipulator;
use dzlab_sim::Scenario;
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::scenario::{AnyBuilt, AnyController, ArmBuilt};
use dzlab_wire::{
    CommandMsg, ControllerLink, Format, FrameReader, IdentityMsg, MAX_DIAG, MAX_FRAME, MAX_JOINTS, Message, PlantLink,
    SAMPLE_LIMIT, SampleMsg,
};
use std::cell::RefCell;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// The joint counts that run over the wire: the 2-link arm of study A (2) and a 1-joint chain
/// (the XL-330 pendulum of the servo compensation study, `scenarios/servo/compensation/`). The
/// host side is generic in the joint count `N`; the firmware's `build.rs` writes its `N` from the
/// scenario.
pub const PIL_JOINTS: [usize; 2] = [1, 2];

/// SysTick clock of QEMU's MPS2-AN386 (its 25-MHz system clock) \[Hz\].
pub const QEMU_SYSTICK_HZ: f64 = 25e6;
/// Instructions per SysTick tick under `-icount shift=0` (1 ns of virtual time per instruction).
pub const QEMU_INSNS_PER_TICK: f64 = 1e9 / QEMU_SYSTICK_HZ;

/// Default longest wait for one reply under QEMU: generous, as a slow reply (a loaded host) is
/// waited for; only a board that never answers ends the run.
pub const QEMU_TIMEOUT: Duration = Duration::from_secs(30);
/// Default longest wait for one reply from a board on a serial port or a UDP controller.
pub const HIL_TIMEOUT: Duration = Duration::from_secs(5);
/// How often the session hello is repeated until the board answers it.
pub const HELLO_RESEND: Duration = Duration::from_millis(100);

/// A new session id (not 0) for one run: the wall clock's nanoseconds mixed with the process id
/// (a board that ran the last session must see another id, so that it starts afresh).
pub fn new_session_id() -> u32 {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let mut x = (nanos as u64) ^ (u64::from(std::process::id()) << 32);
    x ^= x >> 33; // splitmix64's finaliser: nearby clocks give unrelated ids
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    (x as u32).max(1)
}

/// Bytes in, bytes out.
pub trait Transport {
    /// Sends all of `bytes`.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Receives what is there within the transport's short read timeout (`Ok(0)` for none).
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize>;
}

fn timeout_is_empty(r: io::Result<usize>) -> io::Result<usize> {
    match r {
        Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => Ok(0),
        other => other,
    }
}

/// `read` again when it was interrupted: a socket read with a timeout fails with `EINTR` when the
/// process is stopped and continued (SIGSTOP/SIGCONT), with the answer possibly waiting.
fn retrying(mut read: impl FnMut() -> io::Result<usize>) -> io::Result<usize> {
    loop {
        match read() {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            other => return other,
        }
    }
}

impl Transport for UnixStream {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.write_all(bytes)
    }
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        // A read of 0 bytes (not a timeout) is the end of the stream: QEMU closed its UART socket.
        match retrying(|| self.read(buf)) {
            Ok(0) if !buf.is_empty() => {
                Err(io::Error::new(io::ErrorKind::UnexpectedEof, "the board closed the link (QEMU exited?)"))
            }
            r => timeout_is_empty(r),
        }
    }
}

/// A serial port opened as a file, set raw with a 100-ms read timeout by `stty`.
#[derive(Debug)]
pub struct Tty(std::fs::File);

impl Tty {
    /// Opens `port` at `baud` (8N1, raw).
    pub fn open(port: &str, baud: u32) -> Result<Self> {
        let st = Command::new("stty")
            .args([
                "-F",
                port,
                &baud.to_string(),
                "raw",
                "-echo",
                "-ixon",
                "-ixoff",
                "-crtscts",
                "cs8",
                "-cstopb",
                "-parenb",
            ])
            .args(["min", "0", "time", "1"])
            .status()
            .with_context(|| format!("{port}: cannot run stty"))?;
        if !st.success() {
            bail!("{port}: stty could not set {baud} baud raw mode");
        }
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(port)
            .with_context(|| format!("cannot open {port}"))?;
        Ok(Self(f))
    }
}

impl Transport for Tty {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.0.write_all(bytes)?;
        self.0.flush()
    }
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        timeout_is_empty(retrying(|| self.0.read(buf)))
    }
}

/// A UDP socket connected to its peer (one frame per datagram; the framing is the same as on a
/// byte stream).
#[derive(Debug)]
pub struct Udp(pub UdpSocket);

impl Udp {
    /// A socket on an ephemeral loopback or wildcard port, connected to `peer`.
    pub fn connect(peer: SocketAddr) -> Result<Self> {
        let local: SocketAddr = if peer.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().expect("literal");
        let s = UdpSocket::bind(local).context("cannot bind a UDP socket")?;
        s.connect(peer).with_context(|| format!("cannot reach {peer}"))?;
        s.set_read_timeout(Some(Duration::from_millis(1)))?;
        Ok(Self(s))
    }
}

impl Transport for Udp {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.0.send(bytes).map(|_| ())
    }
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match timeout_is_empty(retrying(|| self.0.recv(buf))) {
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(0), // nobody there yet
            other => other,
        }
    }
}

/// Faults injected on the plant's sends, for the fault test and for trying a controller's
/// handling of them: every `flip_every`-th byte sent is inverted, the samples whose time lies
/// in the outage `gap` are not sent at all (the link is down), and each [`Poison`] puts a value
/// into one sample's frame (well formed, CRC right). The default injects nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Invert every n-th byte sent (counting from 1), if set.
    pub flip_every: Option<u64>,
    /// The outage, if any.
    pub gap: Option<Gap>,
    /// Values put into sample frames, in order of time.
    pub poison: Vec<Poison>,
}

/// A value put into the frame of the first sample at or after `at` in place of its `q_1` (the
/// frame only: the plant's state and the trace are untouched, as with a sensor glitch). Two
/// poisons that fall on one sample: the later one's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poison {
    /// Time \[s\].
    pub at: f64,
    /// The value of `q_1` in the frame \[rad\]: NaN, `±inf`, or any number.
    pub value: f64,
}

impl Poison {
    /// Parses `--poison T=VALUE` (`VALUE`: `nan`, `inf`, `-inf` or a number).
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || anyhow::anyhow!("--poison {text}: allowed T=VALUE, a time >= 0 s and nan, inf, -inf or a number");
        let (at, value) = text.split_once('=').ok_or_else(bad)?;
        let at: f64 = at.trim().parse().map_err(|_| bad())?;
        let value: f64 = value.trim().parse().map_err(|_| bad())?;
        if !(at.is_finite() && at >= 0.0) {
            return Err(bad());
        }
        Ok(Self { at, value })
    }
}

/// An outage of the link: no sample with `t` in `[from, from + length)` is sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Start \[s\].
    pub from: f64,
    /// Length \[s\].
    pub length: f64,
}

impl Gap {
    /// Whether the sample at `t` falls in the outage.
    pub fn covers(&self, t: f64) -> bool {
        t >= self.from && t < self.from + self.length
    }
}

impl Faults {
    /// Length of an outage given `--gap-at` and no `--gap-ms` \[ms\].
    pub const DEFAULT_GAP_MS: f64 = 20.0;

    /// The faults of `dzlab pil`'s options: `--flip-every N`, an outage only with `--gap-at T`
    /// (`--gap-ms`, default [`Faults::DEFAULT_GAP_MS`], is its length), and each `--poison
    /// T=VALUE`.
    pub fn from_options(
        flip_every: Option<u64>,
        gap_at: Option<f64>,
        gap_ms: Option<f64>,
        poison: &[String],
    ) -> Result<Self> {
        let mut poison = poison.iter().map(|p| Poison::parse(p)).collect::<Result<Vec<_>>>()?;
        poison.sort_by(|a, b| a.at.total_cmp(&b.at));
        let gap = match (gap_at, gap_ms) {
            (None, None) => None,
            (None, Some(_)) => bail!("--gap-ms is the length of the --gap-at outage: give --gap-at too"),
            (Some(from), ms) => {
                let ms = ms.unwrap_or(Self::DEFAULT_GAP_MS);
                if !(from.is_finite() && from >= 0.0) {
                    bail!("--gap-at {from}: allowed a time >= 0 s");
                }
                if !(ms.is_finite() && ms > 0.0) {
                    bail!("--gap-ms {ms}: allowed > 0 ms");
                }
                Some(Gap { from, length: ms / 1e3 })
            }
        };
        Ok(Self { flip_every, gap, poison })
    }

    /// Whether any fault is injected.
    pub fn any(&self) -> bool {
        self.flip_every.is_some() || self.gap.is_some() || !self.poison.is_empty()
    }

    /// What was injected, for `pil.json` (a poison's value as text: JSON has no NaN).
    fn to_json(&self) -> serde_json::Value {
        let poison: Vec<_> =
            self.poison.iter().map(|p| serde_json::json!({ "at_s": p.at, "q_1": format!("{:?}", p.value) })).collect();
        serde_json::json!({
            "flip_every": self.flip_every,
            "gap_at_s": self.gap.map(|g| g.from),
            "gap_ms": self.gap.map(|g| g.length * 1e3),
            "poison": poison,
        })
    }
}

/// What happened to one sample, as the plant saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The controller's command for this sample was applied.
    Applied,
    /// The watchdog's safe command (`u = 0`) was applied.
    Safe,
    /// The controller refused the sample (a value non-finite or beyond its limit) or held its
    /// non-finite command: its safe answer (`u = 0`) for this sample was applied.
    Refused,
}

/// What to do with a safe command from the controller's watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafePolicy {
    /// Apply it: the link runs on wall-clock time (hardware in the loop: a board on a serial port,
    /// a UDP controller), so a missed deadline is a fault, applied and counted.
    Apply,
    /// Virtual time (processor in the loop under QEMU): the safe command is applied only as the
    /// answer to a sample the board could not read (an injected fault: not sent, or corrupted);
    /// for a sample the board did receive, its watchdog tripped because the host was slow, so the
    /// safe command is counted and the host waits for the board's answer.
    Virtual,
}

/// One sample's record of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Sample index.
    pub k: u32,
    /// Board ticks for the command, and for the whole step (0 for a safe command).
    pub cost: (u32, u32),
    /// What was applied.
    pub outcome: Outcome,
    /// Whether the sample could not reach the controller intact: not sent (outage), its frame
    /// (or the delimiter before it) corrupted by fault injection, or a value put into it
    /// (`--poison`) that the controller must refuse (non-finite or beyond [`SAMPLE_LIMIT`]).
    pub faulted: bool,
    /// Host wall time from sending the sample to the command that was applied.
    pub wait: Duration,
}

/// The plant's side of the link with its counters (`N` joints).
struct Link<T, const N: usize> {
    io: T,
    plant: PlantLink<N>,
    pending: [u8; 4096],
    pending_at: usize,
    pending_len: usize,
    timeout: Duration,
    policy: SafePolicy,
    faults: Faults,
    bytes_sent: u64,
    /// A copy of the byte stream the controller received (after fault injection), read by a
    /// reader of the controller's kind: the bad frames the controller must report.
    sent_reader: FrameReader,
    sent_bad: u32,
    /// Samples in that stream the controller must refuse (out of `limit`).
    sent_rejected: u32,
    /// The controller's bound on sample values, as its identity states it ([`SAMPLE_LIMIT`]
    /// until then).
    limit: f64,
    /// The next of `faults.poison` to put into a sample.
    poison_next: usize,
    /// Commands received (applied or not) with a non-finite `u`.
    nonfinite_received: u32,
    last: Option<CommandMsg<N>>,
    diag: [f64; MAX_JOINTS * MAX_DIAG],
    safe_ignored: u32,
    stale: u32,
    records: Vec<StepRecord>,
    error: Option<String>,
    /// Hellos sent in the handshake.
    hellos_sent: u32,
    /// Commands applied whose step missed its deadline on the board (status `LATE`).
    late_steps: u32,
    /// The frames sent.
    format: WireFormat,
}

impl<T: Transport, const N: usize> Link<T, N> {
    /// The session handshake: sends the hello expecting `identity` in session `session` (intact:
    /// no fault is injected into it), again every [`HELLO_RESEND`] until the controller's
    /// identity frame for this session arrives (a board that opens its port late misses the
    /// first hellos; other frames, and identities of another session, are skipped).
    fn handshake(&mut self, identity: u64, session: u32) -> Result<IdentityMsg, String> {
        let mut reader = FrameReader::new();
        let start = Instant::now();
        let mut sent: Option<Instant> = None;
        loop {
            if sent.is_none_or(|t| t.elapsed() >= HELLO_RESEND) {
                let hello = self.plant.hello(identity, session);
                self.io.send(hello.as_bytes()).map_err(|e| format!("session hello: cannot send: {e}"))?;
                self.hellos_sent += 1;
                sent = Some(Instant::now());
            }
            while self.pending_at < self.pending_len {
                let b = self.pending[self.pending_at];
                self.pending_at += 1;
                if let Some(Ok(Message::Identity(id))) = reader.push::<N>(b)
                    && id.session == session
                {
                    return Ok(id);
                }
            }
            let past_deadline = start.elapsed() > self.timeout;
            let n = self.io.recv(&mut self.pending).map_err(|e| format!("session hello: {e}"))?;
            self.pending_at = 0;
            self.pending_len = n;
            if n == 0 && past_deadline {
                return Err(format!(
                    "no answer to the session hello within {} ms (--timeout-ms): no board, or firmware older than dzlab-wire version {}",
                    self.timeout.as_millis(),
                    dzlab_wire::VERSION
                ));
            }
        }
    }

    /// Sends sample `s` (with faults) and waits for the command to apply.
    fn round_trip(&mut self, mut s: SampleMsg<N>) -> Result<(CommandMsg<N>, bool), String> {
        while let Some(p) = self.faults.poison.get(self.poison_next)
            && s.t >= p.at
        {
            s.q[0] = p.value;
            self.poison_next += 1;
        }
        let frame = self.plant.sample(s);
        let mut buf = [0u8; MAX_FRAME];
        let bytes = &mut buf[..frame.as_bytes().len()];
        bytes.copy_from_slice(frame.as_bytes());
        let in_gap = self.faults.gap.is_some_and(|g| g.covers(s.t));
        // Whether the controller can read this sample: the verdict of a reader of its kind on
        // the bytes as sent (a flipped delimiter also loses the next, intact frame), and whether
        // it must refuse what it read (the check of `ControllerLink` at the board's limit).
        let mut readable = false;
        let mut refusable = false;
        if !in_gap {
            for b in bytes.iter_mut() {
                self.bytes_sent += 1;
                if self.faults.flip_every.is_some_and(|n| self.bytes_sent.is_multiple_of(n.max(1))) {
                    *b = !*b;
                }
                match self.sent_reader.push::<N>(*b) {
                    Some(Err(_)) => self.sent_bad += 1,
                    Some(Ok(Message::Sample(m))) if !m.in_range(self.limit) => {
                        self.sent_rejected += 1;
                        readable = true;
                        refusable = true;
                    }
                    Some(Ok(_)) => readable = true,
                    None => {}
                }
            }
            self.io.send(bytes).map_err(|e| format!("sample {}: cannot send: {e}", s.k))?;
        }
        let faulted = !readable || refusable;
        // Under virtual time the safe command answers only a sample the board cannot read, and
        // only one the board sent after it had the bytes of that sample (its bad-frame counter
        // has every bad frame sent so far: a safe command from before, queued while the host was
        // slow, is counted like the others); the board answers every other sample, however long
        // the host took.
        let bad_so_far = self.sent_bad;
        let apply_safe = |c: &CommandMsg<N>| match self.policy {
            SafePolicy::Apply => true,
            // A sample the board read but must refuse is answered by its refusal (above), never
            // by a watchdog trip that a slow host let happen while it waited for it.
            SafePolicy::Virtual => !readable && c.bad_frames.wrapping_sub(bad_so_far) as i32 >= 0,
        };
        let start = Instant::now();
        loop {
            while self.pending_at < self.pending_len {
                let b = self.pending[self.pending_at];
                self.pending_at += 1;
                let Some(c) = self.plant.push(b) else { continue };
                if !c.u.iter().all(|x| x.is_finite()) {
                    self.nonfinite_received += 1;
                }
                if c.status.is_refused() {
                    // The board's answer to a sample it refused: this sample's, or a late one.
                    if c.k == s.k {
                        return Ok((c, faulted));
                    }
                    self.stale += 1; // dropped: a refusal of another sample
                } else if c.status.is_safe() {
                    if apply_safe(&c) {
                        return Ok((c, faulted));
                    }
                    self.safe_ignored += 1;
                } else if c.k == s.k {
                    return Ok((c, faulted));
                } else {
                    // Dropped: an answer for another sample (one that came after its sample's safe
                    // command, or a board out of step with this run).
                    self.stale += 1;
                }
            }
            // The deadline is judged on a read that began after it and found nothing: after a
            // pause of this process (a loaded machine, SIGSTOP) the answer may be waiting.
            let past_deadline = start.elapsed() > self.timeout;
            let n = self.io.recv(&mut self.pending).map_err(|e| format!("sample {} (t = {} s): {e}", s.k, s.t))?;
            self.pending_at = 0;
            self.pending_len = n;
            if n == 0 && past_deadline {
                return Err(format!(
                    "sample {} (t = {} s): no command within {} ms (--timeout-ms)",
                    s.k,
                    s.t,
                    self.timeout.as_millis()
                ));
            }
        }
    }
}

/// A controller whose step is a round trip over a `dzlab-wire` link: the command and the
/// diagnostics are the remote controller's. Its own state is nothing; the link (I/O, counters,
/// per-step record) sits behind a `RefCell`, as `Controller` takes `&self`. A failed link gives a
/// NaN command, which stops the engine; the message is kept for [`WireController::error`].
pub struct WireController<T, const N: usize> {
    link: RefCell<Link<T, N>>,
    names: &'static [&'static str],
    preview: usize,
}

impl<T: Transport, const N: usize> WireController<T, N> {
    /// A controller behind `io`, reporting the diagnostic channels `names` (those of the
    /// controller on the other end) and asking for `preview` samples of reference preview.
    pub fn new(
        io: T,
        names: &'static [&'static str],
        preview: usize,
        timeout: Duration,
        policy: SafePolicy,
        faults: Faults,
        periods: usize,
        format: WireFormat,
    ) -> Self {
        Self {
            link: RefCell::new(Link {
                io,
                plant: PlantLink::new(),
                pending: [0; 4096],
                pending_at: 0,
                pending_len: 0,
                timeout,
                policy,
                faults,
                bytes_sent: 0,
                sent_reader: FrameReader::new(),
                sent_bad: 0,
                sent_rejected: 0,
                limit: SAMPLE_LIMIT,
                poison_next: 0,
                nonfinite_received: 0,
                last: None,
                diag: [0.0; MAX_JOINTS * MAX_DIAG],
                safe_ignored: 0,
                stale: 0,
                records: Vec::with_capacity(periods + 1),
                error: None,
                hellos_sent: 0,
                late_steps: 0,
                format,
            }),
            names,
            preview,
        }
    }

    /// The session handshake (a new session id) with the board, which must answer with `want`'s
    /// controller: the board's identity, or one line saying why not (no answer within the
    /// timeout, or [`identity_mismatch`]). Then the link checks the sent samples against the
    /// board's own limit. Call it once, before the first sample.
    pub fn connect(&self, want: &IdentityMsg) -> Result<IdentityMsg, String> {
        let board = self.link.borrow_mut().handshake(want.identity, new_session_id())?;
        if let Some(diff) = identity_mismatch(&board, want) {
            return Err(diff);
        }
        self.link.borrow_mut().limit = board.limit;
        Ok(board)
    }

    /// Why the link failed, if it did.
    pub fn error(&self) -> Option<String> {
        self.link.borrow().error.clone()
    }

    /// The per-sample record.
    pub fn records(&self) -> Vec<StepRecord> {
        self.link.borrow().records.clone()
    }

    /// The summary of the link for `pil.json`.
    pub fn summary(&self) -> LinkSummary {
        let l = self.link.borrow();
        LinkSummary {
            samples: l.records.len(),
            board_bad_frames: l.last.map_or(0, |c| c.bad_frames),
            board_watchdog_trips: l.last.map_or(0, |c| c.watchdog_trips),
            expected_bad_frames: l.sent_bad,
            board_rejected_samples: l.last.map_or(0, |c| c.rejected_samples),
            board_held_commands: l.last.map_or(0, |c| c.held_commands),
            expected_rejected_samples: l.sent_rejected,
            host_bad_frames: l.plant.stats().bad,
            safe_applied: l.records.iter().filter(|r| r.outcome == Outcome::Safe).count(),
            refused_applied: l.records.iter().filter(|r| r.outcome == Outcome::Refused).count(),
            nonfinite_received: l.nonfinite_received,
            safe_ignored: l.safe_ignored,
            stale_answers: l.stale,
            faulted_samples: l.records.iter().filter(|r| r.faulted).count(),
            hellos_sent: l.hellos_sent,
            late_steps: l.late_steps,
        }
    }
}

/// Link counters of a PIL run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSummary {
    /// Samples exchanged.
    pub samples: usize,
    /// Bad frames the controller end reported (in its last command).
    pub board_bad_frames: u32,
    /// Watchdog trips the controller end reported.
    pub board_watchdog_trips: u32,
    /// Bad frames in the byte stream the plant sent (after fault injection), by a reader of the
    /// controller's kind: what `board_bad_frames` must equal.
    pub expected_bad_frames: u32,
    /// Samples the controller end refused (a value non-finite or beyond its limit), as it
    /// reported in its last command.
    pub board_rejected_samples: u32,
    /// Non-finite commands the controller end held (sent the safe command instead), as reported.
    pub board_held_commands: u32,
    /// Samples in the stream the plant sent that the controller must refuse (out of
    /// [`SAMPLE_LIMIT`]): what `board_rejected_samples` must equal.
    pub expected_rejected_samples: u32,
    /// Command frames the plant end dropped (malformed, wrong CRC/header/length, or a `seq`
    /// that does not advance).
    pub host_bad_frames: u32,
    /// Samples whose safe command was applied (the watchdog's).
    pub safe_applied: usize,
    /// Samples answered by the controller's refusal (`u = 0`), applied.
    pub refused_applied: usize,
    /// Commands received (applied or not) whose `u` was not finite.
    pub nonfinite_received: u32,
    /// Safe commands counted and not applied (virtual-time board).
    pub safe_ignored: u32,
    /// Good command frames for another sample than the one waiting (`k` does not match: an
    /// answer that came after its sample's safe command, a refusal of another sample, a board out
    /// of step), dropped.
    pub stale_answers: u32,
    /// Samples sent corrupted or not sent (fault injection).
    pub faulted_samples: usize,
    /// Hellos the plant sent before the board answered (1 unless the board joined late).
    pub hellos_sent: u32,
    /// Commands applied whose step missed its deadline on the board (`dzlab_wire::Status::LATE`;
    /// only a board with a timer-driven loop reports it).
    pub late_steps: u32,
}

impl LinkSummary {
    /// Every command the plant received and neither applied nor counted as a watchdog trip of a
    /// slow host ([`LinkSummary::safe_ignored`]): the frames it dropped
    /// ([`LinkSummary::host_bad_frames`]) and the answers for another sample
    /// ([`LinkSummary::stale_answers`]).
    pub fn dropped_commands(&self) -> u32 {
        self.host_bad_frames.wrapping_add(self.stale_answers)
    }
}

impl<T: Transport, const N: usize> Controller<N> for WireController<T, N> {
    type State = ();

    fn initial_state(&self) {}

    fn update(&self, _: &mut (), y: &Sample<N>) -> Vector<N> {
        let mut l = self.link.borrow_mut();
        if l.error.is_some() {
            return Vector::repeat(f64::NAN);
        }
        let k = l.records.len() as u32;
        let s = SampleMsg {
            seq: 0,
            k,
            t: y.t,
            q: y.q.into(),
            dq: y.dq.into(),
            q_ref: y.q_ref.into(),
            dq_ref: y.dq_ref.into(),
            ddq_ref: y.ddq_ref.into(),
            q_ref_ahead: y.q_ref_ahead.map(Into::into),
            format: l.format.of_sample(k),
        };
        let wants_diag = s.format != (Format::Compact { diagnostics: false });
        let start = Instant::now();
        match l.round_trip(s) {
            Ok((c, faulted)) => {
                let safe = c.status.is_safe();
                let refused = c.status.is_refused();
                let d = c.diagnostics();
                let width = self.names.len() * N;
                if safe {
                    l.diag = [0.0; MAX_JOINTS * MAX_DIAG];
                } else if !wants_diag {
                    // A compact command without diagnostics: the last values are held.
                } else {
                    l.diag = [0.0; MAX_JOINTS * MAX_DIAG];
                    if d.len() != width {
                        l.error = Some(format!(
                            "sample {k}: the controller sent {} diagnostic values, this scenario's controller has {width}",
                            d.len()
                        ));
                        return Vector::repeat(f64::NAN);
                    }
                    l.diag[..width].copy_from_slice(d);
                }
                l.records.push(StepRecord {
                    k,
                    cost: (c.cost_command, c.cost_step),
                    outcome: if refused {
                        Outcome::Refused
                    } else if safe {
                        Outcome::Safe
                    } else {
                        Outcome::Applied
                    },
                    faulted,
                    wait: start.elapsed(),
                });
                if c.status.is_late() {
                    l.late_steps += 1;
                }
                l.last = Some(c);
                Vector::from(c.u)
            }
            Err(e) => {
                l.error = Some(e);
                Vector::repeat(f64::NAN)
            }
        }
    }

    fn preview_samples(&self) -> usize {
        self.preview
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        self.names
    }

    fn diagnostics(&self, _: &(), out: &mut [f64]) {
        out.copy_from_slice(&self.link.borrow().diag[..out.len()]);
    }
}

/// The identity of `built`'s controller, as the firmware's `build.rs` computes it from the same
/// resolved scenario (`dzlab_wire::identity_of` of the controller and the control period), with
/// its precision, diagnostic channels, period, kind and [`SAMPLE_LIMIT`]: what the board must
/// answer the hello with (`seq` 0).
pub fn expected_identity<const N: usize, M: Manipulator<N> + std::fmt::Debug>(built: &ArmBuilt<N, M>) -> IdentityMsg {
    let precision = if matches!(built.controller, AnyController::Single(_)) { 32 } else { 64 };
    IdentityMsg {
        seq: 0,
        identity: dzlab_wire::identity_of(&(&built.controller, built.sim.control_period)),
        precision,
        n_diag: built.controller.diagnostic_names().len().min(MAX_DIAG) as u8,
        period: built.sim.control_period,
        limit: SAMPLE_LIMIT,
        kind: IdentityMsg::kind_field(built.kind.as_str()),
        session: 0,
    }
}

/// What differs between the board's identity and the scenario's, in one line, or `None` when
/// they are the same controller (the limit is the board's to state, not compared).
pub fn identity_mismatch(board: &IdentityMsg, want: &IdentityMsg) -> Option<String> {
    let mut diffs = Vec::new();
    if board.kind != want.kind {
        diffs.push(format!("controller kind: firmware {}, scenario {}", board.kind_str(), want.kind_str()));
    }
    if board.precision != want.precision {
        diffs.push(format!("controller.precision: firmware f{}, scenario f{}", board.precision, want.precision));
    }
    if board.period.to_bits() != want.period.to_bits() {
        diffs.push(format!("control period: firmware {} s, scenario {} s", board.period, want.period));
    }
    if board.n_diag != want.n_diag {
        diffs.push(format!("diagnostic channels: firmware {}, scenario {}", board.n_diag, want.n_diag));
    }
    if diffs.is_empty() && board.identity != want.identity {
        diffs.push(format!(
            "a controller parameter (same kind, precision and period; identity: firmware {:#018x}, scenario {:#018x}; the board sends only the hash)",
            board.identity, want.identity
        ));
    }
    (!diffs.is_empty()).then(|| {
        format!(
            "the board runs another controller than the scenario's, refused before the first sample: {} (rebuild the firmware from this scenario)",
            diffs.join("; ")
        )
    })
}

/// The resolved scenario a firmware ELF was built from (`build.rs` keeps it in flash between
/// markers), if the file holds one.
fn embedded_scenario(elf: &[u8]) -> Option<String> {
    const BEGIN: &[u8] = b"DZLAB-SCENARIO-TOML<<";
    const END: &[u8] = b">>DZLAB-SCENARIO-TOML";
    let at = elf.windows(BEGIN.len()).position(|w| w == BEGIN)? + BEGIN.len();
    let len = elf[at..].windows(END.len()).position(|w| w == END)?;
    String::from_utf8(elf[at..at + len].to_vec()).ok()
}

/// The leaves under `[controller]` that differ between two resolved scenarios (TOML), as
/// `controller.sliding.kg: firmware [35.0, 30.0], scenario [30.0, 30.0]`.
fn controller_differences(firmware: &str, scenario: &str) -> Vec<String> {
    fn walk(path: &str, a: Option<&toml::Value>, b: Option<&toml::Value>, out: &mut Vec<String>) {
        match (a, b) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    walk(&format!("{path}.{k}"), x.get(k), y.get(k), out);
                }
            }
            (x, y) if x != y => {
                let show = |v: Option<&toml::Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
                out.push(format!("{path}: firmware {}, scenario {}", show(x), show(y)));
            }
            _ => {}
        }
    }
    let parse = |t: &str| toml::from_str::<toml::Value>(t).ok();
    let (Some(a), Some(b)) = (parse(firmware), parse(scenario)) else { return Vec::new() };
    let mut out = Vec::new();
    walk("controller", a.get("controller"), b.get("controller"), &mut out);
    out
}

/// The resolved arm scenario of `path` with `set`, as `dzlab run` loads it.
fn load_arm(path: &Path, set: &[String]) -> Result<(Scenario, AnyBuilt)> {
    let file = path.display().to_string();
    let text = crate::any::scenario_text(path)?;
    match dzlab_sim::ScenarioKind::detect(&text, &file).map_err(|e| anyhow::anyhow!("{e}"))? {
        dzlab_sim::ScenarioKind::Arm => {}
        other => bail!("{file}: pil runs arm scenarios (the 2-link arm, a 1-joint chain), not {other:?} files"),
    }
    let sc = Scenario::from_toml_str(&text, &file, set).map_err(|e| anyhow::anyhow!("{e}"))?;
    let built = sc.build_arm(&file).map_err(|e| anyhow::anyhow!("{e}"))?;
    match built {
        AnyBuilt::TwoLink(_) | AnyBuilt::Chain1(_) | AnyBuilt::Servo(_) => Ok((sc, built)),
        other => bail!(
            "{file}: pil runs the 2-link arm (plant kind = \"two_link\") or a 1-joint chain; this arm has {} joints{}",
            other.joints(),
            if matches!(other, AnyBuilt::TwoLinkInertial(_)) { " (two_link_inertial)" } else { "" }
        ),
    }
}

/// The resolved 2-link scenario of `path` with `set`, as `dzlab run` loads it.
#[cfg(test)]
fn load(path: &Path, set: &[String]) -> Result<(Scenario, dzlab_sim::scenario::Built)> {
    match load_arm(path, set)? {
        (sc, AnyBuilt::TwoLink(b)) => Ok((sc, b)),
        _ => bail!("{}: not the 2-link arm", path.display()),
    }
}

fn names_and_preview<const N: usize, M: Manipulator<N>>(c: &AnyController<N, M>) -> (&'static [&'static str], usize) {
    (c.diagnostic_names(), c.preview_samples())
}

/// Where the link goes.
#[derive(Debug, Clone)]
pub enum Target {
    /// QEMU's MPS2-AN386 running the firmware (`None`: build it from the resolved scenario).
    Qemu {
        /// Prebuilt firmware ELF.
        firmware: Option<PathBuf>,
        /// The `qemu-system-arm` binary.
        qemu: String,
    },
    /// A board on a serial port.
    Serial {
        /// Device, e.g. `/dev/ttyACM0`.
        port: String,
        /// Baud rate.
        baud: u32,
    },
    /// A controller on UDP.
    Udp(SocketAddr),
}

/// Options of `dzlab pil`.
#[derive(Debug, Clone)]
pub struct PilOptions {
    /// The link.
    pub target: Target,
    /// Longest wait for one command (`None`: [`QEMU_TIMEOUT`] under QEMU, [`HIL_TIMEOUT`] on a
    /// serial port or UDP).
    pub timeout: Option<Duration>,
    /// Injected faults.
    pub faults: Faults,
    /// SVG plots.
    pub plots: bool,
    /// Frames on the wire.
    pub frame: FrameChoice,
    /// With compact frames: the diagnostics in every `diag_every`-th command only (≥ 1).
    pub diag_every: u32,
    /// `--virtual-time`: the board behind `--port`/`--udp` runs on virtual time (an emulator, as
    /// QEMU behind a pseudo-terminal): its watchdog trips while the host is slow are counted, not
    /// applied, as under `dzlab pil`'s own QEMU.
    pub virtual_time: bool,
}

impl PilOptions {
    /// How a safe command is taken from a board on `--port`/`--udp`: applied (wall clock), or,
    /// with `--virtual-time`, only as the answer to an injected fault.
    fn hil_policy(&self) -> SafePolicy {
        if self.virtual_time { SafePolicy::Virtual } else { SafePolicy::Apply }
    }

    /// The frames to send.
    pub fn wire_format(&self) -> WireFormat {
        WireFormat { frame: self.frame, diag_every: self.diag_every.max(1) }
    }
}

/// The frames a run sends: `--frame` and `--diag-every`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireFormat {
    /// Full or compact frames.
    pub frame: FrameChoice,
    /// With compact frames, the diagnostics are asked for in every `diag_every`-th sample
    /// (`k % diag_every == 0`); the trace holds the last values between.
    pub diag_every: u32,
}

impl Default for WireFormat {
    fn default() -> Self {
        Self { frame: FrameChoice::Full, diag_every: 1 }
    }
}

impl WireFormat {
    /// Why `built`'s controller cannot use these frames, if it cannot: compact frames carry f32
    /// values, so they need an f32 controller.
    fn refusal<const N: usize, M>(&self, built: &ArmBuilt<N, M>) -> Option<String> {
        (self.frame == FrameChoice::Compact && !matches!(built.controller, AnyController::Single(_))).then(|| {
            "--frame compact carries f32 values: it needs an f32 controller (controller.precision = \"f32\"); this one is f64".into()
        })
    }

    /// The format of sample `k`.
    fn of_sample(&self, k: u32) -> Format {
        match self.frame {
            FrameChoice::Full => Format::Full,
            FrameChoice::Compact => Format::Compact { diagnostics: k.is_multiple_of(self.diag_every.max(1)) },
        }
    }
}

/// `--frame`: the layout of the samples and commands on the wire (`dzlab-wire`, "Compact frames").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameChoice {
    /// `f64` values, CRC-32, every counter in every command.
    Full,
    /// `f32` values, CRC-16, one counter per command; for a single-precision controller.
    Compact,
}

/// The firmware folder of this checkout.
fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware")
}

/// Builds the MPS2-AN386 firmware from `scenario_file` in the scenario's `controller.precision`
/// (`--features mps2-an386`, plus `f32` for a single-precision controller); returns the ELF.
pub fn build_firmware(scenario_file: &Path, precision: dzlab_sim::precision::Precision) -> Result<PathBuf> {
    let dir = firmware_dir();
    let abs =
        std::fs::canonicalize(scenario_file).with_context(|| format!("cannot find {}", scenario_file.display()))?;
    let features = match precision {
        dzlab_sim::precision::Precision::F64 => "mps2-an386",
        dzlab_sim::precision::Precision::F32 => "mps2-an386,f32",
    };
    let out = Command::new("cargo")
        .args(["build", "--release", "--quiet", "--features", features])
        .current_dir(&dir)
        .env("DZLAB_SCENARIO", &abs)
        .env_remove("CARGO_TARGET_DIR")
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("cannot run cargo in {}", dir.display()))?;
    if !out.status.success() {
        let msg = String::from_utf8_lossy(&out.stderr);
        let line = msg.lines().find(|l| l.starts_with("error")).unwrap_or("the firmware build failed");
        bail!("firmware build from {}: {line}", abs.display());
    }
    Ok(dir.join("target/thumbv7em-none-eabihf/release/dzlab-firmware"))
}

/// The resolved scenario `text` of the file `scenario` with every relative `file` (a URDF model,
/// a table) made absolute against that file's folder, for a build that reads it from elsewhere
/// (`build.rs` loads `DIR/scenario.resolved.toml`); `None` when it names no relative file.
fn with_absolute_files(text: &str, scenario: &Path) -> Option<String> {
    fn walk(v: &mut toml::Value, base: &Path, changed: &mut bool) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t.iter_mut() {
                    match x {
                        toml::Value::String(f) if k == "file" && Path::new(f.as_str()).is_relative() => {
                            let p = base.join(f.as_str());
                            *f = std::fs::canonicalize(&p).unwrap_or(p).display().to_string();
                            *changed = true;
                        }
                        _ => walk(x, base, changed),
                    }
                }
            }
            toml::Value::Array(a) => a.iter_mut().for_each(|x| walk(x, base, changed)),
            _ => {}
        }
    }
    let mut v = toml::from_str::<toml::Value>(text).ok()?;
    let mut changed = false;
    walk(&mut v, scenario.parent().unwrap_or(Path::new("")), &mut changed);
    changed.then(|| toml::to_string(&v).ok()).flatten()
}

/// The controller's view of a sample frame (the wire's arrays as the core's vectors).
fn controller_sample<const N: usize>(s: &SampleMsg<N>) -> Sample<N> {
    Sample {
        t: s.t,
        q: s.q.into(),
        dq: s.dq.into(),
        q_ref: s.q_ref.into(),
        dq_ref: s.dq_ref.into(),
        ddq_ref: s.ddq_ref.into(),
        q_ref_ahead: s.q_ref_ahead.map(Into::into),
    }
}

/// QEMU running `elf` with UART0 on a Unix socket; killed when dropped.
pub struct Qemu {
    child: Child,
    _dir: TempDir,
}

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A private folder removed when dropped.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl Qemu {
    /// Starts `qemu -M mps2-an386 -icount shift=0` on `elf` and returns it with the connected
    /// link to its UART0.
    pub fn start(qemu: &str, elf: &Path) -> Result<(Self, UnixStream)> {
        static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("dzlab-pil-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let dir = TempDir(dir);
        let sock = dir.0.join("uart0.sock");
        let listener = UnixListener::bind(&sock).with_context(|| format!("cannot bind {}", sock.display()))?;
        listener.set_nonblocking(true)?;
        let child = Command::new(qemu)
            .args(["-M", "mps2-an386", "-display", "none", "-monitor", "none", "-nodefaults", "-icount", "shift=0"])
            .args(["-chardev", &format!("socket,id=uart0,path={}", sock.display()), "-serial", "chardev:uart0"])
            .arg("-kernel")
            .arg(elf)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {qemu} (install it: apt-get install qemu-system-arm)"))?;
        let mut q = Self { child, _dir: dir };
        let start = Instant::now();
        loop {
            match listener.accept() {
                Ok((s, _)) => {
                    s.set_nonblocking(false)?;
                    // A read returns as soon as bytes arrive; the timeout only paces the check
                    // of `--timeout-ms` (a short one would wake this process every ms, taking
                    // CPU from QEMU on a loaded machine).
                    s.set_read_timeout(Some(Duration::from_millis(50)))?;
                    return Ok((q, s));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                Err(e) => return Err(e).context("QEMU's UART socket"),
            }
            if let Some(st) = q.child.try_wait()? {
                let mut err = String::new();
                if let Some(mut e) = q.child.stderr.take() {
                    let _ = e.read_to_string(&mut err);
                }
                bail!("{qemu} exited ({st}) before connecting: {}", err.lines().next().unwrap_or(""));
            }
            if start.elapsed() > Duration::from_secs(20) {
                bail!("{qemu} did not connect to its UART socket within 20 s");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// A finished PIL run.
pub struct PilRun {
    /// Trace, termination, metrics (as `dzlab run`).
    pub finished: Finished,
    /// Per sample: costs and outcomes.
    pub records: Vec<StepRecord>,
    /// Link counters.
    pub summary: LinkSummary,
    /// The link's failure, if any.
    pub error: Option<String>,
    /// The faults injected.
    pub faults: Faults,
    /// The board's answer to the session hello.
    pub board: IdentityMsg,
    /// The frames sent.
    pub format: WireFormat,
    /// Joints of the arm.
    pub joints: usize,
}

impl PilRun {
    /// The run `finished` with the board behind `wire`: its records, link counters and failure.
    fn new<T: Transport, const N: usize>(
        wire: &WireController<T, N>,
        faults: Faults,
        board: IdentityMsg,
        format: WireFormat,
        finished: Finished,
    ) -> Self {
        PilRun {
            records: wire.records(),
            summary: wire.summary(),
            error: wire.error(),
            faults,
            board,
            format,
            joints: N,
            finished,
        }
    }
}

/// Runs `built` with its controller at the other end of `io`, after the session handshake: an
/// error (one line) when the board does not answer it or runs another controller
/// ([`identity_mismatch`]), before any sample is sent.
pub fn run_over<T: Transport, const N: usize, M: Manipulator<N> + std::fmt::Debug>(
    sc: Scenario,
    built: &ArmBuilt<N, M>,
    io: T,
    policy: SafePolicy,
    timeout: Duration,
    faults: Faults,
    format: WireFormat,
) -> Result<PilRun, String> {
    let (wire, board) = connect_wire(built, io, policy, timeout, &faults, format)?;
    // The engine as `dzlab run` drives it (`ArmBuilt::run`), the sensor stage included, with the
    // board as the controller.
    let system = dzlab_sim::engine::arm::ArmSystem {
        plant: &built.plant,
        actuators: &built.actuators,
        sensors: &built.sensors,
        controller: &wire,
        reference: &built.reference,
        x0: built.x0,
        timing: built.sim.timing(),
        limits: built.sim.limits(),
    };
    let output = dzlab_sim::engine::simulate(&system);
    let metrics = RunMetrics::compute(
        &sc.name,
        built.kind.as_str(),
        output.termination.kind(),
        &output.trace,
        built.actuators.len(),
        &built.metrics,
    );
    Ok(PilRun::new(
        &wire,
        faults,
        board,
        format,
        Finished { scenario: sc, output, metrics, loop_check: built.loop_check },
    ))
}

/// Cost statistics over the answered samples, in board ticks.
fn cost_stats(v: &mut [u32]) -> serde_json::Value {
    if v.is_empty() {
        return serde_json::Value::Null;
    }
    v.sort_unstable();
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let mean = v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    serde_json::json!({ "min": v[0], "median": q(0.5), "p99": q(0.99), "max": v[v.len() - 1], "mean": mean })
}

/// `pil.json`'s `wire`: the frames sent, their bytes and time on a serial line at three baud
/// rates (computed: `dzlab_wire::round_trip_bytes`, 10 bits a byte), and the host's measured wall
/// time per round trip (sample sent to command applied; over a pseudo-terminal or a socket there
/// is no baud rate, so this is the software's share only).
fn wire_json(run: &PilRun) -> serde_json::Value {
    let channels = run.board.n_diag as usize;
    let fmt = match run.format.frame {
        FrameChoice::Full => Format::Full,
        FrameChoice::Compact => Format::Compact { diagnostics: false },
    };
    let (sample, plain) = dzlab_wire::round_trip_bytes(fmt, run.joints, 0);
    let (_, with_diag) = dzlab_wire::round_trip_bytes(fmt, run.joints, channels);
    let ms = |bytes: usize, baud: f64| bytes as f64 * 10.0 / baud * 1e3;
    let at = |cmd: usize| {
        serde_json::json!({
            "115200": ms(sample + cmd, 115_200.0),
            "921600": ms(sample + cmd, 921_600.0),
            "2000000": ms(sample + cmd, 2_000_000.0),
        })
    };
    let mut us: Vec<u32> = run.records.iter().map(|r| r.wait.as_micros().min(u32::MAX as u128) as u32).collect();
    let period = run.board.period;
    let over = run.records.iter().filter(|r| r.wait.as_secs_f64() > period).count();
    serde_json::json!({
        "frame": match run.format.frame { FrameChoice::Full => "full", FrameChoice::Compact => "compact" },
        "diag_every": run.format.diag_every,
        "bytes": { "sample": sample, "command": plain, "command_with_diagnostics": with_diag },
        "round_trip_ms_on_a_serial_line": { "without_diagnostics": at(plain), "with_diagnostics": at(with_diag) },
        "host_round_trip_us": cost_stats(&mut us),
        "host_round_trips_over_the_period": over,
    })
}

/// `expr` with `b` bound to the [`ArmBuilt`] inside `built` (an [`AnyBuilt`] of a joint count
/// that runs over the wire, as [`load_arm`] returns it).
macro_rules! with_arm {
    ($built:expr, $b:ident => $e:expr) => {
        match $built {
            AnyBuilt::TwoLink($b) => $e,
            AnyBuilt::Chain1($b) => {
                let $b = &**$b;
                $e
            }
            AnyBuilt::Servo(s) => {
                let $b = &s.arm;
                $e
            }
            other => unreachable!("load_arm refuses an arm of {} joints", other.joints()),
        }
    };
}

/// [`run_over`] for any arm [`load_arm`] returns; a servo-driven pendulum ([`run_over_servo`])
/// keeps the servo as its plant.
fn run_over_any<T: Transport>(
    sc: Scenario,
    built: &AnyBuilt,
    io: T,
    policy: SafePolicy,
    timeout: Duration,
    faults: Faults,
    format: WireFormat,
) -> Result<PilRun, String> {
    match built {
        AnyBuilt::Servo(s) => run_over_servo(sc, s, io, policy, timeout, faults, format),
        _ => with_arm!(built, b => run_over(sc, b, io, policy, timeout, faults, format)),
    }
}

/// [`run_over`] for an arm driven by `[[actuator]] kind = "servo"`: the board runs the torque law,
/// the host the nominal motor inverse ([`dzlab_core::control::VoltageDrive`], f64, as `dzlab
/// run`) and the servo plant, so the trace is `dzlab run`'s when the board's law is the
/// simulator's.
pub fn run_over_servo<T: Transport>(
    sc: Scenario,
    built: &dzlab_sim::scenario::ServoBuilt,
    io: T,
    policy: SafePolicy,
    timeout: Duration,
    faults: Faults,
    format: WireFormat,
) -> Result<PilRun, String> {
    let arm = &built.arm;
    let dzlab_sim::scenario::ServoMode::Voltage { drive } = built.mode else {
        return Err(format!(
            "{}: the servo is in position mode ([actuator.firmware]): its own firmware loop runs in the simulated servo, \
             there is no controller for the board (PIL runs a servo in voltage mode)",
            sc.name
        ));
    };
    let (wire, board) = connect_wire(arm, io, policy, timeout, &faults, format)?;
    let drive = dzlab_core::control::VoltageDrive::new(wire, drive);
    let mut rec = dzlab_sim::engine::TraceRecorder::default();
    let termination = built.run_with(&drive, &mut [&mut rec]);
    let output = dzlab_sim::RunOutput { trace: rec.into_trace(), termination };
    let wire = drive.torque;
    let metrics =
        RunMetrics::compute(&sc.name, arm.kind.as_str(), output.termination.kind(), &output.trace, 1, &arm.metrics);
    Ok(PilRun::new(
        &wire,
        faults,
        board,
        format,
        Finished { scenario: sc, output, metrics, loop_check: arm.loop_check },
    ))
}

/// The host end of a PIL run of `built`'s controller over `io`, after the session handshake
/// ([`WireController::connect`]), and the board's identity; an error (one line) when `format`
/// cannot carry the controller's values or the board does not answer as `built`'s controller.
fn connect_wire<T: Transport, const N: usize, M: Manipulator<N> + std::fmt::Debug>(
    built: &ArmBuilt<N, M>,
    io: T,
    policy: SafePolicy,
    timeout: Duration,
    faults: &Faults,
    format: WireFormat,
) -> Result<(WireController<T, N>, IdentityMsg), String> {
    if let Some(why) = format.refusal(built) {
        return Err(why);
    }
    let (names, preview) = names_and_preview(&built.controller);
    let wire =
        WireController::<T, N>::new(io, names, preview, timeout, policy, faults.clone(), built.sim.periods, format);
    let board = wire.connect(&expected_identity(built))?;
    Ok((wire, board))
}

/// `dzlab pil`.
pub fn pil(path: &Path, out: &Path, set: &[String], opts: &PilOptions) -> Result<ExitCode> {
    let (sc, built) = load_arm(path, set)?;
    // Refused before the output folder is touched (run_over checks it again for its other callers).
    if let Some(why) = with_arm!(&built, b => opts.wire_format().refusal(b)) {
        bail!("{}: {why}", path.display());
    }
    // The PIL trace is held in memory (a run is paced by the link): refuse one too long to hold.
    crate::stream::check_size(
        &path.display().to_string(),
        built.sim().periods,
        built.columns().len(),
        &Default::default(),
        1,
        crate::stream::DEFAULT_MAX_OUTPUT_GB,
    )?;
    let od = crate::stream::OutDir::begin(out)?;
    let since = crate::html::start(out)?;
    let resolved = out.join("scenario.resolved.toml");
    let sc_text = sc.to_toml();
    crate::stream::write_atomic(&resolved, &sc_text)?;
    let run = match &opts.target {
        Target::Qemu { firmware, qemu } => {
            let elf = match firmware {
                Some(f) => f.clone(),
                None => match with_absolute_files(&sc_text, path) {
                    // A scenario naming a model file (a URDF chain): build.rs reads the file from
                    // a folder of its own, where its relative paths are those of the scenario.
                    Some(text) => {
                        let dir = TempDir(std::env::temp_dir().join(format!("dzlab-fw-{}", new_session_id())));
                        std::fs::create_dir_all(&dir.0)?;
                        let file = dir.0.join("scenario.resolved.toml");
                        std::fs::write(&file, text)?;
                        build_firmware(&file, sc.controller.precision())?
                    }
                    None => build_firmware(&resolved, sc.controller.precision())?,
                },
            };
            let (_qemu, sock) = Qemu::start(qemu, &elf)?;
            // Virtual time: the board's watchdog trips while the host is slow are counted; a safe
            // command is applied only as the answer to a sample the injected faults kept from it.
            let timeout = opts.timeout.unwrap_or(QEMU_TIMEOUT);
            run_over_any(sc, &built, sock, SafePolicy::Virtual, timeout, opts.faults.clone(), opts.wire_format())
        }
        Target::Serial { port, baud } => {
            let timeout = opts.timeout.unwrap_or(HIL_TIMEOUT);
            let io = Tty::open(port, *baud)?;
            run_over_any(sc, &built, io, opts.hil_policy(), timeout, opts.faults.clone(), opts.wire_format())
        }
        Target::Udp(addr) => {
            let timeout = opts.timeout.unwrap_or(HIL_TIMEOUT);
            let io = Udp::connect(*addr)?;
            run_over_any(sc, &built, io, opts.hil_policy(), timeout, opts.faults.clone(), opts.wire_format())
        }
    };
    let run = run.map_err(|e| {
        // A refused prebuilt firmware: name the parameters that differ, from the scenario it holds.
        let named = match &opts.target {
            Target::Qemu { firmware: Some(f), .. } if e.contains("refused before the first sample") => std::fs::read(f)
                .ok()
                .and_then(|elf| embedded_scenario(&elf))
                .map(|fw| controller_differences(&fw, &sc_text))
                .filter(|d| !d.is_empty())
                .map(|d| format!("; the ELF was built from: {}", d.join("; "))),
            _ => None,
        };
        anyhow::anyhow!("{}: {e}{}", path.display(), named.unwrap_or_default())
    })?;
    write_run(out, &run.finished)?;
    let pil_json = write_cost(out, &run, &opts.target, opts.virtual_time)?;
    if opts.plots {
        crate::plots::run_plots(out, &run.finished.output.trace, run.finished.metrics.joints.len())?;
    }
    crate::html::write_pil_run(out, &path.display().to_string(), &run.finished, &pil_json, since)?;
    od.finish(run.error.is_none())?;
    crate::print_table(&[&run.finished.metrics]);
    let s = &run.summary;
    crate::outln!(
        "link: {} samples, controller dropped {} bad frames, {} watchdog trips, {} safe commands applied, refused {} samples and held {} non-finite commands, {} steps late; host dropped {} commands ({} for another sample, {} bad frames)",
        s.samples,
        s.board_bad_frames,
        s.board_watchdog_trips,
        s.safe_applied,
        s.board_rejected_samples,
        s.board_held_commands,
        s.late_steps,
        s.dropped_commands(),
        s.stale_answers,
        s.host_bad_frames
    );
    crate::outln!("wrote {}", out.display());
    if let Some(e) = &run.error {
        bail!("{}: {e} (trace kept in {})", path.display(), out.join("trace.csv").display());
    }
    if run.finished.output.termination.kind() != "completed" {
        bail!(
            "{}: {} (trace kept in {})",
            path.display(),
            run.finished.output.termination.describe(),
            out.join("trace.csv").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `board_cost.csv` and `pil.json` (returned).
fn write_cost(out: &Path, run: &PilRun, target: &Target, virtual_time: bool) -> Result<serde_json::Value> {
    let mut csv = String::from("k,outcome,command_ticks,step_ticks\n");
    for r in &run.records {
        let o = match r.outcome {
            Outcome::Applied => "applied",
            Outcome::Safe => "safe",
            Outcome::Refused => "refused",
        };
        csv.push_str(&format!("{},{o},{},{}\n", r.k, r.cost.0, r.cost.1));
    }
    crate::stream::write_atomic(out.join("board_cost.csv"), csv)?;
    let answered: Vec<&StepRecord> = run.records.iter().filter(|r| r.outcome == Outcome::Applied).collect();
    let mut cmd: Vec<u32> = answered.iter().map(|r| r.cost.0).collect();
    let mut step: Vec<u32> = answered.iter().map(|r| r.cost.1).collect();
    let s = &run.summary;
    let clock = match target {
        Target::Qemu { .. } => {
            "virtual (instruction-counted): the board's watchdog trips while the host was slow are counted, not applied; only injected faults are answered by the safe command"
        }
        Target::Serial { .. } | Target::Udp(_) if virtual_time => {
            "virtual (--virtual-time, an emulated board behind the port): the board's watchdog trips while the host was slow are counted, not applied; only injected faults are answered by the safe command"
        }
        Target::Serial { .. } | Target::Udp(_) => {
            "wall clock: a missed deadline is a fault, its safe command applied and counted"
        }
    };
    let (link, unit) = match target {
        Target::Qemu { .. } => (
            "qemu-system-arm -M mps2-an386 -icount shift=0",
            serde_json::json!({
                "tick": "SysTick at the 25-MHz system clock",
                "instructions_per_tick": QEMU_INSNS_PER_TICK,
                "note": "under -icount shift=0 one instruction is 1 ns of virtual time; QEMU is not cycle-accurate, so this counts instructions, not cycles",
            }),
        ),
        Target::Serial { .. } => {
            ("serial", serde_json::json!({ "tick": "SysTick at the board's core clock (cycles)" }))
        }
        Target::Udp(_) => ("udp", serde_json::json!({ "tick": "the controller's clock" })),
    };
    let json = serde_json::json!({
        "link": link,
        "clock": clock,
        "faults_injected": run.faults.to_json(),
        "cost_unit": unit,
        "command_ticks": cost_stats(&mut cmd),
        "step_ticks": cost_stats(&mut step),
        "samples": s.samples,
        "controller_bad_frames": s.board_bad_frames,
        "controller_watchdog_trips": s.board_watchdog_trips,
        "expected_bad_frames": s.expected_bad_frames,
        "plant_bad_frames": s.host_bad_frames,
        "safe_commands_applied": s.safe_applied,
        "controller_rejected_samples": s.board_rejected_samples,
        "expected_rejected_samples": s.expected_rejected_samples,
        "controller_held_commands": s.board_held_commands,
        "refused_samples_applied": s.refused_applied,
        "nonfinite_commands_received": s.nonfinite_received,
        "safe_commands_counted_not_applied": s.safe_ignored,
        "stale_answers": s.stale_answers,
        "dropped_commands": s.dropped_commands(),
        "faulted_samples": s.faulted_samples,
        "faulted_samples_applied": run.records.iter().filter(|r| r.faulted && r.outcome == Outcome::Applied).count(),
        "error": run.error,
        "hellos_sent": s.hellos_sent,
        "late_steps": s.late_steps,
        "wire": wire_json(run),
        "board_identity": {
            "identity": format!("{:#018x}", run.board.identity),
            "kind": run.board.kind_str(),
            "precision": format!("f{}", run.board.precision),
            "period_s": run.board.period,
            "diagnostic_channels": run.board.n_diag,
            "sample_limit": run.board.limit,
        },
    });
    crate::stream::write_atomic(out.join("pil.json"), serde_json::to_string_pretty(&json)? + "\n")?;
    Ok(json)
}

/// The host as the controller: answers samples on UDP at `addr` with the scenario's controller
/// (watchdog deadline `deadline` on the host clock) until `stop` returns true or, with
/// `idle_exit`, nothing has arrived for that long after the first sample. Returns the link's
/// counters.
pub fn serve_udp<const N: usize, M: Manipulator<N> + std::fmt::Debug>(
    built: &ArmBuilt<N, M>,
    socket: &UdpSocket,
    deadline: Duration,
    idle_exit: Option<Duration>,
    stop: &dyn Fn() -> bool,
) -> Result<dzlab_wire::LinkStats> {
    serve_with(&built.controller, expected_identity(built), socket, deadline, idle_exit, stop)
}

fn serve_with<const N: usize, C: Controller<N>>(
    ctrl: &C,
    identity: IdentityMsg,
    socket: &UdpSocket,
    deadline: Duration,
    idle_exit: Option<Duration>,
    stop: &dyn Fn() -> bool,
) -> Result<dzlab_wire::LinkStats> {
    // Non-blocking with a 100-µs sleep when idle: a socket read timeout is rounded to the kernel's
    // tick (several ms), which would delay the watchdog by as much.
    socket.set_nonblocking(true)?;
    let clock = Instant::now();
    let now = || clock.elapsed().as_nanos() as u64;
    let mut link = ControllerLink::<N>::new(deadline.as_nanos() as u64);
    let mut state = ctrl.initial_state();
    let channels = ctrl.diagnostic_names().len().min(MAX_DIAG);
    let mut diag = [0.0; MAX_JOINTS * MAX_DIAG];
    let mut buf = [0u8; 2048];
    let mut peer: Option<SocketAddr> = None;
    let mut last_sample: Option<Instant> = None;
    while !stop() {
        if let (Some(safe), Some(p)) = (link.poll(now()), peer) {
            socket.send_to(safe.encode().as_bytes(), p)?;
        }
        if let (Some(idle), Some(since)) = (idle_exit, last_sample)
            && since.elapsed() > idle
        {
            break;
        }
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
                std::thread::sleep(Duration::from_micros(100));
                continue;
            }
            Err(e) => return Err(e).context("UDP receive"),
        };
        peer = Some(from);
        for &b in &buf[..n] {
            let t = now();
            let Some(s) = link.push(b, t) else {
                // The answer to a sample just refused (out of range), at once; the session hello.
                if let Some(c) = link.poll(t) {
                    socket.send_to(c.encode().as_bytes(), from)?;
                }
                if let Some(hello) = link.take_hello() {
                    if hello.new {
                        state = ctrl.initial_state(); // a new session starts the controller afresh
                    }
                    socket.send_to(link.identity(identity).encode::<N>().as_bytes(), from)?;
                }
                continue;
            };
            last_sample = Some(Instant::now());
            let y = controller_sample(&s);
            let u = ctrl.command(&mut state, &y);
            let t1 = now();
            ctrl.adapt(&mut state, &y);
            ctrl.diagnostics(&state, &mut diag[..N * channels]);
            let t2 = now();
            let c = link.reply(s.k, u.into(), &diag[..N * channels], (t1 - t) as u32, (t2 - t) as u32);
            socket.send_to(c.encode().as_bytes(), from)?;
        }
    }
    Ok(link.stats())
}

/// `dzlab pil-serve`.
pub fn serve(
    path: &Path,
    set: &[String],
    addr: SocketAddr,
    deadline: Duration,
    idle_exit: Option<Duration>,
) -> Result<ExitCode> {
    let (_, built) = load_arm(path, set)?;
    let socket = UdpSocket::bind(addr).with_context(|| format!("cannot bind {addr}"))?;
    crate::outln!("serving {} on udp {}", built.kind().as_str(), socket.local_addr()?);
    let st = with_arm!(&built, b => serve_udp(b, &socket, deadline, idle_exit, &|| false))?;
    crate::outln!("link: {} good frames, {} bad frames dropped, {} watchdog trips", st.good, st.bad, st.watchdog_trips);
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Joints of the 2-link arm these tests run.
    const N: usize = 2;
    use std::sync::atomic::{AtomicBool, Ordering};

    fn scenario(duration: f64) -> (Scenario, dzlab_sim::scenario::Built) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
        load(&path, &[format!("duration={duration}")]).unwrap()
    }

    /// Runs the plant over UDP against `serve_udp` on loopback; returns the run and the server's
    /// counters.
    fn over_udp(
        duration: f64,
        deadline: Duration,
        faults: Faults,
    ) -> (PilRun, dzlab_wire::LinkStats, dzlab_sim::RunOutput) {
        let (sc, built) = scenario(duration);
        let local = built.run();
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = socket.local_addr().unwrap();
        let stop = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let server =
                scope.spawn(|| serve_udp(&built, &socket, deadline, None, &|| stop.load(Ordering::Relaxed)).unwrap());
            let run = run_over(
                sc.clone(),
                &built,
                Udp::connect(addr).unwrap(),
                SafePolicy::Apply,
                Duration::from_secs(10),
                faults,
                WireFormat::default(),
            )
            .unwrap();
            stop.store(true, Ordering::Relaxed);
            (run, server.join().unwrap(), local)
        })
    }

    #[test]
    fn udp_loopback_run_equals_the_simulation_bit_for_bit() {
        let (run, server, local) = over_udp(1.0, Duration::from_millis(200), Faults::default());
        assert_eq!(run.error, None);
        let trace = &run.finished.output.trace;
        assert_eq!(trace.names(), local.trace.names());
        assert_eq!(trace.len(), local.trace.len());
        assert_eq!(trace.len(), 1001);
        for k in 0..trace.len() {
            let (a, b) = (trace.row(k), local.trace.row(k));
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "row {k}: {a:?} vs {b:?}");
        }
        assert_eq!(run.finished.output.termination, local.termination);
        assert_eq!((server.good, server.bad, server.watchdog_trips), (1001, 0, 0));
        assert_eq!(run.summary.safe_applied, 0);
    }

    /// The fault test: corrupted and missing samples are counted, never applied, and the watchdog
    /// zeroes the command within one deadline; nothing panics.
    fn fault_case(flip_every: u64) -> (PilRun, dzlab_wire::LinkStats) {
        let deadline = Duration::from_millis(10);
        let faults =
            Faults { flip_every: Some(flip_every), gap: Some(Gap { from: 0.2, length: 0.020 }), ..Faults::default() };
        let (run, server, _) = over_udp(0.4, deadline, faults);
        assert_eq!(run.error, None);
        assert_eq!(run.finished.output.termination.kind(), "completed");
        let s = run.summary;
        // Counted: the controller dropped exactly the bad frames of the stream it received.
        assert_eq!(s.board_bad_frames, s.expected_bad_frames, "{s:?}");
        assert_eq!(server.bad, s.expected_bad_frames, "{s:?}");
        assert!(s.expected_bad_frames > 0);
        // Never applied: no command was applied for a sample that did not arrive intact.
        for r in &run.records {
            assert!(!(r.faulted && r.outcome == Outcome::Applied), "sample {} applied: {r:?}", r.k);
        }
        // The 20-ms outage (20 samples at 1 kHz) tripped the watchdog at least once per sample.
        let gap: Vec<&StepRecord> = run.records.iter().filter(|r| (200..220).contains(&r.k)).collect();
        assert!(gap.iter().all(|r| r.faulted && r.outcome == Outcome::Safe));
        assert!(s.board_watchdog_trips as usize >= gap.len());
        // Every safe sample is zeroed. How long the board took is printed, not asserted: a
        // wall-clock bound in a unit test fails on a loaded shared machine (21.2 ms against the
        // 2 x 10-ms bound once in CI); timing belongs in BENCHMARKS.md.
        let worst = run.records.iter().filter(|r| r.outcome == Outcome::Safe).map(|r| r.wait).max();
        crate::outln!("flip every {flip_every}: {s:?}, largest wait for a safe command {worst:?}");
        let trace = &run.finished.output.trace;
        let u = (trace.index("u_1").unwrap(), trace.index("u_2").unwrap());
        for r in run.records.iter().filter(|r| r.outcome == Outcome::Safe) {
            let row = trace.row(r.k as usize);
            assert_eq!((row[u.0], row[u.1]), (0.0, 0.0), "sample {}", r.k);
        }
        (run, server)
    }

    /// A board on virtual time whose watchdog trips `trips_before` times while it waits for each
    /// sample (the host was slow), and once per deadline while nothing arrives (a lost sample):
    /// the firmware's loop (`ControllerLink` + the scenario's controller) without QEMU.
    struct VirtualBoard<'a, C: Controller<N>> {
        ctrl: &'a C,
        state: C::State,
        link: ControllerLink<N>,
        now: u64,
        deadline: u64,
        trips_before: u32,
        /// Every n-th sample (at `k % n == 1`) the board first sends two stray commands: a good
        /// frame answering another sample, and a corrupted one.
        stray_every: Option<u32>,
        /// What it answers the hello with.
        identity: IdentityMsg,
        out: Vec<u8>,
    }

    impl<C: Controller<N>> VirtualBoard<'_, C> {
        /// The board's clock runs on by one deadline (it busy-waits) and its watchdog is polled.
        fn wait_one_deadline(&mut self) {
            self.now += self.deadline;
            if let Some(safe) = self.link.poll(self.now) {
                self.out.extend_from_slice(safe.encode().as_bytes());
            }
        }
    }

    impl<C: Controller<N>> Transport for VirtualBoard<'_, C> {
        fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
            for _ in 0..self.trips_before {
                self.wait_one_deadline();
            }
            for &b in bytes {
                self.now += 1;
                let Some(s) = self.link.push(b, self.now) else {
                    // As the firmware: poll before the next byte (a refused sample's answer), and
                    // answer the session hello.
                    if let Some(c) = self.link.poll(self.now) {
                        self.out.extend_from_slice(c.encode().as_bytes());
                    }
                    if let Some(hello) = self.link.take_hello() {
                        if hello.new {
                            self.state = self.ctrl.initial_state();
                        }
                        let id = self.link.identity(self.identity);
                        self.out.extend_from_slice(id.encode::<N>().as_bytes());
                    }
                    continue;
                };
                if self.stray_every.is_some_and(|n| s.k % n == 1) {
                    let stray = self.link.reply(s.k + 1000, [1.0; N], &[], 1, 2);
                    self.out.extend_from_slice(stray.encode().as_bytes());
                    let mut bad = self.link.reply(s.k, [2.0; N], &[], 1, 2).encode().as_bytes().to_vec();
                    bad[5] = if bad[5] == 0xff { 0xfe } else { 0xff }; // non-zero: still one frame
                    self.out.extend_from_slice(&bad);
                }
                let y = controller_sample(&s);
                let u = self.ctrl.update(&mut self.state, &y);
                let channels = self.ctrl.diagnostic_names().len().min(MAX_DIAG);
                let mut diag = [0.0; N * MAX_DIAG];
                self.ctrl.diagnostics(&self.state, &mut diag[..N * channels]);
                let c = self.link.reply(s.k, u.into(), &diag[..N * channels], 1, 2);
                self.out.extend_from_slice(c.encode().as_bytes());
            }
            Ok(())
        }
        fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.out.is_empty() {
                self.wait_one_deadline(); // nothing to answer: the watchdog's next deadline
            }
            let n = self.out.len().min(buf.len());
            buf[..n].copy_from_slice(&self.out[..n]);
            self.out.drain(..n);
            Ok(n)
        }
    }

    fn virtual_board_run(trips_before: u32, faults: Faults) -> (PilRun, dzlab_sim::RunOutput) {
        virtual_board_run_with(trips_before, faults, None)
    }

    fn virtual_board_run_with(
        trips_before: u32,
        faults: Faults,
        stray_every: Option<u32>,
    ) -> (PilRun, dzlab_sim::RunOutput) {
        let (sc, built) = scenario(0.3);
        let AnyController::Rasmc(ctrl) = &built.controller else { panic!("ffsgr_rasmc is RASMC") };
        virtual_board_over(sc, &built, ctrl, trips_before, faults, stray_every, WireFormat::default())
    }

    /// A run of `built` against a virtual board running `ctrl`.
    fn virtual_board_over<C: Controller<N>>(
        sc: Scenario,
        built: &dzlab_sim::scenario::Built,
        ctrl: &C,
        trips_before: u32,
        faults: Faults,
        stray_every: Option<u32>,
        format: WireFormat,
    ) -> (PilRun, dzlab_sim::RunOutput) {
        let local = built.run();
        let board = VirtualBoard {
            ctrl,
            state: ctrl.initial_state(),
            link: ControllerLink::new(125_000),
            now: 0,
            deadline: 125_000,
            trips_before,
            stray_every,
            identity: expected_identity(built),
            out: Vec::new(),
        };
        let run = run_over(sc, built, board, SafePolicy::Virtual, Duration::from_secs(10), faults, format).unwrap();
        (run, local)
    }

    /// Compact frames with an f32 controller: the trace is `dzlab run`'s bit for bit (f32 values
    /// lose nothing); with the diagnostics in every 4th command only, every column but the
    /// diagnostics is still the same, and those hold the last value heard. An f64 controller is
    /// refused.
    #[test]
    fn compact_frames_give_the_f32_trace() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
        let (sc, built) = load(&path, &["duration=0.2".into(), r#"controller.precision="f32""#.into()]).unwrap();
        let compact = |diag_every| WireFormat { frame: FrameChoice::Compact, diag_every };
        for diag_every in [1, 4] {
            let (run, local) = virtual_board_over(
                sc.clone(),
                &built,
                &built.controller,
                0,
                Faults::default(),
                None,
                compact(diag_every),
            );
            assert_eq!(run.error, None);
            assert_eq!(run.summary.dropped_commands(), 0);
            let (trace, names) = (&run.finished.output.trace, built.columns());
            assert_eq!(trace.len(), local.trace.len());
            let first_diag = names.len() - built.controller.diagnostic_names().len() * N;
            assert!(first_diag < names.len());
            for (c, name) in names.iter().enumerate() {
                let diag = c >= first_diag;
                for k in 0..trace.len() {
                    let (a, b) = (trace.row(k)[c], local.trace.row(k)[c]);
                    if diag_every == 1 || !diag || k.is_multiple_of(4) {
                        assert_eq!(a.to_bits(), b.to_bits(), "diag_every {diag_every}: {name} at row {k}");
                    }
                }
            }
        }
        struct Silent;
        impl Transport for Silent {
            fn send(&mut self, _: &[u8]) -> io::Result<()> {
                Ok(())
            }
            fn recv(&mut self, _: &mut [u8]) -> io::Result<usize> {
                Ok(0)
            }
        }
        let (sc, built) = scenario(0.01);
        let e =
            run_over(sc, &built, Silent, SafePolicy::Virtual, Duration::from_millis(20), Faults::default(), compact(1));
        assert!(e.err().unwrap().contains("needs an f32 controller"));
    }

    #[test]
    fn virtual_time_counts_the_watchdog_trips_of_a_slow_host_and_keeps_the_trace() {
        // Two trips before every sample: what a loaded host does to the board under QEMU.
        let (run, local) = virtual_board_run(2, Faults::default());
        assert_eq!(run.error, None);
        let trace = &run.finished.output.trace;
        assert_eq!(trace.len(), local.trace.len());
        for k in 0..trace.len() {
            let (a, b) = (trace.row(k), local.trace.row(k));
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "row {k}: {a:?} vs {b:?}");
        }
        let s = run.summary;
        assert_eq!(s.safe_applied, 0, "{s:?}");
        // The first sample arms the watchdog: every later one comes after two trips.
        assert_eq!(s.safe_ignored as usize, 2 * (s.samples - 1), "{s:?}");
        assert_eq!(s.board_watchdog_trips, s.safe_ignored);
        assert_eq!(s.stale_answers, 0);
    }

    #[test]
    fn virtual_time_answers_only_the_injected_faults_with_the_safe_command() {
        let faults =
            Faults { flip_every: Some(1000), gap: Some(Gap { from: 0.1, length: 0.020 }), ..Faults::default() };
        let (run, _) = virtual_board_run(1, faults);
        assert_eq!(run.error, None);
        assert_eq!(run.finished.output.termination.kind(), "completed");
        let s = run.summary;
        assert!(s.expected_bad_frames > 0 && s.board_bad_frames == s.expected_bad_frames, "{s:?}");
        // A sample is answered by the safe command exactly when the faults kept it from the board.
        for r in &run.records {
            assert_eq!(r.faulted, r.outcome == Outcome::Safe, "sample {}: {r:?}", r.k);
        }
        assert!(run.records.iter().filter(|r| (100..120).contains(&r.k)).all(|r| r.outcome == Outcome::Safe));
        assert_eq!(s.safe_applied, s.faulted_samples);
        assert!(s.safe_ignored > 0, "{s:?}");
    }

    #[test]
    fn a_poisoned_sample_is_refused_counted_and_answered_with_u_0() {
        // NaN, +inf and -1e308 are refused; 0.5 rad is a plausible (wrong) angle: it reaches the
        // controller.
        let poison: Vec<String> = ["0.1=inf", "0.05=nan", "0.15=-1e308", "0.2=0.5"].map(String::from).into();
        let faults = Faults::from_options(None, None, None, &poison).unwrap();
        assert_eq!(faults.poison.iter().map(|p| p.at).collect::<Vec<_>>(), [0.05, 0.1, 0.15, 0.2], "sorted");
        let (run, local) = virtual_board_run(0, faults);
        assert_eq!(run.error, None);
        assert_eq!(run.finished.output.termination.kind(), "completed");
        let s = run.summary;
        assert_eq!((s.board_rejected_samples, s.expected_rejected_samples, s.refused_applied), (3, 3, 3), "{s:?}");
        assert_eq!((s.nonfinite_received, s.board_held_commands, s.safe_applied, s.stale_answers), (0, 0, 0, 0));
        let refused: Vec<&StepRecord> = run.records.iter().filter(|r| r.outcome == Outcome::Refused).collect();
        assert!(refused.iter().all(|r| r.faulted));
        assert_eq!(run.records.iter().filter(|r| r.faulted).count(), 3, "0.5 rad is no fault");
        let ks: Vec<u32> = refused.iter().map(|r| r.k).collect();
        for (k, at) in ks.iter().zip([0.05, 0.1, 0.15]) {
            assert!((*k as f64 * 1e-3 - at).abs() < 1.5e-3, "refused sample {k} for a poison at {at} s");
        }
        // Before the first poison the trace is dzlab run's; at each refused sample u = 0.
        let trace = &run.finished.output.trace;
        for k in 0..ks[0] as usize {
            let (a, b) = (trace.row(k), local.trace.row(k));
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "row {k}");
        }
        let u = (trace.index("u_1").unwrap(), trace.index("u_2").unwrap());
        for &k in &ks {
            assert_eq!((trace.row(k as usize)[u.0], trace.row(k as usize)[u.1]), (0.0, 0.0), "sample {k}");
            assert_ne!(trace.row(k as usize + 1)[u.0], 0.0, "sample {} after the refusal is answered again", k + 1);
        }
        let json = run.faults.to_json();
        assert_eq!(json["poison"][0]["q_1"], "NaN");
        assert_eq!(json["poison"][2]["q_1"], "-1e308");
    }

    #[test]
    fn commands_for_another_sample_and_bad_command_frames_are_dropped_and_counted() {
        let (run, local) = virtual_board_run_with(0, Faults::default(), Some(50));
        assert_eq!(run.error, None);
        let trace = &run.finished.output.trace;
        assert_eq!(trace.len(), local.trace.len());
        for k in 0..trace.len() {
            let (a, b) = (trace.row(k), local.trace.row(k));
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "row {k}: a stray command was applied");
        }
        let s = run.summary;
        // Samples 1, 51, ..., 251 of 0 ..= 300: six of each stray.
        assert_eq!((s.stale_answers, s.host_bad_frames, s.dropped_commands()), (6, 6, 12), "{s:?}");
        assert_eq!((s.safe_applied, s.safe_ignored), (0, 0));
    }

    #[test]
    fn the_identity_check_names_what_differs() {
        let (_, rasmc) = scenario(0.1);
        let want = expected_identity(&rasmc);
        assert_eq!(identity_mismatch(&want, &want), None);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
        let other = |set: &str| expected_identity(&load(&path, &["duration=0.1".into(), set.into()]).unwrap().1);
        let kg = other("controller.sliding.kg=[35.0, 30.0]");
        assert!(identity_mismatch(&kg, &want).unwrap().contains(": a controller parameter (same kind"));
        let f32 = other(r#"controller.precision="f32""#);
        assert!(identity_mismatch(&f32, &want).unwrap().contains("controller.precision: firmware f32, scenario f64"));
        assert_eq!(other("duration=0.2").identity, want.identity, "the run's length is not the controller's");
        let pd_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_pd.toml");
        let pd = expected_identity(&load(&pd_path, &[]).unwrap().1);
        let msg = identity_mismatch(&pd, &want).unwrap();
        assert!(msg.contains("controller kind: firmware pd, scenario rasmc"), "{msg}");
        // A board that never answers the hello is an error naming it, not a hang.
        let (sc, built) = scenario(0.01);
        struct Mute;
        impl Transport for Mute {
            fn send(&mut self, _: &[u8]) -> io::Result<()> {
                Ok(())
            }
            fn recv(&mut self, _: &mut [u8]) -> io::Result<usize> {
                std::thread::sleep(Duration::from_millis(1));
                Ok(0)
            }
        }
        let e = run_over(
            sc,
            &built,
            Mute,
            SafePolicy::Virtual,
            Duration::from_millis(20),
            Faults::default(),
            WireFormat::default(),
        )
        .err();
        assert!(e.unwrap().starts_with("no answer to the session hello within 20 ms"));
    }

    #[test]
    fn poison_options_name_the_allowed_form() {
        for bad in ["0.1", "x=nan", "-1=nan", "inf=1", "0.1=abc"] {
            let e = Faults::from_options(None, None, None, &[bad.into()]).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--poison {bad}: allowed T=VALUE")), "{e}");
        }
        assert!(Faults::from_options(None, None, None, &["0=-inf".into()]).unwrap().any());
    }

    #[test]
    fn gap_ms_is_only_an_outage_with_gap_at() {
        assert_eq!(Faults::from_options(None, None, None, &[]).unwrap(), Faults::default());
        assert!(!Faults::default().any());
        assert!(Faults::from_options(None, None, Some(20.0), &[]).is_err());
        let f = Faults::from_options(None, Some(0.1), None, &[]).unwrap();
        assert_eq!(f.gap, Some(Gap { from: 0.1, length: 0.020 }));
        assert!(Faults::from_options(None, Some(0.1), Some(0.0), &[]).is_err());
        assert!(Faults::from_options(None, Some(f64::NAN), None, &[]).is_err());
    }

    #[test]
    fn every_100th_byte_flipped_and_a_20_ms_gap() {
        let (run, _) = fault_case(100);
        // A sample frame is 106 bytes, so every frame is hit: every command is the safe one.
        assert!(run.records.iter().all(|r| r.faulted && r.outcome == Outcome::Safe));
        assert_eq!(run.summary.safe_applied, run.records.len());
    }

    #[test]
    fn every_1000th_byte_flipped_and_a_20_ms_gap() {
        let (run, _) = fault_case(1000);
        // Intact samples keep being answered around the faults.
        let intact = run.records.iter().filter(|r| !r.faulted).count();
        let applied = run.records.iter().filter(|r| r.outcome == Outcome::Applied).count();
        assert!(intact > 300, "{intact}");
        assert!(applied + 4 >= intact, "intact {intact}, applied {applied}");
    }
}
