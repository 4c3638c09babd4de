//! The fixed-size joint EKF for static parameters with sparse parameter
//! Jacobians: [`SmallStaticJointEkf`].
//!
//! The state is augmented with the parameters, `z = [x; θ]` (N + P = Z),
//! as in [`JointEkf`](crate::JointEkf), but the parameters are a random
//! walk (`θ⁻ = θ`, diagonal `Q_θ`), so the augmented transition Jacobian is
//!
//! ```text
//! F = [ F_x  F_θ ]        H = [ H_x  H_θ ]
//!     [ 0    I   ]
//! ```
//!
//! and only a few columns of `F_θ` (N × P) and `H_θ` (MM × P) are non-zero
//! in any one step (a function tabulated on knots: the knots near the
//! current operating point). Both are scanned after the model writes them
//! and their non-zero columns moved to the front, so every product below
//! runs over those columns only (an all-dense Jacobian works too, at the
//! dense cost).
//!
//! Prediction, with `A` the active columns of `F_θ`, `Fa = [F_x  F_θ[:, A]]`
//! (N × (N + a)) and `idx = [0..N, N + A]`:
//!
//! ```text
//! Y       = P[:, idx] Faᵀ                 (Z × N: P [F_x F_θ]ᵀ, the first N columns of P Fᵀ)
//! P_θx⁻   = Y[N.., :]  = P_θx F_xᵀ + P_θθ F_θᵀ      (= (F_x P_xθ + F_θ P_θθ)ᵀ)
//! P_xx⁻   = Fa Y[idx, :] + Q_x             (= F_x P_xx F_xᵀ + F_x P_xθ F_θᵀ + F_θ P_θx F_xᵀ + F_θ P_θθ F_θᵀ + Q_x)
//! P_θθ⁻   = P_θθ + Q_θ                     (diagonal Q_θ: only the diagonal changes)
//! ```
//!
//! so the prior differs from `P` only in its first N columns (and rows) and
//! the θθ diagonal: the prior is held as those columns (`y` = `P⁻[:, 0..N]`,
//! whole Z-vectors) and the rest is read from `P` itself. Update, with `B`
//! the active columns of `H_θ`:
//!
//! ```text
//! U   = P⁻ Hᵀ = P⁻[:, 0..N] H_xᵀ + P⁻[:, N + B] H_θ[:, B]ᵀ
//! S   = H U + R = L D Lᵀ,   K = U S⁻¹  (frozen parameters: zero rows)
//! P⁺  = P⁻ − K Uᵀ − (U − K S) Kᵀ        (= P⁻ − K Uᵀ − U Kᵀ + K S Kᵀ)
//! ```
//!
//! the Joseph form written for a gain that need not be optimal, as one
//! rank-2m correction of the lower triangle (which the prior's columns
//! fill), then mirrored onto the upper one: `P` stays exactly symmetric.
//! Every product runs over whole columns of Z (or N) rows, in vector
//! chunks. Everything fallible (the model, the factorisation) is done
//! before `P` is written, so every call is atomic.

use faer::{MatMut, MatRef};

use crate::backend::fixed::arrays::{self as common, check_size};
use crate::backend::fixed::kernels::{Init, axpy_upper, chunk_block, upper_fits};
use crate::backend::fixed::ldl::Ldl;
use crate::backend::fixed::matrix::{self, ArrayMatrix, view};
use crate::backend::simd::call::{PREDICT, STEP, UPDATE};
use crate::backend::simd::{Arithmetic, SimdLevel, SimdTask, run_at};
use crate::bounds::Bounds;
use crate::checkpoint::{self, EkfCheckpoint, MatrixData};
use crate::covariance::{CovarianceRepair, CovarianceUpdate};
use crate::diagnostics::{NisMonitor, StepReport};
use crate::ekf::report_with_repair;
use crate::error::{check_dim, check_finite};
use crate::estimator::ParameterEstimator;
use crate::joint_ekf::JointEkfConfig;
use crate::model::{
    MeasurementJacobian, MeasurementParamJacobian, ProcessJacobian, ProcessParamJacobian,
};
use crate::update::UpdateStats;
use crate::{KalmanError, NoiseAdaptation, Result, Scalar};

/// Buffers of one step (module docs for the names).
#[derive(Debug, Clone)]
struct Workspace<T, const N: usize, const P: usize, const Z: usize, const MM: usize> {
    /// `z⁻ = [x⁻; θ]`.
    z_prior: [T; Z],
    /// `z⁺`.
    z_post: [T; Z],
    /// `[F_x  F_θ]` as the model writes it; then the active columns of
    /// `F_θ` moved to `N..N + nf` (`Fa`).
    fa: ArrayMatrix<T, N, Z>,
    /// The active parameters of `F_θ` (first `nf`).
    act_f: [usize; P],
    nf: usize,
    /// The row of `P` each column of `Fa` multiplies: `0..N`, `N + act_f`.
    idx_f: [usize; Z],
    /// `Y = P[:, idx] Faᵀ`, then the prior's first N columns `P⁻[:, 0..N]`.
    y: ArrayMatrix<T, Z, N>,
    /// `P_xx⁻`.
    pxx: ArrayMatrix<T, N, N>,
    /// `[H_x  H_θ]`; then the active columns of `H_θ` moved to `N..N + nh`.
    h: ArrayMatrix<T, MM, Z>,
    /// The active parameters of `H_θ` (first `nh`).
    act_h: [usize; P],
    nh: usize,
    /// The row of `U` (column of `P⁻`) each column of the compacted `H`
    /// belongs to: `0..N`, `N + act_h`.
    idx_h: [usize; Z],
    /// Gathered whole columns: of `P` at `N + act_f` (prediction), of `P⁻`
    /// at `N + act_h` (update).
    pc: [[T; Z]; P],
    yhat: [T; MM],
    innovation: [T; MM],
    /// Used components (first `used`) and their innovations.
    active: [usize; MM],
    used: usize,
    d: [T; MM],
    /// `[K | U − K S]`, packed: columns `0..ma`, `ma..2 ma`.
    ka: [[[T; Z]; MM]; 2],
    /// `[U | K]`, packed likewise.
    ub: [[[T; Z]; MM]; 2],
    /// `H U` of the used components (upper triangle).
    hu: ArrayMatrix<T, MM, MM>,
    /// The innovation covariance the gain uses (`S`, or the gated `S'`).
    s: ArrayMatrix<T, MM, MM>,
    /// `S` as computed, before any gating.
    s0: ArrayMatrix<T, MM, MM>,
    /// `S = L D Lᵀ`.
    ldl: Ldl<T, MM>,
    s_full: ArrayMatrix<T, MM, MM>,
    /// Treat every parameter column as active (tests: the dense
    /// computation the scan must reproduce).
    dense: bool,
}

impl<T: Scalar, const N: usize, const P: usize, const Z: usize, const MM: usize>
    Workspace<T, N, P, Z, MM>
{
    fn new() -> Self {
        Self {
            z_prior: [T::zero(); Z],
            z_post: [T::zero(); Z],
            fa: matrix::zeros(),
            act_f: [0; P],
            nf: 0,
            idx_f: std::array::from_fn(|i| i),
            y: matrix::zeros(),
            pxx: matrix::zeros(),
            h: matrix::zeros(),
            act_h: [0; P],
            nh: 0,
            idx_h: std::array::from_fn(|i| i),
            pc: [[T::zero(); Z]; P],
            yhat: [T::zero(); MM],
            innovation: [T::nan(); MM],
            active: [0; MM],
            used: 0,
            d: [T::zero(); MM],
            ka: [[[T::zero(); Z]; MM]; 2],
            ub: [[[T::zero(); Z]; MM]; 2],
            hu: matrix::zeros(),
            s: matrix::zeros(),
            s0: matrix::zeros(),
            ldl: Ldl::new(),
            s_full: ArrayMatrix([[T::nan(); MM]; MM]),
            dense: false,
        }
    }
}

