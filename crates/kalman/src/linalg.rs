//! Allocation-free dense kernels on faer, shared by every filter.
//!
//! faer's operators and `Llt::new` allocate; these wrappers call the
//! in-place routines (`matmul` with `Par::Seq`, `cholesky_in_place` with a
//! reused `MemBuffer`) on preallocated buffers instead.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::Scalar;

/// `dst = beta·dst + lhs · rhs` (`Accum::Replace` or `Accum::Add`), scaled by `alpha`.
#[inline]
pub(crate) fn mul<T: Scalar>(
    dst: MatMut<'_, T>,
    accum: Accum,
    lhs: MatRef<'_, T>,
    rhs: MatRef<'_, T>,
    alpha: T,
) {
    matmul(dst, accum, lhs, rhs, alpha, Par::Seq);
}

/// Replaces `a` by `(a + aᵀ)/2`.
pub(crate) fn symmetrize<T: Scalar>(mut a: MatMut<'_, T>) {
    let n = a.nrows();
    let half = T::lit(0.5);
    for j in 0..n {
        for i in (j + 1)..n {
            let s = (a[(i, j)] + a[(j, i)]) * half;
            a[(i, j)] = s;
            a[(j, i)] = s;
        }
    }
}

/// A copy of `src` in a buffer allocated by `Mat::zeros`.
///
/// faer's SIMD kernels may round differently for different memory layouts
/// (row stride, alignment), and `Mat::from_fn`, `clone` and `zeros` need not
/// lay a matrix out alike. Every matrix a filter owns is allocated this way,
/// so two filters holding the same numbers compute the same bits (and a
/// restored checkpoint resumes bit for bit).
pub(crate) fn owned_copy<T: Scalar>(src: MatRef<'_, T>) -> Mat<T> {
    let mut m = Mat::zeros(src.nrows(), src.ncols());
    m.copy_from(src);
    m
}

/// Whether every entry of `a` is finite.
pub(crate) fn all_finite<T: Scalar>(a: MatRef<'_, T>) -> bool {
    (0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite()))
}

/// Reusable scratch memory for the Cholesky factorisation of matrices up to
/// a given dimension.
pub(crate) struct CholeskyScratch {
    mem: MemBuffer,
}

impl std::fmt::Debug for CholeskyScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CholeskyScratch")
    }
}

impl CholeskyScratch {
    pub(crate) fn new<T: Scalar>(max_dim: usize) -> Self {
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<T>(max_dim, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<T>(max_dim, max_dim.max(1), Par::Seq),
        ]);
        Self {
            mem: MemBuffer::new(req),
        }
    }

    /// Factors `a = L Lᵀ` in place (lower triangle). On failure returns the
    /// index of the first non-positive pivot.
    pub(crate) fn factor<T: Scalar>(&mut self, a: MatMut<'_, T>) -> Result<(), usize> {
        let stack = MemStack::new(&mut self.mem);
        llt::factor::cholesky_in_place(a, Default::default(), Par::Seq, stack, Default::default())
            .map(|_| ())
            .map_err(|e| match e {
                llt::factor::LltError::NonPositivePivot { index } => index,
            })
    }
}

/// Solves `L Lᵀ X = B` in place (`B` ← `X`) for a factor from
/// [`CholeskyScratch::factor`].
#[inline]
pub(crate) fn cholesky_solve<T: Scalar>(l: MatRef<'_, T>, mut b: MatMut<'_, T>) {
    triangular_solve::solve_lower_triangular_in_place(l, b.as_mut(), Par::Seq);
    triangular_solve::solve_upper_triangular_in_place(l.transpose(), b, Par::Seq);
}

/// Whether `a` is square, finite and symmetric to within a relative `1e-9`
/// (entries compared against the largest diagonal magnitude).
pub(crate) fn is_symmetric<T: Scalar>(a: MatRef<'_, T>) -> bool {
    let n = a.nrows();
    if a.ncols() != n || !all_finite(a) {
        return false;
    }
    let scale = (0..n).map(|i| a[(i, i)].abs()).fold(T::zero(), T::max);
    let tol = T::lit(1e-9) * scale.max(T::min_positive_value());
    (0..n).all(|j| (0..j).all(|i| (a[(i, j)] - a[(j, i)]).abs() <= tol))
}

/// Checks a covariance-like input: square `n × n`, finite, symmetric, and
/// (when `require_pd`) positive definite, else non-negative diagonal.
pub(crate) fn validate_covariance<T: Scalar>(
    field: &'static str,
    a: &Mat<T>,
    n: usize,
    require_pd: bool,
) -> crate::Result<()> {
    validate_covariance_with(field, a.as_ref(), n, require_pd, |_| {
        let mut l = a.clone();
        CholeskyScratch::new::<T>(n).factor(l.as_mut()).err()
    })
}

/// [`validate_covariance`] with the positive-definiteness test supplied:
/// `failing_pivot` gets the validated `n × n` finite symmetric matrix and
/// returns the index of the first pivot of its Cholesky factorisation that
/// is not positive (and finite), if any. The rules, tolerances and errors
/// are those of [`validate_covariance`]; nothing here allocates unless it
/// returns an error, so with an allocation-free `failing_pivot` (the
/// fixed-size filters' stack-array factor) the check can run every step.
pub(crate) fn validate_covariance_with<T: Scalar>(
    field: &'static str,
    a: MatRef<'_, T>,
    n: usize,
    require_pd: bool,
    failing_pivot: impl FnOnce(MatRef<'_, T>) -> Option<usize>,
) -> crate::Result<()> {
    crate::error::check_dim(field, n, a.nrows())?;
    crate::error::check_dim(field, n, a.ncols())?;
    let invalid = |message: &str| crate::KalmanError::InvalidConfig {
        field,
        message: message.to_owned(),
    };
    if !all_finite(a) {
        return Err(invalid("has a non-finite entry"));
    }
    if !is_symmetric(a) {
        return Err(invalid("is not symmetric"));
    }
    if require_pd {
        if let Some(pivot) = failing_pivot(a) {
            return Err(invalid(&format!(
                "is not positive definite (pivot {pivot})"
            )));
        }
    } else if (0..n).any(|i| a[(i, i)] < T::zero()) {
        return Err(invalid("has a negative diagonal entry"));
    }
    Ok(())
}
