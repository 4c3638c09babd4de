//! End-to-end tests of the `conicity` binary (issue 5): each runs the built
//! tool and checks its output against the library computed here, the
//! DESIGN.md §8 contract, or closed-form values.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use models_rail::conicity::{ConicityCurve, Method, nonlinearity_parameter, tan_gamma_e};
use models_rail::contact::{AssemblyParameters, ContactSweep, SweepOptions, TrackAssembly};
use models_rail::estimator::{
    AlignmentRecord, ConicityEstimator, ContactModel, EstimatorConfig, EstimatorSetup,
};
use models_rail::simulator::Scenario;
use models_rail::study::paper::{self, PlanOptions, RunGroup, is_added_scenario, paper_plan};
use models_rail::study::{SimulatedRun, nominal_contact, run_on};
use models_rail::vehicle::stability::{CriticalSpeedSearch, critical_speed_mps};
use models_rail::vehicle::{N_STATES, State, VehicleParams};
use serde_json::Value;

fn conicity(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_conicity"))
        .args(args)
        .output()
        .expect("the conicity binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
}

/// Exit code 2 and one line on stderr containing `expected`.
fn bad_input(o: &Output, expected: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line expected: {e}");
    assert!(e.contains(expected), "`{expected}` not in: {e}");
    assert!(!e.contains("panicked") && !e.contains("backtrace"), "{e}");
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// A paper scenario file cut to `duration_s`, written into `dir`.
fn short_scenario(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios").join(format!("{name}.toml")))
        .expect("shipped scenario");
    let text = text.replacen(
        "seed = 1\n",
        &format!("seed = 1\nduration_s = {duration_s}\n"),
        1,
    );
    assert!(
        text.contains("duration_s"),
        "scenario {name} has `seed = 1`"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Parses a CSV into a header and rows of optional numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().ok()).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("column {name} in {header:?}"))
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: tool {a} vs in-process {b}"
    );
}

// ---------------------------------------------------------------- paper

#[test]
fn paper_quick_writes_every_file_and_the_summary_contract() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let o = conicity(&["paper", "--quick", "--out", s(&out)]);
    ok(&o);

    let plan = paper_plan(PlanOptions {
        seeds: 1,
        quick: true,
    })
    .unwrap();
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // A run whose filter fails numerically would be listed in `failures`
    // and still be a result; on the quick plan none fails (issue 21: the
    // test passed with any number of failed runs).
    let failures = json["failures"].as_array().expect("failures array");
    assert!(failures.is_empty(), "failed runs: {failures:?}");
    let mut completed = 0;
    for planned in &plan.configs {
        let c = &planned.config;
        let group = match planned.group {
            RunGroup::Paper => "paper",
            RunGroup::Main => "main",
            RunGroup::Comparison => "comparison",
            RunGroup::Best => "best",
        };
        completed += 1;
        let path = out.join("series").join(&planned.scenario).join(format!(
            "{group}_{}_{}_{}.csv",
            c.estimator_name(),
            c.track_geometry.name(),
            c.discretisation.name()
        ));
        let (header, rows) = read_csv(&path);
        for name in [
            "time_s",
            "conicity_1",
            "conicity_2",
            "conicity_true_1",
            "yw1_m",
            "kappa_per_m",
        ] {
            column(&header, name);
        }
        assert!(
            rows.len() > 100,
            "{} has {} rows",
            path.display(),
            rows.len()
        );
    }
    assert!(completed > 0, "some runs complete");
    for group in ["paper", "best"] {
        for stem in [
            "fig6_tangent-1in40",
            "fig7_tangent-1in30",
            "fig8_curves",
            "fig9_curvature_curves",
            "fig9_cant_curves",
            "fig10_curves",
        ] {
            let png = out.join("figures").join(format!("{stem}_{group}.png"));
            let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
            let svg = std::fs::read_to_string(png.with_extension("svg")).unwrap();
            assert!(svg.contains("time (s)"), "axis label in {stem}_{group}.svg");
        }
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("tangent-1in40") && md.contains("| scenario |"));
    // No temporary file is left behind.
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // The added runs are named, with what they are.
    assert_eq!(json["np_scenario"], paper::NP_SCENARIO);
    let named = json["scenarios"].as_array().expect("scenarios array");
    assert_eq!(named.len(), plan.scenarios.len());
    for (n, (name, s)) in named.iter().zip(&plan.scenarios) {
        assert_eq!(n["name"], name.as_str());
        assert_eq!(n["description"], s.description.as_str());
    }
    assert!(named.iter().any(|n| n["name"] == paper::NP_SCENARIO));
    let runs = json["runs"].as_array().expect("runs array");
    assert_eq!(runs.len(), completed);
    let pair = |v: &Value| {
        let a = v.as_array().expect("a pair");
        assert_eq!(a.len(), 2);
        a.iter().all(|x| x.is_number() || x.is_null())
    };
    let np_true = nominal_contact(&Scenario::paper("curves-s1002-1in40").unwrap())
        .unwrap()
        .map(|(_, np)| np);
    for r in runs {
        let scenario = r["scenario"].as_str().unwrap();
        assert!(
            Scenario::PAPER_NAMES.contains(&scenario) || is_added_scenario(scenario),
            "{scenario}"
        );
        let estimator = r["estimator"].as_str().unwrap();
        let base = estimator.strip_suffix("+aq").unwrap_or(estimator);
        assert!(
            ["dekf", "dekf-recurrent", "jekf"].contains(&base),
            "{estimator}"
        );
        assert!(["exact", "recorded", "unknown"].contains(&r["track_geometry"].as_str().unwrap()));
        assert!(["euler", "rk4"].contains(&r["discretisation"].as_str().unwrap()));
        assert_eq!(r["seeds"], 1);
        for key in [
            "true_conicity",
            "initial_conicity",
            "final_estimate",
            "convergence_time_s",
            "rms_conicity",
            "rms_lateral_displacement_m",
        ] {
            assert!(pair(&r[key]), "{key} in {r}");
        }
        for key in [
            "max_curvature_estimate_per_m",
            "max_cant_estimate_rad",
            "ns_per_step",
        ] {
            assert!(r[key].as_f64().is_some_and(f64::is_finite), "{key} in {r}");
        }
        for key in ["np_estimate_per_mm", "np_true_per_mm"] {
            assert!(
                r.get(key).is_some(),
                "{key} present (null where n/a) in {r}"
            );
        }
        match scenario {
            "tangent-1in40" => {
                assert_eq!(r["true_conicity"], serde_json::json!([0.178, 0.178]));
                assert!(r["np_true_per_mm"].is_null());
            }
            "tangent-1in30" => {
                assert_eq!(r["true_conicity"], serde_json::json!([0.095, 0.095]));
                assert!(r["np_true_per_mm"].is_null());
            }
            _ => assert_eq!(r["np_true_per_mm"].as_f64(), np_true),
        }
    }
    // The best filter on the tangents ends within 3 % of the true conicity
    // of each wheelset and converges (the quick plan's 20 s: 0.1–1.1 %
    // off, converged in 0.7–1.5 s; a filter that stays at its initial 0.15
    // is 16 % and 58 % off).
    for (scenario, truth) in [("tangent-1in40", 0.178), ("tangent-1in30", 0.095)] {
        let best = runs
            .iter()
            .find(|r| r["scenario"] == scenario && r["group"] == "best")
            .unwrap_or_else(|| panic!("no best run on {scenario}"));
        for i in 0..2 {
            let est = best["final_estimate"][i].as_f64().unwrap();
            assert!(
                (est - truth).abs() <= 0.03 * truth,
                "{scenario}, wheelset {}: {est} against {truth}",
                i + 1
            );
            assert!(
                best["convergence_time_s"][i].as_f64().is_some(),
                "{scenario}, wheelset {} did not converge: {best}",
                i + 1
            );
        }
    }
    // The terminal table lists every configuration.
    assert!(stdout(&o).lines().count() > plan.configs.len());
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

