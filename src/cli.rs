//! The command line of `conicity` (DESIGN.md §8).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Wheelset equivalent-conicity estimation with a dual extended Kalman
/// filter: the paper's results in one command, and the same workflow on
/// recorded data.
#[derive(Debug, Parser)]
#[command(name = "conicity", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run every paper scenario with every estimator: per-run CSVs, the
    /// summary (JSON, Markdown, terminal) and the paper's Figs. 6–10.
    Paper(PaperArgs),
    /// Contact geometry and equivalent conicity (EN 15302) of a wheel and
    /// rail pair or a Δr table.
    Geometry(GeometryArgs),
    /// Simulate a scenario file: measurement, truth and recorded
    /// track-geometry CSVs.
    Simulate(SimulateArgs),
    /// Estimate the conicity from a measurement CSV (recorded or simulated),
    /// streaming row by row.
    Estimate(EstimateArgs),
    /// Critical (hunting) speed against conicity for the vehicle.
    Stability(StabilityArgs),
    /// Convert a numeric table (recording, track geometry, estimates)
    /// between CSV and Parquet, by the file extensions.
    Convert(ConvertArgs),
}

/// `conicity convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The table to read (`.csv`, or `.parquet` / `.pq`).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// The table to write (`.csv`, or `.parquet` / `.pq`).
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
}

/// `conicity paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub out: PathBuf,
    /// Number of seeds per scenario (irregularity, sensor and recording
    /// noise); default 20, or 1 with --quick.
    #[arg(long, value_name = "N")]
    pub seeds: Option<usize>,
    /// A short run (tangents cut to 10 s, fewer comparison runs, one seed)
    /// that still writes every file.
    #[arg(long)]
    pub quick: bool,
}

/// `conicity geometry`.
#[derive(Debug, Args)]
pub struct GeometryArgs {
    /// Wheel profile: `s1002` or a point-list file (lateral, vertical in mm).
    #[arg(long, value_name = "s1002|FILE", default_value = "s1002")]
    pub wheel: String,
    /// Rail profile: `60e1` or a point-list file (lateral, vertical in mm).
    #[arg(long, value_name = "60e1|FILE", default_value = "60e1")]
    pub rail: String,
    /// Rail inclination 1:N (40 means 1:40; `inf` for vertical rails).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 40.0,
        allow_negative_numbers = true
    )]
    pub inclination: f64,
    /// Track gauge (mm).
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 1435.0,
        allow_negative_numbers = true
    )]
    pub gauge: f64,
    /// Wheelset back-to-back distance (mm).
    #[arg(
        long = "back-to-back",
        value_name = "MM",
        default_value_t = 1360.0,
        allow_negative_numbers = true
    )]
    pub back_to_back: f64,
    /// A `y_mm,delta_r_mm` table instead of profiles.
    #[arg(long = "delta-r", value_name = "FILE", conflicts_with_all = ["wheel", "rail", "inclination", "gauge", "back_to_back"])]
    pub delta_r: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also write tables (CSV) and figures (PNG, SVG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `conicity simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The scenario file (TOML; see `scenarios/` and docs/simulator.md).
    #[arg(value_name = "SCENARIO.toml")]
    pub scenario: PathBuf,
    /// Output directory for measurements.csv, truth.csv and
    /// track_geometry_recorded.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `conicity estimate`.
#[derive(Debug, Args)]
pub struct EstimateArgs {
    /// The measurement table, CSV or Parquet by the extension (time_s,
    /// accel_wheelset1_mps2, accel_wheelset2_mps2, gyro_bogie_radps,
    /// accel_bogie_mps2, optional distance_m, speed_mps).
    #[arg(long, value_name = "FILE.csv|FILE.parquet")]
    pub measurements: PathBuf,
    /// The track geometry (distance_m, alignment_m) from a recording car,
    /// CSV or Parquet.
    #[arg(long = "track-geometry", value_name = "FILE.csv|FILE.parquet")]
    pub track_geometry: Option<PathBuf>,
    /// Vehicle, speed, sample rate, profiles and estimator (TOML; see
    /// docs/user-guide.md).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// The estimates to write: a CSV, or Parquet for a `.parquet` / `.pq`
    /// name.
    #[arg(long, value_name = "FILE.csv|FILE.parquet")]
    pub out: PathBuf,
    /// Also write the final estimate's summary (JSON): per wheelset
    /// tanγe(3 mm), Np, the visited amplitudes, the conicity function over
    /// 1–6 mm and Δr over ±6 mm, each with its standard deviation.
    #[arg(long, value_name = "FILE.json")]
    pub summary: Option<PathBuf>,
}

/// `conicity stability`.
#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// Operating speed (km/h) to check each conicity against.
    #[arg(
        long,
        value_name = "KMH",
        default_value_t = 250.0,
        allow_negative_numbers = true
    )]
    pub speed: f64,
    /// Vehicle parameters (TOML, the keys of docs/vehicle.md); default the
    /// DESIGN.md §6 vehicle.
    #[arg(long, value_name = "FILE.toml")]
    pub vehicle: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}
