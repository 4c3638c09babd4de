//! The linear half vehicle of DESIGN.md §3 in continuous time:
//! `ẋ = A(v, λ₁, λ₂) x + B(v, λ₁, λ₂) y_irr`.
//!
//! # State, inputs and equations
//!
//! State (16, [`State`]): `x = [ẏw1, yw1, ψ̇w1, ψw1, ẏw2, yw2, ψ̇w2, ψw2, ẏb,
//! yb, ψ̇b, ψb, ẏcb, ycb, κ, φ]` in m, m/s, rad, rad/s, 1/m and rad, all
//! relative to the track-following frame of DESIGN.md §2 (x forward, y right,
//! yaw positive nose-right, κ > 0 left-hand, φ > 0 right rail higher). The
//! inputs `y_irr = [y_irr,1, y_irr,2]` are the lateral alignment of the rails
//! (m) at the two wheelsets.
//!
//! Wheelset i = 1 (leading, at +l_w, s₁ = +1) and i = 2 (trailing, at −l_w,
//! s₂ = −1), with the totals of [`VehicleParams`]:
//!
//! ```text
//! m_w ÿ_wi = −(2 f22/v)(ẏ_wi − v ψ_wi) − (2 f23/v) ψ̇_wi
//!            + C_y (ẏ_b + s_i l_w ψ̇_b − ẏ_wi) + K_y (y_b + s_i l_w ψ_b − y_wi)
//!            + m_w v² κ − m_w g φ
//! I_w ψ̈_wi = −2 f11 (b0 λ_i (y_wi − y_irr,i) / r0 + b0² ψ̇_wi / v − b0² κ)
//!            + K_x l_b² (ψ_b − ψ_wi) + C_x l_b² (ψ̇_b − ψ̇_wi)
//! m_b ÿ_b  = Σ_i [C_y (ẏ_wi − ẏ_b) + K_y (y_wi − y_b)]
//!            − C_sy (ẏ_b − ẏ_cb) − K_sy (y_b − y_cb) + m_b v² κ − m_b g φ
//! I_b ψ̈_b  = l_w [C_y (ẏ_w1 − ẏ_w2) + K_y (y_w1 − y_w2)] − 2 l_w² (C_y ψ̇_b + K_y ψ_b)
//!            + Σ_i [K_x l_b² (ψ_wi − ψ_b) + C_x l_b² (ψ̇_wi − ψ̇_b)] − C_yaw l_c² ψ̇_b
//! m_cb ÿ_cb = C_sy (ẏ_b − ẏ_cb) + K_sy (y_b − y_cb) + m_cb v² κ − m_cb g φ
//! κ̇ = 0,  φ̇ = 0
//! ```
//!
//! These are the paper's Eqs. 1–8 as corrected in DESIGN.md §3, with the
//! alignment irregularity in the creep moment (DESIGN.md §3,
//! "Identifiability"): the lateral creep force does not see `y_irr`.
//!
//! # Where λ enters
//!
//! Conicity λ_i enters `A` at one entry per wheelset,
//! `A[dψw_i, yw_i] = −2 f11 b0 λ_i / (r0 I_w)`, and `B` at
//! `B[dψw_i, i] = +2 f11 b0 λ_i / (r0 I_w)`: both are linear in λ_i with the
//! slope ∓[`conicity_gain`]. That is all an estimator needs for ∂f/∂θ.
//!
//! # Allocation
//!
//! The `_into` functions write into caller-provided [`MatMut`]s and allocate
//! nothing; the plain ones allocate the result.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatMut};

use super::VehicleParams;
use crate::{RailError, Result};

/// Number of states of the model.
pub const N_STATES: usize = 16;
/// Number of dynamic states (all but κ and φ).
pub const N_DYNAMIC: usize = 14;
/// Number of irregularity inputs (the alignment at each wheelset).
pub const N_INPUTS: usize = 2;

