//! A CSV reader's error as the tool reports it, shared by every CSV reader
//! of the tool (measurements, row sources, whole tables, the fleet
//! manifest).

use std::path::Path;

use crate::error::ToolError;

/// A CSV reader error as a one-line [`ToolError`] naming the line.
pub(crate) fn csv_error(path: &Path, e: csv::Error) -> ToolError {
    let line = e.position().map_or(0, |p| p.line() as usize);
    match e.into_kind() {
        csv::ErrorKind::Io(source) => ToolError::io(path, source),
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => ToolError::input(
            path,
            line,
            None,
            format!("{len} fields, but the header has {expected_len}"),
        ),
        csv::ErrorKind::Utf8 { err, .. } => ToolError::input(
            path,
            line,
            Some(&format!("column {}", err.field() + 1)),
            "not valid UTF-8 text",
        ),
        other => ToolError::input(path, line, None, format!("{other:?}")),
    }
}
