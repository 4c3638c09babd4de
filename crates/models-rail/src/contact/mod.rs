//! Wheel-rail contact: the rigid contact geometry of a wheelset on its track
//! and the elastic (Hertz/Kalker) contact parameters for the vehicle model.
//!
//! - [`TrackAssembly`]: wheel and rail profiles placed by the
//!   [`AssemblyParameters`] (rail inclination 1:n, gauge 14 mm below the
//!   running surface, back-to-back distance, nominal radii);
//! - [`TrackAssembly::solve`]: the rigid contact solution with wheelset roll
//!   for one lateral displacement ([`ContactSolution`]);
//! - [`ContactSweep`]: the solution over a fine lateral grid, with Δr(y),
//!   contact positions and contact jumps;
//! - [`ContactTable`]: a precomputed lookup of Δr, contact angle difference,
//!   roll and the equivalent conicity function for the truth simulator;
//! - [`creep`]: Hertz contact ellipse and Kalker's linear creep coefficients
//!   f11, f22, f23 at one contact point.
//!
//! Signs (DESIGN.md §2, §4): y is positive to the right; Δr = r_right −
//! r_left is positive for y > 0 (a cone of slope γ gives Δr = 2γy); the roll
//! angle is positive when the right wheel is higher.

mod assembly;
pub mod creep;
mod solver;
mod sweep;
mod table;
mod wheel_side;

pub use assembly::{AssemblyParameters, TrackAssembly};
pub use creep::{CreepCoefficients, HertzContact, HertzContactInput, nominal_creep_coefficients};
pub use solver::{ContactSolution, SecondaryContact, WheelRailContact};
pub use sweep::{ContactJump, ContactSweep, SweepOptions};
pub use table::{ContactTable, DELTA_GAMMA_COLUMN};
pub use wheel_side::WheelSide;
