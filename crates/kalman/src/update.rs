//! The measurement update shared by every filter (and by both halves of the
//! dual EKF): gain by Cholesky solve, never an explicit inverse; missing
//! components left out; Joseph or standard covariance form.

use faer::{Accum, Mat, MatMut, MatRef};

use crate::covariance::CovarianceUpdate;
use crate::linalg::{self, CholeskyScratch};
use crate::{KalmanError, Result, Scalar};

/// Buffers of one measurement update, sized once for `n` states and `m`
/// measurement components.
#[derive(Debug)]
pub struct UpdateWorkspace<T> {
    /// Indices of the components used in the last update (first `used`).
    pub active: Vec<usize>,
    pub used: usize,
    /// Innovation of the used components (first `used`).
    pub d: Vec<T>,
    h_a: Mat<T>,
    r_a: Mat<T>,
    pht: Mat<T>,
    /// Innovation covariance S of the used components (`used × used`).
    pub s: Mat<T>,
    l: Mat<T>,
    /// Kᵀ (`used × n`).
    pub kt: Mat<T>,
    a: Mat<T>,
    t: Mat<T>,
    kr: Mat<T>,
    z: Vec<T>,
    chol: CholeskyScratch,
}

/// What an update produced besides the posterior.
#[derive(Debug, Clone, Copy)]
pub struct UpdateStats<T> {
    pub dof: usize,
    pub nis: T,
    pub log_det_s: T,
}

impl<T: Scalar> UpdateStats<T> {
    pub fn log_likelihood(&self) -> T {
        if self.dof == 0 {
            return T::zero();
        }
        let ln_2pi = T::lit((2.0 * std::f64::consts::PI).ln());
        -T::lit(0.5) * (T::lit(self.dof as f64) * ln_2pi + self.log_det_s + self.nis)
    }
}

impl<T: Scalar> UpdateWorkspace<T> {
    pub fn new(n: usize, m: usize) -> Self {
        Self {
            active: vec![0; m],
            used: 0,
            d: vec![T::zero(); m],
            h_a: Mat::zeros(m, n),
            r_a: Mat::zeros(m, m),
            pht: Mat::zeros(n, m),
            s: Mat::zeros(m, m),
            l: Mat::zeros(m, m),
            kt: Mat::zeros(m, n),
            a: Mat::zeros(n, n),
            t: Mat::zeros(n, n),
            kr: Mat::zeros(n, m),
            z: vec![T::zero(); m],
            chol: CholeskyScratch::new::<T>(m),
        }
    }

