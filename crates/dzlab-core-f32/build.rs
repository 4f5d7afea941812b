//! Compiles dzlab-core's sources in single precision: `cfg(dzlab_f32)` selects `Real = f32` and
//! the `f32` scalar routines (`math/single.rs`). Set here rather than by a feature, so that no
//! combination of features can build this package in double precision.
fn main() {
    println!("cargo::rustc-check-cfg=cfg(dzlab_f32)");
    println!("cargo::rustc-cfg=dzlab_f32");
}
