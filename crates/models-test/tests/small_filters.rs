//! The fixed-size filters of `kalman::small` against the general faer
//! path: the same model, configuration and data must give the same
//! estimates, covariances, adapted noise and diagnostics to 1e-12
//! (relative to the largest entry of each compared vector or matrix), at
//! every instruction-set level the CPU has; the same errors; and
//! checkpoints that move between the two paths.

use kalman::faer::{Mat, MatMut, MatRef};
use kalman::small::{SimdLevel, SmallDualEkf, SmallEkf, SmallJointEkf};
use kalman::{
    Bounds, ConstantParameters, CovarianceRepair, CovarianceUpdate, Dims, DualEkf, DualEkfConfig,
    Ekf, EkfConfig, JointEkf, JointEkfConfig, KalmanError, Measurement, MeasurementJacobian,
    MeasurementParamJacobian, NisWindowConfig, NoiseAdaptation, ParamJacobianMode,
    ParameterEstimator, ParameterProcess, ParameterProcessJacobian, Process, ProcessJacobian,
    ProcessParamJacobian, Result, StepReport, diag,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

/// A nonlinear dense model with `n` states, two parameters, one input and
/// `m` measurements that depend on θ:
///
/// ```text
/// f_i = Σ_j F_ij x_j + a sin x_i + θ₀ g_i x₀ + θ₁ c_i + b_i u
/// h_k = Σ_j H_kj x_j + θ₁ e_k x_k
/// ```
#[derive(Debug, Clone)]
struct Dense {
    f: Mat<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    b: Vec<f64>,
    h: Mat<f64>,
    e: Vec<f64>,
    a: f64,
    /// What [`ProcessParamJacobian::writes_every_jacobian_entry`] says
    /// (true of this model: both Jacobians are written in full).
    writes_every_entry: bool,
}

impl Dense {
    fn new(n: usize, m: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let scale = 0.4 / (n as f64).sqrt();
        let mut r = |s: f64| rng.random_range(-s..s);
        let f = Mat::from_fn(n, n, |i, j| {
            (if i == j { 0.6 } else { 0.0 }) + scale * r(1.0)
        });
        let g = (0..n).map(|_| r(0.2)).collect();
        let c = (0..n).map(|_| r(0.1)).collect();
        let b = (0..n).map(|_| r(0.5)).collect();
        let h = Mat::from_fn(m, n, |_, _| r(1.0));
        let e = (0..m).map(|_| r(0.5)).collect();
        Self {
            f,
            g,
            c,
            b,
            h,
            e,
            a: 0.05,
            writes_every_entry: false,
        }
    }
    fn n(&self) -> usize {
        self.f.nrows()
    }
}

impl Process<f64> for Dense {
    fn dims(&self) -> Dims {
        Dims {
            states: self.n(),
            params: 2,
            inputs: 1,
        }
    }
    fn predict(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        _: f64,
        o: &mut [f64],
    ) -> kalman::Result<()> {
        for i in 0..self.n() {
            let fx: f64 = (0..self.n()).map(|j| self.f[(i, j)] * x[j]).sum();
            o[i] = fx
                + self.a * x[i].sin()
                + th[0] * self.g[i] * x[0]
                + th[1] * self.c[i]
                + self.b[i] * u[0];
        }
        Ok(())
    }
}

impl ProcessJacobian<f64> for Dense {
    fn df_dx(
        &self,
        x: &[f64],
        th: &[f64],
        _: &[f64],
        _: f64,
        mut f: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        for j in 0..self.n() {
            for i in 0..self.n() {
                f[(i, j)] = self.f[(i, j)];
            }
        }
        for i in 0..self.n() {
            f[(i, i)] += self.a * x[i].cos();
            f[(i, 0)] += th[0] * self.g[i];
        }
        Ok(())
    }
}

impl ProcessParamJacobian<f64> for Dense {
    fn df_dtheta(
        &self,
        x: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut g: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        for i in 0..self.n() {
            g[(i, 0)] = self.g[i] * x[0];
            g[(i, 1)] = self.c[i];
        }
        Ok(())
    }
    fn writes_every_jacobian_entry(&self) -> bool {
        self.writes_every_entry
    }
}

impl Measurement<f64> for Dense {
    fn measurement_dim(&self) -> usize {
        self.h.nrows()
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        for (k, yk) in y.iter_mut().enumerate() {
            *yk = (0..self.n()).map(|j| self.h[(k, j)] * x[j]).sum::<f64>()
                + th[1] * self.e[k] * x[k];
        }
        Ok(())
    }
}

impl MeasurementJacobian<f64> for Dense {
    fn dh_dx(&self, _: &[f64], th: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        for j in 0..self.n() {
            for k in 0..self.h.nrows() {
                h[(k, j)] = self.h[(k, j)];
            }
        }
        for k in 0..self.h.nrows() {
            h[(k, k)] += th[1] * self.e[k];
        }
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for Dense {
    fn dh_dtheta(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        for k in 0..self.h.nrows() {
            h[(k, 1)] = self.e[k] * x[k];
        }
        Ok(())
    }
}

/// Inputs and measurements of a noisy run of the model at θ = [0.8, 0.3],
/// with missing components (NaN) now and then and a whole gap.
fn data(model: &Dense, steps: usize, seed: u64) -> Vec<([f64; 1], Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (n, m) = (model.n(), model.h.nrows());
    let th = [0.8, 0.3];
    let mut x = vec![0.0; n];
    let mut next = vec![0.0; n];
    let mut y = vec![0.0; m];
    (0..steps)
        .map(|k| {
            let u = [(k as f64 * 0.07).sin() + 0.3 * (k as f64 * 0.31).cos()];
            model.predict(&x, &th, &u, 1.0, &mut next).unwrap();
            for (xi, ni) in x.iter_mut().zip(&next) {
                *xi = ni + 0.01 * rng.random_range(-1.0..1.0);
            }
            model.measure(&x, &th, &mut y).unwrap();
            let mut yk: Vec<f64> = y
                .iter()
                .map(|v| v + 0.05 * rng.random_range(-1.0..1.0))
                .collect();
            if k % 7 == 3 {
                yk[k % m] = f64::NAN;
            }
            if (40..43).contains(&k) {
                yk.iter_mut().for_each(|v| *v = f64::NAN);
            }
            (u, yk)
        })
        .collect()
}

/// `|a − b| ≤ 1e-12 · max |b|` entry by entry.
fn assert_close(what: &str, step: usize, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b
        .iter()
        .fold(0.0_f64, |s, v| s.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-12 * scale,
            "{what} step {step} [{i}]: fast {x:e} vs general {y:e} (scale {scale:e})"
        );
    }
}

fn flat(m: MatRef<'_, f64>) -> Vec<f64> {
    (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| m[(i, j)]))
        .collect()
}

/// `|a − b| ≤ 1e-12 · scale`.
fn assert_close_to_scale(what: &str, step: usize, a: f64, b: f64, scale: f64) {
    assert!(
        (a - b).abs() <= 1e-12 * scale,
        "{what} step {step}: fast {a:e} vs general {b:e} (scale {scale:e})"
    );
}

/// Reports agree; NIS and log-likelihood relative to their natural scale,
/// the degrees of freedom (NIS ~ χ²(dof)): a tiny NIS comes from a tiny
/// innovation `y − ŷ`, whose last bits are rounding of `y`.
fn assert_reports(step: usize, a: &StepReport<f64>, b: &StepReport<f64>) {
    assert_eq!(a.step, b.step);
    assert_eq!(a.dof, b.dof, "dof at step {step}");
    let dof = b.dof as f64;
    assert_close_to_scale("nis", step, a.nis, b.nis, b.nis.abs().max(dof));
    assert_close_to_scale(
        "log-likelihood",
        step,
        a.log_likelihood,
        b.log_likelihood,
        b.log_likelihood.abs().max(dof),
    );
    match (a.nis_window, b.nis_window) {
        (Some(wa), Some(wb)) => {
            assert_eq!(
                wa.consistency, wb.consistency,
                "window verdict at step {step}"
            );
            if wb.nis_per_dof.is_finite() {
                let scale = wb.nis_per_dof.max(1.0);
                assert_close_to_scale("nis window", step, wa.nis_per_dof, wb.nis_per_dof, scale);
            }
        }
        (None, None) => {}
        _ => panic!("window status differs at step {step}"),
    }
}

fn levels() -> Vec<SimdLevel> {
    [SimdLevel::Baseline, SimdLevel::Avx2Fma, SimdLevel::Avx512]
        .into_iter()
        .filter(|l| l.is_supported())
        .collect()
}

fn dual_config(n: usize, m: usize) -> DualEkfConfig<f64> {
    DualEkfConfig::new(
        vec![0.0; n],
        diag(&vec![1.0; n]),
        diag(&vec![1e-4; n]),
        diag(&vec![2.5e-3; m]),
        vec![0.5, 0.1],
        diag(&[0.5, 0.5]),
        diag(&[1e-6, 1e-6]),
    )
}

/// Every option combination the dual EKF has.
fn dual_variants(n: usize, m: usize) -> Vec<(String, DualEkfConfig<f64>)> {
    let mut out = Vec::new();
    for mode in [ParamJacobianMode::Static, ParamJacobianMode::Recurrent] {
        for form in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
            for adaptation in [
                NoiseAdaptation::Fixed,
                NoiseAdaptation::AdaptiveQR { alpha: 0.975 },
            ] {
                let c = dual_config(n, m)
                    .with_param_jacobian(mode)
                    .with_covariance_update(form)
                    .with_noise_adaptation(adaptation)
                    .with_nis_window(NisWindowConfig::new(20))
                    .with_bounds(Bounds::new(vec![0.0, -1.0], vec![2.0, 0.25]).unwrap());
                out.push((format!("{mode:?}/{form:?}/{adaptation:?}"), c));
            }
        }
    }
    let c = dual_config(n, m).with_r_theta(diag(&vec![1e-2; m]));
    out.push(("separate R_theta".into(), c));
    let c = dual_config(n, m)
        .with_param_jacobian(ParamJacobianMode::Recurrent)
        .with_covariance_repair(CovarianceRepair::EigenvalueFloor { min_variance: 1e-3 });
    out.push(("eigenvalue floor".into(), c));
    out
}