/// The states of the half-vehicle model, in the order of DESIGN.md §3.
///
/// `State::YW1 as usize` (or [`State::index`]) is the position in the state
/// vector; [`State::csv_name`] the column name of the truth CSV (DESIGN.md §8).
///
/// # Example
/// ```
/// use models_rail::vehicle::State;
/// assert_eq!(State::YW1.index(), 1);
/// assert_eq!(State::PHI.index(), 15);
/// assert_eq!(State::ALL[10], State::DPSIB);
/// assert_eq!(State::DPSIB.csv_name(), "dpsib_radps");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(usize)]
pub enum State {
    /// ẏw1, lateral velocity of the leading wheelset (m/s).
    DYW1 = 0,
    /// yw1, lateral displacement of the leading wheelset (m).
    YW1,
    /// ψ̇w1, yaw rate of the leading wheelset (rad/s).
    DPSIW1,
    /// ψw1, yaw angle of the leading wheelset (rad).
    PSIW1,
    /// ẏw2, lateral velocity of the trailing wheelset (m/s).
    DYW2,
    /// yw2, lateral displacement of the trailing wheelset (m).
    YW2,
    /// ψ̇w2, yaw rate of the trailing wheelset (rad/s).
    DPSIW2,
    /// ψw2, yaw angle of the trailing wheelset (rad).
    PSIW2,
    /// ẏb, lateral velocity of the bogie frame (m/s).
    DYB,
    /// yb, lateral displacement of the bogie frame (m).
    YB,
    /// ψ̇b, yaw rate of the bogie frame relative to the track (rad/s).
    DPSIB,
    /// ψb, yaw angle of the bogie frame (rad).
    PSIB,
    /// ẏcb, lateral velocity of the half carbody (m/s).
    DYCB,
    /// ycb, lateral displacement of the half carbody (m).
    YCB,
    /// κ, track curvature (1/m), positive left.
    KAPPA,
    /// φ, track cant angle (rad), positive right rail higher.
    PHI,
}

impl State {
    /// All states in vector order.
    pub const ALL: [State; N_STATES] = [
        State::DYW1,
        State::YW1,
        State::DPSIW1,
        State::PSIW1,
        State::DYW2,
        State::YW2,
        State::DPSIW2,
        State::PSIW2,
        State::DYB,
        State::YB,
        State::DPSIB,
        State::PSIB,
        State::DYCB,
        State::YCB,
        State::KAPPA,
        State::PHI,
    ];

    /// Position in the state vector.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Column name in the truth CSV (DESIGN.md §8), with its SI unit.
    pub const fn csv_name(self) -> &'static str {
        match self {
            State::DYW1 => "dyw1_mps",
            State::YW1 => "yw1_m",
            State::DPSIW1 => "dpsiw1_radps",
            State::PSIW1 => "psiw1_rad",
            State::DYW2 => "dyw2_mps",
            State::YW2 => "yw2_m",
            State::DPSIW2 => "dpsiw2_radps",
            State::PSIW2 => "psiw2_rad",
            State::DYB => "dyb_mps",
            State::YB => "yb_m",
            State::DPSIB => "dpsib_radps",
            State::PSIB => "psib_rad",
            State::DYCB => "dycb_mps",
            State::YCB => "ycb_m",
            State::KAPPA => "kappa_per_m",
            State::PHI => "phi_rad",
        }
    }
}

/// The slope of the creep-moment term in λ: `2 f11 b0 / (r0 I_w)` (1/(m s²)),
/// so that `A[dψw_i, yw_i] = −conicity_gain · λ_i`.
pub fn conicity_gain(p: &VehicleParams) -> f64 {
    2.0 * p.f11_n * p.b0_m / (p.r0_m * p.i_w_kg_m2)
}

fn check_inputs(p: &VehicleParams, speed_mps: f64, conicity: [f64; 2]) -> Result<()> {
    p.validate()?;
    if !(speed_mps.is_finite() && speed_mps > 0.0) {
        return Err(RailError::invalid(
            "speed_mps",
            format!("must be positive and finite, got {speed_mps}"),
        ));
    }
    for (i, l) in conicity.iter().enumerate() {
        if !l.is_finite() {
            return Err(RailError::invalid(
                format!("conicity[{i}]"),
                format!("must be finite, got {l}"),
            ));
        }
    }
    Ok(())
}

fn check_shape(name: &str, rows: usize, cols: usize, want: (usize, usize)) -> Result<()> {
    if (rows, cols) == want {
        Ok(())
    } else {
        Err(RailError::invalid(
            name,
            format!("must be {}×{}, got {rows}×{cols}", want.0, want.1),
        ))
    }
}

