//! The fixed-size dual EKF (Wan & Nelson; paper Eqs. 19–31).

use faer::MatRef;

use crate::adaptive::NoiseAdaptation;
use crate::backend::fixed::arrays::{self as common, check_size};
use crate::backend::fixed::kernels::{self, Init};
use crate::backend::fixed::matrix::{self, ArrayMatrix, view, zeros};
use crate::backend::fixed::update::SmallUpdate;
use crate::backend::simd::{Arithmetic, Fused256, Fused512, Plain, SimdLevel};
use crate::bounds::Bounds;
use crate::checkpoint::{self, DualEkfCheckpoint};
use crate::covariance::CovarianceUpdate;
use crate::covariance::{CovarianceRepair, RepairWorkspace};
use crate::diagnostics::{NisMonitor, StepReport};
use crate::dual_ekf::{DualEkfConfig, ParamJacobianMode};
use crate::ekf::{innovation, report_with_repair};
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::model::{
    ConstantParameters, MeasurementJacobian, MeasurementParamJacobian, ParameterProcessJacobian,
    ProcessJacobian, ProcessParamJacobian,
};
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

#[derive(Debug, Clone)]
struct Workspace<T, const N: usize, const P: usize, const MM: usize> {
    theta_prior: [T; P],
    p_theta_prior: ArrayMatrix<T, P, P>,
    theta_post: [T; P],
    p_theta_post: ArrayMatrix<T, P, P>,
    f_tt: ArrayMatrix<T, P, P>,
    f_tx: ArrayMatrix<T, P, N>,
    ftp: ArrayMatrix<T, P, P>,
    x_prior: [T; N],
    p_x_prior: ArrayMatrix<T, N, N>,
    x_post: [T; N],
    p_x_post: ArrayMatrix<T, N, N>,
    f: ArrayMatrix<T, N, N>,
    fp: ArrayMatrix<T, N, N>,
    f_theta: ArrayMatrix<T, N, P>,
    w_prior: ArrayMatrix<T, N, P>,
    w_post: ArrayMatrix<T, N, P>,
    h: ArrayMatrix<T, MM, N>,
    h_theta: ArrayMatrix<T, MM, P>,
    yhat: [T; MM],
    innovation: [T; MM],
    residual: [T; MM],
    s_full: ArrayMatrix<T, MM, MM>,
    upd_x: SmallUpdate<T, N, MM>,
    upd_theta: SmallUpdate<T, P, MM>,
}

impl<T: Scalar, const N: usize, const P: usize, const MM: usize> Workspace<T, N, P, MM> {
    fn new() -> Self {
        Self {
            theta_prior: [T::zero(); P],
            p_theta_prior: zeros(),
            theta_post: [T::zero(); P],
            p_theta_post: zeros(),
            f_tt: zeros(),
            f_tx: zeros(),
            ftp: zeros(),
            x_prior: [T::zero(); N],
            p_x_prior: zeros(),
            x_post: [T::zero(); N],
            p_x_post: zeros(),
            f: zeros(),
            fp: zeros(),
            f_theta: zeros(),
            w_prior: zeros(),
            w_post: zeros(),
            h: zeros(),
            h_theta: zeros(),
            yhat: [T::zero(); MM],
            innovation: [T::nan(); MM],
            residual: [T::zero(); MM],
            s_full: ArrayMatrix([[T::nan(); MM]; MM]),
            upd_x: SmallUpdate::new(),
            upd_theta: SmallUpdate::without_stats(),
        }
    }
}

