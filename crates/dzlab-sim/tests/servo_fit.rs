//! Issue 24, `dzlab fit`: the objective is the replay's MAE bit for bit, a fit is the same bits on
//! rerun, bad `[fit]` tables are refused naming the field and the allowed range, and the fitted
//! model kinds shipped in `scenarios/servo/fitted/` hold their measured held-out MAE.
use dzlab_core::actuator::ServoFirmware;
use dzlab_sim::servo_fit::{FitLog, fit, least_squares, maes, mean};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::{Pendulum, WindowSpeed, replay, replay_mae, replay_windows, windows_mae};
use dzlab_sim::servo_scenario::{FitObjective, ServoScenario};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// The issue's split: fit on these eight …
const TRAIN: [&str; 8] =
    ["10h28m10", "10h28m24", "10h28m49", "10h29m04", "10h29m14", "10h29m29", "10h29m54", "10h30m10"];
/// … validate on these four.
const VALIDATE: [&str; 4] = ["10h28m32", "10h28m57", "10h29m21", "10h29m47"];

fn log(name: &str) -> ServoLog {
    ServoLog::read(format!("{ROOT}/data/xl330-pendulum/2026-01-15_{name}.json")).unwrap()
}

fn fit_logs(names: &[&str]) -> Vec<FitLog> {
    names.iter().map(|n| FitLog::new(*n, &log(n), 0.005)).collect()
}

fn scenario(rel: &str) -> ServoScenario {
    ServoScenario::parse(&std::fs::read_to_string(format!("{ROOT}/{rel}")).unwrap()).unwrap()
}

#[test]
fn the_objective_is_the_replays_mae_bit_for_bit() {
    let l = log("10h28m49"); // lift_and_drop: the motor switches off
    let grid = l.resample(0.005);
    let bench = Pendulum { mass: l.mass, length: l.length };
    for rel in [
        "scenarios/servo/xl330_m1.toml",
        "scenarios/servo/xl330_m6.toml",
        "scenarios/servo/fitted/xl330_m6_vi.toml",
        "scenarios/servo/fit/xl330_lugre.toml",
    ] {
        let (m, _) = scenario(rel).build().unwrap();
        let a = replay(&m, &bench, l.kp, l.vin, &grid).mae();
        assert_eq!(a.to_bits(), replay_mae(&m, &bench, l.kp, l.vin, &grid).to_bits(), "{rel}");
    }
}

#[test]
fn one_window_over_the_whole_log_is_the_replay_bit_for_bit() {
    let l = log("10h28m49");
    let grid = l.resample(0.005);
    let bench = Pendulum { mass: l.mass, length: l.length };
    let n = grid.samples.len();
    for rel in [
        "scenarios/servo/xl330_m6.toml",
        "scenarios/servo/fit/xl330_m6_vi_gd_quad.toml", // goal delay, measured supply, current limit
        "scenarios/servo/fit/xl330_m6_vi_gd_static.toml", // a stuck state
        "scenarios/servo/fit/xl330_lugre.toml",         // a bristle state
    ] {
        let (m, _) = scenario(rel).build().unwrap();
        let full = replay(&m, &bench, l.kp, l.vin, &grid);
        for steps in [n, n + 7, usize::MAX] {
            assert_eq!(replay_windows(&m, &bench, l.kp, l.vin, &grid, steps, WindowSpeed::Log), full, "{rel}");
            let w = windows_mae(&m, &bench, l.kp, l.vin, &grid, steps, WindowSpeed::Log);
            assert_eq!(w.to_bits(), replay_mae(&m, &bench, l.kp, l.vin, &grid).to_bits(), "{rel}");
        }
    }
}

