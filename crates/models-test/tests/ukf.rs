//! The sigma-point filters against independent truth: the closed-form
//! sigma points and weights, the linear Kalman filter (the unscented
//! transform is exact for linear maps), the known stiffness of the
//! mass–spring–damper, and the typed errors of bad data.

mod common;

use kalman::discretize::Rk4;
use kalman::faer::Mat;
use kalman::{
    Dims, DualUkf, Ekf, EkfConfig, JointUkf, KalmanError, LinearModel, Measurement,
    ParameterEstimator, Process, Result, SigmaPoints, SmallUkf, Ukf, diag,
};
use models_test::VanDerPol;

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn max_abs_diff_mat(a: kalman::faer::MatRef<'_, f64>, b: kalman::faer::MatRef<'_, f64>) -> f64 {
    let mut d: f64 = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            d = d.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    d
}

#[test]
fn merwe_weights_match_the_closed_form() {
    // n = 3, α = 0.5, β = 2, κ = 1: λ = 0.25·4 − 3 = −2, n + λ = 1.
    let sp = SigmaPoints::<f64>::new(3, 0.5, 2.0, 1.0).unwrap();
    assert_eq!(sp.num_points(), 7);
    assert!((sp.lambda() + 2.0).abs() < 1e-15);
    assert!((sp.wm()[0] + 2.0).abs() < 1e-15); // λ/(n+λ) = −2
    assert!((sp.wc()[0] - (-2.0 + 1.0 - 0.25 + 2.0)).abs() < 1e-15);
    for k in 1..7 {
        assert!((sp.wm()[k] - 0.5).abs() < 1e-15 && (sp.wc()[k] - 0.5).abs() < 1e-15);
    }
    assert!((sp.wm().iter().sum::<f64>() - 1.0).abs() < 1e-15);
}

#[test]
fn julier_points_are_x_plus_minus_sqrt3_l_columns() {
    // n = 2, κ = 1 (n + κ = 3): W₀ = 1/3, Wᵢ = 1/6, χ = x ± √3 L e_k, with
    // the closed-form Cholesky factor of P = [[a, b], [b, c]]:
    // L = [[√a, 0], [b/√a, √(c − b²/a)]].
    let (a, b, c): (f64, f64, f64) = (4.0, 1.2, 2.0);
    let p = Mat::from_fn(2, 2, |i, j| [[a, b], [b, c]][i][j]);
    let x = [1.0, -2.0];
    let sp = SigmaPoints::<f64>::julier(2, 1.0).unwrap();
    assert!((sp.wm()[0] - 1.0 / 3.0).abs() < 1e-15);
    assert!((sp.wc()[0] - 1.0 / 3.0).abs() < 1e-15);
    assert!((sp.wm()[1] - 1.0 / 6.0).abs() < 1e-15);
    let l = [[a.sqrt(), 0.0], [b / a.sqrt(), (c - b * b / a).sqrt()]];
    let chi = sp.points(&x, p.as_ref()).unwrap();
    let s3 = 3f64.sqrt();
    for i in 0..2 {
        assert_eq!(chi[(i, 0)], x[i]);
        for k in 0..2 {
            assert!((chi[(i, k + 1)] - (x[i] + s3 * l[i][k])).abs() < 1e-12);
            assert!((chi[(i, k + 3)] - (x[i] - s3 * l[i][k])).abs() < 1e-12);
        }
    }
}

#[test]
fn weighted_points_reproduce_mean_and_covariance() {
    // For any valid (α, β, κ): Σ Wᵐ = 1, Σ Wᵐ χ = x, Σ Wᶜ (χ − x)(χ − x)ᵀ = P
    // (the first two moments are matched exactly, Julier & Uhlmann 1997).
    let p = Mat::from_fn(3, 3, |i, j| {
        [[2.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 0.5]][i][j]
    });
    let x = [0.5, -1.0, 3.0];
    for (alpha, beta, kappa) in [
        (1.0, 2.0, 0.0),
        (0.1, 2.0, 0.0),
        (1e-3, 2.0, 1.0),
        (0.7, 0.0, 2.0),
    ] {
        let sp = SigmaPoints::new(3, alpha, beta, kappa).unwrap();
        let chi = sp.points(&x, p.as_ref()).unwrap();
        assert!((sp.wm().iter().sum::<f64>() - 1.0).abs() < 1e-9);
        for i in 0..3 {
            let mean: f64 = (0..7).map(|k| sp.wm()[k] * chi[(i, k)]).sum();
            assert!(
                (mean - x[i]).abs() < 1e-9 * (1.0 + x[i].abs()),
                "α = {alpha}"
            );
            for j in 0..3 {
                let cov: f64 = (0..7)
                    .map(|k| sp.wc()[k] * (chi[(i, k)] - x[i]) * (chi[(j, k)] - x[j]))
                    .sum();
                // β only weights the centre point, whose deviation is zero.
                assert!(
                    (cov - p[(i, j)]).abs() < 1e-9,
                    "α = {alpha}: {cov} vs {}",
                    p[(i, j)]
                );
            }
        }
    }
}

