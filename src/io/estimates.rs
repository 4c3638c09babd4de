//! The estimates CSV (DESIGN.md §8), written one row per input sample.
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

use models_rail::estimator::{ConicityEstimator, StepEstimate, alignment_error_index};
use models_rail::vehicle::{N_STATES, State};

use super::atomic::AtomicFile;
use super::fields::fmt_f64;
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

/// Streams estimates into a CSV under a temporary name.
#[derive(Debug)]
pub struct EstimatesWriter {
    out: AtomicFile,
    line: String,
    record_errors: bool,
    b0_r0_m2: f64,
    rows: u64,
}

impl EstimatesWriter {
    /// Starts the file (header row); `record_errors` as in
    /// [`estimates_columns`]; `b0_r0_m2` the vehicle's b0·r0 for the steering
    /// reference of the initial row.
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub fn create(out: AtomicFile, record_errors: bool, b0_r0_m2: f64) -> Result<Self> {
        let mut w = EstimatesWriter {
            out,
            line: String::with_capacity(1024),
            record_errors,
            b0_r0_m2,
            rows: 0,
        };
        w.line = estimates_columns(record_errors).join(",");
        w.line.push('\n');
        w.flush_line()?;
        Ok(w)
    }

    fn flush_line(&mut self) -> Result<()> {
        let path = self.out.path().to_owned();
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|e| ToolError::io(path, e))?;
        self.line.clear();
        Ok(())
    }

    fn push(&mut self, v: f64) {
        self.line.push(',');
        fmt_f64(&mut self.line, v);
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
        self.line.clear();
        fmt_f64(&mut self.line, time_s);
        let x = estimator.state();
        for (i, &value) in x.iter().enumerate().take(N_STATES) {
            self.push(value);
            self.push(estimator.state_std(i));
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
            self.push(conicity[i]);
            self.push(conicity_std[i]);
        }
        let (t, t_std) = match step {
            Some(e) => (e.tan_gamma_e_3mm, e.tan_gamma_e_3mm_std),
            None => (conicity, conicity_std),
        };
        for i in 0..2 {
            self.push(t[i]);
            self.push(t_std[i]);
        }
        self.push(steering[0]);
        self.push(steering[1]);
        for flag in flags {
            self.line.push_str(if flag { ",1" } else { ",0" });
        }
        if self.record_errors {
            for i in 0..2 {
                let k = alignment_error_index(i);
                self.push(x.get(k).copied().unwrap_or(f64::NAN));
                self.push(if k < estimator.state_dim() {
                    estimator.state_std(k)
                } else {
                    f64::NAN
                });
            }
        }
        self.line.push('\n');
        self.rows += 1;
        self.flush_line()
    }

    /// Data rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Completes the file: flushes and renames it to its final name.
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub fn finish(self) -> Result<std::path::PathBuf> {
        self.out.commit()
    }
}
