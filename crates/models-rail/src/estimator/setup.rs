//! What both conicity filters start from and share — the point-conicity
//! filter of [`ConicityEstimator`](super::ConicityEstimator) and the
//! [`ProfileEstimator`](super::ProfileEstimator): the [`EstimatorSetup`]
//! (vehicle, speed, sample period, conicity function, alignment record),
//! the initial state variances and the process noise per step from the
//! configuration, and the per-wheelset windowed NIS test.

use kalman::NisMonitor;

use super::estimator_config::{EstimatorConfig, InitialCovariance};
use super::track_input::AlignmentRecord;
use crate::conicity::ConicityFunction;
use crate::simulator::Scenario;
use crate::vehicle::{State, VehicleParams};

/// What the estimator needs besides its configuration.
#[derive(Debug, Clone)]
pub struct EstimatorSetup {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Running speed (m/s).
    pub speed_mps: f64,
    /// Sensor sample period (s).
    pub sample_period_s: f64,
    /// The nominal conicity function, for paper Eq. 35.
    pub conicity_function: Option<ConicityFunction>,
    /// The alignment record, for `exact` or `recorded` track geometry (when
    /// the alignment is not passed with each step).
    pub alignment_record: Option<AlignmentRecord>,
}

impl EstimatorSetup {
    /// The setup for a scenario: its vehicle, its speed and its sensor
    /// sample period, no conicity function and no alignment record (set
    /// them with struct-update syntax where wanted).
    ///
    /// ```
    /// use models_rail::estimator::EstimatorSetup;
    /// use models_rail::simulator::Scenario;
    /// let scenario = Scenario::paper("tangent-1in40")?;
    /// let setup = EstimatorSetup::for_scenario(&scenario);
    /// assert_eq!(setup.sample_period_s, 1e-3);
    /// assert!(setup.alignment_record.is_none());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn for_scenario(scenario: &Scenario) -> Self {
        EstimatorSetup {
            vehicle: scenario.vehicle,
            speed_mps: scenario.speed_mps,
            sample_period_s: 1.0 / scenario.simulation.sample_rate_hz,
            conicity_function: None,
            alignment_record: None,
        }
    }

    /// The sample period (s), checked finite and positive (both
    /// estimators divide by it and build their step tables for it).
    pub(super) fn checked_sample_period_s(&self) -> crate::error::Result<f64> {
        let dt = self.sample_period_s;
        if dt.is_finite() && dt > 0.0 {
            Ok(dt)
        } else {
            Err(crate::error::RailError::invalid(
                "sample_period_s",
                format!("must be positive, got {dt}"),
            ))
        }
    }
}

/// Pushes each axle-box accelerometer's normalised innovation `d_i²/S_ii`
/// into its wheelset's NIS window; returns the divergence flags. A missing
/// sample (NaN) adds nothing to the window.
pub(super) fn push_wheelset_innovations(
    monitors: &mut [NisMonitor; 2],
    d: [f64; 2],
    s_diag: [f64; 2],
) -> [bool; 2] {
    let mut flags = [false; 2];
    for (i, mon) in monitors.iter_mut().enumerate() {
        let (z, dof) = if d[i].is_finite() && s_diag[i] > 0.0 {
            (d[i] * d[i] / s_diag[i], 1)
        } else {
            (0.0, 0)
        };
        flags[i] = mon.push(z, dof).diverging();
    }
    flags
}

/// The diagonal of the initial state covariance.
pub(super) fn initial_variances(config: &EstimatorConfig, n: usize) -> Vec<f64> {
    match config.initial_covariance {
        InitialCovariance::Paper => vec![config.initial_state_variance; n],
        InitialCovariance::Physical => (0..n)
            .map(|i| {
                let sd = match State::ALL.get(i) {
                    Some(State::KAPPA) => 5e-4,
                    Some(State::PHI) => 0.1,
                    Some(State::DYW1 | State::DYW2 | State::DYB | State::DYCB) => 0.05,
                    Some(State::DPSIW1 | State::DPSIW2 | State::DPSIB) => 0.05,
                    Some(_) => 5e-3,
                    None => 0.0, // record-error states: set from the record below
                };
                sd * sd
            })
            .collect(),
    }
}

/// The state filter's Q per step from the configured spectral densities.
pub(super) fn process_noise_diagonal(config: &EstimatorConfig, dt: f64) -> Vec<f64> {
    let q = &config.process_noise;
    State::ALL
        .iter()
        .map(|s| {
            dt * match s {
                State::DYW1 | State::DYW2 => q.wheelset_lateral,
                State::DPSIW1 | State::DPSIW2 => q.wheelset_yaw,
                State::DYB => q.bogie_lateral,
                State::DPSIB => q.bogie_yaw,
                State::DYCB => q.carbody_lateral,
                State::KAPPA => q.curvature,
                State::PHI => q.cant,
                _ => q.kinematic,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{ConicityEstimator, ContactModel, ProfileEstimator};

    /// Both estimators refuse a sample period that is not finite and
    /// positive with the same located error, and take a good one.
    #[test]
    fn a_bad_sample_period_is_refused_by_both_estimators() {
        let scenario = Scenario::paper("tangent-1in40").unwrap();
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            let setup = EstimatorSetup {
                sample_period_s: dt,
                ..EstimatorSetup::for_scenario(&scenario)
            };
            let message = setup.checked_sample_period_s().unwrap_err().to_string();
            assert!(message.contains("sample_period_s"), "{message}");
            let linear = ConicityEstimator::new(&EstimatorConfig::default(), setup.clone());
            assert_eq!(linear.err().unwrap().to_string(), message);
            let profile_config = EstimatorConfig {
                contact: ContactModel::Profile,
                ..Default::default()
            };
            let profile = ProfileEstimator::new(&profile_config, setup);
            assert_eq!(profile.err().unwrap().to_string(), message);
        }
        let setup = EstimatorSetup::for_scenario(&scenario);
        assert_eq!(setup.checked_sample_period_s().unwrap(), 1e-3);
    }
}
