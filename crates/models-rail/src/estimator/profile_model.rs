//! The estimator model for profiled (real, worn) wheels: the half vehicle
//! of [`ConicityModel`](super::ConicityModel) with the linear creep moment
//! `λ·(y_w − y_irr)` replaced by each wheelset's rolling-radius difference
//! function `Δr_i(y_w − y_irr)/2`, itself estimated, and with the nuisance
//! parameters that would otherwise bias it (DESIGN.md §3, "Profiled contact
//! in the estimator").
//!
//! # Parameterisation
//!
//! `Δr_i(y)` is piecewise linear on a uniform knot grid ([`KnotGrid`], by
//! default every 0.5 mm over ±6 mm, continued linearly beyond the end
//! knots), its values at the knots the parameters (in mm). The knot at
//! y = 0 is not a parameter: it is fixed at `Δr(0) = 0`, which defines the
//! estimator's lateral coordinate as the displacement from the wheelset's
//! rolling centre, where the rolling-radius difference vanishes. The
//! inertial sensors cannot tell where that centre lies relative to the
//! track centre (shifting the whole vehicle and `Δr` sideways together
//! changes no measurement), and EN 15302's `tanγe(ŷ)` and `Np` are defined
//! about that centre, so they do not depend on it (docs/estimator.md).
//!
//! # Equations (DESIGN.md §3 with profiled contact)
//!
//! For wheelset i with `y_rel = y_wi − y_irr,i`, creep scale μ (every
//! Kalker coefficient `f → μ f`), contact-angle ratio `c_γ = Δγ/Δr` and the
//! nominal axle load W:
//!
//! ```text
//! m_w ÿ_wi = [the linear model's lateral forces with μ f22, μ f23]
//!            − (W/2 − μ f23/r0) c_γ Δr_i(y_rel)                contact-angle force
//! I_w ψ̈_wi = −2 μ f11 (b0 Δr_i(y_rel)/(2 r0) + b0² ψ̇_wi/v − b0² κ)
//!            + s_Kx K_x l_b² (ψ_b − ψ_wi) + C_x l_b² (ψ̇_b − ψ̇_wi)
//! ```
//!
//! The contact-angle force is the truth simulator's
//! `(−W/2 + f23/r0) Δγ(y_rel)` (gravitational stiffness and the opposing
//! spin creep, `simulator::dynamics`) with `Δγ ≈ c_γ Δr`: for S1002 on 60E1
//! the ratio lies between 78 and 88 rad/m on the tread at 1:40 and 1:30
//! (docs/estimator.md), so one ratio per vehicle is a fair model, and
//! estimating it also covers wheels whose ratio differs (or a Δr-table truth
//! without contact angles, ratio 0). Optional relative scale factors of the
//! primary longitudinal and lateral stiffness and of the yaw damper
//! ([`Nuisance`]) multiply those terms wherever they appear (wheelset,
//! bogie and sensor rows alike).
//!
//! The accelerometers read the specific force (DESIGN.md §2): the wheelset
//! accelerometers therefore see the contact-angle force and μ, so the
//! measurement depends on θ here (`∂h/∂θ ≠ 0`), unlike in the linear model.

use std::cell::{Cell, Ref, RefCell};

use faer::{Mat, MatMut};
use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian, ContinuousProcess};
use kalman::{Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian, Result as KResult};

use super::model::{AlignmentModel, N_MEASUREMENTS, alignment_error_index};
use crate::vehicle::{N_INPUTS, N_STATES, State, VehicleParams, half_vehicle};
use crate::{RailError, Result};

const DYW: [usize; 2] = [State::DYW1 as usize, State::DYW2 as usize];
const YW: [usize; 2] = [State::YW1 as usize, State::YW2 as usize];
const DPSIW: [usize; 2] = [State::DPSIW1 as usize, State::DPSIW2 as usize];

/// A uniform knot grid for `Δr(y)` containing y = 0 (mm).
///
/// ```
/// use models_rail::estimator::profile_model::KnotGrid;
/// let g = KnotGrid::uniform(6.0, 0.5)?;
/// assert_eq!(g.len(), 25);
/// assert_eq!(g.zero_index(), 12);
/// let (k, w) = g.locate_mm(0.7);
/// assert_eq!(k, 13);
/// assert!((w - 0.4).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct KnotGrid {
    first_mm: f64,
    step_mm: f64,
    len: usize,
    zero: usize,
}

impl KnotGrid {
    /// Knots every `step_mm` over `±half_width_mm` (the half width a whole
    /// number of steps).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `0 < step_mm ≤ half_width_mm`,
    /// `half_width_mm / step_mm` is a whole number and the grid has at most
    /// 201 knots.
    pub fn uniform(half_width_mm: f64, step_mm: f64) -> Result<Self> {
        let ok = step_mm.is_finite() && step_mm > 0.0 && half_width_mm.is_finite();
        let halves = if ok {
            half_width_mm / step_mm
        } else {
            f64::NAN
        };
        if !(halves >= 1.0 && (halves - halves.round()).abs() < 1e-9 && halves <= 100.0) {
            return Err(RailError::invalid(
                "estimator.profile.knots",
                format!(
                    "need 0 < step ≤ half width, the half width a whole number (≤ 100) of steps; got ±{half_width_mm} mm every {step_mm} mm"
                ),
            ));
        }
        let halves = halves.round() as usize;
        Ok(Self {
            first_mm: -(halves as f64) * step_mm,
            step_mm,
            len: 2 * halves + 1,
            zero: halves,
        })
    }

    /// Number of knots.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the grid has no knots (never: at least three).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index of the knot at y = 0.
    pub fn zero_index(&self) -> usize {
        self.zero
    }

    /// Knot spacing (mm).
    pub fn step_mm(&self) -> f64 {
        self.step_mm
    }

    /// Position of knot `k` (mm).
    pub fn y_mm(&self, k: usize) -> f64 {
        self.first_mm + k as f64 * self.step_mm
    }

    /// The segment `[k, k+1]` that holds `y_mm` and the weight `w` of knot
    /// `k+1` (`Δr(y) = (1 − w) c_k + w c_{k+1}`); beyond the end knots the
    /// end segment, with `w` outside [0, 1] (linear continuation).
    #[inline]
    pub fn locate_mm(&self, y_mm: f64) -> (usize, f64) {
        let t = (y_mm - self.first_mm) / self.step_mm;
        let k = if t.is_nan() {
            0
        } else {
            (t.floor().max(0.0) as usize).min(self.len - 2)
        };
        (k, t - k as f64)
    }
}

