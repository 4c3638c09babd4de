//! Hollow tread wear of an S1002 wheel (docs/fleet.md, "Simulated fleet").
//!
//! Wheels in service wear most where they run: the tread band around the
//! taping line loses material and becomes concave across the wheel (a
//! "hollow" wheel). A hollow tread conforms more closely to the convex rail
//! head, so the contact point runs across the tread faster as the wheelset
//! moves laterally and the rolling-radius difference grows faster: the
//! equivalent conicity rises with wear (the usual service finding for
//! S1002-type profiles on 1:40 rails).
//!
//! The model: a smooth bell of material removed from the tread,
//!
//! ```text
//! h(S) = d · cos²(π (S − c) / (2 w))    for |S − c| < w,     0 elsewhere
//! F_worn(S) = F_S1002(S) − h(S)
//! ```
//!
//! with depth `d` (mm, the radius lost at the centre), half-width `w` (mm)
//! and centre `c` (mm from the taping line, negative towards the flange).
//! h and its slope vanish at S = c ± w, so the worn profile joins the new
//! one with continuous height and slope (the curvature steps by
//! d π²/(2 w²), as a real worn band's does at its edge); outside the band
//! the profile is the new S1002.

use std::f64::consts::PI;
use std::fmt::Write as _;

use models_rail::RailError;
use models_rail::profile::{Profile, ProfileSample, S1002};

/// The shape of a hollow-wear band (all mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HollowShape {
    /// Depth d at the centre: the radius lost there (mm, ≥ 0).
    pub depth_mm: f64,
    /// Half-width w of the worn band (mm, > 0).
    pub half_width_mm: f64,
    /// Centre c of the band, from the taping line, negative towards the
    /// flange (mm).
    pub centre_mm: f64,
}

impl HollowShape {
    /// Checks the numbers: a finite depth ≥ 0, a positive finite half-width
    /// and a band that lies on the tread of S1002 (between the start of the
    /// flange-root arc at S = −35 mm and the field-side end at +60 mm), so
    /// the flange is never worn by this model.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming `depth_mm`, `half_width_mm` or
    /// `centre_mm`.
    pub fn validate(&self) -> Result<(), RailError> {
        if !(self.depth_mm.is_finite() && self.depth_mm >= 0.0) {
            return Err(RailError::invalid(
                "depth_mm",
                format!(
                    "hollow depth must be finite and at least 0 mm, got {}",
                    self.depth_mm
                ),
            ));
        }
        if !(self.half_width_mm.is_finite() && self.half_width_mm > 0.0) {
            return Err(RailError::invalid(
                "half_width_mm",
                format!(
                    "half-width must be positive and finite, got {}",
                    self.half_width_mm
                ),
            ));
        }
        let (lo, hi) = (
            self.centre_mm - self.half_width_mm,
            self.centre_mm + self.half_width_mm,
        );
        if !(self.centre_mm.is_finite() && lo >= TREAD_MIN_MM && hi <= TREAD_MAX_MM) {
            return Err(RailError::invalid(
                "centre_mm",
                format!(
                    "the worn band {lo}…{hi} mm must lie on the tread, {TREAD_MIN_MM}…{TREAD_MAX_MM} mm from the taping line"
                ),
            ));
        }
        Ok(())
    }

    /// The material removed at `s_mm`: (h, dh/dS, d²h/dS²) in (mm, 1, 1/mm).
    pub fn removed(&self, s_mm: f64) -> (f64, f64, f64) {
        let x = s_mm - self.centre_mm;
        if x.abs() >= self.half_width_mm {
            return (0.0, 0.0, 0.0);
        }
        // d cos²(k x) = d/2 (1 + cos(2 k x)), k = π/(2w).
        let k2 = PI / self.half_width_mm;
        let (sin, cos) = (k2 * x).sin_cos();
        let d = self.depth_mm;
        (
            0.5 * d * (1.0 + cos),
            -0.5 * d * k2 * sin,
            -0.5 * d * k2 * k2 * cos,
        )
    }
}

/// Where S1002's tread begins (mm from the taping line): the start of the
/// flange-root arc (section D of the DLR polynomial form); the band may
/// reach into the tread-to-root transition (section C, −26…−35 mm) but not
/// the flange.
pub const TREAD_MIN_MM: f64 = -35.0;
/// The field-side end of S1002 (mm from the taping line).
pub const TREAD_MAX_MM: f64 = 60.0;

