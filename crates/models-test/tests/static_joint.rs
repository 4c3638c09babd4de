//! `SmallStaticJointEkf` (the joint EKF for static parameters with sparse
//! parameter Jacobians) against the general `JointEkf` on the dense faer
//! path: the same model, configuration and data give the same states,
//! parameters, full augmented covariances and diagnostics to 1e-10
//! (relative to the largest entry of each compared vector or matrix) over
//! thousands of steps, with frozen parameters, missing and masked
//! measurements, at every instruction-set level the CPU has; the same
//! errors, with nothing changed by a failed call; checkpoints that move
//! between the two; and the options the general filter does not have (the
//! innovation gate, the state-covariance reset), checked against their
//! definitions.

// The models index several arrays with the same loop variables.
#![allow(clippy::needless_range_loop)]

use kalman::discretize::Rk4;
use kalman::faer::linalg::solvers::DenseSolveCore;
use kalman::faer::{Mat, MatMut, MatRef, Side};
use kalman::small::{SimdLevel, SmallStaticJointEkf};
use kalman::{
    Bounds, CovarianceRepair, CovarianceUpdate, Dims, EkfCheckpoint, JointEkf, JointEkfConfig,
    KalmanError, Measurement, MeasurementJacobian, MeasurementParamJacobian, NisWindowConfig,
    NoiseAdaptation, ParameterEstimator, Process, ProcessJacobian, ProcessParamJacobian,
    StepReport, diag,
};
use models_test::KnotSpring;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------------------
// Comparison helpers.

/// `|a − b| ≤ tol · max |b|` entry by entry.
fn assert_close_tol(what: &str, step: usize, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b
        .iter()
        .fold(0.0_f64, |s, v| s.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what} step {step} [{i}]: static {x:e} vs general {y:e} (scale {scale:e})"
        );
    }
}

fn assert_close(what: &str, step: usize, a: &[f64], b: &[f64]) {
    assert_close_tol(what, step, a, b, 1e-10);
}

fn flat(m: MatRef<'_, f64>) -> Vec<f64> {
    (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| m[(i, j)]))
        .collect()
}

/// Reports agree: the counts exactly, NIS and log-likelihood relative to
/// their scale or the degrees of freedom (NIS ~ χ²(dof)).
fn assert_reports(step: usize, a: &StepReport<f64>, b: &StepReport<f64>) {
    assert_eq!(a.step, b.step);
    assert_eq!(a.dof, b.dof, "dof at step {step}");
    assert!(!a.gated && !a.covariance_repaired);
    let dof = b.dof as f64;
    for (what, x, y) in [
        ("nis", a.nis, b.nis),
        ("log-likelihood", a.log_likelihood, b.log_likelihood),
    ] {
        let scale = y.abs().max(dof);
        assert!(
            (x - y).abs() <= 1e-10 * scale,
            "{what} step {step}: {x:e} vs {y:e}"
        );
    }
    match (a.nis_window, b.nis_window) {
        (Some(wa), Some(wb)) => {
            assert_eq!(wa.consistency, wb.consistency, "window at step {step}");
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

/// The two filters agree on everything a user sees.
fn assert_same<M, const N: usize, const P: usize, const Z: usize, const MM: usize>(
    tag: &str,
    k: usize,
    fast: &SmallStaticJointEkf<f64, M, N, P, Z, MM>,
    general: &JointEkf<f64, M>,
) {
    assert_close(&format!("{tag} x"), k, fast.state(), general.state());
    assert_close(&format!("{tag} theta"), k, fast.params(), general.params());
    assert_close(
        &format!("{tag} P"),
        k,
        &flat(fast.augmented_covariance()),
        &flat(general.augmented().covariance()),
    );
    let (sf, sg) = (
        flat(fast.last_innovation_covariance()),
        flat(general.augmented().last_innovation_covariance()),
    );
    for (a, b) in sf.iter().zip(&sg) {
        assert_eq!(a.is_nan(), b.is_nan(), "{tag}: missing pattern of S at {k}");
    }
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect::<Vec<_>>()
    };
    assert_close(&format!("{tag} S"), k, &finite(&sf), &finite(&sg));
}

// ---------------------------------------------------------------------------
// The knot-spring reference problem: N = 2, K = 14 knots (P = 16), MM = 2.

const KNOTS: usize = 14;
type Spring = Rk4<f64, KnotSpring<f64>>;

fn spring() -> Spring {
    Rk4::new(KnotSpring::new(1.0, -1.5, 1.5, KNOTS).unwrap())
}

/// A hardening spring `g(x) = 30 x + 20 x³`, damping 0.6, load-cell gain 1.2.
fn spring_truth(model: &Spring) -> Vec<f64> {
    let m = model.inner();
    let mut th: Vec<f64> = (0..KNOTS)
        .map(|i| {
            let x = m.knot(i);
            30.0 * x + 20.0 * x * x * x
        })
        .collect();
    th.extend([0.6, 1.2]);
    th
}

/// Inputs and noisy measurements of the spring at its truth, with missing
/// components now and then and a gap.
fn spring_data(model: &Spring, steps: usize, seed: u64) -> Vec<([f64; 1], [f64; 2])> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let th = spring_truth(model);
    let dt = 0.01;
    let mut x = [0.2, 0.0];
    let mut next = [0.0; 2];
    let mut y = [0.0; 2];
    (0..steps)
        .map(|k| {
            let t = k as f64 * dt;
            let u = [25.0 * (1.3 * t).sin() + 12.0 * (3.1 * t).sin()];
            model.predict(&x, &th, &u, dt, &mut next).unwrap();
            x = [
                next[0] + 1e-5 * rng.random_range(-1.0..1.0),
                next[1] + 1e-3 * rng.random_range(-1.0..1.0),
            ];
            model.measure(&x, &th, &mut y).unwrap();
            let mut yk = [
                y[0] + 1e-3 * rng.random_range(-1.0..1.0),
                y[1] + 0.1 * rng.random_range(-1.0..1.0),
            ];
            if k % 9 == 4 {
                yk[k % 2] = f64::NAN;
            }
            if (500..520).contains(&k) {
                yk = [f64::NAN; 2];
            }
            (u, yk)
        })
        .collect()
}

fn spring_config(model: &Spring) -> JointEkfConfig<f64> {
    let p = model.inner().knots() + 2;
    // A correlated initial parameter covariance: neighbouring knots move
    // together.
    let p_theta0 = Mat::from_fn(p, p, |i, j| {
        if i == j {
            if i < KNOTS { 400.0 } else { 0.1 }
        } else if i < KNOTS && j < KNOTS && i.abs_diff(j) == 1 {
            120.0
        } else {
            0.0
        }
    });
    let mut theta0: Vec<f64> = (0..KNOTS).map(|i| 25.0 * model.inner().knot(i)).collect();
    theta0.extend([0.3, 1.0]);
    JointEkfConfig::new(
        vec![0.0, 0.0],
        diag(&[0.1, 0.1]),
        diag(&[1e-9, 1e-6]),
        diag(&[1e-6, 1e-2]),
        theta0,
        p_theta0,
        diag(&vec![1e-8; p]),
    )
}

#[test]
fn the_knot_spring_agrees_with_the_general_joint_ekf() {
    let model = spring();
    let run = spring_data(&model, 4000, 11);
    let dt = 0.01;
    let lo = vec![-1e3; KNOTS + 2];
    let mut hi = vec![1e3; KNOTS + 2];
    hi[KNOTS] = 5.0;
    for form in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
        let config = spring_config(&model)
            .with_covariance_update(form)
            .with_nis_window(NisWindowConfig::new(50))
            .with_bounds(Bounds::new(lo.clone(), hi.clone()).unwrap());
        let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
        type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
        let mut fast: Vec<Fast> = levels()
            .into_iter()
            .map(|l| {
                Fast::new(model.clone(), config.clone())
                    .unwrap()
                    .with_simd_level(l)
                    .unwrap()
            })
            .collect();
        let mut widest = 0;
        for (k, (u, y)) in run.iter().enumerate() {
            // Freeze a stretch of knots and the damping for a while.
            if k == 1500 || k == 2500 {
                let mut frozen = [false; KNOTS + 2];
                if k == 1500 {
                    frozen[3..9].iter_mut().for_each(|f| *f = true);
                    frozen[KNOTS] = true;
                }
                general.set_frozen_params(&frozen).unwrap();
                for f in &mut fast {
                    f.set_frozen_params(&frozen).unwrap();
                }
            }
            // Masked components now and then; every third step as a
            // separate predict and update.
            let mask = [true, k % 13 != 6];
            let rg = if k % 3 == 0 {
                general.step_masked(u, dt, y, Some(&mask)).unwrap()
            } else {
                general.step(u, dt, y).unwrap()
            };
            for f in &mut fast {
                let rf = match k % 3 {
                    0 => f.step_masked(u, dt, y, Some(&mask)).unwrap(),
                    1 => {
                        f.predict(u, dt).unwrap();
                        f.update(y).unwrap()
                    }
                    _ => f.step(u, dt, y).unwrap(),
                };
                assert_reports(k, &rf, &rg);
                let tag = format!("spring {form:?} {:?}", f.simd_level());
                assert_same(&tag, k, f, &general);
                widest = widest.max(f.active_process_params().len());
                assert!(f.active_process_params().len() <= 5);
                assert!(f.active_measurement_params().len() <= 3);
            }
        }
        // The parameters were learnt (the test is not trivially passing on
        // a filter that does nothing).
        let truth = spring_truth(&model);
        let th = general.params();
        assert!((th[KNOTS + 1] - truth[KNOTS + 1]).abs() < 0.05, "{th:?}");
        assert!(widest >= 3);
    }
}

