//! Models named in TOML and JSON configuration files (typetag) build and
//! run in the generic filters.

use kalman::discretize::Rk4;
use kalman::{DualEkf, DualEkfConfig, Ekf, EkfConfig, ModelConfig, ParamJacobianMode, diag};
use models_test::VanDerPol;
use models_test::simulate::simulate;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn every_reference_model_builds_from_toml() {
    let docs = [
        ("model = \"constant_velocity\"\nspatial_dims = 2", 4, 0, 2),
        ("model = \"pendulum\"\nlength_m = 1.5", 2, 0, 1),
        ("model = \"van_der_pol\"", 2, 1, 1),
        (
            "model = \"mass_spring_damper\"\nmass_kg = 2.0\nsensors = \"position_and_spring_force\"",
            2,
            2,
            2,
        ),
    ];
    for (text, n, p, m) in docs {
        let config: Box<dyn ModelConfig> = toml::from_str(text).unwrap();
        let model = config.build().unwrap();
        assert_eq!(
            (
                model.dims().states,
                model.dims().params,
                model.measurement_dim()
            ),
            (n, p, m),
            "{text}"
        );
        // JSON round trip of the configuration itself.
        let json = serde_json::to_string(&config).unwrap();
        let again: Box<dyn ModelConfig> = serde_json::from_str(&json).unwrap();
        assert_eq!(again.build().unwrap().dims(), model.dims());
    }
}

/// The models named in a file are the models of the crate: the Van der Pol
/// oscillator built from `model = "van_der_pol"` gives, step for step, the
/// same bits in the dual EKF as `Rk4::new(VanDerPol)` built in code, and
/// learns its μ from simulated data (truth 1.0, start 0.5); the constant
/// velocity target from `model = "constant_velocity"` gives the Kalman
/// step computed by hand.
#[test]
fn a_built_model_runs_in_the_filters() {
    let config: Box<dyn ModelConfig> = toml::from_str("model = \"van_der_pol\"").unwrap();
    let dt = 0.01;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let traj = simulate(
        &Rk4::new(VanDerPol),
        &[2.0, 0.0],
        &[1.0],
        dt,
        3000,
        &diag(&[1e-10, 1e-10]),
        &diag(&[1e-4]),
        |_| vec![],
        &mut rng,
    )
    .unwrap();
    let dual_config = DualEkfConfig::new(
        vec![2.0, 0.0],
        diag(&[0.1, 0.1]),
        diag(&[1e-8, 1e-8]),
        diag(&[1e-4]),
        vec![0.5],
        diag(&[1.0]),
        diag(&[1e-8]),
    )
    .with_param_jacobian(ParamJacobianMode::Recurrent);
    let mut from_file = DualEkf::new(config.build().unwrap(), dual_config.clone()).unwrap();
    let mut in_code = DualEkf::new(Rk4::new(VanDerPol), dual_config).unwrap();
    for (k, y) in traj.measurements.iter().enumerate() {
        from_file.step(&[], dt, y).unwrap();
        in_code.step(&[], dt, y).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(from_file.state()), bits(in_code.state()), "step {k}");
        assert_eq!(bits(from_file.params()), bits(in_code.params()), "step {k}");
    }
    let mu = from_file.params()[0];
    println!("van der Pol from TOML: μ̂ = {mu:.4} (truth 1.0, start 0.5)");
    assert!((mu - 1.0).abs() < 0.01, "μ̂ = {mu}");

    // 1-D constant velocity, Δt = 1, x₀ = 0, P₀ = I, Q = 0, R = 1, y = 1:
    // P⁻ = [2 1; 1 1], S = 3, K = [2/3, 1/3], x⁺ = [2/3, 1/3],
    // P⁺ = [2/3 1/3; 1/3 2/3].
    let cv: Box<dyn ModelConfig> =
        toml::from_str("model = \"constant_velocity\"\nspatial_dims = 1").unwrap();
    let mut ekf = Ekf::new(
        cv.build().unwrap(),
        EkfConfig::new(vec![0.0; 2], diag(&[1.0; 2]), diag(&[0.0; 2]), diag(&[1.0])),
    )
    .unwrap();
    let report = ekf.step(&[], 1.0, &[1.0]).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(report.nis, 1.0 / 3.0), "NIS {}", report.nis);
    assert!(close(ekf.last_innovation_covariance()[(0, 0)], 3.0));
    let x = ekf.state();
    assert!(close(x[0], 2.0 / 3.0) && close(x[1], 1.0 / 3.0), "{x:?}");
    let p = ekf.covariance();
    for (i, j, want) in [(0, 0, 2.0 / 3.0), (0, 1, 1.0 / 3.0), (1, 1, 2.0 / 3.0)] {
        assert!(close(p[(i, j)], want), "P[{i},{j}] = {}", p[(i, j)]);
    }
}

#[test]
fn bad_configurations_are_typed_errors() {
    let unknown = toml::from_str::<Box<dyn ModelConfig>>("model = \"warp_drive\"").unwrap_err();
    assert!(unknown.to_string().contains("warp_drive"), "{unknown}");
    let extra =
        toml::from_str::<Box<dyn ModelConfig>>("model = \"pendulum\"\nlength_m = 1.0\nlenght = 2")
            .unwrap_err();
    assert!(extra.to_string().contains("lenght"), "{extra}");
    let negative: Box<dyn ModelConfig> =
        toml::from_str("model = \"pendulum\"\nlength_m = -1.0").unwrap();
    let Err(err) = negative.build() else {
        panic!("a negative length must be rejected")
    };
    assert!(
        matches!(
            err,
            kalman::KalmanError::InvalidConfig {
                field: "length_m",
                ..
            }
        ),
        "{err}"
    );
}

/// The filters are generic over the scalar: the f32 filter tracks the f64 one.
#[test]
fn f32_filter_agrees_with_f64() {
    let cv = models_test::ConstantVelocity::new(1).unwrap();
    let mut f64_ekf = Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 2],
            diag(&[1.0; 2]),
            cv.process_noise(0.1, 0.1),
            diag(&[0.04]),
        ),
    )
    .unwrap();
    let mut f32_ekf = Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0f32; 2],
            diag(&[1.0f32; 2]),
            cv.process_noise(0.1f32, 0.1),
            diag(&[0.04f32]),
        ),
    )
    .unwrap();
    for k in 0..200 {
        let y = (k as f64 * 0.05).sin();
        f64_ekf.step(&[], 0.1, &[y]).unwrap();
        f32_ekf.step(&[], 0.1f32, &[y as f32]).unwrap();
    }
    for i in 0..2 {
        assert!((f64_ekf.state()[i] - f64::from(f32_ekf.state()[i])).abs() < 1e-4);
    }
}
