//! The fleet manifest: which recordings make up a fleet, and whose they are.
//!
//! A CSV or Parquet table (by the extension) with the columns `recording,
//! track_geometry, vehicle, bogie, date, config`, one row per recording;
//! other columns are ignored. `recording` (required), `track_geometry` and
//! `config` (may be empty) are paths relative to the manifest's folder;
//! `vehicle` and `bogie` are names (non-empty); `date` is an ISO date,
//! `YYYY-MM-DD`. A recording may be listed once.

use std::path::{Path, PathBuf};

use arrow_array::Array;
use arrow_array::cast::AsArray;
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::error::{Result, ToolError};
use crate::io::TableFormat;

/// The manifest's columns, in the order of the trend table's identifiers.
pub const MANIFEST_COLUMNS: [&str; 6] = [
    "recording",
    "track_geometry",
    "vehicle",
    "bogie",
    "date",
    "config",
];

/// One recording of the fleet.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ManifestRow {
    /// The manifest line (CSV line; Parquet rows as the CSV line they would
    /// be on).
    pub line: usize,
    /// The recording as written in the manifest.
    pub recording: String,
    /// The track geometry as written (empty: none).
    pub track_geometry: String,
    /// Vehicle name.
    pub vehicle: String,
    /// Bogie name.
    pub bogie: String,
    /// ISO date `YYYY-MM-DD`.
    pub date: String,
    /// The estimator configuration as written (empty: the defaults).
    pub config: String,
}

impl ManifestRow {
    /// The recording's path, relative to the manifest folder `base`.
    pub fn recording_path(&self, base: &Path) -> PathBuf {
        base.join(&self.recording)
    }

    /// The track geometry's path, if any.
    pub fn track_geometry_path(&self, base: &Path) -> Option<PathBuf> {
        (!self.track_geometry.is_empty()).then(|| base.join(&self.track_geometry))
    }

    /// The configuration's path, if any.
    pub fn config_path(&self, base: &Path) -> Option<PathBuf> {
        (!self.config.is_empty()).then(|| base.join(&self.config))
    }
}

/// Days since 1970-01-01 of an ISO date `YYYY-MM-DD` (proleptic
/// Gregorian; [`crate::fleet_spec::Date`], which the simulated fleet's
/// dates use too).
///
/// # Errors
/// A message for text that is not such a date (month 1–12, a day that
/// exists in that month, a four-digit year from 1000).
///
/// ```
/// use conicity::fleet::days_from_iso_date;
/// assert_eq!(days_from_iso_date("1970-01-01"), Ok(0));
/// assert_eq!(days_from_iso_date("2000-03-01"), Ok(11017));
/// assert!(days_from_iso_date("2026-02-29").is_err()); // not a leap year
/// assert!(days_from_iso_date("2026-1-5").is_err());
/// ```
pub fn days_from_iso_date(text: &str) -> std::result::Result<i64, String> {
    crate::fleet_spec::Date::parse(text)
        .map(crate::fleet_spec::Date::days_since_epoch)
        .map_err(|_| format!("`{text}` is not a date YYYY-MM-DD"))
}

