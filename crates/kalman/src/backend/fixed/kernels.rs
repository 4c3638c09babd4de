//! Fixed-size dense kernels on column-major arrays.
//!
//! A matrix with `R` rows and `C` columns is `[[T; R]; C]`: `a[j]` is
//! column j, `a[j][i]` the entry (i, j). Every product is written in
//! "axpy" form — a column of the result accumulates columns of the left
//! factor scaled by one scalar — so the innermost loop runs over a
//! contiguous column of compile-time length and vectorises without
//! reordering any sum (the result does not depend on the vector width).
//! Everything is `#[inline(always)]` so that it is compiled for the
//! instruction set of the step it is inlined into ([`crate::backend::simd`]).

use super::matrix::{ArrayMatrix, zeros};
use crate::Scalar;
use crate::backend::simd::Arithmetic;

/// The first pivot of `a = L D Lᵀ` (unit lower `L`, from the lower
/// triangle of `a`) that is not positive and finite, if any: the
/// positive-definiteness test of the general path's Cholesky factor
/// (`linalg::CholeskyScratch::factor`; faer computes its LLᵀ as an LDLᵀ
/// with the same pivot test) and of the filters' `S = L D Lᵀ`, on stack
/// arrays, so it allocates nothing.
#[inline]
pub(crate) fn ldl_failing_pivot<T: Scalar, const N: usize>(
    a: &ArrayMatrix<T, N, N>,
) -> Option<usize> {
    let mut l = zeros::<T, N, N>();
    let mut ld = zeros::<T, N, N>();
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    for j in 0..N {
        let mut dj = a[j][j];
        for k in 0..j {
            dj -= l[k][j] * ld[k][j];
        }
        if !(dj > T::zero()) || !dj.is_finite() {
            return Some(j);
        }
        let inv = T::one() / dj;
        for i in (j + 1)..N {
            let mut v = a[j][i];
            for k in 0..j {
                v -= l[k][i] * ld[k][j];
            }
            ld[j][i] = v;
            l[j][i] = v * inv;
        }
    }
    None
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

/// `out[:, j] = init[:, j] + α Σ_{k < kn} a[:, k] · coef(k, j)` for the
/// first `cn` columns: every product of the filters in axpy form, with the
/// output columns blocked so that several independent accumulators are in
/// flight. `alpha` is ±1 (exact), so the sum is the same for either sign.
#[inline(always)]
pub(crate) fn axpy_columns<K: Arithmetic, T: Scalar, const R: usize>(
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
            chunk_block::<K, T, R, R, 8>(out, 0, j, init, alpha, a, kn, &coef);
            j += 8;
        }
    }
    if bl >= 4 {
        while j + 4 <= cn {
            chunk_block::<K, T, R, R, 4>(out, 0, j, init, alpha, a, kn, &coef);
            j += 4;
        }
    }
    if bl >= 2 {
        while j + 2 <= cn {
            chunk_block::<K, T, R, R, 2>(out, 0, j, init, alpha, a, kn, &coef);
            j += 2;
        }
    }
    while j < cn {
        chunk_block::<K, T, R, R, 1>(out, 0, j, init, alpha, a, kn, &coef);
        j += 1;
    }
}

/// Rows `r0 .. r0 + CH` of a column (a function, not a closure: closures
/// are not compiled with the step's target features).
#[inline(always)]
fn rows_chunk<T: Scalar, const N: usize, const CH: usize>(c: &[T; N], r0: usize) -> [T; CH] {
    let mut v = [T::zero(); CH];
    v.copy_from_slice(&c[r0..r0 + CH]);
    v
}

/// One block of the products: rows `r0 .. r0 + CH` of the output columns
/// `j0 .. j0 + BL` (whole columns for [`axpy_columns`], `CH = N` and
/// `r0 = 0`; one vector of rows for [`axpy_upper`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn chunk_block<
    K: Arithmetic,
    T: Scalar,
    const N: usize,
    const CH: usize,
    const BL: usize,