/// S1002 with a hollow-wear band removed (a [`Profile`], so the contact code
/// can solve it directly; [`HollowWornS1002::point_list`] writes it as a
/// file for `conicity geometry --wheel` and scenarios).
#[derive(Debug, Clone, PartialEq)]
pub struct HollowWornS1002 {
    shape: HollowShape,
    name: String,
}

impl HollowWornS1002 {
    /// The worn wheel.
    ///
    /// # Errors
    /// As [`HollowShape::validate`].
    pub fn new(shape: HollowShape) -> Result<HollowWornS1002, RailError> {
        shape.validate()?;
        Ok(HollowWornS1002 {
            shape,
            name: format!("S1002 hollow {:.3} mm", shape.depth_mm),
        })
    }

    /// The wear band.
    pub fn shape(&self) -> HollowShape {
        self.shape
    }

    /// The profile as a point list (`lateral_mm,radius_increase_mm`, the
    /// orientation of docs/geometry.md) every `step_mm` over S1002's domain,
    /// with a `#` comment header describing the wear. Numbers are written
    /// with Rust's shortest round-trip formatting, so the same shape gives
    /// the same bytes.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] (`step_mm`) unless 0 < step ≤ 1 mm.
    pub fn point_list(&self, step_mm: f64, comment: &str) -> Result<String, RailError> {
        if !(step_mm.is_finite() && step_mm > 0.0 && step_mm <= 1.0) {
            return Err(RailError::invalid(
                "step_mm",
                format!("point spacing must lie in (0, 1] mm, got {step_mm}"),
            ));
        }
        let (lo, hi) = self.domain_mm();
        let s = self.shape;
        let mut text = String::new();
        for line in comment.lines() {
            let _ = writeln!(text, "# {line}");
        }
        let _ = writeln!(
            text,
            "# S1002 with hollow wear: depth {} mm, half-width {} mm, centre {} mm from the taping line",
            s.depth_mm, s.half_width_mm, s.centre_mm
        );
        text.push_str("lateral_mm,radius_increase_mm\n");
        // Integer steps, so the grid does not drift with rounding.
        let n = ((hi - lo) / step_mm).floor() as usize;
        let mut push = |x: f64| {
            if let Some(f) = self.height_mm(x) {
                let _ = writeln!(text, "{x},{f}");
            }
        };
        for k in 0..=n {
            push(lo + k as f64 * step_mm);
        }
        if lo + n as f64 * step_mm < hi - 1e-9 {
            push(hi);
        }
        Ok(text)
    }
}

impl Profile for HollowWornS1002 {
    fn name(&self) -> &str {
        &self.name
    }

    fn domain_mm(&self) -> (f64, f64) {
        S1002.domain_mm()
    }

