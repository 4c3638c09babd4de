//! Scenario files: everything one truth simulation needs, in TOML.
//!
//! ```toml
//! name = "tangent-1in40"
//! description = "..."
//! speed_kmh = 250.0
//! seed = 1                 # irregularity, sensor noise and recording noise
//! # duration_s = 45.0      # default: until the bogie centre leaves the layout
//! # start_distance_m = 0.0 # bogie centre at t = 0
//!
//! # [[speed]]              # optional speed profile, in order (SpeedProfile)
//! # length_m = 2000.0      # over this much of the bogie's travel the speed goes
//! # end_speed_kmh = 200.0  # linearly in distance to this; then stays there
//!
//! [vehicle]                # overrides of DESIGN.md §6, see VehicleParams
//! # c_yaw_ns_per_m = 600e3
//!
//! [vehicle.uncertainty]    # the truth vehicle drawn around it, optional
//! # creep = 0.0            # relative 1σ, common factor of f11, f22, f23
//! # creep_spread = 0.0     # relative 1σ of each creep coefficient on top
//! # suspension = 0.0       # relative 1σ of each spring and damper
//! # mass = 0.0             # relative 1σ of each mass and inertia
//!
//! [[track.segments]]       # see TrackLayout
//! type = "tangent"
//! length_m = 3125.0
//!
//! [track.irregularity]     # optional, see IrregularitySpec
//! level = "low"
//!
//! [contact]
//! model = "linear"         # or "profile", "delta_r"
//! conicity = 0.178         # or [λ1, λ2]
//! # profile: wheel = "s1002" | FILE, rail = "60e1" | FILE, inclination = 40.0
//! #          (1:N, inf: vertical), gauge_mm = 1435.0, back_to_back_mm = 1360.0,
//! #          contact_angle_effects = true
//! # delta_r: table = FILE (y_mm,delta_r_mm[,delta_gamma_rad]),
//! #          contact_angle_effects = true
//!
//! # [trailing_contact]     # optional, same keys: the trailing wheelset's contact
//!
//! [simulation]             # all optional
//! substep_s = 1e-4
//! sample_rate_hz = 1000.0
//! amplitude_window_m = 20.0
//!
//! [sensors]                # 1σ noise and constant biases, optional
//! accel_noise_mps2 = 0.1
//! gyro_noise_radps = 1e-3
//! # accel_bias_mps2 = [0.0, 0.0, 0.0]            # w1, w2, bogie
//! # gyro_bias_radps = 0.0
//! # accel_bias_drift_mps2_per_s = [0.0, 0.0, 0.0]
//! # gyro_bias_drift_radps_per_s = 0.0
//!
//! [recording]              # the `recorded` track geometry, optional
//! spacing_m = 0.25
//! noise_m = 3e-4
//! # offset_m = 0.0         # record distance = s (1 + scale_error) + offset_m
//! # scale_error = 0.0
//!
//! [initial]                # initial dynamic states by truth-CSV name, optional
//! yw1_m = 0.001
//! ```
//!
//! Unknown keys are rejected everywhere. Errors name the file, the line and
//! the dotted field (`simulation.substep_s`); an error inside a profile or
//! table file names that file and its line. File paths are relative to the
//! scenario file's directory ([`Scenario::from_file`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contact::{AssemblyParameters, ContactTable, TrackAssembly};
use crate::profile::ProfileSource;
use crate::track::layout::{line_of, segments_from_toml, toml_error};
use crate::track::{IrregularitySpec, RecordDistanceMap, TrackLayout};
use crate::vehicle::params::ScenarioVehicleToml;
use crate::vehicle::{N_DYNAMIC, State, VehicleDraw, VehicleParams, VehicleUncertainty};
use crate::{RailError, Result};

use super::speed::{SpeedProfile, SpeedSegment};

/// Conicity of the linear contact: one value for both wheelsets, or one each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ConicitySpec {
    /// The same conicity on both wheelsets.
    Both(f64),
    /// `[λ1, λ2]`: leading, trailing.
    Each([f64; 2]),
}

impl ConicitySpec {
    /// `[λ1, λ2]`.
    pub fn values(&self) -> [f64; 2] {
        match *self {
            ConicitySpec::Both(l) => [l, l],
            ConicitySpec::Each(l) => l,
        }
    }
}

fn default_wheel() -> ProfileSource {
    ProfileSource::S1002
}
fn default_rail() -> ProfileSource {
    ProfileSource::Rail60E1
}
fn default_inclination() -> f64 {
    40.0
}
fn default_gauge_mm() -> f64 {
    1435.0
}
fn default_back_to_back_mm() -> f64 {
    1360.0
}
fn default_true() -> bool {
    true
}

/// Nonlinear wheel-rail contact, a `[contact]` table with
/// `model = "profile"` (the rigid contact geometry of a wheel and a rail
/// profile) or `model = "delta_r"` (a given Δr table, `delta_r_table`).
///
/// The profiles are built-in (`s1002`, `60e1`) or measured point lists
/// ([`ProfileSource`]); with `delta_r_table` set the geometry is that table
/// ([`ContactTable::from_csv_file`]) and `wheel`, `rail`, `inclination`,
/// `gauge_mm`, `back_to_back_mm` are not used.
///
/// # Example
/// ```
/// use models_rail::simulator::ProfileContactSpec;
/// let spec = ProfileContactSpec { inclination: 30.0, ..ProfileContactSpec::default() };
/// assert_eq!(spec.model_name(), "profile");
/// let table = spec.contact_table()?; // S1002/60E1 1:30, solved over ±15 mm
/// assert!((table.equivalent_conicity_fn().tan_gamma_e(0.003) - 0.095).abs() < 0.03);
/// let dr = ProfileContactSpec::delta_r("dr.csv");
/// assert_eq!(dr.model_name(), "delta_r");
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileContactSpec {
    /// Wheel profile (both wheels): built-in `s1002` or a point-list file.
    #[serde(default = "default_wheel")]
    pub wheel: ProfileSource,
    /// Rail profile (both rails): built-in `60e1` or a point-list file.
    #[serde(default = "default_rail")]
    pub rail: ProfileSource,
    /// Rail inclination 1:N, e.g. 40; N > 1, `inf` for vertical rails.
    #[serde(default = "default_inclination")]
    pub inclination: f64,
    /// Track gauge (mm).
    #[serde(default = "default_gauge_mm")]
    pub gauge_mm: f64,
    /// Wheelset back-to-back distance (mm).
    #[serde(default = "default_back_to_back_mm")]
    pub back_to_back_mm: f64,
    /// Include the lateral force of the contact-angle difference
    /// (gravitational stiffness) and its spin-creep counterpart (for a Δr
    /// table only if it has a `delta_gamma_rad` column).
    #[serde(default = "default_true")]
    pub contact_angle_effects: bool,
    /// A Δr table file instead of the profiles (`model = "delta_r"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delta_r_table: Option<PathBuf>,
}

