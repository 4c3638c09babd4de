//! The Wiener smoother for a track-geometry record.
//!
//! A recording car's alignment record is the alignment plus white noise
//! (DESIGN.md §5: 0.3 mm on a 0.25 m grid). The estimator uses a smoothed
//! record `û` and models what is left, `y_irr − û`, as an error state. Which
//! smoother matters for the conicity, not only how much noise it leaves:
//! the creep moment acts through `Δr(y_w − y_irr)`, so the record is a
//! regressor of the estimate, and an error correlated with the smoothed
//! record biases the conicity (errors in variables). Too little smoothing
//! passes noise that the filter reads as rail motion (the estimate comes out
//! low); too much removes real short-wavelength alignment that then shows up
//! as an error correlated with the record (high). The minimum-mean-square
//! (Wiener) estimate is the one whose error is uncorrelated with the
//! estimate itself (a Berkson error), which is what removes the bias
//! (docs/estimator.md has the measurements).
//!
//! At the short wavelengths where the noise matters, railway alignment
//! spectra fall as Ω⁻⁴ (ERRI B176: `S ≈ A Ωc²/Ω⁴` above Ωc), so the Wiener
//! gain `S/(S + N)` is the fourth-order low pass
//!
//! ```text
//! H(Ω) = 1 / (1 + (Ω/Ω₀)⁴),   Ω₀ the wavenumber where the alignment's PSD equals the noise's
//! h(s) = (Ω₀ / (2√2)) e^{−b|s|} (cos b s + sin b|s|),   b = Ω₀/√2      (its kernel, ∫h = 1)
//! ```
//!
//! with the noise's one-sided PSD `N = σ_n² Δs / π` (white samples of
//! standard deviation σ_n every Δs). Ω₀ is found from the record itself: the
//! lowest wavenumber at which its Welch spectrum (signal plus noise) falls to
//! 2N. The error left, `S N/(S + N) ≈ N H`, has variance
//! `σ_e² = N Ω₀ π/(2√2)` and integral correlation length `√2/Ω₀`: the
//! estimator's record-error states ([`super::RecordErrorModel`]).

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use crate::{RailError, Result};

/// Welch segment length (points): 256 m at 0.25 m, several per 60 s run.
const SEGMENT: usize = 1024;
/// The cut-off is searched above this wavenumber (rad/m; 12.6 m
/// wavelength): below it every track record is far above any noise.
const MIN_CUTOFF_RAD_PER_M: f64 = 0.5;

/// The Wiener smoother of one record: its cut-off Ω₀ and the error left.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WienerSmoother {
    /// Ω₀ (rad/m): the alignment's PSD equals the noise's there.
    pub cutoff_rad_per_m: f64,
    /// Standard deviation of the error left after smoothing (m).
    pub error_sigma_m: f64,
    /// Its integral correlation length (m).
    pub error_correlation_m: f64,
}

impl WienerSmoother {
    /// The smoother for a record on a uniform grid of spacing `spacing_m`
    /// whose points carry white noise of standard deviation `noise_m`.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for a record shorter than one Welch
    /// segment (256 points), or non-positive spacing or noise.
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::record_filter::WienerSmoother;
    /// // A record of pure white noise (σ 0.3 mm every 0.25 m): the cut-off
    /// // sits at the bottom of the searched band, the error is the noise
    /// // left in it.
    /// let noise: Vec<f64> = (0..4096).map(|k| 3e-4 * ((k * 7919 % 1000) as f64 / 500.0 - 1.0) * 1.732).collect();
    /// let w = WienerSmoother::fit(&noise, 0.25, 3e-4)?;
    /// assert!(w.cutoff_rad_per_m < 1.0);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn fit(record_m: &[f64], spacing_m: f64, noise_m: f64) -> Result<Self> {
        if !(spacing_m.is_finite() && spacing_m > 0.0 && noise_m.is_finite() && noise_m > 0.0) {
            return Err(RailError::invalid(
                "estimator.record_noise_m",
                format!(
                    "the Wiener smoother needs a positive grid spacing and noise, got {spacing_m} m, {noise_m} m"
                ),
            ));
        }
        let seg = SEGMENT.min(record_m.len().next_power_of_two() / 2);
        if seg < 256 {
            return Err(RailError::invalid(
                "track_geometry",
                format!(
                    "the Wiener smoother needs at least 512 record points, got {}",
                    record_m.len()
                ),
            ));
        }
        let psd = welch(record_m, seg, spacing_m);
        let noise_psd = noise_m * noise_m * spacing_m / std::f64::consts::PI;
        let nyquist = std::f64::consts::PI / spacing_m;
        // Band-average on log-spaced bins (eighth octaves) so one noisy bin
        // does not decide; the first bin at or below 2N gives Ω₀.
        let mut cutoff = nyquist;
        let mut lo = MIN_CUTOFF_RAD_PER_M;
        while lo < nyquist {
            let hi = lo * 2f64.powf(0.125);
            let band: Vec<f64> = psd
                .iter()
                .filter(|(w, _)| *w >= lo && *w < hi)
                .map(|(_, p)| *p)
                .collect();
            if !band.is_empty() {
                let mean = band.iter().sum::<f64>() / band.len() as f64;
                if mean <= 2.0 * noise_psd {
                    cutoff = (lo * hi).sqrt();
                    break;
                }
            }
            lo = hi;
        }
        let cutoff = cutoff.max(MIN_CUTOFF_RAD_PER_M);
        let variance = noise_psd * cutoff * std::f64::consts::PI / (2.0 * std::f64::consts::SQRT_2);
        Ok(Self {
            cutoff_rad_per_m: cutoff,
            error_sigma_m: variance.sqrt(),
            error_correlation_m: std::f64::consts::SQRT_2 / cutoff,
        })
    }

    /// The kernel `h(s)` (1/m).
    pub fn kernel(&self, s_m: f64) -> f64 {
        let b = self.cutoff_rad_per_m / std::f64::consts::SQRT_2;
        let x = b * s_m.abs();
        self.cutoff_rad_per_m / (2.0 * std::f64::consts::SQRT_2) * (-x).exp() * (x.cos() + x.sin())
    }

    /// The record smoothed by the kernel (points `s` strictly increasing,
    /// any spacing): `Σ h(s_j − s_i) Δs_j / Σ h(s_j − s_i) Δs_j`, the kernel
    /// truncated where `e^{−b|s|}` falls below 1e-6.
    pub fn smooth(&self, s_m: &[f64], a_m: &[f64]) -> Vec<f64> {
        let n = s_m.len();
        let b = self.cutoff_rad_per_m / std::f64::consts::SQRT_2;
        let reach = 14.0 / b;
        let width = |j: usize| {
            let left = if j > 0 {
                s_m[j] - s_m[j - 1]
            } else {
                s_m[1] - s_m[0]
            };
            let right = if j + 1 < n { s_m[j + 1] - s_m[j] } else { left };
            0.5 * (left + right)
        };
        let mut out = vec![0.0; n];
        let mut lo = 0;
        for i in 0..n {
            while s_m[lo] < s_m[i] - reach {
                lo += 1;
            }
            let (mut sw, mut swa) = (0.0, 0.0);
            let mut j = lo;
            while j < n && s_m[j] <= s_m[i] + reach {
                let w = self.kernel(s_m[j] - s_m[i]) * width(j);
                sw += w;
                swa += w * a_m[j];
                j += 1;
            }
            out[i] = swa / sw;
        }
        out
    }
}

