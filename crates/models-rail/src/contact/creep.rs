//! Hertz contact at one wheel-rail contact point and Kalker's linear creep
//! coefficients f11, f22, f23.
//!
//! The vehicle model (DESIGN.md §3) needs the longitudinal, lateral and
//! lateral/spin creep coefficients of one wheel-rail contact:
//!
//! ```text
//! f11 = G a b C11,   f22 = G a b C22,   f23 = G (a b)^{3/2} C23
//! ```
//!
//! with G the shear modulus, a the semi-axis of the contact ellipse in the
//! rolling direction, b the lateral semi-axis, and C11, C22, C23 Kalker's
//! dimensionless coefficients of the linear theory of rolling contact, a
//! function of a/b and Poisson's ratio. The semi-axes come from Hertz's theory
//! of two elastic bodies with locally quadratic surfaces.
//!
//! # Hertz's solution
//!
//! The undeformed gap between the bodies near the contact point is
//! `h(x, y) = A x² + B y²` with
//!
//! ```text
//! A = ½ (1/r_w)                 rolling direction (the rail is straight)
//! B = ½ (1/R_w,y + 1/R_r,y)     lateral direction
//! ```
//!
//! (radii signed: positive convex, negative concave). With both A, B > 0 the
//! contact area is an ellipse. Following Johnson, *Contact Mechanics* (1985),
//! §4.2, Eqs. 4.39–4.41, let the major semi-axis lie along the direction of the
//! smaller relative curvature and e² = 1 − (minor/major)²; then
//!
//! ```text
//! B_large / A_small = [E(e)/(1 − e²) − K(e)] / [K(e) − E(e)]
//! major³           = 3 N [K(e) − E(e)] / (2π E* e² A_small)
//! ```
//!
//! with K, E the complete elliptic integrals of the first and second kind and
//! E* = E / (2 (1 − ν²)) for two bodies of the same material. The elliptic
//! integrals are computed by the arithmetic-geometric mean, which also gives
//! K − E without cancellation (see [`elliptic_k_and_defect`]).
//!
//! # Kalker's table
//!
//! The coefficients Cij are those of J. J. Kalker, *On the rolling contact of
//! two elastic bodies in the presence of dry friction*, doctoral thesis, Delft
//! University of Technology, 1967, tabulated again as Table E.3 of J. J.
//! Kalker, *Three-dimensional elastic bodies in rolling contact*, Kluwer, 1990,
//! and reproduced in Garg & Dukkipati, *Dynamics of Railway Vehicle Systems*
//! (1984), and Iwnicki (ed.), *Handbook of Railway Vehicle Dynamics* (2006),
//! chapter 4. The table gives the coefficients for Poisson's ratio 0, 0.25 and
//! 0.5 at a/b = 0.1 … 1 and b/a = 1 … 0.1.
//!
//! One entry needs a remark: C23 at a/b = 0.8, ν = 0.25 is 1.25 (the column
//! runs 1.03, 1.14, **1.25**, 1.36, 1.47, rising by 0.11 per row as its
//! neighbours do); some electronic transcriptions carry 1.15, a typing error.
//!
//! Between rows the coefficients are interpolated linearly in the ratio;
//! between the Poisson columns quadratically (Lagrange through the three
//! columns) in 1/C, which is exact for the 1/(1 − ν) dependence that C11
//! shows for slender ellipses. Outside 0.1 ≤ a/b ≤ 10 the table has nothing to
//! say and an error is returned rather than an extrapolation.

use serde::{Deserialize, Serialize};

use crate::error::{RailError, Result};

/// Standard gravity used for the static wheel load (DESIGN.md §6), m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// Static vertical load of one wheel of the DESIGN.md §6 vehicle, in newtons:
/// (32000 kg carbody + 2 × 2615 kg bogie frames) / 8 wheels + 1813 kg / 2
/// (half a wheelset), times g = 9.81 m/s². About 54.5 kN.
pub const DEFAULT_STATIC_WHEEL_LOAD_N: f64 =
    ((32000.0 + 2.0 * 2615.0) / 8.0 + 1813.0 / 2.0) * GRAVITY_MPS2;

/// Young's modulus of wheel and rail steel, Pa.
pub const STEEL_YOUNGS_MODULUS_PA: f64 = 210.0e9;

/// Poisson's ratio of wheel and rail steel.
pub const STEEL_POISSON_RATIO: f64 = 0.3;

/// Lateral coordinate of the nominal contact point on the S1002 wheel, mm from
/// the taping line (positive towards the field side).
///
/// This is the rigid contact point of the centred wheelset on 60E1 rails
/// inclined 1:40 at gauge 1435 mm (the contact solution of
/// [`crate::contact`] at y = 0); there the tread's slope equals the rail's,
/// about 0.0244.
pub const NOMINAL_S1002_CONTACT_S_MM: f64 = 3.226;

