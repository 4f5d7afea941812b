//! # Chains from URDF files and DH tables
//!
//! [`ChainDescription`] is the runtime-sized form of a chain (names included); the fixed-size
//! [`ChainModel<N>`] that the algorithms run on is made by [`ChainDescription::model`] once the
//! number of joints is known (`match desc.dof() { 6 => …, 7 => … }`).
//!
//! URDF (parsed by the `urdf-rs` crate after an XML pass that drops visual-only elements):
//! `revolute` and `continuous` joints become revolute joints, `prismatic` prismatic ones; `fixed`
//! joints are merged, their child links' inertias lumped into the moving body they hang from (as
//! Pinocchio does). Joints are numbered as Pinocchio numbers them: depth first from the root, the
//! child joints of a link by name. The tool frame is [`UrdfOptions::tip`] or the end of the unique
//! longest chain. `<dynamics damping friction>` become viscous and Coulomb friction; `<limit>` the
//! position, effort and velocity limits (a zero effort or velocity means "none"). The base link is
//! fixed to the world; gravity is `(0, 0, −9.81)` m/s². `floating`, `planar` and `spherical`
//! joints are rejected; a `<mimic>` on a movable joint couples it to its primary joint by default
//! (no coordinate of its own, [`MimicPolicy`]). A sub-chain ([`UrdfOptions::base`] with
//! [`UrdfOptions::tip`]) keeps only the joints of the path from base to tip; every other movable
//! joint is locked at [`UrdfOptions::locked`]'s value (0 by default) and merged like a fixed
//! joint, as Pinocchio's `buildReducedModel`. Each lumped body is checked for being
//! physical (point masses and semidefinite inertias are); one that is not (an indefinite inertia,
//! or principal moments against the triangle inequality) loads as given with a warning, as
//! Pinocchio loads it, or is refused ([`UrdfOptions::inertia`], [`InertiaPolicy`]). A massless
//! link with an inertia keeps it, with a warning ([`ChainDescription::warnings`]). Whatever the
//! policy, the chain's mass matrix must be positive definite ([`ChainDescription::model`]). Every
//! error names the link or joint at fault.

use dzlab_core::dynamics::chain::coupled::Coupling;
use dzlab_core::dynamics::chain::spatial::{Inertia, M3, Se3, V3, axis_rotation, rpy};
use dzlab_core::dynamics::chain::{ChainError, ChainModel, ChainModelDyn, DhLink, JointKind};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};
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
    /// Negative mass or non-finite inertial numbers; with [`InertiaPolicy::Reject`], also an
    /// inertia that is not positive semi-definite or against the triangle inequality.
    #[error("link `{link}`: inertia is not physical (negative mass, or inertia not positive definite)")]
    BadInertia {
        /// Link.
        link: String,
    },
    /// With [`InertiaPolicy::Reject`]: a body whose lumped inertia (its link and the links fixed
    /// to it) is not physical.
    #[error("link `{link}` with the fixed links {} lumped in: inertia is not physical (negative mass, or not positive semi-definite)", lumped.iter().map(|l| format!("`{l}`")).collect::<Vec<_>>().join(", "))]
    BadLumpedInertia {
        /// The body's own link.
        link: String,
        /// The links fixed to it.
        lumped: Vec<String>,
    },
    /// The mass matrix is singular: a joint moves nothing with mass or inertia.
    #[error(
        "joint `{joint}`: the bodies it moves are massless (no mass or inertia off its axis): the mass matrix is singular"
    )]
    Massless {
        /// Joint.
        joint: String,
    },
    /// Two `<link>` elements with one name.
    #[error("link `{link}` is defined twice")]
    DuplicateLink {
        /// Link.
        link: String,
    },
    /// Two `<joint>` elements with one name.
    #[error("joint `{joint}` is defined twice")]
    DuplicateJoint {
        /// Joint.
        joint: String,
    },
    /// A `<robot>` without any `<link>`.
    #[error("{file}: robot `{robot}` has no link")]
    EmptyRobot {
        /// Robot name.
        robot: String,
        /// File.
        file: String,
    },
    /// A movable joint with `<mimic>` under [`MimicPolicy::Reject`].
    #[error("joint `{joint}`: <mimic joint=\"{mimicked}\"> refused (mimic = \"reject\"; \"coupled\" follows it)")]
    Mimic {
        /// The mimic joint.
        joint: String,
        /// The joint it follows.
        mimicked: String,
    },
    /// No `tip` given and several chains are longest.
    #[error("the tool frame is ambiguous: the longest chains end at {}; name one with `tip` in [plant]", candidates.iter().map(|l| format!("`{l}`")).collect::<Vec<_>>().join(", "))]
    AmbiguousTip {
        /// The links at the ends of the longest chains.
        candidates: Vec<String>,
    },
    /// A `tip` that cannot be the tool frame.
    #[error("tip `{link}`: {what}")]
    BadTip {
        /// The link asked for.
        link: String,
        /// Why not.
        what: String,
    },
    /// A `base` (sub-chain selection) that cannot start the simulated chain.
    #[error("base `{link}`: {what}")]
    BadBase {
        /// The link asked for.
        link: String,
        /// Why not.
        what: String,
    },
    /// A `locked` entry (sub-chain selection) that cannot be locked.
    #[error("locked joint `{joint}`: {what}")]
    BadLocked {
        /// The joint named.
        joint: String,
        /// Why not.
        what: String,
    },
    /// A `<link>` element that cannot be read.
    #[error("link `{link}`: {what}")]
    BadLink {
        /// Link.
        link: String,
        /// What is wrong.
        what: String,
    },
    /// A joint parameter out of range, or a `<joint>` element that cannot be read.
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
    /// Tool frame in body `tool_body`.
    pub tool: Se3,
    /// The body the tool frame is fixed to (see [`ChainModel::tool_body`]).
    pub tool_body: usize,
    /// Every link's frame: `(link name, moving body it belongs to (None = base), placement in that
    /// body)` (URDF only; empty for DH tables and fixed-size models). [`ChainDescription::set_tip`]
    /// picks the tool frame from it.
    pub frames: Vec<(String, Option<usize>, Se3)>,
    /// What the loader tolerated but a user should know (one line each, naming the link or joint):
    /// a massless link with an inertia, a body whose inertia is not physical (loaded as given,
    /// [`InertiaPolicy::Warn`]), a movable joint without `<limit>`, an ignored `<mimic>`.
    pub warnings: Vec<String>,
    /// Bodies (joint indices) whose inertia is not physical and was loaded as given under
    /// [`InertiaPolicy::Warn`]: [`ChainDescription::model`] does not refuse them for it (the mass
    /// matrix must still be positive definite). Empty for DH tables and fixed-size models.
    pub unphysical_bodies: Vec<usize>,
    /// The mimic joints ([`MimicPolicy::Coupled`]): each follows another joint and has no
    /// coordinate of its own ([`Self::coordinates`], [`Self::coupling`]). Empty otherwise.
    pub mimic: Vec<MimicJoint>,
}

