//! Cost of one filter step on the general (faer) path and on the
//! fixed-size path (`kalman::small`).
//!
//! - `ekf_step/n`: EKF on a dense linear model with n states and m = n/4
//!   measurements (n = 4, 16, 64, 256), Joseph form; `ekf_step_small/n`
//!   the same on the fixed-size path (n = 4, 16, 64; a 256-state filter
//!   of stack arrays makes no sense), at the detected SIMD level;
//! - `dual_ekf_step`: dual EKF at n = 16, p = 2, m = 4 (the rail
//!   estimator's sizes), static and recurrent parameter Jacobian, and
//!   `dual_ekf_step_small` the same on the fixed-size path (plus the
//!   baseline level without AVX, `static-baseline`);
//! - `joint_ekf_step` and `joint_ekf_step_small`: joint EKF at the same sizes;
//! - `static_joint_ekf_step`: a joint EKF with many static parameters, the
//!   conicity table's sizes (n = 20 states, p = 70 parameters: 64 knots of
//!   a tabulated function and 6 scale factors, m = 6; 8 active columns of
//!   ∂f/∂θ and 3 of ∂h/∂θ per step): `SmallStaticJointEkf` at the detected
//!   level (`static`), with the standard covariance form
//!   (`static-standard`), at the baseline level (`static-baseline`), and
//!   for comparison the dense fixed-size `SmallJointEkf` (`small-joint`)
//!   and the general `JointEkf` (`general`) on the same model and data.
//!
//! Run with `cargo bench -p kalman --bench filters`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kalman::faer::{Mat, MatMut};
use kalman::small::{SimdLevel, SmallDualEkf, SmallEkf, SmallJointEkf, SmallStaticJointEkf};
use kalman::{
    Bounds, ConstantParameters, CovarianceUpdate, DualEkf, DualEkfConfig, Ekf, EkfConfig, JointEkf,
    JointEkfConfig, Measurement, MeasurementJacobian, MeasurementParamJacobian, ParamJacobianMode,
    Process, ProcessJacobian, ProcessParamJacobian, diag,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `x' = F x + G θ`, `y = H x`, with dense random F (spectral radius < 1), G, H.
struct DenseLinear {
    f: Mat<f64>,
    g: Mat<f64>,
    h: Mat<f64>,
}

impl DenseLinear {
    fn new(n: usize, p: usize, m: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let scale = 0.5 / (n as f64).sqrt();
        let f = Mat::from_fn(n, n, |i, j| {
            (if i == j { 0.5 } else { 0.0 }) + scale * rng.random_range(-1.0..1.0)
        });
        let g = Mat::from_fn(n, p, |_, _| rng.random_range(-0.1..0.1));
        let h = Mat::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0));
        Self { f, g, h }
    }
}

impl Process<f64> for DenseLinear {
    fn dims(&self) -> kalman::Dims {
        kalman::Dims {
            states: self.f.nrows(),
            params: self.g.ncols(),
            inputs: 0,
        }
    }
    fn predict(
        &self,
        x: &[f64],
        th: &[f64],
        _: &[f64],
        _: f64,
        out: &mut [f64],
    ) -> kalman::Result<()> {
        for (i, o) in out.iter_mut().enumerate() {
            let fx: f64 = x
                .iter()
                .enumerate()
                .map(|(j, xj)| self.f[(i, j)] * xj)
                .sum();
            let gt: f64 = th.iter().enumerate().map(|(k, t)| self.g[(i, k)] * t).sum();
            *o = fx + gt;
        }
        Ok(())
    }
}

impl ProcessJacobian<f64> for DenseLinear {
    fn df_dx(
        &self,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut out: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        out.copy_from(&self.f);
        Ok(())
    }
}

impl ProcessParamJacobian<f64> for DenseLinear {
    fn df_dtheta(
        &self,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut out: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        out.copy_from(&self.g);
        Ok(())
    }
}

impl Measurement<f64> for DenseLinear {
    fn measurement_dim(&self) -> usize {
        self.h.nrows()
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = (0..x.len()).map(|j| self.h[(i, j)] * x[j]).sum();
        }
        Ok(())
    }
}