/// Transverse radius of the S1002 tread at [`NOMINAL_S1002_CONTACT_S_MM`], m.
///
/// Negative: the tread is concave across the wheel (its radius increase F(S)
/// of DESIGN.md §4 has F'' > 0). Value: 1/κ with κ = F''/(1 + F'²)^{3/2}
/// evaluated on the S1002 polynomial, F'' = 2.5841e-3 /mm, F' = −0.02436.
pub const NOMINAL_S1002_TRANSVERSE_RADIUS_M: f64 = -0.38733;

/// Crown radius of the 60E1 rail head (the R300 arc), m. The nominal contact
/// point lies on it (0.19 mm from the rail's centre line).
pub const RAIL_60E1_CROWN_RADIUS_M: f64 = 0.300;

/// Nominal rolling radius of the DESIGN.md §6 wheelset, m.
pub const NOMINAL_ROLLING_RADIUS_M: f64 = 0.46;

/// Everything Hertz's theory needs to know about one wheel-rail contact.
///
/// Radii are signed: **positive when the surface is convex** (its centre of
/// curvature lies inside the body), **negative when concave**, and
/// `f64::INFINITY` for a straight generator (a cylindrical wheel, a flat rail
/// head). The rail is taken as straight in the rolling direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HertzContactInput {
    /// Normal load on the contact, N (> 0).
    pub wheel_load_n: f64,
    /// Wheel rolling radius at the contact point, m (> 0).
    pub rolling_radius_m: f64,
    /// Radius of the wheel profile across the wheel at the contact point, m;
    /// negative = concave (a hollow tread such as S1002 near its taping line).
    pub wheel_transverse_radius_m: f64,
    /// Radius of the rail head profile at the contact point, m; positive =
    /// convex (the crown).
    pub rail_transverse_radius_m: f64,
    /// Young's modulus of both bodies, Pa.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio of both bodies, 0 ≤ ν ≤ 0.5.
    pub poisson_ratio: f64,
}

impl HertzContactInput {
    /// The nominal contact of the default vehicle: S1002 wheel on a 60E1 rail
    /// inclined 1:40, gauge 1435 mm, wheelset centred; static wheel load
    /// [`DEFAULT_STATIC_WHEEL_LOAD_N`], rolling radius 0.46 m, steel
    /// (E = 210 GPa, ν = 0.3).
    ///
    /// ```
    /// use models_rail::contact::creep::HertzContactInput;
    /// let nominal = HertzContactInput::nominal_s1002_60e1();
    /// assert!(nominal.wheel_transverse_radius_m < 0.0); // concave tread
    /// assert!((nominal.wheel_load_n - 54_546.0).abs() < 1.0);
    /// ```
    pub fn nominal_s1002_60e1() -> HertzContactInput {
        HertzContactInput {
            wheel_load_n: DEFAULT_STATIC_WHEEL_LOAD_N,
            rolling_radius_m: NOMINAL_ROLLING_RADIUS_M,
            wheel_transverse_radius_m: NOMINAL_S1002_TRANSVERSE_RADIUS_M,
            rail_transverse_radius_m: RAIL_60E1_CROWN_RADIUS_M,
            youngs_modulus_pa: STEEL_YOUNGS_MODULUS_PA,
            poisson_ratio: STEEL_POISSON_RATIO,
        }
    }

    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        positive_finite("hertz.wheel_load_n", self.wheel_load_n)?;
        positive_finite("hertz.rolling_radius_m", self.rolling_radius_m)?;
        nonzero_radius(
            "hertz.wheel_transverse_radius_m",
            self.wheel_transverse_radius_m,
        )?;
        nonzero_radius(
            "hertz.rail_transverse_radius_m",
            self.rail_transverse_radius_m,
        )?;
        positive_finite("hertz.youngs_modulus_pa", self.youngs_modulus_pa)?;
        if !(0.0..=0.5).contains(&self.poisson_ratio) {
            return Err(RailError::invalid(
                "hertz.poisson_ratio",
                format!("must lie in [0, 0.5], got {}", self.poisson_ratio),
            ));
        }
        Ok(())
    }
}

fn positive_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(RailError::invalid(
            field,
            format!("must be positive and finite, got {value}"),
        ))
    }
}

fn nonzero_radius(field: &str, value: f64) -> Result<()> {
    if value.is_nan() || value == 0.0 {
        Err(RailError::invalid(
            field,
            format!("must be a nonzero radius (±inf for straight), got {value}"),
        ))
    } else {
        Ok(())
    }
}

/// Hertz's solution for one contact: the contact ellipse and its pressure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HertzContact {
    /// Semi-axis of the contact ellipse in the rolling direction (x), m.
    pub a_m: f64,
    /// Semi-axis of the contact ellipse across the rail (y), m.
    pub b_m: f64,
    /// Peak contact pressure p0 = 3N / (2π a b), Pa.
    pub max_pressure_pa: f64,
    /// Relative curvature in the rolling direction, A = ½ (1/r_w), 1/m.
    pub curvature_a_per_m: f64,
    /// Relative curvature across the rail, B = ½ (1/R_w,y + 1/R_r,y), 1/m.
    pub curvature_b_per_m: f64,
    /// Contact modulus E* = E / (2(1 − ν²)), Pa.
    pub contact_modulus_pa: f64,
}