#[test]
fn sigma_parameters_are_validated() {
    assert!(SigmaPoints::<f64>::new(2, -1.0, 2.0, 0.0).is_err());
    assert!(SigmaPoints::<f64>::new(2, f64::NAN, 2.0, 0.0).is_err());
    assert!(SigmaPoints::<f64>::new(2, 1.0, f64::INFINITY, 0.0).is_err());
    assert!(SigmaPoints::<f64>::new(0, 1.0, 2.0, 0.0).is_err());
    // n + λ = α² (n + κ) = 0 for κ = −n.
    assert!(SigmaPoints::<f64>::new(2, 1.0, 2.0, -2.0).is_err());
    assert!(SigmaPoints::<f64>::new(2, 1.0, 2.0, -1.0).is_ok());
}

/// A 2-D constant-velocity model with a position and a velocity sensor.
/// Process noise `q_var` (0 for the comparison with the Kalman filter:
/// the update reuses the propagated points, which do not carry Q, as
/// FilterPy's does; with Q ≠ 0 that form is not the KF's).
fn linear_problem(q_var: f64) -> (LinearModel<f64>, EkfConfig<f64>, Vec<[f64; 2]>) {
    let dt = 0.1;
    let f = Mat::from_fn(2, 2, |i, j| [[1.0, dt], [0.0, 1.0]][i][j]);
    let h = Mat::from_fn(2, 2, |i, j| [[1.0, 0.0], [0.3, 1.0]][i][j]);
    let model = LinearModel::new(f, h).unwrap();
    let q = kalman::white_noise::discrete_white_noise::<f64>(2, 1, dt, q_var).unwrap();
    let config = EkfConfig::new(vec![0.0, 1.0], diag(&[1.0, 0.5]), q, diag(&[0.04, 0.09]));
    let ys = (0..300)
        .map(|k| {
            let t = k as f64 * dt;
            let y = [
                t + 0.2 * (3.1 * t).sin(),
                0.3 * t + 1.0 + 0.3 * (1.7 * t).cos(),
            ];
            // Gaps: a missing component now and then, both every 23 steps.
            match k % 23 {
                0 => [f64::NAN, f64::NAN],
                5 | 11 => [f64::NAN, y[1]],
                _ => y,
            }
        })
        .collect();
    (model, config, ys)
}

#[test]
fn on_a_linear_model_the_ukf_is_the_kalman_filter() {
    let (model, config, ys) = linear_problem(0.0);
    let mut worst = (0.0f64, 0.0f64);
    for (alpha, beta, kappa) in [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0), (1.0, 0.0, 1.0)] {
        let sp = SigmaPoints::new(2, alpha, beta, kappa).unwrap();
        let mut ukf = Ukf::new(model.clone(), config.clone(), sp).unwrap();
        let mut ekf = Ekf::new(model.clone(), config.clone()).unwrap();
        for (k, y) in ys.iter().enumerate() {
            let mask = [true, k % 7 != 3];
            let re = ekf.step_masked(&[], 0.1, y, Some(&mask)).unwrap();
            let ru = ukf.step_masked(&[], 0.1, y, Some(&mask)).unwrap();
            assert_eq!(re.dof, ru.dof);
            worst.0 = worst.0.max(max_abs_diff(ekf.state(), ukf.state()));
            worst.1 = worst
                .1
                .max(max_abs_diff_mat(ekf.covariance(), ukf.covariance()));
            assert!(
                (re.nis - ru.nis).abs() < 1e-9,
                "step {k}: NIS {} vs {}",
                re.nis,
                ru.nis
            );
            assert!((re.log_likelihood - ru.log_likelihood).abs() < 1e-9);
        }
    }
    println!(
        "UKF vs linear KF: max |Δx| = {:.2e}, max |ΔP| = {:.2e}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-10 && worst.1 < 1e-10, "{worst:?}");
}

