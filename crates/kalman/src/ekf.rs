//! The extended Kalman filter, written once for both backends
//! ([`Dynamic`] and [`Fixed`]).

use faer::{Mat, MatRef};

use crate::adaptive::NoiseAdaptation;
use crate::backend::simd::call::{PREDICT, STEP, UPDATE};
use crate::backend::simd::{Arithmetic, SimdLevel, SimdTask, check_level, run_at};
use crate::backend::{Backend, Dynamic, Fixed, MatrixStorage, VectorStorage};
use crate::bounds::Bounds;
use crate::checkpoint::{self, EkfCheckpoint, MatrixData};
use crate::covariance::{CovarianceRepair, CovarianceUpdate, RepairWorkspace};
use crate::diagnostics::{NisMonitor, NisWindowConfig, StepReport};
use crate::error::{check_dim, check_finite};
use crate::linalg;
use crate::model::{MeasurementJacobian, ProcessJacobian};
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

/// Configuration of an [`Ekf`]: initial estimate, noise, and options.
///
/// Matrices are faer [`Mat`]s (re-exported as [`kalman::faer`](crate::faer)).
#[derive(Debug, Clone)]
pub struct EkfConfig<T> {
    /// Initial state estimate `x₀` (length n).
    pub x0: Vec<T>,
    /// Initial covariance `P₀` (n × n, symmetric positive semi-definite).
    pub p0: Mat<T>,
    /// Process noise `Q` (n × n, symmetric positive semi-definite).
    pub q: Mat<T>,
    /// Measurement noise `R` (m × m, symmetric positive definite).
    pub r: Mat<T>,
    /// Fixed parameters passed to the model (length p; empty if p = 0).
    pub theta: Vec<T>,
    /// Covariance update form (Joseph by default).
    pub covariance_update: CovarianceUpdate,
    /// Noise adaptation policy (fixed by default).
    pub noise_adaptation: NoiseAdaptation,
    /// Windowed NIS test, off by default.
    pub nis_window: Option<NisWindowConfig>,
    /// Box bounds on the state, none by default.
    pub bounds: Option<Bounds<T>>,
    /// Covariance repair policy, off by default.
    pub covariance_repair: CovarianceRepair,
}

impl<T: Scalar> EkfConfig<T> {
    /// A configuration with the given initial estimate and noise, Joseph
    /// form, fixed noise, no NIS window, no bounds, no parameters.
    pub fn new(x0: Vec<T>, p0: Mat<T>, q: Mat<T>, r: Mat<T>) -> Self {
        Self {
            x0,
            p0,
            q,
            r,
            theta: Vec::new(),
            covariance_update: CovarianceUpdate::default(),
            noise_adaptation: NoiseAdaptation::default(),
            nis_window: None,
            bounds: None,
            covariance_repair: CovarianceRepair::Off,
        }
    }

    /// Sets the fixed model parameters.
    pub fn with_theta(mut self, theta: Vec<T>) -> Self {
        self.theta = theta;
        self
    }

    /// Sets the covariance update form.
    pub fn with_covariance_update(mut self, form: CovarianceUpdate) -> Self {
        self.covariance_update = form;
        self
    }

    /// Sets the noise adaptation policy.
    pub fn with_noise_adaptation(mut self, policy: NoiseAdaptation) -> Self {
        self.noise_adaptation = policy;
        self
    }

    /// Turns on the windowed NIS test.
    pub fn with_nis_window(mut self, window: NisWindowConfig) -> Self {
        self.nis_window = Some(window);
        self
    }

    /// Sets box bounds on the state.
    pub fn with_bounds(mut self, bounds: Bounds<T>) -> Self {
        self.bounds = Some(bounds);
        self
    }

    /// Sets the covariance repair policy.
    pub fn with_covariance_repair(mut self, policy: CovarianceRepair) -> Self {
        self.covariance_repair = policy;
        self
    }
}

