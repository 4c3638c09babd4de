//! The track's lateral alignment as the estimator's input.
//!
//! A track-recording car delivers the alignment on a distance grid (DESIGN.md
//! §5: truth plus white noise, 0.3 mm on 0.25 m). [`AlignmentRecord`] holds
//! such a record, optionally smoothed by a Gaussian kernel, and gives the
//! alignment at each wheelset for the bogie's distance along the track.
//!
//! Smoothing (decision, see `docs/results.md`): the ERRI alignment has no
//! content at wavelengths below 3 m, the record's noise is white up to the
//! grid's 0.5 m Nyquist wavelength. A Gaussian kernel of σ_s = 0.35 m keeps
//! 76 % of the amplitude at 3 m wavelength and more than 95 % above 7 m,
//! and cuts the noise from 0.30 mm to about 0.13 mm. What remains is modelled
//! by the estimator as a Gauss–Markov error ([`RecordErrorModel`]) whose
//! standard deviation is the noise after smoothing and whose correlation
//! length is the kernel's integral scale σ_s √π.

use super::estimator_config::{EstimatorConfig, RecordFilter};
use super::record_filter::WienerSmoother;
use crate::{RailError, Result};

/// The statistics of a record's remaining error after smoothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordErrorModel {
    /// Standard deviation of the error (m).
    pub sigma_m: f64,
    /// Integral correlation length of the error along the track (m).
    pub correlation_length_m: f64,
}

/// A lateral alignment record on increasing distances.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignmentRecord {
    distance_m: Vec<f64>,
    alignment_m: Vec<f64>,
    error: RecordErrorModel,
}

