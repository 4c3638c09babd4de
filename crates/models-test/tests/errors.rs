//! Bad input and numerical failure give typed errors that say what and
//! where, and leave the filter exactly as it was; missing measurement
//! components are left out of the update.

mod common;

use kalman::faer::MatMut;
use kalman::{
    Dims, DualEkf, Ekf, EkfConfig, KalmanError, Measurement, MeasurementJacobian, Process,
    ProcessJacobian, Result, diag,
};
use models_test::ConstantVelocity;

fn cv_filter() -> Ekf<f64, ConstantVelocity> {
    let cv = ConstantVelocity::new(2).unwrap();
    Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 4],
            diag(&[1.0; 4]),
            cv.process_noise(0.1, 0.2),
            diag(&[0.1, 0.2]),
        ),
    )
    .unwrap()
}

#[test]
fn dimension_mismatches_name_both_sizes() {
    let mut ekf = cv_filter();
    let err = ekf.step(&[], 0.1, &[1.0, 2.0, 3.0]).unwrap_err();
    assert_eq!(
        err,
        KalmanError::DimensionMismatch {
            what: "measurement y",
            expected: 2,
            found: 3
        }
    );
    assert_eq!(
        err.to_string(),
        "dimension mismatch in measurement y: expected 2, found 3"
    );
    let err = ekf.step(&[1.0], 0.1, &[1.0, 2.0]).unwrap_err();
    assert!(matches!(
        err,
        KalmanError::DimensionMismatch {
            what: "input u",
            expected: 0,
            found: 1
        }
    ));
    let cv = ConstantVelocity::new(2).unwrap();
    let err = Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 3],
            diag(&[1.0; 4]),
            diag(&[0.0; 4]),
            diag(&[1.0; 2]),
        ),
    )
    .unwrap_err();
    assert!(matches!(
        err,
        KalmanError::DimensionMismatch {
            what: "x0",
            expected: 4,
            found: 3
        }
    ));
}

#[test]
fn invalid_configurations_are_rejected_at_construction() {
    let cv = ConstantVelocity::new(1).unwrap();
    let mk = |p0, q, r| Ekf::new(cv, EkfConfig::new(vec![0.0; 2], p0, q, r));
    let bad_r = mk(diag(&[1.0, 1.0]), diag(&[0.0, 0.0]), diag(&[0.0])).unwrap_err();
    assert!(
        matches!(bad_r, KalmanError::InvalidConfig { field: "r", .. }),
        "{bad_r}"
    );
    let mut asym = diag(&[1.0, 1.0]);
    asym[(0, 1)] = 0.5;
    let bad_p = mk(asym, diag(&[0.0, 0.0]), diag(&[1.0])).unwrap_err();
    assert!(
        matches!(bad_p, KalmanError::InvalidConfig { field: "p0", .. }),
        "{bad_p}"
    );
    let bad_q = mk(diag(&[1.0, 1.0]), diag(&[f64::NAN, 0.0]), diag(&[1.0])).unwrap_err();
    assert!(
        matches!(bad_q, KalmanError::InvalidConfig { field: "q", .. }),
        "{bad_q}"
    );
    let p = common::msd_problem(0.01, 1);
    let bad_alpha = DualEkf::new(
        common::msd_model(),
        common::msd_dual_config(&p)
            .with_noise_adaptation(kalman::NoiseAdaptation::AdaptiveQ { alpha: 1.0 }),
    )
    .unwrap_err();
    assert!(matches!(
        bad_alpha,
        KalmanError::InvalidConfig {
            field: "noise_adaptation.alpha",
            ..
        }
    ));
}

#[test]
fn non_finite_inputs_are_reported_and_change_nothing() {
    let mut ekf = cv_filter();
    ekf.step(&[], 0.1, &[1.0, 1.0]).unwrap();
    let before = ekf.checkpoint();
    let err = ekf.step(&[], f64::NAN, &[1.0, 1.0]).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NonFinite {
            what: "dt",
            index: 0
        }
    );
    assert_eq!(ekf.checkpoint(), before);
}

/// A model whose measurement goes NaN for x > 10, as a user bug would.
struct Fragile;
impl Process<f64> for Fragile {
    fn dims(&self) -> Dims {
        Dims::states(1)
    }
    fn predict(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
        o[0] = x[0] + 1.0;
        Ok(())
    }
}
impl ProcessJacobian<f64> for Fragile {
    fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
        f[(0, 0)] = 1.0;
        Ok(())
    }
}
impl Measurement<f64> for Fragile {
    fn measurement_dim(&self) -> usize {
        2
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = x[0];
        y[1] = if x[0] > 10.0 { f64::NAN } else { 2.0 * x[0] };
        Ok(())
    }
}
impl MeasurementJacobian<f64> for Fragile {
    fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
        h[(0, 0)] = 1.0;
        h[(1, 0)] = 2.0;
        Ok(())
    }
}

