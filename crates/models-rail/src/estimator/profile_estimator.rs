//! The estimator for profiled (real, worn) wheels: each wheelset's
//! rolling-radius difference Δr(y) on 33 knots over ±8 mm, the creep
//! scale, the contact-angle ratio and three suspension scales estimated
//! jointly with the 16 vehicle states by the fixed-size static-joint EKF;
//! the other suspension elements and the masses considered
//! (docs/estimator.md, "Profiled contact").
//!
//! # The schedule of one run
//!
//! 1. For `hold_s` every parameter is held while the states converge from
//!    their prior (a Δr learnt from unconverged states is learnt wrong).
//! 2. Then the estimated parameters are released, with the sensors'
//!    measurement noise multiplied by `release_damping`, decaying to 1 with
//!    time constant `release_time_s`: the first corrections of 66 knots at
//!    once would otherwise outrun the linearisation.
//! 3. Every step: a NIS above `innovation_gate` is an outlier of this model
//!    (a flange impact, a sensor glitch): the state is corrected with the
//!    noise scaled by NIS/gate and the parameters are not.
//! 4. A NIS above `reset_nis` is a loss of track: the state covariance is
//!    reset to the tracking filter's, as it was when the parameters were
//!    first released (cross-covariances with the parameters cleared), and
//!    the parameters are held for `rehold_s`. The sensor biases keep
//!    their own covariance (a lost track says nothing about the sensors).
//!
//! With `sensor_bias` four random-walk states carry each sensor's bias
//! (docs/estimator.md, "Sensor bias").
//!
//! Two centring states, each wheelset's displacement relative to the rails
//! low-passed with `centring_time_s`, are measured as zero with
//! `centring_sd_mm`: a weak prior that a wheelset runs about its rolling
//! centre on average. It anchors the one direction the sensors cannot see
//! (the vehicle and Δr shifted sideways together).

use faer::Mat;
use kalman::small::SmallStaticJointEkf;
use kalman::{JointEkfConfig, NisMonitor, NisWindowConfig, StepReport, diag};

use super::discrete::DiscreteModel;
use super::estimator_config::{EstimatorConfig, TrackGeometry};
use super::model::{AlignmentModel, N_MEASUREMENTS, alignment_error_index};
use super::profile_config::{KNOT_HALF_WIDTH_MM, KNOT_STEP_MM, ProfileSettings};
use super::profile_functional::{
    CURVE_AMPLITUDES_MM, ConicityJacobian, Reported, curve_index, np_weights,
};
use super::profile_model::{KnotGrid, ProfileConicityModel, ProfileLayout};
use super::profile_prior::{CONSIDERED_NUISANCE, ESTIMATED_NUISANCE, nuisance_order, prior};
use super::setup::{
    EstimatorSetup, initial_variances, process_noise_diagonal, push_wheelset_innovations,
};
use crate::vehicle::State;
use crate::{RailError, Result};

/// Parameters: 33 knots per wheelset, 5 estimated and 9 considered
/// nuisance parameters.
const P: usize = 80;
/// Measurement rows: the four sensors and the two centring rows.
const MM: usize = N_MEASUREMENTS + 2;
/// States with recorded track geometry: 16, two record errors, two
/// centring states.
const N_RECORDED: usize = 20;
/// States with exact track geometry: 16 and two centring states.
const N_EXACT: usize = 18;
/// The sensor-bias states, when estimated (before the centring states).
const N_BIAS: usize = N_MEASUREMENTS;

type Model = DiscreteModel<ProfileConicityModel>;
type RecordedFilter = SmallStaticJointEkf<f64, Model, N_RECORDED, P, { N_RECORDED + P }, MM>;
type ExactFilter = SmallStaticJointEkf<f64, Model, N_EXACT, P, { N_EXACT + P }, MM>;
type RecordedBiasFilter =
    SmallStaticJointEkf<f64, Model, { N_RECORDED + N_BIAS }, P, { N_RECORDED + N_BIAS + P }, MM>;
type ExactBiasFilter =
    SmallStaticJointEkf<f64, Model, { N_EXACT + N_BIAS }, P, { N_EXACT + N_BIAS + P }, MM>;

/// The fixed-size filter for the track geometry at hand, with or without
/// the sensor-bias states.
#[derive(Debug)]
enum Filter {
    Recorded(Box<RecordedFilter>),
    Exact(Box<ExactFilter>),
    RecordedBias(Box<RecordedBiasFilter>),
    ExactBias(Box<ExactBiasFilter>),
}

