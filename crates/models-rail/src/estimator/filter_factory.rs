//! The filters the [`ConicityEstimator`](super::ConicityEstimator) runs,
//! built from the estimator model: the fixed-size dual and joint EKFs of
//! `kalman::small` on the tabulated [`FastConicityModel`] for the 16- and
//! 18-state models, the general faer ones otherwise (same configuration,
//! same results to rounding); the joint UKF ([`joint_ukf`]) on the same
//! models.

use kalman::small::{SmallDualEkf, SmallJointEkf};
use kalman::{
    DualEkf, DualEkfConfig, JointEkf, JointEkfConfig, JointUkf, ParameterEstimator, SigmaPoints,
};

use super::discrete::DiscreteModel;
use super::estimator_config::Discretisation;
use super::fast_model::FastConicityModel;
use super::model::N_MEASUREMENTS;
use super::parameter_process::RailParameterProcess;
use crate::Result;
use crate::vehicle::N_STATES;

/// A boxed filter as the estimator holds it.
pub type BoxedFilter = Box<dyn ParameterEstimator<f64> + Send>;

/// The estimator's dual EKF on `model`: the fixed-size filter for the 16-
/// and 18-state models, on the fast model tabulated for the sample period
/// `step_s` (s; [`FastConicityModel::with_step`]), the general one
/// otherwise (same configuration, same results to rounding).
///
/// # Errors
/// Filter construction errors, as [`DualEkf::with_parameter_process`];
/// a `step_s` that is not finite and positive.
pub fn dual_filter(
    model: DiscreteModel,
    process: RailParameterProcess,
    config: DualEkfConfig<f64>,
    step_s: f64,
) -> Result<BoxedFilter> {
    let how = discretisation(&model);
    Ok(match model.continuous().state_dim() {
        N_STATES => Box::new(
            SmallDualEkf::<_, _, _, N_STATES, 2, N_MEASUREMENTS>::with_parameter_process(
                FastConicityModel::<N_STATES>::new(model.continuous(), how)?.with_step(step_s)?,
                process,
                config,
            )?,
        ),
        18 => Box::new(
            SmallDualEkf::<_, _, _, 18, 2, N_MEASUREMENTS>::with_parameter_process(
                FastConicityModel::<18>::new(model.continuous(), how)?.with_step(step_s)?,
                process,
                config,
            )?,
        ),
        _ => Box::new(DualEkf::with_parameter_process(model, process, config)?),
    })
}

/// The estimator's joint EKF on `model`, fixed-size for 16 and 18 states
/// (the fast model tabulated for the sample period `step_s`, s).
///
/// # Errors
/// Filter construction errors, as [`JointEkf::with_parameter_process`];
/// a `step_s` that is not finite and positive.
pub fn joint_filter(
    model: DiscreteModel,
    process: RailParameterProcess,
    config: JointEkfConfig<f64>,
    step_s: f64,
) -> Result<BoxedFilter> {
    let how = discretisation(&model);
    Ok(match model.continuous().state_dim() {
        N_STATES => Box::new(
            SmallJointEkf::<_, _, _, N_STATES, 2, 18, N_MEASUREMENTS>::with_parameter_process(
                FastConicityModel::<N_STATES>::new(model.continuous(), how)?.with_step(step_s)?,
                process,
                config,
            )?,
        ),
        18 => Box::new(
            SmallJointEkf::<_, _, _, 18, 2, 20, N_MEASUREMENTS>::with_parameter_process(
                FastConicityModel::<18>::new(model.continuous(), how)?.with_step(step_s)?,
                process,
                config,
            )?,
        ),
        _ => Box::new(JointEkf::with_parameter_process(model, process, config)?),
    })
}

/// The sigma-point spread α of the joint UKF.
pub const UKF_ALPHA: f64 = 1.0;
/// The prior-knowledge parameter β of the joint UKF (2: optimal for a
/// Gaussian).
pub const UKF_BETA: f64 = 2.0;
/// The secondary scaling κ of the joint UKF.
pub const UKF_KAPPA: f64 = 0.0;

/// The joint UKF's sigma points for the augmented dimension `dim = n + 2`:
/// α = 1, β = 2, κ = 0, so λ = 0 and the weights are W₀ᵐ = 0,
/// W₀ᶜ = 2, W_kᵐ = W_kᶜ = 1/(2 dim), none negative: the predicted
/// covariance is a sum of positive semi-definite terms plus Q, positive
/// definite whatever the model does to the points. The points lie
/// √dim σ (4.5 σ for 20 dimensions) from the mean. The alternatives are
/// worse here: κ = 3 − dim gives W₀ = (3 − dim)/3 ≈ −5.7, and the small
/// α = 1e-3 gives W₀ᵐ ≈ −10⁶ with points 1e-3 √dim σ apart, a mean and
/// covariance formed by cancelling terms of size 10⁶ (`docs/estimator.md`,
/// "The joint UKF").
///
/// # Errors
/// As [`SigmaPoints::new`].
pub fn ukf_sigma_points(dim: usize) -> Result<SigmaPoints<f64>> {
    Ok(SigmaPoints::new(dim, UKF_ALPHA, UKF_BETA, UKF_KAPPA)?)
}

/// The estimator's joint UKF on `model` ([`JointUkf`], the unscented
/// filter on `z = [x; θ]`): the joint EKF's configuration (model, priors,
/// noises, bounds, NIS window), the sigma points of
/// [`ukf_sigma_points`] for `n + 2` dimensions. For the 16- and 18-state
/// models the model is the joint EKF's tabulated [`FastConicityModel`]
/// (sample period `step_s`, s), the general one otherwise. The filter
/// runs on the dynamic backend: the sigma-point engine keeps its points in
/// faer matrices on either backend (`docs/filters.md`), so the fixed one
/// would save little.
///
/// # Errors
/// Filter construction errors, as [`JointUkf::with_parameter_process`]
/// (noise adaptation or covariance repair in `config` are refused there;
/// the estimator's configuration refuses `adaptive_q` before);
/// a `step_s` that is not finite and positive.
pub fn joint_ukf(
    model: DiscreteModel,
    process: RailParameterProcess,
    config: JointEkfConfig<f64>,
    step_s: f64,
) -> Result<BoxedFilter> {
    let how = discretisation(&model);
    let n = model.continuous().state_dim();
    let sigma = ukf_sigma_points(n + 2)?;
    Ok(match n {
        N_STATES => Box::new(JointUkf::with_parameter_process(
            FastConicityModel::<N_STATES>::new(model.continuous(), how)?.with_step(step_s)?,
            process,
            config,
            sigma,
        )?),
        18 => Box::new(JointUkf::with_parameter_process(
            FastConicityModel::<18>::new(model.continuous(), how)?.with_step(step_s)?,
            process,
            config,
            sigma,
        )?),
        _ => Box::new(JointUkf::with_parameter_process(
            model, process, config, sigma,
        )?),
    })
}

fn discretisation(model: &DiscreteModel) -> Discretisation {
    match model {
        DiscreteModel::Euler(_) => Discretisation::Euler,
        DiscreteModel::Rk4(_) => Discretisation::Rk4,
    }
}
