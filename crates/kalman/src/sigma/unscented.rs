//! Wan & van der Merwe's scaled unscented transform: the sigma points and
//! their weights (FilterPy's `MerweScaledSigmaPoints`).

use faer::{Mat, MatMut, MatRef};

use crate::error::{check_dim, check_finite};
use crate::linalg::CholeskyScratch;
use crate::{KalmanError, Result, Scalar};

/// The `2n + 1` scaled sigma points of an `n`-dimensional Gaussian and their
/// weights (Wan & van der Merwe 2000, "The unscented Kalman filter for
/// nonlinear estimation", the scaled sigma points):
///
/// ```text
/// λ    = α² (n + κ) − n
/// χ₀   = x,   χ_k = x + (√((n + λ) P))_k,   χ_{n+k} = x − (√((n + λ) P))_k,   k = 1..n
/// W₀ᵐ  = λ / (n + λ),   W₀ᶜ = λ / (n + λ) + 1 − α² + β,   W_kᵐ = W_kᶜ = 1 / (2 (n + λ))
/// ```
///
/// `(√A)_k` is column k of the lower Cholesky factor `L` of `A = L Lᵀ`.
/// FilterPy's `MerweScaledSigmaPoints` takes the rows of scipy's upper
/// factor `U = Lᵀ`, the same vectors, in the same order (index 0 the mean,
/// 1..=n the plus points, n+1..=2n the minus points). Julier's original
/// transform is α = 1, β = 0 ([`julier`](Self::julier)).
///
/// Validated when built: `α > 0`, `n + λ > 0`, everything finite, `n ≥ 1`.
///
/// ```
/// use kalman::SigmaPoints;
/// // Julier's n + κ = 3 rule for n = 1: κ = 2, W₀ = 2/3, W₁ = W₂ = 1/6.
/// let sp = SigmaPoints::<f64>::julier(1, 2.0)?;
/// assert!((sp.wm()[0] - 2.0 / 3.0).abs() < 1e-15);
/// let chi = sp.points(&[1.0], kalman::diag(&[4.0]).as_ref())?;
/// // x ± √((n + λ) P) = 1 ± √12.
/// assert!((chi[(0, 1)] - (1.0 + 12f64.sqrt())).abs() < 1e-12);
/// assert!((chi[(0, 2)] - (1.0 - 12f64.sqrt())).abs() < 1e-12);
/// // A non-positive α is a typed error, not a panic.
/// assert!(SigmaPoints::<f64>::new(1, 0.0, 2.0, 0.0).is_err());
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SigmaPoints<T> {
    n: usize,
    alpha: T,
    beta: T,
    kappa: T,
    lambda: T,
    wm: Vec<T>,
    wc: Vec<T>,
}

impl<T: Scalar> SigmaPoints<T> {
    /// The scaled points for dimension `n` with spread `alpha`, prior
    /// knowledge `beta` (2 is optimal for a Gaussian) and secondary scaling
    /// `kappa` (FilterPy's `MerweScaledSigmaPoints(n, alpha, beta, kappa)`).
    pub fn new(n: usize, alpha: T, beta: T, kappa: T) -> Result<Self> {
        let invalid =
            |field: &'static str, message: String| KalmanError::InvalidConfig { field, message };
        if n == 0 {
            return Err(invalid("sigma points n", "must be at least 1".into()));
        }
        check_finite(
            "sigma point parameters (alpha, beta, kappa)",
            &[alpha, beta, kappa],
        )?;
        if alpha <= T::zero() {
            return Err(invalid("alpha", format!("must be positive, got {alpha}")));
        }
        let nf = T::lit(n as f64);
        let lambda = alpha * alpha * (nf + kappa) - nf;
        let c = nf + lambda;
        if !(c > T::zero() && c.is_finite()) {
            return Err(invalid(
                "kappa",
                format!("n + lambda = alpha^2 (n + kappa) must be positive, got {c}"),
            ));
        }
        let w = T::one() / (T::lit(2.0) * c);
        let mut wm = vec![w; 2 * n + 1];
        let mut wc = vec![w; 2 * n + 1];
        wm[0] = lambda / c;
        wc[0] = lambda / c + (T::one() - alpha * alpha + beta);
        check_finite("sigma point weights", &wm)?;
        check_finite("sigma point weights", &wc)?;
        Ok(Self {
            n,
            alpha,
            beta,
            kappa,
            lambda,
            wm,
            wc,
        })
    }

