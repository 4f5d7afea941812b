//! Sessions (issue 26), on a serial pseudo-terminal in front of QEMU (`-serial pty`): one board,
//! never reset, serves two `dzlab pil --port` runs in a row, and both give the `dzlab run` trace
//! bit for bit — the second run's hello carries a new session id, which resets the board's
//! sequence state and starts its controller afresh (without it every sample of the second run is
//! stale: the unit test `a_new_session_resets_the_sequence_state` in dzlab-wire). The board of
//! the first run starts 0.5 s after the host opened the port (QEMU started paused, `-S`, and let
//! go through its monitor): the host repeats its hello until the board answers, and the board
//! joins the session.
//!
//! QEMU's board runs on virtual time (`-icount shift=0`: its watchdog deadline is 5 ms of
//! instructions, which a slow host on a loaded machine exceeds now and then), so the runs pass
//! `--virtual-time`: a watchdog trip of a slow host is counted, not applied, as `dzlab pil`'s own
//! QEMU runs do. Without it a trip's safe command was applied in one of two CI runs and the
//! trace differed.
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const SCENARIO: &str = "scenarios/ffsgr_rasmc.toml";
const DURATION: &str = "duration=0.3";

fn dzlab(args: &[&str], out: &Path) -> std::process::Output {
    Command::new(BIN)
        .args(args)
        .args(["--set", DURATION, "--no-plots", "--quiet", "--out"])
        .arg(out)
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .output()
        .expect("run dzlab")
}

/// QEMU killed when dropped.
struct Board(Child);

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts QEMU paused on `elf` with UART0 on a new pseudo-terminal and its monitor on `monitor`;
/// returns it with the terminal's path.
fn board(elf: &Path, monitor: &Path) -> (Board, String) {
    let mut child = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an386", "-display", "none", "-nodefaults", "-icount", "shift=0", "-S"])
        .args(["-monitor", &format!("unix:{},server=on,wait=off", monitor.display())])
        .args(["-serial", "pty", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start qemu-system-arm");
    let mut line = String::new();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    out.read_line(&mut line).unwrap();
    // "char device redirected to /dev/pts/N (label serial0)"
    let pts = line.split_whitespace().find(|w| w.starts_with("/dev/")).unwrap_or_else(|| panic!("QEMU said {line:?}"));
    (Board(child), pts.to_string())
}

/// Lets the paused board run `after` from now, through its monitor.
fn start_later(monitor: PathBuf, after: Duration) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let t0 = Instant::now();
        let mut m = loop {
            match UnixStream::connect(&monitor) {
                Ok(m) => break m,
                Err(e) if t0.elapsed() < Duration::from_secs(20) => {
                    let _ = e;
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => panic!("QEMU monitor {}: {e}", monitor.display()),
            }
        };
        std::thread::sleep(after.saturating_sub(t0.elapsed()));
        m.write_all(b"cont\n").unwrap();
        m.flush().unwrap();
        std::thread::sleep(Duration::from_millis(200)); // the monitor reads the line
    })
}

fn pil_json(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("pil.json")).unwrap()).unwrap()
}

#[test]
fn two_runs_on_one_unreset_board_and_a_late_board_join_the_session() {
    if !common::pil_tools_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("dzlab-pil-session-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The firmware of the scenario, built by a short QEMU run of dzlab pil, and the reference.
    let built = dzlab(&["pil", SCENARIO], &dir.join("build"));
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let elf = dir.join("board.elf");
    std::fs::copy(Path::new(ROOT).join("firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware"), &elf).unwrap();
    let reference = dzlab(&["run", SCENARIO], &dir.join("run"));
    assert!(reference.status.success(), "{}", String::from_utf8_lossy(&reference.stderr));
    let want = std::fs::read(dir.join("run/trace.csv")).unwrap();

    let monitor = dir.join("monitor.sock");
    let (_board, pts) = board(&elf, &monitor);
    // Run 1: the board starts 0.5 s after the host has opened the port and sent its first hello.
    let opened = Instant::now();
    let late = start_later(monitor, Duration::from_millis(500));
    let one = dzlab(&["pil", SCENARIO, "--port", &pts, "--virtual-time"], &dir.join("one"));
    late.join().unwrap();
    assert!(one.status.success(), "late board: {}", String::from_utf8_lossy(&one.stderr));
    assert!(opened.elapsed() >= Duration::from_millis(500));
    // Run 2 against the same board, never reset: a new session.
    let two = dzlab(&["pil", SCENARIO, "--port", &pts, "--virtual-time"], &dir.join("two"));
    assert!(two.status.success(), "second run: {}", String::from_utf8_lossy(&two.stderr));
    for run in ["one", "two"] {
        let out = dir.join(run);
        assert!(std::fs::read(out.join("trace.csv")).unwrap() == want, "run {run}: trace differs from dzlab run");
        let j = pil_json(&out);
        println!(
            "run {run}: hellos sent {}, board watchdog trips {}, bad frames {}",
            j["hellos_sent"], j["controller_watchdog_trips"], j["controller_bad_frames"]
        );
        assert_eq!(j["safe_commands_applied"], 0, "run {run}: {j}");
        assert_eq!(j["dropped_commands"], 0, "run {run}: {j}");
    }
    // While the board was stopped the host kept repeating its hello, one per 100 ms (whether the
    // terminal kept those bytes for the board or they were lost, the board answered one of them).
    let hellos = pil_json(&dir.join("one"))["hellos_sent"].as_u64().unwrap();
    assert!(hellos >= 5, "the host stopped repeating its hello to the late board: {hellos}");
    let _ = std::fs::remove_dir_all(&dir);
}