#[test]
fn a_non_finite_model_output_is_an_error_not_a_missing_value() {
    let config = EkfConfig::new(vec![9.5], diag(&[1.0]), diag(&[0.0]), diag(&[1.0, 1.0]));
    let mut ekf = Ekf::new(Fragile, config).unwrap();
    let before = ekf.checkpoint();
    let err = ekf.step(&[], 1.0, &[10.5, 21.0]).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NonFinite {
            what: "measurement model output h(x)",
            index: 1
        }
    );
    assert_eq!(ekf.checkpoint(), before);
}

#[test]
fn an_indefinite_innovation_covariance_names_step_and_component_and_changes_nothing() {
    let mut ekf = cv_filter();
    for _ in 0..3 {
        ekf.step(&[], 0.1, &[0.0, 0.0]).unwrap();
    }
    // A corrupted checkpoint: P with a large negative variance in the second
    // position, so S = H P Hᵀ + R fails at measurement component 1.
    let mut c = ekf.checkpoint();
    let n = c.p.nrows;
    c.p.data[n + 1] = -50.0;
    ekf.restore(&c).unwrap();
    let before = ekf.checkpoint();
    let err = ekf.step(&[], 0.1, &[0.0, 0.0]).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NotPositiveDefinite {
            what: "innovation covariance",
            step: 4,
            component: 1
        }
    );
    assert_eq!(
        err.to_string(),
        "innovation covariance is not positive definite at step 4 (pivot at component 1)"
    );
    assert_eq!(
        ekf.checkpoint(),
        before,
        "a failed step must leave the filter untouched"
    );
    // Without the offending component, the same step succeeds.
    let report = ekf.step(&[], 0.1, &[0.0, f64::NAN]).unwrap();
    assert_eq!(report.dof, 1);
}

#[test]
fn nan_and_infinite_components_are_missing_like_a_mask() {
    let mut with_nan = cv_filter();
    let mut with_inf = cv_filter();
    let mut with_mask = cv_filter();
    for k in 0..50 {
        let y = [0.1 * k as f64, -0.05 * k as f64];
        let r1 = with_nan.step(&[], 0.1, &[f64::NAN, y[1]]).unwrap();
        let r2 = with_inf.step(&[], 0.1, &[f64::INFINITY, y[1]]).unwrap();
        let r3 = with_mask
            .step_masked(&[], 0.1, &y, Some(&[false, true]))
            .unwrap();
        assert_eq!((r1.dof, r2.dof, r3.dof), (1, 1, 1));
        assert_eq!(r1.nis.to_bits(), r3.nis.to_bits());
        assert_eq!(r2.nis.to_bits(), r3.nis.to_bits());
    }
    assert_eq!(with_nan.checkpoint(), with_mask.checkpoint());
    assert_eq!(with_inf.checkpoint(), with_mask.checkpoint());
    assert!(with_nan.last_innovation()[0].is_nan());
    assert!(with_nan.last_innovation_covariance()[(0, 0)].is_nan());
    assert!(with_nan.last_innovation_covariance()[(1, 1)] > 0.0);
    // The first position was never measured: its variance grew without
    // bound (Q only), the second stayed bounded.
    let p = with_nan.covariance();
    assert!(p[(0, 0)] > 10.0 * p[(1, 1)]);
}

#[test]
fn bounds_are_honoured_by_the_dual_filter() {
    let p = common::msd_problem(1.0, 2);
    let bounds = kalman::Bounds::new(vec![30.0, 0.5], vec![35.0, 0.6]).unwrap();
    let mut dual = DualEkf::new(
        common::msd_model(),
        common::msd_dual_config(&p).with_bounds(bounds.clone()),
    )
    .unwrap();
    for (k, y) in p.traj.measurements.iter().enumerate() {
        dual.step(&common::msd_force(k + 1, p.dt), p.dt, y).unwrap();
        assert!(bounds.contains(dual.params()), "{:?}", dual.params());
    }
    // The truth (k = 40) is outside the box: the estimate sits on its edge.
    assert_eq!(dual.params()[0], 35.0);
}

