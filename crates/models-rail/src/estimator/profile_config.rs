//! The settings of the profile estimator, the `[estimator.profile]` table.
//!
//! Every value is a decision recorded in docs/estimator.md ("Profiled
//! contact"): the knot grid, the prior of Δr, the nuisance parameters and
//! their tolerances, the centring prior and the start-up schedule.

use serde::{Deserialize, Serialize};

use crate::{RailError, Result};

/// Which contact model the estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// Linear contact: one equivalent conicity λ per wheelset (the paper's
    /// model; [`super::ConicityEstimator`]).
    #[default]
    Linear,
    /// Profiled contact: each wheelset's rolling-radius difference Δr(y)
    /// on knots, reported through EN 15302 as tanγe(ŷ), tanγe(3 mm) and Np
    /// ([`super::ProfileEstimator`], through [`super::ConicityEstimator`]).
    Profile,
}

impl ContactModel {
    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            ContactModel::Linear => "linear",
            ContactModel::Profile => "profile",
        }
    }
}

/// Half width of the knot grid of Δr (mm): Δr is estimated on ±8 mm and
/// continues linearly beyond. It covers the flange root and the flange
/// (contact there at 5–8 mm for standard gauge and back-to-back), which the
/// leading wheelset reaches on ERRI-low track; with the grid ending at 6 mm
/// flange impacts could not be represented and threw the filter off track.
pub const KNOT_HALF_WIDTH_MM: f64 = 8.0;

/// Knot spacing of Δr (mm). The grid is fixed (33 knots per wheelset): the
/// fixed-size filter is compiled for it.
pub const KNOT_STEP_MM: f64 = 0.5;

