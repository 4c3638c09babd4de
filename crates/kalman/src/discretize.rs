//! Continuous-time models and their discretisation.
//!
//! Many models are written as `ẋ = f_c(x, θ, u)`. Implement
//! [`ContinuousProcess`] (and its Jacobians) and wrap the model in [`Rk4`] or
//! [`Euler`]: the wrapper is a discrete [`Process`] whose Jacobians are the
//! *exact* derivatives of the discrete map (not of the continuous model), so
//! the filters linearise what they actually propagate. The input `u` is held
//! constant over the step.
//!
//! For one RK4 step of size h with stages `x₁ = x`, `x₂ = x + h/2 k₁`,
//! `x₃ = x + h/2 k₂`, `x₄ = x + h k₃` and `A_i = ∂f_c/∂x(x_i)`:
//!
//! ```text
//! J₁ = A₁, J₂ = A₂ (I + h/2 J₁), J₃ = A₃ (I + h/2 J₂), J₄ = A₄ (I + h J₃)
//! ∂x'/∂x = I + h/6 (J₁ + 2 J₂ + 2 J₃ + J₄)
//! ```
//!
//! and likewise for θ with `G_i = A_i · (stage increment)/∂θ + ∂f_c/∂θ(x_i)`.

use std::cell::RefCell;

use faer::{Accum, MatMut, MatRef};

use crate::linalg;
use crate::model::{Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian};
use crate::model::{Process, ProcessJacobian, ProcessParamJacobian};
use crate::{Result, Scalar};

/// A continuous-time process `ẋ = f_c(x, θ, u)`.
pub trait ContinuousProcess<T: Scalar> {
    /// State, parameter and input dimensions.
    fn dims(&self) -> Dims;
    /// Writes `f_c(x, θ, u)` into `dxdt`.
    fn derivative(&self, x: &[T], theta: &[T], u: &[T], dxdt: &mut [T]) -> Result<()>;
}