fn pose(p: &urdf_rs::Pose) -> Se3 {
    Se3 { rot: rpy(p.rpy[0], p.rpy[1], p.rpy[2]), trans: V3::new(p.xyz[0], p.xyz[1], p.xyz[2]) }
}

/// The spatial inertia of one URDF link in the link frame. Only the numbers are checked here
/// (finite, mass ≥ 0); whether the inertia is physical is checked on the lumped body.
fn link_inertia(l: &urdf_rs::Link) -> Result<Inertia, UrdfError> {
    let i = &l.inertial;
    let t = &i.inertia;
    let ic = M3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let m = i.mass.value;
    let frame = pose(&i.origin);
    let finite = m.is_finite() && ic.iter().chain(frame.trans.iter()).all(|x| x.is_finite());
    if !(finite && m >= 0.0) {
        return Err(UrdfError::BadInertia { link: l.name.clone() });
    }
    // A massless link's centre of mass means nothing: its rotational inertia (if any) is kept
    // about the link origin, as Pinocchio keeps `Inertia(0, c, I)`.
    let com = if m > 0.0 { frame.trans } else { V3::zeros() };
    Ok(Se3 { rot: M3::identity(), trans: com }.act_inertia(&Inertia::from_com(
        m,
        V3::zeros(),
        frame.rot * ic * frame.rot.transpose(),
    )))
}

/// What the XML pass learnt before `urdf-rs` reads the text.
struct Scan {
    /// The text with the visual-only elements removed.
    text: String,
    /// Movable joints without a `<limit>` element.
    no_limit: Vec<String>,
}

/// Reads the XML once: rejects an empty `<robot>` and duplicate link or joint names, notes
/// movable joints without `<limit>`, and drops what only draws the robot (`<visual>`,
/// `<collision>`, `<material>`, `<gazebo>`, `<transmission>`), so that a `<texture/>` without a
/// filename (iCub, Romeo) or a mesh the dynamics never use cannot fail the load.
fn scan(text: &str, file: &str) -> Result<Scan, UrdfError> {
    let parse = |message: String| UrdfError::Parse { file: file.into(), message: message.replace('\n', " ") };
    let mut root: xml::Element = text.parse().map_err(|e: xml::BuilderError| parse(e.to_string()))?;
    if root.name != "robot" {
        return Err(parse(format!("the root element is <{}>, not <robot>", root.name)));
    }
    let robot = root.get_attribute("name", None).unwrap_or_default().to_string();
    let mut links: HashSet<String> = HashSet::new();
    let mut joints: HashSet<String> = HashSet::new();
    let mut no_limit = Vec::new();
    let mut kept = Vec::new();
    for c in std::mem::take(&mut root.children) {
        let xml::Xml::ElementNode(mut e) = c else { continue };
        match e.name.as_str() {
            "link" => {
                let name = e.get_attribute("name", None).unwrap_or_default().to_string();
                if !links.insert(name.clone()) {
                    return Err(UrdfError::DuplicateLink { link: name });
                }
                e.children
                    .retain(|c| !matches!(c, xml::Xml::ElementNode(v) if v.name == "visual" || v.name == "collision"));
                kept.push(xml::Xml::ElementNode(e));
            }
            "joint" => {
                let name = e.get_attribute("name", None).unwrap_or_default().to_string();
                if !joints.insert(name.clone()) {
                    return Err(UrdfError::DuplicateJoint { joint: name });
                }
                // A repeated element (two `<axis>`, two `<limit>`) would otherwise be a parser
                // error that names no joint.
                for tag in [
                    "parent",
                    "child",
                    "origin",
                    "axis",
                    "limit",
                    "dynamics",
                    "mimic",
                    "calibration",
                    "safety_controller",
                ] {
                    let count =
                        e.children.iter().filter(|c| matches!(c, xml::Xml::ElementNode(v) if v.name == tag)).count();
                    if count > 1 {
                        return Err(UrdfError::BadJoint {
                            joint: name,
                            what: format!("{count} <{tag}> elements (a joint has at most one)"),
                        });
                    }
                }
                let movable = matches!(e.get_attribute("type", None), Some("revolute" | "prismatic"));
                if movable && e.get_child("limit", None).is_none() {
                    no_limit.push(name);
                }
                kept.push(xml::Xml::ElementNode(e));
            }
            _ => {}
        }
    }
    if links.is_empty() {
        return Err(UrdfError::EmptyRobot { robot, file: file.into() });
    }
    root.children = kept;
    Ok(Scan { text: root.to_string(), no_limit })
}