impl HertzContact {
    /// Solves Hertz's problem for `input`.
    ///
    /// Fails with [`RailError::InvalidParameter`] for invalid input or when
    /// the relative curvatures are not both positive (a concave wheel that
    /// is more curved than the rail: the contact is conformal, not Hertzian).
    ///
    /// ```
    /// use models_rail::contact::creep::{HertzContact, HertzContactInput};
    /// // Crossed cylinders of equal radius R behave like a sphere on a
    /// // plane: circular contact, a³ = 3 N R / (4 E*).
    /// let input = HertzContactInput {
    ///     wheel_load_n: 50e3,
    ///     rolling_radius_m: 0.46,
    ///     wheel_transverse_radius_m: f64::INFINITY,
    ///     rail_transverse_radius_m: 0.46,
    ///     youngs_modulus_pa: 210e9,
    ///     poisson_ratio: 0.3,
    /// };
    /// let hertz = HertzContact::solve(&input)?;
    /// let e_star: f64 = 210e9 / (2.0 * (1.0 - 0.09));
    /// let a = (3.0 * 50e3 * 0.46 / (4.0 * e_star)).cbrt();
    /// assert!((hertz.a_m - a).abs() < 1e-9 && (hertz.b_m - a).abs() < 1e-9);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn solve(input: &HertzContactInput) -> Result<HertzContact> {
        input.validate()?;
        let e_star = input.youngs_modulus_pa / (2.0 * (1.0 - input.poisson_ratio.powi(2)));
        let curv_a = 0.5 / input.rolling_radius_m;
        let curv_b =
            0.5 * (1.0 / input.wheel_transverse_radius_m + 1.0 / input.rail_transverse_radius_m);
        if curv_b.is_nan() || curv_b <= 0.0 {
            return Err(RailError::invalid(
                "hertz.wheel_transverse_radius_m",
                format!(
                    "relative lateral curvature 1/R_w + 1/R_r = {:.4} 1/m is not positive: \
                     the concave wheel is more curved than the rail (conformal, non-Hertzian contact)",
                    2.0 * curv_b
                ),
            ));
        }
        let (major_m, minor_m) = ellipse_semi_axes(input.wheel_load_n, e_star, curv_a, curv_b)?;
        // The major axis lies along the direction of the smaller curvature.
        let (a_m, b_m) = if curv_a <= curv_b {
            (major_m, minor_m)
        } else {
            (minor_m, major_m)
        };
        Ok(HertzContact {
            a_m,
            b_m,
            max_pressure_pa: 3.0 * input.wheel_load_n / (2.0 * std::f64::consts::PI * a_m * b_m),
            curvature_a_per_m: curv_a,
            curvature_b_per_m: curv_b,
            contact_modulus_pa: e_star,
        })
    }
}

/// Semi-axes (major, minor) of the Hertz ellipse for load `n`, contact modulus
/// `e_star` and the two relative curvatures (Johnson 1985, Eqs. 4.39–4.41).
fn ellipse_semi_axes(n: f64, e_star: f64, curv_1: f64, curv_2: f64) -> Result<(f64, f64)> {
    let (small, large) = if curv_1 <= curv_2 {
        (curv_1, curv_2)
    } else {
        (curv_2, curv_1)
    };
    let ratio = large / small;
    if ratio - 1.0 < 1e-12 {
        // Circular contact: a³ = 3 N R / (4 E*) with 1/R = 2A.
        let a = (3.0 * n / (8.0 * e_star * small)).cbrt();
        return Ok((a, a));
    }
    let m = eccentricity_squared(ratio)?;
    let (k, defect) = elliptic_k_and_defect(m);
    // K − E = K·defect; major³ = 3N (K − E) / (2π E* e² A_small).
    let major3 = 3.0 * n * k * defect / (2.0 * std::f64::consts::PI * e_star * m * small);
    let major = major3.cbrt();
    Ok((major, major * (1.0 - m).sqrt()))
}