/// A nuisance parameter of the profile model (a relative scale factor with
/// nominal value 1, except the contact-angle ratio).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Nuisance {
    /// μ: every Kalker creep coefficient is `μ f` (friction, contamination,
    /// wear; DESIGN.md §5: known to about ±30 %).
    CreepScale,
    /// `c_γ`, the contact-angle difference per rolling-radius difference,
    /// rad/mm (S1002/60E1: about 0.083).
    ContactAngleRatio,
    /// Scale of the primary longitudinal stiffness K_x.
    PrimaryLongitudinalStiffness,
    /// Scale of the primary lateral stiffness K_y.
    PrimaryLateralStiffness,
    /// Scale of the yaw damper C_yaw.
    YawDamper,
    /// Scale of the primary longitudinal damping C_x.
    PrimaryLongitudinalDamping,
    /// Scale of the primary lateral damping C_y.
    PrimaryLateralDamping,
    /// Scale of the secondary lateral stiffness K_sy.
    SecondaryLateralStiffness,
    /// Scale of the secondary lateral damping C_sy.
    SecondaryLateralDamping,
    /// Scale of the inverse wheelset mass 1/m_w (a factor s means a mass of
    /// m_w/s): every term of the wheelset lateral rows and sensors that is
    /// divided by m_w.
    WheelsetInverseMass,
    /// Scale of the inverse wheelset yaw inertia 1/I_w.
    WheelsetInverseYawInertia,
    /// Scale of the inverse bogie mass 1/m_b.
    BogieInverseMass,
    /// Scale of the inverse bogie yaw inertia 1/I_b.
    BogieInverseYawInertia,
    /// Scale of the inverse half-carbody mass 1/m_cb.
    CarbodyInverseMass,
}

impl Nuisance {
    /// The name used in configurations and reports.
    pub fn name(self) -> &'static str {
        match self {
            Nuisance::CreepScale => "creep_scale",
            Nuisance::ContactAngleRatio => "contact_angle_ratio_rad_per_mm",
            Nuisance::PrimaryLongitudinalStiffness => "primary_longitudinal_stiffness_scale",
            Nuisance::PrimaryLateralStiffness => "primary_lateral_stiffness_scale",
            Nuisance::YawDamper => "yaw_damper_scale",
            Nuisance::PrimaryLongitudinalDamping => "primary_longitudinal_damping_scale",
            Nuisance::PrimaryLateralDamping => "primary_lateral_damping_scale",
            Nuisance::SecondaryLateralStiffness => "secondary_lateral_stiffness_scale",
            Nuisance::SecondaryLateralDamping => "secondary_lateral_damping_scale",
            Nuisance::WheelsetInverseMass => "wheelset_inverse_mass_scale",
            Nuisance::WheelsetInverseYawInertia => "wheelset_inverse_yaw_inertia_scale",
            Nuisance::BogieInverseMass => "bogie_inverse_mass_scale",
            Nuisance::BogieInverseYawInertia => "bogie_inverse_yaw_inertia_scale",
            Nuisance::CarbodyInverseMass => "carbody_inverse_mass_scale",
        }
    }

    /// The vehicle with this factor's terms doubled (the linear matrices are
    /// linear in each of these parameters, and in each inverse mass, so the
    /// difference to the nominal matrices is the factor's part; a mass is
    /// halved to double its inverse); `None` for the contact-angle ratio,
    /// which enters only the nonlinear term.
    fn doubled(self, p: &VehicleParams) -> Option<VehicleParams> {
        let mut q = *p;
        match self {
            Nuisance::CreepScale => {
                q.f11_n *= 2.0;
                q.f22_n *= 2.0;
                q.f23_nm *= 2.0;
            }
            Nuisance::ContactAngleRatio => return None,
            Nuisance::PrimaryLongitudinalStiffness => q.k_x_n_per_m *= 2.0,
            Nuisance::PrimaryLateralStiffness => q.k_y_n_per_m *= 2.0,
            Nuisance::YawDamper => q.c_yaw_ns_per_m *= 2.0,
            Nuisance::PrimaryLongitudinalDamping => q.c_x_ns_per_m *= 2.0,
            Nuisance::PrimaryLateralDamping => q.c_y_ns_per_m *= 2.0,
            Nuisance::SecondaryLateralStiffness => q.k_sy_n_per_m *= 2.0,
            Nuisance::SecondaryLateralDamping => q.c_sy_ns_per_m *= 2.0,
            Nuisance::WheelsetInverseMass => q.m_w_kg *= 0.5,
            Nuisance::WheelsetInverseYawInertia => q.i_w_kg_m2 *= 0.5,
            Nuisance::BogieInverseMass => q.m_b_kg *= 0.5,
            Nuisance::BogieInverseYawInertia => q.i_b_kg_m2 *= 0.5,
            Nuisance::CarbodyInverseMass => q.m_cb_kg *= 0.5,
        }
        Some(q)
    }
}

/// Where each parameter sits in θ: the free knots of wheelset 1, those of
/// wheelset 2, then the nuisance parameters in the given order.
///
/// ```
/// use models_rail::estimator::profile_model::{KnotGrid, Nuisance, ProfileLayout};
/// let layout = ProfileLayout::new(KnotGrid::uniform(6.0, 0.5)?, vec![Nuisance::CreepScale])?;
/// assert_eq!(layout.param_count(), 2 * 24 + 1);
/// assert_eq!(layout.knot_param(0, 12), None); // the fixed knot at y = 0
/// assert_eq!(layout.knot_param(1, 13), Some(24 + 12));
/// assert_eq!(layout.nuisance_param(Nuisance::CreepScale), Some(48));
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileLayout {
    grid: KnotGrid,
    nuisance: Vec<Nuisance>,
    /// Whether the knot at y = 0 is fixed at Δr = 0 (not a parameter).
    fixed_centre: bool,
    /// Gaussian smoothing of the kinks of the piecewise-linear Δr (mm; 0:
    /// none), [`ProfileLayout::with_smoothing`].
    smoothing_mm: f64,
}

impl ProfileLayout {
    /// A layout.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for a nuisance parameter listed twice.
    pub fn new(grid: KnotGrid, nuisance: Vec<Nuisance>) -> Result<Self> {
        for (i, a) in nuisance.iter().enumerate() {
            if nuisance[..i].contains(a) {
                return Err(RailError::invalid(
                    "estimator.profile.nuisance",
                    format!("`{}` is listed twice", a.name()),
                ));
            }
        }
        Ok(Self {
            grid,
            nuisance,
            fixed_centre: true,
            smoothing_mm: 0.0,
        })
    }

