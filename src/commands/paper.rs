//! `conicity paper`: the paper's scenarios with every planned estimator
//! ([`models_rail::study::paper::paper_plan`]), in parallel over
//! (scenario, seed) units — one simulation each, shared by every
//! configuration of that scenario — with a progress bar; then the
//! per-configuration time series (seed 1), `summary.json`, `summary.md`,
//! the summary table on the terminal and the paper's Figs. 6–10.

use std::sync::Mutex;
use std::time::Instant;

use models_rail::conicity::ConicityFunction;
use models_rail::study::paper::{PaperPlan, PlanOptions, RunSummary, paper_plan, tuning_of};
use models_rail::study::{RunMetrics, RunOutput, SeriesRow, SimulatedRun, nominal_contact, run_on};
use rayon::prelude::*;

use super::console::{emit, usage};
use crate::cli::PaperArgs;
use crate::error::{Result, ToolError};
use crate::paper_report::{self, Failure};
use crate::service_report::{self, ServiceRun};
use models_rail::estimator::EstimatorConfig;
use models_rail::study::service::{ANNEX_E_DIR, ServiceCase, run_service};

/// Every how many samples the time series keeps a row (1 kHz → 20 Hz).
pub const SERIES_DECIMATION: usize = 50;

/// The seed whose time series are written and plotted.
const SERIES_SEED: u64 = 1;

/// What one configuration produced on one seed.
struct RunResult {
    config: usize,
    seed: u64,
    outcome: std::result::Result<RunOutput, String>,
}

/// Runs the command.
///
/// # Errors
/// Usage errors; file and plot errors writing the output. Runs whose filter
/// fails numerically are listed in the summary (and on stderr), not errors.
pub fn run(args: &PaperArgs) -> Result<()> {
    let seeds = args.seeds.unwrap_or(if args.quick { 1 } else { 20 });
    if seeds == 0 {
        return Err(usage("--seeds", "needs at least one seed"));
    }
    let started = Instant::now();
    let plan = paper_plan(PlanOptions {
        seeds,
        quick: args.quick,
    })?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| ToolError::io(out, e))?;

    let nominal: Vec<Option<(ConicityFunction, f64)>> = plan
        .scenarios
        .par_iter()
        .map(|(_, s)| nominal_contact(s))
        .collect::<models_rail::Result<_>>()?;

    let results = run_plan(&plan, &nominal);
    let failures: Vec<Failure> = results
        .iter()
        .filter_map(|r| {
            r.outcome.as_ref().err().map(|e| Failure {
                planned: plan.configs[r.config].clone(),
                seed: r.seed,
                error: e.clone(),
            })
        })
        .collect();

    let mut summaries = Vec::new();
    for (ci, planned) in plan.configs.iter().enumerate() {
        let metrics: Vec<RunMetrics> = results
            .iter()
            .filter(|r| r.config == ci)
            .filter_map(|r| r.outcome.as_ref().ok().map(|o| o.metrics.clone()))
            .collect();
        if !metrics.is_empty() {
            summaries.push(RunSummary::new(planned, tuning_of(planned.group), &metrics));
        }
    }
    let series: Vec<Option<&[SeriesRow]>> = (0..plan.configs.len())
        .map(|ci| {
            results
                .iter()
                .find(|r| r.config == ci && r.seed == SERIES_SEED)
                .and_then(|r| r.outcome.as_ref().ok())
                .map(|o| o.series.as_slice())
        })
        .collect();

    let mut written = paper_report::write_all(out, &plan, &summaries, &series, &failures)?;

    // The service study (issue 17): the profile estimator on real wheels.
    let service_seeds = service_report::service_seeds(seeds);
    let (cases, duration_s): (Vec<ServiceCase>, f64) = if args.quick {
        (vec![ServiceCase::S1002In40, ServiceCase::E5], 10.0)
    } else {
        (ServiceCase::ALL.to_vec(), 60.0)
    };
    let service = run_service_study(&cases, &service_seeds, duration_s);
    written.extend(service_report::write_all(
        out,
        &service,
        &service_seeds,
        duration_s,
    )?);
    emit(&paper_report::terminal_table(&summaries))?;
    emit(&service_report::markdown(
        &service_report::summarise(&service, duration_s),
        &service_seeds,
    ))?;
    eprintln!(
        "paper: {} runs of {} configurations on {} seed(s) in {:.1} s; {} files in {}",
        results.len(),
        plan.configs.len(),
        plan.seeds.len(),
        started.elapsed().as_secs_f64(),
        written.len(),
        out.display()
    );
    if !failures.is_empty() {
        // A filter that fails numerically is a result of the study (the
        // paper's initialisation does not always survive), reported in the
        // summary, not a failure of the tool.
        eprintln!(
            "paper: warning: {} of {} runs failed numerically (listed in summary.json and \
             summary.md); first: {}: {}",
            failures.len(),
            results.len(),
            failures[0].describe(),
            failures[0].error
        );
    }
    Ok(())
}

