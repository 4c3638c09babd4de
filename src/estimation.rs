//! The conicity estimator on one recording (what `conicity estimate`, the
//! fleet and the Python package run): a measurement table, streamed — one
//! row read, one filter step, one row written — so memory does not grow
//! with the recording.
//!
//! The first row sets the start time: the filter's initial estimate (x₀,
//! P₀, θ₀ of the configuration) is written for it, and every later row is
//! one step (prediction over the interval, update with the row's sensors).
//! This is what the in-process runs do: they start from the state at the
//! simulation's t = 0 and step from its second sample on.
//!
//! Intervals must be whole multiples of the sample period (within a
//! quarter period); a gap of k periods is bridged by k − 1 prediction-only
//! steps (missing samples) whose estimates are not written.

use std::path::Path;

use models_rail::estimator::{
    AlignmentRecord, ConicityEstimator, ContactModel, EstimatorSetup, OFFSET_SIGNIFICANCE,
    OffsetSample, OffsetSearch, ParameterPrediction, SPEED_WINDOW_S, SpeedFromDistance,
    TrackGeometry, search_record_offset,
};
use models_rail::track::RecordedGeometryRow;

use crate::config::{EstimateConfig, RecordOffset};
use crate::error::{Result, ToolError};
pub use crate::io::Source;
use crate::io::{
    ColumnTable, DISTANCE_COLUMN, EstimateSummaryJson, EstimatesSink, EstimatesWriter,
    MeasurementReader, MeasurementRow, TrackGeometryTable, read_track_geometry_source, summarise,
    write_atomic,
};

/// Largest deviation of an interval from a whole number of sample periods,
/// as a fraction of the period.
const INTERVAL_TOLERANCE: f64 = 0.25;

/// What a run of `estimate` did.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateSummary {
    /// Rows written (one per input row).
    pub rows: u64,
    /// Filter steps taken (rows after the first, plus bridged gaps).
    pub steps: u64,
    /// Prediction-only steps that bridged gaps in the time column.
    pub gap_steps: u64,
    /// Sample period used (s).
    pub sample_period_s: f64,
    /// Final conicity estimate.
    pub conicity: [f64; 2],
    /// Steps the windowed NIS test flagged as diverging.
    pub diverging_steps: u64,
    /// The contact model the estimator ran (`profile` by default when the
    /// track geometry is given, else `linear`).
    pub contact: ContactModel,
    /// Per wheelset, why the conicity is not determined or should be read
    /// with care (profile contact; [`crate::io::profile_note`]).
    pub notes: [Option<String>; 2],
    /// The track-geometry record's offset applied (m; a feature at
    /// distance s of the recording is in the record at s + d): searched,
    /// configured, or 0 (no record, or the search could not place it).
    pub record_offset_m: f64,
}

/// The sample period from the first interval of the time column: the
/// reciprocal of the nearest whole rate in Hz when the interval is one
/// (`1 / 1000` for a 1 kHz recording, exactly what an in-process run uses),
/// the interval itself otherwise.
pub fn period_from_interval(dt_s: f64) -> f64 {
    let rate = 1.0 / dt_s;
    let whole = rate.round();
    if whole >= 1.0 && (rate - whole).abs() <= 1e-6 * rate {
        1.0 / whole
    } else {
        dt_s
    }
}

fn config_error(config: &EstimateConfig, table: &str, key: &str, message: String) -> ToolError {
    let (path, line) = config.locate(table, key);
    ToolError::input(path, line, Some(&format!("{table}.{key}")), message)
}

/// The estimate of `conicity estimate`, as a function, without the summary
/// JSON.
///
/// # Errors
/// As [`run`](crate::commands::estimate::run).
pub fn estimate(
    measurements: &Path,
    track_geometry: Option<&Path>,
    config_path: Option<&Path>,
    out: &Path,
) -> Result<EstimateSummary> {
    estimate_with_summary(measurements, track_geometry, config_path, out, None)
}