    /// The same layout with every kink of the piecewise-linear Δr rounded
    /// by a Gaussian of standard deviation `sigma_mm` (the function convolved
    /// with `N(0, σ²)`): Δr and its slope are then smooth in y, so that the
    /// filter's linearisation does not switch between the slopes of
    /// neighbouring segments at a knot, and a contact jump is a steep but
    /// smooth rise (a real contact patch, several mm wide, smears it too).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `0 ≤ sigma_mm ≤` half the knot
    /// spacing.
    pub fn with_smoothing(mut self, sigma_mm: f64) -> Result<Self> {
        if !(sigma_mm.is_finite() && sigma_mm >= 0.0 && sigma_mm <= 0.5 * self.grid.step_mm()) {
            return Err(RailError::invalid(
                "estimator.profile.smoothing_mm",
                format!(
                    "must lie in 0…{} mm (half the knot spacing), got {sigma_mm}",
                    0.5 * self.grid.step_mm()
                ),
            ));
        }
        self.smoothing_mm = sigma_mm;
        Ok(self)
    }

    /// The same layout with the knot at y = 0 a parameter too (Δr(0) ≠ 0,
    /// as from unequal wheel radii); the lateral position must then be
    /// anchored otherwise ([`ProfileConicityModel::with_centring_rows`]).
    pub fn with_free_centre_knot(mut self) -> Self {
        self.fixed_centre = false;
        self
    }

    /// The knot grid.
    pub fn grid(&self) -> &KnotGrid {
        &self.grid
    }

    /// The nuisance parameters, in θ order.
    pub fn nuisance(&self) -> &[Nuisance] {
        &self.nuisance
    }

    /// Free knots per wheelset (all but the one at y = 0 if that is fixed).
    pub fn free_knots(&self) -> usize {
        self.grid.len() - usize::from(self.fixed_centre)
    }

    /// Length of θ.
    pub fn param_count(&self) -> usize {
        2 * self.free_knots() + self.nuisance.len()
    }

    /// The index in θ of knot `k` of wheelset `i` (0 or 1); `None` for the
    /// fixed knot at y = 0.
    #[inline]
    pub fn knot_param(&self, i: usize, k: usize) -> Option<usize> {
        let z = self.grid.zero_index();
        let base = i * self.free_knots();
        if !self.fixed_centre {
            return Some(base + k);
        }
        match k.cmp(&z) {
            std::cmp::Ordering::Less => Some(base + k),
            std::cmp::Ordering::Equal => None,
            std::cmp::Ordering::Greater => Some(base + k - 1),
        }
    }

    /// The index in θ of a nuisance parameter, if the layout has it.
    pub fn nuisance_param(&self, n: Nuisance) -> Option<usize> {
        self.nuisance
            .iter()
            .position(|&m| m == n)
            .map(|j| 2 * self.free_knots() + j)
    }

    /// The knot values of wheelset `i` (mm) from θ, the fixed knot included.
    pub fn knots_mm(&self, theta: &[f64], i: usize) -> Vec<f64> {
        (0..self.grid.len())
            .map(|k| self.knot_param(i, k).map_or(0.0, |j| theta[j]))
            .collect()
    }

    /// Knot `k` of wheelset `i` from θ (mm; the fixed knot 0).
    #[inline]
    fn knot_value(&self, theta: &[f64], i: usize, k: usize) -> f64 {
        self.knot_param(i, k).map_or(0.0, |j| theta[j])
    }

    /// `Δr_i(y)` (mm) at `y_mm`, its slope `dΔr/dy` and the weights of the
    /// knots it depends on.
    ///
    /// The piecewise-linear function is written as its first segment's line
    /// plus one ramp per interior knot, `Δr(y) = c₀ + s₀ (y − y₀) +
    /// Σ_j κ_j ramp(y − y_j)` with the kinks `κ_j = (c_{j+1} − 2c_j +
    /// c_{j−1})/h`; smoothing replaces each ramp by its convolution with
    /// `N(0, σ²)`, which differs from the ramp only within a few σ of the
    /// knot, so the value is the plain interpolation plus a bump per nearby
    /// kink.
    #[inline]
    fn delta_r(&self, theta: &[f64], i: usize, y_mm: f64) -> DeltaRAt {
        let (k, w) = self.grid.locate_mm(y_mm);
        let h = self.grid.step_mm();
        let c = |kk: usize| self.knot_value(theta, i, kk);
        let (c0, c1) = (c(k), c(k + 1));
        let mut at = DeltaRAt {
            value_mm: (1.0 - w) * c0 + w * c1,
            slope: (c1 - c0) / h,
            knots: [(0, 0.0, 0.0); MAX_ACTIVE_KNOTS],
            count: 0,
        };
        at.add(k, 1.0 - w, -1.0 / h);
        at.add(k + 1, w, 1.0 / h);
        let sigma = self.smoothing_mm;
        if sigma > 0.0 {
            // Interior kinks within 8σ: beyond, the bump and its slope are
            // below 1e-15 (a shorter reach shows as a step in Δr where a
            // kink enters it).
            let reach = 8.0 * sigma;
            let lo = self.grid.locate_mm(y_mm - reach).0.max(1);
            let hi = (self.grid.locate_mm(y_mm + reach).0 + 1).min(self.grid.len() - 2);
            for j in lo..=hi {
                let x = y_mm - self.grid.y_mm(j);
                if x.abs() >= reach {
                    continue;
                }
                let (bump, dbump) = smoothed_ramp_excess(x, sigma);
                let kink = (c(j + 1) - 2.0 * c(j) + c(j - 1)) / h;
                at.value_mm += kink * bump;
                at.slope += kink * dbump;
                for (kk, coef) in [(j - 1, 1.0), (j, -2.0), (j + 1, 1.0)] {
                    at.add(kk, coef * bump / h, coef * dbump / h);
                }
            }
        }
        at
    }
}

/// The most knots one value of the smoothed Δr depends on: with the
/// smoothing at most half the knot spacing, the kinks within 8σ of y lie
/// within 4 spacings, so at most 10 knots enter (2 of the segment, and the
/// neighbours of 8 kinks).
const MAX_ACTIVE_KNOTS: usize = 12;

/// `Δr` at one displacement ([`ProfileLayout::delta_r`]).
#[derive(Debug, Clone, Copy)]
struct DeltaRAt {
    value_mm: f64,
    /// dΔr/dy (mm/mm).
    slope: f64,
    /// (knot, ∂Δr/∂c_knot, ∂slope/∂c_knot) for the knots it depends on.
    knots: [(usize, f64, f64); MAX_ACTIVE_KNOTS],
    count: usize,
}

/// The last [`DeltaRAt`] of one wheelset and what it was computed from:
/// the displacement and the values of the knots it lists (it depends on
/// nothing else), so a call with the same bits of each returns it as is.
#[derive(Debug, Clone, Copy)]
struct DeltaRMemo {
    valid: bool,
    rel_mm: f64,
    knots_mm: [f64; MAX_ACTIVE_KNOTS],
    at: DeltaRAt,
}

impl DeltaRMemo {
    const EMPTY: Self = Self {
        valid: false,
        rel_mm: 0.0,
        knots_mm: [0.0; MAX_ACTIVE_KNOTS],
        at: DeltaRAt {
            value_mm: 0.0,
            slope: 0.0,
            knots: [(0, 0.0, 0.0); MAX_ACTIVE_KNOTS],
            count: 0,
        },
    };
}

