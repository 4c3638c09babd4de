//! Output of a simulation (DESIGN.md §8): the measurement CSV, the truth
//! CSV, the `recorded` track-geometry CSV and the truth vehicle
//! (`vehicle_truth.toml`).
//!
//! Numbers are written with Rust's shortest round-trip formatting, so reading
//! a file back gives the simulated values bit for bit.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::sample_stream::{Sample, Simulator};
use super::scenario::Scenario;
use crate::track::RecordedGeometryRow;
use crate::vehicle::{State, VehicleDraw};
use crate::{RailError, Result};

/// The truth values of a sample, in [`truth_columns`] order: one row of
/// the truth CSV ([`TruthCsvWriter::write`]).
pub fn truth_row(s: &Sample) -> Vec<f64> {
    let t = &s.truth;
    let mut row = Vec::with_capacity(32);
    row.extend([
        s.time_s,
        s.distance_m,
        t.curvature_per_m,
        t.cant_rad,
        t.conicity_true[0],
        t.conicity_true[1],
        t.alignment_m[0],
        t.alignment_m[1],
    ]);
    row.extend(t.state);
    row.extend(t.amplitude_m);
    row.extend(t.secant_conicity);
    row.extend(t.tan_gamma_e_3mm_true);
    row.push(s.speed_mps);
    row
}

/// Columns of the measurement CSV: the DESIGN.md §8 contract, then
/// `distance_m` (bogie centre) so the file can be used with a track record,
/// then `speed_mps` (the bogie's speed at the sample, constant unless the
/// scenario has a speed profile).
pub const MEASUREMENT_COLUMNS: [&str; 7] = [
    "time_s",
    "accel_wheelset1_mps2",
    "accel_wheelset2_mps2",
    "gyro_bogie_radps",
    "accel_bogie_mps2",
    "distance_m",
    "speed_mps",
];

/// The leading columns of the truth CSV (DESIGN.md §8); the 16 states
/// ([`State::csv_name`]), [`TRUTH_EXTRA_COLUMNS`] and
/// [`TRUTH_CONTACT_COLUMNS`] follow.
pub const TRUTH_LEADING_COLUMNS: [&str; 8] = [
    "time_s",
    "distance_m",
    "curvature_per_m",
    "cant_rad",
    "conicity_true_1",
    "conicity_true_2",
    "alignment_w1_m",
    "alignment_w2_m",
];

/// Columns of the truth CSV after the states: the instantaneous amplitudes
/// behind `conicity_true_*` and the secant conicities Δr(y)/(2y).
pub const TRUTH_EXTRA_COLUMNS: [&str; 4] = [
    "amplitude_w1_m",
    "amplitude_w2_m",
    "secant_conicity_1",
    "secant_conicity_2",
];

/// Columns of the truth CSV after [`TRUTH_EXTRA_COLUMNS`]: the EN 15302
/// kinematic equivalent conicity at 3 mm of each wheelset's contact, a
/// constant of the run (the given λ_i for linear contact;
/// [`super::Simulator::tan_gamma_e_3mm_true`]).
pub const TRUTH_CONTACT_COLUMNS: [&str; 2] = ["tan_gamma_e_3mm_true_1", "tan_gamma_e_3mm_true_2"];

/// The last column of the truth CSV (appended after
/// [`TRUTH_CONTACT_COLUMNS`]): the bogie's speed at the sample (m/s).
pub const TRUTH_SPEED_COLUMNS: [&str; 1] = ["speed_mps"];

/// Name of the truth-vehicle file [`simulate_to_dir`] writes.
pub const VEHICLE_TRUTH_FILE: &str = "vehicle_truth.toml";

/// Columns of the track-geometry CSV.
pub const TRACK_GEOMETRY_COLUMNS: [&str; 4] =
    ["distance_m", "alignment_m", "curvature_per_m", "cant_rad"];

/// All columns of the truth CSV.
pub fn truth_columns() -> Vec<&'static str> {
    let mut c: Vec<&str> = TRUTH_LEADING_COLUMNS.to_vec();
    c.extend(State::ALL.iter().map(|s| s.csv_name()));
    c.extend(TRUTH_EXTRA_COLUMNS);
    c.extend(TRUTH_CONTACT_COLUMNS);
    c.extend(TRUTH_SPEED_COLUMNS);
    c
}

