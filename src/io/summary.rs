//! The estimate's summary JSON (`conicity estimate --summary FILE.json`):
//! per wheelset tanγe(3 mm), Np, the visited amplitudes, the conicity
//! function over 1–6 mm and Δr over ±6 mm, each with its standard
//! deviation, from the final estimate.
//!
//! With profile contact every value comes from the estimated Δr through the
//! EN 15302 kinematic code that `conicity geometry` uses. With linear
//! contact the model is a cone: tanγe is λ at every amplitude, Δr = 2λy,
//! and Np and the visited amplitudes are `null` (the linear model does not
//! estimate them).

use serde::Serialize;

use models_rail::estimator::ConicityEstimator;
use models_rail::estimator::profile_functional::CURVE_AMPLITUDES_MM;

use super::measurements::REQUIRED_MEASUREMENT_COLUMNS;
use crate::error::{Result, ToolError};

/// One point of the conicity function.
#[derive(Debug, Clone, Serialize)]
pub struct CurvePoint {
    /// Amplitude ŷ (mm).
    pub amplitude_mm: f64,
    /// tanγe(ŷ).
    pub tan_gamma_e: f64,
    /// Its standard deviation.
    pub std: f64,
}

/// One point of Δr.
#[derive(Debug, Clone, Serialize)]
pub struct DeltaRPoint {
    /// Lateral displacement relative to the rails (mm).
    pub y_mm: f64,
    /// Rolling-radius difference (mm).
    pub delta_r_mm: f64,
    /// Its standard deviation (mm).
    pub std: f64,
}

/// One wheelset's summary.
#[derive(Debug, Clone, Serialize)]
pub struct WheelsetSummary {
    /// 1 leading, 2 trailing.
    pub wheelset: usize,
    /// tanγe(3 mm).
    pub tan_gamma_e_3mm: f64,
    /// Its standard deviation.
    pub tan_gamma_e_3mm_std: f64,
    /// Np (1/mm); `null` with linear contact.
    pub np_per_mm: Option<f64>,
    /// Its standard deviation.
    pub np_per_mm_std: Option<f64>,
    /// `[lo, hi]` of the visited amplitudes (mm); `null` with linear contact.
    pub visited_amplitude_mm: Option<[f64; 2]>,
    /// tanγe(ŷ) at 1.0, 1.5, … 6.0 mm.
    pub conicity_function: Vec<CurvePoint>,
    /// Δr at −6 … 6 mm, every 0.5 mm.
    pub delta_r: Vec<DeltaRPoint>,
    /// Why the value is missing (`null` in the JSON) or should be read
    /// with care; `null` when neither ([`profile_note`]).
    pub note: Option<String>,
}

/// The percentile of the visited displacement (mm) that means "beyond the
/// estimator's histogram": the estimate left the rails' range.
const LOST_TRACK_MM: f64 = 11.95;

/// The note of a profile estimate: why tanγe(3 mm) is not determined, or
/// that the filter lost track on the way (the estimated displacement
/// relative to the rails beyond 11.9 mm on more than 0.5 % of the steps).
///
/// ```
/// use conicity::io::profile_note;
/// assert!(profile_note(f64::NAN, [3.0, 12.0]).unwrap().contains("not determined"));
/// assert!(profile_note(0.17, [3.0, 12.0]).unwrap().contains("lost track"));
/// assert_eq!(profile_note(0.17, [3.0, 5.5]), None);
/// ```
pub fn profile_note(tan_gamma_e_3mm: f64, visited_amplitude_mm: [f64; 2]) -> Option<String> {
    let lost = visited_amplitude_mm[1] >= LOST_TRACK_MM;
    let lost_text = "the estimated displacement relative to the rails was beyond 11.9 mm on \
                     more than 0.5 % of the steps: the filter lost track";
    if !tan_gamma_e_3mm.is_finite() {
        let mut note = "tanγe(3 mm) not determined: the estimated Δr gives no kinematic \
                        oscillation of 3 mm amplitude (EN 15302)"
            .to_string();
        if lost {
            note.push_str("; ");
            note.push_str(lost_text);
        }
        Some(note)
    } else if lost {
        Some(format!(
            "{lost_text} at least once; the value comes from the Δr learnt while on track: \
             judge it by its σ"
        ))
    } else {
        None
    }
}

