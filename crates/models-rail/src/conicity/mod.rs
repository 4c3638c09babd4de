//! Equivalent conicity tanγe(ŷ) of a rolling radius difference function
//! Δr(y), by the three methods of DESIGN.md §4 / EN 15302, and the
//! nonlinearity parameter Np.
//!
//! - [`kinematic`]: the standard's wavelength method (integration of the
//!   nonlinear Klingel equation); the reference of the EN 15302 benchmark and
//!   the default "true conicity" of the simulator;
//! - [`harmonic`]: harmonic linearisation (describing function);
//! - [`regression`]: linear regression of Δr over the oscillation range.
//!
//! All three accept an asymmetric Δr (Δr(0) ≠ 0: unequal wheel radii,
//! different profiles left and right) and then oscillate about the shifted
//! equilibrium. The input is a [`DeltaRFunction`], from a contact sweep or a
//! `y_mm,delta_r_mm` table given directly.
//!
//! ```
//! use models_rail::conicity::{ConicityCurve, DeltaRFunction, Method};
//! let dr = DeltaRFunction::new(vec![-10.0, 0.0, 10.0], vec![-3.0, 0.0, 3.0])?; // γ = 0.15
//! let curve = ConicityCurve::compute(&dr, &[1.0, 3.0, 6.0])?;
//! for m in Method::ALL {
//!     assert!(curve.values(m).iter().all(|v| (v - 0.15).abs() < 1e-12));
//! }
//! # Ok::<(), models_rail::RailError>(())
//! ```

mod delta_r;
mod function;
mod harmonic;
mod kinematic;
mod regression;

pub use delta_r::{DeltaRFunction, Equilibrium};
pub use function::ConicityFunction;
pub use harmonic::{HarmonicLinearisation, harmonic};
pub use kinematic::KinematicOscillation;
pub use regression::{RegressionLine, RegressionWeighting, regression};

use serde::{Deserialize, Serialize};

use crate::error::{RailError, Result};
use kinematic::KinematicSolver;

/// A method of computing the equivalent conicity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Harmonic linearisation, [`harmonic`].
    Harmonic,
    /// EN 15302 wavelength (Klingel) integration, [`kinematic`].
    Kinematic,
    /// EN 15302 linear regression with sinusoidal weighting, [`regression`].
    Regression,
}

impl Method {
    /// The three methods.
    pub const ALL: [Method; 3] = [Method::Harmonic, Method::Kinematic, Method::Regression];

    /// Lower-case name (`harmonic`, `kinematic`, `regression`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Harmonic => "harmonic",
            Method::Kinematic => "kinematic",
            Method::Regression => "regression",
        }
    }
}

/// The EN 15302 kinematic oscillation of amplitude `amplitude_mm` (mm).
///
/// ```
/// use models_rail::conicity::{DeltaRFunction, kinematic};
/// let dr = DeltaRFunction::new(vec![-10.0, 0.0, 10.0], vec![-1.0, 0.0, 1.0])?; // 1:20 cone
/// let osc = kinematic(&dr, 3.0)?;
/// assert!((osc.tan_gamma_e - 0.05).abs() < 1e-12);
/// // Klingel wavelength for e0 = 0.75 m, r0 = 0.46 m: 2π √(e0 r0 / γ) ≈ 16.5 m.
/// assert!((osc.wavelength_m(0.75, 0.46) - 16.50).abs() < 0.01);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn kinematic(dr: &DeltaRFunction, amplitude_mm: f64) -> Result<KinematicOscillation> {
    KinematicSolver::new(dr)?.solve(amplitude_mm)
}

/// Equivalent conicity of `dr` at amplitude `amplitude_mm` (mm) by `method`
/// (regression with sinusoidal weighting).
pub fn tan_gamma_e(dr: &DeltaRFunction, method: Method, amplitude_mm: f64) -> Result<f64> {
    Ok(match method {
        Method::Harmonic => harmonic(dr, amplitude_mm)?.tan_gamma_e,
        Method::Kinematic => kinematic(dr, amplitude_mm)?.tan_gamma_e,
        Method::Regression => {
            regression(dr, amplitude_mm, RegressionWeighting::Sinusoidal)?.tan_gamma_e
        }
    })
}

