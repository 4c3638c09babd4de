//! The study: the plans of runs and the metrics that judge the estimator,
//! as opposed to the estimation itself ([`crate::estimator`]).
//!
//! - [`experiment`]: one estimation run on a simulated scenario and its
//!   metrics (DESIGN.md §8), [`SimulatedRun`] sharing one simulation
//!   between several estimators;
//! - [`paper`]: the paper's runs reproduced and extended (which scenarios,
//!   estimators and seeds) and the per-configuration summary;
//! - [`service`]: the profile estimator on the service-like cases
//!   (profiled and EN 15302 Annex E contact), judged on tanγe(3 mm) and Np.

pub mod experiment;
pub mod paper;
pub mod service;

pub use experiment::{
    RunFailure, RunMetrics, RunOutput, SeriesRow, SimulatedRun, nominal_contact, run_estimation,
    run_on,
};
