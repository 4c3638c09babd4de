//! Linear-algebra backends: where a filter keeps its matrices and which
//! kernels compute its products and its measurement update.
//!
//! The EKF ([`ExtendedKalmanFilter`](crate::ExtendedKalmanFilter)), the
//! joint EKF ([`JointExtendedKalmanFilter`](crate::JointExtendedKalmanFilter))
//! and the dual EKF ([`DualExtendedKalmanFilter`](crate::DualExtendedKalmanFilter),
//! over a [`DualBackend`]: two filters and the matrices between them) are
//! written once, generic over a [`Backend`], in the manner of nalgebra's
//! `Dim`: one code path, two storages.
//!
//! - [`Dynamic`]: sizes known at run time; faer matrices, faer's blocked
//!   products and Cholesky factorisation. The choice for large models
//!   (from about 32–64 states on) and for models whose size is only known
//!   from a configuration file.
//! - [`Fixed<N, M>`](Fixed): `N` states and `M` measurement components
//!   fixed at compile time; every matrix is a stack array of compile-time
//!   shape, the Joseph update is a rank-`M` correction, and the step is
//!   compiled for AVX-512, for AVX2 + FMA and for the baseline, the CPU's
//!   best chosen at run time ([`SimdLevel`](crate::small::SimdLevel)).
//!   Often ten times faster than [`Dynamic`] for a dozen states
//!   (`docs/performance.md`).
//!
//! The two give the same estimates to rounding (the fixed kernels sum in
//! another order, and use fused multiply–adds where the CPU has them).
//! The trait is sealed: its items are the filters' internals.
//!
//! ```
//! use kalman::backend::{Dynamic, Fixed};
//! use kalman::{ExtendedKalmanFilter, EkfConfig, LinearModel};
//! use kalman::faer::Mat;
//!
//! // One model, one configuration, run by either backend.
//! let model = LinearModel::new(Mat::from_fn(1, 1, |_, _| 1.0), Mat::from_fn(1, 1, |_, _| 1.0))?;
//! let one = || Mat::from_fn(1, 1, |_, _| 1.0);
//! let config = EkfConfig::new(vec![0.0], one(), one(), one());
//! let mut general = ExtendedKalmanFilter::<f64, _, Dynamic>::new(model.clone(), config.clone())?;
//! let mut fixed = ExtendedKalmanFilter::<f64, _, Fixed<1, 1>>::new(model, config)?;
//! general.step(&[], 1.0, &[2.0])?;
//! fixed.step(&[], 1.0, &[2.0])?;
//! assert!((general.state()[0] - fixed.state()[0]).abs() < 1e-15);
//! # Ok::<(), kalman::KalmanError>(())
//! ```

mod dual;
mod dynamic;
pub(crate) mod fixed;
pub(crate) mod simd;
mod storage;

use std::fmt::Debug;

use faer::MatRef;

pub use dual::DualBackend;
pub(crate) use dual::{DualWorkspace, ParamOf, StateOf, parameter_jacobian};
pub use dynamic::Dynamic;
pub use fixed::{Fixed, FixedDual};
pub use storage::{MatrixStorage, VectorStorage};

use crate::covariance::CovarianceUpdate;
use crate::update::UpdateStats;
use crate::{Result, Scalar};
use simd::Arithmetic;

mod sealed {
    pub trait Sealed {}
}

