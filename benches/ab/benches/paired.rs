//! Paired in-process A/B of the rail estimator step (`step_with_alignment`,
//! exact track geometry, RK4): one process holds the reference build's
//! estimator (`models_rail_old`) and the build under test's
//! (`models_rail`), converged on the same first 2 s, and times them on
//! the same 100-step batches in turn (order alternating per batch). Per
//! filter: the median over batches of new/old, and each build's fastest
//! batch. Both see the same clock and the same load.

use std::hint::black_box;
use std::time::Instant;

type Sample = ([f64; 4], [f64; 2]);
const WARM: usize = 2000;
const BATCH: usize = 100;

macro_rules! estimator {
    ($krate:ident, $name:expr) => {{
        use $krate::estimator::{
            ConicityEstimator, Discretisation, EstimatorConfig, EstimatorSetup, FilterKind,
            TrackGeometry,
        };
        let mut scenario = $krate::simulator::Scenario::paper("tangent-1in40").unwrap();
        scenario.duration_s = 10.0;
        let filter = FilterKind::ALL
            .into_iter()
            .find(|f| {
                EstimatorConfig {
                    filter: *f,
                    ..Default::default()
                }
                .estimator_name()
                    == $name
            })
            .unwrap();
        let config = EstimatorConfig {
            filter,
            adaptive_q: false,
            discretisation: Discretisation::Rk4,
            track_geometry: TrackGeometry::Exact,
            ..Default::default()
        };
        move || ConicityEstimator::new(&config, EstimatorSetup::for_scenario(&scenario)).unwrap()
    }};
}

fn main() {
    let mut scenario = models_rail::simulator::Scenario::paper("tangent-1in40").unwrap();
    scenario.duration_s = 10.0;
    let data: Vec<Sample> = models_rail::simulator::Simulator::new(&scenario)
        .unwrap()
        .skip(1)
        .map(|s| {
            let s = s.unwrap();
            (s.measurement.to_array(), s.truth.alignment_m)
        })
        .collect();
    let runs: usize = std::env::var("AB_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    for name in ["dekf", "dekf-recurrent", "jekf"] {
        let make_old = estimator!(models_rail_old, name);
        let make_new = estimator!(models_rail, name);
        let (mut ratios, mut best_old, mut best_new) = (Vec::new(), f64::MAX, f64::MAX);
        let (mut sum_old, mut sum_new) = (0.0, 0.0);
        for run in 0..runs {
            // Which is built (allocated) first alternates by run: where the
            // allocator puts a filter moves its step by a few per cent.
            let (mut old, mut new) = if run % 2 == 0 {
                let o = make_old();
                (o, make_new())
            } else {
                let n = make_new();
                (make_old(), n)
            };
            for (y, a) in &data[..WARM] {
                old.step_with_alignment(y, *a).unwrap();
                new.step_with_alignment(y, *a).unwrap();
            }
            for (b, chunk) in data[WARM..].chunks_exact(BATCH).enumerate() {
                let mut t = [0.0; 2];
                for k in 0..2 {
                    let which = (k + b + run) % 2;
                    let t0 = Instant::now();
                    for (y, a) in chunk {
                        if which == 0 {
                            black_box(old.step_with_alignment(black_box(y), *a).unwrap());
                        } else {
                            black_box(new.step_with_alignment(black_box(y), *a).unwrap());
                        }
                    }
                    t[which] = t0.elapsed().as_nanos() as f64 / BATCH as f64;
                }
                ratios.push(t[1] / t[0]);
                best_old = best_old.min(t[0]);
                best_new = best_new.min(t[1]);
            }
            let last = data.last().unwrap();
            sum_old += old
                .step_with_alignment(&last.0, last.1)
                .unwrap()
                .conicity
                .iter()
                .sum::<f64>();
            sum_new += new
                .step_with_alignment(&last.0, last.1)
                .unwrap()
                .conicity
                .iter()
                .sum::<f64>();
        }
        ratios.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let q = |f: f64| ratios[((ratios.len() - 1) as f64 * f) as usize];
        println!(
            "{name}: new/old median {:.3} (10-90 % {:.3}-{:.3}, {} paired batches); fastest batch old {:.0} ns, new {:.0} ns; final conicity sums {:.12} / {:.12}",
            q(0.5),
            q(0.1),
            q(0.9),
            ratios.len(),
            best_old,
            best_new,
            sum_old,
            sum_new
        );
    }
}
