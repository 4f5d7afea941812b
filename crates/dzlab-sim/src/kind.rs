//! # Which kind of scenario a file holds: the front door of every command
//!
//! Every command (`run`, `compare`, `sweep`) first asks [`ScenarioKind::detect`]; the rule is
//! explicit and its failures are one line naming the file, the field and the allowed values:
//!
//! - every file is one schema: `[plant] kind` says what is simulated. `"master_slave"` is study
//!   B's rig of two arms and a delayed channel ([`crate::teleop`]); every other kind is one arm
//!   ([`crate::scenario`]): study A, the chains and study C (`[plant] kind = "two_link_inertial"`,
//!   `[controller] kind = "actor_critic"`, …). A `kind` that is none of them is one line listing
//!   all five; a rig controller on an arm plant (or the reverse) names the plant kind it needs;
//! - a top-level `study` key (study C's files before they joined the schema) or `[mode]` table
//!   (study B's before) is an error that says how to write the file now.

use crate::scenario::{Document, ScenarioError};
use std::path::Path;

/// `[plant] kind` of study B's rig.
pub const RIG_PLANT: &str = "master_slave";
/// `[plant] kind` of one arm ([`crate::scenario::PlantSpec`]).
pub const ARM_PLANTS: [&str; 4] = ["two_link", "two_link_inertial", "urdf", "dh"];
/// `[controller] kind` of the rig ([`crate::teleop::RigControllerKind`]'s names).
pub fn rig_controllers() -> [&'static str; 2] {
    crate::teleop::RigControllerKind::ALL.map(|k| k.as_str())
}
/// `[controller] kind` of one arm ([`crate::scenario::ControllerKind`]'s names).
pub fn arm_controllers() -> Vec<&'static str> {
    crate::scenario::ControllerKind::ALL.iter().map(|k| k.as_str()).collect()
}

/// The kinds of scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioKind {
    /// One arm, its actuators and a controller (studies A and C, URDF/DH chains).
    Arm,
    /// Study B (seed 001): a master–slave rig or its identification stage (`[plant] kind = "master_slave"`).
    Teleop,
}