/// With a component frozen the gain is not optimal, and the covariance
/// needs the form valid for any gain, `P⁻ − K Pxzᵀ − Pxz Kᵀ + K S Kᵀ`: on
/// the linear model (Q = 0) it is the EKF's Joseph form with the same zero
/// gain row, so the two filters agree, and the frozen velocity's variance
/// does not shrink. (A sign error here once made P grow until its factor
/// failed.)
#[test]
fn a_frozen_component_is_the_kalman_filters_consider_update() {
    let (model, config, ys) = linear_problem(0.0);
    let sp = SigmaPoints::new(2, 1.0, 2.0, 0.0).unwrap();
    let mut ukf = Ukf::new(model.clone(), config.clone(), sp).unwrap();
    let mut ekf = Ekf::new(model, config).unwrap();
    ukf.set_frozen(&[false, true]).unwrap();
    ekf.set_frozen(&[false, true]).unwrap();
    let mut worst = (0.0f64, 0.0f64);
    for y in &ys[..100] {
        let v0 = ekf.covariance()[(1, 1)];
        ekf.step(&[], 0.1, y).unwrap();
        ukf.step(&[], 0.1, y).unwrap();
        // F leaves the velocity alone and Q = 0: frozen, its variance stays.
        assert!((ekf.covariance()[(1, 1)] - v0).abs() <= 1e-12 * v0);
        worst.0 = worst.0.max(max_abs_diff(ekf.state(), ukf.state()));
        worst.1 = worst
            .1
            .max(max_abs_diff_mat(ekf.covariance(), ukf.covariance()));
    }
    assert!(worst.0 < 1e-10 && worst.1 < 1e-10, "{worst:?}");
}

#[test]
fn predict_then_update_is_step_and_reuses_the_points() {
    let (model, config, ys) = linear_problem(0.5);
    let vdp = Rk4::new(VanDerPol);
    let vconfig = EkfConfig::new(
        vec![1.0, 0.0],
        diag(&[0.1, 0.1]),
        diag(&[1e-4, 1e-4]),
        diag(&[0.01]),
    )
    .with_theta(vec![1.5]);
    let sp = || SigmaPoints::new(2, 0.8, 2.0, 0.0).unwrap();
    let mut a = Ukf::new(vdp.clone(), vconfig.clone(), sp()).unwrap();
    let mut b = Ukf::new(vdp, vconfig, sp()).unwrap();
    for k in 0..200 {
        let y = [(k as f64 * 0.05).cos() * 2.0];
        a.step(&[], 0.05, &y).unwrap();
        b.predict(&[], 0.05).unwrap();
        b.update(&y).unwrap();
        assert_eq!(a.state(), b.state());
        assert_eq!(max_abs_diff_mat(a.covariance(), b.covariance()), 0.0);
    }
    // An update with no predict since the last one draws the points of the
    // current estimate: for the linear model it is then the KF's update.
    let mut ukf = Ukf::new(model.clone(), config.clone(), sp()).unwrap();
    let mut ekf = Ekf::new(model, config).unwrap();
    ukf.update(&ys[1]).unwrap();
    ekf.update(&ys[1]).unwrap();
    assert!(max_abs_diff(ukf.state(), ekf.state()) < 1e-12);
    assert!(max_abs_diff_mat(ukf.covariance(), ekf.covariance()) < 1e-12);
    // After a predict the update reuses the propagated points, which do
    // not carry Q: then S = H F P Fᵀ Hᵀ + R (closed form), not H P⁻ Hᵀ + R.
    let (f, h) = (model_f(), model_h());
    let mut ukf = Ukf::new(
        LinearModel::new(f.clone(), h.clone()).unwrap(),
        config_q(0.5),
        sp(),
    )
    .unwrap();
    ukf.predict(&[], 0.1).unwrap();
    ukf.update(&[0.1, 1.2]).unwrap();
    let p0 = config_q(0.5).p0;
    let fpf = &f * &p0 * f.transpose();
    let s = &h * &fpf * h.transpose() + &config_q(0.5).r;
    assert!(max_abs_diff_mat(ukf.last_innovation_covariance(), s.as_ref()) < 1e-12);
}

fn model_f() -> Mat<f64> {
    Mat::from_fn(2, 2, |i, j| [[1.0, 0.1], [0.0, 1.0]][i][j])
}

fn model_h() -> Mat<f64> {
    Mat::from_fn(2, 2, |i, j| [[1.0, 0.0], [0.3, 1.0]][i][j])
}

fn config_q(q_var: f64) -> EkfConfig<f64> {
    linear_problem(q_var).1
}

