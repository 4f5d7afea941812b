//! Issue 24, acceptance: dzlab's M1 and M6 with BAM's identified XL-330 parameters replay the
//! twelve real XL-330 pendulum logs (`data/xl330-pendulum/`) with BAM's position MAE per log.
//!
//! BAM's figures (mrad, given to 0.1 mrad) come from BAM's own replay
//! (`bam/mae.py` → `Simulator.rollout_log(simulate_control=True)`, logs resampled by
//! `bam/process.py` at 5 ms, constant 7.4 V). The target is 1 mrad; dzlab's replay is the
//! same computation in the same floating-point order, so it is held here to the figures' own
//! precision: within 0.05 mrad (half their last digit) of each, for both models.
use dzlab_sim::servo_log::{ServoLog, UniformServoLog};
use dzlab_sim::servo_replay::{Pendulum, ServoModel, replay};

/// (log, BAM M1 MAE, BAM M6 MAE) \[mrad\].
const BAM_MAE_MRAD: [(&str, f64, f64); 12] = [
    ("2026-01-15_10h28m10", 57.8, 30.4),
    ("2026-01-15_10h28m24", 38.1, 34.3),
    ("2026-01-15_10h28m32", 26.8, 16.3),
    ("2026-01-15_10h28m49", 61.3, 38.8),
    ("2026-01-15_10h28m57", 106.9, 112.7),
    ("2026-01-15_10h29m04", 34.6, 28.3),
    ("2026-01-15_10h29m14", 103.1, 76.5),
    ("2026-01-15_10h29m21", 126.0, 102.8),
    ("2026-01-15_10h29m29", 82.6, 101.1),
    ("2026-01-15_10h29m47", 112.8, 112.6),
    ("2026-01-15_10h29m54", 123.1, 99.6),
    ("2026-01-15_10h30m10", 61.2, 64.8),
];

