//! The estimator's fast path: the discretised conicity model with its
//! structure exploited, on the fixed-size filters of `kalman::small`.
//!
//! The model is linear in x, `ẋ = A(λ) x + c(λ, u)`, with `A` constant
//! except for the two creep-moment entries `A[dψw_i, yw_i] = −g λ_i` (and
//! `+g λ_i` at the record-error state e_i), and `c_dψw_i = g λ_i u_i`
//! (DESIGN.md §3). The input is held over the step, so for one RK4 step of
//! size h the exact Jacobian of the discrete map is the Taylor polynomial
//!
//! ```text
//! F = I + hA + h²A²/2 + h³A³/6 + h⁴A⁴/24
//!   = I + h (I + h/2 (I + h/3 (I + h/4 A) A) A) A      (Horner, from the right)
//! ```
//!
//! — three products of a dense matrix with the sparse A (about 70 non-zeros
//! of 256), each column of the product a short combination of contiguous
//! columns; the generic [`Rk4`](kalman::discretize::Rk4) wrapper instead
//! evaluates A four times and multiplies dense 16 × 16 matrices three
//! times. `∂x'/∂θ` follows the wrapper's stage recursion
//! `G_s = c_s h A G_{s−1} + ∂f_c/∂θ(x_s)` with matrix–vector products;
//! the fused `predict_with_jacobians` (what the fixed-size dual EKF calls)
//! evaluates the stages once for the map and for `∂x'/∂θ`.
//! Euler is `F = I + hA`, `∂x'/∂θ = h ∂f_c/∂θ`.
//!
//! Faster still at the one step the estimator uses, its sample period
//! ([`FastConicityModel::with_step`]): with the input held, the model is
//! linear in `z = [x; u]`, so either discretisation is a matrix polynomial
//! `z' = T(λ) z` whose coefficients depend on h only. For the rail model
//! `T` is affine in λ up to a few entries quadratic in λ (of order h⁴),
//! so the step needs three matrix–vector products and one pass over three
//! tabulated matrices instead of the stages and the Horner products
//! (`step_table.rs` has the derivation and the checks the table is built
//! with).
//!
//! [`FastConicityModel`] takes its structure from the [`ConicityModel`]
//! itself (A at λ = 0 and the λ entries from the model's own Jacobians), so
//! the two cannot drift apart; `tests/estimator_fast.rs` checks the map and
//! both Jacobians against the generic wrappers to 1e-12 and whole filter
//! runs against the general path.
//!
//! The filters on it are built in
//! [`filter_factory`](super::filter_factory).

use faer::{Mat, MatMut};
use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian};
use kalman::{
    Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian, Process, ProcessJacobian,
    ProcessParamJacobian, Result as KResult,
};

use super::estimator_config::Discretisation;
use super::model::{AlignmentModel, ConicityModel, N_MEASUREMENTS, alignment_error_index};
use super::step_table::StepTable;
use crate::vehicle::State;
use crate::{RailError, Result};

const DPSIW: [usize; 2] = [State::DPSIW1 as usize, State::DPSIW2 as usize];
const YW: [usize; 2] = [State::YW1 as usize, State::YW2 as usize];

/// The most non-zeros of A the fast model takes (the rail model has about
/// 70 of 256, 80 of 324 with the record-error states).
const MAX_NONZEROS: usize = 160;

/// The relative difference between a call's step and the tabulated one
/// below which the table is used ([`FastConicityModel::with_step`]).
pub const STEP_TOLERANCE: f64 = 1e-9;

