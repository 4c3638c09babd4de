//! What a railway engineer reads off an estimated Δr(y): the EN 15302
//! conicity function tanγe(ŷ), tanγe(3 mm) and Np, each with a standard
//! deviation, by the same kinematic code `conicity geometry` uses.
//!
//! # The standard deviation
//!
//! Two parts, added in quadrature:
//!
//! - **the filter's**: `gᵀ P g`, `g` the gradient of the functional with
//!   respect to the wheelset's knots (central differences of the EN 15302
//!   computation) and `P` their covariance from the filter (which carries
//!   the prior where the wheelset never went, and the considered
//!   parameters);
//! - **the representation's**: Δr is piecewise linear between knots
//!   0.5 mm apart, so a profile whose slope changes within an interval
//!   (the contact jumping across the tread, a worn hollow) is represented
//!   only up to an error of about half the second difference of the knots
//!   there. Taking each knot's error as uniform within ±Δ²c_k/2 gives
//!   `σ_rep² = Σ_k g_k² (Δ²c_k)² / 12`. Checked against the true functions
//!   of the study (docs/estimator.md): it predicts the RMS error of the
//!   best piecewise-linear representation conservatively, e.g. 8.7 %
//!   predicted against 4.8 % actual for S1002/60E1 at 1:30, 0.70 % against
//!   0.66 % for fixture E5.

use super::profile_model::KnotGrid;
use crate::conicity::{DeltaRFunction, kinematic_curve};
use crate::{RailError, Result};

/// How far Δr is continued linearly beyond the end knots for EN 15302 (mm):
/// the kinematic oscillation of a large amplitude about an offset
/// equilibrium may reach past the grid.
const EXTENSION_MM: f64 = 3.0;

/// Below this tanγe is taken as "no kinematic oscillation" (the wheelset
/// is not restored over that amplitude), reported as NaN.
const MIN_TAN_GAMMA_E: f64 = 1e-4;

/// Central-difference step on the knots (mm).
const KNOT_STEP_FD_MM: f64 = 1e-3;

/// The amplitudes of the reported conicity function (mm): 1.0, 1.5, … 6.0.
pub const CURVE_AMPLITUDES_MM: [f64; 11] = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0];

/// A reported value with its standard deviation and the three parts of
/// it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reported {
    /// The value.
    pub value: f64,
    /// Its standard deviation, `√(filter² + representation² + structural²)`.
    pub std: f64,
    /// The filter's part.
    pub std_filter: f64,
    /// The representation's part.
    pub std_representation: f64,
    /// The structural part: the model's relative error
    /// ([`ConicityJacobian::with_structural_sd`]) times the value.
    pub std_structural: f64,
}

impl Reported {
    /// NaN value and deviations (not computable, e.g. an amplitude that
    /// does not fit in the function).
    pub const NAN: Reported = Reported {
        value: f64::NAN,
        std: f64::NAN,
        std_filter: f64::NAN,
        std_representation: f64::NAN,
        std_structural: f64::NAN,
    };
}

