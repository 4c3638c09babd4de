//! One user model, no Jacobians written, run by the EKF (through
//! finite-difference Jacobians) and by the UKF with the same code
//! (`docs/tutorial.md`, "No Jacobians at all: the UKF"). `cargo test`
//! runs this example's test, so the tutorial's code cannot rot.
//!
//!     cargo run --release -p kalman --example ekf_and_ukf

use kalman::{
    Dims, Ekf, EkfConfig, Measurement, NumericJacobians, Process, Result, SigmaPoints, Ukf, diag,
};

/// A pendulum of length 1 m, `x = [angle (rad), rate (rad/s)]`, one
/// explicit-Euler step per `dt`; a camera reads the bob's horizontal
/// position `sin(angle)` (m).
struct Pendulum;

impl Process<f64> for Pendulum {
    fn dims(&self) -> Dims {
        Dims::states(2)
    }
    fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, out: &mut [f64]) -> Result<()> {
        out[0] = x[0] + dt * x[1];
        out[1] = x[1] - dt * 9.81 * x[0].sin();
        Ok(())
    }
}

impl Measurement<f64> for Pendulum {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = x[0].sin();
        Ok(())
    }
}

/// The true states and the camera's readings.
type Run = (Vec<[f64; 2]>, Vec<[f64; 1]>);

/// The truth from 1 rad at rest, and its readings with a ±1 cm
/// deterministic "noise" (so the example needs no random numbers).
fn truth_and_readings(dt: f64, steps: usize) -> Result<Run> {
    let (mut x, mut truth, mut ys) = ([1.0, 0.0], Vec::new(), Vec::new());
    for k in 0..steps {
        let mut next = [0.0; 2];
        Pendulum.predict(&x, &[], &[], dt, &mut next)?;
        x = next;
        truth.push(x);
        ys.push([x[0].sin() + 0.01 * (37.0 * k as f64).sin()]);
    }
    Ok((truth, ys))
}

/// Runs both filters; returns their final angle errors (rad).
fn run() -> Result<(f64, f64)> {
    let (dt, steps) = (0.01, 500);
    let (truth, ys) = truth_and_readings(dt, steps)?;
    // One configuration for both: a start 0.2 rad off.
    let config = EkfConfig::new(
        vec![0.8, 0.0],
        diag(&[0.1, 0.1]),
        diag(&[1e-6, 1e-4]),
        diag(&[1e-4]),
    );
    let mut ekf = Ekf::new(NumericJacobians::new(Pendulum), config.clone())?;
    let mut ukf = Ukf::new(Pendulum, config, SigmaPoints::new(2, 1.0, 2.0, 1.0)?)?;
    for y in &ys {
        ekf.step(&[], dt, y)?;
        ukf.step(&[], dt, y)?;
    }
    let last = truth[steps - 1][0];
    Ok(((ekf.state()[0] - last).abs(), (ukf.state()[0] - last).abs()))
}

fn main() -> Result<()> {
    let (ekf_err, ukf_err) = run()?;
    println!("final angle error: EKF {ekf_err:.2e} rad, UKF {ukf_err:.2e} rad");
    Ok(())
}

#[test]
fn both_filters_track_the_pendulum() {
    let (ekf_err, ukf_err) = run().unwrap();
    assert!(
        ekf_err < 0.01 && ukf_err < 0.01,
        "EKF {ekf_err}, UKF {ukf_err}"
    );
}
