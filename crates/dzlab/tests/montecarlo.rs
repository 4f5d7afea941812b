//! `dzlab montecarlo`: reproducible draws (thread count, subsets, key order), the distributions'
//! statistics, every scenario kind, invalid draws as rows, one-line errors.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

fn scenario(name: &str) -> String {
    Path::new(SCENARIOS).join(name).display().to_string()
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-mc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dzlab<S: AsRef<std::ffi::OsStr>>(args: &[S], threads: Option<&str>) -> Output {
    let mut c = Command::new(BIN);
    c.args(args);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("run dzlab")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read json")).expect("parse json")
}

fn rows(out: &Path) -> Vec<Value> {
    json(&out.join("montecarlo.json"))["rows"].as_array().expect("rows").clone()
}

/// The values of `key` over the rows.
fn values(rows: &[Value], key: &str) -> Vec<f64> {
    rows.iter().map(|r| r["values"][key].as_f64().expect("drawn value")).collect()
}

/// Short arm runs (0.2 s of the 1 kHz RASMC scenario).
fn arm_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec!["montecarlo".to_string(), scenario("ffsgr_rasmc.toml"), "--out".into(), out.display().to_string()];
    a.extend(["--set".into(), "duration=0.2".into()]);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Draw i is the same with one thread and with four, when only draws 10..15 run, and when the
/// keys come from the file's `[montecarlo.draws]` table in another order (the file form).
#[test]
fn draws_do_not_depend_on_threads_subsets_or_key_order() {
    let draws = ["--draw", "plant.m2=uniform(1.5,2.5)", "--draw", "actuator[0].dead_zone.d_plus=normal(13,1,11,15)"];
    let one = temp("one");
    let mut a = arm_args(&one, &["--draws", "24", "--seed", "42"]);
    a.extend(draws.map(String::from));
    ok(&dzlab(&a, Some("1")));
    let four = temp("four");
    let mut a = arm_args(&four, &["--draws", "24", "--seed", "42"]);
    a.extend(draws.map(String::from));
    ok(&dzlab(&a, Some("4")));
    let csv1 = std::fs::read_to_string(one.join("montecarlo.csv")).unwrap();
    assert_eq!(csv1, std::fs::read_to_string(four.join("montecarlo.csv")).unwrap());
    assert_eq!(json(&one.join("summary.json")), json(&four.join("summary.json")));
    assert_eq!(csv1.lines().count(), 25);
    assert!(csv1.starts_with("draw,plant.m2,actuator[0].dead_zone.d_plus,termination,convergence_time_s_1,"));

    let sub = temp("sub");
    let mut a = arm_args(&sub, &["--draws", "5", "--start", "10", "--seed", "42"]);
    a.extend(draws.map(String::from));
    ok(&dzlab(&a, None));
    let full = rows(&one);
    let part = rows(&sub);
    assert_eq!(part.len(), 5);
    for r in &part {
        let i = r["draw"].as_u64().unwrap() as usize;
        assert!((10..15).contains(&i));
        assert_eq!(r, &full[i], "draw {i}");
    }

    // The same distributions from the file, keys in the other order: the same values per key.
    let text = std::fs::read_to_string(scenario("ffsgr_rasmc.toml")).unwrap()
        + "\n[montecarlo.draws]\n\"actuator[0].dead_zone.d_plus\" = \"normal(13, 1, 11, 15)\"\n\
           \"plant.m2\" = { dist = \"uniform\", a = 1.5, b = 2.5 }\n";
    let dir = temp("file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("mc.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    ok(&dzlab(
        &[
            "montecarlo",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--set",
            "duration=0.2",
            "--draws",
            "24",
            "--seed",
            "42",
        ],
        None,
    ));
    let from_file = rows(&out);
    for key in ["plant.m2", "actuator[0].dead_zone.d_plus"] {
        assert_eq!(values(&from_file, key), values(&full, key), "{key}");
    }
    for (a, b) in from_file.iter().zip(&full) {
        assert_eq!(a["metrics"], b["metrics"]);
    }
    // Truncated normal draws stay inside [11, 15].
    assert!(values(&full, "actuator[0].dead_zone.d_plus").iter().all(|x| (11.0..=15.0).contains(x)));

    // `dzlab run` ignores the [montecarlo] table: the same run as the file without it.
    let with = dir.join("run_with");
    ok(&dzlab(
        &["run", file.to_str().unwrap(), "--out", with.to_str().unwrap(), "--no-plots", "--set", "duration=0.2"],
        None,
    ));
    let without = dir.join("run_without");
    ok(&dzlab(
        &[
            "run",
            &scenario("ffsgr_rasmc.toml"),
            "--out",
            without.to_str().unwrap(),
            "--no-plots",
            "--set",
            "duration=0.2",
        ],
        None,
    ));
    assert_eq!(json(&with.join("metrics.json")), json(&without.join("metrics.json")));
}

/// Four draws at a time through the batched loop (the default) give the same files, byte for
/// byte, as every draw on its own (`--no-batch`): 10 draws (groups of 4, 4 and a remainder of 2
/// run singly), over the dead zones, slopes and payload, one draw diverging, one thread and two.
#[test]
fn batched_draws_equal_single_draws_byte_for_byte() {
    let draws = [
        "--draw",
        "plant.m2=uniform(1.4,2.6)",
        "--draw",
        "actuator[0].dead_zone.d_plus=uniform(9.1,16.9)",
        "--draw",
        "actuator[1].dead_zone.d_minus=uniform(-19.5,-10.5)",
        "--draw",
        "actuator[0].dead_zone.slope_plus=uniform(0.7,1.3)",
        "--draw",
        "limits.max_abs_q=uniform(0.3,4)",
    ];
    let run = |tag: &str, extra: &[&str], threads: &str| {
        let out = temp(tag);
        let mut a = arm_args(&out, &["--draws", "10", "--seed", "7", "--set", "duration=1.5"]);
        a.extend(draws.map(String::from));
        a.extend(extra.iter().map(|s| s.to_string()));
        ok(&dzlab(&a, Some(threads)));
        out
    };
    let single = run("nobatch", &["--no-batch"], "2");
    let files = ["montecarlo.csv", "montecarlo.json", "summary.json"];
    let csv = std::fs::read_to_string(single.join("montecarlo.csv")).unwrap();
    assert!(csv.contains(",diverged,"), "one draw should stop early (limits.max_abs_q): {csv}");
    assert!(csv.contains(",completed,"), "{csv}");
    for (tag, threads) in [("batch1", "1"), ("batch2", "2")] {
        let batched = run(tag, &[], threads);
        for f in files {
            assert_eq!(
                std::fs::read(single.join(f)).unwrap(),
                std::fs::read(batched.join(f)).unwrap(),
                "{f} differs with batching ({threads} threads)"
            );
        }
    }
}

/// 400 draws: uniform(1.5, 2.5) lies in [1.5, 2.5) with mean 2 and the uniform CDF, normal(1, 0.05)
/// has mean 1 and standard deviation 0.05. Tolerances: the mean of 400 uniform draws has standard
/// error (1/sqrt 12)/20 = 0.0144, allowed 4 of them (0.058; a false alarm has probability 6e-5); the
/// Kolmogorov–Smirnov distance to the uniform CDF must stay below the 1 % critical value
/// 1.628/sqrt(400) = 0.0814; the normal's mean has standard error 0.0025 (allowed 0.01) and its
/// sample standard deviation about 0.05/sqrt(800) = 0.0018 (allowed 0.0071). The draws are seeded,
/// so the test is deterministic; the tolerances say that the seed was not picked.
#[test]
fn four_hundred_draws_follow_their_distributions() {
    let out = temp("stats");
    let a = arm_args(
        &out,
        &[
            "--set",
            "duration=0.01",
            "--draws",
            "400",
            "--seed",
            "7",
            "--draw",
            "plant.m2=uniform(1.5, 2.5)",
            "--draw",
            "plant.l2=normal(1.0, 0.05)",
        ],
    );
    ok(&dzlab(&a, None));
    let r = rows(&out);
    assert_eq!(r.len(), 400);
    let mut u = values(&r, "plant.m2");
    assert!(u.iter().all(|x| (1.5..2.5).contains(x)));
    let mean = u.iter().sum::<f64>() / 400.0;
    assert!((mean - 2.0).abs() < 4.0 * (1.0 / 12f64.sqrt()) / 20.0, "mean {mean}");
    u.sort_by(f64::total_cmp);
    let d = u
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let f = x - 1.5;
            (f - i as f64 / 400.0).abs().max(((i + 1) as f64 / 400.0 - f).abs())
        })
        .fold(0.0, f64::max);
    assert!(d < 1.628 / 20.0, "KS distance {d}");
    let n = values(&r, "plant.l2");
    let mean = n.iter().sum::<f64>() / 400.0;
    let std = (n.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 399.0).sqrt();
    assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
    assert!((std - 0.05).abs() < 4.0 * 0.05 / 800f64.sqrt(), "std {std}");
    // summary.json: the drawn values' statistics, the rates with Wilson intervals, per joint
    // convergence (an arm scenario).
    let s = json(&out.join("summary.json"));
    assert!((s["drawn"]["plant.m2"]["mean"].as_f64().unwrap() - u.iter().sum::<f64>() / 400.0).abs() < 1e-12);
    assert_eq!(s["drawn"]["plant.m2"]["min"].as_f64().unwrap(), u[0]);
    assert_eq!(s["drawn"]["plant.m2"]["max"].as_f64().unwrap(), u[399]);
    assert_eq!(s["rates"]["completion"]["of"], 400);
    let ci = s["rates"]["completion"]["ci95"].as_array().unwrap();
    let rate = s["rates"]["completion"]["rate"].as_f64().unwrap();
    assert!(ci[0].as_f64().unwrap() <= rate && rate <= ci[1].as_f64().unwrap());
    assert!(s["convergence"]["joint_1"]["ci95"].is_array());
    let m = &s["metrics"]["rms_error_1"];
    for q in ["min", "p05", "p25", "p50", "p75", "p95", "max", "mean", "std"] {
        assert!(m[q].is_number(), "{q}: {m}");
    }
    assert!(m["p05"].as_f64() <= m["p50"].as_f64() && m["p50"].as_f64() <= m["p95"].as_f64());
}

