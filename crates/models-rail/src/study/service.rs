//! One run of the profile estimator on a simulated scenario with profiled
//! (or Δr-table) contact, judged as issue 17 asks: tanγe(3 mm) against the
//! EN 15302 kinematic value of the truth's contact, Np against the truth's
//! Np, whether the reported 2σ covers the error, the time to within 8 %,
//! and how often the windowed NIS test flags divergence after 5 s.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::experiment::{RunFailure, SimulatedRun};
use crate::estimator::profile_functional::CURVE_AMPLITUDES_MM;
use crate::estimator::{
    ConicityEstimator, ContactModel, EstimatorConfig, EstimatorSetup, TrackGeometry,
    WheelsetProfile,
};
use crate::simulator::Scenario;
use crate::{RailError, Result};

/// The accuracy band of tanγe(3 mm): max(0.015, 8 %) of the truth.
pub fn tolerance(truth: f64) -> f64 {
    (0.08 * truth.abs()).max(0.015)
}

/// The Np band (1/mm).
pub const NP_TOLERANCE_PER_MM: f64 = 0.01;

/// The metrics of one wheelset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelsetMetrics {
    /// tanγe(3 mm) of the truth's contact (EN 15302 kinematic).
    pub truth: f64,
    /// Np of the truth's contact (1/mm).
    pub truth_np_per_mm: f64,
    /// Final tanγe(3 mm) estimate.
    pub estimate: f64,
    /// Its reported standard deviation (filter, representation and
    /// structural parts).
    pub std: f64,
    /// The filter's part of it.
    pub std_filter: f64,
    /// The representation's part.
    pub std_representation: f64,
    /// The structural part (`structural_sd` of the estimate).
    pub std_structural: f64,
    /// Final Np estimate (1/mm) and its σ.
    pub np_per_mm: f64,
    /// σ of Np.
    pub np_std: f64,
    /// (estimate − truth) / truth.
    pub relative_error: f64,
    /// |error| ≤ [`tolerance`].
    pub within_tolerance: bool,
    /// |error| ≤ 2σ.
    pub covered: bool,
    /// |error| ≤ 2σ without the structural part (the coverage the
    /// structural term was added for, reported beside it).
    pub covered_without_structural: bool,
    /// |Np error| ≤ 0.01/mm.
    pub np_within: bool,
    /// Time after which tanγe(3 mm) stays within 8 % of the truth (s).
    pub time_to_8_percent_s: Option<f64>,
    /// Visited amplitudes `[lo, hi]` (mm).
    pub visited_amplitude_mm: [f64; 2],
}

/// The metrics of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServiceMetrics {
    /// Leading and trailing wheelset.
    pub wheelsets: [WheelsetMetrics; 2],
    /// Fraction of the steps after the first 5 s on which the windowed NIS
    /// test of the whole innovation flags divergence.
    pub diverging_fraction_after_5s: f64,
    /// Fraction of the steps gated as outliers.
    pub gated_fraction: f64,
    /// Track-loss resets.
    pub resets: u64,
    /// Wall time per step (ns), the periodic EN 15302 refresh included.
    pub ns_per_step: f64,
    /// Set when the filter failed numerically (the metrics are then those
    /// at the failure).
    pub failure: Option<RunFailure>,
}

/// One decimated point of the tanγe(3 mm) history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ServicePoint {
    /// Time (s).
    pub time_s: f64,
    /// tanγe(3 mm) of each wheelset.
    pub tan_gamma_e_3mm: [f64; 2],
    /// Its σ.
    pub std: [f64; 2],
}

/// A run's metrics, the final report of each wheelset and the history.
#[derive(Debug, Clone)]
pub struct ServiceOutput {
    /// Metrics.
    pub metrics: ServiceMetrics,
    /// The final report of each wheelset (conicity function, Δr).
    pub profiles: [WheelsetProfile; 2],
    /// The truth's conicity function at the report's amplitudes, each
    /// wheelset (NaN where it cannot be computed).
    pub truth_function: [Vec<f64>; 2],
    /// The tanγe(3 mm) history, decimated.
    pub series: Vec<ServicePoint>,
}

