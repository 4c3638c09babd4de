//! Checking analytic Jacobians against central finite differences.
//!
//! Call these from your own tests (typically inside a `proptest!` over random
//! states and parameters) to make sure a hand-derived Jacobian is right:
//!
//! ```
//! use kalman::{Dims, Process, ProcessJacobian, Result, Tolerance, check_process_jacobian};
//! use kalman::faer::MatMut;
//! struct Decay;
//! impl Process<f64> for Decay {
//!     fn dims(&self) -> Dims { Dims::states(1) }
//!     fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, o: &mut [f64]) -> Result<()> {
//!         o[0] = x[0] * (-dt).exp();
//!         Ok(())
//!     }
//! }
//! impl ProcessJacobian<f64> for Decay {
//!     fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], dt: f64, mut f: MatMut<'_, f64>) -> Result<()> {
//!         f[(0, 0)] = (-dt).exp();
//!         Ok(())
//!     }
//! }
//! let report = check_process_jacobian(&Decay, &[2.0], &[], &[], 0.1, Tolerance::default()).unwrap();
//! assert!(report.passed(), "{report}");
//! ```

use std::fmt;

use faer::{Mat, MatRef};

use crate::model::{
    Measurement, MeasurementJacobian, MeasurementParamJacobian, ParameterProcessJacobian,
    ProcessJacobian, ProcessParamJacobian,
};
use crate::numeric::{self, FdScratch};
use crate::{Result, Scalar};

/// Mixed absolute/relative tolerance: entry (i, j) passes when
/// `|analytic − numeric| ≤ abs + rel · max(|analytic|, |numeric|)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Absolute part.
    pub abs: f64,
    /// Relative part.
    pub rel: f64,
}

impl Default for Tolerance {
    /// `abs = 1e-6`, `rel = 1e-5`: comfortably above central-difference
    /// error for smooth f64 models, far below any real derivation mistake.
    fn default() -> Self {
        Self {
            abs: 1e-6,
            rel: 1e-5,
        }
    }
}

/// The worst entry of a comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorstEntry {
    /// Row of the entry.
    pub row: usize,
    /// Column of the entry.
    pub col: usize,
    /// The analytic value.
    pub analytic: f64,
    /// The finite-difference value.
    pub numeric: f64,
    /// `|analytic − numeric| / (abs + rel · max(|analytic|, |numeric|))`;
    /// the entry passes when this is ≤ 1.
    pub ratio: f64,
}

/// The result of comparing one analytic Jacobian with its numeric twin.
#[derive(Debug, Clone, PartialEq)]
pub struct JacobianComparison {
    /// Which Jacobian (`"df/dx"`, ...).
    pub name: &'static str,
    /// The worst entry, `None` for an empty matrix.
    pub worst: Option<WorstEntry>,
}

impl JacobianComparison {
    /// Compares two matrices of the same shape entry by entry.
    pub fn compare<T: Scalar>(
        name: &'static str,
        analytic: MatRef<'_, T>,
        numeric: MatRef<'_, T>,
        tol: Tolerance,
    ) -> Self {
        let mut worst: Option<WorstEntry> = None;
        for j in 0..analytic.ncols() {
            for i in 0..analytic.nrows() {
                let a = analytic[(i, j)].to_f64_lossless();
                let n = numeric[(i, j)].to_f64_lossless();
                let scale = tol.abs + tol.rel * a.abs().max(n.abs());
                let ratio = if a.is_finite() && n.is_finite() {
                    (a - n).abs() / scale
                } else {
                    f64::INFINITY
                };
                if worst.is_none_or(|w| ratio > w.ratio) {
                    worst = Some(WorstEntry {
                        row: i,
                        col: j,
                        analytic: a,
                        numeric: n,
                        ratio,
                    });
                }
            }
        }
        Self { name, worst }
    }

    /// Whether every entry is within tolerance.
    pub fn passed(&self) -> bool {
        self.worst.is_none_or(|w| w.ratio <= 1.0)
    }
}