macro_rules! with_filter {
    ($self:expr, $f:ident => $e:expr) => {
        match $self {
            Filter::Recorded($f) => $e,
            Filter::Exact($f) => $e,
            Filter::RecordedBias($f) => $e,
            Filter::ExactBias($f) => $e,
        }
    };
}

/// The relative change of the running speed after which
/// [`ProfileEstimator::set_speed_mps`] rebuilds the model (0.1 %): the
/// creep damping then is off by at most 0.1 % and v²κ by 0.2 %, far inside
/// what is known of the creep coefficients (±30 %), and a run from 160 to
/// 250 km/h rebuilds it about 450 times (ln(250/160)/0.001).
pub const SPEED_TOLERANCE: f64 = 1e-3;

/// Bins of the visited-displacement histogram (0.1 mm over 0–12 mm).
const HISTOGRAM_BINS: usize = 120;
const HISTOGRAM_BIN_MM: f64 = 0.1;

/// Where the wheelset went: a histogram of its estimated displacement
/// relative to the rails (after the hold), for the visited amplitudes.
#[derive(Debug, Clone)]
struct Visited {
    counts: [u64; HISTOGRAM_BINS],
    sum_sq_mm2: f64,
    n: u64,
    n_inside: u64,
}

impl Visited {
    fn new() -> Self {
        Self {
            counts: [0; HISTOGRAM_BINS],
            sum_sq_mm2: 0.0,
            n: 0,
            n_inside: 0,
        }
    }

    fn push(&mut self, y_mm: f64) {
        if !y_mm.is_finite() {
            return;
        }
        let bin = ((y_mm.abs() / HISTOGRAM_BIN_MM) as usize).min(HISTOGRAM_BINS - 1);
        self.counts[bin] += 1;
        self.n += 1;
        // The RMS of the displacements inside the histogram only: a lost
        // track (estimates metres off) must not make the typical amplitude.
        if bin < HISTOGRAM_BINS - 1 {
            self.sum_sq_mm2 += y_mm * y_mm;
            self.n_inside += 1;
        }
    }

    /// `[√2 · RMS, 99.5th percentile of |y|]` (mm): the amplitude of a
    /// sinusoid with the motion's RMS (over |y| < 11.9 mm), and the
    /// largest excursions (12 mm meaning: beyond the histogram).
    fn amplitudes_mm(&self) -> [f64; 2] {
        if self.n == 0 {
            return [f64::NAN; 2];
        }
        let rms = (self.sum_sq_mm2 / self.n_inside.max(1) as f64).sqrt();
        let target = (0.995 * self.n as f64).ceil() as u64;
        let mut acc = 0;
        let mut hi = HISTOGRAM_BINS as f64 * HISTOGRAM_BIN_MM;
        for (b, &c) in self.counts.iter().enumerate() {
            acc += c;
            if acc >= target {
                hi = (b + 1) as f64 * HISTOGRAM_BIN_MM;
                break;
            }
        }
        [std::f64::consts::SQRT_2 * rms, hi]
    }
}

/// What the profile estimator reports for one wheelset.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelsetProfile {
    /// tanγe(3 mm) (EN 15302 kinematic) of the estimated Δr.
    pub tan_gamma_e_3mm: Reported,
    /// Np = (tanγe(4 mm) − tanγe(2 mm)) / 2 mm, 1/mm.
    pub np_per_mm: Reported,
    /// `[lo, hi]` of the visited amplitudes (mm): √2 × RMS of the
    /// estimated displacement relative to the rails, and its 99.5th
    /// percentile.
    pub visited_amplitude_mm: [f64; 2],
    /// tanγe at [`CURVE_AMPLITUDES_MM`] (1.0–6.0 mm).
    pub conicity_function: Vec<(f64, Reported)>,
    /// `(y_mm, Δr_mm, std_mm)` at the knots within ±6 mm.
    pub delta_r: Vec<(f64, f64, f64)>,
}

/// One step's results of the profile estimator (the per-row outputs; the
/// EN 15302 values are refreshed every `report_interval_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileStep {
    /// tanγe(3 mm) of each wheelset, as last refreshed.
    pub tan_gamma_e_3mm: [Reported; 2],
    /// Whether the parameters were held this step (start-up hold, or after
    /// a track-loss reset).
    pub held: bool,
    /// Whether the track-loss recovery reset the state this step.
    pub reset: bool,
    /// Per-wheelset windowed NIS divergence flags of the axle-box
    /// accelerometers.
    pub diverging_wheelset: [bool; 2],
    /// The filter's diagnostics.
    pub report: StepReport<f64>,
}

