//! The paper's runs, reproduced and extended: which scenarios, which
//! estimators, how many seeds (the plan), and the per-configuration summary
//! of DESIGN.md §8 (means over seeds with `_std` companions).
//!
//! Groups of runs (`docs/results.md` explains each):
//!
//! | group | what | estimators | track geometry | discretisation |
//! |---|---|---|---|---|
//! | `paper` | the paper-faithful estimator, on every scenario | `dekf` | unknown | euler |
//! | `main` | the three filters with and without adaptive Q, initialised as in DESIGN.md §3 | all six | recorded | rk4 |
//! | `comparison` | every filter in every track-geometry mode and discretisation, tuned | all six | all three | both |
//! | `best` | the best estimator, tuned, on every scenario, the two added runs included | `jekf` | recorded | rk4 |
//!
//! One run is added to the paper's scenarios for Np (the slope of the
//! conicity function between 2 and 4 mm amplitude), because the
//! deterministic curve keeps the wheelsets within 0.6 mm of the centre
//! (docs/simulator.md) and never visits that range: [`NP_SCENARIO`]
//! (`curves-s1002-1in40-erri`), `curves-s1002-1in40` with the ERRI-low
//! alignment of the tangent scenarios (DESIGN.md §5).
//!
//! docs/results.md ("Np") gives the result.

use serde::{Deserialize, Serialize};

use super::experiment::RunMetrics;
use crate::Result;
use crate::estimator::{
    Discretisation, EstimatorConfig, FilterKind, InitialCovariance, ParameterPrediction,
    ProcessNoise, RecordFilter, TrackGeometry,
};
use crate::simulator::{ContactSpec, Scenario};
use crate::track::{ErriLevel, IrregularitySpec, Segment};

/// Name of the Np run: the curves with the ERRI-low lateral alignment.
pub const NP_SCENARIO: &str = "curves-s1002-1in40-erri";

/// Whether `name` is one of the runs added to the paper's scenarios
/// ([`NP_SCENARIO`]).
///
/// ```
/// use models_rail::study::paper::{NP_SCENARIO, is_added_scenario};
/// assert!(is_added_scenario(NP_SCENARIO));
/// assert!(!is_added_scenario("tangent-1in40"));
/// ```
pub fn is_added_scenario(name: &str) -> bool {
    name == NP_SCENARIO
}

/// A group of runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunGroup {
    /// The paper-faithful estimator.
    Paper,
    /// The issue's matrix with the paper's initialisation.
    Main,
    /// Track-geometry modes and discretisations compared.
    Comparison,
    /// The best estimator.
    Best,
}

/// One configuration of the plan, run on every seed.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedConfig {
    /// Scenario name (a key of [`PaperPlan::scenarios`]).
    pub scenario: String,
    /// The estimator.
    pub config: EstimatorConfig,
    /// The group.
    pub group: RunGroup,
}

/// The whole plan.
#[derive(Debug, Clone)]
pub struct PaperPlan {
    /// The scenarios, by name.
    pub scenarios: Vec<(String, Scenario)>,
    /// The configurations.
    pub configs: Vec<PlannedConfig>,
    /// The seeds (each seed drives irregularity, sensor and recording noise).
    pub seeds: Vec<u64>,
}

/// Options of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Number of seeds (the issue asks for at least 20).
    pub seeds: usize,
    /// A short run for tests: tangents cut to 10 s, the comparison group
    /// reduced to the recurrent dual and the joint EKF without adaptive Q.
    pub quick: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            seeds: 20,
            quick: false,
        }
    }
}

/// The tuned configuration (our choices, `docs/results.md`): physical
/// initial standard deviations, a conicity prior of ±0.1, a conicity
/// process noise of 0.01 % of the starting value per step, and the
/// excitation gate.
pub fn tuned(filter: FilterKind, adaptive_q: bool) -> EstimatorConfig {
    EstimatorConfig {
        filter,
        adaptive_q,
        ..EstimatorConfig::default()
    }
}