impl<T: Scalar, const N: usize, const P: usize, const MM: usize> Workspace<T, N, P, MM> {
    /// The state correction (Eqs. 23–25) and the parameter correction
    /// (Eqs. 26–28, 31, with `H_θ = H_x W⁻ + ∂h/∂θ`) for the first `ma`
    /// used components. Neither needs anything of the other (both start
    /// from the priors and share the innovation), so they run phase by
    /// phase side by side: each phase is a short chain of dependent
    /// operations (the 4 × 4 LDLᵀ factor, the substitutions), and the
    /// two chains overlap in the CPU instead of following each other.
    /// Errors come in the order of running the two one after the other:
    /// the state's first, then `∂h/∂θ`'s, then the parameters'; nothing
    /// is written before the last check. `P_x⁺` goes to `p_x_out`, or to
    /// the workspace's `p_x_post` when it is `None`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn corrections<K: Arithmetic, M: MeasurementParamJacobian<T>>(
        &mut self,
        ma: usize,
        model: &M,
        r_x: &ArrayMatrix<T, MM, MM>,
        r_theta: &ArrayMatrix<T, MM, MM>,
        form: CovarianceUpdate,
        frozen: Option<&[bool; P]>,
        step: u64,
        p_x_out: Option<&mut ArrayMatrix<T, N, N>>,
    ) -> Result<UpdateStats<T>> {
        debug_assert_eq!(self.upd_theta.used, ma);
        let (ux, ut) = (&mut self.upd_x, &mut self.upd_theta);
        ux.innovation_covariance::<K>(ma, &self.p_x_prior, &self.h, r_x)?;
        ux.factor(ma, "innovation covariance", step)?;

        matrix::fill_zero(&mut self.h_theta);
        model.dh_dtheta(
            &self.x_prior,
            &self.theta_prior,
            matrix::view_mut(&mut self.h_theta),
        )?;
        let w_prior = &self.w_prior;
        kernels::axpy_columns::<K, T, MM>(
            &mut self.h_theta[..],
            Init::InPlace,
            T::one(),
            &self.h[..],
            N,
            P,
            |k, c| w_prior[c][k],
        );
        if let Some(index) = matrix::first_bad_row(&self.h_theta) {
            return Err(KalmanError::NonFinite {
                what: "parameter measurement Jacobian",
                index,
            });
        }
        ut.innovation_covariance::<K>(ma, &self.p_theta_prior, &self.h_theta, r_theta)?;
        ut.factor(ma, "parameter innovation covariance", step)?;

        let form_x = ux.gain::<K>(ma, form, None);
        let form_theta = ut.gain::<K>(ma, form, frozen);
        let p_x_post = match p_x_out {
            Some(p) => p,
            None => &mut self.p_x_post,
        };
        let stats = ux.posterior::<K>(
            ma,
            &self.x_prior,
            &self.p_x_prior,
            form_x,
            &mut self.x_post,
            p_x_post,
        );
        ut.posterior::<K>(
            ma,
            &self.theta_prior,
            &self.p_theta_prior,
            form_theta,
            &mut self.theta_post,
            &mut self.p_theta_post,
        );
        Ok(stats)
    }
}

