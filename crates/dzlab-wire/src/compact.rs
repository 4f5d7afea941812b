//! Compact frames: the sample and the command of a single-precision controller in `f32`, with a
//! CRC-16, so that a round trip of a 2-joint arm fits a 1-kHz period at 921 600 baud (module
//! overview, "Compact frames", has the layout and the budget).
//!
//! For an `f32` controller nothing is lost: the board rounds every sample value to `f32` on
//! arrival anyway (`x as f32`, the same rounding the host does here), and its `u` and
//! diagnostics are `f32` values, exact in `f32`.

use crate::{
    CommandMsg, Format, MAX_DIAG, MAX_JOINTS, MAX_RAW, Message, Reader, SampleMsg, Status, VERSION, WireError, Writer,
    finish_with,
};
use crc::{CRC_16_IBM_3740, Crc};

/// Kind byte of a compact sample.
pub const KIND_SAMPLE_COMPACT: u8 = b's';
/// Kind byte of a compact command.
pub const KIND_COMMAND_COMPACT: u8 = b'c';
/// Counters a compact command carries, one per command: slot `k % COUNTER_SLOTS` — bad frames,
/// watchdog trips, refused samples, held commands.
pub const COUNTER_SLOTS: u32 = 4;

/// CRC-16/IBM-3740 (CCITT-FALSE: polynomial 0x1021, initial 0xFFFF), little-endian on the wire.
pub(crate) const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);
pub(crate) const CRC16_LEN: usize = 2;

/// Header of a compact frame: version, kind, `n`, flags or `d`, `k` (no `seq`: `k` numbers the
/// frames).
pub(crate) const COMPACT_HEADER: usize = 8;
const COMPACT_SAMPLE_FIXED: usize = COMPACT_HEADER + 4;
const COMPACT_COMMAND_FIXED: usize = COMPACT_HEADER + 10;

/// Payload length of a compact sample of `n` joints (without the CRC).
pub const fn compact_sample_len(n: usize, preview: bool) -> usize {
    COMPACT_SAMPLE_FIXED + 4 * n * (5 + preview as usize)
}

/// Payload length of a compact command of `n` joints with `d` diagnostic channels each (without
/// the CRC).
pub const fn compact_command_len(n: usize, d: usize) -> usize {
    COMPACT_COMMAND_FIXED + 4 * n + 4 * n * d
}

/// Bytes on the wire of a frame whose payload and CRC take `raw` bytes: COBS adds one byte per
/// 254 (at least one), and the delimiter one.
pub const fn frame_bytes(raw: usize) -> usize {
    raw + raw.div_ceil(254) + 1
}

/// Bytes on the wire of one sample and its command for `n` joints, `d` diagnostic channels in the
/// command (0 when it carries none), without preview: `(sample, command)`.
pub const fn round_trip_bytes(format: Format, n: usize, d: usize) -> (usize, usize) {
    match format {
        Format::Full => (
            frame_bytes(crate::sample_len(n, false) + crate::CRC_LEN),
            frame_bytes(crate::command_len(n, d) + crate::CRC_LEN),
        ),
        Format::Compact { .. } => {
            (frame_bytes(compact_sample_len(n, false) + CRC16_LEN), frame_bytes(compact_command_len(n, d) + CRC16_LEN))
        }
    }
}

impl<const N: usize> SampleMsg<N> {
    /// The compact frame of this sample (values rounded to `f32`); `diagnostics`: whether its
    /// command is to carry the controller's diagnostics.
    pub(crate) fn encode_compact(&self, diagnostics: bool) -> crate::Frame {
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.bytes(&[VERSION, KIND_SAMPLE_COMPACT, N as u8, self.q_ref_ahead.is_some() as u8 | (diagnostics as u8) << 1]);
        w.u32(self.k);
        w.f32s(&[self.t]);
        for v in [&self.q, &self.dq, &self.q_ref, &self.dq_ref, &self.ddq_ref] {
            w.f32s(v);
        }
        if let Some(p) = &self.q_ref_ahead {
            w.f32s(p);
        }
        let len = w.at;
        finish_with(&mut raw, len, true)
    }
}

impl<const N: usize> CommandMsg<N> {
    /// The compact frame of this command: `u` and the diagnostics as `f32`, the costs as `u16`
    /// (saturated), and one counter, slot `k %` [`COUNTER_SLOTS`].
    pub(crate) fn encode_compact(&self) -> crate::Frame {
        let d = (self.n_diag as usize).min(MAX_DIAG);
        let mut raw = [0u8; MAX_RAW];
        let mut w = Writer { buf: &mut raw, at: 0 };
        w.bytes(&[VERSION, KIND_COMMAND_COMPACT, N as u8, d as u8]);
        w.u32(self.k);
        let status = if Status::valid(self.status.0) { self.status.0 } else { self.status.0 & Status::SAFE };
        let slot = self.k % COUNTER_SLOTS;
        w.bytes(&[status, slot as u8]);
        w.bytes(&(self.cost_command.min(u16::MAX as u32) as u16).to_le_bytes());
        w.bytes(&(self.cost_step.min(u16::MAX as u32) as u16).to_le_bytes());
        w.u32(self.counters()[slot as usize]);
        w.f32s(&self.u);
        w.f32s(&self.diag[..N * d]);
        let len = w.at;
        finish_with(&mut raw, len, true)
    }

