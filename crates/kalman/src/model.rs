//! The model traits a user implements.
//!
//! A model is split into small capability traits, one fallible method each
//! (in the manner of argmin's `CostFunction` / `Gradient` / `Jacobian`), and
//! each filter states in its where-clause which ones it needs:
//!
//! | trait | method | maths |
//! |---|---|---|
//! | [`Process`] | [`predict`](Process::predict) | `x_k = f(x_{k-1}, θ, u_k, Δt)` |
//! | [`ProcessJacobian`] | [`df_dx`](ProcessJacobian::df_dx) | `∂f/∂x` |
//! | [`ProcessParamJacobian`] | [`df_dtheta`](ProcessParamJacobian::df_dtheta) | `∂f/∂θ` |
//! | [`Measurement`] | [`measure`](Measurement::measure) | `y_k = h(x_k, θ)` |
//! | [`MeasurementJacobian`] | [`dh_dx`](MeasurementJacobian::dh_dx) | `∂h/∂x` |
//! | [`MeasurementParamJacobian`] | [`dh_dtheta`](MeasurementParamJacobian::dh_dtheta) | `∂h/∂θ` |
//! | [`ParameterProcess`] | [`predict_theta`](ParameterProcess::predict_theta) | `θ_k|k-1 = f_θ(x_{k-1}, θ_{k-1})` |
//! | [`ParameterProcessJacobian`] | [`jacobians`](ParameterProcessJacobian::jacobians) | `∂f_θ/∂θ`, `∂f_θ/∂x` |
//!
//! Vectors are plain slices; Jacobians are written into a faer [`MatMut`]
//! that the filter owns (zeroed before every call, so a sparse Jacobian only
//! writes its non-zero entries). Dimensions are fixed when the model is
//! built and reported by [`Process::dims`] and [`Measurement::measurement_dim`].
//!
//! One provided method exists only for speed:
//! [`ProcessParamJacobian::predict_with_jacobians`] gives the prediction and
//! both process Jacobians in one call (by default the three methods in
//! turn); the dual EKF calls it, and a model whose three share
//! work (integration stages) overrides it. Boxed, borrowed and `Arc`
//! models forward it, and the two hints
//! ([`ProcessParamJacobian::writes_every_jacobian_entry`],
//! [`ParameterProcess::is_constant`]), so a `Box<dyn Model<f64>>` keeps the
//! model's fast path.
//!
//! Models without analytic Jacobians get central finite differences by
//! wrapping them in [`NumericJacobians`](crate::NumericJacobians).

use faer::MatMut;

use crate::{Result, Scalar};

/// The dimensions of a process model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dims {
    /// Number of states `n`.
    pub states: usize,
    /// Number of parameters `p` (0 for a pure state-estimation model).
    pub params: usize,
    /// Number of known inputs `u` (0 if none).
    pub inputs: usize,
}

impl Dims {
    /// Dimensions with `states` states and no parameters or inputs.
    pub const fn states(states: usize) -> Self {
        Self {
            states,
            params: 0,
            inputs: 0,
        }
    }
}

/// The discrete-time process model `x_k = f(x_{k-1}, θ, u_k, Δt)`.
///
/// ```
/// use kalman::{Dims, Process, Result};
/// /// x = [position, velocity], constant velocity.
/// struct Cv;
/// impl Process<f64> for Cv {
///     fn dims(&self) -> Dims { Dims::states(2) }
///     fn predict(&self, x: &[f64], _th: &[f64], _u: &[f64], dt: f64, out: &mut [f64]) -> Result<()> {
///         out[0] = x[0] + dt * x[1];
///         out[1] = x[1];
///         Ok(())
///     }
/// }
/// let mut out = [0.0; 2];
/// Cv.predict(&[1.0, 2.0], &[], &[], 0.5, &mut out).unwrap();
/// assert_eq!(out, [2.0, 2.0]);
/// ```
pub trait Process<T: Scalar> {
    /// State, parameter and input dimensions (fixed for the model's life).
    fn dims(&self) -> Dims;

    /// Writes `f(x, θ, u, Δt)` into `x_next` (length `n`).
    ///
    /// `x` has length `n`, `theta` length `p`, `u` length `inputs`; the
    /// filter checks these before calling.
    fn predict(&self, x: &[T], theta: &[T], u: &[T], dt: T, x_next: &mut [T]) -> Result<()>;
}

