//! # The scenario format as JSON Schema (`dzlab schema`) and its generated reference
//!
//! [`scenario_schema`] is a JSON Schema (draft 2020-12) of every scenario file dzlab reads: one
//! arm ([`Scenario`]), study B's master–slave rig ([`TeleopScenario`], with its typed
//! `[reproduce]` table, [`ReproduceSpec`](crate::studies::teleop::ReproduceSpec)), a servo replay ([`ServoScenario`],
//! `scenarios/servo/*.toml`) or study D's study file ([`CompensationSpec`],
//! `scenarios/servo/compensation/study.toml`); the arm and rig files may carry the `[montecarlo]` table of
//! `dzlab montecarlo` ([`MonteCarloSpec`]). It is derived from the serde types themselves
//! (`schemars`), so it follows them: every table is `additionalProperties: false` (the loaders'
//! `deny_unknown_fields`), a choice of `kind` is a `oneOf` of its variants, and each key's
//! description is its doc comment (unit, range) with its default appended where it has one.
//!
//! Editors that read JSON Schema for TOML (taplo, VS Code's Even Better TOML) complete and check a
//! file under `scenarios/` that starts with `#:schema ../target/dzlab-scenario.schema.json` (after
//! `dzlab schema > target/dzlab-scenario.schema.json`; the path is relative to the TOML file). [`reference_markdown`] is `docs/scenario-reference.md`,
//! generated from the same schema (a test keeps the committed file equal to it).

use crate::Scenario;
use crate::servo_scenario::ServoScenario;
use crate::studies::servo_compensation::CompensationSpec;
use crate::teleop::TeleopScenario;
use schemars::JsonSchema;
use schemars::generate::SchemaSettings;
use serde::Deserialize;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// `[montecarlo]`: the distributions of `dzlab montecarlo` (`dzlab run`, `sweep` and `compare`
/// strip the table and ignore it). Schema only: `dzlab montecarlo` reads the table itself, with
/// exactly these rules.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloSpec {
    /// `[montecarlo.draws]`: key path (as for `--set`: `plant.m2`, `actuator[0].dead_zone.d_plus`,
    /// `controller.sliding.ks[1]`; a number the scenario has) → its distribution. Absent: no
    /// distribution from the file (`--draw KEY=DIST` gives them).
    #[serde(default)]
    pub draws: BTreeMap<String, DistSpec>,
}

/// One distribution of `[montecarlo.draws]`: the string form or an inline table.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum DistSpec {
    /// `"uniform(a, b)"` (finite `a < b`), `"normal(mu, sigma)"`, `"lognormal(mu, sigma)"`
    /// (finite `mu`, finite `sigma > 0`, of the underlying normal for a lognormal), the last two
    /// optionally truncated, `"normal(mu, sigma, lo, hi)"` (`lo < hi`, `lo ≥ 0` for a lognormal,
    /// the interval holding at least 0.1 % of the distribution; values outside are redrawn).
    Text(#[schemars(pattern(r"^\s*(uniform|normal|lognormal)\s*\(.*\)\s*$"))] String),
    /// `{ dist = "…", … }`.
    Table(DistTable),
}

/// `{ dist = "uniform" | "normal" | "lognormal", … }` in `[montecarlo.draws]`.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistTable {
    /// Uniform on `[a, b)`.
    Uniform {
        /// Lower bound (finite, `< b`), in the key's unit.
        a: f64,
        /// Upper bound (finite, `> a`), in the key's unit.
        b: f64,
    },
    /// Normal `N(mu, sigma)`.
    Normal {
        /// Mean (finite), in the key's unit.
        mu: f64,
        /// Standard deviation (finite, > 0), in the key's unit.
        sigma: f64,
        /// `[lo, hi]`, `lo < hi`: values outside are redrawn (the interval must hold at least
        /// 0.1 % of the distribution). Absent: not truncated.
        #[serde(default)]
        truncate: Option<[f64; 2]>,
    },
    /// `exp(N(mu, sigma))`.
    Lognormal {
        /// Mean of the underlying normal (finite).
        mu: f64,
        /// Standard deviation of the underlying normal (finite, > 0).
        sigma: f64,
        /// `[lo, hi]` of the value, `0 ≤ lo < hi` (at least 0.1 % of the distribution). Absent:
        /// not truncated.
        #[serde(default)]
        truncate: Option<[f64; 2]>,
    },
}

