//! The `service` group of `conicity paper` (issue 17): the profile
//! estimator on profiled and Δr-table wheels and on a vehicle that is not
//! the nominal one, over many seeds. Writes `service/summary.json`,
//! `service/summary.md` (a table per case) and, per case, the estimated
//! conicity function with its 2σ band against the truth's and the
//! tanγe(3 mm) history (`figures/service/`).

use std::path::{Path, PathBuf};

use models_rail::estimator::profile_functional::CURVE_AMPLITUDES_MM;
use models_rail::study::service::{ServiceCase, ServiceMetrics, ServiceOutput};
use serde::Serialize;

use crate::error::{Result, ToolError};
use crate::io::write_atomic;
use crate::plot::{LegendPosition, LineChart, Series};

/// The seeds of the service study. None of them was used to choose any
/// setting: the profile estimator was designed on seeds 101–124 and
/// 201–224 and checked on 301–305 (docs/results.md, "Service").
pub fn service_seeds(n: usize) -> Vec<u64> {
    (1001..).take(n).collect()
}

/// One run of the study.
pub struct ServiceRun {
    /// The case.
    pub case: ServiceCase,
    /// The seed.
    pub seed: u64,
    /// Its result, or why it could not run.
    pub outcome: std::result::Result<ServiceOutput, String>,
}

/// The aggregate of one case and wheelset over its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct CaseWheelset {
    /// 1 leading, 2 trailing.
    pub wheelset: usize,
    /// The truth's tanγe(3 mm) (same on every seed).
    pub truth: f64,
    /// The truth's Np (1/mm).
    pub truth_np_per_mm: f64,
    /// Seeds that ran.
    pub runs: usize,
    /// Fraction of them within the case's tolerance.
    pub within_tolerance: f64,
    /// Fraction whose 2σ covers the error.
    pub covered: f64,
    /// The same without the structural part of σ.
    pub covered_without_structural: f64,
    /// Fraction with Np within 0.01/mm.
    pub np_within: f64,
    /// Median and largest |relative error|.
    pub median_abs_error: f64,
    /// Largest |relative error|.
    pub max_abs_error: f64,
    /// Median reported σ, relative to the truth.
    pub median_relative_std: f64,
    /// Median time to within 8 % (s; runs that never stay inside count as
    /// the run's length).
    pub median_time_to_8_percent_s: f64,
}

/// One case's aggregate.
#[derive(Debug, Clone, Serialize)]
pub struct CaseSummary {
    /// Case name.
    pub case: &'static str,
    /// The accuracy band's rule.
    pub tolerance: &'static str,
    /// Leading and trailing.
    pub wheelsets: Vec<CaseWheelset>,
    /// Largest fraction of steps after 5 s with the NIS divergence flag on.
    pub max_diverging_fraction: f64,
    /// Fraction of the seeds on which the flag was on for ≥ 10 % of the
    /// steps after 5 s.
    pub seeds_flagged_10_percent: f64,
    /// Seeds whose filter failed numerically or could not run.
    pub failed_seeds: Vec<u64>,
}

#[derive(Serialize)]
struct SeedJson<'a> {
    case: &'static str,
    seed: u64,
    metrics: Option<&'a ServiceMetrics>,
    error: Option<&'a str>,
}

#[derive(Serialize)]
struct SummaryJson<'a> {
    seeds: Vec<u64>,
    cases: Vec<CaseSummary>,
    runs: Vec<SeedJson<'a>>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The aggregate of each case.
