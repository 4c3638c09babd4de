//! A linear model from its matrices alone: `x_k = F x_{k−1} + B u_k`,
//! `y_k = H x_k`, the linear Kalman filter's model (FilterPy's
//! `KalmanFilter` with `F`, `B`, `H`), for any of the state filters.
//!
//! The matrices are fixed when the model is built, so the filter's `dt`
//! is not used: discretise F for your sample period first (for a
//! kinematic chain, `F = [[1, dt], [0, 1]]`, and its Q from
//! [`crate::white_noise`]). On a linear model the EKF is the Kalman
//! filter: its Jacobians are F and H exactly.

use faer::{Mat, MatMut};

use crate::error::check_dim;
use crate::model::{Dims, Measurement, MeasurementJacobian, Process, ProcessJacobian};
use crate::{KalmanError, Result, Scalar};

/// `x_k = F x_{k−1} + B u_k`, `y_k = H x_k`.
///
/// ```
/// use kalman::faer::Mat;
/// use kalman::small::SmallEkf;
/// use kalman::{EkfConfig, LinearModel};
/// let dt = 0.1;
/// // Constant velocity, position measured.
/// let f = Mat::from_fn(2, 2, |i, j| [[1.0, dt], [0.0, 1.0]][i][j]);
/// let h = Mat::from_fn(1, 2, |_, j| [1.0, 0.0][j]);
/// let model = LinearModel::new(f, h)?;
/// let q = kalman::white_noise::discrete_white_noise::<f64>(2, 1, dt, 0.01)?;
/// let config = EkfConfig::new(vec![0.0, 0.0], Mat::identity(2, 2), q, Mat::from_fn(1, 1, |_, _| 0.04));
/// let mut kf: SmallEkf<f64, LinearModel<f64>, 2, 1> = SmallEkf::new(model, config)?;
/// for k in 1..=50 {
///     kf.step(&[], dt, &[2.0 * k as f64 * dt])?; // a target at 2 m/s
/// }
/// assert!((kf.state()[1] - 2.0).abs() < 0.05);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug, Clone)]
pub struct LinearModel<T: Scalar> {
    f: Mat<T>,
    b: Mat<T>,
    h: Mat<T>,
}

impl<T: Scalar> LinearModel<T> {
    /// The model `x_k = F x_{k−1}`, `y_k = H x_k` (no inputs).
    ///
    /// # Errors
    /// [`KalmanError::DimensionMismatch`]
    /// if F is not square or H has not as many columns as F;
    /// [`KalmanError::NonFinite`] for a NaN
    /// or infinite entry (its column-major index).
    pub fn new(f: Mat<T>, h: Mat<T>) -> Result<Self> {
        let n = f.nrows();
        Self::with_input(f, Mat::zeros(n, 0), h)
    }

    /// The model with known inputs, `x_k = F x_{k−1} + B u_k`.
    ///
    /// # Errors
    /// As [`Self::new`], and if B has not as many rows as F.
    pub fn with_input(f: Mat<T>, b: Mat<T>, h: Mat<T>) -> Result<Self> {
        let n = f.nrows();
        check_dim("F columns", n, f.ncols())?;
        check_dim("B rows", n, b.nrows())?;
        check_dim("H columns", n, h.ncols())?;
        for (what, m) in [("F", &f), ("B", &b), ("H", &h)] {
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    if !m[(i, j)].is_finite() {
                        return Err(KalmanError::NonFinite {
                            what,
                            index: j * m.nrows() + i,
                        });
                    }
                }
            }
        }
        Ok(Self { f, b, h })
    }

    /// F.
    pub fn transition(&self) -> &Mat<T> {
        &self.f
    }

    /// H.
    pub fn observation(&self) -> &Mat<T> {
        &self.h
    }
}

impl<T: Scalar> Process<T> for LinearModel<T> {
    fn dims(&self) -> Dims {
        Dims {
            states: self.f.nrows(),
            params: 0,
            inputs: self.b.ncols(),
        }
    }