impl Default for ProfileContactSpec {
    /// S1002 on 60E1, 1:40, gauge 1435 mm, back-to-back 1360 mm, with the
    /// contact-angle forces.
    fn default() -> Self {
        ProfileContactSpec {
            wheel: default_wheel(),
            rail: default_rail(),
            inclination: default_inclination(),
            gauge_mm: default_gauge_mm(),
            back_to_back_mm: default_back_to_back_mm(),
            contact_angle_effects: true,
            delta_r_table: None,
        }
    }
}

impl ProfileContactSpec {
    /// The contact of a Δr table file (`model = "delta_r"`), with the
    /// contact-angle forces if the table has angles.
    pub fn delta_r(table: impl Into<PathBuf>) -> ProfileContactSpec {
        ProfileContactSpec {
            delta_r_table: Some(table.into()),
            ..ProfileContactSpec::default()
        }
    }

    /// `"profile"` or `"delta_r"`: the `model` of the scenario file.
    pub fn model_name(&self) -> &'static str {
        if self.delta_r_table.is_some() {
            "delta_r"
        } else {
            "profile"
        }
    }

    /// The assembly of the profiles: inclination, gauge and back-to-back,
    /// the other values DESIGN.md §4 defaults.
    pub fn assembly_parameters(&self) -> AssemblyParameters {
        AssemblyParameters {
            back_to_back_mm: self.back_to_back_mm,
            ..AssemblyParameters::with_inclination_and_gauge(self.inclination, self.gauge_mm)
        }
    }

    /// Checks the numbers; errors name the key (`inclination`, `gauge_mm`,
    /// `back_to_back_mm`, `table`).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`].
    pub fn validate(&self) -> Result<()> {
        if let Some(table) = &self.delta_r_table {
            if table.as_os_str().is_empty() {
                return Err(RailError::invalid(
                    "table",
                    "the Δr table file name is empty",
                ));
            }
            return Ok(());
        }
        for (key, source) in [("wheel", &self.wheel), ("rail", &self.rail)] {
            if source.path().is_some_and(|p| p.as_os_str().is_empty()) {
                return Err(RailError::invalid(key, "the profile file name is empty"));
            }
        }
        let n = self.inclination;
        if n.is_nan() || n <= 1.0 {
            return Err(RailError::invalid(
                "inclination",
                format!(
                    "rail inclination 1:N needs N > 1 (40 means 1:40; inf for vertical rails), got {n}"
                ),
            ));
        }
        let g = self.gauge_mm;
        if !(g.is_finite() && (1000.0..=2000.0).contains(&g)) {
            return Err(RailError::invalid(
                "gauge_mm",
                format!("track gauge must lie in 1000…2000 mm, got {g}"),
            ));
        }
        let b = self.back_to_back_mm;
        if !(b.is_finite() && b > 0.0 && b < g) {
            return Err(RailError::invalid(
                "back_to_back_mm",
                format!("back-to-back must be positive and below the gauge ({g} mm), got {b}"),
            ));
        }
        Ok(())
    }

    /// Reads the files the contact needs (the profiles or the table) without
    /// solving the contact: a quick check at load time.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the key (`wheel`, `rail`,
    /// `table`) for a file that cannot be read; the file's own
    /// [`RailError::Parse`] (its name and line) for a malformed one.
    pub fn check_files(&self) -> Result<()> {
        let unreadable = |key: &str, what: &str, e: RailError| match e {
            RailError::Io { path, source } => RailError::invalid(
                key,
                format!("cannot read the {what} `{}`: {source}", path.display()),
            ),
            other => other,
        };
        // A device or a directory is not a table (and /dev/zero would be
        // read for ever).
        let regular = |key: &str, what: &str, path: &Path| match std::fs::metadata(path) {
            Ok(m) if !m.is_file() => Err(RailError::invalid(
                key,
                format!("the {what} `{}` is not a regular file", path.display()),
            )),
            _ => Ok(()),
        };
        match &self.delta_r_table {
            Some(path) => {
                regular("table", "Δr table", path)?;
                ContactTable::from_csv_file(path)
                    .map_err(|e| unreadable("table", "Δr table", e))?;
            }
            None => {
                for (key, what, source) in [
                    ("wheel", "wheel profile", &self.wheel),
                    ("rail", "rail profile", &self.rail),
                ] {
                    if let Some(path) = source.path() {
                        regular(key, what, path)?;
                    }
                    source.load().map_err(|e| unreadable(key, what, e))?;
                }
            }
        }
        Ok(())
    }

    /// The contact table of this contact: the profiles' rigid contact solved
    /// over ±15 mm at 0.01 mm ([`ContactTable::from_assembly`]), or the Δr
    /// table read from its file.
    ///
    /// # Errors
    /// Profile and table file errors (file and line), invalid assembly
    /// values, contact-solution failures.
    pub fn contact_table(&self) -> Result<ContactTable> {
        match &self.delta_r_table {
            Some(path) => ContactTable::from_csv_file(path),
            None => {
                let track = TrackAssembly::symmetric(
                    self.assembly_parameters(),
                    self.wheel.load()?,
                    self.rail.load()?,
                )?;
                ContactTable::from_assembly(&track)
            }
        }
    }
}

