//! Uncertainty of the truth vehicle: the truth simulator's vehicle drawn
//! around the nominal one (DESIGN.md §5: creep coefficients are known to
//! ±30 %, suspension to ±10–15 %).
//!
//! A [`VehicleUncertainty`] gives relative 1σ values for three groups of
//! parameters; [`VehicleUncertainty::draw`] multiplies the nominal values by
//! factors `1 + σ z`, z standard normal truncated to |z| ≤ 3 (redrawn
//! outside), from ChaCha20 stream [`UNCERTAINTY_STREAM`] of the seed:
//!
//! - **creep**: one common factor `1 + σ_creep z_c` for f11, f22 and f23,
//!   times `1 + creep_spread z_k` for each of them. The common factor is
//!   the physics: friction, contamination and wear reduce Kalker's
//!   coefficients of the contact patch as a whole (the creep-reduction
//!   factor of vehicle-dynamics practice, Polach's reduction of the initial
//!   creep slope), so f11, f22, f23 move together; `creep_spread` adds
//!   smaller independent deviations;
//! - **suspension**: K_x, C_x, K_y, C_y, K_sy, C_sy, C_yaw, each
//!   independently;
//! - **mass**: m_w, I_w, m_b, I_b, m_cb, each independently.
//!
//! The geometry (l_w, l_b, l_c, b0, r0) and g are not drawn. The fifteen
//! normal deviates are drawn in a fixed order (z_c, z_f11, z_f22, z_f23, the
//! suspension in the order above, then the masses) whatever the σ values, so
//! a seed gives the same z for every σ, and σ = 0 gives the nominal value
//! bit for bit (factor exactly 1).

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::VehicleParams;
use crate::{RailError, Result};

/// ChaCha20 stream of the scenario seed used for the vehicle draw (0 is the
/// irregularity, 1 the sensor noise, 2 the recording noise).
pub const UNCERTAINTY_STREAM: u64 = 3;

/// Largest relative 1σ accepted for each group.
pub const MAX_SIGMA: f64 = 0.3;

/// The standard normal deviates are truncated to |z| ≤ this (redrawn
/// outside); it lowers the standard deviation of a factor to 0.98658 σ.
pub const TRUNCATION_Z: f64 = 3.0;

/// Standard deviation of the standard normal truncated to |z| ≤ 3:
/// √(1 − 6 φ(3) / (2 Φ(3) − 1)).
pub const TRUNCATED_STD: f64 = 0.986_578_4;

/// Names of the drawn [`VehicleParams`] fields, in draw order after the
/// common creep factor.
pub const DRAWN_FIELDS: [&str; 15] = [
    "f11_n",
    "f22_n",
    "f23_nm",
    "k_x_n_per_m",
    "c_x_ns_per_m",
    "k_y_n_per_m",
    "c_y_ns_per_m",
    "k_sy_n_per_m",
    "c_sy_ns_per_m",
    "c_yaw_ns_per_m",
    "m_w_kg",
    "i_w_kg_m2",
    "m_b_kg",
    "i_b_kg_m2",
    "m_cb_kg",
];

/// Relative 1σ uncertainties of the truth vehicle, the `[vehicle.uncertainty]`
/// table of a scenario (every key optional, default 0; 0 ≤ σ ≤ 0.3).
///
/// # Example
/// ```
/// use models_rail::vehicle::{VehicleParams, VehicleUncertainty};
/// let nominal = VehicleParams::design_default()?;
/// let u = VehicleUncertainty { creep: 0.2, ..VehicleUncertainty::default() };
/// let draw = u.draw(&nominal, 7)?;
/// // One common factor for the three creep coefficients.
/// let f = draw.creep_factor;
/// assert!((draw.vehicle.f11_n / nominal.f11_n - f).abs() < 1e-12);
/// assert!((draw.vehicle.f23_nm / nominal.f23_nm - f).abs() < 1e-12);
/// assert_eq!(draw.vehicle.m_w_kg, nominal.m_w_kg); // σ_mass = 0
/// assert_eq!(u.draw(&nominal, 7)?, draw);          // same seed, same draw
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleUncertainty {
    /// Common factor of f11, f22, f23 (relative 1σ).
    pub creep: f64,
    /// Each of K_x, C_x, K_y, C_y, K_sy, C_sy, C_yaw (relative 1σ).
    pub suspension: f64,
    /// Each of m_w, I_w, m_b, I_b, m_cb (relative 1σ).
    pub mass: f64,
    /// Independent deviation of each creep coefficient on top of the common
    /// factor (relative 1σ).
    pub creep_spread: f64,
}

