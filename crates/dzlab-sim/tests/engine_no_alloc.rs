//! The whole sampled-data loop allocates nothing per sample, for every system kind: a run of
//! 2000 periods makes exactly as many heap allocations as a run of 20 (the setup's: the row
//! buffer, the column names, the controller's state), so the hot path — sensors, controller,
//! actuator chain, plant sub-steps, termination checks, observers — allocates zero times per
//! sample. Covered: study A's PD, SMC and RASMC (RASMC also behind an encoder, a differentiated
//! velocity and a delay); RASMC on the 6-joint URDF arm and PD on the 7-joint one (behind
//! sensors), PD, SMC and RASMC on the 50-joint DH snake (the heap-sized path); study C's actor–critic (factorised and direct evaluation), discrete PD and saturated
//! robust controller on both plant integrations; study B's identification rig and teleoperation
//! rig. (Counting global allocator, per thread.)

use dzlab_sim::Scenario;
use dzlab_sim::engine::{Observer, Termination};
use dzlab_sim::teleop::TeleopScenario;
use std::path::{Path, PathBuf};

mod counting_alloc;
use counting_alloc::allocations_in;

/// Counts rows and sums one column (so the rows are really read), allocating nothing.
#[derive(Default)]
struct Tally {
    rows: usize,
    sum: f64,
}

impl Observer for Tally {
    fn row(&mut self, row: &[f64]) {
        self.rows += 1;
        self.sum += row[1];
    }
}

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)
}

#[test]
fn the_loop_allocates_nothing_per_sample_for_every_kind() {
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1, "counting allocator is not active");
    for (name, extra) in [
        ("ac_actor_critic_small.toml", vec![]),
        (
            "ac_actor_critic_small.toml",
            vec!["controller.actor.factorised=false".to_string(), "controller.critic.factorised=false".to_string()],
        ),
        ("ac_pd_small.toml", vec![]),
        ("ac_robust_small.toml", vec![]),
        ("ac_robust_small.toml", vec!["timing.integration=\"discrete_eq10\"".to_string()]),
    ] {
        let run = |periods: usize, t: &mut Tally| {
            let mut set = extra.clone();
            set.push(format!("duration={}", periods as f64 * 0.01));
            let b = Scenario::load(&path(name), &set).unwrap().build_arm(name).unwrap();
            assert_eq!(b.sim().periods, periods);
            // Only the run itself is counted: building is setup.
            let mut term = Termination::Completed;
            let n = allocations_in(|| term = b.run_observed(&mut [t]));
            COUNTED.with(|c| c.set(n));
            term
        };
        assert_flat_counted(&format!("{name} {extra:?}"), &run);
    }
    let sensing: Vec<String> = [
        "sensor.ppr=5000",
        "sensor.quadrature=true",
        "sensor.velocity=\"backward_difference\"",
        "sensor.velocity_window=2",
        "sensor.delay_samples=3",
    ]
    .map(String::from)
    .to_vec();
    for (name, extra) in [
        ("ffsgr_pd.toml", vec![]),
        ("ffsgr_smc.toml", vec![]),
        ("ffsgr_rasmc.toml", vec![]),
        ("ffsgr_rasmc.toml", sensing.clone()),
        ("mh24_rasmc.toml", vec![]),
        ("iiwa_pd.toml", sensing),
        // 50 joints: the heap-sized path (its buffers sized once, at setup), also behind sensors.
        ("snake50_pd.toml", vec![]),
        ("snake50_smc.toml", vec![]),
        // RASMC on the heap path: the sliding-mode law of snake50_smc.toml and a pair of RBF
        // networks per joint, its weights and workspace allocated with the controller's state.
        (
            "snake50_smc.toml",
            vec![
                "controller.kind=\"rasmc\"".to_string(),
                format!(
                    "controller.estimator={{ centres = [-2.0, -1.0, 0.0, 1.0, 2.0], width = 1.0, \
                     width_convention = \"two_b_squared\", s_gain = [{0}], t_gain = [{0}], k1 = 0.001, k2 = 0.001, \
                     w_d0 = 0.1, w_c0 = 0.1, s_norm = \"vector\", wc_norm = \"matrix\" }}",
                    vec!["10.0"; 50].join(", ")
                ),
            ],
        ),
        // (Encoder and differentiated velocity, no delay: with the 3-sample delay as well the
        // snake's light tip links under this PD diverge within 0.1 s, a fact of the loop.)
        (
            "snake50_pd.toml",
            [
                "sensor.ppr=5000",
                "sensor.quadrature=true",
                "sensor.velocity=\"backward_difference\"",
                "sensor.velocity_window=2",
            ]
            .map(String::from)
            .to_vec(),
        ),
    ] {
        let run = |periods: usize, t: &mut Tally| {
            let p = path(name);
            let file = p.display().to_string();
            let sc = Scenario::load(&p, &[]).unwrap();
            let period = sc.timing.control_period;
            let mut set = extra.clone();
            set.push(format!("duration={}", periods as f64 * period));
            let b = Scenario::load(&p, &set).unwrap().build_arm(&file).unwrap();
            assert_eq!(b.sim().periods, periods);
            let mut term = Termination::Completed;
            let n = allocations_in(|| term = b.run_observed(&mut [t]));
            COUNTED.with(|c| c.set(n));
            term
        };
        assert_flat_counted(&format!("{name} {extra:?}"), &run);
    }
    for name in ["teleop_stage1.toml", "teleop_stage2.toml"] {
        let run = |periods: usize, t: &mut Tally| {
            let set = [format!("duration={}", periods as f64 * 0.005)];
            let sc = TeleopScenario::load(&path(name), &set).unwrap();
            let b = sc.build(&path(name)).unwrap();
            let mut term = Termination::Completed;
            let n = allocations_in(|| term = b.run_observed(&mut [t]).0);
            COUNTED.with(|c| c.set(n));
            term
        };
        assert_flat_counted(name, &run);
    }
}