/// The state Jacobian `F = ∂f/∂x` (n × n) of a [`Process`].
pub trait ProcessJacobian<T: Scalar>: Process<T> {
    /// Writes `∂f/∂x` at `(x, θ, u, Δt)` into `f_x` (n × n, zeroed on entry).
    fn df_dx(&self, x: &[T], theta: &[T], u: &[T], dt: T, f_x: MatMut<'_, T>) -> Result<()>;
}

/// The parameter Jacobian `∂f/∂θ` (n × p) of a [`Process`] that also
/// has its state Jacobian (every filter that estimates parameters needs
/// both, and the fused [`predict_with_jacobians`](Self::predict_with_jacobians)
/// gives all three).
pub trait ProcessParamJacobian<T: Scalar>: ProcessJacobian<T> {
    /// Writes `∂f/∂θ` at `(x, θ, u, Δt)` into `f_theta` (n × p, zeroed on entry).
    fn df_dtheta(&self, x: &[T], theta: &[T], u: &[T], dt: T, f_theta: MatMut<'_, T>)
    -> Result<()>;

    /// The prediction and both process Jacobians at one point, in one
    /// call: `x_next = f(x, θ, u, Δt)`, `f_x = ∂f/∂x`, `f_theta = ∂f/∂θ`
    /// (both zeroed on entry, unless the model says it
    /// [writes every entry](Self::writes_every_jacobian_entry)).
    ///
    /// The dual EKF ([`DualExtendedKalmanFilter`](crate::DualExtendedKalmanFilter))
    /// calls this instead of the three methods. The default calls
    /// [`predict`](Process::predict), [`df_dx`](ProcessJacobian::df_dx) and
    /// [`df_dtheta`](Self::df_dtheta) in that order; override it when the
    /// three share work (a discretised model evaluates its integration
    /// stages once for all three). An override must give the values of the
    /// three methods (to rounding) and fail as they would.
    ///
    /// ```
    /// use kalman::{Dims, Process, ProcessJacobian, ProcessParamJacobian, Result};
    /// use kalman::faer::{Mat, MatMut};
    /// /// x' = θ x: all three share the product.
    /// struct Decay;
    /// impl Process<f64> for Decay {
    ///     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 0 } }
    ///     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
    ///         o[0] = th[0] * x[0];
    ///         Ok(())
    ///     }
    /// }
    /// impl ProcessJacobian<f64> for Decay {
    ///     fn df_dx(&self, _: &[f64], th: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
    ///         f[(0, 0)] = th[0];
    ///         Ok(())
    ///     }
    /// }
    /// impl ProcessParamJacobian<f64> for Decay {
    ///     fn df_dtheta(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
    ///         g[(0, 0)] = x[0];
    ///         Ok(())
    ///     }
    /// }
    /// let (mut x1, mut f, mut g) = ([0.0], Mat::<f64>::zeros(1, 1), Mat::<f64>::zeros(1, 1));
    /// Decay.predict_with_jacobians(&[2.0], &[0.5], &[], 1.0, &mut x1, f.as_mut(), g.as_mut())?;
    /// assert_eq!((x1[0], f[(0, 0)], g[(0, 0)]), (1.0, 0.5, 2.0));
    /// # Ok::<(), kalman::KalmanError>(())
    /// ```
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn predict_with_jacobians(
        &self,
        x: &[T],
        theta: &[T],
        u: &[T],
        dt: T,
        x_next: &mut [T],
        f_x: MatMut<'_, T>,
        f_theta: MatMut<'_, T>,
    ) -> Result<()> {
        self.predict(x, theta, u, dt, x_next)?;
        self.df_dx(x, theta, u, dt, f_x)?;
        self.df_dtheta(x, theta, u, dt, f_theta)
    }

    /// Whether [`predict_with_jacobians`](Self::predict_with_jacobians)
    /// writes every entry of `f_x` and `f_theta`, zeros included. The
    /// dual EKF then skips zeroing them before the call (at
    /// n = 16 that is 2 KiB of stores per step), and on entry they hold
    /// what the previous call left. The default, `false`, is always right;
    /// a model that says `true` and leaves an entry out gets that stale
    /// value in its Jacobian.
    ///
    /// ```
    /// use kalman::{Dims, Process, ProcessJacobian, ProcessParamJacobian, Result};
    /// use kalman::faer::MatMut;
    /// /// x' = θ x, 1 × 1: every entry is written.
    /// struct Decay;
    /// impl Process<f64> for Decay {
    ///     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 0 } }
    ///     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
    ///         o[0] = th[0] * x[0];
    ///         Ok(())
    ///     }
    /// }
    /// impl ProcessJacobian<f64> for Decay {
    ///     fn df_dx(&self, _: &[f64], th: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
    ///         f[(0, 0)] = th[0];
    ///         Ok(())
    ///     }
    /// }
    /// impl ProcessParamJacobian<f64> for Decay {
    ///     fn df_dtheta(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
    ///         g[(0, 0)] = x[0];
    ///         Ok(())
    ///     }
    ///     fn writes_every_jacobian_entry(&self) -> bool { true }
    /// }
    /// assert!(Decay.writes_every_jacobian_entry());
    /// ```
    fn writes_every_jacobian_entry(&self) -> bool {
        false
    }
}

/// The measurement model `y_k = h(x_k, θ)`.
pub trait Measurement<T: Scalar> {
    /// Number of measurement components `m`.
    fn measurement_dim(&self) -> usize;

