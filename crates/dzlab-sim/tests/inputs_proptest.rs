//! Property tests over the untrusted-input entry points ([`dzlab_sim::inputs`]): the scenario
//! loader (mutated built-in scenarios and arbitrary text), `--set` values on every built-in
//! scenario, the URDF and DH model readers, and the `dzlab identify` log reader. No input panics;
//! every rejection is one line. A fixed budget (256 cases per property) and a fixed seed, so the
//! suite is deterministic; the unbounded search is the cargo-fuzz targets in `fuzz/`.

use dzlab_sim::builtin;
use dzlab_sim::inputs::{builtin_scenarios, builtin_with_set, chain_text, log_text, scenario_text, stage1_settings};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config() -> Config {
    Config { cases: 256, rng_seed: RngSeed::Fixed(11), failure_persistence: None, ..Config::default() }
}

/// Rejections are one line.
fn one_line(r: Result<(), dzlab_sim::inputs::InputError>) -> Result<(), TestCaseError> {
    if let Err(e) = r {
        let e = e.to_string();
        prop_assert!(!e.contains('\n') && !e.contains('\r'), "multi-line rejection: {e:?}");
        prop_assert!(!e.is_empty(), "empty rejection");
    }
    Ok(())
}

/// Tokens that break numbers, tables and strings.
const TOKENS: &[&str] = &[
    "inf",
    "-inf",
    "nan",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "18446744073709551616",
    "[",
    "]",
    "[]",
    "{",
    "}",
    "=",
    "\"",
    "'",
    ",",
    ".",
    "\n",
    "[[",
    "]]",
    "#",
    "true",
    "\"\"\"",
    "0x10",
    "1_0",
    "[a]",
    "[plant]",
    "kind = \"urdf\"",
    "file = \"../models/mh24_class.urdf\"",
    "file = \"../models/planar2_dh.toml\"",
    "file = \"/nonexistent\"",
];

/// A text edited by a few operations: a token inserted, a range deleted, a range duplicated.
fn mutated(text: String) -> impl Strategy<Value = String> {
    let n = text.len().max(1);
    prop::collection::vec((0..3u8, 0..n, 0..n.min(64), 0..TOKENS.len()), 1..6).prop_map(move |ops| {
        let mut s = text.clone().into_bytes();
        for (op, at, len, tok) in ops {
            let at = at.min(s.len());
            let end = (at + len).min(s.len());
            match op {
                0 => {
                    s.splice(at..at, TOKENS[tok].bytes());
                }
                1 => {
                    s.drain(at..end);
                }
                _ => {
                    let part: Vec<u8> = s[at..end].to_vec();
                    s.splice(at..at, part);
                }
            }
        }
        String::from_utf8_lossy(&s).into_owned()
    })
}

fn builtin_text() -> impl Strategy<Value = String> {
    let texts: Vec<String> =
        builtin::FILES.iter().filter(|(p, _)| p.starts_with("scenarios/")).map(|(_, t)| t.to_string()).collect();
    prop::sample::select(texts)
}

