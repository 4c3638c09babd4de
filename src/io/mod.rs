//! Files the tool reads and writes: the measurement table (streamed), the
//! track geometry, the estimates (streamed), each a CSV, a Parquet file
//! (by the extension) or columns in memory; output written under a
//! temporary name until complete. Formats: `docs/user-guide.md`
//! and DESIGN.md §8.

mod atomic;
mod columns;
mod csv_error;
mod estimates;
mod fields;
mod measurements;
mod parquet_out;
mod rows;
mod summary;
mod table_file;
mod track_geometry;

pub use atomic::{AtomicFile, partial_path, write_atomic};
pub use columns::ColumnTable;
pub(crate) use csv_error::csv_error;
pub use estimates::{EstimatesSink, EstimatesWriter, estimates_columns};
pub use fields::{FieldValue, fmt_f64, parse_number};
pub use measurements::{
    DISTANCE_COLUMN, MeasurementReader, MeasurementRow, REQUIRED_MEASUREMENT_COLUMNS,
};
pub use parquet_out::ROW_GROUP_ROWS;
pub use rows::{BATCH_ROWS, Source, TableFormat};
pub use summary::{
    CurvePoint, DeltaRPoint, EstimateSummaryJson, SensorBias, WheelsetSummary, profile_note,
    summarise,
};
pub use table_file::{read_table, write_table};
pub use track_geometry::{
    TrackGeometryTable, parse_track_geometry, read_track_geometry, read_track_geometry_source,
};
