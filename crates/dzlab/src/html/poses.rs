//! # Successive poses of an arm, for `report.html`
//!
//! Forward kinematics runs here, in Rust: the planar 2-link arms (studies A, B, C: joint 1 from
//! the horizontal, `x = l1 cos q1 + l2 cos(q1 + q2)`, `y = l1 sin q1 + l2 sin(q1 + q2)`) and the
//! serial chains (`dzlab_core::dynamics::chain::forward_kinematics` on the plant's own model: the
//! base, every joint frame's origin and the tool point, projected onto the page by a fixed
//! axonometric view, azimuth [`AZIMUTH_DEG`], elevation [`ELEVATION_DEG`], z up). The page gets
//! [`FRAMES_PER_SECOND`] frames per simulated second (at most [`MAX_FRAMES`]) of 2-D points as JSON; a small script in the page only maps
//! them to pixels and moves them.

use dzlab_core::Vector;
use dzlab_core::dynamics::ChainData;
use dzlab_core::dynamics::chain::{ChainDataDyn, ChainModel, ChainModelDyn, heap, tool_placement};
use dzlab_sim::scenario::{AnyBuilt, PlantSpec};
use dzlab_sim::{Scenario, Trace};
use serde_json::json;

/// Frames per simulated second of an animation (issue 27: a fixed 200 frames aliased long runs):
/// 25, a film's rate, several frames per period of the studies' references (≤ 1 Hz).
pub const FRAMES_PER_SECOND: f64 = 25.0;
/// Most frames one animation holds (a run longer than 120 s is decimated evenly to this, to keep
/// the page small: ~18 numbers a frame for 7 joints).
pub const MAX_FRAMES: usize = 3000;
/// Azimuth of the view of a chain, from the base x axis towards y \[deg\].
pub const AZIMUTH_DEG: f64 = 35.0;
/// Elevation of the view of a chain above the base xy plane \[deg\].
pub const ELEVATION_DEG: f64 = 20.0;

/// Colour of a run's arm, of its reference, and of a teleoperation pair (master, slave).
pub const ARM: &str = "#1f77b4";
/// See [`ARM`].
pub const REFERENCE: &str = "#7f7f7f";
/// See [`ARM`].
pub const SLAVE: &str = "#d62728";

/// One animation: a time line and one panel per arm (or pair of arms), drawn side by side.
#[derive(Debug, Clone, PartialEq)]
pub struct Poses {
    /// Caption.
    pub title: String,
    /// Frame times \[s\].
    pub t: Vec<f64>,
    /// The panels.
    pub panels: Vec<Panel>,
}

/// One panel: the arms drawn in one frame of reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title (the run).
    pub title: String,
    /// `[x_min, y_min, x_max, y_max]` of every point of every frame, in metres on the page plane.
    pub bounds: [f64; 4],
    /// A ground line `[x0, y0, x1, y1]` (chains: the base plane), if any.
    pub ground: Option<[f64; 4]>,
    /// Whether to draw a legend of the arms.
    pub legend: bool,
    /// The arms.
    pub arms: Vec<ArmTrack>,
}

/// One arm over time: per frame its points from the base to the tool, flattened `x0, y0, x1, …`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmTrack {
    /// Legend label.
    pub label: String,
    /// Stroke colour (CSS).
    pub color: &'static str,
    /// Dashed stroke (a reference, a slave).
    pub dashed: bool,
    /// Per frame, the flattened 2-D points.
    pub frames: Vec<Vec<f64>>,
}

/// A chain's forward kinematics: joint values to 3-D points (base, joint origins, tool) \[m\].
type ChainFk = Box<dyn Fn(&[f64]) -> Vec<[f64; 3]> + Send + Sync>;

/// How an arm's joint angles become points on the page.
pub enum Kinematics {
    /// Planar 2-link arm, link lengths \[m\].
    Planar {
        /// Link 1 \[m\].
        l1: f64,
        /// Link 2 \[m\].
        l2: f64,
    },
    /// A serial chain (3-D, projected).
    Chain {
        /// Joint count.
        joints: usize,
        /// The forward kinematics.
        fk: ChainFk,
    },
}

fn chain_fk<const N: usize>(model: ChainModel<N>) -> ChainFk {
    Box::new(move |q: &[f64]| {
        let mut data = ChainData::<N>::new();
        let qv = Vector::<N>::from_fn(|i, _| q.get(i).copied().unwrap_or(0.0));
        let tool = tool_placement(&model, &mut data, &qv);
        let mut pts = Vec::with_capacity(N + 2);
        pts.push([0.0; 3]);
        pts.extend(data.o_m_i.iter().map(|x| [x.trans.x, x.trans.y, x.trans.z]));
        pts.push([tool.trans.x, tool.trans.y, tool.trans.z]);
        pts
    })
}