// ------------------------------------------------------------- geometry

fn geometry_json(args: &[&str]) -> Value {
    let mut all = vec!["geometry", "--json"];
    all.extend_from_slice(args);
    let o = conicity(&all);
    ok(&o);
    serde_json::from_str(&stdout(&o)).expect("one JSON object")
}

#[test]
fn geometry_json_agrees_with_the_library() {
    for inclination in [40.0, 30.0] {
        let j = geometry_json(&["--inclination", &inclination.to_string()]);
        let track = TrackAssembly::s1002_60e1(AssemblyParameters::with_inclination_and_gauge(
            inclination,
            1435.0,
        ))
        .unwrap();
        let dr = ContactSweep::compute(&track, &SweepOptions::default())
            .unwrap()
            .delta_r()
            .unwrap();
        for m in Method::ALL {
            let want = tan_gamma_e(&dr, m, 3.0).unwrap();
            assert_eq!(
                j["tan_gamma_e_3mm"][m.name()].as_f64(),
                Some(want),
                "{inclination} {m:?}"
            );
        }
        let np = nonlinearity_parameter(&dr, Method::Kinematic).unwrap();
        assert_eq!(j["np_per_mm"].as_f64(), Some(np));
        let curve = ConicityCurve::standard(&dr).unwrap();
        let points = j["curve"].as_array().unwrap();
        assert_eq!(points.len(), curve.amplitude_mm.len());
        for (i, p) in points.iter().enumerate() {
            assert_eq!(p["amplitude_mm"].as_f64(), Some(curve.amplitude_mm[i]));
            assert_eq!(p["harmonic"].as_f64(), Some(curve.harmonic[i]));
            assert_eq!(p["kinematic"].as_f64(), Some(curve.kinematic[i]));
            assert_eq!(p["regression"].as_f64(), Some(curve.regression[i]));
        }
    }
}

#[test]
fn geometry_of_a_cone_table_is_its_slope() {
    // Δr = 2 γ y for a cone of slope γ: every method gives γ, Np = 0.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cone.csv");
    let mut text = String::from("y_mm,delta_r_mm\n");
    for k in -150..=150 {
        let y = k as f64 * 0.1;
        text.push_str(&format!("{y},{}\n", 2.0 * 0.15 * y));
    }
    std::fs::write(&path, text).unwrap();
    let j = geometry_json(&["--delta-r", s(&path)]);
    for m in ["harmonic", "kinematic", "regression"] {
        let v = j["tan_gamma_e_3mm"][m].as_f64().unwrap();
        assert!((v - 0.15).abs() < 1e-9, "{m}: {v}");
    }
    assert!(j["np_per_mm"].as_f64().unwrap().abs() < 1e-9);
    // --out writes tables and figures.
    let out = dir.path().join("geometry");
    ok(&conicity(&[
        "geometry",
        "--delta-r",
        s(&path),
        "--out",
        s(&out),
    ]));
    assert!(out.join("cone_conicity.csv").exists());
    assert!(out.join("conicity.png").exists() && out.join("delta_r.svg").exists());
}

// ------------------------------------------------- simulate and estimate

