//! # Joint position limits during a run: `[limits] joints = "ignore" | "warn" | "stop"`
//!
//! A `kind = "urdf"` plant's joints have position limits (`<limit lower upper>`; a `continuous`
//! joint, a `lower = upper = 0` limit and Bullet's `lower > upper` have none). dzlab's plant does
//! not enforce them (no joint stop is modelled), so a run can take a joint beyond its range; the
//! scenario says what then happens:
//!
//! - `"warn"` (the default): the run goes on unchanged (the trace is the one of `"ignore"`, bit
//!   for bit); the first sample at which each joint is outside its limits is recorded — time,
//!   joint name, position and limits — in `metrics.json` under `joint_limits`, and `dzlab run`
//!   prints one warning line per joint;
//! - `"stop"`: the run stops at the first such sample as [`Termination::JointLimit`]
//!   (`metrics.json`'s `termination` is `"joint_limit"`), the trace ending with that sample, as the
//!   engine's other termination rules ([`crate::engine::rules::joint_limit`]);
//! - `"ignore"`: nothing is checked (and an initial state beyond the limits draws no warning).
//!
//! The limits are checked on the recorded samples (`t_k = k T`, the plant's state `q` of each trace
//! row), one test per coordinate: a joint that leaves its range and comes back between two
//! samples is not seen. A chain's coordinates are checked (the movable joints that are not coupled
//! mimic joints), and so is each coupled mimic joint against its own `<limit>`, at its position
//! `q = multiplier · q_primary + offset` (its warning and its stop name it and the joint it
//! follows; its `joint_limits` entry has a `mimic` object). The 2-link arms and a `kind = "dh"` table have no position limits: there the
//! table is accepted, `"warn"` and `"ignore"` have nothing to check, and `"stop"` is refused for a
//! 2-link arm (it could never stop).
//!
//! [`Termination::JointLimit`]: crate::engine::Termination::JointLimit

use crate::engine::{LimitStop, Observer};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[limits] joints`: what a run does when a joint leaves its position limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum JointLimitMode {
    /// Nothing is checked.
    Ignore,
    /// The run goes on; the first crossing of each joint is recorded and warned about (default).
    #[default]
    Warn,
    /// The run stops at the first sample with a joint beyond its limits.
    Stop,
}

impl JointLimitMode {
    /// Whether this is the default ([`JointLimitMode::Warn`]).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The value as written in a scenario file.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Ignore => "ignore",
            Self::Warn => "warn",
            Self::Stop => "stop",
        }
    }
}

/// The position limits of a built chain scenario's coordinates and what to do beyond them.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// `"warn"` or `"stop"` (`"ignore"` builds no [`JointLimits`]).
    pub mode: JointLimitMode,
    /// One name per coordinate (trace column `q_{j+1}`).
    pub names: Vec<String>,
    /// Lower limits (`−∞` for none).
    pub lower: Vec<f64>,
    /// Upper limits (`+∞` for none).
    pub upper: Vec<f64>,
    /// The coupled mimic joints with a limit, each checked at its own position.
    pub mimic: Vec<MimicLimit>,
}

/// A coupled mimic joint's position limits: `q = multiplier · q[coordinate] + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct MimicLimit {
    /// The mimic joint's name (the model's).
    pub name: String,
    /// The primary joint's index in [`JointLimits::names`] (trace column `q_{coordinate+1}`).
    pub coordinate: usize,
    /// `<mimic multiplier>`.
    pub multiplier: f64,
    /// `<mimic offset>` \[rad or m\].
    pub offset: f64,
    /// Its lower limit (`−∞` for none).
    pub lower: f64,
    /// Its upper limit (`+∞` for none).
    pub upper: f64,
}

impl JointLimits {
    /// The limits of `desc`'s coordinates under `mode`; `None` for `"ignore"` or when no
    /// coordinate has a limit.
    pub fn of(desc: &crate::urdf::ChainDescription, mode: JointLimitMode) -> Option<Self> {
        if mode == JointLimitMode::Ignore {
            return None;
        }
        let c = desc.coordinates();
        let lower: Vec<f64> = c.iter().map(|&j| desc.lower[j]).collect();
        let upper: Vec<f64> = c.iter().map(|&j| desc.upper[j]).collect();
        let mimic: Vec<MimicLimit> = desc
            .mimic
            .iter()
            .filter(|m| desc.lower[m.joint].is_finite() || desc.upper[m.joint].is_finite())
            .filter_map(|m| {
                Some(MimicLimit {
                    name: desc.joint_names[m.joint].clone(),
                    coordinate: c.iter().position(|&j| j == m.primary)?,
                    multiplier: m.multiplier,
                    offset: m.offset,
                    lower: desc.lower[m.joint],
                    upper: desc.upper[m.joint],
                })
            })
            .collect();
        if mimic.is_empty() && lower.iter().chain(&upper).all(|x| x.is_infinite()) {
            return None;
        }
        Some(Self { mode, names: c.iter().map(|&j| desc.joint_names[j].clone()).collect(), lower, upper, mimic })
    }