pub fn summarise(runs: &[ServiceRun], duration_s: f64) -> Vec<CaseSummary> {
    let mut cases = Vec::new();
    for case in ServiceCase::ALL {
        let of_case: Vec<&ServiceRun> = runs.iter().filter(|r| r.case == case).collect();
        if of_case.is_empty() {
            continue;
        }
        let ok: Vec<&ServiceMetrics> = of_case
            .iter()
            .filter_map(|r| r.outcome.as_ref().ok().map(|o| &o.metrics))
            .collect();
        let failed_seeds = of_case
            .iter()
            .filter(|r| {
                r.outcome
                    .as_ref()
                    .map_or(true, |o| o.metrics.failure.is_some())
            })
            .map(|r| r.seed)
            .collect();
        let wheelsets = (0..2)
            .map(|i| {
                let w: Vec<_> = ok.iter().map(|m| &m.wheelsets[i]).collect();
                let n = w.len().max(1) as f64;
                let frac = |f: &dyn Fn(&&models_rail::study::service::WheelsetMetrics) -> bool| {
                    w.iter().filter(|x| f(x)).count() as f64 / n
                };
                CaseWheelset {
                    wheelset: i + 1,
                    truth: w.first().map_or(f64::NAN, |x| x.truth),
                    truth_np_per_mm: w.first().map_or(f64::NAN, |x| x.truth_np_per_mm),
                    runs: w.len(),
                    within_tolerance: frac(&|x| {
                        (x.estimate - x.truth).abs() <= case.tolerance(x.truth)
                    }),
                    covered: frac(&|x| x.covered),
                    covered_without_structural: frac(&|x| x.covered_without_structural),
                    np_within: frac(&|x| x.np_within),
                    median_abs_error: median(w.iter().map(|x| x.relative_error.abs()).collect()),
                    max_abs_error: w.iter().map(|x| x.relative_error.abs()).fold(
                        0.0,
                        |a: f64, b| if b.is_nan() { f64::INFINITY } else { a.max(b) },
                    ),
                    median_relative_std: median(w.iter().map(|x| x.std / x.truth).collect()),
                    median_time_to_8_percent_s: median(
                        w.iter()
                            .map(|x| x.time_to_8_percent_s.unwrap_or(duration_s))
                            .collect(),
                    ),
                }
            })
            .collect();
        cases.push(CaseSummary {
            case: case.name(),
            tolerance: match case {
                ServiceCase::VehicleUncertainty => "10 %",
                _ => "max(0.015, 8 %)",
            },
            wheelsets,
            max_diverging_fraction: ok
                .iter()
                .map(|m| m.diverging_fraction_after_5s)
                .fold(0.0, f64::max),
            seeds_flagged_10_percent: ok
                .iter()
                .filter(|m| m.diverging_fraction_after_5s >= 0.1)
                .count() as f64
                / ok.len().max(1) as f64,
            failed_seeds,
        });
    }
    cases
}

/// The Markdown tables.
pub fn markdown(cases: &[CaseSummary], seeds: &[u64]) -> String {
    let mut s = String::from("# Service study: the profile estimator (issue 17)\n\n");
    s.push_str(&format!(
        "Seeds {}–{} ({} per case); 60 s of tangent at 250 km/h, ERRI-low alignment, \
         recorded track geometry, the default estimator configuration with \
         `contact = \"profile\"`.\n\n",
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0),
        seeds.len()
    ));
    s.push_str(
        "| case | wheelset | truth tanγe(3 mm) | within band | 2σ covers (without the structural term) | Np within 0.01 | \
         median / max abs. error | median σ | median time to 8 % (s) | max NIS flag after 5 s (seeds ≥ 10 %) | failed seeds |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cases {
        for w in &c.wheelsets {
            s.push_str(&format!(
                "| {} | {} | {:.4} (Np {:+.4}/mm) | {:.0} % ({}) | {:.0} % ({:.0} %) | {:.0} % | {:.1} / {:.1} % | {:.1} % | {:.1} | {:.1} % ({:.0} %) | {} |\n",
                c.case,
                w.wheelset,
                w.truth,
                w.truth_np_per_mm,
                w.within_tolerance * 100.0,
                c.tolerance,
                w.covered * 100.0,
                w.covered_without_structural * 100.0,
                w.np_within * 100.0,
                w.median_abs_error * 100.0,
                w.max_abs_error * 100.0,
                w.median_relative_std * 100.0,
                w.median_time_to_8_percent_s,
                c.max_diverging_fraction * 100.0,
                c.seeds_flagged_10_percent * 100.0,
                if c.failed_seeds.is_empty() {
                    "–".to_owned()
                } else {
                    format!("{:?}", c.failed_seeds)
                },
            ));
        }
    }
    s
}

/// Writes the summary files and the figures under `out`; returns the paths.
///
/// # Errors
/// File and plot errors, naming the file.
pub fn write_all(
    out: &Path,
    runs: &[ServiceRun],
    seeds: &[u64],
    duration_s: f64,
) -> Result<Vec<PathBuf>> {
    let dir = out.join("service");
    std::fs::create_dir_all(&dir).map_err(|e| ToolError::io(&dir, e))?;
    let cases = summarise(runs, duration_s);
    let mut written = Vec::new();
    written.push(write_atomic(
        &dir.join("summary.md"),
        markdown(&cases, seeds).as_bytes(),
    )?);
    let json = SummaryJson {
        seeds: seeds.to_vec(),
        cases,
        runs: runs
            .iter()
            .map(|r| SeedJson {
                case: r.case.name(),
                seed: r.seed,
                metrics: r.outcome.as_ref().ok().map(|o| &o.metrics),
                error: r.outcome.as_ref().err().map(String::as_str),
            })
            .collect(),
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| ToolError::Usage {
        argument: "service/summary.json".into(),
        message: e.to_string(),
    })?;
    written.push(write_atomic(&dir.join("summary.json"), text.as_bytes())?);
    let figures = out.join("figures").join("service");
    std::fs::create_dir_all(&figures).map_err(|e| ToolError::io(&figures, e))?;
    for case in ServiceCase::ALL {
        // The first seed of the case that ran.
        let Some((seed, o)) = runs
            .iter()
            .filter(|r| r.case == case)
            .find_map(|r| r.outcome.as_ref().ok().map(|o| (r.seed, o)))
        else {
            continue;
        };
        written.extend(conicity_function_figure(&figures, case, seed, o)?);
        written.extend(history_figure(&figures, case, seed, o)?);
    }
    Ok(written)
}