// ---------------------------------------------------------------------------
// A wide model at the sizes the filter is for: N = 20 states, P = 70
// parameters (64 knots of a function of x₀, 6 scale factors), MM = 6.

const WN: usize = 20;
const WK: usize = 64;
const WS: usize = 6;
const WP: usize = WK + WS;
const WZ: usize = WN + WP;
const WM: usize = 6;

/// `f = A x + b g(x₀) + Σ_s θ_{K+s} C[:, s] sin x_s + e u`,
/// `h = H x + 0.3 θ_{P−1} x_{0..m} + [g(x₁), 0, …]`, with `g` piecewise
/// linear on 64 knots over [−2, 2] (values θ₀…θ₆₃): eight active columns
/// of ∂f/∂θ per step, three of ∂h/∂θ.
#[derive(Debug, Clone)]
struct Wide {
    a: Mat<f64>,
    b: Vec<f64>,
    c: Mat<f64>,
    e: Vec<f64>,
    h: Mat<f64>,
    writes_every_entry: bool,
}

const W_LO: f64 = -2.0;
const W_SPACING: f64 = 4.0 / (WK - 1) as f64;

fn segment(x: f64) -> (usize, f64) {
    let r = (x - W_LO) / W_SPACING;
    let i = if r > 0.0 {
        (r.floor() as usize).min(WK - 2)
    } else {
        0
    };
    (i, r - i as f64)
}

fn table(x: f64, th: &[f64]) -> (f64, f64) {
    let (i, w) = segment(x);
    (
        th[i] + w * (th[i + 1] - th[i]),
        (th[i + 1] - th[i]) / W_SPACING,
    )
}

impl Wide {
    fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut r = |s: f64| rng.random_range(-s..s);
        let scale = 0.3 / (WN as f64).sqrt();
        let a = Mat::from_fn(WN, WN, |i, j| {
            (if i == j { 0.7 } else { 0.0 }) + scale * r(1.0)
        });
        let b = (0..WN).map(|_| r(0.3)).collect();
        let c = Mat::from_fn(WN, WS, |_, _| r(0.05));
        let e = (0..WN).map(|i| if i < 2 { 0.8 } else { r(0.3) }).collect();
        let h = Mat::from_fn(WM, WN, |_, _| r(1.0));
        Self {
            a,
            b,
            c,
            e,
            h,
            writes_every_entry: false,
        }
    }

    fn truth() -> Vec<f64> {
        let mut th: Vec<f64> = (0..WK)
            .map(|i| {
                let x = W_LO + W_SPACING * i as f64;
                0.2 * (1.5 * x).sin()
            })
            .collect();
        th.extend([0.5, -0.4, 0.3, 0.8, -0.6, 1.1]);
        th
    }
}