/// The discretised [`ConicityModel`] with `N` states (16, or 18 with the
/// record-error states), exploiting the structure of A (module docs).
///
/// It implements the `kalman` model traits like [`DiscreteModel`](super::DiscreteModel) and gives
/// the same values to rounding.
///
/// Its methods are `inline(always)`, to be compiled into the vector code
/// of the filter step that calls them. On a CPU with FMA the tabulated
/// map ([`Self::with_step`]) forms its sums with `f64::mul_add`: inside
/// the fixed-size filters' AVX2/AVX-512 steps that is one instruction per
/// term, but code compiled for baseline x86-64 (a caller of your own, or a
/// wrapper that is not inlined) pays a library call per term, several
/// times the cost of the whole model call.
///
/// # Example
/// ```
/// use kalman::{Process, ProcessJacobian};
/// use kalman::faer::Mat;
/// use models_rail::estimator::fast_model::FastConicityModel;
/// use models_rail::estimator::{AlignmentModel, ConicityModel, Discretisation, DiscreteModel};
/// use models_rail::vehicle::VehicleParams;
/// let p = VehicleParams::design_default()?;
/// let model = ConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input)?;
/// let fast = FastConicityModel::<16>::new(&model, Discretisation::Rk4)?;
/// let generic = DiscreteModel::new(model, Discretisation::Rk4);
/// let (mut x, th, u) = ([0.0; 16], [0.178, 0.2], [1e-3, -1e-3]);
/// x[1] = 2e-3;
/// let (mut f1, mut f2) = (Mat::<f64>::zeros(16, 16), Mat::<f64>::zeros(16, 16));
/// fast.df_dx(&x, &th, &u, 1e-3, f1.as_mut()).unwrap();
/// generic.df_dx(&x, &th, &u, 1e-3, f2.as_mut()).unwrap();
/// assert!((&f1 - &f2).norm_max() < 1e-12 * f2.norm_max());
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone)]
// The matrices first, on a 64-byte boundary: at n = 16 each column the
// step reads as a vector is then whole cache lines (as the step table's
// and the filters' matrices; docs/performance.md §8).
#[repr(C, align(64))]
pub struct FastConicityModel<const N: usize> {
    /// A at λ = 0, column-major.
    a0: [[f64; N]; N],
    /// The identity, column-major: added as whole columns, because adding
    /// 1 at the run-time index j of a column just stored makes the next
    /// vector load of that column wait for the store (a forwarding stall).
    eye: [[f64; N]; N],
    /// H (4 × N), column-major.
    h: [[f64; N_MEASUREMENTS]; N],
    how: Discretisation,
    alignment: AlignmentModel,
    /// Rows of the non-zeros of A(λ) per column (λ entries included).
    rows: [[u8; N]; N],
    counts: [u8; N],
    /// For parameter p and RK4 stage s = 1, 2, 3: the columns of A that
    /// meet the non-zeros of `G_{s−1}` (`∂k_{s−1}/∂θ_p`), whose pattern is
    /// structural — `{dψw_p}`, then that spread by A — so the stage product
    /// `A G_{s−1}` needs only these columns, not all N.
    g_cols: [[[u8; N]; 3]; 2],
    g_counts: [[u8; 3]; 2],
    /// The λ entries: (row, column, parameter, coefficient per unit λ).
    lambda_entries: [(usize, usize, usize, f64); 4],
    /// The non-zeros of A(0) in the order of [`Self::rows`] (zero at the
    /// λ entries that A(0) lacks), and where each λ entry sits among them.
    vals0: [f64; MAX_NONZEROS],
    lambda_slots: [usize; 4],
    lambda_count: usize,
    /// `2 f11 b0 / (r0 I_w)`.
    gain: f64,
    /// The discrete map tabulated for one step ([`Self::with_step`]).
    table: Option<StepTable<N>>,
}