/// Solves B/A = [E/(1 − m) − K] / (K − E) for m = e² by bisection.
///
/// With E = K(1 − D) (D the defect of [`elliptic_k_and_defect`]) the ratio is
/// (m − D) / ((1 − m) D), free of cancellation for small m.
fn eccentricity_squared(ratio: f64) -> Result<f64> {
    let ratio_of = |m: f64| {
        let (_, d) = elliptic_k_and_defect(m);
        (m - d) / ((1.0 - m) * d)
    };
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    // The ratio grows monotonically from 1 (m → 0) to ∞ (m → 1); 1 − 1e-15
    // corresponds to a/b ≈ 3e-8, far beyond any wheel-rail contact.
    if ratio_of(1.0 - 1e-15) < ratio {
        return Err(RailError::Numerical {
            context: "Hertz contact ellipse".into(),
            message: format!("curvature ratio {ratio:e} beyond the solvable range"),
        });
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if ratio_of(mid) < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Complete elliptic integral of the first kind K(m) and the "defect"
/// D(m) = 1 − E(m)/K(m), for parameter m = k² in [0, 1).
///
/// Arithmetic-geometric mean (Abramowitz & Stegun 17.6): a₀ = 1,
/// b₀ = √(1 − m), c₀ = √m; K = π / (2 a_∞) and E = K (1 − Σ 2^{n−1} c_n²).
/// The sum is D itself, so K − E = K·D is obtained without cancellation.
pub fn elliptic_k_and_defect(m: f64) -> (f64, f64) {
    let mut a = 1.0_f64;
    let mut b = (1.0 - m).sqrt();
    let mut defect = 0.5 * m;
    let mut weight = 0.5_f64;
    for _ in 0..64 {
        let c = 0.5 * (a - b);
        let next_a = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = next_a;
        weight *= 2.0;
        let term = weight * c * c;
        defect += term;
        if term <= 1e-17 * defect.max(f64::MIN_POSITIVE) {
            break;
        }
    }
    (std::f64::consts::PI / (2.0 * a), defect)
}

/// Kalker's dimensionless creep coefficients for one contact ellipse.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KalkerCoefficients {
    /// Longitudinal coefficient C11.
    pub c11: f64,
    /// Lateral coefficient C22.
    pub c22: f64,
    /// Lateral/spin coupling coefficient C23 (= −C32).
    pub c23: f64,
}

/// One row of Kalker's table: [C11, C22, C23] × [ν = 0, 0.25, 0.5].
type KalkerRow = [[f64; 3]; 3];

/// Kalker 1990, Table E.3, part a/b ≤ 1: rows a/b = 0.1, 0.2, …, 1.0.
// 3.14 is a table value, not π.
#[allow(clippy::approx_constant)]
#[rustfmt::skip]
const KALKER_A_LT_B: [KalkerRow; 10] = [
    [[2.51, 3.31, 4.85], [2.51, 2.52, 2.53], [0.334, 0.473, 0.731]],
    [[2.59, 3.37, 4.81], [2.59, 2.63, 2.66], [0.483, 0.603, 0.809]],
    [[2.68, 3.44, 4.80], [2.68, 2.75, 2.81], [0.607, 0.715, 0.889]],
    [[2.78, 3.53, 4.82], [2.78, 2.88, 2.98], [0.720, 0.823, 0.977]],
    [[2.88, 3.62, 4.83], [2.88, 3.01, 3.14], [0.827, 0.929, 1.07]],
    [[2.98, 3.72, 4.91], [2.98, 3.14, 3.31], [0.930, 1.03, 1.18]],
    [[3.09, 3.81, 4.97], [3.09, 3.28, 3.48], [1.03, 1.14, 1.29]],
    [[3.19, 3.91, 5.05], [3.19, 3.41, 3.65], [1.13, 1.25, 1.40]],
    [[3.29, 4.01, 5.12], [3.29, 3.54, 3.82], [1.23, 1.36, 1.51]],
    [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]],
];

/// Kalker 1990, Table E.3, part b/a ≤ 1: rows b/a = 0.1, 0.2, …, 1.0.
#[rustfmt::skip]
const KALKER_A_GT_B: [KalkerRow; 10] = [
    [[10.7, 11.7, 12.9], [10.7, 12.8, 16.0], [12.2, 14.6, 18.0]],
    [[6.96, 7.78, 8.82], [6.96, 8.14, 9.79], [5.72, 6.63, 7.89]],
    [[5.57, 6.34, 7.34], [5.57, 6.40, 7.51], [3.79, 4.32, 5.01]],
    [[4.84, 5.57, 6.57], [4.84, 5.48, 6.31], [2.88, 3.24, 3.70]],
    [[4.37, 5.10, 6.11], [4.37, 4.90, 5.56], [2.35, 2.62, 2.96]],
    [[4.06, 4.78, 5.80], [4.06, 4.50, 5.04], [2.01, 2.23, 2.50]],
    [[3.82, 4.54, 5.58], [3.82, 4.21, 4.67], [1.76, 1.95, 2.18]],
    [[3.65, 4.36, 5.42], [3.65, 3.99, 4.39], [1.58, 1.75, 1.94]],
    [[3.51, 4.22, 5.30], [3.51, 3.81, 4.16], [1.44, 1.59, 1.77]],
    [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]],
];

