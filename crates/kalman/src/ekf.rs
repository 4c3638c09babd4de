//! The extended Kalman filter.

use faer::{Mat, MatRef};

use crate::adaptive::{self, NoiseAdaptation};
use crate::bounds::Bounds;
use crate::checkpoint::{self, EkfCheckpoint, MatrixData};
use crate::covariance::{CovarianceRepair, CovarianceUpdate, RepairWorkspace};
use crate::diagnostics::{NisMonitor, NisWindowConfig, StepReport};
use crate::error::{check_dim, check_finite};
use crate::linalg;
use crate::model::{MeasurementJacobian, ProcessJacobian};
use crate::update::{self, UpdateStats, UpdateWorkspace};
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

/// Buffers of the EKF step, allocated once in [`Ekf::new`].
#[derive(Debug)]
struct Workspace<T> {
    x_prior: Vec<T>,
    p_prior: Mat<T>,
    x_post: Vec<T>,
    p_post: Mat<T>,
    f: Mat<T>,
    fp: Mat<T>,
    h: Mat<T>,
    yhat: Vec<T>,
    innovation: Vec<T>,
    residual: Vec<T>,
    s_full: Mat<T>,
    r_tmp: Mat<T>,
    r_hph: Mat<T>,
    upd: UpdateWorkspace<T>,
}

impl<T: Scalar> Workspace<T> {
    fn new(n: usize, m: usize) -> Self {
        Self {
            x_prior: vec![T::zero(); n],
            p_prior: Mat::zeros(n, n),
            x_post: vec![T::zero(); n],
            p_post: Mat::zeros(n, n),
            f: Mat::zeros(n, n),
            fp: Mat::zeros(n, n),
            h: Mat::zeros(m, n),
            yhat: vec![T::zero(); m],
            innovation: vec![T::nan(); m],
            residual: vec![T::zero(); m],
            s_full: Mat::from_fn(m, m, |_, _| T::nan()),
            r_tmp: Mat::zeros(n, m),
            r_hph: Mat::zeros(m, m),
            upd: UpdateWorkspace::new(n, m),
        }
    }
}

/// The extended Kalman filter: a configuration, the current estimate and a
/// preallocated workspace. [`predict`](Ekf::predict), [`update`](Ekf::update)
/// and [`step`](Ekf::step) allocate nothing.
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
pub struct Ekf<T: Scalar, M> {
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
    x: Vec<T>,
    p: Mat<T>,
    theta: Vec<T>,
    q: Mat<T>,
    r: Mat<T>,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: Workspace<T>,
}

