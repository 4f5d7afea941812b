//! Bad URDF and DH input: each a clear error naming the link or joint, never a panic.

use dzlab_sim::urdf::{ChainDescription, DhSpec, InertiaPolicy, UrdfError, UrdfOptions};

const LINK: &str =
    r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

fn robot(body: &str) -> String {
    format!(r#"<?xml version="1.0"?><robot name="r">{body}</robot>"#)
}

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{LINK}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, axis: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="{axis}"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
    )
}

fn err(text: &str) -> UrdfError {
    err_with(text, &UrdfOptions::default())
}

fn err_with(text: &str, options: &UrdfOptions) -> UrdfError {
    let r = std::panic::catch_unwind(|| {
        ChainDescription::from_urdf_str_with(text, "test.urdf", options).and_then(|d| d.model::<2>())
    });
    r.expect("the loader panicked").expect_err("bad input was accepted")
}

fn good() -> String {
    robot(
        &[
            link("base"),
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a", "0 0 1"),
            joint("j2", "revolute", "a", "b", "0 1 0"),
        ]
        .concat(),
    )
}

#[test]
fn good_model_loads() {
    let d = ChainDescription::from_urdf_str(&good(), "test.urdf").unwrap();
    assert_eq!(d.joint_names, ["j1", "j2"]);
    d.model::<2>().unwrap();
    assert!(matches!(d.model::<3>(), Err(UrdfError::WrongDof { expected: 3, found: 2 })));
}

#[test]
fn loop_is_named() {
    let text = robot(
        &[
            link("base"),
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a", "0 0 1"),
            joint("j2", "revolute", "a", "b", "0 1 0"),
            joint("j3", "revolute", "b", "a", "0 1 0"),
        ]
        .concat(),
    );
    let e = err(&text);
    assert!(matches!(&e, UrdfError::Loop { link } if link == "a"), "{e}");
    assert!(e.to_string().contains("`a`"));
    // A cycle detached from the root.
    let text = robot(
        &[
            link("base"),
            link("a"),
            link("b"),
            joint("j1", "revolute", "a", "b", "0 0 1"),
            joint("j2", "revolute", "b", "a", "0 1 0"),
        ]
        .concat(),
    );
    assert!(matches!(err(&text), UrdfError::Loop { .. }));
}

#[test]
fn missing_parent_is_named() {
    let text = robot(&[link("base"), link("a"), joint("j1", "revolute", "nowhere", "a", "0 0 1")].concat());
    let e = err(&text);
    assert!(matches!(&e, UrdfError::MissingParent { joint, link } if joint == "j1" && link == "nowhere"), "{e}");
    assert_eq!(e.to_string(), "joint `j1`: parent link `nowhere` does not exist");
}

#[test]
fn non_positive_definite_inertia_is_named() {
    let bad = r#"<link name="a"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0.5" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#;
    let text = robot(
        &[
            link("base"),
            bad.to_string(),
            link("b"),
            joint("j1", "revolute", "base", "a", "0 0 1"),
            joint("j2", "revolute", "a", "b", "0 1 0"),
        ]
        .concat(),
    );
    // Refused under `InertiaPolicy::Reject`; the default loads it with a warning naming it.
    let reject = UrdfOptions { inertia: InertiaPolicy::Reject, ..UrdfOptions::default() };
    let e = err_with(&text, &reject);
    assert!(matches!(&e, UrdfError::BadInertia { link } if link == "a"), "{e}");
    let d = ChainDescription::from_urdf_str(&text, "test.urdf").unwrap();
    assert!(d.warnings.iter().any(|w| w.starts_with("link `a`: inertia is not physical")), "{:?}", d.warnings);
    // A negative mass is an error under either policy.
    let neg = r#"<link name="b"><inertial><mass value="-2"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#;
    let text = robot(
        &[
            link("base"),
            link("a"),
            neg.to_string(),
            joint("j1", "revolute", "base", "a", "0 0 1"),
            joint("j2", "revolute", "a", "b", "0 1 0"),
        ]
        .concat(),
    );
    assert!(matches!(err(&text), UrdfError::BadInertia { link } if link == "b"));
    assert!(matches!(err_with(&text, &reject), UrdfError::BadInertia { link } if link == "b"));
}

#[test]
fn zero_axis_is_named() {
    let text = robot(
        &[
            link("base"),
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a", "0 0 1"),
            joint("j2", "prismatic", "a", "b", "0 0 0"),
        ]
        .concat(),
    );
    let e = err(&text);
    assert!(matches!(&e, UrdfError::ZeroAxis { joint } if joint == "j2"), "{e}");
    assert_eq!(e.to_string(), "joint `j2`: axis has zero length");
}

#[test]
fn unsupported_joint_type_is_named() {
    for kind in ["floating", "planar"] {
        let text = robot(
            &[
                link("base"),
                link("a"),
                link("b"),
                joint("j1", "revolute", "base", "a", "0 0 1"),
                joint("j2", kind, "a", "b", "0 0 1"),
            ]
            .concat(),
        );
        let e = err(&text);
        assert!(matches!(&e, UrdfError::UnsupportedJoint { joint, kind: k } if joint == "j2" && k == kind), "{e}");
    }
}

