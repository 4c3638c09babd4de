//! Wheel and rail cross-section profiles.
//!
//! A [`Profile`] is a height-and-slope function of one lateral coordinate,
//! whatever its origin: the analytic S1002 wheel ([`S1002`]), the analytic 60E1
//! rail head ([`Rail60E1`]), or a measured point list ([`MeasuredProfile`]);
//! [`ProfileSource`] names one of them as users do (`s1002`, `60e1`, a file).
//!
//! # Coordinates and orientation (the same for every profile)
//!
//! - **Lateral coordinate**, mm, **positive towards the field side** (away
//!   from the track centre). One profile describes either side of the track:
//!   the contact assembly mirrors it for the left-hand wheel or rail.
//! - **Wheel profiles**: the lateral coordinate is S of DESIGN.md §4, measured
//!   from the taping line (the nominal running circle), negative towards the
//!   flange; the "height" is the **radius increase** F(S) over the nominal
//!   rolling radius, positive where the wheel is larger (the flange tip of
//!   S1002 is at F = +28 mm). The rolling radius at S is r0 + F(S).
//! - **Rail profiles**: the lateral coordinate u is measured in the rail's own
//!   frame (perpendicular to its web axis, before the 1:n inclination is
//!   applied), the height z is upwards; the origin is arbitrary (60E1: the
//!   crown top). The profile must be a function of u, i.e. it covers the
//!   running surface and gauge corner down to the widest point of the head;
//!   any undercut below that is not part of it.

mod measured;
mod rail_60e1;
mod s1002;
mod source;
pub(crate) mod spline;
pub(crate) mod text_table;

pub use measured::{MeasuredProfile, PointListOptions};
pub use rail_60e1::Rail60E1;
pub use s1002::S1002;
pub use source::ProfileSource;

use std::fmt;

/// Height, slope and second derivative of a profile at one lateral position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileSample {
    /// Height, mm (wheel: radius increase F; rail: z up).
    pub height_mm: f64,
    /// d height / d lateral (dimensionless).
    pub slope: f64,
    /// d² height / d lateral², 1/mm.
    pub second_derivative_per_mm: f64,
}

impl ProfileSample {
    /// Signed curvature of the profile curve, 1/mm:
    /// f'' / (1 + f'²)^{3/2}. For a rail, positive means convex (a crown);
    /// for a wheel, positive F'' means the tread is concave across the wheel.
    pub fn curvature_per_mm(&self) -> f64 {
        self.second_derivative_per_mm / (1.0 + self.slope * self.slope).powf(1.5)
    }
}

/// A cross-section profile: height and slope as functions of the lateral
/// coordinate (see the [module documentation](self) for orientation).
///
/// Implementations are immutable and cheap to evaluate; the contact solver
/// calls [`Profile::sample`] many thousands of times.
pub trait Profile: fmt::Debug + Send + Sync {
    /// A short human-readable name (`"S1002"`, a file name, ...).
    fn name(&self) -> &str;

    /// The closed lateral interval (min, max) in mm on which the profile is
    /// defined.
    fn domain_mm(&self) -> (f64, f64);

    /// Height, slope and second derivative at `lateral_mm`, or `None` outside
    /// [`Profile::domain_mm`]. At a domain end with a vertical tangent the
    /// slope may be infinite.
    fn sample(&self, lateral_mm: f64) -> Option<ProfileSample>;

    /// Height at `lateral_mm` (mm), or `None` outside the domain.
    fn height_mm(&self, lateral_mm: f64) -> Option<f64> {
        self.sample(lateral_mm).map(|s| s.height_mm)
    }
}