impl MeasurementJacobian<f64> for DenseLinear {
    fn dh_dx(&self, _: &[f64], _: &[f64], mut out: MatMut<'_, f64>) -> kalman::Result<()> {
        out.copy_from(&self.h);
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for DenseLinear {
    fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> kalman::Result<()> {
        Ok(())
    }
}

/// Bounds on θ for the dual and joint benches: on the random data the
/// parameter random walk otherwise drifts off to infinity over the
/// millions of steps criterion runs (the rail filters are bounded too).
fn theta_bounds(p: usize) -> Bounds<f64> {
    Bounds::new(vec![-1.0; p], vec![1.0; p]).unwrap()
}

fn measurements(m: usize, count: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    (0..count)
        .map(|_| (0..m).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect()
}

fn bench_ekf(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf_step");
    for n in [4usize, 16, 64, 256] {
        let m = n / 4;
        let model = DenseLinear::new(n, 0, m, n as u64);
        let config = EkfConfig::new(
            vec![0.0; n],
            diag(&vec![1.0; n]),
            diag(&vec![1e-3; n]),
            diag(&vec![0.1; m]),
        );
        let mut ekf = Ekf::new(model, config).unwrap();
        let ys = measurements(m, 1024);
        let mut k = 0;
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                k = (k + 1) % ys.len();
                black_box(ekf.step(&[], 1e-3, &ys[k]).unwrap())
            })
        });
    }
    group.finish();
}

fn bench_dual_and_joint(c: &mut Criterion) {
    let (n, p, m) = (16, 2, 4);
    let ys = measurements(m, 1024);
    let mut group = c.benchmark_group("dual_ekf_step");
    for mode in [ParamJacobianMode::Static, ParamJacobianMode::Recurrent] {
        let config = DualEkfConfig::new(
            vec![0.0; n],
            diag(&vec![1.0; n]),
            diag(&vec![1e-3; n]),
            diag(&vec![0.1; m]),
            vec![0.2; p],
            diag(&vec![1.0; p]),
            diag(&vec![1e-6; p]),
        )
        .with_param_jacobian(mode)
        .with_bounds(theta_bounds(p));
        let mut dual = DualEkf::new(DenseLinear::new(n, p, m, 1), config).unwrap();
        let mut k = 0;
        group.bench_function(format!("{mode:?}").to_lowercase(), |b| {
            b.iter(|| {
                k = (k + 1) % ys.len();
                black_box(dual.step(&[], 1e-3, &ys[k]).unwrap())
            })
        });
    }
    group.finish();
    let config = JointEkfConfig::new(
        vec![0.0; n],
        diag(&vec![1.0; n]),
        diag(&vec![1e-3; n]),
        diag(&vec![0.1; m]),
        vec![0.2; p],
        diag(&vec![1.0; p]),
        diag(&vec![1e-6; p]),
    )
    .with_bounds(theta_bounds(p));
    let mut joint = JointEkf::new(DenseLinear::new(n, p, m, 1), config).unwrap();
    let mut k = 0;
    c.bench_function("joint_ekf_step", |b| {
        b.iter(|| {
            k = (k + 1) % ys.len();
            black_box(joint.step(&[], 1e-3, &ys[k]).unwrap())
        })
    });
}

fn ekf_config(n: usize, m: usize) -> EkfConfig<f64> {
    EkfConfig::new(
        vec![0.0; n],
        diag(&vec![1.0; n]),
        diag(&vec![1e-3; n]),
        diag(&vec![0.1; m]),
    )
}

fn bench_small_ekf_at<const N: usize, const M: usize>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
) {
    let model = DenseLinear::new(N, 0, M, N as u64);
    // Boxed: the filter holds its arrays inline.
    let mut ekf = Box::new(SmallEkf::<f64, _, N, M>::new(model, ekf_config(N, M)).unwrap());
    let ys = measurements(M, 1024);
    let mut k = 0;
    group.bench_with_input(BenchmarkId::from_parameter(N), &N, |b, _| {
        b.iter(|| {
            k = (k + 1) % ys.len();
            black_box(ekf.step(&[], 1e-3, &ys[k]).unwrap())
        })
    });
}

