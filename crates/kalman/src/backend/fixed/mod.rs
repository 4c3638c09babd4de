//! The compile-time-sized backend: stack arrays of compile-time shape
//! ([`matrix`]), products in axpy form ([`kernels`]), the rank-m Joseph
//! update ([`update`]), in-register symmetrisation ([`symmetrize`]), and
//! the step compiled per SIMD level (`backend::simd`).

// Numerical kernels index several arrays with the same loop variables.
#![allow(clippy::needless_range_loop)]

pub(crate) mod adaptive;
pub(crate) mod arrays;
mod dual;
pub(crate) mod kernels;
pub(crate) mod ldl;
pub(crate) mod matrix;
pub(crate) mod symmetrize;
pub(crate) mod update;

pub use crate::backend::simd::SimdLevel;
pub use dual::FixedDual;

use faer::MatRef;

use super::{Backend, sealed};
use crate::backend::simd::Arithmetic;
use crate::covariance::CovarianceUpdate;
use crate::error::check_dim;
use crate::update::UpdateStats;
use crate::{Result, Scalar};
use adaptive::{adapt_q, adapt_r};
use kernels::predict_covariance;
use matrix::ArrayMatrix;
use update::SmallUpdate;

/// `N` states and `M` measurement components fixed at compile time: stack
/// arrays and the run-time-dispatched SIMD kernels (see the
/// [module docs](super)).
///
/// A filter holds about 10 N² scalars inside itself: box it (or use
/// [`Dynamic`](super::Dynamic)) for large N.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fixed<const N: usize, const M: usize>;

impl<const N: usize, const M: usize> sealed::Sealed for Fixed<N, M> {}

impl<T: Scalar, const N: usize, const M: usize> Backend<T> for Fixed<N, M> {
    const STATES: Option<usize> = Some(N);
    const DISPATCHED: bool = true;
    type StateVec = [T; N];
    type MeasVec = [T; M];
    type StateMat = ArrayMatrix<T, N, N>;
    type MeasJac = ArrayMatrix<T, M, N>;
    type MeasMat = ArrayMatrix<T, M, M>;
    type Update = SmallUpdate<T, N, M>;

    fn check_sizes(n: usize, m: usize) -> Result<()> {
        check_dim("model states (fast filter size N)", N, n)?;
        check_dim("model measurements (fast filter size MM)", M, m)
    }

    fn new_update(_: usize, _: usize) -> Self::Update {
        SmallUpdate::new()
    }

    #[inline(always)]
    fn predict_covariance<K: Arithmetic>(
        f: &ArrayMatrix<T, N, N>,
        p: &ArrayMatrix<T, N, N>,
        q: &ArrayMatrix<T, N, N>,
        fp: &mut ArrayMatrix<T, N, N>,
        out: &mut ArrayMatrix<T, N, N>,
    ) {
        predict_covariance::<K, T, N>(f, p, q, fp, out);
    }

    #[inline(always)]
    fn predict_covariance_identity<K: Arithmetic>(
        p: &ArrayMatrix<T, N, N>,
        q: &ArrayMatrix<T, N, N>,
        out: &mut ArrayMatrix<T, N, N>,
    ) {
        kernels::predict_covariance_identity::<K, T, N>(p, q, out);
    }

    #[inline(always)]
    fn select(upd: &mut Self::Update, innovation: &[T; M]) {
        upd.select(innovation);
    }

    #[inline(always)]
    fn update<K: Arithmetic>(
        upd: &mut Self::Update,
        what: &'static str,
        step: u64,
        x_prior: &[T; N],
        p_prior: &ArrayMatrix<T, N, N>,
        h: &ArrayMatrix<T, M, N>,
        r: &ArrayMatrix<T, M, M>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        x_post: &mut [T; N],
        p_post: &mut ArrayMatrix<T, N, N>,
    ) -> Result<UpdateStats<T>> {
        // The filters size `frozen` by the model's states, N here.
        let frozen = frozen.and_then(|f| <&[bool; N]>::try_from(f).ok());
        upd.update::<K>(
            what, step, x_prior, p_prior, h, r, form, frozen, x_post, p_post,
        )
    }

    #[inline(always)]
    fn active(upd: &Self::Update) -> &[usize] {
        &upd.active[..upd.used]
    }

    fn gain(upd: &Self::Update) -> MatRef<'_, T> {
        MatRef::from_column_major_slice(&upd.k.as_flattened()[..N * upd.used], N, upd.used)
    }

    #[inline(always)]
    fn scatter_s(upd: &Self::Update, s_full: &mut ArrayMatrix<T, M, M>) {
        upd.scatter_s(s_full);
    }

    fn adapt_q(q: &mut ArrayMatrix<T, N, N>, alpha: f64, dx: &[T; N]) {
        adapt_q(q, alpha, dx);
    }

    fn adapt_r(
        upd: &mut Self::Update,
        r: &mut ArrayMatrix<T, M, M>,
        alpha: f64,
        residual: &[T; M],
        p_post: &ArrayMatrix<T, N, N>,
    ) {
        adapt_r(r, alpha, &upd.active[..upd.used], residual, &upd.ht, p_post);
    }
}