/// When `urdf-rs` refuses the (scanned) text, the first `<joint>` or `<link>` it refuses on its
/// own, as an error naming it (a `type="revolutee"`, an `<axis xyz="1 0">`, a `<limit>` without
/// `velocity`, a joint without `<parent>`), so the parser's message is tied to its element.
fn element_at_fault(text: &str) -> Option<UrdfError> {
    let root: xml::Element = text.parse().ok()?;
    for c in &root.children {
        let xml::Xml::ElementNode(e) = c else { continue };
        let alone = format!("<robot name=\"r\">{e}</robot>");
        let Err(err) = urdf_rs::read_from_string(&alone) else { continue };
        let name = e.get_attribute("name", None).unwrap_or_default().to_string();
        let what = format!("cannot read it: {}", err.to_string().replace('\n', " "));
        match e.name.as_str() {
            "joint" => return Some(UrdfError::BadJoint { joint: name, what }),
            "link" => return Some(UrdfError::BadLink { link: name, what }),
            _ => {}
        }
    }
    None
}

/// How the loader treats a `<mimic joint multiplier offset>` element on a movable joint.
///
/// In scenario files: `[plant] mimic = "coupled" | "independent" | "reject"` (of a `kind = "urdf"`
/// plant; default `"coupled"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MimicPolicy {
    /// The mimic joint follows its primary joint, `q = multiplier · q_primary + offset`, and has
    /// no coordinate of its own (default), as Pinocchio's `buildModelFromUrdf(…, mimic=True)`
    /// builds it: the chain's coordinates are its other movable joints, in model order
    /// ([`ChainDescription::coordinates`]), and its dynamics are those of the full chain reduced
    /// by the constant coupling ([`dzlab_core::dynamics::chain::coupled`]). The primary must be a
    /// movable joint that is not itself a mimic joint.
    #[default]
    Coupled,
    /// The mimic joint becomes an independent joint with its own coordinate, as Pinocchio's
    /// `buildModelFromUrdf(…, mimic=False)` (its default) builds it; a warning names each one.
    Independent,
    /// An error naming the joint.
    Reject,
}

impl MimicPolicy {
    /// Whether this is the default ([`MimicPolicy::Coupled`]).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// A mimic joint of a chain loaded with [`MimicPolicy::Coupled`]: joint `joint` (full model
/// index) is `multiplier · q[primary] + offset`, `primary` a full model index too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MimicJoint {
    /// The mimic joint.
    pub joint: usize,
    /// The joint it follows.
    pub primary: usize,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset \[rad or m\].
    pub offset: f64,
}

/// How the loader treats a body (a link with the links fixed to it lumped in) whose inertia is not
/// physical: a rotational inertia about the centre of mass that is not positive semi-definite, or
/// whose principal moments break the triangle inequality (`a + b ≥ c`: no mass distribution has
/// them). Point masses and semidefinite inertias (a thin rod) are physical and load under either
/// policy; a negative mass or a non-finite number is an error under either.
///
/// The default is [`Warn`](Self::Warn): Pinocchio does not check inertias and loads such files,
/// and third-party files have such bodies (two Romeo files of `example-robot-data`). Refusing a
/// file Pinocchio loads is a loader failure for a lab whose models come from those files; the
/// numbers are loaded exactly as given, so the dynamics are Pinocchio's, and the warning says
/// which body and why. Whether the model is usable is still decided by the mass matrix
/// ([`ChainDescription::model`] refuses one that is not positive definite), so an indefinite body
/// that leaves the chain unable to move is refused either way. [`Reject`](Self::Reject) is for a
/// model that must stay physical (an edit that breaks a body is then an error, not a warning).
///
/// In scenario files: `[plant] inertia = "warn" | "reject"` (of a `kind = "urdf"` plant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InertiaPolicy {
    /// Load the numbers as given, as Pinocchio does, with a warning naming the link (and the
    /// links lumped into it) and why: the smallest principal moment when it is negative, else the
    /// triangle inequality that fails (default).
    #[default]
    Warn,
    /// An error naming the link ([`UrdfError::BadInertia`], or [`UrdfError::BadLumpedInertia`]
    /// naming the links lumped into it).
    Reject,
}

