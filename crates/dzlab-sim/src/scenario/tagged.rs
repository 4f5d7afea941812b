//! # Tables with a `kind`, read without losing positions
//!
//! A `[controller]`, `[plant]`, `[reference]`, `[disturbance]` or `[[actuator]] dead_zone` table
//! names its variant with a `kind` key and holds that variant's fields and sub-tables beside it.
//! serde's internally tagged enums (`#[serde(tag = "kind")]`) read such a table by first copying it
//! into a position-free buffer, so an error anywhere inside (a misspelt key in
//! `[controller.sliding]`, a wrong type in `[plant]`) was reported at the table's header line.
//!
//! Here the same enums are read *externally tagged* from the table itself: [`KindFirst`] presents
//! the table to an externally tagged deserializer as the enum whose variant is the value of `kind`
//! and whose content is the rest of the table, read straight from the TOML deserializer, so every
//! error keeps the position of its own key or value. When `kind` is not the table's first key
//! (e.g. after `--set`, whose table is sorted by key; no position is left there anyway) the entries
//! before it are buffered as TOML values, and the result is the same.
//!
//! The externally tagged form of each enum is a serde "remote" definition below, mirroring the
//! enum in [`super::schema`]: the derive builds the real enum's variants from it, so a field that
//! is added to, removed from, or retyped in a variant without its mirror fails to compile. The real
//! enums keep `#[serde(tag = "kind")]` for writing (`scenario.resolved.toml`) and for the JSON
//! Schema.

use super::controllers::{ControllerSpec, ControllerSpecMirror};
use super::schema::*;
use crate::urdf::{InertiaPolicy, MimicPolicy};
use serde::de::{self, DeserializeSeed, Deserializer, EnumAccess, IntoDeserializer, MapAccess, VariantAccess, Visitor};
use serde::{Deserialize, forward_to_deserialize_any};

/// A deserializer wrapper that reads a table with a `kind` key as an externally tagged enum (see
/// the module docs). Every request other than an enum is refused.
pub(crate) struct KindFirst<D>(pub D);

impl<'de, D: Deserializer<'de>> Deserializer<'de> for KindFirst<D> {
    type Error = D::Error;

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, D::Error> {
        Err(de::Error::custom("KindFirst reads an enum only"))
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, D::Error> {
        self.0.deserialize_map(TableVisitor { variants, visitor })
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
        unit unit_struct newtype_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

/// Reads the table: `kind` first, then the variant's content from what is left.
struct TableVisitor<V> {
    variants: &'static [&'static str],
    visitor: V,
}

impl<'de, V: Visitor<'de>> Visitor<'de> for TableVisitor<V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a table with `kind` = one of {}", quoted(self.variants))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<V::Value, A::Error> {
        let mut before = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            if key == "kind" {
                // Read with the value's own position: an unknown kind is reported there.
                let kind = map.next_value_seed(KindSeed { variants: self.variants })?;
                return if before.is_empty() {
                    self.visitor.visit_enum(Tagged { kind, content: map })
                } else {
                    self.visitor.visit_enum(Tagged { kind, content: Buffered::new(before, Some(map)) })
                };
            }
            before.push((key, map.next_value::<toml::Value>()?));
        }
        Err(de::Error::missing_field("kind"))
    }
}

fn quoted(names: &[&str]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// The `kind` value: a string naming one of the variants.
struct KindSeed {
    variants: &'static [&'static str],
}

impl<'de> DeserializeSeed<'de> for KindSeed {
    type Value = String;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<String, D::Error> {
        let kind = String::deserialize(d)?;
        if self.variants.contains(&kind.as_str()) {
            Ok(kind)
        } else {
            Err(de::Error::unknown_variant(&kind, self.variants))
        }
    }
}

/// The enum access: the variant named by `kind`, its content the rest of the table.
struct Tagged<M> {
    kind: String,
    content: M,
}

impl<'de, M: MapAccess<'de>> EnumAccess<'de> for Tagged<M> {
    type Error = M::Error;
    type Variant = Content<M>;

    fn variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<(S::Value, Content<M>), M::Error> {
        let kind: de::value::StringDeserializer<M::Error> = self.kind.into_deserializer();
        Ok((seed.deserialize(kind)?, Content(self.content)))
    }
}

/// The variant's content: the table without its `kind`.
struct Content<M>(M);

impl<'de, M: MapAccess<'de>> VariantAccess<'de> for Content<M> {
    type Error = M::Error;

    /// A variant without fields (`kind = "none"`): nothing else may be in the table.
    fn unit_variant(mut self) -> Result<(), M::Error> {
        match self.0.next_key::<String>()? {
            None => Ok(()),
            Some(key) => Err(de::Error::unknown_field(&key, &[])),
        }
    }

    /// A variant holding one struct (`[controller]`'s kinds): the struct read from the table.
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, M::Error> {
        seed.deserialize(de::value::MapAccessDeserializer::new(self.0))
    }

    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, _visitor: V) -> Result<V::Value, M::Error> {
        Err(de::Error::custom("a table with `kind` holds a struct variant"))
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        _fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, M::Error> {
        visitor.visit_map(self.0)
    }
}

