//! The conicity estimator (paper §3, DESIGN.md §3): the 16-state half
//! vehicle with the two conicities as parameters, four sensors, analytic
//! Jacobians, paper Eq. 33 or 35 for the parameter prediction, Euler or RK4
//! discretisation, and the track's alignment as an input (`unknown`,
//! `exact`, `recorded`).

pub mod conicity_estimator;
pub mod discrete;
pub mod estimator_config;
pub mod fast_model;
pub mod filter_factory;
pub mod model;
pub mod parameter_process;
pub mod profile_config;
pub mod profile_estimator;
pub mod profile_functional;
pub mod profile_model;
pub mod profile_prior;
pub mod record_filter;
pub mod record_offset;
mod setup;
pub mod speed_from_distance;
mod step_table;
pub mod track_input;

pub use conicity_estimator::{ConicityEstimator, StepEstimate};
pub use discrete::DiscreteModel;
pub use estimator_config::{
    Discretisation, EstimatorConfig, FilterKind, InitialCovariance, ParameterPrediction,
    ProcessNoise, RecordFilter, SensorNoiseModel, TrackGeometry,
};
pub use model::{AlignmentModel, ConicityModel, N_MEASUREMENTS, alignment_error_index};
pub use parameter_process::{RailParameterProcess, SmoothConicity};
pub use profile_config::{ContactModel, ProfileSettings};
pub use profile_estimator::{ProfileEstimator, ProfileStep, SPEED_TOLERANCE, WheelsetProfile};
pub use profile_functional::Reported;
pub use record_offset::{
    OFFSET_SIGNIFICANCE, OffsetFound, OffsetSample, OffsetSearch, search_record_offset,
};
pub use setup::EstimatorSetup;
pub use speed_from_distance::{SPEED_WINDOW_S, SpeedFromDistance};
pub use track_input::{AlignmentRecord, RecordErrorModel};
