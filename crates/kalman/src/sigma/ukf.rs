//! The unscented Kalman filter (Julier & Uhlmann 1997; the scaled form of
//! Wan & van der Merwe 2000), for models without Jacobians, on either
//! backend.

use faer::MatRef;

use crate::backend::{Backend, Dynamic, Fixed};
use crate::covariance::CovarianceRepair;
use crate::diagnostics::StepReport;
use crate::ekf::EkfConfig;
use crate::error::{check_dim, check_finite};
use crate::model::{Measurement, Process};
use crate::sigma::SigmaPoints;
use crate::sigma::core::{CoreConfig, UkfCore};
use crate::{KalmanError, NoiseAdaptation, Result, Scalar};

/// The unscented Kalman filter with sizes known at run time:
/// [`UnscentedKalmanFilter`] on the [`Dynamic`] backend.
pub type Ukf<T, M> = UnscentedKalmanFilter<T, M, Dynamic>;

/// The unscented Kalman filter of a model with `N` states and `MM`
/// measurement components fixed at compile time: [`UnscentedKalmanFilter`]
/// on the [`Fixed`] backend (estimate and covariances in stack arrays; the
/// sigma points in faer matrices, as on [`Dynamic`], so both give the same
/// numbers).
///
/// ```
/// use kalman::{diag, Dims, EkfConfig, Measurement, Process, Result, SigmaPoints, SmallUkf};
/// /// A random walk observed through its square: no Jacobian needed.
/// struct Walk;
/// impl Process<f64> for Walk {
///     fn dims(&self) -> Dims { Dims::states(1) }
///     fn predict(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = x[0];
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Walk {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0] * x[0];
///         Ok(())
///     }
/// }
/// let config = EkfConfig::new(vec![1.0], diag(&[0.1]), diag(&[1e-3]), diag(&[0.01]));
/// let mut ukf = SmallUkf::<f64, Walk, 1, 1>::new(Walk, config, SigmaPoints::new(1, 1.0, 2.0, 2.0)?)?;
/// ukf.step(&[], 1.0, &[1.44])?;
/// assert!((ukf.state()[0] - 1.2).abs() < 0.05);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub type SmallUkf<T, M, const N: usize, const MM: usize> =
    UnscentedKalmanFilter<T, M, Fixed<N, MM>>;

/// The unscented Kalman filter on a linear-algebra [`Backend`], needing only
/// [`Process`] and [`Measurement`]: FilterPy's `UnscentedKalmanFilter` with
/// `MerweScaledSigmaPoints`, equation for equation (`docs/filters.md`,
/// "Sigma-point filters").
///
/// - [`predict`](Self::predict) draws the [`SigmaPoints`] of `(x, P)`,
///   propagates each through `f`, and takes their weighted mean and
///   covariance plus `Q`;
/// - [`update`](Self::update) reuses those propagated points (it does not
///   redraw them; an update with no `predict` since the last one draws
///   the points of the current estimate), forms `S`, `P_xz`, the gain by
///   Cholesky solve, and `P⁺ = P⁻ − K S Kᵀ`.
///
/// The configuration is the EKF's [`EkfConfig`] (`x0`, `P0`, `Q`, `R`,
/// `theta`, `bounds`, `nis_window`) plus the sigma points as a separate
/// argument. `P0` must be positive definite (the points need its Cholesky
/// factor). `covariance_update` is not used (the UKF has no `H` for a
/// Joseph form); adaptive noise and covariance repair are not supported
/// and are refused (`InvalidConfig`). Bounds project the mean after each
/// predict and update, as in the EKF.
///
/// Missing components (NaN in `y`, or mask `false`) are left out: the
/// transform is taken on the used rows only. Every call is atomic and
/// allocation-free.
///
/// ```
/// use kalman::{diag, Dims, EkfConfig, Measurement, Process, Result, SigmaPoints, Ukf};
/// /// Constant velocity, range from a point 1 m off the track.
/// struct Track;
/// impl Process<f64> for Track {
///     fn dims(&self) -> Dims { Dims::states(2) }
///     fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = x[0] + dt * x[1];
///         o[1] = x[1];
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Track {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = (x[0] * x[0] + 1.0).sqrt();
///         Ok(())
///     }
/// }
/// let config = EkfConfig::new(vec![1.0, 1.0], diag(&[0.1, 0.1]), diag(&[1e-4, 1e-4]), diag(&[1e-2]));
/// let mut ukf = Ukf::new(Track, config, SigmaPoints::new(2, 0.5, 2.0, 1.0)?)?;
/// let report = ukf.step(&[], 0.1, &[1.5])?;
/// assert_eq!(report.dof, 1);
/// // A missing measurement: predicted only.
/// let report = ukf.step(&[], 0.1, &[f64::NAN])?;
/// assert_eq!(report.dof, 0);
/// // A wrong-length measurement is a typed error, and changes nothing.
/// let before = ukf.state().to_vec();
/// assert!(ukf.step(&[], 0.1, &[1.0, 2.0]).is_err());
/// assert_eq!(ukf.state(), &before[..]);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct UnscentedKalmanFilter<T: Scalar, M, B: Backend<T>> {
    model: M,
    theta: Vec<T>,
    core: UkfCore<T, B>,
}

