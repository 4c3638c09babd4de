//! Lateral alignment irregularity from the ERRI B176 spectrum.
//!
//! # Spectrum
//!
//! ERRI B176 (ORE B176, as used for the Manchester benchmarks) gives the
//! one-sided power spectral density of the lateral alignment in terms of the
//! spatial angular frequency Ω (rad/m):
//!
//! ```text
//! S(Ω) = A Ωc² / ((Ω² + Ωr²)(Ω² + Ωc²))      [m² / (rad/m)]
//! ```
//!
//! with Ωc = 0.8246 rad/m, Ωr = 0.0206 rad/m and A = 2.119e-7 m²·rad/m
//! ("low") or 6.125e-7 m²·rad/m ("high"), the spectrum's lateral-alignment
//! coefficients (DESIGN.md §5; its vertical-profile coefficients,
//! 4.032e-7 and 1.080e-6, were used here before and made every alignment
//! 1.38× too large). One-sided means
//! σ² = ∫₀^∞ S(Ω) dΩ. Over a band the variance has the closed form
//!
//! ```text
//! ∫ S dΩ = A Ωc²/(Ωc² − Ωr²) [atan(Ω/Ωr)/Ωr − atan(Ω/Ωc)/Ωc]
//! ```
//!
//! (partial fractions), which gives 2.08 mm RMS for "low" over 3–150 m
//! (0.71 mm in 3–25 m) and 3.53 mm for "high".
//!
//! # Synthesis
//!
//! The series is a sum of `N` cosines with independent uniform random phases
//! (Shinozuka's spectral representation):
//!
//! ```text
//! y(x) = Σₖ aₖ cos(Ωₖ x + φₖ),    aₖ = √(2 ∫_{bin k} S(Ω) dΩ)
//! ```
//!
//! The band [2π/λ_max, 2π/λ_min] is cut into `N` equal bins of width ΔΩ; each
//! bin's frequency is drawn uniformly inside the bin (jittered), and its
//! amplitude carries the bin's exact variance, so Σ aₖ²/2 equals the band
//! variance of the formula exactly, whatever `N`. With equally spaced
//! frequencies the series would repeat after 2π/ΔΩ (6.3 km for the default
//! `N` = 2048 over 3–150 m); the jitter removes that period altogether, and
//! the default spacing ΔΩ = 1.0e-3 rad/m resolves the spectrum where it is
//! steepest (ΔΩ/Ω ≤ 2.4 % at the longest wavelength).
//!
//! Evaluating thousands of cosines at every integration stage would dominate
//! a simulation, so [`Alignment::tabulate`] evaluates the sum once on a fine
//! grid (default 0.05 m) with exact slopes, and [`AlignmentTable`]
//! interpolates with cubic Hermite polynomials: the relative error is below
//! (hΩ)⁴/384 ≈ 3e-7 at the 3 m end of the band.
//!
//! Randomness comes from `rand_chacha` (ChaCha20) seeded with a `u64`: the
//! same seed gives bit-identical series on the same platform.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};

use crate::{RailError, Result};

/// Level of the ERRI B176 spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ErriLevel {
    /// Low level, A = 2.119e-7 m²·rad/m (good track).
    Low,
    /// High level, A = 6.125e-7 m²·rad/m.
    High,
}

/// The ERRI B176 lateral alignment spectrum `S(Ω) = A Ωc² / ((Ω² + Ωr²)(Ω² + Ωc²))`.
///
/// # Example
/// ```
/// use models_rail::track::{ErriLevel, ErriSpectrum};
/// use std::f64::consts::PI;
/// let s = ErriSpectrum::new(ErriLevel::Low);
/// let rms_m = s.band_variance_m2(2.0 * PI / 150.0, 2.0 * PI / 3.0).sqrt();
/// assert!((rms_m - 2.076e-3).abs() < 0.001e-3);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErriSpectrum {
    /// Level constant A (m²·rad/m).
    pub a_m2_rad_per_m: f64,
    /// Corner frequency Ωc (rad/m).
    pub omega_c_rad_per_m: f64,
    /// Corner frequency Ωr (rad/m).
    pub omega_r_rad_per_m: f64,
}