#[test]
fn each_window_starts_from_the_logged_state() {
    let l = log("10h29m54"); // lift_and_drop: torque on and off
    let grid = l.resample(0.005);
    let bench = Pendulum { mass: l.mass, length: l.length };
    let n = grid.samples.len();
    let (m, _) = scenario("scenarios/servo/fit/xl330_lugre.toml").build().unwrap();
    let full = replay(&m, &bench, l.kp, l.vin, &grid);
    for speed in [WindowSpeed::Log, WindowSpeed::Difference] {
        for steps in [2, 37, 400] {
            let tr = replay_windows(&m, &bench, l.kp, l.vin, &grid, steps, speed);
            assert_eq!((tr.t.len(), &tr.q_log, &tr.t), (n, &full.q_log, &full.t));
            for k in 0..n {
                if k % steps == 0 {
                    // The window's first sample is the logged angle: no error there.
                    assert_eq!(tr.q_sim[k], grid.samples[k].position, "{k}");
                } else {
                    assert!(tr.q_sim[k].is_finite());
                }
            }
            let w = windows_mae(&m, &bench, l.kp, l.vin, &grid, steps, speed);
            assert_eq!(w.to_bits(), tr.mae().to_bits(), "{steps} {speed:?}");
            // Restarting from the log keeps each window close to it: far below the full replay.
            assert!(w < full.mae(), "{steps} {speed:?}: {w} !< {}", full.mae());
        }
        // The first window is the full replay's first samples when it starts from the same speed.
        if speed == WindowSpeed::Log {
            let tr = replay_windows(&m, &bench, l.kp, l.vin, &grid, 400, speed);
            assert_eq!(tr.q_sim[..400], full.q_sim[..400]);
            assert_ne!(tr.q_sim[400..], full.q_sim[400..]);
        }
    }
    // The centred difference of the resampled angles, one-sided at the ends.
    let q = |k: usize| grid.samples[k].position;
    assert_eq!(WindowSpeed::Difference.at(&grid, 5), (q(6) - q(4)) / (2.0 * 0.005));
    assert_eq!(WindowSpeed::Difference.at(&grid, 0), (q(1) - q(0)) / 0.005);
    assert_eq!(WindowSpeed::Difference.at(&grid, n - 1), (q(n - 1) - q(n - 2)) / 0.005);
    assert_eq!(WindowSpeed::Log.at(&grid, 5), grid.samples[5].speed);
}

#[test]
fn a_windows_fit_with_one_window_is_the_replay_fit_and_reruns_the_same_bits() {
    let logs = fit_logs(&["10h28m24", "10h29m54"]);
    let mut sc = scenario("scenarios/servo/fit/xl330_m6.toml");
    short(&mut sc);
    let strip = |mut o: dzlab_sim::servo_fit::FitOutcome| {
        o.fit_wall_s = 0.0;
        if let Some(l) = o.leave_one_out.as_mut() {
            l.wall_s = 0.0;
        }
        o
    };
    let replay_fit = strip(fit(&sc, &logs).unwrap());
    // A window longer than every log: one window, the replay objective.
    let f = sc.fit.as_mut().unwrap();
    f.objective = FitObjective::Windows;
    f.window = Some(1.0e4);
    let one = strip(fit(&sc, &logs).unwrap());
    assert_eq!(one.windows_mean, Some(one.mean_mae));
    assert_eq!(one.evaluations, replay_fit.evaluations + 1); // the start's windowed objective
    assert_eq!(
        dzlab_sim::servo_fit::FitOutcome { windows_mean: None, evaluations: replay_fit.evaluations, ..one },
        replay_fit
    );
    // Half-second windows: another optimum, the same bits on rerun; the reported MAEs are the
    // full replays' of the fitted scenario.
    sc.fit.as_mut().unwrap().window = Some(0.5);
    let a = strip(fit(&sc, &logs).unwrap());
    assert_eq!(a, strip(fit(&sc, &logs).unwrap()));
    assert_ne!(a.scenario, replay_fit.scenario);
    assert_eq!(maes(&a.scenario, &logs).unwrap(), a.maes);
    assert!(a.windows_mean.unwrap() < a.mean_mae);
    assert!(a.leave_one_out.as_ref().is_some_and(|l| l.held_out_mae.len() == 2));
    // Then the replay refinement: kept only if it lowers the replay MAE of the windowed optimum.
    let f = sc.fit.as_mut().unwrap();
    f.objective = FitObjective::WindowsThenReplay;
    f.refine_generations = Some(6);
    let b = strip(fit(&sc, &logs).unwrap());
    assert_eq!(b, strip(fit(&sc, &logs).unwrap()));
    let (_, kept) = b.refine.unwrap();
    assert!(b.mean_mae <= a.mean_mae, "{} !<= {}", b.mean_mae, a.mean_mae);
    assert_eq!(kept, b.scenario != a.scenario);
}