/// Buffers of the EKF step, allocated once when the filter is built.
#[derive(Debug)]
struct Workspace<T: Scalar, B: Backend<T>> {
    x_prior: B::StateVec,
    p_prior: B::StateMat,
    x_post: B::StateVec,
    p_post: B::StateMat,
    f: B::StateMat,
    fp: B::StateMat,
    h: B::MeasJac,
    yhat: B::MeasVec,
    innovation: B::MeasVec,
    residual: B::MeasVec,
    s_full: B::MeasMat,
    upd: B::Update,
}

impl<T: Scalar, B: Backend<T>> Workspace<T, B> {
    fn new(n: usize, m: usize) -> Self {
        let zero = T::zero();
        Self {
            x_prior: VectorStorage::filled(n, zero),
            p_prior: MatrixStorage::filled(n, n, zero),
            x_post: VectorStorage::filled(n, zero),
            p_post: MatrixStorage::filled(n, n, zero),
            f: MatrixStorage::filled(n, n, zero),
            fp: MatrixStorage::filled(n, n, zero),
            h: MatrixStorage::filled(m, n, zero),
            yhat: VectorStorage::filled(m, zero),
            innovation: VectorStorage::filled(m, T::nan()),
            residual: VectorStorage::filled(m, zero),
            s_full: MatrixStorage::filled(m, m, T::nan()),
            upd: B::new_update(n, m),
        }
    }
}

/// The general extended Kalman filter, with its sizes known at run time
/// (faer matrices and kernels): [`ExtendedKalmanFilter`] on the
/// [`Dynamic`] backend.
pub type Ekf<T, M> = ExtendedKalmanFilter<T, M, Dynamic>;

/// The extended Kalman filter of a model with `N` states and `MM`
/// measurement components fixed at compile time (stack arrays, SIMD
/// kernels chosen at run time): [`ExtendedKalmanFilter`] on the
/// [`Fixed`] backend. Up to a few dozen states it is several times faster
/// than [`Ekf`] (`docs/performance.md`); its checkpoints are
/// interchangeable with [`Ekf`]'s.
///
/// ```
/// use kalman::{Dims, EkfConfig, Measurement, MeasurementJacobian, Process, ProcessJacobian,
///              Result, SmallEkf};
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
pub type SmallEkf<T, M, const N: usize, const MM: usize> = ExtendedKalmanFilter<T, M, Fixed<N, MM>>;

/// The extended Kalman filter on a linear-algebra [`Backend`]: a
/// configuration, the current estimate and a preallocated workspace.
/// [`predict`](Self::predict), [`update`](Self::update) and
/// [`step`](Self::step) allocate nothing. Use it through [`Ekf`] (sizes at
/// run time) or [`SmallEkf`] (sizes at compile time); the code is the same.
///
/// A non-finite measurement component is treated as missing and left out of
/// that update (so is a component whose mask entry is `false`). Every call
/// is atomic: on error the filter is exactly as before the call.
///
/// ```
/// use kalman::{Dims, Ekf, EkfConfig, Measurement, MeasurementJacobian, Process,
///              ProcessJacobian, Result};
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
/// let mut ekf = Ekf::new(Walk, config)?;
/// let report = ekf.step(&[], 1.0, &[2.0])?;
/// // Equal prior and measurement variance: the estimate lands halfway.
/// assert!((ekf.state()[0] - 1.0).abs() < 1e-12);
/// assert!((ekf.covariance()[(0, 0)] - 0.5).abs() < 1e-12);
/// assert!((report.nis - 2.0).abs() < 1e-12); // d = 2, S = 2
/// // A missing measurement leaves the estimate alone.
/// let report = ekf.step(&[], 1.0, &[f64::NAN])?;
/// assert_eq!(report.dof, 0);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct ExtendedKalmanFilter<T: Scalar, M, B: Backend<T>> {
    model: M,
    m: usize,
    inputs: usize,
    covariance_update: CovarianceUpdate,
    noise_adaptation: NoiseAdaptation,
    bounds: Option<Bounds<T>>,
    repair: CovarianceRepair,
    repair_ws: Option<RepairWorkspace<T>>,
    frozen: Vec<bool>,
    any_frozen: bool,
    level: SimdLevel,
    x: B::StateVec,
    p: B::StateMat,
    theta: Vec<T>,
    q: B::StateMat,
    r: B::MeasMat,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: Workspace<T, B>,
}