/// The piecewise-linear Δr on the knots (mm), continued linearly by
/// 3 mm beyond the end knots, as a [`DeltaRFunction`] for EN 15302.
///
/// # Errors
/// [`RailError::InvalidParameter`] for a knot count that does not match
/// the grid, or non-finite knots.
///
/// ```
/// use models_rail::estimator::profile_model::KnotGrid;
/// use models_rail::estimator::profile_functional::delta_r_function;
/// let grid = KnotGrid::uniform(8.0, 0.5)?;
/// let knots: Vec<f64> = (0..grid.len()).map(|k| 0.3 * grid.y_mm(k)).collect();
/// let dr = delta_r_function(&grid, &knots)?;
/// assert_eq!(dr.range_mm(), (-11.0, 11.0));
/// assert!((dr.eval_mm(10.0).unwrap() - 3.0).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn delta_r_function(grid: &KnotGrid, knots_mm: &[f64]) -> Result<DeltaRFunction> {
    let n = grid.len();
    if knots_mm.len() != n {
        return Err(RailError::invalid(
            "knots_mm",
            format!("the grid has {n} knots, got {} values", knots_mm.len()),
        ));
    }
    let h = grid.step_mm();
    let mut y = Vec::with_capacity(n + 2);
    let mut v = Vec::with_capacity(n + 2);
    y.push(grid.y_mm(0) - EXTENSION_MM);
    v.push(knots_mm[0] - EXTENSION_MM * (knots_mm[1] - knots_mm[0]) / h);
    for (k, &c) in knots_mm.iter().enumerate() {
        y.push(grid.y_mm(k));
        v.push(c);
    }
    y.push(grid.y_mm(n - 1) + EXTENSION_MM);
    v.push(knots_mm[n - 1] + EXTENSION_MM * (knots_mm[n - 1] - knots_mm[n - 2]) / h);
    DeltaRFunction::new(y, v)
}

/// Linear functionals of tanγe(ŷ) at a set of amplitudes, with gradients
/// with respect to the knots; evaluated once per estimate and then
/// combined (tanγe at each amplitude, Np).
#[derive(Debug, Clone)]
pub struct ConicityJacobian {
    amplitudes_mm: Vec<f64>,
    /// tanγe at each amplitude (NaN where it cannot be computed).
    values: Vec<f64>,
    /// `gradients[a][k]`: ∂tanγe(ŷ_a)/∂c_k.
    gradients: Vec<Vec<f64>>,
    /// Second differences of the knots (0 at the ends), mm.
    second_differences_mm: Vec<f64>,
    /// Relative 1σ of the structural error (fully correlated over the
    /// amplitudes).
    structural_sd: f64,
}

impl ConicityJacobian {
    /// tanγe(ŷ) at `amplitudes_mm` for the knots `knots_mm`, and its
    /// gradient by central differences. An amplitude whose oscillation
    /// does not fit gives NaN (value and gradient).
    ///
    /// # Errors
    /// A knot count that does not match the grid, non-finite knots.
    pub fn compute(grid: &KnotGrid, knots_mm: &[f64], amplitudes_mm: &[f64]) -> Result<Self> {
        let na = amplitudes_mm.len();
        let nk = grid.len();
        let evaluate = |knots: &[f64], out: &mut [f64]| -> Result<()> {
            let dr = delta_r_function(grid, knots)?;
            if kinematic_curve(&dr, amplitudes_mm, out).is_err() {
                // Amplitude by amplitude, so that one that does not fit
                // (or a function without equilibrium) is NaN alone.
                for (o, &a) in out.iter_mut().zip(amplitudes_mm) {
                    let mut one = [0.0];
                    *o = match kinematic_curve(&dr, &[a], &mut one) {
                        Ok(()) => one[0],
                        Err(_) => f64::NAN,
                    };
                }
            }
            // tanγe = π²/J² is 0 (J infinite) where the estimated Δr does
            // not restore the wheelset over the amplitude (a flat stretch
            // at the turning point): no kinematic oscillation, so no
            // conicity, and its gradient is 0 too. Reported as not
            // determined (NaN), not as a confident 0 ± 0.
            for o in out.iter_mut() {
                if o.is_nan() || *o <= MIN_TAN_GAMMA_E {
                    *o = f64::NAN;
                }
            }
            Ok(())
        };
        let mut values = vec![0.0; na];
        evaluate(knots_mm, &mut values)?;
        let mut gradients = vec![vec![0.0; nk]; na];
        let mut work = knots_mm.to_vec();
        let (mut plus, mut minus) = (vec![0.0; na], vec![0.0; na]);
        for k in 0..nk {
            work[k] = knots_mm[k] + KNOT_STEP_FD_MM;
            evaluate(&work, &mut plus)?;
            work[k] = knots_mm[k] - KNOT_STEP_FD_MM;
            evaluate(&work, &mut minus)?;
            work[k] = knots_mm[k];
            for a in 0..na {
                gradients[a][k] = (plus[a] - minus[a]) / (2.0 * KNOT_STEP_FD_MM);
            }
        }
        let mut second_differences_mm = vec![0.0; nk];
        for k in 1..nk.saturating_sub(1) {
            second_differences_mm[k] = knots_mm[k - 1] - 2.0 * knots_mm[k] + knots_mm[k + 1];
        }
        Ok(Self {
            amplitudes_mm: amplitudes_mm.to_vec(),
            values,
            gradients,
            second_differences_mm,
            structural_sd: 0.0,
        })
    }

