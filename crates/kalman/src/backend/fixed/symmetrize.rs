//! `A ← (A + Aᵀ)/2` on a column-major array, with explicit vector
//! transposes for `f64`.
//!
//! The entry (i, j) of a column-major array pairs with (j, i), a strided
//! access: written as loops over the pairs, the compiler emits scalar code
//! (about four instructions per pair, 120 pairs at n = 16) or gathers and
//! scatters. For `f64` with AVX-512 (AVX2) the matrix is instead taken in
//! 8 × 8 (4 × 4) blocks, each block transposed in registers with shuffles
//! (24 for an 8 × 8 block): a diagonal block becomes `(B + Bᵀ)/2`, a pair
//! of off-diagonal blocks `X = (A_IJ + A_JIᵀ)/2`, `A_IJ = X`, `A_JI = Xᵀ`.
//! Rows and columns past the last whole block take the scalar loop.
//!
//! Every entry is the same `(a + b) · 0.5` as in the scalar loop (IEEE
//! addition is commutative) and the diagonal is left as it is, so all
//! levels give the same bits.

use super::matrix::ArrayMatrix;
use crate::Scalar;

/// `(A + Aᵀ)/2` by the scalar loop over the pairs (i > j) with
/// `i ≥ from`: the whole matrix for `from = 0`, the tail past the blocks
/// otherwise.
#[inline(always)]
pub(crate) fn scalar_pairs<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>, from: usize) {
    let half = T::lit(0.5);
    for i in from..N {
        for j in 0..i {
            let s = (a[j][i] + a[i][j]) * half;
            a[j][i] = s;
            a[i][j] = s;
        }
    }
}

/// Copies the upper triangle onto the lower one (`a[j][i] = a[i][j]` for
/// i > j) for the rows `i ≥ from`.
#[inline(always)]
pub(crate) fn mirror_pairs<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>, from: usize) {
    for i in from..N {
        for j in 0..i {
            a[j][i] = a[i][j];
        }
    }
}

