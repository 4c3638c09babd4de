//! Conversions between Python objects and the tool's data: the JSON
//! documents of `--json` as text, Python dicts as TOML text, named columns
//! as dicts of numpy arrays.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::errors::input_error;

/// A serialisable value (a `--json` document) as JSON text, which
/// `conicity/__init__.py` parses (`json.loads` keeps the document's key
/// order) and turns lists into numpy arrays.
pub fn to_json(py: Python<'_>, value: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(value)
        .map_err(|e| input_error(py, format!("cannot represent the result: {e}")))
}

/// A Python mapping (str keys; values bool, int, float, str, os.PathLike,
/// lists, tuples and nested mappings) as TOML text, for the parsers of
/// scenario and configuration files. `what` names the argument in errors.
pub fn mapping_to_toml(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    let toml::Value::Table(table) = to_toml(py, obj, what, "")? else {
        return Err(input_error(
            py,
            format!("{what}: expected a file path or a mapping"),
        ));
    };
    toml::to_string(&table).map_err(|e| {
        input_error(
            py,
            format!(
                "{what}: cannot be written as TOML: {}",
                e.to_string().trim()
            ),
        )
    })
}

fn to_toml(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str, key: &str) -> PyResult<toml::Value> {
    let at = if key.is_empty() {
        what.to_owned()
    } else {
        format!("{what}: key `{key}`")
    };
    // bool before int: True is an int in Python.
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<i64>().map(toml::Value::Integer).map_err(|_| {
            input_error(
                py,
                format!("{at}: the integer {obj} does not fit in 64 bits"),
            )
        });
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    let os = py.import("os")?;
    if obj.is_instance(&os.getattr("PathLike")?)? {
        let path: std::path::PathBuf = obj.extract()?;
        return Ok(toml::Value::String(path.display().to_string()));
    }
    let abc = py.import("collections.abc")?;
    if obj.is_instance(&abc.getattr("Mapping")?)? {
        let mut table = toml::Table::new();
        for item in obj.call_method0("items")?.try_iter()? {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
            let Ok(k) = k.extract::<String>() else {
                return Err(input_error(
                    py,
                    format!("{at}: keys must be strings, got {}", k.repr()?),
                ));
            };
            let dotted = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            table.insert(k, to_toml(py, &v, what, &dotted)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if obj.is_instance(&abc.getattr("Sequence")?)? || obj.hasattr("tolist")? {
        // numpy scalars and arrays have `tolist` (an array gives a list, a
        // numpy scalar the Python number).
        let plain = if obj.hasattr("tolist")? {
            obj.call_method0("tolist")?
        } else {
            obj.clone()
        };
        if !plain.is(obj) && !plain.is_instance(&abc.getattr("Sequence")?)? {
            return to_toml(py, &plain, what, key);
        }
        let mut array = Vec::new();
        for item in plain.try_iter()? {
            array.push(to_toml(py, &item?, what, key)?);
        }
        return Ok(toml::Value::Array(array));
    }
    let type_name = obj.get_type().name()?;
    Err(input_error(
        py,
        format!(
            "{at}: a {type_name} cannot be written as TOML (use bool, int, float, str, a list or a mapping)"
        ),
    ))
}

/// Named columns as a dict of float64 numpy arrays, in `names` order.
pub fn columns_to_py<'py>(
    py: Python<'py>,
    names: &[&str],
    columns: Vec<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, values) in names.iter().zip(columns) {
        d.set_item(*name, PyArray1::from_vec(py, values))?;
    }
    Ok(d)
}
