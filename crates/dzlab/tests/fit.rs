//! `dzlab fit`: a short fit of two real XL-330 logs writes scenario.toml, fit.json (with the
//! held-out MAE of `--validate`) and the manifest; `dzlab replay` of the written scenario gives
//! the MAE fit.json reports; a rerun is the same bytes (fit.json but its `timing`); a bad `[fit]`
//! table is one line naming file and field, and nothing is written.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const LOGS: [&str; 2] =
    ["data/xl330-pendulum/2026-01-15_10h28m24.json", "data/xl330-pendulum/2026-01-15_10h29m54.json"];
const HELD_OUT: &str = "data/xl330-pendulum/2026-01-15_10h28m32.json";

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-fit-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped M6 fit scenario, shortened to a few generations.
fn short_scenario(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/fit/xl330_m6_vi.toml")).unwrap();
    let text = text
        .replace("generations = 600", "generations = 10")
        .replace("leave_one_out_generations = 40", "leave_one_out_generations = 2");
    assert!(text.contains("generations = 10\n") && text.contains("leave_one_out_generations = 2\n"));
    let p = dir.join("short.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn fit(scenario: &Path, out: &Path) -> Output {
    Command::new(BIN)
        .arg("fit")
        .args(LOGS)
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(["--validate", HELD_OUT])
        .current_dir(ROOT)
        .output()
        .expect("run dzlab")
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn fit_writes_a_replayable_scenario_and_is_the_same_bytes_on_rerun() {
    let dir = tmp("ok");
    let sc = short_scenario(&dir);
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = fit(&sc, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["scenario.toml", "fit.json", "manifest.json", "report.html"] {
        assert!(a.join(f).is_file(), "{f}");
    }
    // report.html: one overlay per log, train and held out, each inlined, and the per-log table.
    let page = std::fs::read_to_string(a.join("report.html")).unwrap();
    for f in ["train_2026-01-15_10h28m24.svg", "train_2026-01-15_10h29m54.svg", "validation_2026-01-15_10h28m32.svg"] {
        assert!(a.join(f).is_file(), "{f}");
        assert!(page.contains(&format!("data-src=\"{f}\"")), "{f} not in report.html");
    }
    assert!(page.contains(r#"<table class="fit-logs">"#) && page.contains(r#"<table class="fit-params">"#));
    assert_eq!(std::fs::read(a.join("scenario.toml")).unwrap(), std::fs::read(b.join("scenario.toml")).unwrap());
    let (mut ja, mut jb) = (json(&a.join("fit.json")), json(&b.join("fit.json")));
    assert!(ja["timing"]["fit_s"].as_f64().unwrap() > 0.0);
    ja.as_object_mut().unwrap().remove("timing");
    jb.as_object_mut().unwrap().remove("timing");
    assert_eq!(ja, jb);
    // The written scenario has no [fit] table and replays each log to fit.json's MAE, exactly.
    let text = std::fs::read_to_string(a.join("scenario.toml")).unwrap();
    assert!(!text.contains("[fit"), "{text}");
    let mut logs: Vec<(String, f64)> = ja["logs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| (l["log"].as_str().unwrap().to_string(), l["mae_rad"].as_f64().unwrap()))
        .collect();
    assert_eq!(logs.len(), 2);
    let v = &ja["validation"]["logs"][0];
    logs.push((v["log"].as_str().unwrap().to_string(), v["mae_rad"].as_f64().unwrap()));
    assert_eq!(ja["validation"]["mean_mae_rad"], v["mae_rad"]);
    for (i, (log, mae)) in logs.iter().enumerate() {
        let out = dir.join(format!("replay{i}"));
        let o = Command::new(BIN)
            .args(["replay", log, "--scenario"])
            .arg(a.join("scenario.toml"))
            .arg("--out")
            .arg(&out)
            .current_dir(ROOT)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(json(&out.join("replay.json"))["mae_rad"].as_f64().unwrap(), *mae, "{log}");
    }
    // Fitting lowered the objective; every parameter stayed in its bounds.
    assert!(ja["mean_mae_rad"].as_f64().unwrap() < ja["start_mean_mae_rad"].as_f64().unwrap());
    for p in ja["parameters"].as_array().unwrap() {
        let (lo, hi, x) = (p["lower"].as_f64().unwrap(), p["upper"].as_f64().unwrap(), p["value"].as_f64().unwrap());
        assert!((lo..=hi).contains(&x), "{p}");
        assert!(p["loo_std"].as_f64().unwrap() >= 0.0, "{p}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_fit_table_is_one_line_naming_file_and_field_and_writes_nothing() {
    let dir = tmp("bad");
    let good = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/fit/xl330_m1.toml")).unwrap();
    for (from, to, want) in [
        (
            r#""motor.R" = [2.0, 5.0]"#,
            r#""motor.R" = [-1.0, 5.0]"#,
            "[fit] `free.\"motor.R\"`: [-1, 5]: both bounds must be > 0",
        ),
        ("seed = 1\n", "", "missing field `seed`"),
    ] {
        let p = dir.join("bad.toml");
        std::fs::write(&p, good.replace(from, to)).unwrap();
        let out = dir.join("out");
        let o = fit(&p, &out);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        let line = err.trim_end();
        assert!(!line.contains('\n'), "{err}");
        assert!(line.contains(&p.display().to_string()) && line.contains(want), "{err}");
        assert!(!out.exists(), "nothing written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
