//! `report.html` without a browser: written by `run`, `compare`, `sweep`, `montecarlo` and every
//! `reproduce`; self-contained (no network reference, no external script or style); the claims
//! rows of `report.json` present with their verdicts; every inlined SVG well-formed (balanced
//! tags, quoted attributes, escaped text); one plot per SVG file the command wrote, and none of
//! an earlier run in a reused folder; the pose animation's data consistent. (CI also loads the
//! pages in headless Chromium: `.ci/check_html.py`.)

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-html-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn dzlab(args: &[&str]) -> String {
    let o = Command::new(BIN).args(args).current_dir(ROOT).output().expect("run dzlab");
    assert!(o.status.success(), "dzlab {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn read_html(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("report.html")).unwrap_or_else(|e| panic!("{}/report.html: {e}", dir.display()))
}

/// The values of every `name="…"` attribute in `html`.
fn attribute_values<'a>(html: &'a str, name: &str) -> Vec<&'a str> {
    let pat = format!(" {name}=\"");
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find(&pat) {
        rest = &rest[i + pat.len()..];
        let end = rest.find('"').expect("attribute value closed");
        out.push(&rest[..end]);
        rest = &rest[end..];
    }
    out
}

fn assert_self_contained(html: &str, what: &str) {
    for name in ["src", "href", "xlink:href", "action", "data"] {
        for v in attribute_values(html, name) {
            let v = v.trim().to_ascii_lowercase();
            assert!(
                !(v.starts_with("http:") || v.starts_with("https:") || v.starts_with("//") || v.starts_with("file:")),
                "{what}: external reference {name}=\"{v}\""
            );
        }
    }
    let lower = html.to_ascii_lowercase();
    for bad in ["<script src", "<link", "<iframe", "@import", "url(http", "url(//", "<img"] {
        assert!(!lower.contains(bad), "{what}: contains `{bad}`");
    }
    assert!(lower.starts_with("<!doctype html>"), "{what}: not an HTML document");
    assert!(lower.trim_end().ends_with("</html>"), "{what}: not finished");
}

/// Checks that `svg` is well-formed XML as far as a page needs: every tag closed in order,
/// attributes `name="value"` with no `<` in values, text with only `&…;` entities. Returns the
/// number of elements.
fn check_xml(svg: &str, what: &str) -> usize {
    let mut stack: Vec<String> = Vec::new();
    let mut elements = 0;
    let mut rest = svg;
    loop {
        let Some(lt) = rest.find('<') else {
            check_text(rest, what);
            break;
        };
        check_text(&rest[..lt], what);
        rest = &rest[lt + 1..];
        let gt = rest.find('>').unwrap_or_else(|| panic!("{what}: unterminated tag"));
        let tag = &rest[..gt];
        rest = &rest[gt + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack.pop().unwrap_or_else(|| panic!("{what}: </{name}> closes nothing"));
            assert_eq!(open, name.trim(), "{what}: <{open}> closed by </{name}>");
            continue;
        }
        assert!(!tag.starts_with('!') && !tag.starts_with('?'), "{what}: unexpected <{tag}>");
        let self_closing = tag.ends_with('/');
        let body = tag.trim_end_matches('/');
        let (name, attrs) = body.split_once(char::is_whitespace).unwrap_or((body, ""));
        assert!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':'),
            "{what}: bad element name in <{tag}>"
        );
        check_attributes(attrs, what);
        elements += 1;
        if !self_closing {
            stack.push(name.to_string());
        }
        if stack.is_empty() {
            assert!(rest.trim().is_empty(), "{what}: content after the root element");
            break;
        }
    }
    assert!(stack.is_empty(), "{what}: unclosed {stack:?}");
    elements
}

fn check_attributes(mut attrs: &str, what: &str) {
    loop {
        attrs = attrs.trim_start();
        if attrs.is_empty() {
            return;
        }
        let eq = attrs.find('=').unwrap_or_else(|| panic!("{what}: attribute without value in `{attrs}`"));
        let name = attrs[..eq].trim();
        assert!(
            name.chars().all(|c| c.is_ascii_alphanumeric() || "-:_".contains(c)),
            "{what}: attribute name `{name}`"
        );
        let v = &attrs[eq + 1..];
        let quote = v.chars().next().unwrap_or(' ');
        assert!(quote == '"' || quote == '\'', "{what}: unquoted value of `{name}`");
        let end = v[1..].find(quote).unwrap_or_else(|| panic!("{what}: value of `{name}` not closed"));
        let value = &v[1..1 + end];
        assert!(!value.contains('<'), "{what}: `<` in the value of `{name}`");
        check_text(value, what);
        attrs = &v[end + 2..];
    }
}