thread_local! {
    /// Allocations of the last run alone (building excluded).
    static COUNTED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Runs 20 and 2000 periods and compares the allocations of the runs alone (each closure stores
/// its own count in [`COUNTED`]) and the rows seen.
fn assert_flat_counted(what: &str, run: &dyn Fn(usize, &mut Tally) -> Termination) {
    let one = |periods: usize| {
        let mut tally = Tally::default();
        assert_eq!(run(periods, &mut tally), Termination::Completed, "{what}");
        (COUNTED.with(|c| c.get()), tally.rows)
    };
    let (short, rows_short) = one(20);
    let (long, rows_long) = one(2000);
    assert_eq!((rows_short, rows_long), (21, 2001), "{what}: rows");
    assert_eq!(short, long, "{what}: {short} allocations in 20 periods, {long} in 2000");
}

/// The streaming observers of the `dzlab` commands: the SPEC metrics row by row and the CSV
/// writer (into a `BufWriter`, here over `io::sink()`), beside the loop: still no allocation per
/// sample (their buffers are set up before the first row).
#[test]
fn streaming_metrics_and_csv_rows_allocate_nothing_per_sample() {
    use dzlab_sim::metrics::OnlineMetrics;
    use dzlab_sim::trace::CsvRows;
    use std::io::{BufWriter, Sink};

    struct Csv(Option<CsvRows<BufWriter<Sink>>>);
    impl Observer for Csv {
        fn start(&mut self, columns: &[String], _rows: usize) {
            self.0 = Some(CsvRows::new(BufWriter::new(std::io::sink()), columns).unwrap());
        }
        fn row(&mut self, row: &[f64]) {
            self.0.as_mut().unwrap().row(row).unwrap();
        }
    }

    for name in ["ffsgr_pd.toml", "ffsgr_smc.toml", "ffsgr_rasmc.toml", "mh24_rasmc.toml", "snake50_pd.toml"] {
        let run = |periods: usize, t: &mut Tally| {
            let p = path(name);
            let sc = Scenario::load(&p, &[]).unwrap();
            let set = [format!("duration={}", periods as f64 * sc.timing.control_period)];
            let b = Scenario::load(&p, &set).unwrap().build_arm(&p.display().to_string()).unwrap();
            let mut m = OnlineMetrics::with_end(b.joints(), *b.metrics(), 1.0);
            let mut csv = Csv(None);
            let mut term = Termination::Completed;
            let n = allocations_in(|| term = b.run_observed(&mut [t, &mut m, &mut csv]));
            assert_eq!(m.rows(), periods + 1);
            COUNTED.with(|c| c.set(n));
            term
        };
        assert_flat_counted(&format!("{name} streamed"), &run);
    }
}

/// The batched Monte Carlo loop (four 2-link RASMC draws at once, `dzlab_sim::batch`), with
/// observers and with the metrics accumulated in the loop: as many allocations for 2000 periods as
/// for 20 (the setup's only), so nothing per sample.
#[test]
fn the_batched_loop_allocates_nothing_per_sample() {
    use dzlab_sim::batch::{run_batch, run_batch_metrics};
    use dzlab_sim::scenario::{AnyBuilt, Built};
    let built = |periods: usize, m2: f64| -> Built {
        let set = vec![format!("duration={}", periods as f64 * 0.001), format!("plant.m2={m2}")];
        match Scenario::load(&path("ffsgr_rasmc.toml"), &set).unwrap().build_arm("ffsgr_rasmc.toml").unwrap() {
            AnyBuilt::TwoLink(b) => b,
            _ => unreachable!("a 2-link scenario"),
        }
    };
    let counts = |periods: usize| {
        let lanes = [built(periods, 2.0), built(periods, 1.5), built(periods, 2.5), built(periods, 1.8)];
        let mut t: [Tally; 4] = Default::default();
        let [t0, t1, t2, t3] = &mut t;
        let mut terms = None;
        let rows = allocations_in(|| {
            terms = run_batch(
                lanes.each_ref(),
                [
                    &mut [t0 as &mut dyn Observer],
                    &mut [t1 as &mut dyn Observer],
                    &mut [t2 as &mut dyn Observer],
                    &mut [t3 as &mut dyn Observer],
                ],
            )
        });
        assert!(terms.expect("shared").iter().all(|t| *t == Termination::Completed));
        assert!(t.iter().all(|t| t.rows == periods + 1));
        let mut out = None;
        let metrics = allocations_in(|| out = run_batch_metrics(lanes.each_ref(), &|| false));
        assert!(out.expect("shared").iter().all(|(t, m)| *t == Termination::Completed && m.is_some()));
        (rows, metrics)
    };
    let (short, long) = (counts(20), counts(2000));
    assert_eq!(short, long, "allocations (rows, metrics) in 20 periods {short:?}, in 2000 {long:?}");
}