/// The joint EKF for `N` states and `P` **static** parameters (a random
/// walk with diagonal `Q_θ`) whose parameter Jacobians `∂f/∂θ`, `∂h/∂θ`
/// are sparse by columns; `Z = N + P` (spelled out: stable Rust cannot add
/// const generics) and `MM` measurement components.
///
/// It solves the equations of [`JointEkf`](crate::JointEkf) with constant
/// parameters (same model traits, same [`JointEkfConfig`], same errors,
/// diagnostics and [`EkfCheckpoint`]s, results equal to rounding) but
/// exploits two structures the general filter cannot see
/// (`docs/filters.md` has the equations):
///
/// - the augmented Jacobian is `[[F_x, F_θ], [0, I]]`: the prediction
///   rewrites only the first N rows and columns of the covariance and the
///   parameter diagonal;
/// - only a few columns of `F_θ` and `H_θ` are non-zero in a step (the
///   knots of a tabulated function near the operating point, a few scale
///   factors): the filter finds them by scanning the Jacobians the model
///   wrote, and its products run over those columns only. No extra trait:
///   a model writes its non-zero entries as usual (an all-dense Jacobian
///   is right too, just slower).
///
/// A step costs about `N Z (N + a) + 2 m Z²/2` multiply–adds (`a` active
/// parameter columns, `m` used measurements; the second term is the
/// Joseph-form covariance update, half of it with
/// [`CovarianceUpdate::Standard`]), against `Z³` for the dense fixed-size
/// [`SmallJointEkf`](super::SmallJointEkf). The step is compiled per
/// [`SimdLevel`] like the other fixed-size filters.
///
/// Options beyond the general joint filter's:
///
/// - [`set_frozen_params`](Self::set_frozen_params): the Schmidt–Kalman
///   "consider" update (zero gain rows; their covariances still evolve);
/// - [`with_innovation_gate`](Self::with_innovation_gate): a step whose
///   NIS exceeds the gate has its R scaled by NIS/gate and its parameters
///   held (the report says [`gated`](StepReport::gated));
/// - [`reset_state_covariance`](Self::reset_state_covariance): a new
///   `P_xx` with the state–parameter cross-covariance cleared, keeping θ
///   and `P_θθ` (a track-loss recovery);
/// - [`set_measurement_noise`](Self::set_measurement_noise): a new R
///   between steps, validated as the constructor's and allocation-free (an
///   R inflated while released parameters settle).
///
/// Not supported (a typed error at construction): noise adaptation
/// (adapting the augmented Q would make `Q_θ` dense), covariance repair (an
/// eigendecomposition of Z × Z per step defeats the purpose), a non-diagonal
/// `Q_θ`. Bounds on the parameters, the covariance form and the NIS window
/// are honoured as in the general filter.
///
/// **Size.** The filter holds its matrices: about
/// `Z (Z + P + 2 N + 5 MM) + 2 N²` scalars (at N = 20, P = 70, MM = 6:
/// 180 480 bytes with `f64`). Box it where it is built
/// (`Box::new(SmallStaticJointEkf::new(..)?)`), and mind the stack for
/// larger P: the value passes through it once.
///
/// ```
/// use kalman::small::SmallStaticJointEkf;
/// use kalman::{diag, Dims, JointEkfConfig, Measurement, MeasurementJacobian,
///              MeasurementParamJacobian, Process, ProcessJacobian, ProcessParamJacobian, Result};
/// use kalman::faer::MatMut;
///
/// /// x' = 0.9 x + θ_k with k = the input (a table of P = 4 offsets, one
/// /// used per step), y = x.
/// struct Table;
/// impl Process<f64> for Table {
///     fn dims(&self) -> Dims { Dims { states: 1, params: 4, inputs: 1 } }
///     fn predict(&self, x: &[f64], th: &[f64], u: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
///         o[0] = 0.9 * x[0] + th[u[0] as usize];
///         Ok(())
///     }
/// }
/// impl ProcessJacobian<f64> for Table {
///     fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
///         f[(0, 0)] = 0.9;
///         Ok(())
///     }
/// }
/// impl ProcessParamJacobian<f64> for Table {
///     fn df_dtheta(&self, _: &[f64], _: &[f64], u: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
///         g[(0, u[0] as usize)] = 1.0; // one non-zero column
///         Ok(())
///     }
/// }
/// impl Measurement<f64> for Table {
///     fn measurement_dim(&self) -> usize { 1 }
///     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
///         y[0] = x[0];
///         Ok(())
///     }
/// }
/// impl MeasurementJacobian<f64> for Table {
///     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
///         h[(0, 0)] = 1.0;
///         Ok(())
///     }
/// }
/// impl MeasurementParamJacobian<f64> for Table {
///     fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> { Ok(()) }
/// }
///
/// let config = JointEkfConfig::new(vec![0.0], diag(&[1.0]), diag(&[1e-4]), diag(&[1e-2]),
///                                  vec![0.0; 4], diag(&[1.0; 4]), diag(&[1e-8; 4]));
/// // N = 1 state, P = 4 parameters, Z = 5, MM = 1 measurement; boxed.
/// let mut f = Box::new(SmallStaticJointEkf::<f64, Table, 1, 4, 5, 1>::new(Table, config)?
///     .with_innovation_gate(25.0)?);
/// let truth = [0.5, -0.2, 0.1, 0.3];
/// let mut x = 0.0;
/// for k in 0..400 {
///     let u = [(k % 4) as f64];
///     x = 0.9 * x + truth[k % 4];
///     f.step(&u, 1.0, &[x])?;
/// }
/// assert_eq!(f.active_process_params(), &[3]); // the last step's column
/// for (est, want) in f.params().iter().zip(truth) {
///     assert!((est - want).abs() < 1e-3);
/// }
/// // A wild measurement is gated: bounded, and θ is held.
/// let before = f.params().to_vec();
/// let report = f.step(&[0.0], 1.0, &[1e6])?;
/// assert!(report.gated);
/// assert_eq!(f.params(), &before[..]);
/// // Told that a large innovation is information, the gated step teaches
/// // θ too, by a bounded amount.
/// f.set_gate_holds_parameters(false);
/// let report = f.step(&[0.0], 1.0, &[1e6])?;
/// assert!(report.gated);
/// assert_ne!(f.params(), &before[..]);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
#[derive(Debug)]
pub struct SmallStaticJointEkf<
    T: Scalar,
    M,
    const N: usize,
    const P: usize,
    const Z: usize,
    const MM: usize,
> {
    model: M,
    inputs: usize,
    covariance_update: CovarianceUpdate,
    bounds: Option<Bounds<T>>,
    gate: Option<f64>,
    gate_holds_parameters: bool,
    frozen: [bool; P],
    any_frozen: bool,
    all_frozen: bool,
    level: SimdLevel,
    /// `z = [x; θ]`.
    z: [T; Z],
    /// The augmented covariance, exactly symmetric.
    p: ArrayMatrix<T, Z, Z>,
    q_x: ArrayMatrix<T, N, N>,
    q_theta: [T; P],
    r: ArrayMatrix<T, MM, MM>,
    step: u64,
    monitor: Option<NisMonitor>,
    ws: Workspace<T, N, P, Z, MM>,
}

impl<T, M, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallStaticJointEkf<T, M, N, P, Z, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
{
    /// Builds the filter. The model must have `N` states, `P` parameters
    /// and `MM` measurement components, and `Z` must be `N + P`; the
    /// configuration is validated as by [`JointEkf::new`](crate::JointEkf::new)
    /// (sizes, square finite symmetric blocks, positive definite R), and
    /// besides: `q_theta` must be diagonal, `noise_adaptation` fixed and
    /// `covariance_repair` off (each a typed error naming the field).
    /// `p_theta0` may be a full (correlated) matrix. The covariance is
    /// taken from the upper triangles of `p_x0` and `p_theta0` (they are
    /// checked symmetric to 1e-9), so it is exactly symmetric. The step
    /// runs at [`SimdLevel::detect`].
    pub fn new(model: M, config: JointEkfConfig<T>) -> Result<Self> {
        if Z != N + P {
            return Err(KalmanError::InvalidConfig {
                field: "Z",
                message: format!("the augmented size Z = {Z} must be N + P = {}", N + P),
            });
        }
        let dims = model.dims();
        check_size("model states (fast filter size N)", N, dims.states)?;
        check_size("model parameters (fast filter size P)", P, dims.params)?;
        check_size(
            "model measurements (fast filter size MM)",
            MM,
            model.measurement_dim(),
        )?;
        config.check_blocks(N, P)?;
        let r = common::covariance::<T, MM>("r", config.r.as_ref(), true)?;
        for j in 0..P {
            for i in 0..P {
                let v = config.q_theta[(i, j)];
                if i != j && v != T::zero() {
                    return Err(KalmanError::InvalidConfig {
                        field: "q_theta",
                        message: format!(
                            "must be diagonal for this filter (independent random-walk steps \
                             of the parameters); entry ({i}, {j}) is {v}"
                        ),
                    });
                }
            }
        }
        if config.noise_adaptation != NoiseAdaptation::Fixed {
            return Err(KalmanError::InvalidConfig {
                field: "noise_adaptation",
                message: "this filter runs with fixed noise (adapting the augmented Q would \
                          make Q_theta dense)"
                    .into(),
            });
        }
        if config.covariance_repair != CovarianceRepair::Off {
            return Err(KalmanError::InvalidConfig {
                field: "covariance_repair",
                message: "this filter has no covariance repair (it keeps P exactly symmetric \
                          and uses the Joseph form)"
                    .into(),
            });
        }
        if let Some(b) = &config.bounds {
            check_dim("bounds", P, b.len())?;
        }
        let monitor = config.nis_window.map(NisMonitor::new).transpose()?;
        let mut z = [T::zero(); Z];
        z[..N].copy_from_slice(&config.x0);
        z[N..].copy_from_slice(&config.theta0);
        if let Some(b) = &config.bounds {
            b.clamp(&mut z[N..]);
        }
        let mut p = matrix::zeros::<T, Z, Z>();
        for j in 0..N {
            for i in 0..=j {
                let v = config.p_x0[(i, j)];
                p[j][i] = v;
                p[i][j] = v;
            }
        }
        for j in 0..P {
            for i in 0..=j {
                let v = config.p_theta0[(i, j)];
                p[N + j][N + i] = v;
                p[N + i][N + j] = v;
            }
        }
        Ok(Self {
            model,
            inputs: dims.inputs,
            covariance_update: config.covariance_update,
            bounds: config.bounds,
            gate: None,
            gate_holds_parameters: true,
            frozen: [false; P],
            any_frozen: false,
            all_frozen: false,
            level: SimdLevel::detect(),
            z,
            p,
            q_x: matrix::from_view(config.q_x.as_ref()),
            q_theta: std::array::from_fn(|i| config.q_theta[(i, i)]),
            r,
            step: 0,
            monitor,
            ws: Workspace::new(),
        })
    }

    /// Runs the step at `level` instead of the detected one (e.g. the
    /// baseline, to compare). Errors if the CPU does not support it.
    pub fn with_simd_level(mut self, level: SimdLevel) -> Result<Self> {
        crate::backend::simd::check_level(level)?;
        self.level = level;
        Ok(self)
    }

