//! The fleet's trend table: one row per recording and wheelset, what a
//! railway watches as its wheels wear. Written as `trend.csv` and
//! `trend.parquet` (the same rows and values), and drawn per vehicle.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;

use super::manifest::days_from_iso_date;
use crate::error::{Result, ToolError};
use crate::io::{AtomicFile, fmt_f64};
use crate::plot::{LegendPosition, LineChart, Series};

/// The trend table's columns.
pub const TREND_COLUMNS: [&str; 11] = [
    "vehicle",
    "bogie",
    "date",
    "recording",
    "wheelset",
    "conicity",
    "conicity_std",
    "np_per_mm",
    "converged_s",
    "nis_flagged_fraction",
    "error",
];

/// One recording's result for one wheelset.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrendRow {
    /// Vehicle name (manifest).
    pub vehicle: String,
    /// Bogie name (manifest).
    pub bogie: String,
    /// ISO date (manifest).
    pub date: String,
    /// The recording as written in the manifest.
    pub recording: String,
    /// 1 leading, 2 trailing.
    pub wheelset: u8,
    /// The final estimate: EN 15302 tanγe(3 mm) with profile contact (the
    /// default with a track geometry), λ with linear contact; `None` when
    /// the recording failed or the value is not determined.
    pub conicity: Option<f64>,
    /// Its standard deviation.
    pub conicity_std: Option<f64>,
    /// EN 15302 Np (1/mm) with profile contact.
    pub np_per_mm: Option<f64>,
    /// Time from the recording's start after which the conicity stayed
    /// within 5 % of its final value (s).
    pub converged_s: Option<f64>,
    /// Fraction of filter steps the windowed NIS test flagged as diverging.
    pub nis_flagged_fraction: Option<f64>,
    /// Why the recording failed; empty when it did not.
    pub error: String,
}

/// Writes `rows` as a CSV (`.csv`) or Parquet (`.parquet`) trend table,
/// under a temporary name until complete.
///
/// # Errors
/// [`ToolError::Io`] naming the file.
pub fn write_trend(path: &Path, rows: &[TrendRow]) -> Result<()> {
    match crate::io::TableFormat::of(path) {
        crate::io::TableFormat::Csv => write_csv(path, rows),
        crate::io::TableFormat::Parquet => write_parquet(path, rows),
    }
}

fn write_csv(path: &Path, rows: &[TrendRow]) -> Result<()> {
    let out = AtomicFile::create(path)?;
    let mut w = csv::Writer::from_writer(out);
    let io = |e: csv::Error| ToolError::io(path, std::io::Error::other(e.to_string()));
    w.write_record(TREND_COLUMNS).map_err(io)?;
    let number = |v: Option<f64>| {
        let mut s = String::new();
        if let Some(v) = v {
            fmt_f64(&mut s, v);
        }
        s
    };
    for r in rows {
        w.write_record([
            r.vehicle.clone(),
            r.bogie.clone(),
            r.date.clone(),
            r.recording.clone(),
            r.wheelset.to_string(),
            number(r.conicity),
            number(r.conicity_std),
            number(r.np_per_mm),
            number(r.converged_s),
            number(r.nis_flagged_fraction),
            r.error.clone(),
        ])
        .map_err(io)?;
    }
    let out = w
        .into_inner()
        .map_err(|e| ToolError::io(path, std::io::Error::other(e.to_string())))?;
    out.commit().map(|_| ())
}