impl KalkerCoefficients {
    /// Kalker's C11, C22, C23 for semi-axis ratio `a_over_b` (a in the
    /// rolling direction) and Poisson's ratio `poisson_ratio`.
    ///
    /// Valid for 0.1 ≤ a/b ≤ 10 and 0 ≤ ν ≤ 0.5; outside, an error.
    ///
    /// ```
    /// use models_rail::contact::creep::KalkerCoefficients;
    /// let c = KalkerCoefficients::interpolate(0.5, 0.25)?; // a table entry
    /// assert!((c.c11 - 3.62).abs() < 1e-12 && (c.c22 - 3.01).abs() < 1e-12);
    /// assert!((c.c23 - 0.929).abs() < 1e-12);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn interpolate(a_over_b: f64, poisson_ratio: f64) -> Result<KalkerCoefficients> {
        if !(a_over_b.is_finite() && (0.1 - 1e-12..=10.0 + 1e-9).contains(&a_over_b)) {
            return Err(RailError::invalid(
                "kalker.a_over_b",
                format!("{a_over_b} outside Kalker's table (0.1 ≤ a/b ≤ 10)"),
            ));
        }
        if !(0.0..=0.5).contains(&poisson_ratio) {
            return Err(RailError::invalid(
                "kalker.poisson_ratio",
                format!("{poisson_ratio} outside Kalker's table (0 ≤ ν ≤ 0.5)"),
            ));
        }
        let (table, g) = if a_over_b <= 1.0 {
            (&KALKER_A_LT_B, a_over_b)
        } else {
            (&KALKER_A_GT_B, 1.0 / a_over_b)
        };
        // Rows at g = 0.1, 0.2, ... 1.0; linear between neighbouring rows.
        let pos = (g * 10.0 - 1.0).clamp(0.0, 9.0);
        let lower = (pos.floor() as usize).min(8);
        let t = pos - lower as f64;
        let mut out = [0.0; 3];
        for (coef, value) in out.iter_mut().enumerate() {
            let mut by_nu = [0.0; 3];
            for (nu_col, v) in by_nu.iter_mut().enumerate() {
                *v = (1.0 - t) * table[lower][coef][nu_col] + t * table[lower + 1][coef][nu_col];
            }
            *value = interpolate_in_poisson(by_nu, poisson_ratio);
        }
        Ok(KalkerCoefficients {
            c11: out[0],
            c22: out[1],
            c23: out[2],
        })
    }
}

/// Quadratic Lagrange interpolation of 1/C through the columns ν = 0, ¼, ½.
fn interpolate_in_poisson(c_at: [f64; 3], nu: f64) -> f64 {
    const NODES: [f64; 3] = [0.0, 0.25, 0.5];
    let mut inv = 0.0;
    for (i, (&node_i, &c_i)) in NODES.iter().zip(&c_at).enumerate() {
        let basis: f64 = NODES
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, &node_j)| (nu - node_j) / (node_i - node_j))
            .product();
        inv += basis / c_i;
    }
    1.0 / inv
}

/// Kalker's linear creep coefficients of one wheel-rail contact.
///
/// Sign convention of the force laws they enter (Kalker's linear theory, as
/// in DESIGN.md §3): `F_x = −f11 ξ_x`, `F_y = −f22 ξ_y − f23 ξ_sp`,
/// with ξ the creepages and ξ_sp the spin creepage in 1/m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CreepCoefficients {
    /// Longitudinal creep coefficient f11 = G a b C11, N.
    pub f11_n: f64,
    /// Lateral creep coefficient f22 = G a b C22, N.
    pub f22_n: f64,
    /// Lateral/spin creep coefficient f23 = G (ab)^{3/2} C23, N·m.
    pub f23_nm: f64,
}

impl CreepCoefficients {
    /// Hertz contact for `contact`, then Kalker's coefficients for its a/b,
    /// with the shear modulus G = E / (2(1 + ν)).
    ///
    /// ```
    /// use models_rail::contact::creep::{CreepCoefficients, HertzContactInput};
    /// let f = CreepCoefficients::from_hertz_kalker(&HertzContactInput::nominal_s1002_60e1())?;
    /// assert!(f.f11_n > 5e6 && f.f11_n < 20e6);   // order 10 MN
    /// assert!(f.f23_nm > 1e3 && f.f23_nm < 30e3); // order 10 kN·m
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn from_hertz_kalker(contact: &HertzContactInput) -> Result<CreepCoefficients> {
        let hertz = HertzContact::solve(contact)?;
        let c = KalkerCoefficients::interpolate(hertz.a_m / hertz.b_m, contact.poisson_ratio)?;
        let g = contact.youngs_modulus_pa / (2.0 * (1.0 + contact.poisson_ratio));
        let ab = hertz.a_m * hertz.b_m;
        Ok(CreepCoefficients {
            f11_n: g * ab * c.c11,
            f22_n: g * ab * c.c22,
            f23_nm: g * ab.powf(1.5) * c.c23,
        })
    }
}