    /// Turns on the innovation gate: a step whose NIS (`dᵀ S⁻¹ d`, with the
    /// configured R) exceeds `gate` is updated with R scaled by NIS/gate and
    /// with every parameter frozen for that step (a Huber-like bounded
    /// correction of the state; the parameters are not taught by an
    /// outlier), and its report says [`gated`](StepReport::gated). The
    /// reported NIS, log-likelihood and innovation covariance are those of
    /// the configured R. A natural gate is a χ²(m) quantile (m = 6: 22.5
    /// at 99.9 %). `gate` must be positive and finite.
    ///
    /// The correction is bounded: with `c = NIS/gate`, the gated
    /// `S' = H P⁻ Hᵀ + c R` and `v = S'⁻¹ d`, the state moves by
    /// `Δz = P⁻ Hᵀ v`, so `|Δz_i| ≤ √(P⁻_ii · vᵀ H P⁻ Hᵀ v)` and
    /// `vᵀ H P⁻ Hᵀ v ≤ dᵀ S'⁻¹ d ≤ gate · λ_max(R⁻¹ S)`, whatever the size
    /// of the outlier.
    pub fn with_innovation_gate(mut self, gate: f64) -> Result<Self> {
        self.set_innovation_gate(Some(gate))?;
        Ok(self)
    }

    /// Time update: `x⁻ = f(x, θ, u, Δt)`, `θ⁻ = θ`, and the covariance of
    /// the module docs.
    pub fn predict(&mut self, u: &[T], dt: T) -> Result<()> {
        self.dispatch::<PREDICT>(u, dt, &[], None).map(|_| ())
    }

    /// Measurement update (non-finite components are missing).
    pub fn update(&mut self, y: &[T]) -> Result<StepReport<T>> {
        self.update_masked(y, None)
    }

    /// Measurement update using only the components where `mask` is true.
    pub fn update_masked(&mut self, y: &[T], mask: Option<&[bool]>) -> Result<StepReport<T>> {
        self.dispatch::<UPDATE>(&[], T::zero(), y, mask)
            .map(unwrap_report)
    }

    /// One predict-and-update step, atomic: on error nothing changes (but
    /// [`last_innovation`](Self::last_innovation), which shows the failed
    /// attempt's innovation, as on the general path).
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
        self.dispatch::<STEP>(u, dt, y, mask).map(unwrap_report)
    }

    fn dispatch<const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<Option<StepReport<T>>> {
        let level = self.level;
        let task = StaticJointTask::<'_, _, _, N, P, Z, MM, OP> {
            filter: self,
            u,
            dt,
            y,
            mask,
        };
        run_at(true, level, task)
    }

    #[inline(always)]
    fn run<K: Arithmetic, const OP: u8>(
        &mut self,
        u: &[T],
        dt: T,
        y: &[T],
        mask: Option<&[bool]>,
    ) -> Result<Option<StepReport<T>>> {
        match OP {
            PREDICT => {
                self.predict_prior::<K>(u, dt)?;
                commit_prior(&mut self.p, &self.ws.y, &self.q_theta);
                K::mirror_lower(&mut self.p);
                self.z = self.ws.z_prior;
                Ok(None)
            }
            UPDATE => {
                let ws = &mut self.ws;
                ws.z_prior = self.z;
                ws.y.copy_from_slice(&self.p[..N]);
                self.update_from_prior::<K>(y, mask, false).map(Some)
            }
            _ => {
                self.predict_prior::<K>(u, dt)?;
                self.update_from_prior::<K>(y, mask, true).map(Some)
            }
        }
    }

    /// `x⁻`, `Fa`, and the prior's first N columns into the workspace (`y`);
    /// nothing of the filter's estimate is written.
    #[inline(always)]
    fn predict_prior<K: Arithmetic>(&mut self, u: &[T], dt: T) -> Result<()> {
        check_dim("input u", self.inputs, u.len())?;
        check_finite("input u", u)?;
        if !dt.is_finite() {
            return Err(KalmanError::NonFinite {
                what: "dt",
                index: 0,
            });
        }
        let ws = &mut self.ws;
        let p = &self.p;
        if !self.model.writes_every_jacobian_entry() {
            matrix::fill_zero(&mut ws.fa);
        }
        let (x, theta) = self.z.split_at(N);
        {
            let (fx, ft) = ws.fa.as_flattened_mut().split_at_mut(N * N);
            self.model.predict_with_jacobians(
                x,
                theta,
                u,
                dt,
                &mut ws.z_prior[..N],
                MatMut::from_column_major_slice_mut(fx, N, N),
                MatMut::from_column_major_slice_mut(ft, N, P),
            )?;
        }
        if let Some(index) = matrix::first_bad(&ws.z_prior[..N]) {
            return Err(KalmanError::NonFinite {
                what: "process model output f(x)",
                index,
            });
        }
        // The general joint filter's name for a bad row of ∂f_z/∂z.
        if let Some(index) = matrix::first_bad_row(&ws.fa) {
            return Err(KalmanError::NonFinite {
                what: "process Jacobian df/dx",
                index,
            });
        }
        ws.z_prior[N..].copy_from_slice(theta);
        ws.prior_covariance::<K>(p, &self.q_x);
        Ok(())
    }

    /// The update from the prior in the workspace (`z⁻`, `y`, and the θθ
    /// block of `P` plus `Q_θ` if `from_prediction`); writes the filter
    /// only once nothing can fail.
    #[inline(always)]
    fn update_from_prior<K: Arithmetic>(
        &mut self,
        y: &[T],
        mask: Option<&[bool]>,
        from_prediction: bool,
    ) -> Result<StepReport<T>> {
        check_dim("measurement y", MM, y.len())?;
        if let Some(mk) = mask {
            check_dim("measurement mask", MM, mk.len())?;
        }
        let step = self.step + 1;
        let ws = &mut self.ws;
        {
            let (xp, tp) = ws.z_prior.split_at(N);
            self.model.measure(xp, tp, &mut ws.yhat)?;
            check_finite("measurement model output h(x)", &ws.yhat)?;
            matrix::fill_zero(&mut ws.h);
            let (hx, ht) = ws.h.as_flattened_mut().split_at_mut(MM * N);
            self.model
                .dh_dx(xp, tp, MatMut::from_column_major_slice_mut(hx, MM, N))?;
            self.model
                .dh_dtheta(xp, tp, MatMut::from_column_major_slice_mut(ht, MM, P))?;
        }
        if let Some(index) = matrix::first_bad_row(&ws.h) {
            return Err(KalmanError::NonFinite {
                what: "measurement Jacobian dh/dx",
                index,
            });
        }
        let mut used = 0;
        for i in 0..MM {
            let wanted = y[i].is_finite() && mask.is_none_or(|mk| mk[i]);
            let di = if wanted { y[i] - ws.yhat[i] } else { T::nan() };
            ws.innovation[i] = di;
            if di.is_finite() {
                ws.active[used] = i;
                ws.d[used] = di;
                used += 1;
            }
        }
        ws.used = used;
        // With every component used (the common case) the count is a
        // compile-time constant and the short loops over components unroll.
        let (stats, gated) = if used == MM {
            self.correct::<K>(MM, step, from_prediction)?
        } else {
            self.correct::<K>(used, step, from_prediction)?
        };
        // Everything is committed: the diagnostics.
        let ws = &mut self.ws;
        ws.s_full = ArrayMatrix([[T::nan(); MM]; MM]);
        for b in 0..used {
            for a in 0..used {
                ws.s_full[ws.active[b]][ws.active[a]] = ws.s0[b][a];
            }
        }
        self.step = step;
        let mut report = report_with_repair(step, stats, self.monitor.as_mut(), false);
        report.gated = gated;
        Ok(report)
    }

    /// The correction with `ma` used components (paper Eqs. 23–25 on the
    /// augmented state): `U`, `S`, the factor, the gate, the gain, and —
    /// once nothing can fail — the commit of `z⁺` and `P⁺`. Returns the
    /// statistics of the configured `S` and whether the step was gated.
    #[inline(always)]
    fn correct<K: Arithmetic>(
        &mut self,
        ma: usize,
        step: u64,
        from_prediction: bool,
    ) -> Result<(UpdateStats<T>, bool)> {
        let (p, ws, q_theta) = (&mut self.p, &mut self.ws, &self.q_theta);
        if ma == 0 {
            // No measurement: the posterior is the prior.
            if from_prediction {
                commit_prior(p, &ws.y, q_theta);
                K::mirror_lower(p);
            }
            self.z = ws.z_prior;
            let none = UpdateStats {
                dof: 0,
                nis: T::zero(),
                log_det_s: T::zero(),
            };
            return Ok((none, false));
        }
        ws.cross_covariance::<K>(ma, p, q_theta, from_prediction);
        ws.innovation_covariance::<K>(ma, &self.r)?;
        ws.ldl
            .factor(&ws.s, ma, &ws.active, "innovation covariance", step)?;
        let (nis, log_det_s) = ws.ldl.nis_and_log_det(ma, &ws.d);
        let gated = match self.gate {
            Some(limit) if nis > T::lit(limit) => {
                ws.gate_measurement_noise(ma, &self.r, nis / T::lit(limit));
                ws.ldl
                    .factor(&ws.s, ma, &ws.active, "innovation covariance", step)?;
                true
            }
            _ => false,
        };
        // Everything fallible is done.
        let hold_all = (gated && self.gate_holds_parameters) || self.all_frozen;
        let frozen = (!hold_all && self.any_frozen).then_some(&self.frozen);
        ws.gain_and_state::<K>(ma, hold_all, frozen, self.bounds.as_ref());
        let joseph =
            hold_all || self.any_frozen || self.covariance_update == CovarianceUpdate::Joseph;
        if from_prediction {
            commit_prior(p, &ws.y, q_theta);
        }
        ws.posterior_covariance::<K>(ma, joseph, hold_all, p);
        self.z = ws.z_post;
        let stats = UpdateStats {
            dof: ma,
            nis,
            log_det_s,
        };
        Ok((stats, gated))
    }
}

