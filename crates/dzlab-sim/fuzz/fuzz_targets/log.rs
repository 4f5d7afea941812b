//! Any text as a `dzlab identify` log (columns t, u1, u2, q1, q2), with `,` and with `;` between
//! fields: parsed and identified with the built-in stage-1 settings. No panic; every rejection is
//! one line.
#![no_main]

use dzlab_sim::teleop::identify::IdentifySettings;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

static SETTINGS: OnceLock<IdentifySettings> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let settings = SETTINGS.get_or_init(dzlab_sim::inputs::stage1_settings);
    let text = String::from_utf8_lossy(data);
    for delimiter in [b',', b';'] {
        if let Err(e) = dzlab_sim::inputs::log_text(&text, delimiter, settings) {
            let e = e.to_string();
            assert!(!e.contains('\n') && !e.contains('\r'), "multi-line rejection: {e:?}");
        }
    }
});