/// The JSON Schema of a scenario file (see the module doc).
pub fn scenario_schema() -> Value {
    let mut g = SchemaSettings::draft2020_12().into_generator();
    let kinds = [
        g.subschema_for::<Scenario>(),
        g.subschema_for::<TeleopScenario>(),
        g.subschema_for::<ServoScenario>(),
        g.subschema_for::<CompensationSpec>(),
    ];
    let montecarlo = g.subschema_for::<MonteCarloSpec>();
    let mut defs = g.take_definitions(true);
    // `[montecarlo]` is cut out of the text before the arm and rig loaders see it
    // (`dzlab::any::strip_montecarlo`); the servo loader does not take it.
    for name in ["Scenario", "TeleopScenario"] {
        let props = defs
            .get_mut(name)
            .and_then(|d| d.get_mut("properties"))
            .and_then(Value::as_object_mut)
            .unwrap_or_else(|| panic!("$defs/{name} has properties"));
        let mut mc = montecarlo.clone().to_value();
        mc["description"] = "`[montecarlo]`: the distributions of `dzlab montecarlo` (optional; ignored by the other \
                             commands)."
            .into();
        props.insert("montecarlo".into(), mc);
    }
    // `[reproduce]` of a rig file is the stage's table, as the loader reads it
    // (`TeleopScenario::from_document`): the properties say "either", this says which.
    let rig = defs.get_mut("TeleopScenario").and_then(Value::as_object_mut).expect("$defs/TeleopScenario");
    let reproduce = |def: &str| json!({"properties": {"reproduce": {"$ref": format!("#/$defs/{def}")}}});
    rig.insert(
        "if".into(),
        json!({"properties": {"controller": {"properties": {"kind": {"const": "excitation_pd"}}, "required": ["kind"]}}, "required": ["controller"]}),
    );
    rig.insert("then".into(), reproduce("Stage1Study"));
    rig.insert("else".into(), reproduce("Stage2Study"));
    let mut root = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "dzlab scenario",
        "description": "A dzlab scenario file (TOML): one arm (studies A and C, URDF/DH chains), study B's \
                        master-slave rig ([plant] kind = \"master_slave\"), a servo replay \
                        (scenarios/servo/*.toml) or the servo compensation study of `dzlab reproduce \
                        servo` (scenarios/servo/compensation/study.toml). Generated by `dzlab schema`.",
        "oneOf": kinds.map(|k| k.to_value()),
        "$defs": defs,
    });
    tidy(&mut root);
    root
}

/// The schema as `dzlab schema` prints it (pretty JSON, keys sorted, a final newline).
pub fn scenario_schema_text() -> String {
    let mut s = serde_json::to_string_pretty(&scenario_schema()).expect("a JSON value serialises");
    s.push('\n');
    s
}

/// TOML has no null: `Option` fields are optional keys, not nullable ones. Descriptions lose
/// rustdoc's escapes and link brackets, and get their default appended.
fn tidy(v: &mut Value) {
    match v {
        Value::Array(a) => a.iter_mut().for_each(tidy),
        Value::Object(o) => {
            if let Some(Value::Array(types)) = o.get_mut("type") {
                types.retain(|t| t != "null");
                if types.len() == 1 {
                    let t = types.remove(0);
                    o.insert("type".into(), t);
                }
            }
            if let Some(Value::Array(any)) = o.get_mut("anyOf") {
                any.retain(|s| s.get("type").is_none_or(|t| t != "null"));
                if any.len() == 1 {
                    let Some(Value::Object(only)) = o.remove("anyOf").map(|mut a| a[0].take()) else {
                        unreachable!("one schema left")
                    };
                    for (k, x) in only {
                        o.entry(k).or_insert(x);
                    }
                }
            }
            if o.get("default").is_some_and(Value::is_null) {
                o.remove("default");
            }
            if let Some(Value::String(d)) = o.get_mut("description") {
                *d = clean_doc(d);
            }
            if let Some(default) = o.get("default").cloned() {
                let shown = default_text(&default);
                if let Some(Value::String(d)) = o.get_mut("description")
                    && !d.to_lowercase().contains("default")
                {
                    d.push_str(&format!(" Default: {shown}."));
                }
            }
            o.values_mut().for_each(tidy);
        }
        _ => {}
    }
}

