//! One estimation run on a simulated scenario, and its metrics (DESIGN.md
//! §8). A [`SimulatedRun`] holds the truth in memory (about 13 MB for the
//! paper's 45 s at 1 kHz) so a batch of estimators shares one simulation.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::conicity::{ConicityFunction, Method, nonlinearity_parameter};
use crate::contact::ContactTable;
use crate::estimator::{
    AlignmentRecord, ConicityEstimator, EstimatorConfig, EstimatorSetup, TrackGeometry,
};
use crate::simulator::envelope::RunningMax;
use crate::simulator::{ContactSpec, Sample, Scenario, Simulator};
use crate::track::RecordedGeometryRow;
use crate::vehicle::State;
use crate::{RailError, Result};

/// Relative band of "converged" (DESIGN.md §8: within 5 % of the truth).
pub const CONVERGENCE_BAND: f64 = 0.05;

/// Amplitude range over which Np is defined (EN 15302: 2 to 4 mm).
const NP_RANGE_M: (f64, f64) = (2e-3, 4e-3);

/// One decimated row of a run's time series (for plots and CSVs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeriesRow {
    /// Time (s).
    pub time_s: f64,
    /// Bogie distance (m).
    pub distance_m: f64,
    /// Conicity estimate.
    pub conicity: [f64; 2],
    /// Its standard deviation.
    pub conicity_std: [f64; 2],
    /// True conicity.
    pub conicity_true: [f64; 2],
    /// Estimated wheelset lateral displacement (m).
    pub lateral_displacement_m: [f64; 2],
    /// True wheelset lateral displacement (m).
    pub lateral_displacement_true_m: [f64; 2],
    /// Estimated lateral amplitude relative to the known alignment (m).
    pub amplitude_m: [f64; 2],
    /// True lateral amplitude (m).
    pub amplitude_true_m: [f64; 2],
    /// Estimated curvature (1/m).
    pub curvature_per_m: f64,
    /// True curvature at the bogie (1/m).
    pub curvature_true_per_m: f64,
    /// Estimated cant (rad).
    pub cant_rad: f64,
    /// True cant at the bogie (rad).
    pub cant_true_rad: f64,
    /// Active-steering reference of paper Eq. 36 (m).
    pub steering_reference_m: [f64; 2],
    /// Whether the windowed NIS test flags divergence.
    pub diverging: bool,
}

/// The metrics of one run (DESIGN.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Final conicity estimate.
    pub final_estimate: [f64; 2],
    /// Its standard deviation.
    pub final_std: [f64; 2],
    /// The true conicity at the end.
    pub final_true: [f64; 2],
    /// Time after which the estimate stays within 5 % of the truth (s);
    /// `None` if it does not end inside.
    pub convergence_time_s: [Option<f64>; 2],
    /// RMS of the conicity error over the run.
    pub rms_conicity: [f64; 2],
    /// RMS of the wheelset lateral displacement error (m).
    pub rms_lateral_displacement_m: [f64; 2],
    /// Largest |κ| estimated (1/m).
    pub max_curvature_estimate_per_m: f64,
    /// Largest |φ| estimated (rad).
    pub max_cant_estimate_rad: f64,
    /// Largest true |κ| (1/m).
    pub max_curvature_true_per_m: f64,
    /// Largest true |φ| (rad).
    pub max_cant_true_rad: f64,
    /// Largest |y_ref| of the active-steering reference of paper Eq. 36,
    /// `b0 r0 κ / λ`, computed from the estimates (m).
    pub max_steering_reference_m: [f64; 2],
    /// The same from the true curvature and conicity (m).
    pub max_steering_reference_true_m: [f64; 2],
    /// Np from the time-varying estimates (per mm): slope of the estimated
    /// conicity against the estimated amplitude over 2–4 mm (paper §5.2);
    /// `None` if the run does not visit that range.
    pub np_estimate_per_mm: Option<f64>,
    /// The same regression on the truth simulator's time-varying conicity
    /// against its true amplitude (per mm): what the method gives when
    /// neither input has an estimation error, so the difference to
    /// `np_true_per_mm` is the method's own bias (the sampled amplitudes
    /// are not spread evenly over 2–4 mm, and the function is not straight).
    pub np_from_truth_per_mm: Option<f64>,
    /// Fraction of the samples whose true amplitude lies in the Np range
    /// 2–4 mm, per wheelset (how much of the run the Np regression could
    /// use; 0 on the paper's curve scenario).
    pub np_range_fraction: [f64; 2],
    /// Np of the true conicity function (EN 15302, per mm); `None` for
    /// linear contact.
    pub np_true_per_mm: Option<f64>,
    /// Whether |final error| ≤ 2 σ (the filter's own standard deviation
    /// covers the actual error).
    pub final_error_covered: [bool; 2],
    /// |final error| / σ.
    pub final_normalised_error: [f64; 2],
    /// Fraction of the second half of the run with |error| ≤ 2 σ.
    pub coverage_fraction: [f64; 2],
    /// Fraction of steps the windowed NIS test flagged divergence.
    pub diverging_fraction: f64,
    /// Wall time of the estimator per step (ns).
    pub ns_per_step: f64,
    /// Number of steps.
    pub steps: usize,
    /// Set when the filter failed numerically (the run stops there; the
    /// metrics cover the steps before).
    pub failure: Option<RunFailure>,
}

