//! The profile estimator model (`estimator::profile_model`): its analytic
//! Jacobians (∂f/∂x, ∂f/∂θ, ∂h/∂x, ∂h/∂θ of the RK4 map) against central
//! differences over random states, Δr knots, nuisance parameters, kink
//! smoothing, alignment models and centring; the model against the linear
//! [`ConicityModel`] where the two must agree (a cone, no contact-angle
//! force, nominal vehicle); and the smoothed Δr against a numerical
//! convolution of the piecewise-linear function with a Gaussian.

use kalman::discretize::{ContinuousProcess, Rk4};
use kalman::faer::Mat;
use kalman::numeric::{self, FdScratch};
use kalman::{
    Dims, JacobianComparison, Measurement, MeasurementJacobian, MeasurementParamJacobian, Process,
    ProcessJacobian, ProcessParamJacobian, Tolerance,
};
use models_rail::estimator::profile_model::{
    KnotGrid, Nuisance, ProfileConicityModel, ProfileLayout,
};
use models_rail::estimator::{AlignmentModel, ConicityModel};
use models_rail::vehicle::VehicleParams;
use proptest::prelude::*;

const ALL_NUISANCE: [Nuisance; 14] = [
    Nuisance::CreepScale,
    Nuisance::ContactAngleRatio,
    Nuisance::PrimaryLongitudinalStiffness,
    Nuisance::PrimaryLateralStiffness,
    Nuisance::YawDamper,
    Nuisance::PrimaryLongitudinalDamping,
    Nuisance::PrimaryLateralDamping,
    Nuisance::SecondaryLateralStiffness,
    Nuisance::SecondaryLateralDamping,
    Nuisance::WheelsetInverseMass,
    Nuisance::WheelsetInverseYawInertia,
    Nuisance::BogieInverseMass,
    Nuisance::BogieInverseYawInertia,
    Nuisance::CarbodyInverseMass,
];

fn alignment(which: usize) -> AlignmentModel {
    match which {
        0 => AlignmentModel::Ignored,
        1 => AlignmentModel::Input,
        _ => AlignmentModel::RecordedWithError {
            tau_s: 0.01,
            sigma_m: 1.3e-4,
        },
    }
}

/// A random state of realistic size (mm, mrad and their rates; κ, φ;
/// record errors; centring states).
fn state(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0..1.0f64, n).prop_map(|v| {
        v.iter()
            .enumerate()
            .map(|(i, r)| match i {
                1 | 5 => r * 6e-3,          // wheelset displacements: ±6 mm
                14 => r * 1e-3,             // κ
                15 => r * 0.1,              // φ
                i if i >= 16 => r * 5e-4,   // record errors, centring states
                i if i % 2 == 0 => r * 0.1, // rates
                _ => r * 1e-2,
            })
            .collect()
    })
}

fn tol() -> Tolerance {
    Tolerance {
        abs: 1e-9,
        rel: 1e-6,
    }
}

