//! The fixed-size joint EKF: a [`SmallEkf`] on the augmented state
//! `z = [x; θ]` (the same augmentation as [`Augmented`](crate::Augmented)).

use faer::{MatMut, MatRef};

use super::dispatch::SimdLevel;
use crate::bounds::Bounds;
use crate::checkpoint::EkfCheckpoint;
use crate::diagnostics::StepReport;
use crate::ekf::EkfConfig;
use crate::ekf::SmallEkf;
use crate::error::check_dim;
use crate::estimator::ParameterEstimator;
use crate::joint_ekf::JointEkfConfig;
use crate::model::{
    ConstantParameters, Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian,
    ParameterProcess, ParameterProcessJacobian, Process, ProcessJacobian, ProcessParamJacobian,
};
use crate::{KalmanError, Result, Scalar};

/// The user model seen on `z = [x; θ]` with `N` states (module docs).
#[derive(Debug, Clone)]
struct Joint<M, PP, const N: usize> {
    model: M,
    param_process: PP,
    p: usize,
    inputs: usize,
}

// The wrapper's methods are `inline(always)`, like the user model's
// methods should be: the joint EKF's step is compiled per SIMD level, and a
// model call left out of line runs as baseline x86-64 code (no AVX, no
// FMA; a model that uses `mul_add`, like the rail step table, then calls
// a software routine per term: 3× slower steps were measured).
impl<T: Scalar, M: Process<T>, PP: ParameterProcess<T>, const N: usize> Process<T>
    for Joint<M, PP, N>
{
    fn dims(&self) -> Dims {
        Dims {
            states: N + self.p,
            params: 0,
            inputs: self.inputs,
        }
    }
    #[inline(always)]
    fn predict(&self, z: &[T], _: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(N);
        let (ox, ot) = out.split_at_mut(N);
        self.model.predict(x, theta, u, dt, ox)?;
        self.param_process.predict_theta(x, theta, u, dt, ot)
    }
}

impl<T, M, PP, const N: usize> ProcessJacobian<T> for Joint<M, PP, N>
where
    T: Scalar,
    M: ProcessJacobian<T> + ProcessParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    #[inline(always)]
    fn df_dx(&self, z: &[T], _: &[T], u: &[T], dt: T, f: MatMut<'_, T>) -> Result<()> {
        let (x, theta) = z.split_at(N);
        let (top, bottom) = f.split_at_row_mut(N);
        let (f_xx, f_xt) = top.split_at_col_mut(N);
        let (f_tx, f_tt) = bottom.split_at_col_mut(N);
        self.model.df_dx(x, theta, u, dt, f_xx)?;
        self.model.df_dtheta(x, theta, u, dt, f_xt)?;
        self.param_process.jacobians(x, theta, u, dt, f_tt, f_tx)
    }
}

impl<T: Scalar, M: Measurement<T>, PP, const N: usize> Measurement<T> for Joint<M, PP, N> {
    fn measurement_dim(&self) -> usize {
        self.model.measurement_dim()
    }
    #[inline(always)]
    fn measure(&self, z: &[T], _: &[T], y: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(N);
        self.model.measure(x, theta, y)
    }
}

impl<T, M, PP, const N: usize> MeasurementJacobian<T> for Joint<M, PP, N>
where
    T: Scalar,
    M: MeasurementJacobian<T> + MeasurementParamJacobian<T>,
{
    #[inline(always)]
    fn dh_dx(&self, z: &[T], _: &[T], h: MatMut<'_, T>) -> Result<()> {
        let (x, theta) = z.split_at(N);
        let (h_x, h_t) = h.split_at_col_mut(N);
        self.model.dh_dx(x, theta, h_x)?;
        self.model.dh_dtheta(x, theta, h_t)
    }
}

/// The joint EKF for `N` states, `P` parameters (`Z = N + P` augmented
/// states; stable Rust cannot add const generics, so `Z` is spelled out and
/// checked) and `MM` measurement components: the equations, options,
/// errors and checkpoints of [`JointEkf`](crate::JointEkf) on stack arrays,
/// with the step compiled for the CPU's vector instructions. Implements
/// [`ParameterEstimator`]; its [`EkfCheckpoint`] is interchangeable with
/// the general joint filter's.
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
#[derive(Debug)]
pub struct SmallJointEkf<
    T: Scalar,
    M,
    PP,
    const N: usize,
    const P: usize,
    const Z: usize,
    const MM: usize,
