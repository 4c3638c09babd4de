//! Conversions between Python objects and the tool's data: the JSON
//! documents of `--json` as Python dicts with numpy arrays, Python dicts as
//! TOML text, named columns as dicts of numpy arrays.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use serde_json::Value;

use crate::errors::input_error;

/// A JSON document as Python objects: objects become dicts (in the
/// document's key order), numbers int or float, null None; lists become
/// numpy arrays where they can (see [`list_to_py`]).
pub fn json_to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => list_to_py(py, items)?,
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, v) in map {
                d.set_item(k, json_to_py(py, v)?)?;
            }
            d.into_any()
        }
    })
}

fn is_number_or_null(v: &Value) -> bool {
    v.is_number() || v.is_null()
}

fn is_scalar(v: &Value) -> bool {
    is_number_or_null(v) || v.is_boolean()
}

/// A JSON list as Python: numbers (null: NaN, how serde_json writes a
/// non-finite number) as a float64 array, booleans as a bool array, a list
/// of objects whose values are all scalars (a table, like the `curve` of
/// `geometry --json`) as a dict of column arrays in the first object's key
/// order; anything else as a list.
fn list_to_py<'py>(py: Python<'py>, items: &[Value]) -> PyResult<Bound<'py, PyAny>> {
    if items.iter().all(is_number_or_null) {
        let values: Vec<f64> = items
            .iter()
            .map(|v| v.as_f64().unwrap_or(f64::NAN))
            .collect();
        return Ok(PyArray1::from_vec(py, values).into_any());
    }
    if items.iter().all(Value::is_boolean) {
        let values: Vec<bool> = items.iter().map(|v| v.as_bool() == Some(true)).collect();
        return Ok(PyArray1::from_vec(py, values).into_any());
    }
    if let Some(Value::Object(first)) = items.first() {
        let keys: Vec<&String> = first.keys().collect();
        let tabular = items.iter().all(|item| {
            item.as_object().is_some_and(|o| {
                o.len() == keys.len() && keys.iter().all(|k| o.get(*k).is_some_and(is_scalar))
            })
        });
        if tabular {
            let d = PyDict::new(py);
            for k in keys {
                let column: Vec<Value> =
                    items.iter().map(|item| item[k.as_str()].clone()).collect();
                d.set_item(k, list_to_py(py, &column)?)?;
            }
            return Ok(d.into_any());
        }
    }
    let list = PyList::empty(py);
    for v in items {
        list.append(json_to_py(py, v)?)?;
    }
    Ok(list.into_any())
}

/// A serialisable value (a `--json` document) as Python objects.
pub fn serialize_to_py<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(value)
        .map_err(|e| input_error(py, format!("cannot represent the result: {e}")))?;
    json_to_py(py, &json)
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
