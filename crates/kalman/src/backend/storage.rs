//! The two storages of a backend's vectors and matrices: heap buffers
//! sized at run time (`Vec`, faer `Mat`) and stack arrays of compile-time
//! shape (`[T; N]`, [`ArrayMatrix`]).

use std::fmt::Debug;

use faer::{Mat, MatMut, MatRef};

use crate::Scalar;
use crate::backend::fixed::matrix::{
    ArrayMatrix, fill_zero, first_bad_row, from_view, view, view_mut,
};

/// A vector of a backend: `Vec<T>` or `[T; N]`.
pub trait VectorStorage<T>:
    Clone + Debug + Send + Sync + AsRef<[T]> + AsMut<[T]> + 'static
{
    /// A vector of length `len` (a fixed vector has its own length)
    /// with every entry `value`.
    #[doc(hidden)]
    fn filled(len: usize, value: T) -> Self;
    /// `self ← src`, without allocating.
    #[doc(hidden)]
    fn assign(&mut self, src: &Self);
    /// `self ← scratch`, leaving `scratch` unspecified: a swap of heap
    /// buffers, a copy of arrays.
    #[doc(hidden)]
    fn take(&mut self, scratch: &mut Self);
}

impl<T: Scalar> VectorStorage<T> for Vec<T> {
    fn filled(len: usize, value: T) -> Self {
        vec![value; len]
    }
    fn assign(&mut self, src: &Self) {
        self.copy_from_slice(src);
    }
    fn take(&mut self, scratch: &mut Self) {
        std::mem::swap(self, scratch);
    }
}

impl<T: Scalar, const N: usize> VectorStorage<T> for [T; N] {
    fn filled(_: usize, value: T) -> Self {
        [value; N]
    }
    #[inline(always)]
    fn assign(&mut self, src: &Self) {
        *self = *src;
    }
    #[inline(always)]
    fn take(&mut self, scratch: &mut Self) {
        *self = *scratch;
    }
}

/// A column-major matrix of a backend: a faer `Mat` or a stack array.
pub trait MatrixStorage<T>: Clone + Debug + Send + Sync + 'static {
    /// An `nrows × ncols` matrix (a fixed matrix has its own shape) with
    /// every entry `value`.
    #[doc(hidden)]
    fn filled(nrows: usize, ncols: usize, value: T) -> Self;
    /// A copy of `a`, which has this storage's shape.
    #[doc(hidden)]
    fn copied(a: MatRef<'_, T>) -> Self;
    /// A faer view.
    #[doc(hidden)]
    fn view(&self) -> MatRef<'_, T>;
    /// A mutable faer view.
    #[doc(hidden)]
    fn view_mut(&mut self) -> MatMut<'_, T>;
    /// Sets every entry to zero.
    #[doc(hidden)]
    fn fill_zero(&mut self);
    /// The first row holding a non-finite entry, if any.
    #[doc(hidden)]
    fn first_bad_row(&self) -> Option<usize>;
    /// `self ← src`, without allocating.
    #[doc(hidden)]
    fn assign(&mut self, src: &Self);
    /// `self ← scratch`, leaving `scratch` unspecified.
    #[doc(hidden)]
    fn take(&mut self, scratch: &mut Self);
}

impl<T: Scalar> MatrixStorage<T> for Mat<T> {
    fn filled(nrows: usize, ncols: usize, value: T) -> Self {
        Mat::from_fn(nrows, ncols, |_, _| value)
    }
    fn copied(a: MatRef<'_, T>) -> Self {
        crate::linalg::owned_copy(a)
    }
    fn view(&self) -> MatRef<'_, T> {
        self.as_ref()
    }
    fn view_mut(&mut self) -> MatMut<'_, T> {
        self.as_mut()
    }
    fn fill_zero(&mut self) {
        self.fill(T::zero());
    }
    fn first_bad_row(&self) -> Option<usize> {
        let a = self.as_ref();
        (0..a.nrows()).find(|&i| (0..a.ncols()).any(|j| !a[(i, j)].is_finite()))
    }
    fn assign(&mut self, src: &Self) {
        self.copy_from(src);
    }
    fn take(&mut self, scratch: &mut Self) {
        std::mem::swap(self, scratch);
    }
}

impl<T: Scalar, const R: usize, const C: usize> MatrixStorage<T> for ArrayMatrix<T, R, C> {
    fn filled(_: usize, _: usize, value: T) -> Self {
        ArrayMatrix([[value; R]; C])
    }
    fn copied(a: MatRef<'_, T>) -> Self {
        from_view(a)
    }
    #[inline(always)]
    fn view(&self) -> MatRef<'_, T> {
        view(self)
    }
    #[inline(always)]
    fn view_mut(&mut self) -> MatMut<'_, T> {
        view_mut(self)
    }
    #[inline(always)]
    fn fill_zero(&mut self) {
        fill_zero(self);
    }
    #[inline(always)]
    fn first_bad_row(&self) -> Option<usize> {
        first_bad_row(self)
    }
    #[inline(always)]
    fn assign(&mut self, src: &Self) {
        *self = *src;
    }
    #[inline(always)]
    fn take(&mut self, scratch: &mut Self) {
        *self = *scratch;
    }
}