impl fmt::Display for JacobianComparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.worst {
            None => write!(f, "{}: empty", self.name),
            Some(w) => write!(
                f,
                "{}: {} worst entry ({}, {}): analytic {:e}, numeric {:e}, error/tolerance {:.3}",
                self.name,
                if self.passed() { "ok," } else { "FAILED," },
                w.row,
                w.col,
                w.analytic,
                w.numeric,
                w.ratio
            ),
        }
    }
}

/// Several comparisons; passes when all pass.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JacobianReport {
    /// One entry per Jacobian checked.
    pub comparisons: Vec<JacobianComparison>,
}

impl JacobianReport {
    /// Whether every Jacobian passed.
    pub fn passed(&self) -> bool {
        self.comparisons.iter().all(JacobianComparison::passed)
    }
}

impl fmt::Display for JacobianReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, c) in self.comparisons.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "{c}")?;
        }
        Ok(())
    }
}

fn zeros<T: Scalar>(r: usize, c: usize) -> Mat<T> {
    Mat::zeros(r, c)
}

/// Checks `∂f/∂x` of a process model at one point.
pub fn check_process_jacobian<T: Scalar, M: ProcessJacobian<T> + ?Sized>(
    model: &M,
    x: &[T],
    theta: &[T],
    u: &[T],
    dt: T,
    tol: Tolerance,
) -> Result<JacobianReport> {
    let n = x.len();
    let mut scratch = FdScratch::new(n.max(theta.len()), n);
    let (mut a, mut fd) = (zeros::<T>(n, n), zeros::<T>(n, n));
    model.df_dx(x, theta, u, dt, a.as_mut())?;
    let step = numeric::default_relative_step();
    numeric::process_state_jacobian(model, x, theta, u, dt, step, &mut scratch, fd.as_mut())?;
    Ok(JacobianReport {
        comparisons: vec![JacobianComparison::compare(
            "df/dx",
            a.as_ref(),
            fd.as_ref(),
            tol,
        )],
    })
}

/// Checks `∂f/∂θ` of a process model at one point.
pub fn check_process_param_jacobian<T: Scalar, M: ProcessParamJacobian<T> + ?Sized>(
    model: &M,
    x: &[T],
    theta: &[T],
    u: &[T],
    dt: T,
    tol: Tolerance,
) -> Result<JacobianReport> {
    let (n, p) = (x.len(), theta.len());
    let mut scratch = FdScratch::new(n.max(p), n);
    let (mut a, mut fd) = (zeros::<T>(n, p), zeros::<T>(n, p));
    model.df_dtheta(x, theta, u, dt, a.as_mut())?;
    let step = numeric::default_relative_step();
    numeric::process_param_jacobian(model, x, theta, u, dt, step, &mut scratch, fd.as_mut())?;
    Ok(JacobianReport {
        comparisons: vec![JacobianComparison::compare(
            "df/dtheta",
            a.as_ref(),
            fd.as_ref(),
            tol,
        )],
    })
}

/// Checks `∂h/∂x` of a measurement model at one point.
pub fn check_measurement_jacobian<T: Scalar, M: MeasurementJacobian<T> + ?Sized>(
    model: &M,
    x: &[T],
    theta: &[T],
    tol: Tolerance,
) -> Result<JacobianReport> {
    let (n, m) = (x.len(), model.measurement_dim());
    let mut scratch = FdScratch::new(n.max(theta.len()), m);
    let (mut a, mut fd) = (zeros::<T>(m, n), zeros::<T>(m, n));
    model.dh_dx(x, theta, a.as_mut())?;
    let step = numeric::default_relative_step();
    numeric::measurement_state_jacobian(model, x, theta, step, &mut scratch, fd.as_mut())?;
    Ok(JacobianReport {
        comparisons: vec![JacobianComparison::compare(
            "dh/dx",
            a.as_ref(),
            fd.as_ref(),
            tol,
        )],
    })
}