/// The paper's initialisation (DESIGN.md §3) for a filter.
pub fn paper_initialised(filter: FilterKind, adaptive_q: bool) -> EstimatorConfig {
    let paper = EstimatorConfig::paper();
    EstimatorConfig {
        filter,
        adaptive_q,
        discretisation: Discretisation::Rk4,
        track_geometry: TrackGeometry::Recorded,
        initial_covariance: InitialCovariance::Paper,
        initial_state_variance: paper.initial_state_variance,
        initial_conicity_variance: paper.initial_conicity_variance,
        conicity_noise_fraction: paper.conicity_noise_fraction,
        excitation_gate: paper.excitation_gate,
        ..EstimatorConfig::default()
    }
}

/// Sets the scenario-dependent parts of a configuration.
///
/// - The starting conicity: 0.150 on the linearised tangents, 0.23 with
///   profiles (the paper's values).
/// - The parameter prediction: Eq. 33 (constant) for linear contact; for
///   profiles the paper's Eq. 35 in the `paper` and `main` groups, and for
///   the tuned groups a random walk ten times faster than on the tangents
///   (the conicity of a profiled wheelset follows its amplitude), because
///   Eq. 35 with the steep nominal function of S1002/60E1 (0.11 → 0.68
///   between 0.1 and 0.3 mm) turns noise in ẏ into conicity jumps
///   (`docs/results.md`).
/// - Curvature and cant noise for a curved layout when the configuration
///   has the defaults: they change by 3.5e-4 1/m and 0.107 rad over a 3.6 s
///   transition; random walks of 1e-9 (1/m)²/s and 1e-4 rad²/s follow
///   that within a few percent, and densities much larger than that let
///   the 17 Hz limit cycle of the leading wheelset in the arc
///   (docs/simulator.md) into the estimates. Ten times less curvature
///   noise, 1e-10 (1/m)²/s, is too slow at the curve exit: with the
///   conicity held by the excitation gate, the curvature error is taken up
///   by a bogie yaw ramp and the estimated displacements run off to metres
///   (`docs/results.md`; test `curves_estimates_stay_on_the_track`).
pub fn for_scenario(
    mut config: EstimatorConfig,
    scenario: &Scenario,
    group: RunGroup,
) -> EstimatorConfig {
    match scenario.contact {
        ContactSpec::Linear { .. } => {
            config.initial_conicity = [0.15, 0.15];
            config.parameter_prediction = ParameterPrediction::Constant;
        }
        ContactSpec::Profile(_) => {
            config.initial_conicity = [0.23, 0.23];
            match group {
                RunGroup::Paper | RunGroup::Main => {
                    config.parameter_prediction = ParameterPrediction::ConicitySlope;
                }
                RunGroup::Comparison | RunGroup::Best => {
                    config.parameter_prediction = ParameterPrediction::Constant;
                    config.conicity_noise_fraction *= 10.0;
                    config.conicity_bounds = [0.05, 0.8];
                }
            }
        }
    }
    // A scenario without irregularity records pure noise: the Wiener
    // smoother then has no signal to match and smooths down to its lowest
    // cut-off (12.6 m), and the slowly varying noise it leaves is taken up
    // by the filter as curvature (the curve scenario's largest curvature
    // estimate 6–9 % high in seeds 1–8, against 3–5 % with the Gaussian
    // kernel; docs/estimator.md), so such a scenario keeps the Gaussian
    // kernel.
    if scenario.irregularity.is_none() {
        config.record_filter = RecordFilter::Gaussian;
    }
    let curved = scenario
        .layout
        .segments()
        .iter()
        .any(|seg| !matches!(seg, Segment::Tangent { .. }));
    let defaults = ProcessNoise::default();
    if curved {
        if config.process_noise.curvature == defaults.curvature {
            config.process_noise.curvature = 1e-9;
        }
        if config.process_noise.cant == defaults.cant {
            config.process_noise.cant = 1e-4;
        }
    }
    config
}