/// All four Jacobians of the RK4 map against central differences. The step
/// is the checker's ε^⅓ relative step, extrapolated twice (Richardson over
/// h, h/2, h/4: truncation O(h⁶)): where a kink of Δr is rounded over
/// 0.15 mm, the higher derivatives in y are large enough that a plain
/// central difference at 6 µm is off by about 1e-6, and a smaller step does
/// not help, because the RK4 stages carry intermediate values of order 10
/// whose rounding then dominates.
/// The model is linear in each parameter separately (the knots, and the
/// scale factors, which multiply them), so a central difference in θ is
/// exact but for rounding, and θ takes a large relative step of 1e-3.
fn check(
    model: &Rk4<f64, ProfileConicityModel>,
    x: &[f64],
    theta: &[f64],
    u: &[f64],
    dt: f64,
) -> Vec<JacobianComparison> {
    let Dims {
        states: n,
        params: p,
        ..
    } = model.dims();
    let m = model.measurement_dim();
    let default = numeric::default_relative_step::<f64>();
    let step_x = |j: usize| default * x[j].abs().max(1.0);
    let mut out = Vec::new();
    // ∂f/∂x and ∂h/∂x by hand (per-state steps).
    let (mut fa, mut fn_) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n));
    let (mut ha, mut hn) = (Mat::<f64>::zeros(m, n), Mat::<f64>::zeros(m, n));
    model.df_dx(x, theta, u, dt, fa.as_mut()).unwrap();
    model.dh_dx(x, theta, ha.as_mut()).unwrap();
    // Central differences of the map and the sensors in x_j at step h.
    let central = |j: usize, h: f64| -> (Vec<f64>, Vec<f64>) {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        model.predict(&xp, theta, u, dt, &mut fp).unwrap();
        model.predict(&xm, theta, u, dt, &mut fm).unwrap();
        let (mut yp, mut ym) = (vec![0.0; m], vec![0.0; m]);
        model.measure(&xp, theta, &mut yp).unwrap();
        model.measure(&xm, theta, &mut ym).unwrap();
        let h2 = (xp[j] - xm[j]) / 2.0;
        (
            (0..n).map(|i| (fp[i] - fm[i]) / (2.0 * h2)).collect(),
            (0..m).map(|i| (yp[i] - ym[i]) / (2.0 * h2)).collect(),
        )
    };
    for j in 0..n {
        let h = step_x(j);
        let (f1, y1) = central(j, h);
        let (f2, y2) = central(j, 0.5 * h);
        let (f4, y4) = central(j, 0.25 * h);
        let extrapolate = |d1: f64, d2: f64, d4: f64| {
            let (r1, r2) = ((4.0 * d2 - d1) / 3.0, (4.0 * d4 - d2) / 3.0);
            (16.0 * r2 - r1) / 15.0
        };
        for i in 0..n {
            fn_[(i, j)] = extrapolate(f1[i], f2[i], f4[i]);
        }
        for i in 0..m {
            hn[(i, j)] = extrapolate(y1[i], y2[i], y4[i]);
        }
    }
    out.push(JacobianComparison::compare(
        "df/dx",
        fa.as_ref(),
        fn_.as_ref(),
        tol(),
    ));
    out.push(JacobianComparison::compare(
        "dh/dx",
        ha.as_ref(),
        hn.as_ref(),
        tol(),
    ));
    let mut scratch = FdScratch::new(n.max(p), n.max(m));
    let (mut a, mut f) = (Mat::<f64>::zeros(n, p), Mat::<f64>::zeros(n, p));
    model.df_dtheta(x, theta, u, dt, a.as_mut()).unwrap();
    numeric::process_param_jacobian(model, x, theta, u, dt, 1e-3, &mut scratch, f.as_mut())
        .unwrap();
    out.push(JacobianComparison::compare(
        "df/dtheta",
        a.as_ref(),
        f.as_ref(),
        tol(),
    ));
    let (mut a, mut f) = (Mat::<f64>::zeros(m, p), Mat::<f64>::zeros(m, p));
    model.dh_dtheta(x, theta, a.as_mut()).unwrap();
    numeric::measurement_param_jacobian(model, x, theta, 1e-3, &mut scratch, f.as_mut()).unwrap();
    out.push(JacobianComparison::compare(
        "dh/dtheta",
        a.as_ref(),
        f.as_ref(),
        tol(),
    ));
    out
}

fn model(
    which: usize,
    smoothing_mm: f64,
    centring: usize,
    nuisance: &[Nuisance],
) -> ProfileConicityModel {
    model_with_bias(which, smoothing_mm, centring, false, nuisance)
}

