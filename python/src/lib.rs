//! `conicity._conicity`: the compiled part of the `conicity` Python
//! package (docs/python.md). The public API, its docstrings and the
//! argument normalisation (paths, mappings, arrays) are in
//! `conicity/__init__.py`; the functions here take the normalised
//! arguments, call the `conicity` crate with the GIL released for the long
//! computations, and return dicts of numpy arrays or the `--json`
//! documents as JSON text. The tool's typed errors
//! become `conicity.InputError`, `conicity.ComputationError` or
//! `conicity.FileError` with the command line's one-line message
//! (`src/errors.rs`).

mod convert;
mod errors;
mod estimate;
mod fleet;
mod simulate;

use std::path::PathBuf;

use conicity::cli::{GeometryArgs, StabilityArgs};
use conicity::commands::geometry::{ByMethod, CurvePoint, GeometryJson};
use conicity::geometry_report::GeometryCase;
use models_rail::conicity::{DeltaRFunction, Method, nonlinearity_parameter, tan_gamma_e};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

use crate::convert::to_json;
use crate::errors::{IntoPyResult, input_error};

/// The contact geometry of a wheel and rail pair: the JSON object of
/// `conicity geometry --json`.
#[pyfunction]
#[pyo3(signature = (wheel, rail, inclination, gauge, back_to_back))]
fn geometry<'py>(
    py: Python<'py>,
    wheel: String,
    rail: String,
    inclination: f64,
    gauge: f64,
    back_to_back: f64,
) -> PyResult<String> {
    let args = GeometryArgs {
        wheel,
        rail,
        inclination,
        gauge,
        back_to_back,
        delta_r: None,
        json: true,
        out: None,
    };
    let (_, json) = py
        .detach(|| conicity::commands::geometry::compute(&args))
        .or_raise(py)?;
    to_json(py, &json)
}

/// The EN 15302 conicity function of a Δr table file: the JSON object of
/// `conicity geometry --delta-r FILE --json`.
#[pyfunction]
fn conicity_function_file(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    let args = GeometryArgs {
        wheel: "s1002".into(),
        rail: "60e1".into(),
        inclination: 40.0,
        gauge: 1435.0,
        back_to_back: 1360.0,
        delta_r: Some(path),
        json: true,
        out: None,
    };
    let (_, json) = py
        .detach(|| conicity::commands::geometry::compute(&args))
        .or_raise(py)?;
    to_json(py, &json)
}

/// The EN 15302 conicity function of a Δr table given as arrays (mm): the
/// same document as [`conicity_function_file`] without `delta_r_file`,
/// computed the same way (`GeometryCase::from_delta_r`, then tanγe at 3 mm
/// and Np by each method).
#[pyfunction]
fn conicity_function_table<'py>(
    py: Python<'py>,
    y_mm: PyReadonlyArray1<'py, f64>,
    delta_r_mm: PyReadonlyArray1<'py, f64>,
) -> PyResult<String> {
    let y = y_mm
        .as_slice()
        .map_err(|e| input_error(py, format!("delta_r_table: field `y_mm`: {e}")))?
        .to_vec();
    let dr = delta_r_mm
        .as_slice()
        .map_err(|e| input_error(py, format!("delta_r_table: field `delta_r_mm`: {e}")))?
        .to_vec();
    let json = py
        .detach(|| -> conicity::error::Result<GeometryJson> {
            let table = DeltaRFunction::new(y, dr)?;
            let case = GeometryCase::from_delta_r("Δr table", "delta_r", table)?;
            let by_method = |f: &dyn Fn(Method) -> models_rail::Result<f64>| {
                Ok::<_, models_rail::RailError>(ByMethod {
                    harmonic: f(Method::Harmonic)?,
                    kinematic: f(Method::Kinematic)?,
                    regression: f(Method::Regression)?,
                })
            };
            let dr = &case.delta_r;
            let np = by_method(&|m| nonlinearity_parameter(dr, m))?;
            let c = &case.curve;
            Ok(GeometryJson {
                label: case.label.clone(),
                wheel: None,
                rail: None,
                inclination_n: None,
                gauge_mm: None,
                back_to_back_mm: None,
                delta_r_file: None,
                tan_gamma_e_3mm: by_method(&|m| tan_gamma_e(dr, m, 3.0))?,
                np_per_mm: np.kinematic,
                np_per_mm_by_method: np,
                contact_jumps: None,
                curve: (0..c.amplitude_mm.len())
                    .map(|i| CurvePoint {
                        amplitude_mm: c.amplitude_mm[i],
                        harmonic: c.harmonic[i],
                        kinematic: c.kinematic[i],
                        regression: c.regression[i],
                    })
                    .collect(),
            })
        })
        .or_raise(py)?;
    to_json(py, &json)
}

/// The critical speed against conicity: the JSON object of
/// `conicity stability --speed SPEED [--vehicle FILE] --json`.
#[pyfunction]
#[pyo3(signature = (speed_kmh, vehicle=None))]
fn stability(py: Python<'_>, speed_kmh: f64, vehicle: Option<PathBuf>) -> PyResult<String> {
    let args = StabilityArgs {
        speed: speed_kmh,
        vehicle,
        json: true,
    };
    let report = py
        .detach(|| conicity::commands::stability::report(&args))
        .or_raise(py)?;
    to_json(py, &report)
}

/// The module.
#[pymodule]
fn _conicity(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(geometry, m)?)?;
    m.add_function(wrap_pyfunction!(conicity_function_file, m)?)?;
    m.add_function(wrap_pyfunction!(conicity_function_table, m)?)?;
    m.add_function(wrap_pyfunction!(stability, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::read_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::estimate_recording, m)?)?;
    m.add("TREND_COLUMNS", fleet::TREND_COLUMNS.to_vec())?;
    m.add("MANIFEST_COLUMNS", fleet::MANIFEST_COLUMNS.to_vec())?;
    Ok(())
}
