//! The rigid contact solution for one lateral displacement of the wheelset.
//!
//! For a lateral displacement y of the wheelset centre, the unknowns are the
//! wheelset's roll angle φ and its height. For a trial φ each wheel is
//! lowered onto its rail: the vertical gap between the rolled wheel and the
//! rail, minimised over the wheel profile, is that side's drop. Both wheels
//! touch when the two drops are equal; that equation in φ is solved by
//! Brent's method. The minimum-gap search scans the whole wheel profile
//! (0.2 mm) for every local minimum of the gap and refines each candidate
//! near the global one, so a second contact point (the start of a contact
//! jump, flange contact) is found rather than missed.

use serde::{Deserialize, Serialize};

use super::assembly::{Side, TrackAssembly, WHEEL_SCAN_MM};
use super::creep::HertzContactInput;
use super::wheel_side::WheelSide;
use crate::error::{RailError, Result};
use crate::scalar_search::{brent_min, brent_root};

/// Wheel points that fall beyond the rail's running surface get this gap
/// (mm) so that the minimiser steers away from them.
const OFF_RAIL_GAP_MM: f64 = 1.0e6;
/// Local minima of the coarse scan within this band (mm) of the lowest are
/// refined: it covers the scan's discretisation error (< 0.02 mm even on the
/// flange) with margin.
const CANDIDATE_BAND_MM: f64 = 0.05;
/// Two local minima closer than this on the wheel (mm) are the same contact.
const DISTINCT_CONTACT_MM: f64 = 1.0;
/// Largest roll angle searched, rad (flange climbing stays below 0.03).
const MAX_ROLL_RAD: f64 = 0.2;

/// The contact point of one wheel on its rail.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WheelRailContact {
    /// Position on the wheel profile: S, mm from the taping line, positive
    /// towards the field side (negative towards the flange).
    pub wheel_lateral_mm: f64,
    /// Position on the rail profile: u, mm from the rail profile's origin
    /// (60E1: its centre line), positive towards the field side.
    pub rail_lateral_mm: f64,
    /// Lateral position of the contact point in the track frame (y right,
    /// DESIGN.md §2), mm from the design track centre line.
    pub track_lateral_mm: f64,
    /// Rolling radius at the contact point, mm: r0 + F(S).
    pub rolling_radius_mm: f64,
    /// Contact angle relative to the track plane, rad; positive for a wheel
    /// tread that rises towards its flange (as on a cone with the flange
    /// inside), on either wheel. Includes the wheelset roll.
    pub contact_angle_rad: f64,
    /// Transverse radius of the wheel profile at the contact point, mm;
    /// negative where the tread is concave (Hertz sign convention of
    /// [`HertzContactInput`]).
    pub wheel_transverse_radius_mm: f64,
    /// Transverse radius of the rail profile at the contact point, mm;
    /// positive where the head is convex.
    pub rail_transverse_radius_mm: f64,
}

/// A second local minimum of the wheel-rail gap on one side: a potential
/// second contact point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SecondaryContact {
    /// Position on the wheel profile, mm (as [`WheelRailContact::wheel_lateral_mm`]).
    pub wheel_lateral_mm: f64,
    /// Position on the rail profile, mm.
    pub rail_lateral_mm: f64,
    /// Remaining vertical gap there, mm (0 for two-point contact).
    pub gap_mm: f64,
}

/// The rigid contact solution for one lateral displacement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactSolution {
    /// Lateral displacement of the wheelset centre relative to the track
    /// centre line, mm (positive to the right).
    pub y_mm: f64,
    /// Roll angle of the wheelset, rad, positive when the right wheel is
    /// higher (the sense of positive cant, DESIGN.md §2).
    pub roll_rad: f64,
    /// Height of the wheelset axis above the top-of-rail plane, mm.
    pub axle_height_mm: f64,
    /// The right wheel's contact.
    pub right: WheelRailContact,
    /// The left wheel's contact.
    pub left: WheelRailContact,
    /// A second near-contact on the right wheel, if its gap is within 0.05 mm.
    pub right_secondary: Option<SecondaryContact>,
    /// A second near-contact on the left wheel, if its gap is within 0.05 mm.
    pub left_secondary: Option<SecondaryContact>,
}

impl ContactSolution {
    /// Rolling radius difference Δr = r_right − r_left, mm (DESIGN.md §4,
    /// paper Eq. 12: positive for y > 0).
    pub fn delta_r_mm(&self) -> f64 {
        self.right.rolling_radius_mm - self.left.rolling_radius_mm
    }

    /// Contact angle difference γ_right − γ_left, rad.
    pub fn contact_angle_difference_rad(&self) -> f64 {
        self.right.contact_angle_rad - self.left.contact_angle_rad
    }

