//! The dual UKF (Wan & van der Merwe 2000, "The unscented Kalman filter for
//! nonlinear estimation", the dual estimation section; Wan, van der Merwe & Nelson 2000, "Dual
//! estimation and the unscented transformation"): a state UKF and a
//! parameter UKF run in turn on the same measurement.

use std::cell::RefCell;

use faer::MatRef;

use crate::backend::{Backend, Dynamic};
use crate::diagnostics::StepReport;
use crate::dual_ekf::DualEkfConfig;
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::model::{ConstantParameters, Dims, Measurement, ParameterProcess, Process};
use crate::sigma::SigmaPoints;
use crate::sigma::core::{CoreConfig, UkfCore};
use crate::sigma::ukf::refuse_unsupported;
use crate::{Result, Scalar};

/// The parameter filter's model: the parameters are its state, predicted by
/// the parameter process at the previous state estimate,
/// `θ⁻ = f_θ(x̂_{k−1}, θ, u, Δt)`, and observed through one step of the
/// dynamics, `ŷ(θ) = h(f(x̂_{k−1}, θ, u, Δt), θ)` (the prediction-error
/// form of Wan, van der Merwe & Nelson 2000).
struct ParamObservation<'a, T, M, PP> {
    model: &'a M,
    param_process: &'a PP,
    x_prev: &'a [T],
    u: &'a [T],
    dt: T,
    x_next: RefCell<&'a mut [T]>,
}

impl<T: Scalar, M: Process<T>, PP: ParameterProcess<T>> Process<T>
    for ParamObservation<'_, T, M, PP>
{
    fn dims(&self) -> Dims {
        Dims::states(self.model.dims().params)
    }
    fn predict(&self, theta: &[T], _: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
        self.param_process
            .predict_theta(self.x_prev, theta, u, dt, out)
    }
}

impl<T: Scalar, M: Process<T> + Measurement<T>, PP> Measurement<T>
    for ParamObservation<'_, T, M, PP>
{
    fn measurement_dim(&self) -> usize {
        self.model.measurement_dim()
    }
    fn measure(&self, theta: &[T], _: &[T], y: &mut [T]) -> Result<()> {
        let mut x_next = self.x_next.borrow_mut();
        self.model
            .predict(self.x_prev, theta, self.u, self.dt, &mut x_next)?;
        check_finite("process model output f(x, sigma point of theta)", &x_next)?;
        self.model.measure(&x_next, theta, y)
    }
}

/// The dual UKF with sizes known at run time: [`DualUnscentedKalmanFilter`]
/// on the [`Dynamic`] backend.
pub type DualUkf<T, M, PP = ConstantParameters> = DualUnscentedKalmanFilter<T, M, PP, Dynamic>;

/// The dual UKF: two unscented filters on one measurement per step,
///
/// 1. parameter time update: the points of `(θ, P_θ)` through
///    `f_θ(x̂_{k−1}, ·)` (the identity for constant parameters), plus `Q_θ`;
/// 2. state time update with `θ⁻`: the points of `(x, P_x)` through
///    `f(·, θ⁻, u, Δt)`, plus `Q_x`;
/// 3. state measurement update with `h(·, θ⁻)` and `R_x`;
/// 4. parameter measurement update: each parameter point `θ_i` observed as
///    `h(f(x̂_{k−1}, θ_i, u, Δt), θ_i)`, with `R_θ`.
///
/// The configuration is the dual EKF's [`DualEkfConfig`]; its
/// `param_jacobian` is not used (there is no Jacobian), `covariance_update`
/// neither, and noise adaptation and covariance repair are refused. Bounds
/// project the parameters. The state filter runs on the backend `B`, the
/// parameter filter on [`Dynamic`]. Like the dual EKF it keeps no
/// state–parameter cross-covariance (`docs/filters.md`, "When not to trust
/// the dual EKF", applies to it too). Each step is atomic and
/// allocation-free; the report is the state filter's.
///
/// ```
/// use kalman::{diag, Dims, DualEkfConfig, DualUkf, Measurement, Process, Result, SigmaPoints};
/// /// x' = θ x, observed directly.
/// struct Gain;
/// impl Process<f64> for Gain {
///     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 0 } }
///     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = th[0] * x[0];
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
/// // Q_x large enough for the state filter to follow y while θ is wrong.
/// let config = DualEkfConfig::new(vec![1.0], diag(&[1e-2]), diag(&[1e-2]), diag(&[1e-6]),
///                                 vec![0.5], diag(&[0.1]), diag(&[0.0]));
/// let sp = |n| SigmaPoints::new(n, 1.0, 2.0, 1.0);
/// let mut dual = DualUkf::new(Gain, config, sp(1)?, sp(1)?)?;
/// let mut x = 1.0;
/// for _ in 0..20 {
///     x *= 0.9;
///     dual.step(&[], 1.0, &[x])?;
/// }
/// assert!((dual.params()[0] - 0.9).abs() < 1e-3);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct DualUnscentedKalmanFilter<T: Scalar, M, PP, B: Backend<T>> {
    model: M,
    param_process: PP,
    state: UkfCore<T, B>,
    param: UkfCore<T, Dynamic>,
    /// `x̂_{k−1}`, copied: the parameter filter observes through it while
    /// the state filter computes `x̂_k`.
    x_prev: Vec<T>,
    x_next: Vec<T>,
}