impl InertiaPolicy {
    /// Whether this is the default ([`InertiaPolicy::Warn`]).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Why the rotational inertia `i_c` (about the centre of mass) is not physical, in words, from its
/// principal moments (frame-independent): the negative one, or the triangle inequality that fails.
fn why_unphysical(i_c: &M3) -> String {
    let sym = (i_c + i_c.transpose()) * 0.5;
    let mut ev: Vec<f64> = sym.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    let (a, b, c) = (ev[0], ev[1], ev[2]);
    let moments = format!("principal moments {a:.6e}, {b:.6e}, {c:.6e} kg·m²");
    if a < 0.0 {
        format!("not positive semi-definite: smallest principal moment {a:.6e} kg·m² < 0 ({moments})")
    } else if a + b < c {
        format!("principal moments break the triangle inequality: {a:.6e} + {b:.6e} = {:.6e} < {c:.6e} kg·m²", a + b)
    } else {
        format!("not positive semi-definite or against the triangle inequality within tolerance ({moments})")
    }
}

/// Options of [`ChainDescription::from_urdf_str_with`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UrdfOptions {
    /// The link (or fixed frame) that is the tool frame; `None`: the end of the unique longest
    /// chain, i.e. the leaf link farthest from the root (joints counted, fixed ones included)
    /// among those that move; an error naming the candidates when several are farthest. With
    /// [`Self::base`], also the end of the simulated path; `None` there: the one chain end under
    /// `base` (the one leaf link below it whose path from `base` has a movable joint), an error
    /// naming the candidates when it has several.
    pub tip: Option<String>,
    /// Sub-chain selection: the link where the simulated chain starts. `Some`: the chain is the
    /// path from `base` down to [`Self::tip`] (which must lie strictly below it); every movable
    /// joint off that path (above `base`, on other branches, below `tip`) is locked at its value
    /// in [`Self::locked`] (0 when not named) and becomes a fixed joint, so the bodies behind it
    /// are merged rigidly into the body they hang from (fixed to the world above `base`), as
    /// Pinocchio's `buildReducedModel` does. The chain stays in the root link's frame (gravity,
    /// tool pose), as in Pinocchio's reduced model. Mimic joints ([`MimicPolicy::Coupled`]) follow
    /// their primary: one whose primary is locked is locked at `multiplier · value + offset`,
    /// one whose primary is on the path is kept (it moves with it). `None`: the whole tree.
    pub base: Option<String>,
    /// The locked joints' values by joint name \[rad or m\] (only with [`Self::base`]): a
    /// movable joint off the path that is not a coupled mimic joint; the joints not named are
    /// locked at 0.
    pub locked: BTreeMap<String, f64>,
    /// What to do with `<mimic>`.
    pub mimic: MimicPolicy,
    /// What to do with a body whose inertia is not physical (default: load it with a warning).
    pub inertia: InertiaPolicy,
}

/// The default tip of a sub-chain (`base` without `tip`): the one chain end under `base`, i.e.
/// the one leaf link below it whose path from `base` has a movable joint; an error naming the
/// candidates when there are several (or saying that none moves).
fn default_sub_chain_tip(robot: &urdf_rs::Robot, base: &str) -> Result<String, UrdfError> {
    use urdf_rs::JointType as T;
    let movable = |j: &urdf_rs::Joint| matches!(j.joint_type, T::Revolute | T::Continuous | T::Prismatic);
    let mut ends: Vec<&str> = Vec::new();
    let mut stack = vec![(base, false)];
    let mut visited = 0;
    while let Some((link, moves)) = stack.pop() {
        visited += 1;
        if visited > robot.links.len() {
            return Err(UrdfError::Loop { link: link.into() });
        }
        let mut leaf = true;
        for j in robot.joints.iter().filter(|j| j.parent.link == link) {
            leaf = false;
            stack.push((j.child.link.as_str(), moves || movable(j)));
        }
        if leaf && moves {
            ends.push(link);
        }
    }
    ends.sort_unstable();
    match ends.as_slice() {
        [one] => Ok(one.to_string()),
        [] => Err(UrdfError::BadBase {
            link: base.into(),
            what: "no movable joint below it, so no chain to simulate (and no default `tip`)".into(),
        }),
        several => Err(UrdfError::BadBase {
            link: base.into(),
            what: format!(
                "without `tip`, the tip is the one chain end under base, and it has {}: {}; name one with `tip` in [plant]",
                several.len(),
                several.iter().map(|l| format!("`{l}`")).collect::<Vec<_>>().join(", ")
            ),
        }),
    }
}

