//! The fixed-size matrix of the fixed backend: a column-major array of
//! compile-time shape on a 64-byte boundary, its faer views and the
//! whole-matrix tests the filters run on it.

use faer::{MatMut, MatRef};

use crate::Scalar;

/// A column-major `R × C` matrix (`[[T; R]; C]`, which it dereferences
/// to) starting on a 64-byte boundary.
///
/// The step's vector loads and stores move whole columns: at n = 16 a
/// column is two cache lines, and one AVX-512 access each when the matrix
/// starts on a line. On the allocator's 16-byte alignment three placements
/// in four split every access across two lines, and the rail dual EKF
/// step took 3–6 % longer (`docs/performance.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct ArrayMatrix<T, const R: usize, const C: usize>(pub [[T; R]; C]);

impl<T, const R: usize, const C: usize> std::ops::Deref for ArrayMatrix<T, R, C> {
    type Target = [[T; R]; C];
    #[inline(always)]
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl<T, const R: usize, const C: usize> std::ops::DerefMut for ArrayMatrix<T, R, C> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

/// A zero matrix.
#[inline(always)]
pub(crate) fn zeros<T: Scalar, const R: usize, const C: usize>() -> ArrayMatrix<T, R, C> {
    ArrayMatrix([[T::zero(); R]; C])
}

/// A faer view of an array matrix (for the model traits and accessors).
#[inline(always)]
pub(crate) fn view<T: Scalar, const R: usize, const C: usize>(
    a: &ArrayMatrix<T, R, C>,
) -> MatRef<'_, T> {
    MatRef::from_column_major_slice(a.as_flattened(), R, C)
}

/// A mutable faer view of an array matrix.
#[inline(always)]
pub(crate) fn view_mut<T: Scalar, const R: usize, const C: usize>(
    a: &mut ArrayMatrix<T, R, C>,
) -> MatMut<'_, T> {
    MatMut::from_column_major_slice_mut(a.as_flattened_mut(), R, C)
}

/// Copies a faer matrix of the same shape into an array matrix.
pub(crate) fn from_view<T: Scalar, const R: usize, const C: usize>(
    src: MatRef<'_, T>,
) -> ArrayMatrix<T, R, C> {
    let mut a = zeros::<T, R, C>();
    for (j, col) in a.iter_mut().enumerate() {
        for (i, v) in col.iter_mut().enumerate() {
            *v = src[(i, j)];
        }
    }
    a
}

/// Sets every entry to zero.
#[inline(always)]
pub(crate) fn fill_zero<T: Scalar, const R: usize, const C: usize>(a: &mut ArrayMatrix<T, R, C>) {
    for col in a.iter_mut() {
        for v in col.iter_mut() {
            *v = T::zero();
        }
    }
}

/// Whether every entry is finite; if not, the first row (in column order
/// of the scan, the smallest row index) holding a non-finite entry.
#[inline(always)]
pub(crate) fn first_bad_row<T: Scalar, const R: usize, const C: usize>(
    a: &ArrayMatrix<T, R, C>,
) -> Option<usize> {
    // Fast test first: one pass with a boolean AND (no floating-point
    // dependency chain, so it vectorises) decides the common case.
    // (Over the flattened array: as a loop over columns and rows LLVM
    // vectorises it across columns with gathers.)
    first_bad(a.as_flattened())?;
    (0..R).find(|&i| (0..C).any(|j| !a[j][i].is_finite()))
}

/// Whether every component is finite, else the first bad index.
#[inline(always)]
pub(crate) fn first_bad<T: Scalar>(v: &[T]) -> Option<usize> {
    let mut ok = true;
    for &x in v {
        ok &= x.is_finite();
    }
    if ok {
        None
    } else {
        v.iter().position(|x| !x.is_finite())
    }
}
