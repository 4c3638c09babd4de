//! The wheelset on its track: where the wheels and rails are, before any
//! lateral displacement.
//!
//! Every side (right, left) is handled in its own *side frame*: lateral
//! coordinate positive towards that side's field side, height up, origin on
//! the track centre line at the top-of-rail level. For the right side this is
//! the track frame of DESIGN.md §2 with z flipped (y right, height up); the
//! left side is its mirror image. A wheelset displacement y and roll φ
//! (right side up) appear in the left side frame as −y and −φ.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::wheel_side::WheelSide;
use crate::error::{RailError, Result};
use crate::profile::{Profile, Rail60E1, S1002};
use crate::scalar_search::brent_min;

/// Track and wheelset dimensions (defaults: DESIGN.md §4 and §6).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AssemblyParameters {
    /// Rail inclination 1:n towards the track centre (n = 40 means 1:40);
    /// `f64::INFINITY` for vertical rails.
    pub inclination_n: f64,
    /// Track gauge, mm, between the gauge faces at
    /// [`gauge_measuring_depth_mm`](Self::gauge_measuring_depth_mm) below the
    /// running surface.
    pub gauge_mm: f64,
    /// Depth below the top of rail at which the gauge is measured, mm (14 mm,
    /// EN 13848-1).
    pub gauge_measuring_depth_mm: f64,
    /// Distance between the inner faces (flange backs) of the two wheels, mm.
    pub back_to_back_mm: f64,
    /// Lateral distance from the flange back to the taping line of the wheel
    /// profile, mm (70 mm for EN 13715 profiles such as S1002). With the
    /// defaults the taping lines are 1500 mm apart (b0 = 0.75 m).
    pub flange_back_to_taping_line_mm: f64,
    /// Rolling radius of the right wheel at its taping line, mm.
    pub nominal_radius_right_mm: f64,
    /// Rolling radius of the left wheel at its taping line, mm.
    pub nominal_radius_left_mm: f64,
}

impl Default for AssemblyParameters {
    fn default() -> Self {
        AssemblyParameters {
            inclination_n: 40.0,
            gauge_mm: 1435.0,
            gauge_measuring_depth_mm: 14.0,
            back_to_back_mm: 1360.0,
            flange_back_to_taping_line_mm: S1002::FLANGE_BACK_TO_TAPING_LINE_MM,
            nominal_radius_right_mm: 460.0,
            nominal_radius_left_mm: 460.0,
        }
    }
}

impl AssemblyParameters {
    /// Defaults with the given inclination 1:n and gauge (mm).
    pub fn with_inclination_and_gauge(inclination_n: f64, gauge_mm: f64) -> AssemblyParameters {
        AssemblyParameters {
            inclination_n,
            gauge_mm,
            ..AssemblyParameters::default()
        }
    }

    /// Checks every value; errors name the field (`assembly.<field>`).
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    format!("assembly.{field}"),
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        if self.inclination_n.is_nan() || self.inclination_n <= 1.0 {
            return Err(RailError::invalid(
                "assembly.inclination_n",
                format!(
                    "rail inclination 1:n needs n > 1 (or infinity for vertical rails), got {}",
                    self.inclination_n
                ),
            ));
        }
        positive("gauge_mm", self.gauge_mm)?;
        positive("gauge_measuring_depth_mm", self.gauge_measuring_depth_mm)?;
        positive("back_to_back_mm", self.back_to_back_mm)?;
        positive("nominal_radius_right_mm", self.nominal_radius_right_mm)?;
        positive("nominal_radius_left_mm", self.nominal_radius_left_mm)?;
        if !self.flange_back_to_taping_line_mm.is_finite() {
            return Err(RailError::invalid(
                "assembly.flange_back_to_taping_line_mm",
                "must be finite",
            ));
        }
        if self.back_to_back_mm >= self.gauge_mm {
            return Err(RailError::invalid(
                "assembly.back_to_back_mm",
                format!(
                    "back-to-back {} mm must be smaller than the gauge {} mm",
                    self.back_to_back_mm, self.gauge_mm
                ),
            ));
        }
        Ok(())
    }

    /// Rail inclination angle θ = atan(1/n), rad.
    pub fn inclination_rad(&self) -> f64 {
        (1.0 / self.inclination_n).atan()
    }
}