#[test]
fn covariance_repair_rescues_an_indefinite_covariance_when_asked_and_only_then() {
    let cv = ConstantVelocity::new(2).unwrap();
    let base = EkfConfig::new(
        vec![0.0; 4],
        diag(&[1.0; 4]),
        cv.process_noise(0.1, 0.2),
        diag(&[0.1, 0.2]),
    );
    let repair = kalman::CovarianceRepair::EigenvalueFloor { min_variance: 1e-6 };
    let mut off = Ekf::new(cv, base.clone()).unwrap();
    let mut on = Ekf::new(cv, base.with_covariance_repair(repair)).unwrap();
    // A healthy filter is not touched by the policy: bit-identical runs.
    for k in 0..20 {
        let y = [0.1 * k as f64, 0.0];
        let a = off.step(&[], 0.1, &y).unwrap();
        let b = on.step(&[], 0.1, &y).unwrap();
        assert!(!b.covariance_repaired);
        assert_eq!(a.nis.to_bits(), b.nis.to_bits());
    }
    assert_eq!(off.checkpoint(), on.checkpoint());
    // Corrupt both with an indefinite covariance.
    let mut c = off.checkpoint();
    let n = c.p.nrows;
    c.p.data[n + 1] = -50.0;
    off.restore(&c).unwrap();
    on.restore(&c).unwrap();
    assert!(matches!(
        off.step(&[], 0.1, &[0.0, 0.0]),
        Err(KalmanError::NotPositiveDefinite { .. })
    ));
    let report = on.step(&[], 0.1, &[0.0, 0.0]).unwrap();
    assert!(report.covariance_repaired);
    // The repaired covariance is positive definite: its smallest pivot is
    // positive (checked by a Cholesky factorisation written out here).
    let p = on.covariance();
    let mut l = [[0.0f64; 4]; 4];
    for j in 0..4 {
        let mut d = p[(j, j)];
        d -= l[j][..j].iter().map(|v| v * v).sum::<f64>();
        assert!(d > 0.0, "pivot {j} = {d}");
        l[j][j] = d.sqrt();
        for i in j + 1..4 {
            let s = p[(i, j)]
                - l[i][..j]
                    .iter()
                    .zip(&l[j][..j])
                    .map(|(a, b)| a * b)
                    .sum::<f64>();
            l[i][j] = s / l[j][j];
        }
    }
    let bad = Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 4],
            diag(&[1.0; 4]),
            diag(&[0.0; 4]),
            diag(&[1.0; 2]),
        )
        .with_covariance_repair(kalman::CovarianceRepair::EigenvalueFloor { min_variance: -1.0 }),
    );
    assert!(matches!(
        bad,
        Err(KalmanError::InvalidConfig {
            field: "covariance_repair.min_variance",
            ..
        })
    ));
}

// ---------------------------------------------------------------------------
// The same guarantees for the dual and the joint filter (issue 7), on the
// mass–spring–damper with two sensors (position and spring force), so that
// errors can name a measurement component other than the first.

use kalman::discretize::Rk4;
use kalman::{
    CovarianceRepair, DualEkfCheckpoint, DualEkfConfig, EkfCheckpoint, JointEkf, JointEkfConfig,
    NisWindowConfig, StepReport,
};
use models_test::{MassSpringDamper, MsdSensors};

type Msd = Rk4<f64, MassSpringDamper<f64>>;

fn msd2() -> Msd {
    Rk4::new(MassSpringDamper::new(1.0, MsdSensors::PositionAndSpringForce).unwrap())
}

/// Inputs and noise-free measurements `[x, k x]` of the forced system at
/// k = 40 N/m, c = 0.8 N·s/m: these tests are about what the filters do
/// with their arguments, not about how well they estimate.
fn msd2_data(steps: usize) -> Vec<([f64; 1], [f64; 2])> {
    let model = msd2();
    let theta = [common::MSD_K, common::MSD_C];
    let mut x = [0.0, 0.0];
    (1..=steps)
        .map(|k| {
            let u = common::msd_force(k, 1e-3);
            let mut next = [0.0; 2];
            model.predict(&x, &theta, &u, 1e-3, &mut next).unwrap();
            x = next;
            (u, [x[0], theta[0] * x[0]])
        })
        .collect()
}

fn msd2_dual_config() -> DualEkfConfig<f64> {
    DualEkfConfig::new(
        vec![0.0, 0.0],
        diag(&[1e-4, 1e-4]),
        diag(&[1e-12, 1e-8]),
        diag(&[1e-6, 1e-4]),
        common::msd_theta0(),
        diag(&[100.0, 0.1]),
        diag(&[1e-6, 1e-10]),
    )
    .with_nis_window(NisWindowConfig::new(20))
}

fn msd2_joint_config() -> JointEkfConfig<f64> {
    JointEkfConfig::new(
        vec![0.0, 0.0],
        diag(&[1e-4, 1e-4]),
        diag(&[1e-12, 1e-8]),
        diag(&[1e-6, 1e-4]),
        common::msd_theta0(),
        diag(&[100.0, 0.1]),
        diag(&[1e-6, 1e-10]),
    )
    .with_nis_window(NisWindowConfig::new(20))
}