fn csv_err(context: &str, e: csv::Error) -> RailError {
    match e.into_kind() {
        csv::ErrorKind::Io(source) => RailError::Io {
            path: PathBuf::from(context),
            source,
        },
        other => RailError::Config {
            source_name: context.into(),
            message: format!("{other:?}"),
        },
    }
}

fn write_row<W: Write>(w: &mut csv::Writer<W>, values: &[f64], name: &str) -> Result<()> {
    let mut buf = format_all(values);
    w.write_record(buf.drain(..)).map_err(|e| csv_err(name, e))
}

fn format_all(values: &[f64]) -> Vec<String> {
    values.iter().map(|v| format!("{v}")).collect()
}

/// Streams samples into a measurement CSV.
///
/// # Example
/// ```
/// use models_rail::simulator::{MeasurementCsvWriter, Scenario, Simulator};
/// let mut s = Scenario::paper("tangent-1in40")?;
/// s.duration_s = 0.01;
/// let mut out = Vec::new();
/// let mut w = MeasurementCsvWriter::new(&mut out)?;
/// for sample in Simulator::new(&s)? {
///     w.write(&sample?)?;
/// }
/// w.flush()?;
/// drop(w);
/// let text = String::from_utf8(out).unwrap();
/// assert!(text.starts_with("time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,gyro_bogie_radps,accel_bogie_mps2,distance_m,speed_mps\n"));
/// assert_eq!(text.lines().count(), 12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub struct MeasurementCsvWriter<W: Write> {
    w: csv::Writer<W>,
}

impl<W: Write> MeasurementCsvWriter<W> {
    /// Writes the header.
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn new(inner: W) -> Result<Self> {
        let mut w = csv::Writer::from_writer(inner);
        w.write_record(MEASUREMENT_COLUMNS)
            .map_err(|e| csv_err("measurements", e))?;
        Ok(MeasurementCsvWriter { w })
    }

    /// Writes one sample. A NaN sensor value (a missing sample) is written
    /// as an empty field, which is how `conicity estimate` reads a missing
    /// sample (it rejects the text `NaN`, which is more often a fault
    /// upstream than a deliberate gap).
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn write(&mut self, s: &Sample) -> Result<()> {
        let m = s.measurement.to_array();
        let row = [s.time_s, m[0], m[1], m[2], m[3], s.distance_m, s.speed_mps];
        let fields = row.map(|v| {
            if v.is_nan() {
                String::new()
            } else {
                format!("{v}")
            }
        });
        self.w
            .write_record(&fields)
            .map_err(|e| csv_err("measurements", e))
    }

    /// Flushes the writer.
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|source| RailError::Io {
            path: "measurements".into(),
            source,
        })
    }
}

/// Streams samples into a truth CSV.
pub struct TruthCsvWriter<W: Write> {
    w: csv::Writer<W>,
}

impl<W: Write> TruthCsvWriter<W> {
    /// Writes the header ([`truth_columns`]).
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn new(inner: W) -> Result<Self> {
        let mut w = csv::Writer::from_writer(inner);
        w.write_record(truth_columns())
            .map_err(|e| csv_err("truth", e))?;
        Ok(TruthCsvWriter { w })
    }

    /// Writes one sample.
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn write(&mut self, s: &Sample) -> Result<()> {
        write_row(&mut self.w, &truth_row(s), "truth")
    }

    /// Flushes the writer.
    ///
    /// # Errors
    /// [`RailError::Io`] on write failure.
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|source| RailError::Io {
            path: "truth".into(),
            source,
        })
    }
}

/// Writes a track-geometry CSV (`distance_m, alignment_m, curvature_per_m,
/// cant_rad`).
///
/// # Errors
/// [`RailError::Io`] on write failure.
pub fn write_track_geometry_csv<W: Write>(inner: W, rows: &[RecordedGeometryRow]) -> Result<()> {
    let mut w = csv::Writer::from_writer(inner);
    w.write_record(TRACK_GEOMETRY_COLUMNS)
        .map_err(|e| csv_err("track geometry", e))?;
    for r in rows {
        write_row(
            &mut w,
            &[r.distance_m, r.alignment_m, r.curvature_per_m, r.cant_rad],
            "track geometry",
        )?;
    }
    w.flush().map_err(|source| RailError::Io {
        path: "track geometry".into(),
        source,
    })
}