/// The estimate of `conicity estimate`, with the summary JSON written to
/// `summary_json` when given ([`crate::io::summarise`]). Each file is a
/// CSV, or Parquet by its extension ([`crate::io::TableFormat::of`]).
///
/// # Errors
/// As [`run`](crate::commands::estimate::run).
pub fn estimate_with_summary(
    measurements: &Path,
    track_geometry: Option<&Path>,
    config_path: Option<&Path>,
    out: &Path,
    summary_json: Option<&Path>,
) -> Result<EstimateSummary> {
    let config = match config_path {
        Some(p) => EstimateConfig::from_file(p)?,
        None => EstimateConfig::defaults()?,
    };
    let mut messages = Vec::new();
    let run = estimate_into(
        Source::File(measurements),
        track_geometry.map(Source::File),
        config,
        EstimatesSink::file(out),
        summary_json.is_some(),
        &mut messages,
    );
    for m in &messages {
        eprintln!("{m}");
    }
    let run = run?;
    if let (Some(path), Some(json)) = (summary_json, &run.summary_json) {
        let text = serde_json::to_string_pretty(json).map_err(|e| ToolError::Failed {
            context: format!("{}: summary", path.display()),
            source: models_rail::RailError::invalid("summary", e.to_string()),
        })?;
        write_atomic(path, text.as_bytes())?;
    }
    Ok(run.summary)
}

/// What [`estimate_table`] returns.
#[derive(Debug, Clone)]
pub struct TableEstimate {
    /// The estimates: the columns of the estimates CSV
    /// ([`crate::io::estimates_columns`]), same names, order and values
    /// (flags 0 and 1, NaN where the CSV has an empty field).
    pub estimates: ColumnTable,
    /// What the run did.
    pub summary: EstimateSummary,
    /// The final estimate's summary (`--summary`), `None` when it cannot
    /// be evaluated.
    pub summary_json: Option<EstimateSummaryJson>,
    /// What the command line prints on stderr before its last lines: the
    /// track-record offset found, warnings about the speed.
    pub messages: Vec<String>,
}

/// The estimate of `conicity estimate` on tables in memory or files, into
/// memory: what a program (the Python package, a fleet worker) calls.
/// `config` `None` is the default configuration. The estimates equal those
/// `conicity estimate` writes for the same data bit for bit.
///
/// # Errors
/// As [`run`](crate::commands::estimate::run); errors of a
/// [`Source::Table`] name the table where a file name would be, at the CSV
/// line its row would be on (row index + 2).
///
/// ```
/// use conicity::estimation::{Source, estimate_table};
/// use conicity::io::ColumnTable;
/// // Half a second at 1 kHz of a vehicle running straight on perfect
/// // track: no signal, so the conicity stays at its prior.
/// let n = 500;
/// let mut m = ColumnTable::new();
/// m.push("time_s", (0..n).map(|i| i as f64 * 1e-3).collect())?;
/// for c in ["accel_wheelset1_mps2", "accel_wheelset2_mps2", "gyro_bogie_radps", "accel_bogie_mps2"] {
///     m.push(c, vec![0.0; n])?;
/// }
/// let run = estimate_table(Source::Table { table: &m, name: "<measurements>" }, None, None)?;
/// assert_eq!(run.estimates.rows(), n);
/// assert_eq!(run.estimates.names(), conicity::io::estimates_columns(false));
/// assert_eq!(run.summary.rows, n as u64);
///
/// m.push("speed_mps", vec![-1.0; n])?;
/// let e = estimate_table(Source::Table { table: &m, name: "<measurements>" }, None, None)
///     .unwrap_err();
/// assert!(e.to_string().starts_with("<measurements>:2: field `speed_mps`: speed -1 m/s"), "{e}");
/// # Ok::<(), conicity::error::ToolError>(())
/// ```
pub fn estimate_table(
    measurements: Source<'_>,
    track_geometry: Option<Source<'_>>,
    config: Option<&EstimateConfig>,
) -> Result<TableEstimate> {
    estimate_columns(measurements, track_geometry, config, EstimatesSink::Table)
}

/// [`estimate_table`] keeping only the estimates columns `columns` (in
/// memory, in that order): a long recording's conicity without its 50
/// other columns.
///
/// # Errors
/// As [`estimate_table`]; [`ToolError::Usage`] for a name that is not an
/// estimates column.
pub fn estimate_table_columns(
    measurements: Source<'_>,
    track_geometry: Option<Source<'_>>,
    config: Option<&EstimateConfig>,
    columns: &[&str],
) -> Result<TableEstimate> {
    let names = columns.iter().map(|&c| c.to_owned()).collect();
    estimate_columns(
        measurements,
        track_geometry,
        config,
        EstimatesSink::Columns(names),
    )
}

