//! The fit's objective allocates nothing: `servo_replay::replay_mae` of a whole real log (1200
//! steps, the motor switching off and on) performs zero heap allocations, for every servo kind
//! shipped (M1, M6, M6 + measured supply + current limit, the same + goal delay) and with every
//! other replay option on (position lead, sub-steps, temperature). A counting global allocator wraps
//! `System`; counts are per thread.
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::{Pendulum, replay_mae};
use dzlab_sim::servo_scenario::ServoScenario;
use std::hint::black_box;

mod counting_alloc;
use counting_alloc::allocations_in;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

#[test]
fn replay_mae_allocates_nothing() {
    let log = ServoLog::read(format!("{ROOT}/data/xl330-pendulum/2026-01-15_10h29m54.json")).unwrap();
    let grid = log.resample(0.005);
    let bench = Pendulum { mass: log.mass, length: log.length };
    let all_on = "fitted/xl330_m6_vi_gd.toml + lead, sub-steps, temperature";
    for f in ["xl330_m1.toml", "xl330_m6.toml", "fitted/xl330_m6_vi.toml", "fitted/xl330_m6_vi_gd.toml", all_on] {
        let file = f.split(' ').next().unwrap();
        let text = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/{file}")).unwrap();
        let mut sc = ServoScenario::parse(&text).unwrap();
        if f == all_on {
            sc.firmware.position_lead = 0.0025;
            sc.bench.substeps = 3;
            sc.motor.resistance_temp_coeff = 0.0039;
        }
        let (model, _) = sc.build().unwrap();
        let mut mae = 0.0;
        let n = allocations_in(|| mae = replay_mae(black_box(&model), &bench, log.kp, log.vin, black_box(&grid)));
        assert!(mae > 0.0 && mae.is_finite(), "{f}");
        assert_eq!(n, 0, "{f}: {n} allocations");
    }
}