/// The profile estimator.
///
/// # Example
/// ```
/// use models_rail::estimator::{EstimatorConfig, EstimatorSetup, ProfileEstimator, TrackGeometry};
/// use models_rail::simulator::{Scenario, Simulator};
/// let mut scenario = Scenario::paper("tangent-1in40")?;
/// scenario.duration_s = 0.05;
/// let config = EstimatorConfig { track_geometry: TrackGeometry::Exact, ..Default::default() };
/// let mut est = ProfileEstimator::new(&config, EstimatorSetup::for_scenario(&scenario))?;
/// for sample in Simulator::new(&scenario)?.skip(1) {
///     let s = sample?;
///     est.step_with_alignment(&s.measurement.to_array(), s.truth.alignment_m)?;
/// }
/// // Still holding its prior, a cone of 0.15.
/// let w = est.wheelset(0)?;
/// assert!((w.tan_gamma_e_3mm.value - 0.15).abs() < 1e-3);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug)]
pub struct ProfileEstimator {
    settings: ProfileSettings,
    layout: ProfileLayout,
    filter: Filter,
    n: usize,
    /// The first of the sensor-bias states, if estimated.
    bias_first: Option<usize>,
    dt: f64,
    /// The running speed the model is built for (m/s).
    speed_mps: f64,
    /// The diagonal of the state process noise (the record errors' entries
    /// depend on the speed).
    q_x: Vec<f64>,
    geometry: TrackGeometry,
    /// The sensors' and centring rows' noise variances.
    r_base: [f64; MM],
    r_now: Mat<f64>,
    /// The state covariance of the tracking filter, taken when the
    /// parameters are first released (the states have converged, the
    /// parameters not yet moved): what the track-loss reset restores.
    p_x_tracking: Mat<f64>,
    /// What a reset restores: the tracking covariance with the sensor
    /// biases' current block (preallocated: a reset is part of a step).
    p_x_reset: Mat<f64>,
    tracking_taken: bool,
    estimated: [bool; P],
    frozen_all: [bool; P],
    frozen_considered: [bool; P],
    held: bool,
    rehold_until_s: f64,
    previous_alignment_m: Option<[f64; 2]>,
    wheelset_monitors: Option<[NisMonitor; 2]>,
    visited: [Visited; 2],
    report_every: u64,
    last: [Reported; 2],
    resets: u64,
    gated: u64,
    steps: u64,
}

/// One fixed-size filter, built and boxed in a stack frame of its own. The
/// filters keep their covariance and workspace inline (over 100 KB each at
/// N + P = 104), every move of one by value is a copy on the stack, and
/// building the four variants inside `ProfileEstimator::new` made its frame
/// overflow the 2 MiB stack of a worker thread (`conicity paper`).
#[inline(never)]
fn boxed<const N: usize, const Z: usize>(
    model: Model,
    config: JointEkfConfig<f64>,
    gate: f64,
) -> Result<Box<SmallStaticJointEkf<f64, Model, N, P, Z, MM>>> {
    Ok(Box::new(
        SmallStaticJointEkf::new(model, config)?.with_innovation_gate(gate)?,
    ))
}

/// The state covariance of the prior (its diagonal).
fn state_prior(config: &EstimatorConfig, model: &ProfileConicityModel) -> Vec<f64> {
    let n = model.state_dim();
    let mut p0 = initial_variances(config, n);
    if let AlignmentModel::RecordedWithError { sigma_m, .. } = model.alignment() {
        for i in 0..2 {
            p0[alignment_error_index(i)] = sigma_m * sigma_m;
        }
    }
    let s = &config.profile;
    for (sensor, sd) in bias_sd(s).into_iter().enumerate() {
        if let Some(k) = model.bias_index(sensor) {
            p0[k] = sd * sd;
        }
    }
    // The centring states (the last two): a 1 mm prior.
    for v in p0.iter_mut().skip(n - 2) {
        *v = 1e-6;
    }
    p0
}

/// The prior σ of each sensor's bias, in the order of the measurement.
fn bias_sd(s: &ProfileSettings) -> [f64; N_BIAS] {
    let (a, g) = (s.accel_bias_sd_mps2, s.gyro_bias_sd_radps);
    [a, a, g, a]
}