impl Process<f64> for Wide {
    fn dims(&self) -> Dims {
        Dims {
            states: WN,
            params: WP,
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
        let (g, _) = table(x[0], th);
        for i in 0..WN {
            let mut v: f64 = (0..WN).map(|j| self.a[(i, j)] * x[j]).sum();
            v += self.b[i] * g + self.e[i] * u[0];
            for s in 0..WS {
                v += th[WK + s] * self.c[(i, s)] * x[s].sin();
            }
            o[i] = v;
        }
        Ok(())
    }
}

impl ProcessJacobian<f64> for Wide {
    fn df_dx(
        &self,
        x: &[f64],
        th: &[f64],
        _: &[f64],
        _: f64,
        mut f: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        let (_, slope) = table(x[0], th);
        for j in 0..WN {
            for i in 0..WN {
                f[(i, j)] = self.a[(i, j)];
            }
        }
        for i in 0..WN {
            f[(i, 0)] += self.b[i] * slope;
            for s in 0..WS {
                f[(i, s)] += th[WK + s] * self.c[(i, s)] * x[s].cos();
            }
        }
        Ok(())
    }
}

impl ProcessParamJacobian<f64> for Wide {
    fn df_dtheta(
        &self,
        x: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut g: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        if self.writes_every_entry {
            for j in 0..WP {
                for i in 0..WN {
                    g[(i, j)] = 0.0;
                }
            }
        }
        let (k, w) = segment(x[0]);
        for i in 0..WN {
            g[(i, k)] = self.b[i] * (1.0 - w);
            g[(i, k + 1)] = self.b[i] * w;
            for s in 0..WS {
                g[(i, WK + s)] = self.c[(i, s)] * x[s].sin();
            }
        }
        Ok(())
    }
    fn writes_every_jacobian_entry(&self) -> bool {
        self.writes_every_entry
    }
}

impl Measurement<f64> for Wide {
    fn measurement_dim(&self) -> usize {
        WM
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        for (k, yk) in y.iter_mut().enumerate() {
            *yk = (0..WN).map(|j| self.h[(k, j)] * x[j]).sum::<f64>() + 0.3 * th[WP - 1] * x[k];
        }
        y[0] += table(x[1], th).0;
        Ok(())
    }
}

impl MeasurementJacobian<f64> for Wide {
    fn dh_dx(&self, x: &[f64], th: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        for j in 0..WN {
            for k in 0..WM {
                h[(k, j)] = self.h[(k, j)];
            }
        }
        for k in 0..WM {
            h[(k, k)] += 0.3 * th[WP - 1];
        }
        h[(0, 1)] += table(x[1], th).1;
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for Wide {
    fn dh_dtheta(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        for k in 0..WM {
            h[(k, WP - 1)] = 0.3 * x[k];
        }
        let (i, w) = segment(x[1]);
        h[(0, i)] = 1.0 - w;
        h[(0, i + 1)] = w;
        Ok(())
    }
}

fn wide_data(model: &Wide, steps: usize, seed: u64) -> Vec<([f64; 1], Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let th = Wide::truth();
    let mut x = vec![0.0; WN];
    let mut next = vec![0.0; WN];
    let mut y = vec![0.0; WM];
    (0..steps)
        .map(|k| {
            let t = k as f64;
            let u = [0.9 * (0.05 * t).sin() + 0.4 * (0.23 * t).cos()];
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
                yk[k % WM] = f64::NAN;
            }
            if (300..310).contains(&k) {
                yk.iter_mut().for_each(|v| *v = f64::NAN);
            }
            (u, yk)
        })
        .collect()
}

fn wide_config() -> JointEkfConfig<f64> {
    let p_theta0 = Mat::from_fn(WP, WP, |i, j| {
        if i == j {
            0.05
        } else if i < WK && j < WK && i.abs_diff(j) == 1 {
            0.02
        } else {
            0.0
        }
    });
    JointEkfConfig::new(
        vec![0.0; WN],
        diag(&[1.0; WN]),
        diag(&[1e-4; WN]),
        diag(&[2.5e-3; WM]),
        vec![0.0; WP],
        p_theta0,
        diag(&[1e-8; WP]),
    )
}

type WideFast = SmallStaticJointEkf<f64, Wide, WN, WP, WZ, WM>;

#[test]
fn the_wide_model_agrees_with_the_general_joint_ekf_at_the_rail_sizes() {
    let model = Wide::new(5);
    let run = wide_data(&model, 3000, 6);
    for form in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
        let config = wide_config().with_covariance_update(form);
        let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
        let mut eight = 0;
        let mut fast: Vec<Box<WideFast>> = levels()
            .into_iter()
            .map(|l| {
                let mut m = model.clone();
                // One copy trusts the model to write every entry.
                m.writes_every_entry = l == SimdLevel::Baseline;
                Box::new(
                    WideFast::new(m, config.clone())
                        .unwrap()
                        .with_simd_level(l)
                        .unwrap(),
                )
            })
            .collect();
        for (k, (u, y)) in run.iter().enumerate() {
            if k == 1000 || k == 2000 {
                let frozen: Vec<bool> = (0..WP)
                    .map(|i| k == 1000 && (i % 5 == 0 || i == WP - 2))
                    .collect();
                general.set_frozen_params(&frozen).unwrap();
                for f in &mut fast {
                    f.set_frozen_params(&frozen).unwrap();
                }
            }
            let rg = general.step(u, 1.0, y).unwrap();
            for f in &mut fast {
                let rf = f.step(u, 1.0, y).unwrap();
                assert_reports(k, &rf, &rg);
                assert_same(
                    &format!("wide {form:?} {:?}", f.simd_level()),
                    k,
                    &**f,
                    &general,
                );
                // Two knots of g(x₀) and the scale factors (whose columns
                // are zero while x_s = 0, at the start).
                let active = f.active_process_params().len();
                assert!(active <= 2 + WS);
                eight += usize::from(active == 2 + WS);
                if rf.dof > 0 {
                    // The measured scale, two knots of g(x₁) (one if x₁
                    // sits on a knot).
                    assert!((2..=3).contains(&f.active_measurement_params().len()));
                }
            }
        }
        assert!(eight > 2900 * levels().len(), "{eight}");
    }
}

// ---------------------------------------------------------------------------
// Errors: the general path's, and a failed call changes nothing.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    None,
    F,
    Fx,
    Ftheta,
    H,
    Hx,
    Htheta,
    ModelError,
}

/// The spring with a fault injected on request (shared by the clones the
/// filters own).
#[derive(Clone)]
struct Faulty {
    inner: Spring,
    fault: std::rc::Rc<std::cell::Cell<Fault>>,
}

impl Faulty {
    fn is(&self, f: Fault) -> bool {
        self.fault.get() == f
    }
}

impl Process<f64> for Faulty {
    fn dims(&self) -> Dims {
        self.inner.dims()
    }
    fn predict(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        dt: f64,
        o: &mut [f64],
    ) -> kalman::Result<()> {
        if self.is(Fault::ModelError) {
            return Err(KalmanError::Model("injected".into()));
        }
        self.inner.predict(x, th, u, dt, o)?;
        if self.is(Fault::F) {
            o[1] = f64::NAN;
        }
        Ok(())
    }
}
impl ProcessJacobian<f64> for Faulty {
    fn df_dx(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        dt: f64,
        mut f: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        self.inner.df_dx(x, th, u, dt, f.as_mut())?;
        if self.is(Fault::Fx) {
            f[(1, 0)] = f64::INFINITY;
        }
        Ok(())
    }
}
impl ProcessParamJacobian<f64> for Faulty {
    fn df_dtheta(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        dt: f64,
        mut g: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        self.inner.df_dtheta(x, th, u, dt, g.as_mut())?;
        if self.is(Fault::Ftheta) {
            g[(1, 9)] = f64::NAN;
        }
        Ok(())
    }
}
impl Measurement<f64> for Faulty {
    fn measurement_dim(&self) -> usize {
        2
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        self.inner.measure(x, th, y)?;
        if self.is(Fault::H) {
            y[1] = f64::NAN;
        }
        Ok(())
    }
}
impl MeasurementJacobian<f64> for Faulty {
    fn dh_dx(&self, x: &[f64], th: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        self.inner.dh_dx(x, th, h.as_mut())?;
        if self.is(Fault::Hx) {
            h[(1, 1)] = f64::NAN;
        }
        Ok(())
    }
}
impl MeasurementParamJacobian<f64> for Faulty {
    fn dh_dtheta(&self, x: &[f64], th: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        self.inner.dh_dtheta(x, th, h.as_mut())?;
        if self.is(Fault::Htheta) {
            h[(0, 5)] = f64::NAN;
        }
        Ok(())
    }
}

type FaultyFast = SmallStaticJointEkf<f64, Faulty, 2, 16, 18, 2>;

