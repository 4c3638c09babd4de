//! Dumps one run of the rail dual EKF for `benches/filterpy_compare.py`:
//! the model (A at λ = 0, where λ enters, the creep-moment gain, H), the
//! filter configuration, the simulated sensor data, our estimates at every
//! step and our per-step time.
//!
//! The filter is the estimator's 16-state, 2-parameter, 4-sensor dual EKF
//! (exact track geometry, RK4, constant conicity, Joseph form, bounds) on
//! the fast path, the step the estimator runs. Usage:
//!
//! ```text
//! cargo run --release -p models-rail --example filterpy_dump -- OUT.json [static|recurrent]
//! ```
//!
//! It also runs the general faer filter on the generic RK4 wrapper and
//! prints how far the two paths' estimates are apart over the run.

use std::error::Error;
use std::hint::black_box;
use std::time::Instant;

use kalman::discretize::{ContinuousJacobian, ContinuousParamJacobian};
use kalman::faer::Mat;
use kalman::small::SmallDualEkf;
use kalman::{Bounds, DualEkf, DualEkfConfig, ParamJacobianMode, diag};
use models_rail::estimator::fast_model::FastConicityModel;
use models_rail::estimator::{
    AlignmentModel, ConicityModel, DiscreteModel, Discretisation, RailParameterProcess,
};
use models_rail::simulator::{Scenario, Simulator};
use serde_json::json;

const N: usize = 16;