/// Reads and checks a manifest.
///
/// # Errors
/// [`ToolError::Io`] if it cannot be read; [`ToolError::Input`] naming the
/// line and column for a missing column, an empty recording, vehicle or
/// bogie, a date that is not `YYYY-MM-DD`, a recording listed twice, or
/// no rows.
pub fn read_manifest(path: &Path) -> Result<Vec<ManifestRow>> {
    let raw = match TableFormat::of(path) {
        TableFormat::Csv => read_csv(path)?,
        TableFormat::Parquet => read_parquet(path)?,
    };
    let mut rows: Vec<ManifestRow> = Vec::with_capacity(raw.len());
    for (line, f) in raw {
        let [recording, track_geometry, vehicle, bogie, date, config] = f;
        let row = ManifestRow {
            line,
            recording,
            track_geometry,
            vehicle,
            bogie,
            date,
            config,
        };
        for (name, value) in [
            ("recording", &row.recording),
            ("vehicle", &row.vehicle),
            ("bogie", &row.bogie),
        ] {
            if value.is_empty() {
                return Err(ToolError::input(
                    path,
                    line,
                    Some(name),
                    "empty; a value is required",
                ));
            }
        }
        days_from_iso_date(&row.date).map_err(|m| ToolError::input(path, line, Some("date"), m))?;
        if let Some(first) = rows.iter().find(|r| r.recording == row.recording) {
            return Err(ToolError::input(
                path,
                line,
                Some("recording"),
                format!(
                    "`{}` is listed already (line {})",
                    row.recording, first.line
                ),
            ));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(ToolError::input(
            path,
            1,
            None,
            "no recordings after the header",
        ));
    }
    Ok(rows)
}

type RawRow = (usize, [String; 6]);

fn missing(path: &Path, name: &str) -> ToolError {
    ToolError::input(
        path,
        1,
        Some(name),
        format!("the header has no column `{name}` (required)"),
    )
}

fn read_csv(path: &Path) -> Result<Vec<RawRow>> {
    let file = std::fs::File::open(path).map_err(|e| ToolError::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let headers = reader
        .headers()
        .map_err(|e| crate::io::csv_error(path, e))?
        .clone();
    let mut index = [0; 6];
    for (slot, name) in index.iter_mut().zip(MANIFEST_COLUMNS) {
        *slot = headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| missing(path, name))?;
    }
    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    while reader
        .read_record(&mut record)
        .map_err(|e| crate::io::csv_error(path, e))?
    {
        let line = record.position().map_or(0, |p| p.line() as usize);
        rows.push((line, index.map(|c| record.get(c).unwrap_or("").to_owned())));
    }
    Ok(rows)
}

fn read_parquet(path: &Path) -> Result<Vec<RawRow>> {
    let file = std::fs::File::open(path).map_err(|e| ToolError::io(path, e))?;
    let parquet_error = |e: &dyn std::fmt::Display| {
        ToolError::input(path, 0, None, format!("not a readable Parquet file: {e}"))
    };
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_error(&e))?;
    let schema = builder.schema().clone();
    for name in MANIFEST_COLUMNS {
        let field = schema
            .field_with_name(name)
            .map_err(|_| missing(path, name))?;
        if !matches!(field.data_type(), DataType::Utf8 | DataType::LargeUtf8) {
            return Err(ToolError::input(
                path,
                1,
                Some(name),
                format!(
                    "the column's type is {}; text is required",
                    field.data_type()
                ),
            ));
        }
    }
    let reader = builder.build().map_err(|e| parquet_error(&e))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| parquet_error(&e))?;
        let columns: Vec<_> = MANIFEST_COLUMNS
            .iter()
            .map(|n| batch.column_by_name(n).cloned())
            .collect();
        for i in 0..batch.num_rows() {
            let text = |k: usize| -> String {
                let Some(c) = &columns[k] else {
                    return String::new();
                };
                if c.is_null(i) {
                    return String::new();
                }
                match c.data_type() {
                    DataType::LargeUtf8 => c.as_string::<i64>().value(i).trim().to_owned(),
                    _ => c.as_string::<i32>().value(i).trim().to_owned(),
                }
            };
            rows.push((rows.len() + 2, [0, 1, 2, 3, 4, 5].map(text)));
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(text: &str) -> Result<Vec<ManifestRow>> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        std::fs::write(&path, text).unwrap();
        read_manifest(&path).map_err(|e| {
            ToolError::input(
                "m.csv",
                0,
                None,
                e.to_string().replace(&path.display().to_string(), "m.csv"),
            )
        })
    }

    const HEADER: &str = "recording,track_geometry,vehicle,bogie,date,config\n";

    #[test]
    fn days_agree_with_known_dates() {
        // Independent anchors: the Unix epoch, 2000-01-01 (10957 days),
        // and the length of a leap and a common year.
        assert_eq!(days_from_iso_date("2000-01-01"), Ok(10_957));
        let d = |s| days_from_iso_date(s).unwrap();
        assert_eq!(d("2025-01-01") - d("2024-01-01"), 366);
        assert_eq!(d("2026-01-01") - d("2025-01-01"), 365);
        assert_eq!(d("2024-03-01") - d("2024-02-28"), 2);
        assert_eq!(d("1969-12-31"), -1);
        for bad in [
            "2026-13-01",
            "2026-00-10",
            "2026-04-31",
            "20260101",
            "2026-01-0x",
        ] {
            assert!(days_from_iso_date(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn rows_are_read_and_bad_rows_located() {
        let rows = manifest(&format!(
            "{HEADER}r1.csv,,v1,b1,2026-01-05,\nr2.csv,tg.csv,v1,b1,2026-01-12,c.toml\n"
        ))
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].line, 3);
        assert_eq!(
            rows[1].track_geometry_path(Path::new("/f")),
            Some(PathBuf::from("/f/tg.csv"))
        );
        assert_eq!(rows[0].config_path(Path::new("/f")), None);
        let e = |t: &str| manifest(&format!("{HEADER}{t}")).unwrap_err().to_string();
        assert!(
            e("r1.csv,,v1,b1,2026-02-30,\n")
                .contains("m.csv:2: field `date`: `2026-02-30` is not a date")
        );
        assert!(e(",,v1,b1,2026-01-05,\n").contains("m.csv:2: field `recording`: empty"));
        assert!(
            e("r1.csv,,v1,b1,2026-01-05,\nr1.csv,,v2,b1,2026-01-05,\n")
                .contains("m.csv:3: field `recording`: `r1.csv` is listed already (line 2)")
        );
        assert!(e("").contains("no recordings"));
        let m = manifest("recording,vehicle,bogie,date,config\nr,v,b,2026-01-01,\n")
            .unwrap_err()
            .to_string();
        assert!(m.contains("no column `track_geometry`"), "{m}");
    }
}
