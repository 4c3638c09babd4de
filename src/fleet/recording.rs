//! One recording of a fleet estimated into its trend rows.

use std::path::Path;

use models_rail::study::experiment::CONVERGENCE_BAND;

use super::manifest::ManifestRow;
use super::trend::TrendRow;
use crate::config::EstimateConfig;
use crate::error::Result;
use crate::estimation::{Source, estimate_table_columns};

/// The estimates columns a fleet keeps in memory per recording (what the
/// trend needs: the conicity series for the convergence time, the final σ).
const KEPT: [&str; 5] = [
    "time_s",
    "conicity_1",
    "conicity_2",
    "conicity_1_std",
    "conicity_2_std",
];

/// The trend rows (leading, trailing) of the manifest row `row`, whose
/// paths are relative to `base` (the manifest's folder): the estimate of
/// `conicity estimate` with the row's track geometry and configuration.
/// Never fails: a recording that cannot be estimated gives two rows whose
/// `error` says why (the message `conicity estimate` would print) and
/// whose values are empty.
///
/// ```no_run
/// use conicity::fleet::{estimate_recording, read_manifest};
/// let path = std::path::Path::new("fleet/manifest.csv");
/// for row in read_manifest(path)? {
///     for t in estimate_recording(&row, path.parent().unwrap()) {
///         println!("{} {} {:?} ± {:?}", t.recording, t.wheelset, t.conicity, t.conicity_std);
///     }
/// }
/// # Ok::<(), conicity::error::ToolError>(())
/// ```
pub fn estimate_recording(row: &ManifestRow, base: &Path) -> Vec<TrendRow> {
    let blank = |wheelset: u8, error: String| TrendRow {
        vehicle: row.vehicle.clone(),
        bogie: row.bogie.clone(),
        date: row.date.clone(),
        recording: row.recording.clone(),
        wheelset,
        conicity: None,
        conicity_std: None,
        np_per_mm: None,
        converged_s: None,
        nis_flagged_fraction: None,
        error,
    };
    match estimate(row, base) {
        Ok(rows) => rows,
        Err(e) => {
            let text = e.to_string().replace('\n', " ");
            vec![blank(1, text.clone()), blank(2, text)]
        }
    }
}

fn estimate(row: &ManifestRow, base: &Path) -> Result<Vec<TrendRow>> {
    let config = match row.config_path(base) {
        Some(p) => EstimateConfig::from_file(&p)?,
        None => EstimateConfig::defaults()?,
    };
    let recording = row.recording_path(base);
    let geometry = row.track_geometry_path(base);
    let run = estimate_table_columns(
        Source::File(&recording),
        geometry.as_deref().map(Source::File),
        Some(&config),
        &KEPT,
    )?;
    let t = &run.estimates;
    let column = |name: &str| t.column(name).unwrap_or(&[]);
    let time = column("time_s");
    let steps = run.summary.steps.max(1) as f64;
    let flagged = run.summary.diverging_steps as f64 / steps;
    let json = run.summary_json.as_ref();
    Ok((0..2)
        .map(|i| {
            let series = column(KEPT[1 + i]);
            let std = column(KEPT[3 + i]).last().copied();
            let tan_gamma = json.and_then(|j| j.wheelsets.get(i));
            // The final value as the summary reports it (tanγe(3 mm) with
            // profile contact: null when not determined), else the last row's.
            let conicity = match tan_gamma {
                Some(w) => Some(w.tan_gamma_e_3mm),
                None => series.last().copied(),
            }
            .filter(|c| c.is_finite());
            let conicity_std = match tan_gamma {
                Some(w) => Some(w.tan_gamma_e_3mm_std),
                None => std,
            }
            .filter(|c| c.is_finite());
            TrendRow {
                vehicle: row.vehicle.clone(),
                bogie: row.bogie.clone(),
                date: row.date.clone(),
                recording: row.recording.clone(),
                wheelset: i as u8 + 1,
                conicity,
                conicity_std,
                np_per_mm: tan_gamma
                    .and_then(|w| w.np_per_mm)
                    .filter(|v| v.is_finite()),
                converged_s: converged_after_s(time, series),
                nis_flagged_fraction: Some(flagged),
                error: String::new(),
            }
        })
        .collect())
}

/// The time from the first sample after which `series` stayed within
/// [`CONVERGENCE_BAND`] (5 %) of its final value; `None` for an empty or
/// non-finite series. With no truth on recorded data, the final value
/// stands in for it (DESIGN.md §8 defines convergence against the truth).
///
/// ```
/// use conicity::fleet::converged_after_s;
/// let t = [0.0, 1.0, 2.0, 3.0, 4.0];
/// let c = [0.30, 0.10, 0.21, 0.195, 0.20];
/// assert_eq!(converged_after_s(&t, &c), Some(2.0)); // 0.10 is the last outside ±5 %
/// assert_eq!(converged_after_s(&t, &[0.2; 5]), Some(0.0));
/// ```
pub fn converged_after_s(time_s: &[f64], series: &[f64]) -> Option<f64> {
    let (&last, &t0) = (series.last()?, time_s.first()?);
    if !last.is_finite() {
        return None;
    }
    let band = CONVERGENCE_BAND * last.abs();
    // A NaN counts as outside.
    let outside = series
        .iter()
        .rposition(|c| (c - last).abs().is_nan() || (c - last).abs() > band);
    Some(match outside {
        Some(k) => time_s.get(k + 1).copied().unwrap_or(t0) - t0,
        None => 0.0,
    })
}