/// [`chain_fk`] of a heap-sized chain (more than 7 joints, or with mimic joints: `q` is then the
/// coordinates, expanded to every joint by the coupling).
fn heap_chain_fk(model: ChainModelDyn, coupling: Option<dzlab_core::dynamics::chain::coupled::Coupling>) -> ChainFk {
    Box::new(move |q: &[f64]| {
        let n = model.dof();
        let mut data = ChainDataDyn::new(n);
        let mut qv: Vec<f64> = (0..n).map(|i| q.get(i).copied().unwrap_or(0.0)).collect();
        if let Some(c) = &coupling {
            let r: Vec<f64> = (0..c.coordinates).map(|i| q.get(i).copied().unwrap_or(0.0)).collect();
            c.expand_q(&r, &mut qv);
        }
        let tool = heap::tool_placement(&model, &mut data, &qv);
        let mut pts = Vec::with_capacity(n + 2);
        pts.push([0.0; 3]);
        pts.extend(data.o_m_i.iter().map(|x| [x.trans.x, x.trans.y, x.trans.z]));
        pts.push([tool.trans.x, tool.trans.y, tool.trans.z]);
        pts
    })
}

impl Kinematics {
    /// The kinematics of a scenario's plant (`file` locates the model file of a chain, as for
    /// [`Scenario::build_arm`]); `None` where the plant cannot be built.
    pub fn of(scenario: &Scenario, file: &str) -> Option<Self> {
        match &scenario.plant {
            PlantSpec::TwoLink { l1, l2, .. } | PlantSpec::TwoLinkInertial { l1, l2, .. } => {
                Some(Self::Planar { l1: *l1, l2: *l2 })
            }
            PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                let (joints, fk) = match scenario.build_arm(file).ok()? {
                    AnyBuilt::Chain1(b) => (1, chain_fk(b.plant.model)),
                    AnyBuilt::Servo(s) => (1, chain_fk(s.arm.plant.model)),
                    AnyBuilt::Chain2(b) => (2, chain_fk(b.plant.model)),
                    AnyBuilt::Chain3(b) => (3, chain_fk(b.plant.model)),
                    AnyBuilt::Chain4(b) => (4, chain_fk(b.plant.model)),
                    AnyBuilt::Chain5(b) => (5, chain_fk(b.plant.model)),
                    AnyBuilt::Chain6(b) => (6, chain_fk(b.plant.model)),
                    AnyBuilt::Chain7(b) => (7, chain_fk(b.plant.model)),
                    AnyBuilt::Heap(b) => (b.q0.len(), heap_chain_fk(b.plant.model.clone(), b.plant.coupling.clone())),
                    AnyBuilt::TwoLink(_) | AnyBuilt::TwoLinkInertial(_) => return None,
                };
                Some(Self::Chain { joints, fk })
            }
            PlantSpec::SameAsPlant => None,
        }
    }

    /// Joint count.
    pub fn joints(&self) -> usize {
        match self {
            Self::Planar { .. } => 2,
            Self::Chain { joints, .. } => *joints,
        }
    }

    /// The arm's points on the page plane at joint values `q` \[m\].
    pub fn points(&self, q: &[f64]) -> Vec<[f64; 2]> {
        match self {
            Self::Planar { l1, l2 } => {
                let (q1, q12) = (q[0], q[0] + q[1]);
                let p1 = [l1 * q1.cos(), l1 * q1.sin()];
                vec![[0.0, 0.0], p1, [p1[0] + l2 * q12.cos(), p1[1] + l2 * q12.sin()]]
            }
            Self::Chain { fk, .. } => fk(q).iter().map(|p| project(*p)).collect(),
        }
    }
}

/// The fixed axonometric view of a chain: page right and page up.
fn project(p: [f64; 3]) -> [f64; 2] {
    let (az, el) = (AZIMUTH_DEG.to_radians(), ELEVATION_DEG.to_radians());
    let right = [-az.sin(), az.cos(), 0.0];
    let up = [-el.sin() * az.cos(), -el.sin() * az.sin(), el.cos()];
    let dot = |a: [f64; 3]| a[0] * p[0] + a[1] * p[1] + a[2] * p[2];
    [dot(right), dot(up)]
}