impl DeltaRAt {
    #[inline]
    fn add(&mut self, k: usize, weight: f64, dweight: f64) {
        for e in &mut self.knots[..self.count] {
            if e.0 == k {
                e.1 += weight;
                e.2 += dweight;
                return;
            }
        }
        self.knots[self.count] = (k, weight, dweight);
        self.count += 1;
    }

    #[inline]
    fn active(&self) -> &[(usize, f64, f64)] {
        &self.knots[..self.count]
    }
}

/// The ramp `max(0, x)` convolved with `N(0, σ²)`, minus the ramp: the
/// rounding of one kink, `σ φ(x/σ) − |x| Φ(−|x|/σ)`, and its derivative
/// `Φ(x/σ) − H(x)`.
#[inline]
fn smoothed_ramp_excess(x: f64, sigma: f64) -> (f64, f64) {
    let t = x / sigma;
    let tail = 0.5 * libm::erfc(t.abs() * std::f64::consts::FRAC_1_SQRT_2);
    let pdf = (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (
        sigma * pdf - x.abs() * tail,
        if x >= 0.0 { -tail } else { tail },
    )
}

/// A matrix that is affine in the scale factors: `base + Σ s_j part_j`.
#[derive(Debug, Clone)]
struct Affine {
    base: Mat<f64>,
    /// One per scale factor.
    parts: Vec<Part>,
}

/// The part of one scale factor, by its non-zero entries: a scale factor
/// touches the few terms of its element (a stiffness, a damper, a mass),
/// a dozen or two of the 400 entries, and the model forms `part · x` for
/// `∂f/∂θ` at every RK4 stage.
#[derive(Debug, Clone)]
struct Part {
    /// The θ index of the scale factor.
    j: usize,
    /// `(row, column, value)`, by column, then row.
    nz: Vec<(usize, usize, f64)>,
}

impl Part {
    fn new(j: usize, dense: &Mat<f64>) -> Self {
        let mut nz = Vec::new();
        for c in 0..dense.ncols() {
            for r in 0..dense.nrows() {
                let v = dense[(r, c)];
                if v != 0.0 {
                    nz.push((r, c, v));
                }
            }
        }
        Self { j, nz }
    }

    /// Row `r` of `part · x` into `out[r]` for every row with a non-zero
    /// entry (the others are zero): the terms in column order, as the dense
    /// sum over the row adds them (its zero terms change nothing).
    #[inline]
    fn times(&self, x: &[f64], mut out: impl FnMut(usize, f64)) {
        for &(r, c, v) in &self.nz {
            out(r, v * x[c]);
        }
    }
}

impl Affine {
    /// `base + Σ s_j part_j` into `out` (column-major, the base's shape):
    /// the parts added in turn, entry by entry, over their non-zero
    /// entries only (where a part is zero the dense sum adds nothing).
    fn at(&self, theta: &[f64], out: &mut [f64]) {
        let rows = self.base.nrows();
        for c in 0..self.base.ncols() {
            for r in 0..rows {
                out[c * rows + r] = self.base[(r, c)];
            }
        }
        for part in &self.parts {
            let s = theta[part.j];
            for &(r, c, v) in &part.nz {
                out[c * rows + r] += s * v;
            }
        }
    }
}

/// The estimator model for profiled wheels (module docs).
///
/// # Example
/// ```
/// use kalman::discretize::Rk4;
/// use kalman::{check_model_jacobians, Tolerance};
/// use models_rail::estimator::AlignmentModel;
/// use models_rail::estimator::profile_model::{KnotGrid, Nuisance, ProfileConicityModel, ProfileLayout};
/// use models_rail::vehicle::VehicleParams;
/// let p = VehicleParams::design_default()?;
/// let layout = ProfileLayout::new(KnotGrid::uniform(6.0, 0.5)?,
///                                 vec![Nuisance::CreepScale, Nuisance::ContactAngleRatio])?;
/// let model = ProfileConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input, layout.clone())?;
/// let mut theta = model.nominal_theta(0.15);
/// let mut x = [0.0; 16];
/// x[1] = 2.2e-3; // yw1, inside a knot segment
/// x[5] = -1.3e-3;
/// let m = Rk4::new(model);
/// let report = check_model_jacobians(&m, &x, &theta, &[1e-4, -1e-4], 1e-3, Tolerance::default()).unwrap();
/// assert!(report.passed(), "{report}");
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone)]
pub struct ProfileConicityModel {
    /// The vehicle the model was built for (kept for [`Self::at_speed`]).
    params: VehicleParams,
    layout: ProfileLayout,
    /// A (n × n) affine in the scale factors; no conicity term.
    a: Affine,
    /// H (4 × n) affine in the scale factors.
    h: Affine,
    alignment: AlignmentModel,
    n: usize,
    speed_mps: f64,
    /// `f11 b0 / (r0 I_w)` per mm of Δr (1/(m s²)·m/mm): the creep moment's
    /// `−2 μ f11 b0 (Δr/2)/r0 / I_w` is `−μ · moment_gain · Δr_mm`.
    moment_gain: f64,
    /// `W/2 / m_w` and `f23/(r0 m_w)` per unit, for the contact-angle force
    /// `−(W/2 − μ f23/r0) c_γ Δr / m_w` with c_γ in rad/mm and Δr in mm.
    half_load_per_mass: f64,
    spin_per_mass: f64,
    creep: Option<usize>,
    angle: Option<usize>,
    /// θ indices of the inverse wheelset mass and yaw inertia scales, which
    /// also scale the nonlinear contact terms.
    inverse_mass: Option<usize>,
    inverse_inertia: Option<usize>,
    /// The alignment input of the last prediction (m), for the
    /// contact-angle force in the measurement ([`Measurement::measure`]).
    measurement_alignment: Cell<[f64; 2]>,
    /// The centring prior ([`ProfileConicityModel::with_centring_rows`],
    /// [`ProfileConicityModel::with_centring_states`]).
    centring: Centring,
    /// Index of the first of the four sensor-bias states
    /// ([`ProfileConicityModel::with_bias_states`]).
    bias_first: Option<usize>,
    /// A and H at the last scale factors seen: a filter step evaluates the
    /// model some twenty times at one θ, and forming `base + Σ s_j part_j`
    /// each time was most of the step's cost.
    scaled: RefCell<Scaled>,
    /// Each wheelset's last Δr: the filter asks for the map, `∂f/∂x` and
    /// `∂f/∂θ` at each RK4 stage, and for the sensors and both their
    /// Jacobians at the prior, each at the same point, and the smoothed Δr
    /// (an erfc and an exp per nearby kink) was the model's largest cost.
    delta_r_memo: RefCell<[DeltaRMemo; 2]>,
}

