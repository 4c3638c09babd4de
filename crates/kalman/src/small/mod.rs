//! Fixed-size filters for small models: the fast path.
//!
//! [`SmallEkf`], [`SmallDualEkf`] and [`SmallJointEkf`] are the filters of
//! this crate ([`Ekf`](crate::Ekf), [`DualEkf`](crate::DualEkf),
//! [`JointEkf`](crate::JointEkf)) with their sizes as const generics: the
//! same model traits (Jacobians are written into faer views of the
//! filter's arrays), the same configuration types, options, errors,
//! diagnostics and checkpoints, and results that agree with the general
//! path to rounding (`crates/models-test/tests/small_filters.rs` checks
//! 1e-12). What differs is how the step is computed:
//!
//! - every matrix is a stack array of compile-time shape, so loops have
//!   fixed trip counts and there is no per-call overhead of a general
//!   matrix library (about 25 calls of 25–100 ns each at n = 16);
//! - the Joseph update is applied as a rank-m correction (see
//!   `update.rs`), O(n² m) instead of O(n³), and S as dot products of
//!   contiguous vectors;
//! - `(P + Pᵀ)/2` uses in-register block transposes for `f64`
//!   (`symmetrize.rs`), the same bits as the scalar loop;
//! - the step is compiled for AVX-512, for AVX2 + FMA and for the baseline
//!   and the CPU's best is chosen at run time ([`SimdLevel`]), so a default
//!   `cargo build --release` gets the vector units without target-cpu
//!   flags.
//!
//! Use them for up to a few dozen states; from n ≈ 32–64 the general faer
//! path is faster (`docs/performance.md` has the measurements). The arrays
//! live inside the filter, so a filter for n states holds about
//! 10 n² scalars: box it (or use the general path) for large n.
//!
//! [`SmallStaticJointEkf`] has no general counterpart of its own: it is
//! the joint EKF for a small state and many **static** parameters (tens),
//! of which only a few enter any one step (a function tabulated on knots).
//! It exploits the structure `F = [[F_x, F_θ], [0, I]]` and the column
//! sparsity of `∂f/∂θ` and `∂h/∂θ`, found by scanning the Jacobians, and
//! agrees with [`JointEkf`](crate::JointEkf) to rounding; it adds frozen
//! parameters, an innovation gate and a state-covariance reset
//! (`docs/filters.md`).

// Numerical kernels index several arrays with the same loop variables.
#![allow(clippy::needless_range_loop)]

mod static_joint;

pub use crate::backend::fixed::SimdLevel;
pub use crate::dual_ekf::SmallDualEkf;
pub use crate::ekf::SmallEkf;
pub use crate::joint_ekf::SmallJointEkf;
pub use static_joint::SmallStaticJointEkf;