/// What the tests below need of a filter: a step, and its checkpoint as
/// JSON (serde_json with `float_roundtrip` writes every float exactly, so
/// equal text is bit-identical state, -0.0 and all).
trait Checkpointed {
    fn step_with(
        &mut self,
        u: &[f64],
        dt: f64,
        y: &[f64],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<f64>>;
    fn json(&self) -> String;
    fn restore_json(&mut self, text: &str) -> Result<()>;
    fn innovation(&self) -> Vec<f64>;
}

/// The three filters differ here only in their checkpoint type and where
/// the innovation lives.
macro_rules! checkpointed {
    ($filter:ty, $checkpoint:ty, |$f:ident| $innovation:expr) => {
        impl Checkpointed for $filter {
            fn step_with(
                &mut self,
                u: &[f64],
                dt: f64,
                y: &[f64],
                mask: Option<&[bool]>,
            ) -> Result<StepReport<f64>> {
                self.step_masked(u, dt, y, mask)
            }
            fn json(&self) -> String {
                serde_json::to_string(&self.checkpoint()).unwrap()
            }
            fn restore_json(&mut self, text: &str) -> Result<()> {
                let c: $checkpoint = serde_json::from_str(text).unwrap();
                self.restore(&c)
            }
            fn innovation(&self) -> Vec<f64> {
                let $f = self;
                $innovation.to_vec()
            }
        }
    };
}

checkpointed!(Ekf<f64, ConstantVelocity>, EkfCheckpoint<f64>, |f| f.last_innovation());
checkpointed!(DualEkf<f64, Msd>, DualEkfCheckpoint<f64>, |f| f.last_innovation());
checkpointed!(JointEkf<f64, Msd>, EkfCheckpoint<f64>, |f| f.augmented().last_innovation());

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Two step reports are the same to the bit: `Debug` writes each float in
/// shortest round-trip form (so equal text is equal bits), and unlike `==`
/// it counts the NaN of a window still filling as equal to itself.
fn same_report(a: &StepReport<f64>, b: &StepReport<f64>) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// `failed` has just refused a step and `twin` (same state, never given
/// that step) has not: their checkpoints are the same text, and the next
/// `steps` steps give bit-identical reports, innovations and checkpoints:
/// the failed step left nothing behind that a later step could see.
fn assert_failure_left_no_trace(
    failed: &mut dyn Checkpointed,
    twin: &mut dyn Checkpointed,
    data: &[([f64; 1], [f64; 2])],
    u_len: usize,
) {
    assert_eq!(
        failed.json(),
        twin.json(),
        "the failed step changed the filter"
    );
    for (k, (u, y)) in data.iter().enumerate() {
        let a = failed.step_with(&u[..u_len], 1e-3, y, None).unwrap();
        let b = twin.step_with(&u[..u_len], 1e-3, y, None).unwrap();
        assert!(
            same_report(&a, &b),
            "step {k} after the failure: {a:?} {b:?}"
        );
        assert_eq!(bits(&failed.innovation()), bits(&twin.innovation()));
        assert_eq!(failed.json(), twin.json(), "step {k} after the failure");
    }
}

/// After a step refused because of measurement component 1: the same step
/// without that component succeeds in `failed` and `twin` alike (the
/// failed step did not half-update the filter); then, with `sound` (a
/// checkpoint with a valid covariance) restored into both, which replaces
/// only what a checkpoint holds, they run on alike over `data`: nothing
/// else of the failed step is left either.
fn assert_masked_step_then_recovery<F: Checkpointed, C: serde::Serialize>(
    failed: &mut F,
    twin: &mut F,
    (u, y): (&[f64; 1], &[f64; 2]),
    sound: &C,
    data: &[([f64; 1], [f64; 2])],
) {
    let mask = Some(&[true, false][..]);
    let ok = failed.step_with(u, 1e-3, y, mask).unwrap();
    let ok_twin = twin.step_with(u, 1e-3, y, mask).unwrap();
    assert!(same_report(&ok, &ok_twin));
    let sound = serde_json::to_string(sound).unwrap();
    failed.restore_json(&sound).unwrap();
    twin.restore_json(&sound).unwrap();
    assert_failure_left_no_trace(failed, twin, data, 1);
}

/// Every argument of a step that can be wrong, with the error each gives;
/// after each, the filter's checkpoint is the same text as before.
fn check_step_arguments(f: &mut dyn Checkpointed, u_len: usize, m: usize) {
    let u = vec![0.1; u_len];
    let y = vec![0.0; m];
    let before = f.json();
    let mut expect = |u: &[f64], dt: f64, y: &[f64], mask: Option<&[bool]>, want: KalmanError| {
        let err = f.step_with(u, dt, y, mask).unwrap_err();
        assert_eq!(err, want);
        assert_eq!(f.json(), before, "{want} changed the filter");
    };
    let dim = |what, expected, found| KalmanError::DimensionMismatch {
        what,
        expected,
        found,
    };
    let non_finite = |what, index| KalmanError::NonFinite { what, index };
    expect(
        &u,
        1e-3,
        &vec![0.0; m + 1],
        None,
        dim("measurement y", m, m + 1),
    );
    expect(&u, 1e-3, &y[..m - 1], None, dim("measurement y", m, m - 1));
    expect(
        &vec![0.1; u_len + 1],
        1e-3,
        &y,
        None,
        dim("input u", u_len, u_len + 1),
    );
    expect(&u, 1e-3, &y, Some(&[true]), dim("measurement mask", m, 1));
    expect(&u, f64::NAN, &y, None, non_finite("dt", 0));
    expect(&u, f64::INFINITY, &y, None, non_finite("dt", 0));
    if u_len > 0 {
        let mut bad = u.clone();
        bad[u_len - 1] = f64::NAN;
        expect(&bad, 1e-3, &y, None, non_finite("input u", u_len - 1));
        bad[u_len - 1] = f64::NEG_INFINITY;
        expect(&bad, 1e-3, &y, None, non_finite("input u", u_len - 1));
    }
}

#[test]
fn every_step_argument_is_checked_by_every_filter_and_an_error_changes_nothing() {
    let mut ekf = cv_filter();
    ekf.step(&[], 0.1, &[0.1, 0.2]).unwrap();
    check_step_arguments(&mut ekf, 0, 2);
    let data = msd2_data(10);
    let mut dual = DualEkf::new(msd2(), msd2_dual_config()).unwrap();
    let mut joint = JointEkf::new(msd2(), msd2_joint_config()).unwrap();
    for (u, y) in &data {
        dual.step(u, 1e-3, y).unwrap();
        joint.step(u, 1e-3, y).unwrap();
    }
    check_step_arguments(&mut dual, 1, 2);
    check_step_arguments(&mut joint, 1, 2);
    // The setters check their lengths and values too.
    let before = (dual.json(), joint.json());
    let frozen = KalmanError::DimensionMismatch {
        what: "frozen parameters",
        expected: 2,
        found: 3,
    };
    assert_eq!(dual.set_frozen_params(&[true; 3]).unwrap_err(), frozen);
    assert_eq!(joint.set_frozen_params(&[true; 3]).unwrap_err(), frozen);
    assert_eq!((dual.json(), joint.json()), before);
    assert!(matches!(
        ekf.set_frozen(&[true; 3]),
        Err(KalmanError::DimensionMismatch { what: "frozen", .. })
    ));
    let cv = ConstantVelocity::new(2).unwrap();
    let mut with_theta = Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 4],
            diag(&[1.0; 4]),
            diag(&[0.0; 4]),
            diag(&[1.0; 2]),
        ),
    )
    .unwrap();
    assert!(matches!(
        with_theta.set_theta(&[1.0]),
        Err(KalmanError::DimensionMismatch { what: "theta", .. })
    ));
    // predict and update alone check what they take.
    let before = ekf.json();
    assert_eq!(
        ekf.predict(&[], f64::NAN).unwrap_err(),
        KalmanError::NonFinite {
            what: "dt",
            index: 0
        }
    );
    assert!(matches!(
        ekf.update(&[0.0; 3]),
        Err(KalmanError::DimensionMismatch {
            what: "measurement y",
            ..
        })
    ));
    assert_eq!(ekf.json(), before);
}

