//! Linear stability of the half vehicle: eigenvalues of the 14×14 dynamic
//! part of the state matrix (κ and φ are inputs, not modes) and the critical
//! (hunting) speed as a function of conicity.
//!
//! The critical speed is the lowest speed at which an eigenvalue crosses into
//! the right half plane. [`critical_speed_mps`] scans the speed range on a
//! grid (the maximum real part is not monotonic in speed: a mode can become
//! stable again at higher speed, and a different one take over), then bisects
//! the first bracket to the requested tolerance.

use faer::Mat;
use faer::complex::Complex;

use super::VehicleParams;
use super::half_vehicle::{N_DYNAMIC, N_STATES, state_matrix_into};
use crate::{RailError, Result};

/// One eigenvalue of the dynamic part with its modal frequency and damping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Real part σ (1/s); positive means growing.
    pub real_per_s: f64,
    /// Imaginary part ω (rad/s), ≥ 0 (one of each conjugate pair is kept).
    pub imag_rad_per_s: f64,
    /// Damped frequency ω / 2π (Hz).
    pub frequency_hz: f64,
    /// Damping ratio −σ / |s| (1 for a real negative eigenvalue).
    pub damping_ratio: f64,
}

/// The 14×14 dynamic part of the state matrix at speed `speed_mps` and
/// conicity `conicity`.
///
/// # Errors
/// As [`super::half_vehicle::state_matrix_into`].
pub fn dynamic_matrix(p: &VehicleParams, speed_mps: f64, conicity: [f64; 2]) -> Result<Mat<f64>> {
    let mut a = Mat::zeros(N_STATES, N_STATES);
    state_matrix_into(p, speed_mps, conicity, a.as_mut())?;
    Ok(a.submatrix(0, 0, N_DYNAMIC, N_DYNAMIC).to_owned())
}

/// Eigenvalues of the dynamic part (faer's real non-symmetric solver).
///
/// # Errors
/// As [`dynamic_matrix`]; [`RailError::Numerical`] if the eigenvalue
/// iteration does not converge.
///
/// # Example
/// ```
/// use models_rail::vehicle::{stability, VehicleParams};
/// let p = VehicleParams::design_default()?;
/// let ev = stability::eigenvalues(&p, 250.0 / 3.6, [0.178, 0.178])?;
/// assert_eq!(ev.len(), 14);
/// assert!(ev.iter().all(|s| s.re < 0.0)); // stable at 250 km/h
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn eigenvalues(
    p: &VehicleParams,
    speed_mps: f64,
    conicity: [f64; 2],
) -> Result<Vec<Complex<f64>>> {
    dynamic_matrix(p, speed_mps, conicity)?
        .eigenvalues()
        .map_err(|e| RailError::Numerical {
            context: "stability::eigenvalues".into(),
            message: format!("eigenvalue iteration failed: {e:?}"),
        })
}

/// The modes (one per conjugate pair, real eigenvalues individually), sorted
/// by decreasing real part.
///
/// # Errors
/// As [`eigenvalues`].
pub fn modes(p: &VehicleParams, speed_mps: f64, conicity: [f64; 2]) -> Result<Vec<Mode>> {
    let mut out: Vec<Mode> = eigenvalues(p, speed_mps, conicity)?
        .into_iter()
        .filter(|s| s.im >= 0.0)
        .map(|s| {
            let mag = s.re.hypot(s.im);
            Mode {
                real_per_s: s.re,
                imag_rad_per_s: s.im,
                frequency_hz: s.im / (2.0 * std::f64::consts::PI),
                damping_ratio: if mag > 0.0 { -s.re / mag } else { 0.0 },
            }
        })
        .collect();
    out.sort_by(|a, b| b.real_per_s.total_cmp(&a.real_per_s));
    Ok(out)
}

/// Largest real part of the dynamic eigenvalues (1/s).
///
/// # Errors
/// As [`eigenvalues`].
pub fn max_real_part(p: &VehicleParams, speed_mps: f64, conicity: [f64; 2]) -> Result<f64> {
    Ok(eigenvalues(p, speed_mps, conicity)?
        .iter()
        .map(|s| s.re)
        .fold(f64::NEG_INFINITY, f64::max))
}