fn check_dual<const N: usize, const M: usize>(seed: u64) {
    let model = Dense::new(N, M, seed);
    let run = data(&model, 150, seed + 1);
    for (name, config) in dual_variants(N, M) {
        for level in levels() {
            let mut general = DualEkf::new(model.clone(), config.clone()).unwrap();
            let mut fast = SmallDualEkf::<f64, Dense, ConstantParameters, N, 2, M>::new(
                model.clone(),
                config.clone(),
            )
            .unwrap()
            .with_simd_level(level)
            .unwrap();
            for (k, (u, y)) in run.iter().enumerate() {
                // Hold θ₁ (the "consider" update) for a while.
                if k == 60 || k == 90 {
                    let frozen = [false, k == 60];
                    general.set_frozen_params(&frozen).unwrap();
                    fast.set_frozen_params(&frozen).unwrap();
                }
                let rg = general.step(u, 1.0, y).unwrap();
                let rf = fast.step(u, 1.0, y).unwrap();
                assert_reports(k, &rf, &rg);
                assert_eq!(
                    rf.covariance_repaired, rg.covariance_repaired,
                    "repair at {k}"
                );
                let tag = format!("dual n={N} {name} {level:?}");
                assert_close(&format!("{tag} x"), k, fast.state(), general.state());
                assert_close(&format!("{tag} theta"), k, fast.params(), general.params());
                assert_close(
                    &format!("{tag} P_x"),
                    k,
                    &flat(fast.state_covariance()),
                    &flat(general.state_covariance()),
                );
                assert_close(
                    &format!("{tag} P_theta"),
                    k,
                    &flat(fast.param_covariance()),
                    &flat(general.param_covariance()),
                );
                assert_close(
                    &format!("{tag} W"),
                    k,
                    &flat(fast.state_param_sensitivity()),
                    &flat(general.state_param_sensitivity()),
                );
                assert_close(
                    &format!("{tag} Q"),
                    k,
                    &flat(fast.process_noise()),
                    &flat(general.process_noise()),
                );
                assert_close(
                    &format!("{tag} R"),
                    k,
                    &flat(fast.measurement_noise()),
                    &flat(general.measurement_noise()),
                );
            }
        }
    }
}