#[test]
fn errors_are_the_general_paths_and_change_nothing() {
    let spring = spring();
    let model = Faulty {
        inner: spring.clone(),
        fault: std::rc::Rc::new(std::cell::Cell::new(Fault::None)),
    };
    let run = spring_data(&spring, 400, 21);
    let dt = 0.01;
    let config = spring_config(&spring).with_nis_window(NisWindowConfig::new(10));
    let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
    let mut fast = FaultyFast::new(model.clone(), config).unwrap();
    for (u, y) in &run[..100] {
        general.step(u, dt, y).unwrap();
        fast.step(u, dt, y).unwrap();
    }
    let (u, y) = run[100];
    type Call =
        fn(&mut dyn ParameterEstimator<f64>, &[f64], &[f64]) -> kalman::Result<StepReport<f64>>;
    let step: Call = |f, u, y| f.step(u, 0.01, y);
    type Expected = Box<dyn Fn(&KalmanError) -> bool>;
    let cases: Vec<(&str, Fault, Call, Expected)> = vec![
        (
            "short u",
            Fault::None,
            |f, _, y| f.step(&[], 0.01, y),
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::DimensionMismatch {
                        what: "input u",
                        expected: 1,
                        found: 0
                    }
                )
            }),
        ),
        (
            "NaN u",
            Fault::None,
            |f, _, y| f.step(&[f64::NAN], 0.01, y),
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "input u",
                        index: 0
                    }
                )
            }),
        ),
        (
            "NaN dt",
            Fault::None,
            |f, u, y| f.step(u, f64::NAN, y),
            Box::new(|e| matches!(e, KalmanError::NonFinite { what: "dt", .. })),
        ),
        (
            "infinite dt",
            Fault::None,
            |f, u, y| f.step(u, f64::INFINITY, y),
            Box::new(|e| matches!(e, KalmanError::NonFinite { what: "dt", .. })),
        ),
        (
            "long y",
            Fault::None,
            |f, u, _| f.step(u, 0.01, &[0.0; 3]),
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::DimensionMismatch {
                        what: "measurement y",
                        expected: 2,
                        found: 3
                    }
                )
            }),
        ),
        (
            "f(x)",
            Fault::F,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "process model output f(x)",
                        index: 1
                    }
                )
            }),
        ),
        (
            "df/dx",
            Fault::Fx,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "process Jacobian df/dx",
                        index: 1
                    }
                )
            }),
        ),
        (
            "df/dθ",
            Fault::Ftheta,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "process Jacobian df/dx",
                        index: 1
                    }
                )
            }),
        ),
        (
            "h(x)",
            Fault::H,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "measurement model output h(x)",
                        index: 1
                    }
                )
            }),
        ),
        (
            "dh/dx",
            Fault::Hx,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "measurement Jacobian dh/dx",
                        index: 1
                    }
                )
            }),
        ),
        (
            "dh/dθ",
            Fault::Htheta,
            step,
            Box::new(|e| {
                matches!(
                    e,
                    KalmanError::NonFinite {
                        what: "measurement Jacobian dh/dx",
                        index: 0
                    }
                )
            }),
        ),
        (
            "model error",
            Fault::ModelError,
            step,
            Box::new(|e| matches!(e, KalmanError::Model(_))),
        ),
    ];
    for (name, fault, call, expected) in &cases {
        let (before_f, before_g) = (fast.checkpoint(), general.checkpoint());
        let innovation = general.last_innovation().to_vec();
        model.fault.set(*fault);
        let ef = call(&mut fast, &u, &y).unwrap_err();
        let eg = call(&mut general, &u, &y).unwrap_err();
        model.fault.set(Fault::None);
        assert_eq!(ef, eg, "{name}");
        assert!(expected(&ef), "{name}: {ef:?}");
        assert_eq!(fast.checkpoint(), before_f, "{name}: the filter changed");
        assert_eq!(general.checkpoint(), before_g, "{name}");
        if *fault == Fault::None
            || matches!(
                fault,
                Fault::F | Fault::Fx | Fault::Ftheta | Fault::ModelError
            )
        {
            // Failed before the innovation: the last one is kept.
            assert_close("innovation", 0, fast.last_innovation(), &innovation);
        }
    }
    // The separate calls: the same checks, and the same errors.
    let before = fast.checkpoint();
    assert!(matches!(
        fast.predict(&[1.0, 2.0], dt),
        Err(KalmanError::DimensionMismatch {
            what: "input u",
            ..
        })
    ));
    assert!(matches!(
        fast.update(&[0.0]),
        Err(KalmanError::DimensionMismatch {
            what: "measurement y",
            ..
        })
    ));
    assert!(matches!(
        fast.step_masked(&u, dt, &y, Some(&[true])),
        Err(KalmanError::DimensionMismatch {
            what: "measurement mask",
            ..
        })
    ));
    model.fault.set(Fault::H);
    assert!(fast.update(&y).is_err());
    model.fault.set(Fault::None);
    assert_eq!(fast.checkpoint(), before);

    // A covariance that makes S indefinite: NotPositiveDefinite naming the
    // step and the component, in both, and nothing changes.
    let mut bad = fast.checkpoint();
    bad.p.data.iter_mut().enumerate().for_each(|(i, v)| {
        *v = if i % 19 == 0 { -1.0 } else { 0.0 };
    });
    fast.restore(&bad).unwrap();
    general.restore(&bad).unwrap();
    let ef = fast.step(&u, dt, &y).unwrap_err();
    let eg = general.step(&u, dt, &y).unwrap_err();
    assert_eq!(ef, eg);
    assert!(
        matches!(
            ef,
            KalmanError::NotPositiveDefinite {
                what: "innovation covariance",
                step: 101,
                component: 0
            }
        ),
        "{ef:?}"
    );
    assert_eq!(fast.checkpoint(), bad);
    // An innovation covariance that overflows.
    let mut huge = before.clone();
    huge.p.data.iter_mut().enumerate().for_each(|(i, v)| {
        if i % 19 == 0 {
            *v = 1e307;
        }
    });
    fast.restore(&huge).unwrap();
    let ef = fast.step(&u, dt, &y).unwrap_err();
    assert!(
        matches!(
            ef,
            KalmanError::NonFinite {
                what: "innovation covariance",
                ..
            }
        ),
        "{ef:?}"
    );
    assert_eq!(fast.checkpoint(), huge);

    // Back to the good state: the filters continue together.
    fast.restore(&before).unwrap();
    general.restore(&before).unwrap();
    for (k, (u, y)) in run[100..200].iter().enumerate() {
        let a = fast.step(u, dt, y).unwrap();
        let b = general.step(u, dt, y).unwrap();
        assert_reports(k, &a, &b);
        assert_same("after errors", k, &fast, &general);
    }
}

#[test]
fn the_configuration_is_validated_with_typed_errors() {
    let model = spring();
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let good = spring_config(&model);
    assert!(Fast::new(model.clone(), good.clone()).is_ok());
    let field = |r: kalman::Result<Fast>| match r {
        Err(KalmanError::InvalidConfig { field, .. }) => field,
        other => panic!("expected InvalidConfig, got {:?}", other.map(|_| ())),
    };
    // Sizes.
    assert_eq!(
        field(
            SmallStaticJointEkf::<f64, Spring, 2, 16, 19, 2>::new(model.clone(), good.clone())
                .map(|_| unreachable!())
        ),
        "Z"
    );
    assert!(matches!(
        SmallStaticJointEkf::<f64, Spring, 3, 15, 18, 2>::new(model.clone(), good.clone())
            .map(|_| ()),
        Err(KalmanError::DimensionMismatch {
            what: "model states (fast filter size N)",
            expected: 3,
            found: 2
        })
    ));
    assert!(matches!(
        SmallStaticJointEkf::<f64, Spring, 2, 16, 18, 3>::new(model.clone(), good.clone())
            .map(|_| ()),
        Err(KalmanError::DimensionMismatch {
            what: "model measurements (fast filter size MM)",
            ..
        })
    ));
    // What this filter does not do.
    let mut c = good.clone();
    c.q_theta[(3, 4)] = 1e-9;
    c.q_theta[(4, 3)] = 1e-9;
    assert_eq!(field(Fast::new(model.clone(), c)), "q_theta");
    let c = good
        .clone()
        .with_noise_adaptation(NoiseAdaptation::AdaptiveQ { alpha: 0.98 });
    assert_eq!(field(Fast::new(model.clone(), c)), "noise_adaptation");
    let c = good
        .clone()
        .with_covariance_repair(CovarianceRepair::EigenvalueFloor { min_variance: 1e-9 });
    assert_eq!(field(Fast::new(model.clone(), c)), "covariance_repair");
    // What the general filter checks, the same way.
    let broken: Vec<JointEkfConfig<f64>> = vec![
        {
            let mut c = good.clone();
            c.x0[1] = f64::NAN;
            c
        },
        {
            let mut c = good.clone();
            c.theta0.pop();
            c
        },
        {
            let mut c = good.clone();
            c.p_theta0[(0, 1)] += 1.0;
            c
        },
        {
            let mut c = good.clone();
            c.p_x0 = diag(&[1.0, 1.0, 1.0]);
            c
        },
        {
            let mut c = good.clone();
            c.r[(1, 1)] = -1.0;
            c
        },
        {
            let mut c = good.clone();
            c.q_x[(0, 0)] = f64::INFINITY;
            c
        },
        good.clone()
            .with_bounds(Bounds::new(vec![0.0; 3], vec![1.0; 3]).unwrap()),
        good.clone().with_nis_window(NisWindowConfig::new(0)),
    ];
    for c in broken {
        let a = Fast::new(model.clone(), c.clone()).map(|_| ()).unwrap_err();
        let b = JointEkf::new(model.clone(), c).map(|_| ()).unwrap_err();
        assert_eq!(a, b);
    }
    // The gate and the frozen set.
    let f = Fast::new(model.clone(), good.clone()).unwrap();
    for g in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let f = Fast::new(model.clone(), good.clone()).unwrap();
        assert!(matches!(
            f.with_innovation_gate(g).map(|_| ()),
            Err(KalmanError::InvalidConfig {
                field: "innovation_gate",
                ..
            })
        ));
    }
    let mut f = f.with_innovation_gate(9.2).unwrap();
    assert_eq!(f.innovation_gate(), Some(9.2));
    f.set_innovation_gate(None).unwrap();
    assert_eq!(f.innovation_gate(), None);
    assert!(matches!(
        f.set_frozen_params(&[true; 3]),
        Err(KalmanError::DimensionMismatch {
            what: "frozen parameters",
            expected: 16,
            found: 3
        })
    ));
}