fn estimate_columns(
    measurements: Source<'_>,
    track_geometry: Option<Source<'_>>,
    config: Option<&EstimateConfig>,
    sink: EstimatesSink,
) -> Result<TableEstimate> {
    let config = match config {
        Some(c) => c.clone(),
        None => EstimateConfig::defaults()?,
    };
    let mut messages = Vec::new();
    let run = estimate_into(
        measurements,
        track_geometry,
        config,
        sink,
        false,
        &mut messages,
    )?;
    Ok(TableEstimate {
        estimates: run.estimates.unwrap_or_default(),
        summary: run.summary,
        summary_json: run.summary_json,
        messages,
    })
}

/// One run's results, whatever the sink.
struct Run {
    summary: EstimateSummary,
    estimates: Option<ColumnTable>,
    summary_json: Option<EstimateSummaryJson>,
}

/// The estimate loop of every entry point: `measurements` streamed into
/// `sink`. With `require_json` a summary that cannot be evaluated is an
/// error; otherwise it only loses the notes.
fn estimate_into(
    source: Source<'_>,
    track_geometry: Option<Source<'_>>,
    mut config: EstimateConfig,
    sink: EstimatesSink,
    require_json: bool,
    messages: &mut Vec<String>,
) -> Result<Run> {
    let measurements = source.name();
    let measurements = measurements.as_path();
    let table = track_geometry.map(read_track_geometry_source).transpose()?;
    if !config.track_geometry_explicit {
        config.estimator.track_geometry = if table.is_some() {
            TrackGeometry::Recorded
        } else {
            TrackGeometry::Unknown
        };
    }
    let geometry = config.estimator.track_geometry;
    if !config.contact_explicit {
        // Real wheels are profiled: the profile estimator is the default
        // wherever it can run (it needs the track geometry).
        // (`conicity estimate` says which it ran.)
        config.estimator.contact = if geometry == TrackGeometry::Unknown {
            ContactModel::Linear
        } else {
            ContactModel::Profile
        };
    }
    // The measurements' header is checked before the record is built, so
    // that a recording without distances is reported as such.
    let uses_record = geometry != TrackGeometry::Unknown && table.is_some();
    let mut reader = MeasurementReader::open_source(source, uses_record)?;
    if uses_record && !reader.has_distance() && !reader.has_speed() && !config.speed_explicit {
        return Err(ToolError::input(
            measurements,
            1,
            Some(DISTANCE_COLUMN),
            "the header has no column `distance_m`, needed with a track geometry; \
             or a `speed_mps` column, or set `speed_kmh` (and `start_distance_m`) in the \
             config, for the distance integrated from the start",
        ));
    }
    let mut record_offset_m = 0.0;
    let record = match (geometry, &table) {
        (TrackGeometry::Unknown, Some(_)) => {
            messages.push(format!(
                "estimate: note: track_geometry = \"unknown\" in {}; the track geometry is not used",
                config.name()
            ));
            None
        }
        (TrackGeometry::Unknown, None) => None,
        (g, None) => {
            return Err(config_error(
                &config,
                "estimator",
                "track_geometry",
                format!(
                    "`{}` track geometry needs --track-geometry FILE.csv",
                    g.name()
                ),
            ));
        }
        (g, Some(t)) => {
            record_offset_m = match config.record_offset {
                RecordOffset::Fixed(d) => d,
                RecordOffset::Search => search_offset(source, t, &config, messages)?,
            };
            // The record's s + d is the recording's s.
            let distance_m: Vec<f64> = t.distance_m.iter().map(|s| s - record_offset_m).collect();
            Some(match g {
                // An exact alignment is taken as it is.
                TrackGeometry::Exact => {
                    AlignmentRecord::new(&distance_m, &t.alignment_m, 0.0, 0.0)?
                }
                _ => AlignmentRecord::for_config(&distance_m, &t.alignment_m, &config.estimator)?,
            })
        }
    };
    drop(table);
    let conicity_function = match (&config.contact, config.estimator.parameter_prediction) {
        (Some(setup), _) => Some(setup.conicity_function()?),
        (None, ParameterPrediction::ConicitySlope) => {
            return Err(config_error(
                &config,
                "estimator",
                "parameter_prediction",
                "`conicity_slope` (paper Eq. 35) needs the nominal profiles: add a [contact] table"
                    .into(),
            ));
        }
        (None, ParameterPrediction::Constant) => None,
    };

    let first = reader
        .next_row()?
        .ok_or_else(|| ToolError::input(measurements, 1, None, "no data rows after the header"))?;
    let second = reader.next_row()?.ok_or_else(|| {
        ToolError::input(
            measurements,
            first.line as usize + 1,
            None,
            "only one data row; the estimator needs at least two samples",
        )
    })?;
    let sample_period_s = match config.sample_rate_hz {
        Some(rate) => 1.0 / rate,
        None => period_from_interval(second.time_s - first.time_s),
    };

    let configured_mps = config.speed_mps();
    let mut speed = RowSpeed::new(&reader, configured_mps, config.start_distance_m);
    // The profile estimator follows the speed of every row; it starts at
    // the first row's (the linear-contact filters run at the configured
    // speed throughout).
    let first_mps = match (config.estimator.contact, first.speed_mps) {
        (ContactModel::Profile, Some(v)) => v,
        _ => configured_mps,
    };
    let l_w = config.vehicle.l_w_m;
    let setup = EstimatorSetup {
        vehicle: config.vehicle,
        speed_mps: first_mps,
        sample_period_s,
        conicity_function,
        alignment_record: record.clone(),
    };
    let mut estimator = ConicityEstimator::new(&config.estimator, setup).map_err(|e| match e {
        models_rail::RailError::InvalidParameter { field, message } => {
            let key = field.rsplit('.').next().unwrap_or(&field).to_owned();
            config_error(&config, "estimator", &key, message)
        }
        other => other.into(),
    })?;
    let record_errors = geometry == TrackGeometry::Recorded && record.is_some();
    let mut writer = EstimatesWriter::create(
        sink,
        record_errors,
        config.vehicle.b0_m * config.vehicle.r0_m,
    )?;
    writer.write(first.time_s, &estimator, None)?;

    let check_range = |row: &MeasurementRow, d: f64| -> Result<()> {
        if let Some(rec) = &record {
            let (lo, hi) = rec.range_m();
            let (lead, trail) = (d + l_w, d - l_w);
            if !(trail >= lo && lead <= hi) {
                let name =
                    track_geometry.map_or_else(String::new, |p| p.name().display().to_string());
                return Err(ToolError::input(
                    measurements,
                    row.line as usize,
                    Some(DISTANCE_COLUMN),
                    format!(
                        "the wheelsets at {trail:.3} m and {lead:.3} m are outside the \
                         track geometry {name} ({lo} … {hi} m)"
                    ),
                ));
            }
        }
        Ok(())
    };

    let mut summary = EstimateSummary {
        rows: 1,
        steps: 0,
        gap_steps: 0,
        sample_period_s,
        conicity: estimator.conicity(),
        diverging_steps: 0,
        contact: config.estimator.contact,
        notes: [None, None],
        record_offset_m,
    };
    let mut previous_d = speed
        .advance(&first)
        .map_err(|e| row_error(measurements, &first, e))?;
    let mut previous = first;
    let mut next = Some(second);
    while let Some(row) = next {
        let interval = row.time_s - previous.time_s;
        let periods = interval / sample_period_s;
        let whole = periods.round();
        if whole < 1.0 || (periods - whole).abs() > INTERVAL_TOLERANCE {
            return Err(ToolError::input(
                measurements,
                row.line as usize,
                Some("time_s"),
                format!(
                    "interval {interval} s since the previous row is not a whole number of \
                     sample periods ({sample_period_s} s); set `sample_rate_hz` in the config \
                     or resample the recording"
                ),
            ));
        }
        let d = speed
            .advance(&row)
            .map_err(|e| row_error(measurements, &row, e))?;
        estimator
            .set_speed_mps(speed.current_mps)
            .map_err(|e| row_error(measurements, &row, e))?;
        check_range(&row, d)?;
        let (d0, t0) = (previous_d, previous.time_s);
        let gaps = whole as u64 - 1;
        for j in 1..=gaps {
            // Missing samples: prediction only, the distance interpolated.
            let f = j as f64 / whole;
            let e = estimator
                .step(&[f64::NAN; 4], d0 + f * (d - d0))
                .map_err(|e| step_error(measurements, &row, t0 + f * interval, e))?;
            summary.diverging_steps +=
                u64::from(e.report.nis_window.is_some_and(|w| w.diverging()));
            summary.steps += 1;
            summary.gap_steps += 1;
        }
        let e = estimator
            .step(&row.sensors, d)
            .map_err(|e| step_error(measurements, &row, row.time_s, e))?;
        summary.diverging_steps += u64::from(e.report.nis_window.is_some_and(|w| w.diverging()));
        summary.steps += 1;
        writer.write(row.time_s, &estimator, Some(&e))?;
        summary.rows += 1;
        previous_d = d;
        previous = row;
        next = reader.next_row()?;
    }
    summary.conicity = estimator.conicity();
    let estimates = writer.finish()?;
    // The notes come from the summary; unless it is asked for, a failure
    // to evaluate it only loses the notes, it does not fail the estimate.
    let mut json = if require_json {
        Some(summarise(&estimator)?)
    } else {
        summarise(&estimator).ok()
    };
    if let Some(json) = &mut json {
        json.record_offset_m = record.is_some().then_some(record_offset_m);
        for (note, w) in summary.notes.iter_mut().zip(&json.wheelsets) {
            note.clone_from(&w.note);
        }
    }

    let (lo, hi) = speed.range_mps;
    if !estimator.follows_speed() && (lo < 0.95 * configured_mps || hi > 1.05 * configured_mps) {
        messages.push(format!(
            "estimate: warning: the recording's speed ranges over {:.1} … {:.1} km/h, but \
             the linear-contact filters run at the configured {:.1} km/h throughout (set \
             `speed_kmh` in {}, or use the profile estimator, which follows the speed)",
            lo * 3.6,
            hi * 3.6,
            config.speed_kmh,
            config.name()
        ));
    }
    Ok(Run {
        summary,
        estimates,
        summary_json: json,
    })
}

