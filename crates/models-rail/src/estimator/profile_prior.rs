//! The prior of the profile estimator's parameters: a cone for each
//! wheelset's Δr(y) with a smoothness prior on its knots, and the nominal
//! vehicle with its tolerances (docs/estimator.md, "Profiled contact").
//!
//! # The knot prior
//!
//! The increments of Δr between neighbouring knots, `d_j = c_{j+1} − c_j`,
//! are a priori correlated (`ρ`) between neighbours on the same side and,
//! optionally (`ρ_m`, `mirror_correlation`, 0 by default), with their
//! mirror images across the rolling centre: the two wheels of a wheelset
//! are turned to one profile and wear alike, so Δr is nearly odd about its
//! centre, which tells the filter where the centre is (the sensors cannot
//! see the vehicle and Δr shifted sideways together). With standard
//! deviation
//! `σ_d` on the tread (|y| ≤ `flange_from_mm`) and the much wider
//! `σ_flange` beyond, where the flange makes Δr rise by millimetres within
//! a few millimetres of displacement. The knots are the increments summed
//! outwards from the centre knot, `c = c_0 1 + L d`, with the centre knot
//! itself uncertain by `σ_0` (unequal wheel radii):
//!
//! ```text
//! C_knots = L C_d Lᵀ + σ_0² 1 1ᵀ
//! ```
//!
//! so the prior variance of a knot grows with its distance from the
//! centre, as the uncertainty of a function known only to pass near zero
//! should. A knot the wheelset never visits keeps that variance: the
//! reported σ of anything depending on it is the prior's, not a confident
//! number.

use faer::Mat;

use super::profile_config::ProfileSettings;
use super::profile_model::{Nuisance, ProfileLayout};
use crate::Result;

/// The nuisance parameters the profile estimator estimates, in the order of
/// θ: the creep scale and the contact-angle ratio (both strongly biasing
/// when wrong), and the three suspension elements whose errors the
/// analysis found to bias the conicity by more than 1 % at a 10 %
/// tolerance (docs/estimator.md).
pub const ESTIMATED_NUISANCE: [Nuisance; 5] = [
    Nuisance::CreepScale,
    Nuisance::ContactAngleRatio,
    Nuisance::PrimaryLongitudinalStiffness,
    Nuisance::YawDamper,
    Nuisance::PrimaryLateralStiffness,
];

/// The considered nuisance parameters (held, their uncertainty carried in
/// the covariance, the Schmidt–Kalman "consider" update): every other
/// suspension element and every mass and inertia of the model. Each biases
/// the conicity by a fraction of a per cent at its tolerance (the wheelset
/// and bogie masses 0.5–0.8 % at 3 %), too little for the sensors to
/// identify within a run, but together enough that leaving them out made
/// the reported σ too small on a vehicle that is not the nominal one.
pub const CONSIDERED_NUISANCE: [Nuisance; 9] = [
    Nuisance::PrimaryLongitudinalDamping,
    Nuisance::PrimaryLateralDamping,
    Nuisance::SecondaryLateralStiffness,
    Nuisance::SecondaryLateralDamping,
    Nuisance::WheelsetInverseMass,
    Nuisance::WheelsetInverseYawInertia,
    Nuisance::BogieInverseMass,
    Nuisance::BogieInverseYawInertia,
    Nuisance::CarbodyInverseMass,
];

/// Every nuisance parameter of the profile estimator, estimated then
/// considered.
pub fn nuisance_order() -> Vec<Nuisance> {
    ESTIMATED_NUISANCE
        .iter()
        .chain(CONSIDERED_NUISANCE.iter())
        .copied()
        .collect()
}

