//! # Chains from URDF files and DH tables
//!
//! [`ChainDescription`] is the runtime-sized form of a chain (names included); the fixed-size
//! [`ChainModel<N>`] that the algorithms run on is made by [`ChainDescription::model`] once the
//! number of joints is known (`match desc.dof() { 6 => …, 7 => … }`).
//!
//! URDF (parsed by the `urdf-rs` crate): `revolute` and `continuous` joints become revolute joints,
//! `prismatic` prismatic ones; `fixed` joints are merged, their child links' inertias lumped into
//! the moving body they hang from (as Pinocchio does), and the last link of the chain becomes the
//! tool frame. `<dynamics damping friction>` become viscous and Coulomb friction; `<limit>` the
//! position, effort and velocity limits (a zero effort or velocity means "none"). The base link is
//! fixed to the world; gravity is `(0, 0, −9.81)` m/s². `floating`, `planar` and `spherical`
//! joints are rejected. A link with mass needs a positive-definite rotational inertia (URDF point
//! masses with a zero inertia are rejected; massless links need a zero inertia). Every error
//! names the link or joint at fault.

use dzlab_core::dynamics::chain::spatial::{Inertia, M3, Se3, V3, rpy};
use dzlab_core::dynamics::chain::{ChainError, ChainModel, DhLink, JointKind};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Why a chain description was rejected. Each variant names its culprit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// Not readable or not valid URDF XML.
    #[error("{file}: cannot read URDF: {message}")]
    Parse {
        /// File (or `"<string>"`).
        file: String,
        /// What the parser said.
        message: String,
    },
    /// A joint names a parent link that does not exist.
    #[error("joint `{joint}`: parent link `{link}` does not exist")]
    MissingParent {
        /// Joint.
        joint: String,
        /// Missing link.
        link: String,
    },
    /// A joint names a child link that does not exist.
    #[error("joint `{joint}`: child link `{link}` does not exist")]
    MissingChild {
        /// Joint.
        joint: String,
        /// Missing link.
        link: String,
    },
    /// The joint graph is not a tree (a link has two parents, or a cycle).
    #[error("link `{link}`: the kinematic graph has a loop (the link has more than one parent or no root)")]
    Loop {
        /// A link on the loop.
        link: String,
    },
    /// More than one root link.
    #[error("links `{first}` and `{second}` are both roots: the model must be one connected tree")]
    SeveralRoots {
        /// One root.
        first: String,
        /// Another root.
        second: String,
    },
    /// A joint type dzlab does not model.
    #[error("joint `{joint}`: unsupported joint type `{kind}` (allowed: revolute, continuous, prismatic, fixed)")]
    UnsupportedJoint {
        /// Joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A joint axis of zero length.
    #[error("joint `{joint}`: axis has zero length")]
    ZeroAxis {
        /// Joint.
        joint: String,
    },
    /// Negative mass or an inertia that is not positive (semi-)definite.
    #[error("link `{link}`: inertia is not physical (negative mass, or inertia not positive definite)")]
    BadInertia {
        /// Link.
        link: String,
    },
    /// A joint parameter out of range.
    #[error("joint `{joint}`: {what}")]
    BadJoint {
        /// Joint.
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// No movable joint.
    #[error("the model has no movable joint")]
    NoJoints,
    /// The model has a different number of joints than asked for.
    #[error("the model has {found} movable joints, {expected} expected")]
    WrongDof {
        /// Asked for.
        expected: usize,
        /// Present.
        found: usize,
    },
}

/// A chain with names, sized at run time. Arrays as in [`ChainModel`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainDescription {
    /// Robot name.
    pub name: String,
    /// Movable joint names, in model order.
    pub joint_names: Vec<String>,
    /// Name of the link each joint moves.
    pub link_names: Vec<String>,
    /// Parent joint (`None` = base).
    pub parent: Vec<Option<usize>>,
    /// Joint kinds.
    pub kind: Vec<JointKind>,
    /// Unit joint axes.
    pub axis: Vec<V3>,
    /// Joint placements in the parent body.
    pub placement: Vec<Se3>,
    /// Body inertias (fixed children lumped in).
    pub inertia: Vec<Inertia>,
    /// Armature \[kg·m²\].
    pub armature: Vec<f64>,
    /// Viscous friction \[N·m·s/rad\].
    pub viscous: Vec<f64>,
    /// Coulomb friction \[N·m\].
    pub coulomb: Vec<f64>,
    /// Lower limits.
    pub lower: Vec<f64>,
    /// Upper limits.
    pub upper: Vec<f64>,
    /// Effort limits.
    pub effort: Vec<f64>,
    /// Velocity limits.
    pub velocity: Vec<f64>,
    /// Gravity in the base frame \[m/s²\].
    pub gravity: V3,
    /// Tool frame in the last body.
    pub tool: Se3,
    /// Every link's frame: `(link name, moving body it belongs to (None = base), placement in that
    /// body)` (URDF only; empty for DH tables and fixed-size models). [`ChainDescription::set_tip`]
    /// picks the tool frame from it.
    pub frames: Vec<(String, Option<usize>, Se3)>,
}