/// A and H at given scale factors ([`ProfileConicityModel::scaled`]),
/// column-major (n × n and 4 × n), so that `A x` runs down whole columns.
#[derive(Debug, Clone)]
struct Scaled {
    /// The scale factors they were formed at (θ at the parts' indices).
    key: Vec<f64>,
    valid: bool,
    a: Vec<f64>,
    h: Vec<f64>,
}

impl Scaled {
    fn empty() -> Self {
        Self {
            key: Vec::new(),
            valid: false,
            a: Vec::new(),
            h: Vec::new(),
        }
    }
}

impl ProfileConicityModel {
    /// The model of vehicle `params` at `speed_mps` with the given
    /// alignment model and parameter layout.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for invalid parameters, speed or
    /// alignment-error settings.
    pub fn new(
        params: &VehicleParams,
        speed_mps: f64,
        alignment: AlignmentModel,
        layout: ProfileLayout,
    ) -> Result<Self> {
        let n = match alignment {
            AlignmentModel::RecordedWithError { tau_s, sigma_m } => {
                if !(tau_s.is_finite() && tau_s > 0.0 && sigma_m.is_finite() && sigma_m >= 0.0) {
                    return Err(RailError::invalid(
                        "estimator.alignment_error",
                        format!("needs τ > 0 and σ ≥ 0, got τ = {tau_s} s, σ = {sigma_m} m"),
                    ));
                }
                N_STATES + N_INPUTS
            }
            _ => N_STATES,
        };
        let tau = match alignment {
            AlignmentModel::RecordedWithError { tau_s, .. } => Some(tau_s),
            _ => None,
        };
        let a_of = |p: &VehicleParams| -> Result<Mat<f64>> {
            let a16 = half_vehicle::state_matrix(p, speed_mps, [0.0, 0.0])?;
            let mut a = Mat::zeros(n, n);
            a.as_mut()
                .submatrix_mut(0, 0, N_STATES, N_STATES)
                .copy_from(&a16);
            Ok(a)
        };
        let h_of = |a: &Mat<f64>| -> Mat<f64> {
            // Sensors (DESIGN.md §2): the accelerometers read the
            // acceleration rows of A without the centrifugal and gravity
            // terms; the gyro reads ψ̇_b − vκ (added to the base only).
            let mut h = Mat::zeros(N_MEASUREMENTS, n);
            for (row, state) in [(0, State::DYW1), (1, State::DYW2), (3, State::DYB)] {
                for j in 0..N_STATES {
                    if j != State::KAPPA.index() && j != State::PHI.index() {
                        h[(row, j)] = a[(state.index(), j)];
                    }
                }
            }
            h
        };
        let base_a = a_of(params)?;
        let mut a = Affine {
            base: base_a.clone(),
            parts: Vec::new(),
        };
        let mut h = Affine {
            base: h_of(&base_a),
            parts: Vec::new(),
        };
        for &nuisance in layout.nuisance() {
            let Some(doubled) = nuisance.doubled(params) else {
                continue;
            };
            let j = layout
                .nuisance_param(nuisance)
                .expect("the layout lists its own nuisance parameters");
            let part_a = &a_of(&doubled)? - &base_a;
            let part_h = h_of(&part_a);
            // base + s·part with the nominal s = 1: the base loses the part.
            a.base = &a.base - &part_a;
            h.base = &h.base - &part_h;
            a.parts.push(Part::new(j, &part_a));
            h.parts.push(Part::new(j, &part_h));
        }
        if let Some(tau_s) = tau {
            for i in 0..N_INPUTS {
                a.base[(alignment_error_index(i), alignment_error_index(i))] = -1.0 / tau_s;
            }
        }
        h.base[(2, State::DPSIB.index())] = 1.0;
        h.base[(2, State::KAPPA.index())] = -speed_mps;
        Ok(Self {
            params: *params,
            creep: layout.nuisance_param(Nuisance::CreepScale),
            angle: layout.nuisance_param(Nuisance::ContactAngleRatio),
            inverse_mass: layout.nuisance_param(Nuisance::WheelsetInverseMass),
            inverse_inertia: layout.nuisance_param(Nuisance::WheelsetInverseYawInertia),
            layout,
            a,
            h,
            alignment,
            n,
            speed_mps,
            moment_gain: params.f11_n * params.b0_m / (params.r0_m * params.i_w_kg_m2) * 1e-3,
            half_load_per_mass: 0.5 * params.axle_load_n() / params.m_w_kg,
            spin_per_mass: params.f23_nm / (params.r0_m * params.m_w_kg),
            measurement_alignment: Cell::new([0.0; 2]),
            centring: Centring::None,
            bias_first: None,
            scaled: RefCell::new(Scaled::empty()),
            delta_r_memo: RefCell::new([DeltaRMemo::EMPTY; 2]),
        })
    }

    /// Adds two measurement rows after the four sensors, the wheelsets'
    /// displacements relative to their rails `y_wi − y_irr,i`, to be given
    /// as zero with a large variance: a weak prior that the wheelsets run
    /// about the track centre on average. It anchors the one direction the
    /// sensors cannot see, the whole vehicle and `Δr` shifted sideways
    /// together (module docs); without it that direction drifts.
    pub fn with_centring_rows(mut self) -> Self {
        self.centring = Centring::Rows;
        self
    }

    /// Like [`Self::with_centring_rows`], but the two rows measure the
    /// wheelsets' displacements relative to their rails low-pass filtered
    /// with time constant `tau_s` (two more states, `ṁ_i = (y_rel,i − m_i)/τ`,
    /// after the others): the prior then concerns the running centre only,
    /// and the kinematic oscillation does not leak into it.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `tau_s` is positive and finite.
    pub fn with_centring_states(mut self, tau_s: f64) -> Result<Self> {
        if !(tau_s.is_finite() && tau_s > 0.0) {
            return Err(RailError::invalid(
                "estimator.profile.centring_time_s",
                format!("must be positive, got {tau_s}"),
            ));
        }
        let n0 = self.n;
        let n = n0 + 2;
        let grow = |m: &Mat<f64>, rows: usize| -> Mat<f64> {
            let mut g = Mat::zeros(rows, n);
            g.as_mut().submatrix_mut(0, 0, m.nrows(), n0).copy_from(m);
            g
        };
        // The parts keep their entries: the new rows and columns are zero.
        self.a.base = grow(&self.a.base, n);
        self.h.base = grow(&self.h.base, N_MEASUREMENTS);
        for (i, &yw) in YW.iter().enumerate() {
            let m = n0 + i;
            self.a.base[(m, yw)] = 1.0 / tau_s;
            self.a.base[(m, m)] = -1.0 / tau_s;
            if let AlignmentModel::RecordedWithError { .. } = self.alignment {
                self.a.base[(m, alignment_error_index(i))] = -1.0 / tau_s;
            }
        }
        self.n = n;
        self.centring = Centring::LowPass { tau_s, first: n0 };
        *self.scaled.get_mut() = Scaled::empty();
        Ok(self)
    }

