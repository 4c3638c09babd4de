//! Innovation- and residual-based noise adaptation (Akhlaghi, Zhou & Huang,
//! "Adaptive adjustment of noise covariance in Kalman filter for dynamic
//! state estimation", IEEE PES General Meeting 2017).
//!
//! - Process noise (paper Eq. 34): `Q_k = α Q_{k−1} + (1 − α) K_k d_k d_kᵀ K_kᵀ`,
//!   with `d_k` the innovation, so `K d` is the state correction of step k.
//! - Measurement noise: `R_k = α R_{k−1} + (1 − α)(ε_k ε_kᵀ + H_k P_k⁺ H_kᵀ)`,
//!   with `ε_k = y_k − h(x_k⁺)` the post-update residual. The covariance is
//!   the *posterior* one: for the optimal gain `E[ε εᵀ] = R − H P⁺ Hᵀ`, so
//!   this is the term that makes the rule unbiased (as DESIGN.md §3 writes
//!   it; see `docs/filters.md`, checked by hand in
//!   `crates/models-test/tests/adaptive_noise.rs`).
//!
//! Only the rows and columns of measurement components actually used in a
//! step are adapted.

use faer::{Accum, MatMut, MatRef};
use serde::{Deserialize, Serialize};

use crate::linalg;
use crate::{KalmanError, Result, Scalar};

/// The noise-adaptation policy a filter runs with.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum NoiseAdaptation {
    /// Q and R stay as configured.
    #[default]
    Fixed,
    /// Adapt Q with forgetting factor `alpha` (paper Eq. 34; the paper uses 0.975).
    AdaptiveQ {
        /// Forgetting factor in (0, 1).
        alpha: f64,
    },
    /// Adapt R with forgetting factor `alpha`.
    AdaptiveR {
        /// Forgetting factor in (0, 1).
        alpha: f64,
    },
    /// Adapt both Q and R with forgetting factor `alpha`.
    AdaptiveQR {
        /// Forgetting factor in (0, 1).
        alpha: f64,
    },
}

impl NoiseAdaptation {
    /// The forgetting factor for Q, if Q is adapted.
    pub fn q_alpha(self) -> Option<f64> {
        match self {
            Self::AdaptiveQ { alpha } | Self::AdaptiveQR { alpha } => Some(alpha),
            _ => None,
        }
    }

    /// The forgetting factor for R, if R is adapted.
    pub fn r_alpha(self) -> Option<f64> {
        match self {
            Self::AdaptiveR { alpha } | Self::AdaptiveQR { alpha } => Some(alpha),
            _ => None,
        }
    }

    pub(crate) fn validate(self) -> Result<()> {
        let alpha = self.q_alpha().or(self.r_alpha());
        match alpha {
            Some(a) if !(a > 0.0 && a < 1.0) => Err(KalmanError::InvalidConfig {
                field: "noise_adaptation.alpha",
                message: format!("forgetting factor must lie in (0, 1), got {a}"),
            }),
            _ => Ok(()),
        }
    }
}

/// `Q ← α Q + (1 − α) (K d)(K d)ᵀ`, where `K d = dx` is the state correction.
pub(crate) fn adapt_q<T: Scalar>(mut q: MatMut<'_, T>, alpha: f64, dx: &[T]) {
    let a = T::lit(alpha);
    let b = T::one() - a;
    let n = dx.len();
    for j in 0..n {
        for i in 0..n {
            q[(i, j)] = a * q[(i, j)] + b * dx[i] * dx[j];
        }
    }
}

/// `R_aa ← α R_aa + (1 − α)(ε εᵀ + H_a P⁺ H_aᵀ)` on the used components.
///
/// `residual` is the full-length post-update residual `y − h(x⁺)`;
/// `tmp` is an `n × m` and `hph` an `m × m` scratch buffer.
#[allow(clippy::too_many_arguments)]
pub(crate) fn adapt_r<T: Scalar>(
    mut r: MatMut<'_, T>,
    alpha: f64,
    active: &[usize],
    residual: &[T],
    h_a: MatRef<'_, T>,
    p_post: MatRef<'_, T>,
    tmp: MatMut<'_, T>,
    hph: MatMut<'_, T>,
) {
    let ma = active.len();
    let n = p_post.nrows();
    let mut tmp = tmp.submatrix_mut(0, 0, n, ma);
    let mut hph = hph.submatrix_mut(0, 0, ma, ma);
    linalg::mul(
        tmp.as_mut(),
        Accum::Replace,
        p_post,
        h_a.transpose(),
        T::one(),
    );
    linalg::mul(hph.as_mut(), Accum::Replace, h_a, tmp.as_ref(), T::one());
    let a = T::lit(alpha);
    let b = T::one() - a;
    for (bi, &i) in active.iter().enumerate() {
        for (bk, &k) in active.iter().enumerate() {
            let add = residual[i] * residual[k] + hph[(bi, bk)];
            r[(i, k)] = a * r[(i, k)] + b * add;
        }
    }
}