impl AlignmentRecord {
    /// A record from `distance_m` (strictly increasing, m) and `alignment_m`
    /// (m), smoothed with a Gaussian kernel of standard deviation
    /// `smoothing_sigma_m` (0: none), whose raw points carry white noise of
    /// standard deviation `noise_m`.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for fewer than two points, different
    /// lengths, non-finite values, non-increasing distance (naming the
    /// index) or negative settings.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::AlignmentRecord;
    /// let s: Vec<f64> = (0..=400).map(|k| k as f64 * 0.25).collect();
    /// let a: Vec<f64> = s.iter().map(|x| 1e-3 * (x / 10.0).sin()).collect();
    /// let rec = AlignmentRecord::new(&s, &a, 0.35, 3e-4)?;
    /// // A 63 m wavelength passes the smoother untouched.
    /// assert!((rec.alignment_at(50.0)? - 1e-3 * 5f64.sin()).abs() < 2e-6);
    /// // The noise left after smoothing, modelled by the estimator:
    /// assert!((rec.error_model().sigma_m - 1.3e-4).abs() < 0.1e-4);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn new(
        distance_m: &[f64],
        alignment_m: &[f64],
        smoothing_sigma_m: f64,
        noise_m: f64,
    ) -> Result<Self> {
        let field = "track_geometry";
        if distance_m.len() != alignment_m.len() {
            return Err(RailError::invalid(
                field,
                format!(
                    "{} distances but {} alignment values",
                    distance_m.len(),
                    alignment_m.len()
                ),
            ));
        }
        if distance_m.len() < 2 {
            return Err(RailError::invalid(field, "needs at least two points"));
        }
        for (k, (&s, &a)) in distance_m.iter().zip(alignment_m).enumerate() {
            if !(s.is_finite() && a.is_finite()) {
                return Err(RailError::invalid(
                    field,
                    format!("point {k}: non-finite distance or alignment"),
                ));
            }
            if k > 0 && s <= distance_m[k - 1] {
                return Err(RailError::invalid(
                    field,
                    format!("point {k}: distance {s} m does not increase"),
                ));
            }
        }
        for (name, v) in [
            ("estimator.record_smoothing_m", smoothing_sigma_m),
            ("estimator.record_noise_m", noise_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(RailError::invalid(
                    name,
                    format!("must be non-negative, got {v}"),
                ));
            }
        }
        let spacing =
            (distance_m[distance_m.len() - 1] - distance_m[0]) / (distance_m.len() - 1) as f64;
        let (smoothed, weight_sq) = if smoothing_sigma_m > 0.0 {
            gaussian_smooth(distance_m, alignment_m, smoothing_sigma_m)
        } else {
            (alignment_m.to_vec(), 1.0)
        };
        let error = RecordErrorModel {
            sigma_m: noise_m * weight_sq.sqrt(),
            // Gaussian kernel: integral scale σ_s √π; raw linearly
            // interpolated white points: about 2/3 of the spacing.
            correlation_length_m: (smoothing_sigma_m * std::f64::consts::PI.sqrt())
                .max(2.0 * spacing / 3.0),
        };
        Ok(Self {
            distance_m: distance_m.to_vec(),
            alignment_m: smoothed,
            error,
        })
    }

    /// A record smoothed as `filter` says: [`RecordFilter::Gaussian`] as
    /// [`AlignmentRecord::new`] with `smoothing_sigma_m`;
    /// [`RecordFilter::Wiener`] by the Wiener smoother fitted to this record
    /// and the noise `noise_m` (on a non-uniform grid the spectrum is
    /// estimated from the record resampled at its mean spacing).
    ///
    /// # Errors
    /// As [`AlignmentRecord::new`]; for the Wiener smoother also a record of
    /// fewer than 512 points or a noise of zero.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::{AlignmentRecord, RecordFilter};
    /// let s: Vec<f64> = (0..=4000).map(|k| k as f64 * 0.25).collect();
    /// let a: Vec<f64> = s.iter().map(|x| 1e-3 * (x / 10.0).sin() + 2e-4 * (x * 37.0).sin()).collect();
    /// let rec = AlignmentRecord::filtered(&s, &a, RecordFilter::Wiener, 0.0, 3e-4)?;
    /// // The 63 m wavelength passes, the 0.17 m one (noise-like) is gone.
    /// assert!((rec.alignment_at(500.0)? - 1e-3 * 50f64.sin()).abs() < 2e-5);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn filtered(
        distance_m: &[f64],
        alignment_m: &[f64],
        filter: RecordFilter,
        smoothing_sigma_m: f64,
        noise_m: f64,
    ) -> Result<Self> {
        match filter {
            RecordFilter::Gaussian => {
                Self::new(distance_m, alignment_m, smoothing_sigma_m, noise_m)
            }
            RecordFilter::Wiener => {
                // Validation of the points as for the Gaussian path.
                let raw = Self::new(distance_m, alignment_m, 0.0, noise_m)?;
                let n = distance_m.len();
                let spacing = (distance_m[n - 1] - distance_m[0]) / (n - 1) as f64;
                let uniform: Vec<f64> = (0..n)
                    .map(|k| raw.alignment_at(distance_m[0] + k as f64 * spacing))
                    .collect::<Result<_>>()?;
                let w = WienerSmoother::fit(&uniform, spacing, noise_m)?;
                Ok(Self {
                    distance_m: distance_m.to_vec(),
                    alignment_m: w.smooth(distance_m, alignment_m),
                    error: RecordErrorModel {
                        sigma_m: w.error_sigma_m,
                        correlation_length_m: w.error_correlation_m,
                    },
                })
            }
        }
    }

    /// The record as the configuration says to smooth it
    /// (`record_filter`, `record_smoothing_m`, `record_noise_m`).
    ///
    /// # Errors
    /// As [`AlignmentRecord::filtered`].
    pub fn for_config(
        distance_m: &[f64],
        alignment_m: &[f64],
        config: &EstimatorConfig,
    ) -> Result<Self> {
        Self::filtered(
            distance_m,
            alignment_m,
            config.record_filter,
            config.record_smoothing_m,
            config.record_noise_m,
        )
    }

    /// The error the estimator should assume for this record.
    pub fn error_model(&self) -> RecordErrorModel {
        self.error
    }

    /// The distance range covered (m).
    pub fn range_m(&self) -> (f64, f64) {
        (
            self.distance_m[0],
            self.distance_m[self.distance_m.len() - 1],
        )
    }

    /// The (smoothed) alignment at distance `s_m`, linearly interpolated.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] when `s_m` lies outside the record.
    pub fn alignment_at(&self, s_m: f64) -> Result<f64> {
        let (lo, hi) = self.range_m();
        if !(s_m >= lo && s_m <= hi) {
            return Err(RailError::invalid(
                "track_geometry",
                format!("distance {s_m:.3} m is outside the record [{lo:.3}, {hi:.3}] m"),
            ));
        }
        let k = self
            .distance_m
            .partition_point(|&d| d <= s_m)
            .clamp(1, self.distance_m.len() - 1);
        let (s0, s1) = (self.distance_m[k - 1], self.distance_m[k]);
        let t = (s_m - s0) / (s1 - s0);
        Ok((1.0 - t) * self.alignment_m[k - 1] + t * self.alignment_m[k])
    }

    /// The alignment at the leading (bogie distance + l_w) and trailing
    /// (− l_w) wheelsets.
    ///
    /// # Errors
    /// As [`alignment_at`](Self::alignment_at).
    pub fn at_wheelsets(&self, bogie_distance_m: f64, half_wheelbase_m: f64) -> Result<[f64; 2]> {
        Ok([
            self.alignment_at(bogie_distance_m + half_wheelbase_m)?,
            self.alignment_at(bogie_distance_m - half_wheelbase_m)?,
        ])
    }
}

/// Gaussian-kernel smoothing on a possibly irregular grid (normalised
/// weights, truncated at 4σ); also returns Σ w² at the middle point, the
/// factor by which the kernel scales white-noise variance.
fn gaussian_smooth(s: &[f64], a: &[f64], sigma: f64) -> (Vec<f64>, f64) {
    let n = s.len();
    let reach = 4.0 * sigma;
    let mut out = vec![0.0; n];
    let mut weight_sq_mid = 1.0;
    let mut lo = 0;
    for i in 0..n {
        while s[lo] < s[i] - reach {
            lo += 1;
        }
        let (mut sw, mut swa, mut sw2) = (0.0, 0.0, 0.0);
        let mut j = lo;
        while j < n && s[j] <= s[i] + reach {
            let z = (s[j] - s[i]) / sigma;
            let w = (-0.5 * z * z).exp();
            sw += w;
            swa += w * a[j];
            sw2 += w * w;
            j += 1;
        }
        out[i] = swa / sw;
        if i == n / 2 {
            weight_sq_mid = sw2 / (sw * sw);
        }
    }
    (out, weight_sq_mid)
}
