//! The EN 15302 kinematic method: the wavelength of the wheelset's free
//! (Klingel) oscillation found by integrating the nonlinear equation of
//! motion, compared with Klingel's formula.
//!
//! A wheelset rolling without slip obeys (x the distance travelled)
//!
//! ```text
//! y'' + Δr(y) / (2 e0 r0) = 0
//! ```
//!
//! with e0 the half distance between the contact points and r0 the nominal
//! rolling radius. Its first integral is `(e0 r0) y'² + V(y) = E` with the
//! "potential" V(y) = ∫_{y0}^{y} Δr dy, y0 the equilibrium (Δr(y0) = 0). The
//! oscillation between the turning points y_min < y0 < y_max (V = E at both)
//! has the wavelength
//!
//! ```text
//! L = 2 √(e0 r0) J,   J = ∫_{y_min}^{y_max} dy / √(E − V(y)),
//! ```
//!
//! and Klingel's formula for a cone, L = 2π √(e0 r0 / tanγ), turns it into
//! the equivalent conicity `tanγe = π² / J²`, independent of e0 and r0. The
//! amplitude is half the peak-to-peak motion, ŷ = (y_max − y_min)/2, the
//! definition of EN 15302, also for an asymmetric Δr whose oscillation is not
//! centred on y0.
//!
//! Numerics. Δr is linear between table points, so V is piecewise quadratic
//! and the turning points follow from quadratics. The integral is taken in
//! the variable θ of y = c − ŷ cos θ (c the midpoint of the turning points),
//! which removes the inverse-square-root singularities at both turning
//! points; between table points the integrand is then smooth and a 5-point
//! Gauss–Legendre rule per piece integrates it to rounding error for fine
//! tables. E − V is accumulated inwards from each turning point, so it is
//! never formed as a difference of nearly equal numbers.

use super::delta_r::{DeltaRFunction, Equilibrium};
use crate::error::{RailError, Result};
use crate::scalar_search::brent_root;

/// Gauss–Legendre nodes and weights on [−1, 1], 5 points.
const GL5: [(f64, f64); 5] = [
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (-0.538_469_310_105_683, 0.478_628_670_499_366_5),
    (0.0, 0.568_888_888_888_888_9),
    (0.538_469_310_105_683, 0.478_628_670_499_366_5),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// One kinematic oscillation of the wheelset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicOscillation {
    /// Amplitude ŷ = (y_max − y_min)/2, mm.
    pub amplitude_mm: f64,
    /// Left turning point, mm.
    pub y_min_mm: f64,
    /// Right turning point, mm.
    pub y_max_mm: f64,
    /// Equilibrium of Δr, mm.
    pub equilibrium_mm: f64,
    /// The dimensionless wavelength integral J (L = 2 √(e0 r0) J).
    pub wavelength_integral: f64,
    /// Equivalent conicity π² / J².
    pub tan_gamma_e: f64,
}

impl KinematicOscillation {
    /// Wavelength L = 2 √(e0 r0) J, m, for half contact spacing `e0_m` and
    /// nominal rolling radius `r0_m` (m).
    pub fn wavelength_m(&self, e0_m: f64, r0_m: f64) -> f64 {
        2.0 * (e0_m * r0_m).sqrt() * self.wavelength_integral
    }
}

/// A turning point of the oscillation: (y in mm, its table segment).
type TurningPoint = (f64, usize);

/// The potential V(y) of a Δr table, prepared for many amplitudes.
#[derive(Clone, Debug)]
pub(crate) struct KinematicSolver<'a> {
    dr: &'a DeltaRFunction,
    /// None for a neutral (Δr ≡ 0) table.
    y0: Option<f64>,
    /// Segment containing y0.
    i0: usize,
    /// V at the table points, relative to y0.
    v: Vec<f64>,
    /// Running maximum of V over [y0, y_{i+1}] for segments i ≥ i0.
    max_right: Vec<f64>,
    /// Running maximum of V over [y_i, y0] for segments i ≤ i0 (indexed by i).
    max_left: Vec<f64>,
}