/// Checks `∂h/∂θ` of a measurement model at one point.
pub fn check_measurement_param_jacobian<T: Scalar, M: MeasurementParamJacobian<T> + ?Sized>(
    model: &M,
    x: &[T],
    theta: &[T],
    tol: Tolerance,
) -> Result<JacobianReport> {
    let (p, m) = (theta.len(), model.measurement_dim());
    let mut scratch = FdScratch::new(x.len().max(p), m);
    let (mut a, mut fd) = (zeros::<T>(m, p), zeros::<T>(m, p));
    model.dh_dtheta(x, theta, a.as_mut())?;
    let step = numeric::default_relative_step();
    numeric::measurement_param_jacobian(model, x, theta, step, &mut scratch, fd.as_mut())?;
    Ok(JacobianReport {
        comparisons: vec![JacobianComparison::compare(
            "dh/dtheta",
            a.as_ref(),
            fd.as_ref(),
            tol,
        )],
    })
}

/// Checks both Jacobians of a parameter process at one point.
pub fn check_parameter_process_jacobians<T: Scalar, P: ParameterProcessJacobian<T> + ?Sized>(
    process: &P,
    x: &[T],
    theta: &[T],
    u: &[T],
    dt: T,
    tol: Tolerance,
) -> Result<JacobianReport> {
    let (n, p) = (x.len(), theta.len());
    let mut scratch = FdScratch::new(n.max(p), p);
    let (mut at, mut ax) = (zeros::<T>(p, p), zeros::<T>(p, n));
    let (mut ft, mut fx) = (zeros::<T>(p, p), zeros::<T>(p, n));
    process.jacobians(x, theta, u, dt, at.as_mut(), ax.as_mut())?;
    let step = numeric::default_relative_step();
    numeric::parameter_process_jacobians(
        process,
        x,
        theta,
        u,
        dt,
        step,
        &mut scratch,
        ft.as_mut(),
        fx.as_mut(),
    )?;
    Ok(JacobianReport {
        comparisons: vec![
            JacobianComparison::compare("dftheta/dtheta", at.as_ref(), ft.as_ref(), tol),
            JacobianComparison::compare("dftheta/dx", ax.as_ref(), fx.as_ref(), tol),
        ],
    })
}

/// Checks the two Jacobians of a state-only model (`∂f/∂x`, `∂h/∂x`): the
/// checker for models without parameters, which implement neither
/// [`ProcessParamJacobian`] nor [`MeasurementParamJacobian`] (for a model
/// with parameters, [`check_model_jacobians`] checks all four).
///
/// ```
/// use kalman::{Dims, Measurement, MeasurementJacobian, Process, ProcessJacobian, Result};
/// use kalman::{Tolerance, check_state_model_jacobians};
/// use kalman::faer::MatMut;
/// /// A pendulum, x = [angle, rate], observed by sin(angle).
/// struct Pendulum;
/// impl Process<f64> for Pendulum {
///     fn dims(&self) -> Dims { Dims::states(2) }
///     fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = x[0] + dt * x[1];
///         o[1] = x[1] - dt * 9.81 * x[0].sin();
///         Ok(())
///     }
/// }
/// impl ProcessJacobian<f64> for Pendulum {
///     fn df_dx(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, mut f: MatMut<'_, f64>) -> Result<()> {
///         f[(0, 0)] = 1.0;
///         f[(0, 1)] = dt;
///         f[(1, 0)] = -dt * 9.81 * x[0].cos();
///         f[(1, 1)] = 1.0;
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Pendulum {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0].sin();
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Pendulum {
///     fn dh_dx(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = x[0].cos();
///         Ok(())
///     }
/// }
/// let report = check_state_model_jacobians(&Pendulum, &[0.3, -0.2], &[], 0.01, Tolerance::default())?;
/// assert!(report.passed(), "{report}");
/// assert_eq!(report.comparisons.len(), 2);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub fn check_state_model_jacobians<T: Scalar, M>(
    model: &M,
    x: &[T],
    u: &[T],
    dt: T,
    tol: Tolerance,
) -> Result<JacobianReport>
where
    M: ProcessJacobian<T> + MeasurementJacobian<T> + ?Sized,
{
    let mut report = check_process_jacobian(model, x, &[], u, dt, tol)?;
    report
        .comparisons
        .extend(check_measurement_jacobian(model, x, &[], tol)?.comparisons);
    Ok(report)
}