/// Storage and kernels of a filter with `n` states and `m` measurement
/// components: [`Dynamic`] (faer, any size) or [`Fixed`] (compile-time
/// sizes, SIMD kernels). Sealed; see the [module docs](self).
pub trait Backend<T: Scalar>: sealed::Sealed + Debug + Send + Sync + Sized + 'static {
    /// Whether the step is compiled once per SIMD level and dispatched at
    /// run time (the fixed kernels), or compiled once (faer dispatches
    /// inside its own kernels).
    #[doc(hidden)]
    const DISPATCHED: bool;
    /// The number of states compiled in, if any.
    #[doc(hidden)]
    const STATES: Option<usize>;
    /// A state vector (n).
    #[doc(hidden)]
    type StateVec: VectorStorage<T>;
    /// A measurement vector (m).
    #[doc(hidden)]
    type MeasVec: VectorStorage<T>;
    /// An n × n matrix.
    #[doc(hidden)]
    type StateMat: MatrixStorage<T>;
    /// An m × n matrix (the measurement Jacobian).
    #[doc(hidden)]
    type MeasJac: MatrixStorage<T>;
    /// An m × m matrix.
    #[doc(hidden)]
    type MeasMat: MatrixStorage<T>;
    /// The buffers of one measurement update.
    #[doc(hidden)]
    type Update: Debug + Send + Sync;

    /// Errors unless the backend can hold a model of this size.
    #[doc(hidden)]
    fn check_sizes(n: usize, m: usize) -> Result<()>;

    /// Update buffers for `n` states and `m` components.
    #[doc(hidden)]
    fn new_update(n: usize, m: usize) -> Self::Update;

    /// `P⁻ = F P Fᵀ + Q` (paper Eq. 22), symmetrised; `fp` is scratch.
    #[doc(hidden)]
    fn predict_covariance<K: Arithmetic>(
        f: &Self::StateMat,
        p: &Self::StateMat,
        q: &Self::StateMat,
        fp: &mut Self::StateMat,
        out: &mut Self::StateMat,
    );

    /// `P⁻ = P + Q`, symmetrised: the prediction with `F = I` (constant
    /// parameters, paper Eq. 33).
    #[doc(hidden)]
    fn predict_covariance_identity<K: Arithmetic>(
        p: &Self::StateMat,
        q: &Self::StateMat,
        out: &mut Self::StateMat,
    );

    /// Selects the components with a finite innovation (NaN marks a
    /// missing or masked-out one).
    #[doc(hidden)]
    fn select(upd: &mut Self::Update, innovation: &Self::MeasVec);

    /// The posterior from the prior for the selected components (gain by
    /// Cholesky solve, Joseph or standard form; `frozen` components get
    /// zero gain rows and the Joseph form). The prior is not modified.
    #[doc(hidden)]
    #[allow(clippy::too_many_arguments)]
    fn update<K: Arithmetic>(
        upd: &mut Self::Update,
        what: &'static str,
        step: u64,
        x_prior: &Self::StateVec,
        p_prior: &Self::StateMat,
        h: &Self::MeasJac,
        r: &Self::MeasMat,
        form: CovarianceUpdate,
        frozen: Option<&[bool]>,
        x_post: &mut Self::StateVec,
        p_post: &mut Self::StateMat,
    ) -> Result<UpdateStats<T>>;

    /// The indices of the components used by the last update.
    #[doc(hidden)]
    fn active(upd: &Self::Update) -> &[usize];

    /// The gain of the last update (n × used components).
    #[doc(hidden)]
    fn gain(upd: &Self::Update) -> MatRef<'_, T>;

    /// The used block of S scattered into `s_full`, NaN elsewhere.
    #[doc(hidden)]
    fn scatter_s(upd: &Self::Update, s_full: &mut Self::MeasMat);

    /// `Q ← α Q + (1 − α)(K d)(K d)ᵀ` (paper Eq. 34), `dx = K d`.
    #[doc(hidden)]
    fn adapt_q(q: &mut Self::StateMat, alpha: f64, dx: &Self::StateVec);

    /// `R_aa ← α R_aa + (1 − α)(ε εᵀ + H_a P⁺ H_aᵀ)` on the used
    /// components of the last update; `residual` is `y − h(x⁺)`.
    #[doc(hidden)]
    fn adapt_r(
        upd: &mut Self::Update,
        r: &mut Self::MeasMat,
        alpha: f64,
        residual: &Self::MeasVec,
        p_post: &Self::StateMat,
    );
}