/// Where and why a run's filter failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFailure {
    /// Time of the failing sample (s).
    pub time_s: f64,
    /// The filter's error.
    pub message: String,
}

/// A run's metrics and decimated time series.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// Metrics.
    pub metrics: RunMetrics,
    /// Time series, one row per `decimation` samples.
    pub series: Vec<SeriesRow>,
}

/// The nominal contact of a scenario: its conicity function (for paper
/// Eq. 35) and Np (EN 15302, kinematic method), for profile contact.
///
/// # Errors
/// Contact-geometry errors.
pub fn nominal_contact(scenario: &Scenario) -> Result<Option<(ConicityFunction, f64)>> {
    match &scenario.contact {
        ContactSpec::Linear { .. } => Ok(None),
        ContactSpec::Profile(spec) => {
            let table = ContactTable::s1002_60e1(spec.inclination, spec.gauge_mm)?;
            let np = nonlinearity_parameter(table.delta_r_function(), Method::Kinematic)?;
            Ok(Some((table.equivalent_conicity_fn().clone(), np)))
        }
    }
}

/// A simulated run held in memory, so that several estimators can be run on
/// the same truth (the simulation costs more than most estimators).
#[derive(Debug, Clone)]
pub struct SimulatedRun {
    /// The scenario simulated.
    pub scenario: Scenario,
    /// Every sample after t = 0 (the filter starts from the state at t = 0).
    pub samples: Vec<Sample>,
    /// The track-geometry record of the run (DESIGN.md §5 `recorded`).
    pub record: Vec<RecordedGeometryRow>,
    /// Each wheelset's truth contact table (`None` for linear contact).
    pub contact_tables: [Option<ContactTable>; 2],
}

impl SimulatedRun {
    /// The run's track-geometry record as the estimator configured by
    /// `config` uses it (smoothed as configured), for `recorded` geometry;
    /// `None` otherwise.
    ///
    /// # Errors
    /// Record errors (too few points for the smoother, non-finite values).
    pub fn alignment_record(&self, config: &EstimatorConfig) -> Result<Option<AlignmentRecord>> {
        match config.track_geometry {
            TrackGeometry::Recorded => {
                let s: Vec<f64> = self.record.iter().map(|r| r.distance_m).collect();
                let a: Vec<f64> = self.record.iter().map(|r| r.alignment_m).collect();
                Ok(Some(AlignmentRecord::for_config(&s, &a, config)?))
            }
            _ => Ok(None),
        }
    }

