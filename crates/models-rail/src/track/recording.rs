//! The track geometry as a track-recording car delivers it (DESIGN.md §5,
//! `recorded`): the true lateral alignment plus white measurement noise on a
//! regular distance grid, with the design curvature and cant.
//!
//! Decisions (DESIGN.md is silent on them):
//! - The noise is Gaussian, independent from point to point, default
//!   σ = 0.3 mm, on a 0.25 m grid whose points are integer multiples of the
//!   spacing (so records of overlapping runs share their grid).
//! - Curvature and cant are the design values without noise: a recording car
//!   measures them far better relative to their size than the alignment, and
//!   the estimator's use of them is not the point of the `recorded` mode.
//! - The record's distances may be in error against the truth's
//!   ([`RecordDistanceMap`]): a feature at true distance s appears in the
//!   record at distance s (1 + scale_error) + offset_m, as when the
//!   recording car's and the vehicle's odometers disagree. The grid is in the
//!   record's distances (multiples of the spacing there); the whole geometry
//!   of a row, alignment, curvature and cant, is the truth's at the true
//!   distance of that row.

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, Normal};

use super::{AlignmentTable, TrackLayout};
use crate::{RailError, Result};

/// One row of a track-geometry record (the `recorded` track-geometry CSV of
/// DESIGN.md §8: `distance_m, alignment_m, curvature_per_m, cant_rad`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedGeometryRow {
    /// Distance along the track (m).
    pub distance_m: f64,
    /// Recorded lateral alignment (m): truth plus noise.
    pub alignment_m: f64,
    /// Design curvature (1/m).
    pub curvature_per_m: f64,
    /// Design cant angle (rad).
    pub cant_rad: f64,
}

/// How a track record's distances relate to the truth's: a feature at true
/// distance s (m, the truth's bogie-frame distance along the design centre
/// line) appears in the record at
///
/// ```text
/// r = s (1 + scale_error) + offset_m
/// ```
///
/// so with `offset_m = d` (and no scale error) an estimator must look up the
/// record at s + d to find what the vehicle met at s. The default is the
/// identity (r = s exactly).
///
/// # Example
/// ```
/// use models_rail::track::RecordDistanceMap;
/// let m = RecordDistanceMap { offset_m: 3.0, scale_error: 1e-4 };
/// assert!((m.record_distance_m(1000.0) - 1003.1).abs() < 1e-12);
/// assert!((m.true_distance_m(1003.1) - 1000.0).abs() < 1e-9);
/// assert_eq!(RecordDistanceMap::default().true_distance_m(12.25), 12.25);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RecordDistanceMap {
    /// Offset d (m): r = s + d at zero scale error.
    pub offset_m: f64,
    /// Relative scale error e: r = s (1 + e) + d (e.g. 1e-4).
    pub scale_error: f64,
}

impl RecordDistanceMap {
    /// Largest |scale_error| accepted (10 %; a recording car's odometer is
    /// of order 1e-4).
    pub const MAX_SCALE_ERROR: f64 = 0.1;

    /// The record's distance of true distance `s_m` (m).
    pub fn record_distance_m(&self, s_m: f64) -> f64 {
        if self.scale_error == 0.0 {
            s_m + self.offset_m
        } else {
            s_m * (1.0 + self.scale_error) + self.offset_m
        }
    }

    /// The true distance of record distance `r_m` (m): the inverse of
    /// [`RecordDistanceMap::record_distance_m`].
    pub fn true_distance_m(&self, r_m: f64) -> f64 {
        if self.scale_error == 0.0 {
            r_m - self.offset_m
        } else {
            (r_m - self.offset_m) / (1.0 + self.scale_error)
        }
    }

    /// Checks the values: `offset_m` finite, `scale_error` finite with
    /// |scale_error| ≤ [`RecordDistanceMap::MAX_SCALE_ERROR`].
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming `offset_m` or `scale_error`.
    pub fn validate(&self) -> Result<()> {
        if !self.offset_m.is_finite() {
            return Err(RailError::invalid(
                "offset_m",
                format!("must be finite, got {}", self.offset_m),
            ));
        }
        let e = self.scale_error;
        if !(e.is_finite() && e.abs() <= Self::MAX_SCALE_ERROR) {
            return Err(RailError::invalid(
                "scale_error",
                format!(
                    "relative scale error must lie in ±{} (1e-4 means 0.01 %), got {e}",
                    Self::MAX_SCALE_ERROR
                ),
            ));
        }
        Ok(())
    }
}

