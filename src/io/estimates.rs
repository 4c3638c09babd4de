//! The estimates table (DESIGN.md §8), written one row per input sample:
//! a CSV, a Parquet file (same columns, all `Float64`) or columns in memory.
//!
//! Columns: `time_s`; every estimated state by its DESIGN.md §3 name
//! ([`State::csv_name`]) followed by `<name>_std`; `conicity_1`,
//! `conicity_1_std`, `conicity_2`, `conicity_2_std` (λ with linear contact,
//! tanγe(3 mm) with profile contact); `tan_gamma_e_3mm_1`,
//! `tan_gamma_e_3mm_1_std`, `tan_gamma_e_3mm_2`, `tan_gamma_e_3mm_2_std`
//! (EN 15302 at 3 mm: equal to λ with linear contact;
//! [`StepEstimate::tan_gamma_e_3mm`]);
//! `steering_reference_1_m`, `steering_reference_2_m` (paper Eq. 36);
//! `diverging` (1 while the windowed NIS test of the whole innovation flags
//! divergence, issue 7); `diverging_w1`, `diverging_w2` (the same test on
//! each wheelset's axle-box accelerometer, [`StepEstimate::diverging_wheelset`]);
//! `conicity_1_held`, `conicity_2_held` (1 while the excitation gate holds
//! that conicity, [`StepEstimate::conicity_held`]);
//! with `recorded` track geometry, the record-error states
//! `alignment_error_w1_m`, `alignment_error_w2_m` with their `_std`.

use std::io::Write;
use std::path::{Path, PathBuf};

use models_rail::estimator::{ConicityEstimator, StepEstimate, alignment_error_index};
use models_rail::vehicle::{N_STATES, State};

use super::atomic::AtomicFile;
use super::columns::ColumnTable;
use super::fields::fmt_f64;
use super::parquet_out::ParquetSink;
use super::rows::TableFormat;
use crate::error::{Result, ToolError};

/// Names of the record-error states (recorded track geometry).
const RECORD_ERROR_COLUMNS: [&str; 2] = ["alignment_error_w1_m", "alignment_error_w2_m"];

/// The columns of the estimates CSV; `record_errors` adds the record-error
/// states of `recorded` track geometry.
///
/// ```
/// let c = conicity::io::estimates_columns(false);
/// assert_eq!(&c[..3], ["time_s", "dyw1_mps", "dyw1_mps_std"]);
/// let tail = ["diverging", "diverging_w1", "diverging_w2", "conicity_1_held", "conicity_2_held"];
/// assert!(c.ends_with(&tail.map(String::from)));
/// ```
pub fn estimates_columns(record_errors: bool) -> Vec<String> {
    let mut c = vec!["time_s".to_owned()];
    for s in State::ALL {
        c.push(s.csv_name().to_owned());
        c.push(format!("{}_std", s.csv_name()));
    }
    for i in 1..=2 {
        c.push(format!("conicity_{i}"));
        c.push(format!("conicity_{i}_std"));
    }
    for i in 1..=2 {
        c.push(format!("tan_gamma_e_3mm_{i}"));
        c.push(format!("tan_gamma_e_3mm_{i}_std"));
    }
    c.push("steering_reference_1_m".into());
    c.push("steering_reference_2_m".into());
    for flag in [
        "diverging",
        "diverging_w1",
        "diverging_w2",
        "conicity_1_held",
        "conicity_2_held",
    ] {
        c.push(flag.into());
    }
    if record_errors {
        for name in RECORD_ERROR_COLUMNS {
            c.push(name.to_owned());
            c.push(format!("{name}_std"));
        }
    }
    c
}

/// Where the estimates go.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimatesSink {
    /// A CSV, under its temporary name until finished.
    Csv(PathBuf),
    /// A Parquet file (record batches of [`BATCH_ROWS`](super::BATCH_ROWS)
    /// rows, row groups of [`ROW_GROUP_ROWS`](super::ROW_GROUP_ROWS)),
    /// under its temporary name until finished.
    Parquet(PathBuf),
    /// Columns in memory ([`EstimatesWriter::finish`] returns them).
    Table,
    /// The named columns only, in memory, in that order.
    Columns(Vec<String>),
}

impl EstimatesSink {
    /// The sink for the file `path`: Parquet or CSV by its extension
    /// ([`super::TableFormat::of`]).
    ///
    /// ```
    /// use conicity::io::EstimatesSink;
    /// let p = std::path::Path::new("out.parquet");
    /// assert_eq!(EstimatesSink::file(p), EstimatesSink::Parquet(p.into()));
    /// ```
    pub fn file(path: &Path) -> EstimatesSink {
        match TableFormat::of(path) {
            TableFormat::Csv => EstimatesSink::Csv(path.to_owned()),
            TableFormat::Parquet => EstimatesSink::Parquet(path.to_owned()),
        }
    }
}

/// The sink, opened.
enum Out {
    Csv {
        out: AtomicFile,
        line: String,
    },
    Parquet(Box<ParquetSink>),
    /// The table and, for a selection, the row's value of each column.
    Table(ColumnTable, Option<Vec<usize>>),
}

impl std::fmt::Debug for Out {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Out::Csv { .. } => "Csv",
            Out::Parquet(_) => "Parquet",
            Out::Table(..) => "Table",
        })
    }
}

/// Streams estimates, one row per input sample, into a CSV, a Parquet file
/// or columns in memory ([`EstimatesSink`]); every sink gets the same
/// values (flags as 0 and 1, NaN as an empty field or a null).
#[derive(Debug)]
pub struct EstimatesWriter {
    out: Out,
    values: Vec<f64>,
    record_errors: bool,
    b0_r0_m2: f64,
    rows: u64,
}