/// The wheel-rail contact model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "lowercase", deny_unknown_fields)]
pub enum ContactSpec {
    /// Linear contact: the rolling-radius difference is 2 λ (y − y_irr).
    Linear {
        /// Equivalent conicity, one value or `[λ1, λ2]`.
        conicity: ConicitySpec,
    },
    /// Nonlinear contact geometry: from the wheel and rail profiles, or
    /// from a Δr table (`model = "delta_r"` in a scenario file, see
    /// [`ProfileContactSpec::delta_r_table`]).
    Profile(ProfileContactSpec),
}

impl ContactSpec {
    /// `"linear"`, `"profile"` or `"delta_r"`.
    pub fn model_name(&self) -> &'static str {
        match self {
            ContactSpec::Linear { .. } => "linear",
            ContactSpec::Profile(p) => p.model_name(),
        }
    }

    /// Checks the values; errors name the key within the table.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`].
    pub fn validate(&self) -> Result<()> {
        match self {
            ContactSpec::Linear { conicity } => {
                for (i, l) in conicity.values().iter().enumerate() {
                    if !(l.is_finite() && *l >= 0.0) {
                        return Err(RailError::invalid(
                            "conicity",
                            format!(
                                "conicity of wheelset {} must be non-negative, got {l}",
                                i + 1
                            ),
                        ));
                    }
                }
                Ok(())
            }
            ContactSpec::Profile(p) => p.validate(),
        }
    }
}

/// The `[contact]` table as written in a file (paths not yet resolved).
#[derive(Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
enum RawContact {
    Linear { conicity: ConicitySpec },
    Profile(RawProfileContact),
    DeltaR(RawDeltaRContact),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfileContact {
    wheel: Option<String>,
    rail: Option<String>,
    inclination: Option<f64>,
    gauge_mm: Option<f64>,
    back_to_back_mm: Option<f64>,
    contact_angle_effects: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDeltaRContact {
    table: String,
    contact_angle_effects: Option<bool>,
}

impl RawContact {
    /// The spec, with relative file paths taken relative to `base_dir`.
    fn resolve(self, base_dir: &Path) -> ContactSpec {
        match self {
            RawContact::Linear { conicity } => ContactSpec::Linear { conicity },
            RawContact::Profile(p) => {
                let d = ProfileContactSpec::default();
                ContactSpec::Profile(ProfileContactSpec {
                    wheel: p
                        .wheel
                        .map_or(d.wheel, |w| ProfileSource::wheel(&w).relative_to(base_dir)),
                    rail: p
                        .rail
                        .map_or(d.rail, |r| ProfileSource::rail(&r).relative_to(base_dir)),
                    inclination: p.inclination.unwrap_or(d.inclination),
                    gauge_mm: p.gauge_mm.unwrap_or(d.gauge_mm),
                    back_to_back_mm: p.back_to_back_mm.unwrap_or(d.back_to_back_mm),
                    contact_angle_effects: p.contact_angle_effects.unwrap_or(true),
                    delta_r_table: None,
                })
            }
            RawContact::DeltaR(t) => ContactSpec::Profile(ProfileContactSpec {
                contact_angle_effects: t.contact_angle_effects.unwrap_or(true),
                ..ProfileContactSpec::delta_r(if t.table.is_empty() {
                    PathBuf::new()
                } else {
                    base_dir.join(&t.table)
                })
            }),
        }
    }
}

fn default_substep_s() -> f64 {
    1e-4
}
fn default_sample_rate_hz() -> f64 {
    1000.0
}
fn default_amplitude_window_m() -> f64 {
    20.0
}

/// Integration and sampling, a `[simulation]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSettings {
    /// Largest RK4 step (s). The step used is the sample period divided by
    /// the smallest integer that makes it no larger than this.
    #[serde(default = "default_substep_s")]
    pub substep_s: f64,
    /// Sensor sampling rate (Hz).
    #[serde(default = "default_sample_rate_hz")]
    pub sample_rate_hz: f64,
    /// Length of track (m) over which the running maximum of |y_w − y_irr|
    /// defines the instantaneous amplitude for the true conicity (about one
    /// kinematic bogie wavelength).
    #[serde(default = "default_amplitude_window_m")]
    pub amplitude_window_m: f64,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            substep_s: default_substep_s(),
            sample_rate_hz: default_sample_rate_hz(),
            amplitude_window_m: default_amplitude_window_m(),
        }
    }
}

fn default_accel_noise() -> f64 {
    0.1
}
fn default_gyro_noise() -> f64 {
    1e-3
}

/// Sensor errors, a `[sensors]` table: white Gaussian noise (1σ) and a
/// bias, an offset b + ḃ t added to the noisy reading at time t (s since
/// the start). The bias is a sensor error like the noise: it is in the
/// measurement CSV and not in the truth's `measurement_clean`, which stays
/// the physical specific force and yaw rate.
///
/// # Example
/// ```
/// use models_rail::simulator::{Scenario, Simulator};
/// let mut s = Scenario::paper("tangent-1in40")?;
/// s.duration_s = 0.01;
/// s.sensors.gyro_noise_radps = 0.0;
/// s.sensors.gyro_bias_radps = 2e-3;
/// for x in Simulator::new(&s)? {
///     let x = x?;
///     let error = x.measurement.gyro_bogie_radps - x.truth.measurement_clean.gyro_bogie_radps;
///     assert!((error - 2e-3).abs() < 1e-12);
/// }
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Accelerometers (m/s², 1σ).
    #[serde(default = "default_accel_noise")]
    pub accel_noise_mps2: f64,
    /// Gyro (rad/s, 1σ).
    #[serde(default = "default_gyro_noise")]
    pub gyro_noise_radps: f64,
    /// Constant accelerometer biases `[wheelset 1, wheelset 2, bogie]`
    /// (m/s²), default zero.
    #[serde(default)]
    pub accel_bias_mps2: [f64; 3],
    /// Constant gyro bias (rad/s), default zero.
    #[serde(default)]
    pub gyro_bias_radps: f64,
    /// Linear drift of the accelerometer biases `[w1, w2, bogie]`
    /// (m/s² per s), default zero.
    #[serde(default)]
    pub accel_bias_drift_mps2_per_s: [f64; 3],
    /// Linear drift of the gyro bias (rad/s per s), default zero.
    #[serde(default)]
    pub gyro_bias_drift_radps_per_s: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        SensorNoise {
            accel_noise_mps2: default_accel_noise(),
            gyro_noise_radps: default_gyro_noise(),
            accel_bias_mps2: [0.0; 3],
            gyro_bias_radps: 0.0,
            accel_bias_drift_mps2_per_s: [0.0; 3],
            gyro_bias_drift_radps_per_s: 0.0,
        }
    }
}