    /// The gain `K` (`n × used`) of the last update.
    pub fn gain(&self) -> MatRef<'_, T> {
        self.kt
            .as_ref()
            .submatrix(0, 0, self.used, self.kt.ncols())
            .transpose()
    }

    /// The `H` rows of the used components (`used × n`).
    pub fn h_active(&self) -> MatRef<'_, T> {
        self.h_a
            .as_ref()
            .submatrix(0, 0, self.used, self.h_a.ncols())
    }

    /// Selects the used components: `innovation[i]` finite (a non-finite
    /// measurement is missing) and `mask[i]` true.
    pub fn select(&mut self, innovation: &[T], mask: Option<&[bool]>) {
        let mut k = 0;
        for (i, &di) in innovation.iter().enumerate() {
            if di.is_finite() && mask.is_none_or(|m| m[i]) {
                self.active[k] = i;
                self.d[k] = di;
                k += 1;
            }
        }
        self.used = k;
    }

    /// Posterior `(x_post, p_post)` from the prior, for the components chosen
    /// by [`select`](Self::select). The prior is not modified.
    ///
    /// `what` names the covariance in a non-positive-definite error; `step`
    /// is the filter's step count. Components with `frozen[j]` true are not
    /// corrected (their gain rows are zero: the Schmidt "consider" update);
    /// the covariance then needs the Joseph form, which holds for any gain,
    /// and is computed with it whatever `form` says.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        what: &'static str,
        step: u64,
        x_prior: &[T],
        p_prior: MatRef<'_, T>,
        h: MatRef<'_, T>,
        r: MatRef<'_, T>,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        x_post: &mut [T],
        p_post: MatMut<'_, T>,
    ) -> Result<UpdateStats<T>> {
        x_post.copy_from_slice(x_prior);
        if self.used == 0 {
            let mut p_post = p_post;
            p_post.copy_from(p_prior);
            return Ok(UpdateStats {
                dof: 0,
                nis: T::zero(),
                log_det_s: T::zero(),
            });
        }
        self.factor_innovation_covariance(what, step, p_prior, h, r)?;
        let form = self.solve_gain(form, frozen);
        let (nis, log_det_s) = self.correct_state(x_post);
        self.posterior_covariance(form, p_prior, p_post);
        Ok(UpdateStats {
            dof: self.used,
            nis,
            log_det_s,
        })
    }

    /// The used rows of H and block of R gathered, `S = H P Hᵀ + R` (paper
    /// Eq. 23's bracket) and its Cholesky factor `L`; errors if S is not
    /// finite or not positive definite.
    fn factor_innovation_covariance(
        &mut self,
        what: &'static str,
        step: u64,
        p_prior: MatRef<'_, T>,
        h: MatRef<'_, T>,
        r: MatRef<'_, T>,
    ) -> Result<()> {
        let (n, ma) = (p_prior.nrows(), self.used);
        for (a, &i) in self.active[..ma].iter().enumerate() {
            for j in 0..n {
                self.h_a[(a, j)] = h[(i, j)];
            }
            for (b, &k) in self.active[..ma].iter().enumerate() {
                self.r_a[(a, b)] = r[(i, k)];
            }
        }
        let h_a = self.h_a.as_ref().submatrix(0, 0, ma, n);
        let mut pht = self.pht.as_mut().submatrix_mut(0, 0, n, ma);
        let mut s = self.s.as_mut().submatrix_mut(0, 0, ma, ma);
        linalg::mul(
            pht.as_mut(),
            Accum::Replace,
            p_prior,
            h_a.transpose(),
            T::one(),
        );
        s.copy_from(self.r_a.as_ref().submatrix(0, 0, ma, ma));
        linalg::mul(s.as_mut(), Accum::Add, h_a, pht.as_ref(), T::one());
        linalg::symmetrize(s.as_mut());
        if let Some(idx) = first_non_finite(s.as_ref()) {
            return Err(KalmanError::NonFinite {
                what: "innovation covariance",
                index: self.active[idx],
            });
        }
        let mut l = self.l.as_mut().submatrix_mut(0, 0, ma, ma);
        l.copy_from(s.as_ref());
        if let Err(pivot) = self.chol.factor(l.as_mut()) {
            return Err(KalmanError::NotPositiveDefinite {
                what,
                step,
                component: self.active[pivot],
            });
        }
        Ok(())
    }

    /// `Kᵀ = S⁻¹ (P Hᵀ)ᵀ` by Cholesky solve, the rows of `frozen`
    /// components zeroed; the covariance form to use (Joseph when a
    /// component is frozen: the standard form needs the optimal gain).
    fn solve_gain(&mut self, form: CovarianceUpdate, frozen: Option<&[bool]>) -> CovarianceUpdate {
        let (n, ma) = (self.kt.ncols(), self.used);
        let mut kt = self.kt.as_mut().submatrix_mut(0, 0, ma, n);
        kt.copy_from(self.pht.as_ref().submatrix(0, 0, n, ma).transpose());
        linalg::cholesky_solve(self.l.as_ref().submatrix(0, 0, ma, ma), kt.as_mut());
        match frozen.filter(|f| f.iter().any(|&b| b)) {
            Some(frozen) => {
                for (j, _) in frozen.iter().enumerate().filter(|(_, b)| **b) {
                    for a in 0..ma {
                        kt[(a, j)] = T::zero();
                    }
                }
                CovarianceUpdate::Joseph
            }
            None => form,
        }
    }

    /// `x⁺ = x⁻ + K d` (paper Eq. 24) into `x_post` (which holds `x⁻`), and
    /// the NIS `dᵀ S⁻¹ d = |L⁻¹ d|²` and `ln det S = 2 Σ ln L_ii`.
    fn correct_state(&mut self, x_post: &mut [T]) -> (T, T) {
        // Vector operations are plain loops, not faer kernels: faer's SIMD
        // paths depend on the alignment of the data, and `Vec` storage has
        // no fixed alignment, so a kernel could round differently in two
        // filters holding the same numbers (and checkpoints must resume bit
        // for bit).
        let ma = self.used;
        let d = &self.d[..ma];
        for (a, &da) in d.iter().enumerate() {
            for (i, xi) in x_post.iter_mut().enumerate() {
                *xi += self.kt[(a, i)] * da;
            }
        }
        let l = &self.l;
        let z = &mut self.z[..ma];
        for i in 0..ma {
            let mut acc = d[i];
            for k in 0..i {
                acc -= l[(i, k)] * z[k];
            }
            z[i] = acc / l[(i, i)];
        }
        let nis = z.iter().fold(T::zero(), |acc, &zi| acc + zi * zi);
        let log_det_s = (0..ma).fold(T::zero(), |acc, i| acc + l[(i, i)].ln()) * T::lit(2.0);
        (nis, log_det_s)
    }

    /// `P⁺` in `form`: standard `P⁻ − K (H P⁻)` (paper Eq. 25), or Joseph
    /// `(I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ`; symmetrised.
    fn posterior_covariance(
        &mut self,
        form: CovarianceUpdate,
        p_prior: MatRef<'_, T>,
        mut p_post: MatMut<'_, T>,
    ) {
        let (n, ma) = (p_prior.nrows(), self.used);
        let kt = self.kt.as_ref().submatrix(0, 0, ma, n);
        let pht = self.pht.as_ref().submatrix(0, 0, n, ma);
        match form {
            CovarianceUpdate::Standard => {
                // H P⁻ = (P⁻ Hᵀ)ᵀ.
                p_post.copy_from(p_prior);
                linalg::mul(
                    p_post.as_mut(),
                    Accum::Add,
                    kt.transpose(),
                    pht.transpose(),
                    -T::one(),
                );
            }
            CovarianceUpdate::Joseph => {
                let h_a = self.h_a.as_ref().submatrix(0, 0, ma, n);
                let mut a = self.a.as_mut();
                linalg::mul(a.as_mut(), Accum::Replace, kt.transpose(), h_a, -T::one());
                for i in 0..n {
                    a[(i, i)] += T::one();
                }
                linalg::mul(
                    self.t.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    p_prior,
                    T::one(),
                );
                linalg::mul(
                    p_post.as_mut(),
                    Accum::Replace,
                    self.t.as_ref(),
                    a.as_ref().transpose(),
                    T::one(),
                );
                let mut kr = self.kr.as_mut().submatrix_mut(0, 0, n, ma);
                let r_a = self.r_a.as_ref().submatrix(0, 0, ma, ma);
                linalg::mul(kr.as_mut(), Accum::Replace, kt.transpose(), r_a, T::one());
                linalg::mul(p_post.as_mut(), Accum::Add, kr.as_ref(), kt, T::one());
            }
        }
        linalg::symmetrize(p_post.as_mut());
    }
}

fn first_non_finite<T: Scalar>(a: MatRef<'_, T>) -> Option<usize> {
    (0..a.nrows()).find(|&i| (0..a.ncols()).any(|j| !a[(i, j)].is_finite()))
}

/// `P⁻ = F P Fᵀ + Q` (paper Eq. 22) into `p_out`, symmetrised; `fp` is an
/// `n × n` scratch buffer.
pub(crate) fn predict_covariance<T: Scalar>(
    f: MatRef<'_, T>,
    p: MatRef<'_, T>,
    q: MatRef<'_, T>,
    mut fp: MatMut<'_, T>,
    mut p_out: MatMut<'_, T>,
) {
    linalg::mul(fp.as_mut(), Accum::Replace, f, p, T::one());
    p_out.copy_from(q);
    linalg::mul(
        p_out.as_mut(),
        Accum::Add,
        fp.as_ref(),
        f.transpose(),
        T::one(),
    );
    linalg::symmetrize(p_out);
}