/// Writes the 16×16 state matrix `A` for speed `speed_mps` (m/s) and
/// conicities `conicity = [λ1, λ2]` into `a` (overwriting every entry).
///
/// Any finite λ is accepted (an estimator's parameter may wander); the speed
/// must be positive (the creep terms go as 1/v).
///
/// # Errors
/// [`RailError::InvalidParameter`] for invalid parameters, speed, conicity or
/// a wrongly sized `a`.
///
/// # Example
/// ```
/// use faer::Mat;
/// use models_rail::vehicle::{half_vehicle, State, VehicleParams};
/// let p = VehicleParams::design_default()?;
/// let mut a = Mat::<f64>::zeros(16, 16);
/// half_vehicle::state_matrix_into(&p, 250.0 / 3.6, [0.178, 0.178], a.as_mut())?;
/// assert_eq!(a[(State::YW1.index(), State::DYW1.index())], 1.0);
/// let g = half_vehicle::conicity_gain(&p);
/// assert!((a[(State::DPSIW2.index(), State::YW2.index())] + g * 0.178).abs() < 1e-9);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn state_matrix_into(
    p: &VehicleParams,
    speed_mps: f64,
    conicity: [f64; 2],
    mut a: MatMut<'_, f64>,
) -> Result<()> {
    check_inputs(p, speed_mps, conicity)?;
    check_shape("a", a.nrows(), a.ncols(), (N_STATES, N_STATES))?;
    a.fill(0.0);
    let v = speed_mps;
    let (mw, iw, mb, ib, mcb) = (p.m_w_kg, p.i_w_kg_m2, p.m_b_kg, p.i_b_kg_m2, p.m_cb_kg);
    let (kx, cx, ky, cy) = (p.k_x_n_per_m, p.c_x_ns_per_m, p.k_y_n_per_m, p.c_y_ns_per_m);
    let (ksy, csy) = (p.k_sy_n_per_m, p.c_sy_ns_per_m);
    let (lw, lb2, b0, r0) = (p.l_w_m, p.l_b_m * p.l_b_m, p.b0_m, p.r0_m);
    let (f11, f22, f23, g) = (p.f11_n, p.f22_n, p.f23_nm, p.g_mps2);
    let cyaw_l2 = p.c_yaw_ns_per_m * p.l_c_m * p.l_c_m;
    use State as S;
    let (kap, phi) = (S::KAPPA.index(), S::PHI.index());
    let (dyb, yb, dpsib, psib) = (
        S::DYB.index(),
        S::YB.index(),
        S::DPSIB.index(),
        S::PSIB.index(),
    );
    let (dycb, ycb) = (S::DYCB.index(), S::YCB.index());

    // Kinematic rows: d(position)/dt = velocity.
    for (pos, vel) in [
        (S::YW1, S::DYW1),
        (S::PSIW1, S::DPSIW1),
        (S::YW2, S::DYW2),
        (S::PSIW2, S::DPSIW2),
        (S::YB, S::DYB),
        (S::PSIB, S::DPSIB),
        (S::YCB, S::DYCB),
    ] {
        a[(pos.index(), vel.index())] = 1.0;
    }

    let wheelsets = [
        (S::DYW1, S::YW1, S::DPSIW1, S::PSIW1, 1.0),
        (S::DYW2, S::YW2, S::DPSIW2, S::PSIW2, -1.0),
    ];
    for (i, &(dy, y, dpsi, psi, s)) in wheelsets.iter().enumerate() {
        let (dy, y, dpsi, psi) = (dy.index(), y.index(), dpsi.index(), psi.index());
        // Wheelset lateral (DESIGN.md §3, first equation).
        a[(dy, dy)] = (-2.0 * f22 / v - cy) / mw;
        a[(dy, psi)] = 2.0 * f22 / mw;
        a[(dy, dpsi)] = -2.0 * f23 / (v * mw);
        a[(dy, y)] = -ky / mw;
        a[(dy, dyb)] = cy / mw;
        a[(dy, yb)] = ky / mw;
        a[(dy, dpsib)] = s * lw * cy / mw;
        a[(dy, psib)] = s * lw * ky / mw;
        a[(dy, kap)] = v * v;
        a[(dy, phi)] = -g;
        // Wheelset yaw.
        a[(dpsi, y)] = -2.0 * f11 * b0 * conicity[i] / (r0 * iw);
        a[(dpsi, dpsi)] = (-2.0 * f11 * b0 * b0 / v - cx * lb2) / iw;
        a[(dpsi, psi)] = -kx * lb2 / iw;
        a[(dpsi, psib)] = kx * lb2 / iw;
        a[(dpsi, dpsib)] = cx * lb2 / iw;
        a[(dpsi, kap)] = 2.0 * f11 * b0 * b0 / iw;
        // Bogie lateral: the primary forces (the ψ_b terms cancel in the sum).
        a[(dyb, dy)] = cy / mb;
        a[(dyb, y)] = ky / mb;
        // Bogie yaw: moment of the primary lateral forces at ±l_w and of the
        // primary longitudinal springs at ±l_b.
        a[(dpsib, dy)] = s * lw * cy / ib;
        a[(dpsib, y)] = s * lw * ky / ib;
        a[(dpsib, psi)] = kx * lb2 / ib;
        a[(dpsib, dpsi)] = cx * lb2 / ib;
    }
    // Bogie lateral.
    a[(dyb, dyb)] = (-2.0 * cy - csy) / mb;
    a[(dyb, yb)] = (-2.0 * ky - ksy) / mb;
    a[(dyb, dycb)] = csy / mb;
    a[(dyb, ycb)] = ksy / mb;
    a[(dyb, kap)] = v * v;
    a[(dyb, phi)] = -g;
    // Bogie yaw.
    a[(dpsib, dpsib)] = (-2.0 * lw * lw * cy - 2.0 * cx * lb2 - cyaw_l2) / ib;
    a[(dpsib, psib)] = (-2.0 * lw * lw * ky - 2.0 * kx * lb2) / ib;
    // Half carbody lateral.
    a[(dycb, dyb)] = csy / mcb;
    a[(dycb, yb)] = ksy / mcb;
    a[(dycb, dycb)] = -csy / mcb;
    a[(dycb, ycb)] = -ksy / mcb;
    a[(dycb, kap)] = v * v;
    a[(dycb, phi)] = -g;
    Ok(())
}

