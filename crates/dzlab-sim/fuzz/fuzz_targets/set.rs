//! Any `--set` assignment on any built-in scenario (the first byte picks the scenario, the rest is
//! `key=value`). No panic; every rejection is one line.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else { return };
    let names = dzlab_sim::inputs::builtin_scenarios();
    let name = names[usize::from(pick) % names.len()];
    let assignment = String::from_utf8_lossy(rest);
    if let Err(e) = dzlab_sim::inputs::builtin_with_set(name, &assignment) {
        let e = e.to_string();
        assert!(!e.contains('\n') && !e.contains('\r'), "multi-line rejection: {e:?}");
    }
});