/// `∂f_c/∂x` (n × n) of a [`ContinuousProcess`].
pub trait ContinuousJacobian<T: Scalar>: ContinuousProcess<T> {
    /// Writes `∂f_c/∂x` into `a` (zeroed on entry).
    fn dfc_dx(&self, x: &[T], theta: &[T], u: &[T], a: MatMut<'_, T>) -> Result<()>;
}

/// `∂f_c/∂θ` (n × p) of a [`ContinuousProcess`].
pub trait ContinuousParamJacobian<T: Scalar>: ContinuousProcess<T> {
    /// Writes `∂f_c/∂θ` into `b` (zeroed on entry).
    fn dfc_dtheta(&self, x: &[T], theta: &[T], u: &[T], b: MatMut<'_, T>) -> Result<()>;
}

/// RK4's buffers, column-major `Vec`s (not faer matrices, whose columns may
/// be padded), so that the Jacobian recursion runs over contiguous columns.
#[derive(Debug, Clone)]
struct Scratch<T> {
    xs: Vec<T>,
    k: [Vec<T>; 4],
    /// `∂f_c/∂x` at the stage (n × n).
    a: Vec<T>,
    /// `∂f_c/∂θ` at the stage (n × p).
    b: Vec<T>,
    /// `J_{i−1}`, `J_i` and `Σ w_i J_i` (n × n).
    j_prev: Vec<T>,
    j_cur: Vec<T>,
    j_sum: Vec<T>,
    /// `G_{i−1}`, `G_i` and `Σ w_i G_i` over the active parameter columns
    /// only (n × `na`, column q for parameter `cols[q]`).
    g_prev: Vec<T>,
    g_cur: Vec<T>,
    g_sum: Vec<T>,
    /// The parameters whose column of `∂f_c/∂θ` was non-zero at some stage
    /// so far (first `na`), and a flag per parameter.
    cols: Vec<usize>,
    seen: Vec<bool>,
    /// Whether `b` is all zero (between calls that succeeded: only the
    /// active columns are written, and they are cleared at the end).
    b_zero: bool,
}

impl<T: Scalar> Scratch<T> {
    fn new(n: usize, p: usize) -> Self {
        Self {
            xs: vec![T::zero(); n],
            k: std::array::from_fn(|_| vec![T::zero(); n]),
            a: vec![T::zero(); n * n],
            b: vec![T::zero(); n * p],
            j_prev: vec![T::zero(); n * n],
            j_cur: vec![T::zero(); n * n],
            j_sum: vec![T::zero(); n * n],
            g_prev: vec![T::zero(); n * p],
            g_cur: vec![T::zero(); n * p],
            g_sum: vec![T::zero(); n * p],
            cols: vec![0; p],
            seen: vec![false; p],
            b_zero: false,
        }
    }
}

/// Above this many states the RK4 Jacobian products go to faer's blocked
/// `matmul`; at and below it a plain loop, which at the sizes of the
/// fixed-size filters costs a fraction of `matmul`'s set-up and skips the
/// zero entries of the sparse first-stage sensitivities.
const PLAIN_PRODUCT_MAX_STATES: usize = 48;

/// `out[:, j] += α a b[:, j]` for the `cols` columns of `b` (n × n `a`,
/// column-major, columns of length n), or faer's `matmul` for large n.
///
/// The plain loop runs as AVX2 code where the CPU has it (a default build
/// targets SSE2, two `f64` per vector); it has no fused multiply–adds, so
/// both copies give the same bits.
fn mul_add<T: Scalar>(out: &mut [T], a: &[T], b: &[T], n: usize, cols: usize, alpha: T) {
    if n == 0 || cols == 0 {
        return;
    }
    if n > PLAIN_PRODUCT_MAX_STATES {
        linalg::mul(
            MatMut::from_column_major_slice_mut(&mut out[..n * cols], n, cols),
            Accum::Add,
            MatRef::from_column_major_slice(&a[..n * n], n, n),
            MatRef::from_column_major_slice(&b[..n * cols], n, cols),
            alpha,
        );
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above).
        unsafe { mul_add_avx2(out, a, b, n, cols, alpha) };
        return;
    }
    mul_add_plain(out, a, b, n, cols, alpha);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn mul_add_avx2<T: Scalar>(out: &mut [T], a: &[T], b: &[T], n: usize, cols: usize, alpha: T) {
    mul_add_plain(out, a, b, n, cols, alpha);
}

/// Column `k` of the column-major `a` with columns of length `n` (a
/// function, not a closure, so that it is compiled into the AVX2 copy).
#[inline(always)]
fn column<T>(a: &[T], n: usize, k: usize) -> &[T] {
    &a[k * n..(k + 1) * n]
}

/// The plain loop of [`mul_add`]: per column of `b`, its non-zero entries
/// only (an exact zero adds nothing; a NaN or infinity is not zero and
/// still propagates), their columns of `a` added four at a time with each
/// element of `out` held in a register over the four (the additions in the
/// order of k, as one at a time). The first stage's sensitivities are
/// sparse (`∂f_c/∂θ` itself), and a register-blocked dense loop measured
/// slower at n = 18 (its rows do not split into whole vectors).
#[inline(always)]
fn mul_add_plain<T: Scalar>(out: &mut [T], a: &[T], b: &[T], n: usize, cols: usize, alpha: T) {
    // 64 entries, indexed modulo 64: `m < n ≤ 48` always, and the mask
    // spares the bounds check in the compaction loop.
    const _: () = assert!(PLAIN_PRODUCT_MAX_STATES <= 64);
    let mut ks = [0usize; 64];
    let mut cs = [T::zero(); 64];
    for (oc, bc) in out.chunks_exact_mut(n).zip(b.chunks_exact(n)).take(cols) {
        // Branch-free compaction (the pattern of zeros is irregular, and a
        // branch per entry mispredicts): every entry is written at `m`,
        // which moves on past the non-zero ones only.
        let mut m = 0;
        for (k, &bv) in bc.iter().enumerate() {
            ks[m & 63] = k;
            cs[m & 63] = alpha * bv;
            m += usize::from(bv != T::zero());
        }
        let mut q = 0;
        while q + 4 <= m {
            let (a0, a1, a2, a3) = (
                column(a, n, ks[q]),
                column(a, n, ks[q + 1]),
                column(a, n, ks[q + 2]),
                column(a, n, ks[q + 3]),
            );
            let (c0, c1, c2, c3) = (cs[q], cs[q + 1], cs[q + 2], cs[q + 3]);
            for ((((o, &x0), &x1), &x2), &x3) in oc.iter_mut().zip(a0).zip(a1).zip(a2).zip(a3) {
                let mut v = *o;
                v += c0 * x0;
                v += c1 * x1;
                v += c2 * x2;
                v += c3 * x3;
                *o = v;
            }
            q += 4;
        }
        for (&k, &c) in ks[q..m].iter().zip(&cs[q..m]) {
            for (o, &x) in oc.iter_mut().zip(column(a, n, k)) {
                *o += c * x;
            }
        }
    }
}

/// The classical fourth-order Runge–Kutta discretisation of a continuous
/// model, with exact Jacobians of the discrete map.
///
/// Measurement traits are forwarded, so a model that implements both its
/// continuous dynamics and its measurement plugs straight into a filter.
///
/// ```
/// use kalman::discretize::{ContinuousJacobian, ContinuousProcess, Rk4};
/// use kalman::{Dims, Process, ProcessJacobian, Result};
/// use kalman::faer::{Mat, MatMut};
/// /// ẋ = −x
/// struct Decay;
/// impl ContinuousProcess<f64> for Decay {
///     fn dims(&self) -> Dims { Dims::states(1) }
///     fn derivative(&self, x: &[f64], _: &[f64], _: &[f64], d: &mut [f64]) -> Result<()> {
///         d[0] = -x[0];
///         Ok(())
///     }
/// }
/// impl ContinuousJacobian<f64> for Decay {
///     fn dfc_dx(&self, _: &[f64], _: &[f64], _: &[f64], mut a: MatMut<'_, f64>) -> Result<()> {
///         a[(0, 0)] = -1.0;
///         Ok(())
///     }
/// }
/// let model = Rk4::new(Decay);
/// let mut x = [0.0];
/// model.predict(&[1.0], &[], &[], 0.1, &mut x).unwrap();
/// assert!((x[0] - (-0.1f64).exp()).abs() < 1e-7);
/// let mut f = Mat::<f64>::zeros(1, 1);
/// model.df_dx(&[1.0], &[], &[], 0.1, f.as_mut()).unwrap();
/// assert!((f[(0, 0)] - x[0]).abs() < 1e-15); // linear: F = x'/x
/// ```
#[derive(Debug, Clone)]
pub struct Rk4<T, M> {
    model: M,
    scratch: RefCell<Scratch<T>>,
}

/// The explicit Euler discretisation `x' = x + h f_c(x, θ, u)` (the paper's
/// Eqs. 15–16), with `∂x'/∂x = I + h ∂f_c/∂x` and `∂x'/∂θ = h ∂f_c/∂θ`.
#[derive(Debug, Clone)]
pub struct Euler<T, M> {
    model: M,
    _scalar: std::marker::PhantomData<T>,
}

impl<T: Scalar, M: ContinuousProcess<T>> Euler<T, M> {
    /// Wraps a continuous model.
    pub fn new(model: M) -> Self {
        Self {
            model,
            _scalar: std::marker::PhantomData,
        }
    }
}

impl<T: Scalar, M: ContinuousProcess<T>> Rk4<T, M> {
    /// Wraps a continuous model.
    pub fn new(model: M) -> Self {
        let d = model.dims();
        Self {
            scratch: RefCell::new(Scratch::new(d.states, d.params)),
            model,
        }
    }
}

macro_rules! wrapper_common {
    ($name:ident) => {
        impl<T, M> $name<T, M> {
            /// The continuous model.
            pub fn inner(&self) -> &M {
                &self.model
            }
        }

        impl<T: Scalar, M: Measurement<T>> Measurement<T> for $name<T, M> {
            fn measurement_dim(&self) -> usize {
                self.model.measurement_dim()
            }
            fn measure(&self, x: &[T], theta: &[T], y: &mut [T]) -> Result<()> {
                self.model.measure(x, theta, y)
            }
        }

        impl<T: Scalar, M: MeasurementJacobian<T>> MeasurementJacobian<T> for $name<T, M> {
            fn dh_dx(&self, x: &[T], theta: &[T], h: MatMut<'_, T>) -> Result<()> {
                self.model.dh_dx(x, theta, h)
            }
        }

        impl<T: Scalar, M: MeasurementParamJacobian<T>> MeasurementParamJacobian<T>
            for $name<T, M>
        {
            fn dh_dtheta(&self, x: &[T], theta: &[T], h: MatMut<'_, T>) -> Result<()> {
                self.model.dh_dtheta(x, theta, h)
            }
        }
    };
}

wrapper_common!(Rk4);
wrapper_common!(Euler);

/// `out = a + c·b` element-wise.
fn axpy<T: Scalar>(out: &mut [T], a: &[T], c: T, b: &[T]) {
    for ((o, ai), bi) in out.iter_mut().zip(a).zip(b) {
        *o = *ai + c * *bi;
    }
}

impl<T: Scalar, M: ContinuousProcess<T>> Rk4<T, M> {
    /// Fills the four stage derivatives `k` for a step of size h.
    fn stages(&self, s: &mut Scratch<T>, x: &[T], theta: &[T], u: &[T], h: T) -> Result<()> {
        let half = h * T::lit(0.5);
        let Scratch { xs, k, .. } = s;
        let [k1, k2, k3, k4] = k;
        self.model.derivative(x, theta, u, k1)?;
        axpy(xs, x, half, k1);
        self.model.derivative(xs, theta, u, k2)?;
        axpy(xs, x, half, k2);
        self.model.derivative(xs, theta, u, k3)?;
        axpy(xs, x, h, k3);
        self.model.derivative(xs, theta, u, k4)
    }