    /// The four link counters in slot order (bad frames, watchdog trips, refused samples, held
    /// commands).
    pub fn counters(&self) -> [u32; COUNTER_SLOTS as usize] {
        [self.bad_frames, self.watchdog_trips, self.rejected_samples, self.held_commands]
    }

    /// Sets the counter of `slot` (see [`CommandMsg::counters`]).
    pub(crate) fn set_counter(&mut self, slot: usize, v: u32) {
        match slot {
            0 => self.bad_frames = v,
            1 => self.watchdog_trips = v,
            2 => self.rejected_samples = v,
            _ => self.held_commands = v,
        }
    }
}

/// Decodes a compact payload (CRC already checked and cut off; header fields `kind`, `n` = `N`,
/// `x` the flags or `d` byte, `k` read).
pub(crate) fn decode<const N: usize>(payload: &[u8], kind: u8, x: u8, k: u32) -> Result<Message<N>, WireError> {
    debug_assert!(N <= MAX_JOINTS);
    let mut r = Reader { buf: payload, at: COMPACT_HEADER };
    if kind == KIND_SAMPLE_COMPACT {
        if x > 3 {
            return Err(WireError::Reserved);
        }
        let preview = x & 1 == 1;
        if payload.len() != compact_sample_len(N, preview) {
            return Err(WireError::Length(payload.len()));
        }
        let mut t = [0.0];
        r.f32s(&mut t);
        let mut m = SampleMsg {
            seq: k,
            k,
            t: t[0],
            q: [0.0; N],
            dq: [0.0; N],
            q_ref: [0.0; N],
            dq_ref: [0.0; N],
            ddq_ref: [0.0; N],
            q_ref_ahead: None,
            format: Format::Compact { diagnostics: x & 2 == 2 },
        };
        for v in [&mut m.q, &mut m.dq, &mut m.q_ref, &mut m.dq_ref, &mut m.ddq_ref] {
            r.f32s(v);
        }
        if preview {
            let mut p = [0.0; N];
            r.f32s(&mut p);
            m.q_ref_ahead = Some(p);
        }
        return Ok(Message::Sample(m));
    }
    // A compact command.
    if x as usize > MAX_DIAG {
        return Err(WireError::Diagnostics(x));
    }
    if payload.len() != compact_command_len(N, x as usize) {
        return Err(WireError::Length(payload.len()));
    }
    let (status, slot) = (payload[8], payload[9]);
    if !Status::valid(status) || u32::from(slot) != k % COUNTER_SLOTS {
        return Err(WireError::Reserved);
    }
    let mut m = CommandMsg::new(k, [0.0; N]);
    m.seq = k;
    m.status = Status(status);
    m.cost_command = u32::from(u16::from_le_bytes([payload[10], payload[11]]));
    m.cost_step = u32::from(u16::from_le_bytes([payload[12], payload[13]]));
    r.at = 14;
    m.set_counter(slot as usize, r.u32());
    debug_assert_eq!(r.at, COMPACT_COMMAND_FIXED);
    r.f32s(&mut m.u);
    m.n_diag = x;
    r.f32s(&mut m.diag[..N * x as usize]);
    m.format = Format::Compact { diagnostics: x > 0 };
    Ok(Message::Command(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControllerLink, FrameReader, LinkStats, PlantLink};
    extern crate std;
    use std::vec::Vec;

    fn sample(k: u32, diagnostics: bool) -> SampleMsg<2> {
        SampleMsg {
            seq: 0,
            k,
            t: 0.001 * k as f64,
            q: [0.1, -0.2],
            dq: [1.5, -0.0],
            q_ref: [2.0, 1.0],
            dq_ref: [0.3, 0.4],
            ddq_ref: [-1.0, 0.25],
            q_ref_ahead: None,
            format: Format::Compact { diagnostics },
        }
    }

    fn raw(f: &crate::Frame) -> ([u8; MAX_RAW], usize) {
        let mut r = [0u8; MAX_RAW];
        let b = f.as_bytes();
        r[..b.len() - 1].copy_from_slice(&b[..b.len() - 1]);
        let n = corncobs::decode_in_place(&mut r[..b.len() - 1]).unwrap();
        (r, n)
    }

    #[test]
    fn layout_and_sizes_are_the_documented_ones() {
        let f = sample(7, true).encode();
        let (r, n) = raw(&f);
        assert_eq!(n, compact_sample_len(2, false) + CRC16_LEN);
        assert_eq!(n, 54);
        assert_eq!(&r[..4], &[VERSION, b's', 2, 0b10]);
        assert_eq!(&r[4..8], &7u32.to_le_bytes());
        assert_eq!(&r[8..12], &0.007f32.to_le_bytes());
        assert_eq!(&r[12..16], &0.1f32.to_le_bytes());
        assert_eq!(&r[n - 2..n], &CRC16.checksum(&r[..n - 2]).to_le_bytes());
        assert_eq!(f.as_bytes().len(), frame_bytes(n));
        let mut c = CommandMsg::<2>::new(6, [1.0, -2.0]);
        c.cost_command = 70_000;
        c.cost_step = 900;
        c.rejected_samples = 5; // slot 6 % 4 = 2
        c.format = Format::Compact { diagnostics: false };
        let f = c.encode();
        let (r, n) = raw(&f);
        assert_eq!(n, compact_command_len(2, 0) + CRC16_LEN);
        assert_eq!(n, 28);
        assert_eq!(&r[..10], &[VERSION, b'c', 2, 0, 6, 0, 0, 0, 0, 2]);
        assert_eq!(&r[10..12], &u16::MAX.to_le_bytes(), "cost saturates");
        assert_eq!(&r[12..14], &900u16.to_le_bytes());
        assert_eq!(&r[14..18], &5u32.to_le_bytes());
        assert_eq!(&r[18..22], &1.0f32.to_le_bytes());
        // The budget of the module overview: 56 + 30 bytes a round trip, against 106 + 126 full.
        assert_eq!(round_trip_bytes(Format::Compact { diagnostics: false }, 2, 0), (56, 30));
        assert_eq!(round_trip_bytes(Format::Compact { diagnostics: true }, 2, 4), (56, 62));
        assert_eq!(round_trip_bytes(Format::Full, 2, 4), (106, 126));
    }

    /// Every single-byte corruption (each position, each of the 255 changes, the delimiter
    /// included) of a compact sample and a compact command is rejected: CRC-16 catches every
    /// burst of up to 16 bits, and a changed COBS code byte is caught here too. (Random
    /// corruption of several bytes passes CRC-16 once in 65 536 frames, CRC-32 once in 4·10⁹: the
    /// price of the compact frame.)
    #[test]
    fn every_single_byte_corruption_is_rejected() {
        let mut c = CommandMsg::<2>::new(9, [1.0, -2.0]);
        c.n_diag = 2;
        c.diag[..4].copy_from_slice(&[0.5, 1.5, -3.0, 1e-3]);
        c.format = Format::Compact { diagnostics: true };
        for bytes in [sample(3, false).encode().as_bytes().to_vec(), c.encode().as_bytes().to_vec()] {
            for i in 0..bytes.len() {
                for x in 1..=255u8 {
                    let mut bad = bytes.clone();
                    bad[i] ^= x;
                    let mut r = FrameReader::new();
                    for &b in &bad {
                        if let Some(m) = r.push::<2>(b) {
                            assert!(m.is_err(), "byte {i} ^ {x:#04x} accepted: {m:?}");
                        }
                    }
                }
            }
        }
    }

    /// The controller end answers a compact sample with a compact command, with the diagnostics
    /// only when the sample asked; the plant end merges the counters, one per command; a safe
    /// command repeating the last `k` is taken.
    #[test]
    fn the_link_answers_in_kind_and_the_plant_merges_the_counters() {
        let mut board = ControllerLink::<2>::new(10);
        let mut plant = PlantLink::<2>::new();
        let mut got = |board: &mut ControllerLink<2>, s: SampleMsg<2>, now: u64| {
            let mut out = None;
            for &b in plant.sample(s).as_bytes() {
                if let Some(s) = board.push(b, now) {
                    out = Some(s);
                }
            }
            out
        };
        let s = got(&mut board, sample(0, false), 0).unwrap();
        assert_eq!(s.format, Format::Compact { diagnostics: false });
        let c = board.reply(s.k, [0.5, 0.25], &[1.0, 2.0, 3.0, 4.0], 10, 20);
        assert_eq!((c.n_diag, c.format), (0, Format::Compact { diagnostics: false }));
        let s = got(&mut board, sample(1, true), 1).unwrap();
        let c1 = board.reply(s.k, [0.5, 0.25], &[1.0, 2.0, 3.0, 4.0], 10, 20);
        assert_eq!((c1.n_diag, c1.format), (2, Format::Compact { diagnostics: true }));
        // A bad frame, then the watchdog's safe command for the same k = 1.
        for &b in &[5u8, 0] {
            let _ = board.push(b, 2);
        }
        let safe = board.poll(100).unwrap();
        assert!(safe.status.is_safe() && safe.k == 1);
        let mut home = PlantLink::<2>::new();
        let mut heard = Vec::new();
        for f in [c.encode(), c1.encode(), safe.encode()] {
            for &b in f.as_bytes() {
                if let Some(m) = home.push(b) {
                    heard.push(m);
                }
            }
        }
        assert_eq!(heard.len(), 3, "the safe command repeating k = 1 is taken");
        assert_eq!(home.stats(), LinkStats { good: 3, ..LinkStats::default() });
        // Slot 1 % 4 = 1 (watchdog trips) is carried by the safe command: 1 trip; slot 0 (bad
        // frames) was last carried by the command for k = 0, before the bad frame.
        assert_eq!(heard[2].counters(), [0, 1, 0, 0]);
        assert_eq!(heard[1].diagnostics(), &[1.0, 2.0, 3.0, 4.0]);
    }
}