fn log_path(name: &str) -> String {
    format!("{}/../../data/xl330-pendulum/{name}.json", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn m1_and_m6_replay_the_twelve_logs_with_bams_mae() {
    let mut worst: f64 = 0.0;
    for (name, bam_m1, bam_m6) in BAM_MAE_MRAD {
        let log = ServoLog::read(log_path(name)).unwrap();
        let grid = log.resample(0.005);
        let bench = Pendulum { mass: log.mass, length: log.length };
        for (model, model_name, bam) in
            [(ServoModel::bam_xl330_m1(), "M1", bam_m1), (ServoModel::bam_xl330_m6(), "M6", bam_m6)]
        {
            let mae = replay(&model, &bench, log.kp, log.vin, &grid).mae() * 1e3;
            println!("{name} {model_name}: dzlab {mae:.4} mrad, BAM {bam:.1} mrad");
            worst = worst.max((mae - bam).abs());
            assert!((mae - bam).abs() <= 0.05 + 1e-9, "{name} {model_name}: dzlab {mae:.4} mrad, BAM {bam} mrad");
        }
    }
    // The acceptance, implied by the above.
    assert!(worst <= 1.0);
}

#[test]
fn the_twelve_logs_read_and_resample() {
    for (name, _, _) in BAM_MAE_MRAD {
        let log = ServoLog::read(log_path(name)).unwrap();
        assert_eq!((log.mass, log.length, log.vin, log.motor.as_str()), (0.49, 0.1, 7.4, "xl330"));
        assert!([100.0, 200.0, 400.0, 800.0].contains(&log.kp));
        let grid = log.resample(0.005);
        let t_last = log.samples.last().unwrap().t;
        assert_eq!(grid.samples.len(), (t_last / 0.005).ceil() as usize);
        assert!(grid.samples.iter().all(|s| s.duty.abs() <= 1.0 && s.position.is_finite()));
        // lift_and_drop logs switch the motor off.
        assert_eq!(log.trajectory == "lift_and_drop", grid.samples.iter().any(|s| !s.torque_enable), "{name}");
    }
}

/// The options beside BAM's model (`ServoModel::{goal_delay, position_lead, substeps,
/// resistance_temp_coeff}`): off, they are BAM's replay bit for bit (the frozen figures above
/// and the fitted scenarios' tests hold that); on, each does what it says.
#[test]
fn the_replay_options_do_what_they_say() {
    let log = ServoLog::read(log_path("2026-01-15_10h29m14")).unwrap();
    let grid = log.resample(0.005);
    let bench = Pendulum { mass: log.mass, length: log.length };
    let m6 = ServoModel::bam_xl330_m6();
    let run = |m: &ServoModel, g: &UniformServoLog| replay(m, &bench, log.kp, log.vin, g);
    let plain = run(&m6, &grid);
    // A goal delay of exactly one grid step is the replay of the log with its goals shifted by one
    // sample (the first repeated), bit for bit.
    let mut shifted = grid.clone();
    for k in 1..shifted.samples.len() {
        shifted.samples[k].goal = grid.samples[k - 1].goal;
    }
    let (one_step, by_hand) = (run(&ServoModel { goal_delay: 0.005, ..m6 }, &grid), run(&m6, &shifted));
    assert_eq!((&one_step.q_sim, &one_step.duty_sim), (&by_hand.q_sim, &by_hand.duty_sim));
    assert_ne!(one_step.q_sim, plain.q_sim);
    // A position lead: the first sample's duty is k_p g_e (goal − (q + τ q̇)) of the log's start.
    let tau = 0.003;
    let led = run(&ServoModel { position_lead: tau, ..m6 }, &grid);
    let s0 = grid.samples[0];
    let want = (log.kp * m6.error_gain * (s0.goal - (s0.position + tau * s0.speed))).clamp(-1.0, 1.0);
    assert!((led.duty_sim[0] - want).abs() < 1e-12);
    assert_ne!(led.q_sim, plain.q_sim);
    // Sub-steps and a temperature coefficient change the trajectory, not the recorded grid.
    for m in [ServoModel { substeps: 4, ..m6 }, ServoModel { resistance_temp_coeff: 0.0039, ..m6 }] {
        let r = run(&m, &grid);
        assert_eq!((r.t.len(), &r.q_log), (plain.t.len(), &plain.q_log));
        assert_ne!(r.q_sim, plain.q_sim);
    }
    // A temperature coefficient at the log's own temperature as T_ref changes nothing at that
    // temperature: a log held at T_ref replays as BAM's.
    let mut flat = grid.clone();
    flat.samples.iter_mut().for_each(|s| s.temp = 30.0);
    let warm = ServoModel { resistance_temp_coeff: 0.0039, reference_temperature: 30.0, ..m6 };
    assert_eq!(run(&warm, &flat).q_sim, run(&m6, &flat).q_sim);
}

/// The static (breakaway) friction's stuck state in the f64 and the f32 core: the same sticking
/// and breakaway decisions, the friction torques within single precision.
#[test]
fn the_static_friction_sticks_and_breaks_away_alike_in_f64_and_f32() {
    use dzlab_core::actuator as a64;
    use dzlab_core_f32::actuator as a32;
    let m6_32 = {
        let b = a64::StribeckLoadBudget::XL330_BAM_M6;
        a32::StribeckLoadBudget {
            base: b.base as f32,
            stribeck: b.stribeck as f32,
            load_motor: b.load_motor as f32,
            load_external: b.load_external as f32,
            load_motor_stribeck: b.load_motor_stribeck as f32,
            load_external_stribeck: b.load_external_stribeck as f32,
            quad_motor: b.quad_motor as f32,
            quad_external: b.quad_external as f32,
            stribeck_speed: b.stribeck_speed as f32,
            alpha: b.alpha as f32,
            viscous: b.viscous as f32,
        }
    };
    let st64 = a64::StaticFriction { base: 0.01, load_motor: 0.4, load_external: 0.1 };
    let st32 = a32::StaticFriction { base: 0.01, load_motor: 0.4, load_external: 0.1 };
    let (j, dt) = (0.0067, 0.005);
    let tau_e = -0.25; // gravity at about 0.55 rad
    let (mut held, mut broke) = (0, 0);
    for i in 0..=60 {
        let tau_m = 0.01 * i as f64; // 0 ..= 0.6 N m, the motor driving against gravity
        for dq in [0.0, 0.02, -0.3] {
            use a32::FrictionBudget as _;
            use a64::FrictionBudget as _;
            let net = tau_m + tau_e;
            let k64 = a64::StribeckLoadBudget::XL330_BAM_M6.budget(tau_m, tau_e, dq);
            let (f64_, s64) = a64::breakaway_step(j, dt, dq, net, k64, st64.excess(tau_m, tau_e));
            let (tm, te, dq32) = (tau_m as f32, tau_e as f32, dq as f32);
            let k32 = m6_32.budget(tm, te, dq32);
            let (f32_, s32) = a32::breakaway_step(j as f32, dt as f32, dq32, tm + te, k32, st32.excess(tm, te));
            // Away from the breakaway threshold itself (where rounding may decide), the same decision.
            let budget = if dq == 0.0 { k64 + st64.excess(tau_m, tau_e) } else { k64 };
            let margin = ((j / dt) * dq + net).abs() - budget;
            if margin.abs() > 1e-5 {
                assert_eq!(s64, s32, "tau_m {tau_m}, dq {dq}");
            }
            assert!((f64_ - f32_ as f64).abs() < 1e-5, "tau_m {tau_m}, dq {dq}: {f64_} vs {f32_}");
            if dq == 0.0 {
                // Stuck: it holds while the drive is within the static budget, breaks away above it.
                assert_eq!(s64, net.abs() <= budget, "tau_m {tau_m}");
                if s64 { held += 1 } else { broke += 1 }
            }
        }
    }
    // Both regimes are met on this sweep, and the static excess holds where M6 alone would not.
    assert!(held > 0 && broke > 0, "held {held}, broke {broke}");
    use a64::FrictionBudget as _;
    let tau_m = 0.45;
    let kin = a64::StribeckLoadBudget::XL330_BAM_M6.budget(tau_m, tau_e, 0.0);
    assert!(tau_m + tau_e > kin && tau_m + tau_e <= kin + st64.excess(tau_m, tau_e));
}

/// A servo model with a static friction replays a log with a stuck state; without one (and with
/// one of all zeros) it is BAM's model bit for bit.
#[test]
fn a_static_friction_locks_the_replay_and_none_changes_nothing() {
    use dzlab_core::actuator::StaticFriction;
    let log = ServoLog::read(log_path("2026-01-15_10h28m57")).unwrap();
    let grid = log.resample(0.005);
    let bench = Pendulum { mass: log.mass, length: log.length };
    let m6 = ServoModel::bam_xl330_m6();
    let run = |m: &ServoModel| replay(m, &bench, log.kp, log.vin, &grid);
    let plain = run(&m6);
    let zero = ServoModel { static_friction: StaticFriction { base: 0.0, load_motor: 0.0, load_external: 0.0 }, ..m6 };
    assert_eq!(run(&zero).q_sim, plain.q_sim);
    let st = ServoModel { static_friction: StaticFriction { base: 0.0, load_motor: 0.4, load_external: 0.0 }, ..m6 };
    let locked = run(&st);
    assert_ne!(locked.q_sim, plain.q_sim);
    // More samples held exactly still than under M6 alone.
    let still = |q: &[f64]| q.windows(2).filter(|w| w[0] == w[1]).count();
    assert!(still(&locked.q_sim) > still(&plain.q_sim), "{} vs {}", still(&locked.q_sim), still(&plain.q_sim));
}
