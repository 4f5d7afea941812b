//! `dzlab run` parses its scenario file once (issue 23): the kind, the `[montecarlo]` table it
//! ignores, the schema and the build all come from one parse. Counted in-process with
//! `dzlab_sim::scenario::text_parses` (this file holds one test, so no other test parses while it
//! counts).

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn dzlab_run_parses_its_file_once() {
    let base = std::env::temp_dir().join(format!("dzlab-parse-once-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    // A study A file with a [montecarlo] table, a chain, study C and study B's stage 1.
    let ffsgr = std::fs::read_to_string(root().join("scenarios/ffsgr_rasmc.toml")).unwrap();
    let with_mc = base.join("ffsgr_rasmc_mc.toml");
    std::fs::write(
        &with_mc,
        format!("{ffsgr}\n[montecarlo.draws]\n\"controller.sliding.kg[0]\" = \"uniform(20, 40)\"\n"),
    )
    .unwrap();
    // Study B's stage 1 cut to 0.5 s identifies no direction: it writes its folder and exits 1
    // (issue 25's verdicts; `--allow-partial` would exit 0).
    let ok = std::process::ExitCode::SUCCESS;
    let cases: Vec<(PathBuf, Vec<String>, std::process::ExitCode)> = vec![
        (with_mc, vec!["duration=0.2".into()], ok),
        (root().join("scenarios/ffsgr6_pd.toml"), vec!["duration=0.05".into()], ok),
        (root().join("scenarios/ac_pd_small.toml"), vec!["duration=0.5".into()], ok),
        (root().join("scenarios/teleop_stage1.toml"), vec!["duration=0.5".into()], std::process::ExitCode::from(1)),
    ];
    for (i, (path, set, want)) in cases.iter().enumerate() {
        let out = base.join(format!("out{i}"));
        let before = dzlab_sim::scenario::text_parses();
        let code = dzlab::run_cmd(path, &out, set, false, 1.0).unwrap();
        let parses = dzlab_sim::scenario::text_parses() - before;
        assert_eq!(code, *want, "{}", path.display());
        assert!(out.join("manifest.json").is_file(), "{}: the run wrote its folder", path.display());
        assert_eq!(parses, 1, "{}: dzlab run parsed the file {parses} times", path.display());
    }
    let _ = std::fs::remove_dir_all(&base);
}
