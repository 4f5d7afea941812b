//! The session handshake's identity check (issue 26), under QEMU: a firmware built from a scenario
//! that differs from the host's in one parameter (`controller.sliding.kg = [35, 30]` against
//! `[30, 30]`) is refused before the first sample, exit 2, one line saying what differs; a
//! firmware built in f64 against an f32 scenario likewise, naming `controller.precision`. With the
//! ELF at hand (`--firmware`) the line also names the differing parameters from the resolved
//! scenario `build.rs` keeps in flash. The firmware built from the very scenario runs (the
//! handshake passes).
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const DURATION: &str = "duration=0.05";
const KG: &str = "controller.sliding.kg=[35.0, 30.0]";

fn pil(out: &Path, set: &[&str], firmware: Option<&Path>) -> Output {
    let mut c = Command::new(BIN);
    c.args(["pil", "scenarios/ffsgr_rasmc.toml", "--no-plots", "--out"]).arg(out);
    for s in set {
        c.args(["--set", s]);
    }
    if let Some(f) = firmware {
        c.arg("--firmware").arg(f);
    }
    c.current_dir(ROOT).stdin(Stdio::null()).output().expect("run dzlab pil")
}

#[test]
fn a_firmware_of_another_controller_is_refused_before_the_first_sample() {
    if !common::pil_tools_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("dzlab-pil-identity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The firmware of kg = [35, 30], built by dzlab pil from that scenario: the handshake passes.
    let out = pil(&dir.join("kg35"), &[DURATION, KG], None);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json = std::fs::read_to_string(dir.join("kg35/pil.json")).unwrap();
    assert!(json.contains("\"board_identity\""), "{json}");
    let elf = dir.join("kg35.elf");
    std::fs::copy(Path::new(ROOT).join("firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware"), &elf).unwrap();
    // Against the scenario's kg = [30, 30]: refused, exit 2, no sample run.
    // What the line says: from the board's answer, then, as the ELF is at hand (--firmware), the
    // parameters that differ, read from the resolved scenario build.rs keeps in its flash.
    let cases: [(&str, Vec<&str>, [&str; 2]); 2] = [
        (
            "kg = [30, 30]",
            vec![DURATION],
            [
                "refused before the first sample: a controller parameter",
                "the ELF was built from: controller.sliding.kg: firmware [35.0, 30.0], scenario [30.0, 30.0]",
            ],
        ),
        (
            "f32 scenario",
            vec![DURATION, KG, r#"controller.precision="f32""#],
            [
                "refused before the first sample: controller.precision: firmware f64, scenario f32",
                "the ELF was built from: controller.precision: firmware \"f64\", scenario \"f32\"",
            ],
        ),
    ];
    for (label, set, says) in cases {
        let o = dir.join(label.replace([' ', '[', ']', ',', '='], "_"));
        let out = pil(&o, &set, Some(&elf));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{label}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(lines.len(), 1, "{label}: one line: {err}");
        for part in says {
            assert!(lines[0].contains(part), "{label}: no {part:?} in {err}");
        }
        assert!(!o.join("trace.csv").exists(), "{label}: a sample ran");
        println!("{label}: {}", lines[0]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