    /// Writes `h(x, θ)` into `y` (length `m`).
    fn measure(&self, x: &[T], theta: &[T], y: &mut [T]) -> Result<()>;
}

/// The measurement Jacobian `H = ∂h/∂x` (m × n).
pub trait MeasurementJacobian<T: Scalar>: Measurement<T> {
    /// Writes `∂h/∂x` at `(x, θ)` into `h_x` (m × n, zeroed on entry).
    fn dh_dx(&self, x: &[T], theta: &[T], h_x: MatMut<'_, T>) -> Result<()>;
}

/// The measurement parameter Jacobian `∂h/∂θ` (m × p).
///
/// A model whose measurement does not depend on θ implements this with an
/// empty body (the output is zeroed on entry).
pub trait MeasurementParamJacobian<T: Scalar>: Measurement<T> {
    /// Writes `∂h/∂θ` at `(x, θ)` into `h_theta` (m × p, zeroed on entry).
    fn dh_dtheta(&self, x: &[T], theta: &[T], h_theta: MatMut<'_, T>) -> Result<()>;
}

/// The parameter process `θ_k|k-1 = f_θ(x_{k-1}, θ_{k-1}, u_k, Δt)`.
///
/// Parameters are constant by default ([`ConstantParameters`]); a model whose
/// parameters drift with the state (the rail model's paper Eq. 35) supplies
/// its own.
pub trait ParameterProcess<T: Scalar> {
    /// Writes the predicted parameters into `theta_next` (length `p`).
    fn predict_theta(
        &self,
        x: &[T],
        theta: &[T],
        u: &[T],
        dt: T,
        theta_next: &mut [T],
    ) -> Result<()>;

