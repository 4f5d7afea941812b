//! Any byte stream into both ends of a link: no panic, and every message accepted re-encodes to
//! a frame that decodes to the same bits.
#![no_main]

use dzlab_wire::{ControllerLink, FrameReader, Message, PlantLink};
use libfuzzer_sys::fuzz_target;

fn check<const N: usize>(data: &[u8]) {
    let mut reader = FrameReader::new();
    for &b in data {
        if let Some(Ok(m)) = reader.push::<N>(b) {
            let frame = match &m {
                Message::Sample(s) => s.encode(),
                Message::Command(c) => c.encode(),
                Message::Hello(h) => h.encode::<N>(),
                Message::Identity(i) => i.encode::<N>(),
            };
            let mut again = FrameReader::new();
            let back = frame.as_bytes().iter().filter_map(|&b| again.push::<N>(b)).next();
            let same = match (&m, back) {
                (Message::Sample(a), Some(Ok(Message::Sample(b)))) => a.encode().as_bytes() == b.encode().as_bytes(),
                (Message::Command(a), Some(Ok(Message::Command(b)))) => a.encode().as_bytes() == b.encode().as_bytes(),
                (Message::Hello(a), Some(Ok(Message::Hello(b)))) => a == &b,
                (Message::Identity(a), Some(Ok(Message::Identity(b)))) => {
                    a.encode::<N>().as_bytes() == b.encode::<N>().as_bytes()
                }
                _ => false,
            };
            assert!(same, "{m:?} does not round-trip");
        }
    }
    let mut ctrl = ControllerLink::<N>::new(7);
    let mut plant = PlantLink::<N>::new();
    for (i, &b) in data.iter().enumerate() {
        let _ = ctrl.push(b, i as u64);
        let _ = ctrl.poll(i as u64);
        let _ = plant.push(b);
    }
}

fuzz_target!(|data: &[u8]| {
    check::<1>(data);
    check::<2>(data);
    check::<7>(data);
});
