//! The estimator's model: the paper's half vehicle (DESIGN.md §3) as a
//! continuous-time process with the four sensors of DESIGN.md §2.
//!
//! ```text
//! ẋ = A(v, λ) x + B(λ) u          (vehicle::half_vehicle, paper Eqs. 1–8)
//! y = H x                          a_wi = ÿ_wi − (v²κ − gφ), ω_b = ψ̇_b − vκ, a_b likewise
//! ```
//!
//! θ = [λ1, λ2] enters only the wheelset yaw rows, through the creep moment
//! `−2 f11 b0 λ_i (y_wi − y_irr,i) / r0` (DESIGN.md §3). What the model knows
//! of the rails' lateral alignment `y_irr` is its [`AlignmentModel`]:
//!
//! - [`AlignmentModel::Ignored`]: nothing; `y_irr = 0` (the paper's model,
//!   track geometry `unknown`). The input is ignored.
//! - [`AlignmentModel::Input`]: `y_irr,i = u_i` exactly (track geometry
//!   `exact`).
//! - [`AlignmentModel::RecordedWithError`]: `y_irr,i = u_i + e_i`, where `u`
//!   is the (smoothed) record and `e_i` two extra states, first-order
//!   Gauss–Markov `ė = −e/τ + w` with stationary standard deviation σ: the
//!   record's error, modelled rather than ignored (track geometry
//!   `recorded`). The state then has 18 components.
//!
//! The measurements do not depend on θ (the lateral rows of A do not contain
//! λ), so `∂h/∂θ = 0`.

use faer::{Mat, MatMut};
use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian, ContinuousProcess};
use kalman::{Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian, Result as KResult};

use crate::vehicle::{N_INPUTS, N_STATES, State, VehicleParams, half_vehicle};
use crate::{RailError, Result};

/// What the estimator knows of the rails' lateral alignment (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlignmentModel {
    /// No alignment information: `y_irr = 0`.
    Ignored,
    /// The input is the alignment at each wheelset (m).
    Input,
    /// The input is a record of the alignment (m); its error is two
    /// Gauss–Markov states with correlation time `tau_s` and stationary
    /// standard deviation `sigma_m`.
    RecordedWithError {
        /// Correlation time of the record's error at the running speed (s).
        tau_s: f64,
        /// Stationary standard deviation of the record's error (m).
        sigma_m: f64,
    },
}

/// Index of the record-error state `e_i` (wheelset i = 0, 1) in the
/// 18-state vector of [`AlignmentModel::RecordedWithError`].
pub const fn alignment_error_index(wheelset: usize) -> usize {
    N_STATES + wheelset
}

/// Measurement order (DESIGN.md §8): `[a_w1, a_w2, ω_b, a_b]`.
pub const N_MEASUREMENTS: usize = 4;

/// The estimator model for a given vehicle and speed.
///
/// # Example
/// ```
/// use kalman::discretize::Rk4;
/// use kalman::{check_model_jacobians, Tolerance};
/// use models_rail::estimator::{AlignmentModel, ConicityModel};
/// use models_rail::vehicle::VehicleParams;
/// let p = VehicleParams::design_default()?;
/// let model = Rk4::new(ConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input)?);
/// let mut x = [0.0; 16];
/// x[1] = 2e-3; // yw1
/// let report = check_model_jacobians(&model, &x, &[0.178, 0.178], &[1e-3, -1e-3], 1e-3, Tolerance::default()).unwrap();
/// assert!(report.passed(), "{report}");
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone)]
pub struct ConicityModel {
    /// A at λ = 0 (λ is added per call), extended by the error states.
    a0: Mat<f64>,
    /// `2 f11 b0 / (r0 I_w)`.
    gain: f64,
    /// The measurement matrix (4 × n).
    h: Mat<f64>,
    alignment: AlignmentModel,
    n: usize,
    speed_mps: f64,
}

const DPSIW: [usize; 2] = [State::DPSIW1 as usize, State::DPSIW2 as usize];
const YW: [usize; 2] = [State::YW1 as usize, State::YW2 as usize];

