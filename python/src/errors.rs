//! The tool's typed errors as Python exceptions.
//!
//! The exception classes are defined in Python (`conicity/_errors.py`, so
//! that `FileError` can derive from both `ConicityError` and `OSError`);
//! this module picks the class and builds the exception with the message
//! the command line prints after `conicity: error: `.

use conicity::error::ToolError;
use models_rail::RailError;
use pyo3::prelude::*;

/// The Python module that defines the exception classes.
const ERRORS_MODULE: &str = "conicity._errors";

/// The name of the Python exception class for `e`: `FileError` for a file
/// that cannot be read or written, `ComputationError` for a computation
/// that failed on valid input (exit status 1), `InputError` for bad input
/// (exit status 2).
pub fn class_name(e: &ToolError) -> &'static str {
    match e {
        ToolError::Io { .. } | ToolError::Rail(RailError::Io { .. }) => "FileError",
        other if other.exit_code() == 1 => "ComputationError",
        _ => "InputError",
    }
}

/// The one-line message of `e`, exactly what `conicity::commands::report`
/// prints after `conicity: error: `.
pub fn message(e: &ToolError) -> String {
    e.to_string().replace('\n', " ")
}

/// `e` as a Python exception of the class [`class_name`] names.
pub fn to_py(py: Python<'_>, e: &ToolError) -> PyErr {
    raise(py, class_name(e), message(e))
}

/// A `conicity.InputError` with `message`, for bad arguments found by the
/// bindings themselves (a mapping without a needed key, an array that is
/// not one-dimensional, a value TOML cannot hold).
pub fn input_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "InputError", message.into())
}

/// A `conicity.ComputationError` with `message`, for a run the bindings
/// could not complete (a thread that could not be started).
pub fn computation_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "ComputationError", message.into())
}

fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    let built = py
        .import(ERRORS_MODULE)
        .and_then(|m| m.getattr(class))
        .and_then(|cls| cls.call1((message,)));
    match built {
        Ok(exception) => PyErr::from_value(exception),
        // Only if the package is broken (conicity._errors missing).
        Err(e) => e,
    }
}

/// Converts the tool's results into Python results.
pub trait IntoPyResult<T> {
    /// The value, or the error as a Python exception.
    fn or_raise(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, ToolError> {
    fn or_raise(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, &e))
    }
}

impl<T> IntoPyResult<T> for Result<T, RailError> {
    fn or_raise(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, &ToolError::from(e)))
    }
}