fn pose(p: &urdf_rs::Pose) -> Se3 {
    Se3 { rot: rpy(p.rpy[0], p.rpy[1], p.rpy[2]), trans: V3::new(p.xyz[0], p.xyz[1], p.xyz[2]) }
}

fn link_inertia(l: &urdf_rs::Link) -> Result<Inertia, UrdfError> {
    let i = &l.inertial;
    let t = &i.inertia;
    let ic = M3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let m = i.mass.value;
    let finite = m.is_finite() && ic.iter().all(|x| x.is_finite());
    // A body with mass needs a positive-definite inertia; a massless one a zero inertia.
    let pd = ic.cholesky().is_some();
    let ok = finite
        && dzlab_core::dynamics::chain::inertia_is_physical(m, &ic)
        && ((m > 0.0 && pd) || (m == 0.0 && ic.abs().max() == 0.0));
    if !ok {
        return Err(UrdfError::BadInertia { link: l.name.clone() });
    }
    let frame = pose(&i.origin);
    Ok(Se3 { rot: M3::identity(), trans: frame.trans }.act_inertia(&Inertia::from_com(
        m,
        V3::zeros(),
        frame.rot * ic * frame.rot.transpose(),
    )))
}

impl ChainDescription {
    /// Reads a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self, UrdfError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| UrdfError::Parse { file: path.display().to_string(), message: e.to_string() })?;
        Self::from_urdf_str(&text, &path.display().to_string())
    }

    /// Parses URDF text (`file` names it in errors).
    pub fn from_urdf_str(text: &str, file: &str) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| UrdfError::Parse { file: file.into(), message: e.to_string().replace('\n', " ") })?;
        Self::from_robot(&robot)
    }

    fn from_robot(robot: &urdf_rs::Robot) -> Result<Self, UrdfError> {
        let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        for (k, j) in robot.joints.iter().enumerate() {
            if !links.contains_key(j.parent.link.as_str()) {
                return Err(UrdfError::MissingParent { joint: j.name.clone(), link: j.parent.link.clone() });
            }
            if !links.contains_key(j.child.link.as_str()) {
                return Err(UrdfError::MissingChild { joint: j.name.clone(), link: j.child.link.clone() });
            }
            if parent_joint.insert(j.child.link.as_str(), k).is_some() {
                return Err(UrdfError::Loop { link: j.child.link.clone() });
            }
        }
        let roots: Vec<&str> =
            robot.links.iter().map(|l| l.name.as_str()).filter(|n| !parent_joint.contains_key(n)).collect();
        let root = match roots.as_slice() {
            [] => {
                return Err(UrdfError::Loop { link: robot.links.first().map(|l| l.name.clone()).unwrap_or_default() });
            }
            [r] => *r,
            [a, b, ..] => return Err(UrdfError::SeveralRoots { first: a.to_string(), second: b.to_string() }),
        };
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (k, j) in robot.joints.iter().enumerate() {
            children.entry(j.parent.link.as_str()).or_default().push(k);
        }
        let mut d = ChainDescription {
            name: robot.name.clone(),
            joint_names: vec![],
            link_names: vec![],
            parent: vec![],
            kind: vec![],
            axis: vec![],
            placement: vec![],
            inertia: vec![],
            armature: vec![],
            viscous: vec![],
            coulomb: vec![],
            lower: vec![],
            upper: vec![],
            effort: vec![],
            velocity: vec![],
            gravity: V3::new(0.0, 0.0, -9.81),
            tool: Se3::IDENTITY,
            frames: vec![],
        };
        // Depth-first from the root: (link, moving body it belongs to, placement of link in body).
        let mut stack: Vec<(&str, Option<usize>, Se3)> = vec![(root, None, Se3::IDENTITY)];
        let mut visited = 0usize;
        let mut last_link: (Option<usize>, Se3) = (None, Se3::IDENTITY);
        while let Some((name, body, x)) = stack.pop() {
            visited += 1;
            let link = links[name];
            let y = link_inertia(link)?;
            if let Some(b) = body {
                d.inertia[b] = d.inertia[b].add(&x.act_inertia(&y));
            }
            last_link = (body, x);
            d.frames.push((name.to_string(), body, x));
            for &k in children.get(name).map(Vec::as_slice).unwrap_or(&[]).iter().rev() {
                let j = &robot.joints[k];
                let origin = x.compose(&pose(&j.origin));
                let kind = match j.joint_type {
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
                    urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                    urdf_rs::JointType::Fixed => {
                        stack.push((j.child.link.as_str(), body, origin));
                        continue;
                    }
                    ref other => {
                        return Err(UrdfError::UnsupportedJoint {
                            joint: j.name.clone(),
                            kind: format!("{other:?}").to_lowercase(),
                        });
                    }
                };
                let a = V3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                let n = a.norm();
                if !(n.is_finite() && n > 1e-12) {
                    return Err(UrdfError::ZeroAxis { joint: j.name.clone() });
                }
                let lim = &j.limit;
                let continuous = j.joint_type == urdf_rs::JointType::Continuous;
                let (lower, upper) = if continuous || (lim.lower == 0.0 && lim.upper == 0.0) {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (lim.lower, lim.upper)
                };
                if lower > upper {
                    return Err(UrdfError::BadJoint {
                        joint: j.name.clone(),
                        what: format!("limit lower {lower} > upper {upper}"),
                    });
                }
                let dyn_ = j.dynamics.clone().unwrap_or_default();
                if !(dyn_.damping >= 0.0 && dyn_.friction >= 0.0) {
                    return Err(UrdfError::BadJoint {
                        joint: j.name.clone(),
                        what: "negative damping or friction".into(),
                    });
                }
                let pos = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
                let idx = d.joint_names.len();
                d.joint_names.push(j.name.clone());
                d.link_names.push(j.child.link.clone());
                d.parent.push(body);
                d.kind.push(kind);
                d.axis.push(a / n);
                d.placement.push(origin);
                d.inertia.push(Inertia::ZERO);
                d.armature.push(0.0);
                d.viscous.push(dyn_.damping);
                d.coulomb.push(dyn_.friction);
                d.lower.push(lower);
                d.upper.push(upper);
                d.effort.push(pos(lim.effort));
                d.velocity.push(pos(lim.velocity));
                // Children are pushed after the joint is numbered: parents come first.
                stack.push((j.child.link.as_str(), Some(idx), Se3::IDENTITY));
            }
        }
        if visited != robot.links.len() {
            let unreached = robot.links.iter().find(|l| {
                let mut n = l.name.as_str();
                for _ in 0..=robot.links.len() {
                    match parent_joint.get(n) {
                        Some(&k) => n = robot.joints[k].parent.link.as_str(),
                        None => return false,
                    }
                }
                true
            });
            return Err(UrdfError::Loop { link: unreached.map(|l| l.name.clone()).unwrap_or_default() });
        }
        if d.joint_names.is_empty() {
            return Err(UrdfError::NoJoints);
        }
        // The tool is the last link visited (the tip of a serial chain), if it hangs from the last body.
        let n = d.dof();
        d.tool = if last_link.0 == Some(n - 1) { last_link.1 } else { Se3::IDENTITY };
        Ok(d)
    }

    /// A serial chain from a DH table (names `joint_1`, … and `link_1`, …).
    pub fn from_dh(name: &str, links: &[DhLink], base: Se3, tool: Se3, gravity: V3) -> Result<Self, UrdfError> {
        fn build<const N: usize>(l: &[DhLink], b: Se3, t: Se3, g: V3) -> Result<ChainModel<N>, ChainError> {
            let arr: [DhLink; N] = core::array::from_fn(|i| l[i]);
            ChainModel::from_dh(&arr, b, t, g)
        }
        let names: Vec<String> = (1..=links.len()).map(|i| format!("joint_{i}")).collect();
        let link_names: Vec<String> = (1..=links.len()).map(|i| format!("link_{i}")).collect();
        let map = |e: ChainError| chain_error(&names, &link_names, e);
        macro_rules! go {
            ($($n:literal)*) => {
                match links.len() {
                    $($n => Self::from_model(name, &build::<$n>(links, base, tool, gravity).map_err(map)?),)*
                    0 => return Err(UrdfError::NoJoints),
                    k => return Err(UrdfError::WrongDof { expected: 12, found: k }),
                }
            };
        }
        Ok(go!(1 2 3 4 5 6 7 8 9 10 11 12))
    }

    /// The description of a fixed-size model (joint names `joint_1`, …).
    pub fn from_model<const N: usize>(name: &str, m: &ChainModel<N>) -> Self {
        Self {
            name: name.into(),
            joint_names: (1..=N).map(|i| format!("joint_{i}")).collect(),
            link_names: (1..=N).map(|i| format!("link_{i}")).collect(),
            parent: m.parent.to_vec(),
            kind: m.kind.to_vec(),
            axis: m.axis.to_vec(),
            placement: m.placement.to_vec(),
            inertia: m.inertia.to_vec(),
            armature: m.armature.to_vec(),
            viscous: m.viscous.to_vec(),
            coulomb: m.coulomb.to_vec(),
            lower: m.lower.to_vec(),
            upper: m.upper.to_vec(),
            effort: m.effort.to_vec(),
            velocity: m.velocity.to_vec(),
            gravity: m.gravity,
            tool: m.tool,
            frames: vec![],
        }
    }

    /// Makes the frame of link `link` the tool frame. The link must move with the last joint's
    /// body (the link that joint moves, or one fixed to it), as the chain algorithms place the
    /// tool in that body's frame. By default the tool is the last link of the chain.
    pub fn set_tip(&mut self, link: &str) -> Result<(), UrdfError> {
        let n = self.dof();
        let Some((_, body, x)) = self.frames.iter().find(|(name, ..)| name == link) else {
            return Err(UrdfError::BadJoint {
                joint: String::new(),
                what: format!("tip link `{link}` does not exist"),
            });
        };
        if *body != Some(n - 1) {
            return Err(UrdfError::BadJoint {
                joint: self.joint_names[n - 1].clone(),
                what: format!("tip link `{link}` does not move with this last joint's body"),
            });
        }
        self.tool = *x;
        Ok(())
    }

    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// The fixed-size model, validated (errors name the joint or link).
    pub fn model<const N: usize>(&self) -> Result<ChainModel<N>, UrdfError> {
        if self.dof() != N {
            return Err(UrdfError::WrongDof { expected: N, found: self.dof() });
        }
        let arr = |v: &Vec<f64>| -> [f64; N] { core::array::from_fn(|i| v[i]) };
        let m = ChainModel {
            parent: core::array::from_fn(|i| self.parent[i]),
            kind: core::array::from_fn(|i| self.kind[i]),
            axis: core::array::from_fn(|i| self.axis[i]),
            placement: core::array::from_fn(|i| self.placement[i]),
            inertia: core::array::from_fn(|i| self.inertia[i]),
            armature: arr(&self.armature),
            viscous: arr(&self.viscous),
            coulomb: arr(&self.coulomb),
            lower: arr(&self.lower),
            upper: arr(&self.upper),
            effort: arr(&self.effort),
            velocity: arr(&self.velocity),
            gravity: self.gravity,
            tool: self.tool,
        };
        m.validate().map_err(|e| chain_error(&self.joint_names, &self.link_names, e))?;
        Ok(m)
    }
}

