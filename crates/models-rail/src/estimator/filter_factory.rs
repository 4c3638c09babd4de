//! The filters the [`ConicityEstimator`](super::ConicityEstimator) runs,
//! built from the estimator model: the fixed-size dual and joint EKFs of
//! `kalman::small` on the tabulated [`FastConicityModel`] for the 16- and
//! 18-state models, the general faer ones otherwise (same configuration,
//! same results to rounding).

use kalman::small::{SmallDualEkf, SmallJointEkf};
use kalman::{DualEkf, DualEkfConfig, JointEkf, JointEkfConfig, ParameterEstimator};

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

fn discretisation(model: &DiscreteModel) -> Discretisation {
    match model {
        DiscreteModel::Euler(_) => Discretisation::Euler,
        DiscreteModel::Rk4(_) => Discretisation::Rk4,
    }
}
