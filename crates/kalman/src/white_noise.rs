//! Process-noise covariances of kinematic (integrator-chain) models driven
//! by white noise: the `Q` of a constant-velocity, constant-acceleration
//! or constant-jerk model from one variance, as FilterPy's
//! `Q_discrete_white_noise` and `Q_continuous_white_noise` give it.
//!
//! A chain of `order` states (position, velocity, …, the highest
//! derivative last) over a step `dt`:
//!
//! - [`discrete_white_noise`] (orders 2–4, FilterPy's conventions):
//!   `Q = Γ Γᵀ σ²`. Order 2 (`[x, ẋ]`) is the discrete white-noise
//!   acceleration model: an acceleration of variance σ², constant over
//!   each step, `Γ = [dt²/2, dt]`. Orders 3 and 4 are the discrete Wiener
//!   process models: the last state (acceleration, jerk) takes a random
//!   change of variance σ² each step, `Γᵢ = dt^(order−1−i) / (order−1−i)!`
//!   (Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to
//!   Tracking and Navigation*, §6.3.2–6.3.3);
//! - [`continuous_white_noise`]: white noise of spectral density `q` on the
//!   highest derivative, integrated exactly over the step,
//!   `Qᵢⱼ = q dt^(2·order−1−i−j) / ((order−1−i)! (order−1−j)! (2·order−1−i−j))`
//!   (the same book, §6.2.2).
//!
//! `axes` copies the block for independent axes along the diagonal,
//! ordered axis by axis (`[x, ẋ, y, ẏ]`: FilterPy's `order_by_dim=True`).

use faer::Mat;

use crate::{KalmanError, Result, Scalar};

fn check(order: usize, axes: usize, dt: f64, level: f64, level_name: &'static str) -> Result<()> {
    let invalid =
        |field: &'static str, message: String| Err(KalmanError::InvalidConfig { field, message });
    if order == 0 {
        return invalid("order", "must be at least 1 (the states per axis)".into());
    }
    if axes == 0 {
        return invalid("axes", "must be at least 1".into());
    }
    if !(dt.is_finite() && dt > 0.0) {
        return invalid("dt", format!("must be finite and positive, got {dt}"));
    }
    if !(level.is_finite() && level >= 0.0) {
        return invalid(
            level_name,
            format!("must be finite and non-negative, got {level}"),
        );
    }
    Ok(())
}

fn factorial(k: usize) -> f64 {
    (1..=k).map(|i| i as f64).product()
}

/// `block` (order × order) repeated on the diagonal for `axes` axes.
fn block_diagonal<T: Scalar>(
    order: usize,
    axes: usize,
    block: impl Fn(usize, usize) -> f64,
) -> Mat<T> {
    let n = order * axes;
    Mat::from_fn(n, n, |r, c| {
        if r / order == c / order {
            T::lit(block(r % order, c % order))
        } else {
            T::zero()
        }
    })
}

/// The discrete white-noise `Q` (piecewise-constant change of the highest
/// derivative over each step) of `axes` independent chains of `order`
/// states, with the variance `variance` of that change per step.
///
/// # Errors
/// [`KalmanError::InvalidConfig`] naming the field when `order` is not 2,
/// 3 or 4, `axes` is 0, `dt` is not finite and positive, or `variance` is
/// negative or not finite.
///
/// ```
/// use kalman::white_noise::discrete_white_noise;
/// // Constant velocity, dt = 0.1 s, σ² = 2: [[dt⁴/4, dt³/2], [dt³/2, dt²]] σ².
/// let q = discrete_white_noise::<f64>(2, 1, 0.1, 2.0)?;
/// assert!((q[(0, 0)] - 0.25e-4 * 2.0).abs() < 1e-15);
/// assert!((q[(0, 1)] - 0.5e-3 * 2.0).abs() < 1e-15);
/// assert!((q[(1, 1)] - 1e-2 * 2.0).abs() < 1e-15);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub fn discrete_white_noise<T: Scalar>(
    order: usize,
    axes: usize,
    dt: f64,
    variance: f64,
) -> Result<Mat<T>> {
    check(order, axes, dt, variance, "variance")?;
    if !(2..=4).contains(&order) {
        return Err(KalmanError::InvalidConfig {
            field: "order",
            message: format!(
                "the discrete white-noise models are defined for 2, 3 or 4 states per axis, got {order} \
                 (continuous_white_noise takes any order)"
            ),
        });
    }
    // Order 2: the acceleration beyond the chain, held over the step;
    // orders 3 and 4: the increment of the last state.
    let top = if order == 2 { order } else { order - 1 };
    let gamma = |i: usize| {
        let k = top - i;
        dt.powi(k as i32) / factorial(k)
    };
    Ok(block_diagonal(order, axes, |i, j| {
        gamma(i) * gamma(j) * variance
    }))
}