/// Settings of the profile estimator (`[estimator.profile]`; every key
/// optional).
///
/// ```
/// use models_rail::estimator::ProfileSettings;
/// let s: ProfileSettings = toml::from_str("creep_sd = 0.2\nsuspension_sd = 0.15")?;
/// assert_eq!(s.creep_sd, 0.2);
/// assert_eq!(s.smoothing_mm, 0.15);
/// s.validate()?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProfileSettings {
    /// Gaussian rounding of the kinks of the piecewise-linear Δr (mm).
    pub smoothing_mm: f64,
    /// Prior: standard deviation of the increment of Δr between
    /// neighbouring knots on the tread, |y| ≤ `flange_from_mm` (mm).
    pub increment_sd_mm: f64,
    /// Prior: the same beyond `flange_from_mm`, where the flange makes Δr
    /// rise steeply (mm).
    pub flange_increment_sd_mm: f64,
    /// Where the flange region of the prior begins (mm).
    pub flange_from_mm: f64,
    /// Prior mean: where the flange rises (mm from the rolling centre).
    /// Beyond it the prior mean of Δr leaves the cone and climbs at
    /// `flange_slope`, as every wheel's does at its flange. 6.0 mm: the
    /// flange of S1002 on 60E1 at gauge 1435 and back-to-back 1360 meets
    /// the rail gauge corner at 6.2–6.3 mm of lateral displacement
    /// (`conicity geometry`), and the EN 15302 Annex E test functions
    /// put their flange at the same place. A wider gauge or a thinner
    /// (worn) flange moves it outwards: set it from the measured gauge
    /// and flange thickness, half of the change of the flangeway
    /// clearance.
    pub flange_root_mm: f64,
    /// Prior mean: the slope of Δr beyond `flange_root_mm` (mm per mm);
    /// 0 (the default) keeps the cone. The flange of S1002 raises Δr by
    /// 5–12 mm within the first 0.5–1 mm of flange contact, so 8 is the
    /// physical choice where the flange position is known; on research
    /// seeds 301–303 of the service cases it did not keep more runs on
    /// track than the cone (the runs that lose track do so at the flange
    /// root jump, 4.7–5.4 mm, inside the tread prior), so it is not the
    /// default.
    pub flange_slope: f64,
    /// Prior: correlation of neighbouring increments on the same side.
    pub increment_correlation: f64,
    /// Prior: correlation of an increment with its mirror image across the
    /// rolling centre (0, the default: the two sides independent). The two
    /// wheels of a wheelset are turned to one profile and wear alike, so
    /// Δr is nearly odd about the rolling centre; a sideways shift of the
    /// estimated Δr (the direction the sensors cannot see) adds an even
    /// part, which this makes (1 − ρ_m)/(1 + ρ_m) as likely in variance as
    /// the odd part. 0.95 kept S1002/60E1 1:30 and E9 on track on research
    /// seeds 301–303 and brought E9 from −11 / −22 % to −3 / −7 %, but on
    /// 304–305 and on the CI seeds 2001–2005 it made E5 (Δr(0) = 1 mm, an
    /// equilibrium 1.9 mm off centre that the centring prior pulls back)
    /// worse: E5's trailing wheelset within the band on 3 of 5 CI seeds
    /// instead of 5. So it is not the default (docs/estimator.md).
    pub mirror_correlation: f64,
    /// Prior: standard deviation of Δr at y = 0 (mm), unequal wheel radii.
    pub centre_sd_mm: f64,
    /// Relative 1σ of the creep coefficients (estimated as one scale μ).
    pub creep_sd: f64,
    /// Prior mean of the contact-angle ratio Δγ/Δr (rad/mm).
    pub contact_angle_ratio_rad_per_mm: f64,
    /// Its standard deviation (rad/mm).
    pub contact_angle_ratio_sd: f64,
    /// Relative 1σ of the suspension: the primary longitudinal and lateral
    /// stiffness and the yaw damper are estimated with this prior; the
    /// primary dampers and the secondary suspension are considered (their
    /// uncertainty carried into the covariance, not estimated).
    pub suspension_sd: f64,
    /// Relative 1σ of the masses and inertias: the wheelset mass and yaw
    /// inertia and the bogie mass are considered parameters.
    pub mass_sd: f64,
    /// Time constant of the low-pass centring states (s).
    pub centring_time_s: f64,
    /// Standard deviation of one step's centring pseudo-measurement (mm).
    pub centring_sd_mm: f64,
    /// All parameters held for this long at the start, while the states
    /// converge (s).
    pub hold_s: f64,
    /// Measurement-noise factor when the parameters are released, decaying
    /// to 1 with `release_time_s`: the first updates of Δr are damped while
    /// the linearisation catches up with them.
    pub release_damping: f64,
    /// Time constant of that decay (s).
    pub release_time_s: f64,
    /// Innovation gate: a step whose NIS exceeds it has its measurement
    /// noise scaled by NIS/gate and does not update the parameters (flange
    /// impacts are outliers of this model).
    pub innovation_gate: f64,
    /// Whether a gated step holds the parameters (`true`, the default) or
    /// teaches them too, with the same scaled noise (`false`). On a run
    /// without sensor faults the gated steps are those where the wheelset
    /// reaches a part of Δr the knots do not know yet (the flange root),
    /// so teaching looked like the cure for runs that lose track there;
    /// on research seeds 301–303 of the service cases it was not (as
    /// many runs lost track, slightly larger errors), and holding is what
    /// recorded data with sensor glitches needs.
    pub gate_holds_parameters: bool,
    /// Track-loss recovery: a step whose NIS exceeds this resets the state
    /// covariance to the tracking filter's (taken at the first release)
    /// and holds the parameters for `rehold_s`.
    pub reset_nis: f64,
    /// How long the parameters are held after a reset (s).
    pub rehold_s: f64,
    /// Relative 1σ of the structural error of the reported conicity (a
    /// fraction; `profile_functional::ConicityJacobian::with_structural_sd`):
    /// added to the filter's and the representation's parts of σ. 2 %: the
    /// remaining error of the runs where nothing else was wrong (the
    /// filter's σ 0.4–1 %, errors of 0.5–2.5 % on S1002/60E1 and the
    /// nominal and uncertain vehicle, up to 7 % on E5) on research seeds
    /// 301–303, and the independent prototype's finding (DESIGN.md §3).
    /// docs/results.md reports the coverage with and without it.
    pub structural_sd: f64,
    /// How often tanγe(3 mm) and its σ are recomputed for the per-row
    /// outputs (s): an EN 15302 evaluation with its gradient costs about
    /// a millisecond, 100 filter steps.
    pub report_interval_s: f64,
    /// Whether each sensor's bias is estimated: four random-walk states
    /// ([`ProfileConicityModel::with_bias_states`](super::profile_model::ProfileConicityModel::with_bias_states)),
    /// with the priors and drifts below. Off by default: in issue 21's
    /// study of service-like recordings it came within a seed of the
    /// estimator without it on each disturbance alone and is what meets
    /// that issue's acceptance with everything together, but turned on by
    /// default it failed CI checks of the default configuration that pass
    /// without it (docs/estimator.md, "Sensor bias"). Set it for
    /// recordings from MEMS sensors.
    pub sensor_bias: bool,
    /// Prior 1σ of each accelerometer's bias (m/s²): MEMS offsets of
    /// 0.01–0.1 m/s² (issue 21), so 0.1.
    pub accel_bias_sd_mps2: f64,
    /// Random-walk intensity of each accelerometer's bias (m/s² per √s):
    /// 1e-3 lets it wander 0.01 m/s² in 100 s, a temperature drift of a
    /// few kelvin at 1–3 mg/K.
    pub accel_bias_walk_mps2_per_sqrt_s: f64,
    /// Prior 1σ of the gyro's bias (rad/s): 1e-3 (0.06 °/s, a MEMS rate
    /// gyro's turn-on offset).
    pub gyro_bias_sd_radps: f64,
    /// Random-walk intensity of the gyro's bias (rad/s per √s): 1e-5, 1e-4
    /// rad/s in 100 s.
    pub gyro_bias_walk_radps_per_sqrt_s: f64,
}