/// The in-process estimator fed exactly what `estimate` feeds it.
fn in_process(
    run: &SimulatedRun,
    config: &EstimatorConfig,
    blank: &dyn Fn(usize) -> bool,
) -> Vec<(f64, Vec<f64>)> {
    let record = match config.track_geometry {
        models_rail::estimator::TrackGeometry::Recorded => {
            let d: Vec<f64> = run.record.iter().map(|r| r.distance_m).collect();
            let a: Vec<f64> = run.record.iter().map(|r| r.alignment_m).collect();
            Some(AlignmentRecord::for_config(&d, &a, config).unwrap())
        }
        _ => None,
    };
    let nominal = nominal_contact(&run.scenario).unwrap();
    let mut est = ConicityEstimator::new(
        config,
        EstimatorSetup {
            conicity_function: nominal.map(|(f, _)| f),
            alignment_record: record,
            ..EstimatorSetup::for_scenario(&run.scenario)
        },
    )
    .unwrap();
    let mut rows = Vec::new();
    for (k, sample) in run.samples.iter().enumerate() {
        let y = if blank(k) {
            [f64::NAN; 4]
        } else {
            sample.measurement.to_array()
        };
        let e = est.step(&y, sample.distance_m).unwrap();
        let mut v = Vec::new();
        for i in 0..N_STATES {
            v.push(est.state()[i]);
            v.push(est.state_std(i));
        }
        v.extend([
            e.conicity[0],
            e.conicity_std[0],
            e.conicity[1],
            e.conicity_std[1],
            e.tan_gamma_e_3mm[0],
            e.tan_gamma_e_3mm_std[0],
            e.tan_gamma_e_3mm[1],
            e.tan_gamma_e_3mm_std[1],
        ]);
        v.extend(e.steering_reference_m);
        let flag = |f: bool| if f { 1.0 } else { 0.0 };
        v.extend([
            flag(e.report.nis_window.is_some_and(|w| w.diverging())),
            flag(e.diverging_wheelset[0]),
            flag(e.diverging_wheelset[1]),
            flag(e.conicity_held[0]),
            flag(e.conicity_held[1]),
        ]);
        rows.push((sample.time_s, v));
    }
    rows
}

fn estimate_columns() -> Vec<String> {
    let mut c = Vec::new();
    for st in State::ALL {
        c.push(st.csv_name().to_owned());
        c.push(format!("{}_std", st.csv_name()));
    }
    for n in [
        "conicity_1",
        "conicity_1_std",
        "conicity_2",
        "conicity_2_std",
        "tan_gamma_e_3mm_1",
        "tan_gamma_e_3mm_1_std",
        "tan_gamma_e_3mm_2",
        "tan_gamma_e_3mm_2_std",
        "steering_reference_1_m",
        "steering_reference_2_m",
        "diverging",
        "diverging_w1",
        "diverging_w2",
        "conicity_1_held",
        "conicity_2_held",
    ] {
        c.push(n.to_owned());
    }
    c
}

/// Compares the estimates CSV with the in-process rows (matched by time;
/// the CSV's first row is the initial estimate).
fn compare(path: &Path, expected: &[(f64, Vec<f64>)], skip: &dyn Fn(usize) -> bool) {
    let (header, rows) = read_csv(path);
    let names = estimate_columns();
    let idx: Vec<usize> = names.iter().map(|n| column(&header, n)).collect();
    let t = column(&header, "time_s");
    let mut k = 0;
    let mut compared = 0;
    for row in rows.iter().skip(1) {
        while skip(k) {
            k += 1;
        }
        let (time, want) = &expected[k];
        assert_eq!(row[t], Some(*time));
        for (j, &c) in idx.iter().enumerate() {
            close(
                row[c].unwrap(),
                want[j],
                &format!("{} at t = {time}", names[j]),
            );
        }
        compared += 1;
        k += 1;
    }
    assert_eq!(k, expected.len(), "every sample compared");
    assert!(compared > 100);
}

#[test]
fn estimate_on_simulated_data_reproduces_the_in_process_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let scenario_path = short_scenario(dir.path(), "tangent-1in40", 1.5);
    let sim = dir.path().join("sim");
    ok(&conicity(&[
        "simulate",
        s(&scenario_path),
        "--out",
        s(&sim),
    ]));
    let measurements = sim.join("measurements.csv");
    let geometry = sim.join("track_geometry_recorded.csv");
    assert!(sim.join("truth.csv").exists());

    let run = SimulatedRun::simulate(&Scenario::from_file(&scenario_path).unwrap()).unwrap();
    let (_, csv_rows) = read_csv(&measurements);
    assert_eq!(
        csv_rows.len(),
        run.samples.len() + 1,
        "t = 0 and every sample"
    );

    // Default configuration with a track geometry: recorded, the profile
    // estimator.
    let out = dir.path().join("estimates.csv");
    ok(&conicity(&[
        "estimate",
        "--measurements",
        s(&measurements),
        "--track-geometry",
        s(&geometry),
        "--out",
        s(&out),
    ]));
    let config = EstimatorConfig {
        contact: ContactModel::Profile,
        ..EstimatorConfig::default()
    };
    let expected = in_process(&run, &config, &|_| false);
    compare(&out, &expected, &|_| false);
    // The record-error states of `recorded` geometry are written too.
    let (header, _) = read_csv(&out);
    column(&header, "alignment_error_w1_m_std");

    // ...and agrees with the experiment runner of `conicity paper`.
    let runner = run_on(&run, &config, None, 1).unwrap();
    let (header, rows) = read_csv(&out);
    let c1 = column(&header, "conicity_1");
    for (row, s) in rows.iter().skip(1).zip(&runner.series) {
        close(row[c1].unwrap(), s.conicity[0], "conicity_1 vs run_on");
    }

    // Missing samples (empty fields) and a gap in the time column.
    let text = std::fs::read_to_string(&measurements).unwrap();
    let mut edited = String::new();
    for (i, line) in text.lines().enumerate() {
        // Line i + 1 of the file is sample i − 1 of the run.
        let k = i as i64 - 2;
        if (300..310).contains(&k) {
            // The four sensors empty, time and the other columns kept.
            let mut f: Vec<&str> = line.split(',').collect();
            f[1..5].fill("");
            edited.push_str(&(f.join(",") + "\n"));
        } else if (500..503).contains(&k) {
            continue;
        } else {
            edited.push_str(line);
            edited.push('\n');
        }
    }
    let holes = dir.path().join("holes.csv");
    std::fs::write(&holes, edited).unwrap();
    let out2 = dir.path().join("estimates_holes.csv");
    ok(&conicity(&[
        "estimate",
        "--measurements",
        s(&holes),
        "--track-geometry",
        s(&geometry),
        "--out",
        s(&out2),
    ]));
    let missing = |k: usize| (300..310).contains(&k) || (500..503).contains(&k);
    let expected = in_process(&run, &config, &missing);
    compare(&out2, &expected, &|k| (500..503).contains(&k));
}