/// Teleoperation (stage 2) and actor–critic files: their own summary columns; convergence rates
/// only for the kinds with SPEC metrics.
#[test]
fn teleop_and_actor_critic_files_work() {
    let out = temp("teleop");
    ok(&dzlab(
        &[
            "montecarlo",
            &scenario("teleop_stage2.toml"),
            "--out",
            out.to_str().unwrap(),
            "--set",
            "duration=0.5",
            "--draws",
            "4",
            "--seed",
            "1",
            "--draw",
            "plant.m2=normal(0.25, 0.02, 0.2, 0.3)",
            "--draw",
            "actuator.master[1].offset_plus=uniform(12, 14)",
        ],
        None,
    ));
    let csv = std::fs::read_to_string(out.join("montecarlo.csv")).unwrap();
    assert!(csv.starts_with("draw,plant.m2,actuator.master[1].offset_plus,termination,sync_max_deg_1,"), "{csv}");
    let r = rows(&out);
    assert_eq!(r.len(), 4);
    assert!(r.iter().all(|r| r["termination"] == "completed" && r["metrics"]["sync_error"].is_object()));
    let s = json(&out.join("summary.json"));
    assert!(s["metrics"]["sync_rms_deg_1"]["p50"].is_number());
    assert!(s.get("convergence").is_none());

    let out = temp("ac");
    ok(&dzlab(
        &[
            "montecarlo",
            &scenario("ac_pd_small.toml"),
            "--out",
            out.to_str().unwrap(),
            "--set",
            "duration=0.5",
            "--draws",
            "4",
            "--seed",
            "1",
            "--draw",
            "plant.m2=lognormal(0, 0.1)",
            "--traces",
        ],
        None,
    ));
    let r = rows(&out);
    assert!(r.iter().all(|r| r["termination"] == "completed" && r["metrics"]["joints"].is_array()));
    let s = json(&out.join("summary.json"));
    assert!(s["convergence"]["joint_2"]["rate"].is_number());
    assert!(out.join("draw_000003").join("trace.csv").is_file());
}