/// Checks all four model Jacobians (`∂f/∂x`, `∂f/∂θ`, `∂h/∂x`, `∂h/∂θ`).
pub fn check_model_jacobians<T: Scalar, M>(
    model: &M,
    x: &[T],
    theta: &[T],
    u: &[T],
    dt: T,
    tol: Tolerance,
) -> Result<JacobianReport>
where
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>
        + Measurement<T>
        + ?Sized,
{
    let mut report = check_process_jacobian(model, x, theta, u, dt, tol)?;
    report
        .comparisons
        .extend(check_process_param_jacobian(model, x, theta, u, dt, tol)?.comparisons);
    report
        .comparisons
        .extend(check_measurement_jacobian(model, x, theta, tol)?.comparisons);
    report
        .comparisons
        .extend(check_measurement_param_jacobian(model, x, theta, tol)?.comparisons);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Dims, Measurement, Process};
    use faer::MatMut;

    /// A pendulum observed by sin(angle), its ∂f/∂x written with a sign
    /// error in entry (1, 0) when `wrong`.
    struct Pendulum {
        wrong: bool,
    }
    impl Process<f64> for Pendulum {
        fn dims(&self) -> Dims {
            Dims::states(2)
        }
        fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, o: &mut [f64]) -> Result<()> {
            o[0] = x[0] + dt * x[1];
            o[1] = x[1] - dt * 9.81 * x[0].sin();
            Ok(())
        }
    }
    impl ProcessJacobian<f64> for Pendulum {
        fn df_dx(
            &self,
            x: &[f64],
            _: &[f64],
            _: &[f64],
            dt: f64,
            mut f: MatMut<'_, f64>,
        ) -> Result<()> {
            let sign = if self.wrong { 1.0 } else { -1.0 };
            f[(0, 0)] = 1.0;
            f[(0, 1)] = dt;
            f[(1, 0)] = sign * dt * 9.81 * x[0].cos();
            f[(1, 1)] = 1.0;
            Ok(())
        }
    }
    impl Measurement<f64> for Pendulum {
        fn measurement_dim(&self) -> usize {
            1
        }
        fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
            y[0] = x[0].sin();
            Ok(())
        }
    }
    impl MeasurementJacobian<f64> for Pendulum {
        fn dh_dx(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            h[(0, 0)] = x[0].cos();
            Ok(())
        }
    }

    #[test]
    fn the_state_model_checker_finds_a_wrong_entry_of_a_model_without_parameters() {
        let x = [0.3, -0.2];
        let tol = Tolerance::default();
        let good =
            check_state_model_jacobians(&Pendulum { wrong: false }, &x, &[], 0.01, tol).unwrap();
        assert!(good.passed(), "{good}");
        let bad =
            check_state_model_jacobians(&Pendulum { wrong: true }, &x, &[], 0.01, tol).unwrap();
        assert!(!bad.passed());
        let failed: Vec<_> = bad.comparisons.iter().filter(|c| !c.passed()).collect();
        assert_eq!(failed.len(), 1, "{bad}");
        let w = failed[0].worst.unwrap();
        assert_eq!((w.row, w.col), (1, 0));
        // The numeric entry is the true derivative −Δt g cos(x₀).
        assert!(
            (w.numeric + 0.01 * 9.81 * 0.3_f64.cos()).abs() < 1e-8,
            "{bad}"
        );
    }
}
