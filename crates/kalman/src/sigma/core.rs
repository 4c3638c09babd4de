//! The unscented Kalman filter's engine: estimate, noise, the propagated
//! sigma points and a workspace allocated once, with the model passed to
//! every call. The UKF, the joint UKF (on the augmented model) and both
//! halves of the dual UKF are this engine.
//!
//! Every phase writes into the workspace and a separate commit makes it
//! the estimate, so a failed call changes nothing.

use faer::{Mat, MatRef};

use crate::backend::{Backend, MatrixStorage, VectorStorage};
use crate::bounds::Bounds;
use crate::diagnostics::{NisMonitor, NisWindowConfig, StepReport};
use crate::ekf::{no_report, report_with_repair};
use crate::error::{check_dim, check_finite};
use crate::linalg::{self, CholeskyScratch};
use crate::model::{Measurement, Process};
use crate::sigma::SigmaPoints;
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

/// What the engine is built from (validated by [`UkfCore::new`]).
pub(crate) struct CoreConfig<'a, T> {
    pub n: usize,
    pub m: usize,
    pub inputs: usize,
    pub x0: &'a [T],
    pub p0: &'a Mat<T>,
    pub q: &'a Mat<T>,
    pub r: &'a Mat<T>,
    pub bounds: Option<Bounds<T>>,
    pub nis_window: Option<NisWindowConfig>,
    pub sigma: SigmaPoints<T>,
    /// Field names for errors: (x0, p0, q, r).
    pub names: [&'static str; 4],
}

/// Buffers of one predict and one update.
#[derive(Debug)]
struct Workspace<T: Scalar, B: Backend<T>> {
    /// The points drawn from (x, P), n × (2n + 1).
    chi: Mat<T>,
    /// The points after the process model, n × (2n + 1), and their mean.
    chi_f: Mat<T>,
    chi_mean: Vec<T>,
    factor: Mat<T>,
    chol: CholeskyScratch,
    x_prior: B::StateVec,
    p_prior: B::StateMat,
    x_post: B::StateVec,
    p_post: B::StateMat,
    /// `h(χ_k)`, m × (2n + 1), and its used rows compressed to the top.
    zs: Mat<T>,
    zs_a: Mat<T>,
    zhat: Vec<T>,
    zhat_a: Vec<T>,
    innovation: B::MeasVec,
    s_full: B::MeasMat,
    active: Vec<usize>,
    used: usize,
    d: Vec<T>,
    s: Mat<T>,
    ls: Mat<T>,
    pxz: Mat<T>,
    kt: Mat<T>,
    ks: Mat<T>,
    z: Vec<T>,
}

impl<T: Scalar, B: Backend<T>> Workspace<T, B> {
    fn new(n: usize, m: usize) -> Self {
        let np = 2 * n + 1;
        let zero = T::zero();
        Self {
            chi: Mat::zeros(n, np),
            chi_f: Mat::zeros(n, np),
            chi_mean: vec![zero; n],
            factor: Mat::zeros(n, n),
            chol: CholeskyScratch::new::<T>(n.max(m)),
            x_prior: VectorStorage::filled(n, zero),
            p_prior: MatrixStorage::filled(n, n, zero),
            x_post: VectorStorage::filled(n, zero),
            p_post: MatrixStorage::filled(n, n, zero),
            zs: Mat::zeros(m, np),
            zs_a: Mat::zeros(m, np),
            zhat: vec![zero; m],
            zhat_a: vec![zero; m],
            innovation: VectorStorage::filled(m, T::nan()),
            s_full: MatrixStorage::filled(m, m, T::nan()),
            active: vec![0; m],
            used: 0,
            d: vec![zero; m],
            s: Mat::zeros(m, m),
            ls: Mat::zeros(m, m),
            pxz: Mat::zeros(n, m),
            kt: Mat::zeros(m, n),
            ks: Mat::zeros(n, m),
            z: vec![zero; m],
        }
    }
}

