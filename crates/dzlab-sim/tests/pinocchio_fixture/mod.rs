//! What the tests against Pinocchio's fixtures share (`subchain.rs`, `urdf_corpus.rs`): the
//! numbers of a fixture, the comparison relative to the largest entry of Pinocchio's quantity,
//! and the coordinates and mimic joints of a coupled chain. Included by each test binary with
//! `mod pinocchio_fixture;`.

use dzlab_sim::urdf::ChainDescription;
use serde_json::Value;

/// The relative tolerance of most comparisons (see [`check`]).
pub const REL: f64 = 1e-12;

/// The numbers of a (nested) JSON array, in order (a matrix row by row).
pub fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        x => vec![x.as_f64().expect("a number")],
    }
}

/// [`check_within`] at [`REL`].
pub fn check(what: &str, ours: &[f64], theirs: &[f64]) -> f64 {
    check_within(what, ours, theirs, REL)
}

/// The worst error relative to the largest entry of Pinocchio's quantity; fails beyond `rel`.
pub fn check_within(what: &str, ours: &[f64], theirs: &[f64], rel: f64) -> f64 {
    assert_eq!(ours.len(), theirs.len(), "{what}");
    let scale = theirs.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    let err = ours.iter().zip(theirs).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err <= rel * scale, "{what}: max error {err:e} > {rel:e} × {scale:e}\nours   {ours:?}\ntheirs {theirs:?}");
    err / scale
}

/// `d`'s coordinates (joint names, in order) and mimic joints (joint, primary, multiplier,
/// offset) are Pinocchio's: the fixture's `coordinates` and `mimics` of `fx`.
pub fn assert_coupling(name: &str, d: &ChainDescription, fx: &Value) {
    let coords: Vec<&str> = d.coordinates().iter().map(|&j| d.joint_names[j].as_str()).collect();
    let theirs: Vec<&str> = fx["coordinates"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    assert_eq!(coords, theirs, "{name}: coordinates");
    let mimics: Vec<(String, String, f64, f64)> = d
        .mimic
        .iter()
        .map(|m| (d.joint_names[m.joint].clone(), d.joint_names[m.primary].clone(), m.multiplier, m.offset))
        .collect();
    let theirs: Vec<(String, String, f64, f64)> = fx["mimics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m[0].as_str().unwrap().into(),
                m[1].as_str().unwrap().into(),
                m[2].as_f64().unwrap(),
                m[3].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(mimics, theirs, "{name}: mimic joints (joint, primary, multiplier, offset)");
}