/// Steps two filters on the same data and asserts that they stay the same
/// to the bit (NIS, x, θ, P_x, P_θ) after every step.
fn assert_same_runs(
    tag: &str,
    a: &mut impl ParameterEstimator<f64>,
    b: &mut impl ParameterEstimator<f64>,
    run: &[([f64; 1], Vec<f64>)],
) {
    for (k, (u, y)) in run.iter().enumerate() {
        let (ra, rb) = (a.step(u, 1.0, y).unwrap(), b.step(u, 1.0, y).unwrap());
        let tag = format!("{tag} step {k}");
        assert_eq!(ra.nis.to_bits(), rb.nis.to_bits(), "{tag} NIS");
        assert_eq!(a.state(), b.state(), "{tag} x");
        assert_eq!(a.params(), b.params(), "{tag} theta");
        assert_eq!(
            flat(a.state_covariance()),
            flat(b.state_covariance()),
            "{tag} P_x"
        );
        assert_eq!(
            flat(a.param_covariance()),
            flat(b.param_covariance()),
            "{tag} P_theta"
        );
    }
}

/// A model that writes every Jacobian entry may say so, and the fixed-size
/// dual EKF then does not zero the Jacobians before the model call: the
/// filter must be the same to the bit, on every level and option set.
#[test]
fn skipping_the_jacobian_zero_fill_changes_nothing() {
    const N: usize = 6;
    const M: usize = 3;
    let zeroed = Dense::new(N, M, 7);
    let promised = Dense {
        writes_every_entry: true,
        ..zeroed.clone()
    };
    let run = data(&zeroed, 120, 8);
    for (name, config) in dual_variants(N, M) {
        for level in levels() {
            let make = |model: &Dense| {
                SmallDualEkf::<f64, Dense, ConstantParameters, N, 2, M>::new(
                    model.clone(),
                    config.clone(),
                )
                .unwrap()
                .with_simd_level(level)
                .unwrap()
            };
            let (mut a, mut b) = (make(&zeroed), make(&promised));
            assert_same_runs(&format!("{name} {level:?}"), &mut a, &mut b, &run);
        }
    }
}