    /// A fresh watch for one run.
    pub fn watch(&self) -> JointLimitWatch<'_> {
        let n = self.names.len() + self.mimic.len();
        JointLimitWatch { limits: self, columns: Vec::new(), first: Vec::with_capacity(n), t_col: 0 }
    }

    /// Entry `i` of the checked joints (the coordinates, then the mimic joints): name, lower,
    /// upper.
    fn entry(&self, i: usize) -> (&str, f64, f64) {
        match i.checked_sub(self.names.len()) {
            None => (&self.names[i], self.lower[i], self.upper[i]),
            Some(k) => {
                let m = &self.mimic[k];
                (&m.name, m.lower, m.upper)
            }
        }
    }
}

/// The first sample at which a joint was outside its position limits (`metrics.json`'s
/// `joint_limits` entries).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointLimitCrossing {
    /// Time of the sample \[s\].
    pub t: f64,
    /// The joint's name (the model's).
    pub joint: String,
    /// Its coordinate, from 1 (trace column `q_{coordinate}`).
    pub coordinate: usize,
    /// Its position there \[rad\] or \[m\].
    pub value: f64,
    /// Its lower limit (`null` for none).
    pub lower: Option<f64>,
    /// Its upper limit (`null` for none).
    pub upper: Option<f64>,
    /// For a coupled mimic joint: the joint it follows (whose coordinate `coordinate` is) and how
    /// (absent for a coordinate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mimic: Option<MimicOf>,
}

/// How a mimic joint follows its primary: `q = multiplier · q_primary + offset`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MimicOf {
    /// The primary joint's name.
    pub joint: String,
    /// `<mimic multiplier>`.
    pub multiplier: f64,
    /// `<mimic offset>`.
    pub offset: f64,
}

impl JointLimitCrossing {
    /// The warning line `dzlab run` prints for it (`file`: the scenario).
    pub fn warning(&self, file: &str) -> String {
        let b = |x: Option<f64>, inf: &str| x.map_or(inf.to_string(), |v| v.to_string());
        let which = match &self.mimic {
            None => format!("joint `{}` (q_{})", self.joint, self.coordinate),
            Some(m) => format!(
                "mimic joint `{}` ({} · q_{} + {}, q_{} = `{}`)",
                self.joint, m.multiplier, self.coordinate, m.offset, self.coordinate, m.joint
            ),
        };
        format!(
            "warning: {file}: at t = {:.6} s {which} = {} is outside its position limits [{}, {}] \
             (the model's <limit>; [limits] joints = \"warn\": the run goes on, dzlab does not model joint stops)",
            self.t,
            self.value,
            b(self.lower, "-inf"),
            b(self.upper, "inf")
        )
    }
}

/// Watches a run's trace rows for joints beyond their limits ([`Observer`]): records the first
/// crossing of each joint, and under `"stop"` stops the run at the first one
/// ([`Observer::limit_stop`]). Allocates nothing per row (the crossings have room for every joint).
#[derive(Debug)]
pub struct JointLimitWatch<'a> {
    limits: &'a JointLimits,
    /// Row index of `q_{j+1}` per coordinate (from [`Observer::start`]).
    columns: Vec<usize>,
    /// `(coordinate, t, value)` of each joint's first crossing, in the order they happened.
    first: Vec<(usize, f64, f64)>,
    t_col: usize,
}

impl JointLimitWatch<'_> {
    /// The first crossing of each joint that left its limits, in time order.
    pub fn crossings(&self) -> Vec<JointLimitCrossing> {
        let l = self.limits;
        let finite = |x: f64| x.is_finite().then_some(x);
        self.first
            .iter()
            .map(|&(j, t, value)| {
                let (name, lower, upper) = l.entry(j);
                let m = j.checked_sub(l.names.len()).map(|k| &l.mimic[k]);
                JointLimitCrossing {
                    t,
                    joint: name.to_string(),
                    coordinate: m.map_or(j, |m| m.coordinate) + 1,
                    value,
                    lower: finite(lower),
                    upper: finite(upper),
                    mimic: m.map(|m| MimicOf {
                        joint: l.names[m.coordinate].clone(),
                        multiplier: m.multiplier,
                        offset: m.offset,
                    }),
                }
            })
            .collect()
    }
}

