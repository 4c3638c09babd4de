//! The dual extended Kalman filter (Wan & Nelson): a state EKF and a
//! parameter EKF run in parallel on the same innovation (paper Eqs. 19–31).

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::adaptive::NoiseAdaptation;
use crate::backend::simd::call::{PREDICT, STEP, UPDATE};
use crate::backend::simd::{Arithmetic, SimdLevel, SimdTask, check_level, run_at};
use crate::backend::{
    Backend, DualBackend, DualWorkspace, Dynamic, FixedDual, MatrixStorage, ParamOf, StateOf,
    VectorStorage,
};
use crate::bounds::Bounds;
use crate::checkpoint::{self, DualEkfCheckpoint, MatrixData};
use crate::covariance::{CovarianceRepair, CovarianceUpdate, RepairWorkspace};
use crate::diagnostics::{NisMonitor, NisWindowConfig, StepReport};
use crate::ekf::{innovation, no_report, report_with_repair};
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::linalg;
use crate::model::{
    ConstantParameters, MeasurementJacobian, MeasurementParamJacobian, ParameterProcessJacobian,
    ProcessJacobian, ProcessParamJacobian,
};
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

/// How the parameter filter's measurement Jacobian `H_θ` is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamJacobianMode {
    /// The paper's static form (Eq. 31): `H_θ = H_x ∂f/∂θ + ∂h/∂θ`, with
    /// `∂f/∂θ` at the previous estimate. It sees θ only through one step of
    /// the dynamics.
    #[default]
    Static,
    /// Wan & Nelson's recurrent form: carry `W = ∂x/∂θ` through time,
    /// `W⁻_k = F W_{k−1} + ∂f/∂θ`, `H_θ = H_x W⁻_k + ∂h/∂θ`,
    /// `W_k = (I − K_x H_x) W⁻_k`.
    Recurrent,
}

/// Configuration of a dual EKF ([`DualEkf`], [`SmallDualEkf`]).
#[derive(Debug, Clone)]
pub struct DualEkfConfig<T> {
    /// Initial state `x₀` (n).
    pub x0: Vec<T>,
    /// Initial state covariance (n × n).
    pub p_x0: Mat<T>,
    /// State process noise `Q_x` (n × n).
    pub q_x: Mat<T>,
    /// Measurement noise of the state filter `R_x` (m × m).
    pub r_x: Mat<T>,
    /// Initial parameters `θ₀` (p).
    pub theta0: Vec<T>,
    /// Initial parameter covariance (p × p).
    pub p_theta0: Mat<T>,
    /// Parameter process noise `Q_θ` (p × p).
    pub q_theta: Mat<T>,
    /// Measurement noise of the parameter filter; `None` uses `R_x`
    /// (paper Eq. 32: `R_x = R_θ`), and follows its adaptation.
    pub r_theta: Option<Mat<T>>,
    /// Static (paper) or recurrent parameter Jacobian.
    pub param_jacobian: ParamJacobianMode,
    /// Box bounds on the parameters.
    pub bounds: Option<Bounds<T>>,
    /// Covariance update form of both filters.
    pub covariance_update: CovarianceUpdate,
    /// Noise adaptation of the state filter (`Q_x`, `R_x`).
    pub noise_adaptation: NoiseAdaptation,
    /// Windowed NIS test on the state filter's innovation.
    pub nis_window: Option<NisWindowConfig>,
    /// Covariance repair policy for both covariances, off by default.
    pub covariance_repair: CovarianceRepair,
}

