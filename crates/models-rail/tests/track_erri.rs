//! The synthesised ERRI B176 alignment against the formula: RMS over the
//! band, and the spectrum by an independent Welch estimate (rustfft).

use std::f64::consts::PI;

use models_rail::track::{Alignment, ErriLevel, ErriSpectrum, IrregularitySpec};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

const SPACING_M: f64 = 0.5;

fn series(level: ErriLevel, seed: u64, length_m: f64) -> (IrregularitySpec, Vec<f64>) {
    let spec = IrregularitySpec::new(level);
    let table = Alignment::synthesise(&spec, seed)
        .unwrap()
        .tabulate(0.0, length_m, SPACING_M)
        .unwrap();
    let n = (length_m / SPACING_M) as usize;
    (
        spec,
        (0..n)
            .map(|j| table.value_m(j as f64 * SPACING_M))
            .collect(),
    )
}

/// One-sided PSD in m²/(rad/m) by Welch's method (Hann, 50 % overlap), at
/// Ω_k = 2π k / (N Δ).
fn welch_psd(x: &[f64], n: usize) -> Vec<(f64, f64)> {
    let w: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
        .collect();
    let w2: f64 = w.iter().map(|v| v * v).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(n);
    let mut acc = vec![0.0; n / 2 + 1];
    let mut segments = 0;
    let mut start = 0;
    while start + n <= x.len() {
        let seg = &x[start..start + n];
        let mean = seg.iter().sum::<f64>() / n as f64;
        let mut buf: Vec<Complex<f64>> = seg
            .iter()
            .zip(&w)
            .map(|(v, wi)| Complex::new((v - mean) * wi, 0.0))
            .collect();
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
        segments += 1;
        start += n / 2;
    }
    // Two-sided density per cycle/m: Δ |X|² / Σw²; one-sided ×2; per rad/m /2π.
    acc.iter()
        .enumerate()
        .map(|(k, a)| {
            let omega = 2.0 * PI * k as f64 / (n as f64 * SPACING_M);
            (
                omega,
                2.0 * SPACING_M * a / (w2 * segments as f64) / (2.0 * PI),
            )
        })
        .collect()
}

#[test]
fn rms_over_the_band_is_the_formulas() {
    for (level, seed) in [(ErriLevel::Low, 11), (ErriLevel::High, 12)] {
        let (spec, y) = series(level, seed, 12_000.0);
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        let rms = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
        let (w1, w2) = spec.band_rad_per_m();
        let want = ErriSpectrum::new(level).band_variance_m2(w1, w2).sqrt();
        eprintln!(
            "{level:?}: RMS {:.4} mm, formula {:.4} mm",
            rms * 1e3,
            want * 1e3
        );
        assert!(((rms - want) / want).abs() < 0.10, "{rms} vs {want}");
    }
    // DESIGN.md §5: 2.08 / 0.71 mm for "low" over 3–150 m / 3–25 m,
    // 3.53 / 1.21 mm for "high" (the lateral-alignment coefficients).
    for (level, broad, short) in [
        (ErriLevel::Low, 2.08e-3, 0.71e-3),
        (ErriLevel::High, 3.53e-3, 1.21e-3),
    ] {
        let s = ErriSpectrum::new(level);
        let rms = |l1: f64, l2: f64| s.band_variance_m2(2.0 * PI / l2, 2.0 * PI / l1).sqrt();
        assert!((rms(3.0, 150.0) - broad).abs() < 0.005e-3, "{level:?}");
        assert!((rms(3.0, 25.0) - short).abs() < 0.005e-3, "{level:?}");
    }
}

#[test]
fn welch_spectrum_follows_the_formula_band_by_band() {
    for (level, seed) in [(ErriLevel::Low, 5), (ErriLevel::High, 6)] {
        let (spec, y) = series(level, seed, 40_000.0);
        let psd = welch_psd(&y, 2048);
        let formula = ErriSpectrum::new(level);
        let (w1, w2) = spec.band_rad_per_m();
        // Six logarithmic bands inside the synthesis band, a quarter of an
        // octave off each edge (the window's leakage blurs the edges).
        let (lo, hi) = ((w1 * 1.2_f64).ln(), (w2 / 1.2).ln());
        let bands = 6;
        for b in 0..bands {
            let a = (lo + (hi - lo) * b as f64 / bands as f64).exp();
            let c = (lo + (hi - lo) * (b + 1) as f64 / bands as f64).exp();
            let inside: Vec<&(f64, f64)> = psd.iter().filter(|(w, _)| *w >= a && *w < c).collect();
            assert!(inside.len() >= 3, "band {b}: {} bins", inside.len());
            let est = inside.iter().map(|(_, p)| p).sum::<f64>() / inside.len() as f64;
            let want = inside
                .iter()
                .map(|(w, _)| formula.psd_m2_per_rad_per_m(*w))
                .sum::<f64>()
                / inside.len() as f64;
            let err = (est - want) / want;
            eprintln!(
                "{level:?} band {a:.3}–{c:.3} rad/m: Welch {est:.3e}, formula {want:.3e}, {err:+.3}"
            );
            assert!(err.abs() < 0.10, "{level:?} band {b}: {est} vs {want}");
        }
        // Outside the band the series has no power (below 1 % of the edge).
        let edge = formula.psd_m2_per_rad_per_m(w2);
        let beyond = psd.iter().filter(|(w, _)| *w > 2.0 * w2 && *w < 4.0 * w2);
        for (w, p) in beyond {
            assert!(*p < 0.01 * edge, "Ω = {w}: {p}");
        }
    }
}

#[test]
fn different_seeds_give_different_series_and_no_repetition_within_a_run() {
    let (_, a) = series(ErriLevel::Low, 1, 8000.0);
    let (_, b) = series(ErriLevel::Low, 2, 8000.0);
    let corr = |x: &[f64], y: &[f64]| {
        let sxy: f64 = x.iter().zip(y).map(|(p, q)| p * q).sum();
        let sxx: f64 = x.iter().map(|p| p * p).sum();
        let syy: f64 = y.iter().map(|q| q * q).sum();
        sxy / (sxx * syy).sqrt()
    };
    assert!(
        corr(&a, &b).abs() < 0.2,
        "seeds 1 and 2 correlate {}",
        corr(&a, &b)
    );
    // With equally spaced frequencies the default series would repeat after
    // 2π/ΔΩ = 6.27 km; the jitter must break that.
    let period = (2.0 * PI / ((2.0 * PI / 3.0 - 2.0 * PI / 150.0) / 2048.0) / SPACING_M) as usize;
    let n = 2000;
    let r = corr(&a[..n], &a[period..period + n]);
    assert!(r.abs() < 0.5, "correlation across the nominal period {r}");
}
