//! Harmonic linearisation (describing function) of Δr, DESIGN.md §4:
//! tanγe(ŷ) = (1/(2πŷ)) ∫₀^{2π} Δr(c + ŷ sin φ) sin φ dφ.
//!
//! For an asymmetric Δr the oscillation is taken about the centre c at which
//! the cycle-average of Δr vanishes (the bias of a dual-input describing
//! function): a periodic motion needs zero mean lateral "force" over a cycle,
//! so this is the only centre consistent with a sustained sinusoid. For a
//! symmetric wheelset (Δr odd) c = 0.

use super::delta_r::{DeltaRFunction, Equilibrium};
use crate::error::{RailError, Result};
use crate::scalar_search::brent_root;

/// The harmonic linearisation at one amplitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarmonicLinearisation {
    /// Amplitude ŷ, mm.
    pub amplitude_mm: f64,
    /// Centre of the oscillation, mm (zero cycle-average of Δr).
    pub centre_mm: f64,
    /// Equivalent conicity.
    pub tan_gamma_e: f64,
}

/// ∫ Δr(c + a sin φ) dφ and ∫ Δr(c + a sin φ) sin φ dφ over φ ∈ [−π/2, π/2],
/// exact for the linearly interpolated table.
pub(crate) fn sine_moments(dr: &DeltaRFunction, c: f64, a: f64) -> Result<(f64, f64)> {
    let (lo, hi) = dr.range_mm();
    let tol = 1e-9 * (1.0 + a);
    if c - a < lo - tol || c + a > hi + tol {
        return Err(RailError::invalid(
            "amplitude_mm",
            format!(
                "oscillation {c:.3} ± {a} mm does not fit in the Δr table [{lo}, {hi}] mm ({})",
                dr.source()
            ),
        ));
    }
    let (y, d) = (dr.y_mm(), dr.delta_r_mm());
    let (first, last) = (dr.segment(c - a), dr.segment(c + a));
    // The window ends map to ±π/2 exactly: asin is ill-conditioned at ±1,
    // and one rounding of c ± a would cost 1e-8 rad there.
    let half_pi = std::f64::consts::FRAC_PI_2;
    let phi_of = |yy: f64| {
        if yy <= c - a {
            -half_pi
        } else if yy >= c + a {
            half_pi
        } else {
            ((yy - c) / a).clamp(-1.0, 1.0).asin()
        }
    };
    let (mut m0, mut m1) = (0.0, 0.0);
    for k in first..=last {
        let ya = y[k].max(c - a);
        let yb = y[k + 1].min(c + a);
        if yb <= ya {
            continue;
        }
        let beta = (d[k + 1] - d[k]) / (y[k + 1] - y[k]);
        // Δr = α + β a sin φ on this piece.
        let alpha = d[k] + beta * (c - y[k]);
        let (pa, pb) = (phi_of(ya), phi_of(yb));
        let dphi = pb - pa;
        let dcos = pa.cos() - pb.cos();
        let dsin2 = (2.0 * pb).sin() - (2.0 * pa).sin();
        m0 += alpha * dphi + beta * a * dcos;
        m1 += alpha * dcos + beta * a * (0.5 * dphi - 0.25 * dsin2);
    }
    Ok((m0, m1))
}

