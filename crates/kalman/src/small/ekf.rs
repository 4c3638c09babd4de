//! The fixed-size extended Kalman filter.

use faer::MatRef;

use super::common::{self, check_size};
use super::dispatch::{Fused256, Fused512, Madd, Plain, SimdLevel};
use super::kernels::{self, Cols, view, zeros};
use super::update::SmallUpdate;
use crate::adaptive::NoiseAdaptation;
use crate::bounds::Bounds;
use crate::checkpoint::{self, EkfCheckpoint};
use crate::covariance::CovarianceUpdate;
use crate::covariance::{CovarianceRepair, RepairWorkspace};
use crate::diagnostics::{NisMonitor, StepReport};
use crate::ekf::{EkfConfig, report_with_repair};
use crate::error::{check_dim, check_finite};
use crate::model::{MeasurementJacobian, ProcessJacobian};
use crate::{KalmanError, Result, Scalar};

#[derive(Debug, Clone)]
struct Workspace<T, const N: usize, const MM: usize> {
    x_prior: [T; N],
    p_prior: Cols<T, N, N>,
    x_post: [T; N],
    p_post: Cols<T, N, N>,
    f: Cols<T, N, N>,
    fp: Cols<T, N, N>,
    h: Cols<T, MM, N>,
    yhat: [T; MM],
    innovation: [T; MM],
    residual: [T; MM],
    s_full: Cols<T, MM, MM>,
    upd: SmallUpdate<T, N, MM>,
}

impl<T: Scalar, const N: usize, const MM: usize> Workspace<T, N, MM> {
    fn new() -> Self {
        Self {
            x_prior: [T::zero(); N],
            p_prior: zeros(),
            x_post: [T::zero(); N],
            p_post: zeros(),
            f: zeros(),
            fp: zeros(),
            h: zeros(),
            yhat: [T::zero(); MM],
            innovation: [T::nan(); MM],
            residual: [T::zero(); MM],
            s_full: Cols([[T::nan(); MM]; MM]),
            upd: SmallUpdate::new(),
        }
    }
}

/// What one dispatched call does.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Op {
    Predict,
    Update,
    Step,
}