/// The phases of the correction, on the workspace (module docs for the
/// names).
impl<T: Scalar, const N: usize, const P: usize, const Z: usize, const MM: usize>
    Workspace<T, N, P, Z, MM>
{
    /// The prior's first N columns into `y` (paper Eq. 22 on the augmented
    /// state, `F = [[F_x, F_θ], [0, I]]`): `Y = P[:, idx] Faᵀ` over the
    /// active columns of `F_θ`, then `P_xx⁻ = Q_x + Fa Y[idx, :]`.
    #[inline(always)]
    fn prior_covariance<K: Arithmetic>(
        &mut self,
        p: &ArrayMatrix<T, Z, Z>,
        q_x: &ArrayMatrix<T, N, N>,
    ) {
        let nf = compact_active(&mut self.fa, N, &mut self.act_f, self.dense);
        self.nf = nf;
        for r in 0..nf {
            self.idx_f[N + r] = N + self.act_f[r];
        }
        let kn = N + nf;
        let one = T::one();
        // Y = P[:, idx] Faᵀ: column j accumulates the columns of P at idx
        // scaled by row j of Fa (the θ columns of P gathered first).
        let fa = &self.fa;
        tall_product::<K, T, Z>(
            &mut self.y[..],
            |_, _| (0, Z),
            N,
            Init::Zero,
            one,
            &p[..N],
            N,
            |k, j| fa[k][j],
        );
        if nf > 0 {
            for r in 0..nf {
                self.pc[r] = p[N + self.act_f[r]];
            }
            tall_product::<K, T, Z>(
                &mut self.y[..],
                |_, _| (0, Z),
                N,
                Init::InPlace,
                one,
                &self.pc[..nf],
                nf,
                |r, j| fa[N + r][j],
            );
        }
        // P_xx⁻ = Q_x + Fa Y[idx, :], symmetric: the upper triangle
        // mirrored where the size splits into vector chunks.
        let (y, idx) = (&self.y, &self.idx_f);
        if upper_fits::<K, N>() {
            axpy_upper::<K, T, N>(
                &mut self.pxx,
                Init::From(&q_x[..]),
                one,
                &fa[..],
                kn,
                |k, j| y[j][idx[k]],
            );
            K::mirror_upper(&mut self.pxx);
        } else {
            // The full product in row chunks of vectors (the remainder row
            // by row), as the tall products: `axpy_columns` holds whole
            // columns in registers, which at N = 18 (not a whole number of
            // vectors) allows two columns at a time and spent a seventh of
            // the step on shuffles. The same sums in the same order.
            tall_product::<K, T, N>(
                &mut self.pxx[..],
                |_, _| (0, N),
                N,
                Init::From(&q_x[..]),
                one,
                &fa[..],
                kn,
                |k, j| y[j][idx[k]],
            );
            K::symmetrize(&mut self.pxx);
        }
        for (yc, pc) in self.y.iter_mut().zip(self.pxx.iter()) {
            yc[..N].copy_from_slice(pc);
        }
    }

    /// `U = P⁻ Hᵀ = P⁻[:, 0..N] H_xᵀ + P⁻[:, N + B] H_θ[:, B]ᵀ` over whole
    /// columns, with the active columns of `H_θ` moved to `N..N + nh`
    /// first; the θ columns of `P⁻` are gathered (their first N rows are
    /// rows of `y`, the θθ diagonal gains `Q_θ` if `from_prediction`).
    #[inline(always)]
    fn cross_covariance<K: Arithmetic>(
        &mut self,
        ma: usize,
        p: &ArrayMatrix<T, Z, Z>,
        q_theta: &[T; P],
        from_prediction: bool,
    ) {
        let nh = compact_active(&mut self.h, N, &mut self.act_h, self.dense);
        self.nh = nh;
        for r in 0..nh {
            self.idx_h[N + r] = N + self.act_h[r];
        }
        for r in 0..nh {
            let t = self.act_h[r];
            let col = &mut self.pc[r];
            for (c, yc) in col[..N].iter_mut().zip(self.y.iter()) {
                *c = yc[N + t];
            }
            col[N..].copy_from_slice(&p[N + t][N..]);
            if from_prediction {
                col[N + t] += q_theta[t];
            }
        }
        let ubf = self.ub.as_flattened_mut();
        let (h, active) = (&self.h, &self.active);
        tall_product::<K, T, Z>(
            &mut ubf[..ma],
            |_, _| (0, Z),
            ma,
            Init::Zero,
            T::one(),
            &self.y[..],
            N,
            |j, a| h[j][active[a]],
        );
        if nh > 0 {
            tall_product::<K, T, Z>(
                &mut ubf[..ma],
                |_, _| (0, Z),
                ma,
                Init::InPlace,
                T::one(),
                &self.pc[..nh],
                nh,
                |r, a| h[N + r][active[a]],
            );
        }
    }

    /// `S = H U + R` on the used components: column b from MM-vector
    /// multiply–adds over the columns of H in four partial sums; the
    /// upper triangle kept and mirrored, so S is symmetric. `H U` is kept
    /// for the gate, and S as computed in `s0`. Errors if S is not finite.
    #[inline(always)]
    fn innovation_covariance<K: Arithmetic>(
        &mut self,
        ma: usize,
        r: &ArrayMatrix<T, MM, MM>,
    ) -> Result<()> {
        let ubf = self.ub.as_flattened();
        for b in 0..ma {
            let ub = &ubf[b];
            let mut part = [[T::zero(); MM]; 4];
            for k in 0..N + self.nh {
                let col = self.idx_h[k];
                let c = ub[col];
                // By column, not by position: a skipped zero column
                // leaves the others' sums as they are.
                let pp = &mut part[col % 4];
                for (pv, &hv) in pp.iter_mut().zip(&self.h[k]) {
                    *pv = K::madd(hv, c, *pv);
                }
            }
            let rb = &r[self.active[b]];
            for a in 0..=b {
                let i = self.active[a];
                let v = (part[0][i] + part[1][i]) + (part[2][i] + part[3][i]);
                self.hu[b][a] = v;
                let sv = rb[i] + v;
                self.s[b][a] = sv;
                self.s[a][b] = sv;
            }
        }
        let bad = (0..ma).find(|&i| (0..ma).any(|j| !self.s[j][i].is_finite()));
        if let Some(row) = bad {
            return Err(KalmanError::NonFinite {
                what: "innovation covariance",
                index: self.active[row],
            });
        }
        self.s0 = self.s;
        Ok(())
    }

    /// The gate: `S' = H U + c R` with `c = NIS / gate` (R inflated until
    /// the innovation is at the gate).
    #[inline(always)]
    fn gate_measurement_noise(&mut self, ma: usize, r: &ArrayMatrix<T, MM, MM>, c: T) {
        for b in 0..ma {
            let rb = &r[self.active[b]];
            for a in 0..=b {
                let sv = rb[self.active[a]] * c + self.hu[b][a];
                self.s[b][a] = sv;
                self.s[a][b] = sv;
            }
        }
    }

    /// `K = U S⁻¹`, its parameter rows zeroed where held (all with
    /// `hold_all`, else the `frozen` ones), and `z⁺ = z⁻ + K d` with the
    /// parameters clamped to `bounds`.
    #[inline(always)]
    fn gain_and_state<K: Arithmetic>(
        &mut self,
        ma: usize,
        hold_all: bool,
        frozen: Option<&[bool; P]>,
        bounds: Option<&Bounds<T>>,
    ) {
        let kaf = self.ka.as_flattened_mut();
        self.ldl.solve::<K, Z>(ma, self.ub.as_flattened(), kaf);
        if hold_all {
            for k in &mut kaf[..ma] {
                k[N..].fill(T::zero());
            }
        } else if let Some(frozen) = frozen {
            for (i, _) in frozen.iter().enumerate().filter(|(_, f)| **f) {
                for k in &mut kaf[..ma] {
                    k[N + i] = T::zero();
                }
            }
        }
        self.z_post = self.z_prior;
        for a in 0..ma {
            let da = self.d[a];
            for (x, &kv) in self.z_post.iter_mut().zip(&kaf[a]) {
                *x = K::madd(kv, da, *x);
            }
        }
        if let Some(b) = bounds {
            b.clamp(&mut self.z_post[N..]);
        }
    }

    /// `P⁺ = P⁻ − [K | U − K S] [U | K]ᵀ` (Joseph) or `P⁻ − K Uᵀ`
    /// (standard) in place of `p`, which holds the prior.
    #[inline(always)]
    fn posterior_covariance<K: Arithmetic>(
        &mut self,
        ma: usize,
        joseph: bool,
        hold_all: bool,
        p: &mut ArrayMatrix<T, Z, Z>,
    ) {
        let kaf = self.ka.as_flattened_mut();
        let ubf = self.ub.as_flattened_mut();
        let kn = if joseph {
            for b in 0..ma {
                let mut w = ubf[b];
                for a in 0..ma {
                    let c = -self.s[b][a];
                    for (x, &kv) in w.iter_mut().zip(&kaf[a]) {
                        *x = K::madd(kv, c, *x);
                    }
                }
                kaf[ma + b] = w;
                ubf[ma + b] = kaf[b];
            }
            2 * ma
        } else {
            ma
        };
        // The lower triangle: the rows from each block's first column on
        // (the few above the diagonal in a block are overwritten by the
        // mirror). With every parameter held, the rows N.. of K are zero
        // and the θθ block does not change: only the first N columns.
        let columns = if hold_all { N } else { Z };
        let (a, bcols) = (&kaf[..kn], &ubf[..kn]);
        tall_product::<K, T, Z>(
            &mut p[..],
            |j0, _| (j0, Z),
            columns,
            Init::InPlace,
            -T::one(),
            a,
            kn,
            |k, j| bcols[k][j],
        );
        K::mirror_lower(p);
    }
}