/// The random-walk intensity of each sensor's bias (per √s).
fn bias_walk(s: &ProfileSettings) -> [f64; N_BIAS] {
    let (a, g) = (
        s.accel_bias_walk_mps2_per_sqrt_s,
        s.gyro_bias_walk_radps_per_sqrt_s,
    );
    [a, a, g, a]
}

impl ProfileEstimator {
    /// Builds the estimator from the configuration (its `[estimator.profile]`
    /// settings, sensor and process noise, initial conicity as the prior
    /// cone) and the setup.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for invalid settings, for `unknown`
    /// track geometry (Δr acts on the displacement relative to the rails,
    /// which needs the alignment) or a missing record for `recorded`.
    pub fn new(config: &EstimatorConfig, setup: EstimatorSetup) -> Result<Self> {
        config.validate()?;
        let settings = config.profile;
        settings.validate()?;
        let dt = setup.checked_sample_period_s()?;
        let v = setup.speed_mps;
        let alignment = match config.track_geometry {
            TrackGeometry::Unknown => {
                return Err(RailError::invalid(
                    "estimator.track_geometry",
                    "profile contact needs the track geometry (`recorded` or `exact`): Δr acts \
                     on the displacement relative to the rails",
                ));
            }
            TrackGeometry::Exact => AlignmentModel::Input,
            TrackGeometry::Recorded => {
                let rec = setup.alignment_record.as_ref().ok_or_else(|| {
                    RailError::invalid(
                        "estimator.track_geometry",
                        "`recorded` track geometry needs a track-geometry record",
                    )
                })?;
                let e = rec.error_model();
                AlignmentModel::RecordedWithError {
                    tau_s: e.correlation_length_m / v,
                    sigma_m: e.sigma_m,
                }
            }
        };
        let grid = KnotGrid::uniform(KNOT_HALF_WIDTH_MM, KNOT_STEP_MM)?;
        let layout = ProfileLayout::new(grid, nuisance_order())?
            .with_free_centre_knot()
            .with_smoothing(settings.smoothing_mm)?;
        let mut model = ProfileConicityModel::new(&setup.vehicle, v, alignment, layout.clone())?;
        if settings.sensor_bias {
            model = model.with_bias_states()?;
        }
        let model = model.with_centring_states(settings.centring_time_s)?;
        let n = model.state_dim();

        let p0 = state_prior(config, &model);
        let mut q = process_noise_diagonal(config, dt);
        if let AlignmentModel::RecordedWithError { tau_s, sigma_m } = alignment {
            for _ in 0..2 {
                q.push(sigma_m * sigma_m * (1.0 - (-2.0 * dt / tau_s).exp()));
            }
        }
        q.resize(n, 0.0);
        for (sensor, w) in bias_walk(&settings).into_iter().enumerate() {
            if let Some(k) = model.bias_index(sensor) {
                q[k] = w * w * dt;
            }
        }
        let bias_first = model.bias_index(0);
        let model = DiscreteModel::new(model, config.discretisation);
        let (theta0, p_theta0) = prior(&layout, &settings, config.initial_conicity)?;
        let (sa, sg) = (
            config.sensor_noise.accel_mps2,
            config.sensor_noise.gyro_radps,
        );
        let c = settings.centring_sd_mm * 1e-3;
        let r_base = [sa * sa, sa * sa, sg * sg, sa * sa, c * c, c * c];
        let p_x0 = diag(&p0);
        let q_x = diag(&q);
        let window = (config.nis_window > 0).then(|| NisWindowConfig::new(config.nis_window));
        let mut jc = JointEkfConfig::new(
            vec![0.0; n],
            p_x0,
            q_x,
            diag(&r_base),
            theta0,
            p_theta0,
            Mat::zeros(P, P),
        );
        jc.nis_window = window;
        let gate = settings.innovation_gate;
        let recorded = matches!(alignment, AlignmentModel::RecordedWithError { .. });
        let mut filter = match (recorded, settings.sensor_bias) {
            (true, false) => Filter::Recorded(boxed(model, jc, gate)?),
            (false, false) => Filter::Exact(boxed(model, jc, gate)?),
            (true, true) => Filter::RecordedBias(boxed(model, jc, gate)?),
            (false, true) => Filter::ExactBias(boxed(model, jc, gate)?),
        };
        with_filter!(&mut filter, f => f.set_gate_holds_parameters(settings.gate_holds_parameters));
        let mut estimated = [false; P];
        let mut frozen_considered = [false; P];
        for nu in ESTIMATED_NUISANCE {
            if let Some(j) = layout.nuisance_param(nu) {
                estimated[j] = true;
            }
        }
        for e in estimated.iter_mut().take(2 * layout.free_knots()) {
            *e = true;
        }
        for nu in CONSIDERED_NUISANCE {
            if let Some(j) = layout.nuisance_param(nu) {
                frozen_considered[j] = true;
            }
        }
        let report_every = ((settings.report_interval_s / dt).round() as u64).max(1);
        let mut est = Self {
            settings,
            layout,
            filter,
            n,
            bias_first,
            dt,
            speed_mps: v,
            q_x: q,
            geometry: config.track_geometry,
            r_base,
            r_now: diag(&r_base),
            p_x_tracking: Mat::zeros(n, n),
            p_x_reset: Mat::zeros(n, n),
            tracking_taken: false,
            estimated,
            frozen_all: [true; P],
            frozen_considered,
            held: true,
            rehold_until_s: 0.0,
            previous_alignment_m: None,
            wheelset_monitors: match window {
                Some(w) => Some([NisMonitor::new(w)?, NisMonitor::new(w)?]),
                None => None,
            },
            visited: [Visited::new(), Visited::new()],
            report_every,
            last: [Reported::NAN; 2],
            resets: 0,
            gated: 0,
            steps: 0,
        };
        let frozen = est.frozen_all;
        with_filter!(&mut est.filter, f => f.set_frozen_params(&frozen))?;
        est.refresh()?;
        Ok(est)
    }