/// Constant parameters that do not say so: the filter calls them and
/// forms `I P_θ Iᵀ + Q_θ`.
#[derive(Debug, Clone, Copy)]
struct UndeclaredConstant;

impl ParameterProcess<f64> for UndeclaredConstant {
    fn predict_theta(
        &self,
        _: &[f64],
        theta: &[f64],
        _: &[f64],
        _: f64,
        out: &mut [f64],
    ) -> Result<()> {
        out.copy_from_slice(theta);
        Ok(())
    }
}

impl ParameterProcessJacobian<f64> for UndeclaredConstant {
    fn jacobians(
        &self,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut d_theta: MatMut<'_, f64>,
        _: MatMut<'_, f64>,
    ) -> Result<()> {
        for i in 0..d_theta.nrows() {
            d_theta[(i, i)] = 1.0;
        }
        Ok(())
    }
}

/// [`ConstantParameters`] says it is constant, and the fixed-size dual EKF
/// then skips the parameter process (θ⁻ = θ, P_θ⁻ = P_θ + Q_θ): the filter
/// must be the same to the bit as with the calls, on every level and
/// option set.
#[test]
fn skipping_the_constant_parameter_process_changes_nothing() {
    const N: usize = 6;
    const M: usize = 3;
    let model = Dense::new(N, M, 9);
    let run = data(&model, 120, 10);
    assert!(ParameterProcess::<f64>::is_constant(&ConstantParameters));
    assert!(!ParameterProcess::<f64>::is_constant(&UndeclaredConstant));
    for (name, config) in dual_variants(N, M) {
        for level in levels() {
            let mut a = SmallDualEkf::<f64, Dense, _, N, 2, M>::with_parameter_process(
                model.clone(),
                UndeclaredConstant,
                config.clone(),
            )
            .unwrap()
            .with_simd_level(level)
            .unwrap();
            let mut b = SmallDualEkf::<f64, Dense, _, N, 2, M>::with_parameter_process(
                model.clone(),
                ConstantParameters,
                config.clone(),
            )
            .unwrap()
            .with_simd_level(level)
            .unwrap();
            assert_same_runs(&format!("{name} {level:?}"), &mut a, &mut b, &run);
        }
    }
}

#[test]
fn dual_ekf_agrees_with_the_general_path_at_the_rail_sizes() {
    check_dual::<16, 4>(11);
}

#[test]
fn dual_ekf_agrees_with_the_general_path_at_odd_sizes() {
    check_dual::<3, 2>(21);
    check_dual::<18, 4>(31);
}

fn check_joint<const N: usize, const Z: usize, const M: usize>(seed: u64) {
    let model = Dense::new(N, M, seed);
    let run = data(&model, 150, seed + 1);
    for form in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
        for adaptation in [
            NoiseAdaptation::Fixed,
            NoiseAdaptation::AdaptiveQR { alpha: 0.975 },
        ] {
            let config = JointEkfConfig::new(
                vec![0.0; N],
                diag(&vec![1.0; N]),
                diag(&vec![1e-4; N]),
                diag(&vec![2.5e-3; M]),
                vec![0.5, 0.1],
                diag(&[0.5, 0.5]),
                diag(&[1e-6, 1e-6]),
            )
            .with_covariance_update(form)
            .with_noise_adaptation(adaptation)
            .with_nis_window(NisWindowConfig::new(20))
            .with_bounds(Bounds::new(vec![0.0, -1.0], vec![2.0, 0.25]).unwrap());
            for level in levels() {
                let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
                let mut fast = SmallJointEkf::<f64, Dense, ConstantParameters, N, 2, Z, M>::new(
                    model.clone(),
                    config.clone(),
                )
                .unwrap()
                .with_simd_level(level)
                .unwrap();
                for (k, (u, y)) in run.iter().enumerate() {
                    if k == 60 || k == 90 {
                        let frozen = [k == 60, false];
                        general.set_frozen_params(&frozen).unwrap();
                        fast.set_frozen_params(&frozen).unwrap();
                    }
                    let rg = general.step(u, 1.0, y).unwrap();
                    let rf = fast.step(u, 1.0, y).unwrap();
                    assert_reports(k, &rf, &rg);
                    let tag = format!("joint n={N} {form:?} {adaptation:?} {level:?}");
                    assert_close(&format!("{tag} x"), k, fast.state(), general.state());
                    assert_close(&format!("{tag} theta"), k, fast.params(), general.params());
                    assert_close(
                        &format!("{tag} P"),
                        k,
                        &flat(fast.augmented_covariance()),
                        &flat(general.augmented().covariance()),
                    );
                    assert_close(
                        &format!("{tag} Q"),
                        k,
                        &flat(fast.process_noise()),
                        &flat(general.augmented().process_noise()),
                    );
                }
            }
        }
    }
}