/// Lateral step of the rail's resampled running surface, mm.
const RAIL_GRID_MM: f64 = 0.02;
/// Step of the fine rail profile scan used to place the rail, mm.
const RAIL_SCAN_MM: f64 = 0.005;
/// Steepest rail surface (|dh/dy| in the side frame) kept: beyond it the
/// head is practically vertical; wheel flanges touch at slopes below 4.
const MAX_RAIL_SLOPE: f64 = 30.0;
/// Lateral step of the coarse wheel scan used to find the contact
/// candidates, mm.
pub(crate) const WHEEL_SCAN_MM: f64 = 0.2;

/// A rail's running surface as seen from above, in its side frame: height
/// and slope on a uniform lateral grid, with the rail-profile coordinate u of
/// every node. Cubic Hermite interpolation between nodes (value and slope are
/// continuous).
#[derive(Clone, Debug)]
pub(crate) struct RailSurface {
    pub y0: f64,
    pub dy: f64,
    pub h: Vec<f64>,
    pub slope: Vec<f64>,
    pub u: Vec<f64>,
}

impl RailSurface {
    /// Lateral extent (first node, last node), mm.
    pub fn range(&self) -> (f64, f64) {
        (self.y0, self.y0 + self.dy * (self.h.len() - 1) as f64)
    }

    /// Height and slope at `y`, or `None` outside the surface.
    #[inline]
    pub fn eval(&self, y: f64) -> Option<(f64, f64)> {
        let x = (y - self.y0) / self.dy;
        if !(x >= 0.0 && x <= (self.h.len() - 1) as f64) {
            return None;
        }
        let k = (x as usize).min(self.h.len() - 2);
        let t = x - k as f64;
        let (h0, h1) = (self.h[k], self.h[k + 1]);
        let (m0, m1) = (self.slope[k] * self.dy, self.slope[k + 1] * self.dy);
        let t2 = t * t;
        let t3 = t2 * t;
        let value = (2.0 * t3 - 3.0 * t2 + 1.0) * h0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * h1
            + (t3 - t2) * m1;
        let d = (6.0 * t2 - 6.0 * t) * h0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (-6.0 * t2 + 6.0 * t) * h1
            + (3.0 * t2 - 2.0 * t) * m1;
        Some((value, d / self.dy))
    }

    /// Height at `y` by linear interpolation between nodes (cheaper, for the
    /// coarse contact scan; error below 2e-4 mm on the 0.02 mm grid even at
    /// the gauge corner), or `None` outside the surface.
    #[inline]
    pub fn height_linear(&self, y: f64, inv_dy: f64) -> Option<f64> {
        let x = (y - self.y0) * inv_dy;
        let last = self.h.len() - 1;
        if !(x >= 0.0 && x <= last as f64) {
            return None;
        }
        let k = (x as usize).min(last - 1);
        let t = x - k as f64;
        let (h0, h1) = (self.h[k], self.h[k + 1]);
        Some(h0 + t * (h1 - h0))
    }

    /// Rail-profile coordinate u at lateral position `y` (linear between
    /// nodes; refined by the caller where precision matters).
    pub fn u_at(&self, y: f64) -> f64 {
        let x = ((y - self.y0) / self.dy).clamp(0.0, (self.u.len() - 1) as f64);
        let k = (x as usize).min(self.u.len() - 2);
        let t = x - k as f64;
        (1.0 - t) * self.u[k] + t * self.u[k + 1]
    }
}

/// How a rail profile sits in its side frame: rotated by the inclination θ
/// towards the track centre, then translated.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RailPlacement {
    pub cos: f64,
    pub sin: f64,
    pub y_origin: f64,
    pub h_origin: f64,
}

impl RailPlacement {
    /// Side-frame (y, h) of the rail profile point (u, z).
    #[inline]
    pub fn place(&self, u: f64, z: f64) -> (f64, f64) {
        // The rail's up axis tilts towards the track centre (−y in the side
        // frame): counter-clockwise rotation by θ seen from behind.
        (
            self.y_origin + u * self.cos - z * self.sin,
            self.h_origin + u * self.sin + z * self.cos,
        )
    }

