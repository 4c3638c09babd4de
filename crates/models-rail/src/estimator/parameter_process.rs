//! Parameter prediction: constant conicity (paper Eq. 33) or the conicity
//! following the wheelset's lateral motion along the nominal conicity
//! function (paper Eq. 35):
//!
//! ```text
//! θ_i,k|k−1 = θ_i,k−1 + (dλ/dy)(y_i) ẏ_i Δt
//! ```
//!
//! with dλ/dy the slope of the nominal λ(|y|) (odd in y, DESIGN.md §3) and
//! y_i the wheelset's displacement relative to its rails (the alignment the
//! model knows is subtracted).
//!
//! The tabulated conicity function is resampled every 0.25 mm on
//! [−ŷ_max, ŷ_max] and interpolated by a natural cubic spline: λ(|y|) is even,
//! so the spline of the mirrored samples is even too and its slope vanishes
//! at y = 0; slope and curvature are continuous, so the Jacobian of the
//! prediction (which needs d²λ/dy²) is the derivative of what is predicted.
//! Beyond ŷ_max the slope is held at zero (the conicity is held).

use faer::MatMut;
use kalman::{ParameterProcess, ParameterProcessJacobian, Result as KResult};

use super::model::{AlignmentModel, alignment_error_index};
use crate::conicity::ConicityFunction;
use crate::profile::spline::CubicSpline;
use crate::vehicle::State;

const YW: [usize; 2] = [State::YW1 as usize, State::YW2 as usize];
const DYW: [usize; 2] = [State::DYW1 as usize, State::DYW2 as usize];

/// Knot spacing of the smooth conicity function (m).
const KNOT_SPACING_M: f64 = 0.25e-3;

/// The nominal conicity as a smooth even function of the displacement.
#[derive(Debug, Clone)]
pub struct SmoothConicity {
    spline: CubicSpline,
    max_m: f64,
}

impl SmoothConicity {
    /// Resamples `function` (module docs).
    pub fn new(function: &ConicityFunction) -> Self {
        let max_m = function.max_amplitude_mm() * 1e-3;
        let half = (max_m / KNOT_SPACING_M).floor() as i64;
        let y: Vec<f64> = (-half..=half).map(|k| k as f64 * KNOT_SPACING_M).collect();
        let lambda = y.iter().map(|&v| function.tan_gamma_e(v.abs())).collect();
        Self {
            max_m: half as f64 * KNOT_SPACING_M,
            spline: CubicSpline::natural(y, lambda),
        }
    }

    /// `(λ, dλ/dy, d²λ/dy²)` at displacement `y_m` (m); slope and curvature
    /// zero beyond the resampled range.
    pub fn eval(&self, y_m: f64) -> (f64, f64, f64) {
        if y_m.abs() > self.max_m {
            let (v, _, _) = self.spline.eval(self.max_m.copysign(y_m));
            return (v, 0.0, 0.0);
        }
        self.spline.eval(y_m)
    }
}

/// The parameter process of the rail estimator.
#[derive(Debug, Clone)]
pub enum RailParameterProcess {
    /// Constant conicity (paper Eq. 33).
    Constant,
    /// Paper Eq. 35 with the nominal conicity function.
    ConicitySlope {
        /// The nominal λ, smooth in the displacement.
        function: SmoothConicity,
        /// How the model sees the alignment (to form y_w − y_irr).
        alignment: AlignmentModel,
    },
}

impl RailParameterProcess {
    /// Paper Eq. 35 with the nominal conicity function `function`.
    pub fn conicity_slope(function: &ConicityFunction, alignment: AlignmentModel) -> Self {
        Self::ConicitySlope {
            function: SmoothConicity::new(function),
            alignment,
        }
    }

    fn relative_displacement(alignment: AlignmentModel, x: &[f64], u: &[f64], i: usize) -> f64 {
        match alignment {
            AlignmentModel::Ignored => x[YW[i]],
            AlignmentModel::Input => x[YW[i]] - u[i],
            AlignmentModel::RecordedWithError { .. } => {
                x[YW[i]] - u[i] - x[alignment_error_index(i)]
            }
        }
    }
}

impl ParameterProcess<f64> for RailParameterProcess {
    fn predict_theta(
        &self,
        x: &[f64],
        theta: &[f64],
        u: &[f64],
        dt: f64,
        out: &mut [f64],
    ) -> KResult<()> {
        out.copy_from_slice(theta);
        if let Self::ConicitySlope {
            function,
            alignment,
        } = self
        {
            for i in 0..2 {
                let y = Self::relative_displacement(*alignment, x, u, i);
                out[i] += function.eval(y).1 * x[DYW[i]] * dt;
            }
        }
        Ok(())
    }
    /// True for [`Self::Constant`] (paper Eq. 33).
    #[inline]
    fn is_constant(&self) -> bool {
        matches!(self, Self::Constant)
    }
}

impl ParameterProcessJacobian<f64> for RailParameterProcess {
    fn jacobians(
        &self,
        x: &[f64],
        _theta: &[f64],
        u: &[f64],
        dt: f64,
        mut d_theta: MatMut<'_, f64>,
        mut d_x: MatMut<'_, f64>,
    ) -> KResult<()> {
        d_theta[(0, 0)] = 1.0;
        d_theta[(1, 1)] = 1.0;
        if let Self::ConicitySlope {
            function,
            alignment,
        } = self
        {
            for i in 0..2 {
                let y = Self::relative_displacement(*alignment, x, u, i);
                let (_, slope, curvature) = function.eval(y);
                d_x[(i, DYW[i])] = slope * dt;
                let dy = curvature * x[DYW[i]] * dt;
                d_x[(i, YW[i])] = dy;
                if let AlignmentModel::RecordedWithError { .. } = alignment {
                    d_x[(i, alignment_error_index(i))] = -dy;
                }
            }
        }
        Ok(())
    }
}