#[test]
fn the_shipped_fit_scenarios_state_the_xl330_gain_and_check() {
    for f in [
        "xl330_m1",
        "xl330_m6",
        "xl330_m6_vi_gd_quad",
        "xl330_m6_vi_gd_quad_windows",
        "xl330_m6_vi_gd_static",
        "xl330_lugre",
    ] {
        let sc = scenario(&format!("scenarios/servo/fit/{f}.toml"));
        assert_eq!(sc.firmware.error_gain, ServoFirmware::XL330_ERROR_GAIN, "{f}");
        let free = sc.fit.as_ref().unwrap().check(&sc).unwrap();
        assert!(free.len() >= 6, "{f}");
    }
    // The windows file is the quad file's model and bounds with a 2-s multiple-shooting objective.
    let (quad, windows) = (
        scenario("scenarios/servo/fit/xl330_m6_vi_gd_quad.toml"),
        scenario("scenarios/servo/fit/xl330_m6_vi_gd_quad_windows.toml"),
    );
    let (q, w) = (quad.fit.as_ref().unwrap(), windows.fit.as_ref().unwrap());
    assert_eq!((w.objective, w.window, q.objective), (FitObjective::Windows, Some(2.0), FitObjective::Replay));
    assert_eq!((&w.free, quad.build().unwrap()), (&q.free, windows.build().unwrap()));
    // The static friction's three coefficients are free, and its stated values reach the model.
    let sc = scenario("scenarios/servo/fit/xl330_m6_vi_gd_static.toml");
    let free = sc.fit.as_ref().unwrap().check(&sc).unwrap();
    for name in ["static_friction.base", "static_friction.load_motor", "static_friction.load_external"] {
        assert!(free.iter().any(|(n, _, _)| n == name), "{name}");
    }
    let (m, _) = sc.build().unwrap();
    assert_eq!((m.static_friction.base, m.static_friction.load_motor), (0.02, 0.2));
    // The LuGre kind frees its bristle's stiffness and damping beside M6's coefficients.
    let sc = scenario("scenarios/servo/fit/xl330_lugre.toml");
    assert_eq!(sc.friction_kind(), "lugre");
    let free = sc.fit.as_ref().unwrap().check(&sc).unwrap();
    for name in ["friction.sigma_0", "friction.sigma_1", "friction.load_friction_external_quad"] {
        assert!(free.iter().any(|(n, _, _)| n == name), "{name}");
    }
}

/// A short fit: 2 logs, few generations, leave-one-out on.
fn short(sc: &mut ServoScenario) {
    let f = sc.fit.as_mut().unwrap();
    f.generations = 12;
    f.leave_one_out_generations = 3;
}

#[test]
fn a_fit_is_the_same_bits_on_rerun_and_improves_on_its_start() {
    let logs = fit_logs(&["10h28m24", "10h29m54"]);
    let mut sc = scenario("scenarios/servo/fit/xl330_m6.toml");
    short(&mut sc);
    let a = fit(&sc, &logs).unwrap();
    let b = fit(&sc, &logs).unwrap();
    let strip = |mut o: dzlab_sim::servo_fit::FitOutcome| {
        o.fit_wall_s = 0.0;
        if let Some(l) = o.leave_one_out.as_mut() {
            l.wall_s = 0.0;
        }
        o
    };
    let (a, b) = (strip(a), strip(b));
    assert_eq!(a.scenario.to_toml().unwrap(), b.scenario.to_toml().unwrap());
    assert_eq!(a, b);
    assert!(a.mean_mae < a.start_mean_mae, "{} !< {}", a.mean_mae, a.start_mean_mae);
    // The reported MAEs are the fitted scenario's.
    let again = maes(&a.scenario, &logs).unwrap();
    assert_eq!(again, a.maes);
    assert_eq!(mean(&again), a.mean_mae);
    assert!(a.free.iter().all(|p| p.loo.is_some() && (p.lo..=p.hi).contains(&p.value)));
    // Another seed, another path.
    sc.fit.as_mut().unwrap().seed = 2;
    assert_ne!(strip(fit(&sc, &logs).unwrap()).scenario, a.scenario);
}

