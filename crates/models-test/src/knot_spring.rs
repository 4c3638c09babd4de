//! A mass on a nonlinear spring whose force is tabulated on knots: the
//! reference problem for joint estimation with many static parameters of
//! which only a few enter any one step.
//!
//! State `[x, v]` (m, m/s), known mass `m` (kg), a known input force `u`
//! (N). The spring force is piecewise linear in x on `K` uniform knots
//! `ξ_0 < … < ξ_{K−1}` with values `g_i` (N), extrapolated linearly with
//! the end segments:
//!
//! ```text
//! g(x) = (1 − w) g_i + w g_{i+1},   i = the segment of x,  w = (x − ξ_i)/Δξ
//! ẋ = v,   v̇ = (u − g(x) − c v)/m
//! y = [x, s g(x)]                    (position, and a load cell of gain s)
//! ```
//!
//! Parameters `θ = [g_0, …, g_{K−1}, c, s]` (P = K + 2). `∂f_c/∂θ` has three
//! non-zero columns (the two knots of the segment and c), `∂h/∂θ` three
//! (the two knots and s): discretised with
//! [`kalman::discretize::Rk4`], whose stages can fall in neighbouring
//! segments, a step touches two to four knots. `∂f_c/∂x` jumps at the
//! knots (the slope of the table).

use faer::MatMut;
use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian, ContinuousProcess};
use kalman::{
    Dims, KalmanError, Measurement, MeasurementJacobian, MeasurementParamJacobian, Result, Scalar,
};

/// The mass on a tabulated spring (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnotSpring<T> {
    mass_kg: T,
    x_min: T,
    spacing: T,
    knots: usize,
}

impl<T: Scalar> KnotSpring<T> {
    /// A mass of `mass_kg` on a spring tabulated on `knots ≥ 2` uniform
    /// knots from `x_min` to `x_max > x_min` (m).
    pub fn new(mass_kg: T, x_min: T, x_max: T, knots: usize) -> Result<Self> {
        if !(mass_kg.is_finite() && mass_kg > T::zero()) {
            return Err(KalmanError::InvalidConfig {
                field: "mass_kg",
                message: format!("must be positive and finite, got {mass_kg}"),
            });
        }
        if knots < 2 {
            return Err(KalmanError::InvalidConfig {
                field: "knots",
                message: format!("need at least 2, got {knots}"),
            });
        }
        if !(x_min.is_finite() && x_max.is_finite() && x_max > x_min) {
            return Err(KalmanError::InvalidConfig {
                field: "x_max",
                message: format!("the knots need x_min < x_max, got {x_min} and {x_max}"),
            });
        }
        let spacing = (x_max - x_min) / T::lit((knots - 1) as f64);
        Ok(Self {
            mass_kg,
            x_min,
            spacing,
            knots,
        })
    }

    /// Number of knots K (the parameters are K + 2).
    pub fn knots(&self) -> usize {
        self.knots
    }

    /// The position of knot `i` (m).
    pub fn knot(&self, i: usize) -> T {
        self.x_min + self.spacing * T::lit(i as f64)
    }

    /// Index of the damping `c` in θ.
    pub fn damping_index(&self) -> usize {
        self.knots
    }

    /// Index of the load-cell gain `s` in θ.
    pub fn gain_index(&self) -> usize {
        self.knots + 1
    }

    /// The segment of `x` and the weight of its upper knot (outside the
    /// table: the end segment, `w` < 0 or > 1).
    pub fn segment(&self, x: T) -> (usize, T) {
        let r = (x - self.x_min) / self.spacing;
        let last = self.knots - 2;
        let i = if r.is_finite() && r > T::zero() {
            r.floor().to_usize().unwrap_or(last).min(last)
        } else {
            0
        };
        (i, r - T::lit(i as f64))
    }

