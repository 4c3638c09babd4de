//! Run-time CPU-feature dispatch for the fixed-size filters.
//!
//! A default `cargo build --release` targets baseline x86-64 (SSE2), whose
//! vectors hold two `f64`. The fixed-size filters therefore compile their
//! whole step three times — for AVX-512, for AVX2 + FMA and for the
//! baseline — and pick the best copy the CPU supports when the filter is
//! built ([`SimdLevel::detect`]). The step is one `#[inline(always)]` body
//! instantiated inside `#[target_feature]` functions, so everything
//! inlined into it (the kernels, and model methods that are inlined) is
//! vectorised for the chosen level; no target-cpu flag is needed.
//!
//! With FMA available the kernels use fused multiply–adds (one rounding
//! instead of two), so the AVX levels and the baseline differ in the last
//! bits; a filter keeps its level for its life, so a restored checkpoint
//! resumes bit for bit on the same machine.

use super::fixed::matrix::ArrayMatrix;
#[cfg(target_arch = "x86_64")]
use super::fixed::symmetrize::as_f64;
use super::fixed::symmetrize::{mirror_lower_pairs, mirror_pairs, scalar_pairs};
use crate::{KalmanError, Result, Scalar};

/// The instruction-set level a fixed-size filter runs its step with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimdLevel {
    /// Baseline code (SSE2 on x86-64), separate multiply and add.
    Baseline,
    /// AVX2 with fused multiply–add (x86-64 only).
    Avx2Fma,
    /// AVX-512 (F, VL, DQ) with fused multiply–add (x86-64 only).
    Avx512,
}

impl SimdLevel {
    /// The best level this CPU supports.
    ///
    /// ```
    /// let level = kalman::small::SimdLevel::detect();
    /// assert!(level.is_supported());
    /// ```
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("avx2")
            {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Self::Avx2Fma;
            }
        }
        Self::Baseline
    }

    /// Whether this CPU can run code of this level.
    pub fn is_supported(self) -> bool {
        match self {
            Self::Baseline => true,
            Self::Avx2Fma => matches!(Self::detect(), Self::Avx2Fma | Self::Avx512),
            Self::Avx512 => Self::detect() == Self::Avx512,
        }
    }

    /// The name used in reports (`baseline`, `avx2+fma`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2Fma => "avx2+fma",
            Self::Avx512 => "avx512",
        }
    }
}

/// Errors unless this CPU supports `level`.
pub(crate) fn check_level(level: SimdLevel) -> Result<()> {
    if level.is_supported() {
        Ok(())
    } else {
        Err(KalmanError::InvalidConfig {
            field: "simd_level",
            message: format!("this CPU does not support `{}`", level.name()),
        })
    }
}

/// What a dispatched filter call does, as a const parameter of its task
/// so that each call's copy holds only its own path.
pub(crate) mod call {
    /// The time update alone.
    pub const PREDICT: u8 = 0;
    /// The measurement update alone.
    pub const UPDATE: u8 = 1;
    /// Both, committed together.
    pub const STEP: u8 = 2;
}

/// A computation compiled once per SIMD level: a filter's step (or
/// predict, or update) with its arguments. [`run_at`] is the one place
/// where the level is chosen; every filter hands it its task.
pub(crate) trait SimdTask {
    /// What the computation returns.
    type Output;
    /// The computation with the kernels of `K`. Implementations are
    /// `#[inline(always)]`, so that the body is compiled inside the
    /// `#[target_feature]` function of each level.
    fn run<K: Arithmetic>(self) -> Self::Output;
}

