//! The joint EKF: the state augmented with the parameters, `z = [x; θ]`,
//! estimated by one EKF on the same user models.

use faer::{Mat, MatMut, MatRef};

use crate::adaptive::NoiseAdaptation;
use crate::bounds::Bounds;
use crate::checkpoint::EkfCheckpoint;
use crate::covariance::{CovarianceRepair, CovarianceUpdate};
use crate::diagnostics::{NisWindowConfig, StepReport};
use crate::ekf::{Ekf, EkfConfig};
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::linalg;
use crate::model::{
    ConstantParameters, Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian,
    ParameterProcess, ParameterProcessJacobian, Process, ProcessJacobian, ProcessParamJacobian,
};
use crate::{Result, Scalar};

/// A user model seen as a model of the augmented state `z = [x; θ]`:
///
/// ```text
/// f_z(z) = [ f(x, θ, u, Δt) ; f_θ(x, θ, u, Δt) ]     h_z(z) = h(x, θ)
/// F_z = [ ∂f/∂x   ∂f/∂θ   ]                          H_z = [ ∂h/∂x  ∂h/∂θ ]
///       [ ∂f_θ/∂x ∂f_θ/∂θ ]
/// ```
///
/// Every block is written straight into the filter's buffers: no copies.
#[derive(Debug, Clone)]
pub struct Augmented<M, PP = ConstantParameters> {
    model: M,
    param_process: PP,
    n: usize,
    p: usize,
    inputs: usize,
}

impl<M, PP> Augmented<M, PP> {
    /// The user model.
    pub fn model(&self) -> &M {
        &self.model
    }
    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.param_process
    }
}

impl<T: Scalar, M: Process<T>, PP: ParameterProcess<T>> Process<T> for Augmented<M, PP> {
    fn dims(&self) -> Dims {
        Dims {
            states: self.n + self.p,
            params: 0,
            inputs: self.inputs,
        }
    }
    fn predict(&self, z: &[T], _: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(self.n);
        let (ox, ot) = out.split_at_mut(self.n);
        self.model.predict(x, theta, u, dt, ox)?;
        self.param_process.predict_theta(x, theta, u, dt, ot)
    }
}

impl<T, M, PP> ProcessJacobian<T> for Augmented<M, PP>
where
    T: Scalar,
    M: ProcessJacobian<T> + ProcessParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    fn df_dx(&self, z: &[T], _: &[T], u: &[T], dt: T, f: MatMut<'_, T>) -> Result<()> {
        let (n, p) = (self.n, self.p);
        let (x, theta) = z.split_at(n);
        let (top, bottom) = f.split_at_row_mut(n);
        let (f_xx, f_xt) = top.split_at_col_mut(n);
        let (f_tx, f_tt) = bottom.split_at_col_mut(n);
        debug_assert_eq!(f_tt.ncols(), p);
        self.model.df_dx(x, theta, u, dt, f_xx)?;
        self.model.df_dtheta(x, theta, u, dt, f_xt)?;
        self.param_process.jacobians(x, theta, u, dt, f_tt, f_tx)
    }
}

impl<T: Scalar, M: Measurement<T>, PP> Measurement<T> for Augmented<M, PP> {
    fn measurement_dim(&self) -> usize {
        self.model.measurement_dim()
    }
    fn measure(&self, z: &[T], _: &[T], y: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(self.n);
        self.model.measure(x, theta, y)
    }
}

impl<T, M, PP> MeasurementJacobian<T> for Augmented<M, PP>
where
    T: Scalar,
    M: MeasurementJacobian<T> + MeasurementParamJacobian<T>,
{
    fn dh_dx(&self, z: &[T], _: &[T], h: MatMut<'_, T>) -> Result<()> {
        let (x, theta) = z.split_at(self.n);
        let (h_x, h_t) = h.split_at_col_mut(self.n);
        self.model.dh_dx(x, theta, h_x)?;
        self.model.dh_dtheta(x, theta, h_t)
    }
}

/// Configuration of a [`JointEkf`]. The initial cross-covariance between
/// state and parameters is zero.
#[derive(Debug, Clone)]
pub struct JointEkfConfig<T> {
    /// Initial state `x₀` (n).
    pub x0: Vec<T>,
    /// Initial state covariance (n × n).
    pub p_x0: Mat<T>,
    /// State process noise (n × n).
    pub q_x: Mat<T>,
    /// Measurement noise (m × m).
    pub r: Mat<T>,
    /// Initial parameters (p).
    pub theta0: Vec<T>,
    /// Initial parameter covariance (p × p).
    pub p_theta0: Mat<T>,
    /// Parameter process noise (p × p).
    pub q_theta: Mat<T>,
    /// Box bounds on the parameters.
    pub bounds: Option<Bounds<T>>,
    /// Covariance update form.
    pub covariance_update: CovarianceUpdate,
    /// Noise adaptation (on the augmented Q and on R).
    pub noise_adaptation: NoiseAdaptation,
    /// Windowed NIS test.
    pub nis_window: Option<NisWindowConfig>,
    /// Covariance repair policy, off by default.
    pub covariance_repair: CovarianceRepair,
}