    /// Side-frame slope dh/dy of a profile with slope dz/du.
    #[inline]
    pub fn slope(&self, dz_du: f64) -> f64 {
        (self.sin + dz_du * self.cos) / (self.cos - dz_du * self.sin)
    }
}

/// One side of the wheelset/track: its wheel, its rail and their placement.
#[derive(Clone, Debug)]
pub(crate) struct Side {
    pub wheel: Arc<dyn Profile>,
    pub rail: Arc<dyn Profile>,
    /// Rolling radius at the taping line, mm.
    pub r0: f64,
    /// Lateral distance of the taping line from the wheelset centre, mm.
    pub taping_line: f64,
    /// Wheel profile range used for contact (the domain, less 0.01 mm at each
    /// end where a profile may turn vertical).
    pub wheel_range: (f64, f64),
    /// Coarse wheel scan: (S, ℓ, h_w) with ℓ = taping_line + S the lateral
    /// position and h_w = −(r0 + F(S)) the height of the wheel's lowest
    /// generator in the (unrolled) wheelset frame, mm.
    pub wheel_scan: Vec<(f64, f64, f64)>,
    pub placement: RailPlacement,
    pub surface: RailSurface,
}

impl Side {
    fn new(
        wheel: Arc<dyn Profile>,
        rail: Arc<dyn Profile>,
        params: &AssemblyParameters,
        r0: f64,
        side_name: &str,
    ) -> Result<Side> {
        let taping_line = 0.5 * params.back_to_back_mm + params.flange_back_to_taping_line_mm;
        let (s_lo, s_hi) = wheel.domain_mm();
        let wheel_range = (s_lo + 0.01, s_hi - 0.01);
        if wheel_range.1 <= wheel_range.0 + 2.0 * WHEEL_SCAN_MM {
            return Err(RailError::invalid(
                format!("wheel_{side_name}"),
                format!("wheel profile `{}` is too narrow", wheel.name()),
            ));
        }
        let n = ((wheel_range.1 - wheel_range.0) / WHEEL_SCAN_MM).ceil() as usize;
        let mut wheel_scan = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let s = (wheel_range.0 + i as f64 * WHEEL_SCAN_MM).min(wheel_range.1);
            let f = wheel
                .height_mm(s)
                .filter(|f| f.is_finite())
                .ok_or_else(|| {
                    RailError::invalid(
                        format!("wheel_{side_name}"),
                        format!(
                            "wheel profile `{}` has no finite value at S = {s} mm",
                            wheel.name()
                        ),
                    )
                })?;
            if r0 + f <= 0.0 {
                return Err(RailError::invalid(
                    format!("wheel_{side_name}"),
                    format!("rolling radius r0 + F(S) is not positive at S = {s} mm"),
                ));
            }
            wheel_scan.push((s, taping_line + s, -(r0 + f)));
        }
        let (placement, surface) = place_rail(rail.as_ref(), params, side_name)?;
        Ok(Side {
            wheel,
            rail,
            r0,
            taping_line,
            wheel_range,
            wheel_scan,
            placement,
            surface,
        })
    }
}