impl<const N: usize> FastConicityModel<N> {
    /// The fast form of `model` discretised as `how`.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] when `N` is not the model's number
    /// of states or the model's Jacobians are not finite.
    pub fn new(model: &ConicityModel, how: Discretisation) -> Result<Self> {
        if model.state_dim() != N {
            return Err(RailError::invalid(
                "estimator.fast",
                format!(
                    "the model has {} states, the fast model was built for {N}",
                    model.state_dim()
                ),
            ));
        }
        let kerr = |e: kalman::KalmanError| RailError::invalid("estimator.fast", e.to_string());
        let (x, u) = ([0.0; N], [0.0; 2]);
        let mut a = Mat::<f64>::zeros(N, N);
        model
            .dfc_dx(&x, &[0.0, 0.0], &u, a.as_mut())
            .map_err(kerr)?;
        let mut a0 = [[0.0; N]; N];
        for (j, col) in a0.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v = a[(i, j)];
            }
        }
        // The λ entries: what a unit λ_i adds to A.
        let mut lambda_entries = [(0, 0, 0, 0.0); 4];
        let mut lambda_count = 0;
        for p in 0..2 {
            let mut th = [0.0; 2];
            th[p] = 1.0;
            let mut ap = Mat::<f64>::zeros(N, N);
            model.dfc_dx(&x, &th, &u, ap.as_mut()).map_err(kerr)?;
            for j in 0..N {
                for i in 0..N {
                    let d = ap[(i, j)] - a0[j][i];
                    if d != 0.0 {
                        if lambda_count == lambda_entries.len() {
                            return Err(RailError::invalid(
                                "estimator.fast",
                                "the conicity enters A at more entries than the model's structure has",
                            ));
                        }
                        lambda_entries[lambda_count] = (i, j, p, d);
                        lambda_count += 1;
                    }
                }
            }
        }
        // The creep-moment gain, from ∂f_c/∂θ at y_w = 1 (−g·1).
        let mut xg = [0.0; N];
        xg[YW[0]] = 1.0;
        let mut b = Mat::<f64>::zeros(N, 2);
        model
            .dfc_dtheta(&xg, &[0.0, 0.0], &u, b.as_mut())
            .map_err(kerr)?;
        let gain = -b[(DPSIW[0], 0)];
        let mut rows = [[0u8; N]; N];
        let mut counts = [0u8; N];
        for j in 0..N {
            for (i, &a) in a0[j].iter().enumerate() {
                let lam = lambda_entries[..lambda_count]
                    .iter()
                    .any(|&(r, c, _, _)| r == i && c == j);
                if a != 0.0 || lam {
                    rows[j][counts[j] as usize] = i as u8;
                    counts[j] += 1;
                }
            }
        }
        // The pattern of G_s (module docs): G_0 = ∂f_c/∂θ(x) has one
        // non-zero per column, at dψw_p; G_s = c A G_{s−1} + ∂f_c/∂θ(x_s)
        // adds the rows of A's columns at G_{s−1}'s non-zeros.
        let mut g_cols = [[[0u8; N]; 3]; 2];
        let mut g_counts = [[0u8; 3]; 2];
        for p in 0..2 {
            let mut pattern = [false; N];
            pattern[DPSIW[p]] = true;
            for s in 0..3 {
                let mut next = [false; N];
                next[DPSIW[p]] = true;
                for j in (0..N).filter(|&j| pattern[j]) {
                    g_cols[p][s][g_counts[p][s] as usize] = j as u8;
                    g_counts[p][s] += 1;
                    for &i in &rows[j][..counts[j] as usize] {
                        next[i as usize] = true;
                    }
                }
                pattern = next;
            }
        }
        if counts.iter().map(|&c| c as usize).sum::<usize>() > MAX_NONZEROS {
            return Err(RailError::invalid(
                "estimator.fast",
                format!("A has more than {MAX_NONZEROS} non-zeros"),
            ));
        }
        let mut vals0 = [0.0; MAX_NONZEROS];
        let mut lambda_slots = [0; 4];
        let mut t = 0;
        for j in 0..N {
            for &i in &rows[j][..counts[j] as usize] {
                vals0[t] = a0[j][i as usize];
                for (e, &(r, c, _, _)) in lambda_entries[..lambda_count].iter().enumerate() {
                    if r == i as usize && c == j {
                        lambda_slots[e] = t;
                    }
                }
                t += 1;
            }
        }
        let hm = model.measurement_matrix();
        let mut h = [[0.0; N_MEASUREMENTS]; N];
        for (j, col) in h.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v = hm[(i, j)];
            }
        }
        let values = a0.iter().flatten().chain(h.iter().flatten());
        if !values.into_iter().all(|v| v.is_finite()) || !gain.is_finite() {
            return Err(RailError::invalid(
                "estimator.fast",
                "the model's matrices are not finite",
            ));
        }
        let mut eye = [[0.0; N]; N];
        for (j, col) in eye.iter_mut().enumerate() {
            col[j] = 1.0;
        }
        Ok(Self {
            how,
            alignment: model.alignment(),
            a0,
            eye,
            rows,
            counts,
            g_cols,
            g_counts,
            lambda_entries,
            vals0,
            lambda_slots,
            lambda_count,
            gain,
            h,
            table: None,
        })
    }

    /// Tabulates the discrete map for the step `h_s` (s), the sensors'
    /// sample period: a call with exactly this step then evaluates the map
    /// and both Jacobians from a matrix polynomial in λ computed here
    /// (`z' = T(λ) [x; u]`, see the `step_table` notes in the module docs)
    /// instead of the RK4 stages and the Horner products — the same values
    /// to rounding, several times faster. A call whose step is within
    /// [`STEP_TOLERANCE`] (relative) of `h_s` uses the table, so a period
    /// computed another way (`1 / rate`, a difference of time stamps) that
    /// lands a few ulps off still takes the fast path; the table's map then
    /// differs from the exact one at that step by less than that relative
    /// amount, far below the model's own error. Calls with another step
    /// take the general evaluation ([`Self::is_tabulated_for`] tells). A model whose map has no short polynomial form
    /// keeps the general evaluation ([`Self::is_tabulated`] tells).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] when `h_s` is not finite and
    /// positive.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::fast_model::FastConicityModel;
    /// use models_rail::estimator::{AlignmentModel, ConicityModel, Discretisation};
    /// use models_rail::vehicle::VehicleParams;
    /// let p = VehicleParams::design_default()?;
    /// let model = ConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input)?;
    /// let fast = FastConicityModel::<16>::new(&model, Discretisation::Rk4)?.with_step(1e-3)?;
    /// assert!(fast.is_tabulated());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn with_step(mut self, h_s: f64) -> Result<Self> {
        if !(h_s.is_finite() && h_s > 0.0) {
            return Err(RailError::invalid(
                "estimator.fast.step",
                format!("must be finite and positive, got {h_s}"),
            ));
        }
        // Ê_p: the λ entries of A, and the input u_p at dψw_p (the
        // creep moment's +g λ_p y_irr,p, when the model sees the input).
        let mut entries = [(0, 0, 0, 0.0); 6];
        let mut count = 0;
        for &(i, j, p, d) in &self.lambda_entries[..self.lambda_count] {
            entries[count] = (i, j, p, d);
            count += 1;
        }
        if self.alignment != AlignmentModel::Ignored {
            for (p, &row) in DPSIW.iter().enumerate() {
                entries[count] = (row, N + p, p, self.gain);
                count += 1;
            }
        }
        let horner = match self.how {
            Discretisation::Euler => vec![h_s],
            Discretisation::Rk4 => vec![0.25 * h_s, h_s / 3.0, 0.5 * h_s, h_s],
        };
        self.table = StepTable::new(&self.a0, &entries[..count], &horner, h_s);
        Ok(self)
    }

    /// Whether the map is tabulated for a step ([`Self::with_step`]).
    pub fn is_tabulated(&self) -> bool {
        self.table.is_some()
    }

    /// Whether a call with the step `h_s` (s) uses the table: there is one,
    /// for a step within [`STEP_TOLERANCE`] of `h_s`.
    ///
    /// ```
    /// use models_rail::estimator::fast_model::FastConicityModel;
    /// use models_rail::estimator::{AlignmentModel, ConicityModel, Discretisation};
    /// use models_rail::vehicle::VehicleParams;
    /// let p = VehicleParams::design_default()?;
    /// let model = ConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input)?;
    /// let fast = FastConicityModel::<16>::new(&model, Discretisation::Rk4)?.with_step(1.0 / 1000.0)?;
    /// assert!(fast.is_tabulated_for(0.001));
    /// assert!(!fast.is_tabulated_for(0.002));
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn is_tabulated_for(&self, h_s: f64) -> bool {
        self.table_for(h_s).is_some()
    }

    /// The table, when there is one for the step `h`.
    #[inline(always)]
    fn table_for(&self, h: f64) -> Option<&StepTable<N>> {
        self.table
            .as_ref()
            .filter(|t| (t.h - h).abs() <= STEP_TOLERANCE * t.h)
    }

    /// The discretisation.
    pub fn discretisation(&self) -> Discretisation {
        self.how
    }

    /// The non-zeros of A(λ) in the order of [`Self::rows`].
    #[inline(always)]
    fn vals_of(&self, theta: &[f64]) -> [f64; MAX_NONZEROS] {
        let mut vals = self.vals0;
        for (e, &(_, _, p, d)) in self.lambda_entries[..self.lambda_count].iter().enumerate() {
            vals[self.lambda_slots[e]] += d * theta[p];
        }
        vals
    }

    /// `I + c A(λ)`, column-major.
    #[inline(always)]
    fn eye_plus(&self, theta: &[f64], c: f64) -> [[f64; N]; N] {
        // Over the flattened arrays: written as a loop over (j, i), LLVM's
        // AVX-512 code generator vectorises across columns with gathers
        // and scatters, several times slower.
        let mut m = [[0.0; N]; N];
        let src = self.a0.as_flattened().iter().zip(self.eye.as_flattened());
        for (o, (&a, &e)) in m.as_flattened_mut().iter_mut().zip(src) {
            *o = c * a + e;
        }
        for &(i, j, p, d) in &self.lambda_entries[..self.lambda_count] {
            m[j][i] += (c * theta[p]) * d;
        }
        m
    }

    /// `A(λ) v` over the listed columns of A only (the others meet zeros
    /// of v).
    #[inline(always)]
    fn a_times_cols(&self, theta: &[f64], v: &[f64; N], cols: &[u8]) -> [f64; N] {
        let mut acc = mat_vec_cols(&self.a0, v, cols);
        for &(i, j, p, d) in &self.lambda_entries[..self.lambda_count] {
            acc[i] += d * theta[p] * v[j];
        }
        acc
    }

    /// `F = ∂x'/∂x` (module docs), column-major.
    #[inline(always)]
    fn state_jacobian(&self, theta: &[f64], h: f64) -> [[f64; N]; N] {
        match self.how {
            Discretisation::Euler => self.eye_plus(theta, h),
            Discretisation::Rk4 => {
                // Horner from the right (module docs).
                let mut m = self.eye_plus(theta, 0.25 * h);
                let mut out = [[0.0; N]; N];
                let vals = self.vals_of(theta);
                self.horner_step(&vals, &m, h / 3.0, &mut out);
                self.horner_step(&vals, &out, 0.5 * h, &mut m);
                self.horner_step(&vals, &m, h, &mut out);
                out
            }
        }
    }

    /// `∂x'/∂θ` from the first three RK4 stages `k` at (x, θ) (Euler
    /// ignores them).
    #[inline(always)]
    fn param_jacobian(
        &self,
        x: &[f64; N],
        theta: &[f64],
        u: &[f64],
        h: f64,
        k: &[[f64; N]; 3],
    ) -> [[f64; N]; 2] {
        let mut out = [[0.0; N]; 2];
        match self.how {
            Discretisation::Euler => {
                for (i, col) in out.iter_mut().enumerate() {
                    col[DPSIW[i]] = h * self.param_column(x, u, i);
                }
            }
            Discretisation::Rk4 => {
                // The wrapper's recursion: G_s = c_s h A G_{s−1} + ∂f_c/∂θ(x_s),
                // ∂x'/∂θ = h/6 (G_1 + 2 G_2 + 2 G_3 + G_4).
                let c = [0.5 * h, 0.5 * h, h];
                let w = [1.0, 2.0, 2.0, 1.0];
                let mut xs = *x;
                let mut gp = [[0.0; N]; 2];
                let mut sum = [[0.0; N]; 2];
                for s in 0..4 {
                    if s > 0 {
                        for i in 0..N {
                            xs[i] = x[i] + c[s - 1] * k[s - 1][i];
                        }
                    }
                    let mut gc = [[0.0; N]; 2];
                    for p in 0..2 {
                        if s > 0 {
                            let cols = &self.g_cols[p][s - 1][..self.g_counts[p][s - 1] as usize];
                            let acc = self.a_times_cols(theta, &gp[p], cols);
                            for (o, v) in gc[p].iter_mut().zip(acc) {
                                *o = v * c[s - 1];
                            }
                        }
                        gc[p][DPSIW[p]] += self.param_column(&xs, u, p);
                        for (o, &v) in sum[p].iter_mut().zip(&gc[p]) {
                            *o += w[s] * v;
                        }
                    }
                    gp = gc;
                }
                let sixth = h / 6.0;
                for p in 0..2 {
                    for i in 0..N {
                        out[p][i] = sixth * sum[p][i];
                    }
                }
            }
        }
        out
    }

    /// `x' = x + h/6 (k₁ + 2k₂ + 2k₃ + k₄)`.
    #[inline(always)]
    fn rk4_map(x: &[f64; N], k: &[[f64; N]; 4], h: f64, out: &mut [f64]) {
        let sixth = h / 6.0;
        for i in 0..N {
            out[i] = x[i] + sixth * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
    }

    /// The alignment the creep moment of wheelset i sees (as the model).
    #[inline(always)]
    fn alignment_at(&self, x: &[f64], u: &[f64], i: usize) -> f64 {
        match self.alignment {
            AlignmentModel::Ignored => 0.0,
            AlignmentModel::Input => u[i],
            AlignmentModel::RecordedWithError { .. } => u[i] + x[alignment_error_index(i)],
        }
    }

    /// `ẋ = A(0) x − Σ g λ_i (y_wi − y_irr,i) e_dψwi`, as the model's own
    /// `derivative`, with the matrix–vector product by columns.
    #[inline(always)]
    fn derivative(&self, x: &[f64; N], theta: &[f64], u: &[f64], out: &mut [f64; N]) {
        let mut acc = mat_vec(&self.a0, x);
        for i in 0..2 {
            let rel = x[YW[i]] - self.alignment_at(x, u, i);
            acc[DPSIW[i]] -= self.gain * theta[i] * rel;
        }
        *out = acc;
    }

    /// `∂f_c/∂θ` at x: column i is `−g (y_wi − y_irr,i)` at row dψw_i.
    #[inline(always)]
    fn param_column(&self, x: &[f64], u: &[f64], i: usize) -> f64 {
        -self.gain * (x[YW[i]] - self.alignment_at(x, u, i))
    }

    /// The first `S` (≤ 4) RK4 stage derivatives (∂x'/∂θ needs only
    /// three).
    #[inline(always)]
    fn stages<const S: usize>(
        &self,
        x: &[f64; N],
        theta: &[f64],
        u: &[f64],
        h: f64,
    ) -> [[f64; N]; S] {
        let c = [0.5 * h, 0.5 * h, h];
        let mut k = [[0.0; N]; S];
        let mut xs = *x;
        for s in 0..S {
            if s > 0 {
                for i in 0..N {
                    xs[i] = x[i] + c[s - 1] * k[s - 1][i];
                }
            }
            self.derivative(&xs, theta, u, &mut k[s]);
        }
        k
    }

    /// `out = I + c · M A` with A sparse by columns: column j of `M A` is
    /// `Σ_k M[:, k] A[k, j]` over the non-zeros of column j (a few
    /// contiguous columns of M each).
    #[inline(always)]
    fn horner_step(
        &self,
        vals: &[f64; MAX_NONZEROS],
        m: &[[f64; N]; N],
        c: f64,
        out: &mut [[f64; N]; N],
    ) {
        let mut t = 0;
        for (j, out_j) in out.iter_mut().enumerate() {
            let count = self.counts[j] as usize;
            let (rows, v) = (&self.rows[j][..count], &vals[t..t + count]);
            t += count;
            // A loop of compile-time length for the usual counts: unrolled,
            // the loads of the next columns of M overlap the arithmetic
            // (the three Horner steps 10–20 % faster than with the loop of
            // run-time length, which stays for longer columns; the same
            // sums in the same order).
            // Each arm finishes the column itself (`c · sum + I`): a sum
            // returned out of the match went through the stack, and its
            // reload as a whole vector waited for the narrower stores.
            let eye = &self.eye[j];
            match count {
                1 => combine::<N, 1>(m, rows, v, c, eye, out_j),
                2 => combine::<N, 2>(m, rows, v, c, eye, out_j),
                3 => combine::<N, 3>(m, rows, v, c, eye, out_j),
                4 => combine::<N, 4>(m, rows, v, c, eye, out_j),
                5 => combine::<N, 5>(m, rows, v, c, eye, out_j),
                6 => combine::<N, 6>(m, rows, v, c, eye, out_j),
                7 => combine::<N, 7>(m, rows, v, c, eye, out_j),
                8 => combine::<N, 8>(m, rows, v, c, eye, out_j),
                _ => {
                    let mut acc = [0.0; N];
                    for (&k, &s) in rows.iter().zip(v) {
                        for (o, &mv) in acc.iter_mut().zip(&m[k as usize]) {
                            *o += mv * s;
                        }
                    }
                    for (o, (&v, &e)) in out_j.iter_mut().zip(acc.iter().zip(eye)) {
                        *o = v * c + e;
                    }
                }
            }
        }
    }
}