    /// Tells the estimator the running speed (m/s) for the steps that
    /// follow: the model is rebuilt at it ([`ProfileConicityModel::at_speed`])
    /// when it differs by more than [`SPEED_TOLERANCE`] from the speed the
    /// model was last built for, keeping the estimate, its covariance and
    /// the schedule; the record errors' process noise follows their
    /// correlation time. Returns whether the model was rebuilt.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `speed_mps` is positive and
    /// finite; the estimator is then unchanged.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::{EstimatorConfig, EstimatorSetup, ProfileEstimator, TrackGeometry};
    /// use models_rail::simulator::Scenario;
    /// let scenario = Scenario::paper("tangent-1in40")?;
    /// let config = EstimatorConfig { track_geometry: TrackGeometry::Exact, ..Default::default() };
    /// let mut est = ProfileEstimator::new(&config, EstimatorSetup::for_scenario(&scenario))?;
    /// assert_eq!(est.speed_mps(), 250.0 / 3.6);
    /// assert!(!est.set_speed_mps(250.05 / 3.6)?); // within 0.1 %: kept
    /// assert!(est.set_speed_mps(160.0 / 3.6)?);
    /// assert_eq!(est.speed_mps(), 160.0 / 3.6);
    /// assert!(est.set_speed_mps(0.0).is_err());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn set_speed_mps(&mut self, speed_mps: f64) -> Result<bool> {
        if !(speed_mps.is_finite() && speed_mps > 0.0) {
            return Err(RailError::invalid(
                "speed_mps",
                format!("must be positive and finite, got {speed_mps}"),
            ));
        }
        if (speed_mps - self.speed_mps).abs() <= SPEED_TOLERANCE * self.speed_mps {
            return Ok(false);
        }
        let model = with_filter!(&self.filter, f => {
            let m = f.model();
            DiscreteModel::new(m.continuous().at_speed(speed_mps)?, m.discretisation())
        });
        let mut q_x = self.q_x.clone();
        if let AlignmentModel::RecordedWithError { tau_s, sigma_m } = model.continuous().alignment()
        {
            for i in 0..2 {
                q_x[alignment_error_index(i)] =
                    sigma_m * sigma_m * (1.0 - (-2.0 * self.dt / tau_s).exp());
            }
        }
        let q = diag(&q_x);
        with_filter!(&mut self.filter, f => {
            f.set_state_process_noise(q.as_ref())?;
            f.replace_model(model)?;
        });
        self.q_x = q_x;
        self.speed_mps = speed_mps;
        Ok(true)
    }

    /// The running speed the model is built for (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// One step with the four sensors `[a_w1, a_w2, ω_b, a_b]` (NaN =
    /// missing) and the alignment at the two wheelsets at this sample (m).
    /// The prediction holds the alignment at the mean of the previous and
    /// this sample's, as [`ConicityEstimator`](super::ConicityEstimator).
    ///
    /// # Errors
    /// Filter errors; the estimator is then unchanged except for its
    /// schedule clock.
    pub fn step_with_alignment(
        &mut self,
        y: &[f64; N_MEASUREMENTS],
        alignment_m: [f64; 2],
    ) -> Result<ProfileStep> {
        let prev = self.previous_alignment_m.unwrap_or(alignment_m);
        let u = [
            0.5 * (prev[0] + alignment_m[0]),
            0.5 * (prev[1] + alignment_m[1]),
        ];
        let t = (self.steps + 1) as f64 * self.dt;
        let s = &self.settings;

        // The schedule: release after the hold, re-release after a reset.
        let mut held = self.held;
        if held && t >= s.hold_s && (self.rehold_until_s == 0.0 || t >= self.rehold_until_s) {
            held = false;
        }
        if held != self.held {
            let frozen = if held {
                self.frozen_all
            } else {
                self.frozen_considered
            };
            with_filter!(&mut self.filter, f => f.set_frozen_params(&frozen))?;
            self.held = held;
            if !held {
                self.rehold_until_s = 0.0;
                if !self.tracking_taken {
                    let p = &mut self.p_x_tracking;
                    with_filter!(&self.filter, f => p.copy_from(f.state_covariance()));
                    self.tracking_taken = true;
                }
            }
        }
        // The damped noise after the first release.
        let mut scale = if t >= s.hold_s {
            1.0 + (s.release_damping - 1.0) * (-(t - s.hold_s) / s.release_time_s).exp()
        } else {
            1.0
        };
        if scale < 1.0 + 1e-6 {
            scale = 1.0;
        }
        if scale != 1.0 || self.r_now[(0, 0)] != self.r_base[0] {
            for i in 0..N_MEASUREMENTS {
                self.r_now[(i, i)] = self.r_base[i] * scale;
            }
            let r = self.r_now.as_ref();
            with_filter!(&mut self.filter, f => f.set_measurement_noise(r))?;
        }

        let mut z = [0.0; MM];
        z[..N_MEASUREMENTS].copy_from_slice(y);
        let report = with_filter!(&mut self.filter, f => f.step(&u, self.dt, &z))?;
        self.previous_alignment_m = Some(alignment_m);
        self.steps += 1;
        self.gated += u64::from(report.gated);

        // Track-loss recovery.
        let mut reset = false;
        if self.tracking_taken
            && t > s.hold_s + 1.0
            && report.nis > s.reset_nis
            && (self.rehold_until_s == 0.0 || t >= self.rehold_until_s)
        {
            // The tracking covariance, not the prior: the prior's 5 mm and
            // 0.05 m/s let the first corrections after a reset throw the
            // state tens of millimetres off (seen on research seed 304: a
            // reset at −5 mm, −34 mm 0.4 s later), and the reset that was
            // to recover the track lost it.
            //
            // The sensor biases keep their own covariance, uncoupled from
            // the rest: losing the track says nothing about the sensors, and
            // reopening them at every reset let a run that lost track
            // repeatedly walk its biases to ten times their prior (research
            // seed 304: −1.2 m/s² and 0.07 rad/s).
            self.p_x_reset.copy_from(&self.p_x_tracking);
            if let Some(first) = self.bias_first {
                let now = with_filter!(&self.filter, f => f.state_covariance());
                let bias = first..first + N_BIAS;
                for j in 0..self.n {
                    for i in bias.clone() {
                        let v = if bias.contains(&j) { now[(i, j)] } else { 0.0 };
                        self.p_x_reset[(i, j)] = v;
                        self.p_x_reset[(j, i)] = v;
                    }
                }
            }
            let p = self.p_x_reset.as_ref();
            with_filter!(&mut self.filter, f => f.reset_state_covariance(p))?;
            let frozen = self.frozen_all;
            with_filter!(&mut self.filter, f => f.set_frozen_params(&frozen))?;
            self.held = true;
            self.rehold_until_s = t + s.rehold_s;
            self.resets += 1;
            reset = true;
        }

        if t >= s.hold_s {
            let rel = self.relative_displacement_m(u);
            for (v, r) in self.visited.iter_mut().zip(rel) {
                v.push(r * 1e3);
            }
        }
        let diverging_wheelset = self.update_wheelset_monitors();
        // The step is done; a refresh that cannot evaluate EN 15302 (a
        // diverged, non-finite Δr) reports the conicity as not determined
        // rather than failing a step that has already been taken.
        if self.steps.is_multiple_of(self.report_every) && self.refresh().is_err() {
            self.last = [Reported::NAN; 2];
        }
        Ok(ProfileStep {
            tan_gamma_e_3mm: self.last,
            held: self.held,
            reset,
            diverging_wheelset,
            report,
        })
    }

    /// The estimated displacement of each wheelset relative to the rails,
    /// `y_wi − y_irr,i` with the record error removed (m).
    fn relative_displacement_m(&self, u: [f64; 2]) -> [f64; 2] {
        let x = self.state();
        let mut rel = [x[State::YW1.index()] - u[0], x[State::YW2.index()] - u[1]];
        if self.geometry == TrackGeometry::Recorded {
            for (i, r) in rel.iter_mut().enumerate() {
                *r -= x[alignment_error_index(i)];
            }
        }
        rel
    }

    fn update_wheelset_monitors(&mut self) -> [bool; 2] {
        let Some(monitors) = &mut self.wheelset_monitors else {
            return [false; 2];
        };
        let (d, s) = with_filter!(&self.filter, f => (
            [f.last_innovation()[0], f.last_innovation()[1]],
            [f.last_innovation_covariance()[(0, 0)], f.last_innovation_covariance()[(1, 1)]],
        ));
        push_wheelset_innovations(monitors, d, s)
    }

    /// Recomputes tanγe(3 mm) of both wheelsets.
    fn refresh(&mut self) -> Result<()> {
        let i3 = curve_index(3.0).unwrap_or(4);
        let mut last = [Reported::NAN; 2];
        for (i, l) in last.iter_mut().enumerate() {
            let (jac, cov) = self.jacobian(i, &[CURVE_AMPLITUDES_MM[i3]])?;
            *l = jac.at(0, &cov);
        }
        self.last = last;
        Ok(())
    }

    /// The conicity Jacobian of wheelset `i` at `amplitudes_mm`, and its
    /// knots' covariance.
    fn jacobian(
        &self,
        i: usize,
        amplitudes_mm: &[f64],
    ) -> Result<(ConicityJacobian, impl Fn(usize, usize) -> f64 + '_)> {
        let theta = self.params();
        let knots = self.layout.knots_mm(theta, i);
        let jac = ConicityJacobian::compute(self.layout.grid(), &knots, amplitudes_mm)?
            .with_structural_sd(self.settings.structural_sd);
        let pt = self.param_covariance();
        let layout = &self.layout;
        let cov = move |k: usize, l: usize| match (layout.knot_param(i, k), layout.knot_param(i, l))
        {
            (Some(a), Some(b)) => pt[(a, b)],
            _ => 0.0,
        };
        Ok((jac, cov))
    }

    /// Everything reported for wheelset `i` (0 leading, 1 trailing) from the
    /// current estimate: tanγe(3 mm), Np, the conicity function over
    /// 1–6 mm and Δr over ±6 mm with standard deviations, and the visited
    /// amplitudes.
    ///
    /// # Errors
    /// `i` not 0 or 1.
    pub fn wheelset(&self, i: usize) -> Result<WheelsetProfile> {
        if i > 1 {
            return Err(RailError::invalid("wheelset", format!("0 or 1, got {i}")));
        }
        let (jac, cov) = self.jacobian(i, &CURVE_AMPLITUDES_MM)?;
        let i3 = curve_index(3.0).unwrap_or(4);
        let conicity_function = CURVE_AMPLITUDES_MM
            .iter()
            .enumerate()
            .map(|(a, &amp)| (amp, jac.at(a, &cov)))
            .collect();
        let theta = self.params();
        let knots = self.layout.knots_mm(theta, i);
        let grid = self.layout.grid();
        let delta_r = (0..grid.len())
            .filter(|&k| grid.y_mm(k).abs() <= 6.0 + 1e-9)
            .map(|k| (grid.y_mm(k), knots[k], cov(k, k).max(0.0).sqrt()))
            .collect();
        Ok(WheelsetProfile {
            tan_gamma_e_3mm: jac.at(i3, &cov),
            np_per_mm: jac.combine(&np_weights(), &cov),
            visited_amplitude_mm: self.visited[i].amplitudes_mm(),
            conicity_function,
            delta_r,
        })
    }

    /// tanγe(3 mm) of both wheelsets as last refreshed.
    pub fn tan_gamma_e_3mm(&self) -> [Reported; 2] {
        self.last
    }

    /// The estimated sensor biases `[a_w1, a_w2, ω_b, a_b]` (m/s², rad/s)
    /// and their standard deviations, `None` unless
    /// [`ProfileSettings::sensor_bias`] is set. On tangent track the
    /// common part of the accelerometer biases and the cant estimate are
    /// one direction to the sensors, so that part comes from the priors
    /// ([`ProfileConicityModel::with_bias_states`]).
    pub fn sensor_bias(&self) -> Option<[(f64, f64); N_BIAS]> {
        let first = self.bias_first?;
        let (x, p) = (self.state(), self.state_covariance());
        Some(std::array::from_fn(|k| {
            (x[first + k], p[(first + k, first + k)].max(0.0).sqrt())
        }))
    }

    /// The state estimate (16 states, the record errors with recorded
    /// geometry, the sensor biases when estimated, the two centring
    /// states).
    pub fn state(&self) -> &[f64] {
        with_filter!(&self.filter, f => f.state())
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> faer::MatRef<'_, f64> {
        with_filter!(&self.filter, f => f.state_covariance())
    }

    /// The parameters θ: the knots (mm) of wheelset 1, of wheelset 2, then
    /// the nuisance parameters ([`nuisance_order`]).
    pub fn params(&self) -> &[f64] {
        with_filter!(&self.filter, f => f.params())
    }

    /// Their covariance.
    pub fn param_covariance(&self) -> faer::MatRef<'_, f64> {
        with_filter!(&self.filter, f => f.param_covariance())
    }

    /// The parameter layout.
    pub fn layout(&self) -> &ProfileLayout {
        &self.layout
    }

    /// Number of states.
    pub fn state_dim(&self) -> usize {
        self.n
    }

    /// Completed steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Track-loss resets so far.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Gated steps so far.
    pub fn gated_steps(&self) -> u64 {
        self.gated
    }

    /// Whether the parameters are held now.
    pub fn held(&self) -> bool {
        self.held
    }

    /// The estimated parameters (`true`) among θ; the rest are considered.
    pub fn estimated_params(&self) -> &[bool] {
        &self.estimated
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulator::{Scenario, Simulator};

    #[test]
    fn a_track_loss_reset_restores_the_tracking_covariance_not_the_prior() {
        for sensor_bias in [false, true] {
            let mut scenario = Scenario::paper("tangent-1in40").unwrap();
            scenario.duration_s = 3.6;
            let mut config = EstimatorConfig {
                track_geometry: TrackGeometry::Exact,
                ..Default::default()
            };
            config.profile.sensor_bias = sensor_bias;
            let mut est =
                ProfileEstimator::new(&config, EstimatorSetup::for_scenario(&scenario)).unwrap();
            let prior_var = est.state_covariance()[(1, 1)];
            let n = est.state_dim();
            let bias = est.bias_first.map(|b| b..b + N_BIAS);
            assert_eq!(bias.is_some(), sensor_bias);
            let mut resets = Vec::new();
            let mut before = Mat::<f64>::zeros(n, n);
            for sample in Simulator::new(&scenario).unwrap().skip(1) {
                let s = sample.unwrap();
                let mut y = s.measurement.to_array();
                // A sensor glitch at 3.5 s (after the hold and the first
                // second of release): far beyond reset_nis.
                if (s.time_s - 3.5).abs() < 1e-9 {
                    y[0] += 1e3;
                }
                before.copy_from(est.state_covariance());
                let step = est.step_with_alignment(&y, s.truth.alignment_m).unwrap();
                if step.reset {
                    resets.push((s.time_s, est.state_covariance()[(1, 1)]));
                    if let Some(bias) = bias.clone() {
                        // The biases are not reopened: their variances no
                        // larger than before the glitch's step (plus its
                        // random-walk increment), uncoupled from the rest.
                        let p = est.state_covariance();
                        for i in bias.clone() {
                            let q = est.q_x[i];
                            assert!(
                                p[(i, i)] > 0.0 && p[(i, i)] <= before[(i, i)] + q,
                                "bias {i}"
                            );
                            for j in (0..n).filter(|j| !bias.contains(j)) {
                                assert_eq!(p[(i, j)], 0.0, "bias {i} and state {j}");
                            }
                        }
                    }
                }
            }
            assert_eq!(resets.len(), 1, "{resets:?}");
            let (t, var) = resets[0];
            assert!((t - 3.5).abs() < 1e-9, "{resets:?}");
            // The tracking filter knows the wheelset's displacement to a
            // fraction of a millimetre; the prior's 5 mm is what threw the
            // state off after a reset.
            assert!(
                var < 1e-2 * prior_var,
                "{var} against the prior's {prior_var}"
            );
            assert!(var > 0.0);
            assert_eq!(est.resets(), 1);
        }
    }
}