    /// Julier's unscented transform (Julier & Uhlmann 1997): α = 1, β = 0,
    /// so `λ = κ`; `n + κ = 3` matches the fourth moment of a Gaussian.
    pub fn julier(n: usize, kappa: T) -> Result<Self> {
        Self::new(n, T::one(), T::zero(), kappa)
    }

    /// The dimension n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The number of points, `2n + 1`.
    pub fn num_points(&self) -> usize {
        2 * self.n + 1
    }

    /// α.
    pub fn alpha(&self) -> T {
        self.alpha
    }

    /// β.
    pub fn beta(&self) -> T {
        self.beta
    }

    /// κ.
    pub fn kappa(&self) -> T {
        self.kappa
    }

    /// `λ = α² (n + κ) − n`.
    pub fn lambda(&self) -> T {
        self.lambda
    }

    /// The mean weights `Wᵐ` (2n + 1; they sum to 1).
    pub fn wm(&self) -> &[T] {
        &self.wm
    }

    /// The covariance weights `Wᶜ` (2n + 1).
    pub fn wc(&self) -> &[T] {
        &self.wc
    }

    /// The sigma points of `(x, P)` as the columns of an n × (2n + 1)
    /// matrix (allocates: for inspection; the filters draw into their own
    /// buffers). `P` must be positive definite (`NotPositiveDefinite`,
    /// naming the failing pivot, otherwise).
    pub fn points(&self, x: &[T], p: MatRef<'_, T>) -> Result<Mat<T>> {
        check_dim("x", self.n, x.len())?;
        check_finite("x", x)?;
        check_dim("P rows", self.n, p.nrows())?;
        check_dim("P columns", self.n, p.ncols())?;
        let mut out = Mat::zeros(self.n, self.num_points());
        let mut factor = Mat::zeros(self.n, self.n);
        let mut chol = CholeskyScratch::new::<T>(self.n);
        self.draw(x, p, &mut factor, &mut chol, out.as_mut())
            .map_err(|component| KalmanError::NotPositiveDefinite {
                what: "(n + lambda) P",
                step: 0,
                component,
            })?;
        Ok(out)
    }

    /// Draws the points of `(x, P)` into `out` (n × (2n + 1)), factoring
    /// `(n + λ) P` in `factor` (n × n). Allocation-free. On a
    /// non-positive (or non-finite) pivot returns its index.
    pub(crate) fn draw(
        &self,
        x: &[T],
        p: MatRef<'_, T>,
        factor: &mut Mat<T>,
        chol: &mut CholeskyScratch,
        mut out: MatMut<'_, T>,
    ) -> std::result::Result<(), usize> {
        let n = self.n;
        let c = T::lit(n as f64) + self.lambda;
        for j in 0..n {
            for i in 0..n {
                factor[(i, j)] = c * p[(i, j)];
            }
        }
        chol.factor(factor.as_mut())?;
        // faer leaves the strict upper triangle as it was; only L is read.
        // A NaN in P that passed the pivots' `> 0` test is caught here.
        for k in 0..n {
            if (k..n).any(|i| !factor[(i, k)].is_finite()) {
                return Err(k);
            }
        }
        for i in 0..n {
            out[(i, 0)] = x[i];
        }
        for k in 0..n {
            for i in 0..n {
                let l = if i >= k { factor[(i, k)] } else { T::zero() };
                out[(i, k + 1)] = x[i] + l;
                out[(i, n + k + 1)] = x[i] - l;
            }
        }
        Ok(())
    }

    /// The weighted mean `Σ_k Wᵐ_k a_k` of the columns of `a` (FilterPy's
    /// `unscented_transform` mean) into `out` (length `a.nrows()`).
    pub(crate) fn mean(&self, a: MatRef<'_, T>, out: &mut [T]) {
        out.fill(T::zero());
        for (k, &w) in self.wm.iter().enumerate() {
            for (i, o) in out.iter_mut().enumerate() {
                *o += w * a[(i, k)];
            }
        }
    }

    /// `out = Σ_k Wᶜ_k (a_k − ā)(b_k − b̄)ᵀ` over the columns of `a` and `b`
    /// (plain loops, the same summation order on every backend).
    pub(crate) fn cross_covariance(
        &self,
        a: MatRef<'_, T>,
        a_mean: &[T],
        b: MatRef<'_, T>,
        b_mean: &[T],
        mut out: MatMut<'_, T>,
    ) {
        out.fill(T::zero());
        for (k, &w) in self.wc.iter().enumerate() {
            for j in 0..b.nrows() {
                let db = w * (b[(j, k)] - b_mean[j]);
                for i in 0..a.nrows() {
                    out[(i, j)] += (a[(i, k)] - a_mean[i]) * db;
                }
            }
        }
    }
}
