//! Times the parts of one actor–critic step (development aid).
use dzlab_core::estimator::{CentreLayout, GaussianLayer, WidthConvention};
use std::hint::black_box;
use std::time::Instant;
fn time(name: &str, mut f: impl FnMut()) {
    for _ in 0..2000 {
        f();
    }
    let n = 20000;
    let t = Instant::now();
    for _ in 0..n {
        f();
    }
    println!("{name:<30} {:8.3} us", t.elapsed().as_secs_f64() / n as f64 * 1e6);
}
fn main() {
    let a = GaussianLayer::new(12, 4096, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
    let g = a.clone().with_factorisation(false);
    let z: Vec<f64> = (0..12).map(|i| 0.1 * i as f64 - 0.5).collect();
    let (mut s, mut w, mut out) = (vec![0.0; 4096], vec![0.0; 2 * 4096], [0.0; 2]);
    println!("kernel {:?}", a.kernel());
    time("corner eval", || a.eval(black_box(&z), &mut s));
    time("direct eval", || g.eval(black_box(&z), &mut s));
    time("forward 2x4096", || a.forward(black_box(&w), &s, &mut out));
    time("update 2x4096", || a.update(&mut w, black_box(&s), 1e-4, &[1e-3, 2e-3]));
    let m = dzlab_core::dynamics::TwoLinkInertial::seed002();
    let p = dzlab_core::Vector::<2>::new(0.3, 0.4);
    time("m_tau", || {
        black_box(dzlab_core::dynamics::discrete::m_tau(&m, black_box(&p), &p, 0.01));
    });
    time("pow", || {
        black_box(libm_pow(black_box(0.5), 4.0));
    });
}
fn libm_pow(a: f64, b: f64) -> f64 {
    a.powf(b)
}