/// Each row's speed and distance: the `speed_mps` column where the file
/// has it; else the distance column's speed over a trailing window
/// ([`SpeedFromDistance`]); else the configured speed. The distance is the
/// `distance_m` column, else integrated from the speed (trapezoids) from
/// `start_distance_m + speed × first time`.
struct RowSpeed {
    from_distance: Option<SpeedFromDistance>,
    /// The speed of the last row (m/s): the configured one until a row
    /// gives another; held over a row whose fields are empty.
    current_mps: f64,
    start_distance_m: f64,
    /// The distance (m), time (s) and speed (m/s) of the previous row, for
    /// the integrated distance.
    integrated: Option<(f64, f64, f64)>,
    /// The lowest and highest row speed seen (m/s).
    range_mps: (f64, f64),
}

impl RowSpeed {
    fn new(reader: &MeasurementReader<std::fs::File>, configured_mps: f64, start_m: f64) -> Self {
        let from_distance = (reader.has_distance() && !reader.has_speed())
            .then(|| SpeedFromDistance::new(SPEED_WINDOW_S).expect("the default window is valid"));
        Self {
            from_distance,
            current_mps: configured_mps,
            start_distance_m: start_m,
            integrated: None,
            range_mps: (f64::INFINITY, 0.0),
        }
    }

