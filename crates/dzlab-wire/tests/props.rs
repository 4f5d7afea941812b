//! Property tests of the wire protocol: every message round-trips bit for bit, a corrupted frame
//! is never accepted, and no byte stream makes the reader panic.

use dzlab_wire::{
    COUNTER_SLOTS, CommandMsg, ControllerLink, Format, FrameReader, HelloMsg, IdentityMsg, MAX_DIAG, MAX_JOINTS,
    Message, PlantLink, SampleMsg, WireError,
};
use proptest::prelude::*;

fn f64_bits() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn arr<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::collection::vec(f64_bits(), N).prop_map(|v| v.try_into().unwrap())
}

fn sample<const N: usize>() -> impl Strategy<Value = SampleMsg<N>> {
    (
        any::<u32>(),
        any::<u32>(),
        f64_bits(),
        arr::<N>(),
        arr::<N>(),
        arr::<N>(),
        arr::<N>(),
        arr::<N>(),
        proptest::option::of(arr::<N>()),
    )
        .prop_map(|(seq, k, t, q, dq, q_ref, dq_ref, ddq_ref, q_ref_ahead)| SampleMsg {
            seq,
            k,
            t,
            q,
            dq,
            q_ref,
            dq_ref,
            ddq_ref,
            q_ref_ahead,
            format: Format::Full,
        })
}

fn command<const N: usize>() -> impl Strategy<Value = CommandMsg<N>> {
    (any::<[u32; 8]>(), 0u8..6, arr::<N>(), 0..=MAX_DIAG, proptest::collection::vec(f64_bits(), N * MAX_DIAG)).prop_map(
        |(w, status, u, d, diag)| {
            let mut c = CommandMsg::new(w[1], u);
            c.seq = w[0];
            c.bad_frames = w[2];
            c.watchdog_trips = w[3];
            c.cost_command = w[4];
            c.cost_step = w[5];
            c.rejected_samples = w[6];
            c.held_commands = w[7];
            // none, safe (watchdog), safe and refused; each also late
            c.status.0 = [0, 1, 3, 4, 5, 7][status as usize];
            c.n_diag = d as u8;
            c.diag[..N * d].copy_from_slice(&diag[..N * d]);
            c
        },
    )
}

/// Every frame the reader completes from `bytes`.
fn read<const N: usize>(bytes: &[u8]) -> Vec<Result<Message<N>, WireError>> {
    let mut r = FrameReader::new();
    bytes.iter().filter_map(|&b| r.push::<N>(b)).collect()
}

/// Equality of the bits (NaN payloads included).
fn same_sample<const N: usize>(a: &SampleMsg<N>, b: &SampleMsg<N>) -> bool {
    let bits = |s: &SampleMsg<N>| {
        let mut v = vec![s.seq as u64, s.k as u64, s.t.to_bits()];
        for x in [&s.q, &s.dq, &s.q_ref, &s.dq_ref, &s.ddq_ref] {
            v.extend(x.iter().map(|f| f.to_bits()));
        }
        v.push(s.q_ref_ahead.is_some() as u64);
        v.extend(s.q_ref_ahead.iter().flatten().map(|f| f.to_bits()));
        v
    };
    bits(a) == bits(b)
}

fn same_command<const N: usize>(a: &CommandMsg<N>, b: &CommandMsg<N>) -> bool {
    let bits = |c: &CommandMsg<N>| {
        let mut v = vec![
            c.seq,
            c.k,
            c.status.0 as u32,
            c.bad_frames,
            c.watchdog_trips,
            c.cost_command,
            c.cost_step,
            c.rejected_samples,
            c.held_commands,
            c.n_diag as u32,
        ]
        .into_iter()
        .map(u64::from)
        .collect::<Vec<_>>();
        v.extend(c.u.iter().chain(c.diag.iter()).map(|f| f.to_bits()));
        v
    };
    bits(a) == bits(b)
}

