//! The built reports of the five studies (`dzlab reproduce ffsgr | ffsgr-6dof | actor-critic |
//! teleop | servo`), each run once for the whole file:
//!
//! - every claim carries its criterion in words and numbers (issue 10);
//! - study C's report (what `cli_ac.rs` checked before: claims, contributions, sensitivity,
//!   plots, and the criteria of "bounded inputs" and "better than the robust baseline");
//! - the result figures of README.md and of the user guide's chapters (`docs/guide/*.md`) are the
//!   fresh reports' (issue 10: they cannot drift).
//!
//! ## How README.md and the guide quote a report
//!
//! The rules below hold in README.md and in every chapter of `docs/guide/` (each file read at test
//! time, so a new chapter is checked without being listed here; a region does not span files). A
//! number the README or a chapter states as a result carries, right after it (its unit may come between), an
//! HTML comment naming where it comes from: `4.6 s <!-- report:ffsgr:runs[scenario=ffsgr_rasmc].joints.0.convergence_time_s -->`.
//! The expression is `PATH`, `PATH / PATH` or either followed by `* FACTOR` (e.g. `* 100` for a
//! percentage); a `PATH` walks `report.json` by keys and array indices, `[key=value]` picks the
//! array element whose `key` is `value` (compared as printed), and a key may hold spaces. The
//! number printed before the comment must equal the value to its printed precision (`0.60` ±
//! 0.005, `1.44e-3` ± 0.5e-5, `212` ± 0.5); `never` stands for `null` (a convergence that never
//! happened), and a string value must be the text just before the comment. A comment right after
//! another (only spaces between) checks the same printed figure against another key.
//!
//! The result paragraphs are enclosed in `<!-- report-numbers STUDY given: N N ... -->` …
//! `<!-- /report-numbers -->`: inside, every number must be either quoted from the report as
//! above or one of the region's `given` numbers (the paper's values, inputs, equation and joint
//! numbers), so a new result figure without its source fails the test. Any study's report can
//! be quoted; all four studies have a region (in README.md or a chapter) and at least two quotes.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");

/// The studies, as `dzlab reproduce` names them.
const STUDIES: [&str; 5] = ["ffsgr", "ffsgr-6dof", "actor-critic", "teleop", "servo"];

/// The output folder of every study, built once (the four commands run concurrently).
fn outputs() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("dzlab-reports-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::thread::scope(|s| {
            for study in STUDIES {
                let out = dir.join(study);
                s.spawn(move || {
                    let o = Command::new(BIN)
                        .args(["reproduce", study, "--out", out.to_str().unwrap(), "--quiet"])
                        .output()
                        .expect("run dzlab");
                    assert!(o.status.success(), "reproduce {study}: {}", String::from_utf8_lossy(&o.stderr));
                });
            }
        });
        dir
    })
}

/// Each study's `report.json`.
fn reports() -> &'static BTreeMap<&'static str, Value> {
    static R: OnceLock<BTreeMap<&'static str, Value>> = OnceLock::new();
    R.get_or_init(|| {
        let dir = outputs();
        STUDIES
            .iter()
            .map(|s| {
                let text = std::fs::read_to_string(dir.join(s).join("report.json")).expect("report.json");
                (*s, serde_json::from_str(&text).expect("report.json is JSON"))
            })
            .collect()
    })
}

#[test]
fn every_claim_states_its_criterion_in_words_and_numbers() {
    let mut without = Vec::new();
    for (study, r) in reports() {
        let claims = r["claims"].as_array().unwrap_or_else(|| panic!("{study}: claims"));
        assert!(!claims.is_empty(), "{study}");
        for c in claims {
            let id = c["id"].as_str().expect("claim id");
            let crit = c["criterion"].as_str().unwrap_or_else(|| panic!("{study} {id}: criterion"));
            // Words: a sentence, not a bare formula.
            assert!(
                crit.split_whitespace().filter(|w| w.chars().all(char::is_alphabetic)).count() >= 3,
                "{study} {id}: {crit}"
            );
            assert!(c["holds"].is_boolean(), "{study} {id}");
            if !crit.chars().any(|ch| ch.is_ascii_digit()) {
                without.push(format!("{study}/{id}"));
            }
        }
    }
    assert!(without.is_empty(), "criteria without a number: {without:?}");
}

