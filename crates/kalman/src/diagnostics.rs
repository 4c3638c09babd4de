//! Per-step diagnostics and χ² consistency tests.
//!
//! Every filter step returns a [`StepReport`]: the normalised innovation
//! squared `NIS = dᵀ S⁻¹ d`, the Gaussian log-likelihood of the innovation
//! and, when a window is configured, the windowed NIS test.
//!
//! For a consistent filter NIS is χ²-distributed with as many degrees of
//! freedom as measurement components used; the average over N steps is
//! χ²(Σ dof)/N. [`chi_square_mean_bounds`] gives the two-sided bounds; the
//! same function serves NEES (dof = number of states).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::{KalmanError, Result, Scalar};

/// What one filter step reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct StepReport<T> {
    /// Number of completed steps, this one included.
    pub step: u64,
    /// Number of measurement components used (missing ones excluded).
    pub dof: usize,
    /// Normalised innovation squared `dᵀ S⁻¹ d` (0 when `dof == 0`).
    pub nis: T,
    /// `ln N(d; 0, S) = −½ (dof·ln 2π + ln det S + NIS)` (0 when `dof == 0`).
    pub log_likelihood: T,
    /// The windowed NIS test, if the filter has a window configured.
    pub nis_window: Option<WindowStatus>,
    /// Whether the covariance repair policy changed a covariance this step.
    pub covariance_repaired: bool,
    /// Whether the innovation gate bounded this step's update (its NIS
    /// exceeded the gate, so R was inflated and the parameters held; only
    /// [`SmallStaticJointEkf::with_innovation_gate`](crate::small::SmallStaticJointEkf::with_innovation_gate)
    /// sets it). Absent in reports serialised before the field existed.
    #[serde(default)]
    pub gated: bool,
}

/// Where a windowed average lies relative to its χ² bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Consistency {
    /// Fewer steps than the window length seen so far.
    Filling,
    /// Inside the bounds.
    Inside,
    /// Above the upper bound: innovations larger than the filter believes
    /// (too small Q or R, model error, divergence).
    AboveUpper,
    /// Below the lower bound: the filter is too pessimistic.
    BelowLower,
}

/// The windowed NIS test of one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowStatus {
    /// Σ NIS / Σ dof over the window (1 for a consistent filter).
    pub nis_per_dof: f64,
    /// Lower bound of `nis_per_dof` at the configured confidence.
    pub lower: f64,
    /// Upper bound of `nis_per_dof` at the configured confidence.
    pub upper: f64,
    /// The verdict.
    pub consistency: Consistency,
}

impl Default for WindowStatus {
    /// A window still filling, with no bounds yet.
    fn default() -> Self {
        Self {
            nis_per_dof: f64::NAN,
            lower: f64::NAN,
            upper: f64::NAN,
            consistency: Consistency::Filling,
        }
    }
}

fn nan_pair() -> (f64, f64) {
    (f64::NAN, f64::NAN)
}

impl WindowStatus {
    /// Whether the window flags divergence (average NIS above its bound).
    pub fn diverging(&self) -> bool {
        self.consistency == Consistency::AboveUpper
    }
}

/// Two-sided bounds for the mean of `samples` independent χ²(`dof`) values.
///
/// Returns `(lower, upper)` with `P(lower ≤ mean ≤ upper) = confidence`:
/// the mean is χ²(dof·samples)/samples.
///
/// ```
/// // 100 runs, 2 states: 95 % bounds of the average NEES.
/// let (lo, hi) = kalman::chi_square_mean_bounds(2, 100, 0.95).unwrap();
/// assert!((lo - 1.63).abs() < 0.01 && (hi - 2.41).abs() < 0.01);
/// ```
pub fn chi_square_mean_bounds(dof: usize, samples: usize, confidence: f64) -> Result<(f64, f64)> {
    let total = dof * samples;
    if total == 0 {
        return Err(KalmanError::InvalidConfig {
            field: "dof",
            message: "need at least one degree of freedom".into(),
        });
    }
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(KalmanError::InvalidConfig {
            field: "confidence",
            message: format!("must lie in (0, 1), got {confidence}"),
        });
    }
    let dist = ChiSquared::new(total as f64).map_err(|e| KalmanError::InvalidConfig {
        field: "dof",
        message: e.to_string(),
    })?;
    let tail = 0.5 * (1.0 - confidence);
    let n = samples as f64;
    Ok((dist.inverse_cdf(tail) / n, dist.inverse_cdf(1.0 - tail) / n))
}

/// Configuration of the windowed NIS test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NisWindowConfig {
    /// Number of steps in the window.
    pub length: usize,
    /// Two-sided confidence of the bounds (e.g. 0.95).
    pub confidence: f64,
}

impl NisWindowConfig {
    /// A window of `length` steps at 95 % confidence.
    pub fn new(length: usize) -> Self {
        Self {
            length,
            confidence: 0.95,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if self.length == 0 {
            return Err(KalmanError::InvalidConfig {
                field: "nis_window.length",
                message: "must be at least 1".into(),
            });
        }
        chi_square_mean_bounds(1, 1, self.confidence).map(|_| ())
    }
}

/// The running windowed NIS test: a fixed ring buffer, no allocation per step.
///
/// Equality compares the window's contents, not the cached bounds derived
/// from them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NisMonitor {
    config: NisWindowConfig,
    nis: Vec<f64>,
    dof: Vec<usize>,
    head: usize,
    filled: usize,
    sum_nis: f64,
    sum_dof: usize,
    // Derived values, recomputed after a restore (they may hold NaN, which
    // JSON cannot carry).
    #[serde(skip)]
    cached_for_dof: usize,
    #[serde(skip, default = "nan_pair")]
    cached_bounds: (f64, f64),
    #[serde(skip)]
    last: WindowStatus,
}

