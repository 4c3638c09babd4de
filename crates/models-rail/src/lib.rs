//! Railway half-vehicle models for equivalent-conicity estimation.
//!
//! This crate is the flagship plug-in of the [`kalman`] library. It reproduces
//! and extends Damsongsaeng et al., "Estimation of wheelset equivalent conicity
//! using the dual extended Kalman filter":
//!
//! - [`profile`]: S1002 wheel and 60E1 rail profiles, and measured point lists;
//! - [`contact`]: the rigid wheel-rail contact solution (Δr(y), contact points
//!   and angles, contact jumps) and Hertz/Kalker creep coefficients;
//! - [`conicity`]: equivalent conicity by the EN 15302 methods and the
//!   nonlinearity parameter Np;
//! - [`track`]: track layout (tangents, clothoids, arcs) and ERRI B176
//!   lateral alignment irregularity;
//! - [`vehicle`]: vehicle parameters, the linear half-vehicle model and its
//!   stability (critical speed);
//! - [`simulator`]: the truth simulator standing in for SIMPACK;
//! - [`estimator`]: the 16-state estimator model for the dual and joint EKF;
//! - [`study`]: the plans of the paper's and the service-like runs, and the
//!   metrics that judge the estimator on simulated scenarios.
//!
//! Frames and signs (DESIGN.md §2): x forward, y to the right, z down; yaw
//! positive nose-right; curvature positive for a left-hand curve; cant positive
//! when the right rail is higher.

pub mod conicity;
pub mod contact;
pub mod error;
pub mod estimator;
pub mod profile;
pub(crate) mod scalar_search;
pub mod simulator;
pub mod study;
pub mod track;
pub mod vehicle;

pub use error::{RailError, Result};
