//! States only: a constant-velocity target tracked from noisy positions,
//! the first model of every Kalman filter course (docs/tutorial.md, §0).
//!
//! The model has no parameters and no inputs; its Q comes from
//! [`kalman::white_noise`], its Jacobians are checked against finite
//! differences, and one function runs it on both backends: the general
//! `Ekf` (faer, sizes at run time) and the fixed-size `SmallEkf` (stack
//! arrays and SIMD kernels; the one to use for a few dozen states or
//! fewer). The two agree to rounding.
//!
//! Run with `cargo run --release -p kalman --example constant_velocity`.

use kalman::backend::{Backend, Dynamic, Fixed};
use kalman::faer::{Mat, MatMut};
use kalman::white_noise::discrete_white_noise;
use kalman::{
    Dims, EkfConfig, ExtendedKalmanFilter, Measurement, MeasurementJacobian, Process,
    ProcessJacobian, Result, Tolerance, check_state_model_jacobians,
};

/// x = [position (m), velocity (m/s)]; the position is measured.
struct ConstantVelocity;

impl Process<f64> for ConstantVelocity {
    fn dims(&self) -> Dims {
        Dims::states(2)
    }
    fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, out: &mut [f64]) -> Result<()> {
        out[0] = x[0] + dt * x[1];
        out[1] = x[1];
        Ok(())
    }
}

impl ProcessJacobian<f64> for ConstantVelocity {
    fn df_dx(
        &self,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        dt: f64,
        mut f: MatMut<'_, f64>,
    ) -> Result<()> {
        f[(0, 0)] = 1.0;
        f[(0, 1)] = dt;
        f[(1, 1)] = 1.0;
        Ok(())
    }
}

impl Measurement<f64> for ConstantVelocity {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = x[0];
        Ok(())
    }
}

impl MeasurementJacobian<f64> for ConstantVelocity {
    fn dh_dx(&self, _: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
        h[(0, 0)] = 1.0;
        Ok(())
    }
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let dt = 0.1;
    let report = check_state_model_jacobians(
        &ConstantVelocity,
        &[1.0, 2.0],
        &[],
        dt,
        Tolerance::default(),
    )?;
    assert!(report.passed(), "{report}");

    // Q: white acceleration of 0.1 m²/s⁴ per step (FilterPy's
    // Q_discrete_white_noise(dim=2, dt, var)); R: 0.5 m standard deviation.
    let q = discrete_white_noise::<f64>(2, 1, dt, 0.1)?;
    let r = Mat::from_fn(1, 1, |_, _| 0.25);
    let p0 = Mat::from_fn(2, 2, |i, j| if i == j { 100.0 } else { 0.0 });
    let config = EkfConfig::new(vec![0.0, 0.0], p0, q, r);
    // The same code on both backends: faer matrices sized at run time
    // (`Ekf`), stack arrays and SIMD kernels sized at compile time
    // (`SmallEkf`).
    let general = track::<Dynamic>(config.clone(), dt)?;
    let small = track::<Fixed<2, 1>>(config, dt)?;
    let worst = general
        .0
        .iter()
        .zip(&small.0)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(a, b)| (a - b).abs()))
        .fold(0.0_f64, f64::max);
    let (x, sd) = (small.0[small.0.len() - 1], small.1);
    println!(
        "after 20 s: position {:.3} m ± {:.3}, velocity {:.3} m/s ± {:.3} (true 70, 3)",
        x[0], sd[0], x[1], sd[1]
    );
    println!("Ekf and SmallEkf differ by at most {worst:.1e}");
    assert!((x[1] - 3.0).abs() < 3.0 * sd[1] + 0.05);
    assert!(worst < 1e-9);
    Ok(())
}

/// Tracks a target at 3 m/s from 10 m for 20 s with the EKF on backend
/// `B`: the estimates of every step and the final standard deviations.
/// The positions carry a deterministic pseudo-random error of up to
/// ±0.5 m (no random-number crate needed).
type Track = (Vec<[f64; 2]>, [f64; 2]);
fn track<B: Backend<f64>>(config: EkfConfig<f64>, dt: f64) -> Result<Track> {
    let mut ekf = ExtendedKalmanFilter::<f64, _, B>::new(ConstantVelocity, config)?;
    let mut estimates = Vec::new();
    for k in 1..=200 {
        let t = k as f64 * dt;
        let noise = 0.5 * ((k as f64 * 12.9898).sin() * 43_758.545_3).fract();
        ekf.step(&[], dt, &[10.0 + 3.0 * t + noise])?;
        estimates.push([ekf.state()[0], ekf.state()[1]]);
    }
    let p = ekf.covariance();
    Ok((estimates, [p[(0, 0)].sqrt(), p[(1, 1)].sqrt()]))
}