    /// Adds four sensor-bias states after the others, one per sensor in
    /// the order of the measurement `[a_w1, a_w2, ω_b, a_b]` (m/s², rad/s):
    /// constant in the model (`ḃ = 0`; the filter gives them a random walk)
    /// and added to their sensor's reading. MEMS accelerometers are offset
    /// by 0.01–0.1 m/s² and drift with temperature (issue 21); a common
    /// offset of the three accelerometers looks like cant and the filter
    /// could absorb it, but an offset between the axle boxes cannot be a
    /// steady lateral force on one wheelset only, and without these states
    /// it pushed the wheelsets off their rolling centre.
    ///
    /// The common part of the accelerometer biases and the cant estimate
    /// are one direction to the sensors on tangent track: the bias priors
    /// share it out, and neither is a measurement of the other.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] if the bias states are there already
    /// or the centring states are (these come last, so the bias states go
    /// before them: call this first).
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::AlignmentModel;
    /// use models_rail::estimator::profile_model::{KnotGrid, ProfileConicityModel, ProfileLayout};
    /// use models_rail::vehicle::VehicleParams;
    /// let layout = ProfileLayout::new(KnotGrid::uniform(6.0, 0.5)?, vec![])?;
    /// let p = VehicleParams::design_default()?;
    /// let model = ProfileConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input, layout)?
    ///     .with_bias_states()?
    ///     .with_centring_states(1.0)?;
    /// assert_eq!(model.state_dim(), 16 + 4 + 2);
    /// assert_eq!(model.bias_index(2), Some(18)); // the gyro's
    /// assert!(model.clone().with_bias_states().is_err());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn with_bias_states(mut self) -> Result<Self> {
        if self.bias_first.is_some() || self.centring != Centring::None {
            return Err(RailError::invalid(
                "estimator.profile.sensor_bias",
                "the bias states go once, before the centring prior",
            ));
        }
        let n0 = self.n;
        let n = n0 + N_MEASUREMENTS;
        let grow = |m: &Mat<f64>, rows: usize| -> Mat<f64> {
            let mut g = Mat::zeros(rows, n);
            g.as_mut().submatrix_mut(0, 0, m.nrows(), n0).copy_from(m);
            g
        };
        // ḃ = 0: the new rows and columns of A are zero, the parts keep
        // their entries; each sensor reads its own bias.
        self.a.base = grow(&self.a.base, n);
        self.h.base = grow(&self.h.base, N_MEASUREMENTS);
        for r in 0..N_MEASUREMENTS {
            self.h.base[(r, n0 + r)] = 1.0;
        }
        self.n = n;
        self.bias_first = Some(n0);
        *self.scaled.get_mut() = Scaled::empty();
        Ok(self)
    }

    /// The state index of sensor `sensor`'s bias (0–3 in the order of the
    /// measurement), `None` without bias states or for another index.
    pub fn bias_index(&self, sensor: usize) -> Option<usize> {
        self.bias_first
            .filter(|_| sensor < N_MEASUREMENTS)
            .map(|first| first + sensor)
    }

    /// The same model at running speed `speed_mps` (m/s): every entry that
    /// depends on the speed recomputed (the creep damping ∝ 1/v, the
    /// centrifugal v²κ, the gyro's vκ, DESIGN.md §3; the record error's
    /// correlation time, which is its correlation length over the speed),
    /// everything else as built (the centring prior keeps its time
    /// constant). A recording whose speed varies is estimated by swapping
    /// in the model at each new speed ([`kalman::small::SmallStaticJointEkf::replace_model`]).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `speed_mps` is positive and
    /// finite.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::AlignmentModel;
    /// use models_rail::estimator::profile_model::{KnotGrid, ProfileConicityModel, ProfileLayout};
    /// use models_rail::vehicle::VehicleParams;
    /// let layout = ProfileLayout::new(KnotGrid::uniform(6.0, 0.5)?, vec![])?;
    /// let p = VehicleParams::design_default()?;
    /// let at_250 = ProfileConicityModel::new(&p, 250.0 / 3.6, AlignmentModel::Input, layout.clone())?;
    /// let at_160 = at_250.at_speed(160.0 / 3.6)?;
    /// assert_eq!(at_160.speed_mps(), 160.0 / 3.6);
    /// assert!(at_250.at_speed(0.0).is_err());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn at_speed(&self, speed_mps: f64) -> Result<Self> {
        if !(speed_mps.is_finite() && speed_mps > 0.0) {
            return Err(RailError::invalid(
                "speed_mps",
                format!("must be positive and finite, got {speed_mps}"),
            ));
        }
        let alignment = match self.alignment {
            AlignmentModel::RecordedWithError { tau_s, sigma_m } => {
                AlignmentModel::RecordedWithError {
                    tau_s: tau_s * self.speed_mps / speed_mps,
                    sigma_m,
                }
            }
            other => other,
        };
        let mut model = Self::new(&self.params, speed_mps, alignment, self.layout.clone())?;
        if self.bias_first.is_some() {
            model = model.with_bias_states()?;
        }
        Ok(match self.centring {
            Centring::None => model,
            Centring::Rows => model.with_centring_rows(),
            Centring::LowPass { tau_s, .. } => model.with_centring_states(tau_s)?,
        })
    }

    /// The parameter layout.
    pub fn layout(&self) -> &ProfileLayout {
        &self.layout
    }

    /// Number of states: 16, 2 more with the record-error states, 4 with
    /// the sensor biases, 2 with the centring states.
    pub fn state_dim(&self) -> usize {
        self.n
    }

    /// The alignment model.
    pub fn alignment(&self) -> AlignmentModel {
        self.alignment
    }

    /// The running speed (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// θ for a cone of conicity `lambda` on both wheelsets (`Δr = 2 λ y`),
    /// the nominal vehicle (scale factors 1) and the S1002/60E1
    /// contact-angle ratio 0.083 rad/mm.
    pub fn nominal_theta(&self, lambda: f64) -> Vec<f64> {
        let mut theta = vec![0.0; self.layout.param_count()];
        let g = self.layout.grid();
        for i in 0..2 {
            for k in 0..g.len() {
                if let Some(j) = self.layout.knot_param(i, k) {
                    theta[j] = 2.0 * lambda * g.y_mm(k);
                }
            }
        }
        for (j, &n) in self.layout.nuisance().iter().enumerate() {
            theta[2 * self.layout.free_knots() + j] = match n {
                Nuisance::ContactAngleRatio => DEFAULT_CONTACT_ANGLE_RATIO_RAD_PER_MM,
                _ => 1.0,
            };
        }
        theta
    }

    /// The alignment input (m) the measurement uses until the next
    /// prediction (see [`Measurement::measure`]).
    pub fn set_measurement_alignment(&self, alignment_m: [f64; 2]) {
        self.measurement_alignment.set(alignment_m);
    }

    #[inline]
    fn alignment_at(&self, x: &[f64], u: &[f64], i: usize) -> f64 {
        match self.alignment {
            AlignmentModel::Ignored => 0.0,
            AlignmentModel::Input => u[i],
            AlignmentModel::RecordedWithError { .. } => u[i] + x[alignment_error_index(i)],
        }
    }

    #[inline]
    fn creep_scale(&self, theta: &[f64]) -> f64 {
        self.creep.map_or(1.0, |j| theta[j])
    }

    #[inline]
    fn angle_ratio(&self, theta: &[f64]) -> f64 {
        self.angle
            .map_or(DEFAULT_CONTACT_ANGLE_RATIO_RAD_PER_MM, |j| theta[j])
    }

    #[inline]
    fn inverse_mass_scale(&self, theta: &[f64]) -> f64 {
        self.inverse_mass.map_or(1.0, |j| theta[j])
    }

    #[inline]
    fn inverse_inertia_scale(&self, theta: &[f64]) -> f64 {
        self.inverse_inertia.map_or(1.0, |j| theta[j])
    }

    /// `(W/2 − μ f23/r0) / m_w` at nominal mass (m/s² per unit Δγ).
    #[inline]
    fn angle_force_per_mass(&self, theta: &[f64]) -> f64 {
        self.half_load_per_mass - self.creep_scale(theta) * self.spin_per_mass
    }

    /// The contact-angle force per wheelset mass and per mm of Δr,
    /// `(W/2 − μ f23/r0) c_γ / m_w` (m/s² per mm).
    #[inline]
    fn angle_gain(&self, theta: &[f64]) -> f64 {
        self.inverse_mass_scale(theta) * self.angle_force_per_mass(theta) * self.angle_ratio(theta)
    }

    /// The creep moment's coefficient per mm of Δr, `μ f11 b0/(r0 I_w)`
    /// (1/s² per mm, times 1e-3 m/mm).
    #[inline]
    fn moment_coefficient(&self, theta: &[f64]) -> f64 {
        self.creep_scale(theta) * self.inverse_inertia_scale(theta) * self.moment_gain
    }

    /// A and H at the scale factors of `theta`, formed once per θ.
    fn scaled(&self, theta: &[f64]) -> Ref<'_, Scaled> {
        {
            let mut c = self.scaled.borrow_mut();
            let hit = c.valid
                && c.key.len() == self.a.parts.len()
                && self
                    .a
                    .parts
                    .iter()
                    .zip(&c.key)
                    .all(|(part, k)| theta[part.j] == *k);
            if !hit {
                let c = &mut *c;
                let (na, nh) = (
                    self.a.base.nrows() * self.a.base.ncols(),
                    self.h.base.nrows() * self.h.base.ncols(),
                );
                if c.a.len() != na || c.h.len() != nh {
                    c.a = vec![0.0; na];
                    c.h = vec![0.0; nh];
                }
                self.a.at(theta, &mut c.a);
                self.h.at(theta, &mut c.h);
                c.key.clear();
                c.key.extend(self.a.parts.iter().map(|part| theta[part.j]));
                c.valid = true;
            }
        }
        self.scaled.borrow()
    }

    /// `Δr_i` at wheelset i's displacement relative to its rails.
    #[inline]
    fn delta_r_at(&self, x: &[f64], theta: &[f64], u: &[f64], i: usize) -> DeltaRAt {
        let rel_mm = (x[YW[i]] - self.alignment_at(x, u, i)) * 1e3;
        let mut memo = self.delta_r_memo.borrow_mut();
        let m = &mut memo[i];
        let same = m.valid
            && m.rel_mm.to_bits() == rel_mm.to_bits()
            && m.at
                .active()
                .iter()
                .zip(&m.knots_mm)
                .all(|(&(k, _, _), &c)| {
                    self.layout.knot_value(theta, i, k).to_bits() == c.to_bits()
                });
        if !same {
            m.at = self.layout.delta_r(theta, i, rel_mm);
            m.rel_mm = rel_mm;
            for (c, &(k, _, _)) in m.knots_mm.iter_mut().zip(m.at.active()) {
                *c = self.layout.knot_value(theta, i, k);
            }
            m.valid = true;
        }
        m.at
    }

    /// `∂(nonlinear terms)/∂θ` of wheelset i: writes the knot weights and
    /// the μ and c_γ derivatives into `col(j)` through `put(row, j, value)`.
    #[inline]
    fn nonlinear_param_terms(
        &self,
        theta: &[f64],
        d: &DeltaRAt,
        i: usize,
        rows: (usize, usize),
        mut put: impl FnMut(usize, usize, f64),
    ) {
        let mu = self.creep_scale(theta);
        let (sm, si) = (
            self.inverse_mass_scale(theta),
            self.inverse_inertia_scale(theta),
        );
        let mc = self.moment_coefficient(theta);
        let ag = self.angle_gain(theta);
        let (moment_row, force_row) = rows;
        for &(k, weight, _) in d.active() {
            if let Some(j) = self.layout.knot_param(i, k) {
                put(moment_row, j, -mc * weight);
                put(force_row, j, -ag * weight);
            }
        }
        let dr = d.value_mm;
        if let Some(j) = self.creep {
            put(moment_row, j, -si * self.moment_gain * dr);
            put(
                force_row,
                j,
                sm * self.spin_per_mass * self.angle_ratio(theta) * dr,
            );
        }
        if let Some(j) = self.angle {
            put(force_row, j, -sm * self.angle_force_per_mass(theta) * dr);
        }
        if let Some(j) = self.inverse_inertia {
            put(moment_row, j, -mu * self.moment_gain * dr);
        }
        if let Some(j) = self.inverse_mass {
            put(
                force_row,
                j,
                -self.angle_force_per_mass(theta) * self.angle_ratio(theta) * dr,
            );
        }
    }
}