#[test]
fn dynamic_and_fixed_backends_agree() {
    let model = Rk4::new(VanDerPol);
    let config = EkfConfig::new(
        vec![1.0, 0.0],
        diag(&[0.2, 0.2]),
        diag(&[1e-4, 1e-4]),
        diag(&[0.01]),
    )
    .with_theta(vec![1.5]);
    let sp = || SigmaPoints::new(2, 0.5, 2.0, 1.0).unwrap();
    let mut dynamic = Ukf::new(model.clone(), config.clone(), sp()).unwrap();
    let mut fixed = SmallUkf::<f64, _, 2, 1>::new(model, config, sp()).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..2000 {
        let t = k as f64 * 0.01;
        let y = if k % 13 == 0 {
            [f64::NAN]
        } else {
            [2.0 * (t * 0.9).cos()]
        };
        let rd = dynamic.step(&[], 0.01, &y).unwrap();
        let rf = fixed.step(&[], 0.01, &y).unwrap();
        worst = worst
            .max(max_abs_diff(dynamic.state(), fixed.state()))
            .max(max_abs_diff_mat(dynamic.covariance(), fixed.covariance()))
            .max((rd.nis - rf.nis).abs());
    }
    println!("Dynamic vs Fixed: max difference {worst:.2e}");
    assert!(worst <= 1e-12, "{worst}");
    // A fixed filter of the wrong size is a typed error.
    let config = EkfConfig::new(
        vec![1.0, 0.0],
        diag(&[0.2, 0.2]),
        diag(&[1e-4, 1e-4]),
        diag(&[0.01]),
    )
    .with_theta(vec![1.5]);
    assert!(matches!(
        SmallUkf::<f64, _, 3, 1>::new(
            Rk4::new(VanDerPol),
            config,
            SigmaPoints::new(3, 1.0, 2.0, 0.0).unwrap()
        ),
        Err(KalmanError::DimensionMismatch { .. })
    ));
}

/// A scalar model that can be told to misbehave: `f` returns NaN at
/// `x > nan_above`, and collapses every point to 0 (a singular prior
/// covariance with Q = 0) when `collapse` is set.
#[derive(Clone, Copy)]
struct Fragile {
    nan_above: f64,
    collapse: bool,
}

impl Process<f64> for Fragile {
    fn dims(&self) -> Dims {
        Dims::states(2)
    }
    fn predict(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
        if self.collapse {
            o.fill(0.0);
            return Ok(());
        }
        o[0] = if x[0] > self.nan_above {
            f64::NAN
        } else {
            x[0] + x[1]
        };
        o[1] = x[1];
        Ok(())
    }
}

impl Measurement<f64> for Fragile {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = x[0];
        Ok(())
    }
}

fn fragile(model: Fragile, q: f64) -> Ukf<f64, Fragile> {
    let config = EkfConfig::new(
        vec![0.0, 0.1],
        diag(&[1.0, 1.0]),
        diag(&[q, q]),
        diag(&[0.1]),
    );
    Ukf::new(model, config, SigmaPoints::new(2, 1.0, 2.0, 0.0).unwrap()).unwrap()
}

/// Everything observable of a filter, to check that a failed call changed nothing.
fn snapshot(f: &Ukf<f64, Fragile>) -> (Vec<f64>, Vec<f64>, u64) {
    let p = f.covariance();
    let pv = (0..2)
        .flat_map(|j| (0..2).map(move |i| p[(i, j)]))
        .collect();
    (f.state().to_vec(), pv, f.steps())
}

