//! Speed profiles: the `[[speed]]` tables of a scenario.
//!
//! DESIGN.md §5 runs its scenarios at a constant 250 km/h; a measured
//! service recording does not keep its speed. A profile is a list of
//! [`SpeedSegment`]s, in order, each a length of the bogie's travel over
//! which the speed goes **linearly in distance** from the previous
//! segment's end speed (the scenario's `speed_kmh` for the first) to its
//! own end speed; after the last segment the speed stays at the last end
//! speed (and before the start, for track the bodies ahead of or behind the
//! bogie centre look up, at the start speed).
//!
//! Linear in distance, v(s) = v₀ + g (s − s₀) with g = (v₁ − v₀)/L (1/s),
//! gives ds/dt = v₀ + g (s − s₀), whose solution from (t₀, s₀) is closed:
//!
//! ```text
//! s(t) − s₀ = (v₀/g) (e^{g (t − t₀)} − 1)     (g ≠ 0),   v₀ (t − t₀)   (g = 0)
//! v(t)      = v₀ e^{g (t − t₀)}
//! t(s) − t₀ = ln(1 + g (s − s₀)/v₀) / g       (g ≠ 0),   (s − s₀)/v₀   (g = 0)
//! dv/dt     = g v(t)
//! ```
//!
//! so the truth's distance is exact, not an integrated approximation (it is
//! evaluated with `expm1` and `ln_1p`, which keep their relative accuracy
//! for small g τ). Consecutive stretches of equal constant speed are merged,
//! so a profile whose end speeds all equal the start speed is the constant
//! speed bit for bit.

use crate::{RailError, Result};

/// One `[[speed]]` table: over `length_m` of the bogie's travel the speed
/// goes linearly in distance to `end_speed_mps` (written `end_speed_kmh` in
/// a scenario file).
///
/// # Example
/// ```
/// use models_rail::simulator::{SpeedProfile, SpeedSegment};
/// // 160 km/h at 0 m, 250 km/h after 2000 m of travel.
/// let seg = SpeedSegment { length_m: 2000.0, end_speed_mps: 250.0 / 3.6 };
/// let p = SpeedProfile::new(0.0, 160.0 / 3.6, &[seg])?;
/// assert!((p.speed_at_distance_mps(1000.0) - 205.0 / 3.6).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedSegment {
    /// Length of the bogie's travel over which the speed changes (m).
    pub length_m: f64,
    /// Speed at the end of the segment (m/s).
    pub end_speed_mps: f64,
}

/// One stretch of the profile: speed linear in distance from `(t0, s0, v0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    /// Time at the start of the stretch (s).
    t0_s: f64,
    /// Bogie distance at the start (m).
    s0_m: f64,
    /// Speed at the start (m/s).
    v0_mps: f64,
    /// dv/ds (1/s); 0 for constant speed.
    gradient_per_s: f64,
}

impl Piece {
    fn distance_m(&self, t_s: f64) -> f64 {
        let tau = t_s - self.t0_s;
        let g = self.gradient_per_s;
        // tau < 0 only before the start: at the start speed.
        if g == 0.0 || tau < 0.0 {
            self.s0_m + self.v0_mps * tau
        } else {
            self.s0_m + self.v0_mps * (g * tau).exp_m1() / g
        }
    }

    fn speed_mps(&self, t_s: f64) -> f64 {
        let g = self.gradient_per_s;
        let tau = t_s - self.t0_s;
        if g == 0.0 || tau < 0.0 {
            self.v0_mps
        } else {
            self.v0_mps * (g * tau).exp()
        }
    }

    /// Duration of a stretch of `length_m` ending at `v1` (s).
    fn duration_s(v0: f64, v1: f64, length_m: f64) -> f64 {
        let dv = v1 - v0;
        if dv == 0.0 {
            length_m / v0
        } else {
            // ln(v1/v0)/g with g = dv/L, accurate for small dv.
            length_m * (dv / v0).ln_1p() / dv
        }
    }
}

