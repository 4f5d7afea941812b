//! TOML text → [`Scenario`](super::Scenario) (or any scenario schema): syntax, `--set`
//! overrides, `deny_unknown_fields`; errors carry `:line:col` and quote the offending line.

use super::*;
use std::path::Path;

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// How many scenario texts this process has parsed as TOML (every parse goes through
/// [`Document::parse`]); a test reads it to hold "one command, one parse".
pub fn text_parses() -> usize {
    TEXT_PARSES.load(std::sync::atomic::Ordering::Relaxed)
}

static TEXT_PARSES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A scenario file parsed once: its TOML with every value's position, and the same as a plain
/// table (for the kind detection and `--set`). Every schema is read from it without parsing the
/// text again; a top-level table another command owns (`[montecarlo]`) is taken out with
/// [`Document::take`], which keeps every other position.
#[derive(Debug, Clone)]
pub struct Document<'a> {
    text: &'a str,
    file: &'a str,
    root: toml::Spanned<toml::de::DeTable<'a>>,
    table: toml::Table,
}

impl<'a> Document<'a> {
    /// Parses `text` (`file` names it in errors): the size limit on arrays, then TOML syntax.
    pub fn parse(text: &'a str, file: &'a str) -> Result<Self, ScenarioError> {
        // A huge array is refused on the text, before the TOML parser holds it (issue 22).
        if let Some(at) = crate::file::oversized_array(text, crate::file::MAX_ARRAY_VALUES) {
            let (l, c) = line_col(text, at);
            return Err(ScenarioError::Parse {
                file: file.to_string(),
                location: format!(":{l}:{c}"),
                message: format!(
                    "an array of more than {} values; no scenario field takes that many (a per-joint array holds one value a joint; long data belong in a CSV file the scenario names)",
                    crate::file::MAX_ARRAY_VALUES
                ),
            });
        }
        TEXT_PARSES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let root = toml::de::DeTable::parse(text).map_err(|e| parse_error(text, file, e))?;
        let table = <toml::Table as serde::Deserialize>::deserialize(toml::de::Deserializer::from(root.clone()))
            .map_err(|e| parse_error(text, file, e))?;
        Ok(Self { text, file, root, table })
    }