/// The entries read before `kind` (as TOML values), then the rest of the table.
struct Buffered<M> {
    before: std::vec::IntoIter<(String, toml::Value)>,
    pending: Option<toml::Value>,
    rest: Option<M>,
}

impl<M> Buffered<M> {
    fn new(before: Vec<(String, toml::Value)>, rest: Option<M>) -> Self {
        Self { before: before.into_iter(), pending: None, rest }
    }
}

impl<'de, M: MapAccess<'de>> MapAccess<'de> for Buffered<M> {
    type Error = M::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, M::Error> {
        if let Some((key, value)) = self.before.next() {
            self.pending = Some(value);
            let key: de::value::StringDeserializer<M::Error> = key.into_deserializer();
            return seed.deserialize(key).map(Some);
        }
        match &mut self.rest {
            Some(rest) => rest.next_key_seed(seed),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, M::Error> {
        match (self.pending.take(), &mut self.rest) {
            (Some(value), _) => seed.deserialize(value).map_err(de::Error::custom),
            (None, Some(rest)) => rest.next_value_seed(seed),
            (None, None) => Err(de::Error::custom("a value without its key")),
        }
    }
}

/// `impl Deserialize for $real` through its externally tagged mirror `$mirror` and [`KindFirst`].
macro_rules! kind_first {
    ($($real:ty => $mirror:ident),* $(,)?) => {$(
        impl<'de> Deserialize<'de> for $real {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                $mirror::deserialize(KindFirst(d))
            }
        }
    )*};
}

kind_first! {
    ControllerSpec => ControllerSpecMirror,
    PlantSpec => PlantSpecMirror,
    ReferenceKindSpec => ReferenceKindSpecMirror,
    DisturbanceKindSpec => DisturbanceKindSpecMirror,
    DeadZoneSpec => DeadZoneSpecMirror,
}

// The mirrors: the same variants, fields and deserialization attributes as the enums in
// `schema.rs` (documented there), externally tagged. `ControllerSpec`'s is generated with it from the
// registry of controller kinds (`super::controllers`).

#[derive(Deserialize)]
#[serde(remote = "PlantSpec", rename_all = "snake_case", deny_unknown_fields)]
enum PlantSpecMirror {
    TwoLink {
        m1: f64,
        m2: f64,
        l1: f64,
        l2: f64,
        g: f64,
        g1_form: G1FormSpec,
    },
    TwoLinkInertial {
        m1: f64,
        m2: f64,
        l1: f64,
        l2: f64,
        lc1: f64,
        lc2: f64,
        i1: f64,
        i2: f64,
        g: f64,
    },
    Urdf {
        file: String,
        #[serde(default)]
        tip: Option<String>,
        #[serde(default)]
        base: Option<String>,
        #[serde(default)]
        locked: std::collections::BTreeMap<String, f64>,
        #[serde(default)]
        inertia: InertiaPolicy,
        #[serde(default)]
        mimic: MimicPolicy,
        armature: Vec<f64>,
        gravity: [f64; 3],
    },
    Dh {
        file: String,
        armature: Vec<f64>,
        gravity: [f64; 3],
    },
    SameAsPlant,
}

#[derive(Deserialize)]
#[serde(remote = "DisturbanceKindSpec", rename_all = "snake_case", deny_unknown_fields)]
enum DisturbanceKindSpecMirror {
    Sines { sign: DisturbanceSignSpec, joints: Vec<SignalSpec> },
    StateCos { sign: DisturbanceSignSpec, amplitude: f64, omega: f64 },
}

#[derive(Deserialize)]
#[serde(remote = "ReferenceKindSpec", rename_all = "snake_case", deny_unknown_fields)]
enum ReferenceKindSpecMirror {
    Sines {
        evaluation: SinesEvaluationSpec,
        joints: Vec<SignalSpec>,
    },
    Table {
        file: String,
        time: String,
        columns: Vec<String>,
    },
    CartesianLine {
        start: Vec<f64>,
        direction: [f64; 3],
        length: f64,
        hold_before: f64,
        pass_duration: f64,
        hold_after: f64,
        ik_gains: [f64; 3],
        ik_step: f64,
    },
    Log {
        file: String,
        initial: LogInitialSpec,
    },
}

#[derive(Deserialize)]
#[serde(remote = "DeadZoneSpec", rename_all = "snake_case", deny_unknown_fields)]
enum DeadZoneSpecMirror {
    None,
    Asymmetric {
        d_plus: f64,
        d_minus: f64,
        slope_plus: f64,
        slope_minus: f64,
        curvature_plus: f64,
        curvature_minus: f64,
        negative_branch: NegativeBranchSpec,
    },
}

#[cfg(test)]
mod tests {
    use super::super::{ControllerKind, Scenario, ScenarioError};

