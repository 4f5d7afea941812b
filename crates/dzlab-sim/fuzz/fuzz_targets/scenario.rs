//! Any text as a scenario file of any kind: loaded, validated and built as `dzlab run` does
//! before running. No panic; every rejection is one line.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = dzlab_sim::inputs::scenario_text(&text, &[]) {
        let e = e.to_string();
        assert!(!e.contains('\n') && !e.contains('\r'), "multi-line rejection: {e:?}");
    }
});
