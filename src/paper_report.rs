//! What `conicity paper` writes: the per-configuration time series, the
//! summary (JSON, Markdown, terminal) and the figures redrawing the paper's
//! Figs. 6–10. Every file goes through a temporary name.
//!
//! Layout of the output directory:
//!
//! ```text
//! summary.json                       {"runs": [RunSummary…], "failures": […]}
//! summary.md                         the summary as a Markdown table
//! series/<scenario>/<group>_<estimator>_<track geometry>_<discretisation>.csv
//! figures/fig6_tangent-1in40_<group>.{png,svg}    conicity, tangent 1:40
//! figures/fig7_tangent-1in30_<group>.{png,svg}    conicity, tangent 1:30
//! figures/fig8_curves_<group>.{png,svg}           lateral displacements on the curves
//! figures/fig9_curvature_curves_<group>.{png,svg} curvature on the curves
//! figures/fig9_cant_curves_<group>.{png,svg}      cant on the curves
//! figures/fig10_curves_<group>.{png,svg}          conicity on the curves
//! ```
//!
//! with `<group>` `paper` (the paper-faithful estimator) and `best`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use models_rail::study::SeriesRow;
use models_rail::study::paper::{PaperPlan, PlannedConfig, RunGroup, RunSummary};
use serde::Serialize;

use crate::error::{Result, ToolError};
use crate::io::{AtomicFile, fmt_f64, write_atomic};
use crate::plot::{LegendPosition, LineChart, Series};

/// A run that failed.
#[derive(Debug, Clone)]
pub struct Failure {
    /// The configuration.
    pub planned: PlannedConfig,
    /// The seed.
    pub seed: u64,
    /// What went wrong.
    pub error: String,
}

impl Failure {
    /// `scenario S, estimator E (group, geometry, discretisation), seed N`.
    pub fn describe(&self) -> String {
        let c = &self.planned.config;
        format!(
            "scenario {}, estimator {} ({}, {}, {}), seed {}",
            self.planned.scenario,
            c.estimator_name(),
            group_name(self.planned.group),
            c.track_geometry.name(),
            c.discretisation.name(),
            self.seed
        )
    }
}

#[derive(Serialize)]
struct FailureJson<'a> {
    scenario: &'a str,
    estimator: String,
    group: &'static str,
    track_geometry: &'static str,
    discretisation: &'static str,
    seed: u64,
    error: &'a str,
}

#[derive(Serialize)]
struct ScenarioJson<'a> {
    name: &'a str,
    description: &'a str,
}

#[derive(Serialize)]
struct SummaryJson<'a> {
    /// The run whose Np is the headline (docs/results.md, "Np").
    np_scenario: &'static str,
    /// Every scenario of the plan, with what it is.
    scenarios: Vec<ScenarioJson<'a>>,
    runs: &'a [RunSummary],
    failures: Vec<FailureJson<'a>>,
}

/// The name of a group in files (`paper`, `main`, `comparison`, `best`).
pub fn group_name(g: RunGroup) -> &'static str {
    match g {
        RunGroup::Paper => "paper",
        RunGroup::Main => "main",
        RunGroup::Comparison => "comparison",
        RunGroup::Best => "best",
    }
}

/// The series file of a configuration, relative to the output directory.
pub fn series_path(planned: &PlannedConfig) -> PathBuf {
    let c = &planned.config;
    PathBuf::from("series")
        .join(&planned.scenario)
        .join(format!(
            "{}_{}_{}_{}.csv",
            group_name(planned.group),
            c.estimator_name(),
            c.track_geometry.name(),
            c.discretisation.name()
        ))
}

/// The figure stems (relative to the output directory) of a plan's
/// figures, for both groups.
pub fn figure_stems() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for g in ["paper", "best"] {
        for f in FIGURES {
            v.push(PathBuf::from("figures").join(format!("{}_{g}", f.stem)));
        }
    }
    v
}

/// Columns of a series CSV.
pub const SERIES_COLUMNS: [&str; 23] = [
    "time_s",
    "distance_m",
    "conicity_1",
    "conicity_1_std",
    "conicity_true_1",
    "conicity_2",
    "conicity_2_std",
    "conicity_true_2",
    "yw1_m",
    "yw1_true_m",
    "yw2_m",
    "yw2_true_m",
    "amplitude_w1_m",
    "amplitude_w1_true_m",
    "amplitude_w2_m",
    "amplitude_w2_true_m",
    "kappa_per_m",
    "curvature_true_per_m",
    "phi_rad",
    "cant_true_rad",
    "steering_reference_1_m",
    "steering_reference_2_m",
    "diverging",
];