impl SensorNoise {
    /// The biases at `t_s` (s since the start): `[w1, w2, gyro, bogie]`
    /// in the order of [`crate::simulator::Measurement::to_array`]
    /// (m/s², m/s², rad/s, m/s²).
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::SensorNoise;
    /// let s = SensorNoise { gyro_bias_radps: 1e-3, gyro_bias_drift_radps_per_s: 1e-5,
    ///                       ..SensorNoise::default() };
    /// assert_eq!(s.bias_at(10.0), [0.0, 0.0, 1e-3 + 1e-4, 0.0]);
    /// ```
    pub fn bias_at(&self, t_s: f64) -> [f64; 4] {
        let (a, da) = (self.accel_bias_mps2, self.accel_bias_drift_mps2_per_s);
        [
            a[0] + da[0] * t_s,
            a[1] + da[1] * t_s,
            self.gyro_bias_radps + self.gyro_bias_drift_radps_per_s * t_s,
            a[2] + da[2] * t_s,
        ]
    }

    /// Whether any bias or drift is non-zero.
    pub fn has_bias(&self) -> bool {
        self.accel_bias_mps2
            .iter()
            .chain(&self.accel_bias_drift_mps2_per_s)
            .chain([&self.gyro_bias_radps, &self.gyro_bias_drift_radps_per_s])
            .any(|&b| b != 0.0)
    }
}

fn default_recording_spacing() -> f64 {
    0.25
}
fn default_recording_noise() -> f64 {
    3e-4
}

/// The `recorded` track geometry, a `[recording]` table.
///
/// Sign convention of the distance error: a feature at true bogie-frame
/// distance s appears in the record at distance s (1 + `scale_error`) +
/// `offset_m`, so an estimator must look up the record at s + d (d =
/// `offset_m`, no scale error) to find what the vehicle met at s.
///
/// # Example
/// ```
/// use models_rail::simulator::RecordingSettings;
/// let r = RecordingSettings { offset_m: 12.5, ..RecordingSettings::default() };
/// assert_eq!(r.distance_map().record_distance_m(100.0), 112.5);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingSettings {
    /// Grid spacing (m).
    #[serde(default = "default_recording_spacing")]
    pub spacing_m: f64,
    /// Alignment measurement noise (m, 1σ).
    #[serde(default = "default_recording_noise")]
    pub noise_m: f64,
    /// Offset of the record's distances against the truth's (m): a feature
    /// at true distance s is recorded at s + `offset_m` (default 0).
    #[serde(default)]
    pub offset_m: f64,
    /// Relative scale error of the record's distances (e.g. 1e-4, an
    /// odometer 0.01 % long): recorded at s (1 + `scale_error`) +
    /// `offset_m`; |scale_error| ≤ 0.1, default 0.
    #[serde(default)]
    pub scale_error: f64,
}

impl Default for RecordingSettings {
    fn default() -> Self {
        RecordingSettings {
            spacing_m: default_recording_spacing(),
            noise_m: default_recording_noise(),
            offset_m: 0.0,
            scale_error: 0.0,
        }
    }
}

impl RecordingSettings {
    /// The map from true to recorded distance of these settings.
    pub fn distance_map(&self) -> RecordDistanceMap {
        RecordDistanceMap {
            offset_m: self.offset_m,
            scale_error: self.scale_error,
        }
    }
}

/// A validated scenario. Fields are public so a program (or test) can adjust
/// a loaded scenario; [`crate::simulator::Simulator::new`] validates again.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (e.g. `tangent-1in40`).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Speed at the start (m/s); constant unless [`Scenario::speed`] has
    /// segments.
    pub speed_mps: f64,
    /// The speed profile (`[[speed]]` tables, in order; empty: constant
    /// [`Scenario::speed_mps`]); see [`Scenario::speed_profile`].
    pub speed: Vec<SpeedSegment>,
    /// Seed of the irregularity, the sensor noise, the recording noise and
    /// the truth vehicle's draw.
    pub seed: u64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Position of the bogie centre at t = 0 (m along the track).
    pub start_distance_m: f64,
    /// The nominal vehicle (what an estimator is told); the simulator
    /// integrates [`Scenario::truth_vehicle`], drawn around it.
    pub vehicle: VehicleParams,
    /// Uncertainty of the truth vehicle (`[vehicle.uncertainty]`; all zero:
    /// the truth vehicle is [`Scenario::vehicle`]).
    pub vehicle_uncertainty: VehicleUncertainty,
    /// The design track.
    pub layout: TrackLayout,
    /// Lateral alignment irregularity; `None` for perfect track.
    pub irregularity: Option<IrregularitySpec>,
    /// The wheel-rail contact (of both wheelsets unless
    /// [`Scenario::trailing_contact`] is given).
    pub contact: ContactSpec,
    /// The trailing wheelset's contact (`[trailing_contact]`), if it differs
    /// from the leading one's. With linear contact each wheelset takes its
    /// own element of its contact's conicity (`[λ1, λ2]`: λ2 here).
    pub trailing_contact: Option<ContactSpec>,
    /// Integration and sampling.
    pub simulation: SimulationSettings,
    /// Sensor noise.
    pub sensors: SensorNoise,
    /// Recorded track geometry.
    pub recording: RecordingSettings,
    /// Initial values of the 14 dynamic states (order of [`State`]).
    pub initial_state: [f64; N_DYNAMIC],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackToml {
    segments: Vec<toml::Spanned<toml::Table>>,
    #[serde(default)]
    irregularity: Option<IrregularitySpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioToml {
    name: String,
    #[serde(default)]
    description: String,
    speed_kmh: f64,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    duration_s: Option<f64>,
    #[serde(default)]
    start_distance_m: f64,
    #[serde(default)]
    speed: Vec<SpeedToml>,
    #[serde(default)]
    vehicle: ScenarioVehicleToml,
    track: TrackToml,
    contact: RawContact,
    #[serde(default)]
    trailing_contact: Option<RawContact>,
    #[serde(default)]
    simulation: SimulationSettings,
    #[serde(default)]
    sensors: SensorNoise,
    #[serde(default)]
    recording: RecordingSettings,
    #[serde(default)]
    initial: BTreeMap<String, f64>,
}

/// One `[[speed]]` table as written (km/h), with the values' positions for
/// error messages.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpeedToml {
    length_m: toml::Spanned<f64>,
    end_speed_kmh: toml::Spanned<f64>,
}

