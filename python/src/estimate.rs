//! `estimate`: the conicity estimator of `conicity estimate` on files or on
//! named columns (`conicity::estimation::estimate_table`), with the
//! GIL released while it runs.

use std::path::{Path, PathBuf};

use conicity::config::EstimateConfig;
use conicity::estimation::{EstimateSummary, Source, estimate_table};
use conicity::io::ColumnTable;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::{mapping_to_toml, to_json};
use crate::errors::{IntoPyResult, input_error};

/// The source name of a configuration given as a dict, in error messages.
pub const CONFIG_DICT_NAME: &str = "<config dict>";

/// A table argument: a file, or columns named `name` in error messages.
enum Input {
    File(PathBuf),
    Table(ColumnTable, &'static str),
}

impl Input {
    fn source(&self) -> Source<'_> {
        match self {
            Input::File(path) => Source::File(path),
            Input::Table(table, name) => Source::Table { table, name },
        }
    }
}

/// A path (`str`) or a list of `(name, float64 array)` pairs from
/// `conicity/__init__.py`.
fn input(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &'static str) -> PyResult<Input> {
    if let Ok(path) = obj.extract::<PathBuf>() {
        return Ok(Input::File(path));
    }
    let mut table = ColumnTable::new();
    for item in obj.try_iter()? {
        let (column, values): (String, PyReadonlyArray1<'_, f64>) = item?.extract()?;
        let values = values
            .as_slice()
            .map_err(|e| input_error(py, format!("{name}: field `{column}`: {e}")))?
            .to_vec();
        table.push(&column, values).or_raise(py)?;
    }
    Ok(Input::Table(table, name))
}

fn config(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<EstimateConfig>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(path) = obj.extract::<PathBuf>() {
        return py
            .detach(|| EstimateConfig::from_file(&path))
            .or_raise(py)
            .map(Some);
    }
    let text = mapping_to_toml(py, obj, "config")?;
    py.detach(|| EstimateConfig::from_toml_str(&text, Path::new(CONFIG_DICT_NAME)))
        .or_raise(py)
        .map(Some)
}

/// What the run did, as a dict (the fields of [`EstimateSummary`]).
fn summary_to_py<'py>(py: Python<'py>, s: &EstimateSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rows", s.rows)?;
    d.set_item("steps", s.steps)?;
    d.set_item("gap_steps", s.gap_steps)?;
    d.set_item("sample_period_s", s.sample_period_s)?;
    d.set_item("conicity", PyArray1::from_slice(py, &s.conicity))?;
    d.set_item("diverging_steps", s.diverging_steps)?;
    d.set_item("contact", s.contact.name())?;
    d.set_item(
        "notes",
        PyList::new(py, s.notes.iter().map(|n| n.as_deref()))?,
    )?;
    d.set_item("record_offset_m", s.record_offset_m)?;
    Ok(d)
}

/// Runs the estimator: returns `(columns, summary, summary_json,
/// messages)` with `columns` a list of `(name, float64 array)` in the
/// estimates CSV's order and `messages` the lines the command prints on
/// stderr before its summary (the track record's offset, speed warnings),
/// which `conicity/__init__.py` issues as warnings.
#[pyfunction]
#[pyo3(signature = (measurements, track_geometry=None, config=None))]
pub fn estimate<'py>(
    py: Python<'py>,
    measurements: &Bound<'py, PyAny>,
    track_geometry: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    // The configuration is read first, as the command does.
    let config = self::config(py, config)?;
    let measurements = input(py, measurements, "<measurements>")?;
    let track_geometry = match track_geometry.filter(|o| !o.is_none()) {
        Some(obj) => Some(input(py, obj, "<track_geometry>")?),
        None => None,
    };
    let result = py
        .detach(move || {
            estimate_table(
                measurements.source(),
                track_geometry.as_ref().map(Input::source),
                config.as_ref(),
            )
        })
        .or_raise(py)?;
    let columns = PyList::empty(py);
    for (name, values) in result.estimates.into_columns() {
        columns.append((name, PyArray1::from_vec(py, values)))?;
    }
    let summary = summary_to_py(py, &result.summary)?;
    let summary_json = match &result.summary_json {
        Some(s) => to_json(py, s)?.into_pyobject(py)?.into_any(),
        None => py.None().into_bound(py),
    };
    let messages = PyList::new(py, &result.messages)?;
    PyTuple::new(
        py,
        [
            columns.into_any(),
            summary.into_any(),
            summary_json,
            messages.into_any(),
        ],
    )
}
