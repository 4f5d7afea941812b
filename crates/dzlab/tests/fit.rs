//! `dzlab fit`: a short fit of two real XL-330 logs writes scenario.toml, fit.json (with the
//! held-out MAE of `--validate`) and the manifest; `dzlab replay` of the written scenario gives
//! the MAE fit.json reports; a rerun is the same bytes (fit.json but its `timing`); a bad `[fit]`
//! table is one line naming file and field, and nothing is written. With several `--scenario`:
//! each kind in DIR/STEM/ as its own fit, and kinds.json and report.html side by side.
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

/// A shipped fit scenario shortened to a few generations, written as `dir/STEM.toml`.
fn short_copy(dir: &Path, shipped: &str, stem: &str) -> PathBuf {
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/fit/{shipped}")).unwrap();
    let mut n = 0;
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("generations = ") {
                n += 1;
                "generations = 8".to_string()
            } else if l.starts_with("leave_one_out_generations = ") {
                n += 1;
                "leave_one_out_generations = 2".to_string()
            } else {
                l.to_string()
            }
        })
        .map(|l| l + "\n")
        .collect();
    assert_eq!(n, 2, "{shipped}: both generation counts shortened");
    let p = dir.join(format!("{stem}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn fit_kinds(scenarios: &[&Path], out: &Path) -> Output {
    let mut c = Command::new(BIN);
    c.arg("fit").args(LOGS);
    for s in scenarios {
        c.arg("--scenario").arg(s);
    }
    c.arg("--out").arg(out).args(["--validate", HELD_OUT]).current_dir(ROOT).output().expect("run dzlab")
}

fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().unwrap().remove("timing");
    v
}

