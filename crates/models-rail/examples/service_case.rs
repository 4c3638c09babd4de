//! One case of the service study on a few seeds, one line per seed:
//! `cargo run --release -p models-rail --example service_case -- s1002-60e1-1in40 301 302`.
use models_rail::estimator::EstimatorConfig;
use models_rail::study::SimulatedRun;
use models_rail::study::service::{ANNEX_E_DIR, ServiceCase, run_service};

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
        if std::env::var_os("SERVICE_TRUTH").is_some() {
            for i in 0..2 {
                let rel: Vec<f64> = run
                    .samples
                    .iter()
                    .map(|s| (s.truth.state[4 * i + 1] - s.truth.alignment_m[i]) * 1e3)
                    .collect();
                let max = rel.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                let over = |l: f64| rel.iter().filter(|v| v.abs() > l).count();
                let first = run
                    .samples
                    .iter()
                    .zip(&rel)
                    .find(|(_, v)| v.abs() > 6.0)
                    .map(|(s, _)| s.time_s);
                println!(
                    "  truth w{}: max |y_rel| {max:.2} mm, samples > 5/6/7 mm: {}/{}/{}, first > 6 mm at {first:?} s",
                    i + 1,
                    over(5.0),
                    over(6.0),
                    over(7.0)
                );
            }
        }
        let mut config = EstimatorConfig::default();
        // Research knob: `SERVICE_PROFILE="reset_nis = 1e9"` (TOML keys of
        // [estimator.profile]).
        if let Ok(text) = std::env::var("SERVICE_PROFILE") {
            config.profile = toml::from_str(&text.replace(',', "\n"))?;
        }
        let out = run_service(&run, &config, 1000)?;
        let m = &out.metrics;
        if std::env::var_os("SERVICE_HISTORY").is_some() {
            for p in out.series.iter().step_by(20) {
                println!(
                    "  t {:5.1} s: {:.4} ± {:.4} / {:.4} ± {:.4}",
                    p.time_s, p.tan_gamma_e_3mm[0], p.std[0], p.tan_gamma_e_3mm[1], p.std[1]
                );
            }
        }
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