// ---------------------------------------------------------------------------
// The covariance stays exactly symmetric and positive semi-definite.

fn eigen_range(p: MatRef<'_, f64>) -> (f64, f64) {
    let n = p.nrows();
    let m = Mat::from_fn(n, n, |i, j| p[(i, j)]);
    let ev = m.self_adjoint_eigenvalues(Side::Lower).unwrap();
    (ev[0], ev[n - 1])
}

#[test]
fn the_covariance_stays_exactly_symmetric_and_positive_semi_definite() {
    let model = Wide::new(8);
    let run = wide_data(&model, 6000, 9);
    for form in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
        let mut f = Box::new(
            WideFast::new(model.clone(), wide_config().with_covariance_update(form))
                .unwrap()
                .with_innovation_gate(16.8)
                .unwrap(),
        );
        let (mut gated, mut worst) = (0, f64::INFINITY);
        for (k, (u, y)) in run.iter().enumerate() {
            if k == 2000 || k == 3000 {
                let frozen: Vec<bool> = (0..WP).map(|i| k == 2000 && i % 2 == 0).collect();
                f.set_frozen_params(&frozen).unwrap();
            }
            let mut y = y.clone();
            if k % 97 == 50 {
                y[k % WM] += 40.0; // an outlier for the gate
            }
            let r = if k % 5 == 0 {
                f.predict(u, 1.0).unwrap();
                f.update(&y).unwrap()
            } else {
                f.step(u, 1.0, &y).unwrap()
            };
            gated += usize::from(r.gated);
            let p = f.augmented_covariance();
            for j in 0..WZ {
                for i in 0..j {
                    assert_eq!(
                        p[(i, j)].to_bits(),
                        p[(j, i)].to_bits(),
                        "({i}, {j}) at {k}"
                    );
                }
            }
            if k % 300 == 299 {
                let (lo, hi) = eigen_range(p);
                assert!(hi > 0.0);
                worst = worst.min(lo / hi);
            }
        }
        assert!(worst > -1e-13, "{form:?}: λ_min/λ_max = {worst:e}");
        println!("{form:?}: worst λ_min/λ_max {worst:e}, {gated} gated steps");
        // 62 outliers, a few on components that step misses.
        assert!(gated >= 45, "{gated} gated steps");
    }
}

// ---------------------------------------------------------------------------
// The innovation gate, against its definition.

/// The dense definition of a gated update from the prior `(z, P)`:
/// `S = H P Hᵀ + R`, `c = NIS/gate`, `S' = H P Hᵀ + c R`,
/// `K = P Hᵀ S'⁻¹` with the parameter rows zeroed, `z⁺ = z + K d`,
/// `P⁺ = P − K H P − P Hᵀ Kᵀ + K S' Kᵀ`. Returns `(z⁺, P⁺, NIS, S)`.
fn gated_reference(
    model: &Spring,
    z: &[f64],
    p: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    y: &[f64],
    gate: f64,
) -> (Vec<f64>, Mat<f64>, f64, Mat<f64>) {
    let (n, zz, m) = (2, z.len(), y.len());
    let (x, th) = z.split_at(n);
    let mut yhat = vec![0.0; m];
    model.measure(x, th, &mut yhat).unwrap();
    let mut h = Mat::<f64>::zeros(m, zz);
    model
        .dh_dx(x, th, h.as_mut().submatrix_mut(0, 0, m, n))
        .unwrap();
    model
        .dh_dtheta(x, th, h.as_mut().submatrix_mut(0, n, m, zz - n))
        .unwrap();
    let d = Mat::from_fn(m, 1, |i, _| y[i] - yhat[i]);
    let hph = &h * p * h.transpose();
    let s = &hph + r;
    let s_inv = s.as_ref().llt(Side::Lower).unwrap().inverse();
    let nis = (d.transpose() * &s_inv * &d)[(0, 0)];
    let c = nis / gate;
    let s2 = &hph + r * kalman::faer::Scale(c);
    let s2_inv = s2.as_ref().llt(Side::Lower).unwrap().inverse();
    let mut k = p * h.transpose() * s2_inv;
    for i in n..zz {
        for a in 0..m {
            k[(i, a)] = 0.0;
        }
    }
    let dz = &k * &d;
    let z1 = (0..zz).map(|i| z[i] + dz[(i, 0)]).collect();
    let khp = &k * &h * p;
    let p1 = p - &khp - khp.transpose() + &k * &s2 * k.transpose();
    (z1, p1, nis, s)
}

