//! Overrides of a scenario: `--set key.path=value` (edits of the parsed TOML table before the
//! schema reads it, here) and `--draw KEY=DIST` with `[montecarlo.draws]` (the distributions whose
//! draws become `--set` overrides, [`draw`]).

pub mod draw;

/// Why a `--set key.path=value` assignment cannot be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OverrideError {
    /// No `=`.
    #[error("expected key=value")]
    NoEquals,
    /// An empty segment in the key path.
    #[error("bad key path `{0}`")]
    BadPath(String),
    /// `name[i]` with a bad index.
    #[error("bad index in `{0}`")]
    BadIndex(String),
    /// A path segment that is not a table.
    #[error("`{0}` is not a table")]
    NotATable(String),
    /// An index into something that is not an array.
    #[error("`{0}` is not an array")]
    NotAnArray(String),
    /// A value that starts like a TOML number, string, array or inline table and does not parse
    /// as one (a bare word is taken as a string; this is not one).
    #[error(
        "`{raw}` is not a TOML value ({reason}); write numbers as 1.5 or 2e-3, arrays as [1, 2], tables as {{ key = 1 }}, strings as \"text\""
    )]
    BadValue {
        /// The value as given.
        raw: String,
        /// The TOML parser's message, first line.
        reason: String,
    },
    /// An index past the end.
    #[error("index {index} out of range for `{name}` (length {len})")]
    OutOfRange {
        /// The array.
        name: String,
        /// The index given.
        index: usize,
        /// Its length.
        len: usize,
    },
}

/// Applies one `key.path=value` assignment to a TOML table. Path segments are table keys or
/// `name[i]` for arrays; the value is parsed as TOML (a bare word is taken as a string).
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), OverrideError> {
    let (key, raw) = assignment.split_once('=').ok_or(OverrideError::NoEquals)?;
    /// `v = <raw>`, read as one TOML key-value pair.
    #[derive(serde::Deserialize)]
    struct One {
        v: toml::Value,
    }
    let raw = raw.trim();
    let value = match toml::from_str::<One>(&format!("v = {raw}")) {
        Ok(One { v }) => v,
        // A value that starts like a number, a quoted string, an array or an inline table was
        // meant as TOML: say why it is not, rather than take it as a string the schema then
        // refuses with "invalid type: string".
        Err(e) if raw.starts_with(|c: char| c.is_ascii_digit() || "+-.[{\"'".contains(c)) => {
            let reason = e.message().lines().next().unwrap_or("").trim().to_string();
            return Err(OverrideError::BadValue { raw: raw.to_string(), reason });
        }
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let segments: Vec<&str> = key.trim().split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(OverrideError::BadPath(key.to_string()));
    }
    let mut cur: &mut toml::Table = table;
    for (i, seg) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => {
                let idx: usize = rest
                    .strip_suffix(']')
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| OverrideError::BadIndex(seg.to_string()))?;
                (n, Some(idx))
            }
            None => (*seg, None),
        };
        match index {
            None if last => {
                cur.insert(name.to_string(), value);
                return Ok(());
            }
            None => {
                let entry = cur.entry(name.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
                cur = entry.as_table_mut().ok_or_else(|| OverrideError::NotATable(name.to_string()))?;
            }
            Some(idx) => {
                let arr = cur
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| OverrideError::NotAnArray(name.to_string()))?;
                let len = arr.len();
                let slot = arr.get_mut(idx).ok_or_else(|| OverrideError::OutOfRange {
                    name: name.to_string(),
                    index: idx,
                    len,
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot.as_table_mut().ok_or_else(|| OverrideError::NotATable(format!("{name}[{idx}]")))?;
            }
        }
    }
    Ok(())
}

/// The value a `--set` key path names in `table` (segments as for [`apply_override`]:
/// table keys, `name[i]` for array elements), if every segment exists and every index is in range.
pub fn get_key<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let key = key.trim();
    if key.is_empty() {
        return None;
    }
    let mut cur = Some(table);
    let mut value = None;
    for seg in key.split('.') {
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => (n, Some(rest.strip_suffix(']').and_then(|s| s.parse::<usize>().ok())?)),
            None => (seg, None),
        };
        let mut v = cur?.get(name);
        if let Some(i) = index {
            v = v.and_then(|v| v.as_array()).and_then(|a| a.get(i));
        }
        let v = v?;
        value = Some(v);
        cur = v.as_table();
    }
    value
}

