//! The conicity estimator: a configured filter on the estimator model,
//! stepped one sensor sample at a time (streaming: memory does not grow with
//! the recording).

use kalman::{
    Bounds, DualEkfConfig, JointEkfConfig, NisMonitor, NisWindowConfig, NoiseAdaptation,
    ParamJacobianMode, ParameterEstimator, StepReport, diag,
};

use super::discrete::DiscreteModel;
use super::estimator_config::{EstimatorConfig, FilterKind, ParameterPrediction, TrackGeometry};
use super::model::{AlignmentModel, ConicityModel, N_MEASUREMENTS, alignment_error_index};
use super::parameter_process::RailParameterProcess;
use super::profile_config::ContactModel;
use super::profile_estimator::ProfileEstimator;
use super::setup::{
    EstimatorSetup, initial_variances, process_noise_diagonal, push_wheelset_innovations,
};
use super::track_input::AlignmentRecord;
use crate::vehicle::State;
use crate::{RailError, Result};

/// One step's results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEstimate {
    /// Conicity estimate `[λ1, λ2]`.
    pub conicity: [f64; 2],
    /// Its standard deviation.
    pub conicity_std: [f64; 2],
    /// tanγe(3 mm) (EN 15302) of each wheelset: the conicity itself with
    /// linear contact (a cone's tanγe is its conicity at every amplitude);
    /// with profile contact, that of the estimated Δr (then also
    /// [`conicity`](Self::conicity)), refreshed every
    /// `report_interval_s`.
    pub tan_gamma_e_3mm: [f64; 2],
    /// Its standard deviation (with profile contact: the filter's and the
    /// representation's, [`Reported`](super::Reported)).
    pub tan_gamma_e_3mm_std: [f64; 2],
    /// Wheelset lateral displacements `[y_w1, y_w2]` (m).
    pub lateral_displacement_m: [f64; 2],
    /// Estimated curvature (1/m).
    pub curvature_per_m: f64,
    /// Estimated cant (rad).
    pub cant_rad: f64,
    /// The active-steering reference of paper Eq. 36, `b0 r0 κ / λ_i` (m).
    pub steering_reference_m: [f64; 2],
    /// Whether each conicity was held by the excitation gate this step.
    pub conicity_held: [bool; 2],
    /// Per-wheelset divergence flags: the windowed normalised innovation of
    /// each axle-box accelerometer, `d_i² / S_ii` averaged over the NIS
    /// window, above its χ²(1) bound (false while the window fills, or
    /// when the filter does not expose its innovation).
    pub diverging_wheelset: [bool; 2],
    /// The filter's diagnostics of this step.
    pub report: StepReport<f64>,
}

type Filter = Box<dyn ParameterEstimator<f64> + Send>;

/// The excitation gate's state after a step: what
/// [`ConicityEstimator::excitation_gate`] proposes and a successful step
/// commits.
#[derive(Debug, Clone, Copy)]
struct Gate {
    offset_m: [f64; 2],
    excitation_m2: [f64; 2],
    held: [bool; 2],
}

/// Time constant of the quasi-static offset removed by the excitation gate
/// (s): several periods of the kinematic oscillation (0.25–0.6 s at
/// 250 km/h), shorter than a 3.6 s transition.
const OFFSET_TIME_S: f64 = 0.2;

/// The linear-contact estimator (the paper's model).
struct LinearEstimator {
    config: EstimatorConfig,
    filter: Filter,
    n: usize,
    dt: f64,
    half_wheelbase_m: f64,
    b0_r0_m2: f64,
    record: Option<AlignmentRecord>,
    /// The alignment at the previous sample, for the midpoint input.
    previous_alignment_m: Option<[f64; 2]>,
    /// Slow running mean of each wheelset's estimated displacement relative
    /// to the rails (m): the quasi-static offset, removed before the gate.
    offset_m: [f64; 2],
    /// Running mean square of the displacement about that offset (m²).
    excitation_m2: [f64; 2],
    held: [bool; 2],
    /// The windowed test of each axle-box accelerometer's innovation.
    wheelset_monitors: Option<[NisMonitor; 2]>,
    steps: u64,
}

