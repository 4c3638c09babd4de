//! Files the tool reads and writes: the measurement CSV (streamed), the
//! track-geometry CSV, the estimates CSV (streamed), and output written
//! under a temporary name until complete. Formats: `docs/user-guide.md`
//! and DESIGN.md §8.

mod atomic;
mod estimates;
mod fields;
mod measurements;
mod summary;
mod track_geometry;

pub use atomic::{AtomicFile, partial_path, write_atomic};
pub use estimates::{EstimatesWriter, estimates_columns};
pub use fields::{FieldValue, fmt_f64, parse_number};
pub use measurements::{
    DISTANCE_COLUMN, MeasurementReader, MeasurementRow, REQUIRED_MEASUREMENT_COLUMNS,
};
pub use summary::{
    CurvePoint, DeltaRPoint, EstimateSummaryJson, SensorBias, WheelsetSummary, profile_note,
    summarise,
};
pub use track_geometry::{TrackGeometryTable, parse_track_geometry, read_track_geometry};