fn matrix(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .ok_or("usage: filterpy_dump OUT.json [static|recurrent]")?;
    let mode = match args.next().as_deref() {
        None | Some("static") => ParamJacobianMode::Static,
        Some("recurrent") => ParamJacobianMode::Recurrent,
        Some(other) => return Err(format!("unknown mode `{other}`").into()),
    };

    let mut scenario = Scenario::paper("tangent-1in40")?;
    scenario.duration_s = 3.0;
    let data: Vec<([f64; 4], [f64; 2])> = Simulator::new(&scenario)?
        .skip(1)
        .map(|s| s.map(|s| (s.measurement.to_array(), s.truth.alignment_m)))
        .collect::<Result<_, _>>()?;
    let dt = 1e-3;
    let model = ConicityModel::new(&scenario.vehicle, scenario.speed_mps, AlignmentModel::Input)?;

    // The model as the Python side needs it: A(λ) = A0 + Σ coef λ_p at
    // (row, col), ẋ = A(λ) x + g λ_i u_i e_dψwi, y = H x.
    let zero = [0.0; N];
    let mut a0 = Mat::<f64>::zeros(N, N);
    model.dfc_dx(&zero, &[0.0, 0.0], &[0.0; 2], a0.as_mut())?;
    let mut lambda_entries = Vec::new();
    for p in 0..2 {
        let mut th = [0.0; 2];
        th[p] = 1.0;
        let mut ap = Mat::<f64>::zeros(N, N);
        model.dfc_dx(&zero, &th, &[0.0; 2], ap.as_mut())?;
        for j in 0..N {
            for i in 0..N {
                if ap[(i, j)] != a0[(i, j)] {
                    lambda_entries.push(json!([i, j, p, ap[(i, j)] - a0[(i, j)]]));
                }
            }
        }
    }
    let mut xg = [0.0; N];
    xg[1] = 1.0;
    let mut b = Mat::<f64>::zeros(N, 2);
    model.dfc_dtheta(&xg, &[0.0, 0.0], &[0.0; 2], b.as_mut())?;
    let gain = -b[(2, 0)];

    // The filter: P0 = 1e-4 I (not the paper's 10 I, whose first steps
    // amplify rounding so much that no two implementations agree beyond
    // ~1e-8; docs/performance.md), Q, R as the estimator's defaults.
    let mut q = vec![1e-5; N];
    q[14] = 1e-14;
    q[15] = 1e-7;
    let r = [1e-2, 1e-2, 1e-6, 1e-2];
    let config = DualEkfConfig::new(
        vec![0.0; N],
        diag(&[1e-4; N]),
        diag(&q),
        diag(&r),
        vec![0.15, 0.15],
        diag(&[1.0, 1.0]),
        diag(&[2.25e-6, 2.25e-6]),
    )
    .with_param_jacobian(mode)
    .with_bounds(Bounds::new(vec![0.01; 2], vec![1.0; 2])?);

    // As the estimator builds it: tabulated for the sample period.
    let fast_model = FastConicityModel::<N>::new(&model, Discretisation::Rk4)?.with_step(dt)?;
    let mut fast = Box::new(SmallDualEkf::<f64, _, _, N, 2, 4>::with_parameter_process(
        fast_model.clone(),
        RailParameterProcess::Constant,
        config.clone(),
    )?);
    let mut general = DualEkf::with_parameter_process(
        DiscreteModel::new(model.clone(), Discretisation::Rk4),
        RailParameterProcess::Constant,
        config.clone(),
    )?;
    let mut theta = Vec::with_capacity(data.len());
    let mut states = Vec::with_capacity(data.len());
    let (mut worst_theta, mut worst_x) = (0.0_f64, 0.0_f64);
    for (y, u) in &data {
        fast.step(u, dt, y)?;
        general.step(u, dt, y)?;
        for (a, b) in fast.params().iter().zip(general.params()) {
            worst_theta = worst_theta.max((a - b).abs());
        }
        let scale = general.state().iter().fold(0.0_f64, |s, v| s.max(v.abs()));
        for (a, b) in fast.state().iter().zip(general.state()) {
            worst_x = worst_x.max((a - b).abs() / scale.max(f64::MIN_POSITIVE));
        }
        theta.push(fast.params().to_vec());
        states.push(fast.state().to_vec());
    }
    eprintln!(
        "fast vs general path over {} steps: max |Δθ| = {worst_theta:.2e}, max |Δx|/max|x| = {worst_x:.2e}",
        data.len()
    );

    // Our per-step time: medians of 100-step batches over repeated passes
    // from the converged filter (the same steps the Python side times).
    let mut timed = Box::new(SmallDualEkf::<f64, _, _, N, 2, 4>::with_parameter_process(
        fast_model,
        RailParameterProcess::Constant,
        config,
    )?);
    let mut batches = Vec::new();
    for _ in 0..5 {
        for chunk in data.chunks(100) {
            let t = Instant::now();
            for (y, u) in chunk {
                black_box(timed.step(u, dt, y)?);
            }
            batches.push(t.elapsed().as_secs_f64() / chunk.len() as f64);
        }
    }
    batches.sort_by(f64::total_cmp);
    let median_s = batches[batches.len() / 2];
    eprintln!(
        "ours: {:.0} ns per step (median of {} batches, SIMD level {})",
        median_s * 1e9,
        batches.len(),
        timed.simd_level().name()
    );

    let doc = json!({
        "n": N,
        "dt": dt,
        "mode": match mode { ParamJacobianMode::Static => "static", _ => "recurrent" },
        "a0": matrix(&a0),
        "lambda_entries": lambda_entries,
        "gain": gain,
        "dpsiw": [2, 6],
        "yw": [1, 5],
        "h": matrix(model.measurement_matrix()),
        "x0": vec![0.0; N],
        "p_x0": vec![1e-4; N],
        "q_x": q,
        "r": r,
        "theta0": [0.15, 0.15],
        "p_theta0": [1.0, 1.0],
        "q_theta": [2.25e-6, 2.25e-6],
        "bounds": [0.01, 1.0],
        "y": data.iter().map(|(y, _)| y.to_vec()).collect::<Vec<_>>(),
        "u": data.iter().map(|(_, u)| u.to_vec()).collect::<Vec<_>>(),
        "theta": theta,
        "x": states,
        "ours_ns_per_step": median_s * 1e9,
        "ours_simd_level": timed.simd_level().name(),
    });
    std::fs::write(&out, serde_json::to_string(&doc)?)?;
    Ok(())
}
