//! Long run (issue 7): 10⁷ steps of the rail dual EKF (2.8 h at 1 kHz) on
//! simulated data keep the covariance symmetric positive definite, the
//! estimate finite and the memory flat. Ignored by default (minutes):
//!
//! ```text
//! cargo test --release -p models-rail --test estimator_long_run -- --ignored --nocapture
//! ```
//!
//! The truth is 100 s of `tangent-1in40` simulated once and replayed 100
//! times; at each seam the vehicle's state jumps, which the filter absorbs
//! like a hard disturbance (no second fresh simulation is needed to test
//! the filter's numerical endurance).

use kalman::faer::Mat;
use kalman::faer::linalg::solvers::Llt;
use models_rail::estimator::{
    AlignmentRecord, ConicityEstimator, EstimatorConfig, EstimatorSetup, FilterKind,
};
use models_rail::simulator::Scenario;
use models_rail::study::SimulatedRun;

/// Resident set size (bytes) from /proc/self/statm.
fn rss_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = text.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

fn is_spd(p: kalman::faer::MatRef<'_, f64>) -> bool {
    let n = p.nrows();
    let sym = (0..n).all(|i| (0..n).all(|j| p[(i, j)] == p[(j, i)]));
    let m = Mat::from_fn(n, n, |i, j| p[(i, j)]);
    sym && Llt::new(m.as_ref(), kalman::faer::Side::Lower).is_ok()
}

/// The smallest and the largest eigenvalue of a symmetric matrix.
fn eigen_range(p: kalman::faer::MatRef<'_, f64>) -> (f64, f64) {
    let n = p.nrows();
    let m = Mat::from_fn(n, n, |i, j| p[(i, j)]);
    let ev = m
        .self_adjoint_eigenvalues(kalman::faer::Side::Lower)
        .expect("eigenvalues of P");
    (ev[0], ev[n - 1])
}

/// The range of eigenvalues seen at the checks, and the largest ratio of
/// the two at one check (the worst condition number).
#[derive(Debug, Clone, Copy)]
struct EigenRange {
    min: f64,
    max: f64,
    worst_condition: f64,
}

impl EigenRange {
    fn new() -> Self {
        Self {
            min: f64::INFINITY,
            max: 0.0,
            worst_condition: 0.0,
        }
    }
    fn push(&mut self, (lo, hi): (f64, f64)) {
        self.min = self.min.min(lo);
        self.max = self.max.max(hi);
        self.worst_condition = self.worst_condition.max(hi / lo);
    }
}

#[test]
#[ignore = "long: 10^7 filter steps; run with --ignored (see the module docs)"]
fn ten_million_steps_keep_the_covariance_positive_definite_and_memory_flat() {
    let mut scenario = Scenario::paper("tangent-1in40").unwrap();
    scenario.duration_s = 100.0;
    let run = SimulatedRun::simulate(&scenario).unwrap();
    let s: Vec<f64> = run.record.iter().map(|r| r.distance_m).collect();
    let a: Vec<f64> = run.record.iter().map(|r| r.alignment_m).collect();
    for filter in [FilterKind::DekfRecurrent, FilterKind::Jekf] {
        let config = EstimatorConfig {
            filter,
            ..EstimatorConfig::default()
        };
        let record = AlignmentRecord::for_config(&s, &a, &config).unwrap();
        let setup = EstimatorSetup {
            alignment_record: Some(record.clone()),
            ..EstimatorSetup::for_scenario(&scenario)
        };
        let mut est = ConicityEstimator::new(&config, setup).unwrap();
        let l_w = scenario.vehicle.l_w_m;
        let passes = 10_000_000 / run.samples.len();
        let mut rss_after_first_pass = None;
        let mut rss_max_after_first_pass = 0;
        let mut steps = 0u64;
        let mut flagged = 0u64;
        let (mut p_range, mut p_theta_range) = (EigenRange::new(), EigenRange::new());
        let started = std::time::Instant::now();
        for pass in 0..passes {
            for sample in &run.samples {
                let u = record.at_wheelsets(sample.distance_m, l_w).unwrap();
                let e = est
                    .step_with_alignment(&sample.measurement.to_array(), u)
                    .unwrap();
                flagged += u64::from(e.report.nis_window.is_some_and(|w| w.diverging()));
                steps += 1;
                if steps.is_multiple_of(100_000) {
                    assert!(is_spd(est.state_covariance()), "step {steps}: P not SPD");
                    assert!(
                        is_spd(est.conicity_covariance()),
                        "step {steps}: P_θ not SPD"
                    );
                    assert!(est.state().iter().all(|v| v.is_finite()));
                    p_range.push(eigen_range(est.state_covariance()));
                    p_theta_range.push(eigen_range(est.conicity_covariance()));
                    if pass > 0
                        && let Some(r) = rss_bytes()
                    {
                        rss_max_after_first_pass = rss_max_after_first_pass.max(r);
                    }
                }
            }
            if pass == 0 {
                rss_after_first_pass = rss_bytes();
            }
        }
        let wall = started.elapsed();
        let (first, last) = (rss_after_first_pass, rss_bytes());
        println!(
            "{}: {steps} steps in {:.1} s ({:.2} µs/step), conicity {:?}, NIS window flagged {flagged} steps",
            filter.name(),
            wall.as_secs_f64(),
            wall.as_secs_f64() / steps as f64 * 1e6,
            est.conicity(),
        );
        println!(
            "  eigenvalues at the {} checks: P in [{:.3e}, {:.3e}] (worst condition {:.2e}), \
             P_θ in [{:.3e}, {:.3e}]",
            steps / 100_000,
            p_range.min,
            p_range.max,
            p_range.worst_condition,
            p_theta_range.min,
            p_theta_range.max,
        );
        println!(
            "  RSS after the first pass {first:?} B, largest later {rss_max_after_first_pass} B, at the end {last:?} B"
        );
        assert!(p_range.min > 0.0 && p_theta_range.min > 0.0);
        if let (Some(a), Some(b)) = (first, last) {
            let peak = rss_max_after_first_pass.max(b);
            assert!(
                peak <= a + (1 << 20),
                "memory grew from {a} to {peak} bytes"
            );
        }
        let c = est.conicity();
        assert!(
            (c[0] - 0.178).abs() < 0.01 && (c[1] - 0.178).abs() < 0.01,
            "{c:?}"
        );
    }
}