    fn sample(&self, lateral_mm: f64) -> Option<ProfileSample> {
        let base = S1002.sample(lateral_mm)?;
        let (h, dh, ddh) = self.shape.removed(lateral_mm);
        Some(ProfileSample {
            height_mm: base.height_mm - h,
            slope: base.slope - dh,
            second_derivative_per_mm: base.second_derivative_per_mm - ddh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPE: HollowShape = HollowShape {
        depth_mm: 0.8,
        half_width_mm: 30.0,
        centre_mm: 2.0,
    };

    #[test]
    fn depth_at_the_centre_and_nothing_outside_the_band() {
        let (h, dh, _) = SHAPE.removed(SHAPE.centre_mm);
        assert_eq!(h, SHAPE.depth_mm);
        assert_eq!(dh, 0.0);
        let worn = HollowWornS1002::new(SHAPE).unwrap();
        for s in [
            -70.0,
            -40.0,
            -28.0 - 1e-9,
            -28.0,
            32.0,
            32.0 + 1e-9,
            45.0,
            60.0,
        ] {
            // At and beyond the edges (−28 and +32 mm) the new profile.
            assert_eq!(SHAPE.removed(s), (0.0, 0.0, 0.0), "at {s}");
            assert_eq!(worn.height_mm(s), S1002.height_mm(s), "at {s}");
        }
        // Half the depth half-way out (cos²(π/4) = 1/2).
        let (h, _, _) = SHAPE.removed(SHAPE.centre_mm + 15.0);
        assert!((h - 0.4).abs() < 1e-15, "{h}");
        let (h, _, _) = SHAPE.removed(SHAPE.centre_mm - 15.0);
        assert!((h - 0.4).abs() < 1e-15, "{h}");
    }

    #[test]
    fn the_band_is_smooth_and_its_derivatives_are_consistent() {
        // Value and slope go to zero at the edges (C¹ join with the new
        // profile): just inside the edge they are O(ε²) and O(ε).
        let eps = 1e-4;
        for edge in [SHAPE.centre_mm - 30.0, SHAPE.centre_mm + 30.0] {
            let inside = if edge < SHAPE.centre_mm {
                edge + eps
            } else {
                edge - eps
            };
            let (h, dh, _) = SHAPE.removed(inside);
            let k = PI / (2.0 * 30.0);
            assert!(
                h > 0.0 && h < SHAPE.depth_mm * (k * eps).powi(2) * 1.01,
                "{h}"
            );
            assert!(dh.abs() < SHAPE.depth_mm * 2.0 * k * k * eps * 1.01, "{dh}");
        }
        // The analytic slope and curvature against central differences of
        // the value and the slope, across the band.
        let step = 1e-4;
        for i in 0..=58 {
            let s = SHAPE.centre_mm - 29.0 + i as f64;
            let (_, dh, ddh) = SHAPE.removed(s);
            let num1 = (SHAPE.removed(s + step).0 - SHAPE.removed(s - step).0) / (2.0 * step);
            let num2 = (SHAPE.removed(s + step).1 - SHAPE.removed(s - step).1) / (2.0 * step);
            assert!((dh - num1).abs() < 1e-9, "slope at {s}: {dh} vs {num1}");
            assert!(
                (ddh - num2).abs() < 1e-9,
                "curvature at {s}: {ddh} vs {num2}"
            );
        }
        // Monotone from the centre to each edge: one bell, no ripple.
        let mut last = SHAPE.depth_mm;
        for i in 1..=300 {
            let (h, _, _) = SHAPE.removed(SHAPE.centre_mm + 0.1 * i as f64);
            assert!(h <= last, "not decreasing at {i}");
            last = h;
        }
    }

    #[test]
    fn zero_depth_is_the_new_wheel() {
        let worn = HollowWornS1002::new(HollowShape {
            depth_mm: 0.0,
            ..SHAPE
        })
        .unwrap();
        for i in 0..=130 {
            let s = -70.0 + i as f64;
            assert_eq!(worn.sample(s), S1002.sample(s), "at {s}");
        }
    }

    #[test]
    fn bad_shapes_are_refused_with_the_key() {
        let bad = |shape: HollowShape, key: &str| match HollowWornS1002::new(shape) {
            Err(RailError::InvalidParameter { field, .. }) => assert_eq!(field, key),
            other => panic!("{other:?}"),
        };
        bad(
            HollowShape {
                depth_mm: -0.1,
                ..SHAPE
            },
            "depth_mm",
        );
        bad(
            HollowShape {
                depth_mm: f64::NAN,
                ..SHAPE
            },
            "depth_mm",
        );
        bad(
            HollowShape {
                half_width_mm: 0.0,
                ..SHAPE
            },
            "half_width_mm",
        );
        // Band reaching the flange root.
        bad(
            HollowShape {
                centre_mm: -10.0,
                ..SHAPE
            },
            "centre_mm",
        );
    }

    #[test]
    fn the_point_list_is_read_back_as_the_profile() {
        use models_rail::profile::{MeasuredProfile, PointListOptions};
        let worn = HollowWornS1002::new(SHAPE).unwrap();
        let text = worn.point_list(0.1, "test wheel").unwrap();
        assert!(text.starts_with("# test wheel\n# S1002 with hollow wear"));
        let read =
            MeasuredProfile::from_text(&text, "w.csv", &PointListOptions::default()).unwrap();
        assert_eq!(read.domain_mm(), (-70.0, 60.0));
        // On the tread the spline through 0.1 mm points reproduces the
        // analytic worn profile to well under a micrometre.
        for i in 0..=80 {
            let s = -25.0 + i as f64 + 0.05;
            let e = (read.height_mm(s).unwrap() - worn.height_mm(s).unwrap()).abs();
            assert!(e < 1e-5, "at {s}: {e}");
        }
        assert!(worn.point_list(0.0, "").is_err());
    }
}