/// Writes the prior's first N columns (`y`) and the θθ diagonal plus `Q_θ`
/// into `P` (its lower triangle is then the prior's; mirror afterwards).
#[inline(always)]
fn commit_prior<T: Scalar, const N: usize, const P: usize, const Z: usize>(
    p: &mut ArrayMatrix<T, Z, Z>,
    y: &ArrayMatrix<T, Z, N>,
    q_theta: &[T; P],
) {
    p[..N].copy_from_slice(&y[..]);
    for t in 0..P {
        p[N + t][N + t] += q_theta[t];
    }
}

/// Moves the columns `start..` of `a` that hold a non-zero entry (every
/// column if `all`) to `start..start + n` (in order) and lists them
/// (relative to `start`) in `active[..n]`; returns `n`. The columns past
/// `start + n` are left as they are.
#[inline(always)]
fn compact_active<T: Scalar, const R: usize, const C: usize, const L: usize>(
    a: &mut ArrayMatrix<T, R, C>,
    start: usize,
    active: &mut [usize; L],
    all: bool,
) -> usize {
    let mut n = 0;
    for c in start..C {
        let mut nonzero = all;
        for &v in a[c].iter() {
            nonzero |= v != T::zero();
        }
        if nonzero {
            if start + n != c {
                a[start + n] = a[c];
            }
            active[n] = c - start;
            n += 1;
        }
    }
    n
}

