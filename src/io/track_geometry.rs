//! The track-geometry table (DESIGN.md §8; CSV, Parquet or in memory): what a recording car delivers and
//! `simulate` writes as `track_geometry_recorded.csv`. Columns
//! `distance_m, alignment_m` (m), optionally `curvature_per_m, cant_rad`
//! (not used by the estimator, which estimates both); other columns are
//! ignored. Distance strictly increasing, every value finite.

use std::path::Path;

use super::rows::{Rows, Source};
use crate::error::{Result, ToolError};

/// The columns the estimator needs from a track-geometry CSV.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackGeometryTable {
    /// Distance along the track (m), strictly increasing.
    pub distance_m: Vec<f64>,
    /// Lateral alignment (m).
    pub alignment_m: Vec<f64>,
}

/// Reads a track-geometry file: CSV, or Parquet by its extension
/// ([`super::TableFormat::of`]).
///
/// # Errors
/// [`ToolError::Io`] if it cannot be read; [`ToolError::Input`] naming the
/// line and column for an empty file, a missing column, a field that is not
/// a finite number, a distance that does not increase, fewer than two rows.
pub fn read_track_geometry(path: &Path) -> Result<TrackGeometryTable> {
    read_track_geometry_source(Source::File(path))
}

/// Reads a track geometry from a file or from columns in memory.
///
/// # Errors
/// As [`read_track_geometry`].
pub fn read_track_geometry_source(source: Source<'_>) -> Result<TrackGeometryTable> {
    collect(Rows::open(source, &COLUMNS)?)
}

/// Reads a track-geometry CSV from `inner`; errors name `path`.
///
/// # Errors
/// As [`read_track_geometry`].
///
/// ```
/// let text = "distance_m,alignment_m\n0,0.001\n0.25,-0.002\n";
/// let t = conicity::io::parse_track_geometry(text.as_bytes(), "tg.csv".as_ref())?;
/// assert_eq!(t.alignment_m, [0.001, -0.002]);
/// # Ok::<(), conicity::error::ToolError>(())
/// ```
pub fn parse_track_geometry(inner: impl std::io::Read, path: &Path) -> Result<TrackGeometryTable> {
    collect(Rows::csv(inner, path, &COLUMNS)?)
}

/// The columns read.
const COLUMNS: [&str; 2] = ["distance_m", "alignment_m"];

fn collect<R: std::io::Read>(mut rows: Rows<R>) -> Result<TrackGeometryTable> {
    let path = rows.path().to_owned();
    if rows.is_empty() {
        return Err(ToolError::input(
            &path,
            0,
            None,
            "the file is empty; expected a header row with the columns distance_m, alignment_m",
        ));
    }
    for (slot, name) in COLUMNS.iter().enumerate() {
        if !rows.has(slot) {
            return Err(ToolError::input(
                &path,
                1,
                Some(name),
                format!("the header has no column `{name}` (required)"),
            ));
        }
    }
    let mut table = TrackGeometryTable::default();
    let mut last_line = 1;
    while rows.next()? {
        let line = rows.line() as usize;
        last_line = line;
        let get = |slot: usize| -> Result<f64> {
            let name = COLUMNS[slot];
            rows.field(slot)
                .map_err(|m| ToolError::input(&path, line, Some(name), m))?
                .number()
                .ok_or_else(|| {
                    ToolError::input(&path, line, Some(name), "empty; a number is required")
                })
        };
        let s = get(0)?;
        let a = get(1)?;
        if let Some(&prev) = table.distance_m.last()
            && s <= prev
        {
            return Err(ToolError::input(
                &path,
                line,
                Some("distance_m"),
                format!("distance {s} m does not increase (previous row: {prev} m)"),
            ));
        }
        table.distance_m.push(s);
        table.alignment_m.push(a);
    }
    if table.distance_m.len() < 2 {
        return Err(ToolError::input(
            &path,
            last_line,
            None,
            format!(
                "{} data rows; a track geometry needs at least two",
                table.distance_m.len()
            ),
        ));
    }
    Ok(table)
}
