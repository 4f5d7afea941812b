//! `dzlab schema` (issue 23): the JSON Schema of the scenario format is valid JSON that closes
//! every table (a misspelt key fails at every level), documents every key, every file under
//! `scenarios/` deserializes into its kind's types (the typed `[reproduce]` and `[montecarlo]`
//! tables included), and `docs/scenario-reference.md` is the reference generated from the schema.
//! CI validates the files against the schema with Python's `jsonschema` (`.ci/schema_check.py`).

use dzlab_sim::json_schema::{DistSpec, DistTable, MonteCarloSpec, reference_markdown, scenario_schema_text};
use dzlab_sim::scenario::parse_toml;
use dzlab_sim::servo_scenario::ServoScenario;
use dzlab_sim::studies::servo_compensation::CompensationSpec;
use dzlab_sim::studies::teleop::ReproduceSpec;
use dzlab_sim::teleop::TeleopScenario;
use dzlab_sim::{Scenario, ScenarioKind};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn schema() -> Value {
    let text = scenario_schema_text();
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("`dzlab schema` is not JSON: {e}"))
}

fn scenario_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenario_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

/// Every object schema with `properties` (`path`, schema), at any depth.
fn objects<'a>(v: &'a Value, path: String, out: &mut Vec<(String, &'a Value)>) {
    match v {
        Value::Object(o) => {
            if o.contains_key("properties") {
                out.push((path.clone(), v));
            }
            for (k, x) in o {
                // `if`/`then`/`else` (the rig's `[reproduce]` by `controller.kind`) constrain the
                // same table their object closes, so they are not tables of their own.
                if !matches!(k.as_str(), "if" | "then" | "else") {
                    objects(x, format!("{path}/{k}"), out);
                }
            }
        }
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| objects(x, format!("{path}/{i}"), out)),
        _ => {}
    }
}

#[test]
fn the_schema_is_json_with_one_root_kind_per_loader() {
    let s = schema();
    assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
    let kinds: Vec<&str> = s["oneOf"].as_array().unwrap().iter().map(|k| k["$ref"].as_str().unwrap()).collect();
    assert_eq!(
        kinds,
        ["#/$defs/Scenario", "#/$defs/TeleopScenario", "#/$defs/ServoScenario", "#/$defs/ServoCompensationStudy"]
    );
    // `[montecarlo]` on the two kinds whose loaders strip it, `[reproduce]` typed on the rig.
    for k in ["Scenario", "TeleopScenario"] {
        assert_eq!(s["$defs"][k]["properties"]["montecarlo"]["$ref"], "#/$defs/MonteCarloSpec", "{k}");
    }
    assert!(s["$defs"]["ServoScenario"]["properties"].get("montecarlo").is_none());
    assert_eq!(s["$defs"]["TeleopScenario"]["properties"]["reproduce"]["$ref"], "#/$defs/ReproduceSpec");
    // … and which of the two forms by the stage, as the loader reads it.
    let rig = &s["$defs"]["TeleopScenario"];
    assert_eq!(rig["if"]["properties"]["controller"]["properties"]["kind"]["const"], "excitation_pd");
    assert_eq!(rig["then"]["properties"]["reproduce"]["$ref"], "#/$defs/Stage1Study");
    assert_eq!(rig["else"]["properties"]["reproduce"]["$ref"], "#/$defs/Stage2Study");
    // No `null` anywhere: TOML has none, an `Option` is an optional key.
    let text = scenario_schema_text();
    assert!(!text.contains("\"null\""), "a nullable type left in the schema");
    // Every `$ref` points at a definition.
    let defs = s["$defs"].as_object().unwrap();
    for r in text.split("\"$ref\": \"#/$defs/").skip(1) {
        let name = &r[..r.find('"').unwrap()];
        assert!(defs.contains_key(name), "$ref to a missing definition {name}");
    }
}

#[test]
fn every_table_refuses_unknown_keys_and_documents_its_keys() {
    let s = schema();
    let mut found = Vec::new();
    objects(&s, "#".into(), &mut found);
    assert!(found.len() > 60, "only {} tables", found.len());
    for (path, obj) in found {
        // `[montecarlo.draws]` maps free-form key paths to distributions: it has no `properties`.
        assert_eq!(obj["additionalProperties"], Value::Bool(false), "{path} accepts unknown keys");
        let props = obj["properties"].as_object().unwrap();
        // An externally tagged variant (`m_tau = { constant = … }`) is described by its variant.
        let variant = props.len() == 1 && obj["description"].is_string();
        for (k, p) in props {
            // A tag's `const` says itself; every other key has a description.
            if p.get("const").is_none() && !variant {
                let d = p["description"].as_str().unwrap_or_default();
                assert!(!d.trim().is_empty(), "{path}: key `{k}` has no description");
            }
        }
    }
    // The tagged enums (`kind = …`) are `oneOf`s of closed variants, each requiring its tag.
    for name in
        ["PlantSpec", "DeadZoneSpec", "ReferenceKindSpec", "DisturbanceKindSpec", "EnvironmentSpec", "ControllerSpec"]
    {
        let variants = s["$defs"][name]["oneOf"].as_array().unwrap_or_else(|| panic!("{name} is not a oneOf"));
        for v in variants {
            assert_eq!(v["additionalProperties"], Value::Bool(false), "{name}");
            assert!(v["required"].as_array().unwrap().iter().any(|r| r == "kind"), "{name}: {v}");
        }
    }
}