impl Default for ProfileSettings {
    fn default() -> Self {
        Self {
            smoothing_mm: 0.15,
            increment_sd_mm: 0.3,
            flange_increment_sd_mm: 5.0,
            flange_from_mm: 5.0,
            flange_root_mm: 6.0,
            flange_slope: 0.0,
            increment_correlation: 0.5,
            mirror_correlation: 0.0,
            centre_sd_mm: 0.1,
            creep_sd: 0.3,
            contact_angle_ratio_rad_per_mm: 0.083,
            contact_angle_ratio_sd: 0.04,
            suspension_sd: 0.1,
            mass_sd: 0.03,
            centring_time_s: 1.0,
            centring_sd_mm: 3.0,
            hold_s: 2.0,
            release_damping: 300.0,
            release_time_s: 1.0,
            innovation_gate: 30.0,
            gate_holds_parameters: true,
            reset_nis: 200.0,
            rehold_s: 1.0,
            structural_sd: 0.02,
            report_interval_s: 0.1,
            sensor_bias: false,
            accel_bias_sd_mps2: 0.1,
            accel_bias_walk_mps2_per_sqrt_s: 1e-3,
            gyro_bias_sd_radps: 1e-3,
            gyro_bias_walk_radps_per_sqrt_s: 1e-5,
        }
    }
}

impl ProfileSettings {
    /// Checks every value.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the field
    /// (`estimator.profile.…`).
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, ok: bool, what: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(RailError::invalid(
                    format!("estimator.profile.{name}"),
                    format!("must be {what}, got {v}"),
                ))
            }
        };
        let positive = |name: &str, v: f64| check(name, v, v > 0.0, "positive and finite");
        let non_negative = |name: &str, v: f64| check(name, v, v >= 0.0, "non-negative and finite");
        check(
            "smoothing_mm",
            self.smoothing_mm,
            self.smoothing_mm >= 0.0 && self.smoothing_mm <= 0.5 * KNOT_STEP_MM,
            "between 0 and half the knot spacing (0.25 mm)",
        )?;
        positive("increment_sd_mm", self.increment_sd_mm)?;
        positive("flange_increment_sd_mm", self.flange_increment_sd_mm)?;
        non_negative("flange_from_mm", self.flange_from_mm)?;
        positive("flange_root_mm", self.flange_root_mm)?;
        non_negative("flange_slope", self.flange_slope)?;
        check(
            "increment_correlation",
            self.increment_correlation,
            self.increment_correlation > -1.0 && self.increment_correlation < 1.0,
            "in (−1, 1)",
        )?;
        check(
            "mirror_correlation",
            self.mirror_correlation,
            self.mirror_correlation > -1.0 && self.mirror_correlation < 1.0,
            "in (−1, 1)",
        )?;
        positive("centre_sd_mm", self.centre_sd_mm)?;
        check(
            "creep_sd",
            self.creep_sd,
            self.creep_sd > 0.0 && self.creep_sd <= 1.0,
            "in (0, 1]",
        )?;
        non_negative(
            "contact_angle_ratio_rad_per_mm",
            self.contact_angle_ratio_rad_per_mm,
        )?;
        positive("contact_angle_ratio_sd", self.contact_angle_ratio_sd)?;
        check(
            "suspension_sd",
            self.suspension_sd,
            self.suspension_sd > 0.0 && self.suspension_sd <= 1.0,
            "in (0, 1]",
        )?;
        check(
            "mass_sd",
            self.mass_sd,
            self.mass_sd > 0.0 && self.mass_sd <= 1.0,
            "in (0, 1]",
        )?;
        positive("centring_time_s", self.centring_time_s)?;
        positive("centring_sd_mm", self.centring_sd_mm)?;
        non_negative("hold_s", self.hold_s)?;
        check(
            "release_damping",
            self.release_damping,
            self.release_damping >= 1.0,
            "at least 1",
        )?;
        positive("release_time_s", self.release_time_s)?;
        check(
            "innovation_gate",
            self.innovation_gate,
            self.innovation_gate > 0.0,
            "positive (a NIS)",
        )?;
        check(
            "reset_nis",
            self.reset_nis,
            self.reset_nis >= self.innovation_gate,
            "at least innovation_gate",
        )?;
        non_negative("rehold_s", self.rehold_s)?;
        check(
            "structural_sd",
            self.structural_sd,
            (0.0..1.0).contains(&self.structural_sd),
            "a fraction in [0, 1)",
        )?;
        positive("report_interval_s", self.report_interval_s)?;
        positive("accel_bias_sd_mps2", self.accel_bias_sd_mps2)?;
        non_negative(
            "accel_bias_walk_mps2_per_sqrt_s",
            self.accel_bias_walk_mps2_per_sqrt_s,
        )?;
        positive("gyro_bias_sd_radps", self.gyro_bias_sd_radps)?;
        non_negative(
            "gyro_bias_walk_radps_per_sqrt_s",
            self.gyro_bias_walk_radps_per_sqrt_s,
        )?;
        Ok(())
    }
}
