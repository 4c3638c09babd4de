//! The measurement update on fixed-size arrays: the equations of the
//! general path (`crate::update`, `docs/filters.md`) with the same
//! missing-component selection and error reporting; the gain from the
//! square-root-free Cholesky factor `S = L D Lᵀ` (same pivot test as the
//! general path's LLᵀ, whose pivots are the square roots of `D`'s).
//!
//! The Joseph form `P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ` is evaluated
//! without forming the n × n matrix `I − K H`: with `U = P⁻ Hᵀ`,
//!
//! ```text
//! T  = (I − K H) P⁻ = P⁻ − K Uᵀ
//! P⁺ = T (I − K H)ᵀ + K R Kᵀ = T − (T Hᵀ − K R) Kᵀ
//! ```
//!
//! — the same product, distributed over the rank-m factor `K H`, so it
//! costs O(n² m) instead of O(n³). With `S = H U + R` (symmetric), the
//! factor is `T Hᵀ − K R = U − K (H U)ᵀ − K R = U − K S`, an n × m product
//! instead of an n × n × m one:
//!
//! ```text
//! P⁺ = P⁻ − K Uᵀ − (U − K S) Kᵀ
//! ```
//!
//! This holds for any `K`: it is still the Joseph form of the computed
//! gain (no use is made of `K` being optimal, and frozen parameters zero
//! rows of `K`), so a gain error enters `P⁺` only to second order, as in
//! the dense evaluation.

use super::kernels::{Init, axpy_columns, axpy_upper, upper_fits};
use super::ldl::Ldl;
use super::matrix::ArrayMatrix;
use crate::backend::simd::Arithmetic;
use crate::covariance::CovarianceUpdate;
use crate::update::UpdateStats;
use crate::{KalmanError, Result, Scalar};

/// Buffers of one fixed-size measurement update: `N` states, up to `MM`
/// measurement components.
#[derive(Debug, Clone)]
pub struct SmallUpdate<T, const N: usize, const MM: usize> {
    /// Indices of the components used (first `used`).
    pub active: [usize; MM],
    pub used: usize,
    /// Innovation of the used components (first `used`).
    pub d: [T; MM],
    /// Used rows of H as columns: `ht[a]` is row `active[a]` of H (an
    /// N-vector, first `used` columns), so that products with it run over
    /// contiguous vectors.
    pub ht: ArrayMatrix<T, N, MM>,
    u: ArrayMatrix<T, N, MM>,
    /// Innovation covariance of the used components.
    pub s: ArrayMatrix<T, MM, MM>,
    /// `S = L D Lᵀ`.
    ldl: Ldl<T, MM>,
    /// Gain columns `K[:, a]` (first `used`).
    pub k: ArrayMatrix<T, N, MM>,
    w: ArrayMatrix<T, N, MM>,
    /// Whether [`Self::update`] computes the NIS and ln det S (the dual
    /// EKF's parameter filter does not report them).
    stats: bool,
}

impl<T: Scalar, const N: usize, const MM: usize> SmallUpdate<T, N, MM> {
    pub fn new() -> Self {
        Self {
            active: [0; MM],
            used: 0,
            d: [T::zero(); MM],
            ht: ArrayMatrix([[T::zero(); N]; MM]),
            u: ArrayMatrix([[T::zero(); N]; MM]),
            s: ArrayMatrix([[T::zero(); MM]; MM]),
            ldl: Ldl::new(),
            k: ArrayMatrix([[T::zero(); N]; MM]),
            w: ArrayMatrix([[T::zero(); N]; MM]),
            stats: true,
        }
    }

    /// An update whose statistics are not needed: [`Self::update`] then
    /// returns zero NIS and ln det S (the divisions and the logarithm lie
    /// on the step's critical path).
    pub fn without_stats() -> Self {
        Self {
            stats: false,
            ..Self::new()
        }
    }

    /// Selects the used components: finite innovation (NaN marks missing
    /// or masked-out components, see `innovation`).
    #[inline(always)]
    pub fn select(&mut self, innovation: &[T; MM]) {
        let mut k = 0;
        for (i, &di) in innovation.iter().enumerate() {
            if di.is_finite() {
                self.active[k] = i;
                self.d[k] = di;
                k += 1;
            }
        }
        self.used = k;
    }

