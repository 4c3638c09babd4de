//! Sigma-point filters for models without Jacobians: the scaled unscented
//! transform ([`SigmaPoints`]), the unscented Kalman filter ([`Ukf`],
//! [`SmallUkf`]), and its joint ([`JointUkf`]) and dual ([`DualUkf`])
//! forms for parameter estimation. They need only
//! [`Process`](crate::Process) and [`Measurement`](crate::Measurement), and
//! take the EKFs' configurations (`docs/filters.md`, "Sigma-point filters").

mod core;
pub mod dual_ukf;
pub mod joint_ukf;
pub mod ukf;
pub mod unscented;

pub use dual_ukf::{DualUkf, DualUnscentedKalmanFilter};
pub use joint_ukf::{JointUkf, JointUnscentedKalmanFilter};
pub use ukf::{SmallUkf, Ukf, UnscentedKalmanFilter};
pub use unscented::SigmaPoints;