/// The dual EKF for `N` states, `P` parameters and `MM` measurement
/// components fixed at compile time: the equations, options (static or
/// recurrent `H_θ`, `R_θ`, bounds, Joseph or standard form, adaptive
/// Q/R, NIS window), errors and checkpoints of [`DualEkf`](crate::DualEkf)
/// on stack arrays, with the step compiled for the CPU's vector
/// instructions ([`SimdLevel`]). Implements [`ParameterEstimator`]. The
/// prediction asks the model for the map and both process Jacobians in one
/// call, [`ProcessParamJacobian::predict_with_jacobians`] (by default the
/// three methods in turn).
///
/// For small models; the general [`DualEkf`](crate::DualEkf) takes over
/// from a few dozen states on. Its [`checkpoint`](Self::checkpoint) is a
/// [`DualEkfCheckpoint`] that the general filter restores, and vice versa.
///
/// ```
/// use kalman::small::SmallDualEkf;
/// use kalman::{diag, DualEkf, DualEkfConfig, Dims, Measurement, MeasurementJacobian,
///              MeasurementParamJacobian, Process, ProcessJacobian, ProcessParamJacobian, Result};
/// use kalman::faer::MatMut;
///
/// /// x' = a x + u with unknown a, x measured.
/// struct Gain;
/// impl Process<f64> for Gain {
///     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 1 } }
///     fn predict(&self, x: &[f64], th: &[f64], u: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = th[0] * x[0] + u[0];
///         Ok(())
///     }
/// }
/// impl ProcessJacobian<f64> for Gain {
///     fn df_dx(&self, _: &[f64], th: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
///         f[(0, 0)] = th[0];
///         Ok(())
///     }
/// }
/// impl ProcessParamJacobian<f64> for Gain {
///     fn df_dtheta(&self, x: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
///         g[(0, 0)] = x[0];
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Gain {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0];
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Gain {
///     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = 1.0;
///         Ok(())
///     }
/// }
/// impl MeasurementParamJacobian<f64> for Gain {
///     fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> { Ok(()) }
/// }
///
/// let config = DualEkfConfig::new(vec![0.0], diag(&[1.0]), diag(&[1e-4]), diag(&[1e-2]),
///                                 vec![0.5], diag(&[0.1]), diag(&[1e-6]));
/// let mut fast = SmallDualEkf::<f64, Gain, ConstantParameters, 1, 1, 1>::new(Gain, config.clone())?;
/// let mut general = DualEkf::new(Gain, config)?;
/// # use kalman::ConstantParameters;
/// for k in 0..50 {
///     let (u, y) = ([(k as f64 * 0.3).sin()], [(k as f64 * 0.2).cos()]);
///     fast.step(&u, 1.0, &y)?;
///     general.step(&u, 1.0, &y)?;
/// }
/// // The same filter: the estimates agree to rounding.
/// assert!((fast.params()[0] - general.params()[0]).abs() < 1e-12);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct SmallDualEkf<T: Scalar, M, PP, const N: usize, const P: usize, const MM: usize> {
    model: M,
    param_process: PP,
    inputs: usize,
    mode: ParamJacobianMode,
    covariance_update: CovarianceUpdate,
    noise_adaptation: NoiseAdaptation,
    bounds: Option<Bounds<T>>,
    repair: CovarianceRepair,
    repair_ws: Option<(RepairWorkspace<T>, RepairWorkspace<T>)>,
    frozen_params: [bool; P],
    any_frozen: bool,
    r_theta_shared: bool,
    level: SimdLevel,
    x: [T; N],
    p_x: ArrayMatrix<T, N, N>,
    theta: [T; P],
    p_theta: ArrayMatrix<T, P, P>,
    q_x: ArrayMatrix<T, N, N>,
    q_theta: ArrayMatrix<T, P, P>,
    r_x: ArrayMatrix<T, MM, MM>,
    r_theta: ArrayMatrix<T, MM, MM>,
    w: ArrayMatrix<T, N, P>,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: Workspace<T, N, P, MM>,
}

impl<T, M, const N: usize, const P: usize, const MM: usize>
    SmallDualEkf<T, M, ConstantParameters, N, P, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
{
    /// A dual EKF with constant parameters (paper Eq. 33).
    pub fn new(model: M, config: DualEkfConfig<T>) -> Result<Self> {
        Self::with_parameter_process(model, ConstantParameters, config)
    }
}

