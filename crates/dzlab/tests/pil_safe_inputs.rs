//! Safe inputs on the board (issue 26): under QEMU, sample frames that are well formed (CRC
//! right) but hold NaN, +inf or -1e308 (`dzlab pil --poison`) are refused by the firmware: counted
//! in the counter it reports over the wire (pil.json's `controller_rejected_samples`, equal to the
//! host's own check of the stream), answered with `u = 0` for that sample (the trace's `u` row and
//! board_cost.csv's `refused`), never fed to the controller, and no command frame with a
//! non-finite `u` ever comes back. Before the first poisoned sample the trace is `dzlab run`'s,
//! byte for byte. The f64 firmware and the f32 one (the core's single-precision build).
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use std::path::Path;

mod common;
use common::dzlab_ok as dzlab;

/// Simulated seconds per run (300 samples at 1 kHz).
const DURATION: &str = "duration=0.3";
/// The poisons: (time \[s\], value of `q_1` in the frame), each refused by the board.
const POISON: [(&str, &str); 3] = [("0.1", "nan"), ("0.15", "inf"), ("0.2", "-1e308")];

fn args(cmd: &str, out: &Path, set: &[&str]) -> Vec<String> {
    let mut a: Vec<String> =
        [cmd, "scenarios/ffsgr_rasmc.toml", "--no-plots", "--out", &out.display().to_string()].map(String::from).into();
    for s in set {
        a.extend(["--set".into(), s.to_string()]);
    }
    a
}

fn count(json: &serde_json::Value, key: &str) -> u64 {
    json[key].as_u64().unwrap_or_else(|| panic!("pil.json has no {key}: {json}"))
}

#[test]
fn poisoned_samples_are_refused_counted_and_answered_with_u_0() {
    if !common::pil_tools_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("dzlab-pil-safe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let f32_set = r#"controller.precision="f32""#;
    for (label, set) in [("f64", vec![DURATION]), ("f32", vec![DURATION, f32_set])] {
        let t = std::time::Instant::now();
        let (pil, sim) = (dir.join(format!("pil-{label}")), dir.join(format!("sim-{label}")));
        let mut a = args("pil", &pil, &set);
        for (at, v) in POISON {
            a.extend(["--poison".into(), format!("{at}={v}")]);
        }
        dzlab(&a); // builds the firmware from the resolved scenario, runs it under QEMU
        dzlab(&args("run", &sim, &set));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(pil.join("pil.json")).unwrap()).unwrap();
        // Counted by the board, as the host's check of its own stream says it must.
        assert_eq!(count(&json, "controller_rejected_samples"), POISON.len() as u64, "{label}: {json}");
        assert_eq!(count(&json, "expected_rejected_samples"), POISON.len() as u64, "{label}: {json}");
        assert_eq!(count(&json, "refused_samples_applied"), POISON.len() as u64, "{label}: {json}");
        // No non-finite command ever came back, none was held, nothing else went wrong.
        for key in [
            "nonfinite_commands_received",
            "controller_held_commands",
            "controller_bad_frames",
            "safe_commands_applied",
            "faulted_samples_applied",
            "stale_answers",
        ] {
            assert_eq!(count(&json, key), 0, "{label}: {key}: {json}");
        }
        // Which samples were refused: one per poison, at its time.
        let cost = std::fs::read_to_string(pil.join("board_cost.csv")).unwrap();
        let refused: Vec<usize> = cost
            .lines()
            .filter(|l| l.contains(",refused,"))
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(refused.len(), POISON.len(), "{label}: {cost}");
        for (&k, (at, _)) in refused.iter().zip(POISON) {
            let at: f64 = at.parse().unwrap();
            assert!((k as f64 * 1e-3 - at).abs() < 1.5e-3, "{label}: sample {k} refused for a poison at {at} s");
        }
        // The trace: dzlab run's, byte for byte, before the first refused sample (header row
        // first); u = 0 at each refused sample; the board answers the next one again.
        let (p, s) = (
            std::fs::read_to_string(pil.join("trace.csv")).unwrap(),
            std::fs::read_to_string(sim.join("trace.csv")).unwrap(),
        );
        let (p, s): (Vec<&str>, Vec<&str>) = (p.lines().collect(), s.lines().collect());
        assert_eq!(p.len(), s.len(), "{label}: the poisoned run completed");
        assert_eq!(p[..=refused[0]], s[..=refused[0]], "{label}: rows before sample {}", refused[0]);
        let header: Vec<&str> = p[0].split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
        let (u1, u2) = (col("u_1"), col("u_2"));
        for &k in &refused {
            let row: Vec<&str> = p[k + 1].split(',').collect();
            let next: Vec<&str> = p[k + 2].split(',').collect();
            assert_eq!((row[u1], row[u2]), ("0", "0"), "{label}: sample {k}: {}", p[k + 1]);
            assert_ne!(next[u1], "0", "{label}: sample {} after the refusal: {}", k + 1, p[k + 2]);
        }
        println!(
            "{label}: {} samples, {refused:?} refused (u = 0), counted by the board: {}, no non-finite command, {:.1} s",
            count(&json, "samples"),
            count(&json, "controller_rejected_samples"),
            t.elapsed().as_secs_f64()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