/// The bits of every value as the `f32` board sees it (`x as f32`), with the header fields.
fn f32_view_sample<const N: usize>(s: &SampleMsg<N>) -> Vec<u32> {
    let mut v = vec![s.k, (s.t as f32).to_bits(), s.q_ref_ahead.is_some() as u32];
    for x in [&s.q, &s.dq, &s.q_ref, &s.dq_ref, &s.ddq_ref].into_iter().chain(s.q_ref_ahead.as_ref()) {
        v.extend(x.iter().map(|f| (*f as f32).to_bits()));
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Compact frames: what the `f32` board sees of a sample (every value rounded to `f32`) and
    /// of a command (`u`, the diagnostics, the costs up to 65 535, the counter of its slot) is
    /// the same after the round trip, bit for bit.
    #[test]
    fn compact_frames_round_trip_in_f32(mut s in sample::<2>(), mut s7 in sample::<MAX_JOINTS>(), diagnostics in any::<bool>(), mut c in command::<2>()) {
        s.format = Format::Compact { diagnostics };
        match read::<2>(s.encode().as_bytes()).as_slice() {
            [Ok(Message::Sample(d))] => {
                prop_assert_eq!(f32_view_sample(d), f32_view_sample(&s));
                prop_assert_eq!((d.seq, d.format), (s.k, s.format));
            }
            other => prop_assert!(false, "{other:?}"),
        }
        s7.format = Format::Compact { diagnostics };
        match read::<MAX_JOINTS>(s7.encode().as_bytes()).as_slice() {
            [Ok(Message::Sample(d))] => prop_assert_eq!(f32_view_sample(d), f32_view_sample(&s7)),
            other => prop_assert!(false, "{other:?}"),
        }
        c.format = Format::Compact { diagnostics: c.n_diag > 0 };
        match read::<2>(c.encode().as_bytes()).as_slice() {
            [Ok(Message::Command(d))] => {
                let slot = (c.k % COUNTER_SLOTS) as usize;
                prop_assert_eq!((d.k, d.seq, d.status, d.n_diag, d.format), (c.k, c.k, c.status, c.n_diag, c.format));
                prop_assert_eq!((d.cost_command, d.cost_step), (c.cost_command.min(65535), c.cost_step.min(65535)));
                prop_assert_eq!(d.counters()[slot], c.counters()[slot]);
                let f = |m: &CommandMsg<2>| m.u.iter().chain(m.diagnostics()).map(|x| (*x as f32).to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(f(d), f(&c));
            }
            other => prop_assert!(false, "{other:?}"),
        }
    }

    #[test]
    fn samples_round_trip(s2 in sample::<2>(), s7 in sample::<MAX_JOINTS>(), s1 in sample::<1>()) {
        match read::<2>(s2.encode().as_bytes()).as_slice() {
            [Ok(Message::Sample(d))] => prop_assert!(same_sample(d, &s2)),
            other => prop_assert!(false, "{other:?}"),
        }
        match read::<MAX_JOINTS>(s7.encode().as_bytes()).as_slice() {
            [Ok(Message::Sample(d))] => prop_assert!(same_sample(d, &s7)),
            other => prop_assert!(false, "{other:?}"),
        }
        match read::<1>(s1.encode().as_bytes()).as_slice() {
            [Ok(Message::Sample(d))] => prop_assert!(same_sample(d, &s1)),
            other => prop_assert!(false, "{other:?}"),
        }
    }

    #[test]
    fn commands_round_trip(c2 in command::<2>(), c7 in command::<MAX_JOINTS>()) {
        match read::<2>(c2.encode().as_bytes()).as_slice() {
            [Ok(Message::Command(d))] => prop_assert!(same_command(d, &c2)),
            other => prop_assert!(false, "{other:?}"),
        }
        match read::<MAX_JOINTS>(c7.encode().as_bytes()).as_slice() {
            [Ok(Message::Command(d))] => prop_assert!(same_command(d, &c7)),
            other => prop_assert!(false, "{other:?}"),
        }
    }

    /// The handshake's two messages round-trip bit for bit (the floats by their bits).
    #[test]
    fn hello_and_identity_round_trip(seq in any::<u32>(), id in any::<u64>(), session in 1..=u32::MAX, wide in any::<bool>(), d in 0..=MAX_DIAG as u8, period in f64_bits(), limit in f64_bits(), kind in any::<[u8; 8]>()) {
        let h = HelloMsg { seq, identity: id, session };
        prop_assert_eq!(read::<2>(h.encode::<2>().as_bytes()), vec![Ok(Message::Hello(h))]);
        let i = IdentityMsg { seq, identity: id, precision: if wide { 64 } else { 32 }, n_diag: d, period, limit, kind, session };
        match read::<MAX_JOINTS>(i.encode::<MAX_JOINTS>().as_bytes()).as_slice() {
            [Ok(Message::Identity(b))] => {
                prop_assert_eq!((b.seq, b.identity, b.precision, b.n_diag, b.kind, b.session), (i.seq, i.identity, i.precision, i.n_diag, i.kind, i.session));
                prop_assert_eq!((b.period.to_bits(), b.limit.to_bits()), (period.to_bits(), limit.to_bits()));
            }
            other => prop_assert!(false, "{other:?}"),
        }
    }

    /// Any change of one byte of a frame (delimiter included), or of several, is never accepted
    /// as a message; the frame after it is still read unless the delimiter between them was hit.
    #[test]
    fn corrupted_frames_are_rejected(s in sample::<2>(), c in command::<2>(), flips in proptest::collection::vec((any::<usize>(), 1u8..=255), 1..4)) {
        for bytes in [s.encode().as_bytes().to_vec(), c.encode().as_bytes().to_vec()] {
            let mut bad = bytes.clone();
            let mut delimiter_hit = false;
            for &(at, x) in &flips {
                let i = at % bad.len();
                bad[i] ^= x;
                delimiter_hit |= i == bad.len() - 1;
            }
            if bad == bytes {
                continue; // two flips cancelled out
            }
            // A fixed good frame follows.
            let good = SampleMsg::<2> { seq: 1, k: 2, t: 0.5, q: [1.0; 2], dq: [2.0; 2], q_ref: [3.0; 2], dq_ref: [4.0; 2], ddq_ref: [5.0; 2], q_ref_ahead: None, format: Format::Full };
            let mut stream = bad.clone();
            stream.extend_from_slice(good.encode().as_bytes());
            let got = read::<2>(&stream);
            let ok: Vec<_> = got.iter().filter_map(|m| m.as_ref().ok()).collect();
            if delimiter_hit {
                prop_assert!(ok.is_empty(), "accepted {ok:?}");
            } else {
                prop_assert!(got.iter().rev().skip(1).all(|m| m.is_err()), "accepted a corrupted frame: {got:?}");
                prop_assert_eq!(ok.len(), 1);
                prop_assert_eq!(ok[0], &Message::Sample(good));
            }
        }
    }

    /// Arbitrary bytes: no panic, and every frame is either an error or a well-formed message.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000), now in any::<u64>()) {
        let _ = read::<2>(&bytes);
        let _ = read::<MAX_JOINTS>(&bytes);
        let mut ctrl = ControllerLink::<2>::new(3);
        let mut plant = PlantLink::<2>::new();
        for (i, &b) in bytes.iter().enumerate() {
            let t = now.wrapping_add(i as u64);
            let _ = ctrl.push(b, t);
            let _ = ctrl.poll(t);
            let _ = plant.push(b);
        }
        let st = ctrl.stats();
        prop_assert!(st.good + st.bad <= bytes.iter().filter(|&&b| b == 0).count() as u32);
    }
}
