//! Third-party URDF files against Pinocchio: every file of the `example-robot-data` package that
//! Pinocchio loads as a fixed-base model (`tests/fixtures/urdf_corpus/`, written by its
//! `gen_corpus.py`, which `.ci/run` also runs with `--check`) loads in dzlab too, with
//! Pinocchio's joint order and the same tool frame; forward kinematics of every link agrees, and
//! for every model (up to Tiago dual's 101 joints, the heap-sized `ChainModelDyn`; up to 7
//! joints the fixed-size `ChainModel<N>` too, which gives the same bits) RNEA, CRBA and the tool
//! Jacobian agree, at random states, to 1e-12 relative to the largest
//! entry of each quantity, and ABA to 1e-12 or, for an ill-conditioned mass matrix, 16 κ(M) ε
//! (see `dynamics`).
//!
//! Pinocchio is loaded with its defaults (`mimic=False`: a mimic joint is an independent joint),
//! so dzlab is loaded with [`MimicPolicy::Independent`] for that comparison; with
//! [`MimicPolicy::Reject`] it must refuse those files naming a mimic joint. Every file with
//! `<mimic>` is also compared in reduced coordinates against Pinocchio's mimic model
//! (`mimic=True`, the fixture's `mimic_model`) with dzlab's default, [`MimicPolicy::Coupled`]:
//! the same coordinates and mimic joints, and CRBA, RNEA, the bias and the forward dynamics at
//! random states to 1e-12 relative (Pinocchio's ABA refuses mimic joints: the reference is the
//! solve of its own mimic CRBA and bias). Where Pinocchio refuses its mimic model (a primary after
//! its mimic joint in the tree: Talos full, Romeo, Alex psyonic) dzlab couples the joints all the
//! same; there is no reference to compare with. Where several chains are longest the fixture
//! lists them and dzlab's default load must refuse naming the same candidates.
//!
//! Pinocchio does not check inertias: where a body's inertia is not physical (the fixture's
//! `unphysical_bodies`, two Romeo files) dzlab's default ([`InertiaPolicy::Warn`]) loads the
//! numbers as given with a warning naming exactly those bodies, and the file is compared like
//! every other; [`InertiaPolicy::Reject`] refuses it naming one of them.

use dzlab_core::Vector;
use dzlab_core::dynamics::chain::spatial::{M3, Se3, V3, axis_rotation};
use dzlab_core::dynamics::chain::{
    ChainData, ChainDataDyn, ChainModel, ChainModelDyn, JointKind, aba, coupled, crba, heap, rnea, tool_jacobian,
};
use dzlab_sim::urdf::{ChainDescription, InertiaPolicy, MimicPolicy, UrdfError, UrdfOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};

mod pinocchio_fixture;
use pinocchio_fixture::{REL, assert_coupling, check, check_within, flat};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/urdf_corpus")
}

fn se3_flat(x: &Se3) -> Vec<f64> {
    let mut v = x.trans.as_slice().to_vec();
    v.extend((0..3).flat_map(|i| (0..3).map(move |j| x.rot[(i, j)])));
    v
}

/// Forward kinematics of the description itself (runtime-sized), every body in the base frame.
fn bodies(d: &ChainDescription, q: &[f64]) -> Vec<Se3> {
    let mut o: Vec<Se3> = Vec::with_capacity(d.dof());
    for i in 0..d.dof() {
        let motion = match d.kind[i] {
            JointKind::Revolute => Se3 { rot: axis_rotation(&d.axis[i], q[i].sin(), q[i].cos()), trans: V3::zeros() },
            JointKind::Prismatic => Se3 { rot: M3::identity(), trans: d.axis[i] * q[i] },
        };
        let x = d.placement[i].compose(&motion);
        let xo = match d.parent[i] {
            Some(p) => o[p].compose(&x),
            None => x,
        };
        o.push(xo);
    }
    o
}

