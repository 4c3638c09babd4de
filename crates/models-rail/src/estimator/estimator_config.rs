//! The estimator's configuration (the `[estimator]` table of a TOML file).

use serde::{Deserialize, Serialize};

use super::profile_config::{ContactModel, ProfileSettings};
use crate::{RailError, Result};

/// Which filter estimates the conicity (names as in DESIGN.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FilterKind {
    /// The paper's dual EKF with the static parameter Jacobian (Eq. 31).
    #[serde(rename = "dekf")]
    Dekf,
    /// The dual EKF with the recurrent derivative ∂x/∂θ (Wan & Nelson).
    #[serde(rename = "dekf-recurrent")]
    DekfRecurrent,
    /// The joint (augmented-state) EKF.
    #[serde(rename = "jekf")]
    Jekf,
    /// The joint (augmented-state) unscented Kalman filter
    /// ([`kalman::JointUkf`]): the joint EKF's model, priors and noises,
    /// with the scaled sigma points α = 1, β = 2, κ = 0 on `z = [x; θ]`
    /// (`docs/estimator.md`, "The joint UKF"). It adapts no noise: with
    /// [`EstimatorConfig::adaptive_q`] it is a configuration error, not a
    /// filter with fixed Q. Linear contact only. Not in [`ALL`](Self::ALL):
    /// `ALL` drives the paper study's three-filter runs and tables
    /// (`study::paper`), which stay the paper's filters.
    #[serde(rename = "ukf-joint")]
    UkfJoint,
}

impl FilterKind {
    /// The paper's three filters (the EKFs), which the paper study runs;
    /// [`UkfJoint`](Self::UkfJoint) is not among them.
    pub const ALL: [FilterKind; 3] = [
        FilterKind::Dekf,
        FilterKind::DekfRecurrent,
        FilterKind::Jekf,
    ];

    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Dekf => "dekf",
            FilterKind::DekfRecurrent => "dekf-recurrent",
            FilterKind::Jekf => "jekf",
            FilterKind::UkfJoint => "ukf-joint",
        }
    }
}

/// What the estimator knows of the track's lateral alignment (DESIGN.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackGeometry {
    /// Nothing (the paper's model).
    Unknown,
    /// The alignment exactly.
    Exact,
    /// A recording-car record with noise, modelled as record-error states.
    Recorded,
}

impl TrackGeometry {
    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            TrackGeometry::Unknown => "unknown",
            TrackGeometry::Exact => "exact",
            TrackGeometry::Recorded => "recorded",
        }
    }
}

/// How the continuous model is discretised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretisation {
    /// Explicit Euler (paper Eqs. 15–16).
    Euler,
    /// Classical Runge–Kutta of order 4 (the default).
    Rk4,
}

impl Discretisation {
    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Discretisation::Euler => "euler",
            Discretisation::Rk4 => "rk4",
        }
    }
}

/// How the conicity is predicted between steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParameterPrediction {
    /// Constant (paper Eq. 33), for linearised contact.
    Constant,
    /// Along the nominal conicity function (paper Eq. 35), for profiled wheels.
    ConicitySlope,
}

/// How a track-geometry record is smoothed before the estimator uses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RecordFilter {
    /// The Wiener smoother fitted to the record's own spectrum and the
    /// configured noise ([`WienerSmoother`](super::record_filter::WienerSmoother)): the error it leaves is
    /// uncorrelated with the smoothed record, which keeps the conicity
    /// estimate free of the errors-in-variables bias (the default).
    #[default]
    Wiener,
    /// A Gaussian kernel of the configured standard deviation
    /// (`record_smoothing_m`; 0 = none).
    Gaussian,
}

/// The initial state covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialCovariance {
    /// The paper's `P_x0 = initial_state_variance · I` (10 I): every state,
    /// curvature and cant included, with a variance of 10 in SI units.
    Paper,
    /// Standard deviations of the size of what a vehicle at rest on the
    /// track can have: 5 mm and 5 mrad for displacements and yaw angles,
    /// 0.05 m/s and 0.05 rad/s for their rates, 5e-4 1/m for curvature
    /// (radius ≥ 2000 m), 0.1 rad for cant.
    Physical,
}

/// Process-noise spectral densities of the state filter; the per-step
/// covariance is `Q = diag(q) Δt`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessNoise {
    /// Wheelset lateral acceleration, (m/s²)²/Hz.
    pub wheelset_lateral: f64,
    /// Wheelset yaw acceleration, (rad/s²)²/Hz.
    pub wheelset_yaw: f64,
    /// Bogie lateral acceleration, (m/s²)²/Hz.
    pub bogie_lateral: f64,
    /// Bogie yaw acceleration, (rad/s²)²/Hz.
    pub bogie_yaw: f64,
    /// Carbody lateral acceleration, (m/s²)²/Hz.
    pub carbody_lateral: f64,
    /// Displacements and yaw angles (kinematic rows), m²/s or rad²/s.
    pub kinematic: f64,
    /// Curvature random walk, (1/m)²/s.
    pub curvature: f64,
    /// Cant random walk, rad²/s.
    pub cant: f64,
}