#[test]
fn joint_ekf_agrees_with_the_general_path() {
    check_joint::<16, 18, 4>(41);
    check_joint::<3, 5, 2>(51);
}

/// The joint EKF's `predict` then `update` is its `step`, bit for bit, on
/// both backends (the step is those two phases committed together).
#[test]
fn joint_ekf_predict_then_update_is_its_step() {
    const N: usize = 3;
    let model = Dense::new(N, 2, 71);
    let run = data(&model, 80, 72);
    let config = JointEkfConfig::new(
        vec![0.0; N],
        diag(&[1.0; N]),
        diag(&[1e-4; N]),
        diag(&[2.5e-3; 2]),
        vec![0.5, 0.1],
        diag(&[0.5, 0.5]),
        diag(&[1e-6, 1e-6]),
    );
    let mut stepped = JointEkf::new(model.clone(), config.clone()).unwrap();
    let mut phased = JointEkf::new(model.clone(), config.clone()).unwrap();
    type Fast = SmallJointEkf<f64, Dense, ConstantParameters, N, 2, 5, 2>;
    let mut fast_stepped = Fast::new(model.clone(), config.clone()).unwrap();
    let mut fast_phased = Fast::new(model, config).unwrap();
    for (u, y) in &run {
        let a = stepped.step(u, 1.0, y).unwrap();
        phased.predict(u, 1.0).unwrap();
        let b = phased.update(y).unwrap();
        assert_eq!((a.nis, a.dof), (b.nis, b.dof));
        assert_eq!(stepped.state(), phased.state());
        assert_eq!(stepped.params(), phased.params());
        assert_eq!(
            flat(stepped.augmented_covariance()),
            flat(phased.augmented_covariance())
        );
        let a = fast_stepped.step(u, 1.0, y).unwrap();
        fast_phased.predict(u, 1.0).unwrap();
        let b = fast_phased.update(y).unwrap();
        assert_eq!((a.nis, a.dof), (b.nis, b.dof));
        assert_eq!(fast_stepped.state(), fast_phased.state());
        assert_eq!(
            flat(fast_stepped.augmented_covariance()),
            flat(fast_phased.augmented_covariance())
        );
    }
}

/// The dual EKF's `predict` then `update` is its `step`, bit for bit, on
/// both backends and for both parameter Jacobians (the recurrent `W⁻` is
/// carried from the prediction to the update).
#[test]
fn dual_ekf_predict_then_update_is_its_step() {
    const N: usize = 3;
    let model = Dense::new(N, 2, 73);
    let run = data(&model, 80, 74);
    for mode in [ParamJacobianMode::Static, ParamJacobianMode::Recurrent] {
        let config = DualEkfConfig::new(
            vec![0.0; N],
            diag(&[1.0; N]),
            diag(&[1e-4; N]),
            diag(&[2.5e-3; 2]),
            vec![0.5, 0.1],
            diag(&[0.5, 0.5]),
            diag(&[1e-6, 1e-6]),
        )
        .with_param_jacobian(mode);
        let mut stepped = DualEkf::new(model.clone(), config.clone()).unwrap();
        let mut phased = DualEkf::new(model.clone(), config.clone()).unwrap();
        type Fast = SmallDualEkf<f64, Dense, ConstantParameters, N, 2, 2>;
        let mut fast_stepped = Fast::new(model.clone(), config.clone()).unwrap();
        let mut fast_phased = Fast::new(model.clone(), config).unwrap();
        for (u, y) in &run {
            let a = stepped.step(u, 1.0, y).unwrap();
            phased.predict(u, 1.0).unwrap();
            let b = phased.update(y).unwrap();
            assert_eq!((a.nis, a.dof), (b.nis, b.dof), "{mode:?}");
            assert_eq!(stepped.state(), phased.state());
            assert_eq!(stepped.params(), phased.params());
            assert_eq!(
                flat(stepped.param_covariance()),
                flat(phased.param_covariance())
            );
            assert_eq!(
                flat(stepped.state_param_sensitivity()),
                flat(phased.state_param_sensitivity())
            );
            let a = fast_stepped.step(u, 1.0, y).unwrap();
            fast_phased.predict(u, 1.0).unwrap();
            let b = fast_phased.update(y).unwrap();
            assert_eq!((a.nis, a.dof), (b.nis, b.dof), "{mode:?}");
            assert_eq!(fast_stepped.params(), fast_phased.params());
            assert_eq!(
                flat(fast_stepped.state_covariance()),
                flat(fast_phased.state_covariance())
            );
        }
        assert!((stepped.params()[0] - fast_stepped.params()[0]).abs() < 1e-12);
    }
}

