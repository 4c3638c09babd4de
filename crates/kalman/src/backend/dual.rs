//! The dual EKF's backends: a state filter (n states, m components) and a
//! parameter filter (p parameters, the same m components) side by side,
//! and the cross matrices between them: `∂f/∂θ` and `W = ∂x/∂θ` (n × p),
//! `∂f_θ/∂x` (p × n), `H_θ` (m × p).
//!
//! [`Dynamic`](super::Dynamic) is the run-time-sized dual backend;
//! [`FixedDual<N, P, M>`](super::FixedDual) the compile-time one, whose
//! two corrections run phase by phase side by side.

use std::fmt::Debug;

use super::simd::Arithmetic;
use super::{Backend, MatrixStorage, VectorStorage, sealed};
use crate::covariance::CovarianceUpdate;
use crate::model::MeasurementParamJacobian;
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

/// The state filter's backend of `B`.
pub(crate) type StateOf<T, B> = <B as DualBackend<T>>::X;
/// The parameter filter's backend of `B`.
pub(crate) type ParamOf<T, B> = <B as DualBackend<T>>::Theta;
type XVec<T, B> = <StateOf<T, B> as Backend<T>>::StateVec;
type XMat<T, B> = <StateOf<T, B> as Backend<T>>::StateMat;
type XJac<T, B> = <StateOf<T, B> as Backend<T>>::MeasJac;
type TVec<T, B> = <ParamOf<T, B> as Backend<T>>::StateVec;
type TMat<T, B> = <ParamOf<T, B> as Backend<T>>::StateMat;
type TJac<T, B> = <ParamOf<T, B> as Backend<T>>::MeasJac;
type MVec<T, B> = <StateOf<T, B> as Backend<T>>::MeasVec;
type MMat<T, B> = <StateOf<T, B> as Backend<T>>::MeasMat;

/// Storage and kernels of a dual filter: a state filter and a parameter
/// filter on one measurement, and the n × p matrices between them
/// ([`Dynamic`](super::Dynamic) or [`FixedDual`](super::FixedDual)).
/// Sealed: its items are the filter's internals.
pub trait DualBackend<T: Scalar>: sealed::Sealed + Debug + Send + Sync + Sized + 'static {
    /// The state filter's backend.
    #[doc(hidden)]
    type X: Backend<T>;
    /// The parameter filter's backend, on the same measurement.
    #[doc(hidden)]
    type Theta: Backend<
            T,
            MeasVec = <Self::X as Backend<T>>::MeasVec,
            MeasMat = <Self::X as Backend<T>>::MeasMat,
        >;
    /// An n × p matrix (`∂f/∂θ`, `W`).
    #[doc(hidden)]
    type Sensitivity: MatrixStorage<T>;
    /// A p × n matrix (`∂f_θ/∂x`).
    #[doc(hidden)]
    type ParamStateJac: MatrixStorage<T>;
    /// Whether [`corrections`](Self::corrections) runs every check before
    /// its first write, so that `P_x⁺` may go straight into the filter.
    #[doc(hidden)]
    const CHECKS_BEFORE_WRITES: bool;

    /// Errors unless the backend can hold a model of this size.
    #[doc(hidden)]
    fn check_sizes(n: usize, p: usize, m: usize) -> Result<()>;

    /// The parameter filter's update buffers (it reports no statistics).
    #[doc(hidden)]
    fn new_param_update(p: usize, m: usize) -> <Self::Theta as Backend<T>>::Update;

    /// `out = ∂f/∂θ + F W` (the recurrent `W⁻`).
    #[doc(hidden)]
    fn sensitivity_prior<K: Arithmetic>(
        out: &mut Self::Sensitivity,
        f_theta: &Self::Sensitivity,
        f: &XMat<T, Self>,
        w: &Self::Sensitivity,
    );

    /// `h_theta += H W⁻`.
    #[doc(hidden)]
    fn add_state_path<K: Arithmetic>(
        h_theta: &mut TJac<T, Self>,
        h: &XJac<T, Self>,
        w_prior: &Self::Sensitivity,
    );

    /// The recurrent `W = W⁻ − K_x (H_a W⁻)` into the workspace's
    /// `w_post`, over the `used` components of the state filter's last
    /// update.
    #[doc(hidden)]
    fn sensitivity_post<K: Arithmetic>(ws: &mut DualWorkspace<T, Self>, used: usize);

    /// The state correction (paper Eqs. 23–25) and the parameter
    /// correction (Eqs. 26–28, 31, `H_θ` by [`parameter_jacobian`]) from
    /// the workspace's priors, on the components both filters selected.
    /// Errors come in the order of running the two one after the other;
    /// `P_x⁺` goes to `p_x_out` if given (only when
    /// [`CHECKS_BEFORE_WRITES`](Self::CHECKS_BEFORE_WRITES)), else into the
    /// workspace.
    #[doc(hidden)]
    #[allow(clippy::too_many_arguments)]
    fn corrections<K: Arithmetic, M: MeasurementParamJacobian<T>>(
        ws: &mut DualWorkspace<T, Self>,
        model: &M,
        r_x: &MMat<T, Self>,
        r_theta: &MMat<T, Self>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        step: u64,
        p_x_out: Option<&mut XMat<T, Self>>,
    ) -> Result<UpdateStats<T>>;
}