impl<T, M, B> DualUnscentedKalmanFilter<T, M, ConstantParameters, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    B: Backend<T>,
{
    /// A dual UKF with constant parameters; `state_points.n()` is the
    /// number of states, `param_points.n()` that of parameters.
    pub fn new(
        model: M,
        config: DualEkfConfig<T>,
        state_points: SigmaPoints<T>,
        param_points: SigmaPoints<T>,
    ) -> Result<Self> {
        Self::with_parameter_process(
            model,
            ConstantParameters,
            config,
            state_points,
            param_points,
        )
    }
}

impl<T, M, PP, B> DualUnscentedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    PP: ParameterProcess<T>,
    B: Backend<T>,
{
    /// A dual UKF with a parameter process `θ⁻ = f_θ(x, θ, u, Δt)`.
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: DualEkfConfig<T>,
        state_points: SigmaPoints<T>,
        param_points: SigmaPoints<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        let m = model.measurement_dim();
        refuse_unsupported(config.noise_adaptation, config.covariance_repair)?;
        let state = UkfCore::new(CoreConfig {
            n: dims.states,
            m,
            inputs: dims.inputs,
            x0: &config.x0,
            p0: &config.p_x0,
            q: &config.q_x,
            r: &config.r_x,
            bounds: None,
            nis_window: config.nis_window,
            sigma: state_points,
            names: ["x0", "p_x0", "q_x", "r_x"],
        })?;
        let param = UkfCore::new(CoreConfig {
            n: dims.params,
            m,
            inputs: dims.inputs,
            x0: &config.theta0,
            p0: &config.p_theta0,
            q: &config.q_theta,
            r: config.r_theta.as_ref().unwrap_or(&config.r_x),
            bounds: config.bounds,
            nis_window: None,
            sigma: param_points,
            names: ["theta0", "p_theta0", "q_theta", "r_theta"],
        })?;
        Ok(Self {
            model,
            param_process,
            state,
            param,
            x_prev: vec![T::zero(); dims.states],
            x_next: vec![T::zero(); dims.states],
        })
    }

    /// One dual-UKF step (the four phases above). Atomic: on error nothing
    /// changes.
    pub fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        self.step_masked(u, dt, y, None)
    }

    /// [`step`](Self::step) using only the components where `mask` is true
    /// (and `y` is finite), in both filters.
    pub fn step_masked(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.x_prev.copy_from_slice(self.state.state());
        let observation = ParamObservation {
            model: &self.model,
            param_process: &self.param_process,
            x_prev: &self.x_prev,
            u,
            dt,
            x_next: RefCell::new(&mut self.x_next),
        };
        self.param.predict_ws(&observation, &[], u, dt)?;
        let theta_prior = self.param.prior_state();
        self.state.predict_ws(&self.model, theta_prior, u, dt)?;
        let stats_x = self.state.update_ws(&self.model, theta_prior, y, mask)?;
        let stats_theta = self.param.update_ws(&observation, &[], y, mask)?;
        // Everything fallible is done: commit both.
        self.param.commit_update(stats_theta);
        Ok(self.state.commit_update(stats_x))
    }
}

impl<T: Scalar, M, PP, B: Backend<T>> DualUnscentedKalmanFilter<T, M, PP, B> {
    /// The state estimate.
    pub fn state(&self) -> &[T] {
        self.state.state()
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        self.state.covariance()
    }

    /// The parameter estimate.
    pub fn params(&self) -> &[T] {
        self.param.state()
    }

    /// The parameter covariance.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        self.param.covariance()
    }

    /// The state filter's process noise `Q_x`.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.state.process_noise()
    }

    /// The state filter's measurement noise `R_x`.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.state.measurement_noise()
    }

    /// The state filter's innovation of the last step (NaN where missing).
    pub fn last_innovation(&self) -> &[T] {
        self.state.last_innovation()
    }

    /// The state filter's innovation covariance of the last step.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.state.last_innovation_covariance()
    }

    /// Number of completed steps.
    pub fn steps(&self) -> u64 {
        self.state.steps()
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.param_process
    }

    /// Freezes parameters (zero gain rows in the parameter filter,
    /// uncertainty carried). One entry per parameter; stays until changed.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", self.param.state().len(), frozen.len())?;
        self.param.set_frozen(0, frozen)
    }
}

impl<T, M, PP, B> ParameterEstimator<T> for DualUnscentedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    PP: ParameterProcess<T>,
    B: Backend<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        DualUnscentedKalmanFilter::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        DualUnscentedKalmanFilter::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        DualUnscentedKalmanFilter::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        DualUnscentedKalmanFilter::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        DualUnscentedKalmanFilter::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        DualUnscentedKalmanFilter::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        self.state.last_innovation()
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.state.last_innovation_covariance()
    }
}