#[test]
fn a_gated_step_is_bounded_and_does_not_move_the_parameters() {
    let model = spring();
    let run = spring_data(&model, 600, 31);
    let dt = 0.01;
    let gate = 9.21; // χ²(2), 99 %
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let config = spring_config(&model);
    let mut f = Fast::new(model.clone(), config.clone())
        .unwrap()
        .with_innovation_gate(gate)
        .unwrap();
    let mut plain = Fast::new(model.clone(), config).unwrap();
    for (u, y) in &run[..400] {
        f.step(u, dt, y).unwrap();
    }
    // Below the gate a step is the ungated step, bit for bit.
    plain.restore(&f.checkpoint()).unwrap();
    let (u, y) = run[400];
    let (a, b) = (f.step(&u, dt, &y).unwrap(), plain.step(&u, dt, &y).unwrap());
    assert!(!a.gated && a.nis < gate);
    assert_eq!(a, b);
    assert_eq!(f.checkpoint(), plain.checkpoint());

    for outlier in [0.05, 10.0, 1e4] {
        let saved = f.checkpoint();
        let (u, y) = run[401];
        f.predict(&u, dt).unwrap();
        plain.restore(&f.checkpoint()).unwrap();
        let z: Vec<f64> = f.state().iter().chain(f.params()).copied().collect();
        let p = f.augmented_covariance().to_owned();
        let wild = [y[0] + outlier, y[1]];
        let report = f.update(&wild).unwrap();
        let (z1, p1, nis, s) =
            gated_reference(&model, &z, p.as_ref(), f.measurement_noise(), &wild, gate);
        assert!(report.gated, "outlier {outlier}: NIS {}", report.nis);
        assert!((report.nis - nis).abs() <= 1e-9 * nis);
        // The parameters do not move (not a bit); the rest is the definition.
        assert_eq!(f.params(), &z[2..]);
        assert_close(
            &format!("gated x, outlier {outlier}"),
            0,
            f.state(),
            &z1[..2],
        );
        assert_close(
            &format!("gated P, outlier {outlier}"),
            0,
            &flat(f.augmented_covariance()),
            &flat(p1.as_ref()),
        );
        assert_close(
            "reported S",
            0,
            &flat(f.last_innovation_covariance()),
            &flat(s.as_ref()),
        );
        // The bound: |Δx_i| ≤ √(P⁻_ii · gate · λ_max(R⁻¹ S)).
        let r = f.measurement_noise();
        let scaled = Mat::from_fn(2, 2, |i, j| s[(i, j)] / (r[(i, i)] * r[(j, j)]).sqrt());
        let kappa = eigen_range(scaled.as_ref()).1;
        let mut moved = 0.0_f64;
        for i in 0..2 {
            let dx = (f.state()[i] - z[i]).abs();
            let bound = (p[(i, i)] * gate * kappa).sqrt();
            assert!(dx <= bound, "x[{i}] moved {dx:e}, bound {bound:e}");
            moved = moved.max(dx / p[(i, i)].sqrt());
        }
        // Ungated, the same measurement moves the state much further.
        plain.update(&wild).unwrap();
        let plain_moved = (0..2)
            .map(|i| (plain.state()[i] - z[i]).abs() / p[(i, i)].sqrt())
            .fold(0.0, f64::max);
        assert!(plain_moved > 2.0 * moved, "{plain_moved} vs {moved}");
        assert!(plain.params() != &z[2..]);
        f.restore(&saved).unwrap();
    }

    // Through steps: every gated step holds θ; the filter carries on.
    let mut held = 0;
    for (k, (u, y)) in run[400..].iter().enumerate() {
        let before = f.params().to_vec();
        let mut y = *y;
        if k % 20 == 7 {
            y[0] += 1.0;
        }
        let r = f.step(u, dt, &y).unwrap();
        if r.gated {
            held += 1;
            assert_eq!(f.params(), &before[..]);
        }
    }
    assert!(held >= 10, "{held}");
}

// ---------------------------------------------------------------------------
// The state-covariance reset.

#[test]
fn reset_state_covariance_sets_p_xx_clears_the_cross_terms_and_keeps_the_rest() {
    let model = spring();
    let run = spring_data(&model, 700, 41);
    let dt = 0.01;
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let config = spring_config(&model);
    let mut f = Fast::new(model.clone(), config.clone()).unwrap();
    for (u, y) in &run[..300] {
        f.step(u, dt, y).unwrap();
    }
    let before = f.checkpoint();
    let p0 = f.augmented_covariance().to_owned();
    assert!((0..2).any(|i| (2..18).any(|j| p0[(i, j)] != 0.0)));
    // Refused, and nothing changes.
    let bad: Vec<(Mat<f64>, &str)> = vec![
        (diag(&[1.0, 1.0, 1.0]), "size"),
        (
            Mat::from_fn(2, 2, |i, j| if i == j { f64::NAN } else { 0.0 }),
            "NaN",
        ),
        (
            Mat::from_fn(2, 2, |i, j| [[1.0, 0.5], [0.4, 1.0]][i][j]),
            "asymmetric",
        ),
        (diag(&[1.0, 0.0]), "zero variance"),
        (diag(&[-1.0, 1.0]), "negative variance"),
    ];
    for (m, what) in &bad {
        assert!(f.reset_state_covariance(m.as_ref()).is_err(), "{what}");
        assert_eq!(f.checkpoint(), before, "{what}");
    }
    let px = Mat::from_fn(2, 2, |i, j| [[0.5, 0.1], [0.1, 2.0]][i][j]);
    f.reset_state_covariance(px.as_ref()).unwrap();
    let p = f.augmented_covariance();
    for j in 0..18 {
        for i in 0..18 {
            let want = match (i < 2, j < 2) {
                (true, true) => px[(i, j)],
                (false, false) => p0[(i, j)],
                _ => 0.0,
            };
            assert_eq!(p[(i, j)].to_bits(), want.to_bits(), "({i}, {j})");
        }
    }
    assert_eq!(f.state(), &before.x[..2]);
    assert_eq!(f.params(), &before.x[2..]);
    assert_eq!(f.steps(), before.step);
    // It is the filter with that covariance: the general one restored from
    // its checkpoint continues the same.
    let mut general = JointEkf::new(model.clone(), config).unwrap();
    general.restore(&f.checkpoint()).unwrap();
    for (k, (u, y)) in run[300..].iter().enumerate() {
        let a = f.step(u, dt, y).unwrap();
        let b = general.step(u, dt, y).unwrap();
        assert_reports(k, &a, &b);
        assert_same("after reset", k, &f, &general);
    }
}

// ---------------------------------------------------------------------------
// A new measurement noise between steps.

/// `a` with its measurement noise replaced by `r` (checkpoints carry R).
fn with_r(c: &EkfCheckpoint<f64>, r: &Mat<f64>) -> EkfCheckpoint<f64> {
    let mut c = c.clone();
    c.r = kalman::MatrixData::from_mat(r.as_ref());
    c
}

#[test]
fn set_measurement_noise_gives_the_filter_built_with_that_r() {
    let model = spring();
    let run = spring_data(&model, 420, 61);
    let dt = 0.01;
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let config = spring_config(&model).with_nis_window(NisWindowConfig::new(25));
    let r0 = config.r.clone();
    let correlated = Mat::from_fn(2, 2, |i, j| [[4e-6, 1e-5], [1e-5, 5e-2]][i][j]);
    for gate in [None, Some(9.21)] {
        let mut f = Fast::new(model.clone(), config.clone()).unwrap();
        f.set_innovation_gate(gate).unwrap();
        for (u, y) in &run[..300] {
            f.step(u, dt, y).unwrap();
        }
        let mut checked = 0;
        for (k, (u, y)) in run[300..].iter().enumerate() {
            // The configured R scaled by a decaying factor, then the
            // configured R again, then a full replacement, one after the
            // other (each step starts from the previous one's R).
            let scaled = |c: f64| Mat::from_fn(2, 2, |i, j| c * r0[(i, j)]);
            let r2 = match k % 4 {
                0 => scaled(300.0 - 2.0 * k as f64),
                1 => scaled(1.0),
                2 => correlated.clone(),
                _ => scaled(7.5),
            };
            let prior = f.checkpoint();
            f.set_measurement_noise(r2.as_ref()).unwrap();
            assert_eq!(f.measurement_noise(), r2.as_ref(), "R at {k}");
            assert_eq!(f.checkpoint(), with_r(&prior, &r2), "only R changed at {k}");
            // Some steps as a separate predict and update.
            let step = |g: &mut Fast| {
                if k % 3 == 0 {
                    g.predict(u, dt).unwrap();
                    g.update(y).unwrap()
                } else {
                    g.step(u, dt, y).unwrap()
                }
            };
            let report = step(&mut f);
            // A filter built with R2 and restored to the same prior: the
            // same bits.
            let mut fresh_config = config.clone();
            fresh_config.r = r2.clone();
            let mut fresh = Fast::new(model.clone(), fresh_config.clone()).unwrap();
            fresh.set_innovation_gate(gate).unwrap();
            fresh.restore(&with_r(&prior, &r2)).unwrap();
            assert_eq!(step(&mut fresh), report, "report at {k}");
            assert_eq!(fresh.checkpoint(), f.checkpoint(), "filter at {k}");
            // The general joint EKF built with R2 from that prior, to 1e-12
            // (it has no gate: only the ungated steps).
            if !report.gated {
                let mut general = JointEkf::new(model.clone(), fresh_config).unwrap();
                general.restore(&with_r(&prior, &r2)).unwrap();
                // (Its step is this filter's predict and update.)
                let rg = general.step(u, dt, y).unwrap();
                assert_eq!((report.step, report.dof), (rg.step, rg.dof));
                let scale = rg.nis.abs().max(rg.dof as f64);
                assert!((report.nis - rg.nis).abs() <= 1e-12 * scale, "NIS at {k}");
                assert_close_tol("x", k, f.state(), general.state(), 1e-12);
                assert_close_tol("theta", k, f.params(), general.params(), 1e-12);
                assert_close_tol(
                    "P",
                    k,
                    &flat(f.augmented_covariance()),
                    &flat(general.augmented().covariance()),
                    1e-12,
                );
                checked += 1;
            }
        }
        assert!(
            checked > 60,
            "{checked} steps compared with the general filter"
        );
    }
}