>(
    out: &mut [[T; N]],
    r0: usize,
    j0: usize,
    init: Init<'_, T, N>,
    alpha: T,
    a: &[[T; N]],
    kn: usize,
    coef: &impl Fn(usize, usize) -> T,
) {
    let mut acc = [[T::zero(); CH]; BL];
    for t in 0..BL {
        match init {
            Init::Zero => {}
            Init::From(c) => acc[t] = rows_chunk(&c[j0 + t], r0),
            Init::InPlace => acc[t] = rows_chunk(&out[j0 + t], r0),
        }
    }
    for k in 0..kn {
        let ak = rows_chunk::<T, N, CH>(&a[k], r0);
        for t in 0..BL {
            let s = alpha * coef(k, j0 + t);
            for i in 0..CH {
                acc[t][i] = K::madd(ak[i], s, acc[t][i]);
            }
        }
    }
    for t in 0..BL {
        out[j0 + t][r0..r0 + CH].copy_from_slice(&acc[t]);
    }
}

#[inline(always)]
fn upper_chunks<K: Arithmetic, T: Scalar, const N: usize, const CH: usize>(
    out: &mut ArrayMatrix<T, N, N>,
    init: Init<'_, T, N>,
    alpha: T,
    a: &[[T; N]],
    kn: usize,
    coef: &impl Fn(usize, usize) -> T,
) {
    for r0 in (0..N).step_by(CH) {
        // Rows r0 .. r0 + CH hold upper-triangle entries in columns ≥ r0.
        let mut j = r0;
        while j + 8 <= N {
            chunk_block::<K, T, N, CH, 8>(&mut out[..], r0, j, init, alpha, a, kn, coef);
            j += 8;
        }
        while j + 4 <= N {
            chunk_block::<K, T, N, CH, 4>(&mut out[..], r0, j, init, alpha, a, kn, coef);
            j += 4;
        }
        while j < N {
            chunk_block::<K, T, N, CH, 1>(&mut out[..], r0, j, init, alpha, a, kn, coef);
            j += 1;
        }
    }
}

/// Whether [`axpy_upper`] can run for size `N` at level `K` (the rows
/// split into whole vector chunks).
#[inline(always)]
pub(crate) const fn upper_fits<K: Arithmetic, const N: usize>() -> bool {
    N.is_multiple_of(K::LANES)
}

/// [`axpy_columns`] on a square output that is symmetric, computing only
/// the row chunks (one vector of `K::LANES` rows) that hold entries on or
/// above the diagonal: about a quarter less work at n = 16. The caller
/// finishes with [`Arithmetic::mirror_upper`]. Only where [`upper_fits`].
#[inline(always)]
pub(crate) fn axpy_upper<K: Arithmetic, T: Scalar, const N: usize>(
    out: &mut ArrayMatrix<T, N, N>,
    init: Init<'_, T, N>,
    alpha: T,
    a: &[[T; N]],
    kn: usize,
    coef: impl Fn(usize, usize) -> T,
) {
    match K::LANES {
        8 => upper_chunks::<K, T, N, 8>(out, init, alpha, a, kn, &coef),
        4 => upper_chunks::<K, T, N, 4>(out, init, alpha, a, kn, &coef),
        _ => upper_chunks::<K, T, N, 2>(out, init, alpha, a, kn, &coef),
    }
}

/// `out = a · b` (`a`: R × I, `b`: I × C).
#[inline(always)]
pub(crate) fn mul_nn<K: Arithmetic, T: Scalar, const R: usize, const I: usize, const C: usize>(
    out: &mut ArrayMatrix<T, R, C>,
    a: &ArrayMatrix<T, R, I>,
    b: &ArrayMatrix<T, I, C>,
) {
    axpy_columns::<K, T, R>(&mut out[..], Init::Zero, T::one(), &a[..], I, C, |k, j| {
        b[j][k]
    });
}

