//! PIL under load (issue 22): under QEMU the board's time is virtual, so `dzlab pil` writes the
//! same trace.csv and metrics.json as `dzlab run`, bytes for bytes, with no safe command applied,
//! while busy processes take the CPU from it, and while the host process itself is stopped and
//! continued (`kill -STOP`/`-CONT`, once for longer than `--timeout-ms`: the board's watchdog
//! trips meanwhile; those trips must be counted, not applied, and the pause is no timeout).
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI has both); without either the
//! test prints why and passes.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
/// Simulated seconds per run: short, as a round trip under load costs tens of ms on 2 cores.
const DURATION: &str = "duration=0.3";
/// Busy processes competing with QEMU and the host.
const BUSY: usize = 4;

/// Busy loops, killed (by their ids) and reaped when dropped, the test failing or not.
struct Busy(Vec<Child>);

impl Busy {
    fn start(n: usize) -> Self {
        Self(
            (0..n)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .stdin(Stdio::null())
                        .spawn()
                        .expect("spawn a busy loop")
                })
                .collect(),
        )
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn temp_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-pil-load-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn dzlab(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args).current_dir(ROOT).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

fn check(child: Child, what: &str) {
    let out = child.wait_with_output().expect("wait for dzlab");
    assert!(out.status.success(), "{what}: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
}

/// Whether `pid` has started a child (QEMU: the link is about to start).
fn has_child(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).is_ok_and(|s| !s.trim().is_empty())
}

fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill").args([sig, &pid.to_string()]).status();
}

/// The host's stops (ms) in the run that is stopped and continued: the last one longer than that
/// run's `--timeout-ms` ([`STOPPED_TIMEOUT_MS`]): a pause of the host is not a silent board.
const STOPS_MS: [u64; 3] = [300, 300, 6000];
const STOPPED_TIMEOUT_MS: &str = "5000";

/// `dzlab pil` of one configuration; with `stop`, the host process is stopped for each of
/// [`STOPS_MS`] while the link runs. Returns pil.json and the stops delivered to the process
/// while it was alive.
fn pil(out: &Path, scenario: &str, set: &[&str], firmware: Option<&Path>, stop: bool) -> (String, usize) {
    let out_s = out.display().to_string();
    let mut args = vec!["pil", scenario, "--no-plots", "--out", &out_s];
    if stop {
        args.extend(["--timeout-ms", STOPPED_TIMEOUT_MS]);
    }
    for s in set {
        args.extend(["--set", s]);
    }
    let fw;
    if let Some(f) = firmware {
        fw = f.display().to_string();
        args.extend(["--firmware", &fw]);
    }
    let mut child = dzlab(&args).spawn().expect("spawn dzlab pil");
    let pid = child.id();
    let mut delivered = 0;
    if stop {
        let start = Instant::now();
        while !has_child(pid)
            && child.try_wait().expect("try_wait").is_none()
            && start.elapsed() < Duration::from_secs(600)
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(300));
        for ms in STOPS_MS {
            if child.try_wait().expect("try_wait").is_some() {
                break;
            }
            signal(pid, "-STOP");
            std::thread::sleep(Duration::from_millis(ms));
            signal(pid, "-CONT");
            delivered += 1;
            std::thread::sleep(Duration::from_millis(500));
        }
    }
    check(child, &format!("dzlab {}", args.join(" ")));
    (std::fs::read_to_string(out.join("pil.json")).expect("pil.json"), delivered)
}

/// The integer value of `"key": N` in pil.json.
fn count(json: &str, key: &str) -> u64 {
    let v: serde_json::Value = serde_json::from_str(json).expect("pil.json parses");
    v[key].as_u64().unwrap_or_else(|| panic!("pil.json has no {key}: {json}"))
}

fn same_bytes(a: &Path, b: &Path, what: &str) {
    for f in ["trace.csv", "metrics.json"] {
        let (x, y) = (std::fs::read(a.join(f)).expect("pil output"), std::fs::read(b.join(f)).expect("run output"));
        assert!(x == y, "{what}: {f} of dzlab pil differs from dzlab run's ({} and {})", a.display(), b.display());
    }
}

#[test]
fn pil_is_dzlab_run_under_load() {
    if !common::pil_tools_present() {
        return;
    }
    let dir = temp_dir();
    // (label, scenario, --set values, runs)
    let f32_set = r#"controller.precision="f32""#;
    let cases: [(&str, &str, Vec<&str>, usize); 4] = [
        ("f64 RASMC", "scenarios/ffsgr_rasmc.toml", vec![DURATION], 3),
        ("f32 RASMC", "scenarios/ffsgr_rasmc.toml", vec![DURATION, f32_set], 1),
        ("f64 PD", "scenarios/ffsgr_pd.toml", vec![DURATION], 1),
        ("f64 SMC", "scenarios/ffsgr_smc.toml", vec![DURATION], 1),
    ];
    let busy = Busy::start(BUSY);
    let t0 = Instant::now();
    for (ci, (label, scenario, set, runs)) in cases.iter().enumerate() {
        let sim = dir.join(format!("sim-{ci}"));
        let sim_s = sim.display().to_string();
        let mut args = vec!["run", scenario, "--no-plots", "--out", &sim_s];
        for s in set {
            args.extend(["--set", s]);
        }
        check(dzlab(&args).spawn().expect("spawn dzlab run"), &format!("dzlab {}", args.join(" ")));
        let mut elf: Option<PathBuf> = None;
        for r in 0..*runs {
            let out = dir.join(format!("pil-{ci}-{r}"));
            let t = Instant::now();
            // The first run builds firmware/ from the resolved scenario as a user's does; the
            // others reuse that ELF (the same scenario), the last of them with the host stopped
            // and continued while the link runs.
            let stop = r > 0 && r + 1 == *runs;
            let (json, delivered) = pil(&out, scenario, set, elf.as_deref(), stop);
            let what = format!("{label}, run {} of {runs}", r + 1);
            same_bytes(&out, &sim, &what);
            let (applied, counted) =
                (count(&json, "safe_commands_applied"), count(&json, "safe_commands_counted_not_applied"));
            println!(
                "{what} with {BUSY} busy processes{}: identical to dzlab run, {} samples, {applied} safe commands applied, {counted} watchdog trips counted (not applied), {:.1} s",
                if stop { format!(" and {delivered} SIGSTOPs of the host ({STOPS_MS:?} ms)") } else { String::new() },
                count(&json, "samples"),
                t.elapsed().as_secs_f64()
            );
            assert_eq!(applied, 0, "{what}: {json}");
            assert_eq!(count(&json, "stale_answers"), 0, "{what}: {json}");
            if delivered == STOPS_MS.len() {
                // The stops came while the link ran (the run lasted past the last one): the
                // board's clock ran on meanwhile and its watchdog tripped.
                assert!(counted > 0, "{what}: the host was stopped for {STOPS_MS:?} ms, no trip counted: {json}");
            }
            if r == 0 && *runs > 1 {
                let copy = dir.join(format!("firmware-{ci}.elf"));
                std::fs::copy(
                    Path::new(ROOT).join("firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware"),
                    &copy,
                )
                .expect("copy the firmware");
                elf = Some(copy);
            }
        }
    }
    drop(busy);
    println!("all PIL runs under load: {:.1} s", t0.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&dir);
}