    /// Simulates `scenario`.
    ///
    /// # Errors
    /// Simulator errors.
    pub fn simulate(scenario: &Scenario) -> Result<Self> {
        let mut sim = Simulator::new(scenario)?;
        let record = sim.recorded_track_geometry()?;
        let mut samples = Vec::with_capacity(sim.sample_count());
        sim.next_sample()?; // t = 0
        while let Some(s) = sim.next_sample()? {
            samples.push(s);
        }
        let contact_tables = [0, 1].map(|i| sim.contact_table(i).cloned());
        Ok(Self {
            scenario: scenario.clone(),
            samples,
            record,
            contact_tables,
        })
    }
}

/// Simulates `scenario` and runs the estimator `config` on it, keeping
/// every `decimation`-th sample of the time series; see [`run_on`].
///
/// # Errors
/// Simulator, estimator and filter errors.
pub fn run_estimation(
    scenario: &Scenario,
    config: &EstimatorConfig,
    nominal: Option<&(ConicityFunction, f64)>,
    decimation: usize,
) -> Result<RunOutput> {
    run_on(
        &SimulatedRun::simulate(scenario)?,
        config,
        nominal,
        decimation,
    )
}

/// Runs the estimator `config` on a simulated run.
///
/// `nominal` is the scenario's nominal contact from [`nominal_contact`]
/// (passed in so a batch of runs computes it once): the conicity function
/// for paper Eq. 35 and the true Np.
///
/// # Errors
/// Estimator and filter errors.
pub fn run_on(
    run: &SimulatedRun,
    config: &EstimatorConfig,
    nominal: Option<&(ConicityFunction, f64)>,
    decimation: usize,
) -> Result<RunOutput> {
    let scenario = &run.scenario;
    let decimation = decimation.max(1);
    let record = run.alignment_record(config)?;
    let setup = EstimatorSetup {
        conicity_function: nominal.map(|(f, _)| f.clone()),
        alignment_record: record.clone(),
        ..EstimatorSetup::for_scenario(scenario)
    };
    let sample_period_s = setup.sample_period_s;
    let mut est = ConicityEstimator::new(config, setup)?;
    let window = (scenario.simulation.amplitude_window_m / (scenario.speed_mps * sample_period_s))
        .round()
        .max(1.0) as usize;
    let mut envelopes = [RunningMax::new(window), RunningMax::new(window)];
    let mut acc = Accumulator {
        b0_r0_m2: scenario.vehicle.b0_m * scenario.vehicle.r0_m,
        ..Accumulator::default()
    };
    let mut series = Vec::with_capacity(run.samples.len() / decimation + 1);
    let mut elapsed_s = 0.0;
    let total = run.samples.len();
    let l_w = scenario.vehicle.l_w_m;
    for s in &run.samples {
        let y = s.measurement.to_array();
        let u = match (config.track_geometry, &record) {
            (TrackGeometry::Exact, _) => s.truth.alignment_m,
            (TrackGeometry::Recorded, Some(rec)) => rec.at_wheelsets(s.distance_m, l_w)?,
            _ => [0.0, 0.0],
        };
        let started = Instant::now();
        let e = match est.step_with_alignment(&y, u) {
            Ok(e) => e,
            // A numerical failure of the filter ends the run but not the
            // batch: it is a result (the estimator is unchanged by the
            // failed step, so the metrics so far stand).
            Err(RailError::Filter(err)) if acc.steps > 0 => {
                acc.failure = Some(RunFailure {
                    time_s: s.time_s,
                    message: err.to_string(),
                });
                break;
            }
            Err(other) => return Err(other),
        };
        elapsed_s += started.elapsed().as_secs_f64();
        let amplitude = [
            envelopes[0].push((e.lateral_displacement_m[0] - u[0]).abs()),
            envelopes[1].push((e.lateral_displacement_m[1] - u[1]).abs()),
        ];
        let row = SeriesRow {
            time_s: s.time_s,
            distance_m: s.distance_m,
            conicity: e.conicity,
            conicity_std: e.conicity_std,
            conicity_true: s.truth.conicity_true,
            lateral_displacement_m: e.lateral_displacement_m,
            lateral_displacement_true_m: [
                s.truth.state[State::YW1.index()],
                s.truth.state[State::YW2.index()],
            ],
            amplitude_m: amplitude,
            amplitude_true_m: s.truth.amplitude_m,
            curvature_per_m: e.curvature_per_m,
            curvature_true_per_m: s.truth.curvature_per_m,
            cant_rad: e.cant_rad,
            cant_true_rad: s.truth.cant_rad,
            steering_reference_m: e.steering_reference_m,
            diverging: e.report.nis_window.is_some_and(|w| w.diverging()),
        };
        acc.push(&row, acc.steps >= total / 2);
        if acc.steps.is_multiple_of(decimation) {
            series.push(row);
        }
    }
    if acc.steps == 0 {
        return Err(RailError::invalid("duration_s", "the run has no samples"));
    }
    let metrics = acc.finish(nominal.map(|(_, np)| *np), elapsed_s);
    Ok(RunOutput { metrics, series })
}