/// Every leaf key path of a TOML table, as `--set` writes them (`a.b`, `a[0].b`).
fn key_paths(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                key_paths(&p, x, out);
            }
        }
        toml::Value::Array(a) => {
            out.push(prefix.to_string());
            for (i, x) in a.iter().enumerate() {
                key_paths(&format!("{prefix}[{i}]"), x, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// `(scenario, key path)` over every built-in scenario's keys, plus some that do not exist.
fn scenario_and_key() -> impl Strategy<Value = (String, String)> {
    let mut pairs = Vec::new();
    for name in builtin_scenarios() {
        let text = builtin::get(&format!("scenarios/{name}")).unwrap();
        let mut keys = Vec::new();
        key_paths("", &toml::Value::Table(toml::from_str(text).unwrap()), &mut keys);
        keys.extend(["nope".to_string(), "plant.m2.x".into(), "actuator[99].saturation".into(), "a..b".into()]);
        keys.extend(["controller[0]".to_string(), "[".into(), "".into(), "plant.m2[".into()]);
        pairs.extend(keys.into_iter().map(|k| (name.to_string(), k)));
    }
    prop::sample::select(pairs)
}

/// A `--set` value: a number (any bits), a token, a TOML array or table, or arbitrary text.
fn set_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|x| x.to_string()),
        prop::sample::select(TOKENS).prop_map(String::from),
        prop::collection::vec(any::<f64>().prop_map(|x| format!("{x:?}")), 0..9)
            .prop_map(|v| format!("[{}]", v.join(","))),
        Just("{ kind = \"none\" }".to_string()),
        Just("\"rk4\"".to_string()),
        Just("[{saturation = inf}]".to_string()),
        "\\PC{0,24}",
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_scenarios_never_panic(text in builtin_text().prop_flat_map(mutated)) {
        one_line(scenario_text(&text, &[]))?;
    }

    #[test]
    fn arbitrary_scenario_text_never_panics(text in "\\PC{0,200}") {
        one_line(scenario_text(&text, &[]))?;
    }

    #[test]
    fn set_values_never_panic((name, key) in scenario_and_key(), value in set_value(), raw in "\\PC{0,30}") {
        one_line(builtin_with_set(&name, &format!("{key}={value}")))?;
        one_line(builtin_with_set(&name, &raw))?;
    }

    #[test]
    fn model_files_never_panic(
        text in prop::sample::select(vec![
            builtin::get("models/mh24_class.urdf").unwrap().to_string(),
            builtin::get("models/iiwa14_class.urdf").unwrap().to_string(),
        ]).prop_flat_map(mutated),
        dh in Just(builtin::get("models/planar2_dh.toml").unwrap().to_string()).prop_flat_map(mutated),
        raw in "\\PC{0,120}",
    ) {
        one_line(chain_text(&text, true))?;
        one_line(chain_text(&dh, false))?;
        one_line(chain_text(&raw, true))?;
        one_line(chain_text(&raw, false))?;
    }

    #[test]
    fn logs_never_panic(
        rows in prop::collection::vec(prop::collection::vec(
            prop_oneof![
                any::<f64>().prop_map(|x| format!("{x:?}")),
                (0u32..100).prop_map(|k| format!("{}", f64::from(k) * 0.005)),
                prop::sample::select(TOKENS).prop_map(String::from),
                "\\PC{0,6}",
            ], 0..7), 0..24),
        header in prop::sample::select(vec![
            "t,u1,u2,q1,q2", "\u{feff}t,u1,u2,q1,q2", "\"t\",\"u1\",\"u2\",\"q1\",\"q2\"", "t;u1;u2;q1;q2", "t,u1", "",
        ]),
        delimiter in prop::sample::select(vec![b',', b';', b'\t']),
    ) {
        let settings = stage1_settings();
        let sep = (delimiter as char).to_string();
        let text = std::iter::once(header.to_string()).chain(rows.iter().map(|r| r.join(&sep))).collect::<Vec<_>>().join("\n");
        one_line(log_text(&text, delimiter, &settings))?;
        // A well-formed log of those rows' sizes: the time column regular, the rest arbitrary.
        let regular = std::iter::once("t,u1,u2,q1,q2".to_string())
            .chain(rows.iter().enumerate().map(|(k, r)| {
                let cell = |i: usize| r.get(i).and_then(|c| c.parse::<f64>().ok()).filter(|x| x.is_finite()).unwrap_or(0.0);
                format!("{},{},{},{},{}", k as f64 * 0.005, cell(0), cell(1), cell(2), cell(3))
            }))
            .collect::<Vec<_>>()
            .join("\n");
        one_line(log_text(&regular, b',', &settings))?;
    }
}

#[test]
fn every_built_in_scenario_loads_through_the_entry_point() {
    for name in builtin_scenarios() {
        if let Err(e) = builtin_with_set(name, "duration=1.0") {
            panic!("{name}: {e}")
        }
    }
    chain_text(builtin::get("models/mh24_class.urdf").unwrap(), true).unwrap();
    chain_text(builtin::get("models/planar2_dh.toml").unwrap(), false).unwrap();
}