#[test]
fn the_dual_and_joint_configurations_name_the_bad_field() {
    let joint = |c: JointEkfConfig<f64>| JointEkf::new(msd2(), c).unwrap_err();
    let mut c = msd2_joint_config();
    c.theta0[0] = f64::NAN;
    // θ₀ is named as such, not as component 2 of the augmented state.
    assert_eq!(
        joint(c),
        KalmanError::NonFinite {
            what: "theta0",
            index: 0
        }
    );
    let mut c = msd2_joint_config();
    c.p_x0 = kalman::faer::Mat::zeros(2, 3);
    // A block with the wrong number of columns: an error, not a panic in
    // the block-diagonal copy.
    assert_eq!(
        joint(c),
        KalmanError::DimensionMismatch {
            what: "p_x0",
            expected: 2,
            found: 3
        }
    );
    let mut c = msd2_joint_config();
    c.q_theta[(1, 1)] = f64::INFINITY;
    assert!(matches!(
        joint(c),
        KalmanError::InvalidConfig {
            field: "q_theta",
            ..
        }
    ));
    let mut c = msd2_joint_config();
    c.p_theta0[(0, 1)] = 1.0;
    assert!(matches!(
        joint(c),
        KalmanError::InvalidConfig {
            field: "p_theta0",
            ..
        }
    ));
    let mut c = msd2_joint_config();
    c.r[(1, 1)] = 0.0;
    assert!(matches!(
        joint(c),
        KalmanError::InvalidConfig { field: "r", .. }
    ));
    let c = msd2_joint_config().with_bounds(kalman::Bounds::new(vec![0.0], vec![1.0]).unwrap());
    assert!(matches!(
        joint(c),
        KalmanError::DimensionMismatch { what: "bounds", .. }
    ));

    let dual = |c: DualEkfConfig<f64>| DualEkf::new(msd2(), c).unwrap_err();
    let mut c = msd2_dual_config();
    c.x0[1] = f64::INFINITY;
    assert_eq!(
        dual(c),
        KalmanError::NonFinite {
            what: "x0",
            index: 1
        }
    );
    let mut c = msd2_dual_config();
    c.p_theta0 = diag(&[1.0; 3]);
    assert_eq!(
        dual(c),
        KalmanError::DimensionMismatch {
            what: "p_theta0",
            expected: 2,
            found: 3
        }
    );
    let c = msd2_dual_config().with_r_theta(diag(&[1.0, -1.0]));
    assert!(matches!(
        dual(c),
        KalmanError::InvalidConfig {
            field: "r_theta",
            ..
        }
    ));
    let c = msd2_dual_config().with_nis_window(NisWindowConfig::new(0));
    assert!(matches!(
        dual(c),
        KalmanError::InvalidConfig {
            field: "nis_window.length",
            ..
        }
    ));
    let c = msd2_dual_config().with_nis_window(NisWindowConfig {
        length: 10,
        confidence: 1.5,
    });
    assert!(matches!(
        dual(c),
        KalmanError::InvalidConfig {
            field: "confidence",
            ..
        }
    ));
    let c = msd2_dual_config().with_covariance_repair(CovarianceRepair::EigenvalueFloor {
        min_variance: f64::NAN,
    });
    assert!(matches!(
        dual(c),
        KalmanError::InvalidConfig {
            field: "covariance_repair.min_variance",
            ..
        }
    ));
}