/// The paper's scenarios shipped under `scenarios/`, by name.
const PAPER_SCENARIOS: [(&str, &str); 3] = [
    (
        "tangent-1in40",
        include_str!("../../../../scenarios/tangent-1in40.toml"),
    ),
    (
        "tangent-1in30",
        include_str!("../../../../scenarios/tangent-1in30.toml"),
    ),
    (
        "curves-s1002-1in40",
        include_str!("../../../../scenarios/curves-s1002-1in40.toml"),
    ),
];

/// 1-based line of `key` inside `[table]` (`""` for the top level) in a
/// TOML text, 0 if not found. Good enough for the flat files this crate reads.
fn key_line(text: &str, table: &str, key: &str) -> usize {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').trim().to_owned();
            continue;
        }
        if current == table
            && let Some(rest) = t.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return i + 1;
        }
    }
    0
}

/// A `speed[i].<key>` field of [`Scenario::validate`] as a file names it
/// (`end_speed_mps` is `end_speed_kmh`), and its line (0 if unknown).
fn speed_field_in_file(field: &str, lines: &[[usize; 2]]) -> (String, usize) {
    let parsed = field
        .strip_prefix("speed[")
        .and_then(|r| r.split_once("]."))
        .and_then(|(i, key)| Some((i.parse::<usize>().ok()?, key)));
    match parsed {
        Some((i, key)) => {
            let (key, slot) = match key {
                "end_speed_mps" => ("end_speed_kmh", 1),
                other => (other, 0),
            };
            let line = lines.get(i).map_or(0, |l| l[slot]);
            (format!("speed[{i}].{key}"), line)
        }
        None => (field.to_owned(), 0),
    }
}

/// The `[vehicle.uncertainty]` table: each key at its own line, unknown
/// keys and σ out of range named with their line.
fn uncertainty_from_toml(
    table: Option<&BTreeMap<String, toml::Spanned<f64>>>,
    text: &str,
    source_name: &str,
) -> Result<VehicleUncertainty> {
    let mut u = VehicleUncertainty::default();
    let Some(table) = table else {
        return Ok(u);
    };
    for (key, value) in table {
        let line = line_of(text, value.span().start);
        let field = format!("vehicle.uncertainty.{key}");
        let slot = match key.as_str() {
            "creep" => &mut u.creep,
            "suspension" => &mut u.suspension,
            "mass" => &mut u.mass,
            "creep_spread" => &mut u.creep_spread,
            _ => {
                return Err(RailError::parse(
                    source_name,
                    line,
                    Some(&field),
                    "unknown key; expected one of creep, creep_spread, suspension, mass",
                ));
            }
        };
        *slot = *value.get_ref();
        let mut one = VehicleUncertainty::default();
        match key.as_str() {
            "creep" => one.creep = *slot,
            "suspension" => one.suspension = *slot,
            "mass" => one.mass = *slot,
            _ => one.creep_spread = *slot,
        }
        one.validate().map_err(|e| match e {
            RailError::InvalidParameter { message, .. } => {
                RailError::parse(source_name, line, Some(&field), message)
            }
            other => other,
        })?;
    }
    Ok(u)
}