    /// Posterior from the prior for the selected components; the prior is
    /// not modified. Errors as the general path. Components with
    /// `frozen[j]` are not corrected (zero gain rows, the Schmidt
    /// "consider" update), and the covariance is then formed in Joseph
    /// form whatever `form` says, as on the general path.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn update<K: Arithmetic>(
        &mut self,
        what: &'static str,
        step: u64,
        x_prior: &[T; N],
        p_prior: &ArrayMatrix<T, N, N>,
        h: &ArrayMatrix<T, MM, N>,
        r: &ArrayMatrix<T, MM, MM>,
        form: CovarianceUpdate,
        frozen: Option<&[bool; N]>,
        x_post: &mut [T; N],
        p_post: &mut ArrayMatrix<T, N, N>,
    ) -> Result<UpdateStats<T>> {
        // The same body twice: with every component used (the common
        // case) the count is a compile-time constant and the short loops
        // over components unroll; otherwise it is the run-time count.
        if self.used == MM {
            self.update_with::<K>(
                MM, what, step, x_prior, p_prior, h, r, form, frozen, x_post, p_post,
            )
        } else {
            self.update_with::<K>(
                self.used, what, step, x_prior, p_prior, h, r, form, frozen, x_post, p_post,
            )
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn update_with<K: Arithmetic>(
        &mut self,
        ma: usize,
        what: &'static str,
        step: u64,
        x_prior: &[T; N],
        p_prior: &ArrayMatrix<T, N, N>,
        h: &ArrayMatrix<T, MM, N>,
        r: &ArrayMatrix<T, MM, MM>,
        form: CovarianceUpdate,
        frozen: Option<&[bool; N]>,
        x_post: &mut [T; N],
        p_post: &mut ArrayMatrix<T, N, N>,
    ) -> Result<UpdateStats<T>> {
        self.innovation_covariance::<K>(ma, p_prior, h, r)?;
        self.factor(ma, what, step)?;
        let form = self.gain::<K>(ma, form, frozen);
        Ok(self.posterior::<K>(ma, x_prior, p_prior, form, x_post, p_post))
    }

    /// The update in four phases, so that a caller with two independent
    /// updates (the dual EKF) can run their short dependent chains side by
    /// side: [`Self::innovation_covariance`], [`Self::factor`],
    /// [`Self::gain`], [`Self::posterior`], each for the first `ma` used
    /// components (`ma = 0`: the posterior is the prior).
    ///
    /// Phase 1: gathers the used rows of H, `U = P⁻ Hᵀ` and
    /// `S = H U + R`; errors if S is not finite.
    #[inline(always)]
    pub fn innovation_covariance<K: Arithmetic>(
        &mut self,
        ma: usize,
        p_prior: &ArrayMatrix<T, N, N>,
        h: &ArrayMatrix<T, MM, N>,
        r: &ArrayMatrix<T, MM, MM>,
    ) -> Result<()> {
        for a in 0..ma {
            let row = self.active[a];
            for j in 0..N {
                self.ht[a][j] = h[j][row];
            }
        }
        // U = P Hᵀ, column a = Σ_j P[:, j] H[a, j].
        axpy_columns::<K, T, N>(
            &mut self.u[..],
            Init::Zero,
            T::one(),
            &p_prior[..],
            N,
            ma,
            |j, a| self.ht[a][j],
        );
        // S = H U + R (paper Eq. 23's bracket), column b of the used
        // block from the full column R[:, b] + Σ_j H[:, j] U[j, b]: MM-vector
        // multiply-adds over the columns of H (one vector operation per
        // state instead of a dot product per entry, whose reduction does
        // not vectorise), in four interleaved partial sums so that the
        // dependent chains are N/4 long. The upper triangle is kept and
        // mirrored below, so S is symmetric by construction.
        for b in 0..ma {
            let ub = &self.u[b];
            let mut part = [[T::zero(); MM]; 4];
            for (j, (hj, &c)) in h.iter().zip(ub).enumerate() {
                let p = &mut part[j % 4];
                for (pv, &hv) in p.iter_mut().zip(hj) {
                    *pv = K::madd(hv, c, *pv);
                }
            }
            let rb = &r[self.active[b]];
            let mut col = [T::zero(); MM];
            for (i, v) in col.iter_mut().enumerate() {
                *v = rb[i] + ((part[0][i] + part[1][i]) + (part[2][i] + part[3][i]));
            }
            for a in 0..=b {
                let v = col[self.active[a]];
                self.s[b][a] = v;
                self.s[a][b] = v;
            }
        }
        // One pass with a boolean AND decides the common case.
        let mut finite = true;
        for col in &self.s[..ma] {
            for v in &col[..ma] {
                finite &= v.is_finite();
            }
        }
        if !finite {
            let row = (0..ma)
                .find(|&i| (0..ma).any(|j| !self.s[j][i].is_finite()))
                .unwrap_or(0);
            return Err(KalmanError::NonFinite {
                what: "innovation covariance",
                index: self.active[row],
            });
        }
        Ok(())
    }

    /// Phase 2: `S = L D Lᵀ` ([`Ldl::factor`]), naming `what` and `step`
    /// if S is not positive definite.
    #[inline(always)]
    pub fn factor(&mut self, ma: usize, what: &'static str, step: u64) -> Result<()> {
        self.ldl.factor(&self.s, ma, &self.active, what, step)
    }

    /// Phase 3: the gain `K`, its rows of `frozen` components zeroed (the
    /// Schmidt "consider" update). Returns the covariance form to use:
    /// `form`, or Joseph when a component is frozen (as on the general
    /// path: the standard form needs the optimal gain).
    #[inline(always)]
    pub fn gain<K: Arithmetic>(
        &mut self,
        ma: usize,
        form: CovarianceUpdate,
        frozen: Option<&[bool; N]>,
    ) -> CovarianceUpdate {
        self.ldl.solve::<K, N>(ma, &self.u[..], &mut self.k[..]);
        match frozen.filter(|f| f.iter().any(|&b| b)) {
            Some(frozen) => {
                for (j, _) in frozen.iter().enumerate().filter(|(_, b)| **b) {
                    for a in 0..ma {
                        self.k[a][j] = T::zero();
                    }
                }
                CovarianceUpdate::Joseph
            }
            None => form,
        }
    }

    /// Phase 4: `x⁺`, `P⁺` in `form` and the statistics.
    #[inline(always)]
    pub fn posterior<K: Arithmetic>(
        &mut self,
        ma: usize,
        x_prior: &[T; N],
        p_prior: &ArrayMatrix<T, N, N>,
        form: CovarianceUpdate,
        x_post: &mut [T; N],
        p_post: &mut ArrayMatrix<T, N, N>,
    ) -> UpdateStats<T> {
        *x_post = *x_prior;
        if ma == 0 {
            *p_post = *p_prior;
            return UpdateStats {
                dof: 0,
                nis: T::zero(),
                log_det_s: T::zero(),
            };
        }
        // x⁺ = x⁻ + K d (paper Eq. 24).
        for a in 0..ma {
            let da = self.d[a];
            for (x, &kv) in x_post.iter_mut().zip(&self.k[a]) {
                *x = K::madd(kv, da, *x);
            }
        }
        let (nis, log_det_s) = if self.stats {
            self.ldl.nis_and_log_det(ma, &self.d)
        } else {
            (T::zero(), T::zero())
        };

        self.posterior_covariance::<K>(ma, p_prior, form, p_post);
        UpdateStats {
            dof: ma,
            nis,
            log_det_s,
        }
    }

    /// `P⁺ = P⁻ − K Uᵀ`: the standard form (paper Eq. 25), and the first
    /// part of the Joseph form, whose second is `P⁺ −= (U − K S) Kᵀ`
    /// (module docs). Both forms are symmetric, so where the size splits
    /// into vector chunks only the upper triangle is formed and then
    /// mirrored (`kernels::axpy_upper`).
    #[inline(always)]
    fn posterior_covariance<K: Arithmetic>(
        &mut self,
        ma: usize,
        p_prior: &ArrayMatrix<T, N, N>,
        form: CovarianceUpdate,
        p_post: &mut ArrayMatrix<T, N, N>,
    ) {
        let one = T::one();
        let upper = upper_fits::<K, N>();
        if upper {
            axpy_upper::<K, T, N>(
                p_post,
                Init::From(&p_prior[..]),
                -one,
                &self.k[..],
                ma,
                |a, j| self.u[a][j],
            );
        } else {
            axpy_columns::<K, T, N>(
                &mut p_post[..],
                Init::From(&p_prior[..]),
                -one,
                &self.k[..],
                ma,
                N,
                |a, j| self.u[a][j],
            );
        }
        if form == CovarianceUpdate::Joseph {
            // W = T Hᵀ − K R = U − K S (module docs), then P⁺ −= W Kᵀ.
            axpy_columns::<K, T, N>(
                &mut self.w[..],
                Init::From(&self.u[..]),
                -one,
                &self.k[..],
                ma,
                ma,
                |b, a| self.s[a][b],
            );
            if upper {
                axpy_upper::<K, T, N>(p_post, Init::InPlace, -one, &self.w[..], ma, |a, j| {
                    self.k[a][j]
                });
            } else {
                axpy_columns::<K, T, N>(
                    &mut p_post[..],
                    Init::InPlace,
                    -one,
                    &self.w[..],
                    ma,
                    N,
                    |a, j| self.k[a][j],
                );
            }
        }
        if upper {
            K::mirror_upper(p_post);
        } else {
            K::symmetrize(p_post);
        }
    }

    /// Scatters the used block of S into a full `MM × MM` matrix, NaN
    /// elsewhere.
    pub fn scatter_s(&self, s_full: &mut ArrayMatrix<T, MM, MM>) {
        for col in s_full.iter_mut() {
            for v in col.iter_mut() {
                *v = T::nan();
            }
        }
        for b in 0..self.used {
            for a in 0..self.used {
                s_full[self.active[b]][self.active[a]] = self.s[b][a];
            }
        }
    }
}