#[test]
fn estimate_with_a_config_reproduces_the_curve_run_with_paper_eq_35() {
    let dir = tempfile::tempdir().unwrap();
    let scenario_path = short_scenario(dir.path(), "curves-s1002-1in40", 1.0);
    let sim = dir.path().join("sim");
    ok(&conicity(&[
        "simulate",
        s(&scenario_path),
        "--out",
        s(&sim),
    ]));
    let config_path = dir.path().join("estimate.toml");
    std::fs::write(
        &config_path,
        "speed_kmh = 250.0\n\n[contact]\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40\ngauge_mm = 1435\n\n\
         [estimator]\nfilter = \"jekf\"\nparameter_prediction = \"conicity_slope\"\n\
         initial_conicity = [0.23, 0.23]\ntrack_geometry = \"unknown\"\n",
    )
    .unwrap();
    let out = dir.path().join("estimates.csv");
    ok(&conicity(&[
        "estimate",
        "--measurements",
        s(&sim.join("measurements.csv")),
        "--config",
        s(&config_path),
        "--out",
        s(&out),
    ]));
    let run = SimulatedRun::simulate(&Scenario::from_file(&scenario_path).unwrap()).unwrap();
    let config = EstimatorConfig::from_toml_str(
        "filter = \"jekf\"\nparameter_prediction = \"conicity_slope\"\ninitial_conicity = [0.23, 0.23]\ntrack_geometry = \"unknown\"\n",
        "<test>",
    )
    .unwrap();
    compare(&out, &in_process(&run, &config, &|_| false), &|_| false);
    let nominal = nominal_contact(&run.scenario).unwrap();
    let runner = run_on(&run, &config, nominal.as_ref(), 1).unwrap();
    let (header, rows) = read_csv(&out);
    let (c2, k) = (
        column(&header, "conicity_2"),
        column(&header, "kappa_per_m"),
    );
    for (row, s) in rows.iter().skip(1).zip(&runner.series) {
        close(row[c2].unwrap(), s.conicity[1], "conicity_2 vs run_on");
        close(row[k].unwrap(), s.curvature_per_m, "kappa vs run_on");
    }
}

// ------------------------------------------------------------ stability

#[test]
fn stability_json_has_the_contract_fields_and_the_library_values() {
    let o = conicity(&["stability", "--json", "--speed", "250"]);
    ok(&o);
    let j: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["speed_kmh"].as_f64(), Some(250.0));
    let points = j["critical_speed_kmh"].as_array().unwrap();
    assert!(points.len() >= 10);
    let p = VehicleParams::design_default().unwrap();
    for point in points.iter().step_by(5) {
        let c = point["conicity"].as_f64().unwrap();
        let want = critical_speed_mps(&p, c, &CriticalSpeedSearch::default())
            .unwrap()
            .map(|v| v * 3.6);
        assert_eq!(point["critical_speed_kmh"].as_f64(), want, "conicity {c}");
    }
}

// ------------------------------------------------------------ bad input

const HEADER: &str =
    "time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,gyro_bogie_radps,accel_bogie_mps2";

/// `estimate` on a measurement file with `text`; returns the output and the
/// file's path.
fn estimate_text(text: &str, extra: &[&str]) -> (Output, PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.csv");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("e.csv");
    let mut args = vec!["estimate", "--measurements", s(&path), "--out", s(&out)];
    args.extend_from_slice(extra);
    let o = conicity(&args);
    assert!(!out.exists(), "no output on bad input");
    (o, path, dir)
}

#[test]
fn bad_input_missing_file() {
    let o = conicity(&[
        "estimate",
        "--measurements",
        "/nonexistent/m.csv",
        "--out",
        "/tmp/x.csv",
    ]);
    bad_input(&o, "/nonexistent/m.csv");
    let o = conicity(&["simulate", "/nonexistent/s.toml", "--out", "/tmp/x"]);
    bad_input(&o, "/nonexistent/s.toml");
    let o = conicity(&["geometry", "--delta-r", "/nonexistent/dr.csv"]);
    bad_input(&o, "/nonexistent/dr.csv");
}

#[test]
fn bad_input_empty_file() {
    let (o, p, _d) = estimate_text("", &[]);
    bad_input(&o, &format!("{}: the file is empty", p.display()));
}

#[test]
fn bad_input_header_without_a_required_column() {
    let (o, p, _d) = estimate_text(
        "time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,accel_bogie_mps2\n0,1,2,3\n",
        &[],
    );
    bad_input(&o, &format!("{}:1: field `gyro_bogie_radps`", p.display()));
}

#[test]
fn bad_input_non_numeric_field() {
    let (o, p, _d) = estimate_text(&format!("{HEADER}\n0,0,0,0,0\n0.001,0.1x,0,0,0\n"), &[]);
    bad_input(
        &o,
        &format!(
            "{}:3: field `accel_wheelset1_mps2`: `0.1x` is not a number",
            p.display()
        ),
    );
}

#[test]
fn bad_input_non_increasing_time() {
    let (o, p, _d) = estimate_text(
        &format!("{HEADER}\n0,0,0,0,0\n0.001,0,0,0,0\n0.001,0,0,0,0\n"),
        &[],
    );
    bad_input(&o, &format!("{}:4: field `time_s`", p.display()));
}

