//! The truth simulator that stands in for the paper's SIMPACK runs.
//!
//! A [`Scenario`] (TOML, see [`scenario`]) names the vehicle, the track, the
//! contact, the speed (constant or a [`SpeedProfile`]) and the sensors; a [`Simulator`] integrates the nonlinear
//! equations of [`dynamics`] with classical RK4 at a sub-step finer than the
//! sensors and yields [`Sample`]s at the sensor rate; [`output`] writes the
//! measurement, truth and recorded track-geometry CSVs of DESIGN.md §8 and
//! the truth vehicle. Each wheelset has its own contact (linear, profiles
//! built-in or measured, or a Δr table), and the truth vehicle may be drawn
//! around the nominal one ([`Scenario::truth_vehicle`]).
//!
//! ```
//! use models_rail::simulator::{Scenario, Simulator};
//! use models_rail::vehicle::State;
//! let mut scenario = Scenario::paper("tangent-1in30")?;
//! scenario.duration_s = 0.5;
//! let mut sim = Simulator::new(&scenario)?;
//! while let Some(s) = sim.next_sample()? {
//!     // The leading wheelset relative to its rails, and what it measures.
//!     let y_rel = s.truth.state[State::YW1.index()] - s.truth.alignment_m[0];
//!     assert!(y_rel.abs() < 0.01);
//!     assert!(s.measurement.accel_wheelset1_mps2.abs() < 5.0);
//! }
//! # Ok::<(), models_rail::RailError>(())
//! ```

mod contact_law;
pub mod dynamics;
pub(crate) mod envelope;
pub mod output;
mod profile_contact;
pub mod sample_stream;
pub mod scenario;
pub mod speed;

pub use output::{
    MEASUREMENT_COLUMNS, MeasurementCsvWriter, SimulationFiles, TRACK_GEOMETRY_COLUMNS,
    TRUTH_CONTACT_COLUMNS, TRUTH_EXTRA_COLUMNS, TRUTH_LEADING_COLUMNS, TRUTH_SPEED_COLUMNS,
    TruthCsvWriter, VEHICLE_TRUTH_FILE, simulate_to_dir, truth_columns, truth_row,
    vehicle_truth_toml, write_track_geometry_csv,
};
pub use sample_stream::{Measurement, Sample, Simulator, Truth};
pub use scenario::{
    ConicitySpec, ContactSpec, ProfileContactSpec, RecordingSettings, Scenario, SensorNoise,
    SimulationSettings,
};
pub use speed::{SpeedProfile, SpeedSegment};

use crate::RailError;

/// Prefixes the field of a [`RailError::InvalidParameter`].
pub(crate) fn prefix_field(e: RailError, prefix: &str) -> RailError {
    match e {
        RailError::InvalidParameter { field, message } => {
            RailError::invalid(format!("{prefix}{field}"), message)
        }
        other => other,
    }
}