impl ScenarioKind {
    /// Name in messages.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Arm => "arm",
            Self::Teleop => "teleop",
        }
    }

    /// The kind of a scenario text (`file` names it in errors). A TOML syntax error is reported
    /// here, with its position.
    pub fn detect(text: &str, file: &str) -> Result<Self, ScenarioError> {
        Self::of(&Document::parse(text, file)?)
    }

    /// The kind of a parsed scenario file (its positions give the `line:col` of a wrong `kind`).
    pub fn of(doc: &Document) -> Result<Self, ScenarioError> {
        let (text, file, table) = (doc.text(), doc.file(), doc.table());
        if let Some(v) = table.get("study") {
            return Err(ScenarioError::Invalid {
                file: file.into(),
                field: "study".into(),
                value: v.to_string(),
                allowed: "no `study` key: study C's files are arm scenarios now ([plant] kind = \"two_link_inertial\", \
                          [timing] integration, [disturbance] kind = \"state_cos\", [controller] kind = \"actor_critic\" | \
                          \"discrete_pd\" | \"robust_sat\"; see scenarios/ac_*.toml)"
                    .into(),
            });
        }
        if let Some(v) = table.get("mode") {
            return Err(ScenarioError::Invalid {
                file: file.into(),
                field: "mode".into(),
                value: if v.is_table() { "a table".into() } else { v.to_string() },
                allowed: "no `[mode]` table: study B's files are scenarios of the one schema now ([plant] kind = \"master_slave\", \
                          [actuator] with [[actuator.master]]/[[actuator.slave]], [initial] q, [controller] kind = \
                          \"excitation_pd\" with [[reference]] and [estimator], or \"teleop_passivity\" with [channel], \
                          [operator], [environment], [metrics]; see scenarios/teleop_stage*.toml)"
                    .into(),
            });
        }
        let plant_kind = table.get("plant").and_then(|p| p.get("kind")).and_then(|k| k.as_str());
        let controller_kind = table.get("controller").and_then(|c| c.get("kind")).and_then(|k| k.as_str());
        // A wrong `kind` is reported here, where both schemas' kinds are known, at its line and
        // column (serde's own message would list one schema's kinds only).
        let wrong = |table_name: &str, value: &str, allowed: String| {
            let message = format!("`{table_name}.kind` = {value:?}: allowed {allowed}");
            match kind_position(text, table_name) {
                Some((l, c)) => ScenarioError::Parse { file: file.into(), location: format!(":{l}:{c}"), message },
                None => ScenarioError::Invalid {
                    file: file.into(),
                    field: format!("{table_name}.kind"),
                    value: format!("{value:?}"),
                    allowed,
                },
            }
        };
        let (arm_controllers, rig_controllers) = (arm_controllers(), rig_controllers());
        let list = |ks: &[&str]| ks.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
        let kind = match plant_kind {
            Some(RIG_PLANT) => Self::Teleop,
            Some(k) if !ARM_PLANTS.contains(&k) => {
                return Err(wrong(
                    "plant",
                    k,
                    format!("one of {} (one arm) or `{RIG_PLANT}` (study B's master-slave rig)", list(&ARM_PLANTS)),
                ));
            }
            _ => Self::Arm,
        };
        let Some(ck) = controller_kind else { return Ok(kind) };
        let rig_controller = rig_controllers.contains(&ck);
        if !rig_controller && !arm_controllers.contains(&ck) {
            return Err(wrong(
                "controller",
                ck,
                format!(
                    "one of {} (one arm) or {} (study B's rig, [plant] kind = \"{RIG_PLANT}\")",
                    list(&arm_controllers),
                    list(&rig_controllers)
                ),
            ));
        }
        if kind == Self::Arm && rig_controller {
            return Err(wrong(
                "controller",
                ck,
                format!(
                    "a controller of one arm with [plant] kind = {:?} ({}); {} need [plant] kind = \"{RIG_PLANT}\"",
                    plant_kind.unwrap_or("?"),
                    list(&arm_controllers),
                    list(&rig_controllers).replace(", ", " and ")
                ),
            ));
        }
        if kind == Self::Teleop && !rig_controller {
            return Err(wrong(
                "controller",
                ck,
                format!(
                    "`excitation_pd` (stage 1) or `teleop_passivity` (stage 2) with [plant] kind = \"{RIG_PLANT}\"; \
                     the one-arm controllers need an arm plant ({})",
                    list(&ARM_PLANTS)
                ),
            ));
        }
        Ok(kind)
    }

    /// The kind of the file at `path`.
    pub fn of_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = crate::file::read_scenario(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::detect(&text, &file)
    }
}