/// Allocating version of [`state_matrix_into`].
///
/// # Errors
/// As [`state_matrix_into`].
pub fn state_matrix(p: &VehicleParams, speed_mps: f64, conicity: [f64; 2]) -> Result<Mat<f64>> {
    let mut a = Mat::zeros(N_STATES, N_STATES);
    state_matrix_into(p, speed_mps, conicity, a.as_mut())?;
    Ok(a)
}

/// Writes the 16×2 input matrix `B` of the alignment irregularities
/// `[y_irr,1, y_irr,2]` (m) into `b`: the only non-zero entries are
/// `B[dψw_i, i] = 2 f11 b0 λ_i / (r0 I_w)`.
///
/// `speed_mps` does not enter `B` but is checked like in
/// [`state_matrix_into`] so both describe the same operating point.
///
/// # Errors
/// As [`state_matrix_into`], for a `b` that is not 16×2.
///
/// # Example
/// ```
/// use models_rail::vehicle::{half_vehicle, State, VehicleParams};
/// let p = VehicleParams::design_default()?;
/// let b = half_vehicle::irregularity_input_matrix(&p, 69.4, [0.178, 0.095])?;
/// let g = half_vehicle::conicity_gain(&p);
/// assert!((b[(State::DPSIW2.index(), 1)] - g * 0.095).abs() < 1e-9);
/// assert_eq!(b[(State::DYW1.index(), 0)], 0.0); // lateral creep does not see y_irr
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn irregularity_input_matrix_into(
    p: &VehicleParams,
    speed_mps: f64,
    conicity: [f64; 2],
    mut b: MatMut<'_, f64>,
) -> Result<()> {
    check_inputs(p, speed_mps, conicity)?;
    check_shape("b", b.nrows(), b.ncols(), (N_STATES, N_INPUTS))?;
    b.fill(0.0);
    let gain = conicity_gain(p);
    b[(State::DPSIW1.index(), 0)] = gain * conicity[0];
    b[(State::DPSIW2.index(), 1)] = gain * conicity[1];
    Ok(())
}

/// Allocating version of [`irregularity_input_matrix_into`].
///
/// # Errors
/// As [`irregularity_input_matrix_into`].
pub fn irregularity_input_matrix(
    p: &VehicleParams,
    speed_mps: f64,
    conicity: [f64; 2],
) -> Result<Mat<f64>> {
    let mut b = Mat::zeros(N_STATES, N_INPUTS);
    irregularity_input_matrix_into(p, speed_mps, conicity, b.as_mut())?;
    Ok(b)
}