/// Frame times: evenly spaced from 0 to the latest end of `traces`, [`FRAMES_PER_SECOND`] per
/// simulated second (at least 2, at most [`MAX_FRAMES`]) and no more than the longest trace has
/// rows.
pub fn frame_times(traces: &[&Trace]) -> Vec<f64> {
    let end = traces.iter().filter_map(|tr| tr.column("t").last().copied()).fold(0.0f64, f64::max);
    let rows = traces.iter().map(|tr| tr.len()).max().unwrap_or(0);
    let wanted = if end.is_finite() && end > 0.0 {
        ((end * FRAMES_PER_SECOND).ceil() as usize).saturating_add(1).clamp(2, MAX_FRAMES)
    } else {
        2
    };
    let n = rows.min(wanted);
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        n => (0..n).map(|k| end * k as f64 / (n - 1) as f64).collect(),
    }
}

/// Per frame time, the last row of `trace` at or before it (its last row after its end).
fn rows_at(trace: &Trace, times: &[f64]) -> Vec<usize> {
    let t = trace.column("t");
    let mut k = 0;
    times
        .iter()
        .map(|&ti| {
            while k + 1 < t.len() && t[k + 1] <= ti + 1e-9 {
                k += 1;
            }
            k
        })
        .collect()
}

fn round(x: f64) -> f64 {
    if x.is_finite() { (x * 1e4).round() / 1e4 } else { 0.0 }
}

/// An arm's frames: columns `{prefix}1 … {prefix}n` of `trace` (n = the kinematics' joints)
/// through the kinematics at `times`; `None` if a column is missing.
pub fn track(
    kin: &Kinematics,
    trace: &Trace,
    prefix: &str,
    times: &[f64],
    label: &str,
    color: &'static str,
    dashed: bool,
) -> Option<ArmTrack> {
    let cols: Vec<usize> = (1..=kin.joints()).map(|j| trace.index(&format!("{prefix}{j}"))).collect::<Option<_>>()?;
    if trace.is_empty() {
        return None;
    }
    let frames = rows_at(trace, times)
        .into_iter()
        .map(|k| {
            let row = trace.row(k);
            let q: Vec<f64> = cols.iter().map(|&c| row[c]).collect();
            kin.points(&q).iter().flat_map(|p| [round(p[0]), round(p[1])]).collect()
        })
        .collect();
    Some(ArmTrack { label: label.to_string(), color, dashed, frames })
}

/// A panel of `arms`, its bounds over every frame (a ground line at the base for chains).
pub fn panel(title: &str, arms: Vec<ArmTrack>, ground: bool) -> Panel {
    let (mut b, mut any) = ([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], false);
    for a in &arms {
        for f in &a.frames {
            for p in f.chunks_exact(2) {
                b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
                any = true;
            }
        }
    }
    if !any {
        b = [-1.0, -1.0, 1.0, 1.0];
    }
    let ground = ground.then(|| {
        b[1] = b[1].min(0.0);
        [b[0], 0.0, b[2], 0.0]
    });
    Panel { title: title.to_string(), bounds: b, ground, legend: true, arms }
}

/// Poses of arm runs: per run a panel with the arm (`q_j`, solid) and its reference (`qref_j`,
/// dashed grey). `None` if no run has the columns.
pub fn arm_runs(title: &str, runs: &[(&str, &Kinematics, &Trace)]) -> Option<Poses> {
    let traces: Vec<&Trace> = runs.iter().map(|r| r.2).collect();
    let times = frame_times(&traces);
    let panels: Vec<Panel> = runs
        .iter()
        .filter_map(|(name, kin, tr)| {
            // The reference is drawn over the arm: dashed, it stays visible where they coincide.
            let arms = vec![
                track(kin, tr, "q_", &times, "arm", ARM, false)?,
                track(kin, tr, "qref_", &times, "reference", REFERENCE, true)?,
            ];
            Some(panel(name, arms, matches!(kin, Kinematics::Chain { .. })))
        })
        .collect();
    (!panels.is_empty()).then(|| Poses { title: title.to_string(), t: times, panels })
}

/// The poses of a study's arm runs `(name, scenario, trace)` as one animation (empty if none has
/// kinematics); `file(i)` names run `i`'s scenario file (it locates a chain's model file).
pub fn study_arms(runs: &[(&str, &Scenario, &Trace)], file: impl Fn(usize) -> String) -> Vec<Poses> {
    let kins: Vec<Option<Kinematics>> = runs.iter().enumerate().map(|(i, r)| Kinematics::of(r.1, &file(i))).collect();
    let arms: Vec<(&str, &Kinematics, &Trace)> =
        runs.iter().zip(&kins).filter_map(|(r, k)| k.as_ref().map(|k| (r.0, k, r.2))).collect();
    arm_runs("Successive poses: each run's arm (blue) and its reference (grey, dashed)", &arms).into_iter().collect()
}