impl<T, M, B> ExtendedKalmanFilter<T, M, B>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
    B: Backend<T>,
{
    /// Builds the filter, validating every dimension and value of `config`
    /// against the model (and, on the [`Fixed`] backend, the model's
    /// sizes against the compiled ones). The fixed backend's step runs at
    /// [`SimdLevel::detect`].
    pub fn new(model: M, config: EkfConfig<T>) -> Result<Self> {
        let dims = model.dims();
        let (n, m) = (dims.states, model.measurement_dim());
        B::check_sizes(n, m)?;
        check_dim("x0", n, config.x0.len())?;
        check_finite("x0", &config.x0)?;
        check_dim("theta", dims.params, config.theta.len())?;
        check_finite("theta", &config.theta)?;
        linalg::validate_covariance("p0", &config.p0, n, false)?;
        linalg::validate_covariance("q", &config.q, n, false)?;
        linalg::validate_covariance("r", &config.r, m, true)?;
        config.noise_adaptation.validate()?;
        config.covariance_repair.validate()?;
        if let Some(b) = &config.bounds {
            check_dim("bounds", n, b.len())?;
        }
        let monitor = config.nis_window.map(NisMonitor::new).transpose()?;
        let mut x = B::StateVec::filled(n, T::zero());
        x.as_mut().copy_from_slice(&config.x0);
        if let Some(b) = &config.bounds {
            b.clamp(x.as_mut());
        }
        Ok(Self {
            model,
            m,
            inputs: dims.inputs,
            covariance_update: config.covariance_update,
            noise_adaptation: config.noise_adaptation,
            bounds: config.bounds,
            repair: config.covariance_repair,
            repair_ws: (config.covariance_repair != CovarianceRepair::Off)
                .then(|| RepairWorkspace::new(n)),
            frozen: vec![false; n],
            any_frozen: false,
            level: if B::DISPATCHED {
                SimdLevel::detect()
            } else {
                SimdLevel::Baseline
            },
            x,
            p: B::StateMat::copied(config.p0.as_ref()),
            theta: config.theta,
            q: B::StateMat::copied(config.q.as_ref()),
            r: B::MeasMat::copied(config.r.as_ref()),
            step: 0,
            monitor,
            ws: Workspace::new(n, m),
        })
    }

    /// Time update: `x⁻ = f(x, θ, u, Δt)`, `P⁻ = F P Fᵀ + Q`.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.dispatch::<PREDICT>(u, dt, &[], None).map(|_| ())
    }

    /// Measurement update with measurement `y` (non-finite components are
    /// missing).
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// Measurement update using only the components where `mask` is true
    /// (and `y` is finite).
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.dispatch::<UPDATE>(&[], T::zero(), y, mask)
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
        self.dispatch::<STEP>(u, dt, y, mask)
    }

    /// Runs `op` with the kernels of the filter's SIMD level.
    fn dispatch<const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        let level = self.level;
        let task = EkfTask::<'_, _, _, _, OP> {
            filter: self,
            u,
            dt,
            y,
            mask,
        };
        run_at(B::DISPATCHED, level, task)
    }

    #[inline(always)]
    fn run<K: Arithmetic, const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        match OP {
            PREDICT => {
                self.predict_into_workspace::<K>(u, dt)?;
                self.x.take(&mut self.ws.x_prior);
                self.p.take(&mut self.ws.p_prior);
                Ok(no_report())
            }
            UPDATE => {
                self.ws.x_prior.assign(&self.x);
                self.ws.p_prior.assign(&self.p);
                self.update_from_workspace_prior::<K>(y, mask)
            }
            _ => {
                self.predict_into_workspace::<K>(u, dt)?;
                self.update_from_workspace_prior::<K>(y, mask)
            }
        }
    }

    /// The prediction into the workspace's prior (paper Eqs. 21–22).
    #[inline(always)]
    fn predict_into_workspace<K: Arithmetic>(&mut self, u: &[T], dt: T) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        let ws = &mut self.ws;
        let x = self.x.as_ref();
        self.model
            .predict(x, &self.theta, u, dt, ws.x_prior.as_mut())?;
        check_finite("process model output f(x)", ws.x_prior.as_ref())?;
        ws.f.fill_zero();
        self.model.df_dx(x, &self.theta, u, dt, ws.f.view_mut())?;
        if let Some(index) = ws.f.first_bad_row() {
            return Err(KalmanError::NonFinite {
                what: "process Jacobian df/dx",
                index,
            });
        }
        B::predict_covariance::<K>(&ws.f, &self.p, &self.q, &mut ws.fp, &mut ws.p_prior);
        if let Some(b) = &self.bounds {
            b.clamp(ws.x_prior.as_mut());
        }
        Ok(())
    }

    /// The correction of the workspace's prior by `y` (paper Eqs. 23–25),
    /// the noise adaptation (Eq. 34) and the commit.
    #[inline(always)]
    fn update_from_workspace_prior<K: Arithmetic>(
        &mut self,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        check_dim("measurement y", self.m, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", self.m, mk.len())?;
        }
        let step = self.step + 1;
        let ws = &mut self.ws;
        let repaired_prior = match &mut self.repair_ws {
            Some(rw) => rw.apply(self.repair, ws.p_prior.view_mut())?,
            None => false,
        };
        innovation(
            &self.model,
            ws.x_prior.as_ref(),
            &self.theta,
            y,
            mask,
            ws.yhat.as_mut(),
            &mut ws.h,
            ws.innovation.as_mut(),
        )?;
        B::select(&mut ws.upd, &ws.innovation);
        let stats = B::update::<K>(
            &mut ws.upd,
            "innovation covariance",
            step,
            &ws.x_prior,
            &ws.p_prior,
            &ws.h,
            &self.r,
            self.covariance_update,
            self.any_frozen.then_some(&self.frozen[..]),
            &mut ws.x_post,
            &mut ws.p_post,
        )?;
        if let Some(b) = &self.bounds {
            b.clamp(ws.x_post.as_mut());
        }
        let repaired = repaired_prior
            | match &mut self.repair_ws {
                Some(rw) => rw.apply(self.repair, ws.p_post.view_mut())?,
                None => false,
            };
        let adapt_r = self.noise_adaptation.r_alpha();
        if adapt_r.is_some() && stats.dof > 0 {
            let residual = ws.residual.as_mut();
            self.model
                .measure(ws.x_post.as_ref(), &self.theta, residual)?;
            check_finite("measurement model output h(x⁺)", residual)?;
            for (e, yi) in residual.iter_mut().zip(y) {
                *e = *yi - *e;
            }
        }
        // Everything fallible is done: commit.
        // (No adaptation without measurements: Q must not decay during a gap.)
        if let (Some(alpha), true) = (self.noise_adaptation.q_alpha(), stats.dof > 0) {
            for (dx, x1) in ws.x_prior.as_mut().iter_mut().zip(ws.x_post.as_ref()) {
                *dx = *x1 - *dx; // x_prior now holds K d
            }
            B::adapt_q(&mut self.q, alpha, &ws.x_prior);
        }
        if let (Some(alpha), true) = (adapt_r, stats.dof > 0) {
            B::adapt_r(&mut ws.upd, &mut self.r, alpha, &ws.residual, &ws.p_post);
        }
        self.x.take(&mut ws.x_post);
        self.p.take(&mut ws.p_post);
        B::scatter_s(&ws.upd, &mut ws.s_full);
        self.step = step;
        Ok(report_with_repair(
            step,
            stats,
            self.monitor.as_mut(),
            repaired,
        ))
    }
}