fn check_text(text: &str, what: &str) {
    let mut rest = text;
    while let Some(i) = rest.find('&') {
        rest = &rest[i + 1..];
        let semi = rest.find(';').unwrap_or_else(|| panic!("{what}: bare `&` in text"));
        let ent = &rest[..semi];
        let ok = ["amp", "lt", "gt", "quot", "apos"].contains(&ent)
            || ent.strip_prefix('#').is_some_and(|n| {
                n.strip_prefix('x')
                    .map_or(n.chars().all(|c| c.is_ascii_digit()), |h| h.chars().all(|c| c.is_ascii_hexdigit()))
            });
        assert!(ok && !ent.is_empty(), "{what}: bad entity `&{ent};`");
    }
}

/// Every `<svg …>…</svg>` of the page (they do not nest), checked; returns how many.
fn check_svgs(html: &str, what: &str) -> usize {
    let mut n = 0;
    let mut rest = html;
    while let Some(i) = rest.find("<svg") {
        let end = rest[i..].find("</svg>").unwrap_or_else(|| panic!("{what}: <svg> not closed")) + i + 6;
        let svg = &rest[i..end];
        assert!(check_xml(svg, &format!("{what} svg #{n}")) > 1, "{what}: empty svg #{n}");
        n += 1;
        rest = &rest[end..];
    }
    n
}

/// The `.svg` files under `dir`.
fn svg_count(dir: &Path) -> usize {
    let mut n = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "svg") {
                n += 1;
            }
        }
    }
    n
}

/// The JSON of every pose animation of the page.
fn poses(html: &str) -> Vec<serde_json::Value> {
    let tag = r#"<script type="application/json" class="poses-data">"#;
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find(tag) {
        rest = &rest[i + tag.len()..];
        let end = rest.find("</script>").expect("poses script closed");
        out.push(serde_json::from_str(&rest[..end]).expect("poses JSON parses"));
        rest = &rest[end..];
    }
    out
}

/// Frames consistent with the time line; returns the number of arms.
fn check_poses(p: &serde_json::Value, joints: usize, what: &str) -> usize {
    let n = p["t"].as_array().expect("t").len();
    assert!(n >= 2, "{what}: {n} frames");
    let mut arms = 0;
    for panel in p["panels"].as_array().expect("panels") {
        for a in panel["arms"].as_array().expect("arms") {
            let frames = a["frames"].as_array().expect("frames");
            assert_eq!(frames.len(), n, "{what}: frames vs t");
            for f in frames {
                // Base, one point per joint (the planar arm's elbow and tip; a chain's joint
                // origins and tool point), x and y each.
                let pts = f.as_array().expect("frame").len() / 2;
                assert!(pts == joints + 1 || pts == joints + 2, "{what}: {pts} points for {joints} joints");
                assert!(f.as_array().unwrap().iter().all(|x| x.as_f64().is_some_and(f64::is_finite)));
            }
            arms += 1;
        }
    }
    arms
}