/// The plan of `conicity paper`.
///
/// # Errors
/// Scenario errors (the shipped scenarios are valid).
pub fn paper_plan(options: PlanOptions) -> Result<PaperPlan> {
    let mut scenarios = Vec::new();
    for name in Scenario::PAPER_NAMES {
        let mut s = Scenario::paper(name)?;
        if options.quick && matches!(s.contact, ContactSpec::Linear { .. }) {
            s.duration_s = s.duration_s.min(10.0);
        }
        scenarios.push((name.to_owned(), s));
    }
    {
        let mut run = Scenario::paper("curves-s1002-1in40")?;
        run.name = NP_SCENARIO.to_owned();
        run.description =
            "curves-s1002-1in40 with the ERRI-low lateral alignment (the Np run)".to_owned();
        run.irregularity = Some(IrregularitySpec::new(ErriLevel::Low));
        scenarios.push((NP_SCENARIO.to_owned(), run));
    }

    let mut configs = Vec::new();
    let mut add = |scenario: &str, s: &Scenario, config: EstimatorConfig, group| {
        configs.push(PlannedConfig {
            scenario: scenario.to_owned(),
            config: for_scenario(config, s, group),
            group,
        });
    };
    let filters = FilterKind::ALL;
    for (name, s) in &scenarios {
        // The paper-faithful estimator on every scenario (the issue asks
        // for it whatever it gives); the paper's initialisation matrix on
        // the paper's scenarios.
        let mut paper = EstimatorConfig::paper();
        paper.filter = FilterKind::Dekf;
        add(name, s, paper, RunGroup::Paper);
        if !is_added_scenario(name) {
            for f in filters {
                for aq in [false, true] {
                    add(name, s, paper_initialised(f, aq), RunGroup::Main);
                }
            }
        }
        let tangent = matches!(s.contact, ContactSpec::Linear { .. });
        if tangent {
            for f in filters {
                for aq in [false, true] {
                    if options.quick && (aq || f == FilterKind::Dekf) {
                        continue;
                    }
                    for g in [
                        TrackGeometry::Unknown,
                        TrackGeometry::Exact,
                        TrackGeometry::Recorded,
                    ] {
                        for d in [Discretisation::Euler, Discretisation::Rk4] {
                            let mut c = tuned(f, aq);
                            c.track_geometry = g;
                            c.discretisation = d;
                            add(name, s, c, RunGroup::Comparison);
                        }
                    }
                }
            }
        }
        add(name, s, tuned(FilterKind::Jekf, false), RunGroup::Best);
    }
    Ok(PaperPlan {
        scenarios,
        configs,
        seeds: (1..=options.seeds.max(1) as u64).collect(),
    })
}

/// Mean and sample standard deviation.
fn mean_std(values: &[f64]) -> (f64, Option<f64>) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let std = (values.len() > 1)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    (mean, std)
}

fn pair(values: &[[f64; 2]]) -> ([f64; 2], Option<[f64; 2]>) {
    let (m0, s0) = mean_std(&values.iter().map(|v| v[0]).collect::<Vec<_>>());
    let (m1, s1) = mean_std(&values.iter().map(|v| v[1]).collect::<Vec<_>>());
    ([m0, m1], s0.zip(s1).map(|(a, b)| [a, b]))
}

