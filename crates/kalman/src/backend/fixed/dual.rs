//! The dual EKF on fixed-size arrays: `N` states, `P` parameters, `M`
//! measurement components, the two corrections run phase by phase side by
//! side.

use super::kernels::{self, Init};
use super::matrix::ArrayMatrix;
use super::update::SmallUpdate;
use super::{Fixed, sealed};
use crate::backend::simd::Arithmetic;
use crate::backend::{DualBackend, DualWorkspace, parameter_jacobian};
use crate::covariance::CovarianceUpdate;
use crate::error::check_dim;
use crate::model::MeasurementParamJacobian;
use crate::update::UpdateStats;
use crate::{Result, Scalar};

/// `N` states, `P` parameters and `M` measurement components fixed at
/// compile time: the dual filter's [`Fixed`] backend.
#[derive(Debug, Clone, Copy, Default)]
pub struct FixedDual<const N: usize, const P: usize, const M: usize>;

impl<const N: usize, const P: usize, const M: usize> sealed::Sealed for FixedDual<N, P, M> {}

impl<T: Scalar, const N: usize, const P: usize, const M: usize> DualBackend<T>
    for FixedDual<N, P, M>
{
    type X = Fixed<N, M>;
    type Theta = Fixed<P, M>;
    type Sensitivity = ArrayMatrix<T, N, P>;
    type ParamStateJac = ArrayMatrix<T, P, N>;
    const CHECKS_BEFORE_WRITES: bool = true;

    fn check_sizes(n: usize, p: usize, m: usize) -> Result<()> {
        check_dim("model states (fast filter size N)", N, n)?;
        check_dim("model parameters (fast filter size P)", P, p)?;
        check_dim("model measurements (fast filter size MM)", M, m)
    }

    fn new_param_update(_: usize, _: usize) -> SmallUpdate<T, P, M> {
        SmallUpdate::without_stats()
    }

    #[inline(always)]
    fn sensitivity_prior<K: Arithmetic>(
        out: &mut ArrayMatrix<T, N, P>,
        f_theta: &ArrayMatrix<T, N, P>,
        f: &ArrayMatrix<T, N, N>,
        w: &ArrayMatrix<T, N, P>,
    ) {
        kernels::axpy_columns::<K, T, N>(
            &mut out[..],
            Init::From(&f_theta[..]),
            T::one(),
            &f[..],
            N,
            P,
            |k, c| w[c][k],
        );
    }

    #[inline(always)]
    fn add_state_path<K: Arithmetic>(
        h_theta: &mut ArrayMatrix<T, M, P>,
        h: &ArrayMatrix<T, M, N>,
        w_prior: &ArrayMatrix<T, N, P>,
    ) {
        kernels::axpy_columns::<K, T, M>(
            &mut h_theta[..],
            Init::InPlace,
            T::one(),
            &h[..],
            N,
            P,
            |k, c| w_prior[c][k],
        );
    }

    #[inline(always)]
    fn sensitivity_post<K: Arithmetic>(ws: &mut DualWorkspace<T, Self>, used: usize) {
        let (upd, w_prior) = (&ws.upd_x, &ws.w_prior);
        for c in 0..P {
            let mut acc = w_prior[c];
            for a in 0..used {
                let mut hw = T::zero();
                for k in 0..N {
                    hw = K::madd(upd.ht[a][k], w_prior[c][k], hw);
                }
                let s = -hw;
                for (x, &kv) in acc.iter_mut().zip(&upd.k[a]) {
                    *x = K::madd(kv, s, *x);
                }
            }
            ws.w_post[c] = acc;
        }
    }

    #[inline(always)]
    fn corrections<K: Arithmetic, MD: MeasurementParamJacobian<T>>(
        ws: &mut DualWorkspace<T, Self>,
        model: &MD,
        r_x: &ArrayMatrix<T, M, M>,
        r_theta: &ArrayMatrix<T, M, M>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        step: u64,
        p_x_out: Option<&mut ArrayMatrix<T, N, N>>,
    ) -> Result<UpdateStats<T>> {
        let frozen = frozen.and_then(|f| <&[bool; P]>::try_from(f).ok());
        // With every component used (the common case) the count is a
        // compile-time constant and the short loops over components unroll.
        if ws.upd_x.used == M {
            side_by_side::<K, T, MD, N, P, M>(
                ws, M, model, r_x, r_theta, form, frozen, step, p_x_out,
            )
        } else {
            let used = ws.upd_x.used;
            side_by_side::<K, T, MD, N, P, M>(
                ws, used, model, r_x, r_theta, form, frozen, step, p_x_out,
            )
        }
    }
}

/// Both corrections for the first `ma` used components. Neither needs
/// anything of the other (both start from the priors and share the
/// innovation), so they run phase by phase: each phase is a short chain of
/// dependent operations (the 4 × 4 LDLᵀ factor, the substitutions), and
/// the two chains overlap in the CPU instead of following each other.
/// Errors come in the order of running the two one after the other: the
/// state's first, then `H_θ`'s, then the parameters'; nothing is written
/// before the last check.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn side_by_side<K, T, MD, const N: usize, const P: usize, const M: usize>(
    ws: &mut DualWorkspace<T, FixedDual<N, P, M>>,
    ma: usize,
    model: &MD,
    r_x: &ArrayMatrix<T, M, M>,
    r_theta: &ArrayMatrix<T, M, M>,
    form: CovarianceUpdate,
    frozen: Option<&[bool; P]>,
    step: u64,
    p_x_out: Option<&mut ArrayMatrix<T, N, N>>,
) -> Result<UpdateStats<T>>
where
    K: Arithmetic,
    T: Scalar,
    MD: MeasurementParamJacobian<T>,
{
    debug_assert_eq!(ws.upd_theta.used, ma);
    ws.upd_x
        .innovation_covariance::<K>(ma, &ws.p_x_prior, &ws.h, r_x)?;
    ws.upd_x.factor(ma, "innovation covariance", step)?;
    parameter_jacobian::<T, FixedDual<N, P, M>, K, MD>(ws, model)?;
    let (ux, ut) = (&mut ws.upd_x, &mut ws.upd_theta);
    ut.innovation_covariance::<K>(ma, &ws.p_theta_prior, &ws.h_theta, r_theta)?;
    ut.factor(ma, "parameter innovation covariance", step)?;
    let form_x = ux.gain::<K>(ma, form, None);
    let form_theta = ut.gain::<K>(ma, form, frozen);
    let p_x_post = match p_x_out {
        Some(p) => p,
        None => &mut ws.p_x_post,
    };
    let stats = ux.posterior::<K>(
        ma,
        &ws.x_prior,
        &ws.p_x_prior,
        form_x,
        &mut ws.x_post,
        p_x_post,
    );
    ut.posterior::<K>(
        ma,
        &ws.theta_prior,
        &ws.p_theta_prior,
        form_theta,
        &mut ws.theta_post,
        &mut ws.p_theta_post,
    );
    Ok(stats)
}