fn bench_small_ekf(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf_step_small");
    bench_small_ekf_at::<4, 1>(&mut group);
    bench_small_ekf_at::<16, 4>(&mut group);
    bench_small_ekf_at::<64, 16>(&mut group);
    group.finish();
}

fn bench_small_dual_and_joint(c: &mut Criterion) {
    const N: usize = 16;
    const P: usize = 2;
    const M: usize = 4;
    let ys = measurements(M, 1024);
    let mut group = c.benchmark_group("dual_ekf_step_small");
    for (name, mode, level) in [
        ("static", ParamJacobianMode::Static, SimdLevel::detect()),
        (
            "recurrent",
            ParamJacobianMode::Recurrent,
            SimdLevel::detect(),
        ),
        (
            "static-baseline",
            ParamJacobianMode::Static,
            SimdLevel::Baseline,
        ),
    ] {
        let config = DualEkfConfig::new(
            vec![0.0; N],
            diag(&[1.0; N]),
            diag(&[1e-3; N]),
            diag(&[0.1; M]),
            vec![0.2; P],
            diag(&[1.0; P]),
            diag(&[1e-6; P]),
        )
        .with_param_jacobian(mode)
        .with_bounds(theta_bounds(P));
        let mut dual = Box::new(
            SmallDualEkf::<f64, _, ConstantParameters, N, P, M>::new(
                DenseLinear::new(N, P, M, 1),
                config,
            )
            .unwrap()
            .with_simd_level(level)
            .unwrap(),
        );
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % ys.len();
                black_box(dual.step(&[], 1e-3, &ys[k]).unwrap())
            })
        });
    }
    group.finish();
    let config = JointEkfConfig::new(
        vec![0.0; N],
        diag(&[1.0; N]),
        diag(&[1e-3; N]),
        diag(&[0.1; M]),
        vec![0.2; P],
        diag(&[1.0; P]),
        diag(&[1e-6; P]),
    )
    .with_bounds(theta_bounds(P));
    let mut joint = Box::new(
        SmallJointEkf::<f64, _, ConstantParameters, N, P, 18, M>::new(
            DenseLinear::new(N, P, M, 1),
            config,
        )
        .unwrap(),
    );
    let mut k = 0;
    c.bench_function("joint_ekf_step_small", |b| {
        b.iter(|| {
            k = (k + 1) % ys.len();
            black_box(joint.step(&[], 1e-3, &ys[k]).unwrap())
        })
    });
}

/// The static-joint sizes: 20 states, 64 knots + 6 scale factors, 6
/// measurements.
const TN: usize = 20;
const TK: usize = 64;
const TS: usize = 6;
const TP: usize = TK + TS;
const TZ: usize = TN + TP;
const TM: usize = 6;

/// `x' = F x + b g(x₀) + Σ_s θ_{K+s} c_s x_s + e u`,
/// `y = H x + [g(x₁), 0, …] + θ_{P−1} d ⊙ x_{0..m}`, with `g` piecewise
/// linear on 64 knots over [−2, 2] (values θ₀…θ₆₃): per step two knots and
/// the six scales in ∂f/∂θ, two knots and one scale in ∂h/∂θ.
#[derive(Clone)]
struct Tabulated {
    f: Mat<f64>,
    b: Vec<f64>,
    c: Mat<f64>,
    e: Vec<f64>,
    h: Mat<f64>,
    d: Vec<f64>,
}

const T_LO: f64 = -2.0;
const T_SPACING: f64 = 4.0 / (TK - 1) as f64;

fn knot_segment(x: f64) -> (usize, f64) {
    let r = (x - T_LO) / T_SPACING;
    let i = if r > 0.0 {
        (r.floor() as usize).min(TK - 2)
    } else {
        0
    };
    (i, r - i as f64)
}