/// Runs the profile estimator (`config.contact` is set to `profile`) on a
/// simulated run with profiled or Δr-table contact; `decimation` thins the
/// history.
///
/// # Errors
/// [`RailError::InvalidParameter`] when the run's contact is linear (no
/// conicity function to compare with) or the configuration is invalid;
/// estimator errors other than a numerical failure (which is reported in
/// the metrics).
pub fn run_service(
    run: &SimulatedRun,
    config: &EstimatorConfig,
    decimation: usize,
) -> Result<ServiceOutput> {
    let scenario = &run.scenario;
    let config = EstimatorConfig {
        contact: ContactModel::Profile,
        ..config.clone()
    };
    let mut truth = [0.0; 2];
    let mut truth_np = [0.0; 2];
    let mut truth_function = [Vec::new(), Vec::new()];
    for i in 0..2 {
        let table = run.contact_tables[i].as_ref().ok_or_else(|| {
            RailError::invalid(
                "contact",
                "the service study needs profiled or Δr-table contact in the truth",
            )
        })?;
        let f = table.equivalent_conicity_fn();
        // The simulator's tanγe(3 mm) truth column is this same value.
        truth[i] = f.tan_gamma_e_mm(3.0);
        truth_np[i] = (f.tan_gamma_e_mm(4.0) - f.tan_gamma_e_mm(2.0)) / 2.0;
        truth_function[i] = CURVE_AMPLITUDES_MM
            .iter()
            .map(|&a| f.tan_gamma_e_mm(a))
            .collect();
    }
    let record = run.alignment_record(&config)?;
    let setup = EstimatorSetup {
        alignment_record: record.clone(),
        ..EstimatorSetup::for_scenario(scenario)
    };
    let mut est = ConicityEstimator::new(&config, setup)?;
    let l_w = scenario.vehicle.l_w_m;
    let decimation = decimation.max(1);
    let mut series = Vec::new();
    let mut last_outside_s: [Option<f64>; 2] = [Some(0.0); 2];
    let (mut after5, mut diverging) = (0usize, 0usize);
    let mut elapsed_s = 0.0;
    let mut failure = None;
    let mut steps = 0usize;
    for s in &run.samples {
        let u = match (config.track_geometry, &record) {
            (TrackGeometry::Exact, _) => s.truth.alignment_m,
            (TrackGeometry::Recorded, Some(rec)) => rec.at_wheelsets(s.distance_m, l_w)?,
            _ => [0.0, 0.0],
        };
        let started = Instant::now();
        let e = match est.step_with_alignment(&s.measurement.to_array(), u) {
            Ok(e) => e,
            Err(RailError::Filter(err)) if steps > 0 => {
                failure = Some(RunFailure {
                    time_s: s.time_s,
                    message: err.to_string(),
                });
                break;
            }
            Err(other) => return Err(other),
        };
        elapsed_s += started.elapsed().as_secs_f64();
        steps += 1;
        for i in 0..2 {
            if (e.tan_gamma_e_3mm[i] - truth[i]).abs() > 0.08 * truth[i].abs()
                || !e.tan_gamma_e_3mm[i].is_finite()
            {
                last_outside_s[i] = Some(s.time_s);
            }
        }
        if s.time_s > 5.0 {
            after5 += 1;
            diverging += usize::from(e.report.nis_window.is_some_and(|w| w.diverging()));
        }
        if steps.is_multiple_of(decimation) {
            series.push(ServicePoint {
                time_s: s.time_s,
                tan_gamma_e_3mm: e.tan_gamma_e_3mm,
                std: e.tan_gamma_e_3mm_std,
            });
        }
    }
    let end_s = run.samples.last().map_or(0.0, |s| s.time_s);
    let profile = est
        .profile()
        .ok_or_else(|| RailError::invalid("contact", "not a profile estimator"))?;
    let profiles = [profile.wheelset(0)?, profile.wheelset(1)?];
    let wheelsets = std::array::from_fn(|i| {
        let p = &profiles[i];
        let t = p.tan_gamma_e_3mm;
        let err = t.value - truth[i];
        WheelsetMetrics {
            truth: truth[i],
            truth_np_per_mm: truth_np[i],
            estimate: t.value,
            std: t.std,
            std_filter: t.std_filter,
            std_representation: t.std_representation,
            std_structural: t.std_structural,
            np_per_mm: p.np_per_mm.value,
            np_std: p.np_per_mm.std,
            relative_error: err / truth[i],
            within_tolerance: err.abs() <= tolerance(truth[i]),
            covered: err.abs() <= 2.0 * t.std,
            covered_without_structural: err.abs() <= 2.0 * t.std_filter.hypot(t.std_representation),
            np_within: (p.np_per_mm.value - truth_np[i]).abs() <= NP_TOLERANCE_PER_MM,
            // Stays within from the first sample after the last excursion,
            // if it ends inside.
            time_to_8_percent_s: match last_outside_s[i] {
                Some(t_out) if t_out >= end_s => None,
                Some(t_out) => Some(t_out),
                None => Some(0.0),
            },
            visited_amplitude_mm: p.visited_amplitude_mm,
        }
    });
    Ok(ServiceOutput {
        metrics: ServiceMetrics {
            wheelsets,
            diverging_fraction_after_5s: diverging as f64 / after5.max(1) as f64,
            gated_fraction: profile.gated_steps() as f64 / steps.max(1) as f64,
            resets: profile.resets(),
            ns_per_step: elapsed_s * 1e9 / steps.max(1) as f64,
            failure,
        },
        profiles,
        truth_function,
        series,
    })
}