impl<T: Scalar> DualEkfConfig<T> {
    /// A configuration with the paper's defaults for the options: static
    /// Jacobian, `R_θ = R_x`, Joseph form, fixed noise, no bounds.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        x0: Vec<T>,
        p_x0: Mat<T>,
        q_x: Mat<T>,
        r_x: Mat<T>,
        theta0: Vec<T>,
        p_theta0: Mat<T>,
        q_theta: Mat<T>,
    ) -> Self {
        Self {
            x0,
            p_x0,
            q_x,
            r_x,
            theta0,
            p_theta0,
            q_theta,
            r_theta: None,
            param_jacobian: ParamJacobianMode::default(),
            bounds: None,
            covariance_update: CovarianceUpdate::default(),
            noise_adaptation: NoiseAdaptation::default(),
            nis_window: None,
            covariance_repair: CovarianceRepair::Off,
        }
    }

    /// Sets the parameter-Jacobian variant.
    pub fn with_param_jacobian(mut self, mode: ParamJacobianMode) -> Self {
        self.param_jacobian = mode;
        self
    }

    /// Sets a separate measurement noise for the parameter filter.
    pub fn with_r_theta(mut self, r_theta: Mat<T>) -> Self {
        self.r_theta = Some(r_theta);
        self
    }

    /// Sets box bounds on the parameters.
    pub fn with_bounds(mut self, bounds: Bounds<T>) -> Self {
        self.bounds = Some(bounds);
        self
    }

    /// Sets the covariance update form.
    pub fn with_covariance_update(mut self, form: CovarianceUpdate) -> Self {
        self.covariance_update = form;
        self
    }

    /// Sets the noise adaptation policy of the state filter.
    pub fn with_noise_adaptation(mut self, policy: NoiseAdaptation) -> Self {
        self.noise_adaptation = policy;
        self
    }

    /// Turns on the windowed NIS test.
    pub fn with_nis_window(mut self, window: NisWindowConfig) -> Self {
        self.nis_window = Some(window);
        self
    }

    /// Sets the covariance repair policy.
    pub fn with_covariance_repair(mut self, policy: CovarianceRepair) -> Self {
        self.covariance_repair = policy;
        self
    }
}

type XVec<T, B> = <StateOf<T, B> as Backend<T>>::StateVec;
type XMat<T, B> = <StateOf<T, B> as Backend<T>>::StateMat;
type TVec<T, B> = <ParamOf<T, B> as Backend<T>>::StateVec;
type TMat<T, B> = <ParamOf<T, B> as Backend<T>>::StateMat;
type MMat<T, B> = <StateOf<T, B> as Backend<T>>::MeasMat;

/// The dual EKF with its sizes known at run time (faer matrices and
/// kernels): [`DualExtendedKalmanFilter`] on the [`Dynamic`] backend.
///
/// See `crates/models-test/tests/dual_joint.rs` for a complete example on
/// the mass–spring–damper model.
pub type DualEkf<T, M, PP = ConstantParameters> = DualExtendedKalmanFilter<T, M, PP, Dynamic>;

