//! The joint EKF: the state augmented with the parameters, `z = [x; θ]`,
//! estimated by one EKF on the same user models, on either backend.

use std::fmt::Debug;

use faer::{Mat, MatMut, MatRef};

use crate::adaptive::NoiseAdaptation;
use crate::backend::fixed::SimdLevel;
use crate::backend::{Backend, Dynamic, Fixed};
use crate::bounds::Bounds;
use crate::checkpoint::EkfCheckpoint;
use crate::covariance::{CovarianceRepair, CovarianceUpdate};
use crate::diagnostics::{NisWindowConfig, StepReport};
use crate::ekf::{EkfConfig, ExtendedKalmanFilter};
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::linalg;
use crate::model::{
    ConstantParameters, Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian,
    ParameterProcess, ParameterProcessJacobian, Process, ProcessJacobian, ProcessParamJacobian,
};
use crate::{KalmanError, Result, Scalar};

/// Where `z = [x; θ]` splits: the sizes known at run time
/// ([`RuntimeSplit`]) or at compile time ([`FixedSplit`], so that the
/// model's slices have compile-time lengths in the fixed backend's step).
pub trait Split: Copy + Debug + Send + Sync + 'static {
    /// The split for a model of `n` states and `p` parameters; errors if
    /// it holds other sizes.
    fn for_model(n: usize, p: usize) -> Result<Self>;
    /// The number of states n (the parameters start there).
    fn states(&self) -> usize;
    /// The number of parameters p.
    fn params(&self) -> usize;
}

/// The split of `z` at a run-time n.
#[derive(Debug, Clone, Copy)]
pub struct RuntimeSplit {
    n: usize,
    p: usize,
}

impl Split for RuntimeSplit {
    fn for_model(n: usize, p: usize) -> Result<Self> {
        Ok(Self { n, p })
    }
    #[inline(always)]
    fn states(&self) -> usize {
        self.n
    }
    #[inline(always)]
    fn params(&self) -> usize {
        self.p
    }
}

/// The split of `z` at a compile-time `N`, for `P` parameters.
#[derive(Debug, Clone, Copy, Default)]
pub struct FixedSplit<const N: usize, const P: usize>;

impl<const N: usize, const P: usize> Split for FixedSplit<N, P> {
    fn for_model(n: usize, p: usize) -> Result<Self> {
        check_dim("model states (fast filter size N)", N, n)?;
        check_dim("model parameters (fast filter size P)", P, p)?;
        Ok(Self)
    }
    #[inline(always)]
    fn states(&self) -> usize {
        N
    }
    #[inline(always)]
    fn params(&self) -> usize {
        P
    }
}

/// A user model seen as a model of the augmented state `z = [x; θ]`:
///
/// ```text
/// f_z(z) = [ f(x, θ, u, Δt) ; f_θ(x, θ, u, Δt) ]     h_z(z) = h(x, θ)
/// F_z = [ ∂f/∂x   ∂f/∂θ   ]                          H_z = [ ∂h/∂x  ∂h/∂θ ]
///       [ ∂f_θ/∂x ∂f_θ/∂θ ]
/// ```
///
/// Every block is written straight into the filter's buffers: no copies.
///
/// Its methods are `inline(always)`, as a user model's should be: the
/// fixed backend's step is compiled per SIMD level, and a model call left
/// out of line runs as baseline x86-64 code (no AVX, no FMA; a model that
/// uses `mul_add`, like the rail step table, then calls a software routine
/// per term: 3× slower steps were measured).
#[derive(Debug, Clone)]
pub struct Augmented<M, PP = ConstantParameters, S = RuntimeSplit> {
    model: M,
    param_process: PP,
    split: S,
    inputs: usize,
}

impl<M, PP, S> Augmented<M, PP, S> {
    /// The user model.
    pub fn model(&self) -> &M {
        &self.model
    }
    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.param_process
    }
}

impl<T: Scalar, M: Process<T>, PP: ParameterProcess<T>, S: Split> Process<T>
    for Augmented<M, PP, S>
{
    fn dims(&self) -> Dims {
        Dims {
            states: self.split.states() + self.split.params(),
            params: 0,
            inputs: self.inputs,
        }
    }
    #[inline(always)]
    fn predict(&self, z: &[T], _: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
        let n = self.split.states();
        let (x, theta) = z.split_at(n);
        let (ox, ot) = out.split_at_mut(n);
        self.model.predict(x, theta, u, dt, ox)?;
        self.param_process.predict_theta(x, theta, u, dt, ot)
    }
}