fn write_parquet(path: &Path, rows: &[TrendRow]) -> Result<()> {
    let text = |f: &dyn Fn(&TrendRow) -> &str| -> ArrayRef {
        Arc::new(rows.iter().map(|r| Some(f(r))).collect::<StringArray>())
    };
    let number = |f: &dyn Fn(&TrendRow) -> Option<f64>| -> ArrayRef {
        Arc::new(rows.iter().map(f).collect::<Float64Array>())
    };
    let fields: Vec<Field> = TREND_COLUMNS
        .iter()
        .map(|&n| {
            let t = match n {
                "vehicle" | "bogie" | "date" | "recording" | "error" => DataType::Utf8,
                "wheelset" => DataType::Int64,
                _ => DataType::Float64,
            };
            let nullable = !matches!(t, DataType::Utf8 | DataType::Int64);
            Field::new(n, t, nullable)
        })
        .collect();
    let schema = Arc::new(Schema::new(fields));
    let columns = vec![
        text(&|r| &r.vehicle),
        text(&|r| &r.bogie),
        text(&|r| &r.date),
        text(&|r| &r.recording),
        Arc::new(Int64Array::from_iter_values(
            rows.iter().map(|r| i64::from(r.wheelset)),
        )) as ArrayRef,
        number(&|r| r.conicity),
        number(&|r| r.conicity_std),
        number(&|r| r.np_per_mm),
        number(&|r| r.converged_s),
        number(&|r| r.nis_flagged_fraction),
        text(&|r| &r.error),
    ];
    let err = |e: &dyn std::fmt::Display| {
        ToolError::io(path, std::io::Error::other(format!("writing Parquet: {e}")))
    };
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| err(&e))?;
    let mut w =
        ArrowWriter::try_new(AtomicFile::create(path)?, schema, None).map_err(|e| err(&e))?;
    w.write(&batch).map_err(|e| err(&e))?;
    w.into_inner().map_err(|e| err(&e))?.commit().map(|_| ())
}

/// A file-name-safe version of `name` (letters, digits, `-`, `_`, `.`
/// kept; anything else `_`).
pub fn safe_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Draws one figure per vehicle into `dir` (`trend_<vehicle>.png` and
/// `.svg`): each bogie's and wheelset's conicity against the days since
/// the fleet's first date, with ±2σ bars. Returns the PNG paths.
///
/// # Errors
/// [`ToolError::Io`] if a figure cannot be written.
pub fn draw_trends(dir: &Path, rows: &[TrendRow]) -> Result<Vec<PathBuf>> {
    let day = |r: &TrendRow| days_from_iso_date(&r.date).ok();
    let Some(first) = rows.iter().filter_map(day).min() else {
        return Ok(Vec::new());
    };
    let first_date = rows
        .iter()
        .find(|r| day(r) == Some(first))
        .map_or_else(String::new, |r| r.date.clone());
    let mut vehicles: Vec<&str> = rows.iter().map(|r| r.vehicle.as_str()).collect();
    vehicles.sort_unstable();
    vehicles.dedup();
    let mut written = Vec::new();
    for vehicle in vehicles {
        let mut keys: Vec<(&str, u8)> = rows
            .iter()
            .filter(|r| r.vehicle == vehicle)
            .map(|r| (r.bogie.as_str(), r.wheelset))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        let mut chart = LineChart::new(
            format!("Vehicle {vehicle}: equivalent conicity per wheelset"),
            format!("days since {first_date}"),
            "conicity (tanγe at 3 mm, or λ)",
        )
        .with_legend(LegendPosition::UpperLeft);
        for (k, (bogie, wheelset)) in keys.iter().enumerate() {
            let mine: Vec<&TrendRow> = rows
                .iter()
                .filter(|r| r.vehicle == vehicle && r.bogie == *bogie && r.wheelset == *wheelset)
                .collect();
            let points: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| Some(((day(r)? - first) as f64, r.conicity?)))
                .collect();
            let bars: Vec<((f64, f64), (f64, f64))> = mine
                .iter()
                .filter_map(|r| {
                    let x = (day(r)? - first) as f64;
                    let (c, s) = (r.conicity?, r.conicity_std?);
                    Some(((x, c - 2.0 * s), (x, c + 2.0 * s)))
                })
                .collect();
            let which = if *wheelset == 1 {
                "leading"
            } else {
                "trailing"
            };
            chart = chart
                .with_series(
                    Series::markers(format!("bogie {bogie}, {which}"), points).with_colour(k),
                )
                .with_series(Series::segments("", bars).with_colour(k));
        }
        let [png, _svg] = chart.write(&dir.join(format!("trend_{}", safe_name(vehicle))))?;
        written.push(png);
    }
    Ok(written)
}
