//! # Built-in files
//!
//! Every file of `scenarios/` (its subfolders included: the servo files) and every arm model of `models/`, embedded in the binary
//! (`include_str!`), so the built-in studies (`dzlab reproduce`) and `dzlab identify` run from any
//! working directory. Looked up by their path relative to the repository root, e.g.
//! `get("scenarios/ffsgr_pd.toml")` or `get("models/mh24_class.urdf")`. A test checks that this
//! list is exactly the folders' contents, so a new file cannot be forgotten.

/// `(path relative to the repository root, text)` of every built-in file, sorted by path.
pub const FILES: &[(&str, &str)] = &[
    ("models/iiwa14_class.urdf", include_str!("../../../models/iiwa14_class.urdf")),
    ("models/mh24_class.urdf", include_str!("../../../models/mh24_class.urdf")),
    ("models/planar2_dh.toml", include_str!("../../../models/planar2_dh.toml")),
    ("models/snake50_dh.toml", include_str!("../../../models/snake50_dh.toml")),
    ("models/xl330_pendulum.urdf", include_str!("../../../models/xl330_pendulum.urdf")),
    ("scenarios/ac_actor_critic_large.toml", include_str!("../../../scenarios/ac_actor_critic_large.toml")),
    ("scenarios/ac_actor_critic_small.toml", include_str!("../../../scenarios/ac_actor_critic_small.toml")),
    ("scenarios/ac_pd_large.toml", include_str!("../../../scenarios/ac_pd_large.toml")),
    ("scenarios/ac_pd_small.toml", include_str!("../../../scenarios/ac_pd_small.toml")),
    ("scenarios/ac_robust_large.toml", include_str!("../../../scenarios/ac_robust_large.toml")),
    ("scenarios/ac_robust_small.toml", include_str!("../../../scenarios/ac_robust_small.toml")),
    ("scenarios/ffsgr6_pd.toml", include_str!("../../../scenarios/ffsgr6_pd.toml")),
    ("scenarios/ffsgr6_rasmc.toml", include_str!("../../../scenarios/ffsgr6_rasmc.toml")),
    ("scenarios/ffsgr6_smc.toml", include_str!("../../../scenarios/ffsgr6_smc.toml")),
    ("scenarios/ffsgr_pd.toml", include_str!("../../../scenarios/ffsgr_pd.toml")),
    ("scenarios/ffsgr_rasmc.toml", include_str!("../../../scenarios/ffsgr_rasmc.toml")),
    ("scenarios/ffsgr_smc.toml", include_str!("../../../scenarios/ffsgr_smc.toml")),
    ("scenarios/ffsgr_smc_small_gain.toml", include_str!("../../../scenarios/ffsgr_smc_small_gain.toml")),
    ("scenarios/iiwa_pd.toml", include_str!("../../../scenarios/iiwa_pd.toml")),
    ("scenarios/mh24_rasmc.toml", include_str!("../../../scenarios/mh24_rasmc.toml")),
    ("scenarios/servo/compensation/pd.toml", include_str!("../../../scenarios/servo/compensation/pd.toml")),
    ("scenarios/servo/compensation/rasmc.toml", include_str!("../../../scenarios/servo/compensation/rasmc.toml")),
    ("scenarios/servo/compensation/smc.toml", include_str!("../../../scenarios/servo/compensation/smc.toml")),
    ("scenarios/servo/compensation/study.toml", include_str!("../../../scenarios/servo/compensation/study.toml")),
    ("scenarios/servo/fit/xl330_lugre.toml", include_str!("../../../scenarios/servo/fit/xl330_lugre.toml")),
    ("scenarios/servo/fit/xl330_m1.toml", include_str!("../../../scenarios/servo/fit/xl330_m1.toml")),
    ("scenarios/servo/fit/xl330_m6.toml", include_str!("../../../scenarios/servo/fit/xl330_m6.toml")),
    ("scenarios/servo/fit/xl330_m6_vi.toml", include_str!("../../../scenarios/servo/fit/xl330_m6_vi.toml")),
    ("scenarios/servo/fit/xl330_m6_vi_gd.toml", include_str!("../../../scenarios/servo/fit/xl330_m6_vi_gd.toml")),
    (
        "scenarios/servo/fit/xl330_m6_vi_gd_off.toml",
        include_str!("../../../scenarios/servo/fit/xl330_m6_vi_gd_off.toml"),
    ),
    (
        "scenarios/servo/fit/xl330_m6_vi_gd_quad.toml",
        include_str!("../../../scenarios/servo/fit/xl330_m6_vi_gd_quad.toml"),
    ),
    (
        "scenarios/servo/fit/xl330_m6_vi_gd_quad_windows.toml",
        include_str!("../../../scenarios/servo/fit/xl330_m6_vi_gd_quad_windows.toml"),
    ),
    (
        "scenarios/servo/fit/xl330_m6_vi_gd_static.toml",
        include_str!("../../../scenarios/servo/fit/xl330_m6_vi_gd_static.toml"),
    ),
    ("scenarios/servo/fitted/xl330_m1.fit.json", include_str!("../../../scenarios/servo/fitted/xl330_m1.fit.json")),
    ("scenarios/servo/fitted/xl330_m1.toml", include_str!("../../../scenarios/servo/fitted/xl330_m1.toml")),
    ("scenarios/servo/fitted/xl330_m6.fit.json", include_str!("../../../scenarios/servo/fitted/xl330_m6.fit.json")),
    ("scenarios/servo/fitted/xl330_m6.toml", include_str!("../../../scenarios/servo/fitted/xl330_m6.toml")),
    (
        "scenarios/servo/fitted/xl330_m6_vi.fit.json",
        include_str!("../../../scenarios/servo/fitted/xl330_m6_vi.fit.json"),
    ),
    ("scenarios/servo/fitted/xl330_m6_vi.toml", include_str!("../../../scenarios/servo/fitted/xl330_m6_vi.toml")),
    (
        "scenarios/servo/fitted/xl330_m6_vi_gd.fit.json",
        include_str!("../../../scenarios/servo/fitted/xl330_m6_vi_gd.fit.json"),
    ),
    ("scenarios/servo/fitted/xl330_m6_vi_gd.toml", include_str!("../../../scenarios/servo/fitted/xl330_m6_vi_gd.toml")),
    ("scenarios/servo/xl330_m1.toml", include_str!("../../../scenarios/servo/xl330_m1.toml")),
    ("scenarios/servo/xl330_m6.toml", include_str!("../../../scenarios/servo/xl330_m6.toml")),
    ("scenarios/snake50_pd.toml", include_str!("../../../scenarios/snake50_pd.toml")),
    ("scenarios/snake50_smc.toml", include_str!("../../../scenarios/snake50_smc.toml")),
    ("scenarios/teleop_stage1.toml", include_str!("../../../scenarios/teleop_stage1.toml")),
    ("scenarios/teleop_stage2.toml", include_str!("../../../scenarios/teleop_stage2.toml")),
    ("scenarios/xl330_pendulum.toml", include_str!("../../../scenarios/xl330_pendulum.toml")),
    ("scenarios/xl330_pendulum_firmware.toml", include_str!("../../../scenarios/xl330_pendulum_firmware.toml")),
];

