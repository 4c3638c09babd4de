//! The run-time-sized backend: faer matrices and kernels.

use faer::{Accum, Mat, MatRef};

use super::{Backend, DualBackend, DualWorkspace, MatrixStorage, parameter_jacobian, sealed};
use crate::Result;
use crate::Scalar;
use crate::adaptive;
use crate::backend::simd::Arithmetic;
use crate::covariance::CovarianceUpdate;
use crate::linalg;
use crate::model::MeasurementParamJacobian;
use crate::update::{self, UpdateStats, UpdateWorkspace};

/// Sizes known at run time: faer matrices, blocked products and Cholesky
/// (see the [module docs](super)).
#[derive(Debug, Clone, Copy, Default)]
pub struct Dynamic;

impl sealed::Sealed for Dynamic {}

/// The update buffers and the scratch of the adaptive R.
#[derive(Debug)]
pub struct DynamicUpdate<T> {
    upd: UpdateWorkspace<T>,
    /// `P⁺ H_aᵀ` (n × m) and `H_a P⁺ H_aᵀ` (m × m) of the adaptive R.
    r_tmp: Mat<T>,
    r_hph: Mat<T>,
}

impl<T: Scalar> Backend<T> for Dynamic {
    const STATES: Option<usize> = None;
    const DISPATCHED: bool = false;
    type StateVec = Vec<T>;
    type MeasVec = Vec<T>;
    type StateMat = Mat<T>;
    type MeasJac = Mat<T>;
    type MeasMat = Mat<T>;
    type Update = DynamicUpdate<T>;

    fn check_sizes(_: usize, _: usize) -> Result<()> {
        Ok(())
    }

    fn new_update(n: usize, m: usize) -> Self::Update {
        DynamicUpdate {
            upd: UpdateWorkspace::new(n, m),
            r_tmp: Mat::zeros(n, m),
            r_hph: Mat::zeros(m, m),
        }
    }

    fn predict_covariance<K: Arithmetic>(
        f: &Mat<T>,
        p: &Mat<T>,
        q: &Mat<T>,
        fp: &mut Mat<T>,
        out: &mut Mat<T>,
    ) {
        update::predict_covariance(
            f.as_ref(),
            p.as_ref(),
            q.as_ref(),
            fp.as_mut(),
            out.as_mut(),
        );
    }

    fn predict_covariance_identity<K: Arithmetic>(p: &Mat<T>, q: &Mat<T>, out: &mut Mat<T>) {
        out.copy_from(q);
        *out += p;
        linalg::symmetrize(out.as_mut());
    }

    fn select(upd: &mut Self::Update, innovation: &Vec<T>) {
        upd.upd.select(innovation, None);
    }

    fn update<K: Arithmetic>(
        upd: &mut Self::Update,
        what: &'static str,
        step: u64,
        x_prior: &Vec<T>,
        p_prior: &Mat<T>,
        h: &Mat<T>,
        r: &Mat<T>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        x_post: &mut Vec<T>,
        p_post: &mut Mat<T>,
    ) -> Result<UpdateStats<T>> {
        upd.upd.update(
            what,
            step,
            x_prior,
            p_prior.as_ref(),
            h.as_ref(),
            r.as_ref(),
            form,
            frozen,
            x_post,
            p_post.as_mut(),
        )
    }

    fn active(upd: &Self::Update) -> &[usize] {
        &upd.upd.active[..upd.upd.used]
    }

