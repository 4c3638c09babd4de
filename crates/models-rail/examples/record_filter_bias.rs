//! The trailing wheelset's errors-in-variables bias with the two record
//! smoothers (docs/estimator.md, "Which smoother").
//!
//! ```sh
//! cargo run --release -p models-rail --example record_filter_bias
//! ```
//!
//! runs the joint EKF with recorded track geometry on both linearised
//! tangents for seeds 201–208, once with the Gaussian kernel
//! (σ_s = 0.35 m) and once with the Wiener smoother, and prints the mean
//! final error of each wheelset.

use models_rail::estimator::{EstimatorConfig, FilterKind, RecordFilter};
use models_rail::simulator::Scenario;
use models_rail::study::run_estimation;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for (name, truth) in [("tangent-1in40", 0.178), ("tangent-1in30", 0.095)] {
        for filter in [RecordFilter::Gaussian, RecordFilter::Wiener] {
            let mut sum = [0.0; 2];
            let seeds = 201u64..209;
            for seed in seeds.clone() {
                let mut scenario = Scenario::paper(name)?;
                scenario.seed = seed;
                let config = EstimatorConfig {
                    filter: FilterKind::Jekf,
                    record_filter: filter,
                    ..EstimatorConfig::default()
                };
                let m = run_estimation(&scenario, &config, None, 1000)?.metrics;
                for (total, estimate) in sum.iter_mut().zip(m.final_estimate) {
                    *total += (estimate / truth - 1.0) * 100.0;
                }
            }
            let n = seeds.count() as f64;
            println!(
                "{name} {filter:?}: mean final error leading {:+.2} %, trailing {:+.2} %",
                sum[0] / n,
                sum[1] / n
            );
        }
    }
    Ok(())
}