/// The text of the built-in file at `path` (relative to the repository root, `/`-separated).
pub fn get(path: &str) -> Option<&'static str> {
    FILES.iter().find(|(p, _)| *p == path).map(|(_, text)| *text)
}

/// Suffix of a built-in file's name in messages.
const LABEL_SUFFIX: &str = " (built in)";

/// How errors name a built-in file: `scenarios/ffsgr_pd.toml (built in)`.
pub fn label(path: &str) -> String {
    format!("{path}{LABEL_SUFFIX}")
}

/// The built-in path behind a [`label`], if `name` is one.
pub fn unlabel(name: &str) -> Option<&str> {
    name.strip_suffix(LABEL_SUFFIX)
}

/// `rel` resolved against the folder of the built-in file `base` (`..` and `.` collapsed), e.g.
/// `("scenarios/mh24_rasmc.toml", "../models/mh24_class.urdf")` → `models/mh24_class.urdf`.
pub fn resolve(base: &str, rel: &str) -> String {
    let mut parts: Vec<&str> = base.split('/').collect();
    parts.pop();
    for seg in rel.split('/') {
        match seg {
            "" | "." => {}
            ".." => {
                parts.pop();
            }
            s => parts.push(s),
        }
    }
    parts.join("/")
}

/// The paths of the built-in files, comma-separated (for error messages).
pub fn list(folder: &str) -> String {
    let names: Vec<&str> =
        FILES.iter().map(|(p, _)| *p).filter(|p| p.strip_prefix(folder).is_some_and(|r| r.starts_with('/'))).collect();
    names.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn embedded_files_are_exactly_the_folders_contents() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut on_disk = Vec::new();
        let mut stack: Vec<String> = vec!["models".into(), "scenarios".into()];
        while let Some(folder) = stack.pop() {
            for e in std::fs::read_dir(root.join(&folder)).expect("folder") {
                let p = e.expect("entry").path();
                let name = p.file_name().unwrap().to_str().unwrap().to_string();
                if p.is_dir() {
                    stack.push(format!("{folder}/{name}"));
                } else if p.is_file() {
                    on_disk.push((format!("{folder}/{name}"), std::fs::read_to_string(&p).expect("text file")));
                }
            }
        }
        on_disk.sort();
        let embedded: Vec<(String, String)> = FILES.iter().map(|(p, t)| (p.to_string(), t.to_string())).collect();
        let names = |v: &[(String, String)]| v.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
        assert_eq!(names(&embedded), names(&on_disk), "builtin::FILES must list every file of models/ and scenarios/");
        assert_eq!(embedded, on_disk, "embedded texts equal the files");
    }

    #[test]
    fn lookup_and_labels() {
        assert!(get("scenarios/ffsgr_pd.toml").is_some_and(|t| t.contains("[controller]")));
        assert!(get("models/mh24_class.urdf").is_some_and(|t| t.contains("<robot")));
        assert_eq!(get("scenarios/none.toml"), None);
        assert_eq!(label("scenarios/ffsgr_pd.toml"), "scenarios/ffsgr_pd.toml (built in)");
        assert_eq!(
            list("models"),
            "models/iiwa14_class.urdf, models/mh24_class.urdf, models/planar2_dh.toml, models/snake50_dh.toml, models/xl330_pendulum.urdf"
        );
    }
}