/// The summary of one configuration over its seeds: the `runs` entries of
/// `summary.json` (DESIGN.md §8 names, means over seeds, `_std` companions
/// when there is more than one seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Estimator name (`dekf`, `dekf-recurrent`, `jekf`, with `+aq`).
    pub estimator: String,
    /// Track geometry known to the estimator.
    pub track_geometry: String,
    /// Discretisation.
    pub discretisation: String,
    /// Group of runs (`paper`, `main`, `comparison`, `best`).
    pub group: RunGroup,
    /// Initialisation and noise: `paper` (DESIGN.md §3) or `tuned`.
    pub tuning: String,
    /// Number of seeds.
    pub seeds: usize,
    /// The true conicity at the end of the run (mean over seeds).
    pub true_conicity: [f64; 2],
    /// Starting conicity.
    pub initial_conicity: [f64; 2],
    /// Final estimate.
    pub final_estimate: [f64; 2],
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_estimate_std: Option<[f64; 2]>,
    /// The filter's own final standard deviation (mean over seeds).
    pub final_filter_std: [f64; 2],
    /// Mean time to get and stay within 5 % (s); null if some seed never did.
    pub convergence_time_s: [Option<f64>; 2],
    /// Its spread over seeds (when every seed converged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub convergence_time_s_std: Option<[Option<f64>; 2]>,
    /// Seeds that converged, per wheelset.
    pub converged_seeds: [usize; 2],
    /// RMS conicity error over the run.
    pub rms_conicity: [f64; 2],
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_conicity_std: Option<[f64; 2]>,
    /// RMS error of the wheelset lateral displacement (m).
    pub rms_lateral_displacement_m: [f64; 2],
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_lateral_displacement_m_std: Option<[f64; 2]>,
    /// Largest |κ| estimated (1/m).
    pub max_curvature_estimate_per_m: f64,
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_curvature_estimate_per_m_std: Option<f64>,
    /// Largest |φ| estimated (rad).
    pub max_cant_estimate_rad: f64,
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_cant_estimate_rad_std: Option<f64>,
    /// Largest true |κ| and |φ| of the scenario.
    pub max_curvature_true_per_m: f64,
    /// Largest true |φ|.
    pub max_cant_true_rad: f64,
    /// Largest active-steering reference of paper Eq. 36 from the
    /// estimates, `b0 r0 κ / λ` (m).
    pub max_steering_reference_m: [f64; 2],
    /// The same from the true curvature and conicity (m).
    pub max_steering_reference_true_m: [f64; 2],
    /// Np from the time-varying estimates (per mm); null where no seed
    /// visited 2–4 mm.
    pub np_estimate_per_mm: Option<f64>,
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub np_estimate_per_mm_std: Option<f64>,
    /// The same regression on the truth's time-varying conicity and
    /// amplitude (per mm, mean over seeds): the method's own bias.
    pub np_from_truth_per_mm: Option<f64>,
    /// Fraction of the samples with the true amplitude in 2–4 mm, per
    /// wheelset (mean over seeds).
    pub np_range_fraction: [f64; 2],
    /// Np of the true conicity function (per mm); null for linear contact.
    pub np_true_per_mm: Option<f64>,
    /// Fraction of seeds whose final error is within 2 σ of the filter.
    pub coverage: [f64; 2],
    /// Fraction of steps with the windowed NIS test flagging divergence.
    pub diverging_fraction: f64,
    /// Seeds whose filter failed numerically (their metrics cover the run
    /// up to the failure).
    pub failed_seeds: usize,
    /// Estimator cost per step (ns, wall time, mean over seeds).
    pub ns_per_step: f64,
    /// Its spread over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ns_per_step_std: Option<f64>,
}