#[test]
fn a_measurement_noise_that_is_not_a_covariance_is_refused_and_changes_nothing() {
    let model = spring();
    let run = spring_data(&model, 100, 71);
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let config = spring_config(&model);
    let mut f = Fast::new(model.clone(), config.clone()).unwrap();
    for (u, y) in &run {
        f.step(u, 0.01, y).unwrap();
    }
    let r = |a: [[f64; 2]; 2]| Mat::from_fn(2, 2, |i, j| a[i][j]);
    let bad: Vec<(Mat<f64>, &str)> = vec![
        (r([[1e-6, 1e-4], [0.0, 1e-2]]), "not symmetric"),
        (r([[1e-6, 0.0], [0.0, f64::NAN]]), "non-finite"),
        (r([[1e-6, 0.0], [0.0, f64::INFINITY]]), "infinite"),
        (diag(&[1e-6, 1e-2, 1.0]), "3 x 3"),
        (Mat::zeros(2, 3), "2 x 3"),
        (diag(&[1e-6]), "1 x 1"),
        (r([[1e-2, 2e-2], [2e-2, 1e-2]]), "indefinite"),
        (r([[1e-2, 1e-2], [1e-2, 1e-2]]), "singular"),
        (r([[-1e-6, 0.0], [0.0, 1e-2]]), "negative variance"),
    ];
    let before = f.checkpoint();
    for (m, what) in &bad {
        let err = f.set_measurement_noise(m.as_ref()).unwrap_err();
        match &err {
            KalmanError::InvalidConfig { field, .. } => assert_eq!(*field, "r", "{what}"),
            KalmanError::DimensionMismatch { what: field, .. } => {
                assert_eq!(*field, "r", "{what}")
            }
            other => panic!("{what}: {other:?}"),
        }
        if (m.nrows(), m.ncols()) != (2, 2) {
            assert!(
                matches!(err, KalmanError::DimensionMismatch { .. }),
                "{what}"
            );
        }
        // The constructor's check and the general filter's, word for word.
        let mut c = config.clone();
        c.r = m.clone();
        let built = Fast::new(model.clone(), c.clone()).map(|_| ()).unwrap_err();
        assert_eq!(err, built, "{what}: the constructor's error");
        let general = JointEkf::new(model.clone(), c).map(|_| ()).unwrap_err();
        assert_eq!(err, general, "{what}: the general filter's error");
        assert_eq!(
            f.measurement_noise(),
            config.r.as_ref(),
            "{what}: R changed"
        );
        assert_eq!(f.checkpoint(), before, "{what}: the filter changed");
    }
    let msg = |m: &Mat<f64>| {
        Fast::new(model.clone(), config.clone())
            .unwrap()
            .set_measurement_noise(m.as_ref())
            .unwrap_err()
            .to_string()
    };
    assert!(msg(&bad[0].0).contains("not symmetric"));
    assert!(msg(&bad[1].0).contains("non-finite"));
    assert!(msg(&bad[6].0).contains("positive definite (pivot 1)"));
    // Asymmetry within the constructor's tolerance (1e-9 of the largest
    // variance) is accepted, as there; the filter keeps stepping.
    let nearly = r([[1e-6, 1e-5 + 1e-13], [1e-5, 1e-2]]);
    f.set_measurement_noise(nearly.as_ref()).unwrap();
    assert_eq!(f.measurement_noise(), nearly.as_ref());
    f.step(&run[0].0, 0.01, &run[0].1).unwrap();
}

// ---------------------------------------------------------------------------
// Checkpoints move between this filter and the general joint EKFs.

#[test]
fn checkpoints_are_interchangeable_with_the_joint_ekfs() {
    let model = spring();
    let run = spring_data(&model, 900, 51);
    let dt = 0.01;
    type Fast = SmallStaticJointEkf<f64, Spring, 2, 16, 18, 2>;
    let config = spring_config(&model).with_nis_window(NisWindowConfig::new(25));
    let mut fast = Fast::new(model.clone(), config.clone()).unwrap();
    for (u, y) in &run[..300] {
        fast.step(u, dt, y).unwrap();
    }
    let saved = serde_json::to_string(&fast.checkpoint()).unwrap();
    let checkpoint: EkfCheckpoint<f64> = serde_json::from_str(&saved).unwrap();
    let mut resumed = Fast::new(model.clone(), config.clone()).unwrap();
    resumed.restore(&checkpoint).unwrap();
    let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
    general.restore(&checkpoint).unwrap();
    let mut small =
        kalman::small::SmallJointEkf::<f64, Spring, kalman::ConstantParameters, 2, 16, 18, 2>::new(
            model.clone(),
            config.clone(),
        )
        .unwrap();
    small.restore(&checkpoint).unwrap();
    for (k, (u, y)) in run[300..600].iter().enumerate() {
        let a = fast.step(u, dt, y).unwrap();
        let b = resumed.step(u, dt, y).unwrap();
        let c = general.step(u, dt, y).unwrap();
        small.step(u, dt, y).unwrap();
        assert_eq!(a, b, "resumed bit for bit");
        assert_eq!(fast.checkpoint(), resumed.checkpoint());
        assert_reports(k, &a, &c);
        assert_same("resumed general", k, &fast, &general);
        assert_close("resumed small x", k, small.state(), fast.state());
        assert_close(
            "resumed small P",
            k,
            &flat(small.augmented_covariance()),
            &flat(fast.augmented_covariance()),
        );
    }
    // General → this filter.
    let mut back = Fast::new(model.clone(), config.clone()).unwrap();
    back.restore(&general.checkpoint()).unwrap();
    assert_eq!(back.checkpoint(), general.checkpoint());
    // A checkpoint this filter cannot hold is refused, and nothing changes.
    let before = back.checkpoint();
    let mut dense_q = general.checkpoint();
    dense_q.q.data[3 * 18 + 4] = 1e-9; // Q_θ[2, 1]
    assert!(matches!(
        back.restore(&dense_q),
        Err(KalmanError::InvalidConfig {
            field: "checkpoint.q",
            ..
        })
    ));
    let mut cross = general.checkpoint();
    cross.q.data[5 * 18 + 1] = 1e-9; // Q[1, 5]
    assert!(back.restore(&cross).is_err());
    let mut short = general.checkpoint();
    short.x.pop();
    assert!(matches!(
        back.restore(&short),
        Err(KalmanError::DimensionMismatch {
            what: "checkpoint.x",
            ..
        })
    ));
    let mut nan = general.checkpoint();
    nan.p.data[7] = f64::NAN;
    assert!(back.restore(&nan).is_err());
    let other_window = Fast::new(model.clone(), spring_config(&model))
        .unwrap()
        .checkpoint();
    assert!(back.restore(&other_window).is_err());
    assert_eq!(back.checkpoint(), before);
}