#[test]
fn bad_data_gives_typed_errors_and_changes_nothing() {
    // NaN model output: the points reach x > 2 (x₀ ± √2 · 1 ≈ ±1.41, then drift).
    let mut f = fragile(
        Fragile {
            nan_above: 1.0,
            collapse: false,
        },
        1e-3,
    );
    let before = snapshot(&f);
    let err = f.step(&[], 1.0, &[0.0]).unwrap_err();
    assert!(
        matches!(err, KalmanError::NonFinite { index: 0, .. }),
        "{err}"
    );
    assert_eq!(snapshot(&f), before);
    let err = f.predict(&[], 1.0).unwrap_err();
    assert!(matches!(err, KalmanError::NonFinite { .. }), "{err}");
    assert_eq!(snapshot(&f), before);

    // A singular prior (every point mapped to 0, Q = 0): the next draw fails.
    let mut f = fragile(
        Fragile {
            nan_above: f64::INFINITY,
            collapse: true,
        },
        0.0,
    );
    f.predict(&[], 1.0).unwrap();
    let before = snapshot(&f);
    let err = f.predict(&[], 1.0).unwrap_err();
    assert!(
        matches!(err, KalmanError::NotPositiveDefinite { step: 1, .. }),
        "{err}"
    );
    assert_eq!(snapshot(&f), before);
    // The update of that singular prior: S = R > 0 works, P stays 0.
    // A non-PD P₀ is refused when built.
    let config = EkfConfig::new(
        vec![0.0, 0.1],
        diag(&[1.0, 0.0]),
        diag(&[0.0, 0.0]),
        diag(&[0.1]),
    );
    let sp = SigmaPoints::new(2, 1.0, 2.0, 0.0).unwrap();
    let built = Ukf::new(
        Fragile {
            nan_above: 1.0,
            collapse: false,
        },
        config,
        sp.clone(),
    );
    assert!(matches!(
        built,
        Err(KalmanError::InvalidConfig { field: "p0", .. })
    ));

    // Wrong dimensions.
    let mut f = fragile(
        Fragile {
            nan_above: f64::INFINITY,
            collapse: false,
        },
        1e-3,
    );
    let before = snapshot(&f);
    for err in [
        f.step(&[], 1.0, &[0.0, 1.0]).unwrap_err(),
        f.step(&[1.0], 1.0, &[0.0]).unwrap_err(),
        f.step_masked(&[], 1.0, &[0.0], Some(&[true, false]))
            .unwrap_err(),
        f.update(&[]).unwrap_err(),
    ] {
        assert!(
            matches!(err, KalmanError::DimensionMismatch { .. }),
            "{err}"
        );
    }
    assert_eq!(snapshot(&f), before);
    assert!(matches!(
        f.step(&[], f64::NAN, &[0.0]).unwrap_err(),
        KalmanError::NonFinite { what: "dt", .. }
    ));
    assert_eq!(snapshot(&f), before);
    let config = EkfConfig::new(
        vec![0.0, 0.1],
        diag(&[1.0, 1.0]),
        diag(&[0.0, 0.0]),
        diag(&[0.1]),
    );
    let wrong_n = SigmaPoints::new(3, 1.0, 2.0, 0.0).unwrap();
    assert!(matches!(
        Ukf::new(
            Fragile {
                nan_above: 1.0,
                collapse: false
            },
            config.clone(),
            wrong_n
        ),
        Err(KalmanError::DimensionMismatch {
            what: "sigma points n",
            ..
        })
    ));
    let adaptive = config.with_noise_adaptation(kalman::NoiseAdaptation::AdaptiveQ { alpha: 0.9 });
    assert!(matches!(
        Ukf::new(
            Fragile {
                nan_above: 1.0,
                collapse: false
            },
            adaptive,
            sp
        ),
        Err(KalmanError::InvalidConfig {
            field: "noise_adaptation",
            ..
        })
    ));
}

/// Runs an estimator over the problem; the final stiffness error (relative)
/// and the time after which it stays within 2 %.
fn run(est: &mut dyn ParameterEstimator<f64>, p: &common::MsdProblem) -> (f64, Option<f64>) {
    let mut settled_since: Option<f64> = None;
    for (k, y) in p.traj.measurements.iter().enumerate() {
        est.step(&common::msd_force(k + 1, p.dt), p.dt, y).unwrap();
        let err = (est.params()[0] - p.theta_true[0]).abs() / p.theta_true[0];
        let t = (k + 1) as f64 * p.dt;
        if err <= 0.02 {
            settled_since.get_or_insert(t);
        } else {
            settled_since = None;
        }
    }
    (
        (est.params()[0] - common::MSD_K).abs() / common::MSD_K,
        settled_since,
    )
}

#[test]
fn dual_and_joint_ukf_recover_the_stiffness() {
    // Seeds 3 (dual_joint.rs) and 7 (allocations.rs) are the EKFs'.
    for seed in [11, 12] {
        let p = common::msd_problem(60.0, seed);
        let sp = |n| SigmaPoints::new(n, 1.0, 2.0, 0.0).unwrap();
        let mut dual = DualUkf::new(
            common::msd_model(),
            common::msd_dual_config(&p),
            sp(2),
            sp(2),
        )
        .unwrap();
        let mut joint =
            JointUkf::new(common::msd_model(), common::msd_joint_config(&p), sp(4)).unwrap();
        for (name, est) in [
            ("dual UKF", &mut dual as &mut dyn ParameterEstimator<f64>),
            ("joint UKF", &mut joint),
        ] {
            let (err, settled) = run(est, &p);
            println!(
                "seed {seed}, {name}: k = {:.3} N/m ({:.2} % off), c = {:.4}, within 2 % from t = {}",
                est.params()[0],
                100.0 * err,
                est.params()[1],
                settled.map_or("never".into(), |t| format!("{t:.2} s")),
            );
            assert!(err < 0.02, "seed {seed}, {name}: {:.2} % off", 100.0 * err);
            assert!(
                settled.is_some(),
                "seed {seed}, {name} never settled within 2 %"
            );
        }
    }
}