    /// Whether this process keeps the parameters as they are at every
    /// step (`θ_k|k-1 = θ_{k-1}`, paper Eq. 33: `∂f_θ/∂θ = I`,
    /// `∂f_θ/∂x = 0`). The dual EKF then skips both calls and
    /// forms `P_θ⁻ = P_θ + Q_θ` directly, the same values as `I P_θ Iᵀ + Q_θ`
    /// (products with exact ones and zeros). The default, `false`, is
    /// always right; a process that says `true` must predict exactly so.
    ///
    /// ```
    /// use kalman::{ConstantParameters, ParameterProcess};
    /// assert!(ParameterProcess::<f64>::is_constant(&ConstantParameters));
    /// ```
    fn is_constant(&self) -> bool {
        false
    }
}

/// The Jacobians of a [`ParameterProcess`].
pub trait ParameterProcessJacobian<T: Scalar>: ParameterProcess<T> {
    /// Writes `∂f_θ/∂θ` (p × p) into `d_theta` and `∂f_θ/∂x` (p × n) into
    /// `d_x`, both zeroed on entry.
    fn jacobians(
        &self,
        x: &[T],
        theta: &[T],
        u: &[T],
        dt: T,
        d_theta: MatMut<'_, T>,
        d_x: MatMut<'_, T>,
    ) -> Result<()>;
}

/// Constant parameters: `θ_k|k-1 = θ_{k-1}` (paper Eq. 33), the default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ConstantParameters;

impl<T: Scalar> ParameterProcess<T> for ConstantParameters {
    fn predict_theta(&self, _x: &[T], theta: &[T], _u: &[T], _dt: T, out: &mut [T]) -> Result<()> {
        out.copy_from_slice(theta);
        Ok(())
    }
    #[inline]
    fn is_constant(&self) -> bool {
        true
    }
}

impl<T: Scalar> ParameterProcessJacobian<T> for ConstantParameters {
    fn jacobians(
        &self,
        _x: &[T],
        _theta: &[T],
        _u: &[T],
        _dt: T,
        mut d_theta: MatMut<'_, T>,
        _d_x: MatMut<'_, T>,
    ) -> Result<()> {
        for i in 0..d_theta.nrows() {
            d_theta[(i, i)] = T::one();
        }
        Ok(())
    }
}

/// Everything a parameter-estimating filter needs from a model, as one trait
/// object-safe bundle (used by [`ModelConfig`](crate::ModelConfig)).
///
/// Implemented automatically for every type that implements the six traits.
pub trait Model<T: Scalar>:
    ProcessJacobian<T> + ProcessParamJacobian<T> + MeasurementJacobian<T> + MeasurementParamJacobian<T>
{
}

impl<T: Scalar, M> Model<T> for M where
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>
        + ?Sized
{
}

// Forwarding impls so that boxed and borrowed models (e.g. `Box<dyn Model<f64>>`
// built from a configuration file) plug into the generic filters.
macro_rules! forward_model_traits {
    ($($ptr:ty),*) => {$(
        impl<T: Scalar, M: Process<T> + ?Sized> Process<T> for $ptr {
            fn dims(&self) -> Dims { (**self).dims() }
            fn predict(&self, x: &[T], th: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
                (**self).predict(x, th, u, dt, out)
            }
        }
        impl<T: Scalar, M: ProcessJacobian<T> + ?Sized> ProcessJacobian<T> for $ptr {
            fn df_dx(&self, x: &[T], th: &[T], u: &[T], dt: T, out: MatMut<'_, T>) -> Result<()> {
                (**self).df_dx(x, th, u, dt, out)
            }
        }
        impl<T: Scalar, M: ProcessParamJacobian<T> + ?Sized> ProcessParamJacobian<T> for $ptr {
            fn df_dtheta(&self, x: &[T], th: &[T], u: &[T], dt: T, out: MatMut<'_, T>) -> Result<()> {
                (**self).df_dtheta(x, th, u, dt, out)
            }
            // The speed hints too: without them a boxed model would fall
            // back to the defaults (three calls, zeroing) silently.
            #[inline(always)]
            fn predict_with_jacobians(
                &self,
                x: &[T],
                th: &[T],
                u: &[T],
                dt: T,
                out: &mut [T],
                f_x: MatMut<'_, T>,
                f_theta: MatMut<'_, T>,
            ) -> Result<()> {
                (**self).predict_with_jacobians(x, th, u, dt, out, f_x, f_theta)
            }
            fn writes_every_jacobian_entry(&self) -> bool {
                (**self).writes_every_jacobian_entry()
            }
        }
        impl<T: Scalar, M: Measurement<T> + ?Sized> Measurement<T> for $ptr {
            fn measurement_dim(&self) -> usize { (**self).measurement_dim() }
            fn measure(&self, x: &[T], th: &[T], y: &mut [T]) -> Result<()> {
                (**self).measure(x, th, y)
            }
        }
        impl<T: Scalar, M: MeasurementJacobian<T> + ?Sized> MeasurementJacobian<T> for $ptr {
            fn dh_dx(&self, x: &[T], th: &[T], out: MatMut<'_, T>) -> Result<()> {
                (**self).dh_dx(x, th, out)
            }
        }
        impl<T: Scalar, M: MeasurementParamJacobian<T> + ?Sized> MeasurementParamJacobian<T> for $ptr {
            fn dh_dtheta(&self, x: &[T], th: &[T], out: MatMut<'_, T>) -> Result<()> {
                (**self).dh_dtheta(x, th, out)
            }
        }
        impl<T: Scalar, M: ParameterProcess<T> + ?Sized> ParameterProcess<T> for $ptr {
            fn predict_theta(&self, x: &[T], th: &[T], u: &[T], dt: T, out: &mut [T]) -> Result<()> {
                (**self).predict_theta(x, th, u, dt, out)
            }
            fn is_constant(&self) -> bool {
                (**self).is_constant()
            }
        }
        impl<T: Scalar, M: ParameterProcessJacobian<T> + ?Sized> ParameterProcessJacobian<T> for $ptr {
            fn jacobians(&self, x: &[T], th: &[T], u: &[T], dt: T, d_theta: MatMut<'_, T>, d_x: MatMut<'_, T>) -> Result<()> {
                (**self).jacobians(x, th, u, dt, d_theta, d_x)
            }
        }
    )*};
}

forward_model_traits!(Box<M>, &M, std::sync::Arc<M>);

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// x' = θ x with counters: which path the filter's call took.
    #[derive(Default)]
    struct Counting {
        separate: AtomicUsize,
        fused: AtomicUsize,
    }
    impl Process<f64> for Counting {
        fn dims(&self) -> Dims {
            Dims {
                states: 1,
                params: 1,
                inputs: 0,
            }
        }
        fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
            self.separate.fetch_add(1, Ordering::Relaxed);
            o[0] = th[0] * x[0];
            Ok(())
        }
    }
    impl ProcessJacobian<f64> for Counting {
        fn df_dx(
            &self,
            _: &[f64],
            th: &[f64],
            _: &[f64],
            _: f64,
            mut f: MatMut<'_, f64>,
        ) -> Result<()> {
            self.separate.fetch_add(1, Ordering::Relaxed);
            f[(0, 0)] = th[0];
            Ok(())
        }
    }
    impl ProcessParamJacobian<f64> for Counting {
        fn df_dtheta(
            &self,
            x: &[f64],
            _: &[f64],
            _: &[f64],
            _: f64,
            mut g: MatMut<'_, f64>,
        ) -> Result<()> {
            self.separate.fetch_add(1, Ordering::Relaxed);
            g[(0, 0)] = x[0];
            Ok(())
        }
        fn predict_with_jacobians(
            &self,
            x: &[f64],
            th: &[f64],
            _: &[f64],
            _: f64,
            o: &mut [f64],
            mut f: MatMut<'_, f64>,
            mut g: MatMut<'_, f64>,
        ) -> Result<()> {
            self.fused.fetch_add(1, Ordering::Relaxed);
            o[0] = th[0] * x[0];
            f[(0, 0)] = th[0];
            g[(0, 0)] = x[0];
            Ok(())
        }
        fn writes_every_jacobian_entry(&self) -> bool {
            true
        }
    }
    impl Measurement<f64> for Counting {
        fn measurement_dim(&self) -> usize {
            1
        }
        fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
            y[0] = x[0];
            Ok(())
        }
    }
    impl MeasurementJacobian<f64> for Counting {
        fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            h[(0, 0)] = 1.0;
            Ok(())
        }
    }
    impl MeasurementParamJacobian<f64> for Counting {
        fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> {
            Ok(())
        }
    }