/// The centring prior of [`ProfileConicityModel`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Centring {
    None,
    /// Rows measuring y_rel,i.
    Rows,
    /// Rows measuring the low-pass states at `first`, `first + 1`.
    LowPass {
        tau_s: f64,
        first: usize,
    },
}

/// The contact-angle ratio Δγ/Δr of S1002 on 60E1 (rad/mm): 0.078–0.088 on
/// the tread at 1:40 and 1:30 (docs/estimator.md).
pub const DEFAULT_CONTACT_ANGLE_RATIO_RAD_PER_MM: f64 = 0.083;

impl ContinuousProcess<f64> for ProfileConicityModel {
    fn dims(&self) -> Dims {
        Dims {
            states: self.n,
            params: self.layout.param_count(),
            inputs: N_INPUTS,
        }
    }

    fn derivative(&self, x: &[f64], theta: &[f64], u: &[f64], dxdt: &mut [f64]) -> KResult<()> {
        self.measurement_alignment.set([u[0], u[1]]);
        let n = self.n;
        {
            // A x by columns: each row still sums its terms in column
            // order, as a row-by-row dot product would.
            let scaled = self.scaled(theta);
            let d = &mut dxdt[..n];
            d.fill(0.0);
            for (col, &xc) in scaled.a.chunks_exact(n).zip(x) {
                for (dr, &a) in d.iter_mut().zip(col) {
                    *dr += a * xc;
                }
            }
        }
        let mc = self.moment_coefficient(theta);
        let ag = self.angle_gain(theta);
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, u, i);
            dxdt[DPSIW[i]] -= mc * dr.value_mm;
            dxdt[DYW[i]] -= ag * dr.value_mm;
            if let (
                Centring::LowPass { tau_s, first },
                AlignmentModel::Input | AlignmentModel::RecordedWithError { .. },
            ) = (self.centring, self.alignment)
            {
                // ṁ = (y_w − u − e − m)/τ: the u part is not in A.
                dxdt[first + i] -= u[i] / tau_s;
            }
        }
        Ok(())
    }
}