/// Positions (displacements and yaw angles) and their acceleration rows.
const POSITIONS: [State; 7] = [
    State::YW1,
    State::PSIW1,
    State::YW2,
    State::PSIW2,
    State::YB,
    State::PSIB,
    State::YCB,
];
const ACCELERATIONS: [State; 7] = [
    State::DYW1,
    State::DPSIW1,
    State::DYW2,
    State::DPSIW2,
    State::DYB,
    State::DPSIB,
    State::DYCB,
];

/// Steady curving: the equilibrium of the linear model for constant
/// curvature `curvature_per_m`, cant `cant_rad` and alignment offsets
/// `y_irr_m` (all velocities zero), as a full 16-state vector with κ and φ
/// in place.
///
/// Solves the 7 acceleration rows for the 7 displacements and yaw angles by
/// LU with partial pivoting, and checks the residual.
///
/// # Errors
/// As [`state_matrix_into`]; [`RailError::Numerical`] when the equilibrium
/// is not unique (λ = 0 on both wheelsets leaves the lateral position free).
///
/// # Example
/// ```
/// use models_rail::vehicle::{half_vehicle, State, VehicleParams};
/// let p = VehicleParams::design_default()?;
/// let kappa = 1.0 / 2850.0;
/// let x = half_vehicle::static_solution(&p, 250.0 / 3.6, [0.178, 0.178], kappa, 0.1069, [0.0, 0.0])?;
/// // The leading wheelset runs outward (to the right in a left-hand curve),
/// // near the pure-rolling offset b0 r0 κ / λ = 0.68 mm.
/// assert!(x[State::YW1.index()] > 0.2e-3 && x[State::YW1.index()] < 1.5e-3);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn static_solution(
    p: &VehicleParams,
    speed_mps: f64,
    conicity: [f64; 2],
    curvature_per_m: f64,
    cant_rad: f64,
    y_irr_m: [f64; 2],
) -> Result<[f64; N_STATES]> {
    for (name, v) in [
        ("curvature_per_m", curvature_per_m),
        ("cant_rad", cant_rad),
        ("y_irr_m[0]", y_irr_m[0]),
        ("y_irr_m[1]", y_irr_m[1]),
    ] {
        if !v.is_finite() {
            return Err(RailError::invalid(name, format!("must be finite, got {v}")));
        }
    }
    let a = state_matrix(p, speed_mps, conicity)?;
    let b = irregularity_input_matrix(p, speed_mps, conicity)?;
    let n = POSITIONS.len();
    let k = Mat::from_fn(n, n, |r, c| {
        a[(ACCELERATIONS[r].index(), POSITIONS[c].index())]
    });
    let rhs = Mat::from_fn(n, 1, |r, _| {
        let row = ACCELERATIONS[r].index();
        -(a[(row, State::KAPPA.index())] * curvature_per_m
            + a[(row, State::PHI.index())] * cant_rad
            + b[(row, 0)] * y_irr_m[0]
            + b[(row, 1)] * y_irr_m[1])
    });
    // Uniqueness: the rows mix units (m/s², rad/s²), so judge the condition
    // of the row- and column-equilibrated matrix.
    let row_max: Vec<f64> = (0..n)
        .map(|r| (0..n).map(|c| k[(r, c)].abs()).fold(0.0, f64::max))
        .collect();
    let scaled_rows = Mat::from_fn(n, n, |r, c| k[(r, c)] / row_max[r].max(f64::MIN_POSITIVE));
    let col_max: Vec<f64> = (0..n)
        .map(|c| {
            (0..n)
                .map(|r| scaled_rows[(r, c)].abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let scaled = Mat::from_fn(n, n, |r, c| {
        scaled_rows[(r, c)] / col_max[c].max(f64::MIN_POSITIVE)
    });
    let sv = scaled.singular_values().map_err(|e| RailError::Numerical {
        context: "linear::static_solution".into(),
        message: format!("singular value decomposition failed: {e:?}"),
    })?;
    let (s_max, s_min) = sv.iter().fold((0.0_f64, f64::INFINITY), |(hi, lo), &s| {
        (hi.max(s), lo.min(s))
    });
    let q = k.partial_piv_lu().solve(&rhs);
    if !q.norm_l2().is_finite() || s_min.is_nan() || s_min <= 1e-12 * s_max {
        return Err(RailError::Numerical {
            context: "linear::static_solution".into(),
            message: format!(
                "the equilibrium is not unique (singular stiffness; conicity {conicity:?})"
            ),
        });
    }
    let mut x = [0.0; N_STATES];
    for (i, s) in POSITIONS.iter().enumerate() {
        x[s.index()] = q[(i, 0)];
    }
    x[State::KAPPA.index()] = curvature_per_m;
    x[State::PHI.index()] = cant_rad;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> VehicleParams {
        VehicleParams::design_default().unwrap()
    }

    /// The DESIGN.md §3 right-hand sides written out term by term, as an
    /// independent evaluation of ẋ.
    fn rhs_by_hand(
        p: &VehicleParams,
        v: f64,
        lam: [f64; 2],
        x: &[f64; 16],
        yirr: [f64; 2],
    ) -> [f64; 16] {
        let [
            dyw1,
            yw1,
            dpw1,
            pw1,
            dyw2,
            yw2,
            dpw2,
            pw2,
            dyb,
            yb,
            dpb,
            pb,
            dycb,
            ycb,
            kap,
            phi,
        ] = *x;
        let (lw, lb, b0, r0, g) = (p.l_w_m, p.l_b_m, p.b0_m, p.r0_m, p.g_mps2);
        let ws = |dy: f64, y: f64, dp: f64, ps: f64, s: f64, l: f64, yi: f64| {
            let fy = -(2.0 * p.f22_n / v) * (dy - v * ps) - (2.0 * p.f23_nm / v) * dp
                + p.c_y_ns_per_m * (dyb + s * lw * dpb - dy)
                + p.k_y_n_per_m * (yb + s * lw * pb - y)
                + p.m_w_kg * v * v * kap
                - p.m_w_kg * g * phi;
            let mz = -2.0 * p.f11_n * (b0 * l * (y - yi) / r0 + b0 * b0 * dp / v - b0 * b0 * kap)
                + p.k_x_n_per_m * lb * lb * (pb - ps)
                + p.c_x_ns_per_m * lb * lb * (dpb - dp);
            (fy / p.m_w_kg, mz / p.i_w_kg_m2)
        };
        let (a1, e1) = ws(dyw1, yw1, dpw1, pw1, 1.0, lam[0], yirr[0]);
        let (a2, e2) = ws(dyw2, yw2, dpw2, pw2, -1.0, lam[1], yirr[1]);
        let fb = p.c_y_ns_per_m * (dyw1 - dyb)
            + p.k_y_n_per_m * (yw1 - yb)
            + p.c_y_ns_per_m * (dyw2 - dyb)
            + p.k_y_n_per_m * (yw2 - yb)
            - p.c_sy_ns_per_m * (dyb - dycb)
            - p.k_sy_n_per_m * (yb - ycb)
            + p.m_b_kg * v * v * kap
            - p.m_b_kg * g * phi;
        let mb = lw * (p.c_y_ns_per_m * (dyw1 - dyw2) + p.k_y_n_per_m * (yw1 - yw2))
            - 2.0 * lw * lw * (p.c_y_ns_per_m * dpb + p.k_y_n_per_m * pb)
            + p.k_x_n_per_m * lb * lb * (pw1 - pb)
            + p.c_x_ns_per_m * lb * lb * (dpw1 - dpb)
            + p.k_x_n_per_m * lb * lb * (pw2 - pb)
            + p.c_x_ns_per_m * lb * lb * (dpw2 - dpb)
            - p.c_yaw_ns_per_m * p.l_c_m * p.l_c_m * dpb;
        let fc =
            p.c_sy_ns_per_m * (dyb - dycb) + p.k_sy_n_per_m * (yb - ycb) + p.m_cb_kg * v * v * kap
                - p.m_cb_kg * g * phi;
        [
            a1,
            dyw1,
            e1,
            dpw1,
            a2,
            dyw2,
            e2,
            dpw2,
            fb / p.m_b_kg,
            dyb,
            mb / p.i_b_kg_m2,
            dpb,
            fc / p.m_cb_kg,
            dycb,
            0.0,
            0.0,
        ]
    }

    #[test]
    fn matrices_reproduce_the_equations_term_by_term() {
        let p = params();
        let (v, lam) = (61.3, [0.21, 0.083]);
        let a = state_matrix(&p, v, lam).unwrap();
        let b = irregularity_input_matrix(&p, v, lam).unwrap();
        // A pseudo-random state (fixed, no RNG needed).
        let mut x = [0.0; 16];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = ((i as f64 * 1.7 + 0.3).sin()) * [1e-2, 1e-3, 1e-2, 1e-3][i % 4];
        }
        x[14] = 3.1e-4;
        x[15] = -0.07;
        let yirr = [1.3e-3, -0.4e-3];
        let want = rhs_by_hand(&p, v, lam, &x, yirr);
        for r in 0..16 {
            let mut got = 0.0;
            for c in 0..16 {
                got += a[(r, c)] * x[c];
            }
            got += b[(r, 0)] * yirr[0] + b[(r, 1)] * yirr[1];
            let scale = want[r].abs().max(1e-9);
            assert!(
                (got - want[r]).abs() < 1e-10 * scale.max(1.0),
                "row {r}: {got} vs {}",
                want[r]
            );
        }
    }

    #[test]
    fn static_solution_is_an_equilibrium_of_the_hand_written_equations() {
        let p = params();
        let (v, lam) = (250.0 / 3.6, [0.178, 0.178]);
        let kappa = 1.0 / 2850.0;
        let phi = (160.0_f64 / 1500.0).asin();
        let x = static_solution(&p, v, lam, kappa, phi, [0.0, 0.0]).unwrap();
        let f = rhs_by_hand(&p, v, lam, &x, [0.0, 0.0]);
        // Accelerations of the order of 1e-12 of the centrifugal term.
        for (r, fr) in f.iter().enumerate() {
            assert!(fr.abs() < 1e-9, "row {r}: {fr}");
        }
        // Global balance: the lateral creep forces carry the whole
        // uncompensated centrifugal force of the half vehicle.
        let creep_y: f64 = [(0usize, 1usize, 2usize, 3usize), (4, 5, 6, 7)]
            .iter()
            .map(|&(dy, _, dp, ps)| {
                -(2.0 * p.f22_n / v) * (x[dy] - v * x[ps]) - 2.0 * p.f23_nm / v * x[dp]
            })
            .sum();
        let m_tot = 2.0 * p.m_w_kg + p.m_b_kg + p.m_cb_kg;
        let want = -m_tot * (v * v * kappa - p.g_mps2 * phi);
        assert!(
            ((creep_y - want) / want).abs() < 1e-9,
            "{creep_y} vs {want}"
        );
        // Carbody: secondary spring carries its uncompensated force.
        let dy = x[State::YB.index()] - x[State::YCB.index()];
        assert!((p.k_sy_n_per_m * dy + p.m_cb_kg * (v * v * kappa - p.g_mps2 * phi)).abs() < 1e-6);
    }

    #[test]
    fn uniform_alignment_offset_shifts_the_wheelsets_with_the_rails() {
        // On tangent track a constant offset of both rails by d is followed by
        // the whole vehicle: y = d everywhere, no yaw.
        let p = params();
        let d = 2.5e-3;
        let x = static_solution(&p, 50.0, [0.15, 0.3], 0.0, 0.0, [d, d]).unwrap();
        for s in [State::YW1, State::YW2, State::YB, State::YCB] {
            assert!((x[s.index()] - d).abs() < 1e-12, "{s:?}");
        }
        for s in [State::PSIW1, State::PSIW2, State::PSIB] {
            assert!(x[s.index()].abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn bad_inputs_are_reported() {
        let p = params();
        assert!(state_matrix(&p, 0.0, [0.1, 0.1]).is_err());
        assert!(state_matrix(&p, 10.0, [f64::NAN, 0.1]).is_err());
        let mut small = Mat::<f64>::zeros(14, 14);
        let e = state_matrix_into(&p, 10.0, [0.1, 0.1], small.as_mut()).unwrap_err();
        assert!(matches!(e, RailError::InvalidParameter { ref field, .. } if field == "a"));
        let e = static_solution(&p, 10.0, [0.0, 0.0], 1e-3, 0.0, [0.0; 2]).unwrap_err();
        assert!(matches!(e, RailError::Numerical { .. }), "{e:?}");
    }
}
