//! `dzlab` on study B: `run` of a stage-1 scenario writes a log that `identify` turns back into the
//! dead-zone parameters (within 5 %, with quantisation and noise); bad logs exit non-zero with a
//! message naming the line and the column; a direction not identified (never excited, its
//! interval too wide, its drive saturated) exits 1 unless `--allow-partial`, which writes the file with it marked; a
//! byte-order mark, quoted fields and `--delimiter ';'` read the same log; a duplicated column
//! name, a wrong delimiter (hinted) and a log shorter than one window are one-line errors. A
//! stage-1 run with a direction not identified (slope 0.5, offsets 45 %: the drive saturates)
//! exits 1 unless `--allow-partial`, and so does `identify` on its log (issue 25). `identify --arm
//! both` writes both arms into one file, which stage 2 runs from.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

fn tmp(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let d = std::env::temp_dir().join(format!("dzlab-teleop-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run dzlab")
}

fn stage1() -> String {
    Path::new(SCENARIOS).join("teleop_stage1.toml").display().to_string()
}

fn value(text: &str, key: &str, nth: usize) -> f64 {
    text.lines()
        .filter(|l| l.starts_with(&format!("{key} =")))
        .nth(nth)
        .unwrap()
        .split('=')
        .nth(1)
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

#[test]
fn identify_recovers_a_dzlab_run_log_and_rejects_bad_logs() {
    let d = tmp("id");
    let run = d.join("run");
    // Analogue encoder noise on top of quantisation: the evidence gate's floor goes up with it,
    // in the run and in the stage-1 file `identify` takes its settings from.
    let o = dzlab(&[
        "run",
        &stage1(),
        "--out",
        run.to_str().unwrap(),
        "--set",
        "sensor.noise_std=0.0002",
        "--set",
        "estimator.min_accel=2",
        "--no-plots",
        // Under this noise a direction's interval may or may not be within 2 % (issue 25: the run
        // then exits 1); the exit codes are tested on a deterministic case below.
        "--allow-partial",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let noisy_stage1 = d.join("stage1_noisy.toml");
    let s1 = std::fs::read_to_string(stage1()).unwrap();
    assert!(s1.contains("\nmin_accel = 0.4 "));
    std::fs::write(&noisy_stage1, s1.replace("\nmin_accel = 0.4 ", "\nmin_accel = 2.0 ")).unwrap();
    let noisy_stage1 = noisy_stage1.to_str().unwrap();
    let log = run.join("trace.csv");
    let out = d.join("params.toml");
    // Under this noise the stop rule (||P|| < 0.05) may or may not hold on every direction (the
    // non-excited case below is the deterministic test of exit 1); --allow-partial writes the
    // estimates either way, marked when a direction did not converge.
    let args = [
        "identify",
        "--log",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--scenario",
        noisy_stage1,
        "--allow-partial",
    ];
    let o = dzlab(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = std::fs::read_to_string(&out).unwrap();
    assert!(!p.contains("not excited"), "{p}");
    // Table 1, master: (m+, h+, m-, h-) per joint.
    let truth = [[0.841, 13.8, 0.842, 15.25], [0.81, 13.1, 0.601, 5.7]];
    for j in 0..2 {
        for (i, k) in ["slope_plus", "offset_plus", "slope_minus", "offset_minus"].iter().enumerate() {
            // [[master]] entries come first, then [[master_confidence]].
            let v = value(&p, k, j);
            assert!(((v - truth[j][i]) / truth[j][i]).abs() <= 0.05, "joint {} {k}: {v}", j + 1);
        }
    }
    // The file loads as stage-2 estimates? (Only the master: stage 2 needs both arms.)
    assert!(p.contains("[[master_confidence]]"));

    let text = std::fs::read_to_string(&log).unwrap();
    let bad = |name: &str, content: &str, extra: &[&str]| -> String {
        let f = d.join(name);
        std::fs::write(&f, content).unwrap();
        let mut args = vec!["identify", "--log", f.to_str().unwrap(), "--out", "/dev/null", "--scenario"];
        let s1 = stage1();
        args.push(&s1);
        args.extend_from_slice(extra);
        let o = dzlab(&args);
        assert!(!o.status.success(), "{name}: should fail");
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(e.trim().lines().count(), 1, "{name}: one line: {e}");
        e
    };
    // Missing column.
    let e = bad("missing.csv", &text, &["--angle", "m_qmeas_1,nope"]);
    assert!(e.contains("line 1 (header)") && e.contains("`nope`"), "{e}");
    // Non-numeric cell on line 5 (the header is line 1), column m_u_2.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let iu2 = header.iter().position(|c| *c == "m_u_2").unwrap();
    let mut cells: Vec<String> = lines[4].split(',').map(String::from).collect();
    cells[iu2] = "abc".into();
    lines[4] = cells.join(",");
    let e = bad("nonnumeric.csv", &(lines.join("\n") + "\n"), &[]);
    assert!(e.contains("line 5, column `m_u_2`") && e.contains("`abc`"), "{e}");
    // Non-monotonic time: swap rows 10 and 11.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines.swap(9, 10);
    let e = bad("time.csv", &(lines.join("\n") + "\n"), &[]);
    assert!(e.contains("line 11, column `t`"), "{e}");

    // A name the header holds twice (issue 25: the first was used silently): both positions.
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let itau = header.iter().position(|c| *c == "m_tau_1").unwrap();
    lines[0] = lines[0].replacen("m_tau_1", "m_u_1", 1);
    let e = bad("duplicate.csv", &(lines.join("\n") + "\n"), &[]);
    let iu1 = header.iter().position(|c| *c == "m_u_1").unwrap();
    let (a, b) = (iu1.min(itau) + 1, iu1.max(itau) + 1);
    assert!(e.contains(&format!("column `m_u_1` appears more than once (columns {a} and {b})")), "{e}");
    // Three rows: too short for one differentiation window (2 x 10 + 1), not "not excited".
    let short: Vec<&str> = text.lines().take(4).collect();
    let e = bad("short.csv", &(short.join("\n") + "\n"), &[]);
    assert!(e.contains("too short (3 rows, needs at least 21"), "{e}");

    // A direction never excited: the time column (never negative) as both commands. An error
    // (exit 1, nothing written) unless --allow-partial, which writes the file marked.
    let w_toml = d.join("w.toml");
    let args = [
        "identify",
        "--log",
        log.to_str().unwrap(),
        "--out",
        w_toml.to_str().unwrap(),
        "--scenario",
        noisy_stage1,
        "--command",
        "t,t",
    ];
    let o = dzlab(&args);
    assert_eq!(o.status.code(), Some(1));
    let w = String::from_utf8_lossy(&o.stderr);
    assert!(w.contains("warning") && w.contains("negative direction was never excited"), "{w}");
    assert!(w.contains("master joint 1 negative: not excited") && !w_toml.exists(), "{w}");
    let o = dzlab(&[&args[..], &["--allow-partial"]].concat());
    assert!(o.status.success());
    assert!(std::fs::read_to_string(&w_toml).unwrap().contains("master joint 1 negative: not excited"));

    // The same log as a spreadsheet writes it gives the same parameters: a UTF-8 byte-order mark
    // and quoted header names (issue 11: "column `time` not found; the header has \u{feff}t,…"),
    // and `;` between fields with `--delimiter ';'`.
    let params = |f: &Path, extra: &[&str]| -> String {
        let o = d.join("same.toml");
        // (the noisy log's master joint 2 does not meet the stop rule: --allow-partial, marked)
        let mut args = vec!["identify", "--log", f.to_str().unwrap(), "--out", o.to_str().unwrap(), "--scenario"];
        args.push(noisy_stage1);
        args.push("--allow-partial");
        args.extend_from_slice(extra);
        let r = dzlab(&args);
        assert!(r.status.success(), "{}: {}", f.display(), String::from_utf8_lossy(&r.stderr));
        std::fs::read_to_string(&o).unwrap().lines().filter(|l| !l.starts_with("source")).collect::<Vec<_>>().join("\n")
    };
    let plain = params(&log, &[]);
    let quote = |l: &str, sep: &str| l.split(',').map(|c| format!("\"{c}\"")).collect::<Vec<_>>().join(sep);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[0] = format!("\u{feff}{}", quote(&lines[0], ","));
    lines[3] = quote(&lines[3], ",");
    let f = d.join("bom_quoted.csv");
    std::fs::write(&f, lines.join("\r\n") + "\r\n").unwrap();
    assert_eq!(params(&f, &[]), plain);
    let semi: Vec<String> = lines.iter().map(|l| l.replace(',', ";")).collect();
    let f = d.join("semicolon.csv");
    std::fs::write(&f, semi.join("\n") + "\n").unwrap();
    assert_eq!(params(&f, &["--delimiter", ";"]), plain);
    // Read with the default delimiter, the `;` file is one column: one line saying what was read.
    let e = bad("semicolon2.csv", &(semi.join("\n") + "\n"), &[]);
    assert!(e.contains("line 1 (header): column `t` not found; the header has t;\"m_q_1\";"), "{e}");
    assert!(e.trim_end().ends_with("the header line looks `;`-delimited (try --delimiter ';')"), "{e}");
    let e = bad("delim.csv", &text, &["--delimiter", ";;"]);
    assert!(e.contains("--delimiter \";;\": allowed one ASCII character"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 25: master joint 1 with slope 0.5 and offsets of 45 % saturates its drive in almost every
/// window beyond the band: `dzlab run` of stage 1 says which directions are not identified and
/// why, exits 1 (outputs written, params.toml marked) unless `--allow-partial`; `dzlab identify` on
/// that log exits 1 and writes nothing unless `--allow-partial`; the built-in stage 1 exits 0.
#[test]
fn stage1_and_identify_exit_1_when_a_direction_is_not_identified() {
    let d = tmp("verdict");
    let weak = [
        "--set",
        "actuator.master[0].slope_plus=0.5",
        "--set",
        "actuator.master[0].offset_plus=45",
        "--set",
        "actuator.master[0].slope_minus=0.5",
        "--set",
        "actuator.master[0].offset_minus=45",
    ];
    let run = d.join("run");
    let s1 = stage1();
    let args = [&["run", &s1, "--out", run.to_str().unwrap(), "--no-plots"][..], &weak[..]].concat();
    let o = dzlab(&args);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("not identified: master joint 1 positive: drive saturated"), "{e}");
    assert!(e.contains("master joint 1 negative: drive saturated") && e.contains("--allow-partial"), "{e}");
    // The other drives are identified and not listed.
    assert!(!e.contains("master joint 2") && !e.contains("slave"), "{e}");
    let params = std::fs::read_to_string(run.join("params.toml")).unwrap();
    assert!(params.contains("unidentified") && params.contains("master joint 1 positive: drive saturated"), "{params}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("positive: identified (95 %"), "{out}");
    let o = dzlab(&[&args[..], &["--allow-partial"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // `identify` on the run's log, with the stage-1 file's settings: the same verdict.
    let log = run.join("trace.csv");
    let out_toml = d.join("params.toml");
    let id = ["identify", "--log", log.to_str().unwrap(), "--out", out_toml.to_str().unwrap(), "--scenario", &s1];
    let o = dzlab(&id);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("master joint 1 positive: drive saturated") && !out_toml.exists(), "{e}");
    let o = dzlab(&[&id[..], &["--allow-partial"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&out_toml).unwrap().contains("master joint 1 positive: drive saturated"));
    // The slave's log of the same run: every direction identified, exit 0.
    let slave = d.join("slave.toml");
    let o = dzlab(&[
        "identify",
        "--log",
        log.to_str().unwrap(),
        "--out",
        slave.to_str().unwrap(),
        "--scenario",
        &s1,
        "--arm",
        "slave",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!std::fs::read_to_string(&slave).unwrap().contains("unidentified"));

    // Both arms in one file: the master's saturated directions (and only they) exit 1, nothing
    // written; --allow-partial writes both arms' keys with the master's directions marked.
    let both = d.join("both.toml");
    let id = [
        "identify",
        "--log",
        log.to_str().unwrap(),
        "--out",
        both.to_str().unwrap(),
        "--scenario",
        &s1,
        "--arm",
        "both",
    ];
    let o = dzlab(&id);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("master joint 1 positive: drive saturated") && !e.contains("slave joint") && !both.exists(),
        "{e}"
    );
    let o = dzlab(&[&id[..], &["--allow-partial"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = std::fs::read_to_string(&both).unwrap();
    assert!(p.contains("[[master]]") && p.contains("[[slave]]"), "{p}");
    assert!(p.contains("master joint 1 negative: drive saturated") && !p.contains("slave joint"), "{p}");

    // The built-in stage 1 (Table 1): every direction identified, exit 0.
    let o = dzlab(&["run", &s1, "--out", d.join("table1").to_str().unwrap(), "--no-plots"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!std::fs::read_to_string(d.join("table1/params.toml")).unwrap().contains("unidentified"));
}

/// The `[[key]]` entries of a parameters file: `(key, field, value)` in file order.
fn entries(text: &str) -> Vec<(String, String, f64)> {
    let mut key = String::new();
    let mut out = Vec::new();
    for l in text.lines() {
        if let Some(k) = l.strip_prefix("[[").and_then(|l| l.strip_suffix("]]")) {
            key = k.to_string();
        } else if let Some((f, v)) = l.split_once(" = ")
            && !key.is_empty()
        {
            out.push((key.clone(), f.to_string(), v.parse().unwrap()));
        }
    }
    out
}

/// Issue 25, "identify writes one arm, stage 2 needs both": `identify --arm both` reads the
/// master's and the slave's columns of one stage-1 log and writes both arms' keys into one file,
/// each arm's entries the same bits as `--arm master` / `--arm slave` give, the estimates those of
/// the run's own RLS (to rounding: the log's text), every direction's verdict printed; stage 2
/// runs from that file (`controller.estimates_file`). A one-arm file is refused by stage 2 with a
/// line naming the missing key and `--arm both`; a missing slave column is one line naming the
/// file and the column, nothing written; `--command` with two names under `--arm both` names the
/// four it needs.
#[test]
fn identify_both_arms_in_one_file_feeds_stage2() {
    let d = tmp("both");
    let run = d.join("s1");
    let s1 = stage1();
    let o = dzlab(&["run", &s1, "--out", run.to_str().unwrap(), "--no-plots"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = run.join("trace.csv");
    let identify = |out: &Path, arm: &str| -> Output {
        dzlab(&[
            "identify",
            "--log",
            log.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--scenario",
            &s1,
            "--arm",
            arm,
        ])
    };
    let both = d.join("both.toml");
    let o = identify(&both, "both");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("  master\n") && stdout.contains("  slave\n"), "{stdout}");
    assert_eq!(stdout.matches("positive: identified (95 %").count(), 4, "{stdout}");
    assert_eq!(stdout.matches("negative: identified (95 %").count(), 4, "{stdout}");
    let text = std::fs::read_to_string(&both).unwrap();
    assert!(!text.contains("unidentified"), "{text}");
    let all = entries(&text);
    for (arm, keys) in [("master", ["master", "master_confidence"]), ("slave", ["slave", "slave_confidence"])] {
        let one = d.join(format!("{arm}.toml"));
        let o = identify(&one, arm);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mine: Vec<_> = all.iter().filter(|e| keys.contains(&e.0.as_str())).cloned().collect();
        assert_eq!(mine.len(), 16, "{text}");
        assert_eq!(mine, entries(&std::fs::read_to_string(&one).unwrap()), "{arm}");
    }
    let online = entries(&std::fs::read_to_string(run.join("params.toml")).unwrap());
    assert_eq!(online.len(), all.len());
    for (a, b) in all.iter().zip(&online) {
        assert_eq!((&a.0, &a.1), (&b.0, &b.1));
        assert!((a.2 - b.2).abs() <= 1e-9 * b.2.abs(), "{a:?} vs the run's {b:?}");
    }

    // Stage 2 from the file (2 s of it), and refusing a one-arm file.
    let t = std::fs::read_to_string(Path::new(SCENARIOS).join("teleop_stage2.toml")).unwrap();
    let (a, b) = (t.find("\n[controller.estimates]\n").unwrap(), t.find("# The paper gives none").unwrap());
    let stage2 = |file: &str| -> PathBuf {
        let p = d.join(format!("stage2_{file}"));
        let text = format!("{}\n{}", &t[..a], &t[b..]).replacen(
            "kind = \"teleop_passivity\"",
            &format!("kind = \"teleop_passivity\"\nestimates_file = \"{file}\""),
            1,
        );
        std::fs::write(&p, text).unwrap();
        p
    };
    let s2 = stage2("both.toml");
    let out2 = d.join("s2");
    let o = dzlab(&["run", s2.to_str().unwrap(), "--out", out2.to_str().unwrap(), "--no-plots", "--set", "duration=2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let resolved = std::fs::read_to_string(out2.join("scenario.resolved.toml")).unwrap();
    assert!(resolved.contains("estimates_file = \"both.toml\""), "{resolved}");
    assert!(std::fs::read_to_string(out2.join("metrics.json")).unwrap().contains("\"termination\": \"completed\""));
    let s2m = stage2("master.toml");
    let o = dzlab(&["run", s2m.to_str().unwrap(), "--out", d.join("s2m").to_str().unwrap(), "--no-plots"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("master.toml (no [[slave]] estimates") && e.contains("--arm both"), "{e}");

    // A log without the slave's s_u_2: one line naming the file and the column; nothing written.
    let missing = d.join("no_slave.csv");
    std::fs::write(&missing, std::fs::read_to_string(&log).unwrap().replacen(",s_u_2,", ",s_u_X,", 1)).unwrap();
    let out = d.join("never.toml");
    let o = dzlab(&["identify", "--log", missing.to_str().unwrap(), "--out", out.to_str().unwrap(), "--arm", "both"]);
    assert!(!o.status.success() && !out.exists());
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains(&format!("{}: line 1 (header): column `s_u_2` not found", missing.display())), "{e}");
    // Two command names under --arm both: the four it reads named.
    let args = ["identify", "--log", log.to_str().unwrap(), "--out", out.to_str().unwrap(), "--arm", "both"];
    let o = dzlab(&[&args[..], &["--command", "m_u_1,m_u_2"]].concat());
    assert!(!o.status.success() && !out.exists());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("2 command columns (m_u_1,m_u_2): allowed 4, the master's joints 1 and 2 then the slave's"),
        "{e}"
    );
    // ... and four, in that order, read the same columns as the defaults.
    let o = dzlab(&[&args[..], &["--command", "m_u_1,m_u_2,s_u_1,s_u_2"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(entries(&std::fs::read_to_string(&out).unwrap()), all);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reproduce_teleop_writes_report_with_claims() {
    let d = tmp("rep");
    let out = d.join("out");
    let o = dzlab(&["reproduce", "teleop", "--out", out.to_str().unwrap(), "--scenarios", SCENARIOS]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(r["claims"].as_array().unwrap().len() >= 10);
    assert!(r["claims"].as_array().unwrap().iter().all(|c| c["holds"].is_boolean()));
    assert!(out.join("poses.svg").exists() && out.join("stage1/params.toml").exists());
    let head = std::fs::read_to_string(out.join("stage1/trace.csv")).unwrap();
    assert!(head.starts_with("t,m_q_1,m_dq_1,m_qref_1,m_u_1,m_tau_1,m_q_2"));
    let _ = std::fs::remove_dir_all(&d);
}