/// Refuses the EKF options the unscented filters do not implement.
pub(crate) fn refuse_unsupported(noise: NoiseAdaptation, repair: CovarianceRepair) -> Result<()> {
    if noise != NoiseAdaptation::Fixed {
        return Err(KalmanError::InvalidConfig {
            field: "noise_adaptation",
            message: "the unscented filters do not adapt the noise (use Fixed)".into(),
        });
    }
    if repair != CovarianceRepair::Off {
        return Err(KalmanError::InvalidConfig {
            field: "covariance_repair",
            message: "the unscented filters do not repair covariances (use Off)".into(),
        });
    }
    Ok(())
}

impl<T, M, B> UnscentedKalmanFilter<T, M, B>
where
    T: Scalar,
    M: Process<T> + Measurement<T>,
    B: Backend<T>,
{
    /// Builds the filter, validating `config` and `sigma` against the model
    /// (`sigma.n()` must be the number of states).
    pub fn new(model: M, config: EkfConfig<T>, sigma: SigmaPoints<T>) -> Result<Self> {
        let dims = model.dims();
        refuse_unsupported(config.noise_adaptation, config.covariance_repair)?;
        check_dim("theta", dims.params, config.theta.len())?;
        check_finite("theta", &config.theta)?;
        let core = UkfCore::new(CoreConfig {
            n: dims.states,
            m: model.measurement_dim(),
            inputs: dims.inputs,
            x0: &config.x0,
            p0: &config.p0,
            q: &config.q,
            r: &config.r,
            bounds: config.bounds,
            nis_window: config.nis_window,
            sigma,
            names: ["x0", "p0", "q", "r"],
        })?;
        Ok(Self {
            model,
            theta: config.theta,
            core,
        })
    }

    /// Time update: the sigma points of `(x, P)` through `f`,
    /// `x⁻ = Σ Wᵐ χ`, `P⁻ = Σ Wᶜ (χ − x⁻)(χ − x⁻)ᵀ + Q`. Atomic.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.core
            .predict(&self.model, &self.theta, u, dt)
            .map(|_| ())
    }

    /// Measurement update with `y` (non-finite components are missing),
    /// on the points of the last [`predict`](Self::predict). Atomic.
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// [`update`](Self::update) using only the components where `mask` is
    /// true (and `y` is finite).
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.core.update(&self.model, &self.theta, y, mask)
    }

    /// [`predict`](Self::predict) then [`update`](Self::update), atomic:
    /// on error nothing changes.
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
        self.core.step(&self.model, &self.theta, u, dt, y, mask)
    }
}

impl<T: Scalar, M, B: Backend<T>> UnscentedKalmanFilter<T, M, B> {
    /// The current state estimate.
    pub fn state(&self) -> &[T] {
        self.core.state()
    }

    /// The current state covariance.
    pub fn covariance(&self) -> MatRef<'_, T> {
        self.core.covariance()
    }

    /// The fixed model parameters.
    pub fn theta(&self) -> &[T] {
        &self.theta
    }

    /// Sets the model parameters θ (length p, finite; on error nothing
    /// changes): for known quantities that change between steps, such as
    /// an observer's position in a bearing model.
    pub fn set_theta(&mut self, theta: &[T]) -> Result<()> {
        crate::checkpoint::write_vec("theta", &mut self.theta, theta)
    }

    /// The process noise `Q`.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        self.core.process_noise()
    }

    /// The measurement noise `R`.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        self.core.measurement_noise()
    }

    /// The innovation `y − ẑ` of the last update (NaN where missing; after
    /// a failed call, that attempt's, as in the EKF).
    pub fn last_innovation(&self) -> &[T] {
        self.core.last_innovation()
    }

    /// The innovation covariance `S` of the last successful update (m × m,
    /// NaN in the rows and columns of missing components).
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.core.last_innovation_covariance()
    }

    /// Number of completed measurement updates.
    pub fn steps(&self) -> u64 {
        self.core.steps()
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The sigma points in use.
    pub fn sigma_points(&self) -> &SigmaPoints<T> {
        self.core.sigma_points()
    }

    /// Freezes state components (zero gain rows, uncertainty carried: the
    /// Schmidt–Kalman "consider" update; see
    /// [`ExtendedKalmanFilter::set_frozen`](crate::ExtendedKalmanFilter::set_frozen)).
    pub fn set_frozen(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", self.core.state().len(), frozen.len())?;
        self.core.set_frozen(0, frozen)
    }
}