/// The joints that the sub-chain selection ([`UrdfOptions::base`]) locks, by index in
/// `robot.joints`, with the value each is locked at (empty without `base`), and the tip
/// ([`UrdfOptions::tip`], or without it the one chain end under `base`,
/// [`default_sub_chain_tip`]; `None` without `base`). Checks `base`, `tip` and `locked`, each
/// error naming the field's value and what is allowed.
fn sub_chain_locks(
    robot: &urdf_rs::Robot,
    parent_joint: &HashMap<&str, usize>,
    root: &str,
    options: &UrdfOptions,
) -> Result<(HashMap<usize, f64>, Option<String>), UrdfError> {
    let Some(base) = options.base.as_deref() else {
        if let Some(name) = options.locked.keys().next() {
            return Err(UrdfError::BadLocked {
                joint: name.clone(),
                what: "`locked` needs `base` (it gives the values of the joints off the path from base to tip)".into(),
            });
        }
        return Ok((HashMap::new(), None));
    };
    let quoted = |names: &mut Vec<&str>| {
        names.sort_unstable();
        names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
    };
    let has_link = |name: &str| robot.links.iter().any(|l| l.name == name);
    let all_links = || quoted(&mut robot.links.iter().map(|l| l.name.as_str()).collect());
    if !has_link(base) {
        return Err(UrdfError::BadBase {
            link: base.into(),
            what: format!("no such link in the model (its links: {})", all_links()),
        });
    }
    let tip = match &options.tip {
        Some(t) => t.clone(),
        None => default_sub_chain_tip(robot, base)?,
    };
    let tip = tip.as_str();
    if !has_link(tip) {
        return Err(UrdfError::BadTip {
            link: tip.into(),
            what: format!("no such link in the model (its links: {})", all_links()),
        });
    }
    // The path: the joints from tip up to base.
    if tip == base {
        return Err(UrdfError::BadTip {
            link: tip.into(),
            what: "it is the base itself: the path from base to tip has no joint".into(),
        });
    }
    let mut path: HashSet<usize> = HashSet::new();
    let mut n = tip;
    while n != base {
        match parent_joint.get(n) {
            Some(&k) if path.len() <= robot.joints.len() => {
                path.insert(k);
                n = robot.joints[k].parent.link.as_str();
            }
            Some(_) => return Err(UrdfError::Loop { link: n.into() }),
            None => {
                return Err(UrdfError::BadTip {
                    link: tip.into(),
                    what: format!(
                        "it is not below base `{base}` (the path from the root `{root}` to `{tip}` does not pass through it): the tip must be a link under the base"
                    ),
                });
            }
        }
    }
    use urdf_rs::JointType as T;
    let movable = |j: &urdf_rs::Joint| matches!(j.joint_type, T::Revolute | T::Continuous | T::Prismatic);
    if !path.iter().any(|&k| movable(&robot.joints[k])) {
        return Err(UrdfError::BadTip {
            link: tip.into(),
            what: format!("the path from base `{base}` to it has no movable joint"),
        });
    }
    let index: HashMap<&str, usize> = robot.joints.iter().enumerate().map(|(k, j)| (j.name.as_str(), k)).collect();
    // A coupled mimic joint's (primary index, multiplier, offset); the primary must be a movable
    // joint that is not itself a mimic joint (the errors of the whole-tree load).
    let coupled = |k: usize| -> Result<Option<(usize, f64, f64)>, UrdfError> {
        let j = &robot.joints[k];
        let (Some(m), MimicPolicy::Coupled) = (&j.mimic, options.mimic) else { return Ok(None) };
        let bad = |what: String| UrdfError::BadJoint { joint: j.name.clone(), what };
        let p = match index.get(m.joint.as_str()) {
            Some(&p) if movable(&robot.joints[p]) => p,
            _ => return Err(bad(format!("<mimic joint=\"{}\">: no movable joint of that name", m.joint))),
        };
        if robot.joints[p].mimic.is_some() {
            return Err(bad(format!("<mimic joint=\"{}\">: that joint is itself a mimic joint", m.joint)));
        }
        Ok(Some((p, m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0))))
    };
    // `locked` names movable joints off the path that are not coupled mimic joints.
    let mut lockable = vec![];
    for (k, j) in robot.joints.iter().enumerate() {
        if movable(j) && !path.contains(&k) && coupled(k)?.is_none() {
            lockable.push(j.name.as_str());
        }
    }
    let lockable = quoted(&mut lockable);
    for (name, &value) in &options.locked {
        let bad = |what: String| UrdfError::BadLocked { joint: name.clone(), what };
        let Some(&k) = index.get(name.as_str()) else {
            return Err(bad(format!("no such joint in the model (the joints that can be locked: {lockable})")));
        };
        let j = &robot.joints[k];
        if path.contains(&k) {
            return Err(bad(format!(
                "it is on the path from base `{base}` to tip `{tip}`, the simulated chain (the joints that can be locked: {lockable})"
            )));
        }
        if !movable(j) {
            return Err(bad(format!(
                "it is a {} joint, nothing to lock (the joints that can be locked: {lockable})",
                format!("{:?}", j.joint_type).to_lowercase()
            )));
        }
        if let Some((p, ..)) = coupled(k)? {
            return Err(bad(format!(
                "it is a mimic joint of `{}` (mimic = \"coupled\"): it follows that joint; lock `{}` instead",
                robot.joints[p].name, robot.joints[p].name
            )));
        }
        if !value.is_finite() {
            return Err(bad(format!("value {value} is not finite (rad, or m for a prismatic joint)")));
        }
    }
    let value_of = |k: usize| options.locked.get(&robot.joints[k].name).copied().unwrap_or(0.0);
    let mut locks = HashMap::new();
    for (k, j) in robot.joints.iter().enumerate() {
        if !movable(j) {
            continue;
        }
        match coupled(k)? {
            // A mimic joint moves with its primary when that is simulated, else it is locked
            // where its primary is.
            Some((p, _, _)) if path.contains(&p) => {}
            Some((p, m, o)) => {
                locks.insert(k, m * value_of(p) + o);
            }
            None if path.contains(&k) => {}
            None => {
                locks.insert(k, value_of(k));
            }
        }
    }
    Ok((locks, Some(tip.to_string())))
}

impl ChainDescription {
    /// Reads a URDF file (default options: the tool at the end of the unique longest chain,
    /// `<mimic>` coupled, an unphysical inertia loaded with a warning).
    pub fn from_urdf_file(path: &Path) -> Result<Self, UrdfError> {
        Self::from_urdf_file_with(path, &UrdfOptions::default())
    }