/// Maps a core validation error (joint index) to one naming the joint or link.
fn chain_error(joints: &[String], links: &[String], e: ChainError) -> UrdfError {
    let jn = |j: usize| joints.get(j).cloned().unwrap_or_else(|| format!("#{j}"));
    match e {
        ChainError::ZeroAxis { joint } => UrdfError::ZeroAxis { joint: jn(joint) },
        ChainError::BadInertia { joint } => {
            UrdfError::BadInertia { link: links.get(joint).cloned().unwrap_or_else(|| format!("#{joint}")) }
        }
        ChainError::Massless { joint } => {
            UrdfError::BadJoint { joint: jn(joint), what: "moves no mass: the mass matrix is singular".into() }
        }
        ChainError::BadParent { joint } => UrdfError::BadJoint { joint: jn(joint), what: "parent after child".into() },
        ChainError::NonFinite { joint, field } => {
            UrdfError::BadJoint { joint: jn(joint), what: format!("`{field}` not finite") }
        }
        ChainError::BadJointParameter { joint, field } => {
            UrdfError::BadJoint { joint: jn(joint), what: format!("`{field}` out of range") }
        }
        other => UrdfError::BadJoint { joint: String::new(), what: other.to_string() },
    }
}

/// A compact DH description of an arm, as written in a TOML file (`[[links]]` rows).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhSpec {
    /// Arm name.
    pub name: String,
    /// Gravity in the base frame \[m/s²\].
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Rows, joint 1 first.
    pub links: Vec<DhRowSpec>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// One DH row with inertial data (see [`DhLink`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhRowSpec {
    /// `"revolute"` (default) or `"prismatic"`.
    #[serde(default = "default_kind")]
    pub kind: String,
    /// `a` \[m\].
    pub a: f64,
    /// `α` \[rad\].
    pub alpha: f64,
    /// `d` \[m\].
    pub d: f64,
    /// `θ` offset \[rad\].
    #[serde(default)]
    pub theta: f64,
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in frame i \[m\].
    #[serde(default)]
    pub com: [f64; 3],
    /// Inertia about the centre of mass `[ixx, iyy, izz, ixy, ixz, iyz]` \[kg·m²\].
    #[serde(default)]
    pub inertia: [f64; 6],
}