/// Streaming accumulation of the metrics.
#[derive(Debug, Default)]
struct Accumulator {
    steps: usize,
    first_time_s: f64,
    last: Option<SeriesRow>,
    last_outside_s: [Option<f64>; 2],
    sq_conicity: [f64; 2],
    sq_displacement: [f64; 2],
    max_kappa: f64,
    max_phi: f64,
    max_kappa_true: f64,
    max_phi_true: f64,
    max_steering: [f64; 2],
    max_steering_true: [f64; 2],
    b0_r0_m2: f64,
    second_half_steps: usize,
    covered_steps: [usize; 2],
    diverging_steps: usize,
    np: [NpRegression; 2],
    np_truth: [NpRegression; 2],
    failure: Option<RunFailure>,
}

/// Least-squares slope of conicity against amplitude over the Np range.
#[derive(Debug, Default, Clone, Copy)]
struct NpRegression {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    min_x: f64,
    max_x: f64,
}

impl NpRegression {
    fn push(&mut self, amplitude_m: f64, conicity: f64) {
        if !(NP_RANGE_M.0..=NP_RANGE_M.1).contains(&amplitude_m) {
            return;
        }
        let x = amplitude_m * 1e3;
        if self.n == 0.0 {
            self.min_x = x;
            self.max_x = x;
        }
        self.n += 1.0;
        self.sx += x;
        self.sy += conicity;
        self.sxx += x * x;
        self.sxy += x * conicity;
        self.min_x = self.min_x.min(x);
        self.max_x = self.max_x.max(x);
    }

    /// The slope (per mm), if the samples span at least 1 mm of the range.
    fn slope(&self) -> Option<f64> {
        if self.n < 10.0 || self.max_x - self.min_x < 1.0 {
            return None;
        }
        let den = self.n * self.sxx - self.sx * self.sx;
        (den > 0.0).then(|| (self.n * self.sxy - self.sx * self.sy) / den)
    }

    /// The mean of the two wheelsets' slopes (or the one that exists).
    fn mean_slope(wheelsets: &[NpRegression; 2]) -> Option<f64> {
        match (wheelsets[0].slope(), wheelsets[1].slope()) {
            (Some(a), Some(b)) => Some(0.5 * (a + b)),
            (a, b) => a.or(b),
        }
    }
}

