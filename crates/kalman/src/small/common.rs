//! Pieces shared by the fixed-size filters: configuration conversion,
//! noise adaptation and checkpoint data on arrays.

use faer::MatRef;

use super::dispatch::SimdLevel;
use super::kernels::{Cols, view};
use crate::checkpoint::MatrixData;
use crate::error::{check_dim, check_finite};
use crate::{KalmanError, Result, Scalar};

/// Checks that a model's dimension matches the filter's compile-time size.
pub(crate) fn check_size(what: &'static str, compiled: usize, model: usize) -> Result<()> {
    check_dim(what, compiled, model)
}

/// Validates a covariance-like matrix as the general path does
/// ([`validate_covariance`](crate::linalg::validate_covariance): the same
/// rules, tolerances and errors) and copies it into an array. Allocation
/// free unless it fails: positive definiteness is tested by
/// [`ldl_failing_pivot`](super::kernels::ldl_failing_pivot) on stack
/// arrays, so a filter can take a new R every step.
pub(crate) fn covariance<T: Scalar, const N: usize>(
    field: &'static str,
    a: MatRef<'_, T>,
    require_pd: bool,
) -> Result<Cols<T, N, N>> {
    crate::linalg::validate_covariance_with(field, a, N, require_pd, |a| {
        super::kernels::ldl_failing_pivot::<T, N>(&super::kernels::from_view(a))
    })?;
    Ok(super::kernels::from_view(a))
}

/// Copies a vector of length `N`, checking length and finiteness.
pub(crate) fn vector<T: Scalar, const N: usize>(what: &'static str, v: &[T]) -> Result<[T; N]> {
    check_dim(what, N, v.len())?;
    check_finite(what, v)?;
    let mut out = [T::zero(); N];
    out.copy_from_slice(v);
    Ok(out)
}

/// Errors unless this CPU supports `level`.
pub(crate) fn check_level(level: SimdLevel) -> Result<()> {
    if level.is_supported() {
        Ok(())
    } else {
        Err(KalmanError::InvalidConfig {
            field: "simd_level",
            message: format!("this CPU does not support `{}`", level.name()),
        })
    }
}

/// `Q ← α Q + (1 − α)(K d)(K d)ᵀ` (paper Eq. 34), the general path's
/// arithmetic.
#[inline(always)]
pub(crate) fn adapt_q<T: Scalar, const N: usize>(q: &mut Cols<T, N, N>, alpha: f64, dx: &[T; N]) {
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
    r: &mut Cols<T, MM, MM>,
    alpha: f64,
    active: &[usize],
    residual: &[T; MM],
    ht: &Cols<T, N, MM>,
    p_post: &Cols<T, N, N>,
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

/// An array matrix as checkpoint data.
pub(crate) fn data<T: Scalar, const R: usize, const C: usize>(a: &Cols<T, R, C>) -> MatrixData<T> {
    MatrixData::from_mat(view(a))
}

/// Checkpoint data into an array matrix, checking shape and finiteness.
pub(crate) fn from_data<T: Scalar, const R: usize, const C: usize>(
    what: &'static str,
    src: &MatrixData<T>,
) -> Result<Cols<T, R, C>> {
    check_dim(what, R, src.nrows)?;
    check_dim(what, C, src.ncols)?;
    check_dim(what, R * C, src.data.len())?;
    check_finite(what, &src.data)?;
    let mut a = [[T::zero(); R]; C];
    for (j, col) in a.iter_mut().enumerate() {
        col.copy_from_slice(&src.data[j * R..(j + 1) * R]);
    }
    Ok(Cols(a))
}