    /// The source text.
    pub fn text(&self) -> &'a str {
        self.text
    }

    /// The file name errors give.
    pub fn file(&self) -> &'a str {
        self.file
    }

    /// The document as a plain TOML table.
    pub fn table(&self) -> &toml::Table {
        &self.table
    }

    /// Removes the top-level key `name` (e.g. `montecarlo`), returning its value.
    pub fn take(&mut self, name: &str) -> Option<toml::Value> {
        self.root.get_mut().remove(name);
        self.table.remove(name)
    }

    /// The document as `T`, after the `--set` overrides: the schema (`deny_unknown_fields`).
    /// Errors are one line naming the file; without overrides they also give `line:col` and quote
    /// the offending line.
    pub fn deserialize<T: serde::de::DeserializeOwned>(&self, overrides: &[String]) -> Result<T, ScenarioError> {
        let (file, max) = (self.file, crate::file::MAX_ARRAY_VALUES);
        for a in overrides {
            if crate::file::oversized_array(&format!("v = {}", a.split_once('=').map_or("", |(_, v)| v)), max).is_some()
            {
                return Err(ScenarioError::Override {
                    file: file.to_string(),
                    assignment: a.chars().take(60).collect::<String>() + "…",
                    message: format!("an array of more than {max} values; no scenario field takes that many"),
                });
            }
        }
        if overrides.is_empty() {
            // From the positioned document, so schema errors keep their position.
            return T::deserialize(toml::de::Deserializer::from(self.root.clone()))
                .map_err(|e| parse_error(self.text, file, e));
        }
        let table = self.overridden(overrides)?;
        T::deserialize(table.clone())
            .map_err(|e| self.after_overrides(overrides, one_line(e.message()) + &table_of_error::<T>(&table)))
    }

    /// The plain table with the `--set` overrides applied; an error names the override that failed.
    fn overridden(&self, overrides: &[String]) -> Result<toml::Table, ScenarioError> {
        let mut table = self.table.clone();
        for a in overrides {
            apply_override(&mut table, a).map_err(|e| ScenarioError::Override {
                file: self.file.to_string(),
                assignment: a.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(table)
    }

    /// A schema error `message` of the overridden table, naming the overrides.
    fn after_overrides(&self, overrides: &[String], message: String) -> ScenarioError {
        ScenarioError::Parse {
            file: self.file.to_string(),
            location: format!(" (after --set {})", overrides.join(" --set ")),
            message,
        }
    }
}

impl Document<'_> {
    /// The top-level table `key` alone as `T` (`None` when the document has no such key), after
    /// the `--set` overrides: for a table whose schema depends on another part of the document
    /// (study B's `[reproduce]`, whose form is the stage's), read once the rest is known. Errors
    /// are as [`Document::deserialize`]'s: without overrides they give `line:col` in the file and
    /// quote the line; after overrides they name the overrides and the table.
    pub fn part<T: serde::de::DeserializeOwned>(
        &self,
        key: &str,
        overrides: &[String],
    ) -> Result<Option<T>, ScenarioError> {
        let file = self.file;
        if overrides.is_empty() {
            let Some(v) = self.root.get_ref().get(key) else { return Ok(None) };
            return T::deserialize(toml::de::ValueDeserializer::from(v.clone()))
                .map(Some)
                .map_err(|e| parse_error(self.text, file, e));
        }
        let Some(v) = self.overridden(overrides)?.remove(key) else { return Ok(None) };
        T::deserialize(v)
            .map(Some)
            .map_err(|e| self.after_overrides(overrides, format!("{} (in `[{key}]`)", one_line(e.message()))))
    }
}

/// A TOML error of `text` as one line: `file:line:col: message (in `the line`)`.
fn parse_error(text: &str, file: &str, e: toml::de::Error) -> ScenarioError {
    let (location, snippet) = match e.span() {
        Some(s) => {
            let (l, c) = line_col(text, s.start);
            let src = text.lines().nth(l - 1).unwrap_or("").trim();
            (format!(":{l}:{c}"), format!(" (in `{src}`)"))
        }
        None => (String::new(), String::new()),
    };
    ScenarioError::Parse { file: file.to_string(), location, message: one_line(e.message()) + &snippet }
}

/// Parses a scenario text into `T`: TOML syntax, then the `--set` overrides, then the schema
/// (`deny_unknown_fields`), through one [`Document`]. Shared by every scenario kind.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    file: &str,
    overrides: &[String],
) -> Result<T, ScenarioError> {
    Document::parse(text, file)?.deserialize(overrides)
}

/// ` (in `[header]`)`: the table a deserialization error of `table` is in, found by reading the
/// table back from its own TOML text (where every value has a position); empty for a top-level
/// key or when the text cannot locate it. Names the table of an error after `--set` overrides,
/// whose values have no position in the scenario file.
fn table_of_error<T: serde::de::DeserializeOwned>(table: &toml::Table) -> String {
    let Ok(probe) = toml::to_string(table) else { return String::new() };
    let Some(at) = toml::from_str::<T>(&probe).err().and_then(|e| e.span()).map(|s| s.start.min(probe.len())) else {
        return String::new();
    };
    let line_end = probe[at..].find('\n').map_or(probe.len(), |i| at + i);
    probe[..line_end]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .and_then(|h| h.find(']').map(|i| &h[..=i + usize::from(h.starts_with("[["))]))
        .map(|h| format!(" (in `{h}`)"))
        .unwrap_or_default()
}