/// The bogie's speed and distance over time: constant, or the piecewise
/// profile of [`SpeedSegment`]s (see the [module docs](self) for the
/// closed form).
///
/// # Example
/// ```
/// use models_rail::simulator::{SpeedProfile, SpeedSegment};
/// let segments = [
///     SpeedSegment { length_m: 2000.0, end_speed_mps: 250.0 / 3.6 },
///     SpeedSegment { length_m: 3500.0, end_speed_mps: 120.0 / 3.6 },
/// ];
/// let p = SpeedProfile::new(100.0, 160.0 / 3.6, &segments)?;
/// let t_end = p.time_at_distance_s(100.0 + 5500.0);
/// assert!((p.distance_m(t_end) - 5600.0).abs() < 1e-9);
/// assert!((p.speed_mps(t_end) - 120.0 / 3.6).abs() < 1e-12);
/// assert_eq!(p.speed_mps(t_end + 10.0), 120.0 / 3.6); // stays at the last end speed
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    /// At least one; the last one is the constant tail.
    pieces: Vec<Piece>,
}

impl SpeedProfile {
    /// Constant speed `speed_mps` from `start_distance_m` at t = 0:
    /// s(t) = start + v t.
    pub fn constant(start_distance_m: f64, speed_mps: f64) -> SpeedProfile {
        SpeedProfile {
            pieces: vec![Piece {
                t0_s: 0.0,
                s0_m: start_distance_m,
                v0_mps: speed_mps,
                gradient_per_s: 0.0,
            }],
        }
    }

    /// The profile starting at `start_distance_m` (bogie centre, m) at
    /// t = 0 with `start_speed_mps`, through `segments` in order, then at the
    /// last end speed. Without segments it is [`SpeedProfile::constant`].
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the field for a start speed
    /// (`speed_mps`), a length (`speed[i].length_m`) or an end speed
    /// (`speed[i].end_speed_mps`) that is not positive and finite, or a
    /// start distance that is not finite (`start_distance_m`).
    pub fn new(
        start_distance_m: f64,
        start_speed_mps: f64,
        segments: &[SpeedSegment],
    ) -> Result<SpeedProfile> {
        if !start_distance_m.is_finite() {
            return Err(RailError::invalid("start_distance_m", "must be finite"));
        }
        positive("speed_mps", start_speed_mps)?;
        let mut pieces: Vec<Piece> = Vec::with_capacity(segments.len() + 1);
        // A constant stretch at `v` from (t, s), merged into the previous
        // piece if that one already runs at `v`.
        let push_constant = |pieces: &mut Vec<Piece>, t0_s: f64, s0_m: f64, v0_mps: f64| {
            let same = pieces
                .last()
                .is_some_and(|p| p.gradient_per_s == 0.0 && p.v0_mps == v0_mps);
            if !same {
                pieces.push(Piece {
                    t0_s,
                    s0_m,
                    v0_mps,
                    gradient_per_s: 0.0,
                });
            }
        };
        let (mut t, mut s, mut v) = (0.0, start_distance_m, start_speed_mps);
        for (i, seg) in segments.iter().enumerate() {
            positive(&format!("speed[{i}].length_m"), seg.length_m)?;
            positive(&format!("speed[{i}].end_speed_mps"), seg.end_speed_mps)?;
            let v1 = seg.end_speed_mps;
            // A subnormal gradient would lose its precision in g τ: such a
            // segment (a speed change below 1e-290 m/s per metre) is
            // constant.
            let gradient_per_s = match (v1 - v) / seg.length_m {
                g if g.abs() < f64::MIN_POSITIVE => 0.0,
                g => g,
            };
            let dt = Piece::duration_s(v, v1, seg.length_m);
            let s1 = s + seg.length_m;
            if !(gradient_per_s.is_finite() && dt.is_finite() && dt > 0.0 && s1.is_finite()) {
                return Err(RailError::invalid(
                    format!("speed[{i}].length_m"),
                    format!(
                        "a segment of {} m from {v} to {v1} m/s is out of range (it takes {dt} s)",
                        seg.length_m
                    ),
                ));
            }
            if gradient_per_s == 0.0 {
                push_constant(&mut pieces, t, s, v);
            } else {
                pieces.push(Piece {
                    t0_s: t,
                    s0_m: s,
                    v0_mps: v,
                    gradient_per_s,
                });
            }
            t += dt;
            s = s1;
            v = v1;
        }
        push_constant(&mut pieces, t, s, v);
        Ok(SpeedProfile { pieces })
    }