#[test]
fn actor_critic_report_has_its_claims_contributions_and_plots() {
    let out = outputs().join("actor-critic");
    let r = &reports()["actor-critic"];
    assert_eq!(r["runs"].as_array().unwrap().len(), 6);
    assert_eq!(r["runs_1ms"]["runs"].as_array().unwrap().len(), 6);
    let claims = r["claims"].as_array().unwrap();
    assert!(claims.len() >= 7 && claims.iter().all(|c| c["holds"].is_boolean()));
    assert!(r["sensitivity"]["variants"].as_array().unwrap().len() >= 10);
    assert_eq!(r["network_contribution"].as_array().unwrap().len(), 4);
    assert!(r["verdict"].is_string());
    // "Bounded inputs" is judged against the robust baseline's torque bound and lists the bursts.
    let claim = |id: &str| claims.iter().find(|c| c["id"] == id).unwrap_or_else(|| panic!("claim {id}"));
    let b = claim("bounded_inputs");
    assert_eq!(b["ours"]["bound_nm"], serde_json::json!([50.0, 50.0]));
    assert!(b["criterion"].as_str().unwrap().contains("<= 50 N m"), "{}", b["criterion"]);
    let max = b["ours"]["max_abs_tau_small"].as_f64().unwrap();
    assert_eq!(b["holds"], max <= 50.0 && b["ours"]["max_abs_tau_large"].as_f64().unwrap() <= 50.0);
    let joints = &b["ours"]["bursts"][0]["joints"];
    let peak = joints[0]["max_abs_u_nm"].as_f64().unwrap().max(joints[1]["max_abs_u_nm"].as_f64().unwrap());
    assert_eq!(peak, max);
    assert!(joints[1]["samples_above_bound"].as_u64().unwrap() > 0);
    // "Better than the robust baseline" is made at both periods, the 10-ms one reporting how the
    // robust law sits at its bounds.
    for d in ["small", "large"] {
        let (c10, c1) = (claim(&format!("better_than_robust_{d}")), claim(&format!("better_than_robust_{d}_1ms")));
        assert_eq!(c10["ours"]["holds_at_1ms"], c1["holds"]);
        let rc = &c10["ours"]["robust_command"];
        for j in 0..2 {
            let f = rc["fraction_of_samples_at_bound"][j].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&f));
            assert!(rc["chattering_nm_per_s"][j].as_f64().unwrap() > 0.0);
        }
        assert!(c1["criterion"].as_str().unwrap().contains("T = 1 ms"));
    }
    for f in
        ["ac_actor_critic_small/qhat.svg", "ac_actor_critic_large/weight_norms.svg", "compare_small/tracking_1.svg"]
    {
        assert!(out.join(f).exists(), "{f}");
    }
}

/// README.md and every chapter of the user guide (`docs/guide/*.md`, sorted by name), as
/// (path from the repository root, text): the files whose result figures are checked.
fn documents() -> Vec<(String, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = vec!["README.md".to_string()];
    let mut chapters: Vec<String> = std::fs::read_dir(root.join("docs/guide"))
        .expect("docs/guide")
        .map(|e| e.expect("docs/guide entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/guide/{n}"))
        .collect();
    chapters.sort();
    files.extend(chapters);
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read_to_string(root.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            (f, text)
        })
        .collect()
}

/// The studies whose result paragraphs (README.md or the guide) must be quoted from their reports.
const QUOTED: [&str; 5] = ["ffsgr", "ffsgr-6dof", "actor-critic", "teleop", "servo"];