    /// Stage state i (0-based) from the stage derivatives.
    fn stage_state(s: &mut Scratch<T>, x: &[T], i: usize, h: T) {
        let c = [T::zero(), T::lit(0.5), T::lit(0.5), T::one()][i] * h;
        if i == 0 {
            s.xs.copy_from_slice(x);
        } else {
            let Scratch { xs, k, .. } = s;
            axpy(xs, x, c, &k[i - 1]);
        }
    }
}

impl<T: Scalar, M: ContinuousProcess<T>> Process<T> for Rk4<T, M> {
    fn dims(&self) -> Dims {
        self.model.dims()
    }
    fn predict(&self, x: &[T], theta: &[T], u: &[T], h: T, out: &mut [T]) -> Result<()> {
        let s = &mut *self.scratch.borrow_mut();
        self.stages(s, x, theta, u, h)?;
        let sixth = h / T::lit(6.0);
        let two = T::lit(2.0);
        let [k1, k2, k3, k4] = &s.k;
        for i in 0..x.len() {
            out[i] = x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
        }
        Ok(())
    }
}

/// What one pass of [`Rk4::jacobians`] computes besides the stages.
struct Wanted<'a, T> {
    x_next: Option<&'a mut [T]>,
    f_x: Option<MatMut<'a, T>>,
    f_theta: Option<MatMut<'a, T>>,
}

impl<T: Scalar, M: ContinuousJacobian<T>> Rk4<T, M> {
    /// The stages and, as wanted, the map, `∂x'/∂x` and `∂x'/∂θ` in one
    /// pass (module docs for the recursion); `dfc_dtheta` is the model's
    /// `∂f_c/∂θ` (never called unless `f_theta` is wanted).
    ///
    /// Only the parameter columns that are non-zero in some stage's
    /// `∂f_c/∂θ` are propagated: `G_i = A_i (c h G_{i−1}) + B_i` keeps a
    /// column zero as long as every `B` so far is zero there, so the other
    /// columns of `∂x'/∂θ` are exactly zero and are not written (the caller
    /// zeroes them). A model that depends on a few parameters at a time (a
    /// tabulated function's nearby knots) then pays for those alone.
    #[allow(clippy::too_many_arguments)]
    fn jacobians(
        &self,
        s: &mut Scratch<T>,
        x: &[T],
        theta: &[T],
        u: &[T],
        h: T,
        mut want: Wanted<'_, T>,
        mut dfc_dtheta: impl FnMut(&[T], MatMut<'_, T>) -> Result<()>,
    ) -> Result<()> {
        let (n, p) = (x.len(), theta.len());
        let want_x = want.f_x.is_some();
        let want_theta = want.f_theta.is_some();
        // Stage step factors c_i (x_{i+1} = x + c_i h k_i) and weights w_i.
        let c = [T::lit(0.5), T::lit(0.5), T::one()];
        let w = [T::one(), T::lit(2.0), T::lit(2.0), T::one()];
        let mut na = 0;
        s.seen.fill(false);
        if want_theta {
            if !s.b_zero {
                s.b.fill(T::zero());
            }
            // Until the end: a failed call leaves `b` as the model wrote it.
            s.b_zero = false;
        }
        for i in 0..4 {
            Self::stage_state(s, x, i, h);
            // The last stage's derivative enters the map only.
            if i < 3 || want.x_next.is_some() {
                self.model.derivative(&s.xs, theta, u, &mut s.k[i])?;
            }
            // A_1 enters J alone; A_2..A_4 both recursions.
            let need_a = want_x || i > 0;
            if need_a {
                s.a.fill(T::zero());
                self.model.dfc_dx(
                    &s.xs,
                    theta,
                    u,
                    MatMut::from_column_major_slice_mut(&mut s.a, n, n),
                )?;
            }
            let ch = if i > 0 { c[i - 1] * h } else { T::zero() };
            if want_x {
                // J_i = A_i (I + c h J_{i−1}) = A_i + c h A_i J_{i−1}
                s.j_cur.copy_from_slice(&s.a);
                if i > 0 {
                    mul_add(&mut s.j_cur, &s.a, &s.j_prev, n, n, ch);
                }
                if i == 0 {
                    s.j_sum.copy_from_slice(&s.j_cur);
                } else {
                    for (sv, &jv) in s.j_sum.iter_mut().zip(&s.j_cur) {
                        *sv += w[i] * jv;
                    }
                }
                std::mem::swap(&mut s.j_prev, &mut s.j_cur);
            }
            if want_theta {
                // `b` is zero but for the active columns of earlier stages
                // (every other column was found zero).
                for &j in &s.cols[..na] {
                    s.b[j * n..(j + 1) * n].fill(T::zero());
                }
                dfc_dtheta(&s.xs, MatMut::from_column_major_slice_mut(&mut s.b, n, p))?;
                // Columns non-zero for the first time: their G and sum so
                // far are zero. (A fold, not `any`: no branch per entry.)
                for (j, bc) in s.b.chunks_exact(n).enumerate() {
                    if !s.seen[j] && bc.iter().fold(false, |nz, &v| nz | (v != T::zero())) {
                        s.seen[j] = true;
                        s.cols[na] = j;
                        s.g_prev[na * n..(na + 1) * n].fill(T::zero());
                        s.g_sum[na * n..(na + 1) * n].fill(T::zero());
                        na += 1;
                    }
                }
                // G_i = A_i (c h G_{i−1}) + ∂f_c/∂θ(x_i)
                for (q, gc) in s.g_cur.chunks_exact_mut(n).take(na).enumerate() {
                    let j = s.cols[q];
                    gc.copy_from_slice(&s.b[j * n..(j + 1) * n]);
                }
                if i > 0 {
                    mul_add(&mut s.g_cur, &s.a, &s.g_prev, n, na, ch);
                }
                for (sv, &gv) in s.g_sum[..na * n].iter_mut().zip(&s.g_cur[..na * n]) {
                    *sv += w[i] * gv;
                }
                std::mem::swap(&mut s.g_prev, &mut s.g_cur);
            }
        }
        let sixth = h / T::lit(6.0);
        if let Some(out) = want.x_next.as_deref_mut() {
            let two = T::lit(2.0);
            let [k1, k2, k3, k4] = &s.k;
            for i in 0..n {
                out[i] = x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
            }
        }
        if let Some(f) = want.f_x.as_mut() {
            for jj in 0..n {
                for ii in 0..n {
                    let id = if ii == jj { T::one() } else { T::zero() };
                    f[(ii, jj)] = id + sixth * s.j_sum[jj * n + ii];
                }
            }
        }
        if let Some(g) = want.f_theta.as_mut() {
            for (q, sc) in s.g_sum.chunks_exact(n).take(na).enumerate() {
                let j = s.cols[q];
                for (ii, &v) in sc.iter().enumerate() {
                    g[(ii, j)] = sixth * v;
                }
                s.b[j * n..(j + 1) * n].fill(T::zero());
            }
            s.b_zero = true;
        }
        Ok(())
    }
}

impl<T: Scalar, M: ContinuousJacobian<T>> ProcessJacobian<T> for Rk4<T, M> {
    fn df_dx(&self, x: &[T], theta: &[T], u: &[T], h: T, f: MatMut<'_, T>) -> Result<()> {
        let s = &mut *self.scratch.borrow_mut();
        let want = Wanted {
            x_next: None,
            f_x: Some(f),
            f_theta: None,
        };
        self.jacobians(s, x, theta, u, h, want, |_, _| Ok(()))
    }
}

impl<T: Scalar, M: ContinuousJacobian<T> + ContinuousParamJacobian<T>> ProcessParamJacobian<T>
    for Rk4<T, M>
{
    fn df_dtheta(&self, x: &[T], theta: &[T], u: &[T], h: T, g: MatMut<'_, T>) -> Result<()> {
        let s = &mut *self.scratch.borrow_mut();
        let want = Wanted {
            x_next: None,
            f_x: None,
            f_theta: Some(g),
        };
        self.jacobians(s, x, theta, u, h, want, |xs, b| {
            self.model.dfc_dtheta(xs, theta, u, b)
        })
    }

    /// The map and both Jacobians from one evaluation of the stages: four
    /// calls each of `derivative`, `dfc_dx` and `dfc_dtheta` instead of
    /// twelve, seven and four for the three methods in turn, with the same
    /// values (the same recursion; `predict`'s map bit for bit).
    fn predict_with_jacobians(
        &self,
        x: &[T],
        theta: &[T],
        u: &[T],
        h: T,
        x_next: &mut [T],
        f_x: MatMut<'_, T>,
        f_theta: MatMut<'_, T>,
    ) -> Result<()> {
        let s = &mut *self.scratch.borrow_mut();
        let want = Wanted {
            x_next: Some(x_next),
            f_x: Some(f_x),
            f_theta: Some(f_theta),
        };
        self.jacobians(s, x, theta, u, h, want, |xs, b| {
            self.model.dfc_dtheta(xs, theta, u, b)
        })
    }
}

impl<T: Scalar, M: ContinuousProcess<T>> Process<T> for Euler<T, M> {
    fn dims(&self) -> Dims {
        self.model.dims()
    }
    fn predict(&self, x: &[T], theta: &[T], u: &[T], h: T, out: &mut [T]) -> Result<()> {
        self.model.derivative(x, theta, u, out)?;
        for (o, xi) in out.iter_mut().zip(x) {
            *o = *xi + h * *o;
        }
        Ok(())
    }
}

impl<T: Scalar, M: ContinuousJacobian<T>> ProcessJacobian<T> for Euler<T, M> {
    fn df_dx(&self, x: &[T], theta: &[T], u: &[T], h: T, mut f: MatMut<'_, T>) -> Result<()> {
        self.model.dfc_dx(x, theta, u, f.as_mut())?;
        let n = x.len();
        for j in 0..n {
            for i in 0..n {
                let id = if i == j { T::one() } else { T::zero() };
                f[(i, j)] = id + h * f[(i, j)];
            }
        }
        Ok(())
    }
}

impl<T: Scalar, M: ContinuousJacobian<T> + ContinuousParamJacobian<T>> ProcessParamJacobian<T>
    for Euler<T, M>
{
    fn df_dtheta(&self, x: &[T], theta: &[T], u: &[T], h: T, mut g: MatMut<'_, T>) -> Result<()> {
        self.model.dfc_dtheta(x, theta, u, g.as_mut())?;
        for j in 0..g.ncols() {
            for i in 0..g.nrows() {
                g[(i, j)] = h * g[(i, j)];
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jacobian_check::{Tolerance, check_process_jacobian, check_process_param_jacobian};
    use proptest::prelude::*;

    /// A damped nonlinear oscillator with two parameters, to exercise every
    /// term of the RK4 Jacobian recursion.
    struct Duffing;
    impl ContinuousProcess<f64> for Duffing {
        fn dims(&self) -> Dims {
            Dims {
                states: 2,
                params: 2,
                inputs: 1,
            }
        }
        fn derivative(&self, x: &[f64], th: &[f64], u: &[f64], d: &mut [f64]) -> Result<()> {
            d[0] = x[1];
            d[1] = -th[0] * x[0] - th[1] * x[0].powi(3) - 0.3 * x[1] + u[0];
            Ok(())
        }
    }
    impl ContinuousJacobian<f64> for Duffing {
        fn dfc_dx(&self, x: &[f64], th: &[f64], _: &[f64], mut a: MatMut<'_, f64>) -> Result<()> {
            a[(0, 1)] = 1.0;
            a[(1, 0)] = -th[0] - 3.0 * th[1] * x[0] * x[0];
            a[(1, 1)] = -0.3;
            Ok(())
        }
    }
    impl ContinuousParamJacobian<f64> for Duffing {
        fn dfc_dtheta(
            &self,
            x: &[f64],
            _: &[f64],
            _: &[f64],
            mut b: MatMut<'_, f64>,
        ) -> Result<()> {
            b[(1, 0)] = -x[0];
            b[(1, 1)] = -x[0].powi(3);
            Ok(())
        }
    }

    #[test]
    fn rk4_and_euler_jacobians_match_finite_differences() {
        let (x, th, u) = ([0.7, -1.2], [2.0, 0.5], [0.4]);
        for h in [1e-3, 0.05, 0.3] {
            let tol = Tolerance {
                abs: 1e-8,
                rel: 1e-6,
            };
            let rk = Rk4::new(Duffing);
            assert!(
                check_process_jacobian(&rk, &x, &th, &u, h, tol)
                    .unwrap()
                    .passed()
            );
            assert!(
                check_process_param_jacobian(&rk, &x, &th, &u, h, tol)
                    .unwrap()
                    .passed()
            );
            let eu = Euler::new(Duffing);
            assert!(
                check_process_jacobian(&eu, &x, &th, &u, h, tol)
                    .unwrap()
                    .passed()
            );
            assert!(
                check_process_param_jacobian(&eu, &x, &th, &u, h, tol)
                    .unwrap()
                    .passed()
            );
        }
    }

    /// RK4 on ẋ = a x reproduces the fourth-order Taylor polynomial of e^{ah}.
    #[test]
    fn rk4_is_fourth_order_taylor_for_linear_decay() {
        struct Lin;
        impl ContinuousProcess<f64> for Lin {
            fn dims(&self) -> Dims {
                Dims::states(1)
            }
            fn derivative(&self, x: &[f64], _: &[f64], _: &[f64], d: &mut [f64]) -> Result<()> {
                d[0] = -2.0 * x[0];
                Ok(())
            }
        }
        let mut out = [0.0];
        Rk4::new(Lin)
            .predict(&[1.0], &[], &[], 0.1, &mut out)
            .unwrap();
        let z: f64 = -0.2;
        let taylor = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((out[0] - taylor).abs() < 1e-15);
    }

    /// A chain of `n` states driven by a table of `knots` values on a
    /// uniform grid in `x_{n−1}` (piecewise linear: two knots per point,
    /// so the active columns of `∂f_c/∂θ` move between the RK4 stages) and
    /// by a scale on `x_1`, the last parameter (active everywhere); the
    /// chain couples every state, so the sensitivities fill every row.
    struct Table {
        n: usize,
        knots: usize,
        /// Whether `derivative` fails at a stage whose `x_{n−1}` exceeds 1.
        fail_above_one: bool,
    }

    impl Table {
        fn locate(&self, y: f64) -> (usize, f64) {
            let t = (y + 1.0) / 2.0 * (self.knots - 1) as f64;
            let k = (t.floor().max(0.0) as usize).min(self.knots - 2);
            (k, t - k as f64)
        }
        fn spacing(&self) -> f64 {
            2.0 / (self.knots - 1) as f64
        }
    }

    impl ContinuousProcess<f64> for Table {
        fn dims(&self) -> Dims {
            Dims {
                states: self.n,
                params: self.knots + 1,
                inputs: 1,
            }
        }
        fn derivative(&self, x: &[f64], th: &[f64], u: &[f64], d: &mut [f64]) -> Result<()> {
            let n = self.n;
            if self.fail_above_one && x[n - 1] > 1.0 {
                return Err(crate::KalmanError::NonFinite {
                    what: "test model state",
                    index: n - 1,
                });
            }
            for i in 0..n {
                d[i] = -x[i] + 0.3 * x[(i + 1) % n] - 0.1 * x[(i + 2) % n];
            }
            let (k, w) = self.locate(x[n - 1]);
            d[0] += (1.0 - w) * th[k] + w * th[k + 1] + th[self.knots] * x[1] + u[0];
            Ok(())
        }
    }

    impl ContinuousJacobian<f64> for Table {
        fn dfc_dx(&self, x: &[f64], th: &[f64], _: &[f64], mut a: MatMut<'_, f64>) -> Result<()> {
            let n = self.n;
            for i in 0..n {
                a[(i, i)] += -1.0;
                a[(i, (i + 1) % n)] += 0.3;
                a[(i, (i + 2) % n)] += -0.1;
            }
            let (k, _) = self.locate(x[n - 1]);
            a[(0, n - 1)] += (th[k + 1] - th[k]) / self.spacing();
            a[(0, 1)] += th[self.knots];
            Ok(())
        }
    }

    impl ContinuousParamJacobian<f64> for Table {
        fn dfc_dtheta(
            &self,
            x: &[f64],
            _: &[f64],
            _: &[f64],
            mut b: MatMut<'_, f64>,
        ) -> Result<()> {
            let (k, w) = self.locate(x[self.n - 1]);
            b[(0, k)] = 1.0 - w;
            b[(0, k + 1)] = w;
            b[(0, self.knots)] = x[1];
            Ok(())
        }
    }

    /// The RK4 Jacobians by the recursion of the module docs over every
    /// column, with faer's products: the dense computation that the
    /// active-column one must reproduce.
    fn dense_rk4_jacobians(
        m: &Table,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        h: f64,
    ) -> (faer::Mat<f64>, faer::Mat<f64>) {
        use faer::Mat;
        let (n, p) = (m.n, m.knots + 1);
        let mut k = vec![vec![0.0; n]; 4];
        let mut xs = x.to_vec();
        let c = [0.0, 0.5, 0.5, 1.0];
        let w = [1.0, 2.0, 2.0, 1.0];
        let (mut j, mut g) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, p));
        let (mut fx, mut ft) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, p));
        for i in 0..4 {
            if i > 0 {
                for r in 0..n {
                    xs[r] = x[r] + c[i] * h * k[i - 1][r];
                }
            }
            m.derivative(&xs, th, u, &mut k[i]).unwrap();
            let mut a = Mat::<f64>::zeros(n, n);
            m.dfc_dx(&xs, th, u, a.as_mut()).unwrap();
            let mut b = Mat::<f64>::zeros(n, p);
            m.dfc_dtheta(&xs, th, u, b.as_mut()).unwrap();
            let (jn, gn) = if i == 0 {
                (a.clone(), b)
            } else {
                (&a + (c[i] * h) * (&a * &j), b + (c[i] * h) * (&a * &g))
            };
            fx += w[i] * &jn;
            ft += w[i] * &gn;
            (j, g) = (jn, gn);
        }
        let eye = Mat::<f64>::identity(n, n);
        (&eye + (h / 6.0) * fx, (h / 6.0) * ft)
    }