impl Observer for JointLimitWatch<'_> {
    fn start(&mut self, columns: &[String], _rows: usize) {
        let at = |name: &str| columns.iter().position(|c| c == name);
        self.t_col = at("t").unwrap_or(0);
        // A system whose rows do not name a joint's `q` has nothing of it to check.
        self.columns = (1..=self.limits.names.len()).map_while(|j| at(&format!("q_{j}"))).collect();
        self.first.clear();
    }

    #[inline]
    fn row(&mut self, row: &[f64]) {
        let l = self.limits;
        for (j, &c) in self.columns.iter().enumerate() {
            let q = row[c];
            // A NaN state stops the run as non-finite before the next sample is recorded.
            if q.is_finite() && !(l.lower[j]..=l.upper[j]).contains(&q) && !self.first.iter().any(|f| f.0 == j) {
                self.first.push((j, row[self.t_col], q));
            }
        }
        let n = l.names.len();
        for (k, m) in l.mimic.iter().enumerate() {
            let Some(&c) = self.columns.get(m.coordinate) else { continue };
            let q = m.multiplier * row[c] + m.offset;
            if q.is_finite() && !(m.lower..=m.upper).contains(&q) && !self.first.iter().any(|f| f.0 == n + k) {
                self.first.push((n + k, row[self.t_col], q));
            }
        }
    }

    #[inline]
    fn limit_stop(&self) -> Option<LimitStop<'_>> {
        if self.limits.mode != JointLimitMode::Stop {
            return None;
        }
        self.first.first().map(|&(j, _, value)| {
            let (joint, lower, upper) = self.limits.entry(j);
            LimitStop { joint, value, lower, upper }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(mode: JointLimitMode) -> JointLimits {
        JointLimits {
            mode,
            names: vec!["a".into(), "b".into()],
            lower: vec![-1.0, f64::NEG_INFINITY],
            upper: vec![1.0, 0.5],
            mimic: vec![],
        }
    }

    fn rows(w: &mut JointLimitWatch<'_>) -> Vec<Option<String>> {
        let cols: Vec<String> = ["t", "q_1", "dq_1", "q_2", "dq_2"].iter().map(|s| s.to_string()).collect();
        w.start(&cols, 4);
        let mut stops = Vec::new();
        for r in
            [[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 1.5, 0.0, 0.0, 0.0], [0.2, 2.0, 0.0, 0.7, 0.0], [0.3, 0.0, 0.0, 0.9, 0.0]]
        {
            w.row(&r);
            stops.push(w.limit_stop().map(|s| format!("{} {} [{}, {}]", s.joint, s.value, s.lower, s.upper)));
        }
        stops
    }

    #[test]
    fn the_watch_records_each_joints_first_crossing_and_stops_only_under_stop() {
        let l = limits(JointLimitMode::Warn);
        let mut w = l.watch();
        assert_eq!(rows(&mut w), vec![None; 4]);
        let c = w.crossings();
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].t, c[0].joint.as_str(), c[0].coordinate, c[0].value), (0.1, "a", 1, 1.5));
        assert_eq!((c[0].lower, c[0].upper), (Some(-1.0), Some(1.0)));
        assert_eq!((c[1].t, c[1].joint.as_str(), c[1].value, c[1].lower, c[1].upper), (0.2, "b", 0.7, None, Some(0.5)));
        assert!(
            c[1].warning("s.toml")
                .contains("at t = 0.200000 s joint `b` (q_2) = 0.7 is outside its position limits [-inf, 0.5]")
        );

        let l = limits(JointLimitMode::Stop);
        let mut w = l.watch();
        let stops = rows(&mut w);
        assert_eq!(stops[0], None);
        assert_eq!(stops[1].as_deref(), Some("a 1.5 [-1, 1]"));
    }

    #[test]
    fn ignore_and_unlimited_chains_build_no_watch() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/");
        let dh = std::fs::read_to_string(format!("{root}planar2_dh.toml")).unwrap();
        let d = crate::urdf::DhSpec::from_toml_str(&dh, "planar2_dh.toml").unwrap();
        assert_eq!(JointLimits::of(&d, JointLimitMode::Stop), None, "a DH table has no position limits");
        let urdf = std::fs::read_to_string(format!("{root}iiwa14_class.urdf")).unwrap();
        let d = crate::urdf::ChainDescription::from_urdf_str(&urdf, "iiwa14_class.urdf").unwrap();
        assert_eq!(JointLimits::of(&d, JointLimitMode::Ignore), None);
        let l = JointLimits::of(&d, JointLimitMode::Warn).expect("the iiwa's joints are limited");
        assert_eq!(l.names.len(), 7);
        assert_eq!((l.lower[1], l.upper[1]), (-2.0944, 2.0944));
    }
}