    fn fused_call(m: &impl ProcessParamJacobian<f64>) -> (f64, f64, f64) {
        let (mut x1, mut f, mut g) = ([0.0], Mat::<f64>::zeros(1, 1), Mat::<f64>::zeros(1, 1));
        m.predict_with_jacobians(&[2.0], &[0.5], &[], 1.0, &mut x1, f.as_mut(), g.as_mut())
            .unwrap();
        (x1[0], f[(0, 0)], g[(0, 0)])
    }

    #[test]
    fn a_boxed_or_borrowed_model_keeps_its_fused_call_and_hints() {
        // Box<dyn Model>, as built from a configuration file, &M and Arc<M>:
        // each must reach the model's own fused call, not the default's
        // three calls, and report its own hints.
        let boxed: Box<dyn Model<f64>> = Box::new(Counting::default());
        assert_eq!(fused_call(&boxed), (1.0, 0.5, 2.0));
        assert!(boxed.writes_every_jacobian_entry());
        let plain = Counting::default();
        assert_eq!(fused_call(&&plain), (1.0, 0.5, 2.0));
        let shared = std::sync::Arc::new(Counting::default());
        assert_eq!(fused_call(&shared), (1.0, 0.5, 2.0));
        assert!(shared.writes_every_jacobian_entry());
        assert_eq!(
            (
                plain.fused.load(Ordering::Relaxed),
                plain.separate.load(Ordering::Relaxed)
            ),
            (1, 0)
        );
        assert_eq!(
            (
                shared.fused.load(Ordering::Relaxed),
                shared.separate.load(Ordering::Relaxed)
            ),
            (1, 0)
        );

        let constant: Box<dyn ParameterProcess<f64>> = Box::new(ConstantParameters);
        assert!(constant.is_constant());
        assert!(ParameterProcess::<f64>::is_constant(&&ConstantParameters));
    }
}
