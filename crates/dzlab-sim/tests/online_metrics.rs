//! `OnlineMetrics` (row by row, no trace kept) gives bit for bit the metrics of
//! `RunMetrics::compute` over the recorded trace: for completed runs of every arm kind, for runs
//! that stop early (diverged, interrupted by an observer), and for RASMC's dead-zone estimation,
//! whose steady-state window needs the replay with the stop time as the end.

use dzlab_sim::Scenario;
use dzlab_sim::engine::{StopAfter, TraceRecorder};
use dzlab_sim::metrics::{OnlineMetrics, RunMetrics};
use std::path::{Path, PathBuf};

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)
}

/// Runs `name` with `set`, stopping after `stop` rows if given; returns (batch, online) metrics
/// as JSON text and whether the online window was known without a replay.
fn both(name: &str, set: &[&str], stop: Option<usize>) -> (String, String, bool) {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::load(&path(name), &set).unwrap();
    let b = sc.build_arm(&path(name).display().to_string()).unwrap();
    let sim = *b.sim();
    let end = sim.periods as f64 * sim.control_period;
    let mut rec = TraceRecorder::default();
    let mut online = OnlineMetrics::with_end(b.joints(), *b.metrics(), end);
    let mut stopper = StopAfter::new(stop.unwrap_or(usize::MAX));
    let term = b.run_observed(&mut [&mut rec, &mut online, &mut stopper]);
    let trace = rec.into_trace();
    let kind = b.kind();
    let batch = RunMetrics::compute(&sc.name, kind.as_str(), term.kind(), &trace, b.joints(), b.metrics());
    let known = online.window_known();
    if !known {
        let mut again = OnlineMetrics::with_end(b.joints(), *b.metrics(), online.last_time());
        let mut stop = StopAfter::new(online.rows());
        b.run_observed(&mut [&mut again, &mut stop]);
        assert_eq!(again.rows(), trace.len());
        online = again;
    }
    assert_eq!(online.rows(), trace.len());
    let on = online.finish_metrics(&sc.name, kind.as_str(), term.kind());
    (serde_json::to_string(&batch).unwrap(), serde_json::to_string(&on).unwrap(), known)
}

#[test]
fn completed_runs_match_the_batch_metrics_bit_for_bit() {
    for name in [
        "ffsgr_pd.toml",
        "ffsgr_smc.toml",
        "ffsgr_smc_small_gain.toml",
        "ffsgr_rasmc.toml",
        "ac_pd_small.toml",
        "ac_robust_small.toml",
        "ac_actor_critic_small.toml",
        "ffsgr6_rasmc.toml",
    ] {
        let (batch, online, known) = both(name, &[], None);
        assert!(known, "{name}: a completed run needs no replay");
        assert_eq!(online, batch, "{name}");
    }
}

#[test]
fn runs_that_stop_early_match_too() {
    // Interrupted (an observer's stop) at several points, RASMC (dead-zone window replayed) and SMC.
    for (name, rows) in
        [("ffsgr_rasmc.toml", 1), ("ffsgr_rasmc.toml", 2), ("ffsgr_rasmc.toml", 7001), ("ffsgr_smc.toml", 12345)]
    {
        let (batch, online, known) = both(name, &[], Some(rows));
        assert!(batch.contains("\"termination\":\"interrupted\""), "{name}: {batch}");
        assert_eq!(known, !name.contains("rasmc"), "{name}: only the dead-zone window needs a replay");
        assert_eq!(online, batch, "{name} stopped after {rows} rows");
    }
    // Diverged: tight limits stop the run mid-way.
    for name in ["ffsgr_rasmc.toml", "ffsgr_pd.toml"] {
        let (batch, online, _) = both(name, &["limits.max_abs_dq=1.0"], None);
        assert!(batch.contains("\"termination\":\"diverged\""), "{name}: {batch}");
        assert_eq!(online, batch, "{name} diverged");
    }
}