/// The worst relative difference of the dynamics, or `Err(joint)` where dzlab refuses the
/// dynamics because the mass matrix is singular at `joint` (q = 0 and a generic configuration):
/// only where Pinocchio's own mass matrix is singular at its random states (its ABA gives NaN;
/// the fixture's `mass_matrix_singular`).
fn dynamics(name: &str, d: &ChainDescription, fx: &Value) -> DynamicsCheck {
    let singular = fx["mass_matrix_singular"].as_bool().unwrap();
    let model = match d.model_dyn() {
        Ok(m) => {
            assert!(!singular, "{name}: Pinocchio's mass matrix is singular, dzlab builds the dynamics");
            m
        }
        Err(UrdfError::Massless { joint }) => {
            assert!(singular, "{name}: dzlab refuses the dynamics (`{joint}`), Pinocchio's mass matrix is regular");
            return Err(joint);
        }
        Err(e) => panic!("{name}: {e}"),
    };
    let n = model.dof();
    let mut data = ChainDataDyn::new(n);
    let tip = fx["tip"].as_str().unwrap();
    let (mut worst, mut worst_aba) = (0.0f64, 0.0f64);
    for (k, s) in fx["states"].as_array().unwrap().iter().enumerate() {
        let (q, v, a, tau) = (flat(&s["q"]), flat(&s["v"]), flat(&s["a"]), flat(&s["tau"]));
        let m = heap::crba(&model, &mut data, &q).clone();
        let rows: Vec<f64> = (0..n).flat_map(|r| (0..n).map(move |c| (r, c))).map(|rc| m[rc]).collect();
        worst = worst.max(check(&format!("{name} state {k}: CRBA"), &rows, &flat(&s["mass"])));
        let r = heap::rnea(&model, &mut data, &q, &v, &a).to_vec();
        worst = worst.max(check(&format!("{name} state {k}: RNEA"), &r, &flat(&s["rnea"])));
        let dd = heap::aba(&model, &mut data, &q, &v, &tau).to_vec();
        // ABA solves M q̈ = τ − h: two backward-stable algorithms agree to about κ(M) ε, not better.
        // The tolerance is 1e-12, or 16 κ(M) ε where the mass matrix is ill-conditioned (iCub's
        // near-massless hand and neck links: κ ≈ 2.8e6, |q̈| ≈ 1e7, measured 7.4e-12).
        let ev = nalgebra::SymmetricEigen::new(m.clone()).eigenvalues;
        let kappa = ev.max() / ev.min();
        let tol = REL.max(16.0 * kappa * f64::EPSILON);
        worst_aba = worst_aba.max(check_within(
            &format!("{name} state {k}: ABA (κ(M) = {kappa:.2e})"),
            &dd,
            &flat(&s["aba"]),
            tol,
        ));
        let x = heap::tool_placement(&model, &mut data, &q);
        worst = worst.max(check(&format!("{name} state {k}: tool `{tip}`"), &se3_flat(&x), &flat(&s["frames"][tip])));
        let jac = heap::tool_jacobian(&model, &mut data, &q);
        let j: Vec<f64> = (0..6).flat_map(|i| (0..n).map(move |c| (i, c))).map(|rc| jac[rc]).collect();
        worst = worst.max(check(&format!("{name} state {k}: tool Jacobian"), &j, &flat(&s["tool_jacobian"])));
        // The fixed-size form (what the simulator runs up to 7 joints) gives the same bits.
        match n {
            1 => same_bits::<1>(name, d, &model, &q, &v, &tau),
            2 => same_bits::<2>(name, d, &model, &q, &v, &tau),
            3 => same_bits::<3>(name, d, &model, &q, &v, &tau),
            4 => same_bits::<4>(name, d, &model, &q, &v, &tau),
            5 => same_bits::<5>(name, d, &model, &q, &v, &tau),
            6 => same_bits::<6>(name, d, &model, &q, &v, &tau),
            7 => same_bits::<7>(name, d, &model, &q, &v, &tau),
            _ => {}
        }
    }
    Ok((worst, worst_aba))
}