/// The prior mean and covariance of θ for `layout`: each wheelset a cone of
/// conicity `initial_conicity[i]` (`Δr = 2 λ y`) up to the flange root and
/// rising at `flange_slope` beyond it, the nominal vehicle, the
/// covariance of the module docs and of `settings`.
///
/// # Errors
/// [`RailError::InvalidParameter`](crate::RailError::InvalidParameter) for
/// invalid settings.
///
/// ```
/// use models_rail::estimator::ProfileSettings;
/// use models_rail::estimator::profile_model::{KnotGrid, ProfileLayout};
/// use models_rail::estimator::profile_prior::{nuisance_order, prior};
/// let layout = ProfileLayout::new(KnotGrid::uniform(8.0, 0.5)?, nuisance_order())?
///     .with_free_centre_knot();
/// let (theta, p) = prior(&layout, &ProfileSettings::default(), [0.15, 0.15])?;
/// // Δr at y = 2 mm on the cone: 2 λ y = 0.6 mm.
/// assert!((theta[layout.knot_param(0, 20).unwrap()] - 0.6).abs() < 1e-12);
/// // The knot variance grows outwards from the centre.
/// let var = |k: usize| { let j = layout.knot_param(0, k).unwrap(); p[(j, j)] };
/// assert!(var(16) < var(20) && var(20) < var(24));
/// // A flange rising at 8 mm/mm beyond 6 mm: at y = ±7 mm (knots 30, 2)
/// // the cone's ±2.1 mm and 8 mm more.
/// let flanged = ProfileSettings { flange_slope: 8.0, flange_root_mm: 6.0, ..Default::default() };
/// let (theta, _) = prior(&layout, &flanged, [0.15, 0.15])?;
/// assert!((theta[layout.knot_param(0, 30).unwrap()] - 10.1).abs() < 1e-12);
/// assert!((theta[layout.knot_param(1, 2).unwrap()] + 10.1).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn prior(
    layout: &ProfileLayout,
    settings: &ProfileSettings,
    initial_conicity: [f64; 2],
) -> Result<(Vec<f64>, Mat<f64>)> {
    settings.validate()?;
    let grid = layout.grid();
    let nk = grid.len();
    let z = grid.zero_index();
    let p = layout.param_count();
    let mut theta = vec![0.0; p];
    let mut cov = Mat::<f64>::zeros(p, p);

    // C_d: the increments between knots j and j + 1.
    let increment_sd = |j: usize| {
        let mid = 0.5 * (grid.y_mm(j) + grid.y_mm(j + 1));
        if mid.abs() > settings.flange_from_mm {
            settings.flange_increment_sd_mm
        } else {
            settings.increment_sd_mm
        }
    };
    // The correlation is a Kronecker product, so positive definite when
    // both factors are: the two sides [[1, ρ_m], [ρ_m, 1]] times the
    // tridiagonal neighbour correlation (1, ρ) along one side, an
    // increment's position on its side being its distance from the centre.
    let side_and_position = |a: usize| if a >= z { (1, a - z) } else { (0, z - 1 - a) };
    let mut cd = Mat::<f64>::zeros(nk - 1, nk - 1);
    for a in 0..nk - 1 {
        for b in 0..nk - 1 {
            let (side_a, pos_a) = side_and_position(a);
            let (side_b, pos_b) = side_and_position(b);
            let sides = if side_a == side_b {
                1.0
            } else {
                settings.mirror_correlation
            };
            let along = match pos_a.abs_diff(pos_b) {
                0 => 1.0,
                1 => settings.increment_correlation,
                _ => 0.0,
            };
            cd[(a, b)] = sides * along * increment_sd(a) * increment_sd(b);
        }
    }
    // L: knot k is the sum of the increments between the centre and k.
    let mut l = Mat::<f64>::zeros(nk, nk - 1);
    for k in 0..nk {
        if k > z {
            for j in z..k {
                l[(k, j)] = 1.0;
            }
        } else if k < z {
            for j in k..z {
                l[(k, j)] = -1.0;
            }
        }
    }
    let ck = &l * &cd * l.transpose();
    let centre_var = settings.centre_sd_mm * settings.centre_sd_mm;
    for (i, &lambda) in initial_conicity.iter().enumerate() {
        for ka in 0..nk {
            let Some(ja) = layout.knot_param(i, ka) else {
                continue;
            };
            let y = grid.y_mm(ka);
            // The cone, and the flange beyond its root.
            let flange = settings.flange_slope * (y.abs() - settings.flange_root_mm).max(0.0);
            theta[ja] = 2.0 * lambda * y + flange.copysign(y);
            for kb in 0..nk {
                if let Some(jb) = layout.knot_param(i, kb) {
                    cov[(ja, jb)] = ck[(ka, kb)] + centre_var;
                }
            }
        }
    }

    for &n in layout.nuisance() {
        let j = layout
            .nuisance_param(n)
            .expect("a nuisance of the layout has a parameter");
        let (mean, sd) = match n {
            Nuisance::CreepScale => (1.0, settings.creep_sd),
            Nuisance::ContactAngleRatio => (
                settings.contact_angle_ratio_rad_per_mm,
                settings.contact_angle_ratio_sd,
            ),
            Nuisance::PrimaryLongitudinalStiffness
            | Nuisance::PrimaryLateralStiffness
            | Nuisance::YawDamper
            | Nuisance::PrimaryLongitudinalDamping
            | Nuisance::PrimaryLateralDamping
            | Nuisance::SecondaryLateralStiffness
            | Nuisance::SecondaryLateralDamping => (1.0, settings.suspension_sd),
            // A relative 1σ of a mass is, to first order, that of its inverse.
            Nuisance::WheelsetInverseMass
            | Nuisance::WheelsetInverseYawInertia
            | Nuisance::BogieInverseMass
            | Nuisance::BogieInverseYawInertia
            | Nuisance::CarbodyInverseMass => (1.0, settings.mass_sd),
        };
        theta[j] = mean;
        cov[(j, j)] = sd * sd;
    }
    Ok((theta, cov))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::profile_model::KnotGrid;

    fn layout() -> ProfileLayout {
        ProfileLayout::new(KnotGrid::uniform(8.0, 0.5).unwrap(), nuisance_order())
            .unwrap()
            .with_free_centre_knot()
    }

    /// Prior variance of `Σ_k w_k c_k` over wheelset 0's knots.
    fn variance(layout: &ProfileLayout, p: &Mat<f64>, w: &[(usize, f64)]) -> f64 {
        let mut v = 0.0;
        for &(ka, wa) in w {
            for &(kb, wb) in w {
                let (a, b) = (
                    layout.knot_param(0, ka).unwrap(),
                    layout.knot_param(0, kb).unwrap(),
                );
                v += wa * wb * p[(a, b)];
            }
        }
        v
    }

    #[test]
    fn the_mirror_correlation_makes_an_even_part_unlikely_and_keeps_the_prior_positive_definite() {
        let layout = layout();
        let z = layout.grid().zero_index();
        // A sideways shift δ of an odd Δr adds an even part
        // c(y) + c(−y) − 2 c(0) (≈ δ·(Δr'(y) − Δr'(0)), the height of a
        // jump that δ moves across y); the odd part c(y) − c(−y) is the
        // conicity itself.
        let even = |k: usize| [(z + k, 1.0), (z - k, 1.0), (z, -2.0)];
        let odd = |k: usize| [(z + k, 1.0), (z - k, -1.0)];
        let sides_apart = ProfileSettings {
            mirror_correlation: 0.0,
            ..Default::default()
        };
        let independent = prior(&layout, &sides_apart, [0.15; 2]).unwrap().1;
        let mirrored = ProfileSettings {
            mirror_correlation: 0.9,
            ..Default::default()
        };
        let m = prior(&layout, &mirrored, [0.15; 2]).unwrap().1;
        for k in [2, 6, 10] {
            let (ve0, vo0) = (
                variance(&layout, &independent, &even(k)),
                variance(&layout, &independent, &odd(k)),
            );
            let (ve, vo) = (
                variance(&layout, &m, &even(k)),
                variance(&layout, &m, &odd(k)),
            );
            // Independent sides: even and odd parts equally likely.
            assert!((ve0 - vo0).abs() < 1e-9 * vo0, "{ve0} {vo0}");
            // ρ_m = 0.9: the even part's variance is (1 − ρ_m)/(1 + ρ_m)
            // of the odd part's, a factor 19 smaller.
            assert!((ve / vo - 0.1 / 1.9).abs() < 1e-9, "k {k}: {ve} {vo}");
        }
        // Positive definite: a Cholesky factor exists.
        assert!(m.llt(faer::Side::Lower).is_ok());
    }
}
