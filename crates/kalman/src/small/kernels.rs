//! Fixed-size dense kernels on column-major arrays.
//!
//! A matrix with `R` rows and `C` columns is `[[T; R]; C]`: `a[j]` is
//! column j, `a[j][i]` the entry (i, j). Every product is written in
//! "axpy" form — a column of the result accumulates columns of the left
//! factor scaled by one scalar — so the innermost loop runs over a
//! contiguous column of compile-time length and vectorises without
//! reordering any sum (the result does not depend on the vector width).
//! Everything is `#[inline(always)]` so that it is compiled for the
//! instruction set of the step it is inlined into ([`super::dispatch`]).

use faer::{MatMut, MatRef};

use super::dispatch::Madd;
use crate::Scalar;

/// A column-major `R × C` matrix.
pub(crate) type Cols<T, const R: usize, const C: usize> = [[T; R]; C];

/// A zero matrix.
#[inline(always)]
pub(crate) fn zeros<T: Scalar, const R: usize, const C: usize>() -> Cols<T, R, C> {
    [[T::zero(); R]; C]
}

/// A faer view of an array matrix (for the model traits and accessors).
#[inline(always)]
pub(crate) fn view<T: Scalar, const R: usize, const C: usize>(a: &Cols<T, R, C>) -> MatRef<'_, T> {
    MatRef::from_column_major_slice(a.as_flattened(), R, C)
}

/// A mutable faer view of an array matrix.
#[inline(always)]
pub(crate) fn view_mut<T: Scalar, const R: usize, const C: usize>(
    a: &mut Cols<T, R, C>,
) -> MatMut<'_, T> {
    MatMut::from_column_major_slice_mut(a.as_flattened_mut(), R, C)
}

/// Copies a faer matrix of the same shape into an array matrix.
pub(crate) fn from_view<T: Scalar, const R: usize, const C: usize>(
    src: MatRef<'_, T>,
) -> Cols<T, R, C> {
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
pub(crate) fn fill_zero<T: Scalar, const R: usize, const C: usize>(a: &mut Cols<T, R, C>) {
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
    a: &Cols<T, R, C>,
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

/// Where a blocked product starts from.
#[derive(Clone, Copy)]
pub(crate) enum Init<'a, T, const R: usize> {
    /// Zero.
    Zero,
    /// The columns of another matrix.
    From(&'a [[T; R]]),
    /// The output's current columns (an in-place update).
    InPlace,
}

/// The number of output columns accumulated at once: enough independent
/// vector accumulators (about eight to twelve) to hide the FMA latency,
/// few enough to stay in registers.
#[inline(always)]
const fn block_columns(rows: usize, lanes: usize) -> usize {
    let regs = rows.div_ceil(lanes);
    let b = 12 / if regs == 0 { 1 } else { regs };
    if b >= 8 {
        8
    } else if b >= 4 {
        4
    } else if b >= 2 {
        2
    } else {
        1
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn columns_block<K: Madd, T: Scalar, const R: usize, const BL: usize>(
    out: &mut [[T; R]],
    j0: usize,
    init: Init<'_, T, R>,
    alpha: T,
    a: &[[T; R]],
    kn: usize,
    coef: &impl Fn(usize, usize) -> T,
) {
    let mut acc = [[T::zero(); R]; BL];
    for t in 0..BL {
        match init {
            Init::Zero => {}
            Init::From(c) => acc[t] = c[j0 + t],
            Init::InPlace => acc[t] = out[j0 + t],
        }
    }
    for k in 0..kn {
        let ak = &a[k];
        for t in 0..BL {
            let s = alpha * coef(k, j0 + t);
            for i in 0..R {
                acc[t][i] = K::madd(ak[i], s, acc[t][i]);
            }
        }
    }
    out[j0..j0 + BL].copy_from_slice(&acc);
}

/// `out[:, j] = init[:, j] + α Σ_{k < kn} a[:, k] · coef(k, j)` for the
/// first `cn` columns: every product of the filters in axpy form, with the
/// output columns blocked so that several independent accumulators are in
/// flight. `alpha` is ±1 (exact), so the sum is the same for either sign.
#[inline(always)]
pub(crate) fn axpy_columns<K: Madd, T: Scalar, const R: usize>(
    out: &mut [[T; R]],
    init: Init<'_, T, R>,
    alpha: T,
    a: &[[T; R]],
    kn: usize,
    cn: usize,
    coef: impl Fn(usize, usize) -> T,
) {
    let bl = block_columns(R, K::LANES);
    let mut j = 0;
    if bl >= 8 {
        while j + 8 <= cn {
            columns_block::<K, T, R, 8>(out, j, init, alpha, a, kn, &coef);
            j += 8;
        }
    }
    if bl >= 4 {
        while j + 4 <= cn {
            columns_block::<K, T, R, 4>(out, j, init, alpha, a, kn, &coef);
            j += 4;
        }
    }
    if bl >= 2 {
        while j + 2 <= cn {
            columns_block::<K, T, R, 2>(out, j, init, alpha, a, kn, &coef);
            j += 2;
        }
    }
    while j < cn {
        columns_block::<K, T, R, 1>(out, j, init, alpha, a, kn, &coef);
        j += 1;
    }
}

/// `out = a · b` (`a`: R × I, `b`: I × C).
#[inline(always)]
pub(crate) fn mul_nn<K: Madd, T: Scalar, const R: usize, const I: usize, const C: usize>(
    out: &mut Cols<T, R, C>,
    a: &Cols<T, R, I>,
    b: &Cols<T, I, C>,
) {
    axpy_columns::<K, T, R>(out, Init::Zero, T::one(), a, I, C, |k, j| b[j][k]);
}

/// `out = c + a · bᵀ` (`a`: R × I, `b`: C × I, `c`: R × C).
#[inline(always)]
pub(crate) fn mul_nt_add<K: Madd, T: Scalar, const R: usize, const I: usize, const C: usize>(
    out: &mut Cols<T, R, C>,
    c: &Cols<T, R, C>,
    a: &Cols<T, R, I>,
    b: &Cols<T, C, I>,
) {
    axpy_columns::<K, T, R>(out, Init::From(c), T::one(), a, I, C, |k, j| b[k][j]);
}

/// `P⁻ = F P Fᵀ + Q` (paper Eq. 22), symmetrised; `fp` is scratch.
///
/// `P` is symmetric, so `F P Fᵀ = F (F P)ᵀ`: both products run in axpy
/// form over contiguous columns.
#[inline(always)]
pub(crate) fn predict_covariance<K: Madd, T: Scalar, const N: usize>(
    f: &Cols<T, N, N>,
    p: &Cols<T, N, N>,
    q: &Cols<T, N, N>,
    fp: &mut Cols<T, N, N>,
    out: &mut Cols<T, N, N>,
) {
    mul_nn::<K, T, N, N, N>(fp, f, p);
    mul_nt_add::<K, T, N, N, N>(out, q, fp, f);
    K::symmetrize(out);
}