/// Simulates every (scenario, seed) once and runs every configuration of
/// that scenario on it, in parallel.
fn run_plan(plan: &PaperPlan, nominal: &[Option<(ConicityFunction, f64)>]) -> Vec<RunResult> {
    let units: Vec<(usize, u64)> = (0..plan.scenarios.len())
        .flat_map(|si| plan.seeds.iter().map(move |&seed| (si, seed)))
        .collect();
    let configs_of = |si: usize| -> Vec<usize> {
        let name = &plan.scenarios[si].0;
        (0..plan.configs.len())
            .filter(|&ci| &plan.configs[ci].scenario == name)
            .collect()
    };
    let total: u64 = units
        .iter()
        .map(|&(si, _)| configs_of(si).len() as u64)
        .sum();
    let bar = super::console::progress_bar(total, "runs");
    let results = Mutex::new(Vec::new());
    units.par_iter().for_each(|&(si, seed)| {
        let (name, base) = &plan.scenarios[si];
        let mut scenario = base.clone();
        scenario.seed = seed;
        bar.set_message(format!("simulating {name} seed {seed}"));
        let configs = configs_of(si);
        let unit: Vec<RunResult> = match SimulatedRun::simulate(&scenario) {
            Err(e) => configs
                .iter()
                .map(|&ci| RunResult {
                    config: ci,
                    seed,
                    outcome: Err(format!("simulation failed: {e}")),
                })
                .collect(),
            Ok(simulated) => configs
                .par_iter()
                .map(|&ci| {
                    let decimation = if seed == SERIES_SEED {
                        SERIES_DECIMATION
                    } else {
                        usize::MAX
                    };
                    let outcome = run_on(
                        &simulated,
                        &plan.configs[ci].config,
                        nominal[si].as_ref(),
                        decimation,
                    )
                    .map_err(|e| e.to_string());
                    bar.inc(1);
                    RunResult {
                        config: ci,
                        seed,
                        outcome,
                    }
                })
                .collect(),
        };
        if let Ok(mut all) = results.lock() {
            all.extend(unit);
        }
    });
    bar.finish_and_clear();
    let mut results = results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    results.sort_by_key(|r| (r.config, r.seed));
    results
}

/// The service study: every case on every seed, in parallel, the default
/// estimator configuration with profile contact.
fn run_service_study(cases: &[ServiceCase], seeds: &[u64], duration_s: f64) -> Vec<ServiceRun> {
    let units: Vec<(ServiceCase, u64)> = cases
        .iter()
        .flat_map(|&c| seeds.iter().map(move |&s| (c, s)))
        .collect();
    let bar = super::console::progress_bar(units.len() as u64, "runs");
    let config = EstimatorConfig::default();
    let mut runs: Vec<ServiceRun> = units
        .par_iter()
        .map(|&(case, seed)| {
            bar.set_message(format!("service {} seed {seed}", case.name()));
            let outcome = (|| -> models_rail::Result<_> {
                let mut scenario = case.scenario(seed, std::path::Path::new(ANNEX_E_DIR))?;
                scenario.duration_s = duration_s;
                let run = SimulatedRun::simulate(&scenario)?;
                run_service(&run, &config, SERIES_DECIMATION)
            })()
            .map_err(|e| e.to_string());
            bar.inc(1);
            ServiceRun {
                case,
                seed,
                outcome,
            }
        })
        .collect();
    bar.finish_and_clear();
    runs.sort_by_key(|r| (ServiceCase::ALL.iter().position(|c| *c == r.case), r.seed));
    runs
}
