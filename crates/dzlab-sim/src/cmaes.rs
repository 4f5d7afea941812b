//! # A compact CMA-ES on the unit box
//!
//! The covariance matrix adaptation evolution strategy of Hansen ("The CMA Evolution Strategy: A
//! Tutorial", arXiv:1604.00772, 2016/2023, Algorithm in its appendix A): `(μ/μ_w, λ)` selection with
//! positive log-rank weights, cumulative step-size adaptation, rank-one and rank-μ covariance
//! updates, the `h_σ` stall of the rank-one path, and the tutorial's default constants. It is what
//! BAM's fit uses through Optuna's `CmaEsSampler`.
//!
//! **Why our own and not the `cmaes` crate.** `cmaes` 0.2.2 (the current release) depends on
//! `nalgebra` 0.33, `rand` 0.8 and `rand_chacha` 0.3, while this workspace is on `nalgebra` 0.35
//! and `rand` 0.10: it would compile a second copy of each. This one is ~200 lines over the
//! workspace's own `nalgebra` (the symmetric eigendecomposition of `C`) and `rand`/`rand_distr`
//! (ChaCha12, standard normal).
//!
//! **Search space.** The unit box `[0, 1]ⁿ` (the caller maps each parameter's bounds onto it). A
//! sample outside the box is **repaired by reflection** at the faces (`−0.1 → 0.1`, `1.2 → 0.8`,
//! repeated until inside) and the repaired point is what is evaluated *and* what enters the
//! updates (Hansen's "repair" handling of box constraints), so the mean, a weighted average of
//! repaired points, stays in the box.
//!
//! **Determinism.** One ChaCha12 stream seeded by `seed` draws the `λ n` normals of a generation
//! in order; the objective is called once per generation with the whole population, whose values
//! it must return in order; ties in ranking are broken by sample index. So the same seed and
//! objective give the same bits whatever the objective's own parallelism.
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};

/// The strategy's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmaesConfig {
    /// Population `λ` (≥ 2; [`CmaesConfig::default_population`] is the tutorial's).
    pub population: usize,
    /// Initial step `σ₀` in unit-box coordinates (> 0).
    pub sigma0: f64,
    /// Most generations.
    pub generations: usize,
    /// Stop when `σ · max_i √C_ii` falls below this (unit-box coordinates).
    pub tol_x: f64,
    /// Seed of the normal draws.
    pub seed: u64,
}

impl CmaesConfig {
    /// `4 + ⌊3 ln n⌋`.
    pub fn default_population(n: usize) -> usize {
        4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
    }
}

/// What a run found.
#[derive(Debug, Clone, PartialEq)]
pub struct CmaesResult {
    /// Best point evaluated, in the unit box.
    pub x: Vec<f64>,
    /// Its objective value.
    pub f: f64,
    /// Generations run.
    pub generations: usize,
    /// Objective evaluations (`generations · λ`).
    pub evaluations: usize,
    /// Final step `σ`.
    pub sigma: f64,
}

/// Reflects `x` into `[0, 1]` (module docs).
fn reflect(mut x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    // Period 2: fold into [0, 2), then mirror (1, 2) onto (0, 1).
    x = x.rem_euclid(2.0);
    if x > 1.0 { 2.0 - x } else { x }
}