#[test]
fn bad_input_nan_or_infinite_value() {
    let (o, p, _d) = estimate_text(&format!("{HEADER}\n0,0,0,0,0\n0.001,0,0,NaN,0\n"), &[]);
    bad_input(
        &o,
        &format!(
            "{}:3: field `gyro_bogie_radps`: `NaN` is not a finite",
            p.display()
        ),
    );
    let (o, p, _d) = estimate_text(&format!("{HEADER}\n0,0,0,0,0\ninf,0,0,0,0\n"), &[]);
    bad_input(&o, &format!("{}:3: field `time_s`", p.display()));
    // In the track geometry, too.
    let dir = tempfile::tempdir().unwrap();
    let tg = dir.path().join("tg.csv");
    std::fs::write(&tg, "distance_m,alignment_m\n0,0\n0.25,-inf\n").unwrap();
    let (o, _p, _d) = estimate_text(
        &format!("{HEADER},distance_m\n0,0,0,0,0,0\n"),
        &["--track-geometry", s(&tg)],
    );
    bad_input(&o, &format!("{}:3: field `alignment_m`", tg.display()));
}

fn config_file(text: &str) -> (PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, text).unwrap();
    (path, dir)
}

/// `estimate` with the configuration `toml` fails as bad input at
/// `location` (`LINE: message start`) of the configuration file.
fn bad_config(toml: &str, location: &str) {
    let (c, _d) = config_file(toml);
    let (o, _p, _d2) = estimate_text(&format!("{HEADER}\n0,0,0,0,0\n"), &["--config", s(&c)]);
    bad_input(&o, &format!("{}:{location}", c.display()));
}

#[test]
fn bad_input_toml_unknown_key() {
    bad_config(
        "speed_kmh = 250.0\n[estimator]\nfliter = \"jekf\"\n",
        "3: unknown field `fliter`",
    );
    bad_config("[vehicle]\nmass_kg = 3.0\n", "2: field `vehicle.mass_kg`");
}

#[test]
fn bad_input_toml_wrong_type() {
    bad_config("speed_kmh = \"fast\"\n", "1: invalid type");
    bad_config("[estimator]\nadaptive_q = 1\n", "2: invalid type");
}

#[test]
fn bad_input_negative_speed() {
    bad_config("speed_kmh = -80.0\n", "1: field `speed_kmh`");
    bad_input(
        &conicity(&["stability", "--speed", "-5"]),
        "argument `--speed`",
    );
}

#[test]
fn bad_input_inclination_zero() {
    bad_input(
        &conicity(&["geometry", "--inclination", "0"]),
        "argument `--inclination`",
    );
    bad_config(
        "[contact]\nwheel = \"s1002\"\ninclination = 0\n",
        "3: field `contact.inclination`",
    );
}

#[test]
fn bad_input_scenario_file() {
    let (c, _d) = config_file("name = \"x\"\nspeed_kmh = 100.0\nspeeed = 3\n");
    let o = conicity(&["simulate", s(&c), "--out", "/tmp/never"]);
    bad_input(&o, &format!("{}:3", c.display()));
}

/// A short tangent scenario whose contact is the EN 15302 case E1 as a Δr
/// table beside it (`table` names it relative to the scenario), with
/// uncertain vehicle parameters.
fn delta_r_scenario(dir: &Path, table: &str) -> PathBuf {
    let text = format!(
        "name = \"e1-table\"\nspeed_kmh = 200.0\nseed = 4\nduration_s = 0.3\n\n\
         [vehicle.uncertainty]\ncreep = 0.2\nsuspension = 0.1\n\n\
         [[track.segments]]\ntype = \"tangent\"\nlength_m = 100.0\n\n\
         [contact]\nmodel = \"delta_r\"\ntable = \"{table}\"\n"
    );
    let path = dir.join("e1.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn simulate_with_a_delta_r_table_writes_the_truth_conicity_and_the_truth_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures/en15302-annex-e/dr_E1.csv");
    std::fs::copy(&fixture, dir.path().join("dr_E1.csv")).unwrap();
    let scenario = delta_r_scenario(dir.path(), "dr_E1.csv");
    let out = dir.path().join("sim");
    let o = conicity(&["simulate", s(&scenario), "--out", s(&out)]);
    ok(&o);
    // The four files, each listed, none left in staging.
    let text = stdout(&o);
    let listed: Vec<&str> = text.lines().collect();
    assert_eq!(listed.len(), 4, "{listed:?}");
    for name in [
        "measurements.csv",
        "truth.csv",
        "track_geometry_recorded.csv",
        "vehicle_truth.toml",
    ] {
        assert!(out.join(name).exists(), "{name}");
        assert!(
            listed.iter().any(|l| l.ends_with(name)),
            "{name} not listed"
        );
    }
    assert_eq!(
        std::fs::read_dir(&out).unwrap().count(),
        4,
        "no staging left"
    );
    let (header, rows) = read_csv(&out.join("truth.csv"));
    // Adjacent, after the secant conicities (columns are only appended).
    let n = column(&header, "tan_gamma_e_3mm_true_1");
    assert_eq!(
        &header[n - 1..n + 2],
        [
            "secant_conicity_2",
            "tan_gamma_e_3mm_true_1",
            "tan_gamma_e_3mm_true_2"
        ]
    );
    assert_eq!(rows.len(), 301);
    // The EN 15302 kinematic value of the table, the same every row.
    let dr = models_rail::conicity::DeltaRFunction::from_csv_file(&fixture).unwrap();
    let want = models_rail::conicity::kinematic(&dr, 3.0)
        .unwrap()
        .tan_gamma_e;
    for r in &rows {
        for v in &r[n..n + 2] {
            assert!((v.unwrap() - want).abs() < 1e-9, "{v:?} vs {want}");
        }
    }
    // The truth vehicle: the nominal one drawn as the library draws it.
    let truth = VehicleParams::from_toml_file(out.join("vehicle_truth.toml")).unwrap();
    let lib = Scenario::from_file(&scenario).unwrap();
    assert_eq!(truth, lib.truth_vehicle().unwrap());
    assert_ne!(truth, lib.vehicle);
}