impl<T: Scalar> JointEkfConfig<T> {
    /// A configuration with Joseph form, fixed noise, no bounds.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        x0: Vec<T>,
        p_x0: Mat<T>,
        q_x: Mat<T>,
        r: Mat<T>,
        theta0: Vec<T>,
        p_theta0: Mat<T>,
        q_theta: Mat<T>,
    ) -> Self {
        Self {
            x0,
            p_x0,
            q_x,
            r,
            theta0,
            p_theta0,
            q_theta,
            bounds: None,
            covariance_update: CovarianceUpdate::default(),
            noise_adaptation: NoiseAdaptation::default(),
            nis_window: None,
            covariance_repair: CovarianceRepair::Off,
        }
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

    /// Sets the covariance repair policy.
    pub fn with_covariance_repair(mut self, policy: CovarianceRepair) -> Self {
        self.covariance_repair = policy;
        self
    }

    /// Checks the state and parameter blocks under their own names, for
    /// `n` states and `p` parameters, before they are joined into the
    /// augmented filter's: that filter would report a bad θ₀ as "x0" at an
    /// offset index, and joining needs square blocks of the right size (a
    /// wrong column count would be a panic in the copy, not an error).
    pub(crate) fn check_blocks(&self, n: usize, p: usize) -> Result<()> {
        check_dim("x0", n, self.x0.len())?;
        check_finite("x0", &self.x0)?;
        check_dim("theta0", p, self.theta0.len())?;
        check_finite("theta0", &self.theta0)?;
        linalg::validate_covariance("p_x0", &self.p_x0, n, false)?;
        linalg::validate_covariance("q_x", &self.q_x, n, false)?;
        linalg::validate_covariance("p_theta0", &self.p_theta0, p, false)?;
        linalg::validate_covariance("q_theta", &self.q_theta, p, false)
    }
}

fn block_diag<T: Scalar>(a: &Mat<T>, b: &Mat<T>) -> Mat<T> {
    let (n, p) = (a.nrows(), b.nrows());
    let mut z = Mat::zeros(n + p, n + p);
    z.as_mut().submatrix_mut(0, 0, n, n).copy_from(a);
    z.as_mut().submatrix_mut(n, n, p, p).copy_from(b);
    z
}

/// The joint (augmented-state) EKF on a user model.
///
/// An [`Ekf`] on [`Augmented`]; parameter bounds become bounds on the last
/// p states. Allocation-free after construction; every step is atomic.
#[derive(Debug)]
pub struct JointEkf<T: Scalar, M, PP = ConstantParameters> {
    ekf: Ekf<T, Augmented<M, PP>>,
    n: usize,
    p: usize,
}

impl<T, M> JointEkf<T, M, ConstantParameters>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
{
    /// A joint EKF with constant parameters.
    pub fn new(model: M, config: JointEkfConfig<T>) -> Result<Self> {
        Self::with_parameter_process(model, ConstantParameters, config)
    }
}

impl<T, M, PP> JointEkf<T, M, PP>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    /// A joint EKF with a parameter process.
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: JointEkfConfig<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        let (n, p) = (dims.states, dims.params);
        config.check_blocks(n, p)?;
        let mut z0 = config.x0;
        z0.extend_from_slice(&config.theta0);
        let bounds = match config.bounds {
            None => None,
            Some(b) => {
                check_dim("bounds", p, b.len())?;
                let mut lo = vec![T::neg_infinity(); n];
                let mut hi = vec![T::infinity(); n];
                lo.extend_from_slice(b.lower());
                hi.extend_from_slice(b.upper());
                Some(Bounds::new(lo, hi)?)
            }
        };
        let mut ekf_config = EkfConfig::new(
            z0,
            block_diag(&config.p_x0, &config.p_theta0),
            block_diag(&config.q_x, &config.q_theta),
            config.r,
        )
        .with_covariance_update(config.covariance_update)
        .with_noise_adaptation(config.noise_adaptation);
        ekf_config.nis_window = config.nis_window;
        ekf_config.bounds = bounds;
        ekf_config.covariance_repair = config.covariance_repair;
        let augmented = Augmented {
            model,
            param_process,
            n,
            p,
            inputs: dims.inputs,
        };
        Ok(Self {
            ekf: Ekf::new(augmented, ekf_config)?,
            n,
            p,
        })
    }

    /// One joint-EKF step. Atomic: on error nothing changes.
    pub fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        self.ekf.step(u, dt, y)
    }

    /// [`step`](Self::step) using only the components where `mask` is true.
    pub fn step_masked(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.ekf.step_masked(u, dt, y, mask)
    }
}

impl<T: Scalar, M, PP> JointEkf<T, M, PP> {
    /// Freezes parameters (the Schmidt–Kalman "consider" update on the
    /// parameter part of z; see [`Ekf::set_frozen`]). One entry per
    /// parameter; the setting stays until changed. Allocation-free.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", self.p, frozen.len())?;
        self.ekf.set_frozen_tail(self.n, frozen)
    }

    /// The state estimate (the first n components of z).
    pub fn state(&self) -> &[T] {
        &self.ekf.state()[..self.n]
    }

    /// The parameter estimate (the last p components of z).
    pub fn params(&self) -> &[T] {
        &self.ekf.state()[self.n..]
    }

    /// The state covariance block.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        self.ekf.covariance().submatrix(0, 0, self.n, self.n)
    }

    /// The parameter covariance block.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        self.ekf
            .covariance()
            .submatrix(self.n, self.n, self.p, self.p)
    }

    /// The whole augmented filter (covariance with cross terms, noise,
    /// innovations, ...).
    pub fn augmented(&self) -> &Ekf<T, Augmented<M, PP>> {
        &self.ekf
    }

    /// The complete filter state, serialisable.
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        self.ekf.checkpoint()
    }

    /// Restores a checkpoint. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        self.ekf.restore(c)
    }
}

impl<T, M, PP> ParameterEstimator<T> for JointEkf<T, M, PP>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        JointEkf::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        JointEkf::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        JointEkf::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        JointEkf::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        JointEkf::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        JointEkf::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        self.ekf.last_innovation()
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ekf.last_innovation_covariance()
    }
}