/// The dual EKF for `N` states, `P` parameters and `MM` measurement
/// components fixed at compile time: [`DualExtendedKalmanFilter`] on the
/// [`FixedDual`] backend (stack arrays, the two corrections side by side,
/// the step compiled for the CPU's vector instructions, [`SimdLevel`]).
/// For small models; the general [`DualEkf`] takes over from a few dozen
/// states on.
///
/// ```
/// use kalman::small::SmallDualEkf;
/// use kalman::{diag, ConstantParameters, DualEkf, DualEkfConfig, Dims, Measurement,
///              MeasurementJacobian, MeasurementParamJacobian, Process, ProcessJacobian,
///              ProcessParamJacobian, Result};
/// use kalman::faer::MatMut;
///
/// /// x' = a x + u with unknown a, x measured.
/// struct Gain;
/// impl Process<f64> for Gain {
///     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 1 } }
///     fn predict(&self, x: &[f64], th: &[f64], u: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = th[0] * x[0] + u[0];
///         Ok(())
///     }
/// }
/// impl ProcessJacobian<f64> for Gain {
///     fn df_dx(&self, _: &[f64], th: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
///         f[(0, 0)] = th[0];
///         Ok(())
///     }
/// }
/// impl ProcessParamJacobian<f64> for Gain {
///     fn df_dtheta(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
///         g[(0, 0)] = x[0];
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Gain {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0];
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Gain {
///     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = 1.0;
///         Ok(())
///     }
/// }
/// impl MeasurementParamJacobian<f64> for Gain {
///     fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> { Ok(()) }
/// }
///
/// let config = DualEkfConfig::new(vec![0.0], diag(&[1.0]), diag(&[1e-4]), diag(&[1e-2]),
///                                 vec![0.5], diag(&[0.1]), diag(&[1e-6]));
/// let mut fast = SmallDualEkf::<f64, Gain, ConstantParameters, 1, 1, 1>::new(Gain, config.clone())?;
/// let mut general = DualEkf::new(Gain, config)?;
/// for k in 0..50 {
///     let (u, y) = ([(k as f64 * 0.3).sin()], [(k as f64 * 0.2).cos()]);
///     fast.step(&u, 1.0, &y)?;
///     general.step(&u, 1.0, &y)?;
/// }
/// // The same filter: the estimates agree to rounding.
/// assert!((fast.params()[0] - general.params()[0]).abs() < 1e-12);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub type SmallDualEkf<T, M, PP, const N: usize, const P: usize, const MM: usize> =
    DualExtendedKalmanFilter<T, M, PP, FixedDual<N, P, MM>>;

/// The dual EKF (Wan & Nelson): state and parameters estimated by two EKFs
/// in parallel, on either backend ([`DualEkf`], [`SmallDualEkf`]).
///
/// Per step (paper Fig. 5): parameter prediction (Eqs. 19–20), state
/// prediction (21–22, 29), state correction (23–25) and parameter
/// correction (26–28, 31), both corrections driven by the same innovation
/// `d = y − h(x⁻, θ⁻)`, then the noise adaptation (34) and the commit.
/// The parameter process `PP` is constant by default (Eq. 33), and then
/// predicted without calls (`θ⁻ = θ`, `P_θ⁻ = P_θ + Q_θ`). The state
/// prediction asks the model for the map and both process Jacobians in
/// one call, [`ProcessParamJacobian::predict_with_jacobians`].
/// Allocation-free after construction; every call is atomic.
///
/// Two caveats of the dual form (`docs/filters.md`): the filters share no
/// cross-covariance, so `P_θ` ignores the state's uncertainty and is
/// overconfident (the recurrent `H_θ` more so), and the first innovation
/// drives both, which with a wide prior can send the pair to a mirror
/// solution that the joint EKF avoids.
#[derive(Debug)]
pub struct DualExtendedKalmanFilter<T: Scalar, M, PP, B: DualBackend<T>> {
    model: M,
    param_process: PP,
    m: usize,
    inputs: usize,
    mode: ParamJacobianMode,
    covariance_update: CovarianceUpdate,
    noise_adaptation: NoiseAdaptation,
    bounds: Option<Bounds<T>>,
    repair: CovarianceRepair,
    repair_ws: Option<(RepairWorkspace<T>, RepairWorkspace<T>)>,
    frozen_params: Vec<bool>,
    any_frozen: bool,
    r_theta_shared: bool,
    level: SimdLevel,
    x: XVec<T, B>,
    p_x: XMat<T, B>,
    theta: TVec<T, B>,
    p_theta: TMat<T, B>,
    q_x: XMat<T, B>,
    q_theta: TMat<T, B>,
    r_x: MMat<T, B>,
    r_theta: MMat<T, B>,
    w: B::Sensitivity,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: DualWorkspace<T, B>,
}

impl<T, M, B> DualExtendedKalmanFilter<T, M, ConstantParameters, B>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    B: DualBackend<T>,
{
    /// A dual EKF with constant parameters (paper Eq. 33).
    pub fn new(model: M, config: DualEkfConfig<T>) -> Result<Self> {
        Self::with_parameter_process(model, ConstantParameters, config)
    }
}

impl<T, M, PP, B> DualExtendedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    B: DualBackend<T>,
{
    /// A dual EKF with a parameter process (e.g. paper Eq. 35), validating
    /// every dimension and value of `config` against the model (and, on
    /// the fixed backend, the model's sizes against the compiled ones).
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: DualEkfConfig<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        let (n, p, m) = (dims.states, dims.params, model.measurement_dim());
        B::check_sizes(n, p, m)?;
        check_dim("x0", n, config.x0.len())?;
        check_finite("x0", &config.x0)?;
        check_dim("theta0", p, config.theta0.len())?;
        check_finite("theta0", &config.theta0)?;
        linalg::validate_covariance("p_x0", &config.p_x0, n, false)?;
        linalg::validate_covariance("q_x", &config.q_x, n, false)?;
        linalg::validate_covariance("r_x", &config.r_x, m, true)?;
        linalg::validate_covariance("p_theta0", &config.p_theta0, p, false)?;
        linalg::validate_covariance("q_theta", &config.q_theta, p, false)?;
        if let Some(r) = &config.r_theta {
            linalg::validate_covariance("r_theta", r, m, true)?;
        }
        config.noise_adaptation.validate()?;
        config.covariance_repair.validate()?;
        if let Some(b) = &config.bounds {
            check_dim("bounds", p, b.len())?;
        }
        let monitor = config.nis_window.map(NisMonitor::new).transpose()?;
        let mut x = XVec::<T, B>::filled(n, T::zero());
        x.as_mut().copy_from_slice(&config.x0);
        let mut theta = TVec::<T, B>::filled(p, T::zero());
        theta.as_mut().copy_from_slice(&config.theta0);
        if let Some(b) = &config.bounds {
            b.clamp(theta.as_mut());
        }
        let r_theta = config.r_theta.as_ref().unwrap_or(&config.r_x);
        Ok(Self {
            model,
            param_process,
            m,
            inputs: dims.inputs,
            mode: config.param_jacobian,
            covariance_update: config.covariance_update,
            noise_adaptation: config.noise_adaptation,
            repair: config.covariance_repair,
            repair_ws: (config.covariance_repair != CovarianceRepair::Off)
                .then(|| (RepairWorkspace::new(n), RepairWorkspace::new(p))),
            frozen_params: vec![false; p],
            any_frozen: false,
            r_theta_shared: config.r_theta.is_none(),
            level: if <StateOf<T, B> as Backend<T>>::DISPATCHED {
                SimdLevel::detect()
            } else {
                SimdLevel::Baseline
            },
            x,
            p_x: MatrixStorage::copied(config.p_x0.as_ref()),
            theta,
            p_theta: MatrixStorage::copied(config.p_theta0.as_ref()),
            q_x: MatrixStorage::copied(config.q_x.as_ref()),
            q_theta: MatrixStorage::copied(config.q_theta.as_ref()),
            r_x: MatrixStorage::copied(config.r_x.as_ref()),
            r_theta: MatrixStorage::copied(r_theta.as_ref()),
            w: MatrixStorage::filled(n, p, T::zero()),
            bounds: config.bounds,
            step: 0,
            monitor,
            ws: DualWorkspace::new(n, p, m),
        })
    }

    /// Time update of both filters (paper Eqs. 19–22, 29): `θ⁻`, `P_θ⁻`,
    /// `x⁻ = f(x, θ, u, Δt)`, `P_x⁻`, and the recurrent `W⁻`.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.dispatch::<PREDICT>(u, dt, &[], None).map(|_| ())
    }

    /// Measurement update of both filters with `y` (non-finite components
    /// are missing), at the current estimates as priors.
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// [`update`](Self::update) using only the components where `mask`
    /// is true.
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.dispatch::<UPDATE>(&[], T::zero(), y, mask)
    }

    /// One dual-EKF step with input `u`, time step `dt` and measurement `y`
    /// (non-finite components are missing): [`predict`](Self::predict)
    /// then [`update`](Self::update), atomic: on error nothing changes.
    pub fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        self.step_masked(u, dt, y, None)
    }

    /// [`step`](Self::step) using only the components where `mask` is true.
    pub fn step_masked(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.dispatch::<STEP>(u, dt, y, mask)
    }

    fn dispatch<const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        let level = self.level;
        let task = DualTask::<'_, _, _, _, _, OP> {
            filter: self,
            u,
            dt,
            y,
            mask,
        };
        run_at(<StateOf<T, B> as Backend<T>>::DISPATCHED, level, task)
    }

    #[inline(always)]
    fn run<K: Arithmetic, const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        if OP != UPDATE {
            self.check_inputs(u, dt)?;
        }
        if OP != PREDICT {
            self.check_measurement(y, mask)?;
        }
        let recurrent = self.mode == ParamJacobianMode::Recurrent;
        match OP {
            PREDICT => {
                self.predict_parameters::<K>(u, dt)?;
                self.predict_states::<K>(u, dt)?;
                let ws = &mut self.ws;
                self.x.take(&mut ws.x_prior);
                self.p_x.take(&mut ws.p_x_prior);
                self.theta.take(&mut ws.theta_prior);
                self.p_theta.take(&mut ws.p_theta_prior);
                if recurrent {
                    self.w.assign(&ws.w_prior);
                }
                Ok(no_report())
            }
            UPDATE => {
                // The current estimates are the priors; W⁻ is the recurrent
                // W, or the static ∂f/∂θ of the last prediction.
                let ws = &mut self.ws;
                ws.x_prior.assign(&self.x);
                ws.p_x_prior.assign(&self.p_x);
                ws.theta_prior.assign(&self.theta);
                ws.p_theta_prior.assign(&self.p_theta);
                if recurrent {
                    ws.w_prior.assign(&self.w);
                }
                self.correct_and_commit::<K>(y, mask)
            }
            _ => {
                self.predict_parameters::<K>(u, dt)?;
                self.predict_states::<K>(u, dt)?;
                self.correct_and_commit::<K>(y, mask)
            }
        }
    }

    fn check_inputs(&self, u: &[T], dt: T) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        Ok(())
    }

    fn check_measurement(&self, y: &[T], mask: Option<&[bool]>) -> Result<()> {
        check_dim("measurement y", self.m, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", self.m, mk.len())?;
        }
        Ok(())
    }

    /// Parameter prediction (paper Eqs. 19–20): `θ⁻ = f_θ(x, θ)`,
    /// `P_θ⁻ = F_θ P_θ F_θᵀ + Q_θ`; for constant parameters (Eq. 33)
    /// without the calls, `θ⁻ = θ`, `P_θ⁻ = P_θ + Q_θ`.
    #[inline(always)]
    fn predict_parameters<K: Arithmetic>(&mut self, u: &[T], dt: T) -> Result<()> {
        let ws = &mut self.ws;
        if self.param_process.is_constant() {
            ws.theta_prior.assign(&self.theta);
            ParamOf::<T, B>::predict_covariance_identity::<K>(
                &self.p_theta,
                &self.q_theta,
                &mut ws.p_theta_prior,
            );
        } else {
            let (x, theta) = (self.x.as_ref(), self.theta.as_ref());
            self.param_process
                .predict_theta(x, theta, u, dt, ws.theta_prior.as_mut())?;
            check_finite("parameter process output", ws.theta_prior.as_ref())?;
            ws.f_tt.fill_zero();
            ws.f_tx.fill_zero();
            self.param_process.jacobians(
                x,
                theta,
                u,
                dt,
                ws.f_tt.view_mut(),
                ws.f_tx.view_mut(),
            )?;
            if let Some(index) = ws.f_tt.first_bad_row() {
                return Err(KalmanError::NonFinite {
                    what: "parameter process Jacobian",
                    index,
                });
            }
            ParamOf::<T, B>::predict_covariance::<K>(
                &ws.f_tt,
                &self.p_theta,
                &self.q_theta,
                &mut ws.ftp,
                &mut ws.p_theta_prior,
            );
        }
        if let Some(b) = &self.bounds {
            b.clamp(ws.theta_prior.as_mut());
        }
        Ok(())
    }

    /// State prediction (paper Eqs. 21–22, 29) at the previous parameters:
    /// the map and both Jacobians in one model call (it may share work),
    /// into zeroed Jacobians unless the model writes every entry; then
    /// `∂x⁻/∂θ`, `∂f/∂θ` (static) or `W⁻ = F W + ∂f/∂θ` (recurrent).
    #[inline(always)]
    fn predict_states<K: Arithmetic>(&mut self, u: &[T], dt: T) -> Result<()> {
        let ws = &mut self.ws;
        if !self.model.writes_every_jacobian_entry() {
            ws.f.fill_zero();
            ws.f_theta.fill_zero();
        }
        self.model.predict_with_jacobians(
            self.x.as_ref(),
            self.theta.as_ref(),
            u,
            dt,
            ws.x_prior.as_mut(),
            ws.f.view_mut(),
            ws.f_theta.view_mut(),
        )?;
        check_finite("process model output f(x)", ws.x_prior.as_ref())?;
        for (what, bad) in [
            ("process Jacobian df/dx", ws.f.first_bad_row()),
            ("process Jacobian df/dtheta", ws.f_theta.first_bad_row()),
        ] {
            if let Some(index) = bad {
                return Err(KalmanError::NonFinite { what, index });
            }
        }
        StateOf::<T, B>::predict_covariance::<K>(
            &ws.f,
            &self.p_x,
            &self.q_x,
            &mut ws.fp,
            &mut ws.p_x_prior,
        );
        if self.mode == ParamJacobianMode::Recurrent {
            B::sensitivity_prior::<K>(&mut ws.w_prior, &ws.f_theta, &ws.f, &self.w);
        } else {
            ws.w_prior.assign(&ws.f_theta);
        }
        Ok(())
    }

    /// Both corrections of the workspace's priors by `y` (paper Eqs.
    /// 23–28, 31), the recurrent `W`, the noise adaptation (34) and the
    /// commit.
    #[inline(always)]
    fn correct_and_commit<K: Arithmetic>(
        &mut self,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        let step = self.step + 1;
        let repaired_prior = self.repair_covariances(false)?;
        let ws = &mut self.ws;
        // Innovation at (x⁻, θ⁻) (Eq. 24's bracket), shared by both filters.
        innovation(
            &self.model,
            ws.x_prior.as_ref(),
            ws.theta_prior.as_ref(),
            y,
            mask,
            ws.yhat.as_mut(),
            &mut ws.h,
            ws.innovation.as_mut(),
        )?;
        StateOf::<T, B>::select(&mut ws.upd_x, &ws.innovation);
        ParamOf::<T, B>::select(&mut ws.upd_theta, &ws.innovation);
        // When nothing after the corrections can fail (no covariance
        // repair, no adaptive R) and the backend checks before it writes,
        // P_x⁺ goes straight into the filter: the step stays atomic and
        // saves copying 2 KiB (at n = 16) that the next step waits for.
        let adapt_r = self.noise_adaptation.r_alpha();
        let direct = B::CHECKS_BEFORE_WRITES && self.repair_ws.is_none() && adapt_r.is_none();
        let stats = B::corrections::<K, M>(
            ws,
            &self.model,
            &self.r_x,
            &self.r_theta,
            self.covariance_update,
            self.any_frozen.then_some(&self.frozen_params[..]),
            step,
            direct.then_some(&mut self.p_x),
        )?;
        if let Some(b) = &self.bounds {
            b.clamp(ws.theta_post.as_mut());
        }
        if self.mode == ParamJacobianMode::Recurrent {
            B::sensitivity_post::<K>(ws, stats.dof);
        }
        let repaired = repaired_prior | self.repair_covariances(true)?;
        if adapt_r.is_some() && stats.dof > 0 {
            let ws = &mut self.ws;
            let residual = ws.residual.as_mut();
            self.model
                .measure(ws.x_post.as_ref(), ws.theta_post.as_ref(), residual)?;
            check_finite("measurement model output h(x⁺)", residual)?;
            for (e, yi) in residual.iter_mut().zip(y) {
                *e = *yi - *e;
            }
        }
        Ok(self.commit(step, stats, direct, repaired))
    }

    /// Applies the covariance repair to both priors or both posteriors;
    /// whether it changed either.
    fn repair_covariances(&mut self, posterior: bool) -> Result<bool> {
        let Some((rx, rt)) = &mut self.repair_ws else {
            return Ok(false);
        };
        let ws = &mut self.ws;
        let (px, pt) = if posterior {
            (&mut ws.p_x_post, &mut ws.p_theta_post)
        } else {
            (&mut ws.p_x_prior, &mut ws.p_theta_prior)
        };
        let a = rx.apply(self.repair, px.view_mut())?;
        let b = rt.apply(self.repair, pt.view_mut())?;
        Ok(a || b)
    }

    /// The noise adaptation of the state filter (paper Eq. 34; none without
    /// measurements, so that Q does not decay during a gap) and the commit:
    /// nothing here can fail.
    #[inline(always)]
    fn commit(
        &mut self,
        step: u64,
        stats: UpdateStats<T>,
        direct: bool,
        repaired: bool,
    ) -> StepReport<T> {
        let ws = &mut self.ws;
        if let (Some(alpha), true) = (self.noise_adaptation.q_alpha(), stats.dof > 0) {
            for (dx, x1) in ws.x_prior.as_mut().iter_mut().zip(ws.x_post.as_ref()) {
                *dx = *x1 - *dx; // x_prior now holds K d
            }
            StateOf::<T, B>::adapt_q(&mut self.q_x, alpha, &ws.x_prior);
        }
        if let (Some(alpha), true) = (self.noise_adaptation.r_alpha(), stats.dof > 0) {
            StateOf::<T, B>::adapt_r(
                &mut ws.upd_x,
                &mut self.r_x,
                alpha,
                &ws.residual,
                &ws.p_x_post,
            );
            if self.r_theta_shared {
                self.r_theta.assign(&self.r_x);
            }
        }
        self.x.take(&mut ws.x_post);
        if !direct {
            self.p_x.take(&mut ws.p_x_post);
        }
        self.theta.take(&mut ws.theta_post);
        self.p_theta.take(&mut ws.p_theta_post);
        if self.mode == ParamJacobianMode::Recurrent {
            self.w.take(&mut ws.w_post);
        }
        StateOf::<T, B>::scatter_s(&ws.upd_x, &mut ws.s_full);
        self.step = step;
        report_with_repair(step, stats, self.monitor.as_mut(), repaired)
    }
}

