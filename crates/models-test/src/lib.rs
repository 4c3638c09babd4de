//! Reference models for the [`kalman`] library: tests, examples and teaching.
//!
//! | model | states | parameters | measurement | linear? |
//! |---|---|---|---|---|
//! | [`ConstantVelocity`] | positions, velocities | – | positions | yes |
//! | [`Pendulum`] | angle, rate | – | `L sin φ` | no |
//! | [`VanDerPol`] | x, v | μ | x | no |
//! | [`MassSpringDamper`] | x, v | k, c | x (and `k x`) | in x, not in θ |
//! | [`KnotSpring`] | x, v | spring force on K knots, c, s | x, `s g(x)` | no (piecewise linear) |
//!
//! Every model has analytic Jacobians. The continuous-time ones are
//! discretised with [`kalman::discretize::Rk4`], whose Jacobians are exact
//! for the discrete map. [`config`] registers each model under a name for
//! configuration files; [`simulate`] produces noisy truth for tests.

pub mod config;
pub mod constant_velocity;
pub mod knot_spring;
pub mod mass_spring_damper;
pub mod pendulum;
pub mod simulate;
pub mod van_der_pol;

pub use constant_velocity::ConstantVelocity;
pub use knot_spring::KnotSpring;
pub use mass_spring_damper::{MassSpringDamper, MsdSensors};
pub use pendulum::Pendulum;
pub use van_der_pol::VanDerPol;