impl std::fmt::Debug for LinearEstimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinearEstimator")
            .field("config", &self.config)
            .field("n", &self.n)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

impl LinearEstimator {
    /// Builds the configured estimator.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for an invalid configuration or setup
    /// (a missing record for `recorded` geometry, a missing conicity
    /// function for Eq. 35, ...); filter construction errors.
    pub fn new(config: &EstimatorConfig, setup: EstimatorSetup) -> Result<Self> {
        config.validate()?;
        let dt = setup.checked_sample_period_s()?;
        let v = setup.speed_mps;
        let alignment = match config.track_geometry {
            TrackGeometry::Unknown => AlignmentModel::Ignored,
            TrackGeometry::Exact => AlignmentModel::Input,
            TrackGeometry::Recorded => {
                let rec = setup.alignment_record.as_ref().ok_or_else(|| {
                    RailError::invalid(
                        "track_geometry",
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
        let model = ConicityModel::new(&setup.vehicle, v, alignment)?;
        let n = model.state_dim();
        let process = match config.parameter_prediction {
            ParameterPrediction::Constant => RailParameterProcess::Constant,
            ParameterPrediction::ConicitySlope => {
                let function = setup.conicity_function.as_ref().ok_or_else(|| {
                    RailError::invalid(
                        "parameter_prediction",
                        "`conicity_slope` (paper Eq. 35) needs the nominal conicity function",
                    )
                })?;
                RailParameterProcess::conicity_slope(function, alignment)
            }
        };
        let model = DiscreteModel::new(model, config.discretisation);

        // Initialisation (DESIGN.md §3): x0 = 0, P_x0 = 10 I, P_θ0 = I,
        // Q_θ: standard deviation 1 % of the starting values per step.
        let x0 = vec![0.0; n];
        let mut p0 = initial_variances(config, n);
        let mut q = process_noise_diagonal(config, dt);
        if let AlignmentModel::RecordedWithError { tau_s, sigma_m } = alignment {
            for i in 0..2 {
                // The record error's own statistics: stationary variance σ²,
                // per-step increment variance σ²(1 − e^{−2Δt/τ}).
                p0[alignment_error_index(i)] = sigma_m * sigma_m;
                q.push(sigma_m * sigma_m * (1.0 - (-2.0 * dt / tau_s).exp()));
            }
        }
        let p_x0 = diag(&p0);
        let q_x = diag(&q);
        let (sa, sg) = (
            config.sensor_noise.accel_mps2,
            config.sensor_noise.gyro_radps,
        );
        let r = diag(&[sa * sa, sa * sa, sg * sg, sa * sa]);
        let theta0 = config.initial_conicity.to_vec();
        let p_theta0 = diag(&[config.initial_conicity_variance; 2]);
        let q_theta = diag(
            &theta0
                .iter()
                .map(|t| (config.conicity_noise_fraction * t).powi(2))
                .collect::<Vec<_>>(),
        );
        let bounds = Bounds::new(
            vec![config.conicity_bounds[0]; 2],
            vec![config.conicity_bounds[1]; 2],
        )?;
        let adaptation = if config.adaptive_q {
            NoiseAdaptation::AdaptiveQ {
                alpha: config.adaptive_q_alpha,
            }
        } else {
            NoiseAdaptation::Fixed
        };
        let window = (config.nis_window > 0).then(|| NisWindowConfig::new(config.nis_window));

        let filter: Filter = match config.filter {
            FilterKind::Dekf | FilterKind::DekfRecurrent => {
                let mode = if config.filter == FilterKind::Dekf {
                    ParamJacobianMode::Static
                } else {
                    ParamJacobianMode::Recurrent
                };
                let mut c = DualEkfConfig::new(x0, p_x0, q_x, r, theta0, p_theta0, q_theta)
                    .with_param_jacobian(mode)
                    .with_bounds(bounds)
                    .with_noise_adaptation(adaptation);
                c.nis_window = window;
                super::filter_factory::dual_filter(model, process, c, dt)?
            }
            FilterKind::Jekf => {
                let mut c = JointEkfConfig::new(x0, p_x0, q_x, r, theta0, p_theta0, q_theta)
                    .with_bounds(bounds)
                    .with_noise_adaptation(adaptation);
                c.nis_window = window;
                super::filter_factory::joint_filter(model, process, c, dt)?
            }
            FilterKind::UkfJoint => {
                // The joint EKF's configuration; `validate` has refused
                // adaptive_q, so `adaptation` is Fixed here.
                let mut c = JointEkfConfig::new(x0, p_x0, q_x, r, theta0, p_theta0, q_theta)
                    .with_bounds(bounds)
                    .with_noise_adaptation(adaptation);
                c.nis_window = window;
                super::filter_factory::joint_ukf(model, process, c, dt)?
            }
        };
        Ok(Self {
            config: config.clone(),
            filter,
            n,
            dt,
            half_wheelbase_m: setup.vehicle.l_w_m,
            b0_r0_m2: setup.vehicle.b0_m * setup.vehicle.r0_m,
            record: setup.alignment_record,
            previous_alignment_m: None,
            offset_m: [0.0; 2],
            excitation_m2: [0.0; 2],
            held: [false; 2],
            wheelset_monitors: match window {
                Some(w) => Some([NisMonitor::new(w)?, NisMonitor::new(w)?]),
                None => None,
            },
            steps: 0,
        })
    }

    /// One step with the four sensors `[a_w1, a_w2, ω_b, a_b]` (NaN =
    /// missing) at bogie distance `distance_m`, the alignment taken from
    /// the record (zero for `unknown` geometry).
    ///
    /// # Errors
    /// A distance outside the record; filter errors (the estimator is then
    /// unchanged).
    pub fn step(&mut self, y: &[f64; N_MEASUREMENTS], distance_m: f64) -> Result<StepEstimate> {
        let u = alignment_at(
            self.record.as_ref(),
            self.config.track_geometry,
            distance_m,
            self.half_wheelbase_m,
        )?;
        self.step_with_alignment(y, u)
    }

    /// One step with the alignment at the two wheelsets at this sample
    /// given explicitly (m; ignored for `unknown` geometry).
    ///
    /// The prediction from the previous sample to this one holds the input
    /// at the mean of the two samples' alignments (the midpoint of the
    /// interval): holding this sample's value would lead the rails by a
    /// whole step, 7 cm at 250 km/h, a systematic error in the creep moment.
    ///
    /// # Errors
    /// Filter errors (the estimator is then unchanged).
    pub fn step_with_alignment(
        &mut self,
        y: &[f64; N_MEASUREMENTS],
        alignment_m: [f64; 2],
    ) -> Result<StepEstimate> {
        let prev = self.previous_alignment_m.unwrap_or(alignment_m);
        let u = [
            0.5 * (prev[0] + alignment_m[0]),
            0.5 * (prev[1] + alignment_m[1]),
        ];
        // The step is atomic: the gate's new running means are committed,
        // and its held flags kept, only if the filter step succeeds (a NaN
        // alignment would otherwise poison the running means for good, and
        // a failed step would leave the conicities frozen or freed).
        let gate = self.excitation_gate(prev);
        if gate.held != self.held {
            self.filter.set_frozen_params(&gate.held)?;
        }
        let report = match self.filter.step(&u, self.dt, y) {
            Ok(report) => report,
            Err(e) => {
                if gate.held != self.held {
                    self.filter.set_frozen_params(&self.held)?;
                }
                return Err(e.into());
            }
        };
        self.offset_m = gate.offset_m;
        self.excitation_m2 = gate.excitation_m2;
        self.held = gate.held;
        self.previous_alignment_m = Some(alignment_m);
        self.steps += 1;
        let diverging = self.update_wheelset_monitors();
        Ok(self.current(report, diverging))
    }

    /// The excitation gate for this step (see
    /// [`EstimatorConfig::excitation_gate`]): which conicity to hold, from
    /// the estimate before this step and the alignment at the previous
    /// sample, with the running means it updates. Nothing is changed here;
    /// [`step_with_alignment`](Self::step_with_alignment) commits it.
    ///
    /// Only the motion about the quasi-static offset counts: in steady
    /// curving the offset and the conicity enter as the product λ·y only
    /// (pure rolling, λ y = b0 r0 κ), so a constant offset does not identify
    /// λ; the kinematic oscillation does.
    fn excitation_gate(&self, alignment_m: [f64; 2]) -> Gate {
        let mut gate = Gate {
            offset_m: self.offset_m,
            excitation_m2: self.excitation_m2,
            held: self.held,
        };
        let threshold = self.config.excitation_gate;
        if threshold <= 0.0 {
            return gate;
        }
        let beta = (self.dt / self.config.excitation_window_s).min(1.0);
        let beta_offset = (self.dt / OFFSET_TIME_S).min(1.0);
        let x = self.filter.state();
        let p = self.filter.state_covariance();
        for (i, yw) in [State::YW1, State::YW2].into_iter().enumerate() {
            let rel = x[yw.index()]
                - match self.config.track_geometry {
                    TrackGeometry::Unknown => 0.0,
                    _ => alignment_m[i],
                };
            gate.offset_m[i] += beta_offset * (rel - gate.offset_m[i]);
            let dynamic = rel - gate.offset_m[i];
            gate.excitation_m2[i] += beta * (dynamic * dynamic - gate.excitation_m2[i]);
            gate.held[i] = gate.excitation_m2[i] < threshold * p[(yw.index(), yw.index())];
        }
        gate
    }

    /// Pushes each axle-box accelerometer's normalised innovation into its
    /// window; returns the divergence flags.
    fn update_wheelset_monitors(&mut self) -> [bool; 2] {
        let Some(monitors) = &mut self.wheelset_monitors else {
            return [false; 2];
        };
        let d = self.filter.last_innovation();
        let s = self.filter.last_innovation_covariance();
        if d.len() < 2 || s.nrows() < 2 {
            return [false; 2];
        }
        push_wheelset_innovations(monitors, [d[0], d[1]], [s[(0, 0)], s[(1, 1)]])
    }

    fn current(&self, report: StepReport<f64>, diverging_wheelset: [bool; 2]) -> StepEstimate {
        let th = self.filter.params();
        let pt = self.filter.param_covariance();
        let x = self.filter.state();
        let kappa = x[State::KAPPA.index()];
        let conicity_std = [pt[(0, 0)].max(0.0).sqrt(), pt[(1, 1)].max(0.0).sqrt()];
        StepEstimate {
            conicity: [th[0], th[1]],
            conicity_std,
            tan_gamma_e_3mm: [th[0], th[1]],
            tan_gamma_e_3mm_std: conicity_std,
            lateral_displacement_m: [x[State::YW1.index()], x[State::YW2.index()]],
            curvature_per_m: kappa,
            cant_rad: x[State::PHI.index()],
            steering_reference_m: [self.b0_r0_m2 * kappa / th[0], self.b0_r0_m2 * kappa / th[1]],
            conicity_held: self.held,
            diverging_wheelset,
            report,
        }
    }

    /// The conicity estimate.
    pub fn conicity(&self) -> [f64; 2] {
        let th = self.filter.params();
        [th[0], th[1]]
    }

    /// The state estimate (16 states of DESIGN.md §3, then the record-error
    /// states for `recorded` geometry).
    pub fn state(&self) -> &[f64] {
        self.filter.state()
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> kalman::faer::MatRef<'_, f64> {
        self.filter.state_covariance()
    }

    /// The parameter covariance.
    pub fn conicity_covariance(&self) -> kalman::faer::MatRef<'_, f64> {
        self.filter.param_covariance()
    }

    /// Number of states.
    pub fn state_dim(&self) -> usize {
        self.n
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Completed steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

/// The conicity estimator: the configured filter on the configured
/// contact model (`linear`: the paper's, one conicity per wheelset;
/// `profile`: each wheelset's Δr(y), [`ProfileEstimator`]).
///
/// # Example
/// ```
/// use models_rail::estimator::{ConicityEstimator, EstimatorConfig, EstimatorSetup, TrackGeometry};
/// use models_rail::simulator::{Scenario, Simulator};
/// let mut scenario = Scenario::paper("tangent-1in40")?;
/// scenario.duration_s = 0.2;
/// let config = EstimatorConfig { track_geometry: TrackGeometry::Exact, ..Default::default() };
/// let setup = EstimatorSetup::for_scenario(&scenario);
/// let mut est = ConicityEstimator::new(&config, setup)?;
/// for sample in Simulator::new(&scenario)?.skip(1) {
///     let s = sample?;
///     est.step_with_alignment(&s.measurement.to_array(), s.truth.alignment_m)?;
/// }
/// assert!(est.conicity()[0] > 0.0);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub struct ConicityEstimator {
    inner: Inner,
}

enum Inner {
    Linear(Box<LinearEstimator>),
    Profile(Box<ProfileParts>),
}

/// The profile estimator with what the common interface needs besides.
struct ProfileParts {
    estimator: ProfileEstimator,
    config: EstimatorConfig,
    record: Option<AlignmentRecord>,
    half_wheelbase_m: f64,
    b0_r0_m2: f64,
    /// tanγe(3 mm) variances as a 2 × 2 matrix, for
    /// [`ConicityEstimator::conicity_covariance`].
    covariance: kalman::faer::Mat<f64>,
}

impl std::fmt::Debug for ConicityEstimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.inner {
            Inner::Linear(e) => e.fmt(f),
            Inner::Profile(p) => p.estimator.fmt(f),
        }
    }
}

/// The alignment at the wheelsets for bogie distance `distance_m` from the
/// record (zero for `unknown` geometry).
fn alignment_at(
    record: Option<&AlignmentRecord>,
    geometry: TrackGeometry,
    distance_m: f64,
    half_wheelbase_m: f64,
) -> Result<[f64; 2]> {
    match (record, geometry) {
        (_, TrackGeometry::Unknown) => Ok([0.0, 0.0]),
        (Some(rec), _) => rec.at_wheelsets(distance_m, half_wheelbase_m),
        (None, g) => Err(RailError::invalid(
            "track_geometry",
            format!(
                "`{}` track geometry needs a track-geometry record",
                g.name()
            ),
        )),
    }
}

impl ConicityEstimator {
    /// Builds the configured estimator.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for an invalid configuration or setup
    /// (a missing record for `recorded` geometry, a missing conicity
    /// function for Eq. 35, `unknown` geometry with profile contact, ...);
    /// filter construction errors.
    pub fn new(config: &EstimatorConfig, setup: EstimatorSetup) -> Result<Self> {
        let inner = match config.contact {
            ContactModel::Linear => Inner::Linear(Box::new(LinearEstimator::new(config, setup)?)),
            ContactModel::Profile => {
                let record = setup.alignment_record.clone();
                let half_wheelbase_m = setup.vehicle.l_w_m;
                let b0_r0_m2 = setup.vehicle.b0_m * setup.vehicle.r0_m;
                let estimator = ProfileEstimator::new(config, setup)?;
                let mut parts = ProfileParts {
                    estimator,
                    config: config.clone(),
                    record,
                    half_wheelbase_m,
                    b0_r0_m2,
                    covariance: kalman::faer::Mat::zeros(2, 2),
                };
                parts.update_covariance();
                Inner::Profile(Box::new(parts))
            }
        };
        Ok(Self { inner })
    }

    /// One step with the four sensors `[a_w1, a_w2, ω_b, a_b]` (NaN =
    /// missing) at bogie distance `distance_m`, the alignment taken from
    /// the record (zero for `unknown` geometry).
    ///
    /// # Errors
    /// A distance outside the record; filter errors (the estimator is then
    /// unchanged).
    pub fn step(&mut self, y: &[f64; N_MEASUREMENTS], distance_m: f64) -> Result<StepEstimate> {
        match &mut self.inner {
            Inner::Linear(e) => e.step(y, distance_m),
            Inner::Profile(p) => {
                let u = alignment_at(
                    p.record.as_ref(),
                    p.config.track_geometry,
                    distance_m,
                    p.half_wheelbase_m,
                )?;
                p.step_with_alignment(y, u)
            }
        }
    }

    /// One step with the alignment at the two wheelsets at this sample
    /// given explicitly (m; ignored for `unknown` geometry).
    ///
    /// The prediction from the previous sample to this one holds the input
    /// at the mean of the two samples' alignments (the midpoint of the
    /// interval): holding this sample's value would lead the rails by a
    /// whole step, 7 cm at 250 km/h, a systematic error in the creep moment.
    ///
    /// # Errors
    /// Filter errors (the estimator is then unchanged).
    pub fn step_with_alignment(
        &mut self,
        y: &[f64; N_MEASUREMENTS],
        alignment_m: [f64; 2],
    ) -> Result<StepEstimate> {
        match &mut self.inner {
            Inner::Linear(e) => e.step_with_alignment(y, alignment_m),
            Inner::Profile(p) => p.step_with_alignment(y, alignment_m),
        }
    }

    /// Tells the estimator the running speed (m/s) for the steps that
    /// follow. The profile estimator rebuilds its model at it when it has
    /// changed by more than 0.1 % ([`ProfileEstimator::set_speed_mps`]);
    /// the linear-contact filters run at the setup's speed throughout
    /// (their step tables are built for one speed) and only check the
    /// value: [`follows_speed`](Self::follows_speed) says which.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `speed_mps` is positive and
    /// finite.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::{ConicityEstimator, ContactModel, EstimatorConfig, EstimatorSetup, TrackGeometry};
    /// use models_rail::simulator::Scenario;
    /// let setup = EstimatorSetup::for_scenario(&Scenario::paper("tangent-1in40")?);
    /// let profile = EstimatorConfig {
    ///     contact: ContactModel::Profile,
    ///     track_geometry: TrackGeometry::Exact,
    ///     ..Default::default()
    /// };
    /// let mut est = ConicityEstimator::new(&profile, setup.clone())?;
    /// est.set_speed_mps(160.0 / 3.6)?;
    /// assert!(est.follows_speed());
    /// assert!(est.set_speed_mps(f64::NAN).is_err());
    /// let linear = EstimatorConfig { contact: ContactModel::Linear, ..profile };
    /// assert!(!ConicityEstimator::new(&linear, setup)?.follows_speed());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn set_speed_mps(&mut self, speed_mps: f64) -> Result<()> {
        match &mut self.inner {
            Inner::Linear(_) => {
                if !(speed_mps.is_finite() && speed_mps > 0.0) {
                    return Err(RailError::invalid(
                        "speed_mps",
                        format!("must be positive and finite, got {speed_mps}"),
                    ));
                }
                Ok(())
            }
            Inner::Profile(p) => p.estimator.set_speed_mps(speed_mps).map(|_| ()),
        }
    }

    /// Whether the model follows the speed given with
    /// [`set_speed_mps`](Self::set_speed_mps) (the profile estimator) or
    /// runs at the setup's speed (the linear-contact filters).
    pub fn follows_speed(&self) -> bool {
        matches!(self.inner, Inner::Profile(_))
    }

    /// The conicity estimate: λ with linear contact, tanγe(3 mm) with
    /// profile contact.
    pub fn conicity(&self) -> [f64; 2] {
        match &self.inner {
            Inner::Linear(e) => e.conicity(),
            Inner::Profile(p) => {
                let t = p.estimator.tan_gamma_e_3mm();
                [t[0].value, t[1].value]
            }
        }
    }

    /// The state estimate (16 states of DESIGN.md §3, then the record-error
    /// states for `recorded` geometry; with profile contact then the two
    /// centring states).
    pub fn state(&self) -> &[f64] {
        match &self.inner {
            Inner::Linear(e) => e.state(),
            Inner::Profile(p) => p.estimator.state(),
        }
    }

    /// Standard deviation of state `i`.
    pub fn state_std(&self, i: usize) -> f64 {
        self.state_covariance()[(i, i)].max(0.0).sqrt()
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> kalman::faer::MatRef<'_, f64> {
        match &self.inner {
            Inner::Linear(e) => e.state_covariance(),
            Inner::Profile(p) => p.estimator.state_covariance(),
        }
    }

    /// The covariance of the two conicities ([`conicity`](Self::conicity));
    /// with profile contact diagonal, the tanγe(3 mm) variances.
    pub fn conicity_covariance(&self) -> kalman::faer::MatRef<'_, f64> {
        match &self.inner {
            Inner::Linear(e) => e.conicity_covariance(),
            Inner::Profile(p) => p.covariance.as_ref(),
        }
    }

    /// Number of states.
    pub fn state_dim(&self) -> usize {
        match &self.inner {
            Inner::Linear(e) => e.state_dim(),
            Inner::Profile(p) => p.estimator.state_dim(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        match &self.inner {
            Inner::Linear(e) => e.config(),
            Inner::Profile(p) => &p.config,
        }
    }

    /// Completed steps.
    pub fn steps(&self) -> u64 {
        match &self.inner {
            Inner::Linear(e) => e.steps(),
            Inner::Profile(p) => p.estimator.steps(),
        }
    }

    /// The profile estimator, with profile contact (for its full report:
    /// [`ProfileEstimator::wheelset`]).
    pub fn profile(&self) -> Option<&ProfileEstimator> {
        match &self.inner {
            Inner::Linear(_) => None,
            Inner::Profile(p) => Some(&p.estimator),
        }
    }
}

impl ProfileParts {
    fn update_covariance(&mut self) {
        let t = self.estimator.tan_gamma_e_3mm();
        for (i, r) in t.iter().enumerate() {
            self.covariance[(i, i)] = r.std * r.std;
        }
    }

    fn step_with_alignment(
        &mut self,
        y: &[f64; N_MEASUREMENTS],
        alignment_m: [f64; 2],
    ) -> Result<StepEstimate> {
        let s = self.estimator.step_with_alignment(y, alignment_m)?;
        self.update_covariance();
        let x = self.estimator.state();
        let kappa = x[State::KAPPA.index()];
        let value = [s.tan_gamma_e_3mm[0].value, s.tan_gamma_e_3mm[1].value];
        let std = [s.tan_gamma_e_3mm[0].std, s.tan_gamma_e_3mm[1].std];
        Ok(StepEstimate {
            conicity: value,
            conicity_std: std,
            tan_gamma_e_3mm: value,
            tan_gamma_e_3mm_std: std,
            lateral_displacement_m: [x[State::YW1.index()], x[State::YW2.index()]],
            curvature_per_m: kappa,
            cant_rad: x[State::PHI.index()],
            steering_reference_m: [
                self.b0_r0_m2 * kappa / value[0],
                self.b0_r0_m2 * kappa / value[1],
            ],
            conicity_held: [s.held; 2],
            diverging_wheelset: s.diverging_wheelset,
            report: s.report,
        })
    }
}