// ---------------------------------------------------------------------------
// Random sparsity patterns against the dense general filter.

const RN: usize = 4;
const RP: usize = 10;
const RM: usize = 3;

/// `x' = A x + 0.1 sin x + B(u) θ`, `y = H x + C(x) θ`: the input picks
/// one of eight random column patterns of B, the signs of x one of C.
#[derive(Clone, Debug)]
struct RandomSparse {
    a: Mat<f64>,
    h: Mat<f64>,
    b: Vec<Mat<f64>>,
    c: Vec<Mat<f64>>,
}

impl RandomSparse {
    fn new(seed: u64, density: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a = Mat::from_fn(
            RN,
            RN,
            |i, j| { if i == j { 0.7 } else { 0.0 } } + rng.random_range(-0.1..0.1),
        );
        let h = Mat::from_fn(RM, RN, |_, _| rng.random_range(-1.0..1.0));
        let mut pattern = |rows: usize, all: bool| {
            let on: Vec<bool> = (0..RP)
                .map(|_| all || rng.random_range(0.0..1.0) < density)
                .collect();
            Mat::from_fn(rows, RP, |_, t| {
                if on[t] {
                    rng.random_range(-0.3..0.3)
                } else {
                    0.0
                }
            })
        };
        let b = (0..8).map(|k| pattern(RN, k == 7)).collect();
        let c = (0..8).map(|k| pattern(RM, k == 7)).collect();
        Self { a, h, b, c }
    }
    fn pick(x: &[f64]) -> usize {
        (usize::from(x[0] > 0.0) << 2) | (usize::from(x[1] > 0.0) << 1) | usize::from(x[2] > 0.0)
    }
}

impl Process<f64> for RandomSparse {
    fn dims(&self) -> Dims {
        Dims {
            states: RN,
            params: RP,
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
        let b = &self.b[u[0] as usize];
        for i in 0..RN {
            o[i] = (0..RN).map(|j| self.a[(i, j)] * x[j]).sum::<f64>()
                + 0.1 * x[i].sin()
                + (0..RP).map(|t| b[(i, t)] * th[t]).sum::<f64>();
        }
        Ok(())
    }
}
impl ProcessJacobian<f64> for RandomSparse {
    fn df_dx(
        &self,
        x: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut f: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        f.copy_from(&self.a);
        for i in 0..RN {
            f[(i, i)] += 0.1 * x[i].cos();
        }
        Ok(())
    }
}
impl ProcessParamJacobian<f64> for RandomSparse {
    fn df_dtheta(
        &self,
        _: &[f64],
        _: &[f64],
        u: &[f64],
        _: f64,
        mut g: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        g.copy_from(&self.b[u[0] as usize]);
        Ok(())
    }
}
impl Measurement<f64> for RandomSparse {
    fn measurement_dim(&self) -> usize {
        RM
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        let c = &self.c[Self::pick(x)];
        for k in 0..RM {
            y[k] = (0..RN).map(|j| self.h[(k, j)] * x[j]).sum::<f64>()
                + (0..RP).map(|t| c[(k, t)] * th[t]).sum::<f64>();
        }
        Ok(())
    }
}
impl MeasurementJacobian<f64> for RandomSparse {
    fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        h.copy_from(&self.h);
        Ok(())
    }
}
impl MeasurementParamJacobian<f64> for RandomSparse {
    fn dh_dtheta(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> kalman::Result<()> {
        h.copy_from(&self.c[Self::pick(x)]);
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Whatever the sparsity of ∂f/∂θ and ∂h/∂θ (none to dense, varying
    /// step by step), with random frozen parameters and missing
    /// components, the filter is the dense general joint EKF.
    #[test]
    fn random_sparse_patterns_give_the_dense_result(
        seed in any::<u64>(),
        density in 0.0f64..1.0,
        frozen in proptest::collection::vec(any::<bool>(), RP),
        missing in 0.0f64..0.4,
        standard in any::<bool>(),
    ) {
        let model = RandomSparse::new(seed, density);
        let form = if standard { CovarianceUpdate::Standard } else { CovarianceUpdate::Joseph };
        let config = JointEkfConfig::new(
            vec![0.1; RN],
            diag(&[1.0; RN]),
            diag(&[1e-3; RN]),
            diag(&[1e-2; RM]),
            vec![0.0; RP],
            Mat::from_fn(RP, RP, |i, j| if i == j { 0.5 } else if i.abs_diff(j) == 1 { 0.1 } else { 0.0 }),
            diag(&[1e-5; RP]),
        )
        .with_covariance_update(form);
        let mut general = JointEkf::new(model.clone(), config.clone()).unwrap();
        let mut fast: Vec<SmallStaticJointEkf<f64, RandomSparse, RN, RP, { RN + RP }, RM>> = levels()
            .into_iter()
            .map(|l| SmallStaticJointEkf::new(model.clone(), config.clone()).unwrap().with_simd_level(l).unwrap())
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let truth: Vec<f64> = (0..RP).map(|_| rng.random_range(-0.5..0.5)).collect();
        let (mut x, mut next, mut y) = (vec![0.3; RN], vec![0.0; RN], vec![0.0; RM]);
        for k in 0..80 {
            if k == 30 {
                general.set_frozen_params(&frozen).unwrap();
                for f in &mut fast {
                    f.set_frozen_params(&frozen).unwrap();
                }
            }
            let u = [f64::from(rng.random_range(0..8u8))];
            model.predict(&x, &truth, &u, 1.0, &mut next).unwrap();
            for (xi, ni) in x.iter_mut().zip(&next) {
                *xi = ni + 0.05 * rng.random_range(-1.0..1.0);
            }
            model.measure(&x, &truth, &mut y).unwrap();
            let yk: Vec<f64> = y
                .iter()
                .map(|v| if rng.random_range(0.0..1.0) < missing { f64::NAN } else { v + 0.1 * rng.random_range(-1.0..1.0) })
                .collect();
            let rg = general.step(&u, 1.0, &yk).unwrap();
            for f in &mut fast {
                let rf = f.step(&u, 1.0, &yk).unwrap();
                assert_reports(k, &rf, &rg);
                assert_same("random sparse", k, f, &general);
            }
        }
    }
}

/// The knot spring's analytic Jacobians are central differences (away
/// from the knots, where the table's slope jumps).
#[test]
fn the_knot_spring_jacobians_match_central_differences() {
    let model = spring();
    let mut theta = spring_truth(&model);
    theta[0] += 3.0; // not exactly the cubic
    let m = model.inner();
    let half = 0.5 * (m.knot(1) - m.knot(0));
    for i in [0, 3, 7, 12] {
        for (v, u) in [(0.5, 3.0), (-2.0, -10.0)] {
            let x = [m.knot(i) + half, v];
            let tol = kalman::Tolerance {
                abs: 1e-7,
                rel: 1e-6,
            };
            let r = kalman::check_model_jacobians(&model, &x, &theta, &[u], 1e-3, tol).unwrap();
            assert!(r.passed(), "{r}");
        }
    }
    // Outside the table: the end segments continued.
    let x = [m.knot(KNOTS - 1) + 0.3, 0.1];
    let tol = kalman::Tolerance {
        abs: 1e-7,
        rel: 1e-6,
    };
    assert!(
        kalman::check_model_jacobians(&model, &x, &theta, &[0.0], 1e-3, tol)
            .unwrap()
            .passed()
    );
}