impl Default for ProcessNoise {
    /// Small: the model is close to the truth on tangent track with known
    /// alignment (the windowed NIS per dof is then about 1; see
    /// `docs/results.md`).
    fn default() -> Self {
        Self {
            wheelset_lateral: 1e-6,
            wheelset_yaw: 1e-5,
            bogie_lateral: 1e-7,
            bogie_yaw: 1e-7,
            carbody_lateral: 1e-8,
            kinematic: 1e-14,
            curvature: 1e-14,
            cant: 1e-10,
        }
    }
}

/// Sensor noise (1σ) the filter assumes (DESIGN.md §6 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoiseModel {
    /// Accelerometers (m/s²).
    pub accel_mps2: f64,
    /// Gyro (rad/s).
    pub gyro_radps: f64,
}

impl Default for SensorNoiseModel {
    fn default() -> Self {
        Self {
            accel_mps2: 0.1,
            gyro_radps: 1e-3,
        }
    }
}

/// The estimator configuration.
///
/// Defaults: the dual EKF with the recurrent derivative, RK4, recorded
/// track geometry, x₀ = 0 with physical initial standard deviations,
/// P_θ0 = 0.01 I, Q_θ with a standard deviation of 0.01 % of the starting
/// values per step, the excitation gate on.
/// [`EstimatorConfig::paper`] is the paper's set-up (DESIGN.md §3).
///
/// ```
/// use models_rail::estimator::{EstimatorConfig, FilterKind};
/// let c = EstimatorConfig::from_toml_str("filter = \"jekf\"\nadaptive_q = true", "<string>")?;
/// assert_eq!(c.filter, FilterKind::Jekf);
/// assert!(c.adaptive_q);
/// assert_eq!(c.initial_conicity, [0.15, 0.15]);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The filter.
    pub filter: FilterKind,
    /// Adaptive process noise (paper Eq. 34).
    pub adaptive_q: bool,
    /// Forgetting factor of the adaptive Q (paper: 0.975).
    pub adaptive_q_alpha: f64,
    /// Discretisation of the model.
    pub discretisation: Discretisation,
    /// What is known of the track's alignment.
    pub track_geometry: TrackGeometry,
    /// Parameter prediction.
    pub parameter_prediction: ParameterPrediction,
    /// Starting conicity of both wheelsets.
    pub initial_conicity: [f64; 2],
    /// Initial state covariance: the paper's scaled identity or physical sizes.
    pub initial_covariance: InitialCovariance,
    /// Initial state variance of [`InitialCovariance::Paper`] (paper: 10).
    pub initial_state_variance: f64,
    /// Initial conicity variance (paper: 1; default 0.01, a standard
    /// deviation of 0.1: what a user knows of a wheelset before measuring,
    /// and small enough that a held conicity in the joint EKF keeps the
    /// lateral position observable).
    pub initial_conicity_variance: f64,
    /// Conicity process noise, standard deviation per step as a fraction of
    /// the starting value (paper: "1 % of the starting values").
    pub conicity_noise_fraction: f64,
    /// Lower and upper bound of the conicity estimate.
    pub conicity_bounds: [f64; 2],
    /// State process noise.
    pub process_noise: ProcessNoise,
    /// Sensor noise assumed by the filter.
    pub sensor_noise: SensorNoiseModel,
    /// How a recorded alignment is smoothed (default: the Wiener smoother).
    pub record_filter: RecordFilter,
    /// Gaussian smoothing of a recorded alignment (m; 0 = none), for
    /// `record_filter = "gaussian"`.
    pub record_smoothing_m: f64,
    /// White noise of the recorded alignment points (m).
    pub record_noise_m: f64,
    /// Length of the windowed NIS divergence test (steps; 0 = off).
    pub nis_window: usize,
    /// Excitation gate (0 = off): a wheelset's conicity is held (a
    /// Schmidt "consider" parameter) while the mean square of its estimated
    /// displacement relative to the rails, over the last
    /// `excitation_window_s`, is below `excitation_gate` times the
    /// displacement's own variance. The conicity acts only through
    /// λ·(y_w − y_irr), so with no motion the estimated displacement is
    /// mostly estimation error, and fitting λ to it biases λ towards zero
    /// (errors in variables: the estimate shrinks by the factor
    /// signal / (signal + error) power). A gate of 25 keeps that bias
    /// below 4 %.
    pub excitation_gate: f64,
    /// Averaging time of the excitation gate (s).
    pub excitation_window_s: f64,
    /// The contact model: `linear` (one conicity per wheelset, the paper's)
    /// or `profile` (each wheelset's Δr(y), reported as EN 15302 tanγe).
    pub contact: ContactModel,
    /// Settings of the profile estimator (`[estimator.profile]`).
    pub profile: ProfileSettings,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            filter: FilterKind::DekfRecurrent,
            adaptive_q: false,
            adaptive_q_alpha: 0.975,
            discretisation: Discretisation::Rk4,
            track_geometry: TrackGeometry::Recorded,
            parameter_prediction: ParameterPrediction::Constant,
            initial_conicity: [0.15, 0.15],
            initial_covariance: InitialCovariance::Physical,
            initial_state_variance: 10.0,
            initial_conicity_variance: 0.01,
            conicity_noise_fraction: 1e-4,
            conicity_bounds: [0.01, 1.0],
            process_noise: ProcessNoise::default(),
            sensor_noise: SensorNoiseModel::default(),
            record_filter: RecordFilter::Wiener,
            record_smoothing_m: 0.35,
            record_noise_m: 3e-4,
            nis_window: 1000,
            excitation_gate: 25.0,
            excitation_window_s: 0.5,
            contact: ContactModel::Linear,
            profile: ProfileSettings::default(),
        }
    }
}