#[test]
fn other_bad_inputs_do_not_panic() {
    for text in [
        "not xml at all",
        "<robot name=\"r\"></robot>",
        &robot(&[link("base"), link("a"), joint("j1", "revolute", "base", "ghost", "0 0 1")].concat()),
        &robot(&[link("base"), link("a"), link("x"), joint("j1", "revolute", "base", "a", "0 0 1")].concat()),
        // A joint that moves no mass.
        &robot(
            &[
                link("base"),
                "<link name=\"a\"/>".to_string(),
                "<link name=\"b\"/>".to_string(),
                joint("j1", "revolute", "base", "a", "0 0 1"),
                joint("j2", "revolute", "a", "b", "0 1 0"),
            ]
            .concat(),
        ),
    ] {
        let e = err(text);
        assert!(!e.to_string().is_empty());
    }
}

#[test]
fn dh_toml_loads_and_rejects_unknown_keys() {
    let text = r#"
name = "planar"
gravity = [0.0, -10.0, 0.0]
[[links]]
a = 0.8
alpha = 0.0
d = 0.0
mass = 3.0
[[links]]
a = 1.0
alpha = 0.0
d = 0.0
mass = 2.0
"#;
    let d = DhSpec::from_toml_str(text, "arm.toml").unwrap();
    assert_eq!(d.dof(), 2);
    d.model::<2>().unwrap();
    let e = DhSpec::from_toml_str(&text.replace("mass = 2.0", "mass = 2.0\nmas = 1.0"), "arm.toml").unwrap_err();
    assert!(e.to_string().contains("mas"), "{e}");
    let e =
        DhSpec::from_toml_str(&text.replace("mass = 2.0", "mass = 2.0\nkind = \"spherical\""), "arm.toml").unwrap_err();
    assert!(matches!(&e, UrdfError::UnsupportedJoint { joint, .. } if joint == "joint_2"), "{e}");
}

/// Issue 25: a joint with two `<axis>` (or two `<limit>`) elements is an error naming the joint,
/// not a parser message that names none.
#[test]
fn a_repeated_joint_element_names_the_joint() {
    for (tag, extra) in
        [("axis", r#"<axis xyz="1 0 0"/>"#), ("limit", r#"<limit lower="-2" upper="2" effort="1" velocity="1"/>"#)]
    {
        let text = good().replace(r#"<axis xyz="0 1 0"/>"#, &format!(r#"<axis xyz="0 1 0"/>{extra}"#));
        assert!(text.contains(extra));
        let e = err(&text);
        assert!(matches!(&e, UrdfError::BadJoint { joint, .. } if joint == "j2"), "{e:?}");
        assert_eq!(e.to_string(), format!("joint `j2`: 2 <{tag}> elements (a joint has at most one)"));
    }
}

/// Issue 25: Bullet's `lower > upper` (pybullet_data's "unlimited") loads as an unlimited joint
/// with a warning naming the joint.
#[test]
fn bullets_unlimited_convention_loads_with_a_warning() {
    let text = good().replacen(r#"<limit lower="-1" upper="1""#, r#"<limit lower="1" upper="-1""#, 1);
    let d = ChainDescription::from_urdf_str(&text, "test.urdf").unwrap();
    assert_eq!((d.lower[0], d.upper[0]), (f64::NEG_INFINITY, f64::INFINITY));
    assert_eq!((d.lower[1], d.upper[1]), (-1.0, 1.0));
    assert!(
        d.warnings.iter().any(|w| w == "joint `j1`: limit lower 1 > upper -1: read as unlimited (Bullet's convention)"),
        "{:?}",
        d.warnings
    );
    d.model::<2>().unwrap();
}

/// Issue 25: a `<joint>` (or `<link>`) element the URDF parser refuses is an error naming it, not
/// a parser message that names none: a misspelt type, an axis of two numbers, a `<limit>` that
/// is not a number, a joint without `<parent>`, a link whose mass is not a number.
#[test]
fn an_unreadable_joint_or_link_element_names_it() {
    let cases = [
        (r#"type="revolute"><parent link="a"/>"#, r#"type="revolutee"><parent link="a"/>"#),
        (r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 1"/>"#),
        (
            r#"<parent link="a"/><child link="b"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1""#,
            r#"<parent link="a"/><child link="b"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="minus one""#,
        ),
        (r#"<parent link="a"/><child link="b"/>"#, r#"<child link="b"/>"#),
    ];
    for (from, to) in cases {
        let text = good().replacen(from, to, 1);
        assert_ne!(text, good(), "{from}");
        let e = err(&text);
        assert!(matches!(&e, UrdfError::BadJoint { joint, .. } if joint == "j2"), "{to}: {e:?}");
        let m = e.to_string();
        assert!(m.starts_with("joint `j2`: cannot read it: ") && !m.contains('\n'), "{m}");
    }
    let text = good().replacen(
        r#"<link name="b"><inertial><mass value="1"/>"#,
        r#"<link name="b"><inertial><mass value="heavy"/>"#,
        1,
    );
    assert_ne!(text, good());
    let e = err(&text);
    assert!(matches!(&e, UrdfError::BadLink { link, .. } if link == "b"), "{e:?}");
    assert!(e.to_string().starts_with("link `b`: cannot read it: "), "{e}");
}