impl ErriSpectrum {
    /// Ωc of ERRI B176 (rad/m).
    pub const OMEGA_C_RAD_PER_M: f64 = 0.8246;
    /// Ωr of ERRI B176 (rad/m).
    pub const OMEGA_R_RAD_PER_M: f64 = 0.0206;

    /// The spectrum at the given level.
    pub fn new(level: ErriLevel) -> Self {
        let a = match level {
            ErriLevel::Low => 2.119e-7,
            ErriLevel::High => 6.125e-7,
        };
        ErriSpectrum {
            a_m2_rad_per_m: a,
            omega_c_rad_per_m: Self::OMEGA_C_RAD_PER_M,
            omega_r_rad_per_m: Self::OMEGA_R_RAD_PER_M,
        }
    }

    /// One-sided PSD S(Ω) in m²/(rad/m) at Ω in rad/m.
    pub fn psd_m2_per_rad_per_m(&self, omega_rad_per_m: f64) -> f64 {
        let (wc, wr, w2) = (
            self.omega_c_rad_per_m,
            self.omega_r_rad_per_m,
            omega_rad_per_m * omega_rad_per_m,
        );
        self.a_m2_rad_per_m * wc * wc / ((w2 + wr * wr) * (w2 + wc * wc))
    }

    /// Antiderivative of S(Ω) (partial fractions).
    fn primitive(&self, omega: f64) -> f64 {
        let (wc, wr) = (self.omega_c_rad_per_m, self.omega_r_rad_per_m);
        self.a_m2_rad_per_m * wc * wc / (wc * wc - wr * wr)
            * ((omega / wr).atan() / wr - (omega / wc).atan() / wc)
    }

    /// Variance ∫ S(Ω) dΩ over [Ω1, Ω2] (m²), in closed form.
    pub fn band_variance_m2(&self, omega1_rad_per_m: f64, omega2_rad_per_m: f64) -> f64 {
        self.primitive(omega2_rad_per_m) - self.primitive(omega1_rad_per_m)
    }
}

fn default_min_wavelength_m() -> f64 {
    3.0
}
fn default_max_wavelength_m() -> f64 {
    150.0
}
fn default_components() -> usize {
    2048
}
fn default_grid_spacing_m() -> f64 {
    0.05
}
fn default_scale() -> f64 {
    1.0
}
fn default_fade_in_m() -> f64 {
    50.0
}

/// How to synthesise an alignment irregularity (a `[track.irregularity]`
/// table in a scenario file).
///
/// ```toml
/// level = "low"            # "low" | "high"
/// scale = 1.0              # factor on the amplitudes (spectrum × scale²), default 1
/// min_wavelength_m = 3.0   # default 3
/// max_wavelength_m = 150.0 # default 150
/// components = 2048        # number of cosines, default 2048
/// grid_spacing_m = 0.05    # tabulation step for interpolation, default 0.05
/// fade_in_m = 50.0         # length over which the simulator fades it in, default 50
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IrregularitySpec {
    /// Spectrum level.
    pub level: ErriLevel,
    /// Factor on every amplitude (dimensionless): the spectrum of the
    /// series is the level's `S(Ω)` times `scale²`, its RMS `scale` times
    /// the level's. For track between or below the two ERRI levels (the
    /// Np run of `conicity paper` uses 0.5 × low, docs/results.md).
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// Shortest wavelength in the band (m).
    #[serde(default = "default_min_wavelength_m")]
    pub min_wavelength_m: f64,
    /// Longest wavelength in the band (m).
    #[serde(default = "default_max_wavelength_m")]
    pub max_wavelength_m: f64,
    /// Number of cosine components.
    #[serde(default = "default_components")]
    pub components: usize,
    /// Spacing of the interpolation grid (m) used by [`Alignment::tabulate`]
    /// in the simulator.
    #[serde(default = "default_grid_spacing_m")]
    pub grid_spacing_m: f64,
    /// Length of track (m) over which the simulator fades the irregularity
    /// in from zero at the start of a run ([`AlignmentTable::with_fade_in`]),
    /// so that the vehicle, starting centred, is not shocked by a rail
    /// offset of several mm at t = 0. Zero disables the fade.
    #[serde(default = "default_fade_in_m")]
    pub fade_in_m: f64,
}