#[test]
fn ekf_agrees_with_the_general_path_including_predict_and_update_alone() {
    let model = Dense::new(8, 3, 61);
    let run = data(&model, 120, 62);
    let config = EkfConfig::new(
        vec![0.0; 8],
        diag(&[1.0; 8]),
        diag(&[1e-4; 8]),
        diag(&[2.5e-3; 3]),
    )
    .with_theta(vec![0.8, 0.3])
    .with_noise_adaptation(NoiseAdaptation::AdaptiveQR { alpha: 0.98 })
    .with_nis_window(NisWindowConfig::new(10));
    for level in levels() {
        let mut general = Ekf::new(model.clone(), config.clone()).unwrap();
        let mut fast = SmallEkf::<f64, Dense, 8, 3>::new(model.clone(), config.clone())
            .unwrap()
            .with_simd_level(level)
            .unwrap();
        for (k, (u, y)) in run.iter().enumerate() {
            let (rf, rg) = if k % 2 == 0 {
                (
                    fast.step(u, 1.0, y).unwrap(),
                    general.step(u, 1.0, y).unwrap(),
                )
            } else {
                fast.predict(u, 1.0).unwrap();
                general.predict(u, 1.0).unwrap();
                (fast.update(y).unwrap(), general.update(y).unwrap())
            };
            assert_reports(k, &rf, &rg);
            assert_close("ekf x", k, fast.state(), general.state());
            assert_close(
                "ekf P",
                k,
                &flat(fast.covariance()),
                &flat(general.covariance()),
            );
            assert_close(
                "ekf R",
                k,
                &flat(fast.measurement_noise()),
                &flat(general.measurement_noise()),
            );
            assert_close(
                "ekf gain",
                k,
                &flat(fast.last_gain()),
                &flat(general.last_gain()),
            );
            let (sf, sg) = (
                flat(fast.last_innovation_covariance()),
                flat(general.last_innovation_covariance()),
            );
            for (a, b) in sf.iter().zip(&sg) {
                assert_eq!(a.is_nan(), b.is_nan(), "missing pattern of S at step {k}");
            }
        }
    }
}

#[test]
fn checkpoints_move_between_the_paths_and_resume_bit_for_bit() {
    let model = Dense::new(16, 4, 71);
    let run = data(&model, 120, 72);
    let config = dual_config(16, 4)
        .with_param_jacobian(ParamJacobianMode::Recurrent)
        .with_noise_adaptation(NoiseAdaptation::AdaptiveQ { alpha: 0.975 })
        .with_nis_window(NisWindowConfig::new(15));
    type Fast = SmallDualEkf<f64, Dense, ConstantParameters, 16, 2, 4>;
    let mut fast = Fast::new(model.clone(), config.clone()).unwrap();
    for (u, y) in &run[..60] {
        fast.step(u, 1.0, y).unwrap();
    }
    // Through JSON, as an application would store it.
    let saved = serde_json::to_string(&fast.checkpoint()).unwrap();
    let checkpoint = serde_json::from_str(&saved).unwrap();

    // Fast → fast resumes bit for bit.
    let mut resumed = Fast::new(model.clone(), config.clone()).unwrap();
    resumed.restore(&checkpoint).unwrap();
    // Fast → general continues the same filter.
    let mut general = DualEkf::new(model.clone(), config.clone()).unwrap();
    general.restore(&checkpoint).unwrap();
    for (k, (u, y)) in run[60..].iter().enumerate() {
        let a = fast.step(u, 1.0, y).unwrap();
        let b = resumed.step(u, 1.0, y).unwrap();
        general.step(u, 1.0, y).unwrap();
        assert_eq!(a, b);
        assert_eq!(fast.state(), resumed.state());
        assert_eq!(
            flat(fast.state_covariance()),
            flat(resumed.state_covariance())
        );
        assert_eq!(fast.params(), resumed.params());
        assert_close("resumed general x", k, general.state(), fast.state());
        assert_close("resumed general theta", k, general.params(), fast.params());
    }
    // General → fast.
    let mut back = Fast::new(model.clone(), config).unwrap();
    back.restore(&general.checkpoint()).unwrap();
    assert_eq!(back.state(), general.state());
    assert_eq!(back.checkpoint(), general.checkpoint());

    // Joint: the EKF checkpoints are interchangeable too.
    let jconfig = JointEkfConfig::new(
        vec![0.0; 16],
        diag(&[1.0; 16]),
        diag(&[1e-4; 16]),
        diag(&[2.5e-3; 4]),
        vec![0.5, 0.1],
        diag(&[0.5, 0.5]),
        diag(&[1e-6, 1e-6]),
    );
    let mut jf = SmallJointEkf::<f64, Dense, ConstantParameters, 16, 2, 18, 4>::new(
        model.clone(),
        jconfig.clone(),
    )
    .unwrap();
    for (u, y) in &run[..30] {
        jf.step(u, 1.0, y).unwrap();
    }
    let mut jg = JointEkf::new(model, jconfig).unwrap();
    jg.restore(&jf.checkpoint()).unwrap();
    assert_eq!(jg.checkpoint(), jf.checkpoint());
}