/// Minimises an objective over the unit box `[0, 1]ⁿ` from the mean `x0` (clamped into the box).
/// `eval` gets the generation's `λ` points (each of length `n`) and returns their values in order;
/// a non-finite value ranks last.
pub fn minimize(x0: &[f64], cfg: &CmaesConfig, mut eval: impl FnMut(&[Vec<f64>]) -> Vec<f64>) -> CmaesResult {
    let n = x0.len();
    let nf = n as f64;
    let lambda = cfg.population.max(2);
    let mu = lambda / 2;
    // Positive log-rank weights, normalised to 1.
    let raw: Vec<f64> = (0..mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln()).collect();
    let wsum: f64 = raw.iter().sum();
    let w: Vec<f64> = raw.iter().map(|x| x / wsum).collect();
    let mu_eff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
    let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
    let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
    let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
    let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
    let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
    let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

    let mut rng = ChaCha12Rng::seed_from_u64(cfg.seed);
    let mut mean = DVector::from_iterator(n, x0.iter().map(|x| x.clamp(0.0, 1.0)));
    let mut sigma = cfg.sigma0;
    let mut c = DMatrix::<f64>::identity(n, n);
    let mut p_sigma = DVector::<f64>::zeros(n);
    let mut p_c = DVector::<f64>::zeros(n);
    let mut best =
        CmaesResult { x: mean.iter().copied().collect(), f: f64::INFINITY, generations: 0, evaluations: 0, sigma };
    let mut points: Vec<Vec<f64>> = vec![vec![0.0; n]; lambda];
    let mut steps: Vec<DVector<f64>> = vec![DVector::zeros(n); lambda];
    for g in 0..cfg.generations {
        // C = B diag(d²) Bᵀ.
        let eig = nalgebra::SymmetricEigen::new(c.clone());
        let b = eig.eigenvectors;
        let d = eig.eigenvalues.map(|e| e.max(1e-300).sqrt());
        for k in 0..lambda {
            let z = DVector::from_iterator(n, (0..n).map(|_| StandardNormal.sample(&mut rng)));
            let y = &b * d.component_mul(&z);
            for i in 0..n {
                points[k][i] = reflect(mean[i] + sigma * y[i]);
                steps[k][i] = (points[k][i] - mean[i]) / sigma;
            }
        }
        let f = eval(&points);
        debug_assert_eq!(f.len(), lambda);
        let key = |x: f64| if x.is_finite() { x } else { f64::INFINITY };
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&i, &j| key(f[i]).total_cmp(&key(f[j])).then(i.cmp(&j)));
        best.generations = g + 1;
        best.evaluations += lambda;
        if key(f[order[0]]) < best.f {
            best.f = key(f[order[0]]);
            best.x.clone_from(&points[order[0]]);
        }
        // Recombination.
        let mut y_w = DVector::<f64>::zeros(n);
        for (i, &k) in order.iter().take(mu).enumerate() {
            y_w.axpy(w[i], &steps[k], 1.0);
        }
        mean.axpy(sigma, &y_w, 1.0);
        for i in 0..n {
            mean[i] = mean[i].clamp(0.0, 1.0); // rounding only: a convex combination of box points
        }
        // Step-size path, with C^{-1/2} = B diag(1/d) Bᵀ.
        let c_inv_sqrt_yw = &b * (b.transpose() * &y_w).component_div(&d);
        p_sigma = p_sigma * (1.0 - c_sigma) + c_inv_sqrt_yw * (c_sigma * (2.0 - c_sigma) * mu_eff).sqrt();
        let ps_norm = p_sigma.norm();
        let h_sigma =
            ps_norm / (1.0 - (1.0 - c_sigma).powi(2 * (g as i32 + 1))).sqrt() < (1.4 + 2.0 / (nf + 1.0)) * chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        p_c = p_c * (1.0 - c_c) + &y_w * (h * (c_c * (2.0 - c_c) * mu_eff).sqrt());
        // Covariance.
        let mut rank_mu = DMatrix::<f64>::zeros(n, n);
        for (i, &k) in order.iter().take(mu).enumerate() {
            rank_mu.ger(w[i], &steps[k], &steps[k], 1.0);
        }
        let decay = 1.0 - c_1 - c_mu + (1.0 - h) * c_1 * c_c * (2.0 - c_c);
        c = c * decay + (&p_c * p_c.transpose()) * c_1 + rank_mu * c_mu;
        c = (&c + c.transpose()) * 0.5;
        sigma *= ((c_sigma / d_sigma) * (ps_norm / chi_n - 1.0)).exp();
        sigma = sigma.min(1.0);
        best.sigma = sigma;
        let spread = sigma * (0..n).map(|i| c[(i, i)].sqrt()).fold(0.0, f64::max);
        if spread < cfg.tol_x || !spread.is_finite() {
            break;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(points: &[Vec<f64>]) -> Vec<f64> {
        points.iter().map(|p| p.iter().enumerate().map(|(i, x)| (x - 0.1 * (i + 1) as f64).powi(2)).sum()).collect()
    }

    #[test]
    fn finds_a_shifted_sphere_and_reruns_give_the_same_bits() {
        let cfg = CmaesConfig { population: 10, sigma0: 0.3, generations: 400, tol_x: 1e-10, seed: 7 };
        let a = minimize(&[0.5; 5], &cfg, sphere);
        for (i, x) in a.x.iter().enumerate() {
            assert!((x - 0.1 * (i + 1) as f64).abs() < 1e-6, "{:?}", a.x);
        }
        assert_eq!(a, minimize(&[0.5; 5], &cfg, sphere));
        let other = minimize(&[0.5; 5], &CmaesConfig { seed: 8, ..cfg }, sphere);
        assert_ne!(a.x, other.x);
    }

    #[test]
    fn an_optimum_on_a_face_is_reached_by_reflection() {
        // Minimum of Σ (x_i + 1)² on the box is at 0.
        let cfg = CmaesConfig { population: 8, sigma0: 0.3, generations: 300, tol_x: 1e-12, seed: 1 };
        let r = minimize(&[0.7; 3], &cfg, |p| p.iter().map(|x| x.iter().map(|v| (v + 1.0).powi(2)).sum()).collect());
        assert!(r.x.iter().all(|&x| (0.0..1e-4).contains(&x)), "{:?}", r.x);
        for (x, want) in [(-0.1, 0.1), (1.25, 0.75), (2.5, 0.5), (0.3, 0.3)] {
            assert!((reflect(x) - want).abs() < 1e-12, "{x}");
        }
    }
}