/// The UKF engine on backend `B` (see the module docs).
#[derive(Debug)]
pub(crate) struct UkfCore<T: Scalar, B: Backend<T>> {
    m: usize,
    inputs: usize,
    sigma: SigmaPoints<T>,
    bounds: Option<Bounds<T>>,
    frozen: Vec<bool>,
    any_frozen: bool,
    x: B::StateVec,
    p: B::StateMat,
    q: B::StateMat,
    r: B::MeasMat,
    step: u64,
    monitor: Option<NisMonitor>,
    /// The propagated points of the last committed `predict` and their
    /// mean, which the next `update` reuses (FilterPy's `sigmas_f`); valid
    /// while `has_prior_points`.
    prior_points: Mat<T>,
    prior_mean: Vec<T>,
    has_prior_points: bool,
    ws: Workspace<T, B>,
}

impl<T: Scalar, B: Backend<T>> UkfCore<T, B> {
    /// Validates the configuration (sizes, finiteness, symmetry, `P₀` and
    /// `R` positive definite: the points need a Cholesky factor of P) and
    /// allocates every buffer.
    pub(crate) fn new(c: CoreConfig<'_, T>) -> Result<Self> {
        let (n, m) = (c.n, c.m);
        let [x_name, p_name, q_name, r_name] = c.names;
        B::check_sizes(n, m)?;
        check_dim("sigma points n", n, c.sigma.n())?;
        check_dim(x_name, n, c.x0.len())?;
        check_finite(x_name, c.x0)?;
        linalg::validate_covariance(p_name, c.p0, n, true)?;
        linalg::validate_covariance(q_name, c.q, n, false)?;
        linalg::validate_covariance(r_name, c.r, m, true)?;
        if let Some(b) = &c.bounds {
            check_dim("bounds", n, b.len())?;
        }
        let monitor = c.nis_window.map(NisMonitor::new).transpose()?;
        let mut x = B::StateVec::filled(n, T::zero());
        x.as_mut().copy_from_slice(c.x0);
        if let Some(b) = &c.bounds {
            b.clamp(x.as_mut());
        }
        Ok(Self {
            m,
            inputs: c.inputs,
            sigma: c.sigma,
            bounds: c.bounds,
            frozen: vec![false; n],
            any_frozen: false,
            x,
            p: B::StateMat::copied(c.p0.as_ref()),
            q: B::StateMat::copied(c.q.as_ref()),
            r: B::MeasMat::copied(c.r.as_ref()),
            step: 0,
            monitor,
            prior_points: Mat::zeros(n, 2 * n + 1),
            prior_mean: vec![T::zero(); n],
            has_prior_points: false,
            ws: Workspace::new(n, m),
        })
    }

