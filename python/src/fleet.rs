//! The fleet's per-recording function for a distributed engine (Dask, Ray,
//! Spark; docs/fleet.md, "Beyond one machine"): `read_manifest` and
//! `estimate_recording`, the very function `conicity fleet` maps over the
//! manifest (`conicity::fleet::estimate_recording`), with the GIL released.

use std::path::PathBuf;

pub use conicity::fleet::{MANIFEST_COLUMNS, TREND_COLUMNS};
use conicity::fleet::{ManifestRow, TrendRow, days_from_iso_date};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyList, PyString};

use crate::errors::{IntoPyResult, computation_error, input_error};

/// The stack of the thread a recording is estimated on: that of `conicity
/// fleet`'s workers.
const STACK_BYTES: usize = 16 << 20;

/// A manifest row as a dict: the manifest's columns in order, then `line`.
fn row_to_py<'py>(py: Python<'py>, row: &ManifestRow) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in MANIFEST_COLUMNS.iter().zip(fields(row)) {
        d.set_item(*name, value)?;
    }
    d.set_item("line", row.line)?;
    Ok(d)
}

/// The row's fields in [`MANIFEST_COLUMNS`] order.
fn fields(row: &ManifestRow) -> [&str; 6] {
    [
        &row.recording,
        &row.track_geometry,
        &row.vehicle,
        &row.bogie,
        &row.date,
        &row.config,
    ]
}

/// Reads and checks a manifest (`conicity::fleet::read_manifest`): a list
/// of dicts, one per recording, in the manifest's order.
#[pyfunction]
pub fn read_manifest<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyList>> {
    let rows = py
        .detach(|| conicity::fleet::read_manifest(&path))
        .or_raise(py)?;
    let list = PyList::empty(py);
    for row in &rows {
        list.append(row_to_py(py, row)?)?;
    }
    Ok(list)
}

/// The text of the key `name` of the row dict: a `str`; `None` is empty
/// for the columns that may be empty (`track_geometry`, `config`: what an
/// engine's CSV reader makes of an empty field).
fn text(py: Python<'_>, row: &Bound<'_, PyDict>, name: &str) -> PyResult<String> {
    let Some(value) = row.get_item(name)? else {
        return Err(input_error(
            py,
            format!("row: missing key `{name}` (a manifest row has the keys {MANIFEST_COLUMNS:?})"),
        ));
    };
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(s.extract::<String>()?.trim().to_owned());
    }
    if value.is_none() && matches!(name, "track_geometry" | "config") {
        return Ok(String::new());
    }
    Err(input_error(
        py,
        format!(
            "row: key `{name}`: expected a str, got {}",
            value.get_type().name()?
        ),
    ))
}

/// A row dict (the keys of [`MANIFEST_COLUMNS`], optionally `line`) as a
/// [`ManifestRow`], checked as `read_manifest` checks a manifest's row.
fn row_from_py(py: Python<'_>, row: &Bound<'_, PyAny>) -> PyResult<ManifestRow> {
    let Ok(row) = row.cast::<PyDict>() else {
        return Err(input_error(
            py,
            format!(
                "row: expected a dict (a row of read_manifest), got {}",
                row.get_type().name()?
            ),
        ));
    };
    let line = match row.get_item("line")? {
        None => 0,
        Some(v) if v.is_none() => 0,
        Some(v) if v.is_instance_of::<PyInt>() && !v.is_instance_of::<PyBool>() => v
            .extract::<usize>()
            .map_err(|_| input_error(py, format!("row: key `line`: not a line number: {v}")))?,
        Some(v) => {
            return Err(input_error(
                py,
                format!(
                    "row: key `line`: expected an int, got {}",
                    v.get_type().name()?
                ),
            ));
        }
    };
    let [recording, track_geometry, vehicle, bogie, date, config] =
        MANIFEST_COLUMNS.map(|name| text(py, row, name));
    let row = ManifestRow {
        line,
        recording: recording?,
        track_geometry: track_geometry?,
        vehicle: vehicle?,
        bogie: bogie?,
        date: date?,
        config: config?,
    };
    for (name, value) in [
        ("recording", &row.recording),
        ("vehicle", &row.vehicle),
        ("bogie", &row.bogie),
    ] {
        if value.is_empty() {
            return Err(input_error(
                py,
                format!("row: key `{name}`: empty; a value is required"),
            ));
        }
    }
    days_from_iso_date(&row.date).map_err(|m| input_error(py, format!("row: key `date`: {m}")))?;
    Ok(row)
}

/// A trend row as a dict with the keys of [`TREND_COLUMNS`] in order
/// (`None` for an empty value, `error` included).
fn trend_to_py<'py>(py: Python<'py>, t: &TrendRow) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for name in TREND_COLUMNS {
        match name {
            "vehicle" => d.set_item(name, &t.vehicle)?,
            "bogie" => d.set_item(name, &t.bogie)?,
            "date" => d.set_item(name, &t.date)?,
            "recording" => d.set_item(name, &t.recording)?,
            "wheelset" => d.set_item(name, t.wheelset)?,
            "conicity" => d.set_item(name, t.conicity)?,
            "conicity_std" => d.set_item(name, t.conicity_std)?,
            "np_per_mm" => d.set_item(name, t.np_per_mm)?,
            "converged_s" => d.set_item(name, t.converged_s)?,
            "nis_flagged_fraction" => d.set_item(name, t.nis_flagged_fraction)?,
            "error" => d.set_item(name, (!t.error.is_empty()).then_some(&t.error))?,
            other => {
                return Err(input_error(
                    py,
                    format!("trend column `{other}` is not known to the bindings"),
                ));
            }
        }
    }
    Ok(d)
}

/// One recording's two trend rows (`conicity::fleet::estimate_recording`,
/// what `conicity fleet` computes for it), its paths relative to `base`.
#[pyfunction]
pub fn estimate_recording<'py>(
    py: Python<'py>,
    row: &Bound<'py, PyAny>,
    base: PathBuf,
) -> PyResult<Bound<'py, PyList>> {
    let row = row_from_py(py, row)?;
    // On a thread of its own with the stack `conicity fleet` gives its
    // workers (the estimator's fixed-size filters are large), whatever
    // thread of whichever engine calls.
    let trend = py
        .detach(|| {
            std::thread::scope(|scope| {
                std::thread::Builder::new()
                    .name("conicity-recording".into())
                    .stack_size(STACK_BYTES)
                    .spawn_scoped(scope, || conicity::fleet::estimate_recording(&row, &base))
                    .map_err(|e| format!("cannot start the estimator's thread: {e}"))?
                    .join()
                    .map_err(|_| "the estimator's thread panicked".to_owned())
            })
        })
        .map_err(|m| computation_error(py, format!("{}: {m}", row.recording)))?;
    let list = PyList::empty(py);
    for t in &trend {
        list.append(trend_to_py(py, t)?)?;
    }
    Ok(list)
}
