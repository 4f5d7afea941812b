//! Issue 24, acceptance: dzlab's M1 and M6 with BAM's identified XL-330 parameters replay the
//! twelve real XL-330 pendulum logs (`data/xl330-pendulum/`) with BAM's position MAE per log.
//!
//! BAM's figures (mrad, given to 0.1 mrad) come from BAM's own replay
//! (`bam/mae.py` → `Simulator.rollout_log(simulate_control=True)`, logs resampled by
//! `bam/process.py` at 5 ms, constant 7.4 V). The target is 1 mrad; dzlab's replay is the
//! same computation in the same floating-point order, so it is held here to the figures' own
//! precision: within 0.05 mrad (half their last digit) of each, for both models.
use dzlab_sim::servo_log::ServoLog;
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
