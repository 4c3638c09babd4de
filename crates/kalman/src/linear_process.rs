//! A linear process from its transition matrix alone, `x_k = F x_{k−1}`,
//! paired with a measurement model you write: FilterPy's
//! `ExtendedKalmanFilter` with `ekf.F` set and `HJacobian`, `Hx` passed in.
//!
//! A model whose dynamics are linear and whose measurement is not (a
//! radar's slant range to a constant-velocity target) then needs only its
//! [`Measurement`] and [`MeasurementJacobian`]: [`LinearProcess`] supplies
//! [`Process`] (`F x`) and [`ProcessJacobian`] (`F`) and forwards the
//! measurement traits to yours. For a linear measurement as well, use
//! [`LinearModel`](crate::LinearModel).
//!
//! As in [`LinearModel`](crate::LinearModel), F is fixed when the model is
//! built and the filter's `dt` is not used: discretise F for your sample
//! period first. The model has no parameters and no inputs (its θ and u
//! are empty slices).

use faer::{Mat, MatMut};

use crate::error::check_dim;
use crate::model::{Dims, Measurement, MeasurementJacobian, Process, ProcessJacobian};
use crate::{KalmanError, Result, Scalar};

/// `x_k = F x_{k−1}` with the measurement model `H` (any type with
/// [`Measurement`], and [`MeasurementJacobian`] for the filters).
///
/// ```
/// use kalman::faer::{Mat, MatMut};
/// use kalman::linear_process::LinearProcess;
/// use kalman::{EkfConfig, Measurement, MeasurementJacobian, Result, SmallEkf, diag};
///
/// /// The distance to a target at [position, velocity] from a point 10 m off its line.
/// struct Range;
/// impl Measurement<f64> for Range {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0].hypot(10.0);
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Range {
///     fn dh_dx(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = x[0] / x[0].hypot(10.0);
///         Ok(())
///     }
/// }
///
/// let dt = 0.1;
/// let f = Mat::from_fn(2, 2, |i, j| [[1.0, dt], [0.0, 1.0]][i][j]);
/// let model = LinearProcess::new(f, Range)?;
/// let q = kalman::white_noise::discrete_white_noise::<f64>(2, 1, dt, 0.01)?;
/// let config = EkfConfig::new(vec![1.0, 0.0], diag(&[1.0, 4.0]), q, diag(&[0.01]));
/// let mut ekf: SmallEkf<f64, _, 2, 1> = SmallEkf::new(model, config)?;
/// for k in 1..=100 {
///     let position = 1.0 + 2.0 * k as f64 * dt; // a target at 2 m/s
///     ekf.step(&[], dt, &[position.hypot(10.0)])?;
/// }
/// assert!((ekf.state()[1] - 2.0).abs() < 0.1);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug, Clone)]
pub struct LinearProcess<T: Scalar, H> {
    f: Mat<T>,
    measurement: H,
}

impl<T: Scalar, H> LinearProcess<T, H> {
    /// The model `x_k = F x_{k−1}` measured by `measurement`.
    ///
    /// # Errors
    /// [`KalmanError::DimensionMismatch`] if F is not square;
    /// [`KalmanError::NonFinite`] for a NaN or infinite entry of F (its
    /// column-major index).
    ///
    /// ```
    /// use kalman::faer::Mat;
    /// use kalman::linear_process::LinearProcess;
    /// assert!(LinearProcess::new(Mat::<f64>::zeros(2, 3), ()).is_err());
    /// let model = LinearProcess::new(Mat::<f64>::identity(3, 3), ())?;
    /// assert_eq!(model.transition().nrows(), 3);
    /// # Ok::<(), kalman::KalmanError>(())
    /// ```
    pub fn new(f: Mat<T>, measurement: H) -> Result<Self> {
        check_dim("F columns", f.nrows(), f.ncols())?;
        for j in 0..f.ncols() {
            for i in 0..f.nrows() {
                if !f[(i, j)].is_finite() {
                    return Err(KalmanError::NonFinite {
                        what: "F",
                        index: j * f.nrows() + i,
                    });
                }
            }
        }
        Ok(Self { f, measurement })
    }

    /// F.
    pub fn transition(&self) -> &Mat<T> {
        &self.f
    }

    /// The measurement model.
    pub fn measurement(&self) -> &H {
        &self.measurement
    }
}

impl<T: Scalar, H> Process<T> for LinearProcess<T, H> {
    fn dims(&self) -> Dims {
        Dims::states(self.f.nrows())
    }

    fn predict(&self, x: &[T], _theta: &[T], _u: &[T], _dt: T, x_next: &mut [T]) -> Result<()> {
        for (i, out) in x_next.iter_mut().enumerate() {
            let mut acc = T::zero();
            for (j, &xj) in x.iter().enumerate() {
                acc += self.f[(i, j)] * xj;
            }
            *out = acc;
        }
        Ok(())
    }
}

impl<T: Scalar, H> ProcessJacobian<T> for LinearProcess<T, H> {
    fn df_dx(
        &self,
        _x: &[T],
        _theta: &[T],
        _u: &[T],
        _dt: T,
        mut f_x: MatMut<'_, T>,
    ) -> Result<()> {
        f_x.copy_from(&self.f);
        Ok(())
    }
}

impl<T: Scalar, H: Measurement<T>> Measurement<T> for LinearProcess<T, H> {
    fn measurement_dim(&self) -> usize {
        self.measurement.measurement_dim()
    }

    fn measure(&self, x: &[T], theta: &[T], y: &mut [T]) -> Result<()> {
        self.measurement.measure(x, theta, y)
    }
}

impl<T: Scalar, H: MeasurementJacobian<T>> MeasurementJacobian<T> for LinearProcess<T, H> {
    fn dh_dx(&self, x: &[T], theta: &[T], h_x: MatMut<'_, T>) -> Result<()> {
        self.measurement.dh_dx(x, theta, h_x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ekf, EkfConfig, Tolerance, check_state_model_jacobians, diag};

    /// Slant range `√(x₀² + x₂²)` to a target at [downrange, velocity, altitude].
    #[derive(Debug)]
    struct SlantRange;
    impl Measurement<f64> for SlantRange {
        fn measurement_dim(&self) -> usize {
            1
        }
        fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
            y[0] = x[0].hypot(x[2]);
            Ok(())
        }
    }
    impl MeasurementJacobian<f64> for SlantRange {
        fn dh_dx(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            let r = x[0].hypot(x[2]);
            h[(0, 0)] = x[0] / r;
            h[(0, 2)] = x[2] / r;
            Ok(())
        }
    }

    fn cv3(dt: f64) -> Mat<f64> {
        Mat::from_fn(3, 3, |i, j| {
            [[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]][i][j]
        })
    }

    #[test]
    fn predicts_f_x_and_its_jacobian_is_f() {
        let model = LinearProcess::new(cv3(0.5), SlantRange).unwrap();
        assert_eq!(model.dims(), Dims::states(3));
        let mut x1 = [0.0; 3];
        model
            .predict(&[1.0, 2.0, 3.0], &[], &[], 9.0, &mut x1)
            .unwrap();
        assert_eq!(x1, [2.0, 2.0, 3.0]);
        // The analytic Jacobians (F here, the user's H) against central
        // differences of predict and measure.
        let report = check_state_model_jacobians(
            &model,
            &[300.0, 40.0, 1000.0],
            &[],
            0.5,
            Tolerance::default(),
        )
        .unwrap();
        assert!(report.passed(), "{report}");
        let mut y = [0.0];
        model.measure(&[3.0, 0.0, 4.0], &[], &mut y).unwrap();
        assert_eq!(y, [5.0]);
        assert_eq!(model.measurement_dim(), 1);
    }

    #[test]
    fn one_ekf_step_is_the_hand_computed_one() {
        // x = [3, 1, 4], P = I, F the constant-velocity map with dt = 1,
        // Q = 0, R = 1, z = 6. By hand: x⁻ = [4, 1, 4], r⁻ = √32,
        // H = [1, 0, 1]/√2, P⁻ = F Fᵀ = [[2, 1, 0], [1, 1, 0], [0, 0, 1]],
        // P⁻Hᵀ = [2, 1, 1]/√2, S = H P⁻ Hᵀ + 1 = 3/2 + 1 = 5/2,
        // K = [2, 1, 1]/√2 · 2/5, x⁺ = x⁻ + K (6 − √32).
        let model = LinearProcess::new(cv3(1.0), SlantRange).unwrap();
        let config = EkfConfig::new(
            vec![3.0, 1.0, 4.0],
            Mat::identity(3, 3),
            Mat::zeros(3, 3),
            diag(&[1.0]),
        );
        let mut ekf = Ekf::new(model, config).unwrap();
        let report = ekf.step(&[], 1.0, &[6.0]).unwrap();
        let d = 6.0 - 32f64.sqrt();
        let k = [2.0, 1.0, 1.0].map(|v| v / 2f64.sqrt() * 0.4);
        let expected = [4.0 + k[0] * d, 1.0 + k[1] * d, 4.0 + k[2] * d];
        for (i, (&got, &want)) in ekf.state().iter().zip(&expected).enumerate() {
            assert!((got - want).abs() < 1e-12, "{i}: {got} vs {want}");
        }
        assert!((report.nis - d * d / 2.5).abs() < 1e-12);
        // P⁺ = P⁻ − K S Kᵀ (the optimal gain's Joseph form equals it).
        let p_prior = [[2.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for i in 0..3 {
            for j in 0..3 {
                let p = p_prior[i][j] - k[i] * 2.5 * k[j];
                assert!((ekf.covariance()[(i, j)] - p).abs() < 1e-12, "({i},{j})");
            }
        }
    }

    #[test]
    fn a_bad_transition_is_named() {
        match LinearProcess::new(Mat::<f64>::zeros(2, 3), SlantRange) {
            Err(KalmanError::DimensionMismatch { what, .. }) => assert_eq!(what, "F columns"),
            other => panic!("{other:?}"),
        }
        let mut f = cv3(1.0);
        f[(2, 1)] = f64::INFINITY;
        match LinearProcess::new(f, SlantRange) {
            Err(KalmanError::NonFinite { what, index }) => assert_eq!((what, index), ("F", 5)),
            other => panic!("{other:?}"),
        }
    }
}