fn default_kind() -> String {
    "revolute".into()
}

impl DhSpec {
    /// Parses a TOML DH description (`file` names it in errors).
    pub fn from_toml_str(text: &str, file: &str) -> Result<ChainDescription, UrdfError> {
        let spec: DhSpec = toml::from_str(text)
            .map_err(|e| UrdfError::Parse { file: file.into(), message: e.message().replace('\n', " ") })?;
        spec.description()
    }

    /// The chain of this table.
    pub fn description(&self) -> Result<ChainDescription, UrdfError> {
        let mut rows = Vec::new();
        for (i, r) in self.links.iter().enumerate() {
            let kind = match r.kind.as_str() {
                "revolute" => JointKind::Revolute,
                "prismatic" => JointKind::Prismatic,
                other => {
                    return Err(UrdfError::UnsupportedJoint { joint: format!("joint_{}", i + 1), kind: other.into() });
                }
            };
            let t = r.inertia;
            rows.push(DhLink {
                kind,
                a: r.a,
                alpha: r.alpha,
                d: r.d,
                theta: r.theta,
                mass: r.mass,
                com: V3::from(r.com),
                inertia: M3::new(t[0], t[3], t[4], t[3], t[1], t[5], t[4], t[5], t[2]),
            });
        }
        ChainDescription::from_dh(&self.name, &rows, Se3::IDENTITY, Se3::IDENTITY, V3::from(self.gravity))
    }
}