/// `out = c · Σ_r m[:, rows[r]] · vals[r] + eye` over `C` terms, the sum
/// in order from zero.
#[inline(always)]
fn combine<const N: usize, const C: usize>(
    m: &[[f64; N]; N],
    rows: &[u8],
    vals: &[f64],
    c: f64,
    eye: &[f64; N],
    out: &mut [f64; N],
) {
    let (rows, vals): (&[u8; C], &[f64; C]) = (
        rows.try_into().expect("C rows"),
        vals.try_into().expect("C values"),
    );
    let mut acc = [0.0; N];
    for r in 0..C {
        let (col, s) = (&m[rows[r] as usize], vals[r]);
        for i in 0..N {
            acc[i] += col[i] * s;
        }
    }
    for i in 0..N {
        out[i] = acc[i] * c + eye[i];
    }
}

/// `A v` over the listed columns of A only (the others meet zeros of v).
#[inline(always)]
fn mat_vec_cols<const N: usize>(a: &[[f64; N]; N], v: &[f64; N], cols: &[u8]) -> [f64; N] {
    let mut acc = [0.0; N];
    for &j in cols {
        let (col, s) = (&a[j as usize], v[j as usize]);
        for i in 0..N {
            acc[i] += col[i] * s;
        }
    }
    acc
}