/// Buffers of the dual step, allocated once when the filter is built.
#[derive(Debug)]
pub struct DualWorkspace<T: Scalar, B: DualBackend<T>> {
    pub(crate) theta_prior: TVec<T, B>,
    pub(crate) p_theta_prior: TMat<T, B>,
    pub(crate) theta_post: TVec<T, B>,
    pub(crate) p_theta_post: TMat<T, B>,
    /// `∂f_θ/∂θ`, `∂f_θ/∂x` and the scratch of `F_θ P_θ F_θᵀ`.
    pub(crate) f_tt: TMat<T, B>,
    pub(crate) f_tx: B::ParamStateJac,
    pub(crate) ftp: TMat<T, B>,
    pub(crate) x_prior: XVec<T, B>,
    pub(crate) p_x_prior: XMat<T, B>,
    pub(crate) x_post: XVec<T, B>,
    pub(crate) p_x_post: XMat<T, B>,
    pub(crate) f: XMat<T, B>,
    pub(crate) fp: XMat<T, B>,
    pub(crate) f_theta: B::Sensitivity,
    /// `∂x⁻/∂θ` of this step and the recurrent `W` after it.
    pub(crate) w_prior: B::Sensitivity,
    pub(crate) w_post: B::Sensitivity,
    pub(crate) h: XJac<T, B>,
    pub(crate) h_theta: TJac<T, B>,
    /// `H_a W⁻` (m × p) of the dynamic recurrent update.
    pub(crate) hw: TJac<T, B>,
    pub(crate) yhat: MVec<T, B>,
    pub(crate) innovation: MVec<T, B>,
    pub(crate) residual: MVec<T, B>,
    pub(crate) s_full: MMat<T, B>,
    pub(crate) upd_x: <StateOf<T, B> as Backend<T>>::Update,
    pub(crate) upd_theta: <ParamOf<T, B> as Backend<T>>::Update,
}

impl<T: Scalar, B: DualBackend<T>> DualWorkspace<T, B> {
    pub(crate) fn new(n: usize, p: usize, m: usize) -> Self {
        let zero = T::zero();
        Self {
            theta_prior: VectorStorage::filled(p, zero),
            p_theta_prior: MatrixStorage::filled(p, p, zero),
            theta_post: VectorStorage::filled(p, zero),
            p_theta_post: MatrixStorage::filled(p, p, zero),
            f_tt: MatrixStorage::filled(p, p, zero),
            f_tx: MatrixStorage::filled(p, n, zero),
            ftp: MatrixStorage::filled(p, p, zero),
            x_prior: VectorStorage::filled(n, zero),
            p_x_prior: MatrixStorage::filled(n, n, zero),
            x_post: VectorStorage::filled(n, zero),
            p_x_post: MatrixStorage::filled(n, n, zero),
            f: MatrixStorage::filled(n, n, zero),
            fp: MatrixStorage::filled(n, n, zero),
            f_theta: MatrixStorage::filled(n, p, zero),
            w_prior: MatrixStorage::filled(n, p, zero),
            w_post: MatrixStorage::filled(n, p, zero),
            h: MatrixStorage::filled(m, n, zero),
            h_theta: MatrixStorage::filled(m, p, zero),
            hw: MatrixStorage::filled(m, p, zero),
            yhat: VectorStorage::filled(m, zero),
            innovation: VectorStorage::filled(m, T::nan()),
            residual: VectorStorage::filled(m, zero),
            s_full: MatrixStorage::filled(m, m, T::nan()),
            upd_x: <StateOf<T, B> as Backend<T>>::new_update(n, m),
            upd_theta: B::new_param_update(p, m),
        }
    }
}

/// The parameter filter's measurement Jacobian at the priors, paper
/// Eq. 31: `H_θ = ∂h/∂θ + H_x W⁻`, where `W⁻` is `∂f/∂θ` (static) or the
/// recurrent derivative.
#[inline(always)]
pub(crate) fn parameter_jacobian<T, B, K, M>(ws: &mut DualWorkspace<T, B>, model: &M) -> Result<()>
where
    T: Scalar,
    B: DualBackend<T>,
    K: Arithmetic,
    M: MeasurementParamJacobian<T>,
{
    ws.h_theta.fill_zero();
    model.dh_dtheta(
        ws.x_prior.as_ref(),
        ws.theta_prior.as_ref(),
        ws.h_theta.view_mut(),
    )?;
    B::add_state_path::<K>(&mut ws.h_theta, &ws.h, &ws.w_prior);
    match ws.h_theta.first_bad_row() {
        Some(index) => Err(KalmanError::NonFinite {
            what: "parameter measurement Jacobian",
            index,
        }),
        None => Ok(()),
    }
}