#[test]
fn an_indefinite_innovation_covariance_in_the_dual_filter_names_step_and_component_and_changes_nothing()
 {
    let data = msd2_data(60);
    let config = msd2_dual_config();
    let mut dual = DualEkf::new(msd2(), config.clone()).unwrap();
    for (u, y) in &data[..30] {
        dual.step(u, 1e-3, y).unwrap();
    }
    // The state filter: a small negative position variance keeps the first
    // pivot of S = H P Hᵀ + R positive (R₀₀ = 1e-6 > 5e-7) but not the
    // second (k² · 5e-7 > R₁₁ = 1e-4): the error names component 1.
    let mut c = dual.checkpoint();
    c.p_x.data[0] = -5e-7;
    c.p_x.data[1] = 0.0;
    c.p_x.data[2] = 0.0;
    dual.restore(&c).unwrap();
    let mut twin = DualEkf::new(msd2(), config.clone()).unwrap();
    twin.restore(&c).unwrap();
    let (u, y) = data[30];
    let err = dual.step(&u, 1e-3, &y).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NotPositiveDefinite {
            what: "innovation covariance",
            step: 31,
            component: 1
        }
    );
    assert_eq!(
        err.to_string(),
        "innovation covariance is not positive definite at step 31 (pivot at component 1)"
    );
    assert_eq!(dual.json(), twin.json());
    // Without the bad component the step succeeds; a sound covariance
    // restored, both run on alike.
    let mut good = c.clone();
    good.p_x.data[0] = 1e-4;
    assert_masked_step_then_recovery(&mut dual, &mut twin, (&u, &y), &good, &data[31..]);

    // The parameter filter: a negative stiffness variance makes
    // S_θ = H_θ P_θ H_θᵀ + R_θ indefinite while the state filter's S is
    // fine; the state update already computed is not committed. With the
    // position missing (NaN) the failing pivot is component 1 of the full
    // measurement vector.
    let mut dual = DualEkf::new(msd2(), config.clone()).unwrap();
    for (u, y) in &data[..30] {
        dual.step(u, 1e-3, y).unwrap();
    }
    let mut c = dual.checkpoint();
    c.p_theta.data = vec![-1e6, 0.0, 0.0, 0.1];
    dual.restore(&c).unwrap();
    let mut twin = DualEkf::new(msd2(), config).unwrap();
    twin.restore(&c).unwrap();
    let (u, y) = data[30];
    let err = dual.step(&u, 1e-3, &[f64::NAN, y[1]]).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NotPositiveDefinite {
            what: "parameter innovation covariance",
            step: 31,
            component: 1
        }
    );
    assert_eq!(dual.json(), twin.json());
    // Restoring a good checkpoint into both, the failed filter goes on
    // exactly like the twin.
    let mut good = c.clone();
    good.p_theta.data = vec![100.0, 0.0, 0.0, 0.1];
    dual.restore(&good).unwrap();
    twin.restore(&good).unwrap();
    assert_failure_left_no_trace(&mut dual, &mut twin, &data[30..], 1);
}

#[test]
fn an_indefinite_innovation_covariance_in_the_joint_filter_names_step_and_component_and_changes_nothing()
 {
    let data = msd2_data(60);
    let config = msd2_joint_config();
    let mut joint = JointEkf::new(msd2(), config.clone()).unwrap();
    for (u, y) in &data[..30] {
        joint.step(u, 1e-3, y).unwrap();
    }
    // z = [x, v, k, c]: the same small negative position variance as in
    // the dual test, with the cross-covariances of the position zeroed
    // (and a small stiffness variance, so that ∂h/∂k = x adds little).
    let mut c = joint.checkpoint();
    let n = c.p.nrows;
    for j in 0..n {
        c.p.data[j] = 0.0;
        c.p.data[j * n] = 0.0;
    }
    c.p.data[0] = -5e-7;
    c.p.data[2 * n + 2] = 1e-6;
    joint.restore(&c).unwrap();
    let mut twin = JointEkf::new(msd2(), config).unwrap();
    twin.restore(&c).unwrap();
    let (u, y) = data[30];
    let err = joint.step(&u, 1e-3, &y).unwrap_err();
    assert_eq!(
        err,
        KalmanError::NotPositiveDefinite {
            what: "innovation covariance",
            step: 31,
            component: 1
        }
    );
    assert_eq!(joint.json(), twin.json());
    let mut good = c.clone();
    good.p.data[0] = 1e-4;
    assert_masked_step_then_recovery(&mut joint, &mut twin, (&u, &y), &good, &data[31..]);
}