    fn predict(&self, x: &[T], _theta: &[T], u: &[T], _dt: T, x_next: &mut [T]) -> Result<()> {
        for (i, out) in x_next.iter_mut().enumerate() {
            let mut acc = T::zero();
            for (j, &xj) in x.iter().enumerate() {
                acc += self.f[(i, j)] * xj;
            }
            for (j, &uj) in u.iter().enumerate() {
                acc += self.b[(i, j)] * uj;
            }
            *out = acc;
        }
        Ok(())
    }
}

impl<T: Scalar> ProcessJacobian<T> for LinearModel<T> {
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

impl<T: Scalar> Measurement<T> for LinearModel<T> {
    fn measurement_dim(&self) -> usize {
        self.h.nrows()
    }

    fn measure(&self, x: &[T], _theta: &[T], y: &mut [T]) -> Result<()> {
        for (i, out) in y.iter_mut().enumerate() {
            let mut acc = T::zero();
            for (j, &xj) in x.iter().enumerate() {
                acc += self.h[(i, j)] * xj;
            }
            *out = acc;
        }
        Ok(())
    }
}

impl<T: Scalar> MeasurementJacobian<T> for LinearModel<T> {
    fn dh_dx(&self, _x: &[T], _theta: &[T], mut h_x: MatMut<'_, T>) -> Result<()> {
        h_x.copy_from(&self.h);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ekf, EkfConfig};

    #[test]
    fn a_random_walk_reaches_the_riccati_steady_state_gain() {
        // x_k = x_{k−1} + w, y = x + v: the steady prior variance solves
        // P = P r / (P + r) + q, i.e. P⁻ = (q + √(q² + 4 q r)) / 2, and
        // the gain is K = P⁻ / (P⁻ + r) (the scalar Riccati equation).
        let (q, r) = (0.3, 2.0);
        let one = |v: f64| Mat::from_fn(1, 1, |_, _| v);
        let model = LinearModel::new(one(1.0), one(1.0)).unwrap();
        let config = EkfConfig::new(vec![0.0], one(10.0), one(q), one(r));
        let mut kf = Ekf::new(model, config).unwrap();
        for k in 0..200 {
            kf.step(&[], 1.0, &[(k % 7) as f64]).unwrap();
        }
        let p_prior = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        let gain = p_prior / (p_prior + r);
        assert!(
            (kf.last_gain()[(0, 0)] - gain).abs() < 1e-12,
            "{} vs {gain}",
            kf.last_gain()[(0, 0)]
        );
        assert!((kf.covariance()[(0, 0)] - p_prior * r / (p_prior + r)).abs() < 1e-12);
    }

    #[test]
    fn the_input_enters_through_b() {
        let f = Mat::from_fn(2, 2, |i, j| [[1.0, 0.5], [0.0, 1.0]][i][j]);
        let b = Mat::from_fn(2, 1, |i, _| [0.125, 0.5][i]);
        let h = Mat::from_fn(1, 2, |_, j| [1.0, 0.0][j]);
        let m = LinearModel::with_input(f, b, h).unwrap();
        assert_eq!(
            m.dims(),
            Dims {
                states: 2,
                params: 0,
                inputs: 1
            }
        );
        let mut x1 = [0.0; 2];
        m.predict(&[1.0, 2.0], &[], &[4.0], 0.5, &mut x1).unwrap();
        assert_eq!(x1, [1.0 + 1.0 + 0.5, 2.0 + 2.0]);
    }

    #[test]
    fn bad_matrices_are_named() {
        let sq = Mat::<f64>::identity(2, 2);
        match LinearModel::new(Mat::<f64>::zeros(2, 3), sq.clone()) {
            Err(KalmanError::DimensionMismatch { what, .. }) => assert_eq!(what, "F columns"),
            other => panic!("{other:?}"),
        }
        match LinearModel::new(sq.clone(), Mat::<f64>::zeros(1, 3)) {
            Err(KalmanError::DimensionMismatch { what, .. }) => assert_eq!(what, "H columns"),
            other => panic!("{other:?}"),
        }
        let mut f = sq.clone();
        f[(1, 0)] = f64::NAN;
        match LinearModel::new(f, sq) {
            Err(KalmanError::NonFinite { what, index }) => assert_eq!((what, index), ("F", 1)),
            other => panic!("{other:?}"),
        }
    }
}
