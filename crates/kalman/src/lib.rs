//! Generic, allocation-free state and parameter estimation.
//!
//! You bring the models, this crate brings the filters:
//!
//! - [`Ekf`]: the extended Kalman filter (Joseph or standard covariance
//!   update, gain by Cholesky solve, missing measurements, box bounds);
//! - [`DualEkf`]: the dual EKF of Wan & Nelson (a state EKF and a parameter
//!   EKF in parallel on one innovation), with the static or the recurrent
//!   parameter Jacobian ([`ParamJacobianMode`]);
//! - [`JointEkf`]: the joint EKF on the state augmented with the parameters;
//! - [`NoiseAdaptation`]: fixed noise, or Akhlaghi et al.'s adaptive Q and R;
//! - diagnostics on every step ([`StepReport`]: NIS, log-likelihood,
//!   windowed χ² test) and [`chi_square_mean_bounds`] for NIS/NEES tests;
//! - checkpoints that serialise the whole filter and resume bit for bit;
//! - [`NumericJacobians`] for models without analytic Jacobians and a
//!   [Jacobian checker](check_model_jacobians) for models with them ([`check_state_model_jacobians`] for models without parameters).
//!
//! The EKF, the dual EKF and the joint EKF run on either linear-algebra
//! [`backend`]: [`Dynamic`](backend::Dynamic) (faer matrices sized at run
//! time; [`Ekf`], [`DualEkf`], [`JointEkf`]) or [`Fixed`](backend::Fixed) /
//! [`FixedDual`](backend::FixedDual) (stack arrays sized at compile time,
//! SIMD kernels chosen at run time; [`SmallEkf`], [`small::SmallDualEkf`],
//! [`SmallJointEkf`]), with one code path: [`ExtendedKalmanFilter`],
//! [`DualExtendedKalmanFilter`] and [`JointExtendedKalmanFilter`] take the
//! backend as a type parameter. (The static-parameter joint EKF,
//! [`small::SmallStaticJointEkf`], is fixed-size only.)
//!
//! Models implement small capability traits ([`Process`],
//! [`ProcessJacobian`], [`Measurement`], ...; see [`model`]) and are generic
//! over the scalar ([`Scalar`]: `f64` or `f32`). Filters state what they
//! need in their where-clauses. A filter is its configuration, its estimate
//! and a workspace allocated once: the steps allocate nothing, and every
//! fallible call returns a typed [`KalmanError`] instead of panicking.
//!
//! `docs/tutorial.md` in the repository walks through bringing your own
//! model; `docs/filters.md` gives the equations.

pub mod adaptive;
pub mod backend;
pub mod bounds;
pub mod checkpoint;
pub mod config;
pub mod covariance;
pub mod diagnostics;
pub mod discretize;
pub mod dual_ekf;
pub mod ekf;
pub mod error;
pub mod estimator;
pub mod jacobian_check;
pub mod joint_ekf;
mod linalg;
pub mod linear_model;
pub mod linear_process;
pub mod model;
pub mod numeric;
pub mod scalar;
pub mod sigma;
pub mod small;
mod update;
pub mod white_noise;

pub use faer;

pub use adaptive::NoiseAdaptation;
pub use bounds::Bounds;
pub use checkpoint::{DualEkfCheckpoint, EkfCheckpoint, MatrixData};
pub use config::{DynModel, ModelConfig};
pub use covariance::{CovarianceRepair, CovarianceUpdate};
pub use diagnostics::{
    Consistency, NisMonitor, NisWindowConfig, StepReport, WindowStatus, chi_square_mean_bounds,
};
pub use dual_ekf::{DualEkf, DualEkfConfig, DualExtendedKalmanFilter, ParamJacobianMode};
pub use ekf::{Ekf, EkfConfig, ExtendedKalmanFilter, SmallEkf};
pub use error::{KalmanError, Result};
pub use estimator::ParameterEstimator;
pub use jacobian_check::{
    JacobianComparison, JacobianReport, Tolerance, WorstEntry, check_measurement_jacobian,
    check_measurement_param_jacobian, check_model_jacobians, check_parameter_process_jacobians,
    check_process_jacobian, check_process_param_jacobian, check_state_model_jacobians,
};
pub use joint_ekf::{
    Augmented, FixedSplit, JointEkf, JointEkfConfig, JointExtendedKalmanFilter, RuntimeSplit,
    SmallJointEkf, Split,
};
pub use linear_model::LinearModel;
pub use linear_process::LinearProcess;
pub use model::{
    ConstantParameters, Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian, Model,
    ParameterProcess, ParameterProcessJacobian, Process, ProcessJacobian, ProcessParamJacobian,
};
pub use numeric::{FdScratch, NumericJacobians};
pub use scalar::Scalar;
pub use sigma::{
    DualUkf, DualUnscentedKalmanFilter, JointUkf, JointUnscentedKalmanFilter, SigmaPoints,
    SmallUkf, Ukf, UnscentedKalmanFilter,
};

/// A diagonal matrix from its diagonal, a convenience for configurations.
///
/// ```
/// let r = kalman::diag(&[0.01_f64, 0.04]);
/// assert_eq!(r[(1, 1)], 0.04);
/// assert_eq!(r[(0, 1)], 0.0);
/// ```
pub fn diag<T: Scalar>(d: &[T]) -> faer::Mat<T> {
    faer::Mat::from_fn(
        d.len(),
        d.len(),
        |i, j| if i == j { d[i] } else { T::zero() },
    )
}