    /// The contact of one side.
    pub fn contact(&self, side: WheelSide) -> &WheelRailContact {
        match side {
            WheelSide::Right => &self.right,
            WheelSide::Left => &self.left,
        }
    }

    /// Hertz input for one side's contact with the given normal load and
    /// material (E in Pa, ν).
    pub fn hertz_input(
        &self,
        side: WheelSide,
        wheel_load_n: f64,
        youngs_modulus_pa: f64,
        poisson_ratio: f64,
    ) -> HertzContactInput {
        let c = self.contact(side);
        HertzContactInput {
            wheel_load_n,
            rolling_radius_m: c.rolling_radius_mm * 1e-3,
            wheel_transverse_radius_m: c.wheel_transverse_radius_mm * 1e-3,
            rail_transverse_radius_m: c.rail_transverse_radius_mm * 1e-3,
            youngs_modulus_pa,
            poisson_ratio,
        }
    }
}

/// The lowest point of the gap on one side, in that side's frame.
#[derive(Clone, Copy, Debug)]
struct SideMin {
    /// Minimum gap (wheel above rail) with the wheelset centre at height 0, mm.
    gap: f64,
    /// Wheel profile coordinate S at the minimum, mm.
    s: f64,
    /// Side-frame lateral position of the contact point, mm.
    y: f64,
    secondary: Option<(f64, f64, f64)>,
}

impl Side {
    /// Side-frame position of the wheel's lowest generator at S for wheelset
    /// displacement `y` and roll (cos φ, sin φ), φ > 0 raising the field side.
    #[inline]
    fn wheel_point(&self, s: f64, y: f64, cos: f64, sin: f64) -> Option<(f64, f64)> {
        let f = self.wheel.height_mm(s)?;
        let ell = self.taping_line + s;
        let hw = -(self.r0 + f);
        Some((y + ell * cos - hw * sin, ell * sin + hw * cos))
    }

    #[inline]
    fn gap(&self, s: f64, y: f64, cos: f64, sin: f64) -> f64 {
        match self.wheel_point(s, y, cos, sin) {
            Some((yw, hw)) => match self.surface.eval(yw) {
                Some((hr, _)) => hw - hr,
                None => OFF_RAIL_GAP_MM,
            },
            None => OFF_RAIL_GAP_MM,
        }
    }

    /// Minimum vertical wheel-rail gap for displacement `y` and roll `phi`
    /// (side frame), with every other local minimum near it.
    fn min_gap(&self, y: f64, phi: f64) -> Result<SideMin> {
        let (cos, sin) = (phi.cos(), phi.sin());
        // Only wheel points that can be above the rail: |Yw − (y + ℓ)| is at
        // most |ℓ|(1 − cos φ) + |h_w| |sin φ|.
        let (r_lo, r_hi) = self.surface.range();
        let scan = &self.wheel_scan;
        let max_ell = scan[0].1.abs().max(scan[scan.len() - 1].1.abs());
        let max_hw = scan.iter().map(|p| p.2.abs()).fold(0.0, f64::max);
        let margin = max_ell * (1.0 - cos) + max_hw * sin.abs() + 2.0 * WHEEL_SCAN_MM;
        let first = scan.partition_point(|p| y + p.1 < r_lo - margin);
        let last = scan.partition_point(|p| y + p.1 <= r_hi + margin);
        let inv_dy = 1.0 / self.surface.dy;
        let mut gaps = Vec::with_capacity(last.saturating_sub(first));
        let mut lowest = f64::INFINITY;
        for &(_, ell, hw) in &scan[first..last] {
            let yw = y + ell * cos - hw * sin;
            let g = match self.surface.height_linear(yw, inv_dy) {
                Some(hr) => ell * sin + hw * cos - hr,
                None => f64::INFINITY,
            };
            lowest = lowest.min(g);
            gaps.push(g);
        }
        let n = gaps.len();
        if !lowest.is_finite() {
            return Err(RailError::NoContact {
                y_mm: y,
                message: "no part of the wheel is above the rail".into(),
            });
        }
        let mut refined: Vec<(f64, f64)> = Vec::new();
        for i in 0..n {
            let g = gaps[i];
            let left_ok = i == 0 || g <= gaps[i - 1];
            let right_ok = i + 1 == n || g <= gaps[i + 1];
            if g.is_finite() && left_ok && right_ok && g <= lowest + CANDIDATE_BAND_MM {
                let s_i = scan[first + i].0;
                let a = (s_i - WHEEL_SCAN_MM).max(self.wheel_range.0);
                let b = (s_i + WHEEL_SCAN_MM).min(self.wheel_range.1);
                let (s, g) = brent_min(|s| self.gap(s, y, cos, sin), a, b, 1e-9);
                if !refined
                    .iter()
                    .any(|&(s0, _)| (s0 - s).abs() < DISTINCT_CONTACT_MM)
                {
                    refined.push((s, g));
                } else if let Some(r) = refined
                    .iter_mut()
                    .find(|(s0, g0)| (*s0 - s).abs() < DISTINCT_CONTACT_MM && g < *g0)
                {
                    *r = (s, g);
                }
            }
        }
        refined.sort_by(|a, b| a.1.total_cmp(&b.1));
        let &(s, gap) = refined.first().ok_or_else(|| RailError::Numerical {
            context: "wheel-rail contact search".into(),
            message: format!("no gap minimum found at y = {y} mm"),
        })?;
        let (yw, _) = self
            .wheel_point(s, y, cos, sin)
            .ok_or_else(|| RailError::NoContact {
                y_mm: y,
                message: "contact point outside the wheel profile".into(),
            })?;
        let edge = 1e-6;
        if gap >= OFF_RAIL_GAP_MM * 0.5
            || yw <= r_lo + edge
            || yw >= r_hi - edge
            || s <= self.wheel_range.0 + edge
            || s >= self.wheel_range.1 - edge
        {
            return Err(RailError::NoContact {
                y_mm: y,
                message: format!(
                    "contact would lie at the end of the wheel profile `{}` (S = {s:.3} mm) \
                     or of the rail profile `{}`",
                    self.wheel.name(),
                    self.rail.name()
                ),
            });
        }
        let secondary = refined.get(1).and_then(|&(s2, g2)| {
            let (y2, _) = self.wheel_point(s2, y, cos, sin)?;
            Some((s2, y2, g2 - gap))
        });
        Ok(SideMin {
            gap,
            s,
            y: yw,
            secondary,
        })
    }