#[test]
fn simulate_with_a_missing_delta_r_table_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = delta_r_scenario(dir.path(), "no_such_table.csv");
    let out = dir.path().join("sim");
    let o = conicity(&["simulate", s(&scenario), "--out", s(&out)]);
    bad_input(
        &o,
        &format!("{}:16: field `contact.table`", scenario.display()),
    );
    bad_input(
        &o,
        &dir.path().join("no_such_table.csv").display().to_string(),
    );
    assert!(!out.join("truth.csv").exists());
    // A table with a bad row: that file and its line.
    std::fs::write(
        dir.path().join("bad.csv"),
        "y_mm,delta_r_mm\n-1,-0.2\n0,0\n1,0.2.0\n",
    )
    .unwrap();
    let scenario = delta_r_scenario(dir.path(), "bad.csv");
    let o = conicity(&["simulate", s(&scenario), "--out", s(&out)]);
    bad_input(
        &o,
        &format!(
            "{}:4: field `delta_r_mm`",
            dir.path().join("bad.csv").display()
        ),
    );
}

#[test]
fn bad_input_track_geometry_without_distance() {
    let dir = tempfile::tempdir().unwrap();
    let tg = dir.path().join("tg.csv");
    std::fs::write(&tg, "distance_m,alignment_m\n0,0\n10,0\n").unwrap();
    let (o, p, _d) = estimate_text(
        &format!("{HEADER}\n0,0,0,0,0\n"),
        &["--track-geometry", s(&tg)],
    );
    bad_input(&o, &format!("{}:1: field `distance_m`", p.display()));
}

#[test]
fn every_subcommand_has_help() {
    for (cmd, option) in [
        ("paper", "--seeds"),
        ("geometry", "--back-to-back"),
        ("simulate", "--out"),
        ("estimate", "--track-geometry"),
        ("stability", "--speed"),
    ] {
        let o = conicity(&[cmd, "--help"]);
        ok(&o);
        assert!(stdout(&o).contains(option), "{cmd} --help: {}", stdout(&o));
    }
    bad_input(&conicity(&["frobnicate"]), "frobnicate");
}