impl Scenario {
    /// Names of the scenarios of the paper shipped with the crate.
    pub const PAPER_NAMES: [&'static str; 3] =
        ["tangent-1in40", "tangent-1in30", "curves-s1002-1in40"];

    /// One of the paper's scenarios (DESIGN.md §5) as shipped in `scenarios/`.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] (`scenario`) for an unknown name.
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::Scenario;
    /// let s = Scenario::paper("tangent-1in40")?;
    /// assert!((s.duration_s - 45.0).abs() < 1e-9);
    /// assert!((s.speed_mps - 250.0 / 3.6).abs() < 1e-12);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn paper(name: &str) -> Result<Scenario> {
        let (n, text) = PAPER_SCENARIOS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| {
                RailError::invalid(
                    "scenario",
                    format!(
                        "unknown paper scenario `{name}`; known: {:?}",
                        Self::PAPER_NAMES
                    ),
                )
            })?;
        Scenario::from_toml_str(text, &format!("scenarios/{n}.toml"))
    }

    /// Reads a scenario file. File paths in it (profiles, tables) are
    /// relative to the file's directory.
    ///
    /// # Errors
    /// [`RailError::Io`] if it cannot be read; otherwise as
    /// [`Scenario::from_toml_str`] with the file name.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RailError::Io {
            path: path.to_owned(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        Scenario::from_toml_str_in(&text, &path.display().to_string(), dir)
    }

    /// Parses and validates a scenario from TOML text; file paths in it are
    /// relative to the current directory (see [`Scenario::from_toml_str_in`]).
    ///
    /// # Errors
    /// [`RailError::Parse`] naming `source_name`, the line and the dotted
    /// field for malformed TOML, unknown keys and invalid values.
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::Scenario;
    /// let text = r#"
    /// name = "short"
    /// speed_kmh = 100.0
    /// [[track.segments]]
    /// type = "tangent"
    /// length_m = 100.0
    /// [contact]
    /// model = "linear"
    /// conicity = 0.2
    /// [simulation]
    /// substep_s = -1.0
    /// "#;
    /// let e = Scenario::from_toml_str(text, "short.toml").unwrap_err();
    /// assert_eq!(e.to_string(), "short.toml:11: field `simulation.substep_s`: must be positive and finite, got -1");
    /// ```
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Scenario> {
        Scenario::from_toml_str_in(text, source_name, Path::new(""))
    }

    /// [`Scenario::from_toml_str`] with relative file paths taken relative
    /// to `base_dir`. The profile and table files are read (not solved) to
    /// check them: a missing one is an error at the scenario's line and key
    /// (`contact.wheel`), a malformed one the file's own error with its line.
    ///
    /// # Errors
    /// As [`Scenario::from_toml_str`]; profile and table file errors.
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::Scenario;
    /// use std::path::Path;
    /// let text = r#"
    /// name = "worn"
    /// speed_kmh = 100.0
    /// [[track.segments]]
    /// type = "tangent"
    /// length_m = 100.0
    /// [contact]
    /// model = "delta_r"
    /// table = "dr_worn.csv"
    /// "#;
    /// let e = Scenario::from_toml_str_in(text, "worn.toml", Path::new("/nonexistent")).unwrap_err();
    /// let msg = e.to_string();
    /// assert!(msg.starts_with("worn.toml:9: field `contact.table`: cannot read"), "{msg}");
    /// assert!(msg.contains("/nonexistent/dr_worn.csv"), "{msg}");
    /// ```
    pub fn from_toml_str_in(text: &str, source_name: &str, base_dir: &Path) -> Result<Scenario> {
        let raw: ScenarioToml =
            toml::from_str(text).map_err(|e| toml_error(&e, text, source_name))?;
        let at = |table: &str, e: RailError| -> RailError {
            match e {
                RailError::InvalidParameter { field, message } => RailError::parse(
                    source_name,
                    key_line(text, table, &field),
                    Some(&format!("{table}.{field}")),
                    message,
                ),
                other => other,
            }
        };
        let vehicle =
            VehicleParams::from_raw(&raw.vehicle.overrides(), text, source_name, "vehicle.")?;
        let vehicle_uncertainty =
            uncertainty_from_toml(raw.vehicle.uncertainty.as_ref(), text, source_name)?;
        let segments = segments_from_toml(raw.track.segments, text, source_name, "track.segments")?;
        let segments_line = text
            .find("[[track.segments]]")
            .map_or(0, |pos| line_of(text, pos));
        let layout = TrackLayout::new(segments).map_err(|e| match e {
            RailError::InvalidParameter { field, message } => RailError::parse(
                source_name,
                segments_line,
                Some(&format!("track.{field}")),
                message,
            ),
            other => other,
        })?;
        if let Some(irr) = &raw.track.irregularity {
            irr.validate().map_err(|e| at("track.irregularity", e))?;
        }
        let mut initial_state = [0.0; N_DYNAMIC];
        for (key, value) in &raw.initial {
            let idx = State::ALL[..N_DYNAMIC]
                .iter()
                .position(|s| s.csv_name() == key)
                .ok_or_else(|| {
                    RailError::parse(
                        source_name,
                        key_line(text, "initial", key),
                        Some(&format!("initial.{key}")),
                        format!(
                            "unknown state; expected one of {:?}",
                            State::ALL[..N_DYNAMIC]
                                .iter()
                                .map(|s| s.csv_name())
                                .collect::<Vec<_>>()
                        ),
                    )
                })?;
            initial_state[idx] = *value;
        }
        let speed_mps = raw.speed_kmh / 3.6;
        // Lines of each [[speed]] table's `length_m` and `end_speed_kmh`.
        let speed_lines: Vec<[usize; 2]> = raw
            .speed
            .iter()
            .map(|s| {
                [
                    line_of(text, s.length_m.span().start),
                    line_of(text, s.end_speed_kmh.span().start),
                ]
            })
            .collect();
        // The values as written (km/h), so the message gives them so.
        for (i, seg) in raw.speed.iter().enumerate() {
            for (key, value, slot) in [
                ("length_m", *seg.length_m.get_ref(), 0),
                ("end_speed_kmh", *seg.end_speed_kmh.get_ref(), 1),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(RailError::parse(
                        source_name,
                        speed_lines[i][slot],
                        Some(&format!("speed[{i}].{key}")),
                        format!("must be positive and finite, got {value}"),
                    ));
                }
            }
        }
        let speed: Vec<SpeedSegment> = raw
            .speed
            .iter()
            .map(|s| SpeedSegment {
                length_m: *s.length_m.get_ref(),
                end_speed_mps: *s.end_speed_kmh.get_ref() / 3.6,
            })
            .collect();
        let duration_s = match raw.duration_s {
            Some(d) => d,
            None if speed.is_empty() => (layout.length_m() - raw.start_distance_m) / speed_mps,
            // Until the bogie centre leaves the layout (NaN for an invalid
            // profile, which validation reports).
            None => SpeedProfile::new(raw.start_distance_m, speed_mps, &speed)
                .map_or(f64::NAN, |p| p.time_at_distance_s(layout.length_m())),
        };
        let scenario = Scenario {
            name: raw.name,
            description: raw.description,
            speed_mps,
            speed,
            seed: raw.seed,
            duration_s,
            start_distance_m: raw.start_distance_m,
            vehicle,
            vehicle_uncertainty,
            layout,
            irregularity: raw.track.irregularity,
            contact: raw.contact.resolve(base_dir),
            trailing_contact: raw.trailing_contact.map(|c| c.resolve(base_dir)),
            simulation: raw.simulation,
            sensors: raw.sensors,
            recording: raw.recording,
            initial_state,
        };
        let locate = |e: RailError| match e {
            // `speed[i].end_speed_mps` is `speed[i].end_speed_kmh` in files.
            RailError::InvalidParameter { field, message } if field.starts_with("speed[") => {
                let (shown, line) = speed_field_in_file(&field, &speed_lines);
                RailError::parse(source_name, line, Some(&shown), message)
            }
            RailError::InvalidParameter { field, message } => {
                let (table, key) = match field.rsplit_once('.') {
                    Some((t, k)) => (t.to_owned(), k.to_owned()),
                    None => (String::new(), field.clone()),
                };
                // `speed_mps` is given as speed_kmh in files.
                let key = if key == "speed_mps" {
                    "speed_kmh".into()
                } else {
                    key
                };
                let shown = if table.is_empty() {
                    key.clone()
                } else {
                    format!("{table}.{key}")
                };
                // `accel_bias_mps2[1]` is on the line of `accel_bias_mps2`.
                let line_key = key.split('[').next().unwrap_or(&key);
                RailError::parse(
                    source_name,
                    key_line(text, &table, line_key),
                    Some(&shown),
                    message,
                )
            }
            other => other,
        };
        scenario.validate().map_err(locate)?;
        for (table, spec) in [
            ("contact", Some(&scenario.contact)),
            ("trailing_contact", scenario.trailing_contact.as_ref()),
        ] {
            if let Some(ContactSpec::Profile(p)) = spec {
                p.check_files()
                    .map_err(|e| locate(crate::simulator::prefix_field(e, &format!("{table}."))))?;
            }
        }
        Ok(scenario)
    }

    /// Checks the scenario's values (also those a program changed after
    /// loading).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] with the dotted field name.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    field,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        let finite = |field: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(RailError::invalid(
                    field,
                    format!("must be finite, got {v}"),
                ))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    field,
                    format!("must be non-negative and finite, got {v}"),
                ))
            }
        };
        positive("speed_mps", self.speed_mps)?;
        if !self.start_distance_m.is_finite() {
            return Err(RailError::invalid("start_distance_m", "must be finite"));
        }
        self.speed_profile()?;
        positive("duration_s", self.duration_s)?;
        self.vehicle
            .validate()
            .map_err(|e| crate::simulator::prefix_field(e, "vehicle."))?;
        let sim = &self.simulation;
        positive("simulation.substep_s", sim.substep_s)?;
        positive("simulation.sample_rate_hz", sim.sample_rate_hz)?;
        positive("simulation.amplitude_window_m", sim.amplitude_window_m)?;
        if sim.substep_s > 1.0 / sim.sample_rate_hz {
            return Err(RailError::invalid(
                "simulation.substep_s",
                format!(
                    "must not exceed the sample period {} s, got {} s",
                    1.0 / sim.sample_rate_hz,
                    sim.substep_s
                ),
            ));
        }
        let samples = self.duration_s * sim.sample_rate_hz;
        if samples > 1e9 {
            return Err(RailError::invalid(
                "duration_s",
                format!("{samples} samples is more than this simulator will produce (1e9)"),
            ));
        }
        if (1.0 / sim.sample_rate_hz) / sim.substep_s > 1e6 {
            return Err(RailError::invalid(
                "simulation.substep_s",
                "more than a million substeps per sample",
            ));
        }
        non_negative("sensors.accel_noise_mps2", self.sensors.accel_noise_mps2)?;
        non_negative("sensors.gyro_noise_radps", self.sensors.gyro_noise_radps)?;
        for (i, b) in self.sensors.accel_bias_mps2.iter().enumerate() {
            finite(&format!("sensors.accel_bias_mps2[{i}]"), *b)?;
        }
        for (i, b) in self.sensors.accel_bias_drift_mps2_per_s.iter().enumerate() {
            finite(&format!("sensors.accel_bias_drift_mps2_per_s[{i}]"), *b)?;
        }
        finite("sensors.gyro_bias_radps", self.sensors.gyro_bias_radps)?;
        finite(
            "sensors.gyro_bias_drift_radps_per_s",
            self.sensors.gyro_bias_drift_radps_per_s,
        )?;
        positive("recording.spacing_m", self.recording.spacing_m)?;
        non_negative("recording.noise_m", self.recording.noise_m)?;
        self.recording
            .distance_map()
            .validate()
            .map_err(|e| crate::simulator::prefix_field(e, "recording."))?;
        for (i, v) in self.initial_state.iter().enumerate() {
            if !v.is_finite() {
                return Err(RailError::invalid(
                    format!("initial.{}", State::ALL[i].csv_name()),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        if let Some(irr) = &self.irregularity {
            irr.validate()
                .map_err(|e| crate::simulator::prefix_field(e, "track.irregularity."))?;
        }
        self.vehicle_uncertainty
            .validate()
            .map_err(|e| crate::simulator::prefix_field(e, "vehicle.uncertainty."))?;
        self.contact
            .validate()
            .map_err(|e| crate::simulator::prefix_field(e, "contact."))?;
        if let Some(c) = &self.trailing_contact {
            c.validate()
                .map_err(|e| crate::simulator::prefix_field(e, "trailing_contact."))?;
        }
        Ok(())
    }

    /// The contact of wheelset `i` (0 leading, 1 trailing): the
    /// `[trailing_contact]` for the trailing one if given, else `[contact]`.
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{ContactSpec, ConicitySpec, Scenario};
    /// let mut s = Scenario::paper("tangent-1in40")?;
    /// assert_eq!(s.wheelset_contact(1), &s.contact);
    /// s.trailing_contact = Some(ContactSpec::Linear { conicity: ConicitySpec::Both(0.25) });
    /// assert_eq!(s.wheelset_contact(1).model_name(), "linear");
    /// assert_ne!(s.wheelset_contact(1), &s.contact);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn wheelset_contact(&self, i: usize) -> &ContactSpec {
        match (i, &self.trailing_contact) {
            (1, Some(c)) => c,
            _ => &self.contact,
        }
    }

    /// The truth vehicle and the factors drawn for it: the nominal
    /// [`Scenario::vehicle`] with the [`Scenario::vehicle_uncertainty`]
    /// drawn from the scenario's seed (ChaCha20 stream 3, see
    /// [`crate::vehicle::uncertainty`]).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] (`vehicle.uncertainty.*`,
    /// `vehicle.*`) for invalid values.
    pub fn truth_vehicle_draw(&self) -> Result<VehicleDraw> {
        self.vehicle_uncertainty
            .validate()
            .map_err(|e| crate::simulator::prefix_field(e, "vehicle.uncertainty."))?;
        self.vehicle_uncertainty
            .draw(&self.vehicle, self.seed)
            .map_err(|e| crate::simulator::prefix_field(e, "vehicle."))
    }

    /// The vehicle the simulator integrates: [`Scenario::vehicle`] with the
    /// uncertainty drawn (equal to it bit for bit when every σ is 0).
    ///
    /// # Errors
    /// As [`Scenario::truth_vehicle_draw`].
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::Scenario;
    /// let mut s = Scenario::paper("tangent-1in40")?;
    /// assert_eq!(s.truth_vehicle()?, s.vehicle); // no [vehicle.uncertainty]
    /// s.vehicle_uncertainty.suspension = 0.1;
    /// let truth = s.truth_vehicle()?;
    /// assert_ne!(truth.k_y_n_per_m, s.vehicle.k_y_n_per_m);
    /// assert_eq!(truth.f11_n, s.vehicle.f11_n); // creep σ is still 0
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn truth_vehicle(&self) -> Result<VehicleParams> {
        Ok(self.truth_vehicle_draw()?.vehicle)
    }

    /// The bogie's speed over time: [`Scenario::speed_mps`] from
    /// [`Scenario::start_distance_m`] through the [`Scenario::speed`]
    /// segments ([`SpeedProfile::new`]).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the field (`speed_mps`,
    /// `speed[i].length_m`, `speed[i].end_speed_mps`; in a file
    /// `speed[i].end_speed_kmh`).
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{Scenario, SpeedSegment};
    /// let mut s = Scenario::paper("tangent-1in40")?;
    /// s.speed_mps = 160.0 / 3.6;
    /// s.speed = vec![SpeedSegment { length_m: 2000.0, end_speed_mps: 250.0 / 3.6 }];
    /// let p = s.speed_profile()?;
    /// assert!((p.speed_at_distance_mps(1000.0) * 3.6 - 205.0).abs() < 1e-9);
    /// s.speed[0].end_speed_mps = -1.0;
    /// assert_eq!(s.speed_profile().unwrap_err().to_string(),
    ///            "invalid `speed[0].end_speed_mps`: must be positive and finite, got -1");
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn speed_profile(&self) -> Result<SpeedProfile> {
        SpeedProfile::new(self.start_distance_m, self.speed_mps, &self.speed)
    }

    /// Distance of the bogie centre at time `t_s` (m), following the speed
    /// profile ([`Scenario::speed_profile`]; NaN if that is invalid, which
    /// [`Scenario::validate`] reports).
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::Scenario;
    /// let s = Scenario::paper("tangent-1in40")?;
    /// assert_eq!(s.bogie_distance_m(2.0), 2.0 * s.speed_mps);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn bogie_distance_m(&self, t_s: f64) -> f64 {
        if self.speed.is_empty() {
            return self.start_distance_m + self.speed_mps * t_s;
        }
        self.speed_profile().map_or(f64::NAN, |p| p.distance_m(t_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "t"
speed_kmh = 36.0
[[track.segments]]
type = "tangent"
length_m = 100.0
[contact]
model = "linear"
conicity = [0.1, 0.2]
"#;

    #[test]
    fn minimal_file_takes_the_defaults() {
        let s = Scenario::from_toml_str(MINIMAL, "m.toml").unwrap();
        assert_eq!(s.speed_mps, 10.0);
        assert_eq!(s.duration_s, 10.0);
        assert_eq!(s.simulation, SimulationSettings::default());
        assert_eq!(s.sensors.accel_noise_mps2, 0.1);
        assert_eq!(s.recording.spacing_m, 0.25);
        assert_eq!(s.vehicle, VehicleParams::design_default().unwrap());
        assert!(
            matches!(s.contact, ContactSpec::Linear { conicity } if conicity.values() == [0.1, 0.2])
        );
    }

    #[test]
    fn unknown_keys_are_rejected_with_file_and_line() {
        let text = format!("{MINIMAL}\n[sensors]\naccel_noise = 0.2\n");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("m.toml:"), "{msg}");
        assert!(msg.contains("accel_noise"), "{msg}");
        let text = format!("{MINIMAL}\n[initial]\nyw3_m = 0.2\n");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { line: 12, field: Some(ref f), .. } if f == "initial.yw3_m"),
            "{e}"
        );
        let text = MINIMAL.replace("speed_kmh = 36.0", "speed_kmh = 36.0\ncolour = \"red\"");
        assert!(Scenario::from_toml_str(&text, "m.toml").is_err());
    }

    #[test]
    fn invalid_values_name_the_field() {
        let text = MINIMAL.replace("speed_kmh = 36.0", "speed_kmh = -36.0");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { line: 3, field: Some(ref f), .. } if f == "speed_kmh"),
            "{e}"
        );
        let text = format!("{MINIMAL}\n[vehicle]\nm_b_kg = 0.0\n");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { line: 12, field: Some(ref f), .. } if f == "vehicle.m_b_kg"),
            "{e}"
        );
        let text = MINIMAL.replace("length_m = 100.0", "length_m = -1.0");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { field: Some(ref f), .. } if f == "track.segments[0].length_m"),
            "{e}"
        );
        let text = MINIMAL.replace("conicity = [0.1, 0.2]", "conicity = [0.1, -0.2]");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { line: 9, field: Some(ref f), .. } if f == "contact.conicity"),
            "{e}"
        );
        let text = format!("{MINIMAL}\n[track.irregularity]\nlevel = \"low\"\ncomponents = 0\n");
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err();
        assert!(
            matches!(e, RailError::Parse { line: 13, field: Some(ref f), .. } if f == "track.irregularity.components"),
            "{e}"
        );
    }

    #[test]
    fn paper_scenarios_load() {
        for name in Scenario::PAPER_NAMES {
            let s = Scenario::paper(name).unwrap();
            assert_eq!(s.name, name);
            assert!((s.speed_mps * 3.6 - 250.0).abs() < 1e-9);
        }
        assert!(Scenario::paper("nope").is_err());
    }
}