/// Page checks common to every command; returns (plots, svg elements).
fn check_page(dir: &Path, what: &str) -> String {
    let html = read_html(dir);
    assert_self_contained(&html, what);
    // `class="plot"`, or "plot" with more classes (`plot histogram`).
    let plots = html.matches(r#"<figure class="plot""#).count() + html.matches(r#"<figure class="plot "#).count();
    assert_eq!(plots, svg_count(dir), "{what}: one inlined plot per SVG file written");
    assert_eq!(check_svgs(&html, what), plots, "{what}: every plot an inline SVG");
    html
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&#39;")
}

#[test]
fn run_writes_a_self_contained_report_without_stale_plots() {
    let tmp = temp_dir("run");
    let out = tmp.join("out");
    let o = out.to_str().unwrap();
    dzlab(&["run", "scenarios/ffsgr_rasmc.toml", "--out", o, "--set", "duration=2.0"]);
    let html = check_page(&out, "run rasmc");
    assert!(html.contains("dead_zone_1.svg"), "RASMC draws the dead-zone plots");
    assert!(html.contains("<td>ffsgr_rasmc</td>"), "metrics table");
    let p = poses(&html);
    assert_eq!(p.len(), 1);
    assert_eq!(check_poses(&p[0], 2, "run rasmc"), 2, "the arm and its reference");

    // The same folder reused by a PD run, which draws no dead-zone or sliding plot: the report
    // shows this run's plots only (the older files stay on disk: no manifest here).
    dzlab(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=2.0"]);
    let html = read_html(&out);
    assert_self_contained(&html, "run pd");
    assert!(!html.contains("dead_zone_1.svg") && !html.contains("sliding.svg"), "a stale plot in the report");
    assert_eq!(html.matches(r#"<figure class="plot""#).count(), 5, "tracking and command (2 joints each), error");
    assert!(html.contains("<td>ffsgr_pd</td>"));

    // --no-plots: the report has the tables and no plot.
    let np = tmp.join("no-plots");
    dzlab(&["run", "scenarios/ac_pd_small.toml", "--out", np.to_str().unwrap(), "--no-plots", "--set", "duration=1.0"]);
    let html = check_page(&np, "run --no-plots");
    assert!(html.contains("No plots were drawn"));
    assert_eq!(check_poses(&poses(&html)[0], 2, "ac run"), 2);
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn every_study_reports_its_claims_in_html() {
    let tmp = temp_dir("studies");
    for (study, joints, panels) in [("ffsgr", 2, 4), ("teleop", 2, 2), ("actor-critic", 2, 6), ("ffsgr-6dof", 6, 3)] {
        let out = tmp.join(study);
        let stdout = dzlab(&["reproduce", study, "--out", out.to_str().unwrap()]);
        assert!(!stdout.contains("0000000") && !stdout.contains("9999999"), "{study}: float noise printed");
        let html = check_page(&out, study);
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        let claims = report["claims"].as_array().expect("claims");
        assert!(!claims.is_empty());
        assert_eq!(
            html.matches("<tr class=\"holds\" data-claim=").count()
                + html.matches("<tr class=\"fails\" data-claim=").count(),
            claims.len(),
            "{study}: one row per claim"
        );
        for c in claims {
            let id = esc(c["id"].as_str().unwrap());
            let verdict = if c["holds"].as_bool().unwrap() { "holds" } else { "fails" };
            let row = format!(r#"<tr class="{verdict}" data-claim="{id}" data-verdict="{verdict}">"#);
            assert!(html.contains(&row), "{study}: claim row {id} ({verdict})");
            assert!(html.contains(&esc(c["claim"].as_str().unwrap())), "{study}: claim text of {id}");
        }
        assert!(html.contains(r#"<h2 id="sensitivity">"#), "{study}: sensitivity section");
        let p = poses(&html);
        assert_eq!(p.len(), 1, "{study}: one pose animation");
        assert_eq!(p[0]["panels"].as_array().unwrap().len(), panels, "{study}: panels");
        assert_eq!(check_poses(&p[0], joints, study), 2 * panels, "{study}: two arms per panel");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn compare_sweep_and_montecarlo_write_reports() {
    let tmp = temp_dir("multi");
    let cmp = tmp.join("cmp");
    dzlab(&["compare", "scenarios/ffsgr_smc.toml", "scenarios/ffsgr_rasmc.toml", "--out", cmp.to_str().unwrap()]);
    let html = check_page(&cmp, "compare");
    assert!(html.contains("<td>ffsgr_smc</td>") && html.contains("<td>ffsgr_rasmc</td>"));
    assert_eq!(check_poses(&poses(&html)[0], 2, "compare"), 4);

    let sw = tmp.join("sweep");
    let stdout = dzlab(&[
        "sweep",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        sw.to_str().unwrap(),
        "--set",
        "duration=1.0",
        "--vary",
        "controller.estimator.k1=0.0001,0.001",
    ]);
    assert!(stdout.contains("ss_err_1"));
    let html = check_page(&sw, "sweep");
    assert!(html.contains("<td>controller.estimator.k1</td>") || html.contains("<th>controller.estimator.k1</th>"));
    assert!(html.contains("<td class=\"n\">0.0001</td>"), "the varied value");

    let tel = tmp.join("sweep-teleop");
    let stdout = dzlab(&[
        "sweep",
        "scenarios/teleop_stage2.toml",
        "--out",
        tel.to_str().unwrap(),
        "--set",
        "duration=2.5",
        "--vary",
        "channel.delay=0.005,0.01",
    ]);
    for line in stdout.lines().filter(|l| l.contains("sync_max_deg_1")) {
        let v = line.split("sync_max_deg_1 ").nth(1).unwrap().split_whitespace().next().unwrap();
        let digits = v.trim_start_matches('-').replace('.', "");
        assert!(digits.trim_start_matches('0').len() <= 6, "six significant digits: {v}");
    }
    check_page(&tel, "sweep teleop");

    let mc = tmp.join("mc");
    dzlab(&[
        "montecarlo",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        mc.to_str().unwrap(),
        "--draws",
        "3",
        "--seed",
        "1",
        "--set",
        "duration=0.5",
        "--draw",
        "plant.m2=uniform(1.5,2.5)",
    ]);
    let html = check_page(&mc, "montecarlo");
    assert!(html.contains("completion"));
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The words of a command line as a POSIX shell splits them (single quotes only, as
/// `dzlab::montecarlo::shell_quote` writes them).
fn shell_words(line: &str) -> Vec<String> {
    let (mut words, mut cur, mut quoted, mut any) = (Vec::new(), String::new(), false, false);
    for c in line.chars() {
        match c {
            '\'' => {
                quoted = !quoted;
                any = true;
            }
            ' ' if !quoted => {
                if any || !cur.is_empty() {
                    words.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            c => cur.push(c),
        }
    }
    if any || !cur.is_empty() {
        words.push(cur);
    }
    words
}

/// The text of an HTML fragment without its tags, entities decoded (the few `esc` writes).
fn unescape(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&#39;", "'").replace("&amp;", "&")
}

/// A Monte Carlo study with failing draws (limits.max_abs_q drawn low enough that some runs
/// stop): the page has the failure rate with its Wilson interval (the same numbers as
/// summary.json's rates), a histogram per metric with values, a failure scatter per drawn
/// parameter, and one row per failed draw whose command reruns exactly that draw.
#[test]
fn montecarlo_page_has_histograms_failure_scatters_and_rerun_commands() {
    let tmp = temp_dir("mcfail");
    let mc = tmp.join("mc");
    dzlab(&[
        "montecarlo",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        mc.to_str().unwrap(),
        "--draws",
        "12",
        "--seed",
        "7",
        "--set",
        "duration=1.5",
        "--draw",
        "plant.m2=uniform(1.4, 2.6)",
        "--draw",
        "limits.max_abs_q=uniform(0.3,4)",
    ]);
    let html = check_page(&mc, "montecarlo with failures");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(mc.join("summary.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(mc.join("montecarlo.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let failed: Vec<&str> = rows.iter().copied().filter(|r| !r.contains(",completed,")).collect();
    assert!(!failed.is_empty() && failed.len() < rows.len(), "some draws fail, not all: {csv}");
    // The failure rate: k of n, and the complement of the completion rate's interval (every draw
    // is valid here, so failure = 1 - completion over the same draws).
    let fr = html.split(r#"<p class="failure-rate""#).nth(1).expect("failure rate paragraph");
    assert!(fr.contains(&format!(r#"data-failed="{}" data-draws="12""#, failed.len())), "{fr}");
    let ci = summary["rates"]["completion"]["ci95"].as_array().unwrap();
    let (lo, hi) = (1.0 - ci[1].as_f64().unwrap(), 1.0 - ci[0].as_f64().unwrap());
    assert!(fr.contains(&format!("95 % Wilson score interval <b>[{lo:.4}, {hi:.4}]</b>")), "{fr}");
    // A histogram per metric with values, a failure scatter per drawn parameter, each drawn.
    let with_values =
        summary["metrics"].as_object().unwrap().values().filter(|m| m["count"].as_u64() > Some(0)).count();
    assert!(with_values > 0);
    assert_eq!(html.matches(r#"<figure class="plot histogram""#).count(), with_values);
    assert_eq!(html.matches(r#"<figure class="plot failure-scatter""#).count(), 2);
    for key in ["plant.m2", "limits.max_abs_q"] {
        let fig = html.split(&format!(r#"data-src="failure_{key}.svg""#)).nth(1).expect("scatter of {key}");
        let fig = &fig[..fig.find("</figure>").unwrap()];
        // Every draw is a mark (12) plus the legend's and the failure-rate line's markers.
        assert!(fig.matches("<circle").count() >= 12, "{key}: {}", fig.matches("<circle").count());
        assert!(fig.contains(&format!("{} of 12 draws failed", failed.len())), "{key}");
    }
    // The failed draws' list: one row each, in draw order, with a command that reruns it.
    let listed = attribute_values(&html, "data-draw");
    let want: Vec<String> = failed.iter().map(|r| r.split(',').next().unwrap().to_string()).collect();
    assert_eq!(listed, want);
    let row = html.split(&format!(r#"<tr data-draw="{}">"#, want[0])).nth(1).unwrap();
    let code = &row[row.find("<code>").unwrap() + 6..row.find("</code>").unwrap()];
    let words = shell_words(&unescape(code));
    assert_eq!(words[..2], ["dzlab", "montecarlo"], "{code}");
    assert!(words.iter().any(|w| w == "plant.m2=uniform(1.4, 2.6)"), "the --draw spec as given: {words:?}");
    let out = words.last().unwrap().clone();
    assert!(out.ends_with(&format!("mc_draw_{:06}", want[0].parse::<u64>().unwrap())), "{out}");
    dzlab(&words[1..].iter().map(String::as_str).collect::<Vec<_>>());
    let again = std::fs::read_to_string(Path::new(&out).join("montecarlo.csv")).unwrap();
    assert_eq!(again.lines().nth(1), Some(failed[0]), "the rerun is the study's draw");
    assert!(Path::new(&out).join(format!("draw_{:06}", want[0].parse::<u64>().unwrap())).join("trace.csv").exists());
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A sweep whose grid has runs that stop early (limits.max_abs_q = 0.5) and a completed run that
/// never converges: every run is a mark on the plots, the ones set apart in the legend with
/// their count, none dropped.
#[test]
fn sweep_plots_mark_every_run_and_show_the_ones_without_a_value() {
    let tmp = temp_dir("sweepnc");
    let sw = tmp.join("sweep");
    dzlab(&[
        "sweep",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        sw.to_str().unwrap(),
        "--set",
        "duration=1.0",
        "--vary",
        "limits.max_abs_q=0.5,4",
        "--vary",
        "controller.estimator.k1=0.0001,0.001",
    ]);
    let html = check_page(&sw, "sweep with stopped runs");
    let csv = std::fs::read_to_string(sw.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let stopped = rows.iter().filter(|r| r[col("termination")] != "completed").count();
    assert!(stopped > 0 && stopped < rows.len(), "{csv}");
    let cols: Vec<usize> = ["convergence_time_s_1", "convergence_time_s_2"].iter().map(|c| col(c)).collect();
    let no_value = rows.iter().flat_map(|r| cols.iter().map(move |&c| r[c])).filter(|v| v.is_empty()).count();
    assert!(no_value > 0, "some run never converges: {csv}");
    let fig = |src: &str| {
        let f = html.split(&format!(r#"data-src="{src}""#)).nth(1).unwrap_or_else(|| panic!("{src} inlined"));
        f[..f.find("</figure>").unwrap()].to_string()
    };
    let conv = fig("sweep_convergence_time_s.svg");
    assert!(conv.contains(&format!("no value: not converged / non-finite ({no_value}), at the top edge")), "{conv}");
    assert!(conv.contains(&format!("run stopped early: diverged / non-finite ({})", 2 * stopped)));
    // rms_error has a value in every run: markers at every grid point (2 lines per joint, 2
    // joints: 4 lines of 2 points; the stopped runs as rings, not joined), no "no value" entry.
    let rms = fig("sweep_rms_error.svg");
    assert!(!rms.contains("no value:"));
    assert!(rms.contains(&format!("run stopped early: diverged / non-finite ({})", 2 * stopped)));
    assert!(rms.matches("<circle").count() >= 2 * rows.len(), "a marker per run and joint");
    let _ = std::fs::remove_dir_all(&tmp);
}