    /// The same with a structural error of relative 1σ `sd` (a fraction):
    /// what the model gets wrong about the vehicle, not the knots (creep
    /// forces that vary with the contact position, the contact-angle force
    /// as one ratio, the flange misfit of one wheelset reaching the other
    /// through the bogie). It is taken as a scale error common to every
    /// amplitude, so a combination `Σ w_a tanγe_a` carries
    /// `sd · |Σ w_a tanγe_a|`: tanγe(ŷ) its own value, Np the same
    /// fraction of Np (a scale error of the function scales its slope).
    ///
    /// ```
    /// use models_rail::estimator::profile_functional::ConicityJacobian;
    /// use models_rail::estimator::profile_model::KnotGrid;
    /// let grid = KnotGrid::uniform(8.0, 0.5)?;
    /// // A cone of conicity 0.2: Δr = 0.4 y.
    /// let knots: Vec<f64> = (0..grid.len()).map(|k| 0.4 * grid.y_mm(k)).collect();
    /// let j = ConicityJacobian::compute(&grid, &knots, &[3.0])?.with_structural_sd(0.02);
    /// let r = j.at(0, |_, _| 0.0);
    /// assert!((r.value - 0.2).abs() < 1e-3);
    /// assert!((r.std_structural - 0.02 * r.value).abs() < 1e-12);
    /// assert!((r.std - r.std_structural).abs() < 1e-9);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn with_structural_sd(mut self, sd: f64) -> Self {
        self.structural_sd = sd;
        self
    }

    /// The amplitudes (mm).
    pub fn amplitudes_mm(&self) -> &[f64] {
        &self.amplitudes_mm
    }

    /// `Σ_a w_a tanγe(ŷ_a)` with its deviation, `knot_cov(k, l)` the
    /// filter's covariance of knots k and l (mm²).
    pub fn combine(&self, weights: &[f64], knot_cov: impl Fn(usize, usize) -> f64) -> Reported {
        let nk = self.second_differences_mm.len();
        let mut value = 0.0;
        let mut g = vec![0.0; nk];
        for (a, &w) in weights.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            value += w * self.values[a];
            for (gk, &d) in g.iter_mut().zip(&self.gradients[a]) {
                *gk += w * d;
            }
        }
        if !value.is_finite() {
            return Reported::NAN;
        }
        let mut var_filter = 0.0;
        for k in 0..nk {
            if g[k] == 0.0 {
                continue;
            }
            for l in 0..nk {
                var_filter += g[k] * knot_cov(k, l) * g[l];
            }
        }
        let var_rep: f64 = g
            .iter()
            .zip(&self.second_differences_mm)
            .map(|(gk, d2)| gk * gk * d2 * d2 / 12.0)
            .sum();
        let std_filter = var_filter.max(0.0).sqrt();
        let std_representation = var_rep.sqrt();
        let std_structural = self.structural_sd * value.abs();
        Reported {
            value,
            std: (var_filter.max(0.0) + var_rep + std_structural * std_structural).sqrt(),
            std_filter,
            std_representation,
            std_structural,
        }
    }

    /// tanγe at amplitude index `a` with its deviation.
    pub fn at(&self, a: usize, knot_cov: impl Fn(usize, usize) -> f64) -> Reported {
        let mut w = vec![0.0; self.amplitudes_mm.len()];
        w[a] = 1.0;
        self.combine(&w, knot_cov)
    }
}