/// The directory of the EN 15302 Annex E Δr tables the service study uses
/// (copies of the project's fixture, in this crate's `data/`).
pub const ANNEX_E_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/en15302-annex-e");

/// The cases of the service study (issue 17): 60 s of tangent at 250 km/h
/// on ERRI-low alignment with the recorded track geometry, the truth's
/// contact profiled or from a Δr table. The Annex E cases run at 250 km/h
/// too: their tanγe(3 mm) (0.13–0.26) lies well below the 0.49 at which
/// the vehicle's critical speed falls to 250 km/h (`conicity stability`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceCase {
    /// S1002 on 60E1, gauge 1435 mm, inclination 1:40.
    S1002In40,
    /// The same at 1:30.
    S1002In30,
    /// EN 15302 Annex E case E1 (symmetric).
    E1,
    /// Case E3 (symmetric, steps in Δr).
    E3,
    /// Case E5 (asymmetric, Δr(0) = 1 mm).
    E5,
    /// Case E9 (asymmetric).
    E9,
    /// S1002/60E1 1:40 on a vehicle that is not the nominal one: creep
    /// coefficients 1σ 20 %, suspension 10 %, masses 3 % (drawn per seed).
    VehicleUncertainty,
}

impl ServiceCase {
    /// Every case, in report order.
    pub const ALL: [ServiceCase; 7] = [
        ServiceCase::S1002In40,
        ServiceCase::S1002In30,
        ServiceCase::E1,
        ServiceCase::E3,
        ServiceCase::E5,
        ServiceCase::E9,
        ServiceCase::VehicleUncertainty,
    ];

    /// The case's name in reports and files.
    pub fn name(self) -> &'static str {
        match self {
            ServiceCase::S1002In40 => "s1002-60e1-1in40",
            ServiceCase::S1002In30 => "s1002-60e1-1in30",
            ServiceCase::E1 => "en15302-e1",
            ServiceCase::E3 => "en15302-e3",
            ServiceCase::E5 => "en15302-e5",
            ServiceCase::E9 => "en15302-e9",
            ServiceCase::VehicleUncertainty => "s1002-60e1-1in40-vehicle",
        }
    }

    /// The accuracy band of the case: max(0.015, 8 %) of the truth, 10 %
    /// for the vehicle-uncertainty case.
    pub fn tolerance(self, truth: f64) -> f64 {
        match self {
            ServiceCase::VehicleUncertainty => 0.10 * truth.abs(),
            _ => tolerance(truth),
        }
    }

    /// The scenario of the case with `seed`; the Annex E tables are read
    /// from `annex_e_dir` (normally [`ANNEX_E_DIR`]).
    ///
    /// # Errors
    /// A missing table file (named), scenario validation errors.
    ///
    /// ```
    /// use models_rail::study::service::{ANNEX_E_DIR, ServiceCase};
    /// let s = ServiceCase::E5.scenario(301, std::path::Path::new(ANNEX_E_DIR))?;
    /// assert_eq!(s.seed, 301);
    /// assert_eq!(s.duration_s, 60.0);
    /// assert_eq!(s.contact.model_name(), "delta_r");
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn scenario(self, seed: u64, annex_e_dir: &std::path::Path) -> Result<Scenario> {
        let contact = match self {
            ServiceCase::S1002In40 | ServiceCase::VehicleUncertainty => profile_contact(40.0),
            ServiceCase::S1002In30 => profile_contact(30.0),
            ServiceCase::E1 | ServiceCase::E3 | ServiceCase::E5 | ServiceCase::E9 => {
                let n = match self {
                    ServiceCase::E1 => 1,
                    ServiceCase::E3 => 3,
                    ServiceCase::E5 => 5,
                    _ => 9,
                };
                let path = annex_e_dir.join(format!("dr_E{n}.csv"));
                // TOML basic strings: escape the path.
                let quoted = toml::Value::String(path.display().to_string()).to_string();
                format!("[contact]\nmodel = \"delta_r\"\ntable = {quoted}\n")
            }
        };
        let uncertainty = match self {
            ServiceCase::VehicleUncertainty => {
                "[vehicle.uncertainty]\ncreep = 0.2\nsuspension = 0.1\nmass = 0.03\n"
            }
            _ => "",
        };
        let text = format!(
            "name = \"service-{name}\"\nspeed_kmh = 250.0\nseed = {seed}\nduration_s = 60.0\n\
             [[track.segments]]\ntype = \"tangent\"\nlength_m = 4500.0\n\
             [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\
             {contact}{uncertainty}",
            name = self.name()
        );
        Scenario::from_toml_str(&text, &format!("service case {}", self.name()))
    }
}

fn profile_contact(inclination: f64) -> String {
    format!(
        "[contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\n\
         inclination = {inclination}\ngauge_mm = 1435.0\n"
    )
}