#[test]
fn defaults_are_in_the_descriptions() {
    let s = schema();
    let bands = &s["$defs"]["MetricsSpec"]["properties"]["bands"];
    assert_eq!(bands["default"], serde_json::json!([0.05, 0.02]));
    assert!(bands["description"].as_str().unwrap().contains("default `[0.05, 0.02]`"));
    let mc_bound = &s["$defs"]["SmcSpec"]["properties"]["mc_bound"];
    assert_eq!(mc_bound["default"], 2.0);
    // Appended where the doc comment does not say it.
    let description = s["$defs"]["Scenario"]["properties"]["description"]["description"].as_str().unwrap();
    assert!(description.ends_with(" Default: `\"\"` (empty)."), "{description}");
    let unit = s["$defs"]["TimingSpec"]["properties"]["control_period"]["description"].as_str().unwrap();
    assert_eq!(unit, "Controller sample period `T` [s], > 0.");
}

#[test]
fn every_scenario_file_deserializes_into_its_kind() {
    let mut files = Vec::new();
    scenario_files(&root().join("scenarios"), &mut files);
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    let (mut arm, mut rig, mut servo, mut comp) = (0, 0, 0, 0);
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let name = f.display().to_string();
        let mut table: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        if let Some(mc) = table.remove("montecarlo") {
            mc.try_into::<MonteCarloSpec>().unwrap_or_else(|e| panic!("{name}: [montecarlo]: {e}"));
        }
        let text = toml::to_string(&table).unwrap();
        let rel = f.strip_prefix(root().join("scenarios")).unwrap();
        if rel.starts_with("servo/compensation") {
            // Issue 24's compensation study: its study file, and its controllers as arm scenarios.
            if rel.ends_with("study.toml") {
                toml::from_str::<CompensationSpec>(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
            } else {
                parse_toml::<Scenario>(&text, &name, &[]).unwrap();
            }
            comp += 1;
            continue;
        }
        if rel.starts_with("servo") {
            ServoScenario::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
            servo += 1;
            continue;
        }
        match ScenarioKind::detect(&text, &name).unwrap() {
            ScenarioKind::Arm => {
                parse_toml::<Scenario>(&text, &name, &[]).unwrap();
                arm += 1;
            }
            ScenarioKind::Teleop => {
                let sc = TeleopScenario::from_toml_str(&text, &name, &[]).unwrap();
                // `[reproduce]` is read at load as the stage's table (issue 23).
                if let Some(r) = sc.reproduce {
                    let stage1 = name.ends_with("teleop_stage1.toml");
                    assert_eq!(matches!(r, ReproduceSpec::Stage1(_)), stage1, "{name}: [reproduce] of the other stage");
                }
                rig += 1;
            }
        }
    }
    // scenarios/servo/: the two BAM-parameter files, nine fit scenarios, four fitted ones; and
    // scenarios/servo/compensation/: the study file and its three controller files.
    assert!(
        arm >= 15 && rig == 2 && servo == 15 && comp == 4,
        "arm {arm}, rig {rig}, servo {servo}, compensation {comp}"
    );
}

#[test]
fn the_montecarlo_table_type_reads_the_documented_forms() {
    let t: toml::Table = toml::from_str(
        r#"
        [montecarlo.draws]
        "plant.m2" = "uniform(1.5, 2.5)"
        "actuator[0].dead_zone.d_plus" = "normal(13, 2, 9, 17)"
        "plant.l2" = { dist = "lognormal", mu = 0.0, sigma = 0.05, truncate = [0.9, 1.1] }
        "plant.l1" = { dist = "uniform", a = 0.9, b = 1.1 }
        "#,
    )
    .unwrap();
    let mc: MonteCarloSpec = t["montecarlo"].clone().try_into().unwrap();
    assert_eq!(mc.draws["plant.m2"], DistSpec::Text("uniform(1.5, 2.5)".into()));
    assert_eq!(
        mc.draws["plant.l2"],
        DistSpec::Table(DistTable::Lognormal { mu: 0.0, sigma: 0.05, truncate: Some([0.9, 1.1]) })
    );
    assert_eq!(mc.draws["plant.l1"], DistSpec::Table(DistTable::Uniform { a: 0.9, b: 1.1 }));
    // Unknown keys, in the table and in an inline distribution, are refused as `dzlab montecarlo` does.
    for bad in
        ["[montecarlo]\ndraw = {}", "[montecarlo.draws]\n\"plant.m2\" = { dist = \"uniform\", a = 1, b = 2, c = 3 }"]
    {
        let t: toml::Table = toml::from_str(bad).unwrap();
        assert!(t["montecarlo"].clone().try_into::<MonteCarloSpec>().is_err(), "{bad}");
    }
}

#[test]
fn the_committed_reference_is_the_generated_one() {
    let path = root().join("docs/scenario-reference.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    let generated = reference_markdown();
    assert!(generated.contains("## PlantSpec") && generated.contains("| `control_period` |"), "{generated}");
    assert!(
        committed == generated,
        "{} is not the reference generated from the schema: regenerate it with \
         `cargo run --release -p dzlab -- schema --markdown > docs/scenario-reference.md`",
        path.display()
    );
}
