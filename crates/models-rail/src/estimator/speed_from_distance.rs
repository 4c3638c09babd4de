//! The running speed of a recording that has a distance column but no speed
//! column: the distance travelled over a trailing window divided by its
//! duration.
//!
//! Odometry distances are quantised (a wheel-pulse counter gives steps of
//! about a centimetre), so the difference of two successive 1 kHz samples
//! is no speed at all (0 or 10 m/s at 1 cm and 1 ms); over a window of
//! `window_s` the quantisation error is at most one step per window
//! (0.04 m/s for 1 cm over 0.25 s). The estimate is the mean speed over
//! the window, i.e. the speed half a window ago: under an acceleration a it
//! lags by `a · window_s / 2` (0.09 m/s at 0.7 m/s², the 160 → 250 km/h run
//! of issue 21 over 2 km, 0.2 % of 160 km/h), which moves the model's creep
//! damping by as much: far inside the creep coefficients' ±30 %.

use std::collections::VecDeque;

use crate::{RailError, Result};

/// The default window (s).
pub const SPEED_WINDOW_S: f64 = 0.25;

/// A trailing-window speed from (time, distance) samples.
///
/// # Example
/// ```
/// use models_rail::estimator::SpeedFromDistance;
/// let mut speed = SpeedFromDistance::new(0.25)?;
/// let mut v = None;
/// for k in 0..=1000 {
///     let t = k as f64 * 1e-3;
///     // 60 m/s with a distance counter in whole centimetres.
///     let d = (100.0 * (60.0 * t)).floor() / 100.0;
///     v = speed.push(t, d)?;
/// }
/// assert!((v.unwrap() - 60.0).abs() < 0.05);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone)]
pub struct SpeedFromDistance {
    window_s: f64,
    samples: VecDeque<(f64, f64)>,
}

impl SpeedFromDistance {
    /// A speed over a trailing window of `window_s` seconds.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] unless `window_s` is positive and
    /// finite.
    pub fn new(window_s: f64) -> Result<Self> {
        if !(window_s.is_finite() && window_s > 0.0) {
            return Err(RailError::invalid(
                "speed_window_s",
                format!("must be positive and finite, got {window_s}"),
            ));
        }
        Ok(Self {
            window_s,
            samples: VecDeque::new(),
        })
    }

    /// Adds the sample at time `time_s` (s, increasing) and bogie distance
    /// `distance_m` (m) and returns the speed over the window (m/s), `None`
    /// until the samples span half a window.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for a time that does not increase,
    /// a distance that is not finite or decreases (a recording runs one
    /// way; DESIGN.md §2 measures the distance along the direction of
    /// travel), or a window whose distance does not increase (a standing
    /// or reversing vehicle, which the model cannot run: v > 0).
    pub fn push(&mut self, time_s: f64, distance_m: f64) -> Result<Option<f64>> {
        if !distance_m.is_finite() {
            return Err(RailError::invalid(
                "distance_m",
                format!("must be finite, got {distance_m}"),
            ));
        }
        if let Some(&(t, d)) = self.samples.back() {
            if time_s.is_nan() || time_s <= t {
                return Err(RailError::invalid(
                    "time_s",
                    format!("{time_s} s does not increase (previous {t} s)"),
                ));
            }
            if distance_m < d {
                return Err(RailError::invalid(
                    "distance_m",
                    format!("{distance_m} m decreases (previous {d} m)"),
                ));
            }
        }
        self.samples.push_back((time_s, distance_m));
        // Keep one sample at or before the window's start.
        while self.samples.len() > 2 && time_s - self.samples[1].0 >= self.window_s {
            self.samples.pop_front();
        }
        let (t0, d0) = self.samples[0];
        let span = time_s - t0;
        if span < 0.5 * self.window_s {
            return Ok(None);
        }
        let v = (distance_m - d0) / span;
        if v <= 0.0 {
            return Err(RailError::invalid(
                "distance_m",
                format!(
                    "does not increase over the {span:.3} s before t = {time_s} s: the estimator \
                     needs a moving vehicle"
                ),
            ));
        }
        Ok(Some(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Under constant acceleration the window's mean speed is the speed at
    /// its midpoint (the trapezoid rule is exact for a linear speed).
    #[test]
    fn under_constant_acceleration_it_is_the_speed_half_a_window_ago() {
        let (v0, a, window) = (44.4, 0.7, 0.25);
        let mut s = SpeedFromDistance::new(window).unwrap();
        let mut last = None;
        for k in 0..=2000 {
            let t = k as f64 * 1e-3;
            last = s.push(t, v0 * t + 0.5 * a * t * t).unwrap();
        }
        let want = v0 + a * (2.0 - 0.5 * window);
        assert!((last.unwrap() - want).abs() < 1e-9, "{last:?} vs {want}");
    }

    #[test]
    fn bad_samples_are_refused_with_the_field() {
        let mut s = SpeedFromDistance::new(0.25).unwrap();
        s.push(0.0, 10.0).unwrap();
        let field = |e: RailError| match e {
            RailError::InvalidParameter { field, .. } => field,
            other => panic!("{other}"),
        };
        assert_eq!(field(s.push(0.0, 10.1).unwrap_err()), "time_s");
        assert_eq!(field(s.push(0.001, 9.0).unwrap_err()), "distance_m");
        assert_eq!(field(s.push(0.001, f64::NAN).unwrap_err()), "distance_m");
        // Standing still for half a window.
        let mut s = SpeedFromDistance::new(0.25).unwrap();
        let mut r = Ok(None);
        for k in 0..200 {
            r = s.push(k as f64 * 1e-3, 5.0);
            if r.is_err() {
                break;
            }
        }
        assert_eq!(field(r.unwrap_err()), "distance_m");
        assert!(SpeedFromDistance::new(0.0).is_err());
        assert!(SpeedFromDistance::new(f64::INFINITY).is_err());
    }
}