impl IrregularitySpec {
    /// The defaults for a level: 3–150 m, 2048 components, 0.05 m grid.
    pub fn new(level: ErriLevel) -> Self {
        IrregularitySpec {
            level,
            scale: default_scale(),
            min_wavelength_m: default_min_wavelength_m(),
            max_wavelength_m: default_max_wavelength_m(),
            components: default_components(),
            grid_spacing_m: default_grid_spacing_m(),
            fade_in_m: default_fade_in_m(),
        }
    }

    /// Checks the band, the number of components and the grid.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RailError::invalid(
                    field,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        pos("scale", self.scale)?;
        pos("min_wavelength_m", self.min_wavelength_m)?;
        pos("max_wavelength_m", self.max_wavelength_m)?;
        pos("grid_spacing_m", self.grid_spacing_m)?;
        if !(self.fade_in_m.is_finite() && self.fade_in_m >= 0.0) {
            return Err(RailError::invalid(
                "fade_in_m",
                format!("must be non-negative and finite, got {}", self.fade_in_m),
            ));
        }
        if self.max_wavelength_m <= self.min_wavelength_m {
            return Err(RailError::invalid(
                "max_wavelength_m",
                format!(
                    "must exceed min_wavelength_m ({} m), got {} m",
                    self.min_wavelength_m, self.max_wavelength_m
                ),
            ));
        }
        if self.components == 0 || self.components > 1_000_000 {
            return Err(RailError::invalid(
                "components",
                format!("must be between 1 and 1000000, got {}", self.components),
            ));
        }
        if self.grid_spacing_m > self.min_wavelength_m / 10.0 {
            return Err(RailError::invalid(
                "grid_spacing_m",
                format!(
                    "must be at most a tenth of min_wavelength_m ({} m) for accurate \
                     interpolation, got {} m",
                    self.min_wavelength_m, self.grid_spacing_m
                ),
            ));
        }
        Ok(())
    }

    /// The band in rad/m: (2π/λ_max, 2π/λ_min).
    pub fn band_rad_per_m(&self) -> (f64, f64) {
        (
            2.0 * PI / self.max_wavelength_m,
            2.0 * PI / self.min_wavelength_m,
        )
    }
}

/// A synthesised alignment: `y(x) = Σ aₖ cos(Ωₖ x + φₖ)` (m), x in m.
///
/// # Example
/// ```
/// use models_rail::track::{Alignment, ErriLevel, IrregularitySpec};
/// let spec = IrregularitySpec::new(ErriLevel::Low);
/// let a = Alignment::synthesise(&spec, 7).unwrap();
/// let b = Alignment::synthesise(&spec, 7).unwrap();
/// assert_eq!(a.value_m(123.4).to_bits(), b.value_m(123.4).to_bits());
/// assert!((a.variance_m2().sqrt() - 2.076e-3).abs() < 0.001e-3);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    omega_rad_per_m: Vec<f64>,
    amplitude_m: Vec<f64>,
    phase_rad: Vec<f64>,
}

impl Alignment {
    /// Synthesises a seeded series from the ERRI spectrum of `spec`.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] from [`IrregularitySpec::validate`].
    pub fn synthesise(spec: &IrregularitySpec, seed: u64) -> Result<Self> {
        spec.validate()?;
        let spectrum = ErriSpectrum::new(spec.level);
        let (w_lo, w_hi) = spec.band_rad_per_m();
        let n = spec.components;
        let dw = (w_hi - w_lo) / n as f64;
        let mut rng = ChaCha20Rng::seed_from_u64(seed);
        let mut omega = Vec::with_capacity(n);
        let mut amp = Vec::with_capacity(n);
        let mut phase = Vec::with_capacity(n);
        for k in 0..n {
            let lo = w_lo + k as f64 * dw;
            let hi = if k + 1 == n { w_hi } else { lo + dw };
            let jitter: f64 = rng.random();
            let ph: f64 = rng.random::<f64>() * 2.0 * PI;
            omega.push(lo + jitter * (hi - lo));
            amp.push(spec.scale * (2.0 * spectrum.band_variance_m2(lo, hi)).sqrt());
            phase.push(ph);
        }
        Ok(Alignment {
            omega_rad_per_m: omega,
            amplitude_m: amp,
            phase_rad: phase,
        })
    }