#[test]
fn the_ekf_after_an_indefinite_innovation_covariance_goes_on_like_a_twin() {
    // The EKF's own test above compares checkpoints with `==`; here the
    // serialised text, and the steps after the failure.
    let mut ekf = cv_filter();
    for _ in 0..3 {
        ekf.step(&[], 0.1, &[0.0, 0.0]).unwrap();
    }
    let mut c = ekf.checkpoint();
    let n = c.p.nrows;
    c.p.data[n + 1] = -50.0;
    ekf.restore(&c).unwrap();
    let mut twin = cv_filter();
    twin.restore(&c).unwrap();
    assert!(matches!(
        ekf.step(&[], 0.1, &[0.3, -0.2]),
        Err(KalmanError::NotPositiveDefinite {
            step: 4,
            component: 1,
            ..
        })
    ));
    assert_eq!(ekf.json(), twin.json());
    let mut good = c.clone();
    good.p.data[n + 1] = 1.0;
    ekf.restore(&good).unwrap();
    twin.restore(&good).unwrap();
    for k in 0..20 {
        let y = [0.1 * k as f64, 0.05];
        let a = ekf.step(&[], 0.1, &y).unwrap();
        let b = twin.step(&[], 0.1, &y).unwrap();
        assert!(same_report(&a, &b), "{a:?} {b:?}");
        assert_eq!(ekf.json(), twin.json());
    }
}

#[test]
fn nan_and_infinite_components_are_missing_in_the_dual_and_joint_filters() {
    let data = msd2_data(200);
    let mut by_value: Vec<Box<dyn Checkpointed>> = vec![
        Box::new(DualEkf::new(msd2(), msd2_dual_config()).unwrap()),
        Box::new(JointEkf::new(msd2(), msd2_joint_config()).unwrap()),
    ];
    let mut by_mask: Vec<Box<dyn Checkpointed>> = vec![
        Box::new(DualEkf::new(msd2(), msd2_dual_config()).unwrap()),
        Box::new(JointEkf::new(msd2(), msd2_joint_config()).unwrap()),
    ];
    for (k, (u, y)) in data.iter().enumerate() {
        // The spring force goes missing every third step (NaN, +inf or
        // -inf in turn) and the position every seventh: the filters go on
        // as if the component were masked out.
        let mut y_bad = *y;
        let mut mask = [true, true];
        if k % 3 == 0 {
            y_bad[1] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][k / 3 % 3];
            mask[1] = false;
        }
        if k % 7 == 0 {
            y_bad[0] = f64::NAN;
            mask[0] = false;
        }
        for (a, b) in by_value.iter_mut().zip(by_mask.iter_mut()) {
            let ra = a.step_with(u, 1e-3, &y_bad, None).unwrap();
            let rb = b.step_with(u, 1e-3, y, Some(&mask)).unwrap();
            assert_eq!(ra.dof, mask.iter().filter(|&&m| m).count());
            assert!(same_report(&ra, &rb), "step {k}: {ra:?} {rb:?}");
            assert_eq!(a.json(), b.json(), "step {k}");
            for (i, d) in a.innovation().iter().enumerate() {
                assert_eq!(d.is_nan(), !mask[i], "step {k}, innovation {i}");
            }
        }
    }
}

#[test]
fn covariance_repair_is_off_by_default_in_every_filter() {
    assert_eq!(CovarianceRepair::default(), CovarianceRepair::Off);
    let cv = ConstantVelocity::new(1).unwrap();
    let e = EkfConfig::new(vec![0.0; 2], diag(&[1.0; 2]), diag(&[0.0; 2]), diag(&[1.0]));
    assert_eq!(e.covariance_repair, CovarianceRepair::Off);
    assert_eq!(msd2_dual_config().covariance_repair, CovarianceRepair::Off);
    assert_eq!(msd2_joint_config().covariance_repair, CovarianceRepair::Off);
    // Off means off: an indefinite covariance is reported, never mended.
    let mut ekf = Ekf::new(cv, e).unwrap();
    let mut c = ekf.checkpoint();
    c.p.data[0] = -5.0;
    ekf.restore(&c).unwrap();
    assert!(matches!(
        ekf.step(&[], 0.1, &[0.0]),
        Err(KalmanError::NotPositiveDefinite { .. })
    ));
    let data = msd2_data(5);
    let mut dual = DualEkf::new(msd2(), msd2_dual_config()).unwrap();
    let mut joint = JointEkf::new(msd2(), msd2_joint_config()).unwrap();
    for (u, y) in &data {
        assert!(!dual.step(u, 1e-3, y).unwrap().covariance_repaired);
        assert!(!joint.step(u, 1e-3, y).unwrap().covariance_repaired);
    }
}

