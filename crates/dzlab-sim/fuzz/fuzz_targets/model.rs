//! Any text as a URDF model and as a DH table: read, turned into the fixed-size chain model and
//! evaluated at rest. No panic; every rejection is one line.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for urdf in [true, false] {
        if let Err(e) = dzlab_sim::inputs::chain_text(&text, urdf) {
            let e = e.to_string();
            assert!(!e.contains('\n') && !e.contains('\r'), "multi-line rejection: {e:?}");
        }
    }
});