/// `A x` for a column-major A, by columns; the even and odd columns are
/// summed separately (two independent chains of additions), then added.
#[inline(always)]
fn mat_vec<const N: usize>(a: &[[f64; N]; N], x: &[f64; N]) -> [f64; N] {
    let mut even = [0.0; N];
    let mut odd = [0.0; N];
    let mut j = 0;
    while j + 2 <= N {
        for i in 0..N {
            even[i] += a[j][i] * x[j];
            odd[i] += a[j + 1][i] * x[j + 1];
        }
        j += 2;
    }
    if j < N {
        for i in 0..N {
            even[i] += a[j][i] * x[j];
        }
    }
    for i in 0..N {
        even[i] += odd[i];
    }
    even
}

/// The state as an array (the filters pass exactly N components).
#[inline(always)]
fn as_state<const N: usize>(x: &[f64]) -> KResult<&[f64; N]> {
    x.try_into()
        .map_err(|_| kalman::KalmanError::DimensionMismatch {
            what: "state x",
            expected: N,
            found: x.len(),
        })
}

/// Writes a column-major array into a faer view (contiguous columns when
/// the view has them).
#[inline(always)]
fn write_columns<const R: usize, const C: usize>(mut dst: MatMut<'_, f64>, src: &[[f64; R]; C]) {
    for (j, col) in src.iter().enumerate() {
        match dst.as_mut().col_mut(j).try_as_col_major_mut() {
            Some(d) => d.as_slice_mut().copy_from_slice(col),
            None => {
                for (i, &v) in col.iter().enumerate() {
                    dst[(i, j)] = v;
                }
            }
        }
    }
}