impl<T, M, PP, const N: usize, const P: usize, const MM: usize> SmallDualEkf<T, M, PP, N, P, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    /// A dual EKF with a parameter process (e.g. paper Eq. 35). The model
    /// must have `N` states, `P` parameters and `MM` measurement
    /// components; `config` is validated as by
    /// [`DualEkf::with_parameter_process`](crate::DualEkf::with_parameter_process).
    pub fn with_parameter_process(
        model: M,
        param_process: PP,
        config: DualEkfConfig<T>,
    ) -> Result<Self> {
        let dims = model.dims();
        check_size("model states (fast filter size N)", N, dims.states)?;
        check_size("model parameters (fast filter size P)", P, dims.params)?;
        check_size(
            "model measurements (fast filter size MM)",
            MM,
            model.measurement_dim(),
        )?;
        let x = common::vector::<T, N>("x0", &config.x0)?;
        let mut theta = common::vector::<T, P>("theta0", &config.theta0)?;
        let p_x = common::covariance::<T, N>("p_x0", config.p_x0.as_ref(), false)?;
        let q_x = common::covariance::<T, N>("q_x", config.q_x.as_ref(), false)?;
        let r_x = common::covariance::<T, MM>("r_x", config.r_x.as_ref(), true)?;
        let p_theta = common::covariance::<T, P>("p_theta0", config.p_theta0.as_ref(), false)?;
        let q_theta = common::covariance::<T, P>("q_theta", config.q_theta.as_ref(), false)?;
        let r_theta = match &config.r_theta {
            Some(r) => common::covariance::<T, MM>("r_theta", r.as_ref(), true)?,
            None => r_x,
        };
        config.noise_adaptation.validate()?;
        config.covariance_repair.validate()?;
        if let Some(b) = &config.bounds {
            check_dim("bounds", P, b.len())?;
            b.clamp(&mut theta);
        }
        let monitor = config.nis_window.map(NisMonitor::new).transpose()?;
        Ok(Self {
            model,
            param_process,
            inputs: dims.inputs,
            mode: config.param_jacobian,
            covariance_update: config.covariance_update,
            noise_adaptation: config.noise_adaptation,
            bounds: config.bounds,
            repair: config.covariance_repair,
            repair_ws: (config.covariance_repair != CovarianceRepair::Off)
                .then(|| (RepairWorkspace::new(N), RepairWorkspace::new(P))),
            frozen_params: [false; P],
            any_frozen: false,
            r_theta_shared: config.r_theta.is_none(),
            level: SimdLevel::detect(),
            x,
            p_x,
            theta,
            p_theta,
            q_x,
            q_theta,
            r_x,
            r_theta,
            w: zeros(),
            step: 0,
            monitor,
            ws: Workspace::new(),
        })
    }

    /// Runs the step at `level` instead of the detected one. Errors if the
    /// CPU does not support it.
    pub fn with_simd_level(mut self, level: SimdLevel) -> Result<Self> {
        crate::backend::simd::check_level(level)?;
        self.level = level;
        Ok(self)
    }

    /// One dual-EKF step (non-finite measurement components are missing).
    /// Atomic: on error nothing changes.
    pub fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        self.step_masked(u, dt, y, None)
    }

    /// [`step`](Self::step) using only the components where `mask` is true.
    pub fn step_masked(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        match self.level {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `level` is only ever a level this CPU supports
            // (detected, or checked by `with_simd_level`).
            SimdLevel::Avx512 => unsafe { step_avx512(self, u, dt, y, mask) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdLevel::Avx2Fma => unsafe { step_avx2(self, u, dt, y, mask) },
            _ => self.step_body::<Plain>(u, dt, y, mask),
        }
    }

    #[inline(always)]
    fn step_body<K: Arithmetic>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        check_dim("measurement y", MM, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", MM, mk.len())?;
        }
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        let step = self.step + 1;
        let recurrent = self.mode == ParamJacobianMode::Recurrent;
        let ws = &mut self.ws;

        // Parameter prediction (Eqs. 19–20); for constant parameters
        // (Eq. 33) without the calls: θ⁻ = θ, P_θ⁻ = P_θ + Q_θ.
        if self.param_process.is_constant() {
            ws.theta_prior = self.theta;
            kernels::predict_covariance_identity::<K, T, P>(
                &self.p_theta,
                &self.q_theta,
                &mut ws.p_theta_prior,
            );
        } else {
            self.param_process
                .predict_theta(&self.x, &self.theta, u, dt, &mut ws.theta_prior)?;
            check_finite("parameter process output", &ws.theta_prior)?;
            matrix::fill_zero(&mut ws.f_tt);
            matrix::fill_zero(&mut ws.f_tx);
            self.param_process.jacobians(
                &self.x,
                &self.theta,
                u,
                dt,
                matrix::view_mut(&mut ws.f_tt),
                matrix::view_mut(&mut ws.f_tx),
            )?;
            if let Some(index) = matrix::first_bad_row(&ws.f_tt) {
                return Err(KalmanError::NonFinite {
                    what: "parameter process Jacobian",
                    index,
                });
            }
            kernels::predict_covariance::<K, T, P>(
                &ws.f_tt,
                &self.p_theta,
                &self.q_theta,
                &mut ws.ftp,
                &mut ws.p_theta_prior,
            );
        }
        if let Some(b) = &self.bounds {
            b.clamp(&mut ws.theta_prior);
        }

        // State prediction (Eqs. 21–22, 29), at the previous parameters:
        // the map and both Jacobians in one model call (it may share work),
        // into zeroed Jacobians unless the model writes every entry.
        if !self.model.writes_every_jacobian_entry() {
            matrix::fill_zero(&mut ws.f);
            matrix::fill_zero(&mut ws.f_theta);
        }
        self.model.predict_with_jacobians(
            &self.x,
            &self.theta,
            u,
            dt,
            &mut ws.x_prior,
            matrix::view_mut(&mut ws.f),
            matrix::view_mut(&mut ws.f_theta),
        )?;
        check_prediction(&ws.x_prior, &ws.f)?;
        if let Some(index) = matrix::first_bad_row(&ws.f_theta) {
            return Err(KalmanError::NonFinite {
                what: "process Jacobian df/dtheta",
                index,
            });
        }
        kernels::predict_covariance::<K, T, N>(
            &ws.f,
            &self.p_x,
            &self.q_x,
            &mut ws.fp,
            &mut ws.p_x_prior,
        );
        // ∂x⁻/∂θ: ∂f/∂θ (static) or W⁻ = F W + ∂f/∂θ (recurrent).
        if recurrent {
            let w = &self.w;
            kernels::axpy_columns::<K, T, N>(
                &mut ws.w_prior[..],
                Init::From(&ws.f_theta[..]),
                T::one(),
                &ws.f[..],
                N,
                P,
                |k, c| w[c][k],
            );
        } else {
            ws.w_prior = ws.f_theta;
        }

        let repaired_prior = match &mut self.repair_ws {
            Some((rx, rt)) => {
                let a = rx.apply(self.repair, matrix::view_mut(&mut ws.p_x_prior))?;
                let b = rt.apply(self.repair, matrix::view_mut(&mut ws.p_theta_prior))?;
                a || b
            }
            None => false,
        };

        // Innovation at (x⁻, θ⁻), shared by both filters.
        innovation(
            &self.model,
            &ws.x_prior,
            &ws.theta_prior,
            y,
            mask,
            &mut ws.yhat,
            &mut ws.h,
            &mut ws.innovation,
        )?;
        ws.upd_x.select(&ws.innovation);
        ws.upd_theta.select(&ws.innovation);

        // Both corrections (Eqs. 23–28, 31), side by side. When nothing
        // after them can fail (no covariance repair, no adaptive R), P_x⁺
        // is written straight into the filter: the step stays atomic and
        // saves copying 2 KiB (at n = 16) that the next step waits for.
        let frozen = self.any_frozen.then_some(&self.frozen_params);
        let (r_x, r_theta, form) = (&self.r_x, &self.r_theta, self.covariance_update);
        let adapt_r = self.noise_adaptation.r_alpha();
        let direct = self.repair_ws.is_none() && adapt_r.is_none();
        let p_x_out = direct.then_some(&mut self.p_x);
        let used = ws.upd_x.used;
        let stats = if used == MM {
            // Every component used (the common case): the count is a
            // compile-time constant and the short loops over components
            // unroll.
            ws.corrections::<K, M>(MM, &self.model, r_x, r_theta, form, frozen, step, p_x_out)?
        } else {
            ws.corrections::<K, M>(used, &self.model, r_x, r_theta, form, frozen, step, p_x_out)?
        };
        if let Some(b) = &self.bounds {
            b.clamp(&mut ws.theta_post);
        }

        // Recurrent derivative: W = W⁻ − K_x (H_a W⁻).
        if recurrent {
            ws.w_post = ws.w_prior;
            let ma = stats.dof;
            for c in 0..P {
                let mut acc = ws.w_post[c];
                for a in 0..ma {
                    let mut hw = T::zero();
                    for k in 0..N {
                        hw = K::madd(ws.upd_x.ht[a][k], ws.w_prior[c][k], hw);
                    }
                    let s = -hw;
                    for (x, &kv) in acc.iter_mut().zip(&ws.upd_x.k[a]) {
                        *x = K::madd(kv, s, *x);
                    }
                }
                ws.w_post[c] = acc;
            }
        }

        let repaired = repaired_prior
            | match &mut self.repair_ws {
                Some((rx, rt)) => {
                    let a = rx.apply(self.repair, matrix::view_mut(&mut ws.p_x_post))?;
                    let b = rt.apply(self.repair, matrix::view_mut(&mut ws.p_theta_post))?;
                    a || b
                }
                None => false,
            };
        if adapt_r.is_some() && stats.dof > 0 {
            self.model
                .measure(&ws.x_post, &ws.theta_post, &mut ws.residual)?;
            check_finite("measurement model output h(x⁺)", &ws.residual)?;
            for (e, yi) in ws.residual.iter_mut().zip(y) {
                *e = *yi - *e;
            }
        }

        // Commit.
        if let (Some(alpha), true) = (self.noise_adaptation.q_alpha(), stats.dof > 0) {
            for (dx, x1) in ws.x_prior.iter_mut().zip(&ws.x_post) {
                *dx = *x1 - *dx;
            }
            crate::backend::fixed::adaptive::adapt_q(&mut self.q_x, alpha, &ws.x_prior);
        }
        if let (Some(alpha), true) = (adapt_r, stats.dof > 0) {
            crate::backend::fixed::adaptive::adapt_r(
                &mut self.r_x,
                alpha,
                &ws.upd_x.active[..stats.dof],
                &ws.residual,
                &ws.upd_x.ht,
                &ws.p_x_post,
            );
            if self.r_theta_shared {
                self.r_theta = self.r_x;
            }
        }
        // Copies, not swaps: the posteriors are scratch (a swap of an
        // array is three copies).
        self.x = ws.x_post;
        if !direct {
            self.p_x = ws.p_x_post;
        }
        self.theta = ws.theta_post;
        self.p_theta = ws.p_theta_post;
        if recurrent {
            self.w = ws.w_post;
        }
        ws.upd_x.scatter_s(&mut ws.s_full);
        self.step = step;
        Ok(report_with_repair(
            step,
            stats,
            self.monitor.as_mut(),
            repaired,
        ))
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn step_avx512<T, M, PP, const N: usize, const P: usize, const MM: usize>(
    f: &mut SmallDualEkf<T, M, PP, N, P, MM>,
    u: &[T],
    dt: T,
    y: &[T],
    mask: Option<&[bool]>,
) -> Result<StepReport<T>>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    f.step_body::<Fused512>(u, dt, y, mask)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2<T, M, PP, const N: usize, const P: usize, const MM: usize>(
    f: &mut SmallDualEkf<T, M, PP, N, P, MM>,
    u: &[T],
    dt: T,
    y: &[T],
    mask: Option<&[bool]>,
) -> Result<StepReport<T>>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    f.step_body::<Fused256>(u, dt, y, mask)
}