/// A default as TOML would write it (`1`, `"csv"`, `[0.05, 0.02]`, `{ … }`).
fn default_text(v: &Value) -> String {
    match v {
        Value::Array(a) if a.is_empty() => "`[]` (none)".into(),
        Value::String(s) if s.is_empty() => "`\"\"` (empty)".into(),
        Value::Object(o) => {
            let parts: Vec<String> = o.iter().map(|(k, x)| format!("{k} = {}", toml_text(x))).collect();
            format!("`{{ {} }}`", parts.join(", "))
        }
        other => format!("`{}`", toml_text(other)),
    }
}

fn toml_text(v: &Value) -> String {
    match v {
        Value::Array(a) => format!("[{}]", a.iter().map(toml_text).collect::<Vec<_>>().join(", ")),
        Value::Object(_) => default_text(v).trim_matches('`').to_string(),
        other => other.to_string(),
    }
}

/// A doc comment as plain Markdown: `\[s\]` → `[s]`, ``[`X`](path)`` and ``[`X`]`` → `` `X` ``,
/// and the lines of a paragraph joined (paragraph breaks, list items and fences kept).
fn clean_doc(d: &str) -> String {
    let mut joined = String::with_capacity(d.len());
    for (i, line) in d.split('\n').enumerate() {
        let t = line.trim_start();
        if i > 0 {
            let keep = t.is_empty() || joined.ends_with('\n') || t.starts_with("- ") || t.starts_with("```");
            joined.push(if keep { '\n' } else { ' ' });
        }
        joined.push_str(line);
    }
    let d = joined.replace("\\[", "\u{0}").replace("\\]", "\u{1}");
    let mut out = String::with_capacity(d.len());
    let mut rest = d.as_str();
    while let Some(i) = rest.find("[`") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        match after.find("`]") {
            Some(j) if !after[..j + 1].contains(['[', ']']) => {
                out.push_str(&after[..j + 1]);
                rest = &after[j + 2..];
                if rest.starts_with('(')
                    && let Some(k) = rest.find(')')
                {
                    rest = &rest[k + 1..];
                }
            }
            _ => {
                out.push('[');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out.replace('\u{0}', "[").replace('\u{1}', "]")
}

/// `docs/scenario-reference.md`: every table of [`scenario_schema`], its keys with type,
/// whether required (or the default) and description.
pub fn reference_markdown() -> String {
    let schema = scenario_schema();
    let defs = schema["$defs"].as_object().expect("$defs");
    let mut md = String::new();
    md.push_str(
        "# Scenario file reference\n\n\
         <!-- Generated by `dzlab schema --markdown` from the JSON Schema of `dzlab schema`; do not edit by hand \
         (crates/dzlab-sim/tests/scenario_schema.rs checks it is current). -->\n\n",
    );
    md.push_str(&schema["description"].as_str().unwrap_or_default().replace("Generated by `dzlab schema`.", ""));
    md.push_str(
        "\n\nEvery table refuses keys it does not list. A file is one of the root kinds below; a \
         key's type links to the table it holds. Units and ranges are in each description; the \
         loader checks the ranges (one error naming the file, the key and the allowed range).\n\n",
    );
    md.push_str("Root kinds:\n\n");
    for k in schema["oneOf"].as_array().expect("oneOf") {
        let name = ref_name(k).expect("root kinds are $refs");
        let _ = writeln!(md, "- [{name}](#{}): {}", anchor(name), first_sentence(&defs[name]));
    }
    md.push('\n');
    // Every definition once, in the order they are reached from the roots (depth first).
    let mut order = Vec::new();
    for k in schema["oneOf"].as_array().expect("oneOf") {
        visit(k, defs, &mut order);
    }
    for name in &order {
        let def = &defs[name.as_str()];
        let _ = writeln!(md, "## {name}\n");
        if let Some(d) = def["description"].as_str() {
            let _ = writeln!(md, "{d}\n");
        }
        if def.get("properties").is_some() {
            table(&mut md, def);
        } else if let Some(variants) = def.get("oneOf").or_else(|| def.get("anyOf")).and_then(Value::as_array) {
            let tag = variants.iter().find_map(|v| tag_of(v).map(|(t, _)| t));
            let what = if def.get("oneOf").is_some() { "exactly one of" } else { "one of" };
            let _ = writeln!(md, "{}:\n", tag.map_or(format!("Written as {what}"), |t| format!("By `{t}`")));
            for v in variants {
                match tag_of(v) {
                    Some((t, value)) => {
                        let _ = writeln!(md, "### {name}: `{t} = \"{value}\"`\n");
                        if let Some(d) = v["description"].as_str() {
                            let _ = writeln!(md, "{d}\n");
                        }
                        table(&mut md, v);
                    }
                    None => {
                        let _ = writeln!(md, "- {}{}", type_text(v), desc_suffix(v));
                    }
                }
            }
            if tag.is_none() {
                md.push('\n');
            }
        } else {
            let _ = writeln!(md, "Type: {}\n", type_text(def));
        }
    }
    while md.ends_with("\n\n") {
        md.pop();
    }
    md
}

fn desc_suffix(v: &Value) -> String {
    v["description"].as_str().map_or(String::new(), |d| format!(": {d}"))
}

/// `(tag key, value)` of a variant of an internally tagged enum (`kind = "two_link"`).
fn tag_of(v: &Value) -> Option<(&str, &str)> {
    let props = v.get("properties")?.as_object()?;
    let required = v.get("required")?.as_array()?;
    props.iter().find_map(|(k, p)| {
        let c = p.get("const")?.as_str()?;
        required.iter().any(|r| r == k.as_str()).then_some((k.as_str(), c))
    })
}

fn table(md: &mut String, obj: &Value) {
    let Some(props) = obj.get("properties").and_then(Value::as_object) else {
        md.push_str("No keys.\n\n");
        return;
    };
    let required: Vec<&str> = obj
        .get("required")
        .and_then(Value::as_array)
        .map_or(Vec::new(), |r| r.iter().filter_map(Value::as_str).collect());
    let tag = tag_of(obj).map(|(t, _)| t);
    if props.keys().all(|k| Some(k.as_str()) == tag) {
        md.push_str("No other keys.\n\n");
        return;
    }
    md.push_str("| key | type | required | description |\n| --- | --- | --- | --- |\n");
    for k in key_order(obj) {
        let (k, p) = (k.as_str(), &props[k.as_str()]);
        if Some(k) == tag {
            continue;
        }
        let req = if required.contains(&k) {
            "yes".to_string()
        } else if let Some(d) = p.get("default") {
            format!("no (default {})", default_text(d))
        } else {
            "no".to_string()
        };
        let desc = p["description"].as_str().unwrap_or_default();
        let _ = writeln!(md, "| `{k}` | {} | {req} | {} |", type_text(p), cell(desc));
    }
    md.push('\n');
}

/// The keys of an object schema: the required ones first, in the order of the type's fields
/// (`required` keeps it), then the optional ones by name.
fn key_order(obj: &Value) -> Vec<String> {
    let Some(props) = obj.get("properties").and_then(Value::as_object) else { return Vec::new() };
    let required: Vec<String> = obj.get("required").and_then(Value::as_array).map_or(Vec::new(), |r| {
        r.iter().filter_map(Value::as_str).filter(|k| props.contains_key(*k)).map(String::from).collect()
    });
    let optional = props.keys().filter(|k| !required.contains(k)).cloned().collect::<Vec<_>>();
    required.into_iter().chain(optional).collect()
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// A subschema's type in words, with links to the definitions it names.
fn type_text(s: &Value) -> String {
    if let Some(name) = ref_name(s) {
        return format!("[{name}](#{})", anchor(name));
    }
    if let Some(c) = s.get("const") {
        return format!("`{c}`");
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array) {
        return e.iter().map(|x| format!("`{x}`")).collect::<Vec<_>>().join(" \\| ");
    }
    for k in ["oneOf", "anyOf"] {
        if let Some(a) = s.get(k).and_then(Value::as_array) {
            return a.iter().map(type_text).collect::<Vec<_>>().join(" or ");
        }
    }
    match s.get("type").and_then(Value::as_str) {
        Some("array") => {
            let n = match (s.get("minItems"), s.get("maxItems")) {
                (Some(a), Some(b)) if a == b => format!("{a} × "),
                _ => String::new(),
            };
            match s.get("items").or_else(|| s.get("prefixItems").and_then(|p| p.get(0))) {
                Some(i) => format!("array of {n}{}", type_text(i)),
                None => "array".into(),
            }
        }
        Some("object") => match (s.get("additionalProperties"), s.get("properties").and_then(Value::as_object)) {
            (Some(v), _) if v.is_object() => format!("table of {}", type_text(v)),
            // An externally tagged variant, `{ constant = … }`.
            (_, Some(p)) if p.len() == 1 => {
                let (k, v) = p.iter().next().expect("one key");
                format!("table `{{ {k} = … }}`, `{k}`: {}", type_text(v))
            }
            _ => "table".into(),
        },
        Some("string") => match s.get("pattern") {
            Some(p) => format!("string matching `{}`", p.as_str().unwrap_or_default()),
            None => "string".into(),
        },
        Some("integer") => match s.get("minimum").and_then(Value::as_f64) {
            Some(m) if m >= 0.0 => "integer ≥ 0".into(),
            _ => "integer".into(),
        },
        Some(t) => t.to_string(),
        None => "any".into(),
    }
}

fn ref_name(s: &Value) -> Option<&str> {
    s.get("$ref")?.as_str()?.strip_prefix("#/$defs/")
}

fn anchor(name: &str) -> String {
    name.to_lowercase()
}

fn first_sentence(def: &Value) -> String {
    let d = def["description"].as_str().unwrap_or_default();
    match d.find(". ") {
        Some(i) => d[..=i].to_string(),
        None => d.to_string(),
    }
}

fn visit(s: &Value, defs: &Map<String, Value>, order: &mut Vec<String>) {
    match s {
        Value::Object(o) => {
            if let Some(name) = ref_name(s) {
                if !order.iter().any(|n| n == name) {
                    order.push(name.to_string());
                    if let Some(d) = defs.get(name) {
                        visit(d, defs, order);
                    }
                }
                return;
            }
            // The keys of a table in the reference's order (required first), then the rest.
            if let Some(props) = o.get("properties").and_then(Value::as_object) {
                for k in key_order(s) {
                    visit(&props[k.as_str()], defs, order);
                }
            }
            for (k, v) in o {
                if k != "$defs" && k != "properties" {
                    visit(v, defs, order);
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|v| visit(v, defs, order)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doc_escapes_and_links_become_plain_markdown() {
        assert_eq!(clean_doc(r"Period \[s\] > 0, in [0, 1)"), "Period [s] > 0, in [0, 1)");
        assert_eq!(clean_doc("see [`InertiaPolicy`] and [`f`](super::f)."), "see `InertiaPolicy` and `f`.");
        assert_eq!(clean_doc("`[k_p, k_o]` gains"), "`[k_p, k_o]` gains");
        assert_eq!(clean_doc("one\ntwo\n\nthree:\n- a\n- b"), "one two\n\nthree:\n- a\n- b");
    }

    #[test]
    fn defaults_are_written_as_toml() {
        assert_eq!(default_text(&json!([0.05, 0.02])), "`[0.05, 0.02]`");
        assert_eq!(
            default_text(&json!({"format": "csv", "trace_every": 1})),
            "`{ format = \"csv\", trace_every = 1 }`"
        );
        assert_eq!(default_text(&json!("")), "`\"\"` (empty)");
    }
}
