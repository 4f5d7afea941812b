//! The URDF loader on the descriptions people actually have: lumped inertias, the tool frame,
//! Pinocchio's joint order, `<mimic>`, duplicate names, missing limits, visual-only elements.

use dzlab_core::Vector;
use dzlab_core::dynamics::chain::{ChainData, ChainModel, crba};
use dzlab_sim::urdf::{ChainDescription, InertiaPolicy, MimicPolicy, UrdfError, UrdfOptions};

fn inertial(mass: &str, i: [&str; 3]) -> String {
    format!(
        r#"<inertial><origin xyz="0.01 0.02 0.05"/><mass value="{mass}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial>"#,
        i[0], i[1], i[2]
    )
}

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{}</link>"#, inertial("1", ["0.1", "0.1", "0.1"]))
}

fn link_with(name: &str, mass: &str, i: [&str; 3]) -> String {
    format!(r#"<link name="{name}">{}</link>"#, inertial(mass, i))
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, xyz: &str, axis: &str) -> String {
    let limit = if kind == "fixed" { "" } else { r#"<limit lower="-2" upper="2" effort="10" velocity="1"/>"# };
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>{limit}</joint>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!(r#"<?xml version="1.0"?><robot name="r">{}</robot>"#, parts.concat())
}

fn load(text: &str) -> Result<ChainDescription, UrdfError> {
    ChainDescription::from_urdf_str(text, "test.urdf")
}

/// A serial arm with a camera link fixed to the second link, listed after the third joint, and
/// the tool frame `tool0` fixed to the last link.
fn arm_parts() -> Vec<String> {
    vec![
        link("base"),
        link("l1"),
        link("l2"),
        link("l3"),
        r#"<link name="tool0"/>"#.to_string(),
        r#"<link name="camera"/>"#.to_string(),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("j2", "revolute", "l1", "l2", "0 0.1 0.2", "0 1 0"),
        joint("j3", "revolute", "l2", "l3", "0.4 0 0", "0 1 0"),
        joint("cam", "fixed", "l2", "camera", "0.1 0.1 0", "0 0 1"),
        joint("flange", "fixed", "l3", "tool0", "0.3 0 0", "0 0 1"),
    ]
}

#[test]
fn tool_frame_and_model_do_not_depend_on_xml_order() {
    let parts = arm_parts();
    let a = load(&robot(&parts)).unwrap();
    let mut rev = parts.clone();
    rev.reverse();
    let mut shuffled = parts.clone();
    shuffled.rotate_left(4);
    for p in [rev, shuffled] {
        let b = load(&robot(&p)).unwrap();
        assert_eq!(a.joint_names, b.joint_names);
        assert_eq!((a.tool_body, a.tool), (b.tool_body, b.tool));
        assert_eq!(a.model::<3>().unwrap(), b.model::<3>().unwrap());
    }
    // The default tool is tool0 (the end of the longest chain), not the camera listed last.
    let (_, body, x) = a.frames.iter().find(|(n, ..)| n == "tool0").unwrap();
    assert_eq!((Some(a.tool_body), a.tool), (*body, *x));
    assert_eq!(a.tool_body, 2);
    assert!((a.tool.trans - dzlab_core::dynamics::chain::spatial::V3::new(0.3, 0.0, 0.0)).norm() < 1e-15);
}

#[test]
fn tip_can_be_any_moving_link_and_is_checked() {
    let text = robot(&arm_parts());
    let opts = |tip: &str| UrdfOptions { tip: Some(tip.into()), ..UrdfOptions::default() };
    let d = ChainDescription::from_urdf_str_with(&text, "t", &opts("camera")).unwrap();
    assert_eq!(d.tool_body, 1, "the camera moves with l2, the body of j2");
    let m: ChainModel<3> = d.model().unwrap();
    let mut data = ChainData::new();
    let q = Vector::<3>::new(0.3, -0.4, 0.5);
    let jac = dzlab_core::dynamics::chain::tool_jacobian(&m, &mut data, &q);
    assert_eq!(jac.column(2).norm(), 0.0, "j3 does not move the camera");
    assert!(jac.column(1).norm() > 0.0);
    let e = ChainDescription::from_urdf_str_with(&text, "t", &opts("base")).unwrap_err();
    assert!(matches!(&e, UrdfError::BadTip { link, .. } if link == "base"), "{e}");
    let e = ChainDescription::from_urdf_str_with(&text, "t", &opts("nowhere")).unwrap_err();
    assert_eq!(e.to_string(), "tip `nowhere`: no such link in the model");
}

#[test]
fn ambiguous_tree_without_tip_names_the_candidates() {
    let mut p = arm_parts();
    p.push(r#"<link name="ee_link"/>"#.into());
    p.push(joint("ee", "fixed", "l3", "ee_link", "0.2 0 0", "0 0 1"));
    let e = load(&robot(&p)).unwrap_err();
    assert!(matches!(&e, UrdfError::AmbiguousTip { candidates } if candidates == &["ee_link", "tool0"]), "{e}");
    assert!(e.to_string().contains("`ee_link`, `tool0`") && e.to_string().contains("tip"), "{e}");
    let opts = UrdfOptions { tip: Some("ee_link".into()), ..UrdfOptions::default() };
    ChainDescription::from_urdf_str_with(&robot(&p), "t", &opts).unwrap();
}

#[test]
fn joint_order_is_pinocchios() {
    // Siblings by joint name (urdfdom's map), depth first: aa, bb, zz, then zz's child mm; the
    // same order as `pinocchio.buildModelFromUrdf` gives for this file.
    let text = robot(&[
        link("base"),
        link("a"),
        link("b"),
        link("c"),
        link("d"),
        joint("zz", "revolute", "base", "a", "0 0 0.1", "0 0 1"),
        joint("mm", "revolute", "a", "d", "0 0 0.1", "0 0 1"),
        joint("aa", "revolute", "base", "b", "0 0 0.1", "0 0 1"),
        joint("bb", "revolute", "base", "c", "0 0 0.1", "0 0 1"),
    ]);
    let opts = UrdfOptions { tip: Some("d".into()), ..UrdfOptions::default() };
    let d = ChainDescription::from_urdf_str_with(&text, "t", &opts).unwrap();
    assert_eq!(d.joint_names, ["aa", "bb", "zz", "mm"]);
    assert_eq!(d.parent, [None, None, None, Some(2)]);
    assert_eq!(d.tool_body, 3);
}

#[test]
fn point_masses_and_semidefinite_inertias_are_accepted() {
    // A point mass (I = 0) fixed to l1, a thin rod (izz = 0) as l2, and an F/T link of 0.1 kg
    // with I = 0 fixed to l2: each body is physical once lumped, and the chain's mass matrix is
    // positive definite.
    let text = robot(&[
        link("base"),
        link("l1"),
        link_with("point", "0.5", ["0", "0", "0"]),
        link_with("rod", "1", ["0.01", "0.01", "0"]),
        link_with("ft", "0.1", ["0", "0", "0"]),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("p", "fixed", "l1", "point", "0.2 0 0", "0 0 1"),
        joint("j2", "revolute", "l1", "rod", "0 0.1 0.2", "0 1 0"),
        joint("f", "fixed", "rod", "ft", "0 0 0.3", "0 0 1"),
    ]);
    let d = load(&text).unwrap();
    d.model::<2>().unwrap();
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
}

#[test]
fn massless_link_with_inertia_is_kept_with_a_warning() {
    // pybullet's convention: mass 0 with an inertia. Pinocchio keeps the rotational inertia.
    let text = robot(&[
        link("base"),
        link("l1"),
        link_with("l2", "0", ["0.02", "0.03", "0.04"]),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("j2", "revolute", "l1", "l2", "0 0.1 0.2", "0 1 0"),
    ]);
    let d = load(&text).unwrap();
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(d.warnings[0].contains("`l2`") && d.warnings[0].contains("massless"), "{}", d.warnings[0]);
    assert_eq!(d.inertia[1].m, 0.0);
    assert!(d.inertia[1].i_o.abs().max() > 0.0, "the rotational inertia is kept");
    let m: ChainModel<2> = d.model().unwrap();
    let mm = *crba(&m, &mut ChainData::new(), &Vector::<2>::zeros());
    assert!(mm[(1, 1)] > 0.0);
}

#[test]
fn a_chain_that_moves_nothing_says_massless() {
    let text = robot(&[
        link("base"),
        link("l1"),
        r#"<link name="l2"/>"#.into(),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("j2", "revolute", "l1", "l2", "0 0.1 0.2", "0 1 0"),
    ]);
    let e = load(&text).unwrap().model::<2>().unwrap_err();
    assert!(matches!(&e, UrdfError::Massless { joint } if joint == "j2"), "{e}");
    assert!(e.to_string().contains("massless"), "{e}");
}

fn with_inertia(text: &str, inertia: InertiaPolicy) -> Result<ChainDescription, UrdfError> {
    ChainDescription::from_urdf_str_with(text, "test.urdf", &UrdfOptions { inertia, ..UrdfOptions::default() })
}

#[test]
fn unphysical_lumped_body_names_its_links() {
    // Each link alone is fine in its numbers, but the fixed child's inertia breaks the triangle
    // inequality of the lumped body.
    let text = robot(&[
        link("base"),
        link("l1"),
        link_with("bad", "1", ["0.01", "0.01", "5"]),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("f", "fixed", "l1", "bad", "0 0 0", "0 0 1"),
    ]);
    let e = with_inertia(&text, InertiaPolicy::Reject).unwrap_err();
    assert!(matches!(&e, UrdfError::BadLumpedInertia { link, lumped } if link == "l1" && lumped == &["bad"]), "{e}");
    assert!(e.to_string().contains("`bad`"), "{e}");
    // The default loads it (as Pinocchio does), the warning naming both links and the inequality.
    let d = load(&text).unwrap();
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    let w = &d.warnings[0];
    assert!(w.starts_with("link `l1` with the fixed links `bad` lumped in: inertia is not physical"), "{w}");
    assert!(w.contains("triangle inequality"), "{w}");
    assert_eq!(d.unphysical_bodies, [0]);
    d.model::<1>().unwrap();
}

/// Two joints; `l2`'s rotational inertia about its centre of mass is `i` (its CoM 0.05 m off the
/// joint, rotated by the inertial frame's rpy).
fn indefinite_arm(i: [&str; 6]) -> String {
    let l2 = format!(
        r#"<link name="l2"><inertial><origin xyz="0.01 0.02 0.05" rpy="0.3 -0.2 0.1"/><mass value="2"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial></link>"#,
        i[0], i[1], i[2], i[3], i[4], i[5]
    );
    robot(&[
        link("base"),
        link("l1"),
        l2,
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
        joint("j2", "revolute", "l1", "l2", "0 0.1 0.2", "0 1 0"),
    ])
}

#[test]
fn indefinite_inertia_is_refused_or_loaded_as_given_with_a_warning() {
    // ixy = 0.05 > sqrt(ixx iyy) = 0.03: eigenvalues 0.08, 0.04, -0.02: indefinite (as Romeo's hips).
    let text = indefinite_arm(["0.03", "0.05", "0", "0.03", "0", "0.04"]);
    let e = with_inertia(&text, InertiaPolicy::Reject).unwrap_err();
    assert!(matches!(&e, UrdfError::BadInertia { link } if link == "l2"), "{e}");
    assert_eq!(e.to_string().lines().count(), 1);
    for d in [load(&text).unwrap(), with_inertia(&text, InertiaPolicy::Warn).unwrap()] {
        assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
        let w = &d.warnings[0];
        assert!(w.starts_with("link `l2`: inertia is not physical, not positive semi-definite"), "{w}");
        assert!(w.contains("smallest principal moment -2.000000e-2 kg·m² < 0"), "{w}");
        assert!(w.contains("as Pinocchio does"), "{w}");
        assert_eq!(d.unphysical_bodies, [1]);
        // The numbers are loaded as given: the same spatial inertia as a physical twin's, moved
        // by the same frames, differs from it by exactly the changed entry.
        let twin = load(&indefinite_arm(["0.03", "0.01", "0", "0.03", "0", "0.04"])).unwrap();
        let (a, b) = (d.inertia[1].i_com(), twin.inertia[1].i_com());
        let r = dzlab_core::dynamics::chain::spatial::rpy(0.3, -0.2, 0.1);
        let delta = r.transpose() * (a - b) * r;
        let expected = dzlab_core::dynamics::chain::spatial::M3::new(0.0, 0.04, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!((delta - expected).abs().max() < 1e-15, "{delta}");
        assert_eq!((d.inertia[1].m, d.inertia[1].h), (twin.inertia[1].m, twin.inertia[1].h));
        // The chain can move (its mass matrix is positive definite), so the model is built.
        let m: ChainModel<2> = d.model().unwrap();
        let mm = *crba(&m, &mut ChainData::new(), &Vector::<2>::from_column_slice(&[0.4, -0.7]));
        assert!(mm.symmetric_eigenvalues().min() > 0.0, "{mm}");
    }
    // The triangle inequality alone (positive moments 0.01, 0.01, 0.05: no body has them).
    let text = indefinite_arm(["0.01", "0", "0", "0.01", "0", "0.05"]);
    assert!(matches!(with_inertia(&text, InertiaPolicy::Reject), Err(UrdfError::BadInertia { link }) if link == "l2"));
    let d = load(&text).unwrap();
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(
        d.warnings[0].contains("triangle inequality: 1.000000e-2 + 1.000000e-2 = 2.000000e-2 < 5.000000e-2"),
        "{}",
        d.warnings[0]
    );
    d.model::<2>().unwrap();
}

#[test]
fn an_indefinite_body_that_makes_the_mass_matrix_indefinite_is_refused_under_either_policy() {
    // One joint about z; the link's izz about its centre of mass is -0.1 (CoM 0.022 m off the
    // axis: m r² = 5e-4): M = -0.0995 < 0. Loaded with the warning, but no model is built.
    let text = robot(&[
        link("base"),
        link_with("l1", "1", ["0.1", "0.1", "-0.1"]),
        joint("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 1"),
    ]);
    let d = load(&text).unwrap();
    assert!(d.warnings[0].contains("`l1`") && d.warnings[0].contains("not positive semi-definite"), "{:?}", d.warnings);
    let e = d.model::<1>().unwrap_err();
    assert!(matches!(&e, UrdfError::Massless { joint } if joint == "j1"), "{e}");
    assert!(matches!(with_inertia(&text, InertiaPolicy::Reject), Err(UrdfError::BadInertia { link }) if link == "l1"));
}

#[test]
fn mimic_is_coupled_by_default_rejected_by_name_or_independent_on_request() {
    let mut p = arm_parts();
    p[8] = p[8].replace("</joint>", r#"<mimic joint="j2" multiplier="-1.5" offset="0.25"/></joint>"#);
    // Coupled (the default): j3 = -1.5 j2 + 0.25, two coordinates.
    let d = load(&robot(&p)).unwrap();
    assert_eq!(d.dof(), 3);
    assert_eq!(d.coordinates(), vec![0, 1]);
    let c = d.coupling();
    assert_eq!(
        (c.source.clone(), c.multiplier.clone(), c.offset.clone()),
        (vec![0, 1, 1], vec![1.0, 1.0, -1.5], vec![0.0, 0.0, 0.25])
    );
    let mut full = [0.0; 3];
    c.expand_q(&[0.5, 0.2], &mut full);
    assert_eq!(full, [0.5, 0.2, -1.5 * 0.2 + 0.25]);
    // A primary that is missing or itself a mimic joint: an error naming the mimic joint.
    let mut bad = arm_parts();
    bad[8] = bad[8].replace("</joint>", r#"<mimic joint="nope"/></joint>"#);
    let e = load(&robot(&bad)).unwrap_err();
    assert!(matches!(&e, UrdfError::BadJoint { joint, what } if joint == "j3" && what.contains("nope")), "{e}");
    let mut bad = p.clone();
    bad[7] = bad[7].replace("</joint>", r#"<mimic joint="j1"/></joint>"#);
    let e = load(&robot(&bad)).unwrap_err();
    assert!(matches!(&e, UrdfError::BadJoint { what, .. } if what.contains("itself a mimic")), "{e}");
    let reject = UrdfOptions { mimic: MimicPolicy::Reject, ..UrdfOptions::default() };
    let e = ChainDescription::from_urdf_str_with(&robot(&p), "t", &reject).unwrap_err();
    assert!(matches!(&e, UrdfError::Mimic { joint, mimicked } if joint == "j3" && mimicked == "j2"), "{e}");
    assert_eq!(e.to_string().lines().count(), 1);
    let opts = UrdfOptions { mimic: MimicPolicy::Independent, ..UrdfOptions::default() };
    let d = ChainDescription::from_urdf_str_with(&robot(&p), "t", &opts).unwrap();
    assert_eq!(d.dof(), 3);
    assert!(d.warnings.iter().any(|w| w.contains("`j3`") && w.contains("mimic")), "{:?}", d.warnings);
    // A <mimic> on a fixed joint (Talos' grippers) means nothing and is not an error.
    let mut p = arm_parts();
    p[10] = p[10].replace("</joint>", r#"<mimic joint="j2"/></joint>"#);
    load(&robot(&p)).unwrap();
}

#[test]
fn duplicate_names_and_empty_robot_are_their_own_errors() {
    let mut p = arm_parts();
    p.push(link("l2"));
    let e = load(&robot(&p)).unwrap_err();
    assert!(matches!(&e, UrdfError::DuplicateLink { link } if link == "l2"), "{e}");
    assert_eq!(e.to_string(), "link `l2` is defined twice");
    let mut p = arm_parts();
    p.push(r#"<link name="l4"/>"#.into());
    p.push(joint("j2", "fixed", "l3", "l4", "0 0 0", "0 0 1"));
    let e = load(&robot(&p)).unwrap_err();
    assert!(matches!(&e, UrdfError::DuplicateJoint { joint } if joint == "j2"), "{e}");
    assert_eq!(e.to_string(), "joint `j2` is defined twice");
    let e = load(r#"<robot name="empty"></robot>"#).unwrap_err();
    assert!(matches!(&e, UrdfError::EmptyRobot { robot, .. } if robot == "empty"), "{e}");
    assert_eq!(e.to_string(), "test.urdf: robot `empty` has no link");
    let e = load(r#"<robot name="empty"/>"#).unwrap_err();
    assert!(matches!(&e, UrdfError::EmptyRobot { .. }), "{e}");
}

#[test]
fn revolute_joint_without_limit_is_a_warning() {
    let mut p = arm_parts();
    p[7] = p[7].replace(r#"<limit lower="-2" upper="2" effort="10" velocity="1"/>"#, "");
    let d = load(&robot(&p)).unwrap();
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(d.warnings[0].contains("`j2`") && d.warnings[0].contains("<limit>"), "{}", d.warnings[0]);
    assert_eq!((d.lower[1], d.upper[1], d.effort[1]), (f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY));
}

#[test]
fn texture_without_filename_and_meshes_are_tolerated() {
    // iCub and Romeo: <texture/> with no filename inside a material; meshes that do not exist.
    let mut p = arm_parts();
    p[1] = p[1].replace(
        "</link>",
        r#"<visual><geometry><mesh filename="package://nowhere/l1.dae"/></geometry><material name="skin"><texture/></material></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>"#,
    );
    p.push(r#"<material name="grey"><color rgba="0.5 0.5 0.5 1"/><texture/></material>"#.into());
    let a = load(&robot(&p)).unwrap();
    let b = load(&robot(&arm_parts())).unwrap();
    assert_eq!(a.model::<3>().unwrap(), b.model::<3>().unwrap());
}
