//! `simulate`: the truth run of a scenario as three tables of numpy arrays,
//! with the columns and values of the CSVs `conicity simulate` writes
//! (models_rail::simulator::output), and optionally those files.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use conicity::error::{Result, ToolError};
use models_rail::simulator::{
    MEASUREMENT_COLUMNS, MeasurementCsvWriter, Sample, Scenario, Simulator, TRACK_GEOMETRY_COLUMNS,
    TruthCsvWriter, VEHICLE_TRUTH_FILE, truth_columns, truth_row, vehicle_truth_toml,
    write_track_geometry_csv,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{columns_to_py, mapping_to_toml};
use crate::errors::IntoPyResult;

/// The source name of a scenario given as a dict, in error messages.
pub const SCENARIO_DICT_NAME: &str = "<scenario dict>";

/// Columns filled row by row.
struct Columns {
    names: Vec<&'static str>,
    data: Vec<Vec<f64>>,
}

impl Columns {
    fn new(names: Vec<&'static str>) -> Columns {
        let data = vec![Vec::new(); names.len()];
        Columns { names, data }
    }

    fn push(&mut self, row: &[f64]) {
        for (column, &v) in self.data.iter_mut().zip(row) {
            column.push(v);
        }
    }
}

/// The measurement row of a sample, in [`MEASUREMENT_COLUMNS`] order (a
/// NaN sensor value is a missing sample, an empty field in the CSV).
fn measurement_row(s: &Sample) -> [f64; 7] {
    let m = s.measurement.to_array();
    [s.time_s, m[0], m[1], m[2], m[3], s.distance_m, s.speed_mps]
}

/// The three tables of a run.
struct Tables {
    measurements: Columns,
    truth: Columns,
    track_geometry: Columns,
}

/// The CSV writers of a run written to a directory, and where.
struct Files {
    dir: PathBuf,
    staging: PathBuf,
    measurements: MeasurementCsvWriter<BufWriter<File>>,
    truth: TruthCsvWriter<BufWriter<File>>,
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| ToolError::io(path, e))
}

/// Runs the scenario; with `out`, also writes the four files of `conicity
/// simulate --out` into it, staged in a directory inside `out` and renamed
/// into place when complete (as the command does).
fn run(scenario: &Scenario, out: Option<&Path>) -> Result<Tables> {
    let mut sim = Simulator::new(scenario)?;
    let record = sim.recorded_track_geometry()?;
    let mut tables = Tables {
        measurements: Columns::new(MEASUREMENT_COLUMNS.to_vec()),
        truth: Columns::new(truth_columns()),
        track_geometry: Columns::new(TRACK_GEOMETRY_COLUMNS.to_vec()),
    };
    for r in &record {
        tables
            .track_geometry
            .push(&[r.distance_m, r.alignment_m, r.curvature_per_m, r.cant_rad]);
    }
    let mut files = match out {
        None => None,
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| ToolError::io(dir, e))?;
            let staging = dir.join(format!(".simulate.partial-{}", std::process::id()));
            std::fs::create_dir_all(&staging).map_err(|e| ToolError::io(&staging, e))?;
            let vehicle = vehicle_truth_toml(scenario, sim.vehicle_draw())?;
            let path = staging.join(VEHICLE_TRUTH_FILE);
            std::fs::write(&path, vehicle).map_err(|e| ToolError::io(&path, e))?;
            write_track_geometry_csv(
                create(&staging.join("track_geometry_recorded.csv"))?,
                &record,
            )?;
            Some(Files {
                dir: dir.to_owned(),
                measurements: MeasurementCsvWriter::new(create(
                    &staging.join("measurements.csv"),
                )?)?,
                truth: TruthCsvWriter::new(create(&staging.join("truth.csv"))?)?,
                staging,
            })
        }
    };
    while let Some(s) = sim.next_sample()? {
        tables.measurements.push(&measurement_row(&s));
        tables.truth.push(&truth_row(&s));
        if let Some(f) = &mut files {
            f.measurements.write(&s)?;
            f.truth.write(&s)?;
        }
    }
    if let Some(mut f) = files {
        f.measurements.flush()?;
        f.truth.flush()?;
        for name in [
            "measurements.csv",
            "truth.csv",
            "track_geometry_recorded.csv",
            VEHICLE_TRUTH_FILE,
        ] {
            let target = f.dir.join(name);
            std::fs::rename(f.staging.join(name), &target)
                .map_err(|e| ToolError::io(&target, e))?;
        }
        let _ = std::fs::remove_dir(&f.staging);
    }
    Ok(tables)
}

/// Simulates a scenario (a TOML file path, or a mapping with the file's
/// keys) and returns `{"measurements": …, "truth": …, "track_geometry": …}`,
/// each a dict of column name to float64 array; with `out`, also writes the
/// files of `conicity simulate --out OUT`.
#[pyfunction]
#[pyo3(signature = (scenario, out=None))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = match scenario.extract::<PathBuf>() {
        Ok(path) => py.detach(|| Scenario::from_file(&path)).or_raise(py)?,
        Err(_) => {
            let text = mapping_to_toml(py, scenario, "scenario")?;
            py.detach(|| Scenario::from_toml_str(&text, SCENARIO_DICT_NAME))
                .or_raise(py)?
        }
    };
    let tables = py.detach(|| {
        let result = run(&scenario, out.as_deref());
        if result.is_err()
            && let Some(dir) = &out
        {
            let _ = std::fs::remove_dir_all(
                dir.join(format!(".simulate.partial-{}", std::process::id())),
            );
        }
        result
    });
    let tables = tables.or_raise(py)?;
    let d = PyDict::new(py);
    for (key, t) in [
        ("measurements", tables.measurements),
        ("truth", tables.truth),
        ("track_geometry", tables.track_geometry),
    ] {
        d.set_item(key, columns_to_py(py, &t.names, t.data)?)?;
    }
    Ok(d)
}