    /// Number of cosine components.
    pub fn components(&self) -> usize {
        self.omega_rad_per_m.len()
    }

    /// Variance of the process, Σ aₖ²/2 (m²) — equal to the spectrum's band
    /// variance by construction.
    pub fn variance_m2(&self) -> f64 {
        self.amplitude_m.iter().map(|a| 0.5 * a * a).sum()
    }

    /// The exact sum at `x_m` (m). Costs one cosine per component; see
    /// [`Alignment::tabulate`] for repeated evaluation.
    pub fn value_m(&self, x_m: f64) -> f64 {
        self.omega_rad_per_m
            .iter()
            .zip(&self.amplitude_m)
            .zip(&self.phase_rad)
            .map(|((w, a), p)| a * (w * x_m + p).cos())
            .sum()
    }

    /// The exact slope dy/dx at `x_m` (rad).
    pub fn slope(&self, x_m: f64) -> f64 {
        self.omega_rad_per_m
            .iter()
            .zip(&self.amplitude_m)
            .zip(&self.phase_rad)
            .map(|((w, a), p)| -a * w * (w * x_m + p).sin())
            .sum()
    }

    /// Evaluates the series and its slope on the grid `x0, x0 + h, …` covering
    /// `[x0_m, x1_m]` and returns an interpolating table that owns `self`.
    ///
    /// Uses a phasor recurrence per component (one complex multiplication per
    /// grid point), re-anchored with an exact cosine every 256 points so that
    /// rounding does not accumulate.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for a non-finite or empty range or a
    /// non-positive spacing, or more than 100 million grid points.
    pub fn tabulate(self, x0_m: f64, x1_m: f64, spacing_m: f64) -> Result<AlignmentTable> {
        if !(x0_m.is_finite() && x1_m.is_finite() && x1_m > x0_m) {
            return Err(RailError::invalid(
                "range",
                format!("need finite x0 < x1, got [{x0_m}, {x1_m}] m"),
            ));
        }
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(RailError::invalid(
                "grid_spacing_m",
                format!("must be positive, got {spacing_m}"),
            ));
        }
        let n = ((x1_m - x0_m) / spacing_m).ceil() as usize + 1;
        if n > 100_000_000 {
            return Err(RailError::invalid(
                "grid_spacing_m",
                format!("{n} grid points over [{x0_m}, {x1_m}] m is too many"),
            ));
        }
        let mut y = vec![0.0; n];
        let mut dy = vec![0.0; n];
        const ANCHOR: usize = 256;
        for ((&w, &a), &p) in self
            .omega_rad_per_m
            .iter()
            .zip(&self.amplitude_m)
            .zip(&self.phase_rad)
        {
            let (rs, rc) = (w * spacing_m).sin_cos();
            let (mut zr, mut zi) = (0.0, 0.0);
            for j in 0..n {
                if j % ANCHOR == 0 {
                    let (s, c) = (w * (x0_m + j as f64 * spacing_m) + p).sin_cos();
                    zr = c;
                    zi = s;
                }
                y[j] += a * zr;
                dy[j] -= a * w * zi;
                let nr = zr * rc - zi * rs;
                zi = zr * rs + zi * rc;
                zr = nr;
            }
        }
        Ok(AlignmentTable {
            x0_m,
            spacing_m,
            y_m: y,
            slope: dy,
            alignment: self,
            fade: None,
        })
    }
}