/// A drawn truth vehicle and the factors that made it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleDraw {
    /// The nominal vehicle with the factors applied.
    pub vehicle: VehicleParams,
    /// The common creep factor 1 + σ_creep z_c.
    pub creep_factor: f64,
    /// The total factor applied to each drawn field ([`DRAWN_FIELDS`]
    /// order): for the creep coefficients the common factor times their own.
    pub factors: [(&'static str, f64); 15],
}

impl VehicleDraw {
    /// The nominal vehicle itself (every factor 1).
    pub fn nominal(vehicle: VehicleParams) -> VehicleDraw {
        VehicleDraw {
            vehicle,
            creep_factor: 1.0,
            factors: DRAWN_FIELDS.map(|name| (name, 1.0)),
        }
    }

    /// The factor applied to `field` (a [`VehicleParams`] field name); 1 for
    /// the fields that are not drawn, `None` for an unknown name.
    pub fn factor(&self, field: &str) -> Option<f64> {
        if let Some(&(_, f)) = self.factors.iter().find(|(n, _)| *n == field) {
            return Some(f);
        }
        VehicleParams::FIELD_NAMES.contains(&field).then_some(1.0)
    }
}

/// A standard normal deviate truncated to |z| ≤ [`TRUNCATION_Z`].
fn truncated_normal(rng: &mut ChaCha20Rng) -> f64 {
    loop {
        let z: f64 = StandardNormal.sample(rng);
        if z.abs() <= TRUNCATION_Z {
            return z;
        }
    }
}

impl VehicleUncertainty {
    /// Whether every σ is zero (the draw is the nominal vehicle).
    pub fn is_zero(&self) -> bool {
        self.creep == 0.0 && self.suspension == 0.0 && self.mass == 0.0 && self.creep_spread == 0.0
    }

    /// The σ values by key, in file order.
    pub fn sigmas(&self) -> [(&'static str, f64); 4] {
        [
            ("creep", self.creep),
            ("suspension", self.suspension),
            ("mass", self.mass),
            ("creep_spread", self.creep_spread),
        ]
    }

    /// Checks 0 ≤ σ ≤ [`MAX_SIGMA`] for every key.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the key (`creep`, ...).
    pub fn validate(&self) -> Result<()> {
        for (key, sigma) in self.sigmas() {
            if !(sigma.is_finite() && (0.0..=MAX_SIGMA).contains(&sigma)) {
                return Err(RailError::invalid(
                    key,
                    format!("relative 1σ must lie in 0…{MAX_SIGMA} (0.1 means ±10 %), got {sigma}"),
                ));
            }
        }
        Ok(())
    }

    /// Draws the truth vehicle around `nominal` from ChaCha20 stream
    /// [`UNCERTAINTY_STREAM`] of `seed` (see the module documentation for
    /// the order and the grouping).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for σ out of range or an invalid
    /// nominal vehicle.
    ///
    /// # Example
    /// ```
    /// use models_rail::vehicle::{VehicleParams, VehicleUncertainty};
    /// let nominal = VehicleParams::design_default()?;
    /// let u = VehicleUncertainty { suspension: 0.1, mass: 0.05, ..VehicleUncertainty::default() };
    /// let draw = u.draw(&nominal, 42)?;
    /// let k_y = draw.factor("k_y_n_per_m").unwrap();
    /// assert!((k_y - 1.0).abs() <= 0.3); // |z| ≤ 3
    /// assert_eq!(draw.factor("l_w_m"), Some(1.0)); // geometry is not drawn
    /// assert_eq!(VehicleUncertainty::default().draw(&nominal, 42)?.vehicle, nominal);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn draw(&self, nominal: &VehicleParams, seed: u64) -> Result<VehicleDraw> {
        self.validate()?;
        nominal.validate()?;
        let mut rng = ChaCha20Rng::seed_from_u64(seed);
        rng.set_stream(UNCERTAINTY_STREAM);
        let z_common = truncated_normal(&mut rng);
        let z: [f64; 15] = std::array::from_fn(|_| truncated_normal(&mut rng));
        let creep_factor = 1.0 + self.creep * z_common;
        let mut v = *nominal;
        let mut factors = DRAWN_FIELDS.map(|name| (name, 1.0));
        {
            let slots: [&mut f64; 15] = [
                &mut v.f11_n,
                &mut v.f22_n,
                &mut v.f23_nm,
                &mut v.k_x_n_per_m,
                &mut v.c_x_ns_per_m,
                &mut v.k_y_n_per_m,
                &mut v.c_y_ns_per_m,
                &mut v.k_sy_n_per_m,
                &mut v.c_sy_ns_per_m,
                &mut v.c_yaw_ns_per_m,
                &mut v.m_w_kg,
                &mut v.i_w_kg_m2,
                &mut v.m_b_kg,
                &mut v.i_b_kg_m2,
                &mut v.m_cb_kg,
            ];
            for (k, slot) in slots.into_iter().enumerate() {
                let factor = match k {
                    0..=2 => creep_factor * (1.0 + self.creep_spread * z[k]),
                    3..=9 => 1.0 + self.suspension * z[k],
                    _ => 1.0 + self.mass * z[k],
                };
                *slot *= factor;
                factors[k].1 = factor;
            }
        }
        v.validate()?;
        Ok(VehicleDraw {
            vehicle: v,
            creep_factor,
            factors,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_std_constant_is_the_closed_form() {
        // φ(3), Φ(3) − Φ(−3) = erf(3/√2).
        let phi3 = (-4.5f64).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mass = 0.997_300_203_936_739_8;
        let want = (1.0 - 2.0 * 3.0 * phi3 / mass).sqrt();
        assert!((TRUNCATED_STD - want).abs() < 1e-6, "{want}");
    }

    #[test]
    fn field_names_match_the_vehicle() {
        for name in DRAWN_FIELDS {
            assert!(VehicleParams::FIELD_NAMES.contains(&name), "{name}");
        }
    }

    #[test]
    fn out_of_range_sigma_names_the_key() {
        for bad in [-0.1, 0.31, f64::NAN] {
            let u = VehicleUncertainty {
                mass: bad,
                ..VehicleUncertainty::default()
            };
            assert!(
                matches!(u.validate(), Err(RailError::InvalidParameter { ref field, .. }) if field == "mass")
            );
        }
        VehicleUncertainty {
            creep: 0.3,
            ..VehicleUncertainty::default()
        }
        .validate()
        .unwrap();
    }
}