/// [`model`], with the four sensor-bias states before the centring states
/// when `bias`.
fn model_with_bias(
    which: usize,
    smoothing_mm: f64,
    centring: usize,
    bias: bool,
    nuisance: &[Nuisance],
) -> ProfileConicityModel {
    let p = VehicleParams::design_default().unwrap();
    let layout = ProfileLayout::new(KnotGrid::uniform(8.0, 0.5).unwrap(), nuisance.to_vec())
        .unwrap()
        .with_free_centre_knot()
        .with_smoothing(smoothing_mm)
        .unwrap();
    let mut m = ProfileConicityModel::new(&p, 250.0 / 3.6, alignment(which), layout).unwrap();
    if bias {
        m = m.with_bias_states().unwrap();
    }
    match centring {
        0 => m,
        1 => m.with_centring_rows(),
        _ => m.with_centring_states(1.0).unwrap(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Knots: a cone plus random deviations (jumps of up to 2 mm between
    /// neighbouring knots); nuisance parameters within ±30 % of nominal.
    #[test]
    fn jacobians_match_central_differences(
        x in state(24),
        lambda in 0.05..0.4f64,
        dev in prop::collection::vec(-1.0..1.0f64, 66),
        scales in prop::collection::vec(0.7..1.3f64, 14),
        angle in 0.0..0.15f64,
        u in prop::collection::vec(-5e-3..5e-3f64, 2),
        which in 0usize..3,
        smoothing in prop::sample::select(vec![0.0, 0.15, 0.25]),
        centring in 0usize..3,
        bias in any::<bool>(),
    ) {
        let m = model_with_bias(which, smoothing, centring, bias, &ALL_NUISANCE);
        let n = m.state_dim();
        let mut theta = m.nominal_theta(lambda);
        for (t, d) in theta.iter_mut().zip(&dev) {
            *t += d;
        }
        let layout = m.layout().clone();
        for (k, nu) in ALL_NUISANCE.iter().enumerate() {
            let j = layout.nuisance_param(*nu).unwrap();
            theta[j] = if *nu == Nuisance::ContactAngleRatio { angle } else { scales[k] };
        }
        // Without smoothing Δr has kinks at the knots, where the map is not
        // differentiable: keep each wheelset's displacement relative to its
        // rails, and where the RK4 stages take it in one step, away from the
        // knots (a step of 0.1 ms, in which |ẏ| ≤ 0.1 m/s moves it by at
        // most 10 µm, and large accelerations by a few µm more).
        let dt = if smoothing == 0.0 { 1e-4 } else { 1e-3 };
        if smoothing == 0.0 {
            for (i, (yw, e)) in [(1, 16), (5, 17)].into_iter().enumerate() {
                let rel_mm = 1e3 * (x[yw] - match which {
                    0 => 0.0,
                    1 => u[i],
                    _ => u[i] + x[e],
                });
                let to_knot = (rel_mm / 0.5 - (rel_mm / 0.5).round()).abs() * 0.5;
                prop_assume!(to_knot > 0.03);
            }
        }
        // The measurement uses the alignment of the last prediction.
        m.set_measurement_alignment([u[0], u[1]]);
        for c in check(&Rk4::new(m), &x[..n], &theta, &u, dt) {
            prop_assert!(c.passed(), "alignment {which}, smoothing {smoothing}, centring {centring}, bias {bias}: {c:?}");
        }
    }
}

/// A cone Δr = 2λy with no contact-angle force is the linear model: the
/// same derivative and the same sensors, for every alignment model.
#[test]
fn a_cone_without_contact_angle_force_is_the_linear_model() {
    let p = VehicleParams::design_default().unwrap();
    for which in 0..3 {
        let linear = ConicityModel::new(&p, 250.0 / 3.6, alignment(which)).unwrap();
        let profile = model(
            which,
            0.0,
            0,
            &[Nuisance::CreepScale, Nuisance::ContactAngleRatio],
        );
        assert_cone_is_linear(&linear, &profile, &format!("alignment {which}"));
    }
}

/// The model rebuilt for another speed (`at_speed`, as the estimator does
/// when the recording's speed changes) is the linear model built directly
/// at that speed, with the record error's correlation time scaled as a
/// fixed correlation length (0.01 s at 250 km/h); and it is not the model
/// at the old speed.
#[test]
fn the_model_at_another_speed_is_the_linear_model_built_at_that_speed() {
    let p = VehicleParams::design_default().unwrap();
    let v0 = 250.0 / 3.6;
    for which in 0..3 {
        let at_v0 = model(
            which,
            0.0,
            0,
            &[Nuisance::CreepScale, Nuisance::ContactAngleRatio],
        );
        for kmh in [120.0, 160.0, 249.0] {
            let v = kmh / 3.6;
            let alignment_at_v = match alignment(which) {
                AlignmentModel::RecordedWithError { tau_s, sigma_m } => {
                    AlignmentModel::RecordedWithError {
                        tau_s: tau_s * v0 / v,
                        sigma_m,
                    }
                }
                other => other,
            };
            let linear = ConicityModel::new(&p, v, alignment_at_v).unwrap();
            let profile = at_v0.at_speed(v).unwrap();
            assert_eq!(profile.speed_mps(), v);
            let what = format!("alignment {which}, {kmh} km/h");
            assert_cone_is_linear(&linear, &profile, &what);
            let old = ConicityModel::new(&p, v0, alignment(which)).unwrap();
            assert!(
                cone_vs_linear(&old, &profile, &what).is_err(),
                "{what}: the model did not change with the speed"
            );
        }
    }
    let m = model(2, 0.0, 2, &[]);
    assert!(m.at_speed(-1.0).is_err() && m.at_speed(f64::NAN).is_err());
    assert_eq!(m.at_speed(30.0).unwrap().state_dim(), m.state_dim());
}

/// The sensor-bias states add to their own sensor and to nothing else: at
/// the same physical state, the model with bias states b reads the model
/// without them plus b, sensor by sensor; its physical derivative is the
/// same and the biases are constant; both Jacobians have a unit entry in
/// the sensor's row and nothing else in the bias columns. `at_speed` keeps
/// them where they were, and they cannot be added twice or after the
/// centring states.
#[test]
fn bias_states_add_to_their_sensor_and_nothing_else() {
    use kalman::discretize::ContinuousJacobian;
    for which in 0..3 {
        let plain = model(which, 0.15, 2, &ALL_NUISANCE);
        let biased = model_with_bias(which, 0.15, 2, true, &ALL_NUISANCE);
        let (n0, n) = (plain.state_dim(), biased.state_dim());
        assert_eq!(n, n0 + 4);
        let first = biased.bias_index(0).unwrap();
        assert_eq!(
            first,
            n0 - 2,
            "after the record errors, before the centring states"
        );
        assert_eq!(biased.bias_index(4), None);
        let theta = plain.nominal_theta(0.2);
        let mut x0 = vec![0.0; n0];
        for (i, v) in x0.iter_mut().enumerate() {
            *v = 1e-3 * ((i as f64) * 0.9 + 0.3).sin();
        }
        let b = [0.05, -0.07, 2e-4, 0.03];
        // The biased state: the plain one with b inserted before the centring states.
        let mut x = x0[..first].to_vec();
        x.extend_from_slice(&b);
        x.extend_from_slice(&x0[first..]);
        let u = [4e-4, -2e-4];
        let (mut d0, mut d) = (vec![0.0; n0], vec![0.0; n]);
        plain.derivative(&x0, &theta, &u, &mut d0).unwrap();
        biased.derivative(&x, &theta, &u, &mut d).unwrap();
        let (mut y0, mut y) = (vec![0.0; 6], vec![0.0; 6]);
        plain.set_measurement_alignment(u);
        biased.set_measurement_alignment(u);
        plain.measure(&x0, &theta, &mut y0).unwrap();
        biased.measure(&x, &theta, &mut y).unwrap();
        for r in 0..4 {
            let want = y0[r] + b[r];
            assert!(
                (y[r] - want).abs() <= 1e-12 * want.abs().max(1.0),
                "alignment {which}, sensor {r}: {} vs {want}",
                y[r]
            );
        }
        assert_eq!(y[4..], y0[4..], "the centring rows");
        for i in 0..first {
            assert_eq!(d[i].to_bits(), d0[i].to_bits(), "state {i}");
        }
        assert_eq!(&d[first..first + 4], &[0.0; 4]);
        assert_eq!(d[first + 4..], d0[first..]);
        let mut h = Mat::<f64>::zeros(6, n);
        biased.dh_dx(&x, &theta, h.as_mut()).unwrap();
        let mut a = Mat::<f64>::zeros(n, n);
        biased.dfc_dx(&x, &theta, &u, a.as_mut()).unwrap();
        for k in 0..4 {
            for r in 0..6 {
                assert_eq!(
                    h[(r, first + k)],
                    if r == k { 1.0 } else { 0.0 },
                    "H[{r}, bias {k}]"
                );
            }
            for i in 0..n {
                assert_eq!(a[(i, first + k)], 0.0, "A[{i}, bias {k}]");
                assert_eq!(a[(first + k, i)], 0.0, "A[bias {k}, {i}]");
            }
        }
        let slower = biased.at_speed(30.0).unwrap();
        assert_eq!((slower.state_dim(), slower.bias_index(0)), (n, Some(first)));
        assert!(biased.clone().with_bias_states().is_err());
        assert!(
            plain.clone().with_bias_states().is_err(),
            "after the centring states"
        );
    }
}

fn assert_cone_is_linear(linear: &ConicityModel, profile: &ProfileConicityModel, what: &str) {
    if let Err(e) = cone_vs_linear(linear, profile, what) {
        panic!("{e}");
    }
}

/// The first disagreement of the two models' derivative and sensors at a
/// cone (λ 0.178 and 0.23) without contact-angle force, if any.
fn cone_vs_linear(
    linear: &ConicityModel,
    profile: &ProfileConicityModel,
    what: &str,
) -> Result<(), String> {
    let n = linear.state_dim();
    let (l1, l2) = (0.178, 0.23);
    let mut theta = profile.nominal_theta(l1);
    let layout = profile.layout().clone();
    let g = layout.grid();
    for k in 0..g.len() {
        theta[layout.knot_param(1, k).unwrap()] = 2.0 * l2 * g.y_mm(k);
    }
    theta[layout.nuisance_param(Nuisance::ContactAngleRatio).unwrap()] = 0.0;
    let mut x = vec![0.0; n];
    for (i, v) in x.iter_mut().enumerate() {
        *v = 1e-3 * ((i as f64) * 0.7).sin();
    }
    x[1] = 2.3e-3;
    x[5] = -3.1e-3;
    let u = [4e-4, -2e-4];
    let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
    linear.derivative(&x, &[l1, l2], &u, &mut d1).unwrap();
    profile.derivative(&x, &theta, &u, &mut d2).unwrap();
    for i in 0..n {
        if (d1[i] - d2[i]).abs() > 1e-9 * d1[i].abs().max(1e-3) {
            return Err(format!("{what}, state {i}: {} vs {}", d1[i], d2[i]));
        }
    }
    let (mut y1, mut y2) = ([0.0; 4], [0.0; 4]);
    linear.measure(&x, &[l1, l2], &mut y1).unwrap();
    profile.set_measurement_alignment(u);
    profile.measure(&x, &theta, &mut y2).unwrap();
    for r in 0..4 {
        if (y1[r] - y2[r]).abs() > 1e-9 * y1[r].abs().max(1e-3) {
            return Err(format!("{what}, sensor {r}: {} vs {}", y1[r], y2[r]));
        }
    }
    Ok(())
}

/// The smoothed Δr is the piecewise-linear one convolved with N(0, σ²):
/// compared with a midpoint-rule convolution over ±8σ, and its slope with a
/// central difference of it.
#[test]
fn smoothing_is_the_gaussian_convolution() {
    let sigma = 0.15;
    let m = model(1, sigma, 0, &[]);
    let plain = model(1, 0.0, 0, &[]);
    // A function with a jump and kinks: S1002-like.
    let mut theta = m.nominal_theta(0.2);
    let layout = m.layout().clone();
    let g = layout.grid();
    for i in 0..2 {
        for k in 0..g.len() {
            let y = g.y_mm(k);
            let v = 0.15 * y
                + if y > 0.2 {
                    0.45
                } else if y < -0.2 {
                    -0.45
                } else {
                    0.0
                }
                + if y.abs() > 5.0 {
                    3.0 * (y.abs() - 5.0) * y.signum()
                } else {
                    0.0
                };
            theta[layout.knot_param(i, k).unwrap()] = v;
        }
    }
    // Δr through the model: the yaw-rate derivative's creep-moment term,
    // with every other state zero, is −gain·Δr(y_w).
    let delta_r = |model: &ProfileConicityModel, y_mm: f64| -> f64 {
        let mut x = vec![0.0; model.state_dim()];
        x[1] = y_mm * 1e-3;
        let mut d = vec![0.0; x.len()];
        model.derivative(&x, &theta, &[0.0, 0.0], &mut d).unwrap();
        // A at these states contributes only through y_w (K_y etc.): take
        // the same with a cone of zero Δr to remove it.
        let mut zero = theta.clone();
        for i in 0..2 {
            for k in 0..g.len() {
                zero[layout.knot_param(i, k).unwrap()] = 0.0;
            }
        }
        let mut d0 = vec![0.0; x.len()];
        model.derivative(&x, &zero, &[0.0, 0.0], &mut d0).unwrap();
        d[2] - d0[2]
    };
    let scale = delta_r(&plain, 1.0) / (0.15 + 0.45); // −gain per mm, from a point on a straight piece
    for y in [
        -6.3, -5.1, -2.0, -0.3, -0.2, -0.1, 0.0, 0.05, 0.2, 0.27, 1.0, 4.9, 5.05, 6.2,
    ] {
        let got = delta_r(&m, y) / scale;
        let steps = 4000;
        let h = 16.0 * sigma / steps as f64;
        let want: f64 = (0..steps)
            .map(|s| {
                let e = -8.0 * sigma + (s as f64 + 0.5) * h;
                let w = (-0.5 * (e / sigma).powi(2)).exp()
                    / (sigma * (2.0 * std::f64::consts::PI).sqrt());
                w * delta_r(&plain, y + e) / scale * h
            })
            .sum();
        assert!(
            (got - want).abs() < 1e-6,
            "y = {y} mm: smoothed {got}, convolution {want}"
        );
    }
}

/// The RK4 map and its Jacobians by the recursion of `kalman::discretize`
/// over every column of ∂f_c/∂θ, with dense faer products, from the
/// continuous model alone: the computation the discretisation's
/// active-column propagation must reproduce.
fn dense_rk4(
    m: &ProfileConicityModel,
    x: &[f64],
    theta: &[f64],
    u: &[f64],
    h: f64,
) -> (Vec<f64>, Mat<f64>, Mat<f64>) {
    use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian};
    let (n, p) = (x.len(), theta.len());
    let c = [0.0, 0.5, 0.5, 1.0];
    let w = [1.0, 2.0, 2.0, 1.0];
    let mut k = vec![vec![0.0; n]; 4];
    let mut xs = x.to_vec();
    let (mut j, mut g) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, p));
    let (mut sj, mut sg) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, p));
    for i in 0..4 {
        if i > 0 {
            for r in 0..n {
                xs[r] = x[r] + c[i] * h * k[i - 1][r];
            }
        }
        m.derivative(&xs, theta, u, &mut k[i]).unwrap();
        let mut a = Mat::<f64>::zeros(n, n);
        m.dfc_dx(&xs, theta, u, a.as_mut()).unwrap();
        let mut b = Mat::<f64>::zeros(n, p);
        m.dfc_dtheta(&xs, theta, u, b.as_mut()).unwrap();
        let (jn, gn) = if i == 0 {
            (a.clone(), b)
        } else {
            (&a + (c[i] * h) * (&a * &j), b + (c[i] * h) * (&a * &g))
        };
        sj += w[i] * &jn;
        sg += w[i] * &gn;
        (j, g) = (jn, gn);
    }
    let next = (0..n)
        .map(|r| x[r] + h / 6.0 * (k[0][r] + 2.0 * k[1][r] + 2.0 * k[2][r] + k[3][r]))
        .collect();
    let eye = Mat::<f64>::identity(n, n);
    (next, &eye + (h / 6.0) * sj, (h / 6.0) * sg)
}