    fn gain(upd: &Self::Update) -> MatRef<'_, T> {
        upd.upd.gain()
    }

    fn scatter_s(upd: &Self::Update, s_full: &mut Mat<T>) {
        s_full.fill(T::nan());
        let act = &upd.upd.active[..upd.upd.used];
        for (a, &i) in act.iter().enumerate() {
            for (b, &k) in act.iter().enumerate() {
                s_full[(i, k)] = upd.upd.s[(a, b)];
            }
        }
    }

    fn adapt_q(q: &mut Mat<T>, alpha: f64, dx: &Vec<T>) {
        adaptive::adapt_q(q.view_mut(), alpha, dx);
    }

    fn adapt_r(
        upd: &mut Self::Update,
        r: &mut Mat<T>,
        alpha: f64,
        residual: &Vec<T>,
        p_post: &Mat<T>,
    ) {
        let u = &upd.upd;
        adaptive::adapt_r(
            r.as_mut(),
            alpha,
            &u.active[..u.used],
            residual,
            u.h_active(),
            p_post.as_ref(),
            upd.r_tmp.as_mut(),
            upd.r_hph.as_mut(),
        );
    }
}

/// The dual EKF on faer: the two corrections one after the other.
impl<T: Scalar> DualBackend<T> for Dynamic {
    type X = Dynamic;
    type Theta = Dynamic;
    type Sensitivity = Mat<T>;
    type ParamStateJac = Mat<T>;
    // The parameter correction's checks follow the state's posterior.
    const CHECKS_BEFORE_WRITES: bool = false;

    fn check_sizes(_: usize, _: usize, _: usize) -> Result<()> {
        Ok(())
    }

    fn new_param_update(p: usize, m: usize) -> DynamicUpdate<T> {
        <Self as Backend<T>>::new_update(p, m)
    }

    fn sensitivity_prior<K: Arithmetic>(
        out: &mut Mat<T>,
        f_theta: &Mat<T>,
        f: &Mat<T>,
        w: &Mat<T>,
    ) {
        out.copy_from(f_theta);
        linalg::mul(out.as_mut(), Accum::Add, f.as_ref(), w.as_ref(), T::one());
    }

    fn add_state_path<K: Arithmetic>(h_theta: &mut Mat<T>, h: &Mat<T>, w_prior: &Mat<T>) {
        linalg::mul(
            h_theta.as_mut(),
            Accum::Add,
            h.as_ref(),
            w_prior.as_ref(),
            T::one(),
        );
    }

    fn sensitivity_post<K: Arithmetic>(ws: &mut DualWorkspace<T, Self>, used: usize) {
        ws.w_post.copy_from(&ws.w_prior);
        if used > 0 {
            let p = ws.w_prior.ncols();
            let mut hw = ws.hw.as_mut().submatrix_mut(0, 0, used, p);
            let upd = &ws.upd_x.upd;
            linalg::mul(
                hw.as_mut(),
                Accum::Replace,
                upd.h_active(),
                ws.w_prior.as_ref(),
                T::one(),
            );
            linalg::mul(
                ws.w_post.as_mut(),
                Accum::Add,
                upd.gain(),
                hw.as_ref(),
                -T::one(),
            );
        }
    }

    fn corrections<K: Arithmetic, M: MeasurementParamJacobian<T>>(
        ws: &mut DualWorkspace<T, Self>,
        model: &M,
        r_x: &Mat<T>,
        r_theta: &Mat<T>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        step: u64,
        _: Option<&mut Mat<T>>,
    ) -> Result<UpdateStats<T>> {
        let stats = <Self as Backend<T>>::update::<K>(
            &mut ws.upd_x,
            "innovation covariance",
            step,
            &ws.x_prior,
            &ws.p_x_prior,
            &ws.h,
            r_x,
            form,
            None,
            &mut ws.x_post,
            &mut ws.p_x_post,
        )?;
        parameter_jacobian::<T, Self, K, M>(ws, model)?;
        <Self as Backend<T>>::update::<K>(
            &mut ws.upd_theta,
            "parameter innovation covariance",
            step,
            &ws.theta_prior,
            &ws.p_theta_prior,
            &ws.h_theta,
            r_theta,
            form,
            frozen,
            &mut ws.theta_post,
            &mut ws.p_theta_post,
        )?;
        Ok(stats)
    }
}