/// The extended Kalman filter for `N` states and `MM` measurement
/// components fixed at compile time: the equations, options, errors and
/// checkpoints of [`Ekf`](crate::Ekf) (`docs/filters.md`) on stack arrays,
/// with the step compiled for the CPU's vector instructions
/// ([`SimdLevel`]).
///
/// Use it for small models (up to a few dozen states); the general
/// [`Ekf`](crate::Ekf) is faster from about n = 32–64 on
/// (`docs/performance.md`). Its [`checkpoint`](Self::checkpoint) is an
/// [`EkfCheckpoint`] that the general filter restores, and vice versa.
///
/// ```
/// use kalman::small::SmallEkf;
/// use kalman::{Dims, EkfConfig, Measurement, MeasurementJacobian, Process, ProcessJacobian, Result};
/// use kalman::faer::{Mat, MatMut};
///
/// /// A random walk observed directly.
/// struct Walk;
/// impl Process<f64> for Walk {
///     fn dims(&self) -> Dims { Dims::states(1) }
///     fn predict(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = x[0];
///         Ok(())
///     }
/// }
/// impl ProcessJacobian<f64> for Walk {
///     fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
///         f[(0, 0)] = 1.0;
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Walk {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0];
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Walk {
///     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = 1.0;
///         Ok(())
///     }
/// }
///
/// let scalar = |v: f64| Mat::from_fn(1, 1, |_, _| v);
/// let config = EkfConfig::new(vec![0.0], scalar(1.0), scalar(0.0), scalar(1.0));
/// let mut ekf = SmallEkf::<f64, Walk, 1, 1>::new(Walk, config)?;
/// let report = ekf.step(&[], 1.0, &[2.0])?;
/// assert!((ekf.state()[0] - 1.0).abs() < 1e-12);
/// assert!((report.nis - 2.0).abs() < 1e-12);
/// // A model of another size is a typed error, not a panic.
/// let config = EkfConfig::new(vec![0.0], scalar(1.0), scalar(0.0), scalar(1.0));
/// assert!(SmallEkf::<f64, Walk, 2, 1>::new(Walk, config).is_err());
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct SmallEkf<T: Scalar, M, const N: usize, const MM: usize> {
    model: M,
    inputs: usize,
    covariance_update: CovarianceUpdate,
    noise_adaptation: NoiseAdaptation,
    bounds: Option<Bounds<T>>,
    repair: CovarianceRepair,
    repair_ws: Option<RepairWorkspace<T>>,
    frozen: [bool; N],
    any_frozen: bool,
    level: SimdLevel,
    x: [T; N],
    p: Cols<T, N, N>,
    theta: Vec<T>,
    q: Cols<T, N, N>,
    r: Cols<T, MM, MM>,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: Workspace<T, N, MM>,
}

impl<T, M, const N: usize, const MM: usize> SmallEkf<T, M, N, MM>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
{
    /// Builds the filter: the model must have `N` states and `MM`
    /// measurement components; `config` is validated as by
    /// [`Ekf::new`](crate::Ekf::new). The step runs at
    /// [`SimdLevel::detect`].
    pub fn new(model: M, config: EkfConfig<T>) -> Result<Self> {
        let dims = model.dims();
        check_size("model states (fast filter size N)", N, dims.states)?;
        check_size(
            "model measurements (fast filter size MM)",
            MM,
            model.measurement_dim(),
        )?;
        check_dim("theta", dims.params, config.theta.len())?;
        check_finite("theta", &config.theta)?;
        let x0 = common::vector::<T, N>("x0", &config.x0)?;
        let p = common::covariance::<T, N>("p0", config.p0.as_ref(), false)?;
        let q = common::covariance::<T, N>("q", config.q.as_ref(), false)?;
        let r = common::covariance::<T, MM>("r", config.r.as_ref(), true)?;
        config.noise_adaptation.validate()?;
        config.covariance_repair.validate()?;
        if let Some(b) = &config.bounds {
            check_dim("bounds", N, b.len())?;
        }
        let monitor = config.nis_window.map(NisMonitor::new).transpose()?;
        let mut x = x0;
        if let Some(b) = &config.bounds {
            b.clamp(&mut x);
        }
        Ok(Self {
            model,
            inputs: dims.inputs,
            covariance_update: config.covariance_update,
            noise_adaptation: config.noise_adaptation,
            bounds: config.bounds,
            repair: config.covariance_repair,
            repair_ws: (config.covariance_repair != CovarianceRepair::Off)
                .then(|| RepairWorkspace::new(N)),
            frozen: [false; N],
            any_frozen: false,
            level: SimdLevel::detect(),
            x,
            p,
            theta: config.theta,
            q,
            r,
            step: 0,
            monitor,
            ws: Workspace::new(),
        })
    }

    /// Runs the step at `level` instead of the detected one (e.g. the
    /// baseline, to compare). Errors if the CPU does not support it.
    pub fn with_simd_level(mut self, level: SimdLevel) -> Result<Self> {
        common::check_level(level)?;
        self.level = level;
        Ok(self)
    }

    /// Time update: `x⁻ = f(x, θ, u, Δt)`, `P⁻ = F P Fᵀ + Q`.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.dispatch(Op::Predict, u, dt, &[], None).map(|_| ())
    }

    /// Measurement update (non-finite components are missing).
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// Measurement update using only the components where `mask` is true.
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.dispatch(Op::Update, &[], T::zero(), y, mask)
            .map(|r| r.unwrap_or_default_report())
    }

    /// One predict-and-update step, atomic: on error nothing changes.
    pub fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        self.step_masked(u, dt, y, None)
    }

    /// [`step`](Self::step) with an explicit measurement mask.
    pub fn step_masked(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.dispatch(Op::Step, u, dt, y, mask)
            .map(|r| r.unwrap_or_default_report())
    }

    fn dispatch(
        &mut self,
        op: Op,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<Option<StepReport<T>>> {
        match self.level {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `level` is only ever a level this CPU supports
            // (detected, or checked by `with_simd_level`).
            SimdLevel::Avx512 => unsafe { run_avx512(self, op, u, dt, y, mask) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdLevel::Avx2Fma => unsafe { run_avx2(self, op, u, dt, y, mask) },
            _ => self.run::<Plain>(op, u, dt, y, mask),
        }
    }

    #[inline(always)]
    fn run<K: Madd>(
        &mut self,
        op: Op,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<Option<StepReport<T>>> {
        match op {
            Op::Predict => {
                self.predict_into_workspace::<K>(u, dt)?;
                // Copies: the priors are scratch.
                self.x = self.ws.x_prior;
                self.p = self.ws.p_prior;
                Ok(None)
            }
            Op::Update => {
                self.ws.x_prior = self.x;
                self.ws.p_prior = self.p;
                self.update_from_workspace_prior::<K>(y, mask).map(Some)
            }
            Op::Step => {
                self.predict_into_workspace::<K>(u, dt)?;
                self.update_from_workspace_prior::<K>(y, mask).map(Some)
            }
        }
    }

    #[inline(always)]
    fn predict_into_workspace<K: Madd>(&mut self, u: &[T], dt: T) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        let ws = &mut self.ws;
        predict_state::<K, T, M, N>(
            &self.model,
            &self.x,
            &self.p,
            &self.theta,
            u,
            dt,
            &self.q,
            &mut ws.f,
            &mut ws.fp,
            &mut ws.x_prior,
            &mut ws.p_prior,
        )?;
        if let Some(b) = &self.bounds {
            b.clamp(&mut ws.x_prior);
        }
        Ok(())
    }

    #[inline(always)]
    fn update_from_workspace_prior<K: Madd>(
        &mut self,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        check_dim("measurement y", MM, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", MM, mk.len())?;
        }
        let step = self.step + 1;
        let ws = &mut self.ws;
        let repaired_prior = match &mut self.repair_ws {
            Some(rw) => rw.apply(self.repair, kernels::view_mut(&mut ws.p_prior))?,
            None => false,
        };
        innovation(
            &self.model,
            &ws.x_prior,
            &self.theta,
            y,
            mask,
            &mut ws.yhat,
            &mut ws.h,
            &mut ws.innovation,
        )?;
        ws.upd.select(&ws.innovation);
        let stats = ws.upd.update::<K>(
            "innovation covariance",
            step,
            &ws.x_prior,
            &ws.p_prior,
            &ws.h,
            &self.r,
            self.covariance_update,
            self.any_frozen.then_some(&self.frozen),
            &mut ws.x_post,
            &mut ws.p_post,
        )?;
        if let Some(b) = &self.bounds {
            b.clamp(&mut ws.x_post);
        }
        let repaired = repaired_prior
            | match &mut self.repair_ws {
                Some(rw) => rw.apply(self.repair, kernels::view_mut(&mut ws.p_post))?,
                None => false,
            };
        let adapt_r = self.noise_adaptation.r_alpha();
        if adapt_r.is_some() && stats.dof > 0 {
            self.model
                .measure(&ws.x_post, &self.theta, &mut ws.residual)?;
            check_finite("measurement model output h(x⁺)", &ws.residual)?;
            for (e, yi) in ws.residual.iter_mut().zip(y) {
                *e = *yi - *e;
            }
        }
        // Everything fallible is done: commit.
        if let (Some(alpha), true) = (self.noise_adaptation.q_alpha(), stats.dof > 0) {
            for (dx, x1) in ws.x_prior.iter_mut().zip(&ws.x_post) {
                *dx = *x1 - *dx;
            }
            common::adapt_q(&mut self.q, alpha, &ws.x_prior);
        }
        if let (Some(alpha), true) = (adapt_r, stats.dof > 0) {
            common::adapt_r(
                &mut self.r,
                alpha,
                &ws.upd.active[..stats.dof],
                &ws.residual,
                &ws.upd.ht,
                &ws.p_post,
            );
        }
        // Copies: the posteriors are scratch.
        self.x = ws.x_post;
        self.p = ws.p_post;
        ws.upd.scatter_s(&mut ws.s_full);
        self.step = step;
        Ok(report_with_repair(
            step,
            stats,
            self.monitor.as_mut(),
            repaired,
        ))
    }
}

trait OrDefaultReport<T> {
    fn unwrap_or_default_report(self) -> StepReport<T>;
}

impl<T: Scalar> OrDefaultReport<T> for Option<StepReport<T>> {
    fn unwrap_or_default_report(self) -> StepReport<T> {
        // `run` returns a report for every operation but `Predict`.
        self.unwrap_or(StepReport {
            step: 0,
            dof: 0,
            nis: T::zero(),
            log_likelihood: T::zero(),
            nis_window: None,
            covariance_repaired: false,
            gated: false,
        })
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn run_avx512<T, M, const N: usize, const MM: usize>(
    f: &mut SmallEkf<T, M, N, MM>,
    op: Op,
    u: &[T],
    dt: T,
    y: &[T],
    mask: Option<&[bool]>,
) -> Result<Option<StepReport<T>>>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
{
    f.run::<Fused512>(op, u, dt, y, mask)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<T, M, const N: usize, const MM: usize>(
    f: &mut SmallEkf<T, M, N, MM>,
    op: Op,
    u: &[T],
    dt: T,
    y: &[T],
    mask: Option<&[bool]>,
) -> Result<Option<StepReport<T>>>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
{
    f.run::<Fused256>(op, u, dt, y, mask)
}

impl<T: Scalar, M, const N: usize, const MM: usize> SmallEkf<T, M, N, MM> {
    /// The current state estimate.
    pub fn state(&self) -> &[T] {
        &self.x
    }

    /// The current state covariance.
    pub fn covariance(&self) -> MatRef<'_, T> {
        view(&self.p)
    }

    /// The fixed model parameters.
    pub fn theta(&self) -> &[T] {
        &self.theta
    }

    /// The process noise in use (adapted if adaptation is on).
    pub fn process_noise(&self) -> MatRef<'_, T> {
        view(&self.q)
    }

    /// The measurement noise in use (adapted if adaptation is on).
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        view(&self.r)
    }

    /// Number of completed measurement updates.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.level
    }

    /// The innovation of the last update (NaN where missing).
    pub fn last_innovation(&self) -> &[T] {
        &self.ws.innovation
    }

    /// The innovation covariance of the last update (NaN in the rows and
    /// columns of missing components).
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        view(&self.ws.s_full)
    }

    /// The Kalman gain of the last update (N × used components).
    pub fn last_gain(&self) -> MatRef<'_, T> {
        let used = self.ws.upd.used;
        MatRef::from_column_major_slice(&self.ws.upd.k.as_flattened()[..N * used], N, used)
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Freezes state components: not corrected by the update (zero gain
    /// rows) while their uncertainty is carried, the Schmidt–Kalman
    /// "consider" update, as [`Ekf::set_frozen`](crate::Ekf::set_frozen).
    pub fn set_frozen(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", N, frozen.len())?;
        self.frozen.copy_from_slice(frozen);
        self.any_frozen = frozen.iter().any(|&b| b);
        Ok(())
    }

    /// Freezes components `offset..` as given (the joint EKF's parameters).
    pub(crate) fn set_frozen_tail(&mut self, offset: usize, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", N, offset + frozen.len())?;
        self.frozen[offset..].copy_from_slice(frozen);
        self.any_frozen = self.frozen.iter().any(|&b| b);
        Ok(())
    }

    /// Which state components are frozen.
    pub fn frozen(&self) -> &[bool] {
        &self.frozen
    }

    /// Sets the fixed model parameters (length p, finite).
    pub fn set_theta(&mut self, theta: &[T]) -> Result<()> {
        checkpoint::write_vec("theta", &mut self.theta, theta)
    }

    /// The complete filter state; [`restore`](Self::restore) (or the
    /// general [`Ekf::restore`](crate::Ekf::restore)) resumes from it.
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        EkfCheckpoint {
            step: self.step,
            x: self.x.to_vec(),
            p: common::data(&self.p),
            theta: self.theta.clone(),
            q: common::data(&self.q),
            r: common::data(&self.r),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint of a filter of the same dimensions and
    /// configuration (fixed-size or general). On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        let x = common::vector::<T, N>("checkpoint.x", &c.x)?;
        let p = common::from_data::<T, N, N>("checkpoint.p", &c.p)?;
        check_dim("checkpoint.theta", self.theta.len(), c.theta.len())?;
        check_finite("checkpoint.theta", &c.theta)?;
        let q = common::from_data::<T, N, N>("checkpoint.q", &c.q)?;
        let r = common::from_data::<T, MM, MM>("checkpoint.r", &c.r)?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        self.x = x;
        self.p = p;
        self.theta.copy_from_slice(&c.theta);
        self.q = q;
        self.r = r;
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

/// `x⁻ = f(x, θ, u, Δt)` and `P⁻ = F P Fᵀ + Q`; the Jacobian is left in `f`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn predict_state<K: Madd, T: Scalar, M: ProcessJacobian<T> + ?Sized, const N: usize>(
    model: &M,
    x: &[T; N],
    p: &Cols<T, N, N>,
    theta: &[T],
    u: &[T],
    dt: T,
    q: &Cols<T, N, N>,
    f: &mut Cols<T, N, N>,
    fp: &mut Cols<T, N, N>,
    x_out: &mut [T; N],
    p_out: &mut Cols<T, N, N>,
) -> Result<()> {
    model.predict(x, theta, u, dt, x_out)?;
    kernels::fill_zero(f);
    model.df_dx(x, theta, u, dt, kernels::view_mut(f))?;
    check_prediction(x_out, f)?;
    kernels::predict_covariance::<K, T, N>(f, p, q, fp, p_out);
    Ok(())
}

/// Errors if the predicted state or `F` is not finite (the state first,
/// as the model computes it first).
#[inline(always)]
pub(crate) fn check_prediction<T: Scalar, const N: usize>(
    x_out: &[T; N],
    f: &Cols<T, N, N>,
) -> Result<()> {
    if let Some(index) = kernels::first_bad(x_out) {
        return Err(KalmanError::NonFinite {
            what: "process model output f(x)",
            index,
        });
    }
    if let Some(index) = kernels::first_bad_row(f) {
        return Err(KalmanError::NonFinite {
            what: "process Jacobian df/dx",
            index,
        });
    }
    Ok(())
}

/// `ŷ = h(x⁻)`, `H = ∂h/∂x` and the innovation `y − ŷ`, NaN where `y` is
/// non-finite or masked out.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn innovation<
    T: Scalar,
    M: MeasurementJacobian<T> + ?Sized,
    const N: usize,
    const MM: usize,
>(
    model: &M,
    x_prior: &[T; N],
    theta: &[T],
    y: &[T],
    mask: Option<&[bool]>,
    yhat: &mut [T; MM],
    h: &mut Cols<T, MM, N>,
    d: &mut [T; MM],
) -> Result<()> {
    model.measure(x_prior, theta, yhat)?;
    check_finite("measurement model output h(x)", yhat)?;
    kernels::fill_zero(h);
    model.dh_dx(x_prior, theta, kernels::view_mut(h))?;
    if let Some(index) = kernels::first_bad_row(h) {
        return Err(KalmanError::NonFinite {
            what: "measurement Jacobian dh/dx",
            index,
        });
    }
    for i in 0..MM {
        let used = y[i].is_finite() && mask.is_none_or(|mk| mk[i]);
        d[i] = if used { y[i] - yhat[i] } else { T::nan() };
    }
    Ok(())
}
