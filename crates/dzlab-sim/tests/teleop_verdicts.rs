//! Identification verdicts that never mislead (issue 25): a direction (one drive's positive or
//! negative slope and offset) is labelled `identified` only when its 95 % interval from the RLS
//! covariance is within `estimator.identified_within` (2 %) of the estimates.
//!
//! The grid runs the built-in `teleop_stage1.toml` (its freeze at the first `‖P‖_F < 0.05`
//! included, as a user gets it) with only the true dead zones changed:
//! - the 16 corners slope {0.5, 2.0} × offset {2, 45} % per direction, one dead zone on all four
//!   drives;
//! - 4 per-drive mixtures (each drive another corner);
//! - 20 seeded random draws, every drive and direction its own slope U(0.5, 2.0) and offset
//!   U(1, 45) %.
//!
//! 40 runs, 320 directions. Acceptance: no direction more than 2 % off (the larger relative error
//! of its slope and offset) is labelled identified; at least 90 % of the directions within 1 % are.

use dzlab_core::estimator::DirectionStatus;
use dzlab_sim::teleop::TeleopScenario;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// `(m⁺, h⁺, m⁻, h⁻)` per drive `[master j1, master j2, slave j1, slave j2]`.
type Drives = [(f64, f64, f64, f64); 4];

/// One direction's outcome.
#[derive(Debug, Clone)]
struct Row {
    case: String,
    drive: usize,
    dir: &'static str,
    error_percent: f64,
    status: DirectionStatus,
    half_width_percent: Option<f64>,
    saturated_percent: f64,
}

fn corners() -> Vec<(f64, f64, f64, f64)> {
    let mut v = Vec::new();
    for mp in [0.5, 2.0] {
        for hp in [2.0, 45.0] {
            for mm in [0.5, 2.0] {
                for hm in [2.0, 45.0] {
                    v.push((mp, hp, mm, hm));
                }
            }
        }
    }
    v
}

/// SplitMix64: a fixed, documented stream for the random draws.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn cases() -> Vec<(String, Drives)> {
    let c = corners();
    let mut v: Vec<(String, Drives)> = c.iter().map(|&d| (format!("corner {d:?}"), [d; 4])).collect();
    for k in 0..4 {
        let d: Drives = std::array::from_fn(|i| c[(5 * k + 3 * i + 1) % 16]);
        v.push((format!("mixture {k}"), d));
    }
    let mut rng = SplitMix(25);
    for k in 0..20 {
        let d: Drives = std::array::from_fn(|_| {
            (rng.uniform(0.5, 2.0), rng.uniform(1.0, 45.0), rng.uniform(0.5, 2.0), rng.uniform(1.0, 45.0))
        });
        v.push((format!("draw {k}"), d));
    }
    v
}

fn run(case: &str, d: &Drives, extra: &[String]) -> Vec<Row> {
    let mut o = Vec::new();
    for (i, (arm, j)) in [("master", 0), ("master", 1), ("slave", 0), ("slave", 1)].into_iter().enumerate() {
        let (mp, hp, mm, hm) = d[i];
        for (k, v) in [("slope_plus", mp), ("offset_plus", hp), ("slope_minus", mm), ("offset_minus", hm)] {
            o.push(format!("actuator.{arm}[{j}].{k}={v}"));
        }
    }
    o.extend(extra.iter().cloned());
    let p = scenarios().join("teleop_stage1.toml");
    let sc = TeleopScenario::load(&p, &o).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build(&p).unwrap();
    let r = b.run();
    assert_eq!(r.termination.kind(), "completed", "{case}");
    let id = r.identification.unwrap();
    let mut rows = Vec::new();
    for (i, &(mp, hp, mm, hm)) in d.iter().enumerate() {
        let (a, j) = (i / 2, i % 2);
        let e = id.estimates[a][j];
        let rel = |x: f64, t: f64| 100.0 * ((x - t) / t).abs();
        let errs =
            [rel(e.slope_plus, mp).max(rel(e.offset_plus, hp)), rel(e.slope_minus, mm).max(rel(e.offset_minus, hm))];
        for (k, dir) in ["positive", "negative"].into_iter().enumerate() {
            let v = id.verdicts[a][j][k];
            rows.push(Row {
                case: case.to_string(),
                drive: i,
                dir,
                error_percent: errs[k],
                status: v.status,
                half_width_percent: v.half_width_percent,
                saturated_percent: v.saturated_percent,
            });
        }
    }
    rows
}

#[test]
fn no_direction_more_than_2_percent_off_is_labelled_identified() {
    let rows: Vec<Row> = cases().par_iter().flat_map(|(name, d)| run(name, d, &[])).collect();
    // DZLAB_VERDICT_PRINT=1 (with --nocapture) prints every direction.
    let print = std::env::var_os("DZLAB_VERDICT_PRINT").is_some();
    if print {
        for r in &rows {
            eprintln!(
                "{:<40} drive {} {:<8} err {:>8.3} % hw {:>10} sat {:>5.1} % {}",
                r.case,
                r.drive,
                r.dir,
                r.error_percent,
                r.half_width_percent.map_or("-".into(), |h| format!("{h:.3}")),
                r.saturated_percent,
                r.status.label()
            );
        }
    }
    let misleading: Vec<&Row> = rows.iter().filter(|r| r.status.identified() && r.error_percent > 2.0).collect();
    let within_1: Vec<&Row> = rows.iter().filter(|r| r.error_percent <= 1.0).collect();
    let within_1_identified = within_1.iter().filter(|r| r.status.identified()).count();
    let identified = rows.iter().filter(|r| r.status.identified()).count();
    let off_2 = rows.iter().filter(|r| r.error_percent > 2.0).count();
    let count = |s: DirectionStatus| rows.iter().filter(|r| r.status == s).count();
    eprintln!(
        "{} directions: {identified} identified ({} more than 2 % off: must be 0); {} within 1 %, {within_1_identified} of them identified ({:.1} %, must be >= 90 %); {off_2} more than 2 % off; not identified: {} interval too wide, {} drive saturated, {} not excited, {} learnt inside its band; worst identified error {:.3} %",
        rows.len(),
        misleading.len(),
        within_1.len(),
        100.0 * within_1_identified as f64 / within_1.len().max(1) as f64,
        count(DirectionStatus::IntervalTooWide),
        count(DirectionStatus::Saturated),
        count(DirectionStatus::NotExcited),
        count(DirectionStatus::InsideBand),
        rows.iter().filter(|r| r.status.identified()).map(|r| r.error_percent).fold(0.0, f64::max),
    );
    assert!(misleading.is_empty(), "labelled identified yet more than 2 % off: {misleading:#?}");
    assert!(!within_1.is_empty());
    assert!(
        10 * within_1_identified >= 9 * within_1.len(),
        "{within_1_identified} of {} directions within 1 % identified",
        within_1.len()
    );
    // The grid holds directions more than 2 % off (the first assertion would be empty otherwise),
    // and slope 0.5 with offsets of 45 % in both directions is reported `drive saturated`.
    assert!(off_2 > 0, "the grid has no direction more than 2 % off");
    let weak: Vec<&Row> =
        rows.iter().filter(|r| r.case == "corner (0.5, 45.0, 0.5, 45.0)" && r.drive % 2 == 0).collect();
    assert_eq!(weak.len(), 4);
    assert!(weak.iter().all(|r| r.status == DirectionStatus::Saturated && r.saturated_percent > 90.0), "{weak:#?}");
}