    const RASMC: &str = include_str!("../../../../scenarios/ffsgr_rasmc.toml");

    /// `file:line:col: message` of loading `text`.
    fn error_of(text: &str, set: &[&str]) -> (String, String) {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        match Scenario::from_toml_str(text, "f.toml", &set) {
            Err(ScenarioError::Parse { location, message, .. }) => (location, message),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    fn line_of(text: &str, needle: &str) -> usize {
        text.lines().position(|l| l.starts_with(needle)).expect(needle) + 1
    }

    #[test]
    fn a_misspelt_key_in_a_kind_table_is_reported_at_its_own_line() {
        // Two levels down, in [controller.sliding].
        let text = RASMC.replace("\nkg = [30.0, 30.0]", "\nkgg = [30.0, 30.0]");
        let (location, message) = error_of(&text, &[]);
        assert_eq!(location, format!(":{}:1", line_of(&text, "kgg =")), "{message}");
        assert!(message.starts_with("unknown field `kgg`, expected one of `c`, `kg`"), "{message}");
        assert!(message.ends_with("(in `kgg = [30.0, 30.0]`)"), "{message}");
        // A wrong type directly in [controller] is reported at the value.
        let text = RASMC.replace("precision = \"f64\"", "precision = 64");
        let (location, message) = error_of(&text, &[]);
        assert!(location.starts_with(&format!(":{}:", line_of(&text, "precision = 64"))), "{location} {message}");
        // A misspelt key of [plant] (a kind table itself), at its line.
        let text = RASMC.replacen("\nm1 = ", "\nmm1 = ", 1);
        let (location, message) = error_of(&text, &[]);
        assert_eq!(location, format!(":{}:1", line_of(&text, "mm1 =")), "{message}");
        assert!(message.starts_with("unknown field `mm1`"), "{message}");
    }

    #[test]
    fn an_unknown_kind_names_the_kinds_at_the_kind_value() {
        let text = RASMC.replace("kind = \"rasmc\"", "kind = \"rasmcc\"");
        let (location, message) = error_of(&text, &[]);
        assert_eq!(location, format!(":{}:8", line_of(&text, "kind = \"rasmcc\"")), "{message}");
        // Every kind of the registry (`super::controllers`), in its order.
        let kinds = ControllerKind::ALL.iter().map(|k| format!("`{}`", k.as_str())).collect::<Vec<_>>().join(", ");
        assert!(kinds.starts_with("`pd`, `smc`, `rasmc`, `discrete_pd`, `robust_sat`, `actor_critic`"), "{kinds}");
        assert!(message.starts_with(&format!("unknown variant `rasmcc`, expected one of {kinds}")), "{message}");
        // A table of another kind is refused, naming the allowed tables.
        let text = RASMC.replace("kind = \"rasmc\"", "kind = \"smc\"");
        let (_, message) = error_of(&text, &[]);
        assert!(message.starts_with("unknown field `estimator`, expected one of `nominal`, `sliding`"), "{message}");
        // No kind at all.
        let text = RASMC.replace("kind = \"rasmc\"\n", "");
        let (_, message) = error_of(&text, &[]);
        assert!(message.starts_with("missing field `kind`"), "{message}");
    }

    #[test]
    fn kind_after_other_keys_reads_the_same_scenario() {
        let first = Scenario::from_toml_str(RASMC, "f.toml", &[]).unwrap();
        // `kind` after another key of [controller], and after --set (a table sorted by key).
        let moved = RASMC
            .replace("[controller]\nkind = \"rasmc\"\n", "[controller]\n")
            .replace("\nprecision = \"f64\"\n", "\nprecision = \"f64\"\nkind = \"rasmc\"\n");
        assert!(moved.contains("\nprecision = \"f64\"\nkind = \"rasmc\"\n") && !moved.contains("[controller]\nkind"));
        assert_eq!(Scenario::from_toml_str(&moved, "f.toml", &[]).unwrap(), first);
        let set = Scenario::from_toml_str(RASMC, "f.toml", &["controller.sliding.kg=[30.0, 30.0]".into()]).unwrap();
        assert_eq!(set, first);
        // An error after --set still names the key and its table.
        let (location, message) = error_of(RASMC, &["controller.sliding.kgg=[1.0, 1.0]"]);
        assert!(location.starts_with(" (after --set"), "{location}");
        assert!(message.starts_with("unknown field `kgg`"), "{message}");
        assert!(message.ends_with("(in `[controller.sliding]`)"), "{message}");
    }

    #[test]
    fn a_unit_kind_takes_no_other_key() {
        let text = RASMC.replacen("dead_zone = { kind = \"asymmetric\"", "dead_zone = { kind = \"none\"", 1);
        assert_ne!(text, RASMC);
        let (location, message) = error_of(&text, &[]);
        assert!(location.starts_with(&format!(":{}:", line_of(&text, "dead_zone = { kind = \"none\""))), "{location}");
        assert!(message.starts_with("unknown field `d_plus`, there are no fields"), "{message}");
    }
}
