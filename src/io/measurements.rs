//! The measurement table (DESIGN.md §8): a CSV, a Parquet file or columns
//! in memory, read one row at a time so memory does not grow with the
//! recording.
//!
//! Header row, comma-separated, SI units; required columns
//! [`REQUIRED_MEASUREMENT_COLUMNS`], optional `distance_m` (bogie centre,
//! m) and `speed_mps` (the vehicle's speed, m/s, positive); other columns
//! are ignored. An empty sensor field is a missing
//! sample. Time must be finite and strictly increasing.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use super::fields::FieldValue;
use super::rows::{Rows, Source};
use crate::error::{Result, ToolError};

/// The required columns, in the estimator's measurement order after
/// `time_s`.
pub const REQUIRED_MEASUREMENT_COLUMNS: [&str; 5] = [
    "time_s",
    "accel_wheelset1_mps2",
    "accel_wheelset2_mps2",
    "gyro_bogie_radps",
    "accel_bogie_mps2",
];

/// The optional distance column (bogie centre along the track, m).
pub const DISTANCE_COLUMN: &str = "distance_m";

/// The optional speed column (m/s).
pub const SPEED_COLUMN: &str = "speed_mps";

/// One data row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementRow {
    /// 1-based line in the file.
    pub line: u64,
    /// Time (s).
    pub time_s: f64,
    /// `[a_w1, a_w2, ω_b, a_b]` (m/s², m/s², rad/s, m/s²); NaN = missing.
    pub sensors: [f64; 4],
    /// Bogie distance (m), if the file has the column and the field is not
    /// empty.
    pub distance_m: Option<f64>,
    /// Speed (m/s, positive), if the file has the column and the field is
    /// not empty.
    pub speed_mps: Option<f64>,
}

/// The columns a measurement reader asks its source for (its slots):
/// the required ones, then distance and speed.
const SLOTS: [&str; 7] = [
    REQUIRED_MEASUREMENT_COLUMNS[0],
    REQUIRED_MEASUREMENT_COLUMNS[1],
    REQUIRED_MEASUREMENT_COLUMNS[2],
    REQUIRED_MEASUREMENT_COLUMNS[3],
    REQUIRED_MEASUREMENT_COLUMNS[4],
    DISTANCE_COLUMN,
    SPEED_COLUMN,
];
const DISTANCE_SLOT: usize = 5;
const SPEED_SLOT: usize = 6;

/// A streaming reader of a measurement table: a CSV, a Parquet file
/// (read in record batches) or columns in memory ([`Source`]).
///
/// ```
/// use conicity::io::MeasurementReader;
/// let text = "time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,gyro_bogie_radps,accel_bogie_mps2\n\
///             0,0.1,0.2,0.001,0.05\n0.001,,0.2,0.001,0.05\n";
/// let mut r = MeasurementReader::from_reader(text.as_bytes(), "m.csv", false)?;
/// let first = r.next_row()?.unwrap();
/// assert_eq!(first.sensors, [0.1, 0.2, 0.001, 0.05]);
/// let second = r.next_row()?.unwrap();
/// assert!(second.sensors[0].is_nan()); // an empty field is a missing sample
/// assert_eq!(second.line, 3);
/// assert!(r.next_row()?.is_none());
/// # Ok::<(), conicity::error::ToolError>(())
/// ```
pub struct MeasurementReader<R: Read> {
    rows: Rows<R>,
    require_distance: bool,
    previous_time_s: Option<f64>,
}

impl MeasurementReader<File> {
    /// Opens `path` (CSV, or Parquet by its extension: [`TableFormat::of`]).
    /// The `distance_m` column is read when the file has it
    /// ([`MeasurementReader::has_distance`]); with `want_distance` an empty
    /// distance field is an error (a track geometry needs every distance).
    ///
    /// # Errors
    /// [`ToolError::Io`] if the file cannot be opened; [`ToolError::Input`]
    /// for an empty file or a missing column.
    ///
    /// [`TableFormat::of`]: super::TableFormat::of
    pub fn open(path: &Path, want_distance: bool) -> Result<Self> {
        Self::open_source(Source::File(path), want_distance)
    }