/// Places a rail in its side frame (top of rail at height 0, gauge point at
/// half the gauge) and resamples its running surface on a uniform grid.
fn place_rail(
    rail: &dyn Profile,
    params: &AssemblyParameters,
    side_name: &str,
) -> Result<(RailPlacement, RailSurface)> {
    let field = format!("rail_{side_name}");
    let theta = params.inclination_rad();
    let mut placement = RailPlacement {
        cos: theta.cos(),
        sin: theta.sin(),
        y_origin: 0.0,
        h_origin: 0.0,
    };
    let (u_lo, u_hi) = rail.domain_mm();
    let n = ((u_hi - u_lo) / RAIL_SCAN_MM).ceil() as usize;
    // Fine scan: (u, y, h, side-frame slope) of the unplaced, inclined rail.
    let mut scan = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let u = (u_lo + i as f64 * RAIL_SCAN_MM).min(u_hi);
        if let Some(p) = rail.sample(u) {
            let (y, h) = placement.place(u, p.height_mm);
            let denominator = placement.cos - p.slope * placement.sin;
            let slope = if p.slope.is_finite() && denominator > 0.0 {
                placement.slope(p.slope)
            } else {
                f64::INFINITY
            };
            scan.push((u, y, h, slope));
        }
    }
    let top = scan
        .iter()
        .enumerate()
        .filter(|(_, p)| p.2.is_finite())
        .max_by(|a, b| a.1.2.total_cmp(&b.1.2))
        .map(|(i, _)| i)
        .ok_or_else(|| {
            RailError::invalid(
                &field,
                format!("rail profile `{}` has no points", rail.name()),
            )
        })?;
    // Refine the top between the neighbouring scan points.
    let h_of = |u: f64| {
        rail.sample(u)
            .map(|p| placement.place(u, p.height_mm).1)
            .unwrap_or(f64::NEG_INFINITY)
    };
    let (a, b) = (
        scan[top.saturating_sub(1)].0,
        scan[(top + 1).min(scan.len() - 1)].0,
    );
    let (_, neg_top) = brent_min(|u| -h_of(u), a, b, 1e-12);
    let h_top = (-neg_top).max(scan[top].2);
    // The running surface seen from above: from the top outwards while the
    // lateral position keeps moving outwards and the surface is not vertical.
    let visible = |p: &(f64, f64, f64, f64)| p.3.is_finite() && p.3.abs() <= MAX_RAIL_SLOPE;
    let mut first = top;
    while first > 0 && visible(&scan[first - 1]) && scan[first - 1].1 < scan[first].1 {
        first -= 1;
    }
    let mut last = top;
    while last + 1 < scan.len() && visible(&scan[last + 1]) && scan[last + 1].1 > scan[last].1 {
        last += 1;
    }
    // Gauge point: where the gauge side (lower u) first rises to the gauge
    // measuring level, scanning from the gauge-side end of the profile.
    let level = h_top - params.gauge_measuring_depth_mm;
    let crossing = (0..top).find(|&i| scan[i].2 < level && scan[i + 1].2 >= level);
    let Some(i) = crossing else {
        let lowest = scan[..=top]
            .iter()
            .map(|p| p.2)
            .fold(f64::INFINITY, f64::min);
        return Err(RailError::invalid(
            &field,
            format!(
                "rail profile `{}` reaches only {:.3} mm below its top on the gauge side; \
                 the gauge is measured {} mm below",
                rail.name(),
                h_top - lowest,
                params.gauge_measuring_depth_mm
            ),
        ));
    };
    let height_at = |u: f64| {
        rail.sample(u)
            .map(|p| placement.place(u, p.height_mm))
            .unwrap_or((f64::NAN, f64::NAN))
    };
    let (mut lo, mut hi) = (scan[i].0, scan[i + 1].0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if height_at(mid).1 < level {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let y_gauge = height_at(0.5 * (lo + hi)).0;
    placement.y_origin = 0.5 * params.gauge_mm - y_gauge;
    placement.h_origin = -h_top;

    // Resample the visible surface on a uniform lateral grid.
    let (y_first, y_last) = (scan[first].1, scan[last].1);
    let count = ((y_last - y_first) / RAIL_GRID_MM).floor() as usize;
    if count < 10 {
        return Err(RailError::invalid(
            &field,
            format!(
                "rail profile `{}` has too small a running surface",
                rail.name()
            ),
        ));
    }
    let y0_unplaced = y_first + 0.5 * ((y_last - y_first) - count as f64 * RAIL_GRID_MM);
    let mut surface = RailSurface {
        y0: y0_unplaced + placement.y_origin,
        dy: RAIL_GRID_MM,
        h: Vec::with_capacity(count + 1),
        slope: Vec::with_capacity(count + 1),
        u: Vec::with_capacity(count + 1),
    };
    let mut j = first;
    for k in 0..=count {
        let y = y0_unplaced + k as f64 * RAIL_GRID_MM;
        while j + 1 < last && scan[j + 1].1 < y {
            j += 1;
        }
        // Bisection on u between the bracketing scan points (y is monotone).
        let (mut lo, mut hi) = (scan[j].0, scan[(j + 1).min(last)].0);
        let y_of = |u: f64| {
            rail.sample(u)
                .map(|p| u * placement.cos - p.height_mm * placement.sin)
                .unwrap_or(f64::NAN)
        };
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if y_of(mid) < y {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let u = 0.5 * (lo + hi);
        let p = rail.sample(u).ok_or_else(|| RailError::Numerical {
            context: format!("placing rail `{}`", rail.name()),
            message: format!("profile undefined at u = {u} mm"),
        })?;
        let (_, h) = placement.place(u, p.height_mm);
        surface.h.push(h);
        surface.slope.push(placement.slope(p.slope));
        surface.u.push(u);
    }
    Ok((placement, surface))
}

/// A wheelset on its track: the two wheel profiles, the two rail profiles,
/// and the [`AssemblyParameters`] that place them.
///
/// Building it places the rails (inclination, gauge at 14 mm below the top of
/// rail) and prepares the profiles for the contact search; the contact
/// solution for a lateral displacement is [`TrackAssembly::solve`].
#[derive(Clone, Debug)]
pub struct TrackAssembly {
    params: AssemblyParameters,
    pub(crate) right: Side,
    pub(crate) left: Side,
}

impl TrackAssembly {
    /// An assembly with individual profiles for every wheel and rail (worn
    /// wheels differ; so do the rails of a curve). Profiles follow the
    /// orientation of [`crate::profile`] (lateral positive towards the field
    /// side), so the same profile serves either side.
    pub fn new(
        params: AssemblyParameters,
        wheel_right: Arc<dyn Profile>,
        wheel_left: Arc<dyn Profile>,
        rail_right: Arc<dyn Profile>,
        rail_left: Arc<dyn Profile>,
    ) -> Result<TrackAssembly> {
        params.validate()?;
        let right = Side::new(
            wheel_right,
            rail_right,
            &params,
            params.nominal_radius_right_mm,
            "right",
        )?;
        let left = Side::new(
            wheel_left,
            rail_left,
            &params,
            params.nominal_radius_left_mm,
            "left",
        )?;
        Ok(TrackAssembly {
            params,
            right,
            left,
        })
    }

    /// The same wheel profile on both wheels and the same rail profile on
    /// both rails.
    pub fn symmetric(
        params: AssemblyParameters,
        wheel: Arc<dyn Profile>,
        rail: Arc<dyn Profile>,
    ) -> Result<TrackAssembly> {
        TrackAssembly::new(params, wheel.clone(), wheel, rail.clone(), rail)
    }

    /// S1002 wheels on 60E1 rails.
    ///
    /// ```
    /// use models_rail::contact::{AssemblyParameters, TrackAssembly};
    /// let track = TrackAssembly::s1002_60e1(AssemblyParameters::default())?; // 1:40, 1435 mm
    /// let centred = track.solve(0.0)?;
    /// assert!(centred.delta_r_mm().abs() < 1e-9);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn s1002_60e1(params: AssemblyParameters) -> Result<TrackAssembly> {
        TrackAssembly::symmetric(params, Arc::new(S1002::new()), Arc::new(Rail60E1::new()))
    }

    /// The parameters this assembly was built with.
    pub fn params(&self) -> &AssemblyParameters {
        &self.params
    }

    /// Names of the profiles: (wheel right, wheel left, rail right, rail left).
    pub fn profile_names(&self) -> [&str; 4] {
        [
            self.right.wheel.name(),
            self.left.wheel.name(),
            self.right.rail.name(),
            self.left.rail.name(),
        ]
    }

    /// Where a rail profile's origin (60E1: crown top on its centre line)
    /// sits in its side frame: (lateral distance from the track centre line,
    /// height relative to the top of rail), mm. The rails are rotated by the
    /// inclination about this point.
    pub fn rail_origin_mm(&self, side: WheelSide) -> (f64, f64) {
        let p = match side {
            WheelSide::Right => &self.right.placement,
            WheelSide::Left => &self.left.placement,
        };
        (p.y_origin, p.h_origin)
    }

    /// The right rail's running surface in the track frame (y right, height
    /// up, 0 at the top of rail): `(y_mm, height_mm)` on its 0.02 mm grid.
    /// Mirror it (y → −y) with the left profile for the left rail.
    pub fn rail_surface_right(&self) -> Vec<(f64, f64)> {
        let s = &self.right.surface;
        s.h.iter()
            .enumerate()
            .map(|(k, &h)| (s.y0 + k as f64 * s.dy, h))
            .collect()
    }
}