/// Copies the lower triangle onto the upper one (`a[i][j] = a[j][i]` for
/// i > j) for the columns `i ≥ from`: [`mirror_pairs`] the other way.
#[inline(always)]
pub(crate) fn mirror_lower_pairs<T: Scalar, const N: usize>(
    a: &mut ArrayMatrix<T, N, N>,
    from: usize,
) {
    for i in from..N {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
}

/// The array as `f64`, when `T` is `f64` (for the x86 kernels).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn as_f64<T: Scalar, const N: usize>(
    a: &mut ArrayMatrix<T, N, N>,
) -> Option<&mut ArrayMatrix<f64, N, N>> {
    if std::any::TypeId::of::<T>() == std::any::TypeId::of::<f64>() {
        // SAFETY: T is f64 (same type, so same layout).
        Some(unsafe { &mut *(a as *mut ArrayMatrix<T, N, N>).cast::<ArrayMatrix<f64, N, N>>() })
    } else {
        None
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use std::arch::x86_64::*;

    use crate::backend::fixed::matrix::ArrayMatrix;
    use crate::backend::fixed::symmetrize::{mirror_pairs, scalar_pairs};

    /// Transposes the 8 × 8 block whose columns are `r` (entry k of `r[c]`
    /// is row k, column c) into columns of the transpose.
    ///
    /// # Safety
    /// Only in code compiled with AVX-512 F (the x86 kernels below are
    /// `inline(always)` into the step's AVX-512 copy, so that the vector
    /// registers stay live across them: a call would spill them).
    #[inline(always)]
    unsafe fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
        // SAFETY: the caller's code has AVX-512 F (function docs).
        unsafe {
            // Pairs of columns interleaved within 128-bit lanes …
            let t0 = _mm512_unpacklo_pd(r[0], r[1]);
            let t1 = _mm512_unpackhi_pd(r[0], r[1]);
            let t2 = _mm512_unpacklo_pd(r[2], r[3]);
            let t3 = _mm512_unpackhi_pd(r[2], r[3]);
            let t4 = _mm512_unpacklo_pd(r[4], r[5]);
            let t5 = _mm512_unpackhi_pd(r[4], r[5]);
            let t6 = _mm512_unpacklo_pd(r[6], r[7]);
            let t7 = _mm512_unpackhi_pd(r[6], r[7]);
            // … then 128-bit lanes of four columns (0x88: lanes 0, 2 of each
            // source; 0xdd: lanes 1, 3) …
            let u0 = _mm512_shuffle_f64x2::<0x88>(t0, t2);
            let u1 = _mm512_shuffle_f64x2::<0x88>(t1, t3);
            let u2 = _mm512_shuffle_f64x2::<0xdd>(t0, t2);
            let u3 = _mm512_shuffle_f64x2::<0xdd>(t1, t3);
            let u4 = _mm512_shuffle_f64x2::<0x88>(t4, t6);
            let u5 = _mm512_shuffle_f64x2::<0x88>(t5, t7);
            let u6 = _mm512_shuffle_f64x2::<0xdd>(t4, t6);
            let u7 = _mm512_shuffle_f64x2::<0xdd>(t5, t7);
            // … then of all eight.
            [
                _mm512_shuffle_f64x2::<0x88>(u0, u4),
                _mm512_shuffle_f64x2::<0x88>(u1, u5),
                _mm512_shuffle_f64x2::<0x88>(u2, u6),
                _mm512_shuffle_f64x2::<0x88>(u3, u7),
                _mm512_shuffle_f64x2::<0xdd>(u0, u4),
                _mm512_shuffle_f64x2::<0xdd>(u1, u5),
                _mm512_shuffle_f64x2::<0xdd>(u2, u6),
                _mm512_shuffle_f64x2::<0xdd>(u3, u7),
            ]
        }
    }

    /// The 8 × 8 block at rows 8 bi.., columns 8 bj.. (functions, not
    /// closures: a closure is not compiled with the target features).
    ///
    /// # Safety
    /// As [`transpose8`].
    #[inline(always)]
    unsafe fn load8<const N: usize>(
        a: &ArrayMatrix<f64, N, N>,
        bi: usize,
        bj: usize,
    ) -> [__m512d; 8] {
        // SAFETY: the caller's code has AVX-512 F.
        let mut v = [unsafe { _mm512_setzero_pd() }; 8];
        for (c, v) in v.iter_mut().enumerate() {
            let col = &a[8 * bj + c][8 * bi..8 * bi + 8];
            // SAFETY: `col` holds 8 f64 (the slice is bounds-checked).
            *v = unsafe { _mm512_loadu_pd(col.as_ptr()) };
        }
        v
    }

    ///
    /// # Safety
    /// As [`transpose8`].
    #[inline(always)]
    unsafe fn store8<const N: usize>(
        a: &mut ArrayMatrix<f64, N, N>,
        bi: usize,
        bj: usize,
        v: [__m512d; 8],
    ) {
        for (c, v) in v.into_iter().enumerate() {
            let col = &mut a[8 * bj + c][8 * bi..8 * bi + 8];
            // SAFETY: `col` holds 8 f64 (the slice is bounds-checked).
            unsafe { _mm512_storeu_pd(col.as_mut_ptr(), v) }
        }
    }

    /// `(A + Aᵀ)/2` in 8 × 8 blocks (module docs).
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(crate) fn symmetrize_avx512<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 8;
        let half = _mm512_set1_pd(0.5);
        let (load, store) = (load8::<N>, store8::<N>);
        for bj in 0..nb {
            // SAFETY: this function has AVX-512 F.
            unsafe {
                // Diagonal block: off-diagonal entries averaged, the diagonal
                // kept (column c keeps its entry c).
                let b = load(a, bj, bj);
                let bt = transpose8(b);
                let mut s = b;
                for c in 0..8 {
                    let avg = _mm512_mul_pd(_mm512_add_pd(b[c], bt[c]), half);
                    s[c] = _mm512_mask_blend_pd(!(1u8 << c), b[c], avg);
                }
                store(a, bj, bj, s);
                for bi in (bj + 1)..nb {
                    // Lower block (bi, bj) and upper block (bj, bi).
                    let x = load(a, bi, bj);
                    let yt = transpose8(load(a, bj, bi));
                    let mut s = x;
                    for c in 0..8 {
                        s[c] = _mm512_mul_pd(_mm512_add_pd(x[c], yt[c]), half);
                    }
                    store(a, bi, bj, s);
                    store(a, bj, bi, transpose8(s));
                }
            }
        }
        scalar_pairs(a, 8 * nb);
    }

    /// The upper triangle copied onto the lower one, in 8 × 8 blocks.
    ///
    /// # Safety
    /// As [`transpose8`]: only in code compiled with AVX-512 F.
    #[inline(always)]
    pub(crate) unsafe fn mirror_avx512<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 8;
        for bj in 0..nb {
            // SAFETY: the caller's code has AVX-512 F (function docs).
            unsafe {
                // Diagonal block: column c takes rows below c from the
                // transpose.
                let b = load8(a, bj, bj);
                let bt = transpose8(b);
                let mut s = b;
                for c in 0..8 {
                    s[c] = _mm512_mask_blend_pd(((0xffu16 << (c + 1)) & 0xff) as u8, b[c], bt[c]);
                }
                store8(a, bj, bj, s);
                for bi in (bj + 1)..nb {
                    store8(a, bi, bj, transpose8(load8(a, bj, bi)));
                }
            }
        }
        mirror_pairs(a, 8 * nb);
    }

    /// The lower triangle copied onto the upper one, in 8 × 8 blocks.
    ///
    /// # Safety
    /// As [`transpose8`]: only in code compiled with AVX-512 F.
    #[inline(always)]
    pub(crate) unsafe fn mirror_lower_avx512<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 8;
        for bj in 0..nb {
            // SAFETY: the caller's code has AVX-512 F (function docs).
            unsafe {
                // Diagonal block: column c takes rows above c from the
                // transpose.
                let b = load8(a, bj, bj);
                let bt = transpose8(b);
                let mut s = b;
                for c in 0..8 {
                    s[c] = _mm512_mask_blend_pd(((1u16 << c) - 1) as u8, b[c], bt[c]);
                }
                store8(a, bj, bj, s);
                for bi in (bj + 1)..nb {
                    store8(a, bj, bi, transpose8(load8(a, bi, bj)));
                }
            }
        }
        crate::backend::fixed::symmetrize::mirror_lower_pairs(a, 8 * nb);
    }

    /// Transposes the 4 × 4 block whose columns are `r`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn transpose4(r: [__m256d; 4]) -> [__m256d; 4] {
        let t0 = _mm256_unpacklo_pd(r[0], r[1]);
        let t1 = _mm256_unpackhi_pd(r[0], r[1]);
        let t2 = _mm256_unpacklo_pd(r[2], r[3]);
        let t3 = _mm256_unpackhi_pd(r[2], r[3]);
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }

    /// The 4 × 4 block at rows 4 bi.., columns 4 bj...
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn load4<const N: usize>(
        a: &ArrayMatrix<f64, N, N>,
        bi: usize,
        bj: usize,
    ) -> [__m256d; 4] {
        let mut v = [_mm256_setzero_pd(); 4];
        for (c, v) in v.iter_mut().enumerate() {
            let col = &a[4 * bj + c][4 * bi..4 * bi + 4];
            // SAFETY: `col` holds 4 f64 (the slice is bounds-checked).
            *v = unsafe { _mm256_loadu_pd(col.as_ptr()) };
        }
        v
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn store4<const N: usize>(
        a: &mut ArrayMatrix<f64, N, N>,
        bi: usize,
        bj: usize,
        v: [__m256d; 4],
    ) {
        for (c, v) in v.into_iter().enumerate() {
            let col = &mut a[4 * bj + c][4 * bi..4 * bi + 4];
            // SAFETY: `col` holds 4 f64 (the slice is bounds-checked).
            unsafe { _mm256_storeu_pd(col.as_mut_ptr(), v) }
        }
    }

    /// `(A + Aᵀ)/2` in 4 × 4 blocks (module docs).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn symmetrize_avx2<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 4;
        let half = _mm256_set1_pd(0.5);
        let (load, store) = (load4::<N>, store4::<N>);
        for bj in 0..nb {
            let b = load(a, bj, bj);
            let bt = transpose4(b);
            let mut s = b;
            for c in 0..4 {
                let avg = _mm256_mul_pd(_mm256_add_pd(b[c], bt[c]), half);
                // Blend mask: bit k set takes `avg` in lane k; lane c keeps b.
                s[c] = match c {
                    0 => _mm256_blend_pd::<0b1110>(b[c], avg),
                    1 => _mm256_blend_pd::<0b1101>(b[c], avg),
                    2 => _mm256_blend_pd::<0b1011>(b[c], avg),
                    _ => _mm256_blend_pd::<0b0111>(b[c], avg),
                };
            }
            store(a, bj, bj, s);
            for bi in (bj + 1)..nb {
                let x = load(a, bi, bj);
                let yt = transpose4(load(a, bj, bi));
                let mut s = x;
                for c in 0..4 {
                    s[c] = _mm256_mul_pd(_mm256_add_pd(x[c], yt[c]), half);
                }
                store(a, bi, bj, s);
                store(a, bj, bi, transpose4(s));
            }
        }
        scalar_pairs(a, 4 * nb);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A matrix with distinct, sign-mixed entries of varied exponent (also
    /// for the kernels' tests).
    pub(crate) fn matrix<const N: usize>(seed: u64) -> ArrayMatrix<f64, N, N> {
        let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        ArrayMatrix(std::array::from_fn(|_| {
            std::array::from_fn(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                let m = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                m * 10f64.powi((s % 7) as i32 - 3)
            })
        }))
    }

    fn check<const N: usize>() {
        for seed in 0..5 {
            let a = matrix::<N>(seed + 1);
            // The definition, entry by entry.
            let want: ArrayMatrix<f64, N, N> = ArrayMatrix(std::array::from_fn(|j| {
                std::array::from_fn(|i| {
                    if i == j {
                        a[j][i]
                    } else {
                        (a[j][i] + a[i][j]) * 0.5
                    }
                })
            }));
            let mut s = a;
            scalar_pairs(&mut s, 0);
            assert_eq!(s, want, "scalar, n = {N}");
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    let mut v = a;
                    // SAFETY: AVX2 detected.
                    unsafe { x86::symmetrize_avx2(&mut v) };
                    assert_eq!(v, want, "AVX2, n = {N}");
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    let mut v = a;
                    // SAFETY: AVX-512 F detected.
                    unsafe { x86::symmetrize_avx512(&mut v) };
                    assert_eq!(v, want, "AVX-512, n = {N}");
                }
            }
        }
    }

    fn check_mirror<const N: usize>() {
        let a = matrix::<N>(7);
        let want: ArrayMatrix<f64, N, N> = ArrayMatrix(std::array::from_fn(|j| {
            std::array::from_fn(|i| if i > j { a[i][j] } else { a[j][i] })
        }));
        let mut s = a;
        mirror_pairs(&mut s, 0);
        assert_eq!(s, want, "scalar mirror, n = {N}");
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut v = a;
                // SAFETY: AVX2 detected.
                unsafe { x86_mirror4::mirror_avx2(&mut v) };
                assert_eq!(v, want, "AVX2 mirror, n = {N}");
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                let mut v = a;
                // SAFETY: AVX-512 F detected.
                unsafe { x86::mirror_avx512(&mut v) };
                assert_eq!(v, want, "AVX-512 mirror, n = {N}");
            }
        }
    }

    fn check_mirror_lower<const N: usize>() {
        let a = matrix::<N>(9);
        let want: ArrayMatrix<f64, N, N> = ArrayMatrix(std::array::from_fn(|j| {
            std::array::from_fn(|i| if i < j { a[i][j] } else { a[j][i] })
        }));
        let mut s = a;
        mirror_lower_pairs(&mut s, 0);
        assert_eq!(s, want, "scalar lower mirror, n = {N}");
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut v = a;
                // SAFETY: AVX2 detected.
                unsafe { x86_mirror4::mirror_lower_avx2(&mut v) };
                assert_eq!(v, want, "AVX2 lower mirror, n = {N}");
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                let mut v = a;
                // SAFETY: AVX-512 F detected.
                unsafe { x86::mirror_lower_avx512(&mut v) };
                assert_eq!(v, want, "AVX-512 lower mirror, n = {N}");
            }
        }
    }

    #[test]
    fn every_level_mirrors_the_lower_triangle() {
        check_mirror_lower::<1>();
        check_mirror_lower::<3>();
        check_mirror_lower::<4>();
        check_mirror_lower::<7>();
        check_mirror_lower::<8>();
        check_mirror_lower::<12>();
        check_mirror_lower::<18>();
        check_mirror_lower::<27>();
        check_mirror_lower::<90>();
    }

    #[test]
    fn every_level_mirrors_the_upper_triangle() {
        check_mirror::<1>();
        check_mirror::<3>();
        check_mirror::<4>();
        check_mirror::<7>();
        check_mirror::<8>();
        check_mirror::<12>();
        check_mirror::<16>();
        check_mirror::<18>();
        check_mirror::<27>();
    }

    #[test]
    fn every_level_is_the_definition_bit_for_bit() {
        // Whole blocks, tails of every length, smaller than one block.
        check::<1>();
        check::<2>();
        check::<3>();
        check::<4>();
        check::<5>();
        check::<7>();
        check::<8>();
        check::<9>();
        check::<12>();
        check::<15>();
        check::<16>();
        check::<18>();
        check::<20>();
        check::<24>();
        check::<27>();
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86_mirror4 {
    use std::arch::x86_64::*;

    use crate::backend::fixed::matrix::ArrayMatrix;
    use crate::backend::fixed::symmetrize::mirror_pairs;
    use crate::backend::fixed::symmetrize::x86::{load4, store4, transpose4};

    /// The upper triangle copied onto the lower one, in 4 × 4 blocks.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn mirror_avx2<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 4;
        for bj in 0..nb {
            let b = load4(a, bj, bj);
            let bt = transpose4(b);
            // Column c takes rows below c from the transpose.
            let s = [
                _mm256_blend_pd::<0b1110>(b[0], bt[0]),
                _mm256_blend_pd::<0b1100>(b[1], bt[1]),
                _mm256_blend_pd::<0b1000>(b[2], bt[2]),
                b[3],
            ];
            store4(a, bj, bj, s);
            for bi in (bj + 1)..nb {
                store4(a, bi, bj, transpose4(load4(a, bj, bi)));
            }
        }
        mirror_pairs(a, 4 * nb);
    }

    /// The lower triangle copied onto the upper one, in 4 × 4 blocks.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn mirror_lower_avx2<const N: usize>(a: &mut ArrayMatrix<f64, N, N>) {
        let nb = N / 4;
        for bj in 0..nb {
            let b = load4(a, bj, bj);
            let bt = transpose4(b);
            // Column c takes rows above c from the transpose.
            let s = [
                b[0],
                _mm256_blend_pd::<0b0001>(b[1], bt[1]),
                _mm256_blend_pd::<0b0011>(b[2], bt[2]),
                _mm256_blend_pd::<0b0111>(b[3], bt[3]),
            ];
            store4(a, bj, bj, s);
            for bi in (bj + 1)..nb {
                store4(a, bj, bi, transpose4(load4(a, bi, bj)));
            }
        }
        crate::backend::fixed::symmetrize::mirror_lower_pairs(a, 4 * nb);
    }
}