/// Writes a series CSV.
///
/// # Errors
/// [`ToolError::Io`] naming the file.
pub fn write_series_csv(path: &Path, rows: &[SeriesRow]) -> Result<PathBuf> {
    use std::io::Write as _;
    let mut f = AtomicFile::create(path)?;
    let mut line = SERIES_COLUMNS.join(",");
    line.push('\n');
    for r in rows {
        let values = [
            r.time_s,
            r.distance_m,
            r.conicity[0],
            r.conicity_std[0],
            r.conicity_true[0],
            r.conicity[1],
            r.conicity_std[1],
            r.conicity_true[1],
            r.lateral_displacement_m[0],
            r.lateral_displacement_true_m[0],
            r.lateral_displacement_m[1],
            r.lateral_displacement_true_m[1],
            r.amplitude_m[0],
            r.amplitude_true_m[0],
            r.amplitude_m[1],
            r.amplitude_true_m[1],
            r.curvature_per_m,
            r.curvature_true_per_m,
            r.cant_rad,
            r.cant_true_rad,
            r.steering_reference_m[0],
            r.steering_reference_m[1],
        ];
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            fmt_f64(&mut line, *v);
        }
        line.push_str(if r.diverging { ",1\n" } else { ",0\n" });
    }
    f.write_all(line.as_bytes())
        .map_err(|e| ToolError::io(path, e))?;
    f.commit()
}

/// Writes every output file; returns them.
///
/// # Errors
/// File and plot errors naming the file.
pub fn write_all(
    out: &Path,
    plan: &PaperPlan,
    summaries: &[RunSummary],
    series: &[Option<&[SeriesRow]>],
    failures: &[Failure],
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (planned, rows) in plan.configs.iter().zip(series) {
        let Some(rows) = rows else { continue };
        let path = out.join(series_path(planned));
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| ToolError::io(dir, e))?;
        }
        written.push(write_series_csv(&path, rows)?);
    }
    let json = SummaryJson {
        np_scenario: models_rail::study::paper::NP_SCENARIO,
        scenarios: plan
            .scenarios
            .iter()
            .map(|(name, s)| ScenarioJson {
                name,
                description: &s.description,
            })
            .collect(),
        runs: summaries,
        failures: failures
            .iter()
            .map(|f| FailureJson {
                scenario: &f.planned.scenario,
                estimator: f.planned.config.estimator_name(),
                group: group_name(f.planned.group),
                track_geometry: f.planned.config.track_geometry.name(),
                discretisation: f.planned.config.discretisation.name(),
                seed: f.seed,
                error: &f.error,
            })
            .collect(),
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| ToolError::Usage {
        argument: "summary.json".into(),
        message: e.to_string(),
    })?;
    written.push(write_atomic(&out.join("summary.json"), text.as_bytes())?);
    written.push(write_atomic(
        &out.join("summary.md"),
        summary_markdown(summaries, failures).as_bytes(),
    )?);
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| ToolError::io(&figures, e))?;
    written.extend(write_figures(&figures, plan, series)?);
    Ok(written)
}

fn pair(v: [f64; 2], digits: usize) -> String {
    format!("{:.*} / {:.*}", digits, v[0], digits, v[1])
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".to_owned(), |x| format!("{x:.digits$}"))
}

fn opt_pair(v: [Option<f64>; 2], digits: usize) -> String {
    format!("{} / {}", opt(v[0], digits), opt(v[1], digits))
}

/// The rows of the summary table (one per configuration).
fn table_rows(summaries: &[RunSummary]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        "scenario",
        "group",
        "estimator",
        "track geometry",
        "discr.",
        "seeds",
        "true λ1 / λ2",
        "final λ1 / λ2",
        "± seeds",
        "converged (s)",
        "RMS λ error",
        "RMS y error (mm)",
        "max κ (1/m)",
        "max φ (rad)",
        "Np est. / true (1/mm)",
        "µs/step",
    ];
    let rows = summaries
        .iter()
        .map(|s| {
            vec![
                s.scenario.clone(),
                format!("{:?}", s.group).to_lowercase(),
                s.estimator.clone(),
                s.track_geometry.clone(),
                s.discretisation.clone(),
                s.seeds.to_string(),
                pair(s.true_conicity, 3),
                pair(s.final_estimate, 3),
                s.final_estimate_std
                    .map_or_else(|| "–".to_owned(), |v| pair(v, 3)),
                opt_pair(s.convergence_time_s, 1),
                pair(s.rms_conicity, 3),
                pair(s.rms_lateral_displacement_m.map(|v| v * 1e3), 2),
                format!("{:.2e}", s.max_curvature_estimate_per_m),
                format!("{:.3}", s.max_cant_estimate_rad),
                format!(
                    "{} / {}",
                    opt(s.np_estimate_per_mm, 4),
                    opt(s.np_true_per_mm, 4)
                ),
                format!("{:.1}", s.ns_per_step * 1e-3),
            ]
        })
        .collect();
    (header, rows)
}

