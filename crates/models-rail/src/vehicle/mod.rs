//! The half vehicle: parameters, the linear model of DESIGN.md §3 and its
//! stability.
//!
//! - [`params`]: [`VehicleParams`], DESIGN.md §6 as the TOML-loadable default;
//! - [`half_vehicle`]: the linear half-vehicle model, the continuous-time
//!   state matrix `A(v, λ)`, the irregularity input matrix `B(λ)`, the state
//!   indices ([`State`]) and the steady-curving solution;
//! - [`stability`]: eigenvalues, modes and the critical (hunting) speed;
//! - [`uncertainty`]: the truth simulator's vehicle drawn around the nominal
//!   one ([`VehicleUncertainty`]).

pub mod half_vehicle;
pub mod params;
pub mod stability;
pub mod uncertainty;

pub use half_vehicle::{N_DYNAMIC, N_INPUTS, N_STATES, State};
pub use params::{DEFAULT_C_YAW_NS_PER_M, VehicleParams};
pub use uncertainty::{VehicleDraw, VehicleUncertainty};