impl<'a> KinematicSolver<'a> {
    pub(crate) fn new(dr: &'a DeltaRFunction) -> Result<KinematicSolver<'a>> {
        let y = dr.y_mm();
        let d = dr.delta_r_mm();
        let n = y.len();
        let y0 = match dr.equilibrium_mm()? {
            Equilibrium::Neutral => {
                return Ok(KinematicSolver {
                    dr,
                    y0: None,
                    i0: 0,
                    v: vec![0.0; n],
                    max_right: Vec::new(),
                    max_left: Vec::new(),
                });
            }
            Equilibrium::At(y0) => y0,
        };
        let i0 = dr.segment(y0);
        let mut v = vec![0.0; n];
        // Δr(y0) = 0, so the partial integrals from y0 to the nodes of its
        // segment are triangles.
        v[i0 + 1] = 0.5 * (y[i0 + 1] - y0) * d[i0 + 1];
        v[i0] = 0.5 * (y0 - y[i0]) * (-d[i0]);
        for k in i0 + 1..n - 1 {
            v[k + 1] = v[k] + 0.5 * (y[k + 1] - y[k]) * (d[k] + d[k + 1]);
        }
        for k in (0..i0).rev() {
            v[k] = v[k + 1] - 0.5 * (y[k + 1] - y[k]) * (d[k] + d[k + 1]);
        }
        // Largest V on a segment: at an end, or inside where Δr falls through 0.
        let segment_max = |k: usize, from: f64, to: f64| {
            let beta = (d[k + 1] - d[k]) / (y[k + 1] - y[k]);
            let value = |x: f64| {
                let t = x - y[k];
                v[k] + d[k] * t + 0.5 * beta * t * t
            };
            let mut m = value(from).max(value(to));
            if beta < 0.0 {
                let x = y[k] - d[k] / beta;
                if x > from && x < to {
                    m = m.max(value(x));
                }
            }
            m
        };
        let mut max_right = vec![f64::NEG_INFINITY; n - 1];
        let mut running = f64::NEG_INFINITY;
        for k in i0..n - 1 {
            running = running.max(segment_max(k, y[k].max(y0), y[k + 1]));
            max_right[k] = running;
        }
        let mut max_left = vec![f64::NEG_INFINITY; n - 1];
        running = f64::NEG_INFINITY;
        for k in (0..=i0).rev() {
            running = running.max(segment_max(k, y[k], y[k + 1].min(y0)));
            max_left[k] = running;
        }
        Ok(KinematicSolver {
            dr,
            y0: Some(y0),
            i0,
            v,
            max_right,
            max_left,
        })
    }

    fn slope(&self, k: usize) -> f64 {
        let (y, d) = (self.dr.y_mm(), self.dr.delta_r_mm());
        (d[k + 1] - d[k]) / (y[k + 1] - y[k])
    }

    /// First y ≥ y0 with V(y) = e, and its segment; `None` beyond the table.
    fn turning_right(&self, e: f64, y0: f64) -> Option<(f64, usize)> {
        let (y, d) = (self.dr.y_mm(), self.dr.delta_r_mm());
        let n = y.len();
        let k = self.i0 + self.max_right[self.i0..].partition_point(|&m| m < e);
        if k >= n - 1 {
            return None;
        }
        let from = y[k].max(y0);
        let beta = self.slope(k);
        // V(y_k + t) − e = ½β t² + d_k t + (v_k − e); smallest root t ≥ from − y_k.
        let t = smallest_root(
            0.5 * beta,
            d[k],
            self.v[k] - e,
            from - y[k],
            y[k + 1] - y[k],
        );
        Some((y[k] + t, k))
    }

    /// First y ≤ y0 (going left) with V(y) = e, and its segment.
    fn turning_left(&self, e: f64, y0: f64) -> Option<(f64, usize)> {
        let (y, d) = (self.dr.y_mm(), self.dr.delta_r_mm());
        // max_left is non-increasing in k up to i0: the largest k with
        // max_left[k] ≥ e is one less than the count of such k.
        let k = self.max_left[..=self.i0]
            .partition_point(|&m| m >= e)
            .checked_sub(1)?;
        let to = y[k + 1].min(y0);
        let beta = self.slope(k);
        // Going left from y_{k+1}: V(y_{k+1} − s) = v_{k+1} − d_{k+1} s + ½β s².
        let s = smallest_root(
            0.5 * beta,
            -d[k + 1],
            self.v[k + 1] - e,
            y[k + 1] - to,
            y[k + 1] - y[k],
        );
        Some((y[k + 1] - s, k))
    }

    /// Half the peak-to-peak motion at energy `e`, with the turning points.
    fn amplitude(&self, e: f64, y0: f64) -> Option<(f64, TurningPoint, TurningPoint)> {
        let right = self.turning_right(e, y0)?;
        let left = self.turning_left(e, y0)?;
        Some((0.5 * (right.0 - left.0), left, right))
    }

    /// The oscillation of amplitude `amplitude_mm`.
    pub(crate) fn solve(&self, amplitude_mm: f64) -> Result<KinematicOscillation> {
        if !(amplitude_mm.is_finite() && amplitude_mm > 0.0) {
            return Err(RailError::invalid(
                "amplitude_mm",
                format!("must be positive, got {amplitude_mm}"),
            ));
        }
        let Some(y0) = self.y0 else {
            // Δr ≡ 0: no restoring effect, infinite wavelength.
            return Ok(KinematicOscillation {
                amplitude_mm,
                y_min_mm: -amplitude_mm,
                y_max_mm: amplitude_mm,
                equilibrium_mm: 0.0,
                wavelength_integral: f64::INFINITY,
                tan_gamma_e: 0.0,
            });
        };
        let e_max = self.max_right[self.max_right.len() - 1].min(self.max_left[0]);
        let (lo, hi) = self.dr.range_mm();
        let out_of_range = || {
            RailError::invalid(
                "amplitude_mm",
                format!(
                    "amplitude {amplitude_mm} mm about the equilibrium {y0:.3} mm does not fit in \
                     the Δr table [{lo}, {hi}] mm ({})",
                    self.dr.source()
                ),
            )
        };
        let a_max = self.amplitude(e_max, y0).ok_or_else(out_of_range)?.0;
        if a_max < amplitude_mm {
            return Err(out_of_range());
        }
        let target = |e: f64| {
            self.amplitude(e, y0)
                .map_or(f64::NAN, |(a, _, _)| a - amplitude_mm)
        };
        let f_lo = target(0.0);
        let f_hi = a_max - amplitude_mm;
        let e = brent_root(target, 0.0, e_max, f_lo, f_hi, 1e-15 * e_max.max(1e-300)).ok_or_else(
            || RailError::Numerical {
                context: "kinematic conicity".into(),
                message: format!("no oscillation energy found for amplitude {amplitude_mm} mm"),
            },
        )?;
        let (a, left, right) = self.amplitude(e, y0).ok_or_else(out_of_range)?;
        if e <= 0.0 || (a - amplitude_mm).abs() > 1e-6 * amplitude_mm.max(1.0) {
            // The amplitude lies in a dead zone of Δr (a flat V): the wheelset
            // drifts freely across it; the wavelength is unbounded.
            return Ok(KinematicOscillation {
                amplitude_mm,
                y_min_mm: left.0,
                y_max_mm: right.0,
                equilibrium_mm: y0,
                wavelength_integral: f64::INFINITY,
                tan_gamma_e: 0.0,
            });
        }
        let j = self.wavelength_integral(left, right);
        Ok(KinematicOscillation {
            amplitude_mm: a,
            y_min_mm: left.0,
            y_max_mm: right.0,
            equilibrium_mm: y0,
            wavelength_integral: j,
            tan_gamma_e: std::f64::consts::PI.powi(2) / (j * j),
        })
    }

    /// J = ∫ dy / √(E − V) between the turning points.
    fn wavelength_integral(&self, (y_l, k_l): (f64, usize), (y_r, k_r): (f64, usize)) -> f64 {
        let (y, d) = (self.dr.y_mm(), self.dr.delta_r_mm());
        let c = 0.5 * (y_l + y_r);
        let a = 0.5 * (y_r - y_l);
        let k_c = self.dr.segment(c).clamp(k_l, k_r);
        // E − V at the nodes, accumulated inwards from the turning points.
        // Left branch: D(y) = −∫_{y_l}^{y} Δr.
        let mut total = 0.0;
        // `gap(y, s_l, s_r)` is E − V at y, where s_l = y − y_l and
        // s_r = y_r − y are passed exactly (2a sin²(θ/2), 2a cos²(θ/2)) so
        // that the end pieces never see rounding push y past a turning point.
        let mut integrate = |from: f64, to: f64, gap: &dyn Fn(f64, f64, f64) -> f64| {
            // The turning points map to θ = 0 and π exactly (acos is
            // ill-conditioned at ±1).
            let theta = |yy: f64| {
                if yy <= y_l {
                    0.0
                } else if yy >= y_r {
                    std::f64::consts::PI
                } else {
                    ((c - yy) / a).clamp(-1.0, 1.0).acos()
                }
            };
            let (th_a, th_b) = (theta(from), theta(to));
            let (mid, half) = (0.5 * (th_a + th_b), 0.5 * (th_b - th_a));
            for &(x, w) in &GL5 {
                let th = mid + half * x;
                // Half-angle forms: s_l = y − y_l = 2a sin²(θ/2),
                // s_r = y_r − y = 2a cos²(θ/2), sin θ = 2 sin(θ/2) cos(θ/2).
                let (sh, ch) = (0.5 * th).sin_cos();
                let (s_l, s_r) = (2.0 * a * sh * sh, 2.0 * a * ch * ch);
                let yy = y_l + s_l;
                let g = gap(yy, s_l, s_r);
                if g > 0.0 {
                    total += w * half * a * 2.0 * sh * ch / g.sqrt();
                }
            }
        };
        // Left half: from y_l to c; E − V accumulated from y_l.
        {
            let beta = self.slope(k_l);
            let t_l = y_l - y[k_l];
            let end = y[k_l + 1].min(c);
            // V(y_l) − V(y) = −∫_{y_l}^{y} Δr = −s (Δr(y_l) + β s / 2).
            let dr_l = d[k_l] + beta * t_l;
            let gap_end = |_: f64, s: f64, _: f64| -s * (dr_l + 0.5 * beta * s);
            integrate(y_l, end, &gap_end);
            let mut d_node = gap_end(0.0, y[k_l + 1] - y_l, 0.0);
            for k in k_l + 1..=k_c {
                if y[k] >= c {
                    break;
                }
                let beta = self.slope(k);
                let (yk, dk, dn) = (y[k], d[k], d_node);
                let to = y[k + 1].min(c);
                let gap = move |yy: f64, _: f64, _: f64| {
                    let t = yy - yk;
                    dn - t * (dk + 0.5 * beta * t)
                };
                integrate(yk, to, &gap);
                d_node = gap(y[k + 1], 0.0, 0.0);
            }
        }
        // Right half: from c to y_r; E − V accumulated from y_r.
        {
            let beta = self.slope(k_r);
            let t_r = y_r - y[k_r];
            let start = y[k_r].max(c);
            // V(y_r) − V(y) = ∫_{y}^{y_r} Δr = s (Δr(y_r) − β s / 2).
            let dr_r = d[k_r] + beta * t_r;
            let gap_end = |_: f64, _: f64, s: f64| s * (dr_r - 0.5 * beta * s);
            integrate(start, y_r, &gap_end);
            let mut d_node = gap_end(0.0, 0.0, y_r - y[k_r]);
            for k in (k_c..k_r).rev() {
                if y[k + 1] <= c {
                    break;
                }
                let beta = self.slope(k);
                let (yk1, dk1, dn) = (y[k + 1], d[k + 1], d_node);
                let from = y[k].max(c);
                let gap = move |yy: f64, _: f64, _: f64| {
                    let s = yk1 - yy;
                    dn + s * (dk1 - 0.5 * beta * s)
                };
                integrate(from, yk1, &gap);
                d_node = gap(y[k], 0.0, 0.0);
            }
        }
        total
    }
}

/// Smallest root t of a t² + b t + c = 0 in [t_lo, t_hi] (clamped), for a
/// quadratic known to reach zero there.
fn smallest_root(a: f64, b: f64, c: f64, t_lo: f64, t_hi: f64) -> f64 {
    let mut roots = [f64::NAN; 2];
    if a.abs() <= 1e-14 * b.abs().max(1e-300) {
        roots[0] = -c / b;
    } else {
        let disc = (b * b - 4.0 * a * c).max(0.0);
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        if q != 0.0 {
            roots = [q / a, c / q];
        } else {
            roots = [0.0, 0.0];
        }
    }
    let tol = 1e-9 * (t_hi - t_lo).abs().max(1e-12);
    let mut best = f64::NAN;
    for r in roots {
        if r.is_finite() && r >= t_lo - tol && r <= t_hi + tol && (best.is_nan() || r < best) {
            best = r;
        }
    }
    if best.is_nan() {
        // Rounding put the root just outside: take the nearer end.
        if c.abs() <= (a * t_hi * t_hi + b * t_hi + c).abs() {
            t_lo
        } else {
            t_hi
        }
    } else {
        best.clamp(t_lo, t_hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(f: impl Fn(f64) -> f64, lo: f64, hi: f64, step: f64) -> DeltaRFunction {
        let n = ((hi - lo) / step).round() as usize;
        let y: Vec<f64> = (0..=n).map(|i| lo + i as f64 * step).collect();
        let d = y.iter().map(|&v| f(v)).collect();
        DeltaRFunction::new(y, d).unwrap()
    }

    #[test]
    fn cone_gives_its_slope_at_every_amplitude() {
        // Δr = 2γ y: harmonic oscillator, tanγe = γ exactly.
        for (gamma, step) in [(0.05, 0.1), (0.2, 0.37), (0.025, 5.0)] {
            let dr = table(|y| 2.0 * gamma * y, -15.0, 15.0, step);
            let solver = KinematicSolver::new(&dr).unwrap();
            for a in [0.3, 1.0, 2.95, 7.5, 14.0] {
                let osc = solver.solve(a).unwrap();
                assert!(
                    (osc.tan_gamma_e - gamma).abs() < 1e-12,
                    "γ={gamma} a={a}: {osc:?}"
                );
                assert!((osc.amplitude_mm - a).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn shifted_cone_oscillates_about_its_equilibrium() {
        // Unequal radii: Δr = 2γ y + 1 mm; centre at −1/(2γ).
        let gamma = 0.15;
        let dr = table(|y| 2.0 * gamma * y + 1.0, -15.0, 15.0, 0.1);
        let osc = KinematicSolver::new(&dr).unwrap().solve(4.0).unwrap();
        assert!((osc.equilibrium_mm + 1.0 / (2.0 * gamma)).abs() < 1e-12);
        assert!((osc.y_min_mm + osc.y_max_mm - 2.0 * osc.equilibrium_mm).abs() < 1e-9);
        assert!((osc.tan_gamma_e - gamma).abs() < 1e-12);
    }

    #[test]
    fn cubic_delta_r_matches_the_exact_period() {
        // Δr = 2 k y³ (pure cubic): V = k y⁴ / 2, a quartic well. Exact
        // J = ∫_{−a}^{a} dy / √(k (a⁴ − y⁴)/2) = √(2/k) · 2 K(1/√2)... written
        // as J = (2/a) √(2/k) ∫₀¹ dx / √(1 − x⁴) with ∫₀¹ (1 − x⁴)^{−1/2} dx
        // = Γ(1/4)² / (4 √(2π)) = 1.311028777146060.
        let k = 0.01;
        let dr = table(|y| 2.0 * k * y * y * y, -8.5, 8.5, 0.002);
        let solver = KinematicSolver::new(&dr).unwrap();
        for a in [2.0, 5.0, 8.0] {
            let j_exact = 2.0 / a * (2.0_f64 / k).sqrt() * 1.311_028_777_146_06;
            let exact = std::f64::consts::PI.powi(2) / (j_exact * j_exact);
            let osc = solver.solve(a).unwrap();
            // The table is Δr interpolated linearly at 0.01 mm: O(h²) error.
            assert!(
                (osc.tan_gamma_e / exact - 1.0).abs() < 1e-5,
                "a={a}: {} vs {exact}",
                osc.tan_gamma_e
            );
        }
    }

    #[test]
    fn amplitude_beyond_table_is_an_error() {
        let dr = table(|y| 0.4 * y, -5.0, 5.0, 0.1);
        let solver = KinematicSolver::new(&dr).unwrap();
        assert!(solver.solve(4.99).is_ok());
        let err = solver.solve(5.5).unwrap_err();
        assert!(err.to_string().contains("does not fit"), "{err}");
    }
}