/// The summary as Markdown.
pub fn summary_markdown(summaries: &[RunSummary], failures: &[Failure]) -> String {
    let (header, rows) = table_rows(summaries);
    let mut md = String::from("# Results of `conicity paper`\n\n");
    md.push_str(
        "One row per scenario and estimator: means over the seeds (the spread of the final \
         estimate over seeds in the `± seeds` column). Leading / trailing wheelset. \
         `converged`: time after which the estimate stays within 5 % of the truth (– if some \
         seed never did). Groups: `paper` the paper-faithful estimator, `main` the filters \
         with the paper's initialisation, `comparison` track-geometry modes and \
         discretisations, `best` the best estimator (docs/results.md).\n\n",
    );
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for r in &rows {
        let _ = writeln!(md, "| {} |", r.join(" | "));
    }
    if !failures.is_empty() {
        md.push_str("\n## Failed runs\n\n");
        for f in failures {
            let _ = writeln!(md, "- {}: {}", f.describe(), f.error);
        }
    }
    md
}

/// The summary as an aligned text table for the terminal.
pub fn terminal_table(summaries: &[RunSummary]) -> String {
    let (header, rows) = table_rows(summaries);
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in &rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    let line = |cells: Vec<String>, out: &mut String| {
        let padded: Vec<String> = cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
            .collect();
        let _ = writeln!(out, "{}", padded.join("  ").trim_end());
    };
    line(header.iter().map(|h| (*h).to_owned()).collect(), &mut out);
    line(widths.iter().map(|w| "-".repeat(*w)).collect(), &mut out);
    for r in rows {
        line(r, &mut out);
    }
    out
}

/// What a figure shows.
#[derive(Clone, Copy)]
enum Kind {
    Conicity,
    Displacement,
    Curvature,
    Cant,
}

struct FigureSpec {
    stem: &'static str,
    number: &'static str,
    scenario: &'static str,
    track: &'static str,
    kind: Kind,
    legend: LegendPosition,
}

const FIGURES: [FigureSpec; 6] = [
    FigureSpec {
        stem: "fig6_tangent-1in40",
        number: "Fig. 6",
        scenario: "tangent-1in40",
        track: "tangent, S1002/60E1 1:40 (λ = 0.178)",
        kind: Kind::Conicity,
        legend: LegendPosition::UpperRight,
    },
    FigureSpec {
        stem: "fig7_tangent-1in30",
        number: "Fig. 7",
        scenario: "tangent-1in30",
        track: "tangent, S1002/60E1 1:30 (λ = 0.095)",
        kind: Kind::Conicity,
        legend: LegendPosition::UpperRight,
    },
    FigureSpec {
        stem: "fig8_curves",
        number: "Fig. 8",
        scenario: "curves-s1002-1in40",
        track: "curves R 2850 m",
        kind: Kind::Displacement,
        legend: LegendPosition::UpperLeft,
    },
    FigureSpec {
        stem: "fig9_curvature_curves",
        number: "Fig. 9a",
        scenario: "curves-s1002-1in40",
        track: "curves R 2850 m",
        kind: Kind::Curvature,
        legend: LegendPosition::LowerLeft,
    },
    FigureSpec {
        stem: "fig9_cant_curves",
        number: "Fig. 9b",
        scenario: "curves-s1002-1in40",
        track: "curves R 2850 m, cant 160 mm",
        kind: Kind::Cant,
        legend: LegendPosition::LowerLeft,
    },
    FigureSpec {
        stem: "fig10_curves",
        number: "Fig. 10",
        scenario: "curves-s1002-1in40",
        track: "curves R 2850 m, S1002/60E1 1:40",
        kind: Kind::Conicity,
        legend: LegendPosition::UpperRight,
    },
];

/// Conicity estimates of both wheelsets against the truth; one truth line
/// when both wheelsets have the same (linear contact on tangent track).
fn conicity_chart(title: String, rows: &[SeriesRow], legend: LegendPosition) -> LineChart {
    let chart = LineChart::new(title, "time (s)", "equivalent conicity λ (–)")
        .with_series(
            Series::line(
                "λ1 estimate, leading wheelset",
                points(rows, |r| r.conicity[0]),
            )
            .with_colour(0),
        )
        .with_series(
            Series::line(
                "λ2 estimate, trailing wheelset",
                points(rows, |r| r.conicity[1]),
            )
            .with_colour(1),
        )
        .with_legend(legend);
    let chart = if rows
        .iter()
        .all(|r| r.conicity_true[0] == r.conicity_true[1])
    {
        chart.with_series(
            Series::dashed(
                "λ true (both wheelsets)",
                points(rows, |r| r.conicity_true[0]),
            )
            .with_colour(6),
        )
    } else {
        chart
            .with_series(
                Series::dashed("λ1 true, leading", points(rows, |r| r.conicity_true[0]))
                    .with_colour(6),
            )
            .with_series(
                Series::dashed("λ2 true, trailing", points(rows, |r| r.conicity_true[1]))
                    .with_colour(7),
            )
    };
    with_headroom(chart)
}