/// An [`Alignment`] tabulated on a uniform grid, interpolated with cubic
/// Hermite polynomials through the exact values and slopes.
///
/// Outside its grid it falls back to the exact (slow) sum, so it is correct
/// everywhere.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignmentTable {
    x0_m: f64,
    spacing_m: f64,
    y_m: Vec<f64>,
    slope: Vec<f64>,
    alignment: Alignment,
    /// Fade-in (start, length) in m, if applied.
    fade: Option<(f64, f64)>,
}

/// Smoothstep weight w(s) = 3u² − 2u³, u = (s − s0)/L clamped to [0, 1], and
/// its derivative; C¹, so the faded alignment stays C¹.
fn fade_weight(s_m: f64, start_m: f64, length_m: f64) -> (f64, f64) {
    let u = (s_m - start_m) / length_m;
    if u <= 0.0 {
        (0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0)
    } else {
        (u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / length_m)
    }
}

impl AlignmentTable {
    /// The underlying series.
    pub fn alignment(&self) -> &Alignment {
        &self.alignment
    }

    /// The alignment multiplied by a smooth ramp from 0 at `start_m` to 1 at
    /// `start_m + length_m` (zero before): the track as laid for a run that
    /// starts with the vehicle centred. `length_m = 0` leaves it unchanged.
    ///
    /// # Example
    /// ```
    /// use models_rail::track::{Alignment, ErriLevel, IrregularitySpec};
    /// let a = Alignment::synthesise(&IrregularitySpec::new(ErriLevel::Low), 1).unwrap();
    /// let t = a.tabulate(-10.0, 200.0, 0.05).unwrap().with_fade_in(0.0, 50.0);
    /// assert_eq!(t.value_m(-5.0), 0.0);
    /// assert!((t.value_m(120.0) - t.alignment().value_m(120.0)).abs() < 1e-8);
    /// ```
    pub fn with_fade_in(mut self, start_m: f64, length_m: f64) -> Self {
        if length_m <= 0.0 {
            return self;
        }
        for j in 0..self.y_m.len() {
            let s = self.x0_m + j as f64 * self.spacing_m;
            let (w, dw) = fade_weight(s, start_m, length_m);
            self.slope[j] = w * self.slope[j] + dw * self.y_m[j];
            self.y_m[j] *= w;
        }
        self.fade = Some((start_m, length_m));
        self
    }

    /// Range covered by the grid (m).
    pub fn range_m(&self) -> (f64, f64) {
        (
            self.x0_m,
            self.x0_m + (self.y_m.len() - 1) as f64 * self.spacing_m,
        )
    }