#[test]
fn errors_are_the_general_paths_and_leave_the_filter_unchanged() {
    let model = Dense::new(16, 4, 81);
    type Fast = SmallDualEkf<f64, Dense, ConstantParameters, 16, 2, 4>;
    // Wrong compile-time size: a typed error naming it.
    let err = SmallDualEkf::<f64, Dense, ConstantParameters, 15, 2, 4>::new(
        model.clone(),
        dual_config(16, 4),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            KalmanError::DimensionMismatch {
                expected: 15,
                found: 16,
                ..
            }
        ),
        "{err}"
    );
    // Invalid configuration: the same error as the general path.
    let mut bad = dual_config(16, 4);
    bad.r_x[(1, 1)] = -1.0;
    let e_fast = Fast::new(model.clone(), bad.clone()).unwrap_err();
    let e_general = DualEkf::new(model.clone(), bad).unwrap_err();
    assert_eq!(e_fast, e_general);

    // A measurement noise that makes S indefinite is reported with the step
    // and component, and the filter is left as it was.
    let mut config = dual_config(16, 4);
    config.p_x0 = diag(&[0.0; 16]);
    let mut fast = Fast::new(model.clone(), config.clone()).unwrap();
    let mut general = DualEkf::new(model.clone(), config).unwrap();
    let before = fast.checkpoint();
    // No measurement: a skipped update, dof 0, in both.
    let (u, y) = ([0.1], [f64::NAN; 4]);
    assert_eq!(fast.step(&u, 1.0, &y).unwrap().dof, 0);
    assert_eq!(general.step(&u, 1.0, &y).unwrap().dof, 0);
    assert_ne!(fast.checkpoint(), before);
    let before = fast.checkpoint();
    // An indefinite covariance (here restored from a doctored checkpoint)
    // makes S indefinite: NotPositiveDefinite naming the step and component.
    let mut doctored = before.clone();
    doctored.p_x = kalman::MatrixData::from_mat(diag(&[-100.0; 16]).as_ref());
    fast.restore(&doctored).unwrap();
    general.restore(&doctored).unwrap();
    let e_fast = fast.step(&[0.1], 1.0, &[0.1; 4]).unwrap_err();
    let e_general = general.step(&[0.1], 1.0, &[0.1; 4]).unwrap_err();
    assert!(
        matches!(e_fast, KalmanError::NotPositiveDefinite { step: 2, .. }),
        "{e_fast}"
    );
    assert_eq!(e_fast, e_general);
    assert_eq!(fast.checkpoint(), doctored);
    fast.restore(&before).unwrap();
    let e_fast = fast.step(&[f64::NAN], 1.0, &[0.0; 4]).unwrap_err();
    let e_general = general.step(&[f64::NAN], 1.0, &[0.0; 4]).unwrap_err();
    assert_eq!(e_fast, e_general);
    assert_eq!(fast.checkpoint(), before);
    let e_fast = fast.step(&[0.0], 1.0, &[0.0; 3]).unwrap_err();
    assert!(matches!(e_fast, KalmanError::DimensionMismatch { .. }));
    assert_eq!(fast.checkpoint(), before);
}

#[test]
fn non_finite_model_outputs_are_the_same_error() {
    // A process that returns NaN for one state, and a Jacobian with an
    // infinite entry.
    #[derive(Clone)]
    struct Broken(Dense, usize);
    impl Process<f64> for Broken {
        fn dims(&self) -> Dims {
            self.0.dims()
        }
        fn predict(
            &self,
            x: &[f64],
            th: &[f64],
            u: &[f64],
            dt: f64,
            o: &mut [f64],
        ) -> kalman::Result<()> {
            self.0.predict(x, th, u, dt, o)?;
            if self.1 == 0 {
                o[5] = f64::NAN;
            }
            Ok(())
        }
    }
    impl ProcessJacobian<f64> for Broken {
        fn df_dx(
            &self,
            x: &[f64],
            th: &[f64],
            u: &[f64],
            dt: f64,
            mut f: MatMut<'_, f64>,
        ) -> kalman::Result<()> {
            self.0.df_dx(x, th, u, dt, f.as_mut())?;
            if self.1 == 1 {
                f[(7, 3)] = f64::INFINITY;
            }
            Ok(())
        }
    }
    impl ProcessParamJacobian<f64> for Broken {
        fn df_dtheta(
            &self,
            x: &[f64],
            th: &[f64],
            u: &[f64],
            dt: f64,
            g: MatMut<'_, f64>,
        ) -> kalman::Result<()> {
            self.0.df_dtheta(x, th, u, dt, g)
        }
    }
    impl Measurement<f64> for Broken {
        fn measurement_dim(&self) -> usize {
            4
        }
        fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
            self.0.measure(x, th, y)
        }
    }
    impl MeasurementJacobian<f64> for Broken {
        fn dh_dx(&self, x: &[f64], th: &[f64], h: MatMut<'_, f64>) -> kalman::Result<()> {
            self.0.dh_dx(x, th, h)
        }
    }
    impl MeasurementParamJacobian<f64> for Broken {
        fn dh_dtheta(&self, x: &[f64], th: &[f64], h: MatMut<'_, f64>) -> kalman::Result<()> {
            self.0.dh_dtheta(x, th, h)
        }
    }
    for which in 0..2 {
        let model = Broken(Dense::new(16, 4, 91), which);
        let mut fast = SmallDualEkf::<f64, Broken, ConstantParameters, 16, 2, 4>::new(
            model.clone(),
            dual_config(16, 4),
        )
        .unwrap();
        let mut general = DualEkf::new(model, dual_config(16, 4)).unwrap();
        let e_fast = fast.step(&[0.0], 1.0, &[0.0; 4]).unwrap_err();
        let e_general = general.step(&[0.0], 1.0, &[0.0; 4]).unwrap_err();
        assert_eq!(e_fast, e_general);
        assert!(matches!(e_fast, KalmanError::NonFinite { .. }));
        assert_eq!(fast.steps(), 0);
    }
}

