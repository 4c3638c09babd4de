//! The joint UKF: the unscented filter on the state augmented with the
//! parameters, `z = [x; θ]`, for models without Jacobians.

use faer::{Mat, MatRef};

use crate::backend::{Backend, Dynamic};
use crate::bounds::Bounds;
use crate::diagnostics::StepReport;
use crate::error::check_dim;
use crate::estimator::ParameterEstimator;
use crate::joint_ekf::JointEkfConfig;
use crate::model::{ConstantParameters, Dims, Measurement, ParameterProcess, Process};
use crate::sigma::SigmaPoints;
use crate::sigma::core::{CoreConfig, UkfCore};
use crate::sigma::ukf::refuse_unsupported;
use crate::{Result, Scalar};

/// A user model seen as a model of `z = [x; θ]`: `f_z(z) = [f(x, θ, u, Δt);
/// f_θ(x, θ, u, Δt)]`, `h_z(z) = h(x, θ)` (the joint EKF's
/// [`Augmented`](crate::Augmented) without the Jacobians).
#[derive(Debug, Clone)]
struct AugmentedMaps<M, PP> {
    model: M,
    param_process: PP,
    n: usize,
    p: usize,
    inputs: usize,
}

impl<T: Scalar, M: Process<T>, PP: ParameterProcess<T>> Process<T> for AugmentedMaps<M, PP> {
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

impl<T: Scalar, M: Measurement<T>, PP> Measurement<T> for AugmentedMaps<M, PP> {
    fn measurement_dim(&self) -> usize {
        self.model.measurement_dim()
    }
    fn measure(&self, z: &[T], _: &[T], y: &mut [T]) -> Result<()> {
        let (x, theta) = z.split_at(self.n);
        self.model.measure(x, theta, y)
    }
}

fn block_diag<T: Scalar>(a: &Mat<T>, b: &Mat<T>) -> Mat<T> {
    let (n, p) = (a.nrows(), b.nrows());
    let mut z = Mat::zeros(n + p, n + p);
    z.as_mut().submatrix_mut(0, 0, n, n).copy_from(a);
    z.as_mut().submatrix_mut(n, n, p, p).copy_from(b);
    z
}

/// The joint UKF with sizes known at run time: [`JointUnscentedKalmanFilter`]
/// on the [`Dynamic`] backend.
pub type JointUkf<T, M, PP = ConstantParameters> = JointUnscentedKalmanFilter<T, M, PP, Dynamic>;

/// The joint (augmented-state) UKF: the [`UnscentedKalmanFilter`](crate::UnscentedKalmanFilter)
/// on `z = [x; θ]`, with `Q_z = blkdiag(Q_x, Q_θ)` and
/// `P_z0 = blkdiag(P_x0, P_θ0)` from the joint EKF's [`JointEkfConfig`].
/// The sigma points are of dimension `n + p`. The cross-covariance of
/// state and parameters is kept ([`augmented_covariance`](Self::augmented_covariance)).
/// Parameter bounds become bounds on the last p components of z. Needs
/// only [`Process`] and [`Measurement`] (and a [`ParameterProcess`]).
///
/// ```
/// use kalman::{diag, Dims, JointEkfConfig, JointUkf, Measurement, Process, Result, SigmaPoints};
/// /// x' = θ x, observed directly: the joint filter learns θ.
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
/// let config = JointEkfConfig::new(vec![1.0], diag(&[1e-4]), diag(&[1e-8]), diag(&[1e-6]),
///                                  vec![0.5], diag(&[0.1]), diag(&[0.0]));
/// let mut joint = JointUkf::new(Gain, config, SigmaPoints::new(2, 1.0, 2.0, 1.0)?)?;
/// let mut x = 1.0;
/// for _ in 0..20 {
///     x *= 0.9;
///     joint.step(&[], 1.0, &[x])?;
/// }
/// assert!((joint.params()[0] - 0.9).abs() < 1e-3);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct JointUnscentedKalmanFilter<T: Scalar, M, PP, B: Backend<T>> {
    maps: AugmentedMaps<M, PP>,
    core: UkfCore<T, B>,
}