impl EstimatesWriter {
    /// Starts the output (the CSV's header row); `record_errors` as in
    /// [`estimates_columns`]; `b0_r0_m2` the vehicle's b0·r0 for the steering
    /// reference of the initial row.
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file if it cannot be created.
    pub fn create(sink: EstimatesSink, record_errors: bool, b0_r0_m2: f64) -> Result<Self> {
        let columns = estimates_columns(record_errors);
        let out = match sink {
            EstimatesSink::Csv(path) => {
                let mut out = AtomicFile::create(&path)?;
                let mut line = columns.join(",");
                line.push('\n');
                write_csv(&mut out, &line)?;
                line.clear();
                Out::Csv { out, line }
            }
            EstimatesSink::Parquet(path) => Out::Parquet(Box::new(ParquetSink::new(
                AtomicFile::create(&path)?,
                &columns,
            )?)),
            EstimatesSink::Table => Out::Table(ColumnTable::with_columns(&columns, 1 << 12), None),
            EstimatesSink::Columns(names) => {
                let index = names
                    .iter()
                    .map(|n| {
                        columns
                            .iter()
                            .position(|c| c == n)
                            .ok_or_else(|| ToolError::Usage {
                                argument: "columns".into(),
                                message: format!("`{n}` is not an estimates column"),
                            })
                    })
                    .collect::<Result<Vec<usize>>>()?;
                let mut unique = index.clone();
                unique.sort_unstable();
                unique.dedup();
                if unique.len() != index.len() {
                    return Err(ToolError::Usage {
                        argument: "columns".into(),
                        message: "a column is named twice".into(),
                    });
                }
                Out::Table(ColumnTable::with_columns(&names, 1 << 12), Some(index))
            }
        };
        Ok(EstimatesWriter {
            out,
            values: Vec::with_capacity(columns.len()),
            record_errors,
            b0_r0_m2,
            rows: 0,
        })
    }

    /// Writes the estimator's current estimate at `time_s`; `step` is the
    /// result of the step that produced it (`None` for the initial estimate
    /// before any step: no divergence flag, steering reference from the
    /// initial state).
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub fn write(
        &mut self,
        time_s: f64,
        estimator: &ConicityEstimator,
        step: Option<&StepEstimate>,
    ) -> Result<()> {
        self.fill(time_s, estimator, step);
        self.rows += 1;
        match &mut self.out {
            Out::Csv { out, line } => {
                line.clear();
                for (i, &v) in self.values.iter().enumerate() {
                    if i > 0 {
                        line.push(',');
                    }
                    fmt_f64(line, v);
                }
                line.push('\n');
                write_csv(out, line)
            }
            Out::Parquet(p) => p.push(&self.values),
            Out::Table(t, None) => {
                for (i, &v) in self.values.iter().enumerate() {
                    t.push_value(i, v);
                }
                Ok(())
            }
            Out::Table(t, Some(index)) => {
                for (i, &k) in index.iter().enumerate() {
                    t.push_value(i, self.values[k]);
                }
                Ok(())
            }
        }
    }

    /// The row's values, in the order of [`estimates_columns`].
    fn fill(&mut self, time_s: f64, estimator: &ConicityEstimator, step: Option<&StepEstimate>) {
        let v = &mut self.values;
        v.clear();
        v.push(time_s);
        let x = estimator.state();
        for (i, &value) in x.iter().enumerate().take(N_STATES) {
            v.push(value);
            v.push(estimator.state_std(i));
        }
        let (conicity, conicity_std, steering, flags) = match step {
            Some(e) => (
                e.conicity,
                e.conicity_std,
                e.steering_reference_m,
                [
                    e.report.nis_window.is_some_and(|w| w.diverging()),
                    e.diverging_wheelset[0],
                    e.diverging_wheelset[1],
                    e.conicity_held[0],
                    e.conicity_held[1],
                ],
            ),
            None => {
                let th = estimator.conicity();
                let p = estimator.conicity_covariance();
                let kappa = x[State::KAPPA.index()];
                (
                    th,
                    [p[(0, 0)].max(0.0).sqrt(), p[(1, 1)].max(0.0).sqrt()],
                    [self.b0_r0_m2 * kappa / th[0], self.b0_r0_m2 * kappa / th[1]],
                    [false; 5],
                )
            }
        };
        for i in 0..2 {
            v.push(conicity[i]);
            v.push(conicity_std[i]);
        }
        let (t, t_std) = match step {
            Some(e) => (e.tan_gamma_e_3mm, e.tan_gamma_e_3mm_std),
            None => (conicity, conicity_std),
        };
        for i in 0..2 {
            v.push(t[i]);
            v.push(t_std[i]);
        }
        v.push(steering[0]);
        v.push(steering[1]);
        v.extend(flags.map(|f| if f { 1.0 } else { 0.0 }));
        if self.record_errors {
            for i in 0..2 {
                let k = alignment_error_index(i);
                v.push(x.get(k).copied().unwrap_or(f64::NAN));
                v.push(if k < estimator.state_dim() {
                    estimator.state_std(k)
                } else {
                    f64::NAN
                });
            }
        }
    }

    /// Data rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Completes the output: a file is flushed and renamed to its final
    /// name (`Ok(None)`); the in-memory sink returns its columns.
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub fn finish(self) -> Result<Option<ColumnTable>> {
        match self.out {
            Out::Csv { out, .. } => out.commit().map(|_| None),
            Out::Parquet(p) => p.finish().map(|_| None),
            Out::Table(t, _) => Ok(Some(t)),
        }
    }
}

fn write_csv(out: &mut AtomicFile, text: &str) -> Result<()> {
    out.write_all(text.as_bytes())
        .map_err(|e| ToolError::io(out.path().to_owned(), e))
}