/// Harmonic linearisation of `dr` at amplitude `amplitude_mm` (mm).
///
/// ```
/// use models_rail::conicity::{DeltaRFunction, harmonic};
/// // A 1:20 cone: Δr = 2 · 0.05 · y.
/// let dr = DeltaRFunction::new(vec![-10.0, 0.0, 10.0], vec![-1.0, 0.0, 1.0])?;
/// assert!((harmonic(&dr, 3.0)?.tan_gamma_e - 0.05).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn harmonic(dr: &DeltaRFunction, amplitude_mm: f64) -> Result<HarmonicLinearisation> {
    if !(amplitude_mm.is_finite() && amplitude_mm > 0.0) {
        return Err(RailError::invalid(
            "amplitude_mm",
            format!("must be positive, got {amplitude_mm}"),
        ));
    }
    let a = amplitude_mm;
    let start = match dr.equilibrium_mm()? {
        Equilibrium::Neutral => {
            return Ok(HarmonicLinearisation {
                amplitude_mm: a,
                centre_mm: 0.0,
                tan_gamma_e: 0.0,
            });
        }
        Equilibrium::At(y0) => y0,
    };
    let (lo, hi) = dr.range_mm();
    let (c_lo, c_hi) = (lo + a, hi - a);
    if c_lo > c_hi {
        return Err(RailError::invalid(
            "amplitude_mm",
            format!(
                "amplitude {a} mm exceeds half the Δr table [{lo}, {hi}] mm ({})",
                dr.source()
            ),
        ));
    }
    let mean = |c: f64| sine_moments(dr, c, a).map_or(f64::NAN, |m| m.0);
    // |mean| below this is zero to rounding (the moments sum ~2a/h terms of
    // size π·|Δr|).
    let scale = dr.delta_r_mm().iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let tol = 1e-12 * std::f64::consts::PI * (1.0 + scale);
    let c0 = start.clamp(c_lo, c_hi);
    let f0 = mean(c0);
    let mut centre = None;
    let mut bracket = None;
    if f0.abs() <= tol {
        // Odd tables land here at once: the centre is the equilibrium.
        centre = Some(c0);
    } else if f0.is_finite() {
        // Secant steps from the equilibrium; d(mean)/dc ≈ π × the mean slope
        // of Δr over the swing.
        let slope = match (dr.eval_mm(c0 + a), dr.eval_mm(c0 - a)) {
            (Some(hi), Some(lo)) if hi > lo => (hi - lo) / (2.0 * a),
            _ => 0.1,
        };
        let (mut ca, mut fa) = (c0, f0);
        let mut cb = (c0 - f0 / (std::f64::consts::PI * slope)).clamp(c_lo, c_hi);
        for _ in 0..12 {
            let fb = mean(cb);
            if !fb.is_finite() {
                break;
            }
            if fb.abs() <= tol {
                centre = Some(cb);
                break;
            }
            if fa * fb < 0.0 {
                bracket = Some((ca, cb, fa, fb));
                break;
            }
            let next = cb - fb * (cb - ca) / (fb - fa);
            if !next.is_finite() || next == cb {
                break;
            }
            (ca, fa) = (cb, fb);
            cb = next.clamp(c_lo, c_hi);
        }
        if centre.is_none() && bracket.is_none() {
            // Expanding search outwards from the equilibrium.
            let dir = -f0.signum();
            let mut step = 0.01;
            let (mut ca, mut fa) = (c0, f0);
            loop {
                let cb = (c0 + dir * step).clamp(c_lo, c_hi);
                let fb = mean(cb);
                if fa * fb <= 0.0 {
                    bracket = Some((ca, cb, fa, fb));
                    break;
                }
                if cb == c_lo || cb == c_hi || !fb.is_finite() {
                    break;
                }
                (ca, fa) = (cb, fb);
                step *= 2.0;
            }
        }
        if centre.is_none() {
            centre = bracket.and_then(|(ca, cb, fa, fb)| brent_root(mean, ca, cb, fa, fb, 1e-12));
        }
    }
    let centre = centre.ok_or_else(|| RailError::Numerical {
        context: "harmonic linearisation".into(),
        message: format!(
            "no centre with zero cycle-average of Δr for amplitude {a} mm within the table"
        ),
    })?;
    let (_, m1) = sine_moments(dr, centre, a)?;
    Ok(HarmonicLinearisation {
        amplitude_mm: a,
        centre_mm: centre,
        tan_gamma_e: m1 / (std::f64::consts::PI * a),
    })
}