#[test]
fn the_mass_spring_damper_problem_gives_the_same_estimates() {
    // The reference problem of the dual/joint tests, through the trait object.
    let p = common::msd_problem(60.0, 3);
    let config = common::msd_dual_config(&p).with_param_jacobian(ParamJacobianMode::Recurrent);
    let mut general: Box<dyn ParameterEstimator<f64>> =
        Box::new(DualEkf::new(common::msd_model(), config.clone()).unwrap());
    let mut fast: Box<dyn ParameterEstimator<f64>> = Box::new(
        SmallDualEkf::<f64, _, ConstantParameters, 2, 2, 1>::new(common::msd_model(), config)
            .unwrap(),
    );
    for (k, y) in p.traj.measurements.iter().enumerate() {
        let u = common::msd_force(k + 1, p.dt);
        general.step(&u, p.dt, y).unwrap();
        fast.step(&u, p.dt, y).unwrap();
        assert_close("msd theta", k, fast.params(), general.params());
        assert_close("msd x", k, fast.state(), general.state());
    }
    // And it did estimate: the stiffness within 2 % of the truth, as the
    // general filter does in `dual_joint.rs`.
    assert!((fast.params()[0] - common::MSD_K).abs() < 0.02 * common::MSD_K);
}

/// x' = x, y = x with four states: the innovation covariance is
/// `P⁻ + R`, diagonal, so its log-determinant is known in closed form.
#[derive(Debug, Clone)]
struct Still4;

impl Process<f64> for Still4 {
    fn dims(&self) -> Dims {
        Dims::states(4)
    }
    fn predict(
        &self,
        x: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        o: &mut [f64],
    ) -> kalman::Result<()> {
        o.copy_from_slice(x);
        Ok(())
    }
}
impl ProcessJacobian<f64> for Still4 {
    fn df_dx(
        &self,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut f: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        (0..4).for_each(|i| f[(i, i)] = 1.0);
        Ok(())
    }
}
impl Measurement<f64> for Still4 {
    fn measurement_dim(&self) -> usize {
        4
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        y.copy_from_slice(x);
        Ok(())
    }
}
impl MeasurementJacobian<f64> for Still4 {
    fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        (0..4).for_each(|i| h[(i, i)] = 1.0);
        Ok(())
    }
}

#[test]
fn the_log_likelihood_survives_a_determinant_below_the_normal_range() {
    // S = 2e-160 I: det S = 1.6e-639 and even Π L_ii = 4e-320 is
    // subnormal, so the fixed-size update takes its sum-of-logarithms
    // branch. Zero innovation: ln L = −½ (4 ln 2π + 4 ln 2e-160).
    let (p, r): (f64, f64) = (1e-160, 1e-160);
    let config = EkfConfig::new(vec![0.0; 4], diag(&[p; 4]), diag(&[0.0; 4]), diag(&[r; 4]));
    let expected = -0.5 * 4.0 * ((2.0 * std::f64::consts::PI).ln() + (p + r).ln());
    let mut general = Ekf::new(Still4, config.clone()).unwrap();
    for level in levels() {
        let mut fast = SmallEkf::<f64, Still4, 4, 4>::new(Still4, config.clone())
            .unwrap()
            .with_simd_level(level)
            .unwrap();
        let ll = fast.step(&[], 1.0, &[0.0; 4]).unwrap().log_likelihood;
        assert!(
            (ll - expected).abs() < 1e-12 * expected.abs(),
            "{level:?}: {ll} vs {expected}"
        );
    }
    let ll = general.step(&[], 1.0, &[0.0; 4]).unwrap().log_likelihood;
    assert!(
        (ll - expected).abs() < 1e-12 * expected.abs(),
        "general: {ll} vs {expected}"
    );
}