/// `a` against `b` column by column, to `1e-12` of the column's largest
/// entry (a column that is zero in `b` must be exactly zero in `a`).
fn columns_agree(what: &str, a: &Mat<f64>, b: &Mat<f64>) -> std::result::Result<(), String> {
    for jj in 0..b.ncols() {
        let scale = (0..b.nrows()).fold(0.0f64, |s, i| s.max(b[(i, jj)].abs()));
        for i in 0..b.nrows() {
            let (x, y) = (a[(i, jj)], b[(i, jj)]);
            if (x - y).abs() > 1e-12 * scale || (scale == 0.0 && x != 0.0) {
                return Err(format!(
                    "{what} ({i}, {jj}): {x:e} against {y:e} (column max {scale:e})"
                ));
            }
        }
    }
    Ok(())
}

/// Every method of `used` equals that of `fresh` (a model just built, with
/// nothing cached) bit for bit at `(x, θ)`.
fn same_as_fresh(
    used: &ProfileConicityModel,
    fresh: &ProfileConicityModel,
    x: &[f64],
    theta: &[f64],
    u: &[f64],
) -> std::result::Result<(), String> {
    use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian};
    let (n, p, m) = (x.len(), theta.len(), used.measurement_dim());
    let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
    used.derivative(x, theta, u, &mut d1).unwrap();
    fresh.derivative(x, theta, u, &mut d2).unwrap();
    let (mut a1, mut a2) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n));
    used.dfc_dx(x, theta, u, a1.as_mut()).unwrap();
    fresh.dfc_dx(x, theta, u, a2.as_mut()).unwrap();
    let (mut b1, mut b2) = (Mat::<f64>::zeros(n, p), Mat::<f64>::zeros(n, p));
    used.dfc_dtheta(x, theta, u, b1.as_mut()).unwrap();
    fresh.dfc_dtheta(x, theta, u, b2.as_mut()).unwrap();
    let (mut y1, mut y2) = (vec![0.0; m], vec![0.0; m]);
    used.measure(x, theta, &mut y1).unwrap();
    fresh.measure(x, theta, &mut y2).unwrap();
    let (mut h1, mut h2) = (Mat::<f64>::zeros(m, n), Mat::<f64>::zeros(m, n));
    used.dh_dx(x, theta, h1.as_mut()).unwrap();
    fresh.dh_dx(x, theta, h2.as_mut()).unwrap();
    let (mut t1, mut t2) = (Mat::<f64>::zeros(m, p), Mat::<f64>::zeros(m, p));
    used.dh_dtheta(x, theta, t1.as_mut()).unwrap();
    fresh.dh_dtheta(x, theta, t2.as_mut()).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mbits = |a: &Mat<f64>| {
        (0..a.ncols())
            .flat_map(|j| (0..a.nrows()).map(move |i| a[(i, j)].to_bits()))
            .collect::<Vec<_>>()
    };
    for (what, same) in [
        ("derivative", bits(&d1) == bits(&d2)),
        ("dfc_dx", mbits(&a1) == mbits(&a2)),
        ("dfc_dtheta", mbits(&b1) == mbits(&b2)),
        ("measure", bits(&y1) == bits(&y2)),
        ("dh_dx", mbits(&h1) == mbits(&h2)),
        ("dh_dtheta", mbits(&t1) == mbits(&t2)),
    ] {
        if !same {
            return Err(format!("{what} differs from a fresh model's"));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// What the fixed-size filter asks of the discretised model (the fused
    /// `predict_with_jacobians`, which propagates only the columns of
    /// ∂f_c/∂θ that are non-zero at some stage) is the dense RK4
    /// recursion over all 80 columns: the map bit for bit, both Jacobians
    /// to 1e-12 of each column's largest entry, the other columns exactly
    /// zero; and the model's caches (A and H per scale factors, Δr per
    /// wheelset) change nothing: after a sequence of calls at two states
    /// and two θ, in every order, each method equals a fresh model's bit
    /// for bit.
    #[test]
    fn sparse_param_jacobian_is_the_dense_one(
        x1 in state(24),
        x2 in state(24),
        lambda in 0.05..0.4f64,
        dev in prop::collection::vec(-1.0..1.0f64, 66),
        scales in prop::collection::vec(0.7..1.3f64, 14),
        bump in prop::collection::vec(-0.3..0.3f64, 80),
        u in prop::collection::vec(-5e-3..5e-3f64, 2),
        which in 0usize..3,
        smoothing in prop::sample::select(vec![0.0, 0.15, 0.25]),
        centring in 0usize..3,
        dt in prop::sample::select(vec![1e-3, 4e-3]),
        bias in any::<bool>(),
    ) {
        let fresh = || model_with_bias(which, smoothing, centring, bias, &ALL_NUISANCE);
        let m = fresh();
        let n = m.state_dim();
        let mut theta = m.nominal_theta(lambda);
        for (t, d) in theta.iter_mut().zip(&dev) {
            *t += d;
        }
        let layout = m.layout().clone();
        for (k, nu) in ALL_NUISANCE.iter().enumerate() {
            let j = layout.nuisance_param(*nu).unwrap();
            theta[j] = if *nu == Nuisance::ContactAngleRatio { 0.083 * scales[k] } else { scales[k] };
        }
        // A second θ: every knot and scale moved a little.
        let theta2: Vec<f64> = theta.iter().zip(&bump).map(|(t, b)| t * (1.0 + 0.1 * b) + 0.01 * b).collect();
        let (x1, x2) = (&x1[..n], &x2[..n]);
        m.set_measurement_alignment([u[0], u[1]]);
        let rk = Rk4::new(m);
        for (x, th) in [(x1, &theta), (x1, &theta2), (x2, &theta), (x1, &theta), (x2, &theta2)] {
            let reference = fresh();
            reference.set_measurement_alignment([u[0], u[1]]);
            let (next_ref, fx_ref, ft_ref) = dense_rk4(&reference, x, th, &u, dt);
            let (mut next, mut fx, mut ft) = (vec![0.0; n], Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, 80));
            rk.predict_with_jacobians(x, th, &u, dt, &mut next, fx.as_mut(), ft.as_mut()).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&next), bits(&next_ref), "the map");
            columns_agree("df/dx", &fx, &fx_ref).map_err(TestCaseError::fail)?;
            columns_agree("df/dtheta", &ft, &ft_ref).map_err(TestCaseError::fail)?;
            same_as_fresh(rk.inner(), &fresh(), x, th, &u).map_err(TestCaseError::fail)?;
        }
    }
}
