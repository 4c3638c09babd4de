//! With a deliberately wrong (100× too small) process noise, the fixed-Q
//! filter's windowed NIS stays above its χ² bound, while the adaptive-Q
//! filter (paper Eq. 34) brings it back inside. The adaptive-R rule uses
//! the posterior covariance: by hand, and by its unbiasedness.

use kalman::{Consistency, Ekf, EkfConfig, NisWindowConfig, NoiseAdaptation, diag};
use models_test::ConstantVelocity;
use models_test::simulate::simulate;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn adaptive_q_restores_nis_consistency() {
    let cv = ConstantVelocity::new(1).unwrap();
    let dt = 0.1;
    let q_true = cv.process_noise(dt, 1.0);
    let q_wrong = cv.process_noise(dt, 0.01);
    let r = diag(&[0.01]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let steps = 6000;
    let traj = simulate(
        &cv,
        &[0.0, 1.0],
        &[],
        dt,
        steps,
        &q_true,
        &r,
        |_| vec![],
        &mut rng,
    )
    .unwrap();

    let window = NisWindowConfig::new(500);
    let base =
        EkfConfig::new(vec![0.0, 1.0], diag(&[1.0, 1.0]), q_wrong, r).with_nis_window(window);
    let mut fixed = Ekf::new(cv, base.clone()).unwrap();
    let mut adaptive = Ekf::new(
        cv,
        base.with_noise_adaptation(NoiseAdaptation::AdaptiveQ { alpha: 0.975 }),
    )
    .unwrap();

    let mut last = (None, None);
    for y in &traj.measurements {
        last.0 = fixed.step(&[], dt, y).unwrap().nis_window;
        last.1 = adaptive.step(&[], dt, y).unwrap().nis_window;
    }
    let (f, a) = (last.0.unwrap(), last.1.unwrap());
    println!(
        "windowed NIS/dof over the last 500 steps: fixed Q {:.3}, adaptive Q {:.3}, bounds [{:.3}, {:.3}]",
        f.nis_per_dof, a.nis_per_dof, a.lower, a.upper
    );
    assert_eq!(f.consistency, Consistency::AboveUpper);
    assert!(f.diverging());
    assert_eq!(a.consistency, Consistency::Inside);
}

/// The measurement-noise rule `R ← α R + (1 − α)(ε εᵀ + H P Hᵀ)` takes the
/// *posterior* covariance P⁺ (DESIGN.md §3, Akhlaghi et al. 2017; docs/filters.md,
/// "Noise adaptation"). One step by hand, 1-D constant velocity, Δt = 1,
/// x₀ = 0, P₀ = I, Q = 0, R₀ = 1, y = 1, α = 0.5:
///
/// ```text
/// P⁻ = F Fᵀ = [2 1; 1 1],   S = 3,   K = [2/3, 1/3]
/// x⁺ = [2/3, 1/3],          ε = y − x⁺₁ = 1/3
/// P⁺ = P⁻ − K H P⁻ = [2/3 1/3; 1/3 2/3],  H P⁺ Hᵀ = 2/3   (H P⁻ Hᵀ = 2)
/// R₁ = ½·1 + ½(1/9 + 2/3) = 8/9                             (with P⁻: 14/9)
/// ```
///
/// and a second step with y = 3 from there, with R₁ = 8/9 in the gain.
#[test]
fn adaptive_r_uses_the_posterior_covariance_as_computed_by_hand() {
    use kalman::small::SmallEkf;
    let cv = ConstantVelocity::new(1).unwrap();
    let config = EkfConfig::new(
        vec![0.0, 0.0],
        diag(&[1.0, 1.0]),
        diag(&[0.0, 0.0]),
        diag(&[1.0]),
    )
    .with_noise_adaptation(NoiseAdaptation::AdaptiveR { alpha: 0.5 });
    // Second step by hand: P⁻ = F P⁺ Fᵀ = [2 1; 1 2/3], S = 2 + 8/9 = 26/9,
    // K = [2, 1]·9/26, d = 3 − (2/3 + 1/3) = 2, x⁺₁ = 1 + 36/26,
    // ε = 3 − x⁺₁ = 2 − 36/26 = 16/26, H P⁺ Hᵀ = 2 − 4·9/26 = 16/26,
    // R₂ = ½·8/9 + ½((16/26)² + 16/26).
    let r1 = 8.0 / 9.0;
    let eps2: f64 = 16.0 / 26.0;
    let r2 = 0.5 * r1 + 0.5 * (eps2 * eps2 + 16.0 / 26.0);
    let mut general = Ekf::new(cv, config.clone()).unwrap();
    let mut small = SmallEkf::<f64, _, 2, 1>::new(cv, config).unwrap();
    for (y, want) in [(1.0, r1), (3.0, r2)] {
        general.step(&[], 1.0, &[y]).unwrap();
        small.step(&[], 1.0, &[y]).unwrap();
        for (what, got) in [
            ("general", general.measurement_noise()[(0, 0)]),
            ("small", small.measurement_noise()[(0, 0)]),
        ] {
            assert!(
                (got - want).abs() < 1e-12,
                "{what} EKF after y = {y}: R = {got}, by hand (P⁺) {want}"
            );
        }
    }
}

/// What P⁺ is for: with the true R the rule is unbiased, E[ε εᵀ + H P⁺ Hᵀ] = R,
/// so R adapted from the truth stays at the truth on average; with P⁻ it
/// would settle higher by H (P⁻ − P⁺) Hᵀ (here about two thirds of R).
#[test]
fn adaptive_r_stays_at_the_true_noise_on_average() {
    let cv = ConstantVelocity::new(1).unwrap();
    let dt = 0.1;
    let q = cv.process_noise(dt, 1.0);
    let r_true = 0.01;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let steps = 20_000;
    let traj = simulate(
        &cv,
        &[0.0, 1.0],
        &[],
        dt,
        steps,
        &q,
        &diag(&[r_true]),
        |_| vec![],
        &mut rng,
    )
    .unwrap();
    let config = EkfConfig::new(
        vec![0.0, 1.0],
        diag(&[1.0, 1.0]),
        q.clone(),
        diag(&[r_true]),
    )
    .with_noise_adaptation(NoiseAdaptation::AdaptiveR { alpha: 0.975 });
    let mut ekf = Ekf::new(cv, config).unwrap();
    let (mut sum_r, mut sum_gap, mut n) = (0.0, 0.0, 0);
    for (k, y) in traj.measurements.iter().enumerate() {
        let r_before = ekf.measurement_noise()[(0, 0)];
        ekf.step(&[], dt, y).unwrap();
        if k >= 1000 {
            sum_r += ekf.measurement_noise()[(0, 0)];
            // H (P⁻ − P⁺) Hᵀ = (H P⁻ Hᵀ)² / S, from this step's S.
            let s = ekf.last_innovation_covariance()[(0, 0)];
            let hph_prior = s - r_before;
            sum_gap += hph_prior * hph_prior / s;
            n += 1;
        }
    }
    let mean_r = sum_r / n as f64;
    let gap = sum_gap / n as f64;
    println!("mean adapted R {mean_r:.5} (true {r_true}); the P⁻ rule would add about {gap:.5}");
    assert!((mean_r / r_true - 1.0).abs() < 0.05, "mean R {mean_r}");
    // The test can tell the two rules apart: the P⁻ rule's bias is several
    // times the tolerance.
    assert!(gap > 0.2 * r_true, "{gap}");
}