impl PartialEq for NisMonitor {
    fn eq(&self, other: &Self) -> bool {
        self.config == other.config
            && self.nis == other.nis
            && self.dof == other.dof
            && self.head == other.head
            && self.filled == other.filled
            && self.sum_nis.to_bits() == other.sum_nis.to_bits()
            && self.sum_dof == other.sum_dof
    }
}

impl NisMonitor {
    /// A monitor for the given window.
    pub fn new(config: NisWindowConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            nis: vec![0.0; config.length],
            dof: vec![0; config.length],
            head: 0,
            filled: 0,
            sum_nis: 0.0,
            sum_dof: 0,
            cached_for_dof: 0,
            cached_bounds: nan_pair(),
            last: WindowStatus::default(),
        })
    }

    /// The window configuration.
    pub fn config(&self) -> NisWindowConfig {
        self.config
    }

    /// Adds one step's NIS and degrees of freedom; returns the window status.
    pub fn push(&mut self, nis: f64, dof: usize) -> WindowStatus {
        let w = self.config.length;
        if self.filled == w {
            self.sum_nis -= self.nis[self.head];
            self.sum_dof -= self.dof[self.head];
        } else {
            self.filled += 1;
        }
        self.nis[self.head] = nis;
        self.dof[self.head] = dof;
        self.sum_nis += nis;
        self.sum_dof += dof;
        self.head = (self.head + 1) % w;
        // Re-sum once per window so rounding in the running sum cannot drift.
        if self.head == 0 {
            self.sum_nis = self.nis[..self.filled].iter().sum();
        }
        self.last = self.evaluate();
        self.last
    }

    /// The status after the last push.
    pub fn status(&self) -> WindowStatus {
        self.last
    }

    /// Checks a monitor that came from outside (a deserialised checkpoint):
    /// buffers of the window's length, the ring position and fill inside
    /// it, finite non-negative NIS and sums that match the buffers. A
    /// monitor that fails would index out of its buffers or underflow its
    /// degree-of-freedom count on the next push.
    ///
    /// Σ NIS is a running sum that is re-summed once per window, so it may
    /// differ from the buffer's sum by rounding; it is checked to be finite
    /// and non-negative only, and kept bit for bit (the checkpoint resumes
    /// exactly).
    pub(crate) fn check_consistent(&self) -> Result<()> {
        let w = self.config.length;
        let bad = |message: String| {
            Err(KalmanError::InvalidConfig {
                field: "checkpoint.nis_window",
                message,
            })
        };
        if self.nis.len() != w || self.dof.len() != w {
            return bad(format!(
                "buffers of {} NIS and {} dof values for a window of {w}",
                self.nis.len(),
                self.dof.len()
            ));
        }
        if self.head >= w || self.filled > w || (self.filled < w && self.head != self.filled) {
            return bad(format!(
                "ring position {} with {} of {w} filled",
                self.head, self.filled
            ));
        }
        if let Some(i) = self.nis.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad(format!(
                "NIS value {} at {i} is not finite and ≥ 0",
                self.nis[i]
            ));
        }
        let used = &self.dof[..self.filled];
        // A saturating sum: an absurd dof (as a hostile file may hold)
        // must not overflow here either.
        let sum_dof = used.iter().fold(0usize, |a, &d| a.saturating_add(d));
        if sum_dof != self.sum_dof {
            return bad(format!(
                "dof sum {} does not match the window's {sum_dof}",
                self.sum_dof
            ));
        }
        if !(self.sum_nis.is_finite() && self.sum_nis >= 0.0) {
            return bad(format!("NIS sum {} is not finite and ≥ 0", self.sum_nis));
        }
        Ok(())
    }

    fn evaluate(&mut self) -> WindowStatus {
        let filling = WindowStatus {
            nis_per_dof: if self.sum_dof == 0 {
                f64::NAN
            } else {
                self.sum_nis / self.sum_dof as f64
            },
            lower: f64::NAN,
            upper: f64::NAN,
            consistency: Consistency::Filling,
        };
        if self.filled < self.config.length || self.sum_dof == 0 {
            return filling;
        }
        if self.sum_dof != self.cached_for_dof {
            // Σ NIS ~ χ²(Σ dof), so Σ NIS / Σ dof has the bounds of the mean
            // of Σ dof χ²(1) samples. Cached: the quantiles cost more than a
            // filter step and Σ dof only changes when measurements go missing.
            match chi_square_mean_bounds(1, self.sum_dof, self.config.confidence) {
                Ok(b) => {
                    self.cached_bounds = b;
                    self.cached_for_dof = self.sum_dof;
                }
                Err(_) => return filling,
            }
        }
        let (lower, upper) = self.cached_bounds;
        let nis_per_dof = filling.nis_per_dof;
        let consistency = if nis_per_dof > upper {
            Consistency::AboveUpper
        } else if nis_per_dof < lower {
            Consistency::BelowLower
        } else {
            Consistency::Inside
        };
        WindowStatus {
            nis_per_dof,
            lower,
            upper,
            consistency,
        }
    }
}
