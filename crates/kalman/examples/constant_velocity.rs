//! States only: a constant-velocity target tracked from noisy positions,
//! the first model of every Kalman filter course (docs/tutorial.md, §0).
//!
//! The model has no parameters and no inputs; its Q comes from
//! [`kalman::white_noise`], its Jacobians are checked against finite
//! differences, and the same model runs in the general [`Ekf`] and the
//! fixed-size [`SmallEkf`] (stack arrays and SIMD kernels; the one to use
//! for a few dozen states or fewer). The two agree to rounding.
//!
//! Run with `cargo run --release -p kalman --example constant_velocity`.

use kalman::faer::{Mat, MatMut};
use kalman::small::SmallEkf;
use kalman::white_noise::discrete_white_noise;
use kalman::{
    Dims, Ekf, EkfConfig, Measurement, MeasurementJacobian, Process, ProcessJacobian, Result,
    Tolerance, check_state_model_jacobians,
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
    let mut general = Ekf::new(ConstantVelocity, config.clone())?;
    let mut small: SmallEkf<f64, ConstantVelocity, 2, 1> = SmallEkf::new(ConstantVelocity, config)?;

    // A target at 3 m/s from 10 m, positions with a deterministic
    // pseudo-random error of up to ±0.5 m (no random-number crate needed).
    let mut worst = 0.0_f64;
    for k in 1..=200 {
        let t = k as f64 * dt;
        let noise = 0.5 * ((k as f64 * 12.9898).sin() * 43_758.545_3).fract();
        let z = [10.0 + 3.0 * t + noise];
        general.step(&[], dt, &z)?;
        small.step(&[], dt, &z)?;
        for (a, b) in general.state().iter().zip(small.state()) {
            worst = worst.max((a - b).abs());
        }
    }
    let x = small.state();
    let p = small.covariance();
    println!(
        "after 20 s: position {:.3} m ± {:.3}, velocity {:.3} m/s ± {:.3} (true 70, 3)",
        x[0],
        p[(0, 0)].sqrt(),
        x[1],
        p[(1, 1)].sqrt()
    );
    println!("Ekf and SmallEkf differ by at most {worst:.1e}");
    assert!((x[1] - 3.0).abs() < 3.0 * p[(1, 1)].sqrt() + 0.05);
    assert!(worst < 1e-9);
    Ok(())
}