impl ConicityModel {
    /// The model of vehicle `params` at speed `speed_mps` (m/s).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for invalid parameters, speed or
    /// alignment-error settings.
    pub fn new(params: &VehicleParams, speed_mps: f64, alignment: AlignmentModel) -> Result<Self> {
        let a16 = half_vehicle::state_matrix(params, speed_mps, [0.0, 0.0])?;
        let n = match alignment {
            AlignmentModel::RecordedWithError { tau_s, sigma_m } => {
                if !(tau_s.is_finite() && tau_s > 0.0) {
                    return Err(RailError::invalid(
                        "estimator.alignment_error_tau_s",
                        format!("must be positive, got {tau_s}"),
                    ));
                }
                if !(sigma_m.is_finite() && sigma_m >= 0.0) {
                    return Err(RailError::invalid(
                        "estimator.alignment_error_sigma_m",
                        format!("must be non-negative, got {sigma_m}"),
                    ));
                }
                N_STATES + N_INPUTS
            }
            _ => N_STATES,
        };
        let mut a0 = Mat::zeros(n, n);
        a0.as_mut()
            .submatrix_mut(0, 0, N_STATES, N_STATES)
            .copy_from(&a16);
        if let AlignmentModel::RecordedWithError { tau_s, .. } = alignment {
            for i in 0..N_INPUTS {
                a0[(alignment_error_index(i), alignment_error_index(i))] = -1.0 / tau_s;
            }
        }
        // Sensors (DESIGN.md §2): the accelerometers read the acceleration
        // rows of A without the centrifugal and gravity terms (specific
        // force); the gyro reads ψ̇_b − vκ.
        let mut h = Mat::zeros(N_MEASUREMENTS, n);
        let accel_rows = [State::DYW1, State::DYW2, State::DYB];
        for (row, state) in [(0, accel_rows[0]), (1, accel_rows[1]), (3, accel_rows[2])] {
            for j in 0..N_STATES {
                if j != State::KAPPA.index() && j != State::PHI.index() {
                    h[(row, j)] = a16[(state.index(), j)];
                }
            }
        }
        h[(2, State::DPSIB.index())] = 1.0;
        h[(2, State::KAPPA.index())] = -speed_mps;
        Ok(Self {
            a0,
            gain: half_vehicle::conicity_gain(params),
            h,
            alignment,
            n,
            speed_mps,
        })
    }

    /// Number of states (16, or 18 with record-error states).
    pub fn state_dim(&self) -> usize {
        self.n
    }

    /// The alignment model.
    pub fn alignment(&self) -> AlignmentModel {
        self.alignment
    }

    /// The running speed (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// The constant measurement matrix H (4 × n).
    pub fn measurement_matrix(&self) -> &Mat<f64> {
        &self.h
    }

    /// The alignment the creep moment of wheelset i sees, `y_irr,i`.
    #[inline]
    fn alignment_at(&self, x: &[f64], u: &[f64], i: usize) -> f64 {
        match self.alignment {
            AlignmentModel::Ignored => 0.0,
            AlignmentModel::Input => u[i],
            AlignmentModel::RecordedWithError { .. } => u[i] + x[alignment_error_index(i)],
        }
    }
}

impl ContinuousProcess<f64> for ConicityModel {
    fn dims(&self) -> Dims {
        Dims {
            states: self.n,
            params: 2,
            inputs: N_INPUTS,
        }
    }

    fn derivative(&self, x: &[f64], theta: &[f64], u: &[f64], dxdt: &mut [f64]) -> KResult<()> {
        for (i, d) in dxdt.iter_mut().enumerate() {
            let row = self.a0.row(i);
            *d = (0..self.n).map(|j| row[j] * x[j]).sum();
        }
        // The creep moment of the conicity (DESIGN.md §3).
        for i in 0..2 {
            let rel = x[YW[i]] - self.alignment_at(x, u, i);
            dxdt[DPSIW[i]] -= self.gain * theta[i] * rel;
        }
        Ok(())
    }
}

impl ContinuousJacobian<f64> for ConicityModel {
    fn dfc_dx(&self, _x: &[f64], theta: &[f64], _u: &[f64], mut a: MatMut<'_, f64>) -> KResult<()> {
        a.copy_from(&self.a0);
        for i in 0..2 {
            a[(DPSIW[i], YW[i])] -= self.gain * theta[i];
            if let AlignmentModel::RecordedWithError { .. } = self.alignment {
                a[(DPSIW[i], alignment_error_index(i))] += self.gain * theta[i];
            }
        }
        Ok(())
    }
}

impl ContinuousParamJacobian<f64> for ConicityModel {
    fn dfc_dtheta(
        &self,
        x: &[f64],
        _theta: &[f64],
        u: &[f64],
        mut b: MatMut<'_, f64>,
    ) -> KResult<()> {
        for i in 0..2 {
            b[(DPSIW[i], i)] = -self.gain * (x[YW[i]] - self.alignment_at(x, u, i));
        }
        Ok(())
    }
}

impl Measurement<f64> for ConicityModel {
    fn measurement_dim(&self) -> usize {
        N_MEASUREMENTS
    }
    fn measure(&self, x: &[f64], _theta: &[f64], y: &mut [f64]) -> KResult<()> {
        for (r, yr) in y.iter_mut().enumerate() {
            let row = self.h.row(r);
            *yr = (0..self.n).map(|j| row[j] * x[j]).sum();
        }
        Ok(())
    }
}

impl MeasurementJacobian<f64> for ConicityModel {
    fn dh_dx(&self, _x: &[f64], _theta: &[f64], mut h: MatMut<'_, f64>) -> KResult<()> {
        h.copy_from(&self.h);
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for ConicityModel {
    /// Zero: the sensors do not see λ directly.
    fn dh_dtheta(&self, _x: &[f64], _theta: &[f64], _h: MatMut<'_, f64>) -> KResult<()> {
        Ok(())
    }
}