fn knot_table(x: f64, th: &[f64]) -> (f64, f64) {
    let (i, w) = knot_segment(x);
    (
        th[i] + w * (th[i + 1] - th[i]),
        (th[i + 1] - th[i]) / T_SPACING,
    )
}

impl Tabulated {
    fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut r = |s: f64| rng.random_range(-s..s);
        let scale = 0.3 / (TN as f64).sqrt();
        Self {
            f: Mat::from_fn(TN, TN, |i, j| {
                (if i == j { 0.7 } else { 0.0 }) + scale * r(1.0)
            }),
            b: (0..TN).map(|_| r(0.3)).collect(),
            c: Mat::from_fn(TN, TS, |_, _| r(0.05)),
            e: (0..TN).map(|i| if i < 2 { 0.8 } else { r(0.3) }).collect(),
            h: Mat::from_fn(TM, TN, |_, _| r(1.0)),
            d: (0..TM).map(|_| r(0.5)).collect(),
        }
    }

    fn truth() -> Vec<f64> {
        let mut th: Vec<f64> = (0..TK)
            .map(|i| 0.2 * (1.5 * (T_LO + T_SPACING * i as f64)).sin())
            .collect();
        th.extend([0.5, -0.4, 0.3, 0.8, -0.6, 0.9]);
        th
    }

    /// Inputs and measurements of a noisy run at the truth.
    fn data(&self, count: usize) -> Vec<([f64; 1], Vec<f64>)> {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let th = Self::truth();
        let (mut x, mut next, mut y) = (vec![0.0; TN], vec![0.0; TN], vec![0.0; TM]);
        (0..count)
            .map(|k| {
                let t = k as f64;
                let u = [0.9 * (0.05 * t).sin() + 0.4 * (0.23 * t).cos()];
                self.predict(&x, &th, &u, 1.0, &mut next).unwrap();
                for (xi, ni) in x.iter_mut().zip(&next) {
                    *xi = ni + 0.01 * rng.random_range(-1.0..1.0);
                }
                self.measure(&x, &th, &mut y).unwrap();
                let yk = y
                    .iter()
                    .map(|v| v + 0.05 * rng.random_range(-1.0..1.0))
                    .collect();
                (u, yk)
            })
            .collect()
    }
}

impl Process<f64> for Tabulated {
    fn dims(&self) -> kalman::Dims {
        kalman::Dims {
            states: TN,
            params: TP,
            inputs: 1,
        }
    }
    #[inline(always)]
    fn predict(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        _: f64,
        out: &mut [f64],
    ) -> kalman::Result<()> {
        let g = knot_table(x[0], th).0;
        for (i, o) in out.iter_mut().enumerate() {
            let mut v: f64 = (0..TN).map(|j| self.f[(i, j)] * x[j]).sum();
            v += self.b[i] * g + self.e[i] * u[0];
            for s in 0..TS {
                v += th[TK + s] * self.c[(i, s)] * x[s];
            }
            *o = v;
        }
        Ok(())
    }
}

impl ProcessJacobian<f64> for Tabulated {
    #[inline(always)]
    fn df_dx(
        &self,
        x: &[f64],
        th: &[f64],
        _: &[f64],
        _: f64,
        mut out: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        out.copy_from(&self.f);
        let slope = knot_table(x[0], th).1;
        for i in 0..TN {
            out[(i, 0)] += self.b[i] * slope;
            for s in 0..TS {
                out[(i, s)] += th[TK + s] * self.c[(i, s)];
            }
        }
        Ok(())
    }
}

impl ProcessParamJacobian<f64> for Tabulated {
    #[inline(always)]
    fn df_dtheta(
        &self,
        x: &[f64],
        _: &[f64],
        _: &[f64],
        _: f64,
        mut out: MatMut<'_, f64>,
    ) -> kalman::Result<()> {
        let (k, w) = knot_segment(x[0]);
        for i in 0..TN {
            out[(i, k)] = self.b[i] * (1.0 - w);
            out[(i, k + 1)] = self.b[i] * w;
            for s in 0..TS {
                out[(i, TK + s)] = self.c[(i, s)] * x[s];
            }
        }
        Ok(())
    }
}