impl<T: Scalar, M, PP, const N: usize, const P: usize, const MM: usize>
    SmallDualEkf<T, M, PP, N, P, MM>
{
    /// Freezes parameters (the Schmidt–Kalman "consider" update, as
    /// [`DualEkf::set_frozen_params`](crate::DualEkf::set_frozen_params)):
    /// a frozen parameter keeps its predicted value while its covariance
    /// grows by its process noise. The setting stays until changed.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", P, frozen.len())?;
        self.frozen_params.copy_from_slice(frozen);
        self.any_frozen = frozen.iter().any(|&b| b);
        Ok(())
    }

    /// The state estimate.
    pub fn state(&self) -> &[T] {
        &self.x
    }

    /// The state covariance.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        view(&self.p_x)
    }

    /// The parameter estimate.
    pub fn params(&self) -> &[T] {
        &self.theta
    }

    /// The parameter covariance.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        view(&self.p_theta)
    }

    /// The state process noise in use.
    pub fn process_noise(&self) -> MatRef<'_, T> {
        view(&self.q_x)
    }

    /// The state filter's measurement noise in use.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        view(&self.r_x)
    }

    /// The recurrent derivative `∂x/∂θ` (zero for the static variant).
    pub fn state_param_sensitivity(&self) -> MatRef<'_, T> {
        view(&self.w)
    }

    /// Number of completed steps.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.level
    }

    /// The innovation of the last step (NaN where missing).
    pub fn last_innovation(&self) -> &[T] {
        &self.ws.innovation
    }

    /// The state filter's innovation covariance of the last step (NaN in
    /// missing rows and columns).
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        view(&self.ws.s_full)
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The parameter process.
    pub fn parameter_process(&self) -> &PP {
        &self.param_process
    }

    /// The complete filter state, restorable by this filter or by the
    /// general [`DualEkf`](crate::DualEkf).
    pub fn checkpoint(&self) -> DualEkfCheckpoint<T> {
        DualEkfCheckpoint {
            step: self.step,
            x: self.x.to_vec(),
            p_x: common::data(&self.p_x),
            theta: self.theta.to_vec(),
            p_theta: common::data(&self.p_theta),
            q_x: common::data(&self.q_x),
            q_theta: common::data(&self.q_theta),
            r_x: common::data(&self.r_x),
            r_theta: common::data(&self.r_theta),
            dx_dtheta: common::data(&self.w),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint of a filter of the same dimensions and
    /// configuration (fixed-size or general). On error nothing changes.
    pub fn restore(&mut self, c: &DualEkfCheckpoint<T>) -> Result<()> {
        let x = common::vector::<T, N>("checkpoint.x", &c.x)?;
        let theta = common::vector::<T, P>("checkpoint.theta", &c.theta)?;
        let p_x = common::from_data::<T, N, N>("checkpoint.p_x", &c.p_x)?;
        let p_theta = common::from_data::<T, P, P>("checkpoint.p_theta", &c.p_theta)?;
        let q_x = common::from_data::<T, N, N>("checkpoint.q_x", &c.q_x)?;
        let q_theta = common::from_data::<T, P, P>("checkpoint.q_theta", &c.q_theta)?;
        let r_x = common::from_data::<T, MM, MM>("checkpoint.r_x", &c.r_x)?;
        let r_theta = common::from_data::<T, MM, MM>("checkpoint.r_theta", &c.r_theta)?;
        let w = common::from_data::<T, N, P>("checkpoint.dx_dtheta", &c.dx_dtheta)?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        self.x = x;
        self.theta = theta;
        self.p_x = p_x;
        self.p_theta = p_theta;
        self.q_x = q_x;
        self.q_theta = q_theta;
        self.r_x = r_x;
        self.r_theta = r_theta;
        self.w = w;
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

impl<T, M, PP, const N: usize, const P: usize, const MM: usize> ParameterEstimator<T>
    for SmallDualEkf<T, M, PP, N, P, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
    PP: ParameterProcessJacobian<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        SmallDualEkf::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        &self.x
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        view(&self.p_x)
    }
    fn params(&self) -> &[T] {
        &self.theta
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        view(&self.p_theta)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        SmallDualEkf::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        &self.ws.innovation
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        view(&self.ws.s_full)
    }
}

/// Errors if the predicted state or `F` is not finite (the state first,
/// as the model computes it first).
#[inline(always)]
pub(crate) fn check_prediction<T: Scalar, const N: usize>(
    x_out: &[T; N],
    f: &ArrayMatrix<T, N, N>,
) -> Result<()> {
    if let Some(index) = matrix::first_bad(x_out) {
        return Err(KalmanError::NonFinite {
            what: "process model output f(x)",
            index,
        });
    }
    if let Some(index) = matrix::first_bad_row(f) {
        return Err(KalmanError::NonFinite {
            what: "process Jacobian df/dx",
            index,
        });
    }
    Ok(())
}