> {
    ekf: SmallEkf<T, Joint<M, PP, N>, Z, MM>,
}

impl<T, M, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallJointEkf<T, M, ConstantParameters, N, P, Z, MM>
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

impl<T, M, PP, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallJointEkf<T, M, PP, N, P, Z, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    /// A joint EKF with a parameter process; validated as
    /// [`JointEkf::with_parameter_process`](crate::JointEkf::with_parameter_process),
    /// and `Z` must equal `N + P`.
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: JointEkfConfig<T>,
    ) -> Result<Self> {
        if Z != N + P {
            return Err(KalmanError::InvalidConfig {
                field: "Z",
                message: format!("the augmented size Z = {Z} must be N + P = {}", N + P),
            });
        }
        let dims = model.dims();
        check_dim("model states (fast filter size N)", N, dims.states)?;
        check_dim("model parameters (fast filter size P)", P, dims.params)?;
        // Square blocks of the right size, under their own names (as the
        // general joint EKF): a non-square block would panic in the copy.
        config.check_blocks(N, P)?;
        let mut z0 = config.x0;
        z0.extend_from_slice(&config.theta0);
        let bounds = match config.bounds {
            None => None,
            Some(b) => {
                check_dim("bounds", P, b.len())?;
                let mut lo = vec![T::neg_infinity(); N];
                let mut hi = vec![T::infinity(); N];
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
        let joint = Joint {
            model,
            param_process,
            p: P,
            inputs: dims.inputs,
        };
        Ok(Self {
            ekf: SmallEkf::new(joint, ekf_config)?,
        })
    }

    /// Runs the step at `level` instead of the detected one.
    pub fn with_simd_level(self, level: SimdLevel) -> Result<Self> {
        Ok(Self {
            ekf: self.ekf.with_simd_level(level)?,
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

fn block_diag<T: Scalar>(a: &faer::Mat<T>, b: &faer::Mat<T>) -> faer::Mat<T> {
    let (n, p) = (a.nrows(), b.nrows());
    let mut z = faer::Mat::zeros(n + p, n + p);
    z.as_mut().submatrix_mut(0, 0, n, n).copy_from(a);
    z.as_mut().submatrix_mut(n, n, p, p).copy_from(b);
    z
}

impl<T: Scalar, M, PP, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallJointEkf<T, M, PP, N, P, Z, MM>
{
    /// Freezes parameters (the Schmidt–Kalman "consider" update on the
    /// parameter part of z, as
    /// [`JointEkf::set_frozen_params`](crate::JointEkf::set_frozen_params)).
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", P, frozen.len())?;
        self.ekf.set_frozen_tail(N, frozen)
    }

    /// The innovation covariance of the last step.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ekf.last_innovation_covariance()
    }

    /// The state estimate (the first N components of z).
    pub fn state(&self) -> &[T] {
        &self.ekf.state()[..N]
    }

    /// The parameter estimate (the last P components of z).
    pub fn params(&self) -> &[T] {
        &self.ekf.state()[N..]
    }

    /// The state covariance block.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        self.ekf.covariance().submatrix(0, 0, N, N)
    }

    /// The parameter covariance block.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        self.ekf.covariance().submatrix(N, N, P, P)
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

    /// Number of completed steps.
    pub fn steps(&self) -> u64 {
        self.ekf.steps()
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.ekf.simd_level()
    }

    /// The complete filter state (interchangeable with
    /// [`JointEkf::checkpoint`](crate::JointEkf::checkpoint)).
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        self.ekf.checkpoint()
    }

    /// Restores a checkpoint. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        self.ekf.restore(c)
    }
}

impl<T, M, PP, const N: usize, const P: usize, const Z: usize, const MM: usize>
    ParameterEstimator<T> for SmallJointEkf<T, M, PP, N, P, Z, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        SmallJointEkf::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        SmallJointEkf::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        SmallJointEkf::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        SmallJointEkf::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        SmallJointEkf::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        SmallJointEkf::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        SmallJointEkf::last_innovation(self)
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        SmallJointEkf::last_innovation_covariance(self)
    }
}