impl Measurement<f64> for Tabulated {
    fn measurement_dim(&self) -> usize {
        TM
    }
    #[inline(always)]
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> kalman::Result<()> {
        for (k, yk) in y.iter_mut().enumerate() {
            *yk =
                (0..TN).map(|j| self.h[(k, j)] * x[j]).sum::<f64>() + th[TP - 1] * self.d[k] * x[k];
        }
        y[0] += knot_table(x[1], th).0;
        Ok(())
    }
}

impl MeasurementJacobian<f64> for Tabulated {
    #[inline(always)]
    fn dh_dx(&self, x: &[f64], th: &[f64], mut out: MatMut<'_, f64>) -> kalman::Result<()> {
        out.copy_from(&self.h);
        for k in 0..TM {
            out[(k, k)] += th[TP - 1] * self.d[k];
        }
        out[(0, 1)] += knot_table(x[1], th).1;
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for Tabulated {
    #[inline(always)]
    fn dh_dtheta(&self, x: &[f64], _: &[f64], mut out: MatMut<'_, f64>) -> kalman::Result<()> {
        for k in 0..TM {
            out[(k, TP - 1)] = self.d[k] * x[k];
        }
        let (i, w) = knot_segment(x[1]);
        out[(0, i)] = 1.0 - w;
        out[(0, i + 1)] = w;
        Ok(())
    }
}

fn tabulated_config(form: CovarianceUpdate) -> JointEkfConfig<f64> {
    JointEkfConfig::new(
        vec![0.0; TN],
        diag(&[1.0; TN]),
        diag(&[1e-4; TN]),
        diag(&[2.5e-3; TM]),
        vec![0.0; TP],
        diag(&[0.05; TP]),
        diag(&[1e-8; TP]),
    )
    .with_covariance_update(form)
    .with_bounds(theta_bounds(TP))
}

fn bench_static_joint(c: &mut Criterion) {
    let model = Tabulated::new(3);
    let run = model.data(1024);
    let mut group = c.benchmark_group("static_joint_ekf_step");
    type Static = SmallStaticJointEkf<f64, Tabulated, TN, TP, TZ, TM>;
    for (name, form, level) in [
        ("static", CovarianceUpdate::Joseph, SimdLevel::detect()),
        (
            "static-standard",
            CovarianceUpdate::Standard,
            SimdLevel::detect(),
        ),
        (
            "static-baseline",
            CovarianceUpdate::Joseph,
            SimdLevel::Baseline,
        ),
    ] {
        let mut f = Box::new(
            Static::new(model.clone(), tabulated_config(form))
                .unwrap()
                .with_simd_level(level)
                .unwrap(),
        );
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % run.len();
                let (u, y) = &run[k];
                black_box(f.step(u, 1.0, y).unwrap())
            })
        });
    }
    // The dense fixed-size joint EKF: about 10 Z² scalars inline, boxed.
    let mut dense = Box::new(
        SmallJointEkf::<f64, _, ConstantParameters, TN, TP, TZ, TM>::new(
            model.clone(),
            tabulated_config(CovarianceUpdate::Joseph),
        )
        .unwrap(),
    );
    let mut k = 0;
    group.bench_function("small-joint", |b| {
        b.iter(|| {
            k = (k + 1) % run.len();
            let (u, y) = &run[k];
            black_box(dense.step(u, 1.0, y).unwrap())
        })
    });
    let mut general =
        JointEkf::new(model.clone(), tabulated_config(CovarianceUpdate::Joseph)).unwrap();
    let mut k = 0;
    group.bench_function("general", |b| {
        b.iter(|| {
            k = (k + 1) % run.len();
            let (u, y) = &run[k];
            black_box(general.step(u, 1.0, y).unwrap())
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_ekf,
    bench_small_ekf,
    bench_dual_and_joint,
    bench_small_dual_and_joint,
    bench_static_joint
);
criterion_main!(benches);