    /// The spring force `g(x)` and its slope at `x`.
    pub fn force(&self, x: T, theta: &[T]) -> (T, T) {
        let (i, w) = self.segment(x);
        let (a, b) = (theta[i], theta[i + 1]);
        (a + w * (b - a), (b - a) / self.spacing)
    }
}

impl<T: Scalar> ContinuousProcess<T> for KnotSpring<T> {
    fn dims(&self) -> Dims {
        Dims {
            states: 2,
            params: self.knots + 2,
            inputs: 1,
        }
    }
    fn derivative(&self, x: &[T], th: &[T], u: &[T], d: &mut [T]) -> Result<()> {
        let (g, _) = self.force(x[0], th);
        d[0] = x[1];
        d[1] = (u[0] - g - th[self.damping_index()] * x[1]) / self.mass_kg;
        Ok(())
    }
}

impl<T: Scalar> ContinuousJacobian<T> for KnotSpring<T> {
    fn dfc_dx(&self, x: &[T], th: &[T], _: &[T], mut a: MatMut<'_, T>) -> Result<()> {
        let (_, slope) = self.force(x[0], th);
        a[(0, 1)] = T::one();
        a[(1, 0)] = -slope / self.mass_kg;
        a[(1, 1)] = -th[self.damping_index()] / self.mass_kg;
        Ok(())
    }
}

impl<T: Scalar> ContinuousParamJacobian<T> for KnotSpring<T> {
    fn dfc_dtheta(&self, x: &[T], _: &[T], _: &[T], mut b: MatMut<'_, T>) -> Result<()> {
        let (i, w) = self.segment(x[0]);
        b[(1, i)] = -(T::one() - w) / self.mass_kg;
        b[(1, i + 1)] = -w / self.mass_kg;
        b[(1, self.damping_index())] = -x[1] / self.mass_kg;
        Ok(())
    }
}

impl<T: Scalar> Measurement<T> for KnotSpring<T> {
    fn measurement_dim(&self) -> usize {
        2
    }
    fn measure(&self, x: &[T], th: &[T], y: &mut [T]) -> Result<()> {
        let (g, _) = self.force(x[0], th);
        y[0] = x[0];
        y[1] = th[self.gain_index()] * g;
        Ok(())
    }
}

impl<T: Scalar> MeasurementJacobian<T> for KnotSpring<T> {
    fn dh_dx(&self, x: &[T], th: &[T], mut h: MatMut<'_, T>) -> Result<()> {
        let (_, slope) = self.force(x[0], th);
        h[(0, 0)] = T::one();
        h[(1, 0)] = th[self.gain_index()] * slope;
        Ok(())
    }
}

impl<T: Scalar> MeasurementParamJacobian<T> for KnotSpring<T> {
    fn dh_dtheta(&self, x: &[T], th: &[T], mut h: MatMut<'_, T>) -> Result<()> {
        let (i, w) = self.segment(x[0]);
        let s = th[self.gain_index()];
        h[(1, i)] = s * (T::one() - w);
        h[(1, i + 1)] = s * w;
        h[(1, self.gain_index())] = self.force(x[0], th).0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_interpolates_and_extrapolates_linearly() {
        let m = KnotSpring::new(1.0, -1.0, 1.0, 5).unwrap(); // knots every 0.5
        let th = [-2.0, -0.5, 0.0, 0.5, 2.0, 0.1, 1.0];
        assert_eq!(m.force(0.25, &th), (0.25, 1.0));
        assert_eq!(m.force(-1.0, &th), (-2.0, 3.0));
        // Outside: the end segments continued.
        assert_eq!(m.force(1.5, &th), (3.5, 3.0));
        assert_eq!(m.force(-1.5, &th), (-3.5, 3.0));
        assert_eq!(m.segment(1.0), (3, 1.0));
        assert!(KnotSpring::new(1.0, 1.0, 1.0, 5).is_err());
        assert!(KnotSpring::new(1.0, -1.0, 1.0, 1).is_err());
    }
}