/// Fits the y axis to the data with room above it for the legend (the
/// estimates and the truth fill the plot area otherwise).
fn with_headroom(chart: LineChart) -> LineChart {
    let (lo, hi) = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi > lo) {
        return chart;
    }
    let span = hi - lo;
    chart.with_y_range(lo - 0.04 * span, hi + 0.35 * span)
}

fn points(rows: &[SeriesRow], f: impl Fn(&SeriesRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter().map(|r| (r.time_s, f(r))).collect()
}

/// Draws `chart` as `<stem>.png` and `<stem>.svg` through temporary names.
fn write_chart(chart: &LineChart, stem: &Path) -> Result<Vec<PathBuf>> {
    let name = stem
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let temp = stem.with_file_name(format!(".{name}.partial"));
    let drawn = chart.write(&temp)?;
    let mut out = Vec::new();
    for (tmp, ext) in drawn.iter().zip(["png", "svg"]) {
        let target = stem.with_file_name(format!("{name}.{ext}"));
        std::fs::rename(tmp, &target).map_err(|e| ToolError::io(&target, e))?;
        out.push(target);
    }
    Ok(out)
}

fn write_figures(
    dir: &Path,
    plan: &PaperPlan,
    series: &[Option<&[SeriesRow]>],
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for group in [RunGroup::Paper, RunGroup::Best] {
        for spec in &FIGURES {
            let Some(ci) = plan
                .configs
                .iter()
                .position(|c| c.scenario == spec.scenario && c.group == group)
            else {
                continue;
            };
            let c = &plan.configs[ci].config;
            let who = format!(
                "{} estimator {} ({} track geometry, {})",
                if group == RunGroup::Paper {
                    "paper"
                } else {
                    "best"
                },
                c.estimator_name(),
                c.track_geometry.name(),
                c.discretisation.name()
            );
            let rows = series.get(ci).copied().flatten().unwrap_or(&[]);
            let mut title = format!("{}: {}; {who}", spec.number, spec.track);
            if rows.is_empty() {
                title.push_str(" (run failed: no data, see summary.md)");
            }
            let chart = match spec.kind {
                Kind::Conicity => conicity_chart(title, rows, spec.legend),
                Kind::Displacement => with_headroom(
                    LineChart::new(title, "time (s)", "wheelset lateral displacement y (mm)")
                        .with_series(
                            Series::line(
                                "y_w1 estimate, leading",
                                points(rows, |r| r.lateral_displacement_m[0] * 1e3),
                            )
                            .with_colour(0),
                        )
                        .with_series(
                            Series::line(
                                "y_w2 estimate, trailing",
                                points(rows, |r| r.lateral_displacement_m[1] * 1e3),
                            )
                            .with_colour(1),
                        )
                        .with_series(
                            Series::dashed(
                                "y_w1 simulated",
                                points(rows, |r| r.lateral_displacement_true_m[0] * 1e3),
                            )
                            .with_colour(6),
                        )
                        .with_series(
                            Series::dashed(
                                "y_w2 simulated",
                                points(rows, |r| r.lateral_displacement_true_m[1] * 1e3),
                            )
                            .with_colour(7),
                        )
                        .with_legend(spec.legend),
                ),
                Kind::Curvature => LineChart::new(title, "time (s)", "track curvature κ (1/m)")
                    .with_series(
                        Series::line("κ estimate", points(rows, |r| r.curvature_per_m))
                            .with_colour(0),
                    )
                    .with_series(
                        Series::dashed("κ true", points(rows, |r| r.curvature_true_per_m))
                            .with_colour(6),
                    )
                    .with_legend(spec.legend),
                Kind::Cant => LineChart::new(title, "time (s)", "cant angle φ (rad)")
                    .with_series(
                        Series::line("φ estimate", points(rows, |r| r.cant_rad)).with_colour(0),
                    )
                    .with_series(
                        Series::dashed("φ true", points(rows, |r| r.cant_true_rad)).with_colour(6),
                    )
                    .with_legend(spec.legend),
            };
            let stem = dir.join(format!("{}_{}", spec.stem, group_name(group)));
            written.extend(write_chart(&chart, &stem)?);
        }
    }
    Ok(written)
}