#[test]
fn least_squares_estimates_a_physical_motor_from_the_eight_logs() {
    let sc = scenario("scenarios/servo/fit/xl330_m1.toml");
    let ls = least_squares(&sc, &fit_logs(&TRAIN)).unwrap();
    let get = |n: &str| ls.estimates.iter().find(|(k, _)| k == n).unwrap().1;
    // BAM's own fits give k_t 0.37–0.39 N m/A, R 2.8–4.0 ohm, armature 1.8e-3 kg m^2; the
    // regression (differentiated encoder angles) lands in the same decade, which is all a start needs.
    assert!((0.1..1.0).contains(&get("motor.k_t")), "{:?}", ls.estimates);
    assert!((1.0..10.0).contains(&get("motor.R")), "{:?}", ls.estimates);
    assert!(get("friction.friction_base") > 0.0 && get("friction.friction_viscous") > 0.0, "{:?}", ls.estimates);
    // Without motor-off samples back-EMF and viscous friction are one column: refused.
    let on_only = fit_logs(&["10h28m10", "10h28m24"]);
    let e = least_squares(&sc, &on_only).unwrap_err();
    assert!(e.contains("rank-deficient"), "{e}");
}

fn fit_error(edit: impl Fn(&str) -> String) -> String {
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/fit/xl330_m1.toml")).unwrap();
    let text = edit(&text);
    let sc = match ServoScenario::parse(&text) {
        Ok(sc) => sc,
        Err(e) => return e.to_string(),
    };
    sc.fit.as_ref().unwrap().check(&sc).unwrap_err().to_string()
}

#[test]
fn bad_fit_tables_name_the_field_and_the_allowed_range() {
    let cases: [(&str, &str, &str); 9] = [
        (
            r#""motor.k_t" = [0.1, 3.0]"#,
            r#""motor.kt" = [0.1, 3.0]"#,
            "[fit] `free.\"motor.kt\"`: unknown parameter; allowed: motor.k_t, motor.R",
        ),
        (
            r#""motor.R" = [2.0, 5.0]"#,
            r#""motor.R" = [5.0, 2.0]"#,
            "[fit] `free.\"motor.R\"`: [5, 2]: need finite bounds with lower < upper",
        ),
        (
            r#""motor.R" = [2.0, 5.0]"#,
            r#""motor.R" = [0.0, 5.0]"#,
            "[fit] `free.\"motor.R\"`: [0, 5]: both bounds must be > 0",
        ),
        (
            r#""friction.friction_base" = [0.0, 0.2]"#,
            r#""friction.friction_base" = [-0.1, 0.2]"#,
            "[fit] `free.\"friction.friction_base\"`: [-0.1, 0.2]: both bounds must be >= 0",
        ),
        (
            r#""motor.k_t" = [0.1, 3.0]"#,
            r#""motor.k_t" = [0.1, 1.0]"#,
            "[fit] `free.\"motor.k_t\"`: stated value 1.6 is outside its bounds [0.1, 1]",
        ),
        (
            r#""motor.k_t" = [0.1, 3.0]"#,
            "\"motor.k_t\" = [0.1, 3.0]\n\"motor.current_limit\" = [0.5, 3.0]",
            "[fit] `free.\"motor.current_limit\"`: not stated in the scenario: state its starting value in [0.5, 3]",
        ),
        ("sigma = 0.25", "sigma = 1.5", "[fit] `sigma`: 1.5: allowed (0, 1] (a fraction of each bound's width)"),
        ("generations = 400", "generations = 0", "[fit] `generations`: 0: allowed 1 ..= 100000"),
        ("population = 0", "population = 2", "[fit] `population`: 2: allowed 0 (default) or 4 ..= 1000"),
    ];
    for (from, to, want) in cases {
        let e = fit_error(|t| t.replace(from, to));
        assert!(e.starts_with(want), "{to}: got {e}");
        assert!(!e.contains('\n'), "{e}");
    }
    // The windows objectives' fields: required by them, refused without them.
    let windows: [(&str, &str); 6] = [
        ("objective = \"windows\"", "[fit] `window`: required by this objective"),
        ("window = 1.0", "[fit] `window`: only with objective = \"windows\""),
        ("objective = \"windows\"\nwindow = 0.005", "[fit] `window`: 0.005: allowed >= 2 grid steps (0.01 s)"),
        ("window_speed = \"difference\"", "[fit] `window_speed`: only with objective"),
        ("objective = \"windows_then_replay\"\nwindow = 1.0", "[fit] `refine_generations`: required by"),
        ("objective = \"windows\"\nwindow = 1.0\nrefine_generations = 5", "[fit] `refine_generations`: only with"),
    ];
    for (add, want) in windows {
        let e = fit_error(|t| t.replace("seed = 1\n", &format!("seed = 1\n{add}\n")));
        assert!(e.starts_with(want), "{add}: got {e}");
    }
    // A missing field is the TOML reader's error, naming it.
    let e = fit_error(|t| t.replace("seed = 1\n", ""));
    assert!(e.contains("missing field `seed`"), "{e}");
    let e = fit_error(|t| t.replace("start = \"least_squares\"", "start = \"guess\""));
    assert!(e.contains("unknown variant `guess`"), "{e}");
    // Not fitting without a table, or without logs.
    let mut sc = scenario("scenarios/servo/xl330_m6.toml");
    assert!(fit(&sc, &fit_logs(&["10h28m10"])).unwrap_err().to_string().starts_with("no [fit] table"));
    sc = scenario("scenarios/servo/fit/xl330_m1.toml");
    assert_eq!(fit(&sc, &[]).unwrap_err().to_string(), "no log to fit on");
}