impl Scenario {
    /// Reads `path`, applies `overrides` (`key.path=value`, TOML values), deserializes and
    /// validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = crate::file::read_scenario(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::from_toml_str(&text, &file, overrides)
    }

    /// As [`Scenario::load`], from text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let sc: Scenario = parse_toml(text, file, overrides)?;
        sc.build_arm(file)?;
        Ok(sc)
    }

    /// The scenario as TOML (every parameter, after overrides).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    /// A small schema: one required number, one table.
    #[derive(Debug, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Small {
        duration: f64,
        timing: SmallTiming,
    }

    #[derive(Debug, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct SmallTiming {
        control_period: f64,
    }

    const TEXT: &str = "duration = 2.0\n\n[timing]\ncontrol_period = 0.001\n";

    #[test]
    fn line_col_is_one_based() {
        let text = "ab\ncde\n\nf";
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 1), (1, 2));
        assert_eq!(line_col(text, 3), (2, 1));
        assert_eq!(line_col(text, 5), (2, 3));
        assert_eq!(line_col(text, 8), (4, 1));
        assert_eq!(line_col(text, 1000), (4, 2), "past the end: the end");
    }

    #[test]
    fn a_good_text_parses_with_and_without_overrides() {
        let s: Small = parse_toml(TEXT, "f.toml", &[]).unwrap();
        assert_eq!(s, Small { duration: 2.0, timing: SmallTiming { control_period: 0.001 } });
        let s: Small = parse_toml(TEXT, "f.toml", &["timing.control_period=0.005".into()]).unwrap();
        assert_eq!(s.timing.control_period, 0.005);
    }

    #[test]
    fn errors_name_the_file_line_col_and_quote_the_line() {
        // An unknown key (schema error) on line 4.
        let text = "duration = 2.0\n\n[timing]\ncontrol_perod = 0.001\n";
        let e = parse_toml::<Small>(text, "dir/f.toml", &[]).unwrap_err();
        let ScenarioError::Parse { file, location, message } = &e else { panic!("{e:?}") };
        assert_eq!((file.as_str(), location.as_str()), ("dir/f.toml", ":4:1"));
        assert!(message.starts_with("unknown field `control_perod`, expected `control_period`"), "{message}");
        assert!(message.ends_with(" (in `control_perod = 0.001`)"), "{message}");
        let shown = e.to_string();
        assert!(shown.starts_with("dir/f.toml:4:1: unknown field `control_perod`"), "{shown}");
        assert!(!shown.contains('\n'), "one line: {shown}");
        // A TOML syntax error: the position of the bad value.
        let e = parse_toml::<Small>("duration = 2.0\n[timing]\ncontrol_period = = 1\n", "f.toml", &[]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert!(location.starts_with(":3:"), "{location}");
        assert!(message.ends_with(" (in `control_period = = 1`)"), "{message}");
        // A wrong type.
        let e = parse_toml::<Small>("duration = \"long\"\n[timing]\ncontrol_period = 1.0\n", "f.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml:1:12: invalid type: string \"long\", expected f64"), "{e}");
    }

    #[test]
    fn errors_after_overrides_name_the_overrides_and_the_table() {
        let set = ["timing.control_perod=0.001".to_string()];
        let e = parse_toml::<Small>(TEXT, "f.toml", &set).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert_eq!(location, " (after --set timing.control_perod=0.001)");
        assert!(message.starts_with("unknown field `control_perod`"), "{message}");
        assert!(message.ends_with(" (in `[timing]`)"), "{message}");
        // A bad assignment is an Override error naming it.
        let e = parse_toml::<Small>(TEXT, "f.toml", &["duration[0]=1".into()]).unwrap_err().to_string();
        assert_eq!(e, "f.toml: --set duration[0]=1: `duration` is not an array");
    }

    #[test]
    fn a_huge_array_is_refused_on_the_text() {
        let max = crate::file::MAX_ARRAY_VALUES;
        let big = format!("duration = 1.0\nxs = [{}]\n", vec!["0"; max + 1].join(","));
        let e = parse_toml::<Small>(&big, "f.toml", &[]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert!(location.starts_with(":2:"), "{location}");
        assert!(message.starts_with(&format!("an array of more than {max} values")), "{message}");
        let set = [format!("xs=[{}]", vec!["0"; max + 1].join(","))];
        let e = parse_toml::<Small>(TEXT, "f.toml", &set).unwrap_err();
        assert!(matches!(e, ScenarioError::Override { .. }), "{e:?}");
    }
}