/// One call of the filter, compiled per SIMD level.
struct EkfTask<'a, T: Scalar, M, B: Backend<T>, const OP: u8> {
    filter: &'a mut ExtendedKalmanFilter<T, M, B>,
    u: &'a [T],
    dt: T,
    y: &'a [T],
    mask: Option<&'a [bool]>,
}

impl<T, M, B, const OP: u8> SimdTask for EkfTask<'_, T, M, B, OP>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
    B: Backend<T>,
{
    type Output = Result<StepReport<T>>;
    #[inline(always)]
    fn run<K: Arithmetic>(self) -> Self::Output {
        self.filter.run::<K, OP>(self.u, self.dt, self.y, self.mask)
    }
}

impl<T: Scalar, M, const N: usize, const MM: usize> ExtendedKalmanFilter<T, M, Fixed<N, MM>> {
    /// Runs the step at `level` instead of the detected one (e.g. the
    /// baseline, to compare). Errors if the CPU does not support it.
    pub fn with_simd_level(mut self, level: SimdLevel) -> Result<Self> {
        check_level(level)?;
        self.level = level;
        Ok(self)
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.level
    }
}

impl<T: Scalar, M, B: Backend<T>> ExtendedKalmanFilter<T, M, B> {
    /// The current state estimate.
    pub fn state(&self) -> &[T] {
        self.x.as_ref()
    }