impl<T, M, PP, S> ProcessJacobian<T> for Augmented<M, PP, S>
where
    T: Scalar,
    M: ProcessJacobian<T> + ProcessParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    S: Split,
{
    #[inline(always)]
    fn df_dx(&self, z: &[T], _: &[T], u: &[T], dt: T, f: MatMut<'_, T>) -> Result<()> {
        let (n, p) = (self.split.states(), self.split.params());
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

impl<T: Scalar, M: Measurement<T>, PP, S: Split> Measurement<T> for Augmented<M, PP, S> {
    fn measurement_dim(&self) -> usize {
        self.model.measurement_dim()
    }
    #[inline(always)]
    fn measure(&self, z: &[T], _: &[T], y: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(self.split.states());
        self.model.measure(x, theta, y)
    }
}

impl<T, M, PP, S> MeasurementJacobian<T> for Augmented<M, PP, S>
where
    T: Scalar,
    M: MeasurementJacobian<T> + MeasurementParamJacobian<T>,
    S: Split,
{
    #[inline(always)]
    fn dh_dx(&self, z: &[T], _: &[T], h: MatMut<'_, T>) -> Result<()> {
        let n = self.split.states();
        let (x, theta) = z.split_at(n);
        let (h_x, h_t) = h.split_at_col_mut(n);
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

/// The joint (augmented-state) EKF on a user model, with its sizes known
/// at run time: [`JointExtendedKalmanFilter`] on the [`Dynamic`] backend.
pub type JointEkf<T, M, PP = ConstantParameters> =
    JointExtendedKalmanFilter<T, M, PP, Dynamic, RuntimeSplit>;

/// The joint EKF for `N` states, `P` parameters (`Z = N + P` augmented
/// states; stable Rust cannot add const generics, so `Z` is spelled out and
/// checked) and `MM` measurement components: [`JointExtendedKalmanFilter`]
/// on the [`Fixed`] backend, the same code as [`JointEkf`] on stack arrays,
/// with the step compiled for the CPU's vector instructions. Its
/// [`EkfCheckpoint`] is interchangeable with [`JointEkf`]'s.
///
/// ```
/// use kalman::small::SmallJointEkf;
/// use kalman::{diag, ConstantParameters, Dims, JointEkfConfig, Measurement, MeasurementJacobian,
///              MeasurementParamJacobian, Process, ProcessJacobian, ProcessParamJacobian, Result};
/// use kalman::faer::MatMut;
/// # struct Gain;
/// # impl Process<f64> for Gain {
/// #     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 0 } }
/// #     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> { o[0] = th[0] * x[0]; Ok(()) }
/// # }
/// # impl ProcessJacobian<f64> for Gain {
/// #     fn df_dx(&self, _: &[f64], th: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> { f[(0, 0)] = th[0]; Ok(()) }
/// # }
/// # impl ProcessParamJacobian<f64> for Gain {
/// #     fn df_dtheta(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> { g[(0, 0)] = x[0]; Ok(()) }
/// # }
/// # impl Measurement<f64> for Gain {
/// #     fn measurement_dim(&self) -> usize { 1 }
/// #     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> { y[0] = x[0]; Ok(()) }
/// # }
/// # impl MeasurementJacobian<f64> for Gain {
/// #     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> { h[(0, 0)] = 1.0; Ok(()) }
/// # }
/// # impl MeasurementParamJacobian<f64> for Gain {
/// #     fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> { Ok(()) }
/// # }
/// let config = JointEkfConfig::new(vec![1.0], diag(&[1.0]), diag(&[1e-4]), diag(&[1e-2]),
///                                  vec![0.5], diag(&[0.1]), diag(&[1e-6]));
/// // N = 1 state, P = 1 parameter, Z = 2 augmented states, MM = 1 measurement.
/// let mut joint = SmallJointEkf::<f64, Gain, ConstantParameters, 1, 1, 2, 1>::new(Gain, config)?;
/// joint.step(&[], 1.0, &[0.9])?;
/// assert_eq!(joint.params().len(), 1);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub type SmallJointEkf<T, M, PP, const N: usize, const P: usize, const Z: usize, const MM: usize> =
    JointExtendedKalmanFilter<T, M, PP, Fixed<Z, MM>, FixedSplit<N, P>>;

/// The joint (augmented-state) EKF: an [`ExtendedKalmanFilter`] on
/// [`Augmented`], on either backend (use it as [`JointEkf`] or
/// [`SmallJointEkf`]). Parameter bounds become bounds on the last p
/// states. Allocation-free after construction; every step is atomic.
#[derive(Debug)]
pub struct JointExtendedKalmanFilter<T: Scalar, M, PP, B: Backend<T>, S: Split> {
    ekf: ExtendedKalmanFilter<T, Augmented<M, PP, S>, B>,
    split: S,
}

impl<T, M, B, S> JointExtendedKalmanFilter<T, M, ConstantParameters, B, S>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    B: Backend<T>,
    S: Split,
{
    /// A joint EKF with constant parameters.
    pub fn new(model: M, config: JointEkfConfig<T>) -> Result<Self> {
        Self::with_parameter_process(model, ConstantParameters, config)
    }
}

impl<T, M, PP, B, S> JointExtendedKalmanFilter<T, M, PP, B, S>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    B: Backend<T>,
    S: Split,
{
    /// A joint EKF with a parameter process. On the fixed backend the
    /// model must have `N` states and `P` parameters, and `Z` must be
    /// `N + P`.
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: JointEkfConfig<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        let split = S::for_model(dims.states, dims.params)?;
        let (n, p) = (split.states(), split.params());
        if let Some(z) = B::STATES.filter(|&z| z != n + p) {
            return Err(KalmanError::InvalidConfig {
                field: "Z",
                message: format!("the augmented size Z = {z} must be N + P = {}", n + p),
            });
        }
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
            split,
            inputs: dims.inputs,
        };
        Ok(Self {
            ekf: ExtendedKalmanFilter::new(augmented, ekf_config)?,
            split,
        })
    }

    /// Time update of the augmented state: `z⁻ = [f(x, θ, u, Δt);
    /// f_θ(x, θ, u, Δt)]`, `P⁻ = F_z P F_zᵀ + Q_z`. Atomic.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.ekf.predict(u, dt)
    }

    /// Measurement update of the augmented state (non-finite components
    /// are missing). `predict` then `update` is [`step`](Self::step).
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.ekf.update(y)
    }

    /// [`update`](Self::update) using only the components where `mask` is
    /// true.
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.ekf.update_masked(y, mask)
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

impl<T, M, PP, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallJointEkf<T, M, PP, N, P, Z, MM>
where
    T: Scalar,
{
    /// Runs the step at `level` instead of the detected one.
    pub fn with_simd_level(self, level: SimdLevel) -> Result<Self> {
        Ok(Self {
            ekf: self.ekf.with_simd_level(level)?,
            split: self.split,
        })
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.ekf.simd_level()
    }
}

impl<T: Scalar, M, PP, B: Backend<T>, S: Split> JointExtendedKalmanFilter<T, M, PP, B, S> {
    /// Freezes parameters (the Schmidt–Kalman "consider" update on the
    /// parameter part of z; see [`ExtendedKalmanFilter::set_frozen`]). One
    /// entry per parameter; the setting stays until changed.
    /// Allocation-free.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", self.split.params(), frozen.len())?;
        self.ekf.set_frozen_tail(self.split.states(), frozen)
    }

    /// The state estimate (the first n components of z).
    pub fn state(&self) -> &[T] {
        &self.ekf.state()[..self.split.states()]
    }

    /// The parameter estimate (the last p components of z).
    pub fn params(&self) -> &[T] {
        &self.ekf.state()[self.split.states()..]
    }

    /// The state covariance block.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        let n = self.split.states();
        self.ekf.covariance().submatrix(0, 0, n, n)
    }

    /// The parameter covariance block.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        let (n, p) = (self.split.states(), self.split.params());
        self.ekf.covariance().submatrix(n, n, p, p)
    }

    /// The whole augmented covariance, with the state–parameter cross terms.
    pub fn augmented_covariance(&self) -> MatRef<'_, T> {
        self.ekf.covariance()
    }

    /// The augmented process noise in use.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.ekf.process_noise()
    }

    /// The measurement noise in use.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.ekf.measurement_noise()
    }

    /// The innovation of the last step (NaN where missing).
    pub fn last_innovation(&self) -> &[T] {
        self.ekf.last_innovation()
    }

    /// The innovation covariance of the last step.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ekf.last_innovation_covariance()
    }

    /// Number of completed steps.
    pub fn steps(&self) -> u64 {
        self.ekf.steps()
    }

    /// The whole augmented filter (covariance with cross terms, noise,
    /// innovations, ...).
    pub fn augmented(&self) -> &ExtendedKalmanFilter<T, Augmented<M, PP, S>, B> {
        &self.ekf
    }

    /// The complete filter state, serialisable (interchangeable between
    /// the backends).
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        self.ekf.checkpoint()
    }

    /// Restores a checkpoint. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        self.ekf.restore(c)
    }
}

impl<T, M, PP, B, S> ParameterEstimator<T> for JointExtendedKalmanFilter<T, M, PP, B, S>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
    B: Backend<T>,
    S: Split,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        JointExtendedKalmanFilter::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        JointExtendedKalmanFilter::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        JointExtendedKalmanFilter::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        JointExtendedKalmanFilter::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        JointExtendedKalmanFilter::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        JointExtendedKalmanFilter::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        self.ekf.last_innovation()
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ekf.last_innovation_covariance()
    }
}