/// The files [`simulate_to_dir`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationFiles {
    /// `measurements.csv`.
    pub measurements: PathBuf,
    /// `truth.csv`.
    pub truth: PathBuf,
    /// `track_geometry_recorded.csv`.
    pub track_geometry_recorded: PathBuf,
    /// `vehicle_truth.toml`: the vehicle the run integrated.
    pub vehicle_truth: PathBuf,
    /// Number of samples written.
    pub samples: usize,
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|source| RailError::Io {
            path: path.to_owned(),
            source,
        })
}

/// One line of a TOML comment: control characters become spaces.
fn comment_text(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// The truth vehicle as a TOML file loadable by
/// [`crate::vehicle::VehicleParams::from_toml_file`] (every field), with a
/// comment header naming the scenario, the seed, the uncertainty and the
/// drawn factors.
///
/// # Errors
/// [`RailError::Config`] if serialisation fails (it does not for a valid
/// vehicle).
///
/// # Example
/// ```
/// use models_rail::simulator::{Scenario, vehicle_truth_toml};
/// use models_rail::vehicle::VehicleParams;
/// let mut s = Scenario::paper("tangent-1in40")?;
/// s.vehicle_uncertainty.creep = 0.2;
/// let draw = s.truth_vehicle_draw()?;
/// let text = vehicle_truth_toml(&s, &draw)?;
/// assert!(text.starts_with("# Truth vehicle of scenario `tangent-1in40`, seed 1"));
/// assert_eq!(VehicleParams::from_toml_str(&text, "vehicle_truth.toml")?, draw.vehicle);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn vehicle_truth_toml(scenario: &Scenario, draw: &VehicleDraw) -> Result<String> {
    let u = &scenario.vehicle_uncertainty;
    let mut text = format!(
        "# Truth vehicle of scenario `{}`, seed {}: the vehicle the simulator\n\
         # integrated. Load it with VehicleParams::from_toml_file (or as the\n\
         # [vehicle] of a scenario without [vehicle.uncertainty]) to reproduce it.\n\
         # [vehicle.uncertainty] creep = {}, creep_spread = {}, suspension = {}, mass = {}\n\
         # (relative 1σ; factors 1 + σ z, z standard normal truncated to |z| ≤ 3,\n\
         # ChaCha20 stream {} of the seed). Drawn factors: common creep {}\n",
        comment_text(&scenario.name),
        scenario.seed,
        u.creep,
        u.creep_spread,
        u.suspension,
        u.mass,
        crate::vehicle::uncertainty::UNCERTAINTY_STREAM,
        draw.creep_factor,
    );
    for (name, factor) in draw.factors {
        text.push_str(&format!("#   {name} × {factor}\n"));
    }
    text.push('\n');
    text.push_str(&draw.vehicle.to_toml_string()?);
    Ok(text)
}

/// Runs a scenario and writes `measurements.csv`, `truth.csv`,
/// `track_geometry_recorded.csv` and `vehicle_truth.toml` (the truth vehicle,
/// [`vehicle_truth_toml`]) into `dir` (created if needed).
///
/// # Errors
/// [`RailError::Io`] for file errors; simulation errors as
/// [`Simulator::next_sample`].
pub fn simulate_to_dir(scenario: &Scenario, dir: impl AsRef<Path>) -> Result<SimulationFiles> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|source| RailError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let files = SimulationFiles {
        measurements: dir.join("measurements.csv"),
        truth: dir.join("truth.csv"),
        track_geometry_recorded: dir.join("track_geometry_recorded.csv"),
        vehicle_truth: dir.join(VEHICLE_TRUTH_FILE),
        samples: 0,
    };
    let mut sim = Simulator::new(scenario)?;
    let vehicle = vehicle_truth_toml(scenario, sim.vehicle_draw())?;
    std::fs::write(&files.vehicle_truth, vehicle).map_err(|source| RailError::Io {
        path: files.vehicle_truth.clone(),
        source,
    })?;
    write_track_geometry_csv(
        create(&files.track_geometry_recorded)?,
        &sim.recorded_track_geometry()?,
    )?;
    let mut mw = MeasurementCsvWriter::new(create(&files.measurements)?)?;
    let mut tw = TruthCsvWriter::new(create(&files.truth)?)?;
    let mut n = 0;
    while let Some(s) = sim.next_sample()? {
        mw.write(&s)?;
        tw.write(&s)?;
        n += 1;
    }
    mw.flush()?;
    tw.flush()?;
    Ok(SimulationFiles {
        samples: n,
        ..files
    })
}