    /// Times (s) at which the speed law changes (the segment ends; the
    /// acceleration jumps there), ascending; empty at constant speed.
    pub fn change_times_s(&self) -> Vec<f64> {
        self.pieces.iter().skip(1).map(|p| p.t0_s).collect()
    }

    /// Whether the speed never changes.
    pub fn is_constant(&self) -> bool {
        self.pieces.len() == 1 && self.pieces[0].gradient_per_s == 0.0
    }

    fn piece_at_time(&self, t_s: f64) -> &Piece {
        let k = self.pieces.partition_point(|p| p.t0_s <= t_s);
        &self.pieces[k.saturating_sub(1)]
    }

    fn piece_at_distance(&self, s_m: f64) -> &Piece {
        let k = self.pieces.partition_point(|p| p.s0_m <= s_m);
        &self.pieces[k.saturating_sub(1)]
    }

    /// Distance of the bogie centre at `t_s` (m); before t = 0 at the start
    /// speed (at constant speed exactly start + v t).
    pub fn distance_m(&self, t_s: f64) -> f64 {
        self.piece_at_time(t_s).distance_m(t_s)
    }

    /// Speed of the bogie at `t_s` (m/s): v(s(t)).
    pub fn speed_mps(&self, t_s: f64) -> f64 {
        self.piece_at_time(t_s).speed_mps(t_s)
    }

    /// Longitudinal acceleration dv/dt at `t_s` (m/s²): g v(t), 0 at
    /// constant speed.
    pub fn acceleration_mps2(&self, t_s: f64) -> f64 {
        let p = self.piece_at_time(t_s);
        if p.gradient_per_s == 0.0 || t_s < p.t0_s {
            0.0
        } else {
            p.gradient_per_s * p.speed_mps(t_s)
        }
    }

    /// Speed when the bogie centre is at `s_m` (m/s): linear in distance
    /// within each segment; the start speed before the start.
    pub fn speed_at_distance_mps(&self, s_m: f64) -> f64 {
        let p = self.piece_at_distance(s_m);
        if p.gradient_per_s == 0.0 || s_m < p.s0_m {
            p.v0_mps
        } else {
            p.v0_mps + p.gradient_per_s * (s_m - p.s0_m)
        }
    }

    /// Time at which the bogie centre reaches `s_m` (s), the inverse of
    /// [`SpeedProfile::distance_m`]; before the start, the time at the
    /// start speed (negative).
    pub fn time_at_distance_s(&self, s_m: f64) -> f64 {
        let p = self.piece_at_distance(s_m);
        let ds = s_m - p.s0_m;
        let g = p.gradient_per_s;
        if g == 0.0 || ds < 0.0 {
            p.t0_s + ds / p.v0_mps
        } else {
            p.t0_s + (g * ds / p.v0_mps).ln_1p() / g
        }
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(RailError::invalid(
            field,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_speed_segments_are_the_constant_speed() {
        let c = SpeedProfile::constant(5.0, 30.0);
        let seg = [
            SpeedSegment {
                length_m: 100.0,
                end_speed_mps: 30.0,
            },
            SpeedSegment {
                length_m: 7.0,
                end_speed_mps: 30.0,
            },
        ];
        assert_eq!(SpeedProfile::new(5.0, 30.0, &seg).unwrap(), c);
        assert!(c.is_constant());
    }

    #[test]
    fn pieces_join_continuously() {
        let seg = [
            SpeedSegment {
                length_m: 200.0,
                end_speed_mps: 40.0,
            },
            SpeedSegment {
                length_m: 50.0,
                end_speed_mps: 40.0,
            },
            SpeedSegment {
                length_m: 300.0,
                end_speed_mps: 10.0,
            },
        ];
        let p = SpeedProfile::new(0.0, 20.0, &seg).unwrap();
        assert_eq!(p.pieces.len(), 4); // up, constant 40 m/s, down, tail
        for w in p.pieces.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert!((a.distance_m(b.t0_s) - b.s0_m).abs() < 1e-9);
            assert!((a.speed_mps(b.t0_s) - b.v0_mps).abs() < 1e-12);
        }
    }
}