/// One-sided Welch PSD (Hann window, half overlap) of `x` sampled every
/// `dx`: pairs (Ω in rad/m, PSD in units²/(rad/m)), normalised so that
/// `Σ PSD ΔΩ` is the variance.
fn welch(x: &[f64], seg: usize, dx: f64) -> Vec<(f64, f64)> {
    let mut planner = FftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(seg);
    let window: Vec<f64> = (0..seg)
        .map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / seg as f64).cos())
        .collect();
    let wss: f64 = window.iter().map(|w| w * w).sum();
    let mut acc = vec![0.0; seg / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    let mut buf = vec![Complex::new(0.0, 0.0); seg];
    while start + seg <= x.len() {
        let mean = x[start..start + seg].iter().sum::<f64>() / seg as f64;
        for k in 0..seg {
            buf[k] = Complex::new((x[start + k] - mean) * window[k], 0.0);
        }
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
        count += 1;
        start += seg / 2;
    }
    let d_omega = 2.0 * std::f64::consts::PI / (seg as f64 * dx);
    acc.iter()
        .enumerate()
        .skip(1)
        // Periodogram with window: two-sided PSD per cycle/m is
        // dx |X|²/Σw²; per rad/m divide by 2π; one-sided doubles it.
        .map(|(k, &a)| {
            (
                k as f64 * d_omega,
                a / count as f64 * dx / (std::f64::consts::PI * wss),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_of_white_noise_is_the_noise_density() {
        let (sigma, dx) = (3e-4, 0.25);
        let mut state = 12345u64;
        let mut normal = || {
            // Box–Muller on a small LCG: enough for a density check.
            let mut u = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
        };
        let x: Vec<f64> = (0..65536).map(|_| sigma * normal()).collect();
        let psd = welch(&x, SEGMENT, dx);
        let mean = psd.iter().map(|p| p.1).sum::<f64>() / psd.len() as f64;
        let want = sigma * sigma * dx / std::f64::consts::PI;
        assert!((mean / want - 1.0).abs() < 0.02, "{mean} vs {want}");
    }

    #[test]
    fn the_kernel_is_the_fourth_order_low_pass() {
        let w = WienerSmoother {
            cutoff_rad_per_m: 2.0,
            error_sigma_m: 0.0,
            error_correlation_m: 0.0,
        };
        // H(Ω) = ∫ h(s) cos(Ωs) ds by the midpoint rule.
        let ds = 1e-3;
        for omega in [0.0, 1.0, 2.0, 3.0, 5.0] {
            let h: f64 = (-20_000..20_000)
                .map(|k| {
                    let s = (k as f64 + 0.5) * ds;
                    w.kernel(s) * (omega * s).cos() * ds
                })
                .sum();
            let want = 1.0 / (1.0 + (omega / 2.0_f64).powi(4));
            assert!((h - want).abs() < 1e-6, "Ω {omega}: {h} vs {want}");
        }
    }
}