/// `out = c + a · bᵀ` (`a`: R × I, `b`: C × I, `c`: R × C).
#[inline(always)]
pub(crate) fn mul_nt_add<
    K: Arithmetic,
    T: Scalar,
    const R: usize,
    const I: usize,
    const C: usize,
>(
    out: &mut ArrayMatrix<T, R, C>,
    c: &ArrayMatrix<T, R, C>,
    a: &ArrayMatrix<T, R, I>,
    b: &ArrayMatrix<T, C, I>,
) {
    axpy_columns::<K, T, R>(
        &mut out[..],
        Init::From(&c[..]),
        T::one(),
        &a[..],
        I,
        C,
        |k, j| b[k][j],
    );
}

/// `P⁻ = F P Fᵀ + Q` (paper Eq. 22), symmetrised; `fp` is scratch.
///
/// `P` is symmetric, so `F P Fᵀ = F (F P)ᵀ`: both products run in axpy
/// form over contiguous columns.
#[inline(always)]
pub(crate) fn predict_covariance<K: Arithmetic, T: Scalar, const N: usize>(
    f: &ArrayMatrix<T, N, N>,
    p: &ArrayMatrix<T, N, N>,
    q: &ArrayMatrix<T, N, N>,
    fp: &mut ArrayMatrix<T, N, N>,
    out: &mut ArrayMatrix<T, N, N>,
) {
    mul_nn::<K, T, N, N, N>(fp, f, p);
    if upper_fits::<K, N>() {
        // The result is symmetric: its upper triangle, mirrored.
        axpy_upper::<K, T, N>(out, Init::From(&q[..]), T::one(), &fp[..], N, |k, j| {
            f[k][j]
        });
        K::mirror_upper(out);
    } else {
        mul_nt_add::<K, T, N, N, N>(out, q, fp, f);
        K::symmetrize(out);
    }
}

/// [`predict_covariance`] for `F = I`: `P⁻ = P + Q`, finished as there
/// (the same bits: the products with exact ones and zeros add nothing).
#[inline(always)]
pub(crate) fn predict_covariance_identity<K: Arithmetic, T: Scalar, const N: usize>(
    p: &ArrayMatrix<T, N, N>,
    q: &ArrayMatrix<T, N, N>,
    out: &mut ArrayMatrix<T, N, N>,
) {
    for ((o, pc), qc) in out.iter_mut().zip(p.iter()).zip(q.iter()) {
        for ((o, &pv), &qv) in o.iter_mut().zip(pc).zip(qc) {
            *o = qv + pv;
        }
    }
    if upper_fits::<K, N>() {
        K::mirror_upper(out);
    } else {
        K::symmetrize(out);
    }
}

#[cfg(test)]
mod tests {
    use super::super::symmetrize::tests::matrix;
    use super::*;
    use crate::backend::simd::{Fused256, Fused512, Plain};

    /// `F P Fᵀ + Q` by the upper-triangle path against the full product:
    /// the upper triangle bit for bit (the same sums in the same order),
    /// the lower one its mirror image (sizes that do not split into
    /// vector chunks: the symmetrised full product).
    fn upper_path_is_the_full_product<K: Arithmetic, const N: usize>() {
        let (f, q) = (matrix::<N>(1), matrix::<N>(2));
        let mut p = matrix::<N>(3);
        symmetrize_plain(&mut p);
        let (mut fp, mut out) = (zeros::<f64, N, N>(), zeros::<f64, N, N>());
        predict_covariance::<K, f64, N>(&f, &p, &q, &mut fp, &mut out);
        let mut full = zeros::<f64, N, N>();
        mul_nt_add::<K, f64, N, N, N>(&mut full, &q, &fp, &f);
        if !upper_fits::<K, N>() {
            // The fallback: the full product, symmetrised.
            symmetrize_plain(&mut full);
        }
        for j in 0..N {
            for i in 0..=j {
                assert_eq!(
                    out[j][i].to_bits(),
                    full[j][i].to_bits(),
                    "({i}, {j}), n = {N}"
                );
                assert_eq!(
                    out[i][j].to_bits(),
                    out[j][i].to_bits(),
                    "mirror ({j}, {i})"
                );
            }
        }
    }