/// Resolves a `report.json` path (see the file's documentation).
fn resolve<'a>(v: &'a Value, path: &str) -> Result<&'a Value, String> {
    let mut segs = Vec::new();
    let (mut depth, mut start) = (0usize, 0usize);
    for (i, ch) in path.char_indices() {
        match ch {
            '[' => depth += 1,
            ']' => depth = depth.saturating_sub(1),
            '.' if depth == 0 => {
                segs.push(&path[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    segs.push(&path[start..]);
    let mut cur = v;
    for seg in segs {
        let (name, sel) = match seg.find('[') {
            Some(i) if seg.ends_with(']') => (&seg[..i], Some(&seg[i + 1..seg.len() - 1])),
            _ => (seg, None),
        };
        if !name.is_empty() {
            cur = match (name.parse::<usize>(), cur) {
                (Ok(i), Value::Array(a)) => a.get(i),
                _ => cur.get(name),
            }
            .ok_or_else(|| format!("`{path}`: no `{name}`"))?;
        }
        if let Some(sel) = sel {
            let a = cur.as_array().ok_or_else(|| format!("`{path}`: `{seg}` is not an array"))?;
            cur = match (sel.parse::<usize>(), sel.split_once('=')) {
                (Ok(i), _) => a.get(i),
                (_, Some((k, want))) => a.iter().find(|e| match &e[k] {
                    Value::String(s) => s == want,
                    Value::Null => false,
                    Value::Bool(b) => want.parse::<bool>() == Ok(*b),
                    x => x.as_f64().is_some_and(|v| want.parse::<f64>() == Ok(v)),
                }),
                _ => None,
            }
            .ok_or_else(|| format!("`{path}`: no element `[{sel}]`"))?;
        }
    }
    Ok(cur)
}

/// What a marker's expression evaluates to.
#[derive(Debug, PartialEq)]
enum Quoted {
    Number(f64),
    Null,
    Text(String),
}

fn evaluate(report: &Value, expr: &str) -> Result<Quoted, String> {
    let (body, factor) = match expr.rsplit_once(" * ") {
        Some((b, f)) => (b, f.trim().parse::<f64>().map_err(|_| format!("`{expr}`: bad factor"))?),
        None => (expr, 1.0),
    };
    let num = |p: &str| -> Result<Option<f64>, String> {
        match resolve(report, p.trim())? {
            Value::Null => Ok(None),
            x => x.as_f64().map(Some).ok_or_else(|| format!("`{p}` is not a number: {x}")),
        }
    };
    if let Some((a, b)) = body.split_once(" / ") {
        let (a, b) = (num(a)?.ok_or("null numerator")?, num(b)?.ok_or("null denominator")?);
        return Ok(Quoted::Number(a / b * factor));
    }
    Ok(match resolve(report, body.trim())? {
        Value::Null => Quoted::Null,
        Value::String(s) if factor == 1.0 => Quoted::Text(s.clone()),
        x => Quoted::Number(x.as_f64().ok_or_else(|| format!("`{body}` is not a number: {x}"))? * factor),
    })
}

/// The numbers of a text, as printed (`−` read as `-`); a digit run inside a word (`K1`, `G₁`
/// is no digit) is not a number, `2026-12-15` is three.
fn numbers(text: &str) -> Vec<String> {
    let t: Vec<char> = text.chars().map(|c| if c == '\u{2212}' { '-' } else { c }).collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let prev_word = i > 0 && (t[i - 1].is_alphanumeric() || t[i - 1] == '_' || t[i - 1] == '.');
        let signed = t[i] == '-' && i + 1 < t.len() && t[i + 1].is_ascii_digit() && !prev_word;
        if (t[i].is_ascii_digit() && !prev_word) || signed {
            let start = i;
            i += 1;
            while i < t.len() && t[i].is_ascii_digit() {
                i += 1;
            }
            if i + 1 < t.len() && t[i] == '.' && t[i + 1].is_ascii_digit() {
                i += 1;
                while i < t.len() && t[i].is_ascii_digit() {
                    i += 1;
                }
            }
            let exp_at = |j: usize| j < t.len() && t[j].is_ascii_digit();
            if i < t.len() && t[i] == 'e' && (exp_at(i + 1) || (i + 2 < t.len() && t[i + 1] == '-' && exp_at(i + 2))) {
                i += if t[i + 1] == '-' { 2 } else { 1 };
                while i < t.len() && t[i].is_ascii_digit() {
                    i += 1;
                }
            }
            out.push(t[start..i].iter().collect());
        } else {
            // Skip the rest of a word that holds digits.
            i += 1;
            while i < t.len() && t[i].is_ascii_digit() && (t[i - 1].is_alphanumeric() || t[i - 1] == '_') {
                i += 1;
            }
        }
    }
    out
}

/// Whether `value` printed as `token` is the same figure to the token's precision.
fn same_to_printed_precision(token: &str, value: f64) -> bool {
    let (mant, exp) = match token.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (token, 0),
    };
    let decimals = mant.split_once('.').map_or(0, |(_, d)| d.len() as i32);
    let printed: f64 = token.parse().unwrap_or(f64::NAN);
    let tol = 0.5 * 10f64.powi(exp - decimals);
    (value - printed).abs() <= tol * (1.0 + 1e-9)
}

/// The problems of one file's quotes (one line each, naming `file` and the line) and the number of
/// quotes per study.
fn check_readme(file: &str, readme: &str, reports: &BTreeMap<&str, Value>) -> (Vec<String>, BTreeMap<String, usize>) {
    #[derive(Clone)]
    enum Target {
        Number(String),
        Never,
        Text,
    }
    let mut problems = Vec::new();
    let mut quotes: BTreeMap<String, usize> = BTreeMap::new();
    let mut region: Option<(String, Vec<String>)> = None;
    let mut last: Option<Target> = None;
    let mut rest = readme;
    let mut line = 1usize;
    loop {
        let (text, comment, after) = match rest.find("<!--") {
            Some(i) => {
                let end = rest[i..].find("-->").map(|j| i + j).expect("an HTML comment ends");
                (&rest[..i], Some(rest[i + 4..end].trim()), &rest[end + 3..])
            }
            None => (rest, None, ""),
        };
        rest = after;
        let at = line;
        line += text.matches('\n').count() + comment.map_or(0, |c| c.matches('\n').count());
        let given = |region: &Option<(String, Vec<String>)>, n: &str, problems: &mut Vec<String>| {
            if let Some((study, g)) = region
                && !g.iter().any(|x| x == n)
            {
                problems.push(format!("{file} line {at}: {study}: `{n}` is neither quoted from the report nor given"));
            }
        };
        let is_marker = comment.is_some_and(|c| c.starts_with("report:"));
        if !is_marker {
            // Text not followed by a quote: every number in it must be given.
            for n in numbers(text) {
                given(&region, &n, &mut problems);
            }
            if !text.trim().is_empty() {
                last = None;
            }
        }
        match comment {
            None => break,
            Some(c) if c.starts_with("report-numbers ") => {
                let spec = &c["report-numbers ".len()..];
                let (study, g) = spec.split_once("given:").map_or((spec, ""), |(s, g)| (s, g));
                region = Some((
                    study.trim().to_string(),
                    g.split_whitespace().map(|x| x.replace('\u{2212}', "-")).collect(),
                ));
            }
            Some("/report-numbers") => region = None,
            Some(c) if c.starts_with("report:") => {
                let spec = &c["report:".len()..];
                let Some((study, expr)) = spec.split_once(':') else {
                    problems.push(format!("{file} line {at}: marker `{c}` without study"));
                    continue;
                };
                let Some(report) = reports.get(study) else {
                    problems.push(format!("{file} line {at}: no report `{study}`"));
                    continue;
                };
                *quotes.entry(study.to_string()).or_default() += 1;
                let value = match evaluate(report, expr) {
                    Ok(v) => v,
                    Err(e) => {
                        problems.push(format!("{file} line {at}: {e}"));
                        continue;
                    }
                };
                let target = if text.trim().is_empty() {
                    last.clone()
                } else {
                    let words = text.trim_end().trim_end_matches(['*', '_']);
                    match &value {
                        Quoted::Text(s) if words.ends_with(s.as_str()) => {
                            for n in numbers(&words[..words.len() - s.len()]) {
                                given(&region, &n, &mut problems);
                            }
                            Some(Target::Text)
                        }
                        _ => {
                            let ns = numbers(text);
                            if words.split_whitespace().last() == Some("never") {
                                ns.iter().for_each(|n| given(&region, n, &mut problems));
                                Some(Target::Never)
                            } else if let Some((lastn, others)) = ns.split_last() {
                                others.iter().for_each(|n| given(&region, n, &mut problems));
                                Some(Target::Number(lastn.clone()))
                            } else {
                                None
                            }
                        }
                    }
                };
                let ok = match (&target, &value) {
                    (Some(Target::Number(t)), Quoted::Number(v)) => same_to_printed_precision(t, *v),
                    (Some(Target::Never), Quoted::Null) => true,
                    (Some(Target::Text), Quoted::Text(_)) => true,
                    _ => false,
                };
                if !ok {
                    let printed = match &target {
                        Some(Target::Number(t)) => t.clone(),
                        Some(Target::Never) => "never".into(),
                        Some(Target::Text) => "text".into(),
                        None => "nothing".into(),
                    };
                    problems.push(format!("{file} line {at}: prints {printed}, report {study} `{expr}` = {value:?}"));
                }
                last = target;
            }
            Some(_) => {}
        }
    }
    if let Some((study, _)) = region {
        problems
            .push(format!("{file}: the report-numbers region of {study} is not closed (`<!-- /report-numbers -->`)"));
    }
    (problems, quotes)
}

#[test]
fn readme_result_figures_are_the_reports() {
    let docs = documents();
    let (mut problems, mut quotes) = (Vec::new(), BTreeMap::<String, usize>::new());
    for (file, text) in &docs {
        let (p, q) = check_readme(file, text, reports());
        problems.extend(p);
        for (s, n) in q {
            *quotes.entry(s).or_default() += n;
        }
    }
    let files = docs.iter().map(|(f, _)| f.as_str()).collect::<Vec<_>>().join(", ");
    assert!(problems.is_empty(), "{} figures differ from the reports:\n{}", problems.len(), problems.join("\n"));
    for s in QUOTED {
        assert!(quotes.get(s).copied().unwrap_or(0) >= 2, "{files}: {s}'s report quoted {:?} times", quotes.get(s));
        assert!(
            docs.iter().any(|(_, t)| t.contains(&format!("<!-- report-numbers {s} "))),
            "no report-numbers region for {s} in {files}"
        );
    }
}

/// The checker itself: a figure off by more than its printed precision, an unquoted number, a
/// wrong `never` and a missing key are caught; a right quote passes.
#[test]
fn the_readme_checker_catches_drift() {
    let r = serde_json::json!({"claims": [{"id": "a", "ours": {"x": 0.006043, "t": null, "s": "4 of 8"}}], "v": [1.0, 2.0]});
    let reports: BTreeMap<&str, Value> = [("st", r)].into_iter().collect();
    let check = |text: &str| {
        check_readme("t.md", &format!("<!-- report-numbers st given: 7 -->{text}<!-- /report-numbers -->"), &reports).0
    };
    assert!(check("at most 0.60 % <!-- report:st:claims[id=a].ours.x * 100 --> in eq. 7").is_empty());
    assert!(
        check("ratio 2 <!-- report:st:v.1 / v.0 --> and held: 4 of 8<!-- report:st:claims[id=a].ours.s -->").is_empty()
    );
    assert!(
        check("it never <!-- report:st:claims[id=a].ours.t --><!-- report:st:claims[id=a].ours.t --> converges")
            .is_empty()
    );
    assert_eq!(check("at most 0.61 % <!-- report:st:claims[id=a].ours.x * 100 -->").len(), 1);
    // A coarser print passes (0.6 of 0.604 %); the unquoted 9 after it does not.
    assert_eq!(check("at most 0.6 % <!-- report:st:claims[id=a].ours.x * 100 --> of 9 runs").len(), 1);
    assert_eq!(check("at 3 s <!-- report:st:claims[id=a].ours.t -->").len(), 1);
    assert_eq!(check("at 3 s <!-- report:st:claims[id=b].ours.t -->").len(), 1);
    // A region is closed in its own file.
    assert_eq!(check_readme("t.md", "<!-- report-numbers st given: 7 -->7", &reports).0.len(), 1);
    assert_eq!(numbers("K1 = 1e-5, G₁ 2026-12-15 −6 % 0.05-rad x2"), ["1e-5", "2026", "12", "15", "-6", "0.05"]);
}

/// Study A's readings labels are built from the runs as resolved (issue 25: with `--set
/// controller.pd.kp=[1000,1000]` they still said `k_p = 180`); the default report's labels are the
/// shipped files' values.
#[test]
fn ffsgr_readings_labels_are_the_resolved_parameters() {
    let labels = |r: &Value| -> Vec<(String, String)> {
        r["readings"]["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| (x["id"].as_str().unwrap().to_string(), x["label"].as_str().unwrap().to_string()))
            .collect()
    };
    let default = labels(&reports()["ffsgr"]);
    let want = |id: &str, l: &[(String, String)]| l.iter().find(|(i, _)| i == id).unwrap().1.clone();
    assert_eq!(
        want("pd_180_30_gravity_compensated", &default),
        "PD k_p = 180, k_d = 30 with gravity compensation (the scenario file)"
    );
    assert_eq!(want("smc_ks_16", &default), "SMC switching gain K_s = 16 (the scenario file)");
    let out = outputs().join("ffsgr-set");
    let o = Command::new(BIN)
        .args(["reproduce", "ffsgr", "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--set", "controller.pd.kp=[1000,1000]", "--set", "controller.sliding.ks=[18,17]"])
        .output()
        .expect("run dzlab");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let set = labels(&r);
    let pd = want("pd_180_30_gravity_compensated", &set);
    assert_eq!(pd, "PD k_p = 1000, k_d = 30 with gravity compensation (the scenario file with --set)");
    assert_eq!(want("smc_ks_16", &set), "SMC switching gain K_s = [18, 17] (the scenario file with --set)");
    // A reading's own overrides come after the user's: its label is what it ran.
    assert_eq!(want("pd_pure_1500_250", &set), "pure PD k_p = 1500, k_d = 250, no gravity compensation");
    assert_eq!(want("smc_ks_20", &set), want("smc_ks_20", &default));
    // The claims' verdicts under each reading carry the same labels; so does the HTML report.
    let verdicts: Vec<&str> = r["claims"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|c| c["readings"].as_array().into_iter().flatten())
        .filter(|v| v["reading"] == "pd_180_30_gravity_compensated")
        .map(|v| v["label"].as_str().unwrap())
        .collect();
    assert!(!verdicts.is_empty() && verdicts.iter().all(|l| *l == pd), "{verdicts:?}");
    let why =
        r["readings"]["runs"].as_array().unwrap().iter().find(|x| x["id"] == "pd_180_30_gravity_compensated").unwrap()
            ["why"]
            .as_str()
            .unwrap()
            .to_string();
    assert!(why.contains("not the linear part") && why.contains("c K_g = 180"), "{why}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("PD k_p = 1000, k_d = 30") && !html.contains("k_p = 180"), "report.html");
}

/// Study A's sensitivity section has the 2×2 of width convention × G1 form (issue 25): the four
/// pairs, each with every claim's verdict; the default pair's verdicts are the report's claims;
/// each flipped claim is one whose verdicts differ, with the choice or pair that decides it.
#[test]
fn ffsgr_sensitivity_has_the_width_g1_two_by_two() {
    let r = &reports()["ffsgr"];
    let t = &r["sensitivity"]["width_convention_x_g1_form"];
    let combos = t["combinations"].as_array().expect("combinations");
    let pairs: Vec<(&str, &str)> =
        combos.iter().map(|c| (c["width_convention"].as_str().unwrap(), c["g1_form"].as_str().unwrap())).collect();
    assert_eq!(
        pairs,
        [
            ("two_b_squared", "standard"),
            ("b_squared", "standard"),
            ("two_b_squared", "as_printed"),
            ("b_squared", "as_printed")
        ]
    );
    let claims = r["claims"].as_array().unwrap();
    let default: Vec<&Value> = combos.iter().filter(|c| c["is_default"] == true).collect();
    assert_eq!(default.len(), 1, "one pair is the scenario files as run");
    assert_eq!(default[0]["width_convention"], "two_b_squared");
    let verdicts = |c: &Value| -> Vec<(String, bool)> {
        c["claims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| (v["claim"].as_str().unwrap().to_string(), v["holds"] == true))
            .collect()
    };
    let own: Vec<(String, bool)> =
        claims.iter().map(|c| (c["id"].as_str().unwrap().to_string(), c["holds"] == true)).collect();
    assert_eq!(verdicts(default[0]), own, "the default pair gives the report's verdicts");
    let flipped = t["flipped"].as_array().expect("flipped");
    for (k, (id, _)) in own.iter().enumerate() {
        let h: Vec<bool> = combos.iter().map(|c| verdicts(c)[k].1).collect();
        let f = flipped.iter().find(|f| f["claim"] == id.as_str());
        assert_eq!(f.is_some(), h.iter().any(|&x| x != h[0]), "{id}: listed as flipped iff its verdicts differ: {h:?}");
        let Some(f) = f else { continue };
        let by = f["decided_by"].as_str().unwrap();
        // h = [(w0,g0), (w1,g0), (w0,g1), (w1,g1)]
        let expected = if h[0] == h[2] && h[1] == h[3] {
            "width_convention"
        } else if h[0] == h[1] && h[2] == h[3] {
            "g1_form"
        } else if h.iter().filter(|&&x| x).count() % 2 == 1 {
            "pair"
        } else {
            "both"
        };
        assert_eq!(by, expected, "{id}: {h:?}");
        assert!(!f["summary"].as_str().unwrap().is_empty());
        if by == "pair" {
            let p = &f["pair"];
            let i = pairs.iter().position(|&(w, g)| p["width_convention"] == w && p["g1_form"] == g).unwrap();
            assert_eq!(p["holds"] == true, h[i]);
            assert_eq!(h.iter().filter(|&&x| x == h[i]).count(), 1, "{id}: the pair's verdict is the odd one");
        }
    }
}