impl<const N: usize> Process<f64> for FastConicityModel<N> {
    fn dims(&self) -> Dims {
        Dims {
            states: N,
            params: 2,
            inputs: 2,
        }
    }

    #[inline(always)]
    fn predict(&self, x: &[f64], theta: &[f64], u: &[f64], h: f64, out: &mut [f64]) -> KResult<()> {
        let x = as_state::<N>(x)?;
        if let Some(t) = self.table_for(h) {
            out.copy_from_slice(&t.map_and_param_jacobian(x, u, theta).0);
            return Ok(());
        }
        match self.how {
            Discretisation::Euler => {
                let mut d = [0.0; N];
                self.derivative(x, theta, u, &mut d);
                for i in 0..N {
                    out[i] = x[i] + h * d[i];
                }
            }
            Discretisation::Rk4 => {
                let k = self.stages::<4>(x, theta, u, h);
                Self::rk4_map(x, &k, h, out);
            }
        }
        Ok(())
    }
}

impl<const N: usize> ProcessJacobian<f64> for FastConicityModel<N> {
    #[inline(always)]
    fn df_dx(
        &self,
        _x: &[f64],
        theta: &[f64],
        _u: &[f64],
        h: f64,
        f: MatMut<'_, f64>,
    ) -> KResult<()> {
        if let Some(t) = self.table_for(h) {
            t.write_state_jacobian(theta, f);
            return Ok(());
        }
        let out = self.state_jacobian(theta, h);
        write_columns(f, &out);
        Ok(())
    }
}