/// The fixed-size model of the description computes the heap model's mass matrix, RNEA, ABA and
/// tool Jacobian bit for bit.
fn same_bits<const N: usize>(
    name: &str,
    d: &ChainDescription,
    heap_model: &ChainModelDyn,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) {
    let fixed: ChainModel<N> = d.model().unwrap();
    let (mut fd, mut hd) = (ChainData::<N>::new(), ChainDataDyn::new(N));
    let vn = |x: &[f64]| Vector::<N>::from_column_slice(x);
    let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
    let (qn, vv, tn) = (vn(q), vn(v), vn(tau));
    assert_eq!(
        bits(crba(&fixed, &mut fd, &qn).as_slice()),
        bits(heap::crba(heap_model, &mut hd, q).as_slice()),
        "{name}: CRBA"
    );
    assert_eq!(
        bits(rnea(&fixed, &mut fd, &qn, &vv, &tn).as_slice()),
        bits(heap::rnea(heap_model, &mut hd, q, v, tau)),
        "{name}: RNEA"
    );
    assert_eq!(
        bits(aba(&fixed, &mut fd, &qn, &vv, &tn).as_slice()),
        bits(heap::aba(heap_model, &mut hd, q, v, tau)),
        "{name}: ABA"
    );
    assert_eq!(
        bits(tool_jacobian(&fixed, &mut fd, &qn).as_slice()),
        bits(heap::tool_jacobian(heap_model, &mut hd, q).as_slice()),
        "{name}: Jacobian"
    );
}

/// The worst relative differences `(all but ABA, ABA)`, or the joint where the dynamics are refused.
type DynamicsCheck = Result<(f64, f64), String>;

/// The links named by the loader's "inertia is not physical" warnings, sorted.
fn warned_unphysical(d: &ChainDescription) -> Vec<String> {
    let mut v: Vec<String> = d
        .warnings
        .iter()
        .filter(|w| w.contains("inertia is not physical"))
        .map(|w| w.split('`').nth(1).unwrap().to_string())
        .collect();
    v.sort();
    v
}

