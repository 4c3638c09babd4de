//! One case of the service study on a few seeds, one line per seed:
//! `cargo run --release -p models-rail --example service_case -- s1002-60e1-1in40 301 302`.
use models_rail::estimator::EstimatorConfig;
use models_rail::estimator::SimulatedRun;
use models_rail::estimator::service::{ANNEX_E_DIR, ServiceCase, run_service};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "s1002-60e1-1in40".into());
    let case = ServiceCase::ALL
        .into_iter()
        .find(|c| c.name() == name)
        .ok_or_else(|| format!("unknown case {name}"))?;
    let seeds: Vec<u64> = args.map(|s| s.parse()).collect::<Result<_, _>>()?;
    for seed in if seeds.is_empty() { vec![301] } else { seeds } {
        let scenario = case.scenario(seed, std::path::Path::new(ANNEX_E_DIR))?;
        let run = SimulatedRun::simulate(&scenario)?;
        let out = run_service(&run, &EstimatorConfig::default(), 1000)?;
        let m = &out.metrics;
        let mut line = format!("{name} seed {seed}:");
        for (i, w) in m.wheelsets.iter().enumerate() {
            line += &format!(
                " w{} {:.4}±{:.4} (f {:.4} r {:.4}) truth {:.4} err {:+.1}% {}{} np {:+.4}±{:.4}/{:+.4} t8 {:?} vis {:.1}-{:.1}",
                i + 1,
                w.estimate,
                w.std,
                w.std_filter,
                w.std_representation,
                w.truth,
                w.relative_error * 100.0,
                if case.tolerance(w.truth) >= (w.estimate - w.truth).abs() {
                    "ok"
                } else {
                    "FAIL"
                },
                if w.covered { "/cov" } else { "/uncov" },
                w.np_per_mm,
                w.np_std,
                w.truth_np_per_mm,
                w.time_to_8_percent_s.map(|t| (t * 10.0).round() / 10.0),
                w.visited_amplitude_mm[0],
                w.visited_amplitude_mm[1],
            );
        }
        line += &format!(
            " div {:.1}% gated {:.2}% resets {} {:.1} us/step{}",
            m.diverging_fraction_after_5s * 100.0,
            m.gated_fraction * 100.0,
            m.resets,
            m.ns_per_step / 1e3,
            m.failure.as_ref().map_or(String::new(), |f| format!(
                " FAILED at {} s: {}",
                f.time_s, f.message
            ))
        );
        println!("{line}");
    }
    Ok(())
}