impl<T, M> Ekf<T, M>
where
    T: Scalar,
    M: ProcessJacobian<T> + MeasurementJacobian<T>,
{
    /// Builds the filter, validating every dimension and value of `config`
    /// against the model.
    pub fn new(model: M, config: EkfConfig<T>) -> Result<Self> {
        let dims = model.dims();
        let (n, m) = (dims.states, model.measurement_dim());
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
        let mut x = config.x0;
        if let Some(b) = &config.bounds {
            b.clamp(&mut x);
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
            frozen: vec![false; dims.states],
            any_frozen: false,
            x,
            p: linalg::owned_copy(config.p0.as_ref()),
            theta: config.theta,
            q: linalg::owned_copy(config.q.as_ref()),
            r: linalg::owned_copy(config.r.as_ref()),
            step: 0,
            monitor,
            ws: Workspace::new(n, m),
        })
    }

    /// Time update: `x⁻ = f(x, θ, u, Δt)`, `P⁻ = F P Fᵀ + Q`.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.predict_into_workspace(u, dt)?;
        std::mem::swap(&mut self.x, &mut self.ws.x_prior);
        std::mem::swap(&mut self.p, &mut self.ws.p_prior);
        Ok(())
    }

    /// Measurement update with measurement `y` (non-finite components are
    /// missing).
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// Measurement update using only the components where `mask` is true
    /// (and `y` is finite).
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.ws.x_prior.copy_from_slice(&self.x);
        self.ws.p_prior.copy_from(&self.p);
        self.update_from_workspace_prior(y, mask)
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
        self.predict_into_workspace(u, dt)?;
        self.update_from_workspace_prior(y, mask)
    }

    fn predict_into_workspace(&mut self, u: &[T], dt: T) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        let ws = &mut self.ws;
        predict_state(
            &self.model,
            &self.x,
            self.p.as_ref(),
            &self.theta,
            u,
            dt,
            self.q.as_ref(),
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

    fn update_from_workspace_prior(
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
            Some(rw) => rw.apply(self.repair, ws.p_prior.as_mut())?,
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
        ws.upd.select(&ws.innovation, mask);
        let stats = ws.upd.update(
            "innovation covariance",
            step,
            &ws.x_prior,
            ws.p_prior.as_ref(),
            ws.h.as_ref(),
            self.r.as_ref(),
            self.covariance_update,
            self.any_frozen.then_some(&self.frozen[..]),
            &mut ws.x_post,
            ws.p_post.as_mut(),
        )?;
        if let Some(b) = &self.bounds {
            b.clamp(&mut ws.x_post);
        }
        let repaired = repaired_prior
            | match &mut self.repair_ws {
                Some(rw) => rw.apply(self.repair, ws.p_post.as_mut())?,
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
        // (No adaptation without measurements: Q must not decay during a gap.)
        if let (Some(alpha), true) = (self.noise_adaptation.q_alpha(), stats.dof > 0) {
            for (dx, x0) in ws.x_prior.iter_mut().zip(&ws.x_post) {
                *dx = *x0 - *dx; // x_prior now holds K d
            }
            adaptive::adapt_q(self.q.as_mut(), alpha, &ws.x_prior);
        }
        if let (Some(alpha), true) = (adapt_r, stats.dof > 0) {
            adaptive::adapt_r(
                self.r.as_mut(),
                alpha,
                &ws.upd.active[..stats.dof],
                &ws.residual,
                ws.upd.h_active(),
                ws.p_post.as_ref(),
                ws.r_tmp.as_mut(),
                ws.r_hph.as_mut(),
            );
        }
        std::mem::swap(&mut self.x, &mut ws.x_post);
        std::mem::swap(&mut self.p, &mut ws.p_post);
        scatter_innovation_covariance(&ws.upd, &mut ws.s_full);
        self.step = step;
        Ok(report_with_repair(
            step,
            stats,
            self.monitor.as_mut(),
            repaired,
        ))
    }
}

impl<T: Scalar, M> Ekf<T, M> {
    /// The current state estimate.
    pub fn state(&self) -> &[T] {
        &self.x
    }

    /// The current state covariance.
    pub fn covariance(&self) -> MatRef<'_, T> {
        self.p.as_ref()
    }

    /// The fixed model parameters.
    pub fn theta(&self) -> &[T] {
        &self.theta
    }

    /// The process noise in use (adapted if adaptation is on).
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.q.as_ref()
    }

    /// The measurement noise in use (adapted if adaptation is on).
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.r.as_ref()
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
        &self.ws.innovation
    }

    /// The innovation covariance `S` of the last update (m × m; NaN in the
    /// rows and columns of missing components). Written only when an update
    /// succeeds.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ws.s_full.as_ref()
    }

    /// The Kalman gain of the last update (n × used components). After a
    /// failed step it is not meaningful (the columns follow the attempt's
    /// components); the next successful step sets it.
    pub fn last_gain(&self) -> MatRef<'_, T> {
        self.ws.upd.gain()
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
    pub(crate) fn set_frozen_param_tail(&mut self, offset: usize, frozen: &[bool]) -> Result<()> {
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
    /// resumes bit for bit.
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        EkfCheckpoint {
            step: self.step,
            x: self.x.clone(),
            p: MatrixData::from_mat(self.p.as_ref()),
            theta: self.theta.clone(),
            q: MatrixData::from_mat(self.q.as_ref()),
            r: MatrixData::from_mat(self.r.as_ref()),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint taken from a filter of the same dimensions and
    /// configuration. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        // Validate everything into scratch first so a bad checkpoint changes nothing.
        let ws = &mut self.ws;
        checkpoint::write_vec("checkpoint.x", &mut ws.x_post, &c.x)?;
        c.p.write_into("checkpoint.p", &mut ws.p_post)?;
        check_dim("checkpoint.theta", self.theta.len(), c.theta.len())?;
        check_finite("checkpoint.theta", &c.theta)?;
        let mut q = linalg::owned_copy(self.q.as_ref());
        c.q.write_into("checkpoint.q", &mut q)?;
        let mut r = linalg::owned_copy(self.r.as_ref());
        c.r.write_into("checkpoint.r", &mut r)?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        std::mem::swap(&mut self.x, &mut ws.x_post);
        std::mem::swap(&mut self.p, &mut ws.p_post);
        self.theta.copy_from_slice(&c.theta);
        self.q = q;
        self.r = r;
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

/// `x⁻ = f(x, θ, u, Δt)` and `P⁻ = F P Fᵀ + Q` into `x_out`, `p_out`; the
/// Jacobian is left in `f`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn predict_state<T: Scalar, M: ProcessJacobian<T> + ?Sized>(
    model: &M,
    x: &[T],
    p: MatRef<'_, T>,
    theta: &[T],
    u: &[T],
    dt: T,
    q: MatRef<'_, T>,
    f: &mut Mat<T>,
    fp: &mut Mat<T>,
    x_out: &mut [T],
    p_out: &mut Mat<T>,
) -> Result<()> {
    model.predict(x, theta, u, dt, x_out)?;
    check_finite("process model output f(x)", x_out)?;
    f.fill(T::zero());
    model.df_dx(x, theta, u, dt, f.as_mut())?;
    if !linalg::all_finite(f.as_ref()) {
        return Err(KalmanError::NonFinite {
            what: "process Jacobian df/dx",
            index: first_bad_row(f.as_ref()),
        });
    }
    update::predict_covariance(f.as_ref(), p, q, fp.as_mut(), p_out.as_mut());
    Ok(())
}

/// `ŷ = h(x⁻)`, `H = ∂h/∂x`, and the full-length innovation `y − ŷ`, NaN
/// where `y` is non-finite or masked out.
#[allow(clippy::too_many_arguments)]
pub(crate) fn innovation<T: Scalar, M: MeasurementJacobian<T> + ?Sized>(
    model: &M,
    x_prior: &[T],
    theta: &[T],
    y: &[T],
    mask: Option<&[bool]>,
    yhat: &mut [T],
    h: &mut Mat<T>,
    d: &mut [T],
) -> Result<()> {
    model.measure(x_prior, theta, yhat)?;
    check_finite("measurement model output h(x)", yhat)?;
    h.fill(T::zero());
    model.dh_dx(x_prior, theta, h.as_mut())?;
    if !linalg::all_finite(h.as_ref()) {
        return Err(KalmanError::NonFinite {
            what: "measurement Jacobian dh/dx",
            index: first_bad_row(h.as_ref()),
        });
    }
    for i in 0..d.len() {
        let used = y[i].is_finite() && mask.is_none_or(|mk| mk[i]);
        d[i] = if used { y[i] - yhat[i] } else { T::nan() };
    }
    Ok(())
}

pub(crate) fn first_bad_row<T: Scalar>(a: MatRef<'_, T>) -> usize {
    (0..a.nrows())
        .find(|&i| (0..a.ncols()).any(|j| !a[(i, j)].is_finite()))
        .unwrap_or(0)
}

/// Copies the used block of S into the full m × m matrix, NaN elsewhere.
pub(crate) fn scatter_innovation_covariance<T: Scalar>(
    upd: &UpdateWorkspace<T>,
    s_full: &mut Mat<T>,
) {
    s_full.fill(T::nan());
    let act = &upd.active[..upd.used];
    for (a, &i) in act.iter().enumerate() {
        for (b, &k) in act.iter().enumerate() {
            s_full[(i, k)] = upd.s[(a, b)];
        }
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
