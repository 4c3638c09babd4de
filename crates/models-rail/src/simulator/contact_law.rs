//! The wheel-rail contact law of the truth simulator, one per wheelset:
//! linear (given conicity) or from a contact table ([`ContactTable`]: the
//! rigid contact geometry of the profiles, or a given Δr table), precomputed
//! once and interpolated linearly in the hot loop (the functions have kinks
//! at contact jumps, where higher-order interpolation would overshoot).

use std::sync::Arc;

use crate::contact::ContactTable;

/// Amplitude of the constant conicity reported per run (EN 15302's 3 mm).
const REFERENCE_AMPLITUDE_M: f64 = 0.003;

/// Contact geometry from a table.
#[derive(Debug, Clone)]
pub(crate) struct ProfileContact {
    /// Δr, contact-angle difference and conicity function against the
    /// relative lateral shift.
    pub table: ContactTable,
    /// Whether the contact-angle forces are applied.
    pub contact_angle_effects: bool,
}

/// The contact law of one wheelset.
#[derive(Debug, Clone)]
pub(crate) enum WheelsetContact {
    /// Rolling-radius difference 2 λ y_rel.
    Linear { conicity: f64 },
    /// From a contact table (shared when both wheelsets have the same).
    Table(Arc<ProfileContact>),
}

/// The contact law of both wheelsets.
#[derive(Debug, Clone)]
pub(crate) struct ContactLaw {
    pub wheelsets: [WheelsetContact; 2],
}

impl WheelsetContact {
    /// The rolling-radius offset ρ = Δr/2 (m) at `y_rel_m`: λ y_rel for the
    /// linear law.
    #[inline]
    pub fn rolling_radius_offset_m(&self, y_rel_m: f64) -> f64 {
        match self {
            WheelsetContact::Linear { conicity } => conicity * y_rel_m,
            WheelsetContact::Table(c) => 0.5 * c.table.delta_r_m(y_rel_m),
        }
    }

    /// Lateral force (N) on the wheelset from the contact angles, with
    /// Δγ = γ_R − γ_L from the contact geometry:
    ///
    /// - the lateral components of the normal forces (gravitational
    ///   stiffness), −N_R sin γ_R + N_L sin γ_L ≈ −(W/2) Δγ with
    ///   N cos γ = W/2 per wheel;
    /// - the lateral spin-creep force of the contact-angle spin,
    ///   −f23 (−sin γ_R/r0 + sin γ_L/r0) ≈ +(f23/r0) Δγ, which opposes it
    ///   (Wickens' linear wheelset has both).
    ///
    /// Linearised in Δγ (tan γ ≈ sin γ ≈ γ about the nominal contact angle of
    /// 0.02–0.05 rad, error below 0.3 %); valid for tread contact, not for
    /// flange contact, where the individual angles would be needed. Zero for
    /// the linear law (it has neither, like the estimator model) and for a
    /// table without contact angles (a Δr table alone).
    #[inline]
    pub fn contact_angle_force_n(
        &self,
        y_rel_m: f64,
        axle_load_n: f64,
        f23_nm: f64,
        r0_m: f64,
    ) -> f64 {
        match self {
            WheelsetContact::Linear { .. } => 0.0,
            WheelsetContact::Table(c) => {
                if !c.contact_angle_effects || !c.table.has_contact_angles() {
                    return 0.0;
                }
                let dgamma = c.table.contact_angle_difference_rad(y_rel_m);
                (-0.5 * axle_load_n + f23_nm / r0_m) * dgamma
            }
        }
    }

    /// The secant conicity ρ(y_rel)/y_rel: what a linear creep moment
    /// λ·y_rel must use to give the same moment at this displacement (the
    /// quasi-static conicity of steady curving). For |y_rel| < 1 µm the
    /// local slope at ±1 µm.
    pub fn secant_conicity(&self, y_rel_m: f64) -> f64 {
        const TINY_M: f64 = 1e-6;
        let y = if y_rel_m.abs() < TINY_M {
            TINY_M.copysign(y_rel_m)
        } else {
            y_rel_m
        };
        self.rolling_radius_offset_m(y) / y
    }

    /// The true conicity at amplitude `amplitude_m`: the given λ (linear),
    /// or the table's equivalent conicity function (EN 15302 kinematic
    /// method) at that amplitude.
    pub fn true_conicity(&self, amplitude_m: f64) -> f64 {
        match self {
            WheelsetContact::Linear { conicity } => *conicity,
            WheelsetContact::Table(c) => c.table.equivalent_conicity_fn().tan_gamma_e(amplitude_m),
        }
    }

    /// tanγe(3 mm) of the contact (EN 15302 kinematic), a constant of the
    /// wheel-rail pair: the given λ for the linear law.
    pub fn tan_gamma_e_3mm(&self) -> f64 {
        self.true_conicity(REFERENCE_AMPLITUDE_M)
    }

    /// The contact table, if the law has one.
    pub fn table(&self) -> Option<&ContactTable> {
        match self {
            WheelsetContact::Linear { .. } => None,
            WheelsetContact::Table(c) => Some(&c.table),
        }
    }
}

impl ContactLaw {
    /// The rolling-radius offset ρ = Δr/2 (m) of wheelset `i` at `y_rel_m`.
    #[inline]
    pub fn rolling_radius_offset_m(&self, i: usize, y_rel_m: f64) -> f64 {
        self.wheelsets[i].rolling_radius_offset_m(y_rel_m)
    }

    /// The contact-angle force (N) of wheelset `i`, see
    /// [`WheelsetContact::contact_angle_force_n`].
    #[inline]
    pub fn contact_angle_force_n(
        &self,
        i: usize,
        y_rel_m: f64,
        axle_load_n: f64,
        f23_nm: f64,
        r0_m: f64,
    ) -> f64 {
        self.wheelsets[i].contact_angle_force_n(y_rel_m, axle_load_n, f23_nm, r0_m)
    }

    /// The secant conicity of wheelset `i`.
    pub fn secant_conicity(&self, i: usize, y_rel_m: f64) -> f64 {
        self.wheelsets[i].secant_conicity(y_rel_m)
    }

    /// The true conicity of wheelset `i` at amplitude `amplitude_m`.
    pub fn true_conicity(&self, i: usize, amplitude_m: f64) -> f64 {
        self.wheelsets[i].true_conicity(amplitude_m)
    }
}