impl RunSummary {
    /// Summarises the metrics of one configuration over its seeds
    /// (`metrics` must not be empty).
    pub fn new(planned: &PlannedConfig, tuning: &str, metrics: &[RunMetrics]) -> Self {
        let c = &planned.config;
        let get2 =
            |f: &dyn Fn(&RunMetrics) -> [f64; 2]| pair(&metrics.iter().map(f).collect::<Vec<_>>());
        let get1 =
            |f: &dyn Fn(&RunMetrics) -> f64| mean_std(&metrics.iter().map(f).collect::<Vec<_>>());
        let (final_estimate, final_estimate_std) = get2(&|m| m.final_estimate);
        let (rms_conicity, rms_conicity_std) = get2(&|m| m.rms_conicity);
        let (rms_y, rms_y_std) = get2(&|m| m.rms_lateral_displacement_m);
        let (kmax, kmax_std) = get1(&|m| m.max_curvature_estimate_per_m);
        let (pmax, pmax_std) = get1(&|m| m.max_cant_estimate_rad);
        let (ns, ns_std) = get1(&|m| m.ns_per_step);
        let mut convergence = [None, None];
        let mut convergence_std = [None, None];
        let mut converged = [0, 0];
        for i in 0..2 {
            let times: Vec<f64> = metrics
                .iter()
                .filter_map(|m| m.convergence_time_s[i])
                .collect();
            converged[i] = times.len();
            if times.len() == metrics.len() {
                let (m, s) = mean_std(&times);
                convergence[i] = Some(m);
                convergence_std[i] = s;
            }
        }
        let nps: Vec<f64> = metrics
            .iter()
            .filter_map(|m| m.np_estimate_per_mm)
            .collect();
        let (np_estimate, np_std) = if nps.is_empty() {
            (None, None)
        } else {
            let (m, s) = mean_std(&nps);
            (Some(m), s)
        };
        let np_truth: Vec<f64> = metrics
            .iter()
            .filter_map(|m| m.np_from_truth_per_mm)
            .collect();
        let np_from_truth = (!np_truth.is_empty()).then(|| mean_std(&np_truth).0);
        let seeds = metrics.len();
        let many = seeds > 1;
        RunSummary {
            scenario: planned.scenario.clone(),
            estimator: c.estimator_name(),
            track_geometry: c.track_geometry.name().to_owned(),
            discretisation: c.discretisation.name().to_owned(),
            group: planned.group,
            tuning: tuning.to_owned(),
            seeds,
            true_conicity: get2(&|m| m.final_true).0,
            initial_conicity: c.initial_conicity,
            final_estimate,
            final_estimate_std,
            final_filter_std: get2(&|m| m.final_std).0,
            convergence_time_s: convergence,
            convergence_time_s_std: many.then_some(convergence_std),
            converged_seeds: converged,
            rms_conicity,
            rms_conicity_std,
            rms_lateral_displacement_m: rms_y,
            rms_lateral_displacement_m_std: rms_y_std,
            max_curvature_estimate_per_m: kmax,
            max_curvature_estimate_per_m_std: kmax_std,
            max_cant_estimate_rad: pmax,
            max_cant_estimate_rad_std: pmax_std,
            max_curvature_true_per_m: get1(&|m| m.max_curvature_true_per_m).0,
            max_cant_true_rad: get1(&|m| m.max_cant_true_rad).0,
            max_steering_reference_m: get2(&|m| m.max_steering_reference_m).0,
            max_steering_reference_true_m: get2(&|m| m.max_steering_reference_true_m).0,
            np_estimate_per_mm: np_estimate,
            np_estimate_per_mm_std: np_std,
            np_from_truth_per_mm: np_from_truth,
            np_range_fraction: get2(&|m| m.np_range_fraction).0,
            np_true_per_mm: metrics[0].np_true_per_mm,
            coverage: get2(&|m| m.final_error_covered.map(|b| f64::from(u8::from(b)))).0,
            diverging_fraction: get1(&|m| m.diverging_fraction).0,
            failed_seeds: metrics.iter().filter(|m| m.failure.is_some()).count(),
            ns_per_step: ns,
            ns_per_step_std: ns_std,
        }
    }
}

/// The tuning label of a group.
pub fn tuning_of(group: RunGroup) -> &'static str {
    match group {
        RunGroup::Paper | RunGroup::Main => "paper",
        RunGroup::Comparison | RunGroup::Best => "tuned",
    }
}