impl<T, M, B> JointUnscentedKalmanFilter<T, M, ConstantParameters, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    B: Backend<T>,
{
    /// A joint UKF with constant parameters.
    pub fn new(model: M, config: JointEkfConfig<T>, sigma: SigmaPoints<T>) -> Result<Self> {
        Self::with_parameter_process(model, ConstantParameters, config, sigma)
    }
}

impl<T, M, PP, B> JointUnscentedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    PP: ParameterProcess<T>,
    B: Backend<T>,
{
    /// A joint UKF with a parameter process `θ⁻ = f_θ(x, θ, u, Δt)`;
    /// `sigma.n()` must be `n + p`.
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: JointEkfConfig<T>,
        sigma: SigmaPoints<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        let (n, p) = (dims.states, dims.params);
        refuse_unsupported(config.noise_adaptation, config.covariance_repair)?;
        config.check_blocks(n, p)?;
        let mut z0 = config.x0.clone();
        z0.extend_from_slice(&config.theta0);
        let bounds = match &config.bounds {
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
        let maps = AugmentedMaps {
            model,
            param_process,
            n,
            p,
            inputs: dims.inputs,
        };
        let core = UkfCore::new(CoreConfig {
            n: n + p,
            m: maps.model.measurement_dim(),
            inputs: dims.inputs,
            x0: &z0,
            p0: &block_diag(&config.p_x0, &config.p_theta0),
            q: &block_diag(&config.q_x, &config.q_theta),
            r: &config.r,
            bounds,
            nis_window: config.nis_window,
            sigma,
            names: ["x0, theta0", "p_x0, p_theta0", "q_x, q_theta", "r"],
        })?;
        Ok(Self { maps, core })
    }

    /// Time update of the augmented state by the unscented transform. Atomic.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.core.predict(&self.maps, &[], u, dt).map(|_| ())
    }

    /// Measurement update of the augmented state (non-finite components
    /// are missing), on the points of the last predict. Atomic.
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// [`update`](Self::update) using only the components where `mask` is true.
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.core.update(&self.maps, &[], y, mask)
    }

    /// One joint-UKF step. Atomic: on error nothing changes.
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
        self.core.step(&self.maps, &[], u, dt, y, mask)
    }
}

impl<T: Scalar, M, PP, B: Backend<T>> JointUnscentedKalmanFilter<T, M, PP, B> {
    /// Freezes parameters (zero gain rows on the parameter part of z,
    /// uncertainty carried). One entry per parameter; stays until changed.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", self.maps.p, frozen.len())?;
        self.core.set_frozen(self.maps.n, frozen)
    }

    /// The state estimate (the first n components of z).
    pub fn state(&self) -> &[T] {
        &self.core.state()[..self.maps.n]
    }

    /// The parameter estimate (the last p components of z).
    pub fn params(&self) -> &[T] {
        &self.core.state()[self.maps.n..]
    }

    /// The state covariance block.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        let n = self.maps.n;
        self.core.covariance().submatrix(0, 0, n, n)
    }

    /// The parameter covariance block.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        let (n, p) = (self.maps.n, self.maps.p);
        self.core.covariance().submatrix(n, n, p, p)
    }

    /// The whole augmented covariance, with the state–parameter cross terms.
    pub fn augmented_covariance(&self) -> MatRef<'_, T> {
        self.core.covariance()
    }

    /// The augmented process noise `blkdiag(Q_x, Q_θ)`.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.core.process_noise()
    }

    /// The measurement noise.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.core.measurement_noise()
    }

    /// The innovation of the last update (NaN where missing).
    pub fn last_innovation(&self) -> &[T] {
        self.core.last_innovation()
    }

    /// The innovation covariance of the last update.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.core.last_innovation_covariance()
    }

    /// Number of completed updates.
    pub fn steps(&self) -> u64 {
        self.core.steps()
    }

    /// The user model.
    pub fn model(&self) -> &M {
        &self.maps.model
    }

    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.maps.param_process
    }
}

impl<T, M, PP, B> ParameterEstimator<T> for JointUnscentedKalmanFilter<T, M, PP, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    PP: ParameterProcess<T>,
    B: Backend<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        JointUnscentedKalmanFilter::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        JointUnscentedKalmanFilter::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        JointUnscentedKalmanFilter::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        JointUnscentedKalmanFilter::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        JointUnscentedKalmanFilter::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        JointUnscentedKalmanFilter::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        self.core.last_innovation()
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.core.last_innovation_covariance()
    }
}