/// One sensor's estimated bias.
#[derive(Debug, Clone, Serialize)]
pub struct SensorBias {
    /// The sensor, by its measurement column.
    pub sensor: &'static str,
    /// The bias (the column's unit: m/s² or rad/s).
    pub value: f64,
    /// Its standard deviation.
    pub std: f64,
}

/// The summary.
#[derive(Debug, Clone, Serialize)]
pub struct EstimateSummaryJson {
    /// `"linear"` or `"profile"`.
    pub contact: &'static str,
    /// Leading and trailing wheelset.
    pub wheelsets: Vec<WheelsetSummary>,
    /// The track record's offset applied (m; a feature at distance s of the
    /// recording was taken from the record at s + d): searched or
    /// configured; `null` without a track record.
    pub record_offset_m: Option<f64>,
    /// The sensors' estimated biases, in the order of the measurement
    /// columns; `null` unless `[estimator.profile] sensor_bias = true`.
    pub sensor_bias: Option<Vec<SensorBias>>,
}

/// The summary of the estimator's current estimate.
///
/// # Errors
/// [`ToolError::Failed`] if the EN 15302 evaluation fails.
pub fn summarise(estimator: &ConicityEstimator) -> Result<EstimateSummaryJson> {
    let contact = estimator.config().contact.name();
    let mut wheelsets = Vec::with_capacity(2);
    match estimator.profile() {
        Some(p) => {
            for i in 0..2 {
                let w = p.wheelset(i).map_err(|e| ToolError::Failed {
                    context: "summary".into(),
                    source: e,
                })?;
                wheelsets.push(WheelsetSummary {
                    wheelset: i + 1,
                    tan_gamma_e_3mm: w.tan_gamma_e_3mm.value,
                    tan_gamma_e_3mm_std: w.tan_gamma_e_3mm.std,
                    np_per_mm: Some(w.np_per_mm.value),
                    np_per_mm_std: Some(w.np_per_mm.std),
                    visited_amplitude_mm: Some(w.visited_amplitude_mm),
                    note: profile_note(w.tan_gamma_e_3mm.value, w.visited_amplitude_mm),
                    conicity_function: w
                        .conicity_function
                        .iter()
                        .map(|(a, r)| CurvePoint {
                            amplitude_mm: *a,
                            tan_gamma_e: r.value,
                            std: r.std,
                        })
                        .collect(),
                    delta_r: w
                        .delta_r
                        .iter()
                        .map(|&(y_mm, delta_r_mm, std)| DeltaRPoint {
                            y_mm,
                            delta_r_mm,
                            std,
                        })
                        .collect(),
                });
            }
        }
        None => {
            let lambda = estimator.conicity();
            let cov = estimator.conicity_covariance();
            for i in 0..2 {
                let sd = cov[(i, i)].max(0.0).sqrt();
                wheelsets.push(WheelsetSummary {
                    wheelset: i + 1,
                    tan_gamma_e_3mm: lambda[i],
                    tan_gamma_e_3mm_std: sd,
                    np_per_mm: None,
                    np_per_mm_std: None,
                    visited_amplitude_mm: None,
                    note: None,
                    conicity_function: CURVE_AMPLITUDES_MM
                        .iter()
                        .map(|&a| CurvePoint {
                            amplitude_mm: a,
                            tan_gamma_e: lambda[i],
                            std: sd,
                        })
                        .collect(),
                    delta_r: (-12..=12)
                        .map(|k| {
                            let y = f64::from(k) * 0.5;
                            DeltaRPoint {
                                y_mm: y,
                                delta_r_mm: 2.0 * lambda[i] * y,
                                std: 2.0 * y.abs() * sd,
                            }
                        })
                        .collect(),
                });
            }
        }
    }
    let sensor_bias = estimator.profile().and_then(|p| p.sensor_bias()).map(|b| {
        REQUIRED_MEASUREMENT_COLUMNS[1..]
            .iter()
            .zip(b)
            .map(|(&sensor, (value, std))| SensorBias { sensor, value, std })
            .collect()
    });
    Ok(EstimateSummaryJson {
        contact,
        wheelsets,
        record_offset_m: None,
        sensor_bias,
    })
}
