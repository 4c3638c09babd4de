//! The square-root-free Cholesky factor `S = L D Lᵀ` of a small innovation
//! covariance, and what the updates need from it: the gain by
//! substitution, the NIS and ln det S. Shared by the fixed-size
//! measurement update and the static-parameter joint EKF.

use super::matrix::ArrayMatrix;
use crate::backend::simd::Arithmetic;
use crate::{KalmanError, Result, Scalar};

/// `S = L D Lᵀ` for the first `ma` of up to `MM` components: unit lower
/// `L` (strictly lower part), `L D`, the pivots `D` and their inverses.
#[derive(Debug, Clone)]
pub(crate) struct Ldl<T, const MM: usize> {
    l: ArrayMatrix<T, MM, MM>,
    ld: ArrayMatrix<T, MM, MM>,
    pivot: [T; MM],
    inv_pivot: [T; MM],
}

impl<T: Scalar, const MM: usize> Ldl<T, MM> {
    pub(crate) fn new() -> Self {
        Self {
            l: ArrayMatrix([[T::zero(); MM]; MM]),
            ld: ArrayMatrix([[T::zero(); MM]; MM]),
            pivot: [T::zero(); MM],
            inv_pivot: [T::zero(); MM],
        }
    }

    /// Factors the first `ma` rows and columns of `s` (no square root: it
    /// would lie on the dependent chain). The pivots are the squares of
    /// the LLᵀ factor's, so a pivot that is not positive (or NaN, or
    /// infinite) fails as faer's LLᵀ does on the general path, naming
    /// `what`, `step` and the component `active[j]`.
    #[inline(always)]
    pub(crate) fn factor(
        &mut self,
        s: &ArrayMatrix<T, MM, MM>,
        ma: usize,
        active: &[usize; MM],
        what: &'static str,
        step: u64,
    ) -> Result<()> {
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        for j in 0..ma {
            let mut dj = s[j][j];
            for k in 0..j {
                dj -= self.l[k][j] * self.ld[k][j];
            }
            if !(dj > T::zero()) || !dj.is_finite() {
                return Err(KalmanError::NotPositiveDefinite {
                    what,
                    step,
                    component: active[j],
                });
            }
            let inv = T::one() / dj;
            self.pivot[j] = dj;
            self.inv_pivot[j] = inv;
            for i in (j + 1)..ma {
                let mut v = s[j][i];
                for k in 0..j {
                    v -= self.l[k][i] * self.ld[k][j];
                }
                self.ld[j][i] = v;
                self.l[j][i] = v * inv;
            }
        }
        Ok(())
    }

    /// `Kᵀ = S⁻¹ Uᵀ = L⁻ᵀ D⁻¹ L⁻¹ Uᵀ` into `k[..ma]` from `u[..ma]`: forward
    /// substitution with `L D` (row a: `D⁻¹` applied as it is formed), then
    /// back substitution with the unit `Lᵀ`, row by row of `Kᵀ` (each an
    /// R-vector, so the work vectorises over the states).
    #[inline(always)]
    pub(crate) fn solve<K: Arithmetic, const R: usize>(
        &self,
        ma: usize,
        u: &[[T; R]],
        k: &mut [[T; R]],
    ) {
        for a in 0..ma {
            let mut z = u[a];
            for b in 0..a {
                let c = -self.ld[b][a];
                for (x, &kv) in z.iter_mut().zip(&k[b]) {
                    *x = K::madd(kv, c, *x);
                }
            }
            let r = self.inv_pivot[a];
            for x in z.iter_mut() {
                *x *= r;
            }
            k[a] = z;
        }
        for a in (0..ma).rev() {
            let mut z = k[a];
            for b in (a + 1)..ma {
                let c = -self.l[a][b];
                for (x, &kv) in z.iter_mut().zip(&k[b]) {
                    *x = K::madd(kv, c, *x);
                }
            }
            k[a] = z;
        }
    }

    /// NIS = `dᵀ S⁻¹ d = Σ z_i² / d_i` with `z = L⁻¹ d`, and
    /// ln det S = ln Π d_i (one logarithm instead of m, unless the product
    /// leaves the normal range: then the sum of logarithms).
    #[inline(always)]
    pub(crate) fn nis_and_log_det(&self, ma: usize, d: &[T; MM]) -> (T, T) {
        let mut z = [T::zero(); MM];
        let mut nis = T::zero();
        for i in 0..ma {
            let mut acc = d[i];
            for k in 0..i {
                acc -= self.l[k][i] * z[k];
            }
            z[i] = acc;
            nis += acc * acc * self.inv_pivot[i];
        }
        let prod = self.pivot[..ma].iter().fold(T::one(), |acc, &p| acc * p);
        let log_det_s = if prod.is_normal() {
            prod.ln()
        } else {
            self.pivot[..ma]
                .iter()
                .fold(T::zero(), |acc, &p| acc + p.ln())
        };
        (nis, log_det_s)
    }
}