    /// The time update into the workspace: draw the points of `(x, P)`,
    /// propagate each through `f`, `x⁻ = Σ Wᵐ χ`, `P⁻ = Σ Wᶜ (χ − x⁻)(χ − x⁻)ᵀ + Q`
    /// (Wan & van der Merwe 2000, the time update of their UKF algorithm; FilterPy's `predict`).
    pub(crate) fn predict_ws<M: Process<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        u: &[T],
        dt: T,
    ) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        self.draw_current("state covariance (n + lambda) P")?;
        let ws = &mut self.ws;
        for k in 0..self.sigma.num_points() {
            let out = ws.chi_f.col_as_slice_mut(k);
            model.predict(ws.chi.col_as_slice(k), theta, u, dt, out)?;
            check_finite("process model output f(sigma point)", out)?;
        }
        self.sigma.mean(ws.chi_f.as_ref(), &mut ws.chi_mean);
        let chi_f = ws.chi_f.as_ref();
        self.sigma.cross_covariance(
            chi_f,
            &ws.chi_mean,
            chi_f,
            &ws.chi_mean,
            ws.p_prior.view_mut(),
        );
        let mut p = ws.p_prior.view_mut();
        let q = self.q.view();
        for j in 0..p.ncols() {
            for i in 0..p.nrows() {
                p[(i, j)] += q[(i, j)];
            }
        }
        linalg::symmetrize(p);
        ws.x_prior.as_mut().copy_from_slice(&ws.chi_mean);
        // Only the estimate is projected: P⁻ here and P_xz in the update are
        // formed about the points' own mean (`chi_mean`), so that the
        // deviations χ − x̄ sum to zero with the weights.
        if let Some(b) = &self.bounds {
            b.clamp(ws.x_prior.as_mut());
        }
        Ok(())
    }

    /// Draws the points of the committed `(x, P)` into `ws.chi`.
    fn draw_current(&mut self, what: &'static str) -> Result<()> {
        let ws = &mut self.ws;
        let (x, p) = (self.x.as_ref(), self.p.view());
        self.sigma
            .draw(x, p, &mut ws.factor, &mut ws.chol, ws.chi.as_mut())
            .map_err(|component| KalmanError::NotPositiveDefinite {
                what,
                step: self.step + 1,
                component,
            })
    }

    /// Makes the workspace's prediction the estimate (a `predict` call).
    pub(crate) fn commit_predict(&mut self) {
        self.x.take(&mut self.ws.x_prior);
        self.p.take(&mut self.ws.p_prior);
        std::mem::swap(&mut self.prior_points, &mut self.ws.chi_f);
        self.prior_mean.copy_from_slice(&self.ws.chi_mean);
        self.has_prior_points = true;
    }

    /// The prior of an `update` not in a step: the committed estimate and
    /// the points of the last `predict` (reused, not redrawn, as FilterPy
    /// does), or, if there was no `predict` since the last update, the
    /// points drawn from the committed estimate.
    pub(crate) fn load_prior(&mut self) -> Result<()> {
        if self.has_prior_points {
            self.ws.chi_f.copy_from(&self.prior_points);
            self.ws.chi_mean.copy_from_slice(&self.prior_mean);
        } else {
            self.draw_current("state covariance (n + lambda) P")?;
            let ws = &mut self.ws;
            ws.chi_f.copy_from(&ws.chi);
            self.sigma.mean(ws.chi_f.as_ref(), &mut ws.chi_mean);
        }
        self.ws.x_prior.assign(&self.x);
        self.ws.p_prior.assign(&self.p);
        Ok(())
    }

    /// `Z_k = h(χ_k)`, `ẑ = Σ Wᵐ Z`, and the full-length innovation `y − ẑ`
    /// (NaN where `y` is non-finite or masked out); selects the used rows.
    fn measure_points<M: Measurement<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<()> {
        check_dim("measurement y", self.m, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", self.m, mk.len())?;
        }
        let ws = &mut self.ws;
        for k in 0..self.sigma.num_points() {
            let out = ws.zs.col_as_slice_mut(k);
            model.measure(ws.chi_f.col_as_slice(k), theta, out)?;
            check_finite("measurement model output h(sigma point)", out)?;
        }
        self.sigma.mean(ws.zs.as_ref(), &mut ws.zhat);
        let mut used = 0;
        for i in 0..self.m {
            let d = ws.innovation.as_mut();
            if y[i].is_finite() && mask.is_none_or(|mk| mk[i]) {
                d[i] = y[i] - ws.zhat[i];
                ws.active[used] = i;
                ws.d[used] = d[i];
                ws.zhat_a[used] = ws.zhat[i];
                for k in 0..ws.zs.ncols() {
                    ws.zs_a[(used, k)] = ws.zs[(i, k)];
                }
                used += 1;
            } else {
                d[i] = T::nan();
            }
        }
        ws.used = used;
        Ok(())
    }

    /// The measurement update of the workspace's prior into its posterior
    /// (Wan & van der Merwe 2000, the measurement update; FilterPy's `update`), on the
    /// used components only:
    /// `S = Σ Wᶜ (Z − ẑ)(Z − ẑ)ᵀ + R`, `P_xz = Σ Wᶜ (χ − x̄)(Z − ẑ)ᵀ`,
    /// `Kᵀ = S⁻¹ P_xzᵀ` by Cholesky solve, `x⁺ = x⁻ + K (y − ẑ)`,
    /// `P⁺ = P⁻ − K S Kᵀ`, symmetrised.
    pub(crate) fn update_ws<M: Measurement<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<UpdateStats<T>> {
        self.measure_points(model, theta, y, mask)?;
        let ws = &mut self.ws;
        let ma = ws.used;
        ws.x_post.assign(&ws.x_prior);
        ws.p_post.assign(&ws.p_prior);
        if ma == 0 {
            return Ok(UpdateStats {
                dof: 0,
                nis: T::zero(),
                log_det_s: T::zero(),
            });
        }
        let np = self.sigma.num_points();
        let zs_a = ws.zs_a.as_ref().submatrix(0, 0, ma, np);
        let zhat_a = &ws.zhat_a[..ma];
        let mut s = ws.s.as_mut().submatrix_mut(0, 0, ma, ma);
        self.sigma
            .cross_covariance(zs_a, zhat_a, zs_a, zhat_a, s.as_mut());
        let r = self.r.view();
        for (b, &j) in ws.active[..ma].iter().enumerate() {
            for (a, &i) in ws.active[..ma].iter().enumerate() {
                s[(a, b)] += r[(i, j)];
            }
        }
        linalg::symmetrize(s.as_mut());
        let mut ls = ws.ls.as_mut().submatrix_mut(0, 0, ma, ma);
        ls.copy_from(s.as_ref());
        if let Err(pivot) = ws.chol.factor(ls.as_mut()) {
            return Err(KalmanError::NotPositiveDefinite {
                what: "innovation covariance",
                step: self.step + 1,
                component: ws.active[pivot],
            });
        }
        let mut pxz = ws.pxz.as_mut().submatrix_mut(0, 0, ws.chi_f.nrows(), ma);
        self.sigma
            .cross_covariance(ws.chi_f.as_ref(), &ws.chi_mean, zs_a, zhat_a, pxz.as_mut());
        let n = pxz.nrows();
        let mut kt = ws.kt.as_mut().submatrix_mut(0, 0, ma, n);
        kt.copy_from(pxz.as_ref().transpose());
        linalg::cholesky_solve(ls.as_ref(), kt.as_mut());
        if self.any_frozen {
            for (j, _) in self.frozen.iter().enumerate().filter(|(_, f)| **f) {
                for a in 0..ma {
                    kt[(a, j)] = T::zero();
                }
            }
        }
        let stats = finish_update(
            kt.as_ref(),
            s.as_ref(),
            pxz.as_ref(),
            ls.as_ref(),
            &ws.d[..ma],
            &mut ws.z[..ma],
            &mut ws.ks,
            self.any_frozen,
            ws.x_post.as_mut(),
            ws.p_post.view_mut(),
        );
        if let Some(b) = &self.bounds {
            b.clamp(ws.x_post.as_mut());
        }
        if let Some(index) = ws.p_post.first_bad_row() {
            return Err(KalmanError::NonFinite {
                what: "posterior covariance",
                index,
            });
        }
        Ok(stats)
    }

    /// Makes the workspace's posterior the estimate and reports the step.
    pub(crate) fn commit_update(&mut self, stats: UpdateStats<T>) -> StepReport<T> {
        let ws = &mut self.ws;
        self.x.take(&mut ws.x_post);
        self.p.take(&mut ws.p_post);
        let mut s_full = ws.s_full.view_mut();
        s_full.fill(T::nan());
        for (b, &j) in ws.active[..stats.dof].iter().enumerate() {
            for (a, &i) in ws.active[..stats.dof].iter().enumerate() {
                s_full[(i, j)] = ws.s[(a, b)];
            }
        }
        self.has_prior_points = false;
        self.step += 1;
        report_with_repair(self.step, stats, self.monitor.as_mut(), false)
    }

    /// `predict` as one atomic call.
    pub(crate) fn predict<M: Process<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        u: &[T],
        dt: T,
    ) -> Result<StepReport<T>> {
        self.predict_ws(model, theta, u, dt)?;
        self.commit_predict();
        Ok(no_report())
    }

    /// `update` as one atomic call.
    pub(crate) fn update<M: Measurement<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.load_prior()?;
        let stats = self.update_ws(model, theta, y, mask)?;
        Ok(self.commit_update(stats))
    }

    /// `predict` then `update` as one atomic call (the update reuses the
    /// propagated points).
    pub(crate) fn step<M: Process<T> + Measurement<T> + ?Sized>(
        &mut self,
        model: &M,
        theta: &[T],
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<StepReport<T>> {
        self.predict_ws(model, theta, u, dt)?;
        let stats = self.update_ws(model, theta, y, mask)?;
        Ok(self.commit_update(stats))
    }

    /// Freezes components (zero gain rows; the covariance then takes the
    /// form valid for any gain).
    pub(crate) fn set_frozen(&mut self, offset: usize, frozen: &[bool]) -> Result<()> {
        check_dim("frozen", self.frozen.len(), offset + frozen.len())?;
        self.frozen[offset..].copy_from_slice(frozen);
        self.any_frozen = self.frozen.iter().any(|&b| b);
        Ok(())
    }

    pub(crate) fn state(&self) -> &[T] {
        self.x.as_ref()
    }
    pub(crate) fn covariance(&self) -> MatRef<'_, T> {
        self.p.view()
    }
    pub(crate) fn process_noise(&self) -> MatRef<'_, T> {
        self.q.view()
    }
    pub(crate) fn measurement_noise(&self) -> MatRef<'_, T> {
        self.r.view()
    }
    pub(crate) fn steps(&self) -> u64 {
        self.step
    }
    pub(crate) fn last_innovation(&self) -> &[T] {
        self.ws.innovation.as_ref()
    }
    pub(crate) fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        self.ws.s_full.view()
    }
    pub(crate) fn sigma_points(&self) -> &SigmaPoints<T> {
        &self.sigma
    }
    /// The prior mean of the workspace (after `predict_ws`).
    pub(crate) fn prior_state(&self) -> &[T] {
        self.ws.x_prior.as_ref()
    }
}