/// Several `--scenario`: each kind's outputs in DIR/STEM/ (the same as its own single fit), and
/// DIR/kinds.json and DIR/report.html with the kinds side by side.
#[test]
fn several_kinds_fit_side_by_side_each_in_its_own_folder() {
    let dir = tmp("kinds");
    let m1 = short_copy(&dir, "xl330_m1.toml", "m1");
    let m6 = short_copy(&dir, "xl330_m6_vi.toml", "m6_vi");
    let out = dir.join("kinds");
    let o = fit_kinds(&[&m1, &m6], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Each kind's folder holds what a single fit writes; the top holds no fit.json of its own.
    assert!(!out.join("fit.json").exists() && !out.join("scenario.toml").exists());
    let kinds = json(&out.join("kinds.json"));
    let best = kinds["best_validation"].as_str().unwrap().to_string();
    let mut lowest = (f64::INFINITY, String::new());
    for (k, sc) in [("m1", &m1), ("m6_vi", &m6)] {
        let sub = out.join(k);
        for f in [
            "scenario.toml",
            "fit.json",
            "report.html",
            "train_2026-01-15_10h28m24.svg",
            "validation_2026-01-15_10h28m32.svg",
        ] {
            assert!(sub.join(f).is_file(), "{k}/{f}");
        }
        let single = dir.join(format!("single_{k}"));
        let o = fit(sc, &single);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            std::fs::read(sub.join("scenario.toml")).unwrap(),
            std::fs::read(single.join("scenario.toml")).unwrap()
        );
        let fj = without_timing(json(&sub.join("fit.json")));
        assert_eq!(fj, without_timing(json(&single.join("fit.json"))), "{k}: fit.json as its own fit's");
        // kinds.json's row is that fit.json's figures.
        let row = kinds["kinds"].as_array().unwrap().iter().find(|r| r["kind"] == k).unwrap();
        assert_eq!(row["scenario"].as_str().unwrap(), sc.display().to_string());
        assert_eq!(row["dir"], k);
        assert_eq!(row["train_mean_mae_rad"], fj["mean_mae_rad"]);
        assert_eq!(row["logs"], fj["logs"]);
        assert_eq!(row["leave_one_out_mean_mae_rad"], fj["leave_one_out"]["mean_held_out_mae_rad"]);
        assert_eq!(row["leave_one_out"], fj["leave_one_out"]["held_out"]);
        assert_eq!(row["validation_mean_mae_rad"], fj["validation"]["mean_mae_rad"]);
        assert_eq!(row["validation"], fj["validation"]["logs"]);
        let names: Vec<&serde_json::Value> = fj["parameters"].as_array().unwrap().iter().map(|p| &p["name"]).collect();
        assert_eq!(row["free_parameters"].as_array().unwrap().iter().collect::<Vec<_>>(), names);
        assert!(row["timing"]["fit_s"].as_f64().unwrap() > 0.0);
        let v = row["validation_mean_mae_rad"].as_f64().unwrap();
        if v < lowest.0 {
            lowest = (v, k.to_string());
        }
    }
    assert_eq!(best, lowest.1, "best_validation is the kind with the lowest held-out MAE");
    assert_eq!(kinds["train_logs"].as_array().unwrap().len(), 2);
    assert_eq!(kinds["validation_logs"][0], HELD_OUT);
    // The manifest of DIR lists the kinds' files too.
    let manifest = json(&out.join("manifest.json"));
    let files: Vec<&str> = manifest["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    for f in ["kinds.json", "report.html", "m1/fit.json", "m6_vi/scenario.toml", "validation_2026-01-15_10h28m32.svg"] {
        assert!(files.contains(&f), "{f} not in the manifest: {files:?}");
    }
    // report.html: the kinds table with the best held-out row marked, links, one overlay per held-out log.
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains(r#"<table class="fit-kinds">"#), "no kinds table");
    let marked = page.split(r#"<tr class="best">"#).nth(1).expect("a marked row");
    assert!(marked.split("</tr>").next().unwrap().contains(&format!("{best} (best held out)")), "{marked}");
    assert_eq!(page.matches(r#"<tr class="best">"#).count(), 1);
    assert!(page.contains(r#"href="m1/report.html""#) && page.contains(r#"href="m6_vi/report.html""#));
    assert!(page.contains(r#"data-src="validation_2026-01-15_10h28m32.svg""#));
    let svg = std::fs::read_to_string(out.join("validation_2026-01-15_10h28m32.svg")).unwrap();
    assert!(svg.contains("measured q") && svg.contains("m1 (") && svg.contains("m6_vi ("), "every kind's replay");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two scenarios with the same stem, or a missing one, are one line naming it; nothing is written.
#[test]
fn several_kinds_bad_input_is_one_line_and_writes_nothing() {
    let dir = tmp("kinds-bad");
    let (a, b) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let one = short_copy(&a, "xl330_m1.toml", "same");
    let two = short_copy(&b, "xl330_m1.toml", "same");
    let missing = dir.join("missing.toml");
    for (scenarios, want) in [
        (vec![&one, &two], vec![one.display().to_string(), two.display().to_string(), "same file stem `same`".into()]),
        (vec![&one, &missing], vec![format!("cannot read {}", missing.display())]),
    ] {
        let out = dir.join("out");
        let o = fit_kinds(&scenarios.iter().map(|p| p.as_path()).collect::<Vec<_>>(), &out);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        let line = err.trim_end();
        assert!(!line.contains('\n'), "{err}");
        for w in &want {
            assert!(line.contains(w.as_str()), "{w} not in: {err}");
        }
        assert!(!out.exists(), "nothing written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--seed N` replaces the file's `[fit] seed` (the same bytes as the file stating it, other
/// values with another seed), and `friction_kind` names what was fitted: `m6+static` for the
/// kind with a `[static_friction]` table.
#[test]
fn seed_overrides_the_file_and_friction_kind_names_the_static_friction() {
    let dir = tmp("seed");
    let sc = short_copy(&dir, "xl330_m6_vi_gd_static.toml", "static");
    assert!(std::fs::read_to_string(&sc).unwrap().contains("\nseed = 1\n"));
    let run = |out: &Path, seed: Option<&str>| {
        let mut c = Command::new(BIN);
        c.arg("fit").args(LOGS).arg("--scenario").arg(&sc).arg("--out").arg(out);
        if let Some(s) = seed {
            c.args(["--seed", s]);
        }
        let o = c.current_dir(ROOT).output().expect("run dzlab");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        json(&out.join("fit.json"))
    };
    let file = run(&dir.join("file"), None);
    let one = run(&dir.join("one"), Some("1"));
    let seven = run(&dir.join("seven"), Some("7"));
    assert_eq!(file["friction_kind"], "m6+static", "{}", file["friction_kind"]);
    assert_eq!((file["seed"].as_u64(), one["seed"].as_u64(), seven["seed"].as_u64()), (Some(1), Some(1), Some(7)));
    // --seed 1 is the file's own seed: the same fit.
    let (file, one, seven) = (without_timing(file), without_timing(one), without_timing(seven));
    let stripped = |mut v: serde_json::Value| {
        v.as_object_mut().unwrap().remove("scenario");
        v
    };
    assert_eq!(stripped(file.clone()), stripped(one.clone()));
    // Seed 7 is another CMA-ES stream: other fitted values.
    assert_ne!(one["parameters"], seven["parameters"]);
    let header = std::fs::read_to_string(dir.join("seven/scenario.toml")).unwrap();
    assert!(header.lines().next().unwrap().contains("(seed 7)"), "{header}");
    let _ = std::fs::remove_dir_all(&dir);
}
