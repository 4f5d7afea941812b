use dzlab_sim::teleop::TeleopScenario;
use std::path::Path;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let p = Path::new(&a[1]);
    let sc = TeleopScenario::load(p, &a[2..]).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build(p).unwrap();
    let t0 = std::time::Instant::now();
    let r = b.run();
    eprintln!("run {:?} {}", t0.elapsed(), r.termination.describe());
    if let Some(id) = &r.identification {
        for a in 0..2 {
            for j in 0..2 {
                let e = &id.estimates[a][j];
                let t = b.truth[a][j];
                let tv = [t.slope_plus, t.d_plus, t.slope_minus, -t.d_minus];
                let ev = [e.slope_plus, e.offset_plus, e.slope_minus, e.offset_minus];
                let rel: Vec<String> = (0..4).map(|i| format!("{:+.2}%", 100.0 * (ev[i] - tv[i]) / tv[i])).collect();
                println!(
                    "arm {a} j {j}: est {:?} err {:?} conv {:?} n {:?} ci {:?}",
                    ev.map(|x| (x * 1000.0).round() / 1000.0),
                    rel,
                    id.converged_at[a][j],
                    id.samples[a][j],
                    id.confidence[a][j].map(|c| c.map(|x| (x * 1e4).round() / 1e4))
                );
            }
        }
    }
    let tr = &r.trace;
    for c in ["m_u_1", "m_u_2", "s_u_1", "m_q_1", "m_q_2", "s_q_1", "s_q_2", "m_th_2", "s_te_2", "m_th_hat_2"] {
        let v = tr.column(c);
        if v.is_empty() {
            continue;
        }
        let mx = v.iter().cloned().fold(f64::MIN, f64::max);
        let mn = v.iter().cloned().fold(f64::MAX, f64::min);
        println!("{c}: min {mn:.3} max {mx:.3}");
    }
    let (qm, qs) = (tr.column("m_q_1"), tr.column("s_q_1"));
    let (qm2, qs2) = (tr.column("m_q_2"), tr.column("s_q_2"));
    let n = qm.len();
    let from = n / 4;
    let e1 = (from..n).map(|k| (qm[k] - qs[k]).abs()).fold(0.0, f64::max).to_degrees();
    let e2 = (from..n).map(|k| (qm2[k] - qs2[k]).abs()).fold(0.0, f64::max).to_degrees();
    println!("sync max deg: {e1:.3} {e2:.3}");
    let e1r = tr.column("m_qref_1");
    let e = (0..n).map(|k| (e1r[k] - qm[k]).abs()).fold(0.0, f64::max);
    println!("track err1 max {e:.3}");
    std::fs::create_dir_all("/tmp/tp").unwrap();
    tr.write_csv(std::fs::File::create("/tmp/tp/trace.csv").unwrap()).unwrap();
}