/// `out[j][r] = init + α Σ_{k < kn} a[k][r] · coef(k, j)` for the columns
/// `j < cn` and, in each block of `bl` columns starting at `j0`, the rows
/// `lo ≤ r < hi` with `(lo, hi) = rows(j0, bl)` (a row chunk may run past
/// `hi`, never past `R`): the blocked products of `kernels` for tall
/// columns, in blocks of 4, 2, 1 columns and row chunks of two vectors,
/// one vector and one row.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn tall_product<K: Arithmetic, T: Scalar, const R: usize>(
    out: &mut [[T; R]],
    rows: impl Fn(usize, usize) -> (usize, usize),
    cn: usize,
    init: Init<'_, T, R>,
    alpha: T,
    a: &[[T; R]],
    kn: usize,
    coef: impl Fn(usize, usize) -> T,
) {
    match K::LANES {
        8 => tall_blocks::<K, T, R, 16, 8>(out, &rows, cn, init, alpha, a, kn, &coef),
        4 => tall_blocks::<K, T, R, 8, 4>(out, &rows, cn, init, alpha, a, kn, &coef),
        _ => tall_blocks::<K, T, R, 4, 2>(out, &rows, cn, init, alpha, a, kn, &coef),
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn tall_blocks<K: Arithmetic, T: Scalar, const R: usize, const CH: usize, const CH1: usize>(
    out: &mut [[T; R]],
    rows: &impl Fn(usize, usize) -> (usize, usize),
    cn: usize,
    init: Init<'_, T, R>,
    alpha: T,
    a: &[[T; R]],
    kn: usize,
    coef: &impl Fn(usize, usize) -> T,
) {
    let mut j0 = 0;
    while j0 + 6 <= cn {
        let (lo, hi) = rows(j0, 6);
        tall_rows::<K, T, R, CH, CH1, 6>(out, lo, hi, j0, init, alpha, a, kn, coef);
        j0 += 6;
    }
    while j0 + 4 <= cn {
        let (lo, hi) = rows(j0, 4);
        tall_rows::<K, T, R, CH, CH1, 4>(out, lo, hi, j0, init, alpha, a, kn, coef);
        j0 += 4;
    }
    while j0 + 2 <= cn {
        let (lo, hi) = rows(j0, 2);
        tall_rows::<K, T, R, CH, CH1, 2>(out, lo, hi, j0, init, alpha, a, kn, coef);
        j0 += 2;
    }
    while j0 < cn {
        let (lo, hi) = rows(j0, 1);
        tall_rows::<K, T, R, CH, CH1, 1>(out, lo, hi, j0, init, alpha, a, kn, coef);
        j0 += 1;
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn tall_rows<
    K: Arithmetic,
    T: Scalar,
    const R: usize,
    const CH: usize,
    const CH1: usize,
    const BL: usize,
>(
    out: &mut [[T; R]],
    lo: usize,
    hi: usize,
    j0: usize,
    init: Init<'_, T, R>,
    alpha: T,
    a: &[[T; R]],
    kn: usize,
    coef: &impl Fn(usize, usize) -> T,
) {
    let mut r0 = lo;
    while r0 < hi {
        if r0 + CH <= R {
            chunk_block::<K, T, R, CH, BL>(out, r0, j0, init, alpha, a, kn, coef);
            r0 += CH;
        } else if r0 + CH1 <= R {
            chunk_block::<K, T, R, CH1, BL>(out, r0, j0, init, alpha, a, kn, coef);
            r0 += CH1;
        } else {
            chunk_block::<K, T, R, 1, BL>(out, r0, j0, init, alpha, a, kn, coef);
            r0 += 1;
        }
    }
}

fn unwrap_report<T: Scalar>(r: Option<StepReport<T>>) -> StepReport<T> {
    // `run` returns a report for every operation but `Predict`.
    r.unwrap_or(StepReport {
        step: 0,
        dof: 0,
        nis: T::zero(),
        log_likelihood: T::zero(),
        nis_window: None,
        covariance_repaired: false,
        gated: false,
    })
}

/// One call of the filter, compiled per SIMD level.
struct StaticJointTask<
    'a,
    T: Scalar,
    M,
    const N: usize,
    const P: usize,
    const Z: usize,
    const MM: usize,
    const OP: u8,
> {
    filter: &'a mut SmallStaticJointEkf<T, M, N, P, Z, MM>,
    u: &'a [T],
    dt: T,
    y: &'a [T],
    mask: Option<&'a [bool]>,
}

impl<T, M, const N: usize, const P: usize, const Z: usize, const MM: usize, const OP: u8> SimdTask
    for StaticJointTask<'_, T, M, N, P, Z, MM, OP>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
{
    type Output = Result<Option<StepReport<T>>>;
    #[inline(always)]
    fn run<K: Arithmetic>(self) -> Self::Output {
        self.filter.run::<K, OP>(self.u, self.dt, self.y, self.mask)
    }
}

impl<T: Scalar, M, const N: usize, const P: usize, const Z: usize, const MM: usize>
    SmallStaticJointEkf<T, M, N, P, Z, MM>
{
    /// Freezes parameters (one entry each; `true` = hold): a frozen
    /// parameter's gain row is zero, so it is not corrected, while its
    /// variance and its covariances with the states and the other
    /// parameters still evolve through the prediction and the Joseph-form
    /// update (the Schmidt–Kalman "consider" update), as
    /// [`JointEkf::set_frozen_params`](crate::JointEkf::set_frozen_params).
    /// The setting stays until changed.
    pub fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        check_dim("frozen parameters", P, frozen.len())?;
        self.frozen.copy_from_slice(frozen);
        self.any_frozen = frozen.iter().any(|&b| b);
        self.all_frozen = P > 0 && frozen.iter().all(|&b| b);
        Ok(())
    }

    /// Which parameters are frozen.
    pub fn frozen_params(&self) -> &[bool] {
        &self.frozen
    }

    /// Sets or clears the innovation gate (see
    /// [`with_innovation_gate`](Self::with_innovation_gate)); a gate must
    /// be positive and finite.
    pub fn set_innovation_gate(&mut self, gate: Option<f64>) -> Result<()> {
        if let Some(g) = gate
            && !(g.is_finite() && g > 0.0)
        {
            return Err(KalmanError::InvalidConfig {
                field: "innovation_gate",
                message: format!("must be positive and finite, got {g}"),
            });
        }
        self.gate = gate;
        Ok(())
    }

    /// The innovation gate, if one is set.
    pub fn innovation_gate(&self) -> Option<f64> {
        self.gate
    }

    /// Whether a gated step holds the parameters (the default, `true`) or
    /// updates them too, with the same R scaled by NIS/gate. Holding is
    /// right for outliers (a sensor glitch must not teach θ); updating is
    /// right where a large innovation is information about θ that the
    /// model does not have yet (a region of a parameterised function
    /// visited for the first time), and the correction stays bounded as
    /// [`with_innovation_gate`](Self::with_innovation_gate) shows, for the
    /// parameters as for the state.
    ///
    /// The type's example shows both.
    pub fn set_gate_holds_parameters(&mut self, holds: bool) {
        self.gate_holds_parameters = holds;
    }

    /// Replaces the state covariance: `P_xx = p_x`, `P_xθ = 0`; the
    /// estimates `x`, `θ` and `P_θθ` are kept. A recovery primitive: after
    /// a loss of track the state is re-initialised with a wide covariance,
    /// and the cross-covariance, which would let the re-acquisition drag
    /// the parameters, starts again from zero.
    ///
    /// `p_x` must be N × N, finite, symmetric (to 1e-9 relative; the upper
    /// triangle is used, so P stays exactly symmetric) with a positive
    /// diagonal; otherwise a typed error and nothing changes.
    pub fn reset_state_covariance(&mut self, p_x: MatRef<'_, T>) -> Result<()> {
        check_dim("p_x rows", N, p_x.nrows())?;
        check_dim("p_x columns", N, p_x.ncols())?;
        let invalid = |message: String| KalmanError::InvalidConfig {
            field: "p_x",
            message,
        };
        if !crate::linalg::all_finite(p_x) {
            return Err(invalid("has a non-finite entry".into()));
        }
        if !crate::linalg::is_symmetric(p_x) {
            return Err(invalid("is not symmetric".into()));
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if let Some(i) = (0..N).find(|&i| !(p_x[(i, i)] > T::zero())) {
            return Err(invalid(format!(
                "diagonal entry {i} is {}: variances must be positive",
                p_x[(i, i)]
            )));
        }
        for j in 0..N {
            for i in 0..=j {
                let v = p_x[(i, j)];
                self.p[j][i] = v;
                self.p[i][j] = v;
            }
        }
        for j in N..Z {
            for i in 0..N {
                self.p[j][i] = T::zero();
                self.p[i][j] = T::zero();
            }
        }
        Ok(())
    }

    /// Replaces the measurement noise R for the following steps; the
    /// estimate, the covariance, the gate, the frozen set, the NIS window
    /// and the step count are kept. For an R that changes between steps
    /// (inflated while freshly released parameters settle, or from a
    /// sensor's own quality figure) without rebuilding the filter.
    ///
    /// `r` is validated as the constructor validates `config.r` (the same
    /// code: the same rules, tolerances and errors, naming the field
    /// `"r"`): MM × MM (`DimensionMismatch`), finite, symmetric to 1e-9
    /// relative, positive definite (`InvalidConfig`). On error nothing
    /// changes. As with the constructor's R, the update reads the upper
    /// triangle. It allocates nothing (positive definiteness is tested by
    /// an LDLᵀ factorisation on stack arrays), so it can be called every
    /// step. The gate compares the NIS of the new R.
    ///
    /// To scale R, keep the configured R and set a scaled copy each step
    /// (scaling the current R again and again would compound):
    ///
    /// ```
    /// # use kalman::small::SmallStaticJointEkf;
    /// # use kalman::{diag, Dims, JointEkfConfig, KalmanError, Measurement, MeasurementJacobian,
    /// #              MeasurementParamJacobian, Process, ProcessJacobian, ProcessParamJacobian,
    /// #              Result};
    /// # use kalman::faer::{Mat, MatMut};
    /// # /// x' = 0.9 x + θ₀, y = [x, x + θ₁].
    /// # struct Offsets;
    /// # impl Process<f64> for Offsets {
    /// #     fn dims(&self) -> Dims { Dims { states: 1, params: 2, inputs: 0 } }
    /// #     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
    /// #         o[0] = 0.9 * x[0] + th[0];
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl ProcessJacobian<f64> for Offsets {
    /// #     fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
    /// #         f[(0, 0)] = 0.9;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl ProcessParamJacobian<f64> for Offsets {
    /// #     fn df_dtheta(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
    /// #         g[(0, 0)] = 1.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl Measurement<f64> for Offsets {
    /// #     fn measurement_dim(&self) -> usize { 2 }
    /// #     fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> Result<()> {
    /// #         y[0] = x[0];
    /// #         y[1] = x[0] + th[1];
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl MeasurementJacobian<f64> for Offsets {
    /// #     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
    /// #         h[(0, 0)] = 1.0;
    /// #         h[(1, 0)] = 1.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl MeasurementParamJacobian<f64> for Offsets {
    /// #     fn dh_dtheta(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
    /// #         h[(1, 1)] = 1.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// let r0 = Mat::from_fn(2, 2, |i, j| [[1e-4, 2e-5], [2e-5, 4e-4]][i][j]);
    /// let config = JointEkfConfig::new(vec![0.0], diag(&[1.0]), diag(&[1e-6]), r0.clone(),
    ///                                  vec![0.0; 2], diag(&[1.0; 2]), diag(&[1e-10; 2]));
    /// // N = 1 state, P = 2 parameters, Z = 3, MM = 2 measurements.
    /// let mut f = SmallStaticJointEkf::<f64, Offsets, 1, 2, 3, 2>::new(Offsets, config)?;
    /// let (dt, truth) = (0.01, [0.05, -0.3]);
    /// let mut x = 0.0;
    /// // The scaled copy lives outside the loop: nothing is allocated per step.
    /// let mut r = r0.clone();
    /// for k in 0..300 {
    ///     // R times a factor that decays from 300 to 1 over the first second.
    ///     let t = k as f64 * dt;
    ///     let factor = 1.0 + 299.0 * (1.0 - t).max(0.0);
    ///     for j in 0..2 {
    ///         for i in 0..2 {
    ///             r[(i, j)] = factor * r0[(i, j)];
    ///         }
    ///     }
    ///     f.set_measurement_noise(r.as_ref())?;
    ///     x = 0.9 * x + truth[0];
    ///     f.step(&[], dt, &[x, x + truth[1]])?;
    /// }
    /// assert_eq!(f.measurement_noise(), r0.as_ref()); // the factor is back to 1
    /// assert!((f.params()[1] - truth[1]).abs() < 1e-2);
    ///
    /// // A matrix that is not a covariance is refused, naming the field, and
    /// // the filter keeps its R.
    /// let indefinite = Mat::from_fn(2, 2, |i, j| if i == j { 1e-4 } else { 2e-4 });
    /// assert!(matches!(
    ///     f.set_measurement_noise(indefinite.as_ref()),
    ///     Err(KalmanError::InvalidConfig { field: "r", .. })
    /// ));
    /// assert_eq!(f.measurement_noise(), r0.as_ref());
    /// # Ok::<(), KalmanError>(())
    /// ```
    pub fn set_measurement_noise(&mut self, r: MatRef<'_, T>) -> Result<()> {
        self.r = common::covariance::<T, MM>("r", r, true)?;
        Ok(())
    }

    /// Replaces the state process noise `Q_x` (N × N, finite, symmetric,
    /// no negative diagonal entry: the checks of the configuration's
    /// `q_x`), e.g. when a model's noise depends on a quantity that changes
    /// during a run (a correlation length in metres is a correlation time
    /// that changes with the running speed).
    ///
    /// # Errors
    /// [`KalmanError::DimensionMismatch`] for a wrong size,
    /// [`KalmanError::InvalidConfig`] naming `q_x` for a matrix that fails
    /// the checks; the filter then keeps its `Q_x`.
    /// See [`Self::replace_model`] for an example.
    pub fn set_state_process_noise(&mut self, q_x: MatRef<'_, T>) -> Result<()> {
        self.q_x = common::covariance::<T, N>("q_x", q_x, false)?;
        Ok(())
    }

    /// Replaces the model, keeping the estimate, its covariance, the noise
    /// and the diagnostics, and returns the previous model: for a model
    /// whose coefficients change between steps by more than a parameter
    /// can follow (a vehicle model at a new running speed). The fixed-size
    /// filter caches nothing of the model, so the next step uses the new
    /// one throughout.
    ///
    /// # Errors
    /// [`KalmanError::InvalidConfig`] naming `model` if the new model's
    /// numbers of states, parameters, inputs or measurements differ; the
    /// filter then keeps its model.
    ///
    /// # Example
    /// A gain that changes in the middle of a run: the filter that is told
    /// follows it, the one that is not keeps a biased offset.
    /// ```
    /// use kalman::small::SmallStaticJointEkf;
    /// # use kalman::{diag, Dims, JointEkfConfig, Measurement, MeasurementJacobian,
    /// #              MeasurementParamJacobian, Process, ProcessJacobian, ProcessParamJacobian,
    /// #              Result};
    /// # use kalman::faer::MatMut;
    /// # /// x' = g x + θ, y = x.
    /// # struct Gain(f64);
    /// # impl Process<f64> for Gain {
    /// #     fn dims(&self) -> Dims { Dims { states: 1, params: 1, inputs: 0 } }
    /// #     fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
    /// #         o[0] = self.0 * x[0] + th[0];
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl ProcessJacobian<f64> for Gain {
    /// #     fn df_dx(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut f: MatMut<'_, f64>) -> Result<()> {
    /// #         f[(0, 0)] = self.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl ProcessParamJacobian<f64> for Gain {
    /// #     fn df_dtheta(&self, _: &[f64], _: &[f64], _: &[f64], _: f64, mut g: MatMut<'_, f64>) -> Result<()> {
    /// #         g[(0, 0)] = 1.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl Measurement<f64> for Gain {
    /// #     fn measurement_dim(&self) -> usize { 1 }
    /// #     fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
    /// #         y[0] = x[0];
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl MeasurementJacobian<f64> for Gain {
    /// #     fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
    /// #         h[(0, 0)] = 1.0;
    /// #         Ok(())
    /// #     }
    /// # }
    /// # impl MeasurementParamJacobian<f64> for Gain {
    /// #     fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> { Ok(()) }
    /// # }
    /// let config = || JointEkfConfig::new(vec![0.0], diag(&[1.0]), diag(&[1e-6]), diag(&[1e-4]),
    ///                                     vec![0.0], diag(&[1.0]), diag(&[0.0]));
    /// type Filter = SmallStaticJointEkf<f64, Gain, 1, 1, 2, 1>;
    /// let (mut told, mut untold) = (Filter::new(Gain(0.9), config())?, Filter::new(Gain(0.9), config())?);
    /// let (theta, mut x) = (0.1, 0.0);
    /// for k in 0..400 {
    ///     let g = if k < 200 { 0.9 } else { 0.8 };
    ///     if k == 200 {
    ///         let old = told.replace_model(Gain(g))?;
    ///         assert_eq!(old.0, 0.9);
    ///         told.set_state_process_noise(diag(&[2e-6]).as_ref())?;
    ///     }
    ///     x = g * x + theta;
    ///     told.step(&[], 1.0, &[x])?;
    ///     untold.step(&[], 1.0, &[x])?;
    /// }
    /// assert!((told.params()[0] - theta).abs() < 1e-3);
    /// // The other drifts towards what its model makes of x = θ/(1 − 0.8): θ = 0.05.
    /// assert!((untold.params()[0] - theta).abs() > 0.02);
    /// assert_eq!(told.state_process_noise()[(0, 0)], 2e-6);
    /// # Ok::<(), kalman::KalmanError>(())
    /// ```
    pub fn replace_model(&mut self, model: M) -> Result<M>
    where
        M: crate::Process<T> + crate::Measurement<T>,
    {
        let dims = model.dims();
        let now = self.model.dims();
        if dims.states != now.states
            || dims.params != now.params
            || dims.inputs != now.inputs
            || model.measurement_dim() != self.model.measurement_dim()
        {
            return Err(KalmanError::InvalidConfig {
                field: "model",
                message: format!(
                    "the new model has {} states, {} parameters, {} inputs and {} measurements; \
                     the filter's has {}, {}, {} and {}",
                    dims.states,
                    dims.params,
                    dims.inputs,
                    model.measurement_dim(),
                    now.states,
                    now.params,
                    now.inputs,
                    self.model.measurement_dim()
                ),
            });
        }
        Ok(std::mem::replace(&mut self.model, model))
    }

    /// The state estimate (the first N components of z).
    pub fn state(&self) -> &[T] {
        &self.z[..N]
    }

    /// The parameter estimate (the last P components of z).
    pub fn params(&self) -> &[T] {
        &self.z[N..]
    }

    /// The state covariance block `P_xx`.
    pub fn state_covariance(&self) -> MatRef<'_, T> {
        view(&self.p).submatrix(0, 0, N, N)
    }

    /// The parameter covariance block `P_θθ`.
    pub fn param_covariance(&self) -> MatRef<'_, T> {
        view(&self.p).submatrix(N, N, P, P)
    }

    /// The whole augmented covariance (Z × Z, exactly symmetric), with the
    /// state–parameter cross terms.
    pub fn augmented_covariance(&self) -> MatRef<'_, T> {
        view(&self.p)
    }

    /// The state process noise `Q_x`.
    pub fn state_process_noise(&self) -> MatRef<'_, T> {
        view(&self.q_x)
    }

    /// The diagonal of the parameter process noise `Q_θ`.
    pub fn param_process_noise(&self) -> &[T] {
        &self.q_theta
    }

    /// The measurement noise R.
    pub fn measurement_noise(&self) -> MatRef<'_, T> {
        view(&self.r)
    }

    /// The innovation of the last step (NaN where missing). After a step
    /// that failed, the innovation of that attempt (as on the general
    /// path).
    pub fn last_innovation(&self) -> &[T] {
        &self.ws.innovation
    }

    /// The innovation covariance of the last successful update, with the
    /// configured R (also when the step was gated); NaN in the rows and
    /// columns of missing components.
    pub fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        view(&self.ws.s_full)
    }

    /// The parameters whose column of `∂f/∂θ` was non-zero in the last
    /// prediction (in increasing order).
    pub fn active_process_params(&self) -> &[usize] {
        &self.ws.act_f[..self.ws.nf]
    }

    /// The parameters whose column of `∂h/∂θ` was non-zero in the last
    /// update with measurements (in increasing order).
    pub fn active_measurement_params(&self) -> &[usize] {
        &self.ws.act_h[..self.ws.nh]
    }

    /// Number of completed steps (measurement updates).
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The instruction-set level the step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.level
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The complete filter state, interchangeable with
    /// [`JointEkf::checkpoint`](crate::JointEkf::checkpoint) (and
    /// [`SmallJointEkf`](super::SmallJointEkf)'s) for constant parameters:
    /// `x` is `z = [x; θ]`, `p` the augmented covariance, `theta` empty and
    /// `q` the augmented `blkdiag(Q_x, diag Q_θ)`.
    pub fn checkpoint(&self) -> EkfCheckpoint<T> {
        let mut q = vec![T::zero(); Z * Z];
        for j in 0..N {
            q[j * Z..j * Z + N].copy_from_slice(&self.q_x[j]);
        }
        for t in 0..P {
            q[(N + t) * Z + N + t] = self.q_theta[t];
        }
        EkfCheckpoint {
            step: self.step,
            x: self.z.to_vec(),
            p: common::data(&self.p),
            theta: Vec::new(),
            q: MatrixData {
                nrows: Z,
                ncols: Z,
                data: q,
            },
            r: common::data(&self.r),
            nis_window: self.monitor.clone(),
        }
    }

    /// Restores a checkpoint of a joint filter of the same dimensions and
    /// configuration (this one, [`JointEkf`](crate::JointEkf) or
    /// [`SmallJointEkf`](super::SmallJointEkf) with constant parameters).
    /// Its `q` must have this filter's structure (`Q_θ` diagonal, no
    /// cross terms: a checkpoint of an adaptive-Q filter is refused), and
    /// the upper triangle of its `p` is used. On error nothing changes.
    pub fn restore(&mut self, c: &EkfCheckpoint<T>) -> Result<()> {
        let z = common::vector::<T, Z>("checkpoint.x", &c.x)?;
        check_matrix_data("checkpoint.p", &c.p, Z, Z)?;
        check_dim("checkpoint.theta", 0, c.theta.len())?;
        check_matrix_data("checkpoint.q", &c.q, Z, Z)?;
        let qd = &c.q.data;
        for j in 0..Z {
            for i in 0..Z {
                let v = qd[j * Z + i];
                let allowed = (i < N && j < N) || i == j;
                if !allowed && v != T::zero() {
                    return Err(KalmanError::InvalidConfig {
                        field: "checkpoint.q",
                        message: format!(
                            "entry ({i}, {j}) is {v}: this filter needs Q = blkdiag(Q_x, \
                             diagonal Q_theta)"
                        ),
                    });
                }
            }
        }
        let r = common::from_data::<T, MM, MM>("checkpoint.r", &c.r)?;
        let mut monitor = self.monitor.clone();
        checkpoint::restore_monitor(&mut monitor, &c.nis_window)?;
        self.z = z;
        let pd = &c.p.data;
        for j in 0..Z {
            for i in 0..=j {
                let v = pd[j * Z + i];
                self.p[j][i] = v;
                self.p[i][j] = v;
            }
        }
        for j in 0..N {
            self.q_x[j].copy_from_slice(&qd[j * Z..j * Z + N]);
        }
        for t in 0..P {
            self.q_theta[t] = qd[(N + t) * Z + N + t];
        }
        self.r = r;
        self.monitor = monitor;
        self.step = c.step;
        Ok(())
    }
}

/// Checks the shape and finiteness of checkpoint data.
fn check_matrix_data<T: Scalar>(
    what: &'static str,
    m: &MatrixData<T>,
    nrows: usize,
    ncols: usize,
) -> Result<()> {
    check_dim(what, nrows, m.nrows)?;
    check_dim(what, ncols, m.ncols)?;
    check_dim(what, nrows * ncols, m.data.len())?;
    check_finite(what, &m.data)
}

impl<T, M, const N: usize, const P: usize, const Z: usize, const MM: usize> ParameterEstimator<T>
    for SmallStaticJointEkf<T, M, N, P, Z, MM>
where
    T: Scalar,
    M: ProcessJacobian<T>
        + ProcessParamJacobian<T>
        + MeasurementJacobian<T>
        + MeasurementParamJacobian<T>,
{
    fn step(&mut self, u: &[T], dt: T, y: &[T]) -> Result<StepReport<T>> {
        SmallStaticJointEkf::step(self, u, dt, y)
    }
    fn state(&self) -> &[T] {
        SmallStaticJointEkf::state(self)
    }
    fn state_covariance(&self) -> MatRef<'_, T> {
        SmallStaticJointEkf::state_covariance(self)
    }
    fn params(&self) -> &[T] {
        SmallStaticJointEkf::params(self)
    }
    fn param_covariance(&self) -> MatRef<'_, T> {
        SmallStaticJointEkf::param_covariance(self)
    }
    fn set_frozen_params(&mut self, frozen: &[bool]) -> Result<()> {
        SmallStaticJointEkf::set_frozen_params(self, frozen)
    }
    fn last_innovation(&self) -> &[T] {
        SmallStaticJointEkf::last_innovation(self)
    }
    fn last_innovation_covariance(&self) -> MatRef<'_, T> {
        SmallStaticJointEkf::last_innovation_covariance(self)
    }
}