/// Whether the key path of a `--set` assignment (the part before `=`, or the whole string when it
/// has none) names a value present in `table` ([`get_key`]). `controller.estimator.k2` is present
/// in a RASMC scenario, not in a PD one (no `[controller.estimator]`).
pub fn has_key(table: &toml::Table, assignment: &str) -> bool {
    get_key(table, assignment.split_once('=').map_or(assignment, |(k, _)| k)).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    const TEXT: &str = "duration = 1.0\n[controller]\nkind = \"pd\"\n[controller.pd]\nkp = [1.0, 2.0, 3.0]\n\
                        [[actuator]]\nsaturation = 5.0\n[[actuator]]\nsaturation = 6.0\n";

    #[test]
    fn an_index_edits_that_element_only() {
        let mut t = table(TEXT);
        apply_override(&mut t, "controller.pd.kp[1]=20").unwrap();
        assert_eq!(t["controller"]["pd"]["kp"], toml::Value::Array(vec![1.0.into(), 20.into(), 3.0.into()]));
        apply_override(&mut t, "actuator[1].saturation = 60.5").unwrap();
        assert_eq!(t["actuator"][0]["saturation"], toml::Value::Float(5.0));
        assert_eq!(t["actuator"][1]["saturation"], toml::Value::Float(60.5));
        assert_eq!(get_key(&t, "actuator[1].saturation"), Some(&toml::Value::Float(60.5)));
    }

    #[test]
    fn values_are_toml_and_a_bare_word_is_a_string() {
        let mut t = table(TEXT);
        apply_override(&mut t, "controller.kind=smc").unwrap();
        assert_eq!(t["controller"]["kind"], toml::Value::String("smc".into()));
        apply_override(&mut t, "controller.kind=\"rasmc\"").unwrap();
        assert_eq!(t["controller"]["kind"], toml::Value::String("rasmc".into()));
        apply_override(&mut t, "sensor.ppr=5000").unwrap();
        assert_eq!(t["sensor"]["ppr"], toml::Value::Integer(5000), "a missing table is created");
        apply_override(&mut t, "initial.q=[0.5, -0.5]").unwrap();
        assert_eq!(t["initial"]["q"], toml::Value::Array(vec![0.5.into(), (-0.5).into()]));
        apply_override(&mut t, "duration=true").unwrap();
        assert_eq!(t["duration"], toml::Value::Boolean(true));
    }

    #[test]
    fn a_value_meant_as_toml_that_is_not_is_an_error_naming_it() {
        let mut t = table(TEXT);
        let before = t.clone();
        for a in ["plant.locked={head_pan=1e999}", "initial.q=[0.5, ", "duration=1.5.2", "name=\"open"] {
            match apply_override(&mut t, a) {
                Err(OverrideError::BadValue { raw, reason }) => {
                    assert_eq!(raw, a.split_once('=').unwrap().1.trim(), "{a}");
                    assert!(!reason.is_empty(), "{a}: the parser's reason is kept");
                }
                other => panic!("{a}: {other:?}"),
            }
        }
        assert_eq!(t, before, "nothing applied");
        // A bare word (no digit, sign, quote or bracket first) is still a string.
        apply_override(&mut t, "controller.kind=smc_2").unwrap();
        assert_eq!(t["controller"]["kind"], toml::Value::String("smc_2".into()));
    }

    #[test]
    fn a_bad_path_is_an_error_naming_it() {
        let mut t = table(TEXT);
        let before = t.clone();
        let cases = [
            ("duration", OverrideError::NoEquals),
            ("controller..kp=1", OverrideError::BadPath("controller..kp".into())),
            ("controller.pd.kp[x]=1", OverrideError::BadIndex("kp[x]".into())),
            ("controller.pd.kp[1=1", OverrideError::BadIndex("kp[1".into())),
            ("duration.x=1", OverrideError::NotATable("duration".into())),
            ("controller[0].kind=1", OverrideError::NotAnArray("controller".into())),
            ("controller.pd.kp[0].x=1", OverrideError::NotATable("kp[0]".into())),
            ("actuator[2].saturation=1", OverrideError::OutOfRange { name: "actuator".into(), index: 2, len: 2 }),
        ];
        for (a, want) in cases {
            assert_eq!(apply_override(&mut t, a), Err(want), "{a}");
        }
        assert_eq!(t, before, "a refused assignment leaves the table as it was");
        assert_eq!(
            apply_override(&mut t, "actuator[2].saturation=1").unwrap_err().to_string(),
            "index 2 out of range for `actuator` (length 2)"
        );
        assert_eq!(apply_override(&mut t, "duration.x=1").unwrap_err().to_string(), "`duration` is not a table");
    }

    #[test]
    fn has_key_is_present_keys_only() {
        let t = table(TEXT);
        assert!(has_key(&t, "controller.pd.kp[2]=9"));
        assert!(has_key(&t, "controller.pd"));
        assert!(!has_key(&t, "controller.pd.kp[3]=9"), "index past the end");
        assert!(!has_key(&t, "controller.estimator.k2=1"), "no [controller.estimator]");
        assert!(!has_key(&t, "=1"));
        assert_eq!(get_key(&t, "controller.pd.kp[0]"), Some(&toml::Value::Float(1.0)));
        assert_eq!(get_key(&t, "controller.kind[0]"), None, "an index into a string");
    }
}