impl Accumulator {
    fn push(&mut self, r: &SeriesRow, second_half: bool) {
        if self.steps == 0 {
            self.first_time_s = r.time_s;
        }
        self.steps += 1;
        for i in 0..2 {
            let err = r.conicity[i] - r.conicity_true[i];
            if err.abs() > CONVERGENCE_BAND * r.conicity_true[i].abs() {
                self.last_outside_s[i] = Some(r.time_s);
            }
            self.sq_conicity[i] += err * err;
            let ey = r.lateral_displacement_m[i] - r.lateral_displacement_true_m[i];
            self.sq_displacement[i] += ey * ey;
            if second_half && err.abs() <= 2.0 * r.conicity_std[i] {
                self.covered_steps[i] += 1;
            }
            self.np[i].push(r.amplitude_m[i], r.conicity[i]);
            self.np_truth[i].push(r.amplitude_true_m[i], r.conicity_true[i]);
            self.max_steering[i] = self.max_steering[i].max(r.steering_reference_m[i].abs());
            let truth = self.b0_r0_m2 * r.curvature_true_per_m / r.conicity_true[i];
            if truth.is_finite() {
                self.max_steering_true[i] = self.max_steering_true[i].max(truth.abs());
            }
        }
        if second_half {
            self.second_half_steps += 1;
        }
        self.max_kappa = self.max_kappa.max(r.curvature_per_m.abs());
        self.max_phi = self.max_phi.max(r.cant_rad.abs());
        self.max_kappa_true = self.max_kappa_true.max(r.curvature_true_per_m.abs());
        self.max_phi_true = self.max_phi_true.max(r.cant_true_rad.abs());
        self.diverging_steps += usize::from(r.diverging);
        self.last = Some(*r);
    }

    fn finish(self, np_true: Option<f64>, elapsed_s: f64) -> RunMetrics {
        // `run_estimation` returns early for a run without steps.
        let last = self
            .last
            .unwrap_or_else(|| unreachable!("finish after at least one step"));
        let n = self.steps as f64;
        let per = |f: &dyn Fn(usize) -> f64| [f(0), f(1)];
        let error = |i: usize| (last.conicity[i] - last.conicity_true[i]).abs();
        // Got and stayed within the band: since the last sample outside it
        // (or from the start); never, if the run ends outside.
        let failed = self.failure.is_some();
        let convergence = |i: usize| {
            (!failed && error(i) <= CONVERGENCE_BAND * last.conicity_true[i].abs())
                .then(|| self.last_outside_s[i].unwrap_or(self.first_time_s))
        };
        let np_estimate = NpRegression::mean_slope(&self.np);
        let np_from_truth = np_true.and(NpRegression::mean_slope(&self.np_truth));
        RunMetrics {
            final_estimate: last.conicity,
            final_std: last.conicity_std,
            final_true: last.conicity_true,
            convergence_time_s: [convergence(0), convergence(1)],
            rms_conicity: per(&|i| (self.sq_conicity[i] / n).sqrt()),
            rms_lateral_displacement_m: per(&|i| (self.sq_displacement[i] / n).sqrt()),
            max_curvature_estimate_per_m: self.max_kappa,
            max_cant_estimate_rad: self.max_phi,
            max_curvature_true_per_m: self.max_kappa_true,
            max_cant_true_rad: self.max_phi_true,
            max_steering_reference_m: self.max_steering,
            max_steering_reference_true_m: self.max_steering_true,
            np_estimate_per_mm: np_estimate,
            np_from_truth_per_mm: np_from_truth,
            np_range_fraction: per(&|i| self.np_truth[i].n / n),
            np_true_per_mm: np_true,
            final_error_covered: [0, 1].map(|i| error(i) <= 2.0 * last.conicity_std[i]),
            final_normalised_error: per(&|i| {
                error(i) / last.conicity_std[i].max(f64::MIN_POSITIVE)
            }),
            coverage_fraction: per(&|i| {
                self.covered_steps[i] as f64 / self.second_half_steps.max(1) as f64
            }),
            diverging_fraction: self.diverging_steps as f64 / n,
            ns_per_step: elapsed_s / n * 1e9,
            steps: self.steps,
            failure: self.failure,
        }
    }
}