#[test]
fn a_corrupted_nis_window_in_a_checkpoint_is_an_error_not_a_panic() {
    let data = msd2_data(30);
    let mut dual = DualEkf::new(msd2(), msd2_dual_config()).unwrap();
    let mut ekf = cv_filter_with_window(20);
    for (u, y) in &data {
        dual.step(u, 1e-3, y).unwrap();
        ekf.step(&[], 0.1, &[y[0], y[0]]).unwrap();
    }
    // Each edit of the window in the checkpoint's JSON, as a damaged or
    // hand-edited file would carry it.
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit); 6] = [
        ("ring position past the end", |w| w["head"] = 25.into()),
        ("short NIS buffer", |w| {
            w["nis"].as_array_mut().unwrap().pop();
        }),
        ("dof sum off by one", |w| {
            let s = w["sum_dof"].as_u64().unwrap();
            w["sum_dof"] = (s + 1).into();
        }),
        ("negative NIS", |w| w["nis"][3] = (-1.0).into()),
        ("more filled than the window", |w| w["filled"] = 21.into()),
        ("filling but the ring elsewhere", |w| {
            w["filled"] = 5.into();
            w["head"] = 7.into();
        }),
    ];
    for (what, edit) in edits {
        for f in [&mut dual as &mut dyn Checkpointed, &mut ekf] {
            let before = f.json();
            let mut v: serde_json::Value = serde_json::from_str(&before).unwrap();
            edit(&mut v["nis_window"]);
            let err = f.restore_json(&v.to_string()).unwrap_err();
            assert!(
                matches!(
                    err,
                    KalmanError::InvalidConfig {
                        field: "checkpoint.nis_window",
                        ..
                    }
                ),
                "{what}: {err}"
            );
            assert_eq!(f.json(), before, "{what}");
            // The untouched checkpoint restores, and the filter steps.
            f.restore_json(&before).unwrap();
        }
        dual.step(&data[0].0, 1e-3, &data[0].1).unwrap();
    }
}

/// [`cv_filter`] with a NIS window of `length` steps.
fn cv_filter_with_window(length: usize) -> Ekf<f64, ConstantVelocity> {
    let cv = ConstantVelocity::new(2).unwrap();
    Ekf::new(
        cv,
        EkfConfig::new(
            vec![0.0; 4],
            diag(&[1.0; 4]),
            cv.process_noise(0.1, 0.2),
            diag(&[0.1, 0.2]),
        )
        .with_nis_window(NisWindowConfig::new(length)),
    )
    .unwrap()
}

/// Both corrections fail in the same step: every dual filter, general and
/// fixed-size on each SIMD level, reports the state correction's error,
/// which comes first in the equations, and nothing changes. (A step
/// reordered for speed must keep this order.)
#[test]
fn when_both_corrections_fail_the_state_correction_is_reported() {
    use kalman::small::{SimdLevel, SmallDualEkf};
    let data = msd2_data(40);
    let config = msd2_dual_config();
    let mut general = DualEkf::new(msd2(), config.clone()).unwrap();
    for (u, y) in &data[..30] {
        general.step(u, 1e-3, y).unwrap();
    }
    let mut c = general.checkpoint();
    c.p_x.data = vec![-5e-7, 0.0, 0.0, 1e-4];
    c.p_theta.data = vec![-1e6, 0.0, 0.0, 0.1];
    let want = KalmanError::NotPositiveDefinite {
        what: "innovation covariance",
        step: 31,
        component: 1,
    };
    let (u, y) = data[30];
    general.restore(&c).unwrap();
    assert_eq!(general.step(&u, 1e-3, &y).unwrap_err(), want);
    for level in [SimdLevel::Baseline, SimdLevel::Avx2Fma, SimdLevel::Avx512] {
        if !level.is_supported() {
            continue;
        }
        let mut small = SmallDualEkf::<f64, _, _, 2, 2, 2>::new(msd2(), config.clone())
            .unwrap()
            .with_simd_level(level)
            .unwrap();
        small.restore(&c).unwrap();
        let before = serde_json::to_string(&small.checkpoint()).unwrap();
        assert_eq!(small.step(&u, 1e-3, &y).unwrap_err(), want, "{level:?}");
        assert_eq!(serde_json::to_string(&small.checkpoint()).unwrap(), before);
        // The parameter correction alone failing is still reported.
        let mut only_theta = c.clone();
        only_theta.p_x.data = vec![1e-4, 0.0, 0.0, 1e-4];
        small.restore(&only_theta).unwrap();
        assert!(matches!(
            small.step(&u, 1e-3, &[f64::NAN, y[1]]).unwrap_err(),
            KalmanError::NotPositiveDefinite {
                what: "parameter innovation covariance",
                ..
            }
        ));
    }
}
