//! Configuration and checkpoint data into and out of the fixed-size
//! filters' arrays, validated as the general path validates them.

use faer::MatRef;

use super::matrix::{ArrayMatrix, view};
use crate::checkpoint::MatrixData;
use crate::error::{check_dim, check_finite};
use crate::{Result, Scalar};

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
) -> Result<ArrayMatrix<T, N, N>> {
    crate::linalg::validate_covariance_with(field, a, N, require_pd, |a| {
        super::kernels::ldl_failing_pivot::<T, N>(&super::matrix::from_view(a))
    })?;
    Ok(super::matrix::from_view(a))
}

/// Copies a vector of length `N`, checking length and finiteness.
pub(crate) fn vector<T: Scalar, const N: usize>(what: &'static str, v: &[T]) -> Result<[T; N]> {
    check_dim(what, N, v.len())?;
    check_finite(what, v)?;
    let mut out = [T::zero(); N];
    out.copy_from_slice(v);
    Ok(out)
}

/// An array matrix as checkpoint data.
pub(crate) fn data<T: Scalar, const R: usize, const C: usize>(
    a: &ArrayMatrix<T, R, C>,
) -> MatrixData<T> {
    MatrixData::from_mat(view(a))
}

/// Checkpoint data into an array matrix, checking shape and finiteness.
pub(crate) fn from_data<T: Scalar, const R: usize, const C: usize>(
    what: &'static str,
    src: &MatrixData<T>,
) -> Result<ArrayMatrix<T, R, C>> {
    check_dim(what, R, src.nrows)?;
    check_dim(what, C, src.ncols)?;
    check_dim(what, R * C, src.data.len())?;
    check_finite(what, &src.data)?;
    let mut a = [[T::zero(); R]; C];
    for (j, col) in a.iter_mut().enumerate() {
        col.copy_from_slice(&src.data[j * R..(j + 1) * R]);
    }
    Ok(ArrayMatrix(a))
}