/// Records the alignment `truth` (absent: straight rails) and the design
/// geometry of `layout` on the grid of multiples of `spacing_m` inside
/// `[x0_m, x1_m]`, adding seeded Gaussian noise of σ = `noise_m`.
///
/// # Errors
/// [`RailError::InvalidParameter`] for a bad range, a non-positive spacing or
/// a negative noise level.
///
/// # Example
/// ```
/// use models_rail::track::{record_geometry, Segment, TrackLayout};
/// let layout = TrackLayout::new(vec![Segment::Tangent { length_m: 10.0 }]).unwrap();
/// let rows = record_geometry(&layout, None, 0.0, 10.0, 0.25, 3e-4, 1).unwrap();
/// assert_eq!(rows.len(), 41);
/// assert_eq!(rows[4].distance_m, 1.0);
/// ```
pub fn record_geometry(
    layout: &TrackLayout,
    truth: Option<&AlignmentTable>,
    x0_m: f64,
    x1_m: f64,
    spacing_m: f64,
    noise_m: f64,
    seed: u64,
) -> Result<Vec<RecordedGeometryRow>> {
    record_geometry_mapped(
        layout,
        truth,
        x0_m,
        x1_m,
        spacing_m,
        noise_m,
        seed,
        RecordDistanceMap::default(),
    )
}

/// [`record_geometry`] with the record's distances in error by `map`: the
/// record covers the true distances `[x0_m, x1_m]`, i.e. the record
/// distances from `map.record_distance_m(x0_m)` to
/// `map.record_distance_m(x1_m)`, on the grid of multiples of `spacing_m`
/// in record distance; each row carries the truth (alignment plus noise,
/// design curvature and cant) at its true distance
/// `map.true_distance_m(row.distance_m)`.
///
/// # Errors
/// As [`record_geometry`]; [`RailError::InvalidParameter`] for an invalid
/// `map` ([`RecordDistanceMap::validate`]).
///
/// # Example
/// ```
/// use models_rail::track::{record_geometry_mapped, RecordDistanceMap, Segment, TrackLayout};
/// let layout = TrackLayout::new(vec![Segment::Tangent { length_m: 10.0 }]).unwrap();
/// let map = RecordDistanceMap { offset_m: 2.0, scale_error: 0.0 };
/// let rows = record_geometry_mapped(&layout, None, 0.0, 10.0, 0.25, 0.0, 1, map).unwrap();
/// assert_eq!(rows.first().unwrap().distance_m, 2.0); // true 0 m is recorded at 2 m
/// assert_eq!(rows.last().unwrap().distance_m, 12.0);
/// ```
#[allow(clippy::too_many_arguments)]
pub fn record_geometry_mapped(
    layout: &TrackLayout,
    truth: Option<&AlignmentTable>,
    x0_m: f64,
    x1_m: f64,
    spacing_m: f64,
    noise_m: f64,
    seed: u64,
    map: RecordDistanceMap,
) -> Result<Vec<RecordedGeometryRow>> {
    map.validate()?;
    if !(x0_m.is_finite() && x1_m.is_finite() && x1_m >= x0_m) {
        return Err(RailError::invalid(
            "range",
            format!("need finite x0 <= x1, got [{x0_m}, {x1_m}] m"),
        ));
    }
    if !(spacing_m.is_finite() && spacing_m > 0.0) {
        return Err(RailError::invalid(
            "spacing_m",
            format!("must be positive, got {spacing_m}"),
        ));
    }
    let normal = Normal::new(0.0, noise_m).map_err(|_| {
        RailError::invalid(
            "noise_m",
            format!("must be non-negative and finite, got {noise_m}"),
        )
    })?;
    let (r0, r1) = (map.record_distance_m(x0_m), map.record_distance_m(x1_m));
    let j0 = (r0 / spacing_m).ceil() as i64;
    let j1 = (r1 / spacing_m).floor() as i64;
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    let mut rows = Vec::with_capacity((j1 - j0 + 1).max(0) as usize);
    for j in j0..=j1 {
        let r = j as f64 * spacing_m;
        let s = map.true_distance_m(r);
        let p = layout.point(s);
        let y = truth.map_or(0.0, |t| t.value_m(s));
        rows.push(RecordedGeometryRow {
            distance_m: r,
            alignment_m: y + normal.sample(&mut rng),
            curvature_per_m: p.curvature_per_m,
            cant_rad: p.cant_rad,
        });
    }
    Ok(rows)
}