    /// Alignment y(x) in m, interpolated.
    ///
    /// # Example
    /// ```
    /// use models_rail::track::{Alignment, ErriLevel, IrregularitySpec};
    /// let a = Alignment::synthesise(&IrregularitySpec::new(ErriLevel::High), 1).unwrap();
    /// let exact = a.value_m(42.123);
    /// let t = a.tabulate(0.0, 100.0, 0.05).unwrap();
    /// assert!((t.value_m(42.123) - exact).abs() < 1e-8);
    /// ```
    pub fn value_m(&self, x_m: f64) -> f64 {
        let u = (x_m - self.x0_m) / self.spacing_m;
        let last = self.y_m.len() - 1;
        if !(u >= 0.0 && u <= last as f64) {
            let w = self.fade.map_or(1.0, |(s0, l)| fade_weight(x_m, s0, l).0);
            return if w == 0.0 {
                0.0
            } else {
                w * self.alignment.value_m(x_m)
            };
        }
        let j = (u.floor() as usize).min(last.saturating_sub(1));
        if last == 0 {
            return self.y_m[0];
        }
        let t = u - j as f64;
        let h = self.spacing_m;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        h00 * self.y_m[j]
            + h10 * h * self.slope[j]
            + h01 * self.y_m[j + 1]
            + h11 * h * self.slope[j + 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_variance_matches_numerical_integral() {
        // Independent check of the closed form: composite Simpson on a log grid.
        let s = ErriSpectrum::new(ErriLevel::High);
        let (a, b) = (2.0 * PI / 150.0, 2.0 * PI / 3.0);
        let n = 20_000;
        let (la, lb) = (a.ln(), b.ln());
        let h = (lb - la) / n as f64;
        let f = |u: f64| {
            let w = u.exp();
            s.psd_m2_per_rad_per_m(w) * w
        };
        let mut sum = f(la) + f(lb);
        for i in 1..n {
            sum += f(la + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        let simpson = sum * h / 3.0;
        let closed = s.band_variance_m2(a, b);
        assert!(
            ((closed - simpson) / simpson).abs() < 1e-9,
            "{closed} vs {simpson}"
        );
    }

    #[test]
    fn variance_is_the_band_variance_and_seeds_differ() {
        let spec = IrregularitySpec::new(ErriLevel::Low);
        let a = Alignment::synthesise(&spec, 1).unwrap();
        let b = Alignment::synthesise(&spec, 2).unwrap();
        let (w1, w2) = spec.band_rad_per_m();
        let want = ErriSpectrum::new(ErriLevel::Low).band_variance_m2(w1, w2);
        assert!(((a.variance_m2() - want) / want).abs() < 1e-12);
        assert_ne!(a.value_m(10.0), b.value_m(10.0));
        assert!(a.omega_rad_per_m.iter().all(|&w| (w1..=w2).contains(&w)));
    }

    #[test]
    fn scale_multiplies_the_series_and_the_variance_by_its_square() {
        let spec = IrregularitySpec::new(ErriLevel::Low);
        let half = IrregularitySpec {
            scale: 0.5,
            ..spec.clone()
        };
        let a = Alignment::synthesise(&spec, 4).unwrap();
        let b = Alignment::synthesise(&half, 4).unwrap();
        let (w1, w2) = spec.band_rad_per_m();
        let want = 0.25 * ErriSpectrum::new(ErriLevel::Low).band_variance_m2(w1, w2);
        assert!(((b.variance_m2() - want) / want).abs() < 1e-12);
        // Same seed, same frequencies and phases: the same series halved.
        for x in [0.0, 17.3, 250.0] {
            assert!((b.value_m(x) - 0.5 * a.value_m(x)).abs() < 1e-15);
        }
        let bad = IrregularitySpec {
            scale: -1.0,
            ..spec
        };
        let e = Alignment::synthesise(&bad, 0).unwrap_err();
        assert!(matches!(e, RailError::InvalidParameter { ref field, .. } if field == "scale"));
    }

    #[test]
    fn table_interpolates_the_exact_sum() {
        let mut spec = IrregularitySpec::new(ErriLevel::High);
        spec.components = 300;
        let a = Alignment::synthesise(&spec, 3).unwrap();
        let exact: Vec<(f64, f64)> = (0..500)
            .map(|i| {
                let x = -20.0 + i as f64 * 0.7371;
                (x, a.value_m(x))
            })
            .collect();
        let t = a.clone().tabulate(-25.0, 400.0, 0.05).unwrap();
        let sigma = a.variance_m2().sqrt();
        for (x, y) in exact {
            assert!((t.value_m(x) - y).abs() < 1e-6 * sigma, "x = {x}");
        }
        // Outside the grid: the exact sum.
        assert_eq!(t.value_m(1000.0), a.value_m(1000.0));
    }

    #[test]
    fn invalid_spec_names_the_field() {
        let mut spec = IrregularitySpec::new(ErriLevel::Low);
        spec.max_wavelength_m = 2.0;
        let e = Alignment::synthesise(&spec, 0).unwrap_err();
        assert!(
            matches!(e, RailError::InvalidParameter { ref field, .. } if field == "max_wavelength_m")
        );
        let mut spec = IrregularitySpec::new(ErriLevel::Low);
        spec.components = 0;
        let e = Alignment::synthesise(&spec, 0).unwrap_err();
        assert!(
            matches!(e, RailError::InvalidParameter { ref field, .. } if field == "components")
        );
    }
}