/// The continuous white-noise `Q` (white noise of spectral density
/// `spectral_density` on the highest derivative, integrated over the step)
/// of `axes` independent chains of `order` states.
///
/// # Errors
/// [`KalmanError::InvalidConfig`] naming the field when `order` or `axes`
/// is 0, `dt` is not finite and positive, or `spectral_density` is
/// negative or not finite.
///
/// ```
/// use kalman::white_noise::continuous_white_noise;
/// // Constant velocity: [[dt³/3, dt²/2], [dt²/2, dt]] q, here for x and y.
/// let q = continuous_white_noise::<f64>(2, 2, 0.5, 3.0)?;
/// assert_eq!((q.nrows(), q.ncols()), (4, 4));
/// assert!((q[(0, 0)] - 0.125 / 3.0 * 3.0).abs() < 1e-15);
/// assert!((q[(2, 3)] - 0.125 * 3.0).abs() < 1e-15);
/// assert_eq!(q[(0, 2)], 0.0);
/// # Ok::<(), kalman::KalmanError>(())
/// ```
pub fn continuous_white_noise<T: Scalar>(
    order: usize,
    axes: usize,
    dt: f64,
    spectral_density: f64,
) -> Result<Mat<T>> {
    check(order, axes, dt, spectral_density, "spectral_density")?;
    Ok(block_diagonal(order, axes, |i, j| {
        let (a, b) = (order - 1 - i, order - 1 - j);
        let p = a + b + 1;
        spectral_density * dt.powi(p as i32) / (factorial(a) * factorial(b) * p as f64)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FilterPy's tables (`filterpy.common.discretization`, version 1.4.5),
    /// written out term by term for order 2, 3 and 4.
    fn filterpy_discrete(order: usize, dt: f64) -> Vec<Vec<f64>> {
        let d = dt;
        match order {
            2 => vec![
                vec![0.25 * d.powi(4), 0.5 * d.powi(3)],
                vec![0.5 * d.powi(3), d * d],
            ],
            3 => vec![
                vec![0.25 * d.powi(4), 0.5 * d.powi(3), 0.5 * d * d],
                vec![0.5 * d.powi(3), d * d, d],
                vec![0.5 * d * d, d, 1.0],
            ],
            4 => vec![
                vec![
                    d.powi(6) / 36.0,
                    d.powi(5) / 12.0,
                    d.powi(4) / 6.0,
                    d.powi(3) / 6.0,
                ],
                vec![
                    d.powi(5) / 12.0,
                    d.powi(4) / 4.0,
                    d.powi(3) / 2.0,
                    d * d / 2.0,
                ],
                vec![d.powi(4) / 6.0, d.powi(3) / 2.0, d * d, d],
                vec![d.powi(3) / 6.0, d * d / 2.0, d, 1.0],
            ],
            _ => unreachable!(),
        }
    }

    fn filterpy_continuous(order: usize, dt: f64) -> Vec<Vec<f64>> {
        let d = dt;
        match order {
            2 => vec![vec![d.powi(3) / 3.0, d * d / 2.0], vec![d * d / 2.0, d]],
            3 => vec![
                vec![d.powi(5) / 20.0, d.powi(4) / 8.0, d.powi(3) / 6.0],
                vec![d.powi(4) / 8.0, d.powi(3) / 3.0, d * d / 2.0],
                vec![d.powi(3) / 6.0, d * d / 2.0, d],
            ],
            4 => vec![
                vec![
                    d.powi(7) / 252.0,
                    d.powi(6) / 72.0,
                    d.powi(5) / 30.0,
                    d.powi(4) / 24.0,
                ],
                vec![
                    d.powi(6) / 72.0,
                    d.powi(5) / 20.0,
                    d.powi(4) / 8.0,
                    d.powi(3) / 6.0,
                ],
                vec![
                    d.powi(5) / 30.0,
                    d.powi(4) / 8.0,
                    d.powi(3) / 3.0,
                    d * d / 2.0,
                ],
                vec![d.powi(4) / 24.0, d.powi(3) / 6.0, d * d / 2.0, d],
            ],
            _ => unreachable!(),
        }
    }

    #[test]
    fn equals_filterpy_for_orders_two_to_four() {
        for order in 2..=4 {
            for dt in [0.001, 0.1, 1.0, 3.0] {
                let qd = discrete_white_noise::<f64>(order, 1, dt, 1.7).unwrap();
                let qc = continuous_white_noise::<f64>(order, 1, dt, 0.3).unwrap();
                let (fd, fc) = (filterpy_discrete(order, dt), filterpy_continuous(order, dt));
                for i in 0..order {
                    for j in 0..order {
                        let (a, b) = (qd[(i, j)], 1.7 * fd[i][j]);
                        assert!(
                            (a - b).abs() <= 1e-14 * b.abs(),
                            "discrete {order} {dt} ({i},{j}): {a} vs {b}"
                        );
                        let (a, b) = (qc[(i, j)], 0.3 * fc[i][j]);
                        assert!(
                            (a - b).abs() <= 1e-14 * b.abs(),
                            "continuous {order} {dt} ({i},{j}): {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_continuous_q_is_the_integral_of_the_propagated_noise() {
        // Q = ∫₀^dt e^{Aτ} L q Lᵀ e^{Aᵀτ} dτ for the integrator chain
        // (A the shift, L the last unit vector): e^{Aτ}L has entries
        // τ^(n−1−i)/(n−1−i)!, so the integrand is a polynomial of degree
        // 2(n−1) = 8, which 5-point Gauss–Legendre integrates exactly.
        let (order, dt, q) = (5, 0.7, 2.5);
        let exact = continuous_white_noise::<f64>(order, 1, dt, q).unwrap();
        let g = |tau: f64, i: usize| {
            let k = order - 1 - i;
            tau.powi(k as i32) / factorial(k)
        };
        let nodes = [
            (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
            (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (0.0, 0.568_888_888_888_888_9),
            (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (0.906_179_845_938_664, 0.236_926_885_056_189_1),
        ];
        for i in 0..order {
            for j in 0..order {
                let quad: f64 = nodes
                    .iter()
                    .map(|&(z, w)| {
                        let t = 0.5 * dt * (z + 1.0);
                        0.5 * dt * w * q * g(t, i) * g(t, j)
                    })
                    .sum();
                assert!(
                    (exact[(i, j)] - quad).abs() <= 1e-13 * quad.abs(),
                    "({i},{j}): {} vs {quad}",
                    exact[(i, j)]
                );
            }
        }
    }

    #[test]
    fn axes_are_independent_blocks_ordered_axis_by_axis() {
        let one = discrete_white_noise::<f64>(3, 1, 0.2, 1.0).unwrap();
        let two = discrete_white_noise::<f64>(3, 2, 0.2, 1.0).unwrap();
        for r in 0..6 {
            for c in 0..6 {
                let expected = if r / 3 == c / 3 {
                    one[(r % 3, c % 3)]
                } else {
                    0.0
                };
                assert_eq!(two[(r, c)], expected, "({r},{c})");
            }
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        let field = |e: KalmanError| match e {
            KalmanError::InvalidConfig { field, .. } => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            field(discrete_white_noise::<f64>(0, 1, 0.1, 1.0).unwrap_err()),
            "order"
        );
        assert_eq!(
            field(discrete_white_noise::<f64>(2, 0, 0.1, 1.0).unwrap_err()),
            "axes"
        );
        assert_eq!(
            field(discrete_white_noise::<f64>(2, 1, 0.0, 1.0).unwrap_err()),
            "dt"
        );
        assert_eq!(
            field(discrete_white_noise::<f64>(2, 1, 0.1, -1.0).unwrap_err()),
            "variance"
        );
        assert_eq!(
            field(continuous_white_noise::<f64>(2, 1, 0.1, f64::NAN).unwrap_err()),
            "spectral_density"
        );
    }
}