    /// The row's bogie distance (m), updating the current speed.
    fn advance(&mut self, row: &MeasurementRow) -> models_rail::Result<f64> {
        let v = match (row.speed_mps, &mut self.from_distance, row.distance_m) {
            (Some(v), _, _) => Some(v),
            (None, Some(w), Some(d)) => w.push(row.time_s, d)?,
            _ => None,
        };
        if let Some(v) = v {
            self.current_mps = v;
            self.range_mps = (self.range_mps.0.min(v), self.range_mps.1.max(v));
        }
        let v = self.current_mps;
        let d = match (row.distance_m, self.integrated) {
            (Some(d), _) => d,
            (None, None) => self.start_distance_m + v * row.time_s,
            (None, Some((d0, t0, v0))) => d0 + 0.5 * (v0 + v) * (row.time_s - t0),
        };
        self.integrated = Some((d, row.time_s, v));
        Ok(d)
    }
}

/// The record's offset searched from the recording
/// ([`search_record_offset`]): a first pass over the measurement file
/// collects each row's distance, speed and sensors (48 bytes a row, 29 MB
/// for ten minutes at 1 kHz), rows with a missing sensor left out. When
/// the data cannot place the record, the warning says why and the offset
/// is 0.
fn search_offset(
    source: Source<'_>,
    table: &TrackGeometryTable,
    config: &EstimateConfig,
    messages: &mut Vec<String>,
) -> Result<f64> {
    let measurements = source.name();
    let measurements = measurements.as_path();
    let mut reader = MeasurementReader::open_source(source, true)?;
    let mut speed = RowSpeed::new(&reader, config.speed_mps(), config.start_distance_m);
    let mut rows = Vec::new();
    while let Some(row) = reader.next_row()? {
        let d = speed
            .advance(&row)
            .map_err(|e| row_error(measurements, &row, e))?;
        let [a1, a2, gyro, bogie] = row.sensors;
        if row.sensors.iter().all(|v| v.is_finite()) {
            rows.push(OffsetSample {
                distance_m: d,
                speed_mps: speed.current_mps,
                accel_wheelset_mps2: [a1, a2],
                accel_bogie_mps2: bogie,
                gyro_bogie_radps: gyro,
            });
        }
    }
    let record: Vec<RecordedGeometryRow> = table
        .distance_m
        .iter()
        .zip(&table.alignment_m)
        .map(|(&distance_m, &alignment_m)| RecordedGeometryRow {
            distance_m,
            alignment_m,
            curvature_per_m: 0.0,
            cant_rad: 0.0,
        })
        .collect();
    // The prediction's gravitational stiffness is the estimator's: the
    // profile estimator's contact-angle ratio, none for a cone (left at
    // S1002's 0.083 on a conical contact it biased d by −0.05 m,
    // docs/estimator.md "Track-record offset").
    let settings = OffsetSearch {
        contact_angle_ratio_rad_per_mm: match config.estimator.contact {
            ContactModel::Linear => 0.0,
            ContactModel::Profile => config.estimator.profile.contact_angle_ratio_rad_per_mm,
        },
        ..OffsetSearch::default()
    };
    let found = search_record_offset(&rows, &record, &config.vehicle, &settings).map_err(|e| {
        ToolError::Failed {
            context: format!("{}: track-record offset search", measurements.display()),
            source: e,
        }
    })?;
    if found.resolved && !found.significant() {
        messages.push(format!(
            "estimate: the track record's offset searched, {:+.3} ± {:.3} m, is within {} σ of \
             0 and is not applied (set `record_offset_m` in the config if it is known)",
            found.offset_m, found.sigma_m, OFFSET_SIGNIFICANCE
        ));
    } else if found.resolved {
        messages.push(format!(
            "estimate: the track record is offset by {:+.3} ± {:.3} m against the recording's \
             distance (searched; set `record_offset_m` in the config to fix it)",
            found.offset_m, found.sigma_m
        ));
    } else {
        messages.push(format!(
            "estimate: warning: the track record's offset could not be found ({}); it is taken \
             as 0 (set `record_offset_m` in the config if it is known)",
            found.reason
        ));
    }
    Ok(found.offset_to_use_m())
}

/// An error of a row's speed or distance, located at its line and field.
fn row_error(path: &Path, row: &MeasurementRow, e: models_rail::RailError) -> ToolError {
    match e {
        models_rail::RailError::InvalidParameter { field, message } => {
            ToolError::input(path, row.line as usize, Some(&field), message)
        }
        other => step_error(path, row, row.time_s, other),
    }
}

fn step_error(
    path: &Path,
    row: &MeasurementRow,
    time_s: f64,
    e: models_rail::RailError,
) -> ToolError {
    ToolError::Failed {
        context: format!(
            "{}:{}: filter step at t = {time_s} s",
            path.display(),
            row.line
        ),
        source: e,
    }
}