    /// Reads a URDF file with options.
    pub fn from_urdf_file_with(path: &Path, options: &UrdfOptions) -> Result<Self, UrdfError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| UrdfError::Parse { file: path.display().to_string(), message: e.to_string() })?;
        Self::from_urdf_str_with(&text, &path.display().to_string(), options)
    }

    /// Parses URDF text (`file` names it in errors), default options.
    pub fn from_urdf_str(text: &str, file: &str) -> Result<Self, UrdfError> {
        Self::from_urdf_str_with(text, file, &UrdfOptions::default())
    }

    /// Parses URDF text (`file` names it in errors) with options.
    pub fn from_urdf_str_with(text: &str, file: &str, options: &UrdfOptions) -> Result<Self, UrdfError> {
        let sc = scan(text, file)?;
        let robot = urdf_rs::read_from_string(&sc.text).map_err(|e| {
            element_at_fault(&sc.text)
                .unwrap_or_else(|| UrdfError::Parse { file: file.into(), message: e.to_string().replace('\n', " ") })
        })?;
        let mut d = Self::from_robot(&robot, options)?;
        for j in sc.no_limit {
            d.warnings.push(format!(
                "joint `{j}`: no <limit> (urdfdom and so Pinocchio reject this file): no position, effort or velocity limit"
            ));
        }
        Ok(d)
    }

    fn from_robot(robot: &urdf_rs::Robot, options: &UrdfOptions) -> Result<Self, UrdfError> {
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
        // Pinocchio's order: depth first from the root, the child joints of a link in the order of
        // their names (urdfdom keeps them in a name-keyed map), so the numbering does not depend on
        // the order of the elements in the file.
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (k, j) in robot.joints.iter().enumerate() {
            children.entry(j.parent.link.as_str()).or_default().push(k);
        }
        for c in children.values_mut() {
            c.sort_by(|&a, &b| robot.joints[a].name.as_bytes().cmp(robot.joints[b].name.as_bytes()));
        }
        let kids = |name: &str| children.get(name).map(Vec::as_slice).unwrap_or(&[]);
        let (locks, sub_chain_tip) = sub_chain_locks(robot, &parent_joint, root, options)?;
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
            tool_body: 0,
            frames: vec![],
            warnings: vec![],
            unphysical_bodies: vec![],
            mimic: vec![],
        };
        // Mimic joints under `MimicPolicy::Coupled`: (joint index, primary's name, multiplier, offset).
        let mut mimics: Vec<(usize, String, f64, f64)> = vec![];
        // Links lumped into each body (the body's own link first).
        let mut lumped: Vec<Vec<String>> = vec![];
        // Depth of each link (joints from the root) and whether it has children, for the default tip.
        let mut depth: Vec<usize> = vec![];
        let mut leaf: Vec<bool> = vec![];
        let mut visit = |d: &mut ChainDescription,
                         lumped: &mut Vec<Vec<String>>,
                         name: &str,
                         body: Option<usize>,
                         x: Se3,
                         level: usize|
         -> Result<(), UrdfError> {
            let link = links[name];
            let y = link_inertia(link)?;
            if let Some(b) = body {
                if y.m == 0.0 && y.i_o.abs().max() > 0.0 {
                    d.warnings.push(format!(
                        "link `{name}`: massless with a nonzero inertia (pybullet's convention): its rotational inertia is kept and its centre of mass dropped, as Pinocchio does"
                    ));
                }
                d.inertia[b] = d.inertia[b].add(&x.act_inertia(&y));
                if lumped[b].first().map(String::as_str) != Some(name) {
                    lumped[b].push(name.to_string());
                }
            }
            d.frames.push((name.to_string(), body, x));
            depth.push(level);
            leaf.push(kids(name).is_empty());
            Ok(())
        };
        visit(&mut d, &mut lumped, root, None, Se3::IDENTITY, 0)?;
        // Stack of (joint, body of its parent link, placement of the parent link in that body, depth).
        let mut stack: Vec<(usize, Option<usize>, Se3, usize)> =
            kids(root).iter().rev().map(|&k| (k, None, Se3::IDENTITY, 1)).collect();
        while let Some((k, body, x, level)) = stack.pop() {
            let j = &robot.joints[k];
            let mut origin = x.compose(&pose(&j.origin));
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Some(JointKind::Revolute),
                urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
                urdf_rs::JointType::Fixed => None,
                ref other => {
                    return Err(UrdfError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            };
            // A joint the sub-chain selection locks is a fixed joint at its locked value.
            let kind = match (kind, locks.get(&k)) {
                (Some(kind), Some(&value)) => {
                    let a = V3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                    let n = a.norm();
                    if !(n.is_finite() && n > 1e-12) {
                        return Err(UrdfError::ZeroAxis { joint: j.name.clone() });
                    }
                    let a = a / n;
                    let motion = match kind {
                        JointKind::Revolute => {
                            let (s, c) = value.sin_cos();
                            Se3 { rot: axis_rotation(&a, s, c), trans: V3::zeros() }
                        }
                        JointKind::Prismatic => Se3 { rot: M3::identity(), trans: a * value },
                    };
                    origin = origin.compose(&motion);
                    let (lo, up) = (j.limit.lower, j.limit.upper);
                    let limited =
                        j.joint_type != urdf_rs::JointType::Continuous && lo <= up && !(lo == 0.0 && up == 0.0);
                    if limited && !(lo..=up).contains(&value) {
                        d.warnings.push(format!(
                            "joint `{}`: locked at {value}, outside its position limits [{lo}, {up}] (the model's <limit>)",
                            j.name
                        ));
                    }
                    None
                }
                (kind, _) => kind,
            };
            let child = j.child.link.as_str();
            let (cbody, cx) = match kind {
                None => (body, origin),
                Some(kind) => {
                    if let Some(m) = &j.mimic {
                        match options.mimic {
                            MimicPolicy::Reject => {
                                return Err(UrdfError::Mimic { joint: j.name.clone(), mimicked: m.joint.clone() });
                            }
                            MimicPolicy::Independent => d.warnings.push(format!(
                                "joint `{}`: <mimic joint=\"{}\"> ignored, the joint has its own coordinate",
                                j.name, m.joint
                            )),
                            MimicPolicy::Coupled => {
                                let (mult, off) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
                                if !(mult.is_finite() && off.is_finite()) {
                                    return Err(UrdfError::BadJoint {
                                        joint: j.name.clone(),
                                        what: "<mimic> multiplier or offset not finite".into(),
                                    });
                                }
                                mimics.push((d.joint_names.len(), m.joint.clone(), mult, off));
                            }
                        }
                    }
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
                    // Bullet's convention (pybullet_data's files): lower > upper means no limit.
                    let (lower, upper) = if lower > upper {
                        d.warnings.push(format!(
                            "joint `{}`: limit lower {lower} > upper {upper}: read as unlimited (Bullet's convention)",
                            j.name
                        ));
                        (f64::NEG_INFINITY, f64::INFINITY)
                    } else {
                        (lower, upper)
                    };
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
                    lumped.push(vec![j.child.link.clone()]);
                    (Some(idx), Se3::IDENTITY)
                }
            };
            visit(&mut d, &mut lumped, child, cbody, cx, level)?;
            stack.extend(kids(child).iter().rev().map(|&k| (k, cbody, cx, level + 1)));
        }
        if d.frames.len() != robot.links.len() {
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
        for (joint, primary, multiplier, offset) in &mimics {
            let name = &d.joint_names[*joint];
            let bad = |what: String| UrdfError::BadJoint { joint: name.clone(), what };
            let Some(p) = d.joint_names.iter().position(|n| n == primary) else {
                return Err(bad(format!("<mimic joint=\"{primary}\">: no movable joint of that name")));
            };
            if mimics.iter().any(|m| m.0 == p) {
                return Err(bad(format!("<mimic joint=\"{primary}\">: that joint is itself a mimic joint")));
            }
            d.mimic.push(MimicJoint { joint: *joint, primary: p, multiplier: *multiplier, offset: *offset });
        }
        // Each lumped body is checked (a point mass or a semidefinite inertia is physical; whether
        // the chain can move is the mass-matrix test of `model`). One that is not is refused or,
        // under `InertiaPolicy::Warn`, loaded as given with a warning.
        for (b, y) in d.inertia.iter().enumerate() {
            if !dzlab_core::dynamics::chain::inertia_is_physical(y.m, &y.i_com()) {
                let names = &lumped[b];
                match options.inertia {
                    InertiaPolicy::Reject => {
                        return Err(if names.len() == 1 {
                            UrdfError::BadInertia { link: names[0].clone() }
                        } else {
                            UrdfError::BadLumpedInertia { link: names[0].clone(), lumped: names[1..].to_vec() }
                        });
                    }
                    InertiaPolicy::Warn => {
                        let with = if names.len() == 1 {
                            String::new()
                        } else {
                            format!(
                                " with the fixed links {} lumped in",
                                names[1..].iter().map(|l| format!("`{l}`")).collect::<Vec<_>>().join(", ")
                            )
                        };
                        d.warnings.push(format!(
                            "link `{}`{with}: inertia is not physical, {}: loaded as given (as Pinocchio does)",
                            names[0],
                            why_unphysical(&y.i_com())
                        ));
                        d.unphysical_bodies.push(b);
                    }
                }
            }
        }
        match sub_chain_tip.as_ref().or(options.tip.as_ref()) {
            Some(tip) => d.set_tip(tip)?,
            None => {
                // The end of the unique longest chain: the deepest leaf link that moves.
                let end = |i: usize| leaf[i] && d.frames[i].1.is_some();
                let deepest = (0..d.frames.len()).filter(|&i| end(i)).map(|i| depth[i]).max().unwrap_or(0);
                let mut ends: Vec<String> = (0..d.frames.len())
                    .filter(|&i| end(i) && depth[i] == deepest)
                    .map(|i| d.frames[i].0.clone())
                    .collect();
                ends.sort();
                match ends.as_slice() {
                    [one] => {
                        let one = one.clone();
                        d.set_tip(&one)?
                    }
                    _ => return Err(UrdfError::AmbiguousTip { candidates: ends }),
                }
            }
        }
        Ok(d)
    }

    /// A serial chain from a DH table (names `joint_1`, … and `link_1`, …). Each row is checked
    /// here; the chain as a whole (its mass matrix) when a model is made of it ([`Self::model`],
    /// [`Self::model_dyn`]), once, as for a URDF file.
    pub fn from_dh(name: &str, links: &[DhLink], base: Se3, tool: Se3, gravity: V3) -> Result<Self, UrdfError> {
        if links.is_empty() {
            return Err(UrdfError::NoJoints);
        }
        let names: Vec<String> = (1..=links.len()).map(|i| format!("joint_{i}")).collect();
        let link_names: Vec<String> = (1..=links.len()).map(|i| format!("link_{i}")).collect();
        let m =
            ChainModelDyn::from_dh_rows(links, base, tool, gravity).map_err(|e| chain_error(&names, &link_names, e))?;
        Ok(Self::from_model_dyn(name, &m))
    }

    /// The description of a fixed-size model (joint names `joint_1`, …).
    pub fn from_model<const N: usize>(name: &str, m: &ChainModel<N>) -> Self {
        Self::from_model_dyn(name, &ChainModelDyn::from_fixed(m))
    }

    /// [`Self::from_model`] of a heap-sized model (any joint count).
    pub fn from_model_dyn(name: &str, m: &ChainModelDyn) -> Self {
        let n = m.dof();
        Self {
            name: name.into(),
            joint_names: (1..=n).map(|i| format!("joint_{i}")).collect(),
            link_names: (1..=n).map(|i| format!("link_{i}")).collect(),
            parent: m.parent.clone(),
            kind: m.kind.clone(),
            axis: m.axis.clone(),
            placement: m.placement.clone(),
            inertia: m.inertia.clone(),
            armature: m.armature.clone(),
            viscous: m.viscous.clone(),
            coulomb: m.coulomb.clone(),
            lower: m.lower.clone(),
            upper: m.upper.clone(),
            effort: m.effort.clone(),
            velocity: m.velocity.clone(),
            gravity: m.gravity,
            tool: m.tool,
            tool_body: m.tool_body,
            frames: vec![],
            warnings: vec![],
            unphysical_bodies: vec![],
            mimic: vec![],
        }
    }

    /// Makes the frame of link `link` (any link, a frame fixed to a moving body included) the
    /// tool frame. A link fixed to the base does not move and is refused.
    pub fn set_tip(&mut self, link: &str) -> Result<(), UrdfError> {
        let Some((_, body, x)) = self.frames.iter().find(|(name, ..)| name == link) else {
            return Err(UrdfError::BadTip { link: link.into(), what: "no such link in the model".into() });
        };
        let Some(b) = *body else {
            return Err(UrdfError::BadTip {
                link: link.into(),
                what: "it is fixed to the base and does not move".into(),
            });
        };
        self.tool = *x;
        self.tool_body = b;
        Ok(())
    }

    /// Number of movable joints (mimic joints included).
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// The joints that are coordinates (full model indices, in model order): every movable joint
    /// but the mimic joints ([`Self::mimic`]).
    pub fn coordinates(&self) -> Vec<usize> {
        (0..self.dof()).filter(|j| !self.mimic.iter().any(|m| m.joint == *j)).collect()
    }

    /// The coupling of the full chain's joints to [`Self::coordinates`] (`q_full = G q + o`); for a
    /// chain without mimic joints, the identity.
    pub fn coupling(&self) -> Coupling {
        let coords = self.coordinates();
        let index = |j: usize| coords.iter().position(|&c| c == j).expect("a coordinate");
        let n = self.dof();
        let mut c =
            Coupling { source: vec![0; n], multiplier: vec![1.0; n], offset: vec![0.0; n], coordinates: coords.len() };
        for j in 0..n {
            match self.mimic.iter().find(|m| m.joint == j) {
                Some(m) => {
                    c.source[j] = index(m.primary);
                    c.multiplier[j] = m.multiplier;
                    c.offset[j] = m.offset;
                }
                None => c.source[j] = index(j),
            }
        }
        c
    }

    /// The fixed-size model, validated (errors name the joint or link): a body whose inertia is
    /// not physical is refused unless the loader accepted it ([`Self::unphysical_bodies`]); the
    /// mass matrix must be positive definite in any case.
    pub fn model<const N: usize>(&self) -> Result<ChainModel<N>, UrdfError> {
        if self.dof() != N {
            return Err(UrdfError::WrongDof { expected: N, found: self.dof() });
        }
        Ok(self.model_dyn()?.to_fixed::<N>().expect("the joint count was checked"))
    }

    /// The heap-sized model (any joint count), validated as [`Self::model`] is.
    pub fn model_dyn(&self) -> Result<ChainModelDyn, UrdfError> {
        let m = ChainModelDyn {
            parent: self.parent.clone(),
            kind: self.kind.clone(),
            axis: self.axis.clone(),
            placement: self.placement.clone(),
            inertia: self.inertia.clone(),
            armature: self.armature.clone(),
            viscous: self.viscous.clone(),
            coulomb: self.coulomb.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            effort: self.effort.clone(),
            velocity: self.velocity.clone(),
            gravity: self.gravity,
            tool: self.tool,
            tool_body: self.tool_body,
        };
        m.validate_accepting(|i| self.unphysical_bodies.contains(&i))
            .map_err(|e| chain_error(&self.joint_names, &self.link_names, e))?;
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
        ChainError::Massless { joint } => UrdfError::Massless { joint: jn(joint) },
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
        Self::parse(text, file)?.description()
    }

    /// The table of a TOML DH description, not yet checked as a chain (`file` names it in
    /// errors): linear in the number of rows, so a caller can bound `links.len()` before a model
    /// is made of it (which validates the mass matrix, `O(n³)`).
    pub fn parse(text: &str, file: &str) -> Result<DhSpec, UrdfError> {
        toml::from_str(text)
            .map_err(|e| UrdfError::Parse { file: file.into(), message: e.message().replace('\n', " ") })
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