/// Poses of teleoperation runs: per run a panel with the master (`m_q_j`, solid) and the slave
/// (`s_q_j`, dashed red) of the planar 2-link arms with links `l1`, `l2` \[m\].
pub fn teleop(title: &str, l1: f64, l2: f64, runs: &[(&str, &Trace)]) -> Option<Poses> {
    let kin = Kinematics::Planar { l1, l2 };
    let traces: Vec<&Trace> = runs.iter().map(|r| r.1).collect();
    let times = frame_times(&traces);
    let panels: Vec<Panel> = runs
        .iter()
        .filter_map(|(name, tr)| {
            let arms = vec![
                track(&kin, tr, "m_q_", &times, "master", ARM, false)?,
                track(&kin, tr, "s_q_", &times, "slave", SLAVE, true)?,
            ];
            Some(panel(name, arms, false))
        })
        .collect();
    (!panels.is_empty()).then(|| Poses { title: title.to_string(), t: times, panels })
}

impl Poses {
    /// The JSON the page's script reads: `t`, and per panel `title`, `bounds`, `ground`,
    /// `legend` and `arms` (`label`, `color`, `dashed`, `frames`).
    pub fn json(&self) -> serde_json::Value {
        json!({
            "t": self.t.iter().map(|&x| round(x)).collect::<Vec<_>>(),
            "panels": self.panels.iter().map(|p| json!({
                "title": p.title,
                "bounds": p.bounds,
                "ground": p.ground,
                "legend": p.legend,
                "arms": p.arms.iter().map(|a| json!({
                    "label": a.label, "color": a.color, "dashed": a.dashed, "frames": a.frames,
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_forward_kinematics() {
        let k = Kinematics::Planar { l1: 1.0, l2: 0.5 };
        let p = k.points(&[std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2]);
        assert!((p[1][0]).abs() < 1e-12 && (p[1][1] - 1.0).abs() < 1e-12);
        assert!((p[2][0] - 0.5).abs() < 1e-12 && (p[2][1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn frames_follow_the_trace_in_time() {
        let mut tr = Trace::with_capacity(vec!["t".into(), "q_1".into(), "q_2".into()], 1001);
        for k in 0..=1000 {
            let t = k as f64 * 0.01;
            tr.push(&[t, t, 0.0]);
        }
        let times = frame_times(&[&tr]);
        // 10 s at 25 frames a second: 251 frames, 0.04 s apart.
        assert_eq!(times.len(), 251);
        assert_eq!(*times.last().unwrap(), 10.0);
        assert!((times[1] - 0.04).abs() < 1e-12);
        let k = Kinematics::Planar { l1: 1.0, l2: 1.0 };
        let a = track(&k, &tr, "q_", &times, "arm", ARM, false).unwrap();
        assert_eq!(a.frames.len(), 251);
        // Last frame: q1 = 10 rad, q2 = 0: the tip at 2 (cos 10, sin 10).
        let f = a.frames.last().unwrap();
        assert!((f[4] - round(2.0 * 10f64.cos())).abs() < 1e-12 && (f[5] - round(2.0 * 10f64.sin())).abs() < 1e-12);
        assert!(track(&k, &tr, "qref_", &times, "ref", REFERENCE, true).is_none());
    }

    /// The frame count follows the duration: a 1-hour run is capped at MAX_FRAMES, a run with
    /// fewer rows than that gets one frame a row, a 0.1-s run 4 (2.5 frame intervals rounded up to 3).
    #[test]
    fn frames_follow_the_duration_up_to_a_cap() {
        let trace = |end: f64, rows: usize| {
            let mut tr = Trace::with_capacity(vec!["t".into(), "q_1".into(), "q_2".into()], rows);
            for k in 0..rows {
                tr.push(&[end * k as f64 / (rows - 1) as f64, 0.0, 0.0]);
            }
            tr
        };
        assert_eq!(frame_times(&[&trace(3600.0, 36_001)]).len(), MAX_FRAMES);
        assert_eq!(frame_times(&[&trace(3600.0, 500)]).len(), 500);
        assert_eq!(frame_times(&[&trace(0.1, 101)]).len(), 4);
        assert_eq!(frame_times(&[&trace(60.0, 6001)]).len(), 1501);
    }

    #[test]
    fn projection_keeps_vertical_lengths_scaled_by_the_elevation() {
        let up = project([0.0, 0.0, 1.0]);
        assert!(up[0].abs() < 1e-12);
        assert!((up[1] - ELEVATION_DEG.to_radians().cos()).abs() < 1e-12);
    }
}