/// Index of an amplitude in [`CURVE_AMPLITUDES_MM`] (which include 2, 3
/// and 4 mm, for tanγe(3 mm) and Np).
pub fn curve_index(amplitude_mm: f64) -> Option<usize> {
    CURVE_AMPLITUDES_MM
        .iter()
        .position(|&a| (a - amplitude_mm).abs() < 1e-9)
}

/// Np = (tanγe(4 mm) − tanγe(2 mm)) / 2 mm (EN 15302; 1/mm) as weights on
/// [`CURVE_AMPLITUDES_MM`].
pub fn np_weights() -> [f64; 11] {
    let mut w = [0.0; 11];
    if let (Some(i2), Some(i4)) = (curve_index(2.0), curve_index(4.0)) {
        w[i4] = 0.5;
        w[i2] = -0.5;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conicity::{Method, nonlinearity_parameter, tan_gamma_e};

    fn grid() -> KnotGrid {
        KnotGrid::uniform(8.0, 0.5).unwrap()
    }

    /// A convex Δr (conicity rising with amplitude): Δr = 0.3 y + 0.01 y³.
    fn convex_knots(g: &KnotGrid) -> Vec<f64> {
        (0..g.len())
            .map(|k| {
                let y = g.y_mm(k);
                0.3 * y + 0.01 * y * y * y
            })
            .collect()
    }

    #[test]
    fn a_cone_has_flat_conicity_and_zero_representation_error() {
        let g = grid();
        let knots: Vec<f64> = (0..g.len()).map(|k| 2.0 * 0.2 * g.y_mm(k)).collect();
        let j = ConicityJacobian::compute(&g, &knots, &CURVE_AMPLITUDES_MM).unwrap();
        let i3 = curve_index(3.0).unwrap();
        let r = j.at(i3, |k, l| if k == l { 0.01 } else { 0.0 });
        assert!((r.value - 0.2).abs() < 1e-9, "{r:?}");
        assert!(r.std_representation < 1e-12, "{r:?}");
        // Knots independent with σ 0.1 mm: σ = 0.1 |g|, g nonzero near ±3 mm.
        assert!(r.std_filter > 0.0);
        let np = j.combine(&np_weights(), |_, _| 0.0);
        assert!(np.value.abs() < 1e-9);
    }

    #[test]
    fn a_structural_scale_error_scales_np_as_it_scales_the_function() {
        // Scale the knots of a convex Δr by (1 + s): tanγe(ŷ) and Np both
        // scale by (1 + s) (tanγe is linear in a scale of Δr), so a
        // relative structural σ s must give Np the σ s·|Np|.
        let g = grid();
        let knots = convex_knots(&g);
        let s = 0.02;
        let j = ConicityJacobian::compute(&g, &knots, &CURVE_AMPLITUDES_MM)
            .unwrap()
            .with_structural_sd(s);
        let scaled: Vec<f64> = knots.iter().map(|c| c * (1.0 + s)).collect();
        let js = ConicityJacobian::compute(&g, &scaled, &CURVE_AMPLITUDES_MM).unwrap();
        let np = j.combine(&np_weights(), |_, _| 0.0);
        let np_scaled = js.combine(&np_weights(), |_, _| 0.0);
        assert!(np.value.abs() > 0.01, "{np:?}");
        let shift = (np_scaled.value - np.value).abs();
        assert!(
            (np.std_structural - shift).abs() < 1e-3 * shift,
            "{np:?} vs {shift}"
        );
        let i3 = curve_index(3.0).unwrap();
        let (r, rs) = (j.at(i3, |_, _| 0.0), js.at(i3, |_, _| 0.0));
        let shift = (rs.value - r.value).abs();
        assert!(
            (r.std_structural - shift).abs() < 1e-3 * shift,
            "{r:?} vs {shift}"
        );
    }

    #[test]
    fn the_gradient_predicts_a_perturbation_and_np_matches_en15302() {
        let g = grid();
        let knots = convex_knots(&g);
        let j = ConicityJacobian::compute(&g, &knots, &CURVE_AMPLITUDES_MM).unwrap();
        let dr = delta_r_function(&g, &knots).unwrap();
        let np_ref = nonlinearity_parameter(&dr, Method::Kinematic).unwrap();
        let np = j.combine(&np_weights(), |_, _| 0.0);
        assert!((np.value - np_ref).abs() < 1e-12);
        // A small change of the knots: first order by the gradient.
        let i3 = curve_index(3.0).unwrap();
        let delta: Vec<f64> = (0..g.len())
            .map(|k| 1e-3 * (k as f64 * 0.7).sin())
            .collect();
        let moved: Vec<f64> = knots.iter().zip(&delta).map(|(a, b)| a + b).collect();
        let t1 = tan_gamma_e(
            &delta_r_function(&g, &moved).unwrap(),
            Method::Kinematic,
            3.0,
        )
        .unwrap();
        let predicted: f64 = j.values[i3]
            + j.gradients[i3]
                .iter()
                .zip(&delta)
                .map(|(a, b)| a * b)
                .sum::<f64>();
        assert!(
            (t1 - predicted).abs() < 1e-3 * (t1 - j.values[i3]).abs().max(1e-9) + 1e-7,
            "{t1} vs {predicted}"
        );
    }

    #[test]
    fn no_restoring_force_is_not_a_conicity_of_zero() {
        // Δr rising to ±2 mm, falling back to zero at ±3 mm and zero
        // beyond: the wheelset is not restored past 3 mm, so an oscillation
        // of 3 mm amplitude has a turning point where Δr vanishes (J
        // infinite); tanγe is not determined there, not 0 ± 0.
        let g = grid();
        let knots: Vec<f64> = (0..g.len())
            .map(|k| {
                let y = g.y_mm(k);
                let a = y.abs();
                let v = if a <= 2.0 {
                    0.4 * a
                } else {
                    (0.8 * (3.0 - a)).max(0.0)
                };
                v * y.signum()
            })
            .collect();
        let j = ConicityJacobian::compute(&g, &knots, &[1.0, 3.0]).unwrap();
        let small = j.at(0, |_, _| 0.0);
        assert!((small.value - 0.2).abs() < 1e-6, "{small:?}");
        // Not a confident number: either no value, or no finite σ (the
        // neighbouring functions have no oscillation at all).
        let large = j.at(1, |k, l| if k == l { 0.01 } else { 0.0 });
        assert!(large.value.is_nan() || !large.std.is_finite(), "{large:?}");
    }

    #[test]
    fn the_representation_error_covers_a_kink_between_knots() {
        // Δr with a slope change at y = ±1.25 mm (between knots): the
        // piecewise-linear knots miss it; the predicted σ_rep must cover the
        // difference to the exact tanγe of the kinked function.
        let g = grid();
        let f = |y: f64| 0.2 * y + 0.6 * (y.abs() - 1.25).max(0.0) * y.signum();
        let knots: Vec<f64> = (0..g.len()).map(|k| f(g.y_mm(k))).collect();
        let fine: Vec<f64> = (-1100..=1100).map(|i| i as f64 * 0.01).collect();
        let exact_dr =
            DeltaRFunction::new(fine.clone(), fine.iter().map(|&y| f(y)).collect()).unwrap();
        let exact = tan_gamma_e(&exact_dr, Method::Kinematic, 1.5).unwrap();
        let j = ConicityJacobian::compute(&g, &knots, &[1.5]).unwrap();
        let r = j.at(0, |_, _| 0.0);
        let err = (r.value - exact).abs();
        assert!(err > 0.0);
        assert!(r.std_representation > err / 2.0, "{r:?} vs error {err}");
    }
}