/// A draw the scenario rejects (a negative mass) is a row with termination `invalid` and the
/// loader's message; the others run; the invalid rate counts them.
#[test]
fn invalid_draws_are_rows_not_fatal() {
    let out = temp("invalid");
    let a = arm_args(&out, &["--draws", "40", "--seed", "3", "--draw", "plant.m2=normal(0.2, 0.3)"]);
    ok(&dzlab(&a, None));
    let r = rows(&out);
    let bad: Vec<&Value> = r.iter().filter(|r| r["termination"] == "invalid").collect();
    assert!(!bad.is_empty() && bad.len() < 40, "{} invalid", bad.len());
    for b in &bad {
        assert!(b["values"]["plant.m2"].as_f64().unwrap() <= 0.0);
        let e = b["error"].as_str().unwrap();
        assert!(e.contains("plant.m2") && !e.contains('\n'), "{e}");
    }
    let s = json(&out.join("summary.json"));
    assert_eq!(s["rates"]["invalid"]["count"], bad.len());
    assert_eq!(s["rates"]["completion"]["of"], 40 - bad.len());
}

fn one_line_error(args: &[&str], want: &str) {
    let o = dzlab(args, None);
    assert_eq!(o.status.code(), Some(2), "{args:?}");
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains(want), "want `{want}` in {e}");
}