/// The default `conicity estimate` configuration on profiled wheels:
/// simulated S1002/60E1 1:40 runs (profile contact, ERRI-low alignment,
/// 250 km/h, 60 s, seeds 3001–3005, none used to choose any setting)
/// estimated with nothing but the measurements and the recorded track
/// geometry. Issue 17's criteria, counted over the 10 wheelset-runs: the
/// final tanγe(3 mm) within max(0.015, 8 %) of the truth column in ≥ 90 %,
/// its 2σ covering the error in ≥ 80 %, and Np within 0.01/mm of the
/// EN 15302 Np of the same contact (the geometry code's) in ≥ 90 %. Every
/// run's summary JSON must carry the last row's value, the conicity
/// function and Δr. Measured at 85655d6: 9 of 10 within the band (seed
/// 3001's trailing wheelset, 0.146 ± 0.045, lost track and says so with
/// its σ), 10 of 10 covered.
#[test]
fn estimate_default_config_on_profiled_wheels_is_accurate_and_summarised() {
    let table = models_rail::contact::ContactTable::s1002_60e1(40.0, 1435.0).unwrap();
    let f = table.equivalent_conicity_fn();
    let np_true = (f.tan_gamma_e_mm(4.0) - f.tan_gamma_e_mm(2.0)) / 2.0;
    let seeds = [3001, 3002, 3003, 3004, 3005];
    // Each seed's wheelsets: (estimate, σ, truth, Np).
    let runs: Vec<Vec<(f64, f64, f64, f64)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .iter()
            .map(|&seed| scope.spawn(move || default_profile_run(seed)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let (mut within, mut covered, mut np_within) = (0, 0, 0);
    for (seed, run) in seeds.iter().zip(&runs) {
        for (i, &(est, sd, truth, np)) in run.iter().enumerate() {
            println!(
                "seed {seed} wheelset {}: {est:.4} ± {sd:.4}, truth {truth:.4}; Np {np:+.4}, truth {np_true:+.4}",
                i + 1
            );
            within += usize::from((est - truth).abs() <= (0.08 * truth).max(0.015));
            covered += usize::from((est - truth).abs() <= 2.0 * sd);
            np_within += usize::from((np - np_true).abs() < 0.01);
        }
    }
    assert!(within >= 9, "within the band on {within} of 10");
    assert!(covered >= 8, "2σ covers on {covered} of 10");
    assert!(np_within >= 9, "Np within 0.01/mm on {np_within} of 10");
}

/// A recording at 160 km/h estimated with the default configuration (which
/// says 250 km/h): the profile estimator takes the speed from the
/// recording — its `speed_mps` column, or without one the `distance_m`
/// column's speed — and gives what the run configured at 160 km/h gives.
/// (Run at the configured 250 km/h, the same recording lost the trailing
/// wheelset, NaN, and flagged divergence on 88 % of the steps.)
#[test]
fn estimate_follows_the_recordings_speed() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s160.toml");
    std::fs::write(
        &scenario,
        "name = \"s1002-160\"\nspeed_kmh = 160.0\nseed = 3101\nduration_s = 40.0\n\
         [[track.segments]]\ntype = \"tangent\"\nlength_m = 2500.0\n\
         [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\
         [contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40.0\ngauge_mm = 1435.0\n",
    )
    .unwrap();
    let sim = dir.path().join("sim");
    ok(&conicity(&["simulate", s(&scenario), "--out", s(&sim)]));
    // The recording with and without a speed column.
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let speed_col = header.iter().position(|h| *h == "speed_mps");
    let (mut with_speed, mut without) = (String::new(), String::new());
    for (k, line) in std::iter::once(header.join(",").as_str())
        .chain(lines)
        .enumerate()
    {
        let mut fields: Vec<&str> = line.split(',').collect();
        if let Some(c) = speed_col {
            fields.remove(c);
        }
        without += &fields.join(",");
        without.push('\n');
        let v = format!("{}", 160.0 / 3.6);
        fields.push(if k == 0 { "speed_mps" } else { &v });
        with_speed += &fields.join(",");
        with_speed.push('\n');
    }
    let paths = [
        dir.path().join("with_speed.csv"),
        dir.path().join("without.csv"),
    ];
    std::fs::write(&paths[0], with_speed).unwrap();
    std::fs::write(&paths[1], without).unwrap();
    let (config, _keep) = config_file("speed_kmh = 160.0\n");
    let geometry = sim.join("track_geometry_recorded.csv");
    let run = |measurements: &Path, config: Option<&Path>| -> (Vec<(f64, f64)>, String) {
        let (w, _, text) = estimate_recorded(dir.path(), measurements, &geometry, config);
        (w, text)
    };
    let (reference, text) = run(&paths[1], Some(&config));
    let truth = {
        let (th, rows) = read_csv(&sim.join("truth.csv"));
        [1, 2].map(|i| rows[0][column(&th, &format!("tan_gamma_e_3mm_true_{i}"))].unwrap())
    };
    let flagged = |text: &str| flagged_fraction(text, 40_000);
    for i in 0..2 {
        let (est, _) = reference[i];
        assert!(
            (est - truth[i]).abs() <= (0.08 * truth[i]).max(0.015),
            "reference w{i}: {est}"
        );
    }
    // Issue 17's bound on the flagged fraction (this seed's reference run
    // flags 5.0 %).
    assert!(flagged(&text) < 0.10, "{text}");
    for (what, path) in [("speed column", &paths[0]), ("distance column", &paths[1])] {
        let (got, text) = run(path, None);
        assert!(!text.contains("warning"), "{what}: {text}");
        assert!(flagged(&text) < 0.10, "{what}: {text}");
        for i in 0..2 {
            let ((est, _), (want, sd)) = (got[i], reference[i]);
            assert!(
                (est - want).abs() <= 0.25 * sd,
                "{what}, wheelset {}: {est} against {want} ± {sd} at the configured 160 km/h",
                i + 1
            );
        }
    }
}

/// `estimate` of `measurements` with the track geometry `geometry` and an
/// optional config, into `dir`: each wheelset's (tanγe(3 mm), σ) from the
/// summary (NaN where null), the summary, and the tool's messages.
fn estimate_recorded(
    dir: &Path,
    measurements: &Path,
    geometry: &Path,
    config: Option<&Path>,
) -> (Vec<(f64, f64)>, Value, String) {
    let out = dir.join("estimates.csv");
    let summary = dir.join("summary.json");
    let mut args = vec![
        "estimate",
        "--measurements",
        s(measurements),
        "--track-geometry",
        s(geometry),
        "--out",
        s(&out),
        "--summary",
        s(&summary),
    ];
    if let Some(c) = config {
        args.extend(["--config", s(c)]);
    }
    let o = conicity(&args);
    ok(&o);
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let w = (0..2)
        .map(|i| {
            let w = &json["wheelsets"][i];
            (
                w["tan_gamma_e_3mm"].as_f64().unwrap_or(f64::NAN),
                w["tan_gamma_e_3mm_std"].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect();
    (w, json, format!("{}{}", stdout(&o), stderr(&o)))
}

/// The fraction of `steps` that `estimate`'s final line says the windowed
/// NIS test flagged.
fn flagged_fraction(text: &str, steps: u32) -> f64 {
    let after = text.split("flagged divergence on ").nth(1).unwrap();
    after.split(' ').next().unwrap().parse::<f64>().unwrap() / f64::from(steps)
}

/// Issue 21: a track record located 1.5 m ahead of the recording's
/// distance (`[recording] offset_m`, the simulator's convention and the
/// estimator's: a feature at s is in the record at s + d). `estimate`
/// searches the offset by default, applies it, and reports it; the
/// conicity is then within issue 17's band, and the same run with the
/// found offset configured gives the same estimate. Without the search
/// (`record_offset_m = 0`) the same recording loses the band or flags
/// divergence on more than 10 % of the steps. Seed
/// 3102, chosen before any run.
#[test]
fn estimate_searches_the_track_records_offset() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("offset.toml");
    std::fs::write(
        &scenario,
        "name = \"s1002-offset\"\nspeed_kmh = 250.0\nseed = 3102\nduration_s = 40.0\n\
         [[track.segments]]\ntype = \"tangent\"\nlength_m = 3500.0\n\
         [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\
         [contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40.0\ngauge_mm = 1435.0\n\
         [recording]\noffset_m = 1.5\n",
    )
    .unwrap();
    let sim = dir.path().join("sim");
    ok(&conicity(&["simulate", s(&scenario), "--out", s(&sim)]));
    let truth = {
        let (th, rows) = read_csv(&sim.join("truth.csv"));
        [1, 2].map(|i| rows[0][column(&th, &format!("tan_gamma_e_3mm_true_{i}"))].unwrap())
    };
    // (tanγe(3 mm), σ) per wheelset, the summary's offset, the flagged
    // fraction and the tool's messages.
    let (measurements, geometry) = (
        sim.join("measurements.csv"),
        sim.join("track_geometry_recorded.csv"),
    );
    let run = |config: Option<&Path>| -> (Vec<(f64, f64)>, Option<f64>, f64, String) {
        let (w, json, text) = estimate_recorded(dir.path(), &measurements, &geometry, config);
        let flagged = flagged_fraction(&text, 40_000);
        (w, json["record_offset_m"].as_f64(), flagged, text)
    };
    let band = |i: usize| (0.08 * truth[i]).max(0.015);

    let (searched, offset, flagged, text) = run(None);
    let offset = offset.unwrap();
    assert!((offset - 1.5).abs() <= 0.1, "found {offset} m: {text}");
    assert!(
        text.contains("the track record is offset by +1.5"),
        "{text}"
    );
    assert!(flagged < 0.10, "{text}");
    for i in 0..2 {
        let (est, sd) = searched[i];
        assert!(
            (est - truth[i]).abs() <= band(i),
            "w{}: {est} against {}",
            i + 1,
            truth[i]
        );
        assert!(
            (est - truth[i]).abs() <= 2.0 * sd,
            "w{}: {est} ± {sd}",
            i + 1
        );
    }

    // The offset applied is the one reported.
    let (fixed, _keep) = config_file(&format!("record_offset_m = {offset:?}\n"));
    let (given, given_offset, _, text) = run(Some(&fixed));
    assert_eq!(given_offset, Some(offset));
    assert!(!text.contains("offset by"), "the search ran: {text}");
    for i in 0..2 {
        assert_eq!(given[i].0.to_bits(), searched[i].0.to_bits(), "w{}", i + 1);
    }

    // The same recording with the record taken as aligned.
    let (zero, _keep) = config_file("record_offset_m = 0\n");
    let (unsearched, zero_offset, flagged, text) = run(Some(&zero));
    assert_eq!(zero_offset, Some(0.0));
    let worse = flagged >= 0.10
        || (0..2).any(|i| {
            let e = (unsearched[i].0 - truth[i]).abs();
            e.is_nan() || e > band(i)
        });
    assert!(
        worse,
        "aligned record as good as the searched offset: {unsearched:?} against {searched:?} \
         (truth {truth:?}): {text}"
    );
}

/// One run of [`estimate_default_config_on_profiled_wheels_is_accurate_and_summarised`]:
/// simulate, estimate with the defaults, check the summary against the
/// last row, and return each wheelset's (estimate, σ, truth, Np).
fn default_profile_run(seed: u64) -> Vec<(f64, f64, f64, f64)> {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s1002.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"s1002-tangent\"\nspeed_kmh = 250.0\nseed = {seed}\nduration_s = 60.0\n\
             [[track.segments]]\ntype = \"tangent\"\nlength_m = 4500.0\n\
             [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\
             [contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40.0\ngauge_mm = 1435.0\n"
        ),
    )
    .unwrap();
    let sim = dir.path().join("sim");
    ok(&conicity(&["simulate", s(&scenario), "--out", s(&sim)]));
    let out = dir.path().join("estimates.csv");
    let summary = dir.path().join("summary.json");
    let o = conicity(&[
        "estimate",
        "--measurements",
        s(&sim.join("measurements.csv")),
        "--track-geometry",
        s(&sim.join("track_geometry_recorded.csv")),
        "--out",
        s(&out),
        "--summary",
        s(&summary),
    ]);
    ok(&o);
    assert!(stderr(&o).contains("profile contact"), "{}", stderr(&o));
    let (th, truth_rows) = read_csv(&sim.join("truth.csv"));
    let (h, rows) = read_csv(&out);
    let last = rows.last().unwrap();
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(json["contact"], "profile");
    (1..=2)
        .map(|i| {
            let truth = truth_rows[0][column(&th, &format!("tan_gamma_e_3mm_true_{i}"))].unwrap();
            let est = last[column(&h, &format!("tan_gamma_e_3mm_{i}"))].unwrap();
            let sd = last[column(&h, &format!("tan_gamma_e_3mm_{i}_std"))].unwrap();
            let w = &json["wheelsets"][i - 1];
            close(
                w["tan_gamma_e_3mm"].as_f64().unwrap(),
                est,
                "summary vs last row",
            );
            close(
                w["tan_gamma_e_3mm_std"].as_f64().unwrap(),
                sd,
                "summary σ vs last row",
            );
            assert!(sd > 0.0);
            let np = w["np_per_mm"].as_f64().unwrap();
            assert!(w["np_per_mm_std"].as_f64().unwrap() > 0.0);
            let vis = w["visited_amplitude_mm"].as_array().unwrap();
            assert!(vis[0].as_f64().unwrap() < vis[1].as_f64().unwrap());
            // A lost track (the displacement estimate beyond the 12 mm
            // histogram) is said in the note and on stderr.
            let lost = vis[1].as_f64().unwrap() >= 11.95;
            let name = ["leading", "trailing"][i - 1];
            assert_eq!(
                w["note"].is_string(),
                lost,
                "seed {seed} w{i}: {}",
                w["note"]
            );
            assert_eq!(
                stderr(&o).contains(&format!("warning: {name} wheelset: ")),
                lost,
                "{}",
                stderr(&o)
            );
            if lost {
                assert!(w["note"].as_str().unwrap().contains("lost track"));
            }
            let cf = w["conicity_function"].as_array().unwrap();
            assert_eq!(cf.len(), 11);
            assert_eq!(cf[0]["amplitude_mm"], 1.0);
            assert_eq!(cf[10]["amplitude_mm"], 6.0);
            let dr = w["delta_r"].as_array().unwrap();
            assert_eq!(dr.len(), 25);
            assert_eq!(dr[0]["y_mm"], -6.0);
            // Δr rises with y (a wheelset's rolling radius grows towards the flange).
            assert!(dr[24]["delta_r_mm"].as_f64().unwrap() > dr[0]["delta_r_mm"].as_f64().unwrap());
            (est, sd, truth, np)
        })
        .collect()
}