/// tanγe(ŷ) by the EN 15302 kinematic method at several amplitudes (mm),
/// written into `out` (one value per amplitude): one solver for the whole
/// list, so cheaper than calling [`tan_gamma_e`] per amplitude.
///
/// # Errors
/// As [`kinematic`]; `out` must be as long as `amplitudes_mm`.
///
/// ```
/// use models_rail::conicity::{DeltaRFunction, kinematic_curve};
/// // A cone: Δr = 2 λ y with λ = 0.1 has tanγe = 0.1 at every amplitude.
/// let dr = DeltaRFunction::new(vec![-10.0, 0.0, 10.0], vec![-2.0, 0.0, 2.0])?;
/// let mut out = [0.0; 3];
/// kinematic_curve(&dr, &[1.0, 3.0, 6.0], &mut out)?;
/// assert!(out.iter().all(|t| (t - 0.1).abs() < 1e-9));
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn kinematic_curve(dr: &DeltaRFunction, amplitudes_mm: &[f64], out: &mut [f64]) -> Result<()> {
    if out.len() != amplitudes_mm.len() {
        return Err(RailError::invalid(
            "out",
            format!(
                "needs one value per amplitude ({}), has {}",
                amplitudes_mm.len(),
                out.len()
            ),
        ));
    }
    let solver = KinematicSolver::new(dr)?;
    for (o, &a) in out.iter_mut().zip(amplitudes_mm) {
        *o = solver.solve(a)?.tan_gamma_e;
    }
    Ok(())
}

/// Nonlinearity parameter Np: the slope of tanγe(ŷ) between ŷ = 2 mm and
/// 4 mm, (tanγe(4) − tanγe(2)) / 2 mm, in 1/mm (EN 15302:2021; paper §5.2).
pub fn nonlinearity_parameter(dr: &DeltaRFunction, method: Method) -> Result<f64> {
    Ok((tan_gamma_e(dr, method, 4.0)? - tan_gamma_e(dr, method, 2.0)?) / 2.0)
}

/// tanγe(ŷ) by all three methods on a list of amplitudes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConicityCurve {
    /// Amplitudes ŷ, mm.
    pub amplitude_mm: Vec<f64>,
    /// Harmonic linearisation.
    pub harmonic: Vec<f64>,
    /// EN 15302 kinematic method.
    pub kinematic: Vec<f64>,
    /// EN 15302 linear regression (sinusoidal weighting).
    pub regression: Vec<f64>,
}

impl ConicityCurve {
    /// Computes the curve at `amplitudes_mm` (every amplitude must fit in the
    /// table about the equilibrium).
    pub fn compute(dr: &DeltaRFunction, amplitudes_mm: &[f64]) -> Result<ConicityCurve> {
        let solver = KinematicSolver::new(dr)?;
        let mut curve = ConicityCurve {
            amplitude_mm: amplitudes_mm.to_vec(),
            harmonic: Vec::with_capacity(amplitudes_mm.len()),
            kinematic: Vec::with_capacity(amplitudes_mm.len()),
            regression: Vec::with_capacity(amplitudes_mm.len()),
        };
        for &a in amplitudes_mm {
            curve.harmonic.push(harmonic(dr, a)?.tan_gamma_e);
            curve.kinematic.push(solver.solve(a)?.tan_gamma_e);
            curve.regression.push(
                regression::regression_with(&solver, dr, a, RegressionWeighting::Sinusoidal)?
                    .tan_gamma_e,
            );
        }
        Ok(curve)
    }

    /// The issue's standard range: ŷ = 0.5, 0.6, … 10 mm, cut where an
    /// amplitude no longer fits in the table.
    pub fn standard(dr: &DeltaRFunction) -> Result<ConicityCurve> {
        let solver = KinematicSolver::new(dr)?;
        let mut curve = ConicityCurve {
            amplitude_mm: Vec::new(),
            harmonic: Vec::new(),
            kinematic: Vec::new(),
            regression: Vec::new(),
        };
        for a in (5..=100).map(|k| k as f64 / 10.0) {
            let point = (|| -> Result<(f64, f64, f64)> {
                let k = solver.solve(a)?.tan_gamma_e;
                let h = harmonic(dr, a)?.tan_gamma_e;
                let r =
                    regression::regression_with(&solver, dr, a, RegressionWeighting::Sinusoidal)?
                        .tan_gamma_e;
                Ok((h, k, r))
            })();
            match point {
                Ok((h, k, r)) => {
                    curve.amplitude_mm.push(a);
                    curve.harmonic.push(h);
                    curve.kinematic.push(k);
                    curve.regression.push(r);
                }
                // The table ends here.
                Err(RailError::InvalidParameter { ref field, .. }) if field == "amplitude_mm" => {
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        Ok(curve)
    }

    /// The values of one method.
    pub fn values(&self, method: Method) -> &[f64] {
        match method {
            Method::Harmonic => &self.harmonic,
            Method::Kinematic => &self.kinematic,
            Method::Regression => &self.regression,
        }
    }
}
