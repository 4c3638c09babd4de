//! The in-process A/B timer of `docs/performance.md` §8: the fastest
//! 100-step batch of the converged fast rail dual EKF.
//!
//! On a shared machine whole benchmark runs move by up to 2× with the
//! load; the fastest batch of several converged runs stays within a few
//! per cent, so two builds run in turn by this example can be compared
//! where two criterion runs cannot. It is a comparison tool, not a
//! benchmark: the medians are criterion's (`cargo bench -p models-rail
//! --bench estimator`). Usage:
//!
//! ```text
//! cargo run --release -p models-rail --example step_timing -- [ROUNDS] [dekf/rk4|dekf/euler|dekf-rec/rk4 ...]
//! ```
//!
//! Each round builds the filter of `benches/estimator.rs`'s `rail_filter`
//! group (16 states, exact track geometry, Joseph form, bounds), converges
//! it on the first 2 s of the `tangent-1in40` scenario and times the next
//! 8 s in batches of 100 steps. Printed per filter: the fastest batch over
//! all rounds (ns per step), the median over rounds of each round's 10th
//! percentile batch, and the sum of the final conicities (equal digits
//! mean equal estimates). Default: 8 rounds, all three filters.

use std::error::Error;
use std::hint::black_box;
use std::time::Instant;

use kalman::{Bounds, DualEkfConfig, ParamJacobianMode, diag};
use models_rail::estimator::filter_factory;
use models_rail::estimator::{
    AlignmentModel, ConicityModel, DiscreteModel, Discretisation, RailParameterProcess,
};
use models_rail::simulator::{Scenario, Simulator};

/// Samples that converge a fresh filter before timing starts (2 s).
const WARM: usize = 2000;
/// Steps per timed batch.
const BATCH: usize = 100;

fn main() -> Result<(), Box<dyn Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let rounds = match args.first().map(|a| a.parse::<usize>()) {
        Some(Ok(r)) if r > 0 => {
            args.remove(0);
            r
        }
        Some(Ok(_)) => return Err("ROUNDS must be at least 1".into()),
        _ => 8,
    };
    let mut scenario = Scenario::paper("tangent-1in40")?;
    scenario.duration_s = 10.0;
    let mut data = Vec::new();
    for sample in Simulator::new(&scenario)?.skip(1) {
        let s = sample?;
        data.push((s.measurement.to_array(), s.truth.alignment_m));
    }
    let n = 16;
    let mut q = vec![1e-5; n];
    q[14] = 1e-14;
    q[15] = 1e-7;
    let bounds = Bounds::new(vec![0.01; 2], vec![1.0; 2])?;
    let config = |mode| {
        DualEkfConfig::new(
            vec![0.0; n],
            diag(&vec![10.0; n]),
            diag(&q),
            diag(&[1e-2, 1e-2, 1e-6, 1e-2]),
            vec![0.15, 0.15],
            diag(&[1.0, 1.0]),
            diag(&[2.25e-6, 2.25e-6]),
        )
        .with_param_jacobian(mode)
        .with_bounds(bounds.clone())
    };
    let filters = [
        ("dekf/rk4", Discretisation::Rk4, ParamJacobianMode::Static),
        (
            "dekf/euler",
            Discretisation::Euler,
            ParamJacobianMode::Static,
        ),
        (
            "dekf-rec/rk4",
            Discretisation::Rk4,
            ParamJacobianMode::Recurrent,
        ),
    ];
    if let Some(bad) = args
        .iter()
        .find(|a| !filters.iter().any(|f| f.0 == a.as_str()))
    {
        return Err(format!("unknown filter {bad:?}: dekf/rk4, dekf/euler or dekf-rec/rk4").into());
    }
    for (name, how, mode) in filters {
        if !args.is_empty() && !args.iter().any(|a| a == name) {
            continue;
        }
        let mut fastest = f64::INFINITY;
        let mut p10 = Vec::with_capacity(rounds);
        let mut theta_sum = 0.0;
        for _ in 0..rounds {
            let model = DiscreteModel::new(
                ConicityModel::new(&scenario.vehicle, scenario.speed_mps, AlignmentModel::Input)?,
                how,
            );
            let mut filter = filter_factory::dual_filter(
                model,
                RailParameterProcess::Constant,
                config(mode),
                1e-3,
            )?;
            for (y, a) in &data[..WARM] {
                filter.step(a, 1e-3, y)?;
            }
            let mut batches = Vec::new();
            for chunk in data[WARM..].chunks(BATCH) {
                let t = Instant::now();
                for (y, a) in chunk {
                    black_box(filter.step(a, 1e-3, black_box(y))?);
                }
                batches.push(t.elapsed().as_nanos() as f64 / chunk.len() as f64);
            }
            batches.sort_by(f64::total_cmp);
            fastest = fastest.min(batches[0]);
            p10.push(batches[batches.len() / 10]);
            let theta = filter.params();
            theta_sum = theta[0] + theta[1];
        }
        p10.sort_by(f64::total_cmp);
        println!(
            "{name}: fastest batch {fastest:.0} ns/step, median 10th percentile {:.0} ns/step \
             ({rounds} rounds), theta_sum {theta_sum:.12}",
            p10[p10.len() / 2]
        );
    }
    Ok(())
}