/// Runs `task` with the kernels of `level` when `dispatched` (a fixed-size
/// backend), else with the baseline ones (faer dispatches inside its own
/// kernels). `level` must be one this CPU supports: the filters hold only
/// a detected level or one passed through [`check_level`].
#[inline(always)]
pub(crate) fn run_at<Task: SimdTask>(
    dispatched: bool,
    level: SimdLevel,
    task: Task,
) -> Task::Output {
    if dispatched {
        match level {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `level` is supported by this CPU (see above).
            SimdLevel::Avx512 => return unsafe { run_avx512(task) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdLevel::Avx2Fma => return unsafe { run_avx2(task) },
            _ => {}
        }
    }
    task.run::<Plain>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn run_avx512<Task: SimdTask>(task: Task) -> Task::Output {
    task.run::<Fused512>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<Task: SimdTask>(task: Task) -> Task::Output {
    task.run::<Fused256>()
}

/// How the kernels form `a·b + c` (fused where the level has FMA), the
/// vector width in `f64` lanes the kernels block their loops for, and the
/// kernels written with the level's intrinsics.
///
/// `Fused256` and `Fused512` are only used inside the step copies compiled
/// for their features (`#[target_feature]`), which run only on a CPU that
/// has them ([`SimdLevel`]): their intrinsic kernels rely on that.
pub trait Arithmetic {
    /// `f64` lanes of one vector register.
    const LANES: usize;
    fn madd<T: Scalar>(a: T, b: T, c: T) -> T;
    /// `A ← (A + Aᵀ)/2` (`symmetrize.rs`).
    fn symmetrize<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        scalar_pairs(a, 0);
    }
    /// The upper triangle of `A` copied onto the lower one.
    fn mirror_upper<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        mirror_pairs(a, 0);
    }
    /// The lower triangle of `A` copied onto the upper one.
    fn mirror_lower<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        mirror_lower_pairs(a, 0);
    }
}

/// Separate multiply and add (baseline: no FMA instruction, SSE2).
pub(crate) struct Plain;
/// Fused multiply–add on 256-bit vectors (AVX2).
pub(crate) struct Fused256;
/// Fused multiply–add on 512-bit vectors (AVX-512).
pub(crate) struct Fused512;

impl Arithmetic for Plain {
    const LANES: usize = 2;
    #[inline(always)]
    fn madd<T: Scalar>(a: T, b: T, c: T) -> T {
        a * b + c
    }
}

impl Arithmetic for Fused256 {
    const LANES: usize = 4;
    #[inline(always)]
    fn madd<T: Scalar>(a: T, b: T, c: T) -> T {
        num_traits::Float::mul_add(a, b, c)
    }
    #[inline(always)]
    fn symmetrize<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: this level runs only where AVX2 is present (trait
            // docs).
            unsafe { super::fixed::symmetrize::x86::symmetrize_avx2(a) };
            return;
        }
        scalar_pairs(a, 0);
    }
    #[inline(always)]
    fn mirror_upper<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: as for `symmetrize`.
            unsafe { super::fixed::symmetrize::x86_mirror4::mirror_avx2(a) };
            return;
        }
        mirror_pairs(a, 0);
    }
    #[inline(always)]
    fn mirror_lower<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: as for `symmetrize`.
            unsafe { super::fixed::symmetrize::x86_mirror4::mirror_lower_avx2(a) };
            return;
        }
        mirror_lower_pairs(a, 0);
    }
}

impl Arithmetic for Fused512 {
    const LANES: usize = 8;
    #[inline(always)]
    fn madd<T: Scalar>(a: T, b: T, c: T) -> T {
        num_traits::Float::mul_add(a, b, c)
    }
    #[inline(always)]
    fn symmetrize<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: this level runs only where AVX-512 F is present
            // (trait docs).
            unsafe { super::fixed::symmetrize::x86::symmetrize_avx512(a) };
            return;
        }
        scalar_pairs(a, 0);
    }
    #[inline(always)]
    fn mirror_upper<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: as for `symmetrize`.
            unsafe { super::fixed::symmetrize::x86::mirror_avx512(a) };
            return;
        }
        mirror_pairs(a, 0);
    }
    #[inline(always)]
    fn mirror_lower<T: Scalar, const N: usize>(a: &mut ArrayMatrix<T, N, N>) {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = as_f64(a) {
            // SAFETY: as for `symmetrize`.
            unsafe { super::fixed::symmetrize::x86::mirror_lower_avx512(a) };
            return;
        }
        mirror_lower_pairs(a, 0);
    }
}