#[cfg(test)]
mod tests {
    use faer::MatMut;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::{Dims, Measurement, Process, diag};

    const N: usize = 5;
    const P: usize = 9;
    const MM: usize = 3;

    /// `x' = A x + B(u) θ`, `y = H x + C(u) θ`: the input `u` picks one of
    /// eight random column patterns of `B` and `C` (none, some, all).
    #[derive(Clone)]
    struct Patterns {
        a: [[f64; N]; N],
        b: Vec<[[f64; N]; P]>,
        c: Vec<[[f64; MM]; P]>,
        h: [[f64; MM]; N],
    }

    impl Patterns {
        fn new(seed: u64) -> Self {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let a = std::array::from_fn(|j| {
                std::array::from_fn(|i| {
                    f64::from(u8::from(i == j)) * 0.7 + rng.random_range(-0.1..0.1)
                })
            });
            let h = std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)));
            let mut b = Vec::new();
            let mut c = Vec::new();
            for pattern in 0..8 {
                let on: Vec<bool> = (0..P)
                    .map(|_| pattern == 7 || (pattern > 0 && rng.random_range(0.0..1.0) < 0.3))
                    .collect();
                b.push(std::array::from_fn(|t| {
                    std::array::from_fn(|_| {
                        if on[t] {
                            rng.random_range(-0.2..0.2)
                        } else {
                            0.0
                        }
                    })
                }));
                c.push(std::array::from_fn(|t| {
                    std::array::from_fn(|_| {
                        if on[(t + pattern) % P] {
                            rng.random_range(-0.5..0.5)
                        } else {
                            0.0
                        }
                    })
                }));
            }
            Self { a, b, c, h }
        }
    }

    impl Process<f64> for Patterns {
        fn dims(&self) -> Dims {
            Dims {
                states: N,
                params: P,
                inputs: 1,
            }
        }
        fn predict(&self, x: &[f64], th: &[f64], u: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
            let b = &self.b[u[0] as usize];
            for i in 0..N {
                o[i] = (0..N).map(|j| self.a[j][i] * x[j]).sum::<f64>()
                    + (0..P).map(|t| b[t][i] * th[t]).sum::<f64>()
                    + 0.1 * x[i].sin();
            }
            Ok(())
        }
    }
    impl ProcessJacobian<f64> for Patterns {
        fn df_dx(
            &self,
            x: &[f64],
            _: &[f64],
            _: &[f64],
            _: f64,
            mut f: MatMut<'_, f64>,
        ) -> Result<()> {
            for j in 0..N {
                for i in 0..N {
                    f[(i, j)] = self.a[j][i];
                }
                f[(j, j)] += 0.1 * x[j].cos();
            }
            Ok(())
        }
    }
    impl ProcessParamJacobian<f64> for Patterns {
        fn df_dtheta(
            &self,
            _: &[f64],
            _: &[f64],
            u: &[f64],
            _: f64,
            mut g: MatMut<'_, f64>,
        ) -> Result<()> {
            let b = &self.b[u[0] as usize];
            for t in 0..P {
                for i in 0..N {
                    g[(i, t)] = b[t][i];
                }
            }
            Ok(())
        }
    }
    /// The measurement pattern follows the last input, kept in θ-free form:
    /// `C` of pattern `k` is chosen by the sign pattern of `x` (so the
    /// measurement model sees only `x` and `θ`).
    fn pick(x: &[f64]) -> usize {
        (usize::from(x[0] > 0.0) << 2) | (usize::from(x[1] > 0.0) << 1) | usize::from(x[2] > 0.0)
    }
    impl Measurement<f64> for Patterns {
        fn measurement_dim(&self) -> usize {
            MM
        }
        fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> Result<()> {
            let c = &self.c[pick(x)];
            for k in 0..MM {
                y[k] = (0..N).map(|j| self.h[j][k] * x[j]).sum::<f64>()
                    + (0..P).map(|t| c[t][k] * th[t]).sum::<f64>();
            }
            Ok(())
        }
    }
    impl MeasurementJacobian<f64> for Patterns {
        fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            for j in 0..N {
                for k in 0..MM {
                    h[(k, j)] = self.h[j][k];
                }
            }
            Ok(())
        }
    }
    impl MeasurementParamJacobian<f64> for Patterns {
        fn dh_dtheta(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            let c = &self.c[pick(x)];
            for t in 0..P {
                for k in 0..MM {
                    h[(k, t)] = c[t][k];
                }
            }
            Ok(())
        }
    }

    /// Skipping the all-zero columns of ∂f/∂θ and ∂h/∂θ changes no bit:
    /// each skipped term is an exact zero added to a sum whose other terms
    /// keep their order (S's partial sums are assigned by column).
    #[test]
    fn the_column_scan_gives_the_dense_computation_bit_for_bit() {
        let model = Patterns::new(3);
        let config = JointEkfConfig::new(
            vec![0.0; N],
            diag(&[1.0; N]),
            diag(&[1e-3; N]),
            diag(&[1e-2; MM]),
            vec![0.1; P],
            diag(&[0.5; P]),
            diag(&[1e-6; P]),
        );
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for level in [SimdLevel::Baseline, SimdLevel::Avx2Fma, SimdLevel::Avx512] {
            if !level.is_supported() {
                continue;
            }
            type F = SmallStaticJointEkf<f64, Patterns, N, P, { N + P }, MM>;
            let mut sparse = F::new(model.clone(), config.clone())
                .unwrap()
                .with_simd_level(level)
                .unwrap();
            let mut dense = F::new(model.clone(), config.clone())
                .unwrap()
                .with_simd_level(level)
                .unwrap();
            dense.ws.dense = true;
            let (mut fewer_f, mut fewer_h) = (0, 0);
            for k in 0..400 {
                let u = [f64::from(rng.random_range(0..8u8))];
                let y: Vec<f64> = (0..MM).map(|_| rng.random_range(-1.0..1.0)).collect();
                if k == 150 {
                    let frozen: Vec<bool> = (0..P).map(|t| t % 3 == 0).collect();
                    sparse.set_frozen_params(&frozen).unwrap();
                    dense.set_frozen_params(&frozen).unwrap();
                }
                let a = sparse.step(&u, 1.0, &y).unwrap();
                let b = dense.step(&u, 1.0, &y).unwrap();
                assert_eq!(a, b, "report at {k}");
                assert_eq!(sparse.z, dense.z, "z at {k}");
                assert_eq!(sparse.p, dense.p, "P at {k}");
                fewer_f += usize::from(sparse.active_process_params().len() < P);
                fewer_h += usize::from(sparse.active_measurement_params().len() < P);
                assert_eq!(dense.active_process_params().len(), P);
            }
            // Both scans skipped columns most of the time.
            assert!(fewer_f > 300 && fewer_h > 300, "{fewer_f} {fewer_h}");
        }
    }

    /// One state, one parameter, `m` copies of the state measured.
    #[derive(Debug)]
    struct Copies(usize);

    impl Process<f64> for Copies {
        fn dims(&self) -> Dims {
            Dims {
                states: 1,
                params: 1,
                inputs: 0,
            }
        }
        fn predict(&self, x: &[f64], th: &[f64], _: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
            o[0] = 0.5 * x[0] + th[0];
            Ok(())
        }
    }
    impl ProcessJacobian<f64> for Copies {
        fn df_dx(
            &self,
            _: &[f64],
            _: &[f64],
            _: &[f64],
            _: f64,
            mut f: MatMut<'_, f64>,
        ) -> Result<()> {
            f[(0, 0)] = 0.5;
            Ok(())
        }
    }
    impl ProcessParamJacobian<f64> for Copies {
        fn df_dtheta(
            &self,
            _: &[f64],
            _: &[f64],
            _: &[f64],
            _: f64,
            mut g: MatMut<'_, f64>,
        ) -> Result<()> {
            g[(0, 0)] = 1.0;
            Ok(())
        }
    }
    impl Measurement<f64> for Copies {
        fn measurement_dim(&self) -> usize {
            self.0
        }
        fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
            y.fill(x[0]);
            Ok(())
        }
    }
    impl MeasurementJacobian<f64> for Copies {
        fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
            for i in 0..self.0 {
                h[(i, 0)] = 1.0;
            }
            Ok(())
        }
    }
    impl MeasurementParamJacobian<f64> for Copies {
        fn dh_dtheta(&self, _: &[f64], _: &[f64], _: MatMut<'_, f64>) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_model_or_process_noise_of_another_size_is_refused_and_the_filter_keeps_its_own() {
        let config = JointEkfConfig::new(
            vec![0.0],
            diag(&[1.0]),
            diag(&[1e-6]),
            diag(&[1e-4]),
            vec![0.0],
            diag(&[1.0]),
            diag(&[0.0]),
        );
        let mut f = SmallStaticJointEkf::<f64, Copies, 1, 1, 2, 1>::new(Copies(1), config).unwrap();
        let err = f.replace_model(Copies(2)).unwrap_err();
        assert!(
            matches!(&err, KalmanError::InvalidConfig { field: "model", message } if message.contains("2 measurements")),
            "{err}"
        );
        assert_eq!(f.model().0, 1);
        f.step(&[], 1.0, &[1.0]).unwrap();
        let before = f.state_process_noise()[(0, 0)];
        assert!(matches!(
            f.set_state_process_noise(diag(&[1e-6, 1e-6]).as_ref()),
            Err(KalmanError::DimensionMismatch { what: "q_x", .. })
        ));
        for bad in [diag(&[-1e-6]), diag(&[f64::NAN])] {
            assert!(matches!(
                f.set_state_process_noise(bad.as_ref()),
                Err(KalmanError::InvalidConfig { field: "q_x", .. })
            ));
        }
        assert_eq!(f.state_process_noise()[(0, 0)], before);
        // A replacement of the right size takes effect at the next step:
        // x' = 0.5 x + θ predicts 0.5 x + θ whatever the model's history.
        let old = f.replace_model(Copies(1)).unwrap();
        assert_eq!(old.0, 1);
        f.predict(&[], 1.0).unwrap();
    }
}