    fn symmetrize_plain<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        super::super::symmetrize::scalar_pairs(a, 0);
    }

    /// `P + Q` against the product with `F = I`, bit for bit, with a `Q`
    /// that is not exactly symmetric (the symmetrising levels average).
    fn identity_prediction_is_the_product<K: Arithmetic, const N: usize>() {
        let mut p = matrix::<N>(4);
        symmetrize_plain(&mut p);
        let q = matrix::<N>(5);
        let f = ArrayMatrix(std::array::from_fn(|j| {
            std::array::from_fn(|i| if i == j { 1.0 } else { 0.0 })
        }));
        let (mut fp, mut want, mut got) = (zeros(), zeros(), zeros());
        predict_covariance::<K, f64, N>(&f, &p, &q, &mut fp, &mut want);
        predict_covariance_identity::<K, f64, N>(&p, &q, &mut got);
        for j in 0..N {
            for i in 0..N {
                assert_eq!(
                    got[j][i].to_bits(),
                    want[j][i].to_bits(),
                    "({i}, {j}), n = {N}"
                );
            }
        }
    }

    /// The stack LDLᵀ test fails at the same pivot as the general path's
    /// faer Cholesky, and passes where it passes.
    #[test]
    fn the_ldl_pivot_test_is_the_general_paths_cholesky_test() {
        let cases: [[[f64; 3]; 3]; 7] = [
            [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]],
            [[1.0, 0.0, 0.0], [0.0, 1e-300, 0.0], [0.0, 0.0, 1.0]],
            [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            // Indefinite with a positive diagonal: fails at pivot 1.
            [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            // Singular (rank 2): fails at pivot 2.
            [[1.0, 1.0, 2.0], [1.0, 2.0, 3.0], [2.0, 3.0, 5.0]],
            [[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]],
        ];
        let mut scratch = crate::linalg::CholeskyScratch::new::<f64>(3);
        let mut failures = 0;
        for c in &cases {
            let a = ArrayMatrix(*c);
            let mut l = faer::Mat::from_fn(3, 3, |i, j| c[j][i]);
            let want = scratch.factor(l.as_mut()).err();
            assert_eq!(ldl_failing_pivot::<f64, 3>(&a), want, "{c:?}");
            failures += usize::from(want.is_some());
        }
        assert_eq!(failures, 4);
        assert_eq!(ldl_failing_pivot::<f64, 0>(&zeros()), None);
    }

    #[test]
    fn the_identity_prediction_is_the_product_on_every_level() {
        identity_prediction_is_the_product::<Plain, 2>();
        identity_prediction_is_the_product::<Plain, 5>();
        identity_prediction_is_the_product::<Plain, 16>();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                identity_prediction_is_the_product::<Fused256, 2>();
                identity_prediction_is_the_product::<Fused256, 16>();
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                identity_prediction_is_the_product::<Fused512, 2>();
                identity_prediction_is_the_product::<Fused512, 16>();
            }
        }
    }

    #[test]
    fn the_covariance_prediction_is_the_full_product_on_every_level() {
        upper_path_is_the_full_product::<Plain, 16>();
        upper_path_is_the_full_product::<Plain, 6>();
        upper_path_is_the_full_product::<Plain, 5>();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                upper_path_is_the_full_product::<Fused256, 16>();
                upper_path_is_the_full_product::<Fused256, 12>();
                upper_path_is_the_full_product::<Fused256, 18>();
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                upper_path_is_the_full_product::<Fused512, 16>();
                upper_path_is_the_full_product::<Fused512, 24>();
                upper_path_is_the_full_product::<Fused512, 18>();
            }
        }
    }
}