/// Line and column (1-based) of the value of `kind` in the table `[table]` of `text`, when the file
/// writes it as `kind = …` under that header.
fn kind_position(text: &str, table: &str) -> Option<(usize, usize)> {
    let header = format!("[{table}]");
    let mut inside = false;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with('[') {
            inside = t.split('#').next().is_some_and(|h| h.trim().replace(' ', "") == header);
            continue;
        }
        if inside && let Some(rest) = t.strip_prefix("kind") {
            let after = rest.trim_start();
            if let Some(v) = after.strip_prefix('=') {
                let col = line.len() - v.trim_start().len() + 1;
                return Some((i + 1, col));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tags serde lists for an unknown variant of `T` (`expected `a` or `b``, `expected one
    /// of `a`, `b`, `c``), in order.
    fn serde_tags<T: serde::de::DeserializeOwned + std::fmt::Debug>(toml: &str) -> Vec<String> {
        let e = toml::from_str::<T>(toml).unwrap_err().to_string();
        let list = e.split("unknown variant `nope`, expected ").nth(1).unwrap_or_else(|| panic!("no tag list in {e}"));
        let list = list.lines().next().unwrap().trim_start_matches("one of ");
        list.split(", ").flat_map(|t| t.split(" or ")).map(|t| t.trim().trim_matches('`').to_string()).collect()
    }

    /// The plant kinds listed here are exactly the arm loader's `[plant]` tags (less
    /// `same_as_plant`, which only `[controller.nominal] plant` takes), and the controller name
    /// lists are exactly their schemas' tags, in order, each round-tripping through serde.
    #[test]
    fn the_kind_lists_are_the_schemas() {
        let plants = serde_tags::<crate::scenario::PlantSpec>("kind = \"nope\"");
        let mut expected: Vec<String> = ARM_PLANTS.iter().map(|k| k.to_string()).collect();
        expected.push("same_as_plant".into());
        assert_eq!(plants, expected);
        for k in ARM_PLANTS {
            let e = toml::from_str::<crate::scenario::PlantSpec>(&format!("kind = \"{k}\"")).unwrap_err().to_string();
            assert!(!e.contains("unknown variant"), "{k}: {e}");
        }
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct Arm {
            kind: crate::scenario::ControllerKind,
        }
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct Rig {
            kind: crate::teleop::RigControllerKind,
        }
        assert_eq!(serde_tags::<Arm>("kind = \"nope\""), arm_controllers().to_vec());
        assert_eq!(serde_tags::<Rig>("kind = \"nope\""), rig_controllers().to_vec());
        for &k in crate::scenario::ControllerKind::ALL {
            let v: crate::scenario::ControllerKind = toml::Value::String(k.as_str().into()).try_into().unwrap();
            assert_eq!(v, k);
        }
        for k in crate::teleop::RigControllerKind::ALL {
            let v: crate::teleop::RigControllerKind = toml::Value::String(k.as_str().into()).try_into().unwrap();
            assert_eq!(v, k);
        }
    }

    #[test]
    fn kinds_are_told_apart_and_a_study_key_is_named() {
        assert_eq!(ScenarioKind::detect("name = \"a\"\n", "f").unwrap(), ScenarioKind::Arm);
        assert_eq!(ScenarioKind::detect("[plant]\nkind = \"master_slave\"\n", "f").unwrap(), ScenarioKind::Teleop);
        assert_eq!(ScenarioKind::detect("[plant]\nkind = \"dh\"\n", "f").unwrap(), ScenarioKind::Arm);
        let e = ScenarioKind::detect("[mode]\nkind = \"x\"\n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml: `mode` = a table: allowed no `[mode]` table"), "{e}");
        assert!(e.contains("[plant] kind = \"master_slave\""), "{e}");
        let e = ScenarioKind::detect("[plant]\nkind = \"master_slav\"\n", "f.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            "f.toml:2:8: `plant.kind` = \"master_slav\": allowed one of `two_link`, `two_link_inertial`, `urdf`, `dh` \
             (one arm) or `master_slave` (study B's master-slave rig)"
        );
        let e = ScenarioKind::detect("plant = { kind = \"x\" }\n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml: `plant.kind` = \"x\": allowed one of `two_link`"), "{e}");
        let e =
            ScenarioKind::detect("[plant]\nkind = \"two_link\"\n[controller]\nkind = \"teleop_passivity\"\n", "f.toml")
                .unwrap_err()
                .to_string();
        assert!(
            e.starts_with("f.toml:4:8: `controller.kind` = \"teleop_passivity\": allowed a controller of one arm"),
            "{e}"
        );
        assert!(e.contains("`excitation_pd` and `teleop_passivity` need [plant] kind = \"master_slave\""), "{e}");
        let e = ScenarioKind::detect("[plant]\nkind = \"master_slave\"\n[controller]\nkind = \"rasmc\"\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml:4:8: `controller.kind` = \"rasmc\": allowed `excitation_pd` (stage 1)"), "{e}");
        let e = ScenarioKind::detect("[plant]\nkind = \"dh\"\n[controller]\nkind = \"rasmcc\"\n", "f.toml")
            .unwrap_err()
            .to_string();
        // The arm kinds are the registry's (`scenario::controllers`), in its order: the papers' six first.
        let arms = arm_controllers().iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
        assert!(arms.starts_with("`pd`, `smc`, `rasmc`, `discrete_pd`, `robust_sat`, `actor_critic`"), "{arms}");
        assert_eq!(
            e,
            format!(
                "f.toml:4:8: `controller.kind` = \"rasmcc\": allowed one of {arms} (one arm) or `excitation_pd`, \
                 `teleop_passivity` (study B's rig, [plant] kind = \"master_slave\")"
            )
        );
        let e = ScenarioKind::detect("study = \"actor_critic\"\n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml: `study` = \"actor_critic\": allowed no `study` key"), "{e}");
        assert!(e.contains("[controller] kind = \"actor_critic\""), "{e}");
        assert!(!e.contains('\n'));
        let e = ScenarioKind::detect("name = \n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml:1:"), "{e}");
    }
}