    /// Opens `source`: a file as [`MeasurementReader::open`], or columns in
    /// memory (a NaN sensor value is a missing sample).
    ///
    /// # Errors
    /// As [`MeasurementReader::open`].
    pub fn open_source(source: Source<'_>, want_distance: bool) -> Result<Self> {
        Self::checked(Rows::open(source, &SLOTS)?, want_distance)
    }
}

impl<R: Read> MeasurementReader<R> {
    /// Reads the header of a measurement CSV from `inner`; errors name
    /// `path`.
    ///
    /// # Errors
    /// As [`MeasurementReader::open`].
    pub fn from_reader(inner: R, path: impl Into<PathBuf>, want_distance: bool) -> Result<Self> {
        let path = path.into();
        Self::checked(Rows::csv(inner, &path, &SLOTS)?, want_distance)
    }

    fn checked(rows: Rows<R>, want_distance: bool) -> Result<Self> {
        if rows.is_empty() {
            return Err(ToolError::input(
                rows.path(),
                0,
                None,
                "the file is empty; expected a header row with the columns time_s, \
                 accel_wheelset1_mps2, accel_wheelset2_mps2, gyro_bogie_radps, accel_bogie_mps2",
            ));
        }
        for (slot, name) in REQUIRED_MEASUREMENT_COLUMNS.iter().enumerate() {
            if !rows.has(slot) {
                return Err(ToolError::input(
                    rows.path(),
                    1,
                    Some(name),
                    format!("the header has no column `{name}` (required)"),
                ));
            }
        }
        Ok(MeasurementReader {
            rows,
            require_distance: want_distance,
            previous_time_s: None,
        })
    }

    /// Whether rows carry the distance.
    pub fn has_distance(&self) -> bool {
        self.rows.has(DISTANCE_SLOT)
    }

    /// Whether rows carry the speed.
    pub fn has_speed(&self) -> bool {
        self.rows.has(SPEED_SLOT)
    }

    /// The file name used in errors.
    pub fn path(&self) -> &Path {
        self.rows.path()
    }