/// The estimated tanγe(ŷ) with its 2σ band against the truth's.
fn conicity_function_figure(
    dir: &Path,
    case: ServiceCase,
    seed: u64,
    o: &ServiceOutput,
) -> Result<[PathBuf; 2]> {
    let mut chart = LineChart::new(
        format!(
            "Conicity function, {} (seed {seed}): estimate with 2σ band against the truth",
            case.name()
        ),
        "amplitude ŷ (mm)",
        "tanγe (EN 15302 kinematic)",
    )
    .with_legend(LegendPosition::UpperLeft);
    let names = ["leading", "trailing"];
    for (i, p) in o.profiles.iter().enumerate() {
        let est: Vec<(f64, f64)> = p
            .conicity_function
            .iter()
            .map(|(a, r)| (*a, r.value))
            .collect();
        let lo: Vec<(f64, f64)> = p
            .conicity_function
            .iter()
            .map(|(a, r)| (*a, r.value - 2.0 * r.std))
            .collect();
        let hi: Vec<(f64, f64)> = p
            .conicity_function
            .iter()
            .map(|(a, r)| (*a, r.value + 2.0 * r.std))
            .collect();
        let truth: Vec<(f64, f64)> = CURVE_AMPLITUDES_MM
            .iter()
            .zip(&o.truth_function[i])
            .map(|(a, t)| (*a, *t))
            .collect();
        let colour = 2 * i;
        chart = chart
            .with_series(Series::line(format!("{} estimate", names[i]), est).with_colour(colour))
            .with_series(Series::dashed(format!("{} ±2σ", names[i]), lo).with_colour(colour))
            .with_series(Series::dashed(String::new(), hi).with_colour(colour))
            .with_series(
                Series::markers(format!("{} truth", names[i]), truth).with_colour(colour + 1),
            );
    }
    chart.write(&dir.join(format!("{}_conicity_function", case.name())))
}

/// tanγe(3 mm) against time with the truth and the 8 % band.
fn history_figure(
    dir: &Path,
    case: ServiceCase,
    seed: u64,
    o: &ServiceOutput,
) -> Result<[PathBuf; 2]> {
    let mut chart = LineChart::new(
        format!(
            "tanγe(3 mm), {} (seed {seed}): estimate, truth and 8 % band",
            case.name()
        ),
        "time (s)",
        "tanγe(3 mm)",
    )
    .with_legend(LegendPosition::UpperRight);
    let names = ["leading", "trailing"];
    let end = o.series.last().map_or(60.0, |p| p.time_s);
    for (i, name) in names.iter().enumerate() {
        let est: Vec<(f64, f64)> = o
            .series
            .iter()
            .map(|p| (p.time_s, p.tan_gamma_e_3mm[i]))
            .collect();
        let truth = o.metrics.wheelsets[i].truth;
        chart = chart.with_series(Series::line(format!("{name} estimate"), est).with_colour(2 * i));
        if i == 0 || (truth - o.metrics.wheelsets[0].truth).abs() > 1e-9 {
            chart = chart
                .with_series(
                    Series::line(
                        format!("truth {:.4}", truth),
                        vec![(0.0, truth), (end, truth)],
                    )
                    .with_colour(6),
                )
                .with_series(
                    Series::dashed(
                        "±8 %".to_owned(),
                        vec![(0.0, 1.08 * truth), (end, 1.08 * truth)],
                    )
                    .with_colour(7),
                )
                .with_series(
                    Series::dashed(
                        String::new(),
                        vec![(0.0, 0.92 * truth), (end, 0.92 * truth)],
                    )
                    .with_colour(7),
                );
        }
    }
    chart.write(&dir.join(format!("{}_history", case.name())))
}