/// Bad distributions stop the study before it runs, in one line naming the file or the
/// `--draw`, the field and the allowed range.
#[test]
fn bad_distributions_are_one_line_errors() {
    let out = temp("bad");
    let o = out.to_str().unwrap();
    let sc = scenario("ffsgr_rasmc.toml");
    let base = ["montecarlo", sc.as_str(), "--out", o, "--draws", "2", "--seed", "0", "--draw"];
    let with = |d: &'static str| {
        let mut a = base.to_vec();
        a.push(d);
        a
    };
    one_line_error(&with("plant.m2=normal(2, -1)"), "--draw plant.m2=normal(2, -1): sigma = -1: allowed > 0");
    one_line_error(&with("plant.m2=uniform(3, 1)"), "b = 1: allowed > a = 3");
    one_line_error(
        &with("plant.m2=gauss(1, 2)"),
        "unknown distribution `gauss`: allowed uniform(a, b), normal(mu, sigma[, lo, hi]), lognormal",
    );
    one_line_error(&with("plant.m2=normal(2, 1, 50, 60)"), "truncate = [50, 60]: holds");
    one_line_error(&with("plant.mass=uniform(1, 2)"), "montecarlo key `plant.mass`: allowed the path of a number");
    one_line_error(&with("plant.kind=uniform(1, 2)"), "montecarlo key `plant.kind`");
    one_line_error(&base[..8], "no distributions");

    let dir = temp("badfile");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(&sc).unwrap();
    let file = dir.join("bad.toml");
    let f = file.to_str().unwrap();
    let args = ["montecarlo", f, "--out", o, "--draws", "2", "--seed", "0"];
    std::fs::write(&file, text.clone() + "\n[montecarlo.draws]\n\"plant.m2\" = \"lognormal(0, 0)\"\n").unwrap();
    one_line_error(&args, &format!("{f}: `montecarlo.draws.\"plant.m2\"`: sigma = 0: allowed > 0"));
    std::fs::write(&file, text.clone() + "\n[montecarlo]\nsamples = 3\n").unwrap();
    one_line_error(&args, &format!("{f}: `montecarlo.samples`: unknown key; allowed draws"));
    std::fs::write(&file, text + "\n[montecarlo.draws]\n\"plant.m2\" = { dist = \"normal\", mu = 2, sd = 1 }\n")
        .unwrap();
    one_line_error(
        &args,
        &format!("{f}: `montecarlo.draws.\"plant.m2\"`: unknown field `sd`, expected one of `mu`, `sigma`, `truncate`"),
    );
    // A syntax error keeps its position, [montecarlo] table or not.
    std::fs::write(&file, "name = \"x\"\n[montecarlo.draws]\n\"plant.m2\" = \"uniform(1, 2)\"\nduration = \n").unwrap();
    one_line_error(&args, &format!("{f}:4:"));
    // A schema error after the table's lines are blanked still names the right line.
    std::fs::write(&file, "[montecarlo.draws]\n\"plant.m2\" = \"uniform(1, 2)\"\n[timing]\nbogus = 1\n").unwrap();
    one_line_error(&args, &format!("{f}:4:"));
}

/// The batched path is taken (not silently skipped) for four draws of study A's RASMC file, and
/// each of its runs equals `execute_streamed`'s (what `--no-batch` runs): termination and metrics.
/// A group that cannot share the loop (here a PD draw) is `None`, and the caller runs it singly.
#[test]
fn four_rasmc_draws_share_the_batched_loop() {
    use dzlab::StreamOptions;
    let path = PathBuf::from(scenario("ffsgr_rasmc.toml"));
    let file = path.display().to_string();
    let load = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        dzlab_sim::Scenario::load(&path, &sets).expect("valid scenario")
    };
    let draws = [
        load(&["duration=1.0"]),
        load(&["duration=1.0", "plant.m2=2.5", "actuator[0].dead_zone.d_plus=9.5"]),
        load(&["duration=1.0", "actuator[1].dead_zone.slope_minus=0.75"]),
        load(&["duration=1.0", "limits.max_abs_q=0.4"]),
    ];
    let batched = dzlab::execute_batch([&draws[0], &draws[1], &draws[2], &draws[3]], &file)
        .expect("valid")
        .expect("four RASMC draws share the batched loop");
    let opts = StreamOptions { max_output_gb: None, plot_rows: false, progress: false };
    for (sc, b) in draws.iter().zip(&batched) {
        let single = dzlab::execute_streamed(sc.clone(), &file, None, &opts).expect("runs");
        assert_eq!(b.output.termination, single.output.termination);
        assert_eq!(serde_json::to_value(&b.metrics).unwrap(), serde_json::to_value(&single.metrics).unwrap());
    }
    assert_eq!(batched[3].output.termination.kind(), "diverged");
    let pd = dzlab_sim::Scenario::load(&PathBuf::from(scenario("ffsgr_pd.toml")), &[]).expect("valid");
    assert!(dzlab::execute_batch([&draws[0], &draws[1], &draws[2], &pd], &file).expect("valid").is_none());
}