    /// Rail profile coordinate u of the side-frame lateral position `y`.
    fn rail_u(&self, y: f64) -> f64 {
        let p = &self.placement;
        let mut u = self.surface.u_at(y);
        for _ in 0..3 {
            let Some(r) = self.rail.sample(u) else { break };
            let y_u = p.y_origin + u * p.cos - r.height_mm * p.sin;
            let dy_du = p.cos - r.slope * p.sin;
            if dy_du.abs() <= 1e-12 {
                break;
            }
            u -= (y_u - y) / dy_du;
        }
        u
    }

    /// The contact description at a found minimum; `phi` is the side-frame
    /// roll and `mirror` is −1 for the left side (side frame → track frame).
    fn describe(&self, m: &SideMin, phi: f64, mirror: f64) -> Result<WheelRailContact> {
        let w = self.wheel.sample(m.s).ok_or_else(|| RailError::Numerical {
            context: "contact description".into(),
            message: format!("wheel profile undefined at S = {} mm", m.s),
        })?;
        let u = self.rail_u(m.y);
        let r = self.rail.sample(u).ok_or_else(|| RailError::Numerical {
            context: "contact description".into(),
            message: format!("rail profile undefined at u = {u} mm"),
        })?;
        let radius = |curvature: f64| {
            if curvature == 0.0 {
                f64::INFINITY
            } else {
                -1.0 / curvature
            }
        };
        Ok(WheelRailContact {
            wheel_lateral_mm: m.s,
            rail_lateral_mm: u,
            track_lateral_mm: mirror * m.y,
            rolling_radius_mm: self.r0 + w.height_mm,
            contact_angle_rad: (-w.slope).atan() + phi,
            wheel_transverse_radius_mm: radius(w.curvature_per_mm()),
            rail_transverse_radius_mm: radius(r.curvature_per_mm()),
        })
    }

    fn secondary(&self, m: &SideMin) -> Option<SecondaryContact> {
        m.secondary.map(|(s, y, gap)| SecondaryContact {
            wheel_lateral_mm: s,
            rail_lateral_mm: self.rail_u(y),
            gap_mm: gap,
        })
    }
}

impl TrackAssembly {
    /// Rigid contact solution for the wheelset displaced `y_mm` (mm, positive
    /// to the right) from the track centre line, without yaw.
    ///
    /// Fails with [`RailError::NoContact`] where the wheels would leave their
    /// rails' profiles (far beyond flange contact).
    ///
    /// ```
    /// use models_rail::contact::{AssemblyParameters, TrackAssembly};
    /// let track = TrackAssembly::s1002_60e1(AssemblyParameters::default())?;
    /// let s = track.solve(3.0)?;
    /// assert!(s.delta_r_mm() > 0.0 && s.roll_rad > 0.0); // right wheel on the larger radius
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn solve(&self, y_mm: f64) -> Result<ContactSolution> {
        self.solve_from(y_mm, 0.0)
    }