/// The fitted scenarios shipped in `scenarios/servo/fitted/` (the output of `dzlab fit` on the
/// eight training logs, `fit.json` beside each) and their held-out MAE on the four others as
/// measured when they were fitted (mrad). Replaying is deterministic, so the figures are held to
/// 0.01 mrad; the issue's target 40 mrad and BAM's 48 / 66 are stated beside.
#[test]
fn the_fitted_model_kinds_hold_their_held_out_mae() {
    let val = fit_logs(&VALIDATE);
    let train = fit_logs(&TRAIN);
    for (rel, train_mrad, held_out_mrad) in FITTED {
        let sc = scenario(rel);
        let t = mean(&maes(&sc, &train).unwrap()) * 1e3;
        let v = mean(&maes(&sc, &val).unwrap()) * 1e3;
        println!("{rel}: train {t:.3} mrad, held out {v:.3} mrad");
        assert!((t - train_mrad).abs() < 0.01, "{rel}: train {t} mrad, measured {train_mrad}");
        assert!((v - held_out_mrad).abs() < 0.01, "{rel}: held out {v} mrad, measured {held_out_mrad}");
    }
}

/// (fitted scenario, mean train MAE, mean held-out MAE) \[mrad\], as `dzlab fit` measured them
/// (`fit.json` beside each). The issue's target is ≤ 40 mrad held out: **not reached**. BAM's own
/// fits on the same eight logs give 48 (M6) and 66 (M1) held out.
const FITTED: [(&str, f64, f64); 4] = [
    // BAM's M1, fitted by dzlab: worse held out than BAM's own M1 fit (66).
    ("scenarios/servo/fitted/xl330_m1.toml", 48.8068, 77.7282),
    // BAM's M6, fitted by dzlab: BAM's own M6 fit gives 48 held out.
    ("scenarios/servo/fitted/xl330_m6.toml", 30.2895, 46.8380),
    // M6 + measured supply + current limit: the best kind by leave-one-log-out on the training
    // logs (47.3 vs 51.8 for M6, 55.1 for M1), and no better held out than M6.
    ("scenarios/servo/fitted/xl330_m6_vi.toml", 24.2386, 47.2971),
    // … + a fitted goal delay (3.8–13 ms over seeds 1–5): the best kind by the mean leave-one-log-out
    // MAE over seeds 1–5 (48.4 vs 50.6 for M6 + supply + limit); seed 1 here: leave-one-out 40.1,
    // held out 49.9 (over seeds 1–5: 51.0, against 52.7).
    ("scenarios/servo/fitted/xl330_m6_vi_gd.toml", 23.8396, 49.8717),
];