/// How [`critical_speed_mps`] searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalSpeedSearch {
    /// Lowest speed of the scan (m/s).
    pub min_speed_mps: f64,
    /// Highest speed of the scan (m/s); no crossing below it gives `None`.
    pub max_speed_mps: f64,
    /// Step of the scan (m/s).
    pub step_mps: f64,
    /// Width of the final bisection bracket (m/s).
    pub tolerance_mps: f64,
}

impl Default for CriticalSpeedSearch {
    /// 10 to 800 km/h in 5 km/h steps, bisected to 0.01 km/h.
    fn default() -> Self {
        CriticalSpeedSearch {
            min_speed_mps: 10.0 / 3.6,
            max_speed_mps: 800.0 / 3.6,
            step_mps: 5.0 / 3.6,
            tolerance_mps: 0.01 / 3.6,
        }
    }
}

/// The critical (hunting) speed (m/s) for equal conicity on both wheelsets:
/// the lowest speed in the search range at which the largest real part of
/// the dynamic eigenvalues becomes positive, or `None` if the vehicle is
/// stable over the whole range.
///
/// If the vehicle is already unstable at `min_speed_mps` that speed is
/// returned.
///
/// # Errors
/// [`RailError::InvalidParameter`] for an empty range or non-positive step
/// or tolerance; otherwise as [`eigenvalues`].
///
/// # Example
/// ```
/// use models_rail::vehicle::{stability, VehicleParams};
/// let p = VehicleParams::design_default()?;
/// let search = stability::CriticalSpeedSearch { tolerance_mps: 0.1, ..Default::default() };
/// let v = stability::critical_speed_mps(&p, 0.178, &search)?.expect("finite");
/// assert!(v * 3.6 > 275.0); // 10 % margin over 250 km/h
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn critical_speed_mps(
    p: &VehicleParams,
    conicity: f64,
    search: &CriticalSpeedSearch,
) -> Result<Option<f64>> {
    let s = search;
    if !(s.min_speed_mps > 0.0 && s.max_speed_mps > s.min_speed_mps && s.max_speed_mps.is_finite())
    {
        return Err(RailError::invalid(
            "search.max_speed_mps",
            format!(
                "need 0 < min < max, got [{}, {}] m/s",
                s.min_speed_mps, s.max_speed_mps
            ),
        ));
    }
    if !(s.step_mps > 0.0 && s.tolerance_mps > 0.0) {
        return Err(RailError::invalid(
            "search.step_mps",
            format!(
                "step and tolerance must be positive, got {} and {}",
                s.step_mps, s.tolerance_mps
            ),
        ));
    }
    let lam = [conicity, conicity];
    let unstable = |v: f64| -> Result<bool> { Ok(max_real_part(p, v, lam)? > 0.0) };
    let mut lo = s.min_speed_mps;
    if unstable(lo)? {
        return Ok(Some(lo));
    }
    loop {
        let hi = (lo + s.step_mps).min(s.max_speed_mps);
        if unstable(hi)? {
            let (mut a, mut b) = (lo, hi);
            while b - a > s.tolerance_mps {
                let m = 0.5 * (a + b);
                if unstable(m)? {
                    b = m;
                } else {
                    a = m;
                }
            }
            return Ok(Some(0.5 * (a + b)));
        }
        if hi >= s.max_speed_mps {
            return Ok(None);
        }
        lo = hi;
    }
}

/// One point of a critical-speed curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalSpeedPoint {
    /// Equivalent conicity (both wheelsets).
    pub conicity: f64,
    /// Critical speed (km/h), `None` if stable over the search range.
    pub critical_speed_kmh: Option<f64>,
}

/// Critical speed against conicity (the curve of `docs/vehicle.md`).
///
/// # Errors
/// As [`critical_speed_mps`].
pub fn critical_speed_curve(
    p: &VehicleParams,
    conicities: &[f64],
    search: &CriticalSpeedSearch,
) -> Result<Vec<CriticalSpeedPoint>> {
    conicities
        .iter()
        .map(|&c| {
            Ok(CriticalSpeedPoint {
                conicity: c,
                critical_speed_kmh: critical_speed_mps(p, c, search)?.map(|v| v * 3.6),
            })
        })
        .collect()
}