    /// The current state covariance.
    pub fn covariance(&self) -> MatRef<'_, T> {
        self.p.view()
    }

    /// The fixed model parameters.
    pub fn theta(&self) -> &[T] {
        &self.theta
    }

    /// The process noise in use (adapted if adaptation is on).
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.q.view()
    }

    /// The measurement noise in use (adapted if adaptation is on).
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.r.view()
    }

    /// Number of completed measurement updates.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The innovation `y − h(x⁻)` of the last update (NaN where missing).
    ///
    /// After a step that failed, the innovation of that attempt (what the
    /// failure saw); the estimate and everything a checkpoint holds are as
    /// before the step, and the next successful step overwrites it.
    pub fn last_innovation(&self) -> &[T] {
        self.ws.innovation.as_ref()
    }

    /// The innovation covariance `S` of the last update (m × m; NaN in the
    /// rows and columns of missing components). Written only when an update
    /// succeeds.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ws.s_full.view()
    }

    /// The Kalman gain of the last update (n × used components). After a
    /// failed step it is not meaningful (the columns follow the attempt's
    /// components); the next successful step sets it.
    pub fn last_gain(&self) -> MatRef<'_, T> {
        B::gain(&self.ws.upd)
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Freezes state components: a frozen component is not corrected by the
    /// measurement update (its gain row is zero) but its uncertainty is
    /// still carried, the Schmidt–Kalman "consider" update. Use it to hold
    /// a quantity while the data cannot inform it. The covariance of such a
    /// step is computed in Joseph form, which holds for any gain.
    ///
    /// `frozen` has one entry per state; all `false` restores the ordinary
    /// update. The setting stays until changed.
    pub fn set_frozen(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", self.frozen.len(), frozen.len())?;
        self.frozen.copy_from_slice(frozen);
        self.any_frozen = frozen.iter().any(|&b| b);
        Ok(())
    }

    /// Freezes components `offset..offset + frozen.len()` as given and
    /// unfreezes none of the others (for the joint EKF's parameter tail).
    pub(crate) fn set_frozen_tail(&mut self, offset: usize, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", self.frozen.len(), offset + frozen.len())?;
        self.frozen[offset..].copy_from_slice(frozen);
        self.any_frozen = self.frozen.iter().any(|&b| b);
        Ok(())
    }

    /// Which state components are frozen (see [`set_frozen`](Self::set_frozen)).
    pub fn frozen(&self) -> &[bool] {
        &self.frozen
    }

    /// Sets the fixed model parameters (length p, finite).
    pub fn set_theta(&mut self, theta: &[T]) -> Result<()> {
        checkpoint::write_vec("theta", &mut self.theta, theta)
    }

    /// The complete filter state, serialisable; [`restore`](Self::restore)
    /// resumes bit for bit, on either backend.
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        EkfCheckpoint {
            step: self.step,
            x: self.x.as_ref().to_vec(),
            p: MatrixData::from_mat(self.p.view()),
            theta: self.theta.clone(),
            q: MatrixData::from_mat(self.q.view()),
            r: MatrixData::from_mat(self.r.view()),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint taken from a filter of the same dimensions and
    /// configuration, on either backend. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        // Validate everything into scratch first so a bad checkpoint changes nothing.
        let ws = &mut self.ws;
        checkpoint::write_vec("checkpoint.x", ws.x_post.as_mut(), &c.x)?;
        c.p.write_view("checkpoint.p", ws.p_post.view_mut())?;
        check_dim("checkpoint.theta", self.theta.len(), c.theta.len())?;
        check_finite("checkpoint.theta", &c.theta)?;
        let mut q = self.q.clone();
        c.q.write_view("checkpoint.q", q.view_mut())?;
        let mut r = self.r.clone();
        c.r.write_view("checkpoint.r", r.view_mut())?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        self.x.take(&mut ws.x_post);
        self.p.take(&mut ws.p_post);
        self.theta.copy_from_slice(&c.theta);
        self.q = q;
        self.r = r;
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

/// `ŷ = h(x⁻)`, `H = ∂h/∂x`, and the full-length innovation `y − ŷ`, NaN
/// where `y` is non-finite or masked out.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn innovation<T: Scalar, M: MeasurementJacobian<T> + ?Sized>(
    model: &M,
    x_prior: &[T],
    theta: &[T],
    y: &[T],
    mask: Option<&[bool]>,
    yhat: &mut [T],
    h: &mut impl MatrixStorage<T>,
    d: &mut [T],
) -> Result<()> {
    model.measure(x_prior, theta, yhat)?;
    check_finite("measurement model output h(x)", yhat)?;
    h.fill_zero();
    model.dh_dx(x_prior, theta, h.view_mut())?;
    if let Some(index) = h.first_bad_row() {
        return Err(KalmanError::NonFinite {
            what: "measurement Jacobian dh/dx",
            index,
        });
    }
    for i in 0..d.len() {
        let used = y[i].is_finite() && mask.is_none_or(|mk| mk[i]);
        d[i] = if used { y[i] - yhat[i] } else { T::nan() };
    }
    Ok(())
}

/// The report of a call that made no measurement update (a prediction).
pub(crate) fn no_report<T: Scalar>() -> StepReport<T> {
    StepReport {
        step: 0,
        dof: 0,
        nis: T::zero(),
        log_likelihood: T::zero(),
        nis_window: None,
        covariance_repaired: false,
        gated: false,
    }
}

/// The step report with the covariance-repair flag, pushing NIS into the
/// window monitor if there is one.
pub(crate) fn report_with_repair<T: Scalar>(
    step: u64,
    stats: UpdateStats<T>,
    monitor: Option<&mut NisMonitor>,
    covariance_repaired: bool,
) -> StepReport<T> {
    let nis_window = monitor.map(|mon| mon.push(stats.nis.to_f64_lossless(), stats.dof));
    StepReport {
        step,
        dof: stats.dof,
        nis: stats.nis,
        log_likelihood: stats.log_likelihood(),
        nis_window,
        covariance_repaired,
        gated: false,
    }
}