impl<const N: usize> ProcessParamJacobian<f64> for FastConicityModel<N> {
    #[inline(always)]
    fn df_dtheta(
        &self,
        x: &[f64],
        theta: &[f64],
        u: &[f64],
        h: f64,
        g: MatMut<'_, f64>,
    ) -> KResult<()> {
        let x = as_state::<N>(x)?;
        if let Some(t) = self.table_for(h) {
            write_columns(g, &t.map_and_param_jacobian(x, u, theta).1);
            return Ok(());
        }
        let k = match self.how {
            Discretisation::Euler => [[0.0; N]; 3],
            Discretisation::Rk4 => self.stages::<3>(x, theta, u, h),
        };
        let out = self.param_jacobian(x, theta, u, h, &k);
        write_columns(g, &out);
        Ok(())
    }

    /// Both Jacobians are written as whole columns, from the table or from
    /// the stages.
    fn writes_every_jacobian_entry(&self) -> bool {
        true
    }

    /// One evaluation of the RK4 stages for the map and `∂x'/∂θ`, and `F`
    /// (which does not depend on them), instead of the stages twice.
    #[inline(always)]
    fn predict_with_jacobians(
        &self,
        x: &[f64],
        theta: &[f64],
        u: &[f64],
        h: f64,
        x_next: &mut [f64],
        f_x: MatMut<'_, f64>,
        f_theta: MatMut<'_, f64>,
    ) -> KResult<()> {
        let x = as_state::<N>(x)?;
        if let Some(t) = self.table_for(h) {
            let (next, g) = t.map_and_param_jacobian(x, u, theta);
            x_next.copy_from_slice(&next);
            t.write_state_jacobian(theta, f_x);
            write_columns(f_theta, &g);
            return Ok(());
        }
        let k3 = match self.how {
            Discretisation::Euler => {
                self.predict(x, theta, u, h, x_next)?;
                [[0.0; N]; 3]
            }
            Discretisation::Rk4 => {
                let k = self.stages::<4>(x, theta, u, h);
                Self::rk4_map(x, &k, h, x_next);
                [k[0], k[1], k[2]]
            }
        };
        write_columns(f_x, &self.state_jacobian(theta, h));
        write_columns(f_theta, &self.param_jacobian(x, theta, u, h, &k3));
        Ok(())
    }
}

impl<const N: usize> Measurement<f64> for FastConicityModel<N> {
    fn measurement_dim(&self) -> usize {
        N_MEASUREMENTS
    }
    #[inline(always)]
    fn measure(&self, x: &[f64], _theta: &[f64], y: &mut [f64]) -> KResult<()> {
        let mut acc = [0.0; N_MEASUREMENTS];
        for (col, &xj) in self.h.iter().zip(x) {
            for (o, &hv) in acc.iter_mut().zip(col) {
                *o += hv * xj;
            }
        }
        y.copy_from_slice(&acc);
        Ok(())
    }
}

impl<const N: usize> MeasurementJacobian<f64> for FastConicityModel<N> {
    #[inline(always)]
    fn dh_dx(&self, _x: &[f64], _theta: &[f64], h: MatMut<'_, f64>) -> KResult<()> {
        write_columns(h, &self.h);
        Ok(())
    }
}

impl<const N: usize> MeasurementParamJacobian<f64> for FastConicityModel<N> {
    /// Zero: the sensors do not see λ directly.
    #[inline(always)]
    fn dh_dtheta(&self, _x: &[f64], _theta: &[f64], _h: MatMut<'_, f64>) -> KResult<()> {
        Ok(())
    }
}