fn one(name: &str, text: &str, fx: &Value) -> (usize, Option<DynamicsCheck>, Vec<String>) {
    let tip = fx["tip"].as_str().unwrap().to_string();
    let candidates: Vec<String> =
        fx["tip_candidates"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()).collect();
    let mut unphysical: Vec<String> =
        fx["unphysical_bodies"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()).collect();
    unphysical.sort();
    let compared = UrdfOptions { tip: Some(tip.clone()), mimic: MimicPolicy::Independent, ..UrdfOptions::default() };
    if !unphysical.is_empty() {
        // Pinocchio loads any numbers; with `InertiaPolicy::Reject` dzlab refuses a body that is
        // not physical, naming it (the default loads it, below).
        let reject = |o: &UrdfOptions| UrdfOptions { inertia: InertiaPolicy::Reject, ..o.clone() };
        for opts in [reject(&UrdfOptions::default()), reject(&compared)] {
            match ChainDescription::from_urdf_str_with(text, name, &opts) {
                Err(UrdfError::BadInertia { link } | UrdfError::BadLumpedInertia { link, .. }) => {
                    assert!(unphysical.contains(&link), "{name}: `{link}` refused, not one of {unphysical:?}")
                }
                other => panic!("{name}: bodies {unphysical:?} are not physical, yet with Reject: {other:?}"),
            }
        }
    }
    // dzlab's own defaults: refuses an ambiguous tool frame naming the candidates, or loads
    // with the fixture's tool frame (mimic joints coupled).
    match ChainDescription::from_urdf_str(text, name) {
        Ok(d) => {
            assert!(candidates.is_empty(), "{name}: loaded although the longest chains end at {candidates:?}");
            assert_eq!(warned_unphysical(&d), unphysical, "{name}: bodies warned of as not physical");
            let (_, body, x) = d.frames.iter().find(|(n, ..)| *n == tip).unwrap();
            assert_eq!((*body, x), (Some(d.tool_body), &d.tool), "{name}: default tool frame is not `{tip}`");
        }
        Err(UrdfError::AmbiguousTip { candidates: c }) => assert_eq!(c, candidates, "{name}: tip candidates"),
        // Pinocchio refuses its mimic model of this file too.
        Err(UrdfError::BadJoint { what, .. })
            if what.contains("<mimic") && fx["mimic_model"].get("refused").is_some_and(|r| !r.is_null()) => {}
        Err(e) => panic!("{name}: Pinocchio loads this file, dzlab does not: {e}"),
    }
    // With mimic = reject: refused naming a movable mimic joint, or loaded as with independent.
    let reject = UrdfOptions { mimic: MimicPolicy::Reject, ..compared.clone() };
    match ChainDescription::from_urdf_str_with(text, name, &reject) {
        Err(UrdfError::Mimic { joint, mimicked }) => {
            assert!(fx["mimic"].as_u64().unwrap() > 0, "{name}: mimic error without <mimic> ({joint}, {mimicked})");
            assert!(text.contains(&format!("joint=\"{mimicked}\"")), "{name}: {joint} does not mimic {mimicked}");
        }
        Ok(d) => assert!(
            d.mimic.is_empty() && ChainDescription::from_urdf_str_with(text, name, &compared).unwrap().mimic.is_empty()
        ),
        Err(e) => panic!("{name}: {e}"),
    }
    let d = ChainDescription::from_urdf_str_with(text, name, &compared)
        .unwrap_or_else(|e| panic!("{name}: Pinocchio loads this file, dzlab does not: {e}"));
    assert_eq!(warned_unphysical(&d), unphysical, "{name}: bodies warned of as not physical");
    let names: Vec<&str> = fx["joint_names"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    assert_eq!(d.joint_names, names, "{name}: joint order differs from Pinocchio's");
    assert_eq!(d.dof(), fx["dof"].as_u64().unwrap() as usize);
    // Every link's frame.
    for (k, s) in fx["states"].as_array().unwrap().iter().enumerate() {
        let q = flat(&s["q"]);
        let o = bodies(&d, &q);
        let frames = s["frames"].as_object().unwrap();
        assert_eq!(frames.len(), d.frames.len(), "{name}: number of links");
        for (link, body, x) in &d.frames {
            let xo = match body {
                Some(b) => o[*b].compose(x),
                None => *x,
            };
            let theirs = frames.get(link).unwrap_or_else(|| panic!("{name}: link `{link}` not in Pinocchio's frames"));
            check(&format!("{name} state {k}: link `{link}`"), &se3_flat(&xo), &flat(theirs));
        }
    }
    let worst = if fx["states"][0].get("mass").is_some() || fx["mass_matrix_singular"].as_bool().unwrap() {
        Some(dynamics(name, &d, fx))
    } else {
        None
    };
    (d.dof(), worst, d.warnings)
}

/// The coupled load (dzlab's default) against Pinocchio's mimic model: `None` without `<mimic>`,
/// `Some(None)` where Pinocchio refuses its mimic model, else the worst relative difference of
/// (CRBA, RNEA, bias; forward dynamics) and the number of mimic joints.
fn mimic_model(name: &str, text: &str, fx: &Value) -> Option<Option<(f64, f64, usize)>> {
    let mm = fx.get("mimic_model")?;
    let opts = UrdfOptions { tip: Some(fx["tip"].as_str().unwrap().into()), ..UrdfOptions::default() };
    assert_eq!(opts.mimic, MimicPolicy::Coupled, "the default");
    let d = ChainDescription::from_urdf_str_with(text, name, &opts);
    if let Some(why) = mm.get("refused") {
        // Pinocchio: "The parent joint of the mimic joint is not in the kinematic tree".
        match d {
            Err(UrdfError::BadJoint { joint, what }) if what.contains("no movable joint of that name") => {
                println!("  mimic model refused by both: Pinocchio {why}; dzlab `{joint}`: {what}");
            }
            // A primary after its mimic joint in the tree order (Romeo, Talos full): Pinocchio
            // refuses it, dzlab's coupling does not depend on the order (no reference here).
            Ok(d) if d.mimic.iter().any(|m| m.primary > m.joint) => {
                println!(
                    "  mimic model refused by Pinocchio ({why}): a primary after its mimic joint; dzlab couples it"
                )
            }
            Ok(_) => panic!("{name}: Pinocchio refuses its mimic model ({why}), dzlab loads it"),
            Err(e) => panic!("{name}: Pinocchio refuses its mimic model ({why}), dzlab: {e}"),
        }
        return Some(None);
    }
    let d = d.unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_coupling(&format!("{name} (mimic model)"), &d, mm);
    let model = d.model_dyn().unwrap_or_else(|e| panic!("{name}: {e}"));
    let c = d.coupling();
    let r = c.coordinates;
    let mut data = coupled::CoupledData::new(&c);
    let (mut worst, mut worst_aba) = (0.0f64, 0.0f64);
    for (k, s) in mm["states"].as_array().unwrap().iter().enumerate() {
        let (q, v, a, tau) = (flat(&s["q"]), flat(&s["v"]), flat(&s["a"]), flat(&s["tau"]));
        let m = coupled::crba(&model, &c, &mut data, &q).clone();
        let rows: Vec<f64> = (0..r).flat_map(|i| (0..r).map(move |j| (i, j))).map(|ij| m[ij]).collect();
        worst = worst.max(check(&format!("{name} mimic state {k}: CRBA"), &rows, &flat(&s["mass"])));
        let x = coupled::rnea(&model, &c, &mut data, &q, &v, &a).to_vec();
        worst = worst.max(check(&format!("{name} mimic state {k}: RNEA"), &x, &flat(&s["rnea"])));
        let x = coupled::bias(&model, &c, &mut data, &q, &v).to_vec();
        worst = worst.max(check(&format!("{name} mimic state {k}: bias"), &x, &flat(&s["bias"])));
        let x = coupled::aba(&model, &c, &mut data, &q, &v, &tau).to_vec();
        let ev = nalgebra::SymmetricEigen::new(m).eigenvalues;
        let kappa = ev.max() / ev.min();
        let tol = REL.max(16.0 * kappa * f64::EPSILON);
        worst_aba = worst_aba.max(check_within(
            &format!("{name} mimic state {k}: forward dynamics (κ(M) = {kappa:.2e})"),
            &x,
            &flat(&s["aba"]),
            tol,
        ));
    }
    Some(Some((worst, worst_aba, d.mimic.len())))
}

fn run() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 60, "the corpus has {} files", files.len());
    let (mut dyn_checked, mut unphysical, mut massless, mut worst) = (0, 0, 0, 0.0f64);
    let (mut mimic_checked, mut mimic_refused, mut worst_mimic) = (0, 0, 0.0f64);
    for json in &files {
        let name = json.file_stem().unwrap().to_str().unwrap();
        let fx: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        let text = std::fs::read_to_string(json.with_extension("urdf")).unwrap();
        let (dof, w, warnings) = one(name, &text, &fx);
        if !fx["unphysical_bodies"].as_array().unwrap().is_empty() {
            unphysical += 1;
        }
        let what = match &w {
            Some(Ok((w, wa))) => {
                dyn_checked += 1;
                worst = worst.max(*w);
                format!(", dynamics within {w:.1e} relative (ABA {wa:.1e})")
            }
            Some(Err(joint)) => {
                massless += 1;
                format!(
                    ", dynamics refused at `{joint}`: the mass matrix is singular (Pinocchio's too: its ABA gives NaN)"
                )
            }
            None => String::new(),
        };
        println!("{name}: {dof} joints{what}");
        match mimic_model(name, &text, &fx) {
            Some(Some((w, wa, n))) => {
                mimic_checked += 1;
                worst_mimic = worst_mimic.max(w.max(wa));
                println!(
                    "  mimic model ({n} mimic joints coupled): within {w:.1e} relative (forward dynamics {wa:.1e})"
                )
            }
            Some(None) => {
                mimic_refused += 1;
                println!("  mimic model: no Pinocchio reference")
            }
            None => {}
        }
        for w in warnings {
            println!("  warning: {w}");
        }
    }
    println!(
        "{} files: all load as in Pinocchio ({unphysical} with bodies whose inertia is not physical, loaded with a warning), {dyn_checked} of them with dynamics (worst {worst:.1e} relative), {massless} with a singular mass matrix",
        files.len(),
    );
    assert_eq!(dyn_checked + massless, files.len(), "every file has its dynamics compared or refused as singular");
    println!(
        "mimic models: {mimic_checked} files against Pinocchio's (worst {worst_mimic:.1e} relative), {mimic_refused} refused by Pinocchio"
    );
    let with_mimic =
        files.iter().filter(|j| std::fs::read_to_string(j.with_extension("urdf")).unwrap().contains("<mimic")).count();
    assert_eq!(mimic_checked + mimic_refused, with_mimic, "every file with <mimic> has a mimic model reference");
    assert!(mimic_checked >= 5, "{mimic_checked} mimic models compared");
    // The full Romeo (its fingers) and the LAAS small Romeo (its grippers) move massless links:
    // Pinocchio's ABA gives NaN there too.
    assert!(massless <= 2, "{massless} files with a singular mass matrix");
}