/// One call of the filter, compiled per SIMD level.
struct DualTask<'a, T: Scalar, M, PP, B: DualBackend<T>, const OP: u8> {
    filter: &'a mut DualExtendedKalmanFilter<T, M, PP, B>,
    u: &'a [T],
    dt: T,
    y: &'a [T],
    mask: Option<&'a [bool]>,
}

impl<T, M, PP, B, const OP: u8> SimdTask for DualTask<'_, T, M, PP, B, OP>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    B: DualBackend<T>,
{
    type Output = Result<StepReport<T>>;
    #[inline(always)]
    fn run<K: Arithmetic>(self) -> Self::Output {
        self.filter.run::<K, OP>(self.u, self.dt, self.y, self.mask)
    }
}

impl<T: Scalar, M, PP, const N: usize, const P: usize, const MM: usize>
    DualExtendedKalmanFilter<T, M, PP, FixedDual<N, P, MM>>
{
    /// Runs the step at `level` instead of the detected one. Errors if the
    /// CPU does not support it.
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

impl<T: Scalar, M, PP, B: DualBackend<T>> DualExtendedKalmanFilter<T, M, PP, B> {
    /// Freezes parameters: a frozen parameter keeps its predicted value
    /// (the parameter filter's gain row is zero) while its covariance grows
    /// by its process noise, the Schmidt–Kalman "consider" update. Use it
    /// while the data cannot inform a parameter (no excitation), so that
    /// noise is not mistaken for information. One entry per parameter; the
    /// setting stays until changed.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", self.frozen_params.len(), frozen.len())?;
        self.frozen_params.copy_from_slice(frozen);
        self.any_frozen = frozen.iter().any(|&b| b);
        Ok(())
    }

    /// The state estimate.
    pub fn state(&self) -> &[T] {
        self.x.as_ref()
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        self.p_x.view()
    }

    /// The parameter estimate.
    pub fn params(&self) -> &[T] {
        self.theta.as_ref()
    }

    /// The parameter covariance.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        self.p_theta.view()
    }

    /// The state process noise in use.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.q_x.view()
    }

    /// The state filter's measurement noise in use.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.r_x.view()
    }

    /// The recurrent derivative `∂x/∂θ` (zero for the static variant).
    pub fn state_param_sensitivity(&self) -> MatRef<'_, T> {
        self.w.view()
    }

    /// Number of completed steps.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The innovation of the last step (NaN where missing). After a step
    /// that failed, the innovation of that attempt (see
    /// [`Ekf::last_innovation`](crate::Ekf::last_innovation)).
    pub fn last_innovation(&self) -> &[T] {
        self.ws.innovation.as_ref()
    }

    /// The state filter's innovation covariance of the last step (NaN in
    /// missing rows and columns); written only when a step succeeds.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ws.s_full.view()
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.param_process
    }

    /// The complete filter state, serialisable; [`restore`](Self::restore)
    /// resumes bit for bit, on either backend.
    pub fn checkpoint(&self) -> DualEkfCheckpoint<T> {
        DualEkfCheckpoint {
            step: self.step,
            x: self.x.as_ref().to_vec(),
            p_x: MatrixData::from_mat(self.p_x.view()),
            theta: self.theta.as_ref().to_vec(),
            p_theta: MatrixData::from_mat(self.p_theta.view()),
            q_x: MatrixData::from_mat(self.q_x.view()),
            q_theta: MatrixData::from_mat(self.q_theta.view()),
            r_x: MatrixData::from_mat(self.r_x.view()),
            r_theta: MatrixData::from_mat(self.r_theta.view()),
            dx_dtheta: MatrixData::from_mat(self.w.view()),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint from a filter of the same dimensions and
    /// configuration, on either backend. On error nothing changes.
    pub fn restore(&mut self, c: &DualEkfCheckpoint<T>) -> Result<()> {
        let mut x = self.x.clone();
        checkpoint::write_vec("checkpoint.x", x.as_mut(), &c.x)?;
        let mut theta = self.theta.clone();
        checkpoint::write_vec("checkpoint.theta", theta.as_mut(), &c.theta)?;
        let (mut p_x, mut q_x) = (self.p_x.clone(), self.q_x.clone());
        let (mut p_theta, mut q_theta) = (self.p_theta.clone(), self.q_theta.clone());
        let (mut r_x, mut r_theta) = (self.r_x.clone(), self.r_theta.clone());
        let mut w = self.w.clone();
        c.p_x.write_view("checkpoint.p_x", p_x.view_mut())?;
        c.p_theta
            .write_view("checkpoint.p_theta", p_theta.view_mut())?;
        c.q_x.write_view("checkpoint.q_x", q_x.view_mut())?;
        c.q_theta
            .write_view("checkpoint.q_theta", q_theta.view_mut())?;
        c.r_x.write_view("checkpoint.r_x", r_x.view_mut())?;
        c.r_theta
            .write_view("checkpoint.r_theta", r_theta.view_mut())?;
        c.dx_dtheta
            .write_view("checkpoint.dx_dtheta", w.view_mut())?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        (self.x, self.theta, self.w) = (x, theta, w);
        (self.p_x, self.q_x, self.r_x) = (p_x, q_x, r_x);
        (self.p_theta, self.q_theta, self.r_theta) = (p_theta, q_theta, r_theta);
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

impl<T, M, PP, B> ParameterEstimator<T> for DualExtendedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    B: DualBackend<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        DualExtendedKalmanFilter::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        self.x.as_ref()
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        self.p_x.view()
    }
    fn params(&self) -> &[T] {
        self.theta.as_ref()
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        self.p_theta.view()
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        DualExtendedKalmanFilter::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        self.ws.innovation.as_ref()
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ws.s_full.view()
    }
}