impl EstimatorConfig {
    /// The paper's estimator as DESIGN.md §3 describes it: the static dual
    /// EKF, explicit Euler, no track-geometry input, x₀ = 0, P_x0 = 10 I,
    /// P_θ0 = I, Q_θ with a standard deviation of 1 % of the starting values
    /// per step (our reading of "1 % of the starting values").
    pub fn paper() -> Self {
        Self {
            filter: FilterKind::Dekf,
            discretisation: Discretisation::Euler,
            track_geometry: TrackGeometry::Unknown,
            initial_covariance: InitialCovariance::Paper,
            initial_state_variance: 10.0,
            initial_conicity_variance: 1.0,
            conicity_noise_fraction: 0.01,
            excitation_gate: 0.0,
            ..Self::default()
        }
    }

    /// The estimator's name in reports: the filter, with `+aq` for adaptive Q.
    pub fn estimator_name(&self) -> String {
        let mut s = self.filter.name().to_owned();
        if self.adaptive_q {
            s.push_str("+aq");
        }
        s
    }

    /// Parses TOML (all keys optional) and validates.
    ///
    /// # Errors
    /// [`RailError::Config`] for malformed TOML, unknown keys or wrong types
    /// (with line and column); [`RailError::InvalidParameter`] for values
    /// out of range.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        let c: Self = toml::from_str(text).map_err(|e| RailError::Config {
            source_name: source_name.to_owned(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value, and the combinations a filter cannot run:
    /// `ukf-joint` with `adaptive_q = true` (field `estimator.adaptive_q`)
    /// or with profile contact (field `estimator.filter`).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    format!("estimator.{name}"),
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    format!("estimator.{name}"),
                    format!("must be non-negative and finite, got {v}"),
                ))
            }
        };
        if self.filter == FilterKind::UkfJoint {
            if self.adaptive_q {
                return Err(RailError::invalid(
                    "estimator.adaptive_q",
                    "`ukf-joint` does not adapt the process noise (the unscented filters \
                     have no Eq. 34 adaptation); set adaptive_q = false or use \
                     filter = \"jekf\"",
                ));
            }
            if self.contact != ContactModel::Linear {
                return Err(RailError::invalid(
                    "estimator.filter",
                    "`ukf-joint` runs with linear contact only (the profile estimator \
                     is a joint EKF); set contact = \"linear\" or use filter = \"jekf\"",
                ));
            }
        }
        if !(self.adaptive_q_alpha > 0.0 && self.adaptive_q_alpha < 1.0) {
            return Err(RailError::invalid(
                "estimator.adaptive_q_alpha",
                format!("must lie in (0, 1), got {}", self.adaptive_q_alpha),
            ));
        }
        positive("initial_conicity[0]", self.initial_conicity[0])?;
        positive("initial_conicity[1]", self.initial_conicity[1])?;
        positive("initial_state_variance", self.initial_state_variance)?;
        positive("initial_conicity_variance", self.initial_conicity_variance)?;
        non_negative("conicity_noise_fraction", self.conicity_noise_fraction)?;
        let [lo, hi] = self.conicity_bounds;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            return Err(RailError::invalid(
                "estimator.conicity_bounds",
                format!("need 0 ≤ lower < upper, got [{lo}, {hi}]"),
            ));
        }
        let q = &self.process_noise;
        for (name, v) in [
            ("process_noise.wheelset_lateral", q.wheelset_lateral),
            ("process_noise.wheelset_yaw", q.wheelset_yaw),
            ("process_noise.bogie_lateral", q.bogie_lateral),
            ("process_noise.bogie_yaw", q.bogie_yaw),
            ("process_noise.carbody_lateral", q.carbody_lateral),
            ("process_noise.kinematic", q.kinematic),
            ("process_noise.curvature", q.curvature),
            ("process_noise.cant", q.cant),
        ] {
            non_negative(name, v)?;
        }
        positive("sensor_noise.accel_mps2", self.sensor_noise.accel_mps2)?;
        positive("sensor_noise.gyro_radps", self.sensor_noise.gyro_radps)?;
        non_negative("record_smoothing_m", self.record_smoothing_m)?;
        non_negative("excitation_gate", self.excitation_gate)?;
        positive("excitation_window_s", self.excitation_window_s)?;
        non_negative("record_noise_m", self.record_noise_m)?;
        self.profile.validate()?;
        Ok(())
    }
}