    /// [`TrackAssembly::solve`] starting the roll search at `roll_guess_rad`
    /// (a neighbouring solution's roll speeds up a sweep).
    pub(crate) fn solve_from(&self, y_mm: f64, roll_guess_rad: f64) -> Result<ContactSolution> {
        if !y_mm.is_finite() {
            return Err(RailError::invalid(
                "y_mm",
                format!("must be finite, got {y_mm}"),
            ));
        }
        let mut failure: Option<RailError> = None;
        // The last evaluation is kept: the converged one is the solution.
        let mut last: Option<(f64, SideMin, SideMin)> = None;
        let mut residual = |phi: f64| -> f64 {
            let sides = self
                .right
                .min_gap(y_mm, phi)
                .and_then(|r| self.left.min_gap(-y_mm, -phi).map(|l| (r, l)))
                .map_err(|e| match e {
                    // The left side works in its mirrored frame: report the
                    // wheelset's own displacement.
                    RailError::NoContact { message, .. } => RailError::NoContact { y_mm, message },
                    other => other,
                });
            match sides {
                Ok((r, l)) => {
                    last = Some((phi, r, l));
                    r.gap - l.gap
                }
                Err(e) => {
                    failure.get_or_insert(e);
                    f64::NAN
                }
            }
        };
        // Equal drops to within 1e-11 mm (the gaps are computed to ~1e-13 mm):
        // the roll is then exact to ~1e-14 rad.
        const RESIDUAL_TOL_MM: f64 = 1e-11;
        // d(residual)/dφ ≈ the lateral spacing of the two contact points.
        let arm = self.right.taping_line + self.left.taping_line;
        let mut root = None;
        let mut bracket = None;
        // Secant steps from the guess (superlinear where the contact moves
        // smoothly); a sign change hands over to Brent's method.
        let (mut p0, mut f0) = (roll_guess_rad, residual(roll_guess_rad));
        if f0.abs() <= RESIDUAL_TOL_MM {
            root = Some(p0);
        } else if f0.is_finite() {
            let mut p1 = p0 - f0 / arm;
            let mut f1 = residual(p1);
            for _ in 0..6 {
                if !f1.is_finite() {
                    break;
                }
                if f1.abs() <= RESIDUAL_TOL_MM {
                    root = Some(p1);
                    break;
                }
                if f0 * f1 < 0.0 {
                    bracket = Some((p0, p1, f0, f1));
                    break;
                }
                let p2 = p1 - f1 * (p1 - p0) / (f1 - f0);
                if !p2.is_finite() || p2.abs() > MAX_ROLL_RAD {
                    break;
                }
                (p0, f0) = (p1, f1);
                p1 = p2;
                f1 = residual(p1);
            }
        }
        if root.is_none() && bracket.is_none() && f0.is_finite() {
            // Expanding search from the guess for a sign change.
            let phi0 = roll_guess_rad;
            let f_guess = residual(phi0);
            if f_guess.is_finite() {
                let direction = -f_guess.signum();
                let mut step = (f_guess.abs() / arm).max(1e-9);
                let (mut a, mut fa) = (phi0, f_guess);
                while step < MAX_ROLL_RAD {
                    let b = (phi0 + direction * step).clamp(-MAX_ROLL_RAD, MAX_ROLL_RAD);
                    let fb = residual(b);
                    if !fb.is_finite() {
                        break;
                    }
                    if fa * fb <= 0.0 {
                        bracket = Some((a, b, fa, fb));
                        break;
                    }
                    a = b;
                    fa = fb;
                    step *= 2.0;
                }
            }
        }
        if root.is_none() {
            root =
                bracket.and_then(|(a, b, fa, fb)| brent_root(&mut residual, a, b, fa, fb, 1e-14));
        }
        if let Some(e) = failure {
            return Err(e);
        }
        let phi = root.ok_or_else(|| RailError::NoContact {
            y_mm,
            message: format!(
                "no roll angle within ±{MAX_ROLL_RAD} rad puts both wheels on their rails"
            ),
        })?;
        let (right, left) = match last {
            Some((p, r, l)) if p == phi => (r, l),
            _ => (
                self.right.min_gap(y_mm, phi)?,
                self.left.min_gap(-y_mm, -phi)?,
            ),
        };
        Ok(ContactSolution {
            y_mm,
            roll_rad: phi,
            axle_height_mm: -0.5 * (right.gap + left.gap),
            right: self.right.describe(&right, phi, 1.0)?,
            left: self.left.describe(&left, -phi, -1.0)?,
            right_secondary: self.right.secondary(&right),
            left_secondary: self.left.secondary(&left),
        })
    }
}