#[test]
fn every_file_pinocchio_loads_loads_and_agrees() {
    // Up to 101 × 101 matrices on the stack: more than the test default.
    std::thread::Builder::new().stack_size(64 << 20).spawn(run).unwrap().join().unwrap();
}

/// The package's original files (meshes, `<visual>`, `<texture/>` without a filename in iCub and
/// Romeo, materials), when `DZLAB_ERD_ROBOTS` names the installed `robots` folder (`.ci/run`
/// sets it; pybullet's two when `PYBULLET_DATA` names `pybullet_data`): each loads exactly as
/// its stored, stripped copy.
#[test]
fn original_files_load_as_their_stripped_copies() {
    let Some(robots) = std::env::var_os("DZLAB_ERD_ROBOTS") else {
        println!("DZLAB_ERD_ROBOTS not set: the original files are not checked here");
        return;
    };
    let mut n = 0;
    for e in std::fs::read_dir(dir()).unwrap() {
        let json = e.unwrap().path();
        if json.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let fx: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let source = fx["source"].as_str().unwrap();
        let original = if let Some(rel) = source.strip_prefix("example-robot-data/robots/") {
            Path::new(&robots).join(rel)
        } else if let (Some(rel), Some(pb)) = (source.strip_prefix("pybullet_data/"), std::env::var_os("PYBULLET_DATA"))
        {
            Path::new(&pb).join(rel)
        } else {
            continue;
        };
        let original = std::fs::read_to_string(original).unwrap();
        let stripped = std::fs::read_to_string(json.with_extension("urdf")).unwrap();
        let opts = UrdfOptions {
            tip: Some(fx["tip"].as_str().unwrap().into()),
            mimic: MimicPolicy::Independent,
            ..UrdfOptions::default()
        };
        let a = ChainDescription::from_urdf_str_with(&original, source, &opts);
        let b = ChainDescription::from_urdf_str_with(&stripped, source, &opts);
        assert_eq!(a, b, "{source}");
        n += 1;
    }
    println!("{n} original files load as their stripped copies");
    assert!(n >= 60);
}