    /// The next data row, `None` at the end of the file.
    ///
    /// # Errors
    /// [`ToolError::Input`] naming the line and column: a row of the wrong
    /// length, a field that is not a number, a NaN or infinite value, an
    /// empty time or distance, a time that does not increase.
    pub fn next_row(&mut self) -> Result<Option<MeasurementRow>> {
        if !self.rows.next()? {
            return Ok(None);
        }
        let rows = &self.rows;
        let line = rows.line();
        let path = rows.path();
        let field = |slot: usize| -> Result<FieldValue> {
            rows.field(slot)
                .map_err(|m| ToolError::input(path, line as usize, Some(SLOTS[slot]), m))
        };
        let required = |slot: usize| -> Result<f64> {
            field(slot)?.number().ok_or_else(|| {
                ToolError::input(
                    path,
                    line as usize,
                    Some(SLOTS[slot]),
                    "empty; a number is required",
                )
            })
        };
        let time_s = required(0)?;
        if let Some(previous) = self.previous_time_s
            && time_s <= previous
        {
            return Err(ToolError::input(
                path,
                line as usize,
                Some("time_s"),
                format!("time {time_s} s does not increase (previous row: {previous} s)"),
            ));
        }
        let mut sensors = [f64::NAN; 4];
        for (k, s) in sensors.iter_mut().enumerate() {
            *s = field(k + 1)?.number().unwrap_or(f64::NAN);
        }
        let distance_m = match self.has_distance() {
            true if self.require_distance => Some(required(DISTANCE_SLOT)?),
            true => field(DISTANCE_SLOT)?.number(),
            false => None,
        };
        let speed_mps = field(SPEED_SLOT)?.number();
        if let Some(v) = speed_mps
            && v <= 0.0
        {
            return Err(ToolError::input(
                path,
                line as usize,
                Some(SPEED_COLUMN),
                format!("speed {v} m/s: must be positive (the model's creep terms go as 1/v)"),
            ));
        }
        self.previous_time_s = Some(time_s);
        Ok(Some(MeasurementRow {
            line,
            time_s,
            sensors,
            distance_m,
            speed_mps,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str =
        "time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,gyro_bogie_radps,accel_bogie_mps2";

    fn read_all(text: &str, want_distance: bool) -> Result<Vec<MeasurementRow>> {
        let mut r = MeasurementReader::from_reader(text.as_bytes(), "m.csv", want_distance)?;
        let mut rows = Vec::new();
        while let Some(row) = r.next_row()? {
            rows.push(row);
        }
        Ok(rows)
    }

    #[test]
    fn columns_in_any_order_and_others_ignored() {
        let text = "note,accel_bogie_mps2,gyro_bogie_radps,time_s,accel_wheelset2_mps2,accel_wheelset1_mps2\n\
                    x,4,3,0.5,2,1\n";
        let rows = read_all(text, false).unwrap();
        assert_eq!(rows[0].sensors, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(rows[0].time_s, 0.5);
    }

    #[test]
    fn bad_fields_name_line_and_column() {
        let text = format!("{HEADER}\n0,1,2,3,4\n0.001,1,abc,3,4\n");
        let e = read_all(&text, false).unwrap_err().to_string();
        assert_eq!(
            e,
            "m.csv:3: field `accel_wheelset2_mps2`: `abc` is not a number"
        );
        let text = format!("{HEADER}\n0,1,2,3,4\n0,1,2,3,4\n");
        let e = read_all(&text, false).unwrap_err().to_string();
        assert!(
            e.starts_with("m.csv:3: field `time_s`: time 0 s does not increase"),
            "{e}"
        );
        let text = format!("{HEADER}\n0,1,2,inf,4\n");
        let e = read_all(&text, false).unwrap_err().to_string();
        assert!(
            e.starts_with("m.csv:2: field `gyro_bogie_radps`: `inf` is not a finite"),
            "{e}"
        );
    }

    #[test]
    fn an_empty_distance_is_an_error_only_when_wanted() {
        let text = format!("{HEADER},distance_m\n0,1,2,3,4,\n0.001,1,2,3,4,0.07\n");
        let rows = read_all(&text, false).unwrap();
        assert_eq!(rows[0].distance_m, None);
        assert_eq!(rows[1].distance_m, Some(0.07));
        let e = read_all(&text, true).unwrap_err().to_string();
        assert_eq!(
            e,
            "m.csv:2: field `distance_m`: empty; a number is required"
        );
    }

    #[test]
    fn speed_is_read_when_present_and_must_be_positive() {
        let text = format!("{HEADER},speed_mps\n0,1,2,3,4,69.4\n0.001,1,2,3,4,\n");
        let rows = read_all(&text, false).unwrap();
        assert_eq!(rows[0].speed_mps, Some(69.4));
        assert_eq!(rows[1].speed_mps, None);
        assert_eq!(
            read_all(&format!("{HEADER}\n0,1,2,3,4\n"), false).unwrap()[0].speed_mps,
            None
        );
        for bad in ["0", "-3"] {
            let text = format!("{HEADER},speed_mps\n0,1,2,3,4,69\n0.001,1,2,3,4,{bad}\n");
            let e = read_all(&text, false).unwrap_err().to_string();
            assert!(
                e.starts_with("m.csv:3: field `speed_mps`: speed")
                    && e.contains("must be positive"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_quoted_field_with_line_breaks_gives_a_one_line_error() {
        // The input of the first `measurement_csv` fuzz crash: the stray
        // quote opens a field that runs over three lines; the message used
        // to quote it whole, line breaks and control characters included.
        let text = format!(
            "{HEADER}\n0,0.1,-0.2,0.0,\",01,0.05\n0.001,0.12,-0.19,0.0011,0.049\n\
             0.002,,,,\n0.\u{1}d4,1e-3,-2.5E-1,0,0\n"
        );
        let e = read_all(&text, false).unwrap_err().to_string();
        assert_eq!(
            e,
            "m.csv:2: field `accel_bogie_mps2`: \
             `,01,0.05\\n0.001,0.12,-0.19,0.0011,0.049\\n0…` is not a number"
        );
    }

    #[test]
    fn short_row_names_its_line() {
        let text = format!("{HEADER}\n0,1,2,3,4\n0.001,1,2\n");
        let e = read_all(&text, false).unwrap_err().to_string();
        assert_eq!(e, "m.csv:3: 3 fields, but the header has 5");
    }
}