impl ContinuousJacobian<f64> for ProfileConicityModel {
    fn dfc_dx(&self, x: &[f64], theta: &[f64], u: &[f64], mut a: MatMut<'_, f64>) -> KResult<()> {
        {
            let scaled = self.scaled(theta);
            for (c, col) in scaled.a.chunks_exact(self.n).enumerate() {
                for (r, &v) in col.iter().enumerate() {
                    a[(r, c)] = v;
                }
            }
        }
        let mc = self.moment_coefficient(theta);
        let ag = self.angle_gain(theta);
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, u, i);
            // d(Δr_mm)/d(y_w) = slope · 1e3 per m.
            let s = dr.slope * 1e3;
            a[(DPSIW[i], YW[i])] -= mc * s;
            a[(DYW[i], YW[i])] -= ag * s;
            if let AlignmentModel::RecordedWithError { .. } = self.alignment {
                let e = alignment_error_index(i);
                a[(DPSIW[i], e)] += mc * s;
                a[(DYW[i], e)] += ag * s;
            }
        }
        Ok(())
    }
}

impl ContinuousParamJacobian<f64> for ProfileConicityModel {
    fn dfc_dtheta(
        &self,
        x: &[f64],
        theta: &[f64],
        u: &[f64],
        mut b: MatMut<'_, f64>,
    ) -> KResult<()> {
        // `b` is zeroed on entry: each part's products accumulate into it.
        for part in &self.a.parts {
            part.times(x, |r, v| b[(r, part.j)] += v);
        }
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, u, i);
            self.nonlinear_param_terms(theta, &dr, i, (DPSIW[i], DYW[i]), |r, j, v| {
                b[(r, j)] += v;
            });
        }
        Ok(())
    }
}

impl Measurement<f64> for ProfileConicityModel {
    fn measurement_dim(&self) -> usize {
        N_MEASUREMENTS
            + match self.centring {
                Centring::None => 0,
                _ => 2,
            }
    }

    /// The sensors. The filters' measurement traits take no input, so the
    /// contact-angle force in the axle-box accelerometers, which depends on
    /// the displacement relative to the rails, uses the alignment input of
    /// the last prediction (the filters predict before they measure; the
    /// input is held over the step, so it is the alignment at the middle of
    /// the step the measurement ends: 3.5 cm behind at 250 km/h, a change of
    /// the force below 0.1 N on ERRI-low track). Set it with
    /// [`ProfileConicityModel::set_measurement_alignment`] to evaluate the
    /// sensors without a prediction.
    fn measure(&self, x: &[f64], theta: &[f64], y: &mut [f64]) -> KResult<()> {
        {
            // H x by columns (each row's terms in column order).
            let scaled = self.scaled(theta);
            let yr = &mut y[..N_MEASUREMENTS];
            yr.fill(0.0);
            for (col, &xc) in scaled.h.chunks_exact(N_MEASUREMENTS).zip(&x[..self.n]) {
                for (v, &hv) in yr.iter_mut().zip(col) {
                    *v += hv * xc;
                }
            }
        }
        let ag = self.angle_gain(theta);
        let u = self.measurement_alignment.get();
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, &u, i);
            y[i] -= ag * dr.value_mm;
            match self.centring {
                Centring::None => {}
                Centring::Rows => y[N_MEASUREMENTS + i] = x[YW[i]] - self.alignment_at(x, &u, i),
                Centring::LowPass { first, .. } => y[N_MEASUREMENTS + i] = x[first + i],
            }
        }
        Ok(())
    }
}

impl MeasurementJacobian<f64> for ProfileConicityModel {
    fn dh_dx(&self, x: &[f64], theta: &[f64], mut h: MatMut<'_, f64>) -> KResult<()> {
        {
            let scaled = self.scaled(theta);
            for (c, col) in scaled.h.chunks_exact(N_MEASUREMENTS).enumerate() {
                for (r, &v) in col.iter().enumerate() {
                    h[(r, c)] = v;
                }
            }
        }
        let ag = self.angle_gain(theta);
        let u = self.measurement_alignment.get();
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, &u, i);
            let s = dr.slope * 1e3;
            h[(i, YW[i])] -= ag * s;
            if let AlignmentModel::RecordedWithError { .. } = self.alignment {
                h[(i, alignment_error_index(i))] += ag * s;
            }
            match self.centring {
                Centring::None => {}
                Centring::Rows => {
                    h[(N_MEASUREMENTS + i, YW[i])] = 1.0;
                    if let AlignmentModel::RecordedWithError { .. } = self.alignment {
                        h[(N_MEASUREMENTS + i, alignment_error_index(i))] = -1.0;
                    }
                }
                Centring::LowPass { first, .. } => h[(N_MEASUREMENTS + i, first + i)] = 1.0,
            }
        }
        Ok(())
    }
}

impl MeasurementParamJacobian<f64> for ProfileConicityModel {
    fn dh_dtheta(&self, x: &[f64], theta: &[f64], mut h: MatMut<'_, f64>) -> KResult<()> {
        // `h` is zeroed on entry: each part's products accumulate into it.
        for part in &self.h.parts {
            part.times(x, |r, v| h[(r, part.j)] += v);
        }
        let u = self.measurement_alignment.get();
        for i in 0..2 {
            let dr = self.delta_r_at(x, theta, &u, i);
            // Only the force row: the sensors do not see the yaw moment.
            self.nonlinear_param_terms(theta, &dr, i, (usize::MAX, i), |r, j, v| {
                if r == i {
                    h[(r, j)] += v;
                }
            });
        }
        Ok(())
    }
}
