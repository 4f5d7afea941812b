//! Helpers shared by the PIL integration tests (`pil_load.rs`, `pil_identity.rs`,
//! `pil_safe_inputs.rs`, `pil_servo.rs`, `pil_session.rs`): whether QEMU and the Cortex-M target
//! are there to run them, and a `dzlab` run that must succeed.
//!
//! Each test file includes it with `mod common;` and compiles its own copy, so an item one of
//! them does not use would warn there (the Rust book's `tests/common` pattern).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The repository root.
pub const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// The `dzlab` binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_dzlab");

/// Runs `dzlab ARGS` in the repository root (stdin closed) and fails, with its status and
/// stderr, unless it succeeds.
pub fn dzlab_ok<S: AsRef<str>>(args: &[S]) {
    let args: Vec<&str> = args.iter().map(AsRef::as_ref).collect();
    let run = Command::new(BIN)
        .args(&args)
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .expect("run dzlab");
    assert!(run.status.success(), "dzlab {}: {}\n{}", args.join(" "), run.status, String::from_utf8_lossy(&run.stderr));
}

/// Why a PIL test cannot run here, if it cannot: `qemu-system-arm` missing, or the
/// `thumbv7em-none-eabihf` target missing from the toolchain that builds `firmware/`.
pub fn missing_tools() -> Option<String> {
    let qemu = Command::new("qemu-system-arm").arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
    if !qemu.is_ok_and(|s| s.success()) {
        return Some("qemu-system-arm is not installed (apt-get install qemu-system-arm)".into());
    }
    // The sysroot of the toolchain that builds firmware/ (its own folder, so its overrides count).
    let sysroot =
        Command::new("rustc").args(["--print", "sysroot"]).current_dir(Path::new(ROOT).join("firmware")).output();
    let Ok(out) = sysroot else { return Some("rustc not found".into()) };
    let lib = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("lib/rustlib/thumbv7em-none-eabihf");
    if !lib.is_dir() {
        return Some(
            "the thumbv7em-none-eabihf target is not installed (rustup target add thumbv7em-none-eabihf)".into(),
        );
    }
    None
}

/// `true` when the PIL tools are installed. Otherwise prints `skipped: WHY` and returns `false`,
/// unless `DZLAB_PIL_REQUIRED` is set: CI runs these tests again in its PIL section, where the tools
/// are installed and a skip would hide a failure, so there a missing tool fails the test.
pub fn pil_tools_present() -> bool {
    match missing_tools() {
        None => true,
        Some(why) => {
            assert!(std::env::var_os("DZLAB_PIL_REQUIRED").is_none(), "DZLAB_PIL_REQUIRED is set but {why}");
            println!("skipped: {why}");
            false
        }
    }
}
