//! The adaptive noise (paper Eq. 34) on the fixed-size filters' arrays,
//! with the general path's arithmetic (`crate::adaptive`).

use super::matrix::ArrayMatrix;
use crate::Scalar;

/// `Q ← α Q + (1 − α)(K d)(K d)ᵀ` (paper Eq. 34), the general path's
/// arithmetic.
#[inline(always)]
pub(crate) fn adapt_q<T: Scalar, const N: usize>(
    q: &mut ArrayMatrix<T, N, N>,
    alpha: f64,
    dx: &[T; N],
) {
    let a = T::lit(alpha);
    let b = T::one() - a;
    for j in 0..N {
        for i in 0..N {
            q[j][i] = a * q[j][i] + b * dx[i] * dx[j];
        }
    }
}

/// `R_aa ← α R_aa + (1 − α)(ε εᵀ + H_a P⁺ H_aᵀ)` on the used components.
#[inline(always)]
pub(crate) fn adapt_r<T: Scalar, const N: usize, const MM: usize>(
    r: &mut ArrayMatrix<T, MM, MM>,
    alpha: f64,
    active: &[usize],
    residual: &[T; MM],
    ht: &ArrayMatrix<T, N, MM>,
    p_post: &ArrayMatrix<T, N, N>,
) {
    let ma = active.len();
    // tmp = P⁺ H_aᵀ (N × ma), hph = H_a tmp (ma × ma).
    let mut tmp = [[T::zero(); N]; MM];
    for (a, t) in tmp.iter_mut().enumerate().take(ma) {
        for j in 0..N {
            let c = ht[a][j];
            for (x, &pv) in t.iter_mut().zip(&p_post[j]) {
                *x += pv * c;
            }
        }
    }
    let a = T::lit(alpha);
    let b = T::one() - a;
    for (bk, &k) in active.iter().enumerate() {
        for (bi, &i) in active.iter().enumerate() {
            let mut hph = T::zero();
            for j in 0..N {
                hph += ht[bi][j] * tmp[bk][j];
            }
            let add = residual[i] * residual[k] + hph;
            r[k][i] = a * r[k][i] + b * add;
        }
    }
}