/// The creep coefficients of the default vehicle's nominal contact:
/// `CreepCoefficients::from_hertz_kalker(&HertzContactInput::nominal_s1002_60e1())`.
///
/// ```
/// let f = models_rail::contact::creep::nominal_creep_coefficients()?;
/// assert!(f.f22_n > 0.0);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn nominal_creep_coefficients() -> Result<CreepCoefficients> {
    CreepCoefficients::from_hertz_kalker(&HertzContactInput::nominal_s1002_60e1())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel(load: f64, rw: f64, rwy: f64, rry: f64) -> HertzContactInput {
        HertzContactInput {
            wheel_load_n: load,
            rolling_radius_m: rw,
            wheel_transverse_radius_m: rwy,
            rail_transverse_radius_m: rry,
            youngs_modulus_pa: 210e9,
            poisson_ratio: 0.3,
        }
    }

    #[test]
    fn elliptic_integrals_match_closed_forms() {
        // K(0) = E(0) = π/2; K(1/2) = Γ(1/4)² / (4√π) = 1.854074677301372.
        let (k0, d0) = elliptic_k_and_defect(0.0);
        assert!((k0 - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && d0 == 0.0);
        let (k, d) = elliptic_k_and_defect(0.5);
        assert!((k - 1.854_074_677_301_372).abs() < 1e-13);
        // E(1/2) = 1.350643881047675 (A&S Table 17.1).
        assert!((k * (1.0 - d) - 1.350_643_881_047_675).abs() < 1e-13);
    }

    #[test]
    fn equal_curvatures_give_circular_contact() {
        // Crossed cylinders, both of radius R: a = (3 N R / (4 E*))^{1/3}.
        let r = 0.46;
        let n = 80e3;
        let hertz = HertzContact::solve(&steel(n, r, f64::INFINITY, r)).unwrap();
        let e_star = 210e9 / (2.0 * (1.0 - 0.3_f64.powi(2)));
        let a = (3.0 * n * r / (4.0 * e_star)).cbrt();
        assert!((hertz.a_m - a).abs() < 1e-12 * 1e3, "{} vs {a}", hertz.a_m);
        assert!((hertz.b_m - a).abs() < 1e-12 * 1e3);
        let p0 = 3.0 * n / (2.0 * std::f64::consts::PI * a * a);
        assert!((hertz.max_pressure_pa / p0 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn elliptic_contact_matches_hertz_coefficient_table() {
        // Classical Hertz coefficients m, n (Timoshenko & Goodier, Theory of
        // Elasticity, 3rd ed., §140): major = m c, minor = n c with
        // c = (3N / (4 E* (A + B)))^{1/3} and cos θ = (B − A)/(A + B).
        // θ = 30°: m = 2.731, n = 0.4930;  θ = 60°: m = 1.486, n = 0.7171.
        for (theta_deg, m_tab, n_tab) in [(30.0_f64, 2.731, 0.4930), (60.0, 1.486, 0.7171)] {
            let cos_t = theta_deg.to_radians().cos();
            let (load, e_star) = (1e5, 1.0e11);
            // Choose A + B = 2 1/m: A = 1 − cos θ, B = 1 + cos θ (rolling dir. smaller).
            let (curv_a, curv_b) = (1.0 - cos_t, 1.0 + cos_t);
            let (major, minor) = ellipse_semi_axes(load, e_star, curv_a, curv_b).unwrap();
            let c = (3.0 * load / (4.0 * e_star * (curv_a + curv_b))).cbrt();
            assert!(
                (major / c - m_tab).abs() < 6e-4,
                "θ={theta_deg}: m={}",
                major / c
            );
            assert!(
                (minor / c - n_tab).abs() < 1e-4,
                "θ={theta_deg}: n={}",
                minor / c
            );
        }
    }

    #[test]
    fn kalker_reproduces_table_entries() {
        let close = |c: KalkerCoefficients, want: (f64, f64, f64)| {
            (c.c11 - want.0).abs() < 1e-12
                && (c.c22 - want.1).abs() < 1e-12
                && (c.c23 - want.2).abs() < 1e-12
        };
        let c = KalkerCoefficients::interpolate(0.2, 0.0).unwrap();
        assert!(close(c, (2.59, 2.59, 0.483)), "{c:?}");
        let c = KalkerCoefficients::interpolate(1.0, 0.5).unwrap();
        assert!(close(c, (5.20, 3.98, 1.63)), "{c:?}");
        let c = KalkerCoefficients::interpolate(0.8, 0.25).unwrap();
        assert!(close(c, (3.91, 3.41, 1.25)), "{c:?}");
        // b/a = 0.5, ν = 0.25.
        let c = KalkerCoefficients::interpolate(2.0, 0.25).unwrap();
        assert!(close(c, (5.10, 4.90, 2.62)), "{c:?}");
        // Halfway between rows a/b = 0.3 and 0.4 at ν = 0.25.
        let c = KalkerCoefficients::interpolate(0.35, 0.25).unwrap();
        assert!((c.c11 - 0.5 * (3.44 + 3.53)).abs() < 1e-12);
    }

    #[test]
    fn kalker_poisson_interpolation_follows_slender_limit() {
        // For slender ellipses C11 → π² / (4 (1 − ν)) (Kalker 1967); the
        // table's a/b = 0.1 row follows it within 2 % at every ν, and so does
        // the interpolation at ν = 0.3, which is between the columns.
        let limit = std::f64::consts::PI.powi(2) / (4.0 * 0.7);
        let c = KalkerCoefficients::interpolate(0.1, 0.3).unwrap();
        assert!((c.c11 / limit - 1.0).abs() < 0.02, "{} vs {limit}", c.c11);
        // ν = 0.3 lies between the ν = 0.25 and ν = 0.5 columns.
        assert!(c.c11 > 3.31 && c.c11 < 4.85);
    }

    #[test]
    fn kalker_rejects_out_of_table() {
        assert!(KalkerCoefficients::interpolate(0.05, 0.3).is_err());
        assert!(KalkerCoefficients::interpolate(11.0, 0.3).is_err());
        assert!(KalkerCoefficients::interpolate(0.5, 0.6).is_err());
        assert!(KalkerCoefficients::interpolate(f64::NAN, 0.3).is_err());
    }

    #[test]
    fn invalid_hertz_input_names_the_field() {
        let mut input = HertzContactInput::nominal_s1002_60e1();
        input.wheel_load_n = -1.0;
        let err = HertzContact::solve(&input).unwrap_err().to_string();
        assert!(err.contains("wheel_load_n"), "{err}");
        // A concave wheel more curved than the rail crown: conformal contact.
        let input = steel(50e3, 0.46, -0.25, 0.30);
        let err = HertzContact::solve(&input).unwrap_err().to_string();
        assert!(err.contains("conformal"), "{err}");
    }

    /// Complete elliptic integrals K(m), E(m) by composite Simpson quadrature
    /// of their definitions, ∫₀^{π/2} (1 − m sin²φ)^{∓1/2} dφ: a second
    /// method beside the arithmetic–geometric mean of the code.
    fn hand_elliptic_k_e(m: f64) -> (f64, f64) {
        let n = 4000;
        let h = std::f64::consts::FRAC_PI_2 / n as f64;
        let (mut k, mut e) = (0.0, 0.0);
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let s = 1.0 - m * (i as f64 * h).sin().powi(2);
            k += w / s.sqrt();
            e += w * s.sqrt();
        }
        (k * h / 3.0, e * h / 3.0)
    }

    /// Hertz's ellipse by hand (Timoshenko & Goodier, *Theory of
    /// Elasticity*, 3rd ed., §140): with relative curvatures A, B and
    /// e² = 1 − (minor/major)², the larger over the smaller curvature is
    /// [E/(1 − e²) − K] / (K − E), and
    /// major³ = 3 N (K − E) / (2π E* e² · smaller curvature).
    /// Returns (semi-axis along the larger curvature, along the smaller).
    fn hand_hertz_semi_axes(n: f64, e_star: f64, curv_x: f64, curv_y: f64) -> (f64, f64) {
        let (small, large) = (curv_x.min(curv_y), curv_x.max(curv_y));
        let (mut lo, mut hi) = (1e-9, 1.0 - 1e-9);
        for _ in 0..80 {
            let m = 0.5 * (lo + hi);
            let (k, e) = hand_elliptic_k_e(m);
            if (e / (1.0 - m) - k) / (k - e) < large / small {
                lo = m;
            } else {
                hi = m;
            }
        }
        let m = 0.5 * (lo + hi);
        let (k, e) = hand_elliptic_k_e(m);
        let major = (3.0 * n * (k - e) / (2.0 * std::f64::consts::PI * e_star * m * small)).cbrt();
        (major * (1.0 - m).sqrt(), major)
    }

    #[test]
    fn nominal_creep_coefficients_match_a_hand_hertz_kalker_calculation() {
        // The nominal contact, from first principles rather than the module's
        // constants. Wheel load: (32000 + 2·2615)/8 + 1813/2 = 5560.25 kg per
        // wheel, × 9.81 (DESIGN.md §6). Rolling radius 0.46 m. Wheel
        // transverse radius from the S1002 polynomial of DESIGN.md §4
        // (section B) at the rigid contact point S = 3.226 mm of the centred
        // wheelset on 1:40 rails: R = (1 + F'²)^{3/2} / F'' (concave).
        let load = 5560.25 * 9.81;
        let b = [
            0.0,
            -3.358537058e-02,
            1.565681624e-03,
            -2.810427944e-05,
            5.844240864e-08,
            -1.562379023e-08,
            5.309217349e-15,
            -5.957839843e-12,
            2.646656573e-13,
        ];
        let s: f64 = 3.226;
        let d1: f64 = (1..9).map(|k| k as f64 * b[k] * s.powi(k as i32 - 1)).sum();
        let d2: f64 = (2..9)
            .map(|k| (k * (k - 1)) as f64 * b[k] * s.powi(k as i32 - 2))
            .sum();
        let wheel_r = -(1.0 + d1 * d1).powf(1.5) / d2 * 1e-3; // m, concave
        assert!((wheel_r + 0.3873).abs() < 1e-4, "{wheel_r}");
        let rail_r = 0.300; // 60E1 crown (R300), DESIGN.md §4
        let (e_mod, nu) = (210e9, 0.3);
        let e_star = e_mod / (2.0 * (1.0 - nu * nu));
        let g = e_mod / (2.0 * (1.0 + nu));
        let curv_x = 0.5 / 0.46; // rolling direction
        let curv_y = 0.5 * (1.0 / wheel_r + 1.0 / rail_r); // across the rail
        // The rolling direction is the more curved one: a is the minor axis.
        let (a, b_axis) = hand_hertz_semi_axes(load, e_star, curv_x, curv_y);
        // Sanity of the hand method against the published Hertz table
        // (Timoshenko & Goodier §140): cos θ = (A − B)/(A + B) ≈ 0.486,
        // θ = 60.9°, between the rows θ = 60° (m = 1.486, n = 0.717) and
        // 65° (m = 1.378, n = 0.759); linear in θ: m = 1.467, n = 0.725.
        let c = (3.0 * load / (4.0 * e_star * (curv_x + curv_y))).cbrt();
        let theta = ((curv_x - curv_y) / (curv_x + curv_y)).acos().to_degrees();
        let t = (theta - 60.0) / 5.0;
        let (m_tab, n_tab) = (1.486 + t * (1.378 - 1.486), 0.717 + t * (0.759 - 0.717));
        assert!((b_axis / c / m_tab - 1.0).abs() < 0.003, "m {}", b_axis / c);
        assert!((a / c / n_tab - 1.0).abs() < 0.003, "n {}", a / c);
        let g_ratio = a / b_axis; // ≈ 0.494
        assert!((0.4..0.5).contains(&g_ratio), "a/b = {g_ratio}");

        // Kalker's coefficients: J. J. Kalker, *Three-dimensional elastic
        // bodies in rolling contact* (Kluwer, 1990), Table E.3 (the values of
        // his 1967 thesis; also Iwnicki, *Handbook of Railway Vehicle
        // Dynamics*, 2006, ch. 4), rows a/b = 0.4 and 0.5, columns
        // ν = 0, 0.25, 0.5:
        //   a/b = 0.4: C11 2.78 3.53 4.82 | C22 2.78 2.88 2.98 | C23 0.720 0.823 0.977
        //   a/b = 0.5: C11 2.88 3.62 4.83 | C22 2.88 3.01 3.14 | C23 0.827 0.929 1.07
        // Linear in a/b between the rows, then the quadratic through the
        // three ν columns in C itself (the code interpolates 1/C; the two
        // three-point rules agree within 0.3 % here, a two-column linear
        // rule would put C11 1.3 % higher). 3.14 is a table value, not π.
        #[allow(clippy::approx_constant)]
        #[rustfmt::skip]
        let rows = [
            [[2.78, 3.53, 4.82], [2.78, 2.88, 2.98], [0.720, 0.823, 0.977]],
            [[2.88, 3.62, 4.83], [2.88, 3.01, 3.14], [0.827, 0.929, 1.07]],
        ];
        let t = (g_ratio - 0.4) / 0.1;
        let lagrange = |v: [f64; 3]| {
            let nodes = [0.0, 0.25, 0.5];
            (0..3)
                .map(|i| {
                    let basis: f64 = (0..3)
                        .filter(|&j| j != i)
                        .map(|j| (nu - nodes[j]) / (nodes[i] - nodes[j]))
                        .product();
                    basis * v[i]
                })
                .sum::<f64>()
        };
        let coef =
            |k: usize| lagrange([0, 1, 2].map(|j| (1.0 - t) * rows[0][k][j] + t * rows[1][k][j]));
        let (c11, c22, c23) = (coef(0), coef(1), coef(2));
        let ab = a * b_axis;
        let f11 = g * ab * c11; // ≈ 12.73 MN
        let f22 = g * ab * c22; // ≈ 10.09 MN
        let f23 = g * ab.powf(1.5) * c23; // ≈ 20.30 kN m
        println!(
            "hand: a = {:.3} mm, b = {:.3} mm, C = {c11:.3}/{c22:.3}/{c23:.3}, \
             f11 = {f11:.4e} N, f22 = {f22:.4e} N, f23 = {f23:.4e} N m",
            a * 1e3,
            b_axis * 1e3
        );

        let f = nominal_creep_coefficients().unwrap();
        println!("code: {f:?}");
        for (what, got, want) in [
            ("f11", f.f11_n, f11),
            ("f22", f.f22_n, f22),
            ("f23", f.f23_nm, f23),
        ] {
            assert!(
                (got / want - 1.0).abs() < 0.01,
                "{what}: code {got:.5e} against the hand calculation {want:.5e}"
            );
        }
    }

    #[test]
    fn static_wheel_load_is_the_design_vehicle() {
        // (32000 + 5230)/8 + 906.5 = 5560.25 kg.
        assert!((DEFAULT_STATIC_WHEEL_LOAD_N - 5560.25 * 9.81).abs() < 1e-9);
    }
}