/// `x⁺ = x⁻ + K d`, `P⁺ = P⁻ − K S Kᵀ` (or, with frozen rows of K, the form
/// valid for any gain, `P⁻ − K P_xzᵀ − P_xz Kᵀ + K S Kᵀ`), symmetrised;
/// `NIS = |L⁻¹ d|²` and `ln det S = 2 Σ ln L_ii` with `S = L Lᵀ`.
#[allow(clippy::too_many_arguments)]
fn finish_update<T: Scalar>(
    kt: MatRef<'_, T>,
    s: MatRef<'_, T>,
    pxz: MatRef<'_, T>,
    ls: MatRef<'_, T>,
    d: &[T],
    z: &mut [T],
    ks: &mut Mat<T>,
    any_frozen: bool,
    x_post: &mut [T],
    mut p_post: faer::MatMut<'_, T>,
) -> UpdateStats<T> {
    let (ma, n) = (kt.nrows(), kt.ncols());
    for (a, &da) in d.iter().enumerate() {
        for (i, xi) in x_post.iter_mut().enumerate() {
            *xi += kt[(a, i)] * da;
        }
    }
    // KS = K S (n × ma), then P⁺ −= (K S) Kᵀ, as FilterPy's `P -= K S Kᵀ`.
    for b in 0..ma {
        for i in 0..n {
            let mut acc = T::zero();
            for a in 0..ma {
                acc += kt[(a, i)] * s[(a, b)];
            }
            ks[(i, b)] = acc;
        }
    }
    for j in 0..n {
        for i in 0..n {
            let mut acc = T::zero();
            for b in 0..ma {
                if any_frozen {
                    // P⁺ = P⁻ − (K P_xzᵀ + P_xz Kᵀ − K S Kᵀ).
                    acc += kt[(b, i)] * pxz[(j, b)] + pxz[(i, b)] * kt[(b, j)]
                        - ks[(i, b)] * kt[(b, j)];
                } else {
                    acc += ks[(i, b)] * kt[(b, j)];
                }
            }
            p_post[(i, j)] -= acc;
        }
    }
    linalg::symmetrize(p_post);
    for i in 0..ma {
        let mut acc = d[i];
        for k in 0..i {
            acc -= ls[(i, k)] * z[k];
        }
        z[i] = acc / ls[(i, i)];
    }
    let nis = z.iter().fold(T::zero(), |acc, &zi| acc + zi * zi);
    let log_det_s = (0..ma).fold(T::zero(), |acc, i| acc + ls[(i, i)].ln()) * T::lit(2.0);
    UpdateStats {
        dof: ma,
        nis,
        log_det_s,
    }
}