    fn assert_close(what: &str, a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) {
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                let (x, y) = (a[(i, j)], b[(i, j)]);
                assert!(
                    (x - y).abs() <= 1e-12 * y.abs().max(1.0),
                    "{what} ({i}, {j}): {x} against {y}"
                );
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// `∂x'/∂θ` over the active columns equals the dense recursion to
        /// rounding, and is exactly zero in the other columns; the fused
        /// call equals the three methods bit for bit; at n = 3 (the plain
        /// products) and n = 60 (faer's).
        #[test]
        fn active_columns_are_the_dense_sensitivities(
            x in prop::collection::vec(-0.9..0.9f64, 60),
            th in prop::collection::vec(-2.0..2.0f64, 13),
            u in -1.0..1.0f64,
            h in prop_oneof![Just(1e-3), 0.01..0.4f64],
            large in any::<bool>(),
        ) {
            use faer::Mat;
            let n = if large { 60 } else { 3 };
            let m = Table { n, knots: 12, fail_above_one: false };
            let (x, u) = (&x[..n], [u]);
            let (fx_ref, ft_ref) = dense_rk4_jacobians(&m, x, &th, &u, h);
            let rk = Rk4::new(m);
            // Twice: the second call starts from the scratch the first left.
            for _ in 0..2 {
                let (mut fx, mut ft) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, 13));
                rk.df_dx(x, &th, &u, h, fx.as_mut()).unwrap();
                rk.df_dtheta(x, &th, &u, h, ft.as_mut()).unwrap();
                assert_close("df/dx", fx.as_ref(), fx_ref.as_ref());
                assert_close("df/dtheta", ft.as_ref(), ft_ref.as_ref());
                for jj in 0..13 {
                    if (0..n).all(|i| ft_ref[(i, jj)] == 0.0) {
                        prop_assert!((0..n).all(|i| ft[(i, jj)] == 0.0));
                    }
                }
                let mut next = vec![0.0; n];
                rk.predict(x, &th, &u, h, &mut next).unwrap();
                let (mut xf, mut fxf, mut ftf) =
                    (vec![0.0; n], Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, 13));
                rk.predict_with_jacobians(x, &th, &u, h, &mut xf, fxf.as_mut(), ftf.as_mut())
                    .unwrap();
                prop_assert_eq!(xf, next);
                prop_assert!(fxf == fx && ftf == ft, "fused Jacobians differ");
            }
        }
    }

    /// A call that fails in a later stage (its ∂f_c/∂θ buffer holds what
    /// the model wrote) does not leak into the next call.
    #[test]
    fn a_failed_call_leaves_no_stale_columns() {
        use faer::Mat;
        let m = Table {
            n: 3,
            knots: 12,
            fail_above_one: true,
        };
        let th: Vec<f64> = (0..13).map(|i| 0.1 * i as f64 - 0.4).collect();
        // x_2 = 0.99 and a fast rise: a later stage passes 1 and fails.
        let (bad, good) = ([5.0, -3.0, 0.99], [0.1, 0.2, -0.5]);
        let (fx_ref, ft_ref) = dense_rk4_jacobians(&m, &good, &th, &[0.0], 0.05);
        let rk = Rk4::new(m);
        let (mut x1, mut fx, mut ft) = (vec![0.0; 3], Mat::zeros(3, 3), Mat::zeros(3, 13));
        assert!(
            rk.predict_with_jacobians(&bad, &th, &[50.0], 0.5, &mut x1, fx.as_mut(), ft.as_mut())
                .is_err()
        );
        let (mut fx, mut ft) = (Mat::<f64>::zeros(3, 3), Mat::<f64>::zeros(3, 13));
        rk.predict_with_jacobians(&good, &th, &[0.0], 0.05, &mut x1, fx.as_mut(), ft.as_mut())
            .unwrap();
        assert_close("df/dx", fx.as_ref(), fx_ref.as_ref());
        assert_close("df/dtheta", ft.as_ref(), ft_ref.as_ref());
    }
}
